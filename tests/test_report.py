"""acsr.report: the control-design report (issue 14, section 3), checked in Chromium."""

import json
import math
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

from acsr import report, sweep
from acsr.cli import main as cli

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
         "--disable-extensions", "--mute-audio"]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """One experiment folder (torque_required --quick: has deviations) and one sweep."""
    from experiments import torque_required

    root = tmp_path_factory.mktemp("results")
    assert torque_required.main(["--quick", "--out", str(root), "--no-progress"]) == 0
    spec = {"sweep": {"name": "mini", "seed": 5, "samples": 3},
            "parameters": {"bulk_modulus": {"distribution": "uniform", "low": "600 MPa",
                                            "high": "800 MPa"}},
            "scenario": {"frequency_hz": [20.0], "duration_s": 0.6},
            "controllers": {"names": ["hhc"]}}
    sweep.run(spec, root / "mini", n_jobs=1, progress=False)
    out = root / "report.html"
    assert cli(["report", str(root / "torque_required"), str(root / "mini"),
                "--out", str(out)]) == 0
    return root, out


def _md_table(md: str) -> dict[str, str]:
    """``| key | value |`` rows of the Markdown."""
    rows = {}
    for line in md.splitlines():
        m = re.fullmatch(r"\| ([^|]+?) \| ([^|]*?) \|", line.strip())
        if m:
            rows.setdefault(m.group(1), m.group(2))
    return rows


def test_numbers_equal_the_summaries(results):
    root, out = results
    md = out.with_suffix(".md").read_text()
    html = out.read_text()
    summary = json.loads((root / "torque_required" / "summary.json").read_text())
    rows = _md_table(md)
    flat = {k: v for k, v in report.flatten(summary).items()
            if isinstance(v, (int, float)) and not isinstance(v, bool)}
    assert len(flat) > 10
    checked = 0
    for key, value in flat.items():
        if key.startswith(("provenance.", "deviations")) or key == "wall_time_s":
            continue
        assert key in rows, key
        cell = float(rows[key])
        assert cell == pytest.approx(value, rel=5e-6, abs=1e-300), key
        assert f">{report.fmt(value)}<" in html, key
        checked += 1
    assert checked > 10
    # the thesis comparison of the experiment (deviations) is in section 5
    dev = summary["deviations"][0]
    assert f"| torque_required | {dev['key']} | {report.fmt(dev['computed'])} | " \
           f"{report.fmt(dev['thesis'])} |" in md
    # the sweep's statistics per controller
    s = json.loads((root / "mini" / "summary.json").read_text())
    med = s["controllers"]["hhc"]["metrics"]["fundamental_attenuation_db"]
    assert (f"| hhc | fundamental_attenuation_db | dB | {report.fmt(med['median'])} | "
            f"{report.fmt(med['p05'])} | {report.fmt(med['p95'])} | 3 |") in md
    frac = s["controllers"]["hhc"]["target_fraction"]
    assert f"| hhc | {report.fmt(frac)} | 3 | 0 |" in md
    # the controller-design numbers are the adaptation loops'
    from controllers import HHC
    from plants import ResonantEHA

    lp = HHC().adaptation_loop(1, ResonantEHA.proof_of_concept(), 20.0)
    assert (f"| hhc | 20 | 1 | {report.fmt(lp.convergence_factor_per_revolution)} | "
            f"{report.fmt(lp.revolutions_to_30db)} | {report.fmt(lp.phase_margin_deg)} |") in md
    # sections, and the same figures in both forms
    for title in ("1. Plant and its parameters", "2. Linear analysis", "3. Controller design",
                  "4. Results", "5. Deviations from the thesis", "6. Reproduction"):
        assert title in md and title in html
    n_img = html.count('<img src="data:image/png;base64,')
    assert n_img == md.count("](report_files/") == len(list((root / "report_files").glob("*.png")))
    assert n_img >= 2 + 3 + 3  # linear analysis + the experiment's + the sweep's figures
    assert "Table 5.2" in md and "hydraulics.bulk_modulus" in md


@pytest.fixture(scope="module")
def cc_results(tmp_path_factory):
    """compare_controllers --quick on a 600 MPa plant (--params) at 15 and 20 Hz."""
    import dataclasses

    from acsr.params import EHAParams, save_toml
    from experiments import compare_controllers

    root = tmp_path_factory.mktemp("cc")
    p = EHAParams.table_5_2()
    p = dataclasses.replace(p, hydraulics=dataclasses.replace(p.hydraulics,
                                                              bulk_modulus=600e6))
    save_toml(p, root / "poc600.toml")
    assert compare_controllers.main(["--quick", "--out", str(root), "--no-progress",
                                     "--params", str(root / "poc600.toml"),
                                     "--frequencies", "15,20"]) == 0
    out = root / "report.html"
    assert cli(["report", str(root / "compare_controllers"), "--out", str(out)]) == 0
    return root, out, p


def _md_tables(md: str) -> list[tuple[str, list[str], list[list[str]]]]:
    """Markdown tables: (the paragraph line above, header cells, body rows)."""
    lines = md.splitlines()
    out = []
    i = 0
    while i < len(lines):
        if lines[i].startswith("| ") and i + 1 < len(lines) and lines[i + 1].startswith(
                "| --- "):
            head = [c.strip() for c in lines[i].strip().strip("|").split("|")]
            j = i + 2
            body = []
            while j < len(lines) and lines[j].startswith("| "):
                body.append([c.strip() for c in lines[j].strip().strip("|").split("|")])
                j += 1
            above = next((ln for ln in reversed(lines[:i]) if ln.strip()), "")
            out.append((above, head, body))
            i = j
        else:
            i += 1
    return out


def test_plant_section_is_the_plant_the_results_ran_on(cc_results):
    """--params poc600.toml (600 MPa): the report's plant is that one, with every
    parameter's value, and the design numbers are that plant's at 15 and 20 Hz."""
    root, out, params = cc_results
    md = out.with_suffix(".md").read_text()
    summary = json.loads((root / "compare_controllers" / "summary.json").read_text())
    assert summary["provenance"]["params"]["hydraulics"]["bulk_modulus"] == 600e6
    assert "| hydraulics.bulk_modulus | 6e+08 | Pa |" in md
    assert "Table 5.2: 7e+08" in md  # the deviation from the thesis table is named
    assert "| hydraulics.bulk_modulus | 7e+08 |" not in md
    assert "poc600.toml" in md and "Plant 2" not in md
    flat = report.flatten(params.to_dict())
    rows = {r[0]: r[1] for _, h, b in _md_tables(md) if h[:2] == ["parameter", "value"]
            for r in b}
    for key, v in flat.items():
        assert rows[key] == report.fmt(v), key
    from controllers import HHC, FxLMS
    from controllers.adaptation_loop import bind
    from plants import ResonantEHA

    plant = ResonantEHA(params)
    for f0 in (15.0, 20.0):
        T = bind(FxLMS(), plant, f0).model_matrix(None)[:, 0, 0]
        for k in (1, 2, 3, 4, 5):
            assert (f"| {report.fmt(f0)} | {k} | {report.fmt(abs(T[k - 1]))} | "
                    f"{report.fmt(math.degrees(np.angle(T[k - 1])))} |") in md, (f0, k)
            lp = HHC().adaptation_loop(k, plant, f0)
            assert (f"| hhc | {report.fmt(f0)} | {k} | "
                    f"{report.fmt(lp.convergence_factor_per_revolution)} | "
                    f"{report.fmt(lp.revolutions_to_30db)} |") in md, (f0, k)
        # the FxLMS step bounds: the lifted loop's, all orders together, beside the
        # quasi-static one (the bound that holds is far below it)
        from controllers.adaptation_loop import fxlms_step_size_limit

        lim = fxlms_step_size_limit(FxLMS(), plant, f0)
        sb = bind(FxLMS(), plant, f0).step_size_bound(
            bind(FxLMS(), plant, f0).model_matrix(None))
        lp1 = FxLMS().adaptation_loop(1, plant, f0)
        assert (f"| {report.fmt(f0)} | 1 | {report.fmt(sb[0])} | "
                f"{report.fmt(lp1.step_size_limit_per_rev)} | {report.fmt(lim)} | ") in md
        assert lim < sb[0] / 10
    # the proof-of-concept plant's 20 Hz T-matrix is not there (it differs at 600 MPa)
    Tp = bind(FxLMS(), ResonantEHA.proof_of_concept(), 20.0).model_matrix(None)[:, 0, 0]
    Tm = bind(FxLMS(), plant, 20.0).model_matrix(None)[:, 0, 0]
    assert report.fmt(abs(Tp[1])) != report.fmt(abs(Tm[1]))
    assert f"| 20 | 2 | {report.fmt(abs(Tp[1]))} |" not in md


def test_comparison_tables_equal_the_summary(cc_results):
    """controller x metric tables for 20 Hz and each by_frequency entry; every cell is
    the summary's number."""
    root, out, _ = cc_results
    md = out.with_suffix(".md").read_text()
    html = out.read_text()
    summary = json.loads((root / "compare_controllers" / "summary.json").read_text())
    tables = {re.search(r"Comparison `([^`]*)`", above).group(1): (h, b)
              for above, h, b in _md_tables(md) if above.startswith("Comparison `")}
    assert {"controllers", "by_frequency.15", "by_frequency.20", "fixed_offset",
            "managed_offset"} <= set(tables)
    assert "Comparison `by_frequency.15` at 15 Hz:" in md
    n_cells = 0
    for path, (head, body) in tables.items():
        assert head[:3] == ["metric", "unit", "key"]
        d = summary
        for part in path.split("."):
            d = d[part]
        keys = [r[2] for r in body]
        for must in ("fundamental_attenuation_db", "harmonic_attenuation_db.2",
                     "harmonic_attenuation_db.5", "convergence_revolutions_30db",
                     "peak_torque_nm", "rms_torque_nm", "torque_per_harmonic_nm[0]",
                     "torque_per_harmonic_nm[4]", "mean_electrical_power_w",
                     "torque_reversals"):
            assert must in keys, (path, must)
        for r in body:
            for ctl, cell in zip(head[3:], r[3:]):
                v = report.flatten(d[ctl]).get(r[2])
                assert cell == report.fmt(v), (path, ctl, r[2])
                if isinstance(v, float) and math.isfinite(v):
                    assert float(cell) == pytest.approx(v, rel=5e-6, abs=1e-300)
                n_cells += 1
    assert n_cells > 300
    units = {r[2]: r[1] for r in tables["controllers"][1]}
    assert units["fundamental_attenuation_db"] == "dB" and units["peak_torque_nm"] == "N m"
    assert units["mean_electrical_power_w"] == "W"
    assert units["convergence_revolutions_30db"] == "rev"
    assert set(tables["by_frequency.15"][0][3:]) >= {"hhc", "fxlms", "qp", "passive"}
    # the flat dump stays, collapsed, in the HTML
    assert "<details><summary>Appendix: all scalars of compare_controllers" in html


def _quick_report(tmp_path, study: str) -> tuple[dict, dict]:
    """``acsr run STUDY --quick`` and its report: (the summary, the Markdown's tables by
    the line above each: (header, body))."""
    import importlib

    mod = importlib.import_module(f"experiments.{study}")
    assert mod.main(["--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    out = tmp_path / "report.html"
    assert cli(["report", str(tmp_path / study), "--out", str(out)]) == 0
    s = json.loads((tmp_path / study / "summary.json").read_text())
    return s, {above: (head, body) for above, head, body in
               _md_tables(out.with_suffix(".md").read_text())}


def test_robustness_results_get_controller_tables(tmp_path):
    """A robustness folder: attenuation per phase error (the runs the study's criterion
    calls unstable marked), the bisected boundaries and the gain errors, controller by
    controller, every cell the summary's number."""
    s, tables = _quick_report(tmp_path, "robustness")
    head, body = tables["Comparison `phase_grid` at 20 Hz:"]
    ctls = head[3:]
    assert ctls == list(s["phase_grid"])
    for i, row in enumerate(body):
        for c, cell in zip(ctls, row[3:]):
            g = s["phase_grid"][c]
            assert cell == report.fmt(g["attenuation_db"][i]) + (
                "" if g["stable"][i] else " (not stable)"), (c, i)
    assert any("(not stable)" in c for r in body for c in r) and \
        any(not c.endswith(")") for r in body for c in r[3:])
    head, body = tables["Comparison `boundaries` at 20 Hz:"]
    assert body[0][3:] == [report.fmt(s["boundaries"][c]["negative"]["stable_deg"])
                           for c in ctls]
    head, body = tables["Comparison `gain_error` at 20 Hz:"]
    assert [r[3:] for r in body] == [[report.fmt(s["gain_error"][c][g]["attenuation_db"])
                                      + ("" if s["gain_error"][c][g]["stable"]
                                         else " (not stable)") for c in ctls]
                                     for g in s["gain_error"][ctls[0]]]


def test_rotor_speed_results_get_a_table_per_case(tmp_path):
    """A rotor_speed folder: one table per speed change, the controller / path-mode
    columns, the attenuation before / during / after and the torques, cell by cell."""
    s, tables = _quick_report(tmp_path, "rotor_speed")
    for case, by_ctl in s["fundamental_attenuation_db"].items():
        head, body = tables[f"Comparison `rotor_speed.{case}`:"]
        ctls = head[3:]
        assert ctls == list(by_ctl)
        rows = {r[0]: r[3:] for r in body}
        for w in ("before", "during", "after"):
            assert rows[f"attenuation, fundamental, {w} the change"] == \
                [report.fmt(by_ctl[c][w]) for c in ctls]
        assert rows["peak torque"] == [report.fmt(s["runs"][case][c]["peak_torque_nm"])
                                       for c in ctls]


def test_incomplete_result_is_flagged_and_its_stale_figures_not_embedded(cc_results, tmp_path,
                                                                        capsys):
    """A folder whose summary says complete: false, with a PNG older than the run's
    start: warned at the top, in its section and on stderr; the old PNG is not embedded;
    --require-complete refuses the folder."""
    import os
    import time

    root, _, _ = cc_results
    d = tmp_path / "compare_controllers"
    shutil.copytree(root / "compare_controllers", d)
    s = json.loads((d / "summary.json").read_text())
    prov = {k: v for k, v in s["provenance"].items() if k not in ("files", "finished_utc")}
    now = time.time()
    prov["started_utc"] = time.strftime("%Y-%m-%dT%H:%M:%S+00:00", time.gmtime(now))
    (d / "summary.json").write_text(json.dumps({
        "experiment": "compare_controllers", "complete": False,
        "status": "running (or interrupted)", "provenance": prov}))
    old = d / "convergence.png"
    os.utime(old, (now - 3600, now - 3600))
    os.utime(d / "compare_controllers.png", (now + 5, now + 5))  # written by this run
    out = tmp_path / "r.html"
    capsys.readouterr()
    r = report.build([d], out)
    err = capsys.readouterr().err
    assert "INCOMPLETE" in err and "convergence.png" in err
    md = r.markdown.read_text()
    html = out.read_text()
    assert md.index("**Warnings**") < md.index("## 1. Plant")
    assert "INCOMPLETE result" in md and "complete: false" in md
    assert "not embedded: convergence.png" in md
    assert "convergence.png" not in "".join(
        re.findall(r"!\[[^\]]*\]\([^)]*\)", md))
    assert md.count("](r_files/") == 2 + 1  # plant figures + this run's one figure
    assert html.count('<img src="data:image/png;base64,') == 3
    assert old.read_bytes() and base64_of(old) not in html
    assert re.search(r"\| compare_controllers \| `[^`]*` \| 0 \| [^|]* \| [^|]* \| "
                     + re.escape(prov["started_utc"]) + r" \|  \| false \|", md)
    with pytest.raises(ValueError, match="require-complete.*complete: false"):
        report.build([d], tmp_path / "r2.html", require_complete=True)
    assert not (tmp_path / "r2.html").exists()


def test_complete_run_with_an_earlier_runs_figure(cc_results, tmp_path, capsys):
    """A complete run lists the files it wrote (provenance.files): a PNG beside them that
    is not listed is an earlier run's -- warned, not embedded, the run not flagged
    incomplete; --require-complete accepts it and refuses the incomplete copy (CLI)."""
    root, _, _ = cc_results
    d = tmp_path / "compare_controllers"
    shutil.copytree(root / "compare_controllers", d)
    extra = d / "leftover_from_before.png"
    shutil.copy(d / "convergence.png", extra)
    capsys.readouterr()
    r = report.build([d], tmp_path / "c.html", require_complete=True)
    err = capsys.readouterr().err
    md = r.markdown.read_text()
    assert "leftover_from_before.png" in err and "INCOMPLETE" not in err
    assert "not embedded: leftover_from_before.png" in md and "INCOMPLETE" not in md
    assert md.count("](c_files/") == 2 + 2  # plant figures + the run's two figures
    s = json.loads((d / "summary.json").read_text())
    s["complete"] = False
    (d / "summary.json").write_text(json.dumps(s))
    with pytest.raises(SystemExit, match="require-complete"):
        cli(["report", str(d), "--out", str(tmp_path / "d.html"), "--require-complete"])
    assert not (tmp_path / "d.html").exists()


def test_sweep_with_a_sampled_frequency_is_designed_at_both_ends(tmp_path):
    """A sweep whose rotor frequency is a distribution (uniform 18..22 Hz): the design
    tables are at 18 and 22 Hz (the loops' own numbers), and the report says why."""
    from controllers import HHC
    from plants import ResonantEHA

    d = tmp_path / "fsweep"
    d.mkdir()
    (d / "summary.json").write_text(json.dumps({
        "kind": "sweep", "sweep": "fsweep",
        "spec": {"plant": {"preset": "proof_of_concept"},
                 "scenario": {"frequency_hz": {"distribution": "uniform", "low": "18 Hz",
                                               "high": 22.0}}}}))
    md = report.build([d], tmp_path / "f.html").markdown.read_text()
    assert "rotor frequency sampled (uniform); the design is shown at the ends" in md
    plant = ResonantEHA.proof_of_concept()
    for f0 in (18.0, 22.0):
        lp = HHC().adaptation_loop(2, plant, f0)
        assert (f"| hhc | {report.fmt(f0)} | 2 | "
                f"{report.fmt(lp.convergence_factor_per_revolution)} |") in md
    assert "| hhc | 20 | " not in md


def base64_of(path: Path) -> str:
    import base64

    return base64.b64encode(path.read_bytes()).decode("ascii")[:200]


def test_plants_of_combined_results_and_an_unrecorded_plant(results, cc_results, tmp_path):
    """The 600 MPa experiment and the proof-of-concept sweep: two plant sections, each
    naming its folders; a folder without a recorded plant (scalability-like) is named
    with the reason, and no plant is assumed for it."""
    root, _ = results
    ccroot, _, _ = cc_results
    fake = tmp_path / "scalability"
    fake.mkdir()
    (fake / "summary.json").write_text(json.dumps({
        "experiment": "scalability", "complete": True, "provenance": {"params": None}}))
    r = report.build([ccroot / "compare_controllers", root / "mini", fake],
                     tmp_path / "both.html")
    md = r.markdown.read_text()
    assert "### Plant 1: ResonantEHA params file poc600.toml (used by compare_controllers)" in md
    assert "### Plant 2: ResonantEHA proof_of_concept (used by mini)" in md
    assert "| hydraulics.bulk_modulus | 7e+08 | Pa |" in md  # the sweep's nominal plant
    assert "| mini | bulk_modulus | bulk_modulus | no | uniform low 600 MPa, high 800 MPa |" in md
    assert "Plant not shown for `scalability`" in md
    alone = report.build([fake], tmp_path / "alone.html").markdown.read_text()
    assert "### Plant 1" not in alone and "Plant not shown for `scalability`" in alone
    assert "hydraulics.bulk_modulus" not in alone


def test_passive_transmissibility_shows_the_notch_at_the_test_amplitude(results):
    """The linear-analysis figure draws the ResonantEHA linearised with describing-function
    friction at the 0.18 mm test amplitude: its minimum lies where the nonlinear plant's
    passive minimum is (18.96 Hz, passive_response; thesis 20 Hz, Section 6.1.1) and below
    the rigid baseline (1), which the linearisation at rest (crossover slopes) does not."""
    _, out = results
    md = out.with_suffix(".md").read_text()
    m = re.search(r"test amplitude: minimum ([0-9.e+-]+) at ([0-9.e+-]+) Hz", md)
    assert m, "transmissibility caption without its minimum"
    depth, f_min = float(m.group(1)), float(m.group(2))
    assert 18.0 <= f_min <= 20.5
    assert depth < 0.8
    from plants import ResonantEHA

    p = ResonantEHA.proof_of_concept()
    f = np.geomspace(5.0, 35.0, 60)
    rest = np.abs(p.frequency_response(f)[0]) / p.params.strut_stiffness
    assert rest.min() > 1.0  # no notch at rest: the caption's contrast is real


def test_html_is_self_contained(results):
    _, out = results
    html = out.read_text()
    assert not re.search(r"""(src|href)\s*=\s*["'](?!data:|#)""", html)
    assert "http://" not in html and "https://" not in html
    assert "<script" not in html


_CHECKER = """<script>
window.__errors = [];
window.addEventListener('error', function (e) {
  var t = e.target;
  window.__errors.push(String(e.message || (t && (t.src || t.href)) || 'error'));
}, true);
['error', 'warn'].forEach(function (k) {
  var f = console[k];
  console[k] = function () {
    window.__errors.push(k + ': ' + Array.prototype.join.call(arguments, ' '));
    f.apply(console, arguments);
  };
});
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var bad = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); })
                .map(function (i) { return i.alt; });
  var res = performance.getEntriesByType('resource').map(function (r) { return r.name; });
  var pre = document.createElement('pre');
  pre.id = '__check';
  pre.textContent = JSON.stringify({n_images: imgs.length, bad: bad, errors: window.__errors,
                                    resources: res});
  document.body.appendChild(pre);
});
</script>"""


def _chromium(args, timeout=180):
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
                              check=False, capture_output=True, text=True, timeout=timeout)


def _check_page(page: Path, tmp_path: Path) -> tuple[dict, list[str]]:
    """Load ``page`` with the checker script injected: (its findings, console lines)."""
    import html as _html

    probe = tmp_path / f"probe_{page.stem}.html"
    probe.write_text(page.read_text().replace("<head>", "<head>\n" + _CHECKER, 1))
    r = _chromium(["--enable-logging=stderr", "--v=0", "--virtual-time-budget=10000",
                   "--dump-dom", probe.as_uri()])
    m = re.search(r'<pre id="__check">(.*?)</pre>', r.stdout, re.DOTALL)
    assert m, r.stderr[-3000:]
    return (json.loads(_html.unescape(m.group(1))),
            [ln for ln in r.stderr.splitlines() if "CONSOLE" in ln])


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (.ci/run installs it)")
def test_report_renders_in_chromium(results, cc_results, tmp_path):
    """Headless Chromium: no console error or warning, every image decoded, nothing
    fetched, and a screenshot that is not blank. The checker itself catches a broken
    page (a missing image and a console error)."""
    bad = tmp_path / "bad.html"
    bad.write_text('<html><head></head><body><img src="missing.png" alt="missing">'
                   '<script>console.error("boom")</script></body></html>')
    check, console = _check_page(bad, tmp_path)
    assert check["bad"] == ["missing"] and "error: boom" in check["errors"]
    assert any("boom" in ln for ln in console)
    _, out = results
    check, console = _check_page(out, tmp_path)
    assert check["errors"] == []
    assert check["bad"] == [] and check["n_images"] >= 8
    assert check["resources"] == []
    assert console == []
    # the comparison tables of an experiment and its plant from --params
    check, console = _check_page(cc_results[1], tmp_path)
    assert check["errors"] == [] and check["bad"] == [] and check["resources"] == []
    assert check["n_images"] >= 4 and console == []
    shot = tmp_path / "report.png"
    r = _chromium(["--window-size=1200,2400", "--hide-scrollbars",
                   f"--screenshot={shot}", out.as_uri()])
    assert shot.is_file(), r.stderr[-3000:]
    from matplotlib import image

    px = image.imread(shot)[..., :3]
    assert px.shape[0] == 2400 and px.shape[1] == 1200
    ink = np.mean(np.any(px < 0.9, axis=-1))  # share of non-white pixels
    assert 0.02 < ink < 0.9 and float(px.std()) > 0.05
    assert math.isfinite(float(px.mean()))

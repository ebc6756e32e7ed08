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
def test_report_renders_in_chromium(results, tmp_path):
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

"""Control-design reports: result folders -> one self-contained HTML page and Markdown.

``acsr report RESULTS... --out report.html`` (and :func:`build`) reads experiment folders
(``summary.json`` and PNG figures, as every experiment writes) and sweep folders
(:mod:`acsr.sweep`), analyses the plant the results were obtained on and renders the
templates ``acsr/templates/report.{html,md}.j2`` (jinja2). The HTML embeds every figure as
a ``data:image/png;base64`` URI and its style inline: it loads nothing from anywhere. The
Markdown has the same text and tables; its figures are PNG files in ``<stem>_files/``.

Sections: the plant and its parameters (values, units, and the description and source of
each field from :meth:`acsr.params.ParamsBase.describe`); linear analysis (the secondary
path F_net/T of the plant's linearisation with each harmonic marked, and its passive
F_net/X against the single-DOF model and the eq 6.1 baseline strut); controller design
(the T-matrix per harmonic, HHC's and FxLMS's adaptation loops from
:mod:`controllers.adaptation_loop`: convergence factor per revolution, phase and gain
margins, FxLMS's quasi-static step-size bound, and the measured phase-error margins of
any ``robustness`` results); results (each summary's figures and its scalars, sweep
statistics per controller); deviations from the thesis (every summary's ``deviations``);
reproduction (provenance of every summary and the versions used here).

Every number of a summary is printed with :func:`fmt` (6 significant digits), so that the
report's numbers are the summaries' numbers (the tests parse them back).
"""

from __future__ import annotations

import base64
import io
import json
import math
import platform
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ReportResult", "build", "flatten", "fmt", "load_results"]


def fmt(v: Any) -> str:
    """A number as the report prints it: 6 significant digits (``%.6g``); bools and
    strings as they are; None as an empty cell."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return f"{f:.6g}"
    return str(v)


def flatten(d: Any, prefix: str = "", max_list: int = 8) -> dict[str, Any]:
    """Scalar leaves of a summary as ``a.b.c`` keys (lists of up to ``max_list``
    scalars as ``key[i]``; longer lists and non-scalars are left out)."""
    out: dict[str, Any] = {}
    if isinstance(d, Mapping):
        for k, v in d.items():
            out.update(flatten(v, f"{prefix}{k}.", max_list))
    elif isinstance(d, (list, tuple)):
        if len(d) <= max_list and all(isinstance(x, (int, float, bool, str)) or x is None
                                      for x in d):
            for i, x in enumerate(d):
                out[f"{prefix[:-1]}[{i}]"] = x
    elif isinstance(d, (int, float, bool, str)) or d is None:
        out[prefix[:-1]] = d
    return out


@dataclass
class _Folder:
    path: Path
    name: str
    kind: str  # "experiment" or "sweep"
    summary: dict[str, Any]
    figures: list[Path]


def load_results(paths: Iterable[str | Path]) -> list[_Folder]:
    """Result folders: each path is a folder with ``summary.json``, or a folder whose
    sub-folders have one (e.g. an ``--out`` root). ``ValueError`` when none is found."""
    folders: list[_Folder] = []
    for p in paths:
        p = Path(p)
        if not p.is_dir():
            raise ValueError(f"acsr report: {str(p)!r} is not a folder")
        cands = [p] if (p / "summary.json").is_file() else sorted(
            d for d in p.iterdir() if d.is_dir() and (d / "summary.json").is_file())
        if not cands:
            raise ValueError(f"acsr report: {str(p)!r} holds no summary.json (nor do its "
                             "sub-folders)")
        for d in cands:
            try:
                summary = json.loads((d / "summary.json").read_text())
            except json.JSONDecodeError as exc:
                raise ValueError(f"acsr report: {d / 'summary.json'} is not JSON: {exc}") \
                    from None
            kind = "sweep" if summary.get("kind") == "sweep" else "experiment"
            name = str(summary.get("sweep") or summary.get("experiment") or d.name)
            folders.append(_Folder(d, name, kind, summary, sorted(d.glob("*.png"))))
    return folders


# ------------------------------------------------------------------ figures
def _png(fig) -> bytes:
    from acsr._io import pyplot

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    pyplot().close(fig)
    return buf.getvalue()


@dataclass
class _Figure:
    name: str
    caption: str
    png: bytes

    @property
    def data_uri(self) -> str:
        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


def _plant_of(folders: Sequence[_Folder]) -> tuple[Any, str]:
    from plants import ResonantEHA

    for f in folders:
        spec = f.summary.get("spec") if f.kind == "sweep" else None
        if spec:
            preset = spec.get("plant", {}).get("preset", "proof_of_concept")
            return getattr(ResonantEHA, preset)(), preset
    return ResonantEHA.proof_of_concept(), "proof_of_concept"


def _frequencies(folders: Sequence[_Folder]) -> list[float]:
    out: list[float] = []
    for f in folders:
        sc = (f.summary.get("spec") or {}).get("scenario", {}) if f.kind == "sweep" else {}
        v = sc.get("frequency_hz")
        if isinstance(v, list):
            out += [float(x) for x in v]
        elif isinstance(v, (int, float)):
            out.append(float(v))
    out = sorted(set(out)) or [20.0]
    return out[:3]


def _parameter_rows(params: Any, preset: str) -> list[dict[str, str]]:
    import dataclasses

    source = {"proof_of_concept": "Table 5.2", "table_4_2": "Table 4.2"}.get(preset, preset)
    rows: list[dict[str, str]] = []

    def walk(obj: Any, prefix: str) -> None:
        desc = {n: (u, d) for n, u, d in type(obj).describe()}
        for fld in dataclasses.fields(obj):
            v = getattr(obj, fld.name)
            if dataclasses.is_dataclass(v):
                walk(v, f"{prefix}{fld.name}.")
            elif v is not None:
                unit, doc = desc.get(fld.name, ("", ""))
                rows.append({"name": f"{prefix}{fld.name}", "value": fmt(v), "unit": unit,
                             "description": doc, "source": source})

    walk(params, "")
    return rows


def _linear_analysis(plant: Any, f0: float, orders: Sequence[int]) -> tuple[list, list]:
    from acsr._io import pyplot
    from plants import SingleDOF, baseline_strut_force

    plt = pyplot()
    f = np.geomspace(5.0, 200.0, 400)
    T = plant.secondary_path(f)[:, 0, 0]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.5, 5.2), sharex=True)
    a1.loglog(f, np.abs(T), color="C0")
    a2.semilogx(f, np.degrees(np.unwrap(np.angle(T))), color="C0")
    Tk = plant.secondary_path(np.asarray(orders, float) * f0)[:, 0, 0]
    rows = []
    for k, t in zip(orders, Tk):
        a1.plot(k * f0, abs(t), "o", color="C3")
        a1.annotate(f"h{k}", (k * f0, abs(t)), textcoords="offset points", xytext=(3, 4),
                    fontsize=8)
        a2.plot(k * f0, math.degrees(np.angle(t)) + 360 * np.round(
            (np.degrees(np.unwrap(np.angle(T)))[np.argmin(abs(f - k * f0))]
             - math.degrees(np.angle(t))) / 360), "o", color="C3")
        rows.append({"order": k, "frequency_hz": fmt(k * f0), "abs": fmt(abs(t)),
                     "phase_deg": fmt(math.degrees(np.angle(t)))})
    a1.set_ylabel("|F_net / T| [N / N m]")
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("frequency [Hz]")
    a1.set_title(f"secondary path of the linearised plant, harmonics of {fmt(f0)} Hz")
    for a in (a1, a2):
        a.grid(alpha=0.3, which="both")
    figs = [_Figure("secondary_path", "Secondary path F_net/T of the linearised "
                    "ResonantEHA (-1 N m operating point); dots: the controlled harmonics.",
                    _png(fig))]
    # the passive response at the motion the device is tested with: linearised per
    # frequency with the Coulomb frictions' describing functions for that motion
    # (ResonantEHA.linearise, eq 4.28 / Section 5.2.4); the linearisation at rest, where
    # the frictions' crossover slopes act as enormous dampers and hold the rotor (no
    # notch), is drawn beside it for what the controllers' secondary-path model assumes
    from acsr.scenarios import Scenario

    amp = Scenario().amplitude_m  # the thesis's test amplitude (Section 6.1.1)
    fd = np.geomspace(5.0, 200.0, 100)
    sd_ = 2j * np.pi * fd
    pf_df = np.array([abs(np.asarray(plant.linearise(-1.0, amplitude_m=amp,
                                                     frequency_hz=fk)(s_))[0, 0] * s_ ** 2)
                      for fk, s_ in zip(fd, sd_)])
    pf = np.abs(plant.frequency_response(f)[0])
    sd = SingleDOF.from_params(plant.params.linear())
    k = plant.params.strut_stiffness
    base = baseline_strut_force(k)
    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    ax.loglog(fd, pf_df / k, color="C0",
              label=f"ResonantEHA, linearised at {fmt(amp * 1e3)} mm (describing-function "
                    "friction)")
    ax.loglog(f, pf / k, color="0.6", lw=0.9,
              label="ResonantEHA, linearised at rest (friction crossover slopes)")
    ax.loglog(f, np.abs(sd.passive_force_response(f)) / k, "--", color="C1",
              label="single-DOF model (eq 4.8-4.13)")
    ax.loglog(f, np.abs(np.asarray(base(2j * np.pi * f)).reshape(-1)) / k, ":", color="C2",
              label="baseline strut (eq 6.1)")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("|F_net / X| / k [-]")
    ax.set_title("passive transmissibility (force per displacement over the strut stiffness)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    i_min = int(np.argmin(np.where(fd < 35.0, pf_df, np.inf)))
    figs.append(_Figure("passive_transmissibility", "Passive F_net/X over the strut "
                        f"stiffness k: the Resonant EHA's notch (linearised at the "
                        f"{fmt(amp * 1e3)} mm test amplitude: minimum {fmt(pf_df[i_min] / k)} "
                        f"at {fmt(fd[i_min])} Hz) against the rigid baseline; at rest the "
                        "frictions' crossover slopes hold the rotor and the notch is gone.",
                        _png(fig)))
    return figs, rows


def _controller_design(plant: Any, frequencies: Sequence[float], orders: Sequence[int]
                       ) -> tuple[list, list, list]:
    from controllers import HHC, FxLMS
    from controllers.adaptation_loop import bind

    loops: list[dict[str, str]] = []
    bounds: list[dict[str, str]] = []
    T_rows: list[dict[str, str]] = []
    for f0 in frequencies:
        hhc, fx = HHC(), FxLMS()
        b = bind(fx, plant, f0)
        T = b.model_matrix(None)[:, 0, 0]
        sb = b.step_size_bound(b.model_matrix(None))
        for j, k in enumerate(orders):
            T_rows.append({"frequency_hz": fmt(f0), "order": k, "abs": fmt(abs(T[j])),
                           "phase_deg": fmt(math.degrees(np.angle(T[j])))})
            bounds.append({"frequency_hz": fmt(f0), "order": k, "bound": fmt(sb[j]),
                           "step_size": fmt(fx.step_size)})
            for name, ctl in (("hhc", hhc), ("fxlms", fx)):
                lp = ctl.adaptation_loop(k, plant, f0)
                loops.append({"controller": name, "frequency_hz": fmt(f0), "order": k,
                              "rho": fmt(lp.convergence_factor_per_revolution),
                              "rev30": fmt(lp.revolutions_to_30db),
                              "pm": fmt(lp.phase_margin_deg), "gm": fmt(lp.gain_margin)})
    return T_rows, loops, bounds


def _measured_margins(folders: Sequence[_Folder]) -> list[dict[str, str]]:
    rows = []
    for f in folders:
        for k, v in flatten(f.summary).items():
            if "phase_error" in k and ("max_stable" in k or "margin" in k) and isinstance(
                    v, (int, float)) and not isinstance(v, bool):
                rows.append({"source": f.name, "key": k, "value": fmt(v)})
    return rows


def _result_sections(folders: Sequence[_Folder], md_dir: Path | None) -> list[dict[str, Any]]:
    out = []
    for f in folders:
        figs = [_Figure(p.stem, f"{f.name}: {p.name}", p.read_bytes()) for p in f.figures]
        sec: dict[str, Any] = {"name": f.name, "kind": f.kind, "path": str(f.path),
                               "figures": figs}
        if f.kind == "sweep":
            s = f.summary
            rows = []
            for c, d in s.get("controllers", {}).items():
                for m, st in d.get("metrics", {}).items():
                    rows.append({"controller": c, "metric": m,
                                 "unit": s.get("metric_units", {}).get(m, ""),
                                 "median": fmt(st.get("median")), "p05": fmt(st.get("p05")),
                                 "p95": fmt(st.get("p95")), "n": fmt(st.get("n"))})
            sec["sweep_rows"] = rows
            sec["target_rows"] = [{"controller": c, "fraction": fmt(d.get("target_fraction")),
                                   "runs": fmt(d.get("runs")), "failed": fmt(d.get("failed"))}
                                  for c, d in s.get("controllers", {}).items()]
            sec["targets"] = ", ".join(f"{m} {t}" for m, t in s.get("targets", {}).items())
            sec["sensitivity_rows"] = [
                {"controller": c, "quantity": q, "rho": fmt(v)}
                for c, d in s.get("sensitivity_spearman", {}).items()
                for q, v in (d.items() if isinstance(d, Mapping) else d)]
            sec["sensitivity_metric"] = s.get("sensitivity_metric", "")
            ex = s.get("execution", {})
            sec["execution"] = {k: fmt(v) for k, v in ex.items()}
        skip = ("provenance", "deviations", "spec", "controllers", "sensitivity_spearman",
                "metric_units", "execution", "errors")
        flat = flatten({k: v for k, v in f.summary.items() if k not in skip})
        sec["scalars"] = [{"key": k, "value": fmt(v)} for k, v in sorted(flat.items())
                          if not isinstance(v, str) or len(v) < 80]
        hi = ("convergence", "torque", "power", "reversal", "attenuation")
        sec["highlights"] = [r for r in sec["scalars"] if any(h in r["key"] for h in hi)][:40]
        out.append(sec)
    return out


def _deviations(folders: Sequence[_Folder]) -> list[dict[str, str]]:
    rows = []
    for f in folders:
        dev = f.summary.get("deviations") or []
        if isinstance(dev, Mapping):
            dev = [{"key": k, **(v if isinstance(v, Mapping) else {"reason": v})}
                   for k, v in dev.items()]
        for d in dev:
            if not isinstance(d, Mapping):
                continue
            rows.append({"source": f.name, "key": str(d.get("key", "")),
                         "computed": fmt(d.get("computed")), "thesis": fmt(d.get("thesis")),
                         "reason": str(d.get("reason", ""))})
    return rows


def _versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {"python": platform.python_version()}
    for pkg in ("acsr", "numpy", "scipy", "control", "numba", "cvxpy", "matplotlib",
                "xarray", "jinja2"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _git_commit() -> str:
    import subprocess

    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], check=False, capture_output=True,
                              text=True,
                              cwd=Path(__file__).resolve().parent, timeout=10
                              ).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _provenance_rows(folders: Sequence[_Folder]) -> list[dict[str, str]]:
    rows = []
    for f in folders:
        p = f.summary.get("provenance") or {}
        rows.append({"source": f.name, "command": str(p.get("command", "")),
                     "seed": fmt(p.get("seed", f.summary.get("seed"))),
                     "version": str(p.get("acsr_version", "")),
                     "commit": str(p.get("git_commit", "")),
                     "finished": str(p.get("finished_utc", ""))})
    return rows


@dataclass
class ReportResult:
    """Paths written by :func:`build` and the template context."""

    html: Path
    markdown: Path
    context: dict[str, Any]


def build(results: Sequence[str | Path], out: str | Path = "report.html",
          title: str | None = None, harmonics: Sequence[int] = (1, 2, 3, 4, 5)
          ) -> ReportResult:
    """Write the HTML report ``out`` and its Markdown twin (``out`` with ``.md``).

    Parameters
    ----------
    results : sequence of folders
        Experiment or sweep result folders (or roots holding them).
    out : path
        The HTML file; the Markdown goes beside it (same stem, ``.md``, figures in
        ``<stem>_files/``).
    title : str or None
        Page title.
    harmonics : sequence of int
        Orders analysed in the linear and controller-design sections.
    """
    import jinja2

    from acsr._io import atomic_write_bytes, atomic_write_text

    folders = load_results(results)
    out = Path(out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"acsr report: --out {str(out)!r} must end in .html")
    md_path = out.with_suffix(".md")
    files = out.parent / f"{out.stem}_files"
    plant, preset = _plant_of(folders)
    freqs = _frequencies(folders)
    orders = [int(k) for k in harmonics]
    lin_figs, sp_rows = _linear_analysis(plant, freqs[0], orders)
    T_rows, loop_rows, bound_rows = _controller_design(plant, freqs, orders)
    sections = _result_sections(folders, files)
    ctx: dict[str, Any] = {
        "title": title or "Control-design report: " + ", ".join(f.name for f in folders),
        "folders": [{"name": f.name, "kind": f.kind, "path": str(f.path)} for f in folders],
        "plant": {"preset": preset, "class": type(plant).__name__,
                  "circuit": plant.circuit, "free_play": plant.free_play,
                  "parameters": _parameter_rows(plant.params, preset)},
        "linear": {"figures": lin_figs, "rows": sp_rows, "f0": fmt(freqs[0])},
        "design": {"T_rows": T_rows, "loop_rows": loop_rows, "bound_rows": bound_rows,
                   "measured_margins": _measured_margins(folders),
                   "frequencies": ", ".join(fmt(f) for f in freqs)},
        "results": sections,
        "deviations": _deviations(folders),
        "reproduction": {"rows": _provenance_rows(folders), "versions": _versions(),
                         "commit": _git_commit(),
                         "command": "acsr report " + " ".join(str(f.path) for f in folders)
                                    + f" --out {out}"},
    }
    # figures: data URIs in the HTML, files for the Markdown
    all_figs = list(lin_figs) + [g for s in sections for g in s["figures"]]
    names: dict[int, str] = {}
    for i, g in enumerate(all_figs):
        names[id(g)] = f"{i:02d}_{g.name}.png"
    env = jinja2.Environment(loader=jinja2.PackageLoader("acsr", "templates"),
                             autoescape=jinja2.select_autoescape(["html"]),
                             undefined=jinja2.StrictUndefined, keep_trailing_newline=True)
    env.globals["md_src"] = lambda g: f"{files.name}/{names[id(g)]}"
    html = env.get_template("report.html.j2").render(**ctx)
    md = env.get_template("report.md.j2").render(**ctx)
    for g in all_figs:
        atomic_write_bytes(files / names[id(g)], g.png)
    atomic_write_text(out, html)
    atomic_write_text(md_path, md)
    return ReportResult(out, md_path, ctx)


# ------------------------------------------------------------------ command line
def add_subcommand(sub: Any) -> None:
    """``acsr report RESULTS... --out report.html``."""
    p = sub.add_parser("report", help="build an HTML + Markdown control-design report",
                       description=__doc__.strip().splitlines()[0])
    p.add_argument("results", nargs="+", type=Path,
                   help="experiment or sweep result folders (or roots holding them)")
    p.add_argument("--out", type=Path, default=Path("report.html"),
                   help="HTML file; the Markdown is written beside it (default report.html)")
    p.add_argument("--title", default=None, help="page title")
    p.set_defaults(handler=_cli)


def _cli(args: Any) -> int:
    try:
        r = build(args.results, args.out, args.title)
    except ValueError as exc:
        raise SystemExit(f"acsr report: {exc}") from None
    n = len(r.context["results"])
    print(f"report: {n} result folder(s) -> {r.html} ({r.html.stat().st_size // 1024} kB, "
          f"self-contained) and {r.markdown}")
    return 0

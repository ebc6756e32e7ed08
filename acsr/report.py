"""Control-design reports: result folders -> one self-contained HTML page and Markdown.

``acsr report RESULTS... --out report.html`` (and :func:`build`) reads experiment folders
(``summary.json`` and PNG figures, as every experiment writes) and sweep folders
(:mod:`acsr.sweep`), analyses the plant the results were obtained on and renders the
templates ``acsr/templates/report.{html,md}.j2`` (jinja2). The HTML embeds every figure as
a ``data:image/png;base64`` URI and its style inline: it loads nothing from anywhere. The
Markdown has the same text and tables; its figures are PNG files in ``<stem>_files/``.

Sections: the plant(s) the results ran on and their parameters (values, units, the
description of each field from :meth:`acsr.params.ParamsBase.describe`, and its source: the
thesis table, or the params file with the table's value beside it); linear analysis (the
secondary path F_net/T of each plant's linearisation with the harmonics of every rotor
frequency its results used marked, and its passive F_net/X against the single-DOF model and
the eq 6.1 baseline strut); controller design (per plant and per frequency: the T-matrix
per harmonic, HHC's and FxLMS's adaptation loops from :mod:`controllers.adaptation_loop`:
convergence factor per revolution, phase and gain margins, FxLMS's quasi-static step-size
bound; and the measured phase-error margins of any ``robustness`` results); results (per
folder: controller x metric comparison tables -- attenuation of the fundamental and orders
2..n, convergence, peak / RMS / mean torque, torque per harmonic, power, shaft reversals,
with units from :data:`acsr.study.METRICS` -- for every controller table of the summary
(``controllers``, ``by_frequency.<f>``, ...), its figures, sweep statistics per controller,
and the full flat dump of its scalars in a collapsed appendix); deviations from the thesis
(every summary's ``deviations``); reproduction (provenance of every summary and the
versions used here).

Which plant (issue 14 §3 audit item 1): a sweep's nominal plant is its ``spec.plant``
(preset, options, params file) and its parameter axes are listed; an experiment's is the
``provenance.params`` recorded by ``--params`` (on ``ResonantEHA(params)``, as
:func:`acsr.study.default_plant` builds it), or, without it, the proof-of-concept plant
for the experiments known to use it by default (``_DEFAULT_PROOF_OF_CONCEPT``). Results on
equal plants share one plant section; a folder whose plant is not recorded (e.g.
``scalability``, ``torque_required``: Appendix C / Table 4.1 models, no ResonantEHA) is
named with that reason and no plant is assumed for it.

Incomplete results (audit item 2): a summary with ``"complete": false`` is reported, but
flagged at the top of the report, in its section and on stderr (``--require-complete``
refuses it instead); figures the run did not write (not in ``provenance.files``, or older
than ``provenance.started_utc``) are listed as stale and never embedded.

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
from dataclasses import dataclass, field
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
    figures: list[Path]  # the figures of this run (embedded)
    stale: list[Path] = field(default_factory=list)  # figures left from an earlier run
    complete: bool = True
    warnings: list[str] = field(default_factory=list)


def _parse_utc(text: Any) -> float | None:
    """``provenance.started_utc`` (ISO 8601, as experiments and sweeps write it) as a
    POSIX time [s], None when absent or unreadable."""
    import datetime as _dt

    if not isinstance(text, str) or not text:
        return None
    try:
        t = _dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        return None
    if t.tzinfo is None:
        t = t.replace(tzinfo=_dt.timezone.utc)
    return t.timestamp()


def _split_figures(d: Path, summary: Mapping[str, Any]) -> tuple[list[Path], list[Path]]:
    """(current, stale) PNGs of a result folder.

    A complete experiment lists the files it wrote in ``provenance.files``: any other PNG
    in the folder is an earlier run's. Otherwise (an interrupted run, or an older summary
    without the list) a PNG older than ``provenance.started_utc`` (with 2 s for coarse
    file times) is stale; a folder that records neither is taken as it is."""
    pngs = sorted(d.glob("*.png"))
    prov = summary.get("provenance") or {}
    files = prov.get("files") if isinstance(prov, Mapping) else None
    if isinstance(files, list) and summary.get("complete", True) is not False:
        listed = {str(x) for x in files}
        return [q for q in pngs if q.name in listed], [q for q in pngs if q.name not in listed]
    t0 = _parse_utc(prov.get("started_utc") if isinstance(prov, Mapping) else None)
    if t0 is None:
        return pngs, []
    return ([q for q in pngs if q.stat().st_mtime >= t0 - 2.0],
            [q for q in pngs if q.stat().st_mtime < t0 - 2.0])


def load_results(paths: Iterable[str | Path]) -> list[_Folder]:
    """Result folders: each path is a folder with ``summary.json``, or a folder whose
    sub-folders have one (e.g. an ``--out`` root). ``ValueError`` when none is found.

    A summary with ``"complete": false`` (a run still going, or interrupted: its status
    says so) is loaded with ``complete`` False and a warning; figures of an earlier run
    (:func:`_split_figures`) go to ``stale`` and are not embedded."""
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
            if not isinstance(summary, dict):
                raise ValueError(f"acsr report: {d / 'summary.json'} is not a JSON object")
            kind = "sweep" if summary.get("kind") == "sweep" else "experiment"
            name = str(summary.get("sweep") or summary.get("experiment") or d.name)
            figs, stale = _split_figures(d, summary)
            complete = summary.get("complete", True) is not False
            warns = []
            if not complete:
                warns.append(f"{name} ({d}): INCOMPLETE result - summary.json says "
                             f"complete: false (status {summary.get('status', '?')!r}); "
                             "its numbers are not a finished run's")
            if stale:
                warns.append(f"{name} ({d}): {len(stale)} figure(s) older than this run "
                             f"(an earlier run's), not embedded: "
                             + ", ".join(q.name for q in stale))
            folders.append(_Folder(d, name, kind, summary, figs, stale, complete, warns))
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


# ------------------------------------------------------------------ which plant
# Experiments that, without ``--params``, run on ``ResonantEHA.proof_of_concept()``
# (Table 5.2; through ``acsr.study.default_plant`` / ``plants.default_plant``, or directly):
# read off their modules (compare_controllers, robustness, rotor_speed: study.default_plant;
# manual_search, passive_response: Table 5.2; faults: plants.default_plant). Any other
# experiment without recorded params is reported as "plant not recorded".
_DEFAULT_PROOF_OF_CONCEPT = frozenset({"compare_controllers", "robustness", "rotor_speed",
                                       "manual_search", "passive_response", "faults"})
# experiments whose ``--params`` EHAParams is the device in each strut of an airframe
_AIRFRAME = frozenset({"airframe_control", "airframe_failure", "airframe_passive"})


@dataclass
class _PlantUse:
    """The plant one result folder ran on: ``plant`` None when it cannot be told."""

    plant: Any
    preset: str  # "proof_of_concept", "table_4_2" or "params file ..." / "recorded params"
    note: str  # how it was found out (or why not)
    axes: list[dict[str, str]]  # a sweep's parameter axes around the nominal plant


def _sweep_axes(spec: Mapping[str, Any]) -> list[dict[str, str]]:
    from acsr.sweep import _flat_parameters  # (TOML's nested tables of a dotted path)

    rows = []
    for name, t in _flat_parameters(spec.get("parameters") or {}).items():
        if not isinstance(t, Mapping):
            continue
        fields_ = ", ".join(map(str, t.get("fields", [name])))
        if "values" in t:
            rng = "values " + ", ".join(fmt(v) for v in t["values"])
        else:
            rng = f"{t.get('distribution', '?')} " + ", ".join(
                f"{k} {fmt(t[k])}" for k in ("low", "high", "mean", "std") if k in t)
        rows.append({"axis": str(name), "fields": fields_,
                     "relative": "yes" if t.get("relative") else "no", "range": rng})
    return rows


def _plant_use(f: _Folder) -> _PlantUse:
    """The plant of one result folder, from what its summary records.

    Sweeps: ``spec.plant`` (preset, options, params file) -- the nominal plant, with the
    spec's parameter axes. Experiments: ``provenance.params`` (the ``--params`` preset, as
    ``EHAParams.to_dict``) on ``ResonantEHA(params)`` as :func:`acsr.study.default_plant`
    builds it; without it the experiments of ``_DEFAULT_PROOF_OF_CONCEPT`` ran on the
    proof-of-concept plant; for any other folder the plant is not known (``plant``
    None) and the report says so."""
    from acsr.params import EHAParams, load_toml
    from plants import ResonantEHA

    s = f.summary
    if f.kind == "sweep":
        spec = s.get("spec") or {}
        pl = dict(spec.get("plant") or {})
        preset = str(pl.get("preset", "proof_of_concept"))
        options = dict(pl.get("options") or {})
        axes = _sweep_axes(spec)
        if preset not in ("proof_of_concept", "table_4_2"):
            return _PlantUse(None, preset, f"sweep {f.name}: unknown plant preset "
                             f"{preset!r}", axes)
        plant = getattr(ResonantEHA, preset)(**options)
        note = f"sweep {f.name}: nominal plant of its spec (preset {preset}"
        if options:
            note += ", options " + ", ".join(f"{k}={v}" for k, v in options.items())
        if pl.get("params"):
            # spec.raw keeps the path as written, relative to the spec's folder, which
            # the summary does not record: tried as given, then from the result folder
            # and its parent
            raw_pf = Path(str(pl["params"]))
            cands = [raw_pf] if raw_pf.is_absolute() else [raw_pf, f.path / raw_pf,
                                                           f.path.parent / raw_pf]
            pf = next((c for c in cands if c.is_file()), raw_pf)
            if not pf.is_file():
                return _PlantUse(None, preset, f"sweep {f.name}: its spec's plant.params "
                                 f"{str(pl['params'])!r} is not found (from {f.path}); the "
                                 "nominal plant cannot be shown", axes)
            plant = plant.with_options(params=load_toml(pf))
            note += f", params file {pf}"
            preset = f"{preset} + params file {pf.name}"
        return _PlantUse(plant, preset, note + "); each run varies the axes below", axes)
    prov = s.get("provenance") or {}
    params = prov.get("params") if isinstance(prov, Mapping) else None
    pfile = prov.get("params_file") if isinstance(prov, Mapping) else None
    if isinstance(params, Mapping):
        try:
            ep = EHAParams.from_dict(dict(params))
        except (ValueError, TypeError) as exc:
            return _PlantUse(None, "recorded params", f"{f.name}: provenance.params is not "
                             f"an EHAParams set ({exc}); plant not shown", [])
        where = f"params file {Path(str(pfile)).name}" if pfile else "recorded params"
        note = (f"{f.name}: the EHAParams recorded in its provenance.params"
                + (f" (from --params {pfile})" if pfile else ""))
        if f.name in _AIRFRAME:
            note += "; the device in each strut of GearboxAirframe.aw101_scale"
        return _PlantUse(ResonantEHA(ep), where, note, [])
    if f.name in _DEFAULT_PROOF_OF_CONCEPT:
        return _PlantUse(ResonantEHA.proof_of_concept(), "proof_of_concept",
                         f"{f.name}: no --params recorded; the experiment's default plant, "
                         "ResonantEHA.proof_of_concept() (Table 5.2)", [])
    return _PlantUse(None, "", f"{f.name}: its summary records no ResonantEHA plant (no "
                     "provenance.params, and it is not an experiment known to run on the "
                     "proof-of-concept plant); no plant is shown for it", [])


def _plant_key(plant: Any) -> str:
    return json.dumps([type(plant).__name__, plant.circuit, bool(plant.free_play),
                       plant.params.to_dict()], sort_keys=True, default=str)


def _frequencies_of(f: _Folder) -> tuple[list[float], str]:
    """The rotor frequencies [Hz] a result folder ran at, and a note when they are a
    range: a sweep's ``spec.scenario.frequency_hz`` (a value, a list, or an axis table:
    its ``values``, or the ends ``low`` / ``high`` of a sampled distribution, the design
    then shown at both ends); an experiment's ``frequency_hz``, its ``by_frequency`` keys
    and its ``--frequencies`` option."""
    s = f.summary
    vals: list[Any] = []
    note = ""
    if f.kind == "sweep":
        v = ((s.get("spec") or {}).get("scenario") or {}).get("frequency_hz")
        if isinstance(v, Mapping):
            if "values" in v:
                v = v["values"]
            else:
                ends = [v[k] for k in ("low", "high") if k in v]
                if not ends and "mean" in v:
                    ends = [v["mean"]]
                note = (f"{f.name}: rotor frequency sampled ({v.get('distribution', '?')}); "
                        "the design is shown at " + ("the ends of its range" if len(ends) == 2
                                                     else "its mean"))
                v = ends
        vals += v if isinstance(v, list) else [v]
    else:
        vals.append(s.get("frequency_hz"))
        bf = s.get("by_frequency")
        if isinstance(bf, Mapping):
            vals += list(bf)
        opts = ((s.get("provenance") or {}).get("options") or {})
        v = opts.get("frequencies") if isinstance(opts, Mapping) else None
        vals += v if isinstance(v, list) else [v]
    from acsr.sweep import parse_quantity

    out = []
    for v in vals:
        if v is None:
            continue
        try:
            x = float(v) if not isinstance(v, str) else parse_quantity(v, "Hz",
                                                                       "frequency_hz")
        except (TypeError, ValueError):
            try:
                x = float(v)  # a by_frequency key such as "15"
            except (TypeError, ValueError):
                continue
        if math.isfinite(x) and x > 0:
            out.append(x)
    return sorted(set(out)), note


def _parameter_rows(params: Any, preset: str) -> list[dict[str, str]]:
    """One row per parameter: value, unit, description, and its source -- the thesis
    table of the preset, or, for a value that differs from that table (a ``--params``
    file, a spec's params), where it came from and the table's value beside it."""
    import dataclasses

    from acsr.params import EHAParams

    if preset.startswith("table_4_2"):
        ref, table = EHAParams.table_4_2(), "Table 4.2"
    else:
        ref, table = EHAParams.table_5_2(), "Table 5.2"
    ref_flat = flatten(ref.to_dict())
    rows: list[dict[str, str]] = []

    def walk(obj: Any, prefix: str) -> None:
        desc = {n: (u, d) for n, u, d in type(obj).describe()}
        for fld in dataclasses.fields(obj):
            v = getattr(obj, fld.name)
            if dataclasses.is_dataclass(v):
                walk(v, f"{prefix}{fld.name}.")
            elif v is not None:
                unit, doc = desc.get(fld.name, ("", ""))
                name = f"{prefix}{fld.name}"
                r = ref_flat.get(name, None)
                same = r is not None and (r == v or (isinstance(v, float) and isinstance(
                    r, (int, float)) and math.isclose(v, r, rel_tol=1e-12)))
                src = table if same else (f"{preset}; {table}: {fmt(r)}" if r is not None
                                          else preset)
                rows.append({"name": name, "value": fmt(v), "unit": unit,
                             "description": doc, "source": src})

    walk(params, "")
    return rows


def _linear_analysis(plant: Any, frequencies: Sequence[float], orders: Sequence[int]
                     ) -> tuple[list, list]:
    """The secondary-path Bode with the harmonics of every frequency in ``frequencies``
    [Hz] marked (and tabulated), and the passive transmissibility, of ``plant``."""
    from acsr._io import pyplot
    from plants import SingleDOF, baseline_strut_force

    plt = pyplot()
    f = np.geomspace(5.0, 200.0, 400)
    T = plant.secondary_path(f)[:, 0, 0]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.5, 5.2), sharex=True)
    a1.loglog(f, np.abs(T), color="C0")
    ph = np.degrees(np.unwrap(np.angle(T)))
    a2.semilogx(f, ph, color="C0")
    rows = []
    for i, f0 in enumerate(frequencies):
        Tk = plant.secondary_path(np.asarray(orders, float) * f0)[:, 0, 0]
        c = f"C{3 + i % 6}"
        for k, t in zip(orders, Tk):
            a1.plot(k * f0, abs(t), "o", color=c, label=f"harmonics of {fmt(f0)} Hz"
                    if k == orders[0] else None)
            a1.annotate(f"h{k}", (k * f0, abs(t)), textcoords="offset points",
                        xytext=(3, 4), fontsize=8)
            a2.plot(k * f0, math.degrees(np.angle(t)) + 360 * np.round(
                (ph[np.argmin(abs(f - k * f0))] - math.degrees(np.angle(t))) / 360), "o",
                color=c)
            rows.append({"f0": fmt(f0), "order": k, "frequency_hz": fmt(k * f0),
                         "abs": fmt(abs(t)), "phase_deg": fmt(math.degrees(np.angle(t)))})
    a1.legend(fontsize=8)
    a1.set_ylabel("|F_net / T| [N / N m]")
    a2.set_ylabel("phase [deg]")
    a2.set_xlabel("frequency [Hz]")
    a1.set_title("secondary path of the linearised plant, harmonics of "
                 + ", ".join(fmt(x) for x in frequencies) + " Hz")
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
    from controllers.adaptation_loop import bind, fxlms_step_size_limit

    loops: list[dict[str, str]] = []
    bounds: list[dict[str, str]] = []
    T_rows: list[dict[str, str]] = []
    for f0 in frequencies:
        hhc, fx = HHC(), FxLMS()
        b = bind(fx, plant, f0)
        T = b.model_matrix(None)[:, 0, 0]
        sb = b.step_size_bound(b.model_matrix(None))
        # the bound that holds: the lifted per-sample loop, all orders adapting together
        lim_all = fxlms_step_size_limit(fx, plant, f0)
        for j, k in enumerate(orders):
            T_rows.append({"frequency_hz": fmt(f0), "order": k, "abs": fmt(abs(T[j])),
                           "phase_deg": fmt(math.degrees(np.angle(T[j])))})
            lps = {name: ctl.adaptation_loop(k, plant, f0)
                   for name, ctl in (("hhc", hhc), ("fxlms", fx))}
            bounds.append({"frequency_hz": fmt(f0), "order": k, "bound": fmt(sb[j]),
                           "limit": fmt(lps["fxlms"].step_size_limit_per_rev),
                           "limit_all": fmt(lim_all), "step_size": fmt(fx.step_size)})
            for name, lp in lps.items():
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


# metric rows of the comparison tables, in the order of issue 14 §3: attenuation of the
# fundamental and of orders 2..n, convergence, peak / RMS torque, torque per harmonic,
# power, shaft reversals. (key in an entry, label; units from acsr.study.METRICS)
_COMPARISON = (
    ("fundamental_attenuation_db", "attenuation, fundamental"),
    ("harmonic_attenuation_db.{k}", "attenuation, order {k}"),
    ("rms_ratio_vs_passive", "F_net RMS / passive"),
    ("rms_ratio_vs_baseline", "F_net RMS / baseline strut (eq 6.1)"),
    ("convergence_revolutions", "convergence (within 1 dB of final)"),
    ("convergence_revolutions_30db", "convergence (30 dB below passive)"),
    ("peak_torque_nm", "peak torque"),
    ("rms_torque_nm", "RMS torque"),
    ("mean_torque_nm", "mean torque"),
    ("torque_per_harmonic_nm[{i}]", "torque, order {k}"),
    ("mean_electrical_power_w", "mean electrical power"),
    ("torque_reversals", "shaft torque reversals (window)"),
    ("torque_reversals_whole_record", "shaft torque reversals (whole record)"),
    ("shaft_unloaded_fraction", "shaft unloaded fraction"),
)
_UNIT_OF = {"harmonic_attenuation_db": "dB", "torque_per_harmonic_nm": "N m"}


def _is_entry(v: Any) -> bool:
    """A controller's metrics entry (:func:`acsr.study.measure` keys: its attenuation and
    at least two more)."""
    from acsr.study import METRICS

    return (isinstance(v, Mapping) and ("fundamental_attenuation_db" in v
                                         or "rms_ratio_vs_passive" in v)
            and sum(k in METRICS for k in v) >= 3)


def _comparison_tables(summary: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Controller x metric tables of an experiment summary: every mapping of controller
    name -> metrics entry (``controllers``, ``by_frequency.<f>``, ``fixed_offset``, ...),
    one table each; cells are the summary's numbers through :func:`fmt`, keyed as
    :func:`flatten` keys them (``<path>.<controller>.<metric key>``)."""
    from acsr.study import METRICS

    tables: list[dict[str, Any]] = []

    def walk(d: Any, path: list[str]) -> None:
        if not isinstance(d, Mapping) or path[:1] in (["provenance"], ["settings"]):
            return
        ctls = [k for k, v in d.items() if _is_entry(v)]
        if ctls:
            entries = {c: flatten(d[c]) for c in ctls}
            rows = []
            n_h = max([len(d[c].get("torque_per_harmonic_nm") or []) for c in ctls] +
                      [1 + len(d[c].get("harmonic_attenuation_db") or {}) for c in ctls])
            for key, label in _COMPARISON:
                expanded = ([(key.format(k=k, i=k - 1), label.format(k=k))
                             for k in range(2 if "harmonic_att" in key else 1, n_h + 1)]
                            if "{" in key else [(key, label)])
                for kk, lab in expanded:
                    if not any(kk in entries[c] for c in ctls):
                        continue
                    base = kk.split(".")[0].split("[")[0]
                    unit = _UNIT_OF.get(base) or METRICS.get(base, ("", ""))[0]
                    rows.append({"metric": lab, "unit": unit, "key": kk,
                                 "cells": [fmt(entries[c].get(kk)) for c in ctls]})
            label = ".".join(path)
            freq = None
            if len(path) >= 2 and path[-2] == "by_frequency":
                freq = path[-1]
            elif isinstance(summary.get("frequency_hz"), (int, float)):
                freq = fmt(summary["frequency_hz"])
            if rows:
                tables.append({"path": label, "frequency": freq or "", "controllers": ctls,
                               "rows": rows})
        for k, v in d.items():
            if k not in ctls:
                walk(v, path + [str(k)])

    walk(summary, [])
    return tables


def _robustness_tables(summary: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Controller tables of a secondary-path robustness summary (``experiments.robustness``:
    ``phase_grid``, ``boundaries``, ``gain_error``), in the comparison tables' form: the
    attenuation at each phase error (marked where the run was not stable by the study's
    criterion), the phase-error boundaries found by bisection, the attenuation at each
    gain error. Cells are the summary's numbers through :func:`fmt`."""
    grid, bnd, gain = (summary.get(k) for k in ("phase_grid", "boundaries", "gain_error"))
    tables: list[dict[str, Any]] = []
    if not (isinstance(grid, Mapping) and grid
            and all(isinstance(v, Mapping) and "phase_deg" in v for v in grid.values())):
        return tables
    ctls = list(grid)
    phases = list(grid[ctls[0]]["phase_deg"])
    freq = fmt(summary["frequency_hz"]) if "frequency_hz" in summary else ""
    if all(list(grid[c]["phase_deg"]) == phases for c in ctls):
        rows = [{"metric": f"attenuation at {fmt(ph)} deg phase error", "unit": "dB",
                 "key": f"phase_grid.*.attenuation_db[{i}]",
                 "cells": [fmt(grid[c]["attenuation_db"][i])
                           + ("" if grid[c].get("stable", [True] * len(phases))[i]
                              else " (not stable)") for c in ctls]}
                for i, ph in enumerate(phases)]
        tables.append({"path": "phase_grid", "frequency": freq, "controllers": ctls,
                       "rows": rows})
    if isinstance(bnd, Mapping) and all(c in bnd for c in ctls):
        rows = [{"metric": f"{side} phase error: {what}", "unit": "deg",
                 "key": f"boundaries.*.{side}.{key}",
                 "cells": [fmt(bnd[c].get(side, {}).get(key)) for c in ctls]}
                for side in ("negative", "positive")
                for key, what in (("stable_deg", "largest stable"),
                                  ("unstable_deg", "smallest unstable"))]
        tables.append({"path": "boundaries", "frequency": freq, "controllers": ctls,
                       "rows": rows})
    if isinstance(gain, Mapping) and all(isinstance(gain.get(c), Mapping) for c in ctls):
        gains = list(gain[ctls[0]])
        if all(list(gain[c]) == gains for c in ctls):
            rows = [{"metric": f"attenuation at {g} x path gain (0 deg)", "unit": "dB",
                     "key": f"gain_error.*.{g}.attenuation_db",
                     "cells": [fmt(gain[c][g].get("attenuation_db"))
                               + ("" if gain[c][g].get("stable", True) else " (not stable)")
                               for c in ctls]} for g in gains]
            tables.append({"path": "gain_error", "frequency": freq, "controllers": ctls,
                           "rows": rows})
    return tables


def _rotor_speed_tables(summary: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Per speed-change case of an ``experiments.rotor_speed`` summary, a table of its
    controller / secondary-path-mode columns: the fundamental's attenuation before, during
    and after the change, the peak and RMS torque, the fallback and the torque limit at
    the end (``fundamental_attenuation_db``, ``runs``). Cells are the summary's."""
    att, runs = summary.get("fundamental_attenuation_db"), summary.get("runs")
    tables: list[dict[str, Any]] = []
    if not (isinstance(att, Mapping) and isinstance(runs, Mapping)):
        return tables
    for case, by_ctl in att.items():
        if not (isinstance(by_ctl, Mapping) and isinstance(runs.get(case), Mapping)
                and all(isinstance(v, Mapping) and "after" in v for v in by_ctl.values())):
            continue
        ctls = list(by_ctl)
        rr = runs[case]
        rows = [{"metric": f"attenuation, fundamental, {w} the change", "unit": "dB",
                 "key": f"fundamental_attenuation_db.{case}.*.{w}",
                 "cells": [fmt(by_ctl[c].get(w)) for c in ctls]}
                for w in ("before", "during", "after")]
        for key, label, unit in (("peak_torque_nm", "peak torque", "N m"),
                                 ("rms_torque_last_10_rev_nm", "RMS torque, last 10 rev",
                                  "N m"),
                                 ("fallback", "fallback", "-"),
                                 ("limit_active_at_end", "torque limit active at the end",
                                  "-")):
            if any(key in rr.get(c, {}) for c in ctls):
                rows.append({"metric": label, "unit": unit, "key": f"runs.{case}.*.{key}",
                             "cells": [fmt(rr.get(c, {}).get(key)) for c in ctls]})
        tables.append({"path": f"rotor_speed.{case}", "frequency": "", "controllers": ctls,
                       "rows": rows})
    return tables


def _result_sections(folders: Sequence[_Folder], md_dir: Path | None) -> list[dict[str, Any]]:
    out = []
    for f in folders:
        figs = [_Figure(p.stem, f"{f.name}: {p.name}", p.read_bytes()) for p in f.figures]
        sec: dict[str, Any] = {"name": f.name, "kind": f.kind, "path": str(f.path),
                               "figures": figs, "complete": f.complete,
                               "warnings": list(f.warnings),
                               "stale": [q.name for q in f.stale],
                               "tables": [] if f.kind == "sweep"
                               else (_comparison_tables(f.summary)
                                     + _robustness_tables(f.summary)
                                     + _rotor_speed_tables(f.summary))}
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
        if f.kind != "sweep":
            skip = ("provenance", "deviations")
        flat = flatten({k: v for k, v in f.summary.items() if k not in skip})
        sec["scalars"] = [{"key": k, "value": fmt(v)} for k, v in sorted(flat.items())
                          if not isinstance(v, str) or len(v) < 80]
        hi = ("convergence", "torque", "power", "reversal", "attenuation")
        sec["highlights"] = [] if sec["tables"] else [
            r for r in sec["scalars"] if any(h in r["key"] for h in hi)][:40]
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
                     "started": str(p.get("started_utc", "")),
                     "finished": str(p.get("finished_utc", "")),
                     "complete": fmt(f.complete)})
    return rows


@dataclass
class ReportResult:
    """Paths written by :func:`build` and the template context."""

    html: Path
    markdown: Path
    context: dict[str, Any]


def _plant_sections(folders: Sequence[_Folder], orders: Sequence[int]
                    ) -> tuple[list[dict[str, Any]], list[dict[str, str]]]:
    """One section per distinct plant the results ran on (:func:`_plant_use`; plants with
    equal class, circuit, free play and parameters are one), each with its linear
    analysis and controller design at every frequency its results used; and the folders
    whose plant is not known, with the reason."""
    groups: dict[str, dict[str, Any]] = {}
    unknown: list[dict[str, str]] = []
    for f in folders:
        use = _plant_use(f)
        if use.plant is None:
            unknown.append({"source": f.name, "reason": use.note})
            continue
        g = groups.setdefault(_plant_key(use.plant), {"use": use, "users": [], "notes": [],
                                                       "freqs": set(), "axes": []})
        g["users"].append(f.name)
        g["notes"].append(use.note)
        g["axes"] += [dict(r, sweep=f.name) for r in use.axes]
        fr, fnote = _frequencies_of(f)
        g["freqs"].update(fr)
        if fnote:
            g["notes"].append(fnote)
        if not fr:
            g["notes"].append(f"{f.name}: no rotor frequency recorded; analysed at 20 Hz "
                              "(the thesis's test frequency, Section 6.1.1)")
    out = []
    for i, g in enumerate(groups.values()):
        plant, use = g["use"].plant, g["use"]
        freqs = sorted(g["freqs"]) or [20.0]
        lin_figs, sp_rows = _linear_analysis(plant, freqs, orders)
        for fig in lin_figs:
            fig.name = f"plant{i + 1}_{fig.name}"
            fig.caption = f"Plant {i + 1}: {fig.caption}"
        T_rows, loop_rows, bound_rows = _controller_design(plant, freqs, orders)
        out.append({"index": i + 1, "preset": use.preset, "class": type(plant).__name__,
                    "circuit": plant.circuit, "free_play": plant.free_play,
                    "used_by": ", ".join(g["users"]), "notes": g["notes"], "axes": g["axes"],
                    "parameters": _parameter_rows(plant.params, use.preset),
                    "linear": {"figures": lin_figs, "rows": sp_rows,
                               "f0": ", ".join(fmt(x) for x in freqs)},
                    "design": {"T_rows": T_rows, "loop_rows": loop_rows,
                               "bound_rows": bound_rows,
                               "frequencies": ", ".join(fmt(x) for x in freqs)}})
    return out, unknown


def build(results: Sequence[str | Path], out: str | Path = "report.html",
          title: str | None = None, harmonics: Sequence[int] = (1, 2, 3, 4, 5),
          require_complete: bool = False) -> ReportResult:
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
    require_complete : bool
        Refuse (``ValueError``) a folder whose summary says ``"complete": false``. By
        default such a folder is reported, with a warning at the top of the report, in
        its section and on stderr; in every case figures older than the run
        (:func:`_split_figures`) are listed as stale and not embedded.

    The plant, linear-analysis and design sections show the plant(s) the results ran on
    (:func:`_plant_sections`), at the frequencies they used; a folder whose plant is not
    recorded is named in section 1 with the reason, and no plant is assumed for it.
    """
    import sys

    import jinja2

    from acsr._io import atomic_write_bytes, atomic_write_text

    out = Path(out)
    if out.suffix.lower() not in (".html", ".htm"):
        raise ValueError(f"acsr report: --out {str(out)!r} must end in .html")
    orders = [int(k) for k in harmonics]
    if not orders or min(orders) < 1:
        raise ValueError(f"acsr report: harmonics = {list(harmonics)!r} [-]: orders >= 1")
    folders = load_results(results)
    incomplete = [f for f in folders if not f.complete]
    if require_complete and incomplete:
        raise ValueError("--require-complete: incomplete result folder(s) "
                         + ", ".join(f"{f.path} (complete: false, status "
                                     f"{f.summary.get('status', '?')!r})" for f in incomplete))
    warnings_ = [w for f in folders for w in f.warnings]
    for w in warnings_:
        print(f"acsr report: warning: {w}", file=sys.stderr)
    md_path = out.with_suffix(".md")
    files = out.parent / f"{out.stem}_files"
    plants_, unknown = _plant_sections(folders, orders)
    sections = _result_sections(folders, files)
    ctx: dict[str, Any] = {
        "title": title or "Control-design report: " + ", ".join(f.name for f in folders),
        "folders": [{"name": f.name, "kind": f.kind, "path": str(f.path),
                     "complete": f.complete} for f in folders],
        "warnings": warnings_,
        "plants": plants_,
        "unknown_plants": unknown,
        "measured_margins": _measured_margins(folders),
        "results": sections,
        "deviations": _deviations(folders),
        "reproduction": {"rows": _provenance_rows(folders), "versions": _versions(),
                         "commit": _git_commit(),
                         "command": "acsr report " + " ".join(str(f.path) for f in folders)
                                    + f" --out {out}"},
    }
    # figures: data URIs in the HTML, files for the Markdown
    all_figs = [g for pl in plants_ for g in pl["linear"]["figures"]] + [
        g for s in sections for g in s["figures"]]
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
    p.add_argument("--require-complete", action="store_true",
                   help="refuse a result folder whose summary says complete: false "
                        "(default: report it, flagged, with a warning on stderr)")
    p.set_defaults(handler=_cli)


def _cli(args: Any) -> int:
    try:
        r = build(args.results, args.out, args.title,
                  require_complete=args.require_complete)
    except ValueError as exc:
        raise SystemExit(f"acsr report: {exc}") from None
    n = len(r.context["results"])
    print(f"report: {n} result folder(s) -> {r.html} ({r.html.stat().st_size // 1024} kB, "
          f"self-contained) and {r.markdown}")
    return 0

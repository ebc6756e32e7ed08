"""Faults that start and end, and a 36 deg path error over 15-25 Hz: ride-through and recovery.

Part 1, the fault table: each adaptive controller (FxLMS, HHC, QPAllocator, defaults) on
the proof-of-concept ResonantEHA (``plants.default_plant``; ``--params FILE.toml``: another
device) at 20 Hz, the
default scenario, one fault of each kind (:data:`acsr.scenarios.FAULT_KINDS`) active from
``FAULT_START_S`` to ``FAULT_END_S``. Per run: crashed (a ``SimulationError``), the
attenuation of the F_net fundamental against the passive EHA [dB] during the fault
(its revolutions) and at the end (last 10 revolutions), the no-fault run's attenuation
over the same windows, when control re-engaged (the controller's last ``re_engaged``
event), the revolutions after the fault's end until the per-revolution attenuation stays
within 3 dB of the no-fault run's (target <= 30), the largest |command| during the fault
against the torque limit and whether any output was non-finite.

Part 2, robustness: the same controllers with a deliberate 36 deg (10 % of a cycle)
secondary-path phase error (``SecondaryPath(phase_offset_deg=36)``) at 15, 20 and 25 Hz:
converged without help, or detected the divergence, re-identified the path online and
converged (attenuation over the last 10 revolutions), with the times of those events.

Part 3, what bounds part 2 at 25 Hz (``late_engagement``, not with ``--quick``): the
passive EHA's per-revolution F_net variance over the run, as the ratio of its largest to
its smallest after the first 5 revolutions (``passive_beat``: 1 for a periodic steady
state; at 25 Hz the gear pump's shaft is not kept loaded by the -1 N m offset and the
passive response beats), and FxLMS and HHC with an exact path (no phase error) whose
adaptation starts after 2 revolutions (the default), 3, or 25 (``late_start``: the
state a re-engagement after a fallback starts from, the passive response developed).
A re-identified path can at best be the exact one, so a late start that does not
converge bounds what any re-identification after a fallback can reach there.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr.params import EHAParams
from experiments._common import (
    ExperimentConfig,
    Option,
    check_record,
    floats,
    make_main,
    names,
    number,
)

__all__ = ["run", "main", "FAULTS", "fault_run", "robustness_run", "passive_beat",
           "late_engagement_run"]

FAULT_START_S = 1.0
FAULT_END_S = 2.0
CONTROLLERS = ("fxlms", "hhc", "qp")
CAP_DB = 40.0

#: (kind, value) of every fault in the table; values are representative of a rig fault
#: (spike 10 kN against a ~1 kN passive force, saturation at 500 N, 5 ms latency = 36 deg
#: at 20 Hz, a 90 deg tachometer slip, a speed reading 10 x too high, 0.5 N m bias).
FAULTS: tuple[tuple[str, float | None], ...] = (
    ("sensor_dropout", None), ("sensor_nan", None), ("sensor_stuck", None),
    ("sensor_spikes", 1e4), ("sensor_saturation", 500.0), ("sensor_latency", 5e-3),
    ("sensor_gain", 0.5), ("sensor_bias", 200.0), ("sensor_polarity", None),
    ("tach_loss", None), ("tach_phase_slip", math.pi / 2), ("tach_zero_speed", None),
    ("tach_implausible_speed", 10.0),
    ("actuator_dead", None), ("actuator_free", None), ("actuator_bias", 0.5),
    ("actuator_stuck", None), ("actuator_gain", 0.5), ("actuator_polarity", None),
)
QUICK_FAULTS = ("sensor_nan", "tach_phase_slip", "actuator_dead")


def _controller(name: str, phase_deg: float = 0.0) -> Any:
    import controllers as C

    sp = C.SecondaryPath(phase_offset_deg=phase_deg) if phase_deg else None
    cls = {"fxlms": C.FxLMS, "hhc": C.HHC, "qp": C.QPAllocator}[name]
    return cls(secondary_path=sp)


def _per_rev_db(res: Any, passive: Any) -> np.ndarray:
    """Attenuation of the per-revolution F_net fundamental against passive [dB]."""
    from acsr import metrics as M

    f = M.fundamental_per_revolution(res)
    fp = M.fundamental_per_revolution(passive)
    n = min(len(f), len(fp))
    return 20.0 * np.log10(np.mean(fp[2:n]) / np.maximum(f[:n], 1e-30))


def _window_db(res: Any, passive: Any, t0: float, t1: float, f_hz: float) -> float:
    a = _per_rev_db(res, passive)
    r0, r1 = int(math.ceil(t0 * f_hz)), int(math.floor(t1 * f_hz))
    seg = a[r0:max(r1, r0 + 1)]
    return float(-20.0 * np.log10(np.mean(10 ** (-seg / 20.0)))) if seg.size else math.nan


def fault_run(name: str, kind: str, value: float | None, duration_s: float,
              seed: int = 0, params: Any = None) -> dict[str, Any]:
    """One controller through one fault (``kind`` None: the no-fault run)."""
    from acsr import Scenario, SimulationError, simulate
    from acsr.loop import run_open_loop
    from acsr.scenarios import Fault
    from plants import default_plant

    f_hz = 20.0
    plant = default_plant(f_hz, params=params)
    faults = () if kind is None else (Fault(kind, FAULT_START_S, value, None, FAULT_END_S),)
    sc = Scenario(duration_s=duration_s, seed=seed, faults=faults)
    passive = run_open_loop(plant, Scenario(duration_s=duration_s, seed=seed))
    ctl = _controller(name)
    out: dict[str, Any] = {"controller": name, "fault": kind or "none", "value": value}
    try:
        res = simulate(plant, ctl, sc)
        out["crashed"] = False
    except SimulationError as exc:
        out.update(crashed=True, error=str(exc)[:300])
        res = exc.result
        if res is None or res.time.size < 10:
            return out
    cmd = res["command"]
    t = res.time
    during = (t >= FAULT_START_S) & (t < FAULT_END_S)
    lim = res.metadata["limits"]["torque_limit_nm"]
    out["max_abs_command_during_nm"] = float(np.max(np.abs(cmd[during]))) if during.any() \
        else math.nan
    out["torque_limit_nm"] = lim
    out["within_limits"] = bool(np.all(np.abs(cmd) <= lim * (1 + 1e-9)))
    out["finite_outputs"] = bool(all(np.all(np.isfinite(res[s])) for s in ("command",
                                                                        "F_net")))
    out["attenuation_during_db"] = _window_db(res, passive, FAULT_START_S, FAULT_END_S, f_hz)
    out["attenuation_end_db"] = _window_db(res, passive, duration_s - 10 / f_hz,
                                           duration_s, f_hz)
    out["per_revolution_db"] = _per_rev_db(res, passive).tolist()
    ev = res.metadata.get("events", [])
    out["events"] = [(round(e["t"], 4), e["event"]) for e in ev if e.get("source") != "scenario"]
    re = [e["t"] for e in ev if e["event"] == "re_engaged" and e["t"] >= FAULT_START_S]
    out["re_engaged_at_s"] = re[-1] if re else None
    out["fallbacks"] = sum(1 for e in ev if e["event"] == "fallback")
    return out


def _recovery(run: dict[str, Any], ref: dict[str, Any], f_hz: float = 20.0) -> float | None:
    """Revolutions after the fault's end until the per-revolution attenuation stays
    within 3 dB of the no-fault run's (None: never within the run). Both are capped at
    ``CAP_DB``: beyond it the per-revolution amplitude is a numerical floor (HHC and the
    QP reach 100 dB on this noise-free plant) and "within 3 dB of 109 dB" means nothing."""
    a = np.minimum(np.asarray(run.get("per_revolution_db", [])), CAP_DB)
    b = np.minimum(np.asarray(ref["per_revolution_db"]), CAP_DB)
    n = min(a.size, b.size)
    r_end = int(round(FAULT_END_S * f_hz))
    ok = a[:n] >= b[:n] - 3.0
    for r in range(r_end, n):
        if ok[r:n].all():
            return float(r - r_end)
    return None


def robustness_run(name: str, frequency_hz: float, phase_deg: float, duration_s: float,
                   seed: int = 0, params: Any = None) -> dict[str, Any]:
    """One controller with a ``phase_deg`` path error at ``frequency_hz``."""
    from acsr import Scenario, simulate
    from acsr.loop import run_open_loop
    from plants import default_plant

    plant = default_plant(frequency_hz, params=params)
    sc = Scenario(frequency_hz=frequency_hz, duration_s=duration_s, seed=seed)
    passive = run_open_loop(plant, sc)
    ctl = _controller(name, phase_deg)
    res = simulate(plant, ctl, sc)
    ev = res.metadata["events"]
    times = {e["event"]: e["t"] for e in reversed(ev)}  # first occurrence of each
    att = _window_db(res, passive, duration_s - 10 / frequency_hz, duration_s, frequency_hz)
    return {"controller": name, "frequency_hz": frequency_hz, "phase_error_deg": phase_deg,
            "attenuation_last_10_rev_db": att,
            "divergence_detected_at_s": times.get("fallback"),
            "reidentified_at_s": times.get("secondary_path_reidentified"),
            "re_engaged_at_s": times.get("re_engaged"),
            "fallback_at_end": bool(ctl.fallback),
            "converged": bool(att >= 20.0 and not ctl.fallback)}


def passive_beat(frequency_hz: float, duration_s: float, seed: int = 0,
                 params: Any = None) -> float:
    """Largest over smallest per-revolution variance of the passive EHA's F_net after
    the first 5 revolutions [-] (1: a periodic steady state)."""
    from acsr import Scenario
    from acsr.loop import run_open_loop
    from plants import default_plant

    r = run_open_loop(default_plant(frequency_hz, params=params),
                      Scenario(frequency_hz=frequency_hz, duration_s=duration_s, seed=seed))
    y = np.asarray(r["F_net"], float)
    n = int(round(r.time.size / (duration_s * frequency_hz)))  # samples per revolution
    v = np.array([np.var(y[i * n:(i + 1) * n]) for i in range(5, y.size // n)])
    return float(v.max() / v.min())


def late_engagement_run(name: str, frequency_hz: float, start_revolutions: float,
                        duration_s: float, seed: int = 0, params: Any = None
                        ) -> dict[str, Any]:
    """One controller with an exact path whose adaptation starts after
    ``start_revolutions`` [rev] of passive running (module docstring, part 3)."""
    import controllers as C
    from acsr import Scenario, simulate
    from acsr.loop import run_open_loop
    from plants import default_plant

    plant = default_plant(frequency_hz, params=params)
    sc = Scenario(frequency_hz=frequency_hz, duration_s=duration_s, seed=seed)
    cls = {"fxlms": C.FxLMS, "hhc": C.HHC}[name]
    ctl = cls(start_revolutions=start_revolutions)
    res = simulate(plant, ctl, sc)
    att = _window_db(res, run_open_loop(plant, sc), duration_s - 10 / frequency_hz,
                     duration_s, frequency_hz)
    return {"controller": name, "frequency_hz": frequency_hz,
            "start_revolutions": start_revolutions, "attenuation_last_10_rev_db": att,
            "fallback_at_end": bool(ctl.fallback)}


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Fault table and robustness table (see module docstring)."""
    from joblib import Parallel, delayed

    duration = 3.0 if config.quick else FAULT_END_S + 30 / 20.0 + 0.5
    chosen_faults = config.opt("faults", QUICK_FAULTS if config.quick else
                               tuple(k for k, _ in FAULTS))
    kinds = [(k, v) for k, v in FAULTS if k in chosen_faults]
    names = tuple(n for n in CONTROLLERS if n in config.opt(
        "controllers", ("fxlms",) if config.quick else CONTROLLERS))
    phase_error = config.opt("phase_error_deg", 36.0)
    jobs = [(n, None, None) for n in names] + [(n, k, v) for n in names for k, v in kinds]
    p = config.params  # (--params: another device; None: the proof-of-concept)
    runs = Parallel(n_jobs=2)(delayed(fault_run)(n, k, v, duration, config.seed, p)
                              for n, k, v in jobs)
    ref = {r["controller"]: r for r in runs if r["fault"] == "none"}
    table = []
    for r in runs:
        if r["fault"] == "none":
            continue
        base = ref[r["controller"]]
        row = {k: v for k, v in r.items() if k != "per_revolution_db"}
        row["no_fault_attenuation_during_db"] = base.get("attenuation_during_db")
        row["no_fault_attenuation_end_db"] = base.get("attenuation_end_db")
        row["recovery_revolutions"] = _recovery(r, base) if not r["crashed"] else None
        row["recovered_within_30_rev"] = (row["recovery_revolutions"] is not None
                                          and row["recovery_revolutions"] <= 30)
        table.append(row)
    freqs = tuple(config.opt("frequencies", (25.0,) if config.quick else (15.0, 20.0, 25.0)))
    rob_dur = 3.0 if config.quick else 6.0
    rob = Parallel(n_jobs=2)(delayed(robustness_run)(n, f, phase_error, rob_dur, config.seed,
                                                     p)
                             for n in names for f in freqs)
    late: dict[str, Any] = {}
    if not config.quick:
        late_jobs = [(n, f, s) for n in ("fxlms", "hhc") for f in (20.0, 25.0)
                     for s in (2.0, 3.0, 25.0)]
        late = {"passive_beat": {f"{f:g}": passive_beat(f, 4.0, config.seed, p)
                                 for f in (15.0, 20.0, 25.0)},
                "late_start": Parallel(n_jobs=2)(
                    delayed(late_engagement_run)(n, f, s, 4.0, config.seed, p)
                    for n, f, s in late_jobs)}
    return {
        "fault_window_s": [FAULT_START_S, FAULT_END_S],
        "fault_table": table,
        "no_fault": {k: {kk: vv for kk, vv in v.items() if kk != "per_revolution_db"}
                     for k, v in ref.items()},
        "crashes": sum(1 for r in table if r["crashed"]),
        "runs_outside_limits": sum(1 for r in table if not r.get("within_limits", True)),
        "runs_with_nonfinite_output": sum(1 for r in table
                                          if not r.get("finite_outputs", True)),
        "runs_not_recovered_within_30_rev": sum(1 for r in table
                                                if not r["recovered_within_30_rev"]),
        "robustness_36deg": rob,  # (the key's name is the default's: see phase_error_deg)
        "robustness_phase_error_deg": phase_error,
        "late_engagement": late,
    }


OPTIONS = (
    Option("controllers", names(CONTROLLERS), "controllers (default fxlms,hhc,qp; --quick "
           "fxlms)"),
    Option("faults", names(tuple(k for k, _ in FAULTS)), "fault kinds of the fault table "
           f"(default all; --quick {','.join(QUICK_FAULTS)})"),
    Option("frequencies", floats("Hz"), "rotor frequencies of the robustness part [Hz] "
           "(default 15,20,25; --quick 25)"),
    Option("phase_error_deg", number("deg", "finite"), "secondary-path phase error of the "
           "robustness part [deg] (default 36: a tenth of a cycle)"),
)


def check(config: ExperimentConfig) -> None:
    """``--frequencies`` with orders 1-5 below the 2 kHz loop's Nyquist (before anything
    is written)."""
    check_record(config.opt("frequencies", ()), None, 2000.0)


main = make_main(__name__, run, options=OPTIONS, params=EHAParams, check=check)

if __name__ == "__main__":
    raise SystemExit(main())

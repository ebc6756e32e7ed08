"""Rotor-speed ramps (-10/-20 % in 2 s), +5 % step: secondary path fixed, re-evaluated, identified.

Slowed-rotor flight (Appendix A: -20 %). Each controller first converges at the nominal
20 Hz for ``settle_s``; the speed then ramps over 2 s (or steps) and holds. The
secondary path is either fixed at the nominal speed (``fixed``), re-evaluated from the
plant's model at the current rotor speed (``tracked``, the default), or identified online
by RLS with a 0.01 N m probe starting from the nominal model (``identified``).
``fundamental_attenuation_db[case][controller_mode]`` gives ``during``
(whole revolutions inside the ramp, or the 2 s after the step) and ``after`` (the last
10 revolutions), both against the passive EHA under the same speed schedule (FxLMS and
HHC with the managed offset, QPAllocator with its shaft constraint; see ``_controller``):
``20 log10(mean passive fundamental / mean controlled fundamental)`` over the window.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr.params import EHAParams
from experiments._common import (
    ExperimentConfig,
    Option,
    make_main,
    names,
    number,
    pyplot,
    save_figure,
    save_npz,
)

__all__ = ["run", "main", "CASES"]

#: case -> (kind, change, duration of the ramp [s])
CASES = {"ramp_-10pct": ("ramp", -0.10, 2.0), "ramp_-20pct": ("ramp", -0.20, 2.0),
         "step_+5pct": ("step", 0.05, 0.0)}


def _controller(name: str, mode: str) -> Any:
    import controllers as C

    if mode == "fixed":
        sp = C.SecondaryPath(track_speed=False)
    elif mode == "tracked":
        sp = C.SecondaryPath(track_speed=True)
    else:
        sp = C.SecondaryPath(identify="rls")
    if name == "qp":
        return C.QPAllocator(secondary_path=sp)
    cls = {"fxlms": C.FxLMS, "hhc": C.HHC}[name]
    # managed offset: with the fixed -1 N m the pump shaft unloads into the free play at
    # 15-16 Hz and FxLMS/HHC lose stability whatever the path (compare_controllers,
    # by_frequency["15"]), which would mask the secondary-path question studied here
    return cls(secondary_path=sp, offset="managed")


def _schedule(case: str, settle_s: float):
    from acsr.scenarios import SpeedRamp, SpeedStep

    kind, change, dur = CASES[case]
    if kind == "ramp":
        return SpeedRamp(change=change, start_s=settle_s, duration_s=dur), settle_s + dur
    return SpeedStep(change=change, time_s=settle_s), settle_s + 2.0


def _window_db(res: Any, passive: Any, t0: float, t1: float) -> float:
    from acsr import metrics as M

    fc = M.fundamental_per_revolution(res)
    fp = M.fundamental_per_revolution(passive)
    phase = res["rotor_phase"]
    rel = (phase - phase[0]) / (2 * math.pi)
    t = res.time
    n = min(fc.size, fp.size)
    # revolution r spans rel in [r, r+1): keep those entirely inside [t0, t1]
    start = np.array([t[np.searchsorted(rel, r)] for r in range(n)])
    end = np.array([t[min(np.searchsorted(rel, r + 1), len(t) - 1)] for r in range(n)])
    keep = (start >= t0) & (end <= t1)
    if not np.any(keep):
        return math.nan
    return float(20 * np.log10(np.mean(fp[:n][keep]) / np.mean(fc[:n][keep])))


def evaluate(case: str, name: str, mode: str, settle_s: float, hold_s: float,
             seed: int = 0, params: Any = None) -> dict[str, Any]:
    """One run (:func:`acsr.study.evaluate`): attenuation during and after the speed
    change, and diagnostics."""
    from acsr import Scenario, study
    from acsr import metrics as M

    plant = study.default_plant(20.0, params)
    sched, t_end_change = _schedule(case, settle_s)
    sc = Scenario(duration_s=t_end_change + hold_s, rotor_speed=sched, seed=seed)
    ctl = _controller(name, mode)
    r = study.evaluate(plant, ctl, sc)
    res, passive = r.result, r.passive
    if r.failed:
        nan = math.nan
        return {"during": nan, "after": nan, "before": nan, "fallback": bool(ctl.fallback),
                "peak_torque_nm": nan, "limit_active_at_end": bool(ctl.limit_active),
                "rms_torque_last_10_rev_nm": nan, "error": r.metrics["error"],
                "fundamental_per_revolution_n": [],
                "passive_fundamental_per_revolution_n":
                    M.fundamental_per_revolution(passive).tolist()}
    last10 = res.time[-1] - 10 / (20.0 * (1 + CASES[case][1]))
    return {
        "during": _window_db(res, passive, settle_s, t_end_change),
        "after": _window_db(res, passive, last10, res.time[-1] + 1e-9),
        "before": _window_db(res, passive, settle_s - 0.5, settle_s),
        "fallback": bool(ctl.fallback),
        "peak_torque_nm": float(np.max(np.abs(res["command"]))),
        # torque-limited at the end? (then the attenuation is the motor's, not the law's)
        "limit_active_at_end": bool(ctl.limit_active),
        "rms_torque_last_10_rev_nm": float(np.sqrt(np.mean(
            res["command"][res.time >= last10, 0] ** 2))),
        "fundamental_per_revolution_n": r.fundamental_per_revolution.tolist(),
        "passive_fundamental_per_revolution_n": M.fundamental_per_revolution(passive).tolist(),
    }


OPTIONS = (
    Option("cases", names(tuple(CASES)), f"speed changes (default {','.join(CASES)}; "
           "--quick ramp_-20pct)"),
    Option("controllers", names(("fxlms", "hhc", "qp")), "controllers (default fxlms,hhc,qp; "
           "--quick hhc)"),
    Option("modes", names(("fixed", "tracked", "identified")), "secondary-path modes "
           "(default fixed,tracked,identified; --quick fixed,tracked)"),
    Option("settle", number("s"), "convergence time before the change [s] (default 2; "
           "--quick 1)"),
    Option("hold", number("s"), "time after the change [s] (default 1; --quick 0.6)"),
)

NOTES = ("Appendix A's slowed rotor is -20 %; the thesis has no closed-loop "
         "numbers to compare, so no deviations are recorded. runs[case][...] "
         "says whether the torque limits (peak 6 N m, RMS 2.1 N m incl. the mean) "
         "were binding at the end: then the attenuation after the change is "
         "limited by the motor, not by the secondary-path estimate.")


def _figure(jobs: list[dict], results: list[dict], config: ExperimentConfig) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    ramp = [(j, r) for j, r in zip(jobs, results) if j["case"] == "ramp_-20pct"]
    for j, r in ramp:
        ax.semilogy(r["fundamental_per_revolution_n"], label=f"{j['name']} {j['mode']}")
    if ramp:
        ax.semilogy(ramp[0][1]["passive_fundamental_per_revolution_n"], "k--", label="passive")
    ax.set_xlabel("revolution")
    ax.set_ylabel("F_net fundamental [N]")
    ax.set_title("-20 % rotor speed ramp over 2 s")
    ax.legend(fontsize=7)
    save_figure(fig, config.directory, "rotor_speed")


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Run the rotor-speed study; return the summary."""
    quick = config.quick
    settle = config.opt("settle", 1.0 if quick else 2.0)
    hold = config.opt("hold", 0.6 if quick else 1.0)
    cases = config.opt("cases", ("ramp_-20pct",) if quick else tuple(CASES))
    ctls = config.opt("controllers", ("hhc",) if quick else ("fxlms", "hhc", "qp"))
    modes = config.opt("modes", ("fixed", "tracked") if quick
                       else ("fixed", "tracked", "identified"))
    jobs = [{"case": c, "name": n, "mode": m, "settle_s": settle, "hold_s": hold,
             "seed": config.seed, "params": config.params}
            for c in cases for n in ctls for m in modes]
    results = config.map(evaluate, jobs, desc="rotor_speed")
    att: dict[str, dict[str, Any]] = {}
    detail: dict[str, dict[str, Any]] = {}
    for j, r in zip(jobs, results):
        key = f"{j['name']}_{j['mode']}"
        att.setdefault(j["case"], {})[key] = {"during": r["during"], "after": r["after"],
                                              "before": r["before"]}
        detail.setdefault(j["case"], {})[key] = {k: r[k] for k in (
            "fallback", "peak_torque_nm", "limit_active_at_end", "rms_torque_last_10_rev_nm")}
    save_npz(config.directory / "rotor_speed.npz",
             **{f"{j['case']}__{j['name']}_{j['mode']}":
                np.asarray(r["fundamental_per_revolution_n"]) for j, r in zip(jobs, results)},
             **{f"{j['case']}__passive": np.asarray(r["passive_fundamental_per_revolution_n"])
                for j, r in zip(jobs, results)})
    _figure(jobs, results, config)
    return {
        "fundamental_attenuation_db": att,
        "runs": detail,
        "settle_s": settle,
        "hold_s": hold,
        "cases": {k: {"kind": v[0], "change": v[1], "ramp_duration_s": v[2]}
                  for k, v in CASES.items()},
        "deviations": [],
        "notes": NOTES,
    }


main = make_main(__name__, run, options=OPTIONS, params=EHAParams)

if __name__ == "__main__":
    raise SystemExit(main())

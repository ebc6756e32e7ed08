"""Rotor-speed ramps (-10/-20 % in 2 s), +5 % step: secondary path fixed, re-evaluated, identified.

Slowed-rotor flight (Appendix A: -20 %). Each controller first converges at the nominal
20 Hz for ``settle_s``; the speed then ramps over 2 s (or steps) and holds. The
secondary path is either fixed at the nominal speed (``fixed``), re-evaluated from the
plant's model at the current rotor speed (``tracked``, the default), or identified online
by RLS with a 0.01 N m probe starting from the nominal model (``identified``). ``fundamental_attenuation_db[case][controller_mode]`` gives ``during``
(whole revolutions inside the ramp, or the 2 s after the step) and ``after`` (the last
10 revolutions), both against the passive EHA under the same speed schedule (FxLMS and
HHC with the managed offset, QPAllocator with its shaft constraint; see ``_controller``):
``20 log10(mean passive fundamental / mean controlled fundamental)`` over the window.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from experiments._common import ExperimentConfig, make_main, pyplot, save_figure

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
             seed: int = 0) -> dict[str, Any]:
    """One run: attenuation during and after the speed change, and diagnostics."""
    from acsr import Scenario, simulate
    from acsr.loop import run_open_loop
    from plants import default_plant

    plant = default_plant()
    sched, t_end_change = _schedule(case, settle_s)
    sc = Scenario(duration_s=t_end_change + hold_s, rotor_speed=sched, seed=seed)
    passive = run_open_loop(plant, sc)
    ctl = _controller(name, mode)
    res = simulate(plant, ctl, sc)
    last10 = res.time[-1] - 10 / (20.0 * (1 + CASES[case][1]))
    out = {
        "during": _window_db(res, passive, settle_s, t_end_change),
        "after": _window_db(res, passive, last10, res.time[-1] + 1e-9),
        "before": _window_db(res, passive, settle_s - 0.5, settle_s),
        "fallback": bool(ctl.fallback),
        "peak_torque_nm": float(np.max(np.abs(res["command"]))),
        # torque-limited at the end? (then the attenuation is the motor's, not the law's)
        "limit_active_at_end": bool(ctl.limit_active),
        "rms_torque_last_10_rev_nm": float(np.sqrt(np.mean(
            res["command"][res.time >= last10, 0] ** 2))),
    }
    from acsr import metrics as M

    out["fundamental_per_revolution_n"] = M.fundamental_per_revolution(res).tolist()
    out["passive_fundamental_per_revolution_n"] = M.fundamental_per_revolution(passive).tolist()
    return out


def _importable_evaluate():
    """``evaluate`` from the importable module (not ``__main__``'s copy), for joblib."""
    from experiments.rotor_speed import evaluate as ev

    return ev


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Run the rotor-speed study; return the summary."""
    if config.quick:
        settle, hold = 1.0, 0.6
        jobs = [("ramp_-20pct", "hhc", "fixed"), ("ramp_-20pct", "hhc", "tracked")]
    else:
        settle, hold = 2.0, 1.0
        jobs = []
        for case in CASES:
            for name in ("fxlms", "hhc", "qp"):
                for mode in ("fixed", "tracked", "identified"):
                    jobs.append((case, name, mode))
    if config.quick:
        results = [evaluate(c, n, m, settle, hold, config.seed) for c, n, m in jobs]
    else:
        from joblib import Parallel, delayed
        from tqdm.auto import tqdm

        ev = _importable_evaluate()
        results = Parallel(n_jobs=2)(delayed(ev)(c, n, m, settle, hold, config.seed)
                                     for c, n, m in tqdm(jobs, desc="rotor_speed",
                                                         disable=not config.progress))
    att: dict[str, dict[str, Any]] = {}
    detail: dict[str, dict[str, Any]] = {}
    for (case, name, mode), r in zip(jobs, results):
        key = f"{name}_{mode}"
        att.setdefault(case, {})[key] = {"during": r["during"], "after": r["after"],
                                         "before": r["before"]}
        detail.setdefault(case, {})[key] = {k: r[k] for k in (
            "fallback", "peak_torque_nm", "limit_active_at_end", "rms_torque_last_10_rev_nm")}
    np.savez(config.directory / "rotor_speed.npz",
             **{f"{c}__{n}_{m}": np.asarray(r["fundamental_per_revolution_n"])
                for (c, n, m), r in zip(jobs, results)},
             **{f"{c}__passive": np.asarray(r["passive_fundamental_per_revolution_n"])
                for (c, n, m), r in zip(jobs, results)})
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.8))
    for (c, n, m), r in zip(jobs, results):
        if c == "ramp_-20pct":
            ax.semilogy(r["fundamental_per_revolution_n"], label=f"{n} {m}")
    p = [r for (c, _, _), r in zip(jobs, results) if c == "ramp_-20pct"][0]
    ax.semilogy(p["passive_fundamental_per_revolution_n"], "k--", label="passive")
    ax.set_xlabel("revolution")
    ax.set_ylabel("F_net fundamental [N]")
    ax.set_title("-20 % rotor speed ramp over 2 s")
    ax.legend(fontsize=7)
    save_figure(fig, config.directory, "rotor_speed")
    return {
        "fundamental_attenuation_db": att,
        "runs": detail,
        "settle_s": settle,
        "hold_s": hold,
        "cases": {k: {"kind": v[0], "change": v[1], "ramp_duration_s": v[2]}
                  for k, v in CASES.items()},
        "deviations": [],
        "notes": ("Appendix A's slowed rotor is -20 %; the thesis has no closed-loop "
                  "numbers to compare, so no deviations are recorded. runs[case][...] "
                  "says whether the torque limits (peak 6 N m, RMS 2.1 N m incl. the mean) "
                  "were binding at the end: then the attenuation after the change is "
                  "limited by the motor, not by the secondary-path estimate."),
    }


main = make_main(__name__, run)

if __name__ == "__main__":
    raise SystemExit(main())

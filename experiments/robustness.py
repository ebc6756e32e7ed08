"""Secondary-path phase (-120..120 deg) and gain (x0.5..x2) errors: where FxLMS and HHC converge.

Each run is the default scenario at 20 Hz on the proof-of-concept ResonantEHA with the
controller's defaults and the managed offset (so that the gear-pump free play does not
confound the adaptation question), its secondary-path estimate deliberately corrupted:
``T_hat = g e^{i D} T`` (:class:`controllers.SecondaryPath` ``gain_factor``,
``phase_offset_deg``). A run is **stable** when the divergence watchdog did not trip,
the mean per-revolution fundamental over the last 10 revolutions is at least 10 dB below
the passive EHA's (a weight vector held at the torque limits in a wrong direction can sit
a few dB below passive without converging) and it is not growing (last 10 revolutions at
most 1 dB above the 10 before), or it is 40 dB or more below passive (a converged floor,
where the per-revolution amplitude is numerical noise).
The phase grid is refined by bisection at each sign's first stable/unstable pair;
``*_max_stable_phase_error_deg`` is the largest ``|D|`` for which every error in
``[-D, D]`` is stable (the smaller of the two sides).

Theory (quasi-static plant, averaged adaptation): the classical FxLMS/gradient bound is
90 deg (``Re{conj(T_hat) T} > 0``). The implemented laws have smaller bounds, derived in
their docstrings and measured here on the quasi-static harmonic plant as well
(``quasi_static``): HHC with relaxation ``a`` multiplies the error by ``1 - a e^{iD}`` per
update, stable for ``|D| < arccos(a/2)`` = 75.5 deg at ``a = 0.5`` (less with the
estimator's lag at 2 revolutions per update); FxLMS with the estimator's phasors (time
constant ``tau`` = 1 rev, step ``alpha`` = 0.25/rev) has the loop ``tau s^2 + s + alpha
e^{iD}``, stable for ``cos D > tau alpha sin^2 D``: 76.3 deg.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from experiments._common import ExperimentConfig, make_main, pyplot, save_figure

__all__ = ["run", "main", "evaluate", "theory"]

NAMES = ("fxlms", "hhc")


def theory() -> dict[str, float]:
    """Quasi-static stability bounds of the default laws [deg] (module docstring)."""
    ta = 1.0 * 0.25
    c = (-1.0 + math.sqrt(1.0 + 4.0 * ta * ta)) / (2.0 * ta)  # ta c^2 + c - ta = 0
    return {"classical_gradient_deg": 90.0,
            "fxlms_estimator_lag_deg": math.degrees(math.acos(c)),
            "hhc_relaxation_0p5_deg": math.degrees(math.acos(0.25))}


def _controller(name: str, phase_deg: float, gain: float, offset: str = "managed") -> Any:
    import controllers as C

    sp = C.SecondaryPath(phase_offset_deg=phase_deg, gain_factor=gain)
    cls = {"fxlms": C.FxLMS, "hhc": C.HHC}[name]
    return cls(secondary_path=sp, offset=offset)


def evaluate(name: str, phase_deg: float, gain: float, duration_s: float,
             seed: int = 0) -> dict[str, Any]:
    """One run on the nonlinear EHA: stable flag, attenuation [dB], fallback."""
    from acsr import Scenario, simulate
    from acsr import metrics as M
    from acsr.loop import run_open_loop
    from plants import default_plant

    plant = default_plant()
    sc = Scenario(duration_s=duration_s, seed=seed)
    passive = run_open_loop(plant, sc)
    ctl = _controller(name, phase_deg, gain)
    res = simulate(plant, ctl, sc)
    # per-revolution amplitudes: a weight vector circling at the torque limit would
    # average out of a 10-revolution DFT and look attenuated
    f = M.fundamental_per_revolution(res)
    fp = M.fundamental_per_revolution(passive)
    att = float(20 * np.log10(np.mean(fp[-10:]) / np.mean(f[-10:])))
    growth_db = float(20 * np.log10(np.mean(f[-10:]) / np.mean(f[-20:-10])))
    # converged to a deep floor (>= 40 dB: the per-revolution amplitude there is
    # numerical noise), or clearly attenuating and not growing
    stable = (not ctl.fallback) and (att >= 40.0 or (att >= 10.0 and growth_db <= 1.0))
    return {"phase_deg": phase_deg, "gain": gain, "attenuation_db": att,
            "growth_last_10_rev_db": growth_db, "fallback": bool(ctl.fallback),
            "stable": stable}


@functools.lru_cache(maxsize=1)
def _quasi_static_plant() -> tuple[np.ndarray, np.ndarray]:
    """The EHA's model path T (orders 1..5 at 20 Hz) and its passive F_net harmonics d
    [N] from a 1 s passive run of the default scenario, as cosine phasors (the
    controllers' convention: a sin(theta + p) = Re{a e^(i(p - pi/2)) e^(i theta)})."""
    from acsr import Scenario, simulate
    from plants import ResonantEHA

    plant = ResonantEHA.proof_of_concept()
    T = plant.secondary_path(20.0 * np.arange(1, 6))[:, 0, 0]
    h = simulate(plant, None, Scenario(duration_s=1.0)).harmonics("F_net", n=5,
                                                                   last_revolutions=10)
    d = np.asarray(h.amplitude) * np.exp(1j * (np.asarray(h.phase) - np.pi / 2))
    return T, d


def _quasi_static(name: str, phase_deg: float) -> bool:
    """Stable on the quasi-static harmonic plant with the EHA's path (fast)."""
    from controllers import simulate_quasi_static

    T, d = _quasi_static_plant()
    # fixed offset: the adaptation law alone, before the managed limits bind
    ctl = _controller(name, phase_deg, 1.0, offset="fixed")
    out = simulate_quasi_static(ctl, T, d, revolutions=80)
    r = out["residual"]
    return (not ctl.fallback) and r[-1] < 0.5 * r[0]


def model_phase_error(duration_s: float, seed: int = 0) -> dict[str, Any]:
    """Phase of the plant model's path relative to the path identified online on the
    nonlinear EHA (HHC, managed offset, RLS from the model prior) [deg], per harmonic:
    the error the deliberate ``D`` adds to."""
    import controllers as C
    from acsr import Scenario, simulate
    from plants import default_plant

    plant = default_plant()
    sp = C.SecondaryPath(identify="rls")
    ctl = C.HHC(secondary_path=sp, offset="managed")
    simulate(plant, ctl, Scenario(duration_s=duration_s, seed=seed))
    w = 2 * math.pi * 20.0
    model = C.SecondaryPath(track_speed=False)
    model.reset(ctl.info)
    from controllers import zoh_factor

    t_model = model.matrix(w)[:, 0, 0] * zoh_factor(20.0 * ctl.orders, ctl.fs)
    t_id = sp.matrix(w)[:, 0, 0]
    return {"orders": [1, 2, 3, 4, 5],
            "model_minus_identified_deg": np.degrees(np.angle(t_model / t_id)).tolist(),
            "model_over_identified_gain": np.abs(t_model / t_id).tolist()}


def _bisect(fn, lo: float, hi: float, n: int) -> tuple[float, float]:
    """``fn(lo)`` True (stable), ``fn(hi)`` False; narrow the bracket ``n`` times."""
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        if fn(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi


def _importable_evaluate():
    """``evaluate`` from the importable module (not ``__main__``'s copy), for joblib."""
    from experiments.robustness import evaluate as ev

    return ev


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Run the sweep; return the summary."""
    from joblib import Parallel, delayed

    quick = config.quick
    dur = 1.5 if quick else 6.0
    phases = [-100.0, 0.0, 60.0, 100.0] if quick else list(np.arange(-120.0, 121.0, 15.0))
    gains = [2.0] if quick else [0.5, 0.71, 1.0, 1.41, 2.0]
    n_bisect = 1 if quick else 3
    names = NAMES
    jobs = [(n, p, 1.0) for n in names for p in phases] + \
           [(n, 0.0, g) for n in names for g in gains if g != 1.0]
    par = Parallel(n_jobs=1 if quick else 2)
    if quick:
        results = [evaluate(n, p, g, dur, config.seed) for n, p, g in jobs]
    else:
        from tqdm.auto import tqdm

        ev = _importable_evaluate()
        results = par(delayed(ev)(n, p, g, dur, config.seed)
                      for n, p, g in tqdm(jobs, desc="robustness", disable=not config.progress))
    grid = {n: {"phase_deg": [], "attenuation_db": [], "stable": [], "fallback": []}
            for n in names}
    gain_table = {n: {} for n in names}
    for (n, p, g), r in zip(jobs, results):
        if g == 1.0:
            for k in ("phase_deg", "attenuation_db", "stable", "fallback"):
                grid[n][k].append(r[k])
        else:
            gain_table[n][f"{g:g}"] = {"attenuation_db": r["attenuation_db"],
                                       "stable": r["stable"]}
    for n in names:
        i0 = grid[n]["phase_deg"].index(0.0)
        gain_table[n]["1"] = {"attenuation_db": grid[n]["attenuation_db"][i0],
                              "stable": grid[n]["stable"][i0]}
    boundaries: dict[str, dict[str, Any]] = {}
    for n in names:
        ph, st = grid[n]["phase_deg"], grid[n]["stable"]
        i0 = ph.index(0.0)
        side = {}
        for sign, rng in (("positive", range(i0, len(ph))), ("negative", range(i0, -1, -1))):
            idx = list(rng)
            last = idx[0]
            first_bad = None
            for i in idx[1:]:
                if st[i]:
                    last = i
                else:
                    first_bad = i
                    break
            if not st[idx[0]]:
                side[sign] = {"stable_deg": 0.0, "unstable_deg": 0.0}
            elif first_bad is None:
                side[sign] = {"stable_deg": abs(ph[last]), "unstable_deg": None}
            else:
                lo, hi = abs(ph[last]), abs(ph[first_bad])
                s = 1.0 if sign == "positive" else -1.0
                lo, hi = _bisect(lambda a: evaluate(n, s * a, 1.0, dur, config.seed)["stable"],
                                 lo, hi, n_bisect)
                side[sign] = {"stable_deg": lo, "unstable_deg": hi}
        boundaries[n] = side
    qs = {}
    model_err = model_phase_error(1.5 if quick else 4.0, config.seed)
    if not quick:
        for n in names:
            lo, hi = _bisect(lambda a: _quasi_static(n, a), 45.0, 100.0, 5)
            qs[n] = {"stable_deg": lo, "unstable_deg": hi}

    def max_stable(n: str) -> float:
        return float(min(boundaries[n]["positive"]["stable_deg"],
                         boundaries[n]["negative"]["stable_deg"]))

    summary: dict[str, Any] = {
        "fxlms_max_stable_phase_error_deg": max_stable("fxlms"),
        "hhc_max_stable_phase_error_deg": max_stable("hhc"),
        "boundaries": boundaries,
        "phase_grid": grid,
        "gain_error": gain_table,
        "quasi_static": qs,
        "model_phase_error": model_err,
        "theory_deg": theory(),
        "duration_s": dur,
        "criterion": "watchdog not tripped, and the mean per-revolution fundamental of the "
                     "last 10 revolutions either >= 40 dB below passive, or >= 10 dB below "
                     "and not growing (last 10 revolutions <= +1 dB over the 10 before)",
    }
    devs = []
    for n in names:
        v = max_stable(n)
        rel = abs(v - 90.0) / 90.0
        if rel > 0.05:
            devs.append({"key": f"{n}_max_stable_phase_error_deg", "computed": v,
                         "thesis": 90.0, "relative_difference": rel,
                         "reason": "90 deg is the averaged bound of a gradient law with no lag; "
                                   "the estimator's one-revolution lag (FxLMS), the finite "
                                   "relaxation 0.5 (HHC, arccos(0.25) = 75.5 deg) and the "
                                   "plant's own transient between updates lower it "
                                   "(theory_deg, quasi_static)"})
    summary["deviations"] = devs
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for n in names:
        ax.plot(grid[n]["phase_deg"], grid[n]["attenuation_db"], "o-", label=n)
    ax.axvline(90, color="k", ls=":")
    ax.axvline(-90, color="k", ls=":")
    ax.set_xlabel("secondary-path phase error [deg]")
    ax.set_ylabel("fundamental attenuation [dB]")
    ax.legend()
    save_figure(fig, config.directory, "robustness")
    np.savez(config.directory / "robustness.npz",
             **{f"{n}_{k}": np.asarray(v, float) for n in names for k, v in grid[n].items()})
    return summary


main = make_main(__name__, run)

if __name__ == "__main__":
    raise SystemExit(main())

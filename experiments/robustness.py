"""Secondary-path phase (-120..120 deg) and gain (x0.5..x2) errors: where FxLMS and HHC converge.

Each run is the default scenario at 20 Hz on the proof-of-concept ResonantEHA with the
controller's defaults, among them the shaft-torque offset (so that the gear-pump free play
does not confound the adaptation question), its secondary-path estimate deliberately corrupted:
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

from acsr.params import EHAParams
from experiments._common import (
    ExperimentConfig,
    Option,
    check_record,
    deviation,
    floats,
    make_main,
    names,
    number,
    pyplot,
    save_figure,
    save_npz,
)

__all__ = ["run", "main", "evaluate", "theory"]

NAMES = ("fxlms", "hhc")


def theory() -> dict[str, float]:
    """Quasi-static stability bounds of the default laws [deg] (module docstring)."""
    ta = 1.0 * 0.25
    c = (-1.0 + math.sqrt(1.0 + 4.0 * ta * ta)) / (2.0 * ta)  # ta c^2 + c - ta = 0
    return {"classical_gradient_deg": 90.0,
            "fxlms_estimator_lag_deg": math.degrees(math.acos(c)),
            "hhc_relaxation_0p5_deg": math.degrees(math.acos(0.25))}


def _controller(name: str, phase_deg: float, gain: float, offset: str = "shaft") -> Any:
    import controllers as C

    sp = C.SecondaryPath(phase_offset_deg=phase_deg, gain_factor=gain)
    cls = {"fxlms": C.FxLMS, "hhc": C.HHC}[name]
    ctl = cls(secondary_path=sp, offset=offset)
    # the boundary of the adaptation law itself: a fallback is final here (the default
    # supervisor would re-identify the path and re-engage, which hides the boundary)
    ctl.supervisor = C.Supervisor(reengage=False)
    return ctl


def evaluate(name: str, phase_deg: float, gain: float, duration_s: float,
             seed: int = 0, frequency_hz: float = 20.0, params: Any = None) -> dict[str, Any]:
    """One run on the nonlinear EHA (:func:`acsr.study.evaluate`): stable flag,
    attenuation [dB], fallback."""
    from acsr import Scenario, study
    from acsr import metrics as M

    plant = study.default_plant(frequency_hz, params)
    sc = Scenario(frequency_hz=frequency_hz, duration_s=duration_s, seed=seed)
    ctl = _controller(name, phase_deg, gain)
    r = study.evaluate(plant, ctl, sc)
    if r.failed:
        return {"phase_deg": phase_deg, "gain": gain, "attenuation_db": math.nan,
                "growth_last_10_rev_db": math.nan, "fallback": bool(ctl.fallback),
                "stable": False, "error": r.metrics["error"]}
    # per-revolution amplitudes: a weight vector circling at the torque limit would
    # average out of a 10-revolution DFT and look attenuated
    f = r.fundamental_per_revolution
    fp = M.fundamental_per_revolution(r.passive)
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


OPTIONS = (
    Option("controllers", names(NAMES), "controllers (default fxlms,hhc)"),
    Option("phase_errors_deg", floats("deg", "finite"), "secondary-path phase errors of "
           "the grid [deg], must include 0 (default -120..120 step 15; --quick "
           "-100,0,60,100)"),
    Option("gains", floats("-"), "secondary-path gain errors at 0 deg [-] (default "
           "0.5,0.71,1,1.41,2; --quick 2)"),
    Option("frequency", number("Hz"), "rotor frequency [Hz] (default 20)"),
    Option("duration", number("s"), "record length [s] (default 6; --quick 1.5)"),
)

CRITERION = ("watchdog not tripped, and the mean per-revolution fundamental of the "
             "last 10 revolutions either >= 40 dB below passive, or >= 10 dB below "
             "and not growing (last 10 revolutions <= +1 dB over the 10 before)")


def _boundary(ph: list[float], st: list[bool], stable_at) -> dict[str, Any]:
    """Each side's last stable / first unstable phase error of the grid, refined by
    bisection with ``stable_at(signed_deg) -> bool`` (``None``: no refinement)."""
    i0 = ph.index(0.0)
    side = {}
    for sign, rng in (("positive", range(i0, len(ph))), ("negative", range(i0, -1, -1))):
        idx = list(rng)
        last, first_bad = idx[0], None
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
            s = 1.0 if sign == "positive" else -1.0
            lo, hi = stable_at(s, abs(ph[last]), abs(ph[first_bad]))
            side[sign] = {"stable_deg": lo, "unstable_deg": hi}
    return side


def _deviations(max_stable: dict[str, float]) -> list[dict[str, Any]]:
    out = []
    for n, v in max_stable.items():
        d = deviation(f"{n}_max_stable_phase_error_deg", v, 90.0,
                      "90 deg is the averaged bound of a gradient law with no lag; the "
                      "estimator's one-revolution lag (FxLMS), the finite relaxation 0.5 "
                      "(HHC, arccos(0.25) = 75.5 deg) and the plant's own transient between "
                      "updates lower it (theory_deg, quasi_static)")
        if d is not None:
            out.append(d)
    return out


def _figure(grid: dict[str, dict], config: ExperimentConfig) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for n, g in grid.items():
        ax.plot(g["phase_deg"], g["attenuation_db"], "o-", label=n)
    ax.axvline(90, color="k", ls=":")
    ax.axvline(-90, color="k", ls=":")
    ax.set_xlabel("secondary-path phase error [deg]")
    ax.set_ylabel("fundamental attenuation [dB]")
    ax.legend()
    save_figure(fig, config.directory, "robustness")


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Run the sweep; return the summary."""
    quick = config.quick
    dur = config.opt("duration", 1.5 if quick else 6.0)
    freq = config.opt("frequency", 20.0)
    phases = list(config.opt("phase_errors_deg", [-100.0, 0.0, 60.0, 100.0] if quick
                             else list(np.arange(-120.0, 121.0, 15.0))))
    if 0.0 not in phases:
        raise ValueError(f"--phase-errors-deg {phases}: the grid must include 0 deg")
    phases = sorted(phases)
    gains = config.opt("gains", [2.0] if quick else [0.5, 0.71, 1.0, 1.41, 2.0])
    n_bisect = 1 if quick else 3
    names_ = [n for n in NAMES if n in config.opt("controllers", NAMES)]
    common = {"duration_s": dur, "seed": config.seed, "frequency_hz": freq,
              "params": config.params}
    jobs = ([{"name": n, "phase_deg": float(p), "gain": 1.0, **common}
             for n in names_ for p in phases]
            + [{"name": n, "phase_deg": 0.0, "gain": float(g), **common}
               for n in names_ for g in gains if g != 1.0])
    results = config.map(evaluate, jobs, desc="robustness")
    grid = {n: {"phase_deg": [], "attenuation_db": [], "stable": [], "fallback": []}
            for n in names_}
    gain_table: dict[str, dict] = {n: {} for n in names_}
    for j, r in zip(jobs, results):
        if j["gain"] == 1.0:
            for k in ("phase_deg", "attenuation_db", "stable", "fallback"):
                grid[j["name"]][k].append(r[k])
        else:
            gain_table[j["name"]][f"{j['gain']:g}"] = {"attenuation_db": r["attenuation_db"],
                                                      "stable": r["stable"]}
    boundaries = {}
    for n in names_:
        i0 = grid[n]["phase_deg"].index(0.0)
        gain_table[n]["1"] = {"attenuation_db": grid[n]["attenuation_db"][i0],
                              "stable": grid[n]["stable"][i0]}

        def stable_at(sign: float, lo: float, hi: float, n: str = n) -> tuple[float, float]:
            return _bisect(lambda a: evaluate(n, sign * a, 1.0, **common)["stable"], lo, hi,
                           n_bisect)

        boundaries[n] = _boundary(grid[n]["phase_deg"], grid[n]["stable"], stable_at)
    qs = {} if quick else {n: dict(zip(("stable_deg", "unstable_deg"),
                                       _bisect(lambda a, n=n: _quasi_static(n, a),
                                               45.0, 100.0, 5))) for n in names_}
    max_stable = {n: float(min(boundaries[n]["positive"]["stable_deg"],
                               boundaries[n]["negative"]["stable_deg"])) for n in names_}
    summary: dict[str, Any] = {
        **{f"{n}_max_stable_phase_error_deg": v for n, v in max_stable.items()},
        "boundaries": boundaries,
        "phase_grid": grid,
        "gain_error": gain_table,
        "quasi_static": qs,
        "model_phase_error": model_phase_error(1.5 if quick else 4.0, config.seed),
        "theory_deg": theory(),
        "duration_s": dur,
        "frequency_hz": freq,
        "criterion": CRITERION,
        "deviations": _deviations(max_stable),
    }
    _figure(grid, config)
    save_npz(config.directory / "robustness.npz",
             **{f"{n}_{k}": np.asarray(v, float) for n in names_ for k, v in grid[n].items()})
    return summary


def check(config: ExperimentConfig) -> None:
    """Before anything is written: ``--frequency`` with orders 1-5 below the 2 kHz loop's
    Nyquist, ``--duration`` holding the metrics' 10 revolutions, and a phase grid with 0
    deg (the reference every margin is read from)."""
    check_record([config.opt("frequency", 20.0)], config.opt("duration", None), 2000.0,
                 option="--frequency")
    phases = config.opt("phase_errors_deg", None)
    if phases is not None and 0.0 not in phases:
        raise ValueError(f"--phase-errors-deg {','.join(f'{p:g}' for p in phases)} [deg]: "
                         "the grid must include 0 deg")


main = make_main(__name__, run, options=OPTIONS, params=EHAParams, check=check)

if __name__ == "__main__":
    raise SystemExit(main())

"""Passive, manual search, FxLMS, Kalman+HHC and QPAllocator on the nonlinear EHA, 10-25 Hz.

Every controller runs with its no-argument defaults (no tuning per case) on
:class:`plants.ResonantEHA.proof_of_concept` driven by the thesis's test
(:class:`acsr.Scenario`: 0.18 mm, 2nd..5th input harmonics at 4/3/2/1 %). Two offset
cases: ``fixed_offset`` (the thesis's constant -1 N m mean torque, Section 6.2) and
``managed_offset`` (FxLMS/HHC: the smallest mean that keeps the command from reversing;
QPAllocator: the mean as a decision variable with the pump-shaft non-reversing
constraint); ``noisy`` repeats the adaptive defaults at 20 Hz with ``NOISE_N`` of white
load-cell noise (the default scenario is noise-free, where HHC and QPAllocator keep
converging geometrically to some 1e-8 of the passive fundamental; the few jumps at that
level are the same at rtol 1e-8, so they belong to the model, not to the integrator).
``controllers`` holds each controller's default configuration at 20 Hz
(FxLMS/HHC: managed offset; QPAllocator: constraint on; passive and manual search: the
fixed -1 N m of the thesis), ``by_frequency`` the same at 10, 15 and 25 Hz.
At 25 Hz the passive EHA and the manual search leave the pump shaft reversing through its
free play every cycle; those runs are chaotic (the compiled integrator at rtol 1e-6 or
1e-7 and a DOP853 rtol 1e-10 reference part by 11-13 % of the F_net fluctuation within
0.3 s, and their 10-revolution figures move by tens of per cent with any change of step
placement), so read them as orders of magnitude; the adaptive
controllers keep the shaft loaded and are not affected.
``targets`` checks the issue's figures for the best adaptive controller (the one meeting
the most of them, then the smallest RMS ratio, then the deepest fundamental) and
``targets_by_controller`` for each. ``fxlms_leakage_tradeoff`` runs FxLMS at 20 Hz with
other leakages: the leakage sets its residual floor and so how soon the 1 dB band about
the final value is reached (HHC and QPAllocator have no floor in the noise-free case:
they keep converging geometrically, so that band is never reached within a record).

The QPAllocator's pump-shaft torque prediction ``tau_k = A_k z_k + B_k T_k`` comes from
the plant's linearisation about the -1 N m equilibrium, with the Coulomb frictions by
their describing functions for the scenario's motion (:func:`shaft_torque_model`);
:func:`identify_shaft_torque_model` (two open-loop runs, what a rig with a shaft-torque
transducer would do) is the alternative. ``shaft_model_check`` compares both with the
simulated shaft torque; see :func:`default_plant` for why the linearised one is used.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr import study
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
from plants import ShaftModelPlant, identify_shaft_torque_model, shaft_torque_model

__all__ = ["run", "main", "shaft_torque_model", "ShaftModelPlant", "evaluate",
           "make_controller", "CONTROLLERS", "TARGETS"]

CONTROLLERS = ("passive", "manual_search", "fxlms", "hhc", "qp")
#: Load-cell noise of the ``noisy`` case [N] (std, white, seeded). The thesis gives no
#: figure; 10 N is about 0.7 % of the passive fundamental at 20 Hz (an assumption).
NOISE_N = 10.0
FREQUENCIES_HZ = (10.0, 15.0, 25.0)

#: Issue 4, "What it must reach" (20 Hz, default scenario, best adaptive controller).
TARGETS = {
    "fundamental_attenuation_db": (">=", 30.0),
    "harmonic_attenuation_db_each": (">=", 15.0),
    "rms_ratio_vs_baseline": ("<=", 1.0 / 8.0),
    "convergence_revolutions": ("<=", 30.0),
    "peak_torque_nm": ("<=", 6.0),
    "rms_torque_nm": ("<=", 2.1),
}


# --------------------------------------------------------------------------------------
# controllers and metrics
# --------------------------------------------------------------------------------------
def make_controller(name: str, case: str = "default", **kwargs: Any) -> Any:
    """Controller ``name`` with its defaults; ``case`` = "default", "fixed_offset",
    "managed_offset" or "noisy" selects only the mean-torque handling ("noisy": the
    defaults, with ``NOISE_N`` of measurement noise in the scenario). ``kwargs`` go to
    the constructor (the leakage trade-off only; the comparison itself uses none)."""
    import controllers as C

    if name in ("passive", "manual_search"):
        return None
    fixed = case == "fixed_offset"
    if name == "fxlms":
        return C.FxLMS(offset="fixed", **kwargs) if fixed else C.FxLMS(**kwargs)
    if name == "hhc":
        return C.HHC(offset="fixed", **kwargs) if fixed else C.HHC(**kwargs)
    if name == "qp":
        return C.QPAllocator(non_reversing=(case != "fixed_offset"), **kwargs)
    raise ValueError(f"unknown controller {name!r}; one of {CONTROLLERS}")


#: Keys of each run's entry in the summary (the study metrics in the layout this
#: experiment's summaries have always had; acsr.study.METRICS gives units and meanings).
RUN_KEYS = ("fundamental_attenuation_db", "convergence_revolutions_30db",
            "fundamental_spread_last_10_rev_db", "fundamental_n", "rms_n",
            "rms_ratio_vs_baseline", "rms_ratio_vs_passive", "convergence_revolutions",
            "peak_torque_nm", "rms_torque_nm", "mean_torque_nm", "torque_reversals",
            "torque_reversals_whole_record", "min_abs_shaft_torque_last_10_rev_nm",
            "shaft_unloaded_fraction", "mean_electrical_power_w", "failed", "error")


def _entry(metrics: dict[str, Any]) -> dict[str, Any]:
    from acsr.study import legacy_layout

    out = {k: metrics[k] for k in RUN_KEYS}
    out.update(legacy_layout(metrics))
    return out


def evaluate(name: str, frequency_hz: float, duration_s: float, case: str = "default",
             quick: bool = False, seed: int = 0, plant: Any = None,
             scenario_kwargs: dict[str, Any] | None = None,
             controller_kwargs: dict[str, Any] | None = None,
             model_plant: Any = None, params: Any = None) -> dict[str, Any]:
    """Run one controller (and the passive reference) at one frequency; metrics dict
    (:func:`acsr.study.evaluate`, with ``plant`` the true plant, default
    :func:`default_plant`, and ``model_plant`` the one the controller is designed on,
    default ``plant``).

    ``convergence_revolutions`` of the manual search is the plant time its trials took
    [rev] (each trial run to steady state, Section 6.2).
    """
    from acsr import Scenario
    from acsr import metrics as M
    from acsr.loop import run_open_loop

    plant = study.default_plant(frequency_hz, params) if plant is None else plant
    kw = dict(scenario_kwargs or {})
    if case == "noisy":
        kw.setdefault("noise", NOISE_N)
    sc = Scenario(frequency_hz=frequency_hz, duration_s=duration_s, seed=seed, **kw)
    passive = run_open_loop(plant, sc)
    extra: dict[str, Any] = {}
    if name == "manual_search":
        from controllers.manual_search import SearchSettings, manual_search, sinusoid_commands

        settings = SearchSettings(settle_revolutions=4, measure_revolutions=2,
                                  warmup_revolutions=4, max_rounds=2) if quick \
            else SearchSettings()
        outcome, _, _ = manual_search(plant, sc, settings)
        n = sc.n_samples(2000.0)
        cmd, _, _ = sinusoid_commands(sc, 0.0, n, 2000.0, outcome.magnitude_nm,
                                      outcome.phase_rad)
        res = run_open_loop(plant, sc, cmd)
        metrics = study.measure(res, passive, sc, convergence_revolutions=outcome.plant_seconds
                                * frequency_hz)
        per_rev = M.fundamental_per_revolution(res)
        extra = {"magnitude_nm": outcome.magnitude_nm, "phase_deg": outcome.phase_deg,
                 "trials": len(outcome.trials)}
    else:
        ctl = None if name == "passive" else make_controller(name, case,
                                                             **(controller_kwargs or {}))
        r = study.evaluate(plant, ctl, sc, model_plant, passive=passive)
        metrics, per_rev = r.metrics, r.fundamental_per_revolution
        if ctl is not None:
            extra = {"fallback": metrics["fallback"],
                     "fallback_reason": ctl.fallback_reason}
        if name == "qp":
            extra.update({"solver_failures": ctl.n_solver_failures,
                          "median_solve_ms": float(np.median(ctl.solve_times_ms))
                          if ctl.solve_times_ms else math.nan,
                          "shaft_model": ctl.shaft_model_used,
                          "max_shaft_slack_nm": max([u["shaft_slack_nm"]
                                                     for u in ctl.update_log] or [0.0])})
    out = _entry(metrics)
    out.update(extra)
    out["fundamental_per_revolution_n"] = np.asarray(per_rev).tolist()
    return out


def _job(name: str, frequency_hz: float, duration_s: float, case: str, config: Any,
         controller_kwargs: dict[str, Any] | None = None, params: Any = None
         ) -> dict[str, Any]:
    """One run of :func:`evaluate`, by keyword."""
    return {"name": name, "frequency_hz": frequency_hz, "duration_s": duration_s,
            "case": case, "quick": config.quick, "seed": config.seed,
            "controller_kwargs": controller_kwargs, "params": params}


def _n_met(metrics: dict[str, Any], qp: dict[str, Any] | None) -> int:
    return sum(v["met"] for k, v in _targets(metrics, qp).items() if k != "qp_torque_reversals")


def _targets(best: dict[str, Any], qp: dict[str, Any] | None) -> dict[str, Any]:
    out = {}
    for key, (op, lim) in TARGETS.items():
        if key == "harmonic_attenuation_db_each":
            val = min(best["harmonic_attenuation_db"].values())
        else:
            val = best[key]
        met = val >= lim if op == ">=" else val <= lim
        out[key] = {"target": f"{op} {lim}", "measured": val, "met": bool(met)}
        if key == "convergence_revolutions" and not met:
            out[key]["reason"] = (
                f"the per-revolution fundamental, {best['fundamental_attenuation_db']:.0f} dB "
                f"below passive at the end, still varies by "
                f"{best['fundamental_spread_last_10_rev_db']:.1f} dB over the last 10 "
                f"revolutions, so a 1 dB band about the final value is entered late or "
                f"never; it stays >= 30 dB below passive from revolution "
                f"{best['convergence_revolutions_30db']:g} on")
    if qp is not None:  # None: the QPAllocator was not run (--controllers)
        out["qp_torque_reversals"] = {"target": "== 0", "measured": qp["torque_reversals"],
                                      "met": qp["torque_reversals"] == 0}
    return out


#: The study's command-line options (``acsr run compare_controllers --help``).
OPTIONS = (
    Option("frequencies", floats("Hz"), "by_frequency rotor frequencies [Hz] "
           "(default 10,15,25; --quick 15)"),
    Option("controllers", names(CONTROLLERS), "controllers at 20 Hz and in by_frequency "
           f"(default {','.join(CONTROLLERS)}; --quick without manual_search in by_frequency)"),
    Option("duration", number("s"), "record length of every run [s] (default 4; --quick 1)"),
    Option("leakages", floats("1/rev"), "FxLMS leakages of fxlms_leakage_tradeoff besides "
           "the default [1/rev] (default 1e-4,5e-4,8e-3; --quick 1e-4)"),
)
ADAPTIVE = ("fxlms", "hhc", "qp")


def _cases(config: ExperimentConfig, dur: float) -> tuple[list[dict], list[dict], tuple]:
    """The runs as data: (comparison jobs, leakage jobs, by_frequency frequencies)."""
    quick = config.quick
    chosen = config.opt("controllers", CONTROLLERS)
    main_names = [n for n in CONTROLLERS if n in chosen]
    if quick and "manual_search" in main_names:  # --quick: the search last (it is slow)
        main_names = [n for n in main_names if n != "manual_search"] + ["manual_search"]
    freq_names = [n for n in main_names if not (quick and n == "manual_search")]
    freqs = tuple(config.opt("frequencies", (15.0,) if quick else FREQUENCIES_HZ))
    p = config.params
    jobs = [_job(n, 20.0, dur, "default", config, params=p) for n in main_names]
    jobs += [_job(n, 20.0, dur, case, config, params=p)
             for case in ("fixed_offset", "managed_offset", "noisy")
             for n in ADAPTIVE if n in chosen]
    jobs += [_job(n, f, dur, "default", config, params=p) for f in freqs for n in freq_names]
    leaks = config.opt("leakages", (1e-4,) if quick else (1e-4, 5e-4, 8e-3))
    leak_jobs = ([_job("fxlms", 20.0, dur, "default", config, {"leakage": v}, params=p)
                  for v in leaks] if "fxlms" in chosen else [])
    return jobs, leak_jobs, freqs


def _leakage_tradeoff(leak_jobs: list[dict], leak_runs: list[dict],
                      fxlms_default: dict | None) -> dict[str, Any]:
    from controllers import FxLMS

    default_fx = FxLMS()
    pairs = [(j["controller_kwargs"]["leakage"], r) for j, r in zip(leak_jobs, leak_runs)]
    if fxlms_default is not None:
        pairs.append((default_fx.leakage, fxlms_default))
    pairs.sort(key=lambda p: p[0])
    leaks = [p[0] for p in pairs]
    runs = [p[1] for p in pairs]
    return {
        "leakage_per_rev": leaks,
        "default_leakage_per_rev": default_fx.leakage,
        "predicted_floor_db": [20 * math.log10(v / default_fx.step_size) for v in leaks],
        "fundamental_attenuation_db": [r["fundamental_attenuation_db"] for r in runs],
        "min_harmonic_attenuation_db": [min(r["harmonic_attenuation_db"].values())
                                        for r in runs],
        "convergence_revolutions": [r["convergence_revolutions"] for r in runs],
        "convergence_revolutions_30db": [r["convergence_revolutions_30db"] for r in runs],
        "rms_ratio_vs_baseline": [r["rms_ratio_vs_baseline"] for r in runs],
        "note": ("FxLMS at 20 Hz, default scenario, everything else default: the leakage "
                 "sets the residual floor (about leakage / step_size of passive) and with "
                 "it how soon the fundamental settles within 1 dB of its final value"),
    }


def _harmonic_torque(best_name: str, best: dict[str, Any]) -> dict[str, Any]:
    tq = best["torque_per_harmonic_nm"]
    return {
        "controller": best_name,
        "orders": [1, 2, 3, 4, 5],
        "torque_nm": tq,
        "ratio_to_fundamental": [t / tq[0] if tq[0] > 0 else math.nan for t in tq],
        "sum_of_harmonics_2_5_nm": float(sum(tq[1:])),
        "answer": (f"At 20 Hz the {best_name} controller needs {tq[1]:.3f} N m at the 2nd "
                   f"harmonic against {tq[0]:.3f} N m at the fundamental "
                   f"({tq[1] / tq[0]:.2f} x); orders 2..5 together {sum(tq[1:]):.3f} N m, "
                   f"peak command {best['peak_torque_nm']:.2f} N m of the 6 N m motor and "
                   f"RMS {best['rms_torque_nm']:.2f} of 2.1 N m: "
                   + ("not excessive." if best["peak_torque_nm"] <= 6.0
                      and best["rms_torque_nm"] <= 2.1 else "beyond the motor's rating.")),
    }


def _deviations(ms: dict[str, Any] | None) -> list[dict[str, Any]]:
    if ms is None or "magnitude_nm" not in ms:
        return []
    # Table 6.2: dynamic torque for minimum net force at 20 Hz: 0.57 (exp), 0.64 (sim)
    dev = deviation("controllers.manual_search.magnitude_nm", ms["magnitude_nm"], 0.64,
                    "the search runs on this package's nonlinear plant model (Table 5.2 "
                    "preset), whose loss and stiffness choices differ from the thesis's "
                    "simulation")
    return [dev] if dev is not None else []


def _best(adaptive: dict[str, dict], qp20: dict | None) -> str:
    """The most of the issue's figures met, then the smallest RMS ratio (3 significant
    digits), then the deeper fundamental; failed runs last."""
    return max(adaptive, key=lambda k: (not adaptive[k]["failed"],
                                        _n_met(adaptive[k], qp20),
                                        -round(adaptive[k]["rms_ratio_vs_baseline"], 3),
                                        adaptive[k]["fundamental_attenuation_db"]))


NOTES = ("Metrics over the last 10 revolutions; torque_reversals counts pump-shaft "
         "torque sign changes (0.02 N m hysteresis) in the last 10 revolutions, "
         "torque_reversals_whole_record from t = 0 (the passive start-up at -1 N m "
         "is included there). rms_ratio_vs_baseline: F_net RMS over the eq 6.1 "
         "baseline strut's (40 kN s/m, 14.6 kN/mm) for the same input.")


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Run the comparison; return the summary (see module docstring)."""
    dur = config.opt("duration", 1.0 if config.quick else 4.0)
    jobs, leak_jobs, freqs = _cases(config, dur)
    results = config.map(evaluate, jobs + leak_jobs, desc="compare_controllers")
    results, leak_runs = results[:len(jobs)], results[len(jobs):]
    per_rev = {f"{j['name']}__{j['frequency_hz']:g}hz__{j['case']}":
               np.asarray(r.pop("fundamental_per_revolution_n")) for j, r in zip(jobs, results)}
    save_npz(config.directory / "fundamental_per_revolution.npz", **per_rev)
    table = {(j["name"], j["frequency_hz"], j["case"]): r for j, r in zip(jobs, results)}

    def pick(names_: tuple, f: float, case: str) -> dict[str, Any]:
        return {n: table[(n, f, case)] for n in names_ if (n, f, case) in table}

    controllers = pick(CONTROLLERS, 20.0, "default")
    cases = {case: {"passive": controllers.get("passive"),
                    "manual_search": controllers.get("manual_search"),
                    **pick(ADAPTIVE, 20.0, case)}
             for case in ("fixed_offset", "managed_offset")}
    by_frequency = {f"{f:g}": pick(CONTROLLERS, f, "default") for f in freqs}
    adaptive = pick(ADAPTIVE, 20.0, "default")
    qp20 = controllers.get("qp")
    summary: dict[str, Any] = {
        "settings": {n: make_controller(n).describe() for n in ADAPTIVE},
        "frequency_hz": 20.0,
        "duration_s": dur,
        "controllers": controllers,
        "fixed_offset": cases["fixed_offset"],
        "managed_offset": cases["managed_offset"],
        "by_frequency": by_frequency,
        "noisy": {"noise_n": NOISE_N, "controllers": pick(ADAPTIVE, 20.0, "noisy")},
        "fxlms_leakage_tradeoff": _leakage_tradeoff(leak_jobs, leak_runs,
                                                    controllers.get("fxlms")),
        "thesis": {"rms_ratio_vs_baseline_best": 0.25,
                   "dynamic_torque_20hz_nm": {"experiment": 0.57, "simulation": 0.64}},
        "deviations": _deviations(controllers.get("manual_search")),
        "notes": NOTES,
        "shaft_model_check": _shaft_model_check(20.0, dur, config.seed, config.params),
    }
    if adaptive:
        best_name = _best(adaptive, qp20)
        best = adaptive[best_name]
        summary.update({
            "harmonic_torque_nm": _harmonic_torque(best_name, best),
            "best_adaptive_controller": best_name,
            "targets": _targets(best, qp20),
            "targets_by_controller": {k: {kk: vv for kk, vv in _targets(v, qp20).items()
                                          if kk != "qp_torque_reversals" or k == "qp"}
                                      for k, v in adaptive.items()},
        })
        _figure(summary, config)
    _convergence_figure(per_rev, config)
    return summary


def _phasors(res: Any, signal: str, n: int = 5) -> np.ndarray:
    """Phasors ``c_k`` (the controllers' convention) of orders 1..n over the last 5
    revolutions."""
    return np.asarray(res.harmonics(signal, n, last_revolutions=5).cosine_phasor).ravel()


def _shaft_model_check(frequency_hz: float, duration_s: float, seed: int, params: Any = None
                       ) -> dict[str, Any]:
    """Shaft-torque phasors predicted by both models vs simulated, in a QPAllocator run
    (measured F_net and command phasors in, pump-shaft torque out) [N m]."""
    import controllers as C
    from acsr import Scenario, simulate

    plant = study.default_plant(frequency_hz, params)
    res = simulate(plant, C.QPAllocator(), Scenario(frequency_hz=frequency_hz,
                                                     duration_s=duration_s, seed=seed))
    z, T, tau = (_phasors(res, s) for s in ("F_net", "command", "shaft_torque"))
    f = frequency_hz * np.arange(1, 6)
    out = {"simulated_abs_nm": np.abs(tau).tolist(),
           "simulated_phase_deg": np.degrees(np.angle(tau)).tolist()}
    for kind, model in (("linearised", plant.shaft_torque_model),
                        ("identified", identify_shaft_torque_model(plant.wrapped, frequency_hz))):
        A, B = model(f)
        pred = A * z + B * T
        out[f"{kind}_abs_nm"] = np.abs(pred).tolist()
        out[f"{kind}_phase_deg"] = np.degrees(np.angle(pred)).tolist()
    return out


def _figure(summary: dict[str, Any], config: ExperimentConfig) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    names = list(summary["controllers"])
    for i, n in enumerate(names):
        h = summary["controllers"][n]["harmonics_n"]
        axes[0].bar(np.arange(1, 6) + (i - len(names) / 2) * 0.15, h, width=0.15, label=n)
    axes[0].set_yscale("log")
    axes[0].set_xlabel("harmonic order")
    axes[0].set_ylabel("F_net amplitude [N]")
    axes[0].legend(fontsize=7)
    axes[0].set_title("20 Hz, default configurations")
    tq = summary["harmonic_torque_nm"]
    axes[1].bar(tq["orders"], tq["torque_nm"])
    axes[1].set_xlabel("harmonic order")
    axes[1].set_ylabel("torque amplitude [N m]")
    axes[1].set_title(f"torque per harmonic ({tq['controller']})")
    save_figure(fig, config.directory, "compare_controllers")


def _convergence_figure(per_rev: dict[str, np.ndarray], config: ExperimentConfig) -> None:
    """Fundamental of F_net per revolution at 20 Hz, noise-free and with load-cell noise,
    against the passive level and the 30 dB target."""
    plt = pyplot()
    passive = per_rev.get("passive__20hz__default")
    if passive is None or passive.size == 0:
        return
    ref = float(np.mean(passive[-10:]))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, case, title in ((axes[0], "default", "20 Hz, noise-free"),
                            (axes[1], "noisy", "20 Hz, 10 N load-cell noise")):
        for j, n in enumerate(("manual_search", "fxlms", "hhc", "qp")):
            y = per_rev.get(f"{n}__20hz__{case}")
            if y is not None and y.size:  # one colour per controller in both panels
                ax.semilogy(np.arange(1, y.size + 1), np.maximum(y, 1e-12), lw=1.0, label=n,
                            color=f"C{j}")
        ax.axhline(ref, color="k", lw=0.8, label="passive")
        ax.axhline(ref * 10 ** (-30 / 20), color="k", ls="--", lw=0.8, label="30 dB below passive")
        ax.set_xlabel("revolution")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("fundamental of F_net [N]")
    axes[0].legend(fontsize=7)
    save_figure(fig, config.directory, "convergence")


def check(config: ExperimentConfig) -> None:
    """Options the runs cannot make (before anything is written): every frequency (the
    main comparison's 20 Hz and ``--frequencies``) with orders 1-5 below the loop's 2 kHz
    Nyquist, and a ``--duration`` that holds the 10 revolutions the metrics read."""
    freqs = list(config.opt("frequencies", ())) + [20.0]
    check_record(freqs, config.opt("duration", None), 2000.0)


main = make_main(__name__, run, options=OPTIONS, params=EHAParams, check=check)

if __name__ == "__main__":
    raise SystemExit(main())

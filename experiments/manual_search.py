"""Manual magnitude/phase torque search, proof-of-concept EHA, 5-30 Hz (Figs 6.12-6.15, Table 6.2).

The thesis found its active torque by hand (Section 6.2): a sinusoid at the input
frequency on top of the -1 N m offset, magnitude in 0.14 N m and phase in 5 deg steps,
until the net load force was a minimum. :func:`controllers.manual_search.manual_search`
runs that procedure as an algorithm on ``ResonantEHA.proof_of_concept()`` (Table 5.2),
carrying the plant state from trial to trial as on the rig; each trial settles for 10
revolutions and is measured over 5 (fundamental of F_net by a DFT over whole revolutions).

Phase reference: the command is ``T = -1 N m + M sin(phi + P)`` with the displacement input
``x = X sin(phi)``: ``phase_deg`` is the torque phase relative to the displacement input.

After the search the best setting is held, continuing the plant state (as on the rig;
``best_*``), and re-run from the equilibrium (``from_equilibrium_fundamental_n``): above
about 21 Hz the passive plant cavitates and the gear pump crosses its free play, the
steady state depends on the history and ``steady_state_unique`` is False.

Keys: ``torque_nm_10hz``, ``torque_nm_20hz`` (Table 6.2 simulation 1.04, 0.64 N m;
experiment 0.98, 0.57), ``phase_deg_20hz`` (Section 6.2: -110 to -115 deg),
``fundamental_reduction_db_20hz`` (best fundamental against the baseline strut of eq 6.1;
``fundamental_reduction_vs_passive_db_20hz`` against the passive device),
``rms_ratio_vs_baseline_20hz`` (RMS of F_net minus its mean over the eq 6.1 baseline's RMS
for the same input; Section 6.3: "up to a factor of four", i.e. 0.25), ``trials``
(at 20 Hz), ``plant_seconds_simulated`` (all plant time of the experiment) and
``by_frequency`` (Figure 6.15).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr import Scenario, SimulationError, metrics, simulate
from acsr.loop import run_open_loop
from acsr.params import EHAParams
from controllers.manual_search import ManualSearch, SearchSettings, manual_search, sinusoid_commands
from experiments._common import (
    ExperimentConfig,
    Option,
    check_record,
    deviation,
    floats,
    make_main,
    pyplot,
    save_figure,
    save_npz,
    save_text,
)

#: Thesis values (Henderson 2012).
THESIS = {
    "torque_nm_10hz": (1.04, "Table 6.2, simulation (experiment 0.98)"),
    "torque_nm_20hz": (0.64, "Table 6.2, simulation (experiment 0.57)"),
    "phase_deg_20hz": (-112.5, "Section 6.2: minimum at -115 deg (Fig 6.12) / -110 deg (Fig 6.14)"),
    "rms_ratio_vs_baseline_20hz": (0.25, "Section 6.3: RMS reduction up to a factor of four"),
    "torque_nm_10hz_experiment": (0.98, "Table 6.2, experiment"),
    "torque_nm_20hz_experiment": (0.57, "Table 6.2, experiment"),
    "frictionless_active_torque_nm_20hz": (1.15, "Section 6.3: frictionless leak-free active "
                                                 "EHA pushing 0.18 mm against 14.6 kN/mm"),
}


def frictionless_active_torque_nm(params, amplitude_m: float = 0.18e-3) -> float:
    """Torque of a frictionless, leak-free, massless active EHA holding the strut spring
    through ``amplitude_m`` [m]: ``(D / A) k X`` [N m] (Section 6.3's 1.15 N m)."""
    return (params.pump.displacement / params.cylinder.piston_area
            * params.strut_stiffness * amplitude_m)

FS = 2000.0  # controller / hold rate [Hz]
FINAL_SETTLE_REVS = 20
FINAL_MEASURE_REVS = 10


def _plant(params: Any = None):
    """The proof-of-concept plant (Table 5.2), or the same on an EHAParams preset."""
    from plants import ResonantEHA

    if params is None:
        return ResonantEHA.proof_of_concept()
    return ResonantEHA(params, circuit="enclosed")


def _final_run(plant, scenario: Scenario, magnitude: float, phase_rad: float,
               state: np.ndarray | None = None, t0: float = 0.0):
    """Hold the sinusoid for settle + measure revolutions: a Result. From the equilibrium
    (``state=None``) or continuing the rig's state at ``t0`` [s] after the search."""
    sc = _with_duration(scenario, FINAL_SETTLE_REVS + FINAL_MEASURE_REVS)
    n = sc.n_samples(FS)
    cmd, _, _ = sinusoid_commands(sc, t0, n, FS, magnitude, phase_rad)
    return run_open_loop(plant, sc, cmd, FS, controller_name=f"sinusoid {magnitude:.2f} N m "
                                                             f"{math.degrees(phase_rad):.0f} deg",
                         initial_state=state, t0=t0)


def _with_duration(scenario: Scenario, revolutions: float) -> Scenario:
    import dataclasses

    return dataclasses.replace(scenario, duration_s=revolutions / scenario.frequency_hz)


def search_point(frequency_hz: float, settings: SearchSettings | None = None,
                 params: Any = None) -> dict[str, Any]:
    """Manual search at one frequency plus the passive and best steady-state runs."""
    plant = _plant(params)
    scenario = Scenario(frequency_hz=frequency_hz)
    try:
        outcome, state, t_search = manual_search(plant, scenario, settings, FS)
        # hold the best as on the rig (continuing the state), and re-run it from the
        # equilibrium to see whether that steady state is unique
        best = _final_run(plant, scenario, outcome.magnitude_nm, outcome.phase_rad, state,
                          t_search)
        fresh = _final_run(plant, scenario, outcome.magnitude_nm, outcome.phase_rad)
        passive = _final_run(plant, scenario, 0.0, 0.0)
    except SimulationError as exc:
        return {"frequency_hz": frequency_hz, "error": str(exc)[:400]}
    revs = FINAL_MEASURE_REVS
    base_h = metrics.baseline_strut_harmonics(scenario, 5)
    base_rms = metrics.baseline_strut_rms(scenario, 5)
    fund_best = metrics.fundamental(best, "F_net", revs)
    fund_passive = metrics.fundamental(passive, "F_net", revs)
    fund_fresh = metrics.fundamental(fresh, "F_net", revs)
    rms_best = metrics.rms(best, "F_net", revs)
    rms_passive = metrics.rms(passive, "F_net", revs)
    shaft = best.window("shaft_torque", revs) if "shaft_torque" in best else None
    # cross-checks: the torque that nulls the fundamental in linear models
    from plants import SingleDOF

    t_single = complex(SingleDOF.table_6_1().torque_response(np.array([frequency_hz]))[0])
    hp = passive.harmonics("F_net", 1, revs)
    f_passive = complex(hp.amplitude[0] * np.exp(1j * hp.phase[0]))  # sine convention
    g = complex(plant.secondary_path(np.array([frequency_hz]))[0, 0, 0])
    t_lin = -f_passive / g / scenario.amplitude_m  # N m per m of input, like t_single
    x = scenario.amplitude_m
    return {
        "frequency_hz": frequency_hz,
        "torque_nm": outcome.magnitude_nm,
        "phase_deg": outcome.phase_deg,
        "trials": len(outcome.trials),
        "search_plant_seconds": t_search,
        "plant_seconds": t_search + 3 * (FINAL_SETTLE_REVS + FINAL_MEASURE_REVS) / frequency_hz,
        "passive_fundamental_n": fund_passive,
        "best_fundamental_n": fund_best,
        "from_equilibrium_fundamental_n": fund_fresh,
        "steady_state_unique": bool(abs(fund_fresh - fund_best) <= 0.2 * max(fund_best, 1.0)),
        "improves_on_passive": bool(fund_best < fund_passive),
        "search_improved": outcome.improved,
        "baseline_fundamental_n": float(base_h[0]),
        "passive_rms_n": rms_passive,
        "best_rms_n": rms_best,
        "baseline_rms_n": base_rms,
        "best_harmonics_n": metrics.harmonic_amplitudes(best, "F_net", 5, revs).tolist(),
        "passive_harmonics_n": metrics.harmonic_amplitudes(passive, "F_net", 5, revs).tolist(),
        "fundamental_reduction_db": metrics.attenuation_db(fund_best, float(base_h[0])),
        "fundamental_reduction_vs_passive_db": metrics.attenuation_db(fund_best, fund_passive),
        "rms_ratio_vs_baseline": rms_best / base_rms,
        "rms_ratio_vs_passive": rms_best / rms_passive,
        "torque_peak_nm": metrics.torque_peak(best, "command", revs),
        "torque_rms_nm": metrics.torque_rms(best, "command", revs),
        "mean_electrical_power_w": (metrics.mean_electrical_power(best, "electrical_power", revs)
                                    if "electrical_power" in best else None),
        "shaft_torque_reversals_per_rev": (metrics.torque_reversals(shaft, 0.02) / revs
                                           if shaft is not None else None),
        "trials_with_shaft_reversal": sum(1 for t in outcome.trials if t.shaft_reversed),
        "single_dof_null_torque_nm": abs(t_single) * x,
        "single_dof_null_phase_deg": math.degrees(np.angle(t_single)),
        "linearised_null_torque_nm": abs(t_lin) * x,
        "linearised_null_phase_deg": math.degrees(np.angle(t_lin)),
        "trial_list": [[t.magnitude_nm, t.phase_deg, t.value] for t in outcome.trials],
        "passive_search_value_n": outcome.passive_value,
        "best_search_value_n": outcome.value,
    }


def _map_point(frequency_hz: float, magnitude: float, phase_deg: float, params: Any = None
               ) -> tuple[float, float]:
    """Fundamental and RMS of F_net [N] of one sinusoid run from the equilibrium."""
    plant = _plant(params)
    sc = Scenario(frequency_hz=frequency_hz)
    try:
        r = _final_run(plant, sc, magnitude, math.radians(phase_deg))
    except SimulationError:
        return math.nan, math.nan
    return (metrics.fundamental(r, "F_net", FINAL_MEASURE_REVS),
            metrics.rms(r, "F_net", FINAL_MEASURE_REVS))


OPTIONS = (Option("frequencies", floats("Hz"), "search frequencies [Hz]; 10 and 20 Hz "
                  "(Table 6.2) are always included (default 5..30 step 2.5; --quick 10,20)"),)

PROCEDURE = ("warm-up (passive), coarse phase sweep every 30 deg at 0.56 N m, "
             "5 deg sweep around the best, then alternate 0.14 N m magnitude "
             "and 5 deg phase hill climbs until a round changes nothing; state "
             "carried over between trials as on the rig")
PHASE_REFERENCE = ("T = offset + M sin(phi + P), x = X sin(phi): P is the torque "
                   "phase relative to the displacement input's fundamental")


def _closed_loop(r20: dict[str, Any], progress: bool, params: Any = None
                 ) -> tuple[dict[str, Any], float]:
    """The same procedure as a controller inside the closed loop (Controller protocol);
    (summary entry, plant seconds)."""
    controller = ManualSearch()
    scenario = Scenario(duration_s=r20["search_plant_seconds"] + 1.0)
    closed = simulate(_plant(params), controller, scenario, sample_rate_hz=FS,
                      progress=progress)
    got = controller.outcome
    return {
        "torque_nm": got.magnitude_nm, "phase_deg": got.phase_deg, "trials": len(got.trials),
        "plant_seconds": got.plant_seconds,
        "agrees_with_offline": bool(math.isclose(got.magnitude_nm, r20["torque_nm"])
                                    and math.isclose(got.phase_deg, r20["phase_deg"])),
        "held_fundamental_n": metrics.fundamental(closed, "F_net", 10),
        "wall_time_s": closed.metadata.get("wall_time_s"),
        "realtime_factor": scenario.duration_s / closed.metadata["wall_time_s"],
    }, float(closed.time[-1])


def _rms_map(r20: dict[str, Any], config: ExperimentConfig) -> dict[str, Any]:
    """Figure 6.14: fundamental and RMS over magnitude x phase about the 20 Hz optimum."""
    best_p = r20["phase_deg"]
    if config.quick:
        mags = [r20["torque_nm"] - 0.14, r20["torque_nm"], r20["torque_nm"] + 0.14]
        map_phases = [best_p - 20.0, best_p, best_p + 20.0]
    else:
        mags = list(np.arange(1, 9) * 0.14)
        map_phases = list(best_p + np.arange(-60.0, 61.0, 10.0))
    jobs = [{"frequency_hz": 20.0, "magnitude": float(m), "phase_deg": float(p),
             "params": config.params} for m in mags for p in map_phases]
    vals = np.array(config.map(_map_point, jobs, desc="Fig 6.14 map")).reshape(
        len(mags), len(map_phases), 2)
    return {"magnitudes_nm": mags, "phases_deg": map_phases,
            "fundamental_n": vals[..., 0].tolist(), "rms_n": vals[..., 1].tolist()}


def _deviations(r10: dict[str, Any], r20: dict[str, Any], clean_h: np.ndarray
                ) -> list[dict[str, Any]]:
    reason_t = ("optimum of the simulated Table 5.2 plant on the 0.14 N m grid (the grid "
                "itself quantises the torque to multiples of 0.14 N m)")

    def cross(r):
        return (f"; linear cross-checks at {r['frequency_hz']:g} Hz: the thesis's own "
                f"single-DOF fit (Table 6.1, eq 4.12) needs {r['single_dof_null_torque_nm']:.2f}"
                f" N m at {r['single_dof_null_phase_deg']:.0f} deg, the plant linearised "
                f"about -1 N m (-F_passive / G) {r['linearised_null_torque_nm']:.2f} N m at "
                f"{r['linearised_null_phase_deg']:.0f} deg")

    devs = [
        deviation("torque_nm_10hz", r10["torque_nm"], 1.04, reason_t + cross(r10)),
        deviation("torque_nm_20hz", r20["torque_nm"], 0.64, reason_t + cross(r20) + "; "
                  "larger magnitudes make the pump-shaft torque reverse and the gear pump "
                  "rattle in its free play (see trials_with_shaft_reversal)"),
        deviation("phase_deg_20hz", r20["phase_deg"], -112.5,
                  "phase of the simulated optimum relative to the displacement input (the "
                  "thesis does not define its reference)" + cross(r20), tolerance=0.05),
        deviation("rms_ratio_vs_baseline_20hz", r20["rms_ratio_vs_baseline"], 0.25,
                  "the search cancels the fundamental only, as in the thesis; the residual "
                  f"is the 2nd harmonic ({r20['best_harmonics_n'][1]:.0f} N): the input's 4 % "
                  "2nd harmonic (Section 6.1.2) at 40 Hz lies above the passive notch, where "
                  "the device amplifies it (the passive 2nd harmonic is "
                  f"{r20['passive_harmonics_n'][1]:.0f} N with the input harmonics and "
                  f"{clean_h[1]:.0f} N without them)"),
    ]
    return [d for d in devs if d is not None]


#: Summary key -> (frequency, key of that frequency's search_point row).
ROW_KEYS = {
    "torque_nm_10hz": (10.0, "torque_nm"), "torque_nm_20hz": (20.0, "torque_nm"),
    "phase_deg_10hz": (10.0, "phase_deg"), "phase_deg_20hz": (20.0, "phase_deg"),
    "fundamental_reduction_db_20hz": (20.0, "fundamental_reduction_db"),
    "fundamental_reduction_vs_passive_db_20hz": (20.0, "fundamental_reduction_vs_passive_db"),
    "rms_ratio_vs_baseline_20hz": (20.0, "rms_ratio_vs_baseline"),
    "rms_ratio_vs_passive_20hz": (20.0, "rms_ratio_vs_passive"),
    "single_dof_null_torque_nm_20hz": (20.0, "single_dof_null_torque_nm"),
    "single_dof_null_phase_deg_20hz": (20.0, "single_dof_null_phase_deg"),
    "linearised_null_torque_nm_20hz": (20.0, "linearised_null_torque_nm"),
    "linearised_null_phase_deg_20hz": (20.0, "linearised_null_phase_deg"),
    "trials": (20.0, "trials"), "trials_10hz": (10.0, "trials"),
    "search_plant_seconds_20hz": (20.0, "search_plant_seconds"),
}


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Manual search at 10 and 20 Hz (Table 6.2) and over 5-30 Hz (Figure 6.15)."""
    default = [10.0, 20.0] if config.quick else [5.0, 7.5, 10.0, 12.5, 15.0, 17.5, 20.0, 22.5,
                                                 25.0, 27.5, 30.0]
    freqs = sorted(set(config.opt("frequencies", default)) | {10.0, 20.0})
    rows = config.map(search_point, [{"frequency_hz": f, "params": config.params}
                                     for f in freqs], desc="manual search")
    by_f = {r["frequency_hz"]: r for r in rows}
    r10, r20 = by_f[10.0], by_f[20.0]
    for r in (r10, r20):
        if "error" in r:
            raise SimulationError(f"manual search failed at {r['frequency_hz']} Hz: "
                                  f"{r['error']}")
    closed_loop, closed_s = _closed_loop(r20, config.progress, config.params)
    # Figures 6.12 / 6.13: phase sweep at the best 20 Hz magnitude; Fig 6.14 map
    phase_offsets = [-30.0, -15.0, -5.0, 0.0, 5.0, 15.0, 30.0]
    traces = _phase_traces(r20["torque_nm"], [r20["phase_deg"] + d for d in phase_offsets],
                           config.params)
    rms_map = _rms_map(r20, config)
    # where the residual harmonics come from: the passive device without input harmonics
    clean = _final_run(_plant(config.params), Scenario(harmonics=()), 0.0, 0.0)
    clean_h = metrics.harmonic_amplitudes(clean, "F_net", 5, FINAL_MEASURE_REVS)
    n_map = len(rms_map["magnitudes_nm"]) * len(rms_map["phases_deg"])
    plant_seconds = (sum(r.get("plant_seconds", 0.0) for r in rows) + closed_s
                     + clean.time[-1] + n_map * (FINAL_SETTLE_REVS + FINAL_MEASURE_REVS) / 20.0
                     + sum(tr["plant_seconds"] for tr in traces))
    summary: dict[str, Any] = {k: by_f[f][key] for k, (f, key) in ROW_KEYS.items()}
    summary.update({
        "frictionless_active_torque_nm_20hz": frictionless_active_torque_nm(
            _plant(config.params).params),
        "passive_harmonics_without_input_harmonics_n_20hz": clean_h.tolist(),
        "trials_total": sum(r.get("trials", 0) for r in rows),
        "plant_seconds_simulated": plant_seconds,
        "by_frequency": [{k: v for k, v in r.items() if k != "trial_list"} for r in rows],
        "closed_loop_controller_20hz": closed_loop,
        "phase_reference": PHASE_REFERENCE,
        "procedure": {"settings": SearchSettings().__dict__, "description": PROCEDURE},
        "fig_6_14_map": rms_map,
        "thesis": {k: v[0] for k, v in THESIS.items()},
        "deviations": _deviations(r10, r20, clean_h),
    })
    _save_data(config, rows, summary, traces)
    _figures(config, rows, traces, summary)
    return summary


def _phase_traces(magnitude: float, phases_deg: list[float], params: Any = None
                  ) -> list[dict[str, Any]]:
    plant = _plant(params)
    sc = Scenario()
    out = []
    for p in phases_deg:
        r = _final_run(plant, sc, magnitude, math.radians(p))
        w = r.window("F_net", 4)
        out.append({"phase_deg": p, "F_net": w, "rotor_phase": r.window("rotor_phase", 4),
                    "harmonics_n": metrics.harmonic_amplitudes(r, "F_net", 5,
                                                               FINAL_MEASURE_REVS),
                    "plant_seconds": float(r.time[-1])})
    return out


def _save_data(config, rows, summary, traces) -> None:
    import csv
    import io

    fh = io.StringIO(newline="")
    w = csv.writer(fh)
    w.writerow(["frequency_hz", "magnitude_nm", "phase_deg", "fundamental_n"])
    for r in rows:
        for m, p, v in r.get("trial_list", []):
            w.writerow([r["frequency_hz"], f"{m:.4f}", f"{p:.1f}", f"{v:.6g}"])
    save_text(config.directory / "trials.csv", fh.getvalue())
    ok = [r for r in rows if "error" not in r]
    save_npz(config.directory / "manual_search.npz",
             frequencies_hz=np.array([r["frequency_hz"] for r in ok]),
             torque_nm=np.array([r["torque_nm"] for r in ok]),
             phase_deg=np.array([r["phase_deg"] for r in ok]),
             best_fundamental_n=np.array([r["best_fundamental_n"] for r in ok]),
             best_rms_n=np.array([r["best_rms_n"] for r in ok]),
             passive_fundamental_n=np.array([r["passive_fundamental_n"] for r in ok]),
             baseline_fundamental_n=np.array([r["baseline_fundamental_n"] for r in ok]),
             baseline_rms_n=np.array([r["baseline_rms_n"] for r in ok]),
             map_fundamental_n=np.array(summary["fig_6_14_map"]["fundamental_n"]),
             map_rms_n=np.array(summary["fig_6_14_map"]["rms_n"]),
             trace_phases_deg=np.array([t["phase_deg"] for t in traces]),
             trace_harmonics_n=np.array([t["harmonics_n"] for t in traces]))


def _figures(config, rows, traces, summary) -> None:
    plt = pyplot()
    # Figure 6.12: F_net over 4 revolutions for phases around the best
    fig, ax = plt.subplots(figsize=(7, 4))
    for tr in traces:
        ph = (tr["rotor_phase"] - tr["rotor_phase"][0]) / (2 * math.pi)
        ax.plot(ph, tr["F_net"] - np.mean(tr["F_net"]), lw=0.9, label=f"{tr['phase_deg']:.0f} deg")
    ax.set_xlabel("revolutions of the input")
    ax.set_ylabel("F_net - mean [N]")
    ax.set_title(f"20 Hz, {summary['torque_nm_20hz']:.2f} N m: phase sweep (cf. Figure 6.12)")
    ax.legend(fontsize=7, ncol=2)
    save_figure(fig, config.directory, "fig_6_12_phase_sweep")
    # Figure 6.13: harmonic components vs phase
    fig, ax = plt.subplots(figsize=(7, 4))
    harm = np.array([t["harmonics_n"] for t in traces])
    x = np.arange(len(traces))
    for h in range(harm.shape[1]):
        ax.bar(x + (h - 2) * 0.15, harm[:, h], 0.15, label=f"order {h + 1}")
    ax.set_xticks(x, [f"{t['phase_deg']:.0f}" for t in traces])
    ax.set_xlabel("torque phase [deg]")
    ax.set_ylabel("F_net component [N]")
    ax.set_title("Frequency components with phase, 20 Hz (cf. Figure 6.13)")
    ax.legend(fontsize=7)
    save_figure(fig, config.directory, "fig_6_13_components")
    # Figure 6.14: RMS map
    mp = summary["fig_6_14_map"]
    fig, ax = plt.subplots(figsize=(7, 4))
    for i, m in enumerate(mp["magnitudes_nm"]):
        ax.plot(mp["phases_deg"], mp["rms_n"][i], "o-", ms=3, label=f"{m:.2f} N m")
    ax.set_xlabel("torque phase [deg]")
    ax.set_ylabel("RMS F_net [N]")
    ax.set_title("RMS net force with magnitude and phase, 20 Hz (cf. Figure 6.14)")
    ax.legend(fontsize=7, ncol=2)
    save_figure(fig, config.directory, "fig_6_14_rms_map")
    # Figure 6.15
    ok = [r for r in rows if "error" not in r]
    f = [r["frequency_hz"] for r in ok]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogy(f, [r["baseline_fundamental_n"] for r in ok], "k-", label="baseline (eq 6.1)")
    ax.semilogy(f, [r["passive_fundamental_n"] for r in ok], "o--", label="passive fundamental")
    ax.semilogy(f, [r["best_fundamental_n"] for r in ok], "o-", label="active fundamental")
    ax.semilogy(f, [math.sqrt(2) * r["best_rms_n"] for r in ok], "s-",
                label="active RMS (as amplitude)")
    ax.set_xlabel("input frequency [Hz]")
    ax.set_ylabel("net force [N]")
    ax.set_title("Manual-search active results (cf. Figure 6.15)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, config.directory, "fig_6_15_active")


def check(config: ExperimentConfig) -> None:
    """``--frequencies`` with orders 1-5 below the Nyquist frequency of ``FS`` (before
    anything is written; the runs' lengths are set in revolutions)."""
    check_record(config.opt("frequencies", ()), None, FS)


main = make_main(__name__, run, options=OPTIONS, params=EHAParams, check=check)

if __name__ == "__main__":
    raise SystemExit(main())

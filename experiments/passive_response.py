"""Passive Resonant EHA force per metre of input, 5-30 Hz, against the baseline strut (Fig 6.1-6.4).

The proof-of-concept plant (``ResonantEHA.proof_of_concept()``, Table 5.2) runs passively
(offset torque -1 N m only) with the thesis's 0.18 mm input and its small harmonics
(``Scenario()``, Section 6.1.2) at each frequency; the net fuselage force is analysed over
whole revolutions after the transient.

Definitions (the thesis leaves them open, THESIS_NOTES):

* ``fundamental_n_per_m``: fundamental amplitude of F_net / fundamental input amplitude.
* ``rms_n_per_m``: "the root mean square measure of all frequency components" (Section
  6.1.1) as an amplitude: ``sqrt(2) * RMS(F_net - mean)`` / input amplitude, so that a pure
  sinusoid gives the same number as its fundamental (the static force of the offset
  torque is not vibration and is removed).
* ``baseline_n_per_m``: eq 6.1, ``k_Bl = sqrt(k^2 + (c_St w)^2)`` with k = 14.6 kN/mm and
  c_St = 40 kN s/m.
* ``absorber_band_hz``: the frequencies between which the passive fundamental force is
  below the baseline strut's (the crossings of the two curves in Figure 6.3), linearly
  interpolated in log magnitude between grid points; an edge outside the sweep is None.
  ``quality_factor = passive_minimum_hz / bandwidth`` (the thesis's Q = 20 / 4.3 = 4.7);
  when the lower crossing does not exist (the simulated fundamental stays below the
  baseline at low frequency, as every linear model predicts) Q uses the half-power band
  (fundamental within 3 dB of its minimum) instead, and ``quality_factor_definition``
  says which.
* ``passive_minimum_hz``: minimum of the fundamental per metre, refined by a parabola
  through the three grid points around the grid minimum (in log magnitude).
* ``piston_leakage_choice``: the same sweep with Table 5.2's 1.0e-11 m^3/(s Pa) piston
  leakage against the preset's 1e-13 (Table 4.2); the one whose passive minimum lies at
  the measured 20 Hz (Section 6.1.1) is right.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from acsr import Scenario, metrics, simulate
from acsr.params import EHAParams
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
)

#: Thesis values (Henderson 2012) the results are compared with.
THESIS = {
    "passive_minimum_hz": (20.0, "Section 6.1.1 / 6.1.3: minimum of simulation and experiment"),
    "absorber_band_hz": ((16.0, 20.3), "Section 6.1.1, Figure 6.3 (experiment)"),
    "quality_factor": (4.7, "Section 6.1.1"),
}

REJECTED_PISTON_LEAKAGE = 1.0e-11  # Table 5.2 [m^3/(s Pa)]


def _plant(piston_leakage: float | None = None, params: Any = None, **options: Any):
    from acsr.params import EHAParams
    from plants import ResonantEHA

    plant = ResonantEHA(EHAParams.table_5_2() if params is None else params,
                        circuit="enclosed", **options)
    if piston_leakage is not None:
        p = plant.params
        params = dataclasses.replace(
            p, cylinder=dataclasses.replace(p.cylinder, piston_leakage=piston_leakage))
        plant = plant.with_options(params=params)
    return plant


def _duration(frequency_hz: float, settle_s: float, measure_revs: int) -> float:
    return settle_s + measure_revs / frequency_hz


def passive_point(frequency_hz: float, piston_leakage: float | None = None,
                  settle_s: float = 1.5, measure_revs: int = 10,
                  sample_rate_hz: float = 4000.0, params: Any = None,
                  **options: Any) -> dict[str, Any]:
    """One passive run at ``frequency_hz`` [Hz]: per-metre force figures [N/m].
    ``params`` is the EHAParams preset (default Table 5.2); ``options`` go to
    ``ResonantEHA`` (e.g. ``coulomb_friction=False``)."""
    plant = _plant(piston_leakage, params, **options)
    scenario = Scenario(frequency_hz=frequency_hz,
                        duration_s=_duration(frequency_hz, settle_s, measure_revs))
    r = simulate(plant, None, scenario, sample_rate_hz=sample_rate_hz)
    x = scenario.amplitude_m
    h = r.harmonics("F_net", n=5, last_revolutions=measure_revs)
    p1 = r.window("P1", measure_revs)
    p2 = r.window("P2", measure_revs)
    return {
        "frequency_hz": frequency_hz,
        "fundamental_n_per_m": float(h.amplitude[0] / x),
        "harmonics_n_per_m": (h.amplitude / x).tolist(),
        "rms_n_per_m": metrics.rms_equivalent_amplitude(r, "F_net", measure_revs) / x,
        "baseline_n_per_m": float(metrics.baseline_strut_harmonics(scenario, 1)[0] / x),
        "mean_force_n": float(r.mean("F_net", measure_revs)),
        "min_pressure_pa": float(min(p1.min(), p2.min())),
        "pressure_crossings": int(np.count_nonzero(np.diff(np.sign(p1 - p2)) != 0)),
    }


def _refine_minimum(f: np.ndarray, y: np.ndarray) -> float:
    i = int(np.argmin(y))
    if i == 0 or i == len(y) - 1:
        return float(f[i])
    ly = np.log(y[i - 1:i + 2])
    ff = f[i - 1:i + 2]
    c = np.polyfit(ff, ly, 2)
    if c[0] <= 0:
        return float(f[i])
    return float(np.clip(-c[1] / (2 * c[0]), ff[0], ff[-1]))


def _crossings(f: np.ndarray, passive: np.ndarray, baseline: np.ndarray) -> list[float]:
    d = np.log(passive) - np.log(baseline)
    out = []
    for i in range(len(f) - 1):
        if d[i] == 0.0:
            out.append(float(f[i]))
        elif d[i] * d[i + 1] < 0:
            out.append(float(f[i] + (f[i + 1] - f[i]) * d[i] / (d[i] - d[i + 1])))
    return out


def _band(f: np.ndarray, passive: np.ndarray, reference: np.ndarray, f_min: float
          ) -> tuple[float | None, float | None]:
    """Crossings of ``passive`` with ``reference`` either side of the minimum; None for
    an edge outside the sweep."""
    cross = _crossings(f, passive, reference)
    lo = [c for c in cross if c <= f_min]
    hi = [c for c in cross if c >= f_min]
    return (lo[-1] if lo else None), (hi[0] if hi else None)


OPTIONS = (
    Option("frequencies", floats("Hz"), "input frequencies [Hz] (default 5..30 step 1; "
           "--quick 12,16,18,20,22,26)"),
    Option("rejected_frequencies", floats("Hz"), "frequencies of the rejected-leakage sweep "
           "[Hz] (default 10..30 step 2; --quick 16,20,26)"),
)


def _settings(config: ExperimentConfig) -> dict[str, Any]:
    """The sweep grids and resolution (quick or full), as data."""
    if config.quick:
        d = {"frequencies": [12.0, 16.0, 18.0, 20.0, 22.0, 26.0],
             "rejected_frequencies": [16.0, 20.0, 26.0],
             "settle_s": 0.6, "measure_revs": 6, "fs": 2000.0}
    else:
        # 5-30 Hz: the thesis swept 10-30 Hz; below 10 Hz looks for the lower band edge
        d = {"frequencies": np.arange(5.0, 30.01, 1.0).tolist(),
             "rejected_frequencies": np.arange(10.0, 30.01, 2.0).tolist(),
             "settle_s": 1.5, "measure_revs": 10, "fs": 4000.0}
    for k in ("frequencies", "rejected_frequencies"):
        d[k] = np.array(sorted(config.opt(k, d[k])), dtype=float)
    return d


def _sweeps(st: dict[str, Any], config: ExperimentConfig) -> tuple[list[dict], list[dict]]:
    """Both sweeps (preset and rejected piston leakage) in one parallel map."""
    common = {"settle_s": st["settle_s"], "measure_revs": st["measure_revs"],
              "sample_rate_hz": st["fs"], "params": config.params}
    jobs = ([{"frequency_hz": float(f), "piston_leakage": None, **common}
             for f in st["frequencies"]]
            + [{"frequency_hz": float(f), "piston_leakage": REJECTED_PISTON_LEAKAGE, **common}
               for f in st["rejected_frequencies"]])
    out = config.map(passive_point, jobs, desc="passive sweep")
    n = len(st["frequencies"])
    return out[:n], out[n:]


def _bands(f: np.ndarray, fund: np.ndarray, base: np.ndarray, f_min: float) -> dict[str, Any]:
    """Absorber band (crossings with the baseline), half-power band and Q."""
    lo, hi = _band(f, fund, base, f_min)
    half_lo, half_hi = _band(f, fund, np.full_like(fund, math.sqrt(2.0) * fund.min()), f_min)
    if lo is not None and hi is not None:
        q = f_min / (hi - lo)
        q_definition = "passive_minimum_hz / (upper - lower crossing with the baseline)"
    else:
        q = (f_min / (half_hi - half_lo) if half_lo is not None and half_hi is not None
             else None)
        q_definition = ("the passive fundamental stays below the baseline down to the lowest "
                        "swept frequency (no lower crossing), so Q = passive_minimum_hz / "
                        "half-power (-3 dB about the minimum) bandwidth")
    return {"lo": lo, "hi": hi, "half_lo": half_lo, "half_hi": half_hi, "q": q,
            "q_definition": q_definition, "band": lo is not None and hi is not None}


def _leakage_choice(chosen_leak: float, f_min: float, fund: np.ndarray, f_rej: np.ndarray,
                    fund_rej: np.ndarray) -> dict[str, Any]:
    f_min_rej = _refine_minimum(f_rej, fund_rej)
    interior_rej = 0 < int(np.argmin(fund_rej)) < len(fund_rej) - 1
    return {
        "chosen_m3_per_s_pa": chosen_leak,
        "rejected_m3_per_s_pa": REJECTED_PISTON_LEAKAGE,
        "passive_minimum_hz_chosen": f_min,
        "passive_minimum_hz_rejected": f_min_rej if interior_rej else None,
        "rejected_fundamental_n_per_m": fund_rej.tolist(),
        "rejected_frequencies_hz": f_rej.tolist(),
        "min_fundamental_ratio_rejected_over_chosen": float(fund_rej.min() / fund.min()),
        "thesis_minimum_hz": 20.0,
        "reason": (
            f"With K_Lp = {chosen_leak:g} m^3/(s Pa) the passive fundamental has its minimum "
            f"at {f_min:.1f} Hz (thesis: 20 Hz). With Table 5.2's 1.0e-11 the piston is "
            "short-circuited (the leakage flow across ~20 bar exceeds the flow the piston "
            "displaces) and the fundamental "
            + (f"has its minimum at {f_min_rej:.1f} Hz, "
               if interior_rej else "has no minimum inside the swept band, ")
            + f"its smallest value {fund_rej.min():.3g} N/m vs {fund.min():.3g} N/m."),
    }


def _deviations(f, fund, base, single, b: dict[str, Any], f_min: float,
                no_friction: float) -> list[dict[str, Any]]:
    lo, hi, q = b["lo"], b["hi"], b["q"]
    devs = [deviation("passive_minimum_hz", f_min, 20.0,
                      "simulated minimum of the Table 5.2 plant (see piston_leakage_choice)")]
    if lo is None:
        devs.append({"key": "absorber_band_lower_hz", "computed": None, "thesis": 16.0,
                     "reason": f"the simulated passive fundamental is below eq 6.1's baseline "
                               f"at every swept frequency from {f[0]:g} Hz up to the minimum; "
                               "so is the thesis's own single-DOF fit (Table 6.1, eq 6.2) and "
                               "the linear models in general (k - m w^2 < k and c_1 < c_St), "
                               "so the measured 16.0 Hz edge of Figure 6.3 is a feature of "
                               "the rig (friction, harmonics) the model does not have"})
    else:
        single_below = bool(np.all(single[f <= f_min] < base[f <= f_min]))
        devs.append(deviation(
            "absorber_band_lower_hz", lo, 16.0,
            "band edge = crossing with eq 6.1's baseline. The simulated passive fundamental "
            "is shallow and broad: it falls below the baseline from "
            f"{lo:.1f} Hz (at {f[0]:g} Hz the piston and pump Coulomb friction lift it from "
            f"{no_friction / 1e6:.2f} to {fund[0] / 1e6:.2f} kN/mm against the baseline's "
            f"{base[0] / 1e6:.2f} kN/mm), "
            + ("while the thesis's own single-DOF fit (Table 6.1, eq 6.2) is below the "
               "baseline at every swept frequency below its minimum; " if single_below else "")
            + "the thesis's 16.0 Hz edge is read off eight measured points of Figure 6.3"))
    if hi is not None:
        devs.append(deviation("absorber_band_upper_hz", hi, 20.3,
                              "band edge = crossing with eq 6.1's baseline; the thesis's "
                              "edges are read off the measured Figure 6.3"))
    if q is not None:
        devs.append(deviation("quality_factor", q, 4.7, b["q_definition"]))
    return [d for d in devs if d is not None]


DEFINITIONS = {
    "rms_n_per_m": "sqrt(2) * RMS(F_net - mean) / X over whole revolutions",
    "absorber_band_hz": "crossings of the passive fundamental with eq 6.1's baseline",
    "quality_factor": "passive_minimum_hz / (upper - lower band edge)",
}


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Passive sweep of the proof-of-concept plant; returns the summary."""
    from plants import SingleDOF

    st = _settings(config)
    settle_s, measure_revs, fs = st["settle_s"], st["measure_revs"], st["fs"]
    chosen_leak = _plant(params=config.params).params.cylinder.piston_leakage
    rows, rej = _sweeps(st, config)
    f = np.array([r["frequency_hz"] for r in rows])
    fund = np.array([r["fundamental_n_per_m"] for r in rows])
    rms = np.array([r["rms_n_per_m"] for r in rows])
    base = np.array([r["baseline_n_per_m"] for r in rows])
    harm = np.array([r["harmonics_n_per_m"] for r in rows])
    f_min = _refine_minimum(f, fund)
    b = _bands(f, fund, base, f_min)
    lo, hi = b["lo"], b["hi"]
    f_rej = np.array([r["frequency_hz"] for r in rej])
    fund_rej = np.array([r["fundamental_n_per_m"] for r in rej])
    single = np.abs(SingleDOF.table_6_1().passive_force_response(f))  # eq 6.2, Table 6.1
    trace = _time_trace(20.0, settle_s, fs, config.params)
    # what lifts the low-frequency force: the same point without Coulomb friction
    no_friction = passive_point(float(f[0]), None, settle_s, measure_revs, fs, config.params,
                                coulomb_friction=False)["fundamental_n_per_m"]
    summary: dict[str, Any] = {
        "frequencies_hz": f.tolist(),
        "single_dof_n_per_m": single.tolist(),
        "fundamental_n_per_m": fund.tolist(),
        "rms_n_per_m": rms.tolist(),
        "baseline_n_per_m": base.tolist(),
        "harmonics_n_per_m": harm.tolist(),
        "lowest_frequency_without_coulomb_friction_n_per_m": no_friction,
        "mean_force_n": [r["mean_force_n"] for r in rows],
        "min_pressure_pa": [r["min_pressure_pa"] for r in rows],
        "passive_minimum_hz": f_min,
        "passive_minimum_n_per_m": float(fund.min()),
        "absorber_band_hz": [lo, hi],
        "absorber_bandwidth_hz": (hi - lo) if b["band"] else None,
        "half_power_band_hz": [b["half_lo"], b["half_hi"]],
        "quality_factor": b["q"],
        "quality_factor_definition": b["q_definition"],
        "piston_leakage_choice": _leakage_choice(chosen_leak, f_min, fund, f_rej, fund_rej),
        "definitions": DEFINITIONS,
        "settings": {"settle_s": settle_s, "measure_revolutions": measure_revs,
                     "sample_rate_hz": fs, "input": Scenario().to_dict()},
        "thesis": {k: v[0] for k, v in THESIS.items()},
        "deviations": _deviations(f, fund, base, single, b, f_min, no_friction),
    }
    save_npz(config.directory / "passive_response.npz", frequencies_hz=f,
             fundamental_n_per_m=fund, rms_n_per_m=rms, baseline_n_per_m=base,
             harmonics_n_per_m=harm, rejected_frequencies_hz=f_rej,
             rejected_fundamental_n_per_m=fund_rej)
    _figures(config, f, fund, rms, base, harm, f_rej, fund_rej, (lo, hi), f_min, single)
    _trace_figure(config, trace)
    return summary


def _time_trace(frequency_hz: float, settle_s: float, fs: float, params: Any = None
                ) -> dict[str, np.ndarray]:
    """Four cycles of pressures, F_net and input at ``frequency_hz`` (cf. Figure 6.1)."""
    scenario = Scenario(frequency_hz=frequency_hz,
                        duration_s=_duration(frequency_hz, settle_s, 4))
    r = simulate(_plant(params=params), None, scenario, sample_rate_hz=fs)
    return {name: r.window(name, 4) for name in ("P1", "P2", "F_net", "x")} | {
        "time": r.time[-len(r.window("F_net", 4)):]}


def _trace_figure(config, trace) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 6))
    t = trace["time"] - trace["time"][0]
    axes[0].plot(t, trace["P1"] / 1e5, label="P1")
    axes[0].plot(t, trace["P2"] / 1e5, label="P2")
    axes[0].set_ylabel("pressure [bar abs]")
    axes[0].legend(fontsize=8)
    axes[1].plot(t, trace["F_net"] / 1e3)
    axes[1].set_ylabel("F_net [kN]")
    axes[2].plot(t, trace["x"] * 1e3)
    axes[2].set_ylabel("piston x [mm]")
    axes[2].set_xlabel("time [s]")
    axes[0].set_title("Passive, 20 Hz, 0.18 mm, -1 N m offset (cf. Figures 6.1, 6.7, 6.8)")
    save_figure(fig, config.directory, "fig_6_1_passive_20hz_trace")


def _figures(config, f, fund, rms, base, harm, f_rej, fund_rej, band, f_min,
             single) -> None:
    plt = pyplot()
    # Figure 6.2: harmonic components per metre
    fig, ax = plt.subplots(figsize=(7, 4))
    width = (f[1] - f[0]) / 6 if len(f) > 1 else 0.2
    for h in range(harm.shape[1]):
        ax.bar(f + (h - 2) * width, harm[:, h], width, label=f"order {h + 1}")
    ax.set_xlabel("input frequency [Hz]")
    ax.set_ylabel("F_net component per input [N/m]")
    ax.set_title("Passive F_net harmonics (cf. Figure 6.2)")
    ax.legend()
    save_figure(fig, config.directory, "fig_6_2_passive_harmonics")
    # Figures 6.3 / 6.4: fundamental, RMS, baseline
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.semilogy(f, fund, "o-", label="fundamental (simulation)")
    ax.semilogy(f, rms, "s--", label="RMS as amplitude (simulation)")
    ax.semilogy(f, base, "k-", label="baseline strut, eq 6.1")
    ax.semilogy(f, single, "g-.", lw=0.9, label="single DOF, Table 6.1 (eq 6.2)")
    ax.semilogy(f_rej, fund_rej, "x:", label="fundamental, K_Lp = 1e-11 (rejected)")
    lo = band[0] if band[0] is not None else f[0]
    hi = band[1] if band[1] is not None else f[-1]
    ax.axvspan(lo, hi, alpha=0.15,
               label=("below baseline " + ("<" if band[0] is None else "") + f"{lo:.1f}-"
                      + (">" if band[1] is None else "") + f"{hi:.1f} Hz"))
    ax.axvline(f_min, color="grey", lw=0.8)
    ax.set_xlabel("input frequency [Hz]")
    ax.set_ylabel("force per input displacement [N/m]")
    ax.set_title("Passive Resonant EHA vs baseline (cf. Figures 6.3, 6.4)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, config.directory, "fig_6_3_passive_response")


def check(config: ExperimentConfig) -> None:
    """Both frequency grids with orders 1-5 below the Nyquist frequency of the run's
    sample rate (before anything is written)."""
    st = _settings(config)
    check_record(st["frequencies"], None, st["fs"])
    check_record(st["rejected_frequencies"], None, st["fs"],
                 option="--rejected-frequencies")


main = make_main(__name__, run, options=OPTIONS, params=EHAParams, check=check)

if __name__ == "__main__":
    raise SystemExit(main())

"""Piezo pump of Chapter 3: flow against frequency, valve spring, diameter and load (Figs 3.5-3.13).

Composes :class:`plants.PiezoPump` (Table 3.1 preset). Every sweep point is a compiled
simulation from rest; the mean delivered flow is taken over whole cycles after the
start-up transient. Outputs: ``summary.json``, one PNG per thesis figure and the sweep
data in ``sweeps.npz`` / time histories in ``histories.npz``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr import units as u
from acsr.params import PiezoPumpParams
from experiments._common import (
    ExperimentConfig,
    Option,
    deviation,
    integer,
    make_main,
    pyplot,
    save_figure,
    save_npz,
)
from plants import PiezoPump

__all__ = ["run", "main", "mean_flow_point"]

SPRINGS = (5e3, 10e3, 20e3, 50e3, 100e3)  #: Figure 3.8/3.12 valve springs [N/m]


def mean_flow_point(params: PiezoPumpParams, n_cycles: int, skip: int, valve: str = "poppet",
                    **changes: float) -> float:
    """Mean delivered flow of one pump variant [m^3/s] (one job of the sweeps' parallel map)."""
    pump = PiezoPump(params)
    if changes:
        pump = pump.replace(**changes)
    return pump.mean_flow(n_cycles=n_cycles, skip_cycles=skip, valve=valve)


def _grids(quick: bool) -> dict[str, Any]:
    """The sweep axes (Figs 3.5, 3.8, 3.12, 3.13)."""
    return {
        "freqs": (np.array([100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 800.0, 1000.0]) if quick
                  else np.arange(50.0, 1201.0, 50.0)),
        "springs": (5e3, 50e3) if quick else SPRINGS,
        "diams": (np.array([6.0, 10.0, 16.0]) if quick else np.arange(4.0, 24.1, 2.0)) * 1e-3,
        # beyond Fig 3.12: stiffer springs on larger valves (mass still 1 g), to see whether
        # "close to the limit of the maximum ideal flow" is reachable
        "big_k": (500e3,) if quick else (200e3, 500e3, 1000e3),
        "big_d": (20e-3,) if quick else (14e-3, 20e-3, 24e-3),
        "p_loads": (np.array([40.0, 100.0, 160.0]) if quick else np.arange(20.0, 201.0, 10.0))
        * 1e5,
        "springs_13": (50e3,) if quick else (20e3, 50e3, 100e3),
    }


def _sweep_points(g: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """Every simulated sweep as data: name -> the pump changes of each point."""
    freqs, springs, diams = g["freqs"], g["springs"], g["diams"]
    return {
        "flow_vs_frequency": [dict(driving_frequency=f, valve_spring_stiffness=k)
                              for k in springs for f in freqs],                     # Fig 3.8
        # the 50 kN/m sweep with a saturated-integrator cavitation floor (volume discarded
        # below the vapour pressure) instead of the conservative vapour cavity
        "clamp": [dict(driving_frequency=f, cavitation="clamp") for f in freqs],
        "high_response": [dict(driving_frequency=f, valve_mass=1e-6) for f in freqs],  # 3.5
        "pressure_difference": [dict(driving_frequency=f, valve="ideal") for f in freqs],
        # eq 3.11 read literally: the valve-face displacement also counted while the poppet
        # is pressed into its soft seat (eq 3.16 penetration C_F A_Va dp / (k_Sp + k_St) =
        # 0.27 mm at 90 bar for the 10 mm valve)
        "high_response_literal": [dict(driving_frequency=f, valve_mass=1e-6,
                                       seat_displacement=True) for f in freqs],
        "flow_vs_diameter": [dict(valve_seat_diameter=d, valve_spring_stiffness=k)
                             for k in springs for d in diams],                      # Fig 3.12
        # the caption's "5 kN/mm to 100 kN/mm" read literally (x1000 the text's kN/m)
        "flow_vs_diameter_kn_per_mm": [dict(valve_seat_diameter=d, valve_spring_stiffness=1e3 * k)
                                       for k in (springs[0], springs[-1]) for d in diams],
        "stiff_springs": [dict(valve_seat_diameter=d, valve_spring_stiffness=k)
                          for k in g["big_k"] for d in g["big_d"]],
        "ideal_valve": [dict(valve="ideal")],
        "flow_vs_diameter_literal": [dict(valve_seat_diameter=d, valve_spring_stiffness=k,
                                          seat_displacement=True)
                                     for k in springs for d in diams],
        "flow_vs_load_pressure": [dict(upstream_pressure=p, valve_spring_stiffness=k)
                                  for k in g["springs_13"] for p in g["p_loads"]],  # Fig 3.13
    }


def _run_sweeps(base: PiezoPumpParams, points: dict[str, list[dict]], config: ExperimentConfig,
                n_cycles: int, skip: int) -> dict[str, np.ndarray]:
    """All sweep points in one parallel map; flows [m^3/s] per sweep."""
    jobs = [{"params": base, "n_cycles": n_cycles, "skip": skip, **pt}
            for pts in points.values() for pt in pts]
    flows = iter(config.map(mean_flow_point, jobs, desc="piezo_pump sweeps"))
    return {name: np.array([next(flows) for _ in pts], dtype=float)
            for name, pts in points.items()}


def _histories(pump: PiezoPump, quick: bool) -> dict[str, Any]:
    """Figs 3.6, 3.7, 3.9-3.11: time histories."""
    n_hist = 6 if quick else 12
    spc = 200 if quick else 400
    cases = {
        "fig_3_6_ideal_800hz": (pump.replace(driving_frequency=800.0), "ideal"),
        "fig_3_7_high_response_800hz": (pump.replace(driving_frequency=800.0, valve_mass=1e-6),
                                        "poppet"),
        "fig_3_9_50kn_400hz": (pump, "poppet"),
        "fig_3_10_5kn_400hz": (pump.replace(valve_spring_stiffness=5e3), "poppet"),
        "fig_3_11_50kn_800hz": (pump.replace(driving_frequency=800.0), "poppet"),
    }
    return {name: p.simulate(n_hist, spc, valve) for name, (p, valve) in cases.items()}


def _mass_residual(histories: dict[str, Any], pump: PiezoPump, base: PiezoPumpParams) -> float:
    """Largest volume-balance residual of the last cycle [fraction of the stroke volume]."""
    out = 0.0
    for r in histories.values():
        s = r.cycle(r.n_cycles - 1)
        d_in = r["volume_in"][s][-1] - r["volume_in"][s][0]
        d_out = r["volume_out"][s][-1] - r["volume_out"][s][0]
        dw = r["stored_volume"][s][-1] - r["stored_volume"][s][0]
        out = max(out, abs(d_in - d_out - dw) / (pump.chamber_area * base.free_displacement))
    return out


def _load_demand(q_pk: np.ndarray, p_loads: np.ndarray, springs_13: tuple) -> dict[str, Any]:
    """AW101 load demand (Section 3.3.2.1): cylinder against the 100 kN/mm strut, 35 kN
    peak, 0.35 mm at 18 Hz, actuator area 2.5e-3 m^2. Force and velocity are in
    quadrature, so the demand is the quarter ellipse Q = Q_pk sqrt(1 - (P / P_pk)^2); the
    margin is the smallest pump flow - demand flow over the demand's pressure range, per
    spring (positive: the demand is met everywhere)."""
    act_area, stroke, f_bp = 2.5e-3, 0.35e-3, 18.0
    p_demand = u.kn_per_mm(100.0) * stroke / act_area
    q_demand = act_area * stroke * 2.0 * math.pi * f_bp
    p_curve = np.linspace(0.0, p_demand, 50)
    q_curve = q_demand * np.sqrt(1.0 - (p_curve / p_demand) ** 2)
    p_in_range = p_loads[p_loads <= p_demand]
    q_dem_grid = q_demand * np.sqrt(1.0 - (p_in_range / p_demand) ** 2)
    margins = {_kl(k): float(np.min(q_pk[i, p_loads <= p_demand] - q_dem_grid))
               for i, k in enumerate(springs_13)}
    return {"p_demand": p_demand, "q_demand": q_demand, "p_curve": p_curve,
            "q_curve": q_curve, "margins": margins}


def _kl(k: float) -> str:
    return f"{k / 1e3:g} kN/m"


def _deviations(v: dict[str, Any]) -> list[dict[str, Any]]:
    """The thesis's figures against this model's (key, computed, thesis, reason)."""
    cases = (
        ("ideal_flow_m3_s_100bar", v["q_ideal"], 12e-5,
         "A_Ch f d = 2.463e-3 m^2 x 400 Hz x 116.7 um = 11.5e-5 m^3/s (6.9 l/min); the "
         "thesis rounds to 12e-5 (7.2 l/min)"),
        ("loaded_displacement_um_100bar", v["d_load"] * 1e6, 116.0, "eq 3.2"),
        ("valve_resonance_hz.5", v["res"][5e3], 356.0, "eq 3.20"),
        ("valve_resonance_hz.50", v["res"][50e3], 1130.0, "eq 3.20"),
        ("flow_peak_frequency_hz", v["f_peak"], 400.0,
         "frequency grid of the sweep; the model's 50 kN/m peak lies between grid points"),
        ("peak_current_a", v["current"], 26.0,
         "eq 3.21 with the 500 V amplitude of the 0-1000 V drive"),
        ("temperature_rise_k", v["dtemp"], 140.0,
         "eq 3.22 with the thesis's rounded 29e-3 m^2 and 4.2e-4 m^3 gives 144.8 K; the "
         "exact 56 x 169 mm cylinder (v/A = D/4) gives 140.0 K"),
        ("fig_3_12_best_flow_m3_s", float(max(v["q"]["flow_vs_diameter"].max(),
                                              v["q"]["stiff_springs"].max())), v["q_ideal"],
         "thesis (no printed number): larger valves with matched springs reach 'close to "
         "the limit of the maximum ideal flow' (eq 3.1, 11.5e-5 m^3/s). With the 1 g "
         "valve mass held fixed, as the thesis states, the best flow over 4-24 mm and "
         "5 kN/m-1000 kN/m is this value; the same pump with instantaneous valves gives "
         f"{v['q_ideal_sim']:.3g} m^3/s (fluid and stack compliance), so valve dynamics cost "
         "the rest. The caption's 'kN/mm' is read as the text's kN/m "
         "(fig_3_12_spring_unit_check)"),
        ("load_demand_peak_pressure_bar", u.to_bar(v["demand"]["p_demand"]), 150.0,
         "35 kN on the text's 2.5e-3 m^2 actuator is 140 bar; the printed 150 bar is "
         "the design maximum pressure of Appendix B, which sizes the Heavy piston at "
         "2.33e-3 m^2 (35 kN / 150 bar)"),
        ("load_demand_peak_flow_m3_s", v["demand"]["q_demand"], 0.86e-4,
         "2.5e-3 m^2 x 40 mm/s (0.35 mm at 18 Hz) = 0.99e-4 m^3/s; Appendix B's Heavy "
         "column gives 0.92e-4; the printed 0.86e-4 m^3/s is Appendix B's "
         "Intermediate 2 max flow (24 Hz, 1.63e-3 m^2), apparently copied"),
    )
    return [d for d in (deviation(*c) for c in cases) if d is not None]


def _flow_figure(directory, name: str, title: str, xlabel: str, curves: list[tuple],
                 legend: dict[str, Any] | None = None) -> None:
    """One flow plot: ``curves`` = (x, flow [m^3/s], style, label) ..."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for x, q, style, label in curves:
        if style == "axhline":
            ax.axhline(q * 1e5, color="k", ls=":", label=label)
        elif style == "zero":
            ax.axhline(0.0, color="0.5", lw=0.5)
        else:
            ax.plot(x, q * 1e5, style, ms=3, label=label)
    ax.set(xlabel=xlabel, ylabel="mean flow [1e-5 m^3/s]", title=title)
    ax.grid(True, alpha=0.3)
    ax.legend(**(legend or {}))
    save_figure(fig, directory, name)


def _figures(v: dict[str, Any], directory) -> None:
    g, q = v["grids"], v["q"]
    freqs, springs, diams = g["freqs"], g["springs"], g["diams"]
    side = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "title": "valve spring"}
    _flow_figure(directory, "fig_3_5_high_response_vs_ideal",
                 "Figure 3.5: high-response poppet and pressure-difference valve",
                 "driving frequency [Hz]",
                 [(freqs, q["pressure_difference"], "k-o", "pressure-difference valve"),
                  (freqs, q["high_response"], "C0-s", "high-response poppet (0.001 g)"),
                  (freqs, q["high_response_literal"], "C0--",
                   "high-response poppet, eq 3.11 literal"),
                  (freqs, v["q_linear"], "k:", "linear, eq 3.1-3.2")])
    _flow_figure(directory, "fig_3_8_flow_vs_frequency",
                 "Figure 3.8: flow against frequency, 10 mm 1 g valves", "driving frequency [Hz]",
                 [(freqs, v["q_fk"][i], "-o", _kl(k)) for i, k in enumerate(springs)]
                 + [(freqs, v["q_linear"], "k:", "linear, eq 3.1-3.2"), (None, 0.0, "zero", None)],
                 side)
    _flow_figure(directory, "fig_3_12_flow_vs_diameter",
                 "Figure 3.12: flow at 400 Hz against valve diameter", "valve seat diameter [mm]",
                 [(diams * 1e3, v["q_dk"][i], "-o", _kl(k)) for i, k in enumerate(springs)]
                 + [(None, v["q_ideal"], "axhline", "ideal linear flow (eq 3.1)")], side)
    d = v["demand"]
    _flow_figure(directory, "fig_3_13_flow_vs_load_pressure",
                 "Figure 3.13: flow against load pressure, 400 Hz",
                 "upstream (load) pressure [bar]",
                 [(u.to_bar(g["p_loads"]), v["q_pk"][i], "-o", f"pump, {_kl(k)}")
                  for i, k in enumerate(g["springs_13"])]
                 + [(u.to_bar(d["p_curve"]), d["q_curve"], "k--", "AW101 load demand")])
    for name, r in v["histories"].items():
        _history_figure(name, r, directory)


def _history_figure(name: str, r: Any, directory) -> None:
    plt = pyplot()
    n0 = (r.n_cycles - 3) * r.samples_per_cycle
    t = (r.t[n0:] - r.t[n0]) * 1e3
    fig, axs = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    axs[0].plot(t, r["inlet_flow"][n0:] * 1e5, label="in")
    axs[0].plot(t, r["outlet_flow"][n0:] * 1e5, label="out")
    axs[0].set_ylabel("flow [1e-5 m^3/s]")
    axs[0].legend()
    if r.valve == "ideal":
        axs[1].plot(t, r["inlet_area"][n0:] * 1e6, label="inlet")
        axs[1].plot(t, r["outlet_area"][n0:] * 1e6, label="outlet")
        axs[1].set_ylabel("orifice area [mm^2]")
    else:
        axs[1].plot(t, r["inlet_lift"][n0:] * 1e3, label="inlet")
        axs[1].plot(t, r["outlet_lift"][n0:] * 1e3, label="outlet")
        axs[1].set_ylabel("valve lift [mm]")
    axs[1].legend()
    axs[2].plot(t, u.to_bar(r["chamber_pressure"][n0:]))
    axs[2].set(ylabel="chamber pressure [bar]", xlabel="time [ms]")
    for a in axs:
        a.grid(True, alpha=0.3)
    axs[0].set_title(name.replace("_", " "))
    save_figure(fig, directory, name)


def _save_data(v: dict[str, Any], directory) -> None:
    g, q = v["grids"], v["q"]
    d = v["demand"]
    save_npz(directory / "sweeps.npz", frequencies_hz=g["freqs"],
             springs_n_per_m=np.array(g["springs"]), flow_vs_frequency=v["q_fk"],
             flow_vs_frequency_50kn_clamp=q["clamp"], linear_flow=v["q_linear"],
             high_response_flow=q["high_response"],
             high_response_literal_flow=q["high_response_literal"],
             pressure_difference_flow=q["pressure_difference"], diameters_m=g["diams"],
             flow_vs_diameter=v["q_dk"], flow_vs_diameter_kn_per_mm=v["q_dk_mm"],
             flow_vs_diameter_literal=v["q_dk_literal"], load_pressures_pa=g["p_loads"],
             springs_fig_3_13=np.array(g["springs_13"]), flow_vs_load_pressure=v["q_pk"],
             demand_pressure_pa=d["p_curve"], demand_flow=d["q_curve"])
    save_npz(directory / "histories.npz",
             **{f"{name}__{sig}": x for name, r in v["histories"].items()
                for sig, x in [("t", r.t), *r.signals.items()]})


OPTIONS = (Option("cycles", integer(), "simulated drive cycles per sweep point (default 30; "
                  "--quick 10)"),
           Option("skip_cycles", integer("nonnegative"), "start-up cycles left out of the "
                  "mean flow (default 15; --quick 5)"))


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Run the Chapter 3 sweeps and return the summary."""
    base = PiezoPumpParams.table_3_1() if config.params is None else config.params
    pump = PiezoPump(base)
    quick = config.quick
    n_cycles = config.opt("cycles", 10 if quick else 30)
    skip = config.opt("skip_cycles", 5 if quick else 15)
    if skip >= n_cycles:
        raise ValueError(f"--skip-cycles {skip} must be below --cycles {n_cycles}")
    g = _grids(quick)
    q = _run_sweeps(base, _sweep_points(g), config, n_cycles, skip)
    springs, freqs, diams = g["springs"], g["freqs"], g["diams"]
    v: dict[str, Any] = {
        "grids": g, "q": q,
        "d_load": pump.loaded_displacement(),            # eq 3.2 at 100 bar
        "q_ideal": pump.ideal_flow(),                    # eq 3.1 at 400 Hz
        "res": {k: pump.replace(valve_spring_stiffness=k).valve.resonant_frequency_hz
                for k in (5e3, 50e3)},                   # eq 3.20
        "current": pump.peak_current(),                  # eq 3.21, amplitude 500 V
        "dtemp": pump.temperature_rise(),                # eq 3.22
        "q_fk": q["flow_vs_frequency"].reshape(len(springs), len(freqs)),
        "q_linear": np.array([pump.ideal_flow(frequency=f) for f in freqs]),
        "q_dk": q["flow_vs_diameter"].reshape(len(springs), len(diams)),
        "q_dk_mm": q["flow_vs_diameter_kn_per_mm"].reshape(2, len(diams)),
        "q_dk_literal": q["flow_vs_diameter_literal"].reshape(len(springs), len(diams)),
        "q_pk": q["flow_vs_load_pressure"].reshape(len(g["springs_13"]), len(g["p_loads"])),
        "q_ideal_sim": float(q["ideal_valve"][0]),
        "histories": _histories(pump, quick),
        "n_hist": 6 if quick else 12,
    }
    v["f_peak"] = float(freqs[int(np.argmax(v["q_fk"][springs.index(50e3)]))])
    v["demand"] = _load_demand(v["q_pk"], g["p_loads"], g["springs_13"])
    _figures(v, config.directory)
    _save_data(v, config.directory)
    return _summary(v, pump, base, n_cycles, skip)


def _summary(v: dict[str, Any], pump: PiezoPump, base: PiezoPumpParams, n_cycles: int,
             skip: int) -> dict[str, Any]:
    g, q = v["grids"], v["q"]
    freqs, q_fk, q_dk, q_dk_mm = g["freqs"], v["q_fk"], v["q_dk"], v["q_dk_mm"]
    q_dk_literal, d = v["q_dk_literal"], v["demand"]
    i50 = g["springs"].index(50e3)
    ratio = q["high_response"] / q["pressure_difference"]
    ratio_literal = q["high_response_literal"] / q["pressure_difference"]
    q_cases = {name: r.mean_outlet_flow(v["n_hist"] // 2)
               for name, r in v["histories"].items()}
    low = freqs <= 500.0
    f_peak_clamp = float(freqs[int(np.argmax(q["clamp"]))])
    # eq 3.17: the pressure that lifts the 10 mm valve fully on a 5 kN/mm spring
    full_lift_pa = 5e6 * base.valve.max_lift / (base.valve.seat_area
                                                * base.valve.force_coefficient)
    return {
        "ideal_flow_m3_s_100bar": v["q_ideal"],
        "loaded_displacement_um_100bar": v["d_load"] * 1e6,
        "valve_resonance_hz": {"5": v["res"][5e3], "50": v["res"][50e3]},
        "flow_peak_frequency_hz": v["f_peak"],
        "peak_current_a": v["current"],
        "temperature_rise_k": v["dtemp"],
        "deviations": _deviations(v),
        "chamber_stiffness_pa_per_m3": {**pump.stiffness_components,
                                        "total": pump.total_stiffness},
        "simulated_flow_m3_s_400hz_50kn": q_cases["fig_3_9_50kn_400hz"],
        "simulated_flow_m3_s_400hz_5kn": q_cases["fig_3_10_5kn_400hz"],
        "simulated_flow_m3_s_800hz_50kn": q_cases["fig_3_11_50kn_800hz"],
        "flow_peak_m3_s_50kn": float(q_fk[i50].max()),
        "high_response_to_ideal_ratio_below_500hz": [float(ratio[low].min()),
                                                     float(ratio[low].max())],
        "high_response_to_ideal_ratio_at_max_frequency": float(ratio[-1]),
        "cavitation_model_check": {
            "question": "Section 3.2.2's 'lower saturation limit': a vapour cavity that must be "
                        "refilled (conservative) or a saturated pressure integrator?",
            "flow_peak_frequency_hz_cavity": v["f_peak"],
            "flow_peak_frequency_hz_clamp": f_peak_clamp,
            "flow_m3_s_at_max_frequency_cavity": float(q_fk[i50][-1]),
            "flow_m3_s_at_max_frequency_clamp": float(q["clamp"][-1]),
            "choice": "cavity (PiezoPump default): it conserves volume and reproduces the "
                      "thesis's 50 kN/m peak near 400 Hz and decline above; the clamp creates "
                      "liquid from nothing on every cavitating stroke and moves the peak up",
        },
        "seat_displacement_check": {
            "question": "eq 3.11's A_Va u while the poppet is pressed into its soft seat: fluid "
                        "displacement or contact artefact?",
            "high_response_to_ideal_ratio_below_500hz_literal": [
                float(ratio_literal[low].min()), float(ratio_literal[low].max())],
            "high_response_to_ideal_ratio_below_500hz_off_seat_only": [
                float(ratio[low].min()), float(ratio[low].max())],
            "fig_3_12_flow_at_largest_diameter_m3_s_literal": q_dk_literal[:, -1].tolist(),
            "fig_3_12_flow_at_largest_diameter_m3_s_off_seat_only": q_dk[:, -1].tolist(),
            "choice": "off the seat only (PiezoPump default, plants.poppet.poppet_flow_seated): "
                      "the literal reading turns a shut valve into a piston (0.27 mm travel at "
                      "90 bar for 10 mm, ~1 mm for 20 mm), contradicting Fig 3.5's 'similar "
                      "tendency' and Fig 3.12's gain from larger valves",
        },
        "fig_3_12_best_flow_m3_s": float(q_dk.max()),
        "fig_3_12_best_flow_fraction_of_ideal": float(q_dk.max() / v["q_ideal"]),
        "fig_3_12_stiff_spring_best_flow_m3_s": float(q["stiff_springs"].max()),
        "ideal_valve_flow_m3_s_400hz": v["q_ideal_sim"],
        "fig_3_12_spring_unit_check": {
            "best_flow_m3_s_kn_per_m": float(q_dk.max()),
            "best_flow_m3_s_kn_per_mm": float(q_dk_mm.max()),
            "conclusion": (f"with the caption's kN/mm (5e6-1e8 N/m) the best flow is "
                           f"{q_dk_mm.max() / q_dk.max():.0%} of the kN/m sweep's: the 10 mm valve "
                           f"needs {u.to_bar(full_lift_pa):.0f} bar "
                           "to reach full lift on 5 kN/mm (eq 3.17). The text's kN/m is the "
                           "unit that gives Figure 3.12's flows"),
        },
        "load_demand_peak_pressure_bar": u.to_bar(d["p_demand"]),
        "load_demand_peak_flow_m3_s": d["q_demand"],
        "load_demand_margin_m3_s": d["margins"],
        "mass_balance_residual_fraction_of_stroke_volume": _mass_residual(v["histories"], pump,
                                                                          base),
        "model_notes": [
            "pressures absolute; 'upstream' 100 bar is the outlet load, 'downstream' 10 bar "
            "the inlet supply (Table 3.1)",
            "cavitation: the chamber's stored volume may go negative (a vapour cavity) so the "
            "chamber conserves volume exactly; the pressure floor is the 1 bar vapour pressure",
            "eq 3.14's quadratic loss written Q0|Q0| (opposes reverse flow)",
            "eq 3.11's displacement term applied only off the seat (see "
            "seat_displacement_check)",
            "Figure 3.5's high-response poppet: 0.001 g valve with the nominal 50 kN/m spring "
            "(the thesis does not state the spring)",
        ],
        "n_cycles": n_cycles,
        "skip_cycles": skip,
    }


main = make_main(__name__, run, options=OPTIONS, params=PiezoPumpParams)

if __name__ == "__main__":
    raise SystemExit(main())

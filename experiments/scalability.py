"""Resonant EHA scalability across rotorcraft sizes (Appendix C, eq 4.15, Appendix A indices).

Recomputes every derived row of the Appendix C table from the inputs of
:func:`acsr.params.appendix_sizes` (MTOW, strut stiffness, 0.35 mm stroke, blade-passing
frequency, 150 bar, rod diameter, three pump displacements), checks eq 4.15
(T ~ zeta k ~ zeta MTOW at constant gearing ratio) and the Appendix A indices (182 W
output power, 24 % efficiency for 750 W).

How Appendix C was computed (found by trying definitions against the printed numbers)
---------------------------------------------------------------------------------------
* Dynamic load = k x; piston area = load / 150 bar; piston diameter from area + rod
  area; max flow = A x w; max pressure rise = 150 bar x w (w = 2 pi f_bp).
* "Zero DOF Equivalent Mass" = k / w^2: the mass that resonates with the strut at the
  blade-passing frequency (eq 4.7 with eq 4.3).
* "Single DOF Mass Estimate" = 0.7 x the zero-DOF mass. The thesis does not derive 0.7;
  two computations reproduce it within 1 %: (21.0 Hz / 25 Hz)^2 = 0.706, the shift of the
  single-DOF minimum-torque frequency below the 25 Hz design in §4.2.2.1 (eq 4.12,
  Table 4.1), and the undamped single-DOF anti-resonance factor 1 / (1 + k1 / k_h) with
  k_h = 2 B A^2 / V_To (eq 4.9 referred to the piston) = 0.704 for the Table 4.1 geometry
  at 700 MPa (0.754 at 900 MPa). Appendix C has no fluid volumes, so it cannot be settled
  further; the table keeps 0.7 as an input of the estimate.
* "Maximum Inertia" = (single-DOF mass estimate) x (D/A)^2 (eq 4.3 inverted), for each
  pump displacement D -- all 15 values within 1 %.
* Torques: the printed values are reproduced (rms 3 %) by
  ``T = I_max (A/D) w^2 x |1 - r^2 + 2 j zeta r| = 0.7 (D/A) k x |1 - r^2 + 2 j zeta r|``
  with zeta = 0.3, where the row printed "-10 %" matches r = 1.1 and "+10 %" matches
  r = 0.9: the 0.7 mass factor is applied to the whole torque and the labels are
  interchanged (eq 4.5 with the resonant mass always needs MORE torque above resonance
  than below for zeta = 0.3). The physically consistent eq 4.5 torque of a device
  resonant at f_bp is ``(D/A) k x |1 - r^2 + 2 j zeta r|`` (independent of the inertia):
  about 0.82x the printed "-10 %" and 1.74x the printed "+10 %" rows. Both are in the
  table; the differences are recorded under ``deviations``.
* Appendix A: with force F = F0 sin wt and velocity V0 cos wt, the output power without
  regeneration averages F0 V0 / (2 pi). With the specification's 35 kN and 33.6 mm/s
  this is 187 W (182 W is 34 kN x 33.6 mm/s / 2 pi); 182 W / 750 W = 24 %.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr import units as u
from acsr.params import LinearEHAParams, RotorcraftSize, appendix_sizes
from experiments._common import (
    ExperimentConfig,
    deviation,
    make_main,
    pyplot,
    save_figure,
    save_npz,
    save_text,
)
from plants import SingleDOF, ZeroDOF

DAMPING_RATIO = 0.3  # §4.3
SINGLE_DOF_MASS_FACTOR = 0.7  # Appendix C (see module docstring)

#: Appendix C as printed (None: the "+10 %" row of pump 3 is missing from the text).
PRINTED = {
    "Light 1": dict(load_kn=7, area=0.000467, piston_d_mm=34.9, flow=0.0000257,
                    rise=23600, m0=810, m1=567, inertia=(1.2, 0.238, 0.0594),
                    t_minus=(1.56, 0.71, 0.39), t_plus=(1.23, 0.56, None)),
    "Light 2": dict(load_kn=10.5, area=0.0007, piston_d_mm=38.9, flow=0.0000385,
                    rise=23600, m0=1220, m1=851, inertia=(1.76, 0.44, 0.11),
                    t_minus=(2.3, 1.2, 0.58), t_plus=(1.9, 1.0, None)),
    "Intermediate 1": dict(load_kn=17.5, area=0.00117, piston_d_mm=45.9, flow=0.0000616,
                           rise=22600, m0=2200, m1=1540, inertia=(3.12, 0.733, 0.183),
                           t_minus=(3.8, 1.8, 0.9), t_plus=(3.2, 1.5, None)),
    "Intermediate 2": dict(load_kn=24.5, area=0.00163, piston_d_mm=54.6, flow=0.0000862,
                           rise=22600, m0=3080, m1=2150, inertia=(4.42, 1.08, 0.271),
                           t_minus=(5.3, 2.6, 1.3), t_plus=(4.4, 2.3, None)),
    "Heavy": dict(load_kn=35, area=0.00233, piston_d_mm=62.2, flow=0.0000924,
                  rise=17000, m0=7820, m1=5470, inertia=(3.05, 0.825, 0.206),
                  t_minus=(4.0, 2.1, 1.0), t_plus=(3.3, 1.7, None)),
}

APPENDIX_A = dict(power_w=182.0, efficiency=0.24, supply_w=750.0, force_n=35e3,
                  velocity_m_per_s=33.6e-3)


def dynamic_factor(r: float, zeta: float) -> float:
    """|1 - r^2 + 2 j zeta r|: eq 4.5 normalised by k, at r = f / f_resonance [-]."""
    return abs(complex(1.0 - r * r, 2.0 * zeta * r))


def size_row(size: RotorcraftSize, zeta: float = DAMPING_RATIO) -> dict[str, Any]:
    """Recompute one Appendix C column from its inputs (SI inside, table units out)."""
    k, x, f = size.strut_stiffness, size.dynamic_stroke, size.blade_passing_frequency
    w = 2.0 * math.pi * f
    load = k * x
    area = load / size.max_pressure
    rod_area = math.pi * size.rod_diameter**2 / 4.0
    m0 = k / w**2  # eq 4.7 + eq 4.3: mass resonating with k at f_bp
    m1 = SINGLE_DOF_MASS_FACTOR * m0
    pumps = []
    for d in size.pump_displacements:
        inertia = m1 * (d / area) ** 2  # eq 4.3 inverted
        # a zero-DOF device resonant at f_bp (eq 4.5, eq 4.14)
        z = ZeroDOF.from_damping_ratio(k, area, d, m0 * (d / area) ** 2, zeta)
        t_minus = float(z.torque_amplitude(0.9 * z.antiphase_frequency_hz, x))
        t_plus = float(z.torque_amplitude(1.1 * z.antiphase_frequency_hz, x))
        # Appendix C's method (module docstring): 0.7 x, labels interchanged
        app_minus = inertia * (area / d) * w * w * x * dynamic_factor(1.1, zeta)
        app_plus = inertia * (area / d) * w * w * x * dynamic_factor(0.9, zeta)
        pumps.append({
            "pump_displacement_cm3_per_rev": u.to_cm3_per_rev(d),
            "gear_ratio_rad_per_m": area / d,
            "maximum_inertia_kg_cm2": u.to_kg_cm2(inertia),
            "torque_minus_10pct_nm": t_minus,
            "torque_plus_10pct_nm": t_plus,
            "appendix_c_method_torque_minus_10pct_nm": app_minus,
            "appendix_c_method_torque_plus_10pct_nm": app_plus,
        })
    return {
        "name": size.name,
        "mtow_kg": size.mtow,
        "strut_stiffness_kn_per_mm": u.to_kn_per_mm(k),
        "dynamic_stroke_mm": x * 1e3,
        "blade_passing_frequency_hz": f,
        "dynamic_load_kn": load / 1e3,
        "piston_area_m2": area,
        "piston_diameter_mm": math.sqrt(4.0 * (area + rod_area) / math.pi) * 1e3,
        "max_flow_m3_per_s": area * x * w,
        "max_pressure_rise_bar_per_s": u.to_bar(size.max_pressure) * w,
        "zero_dof_equivalent_mass_kg": m0,
        "single_dof_mass_estimate_kg": m1,
        "pumps": pumps,
    }


def mass_factor_candidates() -> dict[str, float]:
    """Computations that could give Appendix C's 0.7 single-DOF mass factor [-]."""
    s900 = SingleDOF.table_4_1()
    z = ZeroDOF.table_4_1()
    p = LinearEHAParams.table_4_1()

    def series_factor(bulk_modulus: float) -> float:
        k_h = 2.0 * bulk_modulus * p.piston_area**2 / p.fluid_volume  # eq 4.9 at the piston
        return 1.0 / (1.0 + p.strut_stiffness / k_h)

    f1 = s900.minimum_torque_frequency_hz()
    return {
        "single_dof_min_torque_over_25hz_squared": (f1 / 25.0) ** 2,
        "undamped_antiresonance_factor_table_4_1_700mpa": series_factor(700e6),
        "undamped_antiresonance_factor_table_4_1_900mpa": series_factor(900e6),
        "single_over_zero_dof_min_torque_squared": (f1 / z.minimum_torque_frequency_hz()) ** 2,
        "single_dof_min_torque_over_eq_4_7_squared": (f1 / z.antiphase_frequency_hz) ** 2,
    }


def appendix_a_power(force_n: float, velocity_m_per_s: float, n: int = 200001) -> float:
    """Mean output power without regeneration for F = F0 sin, v = V0 cos [W]
    (integrated numerically; equals F0 V0 / (2 pi))."""
    ph = np.linspace(0.0, 2.0 * math.pi, n)
    p = force_n * np.sin(ph) * velocity_m_per_s * np.cos(ph)
    return float(np.trapezoid(np.maximum(p, 0.0), ph) / (2.0 * math.pi))


def _table_deviations(rows: list[dict[str, Any]]) -> tuple[list, np.ndarray]:
    """Every recomputed Appendix C entry against the printed one (rows gain
    ``printed``); and the reconstructed method's relative torque errors."""
    devs: list[dict[str, Any] | None] = []
    torque_reason_m = ("eq 4.5 for a device resonant at f_bp gives (D/A) k x |1 - r^2 + 2j "
                       "zeta r| at r = 0.9; the printed row is 0.7 x that at r = 1.1 "
                       "(single-DOF mass factor on the whole torque, labels interchanged)")
    torque_reason_p = ("eq 4.5 at r = 1.1; the printed '+10 %' row is 0.7 x eq 4.5 at r = 0.9 "
                       "(labels interchanged)")
    method_errors = []
    for row in rows:
        pr = PRINTED[row["name"]]
        name = row["name"]
        for key, printed, reason in (
            ("dynamic_load_kn", pr["load_kn"], "k x"),
            ("piston_area_m2", pr["area"], "k x / 150 bar"),
            ("piston_diameter_mm", pr["piston_d_mm"], "area + rod area"),
            ("max_flow_m3_per_s", pr["flow"], "A x w"),
            ("max_pressure_rise_bar_per_s", pr["rise"], "150 bar x w"),
            ("zero_dof_equivalent_mass_kg", pr["m0"], "k / w^2"),
            ("single_dof_mass_estimate_kg", pr["m1"], "0.7 x k / w^2"),
        ):
            devs.append(deviation(f"{name}.{key}", row[key], printed, reason))
        row["printed"] = pr
        for j, pump in enumerate(row["pumps"]):
            tag = f"{name}.pump{j + 1}"
            devs.append(deviation(f"{tag}.maximum_inertia_kg_cm2", pump["maximum_inertia_kg_cm2"],
                                  pr["inertia"][j], "0.7 k/w^2 (D/A)^2"))
            devs.append(deviation(f"{tag}.torque_minus_10pct_nm", pump["torque_minus_10pct_nm"],
                                  pr["t_minus"][j], torque_reason_m))
            method_errors.append(pump["appendix_c_method_torque_minus_10pct_nm"]
                                 / pr["t_minus"][j] - 1.0)
            if pr["t_plus"][j] is not None:
                devs.append(deviation(f"{tag}.torque_plus_10pct_nm", pump["torque_plus_10pct_nm"],
                                      pr["t_plus"][j], torque_reason_p))
                method_errors.append(pump["appendix_c_method_torque_plus_10pct_nm"]
                                     / pr["t_plus"][j] - 1.0)
            for which, printed in (("minus", pr["t_minus"][j]), ("plus", pr["t_plus"][j])):
                if printed is None:
                    continue
                devs.append(deviation(
                    f"{tag}.appendix_c_method_torque_{which}_10pct_nm",
                    pump[f"appendix_c_method_torque_{which}_10pct_nm"], printed,
                    "reconstructed Appendix C method; every other printed torque is within "
                    "5 % of it (2-figure rounding). This one breaks the column pattern: "
                    "torque per cm^3/rev is 1.30 N m here against 1.11-1.20 for every other "
                    "pump, so a misprint in the table is likely"))
    return devs, np.asarray(method_errors)


def _eq_4_15(rows: list[dict[str, Any]], sizes: list) -> list[dict[str, Any]]:
    """eq 4.15: at a constant gearing ratio (Light 1, pump 1) T ~ zeta k ~ zeta MTOW."""
    n_const = rows[0]["pumps"][0]["gear_ratio_rad_per_m"]
    eq415 = []
    for s in sizes:
        c = DAMPING_RATIO * 2.0 * math.sqrt(s.strut_stiffness * s.strut_stiffness
                                            / (2 * math.pi * s.blade_passing_frequency) ** 2)
        # eq 4.5 at resonance
        t_res = c * 2 * math.pi * s.blade_passing_frequency * s.dynamic_stroke / n_const
        eq415.append({"name": s.name, "mtow_kg": s.mtow, "damping_n_s_per_m": c,
                      "torque_at_resonance_nm": t_res,
                      "torque_per_mtow_nm_per_tonne": t_res / (s.mtow / 1000.0)})
    return eq415


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Recompute Appendix C, eq 4.15 and the Appendix A indices; write figures and data."""
    out = config.directory
    sizes = appendix_sizes()
    rows = [size_row(s) for s in sizes]

    devs, method_errors = _table_deviations(rows)
    eq415 = _eq_4_15(rows, sizes)
    per_tonne = np.array([e["torque_per_mtow_nm_per_tonne"] for e in eq415])

    power = appendix_a_power(APPENDIX_A["force_n"], APPENDIX_A["velocity_m_per_s"])
    eff = APPENDIX_A["power_w"] / APPENDIX_A["supply_w"]
    devs.append(deviation("appendix_a_output_power_w", power, APPENDIX_A["power_w"],
                          "F0 V0 / (2 pi) with 35 kN and 33.6 mm/s"))

    summary: dict[str, Any] = {
        "light1_zero_dof_equivalent_mass_kg": rows[0]["zero_dof_equivalent_mass_kg"],
        "heavy_zero_dof_equivalent_mass_kg": rows[-1]["zero_dof_equivalent_mass_kg"],
        "table": rows,
        "single_dof_mass_factor": SINGLE_DOF_MASS_FACTOR,
        "single_dof_mass_factor_candidates": mass_factor_candidates(),
        "appendix_c_torque_method": (
            "T = I_max (A/D) w^2 x |1 - r^2 + 2j zeta r| = 0.7 (D/A) k x |...|, zeta = 0.3, "
            "printed '-10 %' <-> r = 1.1, '+10 %' <-> r = 0.9"),
        "appendix_c_method_torque_rms_relative_error": float(np.sqrt(np.mean(method_errors**2))),
        "appendix_c_method_torque_max_relative_error": float(np.max(np.abs(method_errors))),
        "eq_4_15": eq415,
        "eq_4_15_torque_per_mtow_spread": float(per_tonne.max() / per_tonne.min() - 1.0),
        "appendix_a_output_power_w": power,
        "appendix_a_output_power_formula_w": APPENDIX_A["force_n"]
        * APPENDIX_A["velocity_m_per_s"] / (2 * math.pi),
        "appendix_a_efficiency": eff,
        "appendix_a_efficiency_from_computed_power": power / APPENDIX_A["supply_w"],
        "thesis": {
            "light1_zero_dof_equivalent_mass_kg": {"value": 810, "source": "Appendix C"},
            "heavy_zero_dof_equivalent_mass_kg": {"value": 7820, "source": "Appendix C"},
            "appendix_a_output_power_w": {"value": 182, "source": "Appendix A"},
            "appendix_a_efficiency": {"value": 0.24, "source": "Appendix A (i)"},
        },
    }
    devs.append(deviation("appendix_a_efficiency", eff, 0.24, "182 / 750"))
    summary["deviations"] = [d for d in devs if d is not None]
    save_npz(out / "scalability.npz",
             mtow_kg=np.array([r["mtow_kg"] for r in rows]),
             zero_dof_mass_kg=np.array([r["zero_dof_equivalent_mass_kg"] for r in rows]),
             single_dof_mass_kg=np.array([r["single_dof_mass_estimate_kg"] for r in rows]),
             inertia_kg_cm2=np.array([[p["maximum_inertia_kg_cm2"] for p in r["pumps"]]
                                      for r in rows]),
             torque_minus_nm=np.array([[p["torque_minus_10pct_nm"] for p in r["pumps"]]
                                       for r in rows]),
             torque_plus_nm=np.array([[p["torque_plus_10pct_nm"] for p in r["pumps"]]
                                      for r in rows]))
    _write_csv(out / "appendix_c_table.csv", rows)
    _figure(config, rows)
    return summary


def _write_csv(path, rows: list[dict[str, Any]]) -> None:
    """The recomputed Appendix C table, one line per (size, pump), with the printed values."""
    import csv
    import io

    cols = ["name", "mtow_kg", "strut_stiffness_kn_per_mm", "blade_passing_frequency_hz",
            "dynamic_load_kn", "piston_area_m2", "piston_diameter_mm", "max_flow_m3_per_s",
            "max_pressure_rise_bar_per_s", "zero_dof_equivalent_mass_kg",
            "single_dof_mass_estimate_kg"]
    pcols = ["pump_displacement_cm3_per_rev", "maximum_inertia_kg_cm2", "torque_minus_10pct_nm",
             "torque_plus_10pct_nm", "appendix_c_method_torque_minus_10pct_nm",
             "appendix_c_method_torque_plus_10pct_nm"]
    fh = io.StringIO(newline="")
    w = csv.writer(fh)
    w.writerow(cols + ["pump"] + pcols + ["printed_inertia_kg_cm2", "printed_torque_minus_nm",
                                           "printed_torque_plus_nm"])
    for r in rows:
        for j, pump in enumerate(r["pumps"]):
            pr = r["printed"]
            w.writerow([r[c] for c in cols] + [j + 1] + [pump[c] for c in pcols]
                       + [pr["inertia"][j], pr["t_minus"][j],
                          "" if pr["t_plus"][j] is None else pr["t_plus"][j]])
    save_text(path, fh.getvalue())


def _figure(config: ExperimentConfig, rows: list[dict[str, Any]]) -> None:
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    mtow = [r["mtow_kg"] / 1000 for r in rows]
    for j, marker in enumerate("osd"):
        a1.plot(mtow, [r["pumps"][j]["torque_minus_10pct_nm"] for r in rows], marker + "-",
                label=f"pump {j + 1}, eq 4.5 r = 0.9")
        a1.plot(mtow, [r["printed"]["t_minus"][j] for r in rows], marker, mfc="none",
                color="k", label=f"pump {j + 1}, printed '-10 %'" if j == 0 else None)
        a2.semilogy(mtow, [r["pumps"][j]["maximum_inertia_kg_cm2"] for r in rows],
                    marker + "-", label=f"pump {j + 1}")
    a1.set(xlabel="MTOW [t]", ylabel="Torque [N m]", title="Appendix C torque (zeta = 0.3)")
    a2.set(xlabel="MTOW [t]", ylabel="Maximum inertia [kg cm^2]", title="Appendix C inertia")
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=7)
    save_figure(fig, config.directory, "appendix_c_scalability")


main = make_main(__name__, run)

if __name__ == "__main__":
    raise SystemExit(main())

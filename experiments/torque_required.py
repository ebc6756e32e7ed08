"""Torque required to null the fuselage force, zero- and single-DOF models (Figs 4.7, 4.8, 4.10).

Reproduces Figures 4.7 (5-30 Hz) and 4.8 (5-100 Hz) of |T_Mo/X| for the Table 4.1 models
(eq 4.5, eq 4.12) and Figure 4.10 (the Light 1 device for damping ratios 0.05, 0.1, 0.3),
and the torque of §4.3 (0.35 mm, damping ratio 0.3, 90 % of the resonant frequency).

Findings (THESIS_NOTES items settled by computation)
-----------------------------------------------------
* Zero-DOF minimum-torque frequency: eq 4.5 with Table 4.1 has its minimum at exactly
  ``sqrt(k/m - c^2/(2 m^2)) / 2 pi = 23.64 Hz``; §4.2.2.1 reads 24.2 Hz off Figure 4.7
  (2.3 % away, a figure reading). No documented parameter set puts the minimum at
  24.2 Hz: that needs a damping ratio of 0.266 instead of 0.3 (see the summary's
  ``zero_dof_min_torque_candidates``).
* Light 1 torque: eq 4.5 with Table 4.1 at 0.9 x the eq 4.7 frequency gives 1.74 Nm for
  0.35 mm (the torque is ``(D/A) k x |1 - r^2 + 2 j zeta r|`` whatever the inertia, so
  only D/A, k, x, r and zeta matter). The printed 1.9 Nm is not reproduced by any
  candidate at 90 % (listed in ``light1_torque_candidates``); the closest is the
  Appendix C Light 1 geometry (467 mm^2, 1.35 cm^3/rev): 1.84 Nm at 90 %, and 1.93 Nm AT
  resonance (2 zeta k x D/A), which suggests the 1.9 Nm was worked with the Appendix C
  Light 1 pump. Recorded under ``deviations``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr import units as u
from acsr.params import LinearEHAParams, appendix_sizes
from experiments._common import (
    ExperimentConfig,
    deviation,
    make_main,
    pyplot,
    save_figure,
    save_npz,
)
from plants import SingleDOF, ZeroDOF

#: Thesis values (Henderson 2012) these results are compared with.
THESIS = {
    "zero_dof_min_torque_hz": (24.2, "§4.2.2.1, read off Figure 4.7"),
    "single_dof_min_torque_hz": (21.0, "§4.2.2.1, Figure 4.7"),
    "single_dof_torque_21hz_nm_per_m": (4600.0, "§4.2.2.1, Figure 4.8 (900 MPa)"),
    "single_dof_torque_42hz_nm_per_m": (22700.0, "§4.2.2.1, Figure 4.8 (900 MPa)"),
    "light1_torque_nm": (1.9, "§4.3 (0.35 mm, zeta 0.3, 90 % of resonance)"),
}

BULK_MODULI_MPA = (300.0, 500.0, 700.0, 900.0)
LIGHT1_DAMPING_RATIOS = (0.05, 0.1, 0.3)
STROKE = u.mm(0.35)  # §4.3 design displacement amplitude [m]


def _zero_dof_min_candidates() -> dict[str, Any]:
    """Candidate definitions for the 24.2 Hz of Figure 4.7 [Hz]."""
    p = LinearEHAParams.table_4_1()
    z = ZeroDOF.table_4_1()
    z_printed_c = ZeroDOF.from_params(p)  # c = 7.3e4 exactly as printed
    z_152 = ZeroDOF.from_damping_ratio(p.strut_stiffness, p.piston_area, u.cm3_per_rev(1.52),
                                       p.inertia, 0.3)
    single_limit = SingleDOF.table_4_1().zero_dof()
    # damping ratio that would put the minimum at 24.2 Hz: w^2 = k/m (1 - 2 zeta^2)
    w = 2 * math.pi * 24.2
    zeta_needed = math.sqrt(max(0.0, (1.0 - w * w * z.equivalent_mass / z.strut_stiffness) / 2.0))
    return {
        "eq_4_5_minimum_zeta_0.3": z.minimum_torque_frequency_hz(),
        "eq_4_5_minimum_printed_c_7.3e4": z_printed_c.minimum_torque_frequency_hz(),
        "eq_4_7_antiphase": z.antiphase_frequency_hz,
        "eq_4_5_minimum_with_D_1.52cc": z_152.minimum_torque_frequency_hz(),
        "eq_4_5_minimum_with_c_equal_c1_plus_n2_c2": single_limit.minimum_torque_frequency_hz(),
        "damping_ratio_needed_for_24.2_hz": zeta_needed,
    }


def _light1_candidates() -> dict[str, float]:
    """Candidate readings of the §4.3 Light 1 torque (0.35 mm, zeta 0.3, 90 %) [N m]."""
    z = ZeroDOF.table_4_1()
    s = SingleDOF.table_4_1()
    light1 = appendix_sizes()[0]
    area = light1.strut_stiffness * light1.dynamic_stroke / light1.max_pressure
    zc = ZeroDOF.from_damping_ratio(light1.strut_stiffness, area, light1.pump_displacements[0],
                                    u.kg_cm2(1.2), 0.3)
    p = LinearEHAParams.table_4_1()
    z152 = ZeroDOF.from_damping_ratio(p.strut_stiffness, p.piston_area, u.cm3_per_rev(1.52),
                                      p.inertia, 0.3)
    return {
        "table_4_1_zero_dof_0.9_x_eq_4_7_frequency": float(
            z.torque_amplitude(0.9 * z.antiphase_frequency_hz, STROKE)),
        "table_4_1_zero_dof_at_0.9_x_25_hz": float(z.torque_amplitude(22.5, STROKE)),
        "table_4_1_zero_dof_0.9_x_min_torque_frequency": float(
            z.torque_amplitude(0.9 * z.minimum_torque_frequency_hz(), STROKE)),
        "table_4_1_zero_dof_1.1_x_eq_4_7_frequency": float(
            z.torque_amplitude(1.1 * z.antiphase_frequency_hz, STROKE)),
        "table_4_1_single_dof_900mpa_0.9_x_min_torque_frequency": float(
            s.torque_amplitude(0.9 * s.minimum_torque_frequency_hz(), STROKE)),
        "zero_dof_D_1.52cc_0.9_x_eq_4_7": float(
            z152.torque_amplitude(0.9 * z152.antiphase_frequency_hz, STROKE)),
        "appendix_c_light1_pump1_0.9_x_eq_4_7": float(
            zc.torque_amplitude(0.9 * zc.antiphase_frequency_hz, STROKE)),
        "appendix_c_light1_pump1_at_eq_4_7_resonance": float(
            zc.torque_amplitude(zc.antiphase_frequency_hz, STROKE)),
        "table_4_1_zero_dof_at_eq_4_7_resonance": float(
            z.torque_amplitude(z.antiphase_frequency_hz, STROKE)),
    }


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Compute the torque-required curves and key values; write figures and data."""
    n = 400 if config.quick else 4000
    out = config.directory
    z = ZeroDOF.table_4_1()
    singles = {b: SingleDOF.table_4_1(bulk_modulus=u.mpa(b)) for b in BULK_MODULI_MPA}
    s900 = singles[900.0]

    f_47 = np.linspace(5.0, 30.0, n)
    f_48 = np.linspace(5.0, 100.0, n)
    data: dict[str, np.ndarray] = {"f_fig_4_7_hz": f_47, "f_fig_4_8_hz": f_48}
    data["fig_4_7_zero_dof_nm_per_m"] = np.abs(z.torque_response(f_47))
    data["fig_4_7_single_dof_900mpa_nm_per_m"] = np.abs(s900.torque_response(f_47))
    data["fig_4_8_zero_dof_nm_per_m"] = np.abs(z.torque_response(f_48))
    for b, s in singles.items():
        data[f"fig_4_8_single_dof_{int(b)}mpa_nm_per_m"] = np.abs(s.torque_response(f_48))

    # Figure 4.10: Light 1 scale device (Table 4.1, the 2-tonne 25 Hz basis of §4.3)
    p = LinearEHAParams.table_4_1()
    light1 = {zeta: ZeroDOF.from_damping_ratio(p.strut_stiffness, p.piston_area,
                                               p.pump_displacement, p.inertia, zeta)
              for zeta in LIGHT1_DAMPING_RATIOS}
    f_410 = np.geomspace(5.0, 100.0, n)
    data["f_fig_4_10_hz"] = f_410
    for zeta, m in light1.items():
        h = m.torque_response(f_410)
        data[f"fig_4_10_zeta_{zeta}_nm_per_m"] = np.abs(h)
        data[f"fig_4_10_zeta_{zeta}_phase_deg"] = np.degrees(np.angle(h))
    save_npz(out / "torque_required.npz", **data)

    zl = light1[0.3]
    f_light = 0.9 * zl.antiphase_frequency_hz
    summary: dict[str, Any] = {
        "zero_dof_min_torque_hz": z.minimum_torque_frequency_hz(),
        "single_dof_min_torque_hz": s900.minimum_torque_frequency_hz(),
        "single_dof_torque_21hz_nm_per_m": float(np.abs(s900.torque_response(21.0))),
        "single_dof_torque_42hz_nm_per_m": float(np.abs(s900.torque_response(42.0))),
        "light1_torque_nm": float(zl.torque_amplitude(f_light, STROKE)),
        "light1_torque_frequency_hz": f_light,
        "zero_dof_antiphase_hz": z.antiphase_frequency_hz,
        "zero_dof_damping_n_s_per_m": z.damping,
        "single_dof_hydraulic_stiffness_nm_per_rad": s900.hydraulic_stiffness,
        "single_dof_min_torque_hz_by_bulk_modulus_mpa": {
            str(int(b)): s.minimum_torque_frequency_hz() for b, s in singles.items()},
        "zero_dof_min_torque_candidates": _zero_dof_min_candidates(),
        "light1_torque_candidates": _light1_candidates(),
        "thesis": {k: {"value": v, "source": src} for k, (v, src) in THESIS.items()},
        "notes": [
            "Zero-DOF minimum: eq 4.5 is exact (23.64 Hz); the thesis's 24.2 Hz is a reading "
            "off Figure 4.7 (2.3 % away, within the 5 % threshold); putting the minimum at "
            "24.2 Hz would need a damping ratio of 0.266 rather than 0.3.",
            "Light 1 torque is computed from Table 4.1 (the 2-tonne, 25 Hz Light 1 basis of "
            "§4.3) at 0.9 x the eq 4.7 frequency; T = (D/A) k x |1 - r^2 + 2j zeta r| "
            "does not depend on the inertia.",
        ],
    }
    devs = [
        deviation(key, summary[key], THESIS[key][0], reason)
        for key, reason in (
            ("zero_dof_min_torque_hz", "figure reading; eq 4.5 minimum is exact"),
            ("single_dof_min_torque_hz", "eq 4.12"),
            ("single_dof_torque_21hz_nm_per_m", "eq 4.12"),
            ("single_dof_torque_42hz_nm_per_m", "eq 4.12"),
            ("light1_torque_nm",
             "eq 4.5 with Table 4.1 gives 1.74 Nm at 0.9 x 26.1 Hz; no candidate parameter "
             "set at 90 % of resonance gives 1.9 Nm (closest: Appendix C Light 1 geometry, "
             "1.84 Nm; the same geometry AT resonance gives 1.93 Nm); see "
             "light1_torque_candidates"),
        )
    ]
    summary["deviations"] = [d for d in devs if d is not None]

    _figures(config, data, singles)
    return summary


def _figures(config: ExperimentConfig, data: dict[str, np.ndarray], singles) -> None:
    plt = pyplot()
    out = config.directory
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(data["f_fig_4_7_hz"], data["fig_4_7_zero_dof_nm_per_m"], label="zero DOF (eq 4.5)")
    ax.plot(data["f_fig_4_7_hz"], data["fig_4_7_single_dof_900mpa_nm_per_m"],
            label="single DOF, 900 MPa (eq 4.12)")
    ax.set(xlabel="Frequency [Hz]", ylabel="|T/X| [N m/m]",
           title="Figure 4.7: torque to null the fuselage force (Table 4.1)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    save_figure(fig, out, "fig_4_7_torque_required")

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogy(data["f_fig_4_8_hz"], data["fig_4_8_zero_dof_nm_per_m"], "k", label="zero DOF")
    for b in singles:
        ax.semilogy(data["f_fig_4_8_hz"], data[f"fig_4_8_single_dof_{int(b)}mpa_nm_per_m"],
                    label=f"single DOF, {int(b)} MPa")
    ax.set(xlabel="Frequency [Hz]", ylabel="|T/X| [N m/m]",
           title="Figure 4.8: torque required up to 100 Hz")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    save_figure(fig, out, "fig_4_8_torque_required_100hz")

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
    for zeta in LIGHT1_DAMPING_RATIOS:
        a1.loglog(data["f_fig_4_10_hz"], data[f"fig_4_10_zeta_{zeta}_nm_per_m"],
                  label=f"zeta = {zeta}")
        a2.semilogx(data["f_fig_4_10_hz"], data[f"fig_4_10_zeta_{zeta}_phase_deg"])
    a1.set(ylabel="|T/X| [N m/m]", title="Figure 4.10: Light 1, zero DOF (eq 4.5)")
    a2.set(xlabel="Frequency [Hz]", ylabel="Phase [deg]")
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
    a1.legend()
    save_figure(fig, out, "fig_4_10_light1_damping")


main = make_main(__name__, run)

if __name__ == "__main__":
    raise SystemExit(main())

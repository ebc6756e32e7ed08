"""Passive fuselage force per displacement, zero/single DOF and bulk modulus (Figs 4.9, 6.11).

Figure 4.9: |F_Fu/X| up to 100 Hz for the Table 4.1 models (eq 4.6, eq 4.13). Figure 6.11:
the Table 6.1 passive fit for bulk moduli 100 MPa ... infinite (the zero-DOF model,
k2 -> infinity, with c = c1 + (A/D)^2 c2 so that it is the true limit of eq 4.13),
with the baseline strut of eq 6.1 for reference.

Findings (THESIS_NOTES items settled by computation)
-----------------------------------------------------
* Table 6.1 prints k2 = 11.5 N m/rad beside B = 700 MPa, but eq 4.9 with the table's
  own D = 1.5 cm^3/rev and V_To = 8.9 cm^3 gives 8.96 N m/rad; 11.5 N m/rad is what
  900 MPa gives (Table 4.1), so the row was carried over from Table 4.1. Figure 6.11 is
  labelled by bulk modulus, so its curves follow eq 4.9; k2 is derived here, never
  copied. The effect is small near the isolation notch: 18.12 Hz (k2 = 8.96) versus
  18.69 Hz (k2 = 11.5), both below the 20 Hz passive minimum measured (§6.1.3).
* Isolation band (§6.1.1 "bandwidth from 16.0 Hz to 20.3 Hz"): the text does not define
  the edges. Here it is the band around the notch where the single-DOF passive force is
  at least 3 dB below the baseline strut of eq 6.1 (|F/X| < sqrt(k^2 + (c_St w)^2) /
  sqrt(2), c_St = 40 kN s/m), and Q = notch frequency / band width. (Below the plain
  baseline is no band at all for the linear model: with c1 < c_St it is below the
  baseline from 0 Hz.) The linear model's band is a prediction, not the
  measured Figure 6.3 (which includes friction, leakage and free play).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.optimize import brentq

from acsr import units as u
from experiments._common import (
    ExperimentConfig,
    deviation,
    make_main,
    pyplot,
    save_figure,
    save_npz,
)
from plants import SingleDOF, ZeroDOF, baseline_strut_force

#: Bulk moduli of Figure 6.11 [MPa] (plus infinity = zero DOF).
FIG_6_11_BULK_MODULI_MPA = (100.0, 300.0, 500.0, 700.0)
#: Bulk moduli drawn in Figure 4.9 [MPa] (plus infinity).
FIG_4_9_BULK_MODULI_MPA = (300.0, 500.0, 700.0, 900.0)

THESIS = {
    "single_dof_peak_hz": (None, "Figure 4.9 shows a distinct peak; no value printed"),
    "single_dof_min_hz": (None, "Figure 4.9; no value printed"),
    "table_6_1_hydraulic_stiffness_nm_per_rad": (11.5, "Table 6.1 (beside B = 700 MPa)"),
    "experiment_passive_min_hz": (20.0, "§6.1.3: passive minimum of experiment at 20 Hz"),
    "isolation_band_hz": ([16.0, 20.3], "§6.1.1, Figure 6.3 (measured)"),
    "quality_factor": (4.7, "§6.1.1, Figure 6.3 (measured)"),
}


def isolation_band_hz(model: SingleDOF, strut_damping: float = 40e3,
                      level: float = 1.0 / math.sqrt(2.0),
                      f_max_hz: float = 100.0) -> tuple[float, float]:
    """Isolation band [Hz]: where the passive |F/X| (eq 4.13) is below ``level`` times the
    baseline strut (eq 6.1), around the isolation notch.

    Parameters
    ----------
    model : SingleDOF
        The linear model.
    strut_damping : float
        Baseline strut damping c_St [N s/m] (40 kN s/m, §6.1.1).
    level : float
        Fraction of the baseline [-]; 1/sqrt(2) = at least 3 dB attenuation.
    f_max_hz : float
        Upper end of the search [Hz].

    Raises
    ------
    ValueError
        If the passive force never falls below ``level`` x baseline.
    """
    base = baseline_strut_force(model.strut_stiffness, strut_damping)
    num = np.asarray(base.num[0][0], dtype=float)

    def excess(f: float) -> float:
        b = abs(np.polyval(num, 2j * math.pi * f))
        return float(abs(model.passive_force_response(f)) - level * b)

    grid = np.linspace(0.5, f_max_hz, 4000)
    vals = np.array([excess(f) for f in grid])
    i_notch = int(np.argmin(vals))
    if vals[i_notch] >= 0:
        raise ValueError(f"passive force is never below {level:.3g} x the baseline strut")
    i0 = i_notch
    while i0 > 0 and vals[i0 - 1] < 0:
        i0 -= 1
    i1 = i_notch
    while i1 + 1 < grid.size and vals[i1 + 1] < 0:
        i1 += 1
    lo = brentq(excess, grid[i0 - 1], grid[i0]) if i0 > 0 else grid[0]
    hi = brentq(excess, grid[i1], grid[i1 + 1]) if i1 + 1 < grid.size else grid[-1]
    return float(lo), float(hi)


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Compute the passive transmissibility curves and key values; write figures and data."""
    n = 500 if config.quick else 5000
    out = config.directory
    f = np.linspace(0.5, 100.0, n)
    data: dict[str, np.ndarray] = {"f_hz": f}

    # Figure 4.9: Table 4.1
    z41 = ZeroDOF.table_4_1()
    data["fig_4_9_zero_dof_n_per_m"] = np.abs(z41.passive_force_response(f))
    s41 = {b: SingleDOF.table_4_1(bulk_modulus=u.mpa(b)) for b in FIG_4_9_BULK_MODULI_MPA}
    for b, s in s41.items():
        data[f"fig_4_9_single_dof_{int(b)}mpa_n_per_m"] = np.abs(s.passive_force_response(f))
    s900 = s41[900.0]

    # Figure 6.11: Table 6.1
    s61 = {b: SingleDOF.table_6_1(bulk_modulus=u.mpa(b)) for b in FIG_6_11_BULK_MODULI_MPA}
    z61 = s61[700.0].zero_dof()
    for b, s in s61.items():
        data[f"fig_6_11_single_dof_{int(b)}mpa_n_per_m"] = np.abs(s.passive_force_response(f))
    data["fig_6_11_zero_dof_n_per_m"] = np.abs(z61.passive_force_response(f))
    base = baseline_strut_force(s61[700.0].strut_stiffness)
    data["baseline_strut_n_per_m"] = np.abs(base(2j * np.pi * f))
    save_npz(out / "passive_transmissibility.npz", **data)

    # Table 6.1 with the printed k2 = 11.5 N m/rad (B chosen so eq 4.9 gives 11.5)
    s700 = s61[700.0]
    b_for_printed = 11.5 * s700.fluid_volume / (2.0 * s700.pump_displacement**2)  # eq 4.9
    s_printed = SingleDOF.table_6_1(bulk_modulus=b_for_printed)
    band = isolation_band_hz(s700)
    notch700 = s700.passive_min_frequency_hz()

    peaks_61 = {}
    for b, s in s61.items():
        try:
            peaks_61[str(int(b))] = s.passive_peak_frequency_hz()
        except ValueError:
            peaks_61[str(int(b))] = None
    summary: dict[str, Any] = {
        "single_dof_peak_hz": s900.passive_peak_frequency_hz(),
        "single_dof_min_hz": s900.passive_min_frequency_hz(),
        "single_dof_peak_n_per_m": float(abs(s900.passive_force_response(
            s900.passive_peak_frequency_hz()))),
        "zero_dof_min_hz": z41.passive_min_frequency_hz(),
        "table_4_1_min_hz_by_bulk_modulus_mpa": {
            str(int(b)): s.passive_min_frequency_hz() for b, s in s41.items()},
        "table_4_1_peak_hz_by_bulk_modulus_mpa": {
            str(int(b)): s.passive_peak_frequency_hz() for b, s in s41.items()},
        "table_6_1_min_hz_by_bulk_modulus_mpa": {
            **{str(int(b)): s.passive_min_frequency_hz() for b, s in s61.items()},
            "inf": z61.passive_min_frequency_hz()},
        "table_6_1_peak_hz_by_bulk_modulus_mpa": peaks_61,
        "table_6_1_hydraulic_stiffness_nm_per_rad": s700.hydraulic_stiffness,
        "table_6_1_min_hz_with_printed_k2_11_5": s_printed.passive_min_frequency_hz(),
        "table_6_1_bulk_modulus_for_printed_k2_mpa": b_for_printed / 1e6,
        "table_6_1_isolation_band_hz": list(band),
        "table_6_1_quality_factor": notch700 / (band[1] - band[0]),
        "isolation_band_definition": (
            "frequencies around the notch where the single-DOF passive |F/X| (eq 4.13, "
            "Table 6.1, 700 MPa) is at least 3 dB below the baseline strut "
            "sqrt(k^2 + (c_St w)^2), c_St = 40 kN s/m (eq 6.1); Q = notch frequency / band "
            "width"),
        "thesis": {k: {"value": v, "source": src} for k, (v, src) in THESIS.items()},
        "notes": [
            "Table 6.1's k2 = 11.5 N m/rad is the 900 MPa value of Table 4.1; eq 4.9 gives "
            "8.96 N m/rad at 700 MPa. k2 is derived from eq 4.9 (Figure 6.11 is labelled "
            "by bulk modulus). Notch: 18.12 Hz (8.96) vs 18.69 Hz (11.5); experiment 20 Hz.",
            "The zero-DOF curve of Figure 6.11 is the k2 -> infinity limit of eq 4.13, i.e. "
            "c = c1 + (A/D)^2 c2.",
            "Figure 4.9/4.13 is improper: |F/X| grows as c1 w above the rotor resonance; "
            "peak = first local maximum above the notch.",
        ],
    }
    devs = [
        deviation("table_6_1_hydraulic_stiffness_nm_per_rad",
                  summary["table_6_1_hydraulic_stiffness_nm_per_rad"], 11.5,
                  "eq 4.9 with Table 6.1's B = 700 MPa, D = 1.5 cm^3/rev, V_To = 8.9 cm^3 "
                  "gives 8.96 N m/rad; 11.5 is the 900 MPa value copied from Table 4.1"),
        deviation("table_6_1_min_hz_vs_experiment", notch700, 20.0,
                  "linear single-DOF notch at 700 MPa (18.1 Hz) sits below the measured 20 Hz "
                  "minimum; the fit of Table 6.1 is to magnitudes, and friction, leakage and "
                  "free play of the real device are absent from eq 4.13"),
        deviation("table_6_1_isolation_band_low_hz", band[0], 16.0,
                  "band edge = 3 dB below the eq 6.1 baseline; linear model, not the "
                  "measured device of Figure 6.3"),
        deviation("table_6_1_isolation_band_high_hz", band[1], 20.3,
                  "band edge = 3 dB below the eq 6.1 baseline; linear model, not the "
                  "measured device of Figure 6.3"),
        deviation("table_6_1_quality_factor", summary["table_6_1_quality_factor"], 4.7,
                  "Q = notch / band width of the linear model; the thesis's 4.7 = 20/4.3 is "
                  "from the measured band"),
    ]
    summary["deviations"] = [d for d in devs if d is not None]
    _figures(config, data)
    return summary


def _figures(config: ExperimentConfig, data: dict[str, np.ndarray]) -> None:
    plt = pyplot()
    out = config.directory
    f = data["f_hz"]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogy(f, data["fig_4_9_zero_dof_n_per_m"], "k", label="zero DOF (eq 4.6)")
    for b in FIG_4_9_BULK_MODULI_MPA:
        ax.semilogy(f, data[f"fig_4_9_single_dof_{int(b)}mpa_n_per_m"],
                    label=f"single DOF, {int(b)} MPa")
    ax.set(xlabel="Frequency [Hz]", ylabel="|F/X| [N/m]",
           title="Figure 4.9: passive fuselage force (Table 4.1)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    save_figure(fig, out, "fig_4_9_passive_force")

    fig, ax = plt.subplots(figsize=(6, 4))
    for b in FIG_6_11_BULK_MODULI_MPA:
        ax.semilogy(f, data[f"fig_6_11_single_dof_{int(b)}mpa_n_per_m"],
                    label=f"single DOF, {int(b)} MPa")
    ax.semilogy(f, data["fig_6_11_zero_dof_n_per_m"], "k", label="infinite (zero DOF)")
    ax.semilogy(f, data["baseline_strut_n_per_m"], "k--", label="baseline strut (eq 6.1)")
    ax.set(xlabel="Frequency [Hz]", ylabel="|F/X| [N/m]", xlim=(0, 40),
           title="Figure 6.11: Table 6.1 passive model vs bulk modulus")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    save_figure(fig, out, "fig_6_11_bulk_modulus")


main = make_main(__name__, run)

if __name__ == "__main__":
    raise SystemExit(main())

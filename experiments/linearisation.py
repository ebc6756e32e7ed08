"""Linearised nonlinear Resonant EHA against SingleDOF; piston-leakage and free-play choices.

1. The numerical linearisation of the compiled right-hand side (:meth:`ResonantEHA.linearise`)
   with free play, Coulomb friction and leakage off and a rigid shaft, against
   ``plants.SingleDOF`` from the same numbers (eq 4.11, 4.13), 5-100 Hz. Key
   ``max_relative_error_5_100hz`` (issue 3: must be below 1 %).
2. The same linearisation with every nonlinearity of Table 5.2 on, at the -1 N m
   equilibrium (what controllers get as the secondary path), for comparison.
3. The piston-leakage question (Table 5.2 1.0e-11 vs Table 4.2 1e-13): passive F_net
   fundamental per metre, 10-30 Hz, for both (key ``piston_leakage_choice``).
4. The free-play reading (eq 5.5 vs Figure 5.15): simulated blocked-port torque reversal
   (key ``free_play_choice``).
"""

from __future__ import annotations

import numpy as np

from experiments._common import (
    ExperimentConfig,
    deviation,
    make_main,
    pyplot,
    save_figure,
    save_npz,
)
from plants import ResonantEHA, SingleDOF, free_play_study, piston_leakage_study


def run(config: ExperimentConfig) -> dict:
    """Run the experiment; figures and data go to ``config.directory``."""
    out = config.directory
    f = np.linspace(5.0, 100.0, 96 if config.quick else 381)
    lin = ResonantEHA.proof_of_concept(free_play=False, coulomb_friction=False, leakage=False,
                                       split_shaft=False)
    fx, ft = lin.frequency_response(f, -1.0)
    sd = SingleDOF.from_params(lin.params.linear())
    px, pt = sd.passive_force_response(f), sd.force_per_torque_response(f)
    err_x = np.abs(fx / px - 1)
    err_t = np.abs(ft / pt - 1)
    full = ResonantEHA.proof_of_concept()
    gx, gt = full.frequency_response(f, -1.0)

    grid = np.arange(14.0, 27.0, 2.0) if config.quick else np.arange(10.0, 30.5, 1.0)
    leak = piston_leakage_study(grid, duration_s=1.0 if config.quick else 1.5)
    fp = free_play_study((20.0, 40.0))

    save_npz(out / "linearisation.npz", frequency_hz=f, nonlinear_linearised_fx=fx,
             nonlinear_linearised_ft=ft, single_dof_fx=px, single_dof_ft=pt,
             full_linearised_fx=gx, full_linearised_ft=gt,
             leakage_grid_hz=grid,
             fundamental_chosen=np.array(leak["fundamental_n_per_m_chosen"]),
             fundamental_rejected=np.array(leak["fundamental_n_per_m_rejected"]))

    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    ax = axes[0, 0]
    ax.semilogy(f, np.abs(px), "k-", lw=2, label="SingleDOF eq 4.13")
    ax.semilogy(f, np.abs(fx), "C1--", label="linearised ResonantEHA (nonlinearities off)")
    ax.semilogy(f, np.abs(gx), "C2:", label="linearised, Table 5.2 all on (-1 N m)")
    ax.set(xlabel="frequency [Hz]", ylabel="|F_net / x| [N/m]", title="passive force")
    ax.legend(fontsize=7)
    ax = axes[0, 1]
    ax.semilogy(f, np.abs(pt), "k-", lw=2, label="SingleDOF eq 4.11")
    ax.semilogy(f, np.abs(ft), "C1--", label="linearised (off)")
    ax.semilogy(f, np.abs(gt), "C2:", label="linearised (all on)")
    ax.set(xlabel="frequency [Hz]", ylabel="|F_net / T| [N/(N m)]", title="secondary path")
    ax.legend(fontsize=7)
    ax = axes[1, 0]
    ax.semilogy(f, np.maximum(err_x, 1e-16), label="F/x")
    ax.semilogy(f, np.maximum(err_t, 1e-16), label="F/T")
    ax.axhline(0.01, color="k", ls="--", lw=0.8, label="1 % requirement")
    ax.set(xlabel="frequency [Hz]", ylabel="relative difference [-]",
           title="linearised vs SingleDOF")
    ax.legend(fontsize=7)
    ax = axes[1, 1]
    ax.plot(grid, np.array(leak["fundamental_n_per_m_chosen"]) / 1e6, "o-",
            label=f"K_Lc = {leak['chosen_m3_per_s_pa']:.0e} (Table 4.2)")
    ax.plot(grid, np.array(leak["fundamental_n_per_m_rejected"]) / 1e6, "s-",
            label=f"K_Lc = {leak['rejected_m3_per_s_pa']:.0e} (Table 5.2)")
    ax.axvline(20.0, color="k", ls="--", lw=0.8, label="thesis minimum (6.1.1)")
    ax.set(xlabel="frequency [Hz]", ylabel="F_net fundamental / x [MN/m]",
           title="passive, 0.18 mm, -1 N m")
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out, "linearisation")

    max_err = float(max(err_x.max(), err_t.max()))
    deviations = []
    if leak["minimum_hz_chosen"] is not None:
        d = deviation("piston_leakage_choice.minimum_hz_chosen", leak["minimum_hz_chosen"], 20.0,
                      "the thesis's 20 Hz is read off eight measured frequencies between 10 and "
                      "30 Hz (~2.9 Hz grid); the linear single-DOF model with the same numbers "
                      "(eq 4.13, B = 700 MPa) puts its minimum at 19.8 Hz and so does this plant "
                      "with free play, friction and leakage off "
                      f"({leak['minimum_hz_lossless'] or float('nan'):.2f} Hz); the pump/piston "
                      "leakage and the Coulomb frictions move it to "
                      f"{leak['minimum_hz_chosen']:.2f} Hz "
                      "(plants.piston_leakage_study)")
        if d:
            deviations.append(d)
    d = deviation("free_play_choice.gross_rotation_deg", fp["gross_rotation_deg"]["20"], 40.0,
                  "compressibility of the blocked-port volume adds to the dead band")
    if d:
        deviations.append(d)
    return {
        "max_relative_error_5_100hz": max_err,
        "max_relative_error_force_per_displacement": float(err_x.max()),
        "max_relative_error_force_per_torque": float(err_t.max()),
        "single_dof_minimum_hz": float(f[np.argmin(np.abs(px))]),
        "secondary_path_20hz_linearised_all_on": [float(abs(gt[np.argmin(abs(f - 20))])),
                                                  float(np.angle(gt[np.argmin(abs(f - 20))],
                                                                 deg=True))],
        "piston_leakage_choice": {k: v for k, v in leak.items() if not k.startswith("fundamental")},
        "free_play_choice": fp,
        "deviations": deviations,
    }


main = make_main(__name__, run)

if __name__ == "__main__":
    raise SystemExit(main())

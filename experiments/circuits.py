"""Refeeding vs enclosed hydraulic circuit with the fundamental cancelled (Figures 4.12-4.15).

Section 4.4: the Table 4.2 refeeding-circuit plant (5 bar accumulator, 80 MPa, two poppet
check valves) against the enclosed circuit of Section 4.4.2 (the same numbers with 800 MPa,
80 bar and the shaft loss without the seal: the 0.7 mN m s/rad rotor-in-oil loss of
Section 5.2.4), both without free play (Chapter 4 predates it). Input: a 0.3 mm
*displacement* at the fundamental (Figure 4.12 used "a force input on the rotor mass
equivalent to a 0.3 mm displacement"; the displacement is used here). The fundamental of
the fuselage force is cancelled by a motor torque at the fundamental found by a secant
iteration on the simulated fundamental (open loop, ``advance_many``), started from the
SingleDOF null torque (eq 4.12). Each trial restarts from the same equilibrium.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from acsr.params import EHAParams
from experiments._common import (
    ExperimentConfig,
    Option,
    deviation,
    make_main,
    number,
    pyplot,
    save_figure,
    save_npz,
)
from plants import ResonantEHA, SingleDOF
from plants.eha import OUTPUT_NAMES

AMPLITUDE_M = 0.3e-3  # Figure 4.12 [m]
N_HARMONICS = 10


def enclosed_section_4_4_2() -> EHAParams:
    """Table 4.2 with the Section 4.4.2 changes: B = 800 MPa, 80 bar (gauge), shaft loss
    without the seal (0.7 mN m s/rad, Section 5.2.4)."""
    base = EHAParams.table_4_2()
    return replace(base, motor=replace(base.motor, viscous_friction=0.7e-3),
                   hydraulics=replace(base.hydraulics, bulk_modulus=800e6,
                                      system_pressure=80e5 + 101_325.0))


def _trial(plant: ResonantEHA, f0: float, torque: complex, duration_s: float, m: int,
           revolutions: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One open-loop run with T = |torque| sin(w t + arg torque) [N m] held per sample.

    Returns the complex harmonics 1..N of F_net over the last ``revolutions`` cycles
    (sine convention, [N]), the outputs (n, N_OUT) and the sample end times [s].
    """
    dt = 1.0 / (f0 * m)
    n = int(round(duration_s * f0)) * m
    t = np.arange(n) * dt
    om = 2.0 * math.pi * f0
    # interval means of the sinusoid, so the held command has the intended fundamental
    cmd = (abs(torque) * np.sin(om * (t + dt / 2) + np.angle(torque))
           * np.sinc(om * dt / (2 * np.pi)))
    y0 = plant.equilibrium(0.0, 0.0, AMPLITUDE_M * om)
    _, out = plant.advance_many(y0, 0.0, dt, cmd, om * t, np.full(n, om), np.array([1.0]),
                                np.array([AMPLITUDE_M]), np.array([0.0]))
    te = t + dt
    w = out[-revolutions * m:, 0]
    tw = te[-revolutions * m:]
    h = np.array([2j / w.size * np.sum(w * np.exp(-1j * k * om * tw))
                  for k in range(1, N_HARMONICS + 1)])
    return h, out, te


def cancel_fundamental(plant: ResonantEHA, f0: float, duration_s: float, m: int,
                       revolutions: int, iterations: int, tol_n: float
                       ) -> dict:
    """Secant iteration on the complex fundamental torque that nulls the F_net fundamental."""
    sd = SingleDOF.from_params(plant.params.linear())
    t_prev = 0j
    h_prev, _, _ = _trial(plant, f0, t_prev, duration_s, m, revolutions)
    torque = complex(sd.torque_response(np.array([f0]))[0] * AMPLITUDE_M)
    history = [(0.0, 0.0, float(abs(h_prev[0])))]
    for _ in range(iterations):
        h, out, te = _trial(plant, f0, torque, duration_s, m, revolutions)
        history.append((float(abs(torque)), float(np.degrees(np.angle(torque))),
                        float(abs(h[0]))))
        if abs(h[0]) < tol_n:
            break
        g = (h[0] - h_prev[0]) / (torque - t_prev)
        step = -h[0] / g
        if abs(step) > 1.0:  # limit the step to 1 N m
            step /= abs(step)
        t_prev, h_prev = torque, h
        torque = torque + step
    return {"torque": torque, "harmonics": h, "outputs": out, "time": te, "history": history,
            "passive_harmonics": None}


def _figure(res: dict, m: int, revs: int, out_dir) -> None:
    """Figures 4.12 / 4.15 (F_net, three cycles), 4.13 (flow into side 1), harmonics."""
    idx = OUTPUT_NAMES.index
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    for ax, name, title in ((axes[0, 0], "refeeding", "refeeding circuit (cf. Fig 4.12)"),
                            (axes[0, 1], "enclosed", "enclosed circuit (cf. Fig 4.15)")):
        r = res[name]
        sl = slice(-3 * m, None)
        ax.plot(r["time"][sl], r["outputs"][sl, 0] - r["outputs"][-revs * m:, 0].mean())
        ax.set(xlabel="time [s]", ylabel="F_net - mean [N]",
               title=f"{title}, fundamental cancelled")
    ax = axes[1, 0]
    r = res["refeeding"]
    sl = slice(-3 * m, None)
    ax.plot(r["time"][sl], r["outputs"][sl, idx("Q_1f")] * 1e6, label="into cylinder side 1")
    ax.plot(r["time"][sl], r["outputs"][sl, idx("Q_c1")] * 1e6, label="check valve 1")
    ax.set(xlabel="time [s]", ylabel="flow [cm^3/s]", title="refeeding flow (cf. Fig 4.13)")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    k = np.arange(2, N_HARMONICS + 1)
    ax.bar(k - 0.2, np.abs(res["refeeding"]["harmonics"][1:]), 0.4, label="refeeding")
    ax.bar(k + 0.2, np.abs(res["enclosed"]["harmonics"][1:]), 0.4, label="enclosed")
    ax.set(xlabel="harmonic order", ylabel="F_net amplitude [N]", yscale="log",
           title="residual harmonics")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out_dir, "circuits")


def _full_run_checks(refeeding: ResonantEHA, f0: float, f_input: float,
                     resolution: tuple) -> dict:
    """Is any other fundamental frequency's residual dominated by the 5th? And how much
    does the refeeding residual depend on the hose bulk modulus, which Table 4.2 does not
    give (the preset borrows Table 5.2's 180 MPa)?"""
    dur, m, revs, iters = resolution
    idx = OUTPUT_NAMES.index
    by_f = {}
    for fx in (15.0, 20.0, 30.0, 35.0):
        rx = cancel_fundamental(refeeding, fx, 1.0, 100, 8, 10, 1e-3 * f_input)
        ax_ = np.abs(rx["harmonics"])
        by_f[f"{fx:g}"] = {"dominant_harmonic": int(np.argmax(ax_[1:]) + 2),
                           "fundamental_cancelled": bool(ax_[0] < 0.01 * f_input),
                           "residual_fundamental_n": float(ax_[0]),
                           "harmonics_n": ax_.tolist(),
                           "cancelling_torque_nm": float(abs(rx["torque"]))}
    base = refeeding.params
    sens = {}
    for bh in (18e6, 60e6, 180e6):
        pr = replace(base, refeeding=replace(base.refeeding, hose_bulk_modulus=bh))
        ph = ResonantEHA(pr, circuit="refeeding", free_play=False)
        rh = cancel_fundamental(ph, f0, dur, m, revs, iters, 1e-3 * f_input)
        ah = np.abs(rh["harmonics"])
        sens[f"{bh / 1e6:g}"] = {
            "dominant_harmonic": int(np.argmax(ah[1:]) + 2),
            "residual_rms_n": float(np.std(rh["outputs"][-revs * m:, 0])),
            "residual_fundamental_n": float(ah[0]),
            "final_accumulator_pressure_pa": float(rh["outputs"][-1, idx("P_acc")]),
        }
    return {"refeeding_dominant_harmonic_by_frequency": by_f,
            "refeeding_hose_bulk_modulus_sensitivity_mpa": sens}


OPTIONS = (Option("frequency", number("Hz"), "input frequency [Hz] (default 25, the "
                  "Table 4.1/4.2 design case)"),)


def run(config: ExperimentConfig) -> dict:
    """Run the experiment; figures and data go to ``config.directory``."""
    out_dir = config.directory
    # Table 4.1/4.2 design case, 25 Hz
    f0 = float(config.opt("frequency", config.extra.get("frequency_hz", 25.0)))
    quick = config.quick
    dur, m, revs, iters = (0.6, 100, 5, 6) if quick else (1.6, 200, 10, 12)
    plants = {
        "refeeding": ResonantEHA.table_4_2(),
        "enclosed": ResonantEHA(enclosed_section_4_4_2(), circuit="enclosed", free_play=False),
    }
    f_input = plants["refeeding"].params.strut_stiffness * AMPLITUDE_M
    res = {name: cancel_fundamental(p, f0, dur, m, revs, iters, tol_n=1e-3 * f_input)
           for name, p in plants.items()}

    summary: dict = {"frequency_hz": f0, "amplitude_m": AMPLITUDE_M,
                     "input_spring_force_n": f_input}
    idx = OUTPUT_NAMES.index
    for name, r in res.items():
        o = r["outputs"][-revs * m:]
        f = o[:, 0]
        amps = np.abs(r["harmonics"])
        summary[f"{name}_cancelling_torque_nm"] = float(abs(r["torque"]))
        summary[f"{name}_cancelling_torque_phase_deg"] = float(np.degrees(np.angle(r["torque"])))
        summary[f"{name}_residual_fundamental_n"] = float(amps[0])
        summary[f"{name}_residual_rms_n"] = float(np.std(f))
        summary[f"{name}_residual_harmonics_n"] = amps.tolist()
        summary[f"{name}_dominant_residual_harmonic"] = int(np.argmax(amps[1:]) + 2)
        summary[f"{name}_iterations"] = r["history"]
        summary[f"{name}_min_line_pressure_pa"] = float(min(o[:, idx("P1")].min(),
                                                             o[:, idx("P2")].min()))
        save_npz(out_dir / f"{name}.npz", time=r["time"], outputs=r["outputs"],
                 output_names=np.array(OUTPUT_NAMES), harmonics=r["harmonics"],
                 torque=np.array([r["torque"]]))
    o = res["refeeding"]["outputs"][-revs * m:]
    summary["refeeding_peak_check_valve_flow_m3_per_s"] = float(
        max(o[:, idx("Q_c1")].max(), o[:, idx("Q_c2")].max()))

    _figure(res, m, revs, out_dir)

    deviations = []
    if summary["refeeding_dominant_residual_harmonic"] != 5:
        deviations.append({
            "key": "refeeding_dominant_residual_harmonic",
            "computed": summary["refeeding_dominant_residual_harmonic"], "thesis": 5,
            "reason": ("Section 4.4.1.1 attributes the 5th to the passive response's peak "
                       "near 5 f0; with Table 4.2's constant 80 MPa the eq 4.13 hydraulic "
                       "resonance sqrt(k2/I) is at 17 Hz, below the fundamental, so no "
                       "harmonic is resonantly amplified and the residual is the odd-harmonic "
                       "spectrum of the cavitation/refeeding clipping (3rd > 5th > 7th, at every "
                       "fundamental tried from 20 to 35 Hz where the secant iteration cancels "
                       "the fundamental: see "
                       "refeeding_dominant_harmonic_by_frequency in the full run); the "
                       "thesis's input frequency and hose stiffness are not given"),
        })
    if summary["refeeding_cancelling_torque_nm"] > plants["refeeding"].params.motor.peak_torque:
        summary["refeeding_cancelling_torque_exceeds_peak"] = True
    d = deviation("refeeding_residual_rms_n", summary["refeeding_residual_rms_n"], f_input,
                  "the thesis describes residual oscillations 'approaching a similar magnitude "
                  "to the input force' (k x); read as an order of magnitude, not a value")
    if d:
        deviations.append(d)
    if not quick:
        summary.update(_full_run_checks(plants["refeeding"], f0, f_input, (dur, m, revs, iters)))
    summary["deviations"] = deviations
    return summary


main = make_main(__name__, run, options=OPTIONS)

if __name__ == "__main__":
    raise SystemExit(main())

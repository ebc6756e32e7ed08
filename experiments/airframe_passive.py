"""Passive four-strut airframe (AW101 scale): rigid struts, passive Resonant EHAs, ideal isolators.

:meth:`plants.GearboxAirframe.aw101_scale` with its hub loads (scaled so the rigid-strut
cabin vibration at 18 Hz is 0.12 g RMS, the published 0.1-0.15 g level) held at the same
magnitude while the blade-passing frequency sweeps 14-22 Hz (the -20 % rotor-speed range of
Appendix A and above). Cases, all four struts alike:

* ``rigid``: the 100 kN/mm strut alone (baseline, eq 6.1 damping);
* ``passive_eha``: the strut with the Appendix C Heavy Resonant EHA (single-DOF model,
  eq 4.8-4.10), motor unpowered;
* ``passive_eha_linearised``: the nonlinear ResonantEHA's linearisation with its Coulomb
  frictions as describing functions at the 0.35 mm design stroke (full run only);
* ``ideal_isolator``: an undamped zero-DOF DAVI tuned to 18 Hz (the best a passive
  isolator of this kind can do at the tuning frequency).

``rms_acceleration_g``: per case, the RMS over the vertical accelerometers of the
fundamental [g] (frequency domain, exact for the linear model). The sampled-data plant is
checked against it at 18 Hz by a time-domain run (``time_domain_check``).

``control_bound``: what any controller of the four linear EHAs can reach per order at
nominal, -10 % and -20 % rotor speed: the unconstrained least-squares torques minimising
the sum of squared accelerations (4 actuators, M accelerometers, the other path on), with
the reduction [dB], torque amplitudes [N m], mean electrical power [W] and strokes [m]
they need, and the reduction of strut-force nulling (4 x 4 solve) for comparison.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr.loop import run_open_loop
from acsr.params import EHAParams
from experiments._common import ExperimentConfig, make_main, pyplot, save_figure
from plants import GearboxAirframe, hub_load_scenario

G = 9.80665
BPF_HZ = 18.0


def vertical_rms_g(plant: GearboxAirframe, frequency_hz: np.ndarray, hub: np.ndarray
                   ) -> np.ndarray:
    """RMS over the vertical accelerometers of the response to ``hub`` (6,) at each
    frequency [g]."""
    y = plant.disturbance_response(frequency_hz, np.repeat(hub[None, :], frequency_hz.size, 0))
    vert = np.abs(plant.sensor_directions[:, 2]) > 0.5
    a = y[:, :plant.n_sensors][:, vert]
    return np.sqrt(np.mean(np.abs(a) ** 2, axis=1) / 2.0) / G


def control_bound(plant: GearboxAirframe, hub: np.ndarray,
                  speeds: tuple[float, ...] = (1.0, 0.9, 0.8)) -> dict[str, Any]:
    """Least-squares torque optimum per order and rotor speed (module docstring)."""
    m = plant.eha.motor
    ms = plant.n_sensors
    out: dict[str, Any] = {}
    for speed in speeds:
        rows = {}
        for o in range(1, hub.shape[0] + 1):
            f = np.array([BPF_HZ * speed * o])
            g = plant.frequency_response(f)[0]
            d = plant.disturbance_response(f, hub[o - 1:o])[0]
            t_opt = np.linalg.lstsq(g[:ms, 7:], -d[:ms], rcond=None)[0]
            y = d + g[:, 7:] @ t_opt
            t_null = np.linalg.solve(g[ms:ms + 4, 7:], -d[ms:ms + 4])
            y_null = d + g[:, 7:] @ t_null
            cur = t_opt / m.torque_constant
            w = y[ms + 8:ms + 12]
            power = (m.resistance * np.abs(cur) ** 2
                     - m.back_emf_constant * np.real(w * np.conj(cur))) / 2.0
            rows[f"order_{o}"] = {
                "reduction_db": 20 * math.log10(np.linalg.norm(d[:ms]) / np.linalg.norm(y[:ms])),
                "strut_force_nulling_reduction_db": 20 * math.log10(
                    np.linalg.norm(d[:ms]) / np.linalg.norm(y_null[:ms])),
                "torque_amplitude_nm": np.abs(t_opt).tolist(),
                "mean_electrical_power_w": power.tolist(),
                "stroke_amplitude_m": np.abs(y[ms + 4:ms + 8]).tolist(),
            }
        amps = np.array([r["torque_amplitude_nm"] for r in rows.values()])
        rows["peak_torque_sum_of_orders_nm"] = amps.sum(axis=0).max()
        rows["rms_torque_nm"] = float(np.sqrt((amps**2 / 2).sum(axis=0)).max())
        out[f"speed_{speed:g}"] = rows
    out["limits"] = {"peak_torque_nm": m.peak_torque, "rms_torque_nm": m.continuous_torque,
                     "power_w": 750.0, "stroke_m": 0.35e-3}
    return out


def run(config: ExperimentConfig) -> dict[str, Any]:
    """Sweep the cases; write the summary, data and a figure."""
    base = GearboxAirframe.aw101_scale("linear", eha=config.params)
    hub = base.hub_loads_aw101((1,))[0]
    freqs = np.linspace(14.0, 22.0, 17 if config.quick else 81)
    if not np.any(np.isclose(freqs, BPF_HZ)):
        freqs = np.sort(np.append(freqs, BPF_HZ))
    kinds = {"rigid": "rigid", "passive_eha": "linear", "ideal_isolator": "isolator"}
    if not config.quick:
        kinds["passive_eha_linearised"] = "linearised"
    plants = {name: base.with_actuators(kind) for name, kind in kinds.items()}
    rms = {name: vertical_rms_g(p, freqs, hub) for name, p in plants.items()}
    i_bp = int(np.argmin(np.abs(freqs - BPF_HZ)))
    at_bp = {name: float(v[i_bp]) for name, v in rms.items()}
    iso_db = 20.0 * math.log10(at_bp["rigid"] / at_bp["passive_eha"])
    # strut loads and strokes at 18 Hz (design check against Appendix A's 35 kN, 0.35 mm)
    loads = {}
    for name, p in plants.items():
        y = p.disturbance_response(np.array([BPF_HZ]), hub[None, :])[0]
        m = p.n_sensors
        loads[name] = {"strut_force_amplitude_n": np.abs(y[m:m + 4]).tolist(),
                       "stroke_amplitude_m": np.abs(y[m + 4:m + 8]).tolist()}
    # time-domain check of the sampled-data plant at 18 Hz (steady start, exact ZOH)
    checks = {}
    for name in ("rigid", "passive_eha"):
        p = plants[name]
        sc = hub_load_scenario(hub[None, :], (1,), frequency_hz=BPF_HZ,
                               duration_s=0.5 if config.quick else 2.0)
        res = run_open_loop(p, sc, sample_rate_hz=2000.0)
        vert = [s for s, d in zip(p.sensor_names, p.sensor_directions) if abs(d[2]) > 0.5]
        n = round(2000.0 / BPF_HZ * 4)  # four cycles
        ph = sc.phase(res.time[-n:])
        basis = np.column_stack([np.sin(ph), np.cos(ph)])
        amps = [np.hypot(*np.linalg.lstsq(basis, res.signals[s][-n:], rcond=None)[0])
                for s in vert]
        td = math.sqrt(np.mean(np.square(amps)) / 2.0) / G
        checks[name] = {"time_domain_rms_g": td, "frequency_domain_rms_g": at_bp[name],
                        "relative_difference": td / at_bp[name] - 1.0}
    bound = control_bound(base, base.hub_loads_aw101((1, 2, 3)))
    summary: dict[str, Any] = {
        "control_bound": bound,
        "frequencies_hz": freqs.tolist(),
        "rms_acceleration_g": {name: v.tolist() for name, v in rms.items()},
        "rms_acceleration_g_at_bpf": at_bp,
        "passive_isolation_db_at_bpf": iso_db,
        "ideal_isolation_db_at_bpf": 20.0 * math.log10(at_bp["rigid"] / at_bp["ideal_isolator"]),
        "strut_loads_at_bpf": loads,
        "time_domain_check": checks,
        "hub_loads_at_bpf": {"real": hub.real.tolist(), "imag": hub.imag.tolist(),
                             "columns": ["F_x", "F_y", "F_z", "M_x", "M_y", "M_z"]},
        "fuselage_modes_hz": base.modes.frequencies_hz.tolist(),
        "eha": {"name": "Appendix C Heavy, pump 1",
                "inertia_kg_m2": base.eha.motor.inertia,
                "linear_damping_n_s_per_m": base.eha_linear_damping},
    }
    np.savez(config.directory / "airframe_passive.npz", frequency_hz=freqs,
             **{f"rms_g_{k}": v for k, v in rms.items()})
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, v in rms.items():
        ax.plot(freqs, v, label=name)
    ax.axvline(BPF_HZ, ls=":", c="k")
    ax.set_xlabel("blade-passing frequency [Hz]")
    ax.set_ylabel("vertical RMS acceleration, fundamental [g]")
    ax.legend()
    save_figure(fig, config.directory, "airframe_passive")
    return summary


main = make_main(__name__, run, params=EHAParams)

if __name__ == "__main__":
    raise SystemExit(main())

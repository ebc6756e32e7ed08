"""plants.eha: compiled integrator against a scipy solve_ivp reference, linearisation
against plants.linear.SingleDOF, energy bookkeeping, piston-leakage choice."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from acsr.params import EHAParams
from acsr.scenarios import Scenario
from plants import ResonantEHA, SingleDOF, piston_leakage_study
from plants.eha import STATE_NAMES
from plants.instrumentation import reference_force


def test_compiled_integrator_against_solve_ivp_dop853():
    """Issue 3: relative F_net error <= 1e-4 against the reference over 0.2-0.5 s
    (default Table 5.2 plant, 0.18 mm at 20 Hz, -1 N m). The error is the RMS difference
    over the RMS of the reference's *fluctuation* about its mean (the static 2.3 kN
    preload excluded, so the test is not made easy by it)."""
    plant = ResonantEHA.proof_of_concept()
    sc = Scenario(harmonics=())
    y0 = plant.reset(sc)
    fs, t_end = 2000.0, 0.5
    n = int(t_end * fs)
    dt = 1.0 / fs
    t_eval = np.arange(1, n + 1) * dt
    om = 2 * math.pi * 20.0
    assert sc.offset_torque_nm == -1.0 and sc.omega(0.0) == om
    ref, _ = reference_force(plant, sc, t_eval, y0)
    _, out = plant.advance_many(y0, 0.0, dt, np.full(n, -1.0), om * (t_eval - dt),
                                np.full(n, om), sc.orders, sc.amplitudes, sc.phases)
    m = t_eval >= 0.2
    err = np.sqrt(np.mean((out[m, 0] - ref[m]) ** 2)) / np.std(ref[m])
    assert err <= 1e-4, err


def test_dop853_option_agrees_with_dopri5():
    """The optional Dormand-Prince 8(5,3) integrator gives the same F_net (measured in
    experiments.benchmark: it is not faster here, the kinks of free play and Coulomb
    friction, not smooth accuracy, set the step count)."""
    sc = Scenario(harmonics=())
    dt, n = 5e-4, 400
    t = np.arange(n) * dt
    res = []
    for method, rtol in (("dopri5", 1e-7), ("dop853", 1e-7)):
        plant = ResonantEHA.proof_of_concept(method=method, rtol=rtol)
        _, out = plant.advance_many(plant.reset(sc), 0.0, dt, np.full(n, -1.0), sc.phase(t),
                                    sc.interval_rates(t, dt), sc.orders, sc.amplitudes,
                                    sc.phases)
        res.append(out[n // 2:, 0])
    assert np.sqrt(np.mean((res[0] - res[1]) ** 2)) / np.std(res[0]) < 2e-4


def test_linearisation_matches_single_dof_5_100_hz():
    """Issue 3: free play, Coulomb friction and leakage off (rigid shaft): the numerical
    linearisation equals SingleDOF (eq 4.11, 4.13) from the same numbers within 1 %."""
    plant = ResonantEHA.proof_of_concept(free_play=False, coulomb_friction=False,
                                         leakage=False, split_shaft=False)
    f = np.linspace(5.0, 100.0, 191)
    fx, ft = plant.frequency_response(f, -1.0)
    sd = SingleDOF.from_params(plant.params.linear())
    px, pt = sd.passive_force_response(f), sd.force_per_torque_response(f)
    assert np.max(np.abs(fx / px - 1)) < 0.01
    assert np.max(np.abs(ft / pt - 1)) < 0.01
    sys = plant.linearise(-1.0)
    assert sys.input_labels == ["x_ddot", "T"] and sys.output_labels == ["F_net"]


def test_secondary_path_matches_small_signal_simulation():
    """The published secondary path (linearised at -1 N m with leakage and friction) is
    what the nonlinear plant does: a 0.1 N m probe at the fundamental on top of the 20 Hz
    (10 Hz) passive run changes the F_net fundamental by G * 0.1 within 5 %. Free play is
    off here: at 20 Hz the shaft touches the dead band each cycle (a nonlinearity no
    linear model has; with it the agreement is ~10 %)."""
    plant = ResonantEHA.proof_of_concept(free_play=False)
    for f0 in (10.0, 20.0):
        sc = Scenario(frequency_hz=f0, harmonics=())
        m = 100
        dt = 1.0 / (f0 * m)
        n = int(1.5 * f0) * m
        t = np.arange(n) * dt
        om = 2 * math.pi * f0
        phasors = []
        for amp in (0.0, 0.1):
            # interval means of amp sin(w t): the held command has the same fundamental
            cmd = -1.0 + amp * np.sin(om * (t + dt / 2)) * np.sinc(om * dt / (2 * np.pi))
            _, out = plant.advance_many(plant.reset(sc), 0.0, dt, cmd, om * t, np.full(n, om),
                                        sc.orders, sc.amplitudes, sc.phases)
            w, te = out[-10 * m:, 0], t[-10 * m:] + dt
            phasors.append(2j / w.size * np.sum(w * np.exp(-1j * om * te)))  # sine convention
        g_sim = (phasors[1] - phasors[0]) / 0.1
        g_lin = plant.secondary_path(np.array([f0]))[0, 0, 0]
        assert abs(g_sim / g_lin - 1) < 0.05, (f0, g_sim, g_lin)


def test_secondary_path_orders_1_to_5_in_the_controlled_state():
    """Orders 1..5 at 20 Hz, all nonlinearities on, default scenario, in the state the
    controllers work in: the command of a converged FxLMS run (the command-rule offset
    ``offset="managed"``, about -2 N m, orders 1..5 cancelled) replayed open loop, with a
    0.02 N m probe per order, gives the true F/T. The published path (linearised at rest)
    matches it within 5 % and 12 deg (measured 2 % / 10 deg). The describing-function
    linearisation (frictions for the passive 0.18 mm motion) is 25 % low at 40 Hz, next
    to the 40 Hz hydraulic resonance whose damping the friction sets -- why the secondary
    path stays the at-rest one (the shaft-torque model uses the other). The 2nd order
    depends on that state: with an uncancelled fundamental the same probe gives a
    2nd-order F/T 30 % lower (and with the default shaft-rule offset, about -1.6 N m,
    the published 2nd-order gain is 35 % above the true one, its phase within 2 deg)."""
    from acsr.loop import run_open_loop, simulate
    from controllers import FxLMS
    from plants import freqresp

    plant = ResonantEHA.proof_of_concept()
    sc = Scenario(duration_s=3.0)
    base = np.asarray(simulate(plant, FxLMS(offset="managed"), sc)["command"])[:, 0].copy()
    n = base.size
    ph_mid = sc.phase((np.arange(n) + 0.5) / 2000.0)

    def phasor(res, sig, k):  # controllers' convention, last 15 revolutions
        return res.harmonics(sig, 5, last_revolutions=15).cosine_phasor.reshape(5, -1)[k - 1, 0]

    r0 = run_open_loop(plant, sc, base)
    f = 20.0 * np.arange(1, 6)
    published = plant.secondary_path(f)[:, 0, 0]
    df = freqresp(plant.linearise(-2.0, amplitude_m=0.18e-3, frequency_hz=20.0), f)[:, 0, 1]
    for k in range(1, 6):
        r1 = run_open_loop(plant, sc, base + 0.02 * np.cos(k * ph_mid))
        t_true = (phasor(r1, "F_net", k) - phasor(r0, "F_net", k)) / (
            phasor(r1, "command", k) - phasor(r0, "command", k))
        e = published[k - 1] / t_true
        assert abs(abs(e) - 1) < 0.05 and abs(np.degrees(np.angle(e))) < 12.0, (k, e)
        if k == 2:
            assert abs(df[1] / t_true) < 0.85  # measured 0.75


def test_energy_bookkeeping_voltage_mode():
    """Mean electrical power = copper loss + inductive storage + converted power, and the
    converted (mechanical) power = friction + leakage + compression + kinetic/shaft storage
    - gearbox work, each within 1 % of the mean electrical power (eq 4.16-4.18 and the
    pump/piston power flows), over whole cycles of a passive 20 Hz run.

    eq 4.16-4.17 use K_C = 0.28 V s/rad but K_t = 0.355 N m/A (Table 5.2), so the air gap
    converts K_C w i of electrical power into K_t w i of mechanical power; the check scales
    the mechanical side by K_C / K_t."""
    plant = ResonantEHA.proof_of_concept(motor_mode="voltage", energy=True)
    sc = Scenario()
    y0 = plant.reset(sc)
    fs = 2000.0
    dt = 1.0 / fs
    n1, n2 = 400, 800  # analyse 0.2 s .. 0.6 s = 8 whole cycles
    t = np.arange(n2) * dt
    ph, om = sc.phase(t), sc.interval_rates(t, dt)
    cmd = np.full(n2, -1.0)
    ya, _ = plant.advance_many(y0, 0.0, dt, cmd[:n1], ph[:n1], om[:n1], sc.orders,
                               sc.amplitudes, sc.phases)
    yb, _ = plant.advance_many(ya, n1 * dt, dt, cmd[n1:], ph[n1:], om[n1:], sc.orders,
                               sc.amplitudes, sc.phases)
    d = {name: yb[i] - ya[i] for i, name in enumerate(STATE_NAMES)}
    span = (n2 - n1) * dt
    pr = plant.params
    ip, im = pr.pump.gear_inertia, pr.motor.inertia - pr.pump.gear_inertia
    fp = pr.pump.free_play_angle

    def stored_mech(y):
        tw = y[0] - y[2]
        sh = 0.0 if abs(tw) < fp else 0.5 * pr.pump.shaft_stiffness * (abs(tw) - fp) ** 2
        return 0.5 * im * y[1] ** 2 + 0.5 * ip * y[3] ** 2 + sh

    def stored_l(y):
        return 0.5 * pr.motor.inductance * y[STATE_NAMES.index("current")] ** 2

    p_elec = d["energy_electrical"] / span
    assert p_elec > 1.0  # a real power draw [W]
    ratio = pr.motor.back_emf_constant / pr.motor.torque_constant
    # energy_motor: motor torque on the rotor times rotor speed; -K_C w i = ratio * that
    elec_side = d["energy_copper"] + (stored_l(yb) - stored_l(ya)) + ratio * d["energy_motor"]
    assert abs(d["energy_electrical"] - elec_side) / span < 0.01 * p_elec
    mech_in = d["energy_motor"]
    losses = (d["energy_viscous"] + d["energy_pump_friction"] + d["energy_leakage"]
              + d["energy_compression"] + stored_mech(yb) - stored_mech(ya)
              - d["energy_gearbox"])
    assert abs(mech_in - losses) / span < 0.01 * p_elec


def test_piston_leakage_choice_passive_minimum_section_6_1_1():
    """Section 6.1.1/6.1.3: the passive minimum is at 20 Hz. The thesis measured eight
    frequencies between 10 and 30 Hz (~2.9 Hz apart), so the reading carries about
    +-1.5 Hz. Table 4.2's 1e-13 reproduces it; Table 5.2's 1.0e-11 has no minimum."""
    res = piston_leakage_study(np.arange(14.0, 27.0, 1.0))
    assert res["minimum_hz_chosen"] is not None
    assert abs(res["minimum_hz_chosen"] - 20.0) <= 1.5
    assert res["minimum_hz_rejected"] is None
    assert res["chosen_m3_per_s_pa"] == EHAParams.table_5_2().cylinder.piston_leakage
    assert_allclose(EHAParams.table_5_2().cylinder.piston_leakage, 1e-13)


def test_describing_function_linearisation_matches_the_simulated_passive_force():
    """At rest the Coulomb crossover slopes (500 kN s/m on the piston) act as huge
    dampers; linearised with their describing functions for the thesis's 0.18 mm at
    20 Hz (Section 6.1.1), the model's passive F/X agrees with the simulated passive
    fundamental of the full nonlinear plant within 10 %, the at-rest model is > 5x off."""
    from acsr import simulate
    from plants import freqresp

    plant = ResonantEHA.proof_of_concept()
    sc = Scenario(harmonics=(), duration_s=1.0)
    fund = simulate(plant, None, sc).harmonics("F_net", n=1, last_revolutions=10).amplitude[0]
    simulated = fund / sc.amplitude_m  # [N/m]
    s = 2j * np.pi * 20.0
    rest = abs(freqresp(plant.linearise(-1.0), np.array([20.0]))[0, 0, 0] * s**2)
    df = abs(freqresp(plant.linearise(-1.0, amplitude_m=0.18e-3, frequency_hz=20.0),
                       np.array([20.0]))[0, 0, 0] * s**2)
    assert abs(df / simulated - 1.0) < 0.10, (df, simulated)
    assert rest / simulated > 5.0, (rest, simulated)


def test_describing_function_needs_amplitude_and_frequency():
    plant = ResonantEHA.proof_of_concept()
    with pytest.raises(ValueError, match="amplitude_m"):
        plant.linearise(-1.0, amplitude_m=0.18e-3)
    with pytest.raises(ValueError, match="frequency_hz"):
        plant.linearise(-1.0, amplitude_m=0.18e-3, frequency_hz=-20.0)


def test_published_shaft_torque_model_predicts_the_simulated_shaft_fundamental():
    """controller_info_data()["shaft_torque_model"] (for the scenario of the last reset,
    describing-function friction) maps the F_net phasor to the pump-shaft torque phasor:
    in a passive run at -2 N m (shaft loaded throughout) it predicts the simulated 20 Hz
    shaft fundamental within 10 % and 5 deg; the linearisation at rest is > 5x off."""
    from acsr import simulate

    plant = ResonantEHA.proof_of_concept()
    sc = Scenario(offset_torque_nm=-2.0, harmonics=(), duration_s=1.0)
    res = simulate(plant, None, sc)
    assert res["shaft_torque"].max() < 0.0  # loaded on one flank: no free play

    def phasor(signal):
        return complex(res.harmonics(signal, 1, last_revolutions=10).cosine_phasor.ravel()[0])

    z, tau = phasor("F_net"), phasor("shaft_torque")
    A, _ = plant.controller_info_data()["shaft_torque_model"](np.array([20.0]))
    pred = A[0] * z
    assert abs(abs(pred) / abs(tau) - 1.0) < 0.10, (abs(pred), abs(tau))
    assert abs(np.degrees(np.angle(pred / tau))) < 5.0
    A_rest, _ = plant.shaft_torque_model_for(-2.0)(np.array([20.0]))
    assert abs(tau) / abs(A_rest[0] * z) > 5.0

"""plants.eha: components against their equations, equilibrium, protocol, errors.

Thesis numbers quoted: Section 4.4 (eq 4.16-4.32), Section 5.2 (eq 5.5-5.6, Table 5.2,
Figure 5.15, Figure 5.20), Section 6.1.1 (passive minimum at 20 Hz).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from acsr.params import EHAParams
from acsr.protocols import Drive, Plant
from acsr.scenarios import Scenario
from plants import PlantDivergedError, ResonantEHA, free_play_study
from plants import _components as C
from plants import _eha_kernel as K
from plants.eha import OUTPUT_NAMES, STATE_NAMES

D = 1.52e-6 / (2 * math.pi)  # Table 5.2 pump displacement [m^3/rad]


# ---- components -----------------------------------------------------------------------
def test_free_play_torque_eq_5_5():
    fp, k = math.radians(20.0), 314.0
    assert C.free_play_torque(0.0, fp, k) == 0.0
    assert C.free_play_torque(0.99 * fp, fp, k) == 0.0
    assert C.free_play_torque(-0.99 * fp, fp, k) == 0.0
    assert_allclose(C.free_play_torque(fp + 0.01, fp, k), 314.0 * 0.01, rtol=1e-12)
    assert_allclose(C.free_play_torque(-fp - 0.02, fp, k), -314.0 * 0.02, rtol=1e-12)
    # no free play: a plain spring
    assert_allclose(C.free_play_torque(0.003, 0.0, k), 314.0 * 0.003, rtol=1e-12)


def test_pump_coulomb_friction_section_5_2_4():
    # Table 5.2: 60 mN m positive, 120 mN m negative, 400 mN m/(rad/s) crossover
    assert_allclose(C.pump_coulomb_friction(10.0, 0.06, 0.12, 0.4), 0.06)
    assert_allclose(C.pump_coulomb_friction(-10.0, 0.06, 0.12, 0.4), -0.12)
    assert_allclose(C.pump_coulomb_friction(0.1, 0.06, 0.12, 0.4), 0.04)
    assert_allclose(C.pump_coulomb_friction(-0.2, 0.06, 0.12, 0.4), -0.08)


def test_pump_flows_eq_4_19_4_20():
    w, p1, p2, pac = 10.0, 100e5, 60e5, 80e5
    q1, q2, qel = C.pump_flows(D, w, p1, p2, pac, 1.0e-13, 1.8e-13, 1.0e-13)
    assert_allclose(q1, D * w - 1.0e-13 * 40e5 - 1.0e-13 * 20e5, rtol=1e-12)
    assert_allclose(q2, D * w - 1.0e-13 * 40e5 + 1.0e-13 * (-20e5), rtol=1e-12)
    assert_allclose(qel, 0.0, atol=1e-20)
    # Section 5.2.6: 1.8e-13 for a negative pressure difference
    q1n, _, _ = C.pump_flows(D, 0.0, p2, p1, pac, 1.0e-13, 1.8e-13, 0.0)
    assert_allclose(q1n, 1.8e-13 * 40e5, rtol=1e-12)


def test_piston_friction_eq_4_28():
    assert_allclose(C.piston_friction(0.01, 550.0, 500e3), 550.0)
    assert_allclose(C.piston_friction(-0.01, 550.0, 500e3), -550.0)
    assert_allclose(C.piston_friction(1e-4, 550.0, 500e3), 50.0)


def test_net_force_eq_4_27_4_30():
    # F_Ne = k x - (A dP - F_Fc)
    assert_allclose(C.net_force(1e-4, 1e6, 100.0, 550e-6, 14.6e6),
                    14.6e6 * 1e-4 - (550e-6 * 1e6 - 100.0), rtol=1e-12)


def test_chamber_pressure_rates_eq_4_25_4_26():
    a, v, b = 550e-6, 8.9e-6, 700e6
    q1f, q2f, x, xd, dp, klc = 2e-6, 1e-6, 1e-4, 0.01, 3e6, 1e-13
    ds1, ds2 = C.chamber_pressure_rates(q1f, q2f, x, xd, dp, a, v, v, b, klc)
    # eq 4.25: Q1f = A xd + (V + A x)/B dP1 + K dP
    assert_allclose(q1f, a * xd + (v + a * x) / b * ds1 + klc * dp, rtol=1e-12)
    # eq 4.26: Q2f = A xd - (V - A x)/B dP2 + K dP
    assert_allclose(q2f, a * xd - (v - a * x) / b * ds2 + klc * dp, rtol=1e-12)


def test_motor_current_derivative_eq_4_16():
    # E = K_C w_e + L di/dt + R i with w_e = -w (pump sense, see plants._components)
    di = C.motor_current_derivative(10.0, 2.0, -5.0, 1.56, 5e-3, 0.28)
    assert_allclose(10.0, 0.28 * 5.0 + 5e-3 * di + 1.56 * 2.0, rtol=1e-12)


def test_smooth_floor_is_exact_above_and_never_below():
    floor, width = 1e3, 1e4
    p, g = C.smooth_floor(80e5, floor, width)
    assert p == 80e5 and g == 1.0
    s = np.linspace(-5e6, 2e6, 2001)
    ps = np.array([C.smooth_floor(v, floor, width)[0] for v in s])
    assert np.all(ps >= floor)
    assert np.all(np.diff(ps) >= 0)  # monotone: no spurious pressure reversal
    near = s > floor - 20 * width
    assert np.all(np.diff(ps[near]) > 0)


def test_accumulator_rate_eq_4_24():
    assert_allclose(C.accumulator_rate(1e-7, 180e6, 55e-6), 1e-7 * 180e6 / 55e-6, rtol=1e-12)


def test_drive_displacement_matches_protocol():
    orders = np.array([1.0, 2.0])
    amps = np.array([1e-4, 1e-5])
    phases = np.array([0.0, 0.3])
    x, xd, xdd = C.drive_displacement(0.01, 0.5, 125.0, orders, amps, phases)
    phi = 0.5 + 125.0 * 0.01
    assert_allclose(x, 1e-4 * math.sin(phi) + 1e-5 * math.sin(2 * phi + 0.3), rtol=1e-12)
    assert_allclose(xd, 1e-4 * 125 * math.cos(phi) + 1e-5 * 250 * math.cos(2 * phi + 0.3),
                    rtol=1e-12)
    assert_allclose(xdd, -1e-4 * 125**2 * math.sin(phi)
                    - 1e-5 * 250**2 * math.sin(2 * phi + 0.3), rtol=1e-12)


# ---- plant ----------------------------------------------------------------------------
def test_plant_protocol_and_names():
    plant = ResonantEHA.proof_of_concept()
    assert isinstance(plant, Plant)
    assert plant.input_names == ("T",)
    assert plant.sensor_names == ("F_net",)
    for name in ("F_net", "P1", "P2", "theta_m", "omega_m", "theta_p", "omega_p", "current",
                 "x", "torque", "electrical_power", "shaft_torque", "Q_c1", "Q_c2"):
        assert name in plant.output_names
    assert len(plant.state_names) == len(plant.reset(Scenario()))
    info = plant.controller_info_data()
    g = info["secondary_path"](np.array([10.0, 20.0]))
    assert g.shape == (2, 1, 1) and np.iscomplexobj(g)
    assert_allclose(info["motor_inertia"], 1.35e-4)
    assert_allclose(info["pump_gear_inertia"], 0.05e-4)
    assert_allclose(info["motor_inertia"] + info["pump_gear_inertia"], 1.4e-4)  # Table 5.2


def test_equilibrium_minus_one_nm_fig_5_20_sign_and_torque_balance():
    """Figure 5.20: after a -1 N m torque P1 is the high side and P2 the low side."""
    plant = ResonantEHA.proof_of_concept()
    y = plant.equilibrium(-1.0)
    out = plant.outputs(y)
    p1, p2 = out[OUTPUT_NAMES.index("P1")], out[OUTPUT_NAMES.index("P2")]
    assert p1 > p2
    pr = EHAParams.table_5_2()
    assert_allclose(0.5 * (p1 + p2), pr.hydraulics.system_pressure, rtol=1e-9)
    w = out[OUTPUT_NAMES.index("omega_p")]
    assert w > 0  # leakage drift P1 -> P2 is made up by the pump turning forwards
    # torque balance: D dP = |T| - Coulomb(60 mN m) - viscous
    assert_allclose(D * (p1 - p2), 1.0 - 0.060 - 0.7e-3 * w, rtol=1e-9)
    # drift speed: D w = (K_Il + K_Lc + K_El/2) dP (eq 4.19, 4.25 with x fixed)
    assert_allclose(D * w, (1e-13 + 1e-13 + 0.5e-13) * (p1 - p2), rtol=1e-6)
    # the shaft sits on its loaded flank (eq 5.5)
    tw = y[STATE_NAMES.index("theta_m")] - y[STATE_NAMES.index("theta_p")]
    assert tw > math.radians(20.0)
    assert_allclose(out[OUTPUT_NAMES.index("shaft_torque")], -1.0 + 0.7e-3 * w, rtol=1e-9)


def test_equilibrium_is_stationary_without_drive():
    """Starting at the equilibrium with no drive, nothing moves (no start transient)."""
    plant = ResonantEHA.proof_of_concept()
    y = plant.equilibrium(-1.0)
    n = 200
    _, out = plant.advance_many(y, 0.0, 5e-4, np.full(n, -1.0), np.zeros(n), np.zeros(n),
                                np.array([1.0]), np.array([0.0]), np.array([0.0]))
    f = out[:, OUTPUT_NAMES.index("F_net")]
    assert np.ptp(f) < 1e-3 * abs(f[0])


def test_advance_matches_advance_many():
    plant = ResonantEHA.proof_of_concept()
    sc = Scenario(duration_s=0.01)
    y = plant.reset(sc)
    dt, n = 5e-4, 20
    t = np.arange(n) * dt
    ph, om = sc.phase(t), sc.interval_rates(t, dt)
    y_many, out_many = plant.advance_many(y, 0.0, dt, np.full(n, -1.0), ph, om, sc.orders,
                                          sc.amplitudes, sc.phases)
    ys = y.copy()
    for k in range(n):
        ys, o = plant.advance(ys, t[k], dt, np.array([-1.0]), sc.drive(ph[k], om[k]))
        assert_allclose(o, out_many[k], rtol=1e-12, atol=1e-12)
    assert_allclose(ys, y_many, rtol=1e-12, atol=1e-15)


def test_same_state_same_result():
    plant = ResonantEHA.proof_of_concept()
    sc = Scenario()
    y = plant.reset(sc)
    d = sc.drive(0.0, 2 * math.pi * 20)
    a = plant.advance(y, 0.0, 5e-4, np.array([-1.0]), d)
    b = plant.advance(y, 0.0, 5e-4, np.array([-1.0]), d)
    assert_allclose(a[1], b[1], rtol=0, atol=0)


def test_bad_input_raises_before_work():
    pr = EHAParams.table_5_2()
    with pytest.raises(ValueError, match="circuit"):
        ResonantEHA(pr, circuit="open")
    with pytest.raises(ValueError, match="motor_mode"):
        ResonantEHA(pr, motor_mode="current")
    with pytest.raises(ValueError, match="rtol"):
        ResonantEHA(pr, rtol=-1.0)
    with pytest.raises(ValueError, match="split_shaft"):
        ResonantEHA(pr, split_shaft=False)
    plant = ResonantEHA(pr)
    y = plant.reset(Scenario())
    d = Drive(0.0, 125.0, np.array([1.0]), np.array([1e-4]), np.array([0.0]))
    with pytest.raises(ValueError, match="dt"):
        plant.advance(y, 0.0, 0.0, np.array([-1.0]), d)
    with pytest.raises(ValueError, match="command"):
        plant.advance(y, 0.0, 1e-3, np.array([-1.0, 2.0]), d)
    with pytest.raises(ValueError, match="state"):
        plant.advance(y[:-1], 0.0, 1e-3, np.array([-1.0]), d)


def test_diverging_run_names_time_and_state():
    """A 20 mm stroke empties chamber 2 (V_2i - A x < 0): a clear error, never NaNs."""
    plant = ResonantEHA.proof_of_concept()
    sc = Scenario(amplitude_m=0.02, harmonics=())
    y = plant.reset(sc)
    n = 200
    dt = 5e-4
    t = np.arange(n) * dt
    with pytest.raises(PlantDivergedError) as exc:
        plant.advance_many(y, 0.0, dt, np.full(n, -1.0), sc.phase(t), sc.interval_rates(t, dt),
                           sc.orders, sc.amplitudes, sc.phases)
    err = exc.value
    assert 0.0 < err.time < n * dt
    assert "t = " in str(err) and "s1=" in str(err) and "omega_m=" in str(err)
    assert isinstance(err, RuntimeError)


def test_free_play_reading_figure_5_15():
    """Figure 5.15 / Section 5.2.7.1: "the free play is the 40 deg gross rotation when the
    torque reversal occurs". eq 5.5 turns the rotor through 2 theta_Fp at a reversal, so
    theta_Fp = 20 deg reproduces it (+ a few degrees of compressibility) and 40 deg gives
    twice the observation."""
    res = free_play_study((20.0, 40.0))
    rot = res["gross_rotation_deg"]
    assert abs(rot["20"] - 40.0) < 0.1 * 40.0
    assert rot["40"] > 1.8 * 40.0
    assert res["chosen_half_width_deg"] == 20.0
    assert_allclose(math.degrees(EHAParams.table_5_2().pump.free_play_angle), 20.0)


def test_refeeding_plant_runs_and_valves_open():
    """Section 4.4.1: with 0.3 mm at 5 bar the low line drops to the accumulator pressure
    and the check valves refeed (Figure 4.13's pulses)."""
    plant = ResonantEHA.table_4_2()
    sc = Scenario(frequency_hz=25.0, amplitude_m=0.3e-3, harmonics=(), offset_torque_nm=0.0,
                  duration_s=0.1)
    y = plant.reset(sc)
    n = 400
    dt = 2.5e-4
    t = np.arange(n) * dt
    _, out = plant.advance_many(y, 0.0, dt, np.zeros(n), sc.phase(t), sc.interval_rates(t, dt),
                                sc.orders, sc.amplitudes, sc.phases)
    q1 = out[:, OUTPUT_NAMES.index("Q_c1")]
    q2 = out[:, OUTPUT_NAMES.index("Q_c2")]
    assert q1.max() > 1e-6 and q2.max() > 1e-6  # both valves pass > 1 cm^3/s at peak
    p_low = np.minimum(out[:, OUTPUT_NAMES.index("P1")], out[:, OUTPUT_NAMES.index("P2")])
    assert p_low.min() >= EHAParams.table_4_2().hydraulics.vapour_pressure


def test_integrator_drive_recurrence_equals_trig_sum():
    """The integrator evaluates integer-order drives by angle addition; same x, x_dot."""
    from plants import _eha_kernel as K

    for orders in (np.array([1.0, 2.0, 3.0, 5.0]), np.array([1.0, 2.5])):
        amps = np.linspace(1e-4, 1e-5, orders.size)
        phases = np.linspace(0.0, 1.0, orders.size)
        use_int, io, ca, sa, _ = K._drive_coefficients(orders, amps, phases)
        assert use_int == bool(np.all(orders == np.round(orders)))
        for t in (0.0, 0.0123, 1.7):
            x, xd = K._drive_xv(t, 0.1, 0.4, 130.0, orders, amps, phases, use_int, io, ca, sa)
            xr, xdr, _ = C.drive_displacement(t - 0.1, 0.4, 130.0, orders, amps, phases)
            assert_allclose([x, xd], [xr, xdr], rtol=1e-11, atol=1e-16)


def test_simulate_batch_equals_individual_runs():
    """One compiled call over parameter-varied plants gives each plant's own run."""
    from dataclasses import replace

    from plants import simulate_batch

    base = EHAParams.table_5_2()
    plants = [ResonantEHA(replace(base, hydraulics=replace(base.hydraulics, bulk_modulus=b)))
              for b in (500e6, 700e6, 900e6)]
    sc = Scenario(duration_s=0.05)
    dt = 5e-4
    n = 100
    t = np.arange(n) * dt
    for backend in ("numba", "serial"):
        states, outs = simulate_batch(plants, sc, 2000.0, backend=backend)
        for plant, st, o in zip(plants, states, outs):
            s1, o1 = plant.advance_many(plant.reset(sc), 0.0, dt, np.full(n, -1.0), sc.phase(t),
                                        sc.interval_rates(t, dt), sc.orders, sc.amplitudes,
                                        sc.phases)
            assert_allclose(o, o1, rtol=1e-12, atol=1e-12)
    assert not np.allclose(outs[0, :, 0], outs[2, :, 0])  # the plants do differ


def test_voltage_mode_tracks_torque_mode():
    """Voltage mode (eq 4.16 winding with the inner current loop, (R + K_p)/L = 2 pi 1 kHz):
    the current follows T/K_t through the first-order lag a/(s + a), a = 2 pi f_c, and F_net stays
    within 3 % (of its fluctuation) of the ideal-current-loop plant's."""
    sc = Scenario(harmonics=())
    fs, n = 4000.0, 800
    dt = 1.0 / fs
    t = np.arange(n) * dt
    om = 2 * math.pi * 20
    res = []
    for mode in ("torque", "voltage"):
        plant = ResonantEHA.proof_of_concept(motor_mode=mode)
        cmd = -1.0 + 0.3 * np.sin(om * (t + dt / 2)) * np.sinc(om * dt / (2 * np.pi))
        _, out = plant.advance_many(plant.reset(sc), 0.0, dt, cmd, sc.phase(t),
                                    sc.interval_rates(t, dt), sc.orders, sc.amplitudes, sc.phases)
        res.append(out)
    f_t, f_v = res[0][n // 2:, 0], res[1][n // 2:, 0]
    assert np.sqrt(np.mean((f_t - f_v) ** 2)) < 0.03 * np.std(f_t)
    # exact sampled response of di/dt = a (T/K_t - i), a = 2 pi 1 kHz, to the held command
    ic = OUTPUT_NAMES.index("current")
    a = 2 * math.pi * 1000.0
    i_ref = cmd / 0.355
    i = np.empty(n)
    prev = -1.0 / 0.355  # reset: the equilibrium current of the -1 N m offset
    for k in range(n):
        prev = math.exp(-a * dt) * prev + (1 - math.exp(-a * dt)) * i_ref[k]
        i[k] = prev
    assert_allclose(res[1][:, ic], i, rtol=0, atol=1e-6 * np.ptp(i_ref))
    assert_allclose(np.mean(res[1][n // 2:, ic]), -1.0 / 0.355, rtol=0.01)  # T = K_t i


def test_voltage_mode_supply_limit():
    """The drive's supply (Table 5.1: 240 V) bounds the winding voltage E of eq 4.16. At
    the thesis's 20 Hz test it never binds (the same run with an unlimited supply is
    identical); a 12 V supply clips E, so the current no longer reaches T/K_t and the
    electrical power obeys P = E i."""
    from dataclasses import replace

    sc = Scenario(harmonics=())
    fs, n = 4000.0, 800
    dt = 1.0 / fs
    t = np.arange(n) * dt
    om = 2 * math.pi * 20
    cmd = -1.0 + 1.5 * np.sin(om * (t + dt / 2))
    base = ResonantEHA.proof_of_concept().params
    outs = {}
    for vs in (240.0, 1e6, 12.0):
        params = replace(base, motor=replace(base.motor, supply_voltage=vs))
        plant = ResonantEHA(params, motor_mode="voltage")
        _, outs[vs] = plant.advance_many(plant.reset(sc), 0.0, dt, cmd, sc.phase(t),
                                         sc.interval_rates(t, dt), sc.orders, sc.amplitudes,
                                         sc.phases)
    iv, ic, ip = (OUTPUT_NAMES.index(k) for k in ("voltage", "current", "electrical_power"))
    assert_allclose(outs[240.0], outs[1e6], rtol=0, atol=0)
    assert np.max(np.abs(outs[240.0][:, iv])) < 240.0
    e12 = outs[12.0][:, iv]
    assert np.max(np.abs(e12)) <= 12.0 and np.max(np.abs(e12)) == pytest.approx(12.0)
    assert_allclose(outs[12.0][:, ip], e12 * outs[12.0][:, ic], rtol=1e-12)
    short = np.abs(outs[12.0][:, ic] - cmd / 0.355)
    assert np.max(short[n // 2:]) > 0.5  # A: the loop can no longer follow
    with pytest.raises(ValueError, match="supply_voltage"):
        replace(base.motor, supply_voltage=0.0)


def test_cavitation_floor_holds_at_large_amplitude():
    """Section 6.1.3: at 26 Hz the low-pressure side cavitates. Drive 0.35 mm at 26 Hz
    with -1 N m: the low line reaches the floor, never goes below it, and the run stays
    finite (the smooth floor keeps the integrator going)."""
    plant = ResonantEHA.proof_of_concept()
    sc = Scenario(frequency_hz=26.0, amplitude_m=0.35e-3, harmonics=())
    dt, n = 5e-4, 800
    t = np.arange(n) * dt
    _, out = plant.advance_many(plant.reset(sc), 0.0, dt, np.full(n, -1.0), sc.phase(t),
                                sc.interval_rates(t, dt), sc.orders, sc.amplitudes, sc.phases)
    floor = EHAParams.table_5_2().hydraulics.vapour_pressure
    p_low = np.minimum(out[:, OUTPUT_NAMES.index("P1")], out[:, OUTPUT_NAMES.index("P2")])
    assert np.all(np.isfinite(out))
    assert p_low.min() >= floor
    assert p_low.min() < floor + 0.5e5  # it does reach the floor (within 0.5 bar)


def test_shaft_torque_is_command_plus_motor_inertia_torque():
    """The published pump-shaft torque (T_ex of eq 5.5, sign of T) equals
    T + I_m alpha_m + c_m omega_m (eq 4.18 on the motor side of the split shaft), checked
    against finite differences of the recorded motor speed; what a QP constraint uses."""
    plant = ResonantEHA.proof_of_concept(free_play=False)
    sc = Scenario(harmonics=())
    fs = 40000.0
    dt, n = 1.0 / fs, 4000
    t = np.arange(n) * dt
    _, out = plant.advance_many(plant.reset(sc), 0.0, dt, np.full(n, -1.0), sc.phase(t),
                                sc.interval_rates(t, dt), sc.orders, sc.amplitudes, sc.phases)
    w = out[:, OUTPUT_NAMES.index("omega_m")]
    alpha = np.gradient(w, dt)
    info = plant.controller_info_data()
    pred = -1.0 + info["motor_inertia"] * alpha + info["motor_viscous_friction"] * w
    sh = out[:, OUTPUT_NAMES.index("shaft_torque")]
    k = slice(n // 2, n - 2)
    assert np.sqrt(np.mean((sh[k] - pred[k]) ** 2)) < 0.02 * np.std(sh[k])


def test_seated_check_valve_displaces_no_fluid():
    """Refeeding circuit: a check valve pressed into its seat (lift < 0) passes only its
    orifice flow q0, the face-displacement term A_Va v of eq 3.11 applies off the seat
    (plants.poppet.poppet_flow_seated): no phantom flow from seat penetration."""
    plant = ResonantEHA.table_4_2()
    y = plant.equilibrium(-1.0)
    area = plant.parameter_vector[K.P_VALVE + 0]
    y[K.S_XV1], y[K.S_VV1], y[K.S_Q01] = -1e-5, 0.05, 1e-9
    y[K.S_XV2], y[K.S_VV2], y[K.S_Q02] = 1e-5, 0.05, 1e-9
    out = plant.outputs(y)
    assert out[OUTPUT_NAMES.index("Q_c1")] == 1e-9
    assert_allclose(out[OUTPUT_NAMES.index("Q_c2")], 1e-9 + area * 0.05, rtol=1e-12)


def test_drive_by_rotation_matches_drive_displacement():
    """The integrator's drive (sin/cos of the step start rotated by each stage's small phase
    increment) equals the general harmonic sum to rounding, integer and non-integer orders."""
    for orders in (np.array([1.0, 2.0, 3.0, 5.0]), np.array([1.0, 2.5])):
        amps = np.linspace(1.8e-4, 1e-5, orders.size)
        phases = np.linspace(0.0, 2.0, orders.size)
        use_int, dc = K._drive_table(orders, amps, phases)
        assert use_int == bool(np.all(orders == np.round(orders)))
        om = 2 * math.pi * 20.0
        for phi0 in (0.0, 1.3, 1e3 + 0.4):
            for dphi in (0.0, 1e-4, 0.04, 0.2):
                x, xd = K._drive_stage(math.sin(phi0), math.cos(phi0), phi0, dphi, om, dc,
                                       use_int)
                xr, xdr, _ = C.drive_displacement(dphi / om, phi0, om, orders, amps, phases)
                assert abs(x - xr) <= 1e-15 + 1e-11 * abs(xr)
                assert abs(xd - xdr) <= 1e-12 + 1e-11 * abs(xdr)


def test_drive_taylor_polynomial_matches_drive_displacement():
    """The integrator's drive over a sample interval (Taylor polynomials about its middle,
    degree chosen for a 1e-16 truncation) equals the general harmonic sum to rounding over
    the whole interval, integer and non-integer orders; too fast a drive for the highest
    degree falls back (-1) to the per-stage rotation."""
    om = 2 * math.pi * 20.0
    for orders in (np.array([1.0, 2.0, 3.0, 4.0, 5.0]), np.array([1.0, 2.5])):
        amps = np.linspace(1.8e-4, 1e-5, orders.size)
        phases = np.linspace(0.0, 2.0, orders.size)
        use_int, dc = K._drive_table(orders, amps, phases)
        for dt in (5e-4, 2e-3):
            W = np.zeros((K.N_ROWS, K.N_WIDTH))
            for phi0 in (0.0, 1.3, 1e3 + 0.4):
                deg = K._drive_taylor(W, phi0, om, dt, dc, use_int)
                assert 0 <= deg <= K.DRIVE_MAX_DEGREE
                for tau in np.linspace(0.0, dt, 7):
                    x, xd = K._drive_poly(W, deg, tau - dt / 2)
                    xr, xdr, _ = C.drive_displacement(tau, phi0, om, orders, amps, phases)
                    assert abs(x - xr) <= 1e-12 * amps[0], (deg, tau, x - xr)
                    assert abs(xd - xdr) <= 1e-12 * amps[0] * om, (deg, tau, xd - xdr)
    use_int, dc = K._drive_table(np.array([1.0, 40.0]), np.array([1e-4, 1e-5]), np.zeros(2))
    assert K._drive_taylor(np.zeros((K.N_ROWS, K.N_WIDTH)), 0.0, om, 5e-3, dc, use_int) == -1


def test_slow_sample_rate_uses_the_rotation_drive_and_agrees():
    """At 200 Hz sampling the 5th harmonic turns 1.6 rad per half interval, beyond the
    Taylor drive (fallback to the per-stage rotation); with a constant command the run must
    agree with the 2 kHz one at the common sample times (the physics does not depend on
    the hold rate), to the integration tolerance."""
    plant = ResonantEHA.proof_of_concept()
    sc = Scenario(duration_s=0.3)
    _, dc = K._drive_table(sc.orders, sc.amplitudes, sc.phases)
    om = 2 * math.pi * sc.frequency_hz
    assert K._drive_degree(om, 1 / 200.0, dc) == -1  # the fallback is what runs at 200 Hz
    assert K._drive_degree(om, 1 / 2000.0, dc) >= 0
    runs = {}
    for fs in (200.0, 2000.0):
        dt = 1.0 / fs
        n = int(round(0.3 * fs))
        t = np.arange(n) * dt
        _, out = plant.advance_many(plant.reset(sc), 0.0, dt, np.full(n, -1.0), sc.phase(t),
                                    sc.interval_rates(t, dt), sc.orders, sc.amplitudes,
                                    sc.phases)
        runs[fs] = out[:, 0]
    fast = runs[2000.0][9::10]
    assert np.sqrt(np.mean((runs[200.0] - fast) ** 2)) < 1e-3 * np.std(fast)


def test_kink_location_counts_and_same_rhs():
    """Kink location (default) cuts steps at the free-play edges and the pump-friction band;
    with free play and Coulomb friction off there is nothing to locate. The debug counters
    add up: rhs evaluations = 6 per attempted or abandoned step + 1 per sample."""
    sc = Scenario(duration_s=0.1)
    dt, n = 5e-4, 200
    t = np.arange(n) * dt
    for opts, expect_cuts in ((dict(), True), (dict(free_play=False, coulomb_friction=False),
                                              False)):
        plant = ResonantEHA.proof_of_concept(**opts)
        c = np.zeros(K.N_COUNTERS, dtype=np.int64)
        out = np.empty((n, K.N_OUT))
        st = K.advance_many_counted(plant.reset(sc), 0.0, dt, np.full(n, -1.0), sc.phase(t),
                                    sc.interval_rates(t, dt), sc.orders, sc.amplitudes,
                                    sc.phases, plant.parameter_vector, plant.rtol,
                                    plant.error_scale, plant.divergence_bound, plant.max_steps,
                                    out, c)
        assert st[0] == 0
        assert (c[K.CNT_KINK] > 0) == expect_cuts
        assert c[K.CNT_RHS] == 6 * (c[K.CNT_STEPS] + c[K.CNT_KINK]) + n
        assert c[K.CNT_LIMIT:].sum() == c[K.CNT_STEPS]
        _, out2 = plant.advance_many(plant.reset(sc), 0.0, dt, np.full(n, -1.0), sc.phase(t),
                                     sc.interval_rates(t, dt), sc.orders, sc.amplitudes,
                                     sc.phases)
        assert_allclose(out2, out, rtol=0, atol=0)  # the counters do not change the result


def test_equilibrium_kept_per_operating_point_is_an_independent_copy():
    # the root search runs once per plant and operating point; every call gets its own
    # array (reset writes into it), equal to a fresh plant's
    plant = ResonantEHA.proof_of_concept()
    y1 = plant.equilibrium(-1.0, 0.0, 0.02)
    y1[:] = np.nan
    y2 = plant.equilibrium(-1.0, 0.0, 0.02)
    fresh = ResonantEHA.proof_of_concept().equilibrium(-1.0, 0.0, 0.02)
    assert np.array_equal(y2, fresh) and np.all(np.isfinite(y2))
    assert not np.array_equal(plant.equilibrium(-0.5, 0.0, 0.02), fresh)
    with pytest.raises(ValueError, match="offset_torque_nm"):
        plant.equilibrium(math.nan)

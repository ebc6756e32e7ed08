"""Full-scale parameter sets, the two-mass strut and the four-strut airframe (issue 13)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from acsr import units as u
from acsr.loop import run_open_loop, simulate
from acsr.params import EHAParams, LinearEHAParams, appendix_sizes, motor_rotor_inertia
from acsr.scenarios import Scenario
from plants import (
    GearboxAirframe,
    ResonantEHA,
    SingleDOF,
    TwoMassStrut,
    ZeroDOF,
    hub_load_scenario,
)

G = 9.80665

# Appendix C as printed: piston area [m^2], maximum inertia [kg cm^2] per pump
APPENDIX_C = {
    "Light 1": (0.000467, (1.2, 0.238, 0.0594)),
    "Light 2": (0.0007, (1.76, 0.44, 0.11)),
    "Intermediate 1": (0.00117, (3.12, 0.733, 0.183)),
    "Intermediate 2": (0.00163, (4.42, 1.08, 0.271)),
    "Heavy": (0.00233, (3.05, 0.825, 0.206)),
}


# --------------------------------------------------------------------------------------
# EHAParams.from_rotorcraft_size
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(APPENDIX_C))
def test_from_rotorcraft_size_reproduces_appendix_c(name):
    area_printed, inertia_printed = APPENDIX_C[name]
    size = {s.name: s for s in appendix_sizes()}[name]
    for pump in (1, 2, 3):
        e = EHAParams.from_rotorcraft_size(name, pump=pump)
        assert_allclose(e.cylinder.piston_area, area_printed, rtol=0.01)  # k x / 150 bar
        assert e.pump.displacement == size.pump_displacements[pump - 1]
        assert e.strut_stiffness == size.strut_stiffness
        # Appendix C: 0.7 k/w^2 (D/A)^2; here 0.704 (the Table 4.1 fluid at 700 MPa) and
        # 3-figure rounding of the printed inertia
        assert_allclose(u.to_kg_cm2(e.motor.inertia), inertia_printed[pump - 1], rtol=0.015)


def test_appendix_c_mass_factor_is_the_fluid_stiffness_ratio():
    """Appendix C's 0.7 single-DOF mass factor = k_h / (k + k_h) of the Table 4.1 fluid
    at 700 MPa (THESIS_NOTES), which the fluid-volume rule keeps at every size."""
    t41 = LinearEHAParams.table_4_1()
    for b, expected in ((700e6, 0.704), (900e6, 0.754)):
        for s in appendix_sizes():
            e = EHAParams.from_rotorcraft_size(s.name, bulk_modulus=b)
            a, v, k = e.cylinder.piston_area, e.hydraulics.chamber_volume, e.strut_stiffness
            k_h = 2.0 * b * a * a / v  # eq 4.9 at the piston
            assert_allclose(k_h / (k + k_h), expected, atol=0.0015)
        k_h41 = 2.0 * b * t41.piston_area**2 / t41.fluid_volume
        assert_allclose(k_h41 / (t41.strut_stiffness + k_h41), expected, atol=0.0015)
    # the undamped single-DOF notch of the default inertia is at the blade-passing frequency
    e = EHAParams.from_rotorcraft_size("Heavy")
    lin = e.linear()
    sd = SingleDOF(lin.strut_stiffness, lin.piston_area, lin.pump_displacement, lin.inertia,
                   0.0, 0.0, lin.bulk_modulus, lin.fluid_volume)
    assert_allclose(sd.passive_min_frequency_hz(), 18.0, rtol=1e-6)


def test_motor_scaling_delivers_the_sizing_torque():
    for s in appendix_sizes():
        for pump in (1, 2, 3):
            e = EHAParams.from_rotorcraft_size(s.name, pump=pump)
            need = (e.pump.displacement / e.cylinder.piston_area) * s.strut_stiffness * \
                s.dynamic_stroke * abs(complex(1 - 0.64, 2 * 0.3 * 0.8))  # eq 4.5, r = 0.8
            m = e.motor
            assert m.peak_torque >= need * (1 - 1e-12)
            assert m.continuous_torque >= need / math.sqrt(2) * (1 - 1e-12)
            scale = m.peak_torque / 6.0  # stack-length scale of the KBMS 17x01C
            assert_allclose([m.continuous_torque, m.torque_constant, m.resistance],
                            [2.1 * scale, 0.355 * scale, 1.56 * scale], rtol=1e-12)
    # Light 1 is the proof-of-concept size: the rig's motor unscaled
    light = EHAParams.from_rotorcraft_size("Light 1").motor
    assert (light.peak_torque, light.continuous_torque) == (6.0, 2.1)
    heavy = EHAParams.from_rotorcraft_size("Heavy").motor
    assert_allclose(heavy.peak_torque, 10.01, atol=0.01)
    assert_allclose(heavy.continuous_torque, 3.50, atol=0.01)
    # pumps 2 and 3: the scaled rotor alone exceeds the inertia the tuning needs
    assert motor_rotor_inertia(EHAParams.from_rotorcraft_size("Heavy", 2)) > \
        EHAParams.from_rotorcraft_size("Heavy", 2).motor.inertia
    assert motor_rotor_inertia(EHAParams.from_rotorcraft_size("Heavy", 1)) < heavy.inertia


@pytest.mark.parametrize("notch", [16.0, 18.0, 20.0])
def test_from_rotorcraft_size_notch_tuning(notch):
    e = EHAParams.from_rotorcraft_size("Heavy", notch_hz=notch)
    sd = SingleDOF.from_params(e.linear())
    assert_allclose(sd.passive_min_frequency_hz(), notch, rtol=1e-6)


def test_from_rotorcraft_size_bad_input():
    with pytest.raises(ValueError, match="name"):
        EHAParams.from_rotorcraft_size("Huge")
    for pump in (4, 0, 2.0, "2", True):
        with pytest.raises(ValueError, match="pump"):
            EHAParams.from_rotorcraft_size("Heavy", pump=pump)
    assert EHAParams.from_rotorcraft_size("Heavy", pump=np.int64(2)) == \
        EHAParams.from_rotorcraft_size("Heavy", pump=2)
    with pytest.raises(ValueError, match="bulk_modulus.*Pa"):
        EHAParams.from_rotorcraft_size("Heavy", bulk_modulus=-1.0)
    with pytest.raises(ValueError, match="notch_hz"):
        EHAParams.from_rotorcraft_size("Heavy", notch_hz=0.0)


# --------------------------------------------------------------------------------------
# Scenario hub loads
# --------------------------------------------------------------------------------------
def test_scenario_hub_loads_round_trip_and_validation():
    assert Scenario().hub_loads == () and Scenario().hub_load_array is None
    assert Scenario().drive(0.0, 1.0).hub_loads is None
    h = np.array([[1 + 2j, 0, 3, 0, 0, 1j], [0.5, 0, 0, 0, 0, 0]])
    sc = hub_load_scenario(h, (1, 2))
    assert_allclose(sc.hub_load_array, h)
    back = Scenario.from_dict(json.loads(json.dumps(sc.to_dict())))
    assert_allclose(back.hub_load_array, h)
    assert_allclose(sc.drive(0.3, 100.0).hub_loads, h)
    with pytest.raises(ValueError, match="hub_loads"):
        Scenario(hub_loads=np.ones((3, 6)))  # 5 orders by default
    with pytest.raises(ValueError, match="hub_loads"):
        hub_load_scenario(np.ones((1, 5)), (1,))


def test_airframe_refuses_an_input_it_would_ignore(aw101):
    """The airframe is driven by hub loads: a gearbox displacement, or no hub loads at
    all, is an error before the run (as hub loads are for a single strut)."""
    from dataclasses import replace

    from acsr.loop import run_open_loop

    sc = hub_load_scenario(aw101.hub_loads_aw101((1,)), (1,), duration_s=0.01)
    run_open_loop(aw101, sc, sample_rate_hz=2000.0)
    with pytest.raises(ValueError, match="amplitude_m = 0.001 m.*hub loads"):
        run_open_loop(aw101, replace(sc, amplitude_m=1e-3), sample_rate_hz=2000.0)
    with pytest.raises(ValueError, match="hub_load_scenario"):
        run_open_loop(aw101, Scenario(amplitude_m=0.0, duration_s=0.01),
                      sample_rate_hz=2000.0)
    with pytest.raises(ValueError, match="target_g = 5.0 g"):
        aw101.hub_loads_aw101((1,), target_g=5.0)
    with pytest.raises(ValueError, match="vertical accelerometer"):
        GearboxAirframe.aw101_scale(sensor_directions=np.array([[0.0, 1.0, 0.0]] * 8)
                                    ).hub_loads_aw101((1,))


# --------------------------------------------------------------------------------------
# TwoMassStrut
# --------------------------------------------------------------------------------------
def _undamped(s: SingleDOF) -> SingleDOF:
    return SingleDOF(s.strut_stiffness, s.piston_area, s.pump_displacement, s.inertia, 0.0,
                     0.0, s.bulk_modulus, s.fluid_volume)


def test_two_mass_strut_defaults_and_signals():
    t = TwoMassStrut()
    assert repr(t.eha) == repr(SingleDOF.table_4_1())
    ss = t.linear_model()
    assert list(ss.input_labels) == ["F_gearbox", "T"]
    assert list(ss.output_labels) == ["a_fuselage", "F_strut", "x_gearbox"]
    # strut impedance is eq 4.13's passive force per displacement
    f = np.array([10.0, 22.0, 40.0])
    assert_allclose(t.strut_impedance(f), SingleDOF.table_4_1().passive_force_response(f),
                    rtol=1e-10)
    # a_f / F_g = Z / (m_g m_f s^2 + Z (m_g + m_f)) for a free fuselage
    s = 2j * np.pi * f
    z = t.strut_impedance(f)
    expect = z / (t.gearbox_mass * t.fuselage_mass * s**2 + z * (t.gearbox_mass + t.fuselage_mass))
    assert_allclose(t.frequency_response(f)[:, 0, 0], expect, rtol=1e-9)


@pytest.mark.parametrize("masses", [(5.0, 5.0), (50.0, 450.0), (2000.0, 20000.0)])
@pytest.mark.parametrize("mount", [0.0, 2e6])
def test_two_mass_undamped_null_is_the_antiresonance(masses, mount):
    dev = _undamped(SingleDOF.table_4_1())
    t = TwoMassStrut(dev, *masses, mounting_stiffness=mount)
    assert_allclose(t.fuselage_null_frequency_hz(), dev.passive_min_frequency_hz(), rtol=0.01)


def test_two_mass_damped_minima_part():
    t = TwoMassStrut()
    null, strut = t.fuselage_null_frequency_hz(), t.strut_minimum_frequency_hz()
    assert_allclose(strut, SingleDOF.table_4_1().passive_min_frequency_hz(), rtol=1e-4)
    assert null > 1.3 * strut  # Table 4.1 device, quarter masses: 29.2 vs 19.9 Hz
    # zero-DOF device, damping ratio 0.3, heavy masses: |Z| / w^2 is minimal at
    # w0 / sqrt(1 - 2 zeta^2), |Z| at w0 sqrt(1 - 2 zeta^2): 22 % apart
    z = ZeroDOF.table_4_1(0.3)
    dev = SingleDOF(z.strut_stiffness, z.piston_area, z.pump_displacement, z.inertia,
                    z.damping, 0.0, 1e14, 8.9e-6)
    heavy = TwoMassStrut(dev, 5e5, 5e6)
    f0 = z.antiphase_frequency_hz
    assert_allclose(heavy.strut_minimum_frequency_hz(), f0 * math.sqrt(0.82), rtol=1e-4)
    assert_allclose(heavy.fuselage_null_frequency_hz(), f0 / math.sqrt(0.82), rtol=0.002)


def test_two_mass_time_domain_matches_frequency_response():
    t = TwoMassStrut()
    sc = Scenario(frequency_hz=25.0, amplitude_m=0.0, harmonics=(), force_amplitude_n=1000.0,
                  duration_s=1.5, offset_torque_nm=0.0)
    res = run_open_loop(t, sc, sample_rate_hz=2000.0)
    n = 400
    ph = sc.phase(res.time[-n:])
    basis = np.column_stack([np.sin(ph), np.cos(ph)])
    c = np.linalg.lstsq(basis, res.signals["a_fuselage"][-n:], rcond=None)[0]
    expect = 1000.0 * t.frequency_response(25.0)[0, 0, 0]  # Im(F e^{i phi}) convention
    assert_allclose(complex(c[0], c[1]), expect, rtol=2e-3)


# --------------------------------------------------------------------------------------
# GearboxAirframe (linear)
# --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def aw101():
    return GearboxAirframe.aw101_scale("linear")


def test_aw101_geometry_signals_and_info(aw101):
    assert_allclose(aw101.strut_lengths, 1.006, rtol=1e-12)  # Appendix A
    ss = aw101.linear_model()
    assert list(ss.input_labels) == ["F_x", "F_y", "F_z", "M_x", "M_y", "M_z",
                                     "T_1", "T_2", "T_3", "T_4"]
    assert list(ss.output_labels)[:8] == [f"a_{j}" for j in range(1, 9)]
    assert list(ss.output_labels)[8:16] == [f"F_strut_{i}" for i in range(1, 5)] + \
        [f"stroke_{i}" for i in range(1, 5)]
    info = aw101.controller_info_data()
    heavy = EHAParams.from_rotorcraft_size("Heavy").motor
    assert info["torque_limit_nm"] == heavy.peak_torque
    assert info["rms_torque_limit_nm"] == heavy.continuous_torque
    assert info["baseline_stiffness_n_per_m"] == 100e6
    assert info["baseline_damping_n_s_per_m"] > 0
    # the T-matrix is the linear model's frequency response
    f = np.array([18.0, 36.0])
    g = np.asarray(ss(2j * np.pi * f))  # (n_out, n_in, m)
    assert_allclose(info["secondary_path"](f), np.moveaxis(g[:8, 6:10], 2, 0), rtol=1e-8)


def test_aw101_rigid_body_and_scaled_vibration(aw101):
    # far below every mode the airframe accelerates as one rigid body: F_z / total mass
    f = np.array([0.05])
    h = aw101.hub_response(f, include_other_path=False)[0]
    total = aw101.gearbox_mass + aw101.fuselage_mass
    vert = np.abs(aw101.sensor_directions[:, 2]) > 0.5
    assert_allclose(np.abs(h[vert, 2]), 1.0 / total, rtol=0.01)
    # hub loads scaled to the published 0.1-0.15 g with rigid struts (0.12 g)
    rigid = aw101.with_actuators("rigid")
    y = rigid.disturbance_response(np.array([18.0]), aw101.hub_loads_aw101((1,)))[0]
    rms = math.sqrt(np.mean(np.abs(y[:8][vert]) ** 2) / 2) / G
    assert_allclose(rms, 0.12, rtol=1e-9)


def test_aw101_isolator_nulls_strut_forces_but_not_other_paths(aw101):
    iso = aw101.with_actuators("isolator")
    hub = aw101.hub_loads_aw101((1,))
    y = iso.disturbance_response(np.array([18.0]), hub)[0]
    rigid = aw101.with_actuators("rigid").disturbance_response(np.array([18.0]), hub)[0]
    assert np.max(np.abs(y[8:12])) < 1e-9 * np.max(np.abs(rigid[8:12]))
    # the restraint (diaphragm) and the other path (tail boom) still shake the fuselage
    assert np.max(np.abs(y[:8])) > 0.01 * G
    # with neither, tuned isolators leave the fuselage still at 18 Hz (DAVI anti-resonance)
    alone = GearboxAirframe.aw101_scale("isolator", other_path=False,
                                        restraint_stiffness=np.zeros(6))
    y0 = alone.disturbance_response(np.array([18.0]), hub)[0]
    assert np.max(np.abs(y0[:8])) < 1e-9 * np.max(np.abs(y[:8]))


def test_force_actuator_matches_the_eha_quasi_statically(aw101):
    """At low frequency the single-DOF EHA is a force generator (A/D) T in parallel with
    the strut spring (eq 4.8-4.10 with the rotor at rest): the ideal force actuator."""
    f = np.array([0.2])
    g_force = aw101.with_actuators("force").strut_force_path(f)
    g_eha = aw101.strut_force_path(f)
    assert_allclose(g_eha, g_force, rtol=0.02, atol=0.002 * aw101.gear_ratio)


def test_airframe_plant_is_exact_and_loop_consistent(aw101):
    hub = aw101.hub_loads_aw101((1, 2, 3))
    sc = hub_load_scenario(hub, (1, 2, 3), duration_s=0.3)
    res = run_open_loop(aw101, sc, sample_rate_hz=2000.0)
    # steady start: the samples are the exact periodic response
    n = 200
    ph = sc.phase(res.time[-n:])
    for o in (1, 2, 3):
        basis = np.column_stack([np.sin(o * ph), np.cos(o * ph)] +
                                [f(k * ph) for k in (1, 2, 3) if k != o for f in (np.sin, np.cos)])
        c = np.linalg.lstsq(basis, res.signals["a_3"][-n:], rcond=None)[0]
        expect = aw101.disturbance_response(np.array([18.0 * o]), hub[o - 1:o])[0][2]
        assert_allclose(complex(c[0], c[1]), expect, rtol=1e-6)

    class Sine:
        def reset(self, info):
            self.limit = info.torque_limit_nm

        def step(self, t, phase, speed, m):
            return 0.5 * np.sin(phase + np.arange(4))

        def diagnostics(self):
            return {}

    closed = simulate(aw101, Sine(), sc, sample_rate_hz=2000.0, torque_limit_nm=10.0)
    cmds = closed.signals["command"]
    open_ = run_open_loop(aw101, sc, commands=cmds, sample_rate_hz=2000.0)
    for name in ("a_1", "F_strut_2", "stroke_3", "omega_m_4", "power_1"):
        assert_allclose(closed.signals[name], open_.signals[name],
                        atol=1e-9 * np.max(np.abs(open_.signals[name])))


@pytest.mark.parametrize("kind", ["linear", "linearised"])
def test_block_diagonal_stepping_equals_the_dense_step(aw101, kind):
    """advance_many steps the airframe in block-diagonal (modal) coordinates, one compiled
    loop; advance takes one dense exact step per call. With random torques, a rotor-speed
    ramp and a step (the hub loads' particular solution re-based every sample) both agree
    to 1e-9 of each signal (the linearised EHAs fall back to the dense matrix as one
    block: their 20 near-zero eigenvalues include Jordan chains that the blocks would
    reproduce to ~1e-9 only)."""
    from acsr.scenarios import SpeedRamp, SpeedStep

    plant = aw101 if kind == "linear" else aw101.with_actuators(kind)
    hub = aw101.hub_loads_aw101((1, 2, 3))
    cmds = np.random.default_rng(3).normal(0.0, 1.0, (300, 4))
    for speed in (SpeedRamp(change=-0.1, start_s=0.02, duration_s=0.05),
                  SpeedStep(change=0.05, time_s=0.1)):
        sc = hub_load_scenario(hub, (1, 2, 3), duration_s=0.15, rotor_speed=speed)
        many = run_open_loop(plant, sc, commands=cmds, sample_rate_hz=2000.0)
        x = plant.reset(sc)
        dt = 1.0 / 2000.0
        ys = []
        for k, drive in enumerate(sc.drives(2000.0)):
            x, y = plant.advance(x, k * dt, dt, cmds[k], drive)
            ys.append(y)
        for j, name in enumerate(plant.output_names):
            ref = np.max(np.abs(many.signals[name]))
            assert_allclose(np.array(ys)[:, j], many.signals[name], rtol=0, atol=1e-9 * ref,
                            err_msg=name)
        assert_allclose(many.metadata["final_state"], x, rtol=1e-9,
                        atol=1e-9 * np.max(np.abs(x)))
    sizes = plant._modal_discrete(dt)["sizes"]
    assert (sizes[0], len(sizes)) == ((12, 15) if kind == "linear" else (60, 1))


def test_actuator_runs_free_with_a_fault(aw101):
    from acsr.scenarios import Fault

    hub = aw101.hub_loads_aw101((1,))
    sc = hub_load_scenario(hub, (1,), duration_s=0.1,
                           faults=(Fault("actuator_gain", 0.05, 0.0, channel=1),))
    res = run_open_loop(aw101, sc, commands=np.full((200, 4), 1.0), sample_rate_hz=2000.0)
    power = res.signals["power_2"]
    assert np.all(power[101:] == 0.0) and np.all(power[:99] != 0.0)


def test_cosimulation_is_why_the_struts_are_integrated_together(aw101):
    """A sample-delayed co-simulation at the 2 kHz loop rate is stable here but wrong by
    ~39 % in the accelerations at 18 Hz (error first order in dt: ~4.6 % at 20 kHz),
    against the 2 % the nonlinear plant must meet."""
    e2 = aw101.cosimulation_error(2000.0)
    e20 = aw101.cosimulation_error(20000.0)
    assert e2["acceleration_error"] > 0.2
    assert e2["strut_force_error"] > 0.1
    assert_allclose(e2["acceleration_error"] / e20["acceleration_error"], 8.5, rtol=0.2)


def test_airframe_bad_input(aw101):
    with pytest.raises(ValueError, match="actuators"):
        aw101.with_actuators(["rigid", "rigid", "rigid"])
    with pytest.raises(ValueError, match="actuators"):
        aw101.with_actuators("hydraulic")
    with pytest.raises(ValueError, match="hub loads"):
        aw101.reset(Scenario())
        aw101.advance(np.zeros(aw101._nx), 0.0, 5e-4, np.zeros(4), Scenario().drive(0, 1))
    with pytest.raises(ValueError, match="command"):
        sc = hub_load_scenario(np.ones((1, 6)), (1,))
        aw101.advance(aw101.reset(sc), 0.0, 5e-4, np.zeros(3), sc.drive(0.0, 100.0))


# --------------------------------------------------------------------------------------
# Nonlinear four-strut airframe
# --------------------------------------------------------------------------------------
def test_nonlinear_airframe_linear_model():
    """linear_model() of the nonlinear airframe is its EHAs' linearisation (60 states:
    the compiled integrator's 61 hold the full EHA states and the step size), with the
    same named signals as every other kind, and what frequency_response, the T-matrix and
    the slow agreement test below use."""
    nl = GearboxAirframe.aw101_scale("nonlinear")
    ss = nl.linear_model()
    assert list(ss.input_labels) == ["F_x", "F_y", "F_z", "M_x", "M_y", "M_z",
                                     "T_1", "T_2", "T_3", "T_4"]
    assert list(ss.output_labels) == ([f"a_{j}" for j in range(1, 9)]
                                      + [f"F_strut_{i}" for i in range(1, 5)]
                                      + [f"stroke_{i}" for i in range(1, 5)]
                                      + [f"omega_m_{i}" for i in range(1, 5)])
    assert ss.nstates == len(nl.linear_state_names) == 2 * 16 + 4 * 7
    assert len(nl.state_names) == ss.nstates + 1  # the integrator's state differs
    f = np.array([18.0, 36.0, 54.0])
    g = np.moveaxis(np.asarray(ss(2j * np.pi * f)), 2, 0)  # (m, out, in)
    assert_allclose(g, nl.frequency_response(f)[:, :, [0, 1, 2, 3, 4, 5, 7, 8, 9, 10]],
                    rtol=1e-9, atol=1e-12 * np.max(np.abs(g)))
    assert_allclose(nl.controller_info_data()["secondary_path"](f), g[:, :8, 6:],
                    rtol=1e-9)
    with_other = nl.linear_model(include_other_path=True)
    assert list(with_other.input_labels)[-1] == "F_other"


def _harmonic_errors(plant, hub, duration, orders=(1, 2, 3)):
    sc = hub_load_scenario(hub, (1, 2, 3), duration_s=duration)
    res = run_open_loop(plant, sc, sample_rate_hz=2000.0)
    n = int(2000 / 18 * 9)
    ph = sc.phase(res.time[-n:])
    basis = np.column_stack([f(o * ph) for o in (1, 2, 3) for f in (np.sin, np.cos)]
                            + [np.ones(n), res.time[-n:]])
    names = plant.output_names[:20]
    # the reference is the plant's own linear_model() (with the other-path input)
    ss = plant.linear_model(include_other_path=True)
    assert list(ss.output_labels) == list(names)
    op = plant.other_path
    worst = {}
    for o in orders:
        g = np.asarray(ss(2j * np.pi * 18.0 * o))  # (20, 11): hub 6, T 4, F_other
        h = hub[o - 1]
        expect = g[:, :6] @ h + g[:, 10] * op.gain * np.exp(1j * op.phase_rad) * h[2]
        errs = []
        for j, name in enumerate(names):
            c = np.linalg.lstsq(basis, res.signals[name][-n:], rcond=None)[0]
            errs.append(abs(complex(c[2 * o - 2], c[2 * o - 1]) - expect[j]) / abs(expect[j]))
        worst[o] = max(errs)
    return worst


@pytest.mark.slow
def test_nonlinear_airframe_agrees_with_linear_model(aw101):
    """Friction and free play off: the compiled four-EHA integrator against its own
    linear_model() (the EHAs' linearisation) within 2 % in every channel, orders 1-3."""
    hub = aw101.hub_loads_aw101((1, 2, 3)) * 0.2
    eha = ResonantEHA(aw101.eha, free_play=False, coulomb_friction=False, leakage=False)
    nl = aw101.with_actuators([eha] * 4)
    worst = _harmonic_errors(nl, hub, 1.0)
    assert max(worst.values()) < 0.02, worst
    # with the (asymmetric, 5.2.6) pump leakage on, each order alone still agrees; together
    # the fundamental's second-harmonic distortion shows at order 2
    eha = ResonantEHA(aw101.eha, free_play=False, coulomb_friction=False)
    nl = aw101.with_actuators([eha] * 4)
    for o in (1, 3):
        only = np.zeros_like(hub)
        only[o - 1] = hub[o - 1]
        assert _harmonic_errors(nl, only, 0.6, orders=(o,))[o] < 0.02
    info = nl.controller_info_data()
    assert info["actuator_kinds"] == ("nonlinear",) * 4
    assert info["torque_limit_nm"] == aw101.eha.motor.peak_torque


def test_harmonic_orders_in_any_order(aw101):
    """Hub-load orders need not ascend: with (1, 3, 2) and a rotor-speed ramp (the
    particular solution re-based every sample) advance_many equals the per-sample dense
    step (which takes cos/sin of each order directly) to 1e-9 of each signal."""
    from acsr.scenarios import SpeedRamp

    hub = aw101.hub_loads_aw101((1, 3, 2))
    cmds = np.random.default_rng(5).normal(0.0, 1.0, (120, 4))
    sc = hub_load_scenario(hub, (1, 3, 2), duration_s=0.06,
                           rotor_speed=SpeedRamp(change=-0.1, start_s=0.01, duration_s=0.03))
    many = run_open_loop(aw101, sc, commands=cmds, sample_rate_hz=2000.0)
    x = aw101.reset(sc)
    ys = []
    for k, drive in enumerate(sc.drives(2000.0)):
        x, y = aw101.advance(x, k * 5e-4, 5e-4, cmds[k], drive)
        ys.append(y)
    for j, name in enumerate(aw101.output_names):
        ref = np.max(np.abs(many.signals[name]))
        assert_allclose(np.array(ys)[:, j], many.signals[name], rtol=0, atol=1e-9 * ref,
                        err_msg=name)

"""acsr.scenarios: the default thesis test, validation, speed schedules, drive."""

import json
import math

import numpy as np
import pytest

from acsr.scenarios import ConstantSpeed, Fault, Harmonic, Scenario, SpeedRamp, SpeedStep


def test_default_is_the_thesis_test():
    # Section 6.1.1: 0.18 mm input, 20 Hz; 6.2: -1 N m offset; 6.1.2: input harmonics
    s = Scenario()
    assert s.frequency_hz == 20.0
    assert s.amplitude_m == 0.18e-3
    assert s.offset_torque_nm == -1.0
    assert [h.order for h in s.harmonics] == [2, 3, 4, 5]
    np.testing.assert_allclose([h.ratio for h in s.harmonics], [0.04, 0.03, 0.02, 0.01])
    assert all(h.phase_rad == 0.0 for h in s.harmonics)
    np.testing.assert_allclose(s.amplitudes, 0.18e-3 * np.array([1, 0.04, 0.03, 0.02, 0.01]))
    assert isinstance(s.rotor_speed, ConstantSpeed)


@pytest.mark.parametrize("kwargs, words", [
    ({"frequency_hz": -20.0}, ["frequency_hz", "-20.0", "Hz"]),
    ({"amplitude_m": float("nan")}, ["amplitude_m", "m"]),
    ({"duration_s": 0.0}, ["duration_s", "s"]),
    ({"noise": -1.0}, ["noise", "N"]),
    ({"offset_torque_nm": float("inf")}, ["offset_torque_nm", "N m"]),
    ({"harmonics": [(1, 0.1)]}, ["order"]),
    ({"harmonics": [(2, 0.1), (2, 0.2)]}, ["repeated"]),
    ({"harmonics": [(2, -0.1)]}, ["ratio"]),
    ({"rotor_speed": 1.0}, ["rotor_speed"]),
    ({"seed": -3}, ["seed"]),
])
def test_bad_input_names_field_value_and_unit(kwargs, words):
    with pytest.raises(ValueError) as err:
        Scenario(**kwargs)
    for w in words:
        assert w in str(err.value)


def test_harmonics_accept_tuples_with_phase():
    s = Scenario(harmonics=[(2, 0.1, 0.5), Harmonic(3, 0.2)])
    np.testing.assert_allclose(s.orders, [1, 2, 3])
    np.testing.assert_allclose(s.phases, [0, 0.5, 0])


@pytest.mark.parametrize("schedule", [ConstantSpeed(0.9), SpeedRamp(-0.1, 0.3, 0.8),
                                      SpeedStep(0.05, 0.4)])
def test_schedule_integral_matches_numerical_quadrature(schedule):
    t = np.linspace(0.0, 2.0, 200_001)
    r = schedule.ratio(t)
    numeric = np.concatenate([[0.0], np.cumsum(0.5 * (r[1:] + r[:-1]) * np.diff(t))])
    np.testing.assert_allclose(schedule.integral(t), numeric, atol=1e-5)


def test_ramp_and_step_values():
    ramp = SpeedRamp(change=-0.10, start_s=0.5, duration_s=2.0)
    np.testing.assert_allclose(ramp.ratio([0.0, 0.5, 1.5, 2.5, 9.0]), [1, 1, 0.95, 0.9, 0.9])
    step = SpeedStep(change=0.05, time_s=1.0)
    np.testing.assert_allclose(step.ratio([0.99, 1.0, 3.0]), [1.0, 1.05, 1.05])
    with pytest.raises(ValueError, match="change"):
        SpeedRamp(change=-1.5)


def test_interval_rates_make_the_phase_exact_at_interval_ends():
    s = Scenario(rotor_speed=SpeedRamp(-0.1, 0.2, 0.5), duration_s=1.0)
    fs = 2000.0
    t = s.sample_times(fs)
    w = s.interval_rates(t, 1 / fs)
    np.testing.assert_allclose(s.phase(t) + w / fs, s.phase(t + 1 / fs), rtol=0, atol=1e-9)
    # instantaneous frequency 20 Hz * ratio
    np.testing.assert_allclose(s.frequency(np.array([0.0, 1.0])), [20.0, 18.0])


def test_drive_reproduces_displacement():
    s = Scenario(harmonics=[(2, 0.04, 0.3), (3, 0.03)])
    d = s.drive(phase0=0.7, omega=2 * math.pi * 20)
    x = np.sum(d.amplitudes * np.sin(d.orders * d.phase0 + d.phases))
    t = 0.7 / (2 * math.pi * 20)
    assert math.isclose(float(s.displacement(t)), x, rel_tol=1e-12)
    assert s.sample_times(2000.0).shape == (4000,)


def test_roundtrip_dict_json():
    s = Scenario(rotor_speed=SpeedStep(0.05, 0.5), noise=2.0, seed=7,
                 faults=[Fault("sensor_gain", 0.5, 0.5)])
    d = json.loads(json.dumps(s.to_dict()))
    assert Scenario.from_dict(d) == s


def test_fault_gains():
    s = Scenario(faults=[Fault("actuator_gain", 1.0, 0.0), Fault("sensor_bias", 0.5, 3.0)])
    t = np.array([0.0, 0.6, 1.2])
    np.testing.assert_allclose(s.fault_gains(t, "actuator_gain", 1)[:, 0], [1, 1, 0])
    np.testing.assert_allclose(s.fault_gains(t, "sensor_bias", 1)[:, 0], [0, 3, 3])
    assert s.fault_gains(t, "sensor_gain", 1) is None
    with pytest.raises(ValueError, match="kind"):
        Fault("motor_fire", 0.0, 1.0)


def test_samples_and_drives_per_interval():
    s = Scenario(duration_s=0.01, rotor_speed=SpeedStep(0.05, 0.005))
    smp = s.samples(2000.0)
    assert smp.time.shape == smp.phase.shape == smp.omega.shape == (20,)
    drives = list(s.drives(2000.0))
    assert len(drives) == 20
    # consecutive drives join: phase0 + omega dt of one = phase0 of the next
    for a, b in zip(drives[:-1], drives[1:]):
        assert math.isclose(a.phase0 + a.omega / 2000.0, b.phase0, rel_tol=1e-12)
    assert math.isclose(drives[-1].omega, 2 * math.pi * 21.0)


def test_to_dict_is_the_dataclass_fields():
    # (written without dataclasses.asdict per call: the same dict, the same types)
    from dataclasses import asdict

    s = Scenario(rotor_speed=SpeedStep(0.05, 0.5), noise=2.0, seed=7,
                 harmonics=[(2, 0.04, 0.3), (3, 0.01)],
                 faults=[Fault("sensor_gain", 0.5, 0.5), Fault("tach_loss", 0.2, end_s=0.4)])
    d = s.to_dict()
    assert d["harmonics"] == [asdict(h) for h in s.harmonics]
    assert d["rotor_speed"] == {"kind": "step", **asdict(s.rotor_speed)}
    assert d["faults"] == [{k: v for k, v in asdict(f).items() if v is not None}
                           for f in s.faults]
    assert [type(v) for v in d["harmonics"][0].values()] == [int, float, float]
    d["harmonics"][0]["order"] = 9  # a copy: the scenario is unchanged
    assert s.harmonics[0].order == 2

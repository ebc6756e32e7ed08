"""acsr.loop.simulate: sampled-data timing, passive fast path, errors, noise, diagnostics."""

import math

import numpy as np
import pytest

from acsr import Scenario, SimulationError, simulate
from acsr.loop import CommandError, controller_info, run_open_loop
from acsr.scenarios import Fault, SpeedStep
from tests._toy import ConstantController, NullPlant, ToyPlant


class Recorder:
    """Records what the loop feeds it; commands a known sequence."""

    def reset(self, info):
        self.info = info
        self.seen = []
        self.k = 0

    def step(self, t, rotor_phase, rotor_speed, measurement):
        self.seen.append((t, rotor_phase, rotor_speed, measurement.copy()))
        self.k += 1
        return np.array([-1.0 + 0.5 * math.sin(rotor_phase)])

    def diagnostics(self):
        return {"k": self.k, "array": np.zeros(3)}


def test_passive_linear_plant_matches_single_dof_frequency_response():
    # The loop + harmonic analysis against plants.linear's transfer function F/X (eq 4.13)
    from plants import LinearPlant, SingleDOF

    model = SingleDOF.table_6_1()
    s = Scenario(duration_s=3.0, harmonics=((3, 0.05),))
    r = simulate(LinearPlant(model), None, s)
    h = r.harmonics("F_net", n=3, last_revolutions=10)
    g = model.passive_force_response(np.array([20.0, 60.0]))
    np.testing.assert_allclose(h.amplitude[[0, 2]], np.abs(g) * s.amplitudes, rtol=2e-3)
    np.testing.assert_allclose(h.phase[[0, 2]], np.angle(g), atol=2e-3)


def test_controller_sees_the_previous_sample_and_the_command_is_held():
    s = Scenario(duration_s=0.1)
    c = Recorder()
    r = simulate(ToyPlant(), c, s, sample_rate_hz=2000.0)
    n = 200
    assert len(c.seen) == n and r.time.shape == (n,)
    np.testing.assert_allclose(r.time, np.arange(1, n + 1) / 2000.0)
    # at step k the controller reads the measurement recorded for time[k-1]
    for k in (1, 50, 199):
        t, phi, w, m = c.seen[k]
        assert math.isclose(t, k / 2000.0)
        np.testing.assert_array_equal(m, r["measurement"][k - 1])
        assert math.isclose(phi, (2 * math.pi * 20 * t) % (2 * math.pi), abs_tol=1e-9)
        assert math.isclose(w, 2 * math.pi * 20)
        assert math.isclose(r["command"][k, 0], -1.0 + 0.5 * math.sin(phi))
    np.testing.assert_allclose(r["torque"], r["command"][:, 0])  # ZOH: the plant got it
    assert c.info.offset_torque_nm == -1.0 and c.info.torque_limit_nm == 6.0
    assert c.info.rms_torque_limit_nm == 2.1 and c.info.harmonics == (1, 2, 3, 4, 5)
    assert c.info.secondary_path is not None and c.info.plant_data["gain"] == 1000.0
    # diagnostics: scalars only, at 100 Hz by default
    assert "k" in r.diagnostics and "array" not in r.diagnostics
    assert r.diagnostics_time.shape == (10,)  # 0.1 s at 100 Hz


def test_fast_path_equals_the_python_loop():
    s = Scenario(duration_s=0.3)
    a = simulate(ToyPlant(many=True), None, s)  # advance_many
    b = simulate(ToyPlant(), None, s)  # advance loop in run_open_loop
    from controllers import Passive

    c = simulate(ToyPlant(), Passive(), s)  # closed loop with a Python controller
    for name in ("F_net", "z", "measurement", "command", "rotor_phase"):
        np.testing.assert_array_equal(a[name], b[name])
        np.testing.assert_allclose(a[name], c[name], rtol=0, atol=1e-12)


def test_command_beyond_the_limit_names_controller_and_time():
    with pytest.raises(CommandError, match=r"ConstantController.*t = 0\.000000"):
        simulate(ToyPlant(), ConstantController(6.5), Scenario(duration_s=0.01))
    with pytest.raises(CommandError, match="non-finite"):
        simulate(ToyPlant(), ConstantController(float("nan")), Scenario(duration_s=0.01))
    # at the limit is allowed
    simulate(ToyPlant(), ConstantController(-6.0), Scenario(duration_s=0.01))


def test_non_finite_plant_output_raises_with_time_and_signal():
    with pytest.raises(SimulationError) as err:
        simulate(ToyPlant(blow_up_at=0.05), ConstantController(0.0), Scenario(duration_s=0.2))
    assert "F_net" in str(err.value) and "0.050500" in str(err.value)
    assert math.isclose(err.value.time, 0.0505)
    with pytest.raises(SimulationError, match="F_net"):
        simulate(ToyPlant(blow_up_at=0.05), None, Scenario(duration_s=0.2))


class _Diverged(RuntimeError):
    pass


class FailingPlant(ToyPlant):
    def advance(self, state, t0, dt, command, drive):
        if t0 > 0.02:
            raise _Diverged("state [1e9, 3e12] diverged")
        return super().advance(state, t0, dt, command, drive)


def test_plant_runtime_error_is_re_raised_with_context():
    with pytest.raises(SimulationError, match="FailingPlant.*diverged") as err:
        simulate(FailingPlant(), ConstantController(0.0), Scenario(duration_s=0.1))
    assert isinstance(err.value.__cause__, _Diverged)


def test_bad_arguments_raise_before_work():
    with pytest.raises(ValueError, match="sample_rate_hz"):
        simulate(ToyPlant(), None, Scenario(), sample_rate_hz=-1.0)
    with pytest.raises(ValueError, match="record"):
        simulate(ToyPlant(), None, Scenario(duration_s=0.01), record=["nope"])
    with pytest.raises(ValueError, match="offset_torque_nm"):
        simulate(ToyPlant(), None, Scenario(offset_torque_nm=-7.0))
    with pytest.raises(ValueError, match="lacks reset"):
        simulate(ToyPlant(), object(), Scenario())


def test_noise_is_seeded():
    s = Scenario(duration_s=0.5, noise=10.0, seed=3)
    a = simulate(ToyPlant(), ConstantController(-1.0), s)  # = the offset torque
    b = simulate(ToyPlant(), ConstantController(-1.0), s)
    np.testing.assert_array_equal(a["measurement"], b["measurement"])
    c = simulate(ToyPlant(), ConstantController(-1.0),
                 Scenario(duration_s=0.5, noise=10.0, seed=4))
    assert not np.array_equal(a["measurement"], c["measurement"])
    e = a["measurement"][:, 0] - a["F_net"]
    assert 9.0 < e.std() < 11.0  # 1000 samples of N(0, 10): std within ~7 %
    # passive path draws the same noise
    p = simulate(ToyPlant(), None, s)
    np.testing.assert_allclose(p["measurement"], a["measurement"], atol=1e-9)


def test_faults_apply():
    s = Scenario(duration_s=0.2, faults=(Fault("actuator_gain", 0.1, 0.0),
                                         Fault("sensor_gain", 0.1, 2.0)))
    r = simulate(ToyPlant(), ConstantController(1.0), s)
    k = int(0.1 * 2000)
    assert r["torque"][k - 2] == 1.0 and r["torque"][k + 1] == 0.0
    np.testing.assert_allclose(r["measurement"][k + 5], 2.0 * r["F_net"][k + 5])


def test_speed_step_changes_the_rate():
    s = Scenario(duration_s=0.4, rotor_speed=SpeedStep(0.05, 0.2))
    r = simulate(ToyPlant(), None, s)
    w = r["rotor_speed"]
    assert math.isclose(w[0], 2 * math.pi * 20) and math.isclose(w[-1], 2 * math.pi * 21)


def test_controller_info_from_plant():
    info = controller_info(ToyPlant(), Scenario(offset_torque_nm=-0.5), 1000.0)
    assert info.offset_torque_nm == -0.5 and info.sample_rate_hz == 1000.0
    g = info.secondary_path(np.array([20.0]))
    assert g.shape == (1, 1, 1)


def test_result_metadata_is_json_and_open_loop_commands():
    import json

    s = Scenario(duration_s=0.05)
    cmd = np.full(100, 0.3)
    r = run_open_loop(ToyPlant(), s, cmd)
    np.testing.assert_allclose(r["torque"], 0.3)
    json.dumps(r.metadata)
    with pytest.raises(ValueError, match="shape"):
        run_open_loop(ToyPlant(), s, np.zeros(7))


def test_null_plant_runs():
    r = simulate(NullPlant(), ConstantController(0.0), Scenario(duration_s=0.05))
    assert r["F_net"].shape == (100,)


class EchoController(ConstantController):
    """Passes a non-finite measurement through: NaN/inf in -> NaN out."""

    def step(self, t, rotor_phase, rotor_speed, measurement):
        return np.array([0.0 if np.isfinite(measurement[0]) else np.nan])


def test_nan_from_the_plant_is_blamed_on_the_plant_not_the_controller():
    with pytest.raises(SimulationError, match="ToyPlant produced non-finite") as err:
        simulate(ToyPlant(blow_up_at=0.01), EchoController(0.0), Scenario(duration_s=0.2))
    assert not isinstance(err.value, CommandError)
    assert math.isclose(err.value.time, 0.0105)


def test_open_loop_continuation_equals_one_long_run():
    plant = ToyPlant(many=True)
    whole = run_open_loop(plant, Scenario(duration_s=0.2))
    first = run_open_loop(plant, Scenario(duration_s=0.1))
    second = run_open_loop(plant, Scenario(duration_s=0.1),
                           initial_state=np.array(first.metadata["final_state"]), t0=0.1)
    np.testing.assert_allclose(second.time, whole.time[200:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(second["F_net"], whole["F_net"][200:], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(second["rotor_phase"], whole["rotor_phase"][200:], rtol=1e-14)


def test_nonlinear_plant_failure_becomes_simulation_error_with_time_and_state():
    from plants import PlantDivergedError, ResonantEHA

    plant = ResonantEHA.proof_of_concept()
    plant.max_steps = 10  # starve the integrator: it must fail, and say where
    with pytest.raises(SimulationError, match=r"ResonantEHA.*ConstantController") as err:
        simulate(plant, ConstantController(6.0), Scenario(duration_s=0.2, amplitude_m=2e-3))
    assert isinstance(err.value.__cause__, PlantDivergedError)
    assert 0.0 < err.value.time < 0.2
    assert "omega_m" in err.value.signals and "theta_m" in str(err.value)

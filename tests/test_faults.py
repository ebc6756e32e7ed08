"""Faults with a start and an end, applied in one place; failed runs keep their samples;
limits and baseline from the plant; controllers ride through bad samples."""

import math

import numpy as np
import pytest

from acsr import Scenario, SimulationError, simulate
from acsr import metrics as M
from acsr.loop import (
    RIG_LIMITS,
    CommandError,
    controller_info,
    plant_limits,
    run_open_loop,
)
from acsr.protocols import ControllerInfo
from acsr.scenarios import FAULT_KINDS, Fault
from tests._toy import ConstantController, ToyPlant

FS = 2000.0


class Echo:
    """Records what it reads, commands a fixed value."""

    def __init__(self, value=0.5):
        self.value = value

    def reset(self, info):
        self.info, self.seen = info, []

    def step(self, t, phase, speed, m):
        self.seen.append((t, phase, speed, np.array(m)))
        return np.array([self.value])

    def diagnostics(self):
        return {}


def _run(fault, duration=0.1, ctl=None, plant=None):
    ctl = Echo() if ctl is None else ctl
    s = Scenario(duration_s=duration, faults=(fault,), noise=0.0)
    return simulate(plant or ToyPlant(), ctl, s), ctl


def test_every_kind_runs_and_is_confined_to_its_window():
    values = {"sensor_spikes": 50.0, "sensor_saturation": 1.0, "sensor_latency": 2e-3,
              "tach_phase_slip": 1.0, "tach_implausible_speed": 10.0, "actuator_bias": 0.5,
              "sensor_gain": 0.5, "sensor_bias": 3.0, "actuator_gain": 0.5}
    clean, _ = _run(Fault("sensor_gain", 0.0, 1.0), duration=0.1)
    for kind in FAULT_KINDS:
        r, ctl = _run(Fault(kind, 0.03, values.get(kind), None, 0.06))
        k0, k1 = int(0.03 * FS), int(0.06 * FS)
        # before the fault: identical to the clean run; the plant is never faulted itself
        np.testing.assert_array_equal(r["measurement"][: k0 - 2], clean["measurement"][: k0 - 2])
        if kind.startswith("sensor"):
            np.testing.assert_array_equal(r["F_net"], clean["F_net"])  # sensor only
            assert not np.array_equal(r["measurement"][k0:k1], clean["measurement"][k0:k1])
            # after the end (latency: a few samples later) the reading is true again
            np.testing.assert_allclose(r["measurement"][k1 + 10:], r["F_net"][k1 + 10:][:, None])
        elif kind.startswith("tach"):
            np.testing.assert_array_equal(r["F_net"], clean["F_net"])
            assert "tach_phase" in r and "tach_speed" in r
            assert not (np.array_equal(r["tach_phase"][k0:k1], r["rotor_phase"][k0:k1] - 0)
                        and np.array_equal(r["tach_speed"][k0:k1], r["rotor_speed"][k0:k1]))
            np.testing.assert_array_equal(r["tach_speed"][k1:], r["rotor_speed"][k1:])
        else:
            assert "applied_torque" in r
            np.testing.assert_array_equal(r["command"], 0.5)  # the controller's command
            if kind != "actuator_stuck":  # (stuck at the constant command: no change)
                assert not np.allclose(r["applied_torque"][k0:k1], 0.5)
            np.testing.assert_array_equal(r["applied_torque"][k1:], 0.5)


def test_fault_values_act_as_documented():
    k0, k1 = 60, 120
    r, _ = _run(Fault("sensor_dropout", 0.03, 7.0, None, 0.06))
    np.testing.assert_array_equal(r["measurement"][k0:k1 - 1], 7.0)
    r, _ = _run(Fault("sensor_saturation", 0.03, 1.0, None, 0.06))
    assert np.max(np.abs(r["measurement"][k0:k1 - 1])) <= 1.0
    r, _ = _run(Fault("sensor_stuck", 0.03, None, None, 0.06))
    held = r["measurement"][k0 - 1]  # the reading before the onset
    np.testing.assert_array_equal(r["measurement"][k0:k1 - 1, 0], held[0])
    r, _ = _run(Fault("sensor_latency", 0.0, 5e-3))  # 10 samples
    np.testing.assert_array_equal(r["measurement"][20:, 0], r["F_net"][10:-10])
    r, _ = _run(Fault("sensor_polarity", 0.0))
    np.testing.assert_array_equal(r["measurement"][:, 0], -r["F_net"])
    r, ctl = _run(Fault("tach_loss", 0.03, None, None, 0.06))
    seen = ctl.seen[k0:k1]
    assert all(s[2] == 0.0 for s in seen) and len({s[1] for s in seen}) == 1
    r, ctl = _run(Fault("tach_phase_slip", 0.03, 1.0, None, 0.06))
    d = (ctl.seen[k0][1] - (2 * math.pi * 20 * k0 / FS) % (2 * math.pi)) % (2 * math.pi)
    assert d == pytest.approx(1.0, abs=1e-9)
    r, _ = _run(Fault("actuator_stuck", 0.03, None, None, 0.06), ctl=Ramp())
    np.testing.assert_array_equal(r["applied_torque"][k0:k1, 0], r["applied_torque"][k0 - 1, 0])
    assert r["command"][k1 - 1, 0] > r["command"][k0, 0]  # while the command moved on
    r, _ = _run(Fault("actuator_free", 0.0, None, 0))
    np.testing.assert_array_equal(r["torque"], 0.0)  # the thesis's "runs free": no torque
    r, _ = _run(Fault("actuator_bias", 0.0, 0.25))
    np.testing.assert_allclose(r["torque"], 0.75)


class Ramp(Echo):
    def step(self, t, phase, speed, m):
        return np.array([-1.0 + t])


def test_open_loop_and_closed_loop_share_the_measurement_path():
    s = Scenario(duration_s=0.1, noise=5.0, seed=2,
                 faults=(Fault("sensor_spikes", 0.02, 100.0, None, 0.05),
                         Fault("sensor_stuck", 0.06, None, None, 0.07),
                         Fault("sensor_latency", 0.07, 1e-3, None, 0.08),
                         Fault("actuator_gain", 0.01, 0.5, None, 0.04)))
    a = run_open_loop(ToyPlant(), s, np.full(200, -1.0))
    b = simulate(ToyPlant(), ConstantController(-1.0), s)
    np.testing.assert_allclose(a["measurement"], b["measurement"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(a["applied_torque"], b["applied_torque"])


def test_a_failed_run_returns_or_carries_what_it_has():
    sc = Scenario(duration_s=0.2)
    with pytest.raises(SimulationError) as err:
        simulate(ToyPlant(blow_up_at=0.05), ConstantController(0.0), sc)
    r = err.value.result
    assert r.failed and r.metadata["error_time_s"] == pytest.approx(0.0505)
    assert r.time.size == 100 and np.all(np.isfinite(r["F_net"]))  # up to the bad sample
    assert r.time[-1] == pytest.approx(0.05)
    r2 = simulate(ToyPlant(blow_up_at=0.05), ConstantController(0.0), sc, on_error="return")
    assert r2.failed and r2.time.size == 100 and "non-finite" in r2.metadata["error"]
    # found at the sample where it appears, not at the next 256-sample check
    r3 = simulate(ToyPlant(blow_up_at=0.0123), ConstantController(0.0), sc, on_error="return")
    assert r3.time.size == int(round(0.0125 * FS))  # intervals before the first bad one
    # a bad command: CommandError with the partial result
    with pytest.raises(CommandError) as err:
        simulate(ToyPlant(), Late(), sc)
    assert err.value.result.time.size == 150 and err.value.result.failed
    # open loop: the same
    with pytest.raises(SimulationError) as err:
        run_open_loop(ToyPlant(blow_up_at=0.05), sc)
    assert err.value.result.time.size == 100


class Late(Echo):
    def step(self, t, phase, speed, m):
        return np.array([0.0 if t < 0.075 else 9.0])


def test_a_controller_exception_becomes_a_simulation_error_with_context():
    class Boom(Echo):
        def step(self, t, phase, speed, m):
            if t > 0.01:
                raise ZeroDivisionError("x")
            return np.array([0.0])

    with pytest.raises(SimulationError, match="Boom raised ZeroDivisionError") as err:
        simulate(ToyPlant(), Boom(), Scenario(duration_s=0.05))
    assert err.value.result.time.size == 21


class LimitedToy(ToyPlant):
    def controller_info_data(self):
        d = super().controller_info_data()
        d.update(torque_limit_nm=60.0, rms_torque_limit_nm=21.0,
                 baseline_stiffness_n_per_m=100e6, baseline_damping_n_s_per_m=1e5)
        return d


def test_limits_and_baseline_follow_the_plant():
    sc = Scenario(duration_s=0.05)
    info = controller_info(LimitedToy(), sc, FS)
    assert (info.torque_limit_nm, info.rms_torque_limit_nm) == (60.0, 21.0)
    assert controller_info(ToyPlant(), sc, FS).torque_limit_nm == RIG_LIMITS["torque_limit_nm"]
    assert plant_limits(ToyPlant())["source"]["torque_limit_nm"].startswith("Table 5.2")
    simulate(LimitedToy(), ConstantController(30.0), sc)  # within 60 N m: no CommandError
    with pytest.raises(ValueError, match="peak torque"):
        simulate(LimitedToy(), ConstantController(1.0), sc, torque_limit_nm=61.0)
    lowered = controller_info(LimitedToy(), sc, FS, torque_limit_nm=10.0, rms_torque_limit_nm=5.0)
    assert lowered.torque_limit_nm == 10.0
    # the metrics' baseline strut is the plant's: ratio scales with sqrt(k^2 + (c w)^2)
    sc2 = Scenario(duration_s=0.6, harmonics=())
    a = simulate(LimitedToy(), None, sc2)
    b = simulate(ToyPlant(), None, sc2)
    w = 2 * math.pi * 20.0
    expect = math.hypot(100e6, 1e5 * w) / math.hypot(14.6e6, 40e3 * w)
    ratio = M.rms_ratio_vs_baseline(b) / M.rms_ratio_vs_baseline(a)
    assert ratio == pytest.approx(expect, rel=1e-9)
    # an explicit strut wins
    assert M.rms_ratio_vs_baseline(a, strut_stiffness=14.6e6, strut_damping=40e3) == \
        pytest.approx(M.rms_ratio_vs_baseline(b), rel=1e-12)
    # and so is the study's (acsr.study.measure: every experiment's and sweep's metrics)
    from acsr import study

    for r in (a, b):
        m = study.measure(r, r, sc2, n_harmonics=5, last_revolutions=10)
        assert m["rms_ratio_vs_baseline"] == pytest.approx(
            M.rms_ratio_vs_baseline(r, n=5, last_revolutions=10), rel=1e-12)
        assert m["attenuation_vs_baseline_db_h1"] == pytest.approx(
            M.fundamental_vs_baseline_db(r, last_revolutions=10), rel=1e-9)


def test_eha_plant_publishes_its_motor_limits():
    from plants import ResonantEHA

    lim = plant_limits(ResonantEHA.proof_of_concept())
    assert lim["torque_limit_nm"] == 6.0 and lim["rms_torque_limit_nm"] == 2.1
    assert lim["baseline_stiffness_n_per_m"] == pytest.approx(14.6e6)
    assert lim["source"]["torque_limit_nm"] == "plant"


def test_linear_and_two_mass_plants_publish_their_strut_and_motor():
    from acsr.params import EHAParams
    from plants import LinearPlant, ResonantEHA, SingleDOF, TwoMassStrut

    heavy = EHAParams.from_rotorcraft_size("Heavy")
    k = heavy.strut_stiffness
    assert k == pytest.approx(100e6)  # Appendix A: 100 kN/mm
    for plant in (LinearPlant.from_params(heavy), TwoMassStrut(ResonantEHA(heavy))):
        lim = plant_limits(plant)
        assert lim["torque_limit_nm"] == heavy.motor.peak_torque
        assert lim["rms_torque_limit_nm"] == heavy.motor.continuous_torque
        assert lim["baseline_stiffness_n_per_m"] == k
        assert lim["baseline_damping_n_s_per_m"] == pytest.approx(40e3 * k / 14.6e6, rel=1e-12)
        assert set(lim["source"].values()) == {"plant"}
    # a lumped model alone has no motor ratings: its own strut, the rig's motor, said so
    for plant in (LinearPlant(SingleDOF.from_params(heavy.linear())),
                  TwoMassStrut(SingleDOF.from_params(heavy.linear()))):
        lim = plant_limits(plant)
        assert lim["baseline_stiffness_n_per_m"] == k
        assert lim["torque_limit_nm"] == RIG_LIMITS["torque_limit_nm"]
        assert lim["source"]["torque_limit_nm"].startswith("Table 5.2")
    # the rig's own linear model gives the rig's strut (eq 6.1's 14.6 kN/mm, 40 kN s/m)
    lim = plant_limits(LinearPlant(SingleDOF.table_6_1()))
    assert (lim["baseline_stiffness_n_per_m"], lim["baseline_damping_n_s_per_m"]) == \
        (14.6e6, 40e3)
    # the loop follows: a Heavy linear plant takes 8 N m, the rig's limit would refuse it
    sc = Scenario(duration_s=0.05, frequency_hz=18.0)
    simulate(LinearPlant.from_params(heavy), ConstantController(8.0), sc)
    with pytest.raises(SimulationError, match="torque limit"):
        simulate(LinearPlant(SingleDOF.from_params(heavy.linear())), ConstantController(8.0), sc)
    with pytest.raises(ValueError, match="continuous_torque"):
        LinearPlant(SingleDOF.table_6_1(), peak_torque=2.0, continuous_torque=3.0)
    with pytest.raises(ValueError, match="peak_torque.*N m"):
        LinearPlant(SingleDOF.table_6_1(), peak_torque=-1.0)


# ---------------------------------------------------------------- controllers
@pytest.fixture(scope="module")
def linear_plant():
    from plants import LinearPlant, SingleDOF

    return LinearPlant(SingleDOF.table_6_1())


def _att_db(res, passive, t0, t1):
    f = M.fundamental_per_revolution(res)
    fp = M.fundamental_per_revolution(passive)
    r0, r1 = int(t0 * 20), int(t1 * 20)
    return float(20 * np.log10(np.mean(fp[r0:r1]) / np.mean(f[r0:r1])))


@pytest.mark.slow
@pytest.mark.parametrize("name, fault", [
    ("FxLMS", Fault("sensor_nan", 1.0, None, None, 1.5)),
    ("HHC", Fault("tach_zero_speed", 1.0, None, None, 1.5)),
    ("HHC", Fault("actuator_dead", 1.0, None, None, 1.5))])
def test_adaptive_controllers_ride_through_and_recover(linear_plant, name, fault):
    import controllers as C

    sc = Scenario(duration_s=3.0, faults=(fault,))
    passive = simulate(linear_plant, None, Scenario(duration_s=3.0))
    ref = simulate(linear_plant, getattr(C, name)(), Scenario(duration_s=3.0))
    during = _att_db(res := simulate(linear_plant, getattr(C, name)(), sc), passive, 1.0, 1.5)
    assert not res.failed  # no crash, no raw FloatingPointError
    assert math.isfinite(during)
    lim = res.metadata["limits"]["torque_limit_nm"]
    assert np.all(np.isfinite(res["command"])) and np.max(np.abs(res["command"])) <= lim
    events = [e["event"] for e in res.metadata["events"]]
    assert "fault_start" in events and "fault_end" in events
    if fault.kind in ("sensor_nan", "tach_zero_speed"):
        assert "bad_samples_start" in events and "bad_samples_end" in events
        assert res.diagnostics["bad_samples"][-1] > 0
    # back within 3 dB of the no-fault attenuation by 20-30 revolutions after the end
    # (on the linear plant HHC reaches ~90 dB, a numerical floor: both capped at 40 dB)
    after = min(_att_db(res, passive, 1.5 + 20 / 20, 1.5 + 30 / 20), 40.0)
    assert after >= min(_att_db(ref, passive, 2.5, 3.0), 40.0) - 3.0


def test_zero_speed_reading_does_not_crash_any_controller(linear_plant):
    import controllers as C

    sc = Scenario(duration_s=0.6, faults=(Fault("tach_zero_speed", 0.3, None, None, 0.4),))
    for ctl in (C.FxLMS(), C.HHC(), C.QPAllocator()):
        r = simulate(linear_plant, ctl, sc)
        assert not r.failed and np.all(np.isfinite(r["command"]))


def test_qp_refuses_bad_solver_and_unreachable_margin(linear_plant):
    import controllers as C

    with pytest.raises(ValueError, match="solver"):
        C.QPAllocator(solver="NOPE")
    with pytest.raises(ValueError, match="shaft_margin_nm"):
        simulate(linear_plant, C.QPAllocator(shaft_margin_nm=5.0), Scenario(duration_s=0.05))


def test_scenario_with_faults_round_trips_through_a_toml_file(tmp_path):
    s = Scenario(faults=(Fault("actuator_free", 1.0, None, 2, 1.5),
                         Fault("tach_phase_slip", 0.2, math.pi / 2)))
    p = s.save_toml(tmp_path / "s.toml")
    assert Scenario.load_toml(p) == s
    (tmp_path / "bad.toml").write_text("[[faults]]\nkind = 'sensor_nan'\n")
    with pytest.raises(ValueError, match="bad.toml.*time_s"):
        Scenario.load_toml(tmp_path / "bad.toml")


def test_kalman_estimator_skips_a_non_finite_sample():
    from controllers import KalmanHarmonicEstimator

    est = KalmanHarmonicEstimator((1, 2))
    est.reset(ControllerInfo(2000.0, harmonics=(1, 2)))
    w = 2 * math.pi * 20.0
    for k in range(400):
        phi = w * k / FS
        y = math.nan if k == 200 else 3.0 * math.cos(phi)
        x = est.step(np.array([y]), phi % (2 * math.pi))
    assert est.n_skipped == 1 and np.all(np.isfinite(x))
    assert abs(est.phasors()[0, 0]) == pytest.approx(3.0, rel=0.05)


# ------------------------------------------- recovery after a path-changing fault (EHA)
def _per_rev_db(res, passive):
    f = M.fundamental_per_revolution(res)
    fp = M.fundamental_per_revolution(passive)
    n = min(len(f), len(fp))
    return np.minimum(20 * np.log10(np.mean(fp[2:n]) / np.maximum(f[:n], 1e-30)), 40.0)


@pytest.fixture(scope="module")
def eha_reference():
    """The proof-of-concept EHA at 20 Hz and its passive run (3.5 s)."""
    from plants import default_plant

    plant = default_plant(20.0)
    return plant, run_open_loop(plant, Scenario(duration_s=3.5))


@pytest.mark.slow
# (FxLMS with a 0.5 s sensor-polarity fault no longer trips the watchdog since the
# shaft-rule offset: the strut falls to -2.8 dB, within the watchdog's ratio, and the
# law recovers unaided 16 revolutions after the end; the actuator's polarity trips it)
@pytest.mark.parametrize("name, kind", [("FxLMS", "actuator_polarity"),
                                        ("HHC", "actuator_dead"),
                                        ("QPAllocator", "actuator_polarity")])
def test_after_a_path_changing_fault_ends_the_kept_path_is_rechecked(eha_reference, name,
                                                                      kind):
    # the watchdog trips during the fault; the supervisor re-engages on the path it kept
    # before the fault, warm-started from the command it had then; once the fault has
    # ended that re-check holds and the strut is back within 3 dB of the no-fault run
    # (both capped at 40 dB) within 30 revolutions of the fault's end (issue 15)
    import controllers as C

    plant, passive = eha_reference
    sc = Scenario(duration_s=3.5, faults=(Fault(kind, 1.0, None, None, 1.5),))
    ref = _per_rev_db(simulate(plant, getattr(C, name)(), Scenario(duration_s=3.5)), passive)
    res = simulate(plant, getattr(C, name)(), sc)
    a = _per_rev_db(res, passive)
    ev = [e for e in res.metadata["events"] if e.get("source") != "scenario"]
    names = [e["event"] for e in ev]
    assert "fallback" in names and "good_state_kept" in names
    last = [e for e in ev if e["event"] == "secondary_path_rechecked"]
    assert last and 1.5 <= last[-1]["t"] <= 1.5 + 30 / 20
    r_end = int(1.5 * 20)
    n = min(a.size, ref.size)
    assert n - (r_end + 30) >= 8  # the revolutions judged below
    # from 30 revolutions after the end on, every revolution within 3 dB of no-fault
    assert np.all(a[r_end + 30:n] >= ref[r_end + 30:n] - 3.0), (a[r_end:], ref[r_end:])
    assert not res.failed and np.max(np.abs(res["command"])) <= \
        res.metadata["limits"]["torque_limit_nm"]

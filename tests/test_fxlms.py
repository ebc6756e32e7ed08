"""FxLMS on the quasi-static harmonic plant and on the linear proof-of-concept plant."""

import numpy as np
import pytest

from acsr.loop import simulate
from acsr.scenarios import Scenario
from controllers import FxLMS, SecondaryPath
from controllers._harmonic import simulate_quasi_static
from plants.linear import SingleDOF
from plants.linear_plant import LinearPlant

# secondary path of the proof-of-concept single-DOF model (Table 6.1) at 20..100 Hz,
# F_net/T [N/(N m)], rounded; and a disturbance like its passive response [N]
T5 = np.array([3000 - 300j, 1800 - 17000j, -1800 - 300j, -800 - 70j, -450 - 30j])
D5 = np.array([1500 + 200j, 2600j, 500.0, 280.0, 130.0])


def _db(res, i):
    return 10 * np.log10(res[i] / res[0])


@pytest.mark.parametrize("error", ["kalman", "raw"])
def test_converges_to_60_db_noise_free_exact_path(error):
    c = FxLMS(error=error)
    out = simulate_quasi_static(c, T5, D5, revolutions=45)
    assert _db(out["residual"], -1) < -60.0
    assert not c.fallback


@pytest.mark.parametrize("phase, converges", [(80.0, True), (-80.0, True),
                                              (100.0, False), (-100.0, False)])
def test_90_degree_boundary(phase, converges):
    # one harmonic, the classical (raw) FxLMS: averaged theory converges iff |error| < 90
    c = FxLMS(error="raw", offset="fixed", secondary_path=SecondaryPath(phase_offset_deg=phase))
    out = simulate_quasi_static(c, T5[:1], D5[:1], revolutions=60)
    cond = c.convergence_condition(c.T_hat / (np.exp(1j * np.radians(phase))))
    assert (cond[0] > 0) == converges
    if converges:
        assert _db(out["residual"], -1) < -15.0  # theory: 0.38 dB/rev at 80 deg
        assert not c.fallback
    else:
        assert c.fallback and "divergence" in c.fallback_reason
        # safe fallback: offset only
        assert np.allclose(out["command"][-50:], -1.0)


def test_torque_limits_never_exceeded_no_nan():
    # a disturbance needing ~3 N m per harmonic: far beyond the 6 N m peak / 2.1 N m RMS
    c = FxLMS(step_size=0.5)
    out = simulate_quasi_static(c, T5, 10 * D5 * np.abs(T5) / np.abs(D5) * 0.3, revolutions=30)
    cmd = out["command"]
    assert np.all(np.isfinite(cmd))
    assert np.max(np.abs(cmd)) <= 6.0 + 1e-9
    per_rev = 100
    rms = np.sqrt(np.mean(cmd[-per_rev:] ** 2))
    assert rms <= 2.1 + 1e-6
    assert c.limit_active


def test_step_size_bound_and_condition_exact():
    c = FxLMS()
    simulate_quasi_static(c, T5, D5, revolutions=3)
    assert np.all(c.convergence_condition(c.T_hat) > 0)
    # exact path: bound = 2 N (samples per revolution, 100 here)
    np.testing.assert_allclose(c.step_size_bound(c.T_hat), 200.0, rtol=1e-9)


def test_bad_arguments():
    with pytest.raises(ValueError, match="step_size"):
        FxLMS(step_size=0.0)
    with pytest.raises(ValueError, match="error"):
        FxLMS(error="nope")
    with pytest.raises(ValueError, match="identification"):
        FxLMS(secondary_path=SecondaryPath(identify="rls"))


def test_on_linear_plant_default_constructor():
    plant = LinearPlant(SingleDOF.table_6_1())
    sc = Scenario(duration_s=2.0)
    passive = simulate(plant, None, sc).harmonics("F_net")
    res = simulate(plant, FxLMS(), sc)
    h = res.harmonics("F_net")
    att = 20 * np.log10(passive.amplitude / h.amplitude)
    # exact linear plant and its own model: deep attenuation of orders 1..5 in 40 rev
    assert np.all(att > 40.0), att
    assert np.max(np.abs(res["command"])) <= 6.0

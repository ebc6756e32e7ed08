"""SecondaryPath: model at the current speed, arrays, deliberate error, identification."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from acsr.protocols import ControllerInfo
from controllers import SecondaryPath

T_TRUE = np.array([3000 - 300j, 1800 - 17000j, -1800 - 300j])


def _info(**kw):
    base = dict(sample_rate_hz=2000.0, harmonics=(1, 2, 3), nominal_frequency_hz=20.0, seed=3)
    base.update(kw)
    return ControllerInfo(**base)


def _model(f):
    return (1.0 / (1.0 + 1j * np.asarray(f) / 30.0)).reshape(-1, 1, 1)


def test_model_evaluated_at_current_speed_or_nominal():
    sp = SecondaryPath(_model)
    sp.reset(_info())
    w = 2 * math.pi * 18.0
    assert_allclose(sp.matrix(w)[:, 0, 0], _model(np.array([18.0, 36.0, 54.0]))[:, 0, 0])
    fixed = SecondaryPath(_model, track_speed=False)
    fixed.reset(_info())
    assert_allclose(fixed.matrix(w)[:, 0, 0], _model(np.array([20.0, 40.0, 60.0]))[:, 0, 0])


def test_model_from_info_and_array():
    sp = SecondaryPath()
    sp.reset(_info(secondary_path=_model))
    assert_allclose(sp.matrix(None)[0, 0, 0], _model([20.0])[0, 0, 0])
    arr = SecondaryPath(T_TRUE)
    arr.reset(_info())
    assert arr.matrix(None).shape == (3, 1, 1)
    with pytest.raises(ValueError, match="shape"):
        SecondaryPath(T_TRUE[:2]).reset(_info())


def test_phase_error_of_deliberately_rotated_path():
    sp = SecondaryPath(T_TRUE, phase_offset_deg=37.0, gain_factor=0.5)
    sp.reset(_info())
    assert_allclose(sp.phase_error_deg(T_TRUE), 37.0, atol=1e-9)
    assert_allclose(np.abs(sp.matrix(None)[:, 0, 0]), 0.5 * np.abs(T_TRUE))


@pytest.mark.parametrize("method", ["rls", "kalman"])
def test_identification_recovers_T_and_d(method, rng):
    d = np.array([1500 + 200j, 2600j, 500.0])
    sp = SecondaryPath(identify=method, probe_nm=0.05)
    sp.reset(_info())
    assert not sp.ready
    for _ in range(40):
        u = sp.probe() + 0.2 * rng.normal(size=(3, 1))
        z = d[:, None] + T_TRUE[:, None] * u + rng.normal(0, 1.0, (3, 1))  # 1 N noise
        sp.observe(u, z)
    assert sp.ready
    # probe 0.05 N m gives |T u| ~ 150..850 N against 1 N noise: within 2 %
    assert_allclose(sp.matrix(None)[:, 0, 0], T_TRUE, rtol=0.02)
    assert_allclose(sp.disturbance()[:, 0], d, rtol=0.02, atol=10.0)
    assert np.all(np.abs(sp.phase_error_deg(T_TRUE)) < 1.5)


def test_needs_a_source():
    with pytest.raises(ValueError, match="no model"):
        SecondaryPath().reset(_info())
    with pytest.raises(ValueError, match="identify"):
        SecondaryPath(identify="lms")
    with pytest.raises(ValueError, match="probe_nm"):
        SecondaryPath(probe_nm=-1.0)

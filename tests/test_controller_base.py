"""controllers._base: harmonic references, torque limits, divergence watchdog, Passive."""

import math

import numpy as np
import pytest

from acsr import Scenario, simulate
from acsr.protocols import ControllerInfo
from controllers import Passive
from controllers._base import (DivergenceWatchdog, HarmonicReference, TorqueLimiter,
                               clip_torque, sinusoid)
from tests._toy import ToyPlant


def test_harmonic_reference_layout_and_values():
    ref = HarmonicReference((1, 2, 5))
    r = ref.evaluate(0.3)
    np.testing.assert_allclose(r, [math.sin(0.3), math.sin(0.6), math.sin(1.5),
                                   math.cos(0.3), math.cos(0.6), math.cos(1.5)], rtol=1e-15)
    np.testing.assert_allclose(ref.complex(0.3), np.exp(1j * np.array([0.3, 0.6, 1.5])))
    with pytest.raises(ValueError, match="harmonics"):
        HarmonicReference((0, 1))
    assert math.isclose(sinusoid(0.5, 0.64, -2.0), 0.64 * math.sin(0.5 - 2.0))


def test_clip_torque():
    c, clipped = clip_torque(np.array([-7.0, 2.0]), 6.0)
    np.testing.assert_array_equal(c, [-6.0, 2.0])
    assert clipped
    c, clipped = clip_torque(np.array([1.0]), 6.0)
    assert not clipped


def test_torque_limiter_rms_and_slew():
    fs = 1000.0
    lim = TorqueLimiter(6.0, fs, rms_nm=1.0, offset_nm=0.0, rms_window_s=0.1)
    t = np.arange(2000) / fs
    out = np.array([lim(np.array([3.0 * math.sin(2 * math.pi * 20 * tt)]))[0] for tt in t])
    # the running mean square settles at the limit: RMS of the last 0.5 s close to 1 N m
    assert 0.85 < math.sqrt(np.mean(out[-500:] ** 2)) < 1.1
    slew = TorqueLimiter(6.0, fs, slew_nm_per_s=100.0)
    slew(np.array([0.0]))
    assert math.isclose(slew(np.array([5.0]))[0], 0.1)  # 100 N m/s x 1 ms
    assert slew.active


def test_watchdog_trips_on_growth_and_nan():
    w = DivergenceWatchdog(1000.0, growth=100.0, reference_s=0.1, window_s=0.05)
    for k in range(200):
        assert not w.update(1.0, t=k / 1000)
    tripped = False
    for k in range(200, 400):
        tripped = w.update(20.0, t=k / 1000)  # 400x the reference mean square
        if tripped:
            break
    assert tripped and "initial level" in w.reason
    w.reset()
    assert w.update(float("nan"), t=0.0) and "non-finite" in w.reason
    w.reset()
    assert w.update(1.0, parameters=np.array([1e7]), t=0.0) and "norm" in w.reason


def test_passive_is_the_offset_torque():
    c = Passive()
    c.reset(ControllerInfo(sample_rate_hz=2000.0, offset_torque_nm=-0.7))
    np.testing.assert_array_equal(c.step(0.0, 0.0, 125.0, np.zeros(1)), [-0.7])
    r = simulate(ToyPlant(), Passive(), Scenario(duration_s=0.05, offset_torque_nm=-0.7))
    np.testing.assert_array_equal(r["command"], -0.7)
    with pytest.raises(ValueError, match="ControllerInfo"):
        c.reset({"sample_rate_hz": 2000.0})

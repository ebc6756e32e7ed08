"""KalmanHarmonicEstimator: accuracy on a known multi-harmonic signal, filterpy equivalence,
tracking, phase convention, bad input."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from controllers import KalmanHarmonicEstimator

FS, F0 = 2000.0, 20.0


def _signal(n, amps, phases, mean, noise, rng):
    t = np.arange(n) / FS
    phi = 2 * np.pi * F0 * t
    y = np.full(n, mean, dtype=float)
    for k, (a, p) in enumerate(zip(amps, phases), start=1):
        y += a * np.cos(k * phi + p)
    return phi, y + rng.normal(0.0, noise, n)


def test_accuracy_multi_harmonic_with_noise(rng):
    # known signal: mean 2, amplitudes 1, .5, .3, .2, .1, phases spread, noise std 0.1
    amps = np.array([1.0, 0.5, 0.3, 0.2, 0.1])
    phases = np.array([0.3, -1.2, 2.0, -2.5, 0.9])
    phi, y = _signal(int(30 * FS / F0), amps, phases, 2.0, 0.1, rng)
    est = KalmanHarmonicEstimator(measurement_std=0.1)
    est.configure(FS, F0)
    errs = []
    for i in range(len(y)):
        est.step(y[i], phi[i])
        if i > len(y) // 2:
            errs.append(est.amplitude()[:, 0] - amps)
    errs = np.array(errs)
    # steady-state std of a coefficient ~ sigma * (2 q/r)^(1/4) = 0.1 * 0.14 (class doc);
    # the estimate must be within 0.05 (3.5 sigma) of the truth and unbiased within 0.01
    assert np.max(np.abs(errs)) < 0.05
    assert np.all(np.abs(errs.mean(axis=0)) < 0.01)
    assert_allclose(est.mean()[0], 2.0, atol=0.05)
    dphi = np.angle(np.exp(1j * (est.phase()[:, 0] - phases)))
    assert np.all(np.abs(dphi) < 0.05 / amps * 2)  # phase error ~ amplitude error / A
    # reported std is the right order (empirical spread within x3 of it)
    spread = errs.std(axis=0)
    rep = est.amplitude_std()[:, 0]
    assert np.all(spread < 3 * rep) and np.all(spread > rep / 3)


def test_fast_update_equals_filterpy(rng):
    a = KalmanHarmonicEstimator(harmonics=(1, 2, 3), q_over_r=1e-3, n_channels=2)
    b = KalmanHarmonicEstimator(harmonics=(1, 2, 3), q_over_r=1e-3, n_channels=2,
                                use_filterpy_update=True)
    for i in range(300):
        phi = 0.07 * i
        y = rng.normal(size=2) + np.array([np.cos(phi), 2 * np.sin(2 * phi)])
        a.step(y, phi)
        b.step(y, phi)
    assert_allclose(a.x, b.x, rtol=1e-9, atol=1e-12)
    assert_allclose(a.P, b.P, rtol=1e-7, atol=1e-12)
    assert_allclose(a.x_post, a.x)


def test_compiled_step_equals_filterpy_single_channel_and_inspection(rng):
    # the compiled predict/update works in place on filterpy's own x and P: x_prior,
    # x_post and P as filterpy names them agree with filterpy's own predict/update
    # (filterpy uses the Joseph form: rounding differs, ~1e-12 here; it grows to ~1e-10
    # when the prior is 1e6 x r and the ratio small, equally for the numpy update)
    a = KalmanHarmonicEstimator(q_over_r=1e-3, measurement_std=0.5)
    b = KalmanHarmonicEstimator(q_over_r=1e-3, measurement_std=0.5, use_filterpy_update=True)
    for i in range(500):  # crosses several 64-step symmetrisations
        phi = 2 * np.pi * F0 * i / FS
        y = 2.0 + np.cos(phi + 0.3) + 0.4 * np.sin(3 * phi) + rng.normal(0.0, 0.5)
        xa = a.step(np.array([y]), phi)
        b.step(np.array([y]), phi)
    assert xa is a.kf.x and a.kf.x_post is a.kf.x  # filterpy owns the state
    assert_allclose(a.x_prior, b.x_prior, rtol=1e-9, atol=1e-11)
    assert_allclose(a.x_post, b.x_post, rtol=1e-9, atol=1e-11)
    assert_allclose(a.P, b.P, rtol=1e-9, atol=1e-14)
    assert_allclose(a.P, a.P.T, rtol=0, atol=1e-12 * np.abs(a.P).max())
    assert_allclose(a.row(0.4), b.row(0.4), rtol=0, atol=1e-15)
    # scalar measurements and a separate predict()/update() give the same filter
    c = KalmanHarmonicEstimator(q_over_r=1e-3, measurement_std=0.5)
    d = KalmanHarmonicEstimator(q_over_r=1e-3, measurement_std=0.5)
    for i in range(500):
        phi = 0.07 * i
        c.step(float(np.cos(phi)), phi)
        d.predict()
        d.update(np.cos(phi), phi)
    assert_allclose(c.x, d.x, rtol=1e-11, atol=1e-13)
    assert_allclose(c.P, d.P, rtol=1e-11, atol=1e-16)


def test_state_replaced_in_filterpy_is_used(rng):
    # filterpy owns x and P: arrays set there (a column state, a new P) are taken up
    a = KalmanHarmonicEstimator(harmonics=(1, 2), q_over_r=1e-3)
    b = KalmanHarmonicEstimator(harmonics=(1, 2), q_over_r=1e-3)
    a.kf.x = np.full((5, 1), 0.5)
    a.kf.P = np.asfortranarray(np.eye(5) * 4.0)
    b.kf.x = np.full(5, 0.5)
    b.kf.P = np.eye(5) * 4.0
    for i in range(50):
        y = rng.normal()
        a.step(y, 0.1 * i)
        b.step(y, 0.1 * i)
    assert a.kf.x.shape == (5,)
    assert_allclose(a.x, b.x, rtol=1e-13, atol=1e-15)
    assert_allclose(a.P, b.P, rtol=1e-13, atol=1e-15)


def test_tracks_amplitude_step_within_revolutions():
    est = KalmanHarmonicEstimator(harmonics=(1,))
    est.configure(FS, F0)
    n_rev = int(FS / F0)
    for i in range(20 * n_rev):
        phi = 2 * np.pi * F0 * i / FS
        amp = 1.0 if i < 10 * n_rev else 2.0
        est.step(amp * np.cos(phi), phi)
        if i == 10 * n_rev + 3 * n_rev:  # three time constants after the step
            assert est.amplitude()[0, 0] > 1.9
    assert_allclose(est.amplitude()[0, 0], 2.0, rtol=1e-3)
    assert est.time_constant_samples == pytest.approx(n_rev)


def test_phase_convention_cosine():
    est = KalmanHarmonicEstimator(harmonics=(2,), include_mean=False, q_over_r=1e-3)
    for i in range(4000):
        phi = 0.05 * i
        est.step(3.0 * math.cos(2 * phi + 0.7), phi)
    assert_allclose(est.amplitude()[0, 0], 3.0, rtol=1e-6)
    assert_allclose(est.phase()[0, 0], 0.7, atol=1e-6)
    assert_allclose(est.phasors()[0, 0], 3.0 * np.exp(0.7j), rtol=1e-6)


@pytest.mark.parametrize("kwargs, field", [
    ({"harmonics": (0, 1)}, "harmonics"),
    ({"q_over_r": -1.0}, "q_over_r"),
    ({"measurement_std": 0.0}, "measurement_std"),
    ({"n_channels": 0}, "n_channels"),
])
def test_bad_input(kwargs, field):
    with pytest.raises(ValueError, match=field):
        KalmanHarmonicEstimator(**kwargs)

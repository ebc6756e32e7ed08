"""acsr.results: whole-revolution harmonic analysis, save/load without pickle, plot."""

import math

import numpy as np
import pytest

from acsr.results import Result, harmonic_analysis
from acsr.scenarios import Scenario, SpeedRamp


def _synthetic(phase, amps, phis, mean=0.0):
    return mean + sum(a * np.sin((h + 1) * phase + p) for h, (a, p) in enumerate(zip(amps, phis)))


def test_exact_dft_with_integer_samples_per_revolution():
    fs, f = 2000.0, 20.0  # 100 samples per revolution
    t = np.arange(1, 2001) / fs
    phase = 2 * math.pi * f * t
    amps, phis = [3.0, 0.5, 0.2, 0.1, 0.05], [-2.0, 0.3, 1.0, -0.7, 3.0]
    h, mean = harmonic_analysis(_synthetic(phase, amps, phis, 7.0), phase, 5, 10)
    np.testing.assert_allclose(h.amplitude, amps, rtol=1e-12)
    np.testing.assert_allclose(h.phase, phis, atol=1e-12)
    assert math.isclose(mean, 7.0, rel_tol=1e-12)


def test_cosine_phasor_is_the_controllers_convention():
    # y = mean + sum Re{c_h e^{i h phi}} rebuilds the signal (controllers._harmonic), and
    # the Kalman estimator's phasors agree with it
    from controllers.kalman import KalmanHarmonicEstimator

    fs, f = 2000.0, 20.0
    phase = 2 * math.pi * f * np.arange(1, 2001) / fs
    amps, phis = [3.0, 0.5, 0.2], [-2.0, 0.3, 1.0]
    y = _synthetic(phase, amps, phis, 1.5)
    h, mean = harmonic_analysis(y, phase, 3, 10)
    c = h.cosine_phasor
    rebuilt = mean + sum((c[k] * np.exp(1j * (k + 1) * phase)).real for k in range(3))
    np.testing.assert_allclose(rebuilt, y, atol=1e-10)
    est = KalmanHarmonicEstimator((1, 2, 3))
    for yi, pi in zip(y, phase):
        x = est.step(np.array([yi]), pi % (2 * math.pi))
    np.testing.assert_allclose(est.phasors(x)[:, 0], c, atol=1e-3 * amps[0])


def test_non_integer_samples_per_revolution():
    fs, f = 2000.0, 23.0  # 86.96 samples per revolution: window within half a sample
    t = np.arange(1, 4001) / fs
    phase = 2 * math.pi * f * t
    h, _ = harmonic_analysis(_synthetic(phase, [1.0, 0.1], [0.5, -1.0]), phase, 2, 20)
    np.testing.assert_allclose(h.amplitude, [1.0, 0.1], atol=2e-3)
    np.testing.assert_allclose(h.phase, [0.5, -1.0], atol=2e-2)


def test_speed_ramp_uses_the_recorded_phase():
    s = Scenario(rotor_speed=SpeedRamp(-0.1, 0.0, 1.0), duration_s=2.0)
    t = np.arange(1, 4001) / 2000.0
    phase = s.phase(t)
    y = _synthetic(phase, [2.0, 0.0, 0.4], [1.0, 0.0, -0.5])
    h, _ = harmonic_analysis(y, phase, 3, 10)
    np.testing.assert_allclose(h.amplitude, [2.0, 0.0, 0.4], atol=2e-3)
    np.testing.assert_allclose(h.phase[[0, 2]], [1.0, -0.5], atol=1e-2)


def test_too_few_revolutions_is_an_error():
    phase = np.linspace(0, 4 * math.pi, 100)
    with pytest.raises(ValueError, match="revolutions"):
        harmonic_analysis(np.sin(phase), phase, 1, 3)


def _result():
    t = np.arange(1, 1001) / 2000.0
    phase = 2 * math.pi * 20.0 * t
    return Result(t, {"F_net": 5 * np.sin(phase + 0.2), "command": np.c_[np.cos(phase)],
                      "rotor_phase": phase},
                  {"scenario": Scenario().to_dict(), "sample_rate_hz": 2000.0,
                   "controller": {"name": "Test"}},
                  np.array([0.0, 0.1]), {"mu": np.array([1.0, 2.0])})


def test_indexing_and_harmonics():
    r = _result()
    assert r["F_net"].shape == (1000,)
    assert r["command"].shape == (1000, 1)
    h = r.harmonics("F_net", n=2, last_revolutions=5)
    np.testing.assert_allclose(h.amplitude, [5.0, 0.0], atol=1e-12)
    assert math.isclose(h.phase[0], 0.2, abs_tol=1e-12)
    with pytest.raises(KeyError, match="F_net"):
        r["nope"]
    with pytest.raises(ValueError, match="shape"):
        Result(np.zeros(3), {"a": np.zeros(4)})


def test_save_load_roundtrip_without_pickle(tmp_path):
    r = _result()
    path = r.save(tmp_path / "run")
    assert path.suffix == ".npz"
    with np.load(path, allow_pickle=False) as data:  # would fail on object arrays
        assert "metadata_json" in data.files
    back = Result.load(path)
    np.testing.assert_array_equal(back.time, r.time)
    for k in r.names:
        np.testing.assert_array_equal(back[k], r[k])
    np.testing.assert_array_equal(back.diagnostics["mu"], [1.0, 2.0])
    assert back.metadata == r.metadata


def test_plot_returns_a_figure():
    import matplotlib

    fig = _result().plot()
    assert isinstance(fig, matplotlib.figure.Figure)
    assert len(fig.axes) == 2
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_matches_numpy_fft_on_periodic_data(rng):
    # 100 samples per revolution, last 10 revolutions = 1000 samples: order h is FFT bin 10 h.
    # Any signal periodic over the window and below the sampling Nyquist (here random
    # coefficients at every bin up to 490, i.e. orders up to 49 and the inter-harmonics of
    # the 10-revolution period): the trapezoidal rule over whole periods is the DFT.
    fs, f = 2000.0, 20.0
    t = np.arange(1, 3001) / fs
    phase = 2 * math.pi * f * t
    bins = np.arange(1, 491)
    a, b = rng.standard_normal((2, bins.size))
    y = 0.3 + (a * np.cos(np.outer(phase, bins) / 10) + b * np.sin(np.outer(phase, bins) / 10)
               ).sum(axis=1) / 20
    h, mean = harmonic_analysis(y, phase, 5, 10)
    seg = y[-1000:]
    spec = np.fft.rfft(seg) * 2 / seg.size  # cos/sin coefficients relative to sample 0
    # phase of the window's first sample, to refer the FFT to phi (sine convention)
    z = spec[[10, 20, 30, 40, 50]] * np.exp(-1j * np.arange(1, 6) * phase[-1000])
    np.testing.assert_allclose(h.amplitude, np.abs(z), rtol=1e-10)
    np.testing.assert_allclose(np.exp(1j * h.phase), np.exp(1j * (np.angle(z) + math.pi / 2)),
                               atol=1e-9)
    assert math.isclose(mean, seg.mean(), rel_tol=1e-10)


def _phase_fourier_reference(y, phase, edges, n):
    """phase_fourier as written before its time-last layout (time-first arrays,
    ``np.exp(-1j * np.outer(...))``, ``np.insert``): the bits it must keep."""
    y2 = np.asarray(y, float).reshape(len(phase), -1)
    pos = np.searchsorted(phase, edges)
    ye = np.stack([np.interp(edges, phase, y2[:, j]) for j in range(y2.shape[1])], axis=1)
    ph = np.insert(phase, pos, edges)
    yy = np.insert(y2, pos, ye, axis=0)
    loc = pos + np.arange(edges.size)
    e = np.exp(-1j * np.outer(ph, np.arange(0, n + 1)))
    dph = np.diff(ph)
    trap_e = e[1:] + e[:-1]
    trap_e *= 0.5
    trap_e *= dph[:, None]
    g = e[:, :, None] * yy[:, None, :]
    trap_g = g[1:] + g[:-1]
    trap_g *= 0.5
    trap_g *= dph[:, None, None]
    cum_e = np.concatenate([np.zeros((1,) + trap_e.shape[1:], complex),
                            np.cumsum(trap_e, axis=0)])
    cum_g = np.concatenate([np.zeros((1,) + trap_g.shape[1:], complex),
                            np.cumsum(trap_g, axis=0)])
    ie = cum_e[loc[1:]] - cum_e[loc[:-1]]
    ig = cum_g[loc[1:]] - cum_g[loc[:-1]]
    span = np.diff(edges)
    mean = ig[:, 0, :].real / span[:, None]
    c = (ig[:, 1:, :] - mean[:, None, :] * ie[:, 1:, None]) / (span[:, None, None] / 2.0)
    return (c[:, :, 0], mean[:, 0]) if np.ndim(y) == 1 else (c, mean)


@pytest.mark.parametrize("case", range(12))
def test_phase_fourier_keeps_the_bits_of_the_time_first_sums(case):
    # per-revolution edges and two-edge windows, edges on samples and repeated, phases
    # crossing zero, one and several columns, a zero column: the same bits as the plain
    # formula (every element's operations are unchanged; only the array layout and the
    # exp's set-up differ)
    from acsr.results import phase_fourier

    rng = np.random.default_rng(100 + case)
    m = int(rng.integers(50, 3000))
    start = -1.0 if case % 3 == 0 else 0.0
    phase = np.unique(np.sort(rng.uniform(start, 300.0, m))) if case % 2 else \
        start + np.arange(m) * (2 * math.pi / 100)
    k = 1 + case % 4
    y = rng.standard_normal((phase.size, k)) * 10.0 ** (case % 5 - 2)
    if case % 4 == 3:
        y[:, 0] = 0.0
    if case % 2:
        a, b = np.sort(rng.uniform(phase[0], phase[-1], 2))
        edges = np.array([a, b])
    else:
        n_rev = int(math.floor((phase[-1] - phase[0]) / (2 * math.pi)))
        edges = phase[0] + 2 * math.pi * np.arange(n_rev + 1)
    if case % 4 == 1:  # edges on samples, one repeated (a zero-width segment: NaN)
        edges = np.sort(np.concatenate([edges, phase[[10, 10, 20]]]))
    n = 1 + case % 6
    yy = y[:, 0] if case % 5 == 0 else y
    with np.errstate(divide="ignore", invalid="ignore"):
        c, mean = phase_fourier(yy, phase, edges, n)
        c0, mean0 = _phase_fourier_reference(yy, phase, edges, n)
    assert c.shape == c0.shape and np.shape(mean) == np.shape(mean0)
    assert np.array_equal(c.view(np.uint64), np.ascontiguousarray(c0).view(np.uint64))
    assert np.array_equal(np.asarray(mean).view(np.uint64),
                          np.ascontiguousarray(mean0).view(np.uint64))

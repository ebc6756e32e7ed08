"""acsr.metrics: eq 6.1 baseline, RMS, attenuation, reversals, convergence."""

import math

import numpy as np
import pytest

from acsr import metrics
from acsr.results import Result
from acsr.scenarios import Scenario


def _result(y, f=20.0, fs=2000.0, **extra):
    t = np.arange(1, len(y) + 1) / fs
    return Result(t, {"F_net": y, "rotor_phase": 2 * math.pi * f * t, **extra})


def test_baseline_strut_eq_6_1_against_plants_linear():
    # eq 6.1: k_Bl = sqrt(k^2 + (c_St w)^2), c_St = 40 kN s/m, k = 14.6 kN/mm (Table 6.1)
    # by hand at 20 Hz: sqrt(14.6^2 + (0.04 * 125.66)^2) kN/mm = 15.44 kN/mm
    s = Scenario(harmonics=())
    f = metrics.baseline_strut_harmonics(s, n=3)
    assert math.isclose(f[0] / 0.18e-3, 15.44e6, rel_tol=1e-3)
    assert f[1] == 0.0 and f[2] == 0.0
    from plants import baseline_strut_force

    tf = baseline_strut_force(14.6e6, 40e3)
    assert math.isclose(f[0], abs(tf(2j * math.pi * 20.0)) * 0.18e-3, rel_tol=1e-9)
    # with the default input harmonics the 3rd order is 3 % of the input at 60 Hz
    f3 = metrics.baseline_strut_harmonics(Scenario(), n=5)[2]
    assert math.isclose(f3, math.hypot(14.6e6, 40e3 * 2 * math.pi * 60) * 0.03 * 0.18e-3,
                        rel_tol=1e-12)
    assert math.isclose(metrics.baseline_strut_rms(s), f[0] / math.sqrt(2), rel_tol=1e-12)


def test_static_force_does_not_leak_at_non_integer_samples_per_revolution():
    # 17 Hz at 2 kHz: 117.6 samples per revolution, so revolutions do not start on samples.
    # A 2.3 kN static force (the -1 N m offset's A/D T) with a 0.1 N fundamental and a 50 N
    # 2nd harmonic: the per-revolution fundamental and the 10-revolution harmonics must see
    # 0.1 N (a phase-increment-weighted sum without the mean removed read 20-40 N here).
    f, fs = 17.0, 2000.0
    t = np.arange(1, 4001) / fs
    ph = 2 * math.pi * f * t
    y = 2300.0 + 0.1 * np.sin(ph + 0.3) + 50.0 * np.sin(2 * ph - 1.0)
    r = _result(y, f=f, fs=fs)
    per_rev = metrics.fundamental_per_revolution(r)
    assert per_rev.size == 33
    np.testing.assert_allclose(per_rev, 0.1, rtol=0.01)  # 2nd-order leak: ~2e-4 N per rev
    h = metrics.harmonic_amplitudes(r, "F_net", 3)
    np.testing.assert_allclose(h, [0.1, 50.0, 0.0], rtol=1e-3, atol=1e-4)
    assert metrics.convergence_revolutions(r) == 0.0


def test_rms_and_amplitudes_of_a_known_waveform():
    t = np.arange(1, 2001) / 2000.0
    ph = 2 * math.pi * 20 * t
    y = 100.0 + 3.0 * np.sin(ph) + 4.0 * np.sin(2 * ph)
    r = _result(y)
    assert math.isclose(metrics.fundamental(r), 3.0, rel_tol=1e-12)
    np.testing.assert_allclose(metrics.harmonic_amplitudes(r, n=3), [3, 4, 0], atol=1e-12)
    assert math.isclose(metrics.rms(r), 5.0 / math.sqrt(2), rel_tol=1e-12)
    assert math.isclose(metrics.rms_equivalent_amplitude(r), 5.0, rel_tol=1e-12)
    assert math.isclose(metrics.rms(r, remove_mean=False), math.sqrt(100**2 + 12.5),
                        rel_tol=1e-12)


def test_attenuation_db():
    assert math.isclose(metrics.attenuation_db(1.0, 10.0), 20.0)
    assert math.isclose(metrics.attenuation_db(0.25, 1.0), 12.0412, rel_tol=1e-5)
    with pytest.raises(ValueError, match="value"):
        metrics.attenuation_db(0.0, 1.0)


def test_torque_reversals_with_hysteresis(rng):
    ph = np.linspace(0, 3 * 2 * math.pi, 3001)[1:-1]  # three periods, start just after 0
    y = np.sin(ph)
    assert metrics.torque_reversals(y, 0.1) == 5
    noisy = y + 0.05 * rng.standard_normal(y.size)
    assert metrics.torque_reversals(noisy, 0.3) == 5
    assert metrics.torque_reversals(noisy, 0.0) > 5  # noise chatters through zero
    assert metrics.torque_reversals(-1.0 + 0.5 * y, 0.02) == 0  # biased: never reverses


def test_torque_peak_rms_harmonics():
    t = np.arange(1, 2001) / 2000.0
    ph = 2 * math.pi * 20 * t
    cmd = (-1.0 + 0.64 * np.sin(ph - 2.0))[:, None]
    r = _result(np.zeros_like(t), command=cmd)
    assert math.isclose(metrics.torque_peak(r), 1.64, rel_tol=1e-4)
    assert math.isclose(metrics.torque_rms(r), math.sqrt(1 + 0.64**2 / 2), rel_tol=1e-12)
    assert math.isclose(metrics.torque_harmonics(r, n=1)[0], 0.64, rel_tol=1e-12)


def test_mean_power():
    t = np.arange(1, 2001) / 2000.0
    p = 10.0 + 5.0 * np.sin(2 * math.pi * 40 * t)
    r = _result(np.zeros_like(t), electrical_power=p)
    assert math.isclose(metrics.mean_electrical_power(r), 10.0, rel_tol=1e-12)


def test_convergence_revolutions():
    # fundamental decays as 1 + 9 exp(-rev / 5); within 1 dB of 1 once 9 exp(-r/5) < 0.122
    fs, f = 2000.0, 20.0
    t = np.arange(0, 8001) / fs  # exactly 80 revolutions
    rev = f * t
    amp = 1.0 + 9.0 * np.exp(-np.floor(rev) / 5.0)  # constant within each revolution
    r = _result(amp * np.sin(2 * math.pi * rev))
    r.time[:] = t
    r.signals["rotor_phase"] = 2 * math.pi * rev
    per_rev = metrics.fundamental_per_revolution(r)
    np.testing.assert_allclose(per_rev, 1 + 9 * np.exp(-np.arange(80) / 5.0), rtol=1e-9)
    # 20 log10(1 + 9 e^{-r/5}) <= 1  <=>  r >= 5 ln(9 / (10^(1/20) - 1)) = 21.52 -> rev 22
    # (the final value is the mean of the last 5 revolutions, 1.0000 to 1e-6)
    assert metrics.convergence_revolutions(r) == 22.0
    # a burst in the last revolution: never settled
    burst = _result(np.sin(2 * math.pi * rev) * np.where(rev >= 79, 3.0, 1.0))
    burst.signals["rotor_phase"] = 2 * math.pi * rev
    assert math.isinf(metrics.convergence_revolutions(burst, final_revolutions=5))


def test_result_against_the_baseline_of_its_own_scenario():
    # a Result whose F_net is exactly the eq 6.1 baseline force, sine convention:
    # attenuation 0 dB, RMS ratio 1; half of it: 6.02 dB and 0.5
    s = Scenario(duration_s=1.0)
    t = np.arange(1, 2001) / 2000.0
    ph = 2 * math.pi * 20 * t
    amps = metrics.baseline_strut_harmonics(s, 5)
    y = sum(a * np.sin((h + 1) * ph) for h, a in enumerate(amps))
    r = Result(t, {"F_net": y, "rotor_phase": ph}, {"scenario": s.to_dict()})
    assert abs(metrics.fundamental_vs_baseline_db(r)) < 1e-9
    assert math.isclose(metrics.rms_ratio_vs_baseline(r), 1.0, rel_tol=1e-12)
    half = Result(t, {"F_net": 0.5 * y, "rotor_phase": ph}, {"scenario": s.to_dict()})
    assert math.isclose(metrics.fundamental_vs_baseline_db(half), 6.0206, rel_tol=1e-4)
    assert math.isclose(metrics.rms_ratio_vs_baseline(half), 0.5, rel_tol=1e-12)
    with pytest.raises(ValueError, match="scenario"):
        metrics.rms_ratio_vs_baseline(Result(t, {"F_net": y, "rotor_phase": ph}))

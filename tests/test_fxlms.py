"""FxLMS on the quasi-static harmonic plant and on the linear proof-of-concept plant."""

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from acsr.loop import simulate
from acsr.scenarios import Scenario
from controllers import FxLMS, SecondaryPath, Supervisor, simulate_quasi_static
from plants import LinearPlant, SingleDOF

# secondary path of the proof-of-concept single-DOF model (Table 6.1) at 20..100 Hz,
# F_net/T [N/(N m)], rounded; and a disturbance like its passive response [N]
T5 = np.array([3000 - 300j, 1800 - 17000j, -1800 - 300j, -800 - 70j, -450 - 30j])
D5 = np.array([1500 + 200j, 2600j, 500.0, 280.0, 130.0])


def _db(res, i):
    return 10 * np.log10(res[i] / res[0])


def _attenuation_db(plant, controller, duration_s):
    """Harmonic amplitudes of F_net against the passive run [dB] and the result."""
    sc = Scenario(duration_s=duration_s)
    passive = simulate(plant, None, sc).harmonics("F_net")
    res = simulate(plant, controller, sc)
    return 20 * np.log10(passive.amplitude / res.harmonics("F_net").amplitude), res


@pytest.mark.parametrize("error", ["kalman", "raw"])
def test_converges_to_60_db_noise_free_exact_path(error):
    # without leakage nothing bounds the residual from below (the default's floor: below)
    c = FxLMS(error=error, leakage=0.0)
    out = simulate_quasi_static(c, T5, D5, revolutions=45)
    assert _db(out["residual"], -1) < -60.0
    assert not c.fallback


@pytest.mark.parametrize("leakage", [2e-3, 8e-3])
def test_leakage_sets_the_residual_floor(leakage):
    # fixed point nu W = -alpha T^H e / |T|^2 with an exact path: e = (nu / alpha) d per
    # harmonic, i.e. the residual settles 20 log10(alpha / nu) dB below the disturbance
    c = FxLMS(leakage=leakage)
    out = simulate_quasi_static(c, T5, D5, revolutions=80)
    floor_db = 20 * np.log10(leakage / c.step_size)
    assert _db(out["residual"], -1) == pytest.approx(floor_db, abs=1.0)
    # settled: the last 10 revolutions agree within 0.1 dB
    assert abs(_db(out["residual"], -1) - _db(out["residual"], -10)) < 0.1


@pytest.mark.parametrize("phase, converges", [(80.0, True), (-80.0, True),
                                              (100.0, False), (-100.0, False)])
def test_90_degree_boundary(phase, converges):
    # one harmonic, the classical (raw) FxLMS: averaged theory converges iff |error| < 90
    c = FxLMS(error="raw", offset="fixed", secondary_path=SecondaryPath(phase_offset_deg=phase))
    if not converges:  # the watchdog's final fallback (no re-engagement)
        c.supervisor = Supervisor(reengage=False)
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
        assert [e["event"] for e in c.events()] == ["fallback"]


def test_divergence_is_detected_then_the_path_reidentified_and_control_re_engaged():
    # 100 deg phase error: diverges; the supervisor falls back, re-identifies T by probe
    # states and adapts again on the measured path, to well below the passive level
    c = FxLMS(error="raw", offset="fixed", secondary_path=SecondaryPath(phase_offset_deg=100.0))
    c.supervisor = Supervisor(method="probe")
    out = simulate_quasi_static(c, T5[:1], D5[:1], revolutions=80)
    ev = [e["event"] for e in c.events()]
    assert ev[:4] == ["fallback", "reidentification_start", "secondary_path_reidentified",
                      "re_engaged"]
    moved = c.events()[2]["phase_change_deg"][0]
    assert moved == pytest.approx(-100.0, abs=3.0)  # the identified path undoes the error
    assert not c.fallback and _db(out["residual"], -1) < -15.0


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
    with pytest.raises(ValueError, match="identify_revolutions"):
        FxLMS(secondary_path=SecondaryPath(identify="rls"), identify_revolutions=-1)


@pytest.mark.parametrize("method", ["rls", "kalman"])
def test_identified_path_without_model_converges_within_limits(method):
    from acsr.protocols import ControllerInfo
    from controllers import zoh_factor

    # no model at all (the info carries none): the path is identified online
    info = ControllerInfo(sample_rate_hz=2000.0, harmonics=(1, 2, 3, 4, 5), seed=1)
    sp = SecondaryPath(identify=method, probe_nm=0.001)
    c = FxLMS(secondary_path=sp)
    out = simulate_quasi_static(c, T5, D5, revolutions=60, info=info)
    res = out["residual"]
    # two floors add: the probe's, sum_k |T_k 0.001|^2 / sum |D_k|^2 = -39 dB for a whole
    # probe step (less once the weights have taken it up), and the default leakage's,
    # 20 log10(2e-3 / 0.25) = -42 dB; their power sum is -37 dB. Converged within 30
    # revolutions:
    assert max(_db(res, i) for i in range(30, len(res))) < -35.0
    c0 = FxLMS(secondary_path=SecondaryPath(identify=method, probe_nm=0.001), leakage=0.0)
    res0 = simulate_quasi_static(c0, T5, D5, revolutions=60, info=info)["residual"]
    assert max(_db(res0, i) for i in range(30, len(res0))) < -40.0  # the probe's floor only
    assert not c.fallback and c.path_ready
    cmd = out["command"][:, 0]
    assert np.all(np.isfinite(cmd)) and np.max(np.abs(cmd)) <= 6.0
    # the identified path is the sampled one (hold included); the Kalman form's 2nd order
    # (the largest gain) is the least accurate, measured 5 % low (SecondaryPath docstring)
    T_sampled = T5 * zoh_factor(20.0 * np.arange(1, 6), 2000.0)
    np.testing.assert_allclose(sp.matrix(None)[:, 0, 0], T_sampled,
                               rtol=0.05 if method == "rls" else 0.1)

    # saturated: a disturbance far beyond the actuator; at every sample the projected
    # weights (probe included) fit the peak and the RMS limits
    big = FxLMS(step_size=0.5, secondary_path=SecondaryPath(identify=method, probe_nm=0.01))
    peak_rms = []
    enforce = big._enforce_limits

    def checked():
        enforce()
        mag = np.abs(big.u[:, 0])
        peak_rms.append((abs(big.offset[0]) + mag.sum(),
                         np.sqrt(big.offset[0] ** 2 + 0.5 * np.sum(mag ** 2))))

    big._enforce_limits = checked
    out = simulate_quasi_static(big, T5, 3 * D5 * np.abs(T5) / np.abs(D5), revolutions=40,
                                info=info)
    cmd = out["command"][:, 0]
    peak_rms = np.array(peak_rms)
    assert len(peak_rms) > 2000 and big.limit_active and not big.fallback
    assert np.all(peak_rms[:, 0] <= 6.0 + 1e-9) and np.all(peak_rms[:, 1] <= 2.1 + 1e-9)
    assert np.all(np.isfinite(cmd)) and np.max(np.abs(cmd)) <= 6.0 + 1e-9
    # (the RMS of the samples over one revolution follows the phasor RMS within 3 %
    # while the weights move; over the run it stays below the limit)
    assert np.sqrt(np.mean(cmd ** 2)) <= 2.1


def test_identified_path_on_linear_plant_without_model():
    # the linear proof-of-concept plant (its dynamics, not quasi-static) with its model
    # withheld from the controller: the path is identified online from nothing
    class NoModel(LinearPlant):
        def controller_info_data(self):
            data = dict(super().controller_info_data())
            data.pop("secondary_path")
            return data

    c = FxLMS(secondary_path=SecondaryPath(identify="rls", probe_nm=0.001))
    att, res = _attenuation_db(NoModel(SingleDOF.table_6_1()), c, 3.0)
    assert c.info.secondary_path is None and c.secondary_path.n_observations > 40
    assert np.all(att > 40.0), att
    assert c.path_ready and not c.fallback
    assert np.max(np.abs(res["command"])) <= 6.0


def test_identification_from_the_model_prior_adapts_at_once():
    # with the plant's model as prior (the rotor_speed experiment's "identified" mode)
    # the adaptation starts on it at start_revolutions and the RLS refines it
    c = FxLMS(secondary_path=SecondaryPath(identify="rls", probe_nm=0.001))
    att, _ = _attenuation_db(LinearPlant(SingleDOF.table_6_1()), c, 2.0)
    assert c.secondary_path.has_prior and c.path_ready and not c.fallback
    assert np.all(att > 35.0), att  # measured 40..67 dB (the probe's floor at order 2)


def test_on_linear_plant_default_constructor():
    att, res = _attenuation_db(LinearPlant(SingleDOF.table_6_1()), FxLMS(), 2.0)
    # exact linear plant and its own model: deep attenuation of orders 1..5 in 40 rev
    assert np.all(att > 40.0), att
    assert np.max(np.abs(res["command"])) <= 6.0


@settings(max_examples=60, deadline=None)
@example([0.0, 0.0, 0.0, 0.0, 1.3548246805066942e-232], [0.0] * 5, "managed")  # |u|^2 -> 0
@given(st.lists(st.floats(0.0, 5.0), min_size=5, max_size=5),
       st.lists(st.floats(-3.2, 3.2), min_size=5, max_size=5),
       st.sampled_from(["fixed", "managed"]))
def test_limit_projection_always_feasible(mags, phases, mode):
    # whatever the weights, after the projection the worst-case peak |mean| + sum |u_k|
    # and the RMS sqrt(mean^2 + sum |u_k|^2 / 2) are within 6 N m and 2.1 N m
    from acsr.protocols import ControllerInfo

    c = FxLMS(offset=mode, secondary_path=SecondaryPath(T5))
    c.reset(ControllerInfo(sample_rate_hz=2000.0))
    c.u = (np.array(mags) * np.exp(1j * np.array(phases)))[:, None]
    c._limit()
    mag = np.abs(c.u[:, 0])
    assert abs(c.offset[0]) + mag.sum() <= 6.0 + 1e-9
    assert np.sqrt(c.offset[0] ** 2 + 0.5 * np.sum(mag ** 2)) <= 2.1 + 1e-9
    if mode == "managed":  # the command cannot reverse: |mean| >= sum |u_k| + margin
        assert abs(c.offset[0]) >= mag.sum() + c.offset_margin_nm - 1e-9
        assert abs(c.offset[0]) >= 1.0 - 1e-12  # never below the scenario's offset


def test_compiled_synthesis_and_projection_match_numpy(rng):
    # the compiled command synthesis and peak/RMS projection against the numpy formulas
    from controllers import project_to_limits, synthesise

    orders = np.arange(1.0, 6.0)
    for _ in range(20):
        u = rng.normal(0, 1.5, (5, 2)) + 1j * rng.normal(0, 1.5, (5, 2))
        off = rng.normal(0, 1.0, 2)
        phi = rng.uniform(0, 2 * np.pi)
        ref = off + (u * np.exp(1j * orders * phi)[:, None]).real.sum(axis=0)
        np.testing.assert_allclose(synthesise(off, u, phi, orders), ref, rtol=1e-13, atol=1e-13)
        up, active = project_to_limits(off, u, 6.0, 2.1)
        mag = np.abs(u)
        s_peak = np.clip((6.0 - np.abs(off)) / mag.sum(axis=0), 0.0, 1.0)
        s_rms = np.clip(np.sqrt(np.maximum(2.1 ** 2 - off ** 2, 0.0)
                                / (0.5 * (mag ** 2).sum(axis=0))), 0.0, 1.0)
        sc = np.minimum(s_peak, s_rms)
        expect = np.where(sc < 1.0, sc * (1.0 - 1e-12), 1.0)
        np.testing.assert_allclose(up, u * expect, rtol=1e-13, atol=1e-15)
        assert active == bool(np.any(sc < 1.0))


def test_watchdog_plateau_and_reference():
    from controllers import DivergenceWatchdog

    w = DivergenceWatchdog(patience=3, ratio=2.0)
    for r in (1.0, 3.0, 2.0):  # start-up transient: largest is the reference
        w.reference_residual(r)
    assert w.reference == 3.0
    for r in (5.0, 5.0, 5.0, 5.0):  # not decreasing, but below 2 x 3 = 6: fine
        assert not w.observe(r)
    assert w.observe(7.0)  # above 6 and not decreasing on >= 3 updates: diverging
    assert "7" in w.reason
    w = DivergenceWatchdog(patience=3, ratio=2.0)
    w.reference_residual(1.0)
    falling = [20.0 - i for i in range(9)]  # above 2, decreasing: recovering ...
    assert not any(w.observe(r) for r in falling[:8])
    assert w.observe(falling[8])  # ... but above the passive level for 3 x 3 updates
    w.reset()
    assert w.observe(float("nan"))

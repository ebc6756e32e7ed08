"""Online T-matrix identification (controllers.tmatrix_id) in HHC and QPAllocator, on the
quasi-static harmonic plant of tests/test_mimo_control.py (``z_k = d_k + T_k u_k``, a
seeded modal T-matrix, 4 actuators x 8 sensors): a deliberately wrong initial T (the
true one plus a seeded random complex error of half its RMS entry, 38-46 % weighted
relative error per order, enough to change the update's fixed point) is refined from
the controllers' own command changes and a probe; the identified T approaches the true
one, the attenuation recovers, and the commands stay within the torque limits."""

import math

import numpy as np
import pytest

from controllers import HHC, QPAllocator, zoh_factor
from controllers.tmatrix_id import TMatrixIdentifier
from tests.test_mimo_control import (
    F0,
    FS,
    ORDERS,
    TOL,
    W,
    disturbance,
    info_for,
    ls_floor,
    modal_path,
    run,
    weighted_cost,
)


@pytest.fixture(scope="module")
def wrong():
    T = modal_path(3)
    d = disturbance(3, T, 3.0)
    rng = np.random.default_rng(11)
    E = (rng.normal(size=T.shape) + 1j * rng.normal(size=T.shape)) / math.sqrt(2.0)
    Tw = T + 0.5 * np.sqrt(np.mean(np.abs(T) ** 2, axis=(1, 2), keepdims=True)) * E
    zoh = zoh_factor(np.asarray(ORDERS, float) * F0, FS)[:, None, None]
    return T, d, T * zoh, Tw, Tw * zoh


def _rel(A, B):
    sw = np.sqrt(W)[None, :, None]
    return np.linalg.norm(sw * (A - B), axis=(1, 2)) / np.linalg.norm(sw * B, axis=(1, 2))


def _db(passive, z):
    return 10 * math.log10(passive / weighted_cost(z, W))


@pytest.mark.parametrize("cls", [HHC, QPAllocator])
def test_identified_t_approaches_the_true_one_and_attenuation_recovers(wrong, cls):
    T, d, Ts, Tw, Tws = wrong
    passive = weighted_cost(d, W)
    floor_db = 10 * math.log10(passive / ls_floor(Ts, d, W))  # 41.0 dB
    kw = {"shaft_model": "command"} if cls is QPAllocator else {}
    model_err = _rel(Tws, Ts)
    assert np.all(model_err > 0.35)  # the initial T is far off (0.46 / 0.46 / 0.38)
    out = {}
    for key, tid in (("model", None), ("identified", TMatrixIdentifier(probe_nm=1.0))):
        # probe 1 N m: 1/60 of the 60 N m peak torque, on for the first 12 updates
        c = cls(sensor_weights=W, t_identification=tid, **kw)
        zs, cmd = run(c, T, d, revolutions=60, info=info_for(Tw))
        out[key] = _db(passive, zs[-1])
        assert np.max(np.abs(cmd)) <= 60.0 + TOL
        assert np.all(np.isfinite(cmd))
    err = tid.relative_error(Ts, Tws)
    # measured 0.17 / 0.21 / 0.12 (both controllers): within 0.25 of the true T per
    # order (the residual: the estimator's cross-order transient, which a per-order
    # regressor does not carry, a few % of |T du| per increment)
    assert np.all(err <= 0.25), (err, model_err)
    assert np.all(tid.used.all(axis=1))  # every order uses the identified matrix
    assert c.t_matrix_used == "identified"
    # the identified T predicts the measured increments better than the initial one
    assert np.all(tid.prediction_error_ratio < 0.6), tid.prediction_error_ratio
    # attenuation: the wrong T alone ends at 19.3 (HHC) / 22.6 dB (QP), the identified
    # at 38.3 / 39.1 dB, the least-squares floor 41.0 dB
    assert out["identified"] >= out["model"] + 10.0, out
    assert out["identified"] >= floor_db - 3.5, (out, floor_db)
    diag = c.diagnostics()
    assert diag["t_matrix_identified"] is True
    assert all(diag[f"tid_observations_o{k}"] >= 10 for k in range(len(ORDERS)))


def test_exact_prior_stays_close_and_probe_respects_limits(wrong):
    """Started from the true T the estimate stays within 20 % of it (measured 0.06 /
    0.16 / 0.07: the estimator's cross-order transient, see above); a probe far larger
    than the default never takes the command beyond the peak or RMS torque limit."""
    T, d, Ts, _, _ = wrong
    tid = TMatrixIdentifier(probe_nm=1.0)
    c = HHC(sensor_weights=W, t_identification=tid)
    run(c, T, d, revolutions=30, info=info_for(T))
    assert np.all(tid.relative_error(Ts, Ts) <= 0.2), tid.relative_error(Ts, Ts)
    for cls in (HHC, QPAllocator):
        kw = {"shaft_model": "command"} if cls is QPAllocator else {}
        big = TMatrixIdentifier(probe_nm=20.0, probe_updates=30)
        c = cls(sensor_weights=W, t_identification=big, **kw)
        zs, cmd = run(c, T, 3.0 * d, revolutions=40, info=info_for(T))
        assert np.max(np.abs(cmd)) <= 60.0 + TOL, cls.__name__
        n = int(round(10 * FS / F0))  # RMS over the last 10 revolutions
        assert np.max(np.sqrt(np.mean(cmd[-n:] ** 2, axis=0))) <= 30.0 * 1.02, cls.__name__
        assert np.all(np.isfinite(cmd))


def test_safeguards_fall_back_to_the_model():
    """Increments below the excitation threshold do not update; a corrupted estimate
    (an identified matrix no better than the model, or ill-conditioned) is not used."""
    rng = np.random.default_rng(0)
    m, ns, na = 2, 6, 3
    M = rng.normal(size=(m, ns, na)) + 1j * rng.normal(size=(m, ns, na))
    tid = TMatrixIdentifier(min_step_nm=0.1, min_observations=2, warmup_updates=0)
    tid.reset(m, ns, na, np.ones(ns), 6.0)
    u = np.zeros((m, na), complex)
    z = np.zeros((m, ns), complex)
    tid.observe(M, u, u, z)
    small = 0.01 * np.ones((m, na))
    tid.observe(M, small, small, z + np.einsum("ksa,ka->ks", M, small))
    assert np.all(tid.n_obs == 0) and tid.n_skipped == m
    # exact increments of the model itself: D stays 0, the model is returned
    for i in range(6):
        u = rng.normal(size=(m, na)) + 1j * rng.normal(size=(m, na))
        tid.observe(M, u, u, np.einsum("ksa,ka->ks", M, u))
    np.testing.assert_allclose(tid.matrix(M), M, atol=1e-9)
    # a correction that makes a column vanish is refused (conditioning / gain bound)
    tid.D[:] = 0.0
    tid.D[:, :, 0] = -M[:, :, 0]
    tid._e_id[:] = 0.0
    tid._e_model[:] = 1.0
    np.testing.assert_allclose(tid.matrix(M), M)
    assert not tid.order_ok.any()
    with pytest.raises(ValueError, match="forgetting"):
        TMatrixIdentifier(forgetting=1.5)
    with pytest.raises(ValueError, match="probe_nm"):
        TMatrixIdentifier(probe_nm=-1.0)
    with pytest.raises(ValueError, match="t_identification"):
        HHC(t_identification="kalman")


def test_mean_regressor_separates_the_mean_torque_sensitivity():
    """Increments driven by both the harmonic commands and the mean torques (``dz = T du
    + S dm``, as on an EHA whose friction operating point moves with the mean): with
    ``mean_regressor=True`` the correction converges to ``T - T_model`` within 1e-6; a
    harmonic-only fit puts part of ``S dm`` into ``T``."""
    rng = np.random.default_rng(5)
    m, ns, na = 1, 6, 3
    cplx = rng.normal(size=(m, ns, na)) + 1j * rng.normal(size=(m, ns, na))
    T_true = cplx
    M = T_true * 0.7
    S = 0.5 * (rng.normal(size=(m, ns, na)) + 1j * rng.normal(size=(m, ns, na)))
    errs = {}
    for flag in (True, False):
        tid = TMatrixIdentifier(mean_regressor=flag, forgetting=1.0, prior_weight=1e-6,
                                warmup_updates=0, min_observations=1)
        tid.reset(m, ns, na, np.ones(ns), 6.0)
        for _ in range(40):
            u = rng.normal(size=(m, na)) + 1j * rng.normal(size=(m, na))
            mean = rng.normal(size=na)
            z = np.einsum("ksa,ka->ks", T_true, u) + np.einsum("ksa,a->ks", S, mean)
            tid.observe(M, u, u, z, mean=mean)
        errs[flag] = float(np.abs(tid.D - (T_true - M)).max() / np.abs(T_true).max())
    assert errs[True] <= 1e-6, errs
    assert errs[False] > 0.05, errs


def test_lost_actuator_with_identification(wrong):
    """The identification on, from the wrong T, probe on, actuator 3 lost at revolution
    30: the phasor failure test, fed the identified T, finds the loss (with the wrong T
    alone it does not: innovation ratio 0.024 / 0.010 against the 0.05 threshold, no
    detection in 70 revolutions, measured), the step across it does not corrupt the
    estimate, and the three reach the floor of the remaining columns within 5 %."""
    T, d, Ts, Tw, Tws = wrong
    for cls in (QPAllocator, HHC):
        kw = {"shaft_model": "command"} if cls is QPAllocator else {}
        tid = TMatrixIdentifier(probe_nm=1.0)
        c = cls(sensor_weights=W, t_identification=tid, **kw)
        zs, cmd = run(c, T, d, revolutions=70, fail_at_rev=30, fail_actuator=2,
                      info=info_for(Tw))
        assert list(c.alive) == [True, True, False, True], cls.__name__
        assert 30 / F0 <= c.failure_time_s[2] <= 34 / F0  # measured: revolution 32
        floor3 = ls_floor(Ts[:, :, [0, 1, 3]], d, W)
        assert weighted_cost(zs[-1], W) <= floor3 * 1.05, cls.__name__
        live = np.array([True, True, False, True])
        err = tid.relative_error(Ts, Tws, live)
        assert np.all(err <= 0.25), (cls.__name__, err)
        assert np.max(np.abs(cmd)) <= 60.0 + TOL

"""Online T-matrix identification (controllers.tmatrix_id) in HHC and QPAllocator, on the
quasi-static harmonic plant of tests/test_mimo_control.py (``z_k = d_k + T_k u_k``, a
seeded modal T-matrix, 4 actuators x 8 sensors): a deliberately wrong initial T (per
actuator gain and phase errors of 0.5-1.6x and +-40 deg) is refined from the
controllers' own command changes; the identified T approaches the true one, the
attenuation recovers, and the commands stay within the torque limits."""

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

#: per-actuator error of the initial T [-] (gain and phase; the true path times these)
COLUMN_ERROR = np.array([0.5, 1.6 * np.exp(1j * math.radians(40.0)),
                         0.8 * np.exp(-1j * math.radians(30.0)), 1.3])


@pytest.fixture(scope="module")
def wrong():
    T = modal_path(3)
    d = disturbance(3, T, 3.0)
    zoh = zoh_factor(np.asarray(ORDERS, float) * F0, FS)[:, None, None]
    Tw = T * COLUMN_ERROR[None, None, :]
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
    floor_db = 10 * math.log10(passive / ls_floor(Ts, d, W))
    kw = {"shaft_model": "command"} if cls is QPAllocator else {}
    model_err = _rel(Tws, Ts)
    assert np.all(model_err > 0.5)  # the initial T is far off (0.79 / 0.67 / 0.55)
    tid = TMatrixIdentifier(probe_nm=1.0)  # 1/60 of the 60 N m peak torque
    c = cls(sensor_weights=W, t_identification=tid, **kw)
    zs, cmd = run(c, T, d, revolutions=60, info=info_for(T * COLUMN_ERROR[None, None, :]))
    err = tid.relative_error(Ts, Tws)
    # measured 0.30 / 0.25 / 0.21 (HHC), 0.35 / 0.23 / 0.17 (QP): at most 45 % of the
    # initial error per order (the residual: the estimator's cross-order transient
    # that a per-order regressor does not carry, a few % of |T du| per increment)
    assert np.all(err <= 0.45 * model_err + 0.05), (err, model_err)
    assert np.all(tid.used.sum(axis=1) >= 6)  # the identified rows are in use
    assert c.t_matrix_used == "identified"
    # the attenuation recovers to within 0.5 dB of the least-squares floor (41.0 dB)
    final = _db(passive, zs[-1])
    assert final >= floor_db - 0.5, (final, floor_db)
    assert np.max(np.abs(cmd)) <= 60.0 + TOL
    d_diag = c.diagnostics()
    assert d_diag["t_matrix_identified"] is True
    assert all(d_diag[f"tid_observations_o{k}"] >= 10 for k in range(len(ORDERS)))


def test_qp_with_identification_beats_the_wrong_model_alone(wrong):
    """The constrained allocator trusts its T for the objective and the constraints:
    with the wrong T alone it ends 1.4 dB short of the floor (39.6 dB of 41.0), with
    the identification within 0.5 dB."""
    T, d, Ts, Tw, Tws = wrong
    passive = weighted_cost(d, W)
    info = info_for(T * COLUMN_ERROR[None, None, :])
    out = {}
    for key, tid in (("model", None), ("identified", TMatrixIdentifier(probe_nm=1.0))):
        c = QPAllocator(sensor_weights=W, shaft_model="command", t_identification=tid)
        zs, _ = run(c, T, d, revolutions=60, info=info)
        out[key] = _db(passive, zs[-1])
    assert out["identified"] > out["model"] + 0.5, out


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

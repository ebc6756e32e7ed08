"""The kernel API: a new kernel composed from the stepper of ``plants._dp5.make_stepper``
and ``plants._eha_rhs.eha_rhs_rows`` with the EHA on a slice of
a bigger state reproduces ``ResonantEHA.advance_many`` bit for bit -- the EHA physics and
the stepper such a kernel calls are the ones the EHA kernel runs, not copies."""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.testing import assert_array_equal

from acsr.scenarios import Scenario
from plants import ResonantEHA
from plants import _eha_kernel as K
from plants._components import _FAST
from plants._dp5 import (
    NORM_ABS,
    NORM_OFF,
    NORM_REL,
    R_BOUND,
    R_NORM,
    R_SCALE,
    R_Y,
    make_stepper,
)
from plants._eha_layout import N_EHA_TORQUE, N_PARAM, S_THM, S_THP
from plants._eha_rhs import eha_kink_fraction, eha_rhs_rows

YO = 3  # three other states before the EHA's
NE = N_EHA_TORQUE
N = YO + NE
JH = N  # a spare column carries the step size
PO = N_PARAM  # the EHA's parameters after another (unused) parameter vector


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _rhs(ctx, W, ry, rdy, s, t):
    P = ctx[0]
    command = ctx[1]
    deg = ctx[4]
    dt = ctx[6]
    if s == 1:
        x, xd = K._drive_poly(W, deg, -0.5 * dt)
    else:
        k = 2 * (min(s, 6) - 2)
        x = W[K.R_DRV, k]
        xd = W[K.R_DRV, k + 1]
    eha_rhs_rows(W, ry, rdy, YO, P, PO, command, x, xd, K.R_OUT, 0)
    for j in range(YO):
        W[rdy, j] = 0.0


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _kinks(ctx, W, h):
    return eha_kink_fraction(W, YO, ctx[0], PO, h)


_trial, _interval = make_stepper(__name__, _rhs, K._begin, _kinks, name="_api")


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _run(y, P, commands, dt, phase0, omega, orders, amplitudes, phases, rtol, scale, bound,
         max_steps, states, outputs):
    W = np.zeros((K.N_ROWS, K.N_WIDTH + YO + 1))
    for j in range(NE):
        W[R_Y, YO + j] = y[j]
        W[R_SCALE, YO + j] = scale[j]
        W[R_BOUND, YO + j] = bound[j]
        W[R_NORM, YO + j] = NORM_ABS if (j == S_THM or j == S_THP) else NORM_REL
    for j in range(YO):
        W[R_Y, j] = 1.0 + j
        W[R_BOUND, j] = np.inf
        W[R_NORM, j] = NORM_OFF
    use_int, dc = K._drive_table(orders, amplitudes, phases)
    for k in range(commands.shape[0]):
        t0 = k * dt
        h = W[R_Y, JH]
        if not (h > 0.0) or h > dt:
            h = min(dt, 1e-5)
        deg = K._drive_taylor(W, phase0[k], omega[k], dt, dc, use_int)
        ctx = (P, commands[k], dc, use_int, deg, t0, dt, phase0[k], omega[k], 0.0, 1.0)
        status, _, _ = _interval(ctx, W, N, N, N, t0, t0 + dt, h, JH, rtol, True, max_steps,
                                 False, None)
        if status != 0:
            return status
        for j in range(N):
            states[k, j] = W[R_Y, j]
        for j in range(K.N_OUT):
            outputs[k, j] = W[K.R_OUT, j]
    return 0


def test_composed_kernel_reproduces_the_eha_kernel_bit_for_bit():
    """The EHA at columns 3..9 of a ten-state vector (three constant states before it,
    outside the error norm), its parameters at offset N_PARAM of a longer array, kink
    location on: every output and state of 60 samples equals advance_many's exactly."""
    plant = ResonantEHA.proof_of_concept()
    sc = Scenario(duration_s=0.03)
    fs = 2000.0
    dt = 1.0 / fs
    n = sc.n_samples(fs)
    t = np.arange(n) * dt
    rng = np.random.default_rng(11)
    cmds = -1.0 + 0.5 * rng.standard_normal(n)
    ph, om = sc.phase(t), sc.interval_rates(t, dt)
    o, a, f = (np.asarray(v, dtype=float) for v in (sc.orders, sc.amplitudes, sc.phases))
    y0 = plant.reset(sc)
    ref_states = np.empty((n, K.N_STATE))
    ref_outs = np.empty((n, K.N_OUT))
    y = y0.copy()
    for k in range(n):  # sample by sample, to compare every state
        y, ref_outs[k] = plant.advance_many(y, k * dt, dt, cmds[k:k + 1], ph[k:k + 1],
                                            om[k:k + 1], o, a, f)
        ref_states[k] = y
    P = np.concatenate([np.zeros(N_PARAM), plant.parameter_vector])
    states = np.empty((n, N))
    outs = np.empty((n, K.N_OUT))
    status = _run(y0.copy(), P, cmds, dt, ph, om, o, a, f, plant.rtol, plant._scale,
                  plant._bound, plant.max_steps, states, outs)
    assert status == 0
    assert_array_equal(outs, ref_outs)
    assert_array_equal(states[:, YO:], ref_states[:, :NE])
    assert_array_equal(states[:, :YO], np.tile([1.0, 2.0, 3.0], (n, 1)))
    assert np.ptp(outs[:, 0]) > 100.0  # F_net [N] does move: a real run

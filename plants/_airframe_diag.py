"""Counted copy of the nonlinear airframe's sample loop (issue 13 diagnostics), behind
:func:`plants.instrumentation.airframe_work_counts`.

:func:`advance_counted` is :func:`plants._airframe_kernel.advance_many` with its
stepper bound by :func:`plants._dp5.make_stepper` to the same ``_rhs`` and a kink
function that returns the same fraction as the kernel's ``_kinks`` and also counts which
edge gave it (which EHA; free play +-theta_Fp, the friction band ends): the step sequence
is the production kernel's, with the interval integrator's counters on.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from plants._airframe_kernel import N_ROWS, _begin, _fill_outputs, _rhs
from plants._components import _FAST
from plants._dp5 import R_K1, R_K7, R_Y, R_YN, edge_crossing, make_stepper
from plants._eha_layout import N_PARAM, P_FC_GRAD, P_FC_NEG, P_FC_POS, P_FP, S_THM, S_THP, S_WP

R_KC = N_ROWS  # kink-class counters: 4 per EHA (+fp, -fp, +band, -band)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _kinks_counted(ctx, W, h):
    """:func:`plants._airframe_kernel._kinks` (split shaft, the same fraction) that also
    counts which edge gave the first crossing of a trial (row ``R_KC``)."""
    P = ctx[0]
    is_eha = ctx[12]
    yo = ctx[16]
    th = 2.0
    best = -1
    for i in range(4):
        if not is_eha[i]:
            continue
        po = i * N_PARAM
        y = yo[i]
        fp = P[po + P_FP]
        tw0 = W[R_Y, y + S_THM] - W[R_Y, y + S_THP]
        tw1 = W[R_YN, y + S_THM] - W[R_YN, y + S_THP]
        d0 = h * (W[R_K1, y + S_THM] - W[R_K1, y + S_THP])
        d1 = h * (W[R_K7, y + S_THM] - W[R_K7, y + S_THP])
        grad = P[po + P_FC_GRAD]
        g0 = grad * W[R_Y, y + S_WP]
        g1 = grad * W[R_YN, y + S_WP]
        e0 = h * grad * W[R_K1, y + S_WP]
        e1 = h * grad * W[R_K7, y + S_WP]
        cand = (edge_crossing(2.0, tw0, tw1, d0, d1, fp) if fp > 0.0 else 2.0,
                edge_crossing(2.0, tw0, tw1, d0, d1, -fp) if fp > 0.0 else 2.0,
                edge_crossing(2.0, g0, g1, e0, e1, P[po + P_FC_POS]),
                edge_crossing(2.0, g0, g1, e0, e1, -P[po + P_FC_NEG]))
        for c in range(4):
            if cand[c] < th:
                th = cand[c]
                best = 4 * i + c
    if best >= 0 and th < 1.0 and th > 1e-6:
        W[R_KC, best] += 1.0
    return th


_diag_trial, _diag_interval = make_stepper(__name__, _rhs, _begin, _kinks_counted,
                                           name="_diag_dp5")


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def advance_counted(y, t0, dt, commands, phase0, omega, orders, int_orders, g_re, g_im, P,
                    mbt, om2, bt, cdg, cu, cut, cw, bmat, is_eha, tgain, yo, nq, rtol, scale,
                    bound, angle, locate, max_steps, cs_sens, k_el, c_el, m_el, outs,
                    counters, kinkc, per_sample):
    """``advance_many`` with counters (``counters`` (CNT_LIMIT + n), ``kinkc`` (16)) and
    per-sample (steps, rhs, kink cuts, rejected) in ``per_sample`` (n, 4)."""
    n = y.shape[0] - 1
    W = np.zeros((N_ROWS + 1, max(n + 1, 4 * 19, 8 + nq)))
    W[R_Y, :n + 1] = y
    W[10, :n] = scale[:n]
    W[11, :n] = bound[:n]
    for j in range(n):
        W[12, j] = 2.0 if angle[j] else 1.0
    acc, dv, lr = np.empty(nq), np.empty(8), np.empty(max(cw.shape[0], 1))
    hc, hs = np.empty(orders.shape[0]), np.empty(orders.shape[0])
    for k in range(commands.shape[0]):
        tk = t0 + k * dt
        cmd = commands[k].copy()
        h = W[R_Y, n]
        if not (h > 0.0) or h > dt:
            h = min(dt, 1e-5)
        ctx = (P, tk, phase0[k], omega[k], orders, g_re, g_im, mbt, om2, bt, cdg, bmat,
               is_eha, tgain, cmd, nq, yo, acc, dv, cut, int_orders, hc, hs, cu, cw, lr)
        c0, c1, c2, c3 = counters[0], counters[1], counters[2], counters[3]
        status, _, t = _diag_interval(ctx, W, n, n, n, tk, tk + dt, h, n, rtol, locate,
                                      max_steps, False, counters)
        per_sample[k, 0] = counters[0] - c0
        per_sample[k, 1] = counters[2] - c2
        per_sample[k, 2] = counters[3] - c3
        per_sample[k, 3] = counters[1] - c1
        if status != 0:
            return status
        _fill_outputs(ctx, W, tk + dt, cs_sens, k_el, c_el, m_el, outs[k])
    y[:] = W[R_Y, :n + 1]
    for j in range(16):
        kinkc[j] = W[R_KC, j]
    return 0

"""The compiled closed loop of FxLMS on a plant's one-sample kernel (see
:mod:`controllers.fxlms_block`).

One compiled function per plant kernel, calling the controller's per-sample update
(``controllers.fxlms_block._fxlms_sample``, inlined) and the plant's one-sample advance (for
:class:`plants.ResonantEHA`: ``plants._eha_kernel.advance_one_kernel``, what its
``advance`` calls) by name, so that numba caches it like the other kernels (a function
passed as an argument cannot be cached). For the EHA's Dormand-Prince method the loop runs
that kernel's statements itself with its set-up (work array, drive table, buffers) made
once per call rather than once per sample, as ``advance_many`` does (:func:`_advance_one_dp5`:
the same bits, about 1.5 us of the ~6 us per sample saved). It lives here because ``plants`` and
``controllers`` do not import each other; ``acsr.simulate`` imports it only when it runs
such a loop. Its cache is keyed on this file and every module it imports
(:mod:`acsr.nbcache`).
"""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np

from acsr import nbcache

# this file's kernel is keyed on its transitive imports in ``plants`` and ``controllers``
# (registered by them): its directory is registered for the locator under a package
# name that no import uses, so that the stamps of other kernels stay as they are (they
# do not count ``acsr`` modules, and must not start to)
nbcache.register_root(os.path.dirname(__file__), "_acsr_compiled_loops")

from numba import njit  # noqa: E402  (after the cache locator is registered)

from controllers.fxlms_block import _fxlms_sample  # noqa: E402
from plants._eha_kernel import (  # noqa: E402
    N_COUNTERS,
    N_STATE,
    P_KT,
    P_METHOD,
    P_VOLTAGE,
    S_I,
    S_X,
    S_XD,
    _drive_table,
    _interval_end_drive,
    _interval_rows,
    _work_array,
    advance_one_kernel,
)

__all__ = ["loop_kernel_for"]


@njit(cache=True, error_model="numpy")
def _advance_one_dp5(y, t0, dt, command, phase0, omega, orders, amplitudes, phases, p, rtol,
                     max_steps, out, W, use_int, dc, k1, counters):
    """:func:`plants._eha_kernel.advance_one_kernel`'s Dormand-Prince branch, statement
    for statement, on a work array ``W``, drive table ``(use_int, dc)`` and buffers
    made once per call of :func:`_run_eha` instead of once per sample (the same bits:
    ``tests/test_fxlms_block.py``). Returns its status."""
    if not (math.isfinite(command) and math.isfinite(t0) and math.isfinite(phase0)
            and math.isfinite(omega)):
        return 5
    for j in range(y.shape[0]):
        if not math.isfinite(y[j]):
            return 5
    if p[P_VOLTAGE] < 0.5:
        y[S_I] = command / p[P_KT]
    status, steps, t = _interval_rows(W, use_int, dc, y, t0, dt, command, phase0, omega,
                                      rtol, max_steps, out, k1, False, counters)
    if status == 0:
        xe, xde = _interval_end_drive(W, dt, phase0, omega, dc, orders, amplitudes, phases)
        y[S_X] = xe
        y[S_XD] = xde
    return status


@njit(cache=True, error_model="numpy")
def _run_eha(y, y_prev, t_start, dt, phase0, omega, o, a, f, p, rtol, scale,
                bound, max_steps, k0, k1, hist, noise, has_noise, sidx, outputs, meas_out,
                wrapped, speeds, S, lo, hi, fs, jump_lim, start_thr, has_mean, last_mean,
                y_ref, y_ref_seen, sums, sums2, x, P, x_prior, row, ph, orders, i0, nper, q,
                r, u, offset, TH, mu, leak, adapt_from, shaft_mode, managed, shaft_c,
                shaft_P, sign, m0, margin, mean_limit, peak, rms, limit, cmds, clipped,
                revs_out, u_hist, off_hist, la_hist, resume):
    """Samples ``k0 .. k1 - 1``: controller update, then the plant over the interval.
    Returns ``(n, code)``: ``n`` samples done (rows ``0 .. n - 1`` of the per-sample
    arrays); ``code`` 0: sample ``k0 + n`` is for ``step`` (or the end); 1: the plant
    failed over sample ``k0 + n`` (its controller update done, ``cmds[n]``; ``y`` is the
    state before it); 2: its outputs are not finite (written to ``outputs``); 3: sample
    ``k0 + n`` completes a revolution, its controller update done up to the estimator
    step (``meas_out`` row written): a call with ``resume`` after the revolution update
    starts there (controllers.fxlms_block._fxlms_sample)."""
    ns = meas_out.shape[1]
    meas = np.empty((1, ns))
    out = np.empty(outputs.shape[1])
    cout = np.empty(offset.shape[0])  # the controller's command work space
    screen = (S, lo, hi, fs, jump_lim, start_thr, has_mean, last_mean, y_ref, y_ref_seen,
              sums, sums2)
    ctl = (x, P, x_prior, row, ph, orders, i0, nper, q, r, u, offset, TH, mu, leak,
           adapt_from, shaft_mode, managed, shaft_c, shaft_P, sign, m0, margin, mean_limit,
           peak, rms, limit)
    rows = (cmds, clipped, revs_out, u_hist, off_hist, la_hist)
    # advance_one_kernel's set-up hoisted out of the samples, as advance_many_counted
    # hoists it (its work array is reused across intervals: every row a step reads is
    # written first, so reuse gives a fresh array's bits; the drive table is the run's)
    dp5 = not (0.5 < p[P_METHOD] < 1.5)
    W = _work_array(p, scale, bound)
    use_int, dc = _drive_table(o, a, f)
    k1v = np.empty(N_STATE)
    counters = np.zeros(N_COUNTERS, dtype=np.int64)  # written by the step, never read
    for k in range(k0, k1):
        j = k - k0
        res = resume and k == k0  # its first half done by the last call
        if not res:
            for i in range(ns):
                meas[0, i] = hist[k, i] + noise[k, i] if has_noise else hist[k, i]
        got = _fxlms_sample(wrapped[k], speeds[k], meas, 0, screen, ctl, rows, j, cout,
                            res)
        if got == 0:
            return j, 0
        if not res:
            for i in range(ns):
                meas_out[k, i] = meas[0, i]
        if got == 2:  # a revolution: its update in Python, then a call with resume
            return j, 3
        for i in range(y.shape[0]):
            y_prev[i] = y[i]
        if dp5:
            status = _advance_one_dp5(y, t_start[k], dt, cmds[j, 0], phase0[k], omega[k],
                                      o, a, f, p, rtol, max_steps, out, W, use_int, dc, k1v,
                                      counters)
        else:
            status, _ = advance_one_kernel(y, t_start[k], dt, cmds[j, 0], phase0[k],
                                           omega[k], o, a, f, p, rtol, scale, bound,
                                           max_steps, out)
        if status != 0:
            for i in range(y.shape[0]):
                y[i] = y_prev[i]
            return j, 1
        tot = 0.0
        for i in range(out.shape[0]):
            outputs[k, i] = out[i]
            tot += out[i]
        if not math.isfinite(tot):
            return j, 2
        for i in range(ns):
            hist[k + 1, i] = out[sidx[i]]
    return k1 - k0, 0



_LOOPS = {advance_one_kernel: _run_eha}


def loop_kernel_for(sample_fn: Any) -> Any:
    """The compiled loop for a plant's one-sample kernel ``sample_fn`` (from its
    ``sample_kernel()``), or None when there is none."""
    return _LOOPS.get(sample_fn)

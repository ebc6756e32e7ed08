"""The compiled closed loop of FxLMS on a plant's one-sample kernel (see
:mod:`controllers.fxlms_block`).

One compiled function per plant kernel, calling the controller's per-sample update
(``controllers.fxlms_block._fxlms_kernel``) and the plant's one-sample advance (for
:class:`plants.ResonantEHA`: ``plants._eha_kernel.advance_one_kernel``, what its
``advance`` calls) by name, so that numba caches it like the other kernels (a function
passed as an argument cannot be cached). It lives here because ``plants`` and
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

from controllers.fxlms_block import _fxlms_kernel  # noqa: E402
from plants._eha_kernel import advance_one_kernel  # noqa: E402

__all__ = ["loop_kernel_for"]


@njit(cache=True, error_model="numpy")
def _run_eha(y, y_prev, t_start, dt, phase0, omega, o, a, f, p, rtol, scale,
                bound, max_steps, k0, k1, hist, noise, has_noise, sidx, outputs, meas_out,
                wrapped, speeds, S, lo, hi, fs, jump_lim, start_thr, has_mean, last_mean,
                y_ref, y_ref_seen, sums, sums2, x, P, x_prior, row, ph, orders, i0, nper, q,
                r, u, offset, TH, mu, leak, adapt_from, shaft_mode, managed, shaft_c,
                shaft_P, sign, m0, margin, mean_limit, peak, rms, limit, cmds, clipped,
                revs_out, u_hist, off_hist, la_hist):
    """Samples ``k0 .. k1 - 1``: controller update, then the plant over the interval.
    Returns ``(n, code)``: ``n`` samples done (rows ``0 .. n - 1`` of the per-sample
    arrays); ``code`` 0: sample ``k0 + n`` is for ``step`` (or the end); 1: the plant
    failed over sample ``k0 + n`` (its controller update done, ``cmds[n]``; ``y`` is the
    state before it); 2: its outputs are not finite (written to ``outputs``)."""
    ns = meas_out.shape[1]
    meas = np.empty((1, ns))
    out = np.empty(outputs.shape[1])
    for k in range(k0, k1):
        j = k - k0
        for i in range(ns):
            meas[0, i] = hist[k, i] + noise[k, i] if has_noise else hist[k, i]
        done = _fxlms_kernel(wrapped[k:k + 1], speeds[k:k + 1], meas, S, lo, hi, fs,
                             jump_lim, start_thr, has_mean, last_mean, y_ref, y_ref_seen,
                             sums, sums2, x, P, x_prior, row, ph, orders, i0, nper, q, r, u,
                             offset, TH, mu, leak, adapt_from, shaft_mode, managed, shaft_c,
                             shaft_P, sign, m0, margin, mean_limit, peak, rms, limit,
                             cmds[j:j + 1], clipped[j:j + 1], revs_out[j:j + 1],
                             u_hist[j:j + 1], off_hist[j:j + 1], la_hist[j:j + 1])
        if done == 0:
            return j, 0
        for i in range(ns):
            meas_out[k, i] = meas[0, i]
        for i in range(y.shape[0]):
            y_prev[i] = y[i]
        status, _ = advance_one_kernel(y, t_start[k], dt, cmds[j, 0], phase0[k], omega[k], o, a, f,
                             p, rtol, scale, bound, max_steps, out)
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

"""Compiled open-loop run of a block of samples inside a longer run (block-stepped loops).

:func:`advance_block_kernel` is :func:`plants._eha_kernel.advance_many_counted` (no
counters, no FSAL reuse) whose sample ``k`` starts at ``t0 + (k0 + k) dt``: the time of
sample ``k0 + k`` of a run that starts at ``t0``, computed as the run's own time base
``t0 + arange(n) dt`` computes it. The integrator's step ends depend on the absolute
times, so a block started at ``t0 + k0 dt`` would differ from the per-sample run in the
last bits; with the run's start and the index it reproduces
:meth:`plants.ResonantEHA.advance` sample by sample bit for bit (the step size is carried
in the state, the work array and drive table are rebuilt per call from the same
parameters, as ``advance`` does).

A module of its own so that the on-disk cache of the existing kernels
(:mod:`plants._nbcache`: keyed on the sources of the defining module and its imports) is
not invalidated by it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from plants._components import _FAST, drive_displacement
from plants._eha_kernel import (
    N_OUT,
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
    integrate_interval_853,
)

__all__ = ["advance_block_kernel"]


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def advance_block_kernel(y, t0, k0, dt, commands, phase0, omega, orders, amplitudes, phases,
                         p, rtol, scale, bound, max_steps, outputs):
    """Samples ``k0 .. k0 + n - 1`` of a run started at ``t0`` [s]; ``commands``,
    ``phase0``, ``omega`` and ``outputs`` hold the block's rows only (``n`` rows).

    Returns (status, failing row or n, time reached [s], total steps), as
    :func:`plants._eha_kernel.advance_many_counted`."""
    out = np.empty(N_OUT)
    k1 = np.zeros(N_STATE)
    total = 0
    dp5 = not (0.5 < p[P_METHOD] < 1.5)
    W = _work_array(p, scale, bound)
    use_int, dc = _drive_table(orders, amplitudes, phases)
    for k in range(commands.shape[0]):
        tk = t0 + (k0 + k) * dt
        if p[P_VOLTAGE] < 0.5:
            y[S_I] = commands[k] / p[P_KT]  # torque mode: the current follows the command
        if dp5:
            status, steps, t = _interval_rows(W, use_int, dc, y, tk, dt, commands[k],
                                              phase0[k], omega[k], rtol, max_steps, out, k1,
                                              False, None)
        else:
            status, steps, t = integrate_interval_853(y, tk, dt, p, commands[k], phase0[k],
                                                      omega[k], orders, amplitudes, phases,
                                                      rtol, scale, bound, max_steps, out)
        total += steps
        if status != 0:
            return status, k, t, total
        if dp5:
            xe, xde = _interval_end_drive(W, dt, phase0[k], omega[k], dc, orders, amplitudes,
                                          phases)
        else:
            xe, xde, _ = drive_displacement(dt, phase0[k], omega[k], orders, amplitudes,
                                            phases)
        y[S_X] = xe
        y[S_XD] = xde
        for j in range(N_OUT):
            outputs[k, j] = out[j]
    return 0, commands.shape[0], t0 + (k0 + commands.shape[0]) * dt, total

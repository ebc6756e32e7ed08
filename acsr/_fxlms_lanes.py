"""FxLMS closed loops of many runs side by side on the lane kernel (:mod:`plants._eha_lanes`).

Why
---
FxLMS adapts every sample, so its plant cannot run a block ahead of the controller
(:mod:`controllers.fxlms_block`): per run, the compiled loop (:mod:`acsr._fxlms_loop`)
alternates the controller's per-sample update with the scalar plant's one-sample
Dormand-Prince advance (~3.6 us a sample, most of the loop). The lane kernel does the same
plant work for :data:`~plants._eha_lanes.NL` plants at once (~1.75 us a plant-sample in
HHC's block runs). Here the runs of a sweep batch that share a drive (so one drive Taylor
table serves them all: :func:`plants._eha_lanes.drive_taylor_table`) advance their plants
together, lane ``l`` = run ``l``, one sample at a time: each live lane's controller update
(:func:`controllers.fxlms_block._fxlms_sample`, inlined, the per-run loop's code) gives
its command, every live lane starts that sample interval
(:func:`plants._eha_lanes._lane_start`) and the step loop (the trial step of
:func:`plants._eha_lanes._block_steps`, :func:`plants._eha_lanes._trial_round`: the same
function, without the pool: a lane keeps its run) runs until every lane has finished
the interval; then the outputs go to each run's arrays and the next
sample begins. Lanes finishing an interval early wait for the slowest (the sync loss,
counted in ``counts``).

A lane leaves the loop where the per-run loop would return (:func:`acsr._fxlms_loop._run_eha`'s
codes, with the same state): 0 a sample ``step`` treats otherwise (or its end sample),
1 the plant failed over the sample (state before it), 2 non-finite outputs, 3 a
revolution sample whose first half is done. The call returns when every lane has left,
or -- when fewer than ``keep`` lanes are left after a sample (runs whose revolutions fall
on different samples) -- with the rest paused (code 4: nothing done for their next
sample; the run asks again). The per-lane arithmetic is the per-run loop's: the
controller code is the same function, the lane integrator equals the scalar one bit for
bit (``tests/test_eha_lanes.py``), so each run's result equals its own compiled loop's
and the per-sample loop's (``tests/test_fxlms_lanes.py``).

The dispatcher is :class:`acsr._fxlms_batch.FxLMSLanes` (in a module of its own, so
that an edit there does not recompile this one's kernels).
"""

from __future__ import annotations

import math
import os

import numpy as np

from acsr import nbcache

# keyed on its transitive imports, as acsr._fxlms_loop (same registration)
nbcache.register_root(os.path.dirname(__file__), "_acsr_compiled_loops")

from numba import literally, njit  # noqa: E402  (after the cache locator is registered)

from controllers.fxlms_block import _fxlms_sample  # noqa: E402
from plants._eha_kernel import (  # noqa: E402
    N_OUT,
    N_STATE,
    P_METHOD,
    P_RIGID,
    P_VOLTAGE,
    _n_error_states,
)
from plants._eha_lanes import (  # noqa: E402
    L_ACPT,
    L_DONE,
    L_K0,
    L_K1,
    L_STEPS,
    L_TEND,
    L_TT,
    L_U,
    L_Y,
    N_LROWS,
    NL,
    _drive_eval,
    _lane_end_drive,
    _lane_load,
    _lane_outputs,
    _lane_start,
    _rhs_block,
    _trial_round,
)

__all__ = ["lanes_loop"]


@njit(cache=True, error_model="numpy")
def _interval(V, fail, max_st, dpad, half, rtol, rigid, locate, n_act, n, volt, counts,
              out1):
    """Every lane with ``L_DONE`` 0 (its interval started, :func:`_lane_start`) through
    its sample interval: :func:`plants._eha_lanes._block_steps`' step loop (its trial
    step :func:`plants._eha_lanes._trial_round`, the same function), minus the pool. A
    lane that completes its interval is set done (state, carried step size and
    interval-end drive in rows L_Y, outputs from the last right-hand side left in V for
    :func:`_lane_outputs`); a failing lane is set done with ``fail[l]`` its code.
    ``counts[0]`` += lane-trials of live lanes, ``counts[1]`` += lane slots of the lanes
    in the interval."""
    literally(n)
    literally(volt)
    n_in = 0
    for l in range(NL):
        if V[L_DONE * NL + l] < 0.5:
            n_in += 1
    # derivative at the interval start (all lanes' rows; the started ones copy theirs)
    for l in range(NL):
        V[L_U * NL + l] = -half
    _drive_eval(V, dpad, False)
    _rhs_block(V, 0, volt, rigid, rtol)
    for l in range(NL):
        if V[L_DONE * NL + l] < 0.5:
            for j in range(n):
                V[(L_K1 + j) * NL + l] = V[(L_K0 + j) * NL + l]
    while True:
        active = 0
        for l in range(NL):
            if V[L_DONE * NL + l] < 0.5 and V[L_STEPS * NL + l] >= max_st:
                fail[l] = 4
                V[L_DONE * NL + l] = 1.0
            if V[L_DONE * NL + l] < 0.5:
                active += 1
        if active == 0:
            return
        counts[0] += active
        counts[1] += n_in
        n_end, _ = _trial_round(V, fail, half, dpad, rigid, rtol, locate, n_act, n, volt)
        for l in range(NL if n_end > 0 else 0):
            if V[L_ACPT * NL + l] > 0.5 and not (V[L_TT * NL + l] < V[L_TEND * NL + l]):
                _lane_outputs(V, l, out1, l, 0)
                _lane_end_drive(V, l, half, dpad)
                V[L_STEPS * NL + l] = 0.0
                V[L_DONE * NL + l] = 1.0


@njit(cache=True, error_model="numpy")
def _lane_leave(V, l, Y, live, done, code, j, c):
    """Lane ``l`` leaves the loop after ``j`` samples with code ``c``; its state (rows
    L_Y) to ``Y[l]``."""
    live[l] = False
    done[l] = j
    code[l] = c
    V[L_DONE * NL + l] = 1.0
    for i in range(N_STATE):
        Y[l, i] = V[(L_Y + i) * NL + l]


@njit(cache=True, error_model="numpy")
def lanes_loop(lanes, n_lanes, k0, k1, t0, dt, phase0, omega, taylor, dpad, Y, P2, SC2, BD2,
               rtol, max_steps, keep, commands, done, code, counts):
    """Runs ``0 .. n_lanes - 1`` of ``lanes`` (a tuple of :data:`NL` per-run tuples,
    :meth:`controllers.fxlms_block.FxLMSBlockStepper.lane_args`; padded with copies of the
    first, never touched) from their samples ``k0[l]`` towards ``k1[l]`` (module
    docstring). ``Y`` (NL, N_STATE): states in / out; ``P2``, ``SC2``, ``BD2``: the plants'
    parameter vectors, error scales and bounds (NL rows, ``sample_kernel()``'s); the run's
    time base ``t0 + k dt`` [s], drive ``phase0``, ``omega`` [rad, rad/s] per sample and
    its Taylor table ``taylor`` at degree ``dpad`` (:func:`plants._eha_lanes._drive_bucket`);
    ``commands`` (NL, >= max k1): work space. Out: per lane ``done[l]`` samples done and
    ``code[l]``; ``counts`` += (lane-trials, lane slots of the intervals, samples)."""
    # torque mode only (the motor's ideal current loop, seven states): FxLMS's sweeps run
    # it; a voltage-mode plant (eight states) runs its own compiled loop
    # (acsr._fxlms_batch), and compiling its specialisation here too lengthened this
    # kernel's first compilation by half again for a path no sweep took (measured:
    # docs/performance.md, 2026-12-18, morning, the lead's section)
    if P2[0, P_VOLTAGE] > 0.5:
        raise ValueError("acsr._fxlms_lanes.lanes_loop: voltage-mode plants are not "
                         "taken (acsr._fxlms_batch runs them on their own loop)")
    V = np.zeros(N_LROWS * NL)
    for l in range(NL):
        _lane_load(V, l, l if l < n_lanes else 0, Y, P2, SC2, BD2)
        V[L_DONE * NL + l] = 1.0
    _lanes_samples(V, lanes, n_lanes, k0, k1, t0, dt, phase0, omega, taylor, dpad, Y, P2,
                   rtol, max_steps, keep, commands, done, code, counts, 7, 7, False)


@njit(cache=True, error_model="numpy")
def _lanes_samples(V, lanes, n_lanes, k0, k1, t0, dt, phase0, omega, taylor, dpad, Y, P2,
                   rtol, max_steps, keep, commands, done, code, counts, n, n_err, volt):
    """The sample loop of :func:`lanes_loop`, specialised on the state count and motor
    mode (compile-time literals, as ``_block_steps``; :func:`lanes_loop` compiles the
    torque mode's)."""
    literally(n)
    literally(n_err)
    literally(volt)
    rigid = P2[0, P_RIGID] > 0.5
    locate = P2[0, P_METHOD] < 0.5
    n_act = _n_error_states(n_err, False, volt)
    half = 0.5 * dt
    max_st = float(max_steps)
    live = np.zeros(NL, dtype=np.bool_)
    kk = np.zeros(NL, dtype=np.int64)
    fail = np.zeros(NL, dtype=np.int64)
    y_prev = np.empty((NL, N_STATE))
    out1 = np.empty((NL, 1, N_OUT))
    n_live = 0
    for l in range(n_lanes):
        kk[l] = k0[l]
        done[l] = 0
        code[l] = 0
        if k0[l] < k1[l]:
            live[l] = True
            n_live += 1
    first = True
    while n_live > 0:
        if not first and n_live < keep:  # the rest pause (their next sample not begun)
            for l in range(n_lanes):
                if live[l]:
                    _lane_leave(V, l, Y, live, done, code, kk[l] - k0[l], 4)
            return
        first = False
        # -- each live lane's controller update of its sample, then its interval start
        started = 0
        for l in range(n_lanes):
            if not live[l]:
                continue
            (hist, noise, has_noise, sidx, outputs, meas_out, wrapped, speeds, screen, ctl,
             rows, cout, meas, resume) = lanes[l]
            k = kk[l]
            j = k - k0[l]
            res = resume and k == k0[l]
            ns = meas_out.shape[1]
            if not res:
                for i in range(ns):
                    meas[0, i] = hist[k, i] + noise[k, i] if has_noise else hist[k, i]
            got = _fxlms_sample(wrapped[k], speeds[k], meas, 0, screen, ctl, rows, j, cout,
                                res)
            if got == 0:
                _lane_leave(V, l, Y, live, done, code, j, 0)
                n_live -= 1
                continue
            if not res:
                for i in range(ns):
                    meas_out[k, i] = meas[0, i]
            if got == 2:
                _lane_leave(V, l, Y, live, done, code, j, 3)
                n_live -= 1
                continue
            cmd = rows[0][j, 0]
            ok = (math.isfinite(cmd) and math.isfinite(t0 + k * dt)
                  and math.isfinite(phase0[k]) and math.isfinite(omega[k]))
            for i in range(N_STATE):
                v = V[(L_Y + i) * NL + l]
                y_prev[l, i] = v
                ok = ok and math.isfinite(v)
            if not ok:  # advance_one_kernel's status 5: the run reruns it to raise
                _lane_leave(V, l, Y, live, done, code, j, 1)
                n_live -= 1
                continue
            commands[l, k] = cmd
            _lane_start(V, l, l, k, t0, dt, commands, taylor, not volt)
            V[L_DONE * NL + l] = 0.0
            fail[l] = 0
            started += 1
        if started == 0:
            continue
        counts[2] += started
        _interval(V, fail, max_st, dpad, half, rtol, rigid, locate, n_act, n, volt, counts,
                  out1)
        # -- the interval's end: outputs and the next sample's measurement, or the failure
        for l in range(n_lanes):
            if not live[l]:
                continue
            k = kk[l]
            j = k - k0[l]
            if fail[l] != 0:  # state before the sample; the run reruns it to raise
                for i in range(N_STATE):
                    V[(L_Y + i) * NL + l] = y_prev[l, i]
                _lane_leave(V, l, Y, live, done, code, j, 1)
                n_live -= 1
                continue
            hist, sidx, outputs = lanes[l][0], lanes[l][3], lanes[l][4]
            tot = 0.0
            for i in range(outputs.shape[1]):
                outputs[k, i] = out1[l, 0, i]
                tot += out1[l, 0, i]
            if not math.isfinite(tot):
                _lane_leave(V, l, Y, live, done, code, j, 2)
                n_live -= 1
                continue
            for i in range(sidx.shape[0]):
                hist[k + 1, i] = out1[l, 0, sidx[i]]
            kk[l] = k + 1
            if k + 1 >= k1[l]:
                _lane_leave(V, l, Y, live, done, code, j + 1, 0)
                n_live -= 1

"""Lane-parallel (SIMD) form of :mod:`plants._eha_kernel`'s Dormand-Prince 5(4) integrator
for batches of enclosed-circuit plants: :data:`NL` plants advance together, each with its
own step size, time and sample interval, and every arithmetic loop over the lanes is one
that LLVM vectorises.

Why a lane form
---------------
One plant's integration is a chain of dependent stages, so a single plant cannot fill the
vector registers; independent plants can, when each quantity's lanes sit side by side in
one flat array at compile-time offsets (the same code on a 2-D array with run-time strides
does not vectorise: "too many memory checks needed").

One definition, the same numbers bit for bit
--------------------------------------------
The physics is :func:`plants._eha_rhs.eha_rates` (called per lane with the parameters read
at stride :data:`NL`), the stage sums and the error combination are
:mod:`plants._tableau`'s, the kink location :func:`plants._eha_rhs.eha_kink_core`, the
error-norm kinds :func:`plants._eha_kernel.norm_kind`, and every step-control decision is
the scalar stepper's own function from :mod:`plants._dp5`: ``start_size``, ``min_step``,
``end_tolerance``, ``trial_size``, ``error_ratio_sq``, ``error_norm``, ``kink_cut``,
``step_accepted``, ``pi_factor``, ``accepted_step``, ``rejected_step``,
``nonfinite_step``, ``state_ok`` / ``state_status`` (written as selects, so that
inlined into a loop over the lanes they vectorise). A rule changed there changes both
kernels; this module adds only the arrangement of those calls over the lanes. Each lane
therefore performs exactly the scalar kernel's operations in the same order (strict
IEEE, no fast-math; drive polynomials zero-padded to a common degree, which changes no
bit of a Horner sum).
``tests/test_eha_lanes.py`` asserts that a lane batch equals
:func:`plants._eha_kernel.advance_many_kernel` run per plant, bit for bit, in torque and
voltage mode, split and rigid shaft, kinks located and straddled, on a speed ramp and
through the cavitation floor. What is lane-specific is only the arrangement: the
pressures' cavitation floor in a pass of its own (its exp/log1p branch is rare), the stage
states summed inside the right-hand side's loops, the error norm's sum of squares at the
step-end evaluation, and the rare per-lane branches (kink roots, rejections, failures,
interval ends) outside the vector loops.

Scope: enclosed circuit, Dormand-Prince 5(4) with or without kink location, torque or
voltage mode, split or rigid shaft, drives slow enough for the per-interval Taylor
polynomial (``_drive_degree >= 0``), no energy bookkeeping; everything else (refeeding
circuit, DOP853, energy accumulators, very fast drives) runs on the scalar kernel
(:func:`lanes_supported` says which). The loop is compiled for the two state counts the
scope has (7: torque mode, 8: voltage mode; seven right-hand-side specialisations each,
a long first compilation), then cached (keyed on every source it compiles in:
:mod:`acsr.nbcache`).

Scheduling: the blocks' lanes share one pool of the batch's plants in segments of
:data:`SEGMENT_SAMPLES` samples, a free lane claiming (atomically) the ready plant with the
most remaining work by its own record so far (:func:`_pick`). Plants differ in cost, and
whole plants dealt round-robin left a block's last lanes running its slowest plants alone;
one pool for all blocks also lets a block on a slower core take fewer plants.

Layout: ``V[row * NL + lane]``, rows ``L_*`` below. The per-lane helpers (``_lane_*``,
``_check_lane``) are inlined into the loop (``inline="always"``: a compiled call that
passes ``V`` costs a call and an atomic reference count); the vectorised block functions
stay calls.
"""

from __future__ import annotations

import math

import numpy as np
from numba import literally, njit, prange, types
from numba.core import cgutils
from numba.extending import intrinsic

from plants._components import _FAST, smooth_floor
from plants._dp5 import (
    NORM_ABS,
    NORM_REL,
    Q32_FLOOR,
    Q128_FLOOR,
    accepted_step,
    end_tolerance,
    error_norm,
    error_ratio_sq,
    kink_cut,
    min_step,
    nonfinite_step,
    rejected_step,
    start_size,
    state_ok,
    state_status,
    step_accepted,
    trial_size,
)
from plants._eha_kernel import (
    DRIVE_MAX_DEGREE,
    N_ERR,
    N_PARAM,
    N_ROWS,
    N_STATE,
    N_WIDTH,
    P_FC_GRAD,
    P_FC_NEG,
    P_FC_POS,
    P_FP,
    P_KT,
    P_METHOD,
    P_NINT,
    P_PV,
    P_PW,
    P_REFEED,
    P_RIGID,
    P_VOLTAGE,
    R_DX,
    R_DXD,
    S_H,
    S_I,
    S_S1,
    S_S2,
    S_SAC,
    S_THM,
    S_THP,
    S_WM,
    S_WP,
    S_X,
    S_XD,
    _drive_table,
    _drive_taylor,
    _n_error_states,
    _pi_factor,
)
from plants._eha_rhs import eha_kink_core, eha_rates
from plants._tableau import DP5_C2 as C2
from plants._tableau import DP5_C3 as C3
from plants._tableau import DP5_C4 as C4
from plants._tableau import DP5_C5 as C5
from plants._tableau import (
    dp5_error,
    dp5_solution,
    dp5_stage2,
    dp5_stage3,
    dp5_stage4,
    dp5_stage5,
    dp5_stage6,
)

#: plants per lane block: sixteen doubles, four AVX2 registers a row (each latency-bound
#: chain -- the PI controller's square roots, the drive's Horner sums -- serves twice the
#: plants of 8 lanes; 32 lanes were slower than 16: docs/performance.md)
NL = 16
#: a plant yields its lane at every SEGMENT_SAMPLES-th sample, and the lane goes to the
#: ready plant with the most remaining work (:func:`_pick`). Plants run at different costs,
#: so whole plants dealt in queue order left a block's last lanes running alone; segments
#: of this length keep the lanes busy to the end (docs/performance.md)
SEGMENT_SAMPLES = 250
N_DRIVE = DRIVE_MAX_DEGREE + 1

# ---- rows of the lane block (each row NL doubles) ------------------------------------
L_Y = 0                        # state at the step start
L_YN = L_Y + N_STATE           # state at the step end (the stage states live in
                               # _rhs_block's loops)
L_K = L_YN + N_STATE           # L_K + s * N_STATE: stage derivative s = 0..6
L_K1, L_K2, L_K3, L_K4, L_K5, L_K6, L_K7 = (L_K + s * N_STATE for s in range(7))
L_K0 = L_K + 7 * N_STATE       # derivative at an interval start (copied to stage 0)
L_P = L_K0 + N_STATE           # parameter vector
L_SC = L_P + N_PARAM           # error scales
L_BD = L_SC + N_ERR            # divergence bounds
L_PR = L_BD + N_ERR           # p1, p2, p_acc after the cavitation floor
L_X = L_PR + 3                 # L_X + s: drive x [m] at evaluation s (0 interval start,
                               # 1..5 stages 2..6 / 7)
L_XD = L_X + 6                 # ... and x_dot [m/s]
L_U = L_XD + 6                 # L_U + s: drive polynomial argument of evaluation s [s]
L_CMD = L_U + 6                # command [N m]
L_IREF = L_CMD + 1             # command / K_t [A]
L_H = L_IREF + 1               # trial step [s]
L_T = L_H + 1                  # L_T + k: i, p_elec, e, t_sh, t_pump, w_p, F_net, Q_1f of
                               # the last step-end rhs (read by _lane_outputs)
L_ERR = L_T + 8               # error norm (its sum of squares before _error_norms)
L_FAC = L_ERR + 1              # PI growth factor if accepted (_pi_factor)
L_Q32 = L_FAC + 1              # remembered error of the PI controller, 1/32 power
L_Q128 = L_Q32 + 1             # ... and 1/128 power
L_Q32N = L_Q128 + 1            # the values to remember if the step is accepted
L_Q128N = L_Q32N + 1
L_KINK = L_Q128N + 1           # > 0: the trial step crosses a kink candidate
L_ACPT = L_KINK + 1            # 1.0: the lane's trial step is accepted
L_BAD = L_ACPT + 1             # > 0: the accepted state fails _check_rows
# per-lane bookkeeping of _dp5_rows (flags as 0.0 / 1.0)
L_TT = L_BAD + 1               # time reached [s]
L_TK = L_TT + 1                # start of the lane's sample interval [s]
L_TEND = L_TK + 1              # its end [s]
L_HH = L_TEND + 1              # step size carried to the next trial [s]
L_HMIN = L_HH + 1              # smallest step [s]
L_TOL = L_HMIN + 1             # end-of-interval tolerance [s]
L_DONE = L_TOL + 1             # lane finished (all samples, a failure, or padding)
L_CUT = L_DONE + 1             # this trial is a redo that ends on a located kink
L_CUTP = L_CUT + 1             # a kink cut is pending (the next trial is its redo)
L_LAST = L_CUTP + 1            # the trial ends the sample interval
L_SHORT = L_LAST + 1           # the trial was shortened (interval end or kink)
L_SKIP = L_SHORT + 1           # the trial was abandoned (kink cut) or needs scalar care
L_STEPS = L_SKIP + 1           # trial steps in the current interval (max_steps)
L_DX = L_STEPS + 1               # L_DX + j: Taylor coefficient j of x (zero-padded)
L_DXD = L_DX + N_DRIVE         # ... of x_dot
N_LROWS = L_DXD + N_DRIVE


def lanes_supported(params: np.ndarray, degrees: np.ndarray) -> str:
    """'' if every plant of the batch (rows of ``params``) and interval (drive polynomial
    degrees ``degrees``) can run on the lanes, else the reason it cannot."""
    p = np.atleast_2d(params)
    if np.any(p[:, P_REFEED] > 0.5):
        return "refeeding circuit (check valves are scalar-only)"
    if np.any((p[:, P_METHOD] > 0.5) & (p[:, P_METHOD] < 1.5)):
        return "Dormand-Prince 8(5,3) method"
    if np.any(p[:, P_NINT] > N_ERR):
        return "energy bookkeeping (each variant of the lane loop is another compilation)"
    for idx in (P_VOLTAGE, P_RIGID, P_NINT, P_METHOD):
        if np.unique(p[:, idx]).size > 1:
            return "plants differ in motor mode, shaft model, integrated states or method"
    if np.any(np.asarray(degrees) < 0):
        return "drive too fast for the per-interval Taylor polynomial"
    return ""


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _stage_value(V, l, j, s):
    """State ``j`` of lane ``l`` at stage ``s`` (2..6; 7: the step end), the scalar
    kernel's stage sum term by term, with the lane's trial step from row L_H."""
    h = V[L_H * NL + l]
    y = V[(L_Y + j) * NL + l]
    if s == 2:
        return dp5_stage2(y, h, V[(L_K1 + j) * NL + l])
    elif s == 3:
        return dp5_stage3(y, h, V[(L_K1 + j) * NL + l], V[(L_K2 + j) * NL + l])
    elif s == 4:
        return dp5_stage4(y, h, V[(L_K1 + j) * NL + l], V[(L_K2 + j) * NL + l],
                          V[(L_K3 + j) * NL + l])
    elif s == 5:
        return dp5_stage5(y, h, V[(L_K1 + j) * NL + l], V[(L_K2 + j) * NL + l],
                          V[(L_K3 + j) * NL + l], V[(L_K4 + j) * NL + l])
    elif s == 6:
        return dp5_stage6(y, h, V[(L_K1 + j) * NL + l], V[(L_K2 + j) * NL + l],
                          V[(L_K3 + j) * NL + l], V[(L_K4 + j) * NL + l],
                          V[(L_K5 + j) * NL + l])
    return dp5_solution(y, h, V[(L_K1 + j) * NL + l], V[(L_K3 + j) * NL + l],
                        V[(L_K4 + j) * NL + l], V[(L_K5 + j) * NL + l],
                        V[(L_K6 + j) * NL + l])


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _lane_state(V, l, j, s):
    """State ``j`` of lane ``l``: the step start (rows L_Y, s = 0) or stage ``s``
    (:func:`_stage_value`, stored in rows L_YN when s = 7: the step end that the error
    norm and the checks read)."""
    if s == 0:
        return V[(L_Y + j) * NL + l]
    v = _stage_value(V, l, j, s)
    if s == 7:
        V[(L_YN + j) * NL + l] = v
    return v


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _rhs_block(V, s, volt, rigid, rtol):
    """:func:`plants._eha_rhs.eha_rates` for the enclosed circuit on all lanes, at the
    step start (``s`` = 0, rows L_Y) or at stage ``s`` = 2..7, whose state is summed in
    place from the stage derivatives (:func:`_stage_value`; the step end, s = 7, is also
    stored in rows L_YN; summed in the right-hand side's own loops instead of in a pass
    that stores it for them to reload: faster, same bits). The stage's derivative goes to
    rows L_K0 (s = 0, an interval start) or L_K1 + (s - 1) * N_STATE, its drive is
    evaluation 0 or s - 1 (rows L_X, L_XD; the step end shares stage 6's); the
    intermediates (rows L_T, read by :func:`_lane_outputs`) and the error norm's sum of
    squares (row L_ERR, finished by :func:`_error_norms`) only at the step end (with
    ``rtol``); no energy bookkeeping
    (scalar kernel only).
    Compiled once per stage with ``s`` a literal (``numba.literally``): with
    constant offsets LLVM can tell the streams apart and vectorises the lane loops
    (inlined or with run-time rows it does not)."""
    literally(s)
    rdy = L_K0 if s == 0 else L_K1 + (s - 1) * N_STATE  # derivative rows
    rx = 0 if s == 0 else min(s - 1, 5)  # drive evaluation
    keep = s == 7  # the step end
    # -- pressures with the smooth cavitation floor: the exp/log1p branch is taken rarely,
    # so it runs as a scalar loop only when some lane needs it
    need = 0
    for l in range(NL):
        pv = V[(L_P + P_PV) * NL + l]
        pw = V[(L_P + P_PW) * NL + l]
        s1 = _lane_state(V, l, S_S1, s)
        s2 = _lane_state(V, l, S_S2, s)
        sac = _lane_state(V, l, S_SAC, s)
        V[L_PR * NL + l] = s1  # the raw values, floored below where needed
        V[(L_PR + 1) * NL + l] = s2
        V[(L_PR + 2) * NL + l] = sac
        lowest = min(s1, min(s2, sac))
        # smooth_floor returns s itself when width <= 0 or s - floor > 40 width
        done = V[L_DONE * NL + l] > 0.5  # a finished lane's state is never read again
        need += 0 if done | (pw <= 0.0) | (lowest - pv > 40.0 * pw) else 1
    if need > 0:
        for l in range(NL):
            pv = V[(L_P + P_PV) * NL + l]
            pw = V[(L_P + P_PW) * NL + l]
            V[L_PR * NL + l] = smooth_floor(V[L_PR * NL + l], pv, pw)[0]
            V[(L_PR + 1) * NL + l] = smooth_floor(V[(L_PR + 1) * NL + l], pv, pw)[0]
            V[(L_PR + 2) * NL + l] = smooth_floor(V[(L_PR + 2) * NL + l], pv, pw)[0]
    for l in range(NL):
        x = V[(L_X + rx) * NL + l]
        xd = V[(L_XD + rx) * NL + l]
        p1 = V[L_PR * NL + l]
        p2 = V[(L_PR + 1) * NL + l]
        pac = V[(L_PR + 2) * NL + l]
        wm = _lane_state(V, l, S_WM, s)
        # a rigid shaft reads no angles and no pump speed (except to store the step end)
        thm = _lane_state(V, l, S_THM, s) if (s == 7 or not rigid) else 0.0
        thp = _lane_state(V, l, S_THP, s) if (s == 7 or not rigid) else 0.0
        wp_y = _lane_state(V, l, S_WP, s) if (s == 7 or not rigid) else 0.0
        i_ref = V[L_IREF * NL + l]  # command / kt, once per interval (_lane_start)
        i = _lane_state(V, l, S_I, s) if volt else i_ref
        (dthm, dwm, dthp, dwp, ds1, ds2, ds_ac, di, f_net, p_elec, e, t_sh, t_pump, wp, q1f,
         _, _, _, _) = eha_rates(V, L_P * NL + l, NL, volt, rigid, thm, wm, thp, wp_y, p1,
                                 p2, pac, i, i_ref, x, xd, 0.0, 0.0)  # enclosed circuit
        V[(rdy + S_THM) * NL + l] = dthm
        V[(rdy + S_WM) * NL + l] = dwm
        V[(rdy + S_THP) * NL + l] = dthp
        V[(rdy + S_WP) * NL + l] = dwp
        V[(rdy + S_S1) * NL + l] = ds1
        V[(rdy + S_S2) * NL + l] = ds2
        V[(rdy + S_SAC) * NL + l] = ds_ac
        if volt:
            V[(rdy + S_I) * NL + l] = di
        if not keep:
            continue  # nobody reads this evaluation's intermediates
        V[L_T * NL + l] = i
        V[(L_T + 1) * NL + l] = p_elec
        V[(L_T + 2) * NL + l] = e
        V[(L_T + 3) * NL + l] = t_sh
        V[(L_T + 4) * NL + l] = t_pump
        V[(L_T + 5) * NL + l] = wp
        V[(L_T + 6) * NL + l] = f_net
        V[(L_T + 7) * NL + l] = q1f
        # the error norm's sum of squares over the scalar kernel's states (the enclosed
        # circuit has no check-valve states, the winding current only in voltage mode),
        # in its order: here, where the step end's derivative has just been computed,
        # rather than in a pass of its own (faster, same bits)
        h = V[L_H * NL + l]
        acc = 0.0
        for j in range(8 if volt else 7):
            # the kind by norm_kind's rule: the loop runs over the integrated states
            # only, and in the enclosed circuit every one of them is in the norm (the
            # winding current is integrated only in voltage mode), so the kind is ABS for
            # the two angle states (angle_state) and REL otherwise. Written out with the
            # layout's constants rather than called: calling norm_kind or angle_state
            # here, or reading a kind per lane, kept LLVM from folding it and cost this
            # loop its vector form (A/B in docs/performance.md); tests/test_eha_lanes.py
            # checks the rule agrees.
            kind = NORM_ABS if (j == S_THM or j == S_THP) else NORM_REL
            e = dp5_error(h, V[(L_K1 + j) * NL + l], V[(L_K3 + j) * NL + l],
                          V[(L_K4 + j) * NL + l], V[(L_K5 + j) * NL + l],
                          V[(L_K6 + j) * NL + l], V[(L_K7 + j) * NL + l])
            acc += error_ratio_sq(kind, e, rtol, V[(L_SC + j) * NL + l],
                                  V[(L_Y + j) * NL + l], V[(L_YN + j) * NL + l])
        V[L_ERR * NL + l] = acc


#: the degrees the drive polynomials are evaluated at: each run uses the smallest one at
#: or above its highest interval degree (the coefficients above that are zero, and leading
#: zeros change no bit of a Horner sum); the default 20 Hz drive has degree 10, so it
#: evaluates 11 coefficients instead of the table's 17
D_BUCKETS = (8, 10, 12, DRIVE_MAX_DEGREE)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _drive_bucket(taylor):
    """The smallest of :data:`D_BUCKETS` at or above the highest degree with a nonzero
    coefficient in ``taylor`` (:func:`drive_taylor_table`)."""
    top = 0
    for k in range(taylor.shape[0]):
        for j in range(N_DRIVE - 1, top, -1):
            if taylor[k, 0, j] != 0.0 or taylor[k, 1, j] != 0.0:
                top = j
                break
    for d in D_BUCKETS:
        if d >= top:
            return d
    return DRIVE_MAX_DEGREE


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _lane_drive(V, l, u, d):
    """Drive x [m], x_dot [m/s] of lane ``l`` at ``u``: the Horner sums of
    :func:`plants._eha_kernel._drive_poly` from degree ``d`` (>= every interval's degree:
    :func:`_drive_bucket`; the leading zeros change no bit)."""
    x = V[(L_DX + d) * NL + l]
    for j in range(d - 1, -1, -1):
        x = x * u + V[(L_DX + j) * NL + l]
    xd = V[(L_DXD + d - 1) * NL + l]
    for j in range(d - 2, -1, -1):
        xd = xd * u + V[(L_DXD + j) * NL + l]
    return x, xd


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _drive(V, d, stages):
    """:func:`_lane_drive` of every lane from degree ``d`` (a compile-time literal: constant
    trip counts, the loop over the lanes vectorises): with ``stages`` at the five later
    stage arguments (rows L_U + 1 .. 5) at once, ten independent Horner chains per lane as
    in ``_drive_poly_stages``, into rows L_X + 1 .. 5, L_XD + 1 .. 5; else at the interval
    start (row L_U) into rows L_X, L_XD."""
    literally(d)
    if not stages:
        for l in range(NL):
            x, xd = _lane_drive(V, l, V[L_U * NL + l], d)  # inlined: the loop vectorises
            V[L_X * NL + l] = x
            V[L_XD * NL + l] = xd
        return
    for l in range(NL):
        u1 = V[(L_U + 1) * NL + l]
        u2 = V[(L_U + 2) * NL + l]
        u3 = V[(L_U + 3) * NL + l]
        u4 = V[(L_U + 4) * NL + l]
        u5 = V[(L_U + 5) * NL + l]
        c = V[(L_DX + d) * NL + l]
        x1 = x2 = x3 = x4 = x5 = c
        for j in range(d - 1, -1, -1):
            c = V[(L_DX + j) * NL + l]
            x1 = x1 * u1 + c
            x2 = x2 * u2 + c
            x3 = x3 * u3 + c
            x4 = x4 * u4 + c
            x5 = x5 * u5 + c
        c = V[(L_DXD + d - 1) * NL + l]
        d1 = d2 = d3 = d4 = d5 = c
        for j in range(d - 2, -1, -1):
            c = V[(L_DXD + j) * NL + l]
            d1 = d1 * u1 + c
            d2 = d2 * u2 + c
            d3 = d3 * u3 + c
            d4 = d4 * u4 + c
            d5 = d5 * u5 + c
        V[(L_X + 1) * NL + l] = x1
        V[(L_X + 2) * NL + l] = x2
        V[(L_X + 3) * NL + l] = x3
        V[(L_X + 4) * NL + l] = x4
        V[(L_X + 5) * NL + l] = x5
        V[(L_XD + 1) * NL + l] = d1
        V[(L_XD + 2) * NL + l] = d2
        V[(L_XD + 3) * NL + l] = d3
        V[(L_XD + 4) * NL + l] = d4
        V[(L_XD + 5) * NL + l] = d5


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _drive_eval(V, d, stages):
    """:func:`_drive` at the bucket ``d``, a run-time value here: one predictable branch
    per call to the function compiled with that bucket as its literal."""
    if d == D_BUCKETS[0]:
        _drive(V, D_BUCKETS[0], stages)
    elif d == D_BUCKETS[1]:
        _drive(V, D_BUCKETS[1], stages)
    elif d == D_BUCKETS[2]:
        _drive(V, D_BUCKETS[2], stages)
    else:
        _drive(V, D_BUCKETS[3], stages)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _lane_kink_fraction(V, l, h, rigid):
    """:func:`plants._eha_rhs.eha_kink_fraction` for lane ``l``."""
    jw = S_WM if rigid else S_WP
    return eha_kink_core(
        h, rigid, V[(L_P + P_FP) * NL + l], V[(L_P + P_FC_POS) * NL + l],
        V[(L_P + P_FC_NEG) * NL + l], V[(L_P + P_FC_GRAD) * NL + l],
        V[(L_Y + S_THM) * NL + l] - V[(L_Y + S_THP) * NL + l],
        V[(L_YN + S_THM) * NL + l] - V[(L_YN + S_THP) * NL + l],
        V[(L_K1 + S_THM) * NL + l] - V[(L_K1 + S_THP) * NL + l],
        V[(L_K7 + S_THM) * NL + l] - V[(L_K7 + S_THP) * NL + l],
        V[(L_Y + jw) * NL + l], V[(L_YN + jw) * NL + l], V[(L_K1 + jw) * NL + l],
        V[(L_K7 + jw) * NL + l])


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _kink_candidates(V, rigid):
    """Row L_KINK: > 0 where the trial step crosses one of ``_kink_fraction``'s switching
    surfaces (only those lanes need the scalar root search; elsewhere it returns 2.0)."""
    jw = S_WM if rigid else S_WP
    count = 0
    for l in range(NL):
        fp = V[(L_P + P_FP) * NL + l]
        g0 = V[(L_Y + S_THM) * NL + l] - V[(L_Y + S_THP) * NL + l]
        g1 = V[(L_YN + S_THM) * NL + l] - V[(L_YN + S_THP) * NL + l]
        play = (not rigid) & (fp > 0.0) & ((((g0 - fp) > 0.0) != ((g1 - fp) > 0.0))
                                          | (((g0 + fp) > 0.0) != ((g1 + fp) > 0.0)))
        fc_pos = V[(L_P + P_FC_POS) * NL + l]
        fc_neg = V[(L_P + P_FC_NEG) * NL + l]
        c = V[(L_P + P_FC_GRAD) * NL + l]
        f0 = c * V[(L_Y + jw) * NL + l]
        f1 = c * V[(L_YN + jw) * NL + l]
        fric = ((fc_pos > 0.0) | (fc_neg > 0.0)) & (
            (((f0 - fc_pos) > 0.0) != ((f1 - fc_pos) > 0.0))
            | (((f0 + fc_neg) > 0.0) != ((f1 + fc_neg) > 0.0)))
        V[L_KINK * NL + l] = 1.0 if (play | fric) else 0.0
        count += 1 if (play | fric) else 0
    return count


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _error_norms(V, n_act):
    """Rows L_ERR (the scalar kernel's RMS error norm, from the sum of squares the
    step-end :func:`_rhs_block` left there) and L_FAC (:func:`plants._eha_kernel._pi_factor`
    with the lane's remembered error; rows L_Q32N, L_Q128N what to remember if
    accepted)."""
    for l in range(NL):
        err = error_norm(V[L_ERR * NL + l], n_act)
        V[L_ERR * NL + l] = err
        fac, q32, q128 = _pi_factor(err, V[L_Q32 * NL + l], V[L_Q128 * NL + l])
        V[L_FAC * NL + l] = fac
        V[L_Q32N * NL + l] = q32
        V[L_Q128N * NL + l] = q128


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _accept_advance(V, n):
    """Accepted lanes (row L_ACPT): state <- step end, first stage <- last (FSAL); an
    accepted state that fails ``_check_rows`` (non-finite or beyond the bound) is marked
    in row L_BAD and withdrawn from L_ACPT; the others advance their time, remembered
    error and next step size (``_dp5_rows`` after an accepted step; a step shortened to
    meet the sample end keeps the longer size). One loop, so that it is long enough for
    LLVM to vectorise it rather than unroll it into scalar branches. Returns (lanes that
    failed the check, lanes that completed their sample interval)."""
    literally(n)
    n_bad = 0
    n_end = 0
    for l in range(NL):
        a = V[L_ACPT * NL + l] > 0.5
        for j in range(n):
            V[(L_Y + j) * NL + l] = V[(L_YN + j) * NL + l] if a else V[(L_Y + j) * NL + l]
            V[(L_K1 + j) * NL + l] = V[(L_K7 + j) * NL + l] if a else V[(L_K1 + j) * NL + l]
        bad = 0
        for k in range(N_ERR):
            bad += 0 if state_ok(V[(L_Y + k) * NL + l], V[(L_BD + k) * NL + l]) else 1
        failed = a & (bad > 0)
        V[L_BAD * NL + l] = 1.0 if failed else 0.0
        n_bad += 1 if failed else 0
        a = a & (bad == 0)
        V[L_ACPT * NL + l] = 1.0 if a else 0.0
        hh = V[L_HH * NL + l]
        t, h = accepted_step(V[L_TT * NL + l], V[L_TEND * NL + l], V[L_LAST * NL + l] > 0.5,
                             hh, V[L_H * NL + l], V[L_FAC * NL + l],
                             V[L_SHORT * NL + l] > 0.5)
        V[L_TT * NL + l] = t if a else V[L_TT * NL + l]
        V[L_Q32 * NL + l] = V[L_Q32N * NL + l] if a else V[L_Q32 * NL + l]
        V[L_Q128 * NL + l] = V[L_Q128N * NL + l] if a else V[L_Q128 * NL + l]
        V[L_HH * NL + l] = h if a else hh
        V[(L_Y + S_H) * NL + l] = h if a else V[(L_Y + S_H) * NL + l]
        n_end += 1 if (a & (not (t < V[L_TEND * NL + l]))) else 0
    return n_bad, n_end


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _check_lane(V, l):
    """:func:`plants._eha_kernel._check_rows` for lane ``l`` (its status code)."""
    for k in range(N_ERR):
        code = state_status(V[(L_Y + k) * NL + l], V[(L_BD + k) * NL + l])
        if code != 0:
            return code
    return 0


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _lane_start(V, l, m, k, t0, dt, commands, taylor, torque):
    """Lane ``l`` (plant ``m``) begins sample interval ``k``: what
    :func:`plants._eha_kernel.advance_many_counted` and ``_dp5_rows`` do before the first
    step (current of an ideal loop, step size carried over, drive polynomial of the
    interval from ``taylor`` (k, 2, N_DRIVE), zero-padded)."""
    tk = t0 + k * dt
    cmd = commands[m, k]
    V[L_CMD * NL + l] = cmd
    V[L_IREF * NL + l] = cmd / V[(L_P + P_KT) * NL + l]
    if torque:
        V[(L_Y + S_I) * NL + l] = cmd / V[(L_P + P_KT) * NL + l]
    # (_interval_rows also copies the state into its stage rows; here the stage sums write
    # every state the lane right-hand side reads -- the first n -- before it reads them)
    t_end = tk + dt
    V[L_TT * NL + l] = tk
    V[L_TK * NL + l] = tk
    V[L_TEND * NL + l] = t_end
    V[L_HH * NL + l] = start_size(V[(L_Y + S_H) * NL + l], dt)
    V[L_HMIN * NL + l] = min_step(t_end)
    V[L_TOL * NL + l] = end_tolerance(t_end)
    V[L_Q32 * NL + l] = Q32_FLOOR
    V[L_Q128 * NL + l] = Q128_FLOOR
    V[L_CUT * NL + l] = 0.0
    V[L_CUTP * NL + l] = 0.0
    V[L_LAST * NL + l] = 0.0
    V[L_SHORT * NL + l] = 0.0
    V[L_STEPS * NL + l] = 0.0
    for j in range(N_DRIVE):
        V[(L_DX + j) * NL + l] = taylor[k, 0, j]
        V[(L_DXD + j) * NL + l] = taylor[k, 1, j]


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _trials(V, half):
    """Each lane's trial step (``_dp5_rows``'s loop head) and the drive arguments of its
    stages, all lanes at once: a pending kink cut is redone with the cut step; otherwise
    the carried step, the rest of the interval, or half of it (two equal steps instead of
    a sliver). Finished lanes get a zero step."""
    for l in range(NL):
        done = V[L_DONE * NL + l] > 0.5
        pending = V[L_CUTP * NL + l] > 0.5
        t = V[L_TT * NL + l]
        h = V[L_HH * NL + l]
        h_new, ends = trial_size(t, h, V[L_TEND * NL + l], V[L_TOL * NL + l])
        h_try = V[L_H * NL + l] if pending else h_new
        h_try = 0.0 if done else h_try
        last = (not pending) & ends
        V[L_CUT * NL + l] = V[L_CUT * NL + l] if pending else 0.0
        V[L_CUTP * NL + l] = 0.0
        V[L_LAST * NL + l] = 1.0 if last else 0.0
        V[L_SHORT * NL + l] = 1.0 if (pending | (h_try < h)) else 0.0
        V[L_H * NL + l] = h_try
        u0 = (t - V[L_TK * NL + l]) - half
        V[(L_U + 1) * NL + l] = u0 + C2 * h_try
        V[(L_U + 2) * NL + l] = u0 + C3 * h_try
        V[(L_U + 3) * NL + l] = u0 + C4 * h_try
        V[(L_U + 4) * NL + l] = u0 + C5 * h_try
        V[(L_U + 5) * NL + l] = half if last else u0 + h_try


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _verdicts(V):
    """Row L_ACPT: lanes whose trial is accepted (not finished, not abandoned at a kink,
    finite error norm <= 1; their step count L_STEPS + 1); row L_SKIP gets the lanes that
    need scalar care (rejected or non-finite); returns how many."""
    count = 0
    for l in range(NL):
        live = (V[L_DONE * NL + l] < 0.5) & (V[L_SKIP * NL + l] < 0.5)
        ok = live & step_accepted(V[L_ERR * NL + l])
        V[L_ACPT * NL + l] = 1.0 if ok else 0.0
        V[L_SKIP * NL + l] = 1.0 if (live & (not ok)) else 0.0
        V[L_STEPS * NL + l] += 1.0 if ok else 0.0
        count += 1 if (live & (not ok)) else 0
    return count


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _lane_outputs(V, l, outputs, m, k):
    """The outputs (``OUTPUT_NAMES``) of lane ``l``'s last right-hand side, the step-end
    one (``_rhs_rows``'s R_OUT row: state row L_Y (= L_YN once accepted), drive
    evaluation 5, intermediates L_T), into ``outputs[m, k]`` (indexed element by element:
    no view object per call)."""
    outputs[m, k, 0] = V[(L_T + 6) * NL + l]
    outputs[m, k, 1] = V[L_PR * NL + l]
    outputs[m, k, 2] = V[(L_PR + 1) * NL + l]
    outputs[m, k, 3] = V[(L_Y + S_THM) * NL + l]
    outputs[m, k, 4] = V[(L_Y + S_WM) * NL + l]
    outputs[m, k, 5] = V[(L_Y + S_THP) * NL + l]
    outputs[m, k, 6] = V[(L_T + 5) * NL + l]
    outputs[m, k, 7] = V[L_T * NL + l]
    outputs[m, k, 8] = V[(L_X + 5) * NL + l]
    outputs[m, k, 9] = V[(L_XD + 5) * NL + l]
    outputs[m, k, 10] = V[L_CMD * NL + l]
    outputs[m, k, 11] = V[(L_T + 1) * NL + l]
    outputs[m, k, 12] = -V[(L_T + 3) * NL + l]
    outputs[m, k, 13] = V[(L_T + 4) * NL + l]
    outputs[m, k, 14] = V[(L_PR + 2) * NL + l]
    outputs[m, k, 15] = 0.0
    outputs[m, k, 16] = 0.0
    outputs[m, k, 17] = V[(L_T + 7) * NL + l]
    outputs[m, k, 18] = V[(L_T + 2) * NL + l]


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _lane_stop(V, l, m, code, k, y0, status):
    status[m, 0] = code
    status[m, 1] = k
    V[L_DONE * NL + l] = 1.0
    for j in range(N_STATE):
        y0[m, j] = V[(L_Y + j) * NL + l]


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _lane_load(V, l, m, y0, params, scale, bound):
    """Put plant ``m`` (parameters, error scales, bounds, initial state) into lane ``l``."""
    for j in range(N_PARAM):
        V[(L_P + j) * NL + l] = params[m, j]
    for j in range(N_ERR):
        V[(L_SC + j) * NL + l] = scale[m, j]
        V[(L_BD + j) * NL + l] = bound[m, j]
    for j in range(N_STATE):
        V[(L_Y + j) * NL + l] = y0[m, j]
    V[L_DONE * NL + l] = 0.0


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _trial_round(V, fail, half, dpad, rigid, rtol, locate, n_act, n, volt):
    """One trial step of every live lane, all lanes at once: ``_dp5_rows``' loop body
    (trial size, the six stages, error norm, kink cut, verdict, accept), shared by the
    lane loops (:func:`_block_steps`; :mod:`acsr._fxlms_lanes`' one-sample loop), so that a
    step rule changed here changes both. Lanes with ``L_DONE`` set take part with a zero
    step and are left as they are. A lane that fails is set done with its code in
    ``fail[l]`` (1: non-finite error norm at the smallest step, its state the step end's,
    as the scalar kernel leaves it; 3: step-size underflow; an accepted state that fails
    ``_check_rows``: :func:`_check_lane`'s code, at least 1); the caller stops it and clears
    ``fail[l]``. Returns (lanes that completed their sample interval: row L_ACPT set and
    time at the interval end; lanes that failed)."""
    literally(n)
    literally(volt)
    _trials(V, half)
    _drive_eval(V, dpad, True)
    _rhs_block(V, 2, volt, rigid, rtol)
    _rhs_block(V, 3, volt, rigid, rtol)
    _rhs_block(V, 4, volt, rigid, rtol)
    _rhs_block(V, 5, volt, rigid, rtol)
    _rhs_block(V, 6, volt, rigid, rtol)
    _rhs_block(V, 7, volt, rigid, rtol)
    _error_norms(V, n_act)
    # -- kink location: a trial that crosses a kink is abandoned, redone to end on it ------
    for l in range(NL):
        V[L_SKIP * NL + l] = 0.0
    if locate and _kink_candidates(V, rigid) > 0:
        for l in range(NL):
            if (V[L_KINK * NL + l] > 0.0 and V[L_CUT * NL + l] < 0.5
                    and V[L_DONE * NL + l] < 0.5):
                h_try = V[L_H * NL + l]
                th = _lane_kink_fraction(V, l, h_try, rigid)
                if kink_cut(th, h_try, V[L_HMIN * NL + l]):
                    V[L_H * NL + l] = th * h_try
                    V[L_CUT * NL + l] = 1.0
                    V[L_CUTP * NL + l] = 1.0
                    V[L_SKIP * NL + l] = 1.0
                    V[L_STEPS * NL + l] += 1.0
    # -- verdicts: accepted lanes in bulk, rejected / non-finite ones one by one ------------
    n_fail = 0
    n_care = _verdicts(V)
    for l in range(NL if n_care > 0 else 0):
        if V[L_SKIP * NL + l] > 0.5 and V[L_CUTP * NL + l] < 0.5:
            h_try = V[L_H * NL + l]
            err = V[L_ERR * NL + l]
            if not math.isfinite(err):
                h_next, failed = nonfinite_step(h_try, V[L_HMIN * NL + l])
                if failed:
                    for j in range(n):
                        V[(L_Y + j) * NL + l] = V[(L_YN + j) * NL + l]
                    V[L_DONE * NL + l] = 1.0
                    fail[l] = 1
                    n_fail += 1
                    continue
                V[L_HH * NL + l] = h_next
                continue
            V[L_STEPS * NL + l] += 1.0
            h_next, underflow = rejected_step(h_try, err, V[L_HMIN * NL + l])
            V[L_HH * NL + l] = h_next
            if underflow:
                V[L_DONE * NL + l] = 1.0
                fail[l] = 3
                n_fail += 1
    n_bad, n_end = _accept_advance(V, n)
    for l in range(NL if n_bad > 0 else 0):
        if V[L_BAD * NL + l] > 0.0:
            V[L_DONE * NL + l] = 1.0
            fail[l] = max(1, _check_lane(V, l))
            n_fail += 1
    return n_end, n_fail


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _lane_end_drive(V, l, half, dpad):
    """Lane ``l``'s drive state at its interval end into rows L_Y (``_interval_end_drive``:
    the polynomial at +dt/2), which is the last stage's when its argument was dt/2
    exactly (same Horner sum); a kink-cut redo that rounds onto the interval end was not
    flagged last."""
    if V[L_LAST * NL + l] > 0.5:
        V[(L_Y + S_X) * NL + l] = V[(L_X + 5) * NL + l]
        V[(L_Y + S_XD) * NL + l] = V[(L_XD + 5) * NL + l]
    else:
        xe, xde = _lane_drive(V, l, half, dpad)
        V[(L_Y + S_X) * NL + l] = xe
        V[(L_Y + S_XD) * NL + l] = xde


@intrinsic
def _atomic_cas(typingctx, arr, idx, expected, new):
    """``arr[idx] = new`` if ``arr[idx] == expected``, in one atomic step (int64 1-D
    array; sequentially consistent); True if it swapped."""
    if not (isinstance(arr, types.Array) and arr.dtype == types.int64 and arr.ndim == 1):
        return None
    sig = types.boolean(arr, idx, expected, new)

    def codegen(context, builder, signature, args):
        aryty, idxty, ety, nty = signature.args
        a, i, e, nv = args
        ary = context.make_array(aryty)(context, builder, a)
        i = context.cast(builder, i, idxty, types.intp)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [i])
        e = context.cast(builder, e, ety, types.int64)
        nv = context.cast(builder, nv, nty, types.int64)
        return builder.extract_value(builder.cmpxchg(ptr, e, nv, "seq_cst", "seq_cst"), 1)

    return sig, codegen


@intrinsic
def _atomic_add(typingctx, arr, idx, val):
    """``arr[idx] += val`` in one atomic step (int64 1-D array; sequentially consistent,
    so the stores before it are seen before it); returns the old value."""
    if not (isinstance(arr, types.Array) and arr.dtype == types.int64 and arr.ndim == 1):
        return None
    sig = types.int64(arr, idx, val)

    def codegen(context, builder, signature, args):
        aryty, idxty, vty = signature.args
        a, i, v = args
        ary = context.make_array(aryty)(context, builder, a)
        i = context.cast(builder, i, idxty, types.intp)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [i])
        v = context.cast(builder, v, vty, types.int64)
        return builder.atomic_rmw("add", ptr, v, "seq_cst")

    return sig, codegen


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _pool(first, n_samples, status):
    """The plants' shared bookkeeping (see :func:`_block_run`), allocated outside the
    ``prange`` (an allocation in a parallel function becomes a parfor of its own, which
    the blocks' atomic updates did not reach: measured). Plant ``i`` starts at sample
    ``first[i]`` (``status[i]`` = (0, first[i]) until it runs; one at or beyond
    ``n_samples`` has nothing to do and is finished)."""
    m = first.shape[0]
    pk = np.empty(m, dtype=np.int64)
    st = np.zeros(m, dtype=np.int64)
    ready = 0
    for i in range(m):
        pk[i] = first[i]
        status[i, 0] = 0
        status[i, 1] = first[i]
        if first[i] >= n_samples:
            st[i] = 2
        else:
            ready += 1
    return pk, np.zeros(m), st, np.full(1, ready, dtype=np.int64)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _pick(pk, spent, st, n_samples):
    """The plant a free lane takes next (-1: none ready): a plant not started yet (no
    trials spent; batch order), else the ready one with the most remaining work by its
    own record -- samples left times the lane trials it has spent per sample so far
    (longest remaining work first: the plants finish together instead of leaving a few
    lanes running the slowest ones alone). ``pk``: next sample of each plant; ``spent``:
    its trials; ``st``: 0 ready, 1 in a lane, 2 finished or failed. The caller claims the
    plant (``_atomic_cas``)."""
    best = -1
    best_est = -1.0
    for i in range(pk.shape[0]):
        if st[i] != 0:
            continue
        est = math.inf if spent[i] == 0.0 else (n_samples - pk[i]) * (spent[i] / pk[i])
        if est > best_est:
            best = i
            best_est = est
    return best


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _block_run(y0, t0, dt, commands, taylor, params, rtol, scale, bound, max_steps,
               outputs, status, seg, pk, spent, st, ready):
    """One lane block through the batch's plants, shared with the other blocks: a lane
    whose plant is finished, or has reached a multiple of ``seg`` samples (0: never),
    takes the plant :func:`_pick` names from the pool ``pk, spent, st, ready`` (next
    sample, trials spent and state of each plant, plants ready; :func:`_pool`), claimed
    atomically, so that no lane idles while plants are left, the last lanes are not left
    with the slowest plants, and a block on a slower core takes fewer plants. Each sample
    interval starts from the state (with its carried step size) alone, so a plant's
    results do not depend on when, in which block or in which lane it runs."""
    V = np.zeros(N_LROWS * NL)
    plant = np.empty(NL, dtype=np.int64)  # the plant in each lane, -1: none
    for l in range(NL):  # every lane free; computed on valid numbers until it takes a plant
        plant[l] = -1
        _lane_load(V, l, 0, y0, params, scale, bound)
        V[L_DONE * NL + l] = 1.0
    volt = params[0, P_VOLTAGE] > 0.5
    # the hot loop specialised on the motor mode, i.e. the state count (compile-time
    # literals: constant trip counts and offsets for the vectoriser)
    if volt:
        _block_steps(V, plant, y0, t0, dt, commands, taylor, params, rtol, scale, bound,
                     max_steps, outputs, status, seg, pk, spent, st, ready, 8, 8, True)
    else:
        _block_steps(V, plant, y0, t0, dt, commands, taylor, params, rtol, scale, bound,
                     max_steps, outputs, status, seg, pk, spent, st, ready, 7, 7, False)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _block_steps(V, plant, y0, t0, dt, commands, taylor, params, rtol, scale, bound,
                 max_steps, outputs, status, seg, pk, spent, st, ready, n, n_err, volt):
    """The Dormand-Prince loop of a lane block: each lane follows ``_dp5_rows`` exactly
    (same trial steps, kink cuts, rejections, PI control, sample-interval ends); the
    arithmetic over the lanes runs in vectorised loops, only the rare branches (kink
    roots, rejections, failures, interval ends) per lane."""
    literally(n)
    literally(n_err)  # min(n, N_ERR)
    literally(volt)
    n_samples = commands.shape[1]
    p0 = params[0]
    rigid = p0[P_RIGID] > 0.5
    locate = p0[P_METHOD] < 0.5
    n_act = _n_error_states(n_err, False, volt)
    half = 0.5 * dt
    dpad = _drive_bucket(taylor)
    kidx = np.zeros(NL, dtype=np.int64)
    max_st = float(max_steps)
    start = np.zeros(NL, dtype=np.bool_)
    parked = np.zeros(NL, dtype=np.bool_)  # the lane's plant yielded it at a segment end
    # trials of the lane's plant since it took the lane: added to the pool's record at the
    # release, not per trial (the blocks writing the pool's cache lines every trial is
    # slower)
    trials = np.zeros(NL)
    fail = np.zeros(NL, dtype=np.int64)  # a lane's failure code in this trial (_trial_round)
    while True:
        # -- free lanes take the next plant, derivative at the start of new intervals ------
        any_start = False
        active = 0
        for l in range(NL):
            if V[L_DONE * NL + l] < 0.5 and V[L_STEPS * NL + l] >= max_st:
                _lane_stop(V, l, plant[l], 4, kidx[l], y0, status)
            if V[L_DONE * NL + l] > 0.5 and plant[l] >= 0:  # release the lane's plant
                i = plant[l]
                pk[i] = kidx[l]  # (y0[i] written at the stop / segment end)
                spent[i] += trials[l]
                trials[l] = 0.0
                if parked[l]:
                    _atomic_add(st, i, -1)  # 1 -> 0: ready again, after its state
                    _atomic_add(ready, 0, 1)
                else:
                    _atomic_add(st, i, 1)  # 1 -> 2: finished or failed
                parked[l] = False
                plant[l] = -1
            if V[L_DONE * NL + l] > 0.5 and ready[0] > 0:
                i = _pick(pk, spent, st, n_samples)
                while i >= 0 and not _atomic_cas(st, i, 0, 1):  # another block was first
                    i = _pick(pk, spent, st, n_samples)
                if i >= 0:
                    _atomic_add(ready, 0, -1)
                    plant[l] = i
                    _lane_load(V, l, i, y0, params, scale, bound)
                    kidx[l] = pk[i]
                    _lane_start(V, l, i, pk[i], t0, dt, commands, taylor, not volt)
                    start[l] = True
            if V[L_DONE * NL + l] < 0.5:
                active += 1
                trials[l] += 1.0
                if start[l]:
                    any_start = True
        if active == 0:
            break
        if any_start:
            for l in range(NL):
                V[L_U * NL + l] = -half
            _drive_eval(V, dpad, False)
            _rhs_block(V, 0, volt, rigid, rtol)
            for l in range(NL):
                if start[l]:
                    start[l] = False
                    for j in range(n):
                        V[(L_K1 + j) * NL + l] = V[(L_K0 + j) * NL + l]
        # -- one trial step of every live lane: stages, error norms, kink cuts, verdicts ------
        n_end, n_fail = _trial_round(V, fail, half, dpad, rigid, rtol, locate, n_act, n,
                                     volt)
        for l in range(NL if n_fail > 0 else 0):
            if fail[l] != 0:
                _lane_stop(V, l, plant[l], fail[l], kidx[l], y0, status)
                fail[l] = 0
        # -- sample-interval ends ------------------------------------------------------------
        for l in range(NL if n_end > 0 else 0):
            if V[L_ACPT * NL + l] > 0.5 and not (V[L_TT * NL + l] < V[L_TEND * NL + l]):
                m = plant[l]
                k = kidx[l]
                _lane_outputs(V, l, outputs, m, k)
                _lane_end_drive(V, l, half, dpad)
                k += 1
                kidx[l] = k
                V[L_STEPS * NL + l] = 0.0
                if k == n_samples:
                    _lane_stop(V, l, m, 0, k, y0, status)
                elif seg > 0 and k % seg == 0:  # segment end: yield the lane (_pick)
                    for j in range(N_STATE):
                        y0[m, j] = V[(L_Y + j) * NL + l]
                    V[L_DONE * NL + l] = 1.0
                    parked[l] = True
                else:
                    _lane_start(V, l, m, k, t0, dt, commands, taylor, not volt)
                    start[l] = True


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def drive_taylor_table(dt, phase0, omega, orders, amplitudes, phases):
    """Every interval's drive polynomial (``_drive_taylor``), zero-padded: (n, 2, N_DRIVE)
    for x and x_dot, and the lowest degree (-1: some interval's drive is too fast for a
    polynomial, the lanes cannot run it)."""
    use_int, dc = _drive_table(orders, amplitudes, phases)
    n = omega.shape[0]
    out = np.zeros((n, 2, N_DRIVE))
    scratch = np.zeros((N_ROWS, N_WIDTH))
    low = DRIVE_MAX_DEGREE
    for k in range(n):
        deg = _drive_taylor(scratch, phase0[k], omega[k], dt, dc, use_int)
        low = min(low, deg)
        for j in range(N_DRIVE):
            out[k, 0, j] = scratch[R_DX, j] if 0 <= j <= deg else 0.0
            out[k, 1, j] = scratch[R_DXD, j] if j < deg else 0.0
    return out, low


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def lanes_batch_kernel(y0, first, t0, dt, commands, taylor, params, rtol, scale, bound,
                       max_steps, outputs, status, n_groups, seg):
    """:func:`plants._eha_kernel.batch_kernel` on lane blocks of :data:`NL` plants: the
    ``n_groups`` lane blocks (one per thread is best) run in parallel (numba ``prange``),
    their lanes taking the plants from one shared pool (:func:`_block_run`; ``seg``:
    samples a plant keeps a lane, 0 = to its end; :data:`SEGMENT_SAMPLES` is the choice).
    Same results bit for bit. ``taylor`` from :func:`drive_taylor_table`; the caller
    checks :func:`lanes_supported` first.

    Plant ``i`` starts at sample ``first[i]`` (int64; state ``y0[i]`` there; sample ``k``
    spans ``t0 + k dt`` .. ``t0 + (k + 1) dt``, the run's own time base, so that a block
    of a longer run gives the bits of the whole run, as
    :meth:`plants.ResonantEHA.advance_many` with ``first_index``) and runs to
    ``commands.shape[1]``; ``commands``, ``taylor`` and ``outputs`` are indexed by the
    run's sample (rows before ``first[i]`` neither read nor written). ``seg`` and
    ``n_groups`` are plain integers, never defaults or literals: each distinct type of
    them would be another compilation of the whole lane loop."""
    m = y0.shape[0]
    g = max(1, min(n_groups, (m + NL - 1) // NL))  # no block with fewer than NL plants
    pk, spent, st, ready = _pool(first, commands.shape[1], status)
    for b in prange(g):
        _block_run(y0, t0, dt, commands, taylor, params, rtol, scale, bound, max_steps,
                   outputs, status, seg, pk, spent, st, ready)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def lanes_batch_kernel_serial(y0, first, t0, dt, commands, taylor, params, rtol, scale,
                              bound, max_steps, outputs, status, seg):
    """Serial twin of :func:`lanes_batch_kernel`: one lane block through all plants (one
    core: the SIMD gain alone); the same arguments but ``n_groups``."""
    pk, spent, st, ready = _pool(first, commands.shape[1], status)
    _block_run(y0, t0, dt, commands, taylor, params, rtol, scale, bound, max_steps, outputs,
               status, seg, pk, spent, st, ready)

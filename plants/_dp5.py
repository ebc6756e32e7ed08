"""The Dormand-Prince 5(4) stepper of the compiled kernels, on a caller-supplied
right-hand side: one trial step (``_trial_template``), the step-control decisions (trial
size, error norm, kink cut, accepted / rejected / non-finite step, state check, PI
factor: one function each, below) and an adaptive integrator over one interval with kink
location (``_interval_template``), compiled for each kernel with its functions bound in
by :func:`make_stepper`. The lane (SIMD) kernel (:mod:`plants._eha_lanes`) arranges the
same trial stages and calls the same decision functions over 16 plants at once, so a
rule changed here changes both (``tests/test_eha_lanes.py``: lane = scalar, bit for bit).

Tableau and stage sums: :mod:`plants._tableau` (Hairer, Norsett & Wanner, *Solving ODEs
I*, Table II.5.2). Step control: Hairer & Wanner II.4, PI controller (below).

Work array
----------
One 2-D float64 array ``W`` (one reference count per compiled call, rows at compile-time
offsets) with the stepper's rows first and the caller's own rows from :data:`R_USER` on;
its width is at least the number of states ``n``:

=========  ==================================================================
R_Y        state at the step start (the interval's state between calls)
R_YT       stage state (stages 2-6)
R_YN       state at the step end (the fifth-order solution)
R_K1..K7   stage derivatives; R_K1 holds f(t, y) at the step start, R_K7 the
           derivative at the step end (first-same-as-last: copied to R_K1 on accept)
R_SCALE    absolute error scale of each state (its natural magnitude)
R_BOUND    divergence bound of each state (|y| beyond it: status 2)
R_NORM     error-norm kind of each state: 0 not in the norm, 1 weight
           ``rtol (scale + max(|y0|, |y1|))``, 2 weight ``rtol scale`` (states
           whose absolute value is irrelevant, e.g. angles)
=========  ==================================================================

Caller-supplied functions (numba dispatchers compiled ``inline="always"``, bound into the
stepper by :func:`make_stepper`)
    ``rhs(ctx, W, ry, rdy, s, t)``: write the derivative of the state in row ``ry`` at time
    ``t`` into row ``rdy``. ``s`` names the evaluation: 1 the step start (only when the
    interval begins without a valid R_K1), 2-6 the stages, 7 the step end. ``ctx`` is
    anything the caller passes through (a tuple of arrays and scalars).
    ``begin(ctx, W, t, h, last)``: called before every trial step from ``t`` of size ``h``
    (``last``: it ends the interval exactly), e.g. to tabulate inputs at the stage times.
    ``kinks(ctx, W, h)``: the fraction of the trial step (rows R_Y, R_YN, R_K1, R_K7
    filled) at which it first crosses a kink of the right-hand side, 2.0 if none.
    :func:`no_begin` and :func:`no_kinks` are the do-nothing versions.

Status codes: 0 ok, 1 non-finite state, 2 state beyond its divergence bound, 3 step size
underflow, 4 too many steps.
"""

from __future__ import annotations

import inspect
import math
import sys
import textwrap

from numba import njit

from plants._components import _FAST
from plants._tableau import (
    DP5_C2,
    DP5_C3,
    DP5_C4,
    DP5_C5,
    dp5_error,
    dp5_solution,
    dp5_stage2,
    dp5_stage3,
    dp5_stage4,
    dp5_stage5,
    dp5_stage6,
)

# ---- rows of the work array ------------------------------------------------------------
R_Y = 0
R_YT = 1
R_YN = 2
R_K1 = 3
R_K2, R_K3, R_K4, R_K5, R_K6, R_K7 = 4, 5, 6, 7, 8, 9
R_SCALE = 10
R_BOUND = 11
R_NORM = 12
R_USER = 13  #: first row free for the caller

# ---- error-norm kinds (row R_NORM) -------------------------------------------------------
NORM_OFF = 0.0
NORM_REL = 1.0
NORM_ABS = 2.0

# ---- counters (the interval integrator's ``counters``, int64) -------------------------
CNT_STEPS = 0      # attempted steps (accepted + rejected by the error test)
CNT_REJECTED = 1   # steps rejected by the error test
CNT_RHS = 2        # right-hand-side evaluations
CNT_KINK = 3       # attempts abandoned because they crossed a kink (redone to end on it)
CNT_LIMIT = 4      # CNT_LIMIT + j: steps whose error norm is dominated by state j

#: kink location ignores crossings in the first KINK_MIN_FRACTION of a step (a step that
#: starts on a kink it has just been placed at)
KINK_MIN_FRACTION = 1e-6

# PI step-size controller of the 5(4) pair (Hairer & Wanner II.4): h_new = h * safety *
# err^-alpha * err_old^beta, with alpha = 9/64 (Hairer's 0.7/5 = 0.14) and beta = 5/128
# (~0.04) so that both powers are products of square roots (pi_factor): correctly rounded,
# hence the same bits in the scalar and the lane (SIMD) kernel, where a library log/exp
# per step would keep the loop scalar
PI_SAFETY = 0.9
ERR_OLD_FLOOR = 1e-4  # floor of the remembered error
Q32_FLOOR = math.sqrt(math.sqrt(math.sqrt(math.sqrt(math.sqrt(ERR_OLD_FLOOR)))))  # its 1/32 power
Q128_FLOOR = math.sqrt(math.sqrt(Q32_FLOOR))  # ... and 1/128 power


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def pi_factor(err, q32_old, q128_old):
    """Step growth factor after an accepted step with error norm ``err``:
    ``0.9 err^(-9/64) err_old^(5/128)`` clipped to [0.2, 5] (5 for ``err < 1e-10``), with
    ``err_old`` the previous accepted step's error floored at :data:`ERR_OLD_FLOOR`.
    One chain of seven square roots of ``e = max(err, 1e-10)`` gives e^(1/8), e^(1/32),
    e^(1/64), e^(1/128); the remembered error is carried as its 1/32 and 1/128 powers
    (``q32_old``, ``q128_old``; start: :data:`Q32_FLOOR`, :data:`Q128_FLOOR`), floored
    exactly because a correctly rounded square root is monotone. Returns
    ``(fac, q32, q128)`` for the next step."""
    e = max(err, 1e-10)
    s1 = math.sqrt(e)
    s2 = math.sqrt(s1)
    r8 = math.sqrt(s2)
    s4 = math.sqrt(r8)
    r32 = math.sqrt(s4)
    r64 = math.sqrt(r32)
    r128 = math.sqrt(r64)
    fac = PI_SAFETY * (q32_old * q128_old) / (r8 * r64)
    fac = min(5.0, max(0.2, fac))
    if err < 1e-10:
        fac = 5.0
    return fac, max(r32, Q32_FLOOR), max(r128, Q128_FLOOR)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def reject_factor(err):
    """Step reduction after a rejected step with error norm ``err > 1``:
    ``max(0.2, 0.9 err^(-1/5))`` (the elementary controller; no PI memory)."""
    return max(0.2, PI_SAFETY * err ** (-0.2))


# ---- the step-control decisions ------------------------------------------------------
# Each decision of the adaptive stepper is one function here, called by the scalar
# interval (``_interval_template``) and by the lane (SIMD) kernel (plants._eha_lanes),
# which arranges the same decisions over 16 plants at once: a change to a rule is made
# here once and reaches both. They are written as selects (no branches, no ``max``, whose
# NaN handling is a branch), so that inlined into a loop over the lanes they vectorise;
# for finite values a select and ``max`` give the same bits.

@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def start_size(h, dt):
    """The step to start an interval of ``dt`` [s] with: the carried size ``h`` when it is
    positive and no longer than the interval, else ``min(dt, 1e-5)``."""
    ok = (h > 0.0) & (h <= dt)
    return h if ok else (dt if dt < 1e-5 else 1e-5)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def min_step(t_end):
    """The smallest step [s] of an interval ending at ``t_end``: ``1e-14 max(1, |t_end|)``
    (a rejected step below it is an underflow, status 3; a non-finite trial at it status
    1)."""
    a = abs(t_end)
    return 1e-14 * (a if a > 1.0 else 1.0)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def end_tolerance(t_end):
    """How close [s] a carried step may end before ``t_end`` and still be stretched to end
    on it: ``1e-15 max(1, |t_end|)`` (:func:`trial_size`)."""
    a = abs(t_end)
    return 1e-15 * (a if a > 1.0 else 1.0)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def trial_size(t, h, t_end, tol_end):
    """The next trial step from ``t`` with the carried size ``h`` towards ``t_end``:
    ``(h_try, last)``; the rest of the interval when the carried step reaches it (within
    ``tol_end``: ``last`` = True, the step ends exactly on ``t_end``), half of the rest
    when two carried steps would (two equal steps instead of a full one and a sliver),
    else ``h``."""
    ends = t + h >= t_end - tol_end
    two = t + 2.0 * h >= t_end - tol_end
    rest = t_end - t
    return (rest if ends else (0.5 * rest if two else h)), ends


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def error_ratio_sq(kind, e, rtol, scale, y0, y1):
    """The squared ratio of one state's local error estimate ``e`` to its weight: ``rtol
    scale`` for :data:`NORM_ABS` states, ``rtol (scale + max(|y0|, |y1|))`` otherwise
    (``y0``, ``y1``: the state at the step's start and end). The error norm is the RMS of
    these over the states whose kind is not :data:`NORM_OFF`."""
    a = abs(y0)
    b = abs(y1)
    w = rtol * scale if kind == NORM_ABS else rtol * (scale + (b if b > a else a))
    r = e / w
    return r * r


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def error_norm(sum_sq, n_act):
    """The RMS error norm from the sum of :func:`error_ratio_sq` over the ``n_act``
    states in the norm (:func:`n_norm_states`)."""
    return math.sqrt(sum_sq / n_act)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def step_accepted(err):
    """Whether a trial with error norm ``err`` is accepted: ``err <= 1`` (False for a
    non-finite norm, which :func:`nonfinite_step` handles)."""
    return err <= 1.0


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def kink_cut(th, h_try, h_min):
    """Whether a trial step of ``h_try`` that crosses a kink at fraction ``th`` (2.0: none)
    is abandoned and redone to end on it: ``KINK_MIN_FRACTION < th < 1`` and the cut step
    no shorter than 1e3 minimum steps (:func:`min_step`)."""
    return (th > KINK_MIN_FRACTION) & (th < 1.0) & (th * h_try > 1e3 * h_min)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def accepted_step(t, t_end, last, h, h_try, fac, shortened):
    """Time reached and step carried on after an accepted trial of ``h_try`` from ``t``:
    ``t_end`` exactly when the trial was the interval's ``last``; the next size ``h_try
    fac`` (``fac``: :func:`pi_factor`), or the longer of that and the carried ``h`` when
    the trial was ``shortened`` to meet the interval end or a kink."""
    h_new = h_try * fac
    h_next = (h if h > h_new else h_new) if shortened else h_new
    return (t_end if last else t + h_try), h_next


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def rejected_step(h_try, err, h_min):
    """Step after a trial of ``h_try`` rejected with the finite error norm ``err > 1``:
    ``(h_next, underflow)``, ``h_try`` :func:`reject_factor` and whether that is below
    ``h_min`` (status 3)."""
    h_next = h_try * reject_factor(err)
    return h_next, h_next < h_min


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def nonfinite_step(h_try, h_min):
    """Step after a trial of ``h_try`` whose error norm is not finite: ``(h_next,
    failed)``, a tenth of it, or failed (status 1) when the trial was already at
    ``h_min``. The trial is not counted as a step."""
    return h_try * 0.1, h_try <= h_min


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def state_ok(v, bound):
    """Whether an accepted state value is finite and within its divergence ``bound``
    (a select, for the lane kernel's vector loop; :func:`state_status` gives the code)."""
    a = abs(v)
    return (a <= bound) & (a < math.inf)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def state_status(v, bound):
    """Status code of an accepted state value: 1 not finite, 2 beyond its divergence
    ``bound``, else 0 (0 exactly where :func:`state_ok`)."""
    if not math.isfinite(v):
        return 1
    if abs(v) > bound:
        return 2
    return 0


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def hermite_root(g0, g1, d0, d1):
    """Root in (0, 1) of the cubic Hermite interpolant with values g0, g1 (opposite signs)
    and scaled slopes d0, d1 (derivative times the step) at the ends: linear guess, then
    four steps of safeguarded Newton on the cubic."""
    th = g0 / (g0 - g1)
    lo = 0.0
    hi = 1.0
    for _ in range(4):
        s = th
        h00 = (1.0 + 2.0 * s) * (1.0 - s) ** 2
        h10 = s * (1.0 - s) ** 2
        h01 = s * s * (3.0 - 2.0 * s)
        h11 = s * s * (s - 1.0)
        g = h00 * g0 + h10 * d0 + h01 * g1 + h11 * d1
        if (g > 0.0) == (g0 > 0.0):
            lo = s
        else:
            hi = s
        dg = (6.0 * s * s - 6.0 * s) * (g0 - g1) + (3.0 * s * s - 4.0 * s + 1.0) * d0 \
            + (3.0 * s * s - 2.0 * s) * d1
        s_new = s - g / dg if dg != 0.0 else 0.5 * (lo + hi)
        if not (lo < s_new < hi):
            s_new = 0.5 * (lo + hi)
        th = s_new
    return th


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def edge_crossing(th, g0, g1, d0, d1, edge):
    """``min(th, fraction)`` where a switching function (values g0, g1 and scaled slopes
    d0, d1 at a step's ends) crosses ``edge`` within the step, else ``th``: the building
    block of a ``kinks`` function."""
    a = g0 - edge
    b = g1 - edge
    if (a > 0.0) != (b > 0.0):
        th = min(th, hermite_root(a, b, d0, d1))
    return th


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def no_begin(ctx, W, t, h, last):
    """A ``begin`` that does nothing."""
    return


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def no_kinks(ctx, W, h):
    """A ``kinks`` that finds none."""
    return 2.0


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def n_norm_states(W, n_err):
    """Number of states among the first ``n_err`` whose R_NORM kind is not
    :data:`NORM_OFF` (at least 1: the RMS divisor)."""
    k = 0
    for j in range(n_err):
        if W[R_NORM, j] != NORM_OFF:
            k += 1
    return max(k, 1)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def check_rows(W, n_check):
    """Status of the accepted state (row R_Y) over its first ``n_check`` states: the first
    nonzero :func:`state_status` (1 not finite, 2 beyond its bound in row R_BOUND), else
    0."""
    for k in range(n_check):
        code = state_status(W[R_Y, k], W[R_BOUND, k])
        if code != 0:
            return code
    return 0


def _trial_template(ctx, W, n, t, h):
    """One Dormand-Prince 5(4) trial step of size ``h`` from ``(t, W[R_Y])`` with
    ``W[R_K1] = f(t, y)`` given: stages 2-6 (state in R_YT, derivatives R_K2..R_K6), the
    fifth-order solution in R_YN and its derivative (FSAL) in R_K7. States ``0 .. n-1``;
    the error estimate is :func:`plants._tableau.dp5_error` of the stage rows. Six
    right-hand-side calls (``rhs``: the bound right-hand side, :func:`make_stepper`).

    The six evaluations are one call site in a loop over the stages, not six: ``rhs`` is
    inlined at numba's level (``inline="always"``), so every call site is typed and
    compiled anew, and one site instead of six about halves a kernel's first compilation
    (more where the rhs is larger: the airframe's holds four EHAs). The arithmetic is the
    same."""
    for s in range(2, 8):
        if s == 2:
            for j in range(n):
                W[R_YT, j] = dp5_stage2(W[R_Y, j], h, W[R_K1, j])
            ts = t + DP5_C2 * h
        elif s == 3:
            for j in range(n):
                W[R_YT, j] = dp5_stage3(W[R_Y, j], h, W[R_K1, j], W[R_K2, j])
            ts = t + DP5_C3 * h
        elif s == 4:
            for j in range(n):
                W[R_YT, j] = dp5_stage4(W[R_Y, j], h, W[R_K1, j], W[R_K2, j], W[R_K3, j])
            ts = t + DP5_C4 * h
        elif s == 5:
            for j in range(n):
                W[R_YT, j] = dp5_stage5(W[R_Y, j], h, W[R_K1, j], W[R_K2, j], W[R_K3, j],
                                        W[R_K4, j])
            ts = t + DP5_C5 * h
        elif s == 6:
            for j in range(n):
                W[R_YT, j] = dp5_stage6(W[R_Y, j], h, W[R_K1, j], W[R_K2, j], W[R_K3, j],
                                        W[R_K4, j], W[R_K5, j])
            ts = t + h
        else:
            for j in range(n):
                W[R_YN, j] = dp5_solution(W[R_Y, j], h, W[R_K1, j], W[R_K3, j], W[R_K4, j],
                                          W[R_K5, j], W[R_K6, j])
            ts = t + h
        # stage s: state row R_YT (R_YN for the step end), derivative row R_K1 + s - 1
        rhs(ctx, W, R_YN if s == 7 else R_YT, R_K1 + s - 1, s, ts)  # noqa: F821  (bound)


def _interval_template(ctx, W, n, n_err, n_check, t0, t_end, h, jh, rtol, locate, max_steps,
                       k1_valid, counters):
    """Integrate the state in row R_Y from ``t0`` to ``t_end`` [s] in place.

    Parameters
    ----------
    ctx
        Passed through to the bound ``rhs``, ``begin``, ``kinks`` (:func:`make_stepper`).
    W : np.ndarray
        Work array (module docstring): R_Y the state at ``t0`` (in: the start, out: the
        state reached), R_SCALE, R_BOUND and R_NORM filled; R_K1 = f(t0, y) when
        ``k1_valid`` (out: the derivative at the state reached).
    n : int
        States integrated (columns ``0 .. n-1``).
    n_err : int
        States considered for the error norm (``<= n``; R_NORM selects among them).
    n_check : int
        States checked after every accepted step (non-finite, beyond R_BOUND).
    t0, t_end : float
        Interval [s].
    h : float
        Step size to start with [s] (> 0; the carried size of the previous interval).
    jh : int
        Column of row R_Y that receives the step size carried on after every accepted
        step (-1: none).
    rtol : float
        Relative tolerance; the RMS error norm over the selected states, each weighted by
        ``rtol * scale`` (R_NORM 2) or ``rtol * (scale + max(|y0|, |y1|))`` (R_NORM 1).
    locate : bool
        Kink location: a trial step that ``kinks`` finds crossing a kink (at fraction
        ``KINK_MIN_FRACTION < th < 1``, and no shorter than 1e3 minimum steps) is
        abandoned and redone to end there, so that no step straddles a kink of the
        right-hand side; the step size continues from the value before the cut.
    max_steps : int
        Trial steps allowed (status 4 beyond).
    k1_valid : bool
        R_K1 already holds the derivative at the start (else one ``rhs`` call, s = 1).
    counters : np.ndarray or None
        int64, accumulates the CNT_* counts (``CNT_LIMIT + j``: state j dominated the
        error norm of a step).

    Returns
    -------
    (status, steps, t) : the status code, the trial steps counted against ``max_steps``
    and the time reached [s].

    Step control, each decision one function of this module (shared with the lane
    kernel): trial sizes :func:`trial_size`; the error norm from :func:`error_ratio_sq`;
    kink cuts :func:`kink_cut`; after an accepted step the PI controller
    :func:`pi_factor` (the remembered error restarts at each call) and
    :func:`accepted_step` (a step shortened to meet ``t_end`` or a kink keeps the longer
    of the carried and the proposed size), then :func:`check_rows`; after a rejected one
    :func:`rejected_step`; after a non-finite trial :func:`nonfinite_step` (status 1 if
    it persists at :func:`min_step`).
    """
    n_act = n_norm_states(W, n_err)
    t = t0
    rhs_calls = 0
    if not k1_valid:
        rhs(ctx, W, R_Y, R_K1, 1, t0)  # noqa: F821  (bound by make_stepper)
        rhs_calls += 1
    steps = 0
    rejected = 0
    kink_cuts = 0
    cut = False
    cut_pending = False
    last = False
    shortened = False
    h_try = h
    h_min = min_step(t_end)
    q32_old = Q32_FLOOR
    q128_old = Q128_FLOOR
    tol_end = end_tolerance(t_end)
    while t < t_end:
        if steps >= max_steps:
            return 4, steps, t
        if cut_pending:  # redo the step to end at the located kink (h_try set below)
            cut_pending = False
            last = False
            shortened = True
        else:
            cut = False
            h_try, last = trial_size(t, h, t_end, tol_end)
            shortened = h_try < h
        begin(ctx, W, t, h_try, last)  # noqa: F821
        dp5_trial(ctx, W, n, t, h_try)  # noqa: F821
        rhs_calls += 6
        # kink location: a step that crosses a kink of the rhs is redone to end on it
        if locate and not cut:
            th = kinks(ctx, W, h_try)  # noqa: F821
            if kink_cut(th, h_try, h_min):
                h_try = th * h_try
                cut = True
                cut_pending = True
                steps += 1
                kink_cuts += 1
                continue
        # error estimate (RMS over the selected states)
        acc = 0.0
        jmax = 0
        rmax = 0.0
        for j in range(n_err):
            kind = W[R_NORM, j]
            if kind == NORM_OFF:
                continue
            e = dp5_error(h_try, W[R_K1, j], W[R_K3, j], W[R_K4, j], W[R_K5, j], W[R_K6, j],
                          W[R_K7, j])
            r2 = error_ratio_sq(kind, e, rtol, W[R_SCALE, j], W[R_Y, j], W[R_YN, j])
            acc += r2
            if counters is not None and r2 > rmax:
                rmax = r2
                jmax = j
        err = error_norm(acc, n_act)
        if counters is not None:
            counters[CNT_STEPS] += 1
            counters[CNT_LIMIT + jmax] += 1
        if not math.isfinite(err):
            # a non-finite trial: shrink hard; report if it persists at the minimum step
            h, failed = nonfinite_step(h_try, h_min)
            if failed:
                for j in range(n):
                    W[R_Y, j] = W[R_YN, j]
                return 1, steps, t
            continue
        steps += 1
        if step_accepted(err):
            for j in range(n):
                W[R_Y, j] = W[R_YN, j]
                W[R_K1, j] = W[R_K7, j]
            fac, q32_old, q128_old = pi_factor(err, q32_old, q128_old)
            t, h = accepted_step(t, t_end, last, h, h_try, fac, shortened)
            status = check_rows(W, n_check)
            if status != 0:
                return status, steps, t
            if jh >= 0:
                W[R_Y, jh] = h
        else:
            rejected += 1
            h, underflow = rejected_step(h_try, err, h_min)
            if underflow:
                return 3, steps, t
    if counters is not None:
        counters[CNT_REJECTED] += rejected
        counters[CNT_RHS] += rhs_calls
        counters[CNT_KINK] += kink_cuts
    return 0, steps, t


_TEMPLATES = (_trial_template, _interval_template)


def make_stepper(module: str, rhs, begin=no_begin, kinks=no_kinks, name: str = "dp5"):
    """Compile this module's Dormand-Prince 5(4) trial step and interval integrator with
    the right-hand side ``rhs`` and the hooks ``begin``, ``kinks`` bound in.

    Parameters
    ----------
    module : str
        ``__name__`` of the calling module (its file keys the numba cache; call this at
        its module level, after defining the three functions).
    rhs, begin, kinks : numba dispatchers
        ``rhs(ctx, W, ry, rdy, s, t)``, ``begin(ctx, W, t, h, last)``, ``kinks(ctx, W,
        h)`` (module docstring), compiled ``inline="always"``.
    name : str
        Prefix of the compiled functions' names, unique within ``module``.

    Returns
    -------
    (trial, interval)
        ``trial(ctx, W, n, t, h)``: one trial step (``_trial_template``: stages 2-6, the
        solution in R_YN, its derivative in R_K7); ``interval(ctx, W, n, n_err, n_check,
        t0, t_end, h, jh, rtol, locate, max_steps, k1_valid, counters)``: the adaptive
        integrator (``_interval_template``), returning ``(status, steps, t)``.

    Why bound, not passed: a compiled function that passes a dispatcher on as an
    argument makes its caller embed the dispatcher's Python address, and numba refuses
    to cache anything that links such code. The templates are compiled from their one
    source (this module) into ``module``'s namespace with the three names as globals, so
    that the calls are ordinary static calls (inlined like any other) and cached with the
    calling module (keyed on its sources, which include this module's:
    :mod:`acsr.nbcache`).
    """
    mod = sys.modules[module]
    src = "\n\n".join(textwrap.dedent(inspect.getsource(f)) for f in _TEMPLATES)
    trial_name, interval_name = f"{name}_trial", f"{name}_interval"
    src = (src.replace("def _trial_template(", f"def {trial_name}(")
           .replace("def _interval_template(", f"def {interval_name}(")
           .replace("dp5_trial(ctx, W, n, t, h_try)", f"{trial_name}(ctx, W, n, t, h_try)"))
    ns = dict(globals())
    ns.update(rhs=rhs, begin=begin, kinks=kinks, __name__=module)
    exec(compile(src, mod.__file__, "exec"), ns)  # noqa: S102  (this module's own source)
    trial = njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")(
        ns[trial_name])
    ns[trial_name] = trial
    # no reference counting in the step loop (``_nrt=False``): it allocates nothing, and
    # every array it touches is its caller's; with it, numba's incref/decref pairs on the
    # work array and on the arrays in ``ctx`` survive at every inlined call site (atomic
    # operations in the innermost loop), which the refcount pruning does not remove
    interval = njit(cache=True, error_model="numpy", fastmath=_FAST, _nrt=False)(
        ns[interval_name])
    ns[interval_name] = interval
    return trial, interval

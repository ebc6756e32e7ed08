"""Compiled integrator of the nonlinear Resonant EHA: the scalar kernel.

Composition (one definition of each piece)
------------------------------------------
* layout of ``p`` (``P_*``), ``y`` (``S_*``) and the outputs: :mod:`plants._eha_layout`
  (re-exported here);
* right-hand side: :func:`plants._eha_rhs.eha_rhs_rows` with the EHA at column 0 (plus the
  energy bookkeeping, :func:`_energy_rates`, which only this kernel integrates);
* Dormand-Prince 5(4) stepper: :func:`plants._dp5.make_stepper`'s interval (FSAL, RMS error
  norm per state scale, PI step control, kink location) bound to this module's ``begin``
  (the drive at the stage times), ``rhs`` and ``kinks``
  (:func:`plants._eha_rhs.eha_kink_fraction`);
* tableaux: :mod:`plants._tableau` (Dormand-Prince 5(4), and 8(5,3) for
  :func:`integrate_interval_853`).

Steps are clipped to the end of each sample interval (the command is held, the drive is
analytic: Taylor polynomials per interval, :func:`_drive_taylor`). Pressure states are
the "linear-fluid" pressures ``s`` of :func:`plants._components.smooth_floor`, so the
cavitation floor is smooth.

Status codes: 0 ok, 1 non-finite state, 2 state beyond its divergence bound,
3 step size underflow, 4 too many steps.

Compiled with the fast-math flags ``plants._components._FAST`` = False (strict IEEE).
numba's on-disk cache is keyed on the sources of every module a kernel compiles in
(:mod:`acsr.nbcache`), so a change to any of them recompiles.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from plants._components import _FAST, drive_displacement
from plants._dp5 import (
    CNT_KINK,
    CNT_LIMIT,
    CNT_REJECTED,
    CNT_RHS,
    CNT_STEPS,
    KINK_MIN_FRACTION,
    NORM_ABS,
    NORM_OFF,
    NORM_REL,
    PI_SAFETY,
    Q32_FLOOR,
    Q128_FLOOR,
    R_BOUND,
    R_K1,
    R_NORM,
    R_SCALE,
    R_USER,
    R_Y,
    R_YN,
    R_YT,
    end_tolerance,
    error_ratio_sq,
    make_stepper,
    min_step,
    nonfinite_step,
    pi_factor,
    start_size,
    state_status,
)
from plants._eha_layout import *  # noqa: F403  (P_*, S_*, N_*, OUTPUT_NAMES: re-exported)
from plants._eha_layout import (
    N_ERR,
    N_OUT,
    N_PARAM,
    N_STATE,
    OUTPUT_NAMES,
    P_A,
    P_B,
    P_BHO,
    P_CM,
    P_CP,
    P_KEL,
    P_KIL_NEG,
    P_KIL_POS,
    P_KLC,
    P_KT,
    P_METHOD,
    P_NINT,
    P_PREF,
    P_R,
    P_REFEED,
    P_RIGID,
    P_V1,
    P_V2,
    P_VHO,
    P_VOLTAGE,
    S_E_COMP,
    S_E_ELEC,
    S_E_GEAR,
    S_E_LEAK,
    S_E_MOTOR,
    S_E_PFRIC,
    S_E_PUMP,
    S_E_R,
    S_E_VALVE,
    S_E_VISC,
    S_H,
    S_I,
    S_Q02,
    S_THM,
    S_THP,
    S_X,
    S_XD,
    S_XV1,
)
from plants._eha_rhs import eha_kink_fraction, eha_rhs_rows
from plants._tableau import (
    DOP853_A,
    DOP853_B,
    DOP853_C,
    DOP853_E3,
    DOP853_E5,
    DOP853_STAGES,
)
from plants._tableau import DP5_A21 as A21
from plants._tableau import DP5_A31 as A31
from plants._tableau import DP5_A32 as A32
from plants._tableau import DP5_A41 as A41
from plants._tableau import DP5_A42 as A42
from plants._tableau import DP5_A43 as A43
from plants._tableau import DP5_A51 as A51
from plants._tableau import DP5_A52 as A52
from plants._tableau import DP5_A53 as A53
from plants._tableau import DP5_A54 as A54
from plants._tableau import DP5_A61 as A61
from plants._tableau import DP5_A62 as A62
from plants._tableau import DP5_A63 as A63
from plants._tableau import DP5_A64 as A64
from plants._tableau import DP5_A65 as A65
from plants._tableau import DP5_B1 as B1
from plants._tableau import DP5_B3 as B3
from plants._tableau import DP5_B4 as B4
from plants._tableau import DP5_B5 as B5
from plants._tableau import DP5_B6 as B6
from plants._tableau import DP5_C2 as C2
from plants._tableau import DP5_C3 as C3
from plants._tableau import DP5_C4 as C4
from plants._tableau import DP5_C5 as C5

# ---- debug counters (integrate_interval's ``counters``: plants._dp5's CNT_*) ------------
N_COUNTERS = CNT_LIMIT + N_ERR

# ---- rows of the integrator's work array (plants._dp5's rows, then this kernel's) --------
R_OUT = R_USER       # outputs
R_P = R_USER + 1     # parameter vector
R_DX = R_USER + 2    # Taylor coefficients of the drive x about the interval's middle
R_DXD = R_USER + 3   # ... and of x_dot (_drive_taylor)
R_DRV = R_USER + 4   # x, x_dot at the stages 2..6 of the current trial step (_begin)
N_ROWS = R_USER + 5
#: highest degree of the drive's Taylor polynomial over a sample interval
DRIVE_MAX_DEGREE = 16
N_WIDTH = max(N_PARAM, N_STATE, N_OUT)

# the Dormand-Prince 8(5,3) tableau (plants._tableau, from dop853.f), frozen into the
# compiled code as constants
R8_STAGES = DOP853_STAGES
R8_A = DOP853_A
R8_B = DOP853_B
R8_C = DOP853_C
R8_E3 = DOP853_E3
R8_E5 = DOP853_E5
#: the PI controller of the 5(4) steps (plants._dp5.pi_factor; name kept for the lanes)
_pi_factor = pi_factor

__all__ = ["OUTPUT_NAMES", "N_STATE", "N_PARAM", "N_OUT", "N_ERR", "advance_many_kernel",
           "advance_one_kernel", "advance_many_counted", "integrate_interval",
           "integrate_interval_853", "batch_kernel", "batch_kernel_serial", "rhs", "rhs_core",
           "A21", "A31", "A32", "A41", "A42", "A43", "A51", "A52", "A53", "A54", "A61", "A62",
           "A63", "A64", "A65", "B1", "B3", "B4", "B5", "B6", "C2", "C3", "C4", "C5",
           "KINK_MIN_FRACTION", "PI_SAFETY", "Q32_FLOOR", "Q128_FLOOR", "CNT_STEPS",
           "CNT_REJECTED", "CNT_RHS", "CNT_KINK", "CNT_LIMIT", "N_COUNTERS"]


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _energy_rates(W, rdy, p, p_elec, i, t_motor, wm, wp, t_c, dp, p1, p2, pac, f_fc, xd, x,
                  ds1, ds2, ds_ac, e_valve):
    """Power flows [W] integrated into the energy accumulators S_E_*."""
    W[rdy, S_E_ELEC] = p_elec
    W[rdy, S_E_R] = p[P_R] * i * i
    W[rdy, S_E_MOTOR] = t_motor * wm
    W[rdy, S_E_VISC] = (p[P_CM] * wm * wm
                        + (p[P_CP] * wm * wm if p[P_RIGID] > 0.5 else 0.0))
    W[rdy, S_E_PUMP] = t_c * wp + (0.0 if p[P_RIGID] > 0.5 else p[P_CP] * wp * wp)
    k_il = p[P_KIL_POS] if dp >= 0.0 else p[P_KIL_NEG]
    W[rdy, S_E_LEAK] = ((k_il + p[P_KLC]) * dp * dp
                        + p[P_KEL] * ((p1 - pac) ** 2 + (p2 - pac) ** 2))
    W[rdy, S_E_PFRIC] = f_fc * xd
    W[rdy, S_E_GEAR] = -p[P_A] * dp * xd
    v1 = p[P_V1] + p[P_A] * x
    v2 = p[P_V2] - p[P_A] * x
    pref = p[P_PREF]
    W[rdy, S_E_COMP] = ((p1 - pref) * v1 / p[P_B] * ds1 + (p2 - pref) * v2 / p[P_B] * ds2
                        + (pac - pref) * p[P_VHO] / p[P_BHO] * ds_ac)
    W[rdy, S_E_VALVE] = e_valve


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _rhs_rows(W, p, ry, rdy, command, x, xd):
    """The EHA's right-hand side (:func:`plants._eha_rhs.eha_rhs_rows` at column 0, outputs
    into row :data:`R_OUT`) on rows of the work array ``W``: state row ``ry``, derivative
    row ``rdy``; ``p`` the parameter vector (row :data:`R_P`). The derivatives of the
    states the mode does not have (the current in torque mode, the check valves in the
    enclosed circuit, the drive position and the step size) are 0; the energy
    accumulators' when they are integrated. Inlined (``inline="always"``), as are the
    other work-array helpers of the step loop: a compiled call that passes an array costs
    an atomic reference-count increment and decrement."""
    (f_net, p_elec, i, t_motor, wm, wp, t_c, dp, p1, p2, pac, f_fc, ds1, ds2, ds_ac,
     e_valve) = eha_rhs_rows(W, ry, rdy, 0, p, 0, command, x, xd, R_OUT, 0)
    refeed = p[P_REFEED] > 0.5
    if not refeed:
        if p[P_VOLTAGE] < 0.5:
            W[rdy, S_I] = 0.0
        for k in range(S_XV1, S_Q02 + 1):
            W[rdy, k] = 0.0
    # -- energy bookkeeping (only when integrated) ----------------------------------------
    if p[P_NINT] > N_ERR:
        _energy_rates(W, rdy, p, p_elec, i, t_motor, wm, wp, t_c, dp, p1, p2, pac, f_fc, xd,
                      x, ds1, ds2, ds_ac, e_valve)
    W[rdy, S_X] = 0.0
    W[rdy, S_XD] = 0.0
    W[rdy, S_H] = 0.0


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def rhs_core(y, dy, p, command, x, xd, out):
    """Time derivative ``dy`` of state ``y`` for command T [N m] and piston motion
    ``x`` [m], ``xd`` [m/s]; fills ``out`` (length N_OUT) with the outputs."""
    W = np.zeros((N_ROWS, N_WIDTH))
    W[R_P, :N_PARAM] = p
    W[R_Y, :N_STATE] = y
    _rhs_rows(W, W[R_P], R_Y, R_K1, command, x, xd)
    dy[:] = W[R_K1, :N_STATE]
    out[:] = W[R_OUT, :N_OUT]


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def rhs(t, y, dy, p, command, t0, phase0, omega, orders, amplitudes, phases, out):
    """Right-hand side at absolute time ``t`` [s] for a Drive starting at ``t0``."""
    x, xd, _ = drive_displacement(t - t0, phase0, omega, orders, amplitudes, phases)
    rhs_core(y, dy, p, command, x, xd, out)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _drive_coefficients(orders, amplitudes, phases):
    """Precomputed drive: (integer?, integer orders, a cos psi, a sin psi, max order)."""
    m = orders.shape[0]
    iorders = np.zeros(m, dtype=np.int64)
    ca = np.empty(m)
    sa = np.empty(m)
    ok = True
    nmax = 0
    for k in range(m):
        n = orders[k]
        if n != math.floor(n) or n < 1.0 or n > 64.0:
            ok = False
        else:
            iorders[k] = int(n)
            nmax = max(nmax, int(n))
        ca[k] = amplitudes[k] * math.cos(phases[k])
        sa[k] = amplitudes[k] * math.sin(phases[k])
    return ok, iorders, ca, sa, nmax


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _drive_xv(t, t0, phase0, omega, orders, amplitudes, phases, use_int, iorders, ca, sa):
    """x [m], x_dot [m/s] of the drive; integer orders by the angle-addition recurrence
    (one sin/cos per call instead of one per harmonic), same values as the general sum."""
    phi = phase0 + omega * (t - t0)
    x = 0.0
    xd = 0.0
    if use_int:
        s1 = math.sin(phi)
        c1 = math.cos(phi)
        sn = 0.0
        cn = 1.0
        n = 0
        for k in range(iorders.shape[0]):
            while n < iorders[k]:  # sin((n+1) phi), cos((n+1) phi)
                sn, cn = sn * c1 + cn * s1, cn * c1 - sn * s1
                n += 1
            # a sin(n phi + psi) = a cos(psi) sin(n phi) + a sin(psi) cos(n phi)
            x += ca[k] * sn + sa[k] * cn
            xd += n * omega * (ca[k] * cn - sa[k] * sn)
    else:
        for k in range(orders.shape[0]):
            w = orders[k] * omega
            arg = orders[k] * phi + phases[k]
            x += amplitudes[k] * math.sin(arg)
            xd += amplitudes[k] * w * math.cos(arg)
    return x, xd


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _rhs_drive_rows(W, p, t, y, dy, command, t0, phase0, omega, orders, amplitudes, phases,
                    use_int, iorders, ca, sa, out):
    """:func:`rhs` with the drive of :func:`_drive_xv`, on a work array from
    :func:`_work_array` (``p`` its parameter row, set once, no array allocated per call; same
    values as :func:`rhs_core`)."""
    x, xd = _drive_xv(t, t0, phase0, omega, orders, amplitudes, phases, use_int, iorders, ca, sa)
    for j in range(N_STATE):
        W[R_Y, j] = y[j]
    _rhs_rows(W, p, R_Y, R_K1, command, x, xd)
    for j in range(N_STATE):
        dy[j] = W[R_K1, j]
    for j in range(N_OUT):
        out[j] = W[R_OUT, j]


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _check(y, bound):
    """:func:`plants._dp5.check_rows` on a state vector: the first nonzero
    :func:`plants._dp5.state_status` of its error states."""
    for k in range(N_ERR):
        code = state_status(y[k], bound[k])
        if code != 0:
            return code
    return 0


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def angle_state(j):
    """Whether state ``j`` is an angle (motor, pump): in the error norm with the absolute
    weight ``rtol scale`` (:func:`norm_kind`), since its value, unlike its error, is
    irrelevant."""
    return j == S_THM or j == S_THP


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def norm_kind(j, volt, refeed):
    """Error-norm kind of state ``j`` (:data:`plants._dp5.NORM_OFF` / ``NORM_ABS`` /
    ``NORM_REL``), the one rule of the scalar kernel, its work array and the lane kernel:
    the winding current only in voltage mode and the check-valve states only in the
    refeeding circuit are in the norm (the others are held constant and would only dilute
    the RMS), the angles (:func:`angle_state`) with an absolute weight (their value is
    irrelevant)."""
    if (j == S_I and not volt) or (j >= S_XV1 and not refeed):
        return NORM_OFF
    return NORM_ABS if angle_state(j) else NORM_REL


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _n_error_states(n_err, refeed, volt):
    """Number of the first ``n_err`` states in the error norm (:func:`norm_kind` not
    ``NORM_OFF``; at least 1, the RMS divisor)."""
    k = 0
    for j in range(n_err):
        if norm_kind(j, volt, refeed) != NORM_OFF:
            k += 1
    return max(k, 1)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _sincos_small(d):
    """sin(d), cos(d); for |d| <= 0.05 by their Taylor series to d^11 / d^10 (truncation
    below 1e-19 relative, i.e. the library values to rounding), otherwise the library."""
    if abs(d) > 0.05:
        return math.sin(d), math.cos(d)
    d2 = d * d
    s = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0
                                                                      * (1.0 - d2 / 110.0)))))
    c = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0
                                                                 * (1.0 - d2 / 90.0))))
    return s, c


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _use_recurrence(orders, amplitudes, phases):
    use_int, iorders, ca, sa, nmax = _drive_coefficients(orders, amplitudes, phases)
    if use_int:  # the recurrence needs the orders ascending
        for a_ in range(iorders.shape[0] - 1):
            if iorders[a_ + 1] < iorders[a_]:
                use_int = False
    return use_int, iorders, ca, sa


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _drive_stage(s0, c0, phi0, dphi, omega, dc, use_int):
    """x [m], x_dot [m/s] of the drive at the fundamental phase ``phi0 + dphi`` given
    ``s0, c0 = sin(phi0), cos(phi0)``: one rotation by the small ``dphi`` instead of a
    library sin/cos per call (same values as :func:`_drive_xv` to rounding). ``dc`` is
    :func:`_drive_table` (one array, so that a call costs one reference count). Non-integer
    orders use ``phi0`` itself and the library sin/cos per harmonic."""
    m = dc.shape[1]
    if not use_int:
        phi = phi0 + dphi
        x = 0.0
        xd = 0.0
        for k in range(m):
            arg = dc[3, k] * phi + dc[5, k]
            x += dc[4, k] * math.sin(arg)
            xd += dc[4, k] * dc[3, k] * omega * math.cos(arg)
        return x, xd
    sd, cd = _sincos_small(dphi)
    s1 = s0 * cd + c0 * sd
    c1 = c0 * cd - s0 * sd
    x = 0.0
    xd = 0.0
    sn = 0.0
    cn = 1.0
    n = 0.0
    for k in range(m):
        while n < dc[0, k]:  # sin((n+1) phi), cos((n+1) phi)
            sn, cn = sn * c1 + cn * s1, cn * c1 - sn * s1
            n += 1.0
        x += dc[1, k] * sn + dc[2, k] * cn
        xd += n * omega * (dc[1, k] * cn - dc[2, k] * sn)
    return x, xd


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _drive_table(orders, amplitudes, phases):
    """(use_int, table): rows integer orders, a cos psi, a sin psi, orders, amplitudes,
    phases; ``use_int`` when the orders are integers 1..64 in ascending order."""
    use_int, iorders, ca, sa = _use_recurrence(orders, amplitudes, phases)
    m = orders.shape[0]
    dc = np.empty((6, m))
    for k in range(m):
        dc[0, k] = iorders[k]
        dc[1, k] = ca[k]
        dc[2, k] = sa[k]
        dc[3, k] = orders[k]
        dc[4, k] = amplitudes[k]
        dc[5, k] = phases[k]
    return use_int, dc


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _drive_degree(omega, dt, dc):
    """Degree of :func:`_drive_taylor`'s polynomial for this drive and interval, or -1."""
    wmax = 0.0
    for k in range(dc.shape[1]):
        wmax = max(wmax, abs(dc[3, k] * omega))
    r = wmax * 0.5 * dt
    term = 1.0
    for j in range(DRIVE_MAX_DEGREE + 1):
        term *= r / (j + 1.0)  # r^(j+1) / (j+1)!
        if term <= 1e-16:
            return j
    return -1


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _interval_end_drive(W, dt, phase0, omega, dc, orders, amplitudes, phases):
    """x [m], x_dot [m/s] at the end of the interval just integrated (from its polynomial
    when the interval had one, else the exact sum)."""
    deg = _drive_degree(omega, dt, dc)
    if deg >= 0:
        return _drive_poly(W, deg, 0.5 * dt)
    xe, xde, _ = drive_displacement(dt, phase0, omega, orders, amplitudes, phases)
    return xe, xde


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _drive_taylor(W, phase0, omega, dt, dc, use_int):
    """Taylor polynomials of the drive over one sample interval, about its middle: rows
    :data:`R_DX` (x [m]) and :data:`R_DXD` (x_dot [m/s]) of ``W`` get the coefficients of
    powers of ``u = tau - dt/2``. Returns the degree ``J`` of the x polynomial, the
    smallest with a truncation ``r^(J+1)/(J+1)! <= 1e-16`` of each harmonic's amplitude
    (``r = n_max omega dt / 2``; 10 for the default 20 Hz test at 2 kHz), or -1 when more
    than :data:`DRIVE_MAX_DEGREE` would be needed (the caller then rotates sin/cos per
    stage, :func:`_drive_stage`). One sin/cos per interval instead of one rotation per
    stage. The x_dot polynomial has degree ``J - 1``, so its truncation is ~(J+1)/r times
    larger (~3e-15 relative at the default); both agree with the exact sum to 1e-12 of
    the amplitude (tested)."""
    m = dc.shape[1]
    half = 0.5 * dt
    deg = _drive_degree(omega, dt, dc)
    if deg < 0:
        return -1
    for j in range(deg + 1):
        W[R_DX, j] = 0.0
    phi = phase0 + omega * half
    s1 = math.sin(phi)
    c1 = math.cos(phi)
    sn = 0.0
    cn = 1.0
    n = 0.0
    for k in range(m):
        if use_int:
            while n < dc[0, k]:  # sin((n+1) phi), cos((n+1) phi)
                sn, cn = sn * c1 + cn * s1, cn * c1 - sn * s1
                n += 1.0
            sa = dc[1, k] * sn + dc[2, k] * cn  # a sin(n phi + psi)
            ca = dc[1, k] * cn - dc[2, k] * sn  # a cos(n phi + psi)
        else:
            arg = dc[3, k] * phi + dc[5, k]
            sa = dc[4, k] * math.sin(arg)
            ca = dc[4, k] * math.cos(arg)
        w = dc[3, k] * omega
        f = 1.0  # w^j / j!
        for j in range(deg + 1):
            q = j % 4  # d^j/dtau^j sin = sin, cos, -sin, -cos
            v = sa if q == 0 else (ca if q == 1 else (-sa if q == 2 else -ca))
            W[R_DX, j] += f * v
            f *= w / (j + 1.0)
    for j in range(deg):
        W[R_DXD, j] = (j + 1.0) * W[R_DX, j + 1]
    return deg


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _drive_poly(W, deg, u):
    """x [m], x_dot [m/s] at ``u = tau - dt/2`` [s] from :func:`_drive_taylor` (Horner)."""
    x = W[R_DX, deg]
    xd = W[R_DXD, deg - 1] if deg > 0 else 0.0
    for j in range(deg - 1, -1, -1):
        x = x * u + W[R_DX, j]
    for j in range(deg - 2, -1, -1):
        xd = xd * u + W[R_DXD, j]
    return x, xd


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _drive_poly_stages(W, deg, u2, u3, u4, u5, u6):
    """:func:`_drive_poly` at the five later stage times of a step at once: five
    independent Horner chains interleaved, so that they run in parallel (a step's drive
    values depend only on its start and size)."""
    x2 = x3 = x4 = x5 = x6 = W[R_DX, deg]
    v = W[R_DXD, deg - 1] if deg > 0 else 0.0
    d2 = d3 = d4 = d5 = d6 = v
    for j in range(deg - 1, -1, -1):
        c = W[R_DX, j]
        x2 = x2 * u2 + c
        x3 = x3 * u3 + c
        x4 = x4 * u4 + c
        x5 = x5 * u5 + c
        x6 = x6 * u6 + c
    for j in range(deg - 2, -1, -1):
        c = W[R_DXD, j]
        d2 = d2 * u2 + c
        d3 = d3 * u3 + c
        d4 = d4 * u4 + c
        d5 = d5 * u5 + c
        d6 = d6 * u6 + c
    return x2, d2, x3, d3, x4, d4, x5, d5, x6, d6


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _begin(ctx, W, t, h_try, last):
    """``begin`` of the stepper (:func:`plants._dp5.make_stepper`): the drive x [m], x_dot [m/s] at
    the
    stage times 2..6 of the trial step ``[t, t + h_try]`` into row :data:`R_DRV` (stage
    ``s`` at columns ``2 (s - 2)``, ``2 (s - 2) + 1``; the step end, stage 7, shares stage
    6's). With the interval's Taylor polynomials (``deg >= 0``) the five values come from
    interleaved Horner chains (:func:`_drive_poly_stages`); otherwise by rotating the
    step start's sin/cos by each stage's small phase increment (:func:`_drive_stage`). A
    step that ends the interval (``last``) takes the drive at the interval end exactly."""
    (p, command, dc, use_int, deg, t0, dt, phase0, omega, s0, c0) = ctx
    half = 0.5 * dt
    u0 = (t - t0) - half  # step start relative to the interval's middle [s]
    if deg >= 0:
        (x2, d2, x3, d3, x4, d4, x5, d5, x6, d6) = _drive_poly_stages(
            W, deg, u0 + C2 * h_try, u0 + C3 * h_try, u0 + C4 * h_try, u0 + C5 * h_try,
            half if last else u0 + h_try)
    else:
        phs = phase0 + omega * (t - t0)
        ss, cs = _sincos_small(omega * (t - t0))
        sp = s0 * cs + c0 * ss
        cp = c0 * cs - s0 * ss
        wh = omega * h_try
        x2, d2 = _drive_stage(sp, cp, phs, C2 * wh, omega, dc, use_int)
        x3, d3 = _drive_stage(sp, cp, phs, C3 * wh, omega, dc, use_int)
        x4, d4 = _drive_stage(sp, cp, phs, C4 * wh, omega, dc, use_int)
        x5, d5 = _drive_stage(sp, cp, phs, C5 * wh, omega, dc, use_int)
        if last:
            x6, d6 = _drive_stage(s0, c0, phase0, omega * dt, omega, dc, use_int)
        else:
            x6, d6 = _drive_stage(sp, cp, phs, wh, omega, dc, use_int)
    W[R_DRV, 0] = x2
    W[R_DRV, 1] = d2
    W[R_DRV, 2] = x3
    W[R_DRV, 3] = d3
    W[R_DRV, 4] = x4
    W[R_DRV, 5] = d4
    W[R_DRV, 6] = x5
    W[R_DRV, 7] = d5
    W[R_DRV, 8] = x6
    W[R_DRV, 9] = d6


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _stage_rhs(ctx, W, ry, rdy, s, t):
    """``rhs`` of the stepper (:func:`plants._dp5.make_stepper`): :func:`_rhs_rows` with the
    drive of
    evaluation ``s`` (1: the interval start, from the polynomial at ``-dt/2`` or the
    start phase; 2..7: row :data:`R_DRV`, filled by :func:`_begin`)."""
    (p, command, dc, use_int, deg, t0, dt, phase0, omega, s0, c0) = ctx
    if s == 1:
        if deg >= 0:
            x, xd = _drive_poly(W, deg, -0.5 * dt)
        else:
            x, xd = _drive_stage(s0, c0, phase0, 0.0, omega, dc, use_int)
    else:
        k = 2 * (min(s, 6) - 2)
        x = W[R_DRV, k]
        xd = W[R_DRV, k + 1]
    _rhs_rows(W, p, ry, rdy, command, x, xd)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _kinks(ctx, W, h):
    """``kinks`` of the stepper (:func:`plants._dp5.make_stepper`): the free-play edges of eq
    5.5 and
    the ends of the pump-friction crossover band
    (:func:`plants._eha_rhs.eha_kink_fraction`)."""
    return eha_kink_fraction(W, 0, ctx[0], 0, h)


#: the Dormand-Prince 5(4) stepper with this kernel's drive, right-hand side and kinks
_eha_trial, _eha_interval = make_stepper(__name__, _stage_rhs, _begin, _kinks, name="_eha_dp5")


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def integrate_interval(y, t0, dt, p, command, phase0, omega, orders, amplitudes, phases,
                       rtol, scale, bound, max_steps, out, k1=None, k1_valid=False,
                       counters=None):
    """Integrate ``y`` in place from ``t0`` to ``t0 + dt`` [s]; fill ``out`` at the end.

    ``scale`` (N_ERR,) gives each state's absolute scale: the error weight is
    ``rtol * (scale + |y|)`` (angles: ``rtol * scale``, their absolute value is
    irrelevant). Returns (status, n_steps, t_reached).

    ``k1`` (N_STATE,), if given, holds the derivative at ``(t0, y)`` when ``k1_valid``
    (first-same-as-last across sample boundaries with an unchanged command and a
    continuous drive) and receives the derivative at the end. The step size continues
    from ``y[S_H]``. The drive comes from its Taylor polynomials over the interval
    (:func:`_drive_taylor`), or, for a drive too fast for them, from rotating sin/cos of
    the step's start phase by each stage's small phase increment (:func:`_drive_stage`).
    ``counters`` (int64, N_COUNTERS), if given, accumulates the CNT_* counts (steps,
    rejections, rhs evaluations, kink cuts, the state that dominates each step's error
    norm).

    Kink location (``P_METHOD`` 0): a trial step whose end lies across a free-play edge or
    an end of the pump-friction crossover band is abandoned and redone to end at the
    crossing (:func:`plants._dp5.make_stepper`), so that no step straddles a kink of the
    rhs; the step size then continues from the value before the cut. Same rhs, only the
    step placement changes.
    """
    W = _work_array(p, scale, bound)
    use_int, dc = _drive_table(orders, amplitudes, phases)
    return _interval_rows(W, use_int, dc, y, t0, dt, command, phase0, omega, rtol, max_steps,
                          out, k1, k1_valid, counters)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _work_array(p, scale, bound):
    """The integrator's work array with the parameter, scale, bound and error-norm rows
    filled (the norm kinds from :func:`norm_kind`)."""
    W = np.zeros((N_ROWS, N_WIDTH))
    for j in range(N_PARAM):
        W[R_P, j] = p[j]
    refeed = p[P_REFEED] > 0.5
    volt = p[P_VOLTAGE] > 0.5
    for j in range(N_ERR):
        W[R_SCALE, j] = scale[j]
        W[R_BOUND, j] = bound[j]
        W[R_NORM, j] = norm_kind(j, volt, refeed)
    return W


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _interval_rows(W, use_int, dc, y, t0, dt, command, phase0, omega, rtol, max_steps, out,
                   k1, k1_valid, counters):
    """One sample interval on a work array from :func:`_work_array` (reused across the
    intervals of :func:`advance_many_counted`: every row the step reads is written first,
    so reuse gives the same bits as a fresh array) and a drive table from
    :func:`_drive_table` (the drive's harmonics do not change within a run)."""
    for j in range(N_STATE):
        W[R_Y, j] = y[j]
        W[R_YT, j] = y[j]
        W[R_YN, j] = y[j]
    have_k1 = k1 is not None
    if have_k1 and k1_valid:
        for j in range(N_STATE):
            W[R_K1, j] = k1[j]
    status, steps, t = _dp5_rows(W, use_int, dc, t0, dt, command, phase0, omega, rtol,
                                 max_steps, have_k1 and k1_valid, counters)
    for j in range(N_STATE):
        y[j] = W[R_Y, j]
    for j in range(N_OUT):
        out[j] = W[R_OUT, j]
    if have_k1:
        for j in range(N_STATE):
            k1[j] = W[R_K1, j]
    return status, steps, t


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _dp5_rows(W, use_int, dc, t0, dt, command, phase0, omega, rtol, max_steps, k1_valid,
              counters):
    """The Dormand-Prince 5(4) interval of :func:`integrate_interval` on the work array:
    the stepper (:func:`plants._dp5.make_stepper`) with :func:`_begin`, :func:`_stage_rhs` and
    :func:`_kinks`."""
    p = W[R_P]
    n = int(p[P_NINT])
    n_err = min(n, N_ERR)
    h = start_size(W[R_Y, S_H], dt)
    deg = _drive_taylor(W, phase0, omega, dt, dc, use_int)
    s0 = 0.0
    c0 = 1.0
    if deg < 0:
        s0 = math.sin(phase0)
        c0 = math.cos(phase0)
    ctx = (p, command, dc, use_int, deg, t0, dt, phase0, omega, s0, c0)
    return _eha_interval(ctx, W, n, n_err, N_ERR, t0, t0 + dt, h, S_H, rtol, p[P_METHOD] < 0.5,
                         max_steps, k1_valid, counters)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def integrate_interval_853(y, t0, dt, p, command, phase0, omega, orders, amplitudes, phases,
                           rtol, scale, bound, max_steps, out):
    """As :func:`integrate_interval` with the Dormand-Prince 8(5,3) pair (12 stages + FSAL,
    error estimate of dop853.f, :mod:`plants._tableau`)."""
    n = int(p[P_NINT])
    n_err = min(n, N_ERR)
    refeed = p[P_REFEED] > 0.5
    volt = p[P_VOLTAGE] > 0.5
    n_act = _n_error_states(n_err, refeed, volt)
    ns = R8_STAGES
    kk = np.empty((ns + 1, N_STATE))
    yt = y.copy()
    yn = y.copy()
    t = t0
    t_end = t0 + dt
    h = start_size(y[S_H], dt)
    use_int, iorders, ca, sa, _ = _drive_coefficients(orders, amplitudes, phases)
    if use_int:
        for a_ in range(iorders.shape[0] - 1):
            if iorders[a_ + 1] < iorders[a_]:
                use_int = False
    W = _work_array(p, scale, bound)
    pw = W[R_P]
    k0 = np.empty(N_STATE)
    _rhs_drive_rows(W, pw, t, y, k0, command, t0, phase0, omega, orders, amplitudes, phases,
                    use_int, iorders, ca, sa, out)
    for j in range(n):
        kk[0, j] = k0[j]
    ktmp = np.empty(N_STATE)
    steps = 0
    h_min = min_step(t_end)
    tol_end = end_tolerance(t_end)
    while t < t_end:
        if steps >= max_steps:
            return 4, steps, t
        last = False
        if t + h >= t_end - tol_end:  # (no half-step rule: dop853.f's interval end)
            h_try = t_end - t
            last = True
        else:
            h_try = h
        for s in range(1, ns):
            for j in range(n):
                acc = 0.0
                for r in range(s):
                    acc += R8_A[s, r] * kk[r, j]
                yt[j] = y[j] + h_try * acc
            _rhs_drive_rows(W, pw, t + R8_C[s] * h_try, yt, ktmp, command, t0, phase0, omega,
                            orders, amplitudes, phases, use_int, iorders, ca, sa, out)
            for j in range(n):
                kk[s, j] = ktmp[j]
        for j in range(n):
            acc = 0.0
            for r in range(ns):
                acc += R8_B[r] * kk[r, j]
            yn[j] = y[j] + h_try * acc
        _rhs_drive_rows(W, pw, t + h_try, yn, ktmp, command, t0, phase0, omega, orders, amplitudes,
                        phases, use_int, iorders, ca, sa, out)
        for j in range(n):
            kk[ns, j] = ktmp[j]
        e5 = 0.0
        e3 = 0.0
        for j in range(n_err):
            kind = norm_kind(j, volt, refeed)
            if kind == NORM_OFF:
                continue
            a5 = 0.0
            a3 = 0.0
            for r in range(ns + 1):
                a5 += R8_E5[r] * kk[r, j]
                a3 += R8_E3[r] * kk[r, j]
            e5 += error_ratio_sq(kind, a5, rtol, scale[j], y[j], yn[j])
            e3 += error_ratio_sq(kind, a3, rtol, scale[j], y[j], yn[j])
        if e5 == 0.0 and e3 == 0.0:
            err = 0.0
        else:
            err = h_try * e5 / math.sqrt((e5 + 0.01 * e3) * n_act)
        if not math.isfinite(err):
            h, failed = nonfinite_step(h_try, h_min)
            if failed:
                for j in range(n):
                    y[j] = yn[j]
                return 1, steps, t
            continue
        steps += 1
        if err <= 1.0:
            t = t_end if last else t + h_try
            for j in range(n):
                y[j] = yn[j]
                kk[0, j] = kk[ns, j]
            status = _check(y, bound)
            if status != 0:
                return status, steps, t
            fac = 10.0 if err == 0.0 else min(10.0, max(0.2, 0.9 * err ** (-1.0 / 8.0)))
            h_new = h_try * fac
            if not last:
                h = h_new
            else:
                h = max(h, h_new) if h_try < h else h_new
            y[S_H] = h
        else:
            h = h_try * max(0.2, 0.9 * err ** (-1.0 / 8.0))
            if h < h_min:
                return 3, steps, t
    return 0, steps, t


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def advance_many_counted(y, t0, dt, commands, phase0, omega, orders, amplitudes, phases, p,
                         rtol, scale, bound, max_steps, outputs, counters, fsal=False,
                         first_index=0):
    """Run ``n = commands.shape[0]`` samples; outputs (n, N_OUT) at each sample's end.

    ``first_index`` ``k0``: the samples are samples ``k0 .. k0 + n - 1`` of a run started at
    ``t0`` (sample ``k`` starts at ``t0 + (k0 + k) dt``, as the run's own time base computes
    it: the step ends depend on the absolute times, so a block started at ``t0 + k0 dt``
    would differ in the last bits); ``commands``, ``phase0``, ``omega`` and ``outputs``
    hold the block's rows only. The block-stepped closed loop (``acsr.simulate``) runs its
    blocks so and equals the per-sample loop bit for bit.

    The step size always continues across samples. With ``fsal`` the derivative at a
    sample end is reused at the next sample's start when the command is unchanged and the
    drive continues (same rate, phase continuous), saving one rhs call per sample, but the
    result then differs from :meth:`advance` from the state alone in the last bits, so it
    is off by default. ``counters`` as in :func:`integrate_interval`.
    Returns (status, failing sample index or n, time reached [s], total steps).
    """
    out = np.empty(N_OUT)
    k1 = np.zeros(N_STATE)
    total = 0
    valid = False
    dp5 = not (0.5 < p[P_METHOD] < 1.5)
    W = _work_array(p, scale, bound)  # one work array and drive table for the whole run
    use_int, dc = _drive_table(orders, amplitudes, phases)
    for k in range(commands.shape[0]):
        tk = t0 + (first_index + k) * dt
        if k > 0:
            ph_prev = phase0[k - 1] + omega[k - 1] * dt
            valid = (valid and commands[k] == commands[k - 1] and omega[k] == omega[k - 1]
                     and abs(phase0[k] - ph_prev) <= 1e-12 * max(1.0, abs(ph_prev)))
        if p[P_VOLTAGE] < 0.5:
            y[S_I] = commands[k] / p[P_KT]  # torque mode: the current follows the command
        if dp5:
            status, steps, t = _interval_rows(W, use_int, dc, y, tk, dt, commands[k],
                                              phase0[k], omega[k], rtol, max_steps, out, k1,
                                              valid, counters)
        else:
            status, steps, t = integrate_interval_853(y, tk, dt, p, commands[k], phase0[k],
                                                      omega[k], orders, amplitudes, phases,
                                                      rtol, scale, bound, max_steps, out)
        # k1 now holds the derivative at the sample end; reusing it is off (fsal=False)
        # so that advance() from the state alone reproduces advance_many bit for bit
        valid = fsal and not (0.5 < p[P_METHOD] < 1.5)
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
    return 0, commands.shape[0], t0 + (first_index + commands.shape[0]) * dt, total


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def advance_many_kernel(y, t0, dt, commands, phase0, omega, orders, amplitudes, phases, p,
                        rtol, scale, bound, max_steps, outputs):
    """:func:`advance_many_counted` without counters."""
    return advance_many_counted(y, t0, dt, commands, phase0, omega, orders, amplitudes,
                                phases, p, rtol, scale, bound, max_steps, outputs, None)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def advance_one_kernel(y, t0, dt, command, phase0, omega, orders, amplitudes, phases, p, rtol,
                       scale, bound, max_steps, out):
    """One sample interval (the closed-loop path); returns (status, time reached).

    Status 5: the given state or command is not finite (checked before any work)."""
    if not (math.isfinite(command) and math.isfinite(t0) and math.isfinite(phase0)
            and math.isfinite(omega)):
        return 5, t0
    for j in range(y.shape[0]):
        if not math.isfinite(y[j]):
            return 5, t0
    if p[P_VOLTAGE] < 0.5:
        y[S_I] = command / p[P_KT]
    k1 = np.empty(N_STATE)
    counters = np.zeros(N_COUNTERS, dtype=np.int64)
    if 0.5 < p[P_METHOD] < 1.5:
        status, steps, t = integrate_interval_853(y, t0, dt, p, command, phase0, omega,
                                                  orders, amplitudes, phases, rtol, scale,
                                                  bound, max_steps, out)
        if status == 0:
            xe, xde, _ = drive_displacement(dt, phase0, omega, orders, amplitudes, phases)
            y[S_X] = xe
            y[S_XD] = xde
    else:  # the same sequence as advance_many_counted, so that both give the same bits
        W = _work_array(p, scale, bound)
        use_int, dc = _drive_table(orders, amplitudes, phases)
        status, steps, t = _interval_rows(W, use_int, dc, y, t0, dt, command, phase0, omega,
                                          rtol, max_steps, out, k1, False, counters)
        if status == 0:
            xe, xde = _interval_end_drive(W, dt, phase0, omega, dc, orders, amplitudes,
                                          phases)
            y[S_X] = xe
            y[S_XD] = xde
    return status, t


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _batch_member(m, y0, t0, dt, commands, phase0, omega, orders, amplitudes, phases, params,
                  rtol, scale, bound, max_steps, outputs, status):
    """Plant ``m`` of a batch: advance it and store its final state and status."""
    y = y0[m].copy()
    s, k, t, total = advance_many_kernel(y, t0, dt, commands[m], phase0, omega, orders,
                                         amplitudes, phases, params[m], rtol, scale[m],
                                         bound[m], max_steps, outputs[m])
    y0[m, :] = y
    status[m, 0] = s
    status[m, 1] = k


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def batch_kernel(y0, t0, dt, commands, phase0, omega, orders, amplitudes, phases, params,
                 rtol, scale, bound, max_steps, outputs, status):
    """N plants with different parameter vectors, in parallel (numba prange).

    ``y0`` (N, N_STATE) updated in place, ``commands`` (N, n), ``params`` (N, N_PARAM),
    ``outputs`` (N, n, N_OUT), ``status`` (N, 2): status code and failing sample.
    """
    for m in prange(y0.shape[0]):
        _batch_member(m, y0, t0, dt, commands, phase0, omega, orders, amplitudes, phases,
                      params, rtol, scale, bound, max_steps, outputs, status)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def batch_kernel_serial(y0, t0, dt, commands, phase0, omega, orders, amplitudes, phases,
                        params, rtol, scale, bound, max_steps, outputs, status):
    """Serial twin of :func:`batch_kernel` (for joblib workers and timing)."""
    for m in range(y0.shape[0]):
        _batch_member(m, y0, t0, dt, commands, phase0, omega, orders, amplitudes, phases,
                      params, rtol, scale, bound, max_steps, outputs, status)

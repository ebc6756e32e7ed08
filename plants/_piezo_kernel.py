"""Compiled right-hand side and adaptive integrator of the piezo pump (private).

State ``y`` (N_STATE = 9):

====  =========================================================================  ======
0     chamber stored volume w: compression of fluid, stack and walls minus the   m^3
      vapour cavity; P = P_Va + K max(w, 0), cavity volume max(-w, 0)
1-3   inlet valve lift, velocity, orifice flow (plants.poppet)                   m, m/s, m^3/s
4-6   outlet valve lift, velocity, orifice flow                                   m, m/s, m^3/s
7     cumulative volume in through the inlet valve                               m^3
8     cumulative volume out through the outlet valve                             m^3
====  =========================================================================  ======

Integrator: the Dormand-Prince 5(4) trial step of :func:`plants._dp5.make_stepper` (tableau
:mod:`plants._tableau`) with FSAL and the elementary (non-PI) step-size controller, error
norm RMS of ``err / (atol + rtol |y|)``, stepping exactly onto every output time.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plants._dp5 import (
    R_K1,
    R_K3,
    R_K4,
    R_K5,
    R_K6,
    R_K7,
    R_USER,
    R_Y,
    R_YN,
    accepted_step,
    make_stepper,
    step_accepted,
)
from plants._tableau import dp5_error
from plants.poppet import (
    I_AREA_MAX,
    I_AREA_MIN,
    ideal_valve_flow,
    poppet_derivatives,
    poppet_flow,
    poppet_flow_seated,
    poppet_orifice_area,
)

N_STATE = 9

# Indices of the pump constant vector.
J_AREA = 0          #: chamber area A_Ch [m^2]
J_K = 1             #: total volumetric stiffness K [Pa/m^3] (eq 3.10)
J_P_VAP = 2         #: vapour pressure (cavitation floor) [Pa]
J_P_IN = 3          #: supply pressure at the inlet valve (thesis "downstream") [Pa]
J_P_OUT = 4         #: load pressure at the outlet valve (thesis "upstream") [Pa]
J_HALF_STROKE = 5   #: half the free stroke d_Fr / 2 [m]
J_OMEGA = 6         #: driving angular frequency 2 pi f [rad/s]
J_IDEAL = 7         #: 1.0: instantaneous pressure-difference valves, 0.0: poppets
J_SEAT = 8          #: 1.0: count the displacement A_Va u also while pressed into the seat
J_CLAMP = 9         #: 1.0: saturated-integrator cavitation (no cavity volume; not conservative)
N_PUMP = 10

#: Status codes of :func:`integrate`.
OK, NON_FINITE, STEP_TOO_SMALL, TOO_MANY_STEPS = 0, 1, 2, 3


@njit(cache=True)
def chamber_pressure(w, p):
    """Chamber pressure from the stored volume [Pa]; cavitation floor at P_Va (eq 3.5)."""
    return p[J_P_VAP] + p[J_K] * max(w, 0.0)


@njit(cache=True)
def _flows(w, x_in, v_in, q0_in, x_out, v_out, q0_out, p, cin, cout):
    """:func:`flows` from the state values (stored volume, the valves' lift, velocity and
    orifice flow)."""
    pc = chamber_pressure(w, p)
    if p[J_IDEAL] > 0.5:
        q_in = ideal_valve_flow(p[J_P_IN], pc, cin)
        q_out = ideal_valve_flow(pc, p[J_P_OUT], cout)
    elif p[J_SEAT] > 0.5:
        q_in = poppet_flow(v_in, q0_in, cin)      # eq 3.11 literally
        q_out = poppet_flow(v_out, q0_out, cout)
    else:
        q_in = poppet_flow_seated(x_in, v_in, q0_in, cin)    # eq 3.11 off the seat
        q_out = poppet_flow_seated(x_out, v_out, q0_out, cout)
    return pc, q_in, q_out


@njit(cache=True)
def flows(y, p, cin, cout):
    """(chamber pressure [Pa], inlet flow [m^3/s], outlet flow [m^3/s])."""
    return _flows(y[0], y[1], y[2], y[3], y[4], y[5], y[6], p, cin, cout)


@njit(cache=True)
def _rates(t, w, x_in, v_in, q0_in, x_out, v_out, q0_out, p, cin, cout):
    """dy/dt at time t [s] from the first seven state values (the cumulative volumes do
    not enter): a tuple of the nine derivatives."""
    pc, q_in, q_out = _flows(w, x_in, v_in, q0_in, x_out, v_out, q0_out, p, cin, cout)
    # stack free displacement s = d/2 (1 - cos wt); the stack compliance is in K (eq 3.7)
    s_dot = p[J_HALF_STROKE] * p[J_OMEGA] * math.sin(p[J_OMEGA] * t)
    dw = p[J_AREA] * s_dot + q_in - q_out    # continuity, dP = K dV (eq 3.5)
    if p[J_CLAMP] > 0.5 and w <= 0.0 and dw < 0.0:
        dw = 0.0                             # pressure held at the floor, volume lost
    if p[J_IDEAL] > 0.5:
        dx1 = dv1 = dq1 = dx2 = dv2 = dq2 = 0.0
    else:
        dx1, dv1, dq1 = poppet_derivatives(x_in, v_in, q0_in, p[J_P_IN], pc, cin)
        dx2, dv2, dq2 = poppet_derivatives(x_out, v_out, q0_out, pc, p[J_P_OUT], cout)
    return dw, dx1, dv1, dq1, dx2, dv2, dq2, q_in, q_out


@njit(cache=True)
def rhs(t, y, p, cin, cout, dy):
    """Fill ``dy`` with dy/dt at time t [s]."""
    d = _rates(t, y[0], y[1], y[2], y[3], y[4], y[5], y[6], p, cin, cout)
    for i in range(N_STATE):
        dy[i] = d[i]


@njit(cache=True, inline="always")
def _rhs_rows(ctx, W, ry, rdy, s, t):
    """:func:`rhs` on rows of a :mod:`plants._dp5` work array (its ``rhs`` contract);
    ``ctx = (p, cin, cout)``."""
    p, cin, cout = ctx
    d = _rates(t, W[ry, 0], W[ry, 1], W[ry, 2], W[ry, 3], W[ry, 4], W[ry, 5], W[ry, 6], p,
               cin, cout)
    for i in range(N_STATE):
        W[rdy, i] = d[i]


#: the Dormand-Prince 5(4) trial step with the pump's right-hand side; the step control
#: below keeps the pump's own error weights (``atol + rtol |y|``), elementary controller
#: and ``h_max`` (its recorded results), with the stepper's accept rule and accepted-step
#: update (plants._dp5)
_piezo_trial, _ = make_stepper(__name__, _rhs_rows, name="_piezo_dp5")


@njit(cache=True)
def rhs_vector(t, y, p, cin, cout):
    """dy/dt as a new array (for scipy's solve_ivp reference)."""
    dy = np.empty(N_STATE)
    rhs(t, y, p, cin, cout, dy)
    return dy


@njit(cache=True)
def outputs(y, p, cin, cout):
    """Signals at one state: pressure, q_in, q_out, area_in, area_out, cavity volume."""
    pc, q_in, q_out = flows(y, p, cin, cout)
    if p[J_IDEAL] > 0.5:
        a_in = cin[I_AREA_MAX] if p[J_P_IN] > pc else cin[I_AREA_MIN]
        a_out = cout[I_AREA_MAX] if pc > p[J_P_OUT] else cout[I_AREA_MIN]
    else:
        a_in = poppet_orifice_area(y[1], cin)
        a_out = poppet_orifice_area(y[4], cout)
    return pc, q_in, q_out, a_in, a_out, max(-y[0], 0.0)


@njit(cache=True)
def integrate(y0, t_out, p, cin, cout, rtol, atol, h_max, max_steps):
    """Integrate from ``t_out[0]`` through every time in ``t_out``.

    Returns ``(Y, status, t_fail, n_accepted, n_rejected)`` with ``Y`` of shape
    (len(t_out), N_STATE), ``Y[0] = y0``.
    """
    n_out = t_out.shape[0]
    n = y0.shape[0]
    Y = np.empty((n_out, n))
    Y[0] = y0
    W = np.empty((R_USER, n))  # the stepper's rows (error scales: atol, below)
    for i in range(n):
        W[R_Y, i] = y0[i]
    ctx = (p, cin, cout)
    t = t_out[0]
    _rhs_rows(ctx, W, R_Y, R_K1, 1, t)
    h = min(h_max, 1e-7)
    n_acc = 0
    n_rej = 0
    for j in range(1, n_out):
        t_end = t_out[j]
        while t < t_end:
            if n_acc + n_rej >= max_steps:
                return Y, TOO_MANY_STEPS, t, n_acc, n_rej
            last = False
            h_prop = h
            if t + h >= t_end:
                h = t_end - t
                last = True
            _piezo_trial(ctx, W, n, t, h)
            err = 0.0
            finite = True
            for i in range(n):
                e = dp5_error(h, W[R_K1, i], W[R_K3, i], W[R_K4, i], W[R_K5, i], W[R_K6, i],
                              W[R_K7, i])
                sc = atol[i] + rtol * max(abs(W[R_Y, i]), abs(W[R_YN, i]))
                err += (e / sc) ** 2
                if not (math.isfinite(W[R_YN, i]) and math.isfinite(W[R_K7, i])):
                    finite = False
            err = math.sqrt(err / n)
            if not finite:
                err = 1e10
            if step_accepted(err):
                for i in range(n):
                    W[R_Y, i] = W[R_YN, i]
                    W[R_K1, i] = W[R_K7, i]
                n_acc += 1
                fac = 0.9 * err ** -0.2 if err > 1e-10 else 5.0
                # the stepper's rule (a step shortened to the output time keeps the longer
                # of the proposed and the carried size), then the pump's h_max
                t, h_next = accepted_step(t, t_end, last, h_prop, h, min(5.0, max(0.2, fac)),
                                          last)
                h = min(h_next, h_max)
            else:
                n_rej += 1
                h = h * max(0.1, 0.9 * err ** -0.2)
                if h < 1e-15 * max(1.0, abs(t)):
                    if not finite:
                        return Y, NON_FINITE, t, n_acc, n_rej
                    return Y, STEP_TOO_SMALL, t, n_acc, n_rej
        for i in range(n):
            Y[j, i] = W[R_Y, i]
    return Y, OK, t, n_acc, n_rej

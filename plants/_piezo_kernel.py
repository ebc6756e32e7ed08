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

Integrator: Dormand-Prince 5(4) with FSAL and the standard (non-PI) step-size controller, error
norm RMS of ``err / (atol + rtol |y|)``, stepping exactly onto every output time.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from plants.poppet import (I_AREA_MAX, I_AREA_MIN, ideal_valve_flow, poppet_derivatives,
                           poppet_flow, poppet_flow_seated, poppet_orifice_area)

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
def flows(y, p, cin, cout):
    """(chamber pressure [Pa], inlet flow [m^3/s], outlet flow [m^3/s])."""
    pc = chamber_pressure(y[0], p)
    if p[J_IDEAL] > 0.5:
        q_in = ideal_valve_flow(p[J_P_IN], pc, cin)
        q_out = ideal_valve_flow(pc, p[J_P_OUT], cout)
    elif p[J_SEAT] > 0.5:
        q_in = poppet_flow(y[2], y[3], cin)      # eq 3.11 literally
        q_out = poppet_flow(y[5], y[6], cout)
    else:
        q_in = poppet_flow_seated(y[1], y[2], y[3], cin)    # eq 3.11 off the seat
        q_out = poppet_flow_seated(y[4], y[5], y[6], cout)
    return pc, q_in, q_out


@njit(cache=True)
def rhs(t, y, p, cin, cout, dy):
    """Fill ``dy`` with dy/dt at time t [s]."""
    pc, q_in, q_out = flows(y, p, cin, cout)
    # stack free displacement s = d/2 (1 - cos wt); the stack compliance is in K (eq 3.7)
    s_dot = p[J_HALF_STROKE] * p[J_OMEGA] * math.sin(p[J_OMEGA] * t)
    dy[0] = p[J_AREA] * s_dot + q_in - q_out    # continuity, dP = K dV (eq 3.5)
    if p[J_CLAMP] > 0.5 and y[0] <= 0.0 and dy[0] < 0.0:
        dy[0] = 0.0                             # pressure held at the floor, volume lost
    if p[J_IDEAL] > 0.5:
        for i in range(1, 7):
            dy[i] = 0.0
    else:
        dx, dv, dq = poppet_derivatives(y[1], y[2], y[3], p[J_P_IN], pc, cin)
        dy[1] = dx
        dy[2] = dv
        dy[3] = dq
        dx, dv, dq = poppet_derivatives(y[4], y[5], y[6], pc, p[J_P_OUT], cout)
        dy[4] = dx
        dy[5] = dv
        dy[6] = dq
    dy[7] = q_in
    dy[8] = q_out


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


# Dormand-Prince 5(4) tableau
_C2, _C3, _C4, _C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0,
                                49.0 / 176.0, -5103.0 / 18656.0)
_B1, _B3, _B4, _B5, _B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
_E1, _E3, _E4, _E5, _E6, _E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0,
                                -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0)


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
    y = y0.copy()
    t = t_out[0]
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    k5 = np.empty(n)
    k6 = np.empty(n)
    k7 = np.empty(n)
    yt = np.empty(n)
    y5 = np.empty(n)
    rhs(t, y, p, cin, cout, k1)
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
            for i in range(n):
                yt[i] = y[i] + h * _A21 * k1[i]
            rhs(t + _C2 * h, yt, p, cin, cout, k2)
            for i in range(n):
                yt[i] = y[i] + h * (_A31 * k1[i] + _A32 * k2[i])
            rhs(t + _C3 * h, yt, p, cin, cout, k3)
            for i in range(n):
                yt[i] = y[i] + h * (_A41 * k1[i] + _A42 * k2[i] + _A43 * k3[i])
            rhs(t + _C4 * h, yt, p, cin, cout, k4)
            for i in range(n):
                yt[i] = y[i] + h * (_A51 * k1[i] + _A52 * k2[i] + _A53 * k3[i] + _A54 * k4[i])
            rhs(t + _C5 * h, yt, p, cin, cout, k5)
            for i in range(n):
                yt[i] = y[i] + h * (_A61 * k1[i] + _A62 * k2[i] + _A63 * k3[i] + _A64 * k4[i]
                                    + _A65 * k5[i])
            rhs(t + h, yt, p, cin, cout, k6)
            for i in range(n):
                y5[i] = y[i] + h * (_B1 * k1[i] + _B3 * k3[i] + _B4 * k4[i] + _B5 * k5[i]
                                    + _B6 * k6[i])
            rhs(t + h, y5, p, cin, cout, k7)
            err = 0.0
            finite = True
            for i in range(n):
                e = h * (_E1 * k1[i] + _E3 * k3[i] + _E4 * k4[i] + _E5 * k5[i] + _E6 * k6[i]
                         + _E7 * k7[i])
                sc = atol[i] + rtol * max(abs(y[i]), abs(y5[i]))
                err += (e / sc) ** 2
                if not (math.isfinite(y5[i]) and math.isfinite(k7[i])):
                    finite = False
            err = math.sqrt(err / n)
            if not finite:
                err = 1e10
            if err <= 1.0:
                t = t_end if last else t + h
                for i in range(n):
                    y[i] = y5[i]
                    k1[i] = k7[i]
                n_acc += 1
                fac = 0.9 * err ** -0.2 if err > 1e-10 else 5.0
                h_new = h * min(5.0, max(0.2, fac))
                if not last:
                    h = min(h_new, h_max)
                else:
                    h = min(max(h_prop, h_new), h_max)
            else:
                n_rej += 1
                h = h * max(0.1, 0.9 * err ** -0.2)
                if h < 1e-15 * max(1.0, abs(t)):
                    if not finite:
                        return Y, NON_FINITE, t, n_acc, n_rej
                    return Y, STEP_TOO_SMALL, t, n_acc, n_rej
        Y[j] = y
    return Y, OK, t, n_acc, n_rej

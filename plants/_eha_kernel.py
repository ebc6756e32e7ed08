"""Compiled right-hand side and integrator of the nonlinear Resonant EHA.

Layout
------
``p``  float64 parameter vector, indices ``P_*`` (built by :mod:`plants.eha`).
``y``  float64 state vector, indices ``S_*``: the physical states (first ``N_ERR``, which
       the error control sees), energy accumulators (integrated exactly alongside, for the
       energy bookkeeping) and the last accepted step size (so that a state fully
       determines the continuation).

Integrator: Dormand-Prince 5(4) with FSAL, RMS error norm per state scale, PI step
control, steps clipped to the end of each sample interval (the command is held, the
drive is analytic). Pressure states are the "linear-fluid" pressures ``s`` of
:func:`plants._components.smooth_floor`, so the cavitation floor is smooth.

Status codes: 0 ok, 1 non-finite state, 2 state beyond its divergence bound,
3 step size underflow, 4 too many steps.

Compiled with the fast-math flags ``plants._components._FAST`` = False (strict IEEE).
numba's on-disk cache keys each function on the content of its own source file only:
after changing ``_FAST`` or any function of :mod:`plants._components` /
:mod:`plants.poppet`, change this line too (or delete ``plants/__pycache__/*.nb*``),
otherwise the cached kernel keeps the old inlined code (last layout change: square-root
PI controller). :mod:`plants._eha_lanes` compiles several of these functions in as well:
its cache goes stale the same way (delete the files).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from plants._components import (
    _FAST,
    accumulator_rate,
    chamber_pressure_rates,
    drive_displacement,
    free_play_torque,
    net_force,
    piston_friction,
    pump_coulomb_friction,
    pump_flows,
    smooth_floor,
)
from plants.poppet import N_CONST as POPPET_N, poppet_derivatives, poppet_flow_seated

# ---- parameter vector ----------------------------------------------------------------
P_IM = 0          # motor-side inertia [kg m^2]
P_KT = 1          # torque constant [N m/A]
P_KC = 2          # back-EMF constant [V s/rad]
P_R = 3           # winding resistance [ohm]
P_L = 4           # winding inductance [H]
P_CM = 5          # motor-shaft viscous loss [N m s/rad]
P_D = 6           # pump displacement [m^3/rad]
P_KIL_POS = 7     # pump internal leakage, P1 > P2 [m^3/(s Pa)]
P_KIL_NEG = 8     # pump internal leakage, P1 < P2 [m^3/(s Pa)]
P_KEL = 9         # pump external leakage [m^3/(s Pa)]
P_FC_POS = 10     # pump Coulomb friction, positive rotation [N m]
P_FC_NEG = 11     # pump Coulomb friction, negative rotation [N m]
P_FC_GRAD = 12    # pump friction crossover gradient [N m s/rad]
P_IP = 13         # pump gear inertia [kg m^2]
P_CP = 14         # pump gear viscous loss [N m s/rad]
P_FP = 15         # free-play half-width theta_Fp of eq 5.5 [rad]
P_KT_SHAFT = 16   # split-shaft stiffness [N m/rad]
P_A = 17          # piston area [m^2]
P_FMX = 18        # piston Coulomb friction [N]
P_CCF = 19        # piston friction crossover gradient [N s/m]
P_KLC = 20        # piston internal leakage [m^3/(s Pa)]
P_B = 21          # bulk modulus [Pa]
P_V1 = 22         # chamber 1 initial volume [m^3]
P_V2 = 23         # chamber 2 initial volume [m^3]
P_PV = 24         # cavitation floor, absolute [Pa]
P_PW = 25         # cavitation floor width [Pa] (0: no floor)
P_K = 26          # strut stiffness [N/m]
P_VHO = 27        # hose volume [m^3]
P_BHO = 28        # hose bulk modulus [Pa]
P_REFEED = 29     # 1.0: refeeding circuit with check valves, 0.0: enclosed
P_VOLTAGE = 30    # 1.0: voltage mode (winding + current loop), 0.0: torque mode
P_RIGID = 31      # 1.0: rigid shaft (no split shaft), 0.0: split shaft of eq 5.5-5.6
P_KP = 32         # current-loop proportional gain [V/A]
P_PREF = 33       # reference pressure for the compression energy [Pa]
P_NINT = 34       # number of leading states integrated (7, 8, 14 or 24; see eha._pack)
P_METHOD = 35     # 0.0: Dormand-Prince 5(4) with kink location, 1.0: Dormand-Prince 8(5,3),
                  # 2.0: Dormand-Prince 5(4) without kink location
P_VSUP = 36       # drive's supply voltage limit |E| <= P_VSUP [V] (voltage mode)
P_INV_IM = 37     # 1 / P_IM [1/(kg m^2)] (a multiplication per rhs instead of a division)
P_INV_IP = 38     # 1 / P_IP [1/(kg m^2)]
P_VALVE = 39      # start of the packed poppet constants (plants.poppet)
N_PARAM = P_VALVE + POPPET_N

# ---- state vector --------------------------------------------------------------------
S_THM = 0     # motor angle [rad]
S_WM = 1      # motor speed [rad/s]
S_THP = 2     # pump angle [rad]
S_WP = 3      # pump speed [rad/s]
S_S1 = 4      # chamber 1 linear-fluid pressure [Pa]
S_S2 = 5      # chamber 2 linear-fluid pressure [Pa]
S_SAC = 6     # accumulator linear-fluid pressure [Pa]
S_I = 7       # winding current [A]
S_XV1 = 8     # check valve 1 lift [m]
S_VV1 = 9     # check valve 1 velocity [m/s]
S_Q01 = 10    # check valve 1 orifice flow [m^3/s]
S_XV2 = 11
S_VV2 = 12
S_Q02 = 13
N_ERR = 14
S_E_ELEC = 14     # electrical input energy [J]
S_E_R = 15        # winding copper loss [J]
S_E_MOTOR = 16    # mechanical energy delivered by the motor to the rotor [J]
S_E_VISC = 17     # motor-shaft viscous loss [J]
S_E_PUMP = 18     # pump friction loss (Coulomb + viscous) [J]
S_E_LEAK = 19     # leakage loss (pump internal/external, piston) [J]
S_E_PFRIC = 20    # piston friction loss [J]
S_E_GEAR = 21     # work done by the gearbox on the fluid through the piston [J]
S_E_COMP = 22     # compression work stored in chambers and hose [J]
S_E_VALVE = 23    # check-valve throttling loss [J]
S_X = 24          # piston position at the state's time [m] (from the drive)
S_XD = 25         # piston velocity at the state's time [m/s]
S_H = 26          # last accepted step [s]
N_STATE = 27

# ---- outputs -------------------------------------------------------------------------
OUTPUT_NAMES = (
    "F_net", "P1", "P2", "theta_m", "omega_m", "theta_p", "omega_p", "current", "x",
    "x_dot", "torque", "electrical_power", "shaft_torque", "pump_torque", "P_acc", "Q_c1",
    "Q_c2", "Q_1f", "voltage",
)
N_OUT = len(OUTPUT_NAMES)

# ---- debug counters (integrate_interval's ``counters``) ---------------------------------
CNT_STEPS = 0      # attempted steps (accepted + rejected by the error test)
CNT_REJECTED = 1   # steps rejected by the error test
CNT_RHS = 2        # right-hand-side evaluations
CNT_KINK = 3       # attempts abandoned because they crossed a kink (redone to end on it)
CNT_LIMIT = 4      # CNT_LIMIT + j: steps whose error norm is dominated by state j
N_COUNTERS = CNT_LIMIT + N_ERR

#: kink location ignores crossings in the first KINK_MIN_FRACTION of a step (a step that
#: starts on a kink it has just been placed at)
KINK_MIN_FRACTION = 1e-6

# ---- rows of the integrator's work array (one 2-D array: one reference count per call) --
R_Y = 0        # state at the step start
R_YT = 1       # stage state
R_YN = 2       # state at the step end
R_K1 = 3       # R_K1 .. R_K1 + 6: the seven stage derivatives
R_OUT = 10     # outputs
R_P = 11       # parameter vector
R_SCALE = 12   # error scales (N_ERR)
R_BOUND = 13   # divergence bounds (N_ERR)
R_DX = 14      # Taylor coefficients of the drive x about the interval's middle (_drive_taylor)
R_DXD = 15     # ... and of x_dot
N_ROWS = 16
#: highest degree of the drive's Taylor polynomial over a sample interval
DRIVE_MAX_DEGREE = 16
N_WIDTH = max(N_PARAM, N_STATE, N_OUT)

# PI step-size controller of the 5(4) pair (Hairer & Wanner II.4): h_new = h * safety *
# err^-alpha * err_old^beta, with alpha = 9/64 (Hairer's 0.7/5 = 0.14) and beta = 5/128
# (~0.04) so that both powers are products of square roots (_pi_factor): correctly rounded,
# hence the same bits in the scalar and the lane (SIMD) kernel, where a library log/exp
# per step would keep the loop scalar
PI_SAFETY = 0.9
ERR_OLD_FLOOR = 1e-4  # floor of the remembered error
Q32_FLOOR = math.sqrt(math.sqrt(math.sqrt(math.sqrt(math.sqrt(ERR_OLD_FLOOR)))))  # its 1/32 power
Q128_FLOOR = math.sqrt(math.sqrt(Q32_FLOOR))  # ... and 1/128 power

# Dormand-Prince 5(4) tableau
A21 = 1.0 / 5.0
A31, A32 = 3.0 / 40.0, 9.0 / 40.0
A41, A42, A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
A51, A52, A53, A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
A61, A62, A63, A64, A65 = (9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0,
                           -5103.0 / 18656.0)
B1, B3, B4, B5, B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
E1 = 71.0 / 57600.0
E3 = -71.0 / 16695.0
E4 = 71.0 / 1920.0
E5 = -17253.0 / 339200.0
E6 = 22.0 / 525.0
E7 = -1.0 / 40.0
C2, C3, C4, C5 = 0.2, 0.3, 0.8, 8.0 / 9.0

# Dormand-Prince 8(5,3) tableau (Hairer, Norsett & Wanner; the coefficients scipy's
# DOP853 uses), frozen into the compiled code as constants.
from scipy.integrate._ivp import dop853_coefficients as _d8  # noqa: E402

R8_STAGES = _d8.N_STAGES
R8_A = np.ascontiguousarray(_d8.A[:R8_STAGES, :R8_STAGES])
R8_B = np.ascontiguousarray(_d8.B)
R8_C = np.ascontiguousarray(_d8.C[:R8_STAGES])
R8_E3 = np.ascontiguousarray(_d8.E3)
R8_E5 = np.ascontiguousarray(_d8.E5)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _energy_rates(W, rdy, p_elec, i, t_motor, wm, wp, t_c, dp, p1, p2, pac, f_fc, xd, x,
                  ds1, ds2, ds_ac, e_valve):
    """Power flows [W] integrated into the energy accumulators S_E_*."""
    W[rdy, S_E_ELEC] = p_elec
    W[rdy, S_E_R] = W[R_P, P_R] * i * i
    W[rdy, S_E_MOTOR] = t_motor * wm
    W[rdy, S_E_VISC] = (W[R_P, P_CM] * wm * wm
                        + (W[R_P, P_CP] * wm * wm if W[R_P, P_RIGID] > 0.5 else 0.0))
    W[rdy, S_E_PUMP] = t_c * wp + (0.0 if W[R_P, P_RIGID] > 0.5 else W[R_P, P_CP] * wp * wp)
    k_il = W[R_P, P_KIL_POS] if dp >= 0.0 else W[R_P, P_KIL_NEG]
    W[rdy, S_E_LEAK] = ((k_il + W[R_P, P_KLC]) * dp * dp
                    + W[R_P, P_KEL] * ((p1 - pac) ** 2 + (p2 - pac) ** 2))
    W[rdy, S_E_PFRIC] = f_fc * xd
    W[rdy, S_E_GEAR] = -W[R_P, P_A] * dp * xd
    v1 = W[R_P, P_V1] + W[R_P, P_A] * x
    v2 = W[R_P, P_V2] - W[R_P, P_A] * x
    pref = W[R_P, P_PREF]
    W[rdy, S_E_COMP] = ((p1 - pref) * v1 / W[R_P, P_B] * ds1 + (p2 - pref) * v2 / W[R_P, P_B] * ds2
                    + (pac - pref) * W[R_P, P_VHO] / W[R_P, P_BHO] * ds_ac)
    W[rdy, S_E_VALVE] = e_valve


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _rhs_rows(W, ry, rdy, command, x, xd):
    """:func:`rhs_core` on rows of the work array ``W`` (:data:`R_P` parameters, row ``ry``
    state, row ``rdy`` derivative, :data:`R_OUT` outputs). Inlined (``inline="always"``),
    as are the other work-array helpers of the step loop: a compiled call that passes an
    array costs an atomic reference-count increment and decrement, which was ~16 % of a
    single plant's run (profiled with ``perf``); inlined, the run is ~10 % faster with
    the same bits."""
    refeed = W[R_P, P_REFEED] > 0.5
    d = W[R_P, P_D]
    # -- pressures with the smooth cavitation floor (absolute) ------------------------
    p1, g1 = smooth_floor(W[ry, S_S1], W[R_P, P_PV], W[R_P, P_PW])
    p2, g2 = smooth_floor(W[ry, S_S2], W[R_P, P_PV], W[R_P, P_PW])
    pac, gac = smooth_floor(W[ry, S_SAC], W[R_P, P_PV], W[R_P, P_PW])
    dp = p1 - p2
    # -- motor, eq 4.16-4.18 -------------------------------------------------------------
    kt = W[R_P, P_KT]
    if W[R_P, P_VOLTAGE] > 0.5:
        i = W[ry, S_I]
        i_ref = command / kt
        # inner current loop with back-EMF feed-forward: E = R i_ref - K_C w + K_p (i_ref - i)
        e = W[R_P, P_R] * i_ref - W[R_P, P_KC] * W[ry, S_WM] + W[R_P, P_KP] * (i_ref - i)
        # the drive saturates at its supply (Table 5.1); the loop has no integrator to wind up.
        # The clip is a kink that kink location does not know: with a supply that binds,
        # steps straddle it and the error control alone handles it
        vs = W[R_P, P_VSUP]
        if e > vs:
            e = vs
        elif e < -vs:
            e = -vs
        # eq 4.16 (omega_e = -w)
        W[rdy, S_I] = (e + W[R_P, P_KC] * W[ry, S_WM] - W[R_P, P_R] * i) / W[R_P, P_L]
        p_elec = e * i
    else:
        i = command / kt  # ideal current loop
        W[rdy, S_I] = 0.0
        e = W[R_P, P_R] * i - W[R_P, P_KC] * W[ry, S_WM]  # eq 4.16 with di/dt = 0
        p_elec = e * i  # R i^2 + back-EMF power
    t_motor = -kt * i  # eq 4.17, acting on the rotor in the +theta sense
    # -- shaft, pump gears, eq 4.18, 5.5, 5.6 ------------------------------------------
    wm = W[ry, S_WM]
    t_pump = d * dp  # pressure torque on the pump gears, eq 5.6
    if W[R_P, P_RIGID] > 0.5:
        w = wm
        t_c = pump_coulomb_friction(w, W[R_P, P_FC_POS], W[R_P, P_FC_NEG], W[R_P, P_FC_GRAD])
        inertia = W[R_P, P_IM] + W[R_P, P_IP]
        acc = (t_motor - (W[R_P, P_CM] + W[R_P, P_CP]) * w - t_c - t_pump) / inertia  # eq 4.18
        W[rdy, S_THM] = w
        W[rdy, S_WM] = acc
        W[rdy, S_THP] = w
        W[rdy, S_WP] = acc
        wp = w
        t_sh = t_pump + t_c + W[R_P, P_CP] * w + W[R_P, P_IP] * acc
    else:
        wp = W[ry, S_WP]
        t_sh = free_play_torque(W[ry, S_THM] - W[ry, S_THP], W[R_P, P_FP],
                                W[R_P, P_KT_SHAFT])  # eq 5.5
        t_c = pump_coulomb_friction(wp, W[R_P, P_FC_POS], W[R_P, P_FC_NEG], W[R_P, P_FC_GRAD])
        W[rdy, S_THM] = wm
        # eq 4.18 with T_ex = T_sh
        W[rdy, S_WM] = (t_motor - W[R_P, P_CM] * wm - t_sh) * W[R_P, P_INV_IM]
        W[rdy, S_THP] = wp
        W[rdy, S_WP] = (t_sh - t_pump - W[R_P, P_CP] * wp - t_c) * W[R_P, P_INV_IP]  # eq 5.6
    # -- pump flows, eq 4.19-4.20 -------------------------------------------------------
    q1, q2, q_el = pump_flows(d, wp, p1, p2, pac, W[R_P, P_KIL_POS], W[R_P, P_KIL_NEG],
                              W[R_P, P_KEL])
    # -- circuit: refeeding (4.21-4.23, 3.11-3.19) or enclosed (4.31-4.32) --------------
    qc1 = 0.0
    qc2 = 0.0
    e_valve = 0.0
    if refeed:
        c = W[R_P, P_VALVE:P_VALVE + POPPET_N]  # the poppet constants (a view, N_CONST long)
        a1, b1, c1 = poppet_derivatives(W[ry, S_XV1], W[ry, S_VV1], W[ry, S_Q01], pac, p1, c)
        a2, b2, c2 = poppet_derivatives(W[ry, S_XV2], W[ry, S_VV2], W[ry, S_Q02], pac, p2, c)
        W[rdy, S_XV1] = a1
        W[rdy, S_VV1] = b1
        W[rdy, S_Q01] = c1
        W[rdy, S_XV2] = a2
        W[rdy, S_VV2] = b2
        W[rdy, S_Q02] = c2
        # eq 3.11 with the displacement term only off the seat (plants.poppet docstring:
        # the seat penetration of a shut valve displaces no fluid)
        qc1 = poppet_flow_seated(W[ry, S_XV1], W[ry, S_VV1], W[ry, S_Q01], c)
        qc2 = poppet_flow_seated(W[ry, S_XV2], W[ry, S_VV2], W[ry, S_Q02], c)
        e_valve = (pac - p1) * qc1 + (pac - p2) * qc2
    else:
        for k in range(S_XV1, S_Q02 + 1):
            W[rdy, k] = 0.0
    q1f = q1 + qc1  # eq 4.22 (enclosed: eq 4.31, qc1 = 0)
    q2f = q2 - qc2  # eq 4.23 (enclosed: eq 4.32, qc2 = 0)
    q_acc = q_el - qc1 - qc2  # eq 4.21
    ds_ac = accumulator_rate(q_acc, W[R_P, P_BHO], W[R_P, P_VHO])  # eq 4.24
    W[rdy, S_SAC] = ds_ac
    # -- chambers, eq 4.25-4.26 ---------------------------------------------------------
    ds1, ds2 = chamber_pressure_rates(q1f, q2f, x, xd, dp, W[R_P, P_A], W[R_P, P_V1],
                                      W[R_P, P_V2], W[R_P, P_B], W[R_P, P_KLC])
    W[rdy, S_S1] = ds1
    W[rdy, S_S2] = ds2
    # -- piston, strut, net force, eq 4.27-4.30 -----------------------------------------
    f_fc = piston_friction(xd, W[R_P, P_FMX], W[R_P, P_CCF])  # eq 4.28
    f_net = net_force(x, dp, f_fc, W[R_P, P_A], W[R_P, P_K])  # eq 4.27, 4.29, 4.30
    # -- energy bookkeeping (only when integrated) ----------------------------------------
    if W[R_P, P_NINT] > N_ERR:
        _energy_rates(W, rdy, p_elec, i, t_motor, wm, wp, t_c, dp, p1, p2, pac, f_fc, xd, x,
                      ds1, ds2, ds_ac, e_valve)
    W[rdy, S_X] = 0.0
    W[rdy, S_XD] = 0.0
    W[rdy, S_H] = 0.0
    # -- outputs ------------------------------------------------------------------------
    W[R_OUT, 0] = f_net
    W[R_OUT, 1] = p1
    W[R_OUT, 2] = p2
    W[R_OUT, 3] = W[ry, S_THM]
    W[R_OUT, 4] = wm
    W[R_OUT, 5] = W[ry, S_THP]
    W[R_OUT, 6] = wp
    W[R_OUT, 7] = i
    W[R_OUT, 8] = x
    W[R_OUT, 9] = xd
    W[R_OUT, 10] = command
    W[R_OUT, 11] = p_elec
    W[R_OUT, 12] = -t_sh  # pump-shaft torque in the sign of the command T
    W[R_OUT, 13] = t_pump
    W[R_OUT, 14] = pac
    W[R_OUT, 15] = qc1
    W[R_OUT, 16] = qc2
    W[R_OUT, 17] = q1f
    W[R_OUT, 18] = e  # winding voltage E [V] (eq 4.16)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def rhs_core(y, dy, p, command, x, xd, out):
    """Time derivative ``dy`` of state ``y`` for command T [N m] and piston motion
    ``x`` [m], ``xd`` [m/s]; fills ``out`` (length N_OUT) with the outputs."""
    W = np.zeros((N_ROWS, N_WIDTH))
    W[R_P, :N_PARAM] = p
    W[R_Y, :N_STATE] = y
    _rhs_rows(W, R_Y, R_K1, command, x, xd)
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
def _rhs_drive_rows(W, t, y, dy, command, t0, phase0, omega, orders, amplitudes, phases,
                    use_int, iorders, ca, sa, out):
    """:func:`rhs` with the drive of :func:`_drive_xv`, on a work array from
    :func:`_work_array` (the parameter row set once, no array allocated per call; same
    values as :func:`rhs_core`)."""
    x, xd = _drive_xv(t, t0, phase0, omega, orders, amplitudes, phases, use_int, iorders, ca, sa)
    for j in range(N_STATE):
        W[R_Y, j] = y[j]
    _rhs_rows(W, R_Y, R_K1, command, x, xd)
    for j in range(N_STATE):
        dy[j] = W[R_K1, j]
    for j in range(N_OUT):
        out[j] = W[R_OUT, j]


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _check(y, bound):
    for k in range(N_ERR):
        v = y[k]
        if not math.isfinite(v):
            return 1
        if abs(v) > bound[k]:
            return 2
    return 0


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _n_error_states(n_err, refeed, volt):
    """Number of the first ``n_err`` states in the error norm: the winding current only in
    voltage mode, the check-valve states only in the refeeding circuit (the others are
    held constant and would only dilute the RMS)."""
    k = 0
    for j in range(n_err):
        if not ((j == S_I and not volt) or (j >= S_XV1 and not refeed)):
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
def _hermite_root(g0, g1, d0, d1):
    """Root in (0, 1) of the cubic Hermite interpolant with values g0, g1 (opposite signs)
    and scaled slopes d0, d1 (derivative times the step) at the ends: linear guess, then
    safeguarded Newton on the cubic."""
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
def _edge_crossing(th, g0, g1, d0, d1, edge):
    """``min(th, fraction)`` where the switching function (values g0, g1, scaled slopes
    d0, d1 at the step's ends) crosses ``edge`` within the step, else ``th``."""
    a = g0 - edge
    b = g1 - edge
    if (a > 0.0) != (b > 0.0):
        th = min(th, _hermite_root(a, b, d0, d1))
    return th


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _kink_fraction(W, h):
    """Fraction of the step [t, t + h] at which the first kink of the right-hand side is
    crossed (free-play edges of eq 5.5, ends of the pump-friction crossover band), or 2.0
    if the step crosses none. Switching functions: ``twist -+ theta_Fp`` and
    ``c omega_p - F_c+``, ``c omega_p + F_c-``; located on their cubic Hermite interpolants
    (slopes from the stage derivatives k1, k7; rows of the work array ``W``)."""
    th = 2.0
    rigid = W[R_P, P_RIGID] > 0.5
    if not rigid and W[R_P, P_FP] > 0.0:
        g0 = W[R_Y, S_THM] - W[R_Y, S_THP]
        g1 = W[R_YN, S_THM] - W[R_YN, S_THP]
        d0 = h * (W[R_K1, S_THM] - W[R_K1, S_THP])
        d1 = h * (W[R_K1 + 6, S_THM] - W[R_K1 + 6, S_THP])
        th = _edge_crossing(th, g0, g1, d0, d1, W[R_P, P_FP])
        th = _edge_crossing(th, g0, g1, d0, d1, -W[R_P, P_FP])
    if W[R_P, P_FC_POS] > 0.0 or W[R_P, P_FC_NEG] > 0.0:
        c = W[R_P, P_FC_GRAD]
        jw = S_WM if rigid else S_WP
        g0 = c * W[R_Y, jw]
        g1 = c * W[R_YN, jw]
        d0 = h * c * W[R_K1, jw]
        d1 = h * c * W[R_K1 + 6, jw]
        th = _edge_crossing(th, g0, g1, d0, d1, W[R_P, P_FC_POS])
        th = _edge_crossing(th, g0, g1, d0, d1, -W[R_P, P_FC_NEG])
    return th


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
    ``counters`` (int64,
    N_COUNTERS), if given, accumulates the CNT_* counts (steps, rejections, rhs
    evaluations, kink cuts, the state that dominates each step's error norm).

    Kink location (``P_METHOD`` 0): a trial step whose end lies across a free-play edge or
    an end of the pump-friction crossover band (:func:`_kink_fraction`) is abandoned and
    redone to end at the crossing, so that no step straddles a kink of the rhs; the step
    size then continues from the value before the cut. Same rhs, only the step placement
    changes.
    """
    W = _work_array(p, scale, bound)
    use_int, dc = _drive_table(orders, amplitudes, phases)
    return _interval_rows(W, use_int, dc, y, t0, dt, command, phase0, omega, rtol, max_steps,
                          out, k1, k1_valid, counters)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _work_array(p, scale, bound):
    """The integrator's work array with the parameter, scale and bound rows filled."""
    W = np.zeros((N_ROWS, N_WIDTH))
    for j in range(N_PARAM):
        W[R_P, j] = p[j]
    for j in range(N_ERR):
        W[R_SCALE, j] = scale[j]
        W[R_BOUND, j] = bound[j]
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
    """The Dormand-Prince 5(4) loop of :func:`integrate_interval` on the work array."""
    n = int(W[R_P, P_NINT])
    n_err = min(n, N_ERR)
    refeed = W[R_P, P_REFEED] > 0.5
    volt = W[R_P, P_VOLTAGE] > 0.5
    n_act = _n_error_states(n_err, refeed, volt)
    K2 = R_K1 + 1
    K3 = R_K1 + 2
    K4 = R_K1 + 3
    K5 = R_K1 + 4
    K6 = R_K1 + 5
    K7 = R_K1 + 6
    t = t0
    t_end = t0 + dt
    h = W[R_Y, S_H]
    if not (h > 0.0) or h > dt:
        h = min(dt, 1e-5)
    deg = _drive_taylor(W, phase0, omega, dt, dc, use_int)
    poly = deg >= 0
    half = 0.5 * dt
    s0 = 0.0
    c0 = 1.0
    if not poly:
        s0 = math.sin(phase0)
        c0 = math.cos(phase0)
    rhs_calls = 0
    if not k1_valid:
        if poly:
            x, xd = _drive_poly(W, deg, -half)
        else:
            x, xd = _drive_stage(s0, c0, phase0, 0.0, omega, dc, use_int)
        _rhs_rows(W, R_Y, R_K1, command, x, xd)
        rhs_calls += 1
    steps = 0
    rejected = 0
    kink_cuts = 0
    locate = W[R_P, P_METHOD] < 0.5
    cut = False
    cut_pending = False
    last = False
    shortened = False
    h_try = h
    h_min = 1e-14 * max(1.0, abs(t_end))
    q32_old = Q32_FLOOR
    q128_old = Q128_FLOOR
    tol_end = 1e-15 * max(1.0, abs(t_end))
    while t < t_end:
        if steps >= max_steps:
            return 4, steps, t
        if cut_pending:  # redo the step to end at the located kink (h_try set below)
            cut_pending = False
            last = False
            shortened = True
        else:
            cut = False
            last = False
            rem = t_end - t
            if t + h >= t_end - tol_end:
                h_try = rem
                last = True
            elif t + 2.0 * h >= t_end - tol_end:
                h_try = 0.5 * rem  # two equal steps instead of a full one and a sliver
            else:
                h_try = h
            shortened = h_try < h
        # drive phase at the step start relative to phase0, and its sin/cos
        u0 = (t - t0) - half  # step start relative to the interval's middle [s]
        phs = phase0 + omega * (t - t0)
        sp = 0.0
        cp = 1.0
        if not poly:
            ss, cs = _sincos_small(omega * (t - t0))
            sp = s0 * cs + c0 * ss
            cp = c0 * cs - s0 * ss
        wh = omega * h_try
        # the drive's two forms are written out per stage (folding them into one helper
        # function was measured 30 % slower); the polynomial values of all stages are
        # computed together up front (interleaved chains: 144x -> 150x real time)
        px2 = pd2 = px3 = pd3 = px4 = pd4 = px5 = pd5 = px6 = pd6 = 0.0
        if poly:
            (px2, pd2, px3, pd3, px4, pd4, px5, pd5, px6, pd6) = _drive_poly_stages(
                W, deg, u0 + C2 * h_try, u0 + C3 * h_try, u0 + C4 * h_try, u0 + C5 * h_try,
                half if last else u0 + h_try)
        for j in range(n):
            W[R_YT, j] = W[R_Y, j] + h_try * A21 * W[R_K1, j]
        if poly:
            x, xd = px2, pd2
        else:
            x, xd = _drive_stage(sp, cp, phs, C2 * wh, omega, dc, use_int)
        _rhs_rows(W, R_YT, K2, command, x, xd)
        for j in range(n):
            W[R_YT, j] = W[R_Y, j] + h_try * (A31 * W[R_K1, j] + A32 * W[K2, j])
        if poly:
            x, xd = px3, pd3
        else:
            x, xd = _drive_stage(sp, cp, phs, C3 * wh, omega, dc, use_int)
        _rhs_rows(W, R_YT, K3, command, x, xd)
        for j in range(n):
            W[R_YT, j] = W[R_Y, j] + h_try * (A41 * W[R_K1, j] + A42 * W[K2, j]
                                              + A43 * W[K3, j])
        if poly:
            x, xd = px4, pd4
        else:
            x, xd = _drive_stage(sp, cp, phs, C4 * wh, omega, dc, use_int)
        _rhs_rows(W, R_YT, K4, command, x, xd)
        for j in range(n):
            W[R_YT, j] = W[R_Y, j] + h_try * (A51 * W[R_K1, j] + A52 * W[K2, j]
                                              + A53 * W[K3, j] + A54 * W[K4, j])
        if poly:
            x, xd = px5, pd5
        else:
            x, xd = _drive_stage(sp, cp, phs, C5 * wh, omega, dc, use_int)
        _rhs_rows(W, R_YT, K5, command, x, xd)
        for j in range(n):
            W[R_YT, j] = W[R_Y, j] + h_try * (A61 * W[R_K1, j] + A62 * W[K2, j]
                                              + A63 * W[K3, j] + A64 * W[K4, j]
                                              + A65 * W[K5, j])
        if poly:
            x, xd = px6, pd6
        elif last:
            x, xd = _drive_stage(s0, c0, phase0, omega * dt, omega, dc, use_int)
        else:
            x, xd = _drive_stage(sp, cp, phs, wh, omega, dc, use_int)
        _rhs_rows(W, R_YT, K6, command, x, xd)
        for j in range(n):
            W[R_YN, j] = W[R_Y, j] + h_try * (B1 * W[R_K1, j] + B3 * W[K3, j] + B4 * W[K4, j]
                                              + B5 * W[K5, j] + B6 * W[K6, j])
        _rhs_rows(W, R_YN, K7, command, x, xd)
        rhs_calls += 6
        # kink location: a step that crosses a kink of the rhs is redone to end on it
        if locate and not cut:
            th = _kink_fraction(W, h_try)
            if KINK_MIN_FRACTION < th < 1.0 and th * h_try > 1e3 * h_min:
                h_try = th * h_try
                cut = True
                cut_pending = True
                steps += 1
                kink_cuts += 1
                continue
        # error estimate (RMS over the physical states)
        acc = 0.0
        jmax = 0
        rmax = 0.0
        for j in range(n_err):
            if (j == S_I and not volt) or (j >= S_XV1 and not refeed):
                continue  # a state of a component this circuit / motor mode does not have
            e = h_try * (E1 * W[R_K1, j] + E3 * W[K3, j] + E4 * W[K4, j] + E5 * W[K5, j]
                         + E6 * W[K6, j] + E7 * W[K7, j])
            if j == S_THM or j == S_THP:
                w = rtol * W[R_SCALE, j]
            else:
                w = rtol * (W[R_SCALE, j] + max(abs(W[R_Y, j]), abs(W[R_YN, j])))
            r = e / w
            r2 = r * r
            acc += r2
            if counters is not None and r2 > rmax:
                rmax = r2
                jmax = j
        err = math.sqrt(acc / n_act)
        if counters is not None:
            counters[CNT_STEPS] += 1
            counters[CNT_LIMIT + jmax] += 1
        if not math.isfinite(err):
            # a non-finite trial: shrink hard; report if it persists at the minimum step
            if h_try <= h_min:
                for j in range(n):
                    W[R_Y, j] = W[R_YN, j]
                return 1, steps, t
            h = h_try * 0.1
            continue
        steps += 1
        if err <= 1.0:
            t = t_end if last else t + h_try
            for j in range(n):
                W[R_Y, j] = W[R_YN, j]
                W[R_K1, j] = W[K7, j]
            status = _check_rows(W)
            if status != 0:
                return status, steps, t
            # PI controller (Hairer & Wanner II.4), square-root powers (_pi_factor)
            fac, q32_old, q128_old = _pi_factor(err, q32_old, q128_old)
            h_new = h_try * fac
            if shortened:  # a step shortened to meet the sample end: keep the longer
                h = max(h, h_new)
            else:
                h = h_new
            W[R_Y, S_H] = h
        else:
            rejected += 1
            fac = max(0.2, PI_SAFETY * err ** (-0.2))
            h = h_try * fac
            if h < h_min:
                return 3, steps, t
    if counters is not None:
        counters[CNT_REJECTED] += rejected
        counters[CNT_RHS] += rhs_calls
        counters[CNT_KINK] += kink_cuts
    return 0, steps, t


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _pi_factor(err, q32_old, q128_old):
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


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def _check_rows(W):
    for k in range(N_ERR):
        v = W[R_Y, k]
        if not math.isfinite(v):
            return 1
        if abs(v) > W[R_BOUND, k]:
            return 2
    return 0


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def integrate_interval_853(y, t0, dt, p, command, phase0, omega, orders, amplitudes, phases,
                           rtol, scale, bound, max_steps, out):
    """As :func:`integrate_interval` with the Dormand-Prince 8(5,3) pair (12 stages + FSAL,
    error estimate of scipy's DOP853)."""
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
    h = y[S_H]
    if not (h > 0.0) or h > dt:
        h = min(dt, 1e-5)
    use_int, iorders, ca, sa, _ = _drive_coefficients(orders, amplitudes, phases)
    if use_int:
        for a_ in range(iorders.shape[0] - 1):
            if iorders[a_ + 1] < iorders[a_]:
                use_int = False
    W = _work_array(p, scale, bound)
    k0 = np.empty(N_STATE)
    _rhs_drive_rows(W, t, y, k0, command, t0, phase0, omega, orders, amplitudes, phases,
                    use_int, iorders, ca, sa, out)
    for j in range(n):
        kk[0, j] = k0[j]
    ktmp = np.empty(N_STATE)
    steps = 0
    h_min = 1e-14 * max(1.0, abs(t_end))
    while t < t_end:
        if steps >= max_steps:
            return 4, steps, t
        last = False
        if t + h >= t_end - 1e-15 * max(1.0, abs(t_end)):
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
            _rhs_drive_rows(W, t + R8_C[s] * h_try, yt, ktmp, command, t0, phase0, omega,
                            orders, amplitudes, phases, use_int, iorders, ca, sa, out)
            for j in range(n):
                kk[s, j] = ktmp[j]
        for j in range(n):
            acc = 0.0
            for r in range(ns):
                acc += R8_B[r] * kk[r, j]
            yn[j] = y[j] + h_try * acc
        _rhs_drive_rows(W, t + h_try, yn, ktmp, command, t0, phase0, omega, orders, amplitudes,
                        phases, use_int, iorders, ca, sa, out)
        for j in range(n):
            kk[ns, j] = ktmp[j]
        e5 = 0.0
        e3 = 0.0
        for j in range(n_err):
            if (j == S_I and not volt) or (j >= S_XV1 and not refeed):
                continue
            a5 = 0.0
            a3 = 0.0
            for r in range(ns + 1):
                a5 += R8_E5[r] * kk[r, j]
                a3 += R8_E3[r] * kk[r, j]
            if j == S_THM or j == S_THP:
                w = rtol * scale[j]
            else:
                w = rtol * (scale[j] + max(abs(y[j]), abs(yn[j])))
            e5 += (a5 / w) ** 2
            e3 += (a3 / w) ** 2
        if e5 == 0.0 and e3 == 0.0:
            err = 0.0
        else:
            err = h_try * e5 / math.sqrt((e5 + 0.01 * e3) * n_act)
        if not math.isfinite(err):
            if h_try <= h_min:
                for j in range(n):
                    y[j] = yn[j]
                return 1, steps, t
            h = h_try * 0.1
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
                         rtol, scale, bound, max_steps, outputs, counters, fsal=False):
    """Run ``n = commands.shape[0]`` samples; outputs (n, N_OUT) at each sample's end.

    The step size always continues across samples. With ``fsal`` the derivative at a
    sample end is reused at the next sample's start when the command is unchanged and the
    drive continues (same rate, phase continuous); measured saving 1 of ~37 rhs calls per
    sample (~3 %), but the result then differs from :meth:`advance` from the state alone
    in the last bits, so it is off by default. ``counters`` as in :func:`integrate_interval`.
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
        tk = t0 + k * dt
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
    return 0, commands.shape[0], t0 + commands.shape[0] * dt, total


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

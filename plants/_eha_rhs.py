"""Right-hand side of the nonlinear Resonant EHA (thesis Sections 4.4, 5.2): the one
definition of its physics, composed from :mod:`plants._components` and
:mod:`plants.poppet`, for every kernel that integrates EHAs.

Three layers, each used by the next and by the kernels:

:func:`eha_rates`
    The physics of one EHA from its state values (scalars), the piston motion and the
    check-valve flows: motor (eq 4.16-4.18), split or rigid shaft (eq 4.18, 5.5, 5.6),
    pump flows (4.19-4.20), circuit (4.21-4.24, 4.31-4.32), chambers (4.25-4.26), piston
    and net force (4.27-4.30). Parameters are read as ``P[po + k * ps]`` for parameter
    index ``k`` (``P_*``): ``ps = 1`` for a parameter vector at offset ``po`` of a flat
    array, ``ps = NL`` for the lane kernel's interleaved lanes. Returns the derivatives
    and the intermediates (a tuple; what a caller does not use, LLVM drops).
:func:`eha_valves`
    The refeeding circuit's check valves (eq 3.11-3.19, :mod:`plants.poppet`).
:func:`eha_rhs_rows`
    One EHA on a slice of a bigger state: reads its states from row ``ry`` of a work array
    at columns ``yo + S_*``, writes their derivatives to row ``rdy`` (same columns), and
    optionally the outputs (:data:`plants._eha_layout.OUTPUT_NAMES`) to a row. The scalar
    EHA kernel is this with ``yo = 0``; a kernel with several EHAs calls it once per EHA.

The lane kernel calls :func:`eha_rates` itself (its states are interleaved across lanes,
and it floors the pressures in a pass of its own). Every layer is a fixed sequence of
strict-IEEE operations, so each kernel's arithmetic is the same and their results agree
bit for bit. Every function inlines into its caller (``inline="always"``: a compiled call
that passes an array costs an atomic reference count; the step loops call these millions
of times).

Kinks: :func:`eha_kink_fraction` locates the first crossing, within a step, of the
right-hand side's kinks (free-play edges of eq 5.5, ends of the pump-friction crossover
band); :func:`eha_kink_core` is its arithmetic on scalars (the lane kernel's form).
"""

from __future__ import annotations

from numba import njit

from plants._components import (
    _FAST,
    accumulator_rate,
    chamber_pressure_rates,
    free_play_torque,
    net_force,
    piston_friction,
    pump_coulomb_friction,
    pump_flows,
    smooth_floor,
)
from plants._dp5 import R_K1, R_K7, R_Y, R_YN, edge_crossing
from plants._eha_layout import (
    N_OUT,
    P_A,
    P_B,
    P_BHO,
    P_CCF,
    P_CM,
    P_CP,
    P_D,
    P_FC_GRAD,
    P_FC_NEG,
    P_FC_POS,
    P_FMX,
    P_FP,
    P_IM,
    P_INV_IM,
    P_INV_IP,
    P_IP,
    P_K,
    P_KC,
    P_KEL,
    P_KIL_NEG,
    P_KIL_POS,
    P_KLC,
    P_KP,
    P_KT,
    P_KT_SHAFT,
    P_L,
    P_PV,
    P_PW,
    P_R,
    P_REFEED,
    P_RIGID,
    P_V1,
    P_V2,
    P_VALVE,
    P_VHO,
    P_VOLTAGE,
    P_VSUP,
    POPPET_N,
    S_I,
    S_Q01,
    S_Q02,
    S_S1,
    S_S2,
    S_SAC,
    S_THM,
    S_THP,
    S_VV1,
    S_VV2,
    S_WM,
    S_WP,
    S_XV1,
    S_XV2,
)
from plants.poppet import poppet_derivatives, poppet_flow_seated

__all__ = ["eha_rates", "eha_valves", "eha_rhs_rows", "eha_kink_fraction", "eha_kink_core",
           "N_OUT"]


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def eha_rates(P, po, ps, volt, rigid, thm, wm, thp, wp, p1, p2, pac, i, i_ref, x, xd,
              qc1, qc2):
    """Time derivatives of one EHA's mechanical and hydraulic states.

    Parameters
    ----------
    P, po, ps
        Parameter ``k`` (``P_*``) is ``P[po + k * ps]``.
    volt, rigid : bool
        Voltage mode (winding and current loop, eq 4.16) / rigid shaft (eq 4.18 with one
        inertia) instead of torque mode (ideal current loop) / the split shaft.
    thm, wm, thp, wp : float
        Motor angle [rad], motor speed [rad/s], pump angle [rad], pump speed [rad/s]
        (``thm``, ``thp``, ``wp`` unused with a rigid shaft).
    p1, p2, pac : float
        Chamber 1, 2 and accumulator pressures [Pa], absolute, after the cavitation floor.
    i : float
        Winding current [A]: the state in voltage mode, ``i_ref`` in torque mode.
    i_ref : float
        Commanded current ``T / K_t`` [A].
    x, xd : float
        Piston position [m] and velocity [m/s] relative to the cylinder (the drive).
    qc1, qc2 : float
        Check-valve flows into lines 1, 2 [m^3/s] (0 in the enclosed circuit).

    Returns
    -------
    tuple
        ``(dthm, dwm, dthp, dwp, ds1, ds2, ds_ac, di, f_net, p_elec, e, t_sh, t_pump, wp,
        q1f, t_motor, t_c, f_fc, dp)``: derivatives of S_THM, S_WM, S_THP, S_WP, S_S1,
        S_S2, S_SAC, S_I (0 in torque mode); net force on the fuselage F_Ne [N] (eq
        4.30, strut spring ``P_K x`` included), electrical power [W], winding voltage
        [V], shaft torque [N m], pump pressure torque [N m], pump speed [rad/s], flow
        into chamber 1 [m^3/s], motor torque on the rotor [N m], pump Coulomb friction
        [N m], piston friction [N], ``P1 - P2`` [Pa].
    """
    d = P[po + P_D * ps]
    dp = p1 - p2
    # -- motor, eq 4.16-4.18 -------------------------------------------------------------
    kt = P[po + P_KT * ps]
    if volt:
        # inner current loop with back-EMF feed-forward: E = R i_ref - K_C w + K_p (i_ref - i)
        e = (P[po + P_R * ps] * i_ref - P[po + P_KC * ps] * wm
             + P[po + P_KP * ps] * (i_ref - i))
        # the drive saturates at its supply (Table 5.1); the loop has no integrator to wind
        # up. The clip is a kink that kink location does not know: with a supply that
        # binds, steps straddle it and the error control alone handles it
        vs = P[po + P_VSUP * ps]
        if e > vs:
            e = vs
        elif e < -vs:
            e = -vs
        # eq 4.16 (omega_e = -w)
        di = (e + P[po + P_KC * ps] * wm - P[po + P_R * ps] * i) / P[po + P_L * ps]
        p_elec = e * i
    else:  # ideal current loop: i = i_ref
        di = 0.0
        e = P[po + P_R * ps] * i - P[po + P_KC * ps] * wm  # eq 4.16 with di/dt = 0
        p_elec = e * i  # R i^2 + back-EMF power
    t_motor = -kt * i  # eq 4.17, acting on the rotor in the +theta sense
    # -- shaft, pump gears, eq 4.18, 5.5, 5.6 ------------------------------------------
    t_pump = d * dp  # pressure torque on the pump gears, eq 5.6
    cp = P[po + P_CP * ps]
    if rigid:
        w = wm
        t_c = pump_coulomb_friction(w, P[po + P_FC_POS * ps], P[po + P_FC_NEG * ps],
                                    P[po + P_FC_GRAD * ps])
        inertia = P[po + P_IM * ps] + P[po + P_IP * ps]
        acc = (t_motor - (P[po + P_CM * ps] + cp) * w - t_c - t_pump) / inertia  # eq 4.18
        dthm = w
        dwm = acc
        dthp = w
        dwp = acc
        wp = w
        t_sh = t_pump + t_c + cp * w + P[po + P_IP * ps] * acc
    else:
        t_sh = free_play_torque(thm - thp, P[po + P_FP * ps], P[po + P_KT_SHAFT * ps])  # 5.5
        t_c = pump_coulomb_friction(wp, P[po + P_FC_POS * ps], P[po + P_FC_NEG * ps],
                                    P[po + P_FC_GRAD * ps])
        dthm = wm
        # eq 4.18 with T_ex = T_sh
        dwm = (t_motor - P[po + P_CM * ps] * wm - t_sh) * P[po + P_INV_IM * ps]
        dthp = wp
        dwp = (t_sh - t_pump - cp * wp - t_c) * P[po + P_INV_IP * ps]  # eq 5.6
    # -- pump flows, eq 4.19-4.20 -------------------------------------------------------
    q1, q2, q_el = pump_flows(d, wp, p1, p2, pac, P[po + P_KIL_POS * ps],
                              P[po + P_KIL_NEG * ps], P[po + P_KEL * ps])
    # -- circuit: refeeding (4.21-4.23) or enclosed (4.31-4.32, qc1 = qc2 = 0) ----------
    q1f = q1 + qc1  # eq 4.22 / 4.31
    q2f = q2 - qc2  # eq 4.23 / 4.32
    q_acc = q_el - qc1 - qc2  # eq 4.21
    ds_ac = accumulator_rate(q_acc, P[po + P_BHO * ps], P[po + P_VHO * ps])  # eq 4.24
    # -- chambers, eq 4.25-4.26 ---------------------------------------------------------
    area = P[po + P_A * ps]
    ds1, ds2 = chamber_pressure_rates(q1f, q2f, x, xd, dp, area, P[po + P_V1 * ps],
                                      P[po + P_V2 * ps], P[po + P_B * ps], P[po + P_KLC * ps])
    # -- piston, strut, net force, eq 4.27-4.30 -----------------------------------------
    f_fc = piston_friction(xd, P[po + P_FMX * ps], P[po + P_CCF * ps])  # eq 4.28
    f_net = net_force(x, dp, f_fc, area, P[po + P_K * ps])  # eq 4.27, 4.29, 4.30
    return (dthm, dwm, dthp, dwp, ds1, ds2, ds_ac, di, f_net, p_elec, e, t_sh, t_pump, wp,
            q1f, t_motor, t_c, f_fc, dp)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def eha_valves(c, xv1, vv1, q01, xv2, vv2, q02, p1, p2, pac):
    """The refeeding circuit's check valves (eq 3.11-3.19; :mod:`plants.poppet`) between
    the accumulator and lines 1, 2. ``c``: the packed poppet constants (``N_CONST``
    long). Returns ``(dxv1, dvv1, dq01, dxv2, dvv2, dq02, qc1, qc2, e_valve)``: the valve
    states' derivatives, the flows into the lines [m^3/s] (eq 3.11 with the displacement
    term only off the seat: the seat penetration of a shut valve displaces no fluid) and
    the throttling power [W]."""
    a1, b1, c1 = poppet_derivatives(xv1, vv1, q01, pac, p1, c)
    a2, b2, c2 = poppet_derivatives(xv2, vv2, q02, pac, p2, c)
    qc1 = poppet_flow_seated(xv1, vv1, q01, c)
    qc2 = poppet_flow_seated(xv2, vv2, q02, c)
    e_valve = (pac - p1) * qc1 + (pac - p2) * qc2
    return a1, b1, c1, a2, b2, c2, qc1, qc2, e_valve


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def eha_rhs_rows(W, ry, rdy, yo, p, po, command, x, xd, ro, oo):
    """One EHA's right-hand side on a slice of a work array's rows.

    Parameters
    ----------
    W : np.ndarray
        2-D work array (e.g. :mod:`plants._dp5`'s).
    ry, rdy : int
        Rows holding the state and receiving the derivative.
    yo : int
        Column of the EHA's first state: its state ``S_*`` is ``W[ry, yo + S_*]``. It
        occupies 7 columns (torque mode, enclosed: S_THM .. S_SAC), 8 (voltage mode:
        + S_I) or 14 (refeeding circuit: + S_I and the check valves S_XV1 .. S_Q02); only
        those are read and written (``S_I``'s derivative is 0 in torque mode).
    p : np.ndarray
        1-D parameter array, the EHA's vector (``P_*``, :mod:`plants.eha`'s packing) at
        offset ``po``.
    command : float
        Motor torque command T [N m].
    x, xd : float
        Piston position [m] and velocity [m/s] relative to the cylinder (strut extension).
    ro, oo : int
        Row and first column receiving the outputs (``OUTPUT_NAMES`` order); ``ro < 0``:
        none.

    Returns
    -------
    tuple
        ``(f_net, p_elec, i, t_motor, wm, wp, t_c, dp, p1, p2, pac, f_fc, ds1, ds2,
        ds_ac, e_valve)``: the net force F_Ne [N] on the fuselage (eq 4.30: the strut
        spring ``P_K x`` plus the actuator's ``-(A (P1 - P2) - F_Fc)``), then what the
        energy bookkeeping needs.
    """
    refeed = p[po + P_REFEED] > 0.5
    volt = p[po + P_VOLTAGE] > 0.5
    rigid = p[po + P_RIGID] > 0.5
    # -- pressures with the smooth cavitation floor (absolute) ------------------------
    pv = p[po + P_PV]
    pw = p[po + P_PW]
    p1, _ = smooth_floor(W[ry, yo + S_S1], pv, pw)
    p2, _ = smooth_floor(W[ry, yo + S_S2], pv, pw)
    pac, _ = smooth_floor(W[ry, yo + S_SAC], pv, pw)
    i_ref = command / p[po + P_KT]
    i = W[ry, yo + S_I] if volt else i_ref
    qc1 = 0.0
    qc2 = 0.0
    e_valve = 0.0
    if refeed:
        c = p[po + P_VALVE:po + P_VALVE + POPPET_N]  # the poppet constants (a view)
        (a1, b1, c1, a2, b2, c2, qc1, qc2, e_valve) = eha_valves(
            c, W[ry, yo + S_XV1], W[ry, yo + S_VV1], W[ry, yo + S_Q01], W[ry, yo + S_XV2],
            W[ry, yo + S_VV2], W[ry, yo + S_Q02], p1, p2, pac)
        W[rdy, yo + S_XV1] = a1
        W[rdy, yo + S_VV1] = b1
        W[rdy, yo + S_Q01] = c1
        W[rdy, yo + S_XV2] = a2
        W[rdy, yo + S_VV2] = b2
        W[rdy, yo + S_Q02] = c2
    wm = W[ry, yo + S_WM]
    thm = W[ry, yo + S_THM]
    thp = W[ry, yo + S_THP]
    (dthm, dwm, dthp, dwp, ds1, ds2, ds_ac, di, f_net, p_elec, e, t_sh, t_pump, wp, q1f,
     t_motor, t_c, f_fc, dp) = eha_rates(p, po, 1, volt, rigid, thm, wm, thp,
                                         W[ry, yo + S_WP], p1, p2, pac, i, i_ref, x, xd,
                                         qc1, qc2)
    W[rdy, yo + S_THM] = dthm
    W[rdy, yo + S_WM] = dwm
    W[rdy, yo + S_THP] = dthp
    W[rdy, yo + S_WP] = dwp
    W[rdy, yo + S_S1] = ds1
    W[rdy, yo + S_S2] = ds2
    W[rdy, yo + S_SAC] = ds_ac
    if volt or refeed:
        W[rdy, yo + S_I] = di
    if ro >= 0:
        W[ro, oo + 0] = f_net
        W[ro, oo + 1] = p1
        W[ro, oo + 2] = p2
        W[ro, oo + 3] = thm
        W[ro, oo + 4] = wm
        W[ro, oo + 5] = thp
        W[ro, oo + 6] = wp
        W[ro, oo + 7] = i
        W[ro, oo + 8] = x
        W[ro, oo + 9] = xd
        W[ro, oo + 10] = command
        W[ro, oo + 11] = p_elec
        W[ro, oo + 12] = -t_sh  # pump-shaft torque in the sign of the command T
        W[ro, oo + 13] = t_pump
        W[ro, oo + 14] = pac
        W[ro, oo + 15] = qc1
        W[ro, oo + 16] = qc2
        W[ro, oo + 17] = q1f
        W[ro, oo + 18] = e  # winding voltage E [V] (eq 4.16)
    return (f_net, p_elec, i, t_motor, wm, wp, t_c, dp, p1, p2, pac, f_fc, ds1, ds2, ds_ac,
            e_valve)


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def eha_kink_core(h, rigid, fp, fc_pos, fc_neg, grad, tw0, tw1, dtw0, dtw1, w0, w1, dw0,
                  dw1):
    """Fraction of a step of size ``h`` at which it first crosses a kink, 2.0 if none.

    Switching functions: the shaft twist ``theta_m - theta_p`` against the free-play
    edges ``+-theta_Fp`` (eq 5.5; split shaft with ``fp > 0``), and ``c omega`` against
    the ends ``F_c+``, ``-F_c-`` of the pump-friction crossover band (``omega`` the pump
    speed, the motor speed with a rigid shaft). Each is located on its cubic Hermite
    interpolant over the step from its values (``tw0, tw1``; ``w0, w1``) and
    derivatives (``dtw0, dtw1``; ``dw0, dw1``) at the step's ends."""
    th = 2.0
    if not rigid and fp > 0.0:
        d0 = h * dtw0
        d1 = h * dtw1
        th = edge_crossing(th, tw0, tw1, d0, d1, fp)
        th = edge_crossing(th, tw0, tw1, d0, d1, -fp)
    if fc_pos > 0.0 or fc_neg > 0.0:
        g0 = grad * w0
        g1 = grad * w1
        d0 = h * grad * dw0
        d1 = h * grad * dw1
        th = edge_crossing(th, g0, g1, d0, d1, fc_pos)
        th = edge_crossing(th, g0, g1, d0, d1, -fc_neg)
    return th


@njit(cache=True, error_model="numpy", fastmath=_FAST, inline="always")
def eha_kink_fraction(W, yo, p, po, h):
    """:func:`eha_kink_core` for the EHA at column ``yo`` of a :mod:`plants._dp5` work
    array after a trial step of size ``h`` (rows R_Y, R_YN, R_K1, R_K7), parameters at
    offset ``po`` of ``p``."""
    rigid = p[po + P_RIGID] > 0.5
    jw = yo + (S_WM if rigid else S_WP)
    return eha_kink_core(
        h, rigid, p[po + P_FP], p[po + P_FC_POS], p[po + P_FC_NEG], p[po + P_FC_GRAD],
        W[R_Y, yo + S_THM] - W[R_Y, yo + S_THP], W[R_YN, yo + S_THM] - W[R_YN, yo + S_THP],
        W[R_K1, yo + S_THM] - W[R_K1, yo + S_THP], W[R_K7, yo + S_THM] - W[R_K7, yo + S_THP],
        W[R_Y, jw], W[R_YN, jw], W[R_K1, jw], W[R_K7, jw])

"""Components of the nonlinear Resonant EHA (thesis Section 4.4 and 5.2), one small
compiled function each.

Every function is ``@njit(cache=True, error_model="numpy", fastmath=_FAST)``, takes and
returns SI floats, and quotes its equation. The kernel (:mod:`plants._eha_kernel`)
composes them; tests call them directly against the equations.

Sign conventions (those of :mod:`plants.linear`)
------------------------------------------------
* ``x`` [m] positive stretches the strut spring and expands chamber 1 (eq 4.25:
  ``V_1 = V_1i + A x``); the pump angle ``theta`` [rad] is positive in the direction the
  pump turns when the piston moves by positive ``x`` (``A x_dot = D omega``).
* The command ``T`` [N m] is the motor torque ``T_Mo`` of eq 4.10/4.11: it acts on the
  rotor as ``-T`` and adds ``+(A/D) T`` to the fuselage force at low frequency. A negative
  offset (the thesis's -1 N m) makes P1 the high-pressure side, as in Figure 5.20.
* The winding current ``i`` [A] has the sign of ``T`` (``T = K_t i``, eq 4.17; Table 5.2's
  "-3 A" offset is the -1.065 N m offset); the motor's own rotation sense is ``-theta``.
"""

from __future__ import annotations

import math

from numba import njit

#: LLVM fast-math flags of every compiled EHA function: none (strict IEEE). Fast-math
#: would make results depend on the compilation: with reassociation the freshly compiled
#: and the cache-loaded kernels round differently, and with contraction (fused
#: multiply-adds, chosen per inlining context) ``advance`` no longer reproduces
#: ``advance_many`` bit for bit, nor the lane kernel the scalar one. nnan/ninf are never
#: allowed (non-finite states must stay detectable). The numba cache is keyed on this
#: module's source too (:mod:`acsr.nbcache`).
_FAST = False

__all__ = [
    "drive_displacement",
    "motor_current_derivative",
    "motor_electrical_power",
    "free_play_torque",
    "pump_coulomb_friction",
    "pump_flows",
    "smooth_floor",
    "chamber_pressure_rates",
    "piston_friction",
    "net_force",
    "accumulator_rate",
]


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def drive_displacement(tau, phase0, omega, orders, amplitudes, phases):
    """Gearbox displacement and its derivatives from the harmonic Drive.

    ``x = sum_k a_k sin(n_k (phase0 + omega tau) + psi_k)`` (see acsr.protocols.Drive).

    Parameters
    ----------
    tau : float
        Time since the start of the interval [s].
    phase0 : float
        Fundamental phase at the start of the interval [rad].
    omega : float
        Fundamental angular rate [rad/s].
    orders, amplitudes, phases : np.ndarray
        Harmonic orders [-], amplitudes [m] and phases [rad].

    Returns
    -------
    (x, x_dot, x_ddot) : tuple of float
        [m], [m/s], [m/s^2].
    """
    phi = phase0 + omega * tau
    x = 0.0
    xd = 0.0
    xdd = 0.0
    for k in range(orders.shape[0]):
        w = orders[k] * omega
        arg = orders[k] * phi + phases[k]
        s = math.sin(arg)
        c = math.cos(arg)
        a = amplitudes[k]
        x += a * s
        xd += a * w * c
        xdd -= a * w * w * s
    return x, xd, xdd


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def motor_current_derivative(voltage, current, omega, resistance, inductance, back_emf):
    """Winding equation, eq 4.16: ``E = K_C omega_e + L di/dt + R i`` -> di/dt [A/s].

    ``omega`` is the pump-convention speed [rad/s]; the motor's own speed is
    ``omega_e = -omega`` (module docstring), so the back-EMF term is ``-K_C omega``.
    ``voltage`` [V], ``current`` [A], ``resistance`` [ohm], ``inductance`` [H],
    ``back_emf`` [V s/rad].
    """
    return (voltage + back_emf * omega - resistance * current) / inductance  # eq 4.16


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def motor_electrical_power(voltage, current):
    """Electrical input power ``E i`` [W] (voltage [V], current [A])."""
    return voltage * current


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def free_play_torque(twist, free_play, stiffness):
    """Split-shaft torque with a dead band, eq 5.5 [N m].

    Parameters
    ----------
    twist : float
        ``theta_e - theta_p``, motor minus pump angle [rad].
    free_play : float
        Half-width theta_Fp of the dead band [rad] (>= 0; 0 = plain spring).
    stiffness : float
        Shaft stiffness k_T [N m/rad].
    """
    if twist >= free_play:
        return stiffness * (twist - free_play)  # eq 5.5, upper flank
    if twist <= -free_play:
        return stiffness * (twist + free_play)  # eq 5.5, lower flank
    return 0.0  # eq 5.5, inside the free play


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def pump_coulomb_friction(omega, friction_pos, friction_neg, gradient):
    """Asymmetric Coulomb pump friction with a crossover gradient (Section 5.2.4) [N m].

    ``clip(gradient * omega, -friction_neg, friction_pos)``: 60 mN m for positive and
    120 mN m for negative rotation (Table 5.2), 0.4 N m s/rad through zero speed.
    ``omega`` [rad/s], frictions [N m], gradient [N m s/rad]. The torque opposes motion.
    """
    f = gradient * omega
    if f > friction_pos:
        return friction_pos
    if f < -friction_neg:
        return -friction_neg
    return f


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def pump_flows(displacement, omega, p1, p2, p_acc, k_il_pos, k_il_neg, k_el):
    """Pump port flows with internal and external leakage, eq 4.19-4.20 [m^3/s].

    ``Q1 = D omega - K_Il (P1 - P2) - K_El (P1 - P_Ac)`` is the flow delivered into line 1;
    ``Q2 = D omega - K_Il (P1 - P2) + K_El (P2 - P_Ac)`` the flow drawn from line 2.
    Eq 4.20 is printed with ``K_El (P1 - P_Ac)``; each line leaks to the case through its
    own pressure (Kang et al. [64], on which the model is based), so line 2 uses P2 -- with
    the printed form a symmetric pressure swing would pump line 2 up for ever. The internal
    leakage coefficient depends on the sign of P1 - P2 (Section 5.2.6: 1.0e-13 / 1.8e-13).

    Returns
    -------
    (q1, q2, q_el) : tuple of float
        Delivered, drawn and external (case-drain) flow [m^3/s].
    """
    dp = p1 - p2
    k_il = k_il_pos if dp >= 0.0 else k_il_neg  # Section 5.2.6
    q_int = k_il * dp
    q1 = displacement * omega - q_int - k_el * (p1 - p_acc)  # eq 4.19
    q2 = displacement * omega - q_int + k_el * (p2 - p_acc)  # eq 4.20 (corrected, above)
    q_el = k_el * (p1 - p_acc) + k_el * (p2 - p_acc)
    return q1, q2, q_el


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def smooth_floor(s, floor, width):
    """Smooth cavitation floor: ``P = floor + width * softplus((s - floor) / width)``.

    ``s`` [Pa] is the pressure the chamber would have with a linear bulk modulus; ``P``
    [Pa] is its absolute pressure, which can approach but never cross ``floor`` (the
    vapour pressure, absolute). Equivalent to a pressure-dependent effective bulk modulus
    ``B_eff = B dP/ds = B sigmoid((s - floor)/width)`` that vanishes at the floor (the
    vapour volume takes the flow). For ``s - floor >> width`` P = s to machine precision
    (the error is ``width * exp(-(s - floor)/width)``). ``width <= 0`` disables it.

    Returns
    -------
    (P, dP_ds) : tuple of float
        Pressure [Pa] and the bulk-modulus factor [-].
    """
    if width <= 0.0:
        return s, 1.0
    if s - floor > 40.0 * width:  # z > 40 without the division (the common case)
        return s, 1.0
    z = (s - floor) / width
    if z < -40.0:
        ez = math.exp(z)
        return floor + width * ez, ez
    ez = math.exp(z)
    return floor + width * math.log1p(ez), ez / (1.0 + ez)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def chamber_pressure_rates(q1f, q2f, x, x_dot, dp, area, v1i, v2i, bulk, k_lc):
    """Linear-fluid pressure rates of the two cylinder chambers, eq 4.25-4.26 [Pa/s].

    ``Q_1f = A x_dot + (V_1i + A x)/B dP1/dt + K_Lc (P1 - P2)`` and
    ``Q_2f = A x_dot - (V_2i - A x)/B dP2/dt + K_Lc (P1 - P2)``, solved for the rates.
    ``q1f`` [m^3/s] flows into chamber 1, ``q2f`` out of chamber 2; ``dp = P1 - P2`` [Pa].
    Raises nothing: a chamber volume <= 0 (piston beyond its stroke) gives a non-finite
    rate that the integrator reports as divergence.
    """
    v1 = v1i + area * x
    v2 = v2i - area * x
    leak = k_lc * dp
    b12 = bulk / (v1 * v2)  # one division for both chambers
    ds1 = b12 * v2 * (q1f - area * x_dot - leak)  # eq 4.25
    ds2 = b12 * v1 * (area * x_dot + leak - q2f)  # eq 4.26
    return ds1, ds2


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def piston_friction(x_dot, friction_max, gradient):
    """Piston seal Coulomb friction with a crossover gradient, eq 4.28 [N].

    ``F_Fc = clip(c_Cf x_dot, -F_Mx, F_Mx)``; ``x_dot`` [m/s], ``friction_max`` [N],
    ``gradient`` c_Cf [N s/m].
    """
    f = gradient * x_dot
    if f >= friction_max:
        return friction_max
    if f <= -friction_max:
        return -friction_max
    return f


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def net_force(x, dp, friction, area, strut_stiffness):
    """Net force on the fuselage, eq 4.27, 4.29, 4.30 [N].

    ``F_EHA = A (P1 - P2) - F_Fc`` (4.27), ``F_Sp = k x`` (4.29),
    ``F_Ne = k x - F_EHA`` (4.30). ``x`` [m], ``dp`` [Pa], ``friction`` [N], ``area``
    [m^2], ``strut_stiffness`` [N/m].
    """
    f_eha = area * dp - friction  # eq 4.27
    return strut_stiffness * x - f_eha  # eq 4.29, 4.30


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def accumulator_rate(q_acc, bulk_hose, volume_hose):
    """Hose accumulator, eq 4.24: ``dP_Ac/dt = Q_Ac B_Ef / V_Ho`` [Pa/s].

    Eq 4.24 is printed with Q_El; the accumulator's net inflow is Q_Ac of eq 4.21
    (external leakage in, check-valve flows out), which is what conserves volume.
    """
    return q_acc * bulk_hose / volume_hose  # eq 4.24 with Q_Ac of eq 4.21

"""Layout of the nonlinear Resonant EHA's compiled arrays, in one place: the parameter
vector ``p`` (indices ``P_*``, filled by :func:`pack_parameters`), the state vector ``y``
(indices ``S_*``, names :data:`STATE_NAMES`), the outputs (:data:`OUTPUT_NAMES`), and the
error scale :data:`ERROR_SCALE` / divergence bound :data:`DIVERGENCE_BOUND` of the
physical states. Read by the right-hand side (:mod:`plants._eha_rhs`), the scalar and lane
kernels, any kernel that embeds EHAs (:mod:`plants._airframe_kernel`) and the model
(:class:`plants.ResonantEHA`).

``y``: the physical states (the first :data:`N_ERR`, which the error control sees),
energy accumulators (integrated exactly alongside, for the energy bookkeeping), the drive
position at the state's time and the last accepted step size (so that a state fully
determines the continuation).
"""


from __future__ import annotations

import math

import numpy as np

from acsr.params import EHAParams
from plants.poppet import N_CONST as POPPET_N
from plants.poppet import poppet_constants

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
#: states of one EHA in a bigger state vector, by circuit and motor mode (P_NINT without
#: energy bookkeeping): torque mode 7 (S_THM .. S_SAC), voltage mode 8 (+ S_I), refeeding
#: circuit 14 (+ S_I, held in torque mode, and the check valves S_XV1 .. S_Q02)
N_EHA_TORQUE, N_EHA_VOLTAGE, N_EHA_REFEED = 7, 8, 14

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
#: The outputs' units (pressures absolute; flows through the check valves and the
#: accumulator's refeed line; ``torque`` the applied motor torque, ``shaft_torque`` the
#: split shaft's, ``pump_torque`` the pump's hydraulic torque).
OUTPUT_UNITS = {
    "F_net": "N", "P1": "Pa", "P2": "Pa", "theta_m": "rad", "omega_m": "rad/s",
    "theta_p": "rad", "omega_p": "rad/s", "current": "A", "x": "m", "x_dot": "m/s",
    "torque": "N m", "electrical_power": "W", "shaft_torque": "N m", "pump_torque": "N m",
    "P_acc": "Pa", "Q_c1": "m^3/s", "Q_c2": "m^3/s", "Q_1f": "m^3/s", "voltage": "V",
}
assert tuple(OUTPUT_UNITS) == OUTPUT_NAMES

# ---- names, scales and packing -------------------------------------------------------
#: Names of the state vector entries (units: rad, rad/s, Pa, A, m, m/s, m^3/s, J, s).
STATE_NAMES = (
    "theta_m", "omega_m", "theta_p", "omega_p", "s1", "s2", "s_acc", "current",
    "valve1_lift", "valve1_velocity", "valve1_flow", "valve2_lift", "valve2_velocity",
    "valve2_flow", "energy_electrical", "energy_copper", "energy_motor", "energy_viscous",
    "energy_pump_friction", "energy_leakage", "energy_piston_friction", "energy_gearbox",
    "energy_compression", "energy_valves", "x", "x_dot", "step_size",
)

#: Error scales of the physical states: the integrator's weight is rtol * (scale + |y|).
#: The angles carry a tight absolute scale (0.02 rad: rtol 1e-6 then holds the pumped
#: volume D theta to 5e-15 m^3, i.e. the chamber pressures to ~0.4 Pa) and the speeds a
#: loose one (100 rad/s): F_net follows the pressures, which integrate the pump speed, so a
#: speed error matters only through the angle it accumulates. The benchmark
#: (``experiments.benchmark``) compares these weights with uniform ones at equal F_net
#: error (docs/performance.md).
ERROR_SCALE = np.array([0.02, 100.0, 0.02, 100.0, 1e6, 1e6, 1e6, 1.0, 1e-4, 0.1, 1e-6, 1e-4,
                        0.1, 1e-6])
#: Typical magnitudes of the physical states (angles 1 rad, speeds 10 rad/s, pressures
#: 1 MPa, ...): the finite-difference steps of linearise() are 1e-6 of them, and the
#: solve_ivp references (benchmark, tests) take them, times rtol, as absolute tolerances.
TYPICAL_MAGNITUDE = np.array([1.0, 10.0, 1.0, 10.0, 1e6, 1e6, 1e6, 1.0, 1e-4, 0.1, 1e-6,
                              1e-4, 0.1, 1e-6])
#: Divergence bounds of the physical states (a state beyond its bound stops the run).
DIVERGENCE_BOUND = np.array([1e7, 1e5, 1e7, 1e5, 1e10, 1e10, 1e10, 1e4, 1.0, 1e4, 1.0, 1.0,
                             1e4, 1.0])


def pack_parameters(params: EHAParams, *, circuit: str, free_play: bool, motor_mode: str,
                    coulomb_friction: bool, leakage: bool, cavitation: bool,
                    split_shaft: bool, current_loop_bandwidth_hz: float,
                    cavitation_width: float, energy: bool, method: str,
                    locate_kinks: bool) -> np.ndarray:
    """The kernels' parameter vector (slots ``P_*`` above), shape (N_PARAM,).

    The options are those of :class:`plants.ResonantEHA` (validated there): switched-off
    effects (leakage, Coulomb friction, free play, cavitation) enter as zero coefficients,
    the circuit, motor mode, shaft model and method as 0/1 flags.
    """
    pr = params
    m, pu, cy, hy = pr.motor, pr.pump, pr.cylinder, pr.hydraulics
    p = np.zeros(N_PARAM)
    # Table 5.2's I is the combined rotor, coupling and pump inertia (eq 4.18, Section
    # 5.2.3 "including the hydraulic pump inertia"): the motor side of the split shaft
    # carries I - I_p.
    p[P_IM] = m.inertia - pu.gear_inertia  # rigid: the kernel adds I_p back
    p[P_IP] = pu.gear_inertia
    p[P_KT] = m.torque_constant
    p[P_KC] = m.back_emf_constant
    p[P_R] = m.resistance
    p[P_L] = m.inductance
    p[P_CM] = m.viscous_friction
    p[P_CP] = pu.gear_viscous_friction
    p[P_D] = pu.displacement
    leak = 1.0 if leakage else 0.0
    p[P_KIL_POS] = leak * pu.internal_leakage_pos
    p[P_KIL_NEG] = leak * pu.internal_leakage_neg
    p[P_KEL] = leak * pu.external_leakage
    p[P_KLC] = leak * cy.piston_leakage
    fric = 1.0 if coulomb_friction else 0.0
    p[P_FC_POS] = fric * pu.coulomb_friction_pos
    p[P_FC_NEG] = fric * pu.coulomb_friction_neg
    p[P_FC_GRAD] = pu.friction_crossover_gradient
    p[P_FMX] = fric * cy.friction_force
    p[P_CCF] = cy.friction_crossover_gradient
    p[P_FP] = pu.free_play_angle if free_play else 0.0
    p[P_KT_SHAFT] = pu.shaft_stiffness
    p[P_A] = cy.piston_area
    p[P_B] = hy.bulk_modulus
    p[P_V1] = hy.chamber_volume
    p[P_V2] = hy.chamber_volume
    p[P_PV] = hy.vapour_pressure
    p[P_PW] = cavitation_width if cavitation else 0.0
    p[P_K] = pr.strut_stiffness
    rf = pr.refeeding
    if rf is not None:
        p[P_VHO] = rf.hose_volume
        p[P_BHO] = rf.hose_bulk_modulus
        p[P_VALVE:] = poppet_constants(rf.valve, hy.density)
    else:  # enclosed without a hose: a stiff, large accumulator (P_Ac ~ constant)
        p[P_VHO] = 1.0
        p[P_BHO] = hy.bulk_modulus
    p[P_REFEED] = 1.0 if circuit == "refeeding" else 0.0
    p[P_VOLTAGE] = 1.0 if motor_mode == "voltage" else 0.0
    p[P_RIGID] = 0.0 if split_shaft else 1.0
    # inner current loop: (R + K_p)/L = 2 pi f_c
    p[P_KP] = max(0.0, 2.0 * math.pi * current_loop_bandwidth_hz * m.inductance
                    - m.resistance)
    p[P_PREF] = hy.system_pressure
    p[P_VSUP] = m.supply_voltage
    p[P_INV_IM] = 1.0 / p[P_IM]
    p[P_INV_IP] = 1.0 / p[P_IP]
    # leading states the integrator advances: mechanics, chambers, accumulator; the
    # winding current in voltage mode; the valves in the refeeding circuit; the energy
    # accumulators when energy bookkeeping is on
    if energy:
        n_int = S_E_VALVE + 1
    elif circuit == "refeeding":
        n_int = N_ERR
    elif motor_mode == "voltage":
        n_int = S_I + 1
    else:
        n_int = S_SAC + 1
    p[P_NINT] = float(n_int)
    p[P_METHOD] = (1.0 if method == "dop853" else
                     0.0 if locate_kinks else 2.0)
    return p


#: What ``from plants._eha_layout import *`` gives the kernels: the index constants and
#: counts (P_*, S_*, N_*), the names and the scales.
__all__ = sorted(n for n in dir() if n.isupper() and not n.startswith("_")) + [
    "pack_parameters"]

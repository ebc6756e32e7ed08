"""Layout of the nonlinear Resonant EHA's compiled state: the parameter vector ``p``
(indices ``P_*``, packed by :mod:`plants.eha`), the state vector ``y`` (indices ``S_*``)
and the outputs (:data:`OUTPUT_NAMES`). One definition, read by the right-hand side
(:mod:`plants._eha_rhs`), the scalar and lane kernels and any kernel that embeds EHAs.

``y``: the physical states (the first :data:`N_ERR`, which the error control sees),
energy accumulators (integrated exactly alongside, for the energy bookkeeping), the drive
position at the state's time and the last accepted step size (so that a state fully
determines the continuation).
"""

from __future__ import annotations

from plants.poppet import N_CONST as POPPET_N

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

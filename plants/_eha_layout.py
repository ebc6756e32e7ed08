"""Layout of the nonlinear Resonant EHA's compiled arrays: names, scales, parameter packing.

The compiled kernels (:mod:`plants._eha_kernel`, :mod:`plants._eha_lanes`) take three
float64 arrays per plant besides the state; this module builds them from an
:class:`acsr.params.EHAParams` and the model options of :class:`plants.ResonantEHA`:

* the parameter vector ``p`` (slots ``P_*`` of :mod:`plants._eha_kernel`), by
  :func:`pack_parameters`;
* the error scale :data:`ERROR_SCALE` of the step-size control and the divergence bound
  :data:`DIVERGENCE_BOUND` of the physical states (first ``N_ERR`` states).

The state vector's entries are :data:`STATE_NAMES` (indices ``S_*``), the outputs
:data:`OUTPUT_NAMES`.
"""

from __future__ import annotations

import math

import numpy as np

from acsr.params import EHAParams
from plants import _eha_kernel as K
from plants.poppet import poppet_constants

__all__ = ["STATE_NAMES", "OUTPUT_NAMES", "ERROR_SCALE", "TYPICAL_MAGNITUDE",
           "DIVERGENCE_BOUND", "pack_parameters"]

#: Names of the state vector entries (units: rad, rad/s, Pa, A, m, m/s, m^3/s, J, s).
STATE_NAMES = (
    "theta_m", "omega_m", "theta_p", "omega_p", "s1", "s2", "s_acc", "current",
    "valve1_lift", "valve1_velocity", "valve1_flow", "valve2_lift", "valve2_velocity",
    "valve2_flow", "energy_electrical", "energy_copper", "energy_motor", "energy_viscous",
    "energy_pump_friction", "energy_leakage", "energy_piston_friction", "energy_gearbox",
    "energy_compression", "energy_valves", "x", "x_dot", "step_size",
)
#: Names of the outputs returned by ``advance`` (units in :class:`plants.ResonantEHA`).
OUTPUT_NAMES = K.OUTPUT_NAMES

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
    """The kernels' parameter vector (slots ``plants._eha_kernel.P_*``), shape (N_PARAM,).

    The options are those of :class:`plants.ResonantEHA` (validated there): switched-off
    effects (leakage, Coulomb friction, free play, cavitation) enter as zero coefficients,
    the circuit, motor mode, shaft model and method as 0/1 flags.
    """
    pr = params
    m, pu, cy, hy = pr.motor, pr.pump, pr.cylinder, pr.hydraulics
    p = np.zeros(K.N_PARAM)
    # Table 5.2's I is the combined rotor, coupling and pump inertia (eq 4.18, Section
    # 5.2.3 "including the hydraulic pump inertia"): the motor side of the split shaft
    # carries I - I_p.
    p[K.P_IM] = m.inertia - pu.gear_inertia  # rigid: the kernel adds I_p back
    p[K.P_IP] = pu.gear_inertia
    p[K.P_KT] = m.torque_constant
    p[K.P_KC] = m.back_emf_constant
    p[K.P_R] = m.resistance
    p[K.P_L] = m.inductance
    p[K.P_CM] = m.viscous_friction
    p[K.P_CP] = pu.gear_viscous_friction
    p[K.P_D] = pu.displacement
    leak = 1.0 if leakage else 0.0
    p[K.P_KIL_POS] = leak * pu.internal_leakage_pos
    p[K.P_KIL_NEG] = leak * pu.internal_leakage_neg
    p[K.P_KEL] = leak * pu.external_leakage
    p[K.P_KLC] = leak * cy.piston_leakage
    fric = 1.0 if coulomb_friction else 0.0
    p[K.P_FC_POS] = fric * pu.coulomb_friction_pos
    p[K.P_FC_NEG] = fric * pu.coulomb_friction_neg
    p[K.P_FC_GRAD] = pu.friction_crossover_gradient
    p[K.P_FMX] = fric * cy.friction_force
    p[K.P_CCF] = cy.friction_crossover_gradient
    p[K.P_FP] = pu.free_play_angle if free_play else 0.0
    p[K.P_KT_SHAFT] = pu.shaft_stiffness
    p[K.P_A] = cy.piston_area
    p[K.P_B] = hy.bulk_modulus
    p[K.P_V1] = hy.chamber_volume
    p[K.P_V2] = hy.chamber_volume
    p[K.P_PV] = hy.vapour_pressure
    p[K.P_PW] = cavitation_width if cavitation else 0.0
    p[K.P_K] = pr.strut_stiffness
    rf = pr.refeeding
    if rf is not None:
        p[K.P_VHO] = rf.hose_volume
        p[K.P_BHO] = rf.hose_bulk_modulus
        p[K.P_VALVE:] = poppet_constants(rf.valve, hy.density)
    else:  # enclosed without a hose: a stiff, large accumulator (P_Ac ~ constant)
        p[K.P_VHO] = 1.0
        p[K.P_BHO] = hy.bulk_modulus
    p[K.P_REFEED] = 1.0 if circuit == "refeeding" else 0.0
    p[K.P_VOLTAGE] = 1.0 if motor_mode == "voltage" else 0.0
    p[K.P_RIGID] = 0.0 if split_shaft else 1.0
    # inner current loop: (R + K_p)/L = 2 pi f_c
    p[K.P_KP] = max(0.0, 2.0 * math.pi * current_loop_bandwidth_hz * m.inductance
                    - m.resistance)
    p[K.P_PREF] = hy.system_pressure
    p[K.P_VSUP] = m.supply_voltage
    p[K.P_INV_IM] = 1.0 / p[K.P_IM]
    p[K.P_INV_IP] = 1.0 / p[K.P_IP]
    # leading states the integrator advances: mechanics, chambers, accumulator; the
    # winding current in voltage mode; the valves in the refeeding circuit; the energy
    # accumulators when energy bookkeeping is on
    if energy:
        n_int = K.S_E_VALVE + 1
    elif circuit == "refeeding":
        n_int = K.N_ERR
    elif motor_mode == "voltage":
        n_int = K.S_I + 1
    else:
        n_int = K.S_SAC + 1
    p[K.P_NINT] = float(n_int)
    p[K.P_METHOD] = (1.0 if method == "dop853" else
                     0.0 if locate_kinks else 2.0)
    return p

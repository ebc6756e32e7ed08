"""The nonlinear Resonant EHA (thesis Section 4.4 and 5.2) as a sampled-data plant.

:class:`ResonantEHA` implements :class:`acsr.protocols.Plant` (``reset``, ``advance``,
the compiled ``advance_many`` fast path) with a numba Dormand-Prince 5(4) integrator
(:mod:`plants._eha_kernel`) over the components of :mod:`plants._components`:

* BLDC motor, eq 4.16-4.18: ``motor_mode="torque"`` (ideal current loop, ``i = T/K_t``)
  or ``"voltage"`` (winding R, L and back-EMF integrated, driven by an inner proportional
  current loop with back-EMF feed-forward, ``E = R i_ref - K_C w + K_p (i_ref - i)``, of
  bandwidth ``current_loop_bandwidth_hz``; the input is still the torque command T).
* Pump flows with internal (sign-dependent, Section 5.2.6) and external leakage, eq
  4.19-4.20; pump Coulomb + viscous friction (Section 5.2.4).
* Split shaft with free play, eq 5.5-5.6 (motor side ``I - I_p``, pump gears ``I_p``).
* Enclosed circuit eq 4.31-4.32, or refeeding circuit eq 4.21-4.24 with two poppet check
  valves (eq 3.11-3.19, :mod:`plants.poppet`). The case drain fills the hose accumulator
  (eq 4.24) in both circuits.
* Chambers with compressibility and volume change, piston leakage, eq 4.25-4.26, with a
  smooth cavitation floor (absolute vapour pressure; :func:`plants._components.smooth_floor`).
* Piston Coulomb friction eq 4.28, strut spring and net fuselage force eq 4.27-4.30.

Integrator (measured in ``experiments.benchmark``): Dormand-Prince 5(4) with kink
location (a step never straddles a free-play edge of eq 5.5 or an end of the pump-friction
crossover band: a trial step that crosses one is redone to end on it) and error control at
``rtol = 1e-6`` (error scales: ``_SCALE``): relative F_net error 2.3e-5 on the default
scenario over 2 s and 5.1e-5 on the pure 20 Hz sine over 0.5 s, against a DOP853 rtol
1e-10 ``solve_ivp`` reference on the same right-hand side (issue: <= 1e-4). Without kink
location the same accuracy needs rtol 2e-7 and ~40 % more steps. The step count (~22 k
error-tested steps and ~2.6 k kink cuts per simulated second at 20 Hz, 6 rhs evaluations
per step at ~45 ns each including the step's own work, ~150x real time on this
machine) is
set by the split shaft: the pump gears
(I_p = 5e-6 kg m^2) on k_T = 314 N m/rad ring at 1.30 kHz (linearised eigenvalue
-0.6 +- 8179j 1/s: Section 5.2.4 puts only Coulomb friction on the pump), re-excited every
cycle by the Coulomb-friction crossover and the free-play contact; the ringing carries 2.9 %
of the F_net fluctuation, so it must be resolved in phase (>= 13 DP5 steps per period, see
``experiments.benchmark``) and no stiff (implicit) method can step over it. Each
simulated second crosses ~2.6 k kinks (the ringing takes the pump speed through the
friction band). An 8th-order pair (``method="dop853"``, without kink location) takes
fewer steps but more rhs evaluations at equal accuracy; weighting the error by what F_net
depends on (angles tight, speeds loose, ``_SCALE``) saved 11 % of the steps. rtol 3e-6
would reach ~165x with a 5.9e-5 error on the default scenario, but gives 1.4e-4 on the
pure 20 Hz sine (2e-6: 1.0e-4), so the default stays 1e-6.

Choices where the thesis is ambiguous are documented in the preset
:meth:`acsr.params.EHAParams.table_5_2` and in :data:`PISTON_LEAKAGE_CHOICE` /
:data:`FREE_PLAY_CHOICE` here; sign conventions in :mod:`plants._components`.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numba
import numpy as np

from acsr.params import EHAParams, check_value
from acsr.protocols import Drive
from plants import _eha_kernel as K
from plants import _eha_lanes as LANES
from plants.poppet import poppet_constants

__all__ = [
    "ResonantEHA",
    "PlantDivergedError",
    "PISTON_LEAKAGE_CHOICE",
    "FREE_PLAY_CHOICE",
    "STATE_NAMES",
    "OUTPUT_NAMES",
    "passive_fundamental",
    "piston_leakage_study",
    "free_play_study",
    "simulate_batch",
]

#: Names of the state vector entries (units: rad, rad/s, Pa, A, m, m/s, m^3/s, J, s).
STATE_NAMES = (
    "theta_m", "omega_m", "theta_p", "omega_p", "s1", "s2", "s_acc", "current",
    "valve1_lift", "valve1_velocity", "valve1_flow", "valve2_lift", "valve2_velocity",
    "valve2_flow", "energy_electrical", "energy_copper", "energy_motor", "energy_viscous",
    "energy_pump_friction", "energy_leakage", "energy_piston_friction", "energy_gearbox",
    "energy_compression", "energy_valves", "x", "x_dot", "step_size",
)
#: Names of the outputs returned by ``advance`` (units in :class:`ResonantEHA`).
OUTPUT_NAMES = K.OUTPUT_NAMES

#: The piston-leakage question (Table 5.2: 1.0e-11, Table 4.2: 1e-13 m^3/(s Pa)), settled
#: by simulation (:func:`piston_leakage_study`, run by ``experiments.linearisation``):
#: passive F_net fundamental per metre, 10-30 Hz in 1 Hz steps, 0.18 mm, -1 N m, Table 5.2
#: otherwise. Numbers from that run (minimum by parabolic interpolation on the grid).
PISTON_LEAKAGE_CHOICE: dict[str, Any] = {
    "chosen_m3_per_s_pa": 1.0e-13,
    "rejected_m3_per_s_pa": 1.0e-11,
    "thesis_minimum_hz": 20.0,
    "minimum_hz_chosen": 18.97,
    "minimum_hz_rejected": None,
    "reason": (
        "with 1e-13 (Table 4.2) the passive F_net fundamental has its minimum at 18.97 Hz "
        "(thesis, Section 6.1.1: 20 Hz, read off eight measured frequencies); with 1.0e-11 "
        "(Table 5.2) it rises monotonically from 10 Hz: the leakage (1e-11 x 40 bar = 4e-5 "
        "m^3/s) exceeds the piston's displacement flow (1.2e-5 m^3/s at 20 Hz, 0.18 mm), "
        "the chambers are short-circuited and there is no absorber. The same plant with "
        "free play, friction and leakage off has its minimum at 19.76 Hz (SingleDOF eq 4.13: "
        "19.8 Hz); the 1e-13 leakage and the Coulomb frictions move it to 19.0 Hz."),
}

#: The free-play reading (eq 5.5's dead band is +-theta_Fp; Section 5.2.7.1 / Figure 5.15
#: call the observed free play "the 40 deg gross rotation when the torque reversal
#: occurs"), settled by :func:`free_play_study` (simulated blocked-port +-1 N m reversal).
FREE_PLAY_CHOICE: dict[str, Any] = {
    "theta_fp_half_width_deg": 20.0,
    "total_dead_band_deg": 40.0,
    "simulated_gross_rotation_deg": {"20": 41.9, "40": 82.1},
    "reason": ("a reversal turns the rotor through 2 theta_Fp plus compressibility: "
               "theta_Fp = 20 deg gives 41.9 deg (Figure 5.15: 40 deg), theta_Fp = 40 deg "
               "gives 82.1 deg; Table 5.2's 40 deg is the total dead band"),
}


class PlantDivergedError(RuntimeError):
    """The plant integration diverged or produced a non-finite state.

    Attributes
    ----------
    time : float
        Time reached when the failure was detected [s].
    state : np.ndarray
        The state at that time (``STATE_NAMES``).
    reason : str
        What failed (non-finite, bound exceeded, step underflow, too many steps).
    """

    def __init__(self, message: str, time: float, state: np.ndarray, reason: str) -> None:
        super().__init__(message)
        self.time = float(time)
        self.state = np.array(state, dtype=float)
        self.reason = reason


_REASONS = {1: "non-finite state", 2: "state beyond its divergence bound",
            3: "step size underflow", 4: "too many steps in one sample interval"}

# Error scales (the integrator's weight is rtol * (scale + |y|); angles rtol * scale) and
# divergence bounds of the physical states. The angles carry a tight absolute scale
# (0.02 rad: rtol 1e-6 then holds the pumped volume D theta to 5e-15 m^3, i.e. the
# chamber pressures to ~0.4 Pa) and the speeds a loose one (100 rad/s): F_net follows the
# pressures, which integrate the pump speed, so a speed error matters only through the
# angle it accumulates. Measured on the default scenario against the DOP853 reference
# (experiments.benchmark): 11 % fewer steps than angle 1 rad / speed 10 rad/s at the same
# F_net error (2.3e-5 vs 2.6e-5; pure 20 Hz sine 5.1e-5 for both).
_SCALE = np.array([0.02, 100.0, 0.02, 100.0, 1e6, 1e6, 1e6, 1.0, 1e-4, 0.1, 1e-6, 1e-4,
                   0.1, 1e-6])
#: Typical magnitudes of the physical states (angles 1 rad, speeds 10 rad/s, pressures
#: 1 MPa, ...): the finite-difference steps of linearise() are 1e-6 of them, and the
#: solve_ivp references (benchmark, tests) take them, times rtol, as absolute tolerances.
TYPICAL_MAGNITUDE = np.array([1.0, 10.0, 1.0, 10.0, 1e6, 1e6, 1e6, 1.0, 1e-4, 0.1, 1e-6,
                              1e-4, 0.1, 1e-6])
_BOUND = np.array([1e7, 1e5, 1e7, 1e5, 1e10, 1e10, 1e10, 1e4, 1.0, 1e4, 1.0, 1.0, 1e4, 1.0])


def _inverse_floor(pressure: float, floor: float, width: float) -> float:
    """Linear-fluid pressure s giving absolute ``pressure`` [Pa] through the smooth floor."""
    if width <= 0.0:
        return pressure
    z = (pressure - floor) / width
    if z > 40.0:
        return pressure
    z = max(z, 1e-12)
    return floor + width * math.log(math.expm1(z))


class ResonantEHA:
    """The nonlinear Resonant EHA of thesis Section 4.4 / 5.2 (a :class:`acsr.protocols.Plant`).

    Parameters
    ----------
    params : EHAParams
        Physical parameters (:meth:`EHAParams.table_5_2`, :meth:`EHAParams.table_4_2`).
    circuit : {"enclosed", "refeeding"}
        Hydraulic circuit: eq 4.31-4.32, or eq 4.21-4.24 with two check valves
        (needs ``params.refeeding``).
    free_play : bool
        Gear-pump free play of eq 5.5 (dead band ``params.pump.free_play_angle`` each side).
    motor_mode : {"torque", "voltage"}
        Ideal current loop, or winding dynamics with an inner current loop (module doc).
    coulomb_friction : bool
        Pump Coulomb friction (Section 5.2.4) and piston seal friction (eq 4.28).
    leakage : bool
        Pump internal/external and piston leakage (eq 4.19-4.20, 4.25-4.26).
    cavitation : bool
        Smooth cavitation floor at ``params.hydraulics.vapour_pressure`` (absolute).
    split_shaft : bool
        Motor and pump gears as two inertias joined by ``k_T`` (eq 5.5-5.6); ``False``
        joins them rigidly (requires ``free_play=False``), the single-DOF transmission.
    rtol : float
        Relative tolerance of the compiled integrator [-].
    current_loop_bandwidth_hz : float
        Bandwidth of the inner current loop in voltage mode [Hz].
    cavitation_width : float
        Width of the smooth floor [Pa]; above ``floor + 40 width`` pressures are exact.
    method : {"dopri5", "dop853"}
        Embedded Runge-Kutta pair: Dormand-Prince 5(4) (default) or 8(5,3). Measured in
        ``experiments.benchmark``: the kinks of free play and Coulomb friction, not smooth
        accuracy, set the step count, so the 8th-order pair is not faster here.
    locate_kinks : bool
        Dormand-Prince 5(4) only: end steps at the kinks of the right-hand side (free-play
        edges, ends of the pump-friction crossover band) instead of letting the error
        control straddle them. Same equations; measured ~6x smaller F_net error at the
        same rtol (module docstring).
    energy : bool
        Integrate the energy accumulators (``energy_*`` states [J]: electrical input,
        copper, motor mechanical, viscous, pump friction, leakage, piston friction,
        gearbox work, compression, valve throttling) for power bookkeeping; off by
        default (measured: they cost ~5-15 % speed, same steps; the error norm ignores them).

    Attributes
    ----------
    input_names : tuple[str, ...]
        ``("T",)``: motor torque command T_Mo [N m] (sign of :mod:`plants.linear`).
    output_names : tuple[str, ...]
        ``F_net`` [N] net fuselage force (eq 4.30); ``P1``, ``P2`` [Pa, absolute] line
        pressures; ``theta_m``, ``omega_m``, ``theta_p``, ``omega_p`` [rad, rad/s] motor and
        pump angles/speeds (pump sense); ``current`` [A] (sign of T); ``x`` [m], ``x_dot``
        [m/s] piston; ``torque`` [N m] command; ``electrical_power`` [W] (torque mode:
        ``R i^2 - K_C w i``; voltage mode ``E i``); ``shaft_torque`` [N m] pump-shaft
        torque T_ex of eq 5.5 in the sign of T (equals ``T + I_m alpha_m + c_m w_m``; it
        must not reverse to stay out of the free play); ``pump_torque`` [N m]
        ``D (P1 - P2)``; ``P_acc`` [Pa] accumulator; ``Q_c1``, ``Q_c2`` [m^3/s]
        check-valve flows (0 for the enclosed circuit); ``Q_1f`` [m^3/s] flow into
        cylinder side 1 (Figure 4.13); ``voltage`` [V] winding voltage E of eq 4.16
        (voltage mode: the current loop's output, limited to
        ``MotorParams.supply_voltage``; torque mode: ``R i - K_C w`` with the ideal loop).
    sensor_names : tuple[str, ...]
        ``("F_net",)``.
    state_names : tuple[str, ...]
        :data:`STATE_NAMES`.
    """

    input_names = ("T",)
    output_names = OUTPUT_NAMES
    sensor_names = ("F_net",)
    state_names = STATE_NAMES

    def __init__(self, params: EHAParams, circuit: str = "enclosed", free_play: bool = True,
                 motor_mode: str = "torque", *, coulomb_friction: bool = True,
                 leakage: bool = True, cavitation: bool = True, split_shaft: bool = True,
                 rtol: float = 1e-6, current_loop_bandwidth_hz: float = 1000.0,
                 cavitation_width: float = 1e4, energy: bool = False,
                 method: str = "dopri5", locate_kinks: bool = True) -> None:
        if not isinstance(params, EHAParams):
            raise ValueError(f"params must be an EHAParams, got {type(params).__name__}")
        if circuit not in ("enclosed", "refeeding"):
            raise ValueError(f"circuit = {circuit!r}: expected 'enclosed' or 'refeeding'")
        if circuit == "refeeding" and params.refeeding is None:
            raise ValueError("circuit = 'refeeding' needs params.refeeding (RefeedingParams)")
        if motor_mode not in ("torque", "voltage"):
            raise ValueError(f"motor_mode = {motor_mode!r}: expected 'torque' or 'voltage'")
        if not split_shaft and free_play and params.pump.free_play_angle > 0.0:
            raise ValueError("split_shaft = False (rigid coupling) needs free_play = False")
        self.rtol = check_value("rtol", rtol, "-")
        if not 1e-12 <= self.rtol <= 1e-2:
            raise ValueError(f"rtol = {self.rtol} - must lie in [1e-12, 1e-2]")
        self.current_loop_bandwidth_hz = check_value(
            "current_loop_bandwidth_hz", current_loop_bandwidth_hz, "Hz")
        self.cavitation_width = check_value("cavitation_width", cavitation_width, "Pa")
        if params.pump.gear_inertia >= params.motor.inertia and split_shaft:
            raise ValueError(
                f"EHAParams.pump.gear_inertia = {params.pump.gear_inertia} kg m^2 must be below "
                f"the combined inertia motor.inertia = {params.motor.inertia} kg m^2")
        self.params = params
        self.circuit = circuit
        self.free_play = bool(free_play)
        self.motor_mode = motor_mode
        self.coulomb_friction = bool(coulomb_friction)
        self.leakage = bool(leakage)
        self.cavitation = bool(cavitation)
        self.split_shaft = bool(split_shaft)
        self.energy = bool(energy)
        if method not in ("dopri5", "dop853"):
            raise ValueError(f"method = {method!r}: expected 'dopri5' or 'dop853'")
        self.method = method
        self.locate_kinks = bool(locate_kinks)
        self.max_steps = 200_000
        self._p = self._pack()
        self._scale = _SCALE.copy()
        self._bound = _BOUND.copy()
        self._secondary_cache: Any = None
        # operating point of the published shaft-torque model: the thesis test (Section
        # 6.1.1: 0.18 mm at 20 Hz, -1 N m) until reset(scenario) says otherwise
        self._model_point: tuple[float, float, float] = (0.18e-3, 20.0, -1.0)
        self._shaft_cache: dict[tuple[float, float, float], Any] = {}

    # -- constructors ------------------------------------------------------------------
    @classmethod
    def proof_of_concept(cls, **kwargs: Any) -> "ResonantEHA":
        """Table 5.2: the proof-of-concept enclosed device of Chapters 5-6."""
        return cls(EHAParams.table_5_2(), circuit="enclosed", **kwargs)

    @classmethod
    def table_4_2(cls, **kwargs: Any) -> "ResonantEHA":
        """Table 4.2: the refeeding-circuit model of Section 4.4.1 (no free play)."""
        kwargs.setdefault("free_play", False)
        return cls(EHAParams.table_4_2(), circuit="refeeding", **kwargs)

    def with_options(self, **kwargs: Any) -> "ResonantEHA":
        """A copy with some constructor options changed (``params=`` included)."""
        opts = dict(params=self.params, circuit=self.circuit, free_play=self.free_play,
                    motor_mode=self.motor_mode, coulomb_friction=self.coulomb_friction,
                    leakage=self.leakage, cavitation=self.cavitation,
                    split_shaft=self.split_shaft, rtol=self.rtol,
                    current_loop_bandwidth_hz=self.current_loop_bandwidth_hz,
                    cavitation_width=self.cavitation_width, energy=self.energy,
                    method=self.method, locate_kinks=self.locate_kinks)
        opts.update(kwargs)
        return type(self)(**opts)

    # -- parameter vector ----------------------------------------------------------------
    def _pack(self) -> np.ndarray:
        pr = self.params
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
        leak = 1.0 if self.leakage else 0.0
        p[K.P_KIL_POS] = leak * pu.internal_leakage_pos
        p[K.P_KIL_NEG] = leak * pu.internal_leakage_neg
        p[K.P_KEL] = leak * pu.external_leakage
        p[K.P_KLC] = leak * cy.piston_leakage
        fric = 1.0 if self.coulomb_friction else 0.0
        p[K.P_FC_POS] = fric * pu.coulomb_friction_pos
        p[K.P_FC_NEG] = fric * pu.coulomb_friction_neg
        p[K.P_FC_GRAD] = pu.friction_crossover_gradient
        p[K.P_FMX] = fric * cy.friction_force
        p[K.P_CCF] = cy.friction_crossover_gradient
        p[K.P_FP] = pu.free_play_angle if self.free_play else 0.0
        p[K.P_KT_SHAFT] = pu.shaft_stiffness
        p[K.P_A] = cy.piston_area
        p[K.P_B] = hy.bulk_modulus
        p[K.P_V1] = hy.chamber_volume
        p[K.P_V2] = hy.chamber_volume
        p[K.P_PV] = hy.vapour_pressure
        p[K.P_PW] = self.cavitation_width if self.cavitation else 0.0
        p[K.P_K] = pr.strut_stiffness
        rf = pr.refeeding
        if rf is not None:
            p[K.P_VHO] = rf.hose_volume
            p[K.P_BHO] = rf.hose_bulk_modulus
            p[K.P_VALVE:] = poppet_constants(rf.valve, hy.density)
        else:  # enclosed without a hose: a stiff, large accumulator (P_Ac ~ constant)
            p[K.P_VHO] = 1.0
            p[K.P_BHO] = hy.bulk_modulus
        p[K.P_REFEED] = 1.0 if self.circuit == "refeeding" else 0.0
        p[K.P_VOLTAGE] = 1.0 if self.motor_mode == "voltage" else 0.0
        p[K.P_RIGID] = 0.0 if self.split_shaft else 1.0
        # inner current loop: (R + K_p)/L = 2 pi f_c
        p[K.P_KP] = max(0.0, 2.0 * math.pi * self.current_loop_bandwidth_hz * m.inductance
                        - m.resistance)
        p[K.P_PREF] = hy.system_pressure
        p[K.P_VSUP] = m.supply_voltage
        p[K.P_INV_IM] = 1.0 / p[K.P_IM]
        p[K.P_INV_IP] = 1.0 / p[K.P_IP]
        # leading states the integrator advances: mechanics, chambers, accumulator; the
        # winding current in voltage mode; the valves in the refeeding circuit; the energy
        # accumulators when energy bookkeeping is on
        if self.energy:
            n_int = K.S_E_VALVE + 1
        elif self.circuit == "refeeding":
            n_int = K.N_ERR
        elif self.motor_mode == "voltage":
            n_int = K.S_I + 1
        else:
            n_int = K.S_SAC + 1
        p[K.P_NINT] = float(n_int)
        p[K.P_METHOD] = (1.0 if self.method == "dop853" else
                         0.0 if self.locate_kinks else 2.0)
        return p

    @property
    def parameter_vector(self) -> np.ndarray:
        """Copy of the packed parameter vector (indices ``plants._eha_kernel.P_*``)."""
        return self._p.copy()

    # -- equilibrium ---------------------------------------------------------------------
    def equilibrium(self, offset_torque_nm: float = -1.0, x: float = 0.0,
                    x_dot: float = 0.0) -> np.ndarray:
        """Static (leakage-drift) equilibrium for a constant torque T [N m].

        Pressures about the system pressure with ``P1 - P2 = (-T - friction)/D`` (the
        pump torque balances the motor torque less friction), the shaft wound up onto its
        loaded flank, the rotor turning at the leakage drift speed plus ``A x_dot / D``
        (so a sinusoidal run starts on its trajectory), valves shut.

        Parameters
        ----------
        offset_torque_nm : float
            Constant command T [N m].
        x, x_dot : float
            Initial piston position [m] and velocity [m/s].

        Returns
        -------
        np.ndarray
            State vector, shape (N_STATE,).
        """
        from scipy.optimize import brentq

        t0 = check_value("offset_torque_nm", offset_torque_nm, "N m", "finite")
        p = self._p
        d = p[K.P_D]
        a = p[K.P_A]
        pac = self.params.hydraulics.system_pressure
        rigid = p[K.P_RIGID] > 0.5
        c_tot = p[K.P_CM] + p[K.P_CP]

        def speed(dp: float) -> float:
            k_il = p[K.P_KIL_POS] if dp >= 0 else p[K.P_KIL_NEG]
            return ((k_il + p[K.P_KLC] + 0.5 * p[K.P_KEL]) * dp + a * x_dot) / d

        def coulomb(w: float) -> float:
            return float(np.clip(p[K.P_FC_GRAD] * w, -p[K.P_FC_NEG], p[K.P_FC_POS]))

        def balance(dp: float) -> float:
            w = speed(dp)
            return d * dp + t0 + c_tot * w + coulomb(w)

        lim = 1e9
        dp = brentq(balance, -lim, lim, xtol=1e-6, rtol=1e-14) if balance(-lim) < 0 < balance(lim) \
            else -t0 / d
        w = speed(dp)
        y = np.zeros(K.N_STATE)
        floor, width = p[K.P_PV], p[K.P_PW]
        y[K.S_S1] = _inverse_floor(max(pac + 0.5 * dp, floor + 1.0), floor, width)
        y[K.S_S2] = _inverse_floor(max(pac - 0.5 * dp, floor + 1.0), floor, width)
        y[K.S_SAC] = _inverse_floor(pac, floor, width)
        y[K.S_WM] = w
        y[K.S_WP] = w
        if not rigid:
            t_sh = -t0 - p[K.P_CM] * w  # shaft torque in the +theta sense (eq 5.5)
            fp = p[K.P_FP]
            twist = t_sh / p[K.P_KT_SHAFT] + (fp if t_sh > 0 else -fp if t_sh < 0 else 0.0)
            y[K.S_THM] = twist
        y[K.S_I] = t0 / p[K.P_KT]
        return y

    # -- Plant protocol --------------------------------------------------------------------
    def reset(self, scenario: Any = None) -> np.ndarray:
        """Initial state for a scenario: the equilibrium for its ``offset_torque_nm``
        (default -1 N m) with the piston at the drive's x(0), x_dot(0)."""
        offset = float(getattr(scenario, "offset_torque_nm", -1.0))
        amp = getattr(scenario, "amplitude_m", None)
        freq = getattr(scenario, "frequency_hz", None)
        if amp is not None and freq is not None and amp > 0 and freq > 0:
            self._model_point = (float(amp), float(freq), offset)
        x0 = xd0 = 0.0
        if scenario is not None and hasattr(scenario, "orders"):
            orders = np.asarray(scenario.orders, float)
            amps = np.asarray(scenario.amplitudes, float)
            phases = np.asarray(scenario.phases, float)
            omega = float(np.asarray(scenario.omega(0.0)))
            x0 = float(np.sum(amps * np.sin(phases)))
            xd0 = float(np.sum(amps * orders * omega * np.cos(phases)))
        y = self.equilibrium(offset, 0.0, xd0)
        # the chamber volumes are referred to x = 0; x(0) is zero for the fundamental
        y[K.S_X] = x0
        y[K.S_XD] = xd0
        return y

    def outputs(self, state: np.ndarray) -> np.ndarray:
        """Outputs (``output_names``) of a state without integrating, shape (N_OUT,).

        The command is taken as the one the state's current corresponds to
        (``T = K_t i``) and the piston motion from the state's ``x``, ``x_dot``.
        """
        y = self._validate_state(state)
        out = np.empty(K.N_OUT)
        dy = np.empty(K.N_STATE)
        K.rhs_core(y, dy, self._p, float(y[K.S_I] * self._p[K.P_KT]), float(y[K.S_X]),
                   float(y[K.S_XD]), out)
        return out

    def _validate_state(self, state: np.ndarray) -> np.ndarray:
        y = np.array(state, dtype=float)
        if y.shape != (K.N_STATE,):
            raise ValueError(f"state has shape {y.shape}, expected ({K.N_STATE},)")
        if not np.all(np.isfinite(y)):
            raise ValueError("state contains non-finite values")
        return y

    def _raise(self, status: int, t: float, y: np.ndarray) -> None:
        named = ", ".join(f"{n}={v:.6g}" for n, v in zip(STATE_NAMES[:K.N_ERR], y[:K.N_ERR]))
        raise PlantDivergedError(
            f"ResonantEHA diverged at t = {t:.9g} s ({_REASONS.get(status, 'failure')}); "
            f"state: {named}", t, y, _REASONS.get(status, "failure"))

    def advance(self, state: np.ndarray, t0: float, dt: float, command: np.ndarray,
                drive: Drive) -> tuple[np.ndarray, np.ndarray]:
        """Integrate one sample interval with the command held.

        Parameters
        ----------
        state : np.ndarray
            State at ``t0``, shape (N_STATE,).
        t0, dt : float
            Interval start and length [s].
        command : np.ndarray
            Torque command T [N m], shape (1,).
        drive : Drive
            Gearbox displacement over the interval.

        Returns
        -------
        (state, outputs) : tuple of np.ndarray
            State at ``t0 + dt`` and the outputs there, shape (N_OUT,).
        """
        y = np.array(state, dtype=float)
        if y.shape != (K.N_STATE,):
            raise ValueError(f"state has shape {y.shape}, expected ({K.N_STATE},)")
        cmd = np.asarray(command, dtype=float)
        if cmd.size != 1:
            raise ValueError(f"command has shape {np.shape(command)}, expected (1,) [N m]")
        if not dt > 0.0:
            raise ValueError(f"dt = {dt} s must be > 0")
        o = np.asarray(drive.orders, dtype=float)
        a = np.asarray(drive.amplitudes, dtype=float)
        f = np.asarray(drive.phases, dtype=float)
        if not (o.shape == a.shape == f.shape):
            raise ValueError("drive.orders, amplitudes and phases must have the same length")
        out = np.empty(K.N_OUT)
        status, t = K.advance_one_kernel(y, float(t0), float(dt), float(cmd.flat[0]),
                                         float(drive.phase0), float(drive.omega), o, a, f,
                                         self._p, self.rtol, self._scale, self._bound,
                                         self.max_steps, out)
        if status == 5:
            raise ValueError("state [STATE_NAMES], command [N m], t0 [s] and the drive phase "
                             "[rad] / rate [rad/s] must be finite")
        if status != 0:
            self._raise(status, t, y)
        return y, out

    def advance_many(self, state: np.ndarray, t0: float, dt: float, commands: np.ndarray,
                     phase0: np.ndarray, omega: np.ndarray, orders: np.ndarray,
                     amplitudes: np.ndarray, phases: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Run ``n`` samples open loop in one compiled call.

        Parameters
        ----------
        state : np.ndarray
            State at ``t0``, shape (N_STATE,).
        t0, dt : float
            Start time and sample interval [s].
        commands : np.ndarray
            Torque command per sample [N m], shape (n, 1) or (n,).
        phase0, omega : np.ndarray
            Fundamental phase at each sample start [rad] and rate over it [rad/s], (n,).
        orders, amplitudes, phases : np.ndarray
            Drive harmonics: orders [-], amplitudes [m], phases [rad].

        Returns
        -------
        (state, outputs) : tuple of np.ndarray
            Final state and outputs at the end of each sample, shape (n, N_OUT).

        Raises
        ------
        PlantDivergedError
            Non-finite or diverging state, naming time and state.
        """
        y = self._validate_state(state)
        t0 = check_value("t0", t0, "s", "finite")
        dt = check_value("dt", dt, "s")
        cmds = np.ascontiguousarray(np.asarray(commands, dtype=float).reshape(-1))
        n = cmds.shape[0]
        ph = np.ascontiguousarray(np.asarray(phase0, dtype=float).reshape(-1))
        om = np.ascontiguousarray(np.asarray(omega, dtype=float).reshape(-1))
        if ph.shape != (n,) or om.shape != (n,):
            raise ValueError(f"phase0 and omega must have shape ({n},), got {ph.shape}, "
                             f"{om.shape}")
        if not (np.all(np.isfinite(cmds)) and np.all(np.isfinite(ph)) and np.all(np.isfinite(om))):
            raise ValueError("commands [N m], phase0 [rad] and omega [rad/s] must be finite")
        o, a, f = (np.ascontiguousarray(np.asarray(v, dtype=float).reshape(-1))
                   for v in (orders, amplitudes, phases))
        if not (o.shape == a.shape == f.shape):
            raise ValueError("orders, amplitudes and phases must have the same length")
        outputs = np.empty((n, K.N_OUT))
        status, k, t, _ = K.advance_many_kernel(y, t0, dt, cmds, ph, om, o, a, f, self._p,
                                                self.rtol, self._scale, self._bound,
                                                self.max_steps, outputs)
        if status != 0:
            self._raise(status, t, y)
        return y, outputs

    # -- model knowledge for controllers ---------------------------------------------------
    def controller_info_data(self) -> dict[str, Any]:
        """Model knowledge for controllers.

        Keys: ``secondary_path`` (callable frequency [Hz] (m,) -> complex (m, 1, 1) F_net
        per N m of T, from :meth:`linearise` about the -1 N m equilibrium),
        ``motor_inertia`` [kg m^2] (motor side of the split shaft: the pump-shaft torque is
        ``T + motor_inertia * alpha_m + motor_viscous_friction * omega_m``),
        ``motor_viscous_friction`` [N m s/rad], ``pump_gear_inertia`` [kg m^2],
        ``combined_inertia`` [kg m^2], ``pump_displacement`` [m^3/rad], ``piston_area``
        [m^2], ``strut_stiffness`` [N/m], ``system_pressure`` [Pa abs],
        ``vapour_pressure`` [Pa abs], ``free_play_angle`` [rad], ``torque_constant``
        [N m/A], ``peak_torque`` [N m], ``continuous_torque`` [N m], ``torque_limit_nm`` /
        ``rms_torque_limit_nm`` (the motor's peak / continuous torque [N m]),
        ``baseline_stiffness_n_per_m`` (the strut) and ``baseline_damping_n_s_per_m``
        (eq 6.1's 40 kN s/m scaled by strut stiffness / 14.6 kN/mm) of eq 6.1's baseline,
        ``shaft_torque_model`` (:meth:`shaft_torque_model`, for the scenario of the last
        :meth:`reset`).
        """
        pr = self.params
        return {
            "secondary_path": self.secondary_path,
            "motor_inertia": float(self._p[K.P_IM]) if self.split_shaft else pr.motor.inertia,
            "motor_viscous_friction": pr.motor.viscous_friction,
            "pump_gear_inertia": pr.pump.gear_inertia,
            "combined_inertia": pr.motor.inertia,
            "pump_displacement": pr.pump.displacement,
            "piston_area": pr.cylinder.piston_area,
            "strut_stiffness": pr.strut_stiffness,
            "system_pressure": pr.hydraulics.system_pressure,
            "vapour_pressure": pr.hydraulics.vapour_pressure,
            "free_play_angle": float(self._p[K.P_FP]),
            "torque_constant": pr.motor.torque_constant,
            "peak_torque": pr.motor.peak_torque,
            "continuous_torque": pr.motor.continuous_torque,
            # limits and baseline strut of THIS device (issue 13): the motor's ratings and
            # eq 6.1's 40 kN s/m at 14.6 kN/mm scaled with the strut stiffness (same c / k)
            "torque_limit_nm": pr.motor.peak_torque,
            "rms_torque_limit_nm": pr.motor.continuous_torque,
            "baseline_stiffness_n_per_m": pr.strut_stiffness,
            "baseline_damping_n_s_per_m": 40e3 * pr.strut_stiffness / 14.6e6,
            "shaft_torque_model": self.shaft_torque_model,
        }

    def secondary_path(self, frequency_hz: np.ndarray) -> np.ndarray:
        """F_net per N m of T at ``frequency_hz`` [Hz], complex, shape (m, 1, 1)."""
        if self._secondary_cache is None:
            self._secondary_cache = self.linearise(-1.0)
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        if not np.all(np.isfinite(f)) or np.any(f < 0):
            raise ValueError("frequency_hz must be finite and >= 0 [Hz]")
        g = _freqresp(self._secondary_cache, f)
        return g[:, 0, 1].reshape(-1, 1, 1)

    def shaft_torque_model(self, frequency_hz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` with the pump-shaft torque phasor ``tau = A z + B T`` per frequency
        [Hz] (``z`` the F_net phasor [N], ``T`` the command phasor [N m]), for the
        scenario of the last :meth:`reset` (see :meth:`shaft_torque_model_for`)."""
        amplitude_m, f0, offset = self._model_point
        key = self._model_point
        if key not in self._shaft_cache:
            self._shaft_cache[key] = self.shaft_torque_model_for(offset, amplitude_m, f0)
        return self._shaft_cache[key](frequency_hz)

    def shaft_torque_model_for(self, offset_torque_nm: float = -1.0,
                               amplitude_m: float | None = None,
                               frequency_hz: float | None = None):
        """``f [Hz] -> (A, B)`` with pump-shaft torque phasor ``tau = A z + B T``, from
        :meth:`linearise` about the ``offset_torque_nm`` [N m] equilibrium (with the
        Coulomb frictions by their describing functions when ``amplitude_m`` [m] and
        ``frequency_hz`` [Hz] of the gearbox motion are given).

        Per frequency ``theta_m = G_tx X + G_tT T`` and ``z = G_Fx X + G_FT T``
        (``X`` the displacement phasor); eliminating ``X`` and using
        ``tau = T + I_m s^2 theta_m + c_m s theta_m`` (eq 5.5-5.6, motor side of the split
        shaft, in the sign of T) gives ``A = acc G_tx / G_Fx`` and
        ``B = 1 + acc (G_tT - G_tx G_FT / G_Fx)`` with ``acc = I_m s^2 + c_m s``.
        """
        if amplitude_m is None:
            sys = self.linearise(offset_torque_nm)
        else:
            sys = self.linearise(offset_torque_nm, amplitude_m=amplitude_m,
                                 frequency_hz=frequency_hz)
        a, b, c, d = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
        i_th = list(sys.state_labels).index("theta_m" if self.split_shaft else "omega_m")
        inertia = float(self._p[K.P_IM])  # rotor side of the coupling (both shaft models)
        visc = self.params.motor.viscous_friction
        n = a.shape[0]
        rigid = not self.split_shaft

        def model(frequency: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            f = np.atleast_1d(np.asarray(frequency, float))
            A = np.empty(f.shape, complex)
            B = np.empty(f.shape, complex)
            for j, fj in enumerate(f):
                s = 2j * math.pi * fj
                r = np.linalg.solve(s * np.eye(n) - a, b)  # states per (x_ddot, T)
                if rigid:  # the state is omega_m: theta_m = omega_m / s
                    r = r / s
                g_tx, g_tt = r[i_th, 0] * s**2, r[i_th, 1]
                g_fx = (c[0] @ r[:, 0] * (s if rigid else 1.0) + d[0, 0]) * s**2
                g_ft = c[0] @ r[:, 1] * (s if rigid else 1.0) + d[0, 1]
                acc = inertia * s**2 + visc * s
                A[j] = acc * g_tx / g_fx
                B[j] = 1.0 + acc * (g_tt - g_tx * g_ft / g_fx)
            return A, B

        return model

    # -- linearisation -------------------------------------------------------------------
    def _active_states(self) -> list[int]:
        idx = [K.S_WM, K.S_S1, K.S_S2] if not self.split_shaft else \
            [K.S_THM, K.S_WM, K.S_THP, K.S_WP, K.S_S1, K.S_S2]
        if self.motor_mode == "voltage":
            idx.append(K.S_I)
        if self.circuit == "refeeding" or self.leakage:
            idx.append(K.S_SAC)
        if self.circuit == "refeeding":
            idx += list(range(K.S_XV1, K.S_Q02 + 1))
        return idx

    def linearise(self, operating_point: float | np.ndarray = -1.0, x: float = 0.0,
                  x_dot: float = 0.0, amplitude_m: float | None = None,
                  frequency_hz: float | None = None):
        """Linear state-space model about an operating point, by central-difference
        Jacobians of the compiled right-hand side.

        Parameters
        ----------
        operating_point : float or np.ndarray
            A constant torque T [N m] (its :meth:`equilibrium`), or a full state vector.
        x, x_dot : float
            Piston position [m] and velocity [m/s] of the operating point.
        amplitude_m, frequency_hz : float, optional
            Gearbox displacement amplitude [m] and frequency [Hz] of the motion the model
            is for. When both are given, the Coulomb frictions are replaced by their
            describing functions for that motion instead of their crossover slopes at
            rest: the piston seal (eq 4.28) by ``4 F_Mx / (pi V)`` [N s/m] with
            ``V = 2 pi f X``, the pump (Section 5.2.4) by ``2 (F_pos + F_neg) / (pi W)``
            [N m s/rad] with ``W = (A/D) V`` (eq 4.1). At rest the slopes (500 kN s/m,
            0.4 N m s/rad) act as enormous dampers, which a sliding seal and a turning
            pump never are.

        Returns
        -------
        control.StateSpace
            Inputs ``("x_ddot", "T")`` [m/s^2, N m], output ``"F_net"`` [N]; the states
            are the active physical states plus ``x`` and ``x_dot``. ``F/X`` is
            ``F/X_ddot * s^2`` (see :meth:`frequency_response`).
        """
        import control as ct

        if np.ndim(operating_point) == 0:
            y0 = self.equilibrium(float(operating_point), x, x_dot)
            command = float(operating_point)
        else:
            y0 = self._validate_state(operating_point)
            command = float(y0[K.S_I] * self.params.motor.torque_constant)
        idx = self._active_states()
        nx = len(idx)
        out = np.empty(K.N_OUT)
        dy = np.empty(K.N_STATE)

        def f(y: np.ndarray, t_cmd: float, xv: float, xdv: float) -> tuple[np.ndarray, float]:
            K.rhs_core(y, dy, self._p, t_cmd, xv, xdv, out)
            return dy[idx].copy(), float(out[0])

        f0, _ = f(y0, command, x, x_dot)
        jac = np.zeros((nx, nx + 3))
        cjac = np.zeros(nx + 3)
        for col in range(nx + 3):
            if col < nx:
                j = idx[col]
                h = 1e-6 * (TYPICAL_MAGNITUDE[j] + abs(y0[j]))
            else:
                h = [1e-7, 1e-5, 1e-4][col - nx]  # x [m], x_dot [m/s], T [N m]
            args_p = [y0.copy(), command, x, x_dot]
            args_m = [y0.copy(), command, x, x_dot]
            if col < nx:
                args_p[0][j] += h
                args_m[0][j] -= h
            elif col == nx:
                args_p[2] += h
                args_m[2] -= h
            elif col == nx + 1:
                args_p[3] += h
                args_m[3] -= h
            else:
                args_p[1] += h
                args_m[1] -= h
            fp, cp = f(*args_p)
            fm, cm = f(*args_m)
            jac[:, col] = (fp - fm) / (2 * h)
            cjac[col] = (cp - cm) / (2 * h)
        if (amplitude_m is None) != (frequency_hz is None):
            raise ValueError("linearise: give both amplitude_m [m] and frequency_hz [Hz], "
                             "or neither")
        if amplitude_m is not None and self.coulomb_friction:
            self._describing_friction(jac, cjac, idx, y0, command, x, x_dot,
                                      check_value("amplitude_m", amplitude_m, "m"),
                                      check_value("frequency_hz", frequency_hz, "Hz"))
        a = np.zeros((nx + 2, nx + 2))
        a[:nx, :nx] = jac[:, :nx]
        a[:nx, nx] = jac[:, nx]
        a[:nx, nx + 1] = jac[:, nx + 1]
        a[nx, nx + 1] = 1.0
        b = np.zeros((nx + 2, 2))
        b[:nx, 1] = jac[:, nx + 2]
        b[nx + 1, 0] = 1.0
        c = np.zeros((1, nx + 2))
        c[0, :nx] = cjac[:nx]
        c[0, nx] = cjac[nx]
        c[0, nx + 1] = cjac[nx + 1]
        dmat = np.array([[0.0, cjac[nx + 2]]])
        names = [STATE_NAMES[j] for j in idx] + ["x", "x_dot"]
        return ct.ss(a, b, c, dmat, inputs=["x_ddot", "T"], outputs=["F_net"],
                     states=names, name="resonant_eha_linearised")

    def _describing_friction(self, jac: np.ndarray, cjac: np.ndarray, idx: list[int],
                             y0: np.ndarray, command: float, x: float, x_dot: float,
                             amplitude_m: float, frequency_hz: float) -> None:
        """Swap the Coulomb frictions' local slopes in the Jacobians for describing
        functions (see :meth:`linearise`), where the motion reverses each cycle (velocity
        amplitude above the operating point's mean velocity)."""
        pr = self.params
        v = 2.0 * math.pi * frequency_hz * amplitude_m  # piston velocity amplitude [m/s]
        cyl = pr.cylinder
        nx = len(idx)
        if v > abs(x_dot):
            # F_net = k x - A dP + F_Fc (eq 4.27, 4.30): dF/dx_dot carries +dF_Fc/dx_dot
            inside = abs(cyl.friction_crossover_gradient * x_dot) < cyl.friction_force
            slope = cyl.friction_crossover_gradient if inside else 0.0
            cjac[nx + 1] += 4.0 * cyl.friction_force / (math.pi * v) - slope
        pump = pr.pump
        w_amp = (cyl.piston_area / pump.displacement) * v  # eq 4.1, pump speed amplitude
        j = K.S_WP if self.split_shaft else K.S_WM
        inertia = pump.gear_inertia if self.split_shaft else pr.motor.inertia
        grad = pump.friction_crossover_gradient
        if j in idx and w_amp > abs(y0[j]):
            inside = -pump.coulomb_friction_neg < grad * y0[j] < pump.coulomb_friction_pos
            slope = grad if inside else 0.0
            c_eq = 2.0 * (pump.coulomb_friction_pos + pump.coulomb_friction_neg) / (math.pi * w_amp)
            r = idx.index(j)
            # d(omega_dot)/d(omega) carries -slope / I; replace it by -c_eq / I
            jac[r, r] += (slope - c_eq) / inertia

    def frequency_response(self, frequency_hz: np.ndarray, operating_point: float = -1.0
                           ) -> tuple[np.ndarray, np.ndarray]:
        """``(F/X [N/m], F/T [N/(N m)])`` of :meth:`linearise` at ``frequency_hz`` [Hz]."""
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        g = _freqresp(self.linearise(operating_point), f)
        s = 2j * np.pi * f
        return g[:, 0, 0] * s**2, g[:, 0, 1]


def _freqresp(sys, frequency_hz: np.ndarray) -> np.ndarray:
    """C (sI - A)^-1 B + D at each frequency, complex (m, n_out, n_in)."""
    a, b, c, d = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    n = a.shape[0]
    res = np.empty((len(frequency_hz), c.shape[0], b.shape[1]), dtype=complex)
    for k, fk in enumerate(frequency_hz):
        s = 2j * np.pi * fk
        res[k] = c @ np.linalg.solve(s * np.eye(n) - a, b) + d
    return res


# --------------------------------------------------------------------------------------
# Studies that settle the thesis's contradictions by simulation
# --------------------------------------------------------------------------------------
def passive_fundamental(plant: ResonantEHA, frequency_hz: float, amplitude_m: float = 0.18e-3,
                        offset_torque_nm: float = -1.0, duration_s: float = 1.5,
                        revolutions: int = 10, samples_per_cycle: int = 100
                        ) -> tuple[complex, float]:
    """Passive run at one frequency: fundamental phasor and AC RMS of F_net.

    A pure sinusoid ``x = amplitude_m sin(w t)`` with the constant torque
    ``offset_torque_nm``, integrated with ``advance_many`` at ``samples_per_cycle``
    output samples per cycle; the last ``revolutions`` whole cycles are analysed.

    Parameters
    ----------
    plant : ResonantEHA
        The plant.
    frequency_hz : float
        Input frequency [Hz].
    amplitude_m : float
        Displacement amplitude [m].
    offset_torque_nm : float
        Constant torque command [N m].
    duration_s : float
        Simulated time [s] (at least ``revolutions`` cycles).
    revolutions : int
        Whole cycles analysed at the end [-].
    samples_per_cycle : int
        Output samples per cycle [-].

    Returns
    -------
    (phasor, rms) : tuple
        Complex fundamental amplitude of F_net (sine convention, ``|phasor|`` [N]) and
        the RMS of F_net about its mean over the window [N].
    """
    f = check_value("frequency_hz", frequency_hz, "Hz")
    amp = check_value("amplitude_m", amplitude_m, "m", "nonnegative")
    dur = check_value("duration_s", duration_s, "s")
    n_cyc = int(round(dur * f))
    if n_cyc < revolutions:
        raise ValueError(f"duration_s = {dur} s holds {n_cyc} cycles < revolutions = {revolutions}")
    m = int(samples_per_cycle)
    dt = 1.0 / (f * m)
    n = n_cyc * m
    om = 2.0 * math.pi * f
    t = np.arange(n) * dt
    y = plant.equilibrium(offset_torque_nm, 0.0, amp * om)
    y[K.S_XD] = amp * om
    _, out = plant.advance_many(y, 0.0, dt, np.full(n, float(offset_torque_nm)), om * t,
                                np.full(n, om), np.array([1.0]), np.array([amp]),
                                np.array([0.0]))
    w = out[-revolutions * m:, 0]
    te = t[-revolutions * m:] + dt
    z = 2.0 / w.size * np.sum(w * np.exp(-1j * om * te))
    return complex(1j * z), float(np.std(w))


def _parabolic_minimum(freqs: np.ndarray, values: np.ndarray) -> float:
    i = int(np.argmin(values))
    if 0 < i < len(freqs) - 1:
        f0, f1, f2 = freqs[i - 1:i + 2]
        v0, v1, v2 = values[i - 1:i + 2]
        den = (f0 - f1) * (f0 - f2) * (f1 - f2)
        a = (f2 * (v1 - v0) + f1 * (v0 - v2) + f0 * (v2 - v1)) / den
        b = (f2 * f2 * (v0 - v1) + f1 * f1 * (v2 - v0) + f0 * f0 * (v1 - v2)) / den
        if a > 0:
            return float(-b / (2 * a))
    return float(freqs[i])


def piston_leakage_study(frequencies_hz: np.ndarray | None = None,
                         values: tuple[float, float] = (1.0e-13, 1.0e-11),
                         params: EHAParams | None = None, duration_s: float = 1.5
                         ) -> dict[str, Any]:
    """Settle Table 5.2's piston leakage (1.0e-11) against Table 4.2's (1e-13).

    Runs the passive proof-of-concept plant (0.18 mm, -1 N m) over ``frequencies_hz``
    for each leakage value and locates the minimum of the F_net fundamental per metre
    (parabolic interpolation on the grid). The thesis measured the minimum at 20 Hz
    (Section 6.1.1, 6.1.3).

    Parameters
    ----------
    frequencies_hz : np.ndarray | None
        Grid [Hz]; default 10-30 Hz in 1 Hz steps.
    values : tuple of float
        (chosen, rejected) piston leakage coefficients [m^3/(s Pa)].
    params : EHAParams | None
        Base parameters (default Table 5.2).
    duration_s : float
        Simulated time per point [s].

    Returns
    -------
    dict
        ``chosen_m3_per_s_pa``, ``rejected_m3_per_s_pa``, ``minimum_hz_chosen``,
        ``minimum_hz_rejected``, ``thesis_minimum_hz``, ``frequencies_hz``,
        ``fundamental_n_per_m_chosen``, ``fundamental_n_per_m_rejected``, ``reason``.
    """
    freqs = np.arange(10.0, 30.5, 1.0) if frequencies_hz is None else \
        np.asarray(frequencies_hz, dtype=float)
    base = EHAParams.table_5_2() if params is None else params
    result: dict[str, Any] = {"frequencies_hz": freqs.tolist(), "thesis_minimum_hz": 20.0}
    for label, kl in zip(("chosen", "rejected"), values):
        pr = replace(base, cylinder=replace(base.cylinder, piston_leakage=float(kl)))
        plant = ResonantEHA(pr)
        mags = np.array([abs(passive_fundamental(plant, f, duration_s=duration_s)[0]) / 0.18e-3
                         for f in freqs])
        result[f"{label}_m3_per_s_pa"] = float(kl)
        result[f"fundamental_n_per_m_{label}"] = mags.tolist()
        i = int(np.argmin(mags))
        interior = 0 < i < len(freqs) - 1
        result[f"minimum_hz_{label}"] = _parabolic_minimum(freqs, mags) if interior else None
    result["reason"] = (
        f"with {values[0]:.1e} m^3/(s Pa) the passive fundamental has its minimum at "
        f"{result['minimum_hz_chosen']} Hz (thesis: 20 Hz); with {values[1]:.1e} "
        + ("it has no interior minimum in the band (the piston leakage short-circuits the "
           "chambers, the absorber disappears)" if result["minimum_hz_rejected"] is None
           else f"the minimum is at {result['minimum_hz_rejected']:.2f} Hz"))
    return result


def free_play_study(half_widths_deg: tuple[float, ...] = (20.0, 40.0),
                    torque_nm: float = 1.0, blocked_volume: float = 1e-6,
                    params: EHAParams | None = None) -> dict[str, Any]:
    """Simulate the blocked-port torque-reversal test of Figure 5.15.

    The piston is held (no drive), each line is reduced to ``blocked_volume`` (ports
    blocked at the pump) and the torque steps from ``+torque_nm`` to ``-torque_nm``.
    The gross rotation at the reversal is the jump between straight-line fits of the
    rotor angle (leakage drift) before and after it, at the reversal instant.

    Parameters
    ----------
    half_widths_deg : tuple of float
        theta_Fp values of eq 5.5 to try [deg].
    torque_nm : float
        Square-wave amplitude [N m] (Figure 5.15: 0.25-1.5 N m).
    blocked_volume : float
        Fluid volume on each side with the ports blocked [m^3].
    params : EHAParams | None
        Base parameters (default Table 5.2).

    Returns
    -------
    dict
        ``gross_rotation_deg`` per half-width, ``thesis_gross_rotation_deg`` (40),
        ``chosen_half_width_deg`` (the one closest to 40 deg), ``reason``.
    """
    base = EHAParams.table_5_2() if params is None else params
    rot: dict[str, float] = {}
    fs = 10000.0
    dt = 1.0 / fs
    n1 = int(0.3 * fs)
    for hw in half_widths_deg:
        pr = replace(base, pump=replace(base.pump, free_play_angle=math.radians(hw)),
                     hydraulics=replace(base.hydraulics, chamber_volume=blocked_volume))
        plant = ResonantEHA(pr)
        y = plant.equilibrium(torque_nm)
        cmds = np.r_[np.full(n1, torque_nm), np.full(n1, -torque_nm)]
        zeros = np.zeros(2 * n1)
        _, out = plant.advance_many(y, 0.0, dt, cmds, zeros, zeros, np.array([1.0]),
                                    np.array([0.0]), np.array([0.0]))
        th = out[:, OUTPUT_NAMES.index("theta_m")]
        t = (np.arange(2 * n1) + 1) * dt
        tr = n1 * dt
        pre = slice(n1 // 3, n1)
        post = slice(n1 + n1 // 2, 2 * n1)
        a1 = np.polyfit(t[pre], th[pre], 1)
        a2 = np.polyfit(t[post], th[post], 1)
        rot[f"{hw:g}"] = float(abs(np.degrees(np.polyval(a2, tr) - np.polyval(a1, tr))))
    best = min(rot, key=lambda k: abs(rot[k] - 40.0))
    return {
        "half_widths_deg": [float(h) for h in half_widths_deg],
        "gross_rotation_deg": rot,
        "thesis_gross_rotation_deg": 40.0,
        "chosen_half_width_deg": float(best),
        "reason": (f"blocked-port reversal of +-{torque_nm} N m: gross rotation "
                   + ", ".join(f"{v:.1f} deg for theta_Fp = {k} deg" for k, v in rot.items())
                   + "; Figure 5.15 shows 40 deg, so Table 5.2's 40 deg is the total dead "
                   f"band and theta_Fp = {best} deg"),
    }


# --------------------------------------------------------------------------------------
# Batches of parameter-varied plants
# --------------------------------------------------------------------------------------
def simulate_batch(plants: list[ResonantEHA], scenario: Any, sample_rate_hz: float = 2000.0,
                   commands: np.ndarray | None = None, backend: str = "auto",
                   n_jobs: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Run N plants (different parameters, same options and drive) open loop.

    Parameters
    ----------
    plants : list of ResonantEHA
        The plants; they must share ``rtol`` and the state layout (any parameters,
        circuits and modes may differ).
    scenario : acsr.scenarios.Scenario
        Drive, duration and offset torque (constant speed or any schedule).
    sample_rate_hz : float
        Output / command-hold rate [Hz].
    commands : np.ndarray | None
        Torque per plant and sample [N m], shape (N, n); None = the scenario's offset.
    backend : {"auto", "lanes", "lanes_serial", "numba", "serial", "joblib"}
        ``lanes``: the SIMD kernel (:mod:`plants._eha_lanes`: 16 plants per vector
        lane block, one block per thread, the blocks' lanes sharing one pool of the
        plants in 250-sample segments, longest remaining work first; same results bit
        for bit) -- enclosed circuit, Dormand-Prince 5(4), no energy bookkeeping, plants
        sharing motor mode, shaft model and kink location;
        ``lanes_serial``: the same on one core; ``numba``: the scalar kernel, one compiled
        call with ``prange`` over the plants (all cores); ``serial``: the scalar kernel on
        one core; ``joblib``: ``n_jobs`` worker processes each running a serial compiled
        call on a share of the plants; ``auto`` (default): ``lanes`` where it applies and
        the batch fills at least three quarters of a lane block, else ``numba``.
    n_jobs : int
        Workers for ``joblib``.

    Returns
    -------
    (states, outputs) : tuple of np.ndarray
        Final states (N, N_STATE) and outputs (N, n, N_OUT) at the sample ends.

    Raises
    ------
    PlantDivergedError
        If any plant diverges (the first one, by index).
    """
    if not plants:
        raise ValueError("plants must be a non-empty list of ResonantEHA")
    backends = ("auto", "lanes", "lanes_serial", "numba", "serial", "joblib")
    if backend not in backends:
        raise ValueError(f"backend = {backend!r}: expected one of {backends}")
    fs = check_value("sample_rate_hz", sample_rate_hz, "Hz")
    n = int(round(scenario.duration_s * fs))
    if n < 1:
        raise ValueError(f"scenario.duration_s = {scenario.duration_s} s is shorter than one sample")
    dt = 1.0 / fs
    t = np.arange(n) * dt
    phase0 = np.ascontiguousarray(scenario.phase(t), dtype=float)
    omega = np.ascontiguousarray(scenario.interval_rates(t, dt), dtype=float)
    orders, amps, phases = (np.ascontiguousarray(np.asarray(v, dtype=float))
                            for v in (scenario.orders, scenario.amplitudes, scenario.phases))
    m = len(plants)
    if commands is None:
        cmds = np.full((m, n), float(getattr(scenario, "offset_torque_nm", -1.0)))
    else:
        cmds = np.ascontiguousarray(np.asarray(commands, dtype=float))
        if cmds.shape != (m, n):
            raise ValueError(f"commands has shape {cmds.shape}, expected ({m}, {n}) [N m]")
    rtol = plants[0].rtol
    for i, p in enumerate(plants):
        if p.rtol != rtol or p.max_steps != plants[0].max_steps:
            raise ValueError(
                f"plants[{i}] has rtol = {p.rtol} and max_steps = {p.max_steps}, plants[0] "
                f"{rtol} and {plants[0].max_steps}: a batch integrates all plants with one "
                f"tolerance and one step limit")
    y0 = np.ascontiguousarray(np.stack([p.reset(scenario) for p in plants]))
    params = np.ascontiguousarray(np.stack([p._p for p in plants]))
    scale = np.ascontiguousarray(np.stack([p._scale for p in plants]))
    bound = np.ascontiguousarray(np.stack([p._bound for p in plants]))
    max_steps = plants[0].max_steps
    outputs = np.empty((m, n, K.N_OUT))
    status = np.zeros((m, 2), dtype=np.int64)
    if backend in ("auto", "lanes", "lanes_serial"):
        taylor, low = LANES.drive_taylor_table(dt, phase0, omega, orders, amps, phases)
        why = LANES.lanes_supported(params, np.array([low]))
        if not why and backend == "auto" and 4 * m < 3 * LANES.NL:
            # measured (2 s, 2 cores): 10 plants 325 (lanes) vs 358 (numba) plant-s/s,
            # 12 plants 379 vs 346
            why = ("a batch filling less than three quarters of a lane block runs faster "
                   "on the scalar prange")
        if why and backend != "auto":
            raise ValueError(f"backend = {backend!r} cannot run this batch: {why}")
        if not why:
            args = (y0, 0.0, dt, cmds, taylor, params, rtol, scale, bound, max_steps,
                    outputs, status)
            if backend == "lanes_serial":
                LANES.lanes_batch_kernel_serial(*args)
            else:
                LANES.lanes_batch_kernel(*args, numba.get_num_threads())
        else:
            backend = "numba"
    if backend == "numba":
        K.batch_kernel(y0, 0.0, dt, cmds, phase0, omega, orders, amps, phases, params, rtol,
                       scale, bound, max_steps, outputs, status)
    elif backend == "serial":
        K.batch_kernel_serial(y0, 0.0, dt, cmds, phase0, omega, orders, amps, phases, params,
                              rtol, scale, bound, max_steps, outputs, status)
    elif backend == "joblib":
        from joblib import Parallel, delayed

        chunks = np.array_split(np.arange(m), max(1, int(n_jobs)))

        def work(ix: np.ndarray):
            yy = y0[ix].copy()
            oo = np.empty((ix.size, n, K.N_OUT))
            st = np.zeros((ix.size, 2), dtype=np.int64)
            K.batch_kernel_serial(yy, 0.0, dt, cmds[ix], phase0, omega, orders, amps, phases,
                                  params[ix], rtol, scale[ix], bound[ix], max_steps, oo, st)
            return ix, yy, oo, st

        for ix, yy, oo, st in Parallel(n_jobs=int(n_jobs))(delayed(work)(c) for c in chunks
                                                           if c.size):
            y0[ix], outputs[ix], status[ix] = yy, oo, st
    bad = np.flatnonzero(status[:, 0] != 0)
    if bad.size:
        i = int(bad[0])
        k = int(status[i, 1])
        plants[i]._raise(int(status[i, 0]), k * dt, y0[i])
    return y0, outputs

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

Where the rest lives: the parameter packing and the state/output names in
:mod:`plants._eha_layout`; the linearisation, describing-function friction, secondary
path and shaft-torque model in :mod:`plants._eha_linear` (inherited by
:class:`ResonantEHA`); batches of plants in :mod:`plants.batch`; the studies that settle
the thesis's contradictions in :mod:`plants.studies`.

Integrator: Dormand-Prince 5(4) with kink location (a step never straddles a free-play
edge of eq 5.5 or an end of the pump-friction crossover band: a trial step that crosses
one is redone to end on it) and error control at ``rtol = 1e-6`` (error scales:
:data:`plants._eha_layout.ERROR_SCALE`, tight on angles, loose on speeds, because F_net
follows the pressures, which integrate the pump speed). Contract (issue 3): the relative
F_net error against a DOP853 rtol 1e-10 ``solve_ivp`` reference on the same right-hand
side stays within 1e-4 -- on the pure 20 Hz sine checked by
``tests/test_eha_reference.py``, on the default scenario by ``experiments.benchmark``
(figures in docs/performance.md); the default rtol is the loosest that keeps both within
it, and kink location is what lets that rtol hold the bound. The step count is set by
the split shaft: the pump gears (I_p = 5e-6 kg m^2) on k_T = 314 N m/rad ring at
1.30 kHz (linearised eigenvalue -0.6 +- 8179j 1/s: Section 5.2.4 puts only Coulomb
friction on the pump), re-excited every cycle by the Coulomb-friction crossover and the
free-play contact. The ringing carries part of the F_net fluctuation, so it must be
resolved in phase and no stiff (implicit) method can step over it. An 8th-order pair
(``method="dop853"``, without kink location) takes fewer steps but more rhs evaluations
at equal accuracy.

Choices where the thesis is ambiguous (piston leakage, free play, viscous losses, vapour
pressure) are documented in the preset :meth:`acsr.params.EHAParams.table_5_2`, settled
by :func:`plants.studies.piston_leakage_study` and :func:`plants.studies.free_play_study`;
sign conventions in :mod:`plants._components`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr.metrics import scaled_baseline_damping
from acsr.params import EHAParams, check_value
from acsr.protocols import Drive
from plants import _eha_kernel as K
from plants._eha_layout import (
    DIVERGENCE_BOUND,
    ERROR_SCALE,
    OUTPUT_NAMES,
    OUTPUT_UNITS,
    STATE_NAMES,
    TYPICAL_MAGNITUDE,
    pack_parameters,
)
from plants._eha_linear import EHALinearModels

__all__ = [
    "ResonantEHA",
    "PlantDivergedError",
    "STATE_NAMES",
    "OUTPUT_NAMES",
    "TYPICAL_MAGNITUDE",
]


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


def _inverse_floor(pressure: float, floor: float, width: float) -> float:
    """Linear-fluid pressure s giving absolute ``pressure`` [Pa] through the smooth floor."""
    if width <= 0.0:
        return pressure
    z = (pressure - floor) / width
    if z > 40.0:
        return pressure
    z = max(z, 1e-12)
    return floor + width * math.log(math.expm1(z))


class ResonantEHA(EHALinearModels):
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
        Embedded Runge-Kutta pair: Dormand-Prince 5(4) (default) or 8(5,3). The kinks of
        free play and Coulomb friction, not smooth accuracy, set the step count, so the
        8th-order pair is not faster here (``experiments.benchmark``).
    locate_kinks : bool
        Dormand-Prince 5(4) only: end steps at the kinks of the right-hand side (free-play
        edges, ends of the pump-friction crossover band) instead of letting the error
        control straddle them. Same equations, a smaller F_net error at the same rtol
        (module docstring).
    energy : bool
        Integrate the energy accumulators (``energy_*`` states [J]: electrical input,
        copper, motor mechanical, viscous, pump friction, leakage, piston friction,
        gearbox work, compression, valve throttling) for power bookkeeping; off by
        default (they cost speed but not steps: the error norm ignores them).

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
    block_advance : bool
        True: :meth:`advance_many` takes ``first_index`` and then reproduces
        :meth:`advance` sample by sample bit for bit (``acsr.simulate``'s block-stepped
        closed loop uses it).
    """

    input_names = ("T",)
    output_names = OUTPUT_NAMES
    output_units = OUTPUT_UNITS
    sensor_names = ("F_net",)
    state_names = STATE_NAMES
    block_advance = True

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
        self._scale = ERROR_SCALE.copy()
        self._bound = DIVERGENCE_BOUND.copy()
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
        return pack_parameters(
            self.params, circuit=self.circuit, free_play=self.free_play,
            motor_mode=self.motor_mode, coulomb_friction=self.coulomb_friction,
            leakage=self.leakage, cavitation=self.cavitation, split_shaft=self.split_shaft,
            current_loop_bandwidth_hz=self.current_loop_bandwidth_hz,
            cavitation_width=self.cavitation_width, energy=self.energy, method=self.method,
            locate_kinks=self.locate_kinks)

    # -- what the compiled kernels take (plants.batch stacks these per plant) ------------
    @property
    def parameter_vector(self) -> np.ndarray:
        """Copy of the packed parameter vector (indices ``plants._eha_kernel.P_*``,
        built by :func:`plants._eha_layout.pack_parameters`)."""
        return self._p.copy()

    @property
    def error_scale(self) -> np.ndarray:
        """Copy of the integrator's error scales of the physical states, shape (N_ERR,)
        (:data:`plants._eha_layout.ERROR_SCALE`)."""
        return self._scale.copy()

    @property
    def divergence_bound(self) -> np.ndarray:
        """Copy of the divergence bounds of the physical states, shape (N_ERR,)
        (:data:`plants._eha_layout.DIVERGENCE_BOUND`)."""
        return self._bound.copy()

    def diverged_error(self, status: int, time: float, state: np.ndarray
                       ) -> PlantDivergedError:
        """The :class:`PlantDivergedError` for a kernel failure ``status`` (1 non-finite,
        2 bound exceeded, 3 step underflow, 4 too many steps) at ``time`` [s] in ``state``."""
        reason = _REASONS.get(int(status), "failure")
        named = ", ".join(f"{n}={v:.6g}" for n, v in zip(STATE_NAMES[:K.N_ERR],
                                                          state[:K.N_ERR]))
        return PlantDivergedError(
            f"ResonantEHA diverged at t = {time:.9g} s ({reason}); state: {named}",
            time, state, reason)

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
        t0 = check_value("offset_torque_nm", offset_torque_nm, "N m", "finite")
        # (kept per plant and operating point: a sweep run resets its plant three times --
        # passive batch, passive Result, closed loop -- and the root search is Python;
        # the plant's parameters are fixed at construction)
        memo = self.__dict__.setdefault("_equilibria", {})
        if memo.get("params") is not self.params:  # (params replaced: start again)
            memo.clear()
            memo["params"] = self.params
        try:
            hit = memo.get((t0, x, x_dot))
        except TypeError:  # (an unhashable x or x_dot: computed every time)
            hit = None
            memo = None
        if hit is None:
            hit = self._equilibrium(t0, x_dot)
            if memo is not None:
                if len(memo) > 16:
                    memo.clear()
                    memo["params"] = self.params
                memo[(t0, x, x_dot)] = hit
        return hit.copy()

    def _equilibrium(self, t0: float, x_dot: float) -> np.ndarray:
        """:meth:`equilibrium` computed (``t0``: the checked torque [N m])."""
        from scipy.optimize import brentq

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

    def to_nlsys(self, scenario: Any = None, name: str | None = None) -> Any:
        """This plant as a ``control.NonlinearIOSystem`` over its compiled right-hand side
        (inputs ``T`` [N m], and ``x`` [m], ``x_dot`` [m/s] unless ``scenario`` drives the
        piston; outputs ``OUTPUT_NAMES``); see :mod:`plants._eha_nlsys`."""
        from plants._eha_nlsys import to_nlsys

        return to_nlsys(self, scenario, name)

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
        raise self.diverged_error(status, t, y)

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
                     amplitudes: np.ndarray, phases: np.ndarray, first_index: int = 0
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
        first_index : int
            The block's first sample within a run that starts at ``t0`` [-]: sample ``k``
            starts at ``t0 + (first_index + k) dt``, the time :meth:`advance` is given
            for it in a per-sample loop over the run (``acsr.simulate``), so a run
            advanced block by block gives the per-sample run's bits (block-stepped
            closed loop). 0: a run of its own.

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
        if isinstance(first_index, (bool, np.bool_)) or not isinstance(
                first_index, (int, np.integer)) or first_index < 0:
            raise ValueError(f"first_index = {first_index!r} - integer sample index >= 0 [-]")
        if first_index:
            status, k, t, _ = K.advance_many_counted(y, t0, dt, cmds, ph, om, o, a, f, self._p,
                                                     self.rtol, self._scale, self._bound,
                                                     self.max_steps, outputs, None, False,
                                                     int(first_index))
        else:
            status, k, t, _ = K.advance_many_kernel(y, t0, dt, cmds, ph, om, o, a, f,
                                                    self._p, self.rtol, self._scale,
                                                    self._bound, self.max_steps, outputs)
        if status != 0:
            self._raise(status, t, y)
        return y, outputs

    def sample_kernel(self) -> tuple[Any, tuple]:
        """The compiled one-sample advance :meth:`advance` calls and its trailing
        arguments: ``(fn, (p, rtol, scale, bound, max_steps))`` with ``fn(y, t0, dt,
        command, phase0, omega, orders, amplitudes, phases, p, rtol, scale, bound,
        max_steps, out) -> (status, t)`` (``y`` advanced in place, ``out`` the outputs
        at the interval's end, status 0 = success), so that a compiled closed loop
        (``controllers.fxlms_block``) steps the plant as :meth:`advance` does, bit for
        bit; a failure is re-run through :meth:`advance` to raise its error."""
        return K.advance_one_kernel, (self._p, self.rtol, self._scale, self._bound,
                                      self.max_steps)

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
            "baseline_damping_n_s_per_m": scaled_baseline_damping(pr.strut_stiffness),
            "shaft_torque_model": self.shaft_torque_model,
        }

"""Frequency-domain higher-harmonic control (T-matrix update every N revolutions)."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from acsr.memo import Memo, array_key
from acsr.params import check_int, check_value
from controllers._harmonic import HarmonicControllerBase, _limits_exceeded
from controllers._mimo import (
    ActuatorFailureDetector,
    CommandResponseModel,
    ModelFailureDetector,
    clipped_phasors,
    has_motor_constants,
    motor_speed_rms_bound,
    power_rms_limits,
    uniform_scale,
)
from controllers.kalman import KalmanHarmonicEstimator
from controllers.tmatrix_id import TMatrixIdentifier

__all__ = ["HHC"]

_SATURATION = ("project", "scale", "clip")


#: HHC._gain's results by (T_k, alive, W, effort_weight) (a pure function of them)
_GAIN_MEMO = Memo(1024)


def _check_weights(who: str, sensor_weights: Any) -> np.ndarray | None:
    """Sensor weights: None, or a 1-D sequence of finite numbers >= 0 with at least one
    > 0 (all zero would make every update 0/0); booleans and strings refused."""
    if sensor_weights is None:
        return None
    if isinstance(sensor_weights, (str, bytes, bool)) or not hasattr(sensor_weights, "__len__"):
        raise ValueError(f"{who}.sensor_weights = {sensor_weights!r} [-]: a sequence of "
                         "weights, one per sensor")
    if any(isinstance(w, (bool, np.bool_)) or w is None for w in np.ravel(
            np.asarray(sensor_weights, dtype=object))):
        raise ValueError(f"{who}.sensor_weights = {sensor_weights!r} [-]: numbers only")
    try:
        w = np.asarray(sensor_weights, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{who}.sensor_weights = {sensor_weights!r} [-]: numbers only") from None
    if w.ndim != 1 or w.size == 0 or not np.all(np.isfinite(w)) or np.any(w < 0) \
            or not np.any(w > 0):
        raise ValueError(f"{who}.sensor_weights = {sensor_weights!r} [-]: a 1-D sequence, "
                         "finite, >= 0, at least one > 0")
    return w


def _harmonic_state(cm: CommandResponseModel, u: np.ndarray, orders: np.ndarray,
                    phase: float, dphase: float) -> np.ndarray:
    """Harmonic part of the state of the internal model ``cm`` in the periodic steady
    state of the held command ``sum_k Re{u_k e^{i o_k phi}}`` sampled at ``phi_j = phase
    + j dphase``, at the sample of ``phase`` (before its command is held):
    ``sum_k Re{X_k e^{i o_k phase}}`` with ``(e^{i o_k dphase} I - Phi) X_k = Gamma u_k``
    (so that ``x_{j+1} = Phi x_j + Gamma u_j`` holds)."""
    eye = np.eye(cm.Phi.shape[0])
    x = np.zeros(cm.Phi.shape[0])
    for k, o in enumerate(np.asarray(orders, float)):
        X = np.linalg.solve(np.exp(1j * o * dphase) * eye - cm.Phi, cm.Gamma @ u[k])
        x = x + (X * np.exp(1j * o * phase)).real
    return x


class HHC(HarmonicControllerBase):
    """Block-rate higher-harmonic control with a T-matrix and a Kalman estimate of ``z``.

    Every ``update_revolutions`` revolutions (after ``start_revolutions`` of passive
    running) the harmonic phasors ``z_k`` of the sensors -- the
    :class:`KalmanHarmonicEstimator`'s estimate averaged over the last whole revolution
    -- are read and the command phasors are moved by the relaxed,
    weighted Newton step (per harmonic ``k``)::

        u_k <- u_k - a (T_k^H W T_k + R_k)^-1 T_k^H W z_k

    which, with an exact ``T`` and ``R = 0``, removes the fraction ``a`` of the harmonic
    error per update. ``R_k = effort_weight * lambda_max(T_k^H W T_k) I`` damps the step
    (robustness to model error; it does not change the fixed point ``T^H W z = 0``).
    With a phase error ``D`` and gain ratio ``g`` (true/estimate) of a single-channel
    path the error is multiplied by ``1 - a g e^{iD}`` per update (quasi-static), so the
    iteration converges for ``|D| < arccos(a g / 2)``: 90 deg in the limit of small
    ``a``, 75.5 deg for the default ``a = 0.5`` (``stability_phase_limit_deg``).

    ``T`` comes from a :class:`SecondaryPath` (the plant's model re-evaluated at the
    current rotor speed, a fixed array, or identified online by RLS/Kalman with a probe;
    the probe is added to the command at each update and the identification is fed the
    command phasors actually held during the block).

    Parameters
    ----------
    relaxation : float
        Step fraction ``a`` [-], in (0, 2).
    update_revolutions : int
        Revolutions between updates [rev] (the plant transient and the estimator settle).
    effort_weight : float
        Relative damping ``R`` [-] (0: pure Newton step).
    sensor_weights : sequence of float or None
        Diagonal ``W`` per sensor [-] (the ACSR objective: a weighted sum of squared
        accelerations). None: ``plant_data["sensor_weights"]`` if the plant publishes
        them, else ones.
    estimator : KalmanHarmonicEstimator or None
        Estimator of the sensor phasors (default: one-revolution time constant).
    secondary_path : SecondaryPath, array, callable or None
        T-matrix source; None: the plant's model.
    offset, offset_margin_nm, start_revolutions, watchdog_patience, watchdog_ratio
        As for :class:`FxLMS` (default ``offset="shaft"``, for the reason given there).
        ``offset_margin_nm=None`` is 1/20 of the plant's peak torque (0.3 N m for the
        6 N m proof-of-concept motor), so that the default scales with the motor.
    saturation : {"project", "scale", "clip"}
        What happens when the command would exceed a limit. ``"project"`` (default):
        each actuator's harmonics are scaled down to its peak/RMS limit (anti-windup,
        :func:`controllers._harmonic.project_to_limits`). ``"scale"``: HHC "scaled to the
        limit" -- the unconstrained optimum ``u* = -G (z - T u)`` (``G`` the weighted
        least-squares gain) is scaled by one factor for all actuators and harmonics so
        that the most loaded one meets its limit, the command direction kept.
        ``"clip"``: the unconstrained optimum is commanded and the amplifier clips it in
        the time domain at the peak torque; the controller accounts for the harmonic
        content the clipped waveform actually has (:func:`_mimo.clipped_phasors`) when it
        estimates the disturbance. These two are the references of the saturation study
        (Padthe, Friedmann and Bernstein's comparison for individual blade control, where
        constrained optimisation beats both); :class:`QPAllocator` is the constrained one.
        With ``"scale"`` / ``"clip"`` the update is ``u <- u + a (u* - u)``, whose fixed
        point with an exact ``T`` is ``u*`` whatever the limit does.
    power_limit_w : float, "plant" or None
        Mean electrical power limit per actuator [W], enforced as an RMS torque bound
        (:func:`_mimo.power_limited_rms_torque`, with the motor's ``K_t`` and ``R``
        from ``plant_data`` and the motor-speed bound of :meth:`motor_speed_rms_bound`,
        re-evaluated at the rotor speed of every update).
        ``"plant"`` (default): ``plant_data["power_limit_w"]`` when the plant publishes
        it (and the motor constants), else no power limit; None: none.
    failure_detector : ActuatorFailureDetector, "auto" or None
        Detection of a lost actuator from the measurements (see
        :class:`_mimo.ActuatorFailureDetector`); a lost actuator's column is removed from
        the update (the others take over its share) and its command set to zero.
        ``"auto"`` (default): a default detector when there is more than one actuator.
    command_model : "auto", None or CommandResponseModel
        Internal model of the response to the controller's own commands
        (:class:`_mimo.CommandResponseModel`): the estimator then sees the measurement
        minus that response (the disturbance alone) and the update uses the steady-state
        error ``z = z_d + T u`` of the current command. ``"auto"`` (default): built from
        ``plant_data["linear_model"]`` (a callable returning a python-control StateSpace
        with the plant's input and sensor names) when the plant publishes it and there
        is more than one actuator; None: the measured phasors (quasi-static update, the
        plant must settle within ``update_revolutions``).
    t_identification : None, "rls" or TMatrixIdentifier
        Online refinement of the T-matrix from the controller's own command changes
        (:mod:`controllers.tmatrix_id`: recursive least squares on the per-update
        increments ``dz = T du``, starting from the model at the current rotor speed,
        with excitation, outlier, validation and conditioning safeguards that fall back
        to the model). ``"rls"``: a default :class:`TMatrixIdentifier`; None (default):
        the model alone. Used for the update (and the QP's constraints); the internal
        command model and the failure test keep the plant's linear model.
        :attr:`t_matrix_used` says which one the last update used.
    """

    name = "hhc"

    def __init__(self, relaxation: float = 0.5, update_revolutions: int = 2,
                 effort_weight: float = 0.0, sensor_weights: Sequence[float] | None = None,
                 estimator: KalmanHarmonicEstimator | None = None,
                 secondary_path: Any = None, offset: str = "shaft",
                 offset_margin_nm: float | None = None, start_revolutions: float = 2.0,
                 watchdog_patience: int = 4, watchdog_ratio: float = 2.0,
                 saturation: str = "project", power_limit_w: float | str | None = "plant",
                 failure_detector: ActuatorFailureDetector | str | None = "auto",
                 command_model: Any = "auto", t_identification: Any = None) -> None:
        if isinstance(t_identification, str) and t_identification == "rls":
            t_identification = TMatrixIdentifier()
        if not (t_identification is None or isinstance(t_identification, TMatrixIdentifier)):
            raise ValueError(f"{type(self).__name__}.t_identification = {t_identification!r}: "
                             "None, 'rls' or a TMatrixIdentifier")
        self.t_identification = t_identification
        if not (command_model is None or (isinstance(command_model, str)
                                          and command_model == "auto")
                or isinstance(command_model, CommandResponseModel)):
            raise ValueError(f"{type(self).__name__}.command_model = {command_model!r}: "
                             "'auto', None or a CommandResponseModel")
        self.command_model = command_model
        if saturation not in _SATURATION:
            raise ValueError(f"{type(self).__name__}.saturation = {saturation!r}: one of "
                             f"{_SATURATION}")
        self.saturation = saturation
        if not (power_limit_w is None or power_limit_w == "plant"):
            power_limit_w = check_value(f"{type(self).__name__}.power_limit_w", power_limit_w,
                                        "W")
        self.power_limit_w = power_limit_w
        if not (failure_detector is None or failure_detector == "auto"
                or isinstance(failure_detector, ActuatorFailureDetector)):
            raise ValueError(f"{type(self).__name__}.failure_detector = {failure_detector!r}: "
                             "an ActuatorFailureDetector, 'auto' or None")
        self.failure_detector = failure_detector
        self._offset_margin_given = offset_margin_nm
        if offset_margin_nm is None:
            offset_margin_nm = 0.3
        self.relaxation = check_value("HHC.relaxation", relaxation, "-")
        if self.relaxation >= 2.0:
            raise ValueError(f"HHC.relaxation = {relaxation} [-] must be < 2")
        self.update_revolutions = check_int(f"{type(self).__name__}.update_revolutions",
                                            update_revolutions, "rev", 1)
        self.effort_weight = check_value("HHC.effort_weight", effort_weight, "-", "nonnegative")
        self.sensor_weights = _check_weights(type(self).__name__, sensor_weights)
        self.estimator = estimator
        super().__init__(secondary_path, offset, offset_margin_nm, start_revolutions,
                         watchdog_patience, watchdog_ratio)

    # -------------------------------------------------------------- contract
    def reset(self, info: Any) -> None:
        """Bind to ``info``; limits that default to a fraction of the motor's peak torque
        are resolved here."""
        if self._offset_margin_given is None and info is not None \
                and hasattr(info, "torque_limit_nm"):
            self.offset_margin_nm = info.torque_limit_nm / 20.0
        self.alive = None  # health of the previous run must not shape this reset's offset
        super().reset(info)

    def _reset_algorithm(self) -> None:
        self._reset_mimo()
        self._reset_estimator()
        w = self.sensor_weights
        if w is None:  # the plant's default weights (e.g. accelerometers 1, strokes 0)
            pw = (self.info.plant_data or {}).get("sensor_weights")
            w = np.ones(self.n_s) if pw is None else np.asarray(pw, float)
        self.residual_weights = np.asarray(w, float)
        if w.shape != (self.n_s,):
            raise ValueError(f"{type(self).__name__}.sensor_weights has shape {w.shape}, "
                             f"expected (n_sensors,) = ({self.n_s},)")
        self.W = np.diag(w)
        self.u_ctrl = np.zeros_like(self.u)  # command without probe
        self.n_updates = 0
        self._revs_since = 0
        self.last_update_norm = 0.0
        self.z = np.zeros((len(self.orders), self.n_s), complex)
        self._xsum = np.zeros_like(self.estimator.kf.x)  # estimator states summed over the rev
        self._zcount = 0
        if self._filters_command():
            # the held command's harmonic part through an identical filter, so that the
            # detector compares command and sensor phasors with the same lag
            est = self.estimator
            self._u_est = KalmanHarmonicEstimator(
                est.harmonics, q_over_r=est.q_over_r, measurement_std=est.measurement_std,
                include_mean=est.include_mean, n_channels=self.n_a,
                initial_std=est.initial_std)
            self._u_est.reset(self.info)
            self._u_est.configure(self.fs, self.info.nominal_frequency_hz, self.n_a)
            self._yu = np.zeros(self.n_a)
            self._zero_off = np.zeros(self.n_a)
            self._usum = np.zeros_like(self._u_est.kf.x)

    def _filters_command(self) -> bool:
        """The held command's harmonic part runs through a copy of the estimator (the
        phasor failure test without an internal model; the T identification, whose
        regressor must carry the estimator's lag as the measured phasors do)."""
        return (self._detector is not None and self._cmodel is None) \
            or self.t_identification is not None

    def _observe(self, phase: float, y: np.ndarray) -> None:
        self._phase_now = phase
        cm = self._cmodel
        if cm is not None:  # the disturbance alone: y minus the response to our commands
            y = y - cm.output()
            if self._mdet is not None:
                self._mdet.sample(phase, y)
        x = self.estimator.step(y, phase)
        np.add(self._xsum, x, out=self._xsum)  # phasors are linear in the state: sum x
        self._zcount += 1
        if self._filters_command():
            from controllers._harmonic import _synthesise_into

            u = self._applied_phasors()
            _synthesise_into(self._yu, self._zero_off, u, phase, self.orders, math.inf)
            xu = self._u_est.step(self._yu, phase)
            np.add(self._usum, xu, out=self._usum)

    def _on_revolution(self, t: float, rotor_speed: float) -> None:
        self._speed_now = rotor_speed
        if self._mdet is not None:
            lost = self._mdet.test() if self.n_updates > 0 else None
            self._mdet.revolution(t)
            if lost is not None:
                self._actuator_lost(lost, float(self._mdet.failure_time_s[lost]))
        self._on_revolution_harmonic(t, rotor_speed)

    def _on_revolution_harmonic(self, t: float, rotor_speed: float) -> None:
        # the estimate averaged over the revolution just completed: harmonics the
        # estimator does not model (orders > 5 of the nonlinear plant) ripple its states
        # at whole multiples of the revolution rate, phase-locked to the tachometer, so a
        # once-per-revolution snapshot would carry a constant bias; the average has none
        # (evaluated only at the revolutions that update: the others do not read it)
        update = self.clock.completed >= self.start_revolutions
        if update:
            self._revs_since += 1
            update = not (self._revs_since < self.update_revolutions and self.n_updates > 0)
        z_rev = self.estimator.phasors(self._xsum / max(self._zcount, 1)) if update else None
        if self._filters_command():
            self._u_rev = self._u_est.phasors(self._usum / max(self._zcount, 1))
            self._usum[:] = 0.0
        self._xsum[:] = 0.0
        self._zcount = 0
        if not update:
            return
        self._revs_since = 0
        if self._cmodel is not None:  # steady-state error of the current command
            self.z_disturbance = z_rev
            z_rev = z_rev + np.einsum("ksa,ka->ks", self.model_matrix(rotor_speed),
                                      self._applied_phasors())
        self.z = z_rev
        self._z_snapshot = self.estimator.phasors()
        self._check_actuators(t, rotor_speed, self.z)
        self._update_limits(rotor_speed, self.z)
        self._update(t, rotor_speed, self.z)
        self.n_updates += 1

    def _path(self, rotor_speed: float, z: np.ndarray) -> np.ndarray | None:
        sp = self.secondary_path
        if sp.identify is not None:
            if self.n_updates > 0:
                # the phasors held during the last block, against the estimate at its end
                # (the revolution average lags more behind the block's step)
                sp.observe(self.u, self._z_snapshot)
            if not sp.ready:
                return None
        tid = self.t_identification
        if tid is None:
            return self.model_matrix(rotor_speed)
        # refined from the increments of the controller's own commands (the command held
        # during the block just ended, against its steady-state error z)
        M = self._alive_path(self.model_matrix(rotor_speed))
        # with the internal model z = z_d + M u: the model's part of an increment is
        # M du (du exact), the correction's part passes the estimator (lagged du);
        # without it the whole measured z carries the estimator's lag
        u_lag = self._u_rev
        u_mod = self._applied_phasors() if self._cmodel is not None else u_lag
        tid.observe(M, u_mod, u_lag, z, self.alive, self.offset)
        T = tid.matrix(M, self.alive)
        self.t_matrix_used = "identified" if tid.used.any() else "model"
        return T

    def _gain(self, T_k: np.ndarray) -> np.ndarray:
        """``(T_k^H W T_k + R_k)^-1 T_k^H W``, N m per sensor unit, shape (n_a, n_s)
        (rows of lost actuators zero: the working ones share the update)."""
        alive = getattr(self, "alive", None)
        # a function of T_k, W, the working actuators and effort_weight alone: results are
        # kept (process-wide: the runs of a sweep share the nominal path, and a
        # constant-speed run sees a few T_k, the measured rotor rate's roundings)
        key = array_key(T_k, alive, self.W, self.effort_weight)
        return _GAIN_MEMO.get(key, lambda: self._gain_solve(T_k, alive))

    def _gain_solve(self, T_k: np.ndarray, alive: np.ndarray | None) -> np.ndarray:
        if alive is not None and not alive.all():
            G = np.zeros((self.n_a, T_k.shape[0]), complex)
            Ta = T_k[:, alive]
            A = Ta.conj().T @ self.W @ Ta
            lam = float(np.linalg.eigvalsh(A).max())
            G[alive] = np.linalg.solve(A + self.effort_weight * lam * np.eye(Ta.shape[1]),
                                       Ta.conj().T @ self.W)
            return G
        A = T_k.conj().T @ self.W @ T_k
        lam = float(np.linalg.eigvalsh(A).max())
        return np.linalg.solve(A + self.effort_weight * lam * np.eye(self.n_a),
                               T_k.conj().T @ self.W)

    def _newton_step(self, T: np.ndarray, z: np.ndarray) -> np.ndarray:
        """``-(T^H W T + R)^-1 T^H W z`` per harmonic [N m], shape (m, n_a)."""
        return np.stack([-self._gain(T[k]) @ z[k] for k in range(T.shape[0])])

    def _update(self, t: float, rotor_speed: float, z: np.ndarray) -> None:
        T = self._path(rotor_speed, z)
        if T is not None:
            T = self._alive_path(T)
            if self.saturation == "project":
                step = self._newton_step(T, z)
            else:
                step = self._unconstrained_optimum(T, z) - self.u_ctrl
            du = self.relaxation * self.gain_scale * step
            self.u_ctrl = self.u_ctrl + du
            self.last_update_norm = float(np.linalg.norm(du))
        self._apply_probe_and_limits()

    def _apply_probe_and_limits(self) -> None:
        if not self.alive.all():
            self.u_ctrl[:, ~self.alive] = 0.0
        self.u = self.u_ctrl.copy()
        if self.saturation == "scale":
            self._update_offset()
            s = uniform_scale(self.offset, self.u, self._peak_limits, self._rms_limits,
                              self.orders)
            self.u *= s
            self._update_offset()
            self.limit_active = s < 1.0
            if self._shaft_c is not None and _limits_exceeded(
                    self.u, self.offset, self.info.torque_limit_nm,
                    self.info.rms_torque_limit_nm):
                self._limit_shaft()  # the shaft-rule mean may grow as the harmonics shrink
                self.limit_active = True
            self.scale_factor = s
            return  # the state u_ctrl keeps the unconstrained optimum (u* - u converges)
        if self.saturation == "clip":
            self._update_offset()
            self.limit_active = False
            return  # unconstrained; the amplifier clips (_command)
        self._limit()
        self.u_ctrl = self.u.copy()  # anti-windup: the controller state is the limited one
        if self.secondary_path.identify is not None:
            self.u = self.u + self.secondary_path.probe()
            self._limit()
        elif self.t_identification is not None and self.t_identification.probing:
            self.u = self.u + self.t_identification.probe()  # dither within the limits
            self._limit()

    def _shaft_sensor_phasors(self) -> np.ndarray | None:
        """The estimator's current sensor-0 phasors (for the shaft rule of the offset)."""
        return self.estimator.phasors()[:, 0]

    def _on_fallback(self) -> None:
        self.u_ctrl = np.zeros_like(self.u)
        if self.t_identification is not None:
            self.t_identification.forget_reference()

    # -------------------------------------------------------------- MIMO (4 EHAs)
    def _reset_mimo(self) -> None:
        """Actuator health, per-actuator limits, power bound (reset time)."""
        info = self.info
        det = self.failure_detector
        if det == "auto":
            det = ActuatorFailureDetector() if self.n_a > 1 else None
        self._detector = det
        if det is not None:
            det.reset(self.n_a)
        self.alive = np.ones(self.n_a, bool)
        self.failure_time_s = np.full(self.n_a, math.nan)  # estimated onset [s]
        self.failure_declared_s = np.full(self.n_a, math.nan)  # when it was declared [s]
        self.loss_model_used = False  # the plant's lost-actuator model in use
        self.scale_factor = 1.0
        self._peak_limits = np.full(self.n_a, info.torque_limit_nm)
        self._rms_limits = np.full(self.n_a, info.rms_torque_limit_nm)
        self._rms_limit_info = info.rms_torque_limit_nm
        pd = info.plant_data or {}
        plim = self.power_limit_w
        if plim == "plant":
            plim = pd.get("power_limit_w")
        have_motor = has_motor_constants(pd)
        self._power_limit = float(plim) if (plim is not None and have_motor) else None
        if self.power_limit_w not in (None, "plant") and not have_motor:
            raise ValueError(f"{type(self).__name__}.power_limit_w = {self.power_limit_w} W "
                             "needs plant_data keys winding_resistance [ohm] and "
                             "torque_constant [N m/A]")
        self.power_rms_limit_nm = math.inf
        self._cmodel = None
        cm = self.command_model
        if cm == "auto" and self.n_a > 1 and callable(pd.get("linear_model")) \
                and "input_names" in pd and "sensor_names" in pd:
            cm = CommandResponseModel(pd["linear_model"](), pd["input_names"],
                                      pd["sensor_names"], self.fs)
        if isinstance(cm, CommandResponseModel):
            cm.reset()
            self._cmodel = cm
        self._mdet = None
        if self._cmodel is not None and self.failure_detector == "auto" and self.n_a > 1:
            # with the internal model the loss is tested in the time domain (the
            # transient of the lost mean torque included); the phasor test is not used
            w = self.sensor_weights
            if w is None:
                pw = pd.get("sensor_weights")
                w = np.ones(self.n_s) if pw is None else np.asarray(pw, float)
            self._mdet = ModelFailureDetector(self._cmodel, w, self.orders)
            # the phasor test stays on beside it: the time-domain test is exact for a
            # plant that matches the model, the phasor one tolerates the broadband
            # residual of a nonlinear plant (free play, friction) the model lacks
        self._last_cmd = np.full(self.n_a, info.offset_torque_nm)
        names = list(pd.get("sensor_names", ()))
        want = [f"omega_m_{a + 1}" for a in range(self.n_a)]
        self._speed_idx = (np.array([names.index(n) for n in want])
                           if all(n in names for n in want) else None)
        self.t_matrix_used = "model"
        if self.t_identification is not None:
            w = self.sensor_weights
            if w is None:
                pw = pd.get("sensor_weights")
                w = np.ones(self.n_s) if pw is None else np.asarray(pw, float)
            self.t_identification.reset(len(self.orders), self.n_s, self.n_a, w,
                                        info.torque_limit_nm, info.seed)

    def motor_speed_rms_bound(self, rotor_speed: float | None,
                              z: np.ndarray | None = None) -> np.ndarray:
        """Upper bound on each motor's RMS speed [rad/s], shape (n_a,), for the power
        bound. When the measurement carries the motor speeds (sensors named
        ``omega_m_1 .. omega_m_<n_a>`` in ``plant_data["sensor_names"]``, as a BLDC's
        commutation sensor gives them) and ``z`` is given: their measured RMS over the
        controlled orders, ``sqrt(sum_k |z_k|^2 / 2)``, times 1.25 (room for the change
        this update makes; the change per update is bounded). Otherwise the a-priori
        bound of :func:`_mimo.motor_speed_rms_bound` at ``rotor_speed`` [rad/s] (None:
        nominal)."""
        if z is not None and self._speed_idx is not None:
            meas = np.sqrt(0.5 * (np.abs(z[:, self._speed_idx]) ** 2).sum(axis=0))
            return 1.25 * meas
        w = abs(rotor_speed) if rotor_speed else 2 * math.pi * self.info.nominal_frequency_hz
        return motor_speed_rms_bound(self.info.plant_data, self.orders, w, self.n_a)

    def _update_limits(self, rotor_speed: float, z: np.ndarray) -> None:
        """Per-actuator peak and RMS limits for this update: the motor's, the RMS one
        lowered to the power bound; zero for a lost actuator."""
        info = self.info
        if self._power_limit is None and self.alive.all():
            # np.where's values with every actuator working (the same numbers, fewer calls)
            self._peak_limits = np.full(self.n_a, float(info.torque_limit_nm))
            self._rms_limits = np.full(self.n_a, float(info.rms_torque_limit_nm))
            return  # (the tightest working RMS limit is the scalar one: nothing to replace)
        rms = np.full(self.n_a, info.rms_torque_limit_nm)
        if self._power_limit is not None:
            tp = power_rms_limits(info.plant_data, self._power_limit,
                                  self.motor_speed_rms_bound(rotor_speed, z))
            self.power_rms_limit_nm = float(tp.min())
            rms = np.minimum(rms, tp)
        self._peak_limits = np.where(self.alive, info.torque_limit_nm, 0.0)
        self._rms_limits = np.where(self.alive, rms, 0.0)
        r = float(rms[self.alive].min()) if self.alive.any() else info.rms_torque_limit_nm
        if r != self.info.rms_torque_limit_nm and r > 0:
            # the base-class projection reads the scalar limit: the tightest working one
            from dataclasses import replace
            self.info = replace(self.info, rms_torque_limit_nm=min(r, self._rms_limit_info))

    def _check_actuators(self, t: float, rotor_speed: float, z: np.ndarray) -> None:
        """Feed the failure detector the phasors of the block just ended and the command
        held during it; on a loss, zero that actuator and record the time."""
        det = self._detector
        if det is None or self.n_updates == 0:
            return
        T = self.model_matrix(rotor_speed)
        tid = self.t_identification
        if tid is not None:  # the refined matrix where it passed its safeguards
            T = tid.matrix(T, self.alive)
        w = np.diag(self.W)
        u = self._applied_phasors() if self._cmodel is not None else self._u_rev
        lost = det.observe(t, z, u, T, w)
        if lost is not None:
            self._actuator_lost(lost, float(det.failure_time_s[lost]))

    def _actuator_lost(self, a: int, t_fail: float) -> None:
        """Drop actuator ``a`` (lost since ``t_fail`` [s]): zero command, column removed."""
        self.alive[a] = False
        self.failure_time_s[a] = t_fail
        self.failure_declared_s[a] = self.t
        self.u_ctrl[:, a] = 0.0
        self.u[:, a] = 0.0
        self.offset[a] = 0.0
        if self.t_identification is not None:  # the step across the loss is not T du
            self.t_identification.forget_reference()
        self._use_loss_model()
        self._on_actuator_lost(a)

    def _use_loss_model(self) -> None:
        """After a loss: the plant's model of the airframe without the lost actuators
        (``plant_data["lost_actuator_model"]``, a callable of the lost indices returning
        ``secondary_path`` and ``linear_model`` as the plant data's, e.g. the unpowered
        EHA's rotor decoupled in its free play, :meth:`plants.GearboxAirframe.
        with_lost_actuators`) for the T-matrix and the internal command model from now
        on. The new internal model (the same states: the lost strut's rotor decoupled,
        not removed) takes the old one's state with the harmonic steady state of the held
        command exchanged for its own (:func:`_harmonic_state`), the time-domain failure
        test restarts on it, and the next update comes two revolutions later than it
        would (the estimator settles on the new model's residual). Without the key (or
        an empty answer): nothing changes."""
        fn = (self.info.plant_data or {}).get("lost_actuator_model")
        if not callable(fn):
            return
        data = fn(tuple(int(i) for i in np.flatnonzero(~self.alive)))
        if self.secondary_path.use_model(data.get("secondary_path")):
            self.loss_model_used = True
        lm = data.get("linear_model")
        if self._cmodel is None or not callable(lm):
            return
        pd = self.info.plant_data
        cm = CommandResponseModel(lm(), pd["input_names"], pd["sensor_names"], self.fs)
        phase = float(getattr(self, "_phase_now", 0.0))
        w = 2 * math.pi * self.info.nominal_frequency_hz
        speed = float(getattr(self, "_speed_now", w)) or w
        # the same states as the old model's (the lost strut's rotor decoupled, not
        # removed): the old state with its harmonic steady state for the held command
        # replaced by the new model's (the mean torques' slow part is kept)
        old = self._cmodel
        dph = speed / self.fs
        cm.x = (old.x - _harmonic_state(old, self.u, self.orders, phase, dph)
                + _harmonic_state(cm, self.u, self.orders, phase, dph))
        cm.u_prev = old.u_prev.copy()
        self._cmodel = cm
        if self._mdet is not None:
            old = self._mdet
            self._mdet = ModelFailureDetector(cm, self.residual_weights, self.orders,
                                              old.n_win, old.explained_min, old.significance)
            self._mdet.alive[:] = old.alive
            self._mdet.failure_time_s[:] = old.failure_time_s
        self._revs_since = -2  # two more revolutions: the estimator settles on the residual
        self.loss_model_used = True

    def _on_actuator_lost(self, a: int) -> None:
        """Hook: a subclass drops its state of actuator ``a``."""

    def _update_offset(self) -> None:
        super()._update_offset()
        alive = getattr(self, "alive", None)
        if alive is not None and not alive.all():
            self.offset[~alive] = 0.0  # an unpowered motor gets no command

    def _command(self, phase: float) -> np.ndarray:
        cmd = super()._command(phase)
        if self._cmodel is not None:
            self._cmodel.hold(cmd)
            if self._mdet is not None:
                self._mdet.hold(cmd)
        return cmd

    def _alive_path(self, T: np.ndarray) -> np.ndarray:
        """``T`` with the columns of lost actuators zeroed."""
        if self.alive.all():
            return T
        T = T.copy()
        T[:, :, ~self.alive] = 0.0
        return T

    def _applied_phasors(self) -> np.ndarray:
        """Harmonic content of the command held during the block [N m], (m, n_a)."""
        if self.saturation == "clip":
            return clipped_phasors(self.offset, self.u, self.orders, self.info.torque_limit_nm)
        return self.u

    def _unconstrained_optimum(self, T: np.ndarray, z: np.ndarray) -> np.ndarray:
        """``u* = -G (z - T u_eff)`` per harmonic [N m], (m, n_a): the weighted
        least-squares command for the disturbance ``d = z - T u_eff`` estimated from the
        command actually applied (``u_eff``: the scaled command, or the harmonic content
        of the clipped waveform)."""
        d = z - np.einsum("ksa,ka->ks", T, self._applied_phasors())
        return np.stack([-self._gain(T[k]) @ d[k] for k in range(T.shape[0])])

    # -------------------------------------------------------------- analysis
    @property
    def stability_phase_limit_deg(self) -> float:
        """Largest single-channel phase error [deg] for which the quasi-static update
        converges with an exact gain: ``arccos(a / 2)``."""
        return math.degrees(math.acos(min(1.0, self.relaxation / 2.0)))

    def convergence_factor(self, T_true: np.ndarray, rotor_speed: float | None = None
                           ) -> np.ndarray:
        """Spectral radius per harmonic of the quasi-static error map
        ``I - a T (T_hat^H W T_hat + R)^-1 T_hat^H W`` [-], shape (m,); < 1 converges.

        Parameters
        ----------
        T_true : np.ndarray
            True (sampled) secondary path, shape (m, n_s, n_a).
        rotor_speed : float or None
            Blade-passing rate [rad/s] for the estimate (None: nominal).
        """
        T_hat = self.model_matrix(rotor_speed)
        T = np.asarray(T_true, complex).reshape(T_hat.shape)
        out = np.empty(T.shape[0])
        for k in range(T.shape[0]):
            M = np.eye(self.n_s) - self.relaxation * T[k] @ self._gain(T_hat[k])
            out[k] = float(np.abs(np.linalg.eigvals(M)).max())
        return out

    def diagnostics(self) -> dict[str, Any]:
        """Command phasors, estimated error phasors, update count and size, stability
        limit, fallback flags (scalars)."""
        out = self._base_diagnostics()
        for j, k in enumerate(self.orders.astype(int)):
            for s in range(self.n_s):
                out[f"z_abs_h{k}_s{s}"] = float(abs(self.z[j, s]))
        out["n_updates"] = self.n_updates
        out["last_update_norm_nm"] = self.last_update_norm
        if self.n_a > 1 or self._detector is not None:
            for a in range(self.n_a):
                out[f"actuator_alive_a{a}"] = bool(self.alive[a])
                out[f"actuator_failure_time_s_a{a}"] = float(self.failure_time_s[a])
                out[f"actuator_failure_declared_s_a{a}"] = float(self.failure_declared_s[a])
            out["n_actuators_lost"] = int((~self.alive).sum())
        if self._power_limit is not None:
            out["power_rms_limit_nm"] = self.power_rms_limit_nm
        if self.saturation == "scale":
            out["scale_factor"] = self.scale_factor
        if self.t_identification is not None:
            out["t_matrix_identified"] = self.t_matrix_used == "identified"
            out.update(self.t_identification.diagnostics())
        out["relaxation"] = self.relaxation
        out["stability_phase_limit_deg"] = self.stability_phase_limit_deg
        return out

    def describe(self) -> dict[str, Any]:
        """Settings for result metadata."""
        sp = self.secondary_path
        out = {"relaxation": self.relaxation, "update_revolutions": self.update_revolutions,
               "saturation": self.saturation,
               "power_limit_w": (getattr(self, "_power_limit", None)
                                 if self.power_limit_w == "plant" else self.power_limit_w),
               "effort_weight": self.effort_weight, "offset": self.offset_mode,
               "start_revolutions": self.start_revolutions,
               "secondary_path_identify": sp.identify or "none",
               "secondary_path_gain_factor": sp.gain_factor,
               "secondary_path_phase_offset_deg": sp.phase_offset_deg}
        if self.t_identification is not None:
            out["t_identification"] = "rls"
        return out

    # -------------------------------------------------------------- control objects
    def adaptation_loop(self, harmonic: int = 1, plant: Any = None,
                        frequency_hz: float | None = None, true_plant: Any = None):
        """The update loop at ``harmonic`` as python-control systems with its convergence
        factor and margins (:class:`controllers.adaptation_loop.AdaptationLoop`; the
        derivation is in :mod:`controllers.adaptation_loop`). ``plant`` supplies the
        model (as :func:`acsr.simulate` would at ``frequency_hz`` [Hz]; None: this
        controller's own reset info); ``true_plant`` the true path (default: the model)."""
        from controllers.adaptation_loop import hhc_loop

        return hhc_loop(self, harmonic, plant, frequency_hz, true_plant)

    def loop_system(self, harmonic: int = 1, plant: Any = None,
                    frequency_hz: float | None = None, true_plant: Any = None):
        """``adaptation_loop(...).open_loop``: the loop broken at the command, a discrete
        ``control.TransferFunction`` sampled per update (``dt = update_revolutions / f``
        [s]) in python-control's negative-feedback convention: ``ct.feedback(L, 1)`` has
        ``adaptation_loop(...).closed_loop``'s poles (exact model), ``ct.stability_margins``
        its phase margin, and its gain margin except at a phase crossover exactly at the
        Nyquist frequency, which python-control leaves out (the default loop's, gain
        margin ``-1 / L(-1)``; ``AdaptationLoop.gain_margin`` includes it)."""
        return self.adaptation_loop(harmonic, plant, frequency_hz, true_plant).open_loop

    # -------------------------------------------------------------- block stepping
    def block_stepper(self) -> Any:
        """A :class:`controllers.blockstep.HarmonicBlockStepper` for this controller (the
        compiled per-block path of ``step`` between revolution updates, used by
        ``acsr.simulate``'s block-stepped loop), or None when this configuration is
        stepped per sample only. Call after ``reset(info)``."""
        from controllers.blockstep import HarmonicBlockStepper

        s = HarmonicBlockStepper(self)
        return s if s.supported() else None

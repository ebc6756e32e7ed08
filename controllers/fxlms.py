"""Filtered-x LMS on sine/cosine references of each harmonic of the rotor phase."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from acsr.memo import Memo, array_key
from acsr.params import check_int, check_value
from controllers._harmonic import HarmonicControllerBase, _synthesise_into
from controllers.kalman import KalmanHarmonicEstimator

__all__ = ["FxLMS"]


@njit(cache=True, error_model="numpy")
def _kalman_gradient_step(u: np.ndarray, x: np.ndarray, TH: np.ndarray, mu: np.ndarray,
                          leak: float, i0: int, n: int) -> None:
    """In place: ``u_k <- leak u_k - mu_k T_hat_k^H z_k / 2`` with the sensor phasors
    ``z_k[s] = a - i b`` read from the estimator state ``x`` (``n`` states per sensor,
    the cosine/sine pair of order ``k`` at ``s n + i0 + 2 k``)."""
    m, na = u.shape
    ns = TH.shape[2]
    for k in range(m):
        for a in range(na):
            g = 0j
            for s in range(ns):
                j = s * n + i0 + 2 * k
                g += TH[k, a, s] * complex(x[j], -x[j + 1])
            u[k, a] = u[k, a] * leak - mu[k] * (0.5 * g)  # <conj(x) T^H e> = T^H z / 2


def _weighted_path(T: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``T_hat^H W`` (m, n_a, n_s), the weighted gradient's matrix, and per harmonic
    ``lambda_max(T_hat_k^H W T_hat_k)`` (sensor units^2 per N m^2), of a path estimate
    ``T`` (m, n_s, n_a) and sensor weights ``w`` (n_s,)."""
    TH = np.ascontiguousarray(np.conj(np.transpose(T, (0, 2, 1))) * w[None, None, :])
    lam = np.array([np.linalg.eigvalsh(Tk.conj().T @ (w[:, None] * Tk)).max() for Tk in T])
    return TH, lam


#: :func:`_weighted_path` per (path estimate, weights): a loop that tracks the rotor speed
#: asks once per revolution, and a constant-speed run sees a few values (the measured
#: rate's roundings), the same in every run of a sweep on one nominal model
_PATH_MEMO = Memo(256)


class FxLMS(HarmonicControllerBase):
    """Narrow-band filtered-x LMS, one complex weight per harmonic and actuator.

    Command ``u(t) = offset + sum_k Re{W_k e^{i k phi}}`` (``W_k`` = ``self.u[k]`` [N m]).
    The reference ``e^{i k phi}`` comes from the rotor phase; filtered by the secondary
    path estimate it is ``T_hat_k e^{i k phi}``, and the instantaneous gradient of
    ``|e|^2 / 2`` with respect to ``W_k`` gives the update (per sample)::

        W_k <- (1 - nu / N) W_k - mu_k conj(e^{i k phi}) T_hat_k^H e(t)

    ``e`` is the measurement minus the mean of the last whole revolution (``error="raw"``, the
    classical form). With ``error="kalman"`` (default) the instantaneous product is
    replaced by its harmonic-by-harmonic content: ``conj(e^{i k phi}) e(t)`` by the
    :class:`KalmanHarmonicEstimator`'s phasor ``z_k / 2`` (its exact average over a
    revolution). The classical form lets the error at order ``j`` ripple the weight of
    order ``k`` at ``(j - k)`` per revolution, which re-enters as command at order ``j``;
    on the proof-of-concept plant, whose hydraulic resonance sits near the 2nd harmonic
    (|T_2| ~ 6 |T_1|), that cross-coupling makes ``step_size = 0.25`` unstable with
    ``error="raw"`` (stable at 0.1, but slower; docs/performance.md). Averaged over a revolution
    (quasi-static plant) the weights follow ``dW_k/dn = -(mu_k / 2) T_hat_k^H (d_k + T_k
    W_k)``: they converge when every eigenvalue of ``T_hat_k^H T_k`` has a positive real
    part -- for one channel ``Re{conj(T_hat) T} > 0``, a phase error below 90 deg
    (:meth:`convergence_condition`). The step is normalised,
    ``mu_k = 2 alpha / (N lambda_max(T_hat_k^H T_hat_k))`` with ``N`` samples per
    revolution, so that with an exact path the error decays as ``exp(-alpha n)`` after
    ``n`` revolutions. Torque limits are enforced by projecting the weights (peak and RMS,
    see ``_harmonic.project_to_limits``), which is the anti-windup: nothing accumulates
    behind a clip.

    Online identification (``SecondaryPath(identify="rls" | "kalman")``, no model needed):
    from ``start_revolutions`` on, a random probe of ``SecondaryPath.probe_nm`` [N m] per
    harmonic, re-drawn every revolution, is added to the weights, and once per revolution
    :meth:`SecondaryPath.observe` gets a pair (command phasors, sensor phasors). The sensor
    phasors are the estimator's, averaged over the revolution; the command phasors are
    the held command's harmonic part passed through an identical Kalman filter, so both
    carry the same lag (the filter's gains do not depend on the data) and ``z = d + T u``
    holds between them while the weights move. The adaptation starts after
    ``identify_revolutions`` updates, with the identified ``T`` filtering the references
    and normalising the step, both refreshed every revolution. Right after
    ``SecondaryPath.ready`` the estimate can still be far off at a harmonic -- the probes
    of all harmonics jump together, and the filters' cross-harmonic transients do not
    commute with ``T`` -- hence the wait for ``identify_revolutions`` updates (accuracy
    per update count on the tests' quasi-static plant: docs/performance.md). The probe
    stays on and sets the floor of the residual (``sum_k |T_k probe|^2``).

    Parameters
    ----------
    step_size : float
        Normalised step ``alpha`` [1/rev] (fraction of the error removed per revolution,
        continuous-time rate). Default 0.25: 30 dB in about 14 revolutions.
    leakage : float
        Leakage ``nu`` [1/rev]. It bounds the weights and sets the residual floor: at the
        fixed point ``nu W_k = -alpha T_hat_k^H e_k / lambda_max``, so each harmonic
        settles at about ``nu / alpha`` of its passive value (``20 log10(alpha / nu)`` dB
        below passive; tested). Default 2e-3: a -42 dB floor, 12 dB deeper than the
        issue's 30 dB. The choice is a trade-off (``experiments.compare_controllers``, key
        ``fxlms_leakage_tradeoff``): a smaller leakage gives a deeper floor, but the
        decay below some 30 dB is slow (two-rate, on the LTI ``SingleDOF`` plant as well,
        so it belongs to the adaptation loop, not to a nonlinearity) and the fundamental
        settles within 1 dB of its final value about twice as late. A floor more than
        40 dB below the disturbance lies under the noise of a real load cell, so the
        deeper setting buys little in practice.
    error : {"kalman", "raw"}
        Gradient from the estimator's harmonic phasors, or the raw sample (see above).
    estimator : KalmanHarmonicEstimator or None
        Estimator for ``error="kalman"`` (default: one-revolution time constant).
    secondary_path : SecondaryPath, array, callable or None
        Secondary-path estimate; None: the plant's model (``ControllerInfo.secondary_path``).
    offset : {"shaft", "managed", "fixed"}
        Mean torque, chosen so that the pump shaft stays loaded (the gear pump's free
        play, thesis ch. 5). ``"shaft"`` (default): the smallest mean that keeps the
        *predicted pump-shaft torque* from reversing, ``margin + sum_k |tau_k|`` with
        ``tau_k = A_k z_k + B_k T_k`` from the plant's ``plant_data["shaft_torque_model"]``
        and the estimated sensor phasors (the constraint :class:`QPAllocator` imposes;
        see ``HarmonicControllerBase._update_offset``); it applies from
        ``start_revolutions`` on, with one actuator and an estimator (``error="kalman"``),
        wherever a mean within the limits can load the shaft; where none can, the
        least-unloading scale of the harmonics with the mean the limits leave, or the
        command rule below (:attr:`Supervisor.least_unloaded`). ``"managed"`` (the
        command rule): at least the scenario's offset, raised to ``margin + sum |W_k|``
        when the harmonics need it so that the command does not reverse. ``"fixed"``:
        the scenario's fixed offset (the thesis's -1 N m).
        On the proof-of-concept EHA (``experiments.compare_controllers``, case
        ``fixed_offset``) the fixed offset leaves the pump shaft unloaded in the gear-pump
        free play for part of each revolution and the adaptation diverges at low
        frequencies. At 25 Hz the rotor's inertial torque takes part of the command, so
        the shaft needs less mean than the command rule gives, and the RMS limit leaves
        the harmonics more room.
    offset_margin_nm : float
        Margin of the shaft and managed offsets [N m].
    start_revolutions : float
        Revolutions of passive running before adaptation starts [rev] (the first
        residuals are the watchdog's reference).
    watchdog_patience, watchdog_ratio : int, float
        Divergence detection (see ``DivergenceWatchdog``).
    identify_revolutions : int
        With online identification and no prior (model or array): identification
        updates (revolutions of probing) before the adaptation starts [rev] (see above);
        with a prior the adaptation starts on it at ``start_revolutions``.
    sensor_weights : sequence of float or None
        Diagonal ``W`` per sensor [-]: the gradient is that of ``e^T W e / 2`` (the ACSR
        objective, a weighted sum of squared accelerations), ``T_hat_k^H W z_k``, and the
        step is normalised by ``lambda_max(T_hat_k^H W T_hat_k)``. None:
        ``plant_data["sensor_weights"]`` if the plant publishes them, else ones.
    power_limit_w : float, "plant" or None
        Mean electrical power limit per actuator [W], as the RMS torque bound of
        :func:`controllers._mimo.power_limited_rms_torque` with the motor-speed bound at
        the nominal rotor speed (set once at reset; see :class:`HHC`).

    ``offset_margin_nm=None`` (default) is 1/20 of the plant's peak torque (0.3 N m for
    the 6 N m proof-of-concept motor). FxLMS has no failure detector of its own: a lost
    actuator's weights stop mattering, and the gradient keeps moving the working ones
    (they take over its share by themselves; the lost one's weights are bounded by the
    projection and the leakage).
    """

    name = "fxlms"
    #: Supervisor(least_unloaded="auto"): from the start (the command rule's branch
    #: switch is a limit cycle of the per-sample law at 25 Hz, see Supervisor)
    least_unloaded_auto = "always"

    def __init__(self, step_size: float = 0.25, leakage: float = 2e-3,
                 error: str = "kalman", estimator: KalmanHarmonicEstimator | None = None,
                 secondary_path: Any = None, offset: str = "shaft",
                 offset_margin_nm: float | None = None, start_revolutions: float = 2.0,
                 watchdog_patience: int = 4, watchdog_ratio: float = 2.0,
                 identify_revolutions: int = 8,
                 sensor_weights: Any = None,
                 power_limit_w: float | str | None = "plant") -> None:
        self.sensor_weights = None if sensor_weights is None else np.asarray(sensor_weights,
                                                                             float)
        if self.sensor_weights is not None and (np.any(self.sensor_weights < 0)
                                                or not np.all(np.isfinite(self.sensor_weights))):
            raise ValueError(f"FxLMS.sensor_weights = {sensor_weights!r} [-]: finite, >= 0")
        if not (power_limit_w is None or power_limit_w == "plant"):
            power_limit_w = check_value("FxLMS.power_limit_w", power_limit_w, "W")
        self.power_limit_w = power_limit_w
        self._offset_margin_given = offset_margin_nm
        if offset_margin_nm is None:
            offset_margin_nm = 0.3
        self.step_size = check_value("FxLMS.step_size", step_size, "1/rev")
        self.leakage = check_value("FxLMS.leakage", leakage, "1/rev", "nonnegative")
        if not isinstance(error, str) or error not in ("kalman", "raw"):
            raise ValueError(f"FxLMS.error = {error!r}: 'kalman' or 'raw'")
        self.error = error
        if estimator is not None and not isinstance(estimator, KalmanHarmonicEstimator):
            raise ValueError(f"FxLMS.estimator = {estimator!r}: a KalmanHarmonicEstimator or "
                             "None")
        self.estimator = estimator
        self.identify_revolutions = check_int("FxLMS.identify_revolutions",
                                              identify_revolutions, "rev", 0)
        super().__init__(secondary_path, offset, offset_margin_nm, start_revolutions,
                         watchdog_patience, watchdog_ratio)

    def reset(self, info: Any) -> None:
        """Bind to ``info``; the margin that defaults to a fraction of the motor's peak
        torque and the power bound are resolved here."""
        if self._offset_margin_given is None and hasattr(info, "torque_limit_nm"):
            self.offset_margin_nm = info.torque_limit_nm / 20.0
        if hasattr(info, "plant_data"):
            info = self._power_limited_info(info)
        super().reset(info)

    def _power_limited_info(self, info: Any) -> Any:
        """``info`` with the RMS limit lowered to the power bound, when there is one."""
        from dataclasses import replace

        from controllers._mimo import has_motor_constants, motor_speed_rms_bound, power_rms_limits

        pd = info.plant_data or {}
        plim = pd.get("power_limit_w") if self.power_limit_w == "plant" else self.power_limit_w
        self.power_rms_limit_nm = math.inf
        if plim is None or not has_motor_constants(pd):
            if plim is not None and self.power_limit_w != "plant":
                raise ValueError(f"FxLMS.power_limit_w = {plim} W needs plant_data keys "
                                 "winding_resistance [ohm] and torque_constant [N m/A]")
            return info
        om = motor_speed_rms_bound(pd, np.asarray(info.harmonics, float),
                                   2 * math.pi * info.nominal_frequency_hz, info.n_actuators)
        self.power_rms_limit_nm = float(power_rms_limits(pd, float(plim), om).min())
        if self.power_rms_limit_nm < info.rms_torque_limit_nm:
            info = replace(info, rms_torque_limit_nm=self.power_rms_limit_nm)
        return info

    def _weights(self) -> np.ndarray:
        w = self.sensor_weights
        if w is None:
            pw = (self.info.plant_data or {}).get("sensor_weights")
            w = np.ones(self.n_s) if pw is None else np.asarray(pw, float)
        if w.shape != (self.n_s,):
            raise ValueError(f"FxLMS.sensor_weights has shape {w.shape}, expected "
                             f"(n_sensors,) = ({self.n_s},)")
        return w

    def _reset_algorithm(self) -> None:
        self._w = self._weights()
        self.residual_weights = self._w
        self._identify = self.secondary_path.identify is not None
        if self.error == "kalman" or self._identify:
            self._reset_estimator()
        self._dc = np.zeros(self.n_s)
        self._dc_init = False
        if self._identify:
            est = self.estimator
            # the command's own phasors through an identical filter (its gains do not
            # depend on the data): their lag matches that of the sensor phasors
            self._u_estimator = KalmanHarmonicEstimator(
                est.harmonics, q_over_r=est.q_over_r, measurement_std=est.measurement_std,
                include_mean=est.include_mean, n_channels=self.n_a,
                initial_std=est.initial_std)
            self._yu = np.zeros(self.n_a)
            self._zero_offset = np.zeros(self.n_a)
            self._probe = np.zeros_like(self.u)
            self._probing = False
            self._xz_sum = np.zeros_like(est.kf.x)  # states summed over the revolution
            self._xu_sum = np.zeros_like(self._u_estimator.kf.x)
            self._x_count = 0
            m = len(self.orders)
            self.T_hat = np.zeros((m, self.n_s, self.n_a), complex)
            self._TH = np.zeros((m, self.n_a, self.n_s), complex)
            self.mu = np.zeros(m)
            self._set_rate(None)
            self.path_ready = False
            if self.secondary_path.has_prior:  # adapt on the prior, refine it online
                self._set_path(None)
                self.path_ready = True
        else:
            self._set_path(None)
            self.path_ready = True

    def _set_rate(self, rotor_speed: float | None) -> None:
        w = abs(rotor_speed) if rotor_speed else 2 * math.pi * self.info.nominal_frequency_hz
        self.samples_per_rev = self.fs * 2 * math.pi / w
        self._leak = 1.0 - self.leakage / self.samples_per_rev

    def _set_path(self, rotor_speed: float | None) -> None:
        T = self.model_matrix(rotor_speed)
        self.T_hat = T
        self._TH, lam = _PATH_MEMO.get(array_key(T, self._w), lambda: _weighted_path(T, self._w))
        self._set_rate(rotor_speed)
        if self._identify:  # an identified harmonic with no gain yet is not adapted
            ok = np.isfinite(lam) & (lam > 0)
            self.mu = np.where(ok, 2.0 * self.step_size * self.gain_scale
                               / (self.samples_per_rev * np.where(ok, lam, 1.0)), 0.0)
            return
        if (lam <= 0).any():  # (np.any: the same test, 2.6 us slower per revolution)
            raise ValueError("FxLMS: secondary-path estimate has a zero gain at a harmonic")
        self.mu = 2.0 * self.step_size * self.gain_scale / (self.samples_per_rev * lam)

    def _on_revolution(self, t: float, rotor_speed: float) -> None:
        sp = self.secondary_path
        if self._identify:
            self._identify_revolution(rotor_speed)
        elif sp.track_speed and sp.has_model:
            self._set_path(rotor_speed)

    def _identify_revolution(self, rotor_speed: float) -> None:
        """Once per revolution after the start: one identification update from the
        lag-matched phasor pair (command, sensor), a new random probe in the command, and
        the step re-normalised on the new estimate."""
        n = max(self._x_count, 1)
        xz, xu = self._xz_sum / n, self._xu_sum / n
        self._xz_sum[:] = 0.0
        self._xu_sum[:] = 0.0
        self._x_count = 0
        if self.clock.completed < self.start_revolutions:
            return
        sp = self.secondary_path
        if self._probing:
            # revolution averages: the filters' cross-harmonic ripple (at whole multiples of
            # the revolution rate, phase-locked) would bias a snapshot, not the average
            sp.observe(self._u_estimator.phasors(xu), self.estimator.phasors(xz))
        p = sp.probe()
        self.u += p - self._probe
        self._probe = p
        self._probing = True
        self._enforce_limits()
        if sp.has_prior or (sp.ready and sp.n_observations >= self.identify_revolutions):
            self._set_path(rotor_speed)
            self.path_ready = True

    def _observe(self, phase: float, y: np.ndarray) -> None:
        if self.error == "kalman" or self._identify:
            xz = self.estimator.step(y, phase)
        if self._identify:
            # harmonic part of the command held over the last sample (self.u is not yet
            # updated in this one) at this sample's phase: what the sensor responds to
            _synthesise_into(self._yu, self._zero_offset, self.u, phase, self.orders, math.inf)
            xu = self._u_estimator.step(self._yu, phase)
            np.add(self._xz_sum, xz, out=self._xz_sum)
            np.add(self._xu_sum, xu, out=self._xu_sum)
            self._x_count += 1

    def _shaft_sensor_phasors(self) -> np.ndarray | None:
        """The estimator's current sensor-0 phasors (``error="kalman"`` or online
        identification), else None (the command rule of the offset)."""
        if self.error == "kalman" or self._identify:
            return self.estimator.phasors()[:, 0]
        return None

    def _control_phasors(self) -> np.ndarray:
        """The weights without the identification probe [N m], (m, n_a)."""
        return self.u - self._probe if self._identify else self.u.copy()

    def _on_fallback(self) -> None:
        if self._identify:
            self._probe[:] = 0.0

    def _adapt(self, t: float, phase: float, speed: float, y: np.ndarray) -> None:
        if not self.path_ready:
            return
        if self.error == "kalman":
            est = self.estimator
            _kalman_gradient_step(self.u, est.kf.x, self._TH, self.mu, self._leak,
                                  est.first_harmonic_index,
                                  est.n_per_channel)
        else:
            if not self._dc_init:
                self._dc[:] = y
                self._dc_init = True
            if self.last_mean is not None:
                # mean of the last whole revolution: rejects every harmonic exactly (a
                # running exponential mean would shift the fundamental's phase by ~9 deg)
                self._dc = self.last_mean
            e = y - self._dc
            xc = np.exp(-1j * self.orders * phase)  # conj(e^{i k phi})
            g = self._TH @ e  # T_hat_k^H e, (m, n_a)
            self.u *= self._leak
            self.u -= (self.mu * xc)[:, None] * g
        self._enforce_limits()

    # -------------------------------------------------------------- analysis
    def _eig_hat_true(self, T_true: np.ndarray) -> list[np.ndarray]:
        """Eigenvalues of ``T_hat_k^H T_k`` per harmonic (sensor units^2 per N m^2)."""
        T = np.asarray(T_true, complex).reshape(self.T_hat.shape)
        return [np.linalg.eigvals(self._TH[k] @ T[k]) for k in range(T.shape[0])]

    def convergence_condition(self, T_true: np.ndarray) -> np.ndarray:
        """Smallest real part of the eigenvalues of ``T_hat_k^H T_k`` per harmonic
        (sensor units^2 per N m^2), shape (m,); the averaged update converges when all
        are > 0 (one channel: ``Re{conj(T_hat) T} > 0``, phase error < 90 deg).

        Parameters
        ----------
        T_true : np.ndarray
            True (sampled) secondary path, shape (m, n_s, n_a).
        """
        return np.array([ls.real.min() for ls in self._eig_hat_true(T_true)])

    def step_size_bound(self, T_true: np.ndarray) -> np.ndarray:
        """Largest stable ``alpha`` [1/rev] per harmonic from the averaged per-sample map
        ``W <- (1 - mu/2 lambda) W``: ``alpha < 2 N lambda_max(T_hat^H T_hat) Re(l) /
        |l|^2`` over the eigenvalues ``l`` of ``T_hat^H T`` (0 when one has
        ``Re(l) <= 0``). Quasi-static and without the estimator's lag, it is far above
        the bound on a plant (200 /rev with ``N = 100`` against 1.3 /rev for the
        single-DOF plant at 20 Hz):
        :func:`controllers.adaptation_loop.fxlms_step_size_limit` gives the latter.

        Parameters
        ----------
        T_true : np.ndarray
            True (sampled) secondary path, shape (m, n_s, n_a).
        """
        out = np.empty(self.T_hat.shape[0])
        for k, ls in enumerate(self._eig_hat_true(T_true)):
            lam_hat = np.linalg.eigvalsh(self._TH[k] @ self.T_hat[k]).max()
            out[k] = 0.0 if np.any(ls.real <= 0) else float(
                np.min(2 * self.samples_per_rev * lam_hat * ls.real / np.abs(ls) ** 2))
        return out

    def diagnostics(self) -> dict[str, Any]:
        """Weights, offset, residual, normalised step, fallback flags, whether the
        secondary-path estimate is in use (``path_ready``) (scalars)."""
        out = self._base_diagnostics()
        out["step_size_per_rev"] = self.step_size
        out["path_ready"] = self.path_ready
        for j, k in enumerate(self.orders.astype(int)):
            out[f"mu_h{k}"] = float(self.mu[j])
        return out

    def describe(self) -> dict[str, Any]:
        """Settings for result metadata."""
        return {"step_size_per_rev": self.step_size, "error": self.error,
                "leakage_per_rev": self.leakage,
                "offset": self.offset_mode, "offset_margin_nm": self.offset_margin_nm,
                "start_revolutions": self.start_revolutions,
                "secondary_path_identify": self.secondary_path.identify or "none",
                "secondary_path_probe_nm": self.secondary_path.probe_nm,
                "identify_revolutions": self.identify_revolutions,
                "secondary_path_gain_factor": self.secondary_path.gain_factor,
                "secondary_path_phase_offset_deg": self.secondary_path.phase_offset_deg}

    # -------------------------------------------------------------- block stepping
    def block_stepper(self) -> Any:
        """A :class:`controllers.fxlms_block.FxLMSBlockStepper` for this controller
        (the per-sample update of a block in one compiled call, iterated with the plant
        block to the per-sample path's commands; used by ``acsr.simulate``'s
        block-stepped loop), or None when this configuration is stepped per sample
        only. Call after ``reset(info)``."""
        from controllers.fxlms_block import FxLMSBlockStepper

        s = FxLMSBlockStepper(self)
        return s if s.supported() else None

    # -------------------------------------------------------------- control objects
    def adaptation_loop(self, harmonic: int = 1, plant: Any = None,
                        frequency_hz: float | None = None, true_plant: Any = None):
        """The adaptation loop at ``harmonic`` as python-control systems with its
        per-revolution convergence factor and margins
        (:class:`controllers.adaptation_loop.AdaptationLoop`; derivation in
        :mod:`controllers.adaptation_loop`). Arguments as :meth:`HHC.adaptation_loop`.
        The convergence factor, ``closed_loop`` and ``step_size_limit_per_rev`` are the
        lifted per-sample loop's (any step, the plant's sampled dynamics when it
        publishes them); ``open_loop`` and the margins the averaged loop's, valid for
        small steps (``alpha`` up to about 0.25 /rev; module docstring)."""
        from controllers.adaptation_loop import fxlms_loop

        return fxlms_loop(self, harmonic, plant, frequency_hz, true_plant)

    def loop_system(self, harmonic: int = 1, plant: Any = None,
                    frequency_hz: float | None = None, true_plant: Any = None):
        """``adaptation_loop(...).open_loop``: the averaged loop broken at the command, a
        discrete ``control.TransferFunction`` at the controller rate (``dt = 1 / fs``
        [s]) in python-control's negative-feedback convention (closed loop
        ``ct.feedback(L, 1)``), valid for small steps; the loop for any step, per
        revolution, is ``adaptation_loop(...).closed_loop``."""
        return self.adaptation_loop(harmonic, plant, frequency_hz, true_plant).open_loop

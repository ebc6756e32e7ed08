"""Frequency-domain higher-harmonic control (T-matrix update every N revolutions)."""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from acsr.params import check_int, check_value
from controllers._harmonic import HarmonicControllerBase
from controllers.kalman import KalmanHarmonicEstimator

__all__ = ["HHC"]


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
        Diagonal ``W`` per sensor [-] (None: ones).
    estimator : KalmanHarmonicEstimator or None
        Estimator of the sensor phasors (default: one-revolution time constant).
    secondary_path : SecondaryPath, array, callable or None
        T-matrix source; None: the plant's model.
    offset, offset_margin_nm, start_revolutions, watchdog_patience, watchdog_ratio
        As for :class:`FxLMS` (default ``offset="managed"``, for the reason given there).
    """

    name = "hhc"

    def __init__(self, relaxation: float = 0.5, update_revolutions: int = 2,
                 effort_weight: float = 0.0, sensor_weights: Sequence[float] | None = None,
                 estimator: KalmanHarmonicEstimator | None = None,
                 secondary_path: Any = None, offset: str = "managed",
                 offset_margin_nm: float = 0.3, start_revolutions: float = 2.0,
                 watchdog_patience: int = 4, watchdog_ratio: float = 2.0) -> None:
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
    def _reset_algorithm(self) -> None:
        self._reset_estimator()
        w = np.ones(self.n_s) if self.sensor_weights is None else self.sensor_weights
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

    def _observe(self, phase: float, y: np.ndarray) -> None:
        x = self.estimator.step(y, phase)
        np.add(self._xsum, x, out=self._xsum)  # phasors are linear in the state: sum x
        self._zcount += 1

    def _on_revolution(self, t: float, rotor_speed: float) -> None:
        # the estimate averaged over the revolution just completed: harmonics the
        # estimator does not model (orders > 5 of the nonlinear plant) ripple its states
        # at whole multiples of the revolution rate, phase-locked to the tachometer, so a
        # once-per-revolution snapshot would carry a constant bias; the average has none
        z_rev = self.estimator.phasors(self._xsum / max(self._zcount, 1))
        self._xsum[:] = 0.0
        self._zcount = 0
        if self.clock.completed < self.start_revolutions:
            return
        self._revs_since += 1
        if self._revs_since < self.update_revolutions and self.n_updates > 0:
            return
        self._revs_since = 0
        self.z = z_rev
        self._z_snapshot = self.estimator.phasors()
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
        return self.model_matrix(rotor_speed)

    def _gain(self, T_k: np.ndarray) -> np.ndarray:
        """``(T_k^H W T_k + R_k)^-1 T_k^H W``, N m per sensor unit, shape (n_a, n_s)."""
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
            du = self.relaxation * self.gain_scale * self._newton_step(T, z)
            self.u_ctrl = self.u_ctrl + du
            self.last_update_norm = float(np.linalg.norm(du))
        self._apply_probe_and_limits()

    def _apply_probe_and_limits(self) -> None:
        self.u = self.u_ctrl.copy()
        self._limit()
        self.u_ctrl = self.u.copy()  # anti-windup: the controller state is the limited one
        if self.secondary_path.identify is not None:
            self.u = self.u + self.secondary_path.probe()
            self._limit()

    def _on_fallback(self) -> None:
        self.u_ctrl = np.zeros_like(self.u)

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
        out["relaxation"] = self.relaxation
        out["stability_phase_limit_deg"] = self.stability_phase_limit_deg
        return out

    def describe(self) -> dict[str, Any]:
        """Settings for result metadata."""
        sp = self.secondary_path
        return {"relaxation": self.relaxation, "update_revolutions": self.update_revolutions,
                "effort_weight": self.effort_weight, "offset": self.offset_mode,
                "start_revolutions": self.start_revolutions,
                "secondary_path_identify": sp.identify or "none",
                "secondary_path_gain_factor": sp.gain_factor,
                "secondary_path_phase_offset_deg": sp.phase_offset_deg}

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
        ``control.StateSpace`` sampled per update (``dt = update_revolutions / f`` [s])."""
        return self.adaptation_loop(harmonic, plant, frequency_hz, true_plant).open_loop

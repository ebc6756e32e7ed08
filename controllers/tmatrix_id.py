"""Online identification of the T-matrix of the multi-actuator harmonic controllers.

The block-rate controllers (:class:`controllers.HHC`, :class:`controllers.QPAllocator`)
use the steady-state model ``z_k = d_k + T_k u_k`` per harmonic order ``k``: ``z_k`` the
sensor phasors (n_s,), ``u_k`` the command phasors (n_a,), ``d_k`` the disturbance. Their
``T`` comes from the plant's linear model at the current rotor speed. On the airframe
with nonlinear EHAs (Coulomb friction, free play) the measured actuator-to-sensor effects
differ from that linearisation by tens of per cent and depend on the amplitude, so the
update's direction is off and the steady state misses the optimum.

:class:`TMatrixIdentifier` refines the model from the controller's own command changes.
Between two updates ``n-1, n`` the disturbance is unchanged (constant flight condition),
so the increments obey ``dz_k = T_k du_k`` with ``dz_k = z_{k,n} - z_{k,n-1}``,
``du_k = u_{k,n} - u_{k,n-1}`` (the commands actually held). With the model ``M_k`` (the
linear model at the current rotor speed, ZOH included) the identifier estimates the
correction ``D_k = T_k - M_k`` by recursive least squares with exponential forgetting
on ``r_k = dz_k - M_k du_k = D_k du_k``, one regressor ``du_k`` for all sensor rows
(one ``n_a x n_a`` covariance per order), and returns ``M_k + D_k``: the correction is
additive, so the model still tracks the rotor speed. The estimated ``dz = T du`` is the
local (incremental) gain at the operating point, which is what a Newton-type update of
a nonlinear map needs.

Safeguards:

* **excitation**: an order is updated only when ``|du_k| >= min_step_nm`` (below it the
  increment is estimator noise and the nonlinear plant's broadband residual); the
  covariance is capped at its initial value, so forgetting in directions the commands do
  not excite cannot wind it up;
* **outliers**: an increment whose a-priori error is larger than ``outlier_ratio`` times
  its running RMS (after the first updates) is not used -- a lost actuator, a step of the
  disturbance, a fallback;
* **validation, fall back to the model**: per order the running mean square of the
  a-priori prediction error of the model (``r``) and of the identified matrix
  (``dz - T_hat du``), each sensor row relative to its own size, are kept (exponential
  memory of ``validation_memory`` updates); an order uses the identified matrix only
  after ``min_observations`` updates and while its error is below
  ``validation_margin`` times the model's (a correction that does not clearly predict
  better is not trusted), else the model, for all its rows;
* **conditioning**: an order's identified matrix is used only if the weighted matrix
  of the working actuators ``W^1/2 T_hat`` keeps a condition number within
  ``cond_factor`` of the model's and every column's weighted norm within
  ``[1 / gain_bound, gain_bound]`` of the model's column; otherwise the model.
* **probe**: optional random dither of ``probe_nm`` per order and actuator for the first
  ``probe_updates`` updates (the controller adds it before its limits, so the limits hold
  with it); 0 by default: the controller's own command changes excite the path.

The estimator knows nothing of the plant beyond the increments: no parameter is fitted
to a plant.

Parameters
----------
forgetting : float
    RLS forgetting factor per update [-], in (0, 1].
prior_weight : float
    Weight of the model prior in equivalent increments of size ``reference_nm`` [-]
    (initial covariance ``I / (prior_weight * reference_nm^2)``), > 0.
reference_nm : float or None
    Command scale [N m] of the prior and of ``min_step_nm``; None: 1/20 of the peak
    torque at :meth:`reset`.
min_step_nm : float or None
    Smallest ``|du_k|`` that updates order ``k`` [N m]; None: ``reference_nm / 50``.
min_observations : int
    Updates of an order before its identified rows may be used [-].
outlier_ratio : float
    A-priori error beyond this multiple of its running RMS is rejected [-].
cond_factor, gain_bound : float
    Conditioning safeguards (see above) [-].
probe_nm : float
    Probe dither per order and actuator [N m] (>= 0).
probe_updates : int
    Updates with the probe on after reset and after a lost actuator [-].
mean_regressor : bool
    Also regress the increments on the change of the mean torques ``dm`` (n_a real
    columns per order, not used by the controller): on a nonlinear EHA the mean torque
    moves the friction and free-play operating point and with it the harmonic response,
    which a harmonic-only model would otherwise put into ``T``. Off by default: on the
    aw101_scale airframe with nonlinear EHAs it did not make the increments better
    explained (docs/airframe.md, 2026-12-17), and its extra unknowns slow the
    identification where the mean does not matter.
validation_memory : float
    Memory of the running prediction errors [updates], >= 1.
validation_margin : float
    Identified rows are used while their error is below this fraction of the
    model's [-].
warmup_updates : int
    Pairs after reset that only set the reference [-]: the estimator is still converging
    onto the disturbance (its error, ``|d| e^(-t / tau)`` for a time constant ``tau``,
    changes between the first updates by more than the commands' response; one
    revolution's time constant and two revolutions per update leave 12 % of ``|d|``
    in the first increment, 1.6 % in the second).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from acsr.params import check_bool, check_int, check_value

__all__ = ["TMatrixIdentifier"]


class TMatrixIdentifier:
    """Recursive least squares on per-update increments ``dz = T du`` (module docstring)."""

    def __init__(self, forgetting: float = 0.95, prior_weight: float = 1.0,
                 reference_nm: float | None = None, min_step_nm: float | None = None,
                 min_observations: int = 6, outlier_ratio: float = 6.0,
                 cond_factor: float = 10.0, gain_bound: float = 10.0,
                 probe_nm: float = 0.0, probe_updates: int = 12,
                 warmup_updates: int = 2, validation_memory: float = 8.0,
                 validation_margin: float = 0.8, mean_regressor: bool = False) -> None:
        self.forgetting = check_value("TMatrixIdentifier.forgetting", forgetting, "-")
        if self.forgetting > 1.0:
            raise ValueError(f"TMatrixIdentifier.forgetting = {forgetting} [-] must be <= 1")
        self.prior_weight = check_value("TMatrixIdentifier.prior_weight", prior_weight, "-")
        self.reference_nm = None if reference_nm is None else check_value(
            "TMatrixIdentifier.reference_nm", reference_nm, "N m")
        self.min_step_nm = None if min_step_nm is None else check_value(
            "TMatrixIdentifier.min_step_nm", min_step_nm, "N m", "nonnegative")
        self.min_observations = check_int("TMatrixIdentifier.min_observations",
                                          min_observations, "-", 0)
        self.outlier_ratio = check_value("TMatrixIdentifier.outlier_ratio", outlier_ratio, "-")
        self.cond_factor = check_value("TMatrixIdentifier.cond_factor", cond_factor, "-")
        if self.cond_factor < 1.0:
            raise ValueError(f"TMatrixIdentifier.cond_factor = {cond_factor} [-] must be >= 1")
        self.gain_bound = check_value("TMatrixIdentifier.gain_bound", gain_bound, "-")
        if self.gain_bound < 1.0:
            raise ValueError(f"TMatrixIdentifier.gain_bound = {gain_bound} [-] must be >= 1")
        self.probe_nm = check_value("TMatrixIdentifier.probe_nm", probe_nm, "N m",
                                    "nonnegative")
        self.probe_updates = check_int("TMatrixIdentifier.probe_updates", probe_updates, "-", 0)
        self.validation_memory = check_value("TMatrixIdentifier.validation_memory",
                                             validation_memory, "-")
        if self.validation_memory < 1.0:
            raise ValueError(f"TMatrixIdentifier.validation_memory = {validation_memory} [-] "
                             "must be >= 1")
        self.validation_margin = check_value("TMatrixIdentifier.validation_margin",
                                             validation_margin, "-")
        self.mean_regressor = check_bool("TMatrixIdentifier.mean_regressor", mean_regressor)
        self.warmup_updates = check_int("TMatrixIdentifier.warmup_updates", warmup_updates,
                                        "-", 0)
        self.n_orders = 0

    # ------------------------------------------------------------------ set-up
    def reset(self, n_orders: int, n_sensors: int, n_actuators: int, weights: np.ndarray,
              torque_limit_nm: float, seed: int | None = 0) -> None:
        """Forget everything: zero correction, prior covariance; ``weights`` (n_s,) the
        controller's sensor weights, ``torque_limit_nm`` [N m] the peak torque (for the
        default scales), ``seed`` the probe's generator."""
        m, ns, na = int(n_orders), int(n_sensors), int(n_actuators)
        self.n_orders, self.n_sensors, self.n_actuators = m, ns, na
        w = np.asarray(weights, float)
        if w.shape != (ns,):
            raise ValueError(f"TMatrixIdentifier.reset: weights shape {w.shape}, expected "
                             f"({ns},)")
        self._sw = np.sqrt(w)
        ref = self.reference_nm if self.reference_nm is not None else torque_limit_nm / 20.0
        self._ref = float(ref)
        self._min_step = (self.min_step_nm if self.min_step_nm is not None
                          else self._ref / 50.0)
        nx = 2 * na if self.mean_regressor else na
        self._P0 = np.eye(nx, dtype=complex) / (self.prior_weight * self._ref ** 2)
        self._p0_trace = float(np.trace(self._P0).real)
        self._Dx = np.zeros((m, ns, nx), complex)  # [D, sensitivity to the mean]
        self.P = np.repeat(self._P0[None], m, axis=0)
        self.n_obs = np.zeros(m, int)
        self.n_rejected = 0
        self.n_skipped = 0
        # running mean squares of the a-priori errors, per order and row
        self._e_model = np.zeros((m, ns))
        self._e_id = np.zeros((m, ns))
        self._e_tot = np.zeros(m)  # of the whole weighted-and-scaled error (outliers)
        self._acc_model = np.zeros(m)
        self._acc_id = np.zeros(m)
        self._ref_pair: tuple[np.ndarray, ...] | None = None
        self._pairs = 0
        self._probe_left = self.probe_updates
        self._rng = np.random.default_rng(seed)
        self.used = np.zeros((m, ns), bool)  # rows using the identified correction
        self.order_ok = np.zeros(m, bool)

    def forget_reference(self, probe_again: bool = True) -> None:
        """The plant changed (a lost actuator, a fallback): the next pair starts a new
        increment (the step across the change is not ``T du``), the covariance returns
        to the prior's (the working actuators' columns may have changed with the
        failed strut's impedance, so new increments must weigh as much as at the
        start; the correction found so far is kept as the new starting point), and
        optionally the probe runs again."""
        self._ref_pair = None
        if self.n_orders:
            self.P = np.repeat(self._P0[None], self.n_orders, axis=0)
        if probe_again:
            self._probe_left = self.probe_updates

    # ------------------------------------------------------------------ use
    @property
    def D(self) -> np.ndarray:
        """The identified correction ``T - T_model``, shape (m, n_s, n_a) (a view)."""
        return self._Dx[:, :, :self.n_actuators]

    def observe(self, T_model: np.ndarray, u_model: np.ndarray, u: np.ndarray,
                z: np.ndarray, alive: np.ndarray | None = None,
                mean: np.ndarray | None = None) -> None:
        """One update from the sensor phasors ``z`` (m, n_s) measured at its end and the
        model ``T_model`` (m, n_s, n_a) at this update's rotor speed: the increment is
        ``dz = T_model du_model + D du`` with ``u_model`` (m, n_a) [N m] the command
        phasors the model's part of ``z`` responds to and ``u`` (m, n_a) [N m] the
        command phasors as the measurement sees them (passed through the controller's
        estimator, so with its lag); ``mean`` (n_a,) [N m] the mean torques held (see
        ``mean_regressor``)."""
        u = np.asarray(u, complex)
        mv = np.zeros(self.n_actuators) if mean is None else np.asarray(mean, float)
        um = np.asarray(u_model, complex)
        z = np.asarray(z, complex)
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(um))
                and np.all(np.isfinite(z)) and np.all(np.isfinite(mv))):
            self._ref_pair = None  # a bad estimate: start again from the next pair
            return
        prev, self._ref_pair = self._ref_pair, (um.copy(), u.copy(), z.copy(), mv.copy())
        self._pairs += 1
        if prev is None or self._pairs <= self.warmup_updates:
            return
        dum, du, dz, dm = um - prev[0], u - prev[1], z - prev[2], mv - prev[3]
        if alive is not None:
            live = np.asarray(alive, bool)
            du, dum, dm = du * live[None, :], dum * live[None, :], dm * live
        scale = self._row_scale(T_model)
        lam = self.forgetting
        for k in range(self.n_orders):
            x = np.concatenate([du[k], dm]) if self.mean_regressor else du[k]
            if float(np.linalg.norm(x)) < self._min_step:
                self.n_skipped += 1
                continue
            r = dz[k] - T_model[k] @ dum[k]  # = D_k x for an exact increment
            e = r - self._Dx[k] @ x  # a-priori error of the identified matrix
            em = (np.abs(r) * scale[k]) ** 2
            ei = (np.abs(e) * scale[k]) ** 2
            tot = float(ei.sum())
            if self.n_obs[k] >= 2 and tot > self.outlier_ratio ** 2 * max(
                    self._e_tot[k], 1e-300) and tot > float(em.sum()):
                self.n_rejected += 1
                continue
            if self.n_obs[k] >= self.min_observations:  # a-priori errors, weighted rows
                self._acc_model[k] += float(np.sum(self._sw ** 2 * np.abs(r) ** 2))
                self._acc_id[k] += float(np.sum(self._sw ** 2 * np.abs(e) ** 2))
            a = 1.0 / self.validation_memory if self.n_obs[k] > 0 else 1.0
            self._e_model[k] += a * (em - self._e_model[k])
            self._e_id[k] += a * (ei - self._e_id[k])
            self._e_tot[k] += a * (tot - self._e_tot[k])
            P = self.P[k]
            Px = P @ x
            g = Px / (lam + float(np.real(np.conj(x) @ Px)))
            self._Dx[k] += np.outer(e, np.conj(g))
            P = (P - np.outer(g, np.conj(x) @ P)) / lam
            P = 0.5 * (P + P.conj().T)
            tr = float(np.trace(P).real)
            if tr > self._p0_trace:  # no wind-up in unexcited directions
                P *= self._p0_trace / tr
            self.P[k] = P
            self.n_obs[k] += 1

    def _row_scale(self, T_model: np.ndarray) -> np.ndarray:
        """1 / (row norm of the model) per order and row (each sensor's error relative to
        its own size, so that strokes and accelerations compare)."""
        n = np.linalg.norm(np.asarray(T_model), axis=2)  # (m, n_s)
        floor = 1e-9 * np.maximum(n.max(axis=1, keepdims=True), 1e-300)
        return 1.0 / np.maximum(n, floor)

    def matrix(self, T_model: np.ndarray, alive: np.ndarray | None = None) -> np.ndarray:
        """``T_model + D`` on the orders that pass the safeguards, the model
        elsewhere, shape (m, n_s, n_a)."""
        T_model = np.asarray(T_model, complex)
        live = (np.ones(self.n_actuators, bool) if alive is None
                else np.asarray(alive, bool))
        # per order, one estimate for every row (mixing rows of two estimates would
        # change the matrix's column space, and with it the update's fixed point)
        better = self._e_id.sum(axis=1) < self.validation_margin * self._e_model.sum(axis=1)
        used = np.repeat(((self.n_obs >= self.min_observations) & better)[:, None],
                         self.n_sensors, axis=1)
        T = T_model + self.D * used[:, :, None]
        ok = np.zeros(self.n_orders, bool)
        for k in range(self.n_orders):
            if not used[k].any() or not live.any():
                continue
            ok[k] = self._well_conditioned(T_model[k][:, live], T[k][:, live])
            if not ok[k]:
                T[k] = T_model[k]
        used &= ok[:, None]
        self.used, self.order_ok = used, ok
        return T

    def _well_conditioned(self, M: np.ndarray, T: np.ndarray) -> bool:
        sw = self._sw[:, None]
        Mw, Tw = sw * M, sw * T
        sm = np.linalg.svd(Mw, compute_uv=False)
        st = np.linalg.svd(Tw, compute_uv=False)
        if not (np.all(np.isfinite(st)) and st[-1] > 0 and sm[-1] > 0):
            return False
        if st[0] / st[-1] > self.cond_factor * sm[0] / sm[-1]:
            return False
        cm, ct = np.linalg.norm(Mw, axis=0), np.linalg.norm(Tw, axis=0)
        ratio = ct / np.maximum(cm, 1e-300)
        return bool(np.all((ratio <= self.gain_bound) & (ratio >= 1.0 / self.gain_bound)))

    @property
    def probing(self) -> bool:
        """The probe is on for the next block."""
        return self.probe_nm > 0 and self._probe_left > 0

    def probe(self) -> np.ndarray:
        """Probe phasors for the next block [N m], shape (m, n_a): random phases of
        magnitude ``probe_nm`` while :attr:`probing`, else zeros."""
        out = np.zeros((self.n_orders, self.n_actuators), complex)
        if self.probing:
            ph = self._rng.uniform(0.0, 2 * math.pi, out.shape)
            out = self.probe_nm * np.exp(1j * ph)
            self._probe_left -= 1
        return out

    def relative_error(self, T_true: np.ndarray, T_model: np.ndarray,
                       alive: np.ndarray | None = None) -> np.ndarray:
        """Per order, ``|W^1/2 (T_hat - T_true)|_F / |W^1/2 T_true|_F`` of the matrix
        :meth:`matrix` returns [-], shape (m,) (for tests and reports)."""
        T = self.matrix(T_model, alive)
        live = slice(None) if alive is None else np.asarray(alive, bool)
        sw = self._sw[None, :, None]
        num = np.linalg.norm((sw * (T - T_true))[:, :, live], axis=(1, 2))
        den = np.linalg.norm((sw * np.asarray(T_true))[:, :, live], axis=(1, 2))
        return num / den

    @property
    def prediction_error_ratio(self) -> np.ndarray:
        """Per order, the weighted a-priori error of the identified matrix over that of
        the model, ``sum |W^1/2 (dz - T_hat du)|^2 / sum |W^1/2 (dz - T_model du)|^2``,
        summed over the updates after ``min_observations`` [-], shape (m,) (NaN before
        any): below 1 the identified matrix predicts the measured increments better."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self._acc_model > 0, self._acc_id / self._acc_model, math.nan)

    def diagnostics(self) -> dict[str, Any]:
        """Scalars: updates per order, rejected/skipped increments, rows identified."""
        out: dict[str, Any] = {"tid_rejected": self.n_rejected, "tid_skipped": self.n_skipped}
        for k in range(self.n_orders):
            out[f"tid_observations_o{k}"] = int(self.n_obs[k])
            out[f"tid_rows_identified_o{k}"] = int(self.used[k].sum())
            out[f"tid_order_ok_o{k}"] = bool(self.order_ok[k])
        return out

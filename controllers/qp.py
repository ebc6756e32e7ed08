"""The HHC update as a constrained convex problem (cvxpy, DPP, warm-started re-solves)."""

from __future__ import annotations

import math
import time
from typing import Any, Sequence

import numpy as np

from acsr.params import check_bool, check_value
from acsr.protocols import ControllerInfo
from controllers._harmonic import zoh_factor
from controllers.hhc import HHC
from controllers.kalman import KalmanHarmonicEstimator

__all__ = ["QPAllocator"]

_SHAFT_MODELS = ("auto", "model", "command")


def _check_solver(solver: object) -> str:
    """A cvxpy solver that is installed (checked at construction, not at the first
    solve)."""
    import cvxpy as cp

    installed = cp.installed_solvers()
    if not isinstance(solver, str) or solver.upper() not in installed:
        raise ValueError(f"QPAllocator.solver = {solver!r}: not an installed cvxpy solver; "
                         f"installed: {installed}")
    return solver.upper()


class QPAllocator(HHC):
    """Higher-harmonic control whose update is a second-order cone program.

    At each block update (as :class:`HHC`) it solves, over the change ``Du_k`` of each
    harmonic command phasor and the mean torque ``m`` of each actuator::

        minimise   sum_k |W^(1/2) (z_k + T_k Du_k)|^2 / z_ref^2 + rho |Du|^2
                   + kappa s m + lambda * slack
        subject to |m| + sum_k |u_k + Du_k| <= peak          (6 N m, KBMS 17x01C peak)
                   sqrt(m^2 + sum_k |u_k + Du_k|^2 / 2) <= rms  (2.1 N m, continuous)
                   |Du_k| <= change_limit_nm, |m - m_old| <= mean_change_limit_nm
                   s m - sum_k |tau_k| + slack >= margin,  slack >= 0
                   margin <= s m <= cavitation limit
        with       tau_k = tau0_k + P_k Du_k   (pump-shaft torque harmonics, affine)

    and applies the fraction ``relaxation`` of the step (a convex combination of two
    feasible points stays feasible). ``s`` is the drive direction (sign of the
    scenario's offset, -1 for the thesis's -1 N m). The mean torque is a decision
    variable: the tiny ``kappa`` makes it the smallest mean that keeps the pump shaft
    loaded (it has no effect on the harmonics of a linear plant). ``slack`` is an exact
    penalty (``lambda`` = 1e4 per N m, normalised objective) so the problem stays
    feasible when the current point violates the shaft constraint (e.g. at start, with
    the fixed -1 N m); ``shaft_slack_nm`` reports it (0 = constraint met).

    Pump-shaft torque (what must not reverse, eq 5.5-5.6): the torque in the shaft
    between motor and pump is the command minus the rotor's inertial torque,
    ``tau = T + I theta''`` in the sign convention of :mod:`plants.linear` (a positive
    ``T`` accelerates ``theta`` negatively, eq 4.10), so per harmonic
    ``tau_k = T_k - I (k w)^2 theta_k``. The rotor angle follows the linear model
    (eq 4.10): ``(I s^2 + c2 s + k2) theta = k2 (A/D) X - T``; with the secondary path
    ``G = F/T = (A/D) k2 / (I s^2 + c2 s + k2)`` this is ``theta_k = G_k X_k - G_k T_k /
    ((A/D) k2)``, and ``X_k = (z_k - G_k T_k) / P_k`` from the measured force and the
    passive force ``P = F/X``. Hence ``P_k = zoh_k (1 + I (k w)^2 G_k / ((A/D) k2))`` and
    ``tau0_k = P_k u_k - I (k w)^2 G_k X_k``. In general the plant may publish
    ``plant_data["shaft_torque_model"]``: a callable ``f [Hz] (m,) -> (A, B)`` with
    ``tau_k = A_k z_k + B_k T_k`` (pump-shaft torque phasor from the sensor and torque
    phasors). :class:`plants.ResonantEHA` publishes one from its linearisation with the
    Coulomb frictions by their describing functions for the scenario's motion (checked
    against the simulated shaft torque by ``experiments.compare_controllers``, summary
    ``shaft_model_check``); ``plants.identify_shaft_torque_model`` identifies one from
    open-loop runs instead.
    ``shaft_model="model"`` uses
    that key, or derives ``(A, B)`` as above from ``plant_data`` keys ``motor_inertia``
    [kg m^2], ``gear_ratio`` [rad/m], ``hydraulic_stiffness`` [N m/rad] and
    ``passive_force`` (callable); ``"command"`` bounds the command itself (``tau = T``);
    ``"auto"`` picks ``"model"`` when the keys exist.

    Parameters
    ----------
    relaxation, update_revolutions, effort_weight, sensor_weights, estimator,
    secondary_path, start_revolutions, watchdog_patience, watchdog_ratio
        As for :class:`HHC` (``effort_weight`` is ``rho`` here).
    non_reversing : bool
        Enforce the pump-shaft constraint (and optimise the mean); False: the mean is
        the scenario's fixed offset and only peak/RMS/change limits apply.
    shaft_margin_nm : float
        ``margin`` [N m]: smallest |pump-shaft torque| allowed.
    shaft_model : {"auto", "model", "command"}
        Shaft-torque prediction (see above).
    change_limit_nm : float
        Largest change of a harmonic phasor per update [N m].
    mean_change_limit_nm : float
        Largest change of the mean torque per update [N m].
    solver : str
        cvxpy solver name (default CLARABEL).
    """

    name = "qp"

    def __init__(self, relaxation: float = 0.5, update_revolutions: int = 2,
                 effort_weight: float = 0.0, sensor_weights: Sequence[float] | None = None,
                 estimator: KalmanHarmonicEstimator | None = None,
                 secondary_path: Any = None, non_reversing: bool = True,
                 shaft_margin_nm: float = 0.2, shaft_model: str = "auto",
                 change_limit_nm: float = 0.5, mean_change_limit_nm: float = 1.0,
                 start_revolutions: float = 2.0, watchdog_patience: int = 4,
                 watchdog_ratio: float = 2.0, solver: str = "CLARABEL") -> None:
        super().__init__(relaxation, update_revolutions, effort_weight, sensor_weights,
                         estimator, secondary_path, "fixed", 0.0, start_revolutions,
                         watchdog_patience, watchdog_ratio)
        if not isinstance(shaft_model, str) or shaft_model not in _SHAFT_MODELS:
            raise ValueError(f"QPAllocator.shaft_model = {shaft_model!r}: one of {_SHAFT_MODELS}")
        self.non_reversing = check_bool("QPAllocator.non_reversing", non_reversing)
        self.shaft_margin_nm = check_value("QPAllocator.shaft_margin_nm", shaft_margin_nm,
                                           "N m", "nonnegative")
        self.shaft_model = shaft_model
        self.change_limit_nm = check_value("QPAllocator.change_limit_nm", change_limit_nm, "N m")
        self.mean_change_limit_nm = check_value("QPAllocator.mean_change_limit_nm",
                                                mean_change_limit_nm, "N m", "nonnegative")
        self.solver = _check_solver(solver)
        self.offset_mode = "optimised" if self.non_reversing else "fixed"
        self.max_solver_failures = 3  # consecutive failed solves before a fallback

    # -------------------------------------------------------------- set-up
    def reset(self, info: ControllerInfo) -> None:
        """Bind to ``info``; build the cvxpy problem once (DPP)."""
        super().reset(info)

    def _reset_algorithm(self) -> None:
        super()._reset_algorithm()
        pd = self.info.plant_data or {}
        have = ("shaft_torque_model" in pd) or (
            all(k in pd for k in ("motor_inertia", "gear_ratio", "hydraulic_stiffness",
                                  "passive_force")) and self.info.secondary_path is not None
            and math.isfinite(float(pd["hydraulic_stiffness"])))
        if self.shaft_model == "model" and not have:
            raise ValueError("QPAllocator.shaft_model = 'model' needs plant_data keys "
                             "motor_inertia [kg m^2], gear_ratio [rad/m], hydraulic_stiffness "
                             "[N m/rad], passive_force and a secondary_path model")
        self.shaft_model_used = "model" if (self.shaft_model in ("auto", "model") and have) \
            else "command"
        self.z_ref = None
        self.solver_status = "not run"
        self.solver_ok = True
        self.n_solver_failures = 0
        self.solve_times_ms: list[float] = []
        self.shaft_slack_nm = 0.0
        self.predicted_shaft_margin_nm = 0.0  # 0 until the first update (n_updates)
        self.update_log: list[dict[str, Any]] = []
        self.tau0 = np.zeros_like(self.u)
        self._consecutive_failures = 0
        self._check_margin_reachable()
        self._build_problem()

    def _check_margin_reachable(self) -> None:
        """The non-reversing constraint needs a mean of at least ``shaft_margin_nm``
        within the peak torque and the cavitation mean limit; a margin beyond them can
        never be met (every solve would fail): refuse it before the run."""
        if not self.non_reversing:
            return
        room = min(self.mean_limit, self.info.torque_limit_nm, self.info.rms_torque_limit_nm)
        if self.shaft_margin_nm >= room:
            raise ValueError(f"QPAllocator.shaft_margin_nm = {self.shaft_margin_nm} N m is "
                             f"unreachable: the mean torque is bounded by {room:.4g} N m "
                             "(min of the peak, RMS and cavitation mean limits)")

    def _build_problem(self) -> None:
        import cvxpy as cp

        m, na, ns = len(self.orders), self.n_a, self.n_s
        info = self.info
        s = self.sign
        p = {
            "zr": cp.Parameter((m, ns)), "zi": cp.Parameter((m, ns)),
            "Tr": [cp.Parameter((ns, na)) for _ in range(m)],
            "Ti": [cp.Parameter((ns, na)) for _ in range(m)],
            "uor": cp.Parameter((m, na)), "uoi": cp.Parameter((m, na)),
            "mold": cp.Parameter(na),
            "t0r": cp.Parameter((m, na)), "t0i": cp.Parameter((m, na)),
            "Pr": cp.Parameter((m, na)), "Pi": cp.Parameter((m, na)),
            "rho": cp.Parameter(nonneg=True),
        }
        dr, di = cp.Variable((m, na)), cp.Variable((m, na))
        mean, slack = cp.Variable(na), cp.Variable(na, nonneg=True)
        ur, ui = p["uor"] + dr, p["uoi"] + di
        obj = 0
        for k in range(m):
            er = p["zr"][k] + p["Tr"][k] @ dr[k] - p["Ti"][k] @ di[k]
            ei = p["zi"][k] + p["Tr"][k] @ di[k] + p["Ti"][k] @ dr[k]
            obj = obj + cp.sum_squares(er) + cp.sum_squares(ei)
        obj = obj + p["rho"] * (cp.sum_squares(dr) + cp.sum_squares(di))
        cons = []
        for a in range(na):
            mag = cp.norm(cp.vstack([ur[:, a], ui[:, a]]), 2, axis=0)  # |u_k|, (m,)
            cons.append(cp.abs(mean[a]) + cp.sum(mag) <= info.torque_limit_nm)  # peak
            cons.append(cp.norm(cp.hstack([mean[a], ur[:, a] / math.sqrt(2.0),
                                           ui[:, a] / math.sqrt(2.0)]), 2)
                        <= info.rms_torque_limit_nm)  # RMS (thermal)
            cons.append(cp.norm(cp.vstack([dr[:, a], di[:, a]]), 2, axis=0)
                        <= self.change_limit_nm)  # slew per update
            cons.append(cp.abs(mean[a] - p["mold"][a]) <= self.mean_change_limit_nm)
        if self.non_reversing:
            tr = p["t0r"] + cp.multiply(p["Pr"], dr) - cp.multiply(p["Pi"], di)
            ti = p["t0i"] + cp.multiply(p["Pr"], di) + cp.multiply(p["Pi"], dr)
            for a in range(na):
                tmag = cp.norm(cp.vstack([tr[:, a], ti[:, a]]), 2, axis=0)
                cons.append(s * mean[a] - cp.sum(tmag) + slack[a] >= self.shaft_margin_nm)
                cons.append(s * mean[a] >= self.shaft_margin_nm)
                cons.append(s * mean[a] <= self.mean_limit)
            obj = obj + 1e-8 * cp.sum(s * mean) + 1e4 * cp.sum(slack)
        else:
            cons.append(mean == self.offset)
            cons.append(slack == 0)
        prob = cp.Problem(cp.Minimize(obj), cons)
        assert prob.is_dpp(), "QPAllocator problem must be DPP"
        self._prob, self._p = prob, p
        self._vars = (dr, di, mean, slack)
        p["rho"].value = self.effort_weight
        for k in range(m):
            p["Tr"][k].value = np.zeros((ns, na))
            p["Ti"][k].value = np.zeros((ns, na))

    # -------------------------------------------------------------- update
    def _shaft_coefficients(self, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(A, B)`` with ``tau_k = A_k z_k + B_k T_k`` (continuous-time phasors), each
        (m,) complex, from ``plant_data["shaft_torque_model"]`` or the linear-model keys."""
        pd = self.info.plant_data
        if "shaft_torque_model" in pd:
            A, B = pd["shaft_torque_model"](f)
            return np.asarray(A, complex).reshape(-1), np.asarray(B, complex).reshape(-1)
        s = 2j * np.pi * f
        inertia = float(pd["motor_inertia"])
        n, k2 = float(pd["gear_ratio"]), float(pd["hydraulic_stiffness"])
        G = np.asarray(self.info.secondary_path(f), complex).reshape(len(f), -1)[:, 0]
        Pf = np.asarray(pd["passive_force"](f), complex).reshape(-1)
        # eq 4.10: theta = G X - G T / (n k2); eq 4.11: z = Pf X + G T
        g_tx, g_tt = G, -G / (n * k2)
        acc = inertia * s ** 2  # tau = T + I theta''
        return acc * g_tx / Pf, 1.0 + acc * (g_tt - g_tx * G / Pf)

    def _shaft_prediction(self, rotor_speed: float, z: np.ndarray, u_old: np.ndarray
                          ) -> tuple[np.ndarray, np.ndarray]:
        """``(tau0, P)``: predicted pump-shaft torque phasors at the current command and
        their sensitivity to it, (m, n_a) complex each (see class docstring).

        With ``tau_k = A_k z_k + B_k zoh_k u_k`` and ``z`` moving by ``T_hat Du``:
        ``tau0 = A z + B zoh u_old`` and ``P = A T_hat + B zoh``.
        """
        if self.shaft_model_used == "command":
            return u_old.copy(), np.ones_like(u_old)
        w = abs(rotor_speed) if rotor_speed else 2 * math.pi * self.info.nominal_frequency_hz
        f = self.orders * w / (2 * math.pi)
        A, B = self._shaft_coefficients(f)
        zoh = zoh_factor(f, self.fs)
        T = self.model_matrix(rotor_speed)[:, 0, :]  # (m, n_a), sensor 0
        tau0 = A[:, None] * z[:, :1] + (B * zoh)[:, None] * u_old
        P = A[:, None] * T + (B * zoh)[:, None]
        return tau0, P

    def _update(self, t: float, rotor_speed: float, z: np.ndarray) -> None:
        T = self._path(rotor_speed, z)
        if T is None:
            self._apply_probe_and_limits()
            return
        p = self._p
        if self.z_ref is None:
            self.z_ref = max(float(np.sqrt(np.sum(np.abs(z) ** 2))), 1e-12)
        sw = np.sqrt(np.diag(self.W))
        zs = z * sw[None, :] / self.z_ref
        p["zr"].value, p["zi"].value = zs.real, zs.imag
        for k in range(T.shape[0]):
            Ts = sw[:, None] * T[k] / self.z_ref
            p["Tr"][k].value, p["Ti"][k].value = Ts.real, Ts.imag
        u_old, m_old = self.u_ctrl.copy(), self.offset.copy()
        p["uor"].value, p["uoi"].value = u_old.real, u_old.imag
        p["mold"].value = m_old
        tau0, P = self._shaft_prediction(rotor_speed, z, u_old)
        self.tau0 = tau0
        p["t0r"].value, p["t0i"].value = tau0.real, tau0.imag
        p["Pr"].value, p["Pi"].value = P.real, P.imag
        t0 = time.perf_counter()
        try:
            self._prob.solve(solver=self.solver, warm_start=True)
            status = self._prob.status
        except Exception as exc:  # cvxpy.SolverError and numerical failures
            status = f"error: {type(exc).__name__}"
        self.solve_times_ms.append(1e3 * (time.perf_counter() - t0))
        self.solver_status = str(status)
        dr, di, mean, slack = self._vars
        ok = status in ("optimal", "optimal_inaccurate") and dr.value is not None
        if ok:
            du = dr.value + 1j * di.value
            if not np.all(np.isfinite(du)) or not np.all(np.isfinite(mean.value)):
                ok = False
        self.solver_ok = ok
        if not ok:  # fall back to the last feasible command, say so
            self.n_solver_failures += 1
            self._consecutive_failures += 1
            self._apply_probe_and_limits()
            self._log(t, status, fallback=True)
            self._event("solver_failure", f"status {status}; command held "
                        f"({self._consecutive_failures} in a row)")
            if self._consecutive_failures >= self.max_solver_failures:
                self._enter_fallback(f"{self._consecutive_failures} consecutive solver "
                                     f"failures (last status {status}) at t = {t:.4f} s")
            return
        self._consecutive_failures = 0
        a = self.relaxation * self.gain_scale
        u_new = u_old + a * du
        m_star = np.asarray(mean.value, float)
        m_new = m_old + a * (m_star - m_old)
        if self.non_reversing:
            # smallest mean keeping the predicted shaft loaded at the relaxed command,
            # if the peak/RMS limits allow it
            tau_new = tau0 + a * P * du
            need = self.shaft_margin_nm + np.abs(tau_new).sum(axis=0)
            cand = self.sign * np.minimum(np.maximum(self.sign * m_new, need), self.mean_limit)
            peak_ok = np.abs(cand) + np.abs(u_new).sum(axis=0) <= self.info.torque_limit_nm
            rms_ok = cand ** 2 + 0.5 * (np.abs(u_new) ** 2).sum(axis=0) \
                <= self.info.rms_torque_limit_nm ** 2
            m_new = np.where(peak_ok & rms_ok, cand, m_new)
            self.shaft_slack_nm = float(np.max(slack.value))
            self.predicted_shaft_margin_nm = float(np.min(self.sign * m_new
                                                          - np.abs(tau_new).sum(axis=0)))
        self.u_ctrl = u_new
        self.offset = m_new
        self.last_update_norm = float(np.linalg.norm(a * du))
        self._apply_probe_and_limits()
        self._log(t, status, fallback=False)

    def _update_offset(self) -> None:  # the mean is a decision variable, not a rule
        pass

    def _log(self, t: float, status: str, fallback: bool) -> None:
        mag = np.abs(self.u)
        self.update_log.append({
            "t": t, "status": status, "fallback": fallback,
            "mean_nm": self.offset.copy(), "u": self.u.copy(),
            "peak_nm": np.abs(self.offset) + mag.sum(axis=0),
            "rms_nm": np.sqrt(self.offset ** 2 + 0.5 * (mag ** 2).sum(axis=0)),
            "shaft_slack_nm": self.shaft_slack_nm,
            "predicted_shaft_margin_nm": self.predicted_shaft_margin_nm,
            "solve_ms": self.solve_times_ms[-1] if self.solve_times_ms else 0.0,
        })

    def _on_fallback(self) -> None:
        super()._on_fallback()
        self.offset = np.full(self.n_a, self.info.offset_torque_nm)

    # -------------------------------------------------------------- reporting
    @property
    def problem(self) -> Any:
        """The parametrised ``cvxpy.Problem`` solved at each update (DPP: declared once
        at ``reset``, re-solved with new parameter values); None before ``reset``."""
        return getattr(self, "_prob", None)

    def diagnostics(self) -> dict[str, Any]:
        """HHC diagnostics plus solver status (``solver_ok`` 1/0), failures, last solve
        time [ms], shaft slack [N m] and predicted shaft margin [N m]."""
        out = super().diagnostics()
        out["solver_ok"] = float(self.solver_ok)
        out["n_solver_failures"] = self.n_solver_failures
        out["solve_time_ms"] = self.solve_times_ms[-1] if self.solve_times_ms else 0.0
        out["shaft_slack_nm"] = self.shaft_slack_nm
        out["predicted_shaft_margin_nm"] = self.predicted_shaft_margin_nm
        return out

    def describe(self) -> dict[str, Any]:
        """Settings for result metadata."""
        out = super().describe()
        out.update({"non_reversing": self.non_reversing, "shaft_margin_nm": self.shaft_margin_nm,
                    "shaft_model": getattr(self, "shaft_model_used", self.shaft_model),
                    "change_limit_nm": self.change_limit_nm,
                    "mean_change_limit_nm": self.mean_change_limit_nm, "solver": self.solver})
        return out

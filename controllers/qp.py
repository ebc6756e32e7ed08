"""The HHC update as a constrained convex problem (Clarabel directly, or cvxpy DPP re-solves)."""

from __future__ import annotations

import functools
import math
import time
from typing import Any, Sequence

import numpy as np

from acsr.params import check_bool, check_value
from acsr.protocols import ControllerInfo
from controllers._harmonic import zoh_factor
from controllers._mimo import ActuatorFailureDetector
from controllers.hhc import HHC
from controllers.kalman import KalmanHarmonicEstimator

__all__ = ["QPAllocator"]

_SHAFT_MODELS = ("auto", "model", "speed", "command")


@functools.lru_cache(maxsize=1)
def _installed_solvers() -> tuple[str, ...]:
    """``cvxpy.installed_solvers()``, once per process (it tries to import every solver
    cvxpy knows, the missing ones on each call: ~6 ms, the set-up of a sweep run)."""
    import cvxpy as cp

    return tuple(cp.installed_solvers())


def _check_solver(solver: object) -> str:
    """A cvxpy solver that is installed (checked at construction, not at the first
    solve)."""
    installed = list(_installed_solvers())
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
    shaft_model : {"auto", "model", "speed", "command"}
        Shaft-torque prediction (see above). ``"speed"``: from measured motor speeds
        (sensors ``omega_m_1 .. omega_m_<n_a>``, one per actuator, with their rows of the
        T-matrix) and ``plant_data["motor_inertia"]`` [kg m^2]: ``tau_k = zoh_k u_k + I
        (i k w) Omega_k`` with ``Omega_k`` the motor-speed phasor (``tau = T + I
        theta''``), i.e. ``A[k, a, omega_a] = I i k w``, ``B = I`` in the MIMO form
        below; affine in ``Du`` through the T rows of the speeds. ``"auto"``: ``"model"``
        when its keys exist, else ``"speed"`` when the speeds are measured, else
        ``"command"``.
    change_limit_nm : float
        Largest change of a harmonic phasor per update [N m].
    mean_change_limit_nm : float
        Largest change of the mean torque per update [N m].
    solver : str
        cvxpy solver name (default CLARABEL).
    backend : {"auto", "clarabel", "cvxpy"}
        How each update is solved. ``"cvxpy"``: the DPP cvxpy problem above, built once
        at ``reset`` and re-solved with new parameter values by ``solver``.
        ``"clarabel"``: the same problem assembled in Clarabel's conic form with numpy
        and solved by ``clarabel`` directly (:mod:`controllers._qp_conic`; the solution
        equals cvxpy's to the solver tolerance, ``tests/test_qp_conic.py``), without
        cvxpy's per-solve overhead and first-solve compile (several times less CPU per
        update; measured in docs/performance.md). The two solve the same problem, but
        where the plant's outcome is sensitive to solver rounding (the free-play EHA at
        25 Hz) their runs can part. ``"auto"`` (default): ``"clarabel"`` when ``solver``
        is CLARABEL, else ``"cvxpy"``.
    power_limit_w, failure_detector
        As for :class:`HHC`: the mean electrical power limit per actuator, as the RMS
        bound of :func:`_mimo.power_limited_rms_torque` (a per-actuator parameter of the
        RMS cone), and the lost-actuator detection (a lost actuator's peak and RMS
        limits become 0, so the problem redistributes over the working ones).
    stroke_sensors : sequence of int or str, "auto" or None
        Measured EHA strokes [m], one per actuator in actuator order (indices into the
        measurement, or sensor names); ``"auto"``: the sensors whose names start with
        ``"stroke"`` (``plant_data["sensor_names"]``). With a ``stroke_limit_m`` the
        problem bounds each actuator's worst-case stroke amplitude::

            sum_k |s_k + Ts_k Du_k| <= stroke_limit        (+ slack, penalised)

        with ``s_k`` the measured stroke phasors and ``Ts`` their rows of the T-matrix
        (the mean stroke is not constrained: the mean torque's static deflection is
        taken up by the strut's spring and the EHA's leakage).
    stroke_limit_m : float, "plant" or None
        Stroke amplitude limit [m]; ``"plant"``: ``plant_data["stroke_limit_m"]``.
    peak_constraint : {"auto", "worst_case", "sampled"}
        ``"worst_case"``: ``|m| + sum_k |u_k| <= peak`` (the harmonics' phases aligned,
        conservative by the amount their peaks do not coincide). ``"sampled"``: the
        command at ``N = 16 k_max`` equispaced phases of the revolution,
        ``|m + sum_k Re{u_k e^{i k phi_j}}| <= peak cos(pi k_max / N)`` (linear
        constraints); a trigonometric polynomial of degree ``k_max`` exceeds its largest
        sample on ``N > 2 k_max`` equispaced points by at most ``sec(pi k_max / N)``
        (Ehlich & Zeller 1964; checked in the tests), so the true peak stays within the
        limit while the allocator uses the torque the worst-case form wastes (2 % below
        the limit at most). ``"auto"`` (default): ``"sampled"`` with several actuators,
        ``"worst_case"`` with one (the proof-of-concept results were computed with it).
    t_identification : None, "rls" or TMatrixIdentifier
        Online T-matrix refinement, as for :class:`HHC` (the identified matrix enters the
        objective, the shaft prediction and the stroke constraints).

    The per-update limits in N m (``change_limit_nm``, ``mean_change_limit_nm``,
    ``shaft_margin_nm``) default to None: 1/12, 1/6 and 1/30 of the plant's peak torque
    (0.5, 1.0 and 0.2 N m for the 6 N m proof-of-concept motor), so that the defaults
    scale with the motor (the Appendix C Heavy size's is several times larger).

    MIMO shaft model: ``plant_data["shaft_torque_model"]`` may return ``A`` of shape
    (m, n_a, n_s) and ``B`` of shape (m, n_a, n_a) (pump-shaft torque phasors of every
    actuator from all sensor and command phasors); the prediction is then
    ``tau0_k = A_k z_k + B_k zoh_k u_k`` and ``P_k = A_k T_k + B_k zoh_k`` (n_a x n_a).
    The one-actuator forms above are its diagonal case.
    """

    name = "qp"

    def __init__(self, relaxation: float = 0.5, update_revolutions: int = 2,
                 effort_weight: float = 0.0, sensor_weights: Sequence[float] | None = None,
                 estimator: KalmanHarmonicEstimator | None = None,
                 secondary_path: Any = None, non_reversing: bool = True,
                 shaft_margin_nm: float | None = None, shaft_model: str = "auto",
                 change_limit_nm: float | None = None,
                 mean_change_limit_nm: float | None = None,
                 start_revolutions: float = 2.0, watchdog_patience: int = 4,
                 watchdog_ratio: float = 2.0, solver: str = "CLARABEL",
                 power_limit_w: float | str | None = "plant",
                 failure_detector: ActuatorFailureDetector | str | None = "auto",
                 stroke_sensors: Sequence[int | str] | str | None = "auto",
                 stroke_limit_m: float | str | None = "plant",
                 peak_constraint: str = "auto", t_identification: Any = None,
                 backend: str = "auto") -> None:
        if peak_constraint not in ("auto", "worst_case", "sampled"):
            raise ValueError(f"QPAllocator.peak_constraint = {peak_constraint!r}: 'auto', "
                             "'worst_case' or 'sampled'")
        self.peak_constraint = peak_constraint
        super().__init__(relaxation, update_revolutions, effort_weight, sensor_weights,
                         estimator, secondary_path, "fixed", 0.0, start_revolutions,
                         watchdog_patience, watchdog_ratio, "project", power_limit_w,
                         failure_detector, t_identification=t_identification)
        if not isinstance(shaft_model, str) or shaft_model not in _SHAFT_MODELS:
            raise ValueError(f"QPAllocator.shaft_model = {shaft_model!r}: one of {_SHAFT_MODELS}")
        self.non_reversing = check_bool("QPAllocator.non_reversing", non_reversing)
        self._given = {"shaft_margin_nm": shaft_margin_nm, "change_limit_nm": change_limit_nm,
                       "mean_change_limit_nm": mean_change_limit_nm}
        for key, v in self._given.items():
            if v is not None:
                check_value(f"QPAllocator.{key}", v, "N m",
                            "positive" if key == "change_limit_nm" else "nonnegative")
        self.shaft_margin_nm = 0.2 if shaft_margin_nm is None else float(shaft_margin_nm)
        self.change_limit_nm = 0.5 if change_limit_nm is None else float(change_limit_nm)
        self.mean_change_limit_nm = (1.0 if mean_change_limit_nm is None
                                     else float(mean_change_limit_nm))
        self.shaft_model = shaft_model
        self.solver = _check_solver(solver)
        if backend not in ("auto", "clarabel", "cvxpy"):
            raise ValueError(f"QPAllocator.backend = {backend!r}: 'auto', 'clarabel' or "
                             "'cvxpy'")
        if backend == "clarabel" and self.solver != "CLARABEL":
            raise ValueError(f"QPAllocator.backend = 'clarabel' solves with Clarabel, but "
                             f"solver = {solver!r}")
        self.backend = ("clarabel" if self.solver == "CLARABEL" else "cvxpy") \
            if backend == "auto" else backend
        if not (stroke_sensors is None or stroke_sensors == "auto"
                or (not isinstance(stroke_sensors, str)
                    and all(isinstance(v, (int, str)) for v in stroke_sensors))):
            raise ValueError(f"QPAllocator.stroke_sensors = {stroke_sensors!r}: indices, "
                             "names, 'auto' or None")
        self.stroke_sensors = stroke_sensors
        if not (stroke_limit_m is None or stroke_limit_m == "plant"):
            stroke_limit_m = check_value("QPAllocator.stroke_limit_m", stroke_limit_m, "m")
        self.stroke_limit_m = stroke_limit_m
        self.offset_mode = "optimised" if self.non_reversing else "fixed"
        self.max_solver_failures = 3  # consecutive failed solves before a fallback

    # -------------------------------------------------------------- set-up
    def reset(self, info: ControllerInfo) -> None:
        """Bind to ``info``; build the cvxpy problem once (DPP)."""
        if isinstance(info, ControllerInfo):
            fractions = {"shaft_margin_nm": 30.0, "change_limit_nm": 12.0,
                         "mean_change_limit_nm": 6.0}
            for key, frac in fractions.items():
                if self._given[key] is None:
                    setattr(self, key, info.torque_limit_nm / frac)
        super().reset(info)

    def _resolve_strokes(self) -> None:
        """Stroke sensor indices (one per actuator) and the limit, or none."""
        pd = self.info.plant_data or {}
        names = list(pd.get("sensor_names", ()))
        spec = self.stroke_sensors
        if spec == "auto":
            idx = [i for i, n in enumerate(names) if str(n).startswith("stroke")]
        elif spec is None:
            idx = []
        else:
            idx = []
            for v in spec:
                if isinstance(v, str):
                    if v not in names:
                        raise ValueError(f"QPAllocator.stroke_sensors: {v!r} is not a sensor "
                                         f"({names})")
                    idx.append(names.index(v))
                else:
                    if not 0 <= int(v) < self.n_s:
                        raise ValueError(f"QPAllocator.stroke_sensors: index {v} outside "
                                         f"0..{self.n_s - 1}")
                    idx.append(int(v))
        lim = self.stroke_limit_m
        if lim == "plant":
            lim = pd.get("stroke_limit_m")
        if idx and lim is not None and len(idx) != self.n_a:
            raise ValueError(f"QPAllocator.stroke_sensors: {len(idx)} stroke sensors for "
                             f"{self.n_a} actuators (one each, in actuator order)")
        self._stroke_idx = np.asarray(idx if lim is not None else [], int)
        self._stroke_lim = float(lim) if (lim is not None and idx) else math.inf

    def _reset_algorithm(self) -> None:
        super()._reset_algorithm()
        pd = self.info.plant_data or {}
        have = ("shaft_torque_model" in pd) or (
            self.n_a == 1 and self.n_s == 1 and
            all(k in pd for k in ("motor_inertia", "gear_ratio", "hydraulic_stiffness",
                                  "passive_force")) and self.info.secondary_path is not None
            and math.isfinite(float(pd["hydraulic_stiffness"])))
        if self.shaft_model == "model" and not have:
            raise ValueError("QPAllocator.shaft_model = 'model' needs plant_data keys "
                             "motor_inertia [kg m^2], gear_ratio [rad/m], hydraulic_stiffness "
                             "[N m/rad], passive_force and a secondary_path model")
        names = list(pd.get("sensor_names", ()))
        want = [f"omega_m_{a + 1}" for a in range(self.n_a)]
        have_speed = "motor_inertia" in pd and all(n in names for n in want)
        if self.shaft_model == "speed" and not have_speed:
            raise ValueError("QPAllocator.shaft_model = 'speed' needs sensors "
                             f"{want} and plant_data key motor_inertia [kg m^2]")
        if self.shaft_model in ("auto", "model") and have:
            self.shaft_model_used = "model"
        elif self.shaft_model in ("auto", "speed") and have_speed:
            self.shaft_model_used = "speed"
            self._omega_idx = np.array([names.index(n) for n in want])
        else:
            self.shaft_model_used = "command"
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
        self.stroke_slack_m = 0.0
        self._eye: np.ndarray | None = None  # (m, n_a, n_a) complex identity, read-only
        # (w, fs, shaft model) -> [f, zoh, one-channel shaft coefficients] (_shaft_prediction)
        self._shaft_memo: dict[tuple[Any, ...], list[Any]] = {}
        self._sw: tuple[np.ndarray, np.ndarray] | None = None  # (W, sqrt(diag(W)))
        self._limit_arrays: tuple[tuple[Any, ...], tuple[np.ndarray, ...]] | None = None
        self._resolve_strokes()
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
        s = self.sign
        nst = len(self._stroke_idx)
        if self.backend == "clarabel":
            self._build_conic()
            return
        p = {
            "zr": cp.Parameter((m, ns)), "zi": cp.Parameter((m, ns)),
            "Tr": [cp.Parameter((ns, na)) for _ in range(m)],
            "Ti": [cp.Parameter((ns, na)) for _ in range(m)],
            "uor": cp.Parameter((m, na)), "uoi": cp.Parameter((m, na)),
            "mold": cp.Parameter(na),
            "t0r": cp.Parameter((m, na)), "t0i": cp.Parameter((m, na)),
            "Pr": [cp.Parameter((na, na)) for _ in range(m)],
            "Pi": [cp.Parameter((na, na)) for _ in range(m)],
            "rho": cp.Parameter(nonneg=True),
            # per-actuator limits (0 for a lost actuator) and shaft margins [N m]
            "peak": cp.Parameter(na, nonneg=True), "rms": cp.Parameter(na, nonneg=True),
            "margin": cp.Parameter(na, nonneg=True),
            "mlim": cp.Parameter(na, nonneg=True),
            "mfix": cp.Parameter(na),  # fixed mean (non_reversing=False) [N m]
        }
        if nst:  # stroke phasors and their T rows, normalised by the limit [-]
            p["s0r"], p["s0i"] = cp.Parameter((m, nst)), cp.Parameter((m, nst))
            p["Sr"] = [cp.Parameter((nst, na)) for _ in range(m)]
            p["Si"] = [cp.Parameter((nst, na)) for _ in range(m)]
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
        sampled, C, S, shrink = self._peak_form()
        for a in range(na):
            mag = cp.norm(cp.vstack([ur[:, a], ui[:, a]]), 2, axis=0)  # |u_k|, (m,)
            if sampled:  # Re{u e^{i k phi}} = Re u cos - Im u sin
                cons.append(cp.abs(mean[a] + C @ ur[:, a] - S @ ui[:, a])
                            <= shrink * p["peak"][a])
            else:
                cons.append(cp.abs(mean[a]) + cp.sum(mag) <= p["peak"][a])  # peak
            cons.append(cp.norm(cp.hstack([mean[a], ur[:, a] / math.sqrt(2.0),
                                           ui[:, a] / math.sqrt(2.0)]), 2)
                        <= p["rms"][a])  # RMS (thermal, and the power bound)
            cons.append(cp.norm(cp.vstack([dr[:, a], di[:, a]]), 2, axis=0)
                        <= self.change_limit_nm)  # slew per update
            cons.append(cp.abs(mean[a] - p["mold"][a]) <= self.mean_change_limit_nm)
        if self.non_reversing:
            tr = cp.vstack([p["t0r"][k] + p["Pr"][k] @ dr[k] - p["Pi"][k] @ di[k]
                            for k in range(m)])
            ti = cp.vstack([p["t0i"][k] + p["Pr"][k] @ di[k] + p["Pi"][k] @ dr[k]
                            for k in range(m)])
            for a in range(na):
                tmag = cp.norm(cp.vstack([tr[:, a], ti[:, a]]), 2, axis=0)
                cons.append(s * mean[a] - cp.sum(tmag) + slack[a] >= p["margin"][a])
                cons.append(s * mean[a] >= p["margin"][a])
                cons.append(s * mean[a] <= p["mlim"][a])
            obj = obj + 1e-8 * cp.sum(s * mean) + 1e4 * cp.sum(slack)
        else:
            cons.append(mean == p["mfix"])
            cons.append(slack == 0)
        sslack = None
        if nst:
            sslack = cp.Variable(nst, nonneg=True)
            sr = cp.vstack([p["s0r"][k] + p["Sr"][k] @ dr[k] - p["Si"][k] @ di[k]
                            for k in range(m)])
            si = cp.vstack([p["s0i"][k] + p["Sr"][k] @ di[k] + p["Si"][k] @ dr[k]
                            for k in range(m)])
            for j in range(nst):
                smag = cp.norm(cp.vstack([sr[:, j], si[:, j]]), 2, axis=0)
                cons.append(cp.sum(smag) <= 1.0 + sslack[j])  # worst-case stroke / limit
            obj = obj + 1e4 * cp.sum(sslack)
        prob = cp.Problem(cp.Minimize(obj), cons)
        assert prob.is_dpp(), "QPAllocator problem must be DPP"
        self._prob, self._p = prob, p
        self._vars = (dr, di, mean, slack)
        self._stroke_slack = sslack
        p["rho"].value = self.effort_weight
        for k in range(m):
            p["Tr"][k].value = np.zeros((ns, na))
            p["Ti"][k].value = np.zeros((ns, na))
        self._set_limit_parameters()

    def _peak_form(self) -> tuple[bool, Any, Any, float]:
        """Sampled peak constraint or not, and its phase samples ``C``, ``S`` and
        ``shrink`` (see ``peak_constraint``)."""
        sampled = self.peak_constraint == "sampled" or (self.peak_constraint == "auto"
                                                        and self.n_a > 1)
        self.peak_constraint_used = "sampled" if sampled else "worst_case"
        if not sampled:
            return False, None, None, 1.0
        kmax = float(self.orders.max())
        n_ph = int(16 * kmax)
        ph = 2 * math.pi * np.arange(n_ph) / n_ph
        return (True, np.cos(np.outer(ph, self.orders)), np.sin(np.outer(ph, self.orders)),
                math.cos(math.pi * kmax / n_ph))

    def _build_conic(self) -> None:
        """The same problem assembled for Clarabel directly (``backend="clarabel"``,
        :mod:`controllers._qp_conic`)."""
        from controllers._qp_conic import ConicUpdate

        m, na, ns = len(self.orders), self.n_a, self.n_s
        sampled, C, S, shrink = self._peak_form()
        conic = ConicUpdate(m, na, ns, len(self._stroke_idx), self.sign, sampled,
                            self.non_reversing, self.change_limit_nm,
                            self.mean_change_limit_nm, C, S, shrink)
        self._prob, self._p = conic, conic.p
        self._vars = (conic.dr, conic.di, conic.mean, conic.slack)
        self._stroke_slack = conic.stroke_slack
        p = conic.p
        p["rho"].value = self.effort_weight
        for k in range(m):
            p["Tr"][k].value = np.zeros((ns, na))
            p["Ti"][k].value = np.zeros((ns, na))
        self._set_limit_parameters()

    def _set_limit_parameters(self) -> None:
        """Per-actuator limit parameters from the working set and the power bound."""
        p = self._p
        alive = self.alive
        if alive.all():  # np.where's values with every actuator working, as copies
            p["peak"].value = np.array(self._peak_limits, float)
            p["rms"].value = np.array(self._rms_limits, float)
            # the scalar limits' arrays, kept while the limits are the same (read only:
            # the "speed" shaft model replaces the margin's array, never writes into it)
            key = (alive.shape[0], float(self.shaft_margin_nm),
                   float(max(self.mean_limit, self.shaft_margin_nm)),
                   float(self.info.offset_torque_nm))
            kept = self._limit_arrays
            if kept is None or kept[0] != key:
                kept = self._limit_arrays = (key, tuple(np.full(key[0], v) for v in key[1:]))
            p["margin"].value, p["mlim"].value, p["mfix"].value = kept[1]
            return
        p["peak"].value = np.where(alive, self._peak_limits, 0.0)
        p["rms"].value = np.where(alive, self._rms_limits, 0.0)
        p["margin"].value = np.where(alive, self.shaft_margin_nm, 0.0)
        p["mlim"].value = np.where(alive, max(self.mean_limit, self.shaft_margin_nm), 0.0)
        p["mfix"].value = np.where(alive, self.info.offset_torque_nm, 0.0)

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

    def _shaft_prediction(self, rotor_speed: float, z: np.ndarray, u_old: np.ndarray,
                          T: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``(tau0, P)``: predicted pump-shaft torque phasors at the current command and
        their sensitivity to it, (m, n_a) complex each (see class docstring). ``T``: the
        update's ``model_matrix(rotor_speed)`` when the caller has it (read only), else
        evaluated here.

        With ``tau_k = A_k z_k + B_k zoh_k u_k`` and ``z`` moving by ``T_hat Du``:
        ``tau0 = A z + B zoh u_old`` and ``P = A T_hat + B zoh``.
        """
        m, na = u_old.shape
        eye = self._eye
        if eye is None or eye.shape != (m, na, na):
            eye = self._eye = np.broadcast_to(np.eye(na), (m, na, na)).astype(complex)
            eye.flags.writeable = False  # shared by the updates (copied where returned)
        if self.shaft_model_used == "command":
            return u_old.copy(), eye.copy()
        w = abs(rotor_speed) if rotor_speed else 2 * math.pi * self.info.nominal_frequency_hz
        pd = self.info.plant_data
        model = pd.get("shaft_torque_model")
        # per rotor rate (a run's updates see a few measured rates, apart in the last
        # bits): the frequencies, the ZOH factor and the one-channel shaft coefficients
        # (the plant's model and the linear-model keys are fixed between resets), the
        # same numbers as evaluating them again
        key = (w, self.fs, model)
        kept = self._shaft_memo.get(key)
        if kept is None:
            f = self.orders * w / (2 * math.pi)
            kept = [f, zoh_factor(f, self.fs), None]
            if len(self._shaft_memo) >= 32:
                self._shaft_memo.clear()
            self._shaft_memo[key] = kept
        f, zoh = kept[0], kept[1]
        if T is None:
            T = self.model_matrix(rotor_speed)  # (m, n_s, n_a)
        if self.shaft_model_used == "speed":  # tau = T + I theta'', theta' measured
            inertia = float(pd["motor_inertia"])
            A = np.zeros((m, na, self.n_s), complex)
            for a in range(na):
                A[:, a, self._omega_idx[a]] = inertia * 1j * self.orders * w
            Bz = eye * zoh[:, None, None]
            tau0 = np.einsum("kas,ks->ka", A, z) + np.einsum("kab,kb->ka", Bz, u_old)
            P = np.einsum("kas,ksb->kab", A, T) + Bz
            return tau0, P
        if kept[2] is not None:
            A1, Bz1, A3, BzI, ones = kept[2]
        else:
            if model is not None:
                A, B = model(f)
                A, B = np.asarray(A, complex), np.asarray(B, complex)
                if A.ndim == 3:  # MIMO: A (m, n_a, n_s), B (m, n_a, n_a)
                    Bz = B * zoh[:, None, None]
                    tau0 = np.einsum("kas,ks->ka", A, z) + np.einsum("kab,kb->ka", Bz, u_old)
                    P = np.einsum("kas,ksb->kab", A, T) + Bz
                    return tau0, P
                A, B = A.reshape(-1), B.reshape(-1)  # what _shaft_coefficients returns
            else:
                A, B = self._shaft_coefficients(f)
            Bz = B * zoh
            A1, Bz1, A3, BzI = A[:, None], Bz[:, None], A[:, None, None], \
                Bz[:, None, None] * eye
            ones = np.ones((1, na, 1))
            kept[2] = (A1, Bz1, A3, BzI, ones)
        T0 = T[:, 0, :]  # (m, n_a), sensor 0
        tau0 = A1 * z[:, :1] + Bz1 * u_old
        P = A3 * T0[:, None, :] * ones + BzI
        if na > 1:  # one-channel form: each actuator's own column only
            P = P * eye
        return tau0, P

    def _update(self, t: float, rotor_speed: float, z: np.ndarray) -> None:
        T = self._path(rotor_speed, z)
        if T is None:
            self._apply_probe_and_limits()
            return
        # without identification _path returned model_matrix(rotor_speed) itself: the
        # shaft prediction reads it rather than evaluating it again (not written to)
        T_model = T if (self.t_identification is None
                        and self.secondary_path.identify is None) else None
        T = self._alive_path(T)
        p = self._p
        self._set_limit_parameters()
        W = self.W
        if self._sw is None or self._sw[0] is not W:  # sqrt of the weights, per W
            self._sw = (W, np.sqrt(np.diag(W)))
        sw = self._sw[1]
        if self.z_ref is None:  # the weighted size of the first error (objective ~ 1)
            self.z_ref = max(float(np.sqrt(np.sum(np.abs(z * sw[None, :]) ** 2))), 1e-12)
        zs = z * sw[None, :] / self.z_ref
        p["zr"].value, p["zi"].value = zs.real, zs.imag
        Ts = sw[None, :, None] * T / self.z_ref  # (m, n_s, n_a), weighted, normalised
        if self.backend == "clarabel":  # the per-order holders given at once
            p["Tr"].whole, p["Ti"].whole = Ts.real, Ts.imag
        else:
            for k in range(T.shape[0]):
                p["Tr"][k].value, p["Ti"][k].value = Ts[k].real, Ts[k].imag
        u_old, m_old = self.u_ctrl.copy(), self.offset.copy()
        p["uor"].value, p["uoi"].value = u_old.real, u_old.imag
        p["mold"].value = m_old
        tau0, P = self._shaft_prediction(rotor_speed, z, u_old, T_model)
        if not self.alive.all():
            tau0 = np.where(self.alive[None, :], tau0, 0.0)  # a lost motor's shaft runs free
        P = P * self.alive[None, :, None]
        if self.shaft_model_used == "speed":
            # margin for the prediction error of the measured-speed model (the phasors
            # are estimates; measured on the aw101_scale airframe: ~5 % of the shaft
            # torque amplitude), at least the fixed margin
            amp = np.abs(tau0).sum(axis=0)
            p["margin"].value = np.where(self.alive, np.maximum(self.shaft_margin_nm,
                                                                0.1 * amp), 0.0)
        self.tau0 = tau0
        p["t0r"].value, p["t0i"].value = tau0.real, tau0.imag
        if self.backend == "clarabel":
            p["Pr"].whole, p["Pi"].whole = P.real, P.imag
        else:
            for k in range(P.shape[0]):
                p["Pr"][k].value, p["Pi"][k].value = P[k].real, P[k].imag
        if len(self._stroke_idx):
            si = self._stroke_idx
            s0 = z[:, si] / self._stroke_lim
            p["s0r"].value, p["s0i"].value = s0.real, s0.imag
            if self.backend == "clarabel":
                Sa = T[:, si] / self._stroke_lim  # (m, n_stroke, n_a): each T[k][si]
                p["Sr"].whole, p["Si"].whole = Sa.real, Sa.imag
            else:
                for k in range(T.shape[0]):
                    Sk = T[k][si] / self._stroke_lim
                    p["Sr"][k].value, p["Si"][k].value = Sk.real, Sk.imag
        t0 = time.perf_counter()
        try:
            if self.backend == "clarabel":
                status = self._prob.solve()
            else:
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
            # (du is finite exactly where dr and di are: the conic form checks its
            # solution's (dr, di, mean) at once)
            finite = self._prob.solution_finite() if self.backend == "clarabel" else (
                np.isfinite(du).all() and np.isfinite(mean.value).all())
            if not finite:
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
        a_du = a * du
        u_new = u_old + a_du
        m_star = np.asarray(mean.value, float)
        m_new = m_old + a * (m_star - m_old)
        if self._stroke_slack is not None and self._stroke_slack.value is not None:
            self.stroke_slack_m = float(np.max(self._stroke_slack.value)) * self._stroke_lim
        if self.non_reversing:
            # smallest mean keeping the predicted shaft loaded at the relaxed command,
            # if the peak/RMS limits allow it
            tau_new = tau0 + a * np.einsum("kab,kb->ka", P, du)
            tau_sum = np.abs(tau_new).sum(axis=0)
            need = self._p["margin"].value + tau_sum
            cand = self.sign * np.minimum(np.maximum(self.sign * m_new, need), self.mean_limit)
            u_mag = np.abs(u_new)
            peak = np.abs(cand) + u_mag.sum(axis=0) \
                if self.peak_constraint_used == "worst_case" else self._peak_of(cand, u_new)
            peak_ok = peak <= self._p["peak"].value
            rms_ok = cand ** 2 + 0.5 * (u_mag ** 2).sum(axis=0) \
                <= self._p["rms"].value ** 2
            all_alive = bool(self.alive.all())
            m_new = np.where(peak_ok & rms_ok & self.alive, cand, m_new)
            if not all_alive:
                m_new = np.where(self.alive, m_new, 0.0)
            self.shaft_slack_nm = float(slack.value.max())
            margins = self.sign * m_new - tau_sum
            self.predicted_shaft_margin_nm = float(margins.min()) if all_alive else (
                float(margins[self.alive].min()) if self.alive.any() else 0.0)
        self.u_ctrl = u_new
        self.offset = m_new
        step = a_du.ravel()  # its 2-norm as np.linalg.norm computes it (same bits)
        self.last_update_norm = math.sqrt(step.real.dot(step.real) + step.imag.dot(step.imag))
        self._apply_probe_and_limits()
        self._log(t, status, fallback=False)

    def _peak_of(self, mean: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Peak per actuator [N m] in the form the problem constrains (worst case, or
        the largest sample scaled by sec(pi k_max / N))."""
        if self.peak_constraint_used == "worst_case":
            return np.abs(mean) + np.abs(u).sum(axis=0)
        kmax = float(self.orders.max())
        n_ph = int(16 * kmax)
        ph = 2 * math.pi * np.arange(n_ph) / n_ph
        y = mean[None, :] + np.real(np.exp(1j * np.outer(ph, self.orders)) @ u)
        return np.abs(y).max(axis=0) / math.cos(math.pi * kmax / n_ph)

    def _limit(self) -> None:
        """The base projection for the worst-case form; for the sampled peak the
        solution is feasible already, so only a solver-tolerance excess is scaled away
        (by convexity of ``s -> max_j |m + s h_j|`` the scaled peak is at most
        ``(1 - s) |m| + s P``)."""
        if self.peak_constraint_used == "worst_case":
            super()._limit()
            return
        peak_lim = self._p["peak"].value if self._p["peak"].value is not None \
            else np.full(self.n_a, self.info.torque_limit_nm)
        rms_lim = self._p["rms"].value if self._p["rms"].value is not None \
            else np.full(self.n_a, self.info.rms_torque_limit_nm)
        P = self._peak_of(self.offset, self.u)
        m0 = np.abs(self.offset)
        dyn = np.sqrt(0.5 * (np.abs(self.u) ** 2).sum(axis=0))
        active = False
        for a in range(self.n_a):
            s = 1.0
            if P[a] > peak_lim[a]:
                s = min(s, max(peak_lim[a] - m0[a], 0.0) / max(P[a] - m0[a], 1e-300))
            room = math.sqrt(max(rms_lim[a] ** 2 - self.offset[a] ** 2, 0.0))
            if dyn[a] > room:
                s = min(s, room / dyn[a])
            if s < 1.0:
                self.u[:, a] *= s * (1.0 - 1e-12)
                active = True
        self.limit_active = active

    def _update_offset(self) -> None:  # the mean is a decision variable, not a rule
        pass

    def _log(self, t: float, status: str, fallback: bool) -> None:
        mag = np.abs(self.u)
        worst = np.abs(self.offset) + mag.sum(axis=0)  # = _peak_of's worst-case form
        self.update_log.append({
            "t": t, "status": status, "fallback": fallback,
            "mean_nm": self.offset.copy(), "u": self.u.copy(),
            "peak_nm": worst.copy() if self.peak_constraint_used == "worst_case"
            else self._peak_of(self.offset, self.u),
            "worst_case_peak_nm": worst,
            "rms_nm": np.sqrt(self.offset ** 2 + 0.5 * (mag ** 2).sum(axis=0)),
            "shaft_slack_nm": self.shaft_slack_nm,
            "predicted_shaft_margin_nm": self.predicted_shaft_margin_nm,
            "solve_ms": self.solve_times_ms[-1] if self.solve_times_ms else 0.0,
            "alive": self.alive.copy(), "rms_limit_nm": self._p["rms"].value.copy(),
            "stroke_slack_m": self.stroke_slack_m,
        })

    def _on_fallback(self) -> None:
        super()._on_fallback()
        self.offset = np.full(self.n_a, self.info.offset_torque_nm)

    # -------------------------------------------------------------- reporting
    @property
    def problem(self) -> Any:
        """The problem solved at each update, declared once at ``reset`` and re-solved
        with new parameter values: the DPP ``cvxpy.Problem`` (``backend="cvxpy"``) or the
        :class:`controllers._qp_conic.ConicUpdate` (``"clarabel"``); None before
        ``reset``."""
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
        if len(self._stroke_idx):
            out["stroke_slack_m"] = self.stroke_slack_m
        return out

    def describe(self) -> dict[str, Any]:
        """Settings for result metadata."""
        out = super().describe()
        out.update({"non_reversing": self.non_reversing, "shaft_margin_nm": self.shaft_margin_nm,
                    "shaft_model": getattr(self, "shaft_model_used", self.shaft_model),
                    "change_limit_nm": self.change_limit_nm,
                    "mean_change_limit_nm": self.mean_change_limit_nm, "solver": self.solver,
                    "backend": self.backend,
                    "peak_constraint": getattr(self, "peak_constraint_used",
                                               self.peak_constraint)})
        return out

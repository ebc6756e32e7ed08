"""Private helpers of the multi-actuator harmonic controllers (four EHAs, M sensors).

* :func:`power_limited_rms_torque` -- the RMS torque bound per actuator that keeps the
  mean electrical power of a torque-controlled BLDC motor below a supply limit (the
  thesis's 750 W per strut, Appendix A).
* :func:`uniform_scale` -- one factor for every actuator and harmonic (HHC "scaled to the
  limit", the command direction kept).
* :func:`clipped_phasors` -- the harmonic content of a command clipped in the time domain
  (HHC "clipped": the amplifier saturates).
* :class:`ActuatorFailureDetector` -- a lost actuator (power failure, the thesis's "runs
  free": zero torque, the motor free to turn) found from the block-to-block innovation of
  the sensor phasors, isolated to one column of the T-matrix.

Phasor convention of :mod:`controllers`: a real signal ``Re{c e^{i k phi}}``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from acsr.memo import Memo, array_key

__all__ = ["power_limited_rms_torque", "uniform_scale", "clipped_phasors",
           "ActuatorFailureDetector", "command_peak_rms", "motor_speed_rms_bound",
           "power_rms_limits", "has_motor_constants", "CommandResponseModel",
           "ModelFailureDetector"]


def motor_speed_rms_bound(plant_data: Any, orders: np.ndarray, omega: float,
                          n_actuators: int) -> np.ndarray:
    """Upper bound on each motor's RMS speed [rad/s], shape (n_actuators,).

    From ``plant_data``: ``motor_speed_rms_bound`` [rad/s] (a number, an array per
    actuator, or a callable of the blade-passing frequency [Hz]) if published; else from
    the stroke limit: the pump turns the motor by ``A/D`` rad per metre of piston stroke
    (flow continuity with leakage and compressibility neglected, eq 4.1), so with the
    stroke within ``+-X`` [m] and its content at orders up to ``k_max`` of the
    blade-passing rate ``w``, ``omega_rms <= (A/D) k_max w X / sqrt(2)`` (keys
    ``gear_ratio`` or ``force_per_torque`` [rad/m], ``stroke_limit_m`` [m]); ``inf``
    without either.

    Parameters
    ----------
    plant_data : mapping
        ``ControllerInfo.plant_data``.
    orders : np.ndarray
        Controlled harmonic orders [-].
    omega : float
        Blade-passing rate [rad/s].
    n_actuators : int
        Number of actuators.
    """
    pd = plant_data or {}
    b = pd.get("motor_speed_rms_bound")
    if b is not None:
        v = b(omega / (2 * math.pi)) if callable(b) else b
        return np.broadcast_to(np.asarray(v, float), (n_actuators,)).copy()
    ratio = pd.get("gear_ratio", pd.get("force_per_torque"))  # A/D [rad/m] = [N/(N m)]
    if ratio is not None and "stroke_limit_m" in pd:
        v = (float(ratio) * float(np.max(orders)) * omega
             * float(pd["stroke_limit_m"]) / math.sqrt(2.0))
        return np.full(n_actuators, v)
    return np.full(n_actuators, math.inf)


def has_motor_constants(plant_data: Any) -> bool:
    """Whether ``plant_data`` has the winding resistance (``winding_resistance`` or
    ``resistance`` [ohm]) and ``torque_constant`` [N m/A]."""
    pd = plant_data or {}
    return "torque_constant" in pd and ("winding_resistance" in pd or "resistance" in pd)


def power_rms_limits(plant_data: Any, power_limit_w: float, speed_rms: np.ndarray
                     ) -> np.ndarray:
    """:func:`power_limited_rms_torque` per actuator [N m] with the motor constants of
    ``plant_data`` (``winding_resistance`` or ``resistance`` [ohm], ``torque_constant``
    [N m/A], optional ``back_emf_constant`` [V s/rad]) and the speed bounds
    ``speed_rms`` [rad/s]."""
    pd = plant_data
    r = float(pd["winding_resistance"] if "winding_resistance" in pd else pd["resistance"])
    ke = pd.get("back_emf_constant")
    return np.array([power_limited_rms_torque(
        power_limit_w, r, float(pd["torque_constant"]), float(o),
        None if ke is None else float(ke)) for o in np.atleast_1d(speed_rms)])


def power_limited_rms_torque(power_limit_w: float, resistance_ohm: float,
                             torque_constant: float, speed_rms: float,
                             back_emf_constant: float | None = None) -> float:
    """Largest RMS torque [N m] whose mean electrical power fits ``power_limit_w``.

    Derivation. In torque mode the current follows the command, ``i = T / K_t``
    (eq 4.17), and the winding voltage is ``V = K_e omega + L di/dt + R i`` (eq 4.16), so
    the electrical power is ``V i = R T^2 / K_t^2 + (K_e / K_t) omega T + L i di/dt``.
    Over a whole period the inductive term averages to zero, so the mean power is::

        P = (R / K_t^2) T_rms^2 + (K_e / K_t) mean(omega T)
          <= (R / K_t^2) T_rms^2 + (K_e / K_t) omega_rms T_rms      (Cauchy-Schwarz)

    (copper loss plus the mechanical power the motor delivers; no credit is taken for
    regeneration). ``P <= P_max`` therefore holds whenever ``T_rms <= tau_P`` with
    ``tau_P`` the positive root of ``a tau^2 + b tau - P_max = 0``, ``a = R / K_t^2``,
    ``b = (K_e / K_t) omega_rms``. The bound is a convex constraint on the command (a
    second-order cone on the torque phasors, the same form as the thermal RMS limit),
    linear in nothing but ``T_rms``; its only data is an upper bound on the motor-speed
    RMS ``omega_rms``.

    Parameters
    ----------
    power_limit_w : float
        Mean electrical power limit per actuator [W].
    resistance_ohm : float
        Winding resistance R [ohm].
    torque_constant : float
        K_t [N m/A].
    speed_rms : float
        Upper bound on the RMS motor speed [rad/s] (>= 0); ``inf`` (unknown) gives
        ``inf``.
    back_emf_constant : float or None
        K_e [V s/rad]; None: equal to K_t (SI motor constants).
    """
    a = resistance_ohm / torque_constant ** 2
    ke = torque_constant if back_emf_constant is None else back_emf_constant
    b = ke / torque_constant * max(float(speed_rms), 0.0)
    if not math.isfinite(b):
        # no bound on the speed: the power limit gives no torque bound (inf; the
        # controllers then enforce the thermal RMS limit only and report it)
        return math.inf
    if a <= 0:
        return power_limit_w / b if b > 0 else math.inf
    return (-b + math.sqrt(b * b + 4.0 * a * power_limit_w)) / (2.0 * a)


def command_peak_rms(offset: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Worst-case peak ``|offset| + sum_k |u_k|`` and RMS ``sqrt(offset^2 +
    sum_k |u_k|^2 / 2)`` per actuator [N m], each shape (n_a,)."""
    mag = np.abs(np.asarray(u, complex))
    off = np.asarray(offset, float)
    return np.abs(off) + mag.sum(axis=0), np.sqrt(off ** 2 + 0.5 * (mag ** 2).sum(axis=0))


def uniform_scale(offset: np.ndarray, u: np.ndarray, peak: np.ndarray,
                  rms: np.ndarray, orders: np.ndarray | None = None) -> float:
    """Largest factor ``s <= 1`` such that ``offset + s u`` meets every actuator's peak
    and RMS limit [-] (one factor for all actuators and harmonics).

    The RMS is exact (Parseval). The peak is the worst case ``|offset| + s sum_k |u_k|``
    without ``orders``; with them, the waveform's own peak over 64 k_max phases of the
    revolution, found by bisection on ``s`` (``max_j |m + s h_j|`` is convex in ``s``).

    Parameters
    ----------
    offset : np.ndarray
        Mean torque per actuator [N m], shape (n_a,) (kept).
    u : np.ndarray
        Harmonic phasors [N m], shape (m, n_a).
    peak, rms : np.ndarray
        Limits per actuator [N m], shape (n_a,) (or scalars).
    orders : np.ndarray or None
        Harmonic orders of ``u`` [-], for the waveform's peak.
    """
    u = np.asarray(u, complex)
    mag = np.abs(u)
    off = np.asarray(offset, float)
    S = mag.sum(axis=0)
    Q = 0.5 * (mag ** 2).sum(axis=0)
    peak = np.broadcast_to(np.asarray(peak, float), S.shape)
    rms = np.broadcast_to(np.asarray(rms, float), S.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        sp = np.where(S > 0, np.maximum(peak - np.abs(off), 0.0) / S, np.inf)
        sr = np.where(Q > 0, np.sqrt(np.maximum(rms ** 2 - off ** 2, 0.0) / Q), np.inf)
    s_rms = min(1.0, float(np.min(sr)))
    if orders is None:
        s = min(s_rms, float(np.min(sp)))
    else:
        o = np.asarray(orders, float)
        n_ph = int(64 * o.max())
        ph = 2 * math.pi * np.arange(n_ph) / n_ph
        h = np.real(np.exp(1j * np.outer(ph, o)) @ u)  # (N, n_a)

        def fits(x: float) -> bool:
            return bool(np.all(np.abs(off[None, :] + x * h).max(axis=0) <= peak))

        if fits(s_rms):
            s = s_rms
        else:
            lo, hi = 0.0, s_rms
            for _ in range(50):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if fits(mid) else (lo, mid)
            s = lo
    return max(s, 0.0) * (1.0 - 1e-12) if s < 1.0 else 1.0


def clipped_phasors(offset: np.ndarray, u: np.ndarray, orders: np.ndarray, limit: float,
                    n_points: int = 256) -> np.ndarray:
    """Harmonic phasors of ``clip(offset + sum_k Re{u_k e^{i k phi}}, -limit, limit)``
    at the orders ``orders`` [N m], shape (m, n_a) (one revolution, ``n_points`` samples).

    The clipped waveform is periodic in the revolution, so its Fourier coefficients at
    order ``k`` are exact up to aliasing of orders above ``n_points / 2``.
    """
    u = np.asarray(u, complex)
    orders = np.asarray(orders, float)
    phi = 2.0 * math.pi * np.arange(n_points) / n_points
    E = np.exp(1j * orders[:, None] * phi[None, :])  # (m, N)
    y = np.asarray(offset, float)[:, None] + np.real(u.T @ E)  # (n_a, N)
    y = np.clip(y, -limit, limit)
    # c_k = (2 / N) sum y e^{-i k phi}  (Re{c e^{i k phi}} convention)
    return (2.0 / n_points) * (np.conj(E) @ y.T)


class ActuatorFailureDetector:
    """Detects and isolates a lost actuator from the block-rate sensor phasors.

    At each block update the harmonic controller knows the sensor phasors ``z_n`` (all
    orders and sensors), those of the previous update ``z_{n-1}``, the commands held in
    the two blocks ``u_{n-1}, u_n`` and the T-matrix. With every actuator working the
    steady-state model ``z = d + T u`` predicts ``z_n = z_{n-1} + T (u_n - u_{n-1})``; the
    innovation ``r = z_n - z_{n-1} - T (u_n - u_{n-1})`` is small (estimator lag, model
    error). When actuator ``a`` stops delivering torque during the block its
    contribution vanishes: ``r = -T_a u_{n,a}`` (or the part ``-T_a (u_{n,a} -
    beta u_{n-1,a})`` of it for a loss part-way through, ``0 <= beta <= 1``). The test,
    a least-squares fit of ``r`` onto each single-actuator hypothesis ``h_a = -T_a
    u_{n,a}`` (weighted, all orders and sensors), declares actuator ``a`` lost when

    * the innovation is large: ``|r| > innovation_ratio |T u_n|`` (a fraction of the
      actuators' whole contribution is unexplained);
    * one hypothesis explains it: fitted coefficient ``c_a`` in ``[c_min, 1.5]`` and
      explained fraction ``1 - |r - c_a h_a|^2 / |r|^2 >= explained_min``;

    accumulated over consecutive flagged updates of the same ``a`` until the fitted
    coefficients sum to ``c_declare`` (a loss part-way through a block shows part of
    ``u_a`` in one update and the rest in the next, through the estimator's lag). Lost
    actuators are reported with the time of the first flagged update; they are not
    restored (a power failure needs a service). With M sensors and m orders the test
    compares vectors of ``m M`` complex entries, so a change of the disturbance (rotor
    speed, flight condition) does not look like one column of ``T`` by chance.

    Parameters
    ----------
    innovation_ratio : float
        Unexplained fraction of ``|T u|`` that counts as a jump [-].
    explained_min : float
        Fraction of ``|r|^2`` one column must explain [-].
    c_min : float
        Smallest fitted coefficient of a flagged update [-] (1 = the whole command of
        the actuator lost).
    c_declare : float
        Sum of the coefficients over consecutive flagged updates that declares the
        loss [-].
    min_updates : int
        Updates before the test starts (the first blocks of adaptation move every
        command a lot while the estimator lags) [-].
    """

    def __init__(self, innovation_ratio: float = 0.05, explained_min: float = 0.8,
                 c_min: float = 0.2, c_declare: float = 0.6, min_updates: int = 3) -> None:
        for name, v in (("innovation_ratio", innovation_ratio),
                        ("explained_min", explained_min), ("c_min", c_min),
                        ("c_declare", c_declare)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"ActuatorFailureDetector.{name} = {v!r} [-]: finite, > 0")
        if int(min_updates) != min_updates or min_updates < 0:
            raise ValueError(f"ActuatorFailureDetector.min_updates = {min_updates!r} [-]: "
                             "integer >= 0")
        self.innovation_ratio = float(innovation_ratio)
        self.explained_min = float(explained_min)
        self.c_min = float(c_min)
        self.c_declare = float(c_declare)
        self.min_updates = int(min_updates)
        self.reset(1)

    def reset(self, n_actuators: int) -> None:
        """Forget everything; all ``n_actuators`` working."""
        self.alive = np.ones(int(n_actuators), bool)
        self.failure_time_s = np.full(int(n_actuators), math.nan)
        self._prev: tuple[np.ndarray, np.ndarray] | None = None
        self._candidate = -1
        self._cum = 0.0
        self._first_t = math.nan
        self.n_checks = 0
        self.last: dict[str, Any] = {"innovation_ratio": 0.0, "candidate": -1,
                                     "coefficient": 0.0, "explained": 0.0}

    def observe(self, t: float, z: np.ndarray, u: np.ndarray, T: np.ndarray,
                weights: np.ndarray) -> int | None:
        """One update: sensor phasors ``z`` (m, n_s), the command phasors ``u`` (m, n_a)
        held while ``z`` was measured, the sampled T-matrix (m, n_s, n_a) and the sensor
        weights (n_s,). Returns the index of an actuator declared lost now, else None."""
        z = np.asarray(z, complex)
        u = np.asarray(u, complex)
        prev, self._prev = self._prev, (z.copy(), u.copy())
        self.n_checks += 1
        if prev is None or self.n_checks <= self.min_updates:
            return None
        z0, u0 = prev
        sw = np.sqrt(np.asarray(weights, float))[None, :]
        pred = np.einsum("ksa,ka->ks", T, (u - u0) * self.alive[None, :])
        r = ((z - z0 - pred) * sw).ravel()
        total = (np.einsum("ksa,ka->ks", T, u * self.alive[None, :]) * sw).ravel()
        rn, tn = float(np.vdot(r, r).real), float(np.vdot(total, total).real)
        ratio = math.sqrt(rn / tn) if tn > 0 else 0.0
        best, best_c, best_q = -1, 0.0, 0.0
        if rn > 0:
            for a in np.flatnonzero(self.alive):
                h = (-(T[:, :, a] * u[:, a][:, None]) * sw).ravel()
                hh = float(np.vdot(h, h).real)
                if hh <= 0:
                    continue
                c = float(np.vdot(h, r).real) / hh
                q = 1.0 - float(np.linalg.norm(r - c * h) ** 2) / rn
                if q > best_q:
                    best, best_c, best_q = int(a), c, q
        self.last = {"innovation_ratio": ratio, "candidate": best, "coefficient": best_c,
                     "explained": best_q}
        flagged = (ratio > self.innovation_ratio and best >= 0 and best_q >= self.explained_min
                   and self.c_min <= best_c <= 1.5)
        if not flagged:
            self._candidate, self._cum = -1, 0.0
            return None
        if best != self._candidate:
            self._candidate, self._cum, self._first_t = best, 0.0, t
        self._cum += best_c
        if self._cum < self.c_declare or int(self.alive.sum()) <= 1:
            return None
        self.alive[best] = False
        self.failure_time_s[best] = self._first_t
        self._candidate, self._cum = -1, 0.0
        self._prev = None  # the next block starts a new reference
        self.n_checks = 0
        return best


class CommandResponseModel:
    """The sensors' response to the controller's own commands, run beside the plant (the
    internal model of IMC), so that the controller can subtract it from the measurement.

    With a linear plant ``y = y_d + y_c``, ``y_c`` the response to the held command
    history and ``y_d`` that to the disturbance (hub loads, other path). The zero-order
    hold discretisation of the torque-to-sensor part of the plant's linear model,
    ``x_{k+1} = Phi x_k + Gamma u_k``, ``y_c,k = C x_k + D u_{k-1}`` (``Phi = e^{A dt}``,
    ``Gamma = int_0^dt e^{A s} ds B``), gives ``y_c`` at every sample exactly for the
    linear plant. The remainder ``y - y_c`` carries the disturbance alone: periodic, with
    none of the transients the controller's own updates excite. A block-rate controller
    estimates its phasors ``z_d`` and uses the steady-state error of its current command,
    ``z = z_d + T u``, instead of a measurement that, on a structure with lightly damped
    modes near the controlled orders (settling times of many revolutions), has not
    settled by the next update; the quasi-static update then no longer needs the plant to
    settle between updates. A change of the plant that the model does not know (a lost
    actuator, model error) shows in ``z_d``.

    Parameters
    ----------
    system : control.StateSpace
        Linear model with named inputs and outputs (``input_labels``,
        ``output_labels``), e.g. ``plant_data["linear_model"]()``.
    inputs, outputs : sequence of str
        The command inputs (actuator order) and the sensor outputs (measurement order).
    sample_rate_hz : float
        Hold rate [Hz].
    """

    def __init__(self, system: Any, inputs: Any, outputs: Any, sample_rate_hz: float) -> None:
        from scipy.linalg import expm

        ins, outs = list(system.input_labels), list(system.output_labels)
        missing = [n for n in inputs if n not in ins] + [n for n in outputs if n not in outs]
        if missing:
            raise ValueError(f"CommandResponseModel: signals {missing} not in the model "
                             f"(inputs {ins}, outputs {outs})")
        ii = [ins.index(n) for n in inputs]
        oo = [outs.index(n) for n in outputs]
        A = np.asarray(system.A, float)
        B = np.asarray(system.B, float)[:, ii]
        self.C = np.ascontiguousarray(np.asarray(system.C, float)[oo])
        self.D = np.ascontiguousarray(np.asarray(system.D, float)[np.ix_(oo, ii)])
        n, m = A.shape[0], B.shape[1]
        dt = 1.0 / float(sample_rate_hz)

        def zoh() -> tuple[np.ndarray, np.ndarray]:
            big = np.zeros((n + m, n + m))
            big[:n, :n], big[:n, n:] = A * dt, B * dt
            E = expm(big)
            return np.ascontiguousarray(E[:n, :n]), np.ascontiguousarray(E[:n, n:])

        self.Phi, self.Gamma = _ZOH_MEMO.get(array_key(A, B, dt), zoh)
        # the products of output / hold / residuals, one compiled arithmetic for all
        # three (so that a block of samples gives the per-sample calls' bits)
        self._ct = np.ascontiguousarray(self.C.T)
        self._dt = np.ascontiguousarray(self.D.T)
        self._phit = np.ascontiguousarray(self.Phi.T)
        self._gt = np.ascontiguousarray(self.Gamma.T)
        self.reset()

    def reset(self) -> None:
        """Zero state and command."""
        self.x = np.zeros(self.Phi.shape[0])
        self.u_prev = np.zeros(self.Gamma.shape[1])

    def output(self) -> np.ndarray:
        """``y_c`` at the current sample (before the new command)."""
        y = np.empty(self._ct.shape[1])
        _affine(self._ct, self._dt, self.x, self.u_prev, y)
        return y

    def hold(self, u: np.ndarray) -> None:
        """The command ``u`` is held over the next interval: advance one sample."""
        u = np.array(u, dtype=float)
        x = np.empty(self.x.shape[0])
        _affine(self._phit, self._gt, self.x, u, x)
        self.x = x
        self.u_prev = u

    def residuals(self, meas: np.ndarray, cmds: np.ndarray) -> tuple[np.ndarray, Any]:
        """What ``meas[k] - output()`` then ``hold(cmds[k])`` give for each sample of a
        block (the same bits, one compiled call): the residuals (n, n_s) and the model's
        ``(x, u_prev)`` before each sample and after the last; the model is left at the
        end of the block."""
        n = meas.shape[0]
        obs = np.empty((n, self._ct.shape[1]))
        xs = np.empty((n + 1, self.x.shape[0]))
        us = np.empty((n + 1, self.u_prev.shape[0]))
        _residuals(self._ct, self._dt, self._phit, self._gt, self.x, self.u_prev,
                   np.ascontiguousarray(meas, float), np.ascontiguousarray(cmds, float),
                   obs, xs, us)
        snaps = _Snapshots(self.x, self.u_prev, xs, us)
        self.x, self.u_prev = snaps[n]
        return obs, snaps


class _Snapshots:
    """The model's ``(x, u_prev)`` before sample ``k`` of a block, ``k = 0 .. n``
    (:meth:`CommandResponseModel.residuals`): ``[k]`` gives the start's own arrays for 0,
    else rows of the compiled call's ``xs``, ``us`` (made on request, not per sample)."""

    __slots__ = ("_x0", "_u0", "_xs", "_us")

    def __init__(self, x0: np.ndarray, u0: np.ndarray, xs: np.ndarray, us: np.ndarray
                 ) -> None:
        self._x0, self._u0, self._xs, self._us = x0, u0, xs, us

    def __len__(self) -> int:
        return self._xs.shape[0]

    def __getitem__(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        n = self._xs.shape[0]
        if k < 0:
            k += n
        if not 0 <= k < n:
            raise IndexError(f"snapshot {k} of {n}")
        if k == 0:
            return self._x0, self._u0
        return self._xs[k], self._us[k]


@njit(cache=True, error_model="numpy")
def _affine(at, bt, x, u, out):
    """``out = A x + B u`` from the transposed ``at`` (n_x, n_out), ``bt`` (n_u, n_out):
    a sum of columns in a fixed order (strict IEEE, no fast-math)."""
    m = out.shape[0]
    for i in range(m):
        out[i] = 0.0
    for j in range(x.shape[0]):
        xj = x[j]
        for i in range(m):
            out[i] += at[j, i] * xj
    for j in range(u.shape[0]):
        uj = u[j]
        for i in range(m):
            out[i] += bt[j, i] * uj


@njit(cache=True, error_model="numpy")
def _residuals(ct, dt, phit, gt, x0, u0, meas, cmds, obs, xs, us):
    """:meth:`CommandResponseModel.residuals`: per sample ``obs[k] = meas[k] - (C x_k +
    D u_{k-1})``, ``x_{k+1} = Phi x_k + Gamma u_k`` (``xs``, ``us`` the states and held
    commands, row 0 the start)."""
    xs[0] = x0
    us[0] = u0
    y = np.empty(ct.shape[1])
    for k in range(meas.shape[0]):
        _affine(ct, dt, xs[k], us[k], y)
        for i in range(y.shape[0]):
            obs[k, i] = meas[k, i] - y[i]
        _affine(phit, gt, xs[k], cmds[k], xs[k + 1])
        us[k + 1] = cmds[k]


#: CommandResponseModel's (Phi, Gamma) by (A, B, dt): a pure function of them; the runs of
#: a sweep or an experiment build the same model once per run
_ZOH_MEMO = Memo(16)
#: ModelFailureDetector._tables' results by (Phi, Gamma, C_w, size) (a pure function of
#: them; read-only arrays shared by the detectors of the same model; a few MB each)
_TABLES_MEMO: dict[tuple, tuple] = {}
_TABLES_MEMO_SIZE = 4


def _flush(a: np.ndarray) -> np.ndarray:
    """``a`` with its entries below 1e-150 in magnitude set to zero, in place: so that
    neither they nor their products with the other factors (model states, gains: all
    far above 1e-150) are subnormal numbers, each operation on which costs ~70x a normal
    one. What is dropped is below 1e-150 absolute."""
    a[np.abs(a) < 1e-150] = 0.0
    return a


class ModelFailureDetector:
    """Lost-actuator test in the time domain, on the residual of a
    :class:`CommandResponseModel` (used by the harmonic controllers when they run one).

    With the internal model the signal ``e = y - y_c`` is the disturbance response alone:
    periodic in the rotor phase. If actuator ``a`` stops delivering torque at ``tau``,
    ``e`` gains ``-r_a^tau``, the model's response to ``a``'s commands from ``tau`` on --
    including the transient of losing its mean torque and the ringing of every lightly
    damped mode, which no harmonic-phasor test can attribute. Over a window of the last
    ``window_revolutions`` revolutions the test removes the periodic part (least squares
    on the mean and orders 1-3 per sensor, the disturbance) from ``e`` and from each
    hypothesis ``r_a^tau`` (``tau`` at each revolution start in the window, ``a`` each
    working actuator), fits ``e_perp ~ -c r_perp`` and declares ``a`` lost when

    * ``c`` lies in ``[0.5, 1.5]`` (the whole torque lost, not part of it) and
    * the hypothesis explains ``explained_min`` of ``|e_perp|^2``, and
    * ``|e_perp|`` is at least ``significance`` of ``|r_a^tau|`` (a loss that matters).

    A linear plant matching the model gives ``e_perp = 0`` before a loss; unmodelled
    orders (> 3) and noise give an ``e_perp`` no single column explains. On detection the
    model's state is corrected by ``-x_a^tau`` (the plant never received those commands),
    so the residual returns to the disturbance alone.

    Parameters
    ----------
    model : CommandResponseModel
        The controller's internal model (its state is corrected on detection).
    weights : np.ndarray
        Sensor weights (n_s,); sensors with weight 0 are left out of the test.
    orders : np.ndarray
        Harmonic orders of the periodic part [-].
    window_revolutions : int
        Revolutions in the test window [rev].
    explained_min, significance : float
        Thresholds [-] (see above).
    """

    def __init__(self, model: CommandResponseModel, weights: np.ndarray, orders: np.ndarray,
                 window_revolutions: int = 4, explained_min: float = 0.9,
                 significance: float = 0.1) -> None:
        self.model = model
        w = np.asarray(weights, float)
        self._sel = np.flatnonzero(w > 0)
        self._sw = np.sqrt(w[self._sel])
        self.orders = np.asarray(orders, float)
        self.n_win = int(window_revolutions)
        self.explained_min = float(explained_min)
        self.significance = float(significance)
        n_a = model.Gamma.shape[1]
        self.alive = np.ones(n_a, bool)
        self.failure_time_s = np.full(n_a, math.nan)
        n = model.Phi.shape[0]
        # per (candidate start, actuator): the model state driven by that actuator's
        # commands since the candidate's start, as of the last catch-up (_catch_up)
        self._X = np.zeros((self.n_win, n_a, n))
        self._Csw = np.ascontiguousarray(model.C[self._sel] * self._sw[:, None])
        self._t_start = np.full(self.n_win, math.nan)
        self._rows: list[list[np.ndarray]] = [[] for _ in range(self.n_win)]
        # the window's residuals (weighted, selected sensors) and phases: rows 0 .. _ne-1
        self._eb = np.empty((256, len(self._sel)))
        self._phb = np.empty(256)
        self._ne = 0
        # the periodic part's regressors (1, cos k phi, sin k phi) of rows 0 .. _np - 1,
        # computed once per sample at the first test that needs them (_regressors)
        self._pb = np.empty((256, 1 + 2 * len(self.orders)))
        self._np = 0
        self._rev_len: list[int] = []
        # the samples and held commands since the last catch-up, in call order: a row
        # request (a sample) is the number of commands held before it; the commands are
        # kept as blocks of rows (n, n_a), _n_held of them in all
        self._held: list[np.ndarray] = []
        self._n_held = 0
        self._row_at: list[int] = []
        # powers of Phi and their products with C and Gamma (_tables), grown on demand
        self._pow = [np.eye(n)]
        self._cpow = [self._Csw]
        self._cp = self._Csw[None]  # the C_w Phi^k stacked
        self._pgt = np.zeros((n_a, n, 0))  # Phi^k Gamma[:, a], k < len(self._pow) - 1
        self._cg = np.zeros((0, len(self._sel), n_a))  # C_w Phi^k Gamma
        self._src: tuple[Any, Any] = (None, None)  # the last Toeplitz index (_segment)
        self.last: dict[str, Any] = {"candidate": -1, "coefficient": 0.0, "explained": 0.0,
                                     "significance": 0.0}

    def sample(self, phase: float, e: np.ndarray) -> None:
        """Record the residual ``e = y - y_c`` (n_s,) at the rotor phase [rad] of this
        sample; every hypothesis' response at this sample is computed at the next
        revolution or test (:meth:`_catch_up`)."""
        k = self._ne
        self._room(1)
        np.multiply(e[self._sel], self._sw, out=self._eb[k])
        self._phb[k] = phase
        self._ne = k + 1
        self._row_at.append(self._n_held)

    def hold(self, u: np.ndarray) -> None:
        """The command ``u`` is held over the next interval (after the model's hold);
        the hypotheses' states advance at the next revolution or test."""
        self._held.append(np.array(u, dtype=float).reshape(1, -1))
        self._n_held += 1

    def samples(self, phases: np.ndarray, es: np.ndarray, us: np.ndarray) -> None:
        """``sample(phases[j], es[j])`` then ``hold(us[j])`` for each row ``j`` of a
        block (n,), (n, n_s), (n, n_a), the same state (the block stepper's samples)."""
        n = int(phases.shape[0])
        if n == 0:
            return
        k = self._ne
        self._room(n)
        np.multiply(es[:, self._sel], self._sw[None, :], out=self._eb[k:k + n])
        self._phb[k:k + n] = phases
        self._ne = k + n
        self._row_at.extend(range(self._n_held, self._n_held + n))
        self._held.append(np.array(us, dtype=float).reshape(n, -1))
        self._n_held += n

    def _room(self, n: int) -> None:
        """Grow the window's buffers (doubling) so that ``n`` more rows fit."""
        while self._ne + n > self._eb.shape[0]:
            self._eb = np.concatenate([self._eb, np.empty_like(self._eb)])
            self._phb = np.concatenate([self._phb, np.empty_like(self._phb)])
            self._pb = np.concatenate([self._pb, np.empty_like(self._pb)])

    def _regressors(self) -> np.ndarray:
        """The window's periodic regressors (N, 1 + 2 m): rows ``1, cos k phi, sin k phi``
        per sample (each row computed once, at the first test after its sample)."""
        lo, hi = self._np, self._ne
        if hi > lo:
            ph = self._phb[lo:hi]
            pb = self._pb
            pb[lo:hi, 0] = 1.0
            for i, k in enumerate(self.orders):
                pb[lo:hi, 1 + 2 * i] = np.cos(k * ph)
                pb[lo:hi, 2 + 2 * i] = np.sin(k * ph)
            self._np = hi
        return self._pb[:hi]

    def _tables(self, m: int) -> None:
        """``Phi^k``, ``C_w Phi^k`` (``C_w`` the weighted selected sensor rows) and
        ``Phi^k Gamma``, ``C_w Phi^k Gamma`` for ``k <= m``."""
        phi, gam = self.model.Phi, self.model.Gamma
        if len(self._pow) > m:
            return
        m = min(256, m + 16)  # grown in steps of 16 (segments are about a revolution)
        # (the tables are those of the recursion from Phi^0 whatever the detector grew
        # before: kept by model and size for the next detector of the same model)
        key = array_key(phi, gam, self._Csw, m)
        hit = _TABLES_MEMO.get(key)
        if hit is not None:
            self._pow, self._cpow = list(hit[0]), list(hit[1])
            self._cp, self._pgt, self._cg = hit[2:]
            return
        while len(self._pow) <= m:
            # (the fast modes of Phi^k decay below the normal range within tens of
            # samples: flushed to zero, _flush)
            self._pow.append(_flush(phi @ self._pow[-1]))
            self._cpow.append(_flush(self._Csw @ self._pow[-1]))
        self._cp = np.ascontiguousarray(np.asarray(self._cpow))  # (k, S, nx)
        self._pgt = _flush(np.ascontiguousarray(  # (n_a, nx, k - 1): Phi^k Gamma[:, a]
            np.asarray([p @ gam for p in self._pow[:-1]]).transpose(2, 1, 0)))
        self._cg = _flush(np.asarray([c @ gam for c in self._cpow[:-1]]))  # (k - 1, S, n_a)
        for a in self._pow + self._cpow + [self._cp, self._pgt, self._cg]:
            a.flags.writeable = False  # shared through the memo
        if len(_TABLES_MEMO) >= _TABLES_MEMO_SIZE:
            _TABLES_MEMO.clear()
        _TABLES_MEMO[key] = (tuple(self._pow), tuple(self._cpow), self._cp, self._pgt,
                             self._cg)

    def _catch_up(self) -> None:
        """Bring the hypotheses up to the last call: what ``sample`` / ``hold`` did per
        sample in the recursive form (``x_a <- Phi x_a + Gamma[:, a] u_a`` for every
        candidate and actuator, the response ``C_w x_a`` at each sample), here once per
        revolution from the stored commands, in closed form: after ``m`` held commands
        from ``X0``, ``x(m) = Phi^m x0 + sum_k Phi^(m-1-k) Gamma[:, a] u_a(k)``. The
        candidates share the forced part (every candidate receives every command; one
        not yet started is zeroed when it starts). Equal to the recursion to rounding
        (~1e-13 relative; the recursion is the same sum in another order). Long stretches
        go in chunks of at most 256 commands."""
        held, rows_at = self._held, self._row_at
        if not held and not rows_at:
            return
        self._held, self._row_at, self._n_held = [], [], 0
        U = (np.concatenate(held) if held else np.zeros((0, self._X.shape[1])))
        live = [j for j in range(self.n_win) if math.isfinite(self._t_start[j])]
        ri = 0
        k0 = 0
        n_tot = U.shape[0]
        while True:
            k1 = min(n_tot, k0 + 256)
            # the rows requested after k0 .. k1 holds (k1 included only at the very end)
            lo = ri
            while ri < len(rows_at) and (rows_at[ri] < k1 or (k1 == n_tot
                                                             and rows_at[ri] == k1)):
                ri += 1
            self._segment(U[k0:k1], [r - k0 for r in rows_at[lo:ri]], live)
            k0 = k1
            if k0 >= n_tot:
                break

    def _segment(self, U: np.ndarray, ms: list[int], live: list[int]) -> None:
        """Rows after ``ms`` of the commands ``U`` (n, n_a) held from the current
        ``_X``, then ``_X`` advanced by all of them (:meth:`_catch_up`)."""
        n, n_a = U.shape
        top = max([n] + ms)
        self._tables(top)
        nw, _, nx = self._X.shape
        X0 = self._X.reshape(nw * n_a, nx)
        if ms and live:
            # free responses C_w Phi^m x0, all rows in one product
            # (32 rows per product: OpenBLAS runs a product above ~2.6e5 multiply-adds
            # on threads, which on a shared two-core machine costs ~30x its arithmetic)
            ns = self._Csw.shape[0]
            mi = np.asarray(ms)
            Rf = np.empty((len(ms), ns, nw * n_a))
            # (the rows of a revolution are consecutive: a slice of the table, no copy)
            run = bool(mi[-1] - mi[0] == len(ms) - 1 and np.all(np.diff(mi) == 1))
            for c0 in range(0, len(ms), 32):
                sl = slice(c0, min(len(ms), c0 + 32))
                blk = (self._cp[mi[c0]:mi[sl.stop - 1] + 1] if run
                       else self._cp[mi[sl]])  # (rows, S, nx)
                Rf[sl] = (blk.reshape(-1, nx) @ X0.T).reshape(blk.shape[0], ns, -1)
            R = Rf.transpose(2, 0, 1).reshape(nw, n_a, len(ms), ns)
            # forced responses (shared by the candidates): F(m) = sum_{k<m} C_w
            # Phi^(m-1-k) Gamma[:, a] u_a(k), a causal convolution per sensor and actuator
            mm = np.asarray(ms)
            if n and mm.max() > 0:
                # lower-triangular Toeplitz of the commands: row i, lag l -> u(m_i - 1 - l)
                # (zero for m_i - 1 - l < 0: the commands padded with n zeros in front)
                key = (n, mm.tobytes())
                if self._src[0] != key:
                    self._src = (key, n + mm[:, None] - 1 - np.arange(n)[None, :])
                src = self._src[1]
                zu = np.concatenate([np.zeros((n, n_a)), U]).T  # (n_a, 2n)
                for a in range(n_a):
                    tu = zu[a][src]  # (nr, n)
                    R[:, a] += (tu @ self._cg[:n, :, a])[None]  # (nr, S)
            for j in live:  # one block of rows (n_rows, n_a, S) per candidate
                self._rows[j].append(R[j].transpose(1, 0, 2))
        if n:
            # x(n) = Phi^n x0 + sum_k Phi^(n-1-k) Gamma[:, a] u_a(k)
            forced = np.empty((n_a, nx))
            ur = U[::-1]
            for a in range(n_a):
                forced[a] = self._pgt[a, :, :n] @ ur[:, a]
            Xn = X0 @ self._pow[n].T + np.tile(forced, (nw, 1))
            self._X = _flush(Xn).reshape(nw, n_a, nx)

    def revolution(self, t: float) -> None:
        """A revolution starts at ``t`` [s]: a new candidate fault time; the window keeps
        the last ``window_revolutions`` revolutions."""
        self._catch_up()
        self._rev_len.append(self._ne)
        if len(self._rev_len) > self.n_win:
            drop = self._rev_len[0]
            keep = self._ne - drop
            self._eb[:keep] = self._eb[drop:self._ne].copy()
            self._phb[:keep] = self._phb[drop:self._ne].copy()
            done = max(0, self._np - drop)  # regressor rows already computed
            self._pb[:done] = self._pb[drop:drop + done].copy()
            self._np = done
            self._ne = keep
            self._rev_len = [v - drop for v in self._rev_len[1:]]
        # the oldest candidate is replaced by one starting now
        j = int(np.argmin(np.where(np.isfinite(self._t_start), self._t_start, -np.inf)))
        self._X[j] = 0.0
        self._t_start[j] = t
        self._rows[j] = []

    def test(self) -> int | None:
        """Run the test over the window; returns the actuator declared lost, or None."""
        self._catch_up()
        if len(self._rev_len) < self.n_win or not self.alive.any():
            return None
        E = self._eb[:self._ne]  # (N, S)
        N = E.shape[0]
        P = self._regressors()
        Q, _ = np.linalg.qr(P)

        def perp(Y: np.ndarray) -> np.ndarray:
            return Y - Q @ (Q.T @ Y)

        Ep = perp(E)
        ee = float(np.sum(Ep ** 2))
        best = (-1, 0.0, 0.0, 0.0, -1)
        if ee > 0:
            # every started candidate and live actuator at once (the first best in the
            # order candidate, actuator, as a loop over them would find it)
            alive = np.flatnonzero(self.alive)
            cand = [j for j in range(self.n_win)
                    if self._rows[j] and math.isfinite(self._t_start[j])]
            if cand and alive.size:
                S = Ep.shape[1]
                na = alive.size
                cs = np.zeros((len(cand), na))
                qs = np.full((len(cand), na), -np.inf)
                every = na == self.alive.size
                Rs = []
                for i, j in enumerate(cand):
                    R = np.zeros((N, na, S))  # zero before the candidate's start
                    end = N  # the candidate's rows, newest last, into R's last rows
                    for blk in reversed(self._rows[j]):
                        take = min(end, blk.shape[0])
                        part = blk[blk.shape[0] - take:]
                        R[end - take:end] = part if every else part[:, alive]
                        end -= take
                        if end == 0:
                            break
                    Rs.append(R)
                    Y = R.reshape(N, na * S)  # (products below OpenBLAS's threading size)
                    Rp = (Y - Q @ (Q.T @ Y)).reshape(N, na, S)
                    # one contiguous row (N S) per actuator: the sums run along rows
                    Rpa = Rp.transpose(1, 0, 2).reshape(na, N * S)
                    Epf = Ep.reshape(N * S)
                    rr = np.sum(Rpa * Rpa, axis=1)
                    ok = rr > 0
                    c = -np.sum(Rpa * Epf[None, :], axis=1) / np.where(ok, rr, 1.0)
                    res = Epf[None, :] + c[:, None] * Rpa
                    qs[i] = np.where(ok, 1.0 - np.sum(res * res, axis=1) / ee, -np.inf)
                    cs[i] = c
                k = int(np.argmax(qs))
                ic, ia = divmod(k, na)
                if qs[ic, ia] > 0.0:
                    # |r_a^tau|^2 of the best hypothesis alone (the row sum as over all)
                    ra = np.ascontiguousarray(Rs[ic][:, ia, :]).reshape(1, N * S)
                    tot = float(np.sum(ra * ra, axis=1)[0])
                    best = (int(alive[ia]), float(cs[ic, ia]), float(qs[ic, ia]),
                            math.sqrt(ee / tot), cand[ic])
        a, c, q, sig, j = best
        self.last = {"candidate": a, "coefficient": c, "explained": q, "significance": sig}
        if a < 0 or not (0.5 <= c <= 1.5 and q >= self.explained_min
                         and sig >= self.significance) or int(self.alive.sum()) <= 1:
            return None
        self.alive[a] = False
        self.failure_time_s[a] = self._t_start[j]
        self.model.x = self.model.x - self._X[j, a]  # the plant never got those commands
        return a

"""A linear Resonant EHA model (:class:`~plants.linear.SingleDOF` or
:class:`~plants.linear.ZeroDOF`) wrapped as a sampled-data :class:`acsr.protocols.Plant`.

Integration is exact: over one sample the motor torque is held (ZOH) and each drive order
is a harmonic oscillator ``(a sin phi_k, a cos phi_k)`` whose frequency is fixed, so the
rotor (eq 4.10) plus the oscillators plus the held torque form one autonomous linear
system ``z' = M z`` with ``z(t0 + dt) = expm(M dt) z(t0)``. ``expm(M dt)`` depends only on
(blade-passing rate, harmonic orders, dt), not on the amplitudes (they scale the
oscillator's initial state), and is cached. ``advance_many`` evaluates the drive for all
samples at once and solves the rotor recurrence ``x_{k+1} = Phi x_k + g_k`` per
eigen-mode with a linear filter (exact up to round-off), so passive runs are fast.

The plant is displacement-driven: a drive with non-zero ``force_amplitudes`` is refused.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Any

import numpy as np
from scipy.linalg import expm

from acsr.errors import SimulationError
from acsr.metrics import scaled_baseline_damping
from acsr.params import check_value
from acsr.protocols import Drive
from plants.linear import SingleDOF, ZeroDOF

__all__ = ["LinearPlant"]

_CACHE_SIZE = 4096


class LinearPlant:
    """Sampled-data plant of a linear Resonant EHA model, driven by gearbox displacement.

    Parameters
    ----------
    model : SingleDOF or ZeroDOF
        The linear model. A :class:`~plants.linear.SingleDOF` has the rotor dynamics of
        eq 4.10 (states theta, omega). A :class:`~plants.linear.ZeroDOF` has no state of
        its own: the rotor is locked to the piston (theta = (A/D) x, eq 4.1) and the
        force is eq 4.4; the states returned are then that kinematic rotor angle and
        speed.
    name : str, optional
        Name used in results and error messages.
    peak_torque, continuous_torque : float, optional
        The motor's peak and continuous (RMS) torque [N m], published as the loop's
        torque limits (``torque_limit_nm`` / ``rms_torque_limit_nm``). The lumped models
        carry no motor ratings (eq 4.1-4.14): without them the loop falls back to the
        Table 5.2 rig's 6 / 2.1 N m and says so (``acsr.loop.plant_limits``).
        :meth:`from_params` takes them from an :class:`acsr.params.EHAParams`.

    The baseline strut of eq 6.1 (the metrics' ``*_vs_baseline``) is the model's own
    strut, stiffness ``model.strut_stiffness``, damping
    :func:`acsr.metrics.scaled_baseline_damping` (as for :class:`plants.ResonantEHA`).

    Attributes
    ----------
    input_names : tuple of str
        ``("T",)``: motor torque command [N m], held over the sample.
    output_names : tuple of str
        ``F_net`` [N] (eq 4.8, which includes c1 x_dot, or eq 4.4), ``theta_m`` [rad],
        ``omega_m`` [rad/s], ``x`` [m], ``x_dot`` [m/s], ``torque`` [N m]; sampled at
        the end of each interval.
    sensor_names : tuple of str
        ``("F_net",)``.
    state_names : tuple of str
        ``("theta", "omega")`` [rad, rad/s].

    Notes
    -----
    Sign conventions are those of :mod:`plants.linear`: positive torque adds
    ``+(A/D) T`` (low-pass filtered by the hydraulic spring for the single-DOF model) to
    the fuselage force.
    """

    input_names = ("T",)
    output_names = ("F_net", "theta_m", "omega_m", "x", "x_dot", "torque")
    output_units = {"F_net": "N", "theta_m": "rad", "omega_m": "rad/s", "x": "m",
                    "x_dot": "m/s", "torque": "N m"}
    sensor_names = ("F_net",)
    state_names = ("theta", "omega")

    def __init__(self, model: SingleDOF | ZeroDOF, name: str | None = None, *,
                 peak_torque: float | None = None,
                 continuous_torque: float | None = None) -> None:
        if not isinstance(model, (SingleDOF, ZeroDOF)):
            raise ValueError(
                f"model must be a plants.SingleDOF or plants.ZeroDOF, got {type(model).__name__}")
        self.peak_torque = None if peak_torque is None else check_value(
            "LinearPlant.peak_torque", peak_torque, "N m")
        self.continuous_torque = None if continuous_torque is None else check_value(
            "LinearPlant.continuous_torque", continuous_torque, "N m")
        if (self.peak_torque is not None and self.continuous_torque is not None
                and self.continuous_torque > self.peak_torque):
            raise ValueError(f"LinearPlant.continuous_torque = {self.continuous_torque} N m "
                             f"exceeds peak_torque = {self.peak_torque} N m")
        self.model = model
        self.name = name or f"linear_{'single' if isinstance(model, SingleDOF) else 'zero'}_dof"
        self._single = isinstance(model, SingleDOF)
        self._n = model.gear_ratio
        self._cache: OrderedDict[tuple, np.ndarray] = OrderedDict()

    @classmethod
    def from_params(cls, params: Any, single_dof: bool = True, name: str | None = None,
                    bulk_modulus: float | None = None) -> "LinearPlant":
        """The linear model of an :class:`acsr.params.EHAParams` device
        (``params.linear()``: no friction or leakage terms) with its motor's peak and
        continuous torque as the limits; ``single_dof=False`` for the zero-DOF model
        (its damping is then 0: ``EHAParams.linear`` sets none)."""
        lin = params.linear(bulk_modulus)
        model = SingleDOF.from_params(lin) if single_dof else ZeroDOF.from_params(lin)
        return cls(model, name, peak_torque=params.motor.peak_torque,
                   continuous_torque=params.motor.continuous_torque)

    # -- protocol ----------------------------------------------------------------------
    def reset(self, scenario: Any = None) -> np.ndarray:
        """Return the zero state ``(theta, omega) = (0, 0)`` [rad, rad/s].

        ``scenario`` is accepted for the protocol and not inspected.
        """
        self._cache.clear()
        return np.zeros(2)

    def controller_info_data(self) -> dict[str, Any]:
        """Model knowledge for controllers.

        Returns
        -------
        dict
            ``secondary_path``: callable, frequencies [Hz] shape (m,) -> complex
            F_net/T [N/(N m)] shape (m, 1, 1), from ``model.force_per_torque()``;
            ``torque_to_null_force``: callable, frequencies [Hz] (m,) -> complex T/X
            [N m/m] (m,); ``passive_force``: callable, [Hz] -> complex F/X [N/m] (m,);
            ``motor_inertia`` [kg m^2]; ``gear_ratio`` A/D [rad/m];
            ``hydraulic_stiffness`` k2 [N m/rad] (inf for a zero-DOF model);
            ``model``: repr of the model; ``baseline_stiffness_n_per_m`` (the model's
            strut) and ``baseline_damping_n_s_per_m`` of eq 6.1's baseline strut;
            ``torque_limit_nm`` / ``rms_torque_limit_nm`` when the motor's ratings were
            given.
        """
        model = self.model
        k = float(model.strut_stiffness)
        limits: dict[str, Any] = {"baseline_stiffness_n_per_m": k,
                                  "baseline_damping_n_s_per_m": scaled_baseline_damping(k)}
        if self.peak_torque is not None:
            limits["torque_limit_nm"] = self.peak_torque
        if self.continuous_torque is not None:
            limits["rms_torque_limit_nm"] = self.continuous_torque

        def secondary_path(frequency_hz: np.ndarray) -> np.ndarray:
            f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
            return model.force_per_torque_response(f).reshape(-1, 1, 1)

        return {
            "secondary_path": secondary_path,
            "torque_to_null_force": model.torque_response,
            "passive_force": model.passive_force_response,
            "motor_inertia": model.inertia,
            "gear_ratio": self._n,
            "hydraulic_stiffness": (model.hydraulic_stiffness if self._single else math.inf),
            "model": repr(model),
            **limits,
        }

    def advance(self, state: np.ndarray, t0: float, dt: float, command: np.ndarray,
                drive: Drive) -> tuple[np.ndarray, np.ndarray]:
        """Integrate one sample interval exactly.

        Parameters
        ----------
        state : np.ndarray
            ``(theta, omega)`` at ``t0`` [rad, rad/s], shape (2,).
        t0 : float
            Start time [s].
        dt : float
            Interval [s], > 0.
        command : np.ndarray
            Motor torque [N m], shape (1,), held over the interval.
        drive : Drive
            Gearbox displacement over the interval (see :mod:`acsr.protocols`).

        Returns
        -------
        state : np.ndarray
            ``(theta, omega)`` at ``t0 + dt``.
        outputs : np.ndarray
            Values of ``output_names`` at ``t0 + dt``, shape (6,).

        Raises
        ------
        ValueError
            For a bad state, interval, command or drive (before any work).
        acsr.SimulationError
            If the result is not finite (names the time and the state).
        """
        x0 = self._check_state(state)
        dt = self._check_dt(dt)
        torque = self._check_command(command)
        orders, amps, phases = self._check_drive(drive)
        return self._step(x0, float(t0), dt, torque, float(drive.phase0), float(drive.omega),
                          orders, amps, phases)

    def advance_many(self, state: np.ndarray, t0: float, dt: float, commands: np.ndarray,
                     phase0: np.ndarray, omega: np.ndarray, orders: np.ndarray,
                     amplitudes: np.ndarray, phases: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Run ``n`` samples open loop (see :mod:`acsr.protocols`).

        Parameters
        ----------
        state : np.ndarray
            Initial ``(theta, omega)`` [rad, rad/s].
        t0 : float
            Start time [s].
        dt : float
            Sample interval [s].
        commands : np.ndarray
            Torques [N m], shape (n, 1).
        phase0, omega : np.ndarray
            Blade-passing phase at each sample start [rad] and rate [rad/s], shape (n,).
        orders, amplitudes, phases : np.ndarray
            Drive harmonics (orders [-], amplitudes [m], phases [rad]), shape (k,).

        Returns
        -------
        state : np.ndarray
            Final state, shape (2,).
        outputs : np.ndarray
            Outputs at the end of each sample, shape (n, 6).
        """
        x = self._check_state(state)
        dt = self._check_dt(dt)
        cmds = np.asarray(commands, dtype=float).reshape(-1)
        ph0 = np.asarray(phase0, dtype=float).reshape(-1)
        om = np.asarray(omega, dtype=float).reshape(-1)
        if not (cmds.shape == ph0.shape == om.shape):
            raise ValueError(
                f"commands {cmds.shape}, phase0 {ph0.shape} and omega {om.shape} must have "
                "the same length n")
        if not (np.all(np.isfinite(cmds)) and np.all(np.isfinite(ph0)) and np.all(np.isfinite(om))):
            raise ValueError("commands [N m], phase0 [rad] and omega [rad/s] must be finite")
        if np.any(om < 0):
            raise ValueError(f"omega must be >= 0 rad/s, got min {om.min()} rad/s")
        orders, amps, phs = self._check_drive(Drive(0.0, 0.0, orders, amplitudes, phases))
        n = cmds.size
        if n == 0:
            return x, np.empty((0, len(self.output_names)))
        # drive at the end of each sample (analytic)
        end = orders[None, :] * (ph0 + om * dt)[:, None] + phs[None, :]
        wk = orders[None, :] * om[:, None]
        s_end = amps * np.sin(end)
        xs_in = s_end.sum(axis=1)
        xd_in = (wk * amps * np.cos(end)).sum(axis=1)
        m = self.model
        if not self._single:
            xdd = (-wk * wk * s_end).sum(axis=1)
            theta, omega_m = self._n * xs_in, self._n * xd_in  # eq 4.1
            # eq 4.4
            f = (m.equivalent_mass * xdd + m.damping * xd_in + m.strut_stiffness * xs_in
                 + self._n * cmds)
        else:
            theta, omega_m = self._rotor_many(x, dt, cmds, ph0, om, orders, amps, phs)
            # eq 4.8
            f = (m.linear_damping * xd_in + m.strut_stiffness * xs_in
                 + self._n * m.hydraulic_stiffness * (self._n * xs_in - theta))
        out = np.column_stack([f, theta, omega_m, xs_in, xd_in, cmds])
        bad = ~np.isfinite(out).all(axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            self._raise_non_finite(t0 + (i + 1) * dt, out[i])
        return out[-1, 1:3].copy(), out

    def _rotor_many(self, x0, dt, cmds, ph0, om, orders, amps, phs):
        """Rotor states at the end of each of n samples, by the exact recurrence
        x_{k+1} = Phi_r x_k + g_k, solved per eigen-mode with a linear filter."""
        n = cmds.size
        start = orders[None, :] * ph0[:, None] + phs[None, :]
        s0 = amps * np.sin(start)
        c0 = amps * np.cos(start)
        g = np.empty((n, 2))
        uniq, inverse = np.unique(om, return_inverse=True)
        phi = None
        for j, w in enumerate(uniq):
            phi = self._transition(float(w), orders, dt)
            sel = inverse == j
            g[sel] = (s0[sel] @ phi[:, 2:-1:2].T + c0[sel] @ phi[:, 3:-1:2].T
                      + cmds[sel, None] * phi[:, -1])
        phi_r = phi[:, :2]  # rotor block: independent of omega
        lam, vec = np.linalg.eig(phi_r)
        if np.linalg.cond(vec) < 1e8 and abs(lam[0] - lam[1]) > 1e-9:
            from scipy.signal import lfilter

            inv = np.linalg.inv(vec)
            b = g @ inv.T  # modal inputs, (n, 2)
            z0 = inv @ x0
            modes = np.empty((n, 2), dtype=complex)
            for i in range(2):
                modes[:, i] = lfilter([1.0], [1.0, -lam[i]], b[:, i], zi=[lam[i] * z0[i]])[0]
            xs = (modes @ vec.T).real
        else:  # repeated eigenvalues (critically damped): plain recurrence
            xs = np.empty((n, 2))
            state = x0.copy()
            for k in range(n):
                state = phi_r @ state + g[k]
                xs[k] = state
        return xs[:, 0], xs[:, 1]

    def _raise_non_finite(self, t: float, row: np.ndarray) -> None:
        signals = {"theta": float(row[1]), "omega": float(row[2]),
                   **dict(zip(self.output_names, row.tolist()))}
        raise SimulationError(
            f"{self.name}: non-finite result at t = {t:.6g} s, state (theta, omega) = "
            f"{[signals['theta'], signals['omega']]} [rad, rad/s], outputs {signals}", t, signals)

    # -- internals ---------------------------------------------------------------------
    def _transition(self, omega: float, orders: np.ndarray, dt: float) -> np.ndarray:
        """Top two rows of expm(M dt) for z = (theta, omega, s_1, c_1, ..., T) [cached]."""
        key = (omega, dt, orders.tobytes())
        phi = self._cache.get(key)
        if phi is not None:
            self._cache.move_to_end(key)
            return phi
        m = self.model
        k = orders.size
        size = 3 + 2 * k
        a = np.zeros((size, size))
        w = orders * omega
        for j in range(k):  # d/dt (s, c) = w (c, -s)
            a[2 + 2 * j, 3 + 2 * j] = w[j]
            a[3 + 2 * j, 2 + 2 * j] = -w[j]
        if self._single:
            i, c2, k2, n = m.inertia, m.rotary_damping, m.hydraulic_stiffness, self._n
            # eq 4.10: I theta'' = k2 (n x - theta) - c2 theta' - T, x = sum_j s_j
            a[0, 1] = 1.0
            a[1, 0] = -k2 / i
            a[1, 1] = -c2 / i
            a[1, 2:2 + 2 * k:2] = k2 * n / i
            a[1, -1] = -1.0 / i
        phi = expm(a * dt)[:2].copy()
        self._cache[key] = phi
        if len(self._cache) > _CACHE_SIZE:
            self._cache.popitem(last=False)
        return phi

    def _step(self, x0, t0, dt, torque, phase0, omega, orders, amps, phases):
        end_phase = orders * (phase0 + omega * dt) + phases
        s1 = amps * np.sin(end_phase)
        wk = orders * omega
        x = float(s1.sum())
        xd = float(np.dot(wk * amps, np.cos(end_phase)))
        n = self._n
        m = self.model
        if self._single:
            phi = self._transition(omega, orders, dt)
            start = orders * phase0 + phases
            # z = (theta, omega, a sin, a cos, ..., T); top rows of expm(M dt) @ z
            xs = (phi[:, :2] @ x0 + phi[:, 2:-1:2] @ (amps * np.sin(start))
                  + phi[:, 3:-1:2] @ (amps * np.cos(start)) + phi[:, -1] * torque)
            # eq 4.8: F = c1 x' + k1 x + (A/D) k2 ((A/D) x - theta)
            f = m.linear_damping * xd + m.strut_stiffness * x + n * m.hydraulic_stiffness * (
                n * x - xs[0])
        else:
            xdd = -float(np.dot(wk * wk, s1))
            xs = np.array([n * x, n * xd])  # eq 4.1: rigid transmission
            # eq 4.4: F = (A/D)^2 I x'' + c x' + k x + (A/D) T
            f = m.equivalent_mass * xdd + m.damping * xd + m.strut_stiffness * x + n * torque
        out = np.array([f, xs[0], xs[1], x, xd, torque])
        if not math.isfinite(f + xs[0] + xs[1]):
            self._raise_non_finite(t0 + dt, out)
        return xs, out

    @staticmethod
    def _check_state(state) -> np.ndarray:
        x = np.asarray(state, dtype=float).reshape(-1)
        if x.shape != (2,) or not math.isfinite(x[0] + x[1]):
            raise ValueError(f"state must be finite (theta [rad], omega [rad/s]), got {state!r}")
        return x

    @staticmethod
    def _check_dt(dt) -> float:
        if isinstance(dt, float) and dt > 0 and math.isfinite(dt):
            return dt
        from acsr.params import check_value

        return check_value("dt", dt, "s")

    @staticmethod
    def _check_command(command) -> float:
        c = np.asarray(command, dtype=float).reshape(-1)
        if c.shape != (1,) or not math.isfinite(c[0]):
            raise ValueError(f"command must be one finite torque [N m], got {command!r}")
        return float(c[0])

    @staticmethod
    def _check_drive(drive: Drive):
        orders = np.asarray(drive.orders, dtype=float).reshape(-1)
        amps = np.asarray(drive.amplitudes, dtype=float).reshape(-1)
        phases = np.asarray(drive.phases, dtype=float).reshape(-1)
        if not (orders.shape == amps.shape == phases.shape):
            raise ValueError(f"drive orders {orders.shape}, amplitudes {amps.shape} [m] and "
                             f"phases {phases.shape} [rad] must have the same shape")
        fa = getattr(drive, "force_amplitudes", None)
        if fa is not None and np.any(np.asarray(fa, dtype=float) != 0.0):
            raise ValueError("LinearPlant is displacement-driven: drive.force_amplitudes [N] "
                             f"must be None or zero, got {np.asarray(fa).tolist()}")
        phase0, omega = float(drive.phase0), float(drive.omega)
        total = float(orders.sum() + amps.sum() + phases.sum()) + phase0 + omega
        if not math.isfinite(total):
            for label, v, unit in (("orders", orders, "-"), ("amplitudes", amps, "m"),
                                   ("phases", phases, "rad")):
                if not np.isfinite(v).all():
                    raise ValueError(f"drive.{label} must be finite [{unit}], got {v.tolist()}")
            raise ValueError(f"drive.phase0 [rad] and drive.omega [rad/s] must be finite, got "
                             f"{drive.phase0!r}, {drive.omega!r}")
        if omega < 0:
            raise ValueError(f"drive.omega = {drive.omega} rad/s must be >= 0")
        if orders.size and orders.min() <= 0:
            raise ValueError(f"drive.orders must be > 0, got {orders.tolist()}")
        return orders, amps, phases

    def describe(self) -> dict[str, Any]:
        """JSON-able description: class, model type and its parameters (SI)."""
        params = {k: v for k, v in vars(self.model).items() if isinstance(v, float)}
        return {"class": type(self).__name__, "name": self.name,
                "model": type(self.model).__name__, "params": params}

    def __repr__(self) -> str:
        return f"LinearPlant({self.model!r}, name={self.name!r})"

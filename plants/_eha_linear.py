"""Linear models of the nonlinear Resonant EHA: linearisation, describing-function
friction, frequency responses, the secondary path and the pump-shaft torque model.

:class:`EHALinearModels` holds the methods :class:`plants.ResonantEHA` inherits:

* :meth:`~EHALinearModels.linearise` -- a python-control ``StateSpace`` about an
  operating point by central-difference Jacobians of the compiled right-hand side
  (the same equations the integrator steps), optionally with the Coulomb frictions by
  their describing functions for a given gearbox motion;
* :meth:`~EHALinearModels.frequency_response` -- F/X and F/T of that model;
* :meth:`~EHALinearModels.secondary_path` -- F_net per N m of T, the controllers' T-matrix;
* :meth:`~EHALinearModels.shaft_torque_model_for` / ``shaft_torque_model`` -- the
  pump-shaft torque phasor ``tau = A z + B T`` of eq 5.5-5.6 the QPAllocator constrains.

:func:`freqresp` evaluates ``C (sI - A)^-1 B + D`` of any state-space model.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

from acsr.memo import Memo, array_key
from acsr.params import check_value
from plants import _eha_kernel as K
from plants._eha_layout import STATE_NAMES, TYPICAL_MAGNITUDE

__all__ = ["EHALinearModels", "freqresp"]


class EHALinearModels:
    """Linear models of :class:`plants.ResonantEHA` (a mixin: it reads the plant's
    options, parameters, packed parameter vector and :meth:`equilibrium`)."""

    # set by ResonantEHA.__init__
    params: Any
    split_shaft: bool
    motor_mode: str
    circuit: str
    leakage: bool
    coulomb_friction: bool
    _p: np.ndarray
    _secondary_cache: Any
    _model_point: tuple[float, float, float]
    _shaft_cache: dict[tuple[float, float, float], Any]

    def secondary_path(self, frequency_hz: np.ndarray) -> np.ndarray:
        """F_net per N m of T at ``frequency_hz`` [Hz], complex, shape (m, 1, 1)."""
        if self._secondary_cache is None:
            self._secondary_cache = self.linearise(-1.0)
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        if not np.all(np.isfinite(f)) or np.any(f < 0):
            raise ValueError("frequency_hz must be finite and >= 0 [Hz]")
        # kept per frequency array: controllers ask once per revolution for the few
        # frequencies a run's measured rotor rate takes (the model is fixed)
        memo = self.__dict__.get("_secondary_memo")
        if memo is None:
            memo = self._secondary_memo = Memo(256)
        return memo.get(array_key(f), lambda: freqresp(self._secondary_cache, f)[:, 0, 1]
                        .reshape(-1, 1, 1))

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
                               frequency_hz: float | None = None
                               ) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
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

        memo = Memo(256)

        def model(frequency: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            # kept per frequency array (a fixed linear model; controllers ask once per
            # revolution for the few frequencies a run's measured rotor rate takes)
            f = np.atleast_1d(np.asarray(frequency, float))
            return memo.get(array_key(f), lambda: _solve(f))

        def _solve(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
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
        g = freqresp(self.linearise(operating_point), f)
        s = 2j * np.pi * f
        return g[:, 0, 0] * s**2, g[:, 0, 1]


def freqresp(sys, frequency_hz: np.ndarray) -> np.ndarray:
    """C (sI - A)^-1 B + D at each frequency, complex (m, n_out, n_in)."""
    a, b, c, d = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    n = a.shape[0]
    res = np.empty((len(frequency_hz), c.shape[0], b.shape[1]), dtype=complex)
    for k, fk in enumerate(frequency_hz):
        s = 2j * np.pi * fk
        res[k] = c @ np.linalg.solve(s * np.eye(n) - a, b) + d
    return res

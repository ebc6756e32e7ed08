"""One strut and its Resonant EHA between a quarter-gearbox and a quarter-fuselage mass
(thesis §4.1, the paragraph on Figure 4.4: the model it asks for next).

The thesis models the strut with a prescribed gearbox displacement ``x`` and a fixed
fuselage (Chapters 4-6): the transmitted force is ``F = Z(s) x + G(s) T`` with ``Z`` the
passive force per displacement (eq 4.13) and ``G`` the force per torque (eq 4.11). Here the
gearbox side is a mass ``m_g`` driven by a force ``F_gearbox`` and the fuselage side a mass
``m_f`` (optionally on a mounting spring ``k_m`` and damper ``c_m``); the strut extension is
``delta = x_g - x_f`` and its tension ``F`` (same law, ``x -> delta``)::

    m_g x_g'' = F_gearbox - F
    m_f x_f'' = F - k_m x_f - c_m x_f'

so ``a_f = Z delta / m_f`` (free fuselage) and, eliminating ``delta``,
``a_f / F_gearbox = Z / (m_g m_f s^2 + Z (m_g + m_f))``. Undamped, ``Z`` has a real zero (the
anti-resonance, where a DAVI-type isolator transmits no force) and the fuselage null lies
exactly there whatever the masses. Damped, ``|Z|`` has only a minimum, and the fuselage
response about ``|Z| / w^2`` (heavy masses, ``|m_g m_f w^2| >> |Z| (m_g + m_f)``) has its
minimum at a higher frequency: the displacement-input modelling mislocates the best
isolation by that shift.
"""

from __future__ import annotations

import math
from typing import Any

import control as ct
import numpy as np
from scipy.linalg import expm
from scipy.optimize import minimize_scalar

from acsr.metrics import scaled_baseline_damping
from acsr.params import check_value
from acsr.protocols import Drive
from plants.linear import SingleDOF

__all__ = ["TwoMassStrut"]


class TwoMassStrut:
    """A strut with a linear single-DOF Resonant EHA between two masses (thesis §4.1).

    Parameters
    ----------
    eha : SingleDOF | ResonantEHA | None
        The strut and its device: a :class:`plants.SingleDOF` (eq 4.8-4.10), or a
        :class:`plants.ResonantEHA` whose linearisation (Coulomb frictions by describing
        functions at ``describing_amplitude_m`` and ``describing_frequency_hz``) is used.
        None = ``SingleDOF.table_4_1()`` (Table 4.1's 2-tonne, 25 Hz design case).
    gearbox_mass : float
        Quarter gearbox-and-rotor mass m_g [kg]. Default 50 kg: a quarter of 10 % of the
        2 t take-off mass of Table 4.1's rotorcraft (assumed; range 25-100 kg).
    fuselage_mass : float
        Quarter fuselage mass m_f [kg]. Default 450 kg: a quarter of the remaining 1.8 t
        (assumed; range 300-500 kg).
    mounting_stiffness : float
        Spring from the fuselage mass to ground k_m [N/m] (0 = free fuselage, as in flight).
    mounting_damping : float
        Damper from the fuselage mass to ground c_m [N s/m].
    describing_amplitude_m, describing_frequency_hz : float
        Motion the ResonantEHA linearisation is made for [m, Hz].

    Attributes
    ----------
    input_names : ("T",)
        Motor torque [N m] (the gearbox force comes from the scenario's
        ``force_amplitude_n`` harmonics, :class:`acsr.protocols.Drive`).
    output_names : ("a_fuselage", "F_strut", "x_gearbox", "x_fuselage")
        [m/s^2, N, m, m].
    sensor_names : ("a_fuselage",)
    """

    input_names = ("T",)
    #: driven by the gearbox force ``Scenario.force_amplitude_n`` (acsr.loop refuses a force
    #: for plants that do not declare this)
    accepts_force_input = True
    output_names = ("a_fuselage", "F_strut", "x_gearbox", "x_fuselage")
    output_units = {"a_fuselage": "m/s^2", "F_strut": "N", "x_gearbox": "m",
                    "x_fuselage": "m"}
    sensor_names = ("a_fuselage",)

    def __init__(self, eha: Any = None, gearbox_mass: float = 50.0,
                 fuselage_mass: float = 450.0, mounting_stiffness: float = 0.0,
                 mounting_damping: float = 0.0, describing_amplitude_m: float = 0.18e-3,
                 describing_frequency_hz: float = 20.0) -> None:
        self.gearbox_mass = check_value("TwoMassStrut.gearbox_mass", gearbox_mass, "kg")
        self.fuselage_mass = check_value("TwoMassStrut.fuselage_mass", fuselage_mass, "kg")
        self.mounting_stiffness = check_value("TwoMassStrut.mounting_stiffness",
                                              mounting_stiffness, "N/m", "nonnegative")
        self.mounting_damping = check_value("TwoMassStrut.mounting_damping", mounting_damping,
                                            "N s/m", "nonnegative")
        eha = SingleDOF.table_4_1() if eha is None else eha
        if isinstance(eha, SingleDOF):
            ss = eha.state_space()
            a, b = np.asarray(ss.A), np.asarray(ss.B)
            c, d = np.asarray(ss.C)[0], np.asarray(ss.D)[0]
            self._el = (a, b, c, d)
        elif type(eha).__name__ == "ResonantEHA":
            sys = eha.linearise(0.0, amplitude_m=check_value(
                "describing_amplitude_m", describing_amplitude_m, "m"),
                frequency_hz=check_value("describing_frequency_hz", describing_frequency_hz,
                                         "Hz"))
            A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
            nx = A.shape[0] - 2
            self._el = (A[:nx, :nx], np.column_stack([A[:nx, nx], A[:nx, nx + 1], B[:nx, 1]]),
                        C[0, :nx], np.array([C[0, nx], C[0, nx + 1], D[0, 1]]))
        else:
            raise ValueError(f"TwoMassStrut.eha must be a plants.SingleDOF or "
                             f"plants.ResonantEHA, got {type(eha).__name__}")
        self.eha = eha
        self._build()
        self._cache: dict[tuple, Any] = {}

    def _build(self) -> None:
        a_e, b_e, c_e, d_e = self._el
        nz = a_e.shape[0]
        n = 4 + nz
        mg, mf, km, cm = (self.gearbox_mass, self.fuselage_mass, self.mounting_stiffness,
                          self.mounting_damping)
        # state (x_g, v_g, x_f, v_f, z); F = c_e z + d0 delta + d1 delta' + d2 T
        frow = np.zeros(n)
        frow[0], frow[2] = d_e[0], -d_e[0]
        frow[1], frow[3] = d_e[1], -d_e[1]
        frow[4:] = c_e
        A = np.zeros((n, n))
        A[0, 1] = 1.0
        A[2, 3] = 1.0
        A[1] = -frow / mg
        A[3] = frow / mf
        A[3, 2] -= km / mf
        A[3, 3] -= cm / mf
        A[4:, 4:] = a_e
        A[4:, 0] = b_e[:, 0]
        A[4:, 2] = -b_e[:, 0]
        A[4:, 1] = b_e[:, 1]
        A[4:, 3] = -b_e[:, 1]
        B = np.zeros((n, 2))  # (F_gearbox, T)
        B[1, 0] = 1.0 / mg
        B[1, 1] = -d_e[2] / mg
        B[3, 1] = d_e[2] / mf
        B[4:, 1] = b_e[:, 2]
        C = np.zeros((3, n))
        D = np.zeros((3, 2))
        C[0] = A[3]
        D[0] = B[3]
        C[1] = frow
        D[1, 1] = d_e[2]
        C[2, 0] = 1.0
        self._A, self._B, self._C, self._D = A, B, C, D
        self.state_names = ("x_gearbox", "v_gearbox", "x_fuselage", "v_fuselage") + tuple(
            f"z_{j}" for j in range(nz))

    # -- linear model ------------------------------------------------------------------
    def linear_model(self) -> ct.StateSpace:
        """Inputs ``F_gearbox`` [N], ``T`` [N m]; outputs ``a_fuselage`` [m/s^2],
        ``F_strut`` [N] (tension), ``x_gearbox`` [m]."""
        return ct.ss(self._A, self._B, self._C, self._D, inputs=["F_gearbox", "T"],
                     outputs=["a_fuselage", "F_strut", "x_gearbox"],
                     states=list(self.state_names), name="two_mass_strut")

    def frequency_response(self, frequency_hz: Any) -> np.ndarray:
        """Complex (m, 3, 2) responses of (a_fuselage, F_strut, x_gearbox) to
        (F_gearbox, T) at ``frequency_hz`` [Hz]."""
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        if not np.isfinite(f).all() or np.any(f <= 0):
            raise ValueError(f"frequency_hz must be finite and > 0 [Hz], got {frequency_hz!r}")
        n = self._A.shape[0]
        s = (2j * math.pi * f)[:, None, None]
        x = np.linalg.solve(s * np.eye(n) - self._A,
                            np.broadcast_to(self._B, (f.size,) + self._B.shape))
        return self._C @ x + self._D

    def strut_impedance(self, frequency_hz: Any) -> np.ndarray:
        """Z(jw): strut tension per extension with the fuselage held (eq 4.13 for a
        SingleDOF) [N/m], complex (m,)."""
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        a_e, b_e, c_e, d_e = self._el
        nz = a_e.shape[0]
        s = 2j * math.pi * f
        rhs = (b_e[None, :, 0] + s[:, None] * b_e[None, :, 1])[:, :, None]
        z = np.linalg.solve(s[:, None, None] * np.eye(nz) - a_e, rhs)[:, :, 0]
        return z @ c_e + d_e[0] + s * d_e[1]

    def strut_minimum_frequency_hz(self, lo_hz: float = 1.0, hi_hz: float = 200.0) -> float:
        """Frequency of the smallest |Z| (the single strut's displacement-input minimum,
        i.e. its anti-resonance when undamped) in [lo_hz, hi_hz] [Hz]."""
        return _local_minimum(lambda f: np.abs(self.strut_impedance(f)), lo_hz, hi_hz, None)

    def fuselage_null_frequency_hz(self) -> float:
        """Frequency of the local minimum of |a_fuselage / F_gearbox| nearest the strut's
        minimum (searched over a third to three times it) [Hz].

        Raises
        ------
        ValueError
            If the response has no local minimum there (e.g. heavy damping with very heavy
            masses, where |Z| / w^2 falls monotonically).
        """
        f_s = self.strut_minimum_frequency_hz()
        return _local_minimum(lambda f: np.abs(self.frequency_response(f)[:, 0, 0]),
                              f_s / 3.0, 3.0 * f_s, f_s)

    # -- Plant protocol ----------------------------------------------------------------
    def controller_info_data(self) -> dict[str, Any]:
        """``secondary_path`` (a_fuselage per N m, (m, 1, 1)), ``gearbox_force_path``
        (a_fuselage per N of F_gearbox, (m,)); eq 6.1's baseline strut of this device,
        ``baseline_stiffness_n_per_m`` (its strut) and ``baseline_damping_n_s_per_m``
        (:func:`acsr.metrics.scaled_baseline_damping`); for a ``ResonantEHA`` its motor's
        peak and continuous torque as ``torque_limit_nm`` / ``rms_torque_limit_nm`` (a
        lumped ``SingleDOF`` carries no motor ratings: the loop then says it uses the
        rig's)."""
        params = getattr(self.eha, "params", None)
        k = float(params.strut_stiffness if params is not None else self.eha.strut_stiffness)
        out: dict[str, Any] = {
            "secondary_path": lambda f: self.frequency_response(f)[:, 0, 1].reshape(-1, 1, 1),
            "gearbox_force_path": lambda f: self.frequency_response(f)[:, 0, 0],
            "baseline_stiffness_n_per_m": k,
            "baseline_damping_n_s_per_m": scaled_baseline_damping(k),
        }
        if params is not None:
            out["torque_limit_nm"] = params.motor.peak_torque
            out["rms_torque_limit_nm"] = params.motor.continuous_torque
        return out

    def reset(self, scenario: Any = None) -> np.ndarray:
        """Zero state [m, m/s, EHA states]."""
        self._cache.clear()
        return np.zeros(self._A.shape[0])

    def advance(self, state: np.ndarray, t0: float, dt: float, command: np.ndarray,
                drive: Drive) -> tuple[np.ndarray, np.ndarray]:
        """Exact sample: torque held, gearbox force ``sum_k F_k sin(o_k phi + phase_k)``
        from ``drive.force_amplitudes`` [N] by its particular solution."""
        x = np.asarray(state, float)
        u = float(np.asarray(command, float).reshape(-1)[0])
        dt = check_value("dt", dt, "s")
        n = self._A.shape[0]
        key = ("phi", dt)
        if key not in self._cache:
            big = np.zeros((n + 1, n + 1))
            big[:n, :n] = self._A * dt
            big[:n, n] = self._B[:, 1] * dt
            e = expm(big)
            self._cache[key] = (e[:n, :n], e[:n, n])
        phi_m, gam = self._cache[key]
        fa = drive.force_amplitudes
        x1 = phi_m @ x + gam * u
        y = np.zeros(3)
        if fa is not None:
            orders = np.asarray(drive.orders, float)
            h = np.asarray(fa, float) * np.exp(1j * np.asarray(drive.phases, float))
            for o, hk in zip(orders, h):
                if hk == 0:
                    continue
                w = o * drive.omega
                pk = ("p", round(w, 7))
                if pk not in self._cache:
                    self._cache[pk] = np.linalg.solve(1j * w * np.eye(n) - self._A, self._B[:, 0])
                P = self._cache[pk] * hk
                e0 = np.exp(1j * o * drive.phase0)
                e1 = np.exp(1j * o * (drive.phase0 + drive.omega * dt))
                x1 += (e1 * P).imag - phi_m @ (e0 * P).imag
                y += self._D[:, 0] * (e1 * hk).imag
        y += self._C @ x1 + self._D[:, 1] * u
        return x1, np.array([y[0], y[1], y[2], x1[2]])


def _local_minimum(fun, lo: float, hi: float, near: float | None) -> float:
    """Interior local minimum of ``fun`` (vectorised over frequency [Hz]) on [lo, hi]:
    the global one (``near`` None) or the one nearest ``near`` in log frequency; refined
    by a bounded scalar search."""
    grid = np.geomspace(lo, hi, 4001)
    vals = np.asarray(fun(grid), dtype=float)
    idx = [i for i in range(1, grid.size - 1) if vals[i] <= vals[i - 1] and vals[i] < vals[i + 1]]
    if not idx:
        raise ValueError(f"no local minimum of the response between {lo:.4g} and {hi:.4g} Hz")
    if near is None:
        i = min(idx, key=lambda j: vals[j])
    else:
        i = min(idx, key=lambda j: abs(math.log(grid[j] / near)))
    a, b = grid[i - 1], grid[i + 1]
    res = minimize_scalar(lambda f: float(np.asarray(fun(np.array([f])))[0]), bounds=(a, b),
                          method="bounded", options={"xatol": 1e-10 * b})
    return float(res.x)

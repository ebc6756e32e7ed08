"""Linear lumped models of the Resonant EHA (thesis §4.2, eq 4.1-4.14) and the baseline
strut (eq 6.1), as python-control transfer functions with named signals.

Sign conventions (common to both models)
-----------------------------------------
``x``
    Gearbox-side displacement input of the strut [m], positive in the direction that
    stretches the strut spring ``k``; the rotor angle ``theta`` [rad] is positive in the
    direction the pump turns when the piston moves by positive ``x`` (eq 4.1:
    ``A x_dot = D theta_dot`` for a rigid transmission).
``F_net``
    Net force transmitted to the fuselage ``F_Fu`` [N], positive in the direction of a
    positive spring force ``k x`` (eq 4.4 / 4.8).
``T``
    Motor torque ``T_Mo`` [N m], positive when it *adds* ``+(A/D) T`` to the fuselage
    force (eq 4.4), i.e. it opposes the hydraulic coupling torque in eq 4.10.

With these conventions the fuselage force is (eq 4.4, eq 4.11)::

    F_net(s) = P(s) X(s) + G(s) T(s)

where ``P = passive_force()`` and ``G = force_per_torque()``; the torque that nulls the
fuselage force is ``T = -P/G X`` (``torque_to_null_force()``, eq 4.5 / 4.12), so
``P + G * torque_to_null_force()`` is identically zero.

Properness
----------
``passive_force()`` and ``torque_to_null_force()`` are *improper* (numerator degree above
the denominator's): the zero-DOF F/X is ``m s^2 + c s + k`` and the single-DOF F/X of
eq 4.13 is ``c1 s + k1`` plus a biproper term. They are exact for frequency-response
analysis (``tf(1j*w)``, ``bode_plot``) but have no state-space realisation with x as the
only input; for time simulation use :meth:`SingleDOF.state_space`, whose inputs are
``(x, x_dot, T)`` — x_dot being known analytically from the gearbox drive — and which is
proper. ``force_per_torque()`` is proper (strictly proper for the single-DOF model).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import control as ct
import numpy as np
from scipy.optimize import minimize_scalar

from acsr.params import check_value

if TYPE_CHECKING:  # pragma: no cover
    from acsr.params import LinearEHAParams

__all__ = ["ZeroDOF", "SingleDOF", "baseline_strut_force"]


def _polyval_jw(coeffs: np.ndarray, frequency_hz: np.ndarray) -> np.ndarray:
    """Evaluate a polynomial (highest power first) at s = j 2 pi f."""
    return np.polyval(coeffs, 2j * np.pi * np.asarray(frequency_hz, dtype=float))


def _check_frequencies(frequency_hz) -> np.ndarray:
    f = np.asarray(frequency_hz, dtype=float)
    if not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ValueError(f"frequency_hz must be finite and >= 0 Hz, got {frequency_hz!r}")
    return f


def _refine_extremum(fun, grid_hz: np.ndarray, values: np.ndarray, kind: str) -> float:
    """Refine a grid extremum of ``fun(f)`` with a bounded scalar search [Hz]."""
    i = int(np.argmin(values) if kind == "min" else np.argmax(values))
    lo = grid_hz[max(i - 1, 0)]
    hi = grid_hz[min(i + 1, len(grid_hz) - 1)]
    sign = 1.0 if kind == "min" else -1.0
    res = minimize_scalar(lambda f: sign * fun(f), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-9 * max(hi, 1.0)})
    return float(res.x)


def _min_abs_poly_frequency_hz(coeffs: np.ndarray) -> float:
    """Frequency > 0 [Hz] at which |p(j w)| of a real polynomial is smallest.

    |p(jw)|^2 is a polynomial in w; its stationary points are the real positive roots
    of its derivative, so the minimum is found exactly (no grid).
    """
    p = np.poly1d(coeffs)
    # p(jw) = sum a_k (jw)^k; build real and imaginary parts as polynomials in w
    n = len(coeffs) - 1
    re = np.zeros(n + 1)
    im = np.zeros(n + 1)
    for k, a in enumerate(coeffs[::-1]):  # a_k multiplies s^k
        jk = 1j**k
        re[n - k] = a * jk.real
        im[n - k] = a * jk.imag
    mag2 = np.polyadd(np.polymul(re, re), np.polymul(im, im))
    roots = np.roots(np.polyder(mag2))
    cands = [r.real for r in roots if abs(r.imag) <= 1e-6 * max(abs(r), 1.0) and r.real > 0]
    vals = [abs(p(1j * w)) for w in cands]
    if not cands or min(vals) >= abs(p(0.0)):
        return 0.0  # |p(jw)| is least at DC
    return float(cands[int(np.argmin(vals))] / (2.0 * math.pi))


class _GearedEHA:
    """What the zero- and single-DOF models share: the hydraulic gearing of eq 4.1-4.3.

    Subclasses set ``strut_stiffness`` [N/m], ``piston_area`` [m^2],
    ``pump_displacement`` [m^3/rad], ``inertia`` [kg m^2] and define
    ``torque_response(frequency_hz)``.
    """

    strut_stiffness: float
    piston_area: float
    pump_displacement: float
    inertia: float

    @property
    def gear_ratio(self) -> float:
        """Hydraulic gearing ratio A/D [rad/m] (eq 4.1-4.2)."""
        return self.piston_area / self.pump_displacement

    @property
    def equivalent_mass(self) -> float:
        """Equivalent mass of the rotor at the strut, m_Eq = (A/D)^2 I (eq 4.3) [kg]; for
        the single-DOF model, that of its rigid (zero-DOF) limit."""
        return self.gear_ratio**2 * self.inertia

    @property
    def antiphase_frequency_hz(self) -> float:
        """Frequency where inertial and spring forces are in anti-phase (eq 4.7) [Hz]; for
        the single-DOF model, that of its rigid (zero-DOF) limit."""
        return (self.pump_displacement / self.piston_area) * math.sqrt(
            self.strut_stiffness / self.inertia) / (2.0 * math.pi)  # eq 4.7

    def torque_response(self, frequency_hz) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def torque_amplitude(self, frequency_hz, displacement_amplitude: float) -> np.ndarray:
        """|T_Mo| [N m] that nulls the fuselage force for a sinusoidal ``x`` of amplitude
        ``displacement_amplitude`` [m] at ``frequency_hz`` [Hz] (eq 4.5 / 4.12)."""
        xa = check_value("displacement_amplitude", displacement_amplitude, "m", "nonnegative")
        return np.abs(self.torque_response(frequency_hz)) * xa


class ZeroDOF(_GearedEHA):
    """Zero-degree-of-freedom Resonant EHA: rigid hydraulic transmission (eq 4.1-4.7).

    The rotor inertia appears at the strut as the equivalent mass ``(A/D)^2 I`` (eq 4.3)
    in parallel with the strut spring ``k`` and a viscous damper ``c`` (eq 4.4). See the
    module docstring for the sign conventions.

    Parameters
    ----------
    strut_stiffness : float
        Strut stiffness k [N/m].
    piston_area : float
        Piston (annulus) area A [m^2].
    pump_displacement : float
        Pump volumetric displacement D [m^3/rad].
    inertia : float
        Combined motor, coupling and pump inertia I [kg m^2].
    damping : float
        Viscous damping c across the device [N s/m].

    Raises
    ------
    ValueError
        If an argument is not finite, or not > 0 (``damping``: not >= 0).
    """

    def __init__(self, strut_stiffness: float, piston_area: float, pump_displacement: float,
                 inertia: float, damping: float) -> None:
        self.strut_stiffness = check_value("strut_stiffness", strut_stiffness, "N/m")
        self.piston_area = check_value("piston_area", piston_area, "m^2")
        self.pump_displacement = check_value("pump_displacement", pump_displacement, "m^3/rad")
        self.inertia = check_value("inertia", inertia, "kg m^2")
        self.damping = check_value("damping", damping, "N s/m", "nonnegative")

    # -- constructors ------------------------------------------------------------------
    @classmethod
    def from_damping_ratio(cls, strut_stiffness: float, piston_area: float,
                           pump_displacement: float, inertia: float,
                           damping_ratio: float) -> "ZeroDOF":
        """Build with ``c = zeta 2 sqrt(k m_Eq)`` (eq 4.14).

        Parameters
        ----------
        strut_stiffness : float
            Strut stiffness k [N/m].
        piston_area : float
            Piston area A [m^2].
        pump_displacement : float
            Pump displacement D [m^3/rad].
        inertia : float
            Combined inertia I [kg m^2].
        damping_ratio : float
            Damping ratio zeta [-], >= 0.
        """
        k = check_value("strut_stiffness", strut_stiffness, "N/m")
        a = check_value("piston_area", piston_area, "m^2")
        d = check_value("pump_displacement", pump_displacement, "m^3/rad")
        i = check_value("inertia", inertia, "kg m^2")
        zeta = check_value("damping_ratio", damping_ratio, "-", "ratio")
        m_eq = (a / d) ** 2 * i  # eq 4.3
        return cls(k, a, d, i, zeta * 2.0 * math.sqrt(k * m_eq))  # eq 4.14

    @classmethod
    def from_params(cls, params: "LinearEHAParams") -> "ZeroDOF":
        """Build from a :class:`acsr.params.LinearEHAParams` (its ``zero_dof_damping``)."""
        return cls(params.strut_stiffness, params.piston_area, params.pump_displacement,
                   params.inertia, params.zero_dof_damping)

    @classmethod
    def table_4_1(cls, damping_ratio: float = 0.3) -> "ZeroDOF":
        """Table 4.1 (2-tonne rotorcraft), damping from ``damping_ratio`` by eq 4.14.

        With zeta = 0.3 this gives c = 7.31e4 N s/m, the 7.3e4 N s/m printed in Table 4.1.

        Notes
        -----
        §4.3's Light 1 torque (0.35 mm, zeta 0.3, 90 % of the eq 4.7 frequency) is
        ``torque_amplitude(0.9 * antiphase_frequency_hz, 0.35e-3)`` = 1.74 N m with these
        parameters, not the printed 1.9 N m; the Appendix C Light 1 pump (467 mm^2,
        1.35 cm^3/rev) gives 1.84 N m at 90 % and 1.93 N m at resonance (see the
        ``torque_required`` experiment).
        """
        from acsr.params import LinearEHAParams

        p = LinearEHAParams.table_4_1()
        return cls.from_damping_ratio(p.strut_stiffness, p.piston_area, p.pump_displacement,
                                      p.inertia, damping_ratio)

    @classmethod
    def table_6_1(cls, damping_ratio: float = 0.3) -> "ZeroDOF":
        """Proof-of-concept device (Table 6.1: 14.6 kN/mm flex plate), eq 4.14 damping."""
        from acsr.params import LinearEHAParams

        p = LinearEHAParams.table_6_1()
        return cls.from_damping_ratio(p.strut_stiffness, p.piston_area, p.pump_displacement,
                                      p.inertia, damping_ratio)

    # -- derived quantities ------------------------------------------------------------
    @property
    def damping_ratio(self) -> float:
        """Damping ratio zeta = c / (2 sqrt(k m_Eq)) (eq 4.14 inverted) [-]."""
        return self.damping / (2.0 * math.sqrt(self.strut_stiffness * self.equivalent_mass))

    # -- transfer functions ------------------------------------------------------------
    def _passive_poly(self) -> np.ndarray:
        # eq 4.6: m_Eq s^2 + c s + k
        return np.array([self.equivalent_mass, self.damping, self.strut_stiffness])

    def passive_force(self) -> ct.TransferFunction:
        """F_Fu/X with no motor torque (eq 4.6) [N/m]; input "x", output "F_net".

        Improper (a polynomial in s): use for frequency response only.
        """
        return ct.tf(self._passive_poly(), [1.0], inputs="x", outputs="F_net",
                     name="zero_dof_passive_force")

    def torque_to_null_force(self) -> ct.TransferFunction:
        """T_Mo/X that sets the fuselage force to zero (eq 4.5) [N m/m]; "x" -> "T".

        Improper (a polynomial in s): use for frequency response only.
        """
        num = -(1.0 / self.gear_ratio) * self._passive_poly()  # eq 4.5
        return ct.tf(num, [1.0], inputs="x", outputs="T", name="zero_dof_torque_to_null")

    def force_per_torque(self) -> ct.TransferFunction:
        """F_Fu/T_Mo, the secondary path (eq 4.4: the static gain A/D) [N/(N m)]; "T" -> "F_net"."""
        return ct.tf([self.gear_ratio], [1.0], inputs="T", outputs="F_net",
                     name="zero_dof_force_per_torque")

    # -- frequency-domain helpers ------------------------------------------------------
    def passive_force_response(self, frequency_hz) -> np.ndarray:
        """Complex F_Fu/X at ``frequency_hz`` [Hz] (eq 4.6) [N/m]."""
        return _polyval_jw(self._passive_poly(), _check_frequencies(frequency_hz))

    def torque_response(self, frequency_hz) -> np.ndarray:
        """Complex T_Mo/X to null the fuselage force at ``frequency_hz`` [Hz] (eq 4.5) [N m/m]."""
        return -self.passive_force_response(frequency_hz) / self.gear_ratio

    def force_per_torque_response(self, frequency_hz) -> np.ndarray:
        """Complex F_Fu/T_Mo at ``frequency_hz`` [Hz] [N/(N m)]."""
        f = _check_frequencies(frequency_hz)
        return np.full(f.shape, self.gear_ratio, dtype=complex)

    def minimum_torque_frequency_hz(self) -> float:
        """Frequency of minimum |T_Mo/X| (eq 4.5) [Hz].

        |k - m w^2 + j c w|^2 is least at ``w^2 = k/m - c^2/(2 m^2)``, slightly below the
        anti-phase frequency of eq 4.7 (0 if the damping is above ``sqrt(2 k m)``).

        Notes
        -----
        For Table 4.1 (zeta = 0.3) this is 23.64 Hz; §4.2.2.1 reads 24.2 Hz off
        Figure 4.7. The closed form is exact, so 24.2 Hz is a figure reading (it would
        need zeta = 0.266); see the ``torque_required`` experiment.
        """
        m, c, k = self.equivalent_mass, self.damping, self.strut_stiffness
        w2 = k / m - c**2 / (2.0 * m**2)
        return math.sqrt(w2) / (2.0 * math.pi) if w2 > 0 else 0.0

    def passive_min_frequency_hz(self) -> float:
        """Frequency of minimum passive |F_Fu/X| (eq 4.6) [Hz]; equals the minimum-torque
        frequency because F/T is a constant for this model."""
        return self.minimum_torque_frequency_hz()

    def __repr__(self) -> str:
        return (f"ZeroDOF(strut_stiffness={self.strut_stiffness!r}, piston_area="
                f"{self.piston_area!r}, pump_displacement={self.pump_displacement!r}, "
                f"inertia={self.inertia!r}, damping={self.damping!r})")


class SingleDOF(_GearedEHA):
    """Single-degree-of-freedom Resonant EHA: compliant fluid transmission (eq 4.8-4.13).

    The rotor (inertia I, rotary damping c2, angle theta) is coupled to the piston by the
    hydraulic torsional stiffness ``k2 = 2 B D^2 / V_To`` (eq 4.9); the strut spring
    ``k1`` and linear damping ``c1`` act in parallel. See the module docstring for the
    sign conventions; state-space form: :meth:`state_space`.

    Parameters
    ----------
    strut_stiffness : float
        Strut stiffness k1 [N/m].
    piston_area : float
        Piston area A [m^2].
    pump_displacement : float
        Pump displacement D [m^3/rad].
    inertia : float
        Combined motor, coupling and pump inertia I [kg m^2].
    linear_damping : float
        Linear damping c1 across the strut [N s/m], >= 0.
    rotary_damping : float
        Pump and motor torsional damping c2 [N m s/rad], >= 0.
    bulk_modulus : float
        Fluid bulk modulus B [Pa].
    fluid_volume : float
        Fluid volume between pump and piston on one side of the pump, V_To [m^3].

    Raises
    ------
    ValueError
        If an argument is not finite, or not > 0 (dampings: not >= 0).
    """

    def __init__(self, strut_stiffness: float, piston_area: float, pump_displacement: float,
                 inertia: float, linear_damping: float, rotary_damping: float,
                 bulk_modulus: float, fluid_volume: float) -> None:
        self.strut_stiffness = check_value("strut_stiffness", strut_stiffness, "N/m")
        self.piston_area = check_value("piston_area", piston_area, "m^2")
        self.pump_displacement = check_value("pump_displacement", pump_displacement, "m^3/rad")
        self.inertia = check_value("inertia", inertia, "kg m^2")
        self.linear_damping = check_value("linear_damping", linear_damping, "N s/m",
                                          "nonnegative")
        self.rotary_damping = check_value("rotary_damping", rotary_damping, "N m s/rad",
                                          "nonnegative")
        self.bulk_modulus = check_value("bulk_modulus", bulk_modulus, "Pa")
        self.fluid_volume = check_value("fluid_volume", fluid_volume, "m^3")

    # -- constructors ------------------------------------------------------------------
    @classmethod
    def from_params(cls, params: "LinearEHAParams",
                    bulk_modulus: float | None = None) -> "SingleDOF":
        """Build from a :class:`acsr.params.LinearEHAParams`, optionally overriding the
        bulk modulus [Pa]."""
        b = params.bulk_modulus if bulk_modulus is None else bulk_modulus
        return cls(params.strut_stiffness, params.piston_area, params.pump_displacement,
                   params.inertia, params.linear_damping, params.rotary_damping, b,
                   params.fluid_volume)

    @classmethod
    def table_4_1(cls, bulk_modulus: float = 900e6) -> "SingleDOF":
        """Table 4.1 (2-tonne rotorcraft, 25 Hz) with bulk modulus ``bulk_modulus`` [Pa].

        At 900 MPa, eq 4.9 gives k2 = 11.53 N m/rad, Table 4.1's 11.5 N m/rad.
        """
        from acsr.params import LinearEHAParams

        return cls.from_params(LinearEHAParams.table_4_1(), bulk_modulus)

    @classmethod
    def table_6_1(cls, bulk_modulus: float = 700e6) -> "SingleDOF":
        """Table 6.1 passive fit to the proof-of-concept device, bulk modulus [Pa].

        Table 6.1 prints k2 = 11.5 N m/rad beside B = 700 MPa; eq 4.9 with the table's
        D = 1.5 cm^3/rev and V_To = 8.9 cm^3 gives 8.96 N m/rad at 700 MPa (11.5 N m/rad
        needs B = 900 MPa, i.e. it was copied from Table 4.1). k2 is always derived from
        eq 4.9 here; the consequence for the passive peak is quantified by the
        ``passive_transmissibility`` experiment.
        """
        from acsr.params import LinearEHAParams

        return cls.from_params(LinearEHAParams.table_6_1(), bulk_modulus)

    # -- derived quantities ------------------------------------------------------------
    @property
    def hydraulic_stiffness(self) -> float:
        """Pump torsional (hydraulic) stiffness k2 = 2 B D^2 / V_To (eq 4.9) [N m/rad]."""
        return 2.0 * self.bulk_modulus * self.pump_displacement**2 / self.fluid_volume  # eq 4.9

    @property
    def rotor_natural_frequency_hz(self) -> float:
        """Natural frequency of the rotor on the hydraulic spring, sqrt(k2/I)/2pi [Hz]
        (the pole pair of eq 4.11 with x held fixed)."""
        return math.sqrt(self.hydraulic_stiffness / self.inertia) / (2.0 * math.pi)

    def zero_dof(self) -> ZeroDOF:
        """The k2 -> infinity limit with c = c1 + (A/D)^2 c2 (eq 4.12 reduces to eq 4.5)."""
        return ZeroDOF(self.strut_stiffness, self.piston_area, self.pump_displacement,
                       self.inertia, self.linear_damping + self.gear_ratio**2 * self.rotary_damping)

    # -- polynomials -------------------------------------------------------------------
    def _den(self) -> np.ndarray:
        # I/k2 s^2 + c2/k2 s + 1 (eq 4.11)
        k2 = self.hydraulic_stiffness
        return np.array([self.inertia / k2, self.rotary_damping / k2, 1.0])

    def _null_poly(self) -> np.ndarray:
        """Numerator N(s) of F/X = N/den (eq 4.13), equal to -(A/D) T/X of eq 4.12."""
        n2 = self.gear_ratio**2
        i, c1, c2, k1 = self.inertia, self.linear_damping, self.rotary_damping, self.strut_stiffness
        k2 = self.hydraulic_stiffness
        # eq 4.12 bracket: c1 I/k2 s^3 + (n^2 I + c2 c1/k2 + k1 I/k2) s^2
        #                  + (c2 k1/k2 + c1 + c2 n^2) s + k1
        return np.array([c1 * i / k2, n2 * i + c2 * c1 / k2 + k1 * i / k2,
                         c2 * k1 / k2 + c1 + c2 * n2, k1])

    # -- transfer functions ------------------------------------------------------------
    def passive_force(self) -> ct.TransferFunction:
        """F_Fu/X with no motor torque (eq 4.13) [N/m]; input "x", output "F_net".

        Improper: ``c1 s + k1`` plus a biproper rotor term; exact for frequency
        response, not realisable with x alone as input (see :meth:`state_space`).
        """
        return ct.tf(self._null_poly(), self._den(), inputs="x", outputs="F_net",
                     name="single_dof_passive_force")

    def torque_to_null_force(self) -> ct.TransferFunction:
        """T_Mo/X that sets the fuselage force to zero (eq 4.12) [N m/m]; "x" -> "T".

        A cubic polynomial in s (improper): frequency response only.
        """
        return ct.tf(-self._null_poly() / self.gear_ratio, [1.0], inputs="x", outputs="T",
                     name="single_dof_torque_to_null")

    def force_per_torque(self) -> ct.TransferFunction:
        """F_Fu/T_Mo, the secondary path (eq 4.11, T term) [N/(N m)]; "T" -> "F_net".

        ``(A/D) / (I/k2 s^2 + c2/k2 s + 1)``: strictly proper, DC gain A/D.
        """
        return ct.tf([self.gear_ratio], self._den(), inputs="T", outputs="F_net",
                     name="single_dof_force_per_torque")

    def state_space(self) -> ct.StateSpace:
        """Proper state-space form of eq 4.8 and 4.10.

        States ``theta`` [rad], ``omega`` [rad/s]; inputs ``x`` [m], ``x_dot`` [m/s],
        ``T`` [N m]; outputs ``F_net`` [N], ``theta`` [rad], ``omega`` [rad/s].
        Driving ``x_dot`` with the derivative of ``x`` reproduces eq 4.11 exactly.
        """
        i, c2, k2, n = self.inertia, self.rotary_damping, self.hydraulic_stiffness, self.gear_ratio
        # eq 4.10: I theta'' + c2 theta' = k2 (n x - theta) - T
        a = np.array([[0.0, 1.0], [-k2 / i, -c2 / i]])
        b = np.array([[0.0, 0.0, 0.0], [k2 * n / i, 0.0, -1.0 / i]])
        # eq 4.8: F = c1 x' + k1 x + n k2 (n x - theta)
        c = np.array([[-n * k2, 0.0], [1.0, 0.0], [0.0, 1.0]])
        d = np.array([[self.strut_stiffness + n * n * k2, self.linear_damping, 0.0],
                      [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        return ct.ss(a, b, c, d, inputs=["x", "x_dot", "T"], outputs=["F_net", "theta", "omega"],
                     states=["theta", "omega"], name="single_dof")

    # -- frequency-domain helpers ------------------------------------------------------
    def passive_force_response(self, frequency_hz) -> np.ndarray:
        """Complex F_Fu/X at ``frequency_hz`` [Hz] (eq 4.13) [N/m]."""
        f = _check_frequencies(frequency_hz)
        return _polyval_jw(self._null_poly(), f) / _polyval_jw(self._den(), f)

    def torque_response(self, frequency_hz) -> np.ndarray:
        """Complex T_Mo/X to null the fuselage force at ``frequency_hz`` [Hz] (eq 4.12) [N m/m]."""
        f = _check_frequencies(frequency_hz)
        return -_polyval_jw(self._null_poly(), f) / self.gear_ratio

    def force_per_torque_response(self, frequency_hz) -> np.ndarray:
        """Complex F_Fu/T_Mo at ``frequency_hz`` [Hz] (eq 4.11) [N/(N m)]."""
        f = _check_frequencies(frequency_hz)
        return self.gear_ratio / _polyval_jw(self._den(), f)

    def minimum_torque_frequency_hz(self) -> float:
        """Frequency of minimum |T_Mo/X| (eq 4.12) [Hz], from the real roots of
        d|p(jw)|^2/dw (exact, no grid)."""
        return _min_abs_poly_frequency_hz(-self._null_poly() / self.gear_ratio)

    def _passive_local_extrema(self, f_max_hz: float) -> tuple[list[float], list[float]]:
        """Interior local minima and maxima of |F_Fu/X| on (0.05, f_max_hz] [Hz]."""
        grid = np.geomspace(0.05, f_max_hz, 40001)
        mag = np.abs(self.passive_force_response(grid))

        def fun(f: float) -> float:
            return float(np.abs(self.passive_force_response(f)))

        d = np.diff(mag)
        mins, maxs = [], []
        for j in range(1, len(mag) - 1):
            if d[j - 1] < 0 <= d[j]:
                mins.append(_refine_extremum(fun, grid[j - 1:j + 2], mag[j - 1:j + 2], "min"))
            elif d[j - 1] > 0 >= d[j]:
                maxs.append(_refine_extremum(fun, grid[j - 1:j + 2], mag[j - 1:j + 2], "max"))
        return mins, maxs

    def passive_peak_frequency_hz(self, f_max_hz: float = 1000.0) -> float:
        """Frequency of the passive-force resonant peak (first local maximum of
        |F_Fu/X|, eq 4.13, above the isolation notch) [Hz].

        Near the rotor-on-fluid resonance. Above it |F_Fu/X| grows again as ``c1 w``.

        Raises
        ------
        ValueError
            If |F_Fu/X| has no local maximum below ``f_max_hz`` (a soft, heavily damped
            transmission, e.g. Table 6.1 at 100-300 MPa).
        """
        check_value("f_max_hz", f_max_hz, "Hz")
        _, maxs = self._passive_local_extrema(f_max_hz)
        if not maxs:
            raise ValueError(f"passive force |F/X| has no resonant peak below f_max_hz = "
                             f"{f_max_hz} Hz (bulk_modulus = {self.bulk_modulus} Pa)")
        return maxs[0]

    def passive_min_frequency_hz(self, f_max_hz: float = 1000.0) -> float:
        """Frequency of the passive isolation notch (first local minimum of |F_Fu/X|,
        eq 4.13) [Hz].

        Raises
        ------
        ValueError
            If |F_Fu/X| has no local minimum below ``f_max_hz``.
        """
        check_value("f_max_hz", f_max_hz, "Hz")
        mins, _ = self._passive_local_extrema(f_max_hz)
        if not mins:
            raise ValueError(f"passive force |F/X| has no isolation notch below f_max_hz = "
                             f"{f_max_hz} Hz (bulk_modulus = {self.bulk_modulus} Pa)")
        return mins[0]

    def __repr__(self) -> str:
        return (f"SingleDOF(strut_stiffness={self.strut_stiffness!r}, piston_area="
                f"{self.piston_area!r}, pump_displacement={self.pump_displacement!r}, "
                f"inertia={self.inertia!r}, linear_damping={self.linear_damping!r}, "
                f"rotary_damping={self.rotary_damping!r}, bulk_modulus={self.bulk_modulus!r}, "
                f"fluid_volume={self.fluid_volume!r})")


def baseline_strut_force(strut_stiffness: float, strut_damping: float = 40e3
                         ) -> ct.TransferFunction:
    """Baseline strut with no isolator: F_Fu/X = c_St s + k (eq 6.1).

    Its magnitude ``|G(j w)| = sqrt(k^2 + (c_St w)^2)`` is the baseline equivalent
    stiffness k_Bl of eq 6.1. Improper (first order polynomial): frequency response only.

    Parameters
    ----------
    strut_stiffness : float
        Strut stiffness k [N/m].
    strut_damping : float
        Light strut damping c_St [N s/m]; the thesis takes 40 kN s/m (§6.1.1).

    Returns
    -------
    control.TransferFunction
        Input "x" [m], output "F_net" [N].
    """
    k = check_value("strut_stiffness", strut_stiffness, "N/m")
    c = check_value("strut_damping", strut_damping, "N s/m", "nonnegative")
    return ct.tf([c, k], [1.0], inputs="x", outputs="F_net", name="baseline_strut")  # eq 6.1

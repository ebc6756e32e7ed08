"""Four Resonant EHA struts between a rigid main gearbox and a flexible fuselage (issue 13).

Beyond the thesis: its suggested next model (§4.1) and its design case (§1.1, Appendix A):
a rigid gearbox and rotor (6 DOF) on four inclined pin-jointed struts, each strut its
spring in parallel with one actuator, on a fuselage described by its rigid-body modes plus
a few elastic modes, with M accelerometers as in ACSR (§2.2).

Model (SI, right-handed axes x forward, y left, z up)
----------------------------------------------------
Generalised coordinates ``q = (u_g, phi_g, u_f, phi_f, eta)``: gearbox translation [m]
and small rotation [rad] about its centre of gravity, fuselage rigid translation and
rotation about its centre of gravity, elastic modal coordinates ``eta`` [-]. A point ``r``
of the gearbox moves by ``u_g + phi_g x (r - c_g)``; a fuselage point by ``u_f + phi_f x
(r - c_f) + sum_k eta_k psi_k(r)`` with ``psi_k`` the mode shape there (data). Elastic
shapes are *assumed* mass-orthogonal to the rigid-body modes (modal model: ``m_k (eta'' +
2 zeta_k w_k eta' + w_k^2 eta) = psi_k . f``, no inertial coupling to the rigid
coordinates). The preset's shapes are a uniform free-free beam's, orthogonal for a
uniform mass distribution, whose pitch inertia (m L^2 / 12, 4.2e5 kg m^2 for 14 t over
19 m) is 3.5x the preset's assumed rigid pitch inertia (1.2e5): the coupling a
non-uniform airframe would add between the two is outside this model, one more reason
the fuselage is "assumed" (README's airframe table).

Strut i joins gearbox point ``G_i`` to fuselage point ``P_i``; its unit vector ``e_i`` points
from ``P_i`` to ``G_i``; its extension is ``delta_i = b_i . q`` (pin-jointed: axial only)
and its tension ``F_i`` pulls the gearbox by ``-F_i e_i`` and the fuselage by ``+F_i e_i``.
The strut law is that of its actuator (sign conventions of :mod:`plants.linear`: ``x`` ->
``delta``, ``F_net`` -> ``F_i``, positive T adds ``+(A/D) T``):

``"rigid"``
    the strut alone, ``F = k delta + c_b delta'`` (``k`` Appendix A's 100 kN/mm, ``c_b``
    the baseline damping, eq 6.1); its command is ignored.
``"force"``
    an ideal force actuator in parallel (the hydraulic ACSR reference): ``F = k delta +
    c_b delta' + g T`` with ``g = A/D`` of the strut's EHA [N/(N m)], so commands of every
    kind are torques [N m] (35 kN = ``35e3 / g`` N m).
``"isolator"``
    an ideal, undamped zero-DOF DAVI tuned to the blade-passing frequency: ``F = k delta +
    m_eq delta'' + g T`` with ``m_eq = k / w_bp^2`` (eq 4.3-4.4, 4.7; an inerter).
``"linear"``
    the single-DOF Resonant EHA (eq 4.8-4.10, :meth:`plants.SingleDOF.state_space`),
    rotor states ``theta_i, omega_i``.
``ResonantEHA`` instance / ``"linearised"``
    the nonlinear device's linearisation (:meth:`plants.ResonantEHA.linearise`, with the
    Coulomb frictions by their describing functions at the design stroke), for
    ``linear_model()`` and the sampled-data plant.
``"runs_free"``
    an unpowered Resonant EHA whose gear-pump free play (eq 5.5) decouples the motor
    rotor (thesis §1.1: "in case of power supply failure the actuator runs free"): the
    linearisation of ``"linearised"`` about zero torque with the shaft in the middle of
    its dead band, where the shaft carries no torque, so the pump gears alone turn with
    the flow. The model of a lost actuator (:meth:`GearboxAirframe.with_lost_actuators`);
    its command is ignored. Measured on ``aw101_scale("nonlinear")`` with strut 2
    unpowered (docs/airframe.md, 2026-12-18): the motor's speed phasor at orders 1-3 is 0,
    as this model's, where the ``"linearised"`` strut's turns at 33 rad/s.

Hub loads (3 forces, 3 moments at the hub point) act on the gearbox; an optional other-path
(aerodynamic) force acts directly on the fuselage at ``OtherPath.point``, per order
``gain * exp(1j phase) * H_z`` (``H_z`` the vertical hub force of that order), so that
nulling strut forces and minimising accelerations differ. A gearbox restraint (a
diaphragm / anti-torque plate, as every four-strut gearbox mounting needs: four axial struts
cannot hold six DOF) joins gearbox and fuselage at ``restraint_point`` with six springs.

Sampled-data integration is exact: the held torque by ZOH (``Phi = expm(A dt)``,
``Gamma``), each hub-load order by its steady-state particular solution ``p(t) =
Im(P e^{j o phi(t)})``, ``P = (j o omega I - A)^-1 B H`` (exact for a constant rate over the
interval; ``x1 = Phi x0 + Gamma u + p(t1) - Phi p(t0)``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import control as ct
import numpy as np
from scipy.linalg import expm

from acsr.params import EHAParams, check_value
from acsr.protocols import Drive

__all__ = [
    "ACTUATOR_KINDS",
    "FuselageModes",
    "GearboxAirframe",
    "OtherPath",
    "free_free_beam_shape",
    "hub_load_scenario",
]

ACTUATOR_KINDS = ("rigid", "force", "isolator", "linear", "linearised", "nonlinear",
                  "runs_free")
HUB_INPUTS = ("F_x", "F_y", "F_z", "M_x", "M_y", "M_z")
_G = 9.80665


def _skew(v: np.ndarray) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _vec(name: str, v: Any, shape: tuple[int, ...], unit: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != shape or not np.isfinite(a).all():
        raise ValueError(f"GearboxAirframe.{name}: expected finite shape {shape} [{unit}], got "
                         f"{np.asarray(v).tolist()!r}")
    return a


def free_free_beam_shape(n: int, xi: np.ndarray) -> np.ndarray:
    """Mode shape n (1, 2, 3) of a uniform free-free beam at ``xi`` = x / L in [0, 1],
    normalised so its mean square over the beam is 1 (Blevins, Formulas for Natural
    Frequency and Mode Shape, Table 8-1: beta L = 4.730, 7.853, 10.996)."""
    bl = {1: (4.73004074, 0.982502215), 2: (7.85320462, 1.000777312),
          3: (10.9956078, 0.999966450)}
    if n not in bl:
        raise ValueError(f"free_free_beam_shape: n = {n!r}; expected 1, 2 or 3")
    b, s = bl[n]
    z = b * np.asarray(xi, dtype=float)
    return np.cosh(z) + np.cos(z) - s * (np.sinh(z) + np.sin(z))


@dataclass(frozen=True)
class FuselageModes:
    """Elastic fuselage modes as data.

    Attributes
    ----------
    names : tuple[str, ...]
        One name per mode.
    frequencies_hz : np.ndarray
        Natural frequencies [Hz], shape (n,).
    damping_ratios : np.ndarray
        Modal damping ratios [-], shape (n,).
    modal_masses : np.ndarray
        Generalised masses [kg] (shapes dimensionless), shape (n,).
    at_struts : np.ndarray
        Displacement of each strut foot per unit modal coordinate [m], shape (n, 4, 3).
    at_sensors : np.ndarray
        Displacement at each accelerometer [m], shape (n, M, 3).
    at_restraint : np.ndarray
        Displacement at the gearbox restraint point [m], shape (n, 3).
    at_other : np.ndarray
        Displacement at the other-path load point [m], shape (n, 3).
    """

    names: tuple[str, ...]
    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    modal_masses: np.ndarray
    at_struts: np.ndarray
    at_sensors: np.ndarray
    at_restraint: np.ndarray
    at_other: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.names)
        for name, unit, shape in (("frequencies_hz", "Hz", (n,)),
                                  ("damping_ratios", "-", (n,)),
                                  ("modal_masses", "kg", (n,)),
                                  ("at_restraint", "m", (n, 3)),
                                  ("at_other", "m", (n, 3))):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != shape or not np.isfinite(a).all():
                raise ValueError(f"FuselageModes.{name}: expected finite shape {shape} [{unit}]")
            object.__setattr__(self, name, a)
        for name in ("at_struts", "at_sensors"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim != 3 or a.shape[0] != n or a.shape[2] != 3 or not np.isfinite(a).all():
                raise ValueError(f"FuselageModes.{name}: expected finite shape (n, m, 3) [m]")
            object.__setattr__(self, name, a)
        if np.any(self.frequencies_hz <= 0) or np.any(self.modal_masses <= 0) or np.any(
                self.damping_ratios < 0):
            raise ValueError("FuselageModes: frequencies_hz [Hz] and modal_masses [kg] must be "
                             "> 0, damping_ratios [-] >= 0")


@dataclass(frozen=True)
class OtherPath:
    """A disturbance reaching the fuselage by another path than the struts (aerodynamic).

    Per order the force along ``direction`` at ``point`` is ``gain * exp(1j phase_rad) *
    H_z`` with ``H_z`` the complex vertical hub force of that order.

    Attributes
    ----------
    point : tuple[float, float, float]
        Fuselage point where it acts [m].
    direction : tuple[float, float, float]
        Direction (normalised here) [-].
    gain : float
        Magnitude relative to the vertical hub force [-].
    phase_rad : float
        Phase relative to the vertical hub force [rad].
    """

    point: tuple[float, float, float]
    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    gain: float = 0.1
    phase_rad: float = 0.0

    def __post_init__(self) -> None:
        _vec("OtherPath.point", self.point, (3,), "m")
        d = _vec("OtherPath.direction", self.direction, (3,), "-")
        if np.linalg.norm(d) == 0:
            raise ValueError("OtherPath.direction must be non-zero")
        check_value("OtherPath.gain", self.gain, "-", "nonnegative")
        check_value("OtherPath.phase_rad", self.phase_rad, "rad", "finite")


def hub_load_scenario(hub_loads: np.ndarray, orders: Sequence[int] = (1,), *,
                      frequency_hz: float = 18.0, duration_s: float = 2.0,
                      offset_torque_nm: float = 0.0, **kwargs: Any):
    """A :class:`acsr.Scenario` carrying hub loads (no gearbox displacement input).

    Parameters
    ----------
    hub_loads : np.ndarray
        Complex hub loads, shape (len(orders), 6): F_x, F_y, F_z [N], M_x, M_y, M_z [N m]
        per order (sine convention of :class:`acsr.protocols.Drive`).
    orders : sequence of int
        Orders, the first 1 (the fundamental), then harmonics >= 2.
    frequency_hz, duration_s, offset_torque_nm
        As :class:`acsr.Scenario` [Hz, s, N m].
    **kwargs
        Further :class:`acsr.Scenario` fields (rotor_speed, noise, seed, faults).
    """
    from acsr.scenarios import Harmonic, Scenario

    orders = [int(o) for o in orders]
    if not orders or orders[0] != 1:
        raise ValueError(f"hub_load_scenario: orders = {orders}; the first must be 1")
    harmonics = tuple(Harmonic(o, 0.0) for o in orders[1:])
    return Scenario(frequency_hz=frequency_hz, amplitude_m=0.0, duration_s=duration_s,
                    harmonics=harmonics, offset_torque_nm=offset_torque_nm,
                    hub_loads=np.asarray(hub_loads, dtype=complex), **kwargs)


class GearboxAirframe:
    """Rigid gearbox on four Resonant EHA struts over a modal fuselage (a MIMO Plant).

    See the module docstring for the model. ``GearboxAirframe.aw101_scale()`` is the preset;
    the constructor takes everything as data.

    Parameters
    ----------
    gearbox_mass : float
        Gearbox and rotor mass [kg].
    gearbox_inertia : array (3, 3)
        Gearbox and rotor inertia tensor about ``gearbox_cg`` [kg m^2].
    gearbox_cg : array (3,)
        Gearbox centre of gravity [m].
    hub_point : array (3,)
        Rotor hub centre where the hub loads act [m].
    strut_gearbox_points, strut_fuselage_points : array (4, 3)
        Strut pin joints on the gearbox and on the fuselage [m].
    eha : EHAParams
        Parameters of every strut's EHA (strut stiffness included); Appendix C Heavy in
        the preset.
    actuators : sequence of 4
        Per strut: one of :data:`ACTUATOR_KINDS` or a :class:`plants.ResonantEHA` (its
        linearisation is used).
    fuselage_mass : float
        Fuselage mass [kg].
    fuselage_inertia : array (3, 3)
        Fuselage inertia tensor about ``fuselage_cg`` [kg m^2].
    fuselage_cg : array (3,)
        Fuselage centre of gravity [m].
    modes : FuselageModes
        Elastic modes.
    sensor_points, sensor_directions : array (M, 3)
        Accelerometer locations [m] and measuring directions [-].
    restraint_point : array (3,)
        Where the gearbox restraint (diaphragm) acts [m].
    restraint_stiffness : array (6,)
        Restraint stiffness in x, y, z [N/m] and about x, y, z [N m/rad] between gearbox and
        fuselage (rigid-body part) at ``restraint_point``.
    restraint_loss_factor : float
        Structural loss factor of the restraint [-]: its dampers are ``eta k / w_bp``
        (equal to the loss factor at the blade-passing frequency).
    baseline_damping : float
        Strut damping c_b of the rigid / force struts [N s/m] (eq 6.1 baseline).
    eha_linear_damping : float
        Linear damping c1 across the strut of the ``"linear"`` single-DOF EHA [N s/m].
    blade_passing_frequency_hz : float
        Design blade-passing frequency [Hz] (isolator tuning, sizing).
    other_path : OtherPath | None
        Optional other-path disturbance.
    eha_describing_amplitude_m : float
        Stroke amplitude [m] for the describing-function linearisation of a
        ``ResonantEHA`` actuator.
    name : str
        Name in results.
    """

    #: driven by the hub loads ``Scenario.hub_loads`` (acsr.loop refuses hub loads for plants
    #: that do not declare this, since they would be ignored)
    accepts_hub_loads = True
    #: not driven by a gearbox displacement (acsr.loop refuses a Scenario.amplitude_m or
    #: force_amplitude_n here: they would be ignored)
    accepts_displacement_input = False

    state_names: tuple[str, ...]

    @property
    def block_advance(self) -> bool:
        """True for the nonlinear airframe: :meth:`advance_many` takes ``first_index`` and
        then reproduces :meth:`advance` sample by sample bit for bit (one compiled
        integrator, the same sample times; ``acsr.simulate``'s block-stepped closed loop
        uses it). The linear airframe steps blocks in block-diagonal coordinates and
        single samples densely (equal to ~1e-13, not bit for bit): False."""
        return self._nonlinear

    def __init__(self, *, gearbox_mass: float, gearbox_inertia: Any, gearbox_cg: Any,
                 hub_point: Any, strut_gearbox_points: Any, strut_fuselage_points: Any,
                 eha: EHAParams, actuators: Sequence[Any], fuselage_mass: float,
                 fuselage_inertia: Any, fuselage_cg: Any, modes: FuselageModes,
                 sensor_points: Any, sensor_directions: Any, restraint_point: Any,
                 restraint_stiffness: Any, baseline_damping: float,
                 restraint_loss_factor: float = 0.04,
                 eha_linear_damping: float, blade_passing_frequency_hz: float = 18.0,
                 other_path: OtherPath | None = None,
                 eha_describing_amplitude_m: float = 0.35e-3,
                 name: str = "gearbox_airframe") -> None:
        self.gearbox_mass = check_value("GearboxAirframe.gearbox_mass", gearbox_mass, "kg")
        self.gearbox_inertia = _vec("gearbox_inertia", gearbox_inertia, (3, 3), "kg m^2")
        self.gearbox_cg = _vec("gearbox_cg", gearbox_cg, (3,), "m")
        self.hub_point = _vec("hub_point", hub_point, (3,), "m")
        self.strut_gearbox_points = _vec("strut_gearbox_points", strut_gearbox_points, (4, 3),
                                         "m")
        self.strut_fuselage_points = _vec("strut_fuselage_points", strut_fuselage_points,
                                          (4, 3), "m")
        if not isinstance(eha, EHAParams):
            raise ValueError(f"GearboxAirframe.eha must be an EHAParams, got {type(eha).__name__}")
        self.eha = eha
        if len(actuators) != 4:
            raise ValueError(f"GearboxAirframe.actuators: expected 4 entries, got {len(actuators)}")
        acts = []
        for i, a in enumerate(actuators):
            if isinstance(a, str):
                if a not in ACTUATOR_KINDS:
                    raise ValueError(f"GearboxAirframe.actuators[{i}] = {a!r}; expected one of "
                                     f"{ACTUATOR_KINDS} or a plants.ResonantEHA")
            elif type(a).__name__ != "ResonantEHA":
                raise ValueError(f"GearboxAirframe.actuators[{i}]: {type(a).__name__} is not an "
                                 "actuator kind")
            acts.append(a)
        self.actuators = tuple(acts)
        self.fuselage_mass = check_value("GearboxAirframe.fuselage_mass", fuselage_mass, "kg")
        self.fuselage_inertia = _vec("fuselage_inertia", fuselage_inertia, (3, 3), "kg m^2")
        self.fuselage_cg = _vec("fuselage_cg", fuselage_cg, (3,), "m")
        if not isinstance(modes, FuselageModes):
            raise ValueError("GearboxAirframe.modes must be a FuselageModes")
        self.modes = modes
        sp = np.asarray(sensor_points, dtype=float)
        if sp.ndim != 2 or sp.shape[1] != 3 or len(sp) < 1:
            raise ValueError("GearboxAirframe.sensor_points: expected shape (M, 3) [m]")
        self.sensor_points = _vec("sensor_points", sp, sp.shape, "m")
        sd = _vec("sensor_directions", sensor_directions, sp.shape, "-")
        self.sensor_directions = sd / np.linalg.norm(sd, axis=1, keepdims=True)
        if modes.at_struts.shape[1] != 4 or modes.at_sensors.shape[1] != len(sp):
            raise ValueError("GearboxAirframe.modes: at_struts must have 4 points and "
                             f"at_sensors {len(sp)} (one per accelerometer)")
        self.restraint_point = _vec("restraint_point", restraint_point, (3,), "m")
        self.restraint_stiffness = _vec("restraint_stiffness", restraint_stiffness, (6,),
                                        "N/m, N m/rad")
        if np.any(self.restraint_stiffness < 0):
            raise ValueError("GearboxAirframe.restraint_stiffness must be >= 0 [N/m, N m/rad]")
        self.restraint_loss_factor = check_value("GearboxAirframe.restraint_loss_factor",
                                                 restraint_loss_factor, "-", "nonnegative")
        self.baseline_damping = check_value("GearboxAirframe.baseline_damping",
                                            baseline_damping, "N s/m", "nonnegative")
        self.eha_linear_damping = check_value("GearboxAirframe.eha_linear_damping",
                                              eha_linear_damping, "N s/m", "nonnegative")
        self.blade_passing_frequency_hz = check_value(
            "GearboxAirframe.blade_passing_frequency_hz", blade_passing_frequency_hz, "Hz")
        self.other_path = other_path
        self.eha_describing_amplitude_m = check_value(
            "GearboxAirframe.eha_describing_amplitude_m", eha_describing_amplitude_m, "m")
        self.name = name
        self.n_sensors = len(sp)
        self.sensor_names = tuple(f"a_{j + 1}" for j in range(self.n_sensors))
        self.input_names = tuple(f"T_{i + 1}" for i in range(4))
        self._out_linear = (self.sensor_names + tuple(f"F_strut_{i + 1}" for i in range(4))
                            + tuple(f"stroke_{i + 1}" for i in range(4))
                            + tuple(f"omega_m_{i + 1}" for i in range(4)))
        self.output_names = self._out_linear + tuple(f"power_{i + 1}" for i in range(4))
        kinds = {"a": "m/s^2", "F_strut": "N", "stroke": "m", "omega_m": "rad/s",
                 "power": "W"}
        self.output_units = {n: kinds[n.rsplit("_", 1)[0]] for n in self.output_names}
        self._n_out = len(self.output_names)
        self._build()
        self.start_steady = True
        self._kargs: dict = {}
        self._kfixed: tuple | None = None  # (orders, hub, fixed kernel arguments)
        self._ny_state = self._kern["n_y"] if self._nonlinear else self._nx
        self._hub: np.ndarray | None = None
        self._orders: np.ndarray | None = None
        self._cache: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}

    # ---------------------------------------------------------------------------------
    # presets
    # ---------------------------------------------------------------------------------
    @classmethod
    def aw101_scale(cls, actuators: str | Sequence[Any] = "linear", *, n_sensors: int = 8,
                    other_path: bool = True, pump: int = 1, bulk_modulus: float = 700e6,
                    eha: EHAParams | None = None, **overrides: Any) -> GearboxAirframe:
        """The 15 t (AW101-scale) airframe of Appendix A with Appendix C Heavy EHAs.

        Values, each with its source ("assumed" with its range otherwise; the README's
        airframe table lists the same):

        ======================  ======================  ========================================
        quantity                value                   source
        ======================  ======================  ========================================
        take-off mass           15 600 kg               AW101 MTOW (published, Leonardo)
        strut stiffness         100 kN/mm               Appendix A / Appendix C Heavy
        strut length            1.006 m                 Appendix A (pin-jointed)
        EHA                     Heavy, pump 1           Appendix C via from_rotorcraft_size
        blade-passing freq.     18 Hz                   Appendix A (5 blades x ~3.6 Hz)
        gearbox + rotor mass    1 600 kg                assumed, ~10 % of MTOW (1 200-2 500)
        gearbox inertia         diag(900, 900, 1 400)   assumed (x0.5-2), kg m^2
        gearbox CG              (0, 0, 1.8) m           assumed, 1.5-2.5 m above fuselage CG
        hub above gearbox CG    1.4 m                   assumed (1.0-2.0 m)
        strut inclination       30 deg from vertical    assumed (15-45 deg), splayed at 45 deg
                                                        azimuth, gearbox pins at +-0.4 m
        restraint (diaphragm)   x, y 50 kN/mm;          assumed: a torque plate stiff in its
                                z 1 kN/mm; yaw          plane, soft out of it (x0.2-5);
                                loss factor 0.04        (0.02-0.1)
                                5e7 N m/rad; roll,
                                pitch 1e6 N m/rad
        fuselage mass           14 000 kg               MTOW - gearbox
        fuselage inertia        diag(2.5e4, 1.2e5,      assumed: UH-60-class values scaled
                                1.1e5) kg m^2           by mass and length (x0.5-2)
        fuselage length         19 m                    assumed (AW101 fuselage ~19-20 m)
        elastic modes           1st vertical bending    assumed near N/rev, where ACSR is
                                8 Hz, 1st lateral 10,   needed (typical 6-25 Hz); shapes:
                                torsion 13, 2nd         uniform free-free beam (Blevins) and
                                vertical 16.5 Hz        uniform rod; modal masses from the
                                                        uniform-mass distribution
        modal damping           2 %                     assumed (1-4 %, typical airframe)
        baseline strut damping  274 kN s/m              eq 6.1's 40 kN s/m at 14.6 kN/mm,
                                                        same c / k (assumed)
        EHA linear damping c1   164 kN s/m              Table 6.1's 24 kN s/m, same c / k
                                                        (assumed)
        accelerometers          8: cockpit, cabin       assumed layout (ACSR uses ~8-12)
                                fwd/mid/aft, tail;
                                vertical + 2 lateral
        other path              10 % of H_z at the      assumed (0-30 %), rotor wake on the
                                tail boom, 90 deg       tail boom
        hub loads               see hub_loads_aw101     scaled so the rigid-strut cabin RMS
                                                        vibration is 0.1-0.15 g (published
                                                        level for this class)
        ======================  ======================  ========================================

        Parameters
        ----------
        actuators : str or sequence of 4
            One kind for all four struts, or one per strut (see module docstring).
        n_sensors : int
            Number of accelerometers (1-8, taken from the layout in order).
        other_path : bool
            Include the other-path disturbance.
        pump, bulk_modulus
            Passed to :meth:`acsr.params.EHAParams.from_rotorcraft_size` [-, Pa].
        eha : EHAParams or None
            A device for the four struts instead of Appendix C Heavy (``pump`` and
            ``bulk_modulus`` must then keep their defaults): e.g. an experiment's
            ``--params FILE.toml``. Its strut stiffness is the struts' (it sets the
            baseline and EHA damping by the rules above); the rest of the airframe is
            unchanged.
        **overrides
            Constructor arguments to replace.
        """
        if eha is None:
            eha = EHAParams.from_rotorcraft_size("Heavy", pump=pump, bulk_modulus=bulk_modulus)
        elif not isinstance(eha, EHAParams):
            raise ValueError(f"aw101_scale: eha = {type(eha).__name__}; expected an "
                             "acsr.params.EHAParams (or None: Appendix C Heavy)")
        elif pump != 1 or bulk_modulus != 700e6:
            raise ValueError(f"aw101_scale: eha given with pump = {pump!r} / bulk_modulus = "
                             f"{bulk_modulus!r} Pa: those choose the Heavy size's device; "
                             "give one or the other")
        f_bp = 18.0
        k = eha.strut_stiffness
        # eq 6.1 baseline 40 kN s/m and Table 6.1's c1 = 24 kN s/m at the rig's 14.6 kN/mm,
        # scaled with the strut stiffness (same c / k, i.e. the same loss factor at a given
        # frequency; assumed)
        c_b = 40e3 * k / 14.6e6
        c1 = 2.4e4 * k / 14.6e6
        gearbox_cg = np.array([0.0, 0.0, 1.8])
        L = 1.006
        incl = math.radians(30.0)
        pins, feet = [], []
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            g = gearbox_cg + np.array([0.4 * sx, 0.4 * sy, -0.5])
            outward = np.array([sx, sy, 0.0]) / math.sqrt(2.0)
            e = -(math.cos(incl) * np.array([0.0, 0.0, 1.0])) + math.sin(incl) * outward
            pins.append(g)
            feet.append(g + L * e)
        feet_a = np.array(feet)
        layout = np.array([
            [6.5, 0.6, -0.6], [6.5, -0.6, -0.6],  # cockpit floor, left/right
            [3.0, 0.0, -0.9], [0.0, 0.8, -0.9], [-3.0, -0.8, -0.9],  # cabin fwd/mid/aft
            [-8.0, 0.0, 0.3],  # tail boom
            [6.5, 0.0, -0.6], [-3.0, 0.0, -0.9],  # lateral, cockpit and aft cabin
        ])
        dirs = np.array([[0, 0, 1]] * 6 + [[0, 1, 0]] * 2, dtype=float)
        if not 1 <= int(n_sensors) <= len(layout):
            raise ValueError(f"aw101_scale: n_sensors = {n_sensors}; expected 1-{len(layout)}")
        sensors, sdirs = layout[:n_sensors], dirs[:n_sensors]
        restraint = gearbox_cg + np.array([0.0, 0.0, -0.5])
        other = OtherPath(point=(-8.0, 0.0, 0.3), direction=(0.0, 0.0, 1.0), gain=0.1,
                          phase_rad=math.pi / 2) if other_path else None
        m_f = 14_000.0
        j_f = np.diag([2.5e4, 1.2e5, 1.1e5])
        modes = _beam_modes(m_f, j_f[0, 0], 19.0, feet_a, sensors, restraint,
                            np.array(other.point if other else (0.0, 0.0, 0.0)))
        if isinstance(actuators, str) or type(actuators).__name__ == "ResonantEHA":
            actuators = [actuators] * 4
        kwargs = {
            "gearbox_mass": 1600.0, "gearbox_inertia": np.diag([900.0, 900.0, 1400.0]),
            "gearbox_cg": gearbox_cg, "hub_point": gearbox_cg + np.array([0.0, 0.0, 1.4]),
            "strut_gearbox_points": np.array(pins), "strut_fuselage_points": feet_a, "eha": eha,
            "actuators": list(actuators), "fuselage_mass": m_f, "fuselage_inertia": j_f,
            "fuselage_cg": np.zeros(3), "modes": modes, "sensor_points": sensors,
            "sensor_directions": sdirs, "restraint_point": restraint,
            "restraint_stiffness": np.array([50e6, 50e6, 1e6, 1e6, 1e6, 5e7]),
            "baseline_damping": c_b, "eha_linear_damping": c1, "blade_passing_frequency_hz": f_bp,
            "other_path": other, "name": "aw101_scale",
        }
        kwargs.update(overrides)
        return cls(**kwargs)

    def hub_loads_aw101(self, orders: Sequence[int] = (1,), target_g: float = 0.12
                        ) -> np.ndarray:
        """Representative hub loads per order, complex (len(orders), 6) [N, N m].

        Shape (assumed, typical of a 5-bladed rotor in forward flight, N/rev): vertical
        force 1, in-plane forces 0.5 and 0.4 at 90 and 45 deg, pitch and roll moments 1.2 m
        and 0.8 m times the vertical force, yaw moment 0.1 m; harmonics 2 and 3 at 30 % and
        15 % with phases 40 and 110 deg, any higher order 5 % (assumed). Scaled so that,
        with rigid struts, the RMS over the vertical accelerometers of the fundamental is
        ``target_g`` (0.1-0.15 g published for this class; default 0.12 g; above 1 g, or
        an airframe without a vertical accelerometer, is a ValueError), i.e. hub loads are
        assumed, the vibration level is the published figure.
        """
        target_g = check_value("target_g", target_g, "g")
        if target_g > 1.0:  # (published levels are 0.05-0.3 g; 1 g lifts a loose object)
            raise ValueError(f"hub_loads_aw101: target_g = {target_g} g; expected a "
                             "vibration level below 1 g (0.1-0.15 g published)")
        vert = np.abs(self.sensor_directions[:, 2]) > 0.5
        if not vert.any():
            raise ValueError("hub_loads_aw101: the airframe has no vertical accelerometer "
                             "(sensor_directions with a z component); the loads are scaled "
                             "to the vertical RMS")
        shape = np.array([0.5j, 0.4 * np.exp(0.25j * math.pi), 1.0, 0.8, 1.2 * np.exp(0.5j),
                          0.1])
        ratios = {1: (1.0, 0.0), 2: (0.3, math.radians(40)), 3: (0.15, math.radians(110))}
        rigid = self.with_actuators(["rigid"] * 4)
        a = rigid.hub_response(self.blade_passing_frequency_hz)[0] @ shape  # per unit
        rms_g = math.sqrt(np.mean(np.abs(a[vert]) ** 2) / 2.0) / _G
        scale = target_g / rms_g
        rows = []
        for o in orders:
            r, ph = ratios.get(int(o), (0.05, 0.0))  # (orders >= 4: 5 %, assumed)
            rows.append(scale * r * np.exp(1j * ph) * shape)
        return np.array(rows)

    def with_actuators(self, actuators: str | Sequence[Any]) -> GearboxAirframe:
        """A copy with other actuators (one kind for all, or four)."""
        if isinstance(actuators, str):
            actuators = [actuators] * 4
        kw = self._kwargs()
        kw["actuators"] = list(actuators)
        return type(self)(**kw)

    def with_lost_actuators(self, lost: Sequence[int]) -> GearboxAirframe:
        """A copy in which the actuators ``lost`` (indices 0-3) are unpowered: a strut
        whose EHA has gear-pump free play (``"linearised"``, ``"nonlinear"`` or a
        ``ResonantEHA`` with ``free_play``) becomes ``"runs_free"`` (its rotor decoupled
        in the dead band); any other keeps its kind (its command is zero anyway: a rigid
        coupling has no free play to open). The copy is a linear model: the other
        nonlinear struts become ``"linearised"`` (for a ``ResonantEHA`` instance: of the
        airframe's ``eha`` parameters)."""
        acts = list(self.actuators)
        for i in lost:
            if not 0 <= int(i) < 4:
                raise ValueError(f"GearboxAirframe.with_lost_actuators: actuator {i} outside "
                                 "0..3")
            a = acts[int(i)]
            fp = self.eha.pump.free_play_angle > 0.0 and (
                a in ("linearised", "nonlinear")
                or (not isinstance(a, str) and getattr(a, "free_play", False)))
            if fp:
                acts[int(i)] = "runs_free"
        acts = ["linearised" if (a == "nonlinear" or not isinstance(a, str)) else a
                for a in acts]
        if acts == list(self.actuators):
            return self
        return self.with_actuators(acts)

    def _kwargs(self) -> dict[str, Any]:
        return {"gearbox_mass": self.gearbox_mass, "gearbox_inertia": self.gearbox_inertia,
                    "gearbox_cg": self.gearbox_cg, "hub_point": self.hub_point,
                    "strut_gearbox_points": self.strut_gearbox_points,
                    "strut_fuselage_points": self.strut_fuselage_points, "eha": self.eha,
                    "actuators": list(self.actuators), "fuselage_mass": self.fuselage_mass,
                    "fuselage_inertia": self.fuselage_inertia, "fuselage_cg": self.fuselage_cg,
                    "modes": self.modes, "sensor_points": self.sensor_points,
                    "sensor_directions": self.sensor_directions,
                    "restraint_point": self.restraint_point,
                    "restraint_stiffness": self.restraint_stiffness,
                    "restraint_loss_factor": self.restraint_loss_factor,
                    "baseline_damping": self.baseline_damping,
                    "eha_linear_damping": self.eha_linear_damping,
                    "blade_passing_frequency_hz": self.blade_passing_frequency_hz,
                    "other_path": self.other_path,
                    "eha_describing_amplitude_m": self.eha_describing_amplitude_m,
                    "name": self.name}

    # ---------------------------------------------------------------------------------
    # assembly
    # ---------------------------------------------------------------------------------
    @property
    def gear_ratio(self) -> float:
        """A/D of the struts' EHA [rad/m] = force per N m of an ideal actuator [N/(N m)]."""
        return self.eha.cylinder.piston_area / self.eha.pump.displacement

    def _fuselage_row(self, point: np.ndarray, direction: np.ndarray,
                      shapes: np.ndarray) -> np.ndarray:
        """Row mapping q to the fuselage displacement at ``point`` along ``direction``."""
        row = np.zeros(self._nq)
        row[6:9] = direction
        row[9:12] = -direction @ _skew(point - self.fuselage_cg)
        row[12:] = shapes @ direction
        return row

    def _gearbox_row(self, point: np.ndarray, direction: np.ndarray) -> np.ndarray:
        row = np.zeros(self._nq)
        row[0:3] = direction
        row[3:6] = -direction @ _skew(point - self.gearbox_cg)
        return row

    def _elements(self) -> list[dict[str, Any]]:
        """Per strut: stiffness, damping, inertance, torque gain and internal states."""
        k = self.eha.strut_stiffness
        g = self.gear_ratio
        out = []
        for a in self.actuators:
            el: dict[str, Any] = {"k": k, "c": self.baseline_damping, "m": 0.0, "g": 0.0,
                                      "A": np.zeros((0, 0)), "B": np.zeros((0, 3)),
                                      "C": np.zeros(0), "omega_row": np.zeros(0), "kind": a}
            if a == "force":
                el["g"] = g
            elif a == "isolator":
                el.update(c=0.0, m=k / (2.0 * math.pi * self.blade_passing_frequency_hz) ** 2,
                          g=g)
            elif a == "linear":
                from plants.linear import SingleDOF

                lin = self.eha.linear()
                sd = SingleDOF(k, lin.piston_area, lin.pump_displacement, lin.inertia,
                               self.eha_linear_damping, lin.rotary_damping, lin.bulk_modulus,
                               lin.fluid_volume)
                ss = sd.state_space()
                el.update(k=float(ss.D[0, 0]), c=float(ss.D[0, 1]), g=float(ss.D[0, 2]),
                          A=np.asarray(ss.A), B=np.asarray(ss.B), C=np.asarray(ss.C)[0],
                          omega_row=np.array([0.0, 1.0]), kind="linear")
            elif a in ("linearised", "nonlinear") or not isinstance(a, str):
                eha = self._resonant_eha(a)
                el.update(self._linearised(eha))
                if a != "linearised":
                    el.update(kind="nonlinear", nonlinear=eha)
            elif a == "runs_free":
                from plants.eha import ResonantEHA

                el.update(self._linearised(ResonantEHA(self.eha, free_play=True),
                                           centred=True), kind="runs_free", g=0.0)
                el["B"] = el["B"].copy()
                el["B"][:, 2] = 0.0  # unpowered: no torque reaches the rotor
            out.append(el)
        return out

    def _resonant_eha(self, a: Any) -> Any:
        """The ResonantEHA of an actuator entry: the instance itself, or for "nonlinear"
        the full model of ``eha`` (free play, friction, leakage, cavitation on); for
        "linearised" the same without free play (it has no linearisation)."""
        if not isinstance(a, str):
            return a
        from plants.eha import ResonantEHA

        return ResonantEHA(self.eha, free_play=(a == "nonlinear"))

    def _linearised(self, a: Any, centred: bool = False) -> dict[str, Any]:
        """Strut element from :meth:`plants.ResonantEHA.linearise` about zero torque
        (describing friction at ``eha_describing_amplitude_m`` and f_bp), its x, x_dot
        states moved to inputs. ``centred``: about the zero-torque state with the shaft
        twist in the middle of the free play (the rotor decoupled, ``"runs_free"``)."""
        op: Any = 0.0
        if centred:
            from plants.eha import STATE_NAMES

            op = a.equilibrium(0.0)
            op[STATE_NAMES.index("theta_m")] = op[STATE_NAMES.index("theta_p")]
        sys = a.linearise(op, amplitude_m=self.eha_describing_amplitude_m,
                          frequency_hz=self.blade_passing_frequency_hz)
        A, B, C, D = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
        nx = A.shape[0] - 2
        names = list(sys.state_labels)
        w_idx = names.index("omega_m")
        orow = np.zeros(nx)
        orow[w_idx] = 1.0
        return {"k": float(C[0, nx]), "c": float(C[0, nx + 1]), "g": float(D[0, 1]), "m": 0.0,
                "A": A[:nx, :nx], "B": np.column_stack([A[:nx, nx], A[:nx, nx + 1], B[:nx, 1]]),
                "C": C[0, :nx], "omega_row": orow, "kind": "linearised", "states": names[:nx]}

    def _build(self) -> None:
        nm = len(self.modes.names)
        self._nq = nq = 12 + nm
        M = np.zeros((nq, nq))
        K = np.zeros((nq, nq))
        Cd = np.zeros((nq, nq))
        M[0:3, 0:3] = self.gearbox_mass * np.eye(3)
        M[3:6, 3:6] = self.gearbox_inertia
        M[6:9, 6:9] = self.fuselage_mass * np.eye(3)
        M[9:12, 9:12] = self.fuselage_inertia
        md = self.modes
        w = 2.0 * math.pi * md.frequencies_hz
        M[12:, 12:] = np.diag(md.modal_masses)
        K[12:, 12:] = np.diag(md.modal_masses * w**2)
        Cd[12:, 12:] = np.diag(2.0 * md.damping_ratios * w * md.modal_masses)
        # struts
        self._b = np.zeros((4, nq))
        for i in range(4):
            gp, fp = self.strut_gearbox_points[i], self.strut_fuselage_points[i]
            e = gp - fp
            length = np.linalg.norm(e)
            if length <= 0:
                raise ValueError(f"GearboxAirframe: strut {i + 1} has zero length")
            e = e / length
            self._b[i] = self._gearbox_row(gp, e) - self._fuselage_row(fp, e, md.at_struts[:, i])
        self.strut_lengths = np.linalg.norm(self.strut_gearbox_points
                                            - self.strut_fuselage_points, axis=1)
        # restraint: three translations at the point, three relative rotations (rigid)
        c_r = self.restraint_loss_factor / (2.0 * math.pi * self.blade_passing_frequency_hz)
        for j in range(3):
            e = np.eye(3)[j]
            b = (self._gearbox_row(self.restraint_point, e)
                 - self._fuselage_row(self.restraint_point, e, md.at_restraint))
            K += self.restraint_stiffness[j] * np.outer(b, b)
            Cd += c_r * self.restraint_stiffness[j] * np.outer(b, b)
            b = np.zeros(nq)
            b[3 + j] = 1.0
            b[9 + j] = -1.0
            K += self.restraint_stiffness[3 + j] * np.outer(b, b)
            Cd += c_r * self.restraint_stiffness[3 + j] * np.outer(b, b)
        els = self._elements()
        self._els = els
        self._nonlinear = any("nonlinear" in el for el in els)
        if self._nonlinear:
            self._build_kernel(M.copy(), K.copy(), Cd.copy(), els)
        nz = [el["A"].shape[0] for el in els]
        self._z0 = np.concatenate([[0], np.cumsum(nz)]).astype(int)
        ntot = 2 * nq + int(self._z0[-1])
        self._nx = ntot
        for i, el in enumerate(els):
            bb = np.outer(self._b[i], self._b[i])
            K += el["k"] * bb
            Cd += el["c"] * bb
            M += el["m"] * bb
        Minv = np.linalg.inv(M)
        self._Minv = Minv
        A = np.zeros((ntot, ntot))
        A[:nq, nq:2 * nq] = np.eye(nq)
        A[nq:2 * nq, :nq] = -Minv @ K
        A[nq:2 * nq, nq:2 * nq] = -Minv @ Cd
        # inputs: hub (6), other-path force (1), torques (4)
        Bh = np.zeros((nq, 7))
        Bh[0:3, 0:3] = np.eye(3)
        Bh[3:6, 0:3] = _skew(self.hub_point - self.gearbox_cg)
        Bh[3:6, 3:6] = np.eye(3)
        if self.other_path is not None:
            op = self.other_path
            d = np.asarray(op.direction, float)
            d = d / np.linalg.norm(d)
            Bh[:, 6] = self._fuselage_row(np.asarray(op.point, float), d, md.at_other)
        Bt = np.zeros((nq, 4))
        B = np.zeros((ntot, 11))
        for i, el in enumerate(els):
            Bt[:, i] = -self._b[i] * el["g"]
            s0, s1 = 2 * nq + self._z0[i], 2 * nq + self._z0[i + 1]
            if s1 > s0:
                # force term of the internal states on the structure
                A[nq:2 * nq, s0:s1] = -Minv @ np.outer(self._b[i], el["C"])
                A[s0:s1, s0:s1] = el["A"]
                A[s0:s1, :nq] = np.outer(el["B"][:, 0], self._b[i])
                A[s0:s1, nq:2 * nq] = np.outer(el["B"][:, 1], self._b[i])
                B[s0:s1, 7 + i] = el["B"][:, 2]
        self._bh = Bh
        B[nq:2 * nq, :7] = Minv @ Bh
        B[nq:2 * nq, 7:] = Minv @ Bt
        # outputs: accelerations, strut forces, strokes, rotor speeds
        ms = self.n_sensors
        Cs = np.array([self._fuselage_row(self.sensor_points[j], self.sensor_directions[j],
                                          md.at_sensors[:, j]) for j in range(ms)])
        ny = ms + 12
        Cy = np.zeros((ny, ntot))
        Dy = np.zeros((ny, 11))
        Cy[:ms] = Cs @ A[nq:2 * nq]
        Dy[:ms] = Cs @ B[nq:2 * nq]
        for i, el in enumerate(els):
            r = ms + i
            b = self._b[i]
            Cy[r, :nq] = el["k"] * b
            Cy[r, nq:2 * nq] = el["c"] * b
            s0, s1 = 2 * nq + self._z0[i], 2 * nq + self._z0[i + 1]
            Cy[r, s0:s1] = el["C"]
            Dy[r, 7 + i] = el["g"]
            if el["m"]:
                Cy[r] += el["m"] * b @ A[nq:2 * nq]
                Dy[r] += el["m"] * b @ B[nq:2 * nq]
            Cy[ms + 4 + i, :nq] = b
            Cy[ms + 8 + i, s0:s1] = el["omega_row"]
        self._A, self._B, self._C, self._D = A, B, Cy, Dy
        self._Cs = Cs
        #: states of linear_model() (for a nonlinear airframe its linearisation's, not the
        #: compiled integrator's ``state_names``)
        self.linear_state_names = (tuple(f"q_{j}" for j in range(nq))
                                   + tuple(f"v_{j}" for j in range(nq))
                                   + tuple(f"z_{j}" for j in range(int(self._z0[-1]))))
        self.state_names = self.linear_state_names
        if self._nonlinear:
            from plants import _airframe_kernel as AK
            from plants.eha import STATE_NAMES

            eha_names = tuple(f"eha{i + 1}_{n}" for i, el in enumerate(self._els)
                              if "nonlinear" in el for n in STATE_NAMES[:AK.NE])
            # the structure's modal coordinates (q = structure_modes @ eta)
            self.state_names = (tuple(f"eta_{j}" for j in range(nq))
                                + tuple(f"eta_dot_{j}" for j in range(nq)) + eha_names
                                + ("step_size",))
        self._Phi: dict[Any, Any] = {}
        self._modal: tuple[np.ndarray, np.ndarray, list[int]] | None = None

    def _build_kernel(self, M: np.ndarray, K: np.ndarray, Cd: np.ndarray,
                      els: list[dict[str, Any]]) -> None:
        """Matrices of the compiled nonlinear integrator: the structure with the rigid /
        force / isolator struts assembled in, the nonlinear EHA struts left to their own
        right-hand side (their F_net includes the strut spring)."""
        from plants import _airframe_kernel as AK
        from plants import _eha_layout as EL

        nq = self._nq
        is_eha = np.zeros(4, dtype=np.bool_)
        tgain = np.zeros(4)
        k_el, c_el, m_el = np.zeros(4), np.zeros(4), np.zeros(4)
        params = np.zeros(4 * EL.N_PARAM)
        yo = np.zeros(4, dtype=np.int64)
        scales, bounds, angles, ehas = [], [], [], []
        for i, el in enumerate(els):
            if "nonlinear" in el:
                eha = el["nonlinear"]
                if eha.circuit != "enclosed" or eha.motor_mode != "torque" or eha.energy:
                    raise ValueError(f"GearboxAirframe.actuators[{i}]: the nonlinear airframe "
                                     "takes enclosed-circuit, torque-mode ResonantEHAs without "
                                     "energy bookkeeping")
                p = eha.parameter_vector
                if int(p[EL.P_NINT]) != AK.NE:
                    raise ValueError(f"GearboxAirframe.actuators[{i}]: {int(p[EL.P_NINT])} "
                                     f"integrated EHA states, the kernel takes {AK.NE}")
                params[i * EL.N_PARAM:(i + 1) * EL.N_PARAM] = p
                yo[i] = 2 * nq + AK.NE * len(ehas)
                scales.append(np.asarray(eha._scale, float)[:AK.NE])
                bounds.append(np.asarray(eha._bound, float)[:AK.NE])
                ang = np.zeros(AK.NE, dtype=np.bool_)
                ang[[EL.S_THM, EL.S_THP]] = True
                angles.append(ang)
                ehas.append(eha)
                is_eha[i] = True
                continue
            if el["A"].shape[0]:
                raise ValueError("GearboxAirframe: a nonlinear airframe mixes ResonantEHA "
                                 "struts only with 'rigid', 'force' and 'isolator' struts, "
                                 f"not {el['kind']!r}")
            bb = np.outer(self._b[i], self._b[i])
            K += el["k"] * bb
            Cd += el["c"] * bb
            M += el["m"] * bb
            tgain[i] = el["g"]
            k_el[i], c_el[i], m_el[i] = el["k"], el["c"], el["m"]
        n_e = len(ehas)
        modes = self._structure_modes(M, K, Cd)
        # error scales and divergence bounds of the modal coordinates: the physical ones
        # (1e-5 m and 1e-3 m/s, 1e6) through each mode's largest shape entry (an error
        # of eta_j at its scale moves no physical coordinate by more than 1e-5 m)
        peak = np.max(np.abs(modes["phi"]), axis=0)
        scale = np.concatenate([1e-5 / peak, 1e-3 / peak] + scales + [np.zeros(1)])
        bound = np.concatenate([1e6 / peak, 1e6 / peak] + bounds + [np.full(1, 1e300)])
        angle = np.concatenate([np.zeros(2 * nq, dtype=np.bool_)] + angles
                               + [np.zeros(1, dtype=np.bool_)])
        self._kern = {
            **modes, "is_eha": is_eha, "tgain": tgain,
            "k_el": k_el, "c_el": c_el, "m_el": m_el, "params": params, "yo": yo,
            "scale": scale, "bound": bound, "angle": angle,
            "n_y": 2 * nq + AK.NE * n_e + 1, "ehas": ehas,
            "locate": all(e.locate_kinks for e in ehas),
            "rtol": min(e.rtol for e in ehas), "max_steps": 200_000,
        }
        #: the structure's undamped, mass-normalised modes: the nonlinear state's first
        #: 2 nq entries are ``eta``, ``eta_dot`` with ``q = structure_modes @ eta``
        self.structure_modes = modes["phi"]

    def _structure_modes(self, M: np.ndarray, K: np.ndarray, Cd: np.ndarray
                         ) -> dict[str, Any]:
        """The structure of the compiled integrator in its undamped modes: ``Phi`` with
        ``Phi^T M Phi = I``, ``Phi^T K Phi = diag(om2)`` (``scipy.linalg.eigh``; the
        rigid-body eigenvalues, zero to rounding, |om2| < 1e-12 max, set to 0) and the
        modal damping ``Phi^T C Phi = diag(cdg) + cu^T diag(cw) cu``: ``cdg = c_r om2``
        with ``c_r`` the restraint's stiffness-proportional damping (``restraint_loss_factor
        / (2 pi f_bp)``) and the rest, the fuselage modes' damping and any isolator damper,
        by its eigenvectors with eigenvalues above 1e-12 of the largest (rank 4 for
        ``aw101_scale()``; the rest is rounding), padded with zero rows to a multiple of
        four. ``phi_inv = Phi^T M`` maps ``q`` to
        ``eta``."""
        from scipy.linalg import eigh

        M = 0.5 * (M + M.T)
        K = 0.5 * (K + K.T)
        Cd = 0.5 * (Cd + Cd.T)
        om2, phi = eigh(K, M)
        om2[np.abs(om2) < 1e-12 * np.max(np.abs(om2))] = 0.0
        cm = phi.T @ Cd @ phi
        c_r = self.restraint_loss_factor / (2.0 * math.pi * self.blade_passing_frequency_hz)
        cdg = c_r * om2
        lam, vec = np.linalg.eigh(0.5 * (cm + cm.T) - np.diag(cdg))
        big = np.max(np.abs(np.linalg.eigvalsh(cm)))
        keep = np.abs(lam) > 1e-12 * big
        nr = int(keep.sum())
        npad = 4 * ((nr + 3) // 4)  # the kernel takes the rows four at a time
        cu = np.zeros((npad, phi.shape[0]))
        cw = np.zeros(npad)
        cu[:nr] = vec[:, keep].T
        cw[:nr] = lam[keep]
        return {"phi": phi, "phi_inv": phi.T @ M, "om2": om2, "cdg": cdg, "cu": cu,
                "cut": np.ascontiguousarray(cu.T), "cw": cw}

    # ---------------------------------------------------------------------------------
    # linear model and frequency responses
    # ---------------------------------------------------------------------------------
    def linear_model(self, include_other_path: bool = False) -> ct.StateSpace:
        """The MIMO state-space model.

        Inputs ``F_x, F_y, F_z`` [N], ``M_x, M_y, M_z`` [N m] (hub), ``T_1..T_4`` [N m]
        (and ``F_other`` [N], the other-path force, when ``include_other_path``); outputs
        ``a_1..a_M`` [m/s^2], ``F_strut_1..4`` [N] (tension), ``stroke_1..4`` [m] (strut
        extension = EHA piston stroke), ``omega_m_1..4`` [rad/s] (EHA rotor speed, 0 for
        rigid / force / isolator struts).
        """
        cols = list(range(6)) + list(range(7, 11)) + ([6] if include_other_path else [])
        names = list(HUB_INPUTS) + list(self.input_names) + (
            ["F_other"] if include_other_path else [])
        return ct.ss(self._A, self._B[:, cols], self._C, self._D[:, cols], inputs=names,
                     outputs=list(self._out_linear), states=list(self.linear_state_names),
                     name=self.name)

    def _freq(self, frequency_hz: Any) -> np.ndarray:
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        if not np.isfinite(f).all() or np.any(f <= 0):
            raise ValueError(f"frequency_hz must be finite and > 0 [Hz], got {frequency_hz!r}")
        return f

    def frequency_response(self, frequency_hz: Any) -> np.ndarray:
        """Complex responses of all linear outputs to all 11 inputs (hub 6, other-path force,
        torques 4), shape (m, n_out_linear, 11)."""
        f = self._freq(frequency_hz)
        n = self._nx
        s = (2j * math.pi * f)[:, None, None]
        x = np.linalg.solve(s * np.eye(n) - self._A,
                            np.broadcast_to(self._B, (f.size,) + self._B.shape))
        return self._C @ x + self._D

    def secondary_path(self, frequency_hz: Any) -> np.ndarray:
        """T-matrix: accelerations per N m of each torque, complex (m, M, 4)
        [m/s^2 / (N m)], from :meth:`linear_model`."""
        return self.frequency_response(frequency_hz)[:, :self.n_sensors, 7:]

    def hub_response(self, frequency_hz: Any, include_other_path: bool = True) -> np.ndarray:
        """Accelerations per unit hub load, complex (m, M, 6) [m/s^2 per N or N m]; with
        ``include_other_path`` the other-path force (proportional to F_z) is added to the
        F_z column."""
        g = self.frequency_response(frequency_hz)[:, :self.n_sensors]
        h = g[:, :, :6].copy()
        if include_other_path and self.other_path is not None:
            op = self.other_path
            h[:, :, 2] += g[:, :, 6] * op.gain * np.exp(1j * op.phase_rad)
        return h

    def strut_force_path(self, frequency_hz: Any) -> np.ndarray:
        """Strut tensions per N m of each torque, complex (m, 4, 4) [N/(N m)]."""
        return self.frequency_response(frequency_hz)[:, self.n_sensors:self.n_sensors + 4, 7:]

    def disturbance_response(self, frequency_hz: Any, hub_loads: np.ndarray,
                             include_other_path: bool = True) -> np.ndarray:
        """Linear outputs (accelerations, strut forces, strokes, rotor speeds) for hub load
        vectors ``hub_loads`` (m, 6) complex at ``frequency_hz`` (m,), complex (m, n_out)."""
        f = self._freq(frequency_hz)
        h = np.asarray(hub_loads, dtype=complex).reshape(f.size, 6)
        g = self.frequency_response(f)
        out = np.einsum("mij,mj->mi", g[:, :, :6], h)
        if include_other_path and self.other_path is not None:
            op = self.other_path
            out += g[:, :, 6] * (op.gain * np.exp(1j * op.phase_rad) * h[:, 2])[:, None]
        return out

    def cosimulation_error(self, sample_rate_hz: float = 2000.0,
                           frequency_hz: float | None = None) -> dict[str, float]:
        """Why the struts and structure are integrated together: the error of a
        sample-delayed co-simulation of this (linear) plant.

        Co-simulation: over each sample the structure integrates with the strut tensions
        held at their start-of-sample values, and each EHA with its strut's extension and
        rate held likewise (both exactly, ZOH); the monolithic reference discretises the
        whole system exactly with the same ZOH hub load. Returns the spectral radius of the
        co-simulation's transition matrix (``spectral_radius``; > 1 is unstable) and, at
        ``frequency_hz`` (default the blade-passing frequency), the largest relative error
        of the accelerometers (``acceleration_error``, relative to their RMS) and of the
        strut forces (``strut_force_error``).
        """
        fs = check_value("sample_rate_hz", sample_rate_hz, "Hz")
        f = self.blade_passing_frequency_hz if frequency_hz is None else check_value(
            "frequency_hz", frequency_hz, "Hz")
        if self._nonlinear:
            raise ValueError("cosimulation_error: for the linear model (linear kinds) only")
        dt = 1.0 / fs
        nq, A, minv = self._nq, self._A, self._Minv
        n, m = A.shape[0], 2 * nq
        ass = A[:m, :m].copy()
        f_rows = np.zeros((4, n))
        for i, el in enumerate(self._els):
            b = self._b[i]
            ass[nq:, :nq] += minv @ np.outer(b, b) * el["k"]  # strut forces leave the
            ass[nq:, nq:] += minv @ np.outer(b, b) * el["c"]  # structure: held instead
            f_rows[i, :nq] = el["k"] * b
            f_rows[i, nq:m] = el["c"] * b
            f_rows[i, m + self._z0[i]:m + self._z0[i + 1]] = el["C"]
        big = np.zeros((m + nq, m + nq))
        big[:m, :m] = ass * dt
        big[nq:m, m:] = minv * dt
        e = expm(big)
        gs = e[:m, m:]
        D = np.zeros((n, n))
        D[:m, :m] = e[:m, :m]
        D[:m] += gs @ (-(self._b.T) @ f_rows)
        G = np.zeros((n, 7))
        G[:m] = gs @ self._bh
        nz = n - m
        if nz:
            bz = np.zeros((n, n))
            bz[:nz, :nz] = A[m:, m:] * dt
            bz[:nz, nz:] = A[m:, :m] * dt
            ez = expm(bz)
            D[m:, m:] = ez[:nz, :nz]
            D[m:, :m] = ez[:nz, nz:]
        bm = np.zeros((n + 7, n + 7))
        bm[:n, :n] = A * dt
        bm[:n, n:] = self._B[:, :7] * dt
        em = expm(bm)
        h7 = self._loads7(self.hub_loads_aw101((1,)))[0]
        z = np.exp(2j * math.pi * f * dt)
        yc = self._C @ np.linalg.solve(z * np.eye(n) - D, G @ h7)
        ym = self._C @ np.linalg.solve(z * np.eye(n) - em[:n, :n], em[:n, n:] @ h7)
        ms = self.n_sensors
        ref = math.sqrt(float(np.mean(np.abs(ym[:ms]) ** 2)))
        return {"spectral_radius": float(np.max(np.abs(np.linalg.eigvals(D)))),
                "acceleration_error": float(np.max(np.abs(yc[:ms] - ym[:ms])) / ref),
                "strut_force_error": float(np.max(np.abs(yc[ms:ms + 4] - ym[ms:ms + 4])
                                                  / np.abs(ym[ms:ms + 4])))}

    # ---------------------------------------------------------------------------------
    # controller information
    # ---------------------------------------------------------------------------------
    def torque_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-actuator peak and RMS command limits [N m]: the EHA motor's (from
        ``eha.motor``) for EHA kinds; for ideal force actuators and isolators Appendix A's
        35 kN dynamic load as ``35e3 / (A/D)`` (both); rigid struts: the motor's (their
        command has no effect)."""
        m = self.eha.motor
        peak, rms = [], []
        for el in self._els:
            if el["kind"] in ("force", "isolator"):
                lim = 35e3 / self.gear_ratio
                peak.append(lim)
                rms.append(lim / math.sqrt(2.0))
            else:
                peak.append(m.peak_torque)
                rms.append(m.continuous_torque)
        return np.array(peak), np.array(rms)

    def controller_info_data(self) -> dict[str, Any]:
        """Model knowledge for controllers (see docs/airframe.md).

        Keys: ``secondary_path`` (T-matrix, :meth:`secondary_path`, from the linear model),
        ``hub_response`` (:meth:`hub_response`), ``strut_force_path``,
        ``torque_limit_nm`` / ``rms_torque_limit_nm`` (smallest per-actuator peak / RMS
        limit [N m]), ``torque_limits_nm`` / ``rms_torque_limits_nm`` (per actuator),
        ``baseline_stiffness_n_per_m`` (strut, 100 kN/mm), ``baseline_damping_n_s_per_m``,
        ``power_limit_w`` (750 W per strut, Appendix A), ``stroke_limit_m`` (0.35 mm
        amplitude, Appendix A), ``actuator_kinds``, ``force_per_torque`` (A/D [N/(N m)]),
        ``motor_inertia`` [kg m^2], ``torque_constant`` [N m/A], ``back_emf_constant``
        [V s/rad], ``resistance`` [ohm], ``sensor_weights`` (ones, M), ``sensor_names``,
        ``input_names``, ``linear_model`` (the callable :meth:`linear_model`),
        ``lost_actuator_model`` (a callable of the lost actuators' indices returning
        ``secondary_path`` and ``linear_model`` of :meth:`with_lost_actuators`: the
        controllers' model once they find a loss).
        """
        peak, rms = self.torque_limits()
        m = self.eha.motor
        return {
            "secondary_path": self.secondary_path,
            "hub_response": self.hub_response,
            "strut_force_path": self.strut_force_path,
            "torque_limit_nm": float(peak.min()),
            "rms_torque_limit_nm": float(rms.min()),
            "torque_limits_nm": tuple(float(v) for v in peak),
            "rms_torque_limits_nm": tuple(float(v) for v in rms),
            "baseline_stiffness_n_per_m": self.eha.strut_stiffness,
            "baseline_damping_n_s_per_m": self.baseline_damping,
            "power_limit_w": 750.0,
            "stroke_limit_m": 0.35e-3,
            "actuator_kinds": tuple(el["kind"] for el in self._els),
            "force_per_torque": self.gear_ratio,
            "motor_inertia": m.inertia,
            "torque_constant": m.torque_constant,
            "back_emf_constant": m.back_emf_constant,
            "resistance": m.resistance,
            "sensor_weights": tuple([1.0] * self.n_sensors),
            "sensor_names": self.sensor_names,
            "input_names": self.input_names,
            "linear_model": self.linear_model,
            "lost_actuator_model": self._lost_actuator_model,
        }

    def _lost_actuator_model(self, lost: Sequence[int]) -> dict[str, Any]:
        """``secondary_path`` and ``linear_model`` of :meth:`with_lost_actuators`
        (empty when the copy is this airframe)."""
        m = self.with_lost_actuators(lost)
        if m is self:  # no free play to open: the model holds as it is
            return {}
        return {"secondary_path": m.secondary_path, "linear_model": m.linear_model}

    # ---------------------------------------------------------------------------------
    # Plant protocol
    # ---------------------------------------------------------------------------------
    def reset(self, scenario: Any = None) -> np.ndarray:
        """Initial state; stores the scenario's hub loads (used when a Drive carries none).

        With ``start_steady`` (default True) the state is the periodic steady response to
        the scenario's hub loads at its initial rotor speed (torque zero), so a run starts
        in the rigid-to-passive vibration instead of ringing up lightly damped fuselage
        modes; otherwise zero. (The particular-solution cache is keyed on rate, orders and
        loads, so it is kept across resets.)"""
        x0 = np.zeros(self._nx)
        if scenario is not None and getattr(scenario, "hub_load_array", None) is not None:
            self._hub = scenario.hub_load_array
            self._orders = scenario.orders
            if self.start_steady:
                w0 = float(scenario.omega(0.0))
                P, _ = self._particular(w0, self._orders, self._hub)
                x0 = np.exp(1j * self._orders * float(scenario.phase(0.0))) @ P
                x0 = x0.imag
        else:
            self._hub, self._orders = None, None
        if self._nonlinear:
            return self._nonlinear_state(x0)
        return x0

    def _nonlinear_state(self, x_lin: np.ndarray) -> np.ndarray:
        """Kernel state from a linear-model state: structure as is, each EHA at its
        zero-torque equilibrium plus the linearised model's state deviations."""
        from plants import _airframe_kernel as AK
        from plants.eha import STATE_NAMES

        nq = self._nq
        y = np.zeros(self._kern["n_y"])
        pinv = self._kern["phi_inv"]  # the structure in its modes (_structure_modes)
        y[:nq] = pinv @ x_lin[:nq]
        y[nq:2 * nq] = pinv @ x_lin[nq:2 * nq]
        off = 2 * nq
        for i, el in enumerate(self._els):
            if "nonlinear" not in el:
                continue
            eq = el["nonlinear"].equilibrium(0.0)[:AK.NE].copy()
            z = x_lin[2 * nq + self._z0[i]:2 * nq + self._z0[i + 1]]
            for name, dz in zip(el["states"], z):
                eq[STATE_NAMES.index(name)] += dz
            y[off:off + AK.NE] = eq
            off += AK.NE
        return y

    def outputs(self, state: np.ndarray) -> np.ndarray:
        """Outputs of a state with zero inputs (used for the measurement at t_0)."""
        if self._nonlinear:
            out = np.zeros(len(self.output_names))
            if self._hub is not None:
                self._kernel_outputs(np.array(state, float), 0.0, 0.0, 0.0, np.zeros(4), out)
            return out
        y = self._C @ np.asarray(state, float)
        return np.concatenate([y, np.zeros(4)])

    def _discrete(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Dense ZOH ``(Phi, Gamma)`` of the torque inputs over ``dt``, computed on the
        balanced matrix (``D^-1 A D``, :func:`scipy.linalg.matrix_balance`): the states
        span metres to pascals, and ``expm`` of the unbalanced matrix is ~1e-8 off for the
        linearised EHAs (the block-diagonal path agrees with the balanced one to 1e-13)."""
        hit = self._Phi.get(dt)
        if hit is None:
            from scipy.linalg import matrix_balance

            n, nu = self._nx, 4
            _, (sc, _) = matrix_balance(self._A, permute=False, separate=True)
            big = np.zeros((n + nu, n + nu))
            big[:n, :n] = self._A / sc[:, None] * sc[None, :] * dt
            big[:n, n:] = self._B[:, 7:] / sc[:, None] * dt
            e = expm(big)
            hit = (np.ascontiguousarray(sc[:, None] * e[:n, :n] / sc[None, :]),
                   np.ascontiguousarray(sc[:, None] * e[:n, n:]))
            self._Phi[dt] = hit
        return hit

    def _loads7(self, hub: np.ndarray) -> np.ndarray:
        """(n_orders, 7): hub loads plus the other-path force per order."""
        h7 = np.zeros((hub.shape[0], 7), complex)
        h7[:, :6] = hub
        if self.other_path is not None:
            op = self.other_path
            h7[:, 6] = op.gain * np.exp(1j * op.phase_rad) * hub[:, 2]
        return h7

    def _particular(self, omega: float, orders: np.ndarray, hub: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Per order: state amplitude P (n,) and output feedthrough amplitude (ny,),
        complex, of the steady response to the loads at rate ``omega``."""
        omega = round(omega, 7)  # rates equal to 1e-7 rad/s share one solution (exactness
        # of the phase advance is kept: it uses the unrounded rate)
        key = (omega, orders.tobytes(), hub.tobytes())
        hit = self._cache.get(key)
        if hit is None:
            h7 = self._loads7(hub)
            n = self._nx
            P = np.empty((orders.size, n), complex)
            for j, o in enumerate(orders):
                s = 1j * o * omega
                P[j] = np.linalg.solve(s * np.eye(n) - self._A, self._B[:, :7] @ h7[j])
            Dh = h7 @ self._D[:, :7].T  # (n_orders, ny)
            hit = (P, Dh)
            if len(self._cache) > 4096:
                self._cache.clear()
            self._cache[key] = hit
        return hit

    def _drive_loads(self, drive: Drive | None) -> tuple[np.ndarray, np.ndarray]:
        hub = getattr(drive, "hub_loads", None) if drive is not None else None
        if hub is not None:
            return np.asarray(drive.orders, float), np.asarray(hub, complex)
        if self._hub is None:
            raise ValueError("GearboxAirframe: no hub loads - give the Scenario hub_loads "
                             "(plants.hub_load_scenario) or a Drive with hub_loads")
        return self._orders, self._hub

    def _power(self, torque: np.ndarray, omega_m: np.ndarray) -> np.ndarray:
        m = self.eha.motor
        i = torque / m.torque_constant
        return m.resistance * i * i - m.back_emf_constant * omega_m * i

    def _step_terms(self, omega: float, dt: float, orders: np.ndarray, hub: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Per (rate, dt, loads): ``W`` (n_orders, nx + ny) complex with ``Im(e0 @ W)`` the
        load terms of state and outputs for a sample starting at phase phi0 (``e0 =
        exp(1j orders phi0)``), and ``Cy`` = [C Phi, C Gamma + D_T] stacked for speed."""
        key = ("step", round(omega, 7), dt, orders.tobytes(), hub.tobytes())
        hit = self._cache.get(key)
        if hit is None:
            phi_m, gam = self._discrete(dt)
            P, Dh = self._particular(omega, orders, hub)
            rot = np.exp(1j * orders * omega * dt)[:, None]
            wx = rot * P - P @ phi_m.T
            # y1 = C x1 + D u + Im(e1 Dh) with x1 = Phi x0 + Gamma u + Im(e0 wx)
            wy = wx @ self._C.T + rot * Dh
            hit = (np.ascontiguousarray(np.concatenate([wx, wy], axis=1)),
                   np.ascontiguousarray(self._C @ phi_m),
                   np.ascontiguousarray(self._C @ gam + self._D[:, 7:]))
            self._cache[key] = hit
        return hit

    def advance(self, state: np.ndarray, t0: float, dt: float, command: np.ndarray,
                drive: Drive) -> tuple[np.ndarray, np.ndarray]:
        """Integrate one sample exactly (module docstring); outputs at ``t0 + dt``."""
        x = np.asarray(state, dtype=float)
        u = np.asarray(command, dtype=float).reshape(-1)
        # (the finiteness checks sum python floats: numpy's sum of a 4-vector costs more
        # than the nonlinear airframe's whole per-sample bookkeeping should)
        if u.shape != (4,) or not math.isfinite(sum(u.tolist())) or x.shape != (
                self._ny_state,):
            raise ValueError(f"command must be 4 finite torques [N m] and the state of shape "
                             f"({self._ny_state},); got {command!r}, {np.shape(state)}")
        if not (isinstance(dt, float) and dt > 0.0):
            dt = check_value("dt", dt, "s")
        orders, hub = self._drive_loads(drive)
        if self._nonlinear:
            return self._kernel_step(x, float(t0), dt, u, float(drive.phase0),
                                     float(drive.omega), orders, hub)
        phi_m, gam = self._discrete(dt)
        w_load, c_phi, c_u = self._step_terms(float(drive.omega), dt, orders, hub)
        m = self.eha.motor
        from plants._airframe_kernel import linear_step

        x1, out = linear_step(phi_m, gam, c_phi, c_u, w_load,
                        orders, float(drive.phase0), x, u, m.resistance / m.torque_constant**2,
                        m.back_emf_constant / m.torque_constant)
        if not math.isfinite(out.sum()):
            from acsr.loop import SimulationError

            raise SimulationError(f"{self.name}: non-finite outputs at t = {t0 + dt:.6g} s",
                                  t0 + dt)
        return x1, out

    def advance_many(self, state: np.ndarray, t0: float, dt: float, commands: np.ndarray,
                     phase0: np.ndarray, omega: np.ndarray, orders: np.ndarray,
                     amplitudes: np.ndarray, phases: np.ndarray, first_index: int = 0
                     ) -> tuple[np.ndarray, np.ndarray]:
        """Run n samples open loop (acsr.protocols); hub loads from the last reset.

        ``first_index``: the block's first sample within a run that starts at ``t0`` [-]
        (sample ``k`` starts at ``t0 + (first_index + k) dt``, the time :meth:`advance`
        is given for it in a per-sample loop, so that the nonlinear airframe advanced
        block by block gives the per-sample run's bits: :attr:`block_advance`). The
        linear airframe's samples depend on the phases alone, not on ``t0``."""
        if isinstance(first_index, (bool, np.bool_)) or not isinstance(
                first_index, (int, np.integer)) or first_index < 0:
            raise ValueError(f"first_index = {first_index!r} - integer sample index >= 0 [-]")
        if self._hub is None:
            raise ValueError("GearboxAirframe.advance_many: reset(scenario) with hub_loads "
                             "first")
        x = np.asarray(state, dtype=float)
        cmds = np.asarray(commands, dtype=float).reshape(-1, 4)
        ph0 = np.asarray(phase0, float).reshape(-1)
        om = np.asarray(omega, float).reshape(-1)
        n = cmds.shape[0]
        dt = check_value("dt", dt, "s")
        orders_h, hub = self._orders, self._hub
        if self._nonlinear:
            return self._kernel_advance(x, float(t0), dt, cmds, ph0, om, orders_h, hub,
                                        many=True, first_index=int(first_index))
        md = self._modal_discrete(dt)
        n_x, ny = self._nx, self._C.shape[0]
        if n == 0:
            return x.copy(), np.empty((0, ny + 4))
        om_r = np.round(om, 7)
        if om_r.min() == om_r.max():  # constant rotor speed: one rate
            uniq, inv = om_r[:1], np.zeros(n, dtype=np.int64)
        else:
            uniq, inv = np.unique(om_r, return_inverse=True)
        pm = np.empty((uniq.size, orders_h.size, n_x), complex)
        yp = np.empty((uniq.size, orders_h.size, ny), complex)
        for j, w in enumerate(uniq):
            P, Dh = self._particular(float(w), orders_h, hub)
            pm[j] = P @ md["T_inv"].T  # particular solutions in modal coordinates
            yp[j] = P @ self._C.T + Dh  # and their outputs
        rate = np.ascontiguousarray(inv.reshape(-1), dtype=np.int64)
        e0 = np.exp(1j * orders_h * ph0[0])
        xt = md["T_inv"] @ x - (e0 @ pm[rate[0]]).imag
        int_orders = _integer_orders(orders_h)
        # the output product's matrix: [C[:, c_lo:], D (if any), Im Y, Re Y]^T (Y of the
        # one rate; zero with several, which the kernel adds per sample)
        multi = uniq.size > 1
        yrows = np.zeros((2, orders_h.size, ny)) if multi else np.stack([yp[0].imag,
                                                                           yp[0].real])
        use_d = bool(np.any(md["d_t"] != 0.0))
        out_mat = np.concatenate([md["c_t"][md["c_lo"]:]]
                                 + ([md["d_t"]] if use_d else [])
                                 + [yrows.reshape(-1, ny)], axis=0)
        out = np.empty((n, ny + 4))
        x_end = np.empty(n_x)
        m = self.eha.motor
        from plants._modal_kernel import modal_run

        bad = modal_run(md["phi"], md["blk"], md["forced"], md["seen"], md["pairs"], md["nd"],
                        md["gam_t"], md["g_lo"], md["c_lo"], out_mat, use_d, multi,
                        np.ascontiguousarray(pm.real), np.ascontiguousarray(pm.imag),
                        np.ascontiguousarray(yp.real), np.ascontiguousarray(yp.imag), rate,
                        np.ascontiguousarray(ph0), np.ascontiguousarray(om), dt,
                        np.ascontiguousarray(orders_h, dtype=float), int_orders, xt,
                        np.ascontiguousarray(cmds), m.resistance / m.torque_constant**2,
                        m.back_emf_constant / m.torque_constant, out, x_end)
        if bad >= 0:
            from acsr.loop import SimulationError

            t_bad = t0 + (bad + 1) * dt
            raise SimulationError(f"{self.name}: non-finite outputs at t = {t_bad:.6g} s",
                                  t_bad)
        return md["T"] @ x_end, out

    def _modal_discrete(self, dt: float) -> dict[str, Any]:
        """Exact ZOH discretisation of the torque inputs over ``dt`` in the block-diagonal
        coordinates ``x = T x_m`` of :func:`plants._modal.block_diagonal_form` (each block
        by its own ``expm([[A_i, B_i], [0, 0]] dt)``), for
        :func:`plants._modal_kernel.modal_run`: output matrices transposed; entries of
        ``Gamma`` rows and ``C`` columns below 1e-12 of the largest in that column of
        ``C`` / over ``Gamma`` dropped (rounding residue: the rigid-body modes feel no
        torque and show in no output). The result must reproduce the dense balanced
        discretisation (:meth:`_blocks_agree`); where it does not, or the form is refused,
        the dense matrix is stepped as one block."""
        key = ("modal", dt)
        hit = self._Phi.get(key)
        if hit is not None:
            return hit
        from plants._modal import block_diagonal_form, block_ranges

        n, nu = self._nx, 4
        if self._modal is None:
            form = block_diagonal_form(self._A)
            self._modal = form if form is not None else (np.eye(n), np.eye(n), [n])
        phi_d, gam_d = self._discrete(dt)
        T, T_inv, sizes = self._modal
        Am = T_inv @ self._A @ T
        Bm = T_inv @ self._B[:, 7:]
        phi = np.zeros((n, n))
        gam = np.zeros((n, nu))
        for a, b in block_ranges(sizes):
            k = b - a
            big = np.zeros((k + nu, k + nu))
            big[:k, :k] = Am[a:b, a:b] * dt
            big[:k, k:] = Bm[a:b] * dt
            e = expm(big)
            phi[a:b, a:b] = e[:k, :k]
            gam[a:b] = e[:k, k:]
        cm = self._C @ T
        cmax = np.max(np.abs(cm), axis=1, keepdims=True)
        cm[np.abs(cm) <= 1e-12 * cmax] = 0.0
        gam[np.abs(gam) <= 1e-12 * np.max(np.abs(gam))] = 0.0
        if len(sizes) > 1 and not self._blocks_agree(phi @ T_inv, gam, cm, T, phi_d, gam_d):
            T, T_inv, sizes = np.eye(n), np.eye(n), [n]
            phi, gam, cm = phi_d.copy(), gam_d.copy(), self._C.copy()
        # order the coordinates for the kernel: blocks larger than 2 (and a lone 1x1)
        # first, those no torque reaches and no output sees leading, then the 2x2 blocks
        # (1x1 blocks paired as diagonal 2x2 ones) as first components, second components
        ranges = block_ranges(sizes)
        ones = [r for r in ranges if r[1] - r[0] == 1]
        twos = [(a, a + 1) for a, b in ranges if b - a == 2]
        twos += [(ones[2 * i][0], ones[2 * i + 1][0]) for i in range(len(ones) // 2)]
        dense = [r for r in ranges if r[1] - r[0] > 2] + ones[2 * (len(ones) // 2):]
        dense.sort(key=lambda r: bool(np.any(gam[r[0]:r[1]]) or np.any(cm[:, r[0]:r[1]])))
        perm = [i for a, b in dense for i in range(a, b)]
        nd = len(perm)
        perm += [p[0] for p in twos] + [p[1] for p in twos]
        perm = np.array(perm, dtype=np.int64)
        T, T_inv = T[:, perm], T_inv[perm]
        phi, gam, cm = phi[np.ix_(perm, perm)], gam[perm], cm[:, perm]
        blk = np.zeros((len(dense), 2), dtype=np.int64)
        lo = 0
        for b, (a0, b0) in enumerate(dense):
            blk[b] = (lo, lo + b0 - a0)
            lo += b0 - a0
        m = len(twos)
        i0, i1 = nd + np.arange(m), nd + m + np.arange(m)
        pairs = np.ascontiguousarray(np.array([phi[i0, i0], phi[i0, i1], phi[i1, i0],
                                               phi[i1, i1]]).reshape(4, m))
        rows = np.flatnonzero(np.any(gam != 0.0, axis=1))
        cols = np.flatnonzero(np.any(cm != 0.0, axis=0))
        hit = {"T": T, "T_inv": T_inv, "phi": phi, "blk": blk,
               "forced": np.array([np.any(gam[a:b] != 0.0) for a, b in blk], dtype=np.bool_),
               "seen": np.array([np.any(cm[:, a:b] != 0.0) for a, b in blk], dtype=np.bool_),
               "pairs": pairs, "nd": nd, "gam_t": np.ascontiguousarray(gam.T),
               "g_lo": int(rows[0]) if rows.size else n, "c_t": np.ascontiguousarray(cm.T),
               "c_lo": int(cols[0]) if cols.size else n,
               "d_t": np.ascontiguousarray(self._D[:, 7:].T), "sizes": tuple(sizes)}
        self._Phi[key] = hit
        return hit

    def _blocks_agree(self, phi_ti: np.ndarray, gam: np.ndarray, cm: np.ndarray,
                      T: np.ndarray, phi_d: np.ndarray, gam_d: np.ndarray,
                      tol: float = 1e-11) -> bool:
        """Whether the block-diagonal step (``phi_ti`` = Phi_m T^-1, ``gam`` = Gamma_m,
        ``cm`` = C T as stepped) equals the dense one to ``tol``: in each output row
        (``C Phi``, ``C Gamma + D``) relative to that row, and in the balanced state
        (``D^-1 Phi D``, ``D^-1 Gamma``) relative to its largest entry."""
        from scipy.linalg import matrix_balance

        _, (sc, _) = matrix_balance(self._A, permute=False, separate=True)
        C, D = self._C, self._D[:, 7:]
        for a, b in ((cm @ phi_ti, C @ phi_d), (cm @ gam + D, C @ gam_d + D)):
            if np.any(np.max(np.abs(a - b), axis=1) > tol * np.max(np.abs(b), axis=1)):
                return False
        phi, g = T @ phi_ti, T @ gam
        for a, b in ((phi / sc[:, None] * sc[None, :], phi_d / sc[:, None] * sc[None, :]),
                     (g / sc[:, None], gam_d / sc[:, None])):
            if np.max(np.abs(a - b)) > tol * np.max(np.abs(b)):
                return False
        return True

    def _kernel_args(self, orders: np.ndarray, hub: np.ndarray) -> tuple:
        key = (id(orders), id(hub))
        hit = self._kargs.get(key)
        if hit is not None and hit[0] is orders and hit[1] is hub:
            return hit[2]
        h7 = self._loads7(np.asarray(hub, complex))
        kn = self._kern
        # the structure as the kernel's _rhs takes it, in modal coordinates: the hub
        # loads' modal forces per order, the strut rows b Phi (and transposed), the
        # stiffness and damping (_structure_modes)
        g7 = kn["phi"].T @ self._bh  # (nq, 7)
        bphi = np.ascontiguousarray(self._b @ kn["phi"])
        args = (np.asarray(orders, float), np.ascontiguousarray(h7.real @ g7.T),
                np.ascontiguousarray(h7.imag @ g7.T), bphi, kn["om2"],
                np.ascontiguousarray(bphi.T), kn["cdg"], kn["cu"], kn["cut"], kn["cw"], bphi,
                kn["is_eha"], kn["tgain"], _integer_orders(orders),
                np.ascontiguousarray(self._Cs @ kn["phi"]))
        self._kargs = {key: (orders, hub, args)}  # keep the objects: ids stay theirs
        return args

    def _kernel_outputs(self, y, t, phase0, omega, cmd, out) -> None:
        from plants import _airframe_kernel as AK

        kn = self._kern
        (orders, gre, gim, mbt, om2, bt, cdg, cu, cut, cw, bmat, is_eha, tgain, int_o,
         cs) = self._kernel_args(self._orders, self._hub)
        AK.outputs_at(y, t, phase0, omega, orders, int_o, gre, gim, kn["params"], mbt, om2,
                      bt, cdg, cu, cut, cw, bmat, is_eha, tgain, cmd, kn["yo"], self._nq,
                      kn["scale"], kn["bound"], kn["angle"], cs, kn["k_el"], kn["c_el"],
                      kn["m_el"], out)

    def _kernel_fixed(self, orders: np.ndarray, hub: np.ndarray) -> tuple:
        """The arguments of ``AK.advance_many`` between ``omega`` and ``outs`` (the
        structure, the EHAs, the tolerances: fixed per hub loads), as one tuple kept
        with the loads it was built for (the per-sample :meth:`advance` passes it on
        instead of assembling 24 arguments each sample)."""
        hit = self._kfixed
        if hit is not None and hit[0] is orders and hit[1] is hub:
            return hit[2]
        (orders_a, gre, gim, mbt, om2, bt, cdg, cu, cut, cw, bmat, is_eha, tgain, int_o,
         cs) = self._kernel_args(orders, hub)
        kn = self._kern
        fixed = (orders_a, int_o, gre, gim, kn["params"], mbt, om2, bt, cdg, cu, cut, cw, bmat,
                 is_eha, tgain, kn["yo"], self._nq, kn["rtol"], kn["scale"], kn["bound"],
                 kn["angle"], kn["locate"], kn["max_steps"], cs, kn["k_el"], kn["c_el"],
                 kn["m_el"])
        self._kfixed = (orders, hub, fixed)
        return fixed

    def _kernel_failed(self, status: int, t: float) -> None:
        from acsr.loop import SimulationError

        reason = {1: "non-finite state", 2: "a state beyond its divergence bound",
                  3: "step-size underflow", 4: "too many steps"}.get(status, "failure")
        raise SimulationError(f"{self.name}: nonlinear airframe integrator failed at "
                              f"t = {t:.9g} s ({reason})", t)

    def _kernel_step(self, x, t0, dt, u, phase0, omega, orders, hub):
        """One sample of the nonlinear airframe (:meth:`advance`): the compiled
        ``advance_many`` on one row, its fixed arguments from :meth:`_kernel_fixed`."""
        from plants import _airframe_kernel as AK

        y = np.array(x, dtype=float)
        if y.shape != (self._ny_state,) or not math.isfinite(sum(y.tolist())):
            raise ValueError(f"state must be finite, shape ({self._ny_state},); got "
                             f"{np.shape(x)}")
        fixed = self._kernel_fixed(orders, hub)
        outs = np.empty((1, self._n_out))
        # (the command as a one-row view: the kernel copies each row before use)
        status, _, t = AK.advance_many(y, t0, dt, np.ascontiguousarray(u).reshape(1, 4),
                                       np.array([phase0]), np.array([omega]), *fixed, outs, 0)
        if status != 0:
            self._kernel_failed(status, t)
        return y, outs[0]

    def _kernel_advance(self, x, t0, dt, cmds, ph0, om, orders, hub, many=False,
                        first_index=0):
        from plants import _airframe_kernel as AK

        y = np.array(x, dtype=float)
        if y.shape != (self._ny_state,) or not math.isfinite(sum(y.tolist())):
            raise ValueError(f"state must be finite, shape ({self._ny_state},); got "
                             f"{np.shape(x)}")
        fixed = self._kernel_fixed(orders, hub)
        outs = np.zeros((cmds.shape[0], self._n_out))
        status, _, t = AK.advance_many(y, t0, dt, np.ascontiguousarray(cmds, float),
                                       np.ascontiguousarray(ph0, float),
                                       np.ascontiguousarray(om, float), *fixed, outs,
                                       first_index)
        if status != 0:
            self._kernel_failed(status, t)
        return y, (outs if many else outs[0])

    def describe(self) -> dict[str, Any]:
        """JSON-able description."""
        return {"class": type(self).__name__, "name": self.name,
                "actuators": [el["kind"] for el in self._els],
                "n_sensors": self.n_sensors, "gearbox_mass": self.gearbox_mass,
                "fuselage_mass": self.fuselage_mass,
                "modes_hz": self.modes.frequencies_hz.tolist(),
                "strut_stiffness": self.eha.strut_stiffness}


def _integer_orders(orders: np.ndarray) -> bool:
    """Whether every order is an integer in 0..64 (harmonics by powers of exp(1j phi))."""
    o = np.asarray(orders, float)
    return bool(o.size and np.all(o == np.round(o)) and o.min() >= 0 and o.max() <= 64)


def _beam_modes(m_f: float, ixx: float, length: float, feet: np.ndarray, sensors: np.ndarray,
                restraint: np.ndarray, other: np.ndarray) -> FuselageModes:
    """The preset's four elastic modes: 1st vertical and lateral bending, 1st torsion, 2nd
    vertical bending of a uniform free-free beam / rod of ``length`` [m] centred on the
    fuselage CG, uniform mass ``m_f`` [kg] (modal mass = m_f for mean-square-1 shapes) and
    roll inertia ``ixx`` [kg m^2] (torsion modal inertia ixx for a mean-square-1 shape)."""
    names = ("vertical_bending_1", "lateral_bending_1", "torsion_1", "vertical_bending_2")
    freqs = np.array([8.0, 10.0, 13.0, 16.5])
    zeta = np.full(4, 0.02)
    masses = np.array([m_f, m_f, ixx, m_f])

    def shape(points: np.ndarray) -> np.ndarray:
        pts = np.atleast_2d(points)
        xi = np.clip(pts[:, 0] / length + 0.5, 0.0, 1.0)
        out = np.zeros((4, len(pts), 3))
        out[0, :, 2] = free_free_beam_shape(1, xi)
        out[1, :, 1] = free_free_beam_shape(1, xi)
        tw = math.sqrt(2.0) * np.cos(math.pi * xi)  # free-free rod, mean square 1
        out[2, :, 1] = -tw * pts[:, 2]  # rotation about x: u = theta x r
        out[2, :, 2] = tw * pts[:, 1]
        out[3, :, 2] = free_free_beam_shape(2, xi)
        return out

    return FuselageModes(names=names, frequencies_hz=freqs, damping_ratios=zeta,
                         modal_masses=masses, at_struts=shape(feet), at_sensors=shape(sensors),
                         at_restraint=shape(restraint)[:, 0], at_other=shape(other)[:, 0])

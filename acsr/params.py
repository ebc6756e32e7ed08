"""Physical parameter sets of the Resonant EHA, the piezo pump and the rotorcraft sizes.

Every parameter set is a frozen dataclass in SI units; each field carries its unit and
the check it must pass in its metadata, and ``__post_init__`` validates all of them, so
a bad value raises ``ValueError`` naming the field, the value and the unit before any
computation. Variants are made with :func:`dataclasses.replace`. Presets are named after
the thesis table they come from (Henderson, Bath 2012).

Catalogue
---------
LinearEHAParams     lumped zero/single-DOF parameters: ``table_4_1()``, ``table_6_1()``
MotorParams         BLDC motor (eq 4.16-4.18, Table 5.2 / Table 5.1)
PumpParams          gear pump: displacement, leakage, friction, free play (4.19-4.20, 5.5-5.6)
CylinderParams      double-ended cylinder and its seal friction (4.25-4.28)
HydraulicParams     fluid, chambers, system and vapour pressure (4.25-4.26, 4.31-4.32)
PoppetValveParams   passive poppet check valve (3.11-3.19); shared by the refeeding
                    circuit and the piezo pump
RefeedingParams     hose accumulator and check valves (4.21-4.24)
EHAParams           the whole nonlinear plant: ``table_4_2()``, ``table_5_2()``
PiezoPumpParams     piezo pump of Chapter 3: ``table_3_1()``
RotorcraftSize      one column of Appendix B/C: ``appendix_sizes()``

``load_toml(path)`` / ``save_toml(params, path)`` read and write any of them; a misspelt
key is an error.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from acsr import units as u

__all__ = [
    "param",
    "ParamsBase",
    "LinearEHAParams",
    "MotorParams",
    "PumpParams",
    "CylinderParams",
    "HydraulicParams",
    "PoppetValveParams",
    "RefeedingParams",
    "EHAParams",
    "PiezoPumpParams",
    "RotorcraftSize",
    "appendix_sizes",
    "motor_rotor_inertia",
    "load_toml",
    "save_toml",
    "check_value",
    "check_int",
    "check_bool",
    "check_choice",
]

_CHECKS = ("positive", "nonnegative", "finite", "ratio", "unit_interval")


def param(unit: str, check: str = "positive", doc: str = "", default: Any = dataclasses.MISSING):
    """A dataclass field carrying its unit and validity check.

    Parameters
    ----------
    unit : str
        The SI unit, e.g. ``"N/m"``; ``"-"`` for dimensionless.
    check : {"positive", "nonnegative", "finite", "ratio", "unit_interval"}
        ``positive``: finite and > 0; ``nonnegative``: finite and >= 0; ``finite``: any
        finite real; ``ratio``: a damping-like ratio, finite and >= 0;
        ``unit_interval``: finite, in [0, 1].
    doc : str
        One-line description.
    """
    if check not in _CHECKS:
        raise ValueError(f"unknown check {check!r}")
    md = {"unit": unit, "check": check, "doc": doc}
    if default is dataclasses.MISSING:
        return field(metadata=md)
    return field(default=default, metadata=md)


def check_value(name: str, value: Any, unit: str, check: str = "positive") -> float:
    """Validate one scalar; raise ``ValueError`` naming field, value and unit.

    Used by the parameter dataclasses and by constructors that take plain floats
    (e.g. :class:`plants.ZeroDOF`). Accepted: Python and numpy ints and floats (and 0-d
    numeric arrays); refused: ``None``, booleans (``True`` is not 1 N m), strings (a unit
    in a string, ``"20 Hz"``, is not parsed) and arrays.
    """
    if isinstance(value, (bool, np.bool_)) or value is None or isinstance(value, (str, bytes)):
        raise ValueError(f"{name} must be a real number in {unit}, got {value!r}")
    if not isinstance(value, (int, float, np.integer, np.floating)):
        if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
            value = value.item()
        else:
            raise ValueError(f"{name} must be a real number in {unit}, got {value!r} "
                             f"({type(value).__name__})")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} = {v} {unit} is not finite")
    if check == "positive" and not v > 0:
        raise ValueError(f"{name} = {v} {unit} must be > 0")
    if check in ("nonnegative", "ratio") and v < 0:
        raise ValueError(f"{name} = {v} {unit} must be >= 0")
    if check == "unit_interval" and not 0.0 <= v <= 1.0:
        raise ValueError(f"{name} = {v} {unit} must lie in [0, 1]")
    return v


def check_int(name: str, value: Any, unit: str = "-", minimum: int | None = None) -> int:
    """Validate an integer setting (a Python or numpy int, or an integral float); refuse
    booleans, None, strings and non-integers (they are not truncated)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(
            value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be an integer [{unit}], got {value!r}")
    if not math.isfinite(float(value)) or float(value) != int(value):
        raise ValueError(f"{name} = {value!r} [{unit}] is not an integer")
    v = int(value)
    if minimum is not None and v < minimum:
        raise ValueError(f"{name} = {v} [{unit}] must be >= {minimum}")
    return v


def check_bool(name: str, value: Any) -> bool:
    """Validate a flag: True or False only (not 0/1, strings or None)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def check_choice(name: str, value: Any, choices: tuple[Any, ...]) -> Any:
    """Validate one of ``choices`` (compared by equality, strings exactly)."""
    if not any(value is c or (type(value) is type(c) and value == c) for c in choices):
        raise ValueError(f"{name} = {value!r} - expected one of {list(choices)}")
    return value


_FIELD_NAMES: dict[type, tuple[str, ...]] = {}


class ParamsBase:
    """Mixin: validation of every ``param`` field, conversion to and from dicts."""

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            value = getattr(self, f.name)
            nested = _NESTED.get((type(self).__name__, f.name))
            if nested is not None:
                if value is None and f.default is None:
                    continue  # an optional sub-set (e.g. EHAParams.refeeding)
                if not isinstance(value, nested):
                    raise ValueError(f"{type(self).__name__}.{f.name} must be a "
                                     f"{nested.__name__}, got {value!r}")
                continue  # nested sets validate themselves
            if "check" in f.metadata:
                v = check_value(f"{type(self).__name__}.{f.name}", value, f.metadata["unit"],
                                f.metadata["check"])
                object.__setattr__(self, f.name, v)
        self._check()

    def _check(self) -> None:
        """Cross-field checks; override in subclasses."""

    def to_dict(self) -> dict[str, Any]:
        # (the field names kept per class: a plant's description is written into every
        # run's metadata, and ``fields`` costs more than the rest)
        names = _FIELD_NAMES.get(type(self))
        if names is None:
            names = _FIELD_NAMES[type(self)] = tuple(f.name for f in fields(self))
        out: dict[str, Any] = {}
        for name in names:
            value = getattr(self, name)
            # (dataclasses.is_dataclass(value), inline)
            if hasattr(value if isinstance(value, type) else type(value),
                       "__dataclass_fields__"):
                out[name] = value.to_dict()
            elif value is not None:
                out[name] = value
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]):
        known = {f.name: f for f in fields(cls)}  # type: ignore[arg-type]
        unknown = set(data) - set(known)
        if unknown:
            raise ValueError(
                f"{cls.__name__}: unknown field(s) {sorted(unknown)}; known: {sorted(known)}"
            )
        kwargs: dict[str, Any] = {}
        hints = {f.name: f.type for f in fields(cls)}  # type: ignore[arg-type]
        for name, value in data.items():
            sub = _NESTED.get((cls.__name__, name))
            if sub is not None and isinstance(value, dict):
                kwargs[name] = sub.from_dict(value)
            else:
                kwargs[name] = value
        del hints
        return cls(**kwargs)

    @classmethod
    def describe(cls) -> list[tuple[str, str, str]]:
        """(field, unit, description) for every field, for docs and reports."""
        return [(f.name, f.metadata.get("unit", ""), f.metadata.get("doc", ""))
                for f in fields(cls)]  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------
# Lumped linear models (Chapter 4.2, Chapter 6.1.3)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LinearEHAParams(ParamsBase):
    """Lumped parameters of the zero- and single-DOF models (eq 4.1-4.14).

    ``table_4_1()`` is the 2-tonne, 25 Hz design case; ``table_6_1()`` the passive fit to
    the proof-of-concept device. Note (THESIS_NOTES): Table 6.1 prints k2 = 11.5 Nm/rad
    beside B = 700 MPa, but eq 4.9 gives 8.96 Nm/rad for those numbers; k2 is always
    derived here from eq 4.9, never copied.
    """

    strut_stiffness: float = param("N/m", doc="Strut stiffness k, k1")
    piston_area: float = param("m^2", doc="Piston annulus area A")
    pump_displacement: float = param("m^3/rad", doc="Pump volumetric displacement D")
    inertia: float = param("kg m^2", doc="Combined motor, coupling and pump inertia I")
    zero_dof_damping: float = param("N s/m", "nonnegative", doc="Zero-DOF damping c")
    linear_damping: float = param("N s/m", "nonnegative", doc="Single-DOF linear damping c1")
    rotary_damping: float = param("N m s/rad", "nonnegative", doc="Single-DOF rotary damping c2")
    bulk_modulus: float = param("Pa", doc="Fluid bulk modulus B")
    fluid_volume: float = param("m^3", doc="Fluid volume on one side of the pump V_To")

    @classmethod
    def table_4_1(cls) -> "LinearEHAParams":
        """Table 4.1: zero/single-DOF comparison, 2-tonne rotorcraft, 25 Hz."""
        return cls(
            strut_stiffness=u.kn_per_mm(20.0),
            piston_area=u.mm2(550.0),
            pump_displacement=u.cm3_per_rev(1.5),
            inertia=1.4e-4,
            zero_dof_damping=7.3e4,
            linear_damping=3.7e4,
            rotary_damping=7e-3,
            bulk_modulus=u.mpa(900.0),
            fluid_volume=u.cm3(8.9),
        )

    @classmethod
    def table_6_1(cls) -> "LinearEHAParams":
        """Table 6.1: single-DOF passive model fitted to the proof-of-concept device.

        The zero-DOF damping is not given in Table 6.1; it is taken from eq 4.14 with a
        damping ratio of 0.3, as Table 4.1 does.
        """
        k = u.kn_per_mm(14.6)
        a = u.mm2(550.0)
        d = u.cm3_per_rev(1.5)
        i = 1.4e-4
        m_eq = (a / d) ** 2 * i
        return cls(
            strut_stiffness=k,
            piston_area=a,
            pump_displacement=d,
            inertia=i,
            zero_dof_damping=0.3 * 2.0 * math.sqrt(k * m_eq),
            linear_damping=2.4e4,
            rotary_damping=4.7e-3,
            bulk_modulus=u.mpa(700.0),
            fluid_volume=u.cm3(8.9),
        )


# --------------------------------------------------------------------------------------
# Nonlinear plant components (Chapter 4.4, Chapter 5.2)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MotorParams(ParamsBase):
    """Brushless DC motor (eq 4.16-4.18) and its ratings (Table 5.1, KBMS 17x01C)."""

    inertia: float = param("kg m^2", doc="Combined rotor, coupling and pump inertia I (Table 5.2)")
    torque_constant: float = param("N m/A", doc="Torque constant K_t")
    back_emf_constant: float = param("V s/rad", doc="Back-EMF constant K_C")
    resistance: float = param("ohm", doc="Winding resistance R")
    inductance: float = param("H", doc="Winding inductance L")
    viscous_friction: float = param("N m s/rad", "nonnegative",
                                    doc="Viscous loss on the motor shaft c_sh")
    peak_torque: float = param("N m", default=6.0, doc="Peak torque (KBMS 17x01C)")
    continuous_torque: float = param("N m", default=2.1, doc="Continuous stall torque")
    supply_voltage: float = param("V", default=240.0,
                                  doc="Largest winding voltage |E| the drive can apply (voltage "
                                      "mode; Table 5.1: Kollmorgen AKD 01206, 240 V output)")


@dataclass(frozen=True)
class PumpParams(ParamsBase):
    """Gear pump: flows with leakage (4.19-4.20), friction (5.2.4), free play (5.5-5.6)."""

    displacement: float = param("m^3/rad", doc="Volumetric displacement D")
    internal_leakage_pos: float = param("m^3/(s Pa)", "nonnegative",
                                        doc="Internal leakage K_Il for P1 > P2 (5.2.6)")
    internal_leakage_neg: float = param("m^3/(s Pa)", "nonnegative",
                                        doc="Internal leakage K_Il for P1 < P2 (5.2.6)")
    external_leakage: float = param("m^3/(s Pa)", "nonnegative", doc="External leakage K_El")
    coulomb_friction_pos: float = param("N m", "nonnegative", default=0.0,
                                        doc="Pump Coulomb friction, positive rotation")
    coulomb_friction_neg: float = param("N m", "nonnegative", default=0.0,
                                        doc="Pump Coulomb friction, negative rotation")
    friction_crossover_gradient: float = param(
        "N m s/rad", default=0.4, doc="Slope of the Coulomb friction through zero speed")
    gear_inertia: float = param("kg m^2", default=0.05e-4, doc="Pump gear inertia I_p (5.6)")
    gear_viscous_friction: float = param("N m s/rad", "nonnegative", default=0.0,
                                         doc="Viscous loss on the pump gears c_fp (5.6)")
    free_play_angle: float = param(
        "rad", "nonnegative", default=0.0,
        doc="Free-play half-width theta_Fp of eq 5.5 (dead band +-theta_Fp)")
    shaft_stiffness: float = param("N m/rad", default=314.0, doc="Split-shaft stiffness k_T (5.5)")


@dataclass(frozen=True)
class CylinderParams(ParamsBase):
    """Double-ended cylinder (4.25-4.27) and its Coulomb seal friction (4.28)."""

    piston_area: float = param("m^2", doc="Piston annulus area A")
    friction_force: float = param("N", "nonnegative", doc="Coulomb friction magnitude F_Mx")
    friction_crossover_gradient: float = param("N s/m", doc="Friction crossover gradient c_Cf")
    piston_leakage: float = param("m^3/(s Pa)", "nonnegative", doc="Piston internal leakage K_Lc")


@dataclass(frozen=True)
class HydraulicParams(ParamsBase):
    """Fluid and chambers (4.25-4.26) with the system and vapour pressures (absolute)."""

    bulk_modulus: float = param("Pa", doc="Fluid bulk modulus B")
    chamber_volume: float = param("m^3",
                                  doc="Initial volume of each chamber and its line V_1i = V_2i")
    system_pressure: float = param("Pa", doc="Mean (accumulator) pressure P_Ac, absolute")
    vapour_pressure: float = param("Pa", "nonnegative",
                                   doc="Cavitation floor, absolute pressure")
    density: float = param("kg/m^3", default=850.0, doc="Fluid density rho")


@dataclass(frozen=True)
class PoppetValveParams(ParamsBase):
    """Passive poppet check valve (eq 3.11-3.19), after Johnston.

    One component serves both the piezo pump (Table 3.1) and the refeeding circuit
    (Table 4.2). ``orifice_length`` (the characteristic length ``l`` of eq 3.12, "taken
    to be the thickness of the valve") is not tabulated in the thesis; 1 mm is assumed.
    """

    seat_diameter: float = param("m", doc="Valve seat diameter D_Va")
    max_lift: float = param("m", doc="End-stop position x_St")
    spring_stiffness: float = param("N/m", doc="Valve spring stiffness k_Sp")
    mass: float = param("kg", doc="Valve mass incl. spring and added mass m_Va")
    free_damping_ratio: float = param("-", "ratio", doc="Damping ratio between stops zeta_Fr")
    endstop_damping_ratio: float = param("-", "ratio", doc="End-stop damping ratio zeta_St")
    endstop_stiffness: float = param("N/m", doc="End-stop stiffness k_St")
    preload: float = param("N", "nonnegative", doc="Spring preload F_Pr")
    discharge_coefficient: float = param("-", doc="Orifice discharge coefficient C_D")
    force_coefficient: float = param("-", doc="Pressure force coefficient C_F")
    half_angle: float = param("rad", doc="Valve cone half angle theta")
    orifice_length: float = param("m", default=1e-3, doc="Characteristic fluid length l (3.12)")
    min_area_fraction: float = param("-", "unit_interval", default=1e-4,
                                     doc="Seal-leakage area as a fraction of the seat area")

    @property
    def seat_area(self) -> float:
        """Valve face / seat area A_Va [m^2]."""
        return math.pi * self.seat_diameter**2 / 4.0

    @property
    def resonant_frequency_hz(self) -> float:
        """Free valve resonance, eq 3.20 [Hz]."""
        return math.sqrt(self.spring_stiffness / self.mass) / (2.0 * math.pi)

    @property
    def free_damping(self) -> float:
        """c_Fr from eq 3.19 [N s/m]."""
        return self.free_damping_ratio * 2.0 * math.sqrt(self.spring_stiffness * self.mass)

    @property
    def endstop_damping(self) -> float:
        """c_St from eq 3.19 [N s/m]."""
        return self.endstop_damping_ratio * 2.0 * math.sqrt(self.endstop_stiffness * self.mass)

    @classmethod
    def table_4_2(cls) -> "PoppetValveParams":
        """Refeeding-circuit check valves, Table 4.2."""
        return cls(
            seat_diameter=u.mm(10.0), max_lift=u.mm(1.0), spring_stiffness=10e3, mass=1e-3,
            free_damping_ratio=0.5, endstop_damping_ratio=0.1, endstop_stiffness=1000e3,
            preload=0.0, discharge_coefficient=0.72, force_coefficient=0.4,
            half_angle=u.deg(45.0),
        )

    @classmethod
    def table_3_1(cls) -> "PoppetValveParams":
        """Piezo pump valves, Table 3.1 (50 kN/m nominal spring)."""
        return dataclasses.replace(cls.table_4_2(), spring_stiffness=50e3)


@dataclass(frozen=True)
class RefeedingParams(ParamsBase):
    """Refeeding circuit: hose accumulator (4.24) and two check valves (4.21-4.23)."""

    hose_volume: float = param("m^3", doc="Hose (accumulator) volume V_Ho")
    hose_bulk_modulus: float = param("Pa", doc="Effective bulk modulus of the hose B_Ef")
    valve: PoppetValveParams = field(default_factory=PoppetValveParams.table_4_2)


#: Rotor share of the rig's combined 1.4 kg cm^2 (KBMS 17x01C rotor; assumed, range
#: 0.8-1.2 kg cm^2: the rest is coupling, resolver and pump gears) [kg m^2].
_RIG_ROTOR_INERTIA = 1.0e-4


@dataclass(frozen=True)
class EHAParams(ParamsBase):
    """All parameters of the nonlinear Resonant EHA (Chapter 4.4, Table 4.2 / 5.2).

    ``strut_stiffness`` is the strut (flex plate) spring of eq 4.29 [N/m].
    """

    strut_stiffness: float = param("N/m", doc="Strut / flex-plate stiffness k (4.29)")
    motor: MotorParams = field(default=None)  # type: ignore[assignment]
    pump: PumpParams = field(default=None)  # type: ignore[assignment]
    cylinder: CylinderParams = field(default=None)  # type: ignore[assignment]
    hydraulics: HydraulicParams = field(default=None)  # type: ignore[assignment]
    refeeding: RefeedingParams | None = None

    def _check(self) -> None:
        for name, typ in (("motor", MotorParams), ("pump", PumpParams),
                          ("cylinder", CylinderParams), ("hydraulics", HydraulicParams)):
            if not isinstance(getattr(self, name), typ):
                raise ValueError(f"EHAParams.{name} must be a {typ.__name__}")
        if self.hydraulics.vapour_pressure >= self.hydraulics.system_pressure:
            raise ValueError(
                f"EHAParams.hydraulics.vapour_pressure = {self.hydraulics.vapour_pressure} Pa "
                f"must be below system_pressure = {self.hydraulics.system_pressure} Pa"
            )

    def linear(self, bulk_modulus: float | None = None) -> LinearEHAParams:
        """The lumped parameters of the same device (no friction or leakage terms)."""
        return LinearEHAParams(
            strut_stiffness=self.strut_stiffness,
            piston_area=self.cylinder.piston_area,
            pump_displacement=self.pump.displacement,
            inertia=self.motor.inertia,
            zero_dof_damping=0.0,
            linear_damping=0.0,
            rotary_damping=self.motor.viscous_friction + self.pump.gear_viscous_friction,
            bulk_modulus=bulk_modulus or self.hydraulics.bulk_modulus,
            fluid_volume=self.hydraulics.chamber_volume,
        )

    @classmethod
    def table_5_2(cls) -> "EHAParams":
        """Table 5.2: the proof-of-concept enclosed Resonant EHA as simulated in Ch. 6.

        Choices where the thesis disagrees with itself (docs/thesis_deviations.md):

        * piston leakage: **1e-13** m^3/(s Pa) (Table 4.2), not Table 5.2's 1.0e-11. At
          20 Hz and 0.18 mm the piston displaces A x w = 550e-6*0.18e-3*126 = 1.2e-5 m^3/s
          peak, while 1e-11 m^3/(s Pa) across the ~20 bar dynamic pressure difference
          bypasses 2e-5 m^3/s: the chambers would be short-circuited and the passive
          minimum at 20 Hz (Section 6.1.1) could not appear. Settled by simulation
          (:func:`plants.studies.piston_leakage_study`, which picks the value whose passive
          F_net minimum lies nearest the thesis's 20 Hz; recorded as
          ``piston_leakage_choice`` by ``experiments.linearisation`` and
          ``experiments.passive_response``): 1e-13 gives the absorber minimum near 20 Hz,
          1.0e-11 no minimum at all.
        * free play: eq 5.5's dead band is +-theta_Fp, so a torque reversal turns the
          rotor through 2 theta_Fp. Section 5.2.7.1 / Figure 5.15 call the observed free
          play "the 40 deg gross rotation when the torque reversal occurs"; the simulated
          blocked-port square-wave test (:func:`plants.studies.free_play_study`, which
          picks the half-width whose gross rotation is nearest 40 deg; recorded as
          ``free_play_choice`` by ``experiments.linearisation``) turns the rotor through
          2 theta_Fp plus the chambers' compressibility, so Table 5.2's "40 deg" is the
          total and **theta_Fp = 20 deg** (reading it as theta_Fp would double the
          rotation). Inertia split: Table 5.2's 1.4e-4 kg m^2 is the combined rotor,
          coupling and pump inertia (Section 5.2.3); the motor side of the split shaft
          carries 1.35e-4, the pump gears 0.05e-4.
        * viscous losses: the rotor's 0.7 mNm s/rad of eq 5.2 (rotor in oil) acts on the
          motor shaft; the pump gears carry only their Coulomb friction (60 / 120 mNm,
          Section 5.2.4). Table 5.2's 2 mNm/(rad/s) "motor and pump" is the Table 4.2
          value that included a shaft seal the enclosed design does not have.
        * vapour pressure: Table 5.2's "-1 bar" is read as gauge, i.e. 0 bar absolute;
          the floor here is a small positive absolute pressure (0.01 bar) so that the
          chamber capacitance stays finite.
        * pump displacement 1.52 cm^3/rev and bore: the 550 mm^2 annulus of the 32/18 mm
          cylinder (Abstract), as every model table uses.
        * offset torque: not a plant parameter; the scenario's ``offset_torque_nm``.
        """
        return cls(
            strut_stiffness=u.kn_per_mm(14.6),
            motor=MotorParams(
                inertia=1.4e-4, torque_constant=0.355, back_emf_constant=0.28,
                resistance=1.56, inductance=5e-3, viscous_friction=0.7e-3,
            ),
            pump=PumpParams(
                displacement=u.cm3_per_rev(1.52),
                internal_leakage_pos=1.0e-13, internal_leakage_neg=1.8e-13,
                external_leakage=1.0e-13,
                coulomb_friction_pos=0.060, coulomb_friction_neg=0.120,
                friction_crossover_gradient=0.4, gear_inertia=0.05e-4,
                gear_viscous_friction=0.0, free_play_angle=u.deg(20.0), shaft_stiffness=314.0,
            ),
            cylinder=CylinderParams(
                piston_area=u.mm2(550.0), friction_force=550.0,
                friction_crossover_gradient=500e3, piston_leakage=1.0e-13,
            ),
            hydraulics=HydraulicParams(
                bulk_modulus=u.mpa(700.0), chamber_volume=u.cm3(8.9),
                system_pressure=u.bar(80.0) + u.ATMOSPHERE_PA, vapour_pressure=u.bar(0.01),
            ),
            refeeding=RefeedingParams(hose_volume=u.cm3(55.0), hose_bulk_modulus=u.mpa(180.0)),
        )

    @classmethod
    def from_rotorcraft_size(cls, name: str, pump: int = 1, bulk_modulus: float = 700e6,
                             notch_hz: float | None = None,
                             damping_ratio: float = 0.3) -> "EHAParams":
        """A full-scale enclosed Resonant EHA for one Appendix C rotorcraft size.

        Scaled from the proof-of-concept device (:meth:`table_5_2`, "rig") and the
        Table 4.1 design case by the rules below; each rule says why. ``s_D = D / D_rig``
        is the pump scale, ``s_d = d / d_rig`` the piston-bore scale.

        * **Piston area** ``A = k x / P_max``: Appendix C's dynamic load ``k x`` (strut
          stiffness times the 0.35 mm stroke) at its 150 bar maximum pressure.
        * **Pump displacement** ``D``: Appendix C's option ``pump`` (1, 2 or 3).
        * **Fluid volume** per side ``V = 8.9 cm^3 (A / 550 mm^2)^2 (20 kN/mm / k)``:
          keeps Table 4.1's ratio of hydraulic stiffness ``k_h = 2 B A^2 / V`` (eq 4.9
          referred to the piston) to strut stiffness at every size and bulk modulus, so
          the single-DOF dynamics are similar. This is what Appendix C's unexplained
          0.7 single-DOF mass factor assumes: the undamped single-DOF anti-resonance
          needs ``m = k / w^2 * k_h / (k + k_h)`` and ``k_h / (k + k_h)`` is 0.704 for the
          Table 4.1 geometry at 700 MPa (0.754 at 900 MPa; see
          :mod:`experiments.scalability`), i.e. Appendix C's mass estimate is this
          device at the rig's 700 MPa.
        * **Inertia** (combined motor, coupling and pump, eq 4.3): without ``notch_hz``,
          ``I = (D/A)^2 k / w_bp^2 * k_h / (k + k_h)``, the undamped single-DOF notch at
          the blade-passing frequency -- Appendix C's "Maximum Inertia" (0.704 instead
          of 0.7). With ``notch_hz`` [Hz], ``I`` is solved (bracketed root) so that the
          passive minimum of ``SingleDOF`` built from :meth:`linear` lies at it.
        * **Motor**: the rig's Kollmorgen KBMS 17x01C scaled in stack length by ``s_m``
          (torque, torque and back-EMF constants, winding resistance and inductance,
          rotor inertia and rotor-in-oil viscous loss all proportional to active length
          at fixed diameter and winding, so ``K_t^2 / R`` grows as the motor volume).
          ``s_m = max(1, T_need / 6 N m, T_need / (sqrt 2 * 2.1 N m))`` with ``T_need``
          the eq 4.5 torque amplitude of a device resonant at the blade-passing
          frequency, ``(D/A) k x |1 - r^2 + 2 j zeta r|``, at the -20 % rotor-speed
          end (r = 0.8, Appendix A) with ``damping_ratio`` (0.3, §4.3): peak and
          continuous (RMS) limits then both cover the worst steady sinusoid. The rig
          rotor's share of the rig's 1.4 kg cm^2 is assumed to be 1.0 kg cm^2 (range
          0.8-1.2; the rest is coupling, resolver and pump): :func:`motor_rotor_inertia`
          gives the scaled rotor's, which exceeds the tuning inertia for pumps 2 and 3
          of every size (Appendix C's small inertias are below any motor rotor that
          delivers the torque), so only pump 1 is buildable as tuned.
        * **Piston seal friction** ``F = 550 N * s_d`` and its crossover gradient
          ``* s_d`` (same crossover velocity): seal friction per unit seal length kept.
        * **Piston leakage** ``* s_d`` (leakage path circumference); **pump leakages**,
          **pump Coulomb friction** ``* s_D`` (gear face and tip areas ~ displacement at
          the same pressure); **pump gear inertia** ``* s_D^(5/3)`` (geometrically
          similar gears, inertia ~ length^5, displacement ~ length^3); **shaft
          stiffness** ``* s_D`` (assumed); free play angle, fluid, system and vapour
          pressure unchanged (same pump type and circuit).
        * **Strut**: Appendix C's strut stiffness in parallel.

        Parameters
        ----------
        name : str
            Appendix C size: "Light 1", "Light 2", "Intermediate 1", "Intermediate 2",
            "Heavy".
        pump : {1, 2, 3}
            Appendix C pump option.
        bulk_modulus : float
            Fluid bulk modulus B [Pa] (700 MPa: the rig's passive fit, Table 6.1).
        notch_hz : float | None
            Passive-minimum frequency to tune the inertia to [Hz]; None = Appendix C.
        damping_ratio : float
            Damping ratio of the motor sizing torque [-] (§4.3: 0.3).

        Returns
        -------
        EHAParams

        Raises
        ------
        ValueError
            Unknown size or pump, a bad value (naming field, value and unit), or an
            unreachable ``notch_hz``.
        """
        sizes = {s.name: s for s in appendix_sizes()}
        if name not in sizes:
            raise ValueError(f"EHAParams.from_rotorcraft_size: name = {name!r}; expected one "
                             f"of {sorted(sizes)}")
        if (isinstance(pump, bool) or not isinstance(pump, numbers.Integral)
                or pump not in (1, 2, 3)):  # (2.0 == 2, but it indexes nothing)
            raise ValueError(f"EHAParams.from_rotorcraft_size: pump = {pump!r}; expected the "
                             "integer 1, 2 or 3 (Appendix C pump options)")
        b = check_value("bulk_modulus", bulk_modulus, "Pa")
        zeta = check_value("damping_ratio", damping_ratio, "-", "ratio")
        size = sizes[name]
        rig = cls.table_5_2()
        t41 = LinearEHAParams.table_4_1()
        k = size.strut_stiffness
        x = size.dynamic_stroke
        w = 2.0 * math.pi * size.blade_passing_frequency
        area = k * x / size.max_pressure  # Appendix C: dynamic load / 150 bar
        disp = size.pump_displacements[pump - 1]
        volume = t41.fluid_volume * (area / t41.piston_area) ** 2 * (
            t41.strut_stiffness / k)  # keeps k_h / k of Table 4.1
        k_h = 2.0 * b * area**2 / volume  # eq 4.9 at the piston
        inertia = (disp / area) ** 2 * k / w**2 * k_h / (k + k_h)
        s_d = math.sqrt(area / rig.cylinder.piston_area)  # bore scale (annulus ~ d^2)
        s_p = disp / rig.pump.displacement
        t_need = (disp / area) * k * x * abs(complex(1.0 - 0.8**2, 2.0 * zeta * 0.8))  # eq 4.5
        m = rig.motor
        s_m = max(1.0, t_need / m.peak_torque, t_need / (math.sqrt(2.0) * m.continuous_torque))
        motor = MotorParams(
            inertia=inertia, torque_constant=m.torque_constant * s_m,
            back_emf_constant=m.back_emf_constant * s_m, resistance=m.resistance * s_m,
            inductance=m.inductance * s_m, viscous_friction=m.viscous_friction * s_m,
            peak_torque=m.peak_torque * s_m, continuous_torque=m.continuous_torque * s_m,
            supply_voltage=m.supply_voltage,
        )
        pp = rig.pump
        pump_p = dataclasses.replace(
            pp, displacement=disp, internal_leakage_pos=pp.internal_leakage_pos * s_p,
            internal_leakage_neg=pp.internal_leakage_neg * s_p,
            external_leakage=pp.external_leakage * s_p,
            coulomb_friction_pos=pp.coulomb_friction_pos * s_p,
            coulomb_friction_neg=pp.coulomb_friction_neg * s_p,
            gear_inertia=pp.gear_inertia * s_p ** (5.0 / 3.0),
            shaft_stiffness=pp.shaft_stiffness * s_p,
        )
        c = rig.cylinder
        cyl = CylinderParams(piston_area=area, friction_force=c.friction_force * s_d,
                             friction_crossover_gradient=c.friction_crossover_gradient * s_d,
                             piston_leakage=c.piston_leakage * s_d)
        hyd = dataclasses.replace(rig.hydraulics, bulk_modulus=b, chamber_volume=volume)
        out = cls(strut_stiffness=k, motor=motor, pump=pump_p, cylinder=cyl, hydraulics=hyd,
                  refeeding=None)
        if notch_hz is not None:
            out = out._tuned_to(check_value("notch_hz", notch_hz, "Hz"))
        return out

    def _tuned_to(self, notch_hz: float) -> "EHAParams":
        """A copy whose combined inertia puts the linear single-DOF passive minimum at
        ``notch_hz`` [Hz] (bracketed root in log inertia)."""
        from scipy.optimize import brentq

        from plants import SingleDOF

        def miss(log_i: float) -> float:
            lin = dataclasses.replace(self.linear(), inertia=math.exp(log_i))
            try:
                f = SingleDOF.from_params(lin).passive_min_frequency_hz(f_max_hz=20 * notch_hz)
            except ValueError:
                f = 20 * notch_hz
            return math.log(f / notch_hz)

        i0 = math.log(self.motor.inertia)
        lo, hi = i0 - 4.0, i0 + 4.0
        if miss(lo) * miss(hi) > 0:
            raise ValueError(f"notch_hz = {notch_hz} Hz cannot be reached by the inertia of "
                             f"this device (searched {math.exp(lo):.3g}..{math.exp(hi):.3g} "
                             "kg m^2)")
        inertia = math.exp(brentq(miss, lo, hi, xtol=1e-12))
        return dataclasses.replace(self, motor=dataclasses.replace(self.motor, inertia=inertia))

    @classmethod
    def table_4_2(cls) -> "EHAParams":
        """Table 4.2: the refeeding-circuit physical model of Section 4.4.1.

        Table 4.2 gives no hose bulk modulus; Table 5.2's 180 MPa is used. The vapour
        pressure is Table 4.2's 1 bar, read as absolute. Table 4.2 predates the free-play
        discovery: free play is off (angle 0) and the pump friction is the lumped viscous
        2 mNm/(rad/s) of c_Sh.
        """
        return cls(
            strut_stiffness=u.kn_per_mm(20.0),
            motor=MotorParams(
                inertia=1.4e-4, torque_constant=0.355, back_emf_constant=0.28,
                resistance=1.56, inductance=5e-3, viscous_friction=2e-3,
            ),
            pump=PumpParams(
                displacement=u.cm3_per_rev(1.52),
                internal_leakage_pos=1e-13, internal_leakage_neg=1e-13, external_leakage=1e-13,
                free_play_angle=0.0,
            ),
            cylinder=CylinderParams(
                piston_area=u.mm2(550.0), friction_force=700.0,
                friction_crossover_gradient=15e3, piston_leakage=1e-13,
            ),
            hydraulics=HydraulicParams(
                bulk_modulus=u.mpa(80.0), chamber_volume=u.cm3(5.6),
                system_pressure=u.bar(5.0), vapour_pressure=u.bar(1.0),
            ),
            refeeding=RefeedingParams(hose_volume=u.cm3(55.0), hose_bulk_modulus=u.mpa(180.0)),
        )


# --------------------------------------------------------------------------------------
# Piezo pump (Chapter 3)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PiezoPumpParams(ParamsBase):
    """Piezo pump of Chapter 3, Table 3.1 (P-056.90P stack)."""

    driving_frequency: float = param("Hz", doc="Stack driving frequency")
    stack_stiffness: float = param("N/m", doc="Piezo stack stiffness k_Pi")
    free_displacement: float = param("m", doc="Stack free displacement (peak-to-peak range)")
    blocking_force: float = param("N", doc="Stack blocking force F_B")
    capacitance: float = param("F", doc="Stack capacitance C")
    drive_voltage: float = param("V", doc="Driving voltage range (0 to V)")
    chamber_diameter: float = param("m", doc="Chamber diameter D_Ch")
    chamber_height: float = param("m", doc="Chamber height h (= length L)")
    wall_thickness: float = param("m", doc="Chamber wall thickness t")
    wall_modulus: float = param("Pa", doc="Chamber wall Young's modulus E")
    bulk_modulus: float = param("Pa", doc="Fluid bulk modulus B")
    density: float = param("kg/m^3", doc="Fluid density rho")
    vapour_pressure: float = param("Pa", "nonnegative", doc="Absolute vapour pressure P_Va")
    upstream_pressure: float = param("Pa", doc="Outlet (load) pressure P_Up")
    downstream_pressure: float = param("Pa", doc="Inlet (supply) pressure P_Do")
    stack_volume: float = param("m^3", doc="Active stack volume v_Ac (3.22)")
    stack_surface: float = param("m^2", doc="Heat-transferring stack surface A (3.22)")
    loss_per_cycle: float = param("J/m^3", doc="Hysteretic loss per unit volume per cycle U")
    heat_transfer_coefficient: float = param("W/(m^2 K)", doc="Overall heat transfer k(T)")
    valve: PoppetValveParams = field(default_factory=PoppetValveParams.table_3_1)

    @property
    def chamber_area(self) -> float:
        """A_Ch [m^2]."""
        return math.pi * self.chamber_diameter**2 / 4.0

    @classmethod
    def table_3_1(cls) -> "PiezoPumpParams":
        """Table 3.1 and the worked examples of Section 3.3.2 (P-056.90P, Appendix B)."""
        return cls(
            driving_frequency=400.0, stack_stiffness=390e6, free_displacement=180e-6,
            blocking_force=70e3, capacitance=21000e-9, drive_voltage=1000.0,
            chamber_diameter=u.mm(56.0), chamber_height=u.mm(1.0), wall_thickness=u.mm(1.0),
            wall_modulus=207e9, bulk_modulus=1e9, density=850.0, vapour_pressure=u.bar(1.0),
            upstream_pressure=u.bar(100.0), downstream_pressure=u.bar(10.0),
            stack_volume=4.2e-4, stack_surface=29e-3, loss_per_cycle=5e3,
            heat_transfer_coefficient=200.0,
        )


# --------------------------------------------------------------------------------------
# Rotorcraft sizes (Appendix B and C)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class RotorcraftSize(ParamsBase):
    """One rotorcraft size of Appendices B and C (inputs only; derived values are computed)."""

    name: str = field(metadata={"unit": "", "doc": "Size name"})
    mtow: float = param("kg", doc="Mean take-off weight")
    strut_stiffness: float = param("N/m", doc="Strut stiffness")
    dynamic_stroke: float = param("m", doc="Actuator dynamic stroke (amplitude)")
    blade_passing_frequency: float = param("Hz", doc="Blade passing frequency")
    strut_length: float = param("m", doc="Strut length")
    max_pressure: float = param("Pa", doc="Maximum actuator pressure")
    rod_diameter: float = param("m", doc="Rod diameter")
    pump_displacements: tuple[float, float, float] = field(
        default=(1.0, 1.0, 1.0), metadata={"unit": "m^3/rad", "doc": "Appendix C pumps 1-3"})
    chamber_diameter: float = param("m", default=0.056, doc="Appendix B piezo chamber diameter")

    def _check(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"RotorcraftSize.name = {self.name!r} - a non-empty string")
        if isinstance(self.pump_displacements, (str, bytes)) or \
                not hasattr(self.pump_displacements, "__len__") or \
                len(self.pump_displacements) != 3:
            raise ValueError(f"RotorcraftSize.pump_displacements = {self.pump_displacements!r}"
                             " - three displacements [m^3/rad] (Appendix C pumps 1-3)")
        object.__setattr__(self, "pump_displacements", tuple(self.pump_displacements))
        for i, d in enumerate(self.pump_displacements):
            check_value(f"RotorcraftSize.pump_displacements[{i}]", d, "m^3/rad")


_SIZES = (
    # name, MTOW kg, k kN/mm, f Hz, strut length m, rod mm, Appendix C pumps cm3/rev, chamber mm
    ("Light 1", 2000, 20, 25, 0.5, 25, (1.35, 0.6, 0.3), 35),
    ("Light 2", 3000, 30, 25, 0.5, 25, (2.0, 1.0, 0.5), 45),
    ("Intermediate 1", 5000, 50, 24, 0.7, 25, (3.3, 1.6, 0.8), 45),
    ("Intermediate 2", 7000, 70, 24, 0.7, 30, (4.65, 2.3, 1.15), 56),
    ("Heavy", 10000, 100, 18, 1.0, 30, (3.46, 1.8, 0.9), 56),
)


def motor_rotor_inertia(params: "EHAParams") -> float:
    """Inertia of the scaled KBMS 17x01C rotor alone [kg m^2]: the assumed rig rotor share
    (1.0 kg cm^2) times the stack-length scale ``peak_torque / 6 N m`` (see
    :meth:`EHAParams.from_rotorcraft_size`); compare with ``params.motor.inertia``."""
    return _RIG_ROTOR_INERTIA * params.motor.peak_torque / 6.0


def appendix_sizes() -> list[RotorcraftSize]:
    """The five rotorcraft sizes of Appendices B and C (Light 1 ... Heavy)."""
    return [
        RotorcraftSize(
            name=name, mtow=float(mtow), strut_stiffness=u.kn_per_mm(k), dynamic_stroke=u.mm(0.35),
            blade_passing_frequency=float(f), strut_length=float(length), max_pressure=u.bar(150.0),
            rod_diameter=u.mm(rod), pump_displacements=tuple(u.cm3_per_rev(d) for d in pumps),
            chamber_diameter=u.mm(ch),
        )
        for name, mtow, k, f, length, rod, pumps, ch in _SIZES
    ]


_NESTED: dict[tuple[str, str], type] = {
    ("EHAParams", "motor"): MotorParams,
    ("EHAParams", "pump"): PumpParams,
    ("EHAParams", "cylinder"): CylinderParams,
    ("EHAParams", "hydraulics"): HydraulicParams,
    ("EHAParams", "refeeding"): RefeedingParams,
    ("RefeedingParams", "valve"): PoppetValveParams,
    ("PiezoPumpParams", "valve"): PoppetValveParams,
}

_TYPES: dict[str, type] = {
    c.__name__: c
    for c in (LinearEHAParams, MotorParams, PumpParams, CylinderParams, HydraulicParams,
              PoppetValveParams, RefeedingParams, EHAParams, PiezoPumpParams, RotorcraftSize)
}


# --------------------------------------------------------------------------------------
# TOML
# --------------------------------------------------------------------------------------
def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _toml_lines(d: dict[str, Any], prefix: str) -> list[str]:
    lines = [f"{k} = {_toml_value(v)}" for k, v in d.items() if not isinstance(v, dict)]
    for k, v in d.items():
        if isinstance(v, dict):
            name = f"{prefix}.{k}" if prefix else k
            lines += ["", f"[{name}]"] + _toml_lines(v, name)
    return lines


def save_toml(params: ParamsBase, path: str | Path) -> Path:
    """Write a parameter set to TOML (SI units; the set's type in ``type``)."""
    from acsr._io import atomic_write_text

    if not isinstance(params, ParamsBase):
        raise ValueError(f"save_toml: params must be an acsr.params parameter set, got "
                         f"{type(params).__name__}")
    path = Path(path)
    body = {"type": type(params).__name__, **params.to_dict()}
    atomic_write_text(path, "\n".join(_toml_lines(body, "")) + "\n")
    return path


def load_toml(path: str | Path) -> ParamsBase:
    """Read a parameter set written by :func:`save_toml` (or by hand).

    Raises
    ------
    ValueError
        For an unknown ``type``, a misspelt field or an invalid value.
    """
    try:
        data = tomllib.loads(Path(path).read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    kind = data.pop("type", None)
    if kind not in _TYPES:
        raise ValueError(f"{path}: 'type' must be one of {sorted(_TYPES)}, got {kind!r}")
    cls = _TYPES[kind]
    if "pump_displacements" in data:
        data["pump_displacements"] = tuple(data["pump_displacements"])
    return cls.from_dict(data)

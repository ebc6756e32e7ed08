"""Conversions between the thesis's units and SI.

Everything inside acsr is SI (m, N, Pa, m^3/rad, kg m^2, s). The thesis quotes
cm^3/rev, kN/mm, bar, kg cm^2, mNm, mm^2 and degrees; these helpers are the only
place such units are turned into SI (``from_*``) or back (``to_*``).
"""

from __future__ import annotations

import math

__all__ = [
    "cm3_per_rev",
    "to_cm3_per_rev",
    "kn_per_mm",
    "to_kn_per_mm",
    "bar",
    "to_bar",
    "kg_cm2",
    "to_kg_cm2",
    "mnm",
    "to_mnm",
    "mm2",
    "to_mm2",
    "mm",
    "cm3",
    "deg",
    "to_deg",
    "mpa",
    "ATMOSPHERE_PA",
]

#: Standard atmosphere [Pa]; gauge pressure + ATMOSPHERE_PA = absolute pressure.
ATMOSPHERE_PA = 101_325.0


def cm3_per_rev(value: float) -> float:
    """Pump displacement in cm^3/rev -> m^3/rad."""
    return value * 1e-6 / (2.0 * math.pi)


def to_cm3_per_rev(value: float) -> float:
    """Pump displacement in m^3/rad -> cm^3/rev."""
    return value * 2.0 * math.pi * 1e6


def kn_per_mm(value: float) -> float:
    """Stiffness in kN/mm -> N/m."""
    return value * 1e6


def to_kn_per_mm(value: float) -> float:
    """Stiffness in N/m -> kN/mm."""
    return value * 1e-6


def bar(value: float) -> float:
    """Pressure in bar -> Pa."""
    return value * 1e5


def to_bar(value: float) -> float:
    """Pressure in Pa -> bar."""
    return value * 1e-5


def kg_cm2(value: float) -> float:
    """Inertia in kg cm^2 -> kg m^2."""
    return value * 1e-4


def to_kg_cm2(value: float) -> float:
    """Inertia in kg m^2 -> kg cm^2."""
    return value * 1e4


def mnm(value: float) -> float:
    """Torque in mN m (or mN m s/rad) -> N m (or N m s/rad)."""
    return value * 1e-3


def to_mnm(value: float) -> float:
    """Torque in N m -> mN m."""
    return value * 1e3


def mm2(value: float) -> float:
    """Area in mm^2 -> m^2."""
    return value * 1e-6


def to_mm2(value: float) -> float:
    """Area in m^2 -> mm^2."""
    return value * 1e6


def mm(value: float) -> float:
    """Length in mm -> m."""
    return value * 1e-3


def cm3(value: float) -> float:
    """Volume in cm^3 -> m^3."""
    return value * 1e-6


def mpa(value: float) -> float:
    """Pressure or modulus in MPa -> Pa."""
    return value * 1e6


def deg(value: float) -> float:
    """Angle in degrees -> rad."""
    return math.radians(value)


def to_deg(value: float) -> float:
    """Angle in rad -> degrees."""
    return math.degrees(value)

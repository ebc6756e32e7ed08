"""acsr.params: presets, validation, TOML round trip."""

import dataclasses
import math

import pytest

from acsr import params as p
from acsr import units as u


def test_unit_helpers_round_trip():
    assert u.to_cm3_per_rev(u.cm3_per_rev(1.5)) == pytest.approx(1.5)
    assert u.cm3_per_rev(1.5) == pytest.approx(1.5e-6 / (2 * math.pi))
    assert u.kn_per_mm(14.6) == 14.6e6
    assert u.bar(80) == 8e6
    assert u.kg_cm2(1.4) == pytest.approx(1.4e-4)
    assert u.mnm(700) == pytest.approx(0.7)


def test_table_4_1_values():
    t = p.LinearEHAParams.table_4_1()
    assert t.strut_stiffness == 20e6
    assert t.piston_area == pytest.approx(550e-6)
    assert t.bulk_modulus == 900e6


@pytest.mark.parametrize("preset", [p.EHAParams.table_5_2, p.EHAParams.table_4_2,
                                    p.LinearEHAParams.table_4_1, p.LinearEHAParams.table_6_1,
                                    p.PiezoPumpParams.table_3_1])
def test_toml_round_trip(preset, tmp_path):
    obj = preset()
    path = p.save_toml(obj, tmp_path / "x.toml")
    assert p.load_toml(path) == obj


def test_toml_misspelt_field_is_an_error(tmp_path):
    path = p.save_toml(p.LinearEHAParams.table_4_1(), tmp_path / "x.toml")
    path.write_text(path.read_text().replace("piston_area", "piston_aera"))
    with pytest.raises(ValueError, match="piston_aera"):
        p.load_toml(path)


def test_toml_nested_misspelt_field_is_an_error(tmp_path):
    path = p.save_toml(p.EHAParams.table_5_2(), tmp_path / "x.toml")
    path.write_text(path.read_text().replace("shaft_stiffness", "shaft_stifness"))
    with pytest.raises(ValueError, match="shaft_stifness"):
        p.load_toml(path)


@pytest.mark.parametrize(
    "field,value,unit",
    [("strut_stiffness", 0.0, "N/m"), ("strut_stiffness", -1.0, "N/m"),
     ("piston_area", -5e-4, "m^2"), ("inertia", 0.0, "kg m^2"),
     ("bulk_modulus", -1.0, "Pa"), ("fluid_volume", 0.0, "m^3"),
     ("linear_damping", float("nan"), "N s/m"), ("rotary_damping", float("inf"), "N m s/rad")],
)
def test_bad_linear_value_names_field_value_unit(field, value, unit):
    with pytest.raises(ValueError) as exc:
        dataclasses.replace(p.LinearEHAParams.table_4_1(), **{field: value})
    msg = str(exc.value)
    assert field in msg and unit in msg
    assert str(value) in msg or "nan" in msg or "inf" in msg


def test_bad_nested_value():
    with pytest.raises(ValueError, match=r"HydraulicParams.bulk_modulus = -1.0 Pa"):
        dataclasses.replace(p.EHAParams.table_5_2().hydraulics, bulk_modulus=-1.0)
    with pytest.raises(ValueError, match="free_damping_ratio"):
        dataclasses.replace(p.PoppetValveParams.table_4_2(), free_damping_ratio=-0.1)


def test_vapour_above_system_pressure_rejected():
    e = p.EHAParams.table_5_2()
    bad = dataclasses.replace(e.hydraulics, vapour_pressure=e.hydraulics.system_pressure * 2)
    with pytest.raises(ValueError, match="vapour_pressure"):
        dataclasses.replace(e, hydraulics=bad)


def test_appendix_sizes():
    sizes = p.appendix_sizes()
    assert [s.name for s in sizes] == ["Light 1", "Light 2", "Intermediate 1",
                                       "Intermediate 2", "Heavy"]
    assert sizes[-1].strut_stiffness == 100e6
    assert sizes[0].pump_displacements[0] == pytest.approx(u.cm3_per_rev(1.35))


def test_poppet_resonance_eq_3_20():
    # Section 3.3.1: 1 g valve, 5 and 50 kN/m -> 356 Hz and 1130 Hz
    v = p.PoppetValveParams.table_3_1()
    soft = dataclasses.replace(v, spring_stiffness=5e3)
    assert soft.resonant_frequency_hz == pytest.approx(356, rel=0.005)
    assert v.resonant_frequency_hz == pytest.approx(1130, rel=0.005)

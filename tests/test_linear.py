"""plants.linear: the zero- and single-DOF Resonant EHA models against the thesis's numbers.

Sources are quoted beside each expected value (Henderson 2012: Table 4.1, §4.2.2.1,
§5.2.1, §6.3, Appendix C).
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from acsr import units as u
from acsr.params import EHAParams, LinearEHAParams
from plants import SingleDOF, ZeroDOF, baseline_strut_force


def _tf_at(tf, f_hz):
    """Evaluate a python-control TF at s = j 2 pi f (python-control's own evaluator)."""
    return np.asarray(tf(2j * np.pi * np.atleast_1d(np.asarray(f_hz, dtype=float))),
                      dtype=complex).reshape(-1)


# ---------------------------------------------------------------- Table 4.1 values
def test_hydraulic_stiffness_table_4_1():
    # Table 4.1: "Single degree of freedom rotary stiffness, k2 = 11.5 Nm/rad"
    assert SingleDOF.table_4_1().hydraulic_stiffness == pytest.approx(11.5, rel=0.005)


def test_hydraulic_stiffness_table_6_1_is_eq_4_9_not_printed_value():
    # Table 6.1 prints 11.5 Nm/rad beside B = 700 MPa; eq 4.9 gives 8.96 (THESIS_NOTES)
    k2 = SingleDOF.table_6_1().hydraulic_stiffness
    assert k2 == pytest.approx(8.96, rel=0.005)
    assert abs(k2 - 11.5) / 11.5 > 0.2


def test_zero_dof_damping_from_ratio_table_4_1():
    # Table 4.1: "Zero degree of freedom damping (damping ratio of 0.3), c = 7.3e4 Ns/m"
    z = ZeroDOF.table_4_1()
    assert z.damping == pytest.approx(7.3e4, rel=0.01)
    assert z.damping_ratio == pytest.approx(0.3, rel=1e-12)


def test_from_params_uses_table_damping():
    p = LinearEHAParams.table_4_1()
    z = ZeroDOF.from_params(p)
    assert z.damping == p.zero_dof_damping == 7.3e4
    s = SingleDOF.from_params(p, bulk_modulus=u.mpa(500.0))
    assert s.bulk_modulus == 500e6 and s.linear_damping == 3.7e4


def test_equivalent_mass_appendix_c_light1():
    # Appendix C, Light 1: piston area 0.000467 m^2, pump 1 = 1.35 cm^3/rev, maximum
    # inertia 1.2 kg cm^2 <-> "Single DOF Mass Estimate 567 kg" (eq 4.3)
    z = ZeroDOF(20e6, 0.000467, u.cm3_per_rev(1.35), u.kg_cm2(1.2), 0.0)
    assert z.equivalent_mass == pytest.approx(567.0, rel=0.01)


# ---------------------------------------------------------------- §4.2.2.1 figure readings
def test_single_dof_minimum_torque_frequency():
    # §4.2.2.1: "the one degree of freedom model giving a lower minimum force frequency
    # (21.0 Hz ...)" (Figure 4.7, Table 4.1, 900 MPa)
    assert SingleDOF.table_4_1().minimum_torque_frequency_hz() == pytest.approx(21.0, abs=0.1)


def test_single_dof_minimum_torque_matches_brute_force_grid():
    s = SingleDOF.table_4_1()
    grid = np.arange(15.0, 27.0, 0.001)
    brute = grid[np.argmin(np.abs(_tf_at(s.torque_to_null_force(), grid)))]
    assert s.minimum_torque_frequency_hz() == pytest.approx(brute, abs=0.002)


def test_single_dof_torque_42_and_21_hz():
    # §4.2.2.1 (Figure 4.8, 900 MPa): "at 42 Hz (magnitude of 22700 Nm/m) is five times
    # greater than at 21 Hz (magnitude of 4600 Nm/m)"
    s = SingleDOF.table_4_1()
    t21, t42 = np.abs(_tf_at(s.torque_to_null_force(), [21.0, 42.0]))
    assert t42 == pytest.approx(22700.0, rel=0.01)
    assert t21 == pytest.approx(4600.0, rel=0.01)
    assert t42 / t21 == pytest.approx(5.0, rel=0.05)


def test_zero_dof_minimum_torque_frequency():
    # eq 4.5 with Table 4.1: minimum of |k - m w^2 + j c w| at 23.6 Hz (THESIS_NOTES);
    # §4.2.2.1 reads 24.2 Hz off Figure 4.7 -- agree within the 3 % of a figure reading
    z = ZeroDOF.table_4_1()
    grid = np.arange(15.0, 30.0, 0.001)
    brute = grid[np.argmin(np.abs(_tf_at(z.torque_to_null_force(), grid)))]
    assert z.minimum_torque_frequency_hz() == pytest.approx(brute, abs=0.002)
    assert z.minimum_torque_frequency_hz() == pytest.approx(23.6, abs=0.1)
    assert z.minimum_torque_frequency_hz() == pytest.approx(24.2, rel=0.03)
    assert z.minimum_torque_frequency_hz() < z.antiphase_frequency_hz


# ---------------------------------------------------------------- §5.2.1, §6.3
def test_flex_plate_lowers_zero_dof_frequency():
    # §5.2.1: "the lower stiffness [14.6 kN/mm, measured] lowers the zero degree of
    # freedom device resonant frequency from 25.6 Hz to 22.4 Hz" (eq 4.7). The 25.6 Hz
    # belongs to the 19 kN/mm design stiffness of the same section.
    p = LinearEHAParams.table_6_1()
    z = ZeroDOF.table_6_1()
    assert z.strut_stiffness == u.kn_per_mm(14.6)
    assert z.antiphase_frequency_hz == pytest.approx(22.4, rel=0.01)
    design = ZeroDOF(u.kn_per_mm(19.0), p.piston_area, p.pump_displacement, p.inertia, 0.0)
    assert design.antiphase_frequency_hz == pytest.approx(25.6, rel=0.01)


def test_frictionless_active_torque_section_6_3():
    # §6.3: "the 1.15 Nm that would be required from a frictionless leak free active EHA
    # pushing 0.18 mm against a 14.6 kN/mm spring with the experimental pump and
    # hydraulic cylinder": a (non-resonant) EHA deforming the spring, T = k x D/A (eq 4.2,
    # eq 4.5 at s = 0), experimental pump of Table 5.2 (1.52 cm^3/rev), 550 mm^2
    eha = EHAParams.table_5_2()
    z = ZeroDOF(u.kn_per_mm(14.6), eha.cylinder.piston_area, eha.pump.displacement,
                eha.motor.inertia, 0.0)
    assert float(z.torque_amplitude(0.0, u.mm(0.18))) == pytest.approx(1.15, rel=0.015)


# ---------------------------------------------------------------- algebra and structure
@pytest.mark.parametrize("model", [ZeroDOF.table_4_1(), SingleDOF.table_4_1(),
                                   SingleDOF.table_6_1(), SingleDOF.table_4_1(100e6)])
def test_null_torque_identity_symbolic_and_numeric(model):
    p, g, t = model.passive_force(), model.force_per_torque(), model.torque_to_null_force()
    total = p + g * t
    num = np.asarray(total.num[0][0], dtype=float)
    scale = np.max(np.abs(np.asarray(p.num[0][0], dtype=float)))
    assert np.max(np.abs(num)) <= 1e-9 * scale
    f = np.linspace(0.0, 200.0, 2001)
    pv, gv, tv = _tf_at(p, f), _tf_at(g, f), _tf_at(t, f)
    assert np.max(np.abs(pv + gv * tv) / np.abs(pv)) < 1e-12
    # the helpers agree with python-control's evaluation
    assert_allclose(model.passive_force_response(f), pv, rtol=1e-12)
    assert_allclose(model.torque_response(f), tv, rtol=1e-12)
    assert_allclose(model.force_per_torque_response(f), gv, rtol=1e-12)


@settings(max_examples=40, deadline=None)
@given(k=st.floats(1e5, 1e9), a=st.floats(1e-5, 1e-2), d=st.floats(1e-8, 1e-5),
       i=st.floats(1e-6, 1e-2), c1=st.floats(0, 1e6), c2=st.floats(0, 1.0),
       b=st.floats(1e7, 1e10), v=st.floats(1e-7, 1e-3), f=st.floats(0.1, 500.0))
def test_identity_holds_for_any_parameters(k, a, d, i, c1, c2, b, v, f):
    s = SingleDOF(k, a, d, i, c1, c2, b, v)
    p, g, t = (s.passive_force_response(f), s.force_per_torque_response(f),
               s.torque_response(f))
    assert abs(p + g * t) <= 1e-9 * abs(p)


def test_named_signals():
    for m in (ZeroDOF.table_4_1(), SingleDOF.table_4_1()):
        assert m.passive_force().input_labels == ["x"]
        assert m.passive_force().output_labels == ["F_net"]
        assert m.torque_to_null_force().input_labels == ["x"]
        assert m.torque_to_null_force().output_labels == ["T"]
        assert m.force_per_torque().input_labels == ["T"]
        assert m.force_per_torque().output_labels == ["F_net"]


def test_single_dof_reduces_to_zero_dof_for_stiff_fluid():
    # §4.2.2: eq 4.12 "when k2 goes to infinity reduces to ... Equation (4.5)", with the
    # zero-DOF damping c = c1 + (A/D)^2 c2
    s = SingleDOF.table_4_1(bulk_modulus=1e16)
    z = s.zero_dof()
    f = np.linspace(1.0, 100.0, 100)
    assert_allclose(s.torque_response(f), z.torque_response(f), rtol=1e-6)
    assert_allclose(s.passive_force_response(f), z.passive_force_response(f), rtol=1e-6)


def test_state_space_reproduces_transfer_functions():
    s = SingleDOF.table_4_1()
    sys = s.state_space()
    assert sys.input_labels == ["x", "x_dot", "T"]
    assert sys.output_labels[0] == "F_net"
    f = np.linspace(0.5, 150.0, 300)
    h = np.array([sys(2j * np.pi * fi) for fi in f])  # (m, 3 outputs, 3 inputs)
    jw = 2j * np.pi * f
    assert_allclose(h[:, 0, 0] + h[:, 0, 1] * jw, s.passive_force_response(f), rtol=1e-10)
    assert_allclose(h[:, 0, 2], s.force_per_torque_response(f), rtol=1e-10)


def test_passive_peak_and_notch_single_dof():
    s = SingleDOF.table_4_1()
    peak, notch = s.passive_peak_frequency_hz(), s.passive_min_frequency_hz()
    grid = np.arange(1.0, 200.0, 0.001)
    mag = np.abs(_tf_at(s.passive_force(), grid))
    assert peak == pytest.approx(grid[np.argmax(mag)], abs=0.002)
    below = grid < peak
    assert notch == pytest.approx(grid[below][np.argmin(mag[below])], abs=0.002)
    assert notch < s.minimum_torque_frequency_hz() < peak


def test_baseline_strut_eq_6_1():
    # eq 6.1: k_Bl = sqrt(k^2 + (c_St w)^2), c_St = 40 kN s/m (§6.1.1)
    g = baseline_strut_force(u.kn_per_mm(14.6))
    w = 2 * np.pi * 20.0
    assert abs(complex(g(1j * w))) == pytest.approx(math.hypot(14.6e6, 40e3 * w), rel=1e-12)
    assert g.input_labels == ["x"] and g.output_labels == ["F_net"]


# ---------------------------------------------------------------- bad input
_ZERO = dict(strut_stiffness=20e6, piston_area=550e-6, pump_displacement=2.4e-7,
             inertia=1.4e-4, damping=7.3e4)
_SINGLE = dict(strut_stiffness=20e6, piston_area=550e-6, pump_displacement=2.4e-7,
               inertia=1.4e-4, linear_damping=3.7e4, rotary_damping=7e-3,
               bulk_modulus=900e6, fluid_volume=8.9e-6)
_NONNEG = {"damping", "linear_damping", "rotary_damping"}
_UNITS = {"strut_stiffness": "N/m", "piston_area": "m^2", "pump_displacement": "m^3/rad",
          "inertia": "kg m^2", "damping": "N s/m", "linear_damping": "N s/m",
          "rotary_damping": "N m s/rad", "bulk_modulus": "Pa", "fluid_volume": "m^3"}


def _bad_cases(kwargs):
    for name in kwargs:
        bads = [-1.0, math.nan, math.inf, "abc"] + ([] if name in _NONNEG else [0.0])
        for bad in bads:
            yield name, bad


@pytest.mark.parametrize("name,bad", list(_bad_cases(_ZERO)))
def test_zero_dof_bad_input(name, bad):
    with pytest.raises(ValueError, match=name) as exc:
        ZeroDOF(**{**_ZERO, name: bad})
    if bad != "abc":
        assert _UNITS[name] in str(exc.value)


@pytest.mark.parametrize("name,bad", list(_bad_cases(_SINGLE)))
def test_single_dof_bad_input(name, bad):
    with pytest.raises(ValueError, match=name) as exc:
        SingleDOF(**{**_SINGLE, name: bad})
    if bad != "abc":
        assert _UNITS[name] in str(exc.value)


def test_other_bad_inputs():
    with pytest.raises(ValueError, match="damping_ratio"):
        ZeroDOF.from_damping_ratio(20e6, 550e-6, 2.4e-7, 1.4e-4, -0.1)
    with pytest.raises(ValueError, match="strut_stiffness"):
        baseline_strut_force(-1.0)
    with pytest.raises(ValueError, match="strut_damping"):
        baseline_strut_force(1e6, math.nan)
    with pytest.raises(ValueError, match="frequency_hz"):
        SingleDOF.table_4_1().torque_response([-1.0])
    with pytest.raises(ValueError, match="displacement_amplitude"):
        ZeroDOF.table_4_1().torque_amplitude(20.0, -1e-3)
    with pytest.raises(ValueError, match="bulk_modulus"):
        SingleDOF.table_4_1(bulk_modulus=0.0)


def test_overdamped_zero_dof_has_minimum_torque_at_dc():
    # |k - m w^2 + j c w| is monotonic when c^2 >= 2 k m (zeta >= 1/sqrt(2))
    z = ZeroDOF.from_damping_ratio(20e6, 550e-6, u.cm3_per_rev(1.5), 1.4e-4, 0.75)
    assert z.minimum_torque_frequency_hz() == 0.0
    grid = np.linspace(0.0, 100.0, 1001)
    mag = np.abs(z.torque_response(grid))
    assert np.all(np.diff(mag) > 0)


def test_overdamped_single_dof_minimum_torque_at_dc():
    # heavy linear damping: |T/X| (eq 4.12) grows from DC, so the minimum is at 0 Hz
    s = SingleDOF(20e6, 550e-6, u.cm3_per_rev(1.5), 1.4e-4, 5e5, 7e-3, 900e6, 8.9e-6)
    assert s.minimum_torque_frequency_hz() == 0.0
    mag = np.abs(s.torque_response(np.linspace(0.0, 100.0, 1001)))
    assert np.all(np.diff(mag) > 0)

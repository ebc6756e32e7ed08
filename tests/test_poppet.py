"""Poppet check valve, eq 3.11-3.20 (plants.poppet)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from acsr.params import PoppetValveParams
from plants import PoppetValve
from plants import poppet as pp


@pytest.fixture(scope="module")
def valve():
    return PoppetValve.table_3_1()


def test_resonance_eq_3_20():
    # Section 3.3.1: "For a valve mass of 1 g spring stiffnesses of 5 kN/m and 50 kN/m will
    # give resonant frequencies of 356 Hz and 1130 Hz respectively" (eq 3.20).
    base = PoppetValveParams.table_3_1()
    import dataclasses
    f5 = PoppetValve(dataclasses.replace(base, spring_stiffness=5e3)).resonant_frequency_hz
    f50 = PoppetValve(dataclasses.replace(base, spring_stiffness=50e3)).resonant_frequency_hz
    assert f5 == pytest.approx(356.0, rel=0.005)
    assert f50 == pytest.approx(1130.0, rel=0.005)


def test_damping_eq_3_19(valve):
    # eq 3.19 c = zeta 2 sqrt(k m): Table 3.1 zeta_Fr 0.5, k_Sp 50 kN/m, m 1 g -> 7.07 N s/m;
    # zeta_St 0.1, k_St 1000 kN/m -> 6.32 N s/m.
    assert valve.constants[pp.I_C_FREE] == pytest.approx(7.071, rel=1e-3)
    assert valve.constants[pp.I_C_STOP] == pytest.approx(6.325, rel=1e-3)


def test_orifice_area_eq_3_13(valve):
    # 10 mm seat, 45 deg: 2 sin cos x = x, a(1 mm) = sqrt(2) pi/4 (10^2 - 9^2) mm^2 = 21.10 mm^2
    assert valve.full_lift_area == pytest.approx(21.10e-6, rel=1e-3)
    assert valve.orifice_area(0.5e-3) == pytest.approx(
        math.sqrt(2) * math.pi / 4 * (100 - 9.5**2) * 1e-6, rel=1e-9)
    # seal leakage: 1e-4 of the 78.5 mm^2 seat, shut or pressed into the seat
    a_min = 1e-4 * math.pi / 4 * 0.01**2
    assert valve.orifice_area(0.0) == pytest.approx(a_min)
    assert valve.orifice_area(-1e-4) == pytest.approx(a_min)
    # beyond the stop the area does not grow
    assert valve.orifice_area(1.2e-3) == pytest.approx(valve.full_lift_area)


def test_three_contact_cases(valve):
    c = valve.constants
    dp = 1e5
    f_p = c[pp.I_AREA] * 0.4 * dp
    # case 1 (eq 3.16): x < 0, seat stiffness adds to the spring
    x = -1e-6
    _, acc, _ = pp.poppet_derivatives(x, 0.0, 0.0, 1e5 + dp, 1e5, c)
    assert acc == pytest.approx((f_p - (1e6 + 50e3) * x) / 1e-3, rel=1e-12)
    # case 2 (eq 3.17): free damping, spring only
    x, v = 0.3e-3, 0.1
    _, acc, _ = pp.poppet_derivatives(x, v, 0.0, 1e5 + dp, 1e5, c)
    assert acc == pytest.approx((f_p - 50e3 * x - 7.0711 * v) / 1e-3, rel=1e-4)
    # case 3 (eq 3.18): on the end stop
    x = 1.01e-3
    _, acc, _ = pp.poppet_derivatives(x, v, 0.0, 1e5 + dp, 1e5, c)
    assert acc == pytest.approx((f_p - 50e3 * x - 1e6 * 0.01e-3 - 6.3246 * v) / 1e-3, rel=1e-4)


def test_static_equilibrium_is_a_fixed_point(valve):
    # 10 bar: lift = A C_F dp / k = 78.5e-6*0.4*1e6/50e3 = 0.628 mm (partially open)
    dp = 10e5
    x = valve.constants[pp.I_AREA] * 0.4 * dp / 50e3
    assert x == pytest.approx(0.628e-3, rel=1e-3)
    q = valve.steady_flow(1e6 + dp, 1e6)
    d = valve.derivatives(np.array([x, 0.0, q]), 1e6 + dp, 1e6)
    assert_allclose(d, 0.0, atol=1e-9)
    # orifice equation at that lift: C_D a sqrt(2 dp / rho)
    assert q == pytest.approx(0.72 * valve.orifice_area(x) * math.sqrt(2 * dp / 850.0), rel=1e-12)


def test_reverse_flow_loss_opposes_flow(valve):
    # eq 3.14 with Q0|Q0|: a reversed flow under a reversed dp decays towards the reversed
    # quasi-steady leakage, it does not run away (as the printed Q0^2 would make it).
    c = valve.constants
    a = valve.leakage_area
    q_ss = -0.72 * a * math.sqrt(2 * 90e5 / 850.0)
    _, _, dq_big = pp.poppet_derivatives(0.0, 0.0, 3 * q_ss, 10e5, 100e5, c)
    _, _, dq_small = pp.poppet_derivatives(0.0, 0.0, 0.3 * q_ss, 10e5, 100e5, c)
    _, _, dq_ss = pp.poppet_derivatives(0.0, 0.0, q_ss, 10e5, 100e5, c)
    assert dq_big > 0 > dq_small
    assert abs(dq_ss) < 1e-9 * abs(dq_big)


def test_net_flow_eq_3_11(valve):
    c = valve.constants
    assert pp.poppet_flow(-0.2, 1e-5, c) == pytest.approx(1e-5 - 0.2 * math.pi / 4 * 0.01**2)


def test_implicit_q0_step(valve):
    c = valve.constants
    x, pu, pd = 0.5e-3, 50e5, 10e5
    q_ss = 0.72 * valve.orifice_area(x) * math.sqrt(2 * 40e5 / 850.0)
    # a huge step lands on the quasi-steady orifice flow (L-stable)
    assert pp.poppet_q0_implicit(0.0, x, pu, pd, 1.0, c) == pytest.approx(q_ss, rel=1e-3)
    assert pp.poppet_q0_implicit(-1e-3, x, pu, pd, 1.0, c) == pytest.approx(q_ss, rel=1e-3)
    # a tiny step agrees with explicit Euler to first order
    h = 1e-9
    _, _, dq = pp.poppet_derivatives(x, 0.0, 0.5 * q_ss, pu, pd, c)
    assert pp.poppet_q0_implicit(0.5 * q_ss, x, pu, pd, h, c) == pytest.approx(
        0.5 * q_ss + h * dq, rel=1e-6)
    # stiff when shut with flow trapped: rate |q0| / (l C_D^2 a_min)
    r = pp.poppet_relaxation_rate(0.0, 1e-4, c)
    assert r == pytest.approx(1e-4 / (1e-3 * 0.72**2 * valve.leakage_area), rel=1e-12)


def test_ideal_valve(valve):
    # open: orifice equation on the full-lift area; shut: leakage area
    q = valve.ideal_flow(100e5, 10e5)
    assert q == pytest.approx(0.72 * 21.10e-6 * math.sqrt(2 * 90e5 / 850.0), rel=1e-3)
    qr = valve.ideal_flow(10e5, 100e5)
    assert qr == pytest.approx(-0.72 * valve.leakage_area * math.sqrt(2 * 90e5 / 850.0), rel=1e-9)
    # continuous through the laminar transition
    dtr = pp.IDEAL_TRANSITION_PA
    assert valve.ideal_flow(dtr * (1 + 1e-9), 0.0) == pytest.approx(
        valve.ideal_flow(dtr * (1 - 1e-9), 0.0), rel=1e-6)


def test_bad_input():
    with pytest.raises(ValueError, match="density"):
        PoppetValve(PoppetValveParams.table_3_1(), density=-1.0)
    with pytest.raises(ValueError, match="mass"):
        import dataclasses
        dataclasses.replace(PoppetValveParams.table_3_1(), mass=0.0)
    with pytest.raises(ValueError, match="max_lift"):
        import dataclasses
        PoppetValve(dataclasses.replace(PoppetValveParams.table_3_1(), max_lift=0.02))


def test_valve_settles_to_static_lift_and_orifice_flow(valve):
    # Under a constant 10 bar difference the valve (eq 3.15-3.17, zeta_Fr = 0.5) settles
    # at its static lift A_Va C_F dp / k_Sp = 0.628 mm and the flow at the orifice
    # equation's value (eq 3.12 with dQ0/dt = 0).
    from scipy.integrate import solve_ivp

    pu, pd = 20e5, 10e5
    sol = solve_ivp(lambda t, y: valve.derivatives(y, pu, pd), (0.0, 0.02), [0.0, 0.0, 0.0],
                    method="Radau", rtol=1e-9, atol=[1e-12, 1e-9, 1e-13])
    assert sol.success
    x, v, q0 = sol.y[:, -1]
    assert x == pytest.approx(0.628e-3, rel=1e-3)
    assert abs(v) < 1e-6
    assert q0 == pytest.approx(valve.steady_flow(pu, pd), rel=1e-6)


@settings(max_examples=200, deadline=None)
@given(q0=st.floats(-1e-3, 1e-3), x=st.floats(-1e-3, 2e-3), dp=st.floats(-2e7, 2e7),
       h=st.floats(1e-9, 1e-2))
def test_implicit_step_properties(q0, x, dp, h):
    # the closed-form backward-Euler step of eq 3.14 satisfies q = q0 + h f(q) for any
    # step, lift and pressure; the area stays within [a_min, a(x_St)]
    c = pp.poppet_constants(PoppetValveParams.table_3_1())
    q = pp.poppet_q0_implicit(q0, x, dp, 0.0, h, c)
    _, _, dq = pp.poppet_derivatives(x, 0.0, q, dp, 0.0, c)
    assert q == pytest.approx(q0 + h * dq, rel=1e-9, abs=1e-15)
    a = pp.poppet_orifice_area(x, c)
    assert c[pp.I_AREA_MIN] <= a <= c[pp.I_AREA_MAX]

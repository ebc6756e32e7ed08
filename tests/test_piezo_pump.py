"""Piezo pump of thesis Chapter 3 and the Appendix B sizing (plants.piezo_pump)."""

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from acsr.params import PiezoPumpParams, appendix_sizes
from plants import PiezoPump
from plants import piezo_pump as pz


@pytest.fixture(scope="module")
def pump():
    return PiezoPump.table_3_1()


# ---------------------------------------------------------------- worked numbers
def test_loaded_displacement_116_um(pump):
    # §3.3.1 (after Fig 3.12): "for a 100 bar load the maximum displacement is 116 um";
    # eq 3.2 with d_Fr = 180 um, F_B = 70 kN, A_Ch = pi/4 56^2 mm^2.
    assert pump.loaded_displacement() == pytest.approx(116e-6, rel=0.01)


def test_ideal_flow_12e5_at_400_hz(pump):
    # same paragraph: "maximum ideal linear flow of 12 x 10^-5 m^3/s (7.2 lpm)" at 400 Hz.
    # A_Ch f d = 2.463e-3 * 400 * 116.7e-6 = 11.5e-5: the printed 12e-5 is rounded up
    # (4 % high), within the 5 % the project allows before a recorded deviation.
    assert pump.ideal_flow() == pytest.approx(12e-5, rel=0.05)
    assert pz.linear_flow(2.463e-3, 400.0, 116e-6) == pytest.approx(1.143e-4, rel=1e-3)


def test_current_26_a(pump):
    # §3.3.2.2: 21000 nF at 400 Hz, 0 to 1000 V -> "a peak demand current of 26 amps"
    # (eq 3.21 with the 500 V amplitude of a 0-1000 V drive; 1000 V would give 53 A).
    assert pump.peak_current() == pytest.approx(26.0, rel=0.02)


def test_temperature_rise_140_k(pump):
    # §3.3.2.3: U = 5 kJ/m^3, 400 Hz, k = 200 W/m^2K, 29e-3 m^2, 4.2e-4 m^3 -> "140 C".
    # Those rounded inputs give 144.8 K (3.4 %); the exact P-056.90 cylinder (56 x 169 mm)
    # gives v/A = D/4 and 140.0 K.
    assert pump.temperature_rise() == pytest.approx(140.0, rel=0.05)
    s = pz.PI_STACKS["P-056.90"]
    assert pz.temperature_rise(5e3, 400.0, s.volume, 200.0, s.surface) == pytest.approx(
        140.0, rel=1e-3)


def test_valve_resonance_eq_3_20(pump):
    # §3.3.1: 5 and 50 kN/m with 1 g -> 356 and 1130 Hz
    assert pump.replace(valve_spring_stiffness=5e3).valve.resonant_frequency_hz == pytest.approx(
        356.0, rel=0.005)
    assert pump.valve.resonant_frequency_hz == pytest.approx(1130.0, rel=0.005)


def test_blocking_force_and_free_displacement_eq_3_3_3_4():
    # eq 3.3 F_B = 2 P A_Ch; eq 3.4 d_Fr = 2 Q / (A_Ch f); Appendix B Heavy column:
    # 150 bar, 2.46e-3 m^2 -> 73.9 kN; 9.24e-5 m^3/s at 400 Hz -> 188 um.
    assert pz.optimal_blocking_force(150e5, 2.463e-3) == pytest.approx(73.9e3, rel=2e-3)
    assert pz.free_displacement_for(9.24e-5, 2.463e-3, 400.0) == pytest.approx(188e-6, rel=3e-3)
    # eq 3.3 maximises eq 3.2's flow over the chamber area at fixed F_B and P
    p, fb = 100e5, 70e3
    areas = np.linspace(0.5, 1.5, 201) * fb / (2 * p)
    q = [a * 180e-6 * 400 * max(1 - p * a / fb, 0) for a in areas]
    assert areas[int(np.argmax(q))] == pytest.approx(fb / (2 * p), rel=0.01)


def test_chamber_stiffness_eq_3_6_to_3_10(pump):
    # Hand values from Table 3.1 (A_Ch = 2.4630e-3 m^2, V = 2.4630e-6 m^3, L = h = 1 mm):
    # K_Fl = 1e9 / V = 4.060e14; K_Pi = 390e6 / A^2 = 6.429e13;
    # K_Ra = 4 E t / (pi D^3 L) = 1.501e15; K_Ax = E pi D t / (L A^2) = 6.003e15 [Pa/m^3]
    k = pump.stiffness_components
    assert k["fluid"] == pytest.approx(4.060e14, rel=1e-3)
    assert k["stack"] == pytest.approx(6.429e13, rel=1e-3)
    assert k["radial"] == pytest.approx(1.501e15, rel=1e-3)
    assert k["axial"] == pytest.approx(6.003e15, rel=1e-3)
    assert pump.total_stiffness == pytest.approx(5.305e13, rel=1e-3)


@pytest.mark.parametrize("i, row", list(enumerate([
    # Appendix B, printed: piston area m^2, max flow m^3/s, displacement um, free
    # displacement um, target blocking force kN, current A, temperature rise C
    (0.000467, 0.0000257, 66.7, 133, 28.9, 6.53, 87.5),
    (0.0007, 0.0000385, 60.5, 121, 47.7, 11.1, 113),
    (0.00117, 0.0000616, 96.8, 194, 47.7, 16.3, 113),
    (0.00163, 0.0000862, 87.5, 175, 73.9, 26.4, 140),
    (0.00233, 0.0000924, 93.8, 188, 73.9, 26.4, 140),
])))
def test_appendix_b_table(i, row):
    r = pz.appendix_b_row(appendix_sizes()[i])
    area, flow, disp, free, fb, amps, dtemp = row
    # printed to three figures: 1 % (one unit in the third figure is up to 0.8 %)
    assert r["piston_area_m2"] == pytest.approx(area, rel=0.01)
    assert r["max_flow_m3_s"] == pytest.approx(flow, rel=0.01)
    assert r["displacement_m"] * 1e6 == pytest.approx(disp, rel=0.01)
    assert r["free_displacement_m"] * 1e6 == pytest.approx(free, rel=0.01)
    assert r["target_blocking_force_n"] / 1e3 == pytest.approx(fb, rel=0.01)
    assert r["current_a"] == pytest.approx(amps, rel=0.01)
    assert r["temperature_rise_k"] == pytest.approx(dtemp, rel=0.01)


# ---------------------------------------------------------------- validation
def test_bad_parameters_raise():
    base = PiezoPumpParams.table_3_1()
    with pytest.raises(ValueError, match=r"chamber_diameter.*m"):
        dataclasses.replace(base, chamber_diameter=-0.05)
    with pytest.raises(ValueError, match=r"upstream_pressure = .* Pa"):
        PiezoPump(dataclasses.replace(base, upstream_pressure=5e5))
    with pytest.raises(ValueError, match=r"downstream_pressure = .* Pa"):
        PiezoPump(dataclasses.replace(base, downstream_pressure=0.5e5))
    with pytest.raises(ValueError, match="n_cycles"):
        PiezoPump(base).simulate(n_cycles=0)
    with pytest.raises(ValueError, match="valve"):
        PiezoPump(base).simulate(n_cycles=2, valve="magic")
    with pytest.raises(ValueError, match="valve_speed|speed"):
        PiezoPump(base).replace(valve_speed=3.0)
    with pytest.raises(ValueError, match=r"PoppetValveParams.mass = -0.001 kg"):
        PiezoPump(base).replace(valve_mass=-1e-3)
    with pytest.raises(ValueError, match=r"capacitance = -1.0 F"):
        pz.peak_current(400.0, -1.0, 500.0)


def test_failed_integration_names_time_and_state(pump):
    with pytest.raises(pz.SimulationError, match=r"t = .* s.*stored_volume"):
        pump.simulate(n_cycles=2, max_steps=20)


# ---------------------------------------------------------------- time domain
@pytest.mark.parametrize("valve", ["poppet", "ideal"])
def test_compiled_kernel_matches_solve_ivp_radau(pump, valve):
    ref = pump.simulate_reference(n_cycles=2, samples_per_cycle=100, valve=valve, rtol=1e-8)
    r = pump.simulate(n_cycles=2, samples_per_cycle=100, valve=valve, rtol=1e-6)
    for name in ("chamber_pressure", "outlet_flow", "inlet_flow", "volume_out", "volume_in"):
        scale = np.max(np.abs(ref[name]))
        assert np.max(np.abs(r[name] - ref[name])) < 2e-3 * scale, name
    assert r.mean_outlet_flow(1) == pytest.approx(ref.mean_outlet_flow(1), rel=1e-4)


def test_mass_conservation_over_a_cycle(pump):
    # in - out = change of stored volume (compression minus cavity) over each cycle,
    # from the recorded flows (trapezoid on a fine grid) and from the cumulative states.
    r = pump.simulate(n_cycles=6, samples_per_cycle=4000)
    swept = pump.chamber_area * pump.params.free_displacement
    for k in (0, 5):
        s = r.cycle(k)
        t = r.t[s]
        v_in = np.trapezoid(r["inlet_flow"][s], t)
        v_out = np.trapezoid(r["outlet_flow"][s], t)
        w = r["stored_volume"][s]
        assert abs(v_in - v_out - (w[-1] - w[0])) < 2e-3 * swept
        d_in = r["volume_in"][s][-1] - r["volume_in"][s][0]
        d_out = r["volume_out"][s][-1] - r["volume_out"][s][0]
        assert abs(d_in - d_out - (w[-1] - w[0])) < 1e-9 * swept
    # pressure and stored volume are one state: P = P_Va + K max(w, 0) (eq 3.5)
    p = r["chamber_pressure"]
    assert_allclose(p, pump.params.vapour_pressure + pump.total_stiffness
                    * np.maximum(r["stored_volume"], 0.0), rtol=1e-12)
    # steady state: mean in = mean out
    assert r.mean_inlet_flow(3) == pytest.approx(r.mean_outlet_flow(3), rel=1e-3)


def test_cavitation_floor_reached_at_800_hz(pump):
    # Figs 3.6/3.7: "on retraction of the piezo stack the chamber pressure is reaching the
    # cavitation limit"; the floor is the vapour pressure and a vapour cavity opens.
    r = pump.replace(driving_frequency=800.0).simulate(n_cycles=6, samples_per_cycle=400,
                                                       valve="ideal")
    s = slice(3 * 400, None)
    assert r["chamber_pressure"][s].min() == pytest.approx(pump.params.vapour_pressure, rel=1e-9)
    assert r["cavity_volume"][s].max() > 0.0
    assert np.all(r["chamber_pressure"] >= pump.params.vapour_pressure)


def test_linear_at_low_frequency_and_delivers_against_load(pump):
    # at low frequency the ideal-valve pump approaches the linear flow of eq 3.1/3.2, less
    # the fluid compressed and the seat leakage; the chamber pressure peaks above the load
    q = pump.replace(driving_frequency=100.0).mean_flow(n_cycles=12, skip_cycles=6, valve="ideal")
    q_lin = pump.ideal_flow(frequency=100.0)
    assert 0.85 * q_lin < q < q_lin


def test_flow_peaks_near_400_hz_for_50_kn_per_m(pump):
    # §3.3.1 / Fig 3.8: with the 50 kN/m, 1 g valve "the flow rate is approximately linear
    # up to the order of 400 Hz, but declines for higher frequencies".
    fs = np.arange(200.0, 900.0, 100.0)
    q = np.array([pump.replace(driving_frequency=f).mean_flow(24, 12) for f in fs])
    assert fs[int(np.argmax(q))] in (400.0, 500.0)
    assert q[-1] < 0.5 * q.max()
    # and 400 Hz is the best of the three Figure 3.9-3.11 cases (§3.3.1: "the optimal")
    q_weak = pump.replace(valve_spring_stiffness=5e3).mean_flow(24, 12)
    assert q[fs == 400.0][0] > q_weak


def test_high_response_poppet_follows_ideal_valve_below_500_hz(pump):
    # §3.3.1 / Fig 3.5: the 0.001 g poppet and the pressure-difference valve "up to 500 Hz
    # have a similar tendency but are altered at higher frequencies" (back flow of the
    # returning valve area, finite opening time). Reading of that description: below 500 Hz
    # both rise with frequency and the poppet keeps at least 3/4 of the ideal flow; by
    # 1000 Hz it has fallen below 0.6 of it.
    fs = np.array([100.0, 200.0, 300.0, 400.0, 500.0, 1000.0])
    hr = pump.replace(valve_mass=1e-6)
    q_hr = np.array([hr.replace(driving_frequency=f).mean_flow(24, 12) for f in fs])
    q_id = np.array([pump.replace(driving_frequency=f).mean_flow(24, 12, valve="ideal")
                     for f in fs])
    ratio = q_hr / q_id
    low = fs <= 500.0
    assert np.all(np.diff(q_hr[low]) > 0) and np.all(np.diff(q_id[low]) > 0)
    assert np.all(ratio[low] > 0.75)
    assert ratio[-1] < 0.6


def test_seat_penetration_reading_of_eq_3_11(pump):
    # Fig 3.12 / §3.3.1: "increasing the valve diameter and matching the spring stiffness is
    # beneficial". Read literally, eq 3.11 counts the 1.03 mm seat penetration of a 20 mm
    # poppet under 90 bar (eq 3.16, k_St + k_Sp = 1100 kN/m) as displaced fluid and the pump then
    # runs backwards; with the displacement term only off the seat it still delivers.
    big = pump.replace(valve_seat_diameter=20e-3, valve_spring_stiffness=100e3)
    lift = big.valve.static_lift(10e5, 100e5)
    assert lift == pytest.approx(-math.pi / 4 * 0.02**2 * 0.4 * 90e5 / 1.1e6, rel=1e-9)
    assert lift < -1e-3
    q_seated = big.mean_flow(20, 10)
    q_literal = big.replace(seat_displacement=True).mean_flow(20, 10)
    assert q_seated > 0.3 * pump.ideal_flow()
    assert q_literal < 0.5 * q_seated


def test_cavity_model_conserves_volume_where_a_clamp_does_not(pump):
    # Section 3.2.2 "a lower saturation limit models cavitation". A saturated pressure
    # integrator discards the volume the retracting stack opens below the vapour pressure,
    # so in steady state the mean inflow no longer equals the mean outflow; the vapour
    # cavity (default) keeps them equal. 800 Hz, 50 kN/m: the chamber cavitates every cycle.
    fast = pump.replace(driving_frequency=800.0)
    r = fast.simulate(24, 50)
    assert r["cavity_volume"].max() > 0.0
    assert r.mean_inlet_flow(12) == pytest.approx(r.mean_outlet_flow(12), rel=1e-3)
    rc = fast.replace(cavitation="clamp").simulate(24, 50)
    out_flow = rc.mean_outlet_flow(12)
    assert abs(rc.mean_inlet_flow(12) - out_flow) > 0.05 * abs(out_flow)
    with pytest.raises(ValueError, match="cavitation"):
        pz.PiezoPump(pump.params, cavitation="boil")

"""The piezo_pump and piezo_scalability experiments, --quick (thesis Chapter 3, Appendix B)."""

import json

import pytest

from experiments import piezo_pump, piezo_scalability


@pytest.fixture(scope="module")
def pump_summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("piezo")
    assert piezo_pump.main(["--quick", "--out", str(out), "--no-progress"]) == 0
    d = out / "piezo_pump"
    for name in ("fig_3_5_high_response_vs_ideal", "fig_3_8_flow_vs_frequency",
                 "fig_3_9_50kn_400hz", "fig_3_10_5kn_400hz", "fig_3_11_50kn_800hz",
                 "fig_3_12_flow_vs_diameter", "fig_3_13_flow_vs_load_pressure"):
        assert (d / f"{name}.png").is_file(), name
    assert (d / "sweeps.npz").is_file() and (d / "histories.npz").is_file()
    return json.loads((d / "summary.json").read_text())


def test_piezo_pump_keys_against_thesis(pump_summary):
    s = pump_summary
    # §3.3.1: 12e-5 m^3/s at 116 um (printed value rounded, 4 % above eq 3.1's)
    assert s["ideal_flow_m3_s_100bar"] == pytest.approx(12e-5, rel=0.05)
    assert s["loaded_displacement_um_100bar"] == pytest.approx(116.0, rel=0.01)
    # eq 3.20: 356 and 1130 Hz
    assert s["valve_resonance_hz"]["5"] == pytest.approx(356.0, rel=0.005)
    assert s["valve_resonance_hz"]["50"] == pytest.approx(1130.0, rel=0.005)
    # Fig 3.8: the 50 kN/m flow peaks "to the order of 400 Hz" (quick grid: 100 Hz steps)
    assert s["flow_peak_frequency_hz"] in (400.0, 500.0)
    assert s["peak_current_a"] == pytest.approx(26.0, rel=0.02)     # §3.3.2.2
    assert s["temperature_rise_k"] == pytest.approx(140.0, rel=0.05)  # §3.3.2.3
    assert s["mass_balance_residual_fraction_of_stroke_volume"] < 1e-9


def test_piezo_pump_deviations_have_reasons(pump_summary):
    devs = {d["key"]: d for d in pump_summary["deviations"]}
    # the two Fig 3.13 load-demand figures differ from the printed ones by > 5 %
    assert {"load_demand_peak_pressure_bar", "load_demand_peak_flow_m3_s"} <= set(devs)
    for d in devs.values():
        assert d["relative_difference"] > 0.05 and len(d["reason"]) > 20
    # nothing within 5 % is listed
    assert "peak_current_a" not in devs and "temperature_rise_k" not in devs


@pytest.fixture(scope="module")
def scal_summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("scal")
    assert piezo_scalability.main(["--quick", "--out", str(out), "--no-progress"]) == 0
    d = out / "piezo_scalability"
    assert (d / "table.csv").is_file() and (d / "appendix_b.png").is_file()
    return json.loads((d / "summary.json").read_text())


def test_piezo_scalability_table(scal_summary):
    s = scal_summary
    assert [r["name"] for r in s["table"]] == ["Light 1", "Light 2", "Intermediate 1",
                                               "Intermediate 2", "Heavy"]
    # Appendix B: Heavy (P-056.90, 21000 nF, 400 Hz) current demand 26.4 A
    assert s["heavy_current_a"] == pytest.approx(26.4, rel=0.005)
    # Appendix B: Light 1 (P-035.80, 5200 nF) 6.53 A, temperature rise 87.5 C
    light = s["table"][0]
    assert light["current_a"] == pytest.approx(6.53, rel=0.005)
    assert light["temperature_rise_k"] == pytest.approx(87.5, rel=0.005)
    # the current row uses the 500 V amplitude of the 0-1000 V drive
    assert s["current_voltage_amplitude_v"] == 500.0
    # every computed row is within the printed table's rounding
    assert s["worst_relative_difference"] < 0.01
    assert s["deviations"] == []

"""The Chapter 4 / Appendix C experiments: --quick runs write their summaries with the
contract keys, and the values match the thesis where it prints them."""

import json

import numpy as np
import pytest

from experiments import passive_transmissibility, scalability, torque_required


def _run(module, tmp_path):
    assert module.main(["--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    name = module.__name__.rsplit(".", 1)[-1]
    d = tmp_path / name
    summary = json.loads((d / "summary.json").read_text())
    assert summary["experiment"] == name and summary["quick"] is True
    assert list(d.glob("*.png")), "no figure written"
    assert list(d.glob("*.npz")), "no data written"
    return summary, d


def _dev_keys(summary):
    return {d["key"] for d in summary["deviations"]}


def test_torque_required(tmp_path):
    s, d = _run(torque_required, tmp_path)
    for key in ("zero_dof_min_torque_hz", "single_dof_min_torque_hz",
                "single_dof_torque_21hz_nm_per_m", "single_dof_torque_42hz_nm_per_m",
                "light1_torque_nm", "deviations"):
        assert key in s
    # eq 4.5 minimum 23.6 Hz (THESIS_NOTES); §4.2.2.1 reads 24.2 Hz off Figure 4.7
    assert s["zero_dof_min_torque_hz"] == pytest.approx(23.6, abs=0.1)
    assert s["zero_dof_min_torque_hz"] == pytest.approx(24.2, rel=0.03)
    # §4.2.2.1: 21.0 Hz; 4600 N m/m at 21 Hz; 22700 N m/m at 42 Hz (900 MPa)
    assert s["single_dof_min_torque_hz"] == pytest.approx(21.0, abs=0.1)
    assert s["single_dof_torque_21hz_nm_per_m"] == pytest.approx(4600, rel=0.01)
    assert s["single_dof_torque_42hz_nm_per_m"] == pytest.approx(22700, rel=0.01)
    # §4.3 prints 1.9 Nm; eq 4.5 with Table 4.1 gives ~1.74 Nm (THESIS_NOTES) -> deviation
    assert s["light1_torque_nm"] == pytest.approx(1.74, rel=0.01)
    assert _dev_keys(s) == {"light1_torque_nm"}
    data = np.load(d / "torque_required.npz")
    assert np.all(np.isfinite(data["fig_4_8_single_dof_900mpa_nm_per_m"]))


def test_passive_transmissibility(tmp_path):
    s, d = _run(passive_transmissibility, tmp_path)
    for key in ("single_dof_peak_hz", "single_dof_min_hz", "deviations"):
        assert key in s
    # Figure 4.9 prints no numbers: the peak must sit at the rotor-on-fluid pole of eq 4.11,
    # sqrt(k2 / I) / 2 pi = sqrt(11.53 / 1.4e-4) / 2 pi = 45.7 Hz (Table 4.1), within 2 %
    assert s["single_dof_peak_hz"] == pytest.approx(45.7, rel=0.02)
    assert 15.0 < s["single_dof_min_hz"] < s["single_dof_peak_hz"]
    # Table 6.1: eq 4.9 gives 8.96 N m/rad, not the printed 11.5 (recorded as a deviation)
    assert s["table_6_1_hydraulic_stiffness_nm_per_rad"] == pytest.approx(8.96, rel=0.005)
    assert "table_6_1_hydraulic_stiffness_nm_per_rad" in _dev_keys(s)
    # bulk-modulus trend of Figure 6.11: notch rises towards the zero-DOF limit
    mins = s["table_6_1_min_hz_by_bulk_modulus_mpa"]
    seq = [mins[k] for k in ("100", "300", "500", "700", "inf")]
    assert all(a < b for a, b in zip(seq, seq[1:]))
    data = np.load(d / "passive_transmissibility.npz")
    zero = data["fig_4_9_zero_dof_n_per_m"]
    assert zero[-1] > zero[len(zero) // 2]  # §4.2.2.1: zero DOF force rises with frequency


def test_scalability(tmp_path):
    s, _ = _run(scalability, tmp_path)
    for key in ("light1_zero_dof_equivalent_mass_kg", "heavy_zero_dof_equivalent_mass_kg",
                "table", "deviations"):
        assert key in s
    # Appendix C: "Zero DOF Equivalent Mass (kg) 810 ... 7820"
    assert s["light1_zero_dof_equivalent_mass_kg"] == pytest.approx(810, rel=0.01)
    assert s["heavy_zero_dof_equivalent_mass_kg"] == pytest.approx(7820, rel=0.01)
    assert [r["name"] for r in s["table"]] == ["Light 1", "Light 2", "Intermediate 1",
                                               "Intermediate 2", "Heavy"]
    printed_inertia = {"Light 1": (1.2, 0.238, 0.0594), "Light 2": (1.76, 0.44, 0.11),
                       "Intermediate 1": (3.12, 0.733, 0.183),
                       "Intermediate 2": (4.42, 1.08, 0.271), "Heavy": (3.05, 0.825, 0.206)}
    printed_m1 = {"Light 1": 567, "Light 2": 851, "Intermediate 1": 1540,
                  "Intermediate 2": 2150, "Heavy": 5470}
    printed_d = {"Light 1": 34.9, "Light 2": 38.9, "Intermediate 1": 45.9,
                 "Intermediate 2": 54.6, "Heavy": 62.2}
    for row in s["table"]:
        assert row["single_dof_mass_estimate_kg"] == pytest.approx(printed_m1[row["name"]],
                                                                   rel=0.01)
        assert row["piston_diameter_mm"] == pytest.approx(printed_d[row["name"]], abs=0.06)
        for pump, inertia in zip(row["pumps"], printed_inertia[row["name"]]):
            assert pump["maximum_inertia_kg_cm2"] == pytest.approx(inertia, rel=0.01)
    # reconstructed torque method: Appendix C's 2-figure torques, rms within 5 %
    assert s["appendix_c_method_torque_rms_relative_error"] < 0.05
    # ... and every printed torque within 5 % except Light 1 pump 3 (0.39 N m, a likely misprint)
    method_devs = {k for k in _dev_keys(s) if "appendix_c_method" in k}
    assert method_devs == {"Light 1.pump3.appendix_c_method_torque_minus_10pct_nm"}
    # Appendix A: 182 W (we get F0 V0 / 2 pi = 187 W from 35 kN, 33.6 mm/s) and 24 %
    assert s["appendix_a_output_power_w"] == pytest.approx(182, rel=0.05)
    assert s["appendix_a_efficiency"] == pytest.approx(0.24, abs=0.005)
    # eq 4.15: at constant gearing ratio, torque per tonne is the same for every size
    assert s["eq_4_15_torque_per_mtow_spread"] < 1e-9
    # the 0.7 factor: at least one candidate computation reproduces it within 1 %
    cands = s["single_dof_mass_factor_candidates"].values()
    assert min(abs(c - 0.7) for c in cands) < 0.007


def test_runs_as_python_m_module(tmp_path):
    # `python -m experiments.<name>` (module run as __main__) writes OUT/<name>/summary.json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    proc = subprocess.run([sys.executable, "-m", "experiments.scalability", "--quick",
                           "--no-progress", "--out", str(tmp_path)], cwd=root,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "scalability" / "summary.json").exists()

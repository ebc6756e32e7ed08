"""experiments.passive_response --quick: summary keys and the physics they must show."""

import json
import math

import pytest


@pytest.mark.slow
def test_quick_passive_response(tmp_path):
    from experiments import passive_response

    assert passive_response.main(["--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    d = json.loads((tmp_path / "passive_response" / "summary.json").read_text())
    for key in ("frequencies_hz", "fundamental_n_per_m", "rms_n_per_m", "baseline_n_per_m",
                "passive_minimum_hz", "absorber_band_hz", "quality_factor",
                "piston_leakage_choice", "deviations"):
        assert key in d
    n = len(d["frequencies_hz"])
    assert len(d["fundamental_n_per_m"]) == len(d["rms_n_per_m"]) == len(d["baseline_n_per_m"]) == n
    # Section 6.1.1/6.1.3: a passive minimum near 20 Hz (quick grid: 2 Hz spacing there),
    # below the baseline strut of eq 6.1 (k_Bl(20 Hz) = 15.44 kN/mm)
    assert 16.0 <= d["passive_minimum_hz"] <= 22.0
    assert math.isclose(d["baseline_n_per_m"][d["frequencies_hz"].index(20.0)], 15.44e6,
                        rel_tol=1e-3)
    assert min(d["fundamental_n_per_m"]) < 0.8 * min(d["baseline_n_per_m"])
    # RMS (all components) can never be below the fundamental alone
    assert all(r >= f * (1 - 1e-9) for r, f in zip(d["rms_n_per_m"], d["fundamental_n_per_m"]))
    # the rejected Table 5.2 piston leakage removes the absorber effect (issue 3 note)
    choice = d["piston_leakage_choice"]
    assert choice["chosen_m3_per_s_pa"] == 1e-13
    assert choice["min_fundamental_ratio_rejected_over_chosen"] > 1.3
    assert (tmp_path / "passive_response" / "fig_6_3_passive_response.png").exists()

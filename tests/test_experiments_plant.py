"""The plant engineer's experiments run with --quick and write their summary keys."""

from __future__ import annotations

import json

import pytest

from experiments import circuits, linearisation


def _summary(tmp_path, module, name):
    assert module.main(["--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    return json.loads((tmp_path / name / "summary.json").read_text())


def test_linearisation_quick(tmp_path):
    s = _summary(tmp_path, linearisation, "linearisation")
    assert s["max_relative_error_5_100hz"] < 0.01  # issue 3: within 1 % from 5 to 100 Hz
    pl = s["piston_leakage_choice"]
    assert pl["chosen_m3_per_s_pa"] == pytest.approx(1e-13)
    assert pl["rejected_m3_per_s_pa"] == pytest.approx(1e-11)
    assert s["free_play_choice"]["chosen_half_width_deg"] == 20.0
    assert (tmp_path / "linearisation" / "linearisation.png").exists()


def test_circuits_quick(tmp_path):
    s = _summary(tmp_path, circuits, "circuits")
    for key in ("refeeding_dominant_residual_harmonic", "refeeding_residual_rms_n",
                "enclosed_residual_rms_n"):
        assert key in s
    # Section 4.4.2: the enclosed circuit's net force is smooth, the refeeding one is not
    assert s["enclosed_residual_rms_n"] < 0.1 * s["refeeding_residual_rms_n"]
    # the fundamental is cancelled in both (secant iteration)
    assert s["enclosed_residual_fundamental_n"] < 0.01 * s["input_spring_force_n"]
    assert s["refeeding_residual_fundamental_n"] < 0.01 * s["input_spring_force_n"]
    assert (tmp_path / "circuits" / "circuits.png").exists()

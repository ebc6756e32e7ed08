"""Quick versions of the airframe_control and airframe_failure experiments: keys and
physics (limits, power, the least-squares bound)."""

import json
import math

import pytest

from experiments import airframe_control, airframe_failure

CONTROLLER_KEYS = {"acceleration_reduction_db", "harmonic_reduction_db", "max_acceleration_g",
                   "peak_torque_nm", "rms_torque_nm", "max_power_w", "shaft_torque_reversals",
                   "convergence_revolutions_30db"}


@pytest.mark.slow
def test_airframe_control_quick(tmp_path):
    assert airframe_control.main(["--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    s = json.loads((tmp_path / "airframe_control" / "summary.json").read_text())
    assert s["plant_model"] == "linear"  # --quick: linear EHAs
    lim = s["limits"]
    floor = s["least_squares_floor_db"]
    for name in ("fxlms", "hhc", "qp"):
        c = s["controllers"][name]
        assert CONTROLLER_KEYS <= set(c)
        assert set(c["harmonic_reduction_db"]) == {"h1", "h2", "h3"}
        assert c["peak_torque_nm"] <= lim["torque_limit_nm"] + 1e-9
        assert c["max_power_w"] <= lim["power_limit_w"]
        # no controller beats the unconstrained least-squares command (linear model)
        assert c["acceleration_reduction_db"] <= floor[0] + 0.5
        assert c["acceleration_reduction_db"] > 3.0  # it does reduce
    assert isinstance(s["strut_force_nulling_vs_acceleration_db"], float)
    sat = s["saturation"]
    assert {"qp", "hhc_clipped", "hhc_scaled"} <= set(sat)
    assert all(math.isfinite(sat[k]) and sat[k] > 0 for k in ("qp", "hhc_clipped", "hhc_scaled"))


@pytest.mark.slow
def test_airframe_failure_quick(tmp_path):
    assert airframe_failure.main(["--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    s = json.loads((tmp_path / "airframe_failure" / "summary.json").read_text())
    assert {"reduction_db_before", "reduction_db_after", "reallocated"} <= set(s)
    assert isinstance(s["reallocated"], bool)
    assert s["reduction_db_before"] > 3.0
    # linear EHAs (quick): the loss is found and the three keep >= 10 dB (HHC)
    h = s["controllers"]["hhc"]
    assert h["reallocated"] and h["detected_actuator"] == [s["failed_actuator"]]
    assert h["reduction_db_after"] >= 10.0
    assert h["rms_command_after_nm"][s["failed_actuator"]] == 0.0

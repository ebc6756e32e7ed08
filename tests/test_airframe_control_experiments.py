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
    # which T each controller's last update used (HHC and QP refine it online)
    assert s["t_matrix"]["fxlms"] == "model"
    for name in ("hhc", "qp"):
        assert s["controllers"][name]["t_matrix"] in ("identified", "model")
        cmp_ = s["t_identification"]["nominal"][name]
        assert {"model", "identified", "gain_db", "prediction_error_ratio"} <= set(cmp_)
        # linear EHAs and the exact model: the identification has nothing to correct,
        # the safeguard keeps the model and the result is the model's within 0.5 dB
        assert abs(cmp_["gain_db"]) <= 0.5, cmp_
    bound = s["bound"]
    opt = bound["constrained_optimum_db"]["nominal"]
    assert all(o <= f + 1e-6 for o, f in zip(opt, floor))
    # the QP converges toward its own constrained optimum, not beyond it
    assert s["controllers"]["qp"]["acceleration_reduction_db"] <= opt[0] + 0.5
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
    # the QP finds the loss too (its updates are not stalled by the measurement screen)
    q = s["controllers"]["qp"]
    assert q["reallocated"] and q["detected_actuator"] == [s["failed_actuator"]]
    assert q["reduction_db_after"] <= s["constrained_optimum_db_after"] + 0.5
    # linear EHAs have no free play: the model after the loss is the intact one
    assert not q["loss_model_used"]
    assert s["constrained_optimum_db_after_runs_free"][0] == s["constrained_optimum_db_after"]
    assert s["t_matrix"] in ("identified", "model")
    for name in ("qp", "hhc"):
        assert "model_t" in s["controllers"][name]


def test_constrained_optimum_is_the_bound_within_the_limits():
    """The QP's steady-state problem on the linear airframe (every limit, the
    non-reversing shaft): at most the least-squares floor, which it equals without the
    shaft constraint (the RMS/peak/stroke limits alone do not bind here); with it the
    mean torque that keeps the shafts loaded takes the RMS budget (both bind)."""
    af, plant = airframe_control.make_airframe("linear")
    sc = airframe_control.airframe_scenario(af, 1.0, 16.0)
    opt = airframe_control.constrained_optimum(plant, sc, 1000.0)
    free = airframe_control.constrained_optimum(plant, sc, 1000.0, shaft=False)
    assert opt["status"] == free["status"] == "optimal"
    for k in range(3):
        assert abs(free["reduction_db"][k] - free["floor_db"][k]) < 0.01
        assert opt["reduction_db"][k] <= opt["floor_db"][k] + 1e-6
    assert opt["floor_db"][0] < 20.0  # no controller reaches 20 dB on this airframe
    assert set(opt["binding"]) == {"rms_torque", "non_reversing_shaft"}
    lim = opt["limits"]
    for a in range(4):
        assert opt["rms_torque_nm"][a] <= lim["rms_nm"] * (1 + 1e-6)
        assert opt["peak_torque_nm"][a] <= lim["peak_nm"]
        assert opt["stroke_m"][a] <= lim["stroke_m"] * (1 + 1e-6)
        assert opt["mean_power_w"][a] <= lim["power_w"]
        # s m - sum_k |tau_k| >= margin (drive sign negative)
        assert (-opt["mean_torque_nm"][a] - opt["shaft_harmonic_sum_nm"][a]
                >= lim["shaft_margin_nm"] * (1 - 1e-6))
    assert free["binding"] == []
    # a larger continuous rating relaxes it
    more = airframe_control.constrained_optimum(plant, sc, 1000.0, rms_scale=1.5)
    assert more["reduction_db"][0] > opt["reduction_db"][0] + 1.0

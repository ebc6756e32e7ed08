"""The controller experiments' --quick runs: summary keys (the issue's contract), finite
values, physical sanity; and the controller timings used by experiments.benchmark."""

import json
import math

import pytest

pytestmark = pytest.mark.slow  # each quick run takes 5-15 s on the shared 2-core machine


def _summary(tmp_path, name):
    import importlib

    mod = importlib.import_module(f"experiments.{name}")
    assert mod.main(["--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    return json.loads((tmp_path / name / "summary.json").read_text())


METRIC_KEYS = {"fundamental_attenuation_db", "harmonic_attenuation_db", "rms_ratio_vs_baseline",
               "convergence_revolutions", "peak_torque_nm", "rms_torque_nm",
               "torque_per_harmonic_nm", "torque_reversals", "mean_electrical_power_w"}


def test_compare_controllers_quick(tmp_path):
    s = _summary(tmp_path, "compare_controllers")
    assert set(s["controllers"]) == {"passive", "manual_search", "fxlms", "hhc", "qp"}
    for case in ("controllers", "fixed_offset", "managed_offset"):
        for name, m in s[case].items():
            assert METRIC_KEYS <= set(m), (case, name)
            assert set(m["harmonic_attenuation_db"]) == {"2", "3", "4", "5"}
            assert m["peak_torque_nm"] <= 6.0 + 1e-9  # never beyond the KBMS 17x01C peak
    assert s["by_frequency"] and all(set(v) >= {"passive", "qp"}
                                     for v in s["by_frequency"].values())
    assert s["controllers"]["passive"]["fundamental_attenuation_db"] == 0.0
    # the QP with its shaft constraint keeps the pump shaft loaded (issue 4 target)
    assert s["controllers"]["qp"]["torque_reversals"] == 0
    assert s["controllers"]["qp"]["max_shaft_slack_nm"] < 1e-6
    # even 1 s of adaptation beats the passive fundamental by 20 dB on this plant
    assert s["controllers"]["qp"]["fundamental_attenuation_db"] > 20.0
    assert len(s["harmonic_torque_nm"]["torque_nm"]) == 5
    assert "answer" in s["harmonic_torque_nm"]
    assert set(s["targets"]) >= {"fundamental_attenuation_db", "qp_torque_reversals"}
    assert (tmp_path / "compare_controllers" / "compare_controllers.png").exists()


def test_rotor_speed_quick(tmp_path):
    s = _summary(tmp_path, "rotor_speed")
    att = s["fundamental_attenuation_db"]["ramp_-20pct"]
    assert set(att) == {"hhc_fixed", "hhc_tracked"}
    for v in att.values():
        assert math.isfinite(v["during"]) and math.isfinite(v["after"])
        assert v["before"] > 10.0  # converged at nominal speed before the ramp


def test_robustness_quick(tmp_path):
    s = _summary(tmp_path, "robustness")
    for key in ("fxlms_max_stable_phase_error_deg", "hhc_max_stable_phase_error_deg"):
        assert 0.0 <= s[key] <= 120.0
    # exact path (zero error) converges for both; theory bounds are reported
    for n in ("fxlms", "hhc"):
        g = s["phase_grid"][n]
        assert g["stable"][g["phase_deg"].index(0.0)]
    assert s["theory_deg"]["classical_gradient_deg"] == 90.0


def test_controller_timings_quick():
    from experiments._bench_controllers import controller_timings

    t = controller_timings(quick=True)
    for key in ("qp_update_ms_median", "estimator_fxlms_step_us_median"):
        assert t[key] > 0 and math.isfinite(t[key])  # measured, not asserted against targets

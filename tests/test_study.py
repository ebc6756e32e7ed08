"""acsr.study: one closed-loop run reduced to the named metrics; true vs nominal plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from acsr import Scenario, study
from acsr import metrics as M
from acsr.loop import run_open_loop
from tests._toy import ConstantController, ToyPlant

SC = Scenario(frequency_hz=20.0, duration_s=0.6)  # 12 revolutions (the window is the last 10)


def _db(ref: float, val: float) -> float:
    return 20.0 * math.log10(ref / val)


def test_metrics_are_the_named_ones_and_agree_with_the_results():
    plant = ToyPlant(frequency_hz=25.0)
    ctl = ConstantController(0.3)  # a constant torque: F_net changes by its static part only
    r = study.evaluate(plant, ctl, SC)
    m = r.metrics
    assert set(m) == set(study.metric_names(5))
    assert not r.failed and m["error"] == ""
    # attenuation per order against the passive run, from the two Results directly
    h = r.result.harmonics("F_net", 5).amplitude
    h0 = r.passive.harmonics("F_net", 5).amplitude
    for k in range(1, 6):
        assert m[f"attenuation_db_h{k}"] == pytest.approx(_db(h0[k - 1], h[k - 1]), abs=1e-9)
        assert m[f"harmonic_n_h{k}"] == pytest.approx(h[k - 1], rel=1e-12)
    assert m["fundamental_attenuation_db"] == m["attenuation_db_h1"]
    np.testing.assert_allclose(r.per_order("attenuation_db"),
                               [m[f"attenuation_db_h{k}"] for k in range(1, 6)])
    base = M.baseline_strut_harmonics(SC, 5)
    assert m["attenuation_vs_baseline_db_h1"] == pytest.approx(_db(base[0], h[0]), abs=1e-9)
    assert m["rms_ratio_vs_baseline"] == pytest.approx(m["rms_n"] / M.baseline_strut_rms(SC),
                                                       rel=1e-12)
    # the command is the constant 0.3 N m: peak, RMS and mean are 0.3, no harmonics
    assert m["peak_torque_nm"] == pytest.approx(0.3, abs=1e-12)
    assert m["rms_torque_nm"] == pytest.approx(0.3, rel=1e-9)
    assert m["mean_torque_nm"] == pytest.approx(0.3, abs=1e-12)
    assert m["torque_nm_h1"] < 1e-9
    # the toy plant records neither shaft torque nor power: NaN, not 0
    for key in ("torque_reversals", "shaft_unloaded_fraction", "mean_electrical_power_w"):
        assert math.isnan(m[key]), key
    assert m["fallback"] is False and m["fallback_reason"] == ""
    d = r.to_dict()
    assert len(d["fundamental_per_revolution_n"]) == math.floor(r.result.revolutions() + 1e-9)
    assert d["controller"]["name"] == "ConstantController"


def test_passive_is_its_own_reference():
    r = study.evaluate(ToyPlant(), None, SC)
    assert r.result is r.passive
    assert r.metrics["fundamental_attenuation_db"] == pytest.approx(0.0, abs=1e-12)
    assert r.metrics["rms_ratio_vs_passive"] == pytest.approx(1.0, rel=1e-12)
    assert r.metrics["convergence_revolutions"] == 0.0


def test_model_plant_designs_the_controller_true_plant_is_simulated():
    true, model = ToyPlant(frequency_hz=25.0), ToyPlant(frequency_hz=25.0, gain=3000.0)
    ctl = ConstantController(-0.5)
    r = study.evaluate(true, ctl, SC, model_plant=model)
    f = np.array([20.0, 40.0])
    np.testing.assert_allclose(ctl.info.secondary_path(f),
                               model.controller_info_data()["secondary_path"](f))
    assert ctl.info.plant_data["gain"] == 3000.0
    # the record is the true plant's: the same open-loop run with the same command
    cmd = np.full(SC.n_samples(2000.0), -0.5)
    ref = run_open_loop(true, SC, cmd)
    np.testing.assert_allclose(r.result["F_net"], ref["F_net"], rtol=1e-12, atol=1e-9)
    assert r.result.metadata["plant"]["model_plant"]["g"] == 3000.0
    # without model_plant the controller sees the true plant
    ctl2 = ConstantController(-0.5)
    study.evaluate(true, ctl2, SC)
    assert ctl2.info.plant_data["gain"] == 1000.0


def test_a_failing_run_is_recorded_not_raised():
    r = study.evaluate(ToyPlant(), ConstantController(math.nan), SC)
    m = r.metrics
    assert r.failed and m["error"].startswith("CommandError")
    assert math.isfinite(m["failure_time_s"])
    numeric = [k for k in study.metric_names() if k not in ("failed", "error", "fallback",
                                                            "fallback_reason",
                                                            "failure_time_s")]
    assert all(math.isnan(m[k]) for k in numeric)
    from acsr import SimulationError

    with pytest.raises(SimulationError):
        study.evaluate(ToyPlant(), ConstantController(math.nan), SC, catch=False)


def test_bad_arguments_raise_before_work():
    with pytest.raises(ValueError, match="unknown option"):
        study.evaluate(ToyPlant(), None, SC, sample_rate=2000.0)
    with pytest.raises(ValueError, match="controller = 'lms'"):
        study.evaluate(ToyPlant(), "lms", SC)
    with pytest.raises(ValueError, match="Scenario"):
        study.evaluate(ToyPlant(), None, "20 Hz")
    with pytest.raises(ValueError, match="controller_info_data"):
        study.ModelPlant(ToyPlant(), object())
    with pytest.raises(ValueError, match="no options"):
        study.make_controller("passive", step_size=1.0)
    for bad in (3, -1, 1.0, True):  # ToyPlant's F_net has one channel
        with pytest.raises(ValueError, match="channel"):
            study.evaluate(ToyPlant(), ConstantController(0.0), SC, channel=bad)


@pytest.mark.slow
def test_hhc_on_the_eha_by_name():
    """The thesis test (0.18 mm, 20 Hz, 1 s) with HHC's defaults on the proof-of-concept
    EHA: the fundamental is attenuated well beyond the passive device (Chapter 6; the
    compare_controllers summary has 33.6 dB at 1 s) and the torque stays in the motor's
    6 N m."""
    from plants import ResonantEHA

    r = study.evaluate(ResonantEHA.proof_of_concept(), "hhc", Scenario(duration_s=1.0))
    m = r.metrics
    assert not r.failed
    assert m["fundamental_attenuation_db"] > 20.0
    assert m["peak_torque_nm"] <= 6.0
    assert m["torque_reversals"] >= 0 and math.isfinite(m["mean_electrical_power_w"])
    assert m["convergence_revolutions_30db"] <= 20.0

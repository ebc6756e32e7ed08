"""experiments.faults --quick: the fault table and the robustness rows are produced, with
0 crashes and every command within its limits (the full table is the experiment's)."""

import json

import pytest


@pytest.mark.slow
def test_faults_quick(tmp_path):
    from experiments import faults

    assert faults.main(["--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    s = json.loads((tmp_path / "faults" / "summary.json").read_text())
    assert {r["fault"] for r in s["fault_table"]} == set(faults.QUICK_FAULTS)
    assert s["crashes"] == 0 and s["runs_outside_limits"] == 0
    assert s["runs_with_nonfinite_output"] == 0
    for row in s["fault_table"]:
        assert row["max_abs_command_during_nm"] <= row["torque_limit_nm"]
    rob = s["robustness_36deg"][0]
    assert rob["frequency_hz"] == 25.0 and rob["divergence_detected_at_s"] is not None


def test_passive_beat_25hz():
    """The passive proof-of-concept EHA reaches a periodic steady state at 20 Hz but
    beats at 25 Hz (per-revolution F_net variance over revolutions 5..80 spans a factor
    of ~55 there against ~1.006 at 20 Hz): the regime a re-engagement after a fallback
    starts from at 25 Hz (experiments.faults, part 3)."""
    from experiments.faults import passive_beat

    assert passive_beat(20.0, 4.0) < 1.05
    assert passive_beat(25.0, 4.0) > 10.0


@pytest.mark.slow
@pytest.mark.parametrize("name", ["fxlms", "hhc"])
def test_25hz_36deg_reidentifies_and_converges(name):
    """Issue 15's last target: at 25 Hz with a +36 deg secondary-path phase error FxLMS
    and HHC (defaults) diverge, fall back, re-identify the path online and converge.
    Before the shaft rule kept the harmonics where no scale loads the shaft (it raised
    the mean to 0.3 + sum_k |u_k| N m and scaled the harmonics under the 2.1 N m RMS
    limit) both stayed near 1 dB after the re-engagement (measured over the last 10
    revolutions of 3 s: FxLMS -0.3 dB, HHC 1.3 dB); with it 43 and 45 dB, as the
    QPAllocator, whose shaft constraint has a slack, reaches (47.5 dB over 6 s)."""
    from experiments.faults import robustness_run

    r = robustness_run(name, 25.0, 36.0, 3.0, seed=0)
    assert r["divergence_detected_at_s"] is not None, r
    assert r["re_engaged_at_s"] is not None, r
    assert not r["fallback_at_end"], r
    assert r["attenuation_last_10_rev_db"] >= 30.0, r

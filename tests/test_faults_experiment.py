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
    and HHC (defaults) diverge, fall back, re-identify the path online and converge
    (the robustness cell of experiments.faults itself, 6 s). With the command rule where
    no scale loads the shaft (``Supervisor(least_unloaded="never")``, what main did)
    both stay near 1 dB after re-engaging: over the last 10 revolutions FxLMS 1.1 dB,
    HHC 1.2 dB; with the least-unloaded rule (the default: FxLMS from the start, HHC
    from the re-engagement) 46.8 and 42.8 dB, near the QPAllocator's 47.5 dB."""
    from experiments.faults import robustness_run

    r = robustness_run(name, 25.0, 36.0, 6.0, seed=0)
    assert r["divergence_detected_at_s"] is not None, r
    assert r["re_engaged_at_s"] is not None, r
    assert not r["fallback_at_end"], r
    assert r["attenuation_last_10_rev_db"] >= 30.0, r


@pytest.mark.slow
def test_fxlms_25hz_minus_36deg_converges():
    """FxLMS at 25 Hz with a -36 deg path error: with the command rule it alternates every
    revolution between the shaft rule (mean 1.82 N m, sum_k |u_k| 2.03 N m) and the
    command rule (2.02 N m, harmonics scaled to 1.72 N m) and holds near 19 dB (19.1 dB
    over the last 10 revolutions of 2 s on main, 17.9 dB of 6 s); with the least-unloaded
    rule it converges without a fallback (54.1 dB)."""
    from experiments.faults import robustness_run

    r = robustness_run("fxlms", 25.0, -36.0, 2.0, seed=0)
    assert r["divergence_detected_at_s"] is None and not r["fallback_at_end"], r
    assert r["attenuation_last_10_rev_db"] >= 30.0, r

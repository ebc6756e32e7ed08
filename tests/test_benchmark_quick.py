"""experiments.benchmark --quick runs and writes the issue's keys (no time is asserted)."""

from __future__ import annotations

import json

import pytest

from experiments import benchmark

#: sections timed in the second test below: they compile only what the controller tests
#: compile, so that test runs on the other xdist worker, beside this file's lane compile
#: (tests/conftest.py groups only the first test with the lane tests)
_ELSEWHERE = ("controller_timings",)


@pytest.mark.slow
def test_benchmark_quick_writes_keys(tmp_path):
    # every section but the airframe's (its kernels' first compile takes minutes; they are
    # tested in tests/test_airframe.py) and the controller timings (below)
    sections = ",".join(s.name for s in benchmark.SECTIONS
                        if s.name != "airframe" and s.name not in _ELSEWHERE)
    assert benchmark.main(["--quick", "--out", str(tmp_path), "--no-progress",
                           "--sections", sections]) == 0
    s = json.loads((tmp_path / "benchmark" / "summary.json").read_text())
    for key in ("plant_realtime_factor", "plant_relative_error", "batch_plant_seconds_per_second",
                "closed_loop_realtime_factor", "solve_ivp_realtime_factor"):
        assert key in s
    assert s["plant_relative_error"] <= 1e-4  # accuracy is a requirement, speed is measured
    assert (tmp_path / "benchmark" / "benchmark_table.txt").exists()


@pytest.mark.slow
def test_benchmark_quick_controller_timings(tmp_path):
    assert benchmark.main(["--quick", "--out", str(tmp_path), "--no-progress",
                           "--sections", ",".join(_ELSEWHERE)]) == 0
    s = json.loads((tmp_path / "benchmark" / "summary.json").read_text())
    timings = s["controller_timings"]
    assert {"hhc_step_us_median", "kalman_step_us_median"} <= set(timings)
    assert all(v > 0.0 for v in timings.values() if isinstance(v, float))
    assert "plant_realtime_factor" not in s  # only the chosen section ran

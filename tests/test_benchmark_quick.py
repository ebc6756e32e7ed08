"""experiments.benchmark --quick runs and writes the issue's keys (no time is asserted)."""

from __future__ import annotations

import json

import pytest

from experiments import benchmark


@pytest.mark.slow
def test_benchmark_quick_writes_keys(tmp_path):
    # every section but the airframe's (its kernels' first compile takes minutes; they are
    # tested in tests/test_airframe.py)
    sections = ",".join(s.name for s in benchmark.SECTIONS if s.name != "airframe")
    assert benchmark.main(["--quick", "--out", str(tmp_path), "--no-progress",
                           "--sections", sections]) == 0
    s = json.loads((tmp_path / "benchmark" / "summary.json").read_text())
    for key in ("plant_realtime_factor", "plant_relative_error", "batch_plant_seconds_per_second",
                "closed_loop_realtime_factor", "solve_ivp_realtime_factor"):
        assert key in s
    assert s["plant_relative_error"] <= 1e-4  # accuracy is a requirement, speed is measured
    assert (tmp_path / "benchmark" / "benchmark_table.txt").exists()

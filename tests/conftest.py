"""Shared test fixtures."""

import os

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def rng():
    """A seeded generator; every random test uses it."""
    return np.random.default_rng(12345)


#: test files that compile the same large numba kernel on first use: under pytest-xdist
#: (``-n``, the default in pyproject.toml) each group runs in one worker, so that the
#: kernel is compiled once, not once per worker (a cold compile takes minutes; the other
#: workers find it in the cache or never need it)
XDIST_GROUPS = {
    "lanes": ("test_eha_lanes.py", "test_benchmark_quick.py", "test_block_loop.py",
              "test_lane_block.py"),
    "airframe": ("test_airframe.py", "test_mimo_control.py", "test_airframe_experiments.py",
                 "test_airframe_control_experiments.py"),
    "piezo": ("test_piezo_pump.py", "test_piezo_experiments.py"),
}
_GROUP_OF = {f: g for g, files in XDIST_GROUPS.items() for f in files}
#: tests of a grouped file that compile nothing of their group's and run better beside it
XDIST_UNGROUPED = {"test_benchmark_quick_controller_timings"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        group = _GROUP_OF.get(item.path.name)
        if group is not None and item.originalname not in XDIST_UNGROUPED:
            item.add_marker(pytest.mark.xdist_group(group))

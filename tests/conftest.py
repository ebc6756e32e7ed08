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
                 "test_airframe_control_experiments.py", "test_airframe_block_loop.py",
                 "test_airframe_modal.py"),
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


def pytest_sessionstart(session):
    """Before the xdist workers start: compile the package's kernels once, the groups
    side by side (:mod:`acsr.precompile`), so that the workers load them from the cache
    instead of each compiling the same kernels at the same time (a cold run is mostly
    numba compiling). Only in the controlling process of a whole-suite run on several
    workers (a run of chosen files compiles what it uses, as before), when the sources
    changed since the last one; ``ACSR_PRECOMPILE=0`` skips it, ``=1`` forces it."""
    config = session.config
    if hasattr(config, "workerinput"):
        return
    force = os.environ.get("ACSR_PRECOMPILE")
    if force == "0":
        return
    whole = not config.option.file_or_dir
    workers = getattr(config.option, "numprocesses", None) or 0
    workers = (os.cpu_count() or 1) if workers == "auto" else workers
    if force != "1" and not (whole and isinstance(workers, int) and workers > 1):
        return
    import time

    from acsr.precompile import precompile_if_stale

    t0 = time.perf_counter()
    try:
        times = precompile_if_stale()
    except RuntimeError as exc:  # a workload failed: the tests that use it will say how
        print(f"\nacsr.precompile failed, the workers compile on first use: {exc}",
              flush=True)
        return
    if times is not None:
        spent = ", ".join(f"{g} {t:.0f} s" for g, t in times.items())
        print(f"\nacsr.precompile: {time.perf_counter() - t0:.0f} s ({spent})", flush=True)

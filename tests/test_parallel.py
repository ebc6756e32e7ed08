"""acsr.parallel.parallel_map: named jobs, order, processes, refusal of positional jobs."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from dataclasses import dataclass

import pytest

from acsr.parallel import LEAN_LOCAL_CLUSTER, local_cluster, parallel_map


def square_plus(x: float, offset: float = 0.0) -> float:
    return x * x + offset


@dataclass(frozen=True)
class Job:
    x: float


def from_job(job: Job) -> float:
    return 2.0 * job.x


def slow_pid(delay: float) -> int:
    time.sleep(delay)
    return os.getpid()


def test_mapping_jobs_are_keyword_calls_in_order():
    jobs = [{"x": float(i), "offset": 0.5} for i in range(5)]
    assert parallel_map(square_plus, jobs, n_jobs=1, progress=False) == [
        i * i + 0.5 for i in range(5)]
    assert parallel_map(from_job, [Job(1.0), Job(3.0)], n_jobs=1, progress=False) == [2.0, 6.0]


def test_processes_give_the_serial_results_in_job_order():
    jobs = [{"x": float(i)} for i in range(6)]
    assert parallel_map(square_plus, jobs, n_jobs=2, progress=False) == [
        float(i * i) for i in range(6)]
    pids = parallel_map(slow_pid, [{"delay": 0.05}] * 4, n_jobs=2, progress=False)
    assert os.getpid() not in pids  # really in worker processes


@pytest.mark.parametrize("bad", [[(1.0,)], [[1.0]], [object()]])
def test_positional_or_unnamed_jobs_are_refused(bad):
    with pytest.raises(ValueError, match="job 0"):
        parallel_map(square_plus, bad, n_jobs=1, progress=False)


@pytest.mark.parametrize("n_jobs", [0, -1, 1.5, True, "2"])
def test_bad_n_jobs(n_jobs):
    with pytest.raises(ValueError, match="n_jobs"):
        parallel_map(square_plus, [{"x": 1.0}], n_jobs=n_jobs, progress=False)


@pytest.mark.parametrize("n", [0, -2, 1.5, True, "2"])
def test_bad_local_cluster_size(n):
    with pytest.raises(ValueError, match="n_workers"):
        local_cluster(n)


def _dask_settings() -> dict:
    import dask

    return {k: dask.config.get(k) for k in LEAN_LOCAL_CLUSTER}


@pytest.mark.slow
def test_local_cluster_workers_run_with_the_lean_settings():
    """The settings reach the worker processes (the nanny hands its configuration to the
    worker it spawns) and stay after the factory returns; this process keeps its own."""
    from distributed import Client

    before = _dask_settings()
    lc = local_cluster(1)
    try:
        with Client(lc) as client:
            got = client.run(_dask_settings)
    finally:
        lc.close()
    assert list(got.values()) == [LEAN_LOCAL_CLUSTER]
    assert _dask_settings() == before != LEAN_LOCAL_CLUSTER


@pytest.mark.slow
def test_workers_of_a_killed_parent_exit():
    """SIGKILL leaves the parent no chance to shut its workers down: they notice they
    are orphaned and exit (a real process tree, killed)."""
    import signal

    from tests._proc import gone, loky_workers, wait_for

    code = textwrap.dedent("""
        import time
        from acsr.parallel import LEAN_LOCAL_CLUSTER, local_cluster, parallel_map
        def nap(s):
            time.sleep(s)
            return s
        if __name__ == "__main__":
            parallel_map(nap, [{"s": 60.0}] * 2, n_jobs=2, progress=False)
    """)
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=os.getcwd())
    try:
        assert wait_for(lambda: len(loky_workers(proc.pid)) == 2, 120), "no workers"
        workers = loky_workers(proc.pid)
        time.sleep(2.0)  # let them pick up their (60 s) tasks
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        assert wait_for(lambda: gone(workers), 20), "orphaned workers still running"
    finally:
        if proc.poll() is None:
            proc.kill()

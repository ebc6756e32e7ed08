"""One parallel map for every study: named jobs, worker processes, progress over finished jobs.

``parallel_map(fn, jobs)`` calls ``fn(**job)`` for each job that is a mapping of keyword
arguments (``fn(job)`` for any other job, e.g. a frozen dataclass) and returns the
results in the order of ``jobs``. Jobs are named (mappings or dataclasses), never
positional tuples, so that adding a field to a job does not shift the others.

Execution: ``n_jobs == 1`` (or a single job) runs in this process, in order, with no
pickling; otherwise joblib's process backend (loky) runs up to ``n_jobs`` workers and the
tqdm bar advances as jobs *finish* (not as they are submitted). ``backend="dask"`` runs
the same jobs on a dask.distributed cluster (``client=``), with the same contract.
``on_result(index, value)`` is called here as each job finishes (persist it at once).
:func:`local_cluster` starts the ``distributed.LocalCluster`` of ``--cluster local``.
Every job is seeded by its
own arguments, so the results do not depend on ``n_jobs`` or on the completion order.

Interrupts: a ``KeyboardInterrupt`` (Ctrl-C) or ``SIGTERM`` during the map shuts the
worker processes down (loky's reusable executor would otherwise keep them alive, idle,
after the run) and re-raises ``KeyboardInterrupt`` in the caller; nothing is returned. A
parent killed outright (SIGKILL) cannot do that, so every loky worker also watches its
parent and exits within about half a second of being orphaned.

Functions defined in a module run as ``python -m pkg.mod`` live in ``__main__``; they are
resolved to the importable ``pkg.mod`` copy before they are sent to a worker, so a study's
``evaluate`` works the same from the command line and from an import.
"""

from __future__ import annotations

import contextlib
import dataclasses
import importlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any

__all__ = ["default_n_jobs", "local_cluster", "parallel_map", "shutdown_workers"]


def default_n_jobs() -> int:
    """Worker count when ``n_jobs`` is None: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


#: dask settings of a LocalCluster that acsr starts (:func:`local_cluster`): its periodic
#: background work made rare or off. On a small machine the scheduler and the client
#: share the workers' cores, and with the defaults an idle two-worker cluster keeps about
#: a tenth of a core busy (docs/performance.md, 2026-12-18, "the LocalCluster's
#: background work"). None of them changes what the workers compute.
LEAN_LOCAL_CLUSTER: dict[str, Any] = {
    # the workers' statistical profiler (a stack sample every 10 ms) feeds the
    # dashboard, which an acsr cluster does not serve
    "distributed.worker.profile.enabled": False,
    # the event-loop responsiveness check (every 20 ms); it warns of a loop blocked for
    # 3 s, which a 1 s period still sees
    "distributed.admin.tick.interval": "1s",
    # the dashboard's CPU / memory / network history (every 500 ms)
    "distributed.admin.system-monitor.interval": "10s",
    # the nanny's check of its worker's memory against the limit (every 100 ms); a
    # sweep run's memory grows over seconds, not within one
    "distributed.worker.memory.monitor-interval": "1s",
}


def local_cluster(n_workers: int | None = None) -> Any:
    """A ``distributed.LocalCluster`` for a sweep: ``n_workers`` processes (None: the CPUs
    available, :func:`default_n_jobs`), one thread each (the runs are CPU-bound Python
    and compiled code: threads would share one GIL), no dashboard, and the background
    settings :data:`LEAN_LOCAL_CLUSTER` (read when the scheduler, nannies and workers
    start, so they last for the cluster's life). The caller closes it.

    Raises
    ------
    ValueError
        ``n_workers`` not a positive integer, before anything starts.
    """
    import dask
    from distributed import LocalCluster

    if n_workers is None:
        n_workers = default_n_jobs()
    if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1:
        raise ValueError(f"local_cluster: n_workers = {n_workers!r} - a positive integer "
                         "(processes) or None")
    with dask.config.set(LEAN_LOCAL_CLUSTER):
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            dashboard_address=None)


def _call(fn: Callable[..., Any], job: Any) -> Any:
    return fn(**job) if isinstance(job, Mapping) else fn(job)


_WATCHING: list[int] = []  # the parent pid a worker watches (set once per worker)


def _exit_when_orphaned(parent: int, period_s: float = 0.5) -> None:
    """In a worker: end this process when its parent is gone (a run killed with SIGKILL
    cannot shut its workers down; loky's would otherwise finish their task and idle)."""
    while True:
        if os.getppid() != parent:
            os._exit(1)
        time.sleep(period_s)


def _watch_parent(parent: int) -> None:
    """Start the orphan watch in a worker whose parent is ``parent`` (the mapping
    process's pid, passed from there: a worker that starts after its parent died must not
    take its new parent for the real one)."""
    if not _WATCHING:
        _WATCHING.append(parent)
        threading.Thread(target=_exit_when_orphaned, args=(parent,), daemon=True,
                         name="acsr-orphan-watch").start()


def _indexed_call(fn: Callable[..., Any], index: int, job: Any, parent: int | None = None
                  ) -> tuple[int, Any]:
    if parent is not None:
        _watch_parent(parent)
    return index, _call(fn, job)


def _importable(fn: Callable[..., Any]) -> Callable[..., Any]:
    """``fn`` from its importable module when it was defined in ``__main__`` (a module
    run with ``python -m``), so that worker processes can unpickle it by reference."""
    if getattr(fn, "__module__", None) != "__main__":
        return fn
    spec = getattr(sys.modules["__main__"], "__spec__", None)
    name = getattr(fn, "__qualname__", "")
    if spec is None or not spec.name or "<" in name or "." in name:
        return fn  # a script or a nested function: cloudpickle sends it by value
    return getattr(importlib.import_module(spec.name), name, fn)


def shutdown_workers() -> None:
    """Terminate joblib's (loky's) reusable worker processes, if any are running."""
    try:
        from joblib.externals.loky import get_reusable_executor
    except ImportError:  # pragma: no cover - joblib is a dependency
        return
    with contextlib.suppress(Exception):
        get_reusable_executor().shutdown(wait=True, kill_workers=True)


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises KeyboardInterrupt (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _check_job(job: Any, i: int) -> None:
    if isinstance(job, (tuple, list)):
        raise ValueError(f"parallel_map: job {i} is a {type(job).__name__}; jobs are "
                         "mappings of keyword arguments or dataclasses, not positional "
                         "tuples")
    if not (isinstance(job, Mapping) or dataclasses.is_dataclass(job) or job is None
            or isinstance(job, (str, int, float))):
        raise ValueError(f"parallel_map: job {i} is a {type(job).__name__}; expected a "
                         "mapping or a dataclass")


def parallel_map(fn: Callable[..., Any], jobs: Iterable[Any], n_jobs: int | None = None,
                 progress: bool = True, desc: str | None = None, *,
                 on_result: Callable[[int, Any], None] | None = None,
                 backend: str = "loky", client: Any = None) -> list[Any]:
    """``[fn(**job) for job in jobs]`` on worker processes, with a progress bar.

    Parameters
    ----------
    fn : callable
        A module-level function (picklable by reference). Called as ``fn(**job)`` for a
        mapping job, ``fn(job)`` otherwise.
    jobs : iterable
        Mappings of keyword arguments or (frozen) dataclasses; tuples and lists are
        refused (``ValueError``), so that no job is positional.
    n_jobs : int | None
        Worker processes; None = the CPUs available (:func:`default_n_jobs`); 1 = run in
        this process, in order.
    progress : bool
        Show a tqdm bar over finished jobs.
    desc : str | None
        The bar's label (default ``fn``'s name).
    on_result : callable or None
        ``on_result(index, value)`` in this process as each job finishes (completion
        order), e.g. to persist it at once so that an interrupted map loses only the jobs
        in flight.
    backend : {"loky", "dask"}
        ``"loky"``: local processes (joblib). ``"dask"``: the workers of ``client`` (a
        ``distributed.Client``; jobs submitted at once, results gathered as they
        finish); ``n_jobs`` is then ignored.
    client : distributed.Client or None
        The cluster for ``backend="dask"``.

    Returns
    -------
    list
        ``fn``'s results in the order of ``jobs``.

    Raises
    ------
    ValueError
        A bad ``n_jobs`` or job, before any job runs.
    KeyboardInterrupt
        Ctrl-C or SIGTERM during the map; the workers are shut down first.
    """
    jobs = list(jobs)
    for i, job in enumerate(jobs):
        _check_job(job, i)
    if n_jobs is None:
        n_jobs = default_n_jobs()
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs < 1:
        raise ValueError(f"parallel_map: n_jobs = {n_jobs!r} - a positive integer "
                         "(processes) or None")
    if backend not in ("loky", "dask"):
        raise ValueError(f"parallel_map: backend = {backend!r} - 'loky' or 'dask'")
    if backend == "dask" and client is None:
        raise ValueError("parallel_map: backend = 'dask' needs client= (distributed.Client)")
    from tqdm.auto import tqdm

    label = desc or getattr(fn, "__name__", "jobs")
    bar = tqdm(total=len(jobs), desc=label, disable=not progress)
    try:
        if backend == "dask":
            return _dask_map(fn, jobs, client, bar, on_result)
        if n_jobs == 1 or len(jobs) <= 1:
            out = []
            for i, job in enumerate(jobs):
                out.append(_call(fn, job))
                if on_result is not None:
                    on_result(i, out[-1])
                bar.update(1)
            return out
        from joblib import Parallel, delayed

        target = _importable(fn)
        results: list[Any] = [None] * len(jobs)
        with _sigterm_as_interrupt():
            try:
                me = os.getpid()
                par = Parallel(n_jobs=min(n_jobs, len(jobs)), return_as="generator_unordered",
                               initializer=_watch_parent, initargs=(me,))
                for i, value in par(delayed(_indexed_call)(target, i, job, me)
                                    for i, job in enumerate(jobs)):
                    results[i] = value
                    if on_result is not None:
                        on_result(i, value)
                    bar.update(1)
            except KeyboardInterrupt:
                shutdown_workers()
                raise
        return results
    finally:
        bar.close()


def _dask_map(fn: Callable[..., Any], jobs: list[Any], client: Any, bar: Any,
              on_result: Callable[[int, Any], None] | None) -> list[Any]:
    """The dask.distributed branch of :func:`parallel_map`: every job submitted to
    ``client`` (``pure=False``: a job is never merged with an equal-looking one), results
    taken as they complete; an interrupt cancels what has not finished."""
    from distributed import as_completed

    target = _importable(fn)
    futures = [client.submit(_indexed_call, target, i, job, pure=False)
               for i, job in enumerate(jobs)]
    results: list[Any] = [None] * len(jobs)
    with _sigterm_as_interrupt():
        try:
            for fut in as_completed(futures):
                i, value = fut.result()
                results[i] = value
                if on_result is not None:
                    on_result(i, value)
                bar.update(1)
        except KeyboardInterrupt:
            client.cancel(futures)
            raise
    return results

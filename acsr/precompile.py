"""Compile the package's numba kernels into the on-disk cache before they are needed.

A kernel's first call compiles it (tens of seconds to minutes each: the lane kernel, the
scalar EHA kernel, the four-strut airframe), and every process that finds no cache entry
compiles it again. That is what a cold run pays: a fresh install, a cluster node's first
sweep task, the test suite on a new machine (where the two xdist workers would otherwise
compile the same kernels at the same time). :func:`precompile` runs small real workloads
that reach the kernels' specialisations the package uses, each group in its own process,
``jobs`` at a time, longest first, so that the compiles run side by side and each once;
afterwards every process loads them from the cache (:mod:`acsr.nbcache`).

Command line::

    acsr precompile                      # every group, one process per core
    acsr precompile --groups lanes,eha --jobs 1   # or python -m acsr.precompile ...

Groups (:data:`GROUPS`, longest compile first):

* ``fxlms_lanes``: FxLMS's closed loops side by side on the lane kernel
  (``acsr._fxlms_lanes``: ``acsr.study.evaluate_many`` / ``acsr.sweep.run_batch`` of FxLMS
  runs sharing a drive);
* ``lanes``: the lane (SIMD) batch kernel, its parallel and serial entries
  (``simulate_batch(..., backend="lanes" | "lanes_serial")``, closed-loop
  ``plants.LaneBlocks``);
* ``eha``: the scalar EHA kernel (``run_open_loop``, ``advance``, the block-stepped loop
  with HHC, FxLMS's compiled loop), its batch kernels (``backend="numba" | "serial"``) and DOP853;
* ``airframe``: the four-strut airframe's nonlinear and modal kernels, the block-stepped
  MIMO HHC on it and the counted replay (``plants.instrumentation.airframe_work_counts``);
* ``controllers``: the harmonic controllers' compiled updates (Kalman, block stepper,
  FxLMS) on the linear single-DOF plant;
* ``piezo``: the piezo pump of Chapter 3.

A workload that fails raises :class:`RuntimeError` naming the group and its error output;
the groups that finished keep their cache entries.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Sequence

__all__ = ["GROUPS", "main", "precompile", "precompile_if_stale", "sources_stamp"]


def _lanes() -> None:
    from acsr.scenarios import Scenario
    from plants import ResonantEHA, simulate_batch

    plants = [ResonantEHA.proof_of_concept()] * 2
    sc = Scenario(duration_s=0.01)
    simulate_batch(plants, sc, backend="lanes")
    simulate_batch(plants, sc, backend="lanes_serial")


def _fxlms_lanes() -> None:
    from acsr.loop import simulate_many
    from acsr.scenarios import Scenario
    from acsr.study import _LaneBatcher
    from controllers import FxLMS
    from plants import ResonantEHA

    # six FxLMS runs sharing a drive: their loops side by side on the lane kernel
    # (acsr._fxlms_lanes; torque mode, its one specialisation)
    sc = Scenario(duration_s=0.15)
    simulate_many([{"plant": ResonantEHA.proof_of_concept(), "controller": FxLMS(),
                    "scenario": sc} for _ in range(6)], _LaneBatcher())


def _eha() -> None:
    from acsr.loop import run_open_loop, simulate
    from acsr.scenarios import Scenario
    from controllers import HHC, FxLMS
    from plants import ResonantEHA, simulate_batch

    plant = ResonantEHA.proof_of_concept()
    sc = Scenario(duration_s=0.01)
    run_open_loop(plant, sc)
    simulate(plant, HHC(), Scenario(duration_s=0.15))
    simulate(plant, FxLMS(), Scenario(duration_s=0.15))  # its compiled loop on the EHA
    simulate_batch([plant] * 2, sc, backend="numba")
    simulate_batch([plant] * 2, sc, backend="serial")
    run_open_loop(plant.with_options(method="dop853"), sc)


def _airframe() -> None:
    from acsr.loop import run_open_loop, simulate
    from controllers import HHC
    from plants import GearboxAirframe, hub_load_scenario

    lin = GearboxAirframe.aw101_scale("linear")
    hub = lin.hub_loads_aw101((1, 2, 3))
    sc = hub_load_scenario(hub, (1, 2, 3), duration_s=0.01, offset_torque_nm=-1.0)
    run_open_loop(lin, sc)
    nl = lin.with_actuators("nonlinear")
    run_open_loop(nl, sc)
    simulate(nl, HHC(), hub_load_scenario(hub, (1, 2, 3), duration_s=0.15,
                                          offset_torque_nm=-1.0))
    # the counted replay of the same kernel (plants.instrumentation, a diagnostic)
    import numpy as np

    from plants.instrumentation import airframe_work_counts

    airframe_work_counts(nl, sc, np.full((20, 4), -1.0))


def _controllers() -> None:
    from acsr.loop import simulate
    from acsr.scenarios import Scenario
    from controllers import HHC, FxLMS, QPAllocator
    from plants import LinearPlant, ResonantEHA, SingleDOF

    sc = Scenario(duration_s=0.15)
    for plant in (LinearPlant(SingleDOF.table_6_1()), ResonantEHA.proof_of_concept()):
        for c in (HHC(), FxLMS(), QPAllocator()):
            simulate(plant, c, sc)


def _piezo() -> None:
    from plants import PiezoPump

    PiezoPump.table_3_1().simulate(n_cycles=2, samples_per_cycle=50)


#: name -> workload, longest compile first (the order :func:`precompile` starts them in)
GROUPS: dict[str, Callable[[], None]] = {
    "fxlms_lanes": _fxlms_lanes,
    "lanes": _lanes,
    "eha": _eha,
    "airframe": _airframe,
    "controllers": _controllers,
    "piezo": _piezo,
}


def _root() -> str:
    """The directory the package is imported from (the checkout for an editable
    install): the group processes import the same tree."""
    return os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _run_group(name: str) -> float:
    t0 = time.perf_counter()
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (_root(), env.get("PYTHONPATH")) if p)
    env.setdefault("MPLBACKEND", "Agg")
    proc = subprocess.run([sys.executable, "-m", "acsr.precompile", "--in-process", name],
                          cwd=_root(), env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"acsr.precompile: group {name!r} failed (exit {proc.returncode})"
                           f":\n{proc.stderr[-4000:]}")
    return time.perf_counter() - t0


def precompile(groups: Sequence[str] | None = None, jobs: int | None = None
               ) -> dict[str, float]:
    """Compile the kernels of ``groups`` (default: all of :data:`GROUPS`) into the cache,
    each group in a fresh process, ``jobs`` (default: the number of CPUs) at a time.
    Returns each group's wall time [s] (a warm cache: the processes' start and loading,
    a few seconds each)."""
    names = list(GROUPS) if groups is None else list(groups)
    bad = [g for g in names if g not in GROUPS]
    if bad:
        raise ValueError(f"precompile groups {bad} unknown; any of {list(GROUPS)}")
    if jobs is None:
        jobs = os.cpu_count() or 1
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs = {jobs!r} - a positive integer number of processes")
    order = [g for g in GROUPS if g in names]
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {g: pool.submit(_run_group, g) for g in order}
        return {g: f.result() for g, f in futures.items()}


def sources_stamp() -> str:
    """SHA-256 over the sources of ``acsr``, ``plants`` and ``controllers`` and the
    numba, numpy and Python versions: what the cached kernels were compiled from."""
    import numba
    import numpy

    h = hashlib.sha256(f"{sys.version}|{numba.__version__}|{numpy.__version__}".encode())
    root = _root()
    for pkg in ("acsr", "plants", "controllers"):
        for dirpath, dirnames, files in sorted(os.walk(os.path.join(root, pkg))):
            dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
            for f in sorted(files):
                if f.endswith(".py"):
                    path = os.path.join(dirpath, f)
                    h.update(os.path.relpath(path, root).encode())
                    with open(path, "rb") as fh:
                        h.update(hashlib.sha256(fh.read()).digest())
    return h.hexdigest()


def _stamp_file() -> str:
    """Where the stamp of the last complete precompile lives: beside the kernels'
    cache (``NUMBA_CACHE_DIR`` when set, else ``plants/__pycache__``), so that deleting
    the cache deletes it too."""
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(_root(), "plants", "__pycache__")
    return os.path.join(base, "acsr_precompile.stamp")


def precompile_if_stale(groups: Sequence[str] | None = None, jobs: int | None = None
                        ) -> dict[str, float] | None:
    """:func:`precompile` unless the last complete one (every group) was of the same
    sources (:func:`sources_stamp`); returns its times, or None when it was current.
    The stamp is written (atomically) only after every group finished."""
    path = _stamp_file()
    stamp = sources_stamp()
    try:
        with open(path, encoding="utf-8") as f:
            if f.read().strip() == stamp:
                return None
    except OSError:
        pass
    times = precompile(groups, jobs)
    if groups is None or set(groups) >= set(GROUPS):
        tmp = f"{path}.{os.getpid()}.tmp"
        try:
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(tmp, "w", encoding="utf-8") as f:
                f.write(stamp + "\n")
            os.replace(tmp, path)
        except OSError:  # a read-only install: the next call compiles-or-loads again
            pass
    return times


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="acsr precompile",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--groups", default=",".join(GROUPS),
                        help=f"comma-separated, any of {', '.join(GROUPS)} (default: all)")
    parser.add_argument("--jobs", type=int, default=None,
                        help="processes at a time (default: the number of CPUs)")
    parser.add_argument("--in-process", metavar="GROUP", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.in_process:
        GROUPS[args.in_process]()
        return 0
    names = [g.strip() for g in args.groups.split(",") if g.strip()]
    try:
        times = precompile(names, args.jobs)
    except (ValueError, RuntimeError) as exc:
        print(exc, file=sys.stderr)
        return 2
    for g, t in times.items():
        print(f"{g:12s} {t:7.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

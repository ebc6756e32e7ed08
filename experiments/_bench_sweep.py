"""Benchmark section: closed-loop sweep throughput (acsr.sweep), local and LocalCluster.

A Monte Carlo sweep of HHC on the proof-of-concept ResonantEHA over the bulk modulus
(500-900 MPa) at 20 Hz, 2 s per run: ``RUNS`` runs (large enough that the workers'
start-up is not what is measured), on two workers: local processes (joblib) and a
``distributed.LocalCluster`` (two processes, one thread each). Runs sharing a drive go to
the workers as batched tasks (``acsr.sweep.run_batch``: their closed loops advanced
together on the lane kernel, bit for bit the per-run results).

Start-up is timed apart: a warm-up sweep on the same workers first (their process start,
imports and first-use loading of the compiled kernels; joblib keeps its workers for the
next map, the benchmark's LocalCluster serves both sweeps), reported as
``*_startup_s``; the LocalCluster's own start as ``local_cluster_setup_s``. Throughput =
simulated closed-loop plant-seconds (each run also simulates its passive reference, not
counted) per wall-second of the measured map. Beside the wall figures,
``cpu_plant_s_per_s_2_cores`` is the same plant time over the runs' summed CPU time
(twice the per-core figure: what two idle cores would give, whatever else shares the
machine), and ``open_loop_plant_s_per_s``: ``plants.simulate_batch`` of the same number
of plants, 2 s, on both cores (the open-loop ceiling of the same plant work).

QP and FxLMS: ``CONTROLLER_RUNS`` runs each of 2 s, local workers, wall and CPU figures
likewise, each after a short warm-up sweep of the same controller on the same workers
(its first use there: imports, compiled-kernel loads; ``*_startup_s``). FxLMS adapts every
sample and runs its compiled loop (``controllers.fxlms_block``); QP solves its conic
problem per update (``controllers._qp_conic``). ``--quick`` times two short HHC runs in
this process only (no workers, no cluster).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

TARGET = 100.0  # plant-seconds per wall-second on 2 cores (issue 14)
RUNS = 96  # HHC runs of the measured sweep
#: QP and FxLMS runs of their measured sweeps: HHC's 96 (six tasks of 16, three per
#: worker, each a full lane block of closed loops and of passive references, as HHC's
#: tasks are). Smaller rows measured start-up and packing as much as throughput: QP with
#: 16 runs was two tasks of 8 (half the lanes) and a 0.4-0.5 s map, 63-73 against 79-88
#: plant-s/s wall with 96 (rev5, 2026-12-18); FxLMS with 8 ran each run as its own task
#: (fewer than acsr.sweep._BATCH_MIN_RUNS share the drive), its passive reference on the
#: scalar kernel, in a ~0.3 s map (fx5)
CONTROLLER_RUNS = {"qp": 96, "fxlms": 96}
DURATION_S = 2.0


def _spec(samples: int, duration_s: float, name: str, controller: str = "hhc"
          ) -> dict[str, Any]:
    return {"sweep": {"name": name, "seed": 7, "samples": samples},
            "parameters": {"bulk_modulus": {"distribution": "uniform", "low": "500 MPa",
                                            "high": "900 MPa"}},
            "scenario": {"frequency_hz": 20.0, "duration_s": duration_s},
            "controllers": {"names": [controller]}}


def _figures(res: Any, prefix: str) -> dict[str, float]:
    """Wall and CPU throughput of a finished sweep [plant-s/s]."""
    ex = res.summary["execution"]
    per_core = float(ex["cpu_plant_s_per_s_per_core"])
    return {f"{prefix}_plant_s_per_s": float(res.throughput),
            f"{prefix}_wall_s": float(res.wall_time_s),
            f"{prefix}_cpu_plant_s_per_s_2_cores": 2 * per_core}


def _open_loop(n: int, duration_s: float) -> tuple[float, float]:
    """``simulate_batch`` of ``n`` parameter-varied plants, both cores: wall and CPU-time
    throughput (both numba threads' CPU counted) [plant-s/s]."""
    from dataclasses import replace

    import numpy as np

    from acsr.scenarios import Scenario
    from experiments._common import best_time
    from plants import ResonantEHA, simulate_batch

    base = ResonantEHA.proof_of_concept()
    p = base.params
    rng = np.random.default_rng(7)
    plants = [base.with_options(params=replace(p, hydraulics=replace(p.hydraulics,
                                                                     bulk_modulus=float(b))))
              for b in rng.uniform(500e6, 900e6, n)]
    sc = Scenario(frequency_hz=20.0, duration_s=duration_s)
    simulate_batch(plants[:2], Scenario(duration_s=0.01), backend="lanes")
    c0 = time.process_time()
    wall = best_time(lambda: simulate_batch(plants, sc, backend="lanes"), 2)
    cpu = (time.process_time() - c0) / 2
    return n * duration_s / wall, 2 * n * duration_s / cpu


def sweep_throughput(quick: bool, n_jobs: int = 2) -> dict[str, Any]:
    """Throughput of the same sweep locally and on a LocalCluster [plant-s/s]."""
    import os

    from acsr import sweep

    out: dict[str, Any] = {"workers": n_jobs, "target_plant_s_per_s": TARGET,
                           "load_average_1min": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        sweep.run(_spec(1, 0.6, "warmup"), root / "w", n_jobs=1, progress=False,
                  figures=False)
        if quick:
            # --quick (run by the tests): the path only, in this process; the LocalCluster
            # figure needs worker processes and a cluster start of several seconds
            loc = sweep.run(_spec(2, 0.6, "local"), root / "l", n_jobs=1, progress=False,
                            figures=False)
            out.update({"workers": 1, "runs": 2, "run_duration_s": 0.6,
                        "local_cluster_plant_s_per_s": None})
            out.update(_figures(loc, "local"))
            return out
        out.update({"runs": RUNS, "run_duration_s": DURATION_S})
        # local processes: a warm-up sweep on the same (reused) joblib workers, then the
        # measured one
        ts = time.perf_counter()
        sweep.run(_spec(2 * n_jobs * sweep._BATCH_MIN_TASK, 0.6, "startup"), root / "s",
                  n_jobs=n_jobs, progress=False, figures=False)
        out["local_startup_s"] = time.perf_counter() - ts
        loc = sweep.run(_spec(RUNS, DURATION_S, "local"), root / "l", n_jobs=n_jobs,
                        progress=False, figures=False)
        out.update(_figures(loc, "local"))
        # the same sweep with one task per run (each closed loop on its own scalar kernel,
        # each passive reference computed by its run: the loop before batching)
        one = sweep.run(_spec(RUNS, DURATION_S, "local"), root / "u", n_jobs=n_jobs,
                        progress=False, figures=False, batch=False)
        out.update(_figures(one, "local_per_run_tasks"))
        out["per_run_tasks_equal_results"] = bool(
            (loc.dataset["fundamental_attenuation_db"]
             == one.dataset["fundamental_attenuation_db"]).all())
        for name, n in CONTROLLER_RUNS.items():
            # the controller's first use on each worker apart (imports -- cvxpy, clarabel
            # --, loading its compiled kernels), as for HHC above
            ts = time.perf_counter()
            # (the measured sweep's task shape: batched tasks when its runs are batched,
            # so that their kernels -- the lane kernel of the passive references -- are
            # loaded here)
            warm = 2 * n_jobs * sweep._BATCH_MIN_TASK if n >= sweep._BATCH_MIN_RUNS \
                else 2 * n_jobs
            sweep.run(_spec(warm, 0.6, f"{name}_startup", name),
                      root / f"{name}_startup", n_jobs=n_jobs, progress=False, figures=False)
            out[f"{name}_startup_s"] = time.perf_counter() - ts
            r = sweep.run(_spec(n, DURATION_S, name, name), root / name, n_jobs=n_jobs,
                          progress=False, figures=False)
            out.update(_figures(r, name))
        # LocalCluster: its start, a warm-up sweep on its workers, the measured sweep
        from distributed import Client

        from acsr.parallel import local_cluster

        ts = time.perf_counter()
        lc = local_cluster(n_jobs)  # the cluster `acsr sweep --cluster local` starts
        client = Client(lc)
        out["local_cluster_setup_s"] = time.perf_counter() - ts
        try:
            ts = time.perf_counter()
            sweep.run(_spec(2 * n_jobs * sweep._BATCH_MIN_TASK, 0.6, "startup"),
                      root / "cs", scheduler=lc.scheduler_address, progress=False,
                      figures=False)
            out["local_cluster_startup_s"] = time.perf_counter() - ts
            lcr = sweep.run(_spec(RUNS, DURATION_S, "local"), root / "c",
                            scheduler=lc.scheduler_address, progress=False, figures=False)
        finally:
            client.close()
            lc.close()
        out.update(_figures(lcr, "local_cluster"))
        out["equal_results"] = bool(
            (loc.dataset["fundamental_attenuation_db"]
             == lcr.dataset["fundamental_attenuation_db"]).all())
    out["open_loop_plant_s_per_s"], out["open_loop_cpu_plant_s_per_s_2_cores"] = \
        _open_loop(RUNS, DURATION_S)
    # the closed-loop sweep's CPU-time throughput over the open-loop batch's, measured
    # on the same machine state: a ratio that the machine's load moves less than either
    out["closed_over_open_loop_cpu"] = (out["local_cpu_plant_s_per_s_2_cores"]
                                        / out["open_loop_cpu_plant_s_per_s_2_cores"])
    return out


def sweep_section(b: Any) -> None:
    """``experiments.benchmark`` section ``sweep_throughput``."""
    r = sweep_throughput(b.quick)
    b.summary["sweep_throughput"] = r
    runs = f"{r['runs']} runs x {r['run_duration_s']:g} s, {r['workers']} workers"
    for key, label in (("local_plant_s_per_s", "HHC, local processes, wall"),
                       ("local_cpu_plant_s_per_s_2_cores", "HHC, local, from CPU time"),
                       ("local_cluster_plant_s_per_s", "HHC, dask LocalCluster, wall"),
                       ("local_cluster_cpu_plant_s_per_s_2_cores",
                        "HHC, LocalCluster, from CPU time")):
        v = r.get(key)
        if v is None:
            continue
        b.row(f"closed-loop sweep throughput, {label} ({runs})", f"{v:.1f} plant-s/s",
              f">= {TARGET:.0f}", "met" if v >= TARGET else "missed")
    for name in CONTROLLER_RUNS:
        if f"{name}_plant_s_per_s" in r:
            b.row(f"closed-loop sweep throughput, {name.upper()} ({CONTROLLER_RUNS[name]} "
                  f"runs), wall / from CPU time",
                  f"{r[f'{name}_plant_s_per_s']:.1f} / "
                  f"{r[f'{name}_cpu_plant_s_per_s_2_cores']:.1f} plant-s/s",
                  f">= {TARGET:.0f}", "met" if r[f"{name}_plant_s_per_s"] >= TARGET
                  else "missed")
    for key, label in (("local_startup_s", "worker start-up (local processes)"),
                       ("qp_startup_s", "QP warm-up (local processes)"),
                       ("fxlms_startup_s", "FxLMS warm-up (local processes)"),
                       ("local_cluster_setup_s", "LocalCluster start"),
                       ("local_cluster_startup_s", "worker start-up (LocalCluster)")):
        if key in r:
            b.row(f"sweep {label}, not in the throughput", f"{r[key]:.1f} s")
    if "local_per_run_tasks_plant_s_per_s" in r:
        b.row("the same HHC sweep, one task per run (no batching), wall / from CPU time",
              f"{r['local_per_run_tasks_plant_s_per_s']:.1f} / "
              f"{r['local_per_run_tasks_cpu_plant_s_per_s_2_cores']:.1f} plant-s/s")
    if "open_loop_plant_s_per_s" in r:
        b.row(f"open-loop simulate_batch of the same {r['runs']} plants (lanes, 2 cores), "
              "wall / from CPU time",
              f"{r['open_loop_plant_s_per_s']:.0f} / "
              f"{r['open_loop_cpu_plant_s_per_s_2_cores']:.0f} plant-s/s")
        b.row("closed-loop sweep over open-loop batch, CPU time",
              f"{r['closed_over_open_loop_cpu']:.3f}")

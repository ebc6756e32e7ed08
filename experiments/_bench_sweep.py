"""Benchmark section: closed-loop sweep throughput (acsr.sweep), local and LocalCluster.

A Monte Carlo sweep of HHC on the proof-of-concept ResonantEHA over the bulk modulus
(500-900 MPa) at 20 Hz, run twice on two workers: local processes (joblib) and a
``distributed.LocalCluster`` (two processes, one thread each). Throughput = simulated
plant-seconds (closed loop; each run also simulates its passive reference, not counted)
per wall-second of the map; the workers' start-up and first-use loading of the compiled
kernels are in it, the LocalCluster's own start is reported apart. A warm-up sweep first
compiles / loads the kernels in this process. ``--quick`` times two short runs in this
process only (no workers, no cluster).

Beside the wall figures, ``cpu_plant_s_per_s_per_core`` is the same plant time over the
runs' summed CPU time (``acsr.sweep.run_one``'s ``cpu_time_s``), and
``cpu_plant_s_per_s_2_cores`` twice that: what two idle cores would give, whatever else
shares the machine while it is measured (worker start-up and the map's own overhead not
included). The closed loop is the block-stepped one for HHC (``acsr.simulate``,
``block_stepping``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

TARGET = 100.0  # plant-seconds per wall-second on 2 cores (issue 14)


def _spec(samples: int, duration_s: float, name: str) -> dict[str, Any]:
    return {"sweep": {"name": name, "seed": 7, "samples": samples},
            "parameters": {"bulk_modulus": {"distribution": "uniform", "low": "500 MPa",
                                            "high": "900 MPa"}},
            "scenario": {"frequency_hz": 20.0, "duration_s": duration_s},
            "controllers": {"names": ["hhc"]}}


def _cpu(res: Any) -> dict[str, float]:
    """CPU-time throughput of a sweep's computed runs [plant-s per CPU-s]: all runs
    (the workers' first-use loading of the kernels in their first run included), and the
    median run's (the steady state of a long sweep)."""
    import json

    import numpy as np

    per_core = float(res.summary["execution"]["cpu_plant_s_per_s_per_core"])
    runs = [json.loads(p.read_text()) for p in sorted((res.directory / "runs").glob("*.json"))]
    rate = [r["plant_seconds"] / r["cpu_time_s"] for r in runs if r.get("cpu_time_s")]
    med = float(np.median(rate)) if rate else float("nan")
    return {"cpu_plant_s_per_s_per_core": per_core, "cpu_plant_s_per_s_2_cores": 2 * per_core,
            "cpu_median_run_plant_s_per_s_per_core": med,
            "cpu_median_run_plant_s_per_s_2_cores": 2 * med}


def sweep_throughput(quick: bool, n_jobs: int = 2) -> dict[str, Any]:
    """Throughput of the same sweep locally and on a LocalCluster [plant-s/s]."""
    from acsr import sweep

    samples, dur = (2, 0.6) if quick else (16, 2.0)
    out: dict[str, Any] = {"runs": samples, "run_duration_s": dur, "workers": n_jobs,
                           "target_plant_s_per_s": TARGET}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        sweep.run(_spec(1, 0.6, "warmup"), root / "w", n_jobs=1, progress=False,
                  figures=False)
        if quick:
            # --quick (run by the tests): the path only, in this process; the LocalCluster
            # figure needs worker processes and a cluster start of several seconds
            loc = sweep.run(_spec(samples, dur, "local"), root / "l", n_jobs=1,
                            progress=False, figures=False)
            out.update({"workers": 1, "local_plant_s_per_s": loc.throughput,
                        "local_wall_s": loc.wall_time_s,
                        "local_cluster_plant_s_per_s": None})
            out.update(_cpu(loc))
            return out
        loc = sweep.run(_spec(samples, dur, "local"), root / "l", n_jobs=n_jobs,
                        progress=False, figures=False)
        out.update(_cpu(loc))
        lc = sweep.run(_spec(samples, dur, "local"), root / "c", n_jobs=n_jobs,
                       cluster="local", progress=False, figures=False)
    out["local_plant_s_per_s"] = loc.throughput
    out["local_wall_s"] = loc.wall_time_s
    out["local_cluster_plant_s_per_s"] = lc.throughput
    out["local_cluster_wall_s"] = lc.wall_time_s
    out["local_cluster_setup_s"] = lc.summary["execution"]["cluster_setup_s"]
    out["equal_results"] = bool(
        (loc.dataset["fundamental_attenuation_db"] == lc.dataset["fundamental_attenuation_db"]
         ).all())
    return out


def sweep_section(b: Any) -> None:
    """``experiments.benchmark`` section ``sweep_throughput``."""
    r = sweep_throughput(b.quick)
    b.summary["sweep_throughput"] = r
    for key, label in (("local_plant_s_per_s", "local processes"),
                       ("local_cluster_plant_s_per_s", "dask LocalCluster"),
                       ("cpu_plant_s_per_s_2_cores", "from the runs' CPU time, 2 idle cores"),
                       ("cpu_median_run_plant_s_per_s_2_cores",
                        "from the median run's CPU time, 2 idle cores")):
        v = r[key]
        if v is None:
            continue
        b.row(f"closed-loop sweep throughput, {label} ({r['workers']} workers)",
              f"{v:.1f} plant-s/s", f">= {TARGET:.0f}", "met" if v >= TARGET else "missed")

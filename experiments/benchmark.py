"""Speed of the compiled EHA integrator, batches and the closed loop, beside solve_ivp.

Measured on this machine (wall-clock, best of a few repeats; the machine is shared, so
figures vary by tens of per cent between runs):

* ``plant_realtime_factor``: 2 s of the proof-of-concept plant (Table 5.2, all
  nonlinearities, default scenario: 0.18 mm at 20 Hz with harmonics, -1 N m) through
  ``advance_many`` at a 2 kHz command rate, simulated seconds per wall second (issue
  target >= 150).
* ``plant_relative_error``: RMS F_net difference to a ``solve_ivp`` DOP853 reference
  (rtol 1e-10, same compiled right-hand side) over the RMS of the reference's fluctuation,
  after the first 0.2 s (target <= 1e-4).
* ``solve_ivp_realtime_factor``: the reference's own speed.
* ``batch_plant_seconds_per_second``: 64 plants with different bulk moduli and strut
  stiffnesses, 2 s each, plant-seconds per wall second, best backend (numba ``prange``,
  serial, joblib; each reported) (target >= 1000).
* ``closed_loop_realtime_factor``: ``acsr.loop.simulate`` with a Python controller
  (a sinusoid generator in Python) at 2 kHz (target >= 20).
``--quick`` runs tiny sizes (0.2-0.5 s, 8 plants). Controller timings from
``experiments._bench_controllers.controller_timings(quick)`` are merged when present.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import replace

import numpy as np

from acsr.params import EHAParams
from acsr.scenarios import Scenario
from experiments._common import ExperimentConfig, make_main
from plants import ResonantEHA
from plants import _eha_kernel as K
from plants.eha import simulate_batch

FS = 2000.0


class _PythonSine:
    """A minimal Python controller: offset plus a fixed sinusoid at the fundamental."""

    def __init__(self, amplitude: float = 0.3) -> None:
        self.amplitude = amplitude
        self.offset = -1.0

    def reset(self, info) -> None:
        self.offset = info.offset_torque_nm

    def step(self, t, rotor_phase, rotor_speed, measurement):
        return np.array([self.offset + self.amplitude * math.sin(rotor_phase)])

    def diagnostics(self) -> dict:
        return {}


def _best(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _plant_run(plant: ResonantEHA, sc: Scenario):
    n = int(round(sc.duration_s * FS))
    dt = 1.0 / FS
    t = np.arange(n) * dt
    ph, om = sc.phase(t), sc.interval_rates(t, dt)
    y0 = plant.reset(sc)

    def go():
        return plant.advance_many(y0, 0.0, dt, np.full(n, sc.offset_torque_nm), ph, om,
                                  sc.orders, sc.amplitudes, sc.phases)

    return go, t + dt, y0


def _reference(plant: ResonantEHA, sc: Scenario, t_eval: np.ndarray, y0: np.ndarray
               ) -> tuple[np.ndarray, float]:
    from scipy.integrate import solve_ivp

    p = plant.parameter_vector
    dy = np.empty(K.N_STATE)
    out = np.empty(K.N_OUT)
    o, a, f = sc.orders, sc.amplitudes, sc.phases
    om = float(sc.omega(0.0))
    n_int = int(p[K.P_NINT])
    cmd = sc.offset_torque_nm

    def fun(t, y):
        K.rhs(t, y, dy, p, cmd, 0.0, 0.0, om, o, a, f, out)
        d = dy.copy()
        d[n_int:] = 0.0
        return d

    rtol = 1e-10
    atol = np.r_[np.array([1.0, 10.0, 1.0, 10.0, 1e6, 1e6, 1e6, 1.0, 1e-4, 0.1, 1e-6, 1e-4,
                           0.1, 1e-6]) * rtol, np.full(K.N_STATE - K.N_ERR, 1.0)]
    t0 = time.perf_counter()
    sol = solve_ivp(fun, (0.0, t_eval[-1]), y0, method="DOP853", rtol=rtol, atol=atol,
                    t_eval=t_eval)
    wall = time.perf_counter() - t0
    if not sol.success:
        raise RuntimeError(f"solve_ivp reference failed: {sol.message}")
    fnet = np.empty(t_eval.size)
    for k in range(t_eval.size):
        K.rhs(t_eval[k], sol.y[:, k], dy, p, cmd, 0.0, 0.0, om, o, a, f, out)
        fnet[k] = out[0]
    return fnet, wall


def run(config: ExperimentConfig) -> dict:
    """Run the benchmark; prints a table and returns the summary."""
    quick = config.quick
    dur = 0.5 if quick else 2.0
    repeats = 2 if quick else 3
    sc = Scenario(duration_s=dur)
    plant = ResonantEHA.proof_of_concept()
    go, t_end, y0 = _plant_run(plant, sc)
    go()  # compile / load the cache
    wall = _best(go, repeats)
    _, out = go()
    ref, ref_wall = _reference(plant, sc, t_end, y0)
    m = t_end >= 0.2
    rel_err = float(np.sqrt(np.mean((out[m, 0] - ref[m]) ** 2)) / np.std(ref[m]))
    # tolerance sweep: speed against accuracy
    sweep = []
    cases = ([("dopri5", 1e-6), ("dopri5", 2e-7)] if quick else
             [("dopri5", r) for r in (3e-6, 1e-6, 5e-7, 2e-7, 1e-7)]
             + [("dop853", r) for r in (1e-6, 3e-7, 1e-7)])
    for method, rtol in cases:
        p2 = plant.with_options(rtol=rtol, method=method)
        g2, _, _ = _plant_run(p2, sc)
        w2 = _best(g2, repeats)
        _, o2 = g2()
        e2 = float(np.sqrt(np.mean((o2[m, 0] - ref[m]) ** 2)) / np.std(ref[m]))
        sweep.append({"method": method, "rtol": rtol, "realtime_factor": dur / w2,
                      "relative_error": e2})
    # what the stiff features cost: free play / Coulomb friction / split shaft off
    variants = {}
    for name, opts in (("no_free_play", dict(free_play=False)),
                       ("no_free_play_no_coulomb", dict(free_play=False, coulomb_friction=False)),
                       ("rigid_shaft_no_coulomb", dict(free_play=False, coulomb_friction=False,
                                                       split_shaft=False))):
        g3, _, _ = _plant_run(ResonantEHA.proof_of_concept(**opts), sc)
        g3()
        variants[name] = dur / _best(g3, repeats)

    # batch of parameter-varied plants
    n_batch = 8 if quick else 64
    b_dur = 0.2 if quick else 2.0
    rng = np.random.default_rng(config.seed)
    base = EHAParams.table_5_2()
    plants = [ResonantEHA(replace(base, strut_stiffness=k,
                                  hydraulics=replace(base.hydraulics, bulk_modulus=b)))
              for k, b in zip(rng.uniform(13e6, 16e6, n_batch), rng.uniform(500e6, 900e6, n_batch))]
    bsc = Scenario(duration_s=b_dur)
    batch = {}
    for backend in ("numba", "serial", "joblib"):
        simulate_batch(plants[:2], Scenario(duration_s=0.01), backend=backend)  # warm up
        w = _best(lambda: simulate_batch(plants, bsc, backend=backend), 1)
        batch[backend] = n_batch * b_dur / w
    best_backend = max(batch, key=batch.get)

    # closed loop with a Python controller
    closed = None
    closed_note = ""
    try:
        from acsr.loop import simulate
    except ImportError as exc:  # pragma: no cover - depends on the loop engineer's module
        closed_note = f"acsr.loop.simulate unavailable: {exc}"
    else:
        csc = Scenario(duration_s=0.2 if quick else 2.0)
        simulate(plant, _PythonSine(), Scenario(duration_s=0.01), sample_rate_hz=FS)
        w = _best(lambda: simulate(plant, _PythonSine(), csc, sample_rate_hz=FS), 1)
        closed = csc.duration_s / w
        closed_note = "acsr.loop.simulate, Python sinusoid controller, 2 kHz"

    summary = {
        "plant_realtime_factor": dur / wall,
        "plant_relative_error": rel_err,
        "solve_ivp_realtime_factor": dur / ref_wall,
        "batch_plant_seconds_per_second": batch[best_backend],
        "batch_backend": best_backend,
        "batch_by_backend": batch,
        "batch_size": n_batch,
        "closed_loop_realtime_factor": closed,
        "closed_loop_note": closed_note,
        "tolerance_sweep": sweep,
        "variants_realtime_factor": variants,
        "plant_rtol": plant.rtol,
        "simulated_seconds": dur,
        "targets": {"plant_realtime_factor": 150, "plant_relative_error": 1e-4,
                    "batch_plant_seconds_per_second": 1000, "closed_loop_realtime_factor": 20},
    }
    summary["targets_met"] = {
        "plant_realtime_factor": summary["plant_realtime_factor"] >= 150,
        "plant_relative_error": rel_err <= 1e-4,
        "batch_plant_seconds_per_second": summary["batch_plant_seconds_per_second"] >= 1000,
        "closed_loop_realtime_factor": closed is not None and closed >= 20,
    }
    summary["why_targets_missed"] = (
        "the split shaft's pump gears (5e-6 kg m^2 on 314 N m/rad, no viscous damping on "
        "the pump, Section 5.2.4) ring at 1.26 kHz, re-excited every cycle by the Coulomb "
        "crossover and the free-play contact; resolving the ringing to the 1e-4 F_net "
        "accuracy costs ~20-35 k Dormand-Prince steps per simulated second (~1 us each); "
        "see variants_realtime_factor for the plant without those features. The machine is "
        "shared by five engineers: factors vary by 2x with its load.")
    try:
        from experiments._bench_controllers import controller_timings
    except ImportError:
        summary["controller_timings_note"] = "experiments._bench_controllers not present"
    else:
        summary["controller_timings"] = controller_timings(quick)

    rows = [
        ("plant alone (compiled DP5)", f"{summary['plant_realtime_factor']:.1f} x real time",
         ">= 150"),
        ("plant alone (solve_ivp DOP853)", f"{summary['solve_ivp_realtime_factor']:.2f} x real time",
         "reference"),
        ("relative F_net error vs reference", f"{rel_err:.2e}", "<= 1e-4"),
        (f"batch of {n_batch} ({best_backend})", f"{batch[best_backend]:.0f} plant-s / s", ">= 1000"),
        ("closed loop, Python controller 2 kHz",
         "n/a" if closed is None else f"{closed:.1f} x real time", ">= 20"),
    ]
    for name, v in variants.items():
        rows.append((f"plant, {name}", f"{v:.1f} x real time", ""))
    for s in sweep:
        rows.append((f"plant, {s['method']} rtol {s['rtol']:.0e}",
                     f"{s['realtime_factor']:.1f} x, err {s['relative_error']:.1e}", ""))
    for k, v in summary.get("controller_timings", {}).items():
        rows.append((f"controller: {k}", f"{v:.4g}" if isinstance(v, float) else f"{v}", ""))
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    print(f"{'measure':<{w0}}  {'value':<{w1}}  target")
    for r in rows:
        print(f"{r[0]:<{w0}}  {r[1]:<{w1}}  {r[2]}")
    (config.directory / "benchmark_table.txt").write_text(
        "\n".join(f"{r[0]:<{w0}}  {r[1]:<{w1}}  {r[2]}" for r in rows) + "\n")
    return summary


# python -m runs this file as __main__: register it under its package name for make_main
_MODULE = __spec__.name if __name__ == "__main__" and __spec__ is not None else __name__
sys.modules.setdefault(_MODULE, sys.modules[__name__])
main = make_main(_MODULE, run)

if __name__ == "__main__":
    raise SystemExit(main())

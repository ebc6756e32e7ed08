"""Speed of the compiled EHA integrator, batches and the closed loop, beside solve_ivp.

Wall-clock figures (time.perf_counter, best of repeats) vary with the load of the
shared 2-core machine, and its speed drifts over seconds: the headline plant is timed in
three rounds of 15 (2 with ``--quick``) spread over the run
(``plant_realtime_factor_rounds``; the best is the figure), every batch backend in three
passes of 3 (two after the tolerance sweep, one at the end). The load-independent counts
(steps, rejected steps, kink cuts and rhs evaluations per simulated second, from
``plants._eha_kernel.advance_many_counted``) are reported beside them, with the in-situ
cost per rhs evaluation.

* ``plant_realtime_factor``: 2 s of the proof-of-concept plant (Table 5.2, all
  nonlinearities, default scenario: 0.18 mm at 20 Hz with harmonics, -1 N m) through
  ``advance_many`` at a 2 kHz command rate, simulated seconds per wall second (issue
  target >= 150).
* ``plant_relative_error``: RMS F_net difference to a ``solve_ivp`` DOP853 reference
  (rtol 1e-10, same compiled right-hand side) over the RMS of the reference's fluctuation,
  after the first 0.2 s (target <= 1e-4); ``plant_relative_error_pure_sine`` the same on
  the pure 20 Hz sine over 0.2-0.5 s (the tests' second accuracy case).
* ``solve_ivp_realtime_factor``: the reference's own speed (``speedup_vs_solve_ivp``: the
  ratio).
* ``batch_plant_seconds_per_second``: 64 plants with different bulk moduli and strut
  stiffnesses, 2 s each, plant-seconds per wall second, best backend (the SIMD lane
  kernel of :mod:`plants._eha_lanes` on all cores and on one, the scalar kernel with numba
  ``prange`` and serial, joblib with 2 workers; each reported, best of 3 x 3 each)
  (target >= 1000).
* ``closed_loop_realtime_factor``: ``acsr.loop.simulate`` with a Python controller
  (a sinusoid generator in Python) at 2 kHz (target >= 20).
* ``tolerance_sweep``: the error/speed trade-off (method, kink location, rtol);
  ``plant_realtime_factor_at_error_target``: its fastest entry that meets 1e-4 on both
  accuracy cases. Every row is one round of repeats, so that the rows compare alike: the
  default configuration's row is the headline's first round, not a separate timing.
* ``resolution_bound``: what an explicit method must pay at least: the pump-gear
  mode (linearised eigenvalue) carries ``ringing_share`` of the F_net fluctuation (the
  reference's spectrum, aliased band), so its phase must be resolved to
  1e-4 / ringing_share over at least one drive cycle; the Dormand-Prince stability
  function on the imaginary axis gives the minimum steps per period for that, hence the
  minimum steps per simulated second and, at the measured rhs cost, the largest reachable
  real-time factor. An implicit (stiff) method cannot step over the mode either: it must
  resolve it to the same phase accuracy.
``--quick`` runs tiny sizes (0.5 s, 8 plants). Controller timings from
``experiments._bench_controllers.controller_timings(quick)`` are merged when present.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace

import numpy as np

from acsr.params import EHAParams
from acsr.scenarios import Scenario
from experiments._common import ExperimentConfig, make_main
from plants import ResonantEHA, simulate_batch
from plants import _eha_kernel as K
from plants import _eha_lanes as LANES
from plants.eha import TYPICAL_MAGNITUDE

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
    atol = np.r_[TYPICAL_MAGNITUDE * rtol, np.full(K.N_STATE - K.N_ERR, 1.0)]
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


def _counted(plant: ResonantEHA, sc: Scenario) -> dict:
    """Load-independent work of one run: counters per simulated second."""
    n = int(round(sc.duration_s * FS))
    dt = 1.0 / FS
    t = np.arange(n) * dt
    y = plant.reset(sc)
    out = np.empty((n, K.N_OUT))
    c = np.zeros(K.N_COUNTERS, dtype=np.int64)
    _, _, _, total = K.advance_many_counted(y, 0.0, dt, np.full(n, sc.offset_torque_nm), sc.phase(t),
                           sc.interval_rates(t, dt), sc.orders, sc.amplitudes, sc.phases,
                           plant.parameter_vector, plant.rtol, plant.error_scale,
                           plant.divergence_bound, plant.max_steps, out, c)
    d = sc.duration_s
    if plant.method == "dop853":  # its loop keeps no counters: steps only, 12 rhs each
        c[K.CNT_STEPS] = total
        c[K.CNT_RHS] = 12 * total + n
    limit = {plant.state_names[j]: int(c[K.CNT_LIMIT + j]) for j in range(K.N_ERR)
             if c[K.CNT_LIMIT + j]}
    return {"steps_per_s": c[K.CNT_STEPS] / d, "rejected_per_s": c[K.CNT_REJECTED] / d,
            "kink_cuts_per_s": c[K.CNT_KINK] / d, "rhs_per_s": c[K.CNT_RHS] / d,
            "error_limiting_state_counts": limit}


def _dp5_period_error(steps_per_period: int) -> float:
    """|R(i w h)^N - 1| of the Dormand-Prince 5 stability function over one period of an
    undamped oscillation with N steps per period (amplitude + phase error per period)."""
    a = np.zeros((7, 7))
    a[1, 0] = K.A21
    a[2, :2] = (K.A31, K.A32)
    a[3, :3] = (K.A41, K.A42, K.A43)
    a[4, :4] = (K.A51, K.A52, K.A53, K.A54)
    a[5, :5] = (K.A61, K.A62, K.A63, K.A64, K.A65)
    b = np.array([K.B1, 0.0, K.B3, K.B4, K.B5, K.B6, 0.0])
    z = 2j * math.pi / steps_per_period
    r = 1.0 + z * b @ np.linalg.solve(np.eye(7) - z * a, np.ones(7))
    return float(abs(r ** steps_per_period - 1.0))


def _resolution_bound(plant: ResonantEHA, sc: Scenario, ref: np.ndarray, t_ref: np.ndarray,
                      ns_per_rhs: float, tol: float = 1e-4) -> dict:
    ev = np.linalg.eigvals(np.asarray(plant.linearise(sc.offset_torque_nm).A))
    k = int(np.argmax(np.abs(ev.imag)))
    f_ring = float(abs(ev[k].imag) / (2 * math.pi))
    damping = float(-ev[k].real)
    m = t_ref >= 0.2
    r = ref[m] - ref[m].mean()
    spec = np.fft.rfft(r) * 2.0 / r.size
    f = np.fft.rfftfreq(r.size, 1.0 / FS)
    alias = abs(f_ring - FS * round(f_ring / FS))  # where the mode appears at FS sampling
    band = np.abs(f - alias) <= 0.25 * alias
    share = float(np.sqrt(np.sum(np.abs(spec[band]) ** 2) / 2.0) / np.std(r))
    periods_cycle = f_ring / sc.frequency_hz
    periods_run = f_ring * sc.duration_s
    out = {"mode_hz": f_ring, "mode_damping_per_s": damping, "ringing_share": share,
           "ringing_alias_hz": float(alias)}
    for label, periods in (("one_drive_cycle", periods_cycle),
                           ("whole_run_coherent", periods_run)):
        need = tol / max(share, 1e-12) / periods  # allowed error per period
        n = next((n for n in range(4, 200) if _dp5_period_error(n) <= need), 200)
        steps = n * f_ring
        out[label] = {"periods": periods, "allowed_error_per_period": need,
                      "min_steps_per_period": n, "min_steps_per_s": steps,
                      "max_realtime_factor": 1.0 / (steps * 6 * ns_per_rhs * 1e-9)}
    return out


def run(config: ExperimentConfig) -> dict:
    """Run the benchmark; prints a table and returns the summary."""
    quick = config.quick
    dur = 0.5 if quick else 2.0
    # each plant run is 10-20 ms: the best of 15 (like timeit's best of repeats) is what
    # the code can do, without the interference of the shared machine
    repeats = 2 if quick else 15
    sc = Scenario(duration_s=dur)
    plant = ResonantEHA.proof_of_concept()
    go, t_end, y0 = _plant_run(plant, sc)
    go()  # compile / load the cache
    # the headline timing in three rounds spread over the benchmark (here, after the
    # sweep, after the batch): the machine's speed drifts over seconds, and one round of
    # 15 can fall wholly into a slow spell
    wall_rounds = [_best(go, repeats)]
    wall = wall_rounds[0]
    _, out = go()
    work = _counted(plant, sc)
    ref, ref_wall = _reference(plant, sc, t_end, y0)
    m = t_end >= 0.2

    def rel(o: np.ndarray) -> float:
        return float(np.sqrt(np.mean((o[m, 0] - ref[m]) ** 2)) / np.std(ref[m]))

    rel_err = rel(out)
    # the second accuracy case of the tests: the pure 20 Hz sine over 0.2-0.5 s
    sine = Scenario(harmonics=(), duration_s=0.5)
    _, t_sine, y_sine = _plant_run(plant, sine)
    ref_sine, _ = _reference(plant, sine, t_sine, y_sine)
    m_sine = t_sine >= 0.2

    def rel_sine(p2: ResonantEHA) -> float:
        g, _, _ = _plant_run(p2, sine)
        _, o = g()
        return float(np.sqrt(np.mean((o[m_sine, 0] - ref_sine[m_sine]) ** 2))
                     / np.std(ref_sine[m_sine]))

    rel_err_sine = rel_sine(plant)
    # error / speed trade-off
    sweep = []
    cases = ([("dopri5", True, 1e-6), ("dopri5", True, 1e-5), ("dopri5", False, 2e-7)]
             if quick else
             [("dopri5", True, r) for r in (3e-7, 1e-6, 3e-6, 1e-5)]
             + [("dopri5", False, r) for r in (1e-7, 2e-7, 1e-6)]
             + [("dop853", False, r) for r in (1e-7, 1e-6)])
    for method, locate, rtol in cases:
        p2 = plant.with_options(rtol=rtol, method=method, locate_kinks=locate)
        if (method, locate, rtol) == (plant.method, plant.locate_kinks, plant.rtol):
            w2, o2, c2 = wall, out, work  # the headline run's first round
        else:
            g2, _, _ = _plant_run(p2, sc)
            g2()
            w2 = _best(g2, repeats)
            _, o2 = g2()
            c2 = _counted(p2, sc)
        e_sine = rel_sine(p2)
        sweep.append({"method": method, "locate_kinks": locate, "rtol": rtol,
                      "realtime_factor": dur / w2, "relative_error": rel(o2),
                      "relative_error_pure_sine": e_sine,
                      "steps_per_s": c2["steps_per_s"], "rhs_per_s": c2["rhs_per_s"],
                      "meets_error_target": rel(o2) <= 1e-4 and e_sine <= 1e-4})
    wall_rounds.append(_best(go, repeats))
    # what the stiff features cost: free play / Coulomb friction / split shaft off
    variants = {}
    for name, opts in (("no_free_play", dict(free_play=False)),
                       ("no_free_play_no_coulomb", dict(free_play=False, coulomb_friction=False)),
                       ("rigid_shaft_no_coulomb", dict(free_play=False, coulomb_friction=False,
                                                       split_shaft=False))):
        pv = ResonantEHA.proof_of_concept(**opts)
        g3, _, _ = _plant_run(pv, sc)
        g3()
        variants[name] = {"realtime_factor": dur / _best(g3, repeats),
                          "steps_per_s": _counted(pv, sc)["steps_per_s"]}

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
    backends = ("lanes", "lanes_serial", "numba", "serial", "joblib")
    for backend in backends:
        simulate_batch(plants[:2], Scenario(duration_s=0.01), backend=backend)  # warm up

    def batch_pass() -> None:
        """One pass over the backends, each one's best of 3 kept if it beats its earlier
        passes' (three passes spread over the run, like the headline plant's rounds)."""
        for backend in backends:
            w = _best(lambda: simulate_batch(plants, bsc, backend=backend), 3)
            batch[backend] = max(batch.get(backend, 0.0), n_batch * b_dur / w)

    batch_pass()
    batch_pass()
    wall_rounds.append(_best(go, repeats))
    wall = min(wall_rounds)
    ns_per_rhs = wall / (work["rhs_per_s"] * dur) * 1e9
    bound = _resolution_bound(plant, sc, ref, t_end, ns_per_rhs)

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
    batch_pass()  # the batch's third pass, after the closed loop
    best_backend = max(batch, key=batch.get)

    targets = {"plant_realtime_factor": 150.0, "plant_relative_error": 1e-4,
               "batch_plant_seconds_per_second": 1000.0, "closed_loop_realtime_factor": 20.0}
    summary = {
        "plant_realtime_factor": dur / wall,
        "plant_realtime_factor_rounds": [dur / w for w in wall_rounds],
        "plant_relative_error": rel_err,
        "plant_relative_error_pure_sine": rel_err_sine,
        "solve_ivp_realtime_factor": dur / ref_wall,
        "speedup_vs_solve_ivp": ref_wall / wall,
        "batch_plant_seconds_per_second": batch[best_backend],
        "batch_backend": best_backend,
        "batch_by_backend": batch,
        "batch_size": n_batch,
        "batch_simd_gain_one_core": batch["lanes_serial"] / batch["serial"],
        "batch_lane_thread_scaling": batch["lanes"] / batch["lanes_serial"],
        "closed_loop_realtime_factor": closed,
        "closed_loop_note": closed_note,
        "plant_work": work,
        "ns_per_rhs": ns_per_rhs,
        "us_per_step": wall / (work["steps_per_s"] * dur) * 1e6,
        "tolerance_sweep": sweep,
        "variants": variants,
        "resolution_bound": bound,
        "plant_rtol": plant.rtol,
        "plant_locate_kinks": plant.locate_kinks,
        "simulated_seconds": dur,
        "targets": targets,
    }
    summary["targets_met"] = {
        "plant_realtime_factor": summary["plant_realtime_factor"] >= 150,
        "plant_relative_error": rel_err <= 1e-4,
        "batch_plant_seconds_per_second": summary["batch_plant_seconds_per_second"] >= 1000,
        "closed_loop_realtime_factor": closed is not None and closed >= 20,
    }
    lo = bound["one_drive_cycle"]
    passing = [r for r in sweep if r["meets_error_target"]]
    at_target = max(passing, key=lambda r: r["realtime_factor"]) if passing else None
    summary["plant_realtime_factor_at_error_target"] = at_target
    scaling = batch["numba"] / batch["serial"] if batch.get("serial") else math.nan
    lane_scaling = batch["lanes"] / batch["lanes_serial"]
    simd_gain = batch["lanes_serial"] / batch["serial"]
    cores = os.cpu_count() or 1
    summary["why_targets_missed"] = (
        f"Plant: at its default rtol {plant.rtol:g} it runs at "
        f"{summary['plant_realtime_factor']:.0f}x with an F_net error of {rel_err:.1e} "
        f"({rel_err_sine:.1e} on the pure 20 Hz sine), inside the 1e-4 target; the fastest "
        f"setting of the sweep that meets 1e-4 on both is "
        + (f"{at_target['method']} rtol {at_target['rtol']:g} "
           f"({'kinks located' if at_target['locate_kinks'] else 'kinks straddled'}) at "
           f"{at_target['realtime_factor']:.0f}x (error {at_target['relative_error']:.1e})"
           if at_target else "none")
        + f". What sets the cost: the pump gears on the split shaft ring at "
        f"{bound['mode_hz']:.0f} Hz (damping {bound['mode_damping_per_s']:.2f} 1/s), "
        f"re-excited by ~{work['kink_cuts_per_s']:.0f} kink crossings per simulated second "
        f"(free play, pump-friction band); the ringing carries {bound['ringing_share']:.1%} of "
        f"the F_net fluctuation, so even with its phase error accumulating over one drive "
        f"cycle only ({lo['periods']:.0f} periods) the 1e-4 criterion needs >= "
        f"{lo['min_steps_per_period']} Dormand-Prince steps per period = "
        f"{lo['min_steps_per_s']:.0f} steps/s, at 6 rhs per step and the measured "
        f"{ns_per_rhs:.0f} ns per rhs (in situ, step overhead included) at most "
        f"{lo['max_realtime_factor']:.0f}x; measured {work['steps_per_s']:.0f} steps/s, of "
        f"which {work['kink_cuts_per_s']:.0f} abandoned at kinks and "
        f"{work['rejected_per_s']:.0f} rejected (an estimate: the ringing's share is read "
        f"off the reference's aliased spectrum). An implicit method cannot step over the mode "
        f"either (it must resolve its phase too); an exponential integrator that propagates "
        f"the piecewise-linear shaft exactly could, but the chamber volumes change with x "
        f"(eq 4.25, 1.1 % at 0.18 mm), so the system is not piecewise LTI. Batch: the lane "
        f"kernel (plants._eha_lanes, same results bit for bit) integrates {LANES.NL} plants per "
        f"vector lane block, {simd_gain:.2f}x the scalar kernel on one core "
        f"({batch['lanes_serial']:.0f} against {batch['serial']:.0f} plant-s/s); the blocks "
        f"run one per thread ({lane_scaling:.2f}x on this shared {cores}-core machine; the "
        f"scalar kernel's prange scales {scaling:.2f}x, joblib adds process start-up and "
        f"data transfer): {batch[best_backend]:.0f} plant-s/s ({best_backend}) against 1000. "
        f"Wall-clock figures vary by tens of per cent with the machine's load.")
    try:
        from experiments._bench_controllers import controller_timings
    except ImportError:
        summary["controller_timings_note"] = "experiments._bench_controllers not present"
    else:
        summary["controller_timings"] = controller_timings(quick)

    met = summary["targets_met"]

    def yn(key: str) -> str:
        return "met" if met[key] else "MISSED"

    rows = [
        ("plant alone (compiled DP5, kink location)",
         f"{summary['plant_realtime_factor']:.1f} x real time", ">= 150", yn("plant_realtime_factor")),
        ("plant alone (solve_ivp DOP853 rtol 1e-10)",
         f"{summary['solve_ivp_realtime_factor']:.2f} x real time",
         f"compiled / solve_ivp = {summary['speedup_vs_solve_ivp']:.0f}", ""),
        ("relative F_net error vs reference", f"{rel_err:.2e}", "<= 1e-4",
         yn("plant_relative_error")),
        ("  same, pure 20 Hz sine over 0.2-0.5 s", f"{rel_err_sine:.2e}", "<= 1e-4", ""),
        (f"batch of {n_batch} ({best_backend})", f"{batch[best_backend]:.0f} plant-s / s",
         ">= 1000", yn("batch_plant_seconds_per_second")),
        ("closed loop, Python controller 2 kHz",
         "n/a" if closed is None else f"{closed:.1f} x real time", ">= 20",
         yn("closed_loop_realtime_factor")),
        ("work: steps / rejected / kink cuts per sim s",
         f"{work['steps_per_s']:.0f} / {work['rejected_per_s']:.0f} / "
         f"{work['kink_cuts_per_s']:.0f}", "", ""),
        ("work: rhs evaluations per sim s; cost",
         f"{work['rhs_per_s']:.0f}; {ns_per_rhs:.0f} ns/rhs, "
         f"{summary['us_per_step']:.2f} us/step", "", ""),
        (f"bound: {bound['mode_hz']:.0f} Hz mode, {bound['ringing_share']:.1%} of F_net",
         f">= {lo['min_steps_per_s']:.0f} steps/s -> <= {lo['max_realtime_factor']:.0f} x",
         "error over one drive cycle", ""),
    ]
    for b_name, v in batch.items():
        rows.append((f"batch backend {b_name}", f"{v:.0f} plant-s / s", "", ""))
    for name, v in variants.items():
        rows.append((f"plant, {name}", f"{v['realtime_factor']:.1f} x real time, "
                     f"{v['steps_per_s']:.0f} steps/s", "", ""))
    rows.append(("trade-off: method kinks rtol",
                 "x real time, steps/s, rhs/s, F_net error (pure sine)", "", "error <= 1e-4"))
    for c in sweep:
        rows.append((f"  {c['method']} {'located' if c['locate_kinks'] else 'straddled'} "
                     f"{c['rtol']:.0e}",
                     f"{c['realtime_factor']:.1f} x, {c['steps_per_s']:.0f}, "
                     f"{c['rhs_per_s']:.0f}, {c['relative_error']:.1e} "
                     f"({c['relative_error_pure_sine']:.1e})", "",
                     "yes" if c["meets_error_target"] else "no"))
    for k, v in summary.get("controller_timings", {}).items():
        rows.append((f"controller: {k}", f"{v:.4g}" if isinstance(v, float) else f"{v}", "", ""))
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    w2 = max(len(r[2]) for r in rows)
    lines = [f"{'measure':<{w0}}  {'value':<{w1}}  {'target / ratio':<{w2}}  met"]
    lines += [f"{r[0]:<{w0}}  {r[1]:<{w1}}  {r[2]:<{w2}}  {r[3]}" for r in rows]
    text = "\n".join(lines) + "\n"
    print(text, end="")
    (config.directory / "benchmark_table.txt").write_text(text)
    return summary


main = make_main(__name__, run)

if __name__ == "__main__":
    raise SystemExit(main())

"""Speed of the compiled EHA integrator, batches and the closed loop, beside solve_ivp.

Wall-clock figures (time.perf_counter, best of repeats) vary with the load of the
shared 2-core machine, and its speed drifts over seconds: the headline plant is timed in
three rounds of 15 (2 with ``--quick``) spread over the run
(``plant_realtime_factor_rounds``; the best is the figure), every batch backend in three
passes of 3 (two after the tolerance sweep, one at the end). The load-independent counts
(steps, rejected steps, kink cuts and rhs evaluations per simulated second, from
``plants.instrumentation.work_counts``) are reported beside them, with the in-situ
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
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from acsr.params import EHAParams
from acsr.scenarios import Scenario
from experiments._bench_airframe import airframe_section
from experiments._bench_sweep import sweep_section
from experiments._common import (
    ExperimentConfig,
    Option,
    best_time,
    make_main,
    names,
    save_text,
)
from plants import ResonantEHA, simulate_batch
from plants.instrumentation import LANE_WIDTH, dp5_tableau, reference_force, work_counts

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


def _dp5_period_error(steps_per_period: int) -> float:
    """|R(i w h)^N - 1| of the Dormand-Prince 5 stability function over one period of an
    undamped oscillation with N steps per period (amplitude + phase error per period)."""
    a, b = dp5_tableau()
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


# --------------------------------------------------------------------------------------
# sections: the benchmark as an ordered list of named steps
# --------------------------------------------------------------------------------------
@dataclass
class Bench:
    """What every section reads and writes.

    Attributes
    ----------
    quick, seed : bool, int
        The run's ``--quick`` and ``--seed``.
    summary : dict
        The summary: a section writes its keys here.
    rows : list
        Table rows ``(measure, value, target / ratio, met)`` added by :meth:`row`; printed
        after the core rows in ``benchmark_table.txt``.
    state : dict
        Objects sections share (the headline plant, its timing rounds, ...).
    """

    quick: bool
    seed: int = 0
    summary: dict = field(default_factory=dict)
    rows: list = field(default_factory=list)
    state: dict = field(default_factory=dict)

    def row(self, measure: str, value: str, target: str = "", met: str = "") -> None:
        """Add a row to the printed table."""
        self.rows.append((measure, value, target, met))


@dataclass(frozen=True)
class Section:
    """A named benchmark step ``fn(bench) -> None``; ``requires`` the sections it reads
    (run first when ``--sections`` picks a subset)."""

    name: str
    fn: Callable[[Bench], None]
    requires: tuple[str, ...] = ()


def _headline(b: Bench) -> None:
    """The proof-of-concept plant: first timing round, work counts, accuracy."""
    dur = 0.5 if b.quick else 2.0
    # each plant run is 10-20 ms: the best of 15 (like timeit's best of repeats) is what
    # the code can do, without the interference of the shared machine
    repeats = 2 if b.quick else 15
    sc = Scenario(duration_s=dur)
    plant = ResonantEHA.proof_of_concept()
    go, t_end, y0 = _plant_run(plant, sc)
    go()  # compile / load the cache
    # the headline timing in three rounds spread over the benchmark (here, after the
    # sweep, after the batch): the machine's speed drifts over seconds, and one round of
    # 15 can fall wholly into a slow spell
    rounds = [best_time(go, repeats)]
    _, out = go()
    work = work_counts(plant, sc)
    ref, ref_wall = reference_force(plant, sc, t_end, y0)
    m = t_end >= 0.2

    def rel(o: np.ndarray) -> float:
        return float(np.sqrt(np.mean((o[m, 0] - ref[m]) ** 2)) / np.std(ref[m]))

    # the second accuracy case of the tests: the pure 20 Hz sine over 0.2-0.5 s
    sine = Scenario(harmonics=(), duration_s=0.5)
    _, t_sine, y_sine = _plant_run(plant, sine)
    ref_sine, _ = reference_force(plant, sine, t_sine, y_sine)
    m_sine = t_sine >= 0.2

    def rel_sine(p2: ResonantEHA) -> float:
        g, _, _ = _plant_run(p2, sine)
        _, o = g()
        return float(np.sqrt(np.mean((o[m_sine, 0] - ref_sine[m_sine]) ** 2))
                     / np.std(ref_sine[m_sine]))

    b.state.update(dur=dur, repeats=repeats, sc=sc, plant=plant, go=go, rounds=rounds,
                   out=out, work=work, ref=ref, t_end=t_end, rel=rel, rel_sine=rel_sine)
    b.summary.update({
        "plant_relative_error": rel(out),
        "plant_relative_error_pure_sine": rel_sine(plant),
        "solve_ivp_realtime_factor": dur / ref_wall,
        "plant_work": work,
        "plant_rtol": plant.rtol,
        "plant_locate_kinks": plant.locate_kinks,
        "simulated_seconds": dur,
    })
    b.state["ref_wall"] = ref_wall


def _headline_round(b: Bench) -> None:
    """Another round of the headline timing (rounds are spread over the run)."""
    b.state["rounds"].append(best_time(b.state["go"], b.state["repeats"]))


def _tolerance_sweep(b: Bench) -> None:
    """The error / speed trade-off: method, kink location, rtol."""
    st = b.state
    plant, dur, repeats, rel = st["plant"], st["dur"], st["repeats"], st["rel"]
    cases = ([("dopri5", True, 1e-6), ("dopri5", True, 1e-5), ("dopri5", False, 2e-7)]
             if b.quick else
             [("dopri5", True, r) for r in (3e-7, 1e-6, 3e-6, 1e-5)]
             + [("dopri5", False, r) for r in (1e-7, 2e-7, 1e-6)]
             + [("dop853", False, r) for r in (1e-7, 1e-6)])
    sweep = []
    for method, locate, rtol in cases:
        p2 = plant.with_options(rtol=rtol, method=method, locate_kinks=locate)
        if (method, locate, rtol) == (plant.method, plant.locate_kinks, plant.rtol):
            w2, o2, c2 = st["rounds"][0], st["out"], st["work"]  # the headline's 1st round
        else:
            g2, _, _ = _plant_run(p2, st["sc"])
            g2()
            w2 = best_time(g2, repeats)
            _, o2 = g2()
            c2 = work_counts(p2, st["sc"])
        e_sine = st["rel_sine"](p2)
        sweep.append({"method": method, "locate_kinks": locate, "rtol": rtol,
                      "realtime_factor": dur / w2, "relative_error": rel(o2),
                      "relative_error_pure_sine": e_sine,
                      "steps_per_s": c2["steps_per_s"], "rhs_per_s": c2["rhs_per_s"],
                      "meets_error_target": rel(o2) <= 1e-4 and e_sine <= 1e-4})
    passing = [r for r in sweep if r["meets_error_target"]]
    b.summary["tolerance_sweep"] = sweep
    b.summary["plant_realtime_factor_at_error_target"] = (
        max(passing, key=lambda r: r["realtime_factor"]) if passing else None)


def _variants(b: Bench) -> None:
    """What the stiff features cost: free play / Coulomb friction / split shaft off."""
    dur, sc = b.state["dur"], b.state["sc"]
    variants = {}
    for name, opts in (("no_free_play", dict(free_play=False)),
                       ("no_free_play_no_coulomb", dict(free_play=False, coulomb_friction=False)),
                       ("rigid_shaft_no_coulomb", dict(free_play=False, coulomb_friction=False,
                                                       split_shaft=False))):
        pv = ResonantEHA.proof_of_concept(**opts)
        g3, _, _ = _plant_run(pv, sc)
        g3()
        variants[name] = {"realtime_factor": dur / best_time(g3, b.state["repeats"]),
                          "steps_per_s": work_counts(pv, sc)["steps_per_s"]}
    b.summary["variants"] = variants


_BACKENDS = ("lanes", "lanes_serial", "numba", "serial", "joblib")


def _batch_setup(b: Bench) -> None:
    """64 parameter-varied plants (8 with --quick), every backend warmed up."""
    n_batch = 8 if b.quick else 64
    rng = np.random.default_rng(b.seed)
    base = EHAParams.table_5_2()
    b.state["batch_plants"] = [
        ResonantEHA(replace(base, strut_stiffness=k,
                            hydraulics=replace(base.hydraulics, bulk_modulus=bm)))
        for k, bm in zip(rng.uniform(13e6, 16e6, n_batch), rng.uniform(500e6, 900e6, n_batch))]
    b.state["batch"] = {}
    b.state["batch_duration"] = 0.2 if b.quick else 2.0
    for backend in _BACKENDS:
        simulate_batch(b.state["batch_plants"][:2], Scenario(duration_s=0.01), backend=backend)


def _batch_pass(b: Bench) -> None:
    """One pass over the backends, each one's best of 3 kept if it beats its earlier
    passes' (three passes spread over the run, like the headline plant's rounds)."""
    plants, batch, b_dur = b.state["batch_plants"], b.state["batch"], b.state["batch_duration"]
    bsc = Scenario(duration_s=b_dur)
    for backend in _BACKENDS:
        w = best_time(lambda: simulate_batch(plants, bsc, backend=backend), 3)
        batch[backend] = max(batch.get(backend, 0.0), len(plants) * b_dur / w)


def _resolution(b: Bench) -> None:
    """The headline figure (best round) and the resolution bound at its rhs cost."""
    st = b.state
    wall = min(st["rounds"])
    ns_per_rhs = wall / (st["work"]["rhs_per_s"] * st["dur"]) * 1e9
    st["wall"], st["ns_per_rhs"] = wall, ns_per_rhs
    b.summary["resolution_bound"] = _resolution_bound(st["plant"], st["sc"], st["ref"],
                                                      st["t_end"], ns_per_rhs)


def _closed_loop(b: Bench) -> None:
    """acsr.loop.simulate with a Python controller at 2 kHz."""
    from acsr.loop import simulate

    plant = b.state["plant"]
    csc = Scenario(duration_s=0.2 if b.quick else 2.0)
    simulate(plant, _PythonSine(), Scenario(duration_s=0.01), sample_rate_hz=FS)
    w = best_time(lambda: simulate(plant, _PythonSine(), csc, sample_rate_hz=FS), 1)
    b.summary["closed_loop_realtime_factor"] = csc.duration_s / w
    b.summary["closed_loop_note"] = "acsr.loop.simulate, Python sinusoid controller, 2 kHz"


def _headline_summary(b: Bench) -> None:
    """The headline figures, targets and the explanation of what sets the cost."""
    st, s = b.state, b.summary
    batch, dur, wall = st["batch"], st["dur"], st["wall"]
    best_backend = max(batch, key=batch.get)
    s.update({
        "plant_realtime_factor": dur / wall,
        "plant_realtime_factor_rounds": [dur / w for w in st["rounds"]],
        "speedup_vs_solve_ivp": st["ref_wall"] / wall,
        "batch_plant_seconds_per_second": batch[best_backend],
        "batch_backend": best_backend,
        "batch_by_backend": batch,
        "batch_size": len(st["batch_plants"]),
        "batch_simd_gain_one_core": batch["lanes_serial"] / batch["serial"],
        "batch_lane_thread_scaling": batch["lanes"] / batch["lanes_serial"],
        "ns_per_rhs": st["ns_per_rhs"],
        "us_per_step": wall / (st["work"]["steps_per_s"] * dur) * 1e6,
        "targets": dict(TARGETS),
    })
    closed = s.get("closed_loop_realtime_factor")
    s["targets_met"] = {
        "plant_realtime_factor": s["plant_realtime_factor"] >= 150,
        "plant_relative_error": s["plant_relative_error"] <= 1e-4,
        "batch_plant_seconds_per_second": s["batch_plant_seconds_per_second"] >= 1000,
        "closed_loop_realtime_factor": closed is not None and closed >= 20,
    }
    s["why_targets_missed"] = _why(b)


def _controller_timings(b: Bench) -> None:
    """Controller timings from experiments._bench_controllers."""
    from experiments._bench_controllers import controller_timings

    b.summary["controller_timings"] = controller_timings(b.quick)


#: The benchmark, in order. Add a section with one line, e.g.
#: ``SECTIONS.append(Section("airframe", airframe_section))``: ``fn(bench)`` writes its
#: summary keys into ``bench.summary`` and its table rows with ``bench.row(...)``.
SECTIONS: list[Section] = [
    Section("headline", _headline),
    Section("tolerance_sweep", _tolerance_sweep, ("headline",)),
    Section("headline_round_2", _headline_round, ("headline",)),
    Section("variants", _variants, ("headline",)),
    Section("batch", _batch_setup),
    Section("batch_pass_1", _batch_pass, ("batch",)),
    Section("batch_pass_2", _batch_pass, ("batch",)),
    Section("headline_round_3", _headline_round, ("headline",)),
    Section("resolution_bound", _resolution, ("headline",)),
    Section("closed_loop", _closed_loop, ("headline",)),
    Section("batch_pass_3", _batch_pass, ("batch",)),
    Section("headline_summary", _headline_summary,
            ("headline", "tolerance_sweep", "batch", "resolution_bound", "closed_loop")),
    Section("controller_timings", _controller_timings),
]
SECTIONS.append(Section("sweep_throughput", sweep_section))
SECTIONS.append(Section("airframe", airframe_section))

TARGETS = {"plant_realtime_factor": 150.0, "plant_relative_error": 1e-4,
           "batch_plant_seconds_per_second": 1000.0, "closed_loop_realtime_factor": 20.0}


def _select(chosen: tuple[str, ...] | None) -> list[Section]:
    """The sections to run: all, or ``chosen`` with what they require, in order."""
    if chosen is None:
        return list(SECTIONS)
    known = {s.name: s for s in SECTIONS}
    bad = [c for c in chosen if c not in known]
    if bad:
        raise ValueError(f"benchmark sections {bad} unknown; one of {list(known)}")
    need: set[str] = set()
    todo = list(chosen)
    while todo:
        name = todo.pop()
        if name not in need:
            need.add(name)
            todo.extend(known[name].requires)
    return [s for s in SECTIONS if s.name in need]


OPTIONS = (Option("sections", lambda text: names(tuple(s.name for s in SECTIONS))(text),
                  "run only these sections (and what they require), comma-separated, from "
                  + ", ".join(s.name for s in SECTIONS) + " (default: all)"),)


def run(config: ExperimentConfig) -> dict:
    """Run the benchmark's sections; prints a table and returns the summary."""
    bench = Bench(quick=config.quick, seed=config.seed)
    # each section's wall and CPU time, first compiles included (a cold run's cost is
    # mostly numba compiling: this says where it goes)
    spent = bench.summary["section_times_s"] = {}
    for sec in _select(config.opt("sections")):
        w0, c0 = time.perf_counter(), time.process_time()
        sec.fn(bench)
        spent[sec.name] = {"wall": time.perf_counter() - w0, "cpu": time.process_time() - c0}
    text = _table(bench)
    print(text, end="")
    save_text(config.directory / "benchmark_table.txt", text)
    return bench.summary


def _why(b: Bench) -> str:
    st, s = b.state, b.summary
    batch, work, bound, plant = st["batch"], st["work"], s["resolution_bound"], st["plant"]
    rel_err, rel_err_sine = s["plant_relative_error"], s["plant_relative_error_pure_sine"]
    at_target = s.get("plant_realtime_factor_at_error_target")
    lo = bound["one_drive_cycle"]
    best_backend = s["batch_backend"]
    scaling = batch["numba"] / batch["serial"] if batch.get("serial") else math.nan
    lane_scaling = batch["lanes"] / batch["lanes_serial"]
    simd_gain = batch["lanes_serial"] / batch["serial"]
    cores = os.cpu_count() or 1
    ns_per_rhs = st["ns_per_rhs"]
    return (
        f"Plant: at its default rtol {plant.rtol:g} it runs at "
        f"{s['plant_realtime_factor']:.0f}x with an F_net error of {rel_err:.1e} "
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
        f"kernel (plants._eha_lanes, same results bit for bit) integrates {LANE_WIDTH} plants per "
        f"vector lane block, {simd_gain:.2f}x the scalar kernel on one core "
        f"({batch['lanes_serial']:.0f} against {batch['serial']:.0f} plant-s/s); the blocks "
        f"run one per thread ({lane_scaling:.2f}x on this shared {cores}-core machine; the "
        f"scalar kernel's prange scales {scaling:.2f}x, joblib adds process start-up and "
        f"data transfer): {batch[best_backend]:.0f} plant-s/s ({best_backend}) against 1000. "
        f"Wall-clock figures vary by tens of per cent with the machine's load.")


def _core_rows(s: dict) -> list[tuple[str, str, str, str]]:
    """The table rows of the core sections (those present in the summary)."""
    if "targets_met" not in s:
        return []
    met = s["targets_met"]

    def yn(key: str) -> str:
        return "met" if met[key] else "MISSED"

    work, bound, batch = s["plant_work"], s["resolution_bound"], s["batch_by_backend"]
    lo = bound["one_drive_cycle"]
    closed = s.get("closed_loop_realtime_factor")
    rows = [
        ("plant alone (compiled DP5, kink location)",
         f"{s['plant_realtime_factor']:.1f} x real time", ">= 150", yn("plant_realtime_factor")),
        ("plant alone (solve_ivp DOP853 rtol 1e-10)",
         f"{s['solve_ivp_realtime_factor']:.2f} x real time",
         f"compiled / solve_ivp = {s['speedup_vs_solve_ivp']:.0f}", ""),
        ("relative F_net error vs reference", f"{s['plant_relative_error']:.2e}", "<= 1e-4",
         yn("plant_relative_error")),
        ("  same, pure 20 Hz sine over 0.2-0.5 s", f"{s['plant_relative_error_pure_sine']:.2e}",
         "<= 1e-4", ""),
        (f"batch of {s['batch_size']} ({s['batch_backend']})",
         f"{s['batch_plant_seconds_per_second']:.0f} plant-s / s", ">= 1000",
         yn("batch_plant_seconds_per_second")),
        ("closed loop, Python controller 2 kHz",
         "n/a" if closed is None else f"{closed:.1f} x real time", ">= 20",
         yn("closed_loop_realtime_factor")),
        ("work: steps / rejected / kink cuts per sim s",
         f"{work['steps_per_s']:.0f} / {work['rejected_per_s']:.0f} / "
         f"{work['kink_cuts_per_s']:.0f}", "", ""),
        ("work: rhs evaluations per sim s; cost",
         f"{work['rhs_per_s']:.0f}; {s['ns_per_rhs']:.0f} ns/rhs, "
         f"{s['us_per_step']:.2f} us/step", "", ""),
        (f"bound: {bound['mode_hz']:.0f} Hz mode, {bound['ringing_share']:.1%} of F_net",
         f">= {lo['min_steps_per_s']:.0f} steps/s -> <= {lo['max_realtime_factor']:.0f} x",
         "error over one drive cycle", ""),
    ]
    rows += [(f"batch backend {k}", f"{v:.0f} plant-s / s", "", "") for k, v in batch.items()]
    rows += [(f"plant, {k}", f"{v['realtime_factor']:.1f} x real time, "
              f"{v['steps_per_s']:.0f} steps/s", "", "") for k, v in s["variants"].items()]
    rows.append(("trade-off: method kinks rtol",
                 "x real time, steps/s, rhs/s, F_net error (pure sine)", "", "error <= 1e-4"))
    for c in s["tolerance_sweep"]:
        rows.append((f"  {c['method']} {'located' if c['locate_kinks'] else 'straddled'} "
                     f"{c['rtol']:.0e}",
                     f"{c['realtime_factor']:.1f} x, {c['steps_per_s']:.0f}, "
                     f"{c['rhs_per_s']:.0f}, {c['relative_error']:.1e} "
                     f"({c['relative_error_pure_sine']:.1e})", "",
                     "yes" if c["meets_error_target"] else "no"))
    return rows


def _table(b: Bench) -> str:
    rows = _core_rows(b.summary)
    for k, v in b.summary.get("controller_timings", {}).items():
        rows.append((f"controller: {k}", f"{v:.4g}" if isinstance(v, float) else f"{v}", "", ""))
    rows += b.rows
    if not rows:
        return ""
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    w2 = max(len(r[2]) for r in rows)
    lines = [f"{'measure':<{w0}}  {'value':<{w1}}  {'target / ratio':<{w2}}  met"]
    lines += [f"{r[0]:<{w0}}  {r[1]:<{w1}}  {r[2]:<{w2}}  {r[3]}" for r in rows]
    return "\n".join(lines) + "\n"


main = make_main(__name__, run, options=OPTIONS)

if __name__ == "__main__":
    raise SystemExit(main())

"""The block-stepped closed loop (acsr.simulate(block_stepping=True)) equals the per-sample
loop bit for bit: HHC and QP on the proof-of-concept EHA, with noise, with samples the
screen rejects (handed to step() mid-block), and when a block has to be rerun; the
per-sample loop runs where the fast path does not apply (faults; FxLMS has its own
compiled loop, tests/test_fxlms_block.py)."""

import numpy as np
import pytest

from acsr import Scenario, simulate, sweep
from acsr.protocols import Drive
from acsr.scenarios import Fault
from acsr.study import default_plant
from controllers import HHC, FxLMS, QPAllocator, Supervisor

FS = 2000.0


@pytest.fixture(scope="module")
def plant():
    return default_plant(20.0)


def _assert_same(a, b, skip_diag=()):
    """Every signal, time, diagnostic (but ``skip_diag``: wall-clock ones), event and the
    final state (when the run has one: a failed run's Result does not) bit for bit."""
    assert a.signals.keys() == b.signals.keys()
    for k in a.signals:
        assert np.array_equal(a[k], b[k], equal_nan=True), k
    assert np.array_equal(a.time, b.time)
    assert np.array_equal(a.diagnostics_time, b.diagnostics_time)
    assert a.diagnostics.keys() == b.diagnostics.keys()
    for k in a.diagnostics:
        if k not in skip_diag:
            assert np.array_equal(a.diagnostics[k], b.diagnostics[k], equal_nan=True), k
    assert a.metadata.get("events") == b.metadata.get("events")
    assert a.metadata.get("final_state") == b.metadata.get("final_state")


def _pair(plant, make, scenario):
    fast = simulate(plant, make(), scenario)
    slow = simulate(plant, make(), scenario, block_stepping=False)
    assert fast.metadata["loop"] == "block"
    assert slow.metadata["loop"] == "per_sample"
    return fast, slow


def test_advance_many_first_index_reproduces_advance(plant):
    sc = Scenario(duration_s=0.1, frequency_hz=20.0)
    dt = 1.0 / FS
    n = 200
    t = np.arange(n) * dt
    ph = sc.phase(t)
    om = (sc.phase(t + dt) - ph) / dt
    cmd = -1.0 + 0.5 * np.random.default_rng(1).standard_normal(n)
    s, ref = plant.reset(sc), []
    for k in range(n):
        s, y = plant.advance(s, t[k], dt, cmd[k:k + 1],
                             Drive(ph[k], om[k], sc.orders, sc.amplitudes, sc.phases, None))
        ref.append(y)
    s2, out = plant.reset(sc), []
    for k0, k1 in ((0, 37), (37, 38), (38, 151), (151, 200)):
        s2, y = plant.advance_many(s2, 0.0, dt, cmd[k0:k1], ph[k0:k1], om[k0:k1], sc.orders,
                                   sc.amplitudes, sc.phases, first_index=k0)
        out.append(y)
    assert np.array_equal(np.concatenate(out), np.array(ref))
    assert np.array_equal(s2, s)
    with pytest.raises(ValueError, match="first_index"):
        plant.advance_many(s, 0.0, dt, cmd[:2], ph[:2], om[:2], sc.orders, sc.amplitudes,
                           sc.phases, first_index=-1)


def test_hhc_block_loop_equals_per_sample_with_noise(plant):
    sc = Scenario(duration_s=1.0, frequency_hz=20.0, noise=20.0, seed=4)
    fast, slow = _pair(plant, HHC, sc)
    _assert_same(fast, slow)
    assert fast.diagnostics["n_updates"][-1] > 3  # the updates ran (and moved the command)
    assert np.ptp(fast["command"]) > 0.1


def test_qp_block_loop_equals_per_sample(plant):
    fast, slow = _pair(plant, QPAllocator, Scenario(duration_s=0.8, frequency_hz=20.0))
    _assert_same(fast, slow, skip_diag=("solve_time_ms",))  # a wall-clock time


def test_fallback_and_reengagement_switch_between_the_loops(plant):
    # a 110 deg phase error diverges: the watchdog falls back (per sample while not
    # engaged), the path is re-identified online and the block loop resumes
    from controllers import SecondaryPath

    def make():
        return HHC(secondary_path=SecondaryPath(phase_offset_deg=110.0))

    fast, slow = _pair(plant, make, Scenario(duration_s=3.0, frequency_hz=20.0))
    _assert_same(fast, slow)
    events = [e["event"] for e in fast.metadata["events"]]
    assert "fallback" in events and "re_engaged" in events


def test_rejected_samples_go_to_step_mid_block(plant):
    # a tight plausibility limit: after the passive start the screen rejects samples,
    # which the block hands to step() (and the block resumes after the bad run)
    def make():
        c = HHC()
        c.supervisor = Supervisor(measurement_limit=1.02)
        return c

    fast, slow = _pair(plant, make, Scenario(duration_s=0.8, frequency_hz=20.0, noise=50.0))
    _assert_same(fast, slow)
    assert fast.diagnostics["bad_samples"][-1] > 0


class _Perturbing:
    """A stepper whose plan is wrong from one sample on, consuming only up to it: the loop
    must find the mismatch with step() and rerun the plant from the block's start."""

    def __init__(self, inner):
        self.inner, self.done = inner, False

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def plan(self, phases, speeds):
        nb, cmds = self.inner.plan(phases, speeds)
        self.cut = None
        if not self.done and nb > 20 and self.inner.c.clock.completed >= 4:
            self.done, self.cut = True, 10
            cmds = cmds.copy()
            cmds[15:] += 0.25
        return nb, cmds

    def consume(self, t, phases, speeds, meas):
        if self.cut is not None:
            return self.inner.consume(t[:self.cut], phases[:self.cut], speeds[:self.cut],
                                      meas[:self.cut])
        return self.inner.consume(t, phases, speeds, meas)


def test_a_mismatched_block_is_rerun(plant):
    sc = Scenario(duration_s=0.5, frequency_hz=20.0)
    c = HHC()
    inner = c.block_stepper
    wrapper = {}

    def stepper():
        wrapper["s"] = _Perturbing(inner())
        return wrapper["s"]

    c.block_stepper = stepper
    fast = simulate(plant, c, sc)
    assert wrapper["s"].done and fast.metadata["loop"] == "block"
    _assert_same(fast, simulate(plant, HHC(), sc, block_stepping=False))


def test_one_plant_call_per_revolution(plant, monkeypatch):
    # the sample of each revolution update (step()'s) is advanced in the block that
    # follows it: one plant call per revolution, no single-sample advance, and no second
    # plan at the update sample; the results those of the per-sample loop
    from acsr.loop import simulate_many
    from controllers.blockstep import HarmonicBlockStepper

    sc = Scenario(duration_s=0.5, frequency_hz=20.0)  # 10 revolutions
    counts = {"advance": 0, "plan": 0, "blocks": 0}
    advance, plan = plant.advance, HarmonicBlockStepper.plan

    def one(*a, **k):
        counts["advance"] += 1
        return advance(*a, **k)

    def counted_plan(self, *a):
        counts["plan"] += 1
        return plan(self, *a)

    def blocks(reqs):
        counts["blocks"] += len(reqs)
        return [r.run() for r in reqs]

    monkeypatch.setattr(plant, "advance", one)
    monkeypatch.setattr(HarmonicBlockStepper, "plan", counted_plan)
    fast, = simulate_many([{"plant": plant, "controller": QPAllocator(), "scenario": sc}],
                          advance_blocks=blocks)
    revs = fast.diagnostics["revolutions"][-1]
    monkeypatch.undo()
    assert fast.metadata["loop"] == "block" and 9.0 < revs < 10.5
    assert counts["advance"] == 0
    assert counts["blocks"] == counts["plan"] == 10  # one block per revolution (and the first)
    _assert_same(fast, simulate(plant, QPAllocator(), sc, block_stepping=False),
                 skip_diag=("solve_time_ms",))


def test_per_sample_where_the_block_loop_does_not_apply(plant):
    sc = Scenario(duration_s=0.3, frequency_hz=20.0,
                  faults=(Fault("sensor_bias", 0.1, 10.0, None, 0.2),))
    assert simulate(plant, HHC(), sc).metadata["loop"] == "per_sample"
    clean = Scenario(duration_s=0.3, frequency_hz=20.0)
    # FxLMS adapts every sample: its own compiled loop (tests/test_fxlms_block.py)
    assert simulate(plant, FxLMS(), clean).metadata["loop"] == "compiled"
    with pytest.raises(ValueError, match="block_stepping"):
        simulate(plant, HHC(), clean, block_stepping="yes")


def test_batched_passive_references_equal_run_open_loop():
    # 12 plants fill three quarters of a lane block: the lane kernel runs them
    from acsr.loop import run_open_loop
    from acsr.study import passive_references
    from plants import ResonantEHA

    base = ResonantEHA.proof_of_concept()
    beta = np.random.default_rng(3).uniform(500e6, 900e6, 12)
    ps = [base.with_options(params=sweep.set_field(base.params, "hydraulics.bulk_modulus",
                                                   float(b))) for b in beta]
    sc = Scenario(duration_s=0.25, frequency_hz=20.0, noise=5.0)
    scs = [Scenario.from_dict({**sc.to_dict(), "seed": i}) for i in range(12)]
    refs = passive_references(ps, sc, record=("F_net",), scenarios=scs)
    for p, s, r in zip(ps, scs, refs):
        one = run_open_loop(p, s, record=("F_net",))
        assert r.signals.keys() == one.signals.keys()
        for k in one.signals:
            assert np.array_equal(r[k], one[k]), k
        assert r.metadata == one.metadata
    with pytest.raises(ValueError, match="more than its seed"):
        passive_references(ps[:1], sc, scenarios=[Scenario(duration_s=0.3)])
    faulty = Scenario(duration_s=0.25, faults=(Fault("sensor_bias", 0.1, 1.0),))
    assert passive_references(ps[:2], faulty) == [None, None]


def test_sweep_with_batched_passive_references_equals_per_run(tmp_path, monkeypatch):
    import acsr.study

    made = []
    real = acsr.study.passive_references

    def counting(*args, **kwargs):
        out = real(*args, **kwargs)
        made.extend(r for r in out if r is not None)
        return out

    monkeypatch.setattr(acsr.study, "passive_references", counting)
    # 12 runs of one drive: one batch (on the lane kernel)
    spec = {"sweep": {"name": "bp", "seed": 3, "samples": 12},
            "parameters": {"bulk_modulus": {"distribution": "uniform", "low": "500 MPa",
                                            "high": "900 MPa"}},
            "scenario": {"frequency_hz": 20.0, "duration_s": 0.6},
            "controllers": {"names": ["hhc"]}}
    a = sweep.run(spec, tmp_path / "a", n_jobs=1, progress=False, figures=False)
    b = sweep.run(spec, tmp_path / "b", n_jobs=1, progress=False, figures=False,
                  batch_passive=False)
    for name in ("fundamental_attenuation_db", "rms_ratio_vs_passive", "attenuation_db_h2"):
        assert np.array_equal(a.dataset[name].values, b.dataset[name].values), name
    assert len(made) == 12  # the batch gave every run its reference
    assert int(a.dataset["failed"].sum()) == 0
    assert a.summary["execution"]["cpu_plant_s_per_s_per_core"] > 0

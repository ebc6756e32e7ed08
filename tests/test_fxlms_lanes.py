"""FxLMS runs side by side on the lane kernel (acsr._fxlms_lanes, through
acsr.study's lane batcher in simulate_many) equal each run's own compiled loop bit for
bit -- which equals the per-sample loop (tests/test_fxlms_block.py): runs of different
plant parameters, noise, secondary-path phase errors, offset rules and torque limits; a
run that leaves the regular path mid-run (the watchdog's fallback) or
for single samples (rejected by the screen); plants that fail mid-run; a run of another
length beside the batch; and a batch too small for the lanes."""

from dataclasses import replace

import numpy as np
import pytest

from acsr import Scenario, simulate
from acsr.loop import simulate_many
from acsr.study import _LaneBatcher
from controllers import FxLMS, SecondaryPath, Supervisor
from tests.test_block_loop import _assert_same


def _plant(bulk_modulus_pa, max_steps=None):
    from plants import ResonantEHA

    base = ResonantEHA.proof_of_concept()
    p = base.params
    pl = base.with_options(params=replace(p, hydraulics=replace(
        p.hydraulics, bulk_modulus=float(bulk_modulus_pa))))
    if max_steps is not None:
        pl.max_steps = max_steps
    return pl


def _never():
    """FxLMS with the command rule where no scale loads the shaft (its commands drive a
    plant allowed 40 integrator steps a sample to more mid-run: tests/test_fxlms_block)."""
    c = FxLMS()
    c.supervisor = Supervisor(least_unloaded="never")
    return c


def _tight():
    c = FxLMS()
    c.supervisor = Supervisor(measurement_limit=1.02)
    return c


def _compare(runs):
    """Each run of ``runs`` (simulate_many kwargs but a controller factory ``make``)
    through simulate_many with the lane batcher, and alone through simulate; returns the
    batched results, the reference results and the batcher."""
    lb = _LaneBatcher()
    batched = simulate_many([{**{k: v for k, v in r.items() if k != "make"},
                              "controller": r["make"]()} for r in runs], lb)
    alone = [simulate(**{k: v for k, v in r.items() if k != "make"},
                      controller=r["make"]()) for r in runs]
    for i, (a, b) in enumerate(zip(batched, alone)):
        assert not isinstance(a, BaseException), (i, a)
        # (a failed run's Result has no "loop" entry)
        assert a.metadata.get("loop") == b.metadata.get("loop"), i
        assert a.metadata.get("loop", "compiled") == "compiled", i
        _assert_same(a, b)
        for key in ("failed", "error", "error_time_s"):
            assert a.metadata.get(key) == b.metadata.get(key), (i, key)
    return batched, alone, lb


def test_batch_on_lanes_equals_each_run_alone():
    sc = Scenario(duration_s=3.0, frequency_hz=20.0)
    noisy = Scenario(duration_s=3.0, frequency_hz=20.0, noise=20.0, seed=4)
    moduli = np.linspace(500e6, 900e6, 9)
    runs = [{"plant": _plant(b), "make": FxLMS, "scenario": sc} for b in moduli[:4]]
    runs += [
        {"plant": _plant(moduli[4]), "make": FxLMS, "scenario": noisy},
        # a 40 deg phase error in the path estimate: adapts more slowly, stays engaged
        {"plant": _plant(moduli[5]), "scenario": sc,
         "make": lambda: FxLMS(secondary_path=SecondaryPath(phase_offset_deg=40.0))},
        # 110 deg: diverges into the watchdog's fallback mid-run (per sample from there)
        {"plant": _plant(moduli[6]), "scenario": sc,
         "make": lambda: FxLMS(secondary_path=SecondaryPath(phase_offset_deg=110.0),
                               step_size=0.5)},
        # the torque limits binding (projection, clip) and the fixed offset rule
        {"plant": _plant(moduli[7]), "scenario": sc, "torque_limit_nm": 2.0,
         "rms_torque_limit_nm": 1.5, "make": lambda: FxLMS(step_size=0.5)},
        {"plant": _plant(moduli[8]), "scenario": sc, "make": lambda: FxLMS(offset="fixed")},
        # a tight plausibility limit on a noisy measurement: the screen rejects samples
        # mid-call (step() takes them, the run's next lane call starts at another sample
        # than the others')
        {"plant": _plant(moduli[1]), "make": _tight,
         "scenario": Scenario(duration_s=3.0, frequency_hz=20.0, noise=50.0, seed=2)},
        # another length (another drive): its own compiled loop beside the batch
        {"plant": _plant(moduli[0]), "make": FxLMS,
         "scenario": Scenario(duration_s=0.7, frequency_hz=20.0)},
    ]
    batched, _, lb = _compare(runs)
    fx = lb.fxlms
    assert fx is not None and fx.failure == "" and fx.calls >= 60  # ~1 per revolution
    # the ten 3 s runs went through the lanes: 6000 samples each but the fallback's and
    # the rejected samples
    assert fx.counts[2] > 8 * 6000
    assert 0.0 <= 1.0 - fx.counts[0] / fx.counts[1] < 0.5  # the sync loss
    assert "fallback" in [e["event"] for e in batched[6].metadata["events"]]
    assert batched[7].diagnostics["limit_active"].any()
    assert np.max(np.abs(batched[7]["command"])) <= 2.0 + 1e-9
    assert batched[9].diagnostics["bad_samples"][-1] > 0
    for r in batched[:4]:  # they adapted on the lanes
        assert r.diagnostics["u_abs_nm_h1_a0"][-1] > 0.05


def test_plants_failing_mid_run_on_lanes():
    sc = Scenario(duration_s=0.5, frequency_hz=20.0)
    runs = [{"plant": _plant(b, max_steps=40), "make": _never, "scenario": sc,
             "on_error": "return"} for b in np.linspace(600e6, 800e6, 7)]
    batched, alone, lb = _compare(runs)
    failed = [r.metadata["failed"] for r in batched]
    assert any(failed), "no plant failed: the case does not test the failure path"
    for r in batched:
        if r.metadata["failed"]:
            assert 0.05 < r.metadata["error_time_s"] < 0.5  # mid-run
    assert lb.fxlms.calls > 0 and lb.fxlms.failure == ""


def test_too_few_runs_run_alone():
    sc = Scenario(duration_s=0.4, frequency_hz=20.0)
    runs = [{"plant": _plant(b), "make": FxLMS, "scenario": sc} for b in (6e8, 7e8, 8e8)]
    _, _, lb = _compare(runs)
    assert lb.fxlms is not None and lb.fxlms.calls == 0


@pytest.mark.parametrize("n", [6])
def test_sweep_batch_records_equal_per_run(n):
    """A sweep's batched FxLMS task (acsr.sweep.run_batch: its closed loops on the lanes)
    records what run_one records for each run."""
    from acsr import sweep

    spec = sweep.load_spec({
        "sweep": {"name": "fl", "seed": 11, "samples": n},
        "parameters": {"bulk_modulus": {"distribution": "uniform", "low": "500 MPa",
                                        "high": "900 MPa"}},
        "scenario": {"frequency_hz": 20.0, "duration_s": 0.6},
        "controllers": {"names": ["fxlms"]}})
    got = {r["index"]: r for r in sweep.run_batch(spec.raw, list(range(n)))}
    for i in range(n):
        assert got[i]["metrics"] == sweep.run_one(spec.raw, i)["metrics"], i

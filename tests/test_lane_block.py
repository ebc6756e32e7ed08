"""Batched closed loops (issue 14, sweep throughput): many runs' block-stepped closed loops
advanced together on the lane kernel give each run's own results bit for bit.

``plants.LaneBlocks`` starts each plant at its own sample on the run's time base
(``plants._lane_block``), so a block equals ``ResonantEHA.advance_many(first_index=k)``
exactly; ``acsr.study.evaluate_many`` runs ``evaluate``'s code per run with those blocks,
so its metrics equal per-run ``evaluate``'s exactly (not to a tolerance). The plants are
the default plant with varied bulk modulus (the lane kernel's torque-mode, split-shaft
specialisation the other lane tests compile).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from acsr import study
from acsr.scenarios import Scenario
from plants import LaneBlocks

FS = 2000.0


def _plants(n: int, seed: int = 5) -> list:
    """``n`` proof-of-concept EHAs with bulk moduli drawn in 500-900 MPa (the sweeps')."""
    base = study.default_plant(20.0)
    p = base.params
    rng = np.random.default_rng(seed)
    out = []
    for b in rng.uniform(500e6, 900e6, n):
        params = replace(p, hydraulics=replace(p.hydraulics, bulk_modulus=float(b)))
        out.append(base.with_options(params=params))
    return out


def test_lane_blocks_from_own_first_samples_equal_advance_many_first_index():
    sc = Scenario(frequency_hz=20.0, duration_s=0.1)
    plants = _plants(5)
    dt = 1.0 / FS
    n = sc.n_samples(FS)
    t = np.arange(n) * dt
    ph, om = sc.phase(t), sc.interval_rates(t, dt)
    rng = np.random.default_rng(1)
    cmds = -1.0 + 0.5 * rng.standard_normal((len(plants), n))
    first = np.array([0, 37, 100, 150, 199])[:len(plants)]
    states = []
    for p, k0 in zip(plants, first):  # each plant's state at its first sample
        s = p.reset(sc)
        if k0:
            s, _ = p.advance_many(s, 0.0, dt, cmds[len(states), :k0], ph[:k0], om[:k0],
                                  sc.orders, sc.amplitudes, sc.phases)
        states.append(s)
    lb = LaneBlocks(0.0, dt, ph, om, sc.orders, sc.amplitudes, sc.phases)
    assert lb.why_not(plants) == ""
    y, out, status = lb.advance(plants, np.array(states), first, n, cmds)
    assert (status[:, 0] == 0).all()
    for j, (p, k0) in enumerate(zip(plants, first)):
        ref_s, ref_o = p.advance_many(states[j], 0.0, dt, cmds[j, k0:], ph[k0:], om[k0:],
                                      sc.orders, sc.amplitudes, sc.phases,
                                      first_index=int(k0))
        assert_array_equal(out[j, k0:], ref_o, err_msg=f"plant {j}")
        assert_array_equal(y[j], ref_s, err_msg=f"plant {j}")


def test_lane_blocks_refuse_what_the_lanes_cannot_run():
    sc = Scenario(frequency_hz=20.0, duration_s=0.01)
    dt = 1.0 / FS
    t = np.arange(sc.n_samples(FS)) * dt
    lb = LaneBlocks(0.0, dt, sc.phase(t), sc.interval_rates(t, dt), sc.orders,
                    sc.amplitudes, sc.phases)
    p = _plants(1)[0]
    assert "refeeding" in lb.why_not([p, p.with_options(circuit="refeeding")])
    assert lb.why_not([p, p.with_options(rtol=1e-7)]).startswith("plants[1] has rtol")
    with pytest.raises(ValueError, match="stop"):
        lb.advance([p], p.reset(sc)[None], np.array([0]), 0, np.zeros((1, 0)))


def test_evaluate_many_equals_per_run_evaluate(monkeypatch):
    """Six HHC runs (LANE_MIN_RUNS: one lane call per block) and a passive one: metrics
    and closed-loop records equal per-run evaluate's bit for bit, and the blocks did go
    through the lane kernel."""
    calls = []
    real = LaneBlocks.advance

    def counting(self, plants, *args, **kwargs):
        calls.append(len(plants))
        return real(self, plants, *args, **kwargs)

    monkeypatch.setattr(LaneBlocks, "advance", counting)
    nominal = study.default_plant(20.0)
    sc = Scenario(frequency_hz=20.0, duration_s=0.6, noise=0.01, seed=4)
    plants = _plants(study.LANE_MIN_RUNS)
    runs = [{"plant": p, "controller": "hhc", "scenario": replace(sc, seed=4 + j),
             "model_plant": nominal} for j, p in enumerate(plants)]
    runs.append({"plant": plants[0], "controller": None, "scenario": sc})
    many = study.evaluate_many(runs)
    assert calls and max(calls) == study.LANE_MIN_RUNS
    for j, (kw, got) in enumerate(zip(runs, many)):
        ref = study.evaluate(**kw)
        assert not isinstance(got, BaseException), got
        assert not ref.failed and not got.failed
        for name, v in ref.metrics.items():
            assert got.metrics[name] == v or (v != v and got.metrics[name] != got.metrics[name]), \
                (j, name)
        assert_array_equal(got.result["F_net"], ref.result["F_net"])
        assert_array_equal(got.result["command"], ref.result["command"])
        if kw["controller"] is not None:
            assert got.result.metadata["loop"] == "block"


def test_evaluate_many_returns_what_evaluate_raises():
    sc = Scenario(frequency_hz=20.0, duration_s=0.2)
    out = study.evaluate_many([{"plant": study.default_plant(20.0), "controller": "nope",
                                "scenario": sc},
                               {"plant": study.default_plant(20.0), "controller": "hhc",
                                "scenario": sc, "bogus_option": 1}])
    assert isinstance(out[0], ValueError) and "nope" in str(out[0])
    assert isinstance(out[1], ValueError) and "bogus_option" in str(out[1])


def test_sweep_batch_task_equals_per_run_records():
    """A sweep's batched task (two controllers on six plant samples: one passive reference
    per plant, the HHC loops on the lanes) records what run_one records for each run."""
    from acsr import sweep

    spec = sweep.load_spec({
        "sweep": {"name": "bt", "seed": 2, "samples": 6},
        "parameters": {"bulk_modulus": {"distribution": "uniform", "low": "500 MPa",
                                        "high": "900 MPa"}},
        "scenario": {"frequency_hz": 20.0, "duration_s": 0.6},
        "controllers": {"names": ["hhc", "passive"]}})
    tasks = sweep._tasks(spec, list(range(spec.n_runs)), 1, True)
    assert tasks == [[0, 6, 1, 7, 2, 8, 3, 9, 4, 10, 5, 11]]  # plant by plant
    got = {r["index"]: r for r in sweep.run_batch(spec.raw, tasks[0])}
    assert sorted(got) == list(range(12))
    for i in range(spec.n_runs):
        ref = sweep.run_one(spec.raw, i)
        assert got[i]["values"] == ref["values"]
        assert got[i]["metrics"] == ref["metrics"], i
        assert got[i]["batch_runs"] == 12 and not ref["metrics"]["failed"]

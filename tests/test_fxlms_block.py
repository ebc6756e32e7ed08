"""FxLMS's compiled closed loop (controllers.fxlms_block, acsr._fxlms_loop) equals the
per-sample loop bit for bit: every signal, diagnostic, event and the final state, on the
proof-of-concept EHA, clean and with noise, with each offset rule, with the torque
limits binding, with samples the screen rejects, across a watchdog fallback, and when
the plant fails mid-run; configurations it does not cover run per sample."""

import numpy as np
import pytest

from acsr import Scenario, simulate
from acsr.errors import SimulationError
from acsr.scenarios import Fault
from controllers import FxLMS, SecondaryPath, Supervisor
from tests.test_block_loop import _assert_same


@pytest.fixture(scope="module")
def plant():
    from acsr.study import default_plant

    return default_plant(20.0)


def _fxlms(least_unloaded, **kw):
    """FxLMS with ``Supervisor(least_unloaded=...)``."""
    ctl = FxLMS(**kw)
    ctl.supervisor = Supervisor(least_unloaded=least_unloaded)
    return ctl


def _pair(plant, make, scenario, **kw):
    fast = simulate(plant, make(), scenario, **kw)
    slow = simulate(plant, make(), scenario, block_stepping=False, **kw)
    assert fast.metadata["loop"] == "compiled"
    assert slow.metadata["loop"] == "per_sample"
    return fast, slow


def test_equals_per_sample_clean_and_with_noise(plant):
    for sc in (Scenario(duration_s=1.0, frequency_hz=20.0),
               Scenario(duration_s=1.0, frequency_hz=20.0, noise=20.0, seed=4)):
        fast, slow = _pair(plant, FxLMS, sc)
        _assert_same(fast, slow)
        # the weights adapted (and moved the command) in the compiled loop
        assert fast.diagnostics["u_abs_nm_h1_a0"][-1] > 0.05
        assert np.ptp(fast["command"]) > 0.1


@pytest.mark.parametrize("offset", ["managed", "fixed"])
def test_equals_per_sample_with_each_offset_rule(plant, offset):
    fast, slow = _pair(plant, lambda: FxLMS(offset=offset),
                       Scenario(duration_s=0.8, frequency_hz=20.0))
    _assert_same(fast, slow)


def test_equals_per_sample_with_the_limits_binding(plant):
    # a 2 N m motor cannot cancel the disturbance: the projection and the clip act
    fast, slow = _pair(plant, lambda: FxLMS(step_size=0.5),
                       Scenario(duration_s=1.0, frequency_hz=20.0), torque_limit_nm=2.0,
                       rms_torque_limit_nm=1.5)
    _assert_same(fast, slow)
    assert np.max(np.abs(fast["command"])) <= 2.0 + 1e-9
    assert fast.diagnostics["limit_active"].any()


def test_rejected_samples_and_fallback_go_through_step(plant):
    # a tight plausibility limit: the screen rejects samples mid-block (step() takes
    # them); a 110 deg phase error diverges into the watchdog's fallback (per sample
    # until re-engaged)
    def tight():
        c = FxLMS()
        c.supervisor = Supervisor(measurement_limit=1.02)
        return c

    fast, slow = _pair(plant, tight, Scenario(duration_s=0.8, frequency_hz=20.0, noise=50.0))
    _assert_same(fast, slow)
    assert fast.diagnostics["bad_samples"][-1] > 0

    def wrong():
        return FxLMS(secondary_path=SecondaryPath(phase_offset_deg=110.0), step_size=0.5)

    fast, slow = _pair(plant, wrong, Scenario(duration_s=3.0, frequency_hz=20.0))
    _assert_same(fast, slow)
    assert "fallback" in [e["event"] for e in fast.metadata["events"]]


def test_plant_failure_mid_run_is_reported_as_per_sample(plant):
    # too few integrator steps allowed: the plant fails at some sample; the compiled
    # loop hands it back and advance() raises the same error at the same sample
    from plants import ResonantEHA

    weak = ResonantEHA.proof_of_concept()  # a fresh instance (default_plant is shared)
    assert weak is not plant and weak is not getattr(plant, "wrapped", None)
    weak.max_steps = 40
    sc = Scenario(duration_s=0.5, frequency_hz=20.0)
    # the command rule's commands (Supervisor least_unloaded="never") drive this plant to
    # more than 40 steps in a sample mid-run (FxLMS's default rule stays below it)
    fast = simulate(weak, _fxlms("never"), sc, on_error="return")
    slow = simulate(weak, _fxlms("never"), sc, on_error="return", block_stepping=False)
    assert slow.metadata["failed"] and fast.metadata["failed"]
    assert fast.metadata["error"] == slow.metadata["error"]
    assert fast.metadata["error_time_s"] == slow.metadata["error_time_s"]
    assert 0.2 < fast.metadata["error_time_s"] < 0.45  # mid-run, inside a compiled block
    for k in slow.signals:
        assert np.array_equal(fast[k], slow[k], equal_nan=True), k
    with pytest.raises(SimulationError):
        simulate(weak, _fxlms("never"), sc)


def test_per_sample_where_it_does_not_apply(plant):
    clean = Scenario(duration_s=0.3, frequency_hz=20.0)
    assert simulate(plant, FxLMS(error="raw"), clean).metadata["loop"] == "per_sample"
    assert simulate(plant, FxLMS(secondary_path=SecondaryPath(identify="rls")),
                    clean).metadata["loop"] == "per_sample"
    faulty = Scenario(duration_s=0.3, frequency_hz=20.0,
                      faults=(Fault("sensor_bias", 0.1, 10.0, None, 0.2),))
    assert simulate(plant, FxLMS(), faulty).metadata["loop"] == "per_sample"

    class Wrapper:  # forwards sample_kernel but advances the plant its own way
        def __init__(self, inner):
            self.inner = inner

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def advance(self, *a):
            return self.inner.advance(*a)

    assert simulate(Wrapper(plant), FxLMS(), clean).metadata["loop"] == "per_sample"

    class Custom(FxLMS):  # an overridden per-sample method: stepped per sample
        def _adapt(self, t, phase, speed, y):
            super()._adapt(t, phase, speed, y)

    assert simulate(plant, Custom(), clean).metadata["loop"] == "per_sample"


def test_equals_per_sample_with_either_least_unloaded_branch():
    """At 25 Hz no scale of the harmonics keeps the shaft loaded at the start: the
    shaft rule's least-unloaded branch (FxLMS's default) and the command rule both run
    in the compiled loop as in step(), and the two branches command differently."""
    from acsr.study import default_plant

    p25 = default_plant(25.0)
    sc = Scenario(duration_s=1.0, frequency_hz=25.0)
    cmds = {}
    for mode in ("always", "never"):
        fast, slow = _pair(p25, lambda: _fxlms(mode), sc)
        _assert_same(fast, slow)
        cmds[mode] = fast["command"]
    assert np.max(np.abs(cmds["always"] - cmds["never"])) > 0.05


def test_one_compiled_call_per_revolution(plant, monkeypatch):
    """simulate calls the compiled loop once per revolution: a call returns at a
    revolution sample after its estimator step (code 3), the revolution update runs in
    Python, and the next call resumes that sample; no sample of a clean run is left to
    step(), and the run still equals the per-sample loop."""
    from controllers.fxlms_block import FxLMSBlockStepper

    calls = []
    real = FxLMSBlockStepper.run

    def counting(self, *args, **kwargs):
        out = real(self, *args, **kwargs)
        calls.append((out[0], out[1], kwargs.get("resume", False)))
        return out

    monkeypatch.setattr(FxLMSBlockStepper, "run", counting)
    fast, slow = _pair(plant, FxLMS, Scenario(duration_s=1.0, frequency_hz=20.0))
    _assert_same(fast, slow)
    revolutions = int(fast.diagnostics["revolutions"][-1] + 1e-9)
    assert revolutions >= 19  # 20 revolutions in 1 s at 20 Hz
    # every call but the last stops at a revolution (code 3) after work done, the next
    # one resumes it: one call per revolution, every sample done in the compiled loop
    assert all(code == 3 and done > 0 for done, code, _ in calls[:-1]), calls
    assert calls[-1][1] == 0 and not calls[0][2]
    assert all(resume for _, _, resume in calls[1:])
    assert len(calls) == revolutions + 1, (len(calls), revolutions)
    assert sum(done for done, _, _ in calls) == len(fast["command"])


def test_path_memo_changes_no_bit(plant, monkeypatch):
    """FxLMS keeps T_hat^H W and its step normaliser per path estimate
    (controllers.fxlms._PATH_MEMO, asked once per revolution): a run recomputing them at
    every revolution gives the same bits."""
    import controllers.fxlms as fx

    sc = Scenario(duration_s=1.0, frequency_hz=20.0, noise=5.0, seed=3)
    kept = simulate(plant, FxLMS(), sc)

    class Never:  # a memo that keeps nothing
        def get(self, key, compute):
            return compute()

    monkeypatch.setattr(fx, "_PATH_MEMO", Never())
    fresh = simulate(plant, FxLMS(), sc)
    _assert_same(kept, fresh)
    assert kept.metadata["loop"] == fresh.metadata["loop"] == "compiled"


def test_batched_sweep_task_equals_per_run_records():
    """A sweep's batched FxLMS task (six plant samples: passive references on the lane
    kernel, each closed loop compiled) records what run_one records for each run."""
    from acsr import sweep

    spec = sweep.load_spec({
        "sweep": {"name": "fb", "seed": 5, "samples": 6},
        "parameters": {"bulk_modulus": {"distribution": "uniform", "low": "500 MPa",
                                        "high": "900 MPa"}},
        "scenario": {"frequency_hz": 20.0, "duration_s": 0.6},
        "controllers": {"names": ["fxlms"]}})
    got = {r["index"]: r for r in sweep.run_batch(spec.raw, list(range(6)))}
    for i in range(6):
        ref = sweep.run_one(spec.raw, i)
        assert got[i]["metrics"] == ref["metrics"], i
        assert not ref["metrics"]["failed"]
        assert got[i]["metrics"]["fundamental_attenuation_db"] > 5.0  # it adapted

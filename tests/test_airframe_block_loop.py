"""The block-stepped closed loop on the nonlinear four-strut airframe (issue 13) equals the
per-sample loop bit for bit: the MIMO HHC and QPAllocator with their defaults (internal
command model, time-domain and phasor failure tests) and without them, on
``GearboxAirframe.aw101_scale("nonlinear")`` (four full ResonantEHAs) with hub loads at
orders 1-3, also when the screen rejects samples mid-block (4 of 7 blocks end early in
that test); configurations the stepper does not reproduce stay per sample."""

import numpy as np
import pytest

from acsr import simulate
from acsr.loop import controller_info
from controllers import HHC, QPAllocator
from plants import GearboxAirframe, hub_load_scenario
from tests.test_block_loop import _assert_same as _same_runs

FS = 1000.0
ORDERS = (1, 2, 3)


@pytest.fixture(scope="module")
def airframe():
    nl = GearboxAirframe.aw101_scale("nonlinear")
    hub = nl.hub_loads_aw101(ORDERS)
    peak = float(nl.controller_info_data()["torque_limit_nm"])
    # 0.35 s at 18 Hz: 6.3 revolutions, two passive, then updates every two revolutions
    # and the time-domain failure test over its four-revolution window
    sc = hub_load_scenario(hub, ORDERS, duration_s=0.35, offset_torque_nm=-peak / 6.0)
    return nl, sc


def _run(plant, controller, scenario, block):
    return simulate(plant, controller, scenario, sample_rate_hz=FS, harmonics=ORDERS,
                    block_stepping=block)


def _assert_same(a, b):
    _same_runs(a, b, skip_diag=("solve_time_ms",))  # the QP's wall-clock solve time


@pytest.mark.parametrize("make", [
    HHC,
    QPAllocator,
    lambda: HHC(command_model=None, failure_detector=None),
    lambda: QPAllocator(failure_detector=None),
], ids=["hhc", "qp", "hhc_no_model", "qp_model_no_detector"])
def test_block_stepped_airframe_equals_per_sample(airframe, make):
    nl, sc = airframe
    fast = _run(nl, make(), sc, True)
    slow = _run(nl, make(), sc, False)
    assert fast.metadata["loop"] == "block"
    assert slow.metadata["loop"] == "per_sample"
    assert fast.diagnostics["n_updates"][-1] >= 2  # the revolution updates took place
    assert np.abs(fast["command"]).max() > 0.0
    _assert_same(fast, slow)


def test_phasor_detector_without_command_model_stays_per_sample(airframe):
    """Without the command model the phasor failure test filters the held command every
    sample (a second estimator): not reproduced by the stepper, so stepped per sample."""
    nl, sc = airframe
    c = HHC(command_model=None)
    c.reset(controller_info(nl, sc, FS, ORDERS))
    assert c.block_stepper() is None


def test_block_advance_only_for_the_nonlinear_airframe(airframe):
    nl, _ = airframe
    assert nl.block_advance is True
    assert GearboxAirframe.aw101_scale("linear").block_advance is False
    state = nl.reset(airframe[1])
    with pytest.raises(ValueError, match="first_index"):
        nl.advance_many(state, 0.0, 1.0 / FS, np.zeros((1, 4)), np.zeros(1),
                        np.full(1, 2 * np.pi * 18.0), np.ones(1), np.zeros(1), np.zeros(1),
                        first_index=-1)


def test_rejected_samples_mid_block_keep_the_command_model_in_step(airframe):
    """A tight plausibility limit and sensor noise: after the passive start the screen
    rejects samples mid-block; the block hands them to step() with the command model at
    the state after the consumed samples, and the time-domain failure test fed those
    samples alone."""
    from controllers import Supervisor

    nl, sc0 = airframe
    sc = hub_load_scenario(nl.hub_loads_aw101(ORDERS), ORDERS, duration_s=sc0.duration_s,
                           offset_torque_nm=sc0.offset_torque_nm, noise=0.05, seed=3)

    def make():
        c = HHC()
        c.supervisor = Supervisor(measurement_limit=1.02)
        return c

    fast = _run(nl, make(), sc, True)
    slow = _run(nl, make(), sc, False)
    assert fast.metadata["loop"] == "block"
    assert fast.diagnostics["bad_samples"][-1] > 0
    _assert_same(fast, slow)

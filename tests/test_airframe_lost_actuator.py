"""A lost (unpowered) EHA's strut "runs free" (thesis §1.1): its model, and the
controllers' switch to it at the loss (issue 13, airframe_failure)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import SecondaryPath
from controllers._harmonic import synthesise
from controllers._mimo import CommandResponseModel
from controllers.hhc import _harmonic_state
from plants import GearboxAirframe

F = np.array([18.0, 36.0, 54.0])


@pytest.fixture(scope="module")
def models():
    intact = GearboxAirframe.aw101_scale("linearised", other_path=True)
    return intact, intact.with_lost_actuators([1])


def test_runs_free_decouples_the_lost_rotor(models):
    intact, lost = models
    assert lost.actuators == ("linearised", "runs_free", "linearised", "linearised")
    H = intact.hub_loads_aw101(orders=(1, 2, 3))
    i = list(intact.output_names).index("omega_m_2")
    # the intact model's rotor turns with the strut (33 rad/s at 18 Hz); running free its
    # motor is out of the shaft's dead band and does not turn (as measured on the
    # nonlinear airframe with strut 2 unpowered: its speed phasors are 0)
    assert abs(intact.disturbance_response(F, H)[0, i]) > 10.0
    assert np.all(np.abs(lost.disturbance_response(F, H)[:, i]) < 1e-9)
    # an unpowered motor: its command has no effect
    T = lost.secondary_path(F)
    assert np.all(np.abs(T[:, :, 1]) == 0.0)
    # the working columns change with the lost strut's impedance (> 10 % each order)
    T0 = intact.secondary_path(F)
    live = [0, 2, 3]
    for k in range(3):
        rel = np.linalg.norm(T[k][:, live] - T0[k][:, live]) / np.linalg.norm(T0[k][:, live])
        assert rel > 0.1


def test_lost_actuator_model_without_free_play_is_the_model():
    lin = GearboxAirframe.aw101_scale("linear")
    assert lin.with_lost_actuators([2]) is lin
    assert lin.controller_info_data()["lost_actuator_model"]((2,)) == {}
    nl = GearboxAirframe.aw101_scale("nonlinear")
    m = nl.with_lost_actuators([0])  # a linear model: the others linearised
    assert m.actuators == ("runs_free", "linearised", "linearised", "linearised")
    with pytest.raises(ValueError, match="actuator 4"):
        lin.with_lost_actuators([4])


def test_model_swap_keeps_the_internal_model_in_steady_state(models):
    """The old internal model's state with its harmonic steady state exchanged for the
    new model's is the new model's own steady state (same command, 1e-6)."""
    intact, lost = models
    pd = lost.controller_info_data()
    cms = [CommandResponseModel(m.linear_model(), pd["input_names"], pd["sensor_names"],
                                1000.0) for m in (intact, lost)]
    orders = np.array([1.0, 2.0, 3.0])
    rng = np.random.default_rng(3)
    u = rng.normal(size=(3, 4)) + 1j * rng.normal(size=(3, 4))
    u[:, 1] = 0.0
    off = np.array([-3.0, 0.0, -3.2, -3.4])
    dph = 2 * math.pi * 18.0 / 1000.0
    n = 30000  # 30 s: the 2 % modes settled
    for j in range(n):
        c = synthesise(off, u, 0.3 + j * dph, orders)
        for cm in cms:
            cm.hold(c)
    old, new = cms
    phase = 0.3 + n * dph
    x = old.x - _harmonic_state(old, u, orders, phase, dph) + _harmonic_state(new, u, orders,
                                                                               phase, dph)
    y, y_ref = new.C @ x, new.C @ new.x
    assert np.max(np.abs(y - y_ref)) <= 1e-6 * np.max(np.abs(y_ref))


def test_secondary_path_use_model_for_the_run():
    from acsr.protocols import ControllerInfo

    info = ControllerInfo(sample_rate_hz=2000.0, harmonics=(1, 2, 3),
                          nominal_frequency_hz=20.0, seed=3)
    sp = SecondaryPath(lambda f: np.full((len(f), 1, 1), 2.0 + 0j))
    sp.reset(info)
    assert sp.use_model(lambda f: np.full((len(f), 1, 1), 5.0 + 0j))
    assert np.allclose(sp.true_matrix(None), 5.0)
    sp.reset(info)  # the next run starts from the configured model
    assert np.allclose(sp.true_matrix(None), 2.0)
    arr = SecondaryPath(np.ones((3, 1, 1), complex))
    arr.reset(info)
    assert not arr.use_model(lambda f: np.ones((len(f), 1, 1), complex))
    assert not sp.use_model(None)


def test_probe_recovers_the_model_t_on_the_linear_plant():
    """The post-failure T measurement (experiments._failure_t_probe) on the linearised
    airframe, whose model is exact: one column, order 1, within 1 %; the responses to
    ``delta`` and ``i delta`` agree (complex-linear) to 1e-3."""
    from experiments._failure_t_probe import model_errors, probe

    p = probe("linearised", 0.1, 120.0, actuators=[0], orders=[0])
    acc = list(range(8))
    T, M = p["T_re"][0][acc, 0], p["T_model"][0][acc, 0]
    assert np.linalg.norm(T - M) <= 0.01 * np.linalg.norm(M)
    e = model_errors(p)
    assert e["widely_linear_ratio"][0] <= 1e-3
    assert e["model"][0] <= 0.01


def test_qp_takes_the_runs_free_model_after_a_loss_on_the_nonlinear_airframe():
    """aw101_scale("nonlinear"), strut 2 unpowered at revolution 24 of 60: the QP finds
    the loss and switches to the post-failure model; over the last 10 revolutions it
    keeps 9.3 dB at the fundamental (measured 9.28; with the intact model's T after the
    loss 6.38 dB, the behaviour before the switch), within every limit and with no
    shaft reversal (the intact model's T leaves the failed rotor rattling in its free
    play)."""
    from acsr.scenarios import Fault
    from controllers import QPAllocator
    from experiments._failure_t_probe import _IntactModelQP
    from experiments.airframe_control import (
        airframe_scenario,
        make_airframe,
        measure,
        per_revolution_fundamental,
        run_loop,
        weighted_harmonics,
    )

    af, plant = make_airframe("nonlinear")
    pdata = plant.controller_info_data()
    w = np.asarray(pdata["sensor_weights"])[:plant.n_accelerometers]
    revs, fs = 60.0, 1000.0
    passive = run_loop(plant, None, airframe_scenario(af, 1.0, revs), fs)
    p_h = weighted_harmonics(passive, w)
    p_rev = float(per_revolution_fundamental(passive, w).mean())
    sc = airframe_scenario(af, 1.0, revs, faults=(Fault("actuator_gain", 24 / 18.0, 0.0, 1),))
    out = {}
    for name, c in (("new", QPAllocator()), ("intact", _IntactModelQP())):
        out[name] = (c, measure(run_loop(plant, c, sc, fs), p_h, p_rev, w, pdata, fs))
    c, m = out["new"]
    assert list(np.flatnonzero(~c.alive)) == [1] and c.loss_model_used
    assert not out["intact"][0].loss_model_used
    assert m["acceleration_reduction_db"] >= 8.5
    assert m["acceleration_reduction_db"] >= out["intact"][1]["acceleration_reduction_db"] + 2.0
    assert m["peak_torque_nm"] <= pdata["torque_limit_nm"]
    assert m["rms_torque_nm"] <= 1.02 * pdata["rms_torque_limit_nm"]
    assert m["max_power_w"] <= pdata["power_limit_w"]
    assert m["max_stroke_m"] <= pdata["stroke_limit_m"]
    assert m["shaft_torque_reversals"] == 0

"""ResonantEHA.to_nlsys(): the nonlinear plant as a python-control NonlinearIOSystem."""

import control as ct
import numpy as np
import pytest

from acsr import Scenario, simulate
from acsr.loop import run_open_loop
from plants import ResonantEHA

IVP = {"solve_ivp_method": "DOP853",
       "solve_ivp_kwargs": {"rtol": 1e-8, "atol": 1e-9, "max_step": 5e-4}}


@pytest.fixture(scope="module")
def plant():
    return ResonantEHA.proof_of_concept()


def test_open_loop_matches_the_compiled_integrator(plant):
    """Same input (the scenario's drive, T = -1 N m held) through solve_ivp on the
    wrapped right-hand side and through the plant's own integrator: F_net within 2e-3 of
    its range (measured 4.6e-4 over 0.25 s when written: the two integrators' tolerances,
    1e-8 here and 1e-6 in the plant, with the kinks located only by the plant's)."""
    sc = Scenario(frequency_hz=20.0, duration_s=0.03)
    sys = plant.to_nlsys(sc)
    assert isinstance(sys, ct.NonlinearIOSystem)
    assert sys.input_labels == ["T"] and "F_net" in sys.output_labels
    ref = run_open_loop(plant, sc)
    x0 = plant.reset(sc)[:sys.nstates]
    r = ct.input_output_response(sys, ref.time, -1.0, x0, **IVP)
    F = r.outputs[sys.output_labels.index("F_net")]
    Fr = ref["F_net"].reshape(-1)
    assert np.max(np.abs(F - Fr)) < 2e-3 * np.ptp(Fr)
    # without a scenario the piston motion is an input
    free = plant.to_nlsys()
    assert free.input_labels == ["T", "x", "x_dot"]


class _Proportional:
    """T = offset + k F_net, sampled (the acsr loop's controller protocol)."""

    def __init__(self, k):
        self.k = k

    def reset(self, info):
        self.offset = info.offset_torque_nm

    def step(self, t, phase, speed, y):
        return np.array([self.offset + self.k * y[0]])

    def diagnostics(self):
        return {}


def test_interconnected_feedback_matches_the_sampled_loop(plant):
    """ct.interconnect of the plant with a static feedback T = -1 + k F_net, against
    acsr.simulate with the same law sampled at 2 kHz: F_net within 3 % of its range
    (measured 1.7 % when written, against 0.05 % open loop: the sampled loop holds the
    torque for 0.5 ms, the continuous one does not, so the two loops differ by that
    delay, not by an error)."""
    k = -1e-4  # N m per N: ~0.1 N m of torque at the passive force
    sc = Scenario(frequency_hz=20.0, duration_s=0.03)
    eha = plant.to_nlsys(sc, name="eha")
    fb = ct.nlsys(None, lambda t, x, u, p: np.array([u[1] + k * u[0]]),
                  inputs=["F_net", "T0"], outputs=["T"], name="feedback")
    loop = ct.interconnect([eha, fb], inplist=["feedback.T0"], inputs=["T0"],
                           outlist=["eha.F_net", "eha.torque"], outputs=["F_net", "torque"],
                           check_unused=False,
                           connections=[["eha.T", "feedback.T"],
                                        ["feedback.F_net", "eha.F_net"]])
    ref = simulate(plant, _Proportional(k), sc)
    x0 = plant.reset(sc)[:eha.nstates]
    r = ct.input_output_response(loop, ref.time, -1.0, x0, **IVP)
    Fr = ref["F_net"].reshape(-1)
    err = np.max(np.abs(r.outputs[0] - Fr)) / np.ptp(Fr)
    assert err < 3e-2
    # the feedback did act: the torque is not the offset
    assert np.ptp(r.outputs[1]) > 0.05

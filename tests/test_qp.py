"""QPAllocator: DPP problem, constraints at every update, non-reversing shaft torque,
solver-failure fallback, speed-independent checks (no timing asserted)."""

import numpy as np
import pytest

from acsr.loop import simulate
from acsr.scenarios import Scenario
from controllers import QPAllocator, SecondaryPath, simulate_quasi_static
from plants import LinearPlant, SingleDOF

T5 = np.array([3000 - 300j, 1800 - 17000j, -1800 - 300j, -800 - 70j, -450 - 30j])
D5 = np.array([1500 + 200j, 2600j, 500.0, 280.0, 130.0])
TOL = 1e-6  # interior-point solver tolerance on the constraints [N m]


@pytest.mark.parametrize("backend", ["cvxpy", "clarabel"])
def test_problem_is_dpp_and_converges_quasi_static(backend):
    c = QPAllocator(backend=backend)
    out = simulate_quasi_static(c, T5, D5, revolutions=40)
    if backend == "cvxpy":
        assert c.problem.is_dpp()
    res = out["residual"]
    assert 10 * np.log10(res[-1] / res[0]) < -60.0
    assert all(log["status"] == "optimal" for log in c.update_log)


def test_constraints_hold_at_every_update_when_saturated():
    # a disturbance 5x larger than the actuator can cancel: limits must bind
    c = QPAllocator(shaft_model="command")
    out = simulate_quasi_static(c, T5, 5 * D5, revolutions=40)
    assert len(c.update_log) >= 15
    prev = None
    for log in c.update_log:
        assert log["peak_nm"][0] <= 6.0 + TOL
        assert log["rms_nm"][0] <= 2.1 + TOL
        if prev is not None:
            assert np.all(np.abs(log["u"] - prev["u"]) <= c.change_limit_nm + TOL)
            assert abs(log["mean_nm"][0] - prev["mean_nm"][0]) <= c.mean_change_limit_nm + TOL
        # shaft = command here: -mean - sum |u_k| >= margin once the slack is zero
        if log["shaft_slack_nm"] < 1e-7:
            margin = -log["mean_nm"][0] - np.abs(log["u"][:, 0]).sum()
            assert margin >= c.shaft_margin_nm - 1e-5
        prev = log
    cmd = out["command"][:, 0]
    assert np.all(np.isfinite(cmd)) and np.max(np.abs(cmd)) <= 6.0 + TOL
    # the command itself never reverses (shaft model "command") after the first update
    first = int(round(c.update_log[0]["t"] * 2000)) + 1
    assert np.all(cmd[first:] < 0.0)


def test_without_non_reversing_mean_is_the_fixed_offset():
    c = QPAllocator(non_reversing=False)
    simulate_quasi_static(c, T5, D5, revolutions=20)
    assert all(np.allclose(log["mean_nm"], -1.0) for log in c.update_log)


@pytest.mark.parametrize("backend", ["cvxpy", "clarabel"])
def test_solver_failure_falls_back_to_last_command(monkeypatch, backend):
    import cvxpy as cp

    c = QPAllocator(backend=backend)
    simulate_quasi_static(c, T5, D5, revolutions=12)
    u_before = c.u.copy()

    def fail(*a, **k):
        raise cp.error.SolverError("forced")

    monkeypatch.setattr(c.problem, "solve", fail)
    c._update(0.0, 2 * np.pi * 20, c.estimator.phasors())
    d = c.diagnostics()
    assert d["solver_ok"] == 0.0 and d["n_solver_failures"] == 1
    assert c.update_log[-1]["fallback"] and "error" in c.solver_status
    np.testing.assert_allclose(c.u, u_before)


def test_linear_plant_shaft_torque_never_reverses_with_optimised_mean():
    plant = LinearPlant(SingleDOF.table_6_1())
    sc = Scenario(duration_s=2.0)
    passive = simulate(plant, None, sc).harmonics("F_net")
    c = QPAllocator()
    res = simulate(plant, c, sc)
    assert c.shaft_model_used == "model"
    att = 20 * np.log10(passive.amplitude / res.harmonics("F_net").amplitude)
    assert np.all(att > 40.0), att
    # pump-shaft torque = command + I theta'' (sign convention of plants.linear, eq 4.10)
    inertia = plant.model.inertia
    alpha = np.gradient(res["omega_m"], 1 / 2000.0)
    tau = res["command"][:, 0] + inertia * alpha
    first = int(round(c.update_log[3]["t"] * 2000))
    assert np.max(tau[first:]) < 0.0  # never reverses once the constraint is active
    means = [log["mean_nm"][0] for log in c.update_log]
    assert -6.0 < means[-1] < -0.2  # a decision variable, not the fixed -1 N m


def test_bad_arguments():
    with pytest.raises(ValueError, match="shaft_model"):
        QPAllocator(shaft_model="magic")
    with pytest.raises(ValueError, match="change_limit_nm"):
        QPAllocator(change_limit_nm=0.0)
    c = QPAllocator(shaft_model="model", secondary_path=SecondaryPath(T5))
    with pytest.raises(ValueError, match="plant_data"):
        simulate_quasi_static(c, T5, D5, revolutions=1)

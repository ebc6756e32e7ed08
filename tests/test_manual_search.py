"""controllers.ManualSearch and manual_search: the Section 6.2 grid search.

The toy plant (tests/_toy.py) is linear, so the torque that cancels the fundamental is
known in closed form: F = H X + G T  =>  T* = -H X / G (phasors, sine convention).
"""

import math

import numpy as np
import pytest

from acsr import Scenario, simulate
from controllers.manual_search import ManualSearch, SearchSettings, manual_search, search_procedure
from tests._toy import ToyPlant


def _optimum(plant, f=20.0, x=0.18e-3):
    h = plant.passive_response(f)
    g = plant.controller_info_data()["secondary_path"](np.array([f]))[0, 0, 0]
    t = -h * x / g
    return abs(t), math.degrees(np.angle(t))


def _wrap(deg):
    return (deg + 180.0) % 360.0 - 180.0


def test_grid_procedure_on_a_known_bowl():
    # objective |T - T*| on the grid; T* = 0.61 N m at -123 deg: the nearest grid point
    # is (0.56 N m, -125 deg); coordinate descent must reach a grid neighbour of T*
    s = SearchSettings()
    target = 0.61 * np.exp(1j * math.radians(-123.0))
    gen = search_procedure(s, 5.0)
    ij = next(gen)
    calls = 0
    try:
        while True:
            calls += 1
            z = s.magnitude(ij[0]) * np.exp(1j * s.phase_rad(ij[1]))
            ij = gen.send(abs(z - target))
    except StopIteration as stop:
        i, j, v = stop.value
    assert math.isclose(s.magnitude(i), 0.56)
    assert math.isclose(math.degrees(s.phase_rad(j)), -125.0)
    assert calls < 45  # a person's number of trials, not the 36 x 72 full grid


def test_settings_validation():
    with pytest.raises(ValueError, match="phase_step_deg"):
        SearchSettings(phase_step_deg=7.0)
    with pytest.raises(ValueError, match="coarse_phase_step_deg"):
        SearchSettings(coarse_phase_step_deg=12.0)
    with pytest.raises(ValueError, match="settle_revolutions"):
        SearchSettings(settle_revolutions=0)
    with pytest.raises(ValueError, match="objective"):
        SearchSettings(objective="peak")


@pytest.mark.slow
def test_offline_and_controller_agree_and_find_the_analytic_optimum():
    plant = ToyPlant(gain=5.0, torque_lag_s=0.002, many=True)
    m_star, p_star = _optimum(plant)
    settings = SearchSettings(settle_revolutions=8, measure_revolutions=4)
    outcome, _, t_end = manual_search(plant, Scenario(), settings)
    assert abs(outcome.magnitude_nm - m_star) <= 0.14
    assert abs(_wrap(outcome.phase_deg - p_star)) <= 5.0
    assert outcome.value < 0.1 * outcome.passive_value
    assert math.isclose(outcome.plant_seconds, t_end)
    # trial time: warm-up 10 rev + (8 + 4) rev per trial at 20 Hz
    assert math.isclose(t_end, (10 + 12 * len(outcome.trials)) / 20.0, rel_tol=1e-9)

    controller = ManualSearch(settings)
    r = simulate(ToyPlant(gain=5.0, torque_lag_s=0.002), controller,
                 Scenario(duration_s=t_end + 0.3))
    got = controller.outcome
    assert [(t.magnitude_nm, t.phase_deg) for t in got.trials] == \
        [(t.magnitude_nm, t.phase_deg) for t in outcome.trials]
    np.testing.assert_allclose([t.value for t in got.trials],
                               [t.value for t in outcome.trials], rtol=1e-3, atol=1e-3)
    assert (got.magnitude_nm, got.phase_deg) == (outcome.magnitude_nm, outcome.phase_deg)
    assert r.diagnostics["searching"][-1] == 0
    assert r.diagnostics["trials"][-1] == len(outcome.trials)
    # holding the best: the dynamic torque has the grid magnitude and phase
    h = r.harmonics("command", n=1, last_revolutions=5)
    assert math.isclose(h.amplitude[0, 0], got.magnitude_nm, rel_tol=1e-3)
    dt_phase = math.degrees(2 * math.pi * 20 / 2000.0 / 2)  # command recorded at interval end
    assert abs(_wrap(math.degrees(h.phase[0, 0]) + dt_phase - got.phase_deg)) < 0.05
    assert np.max(np.abs(r["command"])) <= 6.0


def test_magnitude_grid_respects_the_torque_limit():
    s = SearchSettings(initial_magnitude_nm=20.0)
    gen = search_procedure(s, 6.0 - 1.0)
    i, _ = next(gen)
    assert s.magnitude(i) <= 5.0
    with pytest.raises(ValueError, match="torque limit"):
        manual_search(ToyPlant(), Scenario(offset_torque_nm=-1.0),
                      SearchSettings(max_magnitude_nm=5.5))


@pytest.mark.slow
def test_quick_manual_search_experiment(tmp_path):
    import json

    from experiments import manual_search as exp

    assert exp.main(["--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    d = json.loads((tmp_path / "manual_search" / "summary.json").read_text())
    for key in ("torque_nm_10hz", "torque_nm_20hz", "phase_deg_20hz",
                "fundamental_reduction_db_20hz", "rms_ratio_vs_baseline_20hz", "trials",
                "plant_seconds_simulated", "by_frequency", "deviations"):
        assert key in d
    # the answers lie on the Section 6.2 grid
    for key in ("torque_nm_10hz", "torque_nm_20hz"):
        assert abs(d[key] / 0.14 - round(d[key] / 0.14)) < 1e-9
    assert abs(d["phase_deg_20hz"] / 5.0 - round(d["phase_deg_20hz"] / 5.0)) < 1e-9
    # Table 6.2: more torque is needed at 10 Hz than at 20 Hz (1.04 vs 0.64 N m simulated)
    assert d["torque_nm_10hz"] > d["torque_nm_20hz"]
    # Section 6.3: near-complete cancellation of the fundamental against the baseline
    assert d["fundamental_reduction_db_20hz"] > 12.0
    # the controller inside the loop runs the same procedure to the same answer
    assert d["closed_loop_controller_20hz"]["agrees_with_offline"]
    assert (tmp_path / "manual_search" / "fig_6_15_active.png").exists()


def test_holds_the_offset_alone_when_no_trial_beats_the_passive_device():
    # gain 0: the torque cannot change the force, so no trial can beat the passive reading
    settings = SearchSettings(settle_revolutions=3, measure_revolutions=2, max_rounds=1)
    plant = ToyPlant(gain=0.0, damping_ratio=0.5, many=True)
    outcome, _, t_end = manual_search(plant, Scenario(), settings)
    assert not outcome.improved and outcome.magnitude_nm == 0.0
    assert outcome.value == outcome.passive_value
    controller = ManualSearch(settings)
    r = simulate(ToyPlant(gain=0.0, damping_ratio=0.5), controller,
                 Scenario(duration_s=t_end + 0.2))
    assert not controller.outcome.improved
    np.testing.assert_allclose(r["command"][-50:], -1.0)  # offset only


def test_frictionless_active_torque_section_6_3():
    # Section 6.3: "the 1.15 Nm that would be required from a frictionless leak free active
    # EHA pushing 0.18 mm against a 14.6 kN/mm spring with the experimental pump and
    # hydraulic cylinder" (1.52 cm^3/rev, 550 mm^2, Table 5.2): (D/A) k X = 1.156 N m
    from acsr.params import EHAParams
    from experiments.manual_search import frictionless_active_torque_nm

    assert math.isclose(frictionless_active_torque_nm(EHAParams.table_5_2()), 1.15, rel_tol=0.01)

"""HHC on the quasi-static harmonic plant (convergence, phase boundary, identification,
divergence fallback) and on the linear proof-of-concept plant."""

import math

import numpy as np
import pytest

from acsr.loop import simulate
from acsr.scenarios import Scenario
from controllers import HHC, SecondaryPath, Supervisor, simulate_quasi_static
from plants import LinearPlant, SingleDOF

T5 = np.array([3000 - 300j, 1800 - 17000j, -1800 - 300j, -800 - 70j, -450 - 30j])
D5 = np.array([1500 + 200j, 2600j, 500.0, 280.0, 130.0])


def _db(res, i):
    return 10 * np.log10(res[i] / res[0])


def test_converges_to_60_db_noise_free_exact_path():
    c = HHC()
    out = simulate_quasi_static(c, T5, D5, revolutions=30)
    # a = 0.5 every 2 revolutions: -6 dB per update, 60 dB after ~10 updates
    assert _db(out["residual"], -1) < -60.0
    assert c.n_updates >= 10 and not c.fallback


@pytest.mark.parametrize("phase, converges", [(80.0, True), (-80.0, True),
                                              (100.0, False), (-100.0, False)])
def test_90_degree_boundary_small_relaxation(phase, converges):
    # relaxation 0.2: quasi-static limit arccos(0.1) = 84.3 deg, near the 90 deg of theory;
    # 4 revolutions per update so that the estimator (1 rev time constant) has settled
    # fixed offset: the law itself, before the (managed) torque limits bind and change it
    c = HHC(relaxation=0.2, update_revolutions=4, offset="fixed",
            secondary_path=SecondaryPath(phase_offset_deg=phase))
    c.supervisor = Supervisor(reengage=False)  # the law's own boundary: no re-engagement
    out = simulate_quasi_static(c, T5, D5, revolutions=120)
    if converges:
        # |1 - 0.2 e^{i 80 deg}| = 0.985 per update, 29 updates: -3.8 dB
        assert _db(out["residual"], -1) < -2.5
        assert not c.fallback
    else:
        assert c.fallback


def test_relaxation_sets_the_phase_limit():
    # 1 - a e^{iD} has modulus 1 at cos D = a / 2 (a = 0.5: 75.5 deg); bracket it
    assert HHC().stability_phase_limit_deg == pytest.approx(math.degrees(math.acos(0.25)))
    # (4 revolutions per update: the estimator has settled; with 2 its lag lowers the limit)
    ok = HHC(update_revolutions=4, offset="fixed",
             secondary_path=SecondaryPath(phase_offset_deg=72.0))
    bad = HHC(update_revolutions=4, offset="fixed",
              secondary_path=SecondaryPath(phase_offset_deg=79.0))
    bad.supervisor = Supervisor(reengage=False)
    r_ok = simulate_quasi_static(ok, T5, D5, revolutions=100)["residual"]
    simulate_quasi_static(bad, T5, D5, revolutions=100)
    assert r_ok[-1] < r_ok[0] and not ok.fallback
    assert bad.fallback


def test_identified_path_without_model():
    from acsr.protocols import ControllerInfo
    from controllers import zoh_factor

    sp = SecondaryPath(identify="rls", probe_nm=0.003)
    c = HHC(secondary_path=sp)
    # no model at all: the info carries none; 1 N measurement noise
    info = ControllerInfo(sample_rate_hz=2000.0, harmonics=(1, 2, 3, 4, 5), seed=1)
    out = simulate_quasi_static(c, T5, D5, revolutions=60, info=info, noise=1.0)
    # the probe itself sets the floor: sum_k |T_k 0.003|^2 / sum |D_k|^2 = -41 dB;
    # closed-loop identification with estimator lag leaves it within 10 dB of that
    assert _db(out["residual"], -1) < -30.0
    # the identified path is the sampled one (hold included)
    T_sampled = T5 * zoh_factor(20.0 * np.arange(1, 6), 2000.0)
    np.testing.assert_allclose(sp.matrix(None)[:, 0, 0], T_sampled, rtol=0.02)


def test_divergence_detected_and_offset_only_fallback():
    c = HHC(offset="fixed", secondary_path=SecondaryPath(phase_offset_deg=150.0))
    c.supervisor = Supervisor(reengage=False)
    out = simulate_quasi_static(c, T5, D5, revolutions=40)
    assert c.fallback
    d = c.diagnostics()
    assert d["fallback"] is True and d["u_abs_nm_h1_a0"] == 0.0
    assert np.allclose(out["command"][-100:], -1.0)
    assert np.all(np.isfinite(out["command"]))


def test_divergence_then_reidentification_and_re_engagement():
    # the same 150 deg error with the default supervisor: fallback, probe
    # re-identification of all five harmonics, adaptation again, well below passive
    c = HHC(offset="fixed", secondary_path=SecondaryPath(phase_offset_deg=150.0))
    c.supervisor = Supervisor(method="probe")
    out = simulate_quasi_static(c, T5, D5, revolutions=60)
    ev = [e["event"] for e in c.events()]
    assert ev[:4] == ["fallback", "reidentification_start", "secondary_path_reidentified",
                      "re_engaged"]
    moved = np.asarray(c.events()[2]["phase_change_deg"])
    np.testing.assert_allclose(moved, -150.0, atol=5.0)
    assert not c.fallback and _db(out["residual"], -1) < -20.0


def test_convergence_factor_exact_is_one_minus_a():
    c = HHC(relaxation=0.3)
    simulate_quasi_static(c, T5, D5, revolutions=1)
    T = c.model_matrix(None)
    np.testing.assert_allclose(c.convergence_factor(T), 0.7, rtol=1e-9)


def test_on_linear_plant_with_noise():
    plant = LinearPlant(SingleDOF.table_6_1())
    sc = Scenario(duration_s=2.0, noise=10.0, seed=4)
    passive = simulate(plant, None, Scenario(duration_s=2.0)).harmonics("F_net")
    res = simulate(plant, HHC(), sc)
    h = res.harmonics("F_net")
    att = 20 * np.log10(passive.amplitude / h.amplitude)
    assert np.all(att > 30.0), att

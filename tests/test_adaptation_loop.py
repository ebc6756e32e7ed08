"""The HHC / FxLMS adaptation loops as python-control systems (controllers.adaptation_loop)."""

import math

import control as ct
import numpy as np
import pytest

from acsr import Scenario, simulate
from acsr import metrics as M
from controllers import HHC, FxLMS, SecondaryPath
from plants import LinearPlant, SingleDOF


@pytest.fixture(scope="module")
def plant():
    return LinearPlant(SingleDOF.table_6_1())


def test_ideal_estimator_limits_match_the_docstrings(plant):
    """The loops reduce to the controllers' documented quasi-static bounds: FxLMS's
    estimator-lag loop tau s^2 + s + alpha e^{iD} tolerates 76.3 deg (experiments.robustness
    theory); HHC's phase margin lies below arccos(a/2) = 75.5 deg (its estimator lag)."""
    from experiments.robustness import theory

    lf = FxLMS().adaptation_loop(1, plant, 16.0)
    assert lf.phase_margin_deg == pytest.approx(theory()["fxlms_estimator_lag_deg"], abs=0.5)
    lh = HHC().adaptation_loop(1, plant, 16.0)
    assert 55.0 < lh.phase_margin_deg < math.degrees(math.acos(0.25))
    # python-control agrees on the phase margin and the loops are discrete
    assert ct.stability_margins(HHC().loop_system(1, plant, 16.0))[1] == pytest.approx(
        lh.phase_margin_deg, abs=1e-3)
    assert lh.open_loop.dt == pytest.approx(2 / 16.0) and lf.open_loop.dt == 1 / 2000.0
    # the closed loop's poles are the complex loop's (pairs) and set the factor
    rho = np.abs(ct.poles(lh.closed_loop)).max() ** 0.5  # two revolutions per update
    assert rho == pytest.approx(lh.convergence_factor_per_revolution, rel=1e-9)


def test_phase_error_moves_the_margin_not_the_open_loop(plant):
    l0 = HHC().adaptation_loop(1, plant, 16.0)
    l45 = HHC(secondary_path=SecondaryPath(phase_offset_deg=45.0)).adaptation_loop(1, plant, 16.0)
    assert l45.phase_error_deg == pytest.approx(-45.0, abs=1e-9)  # T / T_hat = e^{-iD}
    assert l45.phase_margin_deg == pytest.approx(l0.phase_margin_deg, abs=1e-9)
    assert l45.phase_error_margin_deg == pytest.approx(l0.phase_margin_deg - 45.0, abs=1e-9)
    assert l45.convergence_factor_per_revolution > l0.convergence_factor_per_revolution
    # beyond the margin the closed loop is unstable
    lbad = HHC(secondary_path=SecondaryPath(phase_offset_deg=l0.phase_margin_deg + 3.0)
               ).adaptation_loop(1, plant, 16.0)
    assert lbad.convergence_factor_per_revolution > 1.0
    with pytest.raises(ValueError, match="harmonic"):
        HHC().adaptation_loop(7, plant, 16.0)


def _simulated_factor(plant, controller, f):
    """Per-revolution decay of the fundamental between -10 and -40 dB of its passive
    value, fitted on the closed loop (log-linear least squares)."""
    r = simulate(plant, controller, Scenario(frequency_hz=f, duration_s=34 / f, harmonics=()))
    a = M.fundamental_per_revolution(r)
    i0 = int(np.argmax(a < a[2] * 10 ** (-10 / 20)))
    below = np.nonzero(a < a[2] * 10 ** (-40 / 20))[0]
    i1 = int(below[0]) if below.size else len(a) - 1
    return math.exp(np.polyfit(np.arange(i0, i1 + 1), np.log(a[i0:i1 + 1]), 1)[0])


@pytest.mark.parametrize("cls", [HHC, FxLMS])
@pytest.mark.parametrize("phase_deg", [0.0, 45.0])
def test_predicted_rate_matches_the_closed_loop_on_the_linear_plant(plant, cls, phase_deg):
    """Predicted per-revolution convergence rate (dB/rev) within 20 % of the simulated
    one on the single-DOF plant at 16 Hz (no leakage, fixed offset: the small-signal
    loop). Measured when written: HHC 0.680 vs 0.709 and 0.911 vs 0.912, FxLMS 0.620 vs
    0.604 and 0.876 vs 0.878. The 20 % covers the plant's own transient, which the
    quasi-static loop leaves out (near the absorber notch, at 20 Hz, HHC with D = 0
    measures 0.82 against 0.68 predicted)."""
    kw = {"leakage": 0.0} if cls is FxLMS else {}
    ctl = cls(secondary_path=SecondaryPath(phase_offset_deg=phase_deg), offset="fixed", **kw)
    pred = ctl.adaptation_loop(1, plant, 16.0).convergence_factor_per_revolution
    assert ctl.info is None  # the controller itself was not reset
    sim = _simulated_factor(plant, ctl, 16.0)
    assert math.log(sim) / math.log(pred) == pytest.approx(1.0, abs=0.20)


def _poles_sorted(sys):
    p = np.asarray(ct.poles(sys), complex)
    return p[np.lexsort((p.imag, p.real))]


def test_hhc_loop_system_is_the_negative_feedback_open_loop(plant):
    """``loop_system`` is python-control's open loop: closed loop = feedback(L, 1) has the
    adaptation loop's poles, ct.stability_margins gives the package's margins (no spurious
    w = 0 crossing of the integrator: was gain margin 1.1e-15) and the Nyquist count of
    -1 encirclements says stable / unstable on either side of the gain margin."""
    loop = HHC().adaptation_loop(1, plant, 20.0)
    L = HHC().loop_system(1, plant, 20.0)
    gm, pm = ct.stability_margins(L)[:2]
    assert pm == pytest.approx(loop.phase_margin_deg, abs=1e-3)
    # the phase crossover is the Nyquist point itself, L(-1) real and negative, which
    # python-control's polynomial method leaves out (it keeps 0 <= w dt < pi): gm = inf
    assert gm == math.inf
    L_nyq = complex(L(-1.0))
    assert L_nyq.real < 0 and abs(L_nyq.imag) < 1e-12
    assert loop.gain_margin == pytest.approx(-1.0 / L_nyq.real, rel=1e-3)
    # updating every revolution puts the crossover below Nyquist: python-control agrees
    l1 = HHC(update_revolutions=1).adaptation_loop(1, plant, 20.0)
    gm1, pm1 = ct.stability_margins(l1.open_loop)[:2]
    assert gm1 == pytest.approx(l1.gain_margin, rel=2e-3)
    assert pm1 == pytest.approx(l1.phase_margin_deg, abs=1e-3)
    # negative feedback: feedback(L, 1) has the closed loop's poles (each twice there:
    # the complex loop in real form)
    cl = _poles_sorted(ct.feedback(L, 1))
    np.testing.assert_allclose(_poles_sorted(loop.closed_loop)[::2], cl, atol=1e-9)
    assert np.abs(cl).max() ** 0.5 == pytest.approx(loop.convergence_factor_per_revolution,
                                                    rel=1e-9)
    # Nyquist: no encirclement of -1 (no open-loop pole outside the unit circle; the
    # integrator's z = 1 is indented), one beyond the gain margin, where feedback is unstable
    assert ct.nyquist_response(L).count == 0
    assert ct.nyquist_response(L * (0.9 * loop.gain_margin)).count == 0
    assert ct.nyquist_response(L * (1.2 * loop.gain_margin)).count == 1
    assert np.abs(ct.poles(ct.feedback(L * (1.2 * loop.gain_margin), 1))).max() > 1.0


def test_fxlms_loop_system_is_the_averaged_negative_feedback_loop(plant):
    """FxLMS's ``loop_system`` is the averaged per-sample loop in the negative-feedback
    convention: ct.stability_margins gives the package's phase margin, feedback(L, 1)
    sampled per revolution (poles ** N) matches the lifted loop's factor at small steps
    (the averaging's validity range: 0.1 % at alpha = 0.05, 0.2 % at 0.1, 3 % at 0.25)."""
    import warnings

    for alpha, tol in ((0.05, 2e-3), (0.1, 5e-3)):
        loop = FxLMS(step_size=alpha).adaptation_loop(1, plant, 16.0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # python-control's poly -> frd fallback note
            gm, pm = ct.stability_margins(loop.open_loop)[:2]
        assert pm == pytest.approx(loop.phase_margin_deg, abs=1e-3)
        n = round(loop.closed_loop_dt / loop.open_loop.dt)
        rho = np.abs(ct.poles(ct.feedback(loop.open_loop, 1))).max() ** n
        assert rho == pytest.approx(loop.convergence_factor_per_revolution, rel=tol)
        assert ct.nyquist_response(loop.open_loop).count == 0


def test_fxlms_factor_tracks_the_step_and_matches_the_simulation(plant):
    """The lifted loop's per-revolution factor (harmonic 1, 16 Hz, no leakage, fixed
    offset) against the fitted decay of the simulated fundamental: log ratio within 0.15.
    Measured when written: alpha = 0.1: 0.892 predicted / 0.892 simulated, 0.25: 0.640 /
    0.616, 1.0: 0.655 / 0.635 (the old averaged loop said 0.62 from 0.25 to 1000). The
    audit's case, step 400 at 20 Hz, which the simulation diverges at, is unstable."""
    preds = {}
    for alpha in (0.1, 0.25, 1.0):
        ctl = FxLMS(step_size=alpha, leakage=0.0, offset="fixed")
        pred = ctl.adaptation_loop(1, plant, 16.0).convergence_factor_per_revolution
        sim = _simulated_factor(plant, ctl, 16.0)
        assert math.log(sim) / math.log(pred) == pytest.approx(1.0, abs=0.15), (alpha, pred, sim)
        preds[alpha] = pred
    assert preds[0.1] > preds[0.25] + 0.2  # a larger step converges faster ...
    big = FxLMS(step_size=400.0).adaptation_loop(1, plant, 20.0)
    assert big.convergence_factor_per_revolution > 10.0  # ... and a far larger one diverges
    assert big.step_size_limit_per_rev < 10.0


def test_fxlms_step_bound_separates_the_simulated_stable_and_divergent_steps(plant):
    """The coupled lifted loop's bound (all orders adapting, 16 Hz: 1.76 /rev when
    written) lies between a step the simulation converges at (1.5: the fundamental
    falls by more than 40 dB in 32 revolutions) and one it diverges at (2.0: it grows
    above its passive value), and the per-harmonic loops report 2.0 unstable."""
    from controllers.adaptation_loop import fxlms_step_size_limit

    bound = fxlms_step_size_limit(FxLMS(leakage=0.0, offset="fixed"), plant, 16.0)
    assert 1.5 < bound < 2.0
    for alpha, stable in ((1.5, True), (2.0, False)):
        ctl = FxLMS(step_size=alpha, leakage=0.0, offset="fixed")
        rho = max(ctl.adaptation_loop(k, plant, 16.0).convergence_factor_per_revolution
                  for k in (1, 2, 3, 4, 5))
        r = simulate(plant, ctl, Scenario(frequency_hz=16.0, duration_s=34 / 16.0,
                                          harmonics=()))
        a = M.fundamental_per_revolution(r)
        if stable:
            assert rho < 1.0 and a[-2:].max() < 1e-2 * a[2]
        else:
            assert rho > 1.0 and a[10:].max() > a[2]


def test_sampled_plant_is_the_controllers_path():
    """The lifted loop's sampled plant reproduces the secondary path the controllers use
    (ZOH included) to 1e-5 at orders 1-3 of 20 Hz: the single-DOF model and the
    linearised Resonant EHA (its gearbox-motion states dropped, 7 of 9 states kept);
    on the EHA the loops converge at the default step and the all-orders bound at 20 Hz
    (1.39 /rev when written) lies far below the quasi-static 200."""
    from controllers import zoh_factor
    from controllers.adaptation_loop import fxlms_step_size_limit, sampled_plant
    from plants import ResonantEHA

    f = np.array([20.0, 40.0, 60.0])
    z = np.exp(2j * np.pi * f / 2000.0)
    for p in (LinearPlant(SingleDOF.table_6_1()), ResonantEHA.proof_of_concept()):
        A, B, C, D = sampled_plant(p, 2000.0)
        G = np.array([(C @ np.linalg.solve(zz * np.eye(A.shape[0]) - A, B))[0, 0] + D[0, 0]
                      for zz in z])
        T = p.controller_info_data()["secondary_path"](f).ravel() * zoh_factor(f, 2000.0)
        np.testing.assert_allclose(G, T, rtol=1e-5)
    assert A.shape == (7, 7)
    eha = ResonantEHA.proof_of_concept()
    loop = FxLMS().adaptation_loop(1, eha, 20.0)
    assert loop.plant_dynamics and loop.convergence_factor_per_revolution < 0.7
    assert 1.0 < fxlms_step_size_limit(FxLMS(), eha, 20.0) < 2.0
    assert sampled_plant(object(), 2000.0) is None
    with pytest.raises(ValueError, match="FxLMS"):
        fxlms_step_size_limit(HHC(), eha, 20.0)

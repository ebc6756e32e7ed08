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

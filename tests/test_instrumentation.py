"""plants.instrumentation: the public view into the compiled integrators that the
benchmark measures through (work counters, the tableau, bad input)."""

from __future__ import annotations

import numpy as np
import pytest

from acsr.scenarios import Scenario
from plants import ResonantEHA
from plants.instrumentation import LANE_WIDTH, dp5_tableau, reference_force, work_counts


def test_work_counts_add_up_and_see_the_kinks():
    """rhs evaluations = 6 per attempted or abandoned step + 1 per sample (FSAL: one
    start evaluation per sample interval); every attempted step is dominated by one state;
    free play and Coulomb friction give kink cuts, without them there are none."""
    sc = Scenario(duration_s=0.1)
    n = 200  # 0.1 s at 2 kHz
    for opts, cuts in ((dict(), True), (dict(free_play=False, coulomb_friction=False), False)):
        w = work_counts(ResonantEHA.proof_of_concept(**opts), sc)
        d = sc.duration_s
        steps, kinks, rhs = (round(w[k] * d) for k in ("steps_per_s", "kink_cuts_per_s",
                                                         "rhs_per_s"))
        assert rhs == 6 * (steps + kinks) + n
        assert sum(w["error_limiting_state_counts"].values()) == steps
        assert (kinks > 0) == cuts
        assert 0 <= w["rejected_per_s"] <= w["steps_per_s"]


def test_dp5_tableau_order_conditions():
    """Hairer, Norsett & Wanner II.5: consistent rows (c = a 1), and the fifth-order
    weights satisfy the order conditions sum b c^(k-1) = 1/k, k = 1..5."""
    a, b = dp5_tableau()
    c = a.sum(axis=1)
    np.testing.assert_allclose(c, [0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1], rtol=1e-15)
    for k in range(1, 6):
        assert b @ c ** (k - 1) == pytest.approx(1.0 / k, rel=1e-14)
    np.testing.assert_array_equal(a[6, :6], b[:6])
    assert LANE_WIDTH >= 1


def test_bad_input_is_refused_before_work():
    plant = ResonantEHA.proof_of_concept()
    sc = Scenario(duration_s=0.01)
    with pytest.raises(ValueError, match="plant"):
        work_counts("ResonantEHA", sc)
    with pytest.raises(ValueError, match="sample_rate_hz"):
        work_counts(plant, sc, sample_rate_hz=0.0)
    with pytest.raises(ValueError, match="t_eval"):
        reference_force(plant, sc, [0.0], plant.reset(sc))
    with pytest.raises(ValueError, match="y0"):
        reference_force(plant, sc, [0.001, 0.002], np.zeros(3))

"""plants._tableau: the Runge-Kutta tableaux satisfy their order conditions, and the
stage-sum functions are the tableau's combinations."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from plants import _tableau as T


def _dp5() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    a = np.zeros((7, 7))
    a[1, 0] = T.DP5_A21
    a[2, :2] = T.DP5_A31, T.DP5_A32
    a[3, :3] = T.DP5_A41, T.DP5_A42, T.DP5_A43
    a[4, :4] = T.DP5_A51, T.DP5_A52, T.DP5_A53, T.DP5_A54
    a[5, :5] = T.DP5_A61, T.DP5_A62, T.DP5_A63, T.DP5_A64, T.DP5_A65
    b = np.array([T.DP5_B1, 0.0, T.DP5_B3, T.DP5_B4, T.DP5_B5, T.DP5_B6, 0.0])
    a[6, :] = b  # FSAL: the seventh stage is evaluated at the solution
    c = np.array([0.0, T.DP5_C2, T.DP5_C3, T.DP5_C4, T.DP5_C5, 1.0, 1.0])
    e = np.array([T.DP5_E1, 0.0, T.DP5_E3, T.DP5_E4, T.DP5_E5, T.DP5_E6, T.DP5_E7])
    return a, b, c, e


def test_dp5_order_conditions():
    """Fifth order: b . c^k = 1/(k+1) for k <= 4, b . A c = 1/6, b . A c^2 ... (the
    conditions through order 3 and the quadrature ones through order 5); rows of A sum
    to c; the embedded fourth-order weights b - e also satisfy the quadrature conditions
    to order 4 and sum to 1 (Hairer, Norsett & Wanner, Table II.5.2)."""
    a, b, c, e = _dp5()
    np.testing.assert_allclose(a.sum(axis=1), c, atol=1e-15)
    for k in range(5):
        assert b @ c**k == pytest.approx(1.0 / (k + 1), abs=1e-15)
    assert b @ (a @ c) == pytest.approx(1.0 / 6.0, abs=1e-15)
    assert b @ (a @ c**2) == pytest.approx(1.0 / 12.0, abs=1e-15)
    assert b @ (c * (a @ c)) == pytest.approx(1.0 / 8.0, abs=1e-15)
    b4 = b - e
    for k in range(4):
        assert b4 @ c**k == pytest.approx(1.0 / (k + 1), abs=1e-15)
    assert abs(b4 @ c**4 - 0.2) > 1e-4  # ... but not fifth order: a real error estimate


def test_dp5_coefficients_are_the_published_fractions():
    """Spot checks against Dormand & Prince (1980) as exact fractions."""
    assert T.DP5_A52 == float(Fraction(-25360, 2187))
    assert T.DP5_A65 == float(Fraction(-5103, 18656))
    assert T.DP5_B5 == float(Fraction(-2187, 6784))
    assert T.DP5_E5 == float(Fraction(-17253, 339200))
    assert T.DP5_C5 == float(Fraction(8, 9))


def test_dop853_order_conditions():
    """DOP853 (dop853.f): rows of A sum to c, b . c^k = 1/(k+1) through k = 7 (eighth
    order quadrature), both error estimators annihilate constants (sum zero)."""
    a, b, c = T.DOP853_A, T.DOP853_B, T.DOP853_C
    assert a.shape == (12, 12) and b.shape == (12,) and T.DOP853_E5.shape == (13,)
    np.testing.assert_allclose(a.sum(axis=1), c, atol=2e-15)
    for k in range(8):
        assert b @ c**k == pytest.approx(1.0 / (k + 1), abs=2e-15)
    assert abs(T.DOP853_E3.sum()) < 1e-14
    assert abs(T.DOP853_E5.sum()) < 1e-14
    assert np.all(np.triu(a) == 0.0)  # explicit


def test_stage_functions_are_the_tableau_combinations():
    """dp5_stage*/dp5_solution/dp5_error equal the tableau rows applied to the stages
    (to rounding: they are the kernels' exact operation order)."""
    a, b, c, e = _dp5()
    rng = np.random.default_rng(1)
    y, h = 0.7, 1e-3
    k = rng.standard_normal(7)
    fns = (T.dp5_stage2, T.dp5_stage3, T.dp5_stage4, T.dp5_stage5, T.dp5_stage6)
    for s, fn in enumerate(fns, start=1):
        assert fn(y, h, *k[:s]) == pytest.approx(y + h * a[s, :s] @ k[:s], rel=1e-15)
    assert T.dp5_solution(y, h, k[0], *k[2:6]) == pytest.approx(y + h * b @ k, rel=1e-15)
    err = T.dp5_error(h, k[0], *k[2:7])
    assert err == pytest.approx(h * e @ k, rel=1e-12, abs=1e-18)

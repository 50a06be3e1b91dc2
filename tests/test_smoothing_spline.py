"""The Reinsch smoothing spline (uavcine.sources.smoothing_spline) against scipy's
make_smoothing_spline, an independent implementation of the same minimiser in a B-spline
basis, and against the optimality conditions it must satisfy."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline, make_smoothing_spline

from uavcine.sources.smoothing_spline import smoothing_spline


def _fixes(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 2.0, n - 1))])
    y = np.cumsum(rng.normal(size=(n, 3)), axis=0) * 10.0
    return x, y, np.gradient(x)


@pytest.mark.parametrize(
    ("n", "lam"), [(5, 0.0), (6, 0.16), (40, 0.0), (300, 0.16), (2000, 0.16), (400, 50.0)]
)
def test_spline_equals_scipys_make_smoothing_spline(n: int, lam: float) -> None:
    x, y, w = _fixes(n, seed=n)
    spline = smoothing_spline(x, y, w, lam)
    grid = np.concatenate([np.linspace(0.0, x[-1], 1501), x])
    pos, vel = spline(grid), spline.derivative(grid)
    for axis in range(3):
        ref = make_smoothing_spline(x, y[:, axis], w=w, lam=lam)
        np.testing.assert_allclose(pos[:, axis], ref(grid), rtol=0, atol=1e-11 * np.ptp(y))
        scale = np.abs(ref.derivative()(grid)).max()
        np.testing.assert_allclose(vel[:, axis], ref.derivative()(grid), rtol=0, atol=1e-10 * scale)


def test_zero_penalty_is_the_natural_interpolating_spline() -> None:
    x, y, w = _fixes(30, seed=3)
    spline = smoothing_spline(x, y, w, 0.0)
    np.testing.assert_allclose(spline.values, y, rtol=0, atol=1e-12 * np.ptp(y))
    ref = CubicSpline(x, y, bc_type="natural")
    grid = np.linspace(0.0, x[-1], 997)
    np.testing.assert_allclose(spline(grid), ref(grid), rtol=0, atol=1e-10 * np.ptp(y))
    np.testing.assert_allclose(spline.curvature, ref(x, 2), rtol=0, atol=1e-9 * np.ptp(y))


def test_residuals_balance_the_penalty_and_a_line_is_kept() -> None:
    # Optimality: w_i (y_i - g_i) = lam (Q gamma)_i sums to 0 against constants and lines
    # (Q's columns are second differences, orthogonal to both), and a straight line is its own
    # smooth, whatever the penalty.
    x, y, w = _fixes(200, seed=5)
    lam = 3.0
    spline = smoothing_spline(x, y, w, lam)
    resid = w[:, None] * (y - spline.values)
    scale = np.abs(w[:, None] * y).sum(axis=0)
    np.testing.assert_allclose(resid.sum(axis=0) / scale, 0.0, atol=1e-12)
    np.testing.assert_allclose((x[:, None] * resid).sum(axis=0) / (x[-1] * scale), 0.0, atol=1e-12)
    line = np.column_stack([2.0 * x - 1.0, -0.5 * x, np.full_like(x, 7.0)])
    fit = smoothing_spline(x, line, w, 1e4)
    grid = np.linspace(0.0, x[-1], 301)
    expect = np.column_stack([2.0 * grid - 1.0, -0.5 * grid, np.full_like(grid, 7.0)])
    np.testing.assert_allclose(fit(grid), expect, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fit.derivative(grid), [[2.0, -0.5, 0.0]] * grid.size, atol=1e-9)

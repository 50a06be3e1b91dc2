"""The penalised cubic smoothing spline of :func:`uavcine.sources.tracks.resample`, by Reinsch's
algorithm: one symmetric pentadiagonal solve (LAPACK's banded Cholesky) for all axes at once.

The spline minimises ``sum_i w_i |y_i - f(x_i)|^2 + lam * integral |f''(x)|^2 dx``; its
minimiser is the natural cubic spline with knots at the abscissas (Green & Silverman,
*Nonparametric Regression and Generalized Linear Models*, 1994, sec. 2.3), the function
:func:`scipy.interpolate.make_smoothing_spline` fits in a B-spline basis. Here it is
parametrised by its values ``g`` and second derivatives ``gamma`` at the knots (``gamma`` = 0 at
both ends: natural), which the penalty and the interpolation conditions tie by ``Q^T g = R
gamma``; minimising gives (sec. 2.3.3)

    (R + lam Q^T W^-1 Q) gamma = Q^T y,        g = y - lam W^-1 Q gamma,

with ``h_i = x_{i+1} - x_i``, ``Q`` (n, n-2) the second divided differences (column ``j``:
``1/h_j, -1/h_j - 1/h_{j+1}, 1/h_{j+1}`` on rows ``j, j+1, j+2``), ``R`` (n-2, n-2) tridiagonal
(``(h_j + h_{j+1}) / 3`` on the diagonal, ``h_{j+1} / 6`` beside it) and ``W = diag(w)``. The
matrix is symmetric positive definite (``R`` is, and the second term is semi-definite), so a
banded Cholesky solves it. scipy's ``make_smoothing_spline`` builds its matrices with a Python
loop per knot and imports :mod:`scipy.interpolate` (a fifth of a second, with
:mod:`scipy.optimize` under it), the cost that mattered in a replay; the two agree to ~1e-12
relative (``tests/test_smoothing_spline.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solveh_banded

from uavcine.util.validation import FloatArray

__all__ = ["NaturalSpline", "smoothing_spline"]


@dataclass(frozen=True, slots=True)
class NaturalSpline:
    """A natural cubic spline by its knots and its values and second derivatives there.

    Attributes
    ----------
    knots : ndarray, shape (n,)
        Strictly increasing abscissas (e.g. fix times [s]).
    values : ndarray, shape (n, k)
        The spline at the knots, ``k`` curves at once (e.g. the three ENU axes [m]).
    curvature : ndarray, shape (n, k)
        Its second derivative at the knots (0 at both ends), per unit of abscissa squared.
    """

    knots: FloatArray
    values: FloatArray
    curvature: FloatArray

    def _piece(self, x: FloatArray) -> tuple[np.ndarray, FloatArray, FloatArray, FloatArray]:
        """Per abscissa: its piece's index, its length, and the weights a, b of its two ends."""
        k = self.knots
        i = np.clip(np.searchsorted(k, x, side="right") - 1, 0, k.size - 2)
        h = k[i + 1] - k[i]
        b = (x - k[i]) / h
        return i, h, 1.0 - b, b

    def __call__(self, x: FloatArray) -> FloatArray:
        """The spline at ``x`` (m,) inside the knots' span: (m, k)."""
        i, h, a, b = self._piece(np.asarray(x, dtype=np.float64))
        g, c = self.values, self.curvature
        cubic = ((a**3 - a) * h**2 / 6.0)[:, None] * c[i] + ((b**3 - b) * h**2 / 6.0)[:, None] * c[
            i + 1
        ]
        out: FloatArray = a[:, None] * g[i] + b[:, None] * g[i + 1] + cubic
        return out

    def derivative(self, x: FloatArray) -> FloatArray:
        """The spline's first derivative at ``x`` (m,): (m, k), per unit of abscissa."""
        i, h, a, b = self._piece(np.asarray(x, dtype=np.float64))
        g, c = self.values, self.curvature
        slope = (g[i + 1] - g[i]) / h[:, None]
        out: FloatArray = (
            slope
            - ((3.0 * a**2 - 1.0) * h / 6.0)[:, None] * c[i]
            + ((3.0 * b**2 - 1.0) * h / 6.0)[:, None] * c[i + 1]
        )
        return out


def smoothing_spline(x: FloatArray, y: FloatArray, w: FloatArray, lam: float) -> NaturalSpline:
    """The natural cubic spline minimising ``sum w_i |y_i - f(x_i)|^2 + lam int |f''|^2``.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Strictly increasing abscissas, n >= 5 (the callers check).
    y : ndarray, shape (n, k)
        Ordinates, ``k`` curves fitted at once with the same ``x``, ``w`` and ``lam``.
    w : ndarray, shape (n,)
        Positive weights (unsquared, as in :func:`scipy.interpolate.make_smoothing_spline`).
    lam : float
        Penalty weight >= 0 [units of x^3 * w]; 0 interpolates (the natural cubic spline
        through the points).

    Returns
    -------
    NaturalSpline
        Evaluate it with ``spline(t)`` and ``spline.derivative(t)``.
    """
    h = np.diff(x)
    ih = 1.0 / h
    # Q's column j (interior knot j + 1): q0, q1, q2 on rows j, j + 1, j + 2.
    q0, q2 = ih[:-1], ih[1:]
    q1 = -(q0 + q2)
    d = lam / w  # lam W^-1
    band = np.zeros((3, x.size - 2))  # upper form: band[2] the diagonal, band[1] the first
    band[2] = (h[:-1] + h[1:]) / 3.0 + q0**2 * d[:-2] + q1**2 * d[1:-1] + q2**2 * d[2:]
    band[1, 1:] = h[1:-1] / 6.0 + q1[:-1] * q0[1:] * d[1:-2] + q2[:-1] * q1[1:] * d[2:-1]
    band[0, 2:] = q2[:-2] * q0[2:] * d[2:-2]
    rhs = q0[:, None] * y[:-2] + q1[:, None] * y[1:-1] + q2[:, None] * y[2:]  # Q^T y
    gamma = solveh_banded(band, rhs, check_finite=False)
    q_gamma = np.zeros_like(y)  # Q gamma, (n, k)
    q_gamma[:-2] += q0[:, None] * gamma
    q_gamma[1:-1] += q1[:, None] * gamma
    q_gamma[2:] += q2[:, None] * gamma
    curvature = np.zeros_like(y)
    curvature[1:-1] = gamma
    return NaturalSpline(knots=x, values=y - d[:, None] * q_gamma, curvature=curvature)

"""P(tracking failure) of a predicted 2D Gaussian image offset: P(|X| > R_max) without Monte
Carlo.

Given the predicted mean m and covariance S of the target's image offset from the image centre
(pixels; :func:`uavcine.loop.simulation.simulate_estimators` projects them onto the image axes r1,
r2), a failure is |offset| > R_max, and :func:`disk_exceedance` gives P(|X| > R) for the 2D
Gaussian X ~ N(m, S) without Monte Carlo (|X|^2 is a generalised chi-square with 2 degrees of
freedom; |X| is Hoyt-distributed when m = 0):

* isotropic S = s^2 I (per-axis filters with one sigma, projected on square pixels: the case
  of the simulation): P = Q_1(|m| / s, R / s), the Marcum Q function, i.e. the non-central
  chi-square's survival function, exact;
* otherwise an exact 1D integral along S's major axis of the Gaussian density times the
  probability of the chord across the disk, by Gauss-Legendre on pieces split where the
  integrand turns sharply (any anisotropy, any size against the disk; see its Notes).

The on-line path's one-frame form is :func:`uavcine.estimation.exceedance.disk_exceedance_one`
(no scipy): the same cut-off :data:`FAR`, the same anisotropic integral and nodes; a quadrature
within 1e-12 of Marcum's Q in the isotropic case. This module takes those constants from there.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import chndtr, ndtr

from uavcine.estimation.exceedance import DEFAULT_NODES, FAR, ISOTROPY_TOL, SPAN
from uavcine.util.validation import FloatArray

__all__ = [
    "DEFAULT_NODES",
    "FAR",
    "disk_exceedance",
    "rice_exceedance",
]


# --- Failure probability -------------------------------------------------------------------


def disk_exceedance(
    mean: ArrayLike, cov: ArrayLike, radius: ArrayLike, *, nodes: int = DEFAULT_NODES
) -> FloatArray:
    """P(|X| > R) for a 2D Gaussian X ~ N(mean, cov), vectorised, without Monte Carlo.

    Parameters
    ----------
    mean : array_like, shape (..., 2)
        Mean m of X (e.g. the predicted image offset [px]).
    cov : array_like, shape (..., 2, 2)
        Covariance S of X, symmetric positive semi-definite ([px^2]).
    radius : array_like, shape (...)
        Disk radius R >= 0 (e.g. R_max [px]); R = 0 gives 1.
    nodes : int
        Gauss-Legendre nodes per piece of the anisotropic integral.

    Returns
    -------
    ndarray, shape (...)
        The probability, in [0, 1].

    Notes
    -----
    |X|^2 is a generalised chi-square variable with 2 degrees of freedom (Hoyt's distribution
    for |X| when m = 0).

    * Isotropic S = s^2 I (what a per-axis filter with one sigma gives, projected on square
      pixels): |X|^2 / s^2 is non-central chi-square with non-centrality |m|^2 / s^2, so
      P = Q_1(|m| / s, R / s) (Marcum Q), exactly (:func:`rice_exceedance`).
    * Otherwise, in the eigenbasis e1, e2 of S (standard deviations s_u >= s_v),
      X = m + u e1 + v e2 with u, v independent. Given u, X lies on a line across the disk
      (when |a + u| < R, a = m . e1) between v = -b -+ sqrt(R^2 - (a + u)^2), b = m . e2, so

          P(|X| <= R) = int phi(u; s_u) [Phi(v+ / s_v) - Phi(v- / s_v)] du

      exactly. With u = -a + R sin(t) the square root is R cos(t) (smooth); the integrand turns
      sharply only where v+ or v- crosses 0, at cos(t) = |b| / R, so the t range (limited to
      u within +-8 s_u) is split there and each piece integrated by Gauss-Legendre. That is
      accurate for any anisotropy and any size of the Gaussian against the disk.

    Examples
    --------
    Centred isotropic: P = exp(-R^2 / (2 s^2)).

    >>> p = disk_exceedance([0.0, 0.0], [[4.0, 0.0], [0.0, 4.0]], 2.0)
    >>> bool(abs(p - np.exp(-0.5)) < 1e-12)
    True
    """
    mu = np.asarray(mean, dtype=np.float64)
    s = np.asarray(cov, dtype=np.float64)
    r = np.asarray(radius, dtype=np.float64)
    shape = np.broadcast_shapes(mu.shape[:-1], s.shape[:-2], r.shape)
    m1 = np.broadcast_to(mu[..., 0], shape).ravel()
    m2 = np.broadcast_to(mu[..., 1], shape).ravel()
    a = np.broadcast_to(s[..., 0, 0], shape).ravel()
    b = np.broadcast_to(s[..., 1, 0], shape).ravel()
    d = np.broadcast_to(s[..., 1, 1], shape).ravel()
    rr = np.broadcast_to(r, shape).ravel()
    out = np.ones(m1.shape)
    trace = a + d
    todo = rr > 0  # R = 0: any displacement fails
    tol = ISOTROPY_TOL * trace
    iso = todo & (np.abs(a - d) <= tol) & (np.abs(b) <= tol) & (trace > 0)
    # Far from the circle (the mean more than FAR standard deviations of the major axis inside
    # or outside it) the answer is 0 or 1 to double precision; scipy's ncx2 overflows there.
    sd = np.sqrt(np.maximum(0.5 * (trace + np.hypot(a - d, 2 * b)), 0.0))
    gap = np.hypot(m1, m2) - rr
    outside, inside = todo & (gap > FAR * sd), todo & (-gap > FAR * sd)
    out[inside] = 0.0
    todo = todo & ~outside & ~inside
    iso = iso & todo
    if iso.any():
        out[iso] = rice_exceedance(m1[iso] ** 2 + m2[iso] ** 2, 0.5 * trace[iso], rr[iso])
    rest = todo & ~iso
    if rest.any():
        out[rest] = _along_major_axis(
            m1[rest], m2[rest], a[rest], b[rest], d[rest], rr[rest], nodes
        )
    result: FloatArray = np.clip(out, 0.0, 1.0).reshape(shape)
    return result


def rice_exceedance(mean_sq: ArrayLike, var: ArrayLike, radius: ArrayLike) -> FloatArray:
    """P(|X| > R) for X ~ N(m, var I) in 2D, elementwise.

    Parameters
    ----------
    mean_sq : array_like
        |m|^2 [px^2] (or per metre of focal length squared: the ratio is what counts).
    var : array_like
        The per-axis variance s^2 > 0, same units.
    radius : array_like
        R >= 0, same units (unsquared); R = 0 gives 1.

    Examples
    --------
    Centred: P = exp(-R^2 / (2 s^2)).

    >>> p = rice_exceedance(0.0, 4.0, 2.0)
    >>> bool(abs(p - np.exp(-0.5)) < 1e-12)
    True
    """
    r = np.asarray(radius, dtype=np.float64)
    v = np.asarray(var, dtype=np.float64)
    msq = np.asarray(mean_sq, dtype=np.float64)
    gap = np.sqrt(msq) - r
    reach = FAR * np.sqrt(v)
    with np.errstate(over="ignore", invalid="ignore"):
        p = 1.0 - chndtr(r * r / v, 2.0, msq / v)
    p = np.where(gap > reach, 1.0, np.where(-gap > reach, 0.0, np.clip(p, 0.0, 1.0)))
    out: FloatArray = np.where(r > 0, p, 1.0)
    return out


@lru_cache(maxsize=16)
def _leggauss(nodes: int) -> tuple[FloatArray, FloatArray]:
    """Gauss-Legendre nodes and weights on [-1, 1] (cached)."""
    xi, weight = np.polynomial.legendre.leggauss(nodes)
    xi.setflags(write=False)
    weight.setflags(write=False)
    return xi, weight


def _along_major_axis(
    m1: FloatArray,
    m2: FloatArray,
    s11: FloatArray,
    s12: FloatArray,
    s22: FloatArray,
    r: FloatArray,
    nodes: int,
) -> FloatArray:
    """P(|X| > R) by the integral along the major axis (:func:`disk_exceedance`), (K,) inputs."""
    # Eigen-decomposition of the 2 x 2 covariance: angle of e1, and the two variances.
    half_diff = 0.5 * (s11 - s22)
    root = np.hypot(half_diff, s12)
    mid = 0.5 * (s11 + s22)
    var_u = np.maximum(mid + root, 0.0)
    # A tiny floor keeps a degenerate (zero-width) Gaussian finite: the result is then exact
    # for the line (or point) it is.
    floor = 1e-20 * (var_u + r * r + m1 * m1 + m2 * m2)
    var_u = var_u + floor
    var_v = np.maximum(mid - root, 0.0) + floor
    angle = 0.5 * np.arctan2(2 * s12, s11 - s22)
    c, sn = np.cos(angle), np.sin(angle)
    alpha = m1 * c + m2 * sn  # m . e1
    beta = -m1 * sn + m2 * c  # m . e2
    sd_u, sd_v = np.sqrt(var_u), np.sqrt(var_v)
    # t range: the chord exists for |alpha + u| < R, and u within +-8 sd_u carries the mass.
    lo = np.arcsin(np.clip((alpha - SPAN * sd_u) / r, -1.0, 1.0))
    hi = np.arcsin(np.clip((alpha + SPAN * sd_u) / r, -1.0, 1.0))
    # Split where v+ or v- crosses 0: cos(t) = |beta| / R, t = +-t0.
    t0 = np.arccos(np.clip(np.abs(beta) / r, 0.0, 1.0))
    cuts = np.stack([lo, np.clip(-t0, lo, hi), np.clip(t0, lo, hi), hi], axis=-1)
    xi, weight = _leggauss(nodes)
    p_in = np.zeros(m1.shape)
    for k in range(3):
        t_a, t_b = cuts[:, k, None], cuts[:, k + 1, None]
        half = 0.5 * (t_b - t_a)
        t = t_a + half * (xi + 1.0)
        u = r[:, None] * np.sin(t) - alpha[:, None]  # u = -a + R sin t (a = alpha)
        chord = r[:, None] * np.cos(t)  # sqrt(R^2 - (a + u)^2)
        v_hi = (chord - beta[:, None]) / sd_v[:, None]
        v_lo = (-chord - beta[:, None]) / sd_v[:, None]
        # Phi(v_hi) - Phi(v_lo), in the tail that keeps its digits
        inside = np.where(v_lo > 0, ndtr(-v_lo) - ndtr(-v_hi), ndtr(v_hi) - ndtr(v_lo))
        density = np.exp(-0.5 * (u / sd_u[:, None]) ** 2) / (np.sqrt(2 * np.pi) * sd_u[:, None])
        du = chord  # du / dt = R cos t
        p_in += np.sum(weight * density * inside * du, axis=-1) * half[:, 0]
    out: FloatArray = 1.0 - p_in
    return out

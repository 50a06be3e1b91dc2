"""The shot governor's elementwise kernels, one owner for the batch and the on-line path.

* :func:`rice_exceedance`: P(|X| > R) for an isotropic 2D Gaussian X ~ N(m, s^2 I), the Rice
  survival function Q_1(|m| / s, R / s) (Marcum Q), i.e. the non-central chi-square survival
  of R^2 / s^2 with 2 degrees of freedom and non-centrality |m|^2 / s^2, through
  :func:`scipy.special.chndtr` (a ufunc: arrays in the batch path, a short list of candidates
  per on-line update). It agrees with :func:`uavcine.estimation.failure.disk_exceedance`'s
  isotropic branch (``scipy.stats.ncx2.sf``) to ~2e-15 absolute; small probabilities lose
  their relative digits (1 - cdf), which no threshold of the policies can see. As there, a mean
  more than ``FAR`` standard deviations inside or outside the circle gives 0 or 1 exactly
  (the Gaussian tail is below 1e-17; the non-central kernel overflows there).
* :func:`exceedance`: :func:`rice_exceedance` where the image covariance is isotropic (one
  sigma per axis on square pixels: every scenario), :func:`disk_exceedance` otherwise.
* :class:`ScalarKalmanCV`: the per-axis constant-velocity Kalman filter of
  :mod:`uavcine.estimation.kalman` (``kf-cv``, time-varying gain, the same start-up and Joseph
  update) as a scalar recursion, one fix at a time.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.special import chndtr

from uavcine.estimation.failure import FAR, disk_exceedance
from uavcine.util.validation import FloatArray

__all__ = [
    "ScalarKalmanCV",
    "exceedance",
    "is_isotropic",
    "rice_exceedance",
    "rice_exceedance_list",
]

#: The measurement-variance floor of :mod:`uavcine.estimation.kalman` [m^2] (sigma = 0 would
#: give 0/0 gains at start-up).
R_FLOOR = 1e-8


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


def rice_exceedance_list(mean_sq: float, var: float, radii: list[float]) -> list[float]:
    """:func:`rice_exceedance` of one Gaussian against several radii, as a list (the on-line
    path: one ufunc call on a list, no array wrappers; the same kernel and clipping)."""
    x = [r * r / var for r in radii]
    cdf = chndtr(x, 2.0, mean_sq / var).tolist()
    m, reach = math.sqrt(mean_sq), FAR * math.sqrt(var)
    return [
        1.0
        if r <= 0 or m - r > reach
        else 0.0
        if r - m > reach
        else (0.0 if c >= 1.0 else 1.0 if c <= 0.0 else 1.0 - c)
        for c, r in zip(cdf, radii, strict=True)
    ]


def is_isotropic(c11: ArrayLike, c12: ArrayLike, c22: ArrayLike) -> np.ndarray:
    """Whether 2 x 2 covariances are s^2 I to rounding (disk_exceedance's own test)."""
    a, b, d = (np.asarray(x, dtype=np.float64) for x in (c11, c12, c22))
    trace = a + d
    out: np.ndarray = (np.abs(a - d) <= 1e-9 * trace) & (np.abs(b) <= 1e-9 * trace) & (trace > 0)
    return out


def exceedance(mean: FloatArray, cov: FloatArray, radius: FloatArray) -> FloatArray:
    """P(|X| > R) for X ~ N(mean (..., 2), cov (..., 2, 2)) and R (...): :func:`rice_exceedance`
    where ``cov`` is isotropic, :func:`disk_exceedance` elsewhere (broadcast to one shape)."""
    m = np.asarray(mean, dtype=np.float64)
    s = np.asarray(cov, dtype=np.float64)
    r = np.asarray(radius, dtype=np.float64)
    shape = np.broadcast_shapes(m.shape[:-1], s.shape[:-2], r.shape)
    m = np.broadcast_to(m, (*shape, 2))
    s = np.broadcast_to(s, (*shape, 2, 2))
    r = np.broadcast_to(r, shape)
    iso = is_isotropic(s[..., 0, 0], s[..., 0, 1], s[..., 1, 1])
    out = np.empty(shape)
    if iso.any():
        var = 0.5 * (s[..., 0, 0] + s[..., 1, 1])
        msq = m[..., 0] ** 2 + m[..., 1] ** 2
        out[iso] = rice_exceedance(msq[iso], var[iso], r[iso])
    if not iso.all():
        out[~iso] = disk_exceedance(m[~iso], s[~iso], r[~iso])
    return out


class ScalarKalmanCV:
    """``kf-cv`` of :func:`uavcine.estimation.kalman.kalman_filter` on one target, fix by fix.

    Three axes share one covariance recursion (one sigma for all, as the batch estimator is
    called). :meth:`update` takes fix z_k and returns the one-step prediction x_{k+1|k}'s
    position (3 floats) and its per-axis variance P_{k+1|k}[0, 0], or None before the start
    (the filter starts at frame 1 with p = z_1, v = F (z_1 - z_0), P0 = R G G').
    """

    __slots__ = ("_dt", "_fps", "_k", "_p", "_q", "_r", "_x", "_z0")

    def __init__(self, fps: float, sigma: float, process_noise: float) -> None:
        self._fps = float(fps)
        self._dt = 1.0 / self._fps
        dt = self._dt
        q = float(process_noise)
        # cv_model's Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]], in its operation order.
        self._q = (q * (dt**3 / 3), q * (dt**2 / 2), q * dt)
        self._r = max(float(sigma) ** 2, R_FLOOR)
        self.reset()

    def reset(self) -> None:
        """Forget every fix."""
        self._k = 0
        self._z0: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._x: list[float] = [0.0] * 6  # p, v per axis
        self._p = (0.0, 0.0, 0.0)  # P_{k|k}: p11, p12, p22

    def update(self, ze: float, zn: float, zu: float) -> tuple[float, float, float, float] | None:
        """Fix z_k (WCS [m]); returns (e, n, u, variance) of x_{k+1|k} or None (module doc)."""
        k = self._k
        self._k = k + 1
        fps, dt, r = self._fps, self._dt, self._r
        x = self._x
        if k == 0:
            self._z0 = (ze, zn, zu)
            return None
        if k == 1:
            z0 = self._z0
            x[0], x[1] = ze, (ze - z0[0]) * fps
            x[2], x[3] = zn, (zn - z0[1]) * fps
            x[4], x[5] = zu, (zu - z0[2]) * fps
            # P0 = r G G', G = [[0, 1], [-F, F]].
            self._p = (r * 1.0, r * fps, r * (fps * fps + fps * fps))
        else:
            p11, p12, p22 = self._predicted()
            s = p11 + r
            k1, k2 = p11 / s, p12 / s
            for i, z in ((0, ze), (2, zn), (4, zu)):
                xp = x[i] + dt * x[i + 1]
                y = z - xp
                x[i] = xp + k1 * y
                x[i + 1] = x[i + 1] + k2 * y
            # Joseph form (I - K H) P (I - K H)' + K r K'.
            a = 1.0 - k1
            self._p = (
                a * a * p11 + r * k1 * k1,
                a * (p12 - k2 * p11) + r * k1 * k2,
                p22 - 2.0 * k2 * p12 + k2 * k2 * p11 + r * k2 * k2,
            )
        var = self._predicted()[0]
        return (x[0] + dt * x[1], x[2] + dt * x[3], x[4] + dt * x[5], var)

    def _predicted(self) -> tuple[float, float, float]:
        """P_{k+1|k} = F P F' + Q from P_{k|k}."""
        p11, p12, p22 = self._p
        dt = self._dt
        q11, q12, q22 = self._q
        return (
            p11 + 2.0 * dt * p12 + dt * dt * p22 + q11,
            p12 + dt * p22 + q12,
            p22 + q22,
        )

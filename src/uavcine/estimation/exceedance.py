"""P(|X| > R) of one 2D Gaussian image offset, in :mod:`math`: the on-board P(failure) kernel.

:func:`disk_exceedance_one` is the one P(failure) of the on-line path: the feasibility monitor
and the on-line shot governor both call it (one frame, one Gaussian, one or several radii, no
numpy, no scipy: an on-board node imports this in milliseconds). It is exact for any covariance:

* far from the circle (the mean more than :data:`FAR` standard deviations of the major axis
  inside or outside it) P is 0 or 1 to double precision;
* isotropic S = s^2 I (per-axis filters with one sigma projected on square pixels, the usual
  case), the mean at distance a: in the coordinates u along the mean and v across,
  P(|X| > R) = P(|v| > R) + int_{|v| < R} phi(v; s) [Phi((a - w) / s) + Phi((-a - w) / s)] dv
  with w = sqrt(R^2 - v^2), exact and without cancellation in the tail (what is integrated is
  the failure, not 1 minus the success). The integrand is even in v. For a Gaussian small
  against the circle (s < R / 10, the on-board case) w is smooth wherever the Gaussian has
  mass: 16-point Gauss-Hermite (8 evaluations); otherwise v = R sin(theta) takes the square
  root out, and Gauss-Legendre on theta in [0, asin(min(1, 8 s / R))] (24 nodes below
  s = 0.3 R, 16 above). Within 1e-12 of Marcum's Q_1, which the batch
  :func:`uavcine.estimation.failure.disk_exceedance` evaluates with scipy (tests check it);
* any other covariance: the integral along S's major axis of the density times the chord's
  probability, split where the chord's ends cross the minor axis, by Gauss-Legendre on each
  piece: the algorithm of the batch :func:`~uavcine.estimation.failure.disk_exceedance` (its
  Notes), with its nodes, written out for one Gaussian (a test checks them equal).

The batch :mod:`uavcine.estimation.failure` takes :data:`FAR` and the node count from here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["DEFAULT_NODES", "FAR", "ISOTROPY_TOL", "disk_exceedance_one", "leggauss_nodes"]

#: Beyond this many standard deviations between the mean and the circle, P is 0 or 1 (the
#: Gaussian tail there is below 1e-17).
FAR = 8.5
#: Gauss-Legendre nodes per piece of the anisotropic integral (the batch's too).
DEFAULT_NODES = 64
#: A covariance is isotropic when |c11 - c22| and |c12| are within this fraction of its trace.
ISOTROPY_TOL = 1e-9
#: The mass of the Gaussian the integrals cover: u within +-SPAN standard deviations.
SPAN = 8.0

_SQRT2 = math.sqrt(2.0)
_SQRT2PI = math.sqrt(2.0 * math.pi)


def leggauss_nodes(n: int) -> tuple[tuple[float, float], ...]:
    """(node, weight) pairs of n-point Gauss-Legendre on [-1, 1], as Python floats."""
    xi, w = np.polynomial.legendre.leggauss(n)
    return tuple(zip(xi.tolist(), w.tolist(), strict=True))


_AXIS_NODES = leggauss_nodes(DEFAULT_NODES)


def _hermite_half(n: int) -> tuple[tuple[float, float], ...]:
    """The positive nodes of n-point (even n) Gauss-Hermite for the standard normal weight, each
    with twice its weight (the integrand is even in v)."""
    z, w = np.polynomial.hermite_e.hermegauss(n)
    w = w / math.sqrt(2.0 * math.pi)
    return tuple((zi, 2.0 * wi) for zi, wi in zip(z.tolist(), w.tolist(), strict=True) if zi > 0)


def _unit_nodes(n: int) -> tuple[tuple[float, float], ...]:
    """n-point Gauss-Legendre on [0, 1]: (node, weight)."""
    return tuple((0.5 * (x + 1.0), 0.5 * w) for x, w in leggauss_nodes(n))


def _on_arc(nodes: tuple[tuple[float, float], ...], top: float) -> list[tuple[float, float, float]]:
    """(weight, sin(theta), cos(theta)) at the nodes' theta = top x."""
    sin, cos = math.sin, math.cos
    return [(w, sin(top * x), cos(top * x)) for x, w in nodes]


_NARROW_NODES = _hermite_half(16)
_WIDE_NODES = _unit_nodes(24)
_WIDER_NODES = _unit_nodes(16)
#: The nodes on the quarter circle (theta up to pi / 2, the Gaussian as wide as R / 8 or more),
#: computed once: the same floats as per call.
_WIDE_QUARTER = tuple(_on_arc(_WIDE_NODES, 0.5 * math.pi))
_WIDER_QUARTER = tuple(_on_arc(_WIDER_NODES, 0.5 * math.pi))
#: s / R below which the isotropic case uses Gauss-Hermite, and above which 16 nodes do.
NARROW = 0.1
WIDE = 0.3


def disk_exceedance_one(
    m1: float, m2: float, c11: float, c12: float, c22: float, radius: float
) -> float:
    """P(|X| > R) for X ~ N((m1, m2), [[c11, c12], [c12, c22]]), one frame: the chance a
    Gaussian image offset leaves the disk of radius R (the on-board P(failure)).

    Units are any, but the same for all: [px, px^2, px], or per metre of focal length
    [px/m, px^2/m^2, px/m] (what counts is the ratio). R <= 0 (or nan) gives 1; a degenerate
    covariance (trace 0) gives 1 outside the circle and 0 inside.

    >>> p = disk_exceedance_one(0.0, 0.0, 4.0, 0.0, 4.0, 2.0)
    >>> abs(p - math.exp(-0.5)) < 1e-9
    True
    """
    if not radius > 0.0:
        return 1.0
    trace = c11 + c22
    a = math.hypot(m1, m2)
    if not trace > 0.0:
        return 1.0 if a > radius else 0.0
    diff = c11 - c22
    root = math.hypot(diff, 2.0 * c12)
    var_u = 0.5 * (trace + root)
    sd = math.sqrt(var_u if var_u > 0.0 else 0.0)
    gap = a - radius
    if gap > FAR * sd:
        return 1.0
    if -gap > FAR * sd:
        return 0.0
    tol = ISOTROPY_TOL * trace
    if abs(diff) <= tol and abs(c12) <= tol:
        return _rice(a, math.sqrt(0.5 * trace), radius)
    return _along_major_axis(m1, m2, c11, c12, c22, radius)


def _rice(a: float, s: float, radius: float) -> float:
    """Isotropic s^2 I, the mean at distance a (module docstring)."""
    erfc, sqrt = math.erfc, math.sqrt
    k = 1.0 / (s * _SQRT2)  # Phi(x / s) = erfc(-x k) / 2
    out = 0.0
    if s < NARROW * radius:
        r2 = radius * radius
        for z, w in _NARROW_NODES:
            v = s * z
            c = sqrt(r2 - v * v)
            out += w * (erfc((c - a) * k) + erfc((c + a) * k))
        p = 0.5 * out  # P(|v| > R) < 1e-23 here
    else:
        wide = s < WIDE * radius
        if SPAN * s < radius:
            top = math.asin(SPAN * s / radius)
            arc: Sequence[tuple[float, float, float]] = _on_arc(
                _WIDE_NODES if wide else _WIDER_NODES, top
            )
        else:
            top = 0.5 * math.pi
            arc = _WIDE_QUARTER if wide else _WIDER_QUARTER
        exp = math.exp
        rs = radius / s
        for w, sin_th, cos_th in arc:
            z = rs * sin_th
            c = radius * cos_th
            out += w * exp(-0.5 * z * z) * (erfc((c - a) * k) + erfc((c + a) * k)) * c
        # Both halves, Phi = erfc / 2, the density's 1 / (s sqrt(2 pi)), and P(|v| > R).
        p = out * top / (s * _SQRT2PI) + erfc(radius * k)
    return 0.0 if p < 0.0 else (1.0 if p > 1.0 else p)


def _ndtr(x: float) -> float:
    """The standard normal CDF."""
    return 0.5 * math.erfc(-x / _SQRT2)


def _along_major_axis(m1: float, m2: float, s11: float, s12: float, s22: float, r: float) -> float:
    """The anisotropic integral (module docstring), in the batch's operation order."""
    half_diff = 0.5 * (s11 - s22)
    root = math.hypot(half_diff, s12)
    mid = 0.5 * (s11 + s22)
    var_u = mid + root if mid + root > 0.0 else 0.0
    # A tiny floor keeps a degenerate (zero-width) Gaussian finite (the batch's).
    floor = 1e-20 * (var_u + r * r + m1 * m1 + m2 * m2)
    var_u = var_u + floor
    var_v = (mid - root if mid - root > 0.0 else 0.0) + floor
    angle = 0.5 * math.atan2(2 * s12, s11 - s22)
    c, sn = math.cos(angle), math.sin(angle)
    alpha = m1 * c + m2 * sn
    beta = -m1 * sn + m2 * c
    sd_u, sd_v = math.sqrt(var_u), math.sqrt(var_v)

    def clip(v: float, lo: float, hi: float) -> float:
        return lo if v < lo else hi if v > hi else v

    lo = math.asin(clip((alpha - SPAN * sd_u) / r, -1.0, 1.0))
    hi = math.asin(clip((alpha + SPAN * sd_u) / r, -1.0, 1.0))
    t0 = math.acos(clip(abs(beta) / r, 0.0, 1.0))
    cuts = (lo, clip(-t0, lo, hi), clip(t0, lo, hi), hi)
    norm = _SQRT2PI * sd_u
    exp, sin, cos = math.exp, math.sin, math.cos
    p_in = 0.0
    for k in range(3):
        t_a = cuts[k]
        half = 0.5 * (cuts[k + 1] - t_a)
        if half == 0.0:
            continue
        acc = 0.0
        for x, w in _AXIS_NODES:
            t = t_a + half * (x + 1.0)
            u = r * sin(t) - alpha
            chord = r * cos(t)
            v_hi = (chord - beta) / sd_v
            v_lo = (-chord - beta) / sd_v
            inside = _ndtr(-v_lo) - _ndtr(-v_hi) if v_lo > 0 else _ndtr(v_hi) - _ndtr(v_lo)
            acc += w * (exp(-0.5 * (u / sd_u) ** 2) / norm) * inside * chord
        p_in += acc * half
    p = 1.0 - p_in
    return 0.0 if p < 0.0 else (1.0 if p > 1.0 else p)

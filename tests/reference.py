"""Independent references for the tests, written from the stated conventions, not from the library.

The camera sits at x in the target-centred frame (TCS) and looks at the predicted target, the
TCS origin, with zero roll (``docs/model.md``, :mod:`uavcine.model.geometry`):

* r3 = -x / |x|                     (optical axis, towards the target)
* r1 = [-x2, x1, 0] / d             (image x, horizontal; d = sqrt(x1^2 + x2^2))
* r1 = -i when d = 0                (straight above/below: the limit from the +j side, Eq 13)
* r2 = r3 x r1                      (image y)

The target really ends up at q / F (q the velocity deviation [m/s], F the frame rate [Hz]). The
pinhole model images it at x_im = f r1.(p - x) / r3.(p - x) and y_im likewise with r2, so its
distance from the image centre, sqrt((x_im/s_x)^2 + (y_im/s_y)^2) [px], is linear in f, and the
focal length at which it equals R_max is R_max * depth / sqrt((r1.p'/s_x)^2 + (r2.p'/s_y)^2) with
p' = q/F - x. Depth <= 0 (the deviated target at or behind the camera): 0. No image motion: +inf.

Two copies: :func:`fmax_brute_force` in 60-digit decimal arithmetic (a reference for one sample,
free of float64 rounding) and :func:`fmax_brute_force_np`, the same steps vectorised in float64 for
large random batches.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from decimal import Decimal, localcontext

import numpy as np
from hypothesis import settings
from hypothesis import strategies as st
from numpy.typing import ArrayLike, NDArray

_PREC = 60


def _dec(v: float) -> Decimal:
    return Decimal(float(v))  # exact conversion of the float64 value


def _rotation_dec(x: Sequence[Decimal]) -> tuple[tuple[Decimal, ...], ...]:
    x1, x2, x3 = x
    norm = (x1 * x1 + x2 * x2 + x3 * x3).sqrt()
    r3 = (-x1 / norm, -x2 / norm, -x3 / norm)
    d = (x1 * x1 + x2 * x2).sqrt()
    r1 = (-x2 / d, x1 / d, Decimal(0)) if d != 0 else (Decimal(-1), Decimal(0), Decimal(0))
    r2 = (
        r3[1] * r1[2] - r3[2] * r1[1],
        r3[2] * r1[0] - r3[0] * r1[2],
        r3[0] * r1[1] - r3[1] * r1[0],
    )
    return r1, r2, r3


def camera_coordinates(x: ArrayLike, point: ArrayLike) -> tuple[float, float, float]:
    """R (point - x) for the look-at rotation of a camera at ``x`` (TCS), in decimal arithmetic."""
    with localcontext() as ctx:
        ctx.prec = _PREC
        xd = [_dec(v) for v in np.asarray(x, dtype=float)]
        pd = [_dec(v) for v in np.asarray(point, dtype=float)]
        rel = [p - c for p, c in zip(pd, xd, strict=True)]
        r1, r2, r3 = (
            float(sum(r * v for r, v in zip(row, rel, strict=True))) for row in _rotation_dec(xd)
        )
        return r1, r2, r3


def fmax_brute_force(
    x: ArrayLike, q: ArrayLike, fps: float, r_max: float, sx: float, sy: float
) -> float:
    """f_max [m] for one sample by projecting the deviated target (60-digit decimals)."""
    with localcontext() as ctx:
        ctx.prec = _PREC
        xd = [_dec(v) for v in np.asarray(x, dtype=float)]
        qd = [_dec(v) for v in np.asarray(q, dtype=float)]
        f = _dec(fps)
        p = [qi / f - xi for qi, xi in zip(qd, xd, strict=True)]  # deviated target - camera
        r1, r2, r3 = _rotation_dec(xd)
        u, v, depth = (sum(a * b for a, b in zip(row, p, strict=True)) for row in (r1, r2, r3))
        if depth <= 0:
            return 0.0
        # offset(f) = f / depth * sqrt((u/s_x)^2 + (v/s_y)^2) = R_max, solved for f
        spread = ((u / _dec(sx)) ** 2 + (v / _dec(sy)) ** 2).sqrt()
        # r1.x = r2.x = 0 holds to ~1e-60 relative here, not exactly: below 1e-45 of |p| the
        # image offset is rounding, i.e. the target does not move in the image.
        scale = (sum(c * c for c in p).sqrt()) / min(_dec(sx), _dec(sy))
        if spread <= Decimal("1e-45") * scale:
            return math.inf
        return float(_dec(r_max) * depth / spread)


def offset_px(
    x: ArrayLike, q: ArrayLike, focal_length: float, fps: float, sx: float, sy: float
) -> float:
    """Distance [px] of the deviated target's image from the image centre; inf behind the camera."""
    u, v, depth = camera_coordinates(x, np.asarray(q, dtype=float) / fps)
    if depth <= 0:
        return math.inf
    return focal_length / depth * math.hypot(u / sx, v / sy)


def condition_number(x: ArrayLike, q: ArrayLike, fps: float) -> float:
    """How much float64 rounding a correct Eq (1) implementation may amplify, roughly.

    1 / sin(angle between q and the line of sight) (the image motion is a small difference when q
    is nearly radial) times |F|x|^2| + |q.x| over |F|x|^2 - q.x| (the depth is a small difference
    when the deviated target is near the camera's image plane). inf when either vanishes.
    """
    xa, qa = np.asarray(x, dtype=float), np.asarray(q, dtype=float)
    nx, nq = float(np.linalg.norm(xa)), float(np.linalg.norm(qa))
    cross = float(np.linalg.norm(np.cross(xa, qa)))
    dot = float(xa @ qa)
    depth = fps * nx * nx - dot
    if cross == 0 or depth == 0:
        return math.inf
    return (nx * nq / cross) * (fps * nx * nx + abs(dot)) / abs(depth)


def look_at_rows_np(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """The same rotation for camera positions x, shape (N, 3) -> (N, 3, 3), float64."""
    norm = np.sqrt(np.sum(x * x, axis=-1))
    r3 = -x / norm[:, None]
    d = np.sqrt(x[:, 0] ** 2 + x[:, 1] ** 2)
    r1 = np.zeros_like(x)
    side = d > 0
    r1[side, 0] = -x[side, 1] / d[side]
    r1[side, 1] = x[side, 0] / d[side]
    r1[~side, 0] = -1.0
    r2 = np.cross(r3, r1)
    return np.stack([r1, r2, r3], axis=1)


def fmax_brute_force_np(
    x: NDArray[np.float64],
    q: NDArray[np.float64],
    fps: float,
    r_max: ArrayLike,
    sx: float,
    sy: float,
) -> NDArray[np.float64]:
    """Vectorised float64 brute force for (N, 3) rows: the steps of :func:`fmax_brute_force`."""
    rows = look_at_rows_np(x)
    pc = np.einsum("nij,nj->ni", rows, q / fps - x)
    spread = np.hypot(pc[:, 0] / sx, pc[:, 1] / sy)
    depth = pc[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.asarray(r_max) * depth / spread
    # r2.x is rounding (~1e-16 |x|), not 0: below 1e-13 |p| the target does not move in the image
    still = spread <= 1e-13 * np.linalg.norm(q / fps - x, axis=-1) / min(sx, sy)
    f = np.where(still, np.inf, f)
    return np.where(depth > 0, f, 0.0)


# --- hypothesis strategies: distances 2-200 m, |q| <= 20 m/s ------------------------------------

SETTINGS = settings(max_examples=200, deadline=None)


def _snap(v: float) -> float:
    # Components below 1e-9 m are set to 0: x1^2 + x2^2 underflows below ~1e-154 m, which turns a
    # camera a hair off the vertical into one straight above it (a different limit when s_x != s_y).
    return 0.0 if abs(v) < 1e-9 else v


_unit = st.floats(-1.0, 1.0, allow_nan=False, allow_subnormal=False).map(_snap)


@st.composite
def directions(draw: st.DrawFn) -> NDArray[np.float64]:
    """Unit vectors; hypothesis likes exact zeros, so the axes (straight above) come up often."""
    v = np.array([draw(_unit), draw(_unit), draw(_unit)])
    n = float(np.linalg.norm(v))
    if n < 0.1:  # rather than rejecting the draw: straight up
        return np.array([0.0, 0.0, 1.0])
    return v / n


@st.composite
def positions(draw: st.DrawFn, lo: float = 2.0, hi: float = 200.0) -> NDArray[np.float64]:
    """UAV positions in TCS [m] at a distance in [lo, hi] from the target."""
    return draw(directions()) * draw(st.floats(lo, hi))


@st.composite
def deviations(draw: st.DrawFn, hi: float = 20.0) -> NDArray[np.float64]:
    """Velocity deviations [m/s]: 0 (one draw in ten), or 1e-3 <= |q| <= hi."""
    if draw(st.integers(0, 9)) == 0:
        return np.zeros(3)
    return draw(directions()) * draw(st.floats(1e-3, hi))


frame_rates = st.floats(10.0, 120.0)
pixel_sizes = st.floats(1e-6, 1e-5)
search_radii = st.floats(5.0, 1000.0)

"""The tracker-aware rule's limit: the longest focal length at which the target's image at t + 1
stays within a tracker's reach R of where the tracker searches (docs/model.md, "The
tracker-aware rule").

The gimbal points at the predicted target, so at t + 1 the true target's image sits at
o_{t+1} = f G from the principal point [px], f the focal length used and G
(:func:`image_motion_per_m`) the vector form of Eq (1): Eq (1) is |o_{t+1}| <= R solved for f,
so f_R = R / |G|. The tracker searches about its box from frame t, o_t [px]. On a zoom step
(f_{t+1} != f_t) an OpenCV tracker searches about o_t *in pixels*, not about o_t rescaled about
the centre to s o_t, s = f_{t+1} / f_t (measured: :mod:`uavcine.experiments.zoom_step`), so
what it must follow is

    D = o_{t+1} - o_t = f G - o_t.

**Exact limit** (:func:`pixel_search_limit`, the box vector known): |f G - o_t|^2 = R^2 is the
quadratic f^2 |G|^2 - 2 f b + |o_t|^2 - R^2 = 0, b = G . o_t, discriminant
b^2 + |G|^2 (R^2 - |o_t|^2). f_max is its largest root:

* |o_t| < R (the usual case): one positive root, f_max = (b + sqrt(.)) / |G|^2, computed as
  (R^2 - |o_t|^2) / (sqrt(.) - b) when b < 0 (no cancellation); every f in (0, f_max] holds,
  so f_s <= f_max is the whole decision, as for Eq (6). G = 0 (the target does not move in the
  image): +inf.
* |o_t| >= R, b > 0 and a real root: the box is beyond the reach of the centre, so the shortest
  focal lengths lose the target (the recentring alone moves it |o_t|), but the target moving
  towards the box comes back within R for f in [f_lo, f_max] (f_lo the smaller root): a
  persistent offset, e.g. a lagging gimbal. The rule reports f_max; f_s < f_lo, which the one
  bound does not express, would be called feasible (1.2 % of the closed loop's frames,
  docs/model.md).
* |o_t| >= R otherwise (no real root: the target never comes within R of the box; b <= 0: it
  moves away from it; G = 0: it stays |o_t| away): 0.
* R = 0 or the deviated target at or behind the camera (G = +inf, Eq 1's f_max = 0): 0.

**Triangle bound** (:func:`triangle_limit`, only |o_t| known): |D| <= f |G| + |o_t| <= R gives
f_max = (R - |o_t|) / |G| = f_R (1 - |o_t| / R), 0 for |o_t| >= R; it is the exact limit when
G is antiparallel to o_t and at most it otherwise.

**Rescaled search** (:func:`rescaled_search_limit`, the hypothesis the experiment rejects, kept
for comparison): D = f (G - A), A = o_t / f_t [px/m], so f_max = R / |G - A| in closed form.

Every function here is elementwise on floats or arrays (numpy broadcasting): the batch paths and
the on-line monitor call the same ones.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from uavcine.model.geometry import pixel_size_pair
from uavcine.util.validation import FloatArray

__all__ = [
    "ImageMotion",
    "image_motion_per_m",
    "pixel_search_limit",
    "rescaled_search_limit",
    "servoed_image_per_m",
    "tracker_f_max",
    "tracker_f_max_radii",
    "triangle_limit",
]

#: A float for float inputs, an array for arrays.
Num = FloatArray | float


class ImageMotion(NamedTuple):
    """G = o_{t+1} / f [px/m]: the true target's image offset from the principal point at t + 1
    per metre of focal length, along image x (right) and y (down); +inf where the deviated
    target is at or behind the camera."""

    u: Num
    v: Num


def _out(value: FloatArray) -> Num:
    return float(value) if value.ndim == 0 else value


def image_motion_per_m(
    x1: ArrayLike,
    x2: ArrayLike,
    x3: ArrayLike,
    q1: ArrayLike,
    q2: ArrayLike,
    q3: ArrayLike,
    *,
    fps: float,
    pixel_size: ArrayLike,
) -> ImageMotion:
    """G (:class:`ImageMotion`), the vector form of Eq (1), for the camera at x = (x1, x2, x3)
    in TCS at t + 1 [m] looking at the origin (zero-roll look-at, docs/model.md "Gimbal") and the
    velocity deviation q [m/s] in TCS axes, F = ``fps``:

        G = (r1 . q, r2 . q) / (F depth) / (s_x, s_y),   F depth = (F |x|^2 - q . x) / |x|,
        r1 . q = q_t = q2 u1 - q1 u2,   r2 . q = (x3 q_r - q3 d) / |x|,

    u = (x1, x2) / d, q_r = q1 u1 + q2 u2, d = sqrt(x1^2 + x2^2); straight above or below
    (d = 0) u = (0, 1), the limit from +j (r1 = -i, as in Eq 13). |G| = R / f_R for Eq (1)'s
    f_R at any radius R. Floats or arrays (broadcast); floats take a scalar path of the same
    arithmetic (the on-line monitor's: no arrays)."""
    sx, sy = _pair(pixel_size)
    if _floats(x1, x2, x3, q1, q2, q3):
        return ImageMotion(*_image_motion_scalar(x1, x2, x3, q1, q2, q3, fps, sx, sy))  # type: ignore[arg-type]
    a1, a2, a3 = (np.asarray(v, dtype=np.float64) for v in (x1, x2, x3))
    b1, b2, b3 = (np.asarray(v, dtype=np.float64) for v in (q1, q2, q3))
    d2 = a1 * a1 + a2 * a2
    n2 = d2 + a3 * a3
    d = np.sqrt(d2)
    n = np.sqrt(n2)
    above = d2 == 0.0
    safe_d = np.where(above, 1.0, d)
    u1 = np.where(above, 0.0, a1 / safe_d)
    u2 = np.where(above, 1.0, a2 / safe_d)
    depth = fps * n2 - (b1 * a1 + b2 * a2 + b3 * a3)  # F |x| depth: > 0 in front of the camera
    front = depth > 0.0
    inv = np.where(front, 1.0 / np.where(front, depth, 1.0), np.inf)
    with np.errstate(invalid="ignore"):
        gu = np.where(front, (b2 * u1 - b1 * u2) * n * inv / sx, np.inf)
        gv = np.where(front, (a3 * (b1 * u1 + b2 * u2) - b3 * d) * inv / sy, np.inf)
    return ImageMotion(_out(gu), _out(gv))


def servoed_image_per_m(
    cam_from_tcs: ArrayLike, x: ArrayLike, q: ArrayLike, *, fps: float, pixel_size: ArrayLike
) -> ImageMotion:
    """H = o_{t+1} / f [px/m] for a camera at x (..., 3) in TCS at t + 1 [m] whose gimbal is not
    on the prediction but at the rotation ``cam_from_tcs`` (..., 3, 3) (the servoed gimbal,
    ``aim: visual``; docs/model.md, "The rule for a servoed camera"), q (..., 3) [m/s] the
    deviation from the prediction in TCS axes, F = ``fps``:

        H = (r1 . (q / F - x), r2 . (q / F - x)) / (r3 . (q / F - x)) / (s_x, s_y)
          = c + G',

    c = (r1 . x, r2 . x) / (r3 . x) / (s_x, s_y) with the sign of -x: where the predicted subject
    sits in that camera (the servo's residual and its latency), G' the deviation's image motion,
    Eq (1)'s G when the gimbal is on the prediction (c = 0). Exact (no linearisation); +inf where
    the deviated subject is at or behind the camera."""
    r = np.asarray(cam_from_tcs, dtype=np.float64)
    rel = np.asarray(q, dtype=np.float64) / fps - np.asarray(x, dtype=np.float64)
    pc = np.matmul(r, rel[..., None])[..., 0]
    sx, sy = _pair(pixel_size)
    depth = pc[..., 2]
    front = depth > 0.0
    inv = np.where(front, 1.0 / np.where(front, depth, 1.0), np.inf)
    with np.errstate(invalid="ignore"):
        hu = np.where(front, pc[..., 0] * inv / sx, np.inf)
        hv = np.where(front, pc[..., 1] * inv / sy, np.inf)
    return ImageMotion(_out(hu), _out(hv))


_SCALARS = frozenset((float, int, np.float64))


def _floats(*values: object) -> bool:
    """Every value is a Python or numpy float (or an int): the scalar path."""
    return _SCALARS.issuperset(map(type, values))


def _pair(pixel_size: ArrayLike) -> tuple[float, float]:
    if type(pixel_size) is tuple and len(pixel_size) == 2 and _floats(*pixel_size):
        return pixel_size
    return pixel_size_pair(pixel_size)


def _image_motion_scalar(
    x1: float,
    x2: float,
    x3: float,
    q1: float,
    q2: float,
    q3: float,
    fps: float,
    sx: float,
    sy: float,
) -> tuple[float, float]:
    """:func:`image_motion_per_m` for floats, in the array path's order of operations: (u, v)."""
    d2 = x1 * x1 + x2 * x2
    n2 = d2 + x3 * x3
    d = math.sqrt(d2)
    n = math.sqrt(n2)
    if d2 == 0.0:
        u1, u2 = 0.0, 1.0
    else:
        u1, u2 = x1 / d, x2 / d
    depth = fps * n2 - (q1 * x1 + q2 * x2 + q3 * x3)
    if not depth > 0.0:
        return (math.inf, math.inf)
    inv = 1.0 / depth
    return ((q2 * u1 - q1 * u2) * n * inv / sx, (x3 * (q1 * u1 + q2 * u2) - q3 * d) * inv / sy)


def pixel_search_limit(
    g_u: ArrayLike, g_v: ArrayLike, box_u: ArrayLike, box_v: ArrayLike, radius_px: ArrayLike
) -> Num:
    """f_max [m], the largest root of |f G - o_t| = R (module docstring), with
    G = (``g_u``, ``g_v``) [px/m] (:func:`image_motion_per_m`), the tracker's box at frame t
    o_t = (``box_u``, ``box_v``) [px from the principal point] and the reach R = ``radius_px``;
    0 where there is none. Floats or arrays (broadcast).

    >>> pixel_search_limit(1000.0, 0.0, 0.0, 0.0, 100.0)  # o_t = 0: Eq (1), R / |G|
    0.1
    >>> pixel_search_limit(1000.0, 0.0, 50.0, 0.0, 100.0)  # along G: (R + |o_t|) / |G|
    0.15
    >>> pixel_search_limit(1000.0, 0.0, -50.0, 0.0, 100.0), pixel_search_limit(1.0, 0, 0, 100, 50.0)
    (0.05, 0.0)
    """
    if _floats(g_u, g_v, box_u, box_v, radius_px):
        return _pixel_search_scalar(g_u, g_v, box_u, box_v, radius_px)  # type: ignore[arg-type]
    gu, gv, ou, ov, r = (
        np.asarray(v, dtype=np.float64) for v in (g_u, g_v, box_u, box_v, radius_px)
    )
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        g2 = gu * gu + gv * gv
        b = gu * ou + gv * ov
        slack = r * r - (ou * ou + ov * ov)  # R^2 - |o_t|^2 > 0: the box within R of the centre
        disc = b * b + g2 * slack
        sq = np.sqrt(np.maximum(disc, 0.0))
        root = np.where(b > 0.0, (b + sq) / g2, slack / (sq - b))
        # The largest root is > 0 when |o_t| < R, or when |o_t| >= R with b > 0 and disc >= 0.
        has = (slack > 0.0) | ((b > 0.0) & (disc >= 0.0))
        out = np.where(has, root, 0.0)
        out = np.where(g2 == 0.0, np.where(slack > 0.0, np.inf, 0.0), out)
        out = np.where((r > 0.0) & np.isfinite(g2), out, 0.0)
    return _out(out)


def _pixel_search_scalar(gu: float, gv: float, ou: float, ov: float, r: float) -> float:
    """:func:`pixel_search_limit` for floats (:func:`_pixel_search_each` of one reach)."""
    return _pixel_search_each(gu, gv, (ou,), (ov,), (r,))[0]


def _pixel_search_each(
    gu: float,
    gv: float,
    box_u: float | Sequence[float],
    box_v: float | Sequence[float],
    radii: Sequence[float],
) -> list[float]:
    """:func:`pixel_search_limit` of one G for each (box, reach), on floats, in the array
    path's order of operations; a float box is the one box of every reach (|o_t|^2 and
    G . o_t once: the same floats as per reach)."""
    g2 = gu * gu + gv * gv
    if not g2 < math.inf:  # behind the camera (or NaN)
        return [0.0] * len(radii)
    per_reach = not (isinstance(box_u, (int, float)) and isinstance(box_v, (int, float)))
    if per_reach:
        us: Sequence[float] = box_u  # type: ignore[assignment]
        vs: Sequence[float] = box_v  # type: ignore[assignment]
        if not len(us) == len(vs) == len(radii):
            raise ValueError(f"{len(radii)} reaches but {len(us)} and {len(vs)} box coordinates")
    else:
        o2 = box_u * box_u + box_v * box_v  # type: ignore[operator]
        b = gu * box_u + gv * box_v  # type: ignore[operator]
        bb = b * b
    out: list[float] = []
    append = out.append
    for i, r in enumerate(radii):
        if not r > 0.0:  # no reach
            append(0.0)
            continue
        if per_reach:
            ou, ov = us[i], vs[i]
            o2 = ou * ou + ov * ov
            b = gu * ou + gv * ov
            bb = b * b
        slack = r * r - o2
        if g2 == 0.0:
            append(math.inf if slack > 0.0 else 0.0)
            continue
        disc = bb + g2 * slack
        if slack > 0.0 or (b > 0.0 and disc >= 0.0):
            sq = math.sqrt(disc if disc > 0.0 else 0.0)
            append((b + sq) / g2 if b > 0.0 else slack / (sq - b))
        else:
            append(0.0)
    return out


def triangle_limit(f_r: ArrayLike, radius_px: ArrayLike, box_offset_px: ArrayLike) -> Num:
    """f_max = f_R (1 - |o_t| / R) [m] (module docstring), the triangle bound where only
    |o_t| = ``box_offset_px`` [px] is known; ``f_r`` is Eq (1) at R = ``radius_px``. 0 for
    |o_t| >= R or R = 0; +inf where f_R = +inf and |o_t| < R. Floats or arrays.

    >>> triangle_limit(0.2, 100.0, 0.0), triangle_limit(0.2, 100.0, 50.0)
    (0.2, 0.1)
    >>> triangle_limit(0.2, 100.0, 100.0)
    0.0
    """
    f, r, o = (np.asarray(v, dtype=np.float64) for v in (f_r, radius_px, box_offset_px))
    with np.errstate(invalid="ignore", divide="ignore"):
        spare = np.where(r > 0.0, 1.0 - o / np.where(r > 0.0, r, 1.0), 0.0)
        out = np.where(spare > 0.0, np.where(np.isinf(f), np.inf, f * spare), 0.0)
    return _out(out)


def rescaled_search_limit(
    g_u: ArrayLike, g_v: ArrayLike, a_u: ArrayLike, a_v: ArrayLike, radius_px: ArrayLike
) -> Num:
    """f_max = R / |G - A| [m] for a search about o_t rescaled to s o_t (module docstring), with
    A = o_t / f_t = (``a_u``, ``a_v``) [px/m]; +inf where G = A, 0 where R = 0 or G = +inf.
    Floats or arrays.

    >>> rescaled_search_limit(1000.0, 0.0, 500.0, 0.0, 100.0)
    0.2
    """
    gu, gv, au, av, r = (np.asarray(v, dtype=np.float64) for v in (g_u, g_v, a_u, a_v, radius_px))
    with np.errstate(invalid="ignore", divide="ignore"):
        gap = np.hypot(gu - au, gv - av)
        out = np.where(gap == 0.0, np.inf, r / gap)
        out = np.where((r > 0.0) & np.isfinite(gap), out, 0.0)
    return _out(out)


def tracker_f_max(
    x1: ArrayLike,
    x2: ArrayLike,
    x3: ArrayLike,
    q1: ArrayLike,
    q2: ArrayLike,
    q3: ArrayLike,
    box_u: ArrayLike,
    box_v: ArrayLike,
    radius_px: ArrayLike,
    *,
    fps: float,
    pixel_size: ArrayLike,
) -> Num:
    """The tracker-aware rule's exact f_max [m]: :func:`pixel_search_limit` of
    :func:`image_motion_per_m` at x (TCS at t + 1) [m] and q [m/s], with the box o_t [px] and
    the reach R [px]. Floats or arrays (broadcast): the batch rule (:func:`uavcine.model.
    feasibility.rule_f_max`) and the on-line monitor call this one function."""
    if _floats(x1, x2, x3, q1, q2, q3, box_u, box_v, radius_px):
        sx, sy = _pair(pixel_size)
        gu, gv = _image_motion_scalar(x1, x2, x3, q1, q2, q3, fps, sx, sy)  # type: ignore[arg-type]
        return _pixel_search_scalar(gu, gv, box_u, box_v, radius_px)  # type: ignore[arg-type]
    g = image_motion_per_m(x1, x2, x3, q1, q2, q3, fps=fps, pixel_size=pixel_size)
    return pixel_search_limit(g.u, g.v, box_u, box_v, radius_px)


def tracker_f_max_radii(
    x1: float,
    x2: float,
    x3: float,
    q1: float,
    q2: float,
    q3: float,
    box_u: float | Sequence[float],
    box_v: float | Sequence[float],
    radii: Sequence[float],
    *,
    fps: float,
    sx: float,
    sy: float,
) -> list[float]:
    """:func:`tracker_f_max` of one frame for several reaches, on Python floats: G at x (TCS at
    t + 1) [m] and q [m/s] computed once, then :func:`pixel_search_limit` per reach R [px]
    (``radii``) with its box o_t [px] (``box_u``, ``box_v``: one per reach, or floats, one box
    for all); pixel size
    ``sx``, ``sy`` [m]. Each value is :func:`tracker_f_max`'s to the bit (the same scalar
    arithmetic): the on-board kernel's (:mod:`uavcine.loop.onboard`)."""
    gu, gv = _image_motion_scalar(x1, x2, x3, q1, q2, q3, fps, sx, sy)
    return _pixel_search_each(gu, gv, box_u, box_v, radii)

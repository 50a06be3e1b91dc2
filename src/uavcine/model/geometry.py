"""Frames, the look-at gimbal and the pinhole projection (paper Sections 2 and 4, Eqs 7-9).

Conventions (all stated once, in ``docs/model.md``, and tested in ``tests/test_geometry.py``):

* **WCS**, the world frame: a local East-North-Up tangent frame, right-handed; axis i east, j north,
  k up; metres.
* **TCS**, the target-centred frame at one time instant: origin at the target, k up, i the
  horizontal projection of the target velocity normalised, j = k x i (to the target's left). It is
  defined by the target position and the *heading* psi, the angle of i from WCS east towards north
  [rad]. Velocities are expressed in TCS *axes* (rotated, not made relative to the target).
* **Camera frame**: rows r1, r2, r3 of the rotation ``cam_from_frame``. r3 is the optical axis
  (towards the looked-at point), r1 the image x axis (to the right in the image, horizontal: zero
  roll), r2 = r3 x r1 the image y axis (down in the image). Right-handed, det = +1.
* **Straight above or below the target** the horizontal look direction vanishes and r1 is not
  unique. We choose r1 = -i of the frame the look vector is given in: the limit approached from the
  +j side, which is the paper's Eq (13) (R = diag(-1, 1, -1) for a camera above the target). In TCS
  the image x axis then lies along the direction of travel, as the paper's VTS form (Eq 2) assumes.
* **Pixels**: u right, v down, principal point at the image centre ((W - 1)/2, (H - 1)/2) with pixel
  centres at integer coordinates (OpenCV). Eqs (7)-(8) carry a minus sign (Trucco & Verri's image
  axes point the other way): that mirrors the image about its centre and changes no distance from
  the centre, so no f_max. We use the OpenCV sign, which is what a renderer and a tracker see.
* **Behind the camera**: a point at or behind the image plane (depth <= 0) has no image. Its pixel
  coordinates and its distance from the image centre are +inf, never NaN: an explicit "lost".
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from uavcine.util.validation import (
    FloatArray,
    as_finite,
    as_positive,
    as_vectors,
    nonnegative_float,
)

__all__ = [
    "cam_from_wcs",
    "headings_from_velocities",
    "image_offsets_px",
    "image_size_pair",
    "look_at_rotation",
    "pixel_size_pair",
    "project_points",
    "tcs_from_wcs_points",
    "tcs_from_wcs_rotation",
    "tcs_from_wcs_vectors",
    "wcs_from_tcs_points",
    "wcs_from_tcs_vectors",
]


def headings_from_velocities(velocities: ArrayLike, *, min_speed: float = 0.1) -> FloatArray:
    """Heading psi of the TCS i axis for a time series of target velocities.

    Parameters
    ----------
    velocities : array_like, shape (..., N, 3)
        Target velocities in WCS [m/s], time along axis -2.
    min_speed : float
        Horizontal speed [m/s] below which the heading is undefined (a standing target, or a
        noise-dominated velocity estimate); such samples keep the last defined heading, and
        samples before the first defined one take that first heading.

    Returns
    -------
    ndarray, shape (..., N)
        psi = atan2(v_j, v_i) [rad], in (-pi, pi].

    Raises
    ------
    ValueError
        If a series never exceeds ``min_speed``: its TCS has no i axis at all.
    """
    v = as_vectors(velocities, "velocities")
    min_speed = nonnegative_float(min_speed, "min_speed")
    if v.ndim < 2:
        raise ValueError(f"'velocities' must have shape (..., N, 3): got {v.shape}")
    psi = np.arctan2(v[..., 1], v[..., 0])
    ok = np.hypot(v[..., 0], v[..., 1]) >= min_speed
    if not ok.any(axis=-1).all():
        raise ValueError(
            f"'velocities': a series never reaches the horizontal speed {min_speed} m/s, "
            "so its heading (the TCS i axis) is undefined"
        )
    # Forward-fill: the index of the last defined sample at or before each n, then back-fill.
    n = psi.shape[-1]
    idx = np.where(ok, np.arange(n), -1)
    np.maximum.accumulate(idx, axis=-1, out=idx)
    first = np.argmax(ok, axis=-1)[..., None]
    idx = np.where(idx < 0, first, idx)
    return np.take_along_axis(psi, idx, axis=-1)


def tcs_from_wcs_rotation(heading: ArrayLike) -> FloatArray:
    """Rotation matrix taking WCS vector components to TCS components.

    Parameters
    ----------
    heading : array_like, shape (...)
        psi [rad], the angle of the TCS i axis from east towards north.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        Rows are the TCS axes i, j, k expressed in WCS.
    """
    psi = as_finite(heading, "heading")
    c, s = np.cos(psi), np.sin(psi)
    zero, one = np.zeros_like(psi), np.ones_like(psi)
    rows = [
        np.stack([c, s, zero], axis=-1),
        np.stack([-s, c, zero], axis=-1),
        np.stack([zero, zero, one], axis=-1),
    ]
    return np.stack(rows, axis=-2)


def tcs_from_wcs_vectors(vectors: ArrayLike, heading: ArrayLike) -> FloatArray:
    """Express WCS vectors (velocities, displacements) in TCS axes, shape (..., 3)."""
    v = as_vectors(vectors, "vectors")
    r = _heading_rotation(heading, v)
    return np.einsum("...ij,...j->...i", r, v)


def wcs_from_tcs_vectors(vectors: ArrayLike, heading: ArrayLike) -> FloatArray:
    """Express TCS vectors in WCS axes, shape (..., 3): the inverse of ``tcs_from_wcs_vectors``."""
    v = as_vectors(vectors, "vectors")
    r = _heading_rotation(heading, v)
    return np.einsum("...ji,...j->...i", r, v)


def _heading_rotation(heading: ArrayLike, v: FloatArray) -> FloatArray:
    """tcs_from_wcs_rotation(heading), checked to broadcast against vectors ``v`` (..., 3)."""
    r = tcs_from_wcs_rotation(heading)
    try:
        np.broadcast_shapes(v.shape[:-1], r.shape[:-2])
    except ValueError:
        raise ValueError(
            f"'vectors' {v.shape} and 'heading' {r.shape[:-2]} do not broadcast together"
        ) from None
    return r


def tcs_from_wcs_points(points: ArrayLike, target: ArrayLike, heading: ArrayLike) -> FloatArray:
    """Positions in TCS, x = R (p - target), shape (..., 3) [m]."""
    p = as_vectors(points, "points")
    o = as_vectors(target, "target")
    return tcs_from_wcs_vectors(p - o, heading)


def wcs_from_tcs_points(points: ArrayLike, target: ArrayLike, heading: ArrayLike) -> FloatArray:
    """Positions in WCS, p = target + R^T x, shape (..., 3) [m]."""
    o = as_vectors(target, "target")
    return o + wcs_from_tcs_vectors(points, heading)


def look_at_rotation(look: ArrayLike) -> FloatArray:
    """Zero-roll gimbal rotation for a look vector.

    Parameters
    ----------
    look : array_like, shape (..., 3)
        o = l - x, from the camera to the looked-at point, in any frame whose k axis is up [m].

    Returns
    -------
    ndarray, shape (..., 3, 3)
        ``cam_from_frame``: rows r1 (image x, horizontal), r2 = r3 x r1 (image y, down),
        r3 = o / |o| (optical axis). With the camera at x and the target at the origin of TCS
        (o = -x) this is the orientation Eq (1) assumes: r1 = [-x2, x1, 0] / d.

    Raises
    ------
    ValueError
        If some |o| = 0: the camera sits on the point it looks at.
    """
    o = as_vectors(look, "look")
    norm = np.linalg.norm(o, axis=-1)
    if (norm == 0).any():
        raise ValueError("'look' must be non-zero: the camera is at the point it looks at")
    r3 = o / norm[..., None]
    d = np.hypot(o[..., 0], o[..., 1])
    above = d == 0
    safe_d = np.where(above, 1.0, d)
    # r1 = (o2, -o1, 0) / d: horizontal, to the right of the view. Straight above/below: -i.
    r1 = np.stack([o[..., 1] / safe_d, -o[..., 0] / safe_d, np.zeros_like(d)], axis=-1)
    r1 = np.where(above[..., None], np.array([-1.0, 0.0, 0.0]), r1)
    r2 = np.cross(r3, r1)
    return np.stack([r1, r2, r3], axis=-2)


def cam_from_wcs(camera_wcs: ArrayLike, target_wcs: ArrayLike, heading: ArrayLike) -> FloatArray:
    """Gimbal rotation in WCS for a camera looking at the target, shape (..., 3, 3).

    The straight-above convention is applied in TCS (image x along the direction of travel), so a
    camera above the target keeps the orientation that the TCS formulas assume.
    """
    x = tcs_from_wcs_points(camera_wcs, target_wcs, heading)
    return look_at_rotation(-x) @ tcs_from_wcs_rotation(heading)


def project_points(
    points: ArrayLike,
    camera_position: ArrayLike,
    cam_from_frame: ArrayLike,
    focal_length: ArrayLike,
    pixel_size: ArrayLike,
    image_size_px: tuple[int, int],
) -> FloatArray:
    """Pinhole projection to pixel coordinates (Eqs 7-9, OpenCV sign; see the module notes).

    Parameters
    ----------
    points : array_like, shape (..., 3)
        Scene points [m], in the same frame as ``camera_position`` and ``cam_from_frame``.
    camera_position : array_like, shape (..., 3)
        Camera centre [m].
    cam_from_frame : array_like, shape (..., 3, 3)
        Rows r1, r2, r3 (see ``look_at_rotation``).
    focal_length : array_like, shape (...)
        f [m].
    pixel_size : float or array_like of shape (2,)
        (s_x, s_y) [m]; a scalar means square pixels.
    image_size_px : (int, int)
        (W, H) [px].

    Returns
    -------
    ndarray, shape (..., 2)
        (u, v) [px]: u = o_x + f/s_x * (r1.(p - x)) / (r3.(p - x)), likewise v with r2 and s_y.
        +inf for points at or behind the camera (depth <= 0).
    """
    p = as_vectors(points, "points")
    x = as_vectors(camera_position, "camera_position")
    rot = _as_rotations(cam_from_frame, "cam_from_frame")
    f = as_positive(focal_length, "focal_length")
    sx, sy = pixel_size_pair(pixel_size)
    w, h = image_size_pair(image_size_px)
    pc = np.einsum("...ij,...j->...i", rot, p - x)
    depth = pc[..., 2]
    front = depth > 0
    safe = np.where(front, depth, 1.0)
    u = np.where(front, (w - 1) / 2 + f / sx * pc[..., 0] / safe, np.inf)
    v = np.where(front, (h - 1) / 2 + f / sy * pc[..., 1] / safe, np.inf)
    return np.stack([u, v], axis=-1)


def image_offsets_px(
    points: ArrayLike,
    camera_position: ArrayLike,
    cam_from_frame: ArrayLike,
    focal_length: ArrayLike,
    pixel_size: ArrayLike,
) -> FloatArray:
    """Distance of each projected point from the principal point [px], shape (...).

    sqrt((x_im / s_x)^2 + (y_im / s_y)^2) with x_im, y_im of Eq (9); +inf behind the camera.
    """
    p = as_vectors(points, "points")
    x = as_vectors(camera_position, "camera_position")
    rot = _as_rotations(cam_from_frame, "cam_from_frame")
    f = as_positive(focal_length, "focal_length")
    sx, sy = pixel_size_pair(pixel_size)
    pc = np.einsum("...ij,...j->...i", rot, p - x)
    depth = pc[..., 2]
    front = depth > 0
    safe = np.where(front, depth, 1.0)
    r = f / safe * np.hypot(pc[..., 0] / sx, pc[..., 1] / sy)
    return np.where(front, r, np.inf)


def _as_rotations(value: ArrayLike, name: str) -> FloatArray:
    """A finite float array of shape (..., 3, 3)."""
    rot = as_finite(value, name)
    if rot.ndim < 2 or rot.shape[-2:] != (3, 3):
        raise ValueError(f"'{name}' must have shape (..., 3, 3): got {rot.shape}")
    return rot


def image_size_pair(value: tuple[int, int], name: str = "image_size_px") -> tuple[int, int]:
    """(W, H) [px] as two positive ints; a ``ValueError`` naming ``name`` otherwise."""
    try:
        w, h = value
    except (TypeError, ValueError):
        raise ValueError(f"'{name}' must be a pair (W, H): {value!r}") from None
    for v in (w, h):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v <= 0:
            raise ValueError(f"'{name}' must be two positive integers: {value!r}")
    return int(w), int(h)


def pixel_size_pair(pixel_size: ArrayLike) -> tuple[float, float]:
    """(s_x, s_y) [m] from a scalar or a pair, validated."""
    s = as_positive(pixel_size, "pixel_size")
    if s.ndim == 0:
        return float(s), float(s)
    if s.shape != (2,):
        raise ValueError(f"'pixel_size' must be a float or a pair (s_x, s_y): got shape {s.shape}")
    return float(s[0]), float(s[1])

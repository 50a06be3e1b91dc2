"""Scalar geometry of the on-line monitor: the motion models' planned positions, the look-at
gimbal's axes and the projection of one point, in :mod:`math` on Python floats.

Each function is written in the operation order of its numpy counterpart
(:meth:`uavcine.model.motions.Motion.position`, :func:`uavcine.model.geometry.look_at_rotation`,
:func:`uavcine.loop.placement.wcs_from_tcs_yaw`), so the monitor agrees with the batch loop to
rounding.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from uavcine.model.motions import (
    Chase,
    FlyBy,
    FlyOver,
    LateralTracking,
    Motion,
    Orbit,
    VerticalTracking,
)

__all__ = [
    "Camera9",
    "Position",
    "camera_rows",
    "image_gaussian",
    "offset_per_m",
    "scalar_position",
]

Position = Callable[[float], tuple[float, float, float]]


def scalar_position(motion: Motion) -> Position:
    """The motion's ``position(t)`` as a scalar function returning floats (TCS [m]).

    The six motion models are written out with :mod:`math` in the operation order of their numpy
    ``position``; any other :class:`~uavcine.model.motions.Motion` falls back to its numpy method.
    """
    if isinstance(motion, Orbit):
        rho = math.sqrt(motion.distance * motion.distance - motion.altitude * motion.altitude)
        th0, w, h = motion.start_angle, motion.angular_speed, motion.altitude

        def orbit(t: float) -> tuple[float, float, float]:
            th = th0 + w * t
            return (rho * math.cos(th), rho * math.sin(th), h)

        return orbit
    if isinstance(motion, FlyOver | FlyBy):
        x01, k, h = motion.start_offset, motion.pass_time, motion.altitude
        x02 = motion.lateral_offset if isinstance(motion, FlyBy) else 0.0

        def fly(t: float) -> tuple[float, float, float]:
            return (x01 * (1.0 - t / k), x02, h)

        return fly
    fixed: tuple[float, float, float] | None = None
    if isinstance(motion, LateralTracking):
        d, h = motion.distance, motion.altitude
        fixed = (0.0, motion.side * math.sqrt(d * d - h * h), h)
    elif isinstance(motion, VerticalTracking):
        fixed = (0.0, 0.0, motion.altitude)
    elif isinstance(motion, Chase):
        d, h = motion.distance, motion.altitude
        a = math.sqrt(d * d - h * h)
        fixed = (-a if motion.behind else a, 0.0, h)
    if fixed is not None:
        const = fixed
        return lambda t: const

    def generic(t: float) -> tuple[float, float, float]:
        x = motion.position(t)
        return (float(x[0]), float(x[1]), float(x[2]))

    return generic


def camera_rows(
    x1: float, x2: float, x3: float, c: float, s: float
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """Rows r1, r2, r3 of the look-at gimbal in WCS axes (9 floats, row by row) for the camera at
    x (TCS [m]) looking at the TCS origin, the TCS yawed by the heading (c, s = cos, sin).

    r1 is image x (horizontal), r2 image y (down), r3 the optical axis
    (:func:`uavcine.model.geometry.look_at_rotation` of -x, then
    :func:`uavcine.loop.placement.wcs_from_tcs_yaw`).
    """
    o1, o2, o3 = -x1, -x2, -x3
    norm = math.sqrt(o1 * o1 + o2 * o2 + o3 * o3)
    a1, a2, a3 = o1 / norm, o2 / norm, o3 / norm
    d = math.hypot(o1, o2)
    if d == 0.0:
        b1, b2, b3 = -1.0, 0.0, 0.0
    else:
        b1, b2, b3 = o2 / d, -o1 / d, 0.0
    # r2 = r3 x r1
    e1 = a2 * b3 - a3 * b2
    e2 = a3 * b1 - a1 * b3
    e3 = a1 * b2 - a2 * b1
    return (
        c * b1 - s * b2,
        c * b2 + s * b1,
        b3,
        c * e1 - s * e2,
        c * e2 + s * e1,
        e3,
        c * a1 - s * a2,
        c * a2 + s * a1,
        a3,
    )


#: A commanded camera: position e, n, u (WCS [m]), the nine row entries of
#: :func:`camera_rows`, the focal length [m] (13 floats).
Camera9 = tuple[float, ...]


def offset_per_m(
    cam: Camera9, point: tuple[float, float, float], sx: float, sy: float
) -> tuple[float, float]:
    """The image offset of ``point`` (WCS [m]) from the principal point per metre of focal length,
    (u, v) [px/m] (Eqs 7-9 divided by f); (inf, 0) when the point is not in front."""
    de, dn, du = point[0] - cam[0], point[1] - cam[1], point[2] - cam[2]
    depth = cam[9] * de + cam[10] * dn + cam[11] * du
    if not depth > 0.0:
        return (math.inf, 0.0)
    return (
        (cam[3] * de + cam[4] * dn + cam[5] * du) / (depth * sx),
        (cam[6] * de + cam[7] * dn + cam[8] * du) / (depth * sy),
    )


def image_gaussian(
    cam: Camera9,
    mean: tuple[float, float, float],
    var: tuple[float, float, float],
    sx: float,
    sy: float,
) -> tuple[float, float, float, float, float] | None:
    """A position Gaussian (mean WCS [m], independent per-axis variances [m^2]) on the image,
    linearised at its mean: (m1, m2, c11, c12, c22) [px, px^2]; None when the mean is not in
    front of the camera. J = (f / depth) [r1 / s_x; r2 / s_y], as
    :func:`uavcine.loop.estimator_loop.simulate_estimators`' Notes."""
    de, dn, du = mean[0] - cam[0], mean[1] - cam[1], mean[2] - cam[2]
    depth = cam[9] * de + cam[10] * dn + cam[11] * du
    if not depth > 0.0:
        return None
    scale = cam[12] / depth
    k1, k2 = scale / sx, scale / sy
    a0, a1, a2 = cam[3] * k1, cam[4] * k1, cam[5] * k1
    b0, b1, b2 = cam[6] * k2, cam[7] * k2, cam[8] * k2
    v0, v1, v2 = var
    return (
        a0 * de + a1 * dn + a2 * du,
        b0 * de + b1 * dn + b2 * du,
        a0 * a0 * v0 + a1 * a1 * v1 + a2 * a2 * v2,
        a0 * b0 * v0 + a1 * b1 * v1 + a2 * b2 * v2,
        b0 * b0 * v0 + b1 * b1 * v1 + b2 * b2 * v2,
    )


def fmax_special(
    x1: float,
    x2: float,
    x3: float,
    q1: float,
    q2: float,
    q3: float,
    r: float,
    fps: float,
    sx: float,
    sy: float,
) -> float:
    """Eq (1) where the kernel divides by zero (``constraints._fmax_special``, scalar) [m]."""
    d2 = x1 * x1 + x2 * x2
    n2 = d2 + x3 * x3
    depth = fps * n2 - q1 * x1 - q2 * x2 - q3 * x3
    if depth <= 0.0:
        return 0.0
    if d2 != 0.0:
        return math.inf  # no image motion (q along the line of sight)
    # Straight above: image x along TCS i (geometry.py), the limit from the +j side.
    den = math.sqrt(sx * sx * x3 * x3 * q2 * q2 + sy * sy * q1 * q1 * n2)
    if den > 0.0:
        return r * sx * sy * depth / den
    return math.inf

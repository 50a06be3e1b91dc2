"""Eq (1) for one frame on Python floats: the on-board kernel's f_max.

:func:`fmax_radii` is :func:`uavcine.model.constraints.max_focal_length` for one planned position
and one velocity deviation, for several radii at once (the geometry computed once), in the
vectorised kernel's operation order, so the two agree to the bit (``tests/test_constraints.py``).
No numpy: :mod:`uavcine.loop.onboard` calls it once per frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

__all__ = ["fmax_radii"]


def fmax_radii(
    x: tuple[float, float, float],
    q: tuple[float, float, float],
    radii: Sequence[float],
    fps: float,
    sx: float,
    sy: float,
) -> list[float]:
    """Eq (1) for one frame and several radii, in :mod:`math` on Python floats: the on-board
    form of :func:`max_focal_length` (via :func:`uavcine.model.feasibility.tracker_limit`).

    ``x`` (TCS [m]) and ``q`` (TCS axes [m/s]) as there, ``radii`` [px] (R <= 0 gives 0, as
    ``tracker_limit``), pixel size ``sx``, ``sy`` [m]; returns f_max [m] per radius. The
    arithmetic is ``_fmax_fast``'s operation for operation (the radius as an array), and the
    special geometry ``_fmax_special``'s, so the two agree to the bit (a test checks it); the
    geometry is computed once for all radii.
    """
    x1, x2, x3 = x
    q1, q2, q3 = q
    d2 = x1 * x1 + x2 * x2
    n2 = x3 * x3 + d2
    e2 = q1 * x1 + q2 * x2
    e3 = q2 * x1 - q1 * x2
    depth = n2 * fps - (q3 * x3 + e2)  # E1 + F |x|^2
    a = q3 * d2 - x3 * e2
    e3 = e3 * e3 * n2
    rho2 = (sy / sx) ** 2
    if rho2 != 1.0:
        e3 *= rho2
    den = a * a + e3
    # IEEE semantics of the array kernel: d^2 / 0 is inf (no image motion), 0 / 0 nan.
    ratio = d2 / den if den > 0.0 else (math.inf if d2 > 0.0 else math.nan)
    unit = math.sqrt(ratio) * depth
    out = []
    for r in radii:
        if not r > 0.0:
            out.append(0.0)
            continue
        f = unit * r * sy
        if f >= 0.0:
            out.append(f)
        elif f < 0.0:
            out.append(0.0)  # behind the camera
        else:
            out.append(_fmax_special_one(x1, x2, x3, q1, q2, q3, r, fps, sx, sy))
    return out


def _fmax_special_one(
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
    """:func:`_fmax_special` of one row, in :mod:`math`."""
    d2 = x1 * x1 + x2 * x2
    n2 = d2 + x3 * x3
    depth = fps * n2 - q1 * x1 - q2 * x2 - q3 * x3
    if not depth > 0.0:
        return 0.0
    if d2 != 0.0:
        return math.inf  # no image motion (q along the line of sight)
    den = math.sqrt(sx * sx * x3 * x3 * q2 * q2 + sy * sy * q1 * q1 * n2)
    return r * sx * sy * depth / den if den > 0.0 else math.inf

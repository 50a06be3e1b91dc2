"""Maximum focal length that keeps the target inside the tracker's search radius (Eqs 1-5).

The camera sits at x_{t'} in TCS (t' = t + 1, the next frame) and looks at the predicted target
position, the TCS origin. The target actually deviates from the prediction by q_t / F in one frame
(q_t the velocity deviation [m/s], F the frame rate [Hz]). With the zero-roll look-at rotation of
:func:`uavcine.model.geometry.look_at_rotation` the deviated target lands at

    x_im = f * (r1 . q) / (F * depth),   y_im = f * (r2 . q) / (F * depth),
    depth = |x| + (r3 . q) / F,

on the sensor, and keeping sqrt((x_im/s_x)^2 + (y_im/s_y)^2) <= R_max gives Eq (1):

    f_max = R_max d s_x s_y |E1 + F |x|^2| / sqrt((s_x q3 d^2 - s_x x3 E2)^2 + s_y^2 E3^2 |x|^2)
    E1 = -q . x,  E2 = q1 x1 + q2 x2,  E3 = q2 x1 - q1 x2,  d = sqrt(x1^2 + x2^2).

Edge cases, one policy for all forms here:

* q = 0, or q along the line of sight: the target does not move in the image, f_max = +inf.
* E1 + F |x|^2 <= 0: the deviated target is at or behind the camera's image plane. No focal
  length images it, so f_max = 0 (infeasible). The printed |.| would instead give a positive bound.
* d = 0 (straight above or below): the limit taken with image x along TCS i, the convention of
  :mod:`uavcine.model.geometry`; the VTS form (Eq 2) assumes the same.
* |x| = 0: an error (the camera is on the target).

Every motion type's closed form below is Eq (1) with that motion's position substituted, written
in cylindrical form: with u = (x1, x2)/d the horizontal unit vector from the target to the camera,
q_r = q . u and q_t = q . (k x u),

    f_max = R_max s_x s_y (F |x|^2 - d q_r - q3 x3)
            / sqrt(s_x^2 (q3 d - x3 q_r)^2 + s_y^2 q_t^2 |x|^2).

The paper's printed Eqs (2)-(5) drop q3 (exact only when q3 = 0), and Eq (5) has a further factor
phi / x1 (negative behind the target). They stay available as ``*_printed`` for reproducing the
paper; see ``docs/model.md`` for the numbers.

The on-board kernel's Eq (1), one frame on Python floats, is
:func:`uavcine.model.constraints_scalar.fmax_radii`: this module's kernel, operation for operation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from uavcine.model.geometry import pixel_size_pair
from uavcine.util.validation import FloatArray, as_finite, as_positive, as_vectors, positive_float

__all__ = [
    "MAX_DEVIATION_M_S",
    "MAX_PIXEL_SIZE_M",
    "MAX_R_MAX_PX",
    "fmax_chase",
    "fmax_chase_printed",
    "fmax_flyby",
    "fmax_flyby_printed",
    "fmax_flyover",
    "fmax_flyover_printed",
    "fmax_lts",
    "fmax_orbit",
    "fmax_vts",
    "fmax_vts_printed",
    "max_focal_length",
]

#: The realistic ranges of Eq (1)'s inputs, for the front ends (the ``fmax`` command's options;
#: the distances' are :data:`uavcine.model.shots.MAX_DISTANCE_M`): a search radius wider than
#: any video [px], a pixel of a millimetre [m], a deviation of the prediction faster than any
#: subject a drone follows [m/s]. Beyond them Eq (1) overflows.
MAX_R_MAX_PX = 100_000.0
MAX_PIXEL_SIZE_M = 1e-3
MAX_DEVIATION_M_S = 1_000.0

_CHUNK = 16384  # rows per block: the block of x and q and 7 work rows (1.7 MB) stay in L2


def max_focal_length(
    x: ArrayLike,
    q: ArrayLike,
    *,
    fps: float,
    r_max: ArrayLike,
    pixel_size: ArrayLike,
) -> FloatArray:
    """General maximum focal length, Eq (1), vectorised.

    Parameters
    ----------
    x : array_like, shape (..., 3)
        UAV (camera) position at t' = t + 1 in TCS [m]; the target is at the origin.
    q : array_like, shape (..., 3)
        Velocity deviation q_t in TCS axes [m/s]; broadcast against ``x``.
    fps : float
        Frame rate F [Hz].
    r_max : float or array_like, shape (...)
        Search radius R_max [px]; broadcast against ``x[..., 0]``.
    pixel_size : float or (float, float)
        (s_x, s_y) [m]; a scalar means square pixels.

    Returns
    -------
    ndarray, shape (...)
        f_max [m]; +inf where the target does not move in the image, 0 where the deviated target
        would be at or behind the camera.

    Raises
    ------
    ValueError
        On non-finite or mis-shaped input, fps or r_max <= 0, or |x| = 0.

    Examples
    --------
    A camera 30 m behind the target, a 1 m/s sideways deviation, 30 fps, R_max = 100 px, 2.9 um
    pixels: the target shifts 1/30 m at 30 m, so f = 100 px * 2.9 um * 30 m / (1/30 m) = 0.261 m.

    >>> import uavcine
    >>> x, q = [-30.0, 0, 0], [0, 1.0, 0]
    >>> f = uavcine.max_focal_length(x, q, fps=30, r_max=100, pixel_size=2.9e-6)
    >>> round(float(f), 4)
    0.261
    """
    # Shapes here; finiteness and |x| = 0 are detected by the kernel on its cache-resident blocks
    # (a full pre-scan of x and q costs as much as Eq (1) itself) and reported precisely below.
    xa = _vectors(x, "x")
    qa = _vectors(q, "q")
    fps_ = positive_float(fps, "fps")
    r = as_positive(r_max, "r_max")
    sx, sy = pixel_size_pair(pixel_size)
    try:
        shape = np.broadcast_shapes(xa.shape, qa.shape)
        shape = (*np.broadcast_shapes(shape[:-1], r.shape), 3)
    except ValueError:
        raise ValueError(
            f"'x' {xa.shape}, 'q' {qa.shape} and 'r_max' {r.shape} do not broadcast together"
        ) from None
    xb = np.broadcast_to(xa, shape).reshape(-1, 3)
    qb = np.broadcast_to(qa, shape).reshape(-1, 3)
    rb = r if r.ndim == 0 else np.broadcast_to(r, shape[:-1]).reshape(-1)
    out = np.empty(xb.shape[0])
    if not _fmax_fast(xb, qb, rb, fps_, sx, sy, out):
        as_vectors(xa, "x")  # raises, naming the first non-finite element
        as_vectors(qa, "q")
        if not (xb != 0).any(axis=-1).all():
            raise ValueError("'x' must be non-zero: the camera is on the target (|x| = 0)")
        _fmax_fast(xb, qb, rb, fps_, sx, sy, out, check=False)  # a false alarm (overflow)
    return out.reshape(shape[:-1])


def _vectors(value: ArrayLike, name: str) -> FloatArray:
    """``as_vectors`` without the finiteness scan, which the kernel does."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return as_vectors(value, name)  # raises with the standard message
    if arr.ndim == 0 or arr.shape[-1] != 3:
        return as_vectors(arr, name)  # raises
    return arr


def _fmax_fast(
    x: FloatArray,
    q: FloatArray,
    r_max: FloatArray,
    fps: float,
    sx: float,
    sy: float,
    out: FloatArray,
    *,
    check: bool = True,
) -> bool:
    """Eq (1) on (N, 3) rows in cache-sized blocks, written into ``out`` (N,).

    ``r_max`` is a 0-d array or has shape (N,). No argument checks, but a block whose result is
    NaN is inspected: returns False (with ``check``) as soon as a row has a non-finite x or q, or
    x = 0, and True otherwise. Every non-finite input makes the result NaN (q.x is non-finite,
    so the depth is; the ratio below is 0, NaN or positive), so one ``min`` per block finds both
    these rows and the special geometry.

    Arithmetic, with rho = s_y / s_x (Eq 1 divided through by s_x and d):

        f_max = R_max s_y (F |x|^2 - q.x) sqrt(d^2 / (A^2 + rho^2 E3^2 |x|^2)),
        A = q3 d^2 - x3 E2:

    one square root, and the depth F |x|^2 - q.x (Eq 1's E1 + F |x|^2) left unclipped, so a
    negative result means "behind the camera" (0). The columns of x and q are read in place as
    strided views: cheaper than transposing the block first.
    """
    n = x.shape[0]
    if n == 0:
        return True
    m = min(n, _CHUNK)
    d2, n2, e2, e3, depth, a, t = (np.empty(m) for _ in range(7))
    rho2 = (sy / sx) ** 2
    scalar_r = r_max.ndim == 0
    const = float(r_max) * sy if scalar_r else sy
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for start in range(0, n, m):
            stop = min(start + m, n)
            if stop - start != m:
                d2, n2, e2, e3, depth, a, t = (
                    v[: stop - start] for v in (d2, n2, e2, e3, depth, a, t)
                )
            xb, qb = x[start:stop], q[start:stop]
            x1, x2, x3 = xb[:, 0], xb[:, 1], xb[:, 2]
            q1, q2, q3 = qb[:, 0], qb[:, 1], qb[:, 2]
            np.multiply(x1, x1, out=d2)
            np.multiply(x2, x2, out=t)
            d2 += t  # d^2
            np.multiply(x3, x3, out=n2)
            n2 += d2  # |x|^2
            np.multiply(q1, x1, out=e2)
            np.multiply(q2, x2, out=t)
            e2 += t  # E2
            np.multiply(q2, x1, out=e3)
            np.multiply(q1, x2, out=t)
            e3 -= t  # E3
            np.multiply(q3, x3, out=t)
            t += e2  # q.x
            np.multiply(n2, fps, out=depth)
            depth -= t  # E1 + F |x|^2, proportional to the depth of the deviated target
            np.multiply(q3, d2, out=a)
            np.multiply(x3, e2, out=t)
            a -= t  # A = q3 d^2 - x3 E2
            np.multiply(a, a, out=a)
            np.multiply(e3, e3, out=e3)
            e3 *= n2
            if rho2 != 1.0:
                e3 *= rho2
            a += e3  # (s_x^2 A^2 + s_y^2 E3^2 |x|^2) / s_x^2
            o = out[start:stop]
            np.divide(d2, a, out=o)
            np.sqrt(o, out=o)
            o *= depth
            if not scalar_r:
                o *= r_max[start:stop]
            o *= const
            if o.min() >= 0.0:  # False for NaN too
                continue
            # Behind the camera (negative): 0. NaN: the ratio was 0/0 (d = 0, straight above or
            # below, or x = 0), inf * 0 (no image motion, depth 0) or a non-finite input.
            np.maximum(o, 0.0, out=o)
            idx = np.flatnonzero(np.isnan(o))
            if not idx.size:
                continue
            xs, qs = xb[idx].T, qb[idx].T
            if check and not (
                np.isfinite(xs).all() and np.isfinite(qs).all() and (xs != 0).any(axis=0).all()
            ):
                return False
            rs = r_max if scalar_r else r_max[start:stop][idx]
            o[idx] = _fmax_special(xs, qs, np.broadcast_to(rs, idx.shape), fps, sx, sy)
    return True


def _fmax_special(
    x: FloatArray, q: FloatArray, r_max: FloatArray, fps: float, sx: float, sy: float
) -> FloatArray:
    """Eq (1) where the block formula divides by zero: straight above, or no image motion."""
    x1, x2, x3 = x
    q1, q2, q3 = q
    d2 = x1 * x1 + x2 * x2
    n2 = d2 + x3 * x3
    depth = fps * n2 - q1 * x1 - q2 * x2 - q3 * x3
    above = d2 == 0
    # Straight above: E2 -> q2 d and E3 -> -q1 d along the +j approach, and d cancels.
    den_above = np.sqrt(sx * sx * x3 * x3 * q2 * q2 + sy * sy * q1 * q1 * n2)
    num_above = r_max * sx * sy * np.maximum(depth, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        f_above = np.where(den_above > 0, num_above / np.where(den_above > 0, den_above, 1), np.inf)
    f = np.where(above, f_above, np.inf)
    return np.where(depth > 0, f, 0.0)


def _cylindrical(
    d: FloatArray,
    x3: FloatArray,
    qr: FloatArray,
    qt: FloatArray,
    q3: FloatArray,
    fps: float,
    r_max: FloatArray,
    sx: float,
    sy: float,
) -> FloatArray:
    """Eq (1) in cylindrical form for d > 0 (see the module docstring)."""
    n2 = d * d + x3 * x3
    depth = fps * n2 - d * qr - q3 * x3
    den = np.sqrt(sx * sx * (q3 * d - x3 * qr) ** 2 + sy * sy * qt * qt * n2)
    num = r_max * sx * sy * np.maximum(depth, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.inf)
    return np.where(depth > 0, f, 0.0)


def _vertical(
    x3: FloatArray, q: FloatArray, fps: float, r_max: FloatArray, sx: float, sy: float
) -> FloatArray:
    """Eq (1) straight above/below the target (image x along TCS i)."""
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    depth = fps * np.abs(x3) - q3 * np.sign(x3)
    den = np.sqrt(sx * sx * q2 * q2 + sy * sy * q1 * q1)
    num = r_max * sx * sy * np.maximum(depth, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(den > 0, num / np.where(den > 0, den, 1.0), np.inf)
    return np.where(depth > 0, f, 0.0)


def _common(
    q: ArrayLike, fps: float, r_max: ArrayLike, pixel_size: ArrayLike
) -> tuple[FloatArray, float, FloatArray, float, float]:
    qa = as_vectors(q, "q")
    sx, sy = pixel_size_pair(pixel_size)
    return qa, positive_float(fps, "fps"), as_positive(r_max, "r_max"), sx, sy


def _nonzero(value: ArrayLike, name: str, why: str) -> FloatArray:
    arr = as_finite(value, name)
    if (arr == 0).any():
        raise ValueError(f"'{name}' must be non-zero: {why}")
    return arr


def fmax_vts(
    x3: ArrayLike, q: ArrayLike, *, fps: float, r_max: ArrayLike, pixel_size: ArrayLike
) -> FloatArray:
    """VTS, the camera straight above the target at x = [0, 0, x3]: exact form of Eq (2).

    f_max = R_max s_x s_y (F x3 - q3) / sqrt(s_x^2 q2^2 + s_y^2 q1^2) for x3 > 0. Eq (2) as printed
    has F x3 in the numerator: exact only for q3 = 0.

    Parameters
    ----------
    x3 : array_like, shape (...)
        Camera altitude above the target [m], non-zero.
    q : array_like, shape (..., 3)
        Velocity deviation in TCS axes [m/s].
    fps, r_max, pixel_size
        As in :func:`max_focal_length`.

    Returns
    -------
    ndarray, shape (...)
        f_max [m].
    """
    qa, fps_, r, sx, sy = _common(q, fps, r_max, pixel_size)
    h = _nonzero(x3, "x3", "the camera is on the target")
    return _vertical(h, qa, fps_, r, sx, sy)


def fmax_lts(
    x2: ArrayLike,
    x3: ArrayLike,
    q: ArrayLike,
    *,
    fps: float,
    r_max: ArrayLike,
    pixel_size: ArrayLike,
) -> FloatArray:
    """LTS, the camera beside the target at x = [0, x2, x3] (x2 > 0 on its left).

    f_max = R_max s_x s_y (F |x|^2 - q2 x2 - q3 x3)
            / sqrt(s_x^2 (q3 x2 - q2 x3)^2 + s_y^2 q1^2 |x|^2)

    Parameters are as in :func:`fmax_vts`; ``x2`` [m] must be non-zero.
    """
    qa, fps_, r, sx, sy = _common(q, fps, r_max, pixel_size)
    y = _nonzero(x2, "x2", "an LTS camera is beside the target (use VTS above it)")
    h = as_finite(x3, "x3")
    side = np.sign(y)
    return _cylindrical(
        np.abs(y), h, qa[..., 1] * side, -qa[..., 0] * side, qa[..., 2], fps_, r, sx, sy
    )


def fmax_flyover(
    x1: ArrayLike,
    x3: ArrayLike,
    q: ArrayLike,
    *,
    fps: float,
    r_max: ArrayLike,
    pixel_size: ArrayLike,
) -> FloatArray:
    """FLY-OVER, x = [x1, 0, x3] with x1 = x01 (1 - t/K): exact form of Eq (4).

    f_max = R_max s_x s_y (F |x|^2 - q1 x1 - q3 x3)
            / sqrt(s_x^2 (q3 x1 - q1 x3)^2 + s_y^2 q2^2 |x|^2),
    and the VTS form at x1 = 0 (straight above). Parameters as in :func:`fmax_vts`.
    """
    qa, fps_, r, sx, sy = _common(q, fps, r_max, pixel_size)
    a = as_finite(x1, "x1")
    h = as_finite(x3, "x3")
    a, h = np.broadcast_arrays(a, h)
    if ((a == 0) & (h == 0)).any():
        raise ValueError("'x1' and 'x3' must not both be zero: the camera is on the target")
    side = np.sign(a)
    cyl = _cylindrical(
        np.abs(a), h, qa[..., 0] * side, qa[..., 1] * side, qa[..., 2], fps_, r, sx, sy
    )
    above = _vertical(np.where(h == 0, 1.0, h), qa, fps_, r, sx, sy)
    return np.where(a == 0, above, cyl)


def fmax_chase(
    x1: ArrayLike,
    x3: ArrayLike,
    q: ArrayLike,
    *,
    fps: float,
    r_max: ArrayLike,
    pixel_size: ArrayLike,
) -> FloatArray:
    """CHASE, x = [x1, 0, x3] at a constant distance (x1 < 0 behind the target): exact Eq (5).

    The same expression as :func:`fmax_flyover`; the printed Eq (5) differs by phi / x1.
    ``x1`` [m] must be non-zero (above the target is VTS). Parameters as in :func:`fmax_vts`.
    """
    _nonzero(x1, "x1", "a chasing camera is behind or ahead of the target (use VTS above it)")
    return fmax_flyover(x1, x3, q, fps=fps, r_max=r_max, pixel_size=pixel_size)


def fmax_flyby(
    x1: ArrayLike,
    x2: ArrayLike,
    x3: ArrayLike,
    q: ArrayLike,
    *,
    fps: float,
    r_max: ArrayLike,
    pixel_size: ArrayLike,
) -> FloatArray:
    """FLY-BY, x = [x1, x2, x3] with x1 = x01 (1 - t/K) and a lateral offset x2: exact Eq (3).

    Eq (1) itself, since a fly-by visits general positions; ``x2`` [m] must be non-zero (x2 = 0 is a
    fly-over). Parameters as in :func:`fmax_vts`.
    """
    qa, fps_, r, sx, sy = _common(q, fps, r_max, pixel_size)
    a = as_finite(x1, "x1")
    b = _nonzero(x2, "x2", "a fly-by passes beside the target (x2 = 0 is a fly-over)")
    h = as_finite(x3, "x3")
    a, b, h = np.broadcast_arrays(a, b, h)
    d = np.hypot(a, b)
    u1, u2 = a / d, b / d
    q1, q2, q3 = qa[..., 0], qa[..., 1], qa[..., 2]
    return _cylindrical(d, h, q1 * u1 + q2 * u2, q2 * u1 - q1 * u2, q3, fps_, r, sx, sy)


def fmax_orbit(
    rho: ArrayLike,
    theta: ArrayLike,
    x3: ArrayLike,
    q: ArrayLike,
    *,
    fps: float,
    r_max: ArrayLike,
    pixel_size: ArrayLike,
) -> FloatArray:
    """ORBIT, x = [rho cos(theta), rho sin(theta), x3] with theta = theta0 + omega t.

    f_max = R_max s_x s_y (F |x|^2 - rho q_r - q3 x3)
            / sqrt(s_x^2 (q3 rho - x3 q_r)^2 + s_y^2 q_t^2 |x|^2),
    q_r = q1 cos(theta) + q2 sin(theta),  q_t = q2 cos(theta) - q1 sin(theta).

    Parameters
    ----------
    rho : array_like, shape (...)
        Orbit radius (horizontal distance) [m], > 0.
    theta : array_like, shape (...)
        Orbit angle from TCS i towards j [rad].
    x3, q, fps, r_max, pixel_size
        As in :func:`fmax_vts`.
    """
    qa, fps_, r, sx, sy = _common(q, fps, r_max, pixel_size)
    d = as_positive(rho, "rho")
    th = as_finite(theta, "theta")
    h = as_finite(x3, "x3")
    c, s = np.cos(th), np.sin(th)
    q1, q2, q3 = qa[..., 0], qa[..., 1], qa[..., 2]
    return _cylindrical(d, h, q1 * c + q2 * s, q2 * c - q1 * s, q3, fps_, r, sx, sy)


# --- The paper's printed forms, kept for reproducing it (exact only for q3 = 0; Eq 5 never) ---


def fmax_vts_printed(
    x3: ArrayLike, q: ArrayLike, *, fps: float, r_max: ArrayLike, pixel_size: ArrayLike
) -> FloatArray:
    """Eq (2) as printed: R_max F x3 s_x s_y / sqrt(s_y^2 q1^2 + s_x^2 q2^2)."""
    qa, fps_, r, sx, sy = _common(q, fps, r_max, pixel_size)
    h = as_finite(x3, "x3")
    den = np.sqrt(sy * sy * qa[..., 0] ** 2 + sx * sx * qa[..., 1] ** 2)
    with np.errstate(divide="ignore"):
        return np.asarray(r * fps_ * h * sx * sy / den, dtype=np.float64)


def fmax_flyby_printed(
    x1: ArrayLike,
    x2: ArrayLike,
    x3: ArrayLike,
    q: ArrayLike,
    *,
    fps: float,
    r_max: ArrayLike,
    pixel_size: ArrayLike,
) -> FloatArray:
    """Eq (3) as printed (with one time index for x, the evident intent of the mixed t, t+1):

    R_max d s_x s_y |F |x|^2 - E_fb1| / sqrt(s_x^2 E_fb1^2 x3^2 + s_y^2 E_fb2^2 |x|^2),
    E_fb1 = q1 x1 + q2 x2, E_fb2 = q2 x1 - q1 x2.
    """
    qa, fps_, r, sx, sy = _common(q, fps, r_max, pixel_size)
    a, b, h = (as_finite(v, n) for v, n in ((x1, "x1"), (x2, "x2"), (x3, "x3")))
    q1, q2 = qa[..., 0], qa[..., 1]
    n2 = a * a + b * b + h * h
    e1 = q1 * a + q2 * b
    e2 = q2 * a - q1 * b
    num = r * np.hypot(a, b) * sx * sy * np.abs(fps_ * n2 - e1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.asarray(num / np.sqrt(sx**2 * e1**2 * h**2 + sy**2 * e2**2 * n2), np.float64)


def fmax_flyover_printed(
    x1: ArrayLike,
    x3: ArrayLike,
    q: ArrayLike,
    *,
    fps: float,
    r_max: ArrayLike,
    pixel_size: ArrayLike,
) -> FloatArray:
    """Eq (4) as printed: Eq (3) with x2 = 0 (d_fo1 and d_fo are the same quantity |x1|)."""
    return fmax_flyby_printed(x1, 0.0, x3, q, fps=fps, r_max=r_max, pixel_size=pixel_size)


def fmax_chase_printed(
    x1: ArrayLike,
    x3: ArrayLike,
    q: ArrayLike,
    *,
    fps: float,
    r_max: ArrayLike,
    pixel_size: ArrayLike,
) -> FloatArray:
    """Eq (5) as printed: R_max s_x s_y phi |x1 q1 - F phi^2| / (x1 sqrt(s_y^2 phi^2 q2^2 +
    s_x^2 x3^2 q1^2)), phi = sqrt(x1^2 + x3^2). It equals the exact form times phi / x1, so it is
    negative for a camera behind the target."""
    qa, fps_, r, sx, sy = _common(q, fps, r_max, pixel_size)
    a = _nonzero(x1, "x1", "Eq (5) divides by x1")
    h = as_finite(x3, "x3")
    q1, q2 = qa[..., 0], qa[..., 1]
    phi = np.hypot(a, h)
    num = r * sx * sy * phi * np.abs(-fps_ * phi**2 + a * q1)
    with np.errstate(divide="ignore", invalid="ignore"):
        den = a * np.sqrt(sy**2 * phi**2 * q2**2 + sx**2 * h**2 * q1**2)
        return np.asarray(num / den, dtype=np.float64)

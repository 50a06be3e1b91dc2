"""Intrinsics of a render (a downscaled sensor) and the exact image ROI of the target sphere.

See :mod:`uavcine.vision.render` for the conventions: OpenCV pixels, principal point at
((W - 1) / 2, (H - 1) / 2), the ROI the bounding box of the sphere's exact silhouette (the cone of
tangent rays), NaN where the sphere is not visible.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavcine.model.geometry import image_size_pair, pixel_size_pair
from uavcine.util.validation import FloatArray, as_finite, as_positive, as_vectors, positive_float

__all__ = [
    "check_view",
    "render_intrinsics",
    "render_pixel_size",
    "silhouette_bounds",
    "sphere_roi_px",
]

BoolArray = NDArray[np.bool_]


# --------------------------------------------------------------------------------------------
# Intrinsics of the render
# --------------------------------------------------------------------------------------------


def render_pixel_size(
    pixel_size: ArrayLike, sensor_size_px: tuple[int, int], output_size_px: tuple[int, int]
) -> tuple[float, float]:
    """Pixel size of the rendered image, the sensor downscaled by the width ratio.

    Parameters
    ----------
    pixel_size : float or array_like of shape (2,)
        Sensor pixel size (s_x, s_y) [m]; a scalar means square pixels.
    sensor_size_px : (int, int)
        Sensor resolution (W_cam, H_cam) [px].
    output_size_px : (int, int)
        Render resolution (W_out, H_out) [px].

    Returns
    -------
    (float, float)
        (s_x W_cam / W_out, s_y W_cam / W_out) [m].

    Examples
    --------
    >>> [round(s * 1e6, 9) for s in render_pixel_size(2.9e-6, (1920, 1080), (640, 360))]
    [8.7, 8.7]
    """
    sx, sy = pixel_size_pair(pixel_size)
    w_cam, _ = image_size_pair(sensor_size_px, "sensor_size_px")
    w_out, _ = image_size_pair(output_size_px, "output_size_px")
    scale = w_cam / w_out
    return (sx * scale, sy * scale)


def render_intrinsics(
    focal_length: float,
    pixel_size: ArrayLike,
    sensor_size_px: tuple[int, int],
    output_size_px: tuple[int, int],
) -> FloatArray:
    """Pinhole matrix K of the render, shape (3, 3) [px].

    f_px_x = f / s_x * W_out / W_cam, f_px_y = f / s_y * W_out / W_cam, principal point at
    ((W_out - 1)/2, (H_out - 1)/2) (see the module notes).

    Examples
    --------
    >>> k = render_intrinsics(0.0435, 2.9e-6, (1920, 1080), (640, 360))
    >>> [round(float(v), 6) for v in (k[0, 0], k[1, 1], k[0, 2], k[1, 2])]
    [5000.0, 5000.0, 319.5, 179.5]
    """
    f = positive_float(focal_length, "focal_length")
    sx, sy = render_pixel_size(pixel_size, sensor_size_px, output_size_px)
    w, h = image_size_pair(output_size_px, "output_size_px")
    return np.array([[f / sx, 0.0, (w - 1) / 2], [0.0, f / sy, (h - 1) / 2], [0.0, 0.0, 1.0]])


def check_view(
    camera_position: ArrayLike, cam_from_wcs: ArrayLike
) -> tuple[FloatArray, FloatArray]:
    """One view's camera centre (3,) [m] and rotation (3, 3), checked (a renderer's entry)."""
    cam = as_vectors(camera_position, "camera_position")
    rot = as_finite(cam_from_wcs, "cam_from_wcs")
    if cam.shape != (3,) or rot.shape != (3, 3):
        raise ValueError(
            "'camera_position' must have shape (3,) and 'cam_from_wcs' (3, 3): "
            f"got {cam.shape} and {rot.shape}"
        )
    return cam, rot


# --------------------------------------------------------------------------------------------
# Exact ROI of the sphere
# --------------------------------------------------------------------------------------------


def sphere_roi_px(
    target_position: ArrayLike,
    target_radius: ArrayLike,
    camera_position: ArrayLike,
    cam_from_wcs: ArrayLike,
    focal_length: ArrayLike,
    pixel_size: ArrayLike,
    image_size_px: tuple[int, int],
) -> tuple[FloatArray, BoolArray]:
    """Exact bounding box of a sphere's silhouette (no rendering; vectorised over time).

    Parameters
    ----------
    target_position : array_like, shape (..., 3)
        Sphere centre in WCS [m].
    target_radius : array_like, shape (...)
        R_t [m].
    camera_position : array_like, shape (..., 3)
        Camera centre in WCS [m].
    cam_from_wcs : array_like, shape (..., 3, 3)
        Camera rotation, rows r1, r2, r3 (:func:`uavcine.model.geometry.cam_from_wcs`).
    focal_length : array_like, shape (...)
        f [m].
    pixel_size : float or array_like of shape (2,)
        (s_x, s_y) [m] of the image the ROI is for; for a render, :func:`render_pixel_size`.
    image_size_px : (int, int)
        (W, H) [px] of that image.

    Returns
    -------
    roi : ndarray, shape (..., 4)
        (x, y, w, h) [px], OpenCV's convention (module notes), *not* clipped to the image; NaN where
        the sphere is not entirely in front of the camera (c_z <= R_t).
    visible : ndarray of bool, shape (...)
        The sphere is entirely in front of the camera and its ROI overlaps the image.

    Examples
    --------
    A 1 m sphere 30 m ahead on the optical axis, 40 mm lens, 640x360 render of the Zenmuse Z30:

    >>> import numpy as np
    >>> roi, vis = sphere_roi_px([0, 30, 0], 1.0, [0, 0, 0], [[1, 0, 0], [0, 0, -1], [0, 1, 0]],
    ...                          0.04, 8.7e-6, (640, 360))
    >>> np.round(roi, 3).tolist(), bool(vis)
    ([166.658, 26.658, 306.684, 306.684], True)
    """
    p = as_vectors(target_position, "target_position")
    radius = as_positive(target_radius, "target_radius")
    x = as_vectors(camera_position, "camera_position")
    rot = as_finite(cam_from_wcs, "cam_from_wcs")
    f = as_positive(focal_length, "focal_length")
    sx, sy = pixel_size_pair(pixel_size)
    w, h = image_size_pair(image_size_px, "image_size_px")
    c = np.einsum("...ij,...j->...i", rot, p - x)
    bounds, front = silhouette_bounds(c, radius, f / sx, f / sy, (w - 1) / 2, (h - 1) / 2)
    u0, u1, v0, v1 = bounds
    roi = np.stack([u0 + 0.5, v0 + 0.5, u1 - u0, v1 - v0], axis=-1)
    visible = front & (u1 >= -0.5) & (u0 <= w - 0.5) & (v1 >= -0.5) & (v0 <= h - 0.5)
    return roi, visible


def silhouette_bounds(
    c: FloatArray,
    radius: FloatArray | float,
    fx: FloatArray | float,
    fy: FloatArray | float,
    ox: float,
    oy: float,
) -> tuple[tuple[FloatArray, FloatArray, FloatArray, FloatArray], BoolArray]:
    """(u_min, u_max, v_min, v_max) [px] of the silhouette (module notes), and c_z > R.

    NaN where c_z <= R; no warnings (the square roots and divisions only see safe values).
    """
    cx, cy, cz = c[..., 0], c[..., 1], c[..., 2]
    r2 = np.square(radius)
    denom = cz * cz - r2
    front = (cz > 0) & (denom > 0)
    safe_denom = np.where(front, denom, 1.0)
    out = []
    for ci, fi, oi in ((cx, fx, ox), (cy, fy, oy)):
        # ci^2 + cz^2 - R^2 > 0 whenever cz^2 > R^2.
        root = np.sqrt(np.where(front, ci * ci + denom, 1.0)) * radius
        lo = (ci * cz - root) / safe_denom
        hi = (ci * cz + root) / safe_denom
        out.append(np.where(front, oi + fi * lo, np.nan))
        out.append(np.where(front, oi + fi * hi, np.nan))
    return (out[0], out[1], out[2], out[3]), np.asarray(front)

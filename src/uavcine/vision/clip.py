"""What a renderer needs to draw a clip: the cameras, the target and its motion (named arrays).

Both scenes (:class:`uavcine.vision.render.Renderer`, the sphere, and
:class:`uavcine.vision.scene3d.Renderer3D`) take a :class:`ClipViews` for their ``clip_rois``
(the true ROIs, vectorised) and ``clip_frames`` (the frames, lazily), so that a tool that films a
closed loop does not know which scene it renders.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from uavcine.util.validation import FloatArray

__all__ = ["ClipViews", "Motion", "motions"]


class ClipViews(NamedTuple):
    """M views of one clip.

    Attributes
    ----------
    camera_position : ndarray, shape (M, 3)
        Camera centres in WCS [m].
    cam_from_wcs : ndarray, shape (M, 3, 3)
        Camera rotations (rows: image x, image y, optical axis in WCS).
    focal_length : ndarray, shape (M,)
        f [m].
    target_position : ndarray, shape (M, 3)
        The target's reference point in WCS [m] (the sphere's centre).
    target_body_from_wcs : ndarray, shape (M, 3, 3)
        The target body's rotation (rows: body axes x forward, y left, z up in WCS).
    fps : float
        Frame rate [Hz] (the motion blur's velocities come from it).
    """

    camera_position: FloatArray
    cam_from_wcs: FloatArray
    focal_length: FloatArray
    target_position: FloatArray
    target_body_from_wcs: FloatArray
    fps: float


class Motion(NamedTuple):
    """Velocities at one frame, for the motion blur (all in WCS).

    Attributes
    ----------
    camera_velocity : ndarray, shape (3,)
        [m/s].
    camera_angular_velocity : ndarray, shape (3,)
        The camera's rotation rate as a rotation vector per second [rad/s].
    target_velocity : ndarray, shape (3,)
        [m/s].
    """

    camera_velocity: FloatArray
    camera_angular_velocity: FloatArray
    target_velocity: FloatArray


def motions(views: ClipViews) -> list[Motion]:
    """Each frame's :class:`Motion`, by central differences (one-sided at the ends).

    The camera's angular velocity is the rotation vector of R_{m+1}^T R_{m-1}... taken in WCS:
    cam_from_wcs rows are the camera axes, so the camera's rotation from frame a to b is
    Q = R_b^T R_a (Q a_i = b_i), and omega = rotvec(Q) / dt.
    """
    m = views.camera_position.shape[0]
    if m < 2:
        z = np.zeros(3)
        return [Motion(z, z, z)] * m
    idx = np.arange(m)
    a, b = np.maximum(idx - 1, 0), np.minimum(idx + 1, m - 1)
    dt = (b - a) / float(views.fps)
    v_cam = (views.camera_position[b] - views.camera_position[a]) / dt[:, None]
    v_tgt = (views.target_position[b] - views.target_position[a]) / dt[:, None]
    rb, ra = views.cam_from_wcs[b], views.cam_from_wcs[a]
    q = np.einsum("mji,mjk->mik", rb, ra)
    omega = Rotation.from_matrix(q).as_rotvec() / dt[:, None]
    return [Motion(v_cam[i], omega[i], v_tgt[i]) for i in range(m)]

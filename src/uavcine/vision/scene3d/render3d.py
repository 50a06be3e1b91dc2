"""The 3D scene: a textured, articulated subject among trees, poles and buildings, under a sun with
shadows, seen through a camera with motion blur and sensor noise (docs/scenes.md).

Same interface as the sphere's :class:`uavcine.vision.render.Renderer` (``render``,
``clip_rois``, ``clip_frames``, ``intrinsics``, ``output_size_px``, ``pixel_size``), the same
camera model, ground texture, sky and sun, so a tool takes either (:func:`uavcine.vision.scenes.
make_renderer`).

Subject and radius. The subject (:mod:`uavcine.vision.scene3d.meshes`) stands on the ground with
its reference point (the target position) at the centre of its bounding box; its body axes are
``target_body_from_wcs`` (the track's heading); the cyclist pedals and the runner strides with a
phase from the distance travelled. The mesh is scaled by R_t / r, r its enclosing radius
(:func:`~uavcine.vision.scene3d.meshes.subject_radius`): ``target_radius=None`` (or R_t = r) is
life size, and a caller that asks for R_t gets a subject whose enclosing sphere is R_t.

ROI. The exact bounding box of the subject's silhouette at the frame's time, from the projection
of every vertex of its mesh (a polygonal mesh's silhouette box is that of its vertices), in the
sphere's convention (x, y, w, h) with pixel i spanning [i - 0.5, i + 0.5]; not visible (NaN ROI)
unless every vertex is in front of the near plane and the box overlaps the image. Occluders
(clutter, a distractor) do not change the ROI, as the ground does not change the sphere's: the
truth is where the subject is, and an occluded subject is what the tracker must survive.

Camera artefacts, in order:

1. **Motion blur** over the exposure ``exposure_s`` centred on the frame's time: the mean of
   ``blur_samples`` (odd) sub-frames at t_k = exposure_s ((k + 0.5) / K - 1/2), the camera moved
   and turned and the target moved by their velocities (:func:`uavcine.vision.clip.motions`)
   times t_k. The middle sub-frame is at t = 0: with ``exposure_s = 0`` (or no motion) the frame
   is the plain one. The shadow map is the frame time's for every sub-frame (the subject's shadow
   is not blurred).
2. **Rolling shutter** (``readout_s``, 0: off): row v exposed readout_s ((v + 1/2) / H - 1/2)
   after the frame's time, drawn in ``shutter_slices`` bands of rows, each from the views moved
   to its middle row's time (:func:`~uavcine.vision.scene3d.artefacts.shutter_bands`); with blur,
   every sub-frame is such a composite.
3. **Sensor noise**: Gaussian, ``noise_dn`` [digital numbers of 0-255] per channel, seeded by the
   scene's seed, the frame's index and a hash of the view (same inputs, same bytes).
4. **H.264** (off by default, ``h264_bitrate_bps``): a clip's frames through libx264 and back
   at that bitrate (:mod:`uavcine.vision.scene3d.codec`, PyAV's wheel: OpenCV's has no H.264
   encoder).

Lighting. The sun and ambient of each frame come from ``scene.lighting`` at the frame's clip time
(:mod:`uavcine.vision.scene3d.lighting`; the clouds of a clip are keyed by its first camera
position); the shadow map is drawn from that frame's sun. None: the fixed sun.

Clutter and a distractor (another subject of the same look, beside the target at a fixed body
offset, its own phase) are occluders drawn with the subject; ``clutter=False`` and
``distractor=False`` leave the ground and the subject alone.
"""

from __future__ import annotations

import zlib
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.geometry import image_size_pair
from uavcine.util.validation import FloatArray, as_finite, as_vectors, positive_float
from uavcine.vision.clip import ClipViews, Motion, motions
from uavcine.vision.intrinsics import check_view, render_intrinsics, render_pixel_size
from uavcine.vision.render import AMBIENT, SKY_BGR, SUN_WCS, RenderedFrame
from uavcine.vision.scene3d import gl
from uavcine.vision.scene3d.artefacts import (
    SensorNoise,
    blur_times,
    mean_of_subframes,
    shutter_bands,
)
from uavcine.vision.scene3d.codec import h264_frames
from uavcine.vision.scene3d.draw import Gpu, Light, Model, View
from uavcine.vision.scene3d.lighting import sun_light
from uavcine.vision.scene3d.meshes import phases, subject_half_height, subject_mesh, subject_radius
from uavcine.vision.scene3d.scene import Scene3D
from uavcine.vision.scene3d.world import Clutter, clutter_mesh, layout_clutter
from uavcine.vision.texture import GroundTexture, make_ground_texture

__all__ = ["Renderer3D", "Scene3D"]

BoolArray = NDArray[np.bool_]


class Renderer3D:
    """Renders camera views of the 3D scene (module notes).

    Parameters
    ----------
    camera : Camera
        Sensor the render downscales (as :class:`uavcine.vision.render.Renderer`).
    output_size_px : (int, int)
        (W_out, H_out) [px].
    scene : Scene3D
        What the scene holds and the camera's artefacts.
    texture : GroundTexture, optional
        Ground texture; default ``make_ground_texture(scene.seed)``.
    far_m : float
        Nothing farther than this along the optical axis is drawn (sky) [m].
    """

    def __init__(
        self,
        camera: Camera = ZENMUSE_Z30,
        output_size_px: tuple[int, int] = (640, 360),
        *,
        scene: Scene3D | None = None,
        texture: GroundTexture | None = None,
        far_m: float = 2000.0,
        sky_bgr: tuple[int, int, int] = SKY_BGR,
        sun_wcs: tuple[float, float, float] = SUN_WCS,
    ) -> None:
        self.camera = camera
        self.scene = scene if scene is not None else Scene3D()
        self.output_size_px = image_size_pair(output_size_px, "output_size_px")
        self.texture = texture if texture is not None else make_ground_texture(self.scene.seed)
        self.far_m = positive_float(far_m, "far_m")
        self.sky_bgr = tuple(int(v) for v in sky_bgr)
        sun = np.asarray(sun_wcs, float)
        self._sun = sun / np.linalg.norm(sun)
        self.pixel_size = render_pixel_size(
            camera.pixel_size, camera.image_size_px, self.output_size_px
        )
        sc = self.scene
        self._clutter: Clutter | None = (
            layout_clutter(self.texture, sc.seed, sc.clutter_density, sc.parked_cars_per_km2)
            if sc.clutter
            else None
        )
        self._clutter_key: tuple[object, ...] | None = None
        self._clutter_origin = np.zeros(3)
        self._gpu: Gpu | None = None
        self._noise = SensorNoise(sc.noise_dn, sc.seed)

    @property
    def subject_radius(self) -> float:
        """r [m] of the life-size subject (:func:`.meshes.subject_radius`)."""
        return subject_radius(self.scene.subject)

    def ground_below(self, target_radius: float) -> float:
        """How far the ground lies below the target's reference point [m], for R_t."""
        return subject_half_height(self.scene.subject) * target_radius / self.subject_radius

    def intrinsics(self, focal_length: float) -> FloatArray:
        """K of the render for focal length f [m], shape (3, 3) [px]."""
        return render_intrinsics(
            focal_length, self.camera.pixel_size, self.camera.image_size_px, self.output_size_px
        )

    # ----------------------------------------------------------------------------------------
    # Public entry points
    # ----------------------------------------------------------------------------------------

    def render(
        self,
        camera_position: ArrayLike,
        cam_from_wcs: ArrayLike,
        focal_length: float,
        target_position: ArrayLike | None,
        target_radius: float | None = None,
        *,
        target_body_from_wcs: ArrayLike | None = None,
        with_mask: bool = False,
        target_phase: float = 0.0,
        motion: Motion | None = None,
        frame_index: int = 0,
        time_s: float = 0.0,
    ) -> RenderedFrame:
        """Render one view (as :meth:`uavcine.vision.render.Renderer.render`).

        Parameters
        ----------
        target_radius : float, optional
            R_t [m]: the subject is scaled to this enclosing radius (module notes); None: life
            size.
        target_phase : float
            Pedalling or gait phase [rad].
        motion : Motion, optional
            Velocities for the motion blur; None: no blur.
        frame_index : int
            Index of the frame in its clip (seeds the noise).
        time_s : float
            Clip time of the view [s], for ``scene.lighting`` (the clouds of clip key 0).

        ``texture_level`` of the result is 0 (OpenGL picks the mip level per pixel).
        """
        cam, rot = check_view(camera_position, cam_from_wcs)
        f = positive_float(focal_length, "focal_length")
        tgt = None if target_position is None else as_vectors(target_position, "target_position")
        scale = 1.0 if target_radius is None else positive_float(target_radius, "target_radius")
        scale /= 1.0 if target_radius is None else self.subject_radius
        body = (
            np.eye(3)
            if target_body_from_wcs is None
            else as_finite(target_body_from_wcs, "target_body_from_wcs")
        )
        if tgt is not None:
            self._ensure_clutter(tgt[None, :2], tgt)
        light = self._lights(np.array([float(time_s)]), 0)[0]
        return self._render(cam, rot, f, tgt, scale, body, float(target_phase), motion,
                            int(frame_index), light, with_mask)  # fmt: skip

    def clip_rois(
        self, views: ClipViews, target_radius: float | None = None
    ) -> tuple[FloatArray, BoolArray]:
        """Exact ROIs (M, 4) [px] (not clipped) and visibility (M,) of a clip (module notes)."""
        scale = self._scale(target_radius)
        ph = phases(self.scene.subject, views.target_position)
        out = np.full((views.focal_length.shape[0], 4), np.nan)
        vis = np.zeros(out.shape[0], bool)
        for m in range(out.shape[0]):
            pts = self._subject_points(
                views.target_position[m], views.target_body_from_wcs[m], scale, float(ph[m])
            )
            out[m], vis[m] = self._roi(
                pts, views.camera_position[m], views.cam_from_wcs[m], float(views.focal_length[m])
            )
        return out, vis

    def clip_frames(self, views: ClipViews, target_radius: float | None = None) -> Any:
        """The clip's BGR frames (H, W, 3), lazily, over a flat ground under the subject: the
        scene is shifted vertically by the target's altitude minus its ground distance, which
        changes neither the camera's view of the target nor the ROI. With
        ``scene.h264_bitrate_bps`` they come through H.264 at that bitrate."""
        frames = self._clip_frames(views, target_radius)
        if self.scene.h264_bitrate_bps > 0:
            return h264_frames(frames, float(views.fps), self.scene.h264_bitrate_bps)
        return frames

    def _clip_frames(self, views: ClipViews, target_radius: float | None) -> Any:
        scale = self._scale(target_radius)
        below = subject_half_height(self.scene.subject) * scale
        ph = phases(self.scene.subject, views.target_position)
        moves = motions(views)
        path = views.target_position[:, :2]
        self._ensure_clutter(path, views.target_position[0])
        moving = self.scene.exposure_s > 0 or self.scene.readout_s > 0
        n = views.focal_length.shape[0]
        key = zlib.crc32(np.ascontiguousarray(views.camera_position[0]).tobytes()) if n else 0
        lights = self._lights(np.arange(n) / float(views.fps), key)
        for m in range(n):
            lift = np.array([0.0, 0.0, views.target_position[m, 2] - below])
            frame = self._render(
                views.camera_position[m] - lift, views.cam_from_wcs[m],
                float(views.focal_length[m]), views.target_position[m] - lift, scale,
                views.target_body_from_wcs[m], float(ph[m]), moves[m] if moving else None, m,
                lights[m], False,
            )  # fmt: skip
            yield frame.image

    # ----------------------------------------------------------------------------------------

    def _lights(self, times_s: FloatArray, key: int) -> list[Light]:
        """The sun and ambient (no shadow map yet) at clip times (M,) [s] of clip ``key``."""
        sl = sun_light(self.scene.lighting, times_s, self._sun, AMBIENT, self.scene.seed, key)
        return [Light(sl.sun[m], float(sl.ambient[m]), float(sl.sun_gain[m]), None)
                for m in range(times_s.shape[0])]  # fmt: skip

    def _scale(self, target_radius: float | None) -> float:
        if target_radius is None:
            return 1.0
        return positive_float(target_radius, "target_radius") / self.subject_radius

    def _subject_points(
        self, tgt: FloatArray, body: FloatArray, scale: float, phase: float
    ) -> FloatArray:
        """The subject's vertices in WCS, shape (V, 3) [m]."""
        tri = subject_mesh(self.scene.subject, phase).triangles.reshape(-1, 3)
        return np.asarray(tgt + scale * tri @ body)  # body rows are its axes: WCS = body^T b

    def _roi(
        self, pts: FloatArray, cam: FloatArray, rot: FloatArray, f: float
    ) -> tuple[FloatArray, bool]:
        w, h = self.output_size_px
        k = self.intrinsics(f)
        c = (pts - cam) @ rot.T
        if not (c[:, 2] > gl.NEAR_M).all():
            return np.full(4, np.nan), False
        u = k[0, 0] * c[:, 0] / c[:, 2] + k[0, 2]
        v = k[1, 1] * c[:, 1] / c[:, 2] + k[1, 2]
        u0, u1, v0, v1 = float(u.min()), float(u.max()), float(v.min()), float(v.max())
        roi = np.array([u0 + 0.5, v0 + 0.5, u1 - u0, v1 - v0])
        visible = u1 >= -0.5 and u0 <= w - 0.5 and v1 >= -0.5 and v0 <= h - 0.5
        return roi, visible

    def _ensure_clutter(self, path: FloatArray, centre: FloatArray) -> None:
        """Build (or keep) the clutter mesh around ``centre`` clear of ``path``."""
        if self._clutter is None:
            return
        key = (np.round(centre[:2], 1).tobytes(), np.round(path, 1).tobytes())
        if key == self._clutter_key:
            return
        mesh = clutter_mesh(
            self._clutter, centre[:2], self.scene.clutter_radius_m, path, self.scene.clearance_m
        )
        self._clutter_key = key
        self._clutter_origin = np.array([centre[0], centre[1], 0.0])
        gpu = self._ensure_gpu()
        gpu.upload("clutter", mesh)

    def _ensure_gpu(self) -> Gpu:
        if self._gpu is None:
            self._gpu = Gpu(self.texture, self.output_size_px, self.far_m)
        return self._gpu

    def _render(
        self,
        cam: FloatArray,
        rot: FloatArray,
        f: float,
        tgt: FloatArray | None,
        scale: float,
        body: FloatArray,
        phase: float,
        motion: Motion | None,
        frame_index: int,
        light: Light,
        with_mask: bool,
    ) -> RenderedFrame:
        gpu = self._ensure_gpu()
        w, h = self.output_size_px
        nan4 = np.full(4, np.nan)
        roi, visible, centre = nan4, False, np.full(2, np.inf)
        if tgt is not None:
            pts = self._subject_points(tgt, body, scale, phase)
            roi, visible = self._roi(pts, cam, rot, f)
            c = rot @ (tgt - cam)
            k = self.intrinsics(f)
            if c[2] > 0:
                centre = np.array(
                    [k[0, 0] * c[0] / c[2] + k[0, 2], k[1, 1] * c[1] / c[2] + k[1, 2]]
                )
            subj = subject_mesh(self.scene.subject, phase)
            gpu.upload("subject", subj)
            if self.scene.distractor:
                gpu.upload("distractor", subject_mesh(self.scene.subject, phase + 2.1))
        clipped = nan4.copy()
        if visible:
            x_lo, y_lo = max(roi[0] - 0.5, -0.5), max(roi[1] - 0.5, -0.5)
            x_hi = min(roi[0] - 0.5 + roi[2], w - 0.5)
            y_hi = min(roi[1] - 0.5 + roi[3], h - 0.5)
            clipped = np.array([x_lo + 0.5, y_lo + 0.5, x_hi - x_lo, y_hi - y_lo])

        if self.scene.shadows and tgt is not None:
            shadow = gl.light_matrix(light.sun, tgt - cam, self.scene.shadow_extent_m)
            gpu.shadow_pass(shadow, self._models(cam, tgt, scale, body))
            light = light._replace(shadow=shadow)
        proj = gl.projection(self.intrinsics(f), (w, h), self.far_m)

        sc = self.scene
        blur = motion is not None and sc.exposure_s > 0
        times = blur_times(sc.exposure_s, sc.blur_samples if blur else 1)
        rolling = motion is not None and sc.readout_s > 0
        bands = shutter_bands(h, sc.readout_s, sc.shutter_slices) if rolling else [(None, 0.0)]
        subframes, mask = [], None
        for s, t in enumerate(times):
            views = []
            for rows, dt in bands:
                cam_t, rot_t, tgt_t = _moved(cam, rot, tgt, motion, t + dt)
                shift = None if rows is None else cam_t - cam
                models = self._models(cam_t, tgt_t, scale, body)
                views.append(View(cam_t, rot_t, models, rows, shift))
            rgba = gpu.draw(views, proj, light, self.sky_bgr)
            if s == len(times) // 2 and with_mask:
                mask = rgba[..., 3] > 127
            subframes.append(rgba[..., :3])
        image = mean_of_subframes(subframes)
        if self.scene.noise_dn > 0:
            image = self._noise.add(image, cam, rot, frame_index)
        return RenderedFrame(image, roi, clipped, centre, visible, 0, mask)

    def _models(
        self, cam: FloatArray, tgt: FloatArray | None, scale: float, body: FloatArray
    ) -> list[Model]:
        """The meshes to draw from camera ``cam`` (WCS [m])."""
        out: list[Model] = []
        if "clutter" in (self._gpu.buffers if self._gpu else {}):
            out.append(Model("clutter", np.eye(3), self._clutter_origin - cam, 0.0))
        if tgt is not None:
            r = scale * body.T
            out.append(Model("subject", r, tgt - cam, 1.0))
            if self.scene.distractor:
                fwd, left = self.scene.distractor_offset_m
                off = body.T @ np.array([fwd, left, 0.0])
                out.append(Model("distractor", r, tgt + off - cam, 0.0))
        return out


def _moved(
    cam: FloatArray, rot: FloatArray, tgt: FloatArray | None, motion: Motion | None, t: float
) -> tuple[FloatArray, FloatArray, FloatArray | None]:
    """The camera (centre, camera-from-WCS) and the target ``t`` [s] after the frame's time,
    moved and turned by their velocities (the frame's own view at t = 0 or without motion)."""
    if motion is None or t == 0.0:
        return cam, rot, tgt
    rot_t = rot @ Rotation.from_rotvec(motion.camera_angular_velocity * t).as_matrix().T
    tgt_t = None if tgt is None else tgt + motion.target_velocity * t
    return cam + motion.camera_velocity * t, rot_t, tgt_t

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
2. **Sensor noise**: Gaussian, ``noise_dn`` [digital numbers of 0-255] per channel, seeded by the
   scene's seed, the frame's index and a hash of the view (same inputs, same bytes).
3. **H.264** (off by default, ``h264_bitrate_bps``): a clip's frames through libx264 and back
   at that bitrate (:mod:`uavcine.vision.scene3d.codec`, PyAV's wheel: OpenCV's has no H.264
   encoder).

Clutter and a distractor (another subject of the same look, beside the target at a fixed body
offset, its own phase) are occluders drawn with the subject; ``clutter=False`` and
``distractor=False`` leave the ground and the subject alone.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field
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
from uavcine.vision.scene3d.codec import h264_frames
from uavcine.vision.scene3d.meshes import (
    DEFAULT_SUBJECT,
    SUBJECTS,
    Mesh,
    phases,
    subject_half_height,
    subject_mesh,
    subject_radius,
)
from uavcine.vision.scene3d.world import Clutter, clutter_mesh, layout_clutter
from uavcine.vision.texture import GroundTexture, make_ground_texture

__all__ = ["Renderer3D", "Scene3D"]

BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class Scene3D:
    """What the 3D scene holds and how the camera records it (module notes).

    Attributes
    ----------
    subject : str
        One of :data:`~uavcine.vision.scene3d.meshes.SUBJECTS`.
    clutter : bool
        Trees, poles and buildings (occluders).
    clutter_density : float
        Scale of :data:`~uavcine.vision.scene3d.world.DENSITY_PER_KM2`.
    parked_cars_per_km2 : float
        Parked cars (the car subject's mesh) among the clutter [1/km^2]; 0: none.
    clutter_radius_m : float
        Clutter is drawn within this distance of the subject [m].
    clearance_m : float
        Clutter keeps this far from the subject's path [m].
    shadows : bool
        The sun's shadow map (a square of 2 ``shadow_extent_m`` around the subject).
    shadow_extent_m : float
        Half side of the shadow map's square [m].
    distractor : bool
        A look-alike subject beside the target.
    distractor_offset_m : (float, float)
        Its offset in the target's body frame (forward, left) [m].
    exposure_s : float
        Exposure time of the motion blur [s]; 0: no blur.
    blur_samples : int
        Sub-frames over the exposure (odd).
    noise_dn : float
        Sensor noise sigma [DN]; 0: none.
    h264_bitrate_bps : float
        H.264 compression of a clip's frames at this bitrate [bit/s] before the tracker sees
        them (:func:`uavcine.vision.scene3d.codec.h264_frames`; ``clip_frames`` only: a single
        ``render`` is one uncompressed view); 0: none.
    seed : int
        Seed of the clutter layout, the ground texture and the noise.
    """

    subject: str = DEFAULT_SUBJECT
    clutter: bool = True
    clutter_density: float = 1.0
    parked_cars_per_km2: float = 0.0
    clutter_radius_m: float = 250.0
    clearance_m: float = 3.0
    shadows: bool = True
    shadow_extent_m: float = 30.0
    distractor: bool = False
    distractor_offset_m: tuple[float, float] = (-3.0, 2.0)
    exposure_s: float = 0.01
    blur_samples: int = 3
    noise_dn: float = 2.0
    h264_bitrate_bps: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.subject not in SUBJECTS:
            raise ValueError(f"'subject' must be one of {', '.join(SUBJECTS)}: {self.subject!r}")
        values = (self.exposure_s, self.noise_dn, self.clutter_density, self.h264_bitrate_bps,
                  self.parked_cars_per_km2)  # fmt: skip
        if not all(v >= 0 for v in values):
            raise ValueError(
                "'exposure_s', 'noise_dn', 'clutter_density', 'h264_bitrate_bps' and "
                "'parked_cars_per_km2' must be "
                f">= 0: {', '.join(map(str, values))}"
            )
        if self.blur_samples < 1 or self.blur_samples % 2 == 0:
            raise ValueError(f"'blur_samples' must be an odd integer >= 1: {self.blur_samples}")


@dataclass(slots=True)
class _Gpu:
    """The GL objects of one renderer (created at the first frame)."""

    ctx: Any
    prog: Any
    shadow_prog: Any
    fbo: Any
    shadow_fbo: Any
    shadow_tex: Any
    ground_tex: Any
    ground_vao: Any
    buffers: dict[str, Any] = field(default_factory=dict)


_SHADOW_PX = 1024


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
        self._gpu: _Gpu | None = None
        self._noise_bank: np.ndarray | None = None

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
        return self._render(cam, rot, f, tgt, scale, body, float(target_phase), motion,
                            int(frame_index), with_mask)  # fmt: skip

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
        blur = self.scene.exposure_s > 0
        for m in range(views.focal_length.shape[0]):
            lift = np.array([0.0, 0.0, views.target_position[m, 2] - below])
            frame = self._render(
                views.camera_position[m] - lift, views.cam_from_wcs[m],
                float(views.focal_length[m]), views.target_position[m] - lift, scale,
                views.target_body_from_wcs[m], float(ph[m]), moves[m] if blur else None, m,
                False,
            )  # fmt: skip
            yield frame.image

    # ----------------------------------------------------------------------------------------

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
        self._upload(gpu, "clutter", mesh)

    # ----------------------------------------------------------------------------------------
    # OpenGL
    # ----------------------------------------------------------------------------------------

    def _ensure_gpu(self) -> _Gpu:
        if self._gpu is not None:
            return self._gpu
        import moderngl  # the context below has required the extra

        ctx = gl.create_context()
        w, h = self.output_size_px
        fbo = ctx.framebuffer(
            color_attachments=[ctx.renderbuffer((w, h), 4)],
            depth_attachment=ctx.depth_renderbuffer((w, h)),
        )
        shadow_tex = ctx.depth_texture((_SHADOW_PX, _SHADOW_PX))
        shadow_tex.compare_func = "<="
        shadow_tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        shadow_fbo = ctx.framebuffer(depth_attachment=shadow_tex)
        level0 = np.ascontiguousarray(self.texture.levels[0])
        n = self.texture.size_px
        ground_tex = ctx.texture((n, n), 4, level0.tobytes())
        ground_tex.build_mipmaps()
        ground_tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        # Trilinear, not anisotropic: 8x anisotropy costs ~40 % more per frame on llvmpipe.
        prog = gl.program(ctx)
        shadow_prog = gl.shadow_program(ctx)
        # The ground: one quad of side 2 far_m under the camera (camera-relative, z set per frame
        # through model_off).
        r = self.far_m
        quad = np.array(
            [[-r, -r, 0], [r, -r, 0], [r, r, 0], [-r, -r, 0], [r, r, 0], [-r, r, 0]], np.float32
        )
        data = np.hstack([quad, np.zeros((6, 4), np.float32)])
        vbo = ctx.buffer(data.tobytes())
        ground_vao = ctx.vertex_array(prog, [(vbo, "3f 3f 1f", "in_pos", "in_col", "in_tex")])
        self._gpu = _Gpu(ctx, prog, shadow_prog, fbo, shadow_fbo, shadow_tex, ground_tex,
                         ground_vao)  # fmt: skip
        return self._gpu

    def _upload(self, gpu: _Gpu, name: str, mesh: Mesh | None) -> None:
        """(Re)fill the vertex buffer ``name`` with a mesh (None: draw nothing)."""
        if mesh is None:
            gpu.buffers.pop(name, None)
            return
        t = mesh.triangles.shape[0]
        data = np.empty((t, 3, 7), np.float32)
        data[..., :3] = mesh.triangles
        data[..., 3:6] = mesh.colour[:, None, :]
        data[..., 6] = mesh.texture[:, None]
        raw = data.tobytes()
        old = gpu.buffers.get(name)
        if old is not None and old[0].size == len(raw):
            old[0].write(raw)
            return
        vbo = gpu.ctx.buffer(raw)
        vao = gpu.ctx.vertex_array(gpu.prog, [(vbo, "3f 3f 1f", "in_pos", "in_col", "in_tex")])
        svao = gpu.ctx.vertex_array(gpu.shadow_prog, [(vbo, "3f 16x", "in_pos")])
        gpu.buffers[name] = (vbo, vao, svao)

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
            self._upload(gpu, "subject", subj)
            if self.scene.distractor:
                self._upload(gpu, "distractor", subject_mesh(self.scene.subject, phase + 2.1))
        clipped = nan4.copy()
        if visible:
            x_lo, y_lo = max(roi[0] - 0.5, -0.5), max(roi[1] - 0.5, -0.5)
            x_hi = min(roi[0] - 0.5 + roi[2], w - 0.5)
            y_hi = min(roi[1] - 0.5 + roi[3], h - 0.5)
            clipped = np.array([x_lo + 0.5, y_lo + 0.5, x_hi - x_lo, y_hi - y_lo])

        light = None
        if self.scene.shadows and tgt is not None:
            light = gl.light_matrix(self._sun, tgt - cam, self.scene.shadow_extent_m)
            self._shadow_pass(gpu, light, cam, tgt, scale, body)

        samples = self.scene.blur_samples if motion is not None else 1
        mid = samples // 2
        acc: np.ndarray | None = None
        mask = None
        for s in range(samples):
            t = self.scene.exposure_s * ((s + 0.5) / samples - 0.5) if samples > 1 else 0.0
            if s == mid:
                t = 0.0
            cam_t, rot_t, tgt_t = cam, rot, tgt
            if motion is not None and t != 0.0:
                cam_t = cam + motion.camera_velocity * t
                rot_t = rot @ Rotation.from_rotvec(motion.camera_angular_velocity * t).as_matrix().T
                tgt_t = None if tgt is None else tgt + motion.target_velocity * t
            rgba = self._draw(gpu, cam_t, rot_t, f, tgt_t, scale, body, light)
            if s == mid and with_mask:
                mask = rgba[..., 3] > 127
            if samples == 1:
                acc = rgba[..., :3]
            elif acc is None:
                acc = rgba[..., :3].astype(np.uint16)
            else:
                acc += rgba[..., :3]
        assert acc is not None  # samples >= 1
        if samples > 1:
            image = ((acc + samples // 2) // samples).astype(np.uint8)
        else:
            image = np.ascontiguousarray(acc)
        if self.scene.noise_dn > 0:
            image = self._noise(image, cam, rot, frame_index)
        return RenderedFrame(image, roi, clipped, centre, visible, 0, mask)

    def _noise(
        self, image: np.ndarray, cam: FloatArray, rot: FloatArray, frame_index: int
    ) -> np.ndarray:
        """Add the sensor noise: a window, at an offset drawn from the frame's seed, of a
        seeded noise field twice the frame's size (one draw per renderer; a whole-frame Gaussian
        draw per frame would cost more than the rasterisation)."""
        h, w = image.shape[:2]
        if self._noise_bank is None:
            rng = np.random.default_rng([self.scene.seed, 7])
            field = rng.standard_normal((2 * h, 2 * w, 3), dtype=np.float32)
            self._noise_bank = np.round(field * np.float32(self.scene.noise_dn)).astype(np.int16)
        view = zlib.crc32(np.concatenate([cam, rot.ravel()]).tobytes())
        rng = np.random.default_rng([self.scene.seed, frame_index, view])
        dy, dx = (int(v) for v in rng.integers(0, (h, w)))
        noisy = image + self._noise_bank[dy : dy + h, dx : dx + w]
        return np.clip(noisy, 0, 255).astype(np.uint8)

    def _models(
        self, cam: FloatArray, tgt: FloatArray | None, scale: float, body: FloatArray
    ) -> list[tuple[str, FloatArray, FloatArray, float]]:
        """(buffer, WCS-from-model rotation, camera-relative offset, subject flag) to draw."""
        out: list[tuple[str, FloatArray, FloatArray, float]] = []
        if "clutter" in (self._gpu.buffers if self._gpu else {}):
            out.append(("clutter", np.eye(3), self._clutter_origin - cam, 0.0))
        if tgt is not None:
            r = scale * body.T
            out.append(("subject", r, tgt - cam, 1.0))
            if self.scene.distractor:
                fwd, left = self.scene.distractor_offset_m
                off = body.T @ np.array([fwd, left, 0.0])
                out.append(("distractor", r, tgt + off - cam, 0.0))
        return out

    def _shadow_pass(
        self, gpu: _Gpu, light: FloatArray, cam: FloatArray, tgt: FloatArray, scale: float,
        body: FloatArray,
    ) -> None:  # fmt: skip
        gpu.shadow_fbo.use()
        gpu.shadow_fbo.clear(depth=1.0)
        gpu.ctx.enable(gpu.ctx.DEPTH_TEST)
        prog = gpu.shadow_prog
        prog["light"].write(gl.mat(light))
        for name, r, off, _ in self._models(cam, tgt, scale, body):
            prog["model_rot"].write(gl.mat(r))
            prog["model_off"].write(gl.vec(off))
            gpu.buffers[name][2].render()

    def _draw(
        self, gpu: _Gpu, cam: FloatArray, rot: FloatArray, f: float, tgt: FloatArray | None,
        scale: float, body: FloatArray, light: FloatArray | None,
    ) -> np.ndarray:  # fmt: skip
        """One sub-frame: RGBA (H, W, 4) uint8 with BGR in RGB and the subject's mask in A."""
        w, h = self.output_size_px
        ctx, prog = gpu.ctx, gpu.prog
        gpu.fbo.use()
        sky = [v / 255.0 for v in self.sky_bgr]
        gpu.fbo.clear(sky[0], sky[1], sky[2], 0.0, depth=1.0)
        ctx.enable(ctx.DEPTH_TEST)
        prog["view_rot"].write(gl.mat(rot))
        prog["proj"].write(gl.mat(gl.projection(self.intrinsics(f), (w, h), self.far_m)))
        prog["sun"].write(gl.vec(self._sun))
        prog["ambient"].value = AMBIENT
        prog["checker_m"].value = 0.25
        prog["period_m"].value = self.texture.period_m
        prog["shadows"].value = 1 if light is not None else 0
        prog["light"].write(gl.mat(light if light is not None else np.eye(4)))
        gpu.ground_tex.use(location=0)
        gpu.shadow_tex.use(location=1)
        prog["ground_tex"].value = 0
        prog["shadow_map"].value = 1
        # Ground: z = 0 in WCS, i.e. -cam_z relative to the camera; its texture coordinates are
        # WCS x, y modulo the period (float precision however far the camera has travelled).
        period = self.texture.period_m
        prog["ground"].value = 1
        prog["subject"].value = 0.0
        prog["ground_shift"].write(gl.vec(np.mod(cam[:2], period)))
        prog["model_rot"].write(gl.mat(np.eye(3)))
        prog["model_off"].write(gl.vec([0.0, 0.0, -cam[2]]))
        gpu.ground_vao.render()
        prog["ground"].value = 0
        for name, r, off, flag in self._models(cam, tgt, scale, body):
            prog["subject"].value = flag
            prog["model_rot"].write(gl.mat(r))
            prog["model_off"].write(gl.vec(off))
            gpu.buffers[name][1].render()
        raw = gpu.fbo.read(components=4, alignment=1)
        return np.frombuffer(raw, np.uint8).reshape(h, w, 4)

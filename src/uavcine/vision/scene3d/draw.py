"""The scene's GL objects and its draw: the framebuffers, the ground quad and texture, the meshes'
vertex buffers, the sun's shadow pass and one sub-frame's colour pass (docs/scenes.md).

The renderer (:mod:`uavcine.vision.scene3d.render3d`) says what to draw where (a list of
:class:`Model`, camera-relative, :mod:`uavcine.vision.scene3d.gl`'s conventions) and how it is
lit (:class:`Light`); :class:`Gpu` owns the OpenGL state and the read-back.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from uavcine.util.validation import FloatArray
from uavcine.vision.scene3d import gl
from uavcine.vision.scene3d.meshes import Mesh
from uavcine.vision.texture import GroundTexture

__all__ = ["SHADOW_PX", "Gpu", "Light", "Model", "View"]

#: Side of the square shadow map [px].
SHADOW_PX = 1024


class Model(NamedTuple):
    """One mesh to draw.

    Attributes
    ----------
    buffer : str
        Name of its vertex buffer (:meth:`Gpu.upload`).
    rotation : ndarray, shape (3, 3)
        WCS from model, with the model's scale.
    offset : ndarray, shape (3,)
        The model's origin, camera-relative WCS [m].
    subject : float
        1 for the subject (its pixels set the mask's alpha), 0 otherwise.
    """

    buffer: str
    rotation: FloatArray
    offset: FloatArray
    subject: float


class Light(NamedTuple):
    """How a sub-frame is lit: shade = colour (ambient + sun_gain lambert shadow)
    (:mod:`uavcine.vision.scene3d.lighting`).

    Attributes
    ----------
    sun : ndarray, shape (3,)
        Unit vector towards the sun, WCS.
    ambient : float
        Ambient share of the full light.
    sun_gain : float
        The direct sun's factor (1 - ambient under a clear sky).
    shadow : ndarray, shape (4, 4), or None
        The sun's clip from camera-relative WCS (:func:`.gl.light_matrix`) of the shadow map
        drawn by :meth:`Gpu.shadow_pass`; None: no shadows.
    """

    sun: FloatArray
    ambient: float
    sun_gain: float
    shadow: FloatArray | None


class View(NamedTuple):
    """What a camera sees, drawn into some rows of a sub-frame.

    Attributes
    ----------
    cam : ndarray, shape (3,)
        Camera centre, WCS [m].
    rot : ndarray, shape (3, 3)
        Camera from WCS.
    models : list of Model
        The meshes, relative to ``cam``.
    rows : (int, int) or None
        Image rows [v0, v1) it is drawn into (a rolling shutter's band); None: all.
    shadow_shift : ndarray, shape (3,), or None
        ``cam`` minus the camera the shadow map was drawn for [m], so that the map's lookup
        lands where the shadow is; None: no correction (the motion blur's sub-frames, which
        keep the frame camera's map as they always had: a shift of at most v exposure / 2).
    """

    cam: FloatArray
    rot: FloatArray
    models: list[Model]
    rows: tuple[int, int] | None
    shadow_shift: FloatArray | None


class Gpu:
    """The GL objects of one renderer: a context, the colour framebuffer of (W, H) [px], the
    shadow map, the ground quad (side 2 ``far_m``) with the texture's mipmaps, and the named
    vertex buffers of the meshes."""

    def __init__(self, texture: GroundTexture, size_px: tuple[int, int], far_m: float) -> None:
        import moderngl  # the context below has required the extra

        ctx = gl.create_context()
        self.ctx = ctx
        self.size_px = size_px
        self.period_m = texture.period_m
        w, h = size_px
        self.fbo = ctx.framebuffer(
            color_attachments=[ctx.renderbuffer((w, h), 4)],
            depth_attachment=ctx.depth_renderbuffer((w, h)),
        )
        self.shadow_tex = ctx.depth_texture((SHADOW_PX, SHADOW_PX))
        self.shadow_tex.compare_func = "<="
        self.shadow_tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.shadow_fbo = ctx.framebuffer(depth_attachment=self.shadow_tex)
        level0 = np.ascontiguousarray(texture.levels[0])
        n = texture.size_px
        self.ground_tex = ctx.texture((n, n), 4, level0.tobytes())
        self.ground_tex.build_mipmaps()
        self.ground_tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        # Trilinear, not anisotropic: 8x anisotropy costs ~40 % more per frame on llvmpipe.
        self.prog = gl.program(ctx)
        self.shadow_prog = gl.shadow_program(ctx)
        # The ground: one quad of side 2 far_m under the camera (camera-relative, z set per frame
        # through model_off).
        r = far_m
        quad = np.array(
            [[-r, -r, 0], [r, -r, 0], [r, r, 0], [-r, -r, 0], [r, r, 0], [-r, r, 0]], np.float32
        )
        data = np.hstack([quad, np.zeros((6, 4), np.float32)])
        vbo = ctx.buffer(data.tobytes())
        self.ground_vao = ctx.vertex_array(
            self.prog, [(vbo, "3f 3f 1f", "in_pos", "in_col", "in_tex")]
        )
        self.buffers: dict[str, Any] = {}

    def upload(self, name: str, mesh: Mesh | None) -> None:
        """(Re)fill the vertex buffer ``name`` with a mesh (None: draw nothing)."""
        if mesh is None:
            self.buffers.pop(name, None)
            return
        t = mesh.triangles.shape[0]
        data = np.empty((t, 3, 7), np.float32)
        data[..., :3] = mesh.triangles
        data[..., 3:6] = mesh.colour[:, None, :]
        data[..., 6] = mesh.texture[:, None]
        raw = data.tobytes()
        old = self.buffers.get(name)
        if old is not None and old[0].size == len(raw):
            old[0].write(raw)
            return
        vbo = self.ctx.buffer(raw)
        vao = self.ctx.vertex_array(self.prog, [(vbo, "3f 3f 1f", "in_pos", "in_col", "in_tex")])
        svao = self.ctx.vertex_array(self.shadow_prog, [(vbo, "3f 16x", "in_pos")])
        self.buffers[name] = (vbo, vao, svao)

    def shadow_pass(self, light: FloatArray, models: list[Model]) -> None:
        """Draw the models' depth into the shadow map as the sun sees them."""
        self.shadow_fbo.use()
        self.shadow_fbo.clear(depth=1.0)
        self.ctx.enable(self.ctx.DEPTH_TEST)
        prog = self.shadow_prog
        prog["light"].write(gl.mat(light))
        for model in models:
            prog["model_rot"].write(gl.mat(model.rotation))
            prog["model_off"].write(gl.vec(model.offset))
            self.buffers[model.buffer][2].render()

    def draw(
        self,
        views: list[View],
        proj: FloatArray,
        light: Light,
        sky_bgr: tuple[int, ...],
    ) -> np.ndarray:
        """One sub-frame: each view drawn into its rows (all of them for ``rows=None``) with the
        projection ``proj`` (:func:`.gl.projection`). RGBA (H, W, 4) uint8 with BGR in RGB and the
        subject's mask in A."""
        w, h = self.size_px
        ctx, prog = self.ctx, self.prog
        self.fbo.use()
        sky = [v / 255.0 for v in sky_bgr]
        self.fbo.clear(sky[0], sky[1], sky[2], 0.0, depth=1.0)
        ctx.enable(ctx.DEPTH_TEST)
        prog["proj"].write(gl.mat(proj))
        prog["sun"].write(gl.vec(light.sun))
        prog["ambient"].value = light.ambient
        prog["sun_gain"].value = light.sun_gain
        prog["checker_m"].value = 0.25
        prog["period_m"].value = self.period_m
        prog["shadows"].value = 1 if light.shadow is not None else 0
        self.ground_tex.use(location=0)
        self.shadow_tex.use(location=1)
        prog["ground_tex"].value = 0
        prog["shadow_map"].value = 1
        for view in views:
            if view.rows is not None:
                self.fbo.scissor = (0, view.rows[0], w, view.rows[1] - view.rows[0])
            self._draw_view(view, light)
        if views[-1].rows is not None:
            self.fbo.scissor = None
        raw = self.fbo.read(components=4, alignment=1)
        return np.frombuffer(raw, np.uint8).reshape(h, w, 4)

    def _draw_view(self, view: View, light: Light) -> None:
        prog, cam = self.prog, view.cam
        prog["view_rot"].write(gl.mat(view.rot))
        shadow = np.eye(4) if light.shadow is None else light.shadow
        if view.shadow_shift is not None:  # the map's frame is the frame camera's (View)
            shadow = shadow @ _translation(view.shadow_shift)
        prog["light"].write(gl.mat(shadow))
        # Ground: z = 0 in WCS, i.e. -cam_z relative to the camera; its texture coordinates are
        # WCS x, y modulo the period (float precision however far the camera has travelled).
        prog["ground"].value = 1
        prog["subject"].value = 0.0
        prog["ground_shift"].write(gl.vec(np.mod(cam[:2], self.period_m)))
        prog["model_rot"].write(gl.mat(np.eye(3)))
        prog["model_off"].write(gl.vec([0.0, 0.0, -cam[2]]))
        self.ground_vao.render()
        prog["ground"].value = 0
        for model in view.models:
            prog["subject"].value = model.subject
            prog["model_rot"].write(gl.mat(model.rotation))
            prog["model_off"].write(gl.vec(model.offset))
            self.buffers[model.buffer][1].render()


def _translation(shift: FloatArray) -> FloatArray:
    out = np.eye(4)
    out[:3, 3] = shift
    return out

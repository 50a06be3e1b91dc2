"""The OpenGL side of the 3D scene: a headless moderngl context on Mesa's EGL (llvmpipe on a
CPU), the shaders, and the projection matrices.

Why moderngl on EGL (docs/scenes.md, "Rasteriser"): it installs from PyPI as a wheel
(moderngl + glcontext), needs only the system's libEGL (Mesa, no X server, no GPU) and draws a
640x360 frame of the scene in a few milliseconds on one core; pyrender needs PyOpenGL, trimesh and
OSMesa or EGL as well, and renders through a scene graph we would only bypass.

Threads: llvmpipe rasterises with as many threads as cores unless ``LP_NUM_THREADS`` says
otherwise. The context is created with ``LP_NUM_THREADS=1`` unless the variable is already set:
the tools run one process per core, so a renderer must not spread over the others. The image
does not depend on the number of threads (llvmpipe bins by tiles, each drawn by one thread in
primitive order).

Conventions. Every position handed to OpenGL is relative to the camera centre (float32 keeps mm
precision kilometres from the origin). The projection maps the OpenCV camera frame (x right,
y down, z forward) to clip space so that framebuffer row j is image row v = j and pixel centres
are at integer (u, v) (:mod:`uavcine.vision.render`): no flip after the read-back.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from uavcine.util.extras import require
from uavcine.util.validation import FloatArray

__all__ = ["NEAR_M", "create_context", "light_matrix", "program", "projection", "shadow_program"]

#: Near clipping plane [m]: geometry closer to the camera than this is not drawn.
NEAR_M = 0.05


def create_context() -> Any:
    """A standalone moderngl context on EGL (module notes on threads)."""
    os.environ.setdefault("LP_NUM_THREADS", "1")
    with require("render"):
        import moderngl
    try:
        return moderngl.create_standalone_context(backend="egl")  # type: ignore[arg-type]
    except Exception as exc:  # glcontext raises a bare Exception when EGL is missing
        raise RuntimeError(
            f"the 3D scene needs OpenGL 3.3 through EGL (Mesa's libEGL): {exc}"
        ) from exc


def projection(k: FloatArray, size: tuple[int, int], far_m: float) -> FloatArray:
    """Clip from the OpenCV camera frame, shape (4, 4), for intrinsics K [px], (W, H) [px].

    x_ndc = 2 (u + 0.5) / W - 1 and y_ndc = 2 (v + 0.5) / H - 1 (module notes); depth maps
    [NEAR_M, far_m] along the optical axis to [-1, 1].
    """
    w, h = size
    n, f = NEAR_M, float(far_m)
    return np.array(
        [
            [2 * k[0, 0] / w, 0.0, 2 * (k[0, 2] + 0.5) / w - 1, 0.0],
            [0.0, 2 * k[1, 1] / h, 2 * (k[1, 2] + 0.5) / h - 1, 0.0],
            [0.0, 0.0, (f + n) / (f - n), -2 * f * n / (f - n)],
            [0.0, 0.0, 1.0, 0.0],
        ]
    )


def light_matrix(sun: FloatArray, centre: FloatArray, half_extent_m: float) -> FloatArray:
    """Clip from camera-relative WCS for the sun's orthographic view of the square of half side
    ``half_extent_m`` around ``centre`` (camera-relative WCS [m]), shape (4, 4)."""
    back = sun / np.linalg.norm(sun)  # towards the sun: the light looks along -back
    up = np.array([0.0, 0.0, 1.0]) if abs(back[2]) < 0.99 else np.array([1.0, 0.0, 0.0])
    x = np.cross(up, back)
    x /= np.linalg.norm(x)
    y = np.cross(back, x)
    view = np.eye(4)
    view[:3, :3] = np.stack([x, y, back])
    view[:3, 3] = -view[:3, :3] @ centre
    depth = 2 * half_extent_m
    ortho = np.diag([1 / half_extent_m, 1 / half_extent_m, -1 / depth, 1.0])
    return np.asarray(ortho @ view)


_VERTEX = """
#version 330
uniform mat3 view_rot;    // camera from WCS
uniform mat4 proj;        // clip from camera
uniform mat3 model_rot;   // WCS from model (with its scale)
uniform vec3 model_off;   // model origin, camera-relative WCS
uniform mat4 light;       // the sun's clip from camera-relative WCS
in vec3 in_pos;
in vec3 in_col;
in float in_tex;
out vec3 v_world;
out vec3 v_body;
out vec3 v_col;
out float v_tex;
out vec4 v_light;
void main() {
    vec3 w = model_rot * in_pos + model_off;
    v_world = w;
    v_body = in_pos;
    v_col = in_col;
    v_tex = in_tex;
    v_light = light * vec4(w, 1.0);
    gl_Position = proj * vec4(view_rot * w, 1.0);
}
"""

_FRAGMENT = """
#version 330
uniform vec3 sun;
uniform float ambient;
uniform float sun_gain;    // the direct sun's factor: 1 - ambient under a clear sky
uniform float checker_m;
uniform float subject;     // 1 for the subject (the mask), 0 for the rest
uniform int ground;        // 1: textured ground plane, normal +z
uniform vec2 ground_shift; // camera x, y modulo the texture's period [m]
uniform float period_m;
uniform int shadows;
uniform sampler2D ground_tex;
uniform sampler2DShadow shadow_map;
in vec3 v_world;
in vec3 v_body;
in vec3 v_col;
in float v_tex;
in vec4 v_light;
out vec4 f_out;
void main() {
    vec3 n;
    vec3 c;
    if (ground == 1) {
        n = vec3(0.0, 0.0, 1.0);
        c = texture(ground_tex, (v_world.xy + ground_shift) / period_m).rgb;
    } else {
        // Flat shading: the face normal from the screen-space derivatives, turned towards the
        // camera (at the origin), so that the triangles' winding does not matter.
        n = normalize(cross(dFdx(v_world), dFdy(v_world)));
        if (dot(n, v_world) > 0.0) n = -n;
        c = v_col;
        if (v_tex > 0.0) {
            vec3 q = floor(v_body / checker_m);
            c *= 1.0 - 0.45 * v_tex * mod(q.x + q.y + q.z, 2.0);
        }
    }
    float lit = 1.0;
    if (shadows == 1) {
        vec3 l = v_light.xyz / v_light.w * 0.5 + 0.5;
        if (all(greaterThan(l, vec3(0.0))) && all(lessThan(l, vec3(1.0)))) {
            lit = texture(shadow_map, vec3(l.xy, l.z - 0.0008));
        }
    }
    float lambert = max(dot(n, sun), 0.0) * lit;
    f_out = vec4(c * (ambient + sun_gain * lambert), subject);
}
"""

_SHADOW_VERTEX = """
#version 330
uniform mat3 model_rot;
uniform vec3 model_off;
uniform mat4 light;
in vec3 in_pos;
void main() {
    gl_Position = light * vec4(model_rot * in_pos + model_off, 1.0);
}
"""

_SHADOW_FRAGMENT = """
#version 330
void main() {}
"""


def program(ctx: Any) -> Any:
    """The shading program (module notes)."""
    return ctx.program(vertex_shader=_VERTEX, fragment_shader=_FRAGMENT)


def shadow_program(ctx: Any) -> Any:
    """The depth-only program of the shadow map."""
    return ctx.program(vertex_shader=_SHADOW_VERTEX, fragment_shader=_SHADOW_FRAGMENT)


def mat(m: FloatArray) -> bytes:
    """A row-major numpy matrix as the bytes of the same GLSL (column-major) matrix."""
    return np.ascontiguousarray(np.asarray(m, np.float32).T).tobytes()


def vec(v: ArrayLike) -> bytes:
    """A vector's float32 bytes."""
    return np.asarray(v, np.float32).tobytes()

"""Synthetic camera views: a textured ground plane, a sky and the target sphere, with exact ROIs.

What the tracker in the loop sees. The scene is the WCS of :mod:`uavcine.model.geometry` (ENU
metres):

* **Ground**: the plane z = 0, covered by a procedurally generated, seeded, *periodic* texture
  (grass and soil parcels, bushes, grain and asphalt roads with lane markings; see
  :func:`make_ground_texture`). The camera sees the plane through a homography, so the whole ground
  is one ``cv2.warpPerspective`` of the texture, of the mip level whose texels match the ground
  footprint of a pixel on the optical axis (where the target is). Texture coordinates wrap
  (``BORDER_WRAP``) and the camera position is reduced by whole texture periods before the
  homography is built, so a clip of any length (km of travel) stays textured and keeps full
  floating-point precision.
* **Sky**: the pixels whose ray misses the ground, plus the ground farther than ``far_m`` along the
  optical axis (a far cut-off that hides the aliasing of the grazing ground near the horizon). Both
  are one half-plane of the image, bounded by a line parallel to the horizon, filled with a colour.
* **Target**: a sphere of radius R_t at its WCS position, ray-cast only inside the bounding box of
  its silhouette: Lambert shading under a sun plus a body-fixed checker (16 sectors of 22.5 deg in
  longitude x 6 latitude bands) so that trackers have features and a rotation of the target's body
  is visible. A sphere that dips through the ground plane is hidden beyond it (its ROI stays the
  whole sphere's).

Speed (one core, 640x360; ``benchmarks/bench_render.py``): the ground costs about one warp of the
frame (~1-1.5 ms), the sphere a few dozen float32 whole-box array operations (~2 ms for a close-up
filling 85 % of the frame height). No per-pixel Python.

Render size
-----------
The rendered image is a *downscaled sensor*: the full sensor of ``camera`` (W_cam x H_cam pixels of
s_x x s_y) is imaged onto W_out x H_out pixels, and the focal length in pixels scales with the width
ratio k = W_out / W_cam::

    f_px_x = f / s_x * k,   f_px_y = f / s_y * k,   principal point ((W_out - 1)/2, (H_out - 1)/2).

Equivalently the render has pixels of size (s_x / k, s_y / k) (:func:`render_pixel_size`), so
:func:`uavcine.model.geometry.project_points` with that pixel size and (W_out, H_out) gives render
pixels.
A 16:9 render of a 16:9 sensor (640x360 of 1920x1080: k = 1/3) keeps the field of view and the
coverage (ROI height / frame height) of every shot. Another aspect ratio crops or extends the frame
vertically about the centre.

Pixel and ROI conventions
-------------------------
Pixel centres are at integer coordinates (OpenCV; :mod:`uavcine.model.geometry`). An ROI is OpenCV's
``(x, y, w, h)`` [px] in which pixel i spans [i - 0.5, i + 0.5]: a silhouette whose continuous
extent is [u_min, u_max] x [v_min, v_max] in pixel-centre coordinates has the ROI
(u_min + 0.5, v_min + 0.5, u_max - u_min, v_max - v_min), and the pixel-mask bounding box
``cv2.boundingRect(mask)`` agrees with it to within 1 px.

Exact silhouette
----------------
Seen from the camera centre, a sphere of radius R with centre c (camera frame, |c| > R) fills the
cone of half-angle asin(R / |c|). Its image is a conic; when the sphere lies entirely in front of
the camera (c_z > R) it is an ellipse. Its bounding box is exact from the tangent planes: the
vertical image line x = x0 (normalised coordinates) is tangent when the plane through the camera
centre with normal (1, 0, -x0) is at distance R from c, (c_x - x0 c_z)^2 = R^2 (1 + x0^2), so

    x0 = (c_x c_z +- R sqrt(c_x^2 + c_z^2 - R^2)) / (c_z^2 - R^2),

and likewise y0 with c_y. On the optical axis this is the circle of radius f R / sqrt(z^2 - R^2)
(:func:`uavcine.model.shots.focal_length_for_coverage` with ``exact=True``).

Not visible
-----------
A target with c_z <= R (at or behind the camera, or straddling the camera's image plane, whose
silhouette is unbounded), or whose silhouette's bounding box misses the image, is flagged
``visible = False`` with a NaN ROI (``roi_clipped``) and is not drawn.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.geometry import image_size_pair, project_points
from uavcine.util.extras import require
from uavcine.util.validation import (
    FloatArray,
    as_finite,
    as_vectors,
    positive_float,
)
from uavcine.vision.clip import ClipViews
from uavcine.vision.intrinsics import (
    check_view,
    render_intrinsics,
    render_pixel_size,
    silhouette_bounds,
    sphere_roi_px,
)
from uavcine.vision.texture import GroundTexture, make_ground_texture

with require("vision"):
    import cv2

__all__ = [
    "GroundTexture",
    "RenderedFrame",
    "Renderer",
    "make_ground_texture",
    "render_intrinsics",
    "render_pixel_size",
    "sphere_roi_px",
]

U8Image = NDArray[np.uint8]
BoolArray = NDArray[np.bool_]

#: BGR colours of the scene [0-255].
SKY_BGR = (235, 200, 160)
TARGET_BGR = ((20, 110, 245), (150, 45, 25))  # orange and dark blue checker cells
#: Sun direction in WCS, towards the sun: azimuth 135 deg from east (north-west), elevation 50 deg.
SUN_WCS = (
    math.cos(math.radians(50)) * math.cos(math.radians(135)),
    math.cos(math.radians(50)) * math.sin(math.radians(135)),
    math.sin(math.radians(50)),
)
AMBIENT = 0.35  # share of the light that reaches the sphere's unlit side


# --------------------------------------------------------------------------------------------
# Renderer
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False)
class RenderedFrame:
    """One rendered view and its ground truth.

    Attributes
    ----------
    image : ndarray, shape (H, W, 3), uint8
        BGR image.
    roi : ndarray, shape (4,)
        Exact bounding box (x, y, w, h) [px] of the sphere's silhouette, OpenCV's convention (module
        notes), not clipped to the image; NaN unless the sphere is entirely in front of the camera.
    roi_clipped : ndarray, shape (4,)
        ``roi`` intersected with the image [-0.5, W - 0.5] x [-0.5, H - 0.5] (what a tracker can be
        initialised with); NaN when not ``visible``.
    centre_px : ndarray, shape (2,)
        Projection (u, v) [px] of the sphere's centre
        (:func:`uavcine.model.geometry.project_points`);
        +inf behind the camera. Under perspective it is not the centre of the ROI.
    visible : bool
        The sphere is entirely in front of the camera and its ROI overlaps the image.
    texture_level : int
        Mip level of the ground texture used (-1: no ground visible).
    mask : ndarray of bool, shape (H, W), or None
        Pixels showing the sphere (only with ``with_mask=True``).
    """

    image: U8Image
    roi: FloatArray
    roi_clipped: FloatArray
    centre_px: FloatArray
    visible: bool
    texture_level: int
    mask: BoolArray | None = None


class Renderer:
    """Renders camera views of the ground and the target sphere (see the module notes).

    Parameters
    ----------
    camera : Camera
        Sensor (resolution and pixel size) the render downscales.
    output_size_px : (int, int)
        Render resolution (W_out, H_out) [px].
    texture : GroundTexture, optional
        Ground texture; default ``make_ground_texture(seed)``.
    seed : int
        Seed of the default ground texture.
    far_m : float
        Ground farther than this along the optical axis (camera depth) is drawn as sky [m].
    sky_bgr, target_bgr : colours
        Sky colour and the two checker colours of the target (BGR, 0-255).
    sun_wcs : (float, float, float)
        Direction towards the sun in WCS (normalised here).

    Examples
    --------
    >>> import numpy as np
    >>> from uavcine.model.geometry import cam_from_wcs
    >>> renderer = Renderer(texture=make_ground_texture(0, size_px=256))
    >>> cam, tgt = np.array([-30.0, 0.0, 20.0]), np.array([0.0, 0.0, 1.0])
    >>> frame = renderer.render(cam, cam_from_wcs(cam, tgt, 0.0), 0.02, tgt, 1.0)
    >>> frame.image.shape, frame.visible
    ((360, 640, 3), True)
    """

    def __init__(
        self,
        camera: Camera = ZENMUSE_Z30,
        output_size_px: tuple[int, int] = (640, 360),
        *,
        texture: GroundTexture | None = None,
        seed: int = 0,
        far_m: float = 2000.0,
        sky_bgr: tuple[int, int, int] = SKY_BGR,
        target_bgr: tuple[tuple[int, int, int], tuple[int, int, int]] = TARGET_BGR,
        sun_wcs: tuple[float, float, float] = SUN_WCS,
    ) -> None:
        self.camera = camera
        self.output_size_px = image_size_pair(output_size_px, "output_size_px")
        self.texture = texture if texture is not None else make_ground_texture(seed)
        self.far_m = positive_float(far_m, "far_m")
        self.sky_bgr = tuple(int(v) for v in sky_bgr)
        sun = as_vectors(sun_wcs, "sun_wcs")
        norm = float(np.linalg.norm(sun))
        if norm == 0:
            raise ValueError("'sun_wcs' must be non-zero")
        self._sun = sun / norm
        self.pixel_size = render_pixel_size(
            camera.pixel_size, camera.image_size_px, self.output_size_px
        )
        # Colour look-up: 256 * checker cell + shade level 0..255 -> BGRA packed in a uint32, one
        # 4-byte gather per pixel (3-byte rows gather ~4x slower).
        shade = (AMBIENT + (1 - AMBIENT) * np.arange(256, dtype=np.float32) / 255.0)[None, :, None]
        cells = np.asarray(target_bgr, np.float32)[:, None, :]
        bgr = np.clip(cells * shade, 0, 255).astype(np.uint8).reshape(512, 3)
        bgra = np.concatenate([bgr, np.full((512, 1), 255, np.uint8)], axis=1)
        self._target_lut = np.ascontiguousarray(bgra).view(np.uint32).ravel()

    def intrinsics(self, focal_length: float) -> FloatArray:
        """K of the render for focal length f [m], shape (3, 3) [px]."""
        return render_intrinsics(
            focal_length, self.camera.pixel_size, self.camera.image_size_px, self.output_size_px
        )

    def render(
        self,
        camera_position: ArrayLike,
        cam_from_wcs: ArrayLike,
        focal_length: float,
        target_position: ArrayLike | None,
        target_radius: float = 1.0,
        *,
        target_body_from_wcs: ArrayLike | None = None,
        with_mask: bool = False,
    ) -> RenderedFrame:
        """Render one view.

        Parameters
        ----------
        camera_position : array_like, shape (3,)
            Camera centre in WCS [m].
        cam_from_wcs : array_like, shape (3, 3)
            Camera rotation, rows r1 (image x), r2 (image y), r3 (optical axis) in WCS; any
            rotation (roll allowed), e.g. :func:`uavcine.model.geometry.cam_from_wcs`.
        focal_length : float
            f [m].
        target_position : array_like of shape (3,), or None
            Sphere centre in WCS [m]; None renders the ground and sky only.
        target_radius : float
            R_t [m].
        target_body_from_wcs : array_like, shape (3, 3), optional
            Rotation of the target's body (rows: body axes in WCS), which carries the checker;
            e.g. :func:`uavcine.model.geometry.tcs_from_wcs_rotation` of the heading. Default: WCS
            axes.
        with_mask : bool
            Also return the sphere's pixel mask.

        Returns
        -------
        RenderedFrame
        """
        cam, rot = check_view(camera_position, cam_from_wcs)
        k = self.intrinsics(focal_length)
        w, h = self.output_size_px
        image = np.empty((h, w, 3), np.uint8)
        level = self._render_ground(image, cam, rot, k)

        nan4 = np.full(4, np.nan)
        mask = np.zeros((h, w), np.bool_) if with_mask else None
        if target_position is None:
            return RenderedFrame(image, nan4, nan4.copy(), np.full(2, np.inf), False, level, mask)

        tgt = as_vectors(target_position, "target_position")
        radius = positive_float(target_radius, "target_radius")
        body = (
            np.eye(3)
            if target_body_from_wcs is None
            else as_finite(target_body_from_wcs, "target_body_from_wcs")
        )
        c = rot @ (tgt - cam)
        bounds, front = silhouette_bounds(c, radius, k[0, 0], k[1, 1], k[0, 2], k[1, 2])
        centre = project_points(tgt, cam, rot, focal_length, self.pixel_size, (w, h))
        u0, u1, v0, v1 = (float(b) for b in bounds)
        roi = np.array([u0 + 0.5, v0 + 0.5, u1 - u0, v1 - v0])
        visible = bool(front) and u1 >= -0.5 and u0 <= w - 0.5 and v1 >= -0.5 and v0 <= h - 0.5
        if not visible:
            return RenderedFrame(image, roi, nan4.copy(), centre, False, level, mask)
        x_lo, y_lo = max(u0, -0.5), max(v0, -0.5)
        clipped = np.array(
            [x_lo + 0.5, y_lo + 0.5, min(u1, w - 0.5) - x_lo, min(v1, h - 0.5) - y_lo]
        )
        # Pixel centres inside the silhouette's box, clipped to the image.
        i0, i1 = max(math.ceil(u0), 0), min(math.floor(u1), w - 1)
        j0, j1 = max(math.ceil(v0), 0), min(math.floor(v1), h - 1)
        if i1 >= i0 and j1 >= j0:
            self._draw_sphere(image, mask, cam, rot, k, c, radius, body, (i0, i1, j0, j1))
        return RenderedFrame(image, roi, clipped, centre, True, level, mask)

    def ground_below(self, target_radius: float) -> float:
        """How far the ground lies below the target's centre in a clip [m]: R_t."""
        return float(target_radius)

    def clip_rois(
        self, views: ClipViews, target_radius: float = 1.0
    ) -> tuple[FloatArray, BoolArray]:
        """Exact ROIs (M, 4) [px] (not clipped) and visibility (M,) of a clip
        (:func:`sphere_roi_px`, vectorised)."""
        return sphere_roi_px(
            views.target_position, target_radius, views.camera_position, views.cam_from_wcs,
            views.focal_length, self.pixel_size, self.output_size_px,
        )  # fmt: skip

    def clip_frames(self, views: ClipViews, target_radius: float = 1.0) -> Iterator[U8Image]:
        """The clip's BGR frames (H, W, 3), lazily, over a flat ground R_t below the target: the
        scene is shifted vertically by the target's altitude minus R_t, which changes neither the
        camera's view of the target nor the ROI."""
        for m in range(views.target_position.shape[0]):
            lift = np.array([0.0, 0.0, views.target_position[m, 2] - target_radius])
            frame = self.render(
                views.camera_position[m] - lift, views.cam_from_wcs[m],
                float(views.focal_length[m]), views.target_position[m] - lift, target_radius,
                target_body_from_wcs=views.target_body_from_wcs[m],
            )  # fmt: skip
            yield frame.image

    # ----------------------------------------------------------------------------------------

    def _render_ground(
        self, image: U8Image, cam: FloatArray, rot: FloatArray, k: FloatArray
    ) -> int:
        """Ground by one homography warp of the texture, then the sky half-plane. Mip level used."""
        h, w = image.shape[:2]
        cz = float(cam[2])
        if cz == 0.0:  # the eye is in the ground plane: it sees the plane edge-on
            image[...] = self.sky_bgr
            return -1
        # World-z component of the ray through pixel (u, v) (camera-frame ray with unit depth):
        # g . K^-1 (u, v, 1) = a u + b v + c0, with g = R e_z, the world up in camera axes.
        fx, fy, ox, oy = k[0, 0], k[1, 1], k[0, 2], k[1, 2]
        g = rot[:, 2]
        a, b = g[0] / fx, g[1] / fy
        c0 = g[2] - a * ox - b * oy
        # A pixel shows ground when its ray meets z = 0 at depth -cz / (a u + b v + c0) in
        # (0, far]; the sky is the half-plane s (a u + b v + c0) + |cz| / far >= 0, s = sign(cz).
        s = 1.0 if cz > 0 else -1.0
        line = (s * a, s * b, s * c0 + abs(cz) / self.far_m)
        corners = np.array([[-0.5, -0.5], [w - 0.5, -0.5], [w - 0.5, h - 0.5], [-0.5, h - 0.5]])
        side = corners @ np.array(line[:2]) + line[2]
        if (side >= 0).all():
            image[...] = self.sky_bgr
            return -1

        tex = self.texture
        # Mip level from the ground footprint of a pixel on the optical axis (the target's
        # neighbourhood, where the trackers look): depth / f_px, stretched by the grazing angle.
        r3 = rot[2]
        hits = s * r3[2] < 0
        depth = min(-cz / r3[2], self.far_m) if hits else self.far_m
        grazing = max(abs(float(r3[2])), 1e-3) if hits else 1e-3
        footprint = depth / math.sqrt(fx * fy) / math.sqrt(grazing)
        level = int(np.clip(math.floor(math.log2(max(footprint / tex.texel_m, 1.0))), 0, None))
        level = min(level, len(tex.tiled) - 1)
        texel = tex.texel_m * 2**level
        array = tex.tiled[level]
        # Reduce the camera's x, y by whole tile periods so that the ground point on the optical
        # axis falls in the middle tile of the tiled array: texture coordinates stay small
        # (precision) however far the camera has travelled, and the view around that point maps
        # inside the array (OpenCV's fast path) wherever the tile boundaries lie.
        period = tex.period_m
        middle = (array.shape[0] - (tex.size_px >> level)) / 2 * texel  # [m], a whole tile count
        anchor = cam[:2] + (depth * r3[:2] if hits else 0.0)
        reduced = cam[:2] - period * np.floor((anchor - middle) / period)
        # Image from ground (X, Y, 1): K R [e1, e2, -C]; texture from ground: texel centres at
        # (i + 0.5) texel.
        ground_to_cam = np.array(
            [[1.0, 0.0, -reduced[0]], [0.0, 1.0, -reduced[1]], [0.0, 0.0, -cz]]
        )
        img_from_ground = k @ rot @ ground_to_cam
        tex_from_ground = np.array(
            [[1.0 / texel, 0.0, -0.5], [0.0, 1.0 / texel, -0.5], [0.0, 0.0, 1.0]]
        )
        tex_from_img = tex_from_ground @ np.linalg.inv(img_from_ground)
        # Warp only the bounding box of the ground's pixels: sky pixels would map far outside the
        # tile, onto OpenCV's slow wrapped-border path, only to be painted over.
        x0, x1, y0, y1 = 0, w - 1, 0, h - 1
        if (side >= 0).any():
            ground = _clip_rectangle(corners, (-line[0], -line[1], -line[2]))
            x0, y0 = (max(math.floor(v) - 1, 0) for v in ground.min(axis=0))
            x1, y1 = (
                min(math.ceil(ground[:, 0].max()) + 1, w - 1),
                min(math.ceil(ground[:, 1].max()) + 1, h - 1),
            )
            image[...] = self.sky_bgr
        shift = np.array([[1.0, 0.0, x0], [0.0, 1.0, y0], [0.0, 0.0, 1.0]])
        bgra = cv2.warpPerspective(
            array,
            tex_from_img @ shift,
            (x1 - x0 + 1, y1 - y0 + 1),
            flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
            borderMode=cv2.BORDER_WRAP,
        )
        cv2.cvtColor(bgra, cv2.COLOR_BGRA2BGR, dst=image[y0 : y1 + 1, x0 : x1 + 1])
        if (side >= 0).any():
            poly = _clip_rectangle(corners, line)
            cv2.fillConvexPoly(
                image, np.round(poly * 16).astype(np.int32), self.sky_bgr, cv2.LINE_8, 4
            )
        return level

    def _draw_sphere(
        self,
        image: U8Image,
        mask_out: BoolArray | None,
        cam: FloatArray,
        rot: FloatArray,
        k: FloatArray,
        c: FloatArray,
        radius: float,
        body: FloatArray,
        box: tuple[int, int, int, int],
    ) -> None:
        """Ray-cast the sphere in the pixel box (i0, i1, j0, j1), inclusive, into ``image``.

        Every per-pixel quantity is an affine function of the ray d = (x, y, 1), x a row and y a
        column vector, or of the depth t: each costs one or two whole-box operations (float32).
        """
        i0, i1, j0, j1 = box
        f32 = np.float32
        x = ((np.arange(i0, i1 + 1, dtype=f32) - f32(k[0, 2])) / f32(k[0, 0]))[None, :]
        y = ((np.arange(j0, j1 + 1, dtype=f32) - f32(k[1, 2])) / f32(k[1, 1]))[:, None]
        cx, cy, cz = (f32(v) for v in c)
        r = f32(radius)
        # |d|^2 times the ray's miss margin R^2 - dist(c, ray)^2, with dist^2 = |c x d|^2 / |d|^2:
        # the cross-product form avoids the cancellation of (d.c)^2 - |d|^2 (|c|^2 - R^2) at long
        # range. The ray hits where it is >= 0.
        d2 = (x * x + f32(1.0)) + y * y
        cross2 = (np.square(cy - cz * y) + np.square(cz * x - cx)) + np.square(cx * y - cy * x)
        margin = d2 * (r * r)
        margin -= cross2
        hit = margin >= 0
        # Depth of the nearest intersection t = (d.c - sqrt(margin)) / |d|^2; the hit point is
        # t d and the outward normal (t d - c) / R, so for any fixed vector a (camera axes),
        # a . n R = t (a . d) - a . c: one or two whole-box operations each.
        np.maximum(margin, 0, out=margin)
        np.sqrt(margin, out=margin)
        t = (cx * x + cz) + cy * y
        t -= margin
        t /= d2
        centre = np.array([cx, cy, cz], f32)

        def along(a: NDArray[np.float32], offset: float = 0.0) -> NDArray[np.float32]:
            """R (a . n) + offset over the box."""
            out = t * ((a[0] * x + a[2]) + a[1] * y)
            out -= a @ centre - f32(offset)
            return out

        # Lambert shading, quantised to 0..255 (the look-up adds the ambient share): the sun vector
        # is pre-scaled by 255 / R. Off the sphere n is not a unit vector: clipping keeps the index
        # in range.
        shade = along((rot @ self._sun * (255.0 / radius)).astype(f32))
        np.clip(shade, 0, 255, out=shade)
        # Body-fixed checker: 16 longitude sectors of 22.5 deg x 6 latitude bands of equal height
        # (equal area). The sector parity is the XOR of one indicator per family of sector
        # boundaries (each flips once at each of its boundaries); the band parity is the parity of
        # the band index floor(3 z / R + 3), in 0..5.
        mb = (body @ rot.T).astype(f32)  # body axes in camera axes
        bx, by = along(mb[0]), along(mb[1])
        band = along(mb[2] * f32(3.0 / radius), 3.0)
        ax, ay = np.abs(bx), np.abs(by)
        tan = f32(math.tan(math.pi / 8))
        cell = (bx > 0) ^ (by > 0) ^ (ax > ay) ^ (ax > tan * ay) ^ (ay > tan * ax)
        cell ^= (band.astype(np.int32) & 1).astype(bool)
        index = shade.astype(np.int32)
        index += cell * np.int32(256)  # (boolean-mask indexing would cost ~10x more)
        cam_z = float(cam[2])
        if cam_z != 0 and abs(float((rot.T @ c)[2]) + cam_z) < radius:
            # The sphere dips through the ground plane: hide what lies beyond it.
            g = rot[:, 2].astype(f32)
            world_z = f32(cam_z) + t * ((g[0] * x + g[2]) + g[1] * y)
            hit &= world_z * f32(np.sign(cam_z)) >= 0
        packed = np.take(self._target_lut, index)
        colours = cv2.cvtColor(packed.view(np.uint8).reshape(*packed.shape, 4), cv2.COLOR_BGRA2BGR)
        cv2.copyTo(colours, hit.view(np.uint8), image[j0 : j1 + 1, i0 : i1 + 1])
        if mask_out is not None:
            mask_out[j0 : j1 + 1, i0 : i1 + 1] = hit


def _clip_rectangle(corners: FloatArray, line: tuple[float, float, float]) -> FloatArray:
    """The part of a convex polygon where line[0] u + line[1] v + line[2] >= 0 (one clip step)."""
    out: list[FloatArray] = []
    values = corners @ np.array(line[:2]) + line[2]
    n = len(corners)
    for i in range(n):
        p, q = corners[i], corners[(i + 1) % n]
        vp, vq = values[i], values[(i + 1) % n]
        if vp >= 0:
            out.append(p)
        if (vp >= 0) != (vq >= 0):
            out.append(p + (q - p) * (vp / (vp - vq)))
    return np.array(out)

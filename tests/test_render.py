"""The renderer against the geometry module, the exact silhouette and the ground plane."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.geometry import cam_from_wcs, project_points, tcs_from_wcs_rotation
from uavcine.model.shots import focal_length_for_coverage
from uavcine.vision import (
    Renderer,
    make_ground_texture,
    render_intrinsics,
    render_pixel_size,
    sphere_roi_px,
)
from uavcine.vision.render import SKY_BGR

W, H = 640, 360


@pytest.fixture(scope="module")
def renderer() -> Renderer:
    # A small tile keeps the texture cheap to build; the renderer does not depend on its size.
    return Renderer(texture=make_ground_texture(7, size_px=512))


def pose(camera, target, coverage=0.3, radius=1.0):
    """Camera position, look-at rotation and the focal length giving a coverage."""
    cam = np.asarray(camera, dtype=float)
    tgt = np.asarray(target, dtype=float)
    rot = cam_from_wcs(cam, tgt, 0.4)
    distance = float(np.linalg.norm(tgt - cam))
    f = float(focal_length_for_coverage(coverage, distance, radius, exact=True))
    return cam, rot, f


def mask_box(mask):
    """(x0, y0, x1, y1) of the mask's pixels, as continuous OpenCV box edges."""
    x, y, w, h = cv2.boundingRect(mask.astype(np.uint8))
    return np.array([x, y, x + w, y + h], dtype=float)


def box_edges(roi):
    x, y, w, h = roi
    return np.array([x, y, x + w, y + h])


def test_render_intrinsics_are_a_downscaled_sensor() -> None:
    k = render_intrinsics(0.04, ZENMUSE_Z30.pixel_size, (1920, 1080), (W, H))
    assert k[0, 0] == pytest.approx(0.04 / 2.9e-6 * W / 1920)
    assert k[1, 1] == pytest.approx(0.04 / 2.9e-6 * W / 1920)
    assert (k[0, 2], k[1, 2]) == ((W - 1) / 2, (H - 1) / 2)
    assert render_pixel_size(2.9e-6, (1920, 1080), (W, H)) == pytest.approx((8.7e-6, 8.7e-6))


def test_image_shape_and_type(renderer: Renderer) -> None:
    cam, rot, f = pose([-30, -20, 20], [0, 0, 1])
    frame = renderer.render(cam, rot, f, [0, 0, 1], 1.0)
    assert frame.image.shape == (H, W, 3)
    assert frame.image.dtype == np.uint8
    other = Renderer(texture=renderer.texture, output_size_px=(320, 240))
    assert other.render(cam, rot, f, [0, 0, 1], 1.0).image.shape == (240, 320, 3)


@pytest.mark.parametrize(
    ("camera", "target"),
    [([-30, -20, 20], [0, 0, 1]), ([5, -40, 12], [2, 3, 1.5]), ([0.5, 0.2, 40], [0, 0, 1])],
)
def test_centre_matches_project_points(renderer: Renderer, camera, target) -> None:
    cam, rot, f = pose(camera, target, coverage=0.2)
    # Look a little to the side so the target is off the principal point.
    yaw = np.array([[math.cos(0.05), -math.sin(0.05), 0], [math.sin(0.05), math.cos(0.05), 0]])
    rot = rot @ np.vstack([yaw, [0, 0, 1]])
    frame = renderer.render(cam, rot, f, target, 1.0, with_mask=True)
    expected = project_points(target, cam, rot, f, renderer.pixel_size, (W, H))
    np.testing.assert_allclose(frame.centre_px, expected, atol=1e-9)
    # Independently, through K of the render.
    k = renderer.intrinsics(f)
    p = k @ rot @ (np.asarray(target, float) - cam)
    np.testing.assert_allclose(frame.centre_px, p[:2] / p[2], atol=1e-9)
    # The silhouette's pixels are centred on it (a 1 m sphere at > 20 m: perspective shifts the
    # ellipse's centre by far less than a pixel).
    assert frame.mask is not None
    vs, us = np.nonzero(frame.mask)
    assert abs(us.mean() - frame.centre_px[0]) < 0.5
    assert abs(vs.mean() - frame.centre_px[1]) < 0.5
    u, v = np.round(frame.centre_px).astype(int)
    assert frame.mask[v, u]


@pytest.mark.parametrize(
    ("camera", "target", "coverage", "shift_px"),
    [
        ([-30, -20, 20], [0, 0, 1], 0.3, (0, 0)),  # centred
        ([-30, -20, 20], [0, 0, 1], 0.85, (0, 0)),  # close-up
        ([-4, -2, 3], [0, 0, 1], 0.3, (230, -100)),  # close range, off axis: a clear ellipse
        ([-30, -20, 20], [0, 0, 1], 0.5, (300, 0)),  # partly out of the frame (right)
        ([-30, -20, 20], [0, 0, 1], 0.5, (-100, -150)),  # partly out of the frame (top)
        ([10, 60, 30], [0, 0, 1], 0.05, (-250, 120)),  # small and near a corner
    ],
)
def test_roi_matches_the_silhouette_mask(renderer, camera, target, coverage, shift_px) -> None:
    cam, rot, f = pose(camera, target, coverage)
    # Turn the camera so that the target's centre moves by shift_px in the image.
    fx = renderer.intrinsics(f)[0, 0]
    pan, tilt = math.atan2(-shift_px[0], fx), math.atan2(-shift_px[1], fx)
    c, s = math.cos(pan), math.sin(pan)
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]) @ rot
    c, s = math.cos(tilt), math.sin(tilt)
    rot = np.array([[1, 0, 0], [0, c, s], [0, -s, c]]) @ rot
    frame = renderer.render(cam, rot, f, target, 1.0, with_mask=True)
    assert frame.visible
    assert frame.mask is not None and frame.mask.any()
    np.testing.assert_allclose(box_edges(frame.roi_clipped), mask_box(frame.mask), atol=1.0)
    # The clipped ROI lies in the image; the unclipped one agrees with it inside the image.
    x0, y0, x1, y1 = box_edges(frame.roi_clipped)
    assert x0 >= 0 and y0 >= 0 and x1 <= W and y1 <= H
    roi_vec, visible = sphere_roi_px(
        target, 1.0, cam, rot, f, renderer.pixel_size, renderer.output_size_px
    )
    np.testing.assert_allclose(roi_vec, frame.roi, atol=1e-9)
    assert bool(visible)


def test_roi_pixels_are_the_target(renderer: Renderer) -> None:
    """Inside the mask: target colours (orange or blue), outside it: none of them."""
    cam, rot, f = pose([-30, -20, 20], [0, 0, 1], 0.5)
    frame = renderer.render(cam, rot, f, [0, 0, 1], 1.0, with_mask=True)
    assert frame.mask is not None
    hsv = cv2.cvtColor(frame.image, cv2.COLOR_BGR2HSV)
    orange_or_blue = ((hsv[..., 0] < 20) | ((hsv[..., 0] > 100) & (hsv[..., 0] < 130))) & (
        hsv[..., 1] > 150
    )
    assert orange_or_blue[frame.mask].mean() > 0.95
    assert orange_or_blue[~frame.mask].mean() < 0.01


@pytest.mark.parametrize("distance", [3.0, 8.0, 30.0, 120.0])
def test_apparent_radius_is_the_exact_silhouette(renderer: Renderer, distance: float) -> None:
    """On the optical axis the silhouette is a circle of radius f R / sqrt(z^2 - R^2) / s."""
    radius = 1.0
    target = np.array([0.0, 0.0, 1.0])
    cam = target + np.array([-distance * math.cos(0.5), 0.0, distance * math.sin(0.5)])
    rot = cam_from_wcs(cam, target, 0.0)
    f = float(focal_length_for_coverage(0.6, distance, radius, exact=True))
    frame = renderer.render(cam, rot, f, target, radius, with_mask=True)
    s = renderer.pixel_size[0]
    r_px = f * radius / math.sqrt(distance**2 - radius**2) / s
    assert frame.roi[2] / 2 == pytest.approx(r_px, rel=1e-9)
    assert frame.roi[3] / 2 == pytest.approx(r_px, rel=1e-9)
    assert r_px == pytest.approx(0.6 * H / 2, rel=1e-9)  # the coverage it was asked for
    assert frame.mask is not None
    np.testing.assert_allclose(box_edges(frame.roi), mask_box(frame.mask), atol=1.0)
    assert frame.mask.sum() == pytest.approx(math.pi * r_px**2, rel=0.02)
    if distance == 3.0:
        # Eq (14)'s f R / z would be 6 % too small here: the test tells them apart.
        assert abs(f * radius / distance / s - r_px) > 3


def test_not_visible(renderer: Renderer) -> None:
    cam, rot, f = pose([-30, -20, 20], [0, 0, 1])
    behind = cam - 20 * rot[2]
    frame = renderer.render(cam, rot, f, behind, 1.0, with_mask=True)
    assert not frame.visible
    assert np.isnan(frame.roi).all() and np.isnan(frame.roi_clipped).all()
    assert np.isinf(frame.centre_px).all()
    assert frame.mask is not None and not frame.mask.any()
    # In front but far to the side: an ROI exists, off the image.
    aside = cam + 30 * rot[2] + 30 * rot[0]
    frame = renderer.render(cam, rot, f, aside, 1.0)
    assert not frame.visible
    assert np.isfinite(frame.roi).all() and frame.roi[0] > W
    assert np.isnan(frame.roi_clipped).all()
    # Straddling the camera's image plane (c_z <= R): unbounded silhouette, flagged.
    frame = renderer.render(cam, rot, f, cam + 0.5 * rot[2] + 0.5 * rot[0], 1.0)
    assert not frame.visible
    # The image without the target is the ground alone.
    empty = renderer.render(cam, rot, f, None)
    hidden = renderer.render(cam, rot, f, behind, 1.0)
    np.testing.assert_array_equal(empty.image, hidden.image)


def test_sphere_roi_px_vectorised() -> None:
    n = 5
    targets = np.column_stack([np.linspace(0, 40, n), np.zeros(n), np.ones(n)])
    cams = targets + np.array([-30.0, -10.0, 15.0])
    rots = cam_from_wcs(cams, targets, np.zeros(n))
    f = np.full(n, 0.03)
    rois, visible = sphere_roi_px(targets, 1.0, cams, rots, f, 8.7e-6, (W, H))
    assert rois.shape == (n, 4) and visible.shape == (n,)
    assert visible.all()
    np.testing.assert_allclose(rois, np.broadcast_to(rois[0], rois.shape))  # same relative pose
    single, _ = sphere_roi_px(targets[2], 1.0, cams[2], rots[2], 0.03, 8.7e-6, (W, H))
    np.testing.assert_allclose(single, rois[2])


def ground_points(cam, rot, k, uv):
    """WCS points where the rays through pixels uv (N, 2) meet z = 0 (independent ray casting)."""
    rays_cam = np.linalg.solve(k, np.column_stack([uv, np.ones(len(uv))]).T).T
    rays = rays_cam @ rot  # R^T d, row-wise
    t = -cam[2] / rays[:, 2]
    assert (t > 0).all()
    return cam + t[:, None] * rays


def sample_texture(renderer: Renderer, level: int, points):
    """Bilinear texture colours (BGR) at ground points, with wrapping."""
    tex = renderer.texture.levels[level]
    texel = renderer.texture.texel_m * 2**level
    n = tex.shape[0]
    tu = np.mod(points[:, 0] / texel - 0.5, n).astype(np.float32)
    tv = np.mod(points[:, 1] / texel - 0.5, n).astype(np.float32)
    out = cv2.remap(tex, tu[None, :], tv[None, :], cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    return out[0, :, :3].astype(int)


@pytest.mark.parametrize("offset_km", [0.0, 5.0, 123.4])
def test_ground_pixels_show_the_texture_at_their_ground_point(renderer, offset_km) -> None:
    """Each ground pixel has the colour of the texture where its ray meets z = 0, even km away."""
    shift = np.array([offset_km * 1000.0, -0.6 * offset_km * 1000.0, 0.0])
    cam, rot, f = pose(np.array([-40.0, -25.0, 25.0]) + shift, np.array([0, 0, 1.0]) + shift, 0.1)
    frame = renderer.render(cam, rot, f, None)
    rng = np.random.default_rng(0)
    uv = np.column_stack([rng.integers(0, W, 400), rng.integers(0, H, 400)]).astype(float)
    points = ground_points(cam, rot, renderer.intrinsics(f), uv)
    expected = sample_texture(renderer, frame.texture_level, points)
    got = frame.image[uv[:, 1].astype(int), uv[:, 0].astype(int)].astype(int)
    # Fixed-point interpolation (1/32 texel) in both: a few levels at most.
    assert np.abs(got - expected).max() <= 4
    # Sensitivity: half a metre off, the colours differ clearly.
    shifted = sample_texture(renderer, frame.texture_level, points + np.array([0.5, 0.0, 0.0]))
    assert np.abs(got - shifted).mean() > 3


def test_sphere_below_the_ground_is_hidden(renderer: Renderer) -> None:
    cam, rot, f = pose([-20, -10, 6], [0, 0, 0.2], 0.5)
    frame = renderer.render(cam, rot, f, [0, 0, 0.2], 1.0, with_mask=True)
    above = renderer.render(cam, rot, f, [0, 0, 1.2], 1.0, with_mask=True)
    assert frame.mask is not None and above.mask is not None
    assert 0.5 * above.mask.sum() < frame.mask.sum() < 0.95 * above.mask.sum()
    # The ROI is the whole sphere's (the tracker's target): the mask fills it but at the bottom.
    roi, mask = box_edges(frame.roi), mask_box(frame.mask)
    np.testing.assert_allclose(roi[:3], mask[:3], atol=1.0)
    assert mask[3] < roi[3] - 5


def test_ground_moves_with_the_camera_by_the_ground_homography(renderer: Renderer) -> None:
    """Translate the camera: the new image is the old one warped by H2 H1^-1 of the plane z = 0."""
    cam1, rot, f = pose([-40, -25, 25], [0, 0, 1], 0.1)
    cam2 = cam1 + np.array([1.7, -0.9, 0.0])
    img1 = renderer.render(cam1, rot, f, None).image
    img2 = renderer.render(cam2, rot, f, None).image
    k = renderer.intrinsics(f)

    def homography(cam):
        return k @ rot @ np.array([[1, 0, -cam[0]], [0, 1, -cam[1]], [0, 0, -cam[2]]])

    h12 = homography(cam2) @ np.linalg.inv(homography(cam1))
    predicted = cv2.warpPerspective(img1, h12, (W, H), flags=cv2.INTER_LINEAR)
    inside = cv2.warpPerspective(np.full((H, W), 255, np.uint8), h12, (W, H)) == 255
    inside = cv2.erode(inside.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert inside.mean() > 0.5
    err = np.abs(predicted.astype(int) - img2.astype(int))[inside].mean()
    assert err < 2.0
    # Sensitivity: the untranslated image is much farther from the new one.
    assert np.abs(img1.astype(int) - img2.astype(int))[inside].mean() > 5 * err


def test_sky_where_rays_miss_the_ground(renderer: Renderer) -> None:
    cam = np.array([0.0, 0.0, 10.0])
    rot = cam_from_wcs(cam, cam + np.array([100.0, 0.0, -2.0]), 0.0)  # nearly level
    frame = renderer.render(cam, rot, 0.01, None)
    k = renderer.intrinsics(0.01)
    uu, vv = np.meshgrid(np.arange(W), np.arange(H))
    rays = np.stack([uu, vv, np.ones_like(uu)], -1).reshape(-1, 3) @ np.linalg.inv(k).T @ rot
    # Depth along the optical axis of the ground point (rays have unit camera depth).
    depth = np.where(rays[:, 2] < 0, -cam[2] / np.minimum(rays[:, 2], -1e-12), np.inf)
    sky = (depth > renderer.far_m * 1.02).reshape(H, W)
    ground = (depth < renderer.far_m * 0.98).reshape(H, W)
    assert sky.any() and ground.any()
    assert (frame.image[sky] == SKY_BGR).all()
    assert (frame.image[ground] != SKY_BGR).any(axis=-1).mean() > 0.99
    # Looking up: all sky.
    up = cam_from_wcs(cam, cam + np.array([10.0, 0.0, 30.0]), 0.0)
    assert (renderer.render(cam, up, 0.01, None).image == SKY_BGR).all()


def test_determinism_by_seed() -> None:
    a = make_ground_texture.__wrapped__(3, size_px=256)
    b = make_ground_texture.__wrapped__(3, size_px=256)
    c = make_ground_texture.__wrapped__(4, size_px=256)
    for la, lb in zip(a.levels, b.levels, strict=True):
        np.testing.assert_array_equal(la, lb)
    assert not np.array_equal(a.levels[0], c.levels[0])
    cam, rot, f = pose([-30, -20, 20], [0, 0, 1])
    img_a = Renderer(texture=a).render(cam, rot, f, [0, 0, 1], 1.0).image
    img_b = Renderer(texture=b).render(cam, rot, f, [0, 0, 1], 1.0).image
    np.testing.assert_array_equal(img_a, img_b)
    assert make_ground_texture(3, size_px=256) is make_ground_texture(3, size_px=256)


def test_texture_is_seamless() -> None:
    tex = make_ground_texture(5, size_px=512).levels[0].astype(int)
    across = np.abs(tex[0] - tex[-1]).mean()
    within = np.abs(tex[1] - tex[0]).mean()
    assert across < 1.5 * within
    assert np.abs(tex[:, 0] - tex[:, -1]).mean() < 1.5 * np.abs(tex[:, 1] - tex[:, 0]).mean()


def test_body_rotation_turns_the_pattern_not_the_silhouette(renderer: Renderer) -> None:
    cam, rot, f = pose([-30, -20, 20], [0, 0, 1], 0.5)
    a = renderer.render(cam, rot, f, [0, 0, 1], 1.0, with_mask=True)
    b = renderer.render(
        cam, rot, f, [0, 0, 1], 1.0, target_body_from_wcs=tcs_from_wcs_rotation(0.2), with_mask=True
    )
    assert a.mask is not None and b.mask is not None
    np.testing.assert_array_equal(a.mask, b.mask)
    changed = (a.image != b.image).any(axis=-1)
    assert changed[a.mask].mean() > 0.1
    assert not changed[~a.mask].any()


def test_bad_arguments(renderer: Renderer) -> None:
    cam, rot, f = pose([-30, -20, 20], [0, 0, 1])
    with pytest.raises(ValueError, match="focal_length"):
        renderer.render(cam, rot, -1.0, [0, 0, 1], 1.0)
    with pytest.raises(ValueError, match="target_radius"):
        renderer.render(cam, rot, f, [0, 0, 1], 0.0)
    with pytest.raises(ValueError, match="cam_from_wcs"):
        renderer.render(cam, rot[:2], f, [0, 0, 1], 1.0)
    with pytest.raises(ValueError, match="output_size_px"):
        Renderer(texture=renderer.texture, output_size_px=(640, 0))
    with pytest.raises(ValueError, match="size_px"):
        make_ground_texture(0, size_px=300)

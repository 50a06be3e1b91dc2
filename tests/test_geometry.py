"""Frames (WCS/TCS), the zero-roll look-at gimbal and the pinhole projection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from reference import SETTINGS, camera_coordinates, directions, look_at_rows_np, positions
from uavcine.model import geometry as g

angles = st.floats(-4 * math.pi, 4 * math.pi)
world_points = st.lists(st.floats(-1e4, 1e4), min_size=3, max_size=3).map(np.array)
PX = (2.9e-6, 3.7e-6)
SIZE = (1920, 1080)
CENTRE = ((SIZE[0] - 1) / 2, (SIZE[1] - 1) / 2)


# --- look-at rotation --------------------------------------------------------------------------


@SETTINGS
@given(look=positions(lo=1e-3, hi=1e4))
def test_look_at_rotation_is_a_proper_rotation(look):
    r = g.look_at_rotation(look)
    assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-12)


@SETTINGS
@given(look=positions(lo=1e-3, hi=1e4))
def test_look_at_rotation_axes(look):
    r1, r2, r3 = g.look_at_rotation(look)
    assert r1[2] == 0.0  # image x horizontal: zero roll
    assert_allclose(r3, look / np.linalg.norm(look), atol=1e-15)  # optical axis along the look
    assert_allclose(r2, np.cross(r3, r1), atol=1e-15)
    d = math.hypot(look[0], look[1])
    if d > 0:  # r1 = [-x2, x1, 0] / d for a camera at x = -look (the convention Eq 1 assumes)
        assert_allclose(r1, [look[1] / d, -look[0] / d, 0.0], atol=1e-15)
        # image y ("down" in the image) tilts towards the ground: r2_z = -d / |look|
        assert r2[2] == pytest.approx(-d / np.linalg.norm(look), abs=1e-15)


@SETTINGS
@given(x=positions())
def test_look_at_rotation_equals_the_reference_convention(x):
    assert_allclose(g.look_at_rotation(-x), look_at_rows_np(x[None])[0], atol=1e-14)


def test_straight_above_is_eq13():
    # Eq (13): R = diag(-1, 1, -1) for a camera above the target, the limit from the +j side.
    assert_array_equal(g.look_at_rotation([0.0, 0.0, -25.0]), np.diag([-1.0, 1.0, -1.0]))
    from_j = g.look_at_rotation([0.0, -1e-9, -25.0])  # camera at [0, +1e-9, 25]
    assert_allclose(from_j, np.diag([-1.0, 1.0, -1.0]), atol=1e-9)
    from_i = g.look_at_rotation([-1e-9, 0.0, -25.0])  # camera at [+1e-9, 0, 25]: a different limit
    assert_allclose(from_i[0], [0.0, 1.0, 0.0], atol=1e-9)
    # straight below: r1 = -i still, r3 = +k, so r2 = -j
    assert_array_equal(g.look_at_rotation([0.0, 0.0, 4.0]), np.diag([-1.0, -1.0, 1.0]))


def test_look_at_rotation_is_vectorised():
    rng = np.random.default_rng(3)
    look = rng.normal(size=(4, 2, 3))
    look[0, 0] = [0, 0, -1.0]
    r = g.look_at_rotation(look)
    assert r.shape == (4, 2, 3, 3)
    for idx in np.ndindex(4, 2):
        assert_array_equal(r[idx], g.look_at_rotation(look[idx]))


# --- TCS <-> WCS -------------------------------------------------------------------------------


@SETTINGS
@given(p=world_points, target=world_points, psi=angles)
def test_tcs_wcs_point_round_trip(p, target, psi):
    x = g.tcs_from_wcs_points(p, target, psi)
    assert_allclose(g.wcs_from_tcs_points(x, target, psi), p, atol=1e-9)
    assert np.linalg.norm(x) == pytest.approx(np.linalg.norm(p - target), rel=1e-12, abs=1e-9)
    assert x[2] == pytest.approx(p[2] - target[2], abs=1e-9)  # altitude is shared


@SETTINGS
@given(v=world_points, psi=angles)
def test_tcs_wcs_vector_round_trip(v, psi):
    assert_allclose(g.wcs_from_tcs_vectors(g.tcs_from_wcs_vectors(v, psi), psi), v, atol=1e-9)
    r = g.tcs_from_wcs_rotation(psi)
    assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_tcs_axes_follow_the_heading():
    # A target heading north (psi = pi/2): its velocity is +i in TCS, east is its right (-j).
    psi = math.pi / 2
    assert_allclose(g.tcs_from_wcs_vectors([0.0, 5.0, 0.0], psi), [5.0, 0, 0], atol=1e-15)
    assert_allclose(g.tcs_from_wcs_vectors([1.0, 0.0, 0.0], psi), [0, -1.0, 0], atol=1e-15)
    assert_allclose(
        g.tcs_from_wcs_points([10.0, 20, 30], [10.0, 0, 1], psi), [20.0, 0, 29], atol=1e-14
    )


def test_tcs_conversions_broadcast_over_time():
    rng = np.random.default_rng(11)
    v = rng.normal(size=(6, 3))
    psi = rng.uniform(-3, 3, 6)
    out = g.tcs_from_wcs_vectors(v, psi)
    assert out.shape == (6, 3)
    for i in range(6):
        assert_allclose(out[i], g.tcs_from_wcs_rotation(psi[i]) @ v[i], atol=1e-15)


def test_headings_forward_and_back_fill():
    v = np.array(
        [[0.0, 0.0, 0], [1.0, 0, 0], [0.01, 0, 0], [0, 2.0, 1], [0, 0.05, 0], [-3.0, 0, 0]]
    )
    psi = g.headings_from_velocities(v, min_speed=0.1)
    # sample 0 back-fills from sample 1, samples 2 and 4 keep the last defined heading
    assert_allclose(psi, [0.0, 0.0, 0.0, math.pi / 2, math.pi / 2, math.pi])
    batch = g.headings_from_velocities(np.stack([v, v[::-1]]), min_speed=0.1)
    assert batch.shape == (2, 6)
    assert_allclose(batch[1], [math.pi, math.pi, math.pi / 2, math.pi / 2, 0.0, 0.0])


def test_headings_undefined_series_is_an_error():
    slow = np.full((2, 5, 3), 0.01)
    slow[0, 2] = [1.0, 0, 0]  # the first series is fine, the second never moves
    with pytest.raises(ValueError, match="'velocities': a series never reaches"):
        g.headings_from_velocities(slow)


# --- projection -------------------------------------------------------------------------------


@SETTINGS
@given(camera=world_points, look=directions(), distance=st.floats(0.5, 1e3), f=st.floats(1e-3, 1))
def test_looked_at_point_projects_to_the_principal_point(camera, look, distance, f):
    target = camera + distance * look
    rot = g.look_at_rotation(target - camera)
    uv = g.project_points(target, camera, rot, f, PX, SIZE)
    assert_allclose(uv, CENTRE, atol=1e-6)
    assert g.image_offsets_px(target, camera, rot, f, PX) == pytest.approx(0.0, abs=1e-6)


@SETTINGS
@given(x=positions(), p=world_points.map(lambda v: v / 1e3), f=st.floats(1e-3, 0.2))
def test_projection_matches_the_reference_pinhole(x, p, f):
    # Camera at x in TCS looking at the origin; any point p: u = o_x + f/s_x r1.(p-x)/r3.(p-x).
    rot = g.look_at_rotation(-x)
    a, b, depth = camera_coordinates(x, p)
    uv = g.project_points(p, x, rot, f, PX, SIZE)
    off = g.image_offsets_px(p, x, rot, f, PX)
    if depth <= 0:
        assert_array_equal(uv, [np.inf, np.inf])
        assert off == np.inf
        return
    expected = [CENTRE[0] + f / PX[0] * a / depth, CENTRE[1] + f / PX[1] * b / depth]
    assert_allclose(uv, expected, rtol=1e-9, atol=1e-6)
    # the offset from the image centre is the distance of (u, v) from the principal point
    assert off == pytest.approx(math.hypot(uv[0] - CENTRE[0], uv[1] - CENTRE[1]), rel=1e-9)


def test_points_behind_the_camera_are_inf_not_nan():
    camera = np.array([0.0, 0.0, 10.0])
    rot = g.look_at_rotation([0.0, 0.0, -1.0])  # looking down
    pts = np.array([[0.0, 0, 20], [1.0, 2, 10], [3.0, 0, 0]])  # behind, on the image plane, ahead
    uv = g.project_points(pts, camera, rot, 0.01, 1e-6, SIZE)
    off = g.image_offsets_px(pts, camera, rot, 0.01, 1e-6)
    assert not np.isnan(uv).any() and not np.isnan(off).any()
    assert_array_equal(uv[:2], np.inf)
    assert_array_equal(off[:2], np.inf)
    # straight-down camera: image x = -i, image y = +j (Eq 13), square pixels
    assert_allclose(uv[2], [CENTRE[0] - 0.01 / 1e-6 * 3 / 10, CENTRE[1]])
    assert off[2] == pytest.approx(0.01 / 1e-6 * 3 / 10)


def test_cam_from_wcs_keeps_the_tcs_straight_above_convention():
    psi = 0.7
    target = np.array([5.0, -3.0, 1.0])
    rot = g.cam_from_wcs(target + np.array([0.0, 0.0, 40.0]), target, psi)
    assert_allclose(rot, np.diag([-1.0, 1.0, -1.0]) @ g.tcs_from_wcs_rotation(psi), atol=1e-15)
    # off the vertical: the WCS rotation is the TCS look-at rotation times tcs_from_wcs
    cam = target + np.array([10.0, 4.0, 8.0])
    x = g.tcs_from_wcs_points(cam, target, psi)
    assert_allclose(
        g.cam_from_wcs(cam, target, psi),
        g.look_at_rotation(-x) @ g.tcs_from_wcs_rotation(psi),
        atol=1e-15,
    )
    assert_allclose(
        g.cam_from_wcs(cam, target, psi)[2], -(cam - target) / np.linalg.norm(cam - target)
    )


def test_projection_is_vectorised():
    rng = np.random.default_rng(5)
    cams = rng.uniform(-50, 50, (7, 3))
    targets = rng.uniform(-5, 5, (7, 3))
    rot = g.look_at_rotation(targets - cams)
    pts = targets + rng.normal(size=(7, 3))
    f = rng.uniform(0.005, 0.05, 7)
    uv = g.project_points(pts, cams, rot, f, PX, SIZE)
    off = g.image_offsets_px(pts, cams, rot, f, PX)
    assert uv.shape == (7, 2) and off.shape == (7,)
    for i in range(7):
        assert_allclose(uv[i], g.project_points(pts[i], cams[i], rot[i], f[i], PX, SIZE))


# --- bad inputs --------------------------------------------------------------------------------

ROT = np.eye(3)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: g.look_at_rotation([0.0, 0, 0]), "'look' must be non-zero"),
        (lambda: g.look_at_rotation([np.nan, 0, 1]), "'look' must be finite"),
        (lambda: g.look_at_rotation([1.0, 0]), "'look' must have shape"),
        (lambda: g.tcs_from_wcs_rotation(np.inf), "'heading' must be finite"),
        (lambda: g.tcs_from_wcs_vectors([1.0, 2], 0.0), "'vectors' must have shape"),
        (lambda: g.tcs_from_wcs_vectors(np.ones((4, 3)), np.ones(5)), "'heading'"),
        (lambda: g.wcs_from_tcs_vectors([1.0, np.nan, 0], 0.0), "'vectors' must be finite"),
        (lambda: g.tcs_from_wcs_points([1.0, 2, 3], [0.0, np.inf, 0], 0.0), "'target'"),
        (lambda: g.wcs_from_tcs_points([1.0, 2], [0.0, 0, 0], 0.0), "'vectors'|'points'"),
        (lambda: g.headings_from_velocities([1.0, 0, 0]), r"'velocities' must have shape"),
        (lambda: g.headings_from_velocities([[np.nan, 0, 0]]), "'velocities' must be finite"),
        (lambda: g.headings_from_velocities([[1.0, 0, 0]], min_speed=np.nan), "'min_speed'"),
        (lambda: g.headings_from_velocities([[1.0, 0, 0]], min_speed=-1.0), "'min_speed'"),
        (lambda: g.project_points([0, 0, 1.0], [0, 0, 0], ROT, 0.0, 1e-6, SIZE), "'focal_length'"),
        (lambda: g.project_points([0, 0, 1.0], [0, 0, 0], ROT, 0.01, -1e-6, SIZE), "'pixel_size'"),
        (lambda: g.project_points([0, 0, 1.0], [0, 0], ROT, 0.01, 1e-6, SIZE), "'camera_position'"),
        (lambda: g.project_points([0, 0, np.nan], [0, 0, 0], ROT, 0.01, 1e-6, SIZE), "'points'"),
        (lambda: g.project_points([0, 0, 1.0], [0, 0, 0], ROT[:2], 0.01, 1e-6, SIZE), "'cam_from"),
        (lambda: g.project_points([0, 0, 1.0], [0, 0, 0], ROT, 0.01, 1e-6, (-5, 10)), "'image_si"),
        (lambda: g.project_points([0, 0, 1.0], [0, 0, 0], ROT, 0.01, 1e-6, (5,)), "'image_size"),
        (lambda: g.image_offsets_px([0, 0, 1.0], [0, 0, 0], ROT[:2], 0.01, 1e-6), "'cam_from"),
        (lambda: g.image_offsets_px([0, 0, 1.0], [0, 0, 0], ROT, np.inf, 1e-6), "'focal_length'"),
    ],
)
def test_bad_input_names_the_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()

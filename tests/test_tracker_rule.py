"""The tracker-aware rule: its closed form against an exact projection, and the closed loop's use
of it (the tracker's box at frame t, the displacement ground truth, the reach at the border)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from reference import SETTINGS, deviations, look_at_rows_np
from uavcine.loop.config import SimulationConfig
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import simulate
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.displacement import (
    image_motion_per_m,
    pixel_search_limit,
    rescaled_search_limit,
    tracker_f_max,
    triangle_limit,
)
from uavcine.model.feasibility import AdaptiveRMax, radius_model, rule_f_max, tracker_limit
from uavcine.model.geometry import project_points
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.model.tracker_models import TrackerModel, load_tracker_models
from uavcine.sources.synthetic import synthetic_cyclist

PIXEL = 2.9e-6


def _tcs_image_px(x: np.ndarray, point: np.ndarray, f: float, sx: float, sy: float) -> np.ndarray:
    """A pinhole camera built here from the geometry (tests/reference.py's zero-roll look-at rows
    for a camera at x in TCS looking at the origin): the image of ``point`` [px from the
    principal point] at focal length f; +inf at or behind the camera."""
    rows = look_at_rows_np(x[None])[0]
    pc = rows @ (point - x)
    if pc[2] <= 0:
        return np.full(2, np.inf)
    return np.array([f * pc[0] / pc[2] / sx, f * pc[1] / pc[2] / sy])


@SETTINGS
@given(
    st.sampled_from(list(MotionType)),
    st.floats(0.05, 0.95),
    deviations(hi=5.0),
    st.floats(0.0, 2.0 * np.pi),
    st.floats(0.0, 0.99),
    st.floats(20.0, 500.0),
    st.sampled_from([(2.9e-6, 2.9e-6), (2.9e-6, 3.4e-6)]),
)
def test_exact_limit_spends_the_reach_against_an_independent_projection(
    motion_type: MotionType,
    phase: float,
    q: np.ndarray,
    angle: float,
    box_share: float,
    radius: float,
    pixel: tuple[float, float],
) -> None:
    """At f = f_max the target's image at t + 1, projected by a pinhole camera built here, is
    exactly R from the tracker's box o_t (|D| = R), shorter focal lengths keep it within R and
    longer ones lose it; o_t random with |o_t| < R, every motion type's planned position."""
    x = protocol_motion(motion_type, 10.0).position(np.array([10.0 * phase]))[0]
    box = box_share * radius * np.array([np.cos(angle), np.sin(angle)])
    f = float(rule_f_max("tracker", x, q, radius, fps=30.0, pixel_size=pixel, box_px=box))
    sx, sy = pixel
    target = q / 30.0  # where the target really is at t + 1 (TCS)

    def jump(focal: float) -> float:
        return float(np.linalg.norm(_tcs_image_px(x, target, focal, sx, sy) - box))

    if f == np.inf:  # the target does not move in the image
        assert jump(1.0) == pytest.approx(np.linalg.norm(box), abs=1e-6)
        return
    if f == 0.0:  # at or behind the camera
        assert not np.isfinite(_tcs_image_px(x, target, 1.0, sx, sy)).all()
        return
    assert jump(f) == pytest.approx(radius, rel=1e-9)
    for k in (0.25, 0.5, 0.9, 0.999):
        assert jump(k * f) < radius
    assert jump(1.001 * f) > radius
    # The triangle bound, which knows |o_t| only, is never longer than the exact limit.
    tri = rule_f_max(
        "tracker", x, q, radius, fps=30.0, pixel_size=pixel, box_offset_px=float(np.hypot(*box))
    )
    assert float(tri) <= f * (1 + 1e-12)


def test_image_motion_is_eq1_per_metre() -> None:
    """|G| = R / f_R for Eq (1) at any R, and G is the independent projection's offset per metre
    of focal length, off and straight above the target, square or not square pixels."""
    rng = np.random.default_rng(4)
    x = rng.normal(0.0, 30.0, (500, 3))
    x[:20, :2] = 0.0  # straight above or below
    q = rng.normal(0.0, 2.0, (500, 3))
    for sx, sy in ((2.9e-6, 2.9e-6), (2.9e-6, 3.4e-6)):
        g = image_motion_per_m(*x.T, *q.T, fps=30.0, pixel_size=(sx, sy))
        f_r = tracker_limit(x, q, 100.0, fps=30.0, pixel_size=(sx, sy))
        front = f_r > 0
        np.testing.assert_allclose(100.0 / np.hypot(g.u, g.v)[front], f_r[front], rtol=1e-9)
        assert not np.isfinite(np.asarray(g.u)[~front]).any()
        ref = np.array(
            [_tcs_image_px(xi, qi / 30.0, 1.0, sx, sy) for xi, qi in zip(x, q, strict=True)]
        )
        np.testing.assert_allclose(np.stack([g.u, g.v], -1)[front], ref[front], rtol=1e-9)


def test_no_previous_offset_is_the_paper_rule() -> None:
    """o_t = 0: both rules give Eq (1), for every motion type's planned position (the triangle
    bound exactly, the exact limit to rounding)."""
    rng = np.random.default_rng(0)
    q = rng.normal(0.0, 1.0, (50, 3))
    for mt in MotionType:
        x = protocol_motion(mt, 10.0).position(np.linspace(0.1, 9.9, 50))
        paper = rule_f_max("paper", x, q, 300.0, fps=30.0, pixel_size=PIXEL)
        tracker = rule_f_max("tracker", x, q, 300.0, fps=30.0, pixel_size=PIXEL)
        np.testing.assert_array_equal(paper, tracker)
        exact = rule_f_max("tracker", x, q, 300.0, fps=30.0, pixel_size=PIXEL, box_px=[0.0, 0.0])
        np.testing.assert_allclose(exact, paper, rtol=1e-12)
        assert (rule_f_max("tracker", x, q, 300.0, fps=30.0, pixel_size=PIXEL,
                           box_offset_px=100.0) <= paper).all()  # fmt: skip


def test_edge_cases_of_the_limits() -> None:
    # The exact limit: along G the box helps, against it it costs; at or beyond R nothing holds.
    assert pixel_search_limit(1000.0, 0.0, 50.0, 0.0, 100.0) == pytest.approx(0.15)
    assert pixel_search_limit(1000.0, 0.0, -50.0, 0.0, 100.0) == pytest.approx(0.05)
    assert pixel_search_limit(1000.0, 0.0, 0.0, 100.0, 100.0) == 0.0  # |o_t| = R
    assert pixel_search_limit(1000.0, 0.0, 0.0, 0.0, 0.0) == 0.0  # no reach
    assert pixel_search_limit(0.0, 0.0, 30.0, 0.0, 100.0) == np.inf  # nothing moves
    assert pixel_search_limit(np.inf, np.inf, 0.0, 0.0, 100.0) == 0.0  # behind the camera
    # |o_t| > R: the target moving towards the box comes back within R for f in [0.1, 0.3] (the
    # rule reports the upper root); moving away, or never near enough: nothing holds.
    out = pixel_search_limit(np.array([1e3, 1e3]), 0.0, np.array([0.0, 200.0]), 0.0, 100.0)
    np.testing.assert_allclose(out, [0.1, 0.3])
    assert pixel_search_limit(1000.0, 0.0, -200.0, 0.0, 100.0) == 0.0  # moving away
    assert pixel_search_limit(1000.0, 0.0, 100.0, 300.0, 100.0) == 0.0  # no real root
    assert pixel_search_limit(0.0, 0.0, 200.0, 0.0, 100.0) == 0.0  # still, beyond the reach
    # The triangle bound (|o_t| only): f_R (1 - |o_t| / R).
    assert triangle_limit(0.2, 0.0, 10.0) == 0.0
    assert triangle_limit(np.inf, 100.0, 0.0) == np.inf
    assert triangle_limit(np.inf, 100.0, 100.0) == 0.0
    assert triangle_limit(0.2, 100.0, 40.0) == pytest.approx(0.12)
    # The search rescaled with the zoom (a shot held since t): R / |G - A|.
    assert rescaled_search_limit(1000.0, 0.0, 1000.0, 0.0, 100.0) == np.inf
    assert rescaled_search_limit(1000.0, 0.0, -1000.0, 0.0, 100.0) == pytest.approx(0.05)
    with pytest.raises(ValueError, match="unknown rule 'x'"):
        rule_f_max("x", [1.0, 0, 0], [0, 1.0, 0], 10.0, fps=30.0, pixel_size=PIXEL)


def test_the_exact_limit_gives_back_what_the_triangle_bound_gave_away() -> None:
    """On random geometries with |o_t| < R the exact limit is never below the triangle bound,
    and the triangle bound spends |D| < R where the directions do not line up."""
    rng = np.random.default_rng(7)
    n = 4000
    x = rng.normal(0.0, 30.0, (n, 3))
    q = rng.normal(0.0, 1.0, (n, 3))
    r = rng.uniform(50.0, 500.0, n)
    box = rng.normal(0.0, 1.0, (n, 2)) * (r * rng.uniform(0.0, 0.7, n))[:, None]
    exact = rule_f_max("tracker", x, q, r, fps=30.0, pixel_size=PIXEL, box_px=box)
    tri = rule_f_max("tracker", x, q, r, fps=30.0, pixel_size=PIXEL, box_offset_px=np.hypot(*box.T))
    ok = np.isfinite(exact) & (tri > 0)
    assert ok.mean() > 0.9
    assert (tri[ok] <= exact[ok] * (1 + 1e-12)).all()
    assert np.median(exact[ok] / tri[ok]) > 1.1


def test_radius_models_by_name() -> None:
    assert radius_model("paper", w=2.0) == AdaptiveRMax(2.0)
    kcf = radius_model("KCF")
    assert isinstance(kcf, TrackerModel) and kcf == load_tracker_models()["kcf"]
    with pytest.raises(ValueError, match="unknown tracker model 'nope'"):
        radius_model("nope")


def test_reach_scales_with_the_resolution_and_stops_at_the_border() -> None:
    m = TrackerModel("t", slope=2.0, intercept_px=10.0, cap_px=100.0, border_gain=1.0)
    # 1080 lines = 3x the 360-line calibration: r = 30 px there is 10 px at 360 -> 30 px -> 90.
    assert float(m.reach_px(30.0, 1080)) == pytest.approx(90.0)
    assert float(m.reach_px(3000.0, 1080)) == pytest.approx(300.0)  # the cap, 100 px at 360
    assert float(m.reach_px(30.0, 1080, border_px=40.0)) == pytest.approx(40.0)
    assert float(m.reach_px(30.0, 1080, border_px=-5.0)) == 0.0
    with pytest.raises(ValueError, match="'slope' must be >= 0"):
        TrackerModel("t", slope=-1.0)


def _clips(n: int = 3, seconds: float = 6.0, sigma: float = 0.25) -> tuple[np.ndarray, ...]:
    true = np.stack([synthetic_cyclist(seconds, 30.0, seed=s).position for s in range(n)])
    rng = np.random.default_rng(3)
    return true, true + rng.normal(0.0, sigma, true.shape), rng.normal(0.0, sigma, true.shape)


@pytest.mark.parametrize("motion_type", [MotionType.ORBIT, MotionType.CHASE])
def test_the_loop_judges_the_displacement_from_the_box(motion_type: MotionType) -> None:
    """Against an independent projection with the cameras the loop used: the box is frame t's
    true target image (in pixels, whatever the zoom), the ground truth the displacement beyond
    the reach, the rule's f_max the exact limit with that box."""
    true, measured, uav = _clips()
    kcf = radius_model("kcf")
    cfg = SimulationConfig(rule="tracker", r_max=kcf)
    motion = protocol_motion(motion_type, 6.0)
    r = simulate(true, measured, uav, motion, ShotType.MCU.coverage, cfg)
    cam = ZENMUSE_Z30
    size = (cam.width_px, cam.height_px)
    seen = (
        project_points(true[:, 3:], r.camera_position, r.cam_from_wcs, r.focal_length, PIXEL, size)
        - (np.array(size) - 1) / 2.0  # pixel centres: the principal point is at (W - 1) / 2
    )
    box = np.zeros_like(seen)
    box[:, 1:] = seen[:, :-1]
    np.testing.assert_allclose(r.box_offset_px, box, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(r.offset_px, np.linalg.norm(seen - box, axis=-1), rtol=1e-9)
    np.testing.assert_array_equal(r.failure, r.offset_px > r.r_max_px)
    border = np.minimum(size[0] / 2 - np.abs(box[..., 0]), size[1] / 2 - np.abs(box[..., 1]))
    assert (r.r_max_px <= np.maximum(border, 0.0) * kcf.border_gain + 1e-6).all()
    g = image_motion_per_m(*r.x_plan.T, *np.moveaxis(r.q, -1, 0), fps=30.0, pixel_size=PIXEL)
    limit = pixel_search_limit(g.u, g.v, box[..., 0], box[..., 1], r.r_max_px)
    np.testing.assert_allclose(r.f_max, limit, rtol=1e-12)
    np.testing.assert_array_equal(r.predicted_failure, r.focal_length > r.f_max)
    assert r.failure.any() and (~r.failure).any()


def test_the_paper_rule_has_no_box() -> None:
    true, measured, uav = _clips(n=2)
    r = simulate(true, measured, uav, protocol_motion(MotionType.LTS, 6.0), 0.3, SimulationConfig())
    assert r.box_offset_px.shape == (*r.failure.shape, 2) and not r.box_offset_px.any()


def test_the_scalar_path_is_the_array_path() -> None:
    """Floats take the on-line monitor's scalar path: the same numbers as arrays, to the bit,
    including straight above, behind the camera, boxes beyond the reach and no reach."""
    rng = np.random.default_rng(11)
    n = 300
    x = rng.normal(0.0, 20.0, (n, 3))
    x[:10, :2] = 0.0
    q = rng.normal(0.0, 3.0, (n, 3))
    q[10:15] = 40.0 * x[10:15]  # the deviated target behind the camera
    q[15:20] = 0.0
    box = rng.normal(0.0, 200.0, (n, 2))
    r = rng.uniform(0.0, 400.0, n)
    r[20:25] = 0.0
    pix = (2.9e-6, 3.3e-6)
    arr = tracker_f_max(*x.T, *q.T, *box.T, r, fps=30.0, pixel_size=pix)
    g_arr = image_motion_per_m(*x.T, *q.T, fps=30.0, pixel_size=pix)
    one = [
        tracker_f_max(*map(float, (*x[i], *q[i], *box[i], r[i])), fps=30.0, pixel_size=pix)
        for i in range(n)
    ]
    assert all(isinstance(v, float) for v in one)
    np.testing.assert_array_equal(one, arr)
    for i in range(n):
        g = image_motion_per_m(*map(float, (*x[i], *q[i])), fps=30.0, pixel_size=pix)
        assert (g.u, g.v) == (np.asarray(g_arr.u)[i], np.asarray(g_arr.v)[i])
    assert (arr == 0.0).any() and np.isinf(np.asarray(g_arr.u)).any()

"""The tracker-aware rule: its closed form against an exact projection, and the closed loop's use
of it (the tracker's box at frame t, the displacement ground truth, the reach at the border)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from reference import SETTINGS, fmax_brute_force_np
from uavcine.loop.config import SimulationConfig
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import simulate
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.feasibility import (
    AdaptiveRMax,
    displacement_limit,
    radius_model,
    rule_f_max,
    tracker_limit,
)
from uavcine.model.geometry import project_points
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.model.tracker_models import TrackerModel, load_tracker_models
from uavcine.sources.synthetic import synthetic_cyclist

PIXEL = 2.9e-6


@SETTINGS
@given(
    st.floats(10.0, 60.0),
    st.floats(-3.0, 3.0),
    st.floats(-3.0, 3.0),
    st.floats(0.0, 2000.0),
    st.floats(20.0, 500.0),
)
def test_closed_form_spends_the_radius_exactly(
    dist: float, q1: float, q2: float, a: float, radius: float
) -> None:
    """At f = f_max the triangle bound |o_{t+1}| + |o_t| = f g + f a_t is R, with g the exact
    projection's offset per metre of focal length (Eq 1 is linear in R)."""
    x = np.array([-dist, 0.3 * dist, 0.5 * dist])
    q = np.array([q1, q2, 0.2])
    f_r = float(fmax_brute_force_np(x[None], q[None], 30.0, radius, PIXEL, PIXEL)[0])
    f = float(displacement_limit(f_r, radius, a))
    if not np.isfinite(f_r):
        assert f == pytest.approx(radius / a) if a > 0 else f == np.inf
        return
    g = radius / f_r  # px of the t + 1 offset per metre of focal length
    assert f * g + f * a == pytest.approx(radius, rel=1e-9)
    assert f <= f_r


def test_no_previous_offset_is_the_paper_rule() -> None:
    """a_t = 0: both rules give Eq (1), for every motion type's planned position."""
    rng = np.random.default_rng(0)
    q = rng.normal(0.0, 1.0, (50, 3))
    for mt in MotionType:
        x = protocol_motion(mt, 10.0).position(np.linspace(0.1, 9.9, 50))
        paper = rule_f_max("paper", x, q, 300.0, fps=30.0, pixel_size=PIXEL)
        tracker = rule_f_max("tracker", x, q, 300.0, fps=30.0, pixel_size=PIXEL)
        np.testing.assert_array_equal(paper, tracker)
        assert (rule_f_max("tracker", x, q, 300.0, fps=30.0, pixel_size=PIXEL,
                           prev_offset_per_m=100.0) <= paper).all()  # fmt: skip


def test_edge_cases_of_the_closed_form() -> None:
    assert displacement_limit(0.2, 0.0, 10.0) == 0.0  # no reach
    assert displacement_limit(np.inf, 100.0, 0.0) == np.inf  # nothing moves
    assert displacement_limit(np.inf, 100.0, 400.0) == pytest.approx(0.25)  # only o_t moves
    out = displacement_limit(np.array([0.2, 0.0]), np.array([100.0, 100.0]), np.array([0.0, 1.0]))
    np.testing.assert_array_equal(out, [0.2, 0.0])
    with pytest.raises(ValueError, match="unknown rule 'x'"):
        rule_f_max("x", [1.0, 0, 0], [0, 1.0, 0], 10.0, fps=30.0, pixel_size=PIXEL)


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
    true target image (scaled by the zoom), the ground truth the displacement beyond the reach,
    the rule's f_max the closed form with a_t = |o_t| / f_t."""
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
    f = r.focal_length
    box = np.zeros_like(seen)
    box[:, 1:] = seen[:, :-1] * (f[:, 1:] / f[:, :-1])[..., None]
    np.testing.assert_allclose(r.box_offset_px, box, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(r.offset_px, np.linalg.norm(seen - box, axis=-1), rtol=1e-9)
    np.testing.assert_array_equal(r.failure, r.offset_px > r.r_max_px)
    border = np.minimum(size[0] / 2 - np.abs(box[..., 0]), size[1] / 2 - np.abs(box[..., 1]))
    assert (r.r_max_px <= np.maximum(border, 0.0) * kcf.border_gain + 1e-6).all()
    a = np.zeros_like(f)
    a[:, 1:] = np.linalg.norm(seen[:, :-1], axis=-1) / f[:, :-1]
    f_r = tracker_limit(r.x_plan, r.q, r.r_max_px, fps=30.0, pixel_size=PIXEL)
    np.testing.assert_allclose(r.f_max, displacement_limit(f_r, r.r_max_px, a), rtol=1e-12)
    np.testing.assert_array_equal(r.predicted_failure, r.focal_length > r.f_max)
    assert r.failure.any() and (~r.failure).any()


def test_the_paper_rule_has_no_box() -> None:
    true, measured, uav = _clips(n=2)
    r = simulate(true, measured, uav, protocol_motion(MotionType.LTS, 6.0), 0.3, SimulationConfig())
    assert r.box_offset_px.shape == (*r.failure.shape, 2) and not r.box_offset_px.any()

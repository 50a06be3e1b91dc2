"""The closed loop: shapes, consistency of the rule with the ground truth, and its readings."""

from __future__ import annotations

import numpy as np
import pytest

from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import (
    GROUND_TRUTHS,
    Q_ESTIMATORS,
    SimulationConfig,
    simulate,
    simulate_variants,
)
from uavcine.model.geometry import image_offsets_px, project_points
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.sources.synthetic import synthetic_cyclist


def _clips(n_clips: int = 3, seconds: float = 8.0, sigma: float = 0.25) -> tuple[np.ndarray, ...]:
    true = np.stack([synthetic_cyclist(seconds, 30.0, seed=s).position for s in range(n_clips)])
    rng = np.random.default_rng(7)
    measured = true + rng.normal(0.0, sigma, true.shape)
    uav = rng.normal(0.0, sigma, true.shape)
    return true, measured, uav


@pytest.mark.parametrize("motion_type", list(MotionType))
def test_oracle_rule_equals_ground_truth_without_uav_noise(motion_type: MotionType) -> None:
    """With q_t the actual deviation and the UAV where commanded, Eq (1) *is* the ground truth:
    every frame's prediction equals the projected failure (Eq 1, closed forms, gimbal and
    projection are one consistent model)."""
    true, measured, _ = _clips()
    # The UAV exactly where commanded: the teleporting reading (with dynamics it lags).
    cfg = SimulationConfig(q_estimator="oracle", dynamics="teleport")
    motion = protocol_motion(motion_type, 8.0)
    for shot in (ShotType.LS, ShotType.CU):
        r = simulate(true, measured, np.zeros_like(true), motion, shot.coverage, cfg)
        assert r.failure.any() or shot is ShotType.LS  # CU at 0.25 m must fail somewhere
        np.testing.assert_array_equal(r.predicted_failure, r.failure)


def test_ground_truth_offsets_match_the_public_projection() -> None:
    """Without UAV error the ground truth is the true target's distance from the image centre
    (uavcine.model.geometry's projection); with it, the distance between the images of the true and
    the predicted positions seen from the actual camera."""
    true, measured, uav = _clips()
    motion = protocol_motion(MotionType.ORBIT, 8.0)
    teleport = SimulationConfig(dynamics="teleport")  # the UAV where commanded
    still = simulate(true, measured, np.zeros_like(uav), motion, 0.675, teleport)
    offsets = image_offsets_px(
        true[:, 3:], still.camera_position, still.cam_from_wcs, still.focal_length, 2.9e-6
    )
    np.testing.assert_allclose(still.offset_px, offsets, rtol=1e-9)
    np.testing.assert_array_equal(still.failure, still.offset_px > still.r_max_px)

    r = simulate(true, measured, uav, motion, 0.675, SimulationConfig())
    size = (1920, 1080)
    seen = project_points(
        true[:, 3:], r.camera_position, r.cam_from_wcs, r.focal_length, 2.9e-6, size
    )
    aimed = project_points(
        r.predicted_target, r.camera_position, r.cam_from_wcs, r.focal_length, 2.9e-6, size
    )
    np.testing.assert_allclose(r.offset_px, np.linalg.norm(seen - aimed, axis=-1), rtol=1e-9)
    assert r.failure.shape == (3, true.shape[1] - 3)


def test_a_steady_uav_offset_is_not_tracker_drift() -> None:
    """A constant receiver error moves the whole view; it must not count as a failure."""
    true, _, _ = _clips()
    offset = np.broadcast_to([3.0, -2.0, 1.0], true.shape).copy()
    r = simulate(
        true, true, offset, protocol_motion(MotionType.CHASE, 8.0), 0.85, SimulationConfig()
    )
    assert not r.failure.any()


def test_the_heading_window_steadies_the_tcs() -> None:
    """At the default noise the one-frame course is random; a 1 s baseline is not."""
    true, measured, uav = _clips()
    motion = protocol_motion(MotionType.CHASE, 8.0)
    turn = {}
    for window in (1 / 30, 1.0):
        r = simulate(true, measured, uav, motion, 0.3, SimulationConfig(heading_window_s=window))
        step = np.angle(np.exp(1j * np.diff(r.heading, axis=1)))
        turn[window] = float(np.median(np.abs(step)))
    assert turn[1 / 30] > 0.5  # radians per frame: the UAV would orbit at random
    assert turn[1.0] < 0.05


def test_no_noise_no_failure_on_a_smooth_ride() -> None:
    true, _, _ = _clips()
    zero = np.zeros_like(true)
    r = simulate(true, true, zero, protocol_motion(MotionType.CHASE, 8.0), 0.85, SimulationConfig())
    assert not r.failure.any()
    assert not r.predicted_failure.any()


def test_variants_share_geometry_and_match_single_runs() -> None:
    true, measured, uav = _clips()
    motion = protocol_motion(MotionType.LTS, 8.0)
    readings = [(q, g) for q in Q_ESTIMATORS for g in GROUND_TRUTHS]
    out = simulate_variants(true, measured, uav, motion, 0.85, SimulationConfig(), readings)
    for q, g in readings:
        single = simulate(
            true, measured, uav, motion, 0.85, SimulationConfig(q_estimator=q, ground_truth=g)
        )  # type: ignore[arg-type]
        pred, fail = out.labels[(q, g)]
        np.testing.assert_array_equal(pred, single.predicted_failure)
        np.testing.assert_array_equal(fail, single.failure)
    # The readings really differ: the lookahead estimate sees the measurement at t+1.
    assert (
        out.labels[("causal", "geometric")][0] != out.labels[("lookahead", "geometric")][0]
    ).any()


def test_zoom_range_clamps_the_focal_length() -> None:
    true, measured, uav = _clips(1)
    far = protocol_motion(MotionType.VTS, 8.0).__class__(altitude=150.0)
    r = simulate(true, measured, uav, far, 0.85, SimulationConfig())
    assert r.zoom_clamped.all()
    assert np.all(r.focal_length == SimulationConfig().camera.focal_max)


def test_bad_inputs_name_the_argument() -> None:
    true, measured, uav = _clips(1)
    motion = protocol_motion(MotionType.CHASE, 8.0)
    with pytest.raises(ValueError, match="share a shape"):
        simulate(true, measured[:, :-1], uav, motion, 0.3, SimulationConfig())
    with pytest.raises(ValueError, match="at least 4 frames"):
        simulate(true[:, :3], measured[:, :3], uav[:, :3], motion, 0.3, SimulationConfig())
    with pytest.raises(ValueError, match="'q_estimator'"):
        SimulationConfig(q_estimator="psychic")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"'fps': must be in \(0, 1000\]"):
        SimulationConfig(fps=0)


def test_the_former_name_of_the_geometric_ground_truth_is_read() -> None:
    """`true` (and YAML's bare true) was the geometric ground truth's name before."""
    assert SimulationConfig(ground_truth="true").ground_truth == "geometric"  # type: ignore[arg-type]
    from uavcine.loop.params import check

    assert check("ground_truth", True) == "geometric"
    with pytest.raises(ValueError, match="unknown 'psychic'"):
        check("ground_truth", "psychic")

"""The shot governor under the servoed gimbal (``aim: visual``): its loop's camera is the servo
kernel's, its decisions the servoed rule's (loop.judging), and ``govern --aim`` (issue 20)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from clirun import run_cli
from fake_trackers import Drifting
from uavcine.estimation.estimators import ESTIMATORS
from uavcine.experiments.governor_runs import (
    GOVERNOR_ESTIMATOR,
    governed_clip,
    governed_loop,
    servoed_inputs,
)
from uavcine.experiments.scenarios import scenario
from uavcine.governing.batch import governor_inputs
from uavcine.loop.config import SimulationConfig
from uavcine.loop.dynamics import dynamics, gimbal_rotation
from uavcine.loop.judging import judge_state
from uavcine.loop.loop_state import estimate_loop
from uavcine.loop.servo import GimbalServo, Servo, angle_error, ray_angles, servo_gimbal
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.vision.intrinsics import render_pixel_size

VISUAL = SimulationConfig(aim="visual", rule="tracker", dynamics="m210-z30")


def _clip(sim: SimulationConfig, seconds: float = 4.0):  # type: ignore[no-untyped-def]
    return governed_clip(
        "canopy", MotionType.CHASE, ShotType.CU, sim, "smooth", duration_s=seconds, seed=3,
        synthetic=2,
    )  # fmt: skip


def test_the_governed_loops_camera_is_the_servo_kernels_on_the_subjects_true_image() -> None:
    clip = _clip(VISUAL)
    d, res = clip.draw, clip.result
    # The servo kernel driven independently: the box is the subject's true image, the
    # feed-forward the GNSS prediction seen from where the UAV flew (the camera less its
    # receiver's error, uav_noise "camera").
    flown = res.camera_position + d.uav_error[:, 3:]
    servo = Servo.of(VISUAL, dynamics(VISUAL.dynamics))
    pan, tilt = servo_gimbal(res.camera_position, d.true[:, 3:], flown, res.predicted_target,
                             VISUAL.fps, servo)  # fmt: skip
    for p in ("fixed", "smooth"):
        loop = governed_loop(clip, p)
        np.testing.assert_allclose(loop.cam_from_wcs, gimbal_rotation(pan, tilt), atol=1e-12)
        np.testing.assert_array_equal(loop.focal_length, clip.governed[p].focal)
    # The governor zoomed (else the test says nothing of its schedule), and the camera is not
    # the look-at gimbal's of the same flight (aim gnss).
    assert (clip.governed["smooth"].focal != clip.governed["fixed"].focal).any()
    gnss = _clip(replace(VISUAL, aim="gnss"))
    np.testing.assert_allclose(gnss.result.camera_position, res.camera_position, atol=1e-12)
    assert np.abs(gnss.result.cam_from_wcs - res.cam_from_wcs).max() > 1e-4


def test_the_servoed_decisions_are_the_judgements_of_each_candidate() -> None:
    """The governor's rule verdict and P(failure) per candidate are loop.judging's (the servoed
    rule), not the look-at pose's; a reported sigma equal to the assumed one changes nothing,
    a larger one raises P(failure)."""
    sc = scenario("canopy")
    d = sc.draw(synthetic=2, duration_s=3.0, fps=VISUAL.fps, seed=1)
    motion = sc.motion(MotionType.CHASE, 3.0)
    shot = ShotType.CU
    res, gi = servoed_inputs(d.true, d.measured, d.uav_error, motion, shot, VISUAL,
                             sigma=sc.sigma, sigma_t=None)  # fmt: skip
    specs = {"causal": ESTIMATORS["paper"], GOVERNOR_ESTIMATOR: ESTIMATORS[GOVERNOR_ESTIMATOR]}
    states = estimate_loop(d.true, d.measured, d.uav_error, motion, VISUAL, specs, sigma=sc.sigma)
    for k, c in enumerate(gi.grid):
        verdict = judge_state(states["causal"], float(c))
        np.testing.assert_array_equal(gi.rule_ok[..., k], ~verdict.predicted_failure)
        p = judge_state(states[GOVERNOR_ESTIMATOR], float(c)).p_fail
        np.testing.assert_allclose(gi.p_fail[..., k], p, rtol=1e-12, atol=1e-15)
    # The look-at pose's P(failure) (aim gnss on the same loop) is not what is used.
    look_at = governor_inputs(
        res, d.true, d.measured, d.uav_error, replace(VISUAL, aim="gnss"),
        requested=shot.coverage, sigma=sc.sigma,
    )  # fmt: skip
    assert np.abs(look_at.p_fail - gi.p_fail).max() > 1e-3
    same = np.full(d.true.shape[:2], sc.sigma)
    _, gs = servoed_inputs(d.true, d.measured, d.uav_error, motion, shot, VISUAL,
                           sigma=sc.sigma, sigma_t=same)  # fmt: skip
    np.testing.assert_allclose(gs.p_fail, gi.p_fail, rtol=1e-12, atol=1e-15)
    _, gw = servoed_inputs(d.true, d.measured, d.uav_error, motion, shot, VISUAL,
                           sigma=sc.sigma, sigma_t=2 * same)  # fmt: skip
    assert (gw.p_fail >= gi.p_fail - 1e-12).all() and gw.p_fail.mean() > 2 * gi.p_fail.mean() > 0
    with pytest.raises(ValueError, match="aim 'visual'"):
        governor_inputs(res, d.true, d.measured, d.uav_error, VISUAL, requested=shot.coverage,
                        sigma=sc.sigma)  # fmt: skip


def test_with_the_tracker_truth_the_trackers_boxes_steer_the_governed_camera() -> None:
    """The camera the tracker filmed under ``smooth`` is the servo kernel stepped on the boxes
    it returned (the true box on the frames where it (re)started), through the governed zoom."""
    from uavcine.report.governor_video import policy_cell
    from uavcine.vision.scenes import make_renderer

    clip = _clip(VISUAL, seconds=3.0)
    size = (640, 360)
    cell = policy_cell(clip, "smooth", Drifting(2.0), make_renderer("sphere", VISUAL.camera, size))  # type: ignore[arg-type]
    g = clip.governed["smooth"]
    loop = cell.loop
    np.testing.assert_array_equal(loop.focal_length, g.focal)
    assert cell.failure.any() and not cell.failure[cell.judged].all()  # drift caught, re-detected
    # The replay: the box that steered frame i, its ray with the gimbal's attitude at i.
    servo = Servo.of(VISUAL, dynamics(VISUAL.dynamics))
    flown = loop.camera_position + clip.draw.uav_error[:, 3:]
    from uavcine.loop.servo import line_of_sight_rates

    ff = line_of_sight_rates(flown, loop.predicted_target, VISUAL.fps, servo.feedforward_frames)
    sx, sy = render_pixel_size(VISUAL.camera.pixel_size, VISUAL.camera.image_size_px, size)
    centre = ((size[0] - 1) / 2.0, (size[1] - 1) / 2.0)
    target = clip.draw.true[:, 3:]
    c_count, m_count = g.focal.shape
    for c in range(c_count):
        run = GimbalServo(ray_angles(target[c, 0] - loop.camera_position[c, 0]), servo, VISUAL.fps)
        had_box = False
        for i in range(m_count):
            rot = gimbal_rotation(run.angle[0, 0], run.angle[1, 0])
            np.testing.assert_allclose(loop.cam_from_wcs[c, i], rot, atol=1e-12)
            restart = i == 0 or cell.failure[c, i] or not had_box
            box = cell.true_roi_px[c, i] if restart else cell.tracked_roi_px[c, i]
            had_box = bool(cell.visible[c, i])
            error = np.full((2, 1), np.nan)
            if had_box:
                u = (box[0] + box[2] / 2.0 - centre[0]) * sx / g.focal[c, i]
                v = (box[1] + box[3] / 2.0 - centre[1]) * sy / g.focal[c, i]
                ray = rot.T @ np.array([u, v, 1.0])
                error = angle_error(ray_angles(ray)[:, None], run.angle.copy())
            run.advance(error, ff[:, c, i : i + 1])


def test_govern_takes_the_aim_and_refuses_what_it_cannot_run_with(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, _, err = run_cli(capsys, "govern", "--aim", "visual", "--dynamics", "teleport")
    assert code == 2 and "--aim visual needs a flying UAV" in err and "--dynamics teleport" in err
    assert "\n" not in err.strip() and "Traceback" not in err
    code, _, err = run_cli(capsys, "govern", "--aim", "visual", "--scene", "3d", "--tracker-truth")
    assert code == 2 and "--aim visual with --scene 3d" in err, err
    code, _, err = run_cli(capsys, "govern", "--aim", "eyes")
    assert code == 2 and "--aim" in err and "Traceback" not in err
    args = ["govern", "--synthetic", "1", "--duration", "3", "--motion", "chase"]
    outs = {}
    for extra in ([], ["--aim", "gnss"], ["--aim", "visual"]):
        out = tmp_path / f"g{len(outs)}.json"
        code, _, err = run_cli(capsys, *args, *extra, "--json", str(out))
        assert code == 0, err
        outs[" ".join(extra)] = out.read_bytes()
    # gnss is the default, byte for byte, and says nothing of the aim; visual says it.
    assert outs[""] == outs["--aim gnss"] and b'"aim"' not in outs[""]
    doc = json.loads(outs["--aim visual"])
    assert doc["aim"] == "visual" and doc["scenarios"] != json.loads(outs[""])["scenarios"]


def test_loss_shares_are_each_seeds_losses_over_fixeds_and_their_interval_is_over_seeds() -> None:
    from uavcine.experiments.governor_runs import loss_shares, seed_rows

    def row(tracker: float, geometric: float) -> dict[str, float]:
        return {"tracker_loss_rate": tracker, "geometric_loss_rate": geometric}

    seeds = [
        loss_shares({"fixed": row(0.2, 0.1), "smooth": row(0.05, 0.0)}),
        loss_shares({"fixed": row(0.1, 0.0), "smooth": row(0.04, 0.02)}),
    ]
    assert seeds[0]["smooth"]["tracker_loss_share"] == pytest.approx(0.25)
    assert seeds[1]["smooth"]["tracker_loss_share"] == pytest.approx(0.4)
    assert seeds[0]["fixed"]["tracker_loss_share"] == 1.0
    assert np.isnan(seeds[1]["smooth"]["geometric_loss_share"])  # fixed lost nothing
    out = seed_rows(seeds, ["tracker_loss_share"])["smooth"]["tracker_loss_share"]
    assert out["mean"] == pytest.approx(0.325) and out["per_seed"] == [0.25, 0.4]
    # Student-t, 1 degree of freedom: 12.706 s / sqrt(2), s = 0.15 / sqrt(2).
    assert out["ci95"][1] - out["mean"] == pytest.approx(12.706 * 0.075, rel=1e-3)
    # A share of a fixed that lost nothing is null in the JSON (no NaN: allow_nan=False).
    geo = seed_rows(seeds, ["geometric_loss_share"])["smooth"]["geometric_loss_share"]
    assert geo["per_seed"] == [0.0, None]
    json.dumps(geo, allow_nan=False)

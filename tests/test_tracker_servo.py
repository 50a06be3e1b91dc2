"""The tracker ground truth under ``aim: visual``: the tracker's own box steers the gimbal
(:mod:`uavcine.experiments.tracker_servo`), and the tools' ``--aim`` option."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from clirun import run_cli
from fake_trackers import Drifting
from uavcine.experiments.tracker_servo import track_servoed_cell
from uavcine.loop.config import SimulationConfig
from uavcine.loop.dynamics import gimbal_rotation
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import simulate_variants
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.vision.scenes import make_renderer


def _clips() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(5)
    c, n = 2, 75
    t = np.arange(n) / 30.0
    p = np.zeros((c, n, 3))
    p[..., 0] = 7.0 * t
    p[..., 1] = 2.0 * np.sin(t + np.arange(c)[:, None])
    return p, p + 0.1 * rng.normal(size=p.shape), 0.1 * rng.normal(size=p.shape)


def test_the_trackers_box_steers_the_gimbal_and_the_loop_is_judged_on_those_cameras() -> None:
    p, pm, ue = _clips()
    sim = SimulationConfig(aim="visual", rule="tracker")
    motion = protocol_motion(MotionType.CHASE, 2.5)
    readings = (("causal", "geometric"),)
    renderer = make_renderer("sphere", sim.camera, (640, 360))
    cell = track_servoed_cell(
        "kcf", p, pm, ue, motion, ShotType.LS.coverage, sim, readings, renderer=renderer
    )
    loop = cell.tracked.loop
    # The loop's cameras are the ones the tracker's servo reached (and rendered).
    np.testing.assert_allclose(loop.cam_from_wcs, gimbal_rotation(cell.pan, cell.tilt), atol=1e-12)
    # The true ROIs the tracker was judged against are the subject seen by those cameras.
    for c in range(2):
        from uavcine.experiments.tracker_cell import clip_rois
        from uavcine.vision.clip import ClipViews

        views = ClipViews(loop.camera_position[c], loop.cam_from_wcs[c], loop.focal_length[c],
                          p[c, 3:], np.broadcast_to(np.eye(3), (72, 3, 3)), 30.0)  # fmt: skip
        roi, vis = renderer.clip_rois(views, sim.target_radius)
        np.testing.assert_allclose(
            cell.tracked.true_roi_px[c], clip_rois(roi, vis, (640, 360)), atol=1e-9
        )
    # The tracker's box is not the true image: the gimbal it steers is not the geometric
    # servo's, but it follows the subject (the box held on most frames).
    geometric = simulate_variants(p, pm, ue, motion, ShotType.LS.coverage, sim, readings).base
    gap = np.abs(loop.cam_from_wcs - geometric.cam_from_wcs).max()
    assert 1e-6 < gap < 0.2
    assert cell.tracked.failure[cell.tracked.judged].mean() < 0.5


def test_a_drifting_box_drags_the_gimbal() -> None:
    """The servo centres the tracker's box: a box drifting right pans the camera right, so the
    true subject's image ends up further left than with a box that stays put (step 0: the box
    where it started), and the other way round."""
    p, pm, ue = _clips()
    sim = SimulationConfig(aim="visual", rule="tracker")
    motion = protocol_motion(MotionType.CHASE, 2.5)
    mean_x = {}
    for step in (3.0, 0.0, -3.0):
        cell = track_servoed_cell(
            Drifting(step), p, pm, ue, motion, ShotType.LS.coverage, sim,  # type: ignore[arg-type]
            (("causal", "geometric"),), renderer=make_renderer("sphere", sim.camera, (640, 360)),
        )  # fmt: skip
        roi = cell.tracked.true_roi_px
        x = roi[..., 0] + roi[..., 2] / 2 - (640 - 1) / 2  # the true subject's image [render px]
        mean_x[step] = float(np.nanmean(x[:, 10:]))
        assert cell.tracked.failure.any()  # the drift is caught and the tracker re-detects
    # Measured: -4.2, 12.3, 16.5 px (640x360 renders).
    assert mean_x[3.0] + 8.0 < mean_x[0.0] < mean_x[-3.0] - 2.0


def test_the_tools_take_the_aim_and_refuse_what_it_cannot_run_with(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    code, _, err = run_cli(capsys, "evaluate", "--aim", "visual", "--protocol", "paper")
    assert code == 2 and "--aim visual needs a flying UAV" in err and "\n" not in err.strip()
    code, _, err = run_cli(capsys, "validate-rules", "--aim", "visual")
    assert code == 2 and "--dynamics m210-z30" in err, err
    code, _, err = run_cli(
        capsys, "validate-rules", "--aim", "visual", "--dynamics", "m210-z30", "--scene", "3d"
    )
    assert code == 2 and "--aim visual with --scene 3d" in err, err
    code, _, err = run_cli(capsys, "evaluate", "--aim", "eyes")
    assert code == 2 and "--aim" in err and "Traceback" not in err
    out = tmp_path / "e.json"
    args = ["evaluate", "--synthetic", "1", "--no-sweep", "--duration", "3", "--shot", "CU",
            "--motion", "chase"]  # fmt: skip
    code, _, err = run_cli(capsys, *args, "--aim", "visual", "--json", str(out))
    assert code == 0, err
    doc = json.loads(out.read_text())
    assert doc["params"]["aim"] == "visual" and doc["params"]["servo_latency"] == 2
    code, _, err = run_cli(capsys, *args, "--json", str(out))
    assert code == 0 and "aim" not in json.loads(out.read_text())["params"]

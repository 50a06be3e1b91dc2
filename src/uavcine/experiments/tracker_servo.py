"""The tracker ground truth under ``aim: visual``: the tracker's own box steers the gimbal.

In the geometric loop the servoed gimbal follows the subject's true image
(:func:`uavcine.loop.servo.servo_gimbal`). With a real tracker it follows the tracker's box, so
the camera of frame k + 1 depends on what the tracker returned on frame k (and before): the
views cannot be rendered from a loop run beforehand, as :func:`uavcine.experiments.tracker_cell.
track_cell` does. :func:`track_servoed_cell` renders, tracks and steers frame by frame, clip by
clip: the UAV flies as in the loop (GNSS places it and sets the zoom: the loop's camera centres
and focal lengths), the gimbal is the servo's (:class:`uavcine.loop.servo.GimbalServo`, the
same kernel as the geometric loop's) on the box the tracker holds after each frame (the true box
where it re-detects after a failure), turned into a ray with the gimbal's attitude at that frame.
A frame without a box (the target lost and not re-detected) holds the error at 0 (the
feed-forward only). The loop is then judged again with the angles the tracker's servo reached
(:func:`uavcine.loop.simulation.simulate_variants`, ``gimbal=``), so that its labels are about the
cameras the tracker filmed.

Only the sphere: the 3D scene's motion blur needs the next frame's camera, which is not known
until the tracker has seen this one.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from uavcine.experiments.tracker_cell import (
    ClipTracker,
    Reinit,
    TrackedCell,
    body_rotations,
    clip_rois,
    jump_failures,
)
from uavcine.loop.dynamics import dynamics, gimbal_rotation
from uavcine.loop.servo import (
    GimbalAngles,
    GimbalServo,
    Servo,
    angle_error,
    line_of_sight_rates,
    ray_angles,
)
from uavcine.loop.simulation import SimulationConfig, Variants, simulate_variants
from uavcine.model.motions import Motion
from uavcine.util.validation import FloatArray
from uavcine.vision.clip import ClipViews
from uavcine.vision.intrinsics import render_pixel_size
from uavcine.vision.scenes import SceneRenderer
from uavcine.vision.trackers import Tracker, make_tracker

__all__ = ["ServoedCell", "track_servoed_cell"]


@dataclass(frozen=True, slots=True, eq=False)
class ServoedCell:
    """A tracker's run in the loop its box steered.

    Attributes
    ----------
    variants : Variants
        The loop judged with the tracker's servo angles (``variants.base`` is ``tracked.loop``).
    tracked : TrackedCell
        The tracker's run.
    pan, tilt : ndarray, shape (C, M)
        The gimbal's angles the tracker's box steered [rad].
    """

    variants: Variants
    tracked: TrackedCell
    pan: FloatArray
    tilt: FloatArray


def track_servoed_cell(
    tracker: str | Tracker,
    true_positions: FloatArray,
    measured_positions: FloatArray,
    uav_errors: FloatArray,
    motion: Motion,
    coverage: float,
    sim: SimulationConfig,
    readings: Sequence[tuple[str, str]],
    *,
    renderer: SceneRenderer,
    reinit: Reinit = "same",
    on_clip: Callable[[], None] | None = None,
    lens: tuple[FloatArray, FloatArray] | None = None,
) -> ServoedCell:
    """Run the closed loop with the gimbal servoed on a real tracker's box (module docstring).

    Parameters are those of :func:`uavcine.loop.simulation.simulate_variants` (``sim.aim`` must
    be ``"visual"``) and of :func:`uavcine.experiments.tracker_cell.track_cell`; ``tracker`` is a
    name (:data:`uavcine.vision.TRACKER_NAMES`) or a tracker object (``init(frame, box)``,
    ``update(frame) -> (ok, box)``). ``lens`` (focal length [m], the rule's radius R [px]),
    (C, M) each: a zoom schedule to film instead of the shot's lens at ``coverage`` (a governed
    clip's, :func:`uavcine.experiments.governor_runs.governed_loop`); the returned loop then
    carries it.
    """
    if sim.aim != "visual":
        raise ValueError(f"track_servoed_cell needs aim 'visual': {sim.aim!r}")
    args = (true_positions, measured_positions, uav_errors, motion, coverage, sim, readings)
    # The geometric servo's loop: its flight, lens and predictions are the tracker's too (the
    # gimbal moves neither the UAV nor the zoom).
    first = simulate_variants(*args).base
    c_count, m_count = first.focal_length.shape
    fix = first.camera_position if sim.uav_noise == "rule" else None
    flown = first.camera_position + uav_errors[:, 3:] if fix is None else fix
    servo = Servo.of(sim, dynamics(sim.dynamics))
    ff = (
        line_of_sight_rates(flown, first.predicted_target, sim.fps, servo.feedforward_frames)
        if servo.feedforward
        else np.zeros((2, c_count, m_count))
    )
    size = renderer.output_size_px
    sx, sy = render_pixel_size(sim.camera.pixel_size, sim.camera.image_size_px, size)
    centre = ((size[0] - 1) / 2.0, (size[1] - 1) / 2.0)
    target = true_positions[:, 3:]
    body = body_rotations(true_positions, sim.fps)
    cam = first.camera_position
    focal = first.focal_length if lens is None else np.asarray(lens[0], dtype=np.float64)
    if focal.shape != (c_count, m_count):
        raise ValueError(
            f"lens: focal lengths must be (C, M) = {(c_count, m_count)}: {focal.shape}"
        )
    radius = sim.target_radius
    angles = np.empty((2, c_count, m_count))
    truth = np.full((c_count, m_count, 4), np.nan)
    visible = np.zeros((c_count, m_count), dtype=bool)
    runs = []
    trk = make_tracker(tracker) if isinstance(tracker, str) else tracker
    for c in range(c_count):
        run = GimbalServo(ray_angles(target[c, 0] - cam[c, 0]), servo, sim.fps)
        clip = ClipTracker(trk, m_count, reinit=reinit)
        for i in range(m_count):
            angles[:, c, i] = run.angle[:, 0]
            rot = gimbal_rotation(run.angle[0, 0], run.angle[1, 0])
            views = ClipViews(
                cam[c, i : i + 1], rot[None], focal[c, i : i + 1], target[c, i : i + 1],
                body[c, i : i + 1], sim.fps,
            )  # fmt: skip
            roi, vis = renderer.clip_rois(views, radius)
            truth[c, i] = clip_rois(roi, vis, size)[0]
            visible[c, i] = bool(vis[0])
            frame = next(iter(renderer.clip_frames(views, radius)))
            box = clip.step(frame, truth[c, i], visible[c, i])
            error = np.full((2, 1), np.nan)
            if box is not None and np.isfinite(box).all():
                # The ray through the box's centre, with the gimbal's attitude at the capture.
                u = (box[0] + box[2] / 2.0 - centre[0]) * sx / focal[c, i]
                v = (box[1] + box[3] / 2.0 - centre[1]) * sy / focal[c, i]
                ray = rot.T @ np.array([u, v, 1.0])
                error = angle_error(ray_angles(ray)[:, None], run.angle.copy())
            if i + 1 < m_count:
                run.advance(error, ff[:, c, i : i + 1])
        runs.append(clip.result())
        if on_clip is not None:
            on_clip()
    pan, tilt = angles[0], angles[1]
    variants = simulate_variants(*args, gimbal=GimbalAngles(pan, tilt))
    loop = variants.base
    if lens is not None:
        loop = replace(
            loop, focal_length=focal, r_max_px=np.asarray(lens[1], dtype=np.float64),
            zoom_clamped=np.zeros(focal.shape, dtype=bool),
        )  # fmt: skip
    scale = size[0] / sim.camera.width_px
    r_max = loop.r_max_px * scale
    tracked = TrackedCell(
        loop=loop,
        true_roi_px=truth,
        visible=visible,
        tracked_roi_px=np.stack([r.rois for r in runs]),
        failure=np.stack([r.failed for r in runs]),
        judged=np.stack([r.judged for r in runs]),
        r_max_render_px=r_max,
        jump_failure=jump_failures(truth, r_max),
    )
    return ServoedCell(variants, tracked, pan, tilt)

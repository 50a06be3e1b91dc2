"""The geometry of one closed loop, shared by every reading and estimator: where the UAV is sent
(the motion's planned position in the predicted TCS), where the camera really is, the look-at
gimbal, the lens (f_s clamped to the zoom range), R_max, and the ground truth's image offsets.

With the tracker-aware rule (``SimulationConfig.rule == "tracker"``, :mod:`uavcine.model.
feasibility`) the loop also carries where the tracker's box is at frame t
(:func:`with_tracker_state`): the true target's image at t, which the box follows while the
tracker holds. The rule's exact limit, the border distance of the tracker's reach and the ground
truth's displacement (the target's image at t + 1 against the box) come from it.

Arrays are (C, M, ...) for C clips and M decisions (frames t = 2 .. N-2 about t + 1), (M, ...)
where the same for every clip. The TCS differs from WCS by a yaw only, so it is applied with the
heading's cosine and sine (:func:`tcs_from_wcs_yaw`), cheaper than (C, M, 3, 3) products and the
same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from uavcine.loop.config import ClosedLoopResult, SimulationConfig
from uavcine.loop.dynamics import UavLimits, dynamics, fly, gimbal_rotation, point_gimbal
from uavcine.loop.servo import GimbalAngles, Servo, servo_gimbal
from uavcine.model.feasibility import judge, rule_f_max, rule_radius
from uavcine.model.geometry import (
    headings_from_velocities,
    look_at_rotation,
    tcs_from_wcs_rotation,
)
from uavcine.model.motions import Motion
from uavcine.model.shots import coverage_for_focal_length, focal_length_for_coverage
from uavcine.util.validation import FloatArray

__all__ = [
    "Loop",
    "Pose",
    "aimed_at",
    "check_clips",
    "failure_labels",
    "headings",
    "image_offsets",
    "image_px",
    "loop_f_max",
    "pitched_to",
    "place",
    "pose",
    "tcs_from_wcs_yaw",
    "visual_anchor",
    "wcs_from_tcs_yaw",
    "with_lens",
    "with_tracker_state",
]


def check_clips(true: FloatArray, measured: FloatArray, uav_errors: FloatArray) -> None:
    """The closed loop's inputs: three arrays of one shape (C, N, 3), N >= 4 frames."""
    if (
        true.ndim != 3
        or true.shape[-1] != 3
        or measured.shape != true.shape
        or uav_errors.shape != true.shape
    ):
        raise ValueError(
            "'true_positions', 'measured_positions' and 'uav_errors' must share a shape (C, N, 3): "
            f"got {true.shape}, {measured.shape}, {uav_errors.shape}"
        )
    if true.shape[1] < 4:
        raise ValueError(f"a clip needs at least 4 frames: got {true.shape[1]}")


@dataclass(frozen=True, slots=True)
class Loop:
    """The geometry of one closed loop: where the UAV was sent, the camera and the lens.

    Arrays (C, M, ...) for C clips and M decisions, (M, ...) where the same for every clip.
    """

    t_next: FloatArray  # (M,) clip time of frame t + 1 [s]
    x_plan: FloatArray  # (M, 3) planned UAV position in the predicted TCS [m]
    target: FloatArray  # (C, M, 3) predicted target position the UAV is placed for, WCS [m]
    heading: FloatArray  # (C, M) predicted TCS heading [rad]
    cos: FloatArray  # (C, M) cos(heading)
    sin: FloatArray  # (C, M) sin(heading)
    setpoint: FloatArray  # (C, M, 3) the commanded UAV position, WCS [m]
    camera_position: FloatArray  # (C, M, 3) actual camera position, WCS [m]
    look: FloatArray  # (M, 3, 3) cam_from_tcs; (C, M, 3, 3) with rate-limited dynamics
    focal: FloatArray  # (C, M) focal length used [m]
    zoom_clamped: np.ndarray  # (C, M) bool
    roi_radius: FloatArray  # (C, M) ROI radius of the coverage achieved [px]
    r_max: FloatArray  # (C, M) the rule's radius [px]
    # Tracker-aware rule (with_tracker_state): the box at frame t, o_t relative to the principal
    # point (C, M, 2) [px]; the tracker searches there at t + 1 whatever the zoom.
    box: FloatArray
    x_rule: FloatArray | None = None  # (C, M, 3) the rule's measured x, if not x_plan [m]

    def result(
        self,
        q: FloatArray,
        f_max: FloatArray,
        offset_px: FloatArray,
        labels: tuple[np.ndarray, np.ndarray],
    ) -> ClosedLoopResult:
        return ClosedLoopResult(
            t_next=self.t_next,
            x_plan=self.x_plan,
            camera_position=self.camera_position,
            predicted_target=self.target,
            look=self.look,
            heading=self.heading,
            focal_length=self.focal,
            zoom_clamped=self.zoom_clamped,
            q=q,
            f_max=f_max,
            r_max_px=self.r_max,
            offset_px=offset_px,
            predicted_failure=labels[0],
            failure=labels[1],
            box_offset_px=self.box,
            setpoint=self.setpoint,
        )


@dataclass(frozen=True, slots=True)
class Pose:
    """Where the UAV was sent, where the camera really is and where it looks: the part of a
    closed loop that no shot (coverage), rule or radius model changes (:func:`pose`).

    Arrays (C, M, ...) for C clips and M decisions, (M, ...) where the same for every clip;
    the fields of :class:`Loop` of the same names.
    """

    t_next: FloatArray
    x_plan: FloatArray
    target: FloatArray
    heading: FloatArray
    cos: FloatArray
    sin: FloatArray
    setpoint: FloatArray
    camera_position: FloatArray
    look: FloatArray
    x_rule: FloatArray | None = None


def place(
    p_pred: FloatArray,
    heading: FloatArray,
    uav_errors: FloatArray,
    motion: Motion,
    coverage: float,
    config: SimulationConfig,
) -> Loop:
    """Fly to the motion's planned position in the predicted TCS and zoom to the shot's f_s:
    :func:`with_lens` of :func:`pose` (see both)."""
    return with_lens(pose(p_pred, heading, uav_errors, motion, config), coverage, config)


def pose(
    p_pred: FloatArray,
    heading: FloatArray,
    uav_errors: FloatArray,
    motion: Motion,
    config: SimulationConfig,
    *,
    subject: FloatArray | None = None,
    subject_fix: FloatArray | None = None,
    gimbal: GimbalAngles | None = None,
) -> Pose:
    """Fly to the motion's planned position in the predicted TCS (origin ``p_pred`` (C, M, 3),
    ``heading`` (C, M)), look at ``p_pred``; the UAV's own error ``uav_errors`` (C, N, 3)
    displaces the camera.

    With ``config.dynamics`` other than ``"teleport"`` the UAV flies the commanded positions
    within its limits (:func:`uavcine.loop.dynamics.fly`; it enters the clip at the first one,
    moving with the predicted target's mean velocity over the first second) and the gimbal
    turns from where the UAV is towards ``p_pred`` within its pan and tilt rates
    (:func:`uavcine.loop.dynamics.point_gimbal`): ``camera_position`` = flown - error and
    ``look`` is per clip (C, M, 3, 3). The lens and the rule stay set for the planned position
    (x_plan, :func:`with_lens`): what the lag costs shows in the ground truth."""
    n = uav_errors.shape[1]
    t_next = np.arange(3, n) / config.fps
    x_plan = motion.position(t_next)  # (M, 3)
    # The TCS differs from WCS by a yaw only: rotate with its cosine and sine (cheaper than
    # (C, M, 3, 3) matrix products, and the same numbers).
    c, sn = np.cos(heading), np.sin(heading)
    commanded = p_pred + wcs_from_tcs_yaw(x_plan, c, sn)
    limits = dynamics(config.dynamics)
    rule_noise = config.uav_noise == "rule"
    if config.aim == "visual":
        flown = commanded if limits.teleports else _flown(commanded, p_pred, config, limits)
        camera = flown if rule_noise else flown - uav_errors[:, 3:]
        if gimbal is None:
            if subject is None or subject.shape != p_pred.shape:
                raise ValueError("aim 'visual' needs the true subject positions (C, M, 3)")
            pan, tilt = servo_gimbal(
                camera, subject, flown, p_pred, config.fps, Servo.of(config, limits)
            )
        else:
            pan, tilt = gimbal
        look = gimbal_rotation(pan, tilt) @ np.swapaxes(tcs_from_wcs_rotation(heading), -1, -2)
    elif limits.teleports:
        flown = commanded
        look = look_at_rotation(-x_plan)  # cam_from_tcs, (M, 3, 3)
    else:
        flown = _flown(commanded, p_pred, config, limits)
        pan, tilt = point_gimbal(flown, p_pred, config.fps, limits)
        # cam_from_tcs = cam_from_wcs @ wcs_from_tcs, (C, M, 3, 3)
        look = gimbal_rotation(pan, tilt) @ np.swapaxes(tcs_from_wcs_rotation(heading), -1, -2)
    # uav_noise "rule" (the paper's literal reading): the camera is where it flew and the
    # receiver's error is only in what the rule is told, its measured x = x_plan + error.
    camera_position = flown if rule_noise else flown - uav_errors[:, 3:]
    x_rule = x_plan + tcs_from_wcs_yaw(uav_errors[:, 3:], c, sn) if rule_noise else None
    if config.aim == "visual":
        # The servo pointed the gimbal from where the UAV is, not from its setpoint: the rule
        # takes the camera where its receiver says it is (the setpoint only when it teleports),
        # and the subject where the box anchors it (visual_anchor).
        fix = flown + uav_errors[:, 3:] if rule_noise else flown
        shift = visual_anchor(fix, camera_position, subject, subject_fix)
        x_rule = tcs_from_wcs_yaw(fix - shift - p_pred, c, sn)
    return Pose(
        t_next=t_next,
        x_plan=x_plan,
        target=p_pred,
        heading=heading,
        cos=c,
        sin=sn,
        setpoint=commanded,
        camera_position=camera_position,
        look=look,
        x_rule=x_rule,
    )


def visual_anchor(
    fix: FloatArray,
    camera: FloatArray,
    subject: FloatArray | None,
    subject_fix: FloatArray | None,
) -> FloatArray:
    """The visual anchor's shift delta_t (C, M, 3) [m, WCS] of the GNSS prediction p^_{t+1}
    (docs/model.md, "The rule for a servoed camera"): the box at t gives the subject's direction
    exactly, GNSS only its range, so the subject at t is put on the box's ray from the UAV's fix
    at the range of its GNSS fix p~_t (``subject_fix``, the judged frames' previous ones),
    a_t = fix_t + ray_t |p~_t - fix_t|, and the prediction p^_{t+1} = p~_t + v^_t / F moves by
    delta_t = a_t - p~_t. The box is the subject's true image (the rule is judged given the
    tracker held at t): ray_t = the direction from the true camera to the true subject
    (``subject``, the judged frames' true positions). A clip's first decision has no frame t
    in the loop: delta = 0 there. Zeros without a subject."""
    shift = np.zeros_like(fix)
    if subject is None or subject_fix is None or fix.shape[1] < 2:
        return shift
    ray = subject[:, :-1] - camera[:, :-1]
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    now = subject_fix[:, 1:]
    rng = np.linalg.norm(now - fix[:, :-1], axis=-1, keepdims=True)
    shift[:, 1:] = fix[:, :-1] + ray * rng - now
    return shift


def _flown(
    commanded: FloatArray, p_pred: FloatArray, config: SimulationConfig, limits: UavLimits
) -> FloatArray:
    """:func:`uavcine.loop.dynamics.fly` of the setpoints, entering the clip at the first one
    with the predicted target's mean velocity over the first second."""
    # Fewer frames in a short clip. A clip of one decision has no displacement to measure, and
    # needs none: the UAV starts at its first setpoint and v0 only shapes the frames after it.
    w = min(p_pred.shape[1] - 1, round(config.fps))
    v0 = (p_pred[:, w] - p_pred[:, 0]) * (config.fps / w) if w > 0 else None
    return fly(commanded, config.fps, limits, v0=v0)


def aimed_at(at: Pose, target: FloatArray) -> Pose:
    """The same camera, looking at ``target`` (1, M, 3) instead [m, WCS]: the TCS moves its origin
    there (same heading), so x_plan = camera - target in its axes and the look-at gimbal points
    at it; the camera does not move. A replay's camera is where the log says the drone was and
    looks at the estimator's own prediction (:func:`uavcine.loop.loop_state.estimate_loop`,
    ``aim="estimate"``). One clip, a teleporting camera without receiver error: the setpoint is
    the camera."""
    if target.shape[0] != 1 or at.target.shape != target.shape or at.look.ndim != 3:
        raise ValueError(
            f"aimed_at needs one clip of a teleporting camera: target {target.shape}, "
            f"pose {at.target.shape}"
        )
    x_plan = tcs_from_wcs_yaw(at.camera_position - target, at.cos, at.sin)[0]
    return replace(
        at,
        x_plan=x_plan,
        target=target,
        setpoint=at.camera_position,
        look=look_at_rotation(-x_plan),
    )


def pitched_to(at: Pose, pitch: FloatArray) -> Pose:
    """The same teleporting camera with its optical axis at the elevation ``pitch`` (M,) [rad, up
    positive; NaN: keep the look-at] in the azimuth of its aim: a replay's logged gimbal pitch
    (:mod:`uavcine.postflight.replay_pointing`), whose yaw is often in the vehicle's frame and is
    not used. The images of the subject (the tracker's box at t, P(failure)'s mean) then sit
    where that camera saw them."""
    if at.look.ndim != 3 or np.shape(pitch) != at.x_plan.shape[:1]:
        raise ValueError(
            f"pitched_to needs a teleporting camera and (M,) pitches: {np.shape(pitch)}"
        )
    o = -at.x_plan
    h = np.hypot(o[:, 0], o[:, 1])
    has = np.isfinite(pitch) & (h > 0)
    p = np.where(has, pitch, 0.0)
    scale = np.cos(p) / np.where(has, h, 1.0)
    axis = np.column_stack([o[:, 0] * scale, o[:, 1] * scale, np.sin(p)])
    look = np.where(has[:, None, None], look_at_rotation(np.where(has[:, None], axis, o)), at.look)
    return replace(at, look=look)


def with_lens(at: Pose, coverage: FloatArray | float, config: SimulationConfig) -> Loop:
    """The loop at ``at`` with the shot's lens: f_s for ``coverage`` at the planned distance
    (a dolly zoom where the distance varies) clamped to the zoom range, the coverage achieved
    and the radius model's R_max for it.

    ``coverage`` is a float or an array that broadcasts against (C, M): e.g. (K, M) for K
    shots of a single clip (C = 1), the K rows taking the clip axis of the result, or
    (K, 1, 1) for K shots of C clips, results (K, C, M).
    """
    cam = config.camera
    distance = np.linalg.norm(at.x_plan, axis=-1)
    radius = config.target_radius
    exact = config.exact_focal
    f_s = focal_length_for_coverage(coverage, distance, radius, camera=cam, exact=exact)
    f_used = np.clip(f_s, cam.focal_min, cam.focal_max)
    achieved = coverage_for_focal_length(f_used, distance, radius, camera=cam, exact=exact)
    shape = np.broadcast_shapes(at.heading.shape, np.shape(f_s))
    roi = np.broadcast_to(achieved * cam.height_px / 2.0, shape)
    r_max = np.broadcast_to(config.r_max(roi, cam.height_px), shape)
    focal = np.broadcast_to(f_used, shape)
    return Loop(
        **{f.name: getattr(at, f.name) for f in fields(Pose)},
        focal=focal,
        zoom_clamped=np.broadcast_to(f_used != f_s, shape),
        roi_radius=roi,
        r_max=r_max,
        box=np.zeros((*shape, 2)),
    )


def with_tracker_state(loop: Loop, true_next: FloatArray, config: SimulationConfig) -> Loop:
    """The loop with the tracker's box at frame t, for the tracker-aware rule (else unchanged).

    The box sits on the true target's image at t (the tracker held until then: the rule asks
    whether it holds at t + 1), relative to the principal point, o_t [px]. A zoom between the
    frames does not move it: an OpenCV tracker searches at o_t in pixels whatever the focal
    length (:mod:`uavcine.experiments.zoom_step`). A clip's first decision has no frame t in the
    loop: o_t = 0 there (the tracker starts on the centre). A tracker model's reach is cut by the
    distance from the box to the nearest frame border.

    Parameters
    ----------
    loop : Loop
        From :func:`place`.
    true_next : ndarray, shape (C, M, 3)
        The true target positions at the judged frames t + 1, WCS [m].
    config : SimulationConfig
        ``rule``, camera and radius model.
    """
    if config.rule != "tracker":
        return loop
    u, v, front = image_px(loop, true_next, config)
    seen = np.where(front[..., None], np.stack([u, v], axis=-1), np.inf)  # (C, M, 2)
    box = np.zeros(seen.shape)
    box[..., 1:, :] = seen[..., :-1, :]  # the M axis, whatever leads it
    cam = config.camera
    r_max = rule_radius(
        config.r_max, loop.roi_radius, cam.width_px, cam.height_px, rule="tracker", box_px=box
    )
    return replace(loop, box=box, r_max=r_max)


def image_offsets(loop: Loop, target_next: FloatArray, config: SimulationConfig) -> FloatArray:
    """The ground truth's image distance [px], (C, M): between the images of ``target_next``
    (C, M, 3) and of the predicted position the gimbal was pointed at, both seen by the camera
    actually used (the paper: "compare the 2D projection of the estimated 3D target position"
    with the actual one). +inf when either is at or behind the camera.

    With the UAV where it was commanded the predicted position is the image centre. A UAV
    position error shifts both images alike, so a steady receiver offset is not counted as
    tracker drift (it moves the whole view, which the tracker follows).

    With the tracker-aware rule, the displacement from the tracker's box at t instead
    (:func:`with_tracker_state`): |image of ``target_next`` - box| in the pixels of frame t + 1.
    With ``aim: visual`` and the paper's rule, the distance from the image centre (the gimbal
    is not on the prediction).
    """
    ut, vt, front_t = image_px(loop, target_next, config)
    if config.rule == "tracker":
        jump: FloatArray = np.where(
            front_t, np.hypot(ut - loop.box[..., 0], vt - loop.box[..., 1]), np.inf
        )
        return jump
    if config.aim == "visual":  # the paper's rule about the image centre, where nothing aims
        centre: FloatArray = np.where(front_t, np.hypot(ut, vt), np.inf)
        return centre
    up, vp, front_p = image_px(loop, loop.target, config)
    out: FloatArray = np.where(front_t & front_p, np.hypot(ut - up, vt - vp), np.inf)
    return out


def image_px(
    loop: Loop, points: FloatArray, config: SimulationConfig
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Image coordinates relative to the principal point [px] (Eqs 7-9) of points (C, M, 3),
    and whether each is in front of the camera."""
    sx, sy = config.camera.pixel_size
    rel = tcs_from_wcs_yaw(points - loop.camera_position, loop.cos, loop.sin)
    if loop.look.ndim == 3:  # shared by the clips
        pc = np.einsum("mij,cmj->cmi", loop.look, rel)
    else:  # per clip (dynamics): a stacked matmul is several times faster than einsum here
        pc = np.matmul(loop.look, rel[..., None])[..., 0]
    depth = pc[..., 2]
    front = depth > 0
    scale = loop.focal / np.where(front, depth, 1.0)
    return scale * pc[..., 0] / sx, scale * pc[..., 1] / sy, front


def headings(measured: FloatArray, config: SimulationConfig) -> FloatArray:
    """TCS heading at the decision frames t = 2 .. N-2, (C, M) [rad].

    The course over the ground is estimated from the noisy positions over the last
    ``heading_window_s``: psi_t = atan2 of p~_t - p~_{t-W} (W frames, fewer at a clip's start).
    W = 1 frame is the paper's literal reading (the same one-step velocity as the prediction);
    at sigma = 0.25 m and 30 fps that velocity has ~10 m/s of noise per axis, more than a
    cyclist's speed, and the UAV's planned position would jump around the target every frame.
    """
    fps = config.fps
    n = measured.shape[1]
    w = max(1, round(config.heading_window_s * fps))
    t = np.arange(n)
    start = np.maximum(t - w, 0)
    span = np.maximum(t - start, 1) / fps
    v = (measured - measured[:, start]) / span[:, None]
    return headings_from_velocities(v, min_speed=config.min_heading_speed)[:, 2:-1]


def loop_f_max(loop: Loop, q_tcs: FloatArray, config: SimulationConfig) -> FloatArray:
    """The rule's f_max (:func:`uavcine.model.feasibility.rule_f_max`: Eq (1), or the
    tracker-aware rule's exact limit with the box o_t) at the planned position for deviations
    ``q_tcs`` (C, M, 3) [m/s] in TCS axes."""
    return rule_f_max(
        config.rule,
        loop.x_plan if loop.x_rule is None else loop.x_rule,
        q_tcs,
        loop.r_max,
        fps=config.fps,
        pixel_size=config.camera.pixel_size,
        box_px=loop.box if config.rule == "tracker" else None,
        # The servoed gimbal's attitude at t + 1 is known at t (the latency is >= 1 frame).
        look=loop.look if config.aim == "visual" else None,
    )


def failure_labels(
    loop: Loop, f_max: FloatArray, offset_px: FloatArray
) -> tuple[np.ndarray, np.ndarray]:
    """(predicted failure, ground-truth failure), bool (C, M): the rule's verdict on the focal
    length used (:func:`uavcine.model.feasibility.judge`), and the offset beyond R_max."""
    tracker_ok, _ = judge(loop.focal, f_max, -np.inf, np.inf)
    return ~tracker_ok, offset_px > loop.r_max


def tcs_from_wcs_yaw(v: FloatArray, c: FloatArray, s: FloatArray) -> FloatArray:
    """Yaw a WCS vector (C, M, 3) into TCS axes; c, s = cos, sin of the heading (C, M)."""
    out = np.empty(np.broadcast_shapes(v.shape, (*c.shape, 3)))
    out[..., 0] = c * v[..., 0] + s * v[..., 1]
    out[..., 1] = c * v[..., 1] - s * v[..., 0]
    out[..., 2] = v[..., 2]
    return out


def wcs_from_tcs_yaw(v: FloatArray, c: FloatArray, s: FloatArray) -> FloatArray:
    """The inverse yaw of :func:`tcs_from_wcs_yaw`."""
    return tcs_from_wcs_yaw(v, c, -s)

"""One cell of the tracker ground truth: a tracker run through the rendered views of a closed loop.

:func:`track_cell` takes a closed loop already run (:class:`uavcine.loop.simulation.
ClosedLoopResult`: the camera the loop actually used, position, gimbal rotation and focal length,
at every judged frame t + 1), renders each judged frame of each clip with that camera and the true
target (:class:`uavcine.vision.Renderer`, or the 3D scene's: ``--scene``), and runs a tracker
through the rendered clip
(:func:`track_clip`). Its per-frame failure (the rules of :mod:`uavcine.vision.tracking`: lost
flag, IoU < 0.3, centre error above the ROI radius, target out of the frame) is the ground truth
of :mod:`uavcine.experiments.tracker_eval` and of the sweeps' ``tracker`` cells.

Why consecutive frames, and what the tracker sees
-------------------------------------------------
In the geometric protocol each frame is judged on its own: the gimbal re-centres on the
prediction p^_{t+1} every frame, and the target's distance from the image centre is compared with
R_max, as if the tracker searched around the image centre. A tracker searches around *its last
box*, i.e. where the target was in frame t, which is itself off-centre by frame t's prediction
error. So the tracker must follow the frame-to-frame displacement of the target's image,
offset_{t+1} - offset_t (the camera's re-centring moves the target in the image between frames),
not offset_{t+1}. With white noise the two differ in size: the ULM prediction error is
e_{t+1} = 2 z_t - z_{t-1} - z_{t+1} (variance 6 sigma^2 per axis) and the camera's own error adds
sigma^2, while the displacement e_{t+1} - e_t = z_{t-2} - 3 z_{t-1} + 3 z_t - z_{t+1} has variance
20 sigma^2, plus 2 sigma^2 from the camera: a frame-to-frame jump about sqrt(22 / 7) = 1.8 times
the geometric offset. The ``agreement`` block therefore also reports a *jump* ground truth (the
true ROI centre moved by more than R_max since the previous frame), which is what the paper's
R_max would have to bound for the tracker.

Re-initialisation
-----------------
Frame 0 of each clip (t + 1 = 3, the first judged frame) initialises the tracker from the true ROI
and is not judged, neither for the tracker nor for the rule. After a failure at frame n the
tracker is re-initialised from the true ROI, as a real system would re-detect
(:mod:`uavcine.vision.tracking`). Where: ``reinit="same"`` (default) re-initialises on frame n
itself, the frame whose failure was just detected, so that frame n + 1 is tracked from a box on
the target and judged: every frame after the first is judged, each judgement meaning "the tracker
held the target from t to t + 1 given it was on it at t", the tracker counterpart of the geometric
protocol's per-frame judgement. ``reinit="next"`` is :func:`uavcine.vision.run_tracker`'s
protocol (re-initialise on frame n + 1, which is then not judged); the frames it leaves unjudged
(up to one per failure) are left out of every score, for the rule and for the agreement alike.
A target out of the frame (or an OpenCV refusal of the box) is a judged failure; the tracker
waits for the target to be visible again and re-initialises there (not judged).

Scene. The target is the sphere of R_t at its true position; its checker turns with its true
heading. The ground plane is put R_t below the target at every frame (the whole scene is shifted
vertically by the target's altitude minus R_t, which changes neither the camera's view of the
target nor the ROI): a flat ground under a road whose altitude varies, so that the recorded tracks'
hills never bury the target or the UAV.

Render size. The render is the camera's sensor downscaled
(:func:`uavcine.vision.render_pixel_size`); R_max [px of the sensor] is scaled by the width ratio
for the drawn circle and the jump ground truth. Trackers run at the render's resolution, so their
costs and their fixed-pixel parameters (MIL's 25 px search radius, KCF's half-resolution switch
above 6400 px^2) depend on it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from uavcine.experiments.metrics import Confusion
from uavcine.loop.simulation import ClosedLoopResult, SimulationConfig
from uavcine.model.geometry import headings_from_velocities, tcs_from_wcs_rotation
from uavcine.util.validation import FloatArray
from uavcine.vision.clip import ClipViews
from uavcine.vision.scenes import SceneRenderer
from uavcine.vision.trackers import Tracker, make_tracker
from uavcine.vision.tracking import DEFAULT_IOU_THRESHOLD, failure_mask

__all__ = [
    "REINIT_MODES",
    "BoolArray",
    "ClipTracker",
    "ClipTracking",
    "Reinit",
    "TrackedCell",
    "U8Image",
    "body_rotations",
    "clip_rois",
    "jump_failures",
    "render_clip",
    "track_cell",
    "track_clip",
]

BoolArray = NDArray[np.bool_]
U8Image = NDArray[np.uint8]
Reinit = Literal["same", "next"]

REINIT_MODES: tuple[str, ...] = ("same", "next")


# --------------------------------------------------------------------------------------------
# One clip
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False)
class ClipTracking:
    """A tracker's run over one rendered clip of M frames.

    Attributes
    ----------
    rois : ndarray, shape (M, 4)
        Tracked box (x, y, w, h) [px]; the true box on frames that only initialise (a judged
        frame keeps the box the tracker returned, even when it re-initialises there); NaN when
        untracked.
    reported_ok : ndarray of bool, shape (M,)
        The tracker's own flag (True on initialisation frames).
    failed : ndarray of bool, shape (M,)
        Tracker failure at the frame (module notes).
    judged : ndarray of bool, shape (M,)
        The frame carries a judgement (held or failed); False on initialisation frames that were
        not judged (the first frame, ``reinit="next"``'s re-initialisations, reappearances).
    initialised : ndarray of bool, shape (M,)
        The tracker was (re-)initialised from the true box on this frame.
    """

    rois: FloatArray
    reported_ok: BoolArray
    failed: BoolArray
    judged: BoolArray
    initialised: BoolArray


def track_clip(
    tracker: Tracker,
    frames: Iterable[U8Image],
    true_rois: FloatArray,
    visible: BoolArray,
    *,
    reinit: Reinit = "same",
    iou_threshold: float = DEFAULT_IOU_THRESHOLD,
) -> ClipTracking:
    """Run a tracker over consecutive frames, judging each frame and re-initialising after failures.

    Parameters
    ----------
    tracker : Tracker
        Re-initialised (a fresh OpenCV object) on the first visible frame and after failures.
    frames : iterable of ndarray, each of shape (H, W, 3), uint8
        BGR frames, M of them, consumed once in order (a generator renders lazily).
    true_rois : ndarray, shape (M, 4)
        True boxes (x, y, w, h) [px] clipped to the image (:func:`clip_rois`); NaN where not
        visible.
    visible : ndarray of bool, shape (M,)
        The target is in the frame.
    reinit : {"same", "next"}
        Where to re-initialise after a failure at frame n: on frame n (the next frame is judged) or
        on frame n + 1 (not judged), see the module notes.
    iou_threshold : float
        IoU below which a box is lost (:func:`uavcine.vision.failure_mask`).

    Returns
    -------
    ClipTracking
    """
    truth = np.asarray(true_rois, dtype=np.float64)
    seen = np.asarray(visible, dtype=bool) & np.isfinite(truth).all(axis=-1)
    run = ClipTracker(tracker, truth.shape[0], reinit=reinit, iou_threshold=iou_threshold)
    for i, frame in enumerate(frames):
        if i >= run.frames:
            raise ValueError(f"'frames' has more than the {run.frames} frames of 'true_rois'")
        run.step(frame, truth[i], bool(seen[i]))
    return run.result()


class ClipTracker:
    """:func:`track_clip` one frame at a time (:meth:`step`), for a loop whose next camera
    depends on the tracker's box (the servoed gimbal, :mod:`uavcine.experiments.tracker_servo`):
    the same judgement and re-initialisation, frame by frame.

    Parameters
    ----------
    tracker : Tracker
        As for :func:`track_clip`.
    frames : int
        M, the clip's frames.
    reinit, iou_threshold
        As for :func:`track_clip`.
    """

    def __init__(
        self,
        tracker: Tracker,
        frames: int,
        *,
        reinit: Reinit = "same",
        iou_threshold: float = DEFAULT_IOU_THRESHOLD,
    ) -> None:
        if reinit not in REINIT_MODES:
            raise ValueError(f"'reinit' must be one of {', '.join(REINIT_MODES)}: {reinit!r}")
        self.frames = frames
        self._tracker = tracker
        self._reinit = reinit
        self._iou = iou_threshold
        self.rois = np.full((frames, 4), np.nan)
        self.reported = np.zeros(frames, dtype=bool)
        self.failed = np.zeros(frames, dtype=bool)
        self.judged = np.zeros(frames, dtype=bool)
        self.initialised = np.zeros(frames, dtype=bool)
        self._tracking = False
        self._count = 0

    def _start(self, i: int, frame: U8Image, truth: FloatArray) -> bool:
        try:
            self._tracker.init(frame, truth)
        except ValueError:
            return False  # OpenCV refused the box (too small, off the image)
        self.initialised[i] = True
        if not self.judged[i]:  # a judged frame keeps the box the tracker returned on it
            self.rois[i], self.reported[i] = truth, True
        return True

    def step(self, frame: U8Image, truth: FloatArray, seen: bool) -> FloatArray | None:
        """Track the next frame, its true box ``truth`` (4,) [px] (clipped, :func:`clip_rois`)
        and whether the target is in it; the box the tracker holds after the frame (the true
        one where it re-initialised there), or None when it holds none."""
        i = self._count
        self._count += 1
        seen = seen and bool(np.isfinite(truth).all())
        if not self._tracking:
            if seen and self._start(i, frame, truth):
                self._tracking = True
                return truth
            # Nothing to track with (target out of the frame, box refused): the shot is lost.
            self.failed[i] = self.judged[i] = True
            return None
        ok, box = self._tracker.update(frame)
        self.rois[i], self.reported[i], self.judged[i] = box, ok, True
        lost = not seen or bool(failure_mask(self.rois[i], truth, ok, iou_threshold=self._iou))
        if not lost:
            return self.rois[i]
        self.failed[i], self._tracking = True, False
        if self._reinit == "same" and seen:
            # Re-detect on the failing frame itself: frame i + 1 is then tracked from a box on
            # the target, as every geometric judgement assumes.
            self._tracking = self._start(i, frame, truth)
            if self._tracking:
                return truth
        return None

    def result(self) -> ClipTracking:
        """The clip's run (every frame stepped)."""
        if self._count != self.frames:
            raise ValueError(f"'frames' has {self._count} frames, 'true_rois' {self.frames}")
        # A clip's first frame only initialises (never judged), even when the target is visible.
        return ClipTracking(self.rois, self.reported, self.failed, self.judged, self.initialised)


def clip_rois(roi: FloatArray, visible: BoolArray, image_size_px: tuple[int, int]) -> FloatArray:
    """ROIs intersected with the image [-0.5, W - 0.5] x [-0.5, H - 0.5]; NaN where not visible.

    Parameters
    ----------
    roi : ndarray, shape (..., 4)
        Unclipped boxes (x, y, w, h) [px] (:func:`uavcine.vision.sphere_roi_px`).
    visible : ndarray of bool, shape (...)
        Where the box overlaps the image.
    image_size_px : (int, int)
        (W, H) [px].

    Returns
    -------
    ndarray, shape (..., 4)
        What :attr:`uavcine.vision.RenderedFrame.roi_clipped` gives frame by frame.

    Examples
    --------
    >>> clip_rois(np.array([[-10.0, 5, 30, 20]]), np.array([True]), (640, 360)).tolist()
    [[0.0, 5.0, 20.0, 20.0]]
    """
    w, h = image_size_px
    x0 = np.maximum(roi[..., 0], 0.0)
    y0 = np.maximum(roi[..., 1], 0.0)
    x1 = np.minimum(roi[..., 0] + roi[..., 2], float(w))
    y1 = np.minimum(roi[..., 1] + roi[..., 3], float(h))
    out = np.stack([x0, y0, x1 - x0, y1 - y0], axis=-1)
    result: FloatArray = np.where(np.asarray(visible)[..., None], out, np.nan)
    return result


# --------------------------------------------------------------------------------------------
# One cell: every clip of one closed loop
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False)
class TrackedCell:
    """A tracker's run over each of the C clips (M judged frames) of one closed loop.

    Attributes
    ----------
    loop : ClosedLoopResult
        The closed loop the views were rendered from (its cameras).
    true_roi_px : ndarray, shape (C, M, 4)
        True ROI in the render, clipped to the image; NaN where not visible.
    visible : ndarray of bool, shape (C, M)
        Target in the frame.
    tracked_roi_px : ndarray, shape (C, M, 4)
        The tracker's box (NaN when untracked).
    failure : ndarray of bool, shape (C, M)
        The tracker ground truth.
    judged : ndarray of bool, shape (C, M)
        Frames with a judgement; only these are scored.
    r_max_render_px : ndarray, shape (C, M)
        R_max in render pixels (the sensor's R_max times the width ratio).
    jump_failure : ndarray of bool, shape (C, M)
        The true ROI centre moved by more than R_max since the previous frame, or the target is
        not visible (module notes); False at frame 0.
    """

    loop: ClosedLoopResult
    true_roi_px: FloatArray
    visible: BoolArray
    tracked_roi_px: FloatArray
    failure: BoolArray
    judged: BoolArray
    r_max_render_px: FloatArray
    jump_failure: BoolArray

    def judged_pair(self, predicted: BoolArray, actual: BoolArray) -> Confusion:
        """Confusion of two (C, M) label arrays over the judged frames."""
        return Confusion.from_arrays(predicted[self.judged], actual[self.judged])


def jump_failures(truth: FloatArray, r_max: FloatArray) -> BoolArray:
    """The jump ground truth (C, M) (module notes): the true ROI's centre (``truth`` (C, M, 4)
    [render px], NaN where unseen) moved by more than ``r_max`` (C, M) [render px] since the
    previous frame, or the target (or its previous image) is unseen; False at frame 0."""
    centre = truth[..., :2] + truth[..., 2:] / 2
    jump = np.linalg.norm(np.diff(centre, axis=1), axis=-1)  # (C, M - 1), NaN if either unseen
    out = np.zeros(truth.shape[:2], dtype=bool)
    # NaN compares False: a frame whose target (or previous target) is unseen counts as a jump.
    out[:, 1:] = ~(jump <= r_max[:, 1:])
    return out


def body_rotations(positions: FloatArray, fps: float) -> FloatArray:
    """The target body's rotation (its true heading) at the judged frames 3..N-1, (C, M, 3, 3),
    from true positions (C, N, 3) [m] at ``fps`` [Hz]."""
    v = np.diff(positions, axis=1) * fps  # v[:, k]: from frame k to k + 1
    try:
        heading = headings_from_velocities(v, min_speed=0.5)[:, 2:]  # into frames 3 .. N-1
    except ValueError:  # a clip that never moves: any fixed body orientation will do
        heading = np.zeros((positions.shape[0], positions.shape[1] - 3))
    return tcs_from_wcs_rotation(heading)


def _views(
    loop: ClosedLoopResult, clip: int, target: FloatArray, body: FloatArray, fps: float
) -> ClipViews:
    """One clip's views: the loop's cameras, the true target (M, 3) and its body (M, 3, 3)."""
    return ClipViews(
        loop.camera_position[clip], loop.cam_from_wcs[clip], loop.focal_length[clip], target,
        body, fps,
    )  # fmt: skip


def render_clip(
    renderer: SceneRenderer,
    loop: ClosedLoopResult,
    clip: int,
    true_positions: FloatArray,
    sim: SimulationConfig,
) -> Iterator[U8Image]:
    """Render one clip of a closed loop as the tracker saw it, lazily: M BGR frames (H, W, 3).

    Parameters
    ----------
    renderer : SceneRenderer
        The renderer (its ``camera`` should be ``sim.camera``).
    loop : ClosedLoopResult
        The closed loop (its cameras at the judged frames).
    clip : int
        Which clip of the loop.
    true_positions : ndarray, shape (N, 3)
        The clip's true target positions [m].
    sim : SimulationConfig
        The loop's configuration (frame rate, R_t).
    """
    body = body_rotations(true_positions[None], sim.fps)[0]
    views = _views(loop, clip, true_positions[3:], body, sim.fps)
    return iter(renderer.clip_frames(views, sim.target_radius))


def track_cell(
    tracker: str,
    loop: ClosedLoopResult,
    true_positions: FloatArray,
    sim: SimulationConfig,
    *,
    renderer: SceneRenderer,
    reinit: Reinit = "same",
    on_clip: Callable[[], None] | None = None,
) -> TrackedCell:
    """Run a tracker over each clip of a closed loop, rendered with the loop's cameras.

    The loop is not run again: pass the one whose scores the tracker's failures will judge
    (:func:`uavcine.loop.simulation.simulate_variants`' ``base``, or an estimator's ``result``
    from :func:`uavcine.loop.simulation.simulate_estimators`).

    Parameters
    ----------
    tracker : str
        Tracker name (:data:`uavcine.vision.TRACKER_NAMES`).
    loop : ClosedLoopResult
        The closed loop, arrays (C, M) for C clips and M = N - 3 judged frames.
    true_positions : ndarray, shape (C, N, 3)
        The clips' true target positions the loop filmed [m].
    sim : SimulationConfig
        The loop's configuration: frame rate, camera, R_t.
    renderer : SceneRenderer
        Renders the views (its ``camera`` should be ``sim.camera``).
    reinit : {"same", "next"}
        Re-initialisation after failures (module notes).
    on_clip : callable, optional
        Called after each clip.

    Returns
    -------
    TrackedCell
    """
    c_count, m_count = loop.focal_length.shape
    if true_positions.shape != (c_count, m_count + 3, 3):
        raise ValueError(
            f"'true_positions' must have shape (C, M + 3, 3) = {(c_count, m_count + 3, 3)} for "
            f"the loop's (C, M) = {(c_count, m_count)}: got {true_positions.shape}"
        )
    size = renderer.output_size_px
    cam = sim.camera
    target = true_positions[:, 3:]
    radius = sim.target_radius
    body = body_rotations(true_positions, sim.fps)
    views = [_views(loop, c, target[c], body[c], sim.fps) for c in range(c_count)]
    # Every ROI of a clip at once (the scene's exact silhouette boxes); rendering and tracking
    # are per frame by nature.
    rois = [renderer.clip_rois(v, radius) for v in views]
    roi = np.stack([r for r, _ in rois]).reshape(c_count, m_count, 4)
    visible = np.stack([v for _, v in rois]).reshape(c_count, m_count)
    truth = clip_rois(roi, visible, size)
    scale = size[0] / cam.width_px
    r_max = loop.r_max_px * scale
    jump_failure = jump_failures(truth, r_max)

    trk = make_tracker(tracker)
    tracked = np.full((c_count, m_count, 4), np.nan)
    failure = np.zeros((c_count, m_count), dtype=bool)
    judged = np.zeros((c_count, m_count), dtype=bool)
    for c in range(c_count):
        frames = iter(renderer.clip_frames(views[c], radius))
        run = track_clip(trk, frames, truth[c], visible[c], reinit=reinit)
        tracked[c], failure[c], judged[c] = run.rois, run.failed, run.judged
        if on_clip is not None:
            on_clip()
    return TrackedCell(
        loop=loop,
        true_roi_px=truth,
        visible=np.asarray(visible, dtype=bool),
        tracked_roi_px=tracked,
        failure=failure,
        judged=judged,
        r_max_render_px=r_max,
        jump_failure=jump_failure,
    )

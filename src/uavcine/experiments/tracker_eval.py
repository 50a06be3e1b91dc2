"""Tracker in the loop: score the rule f_s <= f_max against a real OpenCV tracker's failures.

:func:`run_tracker_evaluation` runs the protocol of
:func:`uavcine.experiments.evaluation.run_evaluation`
(same clips, same noise draws, same closed loop, same readings of q_t) but replaces the geometric
ground truth ("the target's projection at t + 1 lies farther than R_max from the image centre") by
what a tracker actually does: every judged frame t + 1 of a clip is rendered
(:class:`uavcine.vision.Renderer`) with the camera the loop actually used (position, gimbal
rotation, focal length) and the true target at that frame, and the tracker runs through the
rendered clip. Its per-frame failure (the rules of :mod:`uavcine.vision.tracking`: lost flag,
IoU < 0.3, centre error above the ROI radius, target out of the frame) is the ground truth.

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

Cost (``benchmarks/bench_tracker_eval.py``: CPU time per judged frame, render + track, 640x360,
one thread, LTS at sigma = 0.25 m, LS / MCU / CU): KCF 10 / 45 / 76 ms, CSRT 49 / 65 / 79 ms,
MOSSE 8 / 31 / 55 ms, MedianFlow 4 / 4 / 5 ms, MIL 65 / 55 / 47 ms. Tracking dominates (the
render is 2-5 ms) and grows with the box (KCF, CSRT and MOSSE correlate over windows 2-4 times
the ROI; MOSSE also pays 80-170 ms per re-initialisation at MCU/CU). A 6 x 3 grid costs
18 x (frames per clip) frames per clip: with :data:`RECOMMENDED_CLI_DEFAULTS` (5 clips of 10 s
with the shipped tracks) about 20 min for KCF, 29 CSRT, 14 MOSSE, 2 MedianFlow and 25 MIL on one
core; ``workers`` divides that by the number of free cores.

Determinism: KCF, CSRT, MOSSE and MedianFlow are deterministic: the same configuration gives the
same JSON whatever the number of workers (a test checks it for KCF). OpenCV's MIL draws its random
Haar features from a generator that carries over from one initialisation to the next within a
process (and that :func:`cv2.setRNGSeed` does not reset): a fresh process repeating the same
sequence reproduces its numbers, but they change with the order of the cells, hence with
``workers``.
"""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from numpy.typing import NDArray

from uavcine.experiments.evaluation import EvaluationConfig, EvaluationResult
from uavcine.experiments.metrics import Confusion
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import (
    GROUND_TRUTHS,
    Q_ESTIMATORS,
    SimulationConfig,
    Variants,
    simulate_variants,
)
from uavcine.model.geometry import headings_from_velocities, tcs_from_wcs_rotation
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.util.io import atomic_path
from uavcine.util.validation import FloatArray
from uavcine.vision.render import Renderer, render_pixel_size, sphere_roi_px
from uavcine.vision.trackers import Tracker, make_tracker
from uavcine.vision.tracking import DEFAULT_IOU_THRESHOLD, failure_mask

__all__ = [
    "RECOMMENDED_CLI_DEFAULTS",
    "REINIT_MODES",
    "TRACKER_GROUND_TRUTH",
    "VIDEO_SUFFIXES",
    "CellJob",
    "ClipTracking",
    "TrackedCell",
    "TrackerEvaluationResult",
    "TrackerRunDefaults",
    "agreement_row",
    "annotate_frame",
    "annotated_frames",
    "clip_rois",
    "print_agreement",
    "run_cell_jobs",
    "run_tracker_evaluation",
    "track_cell",
    "track_clip",
    "write_video",
]

BoolArray = NDArray[np.bool_]
U8Image = NDArray[np.uint8]
Reinit = Literal["same", "next"]
Cell = tuple[ShotType, MotionType]

#: Name of the tracker ground truth in ``cells`` keys, ``variants`` and ``params``.
TRACKER_GROUND_TRUTH = "tracker"
REINIT_MODES: tuple[str, ...] = ("same", "next")
VIDEO_SUFFIXES: tuple[str, ...] = (".mp4", ".gif")


@dataclass(frozen=True, slots=True)
class TrackerRunDefaults:
    """Defaults of ``uavcine evaluate --ground-truth tracker`` (module notes, "Cost").

    Attributes
    ----------
    synthetic : int
        Synthetic cyclists.
    clips_per_track : int
        Clips per shipped track file.
    duration_s : float
        Clip length [s].
    sweep : bool
        Run the noise sweep (each level re-renders and re-tracks the whole grid).
    """

    synthetic: int = 2
    clips_per_track: int = 1
    duration_s: float = 10.0
    sweep: bool = False


#: What the CLI should default to with a tracker ground truth: two synthetic cyclists and one clip
#: per shipped track file, 10 s each, no sweep: 5 clips, ~20 min for KCF on one core (module
#: notes, "Cost"; docs/trackers.md).
RECOMMENDED_CLI_DEFAULTS = TrackerRunDefaults()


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
    if reinit not in REINIT_MODES:
        raise ValueError(f"'reinit' must be one of {', '.join(REINIT_MODES)}: {reinit!r}")
    truth = np.asarray(true_rois, dtype=np.float64)
    seen = np.asarray(visible, dtype=bool) & np.isfinite(truth).all(axis=-1)
    m = truth.shape[0]
    rois = np.full((m, 4), np.nan)
    reported = np.zeros(m, dtype=bool)
    failed = np.zeros(m, dtype=bool)
    judged = np.zeros(m, dtype=bool)
    initialised = np.zeros(m, dtype=bool)

    def start(i: int, frame: U8Image) -> bool:
        try:
            tracker.init(frame, truth[i])
        except ValueError:
            return False  # OpenCV refused the box (too small, off the image)
        initialised[i] = True
        if not judged[i]:  # a judged frame keeps the box the tracker returned on it
            rois[i], reported[i] = truth[i], True
        return True

    tracking = False
    count = 0
    for i, frame in enumerate(frames):
        if i >= m:
            raise ValueError(f"'frames' has more than the {m} frames of 'true_rois'")
        count += 1
        if not tracking:
            if seen[i] and start(i, frame):
                tracking = True
            else:
                # Nothing to track with (target out of the frame, box refused): the shot is lost.
                failed[i] = judged[i] = True
            continue
        ok, box = tracker.update(frame)
        rois[i], reported[i], judged[i] = box, ok, True
        lost = not seen[i] or bool(failure_mask(rois[i], truth[i], ok, iou_threshold=iou_threshold))
        if lost:
            failed[i], tracking = True, False
            if reinit == "same" and seen[i]:
                # Re-detect on the failing frame itself: frame i + 1 is then tracked from a box on
                # the target, as every geometric judgement assumes.
                tracking = start(i, frame)
    if count != m:
        raise ValueError(f"'frames' has {count} frames, 'true_rois' {m}")
    # A clip's first frame only initialises (never judged), even when the target is visible.
    return ClipTracking(rois, reported, failed, judged, initialised)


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
# One (motion, shot, sigma) cell
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False)
class TrackedCell:
    """The closed loop of one cell and the tracker's run over each of its C clips (M frames).

    Attributes
    ----------
    variants : Variants
        The loop's geometry and the geometric labels of the readings (C, M).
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

    variants: Variants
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


def _body_rotations(positions: FloatArray, fps: float) -> FloatArray:
    """The target body's rotation (its true heading) at the judged frames 3..N-1, (C, M, 3, 3)."""
    v = np.diff(positions, axis=1) * fps  # v[:, k]: from frame k to k + 1
    try:
        heading = headings_from_velocities(v, min_speed=0.5)[:, 2:]  # into frames 3 .. N-1
    except ValueError:  # a clip that never moves: any fixed body orientation will do
        heading = np.zeros((positions.shape[0], positions.shape[1] - 3))
    return tcs_from_wcs_rotation(heading)


def _frames(
    renderer: Renderer,
    camera_position: FloatArray,
    cam_from_wcs: FloatArray,
    focal_length: FloatArray,
    target: FloatArray,
    body: FloatArray,
    radius: float,
) -> Iterator[U8Image]:
    """Render one clip's frames lazily: arrays (M, ...) of the clip."""
    for m in range(target.shape[0]):
        # The ground sits R_t below the target (module notes): shift the scene vertically.
        lift = np.array([0.0, 0.0, target[m, 2] - radius])
        frame = renderer.render(
            camera_position[m] - lift,
            cam_from_wcs[m],
            float(focal_length[m]),
            target[m] - lift,
            radius,
            target_body_from_wcs=body[m],
        )
        yield frame.image


def track_cell(
    tracker: str,
    true_positions: FloatArray,
    measured_positions: FloatArray,
    uav_errors: FloatArray,
    motion_type: MotionType,
    duration_s: float,
    shot: ShotType,
    sim: SimulationConfig,
    readings: Sequence[tuple[str, str]],
    *,
    renderer: Renderer,
    reinit: Reinit = "same",
    on_clip: Callable[[], None] | None = None,
) -> TrackedCell:
    """Run the closed loop of one cell and the tracker over each of its rendered clips.

    Parameters
    ----------
    tracker : str
        Tracker name (:data:`uavcine.vision.TRACKER_NAMES`).
    true_positions, measured_positions, uav_errors : ndarray, shape (C, N, 3)
        As for :func:`uavcine.loop.simulation.simulate_variants` [m].
    motion_type : MotionType
        The motion; its protocol parameters come from
        :func:`uavcine.loop.protocol.protocol_motion` with ``duration_s`` [s].
    shot : ShotType
        The shot type (its coverage).
    sim : SimulationConfig
        Frame rate, camera, R_t, R_max.
    readings : sequence of (str, str)
        Geometric readings (q_estimator, ground_truth) to label.
    renderer : Renderer
        Renders the views (its ``camera`` should be ``sim.camera``).
    reinit : {"same", "next"}
        Re-initialisation after failures (module notes).
    on_clip : callable, optional
        Called after each clip.

    Returns
    -------
    TrackedCell
    """
    variants = simulate_variants(
        true_positions,
        measured_positions,
        uav_errors,
        protocol_motion(motion_type, duration_s),
        shot.coverage,
        sim,
        readings,
    )
    loop = variants.base
    size = renderer.output_size_px
    cam = sim.camera
    pixel = render_pixel_size(cam.pixel_size, cam.image_size_px, size)
    rot = loop.cam_from_wcs
    target = true_positions[:, 3:]
    radius = sim.target_radius
    # Every ROI of every clip at once; rendering and tracking are per frame by nature.
    roi, visible = sphere_roi_px(
        target, radius, loop.camera_position, rot, loop.focal_length, pixel, size
    )
    truth = clip_rois(roi, visible, size)
    scale = size[0] / cam.width_px
    r_max = loop.r_max_px * scale
    centre = truth[..., :2] + truth[..., 2:] / 2
    jump = np.linalg.norm(np.diff(centre, axis=1), axis=-1)  # (C, M - 1), NaN if either unseen
    jump_failure = np.zeros(visible.shape, dtype=bool)
    # NaN compares False: a frame whose target (or previous target) is unseen counts as a jump.
    jump_failure[:, 1:] = ~(jump <= r_max[:, 1:])

    body = _body_rotations(true_positions, sim.fps)
    trk = make_tracker(tracker)
    c_count, m_count = visible.shape
    tracked = np.full((c_count, m_count, 4), np.nan)
    failure = np.zeros((c_count, m_count), dtype=bool)
    judged = np.zeros((c_count, m_count), dtype=bool)
    for c in range(c_count):
        frames = _frames(
            renderer, loop.camera_position[c], rot[c], loop.focal_length[c], target[c], body[c],
            radius,
        )  # fmt: skip
        run = track_clip(trk, frames, truth[c], visible[c], reinit=reinit)
        tracked[c], failure[c], judged[c] = run.rois, run.failed, run.judged
        if on_clip is not None:
            on_clip()
    return TrackedCell(
        variants=variants,
        true_roi_px=truth,
        visible=np.asarray(visible, dtype=bool),
        tracked_roi_px=tracked,
        failure=failure,
        judged=judged,
        r_max_render_px=r_max,
        jump_failure=jump_failure,
    )


# --------------------------------------------------------------------------------------------
# The result
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class TrackerEvaluationResult(EvaluationResult):
    """:class:`uavcine.experiments.evaluation.EvaluationResult` with a tracker's failures as the
    ground truth.

    ``cells[(q, "tracker")]`` score each q reading against the tracker; ``cells[(q, g)]`` for the
    geometric ground truths g are kept, on the same judged frames, for comparison (the
    ``variants`` of the JSON). :attr:`main` is ``(config.sim.q_estimator, "tracker")``; ``sweep``
    scores that reading against the tracker at each noise level.

    Attributes
    ----------
    tracker : str
        Tracker name.
    constructor : str
        The OpenCV constructor used (e.g. ``'cv2.TrackerKCF.create'``).
    render_size : (int, int)
        (W, H) of the rendered views [px].
    reinit : {"same", "next"}
        Re-initialisation protocol (module notes).
    agreement : dict
        ``agreement["geometric"][(shot, motion)]``: Confusion of the geometric ground truth
        (``config.sim.ground_truth``; "predicted") against the tracker's ("actual") over the judged
        frames; ``agreement["jump"]`` the same for the jump ground truth (module notes).
    unjudged : int
        Frames per run (all cells) that carry no judgement, the clips' first frames included.
    """

    tracker: str
    constructor: str
    render_size: tuple[int, int]
    reinit: str
    agreement: dict[str, dict[Cell, Confusion]]
    unjudged: int

    @property
    def main(self) -> dict[Cell, Confusion]:
        return self.cells[(self.config.sim.q_estimator, TRACKER_GROUND_TRUTH)]

    def agreement_json(self) -> dict[str, object]:
        """The ``agreement`` block: agreement rates and geometric-vs-tracker confusions."""
        cfg = self.config
        out: dict[str, object] = {
            "tracker": self.tracker,
            "geometric_ground_truth": cfg.sim.ground_truth,
            "unjudged_frames": self.unjudged,
        }
        for name, cells in self.agreement.items():
            out[name] = {
                "all": agreement_row(cells.values()),
                "by_shot": {
                    s.value: agreement_row(cells[(s, m)] for m in cfg.motions) for s in cfg.shots
                },
                "by_motion": {
                    m.value: agreement_row(cells[(s, m)] for s in cfg.shots) for m in cfg.motions
                },
            }
        return out

    def to_json(self) -> dict[str, object]:
        """The geometric run's document (same keys), with the tracker's parameters in ``params``
        and an ``agreement`` block."""
        doc = EvaluationResult.to_json(self)
        params = dict(doc["params"])  # type: ignore[call-overload]
        params["ground_truth"] = TRACKER_GROUND_TRUTH
        params["geometric_ground_truth"] = self.config.sim.ground_truth
        params["tracker"] = {
            "name": self.tracker,
            "constructor": self.constructor,
            "opencv": cv2.__version__,
            "render_size": list(self.render_size),
            "reinit": self.reinit,
            "iou_threshold": DEFAULT_IOU_THRESHOLD,
        }
        doc["params"] = params
        doc["agreement"] = self.agreement_json()
        return doc


def agreement_row(cells: Iterable[Confusion]) -> dict[str, float | int | None]:
    """Counts and rates of a group of ground-truth-vs-tracker confusions, JSON-ready.

    Parameters
    ----------
    cells : iterable of Confusion
        Confusions with the other ground truth as "predicted" and the tracker as "actual".

    Returns
    -------
    dict
        frames, agreement (fraction of frames on which both agree), kappa (Cohen's, None when
        undefined), both failure rates, and the four counts: both_fail, geometric_only,
        tracker_only, neither.
    """
    c = sum(cells, Confusion())
    n = c.tp + c.fp + c.tn + c.fn
    # Cohen's kappa: agreement beyond what the two failure rates alone would give.
    po = (c.tp + c.tn) / n if n else None
    pg, pt = ((c.tp + c.fp) / n, (c.tp + c.fn) / n) if n else (0.0, 0.0)
    pe = pg * pt + (1 - pg) * (1 - pt)
    kappa = None if po is None or pe >= 1 else (po - pe) / (1 - pe)
    return {
        "frames": n,
        "agreement": None if po is None else round(po, 6),
        "kappa": None if kappa is None else round(kappa, 6),
        "geometric_failure_rate": round(pg, 6),
        "tracker_failure_rate": round(pt, 6),
        "both_fail": c.tp,
        "geometric_only": c.fp,
        "tracker_only": c.fn,
        "neither": c.tn,
    }


# --------------------------------------------------------------------------------------------
# The protocol
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False)
class CellJob:
    """One cell to track (:func:`track_cell`'s arguments), picklable for worker processes.

    ``kind`` and ``sigma`` only label the job (e.g. "main" or "sweep" and the noise level [m]);
    the positions (C, N, 3) [m] already carry the noise.
    """

    kind: str
    sigma: float
    motion: MotionType
    shot: ShotType
    tracker: str
    true_positions: FloatArray
    measured_positions: FloatArray
    uav_errors: FloatArray
    duration_s: float
    sim: SimulationConfig
    readings: tuple[tuple[str, str], ...]
    reinit: Reinit

    @property
    def key(self) -> tuple[str, float, MotionType, ShotType]:
        return (self.kind, self.sigma, self.motion, self.shot)

    def run(self, renderer: Renderer, on_clip: Callable[[], None] | None = None) -> TrackedCell:
        return track_cell(
            self.tracker,
            self.true_positions,
            self.measured_positions,
            self.uav_errors,
            self.motion,
            self.duration_s,
            self.shot,
            self.sim,
            self.readings,
            renderer=renderer,
            reinit=self.reinit,
            on_clip=on_clip,
        )


_WORKER_RENDERER: Renderer | None = None


def _init_worker(sim: SimulationConfig, size: tuple[int, int]) -> None:
    global _WORKER_RENDERER
    cv2.setNumThreads(1)  # one process per core: no nested thread pools
    _WORKER_RENDERER = Renderer(sim.camera, size)


def _run_in_worker(job: CellJob) -> TrackedCell:
    if _WORKER_RENDERER is None:  # pragma: no cover - the initializer always ran
        raise RuntimeError("worker not initialised")
    return job.run(_WORKER_RENDERER)


def run_cell_jobs(
    jobs: Sequence[CellJob],
    *,
    render_size: tuple[int, int] = (640, 360),
    workers: int = 1,
    on_clip: Callable[[int], None] | None = None,
) -> list[TrackedCell]:
    """Track several cells, in this process or in ``workers`` processes, in the order given.

    Parameters
    ----------
    jobs : sequence of CellJob
        The cells; all with the same camera (``job.sim.camera``).
    render_size : (int, int)
        (W, H) of the renders [px].
    workers : int
        Processes (1: this process, clip by clip progress).
    on_clip : callable, optional
        ``on_clip(n)`` after n more clips are tracked.

    Returns
    -------
    list of TrackedCell
        One per job, in order.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"'workers' must be an integer >= 1: {workers!r}")
    if not jobs:
        return []
    sim = jobs[0].sim
    if workers == 1 or len(jobs) == 1:
        renderer = Renderer(sim.camera, render_size)
        tick = None if on_clip is None else (lambda: on_clip(1))
        return [j.run(renderer, tick) for j in jobs]
    out = []
    # Spawned, not forked: a fork after OpenCV's thread pool has run in this process can leave
    # the child holding a lock no thread will release (observed: workers idle forever).
    with ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_init_worker,
        initargs=(sim, render_size),
    ) as pool:
        futures = [pool.submit(_run_in_worker, j) for j in jobs]
        for j, fut in zip(jobs, futures, strict=True):
            out.append(fut.result())
            if on_clip is not None:
                on_clip(j.true_positions.shape[0])
    return out


def run_tracker_evaluation(
    config: EvaluationConfig,
    tracker: str,
    *,
    render_size: tuple[int, int] = (640, 360),
    video: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    reinit: Reinit = "same",
    workers: int = 1,
) -> TrackerEvaluationResult:
    """The protocol of :func:`uavcine.experiments.evaluation.run_evaluation` with a tracker as
    ground truth.

    Parameters
    ----------
    config : EvaluationConfig
        Grid, clips, noise, closed loop (``config.sim``) and noise sweep. Each sweep level
        re-renders and re-tracks the whole grid: pass ``sigma_sweep=()`` unless it is wanted.
    tracker : str
        Tracker name (:data:`uavcine.vision.TRACKER_NAMES`).
    render_size : (int, int)
        (W, H) of the rendered views [px].
    video : Path, optional
        Write the camera view of the first clip of the first motion x shot (main noise level), with
        the tracker's box, the true ROI and the R_max circle, to this ``.mp4`` or ``.gif``
        (:func:`write_video`; atomically, after the run).
    progress : callable, optional
        ``progress(done, total)``, counted in tracked clips (cells x clips).
    reinit : {"same", "next"}
        Re-initialisation after a failure (module notes).
    workers : int
        Processes over the cells (1: this process). The numbers do not depend on it (MIL aside).

    Returns
    -------
    TrackerEvaluationResult
        Prints with :func:`uavcine.report.tables.print_evaluation` (and :func:`print_agreement`);
        its ``to_json`` has the geometric run's keys plus ``agreement``.

    Raises
    ------
    ValueError
        Unknown tracker or reinit mode, bad render size or video suffix, workers < 1.
    RuntimeError
        The installed OpenCV lacks the tracker.
    """
    probe = make_tracker(tracker)  # fail fast on a bad name, before any rendering
    if reinit not in REINIT_MODES:
        raise ValueError(f"'reinit' must be one of {', '.join(REINIT_MODES)}: {reinit!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"'workers' must be an integer >= 1: {workers!r}")
    if video is not None:
        _video_suffix(video)
    renderer = Renderer(config.sim.camera, render_size)  # validates render_size
    size = renderer.output_size_px

    clips = config.clips()
    positions = np.stack([c.position for c in clips])
    z_target, z_uav, lag = config.noise(clips)
    sim = config.sim
    geometric = tuple((q, g) for q in Q_ESTIMATORS for g in GROUND_TRUTHS)
    main_geo = (sim.q_estimator, sim.ground_truth)

    def job(kind: str, sigma: float, m: MotionType, s: ShotType) -> CellJob:
        return CellJob(
            kind=kind,
            sigma=sigma,
            motion=m,
            shot=s,
            tracker=probe.name,
            true_positions=positions,
            measured_positions=positions + lag + sigma * z_target,
            uav_errors=sigma * z_uav,
            duration_s=config.duration_s,
            sim=sim,
            readings=geometric if kind == "main" else (main_geo,),
            reinit=reinit,
        )

    jobs = [
        j
        for m in config.motions
        for s in config.shots
        for j in (
            job("main", config.noise_sigma, m, s),
            *(job("sweep", sw, m, s) for sw in config.sigma_sweep),
        )
    ]
    total = len(jobs) * len(clips)
    done = 0

    def tick(n: int = 1) -> None:
        nonlocal done
        done += n
        if progress is not None:
            progress(done, total)

    results = {
        j.key: cell
        for j, cell in zip(
            jobs, run_cell_jobs(jobs, render_size=size, workers=workers, on_clip=tick), strict=True
        )
    }

    tracker_readings = tuple((q, TRACKER_GROUND_TRUTH) for q in Q_ESTIMATORS)
    cells: dict[tuple[str, str], dict[Cell, Confusion]] = {
        r: {} for r in (*geometric, *tracker_readings)
    }
    agreement: dict[str, dict[Cell, Confusion]] = {"geometric": {}, "jump": {}}
    sweep: dict[float, dict[Cell, Confusion]] = {sw: {} for sw in config.sigma_sweep}
    samples: dict[MotionType, dict[str, object]] = {}
    unjudged = 0
    for m in config.motions:
        for s in config.shots:
            cell = results[("main", config.noise_sigma, m, s)]
            labels = cell.variants.labels
            for q in Q_ESTIMATORS:
                # The rule's prediction depends on q only, not on the ground truth.
                predicted = labels[(q, sim.ground_truth)][0]
                cells[(q, TRACKER_GROUND_TRUTH)][(s, m)] = cell.judged_pair(predicted, cell.failure)
            for r in geometric:
                cells[r][(s, m)] = cell.judged_pair(*labels[r])
            agreement["geometric"][(s, m)] = cell.judged_pair(labels[main_geo][1], cell.failure)
            agreement["jump"][(s, m)] = cell.judged_pair(cell.jump_failure, cell.failure)
            unjudged += int(np.count_nonzero(~cell.judged))
            if s is config.shots[-1]:
                sample = cell.variants.sample(0, main_geo)
                sample["geometric_failure"] = sample["failure"]
                sample["failure"] = cell.failure[0]
                sample["judged"] = cell.judged[0]
                sample["target_position"] = positions[0, 3:]
                samples[m] = sample
            for sw in config.sigma_sweep:
                sc = results[("sweep", sw, m, s)]
                sweep[sw][(s, m)] = sc.judged_pair(sc.variants.labels[main_geo][0], sc.failure)

    if video is not None:
        first = results[("main", config.noise_sigma, config.motions[0], config.shots[0])]
        write_video(video, annotated_frames(renderer, first, positions[0], sim, 0), sim.fps)
    # Decisions per cell that can be judged: all but each clip's first (initialisation) frame.
    frames = int(positions.shape[0] * (positions.shape[1] - 4))
    return TrackerEvaluationResult(
        config=config,
        clips=tuple(c.name for c in clips),
        frames=frames,
        cells=cells,
        sweep=sweep,
        samples=samples,
        tracker=probe.name,
        constructor=probe.constructor,
        render_size=size,
        reinit=reinit,
        agreement=agreement,
        unjudged=unjudged,
    )


# --------------------------------------------------------------------------------------------
# Video
# --------------------------------------------------------------------------------------------

#: BGR colours of the overlay.
_TRUE_BGR = (255, 255, 255)
_HELD_BGR = (60, 220, 60)
_FAILED_BGR = (40, 40, 235)
_INIT_BGR = (235, 200, 40)
_RMAX_BGR = (230, 60, 230)


def _video_suffix(path: Path | str) -> str:
    suffix = Path(path).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(
            f"video {str(path)!r}: the name must end in {' or '.join(VIDEO_SUFFIXES)} "
            f"(got {suffix or 'no suffix'!r})"
        )
    return suffix


def _box_points(roi: FloatArray) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """Corner points of a box for cv2.rectangle with shift=4 (1/16 px), None for NaN."""
    if not np.isfinite(roi).all():
        return None
    x, y, w, h = (float(v) for v in roi)
    # Pixel i spans [i - 0.5, i + 0.5]: the box's edges are at x - 0.5 .. x + w - 0.5.
    p0 = (round((x - 0.5) * 16), round((y - 0.5) * 16))
    p1 = (round((x + w - 0.5) * 16), round((y + h - 0.5) * 16))
    return p0, p1


def annotate_frame(
    image: U8Image,
    *,
    tracked_roi: FloatArray,
    true_roi: FloatArray,
    r_max_px: float,
    status: str = "held",
    text: str = "",
) -> U8Image:
    """Draw the overlay of the tracking video on a copy of a frame.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
        BGR render.
    tracked_roi, true_roi : ndarray, shape (4,)
        Tracker box and true ROI (x, y, w, h) [px of the image]; NaN boxes are not drawn.
    r_max_px : float
        R_max in pixels of this image, drawn as a circle about the image centre.
    status : {"held", "failed", "init"}
        Colour of the tracker box: green, red, or amber for a (re-)initialisation.
    text : str
        A caption line at the top left.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
    """
    out = image.copy()
    h, w = out.shape[:2]
    centre = (round((w - 1) / 2 * 16), round((h - 1) / 2 * 16))
    if math.isfinite(r_max_px) and r_max_px > 0:
        cv2.circle(out, centre, round(r_max_px * 16), _RMAX_BGR, 1, cv2.LINE_AA, 4)
    c0, c1 = (centre[0] >> 4, centre[1] >> 4)
    cv2.drawMarker(out, (c0, c1), _RMAX_BGR, cv2.MARKER_CROSS, 9, 1, cv2.LINE_AA)
    pts = _box_points(np.asarray(true_roi, dtype=np.float64))
    if pts is not None:
        cv2.rectangle(out, pts[0], pts[1], _TRUE_BGR, 1, cv2.LINE_AA, 4)
    colour = {"held": _HELD_BGR, "failed": _FAILED_BGR, "init": _INIT_BGR}[status]
    pts = _box_points(np.asarray(tracked_roi, dtype=np.float64))
    if pts is not None:
        cv2.rectangle(out, pts[0], pts[1], colour, 2, cv2.LINE_AA, 4)
    if text:
        # White on a darkened band: readable on sky and on ground alike.
        scale = max(h / 800, 0.35)
        (_, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        band = out[: th + base + 8]
        band[...] = (band * 0.45).astype(np.uint8)
        cv2.putText(
            out, text, (6, th + 4), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1,
            cv2.LINE_AA,
        )  # fmt: skip
    return out


def annotated_frames(
    renderer: Renderer,
    cell: TrackedCell,
    true_positions: FloatArray,
    sim: SimulationConfig,
    clip: int,
) -> Iterator[U8Image]:
    """Re-render one clip of a tracked cell with the overlay of :func:`annotate_frame`.

    Parameters
    ----------
    renderer : Renderer
        The renderer the cell was tracked with.
    cell : TrackedCell
        The tracked cell.
    true_positions : ndarray, shape (N, 3)
        The clip's true target positions [m].
    sim : SimulationConfig
        The loop's configuration.
    clip : int
        Which clip of the cell.

    Yields
    ------
    ndarray, shape (H, W, 3), uint8
        The M annotated frames.
    """
    loop = cell.variants.base
    rot = loop.cam_from_wcs[clip]
    body = _body_rotations(true_positions[None], sim.fps)[0]
    frames = _frames(
        renderer, loop.camera_position[clip], rot, loop.focal_length[clip], true_positions[3:],
        body, sim.target_radius,
    )  # fmt: skip
    main_geo = (sim.q_estimator, sim.ground_truth)
    predicted, geo = cell.variants.labels[main_geo]
    for m, image in enumerate(frames):
        if not cell.judged[clip, m]:
            status, word = "init", "init"
        elif cell.failure[clip, m]:
            status, word = "failed", "FAIL"
        else:
            status, word = "held", "held"
        text = (
            f"t={loop.t_next[m]:5.2f}s  tracker {word}  geometric "
            f"{'FAIL' if geo[clip, m] else 'ok'}  rule "
            f"{'infeasible' if predicted[clip, m] else 'feasible'}"
        )
        yield annotate_frame(
            image,
            tracked_roi=cell.tracked_roi_px[clip, m],
            true_roi=cell.true_roi_px[clip, m],
            r_max_px=float(cell.r_max_render_px[clip, m]),
            status=status,
            text=text,
        )


def write_video(path: Path | str, frames: Iterable[U8Image], fps: float) -> Path:
    """Write BGR frames to an MP4 (OpenCV, 'mp4v') or a GIF (Pillow), all or nothing.

    The file is written under a temporary name beside ``path`` and renamed when complete
    (:func:`uavcine.util.io.atomic_path`): if a frame fails to render or the encoder fails, nothing
    is left at ``path`` (and no temporary file).

    Parameters
    ----------
    path : Path or str
        Output, ending in ``.mp4`` or ``.gif``.
    frames : iterable of ndarray, each of shape (H, W, 3), uint8
        BGR frames, all the same size; at least one.
    fps : float
        Frame rate [Hz] (GIF: frame duration rounded to 10 ms by the format).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        Bad suffix, no frames, or frames of different sizes.
    OSError
        The MP4 encoder is unavailable (an OpenCV build without FFMPEG): write a GIF instead.
    """
    target = Path(path)
    suffix = _video_suffix(target)
    if not fps > 0 or not math.isfinite(fps):
        raise ValueError(f"'fps' must be a finite number > 0: {fps!r}")
    with atomic_path(target) as tmp:
        if suffix == ".mp4":
            _write_mp4(tmp, frames, fps)
        else:
            _write_gif(tmp, frames, fps)
    return target


def _checked(frames: Iterable[U8Image]) -> Iterator[U8Image]:
    """The frames, checked to be (H, W, 3) uint8 of one size; ValueError if none."""
    shape: tuple[int, ...] | None = None
    for frame in frames:
        a = np.asarray(frame)
        if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
            raise ValueError(f"video frames must be (H, W, 3) uint8: got {a.shape} {a.dtype}")
        if shape is None:
            shape = a.shape
        elif a.shape != shape:
            raise ValueError(f"video frames must all have one size: {a.shape} after {shape}")
        yield a
    if shape is None:
        raise ValueError("no frames to write")


def _write_mp4(tmp: Path, frames: Iterable[U8Image], fps: float) -> None:
    # OpenCV's FFMPEG backend picks the container from the file name, and the temporary name
    # ends in .tmp: encode to a sibling ending in .mp4, then move it over the temporary file.
    staging = tmp.with_name(tmp.name + ".mp4")
    writer: cv2.VideoWriter | None = None
    try:
        for frame in _checked(frames):
            if writer is None:
                h, w = frame.shape[:2]
                writer = cv2.VideoWriter(
                    str(staging), cv2.VideoWriter.fourcc(*"mp4v"), float(fps), (w, h)
                )
                if not writer.isOpened():
                    raise OSError(
                        f"OpenCV {cv2.__version__} cannot write MP4 ('mp4v') here (no FFMPEG "
                        "video backend?): write a .gif instead"
                    )
            writer.write(np.ascontiguousarray(frame))
        if writer is not None:
            writer.release()
            writer = None
        if not staging.is_file() or staging.stat().st_size == 0:
            raise OSError(f"OpenCV wrote no MP4 data to {staging}")
        os.replace(staging, tmp)
    finally:
        if writer is not None:
            writer.release()
        staging.unlink(missing_ok=True)


def _write_gif(tmp: Path, frames: Iterable[U8Image], fps: float) -> None:
    from PIL import Image  # Pillow comes with matplotlib

    images = [
        Image.fromarray(np.ascontiguousarray(f[..., ::-1])).convert(
            "P", palette=Image.Palette.ADAPTIVE, colors=256
        )
        for f in _checked(frames)
    ]
    first, rest = images[0], images[1:]
    first.save(
        tmp,
        format="GIF",
        save_all=True,
        append_images=rest,
        duration=max(round(1000 / fps), 20),
        loop=0,
    )


# --------------------------------------------------------------------------------------------
# Terminal table
# --------------------------------------------------------------------------------------------


def print_agreement(result: TrackerEvaluationResult, console: object | None = None) -> None:
    """Print the agreement of the geometric and jump ground truths with the tracker, per shot.

    Parameters
    ----------
    result : TrackerEvaluationResult
        A tracker run.
    console : rich.console.Console, optional
        Where to print (default: a console on stdout, 100 columns when not a terminal).
    """
    from rich.console import Console
    from rich.table import Table

    out = console if isinstance(console, Console) else None
    if out is None:
        out = Console(width=None if Console().is_terminal else 100)
    doc = result.agreement_json()
    geo, jump = doc["geometric"], doc["jump"]
    assert isinstance(geo, dict) and isinstance(jump, dict)
    table = Table(
        title=f"Ground truths against the {result.tracker} tracker (judged frames)",
        title_justify="left",
    )
    for name in ("", "frames", "agree", "kappa", "geom. fail", "tracker fail", "both",
                 "geom. only", "tracker only", "jump agree", "jump fail"):  # fmt: skip
        table.add_column(name, justify="left" if not name else "right")

    def pct(v: object) -> str:
        return "n/a" if v is None else f"{float(v):.1%}"  # type: ignore[arg-type]

    def num(v: object) -> str:
        return "n/a" if v is None else f"{float(v):.3f}"  # type: ignore[arg-type]

    rows = [(s, geo["by_shot"][s], jump["by_shot"][s]) for s in geo["by_shot"]]
    rows.append(("All", geo["all"], jump["all"]))
    for name, g, j in rows:
        table.add_row(
            name,
            str(g["frames"]),
            pct(g["agreement"]),
            num(g["kappa"]),
            pct(g["geometric_failure_rate"]),
            pct(g["tracker_failure_rate"]),
            str(g["both_fail"]),
            str(g["geometric_only"]),
            str(g["tracker_only"]),
            pct(j["agreement"]),
            pct(j["geometric_failure_rate"]),
        )
    out.print(table)

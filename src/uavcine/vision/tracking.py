"""Running a tracker over a clip with known true ROIs, and detecting its failures.

Failure rule
------------
Frame n (tracked, not an initialisation frame) is a **failure** when any of:

1. the tracker reports ``ok = False``;
2. IoU(tracked, true) < ``iou_threshold`` (default :data:`DEFAULT_IOU_THRESHOLD` = 0.3);
3. the centre error (distance between the two boxes' centres) exceeds the true ROI's radius, half
   its larger side: the tracked centre has left the target;
4. the target is not visible (``visible[n]`` False): it has left the frame, so the shot is lost.

Why 0.3. The two standard protocols bracket it. VOT counts a failure only at zero overlap, too late
for a camera operator: a box that merely touches the target's edge would still count as tracking
while the framing is off by a whole box. OTB's 0.5 is its *success* threshold for a
"well-tracked" frame, not a loss: KCF, MOSSE and MIL keep their initial box size, so a target whose
image grows or shrinks by sqrt(2) (one zoom step, or a distance change) would count as lost while
its centre is still on it. For two equal boxes of side s offset by d, IoU = (s - d)/(s + d), and
rule 3 (d > s/2) triggers at IoU = 1/3 for a horizontal offset and 0.26 for a diagonal one: 0.3
makes rules 2 and 3 agree for translations, so rule 2 adds only scale failures (a centred box off
by a factor 1.8 in side).

Protocol
--------
Frame 0 initialises the tracker with the true ROI. After a failure at frame n the tracker is
re-initialised from the true ROI at frame n + 1, as a real system would re-detect (VOT waits five
frames; with a detector in the loop there is no reason to). Initialisation frames are not evaluated
(their IoU is 1 by construction). While the target is not visible there is nothing to initialise
with: frames stay untracked (NaN boxes) until it reappears. A box that OpenCV refuses at
initialisation (too small, off the image) counts as a failure of that frame.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavcine.util.validation import FloatArray, as_finite
from uavcine.vision.trackers import Tracker, make_tracker

__all__ = [
    "DEFAULT_IOU_THRESHOLD",
    "TrackingRun",
    "centre_error_px",
    "failure_mask",
    "iou",
    "roi_radius_px",
    "run_tracker",
]

BoolArray = NDArray[np.bool_]

#: IoU below which a tracked box counts as lost (see the module notes).
DEFAULT_IOU_THRESHOLD = 0.3


def iou(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Intersection over union of boxes, broadcast over leading axes.

    Parameters
    ----------
    a, b : array_like, shape (..., 4)
        Boxes (x, y, w, h) [px], w, h >= 0.

    Returns
    -------
    ndarray, shape (...)
        IoU in [0, 1]; 0 where the union is empty; NaN where a box has NaN.

    Examples
    --------
    >>> float(iou([0, 0, 10, 10], [5, 0, 10, 10]))  # 50 / 150
    0.3333333333333333
    >>> iou([[0, 0, 2, 2], [0, 0, 2, 2]], [[0, 0, 2, 2], [3, 3, 1, 1]]).tolist()
    [1.0, 0.0]
    """
    p = np.asarray(a, dtype=np.float64)
    q = np.asarray(b, dtype=np.float64)
    _check_boxes(p, "a")
    _check_boxes(q, "b")
    iw = np.minimum(p[..., 0] + p[..., 2], q[..., 0] + q[..., 2]) - np.maximum(p[..., 0], q[..., 0])
    ih = np.minimum(p[..., 1] + p[..., 3], q[..., 1] + q[..., 3]) - np.maximum(p[..., 1], q[..., 1])
    inter = np.clip(iw, 0, None) * np.clip(ih, 0, None)
    union = p[..., 2] * p[..., 3] + q[..., 2] * q[..., 3] - inter
    # NaN boxes give a NaN union, which must stay NaN (not 0) and not warn.
    out = np.where(np.isnan(union), np.nan, 0.0)
    np.divide(inter, union, out=out, where=union > 0)
    return out


def centre_error_px(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Distance between the centres of boxes (x, y, w, h), shape (...) [px].

    Examples
    --------
    >>> float(centre_error_px([0, 0, 10, 10], [3, 4, 10, 10]))
    5.0
    """
    p = np.asarray(a, dtype=np.float64)
    q = np.asarray(b, dtype=np.float64)
    _check_boxes(p, "a")
    _check_boxes(q, "b")
    dx = (p[..., 0] + p[..., 2] / 2) - (q[..., 0] + q[..., 2] / 2)
    dy = (p[..., 1] + p[..., 3] / 2) - (q[..., 1] + q[..., 3] / 2)
    return np.hypot(dx, dy)


def roi_radius_px(roi: ArrayLike) -> FloatArray:
    """Radius of a box: half its larger side, shape (...) [px]."""
    r = np.asarray(roi, dtype=np.float64)
    _check_boxes(r, "roi")
    return np.maximum(r[..., 2], r[..., 3]) / 2


def failure_mask(
    tracked: ArrayLike,
    true: ArrayLike,
    reported_ok: ArrayLike,
    *,
    iou_threshold: float = DEFAULT_IOU_THRESHOLD,
) -> BoolArray:
    """Rules 1-3 of the module notes, vectorised, shape (...).

    Parameters
    ----------
    tracked, true : array_like, shape (..., 4)
        Tracked and true boxes (x, y, w, h) [px]. A NaN box fails.
    reported_ok : array_like of bool, shape (...)
        The tracker's own flags.
    iou_threshold : float
        Rule 2's threshold.

    Examples
    --------
    >>> failure_mask([[0, 0, 10, 10], [8, 0, 10, 10]], [[1, 0, 10, 10]] * 2, [True, True]).tolist()
    [False, True]
    """
    overlap = iou(tracked, true)
    error = centre_error_px(tracked, true)
    ok = np.asarray(reported_ok, dtype=bool)
    # NaN compares False: a NaN box fails through "not (overlap >= threshold)".
    held = (overlap >= iou_threshold) & (error <= roi_radius_px(true))
    return np.asarray(~ok | ~held)


@dataclass(frozen=True, slots=True, eq=False)
class TrackingRun:
    """Per-frame result of :func:`run_tracker` (N frames).

    Attributes
    ----------
    tracker : str
        Tracker name.
    rois : ndarray, shape (N, 4)
        Tracked box (x, y, w, h) [px]; the true box on initialisation frames; NaN when untracked.
    iou : ndarray, shape (N,)
        IoU with the true box; NaN when untracked or the target is not visible.
    centre_error_px : ndarray, shape (N,)
        Centre error [px]; NaN likewise.
    failed : ndarray of bool, shape (N,)
        Failure at this frame (module notes); the tracker is re-initialised on the next frame.
    reported_ok : ndarray of bool, shape (N,)
        The tracker's own flag (True on initialisation frames, False when untracked).
    initialised : ndarray of bool, shape (N,)
        (Re-)initialised from the true box at this frame.
    """

    tracker: str
    rois: FloatArray
    iou: FloatArray
    centre_error_px: FloatArray
    failed: BoolArray
    reported_ok: BoolArray
    initialised: BoolArray

    @property
    def n_failures(self) -> int:
        """Number of failures."""
        return int(self.failed.sum())

    @property
    def n_frames(self) -> int:
        """N."""
        return int(self.failed.shape[0])


def run_tracker(
    tracker: Tracker | str,
    frames: Iterable[NDArray[np.uint8]],
    true_rois: ArrayLike,
    *,
    visible: ArrayLike | None = None,
    iou_threshold: float = DEFAULT_IOU_THRESHOLD,
) -> TrackingRun:
    """Run a tracker over a clip, detect failures, re-initialise after each (module notes).

    Parameters
    ----------
    tracker : Tracker or str
        A tracker, or a name for :func:`uavcine.vision.trackers.make_tracker`.
    frames : iterable of ndarray, each of shape (H, W, 3), uint8
        BGR frames, N of them (a generator is fine: frames are used once, in order).
    true_rois : array_like, shape (N, 4)
        True boxes (x, y, w, h) [px], e.g. ``RenderedFrame.roi_clipped``; NaN rows count as not
        visible.
    visible : array_like of bool, shape (N,), optional
        Whether the target is in the frame (default: where ``true_rois`` is finite).
    iou_threshold : float
        Rule 2's threshold (default 0.3).

    Returns
    -------
    TrackingRun

    Raises
    ------
    ValueError
        Shapes disagree, or ``frames`` has a length other than N.
    """
    trk = make_tracker(tracker) if isinstance(tracker, str) else tracker
    truth = np.asarray(true_rois, dtype=np.float64)
    if truth.ndim != 2 or truth.shape[1] != 4:
        raise ValueError(f"'true_rois' must have shape (N, 4): got {truth.shape}")
    n = truth.shape[0]
    finite = np.isfinite(truth).all(axis=1) & (truth[:, 2] > 0) & (truth[:, 3] > 0)
    if visible is None:
        seen = finite
    else:
        seen = np.asarray(visible, dtype=bool)
        if seen.shape != (n,):
            raise ValueError(f"'visible' must have shape ({n},): got {seen.shape}")
        seen = seen & finite
    threshold = float(as_finite(iou_threshold, "iou_threshold"))

    rois = np.full((n, 4), np.nan)
    reported = np.zeros(n, dtype=bool)
    failed = np.zeros(n, dtype=bool)
    initialised = np.zeros(n, dtype=bool)
    tracking = False  # a tracker state exists and follows the target
    count = 0
    for i, frame in enumerate(frames):
        if i >= n:
            raise ValueError(f"'frames' has more than the {n} frames of 'true_rois'")
        count += 1
        if not tracking:
            if not seen[i]:
                continue
            try:
                trk.init(frame, truth[i])
            except ValueError:
                failed[i] = True  # OpenCV refused the box: not held, try again next frame
                continue
            rois[i], reported[i], initialised[i], tracking = truth[i], True, True, True
            continue
        ok, box = trk.update(frame)
        rois[i], reported[i] = box, ok
        if not seen[i]:
            failed[i], tracking = True, False
            continue
        # Rules 1-3 on this one frame (the same vectorised rule as for the whole run).
        if failure_mask(rois[i], truth[i], ok, iou_threshold=threshold):
            failed[i], tracking = True, False
    if count != n:
        raise ValueError(f"'frames' has {count} frames, 'true_rois' {n}")

    # The per-frame measures, for the whole run at once (NaN boxes give NaN, without warnings).
    evaluated = ~initialised & seen
    overlap = np.where(evaluated, iou(rois, truth), np.nan)
    error = np.where(evaluated, centre_error_px(rois, truth), np.nan)
    overlap[initialised] = 1.0
    error[initialised] = 0.0
    return TrackingRun(
        tracker=trk.name,
        rois=rois,
        iou=overlap,
        centre_error_px=error,
        failed=failed,
        reported_ok=reported,
        initialised=initialised,
    )


def _check_boxes(boxes: FloatArray, name: str) -> None:
    if boxes.ndim == 0 or boxes.shape[-1] != 4:
        raise ValueError(f"'{name}' must have shape (..., 4) (x, y, w, h): got {boxes.shape}")

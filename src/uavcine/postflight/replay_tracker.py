"""A replay's verdicts against the on-board tracker's own losses, where the log records its
boxes (a ROS 2 bag's ``vision_msgs`` detections, :attr:`~uavcine.sources.flight.FlightLog.boxes`).

A judged frame's tracker is **lost** when the box message nearest in time reports no box, or
when no message is within 1.5 of the boxes' median interval (the tracker stopped publishing).
The verdict set against it is the rule's for the recorded zoom: ``over_limit`` (the recorded
focal length exceeded f_max: the tracker would likely have lost the subject); without a recorded
zoom, P(failure) of the tightest feasible shot's zoom is all there is, and only the losses are
counted.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from uavcine.postflight.replay import Replay
from uavcine.sources.flight import Series
from uavcine.util.validation import FloatArray

__all__ = ["TrackerAgreement", "tracker_agreement", "tracker_lost"]

#: A box message further than this many median intervals from a frame does not tell its state.
_REACH = 1.5


class TrackerAgreement(NamedTuple):
    """Frames counted by (the rule's verdict, the tracker's loss).

    Attributes
    ----------
    frames : int
        Judged frames.
    lost : int
        Frames the tracker had lost the subject.
    flagged_lost, flagged_kept : int
        Frames the rule flagged (recorded zoom over f_max) on which the tracker was lost / kept.
    missed : int
        Frames the tracker was lost that the rule did not flag.
    mean_p_fail_lost, mean_p_fail_kept : float or None
        Mean P(failure) of the judged zoom on lost / kept frames (None when there are none).
    judged_zoom : bool
        The log recorded the zoom (without, ``over_limit`` is never set: only ``lost`` counts).
    """

    frames: int
    lost: int
    flagged_lost: int
    flagged_kept: int
    missed: int
    mean_p_fail_lost: float | None
    mean_p_fail_kept: float | None
    judged_zoom: bool

    def note(self, source: str) -> str:
        """One line for the replay's notes."""
        head = f"tracker ({source}): lost in {self.lost} of {self.frames} judged frames"
        if not self.judged_zoom:
            return head + " (no recorded zoom to set the rule's verdict against)"
        return (
            f"{head}; the rule flagged {self.flagged_lost} of those (recorded zoom over f_max), "
            f"missed {self.missed}, and flagged {self.flagged_kept} frames it kept"
        )


def tracker_lost(t_s: FloatArray, boxes: Series) -> np.ndarray:
    """Whether the tracker had lost the subject at the frame times ``t_s`` (K,) [s]: (K,) bool
    (module docstring)."""
    tb = boxes.time_s
    if tb.size == 0:
        return np.ones(t_s.shape, dtype=bool)
    reach = _REACH * (float(np.median(np.diff(tb))) if tb.size > 1 else np.inf)
    j = np.searchsorted(tb, t_s)
    before = np.clip(j - 1, 0, tb.size - 1)
    after = np.clip(j, 0, tb.size - 1)
    nearest = np.where(np.abs(tb[after] - t_s) < np.abs(t_s - tb[before]), after, before)
    far = np.abs(tb[nearest] - t_s) > reach
    return far | ~np.isfinite(boxes.values[nearest, 0])


def tracker_agreement(rep: Replay) -> tuple[np.ndarray, TrackerAgreement] | None:
    """Per judged frame whether the tracker was lost (K,) bool, and the counts; None without
    recorded boxes."""
    boxes = rep.log.boxes
    if boxes is None:
        return None
    tl = rep.timeline
    lost = tracker_lost(tl["t_s"], boxes)
    flagged = np.asarray(tl["over_limit"], dtype=bool)
    p = np.asarray(tl["p_fail"], dtype=np.float64)

    def mean(mask: np.ndarray) -> float | None:
        return float(np.mean(p[mask])) if mask.any() else None

    return lost, TrackerAgreement(
        frames=int(lost.size),
        lost=int(lost.sum()),
        flagged_lost=int((flagged & lost).sum()),
        flagged_kept=int((flagged & ~lost).sum()),
        missed=int((~flagged & lost).sum()),
        mean_p_fail_lost=mean(lost),
        mean_p_fail_kept=mean(~lost),
        judged_zoom=rep.has_focal,
    )

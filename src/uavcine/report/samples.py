"""The evaluation's sample clips, typed (:class:`Sample`), and the short window of one that the
f_max figures show (:func:`window`, :func:`sliced`).

A sample is one motion type's first clip at the run's tightest shot, as
:class:`uavcine.experiments.evaluation.EvaluationResult` keeps it (``samples[motion]``): arrays
of M decisions (judged frames t + 1). :func:`load_samples` types them and says what a failure is
in the run (the geometric offset > R_max, or the real tracker losing the target).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from uavcine.experiments.evaluation import EvaluationResult
from uavcine.experiments.metrics import Confusion
from uavcine.model.motions import MotionType
from uavcine.util.validation import FloatArray

__all__ = ["WINDOW_S", "Sample", "load_samples", "sliced", "window"]

BoolArray = NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class Sample:
    """One motion type's sample clip, typed: arrays of M decisions (judged frames t + 1)."""

    motion: MotionType
    t: FloatArray
    focal_length: FloatArray
    f_max: FloatArray
    offset_px: FloatArray
    r_max_px: FloatArray
    predicted: BoolArray
    failure: BoolArray
    camera_position: FloatArray
    target_position: FloatArray | None
    #: What a ground-truth failure is in this run, for the legends.
    truth: str = "offset > R_max"

    @property
    def confusion(self) -> Confusion:
        return Confusion.from_arrays(self.predicted, self.failure)

    def outcome(self) -> NDArray[np.int_]:
        """The outcome per frame: 0 TN, 1 FP, 2 TP, 3 FN (the figures' outcome classes)."""
        p, a = self.predicted, self.failure
        return np.where(a, np.where(p, 2, 3), np.where(p, 1, 0))


def load_samples(result: EvaluationResult) -> list[Sample]:
    """The samples in the run's motion order, with the target's path where it can be had."""
    order = [m for m in result.config.motions if m in result.samples]
    order += [m for m in result.samples if m not in order]
    out = []
    for m in order:
        raw = result.samples[m]
        t = np.asarray(raw["t"], dtype=np.float64)
        target = raw.get("target_position")
        out.append(
            Sample(
                motion=m,
                t=t,
                focal_length=np.asarray(raw["focal_length"], dtype=np.float64),
                f_max=np.asarray(raw["f_max"], dtype=np.float64),
                offset_px=np.asarray(raw["offset_px"], dtype=np.float64),
                r_max_px=np.asarray(raw["r_max_px"], dtype=np.float64),
                predicted=np.asarray(raw["predicted_failure"], dtype=bool),
                failure=np.asarray(raw["failure"], dtype=bool),
                camera_position=np.asarray(raw["camera_position"], dtype=np.float64),
                target_position=_align(target, t.size),
                # The tracker ground truth keeps the geometric one beside its own.
                truth="the tracker lost the target"
                if "geometric_failure" in raw
                else "offset > R_max",
            )
        )
    return out


#: Length of the window the f_max figures show [s]: a 30 s clip of 900 frames reads as noise.
WINDOW_S = 6.0


def window(s: Sample, seconds: float = WINDOW_S) -> tuple[int, int]:
    """The ``seconds`` of the sample with the most frames that are a failure or predicted one
    (the first such window on ties): index range [a, b) of its frames."""
    n = s.t.size
    if n < 2:
        return 0, n
    dt = float(np.median(np.diff(s.t)))
    k = min(n, max(2, round(seconds / dt)))
    events = np.concatenate([[0], np.cumsum(s.failure | s.predicted)])
    counts = events[k:] - events[:-k]
    a = int(np.argmax(counts))
    return a, a + k


def sliced(s: Sample, a: int, b: int) -> Sample:
    """The sample's frames [a, b)."""
    cut = slice(a, b)
    return replace(
        s,
        t=s.t[cut],
        focal_length=s.focal_length[cut],
        f_max=s.f_max[cut],
        offset_px=s.offset_px[cut],
        r_max_px=s.r_max_px[cut],
        predicted=s.predicted[cut],
        failure=s.failure[cut],
        camera_position=s.camera_position[cut],
        target_position=None if s.target_position is None else s.target_position[cut],
    )


def _align(target: object, m: int) -> FloatArray | None:
    """The target's positions at the judged frames, (M, 3): either given so, or the whole clip
    (M + 3 frames: decisions are about frames 3 .. N-1)."""
    if target is None:
        return None
    p = np.asarray(target, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        return None
    if p.shape[0] == m:
        return p
    if p.shape[0] == m + 3:
        return p[3:]
    return None

"""The recommended size of a run with the tracker ground truth, as plain data.

A tracker costs milliseconds per rendered frame (:mod:`uavcine.experiments.tracker_eval`,
"Cost"), so ``uavcine evaluate --ground-truth tracker`` defaults to a much smaller run than the
geometric protocol. This module imports nothing heavy: the CLI reads it to fill its defaults
without loading OpenCV or the model stack.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["RECOMMENDED_CLI_DEFAULTS", "TrackerRunDefaults"]


@dataclass(frozen=True, slots=True)
class TrackerRunDefaults:
    """Defaults of ``uavcine evaluate --ground-truth tracker``.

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
#: per shipped track file, 10 s each, no sweep: 5 clips, ~20 min for KCF on one core
#: (:mod:`uavcine.experiments.tracker_eval`, "Cost"; docs/trackers.md).
RECOMMENDED_CLI_DEFAULTS = TrackerRunDefaults()

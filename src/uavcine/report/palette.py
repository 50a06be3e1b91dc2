"""The one owner of the report colours: one colour per shot type, and the colours of the verdicts.

Every figure that tells shot types apart by colour (the plan and replay timelines and maps, the
governed zoom, the evaluation's noise sweep, the sweeps' per-shot panels) takes it from
:data:`SHOT_COLOURS`, so a close-up is the same colour on every page; the verdict colours
(:data:`FEASIBLE`, :data:`INFEASIBLE`, ...) are shared the same way. No matplotlib here: the
module is a table.

The shot colours stay apart from the colours that mean something else on the same pages: the
metrics' blue, orange and green, the verdicts' red and green.

>>> shot_colour("CU") == SHOT_COLOURS[ShotType.CU]
True
>>> len(set(SHOT_COLOURS.values())) == len(ShotType)
True
"""

from __future__ import annotations

from types import MappingProxyType

from uavcine.model.shots import ShotType

__all__ = [
    "BORDER",
    "BOTH",
    "FEASIBLE",
    "GOVERNED",
    "INFEASIBLE",
    "LENS",
    "NOT_FEASIBLE",
    "NO_DATA",
    "POLICY_COLOURS",
    "SHOT_COLOURS",
    "TRACKER",
    "shot_colour",
]

#: Shot type -> colour (hex), widest to tightest. Clear of the metrics' blue, orange and green
#: (F-measure, precision, recall in the evaluation's bars) and of the verdicts' red and green.
SHOT_COLOURS = MappingProxyType(
    {
        ShotType.ELS: "#76b7b2",
        ShotType.VLS: "#bcbd22",
        ShotType.LS: "#edc948",
        ShotType.MS: "#9c755f",
        ShotType.MCU: "#d37295",
        ShotType.CU: "#8f6bb8",
    }
)

#: A feasible frame (bands of feasible shot types).
FEASIBLE = "#8cc084"
#: A frame where the shot is not feasible, whatever the reason (the red of the intervals).
INFEASIBLE = "#e15759"
#: Not feasible because of the tracker limit (f_s > f_max: P(failure) > 1/2).
TRACKER = "#f4a6a6"
#: Not feasible because the lens cannot reach f_s (outside [f_min, f_max] of the lens).
LENS = "#b9c6d8"
#: Both limits fail.
BOTH = "#c99bb8"
#: Not feasible because no search radius is left (the tracker's box at the frame border, or
#: the subject filling the frame: R = 0).
BORDER = "#f2c894"
#: Not feasible, no reason told apart (the replay's band).
NOT_FEASIBLE = "#f0f0f0"
#: No frame judged there (between shots, the estimator's warm-up, a gap in the log).
NO_DATA = "white"
#: What a shot governor commands (its shot type and focal length, dashed).
GOVERNED = "#1b5e20"
#: One colour per governor policy (:data:`uavcine.governing.policies.POLICIES`).
POLICY_COLOURS = MappingProxyType(
    {
        "fixed": "black",
        "fallback": "#4e79a7",
        "probabilistic": "#f28e2b",
        "smooth": GOVERNED,
        "oracle": "#b07aa1",
    }
)


def shot_colour(shot: ShotType | str) -> str:
    """The colour of a shot type (a :class:`ShotType` or its name, e.g. ``"CU"``)."""
    return SHOT_COLOURS[ShotType.parse(shot) if isinstance(shot, str) else shot]

"""The one owner of the report colours: one colour per shot type, and the colours of the verdicts.

Every figure that tells shot types apart by colour (the plan and replay timelines and maps, the
governed zoom, the evaluation's noise sweep, the sweeps' per-shot panels) takes it from
:data:`SHOT_COLOURS`, so a close-up is the same colour on every page; the verdict colours
(:data:`FEASIBLE`, :data:`INFEASIBLE`, ...) are shared the same way. No matplotlib here: the
module is a table.

The shot colours run from the widest (cool, light) to the tightest (warm, dark) so that the
order reads at a glance, and stay apart from the verdicts' red and green.

>>> shot_colour("CU") == SHOT_COLOURS[ShotType.CU]
True
>>> len(set(SHOT_COLOURS.values())) == len(SHOT_TYPES)
True
"""

from __future__ import annotations

from types import MappingProxyType

from uavcine.model.shots import ShotType

__all__ = [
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

#: Shot type -> colour (hex), widest to tightest.
SHOT_COLOURS = MappingProxyType(
    {
        ShotType.ELS: "#76b7b2",
        ShotType.VLS: "#4e79a7",
        ShotType.LS: "#59a14f",
        ShotType.MS: "#edc948",
        ShotType.MCU: "#f28e2b",
        ShotType.CU: "#b07aa1",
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
#: Not feasible, no reason told apart (the replay's band).
NOT_FEASIBLE = "#f0f0f0"
#: No frame judged there (between shots, the estimator's warm-up, a gap in the log).
NO_DATA = "white"
#: What a shot governor commands (its shot type and focal length, dashed).
GOVERNED = "#1b5e20"
#: One colour per governor policy (:data:`uavcine.planning.policies.POLICIES`).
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

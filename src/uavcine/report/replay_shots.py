"""What a replay says about each shot type, in words: how often the lens could frame it at the
actual distance, and how often the tracker would have held it too.

A share of "feasible" frames mixes two things: whether the lens reaches the shot type's focal
length at the distance flown (a property of the flight and the lens), and whether the tracker
would hold the subject there (the rule). With a narrow zoom range, such as a small drone's digital
zoom, the distance alone picks one shot type or two per frame, so "ELS 44.9 %" says which shot
type the lens gave, not a choice. :func:`shot_shares` keeps the two apart, and adds a third
share, the frames where the tracker would have held the type with a zoom (``held_<type>``,
:mod:`uavcine.postflight.replay_why`); :func:`shot_lines`
and :func:`lens_note` are the terminal's and the page's words. No matplotlib here.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from uavcine.model.camera import Camera
from uavcine.model.feasibility import judge
from uavcine.postflight.replay import Replay
from uavcine.postflight.replay_why import NARROW_ZOOM

__all__ = ["NARROW_ZOOM", "ShotShare", "lens_note", "lens_reach", "shot_lines", "shot_shares"]


class ShotShare(NamedTuple):
    """One shot type's shares of the replayed frames."""

    shot_type: str
    #: The lens reaches the type's focal length f_s at the actual distance.
    lens_fraction: float
    #: ... and the tracker would hold it too (the rule's ``ok_<type>``).
    feasible_fraction: float
    #: The tracker would hold it with a zoom that reaches f_s (``held_<type>``), whatever
    #: this lens's range.
    held_fraction: float


def lens_reach(rep: Replay, shot: str) -> np.ndarray:
    """(K,) bool: the lens reaches ``shot``'s f_s at each frame's distance (``f_s_<type>_m``)."""
    cam = rep.options.camera
    f_s = rep.timeline[f"f_s_{shot}_m"]
    _, zoom_ok = judge(f_s, np.inf, cam.focal_min, cam.focal_max)
    return np.asarray(zoom_ok, dtype=bool)


def shot_shares(rep: Replay) -> list[ShotShare]:
    """The shares of every judged shot type, widest first."""
    out = []
    for s in rep.shots:
        ok = rep.timeline[f"ok_{s.value}"]
        n = max(len(ok), 1)
        out.append(
            ShotShare(
                s.value,
                float(np.count_nonzero(lens_reach(rep, s.value))) / n,
                float(np.count_nonzero(ok)) / n,
                float(np.count_nonzero(rep.timeline[f"held_{s.value}"])) / n,
            )
        )
    return out


def lens_note(camera: Camera) -> str | None:
    """A sentence for a lens whose zoom range is too narrow to choose a shot type, else None."""
    ratio = camera.focal_max / camera.focal_min
    if ratio >= NARROW_ZOOM:
        return None
    span = (
        "a fixed lens"
        if ratio <= 1.0 + 1e-9
        else f"a {ratio:.1f}x zoom ({camera.focal_min * 1e3:.1f}-{camera.focal_max * 1e3:.1f} mm)"
    )
    return (
        f"{camera.name} has {span}: at each distance it frames one shot type or two, so the "
        "shares below say which shot type the distance flown gave, not a choice the camera had."
    )


def shot_lines(rep: Replay) -> list[str]:
    """One terminal line per shot type, and the lens note first when it applies."""
    note = lens_note(rep.options.camera)
    lines = [f"  note: {note}"] if note else []
    for s in shot_shares(rep):
        lines.append(
            f"  {s.shot_type:>4}: the lens frames it in {s.lens_fraction:.1%} of the frames, "
            f"feasible (tracker too) in {s.feasible_fraction:.1%}; with a zoom the tracker "
            f"would hold it in {s.held_fraction:.1%}"
        )
    return lines

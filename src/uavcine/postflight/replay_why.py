"""Two questions a replay answers per shot type, and why a frame fails (issue 18, item 8).

* **Which shot type did this lens give here**: ``ok_<type>``, the lens reaches the type's f_s at
  the distance flown and the tracker holds it (a property of the flight, the lens and the rule).
* **Which shot types could the tracker have held with a zoom**: ``held_<type>``, the tracker
  limit alone, judged with a lens that reaches every f_s (f_max for that coverage, not for the
  clamped lens's), whatever this camera's zoom range.

``why_<type>`` says why a frame is not ``ok``: ``"no data"`` (no judgement: the camera inside
the subject's sphere, or no finite f_s / f_max), ``"frame border"`` (no search radius left: the
box at the frame border or the subject filling it, R = 0), ``"tracker"`` (the subject's image
moves beyond the tracker's reach, f_s > f_max: a zoom would not help), ``"lens range"`` (the
tracker would hold it, but a fixed or narrow lens, ratio under :data:`NARROW_ZOOM`, gives
another shot type at this distance) or ``"zoom range"`` (the same for a zoom lens: f_s outside
its range). The tracker's reasons come first: where both fail, a zoom would not have helped.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from uavcine.loop.judging import judge_state
from uavcine.loop.loop_state import LoopState
from uavcine.model.camera import Camera
from uavcine.util.validation import FloatArray

__all__ = ["NARROW_ZOOM", "REASONS", "f_max_with_zoom", "reason_counts", "why_not"]

#: A zoom range narrower than this ratio (f_max / f_min of the lens) spans about one step of
#: the shot types' nominal coverages (ELS 0.025 ... CU 1.1, two to four times apart): the
#: distance then decides the shot type.
NARROW_ZOOM = 4.0

#: The values of ``why_<type>``, feasible first (``""``).
REASONS: tuple[str, ...] = ("", "tracker", "frame border", "lens range", "zoom range", "no data")


def why_not(
    ok: np.ndarray,
    held: np.ndarray,
    reach: np.ndarray,
    judged: np.ndarray,
    f_max_zoom: FloatArray,
    camera: Camera,
) -> np.ndarray:
    """The reason (module docstring) per shot type and frame, str (S, M).

    ``ok``, ``held``, ``reach`` (S, M) bool: feasible with this lens, held by the tracker with a
    zoom, f_s within this lens's range; ``judged`` (S, M) bool: a judgement exists (the camera
    outside the subject's sphere, f_s and f_max not NaN); ``f_max_zoom`` (S, M) the rule's
    limit with a zoom that reaches f_s [m]; ``camera`` the lens (its zoom ratio names the lens
    reason).
    """
    lens = REASONS.index(
        "lens range" if camera.focal_max / camera.focal_min < NARROW_ZOOM else "zoom range"
    )
    code = np.select(
        [ok, ~judged, held & ~reach, f_max_zoom <= 0],
        [0, REASONS.index("no data"), lens, REASONS.index("frame border")],
        REASONS.index("tracker"),
    )
    # One pointer per frame to the shared names (a '<U12' array is 48 bytes a frame).
    out: np.ndarray = np.array(REASONS, dtype=object)[code]
    return out


def f_max_with_zoom(
    state: LoopState, coverage: FloatArray, f_s: FloatArray, f_max: FloatArray, per_call: int
) -> FloatArray:
    """The rule's f_max (S, M) [m] for the shot types' ``coverage`` (S, M) judged with a lens
    that reaches every f_s (S, M) [m]: ``f_max`` (this lens's) where it does, else judged again
    (:func:`uavcine.loop.judging.judge_state`, ``per_call`` rows at a time) with the camera's
    zoom range widened to the f_s of the stretch (R_max of the coverage itself, not of the
    clamped lens's)."""
    cam = state.config.camera
    reach = (f_s >= cam.focal_min) & (f_s <= cam.focal_max)
    if reach.all() or not np.isfinite(f_s).any():
        return f_max
    wide = replace(
        cam,
        focal_min=min(cam.focal_min, float(np.nanmin(f_s))),
        focal_max=max(cam.focal_max, float(np.nanmax(f_s))),
    )
    zoomed = replace(state, config=replace(state.config, camera=wide))
    rows = range(0, len(coverage), per_call)
    limit = np.concatenate([judge_state(zoomed, coverage[k : k + per_call]).f_max for k in rows])
    out: FloatArray = np.where(reach, f_max, limit)
    return out


def reason_counts(why: np.ndarray) -> dict[str, int]:
    """Frames per reason a shot type is not feasible (:data:`REASONS` order, none omitted)."""
    return {r: int(np.count_nonzero(why == r)) for r in REASONS[1:]}

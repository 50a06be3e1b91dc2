"""``replay --govern POLICY``: a recommended zoom schedule for a real flight.

The replay judges every shot type at every frame of the log (:mod:`uavcine.postflight.replay`:
the rule's verdict ``ok_<type>`` and P(failure) ``p_fail_<type>`` with the subject's estimator).
A shot governor's policy (:mod:`uavcine.governing.policies`) then picks, frame by frame, the
shot the drone should have held given the requested one: the levels are the judged shot types
from the widest up to the requested. ``oracle`` needs the ground truth, which a real flight does
not have. The focal length follows from the coverage: at a given distance the subject's image,
and so its coverage, is proportional to the focal length (Eq 14 and the exact silhouette alike),
so f = f_s(requested) c / c_requested, clamped to the lens. Each replayed stretch starts afresh
at the requested shot. :func:`uavcine.onboard.mavlink.write_zoom_tlog` turns the
schedule into MAVLink zoom commands.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from uavcine.governing import policies as pol
from uavcine.governing.candidates import SHOT_EDGE_TOL
from uavcine.model.shots import SHOT_TYPES, ShotType, shot_indices_for_coverage
from uavcine.postflight.replay import Replay
from uavcine.postflight.replay_checks import check_zoom_camera

__all__ = [
    "REPLAY_POLICIES",
    "SCHEDULE_COLUMNS",
    "check_request",
    "schedule_summary",
    "zoom_schedule",
]

#: The policies a real flight can be governed with (``oracle`` needs the ground truth).
REPLAY_POLICIES: tuple[str, ...] = tuple(p for p in pol.POLICIES if p != "oracle")

#: The schedule's columns in file order, with their meaning.
SCHEDULE_COLUMNS: dict[str, str] = {
    "t_s": "log time [s]",
    "governed_coverage": "coverage the governor commands",
    "governed_shot": "its shot type",
    "governed_focal_m": "focal length for it at the actual distance, clamped to the lens [m]",
    "governed_p_fail": "P(tracking failure) of the nearest judged shot type at or wider",
    "requested_p_fail": "P(tracking failure) of the requested shot",
}


def check_request(policy: str | None, requested: ShotType, shots: Sequence[ShotType]) -> None:
    """A one-line ``ValueError`` naming ``--govern`` or ``--govern-shot`` unless ``policy`` (if
    given) can govern a real flight and ``requested`` is among the judged ``shots``."""
    if policy is not None and policy not in REPLAY_POLICIES:
        raise ValueError(
            f"--govern: {policy!r} is not a policy for a real flight "
            f"(expected one of: {', '.join(REPLAY_POLICIES)})"
        )
    if requested not in shots:
        judged = ", ".join(s.value for s in shots)
        raise ValueError(
            f"--govern-shot: {requested.value} is not among the judged shots ({judged})"
        )


def zoom_schedule(
    rep: Replay,
    requested: ShotType,
    policy: str,
    *,
    smoothness: pol.Smoothness = pol.Smoothness(),
) -> dict[str, np.ndarray]:
    """The :data:`SCHEDULE_COLUMNS` of a replay governed by ``policy`` (module docstring)."""
    check_request(policy, requested, rep.shots)
    check_zoom_camera(rep.options.camera)
    tl, s, fps = rep.timeline, smoothness, rep.options.fps
    cam = rep.options.camera
    shots = [sh for sh in rep.shots if sh.coverage <= requested.coverage]  # widest first
    levels = np.array([sh.coverage for sh in shots])
    p = np.stack([tl[f"p_fail_{sh.value}"] for sh in shots], axis=-1)  # (K, L)
    ok = np.stack([tl[f"ok_{sh.value}"] for sh in shots], axis=-1)
    f_req = tl[f"f_s_{requested.value}_m"]
    t = tl["t_s"]
    stretch = np.concatenate([[0], np.cumsum(np.diff(t) > 1.5 / fps)])
    cov = np.empty(len(t))
    for k in np.unique(stretch):
        rows = np.flatnonzero(stretch == k)
        if policy == "fixed":
            cov[rows] = requested.coverage
        elif policy == "fallback":
            cov[rows] = pol.fallback(levels, ok[None, rows])[0]
        elif policy == "probabilistic":
            cov[rows] = pol.probabilistic(levels, p[None, rows], s.alpha)[0]
        else:
            step_in, step_out = pol.coverage_steps(requested.coverage, f_req[rows], cam, fps, s)
            cov[rows] = pol.smooth(levels, p[None, rows], step_in, step_out, s, fps)[0]
    focal = np.clip(f_req * cov / requested.coverage, cam.focal_min, cam.focal_max)
    achieved = focal * requested.coverage / f_req  # the lens clamp's coverage
    shot_index = shot_indices_for_coverage(achieved * (1.0 + SHOT_EDGE_TOL))
    names = np.array([st.value for st in SHOT_TYPES])
    # The judged level at or just wider than the governed coverage: its P(failure).
    level = np.clip(np.searchsorted(levels, cov * (1.0 + SHOT_EDGE_TOL), side="right") - 1, 0, None)
    return {
        "t_s": t,
        "governed_coverage": cov,
        "governed_shot": names[shot_index],
        "governed_focal_m": focal,
        "governed_p_fail": p[np.arange(len(t)), level],
        "requested_p_fail": p[:, -1],
    }


def schedule_summary(
    schedule: dict[str, np.ndarray], requested: ShotType, policy: str, fps: float
) -> dict[str, Any]:
    """Fidelity (share of frames at the requested shot type), shot switches per minute, the
    mean P(failure) governed and as requested, and the frames where the schedule widens."""
    shot = schedule["governed_shot"]
    n = len(shot)
    t = schedule["t_s"]
    same_stretch = np.diff(t) <= 1.5 / fps
    switches = int(np.count_nonzero((shot[1:] != shot[:-1]) & same_stretch))
    minutes = n / fps / 60.0
    return {
        "policy": policy,
        "requested": requested.value,
        "frames": n,
        "fidelity": round(float(np.mean(shot == requested.value)), 6) if n else None,
        "switches_per_min": round(switches / minutes, 3) if n else None,
        "mean_p_fail": round(float(np.mean(schedule["governed_p_fail"])), 6) if n else None,
        "mean_p_fail_requested": (
            round(float(np.mean(schedule["requested_p_fail"])), 6) if n else None
        ),
    }

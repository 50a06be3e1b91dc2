"""``check-plan --govern POLICY``: what the drone would actually shoot under a shot governor.

For every shot of a plan the checker's closed loop (:func:`uavcine.preflight.plan_check.
check_plan`) is handed to the governor's batch path (:func:`uavcine.governing.batch.
governor_inputs` and :func:`~uavcine.governing.batch.govern`, the policies of
:mod:`uavcine.governing.policies`): the planned shot is the requested one, the policy picks the
focal length frame by frame (widening when the tracker would lose the subject), and the
timeline gains the governed focal length, shot type and simulated loss. The summary gives, per
shot, the fidelity (share of frames at the planned shot type), the governed loss rate against
the planned shot's, and the shot switches per minute.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavcine.governing.batch import govern, governor_inputs
from uavcine.governing.policies import POLICIES
from uavcine.loop.config import ClosedLoopResult
from uavcine.loop.loop_state import LoopState
from uavcine.model.shots import SHOT_TYPES
from uavcine.util.validation import FloatArray

__all__ = ["GOVERN_COLUMNS", "check_policy", "govern_shot", "governed_summary"]

#: The timeline columns ``--govern`` adds, with their meaning.
GOVERN_COLUMNS: dict[str, str] = {
    "governed_focal_m": "focal length the governor commands [m]",
    "governed_shot": "shot type it achieves",
    "governed_lost": "simulated ground truth at the governed focal length",
}


def check_policy(policy: str, *, where: str = "--govern") -> str:
    """The policy's name, or a one-line ``ValueError`` naming ``where``."""
    if policy not in POLICIES:
        raise ValueError(
            f"{where}: unknown policy {policy!r} (expected one of: {', '.join(POLICIES)})"
        )
    return policy


def govern_shot(
    result: ClosedLoopResult,
    state: LoopState,
    true_positions: FloatArray,
    measured_positions: FloatArray,
    uav_errors: FloatArray,
    *,
    requested: float,
    sigma: float,
    policy: str,
) -> dict[str, np.ndarray]:
    """The :data:`GOVERN_COLUMNS` of one shot's judged frames (one clip: arrays (M,)), from
    its closed loop (its state and the judged result) and the loop's inputs (1, M + 3, 3) [m]:
    P(failure) is the loop's own estimator's, not run again."""
    inputs = governor_inputs(
        result,
        true_positions,
        measured_positions,
        uav_errors,
        state.config,
        requested=requested,
        state=state,
        sigma=sigma,
    )
    g = govern(inputs, check_policy(policy))
    names = np.array([s.value for s in SHOT_TYPES])
    return {
        "governed_focal_m": g.focal[0],
        "governed_shot": names[g.shot[0]],
        "governed_lost": g.failure[0],
    }


def governed_summary(timeline: dict[str, np.ndarray], policy: str, fps: float) -> dict[str, Any]:
    """Per shot and overall: fidelity, governed and planned loss rates, switches per minute."""

    def counts(rows: np.ndarray) -> tuple[int, int, int, int, int]:
        shot = timeline["governed_shot"][rows]
        switches = int(np.count_nonzero(shot[1:] != shot[:-1]))
        faithful = int(np.count_nonzero(shot == timeline["shot_type"][rows]))
        lost = int(np.count_nonzero(timeline["governed_lost"][rows]))
        planned = int(np.count_nonzero(timeline["lost"][rows]))
        return len(rows), faithful, lost, planned, switches

    def block(n: int, faithful: int, lost: int, planned: int, switches: int) -> dict[str, Any]:
        return {
            "frames": n,
            "fidelity": round(faithful / n, 6) if n else None,
            "loss_rate": round(lost / n, 6) if n else None,
            "planned_loss_rate": round(planned / n, 6) if n else None,
            "switches_per_min": round(switches / (n / fps / 60.0), 3) if n else None,
        }

    index = timeline["shot_index"]
    per_shot = [counts(np.flatnonzero(index == i)) for i in np.unique(index)]
    # Overall: the shots' sums (a change of planned shot between shots is no switch).
    total = tuple(int(sum(c[k] for c in per_shot)) for k in range(5))
    return {
        "policy": policy,
        "shots": [block(*c) for c in per_shot],
        "all": block(*total),
    }

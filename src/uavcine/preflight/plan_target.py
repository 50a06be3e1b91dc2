"""The target trajectory a plan films: a track segment or a synthetic ride, at the plan's rate.

:func:`load_target` reads (or synthesises) it and checks that every shot fits in it; the checker
(:mod:`uavcine.preflight.plan_check`) and the reports use the :class:`PlanTarget` it returns.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from uavcine.model.trajectory import Trajectory
from uavcine.preflight.plans import Plan, PlanError
from uavcine.sources.synthetic import synthetic_cyclist
from uavcine.sources.tracks import load_trajectories

__all__ = ["PlanTarget", "load_target"]


@dataclass(frozen=True, slots=True)
class PlanTarget:
    """The trajectory a plan films.

    Attributes
    ----------
    trajectory : Trajectory
        The whole track segment (or synthetic ride), positions in its ENU world frame [m] at the
        plan's frame rate.
    origin : int
        Index of the trajectory frame at plan time 0 (``round(start_s * fps)``).
    """

    trajectory: Trajectory
    origin: int

    def index(self, plan_frame: int) -> int:
        """Trajectory frame of a plan frame."""
        return self.origin + plan_frame


def load_target(plan: Plan) -> PlanTarget:
    """Load (or synthesise) the plan's target trajectory and check that every shot fits in it.

    Raises
    ------
    PlanError
        An unreadable track, a missing segment, or a shot ending after the trajectory.
    """
    tgt = plan.target
    fps = plan.estimator.fps
    origin = round(tgt.start_s * fps)
    src = plan.source
    if tgt.synthetic is not None:
        syn = tgt.synthetic
        duration = syn.duration if syn.duration is not None else (origin + plan.end_frame) / fps
        traj = synthetic_cyclist(duration, fps, seed=syn.seed)
        what = f"the synthetic ride ({traj.duration:g} s)"
    else:
        path = tgt.path
        assert path is not None
        try:
            segments = load_trajectories(path, fps, max_gap_s=tgt.max_gap_s)
        except ValueError as exc:
            raise PlanError(f"{src}: target.track: {str(exc).splitlines()[0]}") from None
        if tgt.segment >= len(segments):
            raise PlanError(
                f"{src}: target.segment: {tgt.track!r} has {len(segments)} segment(s) "
                f"(0 to {len(segments) - 1}): {tgt.segment}"
            )
        traj = segments[tgt.segment]
        what = f"segment {tgt.segment} of {Path(tgt.track or '').name} ({traj.duration:g} s)"
    last = len(traj) - 1
    if origin > last:
        raise PlanError(f"{src}: target.start_s: beyond the end of {what}: {tgt.start_s!r}")
    for i, shot in enumerate(plan.shots):
        if origin + shot.frames(fps)[1] > last:
            left = (last - origin) / fps
            raise PlanError(
                f"{src}: shots[{i}]: ends at {shot.end:g} s, after the end of {what}, which "
                f"leaves {left:g} s of plan time after start_s"
            )
    return PlanTarget(trajectory=traj, origin=origin)

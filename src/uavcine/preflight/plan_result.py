"""What a plan check found: :class:`PlanCheck` (the result of
:func:`uavcine.preflight.plan_check.check_plan`), the columns of its per-frame timeline
(:data:`TIMELINE_COLUMNS`, in file order, with their meaning) and its JSON summary.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavcine.model.shots import SHOT_TYPES
from uavcine.preflight.plan_govern import governed_summary
from uavcine.preflight.plan_json import ShotCheck, num, shot_json
from uavcine.preflight.plans import Plan
from uavcine.util.validation import FloatArray

__all__ = ["TIMELINE_COLUMNS", "PlanCheck"]

#: Columns of the per-frame timeline, in file order, with their meaning.
TIMELINE_COLUMNS: dict[str, str] = {
    "frame": "plan frame k; the judged frame is at t = k / fps",
    "t_s": "plan time of the judged frame [s]",
    "shot_index": "index of the planned shot",
    "shot": "name of the planned shot",
    "motion": "its motion type",
    "shot_type": "its shot type (the type of its coverage)",
    "coverage": "its coverage c_s",
    "distance_m": "planned camera-to-target distance |x| [m]",
    "x1_m": "planned UAV position in the predicted TCS, i [m]",
    "x2_m": "... j [m]",
    "x3_m": "... k [m]",
    "heading_rad": "heading of the predicted TCS [rad]",
    "q1_mps": "estimated velocity deviation q_t in TCS axes, i [m/s]",
    "q2_mps": "... j [m/s]",
    "q3_mps": "... k [m/s]",
    "f_s_m": "focal length of the planned coverage [m] (not clamped to the lens)",
    "f_max_m": "Eq (1) for the planned coverage's R_max [m] (inf: no image motion)",
    "margin": "f_max / f_s - 1",
    "r_max_px": "search radius R_max of the planned coverage [px]",
    "tracker_ok": "f_s <= f_max (Eq 6)",
    "zoom_ok": "f_min <= f_s <= f_max of the lens",
    "feasible": "tracker_ok and zoom_ok",
    "reason": "ok, tracker, zoom or both",
    "feasible_mask": "bit k set when SHOT_TYPES[k] (ELS=bit 0 ... CU=bit 5) is feasible",
    **{
        f"ok_{s.value}": f"{s.value} (nominal coverage {s.coverage}) is feasible"
        for s in SHOT_TYPES
    },
    "tightest": "tightest feasible shot type, empty when none",
    "uav_e_m": "commanded UAV position (its setpoint for the frame), WCS east [m]",
    "uav_n_m": "... north [m]",
    "uav_u_m": "... up [m]",
    "target_e_m": "true target position, WCS east [m]",
    "target_n_m": "... north [m]",
    "target_u_m": "... up [m]",
    "focal_m": "the lens-clamped focal length of the planned coverage [m]",
    "prev_offset_per_m": "tracker rule: a_t = |o_t| / f_t, frame t's box offset per metre of "
    "focal length [px/m] (0 with the paper's rule and at a shot's first frame)",
    "box_u_px": "tracker rule: the box at frame t (the true target's image, where the tracker "
    "searches at t + 1 whatever the zoom), right of the principal point [px]",
    "box_v_px": "... below it [px]",
    "offset_px": "simulated: the true target's distance from the image centre (paper rule) or "
    "from the box (tracker rule) [px]",
    "p_fail": "P(tracking failure): the estimator's predicted Gaussian on the image",
    "lost": "simulated: offset_px > R_max with the lens-clamped focal length",
}


@dataclass(frozen=True, slots=True)
class PlanCheck:
    """Result of :func:`check_plan`.

    Attributes
    ----------
    plan : Plan
    target_name : str
        The trajectory's name (file, session and segment, or the synthetic cyclist).
    timeline : dict of str to ndarray, each of shape (K,)
        One row per judged frame (:data:`TIMELINE_COLUMNS`).
    type_reasons : ndarray of str, shape (K, 6)
        Why each shot type (ELS .. CU) is or is not feasible at each judged frame, in the
        ``reason`` column's words (``ok``, ``tracker``, ``zoom``, ``both``): the verdicts behind
        ``ok_<type>``, kept for the report (not a file column).
    shots : tuple of ShotCheck
    span_start : int
        Plan frame of row 0 of the arrays below (negative when history before plan time 0 was
        used).
    target_true, target_measured, uav_errors : ndarray, shape (S, 3)
        True and measured target positions and the UAV's fix errors over the frames the check
        used, WCS [m] (for the map and for replaying the fixes into the on-line monitor).
    """

    plan: Plan
    target_name: str
    timeline: dict[str, np.ndarray]
    type_reasons: np.ndarray
    shots: tuple[ShotCheck, ...]
    span_start: int
    target_true: FloatArray
    target_measured: FloatArray
    uav_errors: FloatArray
    governor: str | None = None  # the policy of check-plan --govern

    @property
    def fps(self) -> float:
        """Frame rate [Hz]."""
        return self.plan.estimator.fps

    @property
    def feasible(self) -> bool:
        """Every judged frame of every shot is feasible."""
        return all(s.infeasible_frames == 0 for s in self.shots)

    @property
    def exit_code(self) -> int:
        """0 when feasible throughout, 1 with infeasible intervals (2 is bad input: raised)."""
        return 0 if self.feasible else 1

    def summary(self) -> dict[str, Any]:
        """The JSON summary (no paths, no times: byte-stable)."""
        plan = self.plan
        tl = self.timeline
        return {
            "plan": Path(plan.source).name,
            "description": plan.description,
            "target": {
                "name": self.target_name,
                "kind": "track" if plan.target.track is not None else "synthetic",
                "start_s": plan.target.start_s,
                "radius_m": plan.target.radius,
            },
            "camera": plan.camera.build().name,
            "fps": self.fps,
            "noise": plan.noise.model_dump(mode="json"),
            "rule": plan.estimator.rule,
            "tracker": plan.estimator.tracker,
            "estimator": plan.estimator.summary_json(),
            "feasible": self.feasible,
            "exit_code": self.exit_code,
            "frames": len(tl["frame"]),
            "infeasible_frames": int(np.count_nonzero(~tl["feasible"])),
            "lost_frames": int(np.count_nonzero(tl["lost"])),
            "mean_p_fail": num(float(np.mean(tl["p_fail"]))) if len(tl["p_fail"]) else None,
            "shots": [shot_json(s) for s in self.shots],
            **(
                {"governor": governed_summary(tl, self.governor, self.fps)}
                if self.governor is not None
                else {}
            ),
        }

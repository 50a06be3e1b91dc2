"""Check a cinematography plan frame by frame before the flight (the batch checker).

:func:`check_plan` flies the plan in simulation against its target trajectory with the closed loop
of :mod:`uavcine.loop.simulation` (noisy fixes, prediction by uniform linear motion, TCS from the
estimated velocity, the UAV at the motion's planned position in it, look-at gimbal), one
estimator pass per shot (:func:`uavcine.loop.loop_state.estimate_loop`, the plan's estimator) on the
frames the shot covers plus the three frames of history the estimator needs, judged by
:func:`uavcine.loop.judging.judge_state` (and, with ``govern``, by the governor from the same
state: no estimator runs twice). For every judged frame t + 1 it records

* the planned shot's focal length f_s (Eq 14 or the exact silhouette, *not* clamped to the lens),
  its f_max (Eq 1 with the planned x_{t+1}, the estimated q_t and the R_max of the planned
  coverage) and the margin f_max / f_s - 1;
* whether the shot is feasible, and if not why: the tracker limit (f_s > f_max), the zoom range
  (f_s outside [f_min, f_max_lens]) or both;
* the feasible set of all six shot types (:func:`uavcine.model.feasibility.feasible_shots` at the
  same x and q), as a bitmask and six columns, and the tightest of them;
* the simulated ground truth of this noise draw: the true target's offset from the image centre
  and whether it left the search radius (``lost``), with the focal length clamped to the lens as
  the real camera would be.

Infeasible frames are grouped into intervals per shot, each with a suggested fix.

Can a change of distance fix the tracker limit?  To first order, no, for *either* R_max policy.
With the target displaced by q / F in one frame, Eq (1) is, for |q| / F << |x|,

    f_max ~= R_max s F |x| / |q_perp|,       f_s ~= c_s H s_y |x| / (2 R_t)   (Eq 14),

so f_max / f_s ~= 2 R_t R_max F s / (c_s H s_y |q_perp|): |x| cancels. The coverage fixes the ROI
radius in pixels (c_s H / 2), hence R_max (adaptive: a function of that radius; fixed: a
constant), hence the one-frame displacement the tracker tolerates, R_t R_max / r_px metres
whatever the distance. What remains are second-order terms: the depth of the displaced target,
F |x|^2 - q . x (relative size |q| / (F |x|), ~1e-3 at 30 m), and the exact silhouette,
sqrt(|x|^2 - R_t^2) / |x|. The checker therefore scales the planned position along the line of
sight, x -> lambda x (distance and altitude alike, the same view), for lambda in [1/4, 4], and
reports how much f_max / f_s moves (``tracker_sensitivity``): a tracker-limited interval gets a
distance only if one really works, and otherwise says so. When one works it is through the
second-order depth term (the deviation's component along the view), a property of this noise
draw rather than of the shot, and the note says so. The zoom range is different: f_s grows
linearly with distance, so the distances that bring f_s into [f_min, f_max_lens] are computed in
closed form (inverting Eq 14 or the silhouette).

Outputs (:func:`write_check`): the per-frame timeline as CSV (or Parquet when its name ends in
``.parquet``), ``summary.json``, and with ``report=True`` the pictures of
:mod:`uavcine.report.plan`. All are written atomically and are byte-identical between runs.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from uavcine.loop.judging import judge_state
from uavcine.loop.loop_state import estimate_loop
from uavcine.loop.protocol import clip_rng
from uavcine.model.motions import Motion
from uavcine.model.shots import SHOT_TYPES
from uavcine.preflight.fixes import (
    DEFAULT_MIN_DISTANCE_M,
    Fix,
    Interval,
    ShotContext,
    infeasible_intervals,
    judge_frames,
)
from uavcine.preflight.plan_govern import (
    GOVERN_COLUMNS,
    check_policy,
    govern_shot,
    governed_summary,
)
from uavcine.preflight.plan_json import ShotCheck, num, shot_json
from uavcine.preflight.plan_target import PlanTarget, load_target
from uavcine.preflight.plans import WARMUP_FRAMES, Plan, ShotSpec, check_merge_gap, load_plan
from uavcine.sources.sensors import GaussMarkovGNSS, measure
from uavcine.util.io import (
    atomic_path,
    deferred_renames,
    immediate_renames,
    write_json,
    write_table,
)
from uavcine.util.validation import FloatArray

__all__ = [
    "DEFAULT_MERGE_GAP_S",
    "TIMELINE_COLUMNS",
    "Fix",
    "Interval",
    "PlanCheck",
    "ShotCheck",
    "check_plan",
    "run_check_plan",
    "write_check",
    "write_timeline",
]

#: Infeasible runs at most this far apart [s] are reported as one interval (noise makes a
#: marginal shot flicker frame by frame; a director wants the stretch, not every frame).
DEFAULT_MERGE_GAP_S = 0.5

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


def check_plan(
    plan: Plan,
    target: PlanTarget | None = None,
    *,
    merge_gap_s: float = DEFAULT_MERGE_GAP_S,
    min_distance_m: float = DEFAULT_MIN_DISTANCE_M,
    govern: str | None = None,
) -> PlanCheck:
    """Fly a plan in simulation; judge each frame's f_s against f_max, the lens and 6 shot types.

    Infeasible frames form intervals per shot, each with a suggested fix.

    Parameters
    ----------
    plan : Plan
        A validated plan (:func:`uavcine.preflight.plans.load_plan`).
    target : PlanTarget, optional
        Its target trajectory, if already loaded (:func:`uavcine.preflight.plans.load_target`).
    merge_gap_s : float
        Runs of infeasible frames at most this far apart [s] form one interval (0: every run
        is its own interval). The timeline keeps every frame.
    min_distance_m : float
        Minimum safe distance to the target [m]: no suggested fix flies closer, at any frame
        (:data:`uavcine.preflight.fixes.DEFAULT_MIN_DISTANCE_M`).
    govern : str, optional
        A shot governor's policy (:data:`uavcine.governing.policies.POLICIES`): the timeline then
        also says what the drone would shoot under it (:mod:`uavcine.preflight.plan_govern`).

    Returns
    -------
    PlanCheck

    Raises
    ------
    PlanError
        If the target trajectory cannot be loaded or a shot does not fit in it.
    """
    tgt = target if target is not None else load_target(plan)
    if govern is not None:
        check_policy(govern)
    traj = tgt.trajectory
    est = plan.estimator
    fps = est.fps
    config = plan.simulation_config()
    camera = config.camera
    policy = config.r_max
    spec = est.spec()
    sigma = plan.noise.axis_sigma("target")
    uav_sigma = plan.noise.axis_sigma("uav")  # counted where it does not cancel (the loop's call)
    merge = round(check_merge_gap(merge_gap_s) * fps)

    # Trajectory frames [first, last] of each shot, and the judged ones (after the warm-up).
    spans = []
    for shot in plan.shots:
        a, b = shot.frames(fps)
        spans.append((tgt.index(a), max(tgt.index(a), WARMUP_FRAMES), tgt.index(b)))
    lo = max(0, min(judged for _, judged, _ in spans) - WARMUP_FRAMES)
    lo = min(lo, tgt.origin)
    hi = max(tgt.index(plan.end_frame), max(b for _, _, b in spans))

    # Noise drawn once over the whole span (a correlated receiver stays correlated across shots),
    # seeded by the plan's seed and the trajectory's name (evaluation.py's clip seeding).
    times = np.arange(lo, hi + 1) / fps
    rng = clip_rng(est.seed, traj.name)
    model = plan.noise.unit_model()
    z_target = model.sample(times, rng) * np.asarray(plan.noise.scales("target"))
    z_uav = model.sample(times, rng) * np.asarray(plan.noise.scales("uav"))
    true = traj.position[lo : hi + 1]
    measured = true + z_target
    if plan.noise.model == "gnss":
        # As in evaluation.py: a held 10 Hz fix is also late, by up to one receiver period; the
        # lag is the truth at the held fix's epoch minus the truth now.
        held = GaussMarkovGNSS(sigma_markov=0.0, sigma_white=0.0)
        measured = measured + (measure(true, times, held, np.random.default_rng(0)) - true)

    rows: list[dict[str, np.ndarray]] = []
    shots: list[ShotCheck] = []
    for i, (shot, (first, judged, last)) in enumerate(zip(plan.shots, spans, strict=True)):
        name = plan.shot_name(i)
        motion = shot.motion.build()
        cov = shot.coverage_value
        n_judged = max(0, last - judged + 1)
        if n_judged == 0:
            shots.append(_empty_shot(i, name, shot, last - first + 1))
            continue
        w0 = judged - WARMUP_FRAMES - lo  # window start, local index
        w1 = last - lo + 1
        # The loop judges window frames 3.. at clip times 3/fps..; the shot's clock is 0 at its
        # first frame, so shift the motion by the frames between the window start and the shot's.
        clock = _ShiftedMotion(motion, (judged - WARMUP_FRAMES - first) / fps)
        # The UAV's receiver error moves the camera. The paper rule's ground truth sees the true
        # and the predicted target from that same camera, where it cancels to first order; the
        # tracker rule's compares with the box seen from frame t's camera, where it does not:
        # P(failure) counts it for that rule only (docs/model.md, "P(failure) calibration").
        state = estimate_loop(
            true[None, w0:w1],
            measured[None, w0:w1],
            z_uav[None, w0:w1],
            cast(Motion, clock),
            config,
            {est.q_estimator: spec},
            sigma=sigma,
            uav_sigma=uav_sigma,
        )[est.q_estimator]
        verdict = judge_state(state, cov)
        res = verdict.result()
        x = res.x_plan
        heading = res.heading[0]
        q = res.q[0]
        box = res.box_offset_px[0]
        focal = res.focal_length[0]
        # a_t = |o_t| / f_t (a column for the record; the rule takes the box o_t itself).
        a_t = np.zeros(len(focal))
        a_t[1:] = np.hypot(box[1:, 0], box[1:, 1]) / focal[:-1]
        cols = judge_frames(
            x,
            q,
            cov,
            camera,
            policy,
            plan.target.radius,
            fps,
            est.exact_focal,
            rule=est.rule,
            box=box,
        )
        frames = np.arange(judged, last + 1) - tgt.origin
        m = len(frames)
        commanded = res.setpoint[0]
        cols.update(
            {
                "frame": frames,
                "t_s": frames / fps,
                "shot_index": np.full(m, i),
                "shot": np.full(m, name),
                "motion": np.full(m, motion.motion_type.value),
                "shot_type": np.full(m, shot.shot_type.value),
                "coverage": np.full(m, cov),
                "heading_rad": heading,
                "uav_e_m": commanded[:, 0],
                "uav_n_m": commanded[:, 1],
                "uav_u_m": commanded[:, 2],
                "target_e_m": true[w0 + WARMUP_FRAMES : w1, 0],
                "target_n_m": true[w0 + WARMUP_FRAMES : w1, 1],
                "target_u_m": true[w0 + WARMUP_FRAMES : w1, 2],
                "focal_m": focal,
                "prev_offset_per_m": a_t,
                "box_u_px": box[:, 0],
                "box_v_px": box[:, 1],
                "offset_px": res.offset_px[0],
                "p_fail": verdict.p_fail[0],
                "lost": res.failure[0],
            }
        )
        if govern is not None:
            cols.update(
                govern_shot(
                    res,
                    state,
                    true[None, w0:w1],
                    measured[None, w0:w1],
                    z_uav[None, w0:w1],
                    requested=cov,
                    sigma=float(np.max(sigma)),
                    policy=govern,
                )
            )
        rows.append(cols)
        ctx = ShotContext(
            cov, camera, policy, plan.target.radius, fps, est.exact_focal, min_distance_m, est.rule
        )
        fixes = infeasible_intervals(cols, x, q, ctx, merge, (a_t, box))
        shots.append(
            ShotCheck(
                index=i,
                name=name,
                motion=motion.motion_type.value,
                shot_type=shot.shot_type,
                coverage=cov,
                start_s=shot.start,
                end_s=shot.end,
                frames=m,
                warmup_frames=judged - first,
                infeasible_frames=int(np.count_nonzero(~cols["feasible"])),
                lost_frames=int(np.count_nonzero(cols["lost"])),
                min_margin=float(np.min(cols["margin"])),
                mean_p_fail=float(np.mean(cols["p_fail"])),
                intervals=fixes,
            )
        )
    columns = [*TIMELINE_COLUMNS, *(GOVERN_COLUMNS if govern is not None else ())]
    timeline = {c: _concat([r[c] for r in rows], c) for c in columns}
    return PlanCheck(
        plan=plan,
        target_name=traj.name,
        timeline=timeline,
        shots=tuple(shots),
        span_start=lo - tgt.origin,
        target_true=true,
        target_measured=measured,
        uav_errors=z_uav,
        governor=govern,
    )


@dataclass(frozen=True, slots=True)
class _ShiftedMotion:
    """A motion model on a shifted clock: ``position(t) = motion.position(t + offset)``."""

    motion: Motion
    offset: float

    def position(self, t: ArrayLike) -> FloatArray:
        return self.motion.position(np.asarray(t, dtype=np.float64) + self.offset)


def _empty_shot(index: int, name: str, shot: ShotSpec, warmup: int) -> ShotCheck:
    """A ShotCheck with no judged frames (the whole shot is in the estimator's warm-up)."""
    return ShotCheck(
        index=index,
        name=name,
        motion=shot.motion.motion_type.value,
        shot_type=shot.shot_type,
        coverage=shot.coverage_value,
        start_s=shot.start,
        end_s=shot.end,
        frames=0,
        warmup_frames=warmup,
        infeasible_frames=0,
        lost_frames=0,
        min_margin=None,
        mean_p_fail=None,
        intervals=(),
    )


def _concat(parts: Sequence[np.ndarray], column: str) -> np.ndarray:
    if parts:
        return np.concatenate(parts)
    kinds = {"shot": str, "motion": str, "shot_type": str, "reason": str, "tightest": str}
    kinds |= {"governed_shot": str}
    return np.zeros(0, dtype=kinds.get(column, float))


# --- files --------------------------------------------------------------------------------------


def write_timeline(timeline: dict[str, np.ndarray], path: str | os.PathLike[str]) -> Path:
    """Write the per-frame timeline atomically (:func:`uavcine.util.io.write_table`): Parquet if
    the name ends in ``.parquet``, else CSV. Returns the path."""
    extra = [c for c in GOVERN_COLUMNS if c in timeline]
    return write_table(timeline, [*TIMELINE_COLUMNS, *extra], path)


def write_check(
    check: PlanCheck,
    out_dir: str | os.PathLike[str],
    *,
    timeline: str = "timeline.csv",
    report: Callable[[PlanCheck, Path], Mapping[str, Path]] | None = None,
) -> dict[str, Path]:
    """Write the timeline, ``summary.json`` and the report's files into ``out_dir``, all or none.

    Every file is first written into a temporary folder inside ``out_dir``; only when all of
    them are written, and none of their names in ``out_dir`` is taken by a folder, are they
    renamed into place. A failure leaves ``out_dir`` as it was (and removes it if it was made
    for this).

    Parameters
    ----------
    check : PlanCheck
        The check to write.
    out_dir : path
        The output folder (created if needed).
    timeline : str
        File name of the timeline (``.csv`` or ``.parquet``).
    report : callable, optional
        ``report(check, folder) -> {key: path}`` writes the pictures into ``folder``, e.g.
        :func:`uavcine.report.plan.write_plan_report` (the pre-flight layer does not import the
        report layer: the caller passes it).

    Returns
    -------
    dict of str to Path
        ``timeline``, ``summary`` and the report's keys (``timeline_png``, ``map_png``, ``html``).
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{out}: exists and is not a folder")
    for key, name in (("timeline", timeline), ("summary", "summary.json")):
        if (out / name).is_dir():  # fail before the work (the report's names are checked later)
            raise IsADirectoryError(f"{out / name}: is a folder, so the {key} cannot be written")
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".check-", suffix=".tmp", dir=out))
    done = False
    try:
        with immediate_renames():  # the staging folder's files are there at once
            staged = {"timeline": write_timeline(check.timeline, staging / timeline)}
            write_json(staging / "summary.json", check.summary())
            staged["summary"] = staging / "summary.json"
            if report:
                staged.update(report(check, staging))
        final = {key: out / path.name for key, path in staged.items()}
        for key, path in final.items():
            if path.is_dir():
                raise IsADirectoryError(f"{path}: is a folder, so the {key} cannot be written")
        # Each file moves beside its name and all are renamed together (with the run's other
        # files when the caller defers the renames: uavcine.util.io.deferred_renames).
        with deferred_renames():
            for key, path in staged.items():
                with atomic_path(final[key]) as tmp:
                    os.replace(path, tmp)
        done = True
        return final
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if created and not done and not any(out.iterdir()):
            out.rmdir()


def run_check_plan(
    plan_path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    *,
    timeline: str = "timeline.csv",
    report: Callable[[PlanCheck, Path], Mapping[str, Path]] | None = None,
    merge_gap_s: float = DEFAULT_MERGE_GAP_S,
) -> int:
    """Load, check and write a plan's check; the CLI's exit code.

    Parameters
    ----------
    plan_path : path
        The plan file (YAML or JSON).
    out_dir : path, optional
        Output folder; default ``out/<plan stem>`` under the working directory.
    timeline : str
        File name of the timeline in ``out_dir`` (``.csv`` or ``.parquet``).
    report : callable, optional
        Also write the pictures and the HTML report with it (see :func:`write_check`; pass
        :func:`uavcine.report.plan.write_plan_report`).
    merge_gap_s : float
        See :func:`check_plan`; finite, in [0, :data:`uavcine.preflight.plans.MAX_PLAN_TIME_S`].

    Returns
    -------
    int
        0 when the plan is feasible at every judged frame, 1 when it has infeasible intervals.

    Raises
    ------
    PlanError
        Bad input (the CLI's exit code 2).
    """
    merge_gap_s = check_merge_gap(merge_gap_s)
    plan = load_plan(plan_path)
    check = check_plan(plan, merge_gap_s=merge_gap_s)
    folder = Path(out_dir) if out_dir is not None else Path("out") / Path(plan_path).stem
    write_check(check, folder, timeline=timeline, report=report)
    return check.exit_code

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

The result, its timeline's columns and its JSON summary are :mod:`uavcine.preflight.plan_result`'s;
the files (:func:`uavcine.preflight.plan_output.write_check`: the per-frame timeline as CSV, or
Parquet when its name ends in ``.parquet``, ``summary.json`` and the report's pictures) are
:mod:`uavcine.preflight.plan_output`'s, written all or none and byte-identical between runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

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
from uavcine.preflight.plan_govern import GOVERN_COLUMNS, check_policy, govern_shot
from uavcine.preflight.plan_json import ShotCheck
from uavcine.preflight.plan_result import TIMELINE_COLUMNS, PlanCheck
from uavcine.preflight.plan_target import PlanTarget, load_target
from uavcine.preflight.plans import WARMUP_FRAMES, Plan, ShotSpec, check_merge_gap
from uavcine.sources.sensors import GaussMarkovGNSS, measure
from uavcine.util.validation import FloatArray

__all__ = [
    "DEFAULT_MERGE_GAP_S",
    "TIMELINE_COLUMNS",
    "Fix",
    "Interval",
    "PlanCheck",
    "ShotCheck",
    "check_plan",
]

#: Infeasible runs at most this far apart [s] are reported as one interval (noise makes a
#: marginal shot flicker frame by frame; a director wants the stretch, not every frame).
DEFAULT_MERGE_GAP_S = 0.5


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
    radius_model = config.r_max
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
            radius_model,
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
            coverage=cov,
            camera=camera,
            radius_model=radius_model,
            radius=plan.target.radius,
            fps=fps,
            exact=est.exact_focal,
            min_distance=min_distance_m,
            rule=est.rule,
        )
        fixes = infeasible_intervals(cols, x, q, ctx, merge, box)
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
    why = [_concat([r[f"why_{s.value}"] for r in rows], "reason") for s in SHOT_TYPES]
    return PlanCheck(
        plan=plan,
        target_name=traj.name,
        timeline=timeline,
        type_reasons=np.stack(why, axis=-1),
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

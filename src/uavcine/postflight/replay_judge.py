"""One stretch of a replayed flight judged through the closed loop's own path
(:func:`judge_stretch`): one estimator pass over the subject's track with the camera where the
log says the drone was, judged for every shot type and for the recorded zoom at once."""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import cast

import numpy as np

from uavcine.estimation.estimators import ESTIMATORS
from uavcine.estimation.names import parse_estimator
from uavcine.estimation.readings import paper_prediction
from uavcine.loop.judging import judge_state
from uavcine.loop.loop_state import estimate_loop
from uavcine.loop.placement import headings, pitched_to, tcs_from_wcs_yaw
from uavcine.model.feasibility import judge, tightest_shot
from uavcine.model.motions import Motion
from uavcine.model.shots import coverage_for_focal_length, focal_length_for_coverage
from uavcine.postflight.replay_motion import motion_labels
from uavcine.postflight.replay_options import ReplayOptions
from uavcine.postflight.replay_uncertainty import distance_halfwidth, sure_verdicts
from uavcine.postflight.replay_why import f_max_with_zoom, why_not
from uavcine.util.validation import FloatArray

__all__ = ["CLIP_FRAMES", "judge_stretch"]

#: Coverage-frames per judgement of :func:`judge_stretch` (~13 MB per 18 000): the peak
#: memory of a long stretch grows with its length, not with its length times the shot types.
CLIP_FRAMES = 40_000

#: Closest camera distance judged, in subject radii (the exact silhouette needs |x| > R_t).
_CLOSE = 1.01


@dataclass(frozen=True, slots=True)
class _Recorded:
    """The drone's recorded positions in the predicted TCS as the loop's "motion": the loop
    places the camera at ``position(t)`` of the judged frames, i.e. where the drone was."""

    x: FloatArray  # (M, 3) [m]

    def position(self, t: np.ndarray) -> FloatArray:
        if np.shape(t) != self.x.shape[:1]:
            raise ValueError(f"the recorded motion has {len(self.x)} frames, not {np.shape(t)}")
        return self.x


def judge_stretch(
    p_d: FloatArray,
    p_s: FloatArray,
    focal: FloatArray,
    opt: ReplayOptions,
    pitch: FloatArray | None = None,
) -> dict[str, np.ndarray]:
    """The feasibility columns of one stretch, through the closed loop's own path.

    ``p_d``, ``p_s`` (N, 3) are the drone's and the subject's positions on the frame grid, in
    one ENU frame [m]; ``focal`` (N,) the recorded focal length [m] (NaN where not recorded);
    ``pitch`` (N,) the logged gimbal pitch [rad, up positive] (NaN or None where not logged):
    where logged, the camera's optical axis has that elevation (in the azimuth of its aim,
    :func:`uavcine.loop.placement.pitched_to`), so the tracker's box at t (the tracker rule's
    a_t and its border cut) and P(failure)'s mean are the subject's image in the camera as it
    actually pointed.
    Decisions are t = 2 .. N-2 about the judged frames t + 1 = 3 .. N-1 (M = N - 3 rows).

    The estimator runs once (:func:`uavcine.loop.loop_state.estimate_loop`): the subject's
    track is both the truth and what the estimator sees, the camera is the drone's recorded
    position (the loop's heading and ULM prediction, the drone in that TCS as the placement,
    no UAV error) looking at the predicted position. That state is judged
    (:func:`uavcine.loop.judging.judge_state`) for every shot type (the camera zoomed to its
    f_s) and for the recorded zoom at once, one row each. So f_max comes from the rule's one
    function (:func:`uavcine.model.feasibility.rule_f_max`), the tracker rule's box from
    :func:`uavcine.loop.placement.with_tracker_state` (the subject's image at t, the reach cut
    at the frame border), P(failure) from the estimator's Gaussian, as in every other tool.
    """
    fps, cam, radius = opt.fps, opt.camera, opt.target_radius
    config = opt.simulation_config()
    exact = config.exact_focal  # the loop's f_s: the exact silhouette
    try:
        heading = headings(p_s[None], config)[0]
    except ValueError:  # the subject never moves: its TCS has no course (f_max does not care)
        config = replace(config, min_heading_speed=0.0)
        heading = headings(p_s[None], config)[0]
    p_ulm = paper_prediction(p_s, fps).position  # (M, 3)
    x = tcs_from_wcs_yaw(p_d[3:] - p_ulm, np.cos(heading), np.sin(heading))
    x = np.where(np.linalg.norm(x, axis=-1, keepdims=True) > 1e-6, x, [0.0, 0.0, 1e-6])
    # A camera inside the subject's sphere has no silhouette: judged at the sphere's edge, and
    # nothing is feasible there.
    inside_sphere = np.linalg.norm(x, axis=-1) <= _CLOSE * radius
    x = np.where(
        inside_sphere[:, None],
        x * (_CLOSE * radius / np.linalg.norm(x, axis=-1, keepdims=True)),
        x,
    )
    name = opt.q_estimator
    spec = parse_estimator(name)
    estimator = {name: ESTIMATORS["paper"] if spec is None else spec}
    # One estimator pass over the track (the truth and what the estimator sees), the camera
    # where the log says the drone was; every shot type and the recorded zoom are judged on it.
    track = p_s[None]
    state = estimate_loop(
        track,
        track,
        np.zeros_like(track),
        cast(Motion, _Recorded(x)),
        config,
        estimator,
        sigma=opt.sigma,
        uav_sigma=opt.uav_sigma,
        aim="estimate",
    )[name]
    # The camera looks at the estimator's own prediction (the ULM point for the paper's
    # readings): the drone in that TCS.
    x = state.pose.x_plan
    if pitch is not None and np.isfinite(pitch[3:]).any():
        state = replace(state, pose=pitched_to(state.pose, pitch[3:]))
    rx = opt.receivers()
    if rx is not None:  # the receivers' frame-to-frame change moves the image too
        est = state.estimate
        state = replace(state, estimate=replace(est, variance=est.variance + rx.step_variance))
    dist_x = np.linalg.norm(x, axis=-1)
    m, n_shots = len(x), len(opt.shots)
    focal = focal[3:]
    has = np.isfinite(focal)
    cov_used = np.where(
        has,
        coverage_for_focal_length(
            np.where(has, focal, 1.0), dist_x, radius, camera=cam, exact=exact
        ),
        np.nan,
    )
    cov_shots = np.array([s.coverage for s in opt.shots])
    rows = [np.full(m, c) for c in cov_shots]
    if has.any():  # the recorded zoom's clip (the widest coverage where none is recorded)
        rows.append(np.where(has, cov_used, cov_shots[0]))
    coverage = np.stack(rows)  # (C, M): the loop broadcasts the coverage against (C, M)
    # The judgements are independent: at most CLIP_FRAMES coverage-frames at a time.
    per_call = max(1, CLIP_FRAMES // max(m, 1))
    parts = [judge_state(state, coverage[k : k + per_call]) for k in range(0, len(rows), per_call)]
    f_max_all = np.concatenate([j.f_max for j in parts])
    p_fail_all = np.concatenate([j.p_fail for j in parts])
    focal_all = np.concatenate([j.loop.focal for j in parts])
    r_all = np.concatenate([j.loop.r_max for j in parts])
    box_all = np.concatenate([j.loop.box for j in parts])
    over_all = np.concatenate([j.predicted_failure for j in parts])
    del parts  # the judgements' geometry: not held through the zoom question's judgement
    q = state.q_tcs[0]
    f_s = focal_length_for_coverage(cov_shots[:, None], dist_x, radius, camera=cam, exact=exact)
    tracker_ok, zoom_ok = judge(f_s, f_max_all[:n_shots], cam.focal_min, cam.focal_max)
    feasible = (tracker_ok & zoom_ok & ~inside_sphere).T  # (M, S)
    # The second question: with a zoom that reaches f_s, would the tracker have held it?
    f_zoom = f_max_with_zoom(state, coverage[:n_shots], f_s, f_max_all[:n_shots], per_call)
    judged = ~inside_sphere & ~np.isnan(f_s) & ~np.isnan(f_zoom)
    held = (f_s <= f_zoom) & (f_zoom > 0) & judged
    why = why_not(feasible.T, held, zoom_ok, judged, f_zoom, cam)
    half = np.zeros(m) if rx is None else distance_halfwidth(x, rx.sigma)
    sure = sure_verdicts(
        held, cov_shots, dist_x, half, cam, radius=radius, exact=exact,
        closest=_CLOSE * radius,
    )  # fmt: skip
    tight = tightest_shot(feasible)
    # The main columns: the recorded zoom where recorded, else the tightest feasible type
    # (the widest when none).
    main = np.where(has, n_shots, np.where(tight >= 0, tight, 0))
    at = (main, np.arange(m))
    box = box_all[at]
    f_main = focal_all[at]
    over = has & over_all[at]
    names = np.array([s.value for s in opt.shots] + [""])
    cols: dict[str, np.ndarray] = {
        "x1_m": x[:, 0],
        "x2_m": x[:, 1],
        "x3_m": x[:, 2],
        "heading_rad": heading,
        "q1_mps": q[:, 0],
        "q2_mps": q[:, 1],
        "q3_mps": q[:, 2],
        "f_max_m": f_max_all[at],
        "r_max_px": r_all[at],
        "tightest_shot": names[tight],
        "focal_used_m": focal,
        "coverage_used": cov_used,
        "focal_m": f_main,
        "prev_offset_per_m": np.hypot(box[:, 0], box[:, 1]) / f_main,
        "box_u_px": box[:, 0],
        "box_v_px": box[:, 1],
        "p_fail": p_fail_all[at],
        "distance_pm95_m": half,
        "over_limit": over,
        "motion_like": motion_labels(x, fps),
    }
    for k, s in enumerate(opt.shots):
        cols[f"ok_{s.value}"] = feasible[:, k]
        cols[f"held_{s.value}"] = held[k]
        cols[f"why_{s.value}"] = why[k]
        cols[f"sure_{s.value}"] = sure[k]
        cols[f"f_s_{s.value}_m"] = f_s[k]
        cols[f"f_max_{s.value}_m"] = f_max_all[k]
        cols[f"p_fail_{s.value}"] = p_fail_all[k]
    return cols

"""The shot governor's batch path: every candidate focal length's verdicts from one closed loop.

For a fixed camera pose an image offset is exactly linear in the focal length (a pixel is
f x / z / s), and the camera pose of the closed loop does not depend on the shot. So one run of
:mod:`uavcine.loop.simulation` gives, per clip and frame, the target's image displacement *per
metre of focal length* [px/m]:

* ground truth, rule ``paper``: d = |u(p_{t+1}) - u(p^_{t+1})| (the loop's ``offset_px`` / f);
  rule ``tracker``: the tracker searches at its box o_t = f_t u(p_t) in pixels whatever the
  zoom (docs/model.md), so a governed sequence loses the target where
  |f_{t+1} u(p_{t+1}) - f_t u(p_t)| > R (:meth:`GovernorInputs.failure`), both offsets from the
  principal point, frame t's seen by frame t's camera, u = the image offset per metre. A
  candidate is judged as held since t (f_t = f_{t+1} = f: d = |u(p_{t+1}) - u(p_t)|, the
  displacement f d; the distance's own zoom, ~0.1 % a frame, is left out);
* a failure at focal length f: f d > R(c(f)), R the radius model at the achieved coverage
  c(f) (:func:`uavcine.model.shots.coverage_for_focal_length`);
* the rule's verdict: :func:`uavcine.model.feasibility.rule_f_max` with R(c(f)) (and, for
  ``tracker``, the exact limit with the held candidate's box f u(p_t)), judged by
  :func:`uavcine.model.feasibility.judge`;
* P(failure | f): an estimator's Gaussian of the offset scales with f (mean f m1, covariance
  f^2 S1, :mod:`uavcine.loop.estimator_loop`'s projection for the commanded pose; the UAV
  receiver's variance added for ``tracker`` only, where it does not cancel), so
  P = :func:`uavcine.estimation.failure.disk_exceedance`(m1, S1, R(c(f)) / f) (the Rice
  survival where S1 is isotropic, as the on-line :class:`~uavcine.onboard.governor.
  ShotGovernor` computes it). For ``tracker``
  the mean is m1 - u(p_t) (the tracker searches about its previous box).

:func:`governor_inputs` builds these for a grid of candidate coverages, :func:`govern` runs a
policy of :mod:`uavcine.governing.policies` and scores the governed focal lengths.

Under ``aim: visual`` the ground truth is the same, seen by the servoed camera (the loop's own
``cam_from_wcs``; rule ``paper``: the offset from the image centre, where nothing aims), and the
rule's verdict and P(failure) of each candidate are :func:`uavcine.loop.judging.judge_state`'s:
the servoed rule's f_max (the servo's attitude at t + 1 and the UAV's fix, docs/model.md, "The
servoed gimbal and its rule") and its P(failure), judged over the candidate grid at once.

Scale invariance: with a reach proportional to the ROI (the paper's w k r while the search region
fits, k = 1, i.e. c <= 1 / w; the provisional KCF model 1.03 r), f d > R(c(f)) does not depend on
f at all: zooming out shrinks the displacement and the reach alike. A governor gains only where
the reach is cut (the frame border, the paper's k < 1 at MCU and CU, a tracker's cap) or fixed
in pixels (an intercept), docs/governor.md.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from uavcine.estimation.estimators import ESTIMATORS, EstimatorSpec, estimate
from uavcine.estimation.failure import disk_exceedance
from uavcine.governing import policies as pol
from uavcine.governing.candidates import SHOT_EDGE_TOL, candidate_grid
from uavcine.loop.config import ClosedLoopResult, SimulationConfig
from uavcine.loop.judging import image_gaussian, judge_state
from uavcine.loop.loop_state import LoopState
from uavcine.loop.params import TOOL_DEFAULTS
from uavcine.model.camera import Camera
from uavcine.model.feasibility import RULES, RMaxPolicy, judge, rule_f_max, rule_radius
from uavcine.model.geometry import look_at_rotation, tcs_from_wcs_rotation
from uavcine.model.shots import (
    coverage_for_focal_length,
    focal_length_for_coverage,
    shot_indices_for_coverage,
)
from uavcine.model.tracker_models import TrackerModel
from uavcine.util.validation import FloatArray

__all__ = ["Governed", "GovernorInputs", "govern", "governor_inputs"]


@dataclass(frozen=True, slots=True)
class GovernorInputs:
    """Per-candidate verdicts of one closed loop (module docstring); (C, M, K) for C clips,
    M frames, K candidate coverages ``grid`` (widest first; the requested shot last)."""

    config: SimulationConfig
    radius_model: RMaxPolicy
    rule: str
    grid: FloatArray  # (K,)
    is_level: np.ndarray  # (K,) bool
    distance: FloatArray  # (M,) planned camera-to-target distance [m]
    displacement_per_m: FloatArray  # (C, M) ground truth d [px/m]
    box_per_m: FloatArray  # (C, M, 2) the tracker's box at t per metre of focal length (tracker)
    rule_ok: np.ndarray  # (C, M, K)
    p_fail: FloatArray  # (C, M, K)
    fail: np.ndarray  # (C, M, K)
    # The estimator's image offset per metre of f [px/m] and its covariance [px^2/m^2] for the
    # commanded look-at pose; NaN under aim visual (its P(failure) is judging's, per candidate).
    mean_per_m: FloatArray  # (C, M, 2)
    cov_per_m: FloatArray  # (C, M, 2, 2)
    seen: np.ndarray  # (C, M) bool: the estimate is in front of the camera
    next_per_m: FloatArray  # (C, M, 2) the true target's image at t + 1 per metre [px/m]

    @property
    def requested(self) -> float:
        return float(self.grid[-1])

    @property
    def levels(self) -> FloatArray:
        out: FloatArray = self.grid[self.is_level]
        return out

    def focal(self, coverage: FloatArray) -> FloatArray:
        """Focal length [m] commanded for ``coverage`` (C, M), clamped to the lens."""
        cam, cfg = self.config.camera, self.config
        f = focal_length_for_coverage(
            coverage, self.distance, cfg.target_radius, camera=cam, exact=cfg.exact_focal
        )
        return np.clip(f, cam.focal_min, cam.focal_max)

    def achieved(self, focal: FloatArray) -> FloatArray:
        """The coverage that ``focal`` (C, M) gives."""
        cfg = self.config
        return coverage_for_focal_length(
            focal, self.distance, cfg.target_radius, camera=cfg.camera, exact=cfg.exact_focal
        )

    def reach(self, focal: FloatArray, coverage: FloatArray) -> FloatArray:
        """The rule's radius R [px] at focal lengths ``focal`` giving ``coverage``, (C, M) or
        (C, M, K) with a trailing candidate axis; a tracker model's reach is cut by the
        distance from the box (o_t scaled to ``focal``) to the nearest frame border."""
        return _reach(self.radius_model, self.config.camera, focal, coverage, self.box_per_m)

    def p_failure(self, focal: FloatArray) -> FloatArray:
        """P(failure) at focal lengths (C, M): the Gaussian per metre of focal length against
        R(c(f)) / f, as for the candidates (``aim: gnss`` only: the servoed gimbal's P(failure)
        is judged per candidate, ``p_fail``)."""
        if self.config.aim == "visual":
            raise ValueError(
                "p_failure(focal) is the look-at pose's: under aim 'visual' use p_fail"
            )
        r = self.reach(focal, self.achieved(focal))
        rho = np.where(r > 0, r / focal, 0.0)
        p = disk_exceedance(self.mean_per_m, self.cov_per_m, rho)
        out: FloatArray = np.where(self.seen, p, 1.0)
        return out

    def failure(self, focal: FloatArray) -> np.ndarray:
        """The ground truth of a sequence of focal lengths (C, M): the offset beyond R(c(f))
        (rule ``paper``: f d), or the displacement from the box where the tracker searches,
        |f_{t+1} u(p_{t+1}) - f_t u(p_t)| (rule ``tracker``: the box stays in pixels on a
        zoom step)."""
        f = np.asarray(focal, dtype=np.float64)
        if self.rule != "tracker":
            out: np.ndarray = f * self.displacement_per_m > self.reach(f, self.achieved(f))
            return out
        f_prev = np.empty_like(f)
        f_prev[:, 0] = 0.0  # the first decision's box is on the centre (box_per_m = 0)
        f_prev[:, 1:] = f[:, :-1]
        # The reach cut at the border by the box where it is: f_t u(p_t).
        cam = self.config.camera
        r = _reach(self.radius_model, cam, f, self.achieved(f), self.box_per_m, box_focal=f_prev)
        with np.errstate(invalid="ignore"):
            d = f[..., None] * self.next_per_m - f_prev[..., None] * self.box_per_m
            jump = np.hypot(d[..., 0], d[..., 1])
        out = np.where(np.isfinite(jump), jump, np.inf) > r
        return out


def _reach(
    radius_model: RMaxPolicy,
    camera: Camera,
    focal: FloatArray,
    coverage: FloatArray,
    box_per_m: FloatArray,
    *,
    box_focal: FloatArray | None = None,
) -> FloatArray:
    """R [px] (see :meth:`GovernorInputs.reach`); ``box_per_m`` (C, M, 2) [px/m]: the radius
    model at the ROI of ``coverage``, cut at the frame border by the box at ``box_focal``
    (default ``focal``: a candidate held since t) (:func:`uavcine.model.feasibility.
    rule_radius`)."""
    h = camera.height_px
    roi = np.asarray(coverage) * h / 2.0
    if not isinstance(radius_model, TrackerModel):
        return rule_radius(radius_model, roi, camera.width_px, h)
    f = np.asarray(focal if box_focal is None else box_focal, dtype=np.float64)
    box = box_per_m if f.ndim == box_per_m.ndim - 1 else box_per_m[:, :, None, :]
    return rule_radius(
        radius_model, roi, camera.width_px, h, rule="tracker", box_px=f[..., None] * box
    )


def _image_per_metre(
    rot: FloatArray, origin: FloatArray, points: FloatArray, pixel: tuple[float, float]
) -> tuple[FloatArray, np.ndarray]:
    """Image offsets from the principal point per metre of focal length [px/m], (C, M, 2), of
    ``points`` (C, M, 3) seen from ``origin`` with rotation ``rot`` (C, M, 3, 3); and whether
    each is in front of the camera."""
    pc = np.einsum("cmij,cmj->cmi", rot, points - origin)
    depth = pc[..., 2]
    front = depth > 0
    d = np.where(front, depth, 1.0)
    return np.stack([pc[..., 0] / d / pixel[0], pc[..., 1] / d / pixel[1]], axis=-1), front


def governor_inputs(
    result: ClosedLoopResult,
    true_positions: FloatArray,
    measured_positions: FloatArray,
    uav_errors: FloatArray,
    config: SimulationConfig,
    *,
    requested: float,
    radius_model: RMaxPolicy | None = None,
    rule: str | None = None,
    estimator: str | EstimatorSpec | None = None,
    state: LoopState | None = None,
    verdict: LoopState | None = None,
    sigma: float,
    sigma_t: FloatArray | None = None,
    grid: tuple[FloatArray, np.ndarray] | None = None,
) -> GovernorInputs:
    """Every candidate's rule verdict, P(failure) and ground truth from one closed loop.

    Parameters
    ----------
    result : ClosedLoopResult
        The loop (any shot: the camera poses do not depend on it), (C, M) arrays.
    true_positions, measured_positions, uav_errors : ndarray, shape (C, M + 3, 3)
        Its inputs [m].
    config : SimulationConfig
        Its configuration.
    requested : float
        The requested shot's coverage.
    radius_model : RMaxPolicy, optional
        R(c) [px]; default ``config.r_max``.
    rule : {"paper", "tracker"}, optional
        Default ``config.rule``.
    estimator : str or EstimatorSpec, optional
        Name in :data:`uavcine.estimation.estimators.ESTIMATORS` (not ``paper``), or the
        estimator itself (e.g. a ``polyfit-N``), whose Gaussian gives P(failure); default the
        tools' (:data:`~uavcine.loop.params.TOOL_DEFAULTS`). Not with ``state``.
    state : LoopState, optional
        The loop's own state (:func:`uavcine.loop.loop_state.estimate_loop`): its estimate
        (whatever estimator the loop ran) and the UAV receiver's variance give P(failure), and
        no estimator runs again. Required with ``config.aim == "visual"``: the candidates are
        judged on it (module docstring).
    verdict : LoopState, optional
        ``aim: visual``: the state whose q the rule's verdict takes (a paper's reading, beside
        ``state``'s estimator for P(failure)); default ``state``. Both share the servo's pose.
    sigma : float
        The per-axis sigma the estimator assumes [m] (and, without ``state``, the UAV's).
    sigma_t : ndarray, shape (C, M + 3), optional
        The sigma the receivers report per frame [m]: the Gaussian's variance is scaled by
        (sigma_t / sigma)^2 at the decision frame.
    grid : (coverages, is_level), optional
        Default :func:`candidate_grid` of ``requested``.
    """
    rule = config.rule if rule is None else rule
    if rule not in RULES:
        raise ValueError(f"unknown rule {rule!r} (expected one of: {', '.join(RULES)})")
    if state is not None and estimator is not None:
        raise ValueError("give 'estimator' or the loop's 'state' (it has its estimate), not both")
    servoed = config.aim == "visual"
    if servoed and state is None:
        raise ValueError("aim 'visual': the candidates are judged on the loop's 'state'")
    if estimator is None:
        estimator = TOOL_DEFAULTS["q_estimator"]
    if isinstance(estimator, str):
        if estimator == "paper" or estimator not in ESTIMATORS:
            names = ", ".join(n for n in ESTIMATORS if n != "paper")
            raise ValueError(f"'estimator' must be one of {names}: {estimator!r}")
        estimator = ESTIMATORS[estimator]
    cam = config.camera
    rad: RMaxPolicy = config.r_max if radius_model is None else radius_model
    cov_grid, is_level = candidate_grid(requested) if grid is None else grid
    pixel = cam.pixel_size
    distance = np.linalg.norm(result.x_plan, axis=-1)  # (M,)
    rot = result.cam_from_wcs  # (C, M, 3, 3)
    p_next = true_positions[:, 3:]
    u_true, front = _image_per_metre(rot, result.camera_position, p_next, pixel)
    u_pred, front_p = _image_per_metre(rot, result.camera_position, result.predicted_target, pixel)
    # Frame t's box (rule tracker): the previous decision's true image; a clip's first decision
    # has none, the tracker starts on the centre (uavcine.loop.placement.with_tracker_state).
    u_prev = np.zeros(u_true.shape)
    if rule == "tracker":
        u_prev[:, 1:] = np.where(front[:, :-1, None], u_true[:, :-1], np.inf)
    ok_front = front if servoed else front & front_p
    if rule == "paper":
        # The servoed gimbal is not on the prediction: the offset from the image centre.
        disp = np.linalg.norm(u_true if servoed else u_true - u_pred, axis=-1)
    else:
        disp = np.linalg.norm(u_true - u_prev, axis=-1)
    disp = np.where(ok_front & ~np.isnan(disp), disp, np.inf)

    # Candidates: focal length, achieved coverage and reach per frame, (M, K).
    f_k = focal_length_for_coverage(
        cov_grid[None, :],
        distance[:, None],
        config.target_radius,
        camera=cam,
        exact=config.exact_focal,
    )
    f_k = np.clip(f_k, cam.focal_min, cam.focal_max)
    c_k = coverage_for_focal_length(
        f_k, distance[:, None], config.target_radius, camera=cam, exact=config.exact_focal
    )
    r_k = _reach(rad, cam, f_k[None], c_k[None], u_prev)  # (C or 1, M, K)

    fail = f_k * disp[..., None] > r_k
    if servoed and state is not None:  # state: checked above
        rule_ok, p = _servoed_decisions(
            state if verdict is None else verdict,
            state if sigma_t is None else _reported(state, sigma_t, sigma),
            cov_grid,
            rule,
            rad,
        )
        mean = np.full((*disp.shape, 2), np.nan)
        cov = np.full((*disp.shape, 2, 2), np.nan)
        seen = np.isfinite(disp)
    else:
        f_max = rule_f_max(
            rule,
            result.x_plan[:, None, :],
            result.q[:, :, None, :],
            r_k,
            fps=config.fps,
            pixel_size=pixel,
            box_px=f_k[None, :, :, None] * u_prev[:, :, None, :] if rule == "tracker" else None,
        )
        rule_ok, _ = judge(f_k, f_max, -np.inf, np.inf)
        # The estimator's Gaussian per metre of focal length, decided (as the loop's P(failure) and
        # Eq 1) for the commanded pose: the setpoint and the look-at gimbal. With dynamics the UAV
        # and gimbal lag behind them; the ground truth above sees that, the decision cannot (and the
        # on-line ShotGovernor computes exactly this).
        if state is None:
            est = estimate(estimator, measured_positions, config.fps, sigma)
            uav_var: FloatArray | float = sigma * sigma
        else:
            est, uav_var = state.estimate, state.uav_variance
        commanded = result.setpoint
        rot = look_at_rotation(-result.x_plan) @ tcs_from_wcs_rotation(result.heading)
        u_est, front_e = _image_per_metre(rot, commanded, est.position, pixel)
        u_aim, _ = _image_per_metre(rot, commanded, result.predicted_target, pixel)
        mean = u_est - (u_aim if rule == "paper" else u_prev)
        # (1, M, 3); the UAV receiver's error only where it does not cancel (rule tracker: it moves
        # the camera between t and t + 1; rule paper: the truth sees the target and the aim
        # through the same displaced camera), as uavcine.loop.estimator_loop counts it.
        var = est.variance[None] + (uav_var if rule == "tracker" else 0.0)
        if sigma_t is not None:
            scale = (np.asarray(sigma_t, float)[:, 2:-1] / sigma) ** 2
            var = var * scale[..., None]
        rows = (rot[:, :, 0], rot[:, :, 1], rot[:, :, 2])
        _, cov, in_front = image_gaussian(rows, est.position - commanded, var, 1.0, pixel)
        rho = np.where(r_k > 0, r_k / f_k, 0.0)  # reach per metre of focal length
        p = disk_exceedance(mean[:, :, None, :], cov[:, :, None], rho)
        seen = front_e & in_front
        p = np.where(seen[..., None], p, 1.0)
    return GovernorInputs(
        config=config,
        radius_model=rad,
        rule=rule,
        grid=cov_grid,
        is_level=is_level,
        distance=distance,
        displacement_per_m=disp,
        box_per_m=u_prev,
        rule_ok=rule_ok,
        p_fail=p,
        fail=fail,
        mean_per_m=mean,
        cov_per_m=cov,
        seen=seen,
        next_per_m=np.where(front[..., None], u_true, np.inf),
    )


def _servoed_decisions(
    verdict: LoopState,
    belief: LoopState,
    grid: FloatArray,
    rule: str,
    radius_model: RMaxPolicy,
) -> tuple[np.ndarray, FloatArray]:
    """``aim: visual``: every candidate coverage of ``grid`` (K,) judged at once by
    :func:`uavcine.loop.judging.judge_state` (the servoed rule's f_max on ``verdict``'s q,
    P(failure) under ``belief``'s Gaussian): (rule ok, P(failure)), (C, M, K) each."""
    k = np.asarray(grid, dtype=np.float64)[:, None, None]
    judged = judge_state(verdict, k, rule=rule, r_max=radius_model)
    p = (
        judged.p_fail
        if belief is verdict
        else judge_state(belief, k, rule=rule, r_max=radius_model).p_fail
    )
    return np.moveaxis(~judged.predicted_failure, 0, -1), np.moveaxis(p, 0, -1)


def _reported(state: LoopState, sigma_t: FloatArray, sigma: float) -> LoopState:
    """``state`` with its Gaussian's variance (the estimate's and the UAV fix's) scaled by
    (sigma_t / sigma)^2 at the decision frame, as :func:`governor_inputs` scales the look-at
    pose's: the receivers' reported sigma (C, M + 3) [m]."""
    scale = ((np.asarray(sigma_t, float)[:, 2:-1] / sigma) ** 2)[..., None]  # (C, M, 1)
    est = replace(state.estimate, variance=state.estimate.variance * scale)
    return replace(state, estimate=est, uav_variance=state.uav_variance * scale)


@dataclass(frozen=True, slots=True)
class Governed:
    """A policy's choices and their outcome, (C, M) each."""

    coverage_cmd: FloatArray  # commanded coverage
    focal: FloatArray  # focal length used [m] (clamped to the lens)
    coverage: FloatArray  # coverage achieved
    shot: np.ndarray  # shot-type index of the achieved coverage (0 = ELS ... 5 = CU)
    failure: np.ndarray  # ground truth at the governed focal length


def govern(
    inputs: GovernorInputs,
    policy: str,
    *,
    smoothness: pol.Smoothness = pol.Smoothness(),
    alpha: float | None = None,
) -> Governed:
    """Run ``policy`` (:data:`uavcine.governing.policies.POLICIES`) on the candidates and score
    it: the focal length, coverage and shot per frame, and the ground truth there.
    ``alpha`` (default ``smoothness.alpha``) is the probabilistic policy's threshold."""
    s = smoothness
    fps = inputs.config.fps
    lv_idx = np.flatnonzero(inputs.is_level)
    levels = inputs.grid[lv_idx]
    shape = inputs.displacement_per_m.shape
    if policy in ("smooth", "oracle"):
        f_req = inputs.focal(np.full(shape[1:], inputs.requested))
        step_in, step_out = pol.coverage_steps(
            inputs.requested, f_req, inputs.config.camera, fps, s
        )
    if policy == "fixed":
        cmd = pol.fixed(inputs.grid, shape)
    elif policy == "fallback":
        cmd = pol.fallback(levels, inputs.rule_ok[..., lv_idx])
    elif policy == "probabilistic":
        cmd = pol.probabilistic(inputs.grid, inputs.p_fail, s.alpha if alpha is None else alpha)
    elif policy == "smooth":
        cmd = pol.smooth(levels, inputs.p_fail[..., lv_idx], step_in, step_out, s, fps)
    elif policy == "oracle":
        # The budget: the smooth policy's losses in the bound's own model (each level held).
        fail_lv = inputs.fail[..., lv_idx]
        ref = pol.smooth_schedule(levels, inputs.p_fail[..., lv_idx], step_in, step_out, s, fps)
        budget = int(np.take_along_axis(fail_lv, ref.levels[..., None], axis=-1).sum())
        cmd = pol.oracle(
            levels, fail_lv, step_in, step_out, s, fps, budget=budget, candidates=(ref.levels,)
        ).coverage
    else:
        raise ValueError(f"unknown policy {policy!r} (expected one of: {', '.join(pol.POLICIES)})")
    focal = inputs.focal(cmd)
    achieved = inputs.achieved(focal)
    return Governed(
        cmd,
        focal,
        achieved,
        shot_indices_for_coverage(achieved * (1.0 + SHOT_EDGE_TOL)),
        inputs.failure(focal),
    )

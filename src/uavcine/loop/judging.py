"""Judge a closed loop's state: the one function every tool's verdict comes from.

:func:`judge_state` takes a :class:`~uavcine.loop.loop_state.LoopState` (one estimator's pass,
:func:`~uavcine.loop.loop_state.estimate_loop`) and judges it for a shot's coverage, a rule and
a radius model: the lens (f_s at the planned distance, clamped to the zoom range), R_max, the
tracker's box at t (tracker rule), f_max (:func:`uavcine.model.feasibility.rule_f_max`: Eq (1)
or the tracker-aware limit), the verdict f > f_max, P(failure) under the estimator's Gaussian
and the ground truth. None of it re-runs the estimator or the placement, so judging six shot
types, three rule variants or a governor's candidate grid costs a few array operations each.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from uavcine.estimation.estimators import Estimate
from uavcine.estimation.failure import disk_exceedance
from uavcine.estimation.fixes_filter import CorrelatedError
from uavcine.loop.config import ClosedLoopResult, SimulationConfig
from uavcine.loop.loop_state import LoopState
from uavcine.loop.placement import (
    Loop,
    failure_labels,
    image_offsets,
    loop_f_max,
    wcs_from_tcs_yaw,
    with_lens,
    with_tracker_state,
)
from uavcine.model.feasibility import RMaxPolicy
from uavcine.model.geometry import look_at_rotation
from uavcine.model.shots import shot_achieved
from uavcine.util.validation import FloatArray

__all__ = [
    "Judgement",
    "conditioned_failure_probability",
    "failure_probability",
    "image_gaussian",
    "judge_state",
    "shot_achieved_frames",
]


@dataclass(frozen=True, slots=True)
class Judgement:
    """A loop state judged for one coverage (or one per row), rule and radius model.

    Arrays (C, M) with the state's C clips, or the broadcast of the coverage against them
    (:func:`uavcine.loop.placement.with_lens`).

    Attributes
    ----------
    state : LoopState
        What was judged.
    config : SimulationConfig
        The state's configuration with the judgement's rule and radius model.
    loop : Loop
        The geometry with the lens: focal length used, R_max, the tracker's box.
    f_max : ndarray
        The rule's limit [m].
    offset_px : ndarray
        The ground truth's image distance [px] (from the centre, or from the box at t).
    predicted_failure : ndarray of bool
        The rule's verdict on the focal length used, f > f_max.
    failure : ndarray of bool
        The ground truth, offset_px > R_max.
    p_fail : ndarray
        P(tracking failure) under the estimator's Gaussian.
    """

    state: LoopState
    config: SimulationConfig
    loop: Loop
    f_max: FloatArray
    offset_px: FloatArray
    predicted_failure: np.ndarray
    failure: np.ndarray
    p_fail: FloatArray

    @property
    def ratio(self) -> FloatArray:
        """f / f_max, the rule's score (> 1 predicts a failure; +inf where f_max = 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            out: FloatArray = np.where(self.f_max > 0, self.loop.focal / self.f_max, np.inf)
        return out

    @property
    def zoom_ok(self) -> np.ndarray:
        """The lens reaches the shot's f_s (it was not clamped), bool."""
        return ~self.loop.zoom_clamped

    @property
    def reason(self) -> np.ndarray:
        """Why a frame is infeasible: ``""`` (feasible), ``"tracker"`` (f > f_max), ``"zoom"``
        (f_s outside the lens) or ``"tracker+zoom"``, str."""
        names = np.array(["", "tracker", "zoom", "tracker+zoom"])
        return names[self.predicted_failure.astype(int) + 2 * (~self.zoom_ok).astype(int)]

    def result(self) -> ClosedLoopResult:
        """The per-frame record of :func:`uavcine.loop.simulation.simulate`."""
        return self.loop.result(
            self.state.q_tcs, self.f_max, self.offset_px, (self.predicted_failure, self.failure)
        )


def judge_state(
    state: LoopState,
    coverage: FloatArray | float,
    *,
    rule: str | None = None,
    r_max: RMaxPolicy | None = None,
) -> Judgement:
    """Judge a loop state for a shot's coverage, a rule and a radius model.

    Parameters
    ----------
    state : LoopState
        From :func:`uavcine.loop.loop_state.estimate_loop`.
    coverage : float or ndarray
        The shot's coverage c_s; an array broadcasting against (C, M) judges several at once
        (:func:`uavcine.loop.placement.with_lens`: (K, M) rows of a single clip, or (K, 1, 1)).
    rule : {"paper", "tracker"}, optional
        Default the state's (``state.config.rule``).
    r_max : radius model, optional
        Default the state's (``state.config.r_max``).
    """
    config = state.config
    if rule is not None and rule != config.rule:
        config = replace(config, rule=rule)  # type: ignore[arg-type]
    if r_max is not None:
        config = replace(config, r_max=r_max)
    loop = with_lens(state.pose, coverage, config)
    loop = with_tracker_state(loop, state.true_next, config)
    offsets = image_offsets(loop, state.judged_next, config)
    f_max = loop_f_max(loop, state.q_tcs, config)
    predicted, failure = failure_labels(loop, f_max, offsets)
    return Judgement(
        state=state,
        config=config,
        loop=loop,
        f_max=f_max,
        offset_px=offsets,
        predicted_failure=predicted,
        failure=failure,
        p_fail=(
            failure_probability(loop, state.estimate, state.uav_variance, config)
            if state.correlated is None
            else conditioned_failure_probability(loop, state.estimate, state.correlated, config)
        ),
    )


def image_gaussian(
    rows: Sequence[FloatArray],
    rel: FloatArray,
    variance: FloatArray,
    focal: FloatArray | float,
    pixel_size: tuple[float, float],
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """A Gaussian position estimate projected on the image, linearised about its mean.

    ``rows`` are the camera's rotation rows r1, r2, r3 in WCS (C, M, 3) each, ``rel`` the
    estimate's mean minus the camera centre (C, M, 3) [m], ``variance`` its per-axis variance
    (..., 3) [m^2], ``focal`` (C, M) [m] (1 for the image per metre of focal length). Returns
    the mean image offset from the principal point (C, M, 2) [px], the covariance
    S = J diag(var) J' (C, M, 2, 2) [px^2] with J = (f / depth) [r1 / s_x; r2 / s_y], and
    whether the mean is in front of the camera (C, M). The neglected depth change is of order
    |e| / depth. The closed loop's P(failure) and the shot governor's take it from here.
    """
    sx, sy = pixel_size
    depth = np.sum(rows[2] * rel, axis=-1)
    front = depth > 0
    scale = np.asarray(focal) / np.where(front, depth, 1.0)
    # The mean is the exact projection of the estimate (J maps a displacement [m] to pixels).
    j1 = rows[0] * (scale / sx)[..., None]
    j2 = rows[1] * (scale / sy)[..., None]
    mean = np.stack([np.sum(j1 * rel, axis=-1), np.sum(j2 * rel, axis=-1)], axis=-1)
    c11 = np.sum(j1 * j1 * variance, axis=-1)
    c12 = np.sum(j1 * j2 * variance, axis=-1)
    c22 = np.sum(j2 * j2 * variance, axis=-1)
    cov = np.stack([np.stack([c11, c12], -1), np.stack([c12, c22], -1)], -2)
    return mean, cov, front


def _decided_camera(loop: Loop, config: SimulationConfig) -> tuple[list[FloatArray], FloatArray]:
    """The camera a P(failure) is decided for: rows r1, r2, r3 of cam_from_wcs in WCS, each
    (..., M, 3), and its position (..., M, 3) [m]; one owner for both P(failure) forms."""
    servoed = config.aim == "visual"
    look = loop.look if loop.look.ndim == 3 or servoed else look_at_rotation(-loop.x_plan)
    rows = [wcs_from_tcs_yaw(look[..., i, :], loop.cos, loop.sin) for i in range(3)]
    # The servoed gimbal's rule takes the camera at the UAV's fix (loop.x_rule).
    fix = loop.setpoint
    if servoed and loop.x_rule is not None:
        fix = loop.target + wcs_from_tcs_yaw(loop.x_rule, loop.cos, loop.sin)
    return rows, fix


def failure_probability(
    loop: Loop, est: Estimate, uav_var: FloatArray, config: SimulationConfig
) -> FloatArray:
    """P(|offset| > R_max) for the estimate's Gaussian, projected on the image (C, M)."""
    # Decided, like Eq (1), for the pose the UAV is commanded to: the setpoint and the look-at
    # gimbal (with dynamics the UAV lags behind them; the ground truth sees that, the decision
    # cannot). Rows r1, r2, r3 of cam_from_wcs: the look-at rows (TCS axes) yawed back to WCS.
    # A teleporting camera looks where commanded (loop.look is that rotation), or where a
    # replay's logged gimbal pitched it (uavcine.loop.placement.pitched_to).
    # A servoed gimbal (aim: visual) is where the servo put it, known at t (latency >= 1).
    rows, fix = _decided_camera(loop, config)
    rel = est.position - fix
    # (M, 3): per WCS axis, independent; the UAV's error only where it does not cancel.
    var = est.variance + uav_var if config.rule == "tracker" else est.variance
    mean, cov, front = image_gaussian(rows, rel, var, loop.focal, config.camera.pixel_size)
    # With the tracker-aware rule the failure is a displacement beyond the reach from the
    # tracker's box (zeros with the paper's rule).
    mean = mean - loop.box
    p_fail = disk_exceedance(mean, cov, loop.r_max)
    out: FloatArray = np.where(front & (loop.r_max > 0), p_fail, 1.0)
    return out


def shot_achieved_frames(
    result: ClosedLoopResult, true_next: FloatArray, coverage: float, config: SimulationConfig
) -> np.ndarray:
    """ "Shot achieved" beside "tracker held", (C, M) bool: the coverage the lens used gives at
    the true distance from the actual camera to the subject at t + 1 (``true_next`` (C, M, 3)
    [m]) lies in the bin of the shot whose nominal coverage is ``coverage``
    (:func:`uavcine.model.shots.shot_achieved`). The lens is set for the planned distance, so
    the receivers' errors of the distance show here, not in the tracker's verdict."""
    distance = np.linalg.norm(result.camera_position - true_next, axis=-1)
    return shot_achieved(
        coverage,
        result.focal_length,
        distance,
        config.target_radius,
        camera=config.camera,
        exact=config.exact_focal,
    )


def conditioned_failure_probability(
    loop: Loop, est: Estimate, correlated: CorrelatedError, config: SimulationConfig
) -> FloatArray:
    """P(failure) (C, M) of a receiver-aware estimate whose error has a correlated part
    (:mod:`uavcine.estimation.fixes_filter`), conditioned on what frame t showed.

    Let a = p - p* - u be the target's error against the prediction, relative to the UAV's
    (it moves the camera), J a its image (the commanded camera's Jacobian, as in
    :func:`failure_probability`). Per WCS axis its variance is the filter's plus the
    correlated part's, Sigma_{t+1}, and consecutive frames' errors covary by C (the filter's
    step covariance plus the correlated part's). Frame t's image of the subject is known: the
    tracker's box, so b = box - (image of p*_t from frame t's commanded camera) = J_t a_t. The
    Gaussian of the image at t + 1 given b (the conditional of a joint Gaussian):

        mean = m_{t+1} + X A^-1 b,  cov = J_{t+1} Sigma_{t+1} J_{t+1}' - X A^-1 X',
        A = J_t Sigma_t J_t',  X = J_{t+1} C J_t'.

    A steady receiver offset is in the box as in the prediction and drops out; only its change
    between the frames and the filter's own error are left. At a clip's first decision, or
    where frame t's image is unknown, the unconditioned Gaussian. The paper's rule (the offset
    from the centre) is not conditioned: there the whole of the correlated error counts.
    """
    rows, fix = _decided_camera(loop, config)  # the servo's under aim: visual
    rel = est.position - fix
    step = est.step_covariance if est.step_covariance is not None else 0.0
    tracker = config.rule == "tracker"
    # (M, 3): with the paper's rule the UAV's error cancels (failure_probability's comment).
    var = est.variance + (correlated.variance if tracker else correlated.subject_variance)
    cross = step + correlated.step_covariance
    mean, cov, front = image_gaussian(rows, rel, var, loop.focal, config.camera.pixel_size)
    if tracker:
        sx, sy = config.camera.pixel_size
        depth = np.sum(rows[2] * rel, axis=-1)
        scale = np.asarray(loop.focal) / np.where(front, depth, 1.0)
        jac = np.stack([rows[0] * (scale / sx)[..., None], rows[1] * (scale / sy)[..., None]], -2)
        j1, j0 = jac[..., 1:, :, :], jac[..., :-1, :, :]  # frames t + 1 and t, (C, M-1, 2, 3)
        a = np.einsum("...ij,...j,...kj->...ik", j0, var[:-1], j0)
        x = np.einsum("...ij,...j,...kj->...ik", j1, cross[1:], j0)
        b = loop.box[..., 1:, :] - mean[..., :-1, :]
        known = np.isfinite(b).all(axis=-1) & front[..., :-1] & (np.linalg.det(a) > 0)
        safe_a = np.where(known[..., None, None], a, np.eye(2))
        gain = x @ np.linalg.inv(safe_a)  # X A^-1
        shift = np.einsum("...ij,...j->...i", gain, np.where(known[..., None], b, 0.0))
        reduce = gain @ np.swapaxes(x, -1, -2)
        mean = mean.copy()
        cov = cov.copy()
        mean[..., 1:, :] += np.where(known[..., None], shift, 0.0)
        cov[..., 1:, :, :] -= np.where(known[..., None, None], reduce, 0.0)
        mean = mean - loop.box
    p_fail = disk_exceedance(mean, cov, loop.r_max)
    out: FloatArray = np.where(front & (loop.r_max > 0), p_fail, 1.0)
    return out

"""The closed loop with other estimators of the next position and its uncertainty.

A polynomial fit or a Kalman filter (:mod:`uavcine.estimation.estimators`) predicts the next
position p*_{t+1} with a variance. Its q for Eq (1) is q*_t = F (p*_{t+1} - p^_{t+1}), the
predicted deviation from the placement, and its predicted covariance, projected onto the image
axes r1, r2, gives P(tracking failure). See :func:`simulate_estimators`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from uavcine.estimation.estimators import Estimate, EstimatorSpec, estimate, polyfit_weights
from uavcine.estimation.failure import disk_exceedance
from uavcine.estimation.readings import READING_VARIANCE, PaperPrediction, paper_prediction
from uavcine.estimation.readings import velocity as ulm_velocity
from uavcine.loop.config import ClosedLoopResult, Placement, SimulationConfig
from uavcine.loop.params import PLACEMENTS
from uavcine.loop.placement import (
    Loop,
    check_clips,
    failure_labels,
    headings,
    image_offsets,
    loop_f_max,
    place,
    tcs_from_wcs_yaw,
    wcs_from_tcs_yaw,
    with_tracker_state,
)
from uavcine.model.geometry import headings_from_velocities, look_at_rotation
from uavcine.model.motions import Motion
from uavcine.util.validation import FloatArray

__all__ = ["EstimatorScores", "image_gaussian", "simulate_estimators"]


@dataclass(frozen=True, slots=True)
class EstimatorScores:
    """One estimator in the closed loop: Eq (1) with its q, and its failure probability.

    Arrays (C, M) for C clips and M decisions (frames t = 2 .. N-2 about t + 1).

    Attributes
    ----------
    result : ClosedLoopResult
        Geometry and labels: ``f_max`` from Eq (1) with the estimator's q,
        ``predicted_failure`` = f > f_max (the paper's yes/no rule), ``failure`` the geometric
        ground truth (``SimulationConfig.ground_truth``) of this placement.
    q : ndarray, shape (C, M, 3)
        Estimated velocity deviation from the placement, F (p*_{t+1} - placement), WCS [m/s].
    ratio : ndarray
        f / f_max, the rule's score (> 1 predicts a failure; +inf where f_max = 0).
    p_fail : ndarray
        P(tracking failure) under the estimator's predicted Gaussian.
    p_threshold : float
        Threshold of :attr:`predicted_prob`.
    prediction_error : ndarray
        |p*_{t+1} - p_{t+1}|, the error of the predicted position against the truth [m].
    """

    result: ClosedLoopResult
    q: FloatArray
    ratio: FloatArray
    p_fail: FloatArray
    p_threshold: float
    prediction_error: FloatArray

    @property
    def predicted_prob(self) -> np.ndarray:
        """The probabilistic rule: P(failure) > threshold, bool (C, M)."""
        return self.p_fail > self.p_threshold


def simulate_estimators(
    true_positions: FloatArray,
    measured_positions: FloatArray,
    uav_errors: FloatArray,
    motion: Motion,
    coverage: float,
    config: SimulationConfig,
    estimators: Mapping[str, EstimatorSpec],
    *,
    sigma: ArrayLike,
    uav_sigma: ArrayLike | None = None,
    placement: Placement = "ulm",
    p_threshold: float = 0.5,
) -> dict[str, EstimatorScores]:
    """Run the closed loop with several estimators of the next position and its uncertainty.

    Parameters
    ----------
    true_positions, measured_positions, uav_errors : ndarray, shape (C, N, 3)
        As in :func:`simulate` [m].
    motion : Motion
        The motion type model.
    coverage : float
        The shot's coverage c_s.
    config : SimulationConfig
        Frame rate, camera, R_max, ``ground_truth``; ``q_estimator`` is the reading used by the
        ``kind="paper"`` estimator.
    estimators : mapping of str to EstimatorSpec
        Named estimators (e.g. from :data:`uavcine.estimation.estimators.ESTIMATORS`).
    sigma : float or array_like, shape (3,)
        The target sensor's per-axis standard deviation the estimators assume [m].
    uav_sigma : float or array_like, shape (3,), optional
        The UAV receiver's per-axis standard deviation [m] (default ``sigma``). With the
        tracker-aware rule its error moves the camera between frames t and t + 1, so it adds to
        the predicted covariance of the displacement; with the paper's rule it does not count:
        the ground truth sees the target and the predicted position through the same displaced
        camera, and the error cancels (counting it made P(failure) 12 % too pessimistic).
    placement : {"ulm", "estimator"}
        Place the UAV by uniform linear motion (the paper, default) or by each estimator's
        prediction and predicted velocity (heading).
    p_threshold : float
        Threshold on P(failure) of the probabilistic rule, in (0, 1).

    Returns
    -------
    dict of str to EstimatorScores
        In the order of ``estimators``.

    Notes
    -----
    The image offset of the target at t + 1 is linearised about the estimator's mean: with the
    commanded camera (rotation rows r1, r2, r3 in WCS, focal length f, pixel size s_x, s_y),
    the mean offset is the exact projection of p*_{t+1} and
    J = (f / depth) [r1 / s_x; r2 / s_y] (2 x 3) maps a displacement e [m] to pixels, so
    offset ~ N(mu, J (P + sigma_uav^2 I) J') (P the per-axis variance of the prediction, plus
    sigma^2 when the ground truth is the measured position). The neglected depth change is of
    order |e| / depth (~3 % at 30 m). A failure is |offset| > R_max (the adaptive R_max makes
    that a displacement of R_t R_max / r_px metres at the target); :func:`disk_exceedance` gives
    its probability. The "paper" estimator's variance: causal 19 sigma^2 (its weights 3, -3, 1),
    lookahead sigma^2, oracle 0 (against the true position).
    """
    p, pm = true_positions, measured_positions
    check_clips(p, pm, uav_errors)
    if placement not in PLACEMENTS:
        raise ValueError(f"'placement' must be one of {', '.join(PLACEMENTS)}: {placement!r}")
    if not 0.0 < float(p_threshold) < 1.0:
        raise ValueError(f"'p_threshold' must be in (0, 1): {p_threshold!r}")
    s2 = _axis_variance(sigma, "sigma")
    u2 = s2 if uav_sigma is None else _axis_variance(uav_sigma, "uav_sigma")
    fps = config.fps
    measured_gt = config.ground_truth == "measured"
    target_next = pm[:, 3:] if measured_gt else p[:, 3:]

    prediction = paper_prediction(pm, fps)
    p_ulm = prediction.position
    shared: Loop | None = None
    shared_offsets: FloatArray | None = None
    if placement == "ulm":
        heading = headings(pm, config)
        shared = place(p_ulm, heading, uav_errors, motion, coverage, config)
        shared = with_tracker_state(shared, p[:, 3:], config)
        shared_offsets = image_offsets(shared, target_next, config)

    out: dict[str, EstimatorScores] = {}
    for name, spec in estimators.items():
        q_paper: FloatArray | None = None
        if spec.kind == "paper":
            est, q_paper = _paper_estimate(
                config.q_estimator, prediction, p, pm, fps, s2, measured_gt
            )
        else:
            est = estimate(spec, pm, fps, np.sqrt(s2))
            if measured_gt:  # the judged position carries the sensor's error too
                est = replace(est, variance=est.variance + s2)
        if shared is not None and shared_offsets is not None:
            loop, offsets = shared, shared_offsets
        else:
            heading = headings_from_velocities(est.velocity, min_speed=config.min_heading_speed)
            loop = place(est.position, heading, uav_errors, motion, coverage, config)
            loop = with_tracker_state(loop, p[:, 3:], config)
            offsets = image_offsets(loop, target_next, config)
        if q_paper is not None and placement == "ulm":
            q_wcs = q_paper  # the reading's own q: simulate_variants' numbers exactly
        else:
            q_wcs = (est.position - loop.target) * fps
        q_tcs = tcs_from_wcs_yaw(q_wcs, loop.cos, loop.sin)
        f_max = loop_f_max(loop, q_tcs, config)
        labels = failure_labels(loop, f_max, offsets)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(f_max > 0, loop.focal / f_max, np.inf)
        out[name] = EstimatorScores(
            result=loop.result(q_tcs, f_max, offsets, labels),
            q=q_wcs,
            ratio=ratio,
            p_fail=_failure_probability(loop, est, u2, config),
            p_threshold=float(p_threshold),
            prediction_error=np.linalg.norm(est.position - p[:, 3:], axis=-1),
        )
    return out


def _axis_variance(value: ArrayLike, name: str) -> FloatArray:
    s = np.broadcast_to(np.asarray(value, dtype=np.float64), (3,))
    if not np.isfinite(s).all() or (s < 0).any():
        raise ValueError(f"'{name}' must be finite and >= 0: {s.tolist()}")
    out: FloatArray = s * s
    return out


def _paper_estimate(
    reading: str,
    prediction: PaperPrediction,
    p: FloatArray,
    pm: FloatArray,
    fps: float,
    s2: FloatArray,
    measured_gt: bool,
) -> tuple[Estimate, FloatArray]:
    """The paper's readings of q as estimates of p_{t+1} (module docstring), and q (C, M, 3)
    in WCS axes; variances against the judged position (true, or measured when
    ``measured_gt``)."""
    m = p.shape[1] - 3
    v_hat, p_ulm = prediction.velocity, prediction.position
    q = prediction.q(reading, pm, p, fps)
    if reading == "causal":
        _, wv = polyfit_weights(3)  # the quadratic through z_{t-2}, z_{t-1}, z_t
        var = s2 * READING_VARIANCE["causal"] + (s2 if measured_gt else 0.0)
        velocity = (wv[0] * pm[:, 2:-1] + wv[1] * pm[:, 1:-2] + wv[2] * pm[:, :-3]) * fps
    elif reading == "lookahead":
        var = np.zeros(3) if measured_gt else s2
        velocity = v_hat[:, 2:]
    else:
        var = s2 if measured_gt else np.zeros(3)
        velocity = ulm_velocity(p[:, 3:], p[:, 2:-1], fps)
    return Estimate(p_ulm + q / fps, velocity, np.broadcast_to(var, (m, 3)).copy()), q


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


def _failure_probability(
    loop: Loop, est: Estimate, uav_var: FloatArray, config: SimulationConfig
) -> FloatArray:
    """P(|offset| > R_max) for the estimate's Gaussian, projected on the image (C, M)."""
    # Decided, like Eq (1), for the pose the UAV is commanded to: the setpoint and the look-at
    # gimbal (with dynamics the UAV lags behind them; the ground truth sees that, the decision
    # cannot). Rows r1, r2, r3 of cam_from_wcs: the look-at rows (TCS axes) yawed back to WCS.
    look = look_at_rotation(-loop.x_plan)  # (M, 3, 3)
    rows = [wcs_from_tcs_yaw(look[:, i], loop.cos, loop.sin) for i in range(3)]
    rel = est.position - loop.setpoint
    # (M, 3): per WCS axis, independent; the UAV's error only where it does not cancel.
    var = est.variance + uav_var if config.rule == "tracker" else est.variance
    mean, cov, front = image_gaussian(rows, rel, var, loop.focal, config.camera.pixel_size)
    # With the tracker-aware rule the failure is a displacement beyond the reach from the
    # tracker's box (zeros with the paper's rule).
    mean = mean - loop.box
    p_fail = disk_exceedance(mean, cov, loop.r_max)
    out: FloatArray = np.where(front & (loop.r_max > 0), p_fail, 1.0)
    return out

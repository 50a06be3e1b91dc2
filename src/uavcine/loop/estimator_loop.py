"""The closed loop with other estimators of the next position and its uncertainty.

A polynomial fit or a Kalman filter (:mod:`uavcine.estimation.estimators`) predicts the next
position p*_{t+1} with a variance. Its q for Eq (1) is q*_t = F (p*_{t+1} - p^_{t+1}), the
predicted deviation from the placement, and its predicted covariance, projected onto the image
axes r1, r2, gives P(tracking failure). See :func:`simulate_estimators`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from uavcine.estimation.estimators import EstimatorSpec
from uavcine.loop.config import ClosedLoopResult, Placement, SimulationConfig
from uavcine.loop.judging import Judgement, image_gaussian, judge_state
from uavcine.loop.loop_state import estimate_loop
from uavcine.loop.servo import GimbalAngles
from uavcine.model.motions import Motion
from uavcine.sources.sensors import ReceiverPair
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

    @classmethod
    def of(cls, judged: Judgement, p_threshold: float = 0.5) -> EstimatorScores:
        """The scores of a judged loop state (:func:`uavcine.loop.judging.judge_state`)."""
        return cls(
            result=judged.result(),
            q=judged.state.q,
            ratio=judged.ratio,
            p_fail=judged.p_fail,
            p_threshold=float(p_threshold),
            prediction_error=judged.state.prediction_error,
        )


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
    receivers: ReceiverPair | None = None,
    gimbal: GimbalAngles | None = None,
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
    receivers : (Receiver, Receiver), optional
        The (subject, UAV) receivers that made the fixes: the receiver-aware filter
        (:func:`uavcine.loop.loop_state.estimate_loop`).
    gimbal : (ndarray, ndarray), optional
        With ``aim: visual``, the servo's pan and tilt (C, M) [rad] from a run elsewhere
        (:func:`uavcine.loop.placement.pose`).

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
    if not 0.0 < float(p_threshold) < 1.0:
        raise ValueError(f"'p_threshold' must be in (0, 1): {p_threshold!r}")
    states = estimate_loop(
        true_positions,
        measured_positions,
        uav_errors,
        motion,
        config,
        estimators,
        sigma=sigma,
        uav_sigma=uav_sigma,
        placement=placement,
        receivers=receivers,
        gimbal=gimbal,
    )
    return {
        name: EstimatorScores.of(judge_state(state, coverage), p_threshold)
        for name, state in states.items()
    }

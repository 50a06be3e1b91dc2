"""The closed loop's state: the expensive pass that every judgement shares.

:func:`estimate_loop` runs, once per estimator, what no shot, rule or radius model changes: the
paper's ULM prediction, the TCS heading, where the UAV is sent and where its camera really is
(:func:`uavcine.loop.placement.pose`), and the estimator's prediction of the next position with
its covariance, its q for Eq (1). It returns a :class:`LoopState` per estimator;
:func:`uavcine.loop.judging.judge_state` judges one for any coverage (the lens, R_max, the
tracker's box), rule and radius model: verdict, f_max, P(failure) and the ground truth.

Arrays (C, M, ...) for C clips and M decisions (frames t = 2 .. N-2 about t + 1).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import partial

import numpy as np
from numpy.typing import ArrayLike

from uavcine.estimation.estimators import Estimate, EstimatorSpec, estimate, polyfit_weights
from uavcine.estimation.fixes_filter import CorrelatedError, correlated_error, kalman_cv_fixes
from uavcine.estimation.readings import READING_VARIANCE, PaperPrediction, paper_prediction
from uavcine.estimation.readings import velocity as ulm_velocity
from uavcine.loop.config import Placement, SimulationConfig
from uavcine.loop.params import PLACEMENTS
from uavcine.loop.placement import (
    Pose,
    aimed_at,
    check_clips,
    headings,
    pose,
    tcs_from_wcs_yaw,
)
from uavcine.loop.servo import GimbalAngles
from uavcine.model.geometry import headings_from_velocities
from uavcine.model.motions import Motion
from uavcine.sources.sensors import GaussMarkovGNSS, ReceiverPair, WhiteNoise
from uavcine.util.validation import FloatArray

__all__ = ["AIMS", "LoopState", "axis_variance", "estimate_loop", "receiver_estimate"]

#: What the camera looks at (:func:`estimate_loop`): the placement's predicted target (the
#: closed loop: the UAV is placed by the paper's ULM prediction and the estimator's q is its
#: predicted deviation from it), or each estimator's own prediction (a replay: the camera aimed
#: at what the estimator expected, and q is how far the subject was from it).
AIMS: tuple[str, ...] = ("placement", "estimate")


@dataclass(frozen=True, slots=True)
class LoopState:
    """One estimator's pass of the closed loop, before any shot, rule or radius model.

    Attributes
    ----------
    config : SimulationConfig
        The loop's configuration (its rule and radius model are the defaults of the judgement).
    pose : Pose
        Where the UAV was sent, the camera actually used and its gimbal (C, M, ...).
    true_next : ndarray, shape (C, M, 3)
        The true target positions at the judged frames t + 1, WCS [m] (the tracker's box at t
        is the image of the previous one).
    judged_next : ndarray, shape (C, M, 3)
        The target positions the ground truth projects (true, or measured with
        ``ground_truth="measured"``) [m].
    estimate : Estimate
        The estimator's prediction p*_{t+1} (C, M, 3), velocity and per-axis variance against
        the judged position [m^2].
    q : ndarray, shape (C, M, 3)
        Its velocity deviation from the placement, F (p*_{t+1} - placement), WCS [m/s].
    q_tcs : ndarray, shape (C, M, 3)
        The same in the predicted TCS's axes (Eq 1's q) [m/s].
    uav_variance : ndarray, shape (3,)
        Per-axis variance of the UAV's own fix [m^2] (the tracker rule's P(failure) counts it).
    prediction_error : ndarray, shape (C, M)
        |p*_{t+1} - p_{t+1}| [m].
    correlated : CorrelatedError, optional
        The receivers' correlated error outside the estimate's variance (a receiver-aware
        filter, :func:`receiver_estimate`); None: the estimate's variance is all of it.
    """

    config: SimulationConfig
    pose: Pose
    true_next: FloatArray
    judged_next: FloatArray
    estimate: Estimate
    q: FloatArray
    q_tcs: FloatArray
    uav_variance: FloatArray
    prediction_error: FloatArray
    correlated: CorrelatedError | None = None


def estimate_loop(
    true_positions: FloatArray,
    measured_positions: FloatArray,
    uav_errors: FloatArray,
    motion: Motion,
    config: SimulationConfig,
    estimators: Mapping[str, EstimatorSpec],
    *,
    sigma: ArrayLike,
    uav_sigma: ArrayLike | None = None,
    placement: Placement = "ulm",
    aim: str = "placement",
    receivers: ReceiverPair | None = None,
    gimbal: GimbalAngles | None = None,
) -> dict[str, LoopState]:
    """Run each estimator once through the closed loop (module docstring).

    Parameters are those of :func:`uavcine.loop.estimator_loop.simulate_estimators` without the
    shot's coverage (the lens is the judgement's). With ``placement="ulm"`` (the paper) the pose
    is computed once and shared by the estimators; with ``"estimator"`` each places the UAV by
    its own prediction and velocity (heading).

    ``aim="estimate"`` (one clip, ``placement="ulm"``, a teleporting camera: the replay) keeps
    the camera where the motion puts it and turns it to each estimator's own prediction
    p*_{t+1} (:func:`uavcine.loop.placement.aimed_at`); q is then the deviation of where the
    subject was from where the camera aimed, q = F (p_{t+1} - p*_{t+1}): the estimator's own
    one-frame prediction error, not its lag behind the ULM point. The paper's readings keep
    their q and the ULM aim (``lookahead`` is already F (p_{t+1} - p^_{t+1}); ``causal`` is
    the paper's on-line reading).

    ``receivers`` (subject, UAV) are the receivers that made the fixes
    (:data:`uavcine.sources.sensors.RECEIVERS`): with a Gauss-Markov subject receiver the
    constant-velocity Kalman filters become receiver-aware (:func:`receiver_estimate`), their
    states carrying the correlated error; ``sigma`` and ``uav_sigma`` serve the others.
    With ``config.aim == "visual"`` the gimbal is the servo's on the subject's true image, or
    ``gimbal`` (pan, tilt) (C, M) [rad] when given (a servo run on a tracker's box;
    :func:`uavcine.loop.placement.pose`).

    Returns
    -------
    dict of str to LoopState
        In the order of ``estimators``.
    """
    p, pm = true_positions, measured_positions
    check_clips(p, pm, uav_errors)
    if placement not in PLACEMENTS:
        raise ValueError(f"'placement' must be one of {', '.join(PLACEMENTS)}: {placement!r}")
    if aim not in AIMS:
        raise ValueError(f"'aim' must be one of {', '.join(AIMS)}: {aim!r}")
    if aim == "estimate" and placement != "ulm":
        raise ValueError("aim='estimate' turns the ULM placement's camera: placement='ulm'")
    s2 = axis_variance(sigma, "sigma")
    u2 = s2 if uav_sigma is None else axis_variance(uav_sigma, "uav_sigma")
    fps = config.fps
    measured_gt = config.ground_truth == "measured"
    true_next = p[:, 3:]
    judged_next = pm[:, 3:] if measured_gt else true_next

    prediction = paper_prediction(pm, fps)
    # What the servoed gimbal (aim: visual) needs; the gnss aim ignores it.
    posed = partial(pose, subject=true_next, subject_fix=pm[:, 2:-1], gimbal=gimbal)
    shared: Pose | None = None
    if placement == "ulm":
        shared = posed(prediction.position, headings(pm, config), uav_errors, motion, config)

    out: dict[str, LoopState] = {}
    for name, spec in estimators.items():
        q_paper: FloatArray | None = None
        correlated: CorrelatedError | None = None
        if spec.kind == "paper":
            est, q_paper = _paper_estimate(
                config.q_estimator, prediction, p, pm, fps, s2, measured_gt
            )
        else:
            aware = receiver_estimate(spec, pm, fps, receivers, config.uav_noise == "camera")
            est, correlated = (
                aware if aware is not None else (estimate(spec, pm, fps, np.sqrt(s2)), None)
            )
            if measured_gt:  # the judged position carries the sensor's error too
                est = replace(est, variance=est.variance + s2)
        if shared is not None:
            at = shared
        else:
            heading = headings_from_velocities(est.velocity, min_speed=config.min_heading_speed)
            at = posed(est.position, heading, uav_errors, motion, config)
        if q_paper is not None and placement == "ulm":
            q_wcs = q_paper  # the reading's own q: simulate_variants' numbers exactly
        elif aim == "estimate":
            at = aimed_at(at, est.position)
            q_wcs = (judged_next - est.position) * fps
        else:
            q_wcs = (est.position - at.target) * fps
        out[name] = LoopState(
            config=config,
            pose=at,
            true_next=true_next,
            judged_next=judged_next,
            estimate=est,
            q=q_wcs,
            q_tcs=tcs_from_wcs_yaw(q_wcs, at.cos, at.sin),
            uav_variance=u2,
            prediction_error=np.linalg.norm(est.position - true_next, axis=-1),
            correlated=correlated,
        )
    return out


def receiver_estimate(
    spec: EstimatorSpec,
    measured: FloatArray,
    fps: float,
    receivers: ReceiverPair | None,
    camera: bool,
) -> tuple[Estimate, CorrelatedError] | None:
    """The receiver-aware constant-velocity filter of a Gauss-Markov subject receiver's held
    fixes ``measured`` (C, N, 3) (:func:`uavcine.estimation.fixes_filter.kalman_cv_fixes`:
    updates at the fixes' deliveries, at their epochs, R its white part, the Gauss-Markov part
    an augmented state) and the correlated error it leaves (the UAV receiver's, when its error
    moves the ``camera``). None where it does not apply: no receivers, white subject fixes (the
    per-frame filter is then the exact one), or not a time-varying ``kalman-cv``."""
    if receivers is None or spec.kind != "kalman-cv" or spec.steady_state:
        return None
    subject, drone = receivers.subject, receivers.drone
    if not isinstance(subject, GaussMarkovGNSS):
        return None
    t = np.arange(measured.shape[1]) / fps
    epochs = subject.fix_times(t)
    new = np.concatenate([[True], np.diff(epochs) > 0])
    run = kalman_cv_fixes(
        measured,
        fps,
        new_fix=new,
        lag_s=t - epochs,
        sigma_white=subject.sigma_white,
        process_noise=spec.q,
        markov_sigma=subject.sigma_markov,
        markov_tau_s=subject.tau_s,
    )
    # Decision m judges frame m + 3 against frame m + 2: the frames' delivery schedules from 3.
    uav: dict[str, object] = {}
    if camera and isinstance(drone, GaussMarkovGNSS):
        uav_epochs = drone.fix_times(t)
        uav = {
            "uav_markov": drone.sigma_markov,
            "uav_tau_s": drone.tau_s,
            "uav_white": drone.sigma_white,
            "uav_rate_hz": drone.rate_hz,
            "uav_new": np.concatenate([[True], np.diff(uav_epochs) > 0])[3:],
        }
    elif camera and isinstance(drone, WhiteNoise):
        uav = {"uav_white": drone.sigma}
    # The subject's correlated error is in the filter's state; the UAV's is left.
    correlated = correlated_error(0.0, 1.0, fps, **uav)  # type: ignore[arg-type]
    sl = slice(2, measured.shape[1] - 1)  # decisions t = 2 .. N-2 use x_{t+1|t}
    est = Estimate(
        np.ascontiguousarray(run.predicted[:, sl, :, 0]),
        np.ascontiguousarray(run.predicted[:, sl, :, 1]),
        np.ascontiguousarray(run.variance[sl]),
        np.ascontiguousarray(run.step_covariance[sl]),
    )
    return est, correlated


def axis_variance(value: ArrayLike, name: str) -> FloatArray:
    """Per-axis variance (3,) [m^2] of a per-axis sigma (a float or (3,)), checked by ``name``."""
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
    """The paper's readings of q as estimates of p_{t+1} (module docstring of
    :mod:`uavcine.loop.estimator_loop`), and q (C, M, 3) in WCS axes; variances against the
    judged position (true, or measured when ``measured_gt``)."""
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

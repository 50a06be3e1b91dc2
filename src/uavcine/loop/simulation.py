"""Closed-loop simulation of the paper's evaluation protocol (Section 5), vectorised over clips.

At each decision frame t the on-board system knows the noisy target positions p~ up to t and the
UAV's own noisy position. It

1. estimates the target velocity from the last two noisy positions, v^_t = F (p~_t - p~_{t-1}),
2. predicts the next position by uniform linear motion, p^_{t+1} = p~_t + v^_t / F,
3. builds the predicted TCS (origin p^_{t+1}, heading from v^_t) and flies the UAV to the motion
   type's planned position x(t+1) in it, the gimbal looking at p^_{t+1},
4. sets the focal length to the shot's f_s at the planned distance (a dolly zoom for the types
   whose distance varies), clamped to the lens's zoom range,
5. predicts a tracking failure when f_s > f_max (Eq 6), f_max from Eq (1) with the planned x(t+1),
   the estimated q_t and the frame's R_max.

The ground truth projects the target's position at t+1 with the camera actually used: the UAV is
at its commanded position minus its own GNSS error (it flies to where its receiver says it is),
looking where it was commanded to look. A tracking failure is a projected distance from the image
centre above R_max. Positive = "infeasible / tracking failure".

Readings of the paper's wording (``q_estimator`` and ``ground_truth``; see ``docs/model.md``):

* ``causal`` (default): q_t = v^_t - v^_{t-1}, the velocity change over the last step, assumed to
  repeat over the next one (temporally local constant acceleration). Known at decision time. The
  paper writes the difference the other way round ("estimated velocity at t-1 minus the noisy
  velocity at t"); the magnitude is the same and only the tiny depth term of Eq (1) changes sign,
  so we keep the sign that makes q the deviation of the actual motion from the prediction.
* ``lookahead``: q_t = v^_{t+1} - v^_t = F (p~_{t+1} - p^_{t+1}), using the measurement at t+1,
  which an on-board system does not have when it decides.
* ``oracle``: q_t = F (p_{t+1} - p^_{t+1}) with the true position: the actual deviation. With no
  UAV noise and ``ground_truth="geometric"`` the rule is then exact (a test checks this).
* ground truth ``geometric`` (default): project the true target position at t+1;
  ``measured``: project the noisy measured one.

Other estimators (:func:`simulate_estimators`, :mod:`uavcine.estimation.estimators`): a polynomial
fit or a Kalman filter predicts the next position p*_{t+1} with a variance. Its q for Eq (1) is
q*_t = F (p*_{t+1} - p^_{t+1}), the predicted deviation from the placement, and its predicted
covariance, projected onto the image axes r1, r2, gives P(tracking failure) (a score in [0, 1]
with a threshold instead of yes/no). The UAV is placed by uniform linear motion as in the
paper (``placement="ulm"``, the default: the ground truth is then the same for every estimator
and :func:`simulate_variants`' numbers do not change), or by the estimator's own prediction and
velocity (``placement="estimator"``: its q is then 0 by construction, so only the probability
rule predicts anything).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from uavcine.estimation.readings import paper_prediction
from uavcine.loop.config import ClosedLoopResult, SimulationConfig
from uavcine.loop.estimator_loop import EstimatorScores, simulate_estimators
from uavcine.loop.params import GROUND_TRUTHS, Q_ESTIMATORS
from uavcine.loop.placement import (
    check_clips,
    failure_labels,
    headings,
    image_offsets,
    loop_f_max,
    pose,
    tcs_from_wcs_yaw,
    with_lens,
    with_tracker_state,
)
from uavcine.loop.servo import GimbalAngles
from uavcine.model.motions import Motion
from uavcine.util.validation import FloatArray

__all__ = [
    "ClosedLoopResult",
    "EstimatorScores",
    "SimulationConfig",
    "Variants",
    "clip_sample",
    "simulate",
    "simulate_estimators",
    "simulate_shot_variants",
    "simulate_variants",
]


def simulate(
    true_positions: FloatArray,
    measured_positions: FloatArray,
    uav_errors: FloatArray,
    motion: Motion,
    coverage: float,
    config: SimulationConfig,
) -> ClosedLoopResult:
    """Run the closed loop over C clips of N frames at once.

    Parameters
    ----------
    true_positions : ndarray, shape (C, N, 3)
        True target positions, WCS [m], at the frame rate.
    measured_positions : ndarray, shape (C, N, 3)
        The same positions as measured (true + sensor error) [m].
    uav_errors : ndarray, shape (C, N, 3)
        The UAV receiver's position error at each frame [m]; the UAV's true position is the
        commanded one minus this error.
    motion : Motion
        The motion type model; clip time 0 is frame 0.
    coverage : float
        The shot's target coverage c_s (e.g. ``ShotType.CU.coverage``).
    config : SimulationConfig
        Frame rate, camera, R_max policy and the protocol's readings.

    Returns
    -------
    ClosedLoopResult
        Decisions for frames t = 2 .. N-2 (M = N - 3 of them).
    """
    reading = (config.q_estimator, config.ground_truth)
    out = simulate_variants(
        true_positions, measured_positions, uav_errors, motion, coverage, config, [reading]
    )
    return out.result(reading)


@dataclass(frozen=True, slots=True)
class Variants:
    """The shared geometry of one closed loop and the labels of several readings.

    ``labels[(q_estimator, ground_truth)] = (predicted_failure, failure)``, bool (C, M) each;
    ``q[q_estimator]`` (C, M, 3) in TCS axes, ``f_max[q_estimator]`` and
    ``offset_px[ground_truth]`` (C, M).
    """

    base: ClosedLoopResult
    labels: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]
    q: dict[str, FloatArray]
    f_max: dict[str, FloatArray]
    offset_px: dict[str, FloatArray]
    target_position: FloatArray

    def result(self, reading: tuple[str, str]) -> ClosedLoopResult:
        """The full per-frame result for one reading."""
        q, g = reading
        pred, fail = self.labels[reading]
        return replace(
            self.base,
            q=self.q[q],
            f_max=self.f_max[q],
            offset_px=self.offset_px[g],
            predicted_failure=pred,
            failure=fail,
        )

    def sample(self, clip: int, reading: tuple[str, str]) -> dict[str, object]:
        """One clip's per-frame arrays (for plots): t, focal length, f_max, offset, R_max,
        labels, camera positions, the predicted and the true target positions."""
        return clip_sample(self.result(reading), clip, self.target_position)


def clip_sample(r: ClosedLoopResult, clip: int, target: FloatArray) -> dict[str, object]:
    """One clip's per-frame arrays of a result, for plots: t, focal length, f_max, offset,
    R_max, labels, camera positions, the predicted and the true target positions (``target``
    (C, M, 3) [m], the judged frames')."""
    return {
        "t": r.t_next,
        "focal_length": r.focal_length[clip],
        "f_max": r.f_max[clip],
        "offset_px": r.offset_px[clip],
        "r_max_px": r.r_max_px[clip],
        "predicted_failure": r.predicted_failure[clip],
        "failure": r.failure[clip],
        "camera_position": r.camera_position[clip],
        "predicted_target": r.predicted_target[clip],
        "target_position": target[clip],
    }


def simulate_variants(
    true_positions: FloatArray,
    measured_positions: FloatArray,
    uav_errors: FloatArray,
    motion: Motion,
    coverage: float,
    config: SimulationConfig,
    readings: Sequence[tuple[str, str]],
    *,
    gimbal: GimbalAngles | None = None,
) -> Variants:
    """:func:`simulate` for several (q_estimator, ground_truth) readings, sharing the geometry.

    The geometry (prediction, TCS, UAV pose, focal length, R_max) does not depend on the
    reading; each q estimator costs one Eq (1) evaluation and each ground truth one projection.
    """
    return simulate_shot_variants(
        true_positions,
        measured_positions,
        uav_errors,
        motion,
        [coverage],
        config,
        readings,
        gimbal=gimbal,
    )[0]


def simulate_shot_variants(
    true_positions: FloatArray,
    measured_positions: FloatArray,
    uav_errors: FloatArray,
    motion: Motion,
    coverages: Sequence[float],
    config: SimulationConfig,
    readings: Sequence[tuple[str, str]],
    *,
    gimbal: GimbalAngles | None = None,
) -> list[Variants]:
    """:func:`simulate_variants` for several shots (``coverages``) of one loop, in order.

    The prediction, the TCS and the UAV's flight and gimbal (:func:`uavcine.loop.placement.
    pose`, the expensive part with dynamics) do not depend on the shot: they are computed once,
    and each shot costs its lens, Eq (1) and the projections. ``gimbal``: the servo's pan and
    tilt (C, M) [rad] from a run elsewhere, with ``aim: visual`` (:func:`uavcine.loop.
    placement.pose`).
    """
    p, pm = true_positions, measured_positions
    check_clips(p, pm, uav_errors)
    for q, g in readings:
        if q not in Q_ESTIMATORS or g not in GROUND_TRUTHS:
            raise ValueError(f"unknown reading {(q, g)!r}")
    fps = config.fps

    prediction = paper_prediction(pm, fps)
    at = pose(
        prediction.position,
        headings(pm, config),
        uav_errors,
        motion,
        config,
        subject=p[:, 3:],
        subject_fix=pm[:, 2:-1],
        gimbal=gimbal,
    )
    q_wcs = {q: prediction.q(q, pm, p, fps) for q in sorted({q for q, _ in readings})}
    out = []
    for coverage in coverages:
        loop = with_tracker_state(with_lens(at, coverage, config), p[:, 3:], config)
        offsets: dict[str, FloatArray] = {}
        for g in sorted({g for _, g in readings}):
            offsets[g] = image_offsets(loop, p[:, 3:] if g == "geometric" else pm[:, 3:], config)
        q_tcs: dict[str, FloatArray] = {}
        f_max: dict[str, FloatArray] = {}
        for q, v in q_wcs.items():
            q_tcs[q] = tcs_from_wcs_yaw(v, loop.cos, loop.sin)
            f_max[q] = loop_f_max(loop, q_tcs[q], config)
        labels = {(q, g): failure_labels(loop, f_max[q], offsets[g]) for q, g in readings}
        q0, g0 = readings[0]
        base = loop.result(q_tcs[q0], f_max[q0], offsets[g0], labels[(q0, g0)])
        out.append(Variants(base, labels, q_tcs, f_max, offsets, p[:, 3:]))
    return out

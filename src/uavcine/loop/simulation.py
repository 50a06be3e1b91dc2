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
  UAV noise and ``ground_truth="true"`` the rule is then exact (a test checks this).
* ground truth ``true`` (default): project the true target position at t+1; ``measured``: project
  the noisy measured one.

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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from uavcine.estimation.estimators import (
    Estimate,
    EstimatorSpec,
    disk_exceedance,
    estimate,
    polyfit_weights,
)
from uavcine.loop.params import GROUND_TRUTHS, PLACEMENTS, Q_ESTIMATORS, check, default
from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.constraints import max_focal_length
from uavcine.model.feasibility import AdaptiveRMax, FixedRMax
from uavcine.model.geometry import headings_from_velocities, look_at_rotation, tcs_from_wcs_rotation
from uavcine.model.motions import Motion
from uavcine.model.shots import coverage_for_focal_length, focal_length_for_coverage
from uavcine.util.validation import FloatArray

__all__ = [
    "ClosedLoopResult",
    "EstimatorScores",
    "SimulationConfig",
    "Variants",
    "simulate",
    "simulate_estimators",
    "simulate_variants",
]

QEstimator = Literal["causal", "lookahead", "oracle"]
GroundTruth = Literal["true", "measured"]
Placement = Literal["ulm", "estimator"]
_DEFAULT_Q: QEstimator = default("q_estimator")
_DEFAULT_GT: GroundTruth = default("ground_truth")


@dataclass(frozen=True, slots=True)
class SimulationConfig:
    """Everything about a closed-loop run except the target motion and the noise draws.

    Attributes
    ----------
    fps : float
        Frame rate F [Hz].
    target_radius : float
        Sphere radius R_t [m].
    camera : Camera
        Resolution, pixel size, zoom range.
    r_max : FixedRMax or AdaptiveRMax
        Search radius policy (default the paper's adaptive one, w = 1.5).
    q_estimator : {"causal", "lookahead", "oracle"}
        Reading of q_t (module docstring).
    ground_truth : {"true", "measured"}
        Which target position at t+1 the ground truth projects.
    exact_focal : bool
        f_s from the exact sphere silhouette (default) or Eq (14).
    heading_window_s : float
        Baseline [s] of the course estimate that orients the TCS (see ``_headings``); 1 s by
        default, ``1 / fps`` for the paper's literal one-frame velocity.
    min_heading_speed : float
        Estimated horizontal speed [m/s] below which the TCS heading is held from the last frame.
    """

    fps: float = default("fps")
    target_radius: float = default("target_radius")
    camera: Camera = ZENMUSE_Z30
    r_max: FixedRMax | AdaptiveRMax = field(default_factory=AdaptiveRMax)
    q_estimator: QEstimator = _DEFAULT_Q
    ground_truth: GroundTruth = _DEFAULT_GT
    exact_focal: bool = default("exact_focal")
    min_heading_speed: float = default("min_heading_speed")
    heading_window_s: float = default("heading_window_s")

    def __post_init__(self) -> None:
        for name in _CHECKED:
            object.__setattr__(self, name, check(name, getattr(self, name)))


_CHECKED = (
    "fps",
    "target_radius",
    "q_estimator",
    "ground_truth",
    "exact_focal",
    "min_heading_speed",
    "heading_window_s",
)


@dataclass(frozen=True, slots=True)
class ClosedLoopResult:
    """Per-frame results of :func:`simulate`; arrays of shape (C, M) for C clips, M decisions.

    Decision m of a clip is made at frame t = m + 2 about frame t + 1.

    Attributes
    ----------
    t_next : ndarray, shape (M,)
        Clip time of the judged frame t + 1 [s].
    x_plan : ndarray, shape (M, 3)
        Planned UAV position in the predicted TCS [m].
    camera_position : ndarray, shape (C, M, 3)
        Where the camera actually was, WCS [m].
    predicted_target : ndarray, shape (C, M, 3)
        The predicted target position p^_{t+1} the UAV was placed for and the gimbal aimed at,
        WCS [m].
    look : ndarray, shape (M, 3, 3)
        Gimbal rotation in the predicted TCS (``cam_from_tcs``); see :attr:`cam_from_wcs`.
    heading : ndarray, shape (C, M)
        Predicted TCS heading [rad].
    focal_length : ndarray, shape (C, M)
        Focal length used, f_s clamped to the zoom range [m].
    zoom_clamped : ndarray of bool, shape (C, M)
        f_s was outside the zoom range.
    f_max : ndarray, shape (C, M)
        Eq (1) from the noisy quantities [m].
    r_max_px, offset_px : ndarray, shape (C, M)
        Search radius, and the distance between the images of the judged target position and
        of the predicted one, seen from the actual camera [px] (the image centre's distance
        when the UAV is where it was commanded).
    predicted_failure, failure : ndarray of bool, shape (C, M)
        The rule's prediction f > f_max, and the ground truth offset > R_max.
    """

    t_next: FloatArray
    x_plan: FloatArray
    camera_position: FloatArray
    predicted_target: FloatArray
    look: FloatArray
    heading: FloatArray
    focal_length: FloatArray
    zoom_clamped: np.ndarray
    f_max: FloatArray
    r_max_px: FloatArray
    offset_px: FloatArray
    predicted_failure: np.ndarray
    failure: np.ndarray

    @property
    def cam_from_wcs(self) -> FloatArray:
        """Gimbal rotation in WCS, (C, M, 3, 3)."""
        return self.look @ tcs_from_wcs_rotation(self.heading)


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
    ``f_max[q_estimator]`` and ``offset_px[ground_truth]`` (C, M).
    """

    base: ClosedLoopResult
    labels: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]]
    f_max: dict[str, FloatArray]
    offset_px: dict[str, FloatArray]

    def result(self, reading: tuple[str, str]) -> ClosedLoopResult:
        """The full per-frame result for one reading."""
        q, g = reading
        pred, fail = self.labels[reading]
        return replace(
            self.base,
            f_max=self.f_max[q],
            offset_px=self.offset_px[g],
            predicted_failure=pred,
            failure=fail,
        )

    def sample(self, clip: int, reading: tuple[str, str]) -> dict[str, object]:
        """One clip's per-frame arrays (for plots): t, focal length, f_max, offset, R_max,
        labels, camera positions."""
        r = self.result(reading)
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
        }


def simulate_variants(
    true_positions: FloatArray,
    measured_positions: FloatArray,
    uav_errors: FloatArray,
    motion: Motion,
    coverage: float,
    config: SimulationConfig,
    readings: Sequence[tuple[str, str]],
) -> Variants:
    """:func:`simulate` for several (q_estimator, ground_truth) readings, sharing the geometry.

    The geometry (prediction, TCS, UAV pose, focal length, R_max) does not depend on the
    reading; each q estimator costs one Eq (1) evaluation and each ground truth one projection.
    """
    p, pm = true_positions, measured_positions
    if p.ndim != 3 or p.shape[-1] != 3 or pm.shape != p.shape or uav_errors.shape != p.shape:
        raise ValueError(
            "'true_positions', 'measured_positions' and 'uav_errors' must share a shape (C, N, 3): "
            f"got {p.shape}, {pm.shape}, {uav_errors.shape}"
        )
    for q, g in readings:
        if q not in Q_ESTIMATORS or g not in GROUND_TRUTHS:
            raise ValueError(f"unknown reading {(q, g)!r}")
    n = p.shape[1]
    if n < 4:
        raise ValueError(f"a clip needs at least 4 frames: got {n}")
    fps = config.fps

    v_hat = np.diff(pm, axis=1) * fps  # v_hat[:, k] = v^_{k+1}
    vt = v_hat[:, 1:-1]  # v^_t for t = 2 .. N-2
    p_pred = pm[:, 2:-1] + vt / fps  # uniform linear motion, p^_{t+1}
    heading = _headings(pm, config)
    loop = _place(p_pred, heading, uav_errors, motion, coverage, config)

    offsets: dict[str, FloatArray] = {}
    for g in sorted({g for _, g in readings}):
        offsets[g] = _offsets(loop, p[:, 3:] if g == "true" else pm[:, 3:], config)
    f_max: dict[str, FloatArray] = {}
    for q in sorted({q for q, _ in readings}):
        if q == "causal":
            q_wcs = vt - v_hat[:, :-2]  # v^_t - v^_{t-1}
        elif q == "lookahead":
            q_wcs = (pm[:, 3:] - p_pred) * fps
        else:
            q_wcs = (p[:, 3:] - p_pred) * fps
        f_max[q] = _f_max(loop, q_wcs, config)
    focal, r_max = loop.focal, loop.r_max
    labels = {(q, g): (focal > f_max[q], offsets[g] > r_max) for q, g in readings}
    q0, g0 = readings[0]
    base = loop.result(f_max[q0], offsets[g0], labels[(q0, g0)])
    return Variants(base, labels, f_max, offsets)


@dataclass(frozen=True, slots=True)
class _Loop:
    """The geometry of one closed loop: where the UAV was sent, the camera and the lens.

    Arrays (C, M, ...) for C clips and M decisions, (M, ...) where the same for every clip.
    """

    t_next: FloatArray  # (M,) clip time of frame t + 1 [s]
    x_plan: FloatArray  # (M, 3) planned UAV position in the predicted TCS [m]
    target: FloatArray  # (C, M, 3) predicted target position the UAV is placed for, WCS [m]
    heading: FloatArray  # (C, M) predicted TCS heading [rad]
    cos: FloatArray  # (C, M) cos(heading)
    sin: FloatArray  # (C, M) sin(heading)
    commanded: FloatArray  # (C, M, 3) commanded camera position, WCS [m]
    camera_position: FloatArray  # (C, M, 3) actual camera position, WCS [m]
    look: FloatArray  # (M, 3, 3) cam_from_tcs
    focal: FloatArray  # (C, M) focal length used [m]
    zoom_clamped: np.ndarray  # (C, M) bool
    r_max: FloatArray  # (C, M) [px]

    def result(
        self,
        f_max: FloatArray,
        offset_px: FloatArray,
        labels: tuple[np.ndarray, np.ndarray],
    ) -> ClosedLoopResult:
        return ClosedLoopResult(
            t_next=self.t_next,
            x_plan=self.x_plan,
            camera_position=self.camera_position,
            predicted_target=self.target,
            look=self.look,
            heading=self.heading,
            focal_length=self.focal,
            zoom_clamped=self.zoom_clamped,
            f_max=f_max,
            r_max_px=self.r_max,
            offset_px=offset_px,
            predicted_failure=labels[0],
            failure=labels[1],
        )


def _place(
    p_pred: FloatArray,
    heading: FloatArray,
    uav_errors: FloatArray,
    motion: Motion,
    coverage: float,
    config: SimulationConfig,
) -> _Loop:
    """Fly to the motion's planned position in the predicted TCS (origin ``p_pred`` (C, M, 3),
    ``heading`` (C, M)), look at ``p_pred``, zoom to the shot's f_s; the UAV's own error
    ``uav_errors`` (C, N, 3) displaces the camera."""
    cam = config.camera
    n = uav_errors.shape[1]
    t_next = np.arange(3, n) / config.fps
    x_plan = motion.position(t_next)  # (M, 3)
    # The TCS differs from WCS by a yaw only: rotate with its cosine and sine (cheaper than
    # (C, M, 3, 3) matrix products, and the same numbers).
    c, sn = np.cos(heading), np.sin(heading)
    commanded = p_pred + _wcs_from_tcs(x_plan, c, sn)
    camera_position = commanded - uav_errors[:, 3:]
    look = look_at_rotation(-x_plan)  # cam_from_tcs, (M, 3, 3)

    distance = np.linalg.norm(x_plan, axis=-1)
    radius = config.target_radius
    exact = config.exact_focal
    f_s = focal_length_for_coverage(coverage, distance, radius, camera=cam, exact=exact)
    f_used = np.clip(f_s, cam.focal_min, cam.focal_max)
    achieved = coverage_for_focal_length(f_used, distance, radius, camera=cam, exact=exact)
    shape = heading.shape
    r_max = np.broadcast_to(config.r_max(achieved * cam.height_px / 2.0, cam.height_px), shape)
    focal = np.broadcast_to(f_used, shape)
    return _Loop(
        t_next=t_next,
        x_plan=x_plan,
        target=p_pred,
        heading=heading,
        cos=c,
        sin=sn,
        commanded=commanded,
        camera_position=camera_position,
        look=look,
        focal=focal,
        zoom_clamped=np.broadcast_to(f_used != f_s, shape),
        r_max=r_max,
    )


def _offsets(loop: _Loop, target_next: FloatArray, config: SimulationConfig) -> FloatArray:
    """The ground truth's image distance [px], (C, M): between the images of ``target_next``
    (C, M, 3) and of the predicted position the gimbal was pointed at, both seen by the camera
    actually used (the paper: "compare the 2D projection of the estimated 3D target position"
    with the actual one). +inf when either is at or behind the camera.

    With the UAV where it was commanded the predicted position is the image centre. A UAV
    position error shifts both images alike, so a steady receiver offset is not counted as
    tracker drift (it moves the whole view, which the tracker follows).
    """
    ut, vt, front_t = _image_px(loop, target_next, config)
    up, vp, front_p = _image_px(loop, loop.target, config)
    out: FloatArray = np.where(front_t & front_p, np.hypot(ut - up, vt - vp), np.inf)
    return out


def _image_px(
    loop: _Loop, points: FloatArray, config: SimulationConfig
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Image coordinates relative to the principal point [px] (Eqs 7-9) of points (C, M, 3),
    and whether each is in front of the camera."""
    sx, sy = config.camera.pixel_size
    rel = _tcs_from_wcs(points - loop.camera_position, loop.cos, loop.sin)
    pc = np.einsum("mij,cmj->cmi", loop.look, rel)
    depth = pc[..., 2]
    front = depth > 0
    scale = loop.focal / np.where(front, depth, 1.0)
    return scale * pc[..., 0] / sx, scale * pc[..., 1] / sy, front


def _headings(measured: FloatArray, config: SimulationConfig) -> FloatArray:
    """TCS heading at the decision frames t = 2 .. N-2, (C, M) [rad].

    The course over the ground is estimated from the noisy positions over the last
    ``heading_window_s``: psi_t = atan2 of p~_t - p~_{t-W} (W frames, fewer at a clip's start).
    W = 1 frame is the paper's literal reading (the same one-step velocity as the prediction);
    at sigma = 0.25 m and 30 fps that velocity has ~10 m/s of noise per axis, more than a
    cyclist's speed, and the UAV's planned position would jump around the target every frame.
    """
    fps = config.fps
    n = measured.shape[1]
    w = max(1, round(config.heading_window_s * fps))
    t = np.arange(n)
    start = np.maximum(t - w, 0)
    span = np.maximum(t - start, 1) / fps
    v = (measured - measured[:, start]) / span[:, None]
    return headings_from_velocities(v, min_speed=config.min_heading_speed)[:, 2:-1]


def _f_max(loop: _Loop, q_wcs: FloatArray, config: SimulationConfig) -> FloatArray:
    """Eq (1) at the planned position for deviations ``q_wcs`` (C, M, 3) [m/s]; 0 if R_max = 0."""
    positive = loop.r_max > 0
    f = max_focal_length(
        loop.x_plan,
        _tcs_from_wcs(q_wcs, loop.cos, loop.sin),
        fps=config.fps,
        r_max=np.where(positive, loop.r_max, 1.0),
        pixel_size=config.camera.pixel_size,
    )
    out: FloatArray = np.where(positive, f, 0.0)
    return out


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
        The UAV receiver's per-axis standard deviation [m] (default ``sigma``): its error moves
        the camera, so it adds to the predicted covariance of the image offset.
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
    if p.ndim != 3 or p.shape[-1] != 3 or pm.shape != p.shape or uav_errors.shape != p.shape:
        raise ValueError(
            "'true_positions', 'measured_positions' and 'uav_errors' must share a shape (C, N, 3): "
            f"got {p.shape}, {pm.shape}, {uav_errors.shape}"
        )
    n = p.shape[1]
    if n < 4:
        raise ValueError(f"a clip needs at least 4 frames: got {n}")
    if placement not in PLACEMENTS:
        raise ValueError(f"'placement' must be one of {', '.join(PLACEMENTS)}: {placement!r}")
    if not 0.0 < float(p_threshold) < 1.0:
        raise ValueError(f"'p_threshold' must be in (0, 1): {p_threshold!r}")
    s2 = _axis_variance(sigma, "sigma")
    u2 = s2 if uav_sigma is None else _axis_variance(uav_sigma, "uav_sigma")
    fps = config.fps
    measured_gt = config.ground_truth == "measured"
    target_next = pm[:, 3:] if measured_gt else p[:, 3:]

    v_hat = np.diff(pm, axis=1) * fps
    p_ulm = pm[:, 2:-1] + v_hat[:, 1:-1] / fps
    shared: _Loop | None = None
    shared_offsets: FloatArray | None = None
    if placement == "ulm":
        heading = _headings(pm, config)
        shared = _place(p_ulm, heading, uav_errors, motion, coverage, config)
        shared_offsets = _offsets(shared, target_next, config)

    out: dict[str, EstimatorScores] = {}
    for name, spec in estimators.items():
        q_paper: FloatArray | None = None
        if spec.kind == "paper":
            est, q_paper = _paper_estimate(config.q_estimator, p, pm, fps, s2, measured_gt)
        else:
            est = estimate(spec, pm, fps, np.sqrt(s2))
            if measured_gt:  # the judged position carries the sensor's error too
                est = replace(est, variance=est.variance + s2)
        if shared is not None and shared_offsets is not None:
            loop, offsets = shared, shared_offsets
        else:
            heading = headings_from_velocities(est.velocity, min_speed=config.min_heading_speed)
            loop = _place(est.position, heading, uav_errors, motion, coverage, config)
            offsets = _offsets(loop, target_next, config)
        if q_paper is not None and placement == "ulm":
            q_wcs = q_paper  # the reading's own q: simulate_variants' numbers exactly
        else:
            q_wcs = (est.position - loop.target) * fps
        f_max = _f_max(loop, q_wcs, config)
        labels = (loop.focal > f_max, offsets > loop.r_max)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(f_max > 0, loop.focal / f_max, np.inf)
        out[name] = EstimatorScores(
            result=loop.result(f_max, offsets, labels),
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
    p: FloatArray,
    pm: FloatArray,
    fps: float,
    s2: FloatArray,
    measured_gt: bool,
) -> tuple[Estimate, FloatArray]:
    """The paper's readings of q as estimates of p_{t+1} (module docstring), and q (C, M, 3);
    variances against the judged position (true, or measured when ``measured_gt``)."""
    m = p.shape[1] - 3
    v_hat = np.diff(pm, axis=1) * fps
    p_ulm = pm[:, 2:-1] + v_hat[:, 1:-1] / fps
    if reading == "causal":
        q = v_hat[:, 1:-1] - v_hat[:, :-2]
        w, wv = polyfit_weights(3)  # the quadratic through z_{t-2}, z_{t-1}, z_t
        var = s2 * float(w @ w) + (s2 if measured_gt else 0.0)  # 19 sigma^2
        velocity = (wv[0] * pm[:, 2:-1] + wv[1] * pm[:, 1:-2] + wv[2] * pm[:, :-3]) * fps
    elif reading == "lookahead":
        q = (pm[:, 3:] - p_ulm) * fps
        var = np.zeros(3) if measured_gt else s2
        velocity = v_hat[:, 2:]
    else:
        q = (p[:, 3:] - p_ulm) * fps
        var = s2 if measured_gt else np.zeros(3)
        velocity = np.diff(p, axis=1)[:, 2:] * fps
    return Estimate(p_ulm + q / fps, velocity, np.broadcast_to(var, (m, 3)).copy()), q


def _failure_probability(
    loop: _Loop, est: Estimate, uav_var: FloatArray, config: SimulationConfig
) -> FloatArray:
    """P(|offset| > R_max) for the estimate's Gaussian, projected on the image (C, M)."""
    sx, sy = config.camera.pixel_size
    # Rows r1, r2, r3 of cam_from_wcs: the gimbal's rows (TCS axes) yawed back to WCS.
    rows = [_wcs_from_tcs(loop.look[:, i], loop.cos, loop.sin) for i in range(3)]  # (C, M, 3)
    rel = est.position - loop.commanded
    depth = np.sum(rows[2] * rel, axis=-1)
    front = depth > 0
    scale = loop.focal / np.where(front, depth, 1.0)
    # J = (f / depth) [r1 / s_x; r2 / s_y] maps a displacement [m] to pixels; the mean is the
    # exact projection of the estimate (the camera looks at the placement's target).
    j1 = rows[0] * (scale / sx)[..., None]
    j2 = rows[1] * (scale / sy)[..., None]
    mean = np.stack([np.sum(j1 * rel, axis=-1), np.sum(j2 * rel, axis=-1)], axis=-1)
    var = est.variance + uav_var  # (M, 3): per WCS axis, independent
    # S = J diag(var) J' (2 x 2, symmetric)
    c11 = np.sum(j1 * j1 * var, axis=-1)
    c12 = np.sum(j1 * j2 * var, axis=-1)
    c22 = np.sum(j2 * j2 * var, axis=-1)
    cov = np.stack([np.stack([c11, c12], -1), np.stack([c12, c22], -1)], -2)
    p_fail = disk_exceedance(mean, cov, loop.r_max)
    out: FloatArray = np.where(front & (loop.r_max > 0), p_fail, 1.0)
    return out


def _tcs_from_wcs(v: FloatArray, c: FloatArray, s: FloatArray) -> FloatArray:
    """Yaw a WCS vector (C, M, 3) into TCS axes; c, s = cos, sin of the heading (C, M)."""
    out = np.empty(np.broadcast_shapes(v.shape, (*c.shape, 3)))
    out[..., 0] = c * v[..., 0] + s * v[..., 1]
    out[..., 1] = c * v[..., 1] - s * v[..., 0]
    out[..., 2] = v[..., 2]
    return out


def _wcs_from_tcs(v: FloatArray, c: FloatArray, s: FloatArray) -> FloatArray:
    """The inverse yaw of :func:`_tcs_from_wcs`."""
    return _tcs_from_wcs(v, c, -s)

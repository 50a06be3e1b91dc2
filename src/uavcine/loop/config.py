"""The closed loop's configuration and its typed per-frame record.

:class:`SimulationConfig` holds everything about a run but the target motion and the noise draws,
its defaults and checks from :mod:`uavcine.loop.params`; :class:`ClosedLoopResult` is what the
loop returns for every judged frame (see :mod:`uavcine.loop.simulation`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from uavcine.loop.params import PARAMS, check, default
from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.feasibility import AdaptiveRMax, RMaxPolicy, radius_model
from uavcine.model.geometry import tcs_from_wcs_rotation
from uavcine.util.validation import FloatArray

__all__ = [
    "CONFIG_PARAMS",
    "SERVO_PARAMS",
    "Aim",
    "ClosedLoopResult",
    "GroundTruth",
    "Placement",
    "QEstimator",
    "Rule",
    "SimulationConfig",
    "UavNoise",
]

#: A paper reading (causal, lookahead, oracle) or an estimator's name (``loop.params.Q_FILTERS``,
#: ``polyfit-N``); only :func:`uavcine.loop.estimator_loop.simulate_estimators` runs the latter.
QEstimator = str
UavNoise = Literal["camera", "rule"]
GroundTruth = Literal["geometric", "measured"]
Placement = Literal["ulm", "estimator"]
Rule = Literal["paper", "tracker"]
Aim = Literal["gnss", "visual"]
_DEFAULT_Q: QEstimator = default("q_estimator")
_DEFAULT_GT: GroundTruth = default("ground_truth")
_DEFAULT_RULE: Rule = default("rule")
_DEFAULT_UAV_NOISE: UavNoise = default("uav_noise")
_DEFAULT_AIM: Aim = default("aim")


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
    r_max : FixedRMax, AdaptiveRMax or TrackerModel
        The rule's radius model (default the paper's adaptive one, w = 1.5;
        :func:`uavcine.model.feasibility.radius_model` builds one by name).
    rule : {"paper", "tracker"}
        The feasibility rule (:mod:`uavcine.model.feasibility`): the image offset from the centre
        at t + 1 (the paper), or the displacement since frame t that a tracker must follow.
    q_estimator : str
        How q_t (the target's deviation from uniform linear motion over the next frame) is
        read: ``causal`` (v^_t - v^_{t-1}, what a drone knows at t), ``lookahead`` (from the
        fix at t + 1) or ``oracle`` (the true position), the paper's readings; or an
        estimator's name (``kf-cv``, ``kf-ca``, ``polyfit-N``: :data:`QEstimator`).
    ground_truth : {"geometric", "measured"}
        Which target position at t+1 the ground truth projects.
    exact_focal : bool
        f_s from the exact sphere silhouette (default) or Eq (14).
    heading_window_s : float
        Baseline [s] of the course estimate that orients the TCS (see ``_headings``); 1 s by
        default, ``1 / fps`` for the paper's literal one-frame velocity.
    min_heading_speed : float
        Estimated horizontal speed [m/s] below which the TCS heading is held from the last frame.
    dynamics : str
        The UAV and gimbal limits (:data:`uavcine.loop.dynamics.DYNAMICS`): ``"m210-z30"``
        flies the commanded positions and points the gimbal within a DJI Matrice 210 and
        Zenmuse Z30's limits; ``"teleport"`` (default for now) puts the camera on them at every
        frame.
    uav_noise : {"camera", "rule"}
        Where the UAV receiver's error enters: it displaces the camera (default: the UAV flies
        to where its receiver says it is), or the camera is where commanded and the error is in
        the rule's input only (its measured x; the paper's literal reading).
    aim : {"gnss", "visual"}
        What points the gimbal: the GNSS prediction of the subject (default, the paper's loop),
        or a PI servo on the tracker's box (:mod:`uavcine.loop.servo`; GNSS still places the
        UAV and sets the zoom).
    servo_kp, servo_ki : float
        The servo's proportional [1/s] and integral [1/s^2] gains on the box's angular offset.
    servo_feedforward : bool
        Whether the GNSS estimate's line-of-sight rate is fed forward to the servo.
    servo_rate : float
        The servo's rate limit on either axis [rad/s] (the dynamics' gimbal rates also apply).
    servo_latency : int
        Capture-to-command latency [frames], 1-3: the box of frame j steers frame j + L.
    """

    fps: float = default("fps")
    target_radius: float = default("target_radius")
    camera: Camera = ZENMUSE_Z30
    r_max: RMaxPolicy = field(default_factory=AdaptiveRMax)
    rule: Rule = _DEFAULT_RULE
    q_estimator: QEstimator = _DEFAULT_Q
    ground_truth: GroundTruth = _DEFAULT_GT
    exact_focal: bool = default("exact_focal")
    min_heading_speed: float = default("min_heading_speed")
    heading_window_s: float = default("heading_window_s")
    dynamics: str = default("dynamics")
    uav_noise: UavNoise = _DEFAULT_UAV_NOISE
    aim: Aim = _DEFAULT_AIM
    servo_kp: float = default("servo_kp")
    servo_ki: float = default("servo_ki")
    servo_feedforward: bool = default("servo_feedforward")
    servo_rate: float = default("servo_rate")
    servo_latency: int = default("servo_latency")

    def __post_init__(self) -> None:
        for name in CONFIG_PARAMS:
            object.__setattr__(self, name, check(name, getattr(self, name)))

    @classmethod
    def from_params(
        cls,
        values: Mapping[str, Any],
        *,
        camera: Camera = ZENMUSE_Z30,
        r_max: RMaxPolicy | None = None,
    ) -> SimulationConfig:
        """The configuration of the protocol parameters ``values`` (names of
        :data:`uavcine.loop.params.PARAMS`; those not given take the schema's default): the one
        builder every front end uses (``evaluate``, ``govern``, plans, replay, sweeps).

        Every field of the loop that is a protocol parameter comes from ``values``
        (:data:`CONFIG_PARAMS`); the radius model is ``radius_model(tracker, w=w)`` unless
        ``r_max`` is given (a plan's fixed radius). Names that are not the loop's (``seed``,
        ``noise_sigma``, ...) are ignored; a name the schema does not know is a ``ValueError``.

        >>> SimulationConfig.from_params({"fps": 25, "tracker": "paper"}).fps
        25.0
        """
        unknown = sorted(set(values) - set(PARAMS))
        if unknown:
            raise ValueError(f"unknown parameter {unknown[0]!r} (expected a name of PARAMS)")
        merged = {name: PARAMS[name].default for name in (*CONFIG_PARAMS, *_RADIUS_PARAMS)}
        merged |= {k: v for k, v in values.items() if k in merged}
        if r_max is None:
            r_max = radius_model(check("tracker", merged["tracker"]), w=check("w", merged["w"]))
        loop = {name: merged[name] for name in CONFIG_PARAMS}
        return cls(camera=camera, r_max=r_max, **loop)


CONFIG_PARAMS: tuple[str, ...] = (
    "fps",
    "rule",
    "target_radius",
    "q_estimator",
    "ground_truth",
    "exact_focal",
    "min_heading_speed",
    "heading_window_s",
    "dynamics",
    "uav_noise",
    "aim",
    "servo_kp",
    "servo_ki",
    "servo_feedforward",
    "servo_rate",
    "servo_latency",
)
"""The fields of :class:`SimulationConfig` that are protocol parameters (checked by the schema,
set by :meth:`SimulationConfig.from_params`)."""
#: The servo's parameters: they mean something only with ``aim: visual`` (the outputs of the
#: default ``gnss`` loop do not record them, so that they stay as they were).
SERVO_PARAMS: tuple[str, ...] = tuple(n for n in CONFIG_PARAMS if n.startswith("servo_"))
#: The parameters of the radius model ``from_params`` builds.
_RADIUS_PARAMS = ("tracker", "w")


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
    look : ndarray, shape (M, 3, 3), or (C, M, 3, 3) with rate-limited dynamics
        Gimbal rotation in the predicted TCS (``cam_from_tcs``); see :attr:`cam_from_wcs`.
    heading : ndarray, shape (C, M)
        Predicted TCS heading [rad].
    focal_length : ndarray, shape (C, M)
        Focal length used, f_s clamped to the zoom range [m].
    zoom_clamped : ndarray of bool, shape (C, M)
        f_s was outside the zoom range.
    q : ndarray, shape (C, M, 3)
        The velocity deviation q_t the rule used, in the predicted TCS's axes [m/s]
        (:mod:`uavcine.estimation.readings`).
    f_max : ndarray, shape (C, M)
        Eq (1) from the noisy quantities [m].
    r_max_px, offset_px : ndarray, shape (C, M)
        Search radius, and the distance between the images of the judged target position and
        of the predicted one, seen from the actual camera [px] (the image centre's distance
        when the UAV is where it was commanded).
    predicted_failure, failure : ndarray of bool, shape (C, M)
        The rule's prediction f > f_max, and the ground truth offset > R_max.
    box_offset_px : ndarray, shape (C, M, 2)
        With the tracker-aware rule, frame t's true target image (where the tracker's box is,
        and where it searches at t + 1 whatever the zoom) relative to the principal point [px];
        ``offset_px`` is then the displacement from it. Zeros with the paper's rule and at a
        clip's first decision.
    setpoint : ndarray, shape (C, M, 3)
        The UAV position commanded for frame t + 1, WCS [m] (where a teleporting UAV's receiver
        says it is; a UAV with dynamics flies towards it).
    """

    t_next: FloatArray
    x_plan: FloatArray
    camera_position: FloatArray
    predicted_target: FloatArray
    look: FloatArray
    heading: FloatArray
    focal_length: FloatArray
    zoom_clamped: np.ndarray
    q: FloatArray
    f_max: FloatArray
    r_max_px: FloatArray
    offset_px: FloatArray
    predicted_failure: np.ndarray
    failure: np.ndarray
    box_offset_px: FloatArray
    setpoint: FloatArray

    @property
    def cam_from_wcs(self) -> FloatArray:
        """Gimbal rotation in WCS, (C, M, 3, 3)."""
        return self.look @ tcs_from_wcs_rotation(self.heading)

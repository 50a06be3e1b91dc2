"""How to replay a flight: :class:`ReplayOptions` (the camera, the shot types, the estimator,
the rule and radius model, the resampling, the receivers; checked against the parameter schema
when built) and the closed loop's configuration they give, :func:`shot_list`, and the clocks a
subject's times can be on."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from uavcine.estimation.online import PAPER_READINGS
from uavcine.loop.config import SimulationConfig
from uavcine.loop.dynamics import TELEPORT
from uavcine.loop.params import TOOL_DEFAULTS, check, default
from uavcine.model.camera import DEFAULT_FPS, ZENMUSE_Z30, Camera
from uavcine.model.feasibility import RMaxPolicy, radius_model
from uavcine.model.shots import SHOT_TYPES, ShotType
from uavcine.postflight.replay_altitude import GNSS_ALTITUDE, SubjectAltitude
from uavcine.postflight.replay_uncertainty import Receivers, receivers
from uavcine.sources.tracks import DEFAULT_MAX_GAP_S, DEFAULT_SMOOTHING_S
from uavcine.util.validation import finite_float, positive_float

__all__ = ["MAX_OFFSET_S", "SUBJECT_CLOCKS", "ReplayOptions", "shot_list"]

#: What a subject's times can be (:func:`replay`).
SUBJECT_CLOCKS = ("log", "utc", "own")

#: The largest ``offset_s`` [s] (317 years: any two clocks; 1e308 rounds all times to one).
MAX_OFFSET_S = 1e10


@dataclass(frozen=True, slots=True)
class ReplayOptions:
    """How to replay (see :func:`replay`).

    Attributes
    ----------
    fps : float
        Video frame rate F [Hz].
    offset_s : float
        Added to the subject's times [s] (positive: the subject's clock runs behind the log's).
    camera : Camera
        Resolution, pixel size and zoom range of the drone's camera.
    shots : tuple of ShotType
        Shot types judged, widest first.
    q_estimator : str
        The estimator of the subject's next position: the paper's readings ``causal``,
        ``lookahead``, ``oracle`` (= ``lookahead`` here: the smoothed track is the truth) or
        ``kf-cv``, ``kf-ca``, ``polyfit-N`` (default :data:`~uavcine.loop.params.TOOL_DEFAULTS`).
    rule : str
        ``paper`` or ``tracker`` (:data:`uavcine.model.feasibility.RULES`; default the tools').
    tracker : str
        Radius model (:func:`uavcine.model.feasibility.radius_model`): ``paper`` (w k r) or a
        tracker's calibrated reach (default the tools', ``kcf``).
    r_max : RMaxPolicy, optional
        A radius model overriding ``tracker`` (e.g. a ``FixedRMax``).
    sigma : float
        Per-axis sigma of the subject's fixes the estimator assumes [m] (its P(failure)).
    uav_sigma : float, optional
        Per-axis sigma of the drone's own fix [m] (default ``sigma``); counted by the tracker
        rule's P(failure) only (:func:`uavcine.loop.estimator_loop.simulate_estimators`).
    max_gap_s : float
        Longest time between fixes of one body inside a stretch [s].
    smoothing_s : float
        Smoothing period of the resampling spline [s].
    target_radius : float
        Subject sphere radius R_t [m].
    min_heading_speed : float
        Below this subject speed [m/s] the TCS heading holds its last value.
    heading_window_s : float
        Baseline of the course estimate that orients the TCS [s] (the closed loop's).
    subject_altitude : SubjectAltitude
        Which altitude the subject had (``--subject-altitude``; default its GNSS, converted to
        the drone's reference).
    drone_receiver, subject_receiver : str, optional
        The receivers' error models (:data:`uavcine.sources.sensors.RECEIVERS`, e.g. ``px4-fit``
        and ``phone``), both or neither: their frame-to-frame change enters P(failure), their
        stationary error the distance's 95 % interval and which verdicts are sure
        (:mod:`uavcine.postflight.replay_uncertainty`). Without them the fixes are taken as exact.
    """

    fps: float = DEFAULT_FPS
    offset_s: float = 0.0
    camera: Camera = ZENMUSE_Z30
    shots: tuple[ShotType, ...] = SHOT_TYPES
    q_estimator: str = TOOL_DEFAULTS["q_estimator"]
    rule: str = TOOL_DEFAULTS["rule"]
    tracker: str = TOOL_DEFAULTS["tracker"]
    r_max: RMaxPolicy | None = None
    sigma: float = default("noise_sigma")
    uav_sigma: float | None = None
    max_gap_s: float = DEFAULT_MAX_GAP_S
    smoothing_s: float = DEFAULT_SMOOTHING_S
    target_radius: float = default("target_radius")
    min_heading_speed: float = default("min_heading_speed")
    heading_window_s: float = default("heading_window_s")
    subject_altitude: SubjectAltitude = GNSS_ALTITUDE
    drone_receiver: str | None = None
    subject_receiver: str | None = None

    def __post_init__(self) -> None:
        positive_float(self.fps, "fps")
        finite_float(self.offset_s, "offset")
        positive_float(self.max_gap_s, "max_gap")
        positive_float(self.target_radius, "target_radius")
        if self.smoothing_s < 0 or not math.isfinite(self.smoothing_s):
            raise ValueError(f"'smoothing' must be a finite number >= 0 [s]: {self.smoothing_s}")
        for name in ("q_estimator", "rule", "tracker"):
            object.__setattr__(self, name, check(name, getattr(self, name)))
        check("noise_sigma", self.sigma, where="sigma")
        if self.uav_sigma is not None:
            check("noise_sigma", self.uav_sigma, where="uav_sigma")
        check("heading_window_s", self.heading_window_s)
        if not self.shots:
            raise ValueError("'shots' must name at least one shot type")
        if (self.drone_receiver is None) != (self.subject_receiver is None):
            raise ValueError("'drone_receiver' and 'subject_receiver' go together: give both")
        self.receivers()  # the names are checked there

    def receivers(self) -> Receivers | None:
        """The two receivers' relative error, None without them."""
        if self.drone_receiver is None or self.subject_receiver is None:
            return None
        return receivers(self.drone_receiver, self.subject_receiver, self.fps)

    @property
    def radius_model(self) -> RMaxPolicy:
        """The radius model: ``r_max`` if given, else ``radius_model(tracker)``."""
        return self.r_max if self.r_max is not None else radius_model(self.tracker)

    def simulation_config(self) -> SimulationConfig:
        """The closed loop's configuration of the replay (a teleporting camera: it is where
        the log says the drone was)."""
        paper = self.q_estimator in PAPER_READINGS
        names = ("fps", "target_radius", "rule", "min_heading_speed", "heading_window_s")
        values = {n: getattr(self, n) for n in names} | {"dynamics": TELEPORT.name}
        values["q_estimator"] = self.q_estimator if paper else "causal"
        return SimulationConfig.from_params(values, camera=self.camera, r_max=self.radius_model)


def shot_list(names: Sequence[str] | None) -> tuple[ShotType, ...]:
    """Shot types by name (widest first), all of them for None/empty."""
    if not names:
        return SHOT_TYPES
    chosen = {ShotType.parse(n) for n in names}
    return tuple(s for s in SHOT_TYPES if s in chosen)

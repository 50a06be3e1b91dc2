"""The protocol's parameters, defined once: type, bounds, default, unit and help of each.

Every front end derives from this table: the closed loop's :class:`~uavcine.loop.simulation.
SimulationConfig` and the evaluation's config take their defaults and checks from it, the CLI its
option defaults, help texts and validation (:func:`check`, with the flag as the field name), the
plan and sweep formats their pydantic field types (:attr:`Param.annotation`), and so their JSON
Schemas. A default changes here and nowhere else.

Bounds are finite on purpose: a frame rate of 1e308 Hz or a sigma of 1e308 m is a typo, and
refusing it at the front door beats an overflow deep inside a Dask worker.

>>> check("fps", 25)
25.0
>>> check("fps", 0, where="--fps")
Traceback (most recent call last):
ValueError: --fps: must be in (0, 1000]: 0.0
>>> PARAMS["noise_sigma"].default
0.25
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cache
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BeforeValidator, TypeAdapter, ValidationError, WithJsonSchema

from uavcine.loop.dynamics import DYNAMICS, M210_Z30
from uavcine.model.camera import DEFAULT_FPS, MAX_FPS
from uavcine.model.feasibility import PAPER_W, RULES
from uavcine.model.motions import MotionType
from uavcine.model.shots import MAX_DISTANCE_M, MAX_TARGET_RADIUS_M, ShotType
from uavcine.model.tracker_models import OPENCV_TRACKERS, TRACKER_MODEL_NAMES
from uavcine.sources.raw_track import DEFAULT_MAX_GAP_S
from uavcine.sources.sensors import RECEIVERS
from uavcine.util.errors import describe_error, suggest

__all__ = [
    "AIM_MODES",
    "FS_READINGS",
    "GROUND_TRUTHS",
    "NAMES",
    "NOISE_MODELS",
    "PARAMETERS",
    "PARAMS",
    "PLACEMENTS",
    "POSITIVE_CLASSES",
    "Q_ESTIMATORS",
    "Q_FILTERS",
    "SCENES",
    "TOOL_DEFAULTS",
    "UAV_NOISE_READINGS",
    "Param",
    "bounded",
    "check",
    "check_all",
    "check_name",
    "default",
    "is_filter",
]

#: The paper's readings of q_t (:mod:`uavcine.estimation.readings`).
Q_ESTIMATORS: tuple[str, ...] = ("causal", "lookahead", "oracle")
#: Estimators that ``q_estimator`` accepts besides the paper's readings: names of
#: :data:`uavcine.estimation.estimators.ESTIMATORS` (a test keeps the two in step; the names are
#: spelled here so that the table imports no scipy), and ``polyfit-N`` for any window N >= 3.
Q_FILTERS: tuple[str, ...] = ("kf-cv", "kf-ca", "kf-cv-ss", "kf-ca-ss")
_POLYFIT = re.compile(r"polyfit-([1-9][0-9]{0,2})")
#: ``--uav-noise``: the UAV receiver's error displaces the camera (it flies to where its
#: receiver says it is), or the camera is where commanded and the error is only in the rule's
#: input x (the paper's literal reading).
UAV_NOISE_READINGS: tuple[str, ...] = ("camera", "rule")
#: ``--positive``: the class precision and recall are about.
POSITIVE_CLASSES: tuple[str, ...] = ("infeasible", "feasible")
#: ``--fs``: the values of ``exact_focal``: the exact sphere silhouette, or Eq (14).
FS_READINGS: dict[str, bool] = {"exact": True, "eq14": False}
GROUND_TRUTHS: tuple[str, ...] = ("geometric", "measured")
PLACEMENTS: tuple[str, ...] = ("ulm", "estimator")
NOISE_MODELS: tuple[str, ...] = ("white", "gnss")
#: ``--aim``: what points the gimbal. ``gnss`` (the paper's loop): at the GNSS prediction of the
#: subject every frame. ``visual`` (what follow-me drones fly): a PI servo on the tracker's box
#: (:mod:`uavcine.loop.servo`), GNSS still placing the UAV and setting the zoom.
AIM_MODES: tuple[str, ...] = ("gnss", "visual")
#: ``--scene``: what the rendered views show: the checkered sphere (fast, the default) or the 3D
#: scenes of the ``render`` extra, ``3d`` and its presets (:data:`uavcine.vision.scene3d.PRESETS`;
#: :func:`uavcine.vision.scenes.make_renderer` builds any; a test keeps the two in step).
SCENES: tuple[str, ...] = ("sphere", "3d", "3d-clouds", "3d-rolling")


def _not_bool(v: object) -> object:
    """Numbers, not booleans: YAML's ``true`` would otherwise pass as 1.0."""
    if isinstance(v, bool):
        raise ValueError(f"must be a number, not a boolean: {v!r}")
    return v


def _range_check(
    lo: float, hi: float, *, lo_open: bool, hi_open: bool, integer: bool
) -> Callable[[float], float]:
    left, right = "(" if lo_open else "[", ")" if hi_open else "]"
    text = (
        f"must be in {left}{lo:g}, {hi:g}{right}"
        if not integer
        else f"must be in {left}{lo}, {hi}{right}"
    )

    def checker(v: float) -> float:
        ok = math.isfinite(v) and (lo < v if lo_open else lo <= v)
        ok = ok and (v < hi if hi_open else v <= hi)
        if not ok:
            raise ValueError(f"{text}: {v!r}")
        return v

    return checker


def bounded(
    lo: float, hi: float, *, lo_open: bool = False, hi_open: bool = False, integer: bool = False
) -> Any:
    """A pydantic number type (float, or int) refusing booleans, non-finite values and values
    outside [lo, hi] (open ends as asked), with a one-line message naming the range."""
    base: type = int if integer else float
    return Annotated[
        base,
        BeforeValidator(_not_bool),
        AfterValidator(_range_check(lo, hi, lo_open=lo_open, hi_open=hi_open, integer=integer)),
    ]


def _ground_truth(v: object) -> object:
    """The geometric ground truth was called ``true`` before 0.2 (and YAML reads a bare true as
    a boolean): both still mean ``geometric``."""
    return "geometric" if v is True or v == "true" else v


def _lower(v: object) -> object:
    return v.lower() if isinstance(v, str) else v


def is_filter(name: str) -> bool:
    """Whether a ``q_estimator`` names an estimator (not one of the paper's readings)."""
    return name in Q_FILTERS or _POLYFIT.fullmatch(name) is not None


def _q_estimator(v: str) -> str:
    if v in Q_ESTIMATORS or v in Q_FILTERS:
        return v
    m = _POLYFIT.fullmatch(v)
    if m is not None:
        if int(m.group(1)) < 3:
            raise ValueError(f"polyfit-N fits a quadratic, so N >= 3: {v!r}")
        return v
    raise ValueError(f"unknown {v!r}{suggest(v, (*Q_ESTIMATORS, *Q_FILTERS, 'polyfit-N'))}")


_Q_ESTIMATOR_SCHEMA = {
    "type": "string",
    "pattern": "^(" + "|".join(Q_ESTIMATORS + Q_FILTERS) + "|polyfit-([3-9]|[1-9][0-9]{1,2}))$",
}


def _shot(v: str) -> str:
    return ShotType.parse(v).value


def _motion(v: str) -> str:
    return MotionType.parse(v).value


@dataclass(frozen=True, slots=True)
class Param:
    """One protocol parameter.

    Attributes
    ----------
    name : str
        Its key in plans, sweeps and the evaluation's JSON ``params``.
    annotation : type
        The pydantic type, with its checks.
    default : object
        The default everywhere.
    numeric : bool
        Whether sweeps may sample it uniformly or log-uniformly.
    help : str
        One line, with the unit.
    cli : str, optional
        The CLI option that sets it, when not ``--`` + the name with dashes (:attr:`flag`).
    """

    name: str
    annotation: Any
    default: Any
    numeric: bool
    help: str
    cli: str | None = None

    @property
    def flag(self) -> str:
        return self.cli or "--" + self.name.replace("_", "-")


PARAMETERS: tuple[Param, ...] = (
    Param("fps", bounded(0, MAX_FPS, lo_open=True), DEFAULT_FPS, True, "frame rate F [Hz]"),
    # The paper gives no noise. With the adaptive R_max the failure threshold is a target
    # displacement of about 1.5 m (LS), 1.44 m (MCU) and 0.53 m (CU) in one frame (docs/model.md),
    # and predicting by uniform linear motion from white noise errs by about sqrt(5) sigma per
    # axis. At RTK-grade sigma (a few cm) nothing ever fails and precision/recall are undefined;
    # at 0.25 m every shot type has both classes (LS and MCU fail in a few per cent of frames,
    # CU in most), so the protocol discriminates; the evaluation's sigma sweep shows the rest.
    Param(
        "noise_sigma",
        bounded(0, 100),
        0.25,
        True,
        "per-axis position noise sigma of the target and the UAV [m]",
        cli="--noise",
    ),
    Param("noise_model", Literal["white", "gnss"], "white", False, "white or gnss"),
    # Named receivers instead of noise_model x noise_sigma (replay's options of the same names):
    # unscaled, at their own rate and latency. None keeps the noise above.
    Param(
        "drone_receiver",
        Literal[tuple(RECEIVERS)] | None,
        None,
        False,
        f"the UAV's GNSS receiver preset ({', '.join(RECEIVERS)}), with --subject-receiver, "
        "instead of --noise and --noise-model",
    ),
    Param(
        "subject_receiver",
        Literal[tuple(RECEIVERS)] | None,
        None,
        False,
        f"the subject's GNSS receiver preset ({', '.join(RECEIVERS)}; a phone: phone), with "
        "--drone-receiver",
    ),
    Param(
        "target_radius",
        bounded(0, MAX_TARGET_RADIUS_M, lo_open=True),
        1.0,
        True,
        "target sphere radius R_t [m]",
    ),
    Param(
        "w",
        bounded(1, 100, lo_open=True),
        PAPER_W,
        True,
        "search-region factor w of the adaptive R_max (the original KCF's padding)",
    ),
    Param(
        "rule",
        Literal[RULES],
        "paper",
        False,
        "feasibility rule: paper (offset from the centre, Eq 6) or tracker (displacement "
        "since the previous frame within the tracker's reach)",
    ),
    Param(
        "tracker",
        Annotated[
            Literal[TRACKER_MODEL_NAMES],
            BeforeValidator(_lower),
        ],
        "paper",
        False,
        "radius model of the rule: paper (w k r) or a tracker's calibrated reach "
        f"({', '.join(TRACKER_MODEL_NAMES[1:])})",
    ),
    # m210-z30 flies a real aircraft (docs/sensing.md, "UAV dynamics"): at a shot's start the
    # commanded position jumps by tens of metres while the heading settles, and a teleporting
    # UAV is there at once. The default stays teleport until the tests that pin the teleport
    # reading say so and README's Table 1 is regenerated (the integrator's switch).
    Param(
        "dynamics",
        Literal[tuple(DYNAMICS)],
        M210_Z30.name,
        False,
        "UAV and gimbal dynamics: m210-z30 (a DJI Matrice 210 and Zenmuse Z30's speed, "
        "acceleration and gimbal rates) or teleport (at every setpoint at once)",
    ),
    Param(
        "aim",
        Literal[AIM_MODES],
        AIM_MODES[0],
        False,
        "what points the gimbal: gnss (the GNSS prediction of the subject, the paper's loop) or "
        "visual (a PI servo on the tracker's box; GNSS still places the UAV and sets the zoom)",
    ),
    # The servo's defaults (docs/model.md, "The servoed gimbal"): DJI publishes no gains for
    # ActiveTrack, so they are a design, not a measurement. The plant is an integrator (a rate-
    # commanded gimbal) behind the capture-to-command latency tau = L + 1/2 frames (the command's
    # zero-order hold): 60 deg of phase margin puts the crossover at Kp = (pi / 6) / tau,
    # 6.3 /s at L = 2 and 30 fps; the PI's zero a decade below it, Ki = Kp^2 / 10. The kernel's
    # delay is L - 1/2 frames, so the margin is 67 deg at L = 2 (docs/model.md says how).
    Param(
        "servo_kp",
        bounded(0, 100, lo_open=True),
        6.0,
        True,
        "the gimbal servo's proportional gain on the box's angular offset [1/s] (aim: visual)",
    ),
    Param(
        "servo_ki",
        bounded(0, 1000),
        3.6,
        True,
        "the gimbal servo's integral gain [1/s^2] (aim: visual)",
    ),
    Param(
        "servo_feedforward",
        bool,
        True,
        False,
        "feed the GNSS estimate's line-of-sight rate forward to the gimbal servo (aim: visual)",
    ),
    # The Zenmuse Z30's "max controllable speed" (DJI's spec sheet): pan 180 deg/s; its tilt's
    # 120 deg/s is the m210-z30 dynamics' own limit, which the servo also obeys.
    Param(
        "servo_rate",
        bounded(0, 100, lo_open=True),
        math.pi,
        True,
        "the gimbal servo's rate limit on either axis [rad/s] (aim: visual)",
    ),
    # Assumed: one frame for the tracker to return its box (on board, at the video rate) and one
    # for the rate command to reach the gimbal. DJI states no figure.
    Param(
        "servo_latency",
        bounded(1, 3, integer=True),
        2,
        False,
        "capture-to-command latency of the gimbal servo [frames] (aim: visual)",
    ),
    Param(
        "q_estimator",
        Annotated[str, AfterValidator(_q_estimator), WithJsonSchema(_Q_ESTIMATOR_SCHEMA)],
        "causal",
        False,
        "q_t: the paper's reading (causal, lookahead, oracle) or an estimator (kf-cv, kf-ca, "
        "polyfit-N)",
    ),
    Param(
        "ground_truth",
        Annotated[Literal["geometric", "measured"], BeforeValidator(_ground_truth)],
        "geometric",
        False,
        "ground truth: geometric (project the true target position) or measured",
    ),
    Param(
        "exact_focal",
        bool,
        True,
        False,
        "f_s from the exact sphere silhouette (true) or Eq (14) (false)",
        "--fs",
    ),
    Param(
        "uav_noise",
        Literal["camera", "rule"],
        "camera",
        False,
        "where the UAV's receiver error enters: camera (displaces it) or rule (only the rule's x)",
    ),
    Param(
        "positive",
        Literal["infeasible", "feasible"],
        "infeasible",
        False,
        "the positive class of precision and recall: infeasible or feasible",
    ),
    Param(
        "heading_window_s",
        bounded(0, 60, lo_open=True),
        1.0,
        True,
        "baseline of the course estimate that orients the TCS [s]",
        "--heading-window",
    ),
    Param(
        "min_heading_speed",
        bounded(0, 100),
        0.5,
        True,
        "speed below which the TCS heading is held [m/s]",
    ),
    Param(
        "duration_s", bounded(0, 3600, lo_open=True), 30.0, True, "clip length [s]", "--duration"
    ),
    Param(
        "clips_per_track",
        bounded(0, 10_000, integer=True),
        12,
        False,
        "clips per track file, 0 = all",
    ),
    Param(
        "clip_start",
        Literal["first", "random"],  # uavcine.loop.protocol.CLIP_STARTS (tested equal)
        "first",
        False,
        "where a track's clips start: first (windows from each segment's start, spread evenly) "
        "or random (seeded random positions)",
    ),
    Param("synthetic", bounded(0, 10_000, integer=True), 6, False, "number of synthetic cyclists"),
    # A Garmin in smart recording logs every ~6 s: a fixed 5 s limit would cut its rides into
    # pieces of seconds; the default keeps the shipped tracks' segments as they were.
    Param(
        "max_gap_s",
        bounded(0, 86_400, lo_open=True),
        DEFAULT_MAX_GAP_S,
        True,
        "longest gap between a track's fixes inside one segment [s]; longer gaps split it",
        "--max-gap",
    ),
    Param("seed", bounded(0, 2**63 - 1, integer=True), 0, False, "seed of the noise draws"),
    Param(
        "distance",
        bounded(0, MAX_DISTANCE_M, lo_open=True),
        30.0,
        True,
        "mean camera-to-target distance [m]: the protocol motion's lengths scaled by it / 30",
    ),
    Param("shot", Annotated[str, AfterValidator(_shot)], "CU", False, "shot type"),
    Param("motion", Annotated[str, AfterValidator(_motion)], "chase", False, "motion type"),
    Param(
        "placement", Literal["ulm", "estimator"], "ulm", False, "UAV placement: ulm or estimator"
    ),
    Param(
        "p_threshold",
        bounded(0, 1, lo_open=True, hi_open=True),
        0.5,
        True,
        "threshold on P(failure)",
    ),
)

PARAMS: dict[str, Param] = {p.name: p for p in PARAMETERS}

#: Where the tools a director or a drone uses (check-plan, the monitor, replay, the governor)
#: depart from the paper's defaults, which ``evaluate`` keeps to reproduce Table 1: the
#: tracker-aware rule with a real tracker's reach (docs/model.md, "The tracker-aware rule";
#: docs/trackers.md for the validation) and the constant-velocity Kalman filter, whose
#: ROC AUC beats the paper's q (README, "Estimators").
TOOL_DEFAULTS: dict[str, Any] = {"rule": "tracker", "tracker": "kcf", "q_estimator": "kf-cv"}

#: The one registry of the names the tools accept, by what they name; each list lives beside
#: what it names (:data:`uavcine.model.feasibility.RULES`, :mod:`uavcine.model.tracker_models`,
#: :data:`uavcine.loop.dynamics.DYNAMICS`, :mod:`uavcine.estimation.names` through
#: :data:`Q_ESTIMATORS` and :data:`Q_FILTERS`) and the CLI, plans and sweeps validate through
#: :func:`check_name` (or :func:`check`, for the parameters), with no lists of their own.
#: ``tracker`` names a radius model; ``opencv_tracker`` a tracker that runs (the tracker ground
#: truth, ``--video-tracker``).
NAMES: dict[str, tuple[str, ...]] = {
    "rule": RULES,
    "tracker": TRACKER_MODEL_NAMES,
    "opencv_tracker": OPENCV_TRACKERS,
    "q_estimator": (*Q_ESTIMATORS, *Q_FILTERS, "polyfit-N"),
    "dynamics": tuple(DYNAMICS),
    "receiver": tuple(RECEIVERS),
    "ground_truth": GROUND_TRUTHS,
    "scene": SCENES,
}


def default(name: str) -> Any:
    """The default of parameter ``name``."""
    return PARAMS[name].default


@cache
def _adapter(name: str) -> TypeAdapter[Any]:
    return TypeAdapter(PARAMS[name].annotation)


def check_all(items: Mapping[str, tuple[object, str | None]]) -> dict[str, Any]:
    """:func:`check` of every ``name: (value, where)``: the checked values, or one
    ``ValueError`` that names every bad one (``"; "`` between them), so that a user fixes all
    the options of a command in one run.

    >>> check_all({"fps": (-1, "--fps"), "seed": (1.5, "--seed"), "synthetic": (2, None)})
    Traceback (most recent call last):
    ValueError: --fps: must be in (0, 1000]: -1.0; --seed: must be an integer: 1.5
    """
    out: dict[str, Any] = {}
    errors: list[str] = []
    for name, (value, where) in items.items():
        try:
            out[name] = check(name, value, where=where)
        except ValueError as exc:
            errors.append(str(exc))
    if errors:
        raise ValueError("; ".join(errors))
    return out


def check_name(kind: str, value: object, *, where: str) -> str:
    """``value`` as a name of the registry's ``kind`` (:data:`NAMES`; trackers case-insensitive):
    a ``ValueError`` of one line ``"<where>: unknown 'x' (...)"`` otherwise.

    >>> check_name("opencv_tracker", "KCF", where="--video-tracker")
    'kcf'
    >>> check_name("opencv_tracker", "kfc", where="--video-tracker")
    Traceback (most recent call last):
    ValueError: --video-tracker: unknown 'kfc' (did you mean 'kcf'?)
    """
    if kind in PARAMS:
        return str(check(kind, value, where=where))
    names = NAMES[kind]
    key = value.lower() if isinstance(value, str) else value
    if key in names:
        return str(key)
    hint = suggest(str(value), names)
    raise ValueError(f"{where}: unknown {value!r}{hint}")


def check(name: str, value: object, *, where: str | None = None) -> Any:
    """Validate ``value`` for parameter ``name``; a ``ValueError`` of one line
    ``"<where>: <message>"`` (``where`` defaults to the name) otherwise."""
    try:
        return _adapter(name).validate_python(value)
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        raise ValueError(describe_error(err, at=(where or repr(name),))) from None

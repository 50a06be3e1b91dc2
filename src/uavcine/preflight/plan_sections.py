"""The sections of a plan file other than its shots: camera, target, noise and estimator.

Each section is a frozen pydantic model that refuses unknown fields, non-finite numbers and
booleans where a number belongs. The fields that are protocol parameters (the frame rate, the
seed, the q_t reading, the noise model and sigma, w, the target radius, ``exact_focal``,
``min_heading_speed``, ``heading_window_s``) take their type, bounds, default and help from
:data:`uavcine.loop.params.PARAMS`, the one schema the CLI and the sweeps use too. The format is
described in :mod:`uavcine.preflight.plans`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
    WithJsonSchema,
    field_validator,
    model_validator,
)

from uavcine.estimation.estimators import ESTIMATORS, EstimatorSpec
from uavcine.estimation.names import parse_estimator
from uavcine.estimation.online import PAPER_READINGS
from uavcine.loop.params import PARAMS, TOOL_DEFAULTS
from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.feasibility import AdaptiveRMax, FixedRMax, RMaxPolicy, radius_model
from uavcine.sources.sensors import GaussMarkovGNSS, WhiteNoise
from uavcine.sources.tracks import data_path, shipped_tracks
from uavcine.util.errors import suggest
from uavcine.util.validation import not_bool

__all__ = [
    "MAX_PLAN_TIME_S",
    "NOT_BOOL",
    "PACKAGE_PREFIX",
    "TIME_EPS",
    "WARMUP_FRAMES",
    "CameraSpec",
    "EstimatorSettings",
    "Integer",
    "NoiseSpec",
    "Number",
    "PlanError",
    "RMaxSpec",
    "StrictModel",
    "SyntheticSpec",
    "TargetSpec",
    "param_field",
    "resolve_track",
]

#: ``track: package:NAME`` names a track shipped with the package.
PACKAGE_PREFIX = "package:"

#: Frames of target history the estimator needs before its first decision (simulation.py: the
#: causal q_t uses the fixes at t, t-1 and t-2 to judge frame t+1).
WARMUP_FRAMES = 3

#: Shots starting within this fraction of a frame of the previous one's end do not overlap.
TIME_EPS = 1e-9

#: Latest plan time [s] a shot may start or end at, and the longest ``target.start_s`` and
#: synthetic ride (24 h): frame numbers stay exact integers, and a typo such as 1e308 is refused
#: here rather than overflowing in the checker.
MAX_PLAN_TIME_S = 86_400.0


class PlanError(ValueError):
    """A plan that cannot be used. The message is one line: ``file: field: what is wrong``."""


#: Refuses a boolean where a number belongs (YAML's ``true`` would otherwise be taken as 1.0).
NOT_BOOL = BeforeValidator(not_bool)
#: A float that is not a boolean.
Number = Annotated[float, NOT_BOOL]
#: An integer that is not a boolean.
Integer = Annotated[int, NOT_BOOL]

# The protocol parameters' pydantic types (loop.params); mypy sees their plain types.
if TYPE_CHECKING:
    from uavcine.loop.config import QEstimator

    FrameRate = float
    Seed = int
    Sigma = float
    NoiseModel = str
    SearchFactor = float
    Radius = float
    MaxGap = float
    Speed = float
    HeadingWindow = float
    ExactFocal = bool
    Rule = str
    Tracker = str
else:
    Rule = PARAMS["rule"].annotation
    Tracker = PARAMS["tracker"].annotation
    QEstimator = PARAMS["q_estimator"].annotation
    FrameRate = PARAMS["fps"].annotation
    Seed = PARAMS["seed"].annotation
    Sigma = PARAMS["noise_sigma"].annotation
    NoiseModel = PARAMS["noise_model"].annotation
    SearchFactor = PARAMS["w"].annotation
    Radius = PARAMS["target_radius"].annotation
    MaxGap = PARAMS["max_gap_s"].annotation
    Speed = PARAMS["min_heading_speed"].annotation
    HeadingWindow = PARAMS["heading_window_s"].annotation
    ExactFocal = PARAMS["exact_focal"].annotation


def param_field(name: str, description: str | None = None) -> Any:
    """A pydantic ``Field`` with the default and help of protocol parameter ``name``."""
    p = PARAMS[name]
    return Field(default=p.default, description=description or p.help)


class StrictModel(BaseModel):
    """Unknown fields are errors (a typo must not be silently ignored); no inf or nan."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


# --- camera -------------------------------------------------------------------------------------


class CameraSpec(StrictModel):
    """The zoom camera; every field defaults to the Zenmuse Z30's (:data:`ZENMUSE_Z30`)."""

    width_px: Integer = Field(default=ZENMUSE_Z30.width_px, description="video width W [px]")
    height_px: Integer = Field(default=ZENMUSE_Z30.height_px, description="video height H [px]")
    pixel_width: Number = Field(default=ZENMUSE_Z30.pixel_width, description="pixel width s_x [m]")
    pixel_height: Number = Field(
        default=ZENMUSE_Z30.pixel_height, description="pixel height s_y [m]"
    )
    focal_min: Number = Field(
        default=ZENMUSE_Z30.focal_min, description="shortest focal length [m]"
    )
    focal_max: Number = Field(default=ZENMUSE_Z30.focal_max, description="longest focal length [m]")
    name: str | None = Field(default=None, description="what the figures describe")

    @model_validator(mode="after")
    def _check(self) -> CameraSpec:
        # SI units: a lens of 129 "m" is a focal length written in millimetres.
        for field, limit, unit in (
            ("focal_min", 1.0, "m"),
            ("focal_max", 1.0, "m"),
            ("pixel_width", 1e-3, "m"),
            ("pixel_height", 1e-3, "m"),
        ):
            value = getattr(self, field)
            if value > limit:
                raise ValueError(
                    f"{field}: must be in metres (SI): {value!r} {unit} is implausible "
                    f"(did you mean {value * 1e-3:g}?)"
                )
        self.build()
        return self

    def build(self) -> Camera:
        """The :class:`uavcine.model.camera.Camera` (ValueError names a bad field)."""
        overridden = self.model_fields_set - {"name"}
        default_name = ZENMUSE_Z30.name if not overridden else f"{ZENMUSE_Z30.name}, modified"
        return Camera(
            width_px=self.width_px,
            height_px=self.height_px,
            pixel_width=self.pixel_width,
            pixel_height=self.pixel_height,
            focal_min=self.focal_min,
            focal_max=self.focal_max,
            name=self.name if self.name is not None else default_name,
        )


# --- target -------------------------------------------------------------------------------------


class SyntheticSpec(StrictModel):
    """A seeded synthetic cyclist (:func:`uavcine.sources.synthetic.synthetic_cyclist`)."""

    seed: Integer = Field(ge=0, description="seed of the road and the rider")
    # An optional number has its bounds inside the type, before the boolean check: else
    # pydantic's JSON Schema would say "gt" instead of "exclusiveMinimum".
    duration: Annotated[float, Field(gt=0, le=MAX_PLAN_TIME_S), NOT_BOOL] | None = Field(
        default=None, description="length of the ride [s]; default: as long as the plan needs"
    )


class TargetSpec(StrictModel):
    """The filmed target: a sphere of ``radius`` moving along a track or a synthetic ride."""

    radius: Radius = param_field("target_radius")
    track: str | None = Field(
        default=None,
        description=(
            "track file (.fit, .gpx, .csv), relative to the plan file's folder, or "
            "'package:NAME' for a track shipped with uavcine"
        ),
    )
    segment: Integer = Field(default=0, ge=0, description="which good segment of the track, from 0")
    max_gap_s: MaxGap = param_field("max_gap_s")
    start_s: Number = Field(
        default=0.0,
        ge=0,
        le=MAX_PLAN_TIME_S,
        description="plan time 0 this far into the trajectory [s]",
    )
    synthetic: SyntheticSpec | None = Field(default=None, description="a synthetic cyclist instead")
    _path: Path | None = PrivateAttr(None)

    @field_validator("track")
    @classmethod
    def _track_exists(cls, value: str | None, info: ValidationInfo) -> str | None:
        if value is None:
            return None
        resolve_track(value, _base_dir(info))  # raises with the reason
        return value

    @model_validator(mode="after")
    def _one_source(self, info: ValidationInfo) -> TargetSpec:
        if (self.track is None) == (self.synthetic is None):
            raise ValueError("give exactly one of 'track' and 'synthetic'")
        if self.synthetic is not None and "segment" in self.model_fields_set:
            raise ValueError("segment: only a track has segments")
        if self.track is not None:
            self._path = resolve_track(self.track, _base_dir(info))
        return self

    @property
    def path(self) -> Path | None:
        """The resolved track file (None for a synthetic target)."""
        return self._path


def _base_dir(info: ValidationInfo) -> Path:
    context = info.context if isinstance(info.context, Mapping) else {}
    return Path(context.get("base_dir", "."))


def resolve_track(value: str, base_dir: Path) -> Path:
    """The file a ``track`` value names: ``package:NAME`` or a path relative to ``base_dir``.

    Raises
    ------
    ValueError
        Why it does not exist (with the closest shipped name, or the folder looked in).
    """
    if value.startswith(PACKAGE_PREFIX):
        name = value[len(PACKAGE_PREFIX) :]
        shipped = [p.name for p in shipped_tracks()]
        if name not in shipped:
            raise ValueError(f"no shipped track {name!r}{suggest(name, shipped)}")
        return data_path(name)
    path = Path(value).expanduser()
    resolved = path if path.is_absolute() else base_dir / path
    if not resolved.is_file():
        where = "" if path.is_absolute() else f" (looked in {base_dir.resolve()})"
        raise ValueError(f"no such file {value!r}{where}")
    return resolved


# --- noise and estimator ------------------------------------------------------------------------

_ESTIMATOR_PATTERN = "^(causal|lookahead|oracle|kf-cv|kf-ca|kf-cv-ss|kf-ca-ss|polyfit-[0-9]+)$"
_SIGMA_SCHEMA = {
    "anyOf": [
        {"type": "number", "minimum": 0},
        {"type": "array", "items": {"type": "number", "minimum": 0}, "minItems": 3, "maxItems": 3},
    ]
}
AxisSigma = Annotated[Any, WithJsonSchema(_SIGMA_SCHEMA)]
_SIGMA = TypeAdapter(Sigma)


def _axis_sigma(value: Any) -> float | tuple[float, float, float]:
    """A sigma [m] (bounds: ``PARAMS["noise_sigma"]``): one number, or three (east, north, up)."""
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) != 3:
            raise ValueError(
                f"must be a number >= 0 or three of them (east, north, up) [m]: {value!r}"
            )
        parts = [_axis_sigma(v) for v in value]
        return (float(parts[0]), float(parts[1]), float(parts[2]))  # type: ignore[arg-type]
    try:
        return float(_SIGMA.validate_python(value))
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        message = str(err["msg"]).removeprefix("Value error, ")
        if err["type"] != "value_error":
            message = f"must be a number >= 0 or three of them [m]: {value!r}"
        raise ValueError(message) from None


class NoiseSpec(StrictModel):
    """Position measurement noise of the target and the UAV."""

    model: NoiseModel = param_field("noise_model")
    sigma: AxisSigma = param_field("noise_sigma", "per-axis sigma of the target's fixes [m]")
    uav_sigma: AxisSigma = Field(default=None, description="the UAV's; default the same as 'sigma'")

    @field_validator("sigma")
    @classmethod
    def _sigma(cls, value: Any) -> float | tuple[float, float, float]:
        return _axis_sigma(value)

    @field_validator("uav_sigma")
    @classmethod
    def _uav_sigma(cls, value: Any) -> float | tuple[float, float, float] | None:
        return None if value is None else _axis_sigma(value)

    def scales(self, which: Literal["target", "uav"]) -> tuple[float, float, float]:
        """Per-axis factors [m] that turn the unit noise of :meth:`unit_model` into this noise."""
        sigma = self.sigma if which == "target" or self.uav_sigma is None else self.uav_sigma
        if self.model == "white":
            s = (sigma, sigma, sigma) if isinstance(sigma, float) else sigma
            return (float(s[0]), float(s[1]), float(s[2]))
        gm = GaussMarkovGNSS()
        sm = _three(gm.sigma_markov)
        sw = _three(gm.sigma_white)
        stationary = tuple(math.hypot(a, b) for a, b in zip(sm, sw, strict=True))
        if isinstance(sigma, float):
            # As in evaluation.py: the horizontal per-axis sigma is 'sigma', the vertical keeps
            # the receiver's vertical-to-horizontal ratio.
            k = sigma / stationary[0]
            return (k, k, k)
        return (
            sigma[0] / stationary[0],
            sigma[1] / stationary[1],
            sigma[2] / stationary[2],
        )

    def axis_sigma(self, which: Literal["target", "uav"]) -> tuple[float, float, float]:
        """The stationary per-axis standard deviation of the fixes [m] (what an estimator
        assumes as its measurement noise)."""
        k = self.scales(which)
        if self.model == "white":
            return k
        gm = GaussMarkovGNSS()
        sm, sw = _three(gm.sigma_markov), _three(gm.sigma_white)
        return (
            k[0] * math.hypot(sm[0], sw[0]),
            k[1] * math.hypot(sm[1], sw[1]),
            k[2] * math.hypot(sm[2], sw[2]),
        )

    def unit_model(self) -> WhiteNoise | GaussMarkovGNSS:
        """The noise model before scaling: unit white noise, or the default receiver."""
        return WhiteNoise(1.0) if self.model == "white" else GaussMarkovGNSS()


def _three(value: float | Sequence[float]) -> tuple[float, float, float]:
    if isinstance(value, int | float):
        return (float(value), float(value), float(value))
    return (float(value[0]), float(value[1]), float(value[2]))


class RMaxSpec(StrictModel):
    """The tracker's search radius policy (feasibility.py)."""

    policy: Literal["adaptive", "fixed"] = Field(
        default="adaptive",
        description="adaptive: min(H/2, w k r) as in the paper; fixed: radius_px",
    )
    # None (not the default itself): summary.json records what the plan says.
    w: SearchFactor | None = Field(
        default=None,
        description=f"{PARAMS['w'].help}; default {PARAMS['w'].default:g} (policy 'adaptive')",
    )
    radius_px: Annotated[float, Field(gt=0), NOT_BOOL] | None = Field(
        default=None, description="the radius of 'fixed' [px]"
    )

    @model_validator(mode="after")
    def _check(self) -> RMaxSpec:
        if self.policy == "fixed" and self.radius_px is None:
            raise ValueError("radius_px: required by policy 'fixed'")
        if self.policy == "fixed" and self.w is not None:
            raise ValueError("w: belongs to policy 'adaptive', not 'fixed'")
        if self.policy == "adaptive" and self.radius_px is not None:
            raise ValueError("radius_px: belongs to policy 'fixed', not 'adaptive'")
        return self

    def build(self) -> AdaptiveRMax | FixedRMax:
        """The policy object."""
        if self.policy == "fixed":
            assert self.radius_px is not None  # checked above
            return FixedRMax(self.radius_px)
        return AdaptiveRMax(PARAMS["w"].default if self.w is None else self.w)


class EstimatorSettings(StrictModel):
    """How the on-board system estimates the next position (q_t and P(failure)), which rule and
    radius model judge feasibility, at which frame rate, with which seed.

    The defaults are the director's and drone's tools' (:data:`uavcine.loop.params.TOOL_DEFAULTS`):
    a constant-velocity Kalman filter and the tracker-aware rule with KCF's reach.
    """

    q_estimator: str = Field(
        default=TOOL_DEFAULTS["q_estimator"],
        description=(
            "estimator of the next position: the paper's readings causal, lookahead, oracle, or "
            "kf-cv, kf-ca, kf-cv-ss, kf-ca-ss, polyfit-N (N >= 3 fixes)"
        ),
        json_schema_extra={"pattern": _ESTIMATOR_PATTERN},
    )
    rule: Rule = Field(default=TOOL_DEFAULTS["rule"], description=PARAMS["rule"].help)
    tracker: Tracker = Field(default=TOOL_DEFAULTS["tracker"], description=PARAMS["tracker"].help)
    fps: FrameRate = param_field("fps")
    r_max: RMaxSpec = Field(
        default=RMaxSpec(), description="radius policy of tracker 'paper' (adaptive w k r or fixed)"
    )
    seed: Seed = param_field("seed")
    exact_focal: ExactFocal = param_field("exact_focal")
    min_heading_speed: Speed = param_field("min_heading_speed")
    heading_window_s: HeadingWindow = param_field("heading_window_s")

    @field_validator("q_estimator")
    @classmethod
    def _estimator(cls, value: str) -> str:
        parse_estimator(value)  # ValueError names the accepted ones
        return value

    @model_validator(mode="after")
    def _radius(self) -> EstimatorSettings:
        if self.tracker != "paper" and "r_max" in self.model_fields_set:
            raise ValueError(
                f"r_max: belongs to tracker 'paper' (w k r or a fixed radius); tracker "
                f"{self.tracker!r} has its calibrated reach"
            )
        return self

    def spec(self) -> EstimatorSpec:
        """The estimator (the paper's readings: ``ESTIMATORS["paper"]``, which follows
        ``SimulationConfig.q_estimator``)."""
        spec = parse_estimator(self.q_estimator)
        return ESTIMATORS["paper"] if spec is None else spec

    @property
    def reading(self) -> str:
        """The paper's reading of q_t for ``SimulationConfig`` (causal for the estimators)."""
        return self.q_estimator if self.q_estimator in PAPER_READINGS else "causal"

    def summary_json(self) -> dict[str, Any]:
        """The section, JSON-ready, for a check's summary; ``heading_window_s`` only where the
        plan sets it (it came after the summaries of the plans that do not)."""
        out = self.model_dump(mode="json")
        if "heading_window_s" not in self.model_fields_set:
            del out["heading_window_s"]
        return out

    def radius_model(self) -> RMaxPolicy:
        """The radius model: the r_max policy for tracker 'paper', else the tracker's reach."""
        if self.tracker == "paper":
            return self.r_max.build()
        return radius_model(self.tracker)

"""A director's cinematography plan: a file format, its validation and its target trajectory.

A plan is a sequence of shots, each a motion type and a shot type held over a time interval while
the UAV films one target (a recorded track or a synthetic cyclist). It is written in YAML or JSON:

.. code-block:: yaml

    description: Opening sequence of the road race.
    camera: {focal_max: 0.129}           # optional: the Zenmuse Z30 figures (camera.py) by default
    target:
      radius: 1.0                        # sphere radius R_t [m]
      track: package:Edge810-Vector-2013-08-16-15-35-10.fit   # or a path, or synthetic: {seed: 3}
      segment: 1                         # which good segment of the track (tracks.py), from 0
      start_s: 600                       # plan time 0 is this far into the segment [s]
    noise: {model: white, sigma: 0.1}    # position noise of the target and the UAV [m]
    estimator: {q_estimator: causal, fps: 30, r_max: {policy: adaptive, w: 1.5}, seed: 0}
    shots:
      - name: approach
        motion: {type: chase, distance: 30, altitude: 10}
        shot: LS                         # or coverage: 0.3
        start: 0                         # [s] of plan time
        duration: 15                     # [s]

Conventions, all in SI units (metres, seconds, radians; focal lengths and pixel sizes in metres):

* **Time.** Plan time 0 is ``target.start_s`` into the target trajectory. A shot covers the frames
  k with ``start <= k / fps < start + duration``; shots are sorted by start, must not overlap
  (gaps are allowed: the UAV repositions there, nothing is checked) and must end inside the
  trajectory. Each shot's motion model runs on its own clock, 0 at the shot's start, so e.g. a
  fly-over's ``pass_time`` counts from the start of its shot. ``start_s`` is rounded to a frame.
* **Tracks.** ``track: some/file.fit`` is resolved against the plan file's folder (absolute paths
  are taken as they are); ``track: package:NAME`` is one of the tracks shipped with the package
  (:func:`uavcine.sources.tracks.data_path`; ``uavcine.sources.tracks.shipped_tracks()`` lists
  them). Any
  ``.fit``, ``.gpx`` or ``.csv`` track works (:func:`uavcine.sources.tracks.load_trajectories`).
* **Synthetic targets.** ``synthetic: {seed: 3}`` rides
  :func:`uavcine.sources.synthetic.synthetic_cyclist`
  for as long as the plan needs (or ``duration`` seconds, which must then cover it).
* **Warm-up.** The estimator needs the target's three previous fixes, so a frame is judged only
  from trajectory frame 3 on: a plan that starts at the very start of a trajectory (``start_s``
  < 3 / fps) skips its first frames (the checker reports how many).
* **Noise.** ``sigma`` is a per-axis standard deviation [m], one value or three (east, north,
  up), for the target's and (unless ``uav_sigma`` is given) the UAV's position fixes. ``white``
  draws independent Gaussian errors per frame; ``gnss`` a Gauss-Markov receiver
  (:class:`uavcine.sources.sensors.GaussMarkovGNSS`, 10 Hz fixes) scaled as in the evaluation: a
  scalar
  sigma is its horizontal per-axis standard deviation (the vertical keeps its ratio), three values
  set each axis's stationary standard deviation. The draws are seeded by ``estimator.seed``
  (:func:`uavcine.loop.protocol.clip_rng` with the trajectory's name), so a plan's check
  is reproducible bit for bit.

Entry points: :func:`load_plan` (a file), :func:`parse_plan` (a mapping), :func:`load_target`
(the trajectory the plan films), :func:`plan_schema` (the JSON Schema). Every problem is a
:class:`PlanError` with a one-line message naming the file and the field, e.g.
``plan.yaml: shots[2].motion: unknown 'orbitt' (did you mean 'orbit'?)``.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, cast

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    WithJsonSchema,
    field_validator,
    model_validator,
)

from uavcine.loop.simulation import SimulationConfig
from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.feasibility import AdaptiveRMax, FixedRMax
from uavcine.model.motions import Motion, MotionType, make_motion
from uavcine.model.shots import SHOT_TYPES, ShotType
from uavcine.model.trajectory import Trajectory
from uavcine.sources.sensors import GaussMarkovGNSS, WhiteNoise

__all__ = [
    "PACKAGE_PREFIX",
    "WARMUP_FRAMES",
    "CameraSpec",
    "EstimatorSettings",
    "MotionSpec",
    "NoiseSpec",
    "Plan",
    "PlanError",
    "PlanTarget",
    "RMaxSpec",
    "ShotSpec",
    "SyntheticSpec",
    "TargetSpec",
    "load_plan",
    "load_target",
    "parse_plan",
    "plan_schema",
]

#: ``track: package:NAME`` names a track shipped with the package.
PACKAGE_PREFIX = "package:"

#: Frames of target history the estimator needs before its first decision (simulation.py: the
#: causal q_t uses the fixes at t, t-1 and t-2 to judge frame t+1).
WARMUP_FRAMES = 3

#: Shots starting within this fraction of a frame of the previous one's end do not overlap.
_TIME_EPS = 1e-9

_MOTION_NAMES = tuple(m.value for m in MotionType)
_SHOT_NAMES = tuple(s.value for s in SHOT_TYPES)

#: What each motion parameter means (for the schema and the error messages); see motions.py.
_MOTION_PARAM_DOCS: dict[str, str] = {
    "distance": "camera-to-target distance [m]",
    "altitude": "camera height above the target [m]",
    "side": "+1: on the target's left (+j), -1: on its right",
    "behind": "true: behind the target, false: ahead of it",
    "angular_speed": "orbit rate omega [rad/s], positive counter-clockwise seen from above",
    "start_angle": "orbit angle at the shot's start [rad] from the travel direction (pi: behind)",
    "start_offset": "x01, along-track offset at the shot's start [m] (negative: behind)",
    "pass_time": "K, time after the shot's start at which the camera passes the target [s]",
    "lateral_offset": "x02, constant sideways offset [m] (positive: the target's left)",
}


class PlanError(ValueError):
    """A plan that cannot be used. The message is one line: ``file: field: what is wrong``."""


class _Strict(BaseModel):
    """Unknown fields are errors (a typo must not be silently ignored); no inf or nan."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


def _suggest(word: str, choices: Sequence[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest choice, or `` (expected one of: ...)``."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    if close:
        return f" (did you mean {close[0]!r}?)"
    return f" (expected one of: {', '.join(choices)})"


# --- camera -------------------------------------------------------------------------------------


class CameraSpec(_Strict):
    """The zoom camera; every field defaults to the Zenmuse Z30's (:data:`ZENMUSE_Z30`)."""

    width_px: int = Field(default=ZENMUSE_Z30.width_px, description="video width W [px]")
    height_px: int = Field(default=ZENMUSE_Z30.height_px, description="video height H [px]")
    pixel_width: float = Field(default=ZENMUSE_Z30.pixel_width, description="pixel width s_x [m]")
    pixel_height: float = Field(
        default=ZENMUSE_Z30.pixel_height, description="pixel height s_y [m]"
    )
    focal_min: float = Field(default=ZENMUSE_Z30.focal_min, description="shortest focal length [m]")
    focal_max: float = Field(default=ZENMUSE_Z30.focal_max, description="longest focal length [m]")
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


class SyntheticSpec(_Strict):
    """A seeded synthetic cyclist (:func:`uavcine.sources.synthetic.synthetic_cyclist`)."""

    seed: int = Field(ge=0, description="seed of the road and the rider")
    duration: float | None = Field(
        default=None, gt=0, description="length of the ride [s]; default: as long as the plan needs"
    )


class TargetSpec(_Strict):
    """The filmed target: a sphere of ``radius`` moving along a track or a synthetic ride."""

    radius: float = Field(default=1.0, gt=0, description="target sphere radius R_t [m]")
    track: str | None = Field(
        default=None,
        description=(
            "track file (.fit, .gpx, .csv), relative to the plan file's folder, or "
            "'package:NAME' for a track shipped with uavcine"
        ),
    )
    segment: int = Field(default=0, ge=0, description="which good segment of the track, from 0")
    start_s: float = Field(
        default=0.0, ge=0, description="plan time 0 this far into the trajectory [s]"
    )
    synthetic: SyntheticSpec | None = Field(default=None, description="a synthetic cyclist instead")
    _path: Path | None = PrivateAttr(None)

    @field_validator("track")
    @classmethod
    def _track_exists(cls, value: str | None, info: ValidationInfo) -> str | None:
        if value is None:
            return None
        _resolve_track(value, _base_dir(info))  # raises with the reason
        return value

    @model_validator(mode="after")
    def _one_source(self, info: ValidationInfo) -> TargetSpec:
        if (self.track is None) == (self.synthetic is None):
            raise ValueError("give exactly one of 'track' and 'synthetic'")
        if self.synthetic is not None and "segment" in self.model_fields_set:
            raise ValueError("segment: only a track has segments")
        if self.track is not None:
            self._path = _resolve_track(self.track, _base_dir(info))
        return self

    @property
    def path(self) -> Path | None:
        """The resolved track file (None for a synthetic target)."""
        return self._path


def _base_dir(info: ValidationInfo) -> Path:
    context = info.context if isinstance(info.context, Mapping) else {}
    return Path(context.get("base_dir", "."))


def _resolve_track(value: str, base_dir: Path) -> Path:
    """The file a ``track`` value names (ValueError: why it does not exist)."""
    from uavcine.sources.tracks import shipped_tracks

    if value.startswith(PACKAGE_PREFIX):
        name = value[len(PACKAGE_PREFIX) :]
        shipped = [p.name for p in shipped_tracks()]
        if name not in shipped:
            raise ValueError(f"no shipped track {name!r}{_suggest(name, shipped)}")
        from uavcine.sources.tracks import data_path

        return data_path(name)
    path = Path(value).expanduser()
    resolved = path if path.is_absolute() else base_dir / path
    if not resolved.is_file():
        where = "" if path.is_absolute() else f" (looked in {base_dir.resolve()})"
        raise ValueError(f"no such file {value!r}{where}")
    return resolved


# --- noise and estimator ------------------------------------------------------------------------

_SIGMA_SCHEMA = {
    "anyOf": [
        {"type": "number", "minimum": 0},
        {"type": "array", "items": {"type": "number", "minimum": 0}, "minItems": 3, "maxItems": 3},
    ]
}
AxisSigma = Annotated[Any, WithJsonSchema(_SIGMA_SCHEMA)]


def _axis_sigma(value: Any) -> float | tuple[float, float, float]:
    """A sigma [m]: one number >= 0, or three (east, north, up)."""
    if isinstance(value, bool):
        raise ValueError(f"must be a number >= 0 or three of them [m]: {value!r}")
    if isinstance(value, int | float):
        out = float(value)
        if not math.isfinite(out) or out < 0:
            raise ValueError(f"must be a finite number >= 0 [m]: {value!r}")
        return out
    if isinstance(value, Sequence) and not isinstance(value, str) and len(value) == 3:
        parts = tuple(_axis_sigma(v) for v in value)
        return (float(parts[0]), float(parts[1]), float(parts[2]))  # type: ignore[arg-type]
    raise ValueError(f"must be a number >= 0 or three of them (east, north, up) [m]: {value!r}")


class NoiseSpec(_Strict):
    """Position measurement noise of the target and the UAV."""

    model: Literal["white", "gnss"] = Field(
        default="white", description="white or gnss (Gauss-Markov)"
    )
    sigma: AxisSigma = Field(default=0.25, description="per-axis sigma of the target's fixes [m]")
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

    def unit_model(self) -> WhiteNoise | GaussMarkovGNSS:
        """The noise model before scaling: unit white noise, or the default receiver."""
        return WhiteNoise(1.0) if self.model == "white" else GaussMarkovGNSS()


def _three(value: float | Sequence[float]) -> tuple[float, float, float]:
    if isinstance(value, int | float):
        return (float(value), float(value), float(value))
    return (float(value[0]), float(value[1]), float(value[2]))


class RMaxSpec(_Strict):
    """The tracker's search radius policy (feasibility.py)."""

    policy: Literal["adaptive", "fixed"] = Field(
        default="adaptive",
        description="adaptive: min(H/2, w k r) as in the paper; fixed: radius_px",
    )
    w: float | None = Field(
        default=None, gt=1, description="search-region factor of 'adaptive' (1.5)"
    )
    radius_px: float | None = Field(default=None, gt=0, description="the radius of 'fixed' [px]")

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
        return AdaptiveRMax() if self.w is None else AdaptiveRMax(self.w)


class EstimatorSettings(_Strict):
    """How the on-board system estimates q_t and R_max, at which frame rate, with which seed."""

    q_estimator: Literal["causal", "lookahead", "oracle"] = Field(
        default="causal", description="reading of q_t (simulation.py): causal, lookahead or oracle"
    )
    fps: float = Field(default=30.0, gt=0, description="frame rate F [Hz]")
    r_max: RMaxSpec = Field(default=RMaxSpec(), description="search radius policy")
    seed: int = Field(default=0, ge=0, description="seed of the position-noise draws")
    exact_focal: bool = Field(
        default=True, description="f_s from the exact silhouette (else Eq 14)"
    )
    min_heading_speed: float = Field(
        default=0.5, ge=0, description="estimated speed [m/s] below which the TCS heading is held"
    )


# --- shots --------------------------------------------------------------------------------------


def _motion_fields(mt: MotionType) -> tuple[dataclasses.Field[Any], ...]:
    """The parameters of a motion type's model (its dataclass fields)."""
    return dataclasses.fields(cast(Any, make_motion(mt)))


def _motion_schema(schema: dict[str, Any]) -> None:
    """JSON Schema of a motion: one alternative per motion type, with its parameters."""
    alternatives = []
    for mt in MotionType:
        props: dict[str, Any] = {"type": {"const": mt.value}}
        for f in _motion_fields(mt):
            kind = {"bool": "boolean", "int": "integer"}.get(str(f.type), "number")
            props[f.name] = {
                "type": kind,
                "default": f.default if f.default is not dataclasses.MISSING else None,
                "description": _MOTION_PARAM_DOCS.get(f.name, ""),
            }
        alternatives.append(
            {
                "type": "object",
                "title": mt.value,
                "properties": props,
                "required": ["type"],
                "additionalProperties": False,
            }
        )
    schema.clear()
    schema["oneOf"] = [
        *alternatives,
        {"type": "string", "enum": list(_MOTION_NAMES), "description": "defaults only"},
    ]
    schema["description"] = (
        "motion type and its parameters (motions.py); the motion's clock is 0 at the shot's start"
    )


class MotionSpec(BaseModel):
    """``{type: orbit, distance: 30, ...}`` (or just ``orbit``): validated by building it."""

    model_config = ConfigDict(extra="allow", frozen=True, json_schema_extra=_motion_schema)

    type: str
    _motion: Motion | None = PrivateAttr(None)

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, value: Any) -> Any:
        if isinstance(value, str):
            return {"type": value}
        if isinstance(value, Mapping) and "type" not in value:
            raise ValueError(
                f"needs a 'type' (one of: {', '.join(_MOTION_NAMES)}): got {dict(value)!r}"
            )
        return value

    @model_validator(mode="after")
    def _build(self) -> MotionSpec:
        try:
            mt = MotionType.parse(self.type)
        except ValueError:
            raise ValueError(
                f"unknown {self.type!r}{_suggest(self.type.lower(), _MOTION_NAMES)}"
            ) from None
        params = dict(self.model_extra or {})
        known = [f.name for f in _motion_fields(mt)]
        for name in params:
            if name not in known:
                raise ValueError(
                    f"unknown parameter {name!r} for {mt.value}{_suggest(name, known)}"
                )
        try:
            self._motion = make_motion(mt, **params)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{mt.value}: {exc}") from None
        return self

    @property
    def motion_type(self) -> MotionType:
        """The parsed type."""
        return MotionType.parse(self.type)

    @property
    def params(self) -> dict[str, Any]:
        """The parameters as written (missing ones take the model's defaults)."""
        return dict(self.model_extra or {})

    def build(self) -> Motion:
        """The motion model (its clock is 0 at the shot's start)."""
        assert self._motion is not None  # set by the validator
        return self._motion


class ShotSpec(_Strict):
    """One shot: a motion and a shot type (or coverage) held from ``start`` for ``duration``."""

    name: str | None = Field(default=None, description="unique name; default 'shot-<n>' (from 1)")
    motion: MotionSpec
    shot: str | None = Field(
        default=None, description=f"shot type ({', '.join(_SHOT_NAMES)}): its nominal coverage"
    )
    coverage: float | None = Field(
        default=None,
        gt=0,
        le=1,
        description="target video-frame coverage c_s instead of a shot type",
    )
    start: float = Field(ge=0, description="start [s] of plan time")
    duration: float = Field(gt=0, description="length [s]")

    @field_validator("shot")
    @classmethod
    def _shot_name(cls, value: str | None) -> str | None:
        if value is None:
            return None
        try:
            return ShotType.parse(value).value
        except ValueError:
            raise ValueError(f"unknown {value!r}{_suggest(value.upper(), _SHOT_NAMES)}") from None

    @model_validator(mode="after")
    def _one_framing(self) -> ShotSpec:
        if (self.shot is None) == (self.coverage is None):
            raise ValueError("give exactly one of 'shot' (a shot type) and 'coverage'")
        return self

    @property
    def end(self) -> float:
        """start + duration [s]."""
        return self.start + self.duration

    @property
    def coverage_value(self) -> float:
        """c_s: the shot type's nominal coverage, or the given one."""
        if self.coverage is not None:
            return self.coverage
        assert self.shot is not None
        return ShotType(self.shot).coverage

    @property
    def shot_type(self) -> ShotType:
        """The shot type (of the coverage, if a coverage was given)."""
        if self.shot is not None:
            return ShotType(self.shot)
        from uavcine.model.shots import shot_type_for_coverage

        return shot_type_for_coverage(self.coverage_value)

    def frames(self, fps: float) -> tuple[int, int]:
        """First and last plan frame (inclusive) of ``start <= k / fps < end``."""
        first = math.ceil(self.start * fps - _TIME_EPS)
        last = math.ceil(self.end * fps - _TIME_EPS) - 1
        return first, last


# --- the plan -----------------------------------------------------------------------------------


class Plan(_Strict):
    """A cinematography plan (module docstring); build it with :func:`load_plan` or
    :func:`parse_plan`."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        frozen=True,
        title="uavcine cinematography plan",
    )

    description: str = Field(default="", description="free text")
    camera: CameraSpec = CameraSpec()
    target: TargetSpec
    noise: NoiseSpec = NoiseSpec()
    estimator: EstimatorSettings = EstimatorSettings()
    shots: list[ShotSpec] = Field(min_length=1, description="the shots, sorted by start")
    _source: str = PrivateAttr("<plan>")

    @model_validator(mode="after")
    def _schedule(self) -> Plan:
        # These errors concern several fields, so the message carries its own field path.
        fps = self.estimator.fps
        names: dict[str, int] = {}
        for i, shot in enumerate(self.shots):
            name = self.shot_name(i)
            if name in names:
                raise ValueError(
                    f"shots[{i}].name: {name!r} is also the name of shots[{names[name]}]"
                )
            names[name] = i
            first, last = shot.frames(fps)
            if last < first:
                raise ValueError(
                    f"shots[{i}].duration: shorter than one frame at {fps:g} fps: {shot.duration!r}"
                )
            if i == 0:
                continue
            prev = self.shots[i - 1]
            if shot.start < prev.start:
                raise ValueError(
                    f"shots[{i}].start: shots must be sorted by start: {shot.start!r} s comes "
                    f"before shots[{i - 1}] ({prev.start!r} s)"
                )
            if shot.start < prev.end - _TIME_EPS * max(1.0, prev.end):
                raise ValueError(
                    f"shots[{i}].start: overlaps shots[{i - 1}] {self.shot_name(i - 1)!r}, "
                    f"which ends at {prev.end:g} s: {shot.start!r}"
                )
        syn = self.target.synthetic
        if syn is not None and syn.duration is not None:
            needed = self.target.start_s + self.end_frame / fps
            if needed > syn.duration + _TIME_EPS:
                raise ValueError(
                    f"target.synthetic.duration: the plan needs {needed:g} s of ride "
                    f"(start_s + the last shot's end): {syn.duration!r}"
                )
        return self

    def shot_name(self, index: int) -> str:
        """The shot's name, or ``shot-<index + 1>``."""
        return self.shots[index].name or f"shot-{index + 1}"

    @property
    def end_frame(self) -> int:
        """Last plan frame any shot covers."""
        return self.shots[-1].frames(self.estimator.fps)[1]

    @property
    def source(self) -> str:
        """The file the plan came from (as given), or ``<plan>``."""
        return self._source

    def simulation_config(self) -> SimulationConfig:
        """The closed loop's configuration (ground truth: the true target position)."""
        est = self.estimator
        return SimulationConfig(
            fps=est.fps,
            target_radius=self.target.radius,
            camera=self.camera.build(),
            r_max=est.r_max.build(),
            q_estimator=est.q_estimator,
            exact_focal=est.exact_focal,
            min_heading_speed=est.min_heading_speed,
        )


# --- parsing ------------------------------------------------------------------------------------


def parse_plan(
    data: Any, *, base_dir: str | os.PathLike[str] = ".", source: str = "<plan>"
) -> Plan:
    """Validate a plan given as a mapping (the parsed YAML/JSON).

    Parameters
    ----------
    data : mapping
        The plan document.
    base_dir : path
        Folder that relative track paths are resolved against (the plan file's).
    source : str
        Name used in error messages.

    Returns
    -------
    Plan

    Raises
    ------
    PlanError
        One line: ``source: field.path: what is wrong``.
    """
    if not isinstance(data, Mapping):
        got = "nothing (empty file)" if data is None else type(data).__name__
        raise PlanError(f"{source}: a plan must be a mapping of sections: got {got}")
    try:
        plan = Plan.model_validate(data, context={"base_dir": Path(base_dir)})
    except ValidationError as exc:
        raise PlanError(f"{source}: {_first_error(exc)}") from None
    plan._source = source
    return plan


def load_plan(path: str | os.PathLike[str]) -> Plan:
    """Read and validate a plan file: ``.json`` as JSON, anything else as YAML.

    Raises
    ------
    PlanError
        Unreadable file, bad syntax (``plan.yaml:12:5: invalid YAML: ...``), or an invalid plan.
    """
    p = Path(path)
    name = str(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlanError(f"{name}: no such plan file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise PlanError(f"{name}: cannot read the plan: {exc}") from None
    data = _parse_json(text, name) if p.suffix.lower() == ".json" else _parse_yaml(text, name)
    return parse_plan(data, base_dir=p.parent, source=name)


def _parse_json(text: str, name: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise PlanError(f"{name}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that rejects a key given twice (YAML would silently keep the last one)."""


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        seen.add(key)
    return loader.construct_mapping(node)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _parse_yaml(text: str, name: str) -> Any:
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{name}:{mark.line + 1}:{mark.column + 1}" if mark is not None else name
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise PlanError(f"{where}: invalid YAML: {problem}") from None


# --- one-line messages from pydantic errors -----------------------------------------------------

_MODEL_AT: dict[str, type[BaseModel]] = {
    "camera": CameraSpec,
    "target": TargetSpec,
    "synthetic": SyntheticSpec,
    "noise": NoiseSpec,
    "estimator": EstimatorSettings,
    "r_max": RMaxSpec,
    "shots": ShotSpec,
}


def _path(loc: Sequence[int | str]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _first_error(exc: ValidationError) -> str:
    """``field.path: message`` for the first error of a validation."""
    err = exc.errors(include_url=False)[0]
    loc = tuple(err["loc"])
    kind = err["type"]
    ctx = err.get("ctx") or {}
    value = err.get("input")
    if kind == "value_error":
        message = str(ctx.get("error", err["msg"]))
        # A model-level check names a field of its own model ("w: ..."): join the paths.
        head, sep, rest = message.partition(": ")
        names = [p for p in loc if isinstance(p, str)]
        parent = _MODEL_AT.get(names[-1]) if names else None
        if sep and parent is not None and head in parent.model_fields:
            return f"{_path((*loc, head))}: {rest}"
        if sep and not loc and re.fullmatch(r"[\w\[\].]+", head):
            return message  # already "shots[1].start: ..."
        return f"{_path(loc)}: {message}" if loc else message
    path = _path(loc) or "plan"
    if kind == "missing":
        return f"{path}: required"
    if kind == "extra_forbidden":
        parents = [p for p in loc[:-1] if isinstance(p, str)]
        model: type[BaseModel] = _MODEL_AT.get(parents[-1], Plan) if parents else Plan
        return f"{path}: unknown field{_suggest(str(loc[-1]), list(model.model_fields))}"
    if kind == "literal_error":
        expected = re.findall(r"'([^']*)'", str(ctx.get("expected", "")))
        return f"{path}: unknown {value!r}{_suggest(str(value), expected)}"
    bounds = {
        "greater_than": ("must be >", "gt"),
        "greater_than_equal": ("must be >=", "ge"),
        "less_than": ("must be <", "lt"),
        "less_than_equal": ("must be <=", "le"),
    }
    if kind in bounds:
        text, key = bounds[kind]
        bound = ctx.get(key)
        shown = f"{bound:g}" if isinstance(bound, int | float) else str(bound)
        return f"{path}: {text} {shown}: {value!r}"
    simple = {
        "float_type": "must be a number",
        "float_parsing": "must be a number",
        "int_type": "must be an integer",
        "int_parsing": "must be an integer",
        "int_from_float": "must be an integer",
        "bool_type": "must be true or false",
        "bool_parsing": "must be true or false",
        "string_type": "must be a string",
        "finite_number": "must be finite",
        "model_type": "must be a mapping",
        "model_attributes_type": "must be a mapping",
        "dict_type": "must be a mapping",
        "list_type": "must be a list",
    }
    if kind in simple:
        return f"{path}: {simple[kind]}: {value!r}"
    if kind == "too_short":
        return f"{path}: must not be empty"
    return f"{path}: {err['msg']}"


# --- the target trajectory ----------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class PlanTarget:
    """The trajectory a plan films.

    Attributes
    ----------
    trajectory : Trajectory
        The whole track segment (or synthetic ride), positions in its ENU world frame [m] at the
        plan's frame rate.
    origin : int
        Index of the trajectory frame at plan time 0 (``round(start_s * fps)``).
    """

    trajectory: Trajectory
    origin: int

    def index(self, plan_frame: int) -> int:
        """Trajectory frame of a plan frame."""
        return self.origin + plan_frame


def load_target(plan: Plan) -> PlanTarget:
    """Load (or synthesise) the plan's target trajectory and check that every shot fits in it.

    Raises
    ------
    PlanError
        An unreadable track, a missing segment, or a shot ending after the trajectory.
    """
    from uavcine.sources.synthetic import synthetic_cyclist
    from uavcine.sources.tracks import load_trajectories

    tgt = plan.target
    fps = plan.estimator.fps
    origin = round(tgt.start_s * fps)
    src = plan.source
    if tgt.synthetic is not None:
        syn = tgt.synthetic
        duration = syn.duration if syn.duration is not None else (origin + plan.end_frame) / fps
        traj = synthetic_cyclist(duration, fps, seed=syn.seed)
        what = f"the synthetic ride ({traj.duration:g} s)"
    else:
        path = tgt.path
        assert path is not None
        try:
            segments = load_trajectories(path, fps)
        except ValueError as exc:
            raise PlanError(f"{src}: target.track: {str(exc).splitlines()[0]}") from None
        if tgt.segment >= len(segments):
            raise PlanError(
                f"{src}: target.segment: {tgt.track!r} has {len(segments)} segment(s) "
                f"(0 to {len(segments) - 1}): {tgt.segment}"
            )
        traj = segments[tgt.segment]
        what = f"segment {tgt.segment} of {Path(tgt.track or '').name} ({traj.duration:g} s)"
    last = len(traj) - 1
    if origin > last:
        raise PlanError(f"{src}: target.start_s: beyond the end of {what}: {tgt.start_s!r}")
    for i, shot in enumerate(plan.shots):
        if origin + shot.frames(fps)[1] > last:
            left = (last - origin) / fps
            raise PlanError(
                f"{src}: shots[{i}]: ends at {shot.end:g} s, after the end of {what}, which "
                f"leaves {left:g} s of plan time after start_s"
            )
    return PlanTarget(trajectory=traj, origin=origin)


def plan_schema() -> dict[str, Any]:
    """The JSON Schema of a plan file (pydantic's, with one alternative per motion type)."""
    schema = Plan.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    return schema

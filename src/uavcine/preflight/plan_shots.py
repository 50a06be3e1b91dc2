"""The shots of a plan file: a motion with its parameters, a shot type or coverage, a time span.

A motion is validated by building it (:func:`uavcine.model.motions.make_motion`) after each of its
numeric parameters has been checked against a finite range (:data:`MOTION_LIMITS`), so that a
typo such as ``distance: 1e300`` is reported at its field rather than as a non-finite camera
direction deep inside the checker. The format is described in :mod:`uavcine.preflight.plans`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Annotated, Any, cast

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    TypeAdapter,
    ValidationError,
    field_validator,
    model_validator,
)

from uavcine.model.motions import Motion, MotionType, make_motion
from uavcine.model.shots import SHOT_TYPES, ShotType, shot_type_for_coverage
from uavcine.preflight.plan_sections import (
    MAX_PLAN_TIME_S,
    NOT_BOOL,
    TIME_EPS,
    Number,
    StrictModel,
)
from uavcine.util.errors import describe_error, suggest

__all__ = [
    "MAX_LENGTH_M",
    "MOTION_LIMITS",
    "MOTION_NAMES",
    "SHOT_NAMES",
    "MotionSpec",
    "ShotSpec",
]

MOTION_NAMES = tuple(m.value for m in MotionType)
SHOT_NAMES = tuple(s.value for s in SHOT_TYPES)

#: Largest distance, altitude or offset of a motion [m] (10 km: far beyond any zoom lens).
MAX_LENGTH_M = 10_000.0

#: Closed range of each numeric motion parameter (the motion models add their own rules, e.g.
#: altitude below distance). ``side`` (+1/-1) and ``behind`` (a boolean) are checked by the models.
MOTION_LIMITS: dict[str, tuple[float, float]] = {
    "distance": (0.0, MAX_LENGTH_M),
    "altitude": (-MAX_LENGTH_M, MAX_LENGTH_M),
    "start_offset": (-MAX_LENGTH_M, MAX_LENGTH_M),
    "lateral_offset": (-MAX_LENGTH_M, MAX_LENGTH_M),
    "pass_time": (0.0, MAX_PLAN_TIME_S),
    "angular_speed": (-100.0, 100.0),  # rad/s
    "start_angle": (-1000.0, 1000.0),  # rad
}

_LIMITED = {
    name: TypeAdapter(Annotated[Number, Field(ge=lo, le=hi, allow_inf_nan=False)])
    for name, (lo, hi) in MOTION_LIMITS.items()
}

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
            if f.name in MOTION_LIMITS:
                props[f.name]["minimum"], props[f.name]["maximum"] = MOTION_LIMITS[f.name]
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
        {"type": "string", "enum": list(MOTION_NAMES), "description": "defaults only"},
    ]
    schema["description"] = (
        "motion type and its parameters (motions.py); the motion's clock is 0 at the shot's start"
    )


def _limited(name: str, value: Any) -> Any:
    """A numeric motion parameter within :data:`MOTION_LIMITS` (ValueError ``name: ...``)."""
    if name not in _LIMITED:
        return value
    try:
        return _LIMITED[name].validate_python(value)
    except ValidationError as exc:
        raise ValueError(describe_error(exc.errors(include_url=False)[0], at=(name,))) from None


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
                f"needs a 'type' (one of: {', '.join(MOTION_NAMES)}): got {dict(value)!r}"
            )
        return value

    @model_validator(mode="after")
    def _build(self) -> MotionSpec:
        try:
            mt = MotionType.parse(self.type)
        except ValueError:
            raise ValueError(
                f"unknown {self.type!r}{suggest(self.type.lower(), MOTION_NAMES)}"
            ) from None
        params = dict(self.model_extra or {})
        known = [f.name for f in _motion_fields(mt)]
        for name in params:
            if name not in known:
                raise ValueError(f"unknown parameter {name!r} for {mt.value}{suggest(name, known)}")
        checked = {name: _limited(name, value) for name, value in params.items()}
        try:
            self._motion = make_motion(mt, **checked)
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


class ShotSpec(StrictModel):
    """One shot: a motion and a shot type (or coverage) held from ``start`` for ``duration``."""

    name: str | None = Field(default=None, description="unique name; default 'shot-<n>' (from 1)")
    motion: MotionSpec
    shot: str | None = Field(
        default=None, description=f"shot type ({', '.join(SHOT_NAMES)}): its nominal coverage"
    )
    # Bounds before the boolean check: else the JSON Schema would say "gt" (plan_sections).
    coverage: Annotated[float, Field(gt=0, le=1), NOT_BOOL] | None = Field(
        default=None, description="target video-frame coverage c_s instead of a shot type"
    )
    start: Number = Field(ge=0, le=MAX_PLAN_TIME_S, description="start [s] of plan time")
    duration: Number = Field(gt=0, le=MAX_PLAN_TIME_S, description="length [s]")

    @field_validator("shot")
    @classmethod
    def _shot_name(cls, value: str | None) -> str | None:
        if value is None:
            return None
        try:
            return ShotType.parse(value).value
        except ValueError:
            raise ValueError(f"unknown {value!r}{suggest(value.upper(), SHOT_NAMES)}") from None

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
        return shot_type_for_coverage(self.coverage_value)

    def frames(self, fps: float) -> tuple[int, int]:
        """First and last plan frame (inclusive) of ``start <= k / fps < end``."""
        first = math.ceil(self.start * fps - TIME_EPS)
        last = math.ceil(self.end * fps - TIME_EPS) - 1
        return first, last

"""The six target-following UAV/camera motion types as models of the UAV position in TCS over time.

Each motion is a frozen dataclass of validated parameters with ``position(t)``, the camera position
x(t) in TCS [m] at clip time t [s], and ``max_focal_length(t, q, ...)``, that motion's closed form
of Eq (1) (:mod:`uavcine.model.constraints`) evaluated at x(t). The models follow the paper and its
predecessors ([4], [6]); distances are 3D camera-to-target distances.

======== ================================================= ===========================
motion   position x(t) in TCS                              parameters
======== ================================================= ===========================
LTS      [0, s sqrt(D^2 - h^2), h]                         distance D, altitude h, side s
VTS      [0, 0, h]                                         altitude h
FLY-OVER [x01 (1 - t/K), 0, h]                             altitude, start_offset x01, K
FLY-BY   [x01 (1 - t/K), x02, h]                           + lateral_offset x02
CHASE    [-s sqrt(D^2 - h^2), 0, h]  (s = +1 behind)        distance, altitude, behind
ORBIT    [rho cos(th0 + w t), rho sin(th0 + w t), h],      distance, altitude,
         rho = sqrt(D^2 - h^2)                             angular_speed w, start_angle
======== ================================================= ===========================

K is in seconds here: the time at which the fly-over/fly-by passes the target (the paper counts it
in frames, K_paper = K * F). The side s = +1 is the target's left (+j).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from enum import StrEnum
from typing import ClassVar, Protocol

import numpy as np
from numpy.typing import ArrayLike

from uavcine.model import constraints as _c
from uavcine.util.validation import FloatArray, as_finite, as_vectors, finite_float, positive_float

__all__ = [
    "Chase",
    "FlyBy",
    "FlyOver",
    "LateralTracking",
    "Motion",
    "MotionType",
    "Orbit",
    "VerticalTracking",
    "closed_form_fmax",
    "make_motion",
]


class MotionType(StrEnum):
    """The six motion types, valued by their CLI names."""

    LTS = "lts"
    VTS = "vts"
    FLYOVER = "flyover"
    FLYBY = "flyby"
    CHASE = "chase"
    ORBIT = "orbit"

    @classmethod
    def parse(cls, name: str) -> MotionType:
        """Look a motion type up by its CLI name, case-insensitive (ValueError lists the names)."""
        try:
            return cls(name.lower().replace("-", "").replace("_", ""))
        except ValueError:
            names = ", ".join(m.value for m in cls)
            raise ValueError(f"unknown motion type {name!r} (expected one of: {names})") from None


class Motion(Protocol):
    """What every motion model offers."""

    motion_type: ClassVar[MotionType]

    def position(self, t: ArrayLike) -> FloatArray: ...

    def max_focal_length(
        self, t: ArrayLike, q: ArrayLike, *, fps: float, r_max: ArrayLike, pixel_size: ArrayLike
    ) -> FloatArray: ...


def _horizontal(distance: float, altitude: float, what: str) -> float:
    """sqrt(D^2 - h^2), rejecting an altitude at or above the distance."""
    if abs(altitude) >= distance:
        raise ValueError(
            f"'altitude' must be below 'distance' for {what}: |{altitude!r}| >= {distance!r}"
        )
    return math.sqrt(distance * distance - altitude * altitude)


def _side(value: int, name: str) -> int:
    if value not in (-1, 1) or isinstance(value, bool):
        raise ValueError(f"'{name}' must be +1 (target's left) or -1 (right): {value!r}")
    return int(value)


@dataclass(frozen=True, slots=True)
class LateralTracking:
    """LTS: the camera flies beside the target at constant distance and altitude."""

    distance: float = 30.0
    altitude: float = 10.0
    side: int = 1
    motion_type: ClassVar[MotionType] = MotionType.LTS

    def __post_init__(self) -> None:
        object.__setattr__(self, "distance", positive_float(self.distance, "distance"))
        object.__setattr__(self, "altitude", finite_float(self.altitude, "altitude"))
        object.__setattr__(self, "side", _side(self.side, "side"))
        _horizontal(self.distance, self.altitude, "LTS")

    def position(self, t: ArrayLike) -> FloatArray:
        """x(t) in TCS, shape (*t.shape, 3) [m]."""
        tt = as_finite(t, "t")
        y = self.side * _horizontal(self.distance, self.altitude, "LTS")
        return _constant(tt, (0.0, y, self.altitude))

    def max_focal_length(
        self, t: ArrayLike, q: ArrayLike, *, fps: float, r_max: ArrayLike, pixel_size: ArrayLike
    ) -> FloatArray:
        """LTS closed form (:func:`uavcine.model.constraints.fmax_lts`) at x(t) [m]."""
        x = self.position(t)
        return _c.fmax_lts(x[..., 1], x[..., 2], q, fps=fps, r_max=r_max, pixel_size=pixel_size)


@dataclass(frozen=True, slots=True)
class VerticalTracking:
    """VTS: the camera flies straight above the target (top shot)."""

    altitude: float = 30.0
    motion_type: ClassVar[MotionType] = MotionType.VTS

    def __post_init__(self) -> None:
        object.__setattr__(self, "altitude", positive_float(self.altitude, "altitude"))

    def position(self, t: ArrayLike) -> FloatArray:
        """x(t) in TCS, shape t.shape + (3,) [m]."""
        return _constant(as_finite(t, "t"), (0.0, 0.0, self.altitude))

    def max_focal_length(
        self, t: ArrayLike, q: ArrayLike, *, fps: float, r_max: ArrayLike, pixel_size: ArrayLike
    ) -> FloatArray:
        """VTS closed form (exact Eq 2) at x(t) [m]."""
        x = self.position(t)
        return _c.fmax_vts(x[..., 2], q, fps=fps, r_max=r_max, pixel_size=pixel_size)


@dataclass(frozen=True, slots=True)
class FlyOver:
    """FLY-OVER: the camera flies along the target's track and passes over it at t = K."""

    altitude: float = 20.0
    start_offset: float = -40.0
    pass_time: float = 10.0
    motion_type: ClassVar[MotionType] = MotionType.FLYOVER

    def __post_init__(self) -> None:
        object.__setattr__(self, "altitude", positive_float(self.altitude, "altitude"))
        object.__setattr__(self, "start_offset", finite_float(self.start_offset, "start_offset"))
        if self.start_offset == 0:
            raise ValueError("'start_offset' must be non-zero: a fly-over starts off the target")
        object.__setattr__(self, "pass_time", positive_float(self.pass_time, "pass_time"))

    def along(self, t: FloatArray) -> FloatArray:
        """x1(t) = x01 (1 - t/K) [m]."""
        return self.start_offset * (1.0 - t / self.pass_time)

    def position(self, t: ArrayLike) -> FloatArray:
        """x(t) in TCS, shape t.shape + (3,) [m]."""
        tt = as_finite(t, "t")
        a = self.along(tt)
        return np.stack([a, np.zeros_like(a), np.full_like(a, self.altitude)], axis=-1)

    def max_focal_length(
        self, t: ArrayLike, q: ArrayLike, *, fps: float, r_max: ArrayLike, pixel_size: ArrayLike
    ) -> FloatArray:
        """FLY-OVER closed form (exact Eq 4) at x(t) [m]."""
        x = self.position(t)
        return _c.fmax_flyover(x[..., 0], x[..., 2], q, fps=fps, r_max=r_max, pixel_size=pixel_size)


@dataclass(frozen=True, slots=True)
class FlyBy:
    """FLY-BY: like FLY-OVER with a constant lateral offset x02, passing beside the target."""

    altitude: float = 15.0
    lateral_offset: float = 20.0
    start_offset: float = -40.0
    pass_time: float = 10.0
    motion_type: ClassVar[MotionType] = MotionType.FLYBY

    def __post_init__(self) -> None:
        object.__setattr__(self, "altitude", finite_float(self.altitude, "altitude"))
        object.__setattr__(
            self, "lateral_offset", finite_float(self.lateral_offset, "lateral_offset")
        )
        if self.lateral_offset == 0:
            raise ValueError("'lateral_offset' must be non-zero: x02 = 0 is a fly-over")
        object.__setattr__(self, "start_offset", finite_float(self.start_offset, "start_offset"))
        object.__setattr__(self, "pass_time", positive_float(self.pass_time, "pass_time"))

    def position(self, t: ArrayLike) -> FloatArray:
        """x(t) in TCS, shape t.shape + (3,) [m]."""
        tt = as_finite(t, "t")
        a = self.start_offset * (1.0 - tt / self.pass_time)
        return np.stack(
            [a, np.full_like(a, self.lateral_offset), np.full_like(a, self.altitude)], axis=-1
        )

    def max_focal_length(
        self, t: ArrayLike, q: ArrayLike, *, fps: float, r_max: ArrayLike, pixel_size: ArrayLike
    ) -> FloatArray:
        """FLY-BY closed form (exact Eq 3) at x(t) [m]."""
        x = self.position(t)
        return _c.fmax_flyby(
            x[..., 0], x[..., 1], x[..., 2], q, fps=fps, r_max=r_max, pixel_size=pixel_size
        )


@dataclass(frozen=True, slots=True)
class Chase:
    """CHASE: the camera follows behind (or leads ahead of) the target at a constant distance."""

    distance: float = 30.0
    altitude: float = 10.0
    behind: bool = True
    motion_type: ClassVar[MotionType] = MotionType.CHASE

    def __post_init__(self) -> None:
        object.__setattr__(self, "distance", positive_float(self.distance, "distance"))
        object.__setattr__(self, "altitude", finite_float(self.altitude, "altitude"))
        if not isinstance(self.behind, bool):
            raise ValueError(f"'behind' must be a bool: {self.behind!r}")
        _horizontal(self.distance, self.altitude, "CHASE")

    def position(self, t: ArrayLike) -> FloatArray:
        """x(t) in TCS, shape t.shape + (3,) [m]."""
        tt = as_finite(t, "t")
        a = _horizontal(self.distance, self.altitude, "CHASE")
        return _constant(tt, (-a if self.behind else a, 0.0, self.altitude))

    def max_focal_length(
        self, t: ArrayLike, q: ArrayLike, *, fps: float, r_max: ArrayLike, pixel_size: ArrayLike
    ) -> FloatArray:
        """CHASE closed form (exact Eq 5) at x(t) [m]."""
        x = self.position(t)
        return _c.fmax_chase(x[..., 0], x[..., 2], q, fps=fps, r_max=r_max, pixel_size=pixel_size)


@dataclass(frozen=True, slots=True)
class Orbit:
    """ORBIT: the camera circles the target at constant distance, altitude and angular speed."""

    distance: float = 30.0
    altitude: float = 10.0
    angular_speed: float = 0.1
    start_angle: float = field(default=math.pi)
    motion_type: ClassVar[MotionType] = MotionType.ORBIT

    def __post_init__(self) -> None:
        object.__setattr__(self, "distance", positive_float(self.distance, "distance"))
        object.__setattr__(self, "altitude", finite_float(self.altitude, "altitude"))
        object.__setattr__(self, "angular_speed", finite_float(self.angular_speed, "angular_speed"))
        object.__setattr__(self, "start_angle", finite_float(self.start_angle, "start_angle"))
        _horizontal(self.distance, self.altitude, "ORBIT")

    def angle(self, t: FloatArray) -> FloatArray:
        """theta(t) = theta0 + omega t [rad]."""
        return self.start_angle + self.angular_speed * t

    def position(self, t: ArrayLike) -> FloatArray:
        """x(t) in TCS, shape t.shape + (3,) [m]."""
        tt = as_finite(t, "t")
        rho = _horizontal(self.distance, self.altitude, "ORBIT")
        th = self.angle(tt)
        return np.stack(
            [rho * np.cos(th), rho * np.sin(th), np.full_like(th, self.altitude)], axis=-1
        )

    def max_focal_length(
        self, t: ArrayLike, q: ArrayLike, *, fps: float, r_max: ArrayLike, pixel_size: ArrayLike
    ) -> FloatArray:
        """ORBIT closed form at x(t) [m]."""
        tt = as_finite(t, "t")
        rho = _horizontal(self.distance, self.altitude, "ORBIT")
        th = self.angle(tt)
        return _c.fmax_orbit(rho, th, self.altitude, q, fps=fps, r_max=r_max, pixel_size=pixel_size)


_CLASSES: dict[MotionType, type] = {
    MotionType.LTS: LateralTracking,
    MotionType.VTS: VerticalTracking,
    MotionType.FLYOVER: FlyOver,
    MotionType.FLYBY: FlyBy,
    MotionType.CHASE: Chase,
    MotionType.ORBIT: Orbit,
}


def make_motion(motion_type: MotionType | str, **params: float) -> Motion:
    """Build a motion model by type with keyword parameters (ValueError names a bad one)."""
    mt = motion_type if isinstance(motion_type, MotionType) else MotionType.parse(motion_type)
    cls = _CLASSES[mt]
    known = sorted(f.name for f in fields(cls))
    unknown = sorted(set(params) - set(known))
    if unknown:
        expected = ", ".join(known)
        raise ValueError(f"unknown parameter {unknown[0]!r} for {mt.value} (expected: {expected})")
    motion: Motion = cls(**params)
    return motion


def closed_form_fmax(
    motion_type: MotionType | str,
    x: ArrayLike,
    q: ArrayLike,
    *,
    fps: float,
    r_max: ArrayLike,
    pixel_size: ArrayLike,
) -> FloatArray:
    """A motion type's closed form at a TCS position, rejecting positions it cannot have.

    Parameters
    ----------
    motion_type : MotionType or str
        Which closed form.
    x : array_like, shape (..., 3)
        UAV position at t' in TCS [m]. LTS needs x1 = 0 and x2 != 0; VTS x1 = x2 = 0 and x3 != 0;
        FLY-OVER x2 = 0; CHASE x2 = 0 and x1 != 0; FLY-BY x2 != 0; ORBIT x1^2 + x2^2 > 0.
    q, fps, r_max, pixel_size
        As in :func:`uavcine.max_focal_length`.

    Returns
    -------
    ndarray, shape (...)
        f_max [m].
    """
    mt = motion_type if isinstance(motion_type, MotionType) else MotionType.parse(motion_type)
    xa = as_vectors(x, "position")
    x1, x2, x3 = xa[..., 0], xa[..., 1], xa[..., 2]
    rules = {
        MotionType.LTS: ((x1 == 0) & (x2 != 0), "x1 = 0 and x2 != 0"),
        MotionType.VTS: ((x1 == 0) & (x2 == 0) & (x3 != 0), "x1 = x2 = 0 and x3 != 0"),
        MotionType.FLYOVER: ((x2 == 0) & ((x1 != 0) | (x3 != 0)), "x2 = 0 (and x != 0)"),
        MotionType.FLYBY: (x2 != 0, "x2 != 0"),
        MotionType.CHASE: ((x2 == 0) & (x1 != 0), "x2 = 0 and x1 != 0"),
        MotionType.ORBIT: ((x1 != 0) | (x2 != 0), "x1^2 + x2^2 > 0"),
    }
    ok, rule = rules[mt]
    if not np.all(ok):
        raise ValueError(f"'position' is not a {mt.value} position: it needs {rule}")
    if mt is MotionType.LTS:
        return _c.fmax_lts(x2, x3, q, fps=fps, r_max=r_max, pixel_size=pixel_size)
    if mt is MotionType.VTS:
        return _c.fmax_vts(x3, q, fps=fps, r_max=r_max, pixel_size=pixel_size)
    if mt is MotionType.FLYOVER:
        return _c.fmax_flyover(x1, x3, q, fps=fps, r_max=r_max, pixel_size=pixel_size)
    if mt is MotionType.FLYBY:
        return _c.fmax_flyby(x1, x2, x3, q, fps=fps, r_max=r_max, pixel_size=pixel_size)
    if mt is MotionType.CHASE:
        return _c.fmax_chase(x1, x3, q, fps=fps, r_max=r_max, pixel_size=pixel_size)
    return _c.fmax_orbit(
        np.hypot(x1, x2), np.arctan2(x2, x1), x3, q, fps=fps, r_max=r_max, pixel_size=pixel_size
    )


def _constant(t: FloatArray, value: tuple[float, float, float]) -> FloatArray:
    return np.broadcast_to(np.asarray(value, dtype=np.float64), (*t.shape, 3)).copy()

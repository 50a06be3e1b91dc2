"""The ROS 2 message types a bag's roles are read from, and what each field means.

One table per role (:data:`POSITION_TYPES`, :data:`ATTITUDE_TYPES`, :data:`CAMERA_INFO_TYPES`,
:data:`BOX_TYPES`) maps a message type to a function that turns one deserialised message into
numbers, so that :mod:`uavcine.sources.rosbag` finds a role's topics by type alone:

* **positions** (WGS84 latitude/longitude [deg]): ``sensor_msgs/msg/NavSatFix`` (altitude above
  the WGS84 **ellipsoid**, per the message's definition; MAVROS' ``global_position/global`` and
  ``raw/fix`` publish it so, converting the autopilot's AMSL altitude with the geoid; a
  ``status.status`` of ``STATUS_NO_FIX`` (-1) is no fix), ``geographic_msgs/msg/
  GeoPointStamped`` (above the ellipsoid, per ``GeoPoint``), ``px4_msgs/msg/
  VehicleGlobalPosition`` (``alt`` AMSL, ``alt_ellipsoid`` beside it: the geoid separation per
  fix, as the ULog reader keeps it), ``px4_msgs/msg/VehicleLocalPosition`` (``x``/``y``/``z``
  NED [m] about its reference ``ref_lat``/``ref_lon``/``ref_alt`` (AMSL), placed on the globe
  as the ULog reader places ``vehicle_local_position``; ``xy_global`` false is no fix) and
  ``px4_msgs/msg/FollowTarget`` (``alt`` above the ellipsoid: the ground station's phone GNSS,
  as in :mod:`uavcine.sources.ulog`);
* **attitude** of the gimbal/camera, stored as a quaternion (w, x, y, z) of the camera body
  **FRD in NED** (the convention of :func:`uavcine.postflight.replay_pointing.gimbal_pitch`):
  ``geometry_msgs/msg/QuaternionStamped`` and ``PoseStamped`` are ROS' (REP 103: body FLU, x
  along the optical axis, in ENU) and are converted; ``px4_msgs/msg/
  GimbalDeviceAttitudeStatus`` ``q`` is PX4's (FRD in NED) already;
* **intrinsics**: ``sensor_msgs/msg/CameraInfo`` ``k`` (row-major 3x3, ``k[0]`` = f_x [px] of
  an image ``width`` pixels wide);
* **tracker boxes**: ``vision_msgs/msg/Detection2DArray`` (the first detection; none: the
  tracker lost the subject) and ``Detection2D`` (a zero-size box: lost), centre and size [px]
  (``bbox.center.position.x`` in vision_msgs 4, ``bbox.center.x`` before).

Times: a message's ``header.stamp`` where it has one, else the bag's receive time (px4_msgs
carry PX4's boot-time ``timestamp``, which no other topic shares).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from uavcine.sources.altref import AltRef
from uavcine.util.validation import FloatArray

__all__ = [
    "ATTITUDE_TYPES",
    "BOX_TYPES",
    "CAMERA_INFO_TYPES",
    "POSITION_TYPES",
    "SUBJECT_TYPES",
    "PositionType",
    "frd_ned_from_flu_enu",
    "stamp_ns",
]


class PositionType(NamedTuple):
    """How one message type gives a position: ``read(msg) -> (lat [deg], lon [deg], alt [m],
    undulation [m] or NaN)``, its altitude reference, and the field names for the notes."""

    read: Callable[[Any], tuple[float, float, float, float]]
    alt_ref: AltRef
    fields: str


_NO_FIX = -1  # sensor_msgs/NavSatStatus.STATUS_NO_FIX


def _navsatfix(m: Any) -> tuple[float, float, float, float]:
    if int(m.status.status) <= _NO_FIX:
        return (math.nan, math.nan, math.nan, math.nan)
    return (float(m.latitude), float(m.longitude), float(m.altitude), math.nan)


def _geopoint(m: Any) -> tuple[float, float, float, float]:
    p = m.position
    return (float(p.latitude), float(p.longitude), float(p.altitude), math.nan)


def _px4_global(m: Any) -> tuple[float, float, float, float]:
    ell = float(getattr(m, "alt_ellipsoid", math.nan))
    return (float(m.lat), float(m.lon), float(m.alt), ell - float(m.alt))


def _px4_local(m: Any) -> tuple[float, float, float, float]:
    import pymap3d

    x, y, z = float(m.x), float(m.y), float(m.z)
    ref_lat, ref_lon = float(m.ref_lat), float(m.ref_lon)
    ok = bool(getattr(m, "xy_global", True)) and math.isfinite(x) and math.isfinite(y)
    if not ok or ref_lat == 0.0 or ref_lon == 0.0:
        return (math.nan, math.nan, math.nan, math.nan)
    # Each message with its own reference: PX4 moves it on an estimator reset.
    lat, lon, alt = pymap3d.ned2geodetic(
        x, y, z if math.isfinite(z) else 0.0, ref_lat, ref_lon, float(m.ref_alt), deg=True
    )
    return (float(lat), float(lon), float(alt), math.nan)


def _px4_follow(m: Any) -> tuple[float, float, float, float]:
    return (float(m.lat), float(m.lon), float(m.alt), math.nan)


#: Position message types (module docstring).
POSITION_TYPES: dict[str, PositionType] = {
    "sensor_msgs/msg/NavSatFix": PositionType(
        _navsatfix, AltRef.ELLIPSOID, "latitude/longitude/altitude (WGS84 ellipsoid)"
    ),
    "geographic_msgs/msg/GeoPointStamped": PositionType(
        _geopoint, AltRef.ELLIPSOID, "position.latitude/longitude/altitude (WGS84 ellipsoid)"
    ),
    "px4_msgs/msg/VehicleGlobalPosition": PositionType(
        _px4_global, AltRef.AMSL, "lat/lon/alt (AMSL; alt_ellipsoid gives the geoid separation)"
    ),
    "px4_msgs/msg/VehicleLocalPosition": PositionType(
        _px4_local, AltRef.AMSL, "x/y/z NED about ref_lat/ref_lon/ref_alt (AMSL)"
    ),
    "px4_msgs/msg/FollowTarget": PositionType(
        _px4_follow, AltRef.ELLIPSOID, "lat/lon/alt (WGS84 ellipsoid)"
    ),
}

#: Position types that are the subject's whatever their topic's name.
SUBJECT_TYPES = ("px4_msgs/msg/FollowTarget",)


def _wxyz(q: Any) -> tuple[float, float, float, float]:
    return (float(q.w), float(q.x), float(q.y), float(q.z))


def _px4_q(m: Any) -> tuple[float, float, float, float]:
    q = np.asarray(m.q, dtype=np.float64)
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


#: Attitude message types: ``(read(msg) -> (w, x, y, z), is ROS' FLU-in-ENU convention)``.
ATTITUDE_TYPES: dict[str, tuple[Callable[[Any], tuple[float, float, float, float]], bool]] = {
    "geometry_msgs/msg/QuaternionStamped": (lambda m: _wxyz(m.quaternion), True),
    "geometry_msgs/msg/PoseStamped": (lambda m: _wxyz(m.pose.orientation), True),
    "px4_msgs/msg/GimbalDeviceAttitudeStatus": (_px4_q, False),
}


def _camera_info(m: Any) -> tuple[float, float]:
    """(f_x [px], image width [px])."""
    k = np.asarray(m.k, dtype=np.float64)
    return (float(k[0]) if k.size == 9 else math.nan, float(m.width))


#: Intrinsics message types: ``read(msg) -> (f_x [px], width [px])``.
CAMERA_INFO_TYPES: dict[str, Callable[[Any], tuple[float, float]]] = {
    "sensor_msgs/msg/CameraInfo": _camera_info,
}


def _bbox(d: Any) -> tuple[float, float, float, float]:
    box = d.bbox
    centre = getattr(box.center, "position", box.center)  # vision_msgs 4 has Pose2D.position
    w, h = float(box.size_x), float(box.size_y)
    if not (w > 0 and h > 0):
        return (math.nan, math.nan, math.nan, math.nan)
    return (float(centre.x), float(centre.y), w, h)


def _detections(m: Any) -> tuple[float, float, float, float]:
    if not len(m.detections):
        return (math.nan, math.nan, math.nan, math.nan)
    return _bbox(m.detections[0])


#: Tracker box message types: ``read(msg) -> (u, v, w, h)`` [px, image], NaN when none.
BOX_TYPES: dict[str, Callable[[Any], tuple[float, float, float, float]]] = {
    "vision_msgs/msg/Detection2DArray": _detections,
    "vision_msgs/msg/Detection2D": _bbox,
}


def stamp_ns(msg: Any) -> int:
    """``header.stamp`` [ns] of a message, 0 when it has none."""
    header = getattr(msg, "header", None)
    if header is None:
        return 0
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _product(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton products of quaternions (..., 4) (w, x, y, z)."""
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )


_H = math.sqrt(0.5)
#: NED from ENU (swap x and y, flip z): a half turn about (1, 1, 0) / sqrt 2.
_NED_FROM_ENU = np.array([0.0, _H, _H, 0.0])
#: FLU from FRD (flip y and z): a half turn about x.
_FLU_FROM_FRD = np.array([0.0, 1.0, 0.0, 0.0])


def frd_ned_from_flu_enu(q: FloatArray) -> FloatArray:
    """Attitude quaternions (N, 4) (w, x, y, z) of a body FLU in ENU (ROS, REP 103) as the same
    body's FRD in NED (PX4): q' = q_NED<-ENU * q * q_FLU<-FRD, with w >= 0 (q and -q are one
    rotation).

    >>> level_north = frd_ned_from_flu_enu(np.array([[math.sqrt(0.5), 0, 0, math.sqrt(0.5)]]))
    >>> np.round(level_north, 12) + 0.0  # facing north (ROS yaw 90 deg): PX4's identity
    array([[1., 0., 0., 0.]])
    """
    out = _product(_product(_NED_FROM_ENU, np.asarray(q, dtype=np.float64)), _FLU_FROM_FRD)
    return np.where(out[..., :1] < 0, -out, out)

"""Writers of small ROS 2 bags for the tests (rosbags' own writer, both storages), with the
message definitions of the packages that ROS 2's standard type store lacks (vision_msgs 4,
geographic_msgs, and the px4_msgs fields the reader uses: a real px4_msgs message has more)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

EXTRA_TYPES = {
    "vision_msgs/msg/Point2D": "float64 x\nfloat64 y\n",
    "vision_msgs/msg/Pose2D": "vision_msgs/Point2D position\nfloat64 theta\n",
    "vision_msgs/msg/BoundingBox2D": "vision_msgs/Pose2D center\nfloat64 size_x\nfloat64 size_y\n",
    "vision_msgs/msg/ObjectHypothesis": "string class_id\nfloat64 score\n",
    "vision_msgs/msg/ObjectHypothesisWithPose": (
        "vision_msgs/ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n"
    ),
    "vision_msgs/msg/Detection2D": (
        "std_msgs/Header header\nvision_msgs/ObjectHypothesisWithPose[] results\n"
        "vision_msgs/BoundingBox2D bbox\nstring id\n"
    ),
    "vision_msgs/msg/Detection2DArray": (
        "std_msgs/Header header\nvision_msgs/Detection2D[] detections\n"
    ),
    "geographic_msgs/msg/GeoPoint": "float64 latitude\nfloat64 longitude\nfloat64 altitude\n",
    "geographic_msgs/msg/GeoPointStamped": (
        "std_msgs/Header header\ngeographic_msgs/GeoPoint position\n"
    ),
    "px4_msgs/msg/VehicleGlobalPosition": (
        "uint64 timestamp\nfloat64 lat\nfloat64 lon\nfloat32 alt\nfloat32 alt_ellipsoid\n"
    ),
    "px4_msgs/msg/VehicleLocalPosition": (
        "uint64 timestamp\nbool xy_global\nfloat32 x\nfloat32 y\nfloat32 z\nfloat64 ref_lat\n"
        "float64 ref_lon\nfloat32 ref_alt\n"
    ),
    "px4_msgs/msg/FollowTarget": "uint64 timestamp\nfloat64 lat\nfloat64 lon\nfloat32 alt\n",
    "px4_msgs/msg/GimbalDeviceAttitudeStatus": "uint64 timestamp\nfloat32[4] q\n",
}


def typestore() -> Any:
    """ROS 2 Humble's types and :data:`EXTRA_TYPES`."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    for name, text in EXTRA_TYPES.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store


STORE = typestore()
T = STORE.types


def header(t_ns: int, frame: str = "map") -> Any:
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9),
        frame_id=frame,
    )


def navsatfix(t_ns: int, lat: float, lon: float, alt: float, status: int = 0) -> Any:
    return T["sensor_msgs/msg/NavSatFix"](
        header=header(t_ns),
        status=T["sensor_msgs/msg/NavSatStatus"](status=status, service=1),
        latitude=lat,
        longitude=lon,
        altitude=alt,
        position_covariance=np.zeros(9),
        position_covariance_type=0,
    )


def geopoint(t_ns: int, lat: float, lon: float, alt: float) -> Any:
    return T["geographic_msgs/msg/GeoPointStamped"](
        header=header(t_ns),
        position=T["geographic_msgs/msg/GeoPoint"](latitude=lat, longitude=lon, altitude=alt),
    )


def camera_info(t_ns: int, fx_px: float, width: int = 1920, height: int = 1080) -> Any:
    k = np.array([fx_px, 0, width / 2, 0, fx_px, height / 2, 0, 0, 1], dtype=np.float64)
    return T["sensor_msgs/msg/CameraInfo"](
        header=header(t_ns, "camera"),
        height=height,
        width=width,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=k,
        r=np.eye(3).ravel(),
        p=np.zeros(12),
        binning_x=0,
        binning_y=0,
        roi=T["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )


def quaternion(t_ns: int, wxyz: Sequence[float]) -> Any:
    w, x, y, z = (float(v) for v in wxyz)
    return T["geometry_msgs/msg/QuaternionStamped"](
        header=header(t_ns, "gimbal"),
        quaternion=T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
    )


def detections(t_ns: int, box: Sequence[float] | None) -> Any:
    """A Detection2DArray with one box (u, v, w, h) [px], or none."""
    found = []
    if box is not None:
        u, v, w, h = (float(b) for b in box)
        bbox = T["vision_msgs/msg/BoundingBox2D"](
            center=T["vision_msgs/msg/Pose2D"](
                position=T["vision_msgs/msg/Point2D"](x=u, y=v), theta=0.0
            ),
            size_x=w,
            size_y=h,
        )
        found.append(
            T["vision_msgs/msg/Detection2D"](header=header(t_ns), results=[], bbox=bbox, id="1")
        )
    return T["vision_msgs/msg/Detection2DArray"](header=header(t_ns, "camera"), detections=found)


def pose(t_ns: int, wxyz: Sequence[float]) -> Any:
    w, x, y, z = (float(v) for v in wxyz)
    return T["geometry_msgs/msg/PoseStamped"](
        header=header(t_ns, "gimbal"),
        pose=T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w),
        ),
    )


def detection(t_ns: int, box: Sequence[float]) -> Any:
    """One Detection2D (u, v, w, h) [px]; a zero size is no box."""
    return detections(t_ns, box).detections[0]


def px4(kind: str, t_ns: int, **fields: Any) -> Any:
    return T[f"px4_msgs/msg/{kind}"](timestamp=t_ns // 1000, **fields)


def write_bag(
    path: Path,
    topics: dict[str, tuple[str, Sequence[tuple[int, Any]]]],
    *,
    storage: str = "sqlite3",
) -> Path:
    """A rosbag2 folder: ``topics[name] = (msgtype, [(receive time [ns], message), ...])``."""
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        conns = {
            name: writer.add_connection(name, kind, typestore=STORE)
            for name, (kind, _) in topics.items()
        }
        items = [(t, name, msg) for name, (kind, rows) in topics.items() for t, msg in rows]
        for t, name, msg in sorted(items, key=lambda item: (item[0], item[1])):
            writer.write(conns[name], t, STORE.serialize_cdr(msg, topics[name][0]))
    return path

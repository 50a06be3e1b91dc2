"""ROS 2 bags (rosbag2: a folder with ``metadata.yaml``, or one SQLite ``.db3`` or ``.mcap``
storage file), read without ROS through ``rosbags`` (the ``ros`` extra).

Each **role** of a flight (:data:`ROLES`) is read from one topic, found by its message type
(:mod:`uavcine.sources.ros_messages`) or chosen with ``topics={"drone": "/fmu/out/..."}``
(``--topic ROLE=NAME``):

* ``drone``: a position topic: px4_msgs ``VehicleGlobalPosition`` first, else the only other
  one, else, of several, MAVROS' ``global_position/global``; never one that is the subject's;
* ``subject``: px4_msgs ``FollowTarget``, else a position topic whose name says target,
  subject, follow, person or rider (none: the replay needs ``--target``);
* ``gimbal``: a camera attitude topic (several: the one whose name says gimbal or camera);
* ``camera_info``: ``sensor_msgs/CameraInfo``, the focal length per message:
  f = f_x [px] * s_x * W / W_info [m], f_x in the pixels of the image the camera info
  describes (``width`` W_info), s_x * W the sensor width of the replay's camera model (its pixel
  pitch times its width in pixels; with W_info = W, simply f_x times the pixel pitch);
* ``boxes``: the tracker's ``vision_msgs`` detections (centre and size [px]; NaN rows where it
  reported none), which the replay sets its verdicts against
  (:mod:`uavcine.postflight.replay_tracker`).

Every role's topic, type and fields are in the log's notes. Times are seconds on the bag's
clock: since the whole second before its first message, with ``utc_offset_s`` that second, when
the clock is Unix time (ROS time, not simulated); as they are otherwise.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.sources.flight import Fixes, FlightError, FlightLog, Series, file_error, one_line
from uavcine.sources.ros_messages import (
    ATTITUDE_TYPES,
    BOX_TYPES,
    CAMERA_INFO_TYPES,
    POSITION_TYPES,
    SUBJECT_TYPES,
    frd_ned_from_flu_enu,
    stamp_ns,
)
from uavcine.util.extras import require
from uavcine.util.validation import FloatArray

__all__ = ["BAG_FORMAT", "MCAP_MAGIC", "ROLES", "SQLITE_MAGIC", "is_bag_folder", "read_bag"]

#: The roles a bag's topics are read for, and the message types each takes.
ROLES: dict[str, tuple[str, ...]] = {
    "drone": tuple(POSITION_TYPES),
    "subject": tuple(POSITION_TYPES),
    "gimbal": tuple(ATTITUDE_TYPES),
    "camera_info": tuple(CAMERA_INFO_TYPES),
    "boxes": tuple(BOX_TYPES),
}

#: What :attr:`FlightLog.format` says for a bag.
BAG_FORMAT = "ROS 2 bag"

#: The first bytes of an MCAP file and of an SQLite database.
MCAP_MAGIC = b"\x89MCAP0\r\n"
SQLITE_MAGIC = b"SQLite format 3\x00"

_SUBJECT_NAME = re.compile(r"target|subject|follow|person|rider", re.IGNORECASE)
_GIMBAL_NAME = re.compile(r"gimbal|camera|cam\b", re.IGNORECASE)
_DRONE_FIRST = ("px4_msgs/msg/VehicleGlobalPosition",)
_MAVROS_GLOBAL = re.compile(r"global_position/global$")
_UNIX_AFTER_NS = 1_000_000_000 * 1_000_000_000  # 2001-09-09: a clock beyond it is Unix time
_STAMP_AGREES_NS = 10 * 1_000_000_000  # header stamps within 10 s of the receive times
_NS = 1_000_000_000


def is_bag_folder(path: Path) -> bool:
    """A folder with a rosbag2 ``metadata.yaml``."""
    meta = path / "metadata.yaml"
    if not (path.is_dir() and meta.is_file()):
        return False
    with meta.open("rb") as fh:
        return b"rosbag2_bagfile_information" in fh.read(4096)


@contextmanager
def _damage(file: Path) -> Iterator[None]:
    """rosbags, sqlite3, the MCAP and CDR readers raise their own errors on a damaged bag."""
    try:
        yield
    except FlightError:
        raise
    except Exception as exc:
        raise file_error(file, f"ROS 2 bag unreadable ({one_line(exc)})") from None


def read_bag(
    path: str | Path, *, topics: Mapping[str, str] | None = None, camera: Camera = ZENMUSE_Z30
) -> FlightLog:
    """Read a ROS 2 bag (module docstring).

    Parameters
    ----------
    path : path
        The bag's folder, or its one ``.db3`` or ``.mcap`` storage file.
    topics : mapping of role to topic name, optional
        Topics chosen for roles of :data:`ROLES` (``--topic ROLE=NAME``).
    camera : Camera
        The camera model whose sensor width converts CameraInfo's f_x [px] to metres.

    Raises
    ------
    FlightError
        Bad input (no bag, damaged, no drone position, a chosen topic missing or of another
        type, a message type whose definition neither the bag nor ROS 2 Humble's standard
        types hold), one line naming the file.
    MissingExtraError
        Without the ``ros`` extra.
    """
    with require("ros"):
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore

    file = Path(path)
    chosen = dict(topics or {})
    for role in chosen:
        if role not in ROLES:
            raise ValueError(f"--topic: unknown role {role!r} (one of {', '.join(ROLES)})")
    standard = get_typestore(Stores.ROS2_HUMBLE)
    notes: list[str] = []
    with _damage(file), AnyReader([file], default_typestore=standard) as reader:
        conns = {c.topic: c for c in reader.connections}
        if not conns or reader.message_count == 0:
            raise file_error(file, "ROS 2 bag without messages")
        picked = _pick_topics(file, {t: c.msgtype for t, c in conns.items()}, chosen)
        rows: dict[str, _Rows] = {}
        for role, topic in picked.items():
            conn = conns[topic]
            store = _store_for(file, conn.msgtype, topic, reader.typestore, standard)
            read = _READERS[role](conn.msgtype)
            got = [  # numbers at once: a long bag's messages are never all held
                (t, *_stamped(store.deserialize_cdr(data, conn.msgtype), read))
                for _, t, data in reader.messages(connections=[conn])
            ]
            if got:
                rows[role] = _Rows.of(got)
            else:
                notes.append(f"{role} topic {topic} has no messages")
        start_ns = int(reader.start_time)
    if "drone" not in rows:
        raise file_error(file, f"no messages on the drone topic {picked['drone']}")
    origin = (start_ns // _NS) * _NS if start_ns >= _UNIX_AFTER_NS else 0
    kinds = {role: conns[topic].msgtype for role, topic in picked.items()}

    def times(role: str) -> FloatArray:
        return _times(rows[role], origin, picked[role], notes)

    vehicle = _fixes(file, rows["drone"], times("drone"), kinds["drone"], picked["drone"])
    notes.append(f"drone from {picked['drone']} ({kinds['drone']}: {_fields(kinds['drone'])})")
    if len(vehicle) < 2:
        raise file_error(file, f"fewer than 2 drone fixes on {picked['drone']}")
    subject = None
    if "subject" in rows:
        subject = _fixes(
            file, rows["subject"], times("subject"), kinds["subject"], picked["subject"]
        )
        notes.append(
            f"subject from {picked['subject']} ({kinds['subject']}: {_fields(kinds['subject'])})"
        )
    gimbal = focal = boxes = None
    if "gimbal" in rows:
        ros = ATTITUDE_TYPES[kinds["gimbal"]][1]
        gimbal = _attitude(rows["gimbal"], times("gimbal"), ros, picked["gimbal"])
        how = ", FLU in ENU converted to FRD in NED" if ros else ""
        notes.append(f"gimbal attitude from {picked['gimbal']} ({kinds['gimbal']}{how})")
    if "camera_info" in rows:
        focal = _focal(rows["camera_info"], times("camera_info"), picked["camera_info"], camera)
        notes.append(
            f"focal length from {picked['camera_info']} (CameraInfo k[0] = f_x [px] times the "
            f"pixel pitch of the {camera.width_px}-px-wide {camera.name}, scaled by "
            f"{camera.width_px} / width)"
        )
    if "boxes" in rows:
        boxes = _boxes(rows["boxes"], times("boxes"), picked["boxes"])
        notes.append(
            f"tracker boxes from {picked['boxes']} ({kinds['boxes']}): "
            f"{int(np.isnan(boxes.values[:, 0]).sum())} of {len(boxes.time_s)} without a box"
        )
    for role in ROLES:
        if role not in picked:
            notes.append(f"no {role} topic")
    return FlightLog(
        path=file,
        format=BAG_FORMAT,
        vehicle=vehicle,
        subject=subject,
        gimbal=gimbal,
        focal_m=focal,
        boxes=boxes,
        utc_offset_s=float(origin // _NS) if origin else None,
        notes=tuple(notes),
    )


def _store_for(file: Path, msgtype: str, topic: str, bags: Any, standard: Any) -> Any:
    """The type store that knows ``msgtype``: the bag's own definitions, else ROS 2 Humble's."""
    for store in (bags, standard):
        if msgtype in store.fielddefs:
            return store
    raise file_error(
        file,
        f"topic {topic}: the message definition of {msgtype} is neither in the bag nor a "
        "standard ROS 2 type (record with a rosbag2 that stores definitions: Iron or later, or "
        "MCAP storage)",
    )


def _pick_topics(file: Path, types: dict[str, str], chosen: dict[str, str]) -> dict[str, str]:
    """Role -> topic (module docstring); an error naming the role for a bad choice."""
    picked: dict[str, str] = {}
    for role, topic in chosen.items():
        if topic not in types:
            raise file_error(
                file, f"--topic {role}={topic}: no such topic (the bag has {', '.join(types)})"
            )
        if types[topic] not in ROLES[role]:
            raise file_error(
                file,
                f"--topic {role}={topic}: a {types[topic]}, not one of {', '.join(ROLES[role])}",
            )
        picked[role] = topic
    taken = set(picked.values())
    free = {t: k for t, k in types.items() if t not in taken}
    positions = [t for t, k in free.items() if k in POSITION_TYPES]
    if "subject" not in picked:
        subj = [t for t in positions if free[t] in SUBJECT_TYPES] or [
            t for t in positions if _SUBJECT_NAME.search(t) and free[t] not in _DRONE_FIRST
        ]
        if subj:
            picked["subject"] = _one(file, "subject", subj, _SUBJECT_NAME)
            positions.remove(picked["subject"])
    if "drone" not in picked:
        drone = [t for t in positions if free[t] in _DRONE_FIRST] or [
            t for t in positions if not _SUBJECT_NAME.search(t) and free[t] not in SUBJECT_TYPES
        ]
        if not drone:
            kinds = [k.rsplit("/", 1)[-1] for k in POSITION_TYPES if k not in SUBJECT_TYPES]
            raise file_error(
                file,
                f"no drone position topic (a {', '.join(kinds)} not named as the subject's; "
                "choose one with --topic drone=NAME)",
            )
        picked["drone"] = _one(file, "drone", drone, _MAVROS_GLOBAL)
    for role, prefer in (("gimbal", _GIMBAL_NAME), ("camera_info", None), ("boxes", None)):
        if role not in picked:
            found = [t for t, k in free.items() if k in ROLES[role]]
            if found:
                picked[role] = _one(file, role, found, prefer)
    return picked


def _one(file: Path, role: str, topics: list[str], prefer: re.Pattern[str] | None) -> str:
    if len(topics) > 1 and prefer is not None:
        named = [t for t in topics if prefer.search(t)]
        topics = named if len(named) == 1 else topics
    if len(topics) > 1:
        raise file_error(
            file,
            f"several {role} topics ({', '.join(sorted(topics))}): choose one with "
            f"--topic {role}=NAME",
        )
    return topics[0]


class _Rows(NamedTuple):
    """One topic's messages as numbers: receive times and header stamps (N,) [ns] (stamp 0:
    none), and the role's values (N, K)."""

    received: np.ndarray
    stamps: np.ndarray
    values: FloatArray

    @staticmethod
    def of(got: list[tuple[Any, ...]]) -> _Rows:
        received = np.array([g[0] for g in got], dtype=np.int64)
        stamps = np.array([g[1] for g in got], dtype=np.int64)
        values = np.array([g[2] for g in got], dtype=np.float64).reshape(len(got), -1)
        return _Rows(received, stamps, values)


def _stamped(msg: Any, read: Callable[[Any], tuple[float, ...]]) -> tuple[int, tuple[float, ...]]:
    return stamp_ns(msg), read(msg)


#: Per role, the function that turns one message of a type into the role's numbers.
_READERS: dict[str, Callable[[str], Callable[[Any], tuple[float, ...]]]] = {
    "drone": lambda kind: POSITION_TYPES[kind].read,
    "subject": lambda kind: POSITION_TYPES[kind].read,
    "gimbal": lambda kind: ATTITUDE_TYPES[kind][0],
    "camera_info": lambda kind: CAMERA_INFO_TYPES[kind],
    "boxes": lambda kind: BOX_TYPES[kind],
}


def _times(rows: _Rows, origin: int, topic: str, notes: list[str]) -> FloatArray:
    """Seconds since ``origin`` [ns]: header stamps where every message has one close to its
    receive time (one clock with the other topics), else the receive times."""
    use = rows.received
    if (rows.stamps > 0).all():
        if np.median(np.abs(rows.stamps - rows.received)) <= _STAMP_AGREES_NS:
            use = rows.stamps
        else:
            notes.append(f"{topic}: header stamps on another clock; the bag's receive times used")
    return (use - origin).astype(np.float64) / _NS


def _fields(kind: str) -> str:
    return POSITION_TYPES[kind].fields


def _fixes(file: Path, rows: _Rows, t: FloatArray, kind: str, topic: str) -> Fixes:
    v = rows.values
    fixes = Fixes.clean(t, v[:, 0], v[:, 1], v[:, 2], POSITION_TYPES[kind].alt_ref, topic, v[:, 3])
    if fixes is None:
        raise file_error(file, f"topic {topic}: no valid fix")
    return fixes


def _increasing(t: FloatArray, values: FloatArray) -> tuple[FloatArray, FloatArray]:
    order = np.argsort(t, kind="stable")
    t, values = t[order], values[order]
    keep = np.diff(t, prepend=-np.inf) > 0
    return t[keep], values[keep]


def _attitude(rows: _Rows, t: FloatArray, ros: bool, topic: str) -> Series:
    q = frd_ned_from_flu_enu(rows.values) if ros else rows.values
    ok = np.isfinite(q).all(axis=1) & (np.linalg.norm(q, axis=1) > 0.5)
    tt, qq = _increasing(t[ok], q[ok])
    return Series(tt, qq, ("qw", "qx", "qy", "qz"), "1", topic)


def _focal(rows: _Rows, t: FloatArray, topic: str, camera: Camera) -> Series:
    fx, width = rows.values[:, 0], rows.values[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        # f_x in the model's pixels (exactly f_x when the widths agree) times its pitch
        f = fx * (camera.width_px / width) * camera.pixel_width
    ok = np.isfinite(f) & (f > 0)
    tt, ff = _increasing(t[ok], f[ok, None])
    return Series(tt, ff, ("focal_m",), "m", topic)


def _boxes(rows: _Rows, t: FloatArray, topic: str) -> Series:
    tt, bb = _increasing(t, rows.values)
    return Series(tt, bb, ("u_px", "v_px", "w_px", "h_px"), "px", topic)

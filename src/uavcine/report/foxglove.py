"""A judged timeline as an MCAP file for Foxglove, beside the recorded video (the ``ros`` extra).

Channels (one message per judged frame, at the frame's time on the log's own clock: a ROS 2
bag's clock, a log's UTC where it knows it, else its own seconds; the plan's time for a plan):

* ``/uavcine/verdict`` (JSON, schema ``uavcine.Verdict``): f_max [m], the judged focal length,
  P(failure), the verdict and the tightest feasible shot type, R [px], the distance [m], and
  the tracker's own loss where the log recorded its boxes;
* ``/uavcine/shot/<TYPE>`` (JSON, ``uavcine.ShotVerdict``): per shot type f_s [m], f_max [m],
  P(failure) and whether it is feasible (a replay judges every type; a plan its planned shot);
* ``/uavcine/governor`` (JSON, ``uavcine.Governor``): the governed zoom, with ``--govern``;
* ``/uavcine/annotations`` (``foxglove.ImageAnnotations``, protobuf): in the camera's image
  [px, origin the top-left corner]: the predicted subject position p^_{t+1} (the model's camera
  looks at it: the principal point), the circle of radius R around the tracker's box at t
  (green: the verdict holds, red: the tracker would likely lose the subject) and a label;
* ``/uavcine/camera_calibration`` (``foxglove.CameraCalibration``): the camera model, f_x of the
  judged focal length (f / s_x [px]), so that Foxglove draws the annotations at its resolution.

Numbers that are not finite (f_max = inf without image motion, no recorded zoom) are JSON
``null``. The file is written atomically (:func:`uavcine.util.io.atomic_path`), byte for byte
the same for the same timeline (no wall clock in it).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from uavcine.model.camera import Camera
from uavcine.util.extras import require
from uavcine.util.io import atomic_path

__all__ = ["Channel", "Overlay", "clock_ns", "write_mcap"]

_NS = 1_000_000_000


class Channel(NamedTuple):
    """A JSON channel: its topic, schema name and message fields (field -> timeline column)."""

    topic: str
    schema: str
    fields: Mapping[str, str]


class Overlay(NamedTuple):
    """The image annotations per frame, columns of the timeline.

    Attributes
    ----------
    box_u, box_v : str
        The tracker's box at t, right of / below the principal point [px].
    radius : str
        R [px].
    ok : str
        The verdict holds (a bool column).
    label : str
        A text column shown beside the circle.
    focal : str
        The judged focal length [m] (the camera calibration's f_x).
    """

    box_u: str
    box_v: str
    radius: str
    ok: str
    label: str
    focal: str


def clock_ns(t_s: np.ndarray, offset_s: float | None) -> np.ndarray:
    """Frame times (K,) [s] plus ``offset_s`` as int64 nanoseconds (the whole seconds of the
    offset added exactly). Raises ValueError for a time before the epoch (MCAP's are unsigned)."""
    off = 0.0 if offset_s is None else float(offset_s)
    whole = math.floor(off)
    ns = np.round((np.asarray(t_s, dtype=np.float64) + (off - whole)) * _NS).astype(np.int64)
    ns = ns + np.int64(whole) * _NS
    if ns.size and int(ns.min()) < 0:
        raise ValueError("MCAP times must not be before the epoch: a frame at a negative time")
    return ns


def _json_type(values: np.ndarray) -> str:
    if values.dtype == bool:
        return "boolean"
    if values.dtype.kind in "iuf":
        return "number"
    return "string"


def _cells(values: np.ndarray) -> list[Any]:
    """A column (K,) as JSON values: bool, int, float (None where not finite) or str."""
    if values.dtype.kind in "biu":
        return list(values.tolist())
    if values.dtype.kind == "f":
        return [x if math.isfinite(x) else None for x in values.tolist()]
    return [str(v) for v in values.tolist()]


def _schema(name: str, fields: Mapping[str, str], columns: Mapping[str, np.ndarray]) -> bytes:
    props = {f: {"type": [_json_type(np.asarray(columns[c])), "null"]} for f, c in fields.items()}
    doc = {"title": name, "type": "object", "properties": props}
    return json.dumps(doc, sort_keys=True).encode()


def _descriptor_set(descriptor: Any) -> bytes:
    """The FileDescriptorSet of a protobuf message type and its imports (MCAP's protobuf schema)."""
    with require("ros"):
        from google.protobuf import descriptor_pb2

    out = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(fd: Any) -> None:
        if fd.name in seen:
            return
        seen.add(fd.name)
        for dep in fd.dependencies:
            add(dep)
        fd.CopyToProto(out.file.add())

    add(descriptor.file)
    return bytes(out.SerializeToString(deterministic=True))


def _put(writer: Any, channel: int, t_ns: int, k: int, msg: Any) -> None:
    """A protobuf message at ``t_ns`` (log and publish time), the frame's index its sequence."""
    body = msg.SerializeToString(deterministic=True)
    writer.add_message(channel, log_time=t_ns, data=body, publish_time=t_ns, sequence=k)


def write_mcap(
    path: str | Path,
    t_ns: np.ndarray,
    columns: Mapping[str, np.ndarray],
    channels: Sequence[Channel],
    *,
    camera: Camera,
    overlay: Overlay | None = None,
    metadata: Mapping[str, str] | None = None,
) -> Path:
    """Write one message per row of ``columns`` (each (K,)) at ``t_ns`` (K,) [ns] on every
    channel, and the overlay (module docstring). Returns the path.

    Raises
    ------
    MissingExtraError
        Without the ``ros`` extra.
    """
    with require("ros"):
        from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
        from foxglove_schemas_protobuf.CircleAnnotation_pb2 import CircleAnnotation
        from foxglove_schemas_protobuf.Color_pb2 import Color
        from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations
        from foxglove_schemas_protobuf.Point2_pb2 import Point2
        from foxglove_schemas_protobuf.PointsAnnotation_pb2 import PointsAnnotation
        from foxglove_schemas_protobuf.TextAnnotation_pb2 import TextAnnotation
        from google.protobuf.timestamp_pb2 import Timestamp
        from mcap.writer import Writer

    target = Path(path)
    t_ns = np.asarray(t_ns, dtype=np.int64)
    if (np.diff(t_ns) < 0).any():
        raise ValueError("MCAP frame times must not decrease")
    cx, cy = camera.width_px / 2.0, camera.height_px / 2.0
    green, red = Color(r=0.1, g=0.8, b=0.2, a=1.0), Color(r=0.9, g=0.1, b=0.1, a=1.0)
    white, shade = Color(r=1.0, g=1.0, b=1.0, a=1.0), Color(r=0.0, g=0.0, b=0.0, a=0.5)
    with atomic_path(target) as tmp, tmp.open("wb") as fh:
        writer = Writer(fh)
        writer.start(profile="", library="uavcine")
        ids = []
        for ch in channels:
            sid = writer.register_schema(
                ch.schema, "jsonschema", _schema(ch.schema, ch.fields, columns)
            )
            ids.append(writer.register_channel(ch.topic, "json", sid))
        proto: dict[str, int] = {}
        if overlay is not None:
            for topic, cls in (
                ("/uavcine/annotations", ImageAnnotations),
                ("/uavcine/camera_calibration", CameraCalibration),
            ):
                sid = writer.register_schema(
                    cls.DESCRIPTOR.full_name, "protobuf", _descriptor_set(cls.DESCRIPTOR)
                )
                proto[topic] = writer.register_channel(topic, "protobuf", sid)
        data = {c: np.asarray(v) for c, v in columns.items()}
        cells = {c: _cells(data[c]) for ch in channels for c in ch.fields.values()}
        if overlay is not None:
            u_px = (np.nan_to_num(data[overlay.box_u]) + cx).tolist()
            v_px = (np.nan_to_num(data[overlay.box_v]) + cy).tolist()
            r_px = np.nan_to_num(data[overlay.radius], posinf=0.0).tolist()
            f_m = np.nan_to_num(data[overlay.focal], nan=0.0, posinf=0.0).tolist()
            oks = np.asarray(data[overlay.ok], dtype=bool).tolist()
            labels = [str(x) for x in data[overlay.label].tolist()]
        for k, t in enumerate(t_ns.tolist()):
            for ch, cid in zip(channels, ids, strict=True):
                msg = {f: cells[c][k] for f, c in ch.fields.items()}
                body = json.dumps(msg, separators=(",", ":")).encode()
                writer.add_message(cid, log_time=t, data=body, publish_time=t, sequence=k)
            if overlay is None:
                continue
            stamp = Timestamp(seconds=t // _NS, nanos=t % _NS)
            u, v, r = u_px[k], v_px[k], r_px[k]
            colour = green if oks[k] else red
            ann = ImageAnnotations(
                timestamp=stamp,
                circles=[
                    CircleAnnotation(
                        timestamp=stamp,
                        position=Point2(x=u, y=v),
                        diameter=2.0 * r,
                        thickness=3.0,
                        outline_color=colour,
                        fill_color=Color(r=0.0, g=0.0, b=0.0, a=0.0),
                    )
                ],
                points=[
                    PointsAnnotation(
                        timestamp=stamp,
                        type=PointsAnnotation.Type.POINTS,
                        points=[Point2(x=cx, y=cy)],
                        outline_color=colour,
                        thickness=12.0,
                    )
                ],
                texts=[
                    TextAnnotation(
                        timestamp=stamp,
                        position=Point2(x=u + r + 8.0, y=v),
                        text=labels[k],
                        font_size=28.0,
                        text_color=white,
                        background_color=shade,
                    )
                ],
            )
            _put(writer, proto["/uavcine/annotations"], t, k, ann)
            fx, fy = f_m[k] / camera.pixel_width, f_m[k] / camera.pixel_height
            cal = CameraCalibration(
                timestamp=stamp,
                frame_id="uavcine_camera",
                width=camera.width_px,
                height=camera.height_px,
                distortion_model="",
                K=[fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
                R=[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                P=[fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            )
            _put(writer, proto["/uavcine/camera_calibration"], t, k, cal)
        if metadata:
            writer.add_metadata("uavcine", dict(metadata))
        writer.finish()
    return target

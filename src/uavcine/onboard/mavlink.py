"""The governor's zoom schedule as MAVLink commands: ``MAV_CMD_SET_CAMERA_ZOOM`` in a ``.tlog``.

MAVLink sets a camera's zoom with ``MAV_CMD_SET_CAMERA_ZOOM`` (command 531): param1 the
``CAMERA_ZOOM_TYPE``, param2 the value. The governor chooses an absolute focal length per frame
and limits its rate itself (:class:`uavcine.governing.policies.Smoothness`), so the schedule is
written as absolute setpoints, never as a rate (``ZOOM_TYPE_CONTINUOUS``) or steps: a dropped or
repeated command then cannot drift the zoom. Three of the absolute types, chosen by
:data:`ZOOM_TYPES` (``--zoom-type`` on the command line):

``range`` (``ZOOM_TYPE_RANGE``, param1 = 2)
    The zoom as a percentage of the camera's range, 0 at ``focal_min``, 100 at ``focal_max``,
    linear in the focal length (that is, in the optical zoom factor f / f_min). This is what
    ArduPilot's camera library takes (``AP_Camera``: zoom by rate, ``ZoomType::RATE``, or by
    percent, ``ZoomType::PCT``; it has no focal-length type) and reports back as
    ``CAMERA_SETTINGS.zoomLevel``, a percentage too. A camera whose percentage is not linear in
    the focal length needs its own table: check its manual.
``focal-length`` (``ZOOM_TYPE_FOCAL_LENGTH``, param1 = 3, the default)
    The lens's own focal length in millimetres (4.3-129 mm on the Zenmuse Z30, not the 35 mm
    equivalent). The spec says this type suits only cameras whose zoom range is known, as it is
    here (:class:`uavcine.model.camera.Camera`).
``hfov`` (``ZOOM_TYPE_HORIZONTAL_FOV``, param1 = 4)
    The horizontal field of view in degrees, 2 atan(W s_x / 2f) for a pinhole camera of W
    pixels of width s_x: the quantity ``CAMERA_FOV_STATUS.hfov`` reports.

What a flight stack can read back to close the loop: ``CAMERA_SETTINGS.zoomLevel`` (percent of
the range; ``focusLevel`` likewise) and ``CAMERA_FOV_STATUS.hfov`` / ``vfov`` [deg] change with
the zoom; ``CAMERA_INFORMATION`` carries ``focal_length`` [mm] and ``sensor_size_h`` / ``_v``
[mm] (a fixed description of the camera, not a live zoom). No message reports a live focal
length.

One ``COMMAND_LONG`` (target system 1, the camera component ``MAV_COMP_ID_CAMERA``, param3 = 0:
all cameras, the reserved param4 and param7 NaN as the spec's defaults) at the first frame and
whenever the focal length has moved by at least ``deadband_mm`` since the last command, sent by
a companion computer (system 255, component ``MAV_COMP_ID_ONBOARD_COMPUTER``).

The ``.tlog`` is pymavlink's telemetry log (``mavutil.mavlogfile``): each record is the time in
microseconds since the Unix epoch as an 8-byte big-endian integer, then the packed MAVLink 2
message. Written atomically (:func:`uavcine.util.io.atomic_path`).
"""

from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from uavcine.model.camera import ZENMUSE_Z30, Camera, horizontal_fov_deg, zoom_percent
from uavcine.util.io import atomic_path

__all__ = [
    "DEFAULT_ZOOM_TYPE",
    "MAV_COMP_ID_CAMERA",
    "MAX_TIME_US",
    "ZOOM_TYPES",
    "ZoomCommand",
    "check_zoom_type",
    "write_zoom_tlog",
    "zoom_commands",
    "zoom_value",
]

#: ``--zoom-type`` names -> MAVLink ``CAMERA_ZOOM_TYPE``: ``range`` percent of the lens's zoom
#: range (what ArduPilot takes), ``focal-length`` millimetres, ``hfov`` horizontal field of view
#: in degrees.
#: The numbers are MAVLink's (common.xml; tests check them against pymavlink's dialect, which is
#: imported only to write: it is a fiftieth of a second on every command that names these).
ZOOM_TYPES: dict[str, int] = {"range": 2, "focal-length": 3, "hfov": 4}
DEFAULT_ZOOM_TYPE = "focal-length"

#: MAVLink's ``MAV_COMP_ID_CAMERA``: the component the zoom commands go to by default.
MAV_COMP_ID_CAMERA = 100

#: The latest time a ``.tlog`` record holds [us since the epoch]: its 8-byte unsigned field.
MAX_TIME_US = 2**64 - 1


@dataclass(frozen=True, slots=True)
class ZoomCommand:
    """One zoom command: when [us since the epoch] and the focal length [mm]."""

    time_us: int
    focal_mm: float


def zoom_commands(
    t: ArrayLike, focal: ArrayLike, *, start_us: int = 0, deadband_mm: float = 0.05
) -> list[ZoomCommand]:
    """The commands of a schedule: times ``t`` (M,) [s from ``start_us``], focal lengths
    ``focal`` (M,) [m]; the first frame and every move of at least ``deadband_mm`` [mm]."""
    times = np.asarray(t, dtype=np.float64)
    f_mm = np.asarray(focal, dtype=np.float64) * 1e3
    if times.ndim != 1 or f_mm.shape != times.shape:
        raise ValueError(f"'t' and 'focal' must be (M,) each: {times.shape}, {f_mm.shape}")
    if not (np.isfinite(times).all() and np.isfinite(f_mm).all() and (f_mm > 0).all()):
        raise ValueError("'t' must be finite and 'focal' finite and > 0")
    if not deadband_mm >= 0:
        raise ValueError(f"'deadband_mm' must be >= 0: {deadband_mm}")
    span_us = round(float(times.max()) * 1e6) if times.size else 0
    if not 0 <= start_us <= MAX_TIME_US - max(span_us, 0):
        raise ValueError(
            f"'start_us' must be in [0, 2^64 - 1] us with the schedule's {span_us} us added "
            f"(a .tlog record's time): {start_us}"
        )
    out: list[ZoomCommand] = []
    last = math.nan
    for ti, fi in zip(times.tolist(), f_mm.tolist(), strict=True):
        if not abs(fi - last) < deadband_mm or not out:
            out.append(ZoomCommand(start_us + round(ti * 1e6), fi))
            last = fi
    return out


def check_zoom_type(name: str, where: str = "--zoom-type") -> str:
    """``name`` if it is one of :data:`ZOOM_TYPES`, else a ``ValueError`` naming ``where``."""
    if name not in ZOOM_TYPES:
        raise ValueError(f"{where}: unknown zoom type {name!r} (expected {', '.join(ZOOM_TYPES)})")
    return name


def zoom_value(focal_mm: float, camera: Camera, zoom_type: str) -> float:
    """param2 of ``MAV_CMD_SET_CAMERA_ZOOM`` for a focal length ``focal_mm`` [mm] of ``camera``.

    ``range``: 100 (f - f_min) / (f_max - f_min) [%], f clipped to the zoom range (0 for a
    fixed lens); ``focal-length``: f [mm]; ``hfov``: 2 atan(W s_x / 2f) [deg].

    >>> round(zoom_value(129.0, ZENMUSE_Z30, "range"), 6), zoom_value(4.3, ZENMUSE_Z30, "range")
    (100.0, 0.0)
    >>> round(zoom_value(40.0, ZENMUSE_Z30, "hfov"), 3)  # 5.568 mm wide sensor at 40 mm
    7.963
    """
    kind = check_zoom_type(zoom_type, "zoom_type")
    if kind == "focal-length":
        return focal_mm
    if kind == "hfov":
        return horizontal_fov_deg(focal_mm * 1e-3, camera.sensor_width)
    return zoom_percent(focal_mm * 1e-3, camera)


def write_zoom_tlog(
    path: str | os.PathLike[str],
    commands: list[ZoomCommand],
    *,
    camera: Camera = ZENMUSE_Z30,
    zoom_type: str = DEFAULT_ZOOM_TYPE,
    target_system: int = 1,
    target_component: int = MAV_COMP_ID_CAMERA,
) -> int:
    """Write ``commands`` as ``COMMAND_LONG`` records of a ``.tlog``; returns the number written.

    Each is ``MAV_CMD_SET_CAMERA_ZOOM`` with param1 = ``ZOOM_TYPES[zoom_type]`` and param2 =
    :func:`zoom_value` of its focal length for ``camera`` (``range``: percent of the camera's
    zoom range, what ArduPilot takes; ``focal-length``: mm; ``hfov``: degrees), param3 = 0 (all
    cameras), param4 and param7 NaN (reserved), sent by system 255 (a companion computer) to
    ``target_system`` / ``target_component``. Records: 8-byte big-endian time [us since the
    epoch], then the MAVLink 2 packet, as pymavlink's ``mavlogfile`` reads them.
    """
    from pymavlink.dialects.v20 import common as mavlink  # type: ignore[import-untyped]

    kind = ZOOM_TYPES[check_zoom_type(zoom_type, "zoom_type")]
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        for c in commands:
            msg = mavlink.MAVLink_command_long_message(
                target_system, target_component, mavlink.MAV_CMD_SET_CAMERA_ZOOM, 0,
                float(kind), zoom_value(c.focal_mm, camera, zoom_type), 0.0, math.nan,
                0.0, 0.0, math.nan,
            )  # fmt: skip
            fh.write(struct.pack(">Q", c.time_us) + msg.pack(mav))
    return len(commands)

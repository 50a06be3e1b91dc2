"""The governor's zoom schedule as MAVLink commands: ``MAV_CMD_SET_CAMERA_ZOOM`` in a ``.tlog``.

Zoom type: ``ZOOM_TYPE_FOCAL_LENGTH`` (param1 = 3), param2 the focal length in millimetres
(the lens's own, 4.3-129 mm on the Zenmuse Z30, not the 35 mm equivalent). Why not
``ZOOM_TYPE_CONTINUOUS`` (a zoom *rate*, -1 / 0 / +1): the governor already chooses a focal
length per frame and limits its rate itself (:class:`uavcine.planning.policies.Smoothness`); an
absolute setpoint is idempotent, so a dropped or repeated command does not drift the zoom,
and a flight stack that only has rate control can close the loop on the camera's reported
focal length (``CAMERA_SETTINGS.focalLength``). The spec says the type suits cameras whose zoom
range is known: the governor knows it (:class:`uavcine.model.camera.Camera`).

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
from pymavlink.dialects.v20 import common as mavlink  # type: ignore[import-untyped]

from uavcine.util.io import atomic_path

__all__ = ["MAX_TIME_US", "ZoomCommand", "write_zoom_tlog", "zoom_commands"]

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


def write_zoom_tlog(
    path: str | os.PathLike[str],
    commands: list[ZoomCommand],
    *,
    target_system: int = 1,
    target_component: int = mavlink.MAV_COMP_ID_CAMERA,
) -> int:
    """Write ``commands`` as ``COMMAND_LONG`` records of a ``.tlog`` (module docstring);
    returns the number written."""
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=mavlink.MAV_COMP_ID_ONBOARD_COMPUTER)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        for c in commands:
            msg = mavlink.MAVLink_command_long_message(
                target_system, target_component, mavlink.MAV_CMD_SET_CAMERA_ZOOM, 0,
                float(mavlink.ZOOM_TYPE_FOCAL_LENGTH), float(c.focal_mm), 0.0, math.nan,
                0.0, 0.0, math.nan,
            )  # fmt: skip
            fh.write(struct.pack(">Q", c.time_us) + msg.pack(mav))
    return len(commands)

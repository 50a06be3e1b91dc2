"""Which reader a flight or track file needs, by its content where the extension is ambiguous.

:func:`detect_format` looks at the first bytes: the ULog magic, a DataFlash FMT message, a
MAVLink v1/v2 frame after a tlog's 8-byte timestamp, SRT time ranges or DJI fields, NMEA
sentences, a ROS 2 bag (a folder with a rosbag2 ``metadata.yaml``, an MCAP or SQLite storage file);
the extension only breaks ties. :func:`read_flight` reads a drone's log with the right
reader and records which format it took in the log's notes; :func:`read_subject` reads the
subject's own track (FIT, GPX, CSV, NMEA) as :class:`~uavcine.sources.flight.Fixes` on UTC when
the file knows it.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.sources.flight import AltRef, Fixes, FlightLog, file_error
from uavcine.sources.mavlink import DATAFLASH_MAGIC, read_dataflash, read_tlog
from uavcine.sources.nmea import looks_like_nmea
from uavcine.sources.readers import read_track
from uavcine.sources.rosbag import BAG_FORMAT, MCAP_MAGIC, SQLITE_MAGIC, is_bag_folder, read_bag
from uavcine.sources.srt import read_srt
from uavcine.sources.ulog import ULOG_MAGIC, read_ulog

__all__ = ["FLIGHT_FORMATS", "detect_format", "read_flight", "read_subject"]

#: What :func:`detect_format` returns, and the reader each needs.
FLIGHT_FORMATS = ("ulog", "dataflash", "tlog", "srt", "nmea", "track", "rosbag2")

_SRT_HINT = re.compile(r"-->|\[latitude|\[longt?itude|GPS\s*\(|focal_len|SrtCnt|FrameCnt")


def detect_format(path: str | Path) -> str:
    """One of :data:`FLIGHT_FORMATS` for the file, from its content (not its name).

    Raises
    ------
    FlightError
        If the file is missing, empty, or of no known format.
    """
    file = Path(path)
    if is_bag_folder(file):
        return "rosbag2"
    if file.is_dir():
        raise file_error(file, "a folder without a rosbag2 metadata.yaml (not a ROS 2 bag)")
    if not file.is_file():
        raise file_error(file, "no such file")
    with file.open("rb") as fh:
        head = fh.read(4096)
    if not head.strip():
        raise file_error(file, "empty file")
    if head.startswith(ULOG_MAGIC):
        return "ulog"
    if head.startswith(DATAFLASH_MAGIC):
        return "dataflash"
    if head.startswith((MCAP_MAGIC, SQLITE_MAGIC)):
        return "rosbag2"
    if len(head) > 9 and head[8] in (0xFE, 0xFD):  # tlog: big-endian us timestamp, then a frame
        t_us = int.from_bytes(head[:8], "big")
        if 946684800e6 < t_us < 4102444800e6:  # between 2000 and 2100
            return "tlog"
    suffix = file.suffix.lower()
    if suffix in (".fit", ".gpx", ".csv"):
        return "track"
    try:
        text = head.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = ""
    if text and looks_like_nmea(file):
        return "nmea"
    if suffix == ".srt" or (text and _SRT_HINT.search(text)):
        return "srt"
    if suffix == ".ulg":
        return "ulog"  # let the reader say what is wrong with it
    if suffix == ".bin":
        return "dataflash"
    if suffix == ".tlog":
        return "tlog"
    raise file_error(
        file,
        "unknown flight log format (expected a PX4 .ulg, ArduPilot .bin, MAVLink .tlog, DJI "
        ".SRT, NMEA, a ROS 2 bag or a FIT/GPX/CSV track)",
    )


def read_flight(
    path: str | Path,
    *,
    camera: str | None = None,
    crop_factor: float | None = None,
    topics: Mapping[str, str] | None = None,
    sensor: Camera = ZENMUSE_Z30,
) -> FlightLog:
    """Read a flight log of any supported format (.ulg, .bin, .tlog, .SRT, NMEA), by content.

    Parameters
    ----------
    path : path
    camera, crop_factor
        For DJI SRT files: see :func:`uavcine.sources.srt.read_srt`.
    topics, sensor
        For ROS 2 bags: the topic of each role, and the camera model whose sensor converts
        CameraInfo's f_x to metres (:func:`uavcine.sources.rosbag.read_bag`).

    Raises
    ------
    FlightError
        Bad input, one line naming the file.
    """
    file = Path(path)
    kind = detect_format(file)
    if topics and kind != "rosbag2":
        raise file_error(file, f"a {kind} file, not a ROS 2 bag: --topic is for bags")
    if kind == "ulog":
        log = read_ulog(file)
    elif kind == "dataflash":
        log = read_dataflash(file)
    elif kind == "tlog":
        log = read_tlog(file)
    elif kind == "srt":
        log = read_srt(file, camera=camera, crop_factor=crop_factor)
    elif kind == "rosbag2":
        log = read_bag(file, topics=topics, camera=sensor)
    else:
        raise file_error(
            file,
            f"a {kind} track, not a drone's flight log: give it as --target, and the drone's "
            "log (.ulg, .bin, .tlog, .SRT, a ROS 2 bag) as FLIGHT",
        )
    how = "by content" if file.suffix.lower() not in _USUAL[log.format] else "by content and name"
    return dataclasses.replace(log, notes=(f"read as {log.format} ({how})", *log.notes))


_USUAL = {
    "PX4 ULog": (".ulg",),
    "ArduPilot DataFlash": (".bin",),
    "MAVLink telemetry log": (".tlog",),
    "DJI SRT": (".srt",),
    BAG_FORMAT: (".db3", ".mcap"),  # a bag folder is known by its metadata.yaml alone
}


def read_subject(path: str | Path) -> tuple[Fixes, bool]:
    """The subject's own track (FIT, GPX, CSV, NMEA) as fixes, and whether its times are UTC.

    All sessions/tracks of the file are joined in time order (the replay splits at gaps). Times
    are Unix seconds when the file knows the date (FIT, GPX, NMEA with RMC), else the file's own
    clock (CSV ``t``, NMEA times of day).

    Raises
    ------
    TrackError, FlightError
        Bad input, one line naming the file.
    """
    file = Path(path)
    raws = read_track(file)
    utc = all(np.isfinite(r.start_unix_s) for r in raws)
    t = np.concatenate([r.time_s + (r.start_unix_s if utc else 0.0) for r in raws])
    lat = np.concatenate([r.lat_deg for r in raws])
    lon = np.concatenate([r.lon_deg for r in raws])
    alt = np.concatenate([r.alt_m for r in raws])
    refs = {r.alt_ref for r in raws}
    und = np.concatenate(
        [r.undulation_m if r.undulation_m is not None else r.alt_m * np.nan for r in raws]
    )
    ref = refs.pop() if len(refs) == 1 else AltRef.UNKNOWN
    fixes = Fixes.clean(t, lat, lon, alt, ref, raws[0].source.split("#")[0], und)
    if fixes is None:  # read_track only returns tracks with fixes
        raise file_error(file, "no fix")
    return fixes, utc

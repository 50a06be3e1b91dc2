"""ArduPilot DataFlash logs (``.bin``) and MAVLink telemetry logs (``.tlog``), through pymavlink.

Read from the log:

* **the drone**: DataFlash ``POS`` (the EKF position: Lat/Lng [deg], Alt AMSL [m]), else ``GPS``
  (with a 3D fix); telemetry ``GLOBAL_POSITION_INT`` (1e-7 deg, mm), else ``GPS_RAW_INT``;
* **the subject**: DataFlash ``FOLL`` (the follow-mode target: Lat/Lon, Alt of a reference
  ArduPilot does not document: ``unknown``), telemetry ``FOLLOW_TARGET`` (1e-7 deg, alt [m]; the
  spec says MSL, but QGroundControl sends the phone's GNSS altitude, an ellipsoidal height: taken
  as ``ellipsoid``, as PX4's ``follow_target``);
* **altitudes**: ``POS``, ``GPS``, ``GLOBAL_POSITION_INT`` and ``GPS_RAW_INT`` are AMSL;
  ``GPS_RAW_INT.alt_ellipsoid`` (MAVLink 2) gives the geoid separation;
* **the mount**: DataFlash ``MNT`` (roll, pitch, yaw [deg], the attitude reached when logged, else
  the demanded one), telemetry ``MOUNT_STATUS`` (``pointing_a/b/c``: pitch, roll, yaw in
  centidegrees); stored as angles [rad] (roll, pitch, yaw);
* **the zoom**: neither format logs the focal length used. A telemetry log may hold what MAVLink
  states instead: ``CAMERA_FOV_STATUS.hfov`` (the horizontal field of view [deg], preferred),
  else ``CAMERA_SETTINGS.zoomLevel`` (percent of the lens's range; NaN: unknown), with
  ``CAMERA_INFORMATION.sensor_size_h`` [mm]; they are kept as ``FlightLog.zoom`` and
  ``sensor_width_m``, and the replay converts them for its camera
  (:mod:`uavcine.sources.camera_zoom`). DataFlash zoom is not read.

Times: a DataFlash log's clock is ``TimeUS`` [us since boot]; UTC from the GPS week and
milliseconds (``GWk``, ``GMS``; GPS time is UTC + 18 s since 2017). A tlog stamps every message
with the ground station's Unix time [us], which is the clock used (``utc_offset_s = 0``).
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import io
import os
import sys
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from uavcine.sources.flight import AltRef, Fixes, FlightLog, Series, file_error, one_line
from uavcine.util.validation import FloatArray

__all__ = ["DATAFLASH_MAGIC", "GPS_EPOCH_UNIX_S", "GPS_UTC_LEAP_S", "read_dataflash", "read_tlog"]

#: Every DataFlash message starts with these two bytes; the first is a FMT message (id 128).
DATAFLASH_MAGIC = b"\xa3\x95\x80"

#: 1980-01-06 00:00 UTC, the start of GPS time, in Unix seconds.
GPS_EPOCH_UNIX_S = 315964800.0

#: GPS time minus UTC [s] (since 2017-01-01; no leap second has been added since).
GPS_UTC_LEAP_S = 18.0

_DF_TYPES = ("POS", "GPS", "FOLL", "MNT")
_TLOG_TYPES = (
    "GLOBAL_POSITION_INT",
    "GPS_RAW_INT",
    "FOLLOW_TARGET",
    "MOUNT_STATUS",
    "CAMERA_FOV_STATUS",
    "CAMERA_SETTINGS",
    "CAMERA_INFORMATION",
)


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Swallow what pymavlink prints on stdout and stderr, its compiled indexer's too.

    The indexer (``dfindexer``) writes with C stdio, past ``sys.stdout``: its buffer is flushed
    into /dev/null while the process's descriptors 1 and 2 point there, before they are put
    back (else it surfaced when the process exited, after our own one-line error).
    """
    sys.stdout.flush()
    sys.stderr.flush()
    _flush_c_stdio()
    saved = (os.dup(1), os.dup(2))
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            yield
    finally:
        _flush_c_stdio()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


def _flush_c_stdio() -> None:
    # No C library to call (not on POSIX): nothing of it is buffered either.
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None).fflush(None)


def read_dataflash(path: str | Path) -> FlightLog:
    """Read an ArduPilot DataFlash ``.bin`` log: ``POS`` (else ``GPS``), ``FOLL``, ``MNT``, UTC.

    Raises
    ------
    FlightError
        If the file is not a DataFlash log or has no drone position.
    """
    # pymavlink's readers are imported here and in read_tlog, not with the module: every
    # command that detects a flight log's format imports this one for its magic numbers.
    from pymavlink import DFReader  # type: ignore[import-untyped]

    file = Path(path)
    with file.open("rb") as fh:
        if fh.read(len(DATAFLASH_MAGIC)) != DATAFLASH_MAGIC:
            raise file_error(file, "not an ArduPilot DataFlash log (no FMT message at the start)")
    rows: dict[str, list[dict[str, Any]]] = {t: [] for t in _DF_TYPES}
    try:
        # pymavlink prints progress on stdout and "unknown msg type ..." on stderr: the error
        # that follows (or the log read) says what matters, in one line.
        with _quiet():
            log = DFReader.DFReader_binary(str(file), zero_time_base=False)
            try:
                for msg in _messages(log, _DF_TYPES):
                    rows[msg.get_type()].append(msg.to_dict())
            finally:
                log.filehandle.close()
    except Exception as exc:
        raise file_error(file, f"DataFlash log unreadable ({one_line(exc)})") from None
    notes = []
    vehicle = _df_fixes(rows["POS"], "Lat", "Lng", "Alt", "POS")
    if vehicle is not None and len(vehicle) >= 2:
        notes.append("drone from POS")
    else:
        gps = [r for r in rows["GPS"] if r.get("Status", 3) >= 3]
        vehicle = _df_fixes(gps, "Lat", "Lng", "Alt", "GPS")
        if vehicle is None or len(vehicle) < 2:
            raise file_error(file, "no drone position (no POS, no GPS with a 3D fix)")
        notes.append("drone from GPS")
    subject = _df_fixes(rows["FOLL"], "Lat", "Lon", "Alt", "FOLL", AltRef.UNKNOWN)
    gimbal = _df_mount(rows["MNT"])
    notes.append("no focal length recorded (DataFlash logs none)")
    return FlightLog(
        path=file,
        format="ArduPilot DataFlash",
        vehicle=vehicle,
        subject=subject,
        gimbal=gimbal,
        utc_offset_s=_df_utc(rows["GPS"]),
        notes=tuple(notes),
    )


def read_tlog(path: str | Path) -> FlightLog:
    """Read a MAVLink ``.tlog``: drone and subject fixes, the mount and the camera's zoom.

    Raises
    ------
    FlightError
        If the file holds no MAVLink message or no drone position.
    """
    from pymavlink import mavutil

    file = Path(path)
    rows: dict[str, list[tuple[float, Any]]] = {t: [] for t in _TLOG_TYPES}
    try:
        with _quiet():
            log = mavutil.mavlogfile(str(file), robust_parsing=True)
            try:
                for msg in _messages(log, _TLOG_TYPES):
                    rows[msg.get_type()].append((float(msg._timestamp), msg))
            finally:
                log.close()
    except Exception as exc:
        raise file_error(file, f"MAVLink telemetry log unreadable ({one_line(exc)})") from None
    notes = []
    vehicle = _tlog_fixes(rows["GLOBAL_POSITION_INT"], "GLOBAL_POSITION_INT", alt_scale=1e-3)
    if vehicle is not None and len(vehicle) >= 2:
        notes.append("drone from GLOBAL_POSITION_INT")
    else:
        gps = [(t, m) for t, m in rows["GPS_RAW_INT"] if m.fix_type >= 3]
        vehicle = _tlog_fixes(gps, "GPS_RAW_INT", alt_scale=1e-3)
        if vehicle is None or len(vehicle) < 2:
            if not any(rows.values()):
                raise file_error(
                    file, "no MAVLink position message (not a telemetry log, or empty)"
                )
            raise file_error(file, "no drone position (no GLOBAL_POSITION_INT, no GPS_RAW_INT fix)")
        notes.append("drone from GPS_RAW_INT")
    subject = _tlog_fixes(
        rows["FOLLOW_TARGET"], "FOLLOW_TARGET", alt_scale=1.0, ref=AltRef.ELLIPSOID
    )
    sep = [
        (t, (m.alt_ellipsoid - m.alt) * 1e-3)
        for t, m in rows["GPS_RAW_INT"]
        if getattr(m, "alt_ellipsoid", 0) and m.fix_type >= 3
    ]
    if sep and vehicle.undulation is None:
        n = float(np.median([v for _, v in sep]))
        vehicle = dataclasses.replace(vehicle, undulation_m=np.full(vehicle.time_s.shape, n))
        notes.append(f"geoid separation {n:.1f} m from GPS_RAW_INT.alt_ellipsoid")
    gimbal = None
    if rows["MOUNT_STATUS"]:
        t = np.array([t for t, _ in rows["MOUNT_STATUS"]])
        ang = np.array(
            [[m.pointing_b, m.pointing_a, m.pointing_c] for _, m in rows["MOUNT_STATUS"]],
            dtype=np.float64,
        )
        gimbal = _angles(t, np.radians(ang / 100.0), "MOUNT_STATUS")
    zoom = _tlog_zoom(rows["CAMERA_FOV_STATUS"], "hfov", "hfov_deg", "CAMERA_FOV_STATUS")
    if zoom is None:
        zoom = _tlog_zoom(rows["CAMERA_SETTINGS"], "zoomLevel", "zoom_pct", "CAMERA_SETTINGS")
    widths = [m.sensor_size_h for _, m in rows["CAMERA_INFORMATION"] if m.sensor_size_h > 0]
    sensor = float(widths[-1]) * 1e-3 if widths else None
    if zoom is None:
        notes.append("no zoom recorded (no CAMERA_FOV_STATUS.hfov, no CAMERA_SETTINGS.zoomLevel)")
    else:
        notes.append(f"zoom from {zoom.source} ({len(zoom.time_s)} messages)")
    return FlightLog(
        path=file,
        format="MAVLink telemetry log",
        vehicle=vehicle,
        subject=subject,
        gimbal=gimbal,
        zoom=zoom,
        sensor_width_m=sensor,
        utc_offset_s=0.0,
        notes=tuple(notes),
    )


def _tlog_zoom(
    rows: list[tuple[float, Any]], field: str, column: str, source: str
) -> Series | None:
    """One field of a camera message as a series, its unknown (NaN) and out-of-range samples
    dropped (hfov in (0, 180) deg, zoomLevel in [0, 100] %)."""
    if not rows:
        return None
    t = np.array([t for t, _ in rows], dtype=np.float64)
    v = np.array([getattr(m, field) for _, m in rows], dtype=np.float64)
    ok = np.isfinite(t) & np.isfinite(v)
    ok &= (v > 0) & (v < 180) if column == "hfov_deg" else (v >= 0) & (v <= 100)
    if not ok.any():
        return None
    order = np.argsort(t[ok], kind="stable")
    return Series(t[ok][order], v[ok][order][:, None], (column,), column.split("_")[-1], source)


def _messages(log: Any, types: Iterable[str]) -> Iterable[Any]:
    wanted = list(types)
    while True:
        msg = log.recv_match(type=wanted)
        if msg is None:
            return
        if msg.get_type() != "BAD_DATA":
            yield msg


def _df_fixes(
    rows: list[dict[str, Any]],
    lat: str,
    lon: str,
    alt: str,
    source: str,
    ref: AltRef = AltRef.AMSL,
) -> Fixes | None:
    if not rows or lat not in rows[0]:
        return None
    t = np.array([r.get("TimeUS", np.nan) for r in rows], dtype=np.float64) * 1e-6
    la = np.array([r.get(lat, np.nan) for r in rows], dtype=np.float64)
    lo = np.array([r.get(lon, np.nan) for r in rows], dtype=np.float64)
    al = np.array([r.get(alt, np.nan) for r in rows], dtype=np.float64)
    if np.nanmax(np.abs(la), initial=0.0) > 90:  # no FMTU multipliers: raw 1e-7 deg, cm
        la, lo, al = la * 1e-7, lo * 1e-7, al * 1e-2
    return Fixes.clean(t, la, lo, al, ref, source)


def _df_utc(gps: list[dict[str, Any]]) -> float | None:
    rows = [r for r in gps if r.get("GWk", 0) > 0 and "TimeUS" in r]
    if not rows:
        return None
    t = np.array([r["TimeUS"] for r in rows], dtype=np.float64) * 1e-6
    week = np.array([r["GWk"] for r in rows], dtype=np.float64)
    ms = np.array([r["GMS"] for r in rows], dtype=np.float64)
    utc = GPS_EPOCH_UNIX_S + week * 604800.0 + ms * 1e-3 - GPS_UTC_LEAP_S
    return float(np.median(utc - t))


def _df_mount(rows: list[dict[str, Any]]) -> Series | None:
    if not rows:
        return None
    names = [("Roll", "Pitch", "Yaw"), ("DesRoll", "DesPitch", "DesYaw")]
    for cols in names:
        if all(c in rows[0] for c in cols):
            t = np.array([r.get("TimeUS", np.nan) for r in rows], dtype=np.float64) * 1e-6
            ang = np.array([[r.get(c, np.nan) for c in cols] for r in rows], dtype=np.float64)
            return _angles(t, np.radians(ang), "MNT")
    return None


def _angles(t: FloatArray, ang: FloatArray, source: str) -> Series | None:
    ok = np.isfinite(t) & np.isfinite(ang).all(axis=1)
    if not ok.any():
        return None
    order = np.argsort(t[ok], kind="stable")
    return Series(t[ok][order], ang[ok][order], ("roll", "pitch", "yaw"), "rad", source)


def _tlog_fixes(
    rows: list[tuple[float, Any]],
    source: str,
    *,
    alt_scale: float,
    ref: AltRef = AltRef.AMSL,
) -> Fixes | None:
    if not rows:
        return None
    t = np.array([t for t, _ in rows], dtype=np.float64)
    ll = np.array([(m.lat, m.lon, m.alt) for _, m in rows], dtype=np.float64)
    return Fixes.clean(t, ll[:, 0] * 1e-7, ll[:, 1] * 1e-7, ll[:, 2] * alt_scale, ref, source)

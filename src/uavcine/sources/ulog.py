"""PX4 ULog flight logs (through pyulog).

Read from the log:

* **the drone**: ``vehicle_global_position`` (lat/lon [deg], alt AMSL [m], and
  ``alt_ellipsoid`` above the WGS84 ellipsoid: their difference is the geoid separation, kept per
  fix); else ``vehicle_gps_position``/``sensor_gps`` (old firmware: lat/lon in 1e-7 deg, alt and
  alt_ellipsoid in mm; new: ``latitude_deg``, ``longitude_deg``, ``altitude_msl_m``,
  ``altitude_ellipsoid_m``); else ``vehicle_local_position`` (x north, y east, z down [m])
  placed on the globe by its reference ``ref_lat``/``ref_lon``/``ref_alt`` (AMSL);
* **the subject**: ``follow_target`` (the ground station's fixes: lat/lon [deg], alt [m] above
  the WGS84 **ellipsoid**: QGroundControl sends the phone's GNSS altitude, which Android and iOS
  give as an ellipsoidal height) and ``follow_target_estimator`` (PX4's estimate of the same:
  ``lat_est``/``lon_est``/``alt_est``, ellipsoidal too);
* **the gimbal**: ``gimbal_device_attitude_status`` (the attitude reached), else
  ``gimbal_manager_set_attitude`` (the setpoint), each a quaternion ``q[0..3]`` (w, x, y, z);
* **the zoom**: PX4 has no uORB topic with the focal length used; ``camera_status`` or
  ``camera_capture`` carry none either, so a ULog replay never judges a recorded zoom.

Times: ULog timestamps are microseconds since boot. UTC comes from the GPS topic's
``time_utc_usec`` (median of ``time_utc_usec - timestamp`` over samples with a UTC time).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from pyulog import ULog  # type: ignore[import-untyped]

from uavcine.sources.flight import (
    AltRef,
    Fixes,
    FlightLog,
    Series,
    file_error,
    one_line,
)
from uavcine.util.validation import FloatArray

__all__ = ["ULOG_MAGIC", "ULOG_TOPICS", "read_ulog"]

#: The first 7 bytes of every ULog file.
ULOG_MAGIC = b"ULog\x01\x12\x35"

#: The topics read (everything else is skipped while parsing, which saves time and memory).
ULOG_TOPICS = (
    "vehicle_global_position",
    "vehicle_gps_position",
    "sensor_gps",
    "vehicle_local_position",
    "follow_target",
    "follow_target_estimator",
    "gimbal_manager_set_attitude",
    "gimbal_device_attitude_status",
)

_US = 1e-6


def read_ulog(path: str | Path) -> FlightLog:
    """Read a PX4 ULog: the drone's position, ``follow_target`` (and its estimate), the gimbal.

    Raises
    ------
    FlightError
        If the file is not a ULog, is damaged before any position, or has no position topic.
    """
    file = Path(path)
    with file.open("rb") as fh:
        head = fh.read(len(ULOG_MAGIC))
    if head != ULOG_MAGIC:
        raise file_error(file, "not a PX4 ULog file (no ULog header)")
    try:
        log = ULog(str(file), list(ULOG_TOPICS))
    except Exception as exc:  # pyulog raises struct, index and its own errors on damage
        raise file_error(file, f"ULog unreadable ({one_line(exc)})") from None
    topics = {}
    for data in log.data_list:
        if data.multi_id == 0 or data.name not in topics:
            topics[data.name] = data.data
    notes = []
    if log.file_corruption:
        notes.append("the file is corrupt in places: pyulog skipped the damaged messages")

    vehicle = _vehicle(file, topics, notes)
    if vehicle.undulation is None and vehicle.alt_ref == AltRef.AMSL:
        for name in ("vehicle_gps_position", "sensor_gps"):
            gps = _gps(topics.get(name), name)
            if gps is not None and gps.undulation is not None:
                sep = np.full(vehicle.time_s.shape, gps.undulation)
                vehicle = dataclasses.replace(vehicle, undulation_m=sep)
                notes.append(f"geoid separation {gps.undulation:.1f} m from {name}")
                break
    utc = _utc_offset(topics)
    subject = _global(
        topics.get("follow_target"), "lat", "lon", "alt", "follow_target", AltRef.ELLIPSOID
    )
    estimate = _global(
        topics.get("follow_target_estimator"),
        "lat_est",
        "lon_est",
        "alt_est",
        "follow_target_estimator",
        AltRef.ELLIPSOID,
    )
    gimbal = None
    for name in ("gimbal_device_attitude_status", "gimbal_manager_set_attitude"):
        gimbal = _quaternion(topics.get(name), name)
        if gimbal is not None:
            notes.append(f"gimbal attitude from {name}")
            break
    notes.append("no focal length recorded (PX4 logs none)")
    return FlightLog(
        path=file,
        format="PX4 ULog",
        vehicle=vehicle,
        subject=subject,
        subject_estimate=estimate,
        gimbal=gimbal,
        utc_offset_s=utc,
        notes=tuple(notes),
    )


def _vehicle(file: Path, topics: dict[str, dict[str, np.ndarray]], notes: list[str]) -> Fixes:
    name = "vehicle_global_position"
    glob = _global(topics.get(name), "lat", "lon", "alt", name)
    if glob is not None and len(glob) >= 2:
        notes.append(f"drone from {name}")
        return glob
    for name in ("vehicle_gps_position", "sensor_gps"):
        gps = _gps(topics.get(name), name)
        if gps is not None and len(gps) >= 2:
            notes.append(f"drone from {name}")
            return gps
    local = _local(topics.get("vehicle_local_position"))
    if local is not None:
        notes.append("drone from vehicle_local_position and its reference ref_lat/ref_lon/ref_alt")
        return local
    raise file_error(
        file,
        "no drone position (none of vehicle_global_position, vehicle_gps_position, sensor_gps, "
        "vehicle_local_position with a reference)",
    )


def _time(d: dict[str, np.ndarray]) -> FloatArray:
    return np.asarray(d["timestamp"], dtype=np.float64) * _US


def _global(
    d: dict[str, np.ndarray] | None,
    lat: str,
    lon: str,
    alt: str,
    source: str,
    ref: AltRef = AltRef.AMSL,
) -> Fixes | None:
    if d is None or lat not in d or lon not in d:
        return None
    a = d[alt] if alt in d else np.full(d[lat].shape, np.nan)
    und = _undulation(d, "alt_ellipsoid", alt, 1.0) if ref == AltRef.AMSL else None
    return Fixes.clean(_time(d), d[lat], d[lon], a, ref, source, und)


def _undulation(
    d: dict[str, np.ndarray], ellipsoid: str, amsl: str, scale: float
) -> FloatArray | None:
    """Ellipsoidal minus AMSL height per sample [m] where the topic logs both (0/0 before a
    fix is not a separation)."""
    if ellipsoid not in d or amsl not in d:
        return None
    e = np.asarray(d[ellipsoid], dtype=np.float64) * scale
    m = np.asarray(d[amsl], dtype=np.float64) * scale
    return np.where((e != 0) | (m != 0), e - m, np.nan)


def _gps(d: dict[str, np.ndarray] | None, source: str) -> Fixes | None:
    if d is None:
        return None
    if "latitude_deg" in d:
        alt = d.get("altitude_msl_m", np.full(d["latitude_deg"].shape, np.nan))
        und = _undulation(d, "altitude_ellipsoid_m", "altitude_msl_m", 1.0)
        return Fixes.clean(
            _time(d), d["latitude_deg"], d["longitude_deg"], alt, AltRef.AMSL, source, und
        )
    if "lat" in d:  # older firmware: integers in 1e-7 deg and mm
        lat = np.asarray(d["lat"], dtype=np.float64) * 1e-7
        lon = np.asarray(d["lon"], dtype=np.float64) * 1e-7
        alt = np.asarray(d["alt"], dtype=np.float64) * 1e-3 if "alt" in d else lat * np.nan
        fix = d.get("fix_type")
        ok = np.ones(lat.shape, bool) if fix is None else np.asarray(fix) >= 2
        und = _undulation(d, "alt_ellipsoid", "alt", 1e-3)
        return Fixes.clean(
            _time(d)[ok],
            lat[ok],
            lon[ok],
            alt[ok],
            AltRef.AMSL,
            source,
            None if und is None else und[ok],
        )
    return None


def _local(d: dict[str, np.ndarray] | None) -> Fixes | None:
    if d is None or not {"x", "y", "z", "ref_lat", "ref_lon"} <= d.keys():
        return None
    import pymap3d

    ok = np.isfinite(d["x"]) & np.isfinite(d["y"]) & (d["ref_lat"] != 0) & (d["ref_lon"] != 0)
    if "xy_global" in d:
        ok &= d["xy_global"].astype(bool)
    if not ok.any():
        return None
    ref_alt = d["ref_alt"][ok] if "ref_alt" in d else np.zeros(int(ok.sum()))
    z = np.where(np.isfinite(d["z"][ok]), d["z"][ok], 0.0)
    # Each sample with its own reference: PX4 moves the reference on an estimator reset.
    lat, lon, alt = pymap3d.ned2geodetic(
        d["x"][ok], d["y"][ok], z, d["ref_lat"][ok], d["ref_lon"][ok], ref_alt, deg=True
    )
    return Fixes.clean(
        _time(d)[ok],
        lat,
        lon,
        alt,
        AltRef.AMSL if "ref_alt" in d else AltRef.TAKEOFF,
        "vehicle_local_position",
    )


def _utc_offset(topics: dict[str, dict[str, np.ndarray]]) -> float | None:
    for name in ("vehicle_gps_position", "sensor_gps"):
        d = topics.get(name)
        if d is None or "time_utc_usec" not in d:
            continue
        utc = np.asarray(d["time_utc_usec"], dtype=np.float64)
        ok = utc > 1e15  # after 2001: a real UTC time, not 0 before the first fix
        if ok.any():
            return float(np.median(utc[ok] * _US - _time(d)[ok]))
    return None


def _quaternion(d: dict[str, np.ndarray] | None, source: str) -> Series | None:
    if d is None or not all(f"q[{i}]" in d for i in range(4)):
        return None
    q = np.column_stack([d[f"q[{i}]"] for i in range(4)]).astype(np.float64)
    ok = np.isfinite(q).all(axis=1) & (np.linalg.norm(q, axis=1) > 0.5)
    if not ok.any():
        return None
    return Series(_time(d)[ok], q[ok], ("qw", "qx", "qy", "qz"), "1", source)

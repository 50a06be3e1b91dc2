"""Tests of the flight-log readers (uavcine.sources.ulog, .mavlink, .nmea, .detect) on the shipped
samples (tests/data/flightlogs, tests/data/nmea; SOURCES.md there) and on ULog and tlog files the
tests write themselves with follow-target topics (tests/flightlog_writers.py)."""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from flightlog_writers import write_dataflash, write_tlog, write_ulog
from uavcine.sources.detect import detect_format, read_flight, read_subject
from uavcine.sources.flight import FlightError, missing_subject
from uavcine.sources.readers import TrackError, TrackWarning, read_track
from uavcine.sources.tracks import load_trajectories
from uavcine.sources.ulog import read_ulog

DATA = Path(__file__).parent / "data"
PX4 = DATA / "flightlogs" / "px4"
NMEA = DATA / "nmea" / "gps.log"

LAT0, LON0 = 47.3977, 8.5456


def follow_ulog(path: Path, *, with_target: bool = True, seconds: float = 20.0) -> None:
    t = np.arange(0, seconds, 0.1)
    us = (t * 1e6 + 1e6).astype(np.int64)
    north = 3.0 * t  # the subject walks north at 3 m/s; the drone 15 m behind, 10 m up
    dlat = north / 111_195.0
    pos = [("uint64_t", "timestamp"), ("double", "lat"), ("double", "lon"), ("float", "alt")]
    topics = {
        "vehicle_global_position": (
            pos,
            np.column_stack([us, LAT0 + dlat - 15 / 111_195.0, LON0 + 0 * t, 510.0 + 0 * t]),
        ),
        "vehicle_gps_position": (
            [
                ("uint64_t", "timestamp"),
                ("uint64_t", "time_utc_usec"),
                ("int32_t", "lat"),
                ("int32_t", "lon"),
                ("int32_t", "alt"),
                ("uint8_t", "fix_type"),
            ],
            np.column_stack(
                [
                    us,
                    us + 1_700_000_000_000_000,
                    (LAT0 + dlat) * 1e7,
                    LON0 * 1e7 + 0 * t,
                    510_000 + 0 * t,
                    3 + 0 * t,
                ]
            ),
        ),
        "gimbal_device_attitude_status": (
            [
                ("uint64_t", "timestamp"),
                ("float", "q[0]"),
                ("float", "q[1]"),
                ("float", "q[2]"),
                ("float", "q[3]"),
            ],
            np.column_stack([us, 1 + 0 * t, 0 * t, 0 * t, 0 * t]),
        ),
    }
    if with_target:
        topics["follow_target"] = (
            pos,
            np.column_stack([us, LAT0 + dlat, LON0 + 0 * t, 500 + 0 * t]),
        )
        topics["follow_target_estimator"] = (
            [
                ("uint64_t", "timestamp"),
                ("double", "lat_est"),
                ("double", "lon_est"),
                ("float", "alt_est"),
            ],
            np.column_stack([us, LAT0 + dlat, LON0 + 0 * t, 500 + 0 * t]),
        )
    write_ulog(path, topics)


def test_written_ulog_with_follow_target(tmp_path: Path) -> None:
    path = tmp_path / "follow.ulg"
    follow_ulog(path)
    log = read_flight(path)
    assert log.format == "PX4 ULog" and log.notes[0] == "read as PX4 ULog (by content and name)"
    assert log.vehicle.source == "vehicle_global_position" and len(log.vehicle) == 200
    assert log.subject is not None and log.subject.source == "follow_target"
    assert log.subject_estimate is not None and len(log.subject_estimate) == 200
    assert log.gimbal is not None and log.gimbal.source == "gimbal_device_attitude_status"
    assert log.utc_offset_s == pytest.approx(1.7e9)
    np.testing.assert_allclose(log.subject.lat_deg[-1] - log.vehicle.lat_deg[-1], 15 / 111_195.0)
    assert log.focal_m is None


def test_written_ulog_without_follow_target_names_the_option(tmp_path: Path) -> None:
    path = tmp_path / "nofollow.ulg"
    follow_ulog(path, with_target=False)
    log = read_ulog(path)
    assert log.subject is None
    msg = str(missing_subject(log))
    assert msg == f"{path} has no follow_target topic: give the subject's track with --target TRACK"


def test_shipped_ulogs() -> None:
    small = read_flight(PX4 / "sample_log_small.ulg")
    assert small.vehicle.source == "vehicle_gps_position" and len(small.vehicle) == 32
    assert small.utc_offset_s is not None and small.utc_offset_s > 1.6e9  # April 2021
    assert abs(small.vehicle.lat_deg[0] - 63.417) < 1e-3  # integer 1e-7 degrees scaled
    events = read_flight(PX4 / "sample_px4_events.ulg")
    assert events.vehicle.source == "vehicle_global_position" and len(events.vehicle) == 109
    assert events.subject is None and events.gimbal is None
    with pytest.raises(FlightError, match="no drone position") as exc:
        read_flight(PX4 / "sample_appended_multiple.ulg")  # local position without a reference
    assert str(exc.value).startswith(str(PX4 / "sample_appended_multiple.ulg"))


@pytest.mark.parametrize(
    ("content", "match"),
    [
        (b"", "empty file"),
        (b"ULog\x01\x12\x35\x01" + bytes(8) + b"\x07\x00F", "no drone position|unreadable"),
        (bytes(range(256)) * 8, "not a PX4 ULog file"),
    ],
)
def test_bad_flight_files(tmp_path: Path, content: bytes, match: str) -> None:
    path = tmp_path / "bad.ulg"
    path.write_bytes(content)
    with pytest.raises(FlightError, match=match) as exc:
        read_flight(path)
    assert "\n" not in str(exc.value) and str(exc.value).startswith(str(path))


def test_random_bytes_without_a_telling_name(tmp_path: Path) -> None:
    path = tmp_path / "noise.dat"
    path.write_bytes(bytes(range(3, 256)) * 8)
    with pytest.raises(FlightError, match="unknown flight log format"):
        read_flight(path)


def test_truncated_ulog(tmp_path: Path) -> None:
    full = tmp_path / "full.ulg"
    follow_ulog(full)
    data = full.read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(data[:300])  # the definitions, no data
    with pytest.raises(FlightError) as exc:
        read_flight(cut)
    assert str(exc.value).startswith(str(cut)) and "\n" not in str(exc.value)
    # Cut in the data section (a battery pulled mid-flight): the fixes logged before the cut.
    cut.write_bytes(data[: len(data) // 2])
    log = read_flight(cut)
    assert 50 < len(log.vehicle) < 200 and log.subject is not None


def tlog_messages(with_target: bool = True) -> list[tuple[float, object]]:
    t0 = 1_700_000_000.0
    out: list[tuple[float, object]] = []
    for k in range(100):
        t = k * 0.2
        lat = LAT0 + 3.0 * t / 111_195.0
        out.append(
            (
                t0 + t,
                mav.MAVLink_global_position_int_message(
                    int(t * 1000),
                    int((lat - 15 / 111_195.0) * 1e7),
                    int(LON0 * 1e7),
                    510_000,
                    10_000,
                    300,
                    0,
                    0,
                    0,
                ),
            )
        )
        if with_target:
            out.append(
                (
                    t0 + t + 0.01,
                    mav.MAVLink_follow_target_message(
                        int(t * 1000),
                        1,
                        int(lat * 1e7),
                        int(LON0 * 1e7),
                        500.0,
                        [3.0, 0, 0],
                        [0, 0, 0],
                        [1, 0, 0, 0],
                        [0, 0, 0],
                        [0, 0, 0],
                        0,
                    ),
                )
            )
        out.append((t0 + t + 0.02, mav.MAVLink_mount_status_message(1, 1, -4500, 0, 9000)))
    return out


def test_written_tlog_with_follow_target(tmp_path: Path) -> None:
    path = tmp_path / "flight.tlog"
    write_tlog(path, tlog_messages())
    assert detect_format(path) == "tlog"
    log = read_flight(path)
    assert log.format == "MAVLink telemetry log" and log.utc_offset_s == 0.0
    assert len(log.vehicle) == 100 and log.vehicle.source == "GLOBAL_POSITION_INT"
    assert log.subject is not None and len(log.subject) == 100
    assert log.vehicle.alt_m[0] == pytest.approx(510.0) and log.subject.alt_m[0] == 500.0
    assert log.gimbal is not None
    np.testing.assert_allclose(log.gimbal.values[0], np.radians([0.0, -45.0, 90.0]))
    # Recognised by content under another name.
    other = tmp_path / "flight.dat"
    shutil.copy(path, other)
    assert read_flight(other).notes[0] == "read as MAVLink telemetry log (by content)"


def test_tlog_without_target_and_without_position(tmp_path: Path) -> None:
    path = tmp_path / "notarget.tlog"
    write_tlog(path, tlog_messages(with_target=False))
    log = read_flight(path)
    assert "no FOLLOW_TARGET topic" in str(missing_subject(log))
    empty = tmp_path / "mount.tlog"
    write_tlog(
        empty, [m for m in tlog_messages() if isinstance(m[1], mav.MAVLink_mount_status_message)]
    )
    with pytest.raises(FlightError, match="no drone position"):
        read_flight(empty)


def test_nmea_log_read_as_track_by_suffix_and_content(tmp_path: Path) -> None:
    (raw,) = read_track(NMEA)
    assert len(raw) == 1202 and raw.duration_s == 1201.0
    assert raw.start_unix_s == 1396515251.0  # 2014-04-03 08:54:11 UTC (RMC date 030414)
    assert raw.alt_m[0] == 16.0
    other = tmp_path / "receiver.dat"
    shutil.copy(NMEA, other)
    (again,) = read_track(other)
    assert len(again) == 1202
    fixes, utc = read_subject(NMEA)
    assert utc and fixes.time_s[0] == 1396515251.0


def test_nmea_bad_checksums_and_no_date(tmp_path: Path) -> None:
    lines = NMEA.read_text().splitlines()
    broken = [
        ln[:-2] + "00" if ln.startswith("$GPGGA") and i % 40 == 0 else ln
        for i, ln in enumerate(lines)
    ]
    path = tmp_path / "bad.nmea"
    path.write_text("\n".join(broken))
    with pytest.warns(TrackWarning, match=r"skipped \d+ NMEA sentences with a bad checksum"):
        (raw,) = read_track(path)
    assert len(raw) == 1202  # the RMC of the same epoch still gives the fix
    nodate = tmp_path / "nodate.txt"
    nodate.write_text("\n".join(ln for ln in lines if not ln.startswith("$GPRMC")))
    with pytest.warns(TrackWarning, match="no RMC sentence with a date"):
        (raw,) = read_track(nodate)
    assert np.isnan(raw.start_unix_s) and len(raw) == 1202
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TrackWarning)
        fixes, utc = read_subject(nodate)
    assert not utc and fixes.time_s[0] == 0.0  # the file's own clock


def test_nmea_bad_input(tmp_path: Path) -> None:
    text = tmp_path / "notes.txt"
    text.write_text("hello\nworld\n")
    with pytest.raises(TrackError, match="no NMEA 0183 sentence") as exc:
        read_track(text)
    assert str(exc.value).startswith(str(text))
    binary = tmp_path / "noise.log"
    binary.write_bytes(bytes(range(256)))
    with pytest.raises(TrackError, match="not an NMEA text log"):
        read_track(binary)


def test_max_gap_keeps_sparse_recording_in_one_piece(tmp_path: Path) -> None:
    # A track logged every 6 s (Garmin smart recording): cut at every step by the 5 s default.
    t = np.arange(0, 600, 6.0)
    lat = LAT0 + 4.0 * t / 111_195.0
    path = tmp_path / "smart.csv"
    path.write_text(
        "t,lat,lon\n" + "".join(f"{a},{b},{LON0}\n" for a, b in zip(t, lat, strict=True))
    )
    with pytest.raises(TrackError, match="no usable segment"):
        load_trajectories(path)
    (traj,) = load_trajectories(path, max_gap_s=10.0)
    assert traj.duration == pytest.approx(594.0)


def _dataflash(path: Path, with_target: bool = True) -> None:
    t = np.arange(0, 20, 0.2)
    us = t * 1e6 + 5e6
    lat = LAT0 + 3.0 * t / 111_195.0
    # GPS week 2300, ms of week from 100 000 s: UTC = GPS epoch + week + ms - 18 s.
    gms = 100_000_000 + t * 1000
    messages = {
        "GPS": (
            "QBIHLLf",
            "TimeUS,Status,GMS,GWk,Lat,Lng,Alt",
            np.column_stack(
                [us, 3 + 0 * t, gms, 2300 + 0 * t, lat - 15 / 111_195.0, LON0 + 0 * t, 510 + 0 * t]
            ),
        ),
        "POS": (
            "QLLf",
            "TimeUS,Lat,Lng,Alt",
            np.column_stack([us, lat - 15 / 111_195.0, LON0 + 0 * t, 510 + 0 * t]),
        ),
        "MNT": ("Qfff", "TimeUS,Roll,Pitch,Yaw", np.column_stack([us, 0 * t, -30 + 0 * t, 0 * t])),
    }
    if with_target:
        messages["FOLL"] = (
            "QLLf",
            "TimeUS,Lat,Lon,Alt",
            np.column_stack([us, lat, LON0 + 0 * t, 500 + 0 * t]),
        )
    write_dataflash(path, messages)


def test_written_dataflash_with_follow_target(tmp_path: Path) -> None:
    path = tmp_path / "00000042.BIN"
    _dataflash(path)
    assert detect_format(path) == "dataflash"
    log = read_flight(path)
    assert log.format == "ArduPilot DataFlash" and log.vehicle.source == "POS"
    assert len(log.vehicle) == 100 and log.subject is not None and len(log.subject) == 100
    np.testing.assert_allclose(log.subject.lat_deg - log.vehicle.lat_deg, 15 / 111_195.0, atol=2e-7)
    assert log.gimbal is not None
    np.testing.assert_allclose(log.gimbal.values[0], np.radians([0, -30, 0]), atol=1e-7)
    expected = 315964800 + 2300 * 604800 + 100_000 - 18 - 5.0  # at TimeUS = 0
    assert log.utc_offset_s == pytest.approx(expected, abs=1e-3)
    alone = tmp_path / "alone.bin"
    _dataflash(alone, with_target=False)
    assert "has no FOLL topic" in str(missing_subject(read_flight(alone)))
    cut = tmp_path / "cut.bin"
    cut.write_bytes(path.read_bytes()[:400])  # the formats only
    with pytest.raises(FlightError, match="no drone position") as exc:
        read_flight(cut)
    assert str(exc.value).startswith(str(cut))


def test_csv_subject_clock(tmp_path: Path) -> None:
    own = tmp_path / "own.csv"
    own.write_text("t,lat,lon\n" + "".join(f"{k},{LAT0 + k * 1e-5},{LON0}\n" for k in range(10)))
    fixes, utc = read_subject(own)
    assert not utc and fixes.time_s[0] == 0.0
    unix = tmp_path / "unix.csv"
    unix.write_text(
        "t,lat,lon\n" + "".join(f"{1.7e9 + k},{LAT0 + k * 1e-5},{LON0}\n" for k in range(10))
    )
    fixes, utc = read_subject(unix)
    assert utc and fixes.time_s[0] == 1.7e9


def test_nmea_gll_and_midnight(tmp_path: Path) -> None:
    import pynmea2

    lines = [
        str(
            pynmea2.RMC(
                "GN",
                "RMC",
                (
                    "235958.00",
                    "A",
                    "4723.8620",
                    "N",
                    "00832.7360",
                    "E",
                    "1.0",
                    "0.0",
                    "311223",
                    "",
                    "",
                    "A",
                ),
            )
        )
    ]
    for k, hhmmss in enumerate(["235958.00", "235959.00", "000000.00", "000001.00", "000002.00"]):
        lat = f"{4723.8620 + k * 0.001:.4f}"
        lines.append(str(pynmea2.GLL("GN", "GLL", (lat, "N", "00832.7360", "E", hhmmss, "A", "A"))))
    path = tmp_path / "gll.nmea"
    path.write_text("\n".join(lines) + "\n")
    (raw,) = read_track(path)
    # 2023-12-31 23:59:58 UTC, then across midnight into 2024-01-01: strictly increasing times.
    assert raw.start_unix_s == 1704067198.0
    np.testing.assert_array_equal(raw.time_s, [0.0, 1.0, 2.0, 3.0, 4.0])
    assert raw.lat_deg[1] == pytest.approx(47 + 23.8630 / 60)

"""Altitude references in every reader and in the replay (issue 18, item 1), and intervals that
never cross frames that were not replayed (item 4).

The Follow-Me ULog below reproduces the real failure: the drone's ``vehicle_global_position.alt``
is AMSL (``alt_ellipsoid`` 46 m higher, the geoid separation), the phone's ``follow_target.alt``
is ellipsoidal, the gimbal looks down. The replay is checked against a few lines of independent
parsing of the same bytes (:func:`_raw_ulog`: the ULog format by hand, no pyulog, no pymap3d).
"""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest

from flightlog_writers import write_ulog
from uavcine.cli.app import main
from uavcine.postflight.replay import replay
from uavcine.postflight.replay_altitude import SubjectAltitude, common_frame
from uavcine.postflight.replay_output import runs, summary
from uavcine.sources.altref import AltRef
from uavcine.sources.detect import read_flight, read_subject
from uavcine.sources.flight import Fixes, FlightLog

DATA = Path(__file__).parent / "data"
LAT0, LON0 = 47.3977, 8.5456
HOME_AMSL = 480.0
GEOID_N = 46.0  # ellipsoidal minus AMSL height at the site [m]
DRONE_UP = 8.0  # the drone flies 8 m over home
BEHIND = 10.0  # 10 m south of the subject
PHONE_UP = 1.0  # the phone 1 m above the ground
CLIMB_S = 3.0  # the drone climbs from home to DRONE_UP in the first 3 s
PITCH_DEG = -math.degrees(math.atan2(DRONE_UP - PHONE_UP, BEHIND))  # the gimbal on the subject


def follow_me_ulog(path: Path, seconds: float = 40.0, pitch_deg: float = PITCH_DEG) -> None:
    """A PX4 Follow-Me log: the subject walks north at 2 m/s, the drone follows, its gimbal
    pitched ``pitch_deg`` (default: on the subject)."""
    t = np.arange(0, seconds, 0.1)
    us = (t * 1e6 + 5e6).astype(np.int64)
    dlat = 2.0 * t / 111_195.0
    pos = [("uint64_t", "timestamp"), ("double", "lat"), ("double", "lon"), ("float", "alt")]
    drone_alt = HOME_AMSL + DRONE_UP * np.minimum(t / CLIMB_S, 1.0)
    half = math.radians(pitch_deg) / 2
    topics = {
        "vehicle_global_position": (
            [*pos, ("float", "alt_ellipsoid")],
            np.column_stack(
                [us, LAT0 + dlat - BEHIND / 111_195.0, LON0 + 0 * t, drone_alt, drone_alt + GEOID_N]
            ),
        ),
        "follow_target": (
            pos,
            np.column_stack(
                [us, LAT0 + dlat, LON0 + 0 * t, HOME_AMSL + GEOID_N + PHONE_UP + 0 * t]
            ),
        ),
        "gimbal_device_attitude_status": (
            [("uint64_t", "timestamp"), *[("float", f"q[{i}]") for i in range(4)]],
            np.column_stack([us, math.cos(half) + 0 * t, 0 * t, math.sin(half) + 0 * t, 0 * t]),
        ),
    }
    write_ulog(path, topics)


def _raw_ulog(path: Path) -> dict[str, dict[str, np.ndarray]]:
    """Every topic's fields as arrays, parsed from the ULog bytes by hand (formats F, adds A,
    data D; the header is 16 bytes)."""
    buf = path.read_bytes()
    codes = {"uint64_t": "Q", "double": "d", "float": "f", "uint8_t": "B", "int32_t": "i"}
    formats: dict[str, list[tuple[str, str]]] = {}
    ids: dict[int, str] = {}
    rows: dict[str, list[tuple[float, ...]]] = {}
    i = 16
    while i < len(buf):
        size, kind = struct.unpack_from("<HB", buf, i)
        body = buf[i + 3 : i + 3 + size]
        i += 3 + size
        if kind == ord("F"):
            name, spec = body.decode().split(":")
            formats[name] = [tuple(f.split()) for f in spec.split(";") if f]  # type: ignore[misc]
        elif kind == ord("A"):
            ids[struct.unpack_from("<H", body, 1)[0]] = body[3:].decode()
        elif kind == ord("D"):
            name = ids[struct.unpack_from("<H", body)[0]]
            fmt = "<" + "".join(codes[c] for c, _ in formats[name])
            rows.setdefault(name, []).append(struct.unpack_from(fmt, body, 2))
    return {
        n: {
            f: np.array(col, dtype=float)
            for (_, f), col in zip(formats[n], zip(*r, strict=True), strict=True)
        }
        for n, r in rows.items()
    }


def _independent_distance(path: Path) -> float:
    """Median drone-to-subject distance [m] from the raw bytes: a flat-earth ENU (the site's
    radius of curvature), the subject's ellipsoidal height minus the drone's own
    alt_ellipsoid - alt, both on the same microsecond clock."""
    raw = _raw_ulog(path)
    d, s = raw["vehicle_global_position"], raw["follow_target"]
    assert (d["timestamp"] == s["timestamp"]).all()  # one clock: no alignment to do by hand
    n_sep = np.median(d["alt_ellipsoid"] - d["alt"])
    r = 6_371_000.0
    north = np.radians(s["lat"] - d["lat"]) * r
    east = np.radians(s["lon"] - d["lon"]) * r * np.cos(np.radians(d["lat"]))
    up = (s["alt"] - n_sep) - d["alt"]
    return float(np.median(np.sqrt(north**2 + east**2 + up**2)))


def test_follow_me_ulog_readers_tag_each_reference(tmp_path: Path) -> None:
    path = tmp_path / "follow.ulg"
    follow_me_ulog(path)
    log = read_flight(path)
    assert log.vehicle.alt_ref == AltRef.AMSL and log.vehicle.undulation == pytest.approx(GEOID_N)
    assert log.subject is not None and log.subject.alt_ref == AltRef.ELLIPSOID


def test_follow_me_replay_matches_an_independent_parse(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "follow.ulg"
    follow_me_ulog(path)
    expected = _independent_distance(path)
    assert expected == pytest.approx(math.hypot(BEHIND, DRONE_UP - PHONE_UP), abs=0.05)
    main(["replay", str(path), "--out", str(tmp_path / "out"), "--no-report", "--json", "-"])
    s = json.loads(capsys.readouterr().out)
    assert s["distance_m"]["median"] == pytest.approx(expected, abs=0.1)
    assert any("N = 46.00 m recorded in vehicle_global_position" in n for n in s["notes"])
    assert any("--subject-altitude gnss" in n for n in s["notes"])
    # Taken as one reference (the old reading) the subject floats 39 m above the drone.
    log = read_flight(path)
    assert log.subject is not None
    same = log.subject.with_altitude(log.subject.alt_m, AltRef.AMSL)
    wrong = replay(log, same).timeline["distance_m"]
    assert np.median(wrong) == pytest.approx(math.hypot(BEHIND, GEOID_N + PHONE_UP - 8), abs=0.2)


@pytest.mark.parametrize(
    ("choice", "rel"),
    [
        ("gnss", PHONE_UP - DRONE_UP),
        ("ground", -DRONE_UP),
        ("offset -47", -54.0),
        ("offset:2", -5.0),
    ],
)
def test_subject_altitude_choice(tmp_path: Path, choice: str, rel: float) -> None:
    # gnss: the phone's ellipsoidal height brought to AMSL (1 m above home); ground: home, the
    # drone's lowest altitude (where it took off); offset: the GNSS plus M.
    path = tmp_path / "follow.ulg"
    follow_me_ulog(path)
    log = read_flight(path)
    assert log.subject is not None
    chosen = SubjectAltitude.parse(choice)
    frame = common_frame(log.vehicle, log.subject, 5.0, chosen)
    cruise = log.vehicle.time_s > 5.0 + CLIMB_S
    up = frame.subject_enu[cruise, 2] - frame.drone_enu[cruise, 2]
    np.testing.assert_allclose(up, rel, atol=0.05)
    assert any(f"--subject-altitude {chosen.describe()}" in n for n in frame.notes)


@pytest.mark.parametrize("bad", ["sky", "offset", "offset x", "offset nan", "offset 1e308"])
def test_subject_altitude_bad_value_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], bad: str
) -> None:
    path = tmp_path / "follow.ulg"
    follow_me_ulog(path, seconds=5)
    with pytest.raises(SystemExit) as exc:
        main(["replay", str(path), "--subject-altitude", bad, "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--subject-altitude" in err
    assert not (tmp_path / "o").exists()


def test_no_geoid_separation_is_a_named_assumption() -> None:
    t = np.arange(0, 20, 0.1)
    lat = LAT0 + 2 * t / 111_195.0
    drone = Fixes(t, lat - 1e-4, LON0 + 0 * t, 500 + 0 * t, "amsl", "GLOBAL_POSITION_INT")
    sub = Fixes(t, lat, LON0 + 0 * t, 540 + 0 * t, "ellipsoid", "FOLLOW_TARGET")
    frame = common_frame(drone, sub, 0.0)
    assert any("assumed 0 m" in n and "--subject-altitude" in n for n in frame.notes)
    csv = Fixes(t, lat, LON0 + 0 * t, 490 + 0 * t, "unknown", "track.csv")
    assert any("taken as AMSL (assumed" in n for n in common_frame(drone, csv, 0.0).notes)


def test_nmea_gga_geoid_separation_per_fix() -> None:
    fixes, utc = read_subject(DATA / "nmea" / "gps.log")
    assert utc and fixes.alt_ref == AltRef.AMSL
    # The file's GGA sentences: altitude 16.0 M, geoid separation 47.0 M.
    assert fixes.undulation_m is not None and fixes.undulation == pytest.approx(47.0)


def test_track_formats_tag_their_reference(tmp_path: Path) -> None:
    gpx, _ = read_subject(DATA / "bolt-excerpt.gpx")
    csv, _ = read_subject(DATA / "bolt-excerpt.csv")
    assert gpx.alt_ref == AltRef.AMSL and csv.alt_ref == AltRef.UNKNOWN


def _log(t: np.ndarray) -> tuple[FlightLog, Fixes]:
    north = 4.0 * t
    lat = LAT0 + north / 111_195.0
    sub = Fixes(t, lat, LON0 + 0 * t, 500 + 0 * t, "amsl", "follow_target")
    drone = Fixes(t, lat - 15 / 111_195.0, LON0 + 0 * t, 510 + 0 * t, "amsl", "vgp")
    return FlightLog(Path("two.ulg"), "PX4 ULog", drone, subject=sub, utc_offset_s=1.7e9), sub


def test_two_runs_20_s_apart_are_two_intervals() -> None:
    t = np.concatenate([np.arange(0, 30, 0.1), np.arange(50, 80, 0.1)])
    log, sub = _log(t)
    rep = replay(log, sub)
    assert len(rep.stretches) == 2
    s = summary(rep)
    for shot in s["shots"]:
        if shot["feasible_frames"] == len(rep.timeline["t_s"]):  # feasible throughout
            assert len(shot["intervals"]) == 2
            assert shot["intervals"][0]["end_s"] < 30 < 50 < shot["intervals"][1]["start_s"]
    assert any(x["feasible_frames"] == len(rep.timeline["t_s"]) for x in s["shots"])
    # Over-limit intervals use the same runs: two rows adjacent in the timeline, 20 s apart.
    tl = np.array([0.0, 0.1, 0.2, 20.2, 20.3])
    assert runs(tl, np.ones(5, bool), 10.0, 0.5) == [(0, 2), (3, 4)]

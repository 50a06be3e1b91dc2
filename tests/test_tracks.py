"""Tests of uavcine.sources.tracks / uavcine.sources.readers on the real recorded tracks shipped
with the package.

The facts checked (fix counts, durations, speeds, sessions) are those of
src/uavcine/data/tracks/SOURCES.md and tests/data/README.md.
"""

from __future__ import annotations

import datetime as dt
import math
import shutil
import warnings
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from garmin_fit_sdk import Encoder, Profile

from uavcine.model.trajectory import Trajectory
from uavcine.sources.tracks import (
    RawTrack,
    TrackError,
    TrackWarning,
    data_path,
    find_glitches,
    load_trajectories,
    read_track,
    resample,
    shipped_tracks,
    split_segments,
    to_enu,
)

DATA = Path(__file__).parent / "data"
EDGE = "Edge810-Vector-2013-08-16-15-35-10.fit"
BOLT = "elemnt-bolt-no-application-id-inside-developer-data-id.fit"
NICK = "nick.fit"
RUN = "developer-types-sample.fit"
MULTISPORT = DATA / "activity-large-fenxi2-multisport.fit"
#: nick.fit as python-fitparse ships it: cut inside its last record (the package ships a clean cut).
CUT_NICK = DATA / "cut" / NICK
FPS = 30.0


@cache
def _read(path: Path) -> tuple[list[RawTrack], tuple[str, ...]]:
    """Tracks of a file and the messages of the warnings raised while reading it (cached)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tracks = read_track(path)
    return tracks, tuple(str(w.message) for w in caught if issubclass(w.category, TrackWarning))


def _track(name: str | Path, index: int = 0) -> RawTrack:
    path = name if isinstance(name, Path) else data_path(name)
    return _read(path)[0][index]


def _step_speeds(raw: RawTrack) -> np.ndarray:
    enu = to_enu(raw)
    return np.hypot(*np.diff(enu[:, :2], axis=0).T) / np.diff(raw.time_s)


@cache
def _edge_segment() -> tuple[np.ndarray, np.ndarray, np.ndarray, Trajectory]:
    """Edge810's longest segment: fix indices (M,), times (M,) [s] from the segment start, ENU
    fixes (M, 3) [m], and its trajectory at FPS."""
    raw = _track(EDGE)
    enu = to_enu(raw)
    idx = max(split_segments(raw.time_s, enu), key=len)
    t = raw.time_s[idx] - raw.time_s[idx[0]]
    return idx, t, enu[idx], resample(t, enu[idx], FPS)


def _assert_names_file(exc: pytest.ExceptionInfo[TrackError], name: str) -> None:
    message = str(exc.value)
    assert name in message
    assert "\n" not in message
    assert isinstance(exc.value, ValueError)


# --- reading the shipped files ---------------------------------------------------------------


def test_shipped_tracks_are_the_four_fit_files() -> None:
    assert [p.name for p in shipped_tracks()] == sorted([EDGE, BOLT, NICK, RUN])
    assert all(p.is_file() for p in shipped_tracks())
    with pytest.raises(TrackError, match=r"no-such\.fit"):
        data_path("no-such.fit")


@pytest.mark.parametrize(
    ("name", "fixes", "minutes", "sport"),
    [
        (EDGE, 4700, 78.3, "cycling"),
        (RUN, 3424, 57.0, "running"),
        (BOLT, 131, 2.2, "cycling"),
        # 14391 records with a position, of which 8 repeat the previous timestamp (kept once).
        (NICK, 14383, 278.7, "cycling"),
    ],
)
def test_shipped_file_facts(name: str, fixes: int, minutes: float, sport: str) -> None:
    tracks, _ = _read(data_path(name))
    assert len(tracks) == 1
    raw = tracks[0]
    assert raw.source == f"{name}#0"
    assert raw.sport == sport
    assert len(raw) == fixes
    assert raw.duration_s / 60 == pytest.approx(minutes, abs=0.1)
    assert np.median(np.diff(raw.time_s)) == 1.0
    assert raw.time_s[0] == 0.0 and (np.diff(raw.time_s) > 0).all()
    assert np.isfinite(raw.alt_m).all()


def test_edge810_moving_speed_and_device_speed() -> None:
    raw = _track(EDGE)
    speed = _step_speeds(raw)
    assert np.median(speed[speed > 1.0]) == pytest.approx(9.0, abs=0.2)
    assert speed.max() == pytest.approx(16.2, abs=0.3)
    assert raw.speed_mps is not None  # FIT enhanced_speed
    assert np.nanmedian(raw.speed_mps[raw.speed_mps > 1.0]) == pytest.approx(9.0, abs=0.2)


def test_running_track_is_slow() -> None:
    speed = _step_speeds(_track(RUN))
    assert np.median(speed) == pytest.approx(2.0, abs=0.1)
    assert speed.max() < 4.0


def test_partly_missing_altitude_is_interpolated_not_zeroed() -> None:
    # The Bolt file has no altitude in its first 76 records: they take the first recorded value.
    raw = _track(BOLT)
    assert raw.alt_m.min() == pytest.approx(163.0)
    assert raw.alt_m.max() < 170.0


def test_truncated_nick_fit_warns_once_and_keeps_records_before_the_cut() -> None:
    (raw,), messages = _read(CUT_NICK)  # _read records the TrackWarnings
    assert len(messages) == 1
    assert "nick.fit" in messages[0] and "14391 records" in messages[0]
    assert "\n" not in messages[0]
    assert len(raw) == 14383  # 14391 minus the 8 records repeating a timestamp


def test_intact_files_do_not_warn() -> None:
    for name in (EDGE, RUN, BOLT, NICK):  # the shipped nick.fit is a clean cut
        assert _read(data_path(name))[1] == ()
    assert _read(MULTISPORT)[1] == ()


def test_nick_time_gaps_give_seven_stretches_the_longest_68_min() -> None:
    raw = _track(NICK)
    stretches = split_segments(raw.time_s, to_enu(raw), pause_speed=0.0, min_duration_s=0.0)
    minutes = sorted((raw.time_s[s[-1]] - raw.time_s[s[0]]) / 60 for s in stretches)
    assert len(stretches) == 7  # the 6 auto-pauses
    assert minutes[-1] == pytest.approx(68.2, abs=0.1)


def test_multisport_file_splits_into_its_sessions() -> None:
    tracks, _ = _read(MULTISPORT)
    assert [t.sport for t in tracks] == [
        "generic",
        "transition",
        "running",
        "transition",
        "running",
        "transition",
        "cycling",
    ]
    assert [t.source for t in tracks] == [f"{MULTISPORT.name}#{k}" for k in range(7)]
    running, cycling = tracks[4], tracks[6]
    # The running (113 min) and cycling (53 min) legs of SOURCES.md: 9822 records, one of them
    # a repeated timestamp.
    assert (len(running), len(cycling)) == (6694, 3127)
    assert running.duration_s / 60 == pytest.approx(112.7, abs=0.1)
    assert cycling.duration_s / 60 == pytest.approx(53.5, abs=0.1)
    # The legs really are a runner and a cyclist.
    assert np.median(_step_speeds(running)) < 3.0 < 7.0 < np.median(_step_speeds(cycling))


def test_multisport_real_gnss_jump_splits_instead_of_dropping() -> None:
    # Session 2 has a GNSS re-acquisition at t = 1763 s: the track moves 70 m in 4 s and stays.
    raw = _track(MULTISPORT, 2)
    enu = to_enu(raw)
    i = int(np.searchsorted(raw.time_s, 1763.0))
    assert not find_glitches(raw.time_s, enu)[i - 2 : i + 5].any()
    segments = split_segments(raw.time_s, enu, max_speed=10.0, min_duration_s=0.0)
    ends = {int(s[-1]) for s in segments}
    assert any(i <= end < i + 4 for end in ends)
    assert not any(s[0] <= i < i + 3 <= s[-1] for s in segments)


# --- errors ----------------------------------------------------------------------------------


def test_random_bytes_named_fit(tmp_path: Path) -> None:
    path = tmp_path / "noise.fit"
    path.write_bytes(np.random.default_rng(0).integers(0, 256, 4000, dtype=np.uint8).tobytes())
    with pytest.raises(TrackError, match="not a FIT file") as exc:
        read_track(path)
    _assert_names_file(exc, "noise.fit")


def test_text_file_renamed_fit(tmp_path: Path) -> None:
    path = tmp_path / "notes.fit"
    path.write_text("t,lat,lon\n0,1,2\n")
    with pytest.raises(TrackError, match="not a FIT file") as exc:
        read_track(path)
    _assert_names_file(exc, "notes.fit")


def _fit_without_positions(path: Path) -> Path:
    """A valid FIT activity with 20 records of heart rate only (no position fields)."""
    encoder = Encoder()
    start = dt.datetime(2024, 1, 1, tzinfo=dt.UTC)
    encoder.on_mesg(
        Profile["mesg_num"]["FILE_ID"],
        {"type": "activity", "manufacturer": "development", "product": 0, "time_created": start},
    )
    for i in range(20):
        record = {"timestamp": start + dt.timedelta(seconds=i), "heart_rate": 100 + i}
        encoder.on_mesg(Profile["mesg_num"]["RECORD"], record)
    path.write_bytes(encoder.close())
    return path


def test_fit_without_position_records(tmp_path: Path) -> None:
    path = _fit_without_positions(tmp_path / "hr-only.fit")
    with pytest.raises(TrackError, match="no position records") as exc:
        read_track(path)
    _assert_names_file(exc, "hr-only.fit")


def test_fit_cut_before_any_record(tmp_path: Path) -> None:
    path = tmp_path / "stub.fit"
    path.write_bytes(data_path(EDGE).read_bytes()[: 14 + 6])  # the header and 6 bytes of data
    with pytest.raises(TrackError, match="before any fix") as exc:
        read_track(path)
    _assert_names_file(exc, "stub.fit")


def test_unknown_suffix_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(TrackError, match="unknown track format") as exc:
        read_track(tmp_path / "track.kml")
    _assert_names_file(exc, "track.kml")
    with pytest.raises(TrackError, match="no such track file") as exc:
        read_track(tmp_path / "absent.gpx")
    _assert_names_file(exc, "absent.gpx")


def test_suffix_is_case_insensitive(tmp_path: Path) -> None:
    path = tmp_path / "BOLT.FIT"
    shutil.copy(data_path(BOLT), path)
    (raw,) = read_track(path)
    assert len(raw) == 131 and raw.source == "BOLT.FIT#0"


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,lat\n0,1\n", "lacks column"),
        ("t,lat,lon,alt\n0,45,7,100\n1,45,abc,100\n", "line 3: 'lon' is not a number"),
        ("t,lat,lon\n0,45,7\n\n2,45,nan\n", "line 4: 'lon' must be finite"),
        ("t,lat,lon\n0,45,7\n1,45\n", "line 3 has 2 fields"),
        ("t,lat,lon\n0,95,7\n", r"line 2: 'lat' out of \[-90, 90\]: 95.0"),
        ("t,lat,lon\n", "no data rows"),
        ("t,lat,lon,alt\n0,0,0,100\n1,0,0,100\n2,0.0,-0,100\n", "all 3 rows are at lat 0, lon 0"),
        ("", "empty CSV"),
    ],
)
def test_bad_csv(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(TrackError, match=match) as exc:
        read_track(path)
    _assert_names_file(exc, "bad.csv")


def test_gpx_without_points_and_not_gpx(tmp_path: Path) -> None:
    empty = tmp_path / "empty.gpx"
    empty.write_text('<?xml version="1.0"?><gpx version="1.1" creator="t"><trk></trk></gpx>')
    with pytest.raises(TrackError, match="no GPX track points") as exc:
        read_track(empty)
    _assert_names_file(exc, "empty.gpx")
    garbage = tmp_path / "garbage.gpx"
    garbage.write_text("this is not xml <")
    with pytest.raises(TrackError, match="not a GPX file") as exc:
        read_track(garbage)
    _assert_names_file(exc, "garbage.gpx")


def test_no_usable_segment(tmp_path: Path) -> None:
    path = tmp_path / "standing.csv"  # 60 s standing still: one long pause
    t = np.arange(60)
    path.write_text("t,lat,lon\n" + "".join(f"{s},45.0,7.0\n" for s in t))
    with pytest.raises(TrackError, match="no usable segment") as exc:
        load_trajectories(path)
    _assert_names_file(exc, "standing.csv")


# --- GPX and CSV -----------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["bolt-excerpt.gpx", "bolt-excerpt.csv"])
def test_gpx_and_csv_match_the_fit_fixes_they_were_made_from(name: str) -> None:
    # tests/data/README.md: fixes 60-99 of the Bolt FIT track.
    fit = _track(BOLT)
    (raw,) = read_track(DATA / name)
    sel = slice(60, 100)
    assert len(raw) == 40
    np.testing.assert_allclose(raw.time_s, fit.time_s[sel] - fit.time_s[60])
    np.testing.assert_allclose(raw.lat_deg, fit.lat_deg[sel], atol=1e-8)
    np.testing.assert_allclose(raw.lon_deg, fit.lon_deg[sel], atol=1e-8)
    np.testing.assert_allclose(raw.alt_m, fit.alt_m[sel], atol=0.05)
    assert raw.sport == ("cycling" if name.endswith(".gpx") else None)


def test_csv_round_trip_with_missing_altitude(tmp_path: Path) -> None:
    fit = _track(RUN)
    n = 50
    alt = [f"{a:.2f}" if i % 7 else "" for i, a in enumerate(fit.alt_m[:n])]
    rows = zip(fit.time_s[:n], fit.lat_deg[:n], fit.lon_deg[:n], alt, strict=True)
    path = tmp_path / "run.csv"
    path.write_text(
        "t,lat,lon,alt\n"
        + "".join(f"{t:g},{float(la)!r},{float(lo)!r},{a}\n" for t, la, lo, a in rows)
    )
    (raw,) = read_track(path)
    np.testing.assert_array_equal(raw.lat_deg, fit.lat_deg[:n])
    np.testing.assert_array_equal(raw.lon_deg, fit.lon_deg[:n])
    # Empty alt cells are interpolated in time between their neighbours.
    np.testing.assert_allclose(raw.alt_m, fit.alt_m[:n], atol=1.0)
    assert raw.alt_m[0] == pytest.approx(fit.alt_m[1], abs=0.01)  # held before the first value


def test_gpx_round_trip_of_a_real_track(tmp_path: Path) -> None:
    import gpxpy.gpx

    fit = _track(RUN)
    start = dt.datetime(2017, 1, 17, 17, 6, 47, tzinfo=dt.UTC)
    segment = gpxpy.gpx.GPXTrackSegment()
    for t, la, lo in zip(fit.time_s[:300], fit.lat_deg[:300], fit.lon_deg[:300], strict=True):
        time = start + dt.timedelta(seconds=float(t))
        segment.points.append(gpxpy.gpx.GPXTrackPoint(la, lo, time=time))
    gpx = gpxpy.gpx.GPX()
    gpx.tracks.append(gpxpy.gpx.GPXTrack())
    gpx.tracks[0].segments.append(segment)
    path = tmp_path / "run.gpx"
    path.write_text(gpx.to_xml())
    (raw,) = read_track(path)
    np.testing.assert_allclose(raw.time_s, fit.time_s[:300])
    np.testing.assert_allclose(to_enu(raw)[:, :2], to_enu(fit)[:300, :2], atol=0.01)
    assert (raw.alt_m == 0).all()  # no elevation at all: 0


# --- local frame -----------------------------------------------------------------------------


def test_to_enu_origin_and_scale() -> None:
    raw = _track(EDGE)
    enu = to_enu(raw)
    assert enu.shape == (len(raw), 3)
    np.testing.assert_allclose(enu[0], 0.0, atol=1e-6)
    lat0, lon0 = float(raw.lat_deg[0]), float(raw.lon_deg[0])
    north = RawTrack(
        time_s=np.array([0.0, 1.0]),
        lat_deg=np.array([lat0, lat0 + 0.001]),
        lon_deg=np.array([lon0, lon0]),
        alt_m=np.zeros(2),
        source="synthetic",
    )
    # 0.001 deg of latitude is 111.1 m near 51 deg N (WGS84 meridian arc).
    offset = to_enu(north, (lat0, lon0, 0.0))[1]
    assert offset[1] == pytest.approx(111.2, abs=0.2)
    assert abs(offset[0]) < 1e-6 and abs(offset[2]) < 0.01


# --- cleaning --------------------------------------------------------------------------------


def _run_fixes() -> tuple[np.ndarray, np.ndarray]:
    raw = _track(RUN)
    return raw.time_s.copy(), to_enu(raw)


@pytest.mark.parametrize("max_speed", [25.0, 10.0])
def test_injected_glitch_is_dropped_not_split(max_speed: float) -> None:
    t, enu = _run_fixes()
    assert len(split_segments(t, enu, max_speed=max_speed)) == 1
    i = 1234
    enu[i, 0] += 30.0  # 30 m sideways for one 1 s fix: ~30 m/s in and out
    assert np.flatnonzero(find_glitches(t, enu, max_speed)).tolist() == [i]
    (segment,) = split_segments(t, enu, max_speed=max_speed)
    assert np.setdiff1d(np.arange(t.size), segment).tolist() == [i]


def test_several_bad_fixes_in_a_row_split_the_track() -> None:
    t, enu = _run_fixes()
    enu[1234:1236, 0] += 30.0
    assert not find_glitches(t, enu).any()
    before, after = split_segments(t, enu)
    assert before[-1] == 1233 and after[0] == 1236


def test_pause_splits_and_drops_the_standing_fixes() -> None:
    t, enu = _run_fixes()
    k, stand = 1500, 30  # the runner stands still for 30 s after fix k (GNSS jitter 0.1 m)
    jitter = np.random.default_rng(1).normal(0.0, 0.1, (stand, 3))
    t2 = np.concatenate([t[: k + 1], t[k] + 1.0 + np.arange(stand), t[k + 1 :] + stand])
    enu2 = np.concatenate([enu[: k + 1], enu[k] + jitter, enu[k + 1 :]])
    first, second = split_segments(t2, enu2)
    assert first[0] == 0 and first[-1] <= k + 1
    assert second[0] >= k + stand and second[-1] == t2.size - 1
    assert t2[second[0]] - t2[first[-1]] >= 29.0
    # A 3 s stop is shorter than min_pause_s: no split.
    assert len(split_segments(t2[: k + 4], enu2[: k + 4])) == 1


def test_real_pauses_found_where_the_device_reports_standstill() -> None:
    # Edge810 has no time gaps; its segments are split by pauses only.
    raw = _track(EDGE)
    segments = split_segments(raw.time_s, to_enu(raw))
    assert len(segments) == 3
    dropped = np.setdiff1d(np.arange(len(raw)), np.concatenate(segments))
    assert raw.speed_mps is not None
    # The device's speed lags a second or two behind the fixes, so a few dropped fixes at the
    # start and end of a stop still report walking pace.
    assert np.median(raw.speed_mps[dropped]) < 0.5
    assert np.percentile(raw.speed_mps[dropped], 75) < 1.0
    assert dropped.size < 0.02 * len(raw)


def test_split_segments_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="strictly increase"):
        split_segments([0.0, 2.0, 1.0], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="'enu'"):
        split_segments([0.0, 1.0], np.zeros((2, 2)))
    with pytest.raises(ValueError, match="'max_speed'"):
        split_segments([0.0, 1.0], np.zeros((2, 3)), max_speed=-1.0)


# --- resampling ------------------------------------------------------------------------------


def test_resample_time_grid_and_endpoints() -> None:
    _, t, fixes, traj = _edge_segment()
    assert traj.fps == FPS
    np.testing.assert_allclose(traj.t, np.arange(len(traj)) / FPS)
    assert t[-1] - 1 / FPS < traj.t[-1] <= t[-1]
    assert np.linalg.norm(traj.position[0] - fixes[0]) < 2.0


def test_resample_stays_within_a_few_metres_of_the_fixes() -> None:
    idx, t, fixes, traj = _edge_segment()
    at_fixes = np.column_stack([np.interp(t, traj.t, traj.position[:, a]) for a in range(3)])
    horizontal = np.hypot(*(at_fixes - fixes)[:, :2].T)
    assert horizontal.max() < 3.0
    assert np.sqrt(np.mean(horizontal**2)) < 0.3
    # The spline's speed follows the speed the device measured itself.
    device = _track(EDGE).speed_mps
    assert device is not None
    speed = np.interp(t, traj.t, traj.speed())
    assert np.median(np.abs(speed - device[idx])) < 0.2


def test_velocity_is_the_derivative_of_position() -> None:
    *_, traj = _edge_segment()
    numeric = np.gradient(traj.position, traj.t, axis=0)
    assert np.abs(numeric[1:-1] - traj.velocity[1:-1]).max() < 0.01
    assert np.median(traj.speed()) == pytest.approx(9.2, abs=0.5)


def _second_difference(position: np.ndarray) -> np.ndarray:
    """Acceleration [m/s^2] (N-2, 3) from the second difference of positions sampled at FPS."""
    return (position[2:] - 2 * position[1:-1] + position[:-2]) * FPS**2


def _fix_frame_ratio(accel: np.ndarray) -> float:
    """Mean |acceleration| on frames at a fix time over the mean on the other frames.

    Fixes are 1 s apart, so frames 30k (k integer) of the trajectory coincide with fixes; the
    second difference centred on frame j is row j - 1 of ``accel``.
    """
    magnitude = np.linalg.norm(accel[:, :2], axis=1)
    at_fix = (np.arange(1, magnitude.size + 1) % int(FPS)) == 0
    return float(magnitude[at_fix].mean() / magnitude[~at_fix].mean())


def test_resampled_motion_has_no_corner_at_the_fixes() -> None:
    _, t, fixes, traj = _edge_segment()
    accel = _second_difference(traj.position)
    # A road cyclist: braking and cornering stay under 5 m/s^2 horizontally.
    assert np.hypot(accel[:, 0], accel[:, 1]).max() < 5.0
    assert 0.8 < _fix_frame_ratio(accel) < 1.25
    # Acceleration is continuous: frame-to-frame changes stay small everywhere.
    assert np.abs(np.diff(accel[:, :2], axis=0)).max() < 0.5
    # The check can fail: linear interpolation between the fixes has a corner at every fix.
    linear = np.column_stack([np.interp(traj.t, t, fixes[:, a]) for a in range(3)])
    assert _fix_frame_ratio(_second_difference(linear)) > 10.0


def test_no_1hz_pattern_in_the_acceleration_spectrum() -> None:
    *_, traj = _edge_segment()
    accel = _second_difference(traj.position)[:, 0]
    power = np.abs(np.fft.rfft(accel - accel.mean())) ** 2
    freq = np.fft.rfftfreq(accel.size, 1 / FPS)
    for harmonic in (1.0, 2.0):
        band = np.abs(freq - harmonic) < 0.02
        neighbours = (np.abs(freq - harmonic) > 0.05) & (np.abs(freq - harmonic) < 0.3)
        assert power[band].max() < 10 * np.median(power[neighbours])


def test_smoothing_zero_interpolates_the_fixes() -> None:
    t, fixes = _run_fixes()
    traj = resample(t[:200], fixes[:200], 1.0, smoothing=0.0)
    np.testing.assert_allclose(traj.position, fixes[:200], atol=1e-6)


def test_resample_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="at least 5 fixes"):
        resample(np.arange(4.0), np.zeros((4, 3)), FPS)
    with pytest.raises(ValueError, match="'fps'"):
        resample(np.arange(10.0), np.zeros((10, 3)), 0.0)


# --- load_trajectories -----------------------------------------------------------------------


def test_shipped_nick_is_the_cut_file_up_to_its_last_whole_record() -> None:
    (shipped,), (cut,) = _read(data_path(NICK))[0], _read(CUT_NICK)[0]
    assert (shipped.source, shipped.sport, len(shipped)) == (cut.source, cut.sport, 14383)
    for field in ("time_s", "lat_deg", "lon_deg", "alt_m", "speed_mps"):
        a, b = getattr(shipped, field), getattr(cut, field)
        assert (a is None) == (b is None), field
        if a is not None:
            np.testing.assert_array_equal(a, b)


def test_load_trajectories_nick() -> None:
    with pytest.warns(TrackWarning, match="14391 records"):
        trajs = load_trajectories(CUT_NICK)
    assert [tr.name for tr in trajs] == [f"nick.fit#0/seg{k}" for k in range(12)]
    assert all(tr.fps == FPS and tr.t[0] == 0.0 for tr in trajs)
    assert all(tr.duration >= 10.0 for tr in trajs)
    # 278.7 min recorded, minus 39.0 min of auto-pause gaps and the standstills.
    assert sum(tr.duration for tr in trajs) / 60 == pytest.approx(238.9, abs=0.5)
    assert np.linalg.norm(trajs[0].position[0]) < 2.0  # ENU around the file's first fix
    assert max(np.percentile(tr.speed(), 99) for tr in trajs) < 16.0


def test_load_trajectories_shares_one_frame_across_tracks(tmp_path: Path) -> None:
    import gpxpy.gpx

    # The real run as a GPX file of two tracks: fixes 0-1499 and 1800-3423 (5 min apart).
    fit = _track(RUN)
    start = dt.datetime(2017, 1, 17, 17, 6, 47, tzinfo=dt.UTC)
    gpx = gpxpy.gpx.GPX()
    for part in (slice(0, 1500), slice(1800, None)):
        segment = gpxpy.gpx.GPXTrackSegment()
        for t, la, lo, al in zip(
            fit.time_s[part], fit.lat_deg[part], fit.lon_deg[part], fit.alt_m[part], strict=True
        ):
            time = start + dt.timedelta(seconds=float(t))
            segment.points.append(gpxpy.gpx.GPXTrackPoint(la, lo, elevation=al, time=time))
        gpx.tracks.append(gpxpy.gpx.GPXTrack())
        gpx.tracks[-1].segments.append(segment)
    path = tmp_path / "two.gpx"
    path.write_text(gpx.to_xml())
    first, second = load_trajectories(path, max_speed=10.0)
    assert (first.name, second.name) == ("two.gpx#0/seg0", "two.gpx#1/seg0")
    enu = to_enu(fit)
    np.testing.assert_allclose(first.position[0], enu[0], atol=1.0)
    # The second track is in the first track's frame, not re-centred on its own first fix.
    np.testing.assert_allclose(second.position[0], enu[1800], atol=1.0)
    assert np.linalg.norm(enu[1800, :2]) > 50.0  # ~100 m from the start: not re-centred


def test_load_trajectories_passes_cleaning_options(tmp_path: Path) -> None:
    fewer = load_trajectories(data_path(EDGE), min_duration_s=600.0)
    assert [math.floor(tr.duration / 60) for tr in fewer] == [27, 47]
    # Without pause splitting Edge810 is one 78 min segment (it has no time gaps).
    (whole,) = load_trajectories(data_path(EDGE), pause_speed=0.0)
    assert whole.duration / 60 == pytest.approx(78.3, abs=0.1)
    with pytest.raises(TypeError):
        load_trajectories(data_path(BOLT), max_speeed=3.0)

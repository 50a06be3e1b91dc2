"""Real SRT files (issue 18, item 3), plausibility checks (item 5), the gimbal's pointing
(item 2) and impossible SRT values (issue 19, item 9), on synthetic files written here."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

from test_replay_altitude import follow_me_ulog
from uavcine.cli.app import main
from uavcine.postflight.replay import replay
from uavcine.sources.altref import AltRef
from uavcine.sources.detect import read_flight
from uavcine.sources.flight import FlightError, FlightWarning
from uavcine.sources.srt import read_srt

LAT0, LON0 = 47.0, 8.0
M_PER_DEG = 111_195.0
START = datetime(2023, 5, 1, 10, 0, 0, tzinfo=UTC).timestamp()


@dataclass
class Clip:
    frames: int
    fps: float = 30.0
    utc_s: float = START  # Unix time of the first frame
    east_m: float = 0.0  # where the drone starts, east of LON0
    speed: float = 5.0  # flying east [m/s]
    focal: str = "240"


def _stamp(s: float) -> str:
    ms = round(s * 1000)
    return f"{ms // 3_600_000:02d}:{ms // 60_000 % 60:02d}:{ms // 1000 % 60:02d},{ms % 1000:03d}"


def _lon(east: float) -> float:
    return LON0 + east / (M_PER_DEG * math.cos(math.radians(LAT0)))


def write_srt(path: Path, clips: list[Clip], *, block: dict[int, str] | None = None) -> None:
    """DJI SRT per-frame blocks (the air2s layout), clip after clip as a joined file: each clip's
    video time and FrameCnt start again. ``block[k]`` replaces the fields of block k (1-based)."""
    out, k = [], 0
    for c in clips:
        for i in range(c.frames):
            k += 1
            a, b = i / c.fps, (i + 1) / c.fps
            when = datetime.fromtimestamp(c.utc_s + a, UTC)
            fields = (
                f"[iso : 100] [focal_len : {c.focal}] [latitude: {LAT0:.7f}] "
                f"[longitude: {_lon(c.east_m + c.speed * a):.7f}] [altitude: 130.000000]"
            )
            if block and k in block:
                fields = block[k]
            out.append(
                f"{k}\n{_stamp(a)} --> {_stamp(b)}\n"
                f'<font size="36">FrameCnt : {i + 1}, DiffTime : {round(1000 / c.fps)}ms\n'
                f"{when:%Y-%m-%d %H:%M:%S},{when.microsecond // 1000:03d},000\n{fields} </font>\n"
            )
    path.write_text("\n".join(out))


def subject_csv(path: Path, clips: list[Clip], north_m: float = 10.0) -> None:
    """The subject 10 m north of the drone at every UTC time of the clips, 100 m AMSL (Unix
    times: the CSV is on UTC)."""
    rows = []
    for c in clips:
        for a in np.arange(0, c.frames / c.fps, 0.2):
            rows.append(
                f"{c.utc_s + a:.3f},{LAT0 + north_m / M_PER_DEG:.8f},"
                f"{_lon(c.east_m + c.speed * a):.8f},100\n"
            )
    path.write_text("t,lat,lon,alt\n" + "".join(rows))


def _replay_json(capsys: pytest.CaptureFixture[str], *args: str) -> dict:
    main(["replay", *args, "--no-report", "--json", "-"])
    return json.loads(capsys.readouterr().out)


def test_60_fps_srt_is_judged_at_its_own_rate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    clips = [Clip(600, fps=60.0)]
    write_srt(tmp_path / "f.SRT", clips)
    subject_csv(tmp_path / "s.csv", clips)
    args = [str(tmp_path / "f.SRT"), "--target", str(tmp_path / "s.csv")]
    s = _replay_json(capsys, *args, "--out", str(tmp_path / "a"))
    assert s["fps"] == 60.0 and s["frames"] > 550
    assert any("60 Hz: the SRT's own timing (--fps not given)" in n for n in s["notes"])
    # The camera is not in the file: the assumption is in the headline, not only in a note.
    assert any("camera assumed" in a for a in s["assumptions"])
    given = _replay_json(capsys, *args, "--fps", "30", "--out", str(tmp_path / "b"))
    assert given["fps"] == 30.0 and any("the SRT's timing says 60" in n for n in given["notes"])
    named = _replay_json(capsys, *args, "--camera", "air2s", "--out", str(tmp_path / "c"))
    assert named["assumptions"] == []


def test_three_joined_clips_are_three_segments_each_on_its_own_clock(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    clips = [
        Clip(300),
        Clip(300, utc_s=START + 10 + 973, east_m=299.0),  # UTC +973 s, 299 m on
        Clip(300, utc_s=START + 1000 + 300, east_m=-150.0),
    ]
    write_srt(tmp_path / "joined.SRT", clips)
    subject_csv(tmp_path / "s.csv", clips)
    log = read_flight(tmp_path / "joined.SRT")
    assert len(log.segments) == 3
    assert any("3 clips joined" in n and "FrameCnt resets" in n for n in log.notes)
    s = _replay_json(
        capsys,
        str(tmp_path / "joined.SRT"),
        "--target",
        str(tmp_path / "s.csv"),
        "--out",
        str(tmp_path / "o"),
    )
    assert len(s["stretches"]) == 3
    # Each clip aligned by its own clock: the subject stays 10 m north and 30 m below; one
    # offset for the file, or a spline across a join, would put it hundreds of metres away.
    expect = math.hypot(10, 30)
    assert s["distance_m"]["min"] == pytest.approx(expect, abs=0.3)
    assert s["distance_m"]["max"] == pytest.approx(expect, abs=0.3)
    for (a, b), st in zip(((0, 10), (983, 993), (1300, 1310)), s["stretches"], strict=True):
        assert a - 0.01 <= st["start_s"] and st["end_s"] <= b + 0.01


def test_subject_5000_km_away_is_exit_2_with_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    clips = [Clip(300)]
    write_srt(tmp_path / "f.SRT", clips)
    far = tmp_path / "far.csv"
    far.write_text(
        "t,lat,lon,alt\n"
        + "".join(f"{START + a:.1f},{LAT0 - 45:.6f},{LON0:.6f},100\n" for a in range(0, 12))
    )
    with pytest.raises(SystemExit) as exc:
        main(
            ["replay", str(tmp_path / "f.SRT"), "--target", str(far), "--out", str(tmp_path / "o")]
        )
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "far.csv" in err and "more than 5 km" in err
    # The straight line through the earth, 45 deg of latitude apart: 2 R sin(22.5 deg).
    km = float(err.split("the subject is ")[1].split(" km")[0].replace(",", ""))
    assert km == pytest.approx(2 * 6371 * math.sin(math.radians(22.5)), rel=0.01)
    assert not (tmp_path / "o").exists()


def test_recorded_focal_length_outside_the_zoom_range_is_warned(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    clips = [Clip(300, focal="2400")]  # 240 mm equivalent on an Air 2S (22-88 mm)
    write_srt(tmp_path / "f.SRT", clips)
    subject_csv(tmp_path / "s.csv", clips)
    s = _replay_json(
        capsys,
        str(tmp_path / "f.SRT"),
        "--target",
        str(tmp_path / "s.csv"),
        "--camera",
        "air2s",
        "--out",
        str(tmp_path / "o"),
    )
    assert any("outside DJI Air 2S" in w and "100% of the frames" in w for w in s["warnings"])


def test_zoom_schedule_for_a_fixed_lens_is_refused_before_reading(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(
            [
                "replay",
                str(tmp_path / "missing.SRT"),
                "--camera",
                "phantom_4_pro",
                "--govern",
                "smooth",
                "--out",
                str(tmp_path / "o"),
            ]
        )
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "--govern" in err and "fixed lens" in err and "missing.SRT" not in err


@pytest.mark.parametrize(
    ("value", "shown"), [("1e308", "1e308"), ("-240", "-240"), ("0", "0"), ("nan", "nan")]
)
def test_impossible_focal_len_is_dropped_with_a_warning(
    tmp_path: Path, value: str, shown: str
) -> None:
    path = tmp_path / "f.SRT"
    good = f"[focal_len : 240] [latitude: {LAT0}] [longitude: {LON0}] [altitude: 130.0]"
    bad = good.replace("[focal_len : 240]", f"[focal_len : {value}]")
    write_srt(path, [Clip(40, speed=0.0)], block={5: bad, 6: bad, 7: good})
    with pytest.warns(FlightWarning) as rec:
        log = read_srt(path, camera="air2s")
    (w,) = [str(r.message) for r in rec]
    assert w.startswith(f"{path}: blocks 5, 6: 'focal_len' {shown} is not a 35 mm-equivalent")
    assert "dropped (2 of 40" in w
    assert log.focal_m is not None and len(log.focal_m.time_s) == 38
    np.testing.assert_allclose(log.focal_m.values[:, 0], 24e-3 / 2.7)


@pytest.mark.parametrize(
    ("fields", "what"),
    [
        ("GPS(nan,nan,0.0M) BAROMETER:1.0M", "'latitude' nan is not a latitude"),
        (f"[latitude: -99.0] [longitude: {LON0}] [altitude: 130.0]", "'latitude' -99"),
        (f"[latitude: {LAT0}] [longitude: 181.5] [altitude: 130.0]", "'longitude' 181.5"),
    ],
)
def test_impossible_position_blocks_are_dropped_with_a_warning(
    tmp_path: Path, fields: str, what: str
) -> None:
    path = tmp_path / "f.SRT"
    write_srt(path, [Clip(40, speed=0.0)], block={k: fields for k in range(10, 14)})
    with pytest.warns(FlightWarning) as rec:
        log = read_srt(path)
    (w,) = [str(r.message) for r in rec if "is not a l" in str(r.message)]
    assert w.startswith(f"{path}: blocks 10, 11, 12 and 1 more: {what}") and "4 of 40" in w
    assert len(log.vehicle) == 36


def test_valid_srt_reads_without_warnings(tmp_path: Path) -> None:
    path = tmp_path / "f.SRT"
    write_srt(path, [Clip(40)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        log = read_srt(path, camera="air2s")
    assert log.vehicle.alt_ref == AltRef.AMSL and log.frame_rate_hz == 30.0


def test_pointing_check_catches_two_altitude_references(tmp_path: Path) -> None:
    # The gimbal looks 35 deg down at the subject; with the phone's ellipsoidal height taken
    # as AMSL the subject floats 39 m above the drone: the check warns and gives the offset.
    path = tmp_path / "follow.ulg"
    follow_me_ulog(path)
    log = read_flight(path)
    assert log.subject is not None
    good = replay(log, log.subject)
    assert not good.warnings
    err = good.timeline["pointing_error_rad"][100:]
    assert np.median(np.abs(err)) < math.radians(0.5)
    wrong = replay(log, log.subject.with_altitude(log.subject.alt_m, AltRef.AMSL))
    (above, pointing) = wrong.warnings
    assert "above the drone" in above and "while the camera looks down" in above
    assert "gimbal (gimbal_device_attitude_status)" in pointing
    offset = float(pointing.split("offset of ")[1].split(" m")[0])
    assert offset == pytest.approx(-46.0, abs=1.0)  # minus N: back onto the AMSL drone


def test_no_attitude_is_said(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    clips = [Clip(300)]
    write_srt(tmp_path / "f.SRT", clips)
    subject_csv(tmp_path / "s.csv", clips)
    s = _replay_json(
        capsys,
        str(tmp_path / "f.SRT"),
        "--target",
        str(tmp_path / "s.csv"),
        "--out",
        str(tmp_path / "o"),
    )
    assert s["pointing"]["note"].startswith("no attitude in this log")


def test_cut_file_still_refused(tmp_path: Path) -> None:
    path = tmp_path / "f.SRT"
    write_srt(path, [Clip(10)])
    path.write_text(path.read_text()[:-30])
    with pytest.raises(FlightError, match="cut short"):
        read_srt(path)


def test_clips_with_two_altitude_references_are_warned() -> None:
    # A P4 RTK clip (H above take-off) joined with a Mavic 2 Pro clip (altitude AMSL only).
    path = Path(__file__).parent / "data" / "flightlogs" / "dji-srt" / "mix_p4rtk_mavic2pro.srt"
    with pytest.warns(FlightWarning) as rec:
        log = read_srt(path)
    (w,) = [str(r.message) for r in rec]
    assert w.startswith(f"{path}: blocks 7, 8, 9") and "only 'altitude' (AMSL)" in w
    assert len(log.segments) == 2 and log.vehicle.alt_ref == AltRef.TAKEOFF

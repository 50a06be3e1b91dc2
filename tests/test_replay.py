"""Tests of the flight replay (uavcine.postflight.replay, replay_output, replay_motion, the report
and the ``replay`` command) on synthetic flights with a known geometry, on ULog and tlog files
written by the tests, and on the shipped demo (examples/replay-subject.gpx, mavic_pro.SRT)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import typer

from flightlog_writers import write_ulog
from uavcine.cli.app import app, main
from uavcine.estimation.readings import paper_prediction
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.feasibility import AdaptiveRMax, tracker_limit
from uavcine.model.shots import SHOT_TYPES, coverage_for_focal_length
from uavcine.postflight.replay import ReplayOptions, replay, split_at_gaps
from uavcine.postflight.replay_motion import motion_labels
from uavcine.postflight.replay_output import runs, summary, write_replay
from uavcine.sources.flight import Fixes, FlightError, FlightLog, FlightWarning, Series

ROOT = Path(__file__).parent.parent
DEMO_FLIGHT = ROOT / "src" / "uavcine" / "data" / "flightlogs" / "mavic_pro.SRT"
DEMO_SUBJECT = ROOT / "examples" / "replay-subject.gpx"
M_PER_DEG = 111_195.0
LAT0, LON0 = 47.0, 8.0


def _register() -> typer.Typer:
    return app  # replay is one of cli.app's lazy commands


def _fixes(t: np.ndarray, east: np.ndarray, north: np.ndarray, up: np.ndarray, src: str) -> Fixes:
    lat = LAT0 + north / M_PER_DEG
    lon = LON0 + east / (M_PER_DEG * np.cos(np.radians(LAT0)))
    return Fixes(t, lat, lon, 500.0 + up, "amsl", src)


def _log(drone: Fixes, subject: Fixes | None, focal: Series | None = None) -> FlightLog:
    return FlightLog(
        Path("synthetic.ulg"), "PX4 ULog", drone, subject=subject, focal_m=focal, utc_offset_s=1.7e9
    )


def test_chase_geometry_is_recovered() -> None:
    # Subject north at 5 m/s; the drone 20 m behind and 10 m above, at the same speed.
    t = np.arange(0, 30, 0.1)
    subject = _fixes(t, 0 * t, 5 * t, 0 * t, "follow_target")
    drone = _fixes(t, 0 * t, 5 * t - 20, 10 + 0 * t, "vehicle_global_position")
    rep = replay(_log(drone, subject), subject)
    tl = rep.timeline
    inner = slice(60, -60)  # away from the spline's ends
    np.testing.assert_allclose(tl["distance_m"][inner], np.hypot(20, 10), atol=0.05)
    np.testing.assert_allclose(tl["x1_m"][inner], -20, atol=0.2)
    np.testing.assert_allclose(tl["x2_m"][inner], 0, atol=0.05)
    np.testing.assert_allclose(tl["x3_m"][inner], 10, atol=0.05)
    np.testing.assert_allclose(tl["heading_rad"][inner], np.pi / 2, atol=1e-3)
    assert (tl["motion_like"][inner] == "chase").all()
    assert rep.clock == "log" and rep.exit_code == 0 and not rep.has_focal
    assert len(tl["t_s"]) == 30 * 29.9 + 1 - 3  # frames 3 .. N-1 of the 29.9 s overlap


def test_q_and_f_max_come_from_the_paper_estimator_and_eq1() -> None:
    # A subject weaving sideways: q != 0. Recompute q and f_max independently from the columns.
    t = np.arange(0, 20, 0.05)
    subject = _fixes(t, 3 * np.sin(1.5 * t), 6 * t, 0 * t, "follow_target")
    drone = _fixes(t, 0 * t + 25, 6 * t, 8 + 0 * t, "vehicle_global_position")
    opt = ReplayOptions(q_estimator="lookahead", rule="paper", tracker="paper")
    rep = replay(_log(drone, subject), subject, options=opt)
    tl = rep.timeline
    subj = np.column_stack([tl["subject_e_m"], tl["subject_n_m"], tl["subject_u_m"]])
    # lookahead q at decision t uses the fix at t+1 = the judged frame: |q| is F |p_{t+1} - p^|.
    q = np.column_stack([tl["q1_mps"], tl["q2_mps"], tl["q3_mps"]])
    assert np.abs(q[:, :2]).max() > 0.05
    x = np.column_stack([tl["x1_m"], tl["x2_m"], tl["x3_m"]])
    tight = tl["tightest_shot"]
    cov = np.array(
        [{s.value: s.coverage for s in SHOT_TYPES}.get(v, SHOT_TYPES[0].coverage) for v in tight]
    )
    r = AdaptiveRMax()(cov * ZENMUSE_Z30.height_px / 2, ZENMUSE_Z30.height_px)
    expected = tracker_limit(x, q, r, fps=30.0, pixel_size=ZENMUSE_Z30.pixel_size)
    np.testing.assert_allclose(tl["f_max_m"], expected, rtol=1e-12)
    # The prediction itself: paper_prediction on the replayed subject positions of one stretch.
    pred = paper_prediction(subj[:50], 30.0)
    assert pred.position.shape == (47, 3)


def test_recorded_zoom_over_the_limit_exits_1(tmp_path: Path) -> None:
    # A subject circling 3 m around a point at 2 rad/s (12 m/s^2), the drone 30 m away, zoomed in
    # to 129 mm (the lens's end) for the middle 10 s.
    t = np.arange(0, 30, 0.1)
    subject = _fixes(t, 3 * np.cos(2 * t), 3 * np.sin(2 * t), 0 * t, "follow_target")
    drone = _fixes(t, 30 + 0 * t, 0 * t, 5 + 0 * t, "vehicle_global_position")
    ft = np.arange(10, 20, 0.5)
    focal = Series(ft, np.full((ft.size, 1), 0.129), ("focal_m",), "m", "test")
    paper = ReplayOptions(rule="paper", tracker="paper")  # the paper's w k r: R_max = 0 at 2.7
    rep = replay(_log(drone, subject, focal), subject, options=paper)
    tl = rep.timeline
    recorded = np.isfinite(tl["focal_used_m"])
    assert recorded.any() and not recorded.all()
    assert rep.over_limit_frames > 0 and rep.exit_code == 1
    # over_limit is exactly "recorded and f > f_max" (f_max from the used zoom's coverage).
    np.testing.assert_array_equal(tl["over_limit"], recorded & (tl["focal_used_m"] > tl["f_max_m"]))
    cov = coverage_for_focal_length(
        0.129,
        np.linalg.norm(np.column_stack([tl["x1_m"], tl["x2_m"], tl["x3_m"]]), axis=1),
        1.0,
        exact=True,
    )
    np.testing.assert_allclose(tl["coverage_used"][recorded], cov[recorded])
    s = summary(rep)
    assert s["exit_code"] == 1 and s["over_limit"]
    # The recorded zoom spans 10..19.5 s (held for up to one frame beyond its samples).
    assert all(
        10 - 1 / 30 - 1e-9 <= iv["start_s"] <= iv["end_s"] <= 19.5 + 1 / 30 + 1e-9
        for iv in s["over_limit"]
    )
    assert s["over_limit"][0]["note"] == "the tracker would likely have lost the subject here"
    # 129 mm at 30 m frames a 1 m subject at coverage 2.7: the ROI fills the frame, R_max = 0.
    assert s["over_limit"][0]["frames_subject_fills_frame"] == s["over_limit"][0]["frames"]
    assert "fills the frame" in s["over_limit"][0]["why"]
    paths = write_replay(rep, tmp_path)
    with paths["timeline"].open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(tl["t_s"])
    assert {"t_s", "distance_m", "f_max_m", "tightest_shot", "focal_used_m", "over_limit"} <= set(
        rows[0]
    )
    assert all(f"ok_{s.value}" in rows[0] for s in SHOT_TYPES)
    assert json.loads(paths["summary"].read_text()) == json.loads(json.dumps(s))


def test_alignment_utc_and_offset() -> None:
    t = np.arange(0, 40, 0.2)
    drone = _fixes(t, 0 * t, 4 * t - 15, 10 + 0 * t, "vehicle_global_position")
    subject_log = _fixes(t, 0 * t, 4 * t, 0 * t, "track")
    base = replay(_log(drone, None), Fixes(t + 1.7e9, *_geo(subject_log)), subject_clock="utc")
    assert base.clock == "utc"
    # The subject's receiver clock 3 s late: --offset -3 puts it back.
    late = Fixes(t + 1.7e9 + 3.0, *_geo(subject_log))
    shifted = replay(
        _log(drone, None), late, subject_clock="utc", options=ReplayOptions(offset_s=-3.0)
    )
    np.testing.assert_allclose(
        shifted.timeline["distance_m"][100:-100], base.timeline["distance_m"][100:-100], atol=1e-6
    )
    wrong = replay(_log(drone, None), late, subject_clock="utc")
    # Uncorrected, the subject lags 3 s (12 m) behind where it was: 3 m ahead of the drone
    # instead of 15 m.
    assert np.median(wrong.timeline["distance_m"]) == pytest.approx(np.hypot(3, 10), abs=0.1)
    assert np.median(base.timeline["distance_m"]) == pytest.approx(np.hypot(15, 10), abs=0.1)
    with pytest.raises(FlightError, match="never overlap"):
        replay(_log(drone, None), Fixes(t + 1.8e9, *_geo(subject_log)), subject_clock="utc")


def _geo(f: Fixes) -> tuple[np.ndarray, np.ndarray, np.ndarray, str, str]:
    return f.lat_deg, f.lon_deg, f.alt_m, f.alt_ref, f.source


def test_gaps_split_stretches() -> None:
    assert split_at_gaps(np.array([0, 1, 2, 3, 4, 10, 11, 12, 13, 14, 15.0]), 5.0) == [
        (0, 5),
        (5, 11),
    ]
    t = np.concatenate([np.arange(0, 20, 1.0), np.arange(26, 50, 1.0)])  # a 6 s gap
    subject = _fixes(t, 0 * t, 5 * t, 0 * t, "follow_target")
    drone = _fixes(t, 0 * t + 20, 5 * t, 10 + 0 * t, "vehicle_global_position")
    two = replay(_log(drone, subject), subject)
    one = replay(_log(drone, subject), subject, options=ReplayOptions(max_gap_s=10.0))
    assert len(two.stretches) == 2 and len(one.stretches) == 1


def test_runs_merge_small_gaps() -> None:
    t = np.arange(20) / 10.0
    mask = np.zeros(20, bool)
    mask[[2, 3, 4, 7, 8, 15]] = True
    assert runs(t, mask, 10.0, 0.25) == [(2, 8), (15, 15)]
    assert runs(t, mask, 10.0, 0.0) == [(2, 4), (7, 8), (15, 15)]


def test_motion_labels() -> None:
    fps = 30.0
    t = np.arange(300) / fps
    behind = np.column_stack([-20 + 0 * t, 0 * t, 8 + 0 * t])
    above = np.column_stack([0.5 + 0 * t, 0 * t, 30 + 0 * t])
    ang = 0.5 * t  # 29 deg/s around the subject at a steady 20 m
    orbit = np.column_stack([20 * np.cos(ang), 20 * np.sin(ang), 5 + 0 * t])
    assert (motion_labels(behind, fps) == "chase").all()
    assert (motion_labels(above, fps) == "vts").all()
    assert (motion_labels(orbit, fps)[30:-30] == "orbit").all()


def _follow_ulog(path: Path, with_target: bool = True) -> None:
    t = np.arange(0, 30, 0.1)
    us = (t * 1e6 + 1e6).astype(np.int64)
    lat = LAT0 + 4 * t / M_PER_DEG
    pos = [("uint64_t", "timestamp"), ("double", "lat"), ("double", "lon"), ("float", "alt")]
    topics = {
        "vehicle_global_position": (
            pos,
            np.column_stack([us, lat - 20 / M_PER_DEG, LON0 + 0 * t, 512 + 0 * t]),
        )
    }
    if with_target:
        topics["follow_target"] = (pos, np.column_stack([us, lat, LON0 + 0 * t, 500 + 0 * t]))
    write_ulog(path, topics)


def test_cli_replay_ulog_with_follow_target(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _register()
    flight = tmp_path / "follow.ulg"
    _follow_ulog(flight)
    main(["replay", str(flight), "--out", str(tmp_path / "out"), "--json", "-"])
    s = json.loads(capsys.readouterr().out)
    assert s["format"] == "PX4 ULog" and s["subject"] == "follow_target" and s["exit_code"] == 0
    assert s["distance_m"]["median"] == pytest.approx(np.hypot(20, 12), abs=0.1)
    for name in ("timeline.csv", "summary.json", "timeline.png", "map.png", "report.html"):
        assert (tmp_path / "out" / name).is_file()
    html = (tmp_path / "out" / "report.html").read_text()
    assert "http" not in html.replace("http://www.w3.org", "") and "data:image/png;base64," in html
    assert not list((tmp_path / "out").glob(".*.tmp"))


def test_cli_missing_subject_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _register()
    flight = tmp_path / "alone.ulg"
    _follow_ulog(flight, with_target=False)
    with pytest.raises(SystemExit) as exc:
        main(["replay", str(flight), "--out", str(tmp_path / "out")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"uavcine: error: {flight} has no follow_target topic: give the subject's "
        "track with --target TRACK"
    )
    assert not (tmp_path / "out").exists()
    for bad in (["--camera", "hasselblad"], ["--q-estimator", "psychic"], ["--shot", "XXL"]):
        with pytest.raises(SystemExit) as exc:
            main(["replay", str(flight), "--target", str(DEMO_SUBJECT), *bad])
        assert exc.value.code == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_cli_demo_on_shipped_data(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _register()
    main(
        [
            "replay",
            str(DEMO_FLIGHT),
            "--target",
            str(DEMO_SUBJECT),
            "--camera",
            "mavic_pro",
            "--out",
            str(tmp_path),
            "--no-report",
            "--json",
            "-",
        ]
    )
    s = json.loads(capsys.readouterr().out)
    assert s["format"] == "DJI SRT" and s["clock"] == "utc" and s["exit_code"] == 0
    assert s["frames"] > 13_000 and not s["focal_recorded"]
    # The subject leads the drone by 6 s of its own track plus 8 m east.
    assert 8 < s["distance_m"]["median"] < 200
    assert any(x["feasible_frames"] > 0 for x in s["shots"])


def test_dense_fixes_are_thinned_without_changing_the_result() -> None:
    # The same weaving path logged at 30 Hz (a DJI SRT) and at 4 Hz: 0.2 s bins before the spline.
    def run(rate: float) -> np.ndarray:
        t = np.arange(0, 60, 1 / rate)
        subject = _fixes(t, 4 * np.sin(0.5 * t), 6 * t, 0 * t, "follow_target")
        drone = _fixes(t, 0 * t + 20, 6 * t - 10, 10 + 0 * t, "vehicle_global_position")
        rep = replay(_log(drone, subject), subject)
        assert rep.timeline["t_s"][0] == 0.1  # both grids start at t = 0 (frame 3 judged)
        return np.asarray(rep.timeline["distance_m"][90:1500])

    np.testing.assert_allclose(run(30.0), run(4.0), atol=0.05)


def _srt(path: Path, seconds: float, focal_tenths: int) -> None:
    """A per-frame DJI SRT (the air2s layout) of a drone hovering at 47.0 N, 8.0 E, 130 m."""
    blocks = []
    for k in range(round(seconds * 30)):
        a, b = k / 30, (k + 1) / 30

        def stamp(s: float) -> str:
            return f"00:00:{int(s):02d},{round((s % 1) * 1000):03d}"

        blocks.append(
            f"{k + 1}\n{stamp(a)} --> {stamp(b)}\n"
            f'<font size="36">SrtCnt : {k + 1}, DiffTime : 33ms\n'
            f"2023-05-01 10:00:{int(a):02d},{round((a % 1) * 1000):03d},000\n"
            f"[iso : 100] [focal_len : {focal_tenths}] [latitude: {LAT0:.6f}] "
            f"[longitude: {LON0:.6f}] [altitude: 130.000000] </font>\n"
        )
    path.write_text("\n".join(blocks))


def test_cli_srt_zoom_over_the_limit_exits_1(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # A Zenmuse H20 zoomed to 556 mm equivalent (120 mm), 30 m above a subject circling 3 m
    # around a point at 2 rad/s; the subject's CSV on its own clock (aligned to the log's start).
    _register()
    flight = tmp_path / "DJI_0001.SRT"
    _srt(flight, 20.0, 5562)
    t = np.arange(0, 20, 0.1)
    east, north = 3 * np.cos(2 * t), 3 * np.sin(2 * t)
    lat = LAT0 + north / M_PER_DEG
    lon = LON0 + east / (M_PER_DEG * np.cos(np.radians(LAT0)))
    track = tmp_path / "subject.csv"
    track.write_text(
        "t,lat,lon,alt\n"
        + "".join(f"{a:.1f},{b:.8f},{c:.8f},100\n" for a, b, c in zip(t, lat, lon, strict=True))
    )
    with pytest.raises(SystemExit) as exc:
        main(
            [
                "replay",
                str(flight),
                "--target",
                str(track),
                "--camera",
                "zenmuse_h20",
                "--rule",
                "paper",
                "--tracker",
                "paper",
                "--out",
                str(tmp_path / "out"),
                "--no-report",
                "--json",
                "-",
            ]
        )
    assert exc.value.code == 1
    s = json.loads(capsys.readouterr().out)
    assert s["clock"] == "log" and s["focal_recorded"] and s["over_limit_frames"] > 0
    assert any("not both on UTC" in n for n in s["notes"])
    assert s["distance_m"]["median"] == pytest.approx(np.hypot(30, 3), abs=0.5)
    with (tmp_path / "out" / "timeline.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    used = {round(float(r["focal_used_m"]), 6) for r in rows if r["focal_used_m"]}
    assert used == {round(556.2e-3 / 4.6, 6)}
    assert any(r["over_limit"] == "true" for r in rows)


def test_cli_tlog_and_estimate_subject(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from flightlog_writers import write_tlog
    from test_flightlogs import follow_ulog, tlog_messages

    _register()
    tlog = tmp_path / "flight.tlog"
    write_tlog(tlog, tlog_messages())
    main(["replay", str(tlog), "--out", str(tmp_path / "a"), "--no-report", "--json", "-"])
    s = json.loads(capsys.readouterr().out)
    assert s["format"] == "MAVLink telemetry log" and s["subject"] == "FOLLOW_TARGET"
    assert s["distance_m"]["median"] == pytest.approx(np.hypot(15, 10), abs=0.2)
    ulog = tmp_path / "follow.ulg"
    follow_ulog(ulog)
    main(
        [
            "replay",
            str(ulog),
            "--subject",
            "estimate",
            "--out",
            str(tmp_path / "b"),
            "--no-report",
            "--json",
            "-",
        ]
    )
    s = json.loads(capsys.readouterr().out)
    assert s["subject"] == "follow_target_estimator"


SAMPLES = ROOT / "tests" / "data" / "flightlogs"
REPLAYABLE = sorted(
    p.relative_to(SAMPLES).as_posix()
    for p in SAMPLES.glob("*/*")
    if p.suffix.lower() in (".srt", ".ulg")
    and not p.name.startswith("broken_")
    and p.name not in ("mavic_air.SRT", "sample_appended_multiple.ulg")  # no position at all
)


@pytest.mark.parametrize("name", REPLAYABLE)
def test_every_shipped_sample_replays(name: str) -> None:
    # The sample's drone against a synthetic subject 12 m east of it on the ground (20 m below
    # for an altitude above sea level), on the log's clock: every format reaches the judgement.
    from uavcine.sources.detect import read_flight

    if name.endswith("mix_p4rtk_mavic2pro.srt"):  # two models, two altitude references
        with pytest.warns(FlightWarning, match="no height above take-off"):
            log = read_flight(SAMPLES / name)
    else:
        log = read_flight(SAMPLES / name)
    v = log.vehicle
    dlon = 12.0 / (M_PER_DEG * np.cos(np.radians(v.lat_deg)))
    below = v.alt_m - 20 if v.alt_ref == "amsl" else v.alt_m * 0
    subject = Fixes(v.time_s, v.lat_deg, v.lon_deg + dlon, below, "amsl", "synthetic")
    rep = replay(log, subject, options=ReplayOptions(max_gap_s=30.0))
    tl = rep.timeline
    assert tl["t_s"].size >= 8 and np.isfinite(tl["distance_m"]).all()
    horizontal = np.hypot(tl["drone_e_m"] - tl["subject_e_m"], tl["drone_n_m"] - tl["subject_n_m"])
    np.testing.assert_allclose(np.median(horizontal), 12.0, atol=0.5)
    assert rep.has_focal == (log.focal_m is not None)
    assert set(tl["motion_like"]) <= {"lts", "vts", "flyover", "flyby", "chase", "orbit"}


def test_over_limit_from_the_subjects_deviation() -> None:
    # Altitude fixes jumping +-1.5 m every frame (a bad receiver), replayed through the raw fixes
    # (smoothing 0), the drone 30 m behind at the subject's height: |q| ~ 4 * 1.5 m * 30 Hz =
    # 180 m/s across the line of sight, far beyond the ~45 m/s a 23.5 mm zoom (coverage 0.5 at
    # 30 m) tolerates. The ROI does not fill the frame: the motion is the cause.
    t = np.arange(0, 10, 1 / 30)
    jitter = 1.5 * (-1.0) ** np.arange(t.size)
    subject = _fixes(t, 0 * t, 5 * t, jitter, "follow_target")
    drone = _fixes(t, 0 * t, 5 * t - 30, 0 * t, "vehicle_global_position")
    focal = Series(t, np.full((t.size, 1), 0.0235), ("focal_m",), "m", "test")
    opt = ReplayOptions(smoothing_s=0.0, q_estimator="lookahead", rule="paper", tracker="paper")
    rep = replay(_log(drone, subject, focal), subject, options=opt)
    s = summary(rep)
    assert rep.over_limit_frames > 0.9 * len(rep.timeline["t_s"])
    assert all(iv["frames_subject_fills_frame"] == 0 for iv in s["over_limit"])
    assert "deviation" in s["over_limit"][0]["why"]
    assert (rep.timeline["coverage_used"] < 0.6).all()


def _weaving_clip(n: int = 240, fps: float = 30.0, rate: float = 3.0) -> np.ndarray:
    """A subject running north at 6 m/s, dodging 2 m sideways at ``rate`` [rad/s], (N, 3) [m]."""
    t = np.arange(n) / fps
    return np.column_stack([2.0 * np.sin(rate * t), 6.0 * t, 0.2 * np.sin(0.7 * t)])


@pytest.mark.parametrize(
    ("rule", "tracker", "estimator"),
    [("tracker", "kcf", "lookahead"), ("tracker", "csrt", "causal"), ("paper", "paper", "causal")],
)
def test_replay_judges_as_the_closed_loop(rule: str, tracker: str, estimator: str) -> None:
    # Fly a chase with the closed loop (teleporting UAV, no noise), record where its camera
    # was, and replay that "log": the replay's f_max, P(failure) and verdict for the shot
    # equal the loop's frame by frame (and so the monitor's, which is tested equal to it).
    # The paper's readings aim at the ULM point in both; a filter's replay aims at its own
    # prediction (test_filter_replay_aims_at_its_own_prediction).
    from uavcine.estimation.names import parse_estimator
    from uavcine.loop.estimator_loop import simulate_estimators
    from uavcine.model.motions import Chase
    from uavcine.model.shots import ShotType
    from uavcine.postflight.replay import judge_stretch

    opt = ReplayOptions(rule=rule, tracker=tracker, q_estimator=estimator, sigma=0.3)
    p = _weaving_clip()
    shot = ShotType.CU
    spec = parse_estimator(estimator)
    from uavcine.estimation.estimators import ESTIMATORS

    scores = simulate_estimators(
        p[None],
        p[None],
        np.zeros((1, *p.shape)),
        Chase(distance=25.0, altitude=8.0),
        shot.coverage,
        opt.simulation_config(),
        {estimator: ESTIMATORS["paper"] if spec is None else spec},
        sigma=0.3,
    )[estimator]
    res = scores.result
    drone = np.concatenate(
        [np.repeat(res.camera_position[0, :1], 3, axis=0), res.camera_position[0]]
    )
    cols = judge_stretch(drone, p, np.full(len(p), np.nan), opt)
    np.testing.assert_allclose(cols["x1_m"], res.x_plan[:, 0], atol=1e-9)
    np.testing.assert_allclose(cols[f"f_max_{shot.value}_m"], res.f_max[0], rtol=1e-9)
    np.testing.assert_allclose(
        cols[f"p_fail_{shot.value}"], scores.p_fail[0], rtol=1e-7, atol=1e-12
    )
    zoom_ok = (cols[f"f_s_{shot.value}_m"] >= ZENMUSE_Z30.focal_min) & (
        cols[f"f_s_{shot.value}_m"] <= ZENMUSE_Z30.focal_max
    )
    np.testing.assert_array_equal(cols[f"ok_{shot.value}"], ~res.predicted_failure[0] & zoom_ok)
    # The paper's readings on an exact track hold the CU almost throughout (both verdicts on a
    # fast dodge: test_recorded_zoom_judged_as_the_loop_at_that_coverage); the limit is not
    # trivially infinite.
    assert np.isfinite(cols[f"f_max_{shot.value}_m"]).mean() > 0.9
    if rule == "tracker":  # the box is the subject's image at t: non-zero after frame 0
        assert (cols["prev_offset_per_m"][1:] > 0).all() and cols["prev_offset_per_m"][0] == 0
        assert np.isfinite(cols["box_u_px"]).all()
    assert ((cols["p_fail"] >= 0) & (cols["p_fail"] <= 1)).all()


@pytest.mark.parametrize("estimator", ["kf-cv", "kf-ca", "polyfit-5"])
def test_filter_replay_aims_at_its_own_prediction(estimator: str) -> None:
    # Issue 18 item 6: a filter's q in a replay is its own one-frame prediction error,
    # F (p_{t+1} - p*_{t+1}), the camera (where the drone was) looking at p*_{t+1}; not the
    # filter's lag behind the ULM point. Recomputed here from the estimator itself.
    from uavcine.estimation.estimators import estimate
    from uavcine.estimation.names import parse_estimator
    from uavcine.loop.placement import headings, tcs_from_wcs_yaw
    from uavcine.postflight.replay import judge_stretch

    opt = ReplayOptions(q_estimator=estimator, rule="paper", tracker="paper", sigma=0.3)
    p = _weaving_clip()
    drone = p + np.array([0.0, -25.0, 8.0])
    cols = judge_stretch(drone, p, np.full(len(p), np.nan), opt)
    spec = parse_estimator(estimator)
    assert spec is not None
    aim = estimate(spec, p[None], 30.0, 0.3).position[0]
    heading = headings(p[None], opt.simulation_config())[0]
    c, s = np.cos(heading), np.sin(heading)
    q = tcs_from_wcs_yaw((p[3:] - aim) * 30.0, c, s)
    np.testing.assert_allclose(
        np.column_stack([cols[f"q{i}_mps"] for i in (1, 2, 3)]), q, atol=1e-9
    )
    x = tcs_from_wcs_yaw(drone[3:] - aim, c, s)
    np.testing.assert_allclose(np.column_stack([cols[f"x{i}_m"] for i in (1, 2, 3)]), x, atol=1e-9)
    # The paper's rule, Eq (1), on that q and x.
    cov = np.array(
        [
            {t.value: t.coverage for t in SHOT_TYPES}.get(v, SHOT_TYPES[0].coverage)
            for v in cols["tightest_shot"]
        ]
    )
    r = AdaptiveRMax()(cov * ZENMUSE_Z30.height_px / 2, ZENMUSE_Z30.height_px)
    expected = tracker_limit(x, q, r, fps=30.0, pixel_size=ZENMUSE_Z30.pixel_size)
    some = cols["tightest_shot"] != ""  # elsewhere the widest type's lens is clamped
    assert some.mean() > 0.5
    np.testing.assert_allclose(cols["f_max_m"][some], expected[some], rtol=1e-9)


def test_a_filters_lag_is_not_charged_as_motion() -> None:
    # The drone chases the dodging subject rigidly, so its image barely moves: aimed at the
    # filter's prediction the tracker rule holds the MS throughout (aimed at the ULM point,
    # with q the filter's lag behind it, 769e53f judged 38 % of these frames lost).
    from uavcine.postflight.replay import judge_stretch

    p = _weaving_clip()
    cols = judge_stretch(
        p + np.array([0.0, -25.0, 8.0]), p, np.full(len(p), np.nan), ReplayOptions(sigma=0.3)
    )
    assert cols["ok_MS"].all()
    box = np.hypot(cols["box_u_px"], cols["box_v_px"])
    assert np.median(box) > 50  # the subject sits off-centre by the lag, where the box follows


def test_recorded_zoom_judged_as_the_loop_at_that_coverage() -> None:
    # A recorded zoom that gives the MS coverage at every frame: its f_max, P(failure) and
    # over-limit verdict are the MS clip's (the same loop state), and over_limit = ~tracker_ok.
    from uavcine.model.shots import ShotType
    from uavcine.postflight.replay import judge_stretch

    opt = ReplayOptions(sigma=0.3)  # the tools' defaults: tracker rule, KCF, kf-cv
    assert (opt.rule, opt.tracker, opt.q_estimator) == ("tracker", "kcf", "kf-cv")
    p = _weaving_clip(rate=9.0)  # a dodge fast enough for KCF to lose a close-up
    drone = p + np.array([0.0, -25.0, 8.0])
    first = judge_stretch(drone, p, np.full(len(p), np.nan), opt)
    focal = np.concatenate([[np.nan] * 3, first["f_s_CU_m"]])
    cols = judge_stretch(drone, p, focal, opt)
    np.testing.assert_allclose(cols["coverage_used"], ShotType.CU.coverage, rtol=1e-9)
    np.testing.assert_allclose(cols["focal_m"], first["f_s_CU_m"], rtol=1e-9)
    np.testing.assert_allclose(cols["f_max_m"], first["f_max_CU_m"], rtol=1e-9)
    np.testing.assert_allclose(cols["p_fail"], first["p_fail_CU"], rtol=1e-7, atol=1e-12)
    np.testing.assert_array_equal(cols["over_limit"], cols["focal_m"] > cols["f_max_m"])
    np.testing.assert_array_equal(cols["over_limit"], ~first["ok_CU"])
    assert 0 < np.count_nonzero(cols["over_limit"]) < len(p) - 3


def test_rules_differ_and_p_fail_follows_sigma() -> None:
    t = np.arange(0, 20, 0.05)
    subject = _fixes(t, 3 * np.sin(1.5 * t), 6 * t, 0 * t, "follow_target")
    drone = _fixes(t, 0 * t + 25, 6 * t, 8 + 0 * t, "vehicle_global_position")
    log = _log(drone, subject)
    tracker = replay(log, subject, options=ReplayOptions(sigma=0.1))
    paper = replay(log, subject, options=ReplayOptions(rule="paper", tracker="paper", sigma=0.1))
    noisy = replay(log, subject, options=ReplayOptions(sigma=1.0))
    tl = tracker.timeline
    assert not np.allclose(tl["f_max_CU_m"], paper.timeline["f_max_CU_m"])
    assert (tl["prev_offset_per_m"][1:] > 0).any() and (
        paper.timeline["prev_offset_per_m"] == 0
    ).all()
    assert noisy.timeline["p_fail_CU"].mean() > tl["p_fail_CU"].mean()
    s = summary(tracker)
    assert (s["rule"], s["tracker"], s["q_estimator"], s["sigma_m"]) == (
        "tracker",
        "kcf",
        "kf-cv",
        0.1,
    )
    assert 0 <= s["mean_p_fail"] <= 1 and all("mean_p_fail" in x for x in s["shots"])


def test_cli_rule_options_and_their_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _register()
    flight = tmp_path / "follow.ulg"
    _follow_ulog(flight)
    out = tmp_path / "out"
    args = ["replay", str(flight), "--out", str(out), "--no-report", "--json", "-"]
    main([*args, "--rule", "paper", "--tracker", "MOSSE", "--q-estimator", "polyfit-7"])
    s = json.loads(capsys.readouterr().out)
    assert (s["rule"], s["tracker"], s["q_estimator"]) == ("paper", "mosse", "polyfit-7")
    with (out / "timeline.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {"p_fail", "prev_offset_per_m", "box_u_px", "r_max_px", "p_fail_CU"} <= set(rows[0])
    assert all(0 <= float(r["p_fail"]) <= 1 for r in rows)
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "timeline.csv"]
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    for option, bad in (
        ("--rule", "psychic"),
        ("--tracker", "hawkeye"),
        ("--q-estimator", "kf-zz"),
        ("--sigma", "-1"),
    ):
        with pytest.raises(SystemExit) as exc:
            main(["replay", str(flight), "--out", str(out), option, bad])
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and option in err[0], err
        # Nothing half-written: the earlier outputs are untouched, no temporary file is left.
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_clip_groups_do_not_change_the_result(monkeypatch: pytest.MonkeyPatch) -> None:
    # The closed loop runs the shot types' clips in groups (memory): any grouping, same numbers.
    import uavcine.postflight.replay_judge as replay_module

    p = _weaving_clip()
    drone = p + np.array([0.0, -25.0, 8.0])
    focal = np.full(len(p), 0.02)
    whole = replay_module.judge_stretch(drone, p, focal, ReplayOptions())
    monkeypatch.setattr(replay_module, "CLIP_FRAMES", 1)  # one clip per run
    single = replay_module.judge_stretch(drone, p, focal, ReplayOptions())
    assert whole.keys() == single.keys()
    for key, value in whole.items():
        np.testing.assert_array_equal(single[key], value, err_msg=key)


def test_cli_govern_writes_a_zoom_schedule_and_mavlink(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """replay --govern: the schedule's fixed policy is the requested shot; smooth lowers the
    mean P(failure) with the paper's radius (its border factor k shrinks R at tight shots); the
    MAVLink file reads back as one zoom command per move."""
    from pymavlink import mavutil

    _register()
    base = ["replay", str(DEMO_FLIGHT), "--target", str(DEMO_SUBJECT), "--no-report"]
    base += ["--rule", "paper", "--tracker", "paper", "--govern-shot", "CU", "--json", "-"]
    main([*base, "--out", str(tmp_path / "f"), "--govern", "fixed"])
    fixed = json.loads(capsys.readouterr().out)["governor"]
    assert fixed["mean_p_fail"] == fixed["mean_p_fail_requested"]
    tlog = tmp_path / "zoom.tlog"
    main([*base, "--out", str(tmp_path / "s"), "--govern", "smooth", "--mavlink", str(tlog)])
    smooth = json.loads(capsys.readouterr().out)["governor"]
    assert smooth["mean_p_fail"] < 0.5 * smooth["mean_p_fail_requested"]
    assert smooth["fidelity"] < fixed["fidelity"] and smooth["switches_per_min"] > 0
    with (tmp_path / "s" / "zoom_schedule.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    conn = mavutil.mavlink_connection(str(tlog))
    cmds = []
    while (msg := conn.recv_match(type="COMMAND_LONG")) is not None:
        cmds.append(msg)
    assert cmds and all(m.command == 531 and m.param1 == 3 for m in cmds)  # SET_CAMERA_ZOOM, focal
    assert cmds[0].param2 == pytest.approx(1e3 * float(rows[0]["governed_focal_m"]), rel=1e-6)
    for bad, message in (
        (["--govern", "oracle"], "--govern: 'oracle' is not a policy for a real flight"),
        (["--mavlink", str(tmp_path / "x.tlog")], "--mavlink needs --govern POLICY"),
    ):
        with pytest.raises(SystemExit) as exc:
            main([*base, "--out", str(tmp_path / "bad"), *bad])
        assert exc.value.code == 2 and message in capsys.readouterr().err

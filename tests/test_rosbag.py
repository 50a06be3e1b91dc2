"""ROS 2 bags in (both storages, written here with rosbags), Foxglove MCAP out (read back with
the mcap reader): the replay of a bag equals the one of the same fixes given as a ULog or as a
flight log built from the same numbers; bad bags end in one line, exit 2."""

from __future__ import annotations

import json
import math
import shutil
import sqlite3
import sys
from pathlib import Path

import numpy as np
import pytest

from clirun import run_cli
from flightlog_writers import write_ulog
from rosbag_writers import (
    camera_info,
    detection,
    detections,
    geopoint,
    navsatfix,
    pose,
    px4,
    quaternion,
    write_bag,
)
from uavcine.cli.replay import run_replay
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.postflight.replay import ReplayOptions, replay
from uavcine.postflight.replay_pointing import gimbal_pitch
from uavcine.postflight.replay_tracker import tracker_agreement
from uavcine.sources.altref import AltRef
from uavcine.sources.detect import detect_format, read_flight
from uavcine.sources.flight import Fixes, FlightError, FlightLog, Series
from uavcine.sources.ros_messages import frd_ned_from_flu_enu

LAT0, LON0 = 47.0, 8.0
M_PER_DEG = 111_195.0  # metres per degree of latitude (spherical Earth; only a scale here)
T0_NS = 1_700_000_000_250_000_000  # a ROS (Unix) clock: 2023-11-14
ORIGIN_NS = 1_700_000_000 * 10**9  # its whole second before the first message
PITCH = math.radians(-30.0)  # the gimbal looks 30 deg down


def _flight(n: int = 150, dt: float = 0.1) -> dict[str, np.ndarray]:
    """A subject riding north at 4 m/s, weaving 3 m east and west, the drone 10 m behind and
    5 m above it; a zoom ramp from 10 to 120 mm (f_x [px] of the Z30's 2.9 um pixels); boxes
    lost for 8 <= t < 10 s."""
    t = np.arange(n) * dt
    lat = LAT0 + 4 * t / M_PER_DEG
    return {
        "t": t,
        "ns": T0_NS + np.round(t * 1e9).astype(np.int64),
        "sub_lat": lat,
        "drone_lat": lat - 10 / M_PER_DEG,
        "lon": LON0 + 0 * t,
        "sub_lon": LON0 + 3 * np.sin(2 * t) / (M_PER_DEG * math.cos(math.radians(LAT0))),
        "sub_alt": 500 + 0 * t,
        "drone_alt": 505 + 0 * t,
        "fx_px": np.linspace(10e-3, 120e-3, n) / ZENMUSE_Z30.pixel_width,
        "box_ok": (t < 8) | (t >= 10),
    }


def _ros_gimbal() -> tuple[float, float, float, float]:
    """Facing north (ROS yaw 90 deg), pitched 30 deg down (about FLU's y, the left axis)."""
    yaw = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))
    pitch = (math.cos(-PITCH / 2), 0.0, math.sin(-PITCH / 2), 0.0)
    w1, x1, y1, z1 = yaw
    w2, x2, y2, z2 = pitch
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def _ros_bag(path: Path, storage: str, f: dict[str, np.ndarray] | None = None) -> Path:
    f = f if f is not None else _flight()
    ns = [int(v) for v in f["ns"]]
    q = _ros_gimbal()
    topics = {
        "/mavros/global_position/global": (
            "sensor_msgs/msg/NavSatFix",
            [
                (t, navsatfix(t, la, lo, al))
                for t, la, lo, al in zip(ns, f["drone_lat"], f["lon"], f["drone_alt"], strict=True)
            ],
        ),
        "/target/fix": (
            "sensor_msgs/msg/NavSatFix",
            [
                (t, navsatfix(t, la, lo, al))
                for t, la, lo, al in zip(ns, f["sub_lat"], f["sub_lon"], f["sub_alt"], strict=True)
            ],
        ),
        "/camera/camera_info": (
            "sensor_msgs/msg/CameraInfo",
            [(t, camera_info(t, fx)) for t, fx in zip(ns, f["fx_px"], strict=True)],
        ),
        "/gimbal/attitude": (
            "geometry_msgs/msg/QuaternionStamped",
            [(t, quaternion(t, q)) for t in ns[::2]],
        ),
        "/tracker/detections": (
            "vision_msgs/msg/Detection2DArray",
            [
                (t, detections(t, (960.0, 540.0, 40.0, 90.0) if ok else None))
                for t, ok in zip(ns, f["box_ok"], strict=True)
            ],
        ),
    }
    return write_bag(path, topics, storage=storage)


def _same_fixes_log(path: Path, f: dict[str, np.ndarray]) -> tuple[FlightLog, Fixes]:
    """The bag's numbers as a flight log built directly (NavSatFix: above the ellipsoid)."""
    t = (f["ns"] - ORIGIN_NS) / 1e9  # the bag's clock since its whole second
    drone = Fixes(
        t,
        f["drone_lat"],
        f["lon"],
        f["drone_alt"],
        AltRef.ELLIPSOID,
        "/mavros/global_position/global",
    )
    subject = Fixes(t, f["sub_lat"], f["sub_lon"], f["sub_alt"], AltRef.ELLIPSOID, "/target/fix")
    focal = Series(
        t, (f["fx_px"] * ZENMUSE_Z30.pixel_width)[:, None], ("focal_m",), "m", "/camera/camera_info"
    )
    q = frd_ned_from_flu_enu(np.array([_ros_gimbal()] * len(t[::2])))
    gimbal = Series(t[::2], q, ("qw", "qx", "qy", "qz"), "1", "/gimbal/attitude")
    log = FlightLog(
        path,
        "ROS 2 bag",
        drone,
        subject,
        gimbal=gimbal,
        focal_m=focal,
        utc_offset_s=T0_NS // 10**9 * 1.0,
    )
    return log, subject


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_bag_replay_equals_the_replay_of_the_same_fixes(tmp_path: Path, storage: str) -> None:
    f = _flight()
    bag = _ros_bag(tmp_path / "flight", storage)
    assert detect_format(bag) == "rosbag2"
    store = next(bag.glob("*.db3" if storage == "sqlite3" else "*.mcap"))
    assert detect_format(store) == "rosbag2"  # the storage file alone, by its first bytes
    log = read_flight(bag)
    assert log.format == "ROS 2 bag" and log.utc_offset_s == 1_700_000_000.0
    assert log.vehicle.alt_ref == AltRef.ELLIPSOID and log.subject is not None
    np.testing.assert_array_equal(log.vehicle.time_s, (f["ns"] - ORIGIN_NS) / 1e9)
    # f = f_x * pixel pitch (the CameraInfo is 1920 px wide, as the Z30 model)
    np.testing.assert_allclose(log.focal_m.values[:, 0], f["fx_px"] * 2.9e-6, rtol=1e-15)
    np.testing.assert_allclose(gimbal_pitch(log.gimbal), PITCH, atol=1e-12)
    assert log.boxes is not None
    np.testing.assert_array_equal(np.isnan(log.boxes.values[:, 0]), ~f["box_ok"])
    notes = "\n".join(log.notes)
    for line in (
        "drone from /mavros/global_position/global (sensor_msgs/msg/NavSatFix",
        "subject from /target/fix",
        "gimbal attitude from /gimbal/attitude",
        "focal length from /camera/camera_info",
        "tracker boxes from /tracker/detections (vision_msgs/msg/Detection2DArray): 20 of 150",
    ):
        assert line in notes

    opt = ReplayOptions()
    got = replay(log, log.subject, options=opt)
    ref_log, ref_subject = _same_fixes_log(bag, f)
    ref = replay(ref_log, ref_subject, options=opt)
    assert got.timeline.keys() == ref.timeline.keys()
    for k, v in ref.timeline.items():
        np.testing.assert_array_equal(got.timeline[k], v, err_msg=k)
    assert got.over_limit_frames > 0  # the zoom ramp ends beyond f_max: something to judge

    found = tracker_agreement(got)
    assert found is not None
    lost, counts = found
    t_lost = got.timeline["t_s"][lost]
    assert t_lost.min() >= 0.25 + 8 - 0.05 and t_lost.max() <= 0.25 + 10 - 0.05 + 1e-9
    assert counts.lost == lost.sum() == pytest.approx(60, abs=2)  # 2 s at 30 fps
    assert counts.flagged_lost + counts.missed == counts.lost
    assert counts.flagged_lost + counts.flagged_kept == got.over_limit_frames


def test_both_storages_replay_alike(tmp_path: Path) -> None:
    a = run_replay(_ros_bag(tmp_path / "a", "sqlite3"))
    b = run_replay(_ros_bag(tmp_path / "b", "mcap"))
    for k, v in a.timeline.items():
        np.testing.assert_array_equal(b.timeline[k], v, err_msg=k)
    assert any(n.startswith("tracker (/tracker/detections): lost in 60 of") for n in a.notes)


def _px4_clock_us(t: np.ndarray) -> np.ndarray:
    """PX4 boot-clock stamps [us] for times ``t`` [s] that a ULog and a bag read alike."""
    # A jitter of 0..6 ms keeps the span off a whole number of frames: there the resampling
    # grid's floor drops the last frame for a 1-ulp shorter span (us * 1e-6 vs ns / 1e9).
    us = (t * 1e6 + 1e6).astype(np.int64) + 3000 * (np.arange(len(t)) % 3)
    # Times both readers turn into the same double (the ULog's us * 1e-6, the bag's ns / 1e9):
    # the replay's 0.1 s binning of dense fixes moves a fix to the next bin for one ulp.
    for i in range(us.size):
        while int(us[i]) * 1e-6 != int(us[i]) * 1000 / 1e9:
            us[i] += 1
    return us


def _assert_same_timeline(got: dict[str, np.ndarray], want: dict[str, np.ndarray]) -> None:
    """Every column of ``want`` in ``got``: floats within 1e-9, the others equal."""
    for k, v in want.items():
        if v.dtype.kind == "f":
            np.testing.assert_allclose(got[k], v, rtol=1e-9, atol=1e-9, err_msg=k)
        else:
            np.testing.assert_array_equal(got[k], v, err_msg=k)


def test_px4_bag_replays_as_the_same_ulog(tmp_path: Path) -> None:
    """px4_msgs topics in a bag (as PX4's uXRCE-DDS bridge publishes them) and the same
    numbers in a ULog give the same replay."""
    f = _flight()
    us = _px4_clock_us(f["t"])
    und = 48.0  # geoid separation: alt_ellipsoid - alt
    q = frd_ned_from_flu_enu(np.array([_ros_gimbal()]))[0]
    pos = [("uint64_t", "timestamp"), ("double", "lat"), ("double", "lon"), ("float", "alt")]
    n = len(us)
    write_ulog(
        tmp_path / "f.ulg",
        {
            "vehicle_global_position": (
                [*pos, ("float", "alt_ellipsoid")],
                np.column_stack(
                    [us, f["drone_lat"], f["lon"], f["drone_alt"], f["drone_alt"] + und]
                ),
            ),
            "follow_target": (
                pos,
                np.column_stack([us, f["sub_lat"], f["sub_lon"], f["sub_alt"] + und]),
            ),
            "gimbal_device_attitude_status": (
                [("uint64_t", "timestamp"), *(("float", f"q[{i}]") for i in range(4))],
                np.column_stack([us, *(np.full(n, np.float32(c)) for c in q)]),
            ),
        },
    )
    ns = [int(u) * 1000 for u in us]  # a bag on PX4's boot clock (no ROS time: simulated)
    rows = list(
        zip(
            ns,
            f["drone_lat"],
            f["lon"],
            f["drone_alt"],
            f["sub_lat"],
            f["sub_lon"],
            f["sub_alt"],
            strict=True,
        )
    )
    topics = {
        "/fmu/out/vehicle_global_position": (
            "px4_msgs/msg/VehicleGlobalPosition",
            [
                (t, px4("VehicleGlobalPosition", t, lat=a, lon=lo, alt=h, alt_ellipsoid=h + und))
                for t, a, lo, h, _, _, _ in rows
            ],
        ),
        "/fmu/out/follow_target": (
            "px4_msgs/msg/FollowTarget",
            [
                (t, px4("FollowTarget", t, lat=sa, lon=so, alt=sh + und))
                for t, _, _, _, sa, so, sh in rows
            ],
        ),
        "/fmu/out/gimbal_device_attitude_status": (
            "px4_msgs/msg/GimbalDeviceAttitudeStatus",
            [
                (t, px4("GimbalDeviceAttitudeStatus", t, q=np.asarray(q, dtype=np.float32)))
                for t in ns
            ],
        ),
    }
    bag = write_bag(tmp_path / "px4", topics, storage="mcap")
    from_bag = run_replay(bag)
    from_ulog = run_replay(tmp_path / "f.ulg")
    assert from_bag.log.utc_offset_s is None and from_bag.subject_source == "/fmu/out/follow_target"
    assert "the geoid separation" in "\n".join(from_bag.log.notes)
    _assert_same_timeline(from_bag.timeline, from_ulog.timeline)


def test_px4_local_position_bag_replays_as_the_same_ulog(tmp_path: Path) -> None:
    """The drone as px4_msgs/VehicleLocalPosition (NED about its AMSL reference, as PX4 publishes
    it without a global fix) replays as the same numbers in a ULog's vehicle_local_position."""
    import pymap3d

    f = _flight()
    us = _px4_clock_us(f["t"])
    ref_alt = float(np.float32(f["drone_alt"][0] - 5.0))
    n, e, d = (
        np.asarray(v, dtype=np.float32)
        for v in pymap3d.geodetic2ned(f["drone_lat"], f["lon"], f["drone_alt"], LAT0, LON0, ref_alt)
    )
    sub = np.column_stack([us, f["sub_lat"], f["sub_lon"], f["sub_alt"] + 48.0])
    pos = [("uint64_t", "timestamp"), ("double", "lat"), ("double", "lon"), ("float", "alt")]
    local = [("uint64_t", "timestamp"), ("bool", "xy_global"), ("float", "x"), ("float", "y")]
    local += [("float", "z"), ("double", "ref_lat"), ("double", "ref_lon"), ("float", "ref_alt")]
    ones = np.ones(len(us))
    rows = np.column_stack([us, ones, n, e, d, LAT0 * ones, LON0 * ones, ref_alt * ones])
    write_ulog(
        tmp_path / "f.ulg",
        {"vehicle_local_position": (local, rows), "follow_target": (pos, sub)},
    )
    ns = [int(u) * 1000 for u in us]
    drone = [
        (t, px4("VehicleLocalPosition", t, xy_global=True, x=float(x), y=float(y), z=float(z),
                ref_lat=LAT0, ref_lon=LON0, ref_alt=ref_alt))
        for t, x, y, z in zip(ns, n, e, d, strict=True)
    ]  # fmt: skip
    target = [
        (t, px4("FollowTarget", t, lat=r[1], lon=r[2], alt=r[3]))
        for t, r in zip(ns, sub, strict=True)
    ]
    topics = {
        "/fmu/out/vehicle_local_position": ("px4_msgs/msg/VehicleLocalPosition", drone),
        "/fmu/out/follow_target": ("px4_msgs/msg/FollowTarget", target),
    }
    from_bag = run_replay(write_bag(tmp_path / "px4", topics, storage="mcap"))
    from_ulog = run_replay(tmp_path / "f.ulg")
    assert from_bag.log.vehicle.alt_ref is AltRef.AMSL
    _assert_same_timeline(from_bag.timeline, from_ulog.timeline)


def test_mcap_out_is_readable_and_on_the_bags_clock(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations
    from mcap.reader import make_reader

    bag = _ros_bag(tmp_path / "flight", "mcap")
    out = tmp_path / "verdicts.mcap"
    code, _, err = run_cli(
        capsys,
        "replay",
        str(bag),
        "--out",
        str(tmp_path / "o"),
        "--no-report",
        "--mcap",
        str(out),
        "--govern",
        "fixed",
    )
    assert code == 1, err  # the zoom ramp goes over f_max
    rep = run_replay(bag)
    tl = rep.timeline
    with out.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        counts = {
            c.topic: summary.statistics.channel_message_counts[c.id]
            for c in summary.channels.values()
        }
        topics = {
            "/uavcine/verdict",
            "/uavcine/governor",
            "/uavcine/annotations",
            "/uavcine/camera_calibration",
        }
        topics |= {f"/uavcine/shot/{s.value}" for s in rep.shots}
        assert counts == dict.fromkeys(topics, len(tl["t_s"]))
        verdicts = [
            (m.log_time, json.loads(m.data))
            for _, _, m in reader.iter_messages(topics=["/uavcine/verdict"])
        ]
        ann = [
            ImageAnnotations.FromString(m.data)
            for _, _, m in reader.iter_messages(topics=["/uavcine/annotations"])
        ]
        ms = [json.loads(m.data) for _, _, m in reader.iter_messages(topics=["/uavcine/shot/MS"])]
    expect_ns = 1_700_000_000 * 10**9 + np.round(tl["t_s"] * 1e9).astype(np.int64)
    np.testing.assert_array_equal([t for t, _ in verdicts], expect_ns)
    assert [v["f_max_m"] for _, v in verdicts] == tl["f_max_m"].tolist()
    assert [v["over_limit"] for _, v in verdicts] == tl["over_limit"].tolist()
    assert [v["tracker_lost"] for _, v in verdicts].count(True) == 60
    assert [m["f_s_m"] for m in ms] == tl["f_s_MS_m"].tolist()
    k = int(np.flatnonzero(tl["over_limit"])[0])
    circle = ann[k].circles[0]
    assert circle.diameter == pytest.approx(2 * tl["r_max_px"][k])
    assert circle.position.x == pytest.approx(960 + tl["box_u_px"][k])
    assert circle.outline_color.r > 0.5 > circle.outline_color.g  # red: the tracker would lose it
    assert ann[k].points[0].points[0].x == 960 and ann[k].points[0].points[0].y == 540
    first = out.read_bytes()
    out.unlink()
    code, _, _ = run_cli(
        capsys,
        "replay",
        str(bag),
        "--out",
        str(tmp_path / "o2"),
        "--no-report",
        "--mcap",
        str(out),
        "--govern",
        "fixed",
    )
    assert out.read_bytes() == first  # no wall clock in it
    assert not list(tmp_path.glob(".*.tmp"))


def test_check_plan_mcap(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from mcap.reader import make_reader

    plan = Path(__file__).resolve().parents[1] / "examples" / "plan-synthetic.json"
    out = tmp_path / "plan.mcap"
    code, _, err = run_cli(
        capsys,
        "check-plan",
        str(plan),
        "--out",
        str(tmp_path / "o"),
        "--no-report",
        "--mcap",
        str(out),
    )
    assert code in (0, 1), err
    rows = (tmp_path / "o" / "timeline.csv").read_text().splitlines()
    with out.open("rb") as fh:
        got = [
            json.loads(m.data)
            for _, _, m in make_reader(fh).iter_messages(topics=["/uavcine/verdict"])
        ]
    assert len(got) == len(rows) - 1
    header = rows[0].split(",")
    first = dict(zip(header, rows[1].split(","), strict=True))
    assert got[0]["f_max_m"] == pytest.approx(float(first["f_max_m"]))
    assert got[0]["feasible"] == (first["feasible"] == "true")


def _error(capsys: pytest.CaptureFixture[str], *args: str) -> str:
    code, _, err = run_cli(capsys, "replay", *args)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("uavcine: error: "), err
    return lines[0]


def test_bad_bags_are_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = ["--out", str(tmp_path / "out")]
    empty = tmp_path / "empty.mcap"
    empty.touch()
    assert "empty file" in _error(capsys, str(empty), *out)

    good = _ros_bag(tmp_path / "good", "sqlite3")
    db3 = next(good.glob("*.db3"))
    cut = tmp_path / "cut.db3"
    cut.write_bytes(db3.read_bytes()[: db3.stat().st_size // 3])
    assert "ROS 2 bag unreadable" in _error(capsys, str(cut), *out)
    mgood = _ros_bag(tmp_path / "mgood", "mcap")
    mc = next(mgood.glob("*.mcap"))
    mcut = tmp_path / "cut.mcap"
    mcut.write_bytes(mc.read_bytes()[: mc.stat().st_size // 2])
    assert "ROS 2 bag" in _error(capsys, str(mcut), *out)

    only_info = write_bag(
        tmp_path / "info",
        {"/cam/info": ("sensor_msgs/msg/CameraInfo", [(T0_NS, camera_info(T0_NS, 5000.0))])},
    )
    assert "no drone position topic" in _error(capsys, str(only_info), *out)

    line = _error(capsys, str(good), "--topic", "drone=/nope", *out)
    assert "--topic drone=/nope: no such topic" in line
    assert "not one of" in _error(capsys, str(good), "--topic", "drone=/camera/camera_info", *out)
    assert "unknown role 'camera'" in _error(capsys, str(good), "--topic", "camera=/x", *out)
    assert "ROLE=NAME" in _error(capsys, str(good), "--topic", "drone", *out)
    alone = tmp_path / "alone"
    shutil.copytree(good, alone)
    # A bag without the subject (its storage file alone: metadata.yaml still counts the topic)
    with sqlite3.connect(next(alone.glob("*.db3"))) as con:
        (tid,) = con.execute("SELECT id FROM topics WHERE name = '/target/fix'").fetchone()
        con.execute("DELETE FROM messages WHERE topic_id = ?", (tid,))
        con.execute("DELETE FROM topics WHERE id = ?", (tid,))
    assert "--target" in _error(capsys, str(next(alone.glob("*.db3"))), *out)
    assert not (tmp_path / "out").exists()


def test_unknown_message_definition(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A bag without the definition of a px4_msgs type (a Humble SQLite bag keeps none)."""
    kind = "px4_msgs/msg/VehicleGlobalPosition"
    rows = [
        (
            T0_NS + k * 10**8,
            px4(
                "VehicleGlobalPosition",
                T0_NS + k * 10**8,
                lat=LAT0,
                lon=LON0,
                alt=5.0,
                alt_ellipsoid=53.0,
            ),
        )
        for k in range(5)
    ]
    path = write_bag(tmp_path / "nodef", {"/fmu/out/vehicle_global_position": (kind, rows)})
    with sqlite3.connect(next(path.glob("*.db3"))) as con:
        con.execute("DELETE FROM message_definitions")
    line = _error(capsys, str(path), "--out", str(tmp_path / "out"))
    assert f"the message definition of {kind} is neither in the bag nor a standard" in line


def test_without_the_ros_extra(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    bag = _ros_bag(tmp_path / "flight", "mcap")
    monkeypatch.setitem(sys.modules, "rosbags.highlevel", None)
    line = _error(capsys, str(bag), "--out", str(tmp_path / "out"))
    assert "needs the 'ros' extra: pip install 'uavcine[ros]'" in line
    monkeypatch.setitem(sys.modules, "mcap", None)
    plan = Path(__file__).resolve().parents[1] / "examples" / "plan-synthetic.json"
    code, _, err = run_cli(
        capsys,
        "check-plan",
        str(plan),
        "--out",
        str(tmp_path / "p"),
        "--mcap",
        str(tmp_path / "p.mcap"),
    )
    assert code == 2 and "needs the 'ros' extra" in err and not (tmp_path / "p").exists()


def test_topics_only_for_bags(tmp_path: Path) -> None:
    ulog = tmp_path / "f.ulg"
    write_ulog(
        ulog,
        {
            "vehicle_global_position": (
                [("uint64_t", "timestamp"), ("double", "lat"), ("double", "lon"), ("float", "alt")],
                np.array([[1, LAT0, LON0, 5.0], [2, LAT0, LON0, 5.0]]),
            )
        },
    )
    with pytest.raises(FlightError, match="--topic is for bags"):
        read_flight(ulog, topics={"drone": "/x"})


def test_the_shipped_bag_is_the_shipped_flight_and_subject() -> None:
    """src/uavcine/data/flightlogs/mavic_pro_bag (examples/make_example_bag.py) holds the SRT's
    fixes and the GPX subject's on their UTC times, and replays like the SRT with the GPX."""
    from uavcine.sources.detect import read_subject
    from uavcine.sources.srt import dji_camera, read_srt

    data = Path(__file__).resolve().parents[1] / "src" / "uavcine" / "data"
    mavic = dji_camera("mavic_pro").camera()  # f_x [px] is in its pixels (as --camera mavic_pro)
    bag = read_flight(data / "flightlogs" / "mavic_pro_bag", sensor=mavic)
    srt = read_srt(data / "flightlogs" / "mavic_pro.SRT")
    gpx, _ = read_subject(data / "examples" / "replay-subject.gpx")
    assert bag.utc_offset_s is not None and srt.utc_offset_s is not None and bag.subject is not None
    np.testing.assert_allclose(
        bag.vehicle.time_s + bag.utc_offset_s, srt.vehicle.time_s + srt.utc_offset_s, atol=1e-6
    )
    np.testing.assert_array_equal(bag.vehicle.lat_deg, srt.vehicle.lat_deg)
    np.testing.assert_array_equal(bag.vehicle.alt_m, srt.vehicle.alt_m)
    np.testing.assert_array_equal(bag.subject.lon_deg, gpx.lon_deg)
    np.testing.assert_allclose(bag.subject.time_s + bag.utc_offset_s, gpx.time_s, atol=1e-6)
    assert bag.focal_m is not None
    np.testing.assert_allclose(bag.focal_m.values, 26e-3 / 5.6)  # the Mavic Pro's fixed lens


def test_geopoint_pose_and_single_detections(tmp_path: Path) -> None:
    """GeoPointStamped positions, a PoseStamped gimbal, Detection2D boxes; header stamps on
    another clock than the receive times are not used; two drone candidates need --topic."""
    f = _flight(40)
    ns = [int(v) for v in f["ns"]]
    late = 3600 * 10**9  # header stamps an hour off the receive times: another clock
    topics = {
        "/uav/geo": (
            "geographic_msgs/msg/GeoPointStamped",
            [
                (t, geopoint(t + late, a, LON0, 505.0))
                for t, a in zip(ns, f["drone_lat"], strict=True)
            ],
        ),
        "/uav/fix2": (
            "sensor_msgs/msg/NavSatFix",
            [
                (t, navsatfix(t, a, LON0, 505.0, status=-1))
                for t, a in zip(ns, f["drone_lat"], strict=True)
            ],
        ),
        "/rider/geo": (
            "geographic_msgs/msg/GeoPointStamped",
            [(t, geopoint(t, a, LON0, 500.0)) for t, a in zip(ns, f["sub_lat"], strict=True)],
        ),
        "/gimbal/pose": (
            "geometry_msgs/msg/PoseStamped",
            [(t, pose(t, _ros_gimbal())) for t in ns],
        ),
        "/det": (
            "vision_msgs/msg/Detection2D",
            [
                (t, detection(t, (10.0, 20.0, 0.0 if k % 2 else 30.0, 40.0)))
                for k, t in enumerate(ns)
            ],
        ),
    }
    bag = write_bag(tmp_path / "geo", topics)
    with pytest.raises(FlightError, match=r"several drone topics \(/uav/fix2, /uav/geo\)"):
        read_flight(bag)
    log = read_flight(bag, topics={"drone": "/uav/geo"})
    assert log.subject is not None and log.subject.source == "/rider/geo"
    assert log.subject.alt_ref == AltRef.ELLIPSOID
    np.testing.assert_array_equal(log.vehicle.time_s, (f["ns"] - ORIGIN_NS) / 1e9)
    assert "/uav/geo: header stamps on another clock" in "\n".join(log.notes)
    np.testing.assert_allclose(gimbal_pitch(log.gimbal), PITCH, atol=1e-12)
    assert log.boxes is not None
    np.testing.assert_array_equal(log.boxes.values[0], [10.0, 20.0, 30.0, 40.0])
    assert np.isnan(log.boxes.values[1]).all()  # a zero-size box: the tracker reported none
    with pytest.raises(FlightError, match="/uav/fix2: no valid fix"):  # STATUS_NO_FIX throughout
        read_flight(bag, topics={"drone": "/uav/fix2"})


def test_the_core_does_not_need_the_ros_extra(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import subprocess

    code = (
        "import sys, uavcine.cli.app, uavcine.sources.detect; "
        "print(','.join(m for m in ('rosbags', 'mcap', 'foxglove_schemas_protobuf') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
    for name in ("rosbags", "rosbags.highlevel", "mcap", "foxglove_schemas_protobuf"):
        monkeypatch.setitem(sys.modules, name, None)
    f = _flight()
    us = (f["t"] * 1e6 + 1e6).astype(np.int64)
    pos = [("uint64_t", "timestamp"), ("double", "lat"), ("double", "lon"), ("float", "alt")]
    write_ulog(
        tmp_path / "f.ulg",
        {
            "vehicle_global_position": (
                pos,
                np.column_stack([us, f["drone_lat"], f["lon"], f["drone_alt"]]),
            ),
            "follow_target": (pos, np.column_stack([us, f["sub_lat"], f["sub_lon"], f["sub_alt"]])),
        },
    )
    assert len(run_replay(tmp_path / "f.ulg").timeline["t_s"]) > 400

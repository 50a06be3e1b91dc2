"""A MAVLink telemetry log's recorded zoom (CAMERA_FOV_STATUS.hfov, CAMERA_SETTINGS.zoomLevel,
CAMERA_INFORMATION's sensor size) read as the focal length the replay judges (issue 21)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from clirun import run_cli
from flightlog_writers import write_tlog
from test_flightlogs import tlog_messages
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.sources.detect import read_flight

T0 = 1_700_000_000.0
WIDTH_MM = 1920 * 2.9e-3  # the Z30's 5.568 mm wide video area


def _hfov(f_mm: float, width_mm: float = WIDTH_MM) -> float:
    return 2 * math.degrees(math.atan(width_mm / 2 / f_mm))  # an independent pinhole


def fov_messages(f_mm: list[float], *, info: bool) -> list[tuple[float, object]]:
    out = []
    for k, f in enumerate(f_mm):
        q = [1.0, 0.0, 0.0, 0.0]
        msg = mav.MAVLink_camera_fov_status_message(
            int(k * 1000), 0, 0, 0, 0, 0, 0, q, _hfov(f), _hfov(f) * 9 / 16
        )
        out.append((T0 + k * 1.0 + 0.005, msg))
    if info:
        out.append((T0, mav.MAVLink_camera_information_message(
            0, b"DJI".ljust(32, b"\0"), b"Z30".ljust(32, b"\0"), 0, 4.3, WIDTH_MM, 3.13,
            1920, 1080, 0, 0, 0, b"",
        )))  # fmt: skip
    return out


def test_the_reader_keeps_the_zoom_as_logged(tmp_path: Path) -> None:
    path = tmp_path / "zoom.tlog"
    write_tlog(path, sorted(tlog_messages() + fov_messages([10.0] * 10 + [100.0] * 10, info=True),
                            key=lambda m: m[0]))  # fmt: skip
    log = read_flight(path)
    assert log.zoom is not None and log.zoom.columns == ("hfov_deg",)
    assert log.zoom.source == "CAMERA_FOV_STATUS" and len(log.zoom.time_s) == 20
    assert log.sensor_width_m == pytest.approx(WIDTH_MM * 1e-3, rel=1e-6)
    assert log.focal_m is None  # the focal length needs the camera: the replay's


def test_replay_judges_the_recorded_field_of_view(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "zoom.tlog"
    write_tlog(path, sorted(tlog_messages() + fov_messages([10.0] * 10 + [100.0] * 10, info=True),
                            key=lambda m: m[0]))  # fmt: skip
    out = tmp_path / "out"
    code, stdout, _ = run_cli(capsys, "replay", str(path), "--out", str(out), "--no-report",
                              "--json", "-")  # fmt: skip
    s = json.loads(stdout)
    assert code in (0, 1) and s["focal_recorded"] is True
    assert any("CAMERA_FOV_STATUS.hfov and the logged sensor width" in n for n in s["notes"])
    with open(out / "timeline.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    used = np.array([float(r["focal_used_m"]) for r in rows if r["focal_used_m"]])
    # 10 mm for the first 10 s, 100 mm after (the log's 1 Hz steps, interpolated between).
    assert used.min() == pytest.approx(0.010, rel=1e-5)
    assert used.max() == pytest.approx(0.100, rel=1e-5)


def test_replay_takes_the_zoom_level_in_percent(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    settings = [
        (T0 + k + 0.005, mav.MAVLink_camera_settings_message(int(k * 1000), 2, 50.0, math.nan))
        for k in range(20)
    ]
    path = tmp_path / "level.tlog"
    write_tlog(path, sorted(tlog_messages() + settings, key=lambda m: m[0]))
    out = tmp_path / "out"
    code, stdout, _ = run_cli(capsys, "replay", str(path), "--out", str(out), "--no-report",
                              "--json", "-")  # fmt: skip
    s = json.loads(stdout)
    assert code in (0, 1) and s["focal_recorded"] is True
    assert any("CAMERA_SETTINGS.zoomLevel, linear over" in n for n in s["notes"])
    with open(out / "timeline.csv", newline="") as fh:
        used = {round(float(r["focal_used_m"]), 9) for r in csv.DictReader(fh) if r["focal_used_m"]}
    mid = (ZENMUSE_Z30.focal_min + ZENMUSE_Z30.focal_max) / 2  # 50 % of 4.3-129 mm
    assert used == {round(mid, 9)}

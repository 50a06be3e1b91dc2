"""The governor's MAVLink zoom commands (uavcine.onboard.mavlink), read back with
pymavlink's own decoder: the command, the zoom type and its value as the spec defines them."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink

from clirun import run_cli
from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.onboard.mavlink import (
    MAV_COMP_ID_CAMERA,
    ZOOM_TYPES,
    write_zoom_tlog,
    zoom_commands,
    zoom_value,
)


def read_back(path: Path) -> list[object]:
    conn = mavutil.mavlink_connection(str(path))
    got = []
    while (msg := conn.recv_match(type="COMMAND_LONG")) is not None:
        got.append(msg)
    return got


def test_zoom_types_are_the_spec_values() -> None:
    # CAMERA_ZOOM_TYPE in MAVLink's common.xml: 2 range [%], 3 focal length [mm], 4 hfov [deg].
    assert ZOOM_TYPES == {"range": 2, "focal-length": 3, "hfov": 4}
    assert mavlink.enums["CAMERA_ZOOM_TYPE"][ZOOM_TYPES["range"]].name == "ZOOM_TYPE_RANGE"
    assert mavlink.enums["CAMERA_ZOOM_TYPE"][4].name == "ZOOM_TYPE_HORIZONTAL_FOV"
    names = {"range": "RANGE", "focal-length": "FOCAL_LENGTH", "hfov": "HORIZONTAL_FOV"}
    assert {k: getattr(mavlink, f"ZOOM_TYPE_{v}") for k, v in names.items()} == ZOOM_TYPES
    assert MAV_COMP_ID_CAMERA == mavlink.MAV_COMP_ID_CAMERA


@pytest.mark.parametrize("zoom_type", list(ZOOM_TYPES))
def test_each_zoom_type_reads_back_with_pymavlink(tmp_path: Path, zoom_type: str) -> None:
    cam = ZENMUSE_Z30
    focal = [cam.focal_min, 0.040, cam.focal_max]
    cmds = zoom_commands([0.0, 1.0, 2.0], focal, start_us=1_700_000_000_000_000)
    path = tmp_path / "zoom.tlog"
    assert write_zoom_tlog(path, cmds, camera=cam, zoom_type=zoom_type) == 3
    got = read_back(path)
    assert [m.command for m in got] == [mavlink.MAV_CMD_SET_CAMERA_ZOOM] * 3
    assert all(m.param1 == ZOOM_TYPES[zoom_type] for m in got)
    assert all(m.param3 == 0 and math.isnan(m.param4) and math.isnan(m.param7) for m in got)
    assert all(m.target_component == mavlink.MAV_COMP_ID_CAMERA for m in got)
    values = [m.param2 for m in got]  # float32 on the wire
    if zoom_type == "range":
        # The percentage of the range, linear in f: 0 at 4.3 mm, 100 at 129 mm.
        expected = [0.0, 100 * (40.0 - 4.3) / (129.0 - 4.3), 100.0]
    elif zoom_type == "focal-length":
        expected = [4.3, 40.0, 129.0]
    else:
        # An independent pinhole: the Z30's 1920 x 2.9 um = 5.568 mm wide sensor.
        expected = [2 * math.degrees(math.atan(5.568 / 2 / f)) for f in (4.3, 40.0, 129.0)]
        assert values[0] > values[1] > values[2]  # zooming in narrows the view
    assert values == pytest.approx(expected, rel=1e-6)


def test_range_is_clipped_and_zero_for_a_fixed_lens() -> None:
    fixed = Camera(1920, 1080, 2.9e-6, 2.9e-6, 0.024, 0.024, name="fixed")
    assert zoom_value(24.0, fixed, "range") == 0.0
    assert zoom_value(200.0, ZENMUSE_Z30, "range") == 100.0
    with pytest.raises(ValueError, match="zoom_type: unknown zoom type 'percent'"):
        zoom_value(24.0, fixed, "percent")


def test_govern_zoom_type_range(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "zoom.tlog"
    args = ["govern", "--synthetic", "1", "--duration", "4", "--motion", "chase", "--policy",
            "smooth", "--clip-seconds", "10", "--mavlink", str(out)]  # fmt: skip
    code, _, err = run_cli(capsys, *args, "--zoom-type", "range")
    assert code == 0 and "range" in err
    got = read_back(out)
    assert got and all(m.param1 == mavlink.ZOOM_TYPE_RANGE for m in got)
    assert all(0.0 <= m.param2 <= 100.0 for m in got)
    code, _, err = run_cli(capsys, *args, "--zoom-type", "percent")
    assert code == 2 and "--zoom-type: unknown zoom type 'percent'" in err

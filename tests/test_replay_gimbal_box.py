"""The tracker's box from the gimbal's logged pointing (issue 18, item 2b).

Where the log records the gimbal's attitude, the replay's camera has that pitch (in the azimuth
of its aim), so the box at t (the tracker rule's a_t) is the subject's image in the camera as it
pointed. Checked on the synthetic PX4 Follow-Me log of ``test_replay_altitude`` (the drone 10 m
behind and 7 m above the walking subject) against the pinhole offset of the pitch error.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from test_replay_altitude import BEHIND, DRONE_UP, PHONE_UP, PITCH_DEG, follow_me_ulog
from uavcine.postflight.replay import ReplayOptions, replay
from uavcine.sources.detect import read_flight


def _timeline(tmp_path: Path, pitch_deg: float) -> dict[str, np.ndarray]:
    path = tmp_path / f"follow{pitch_deg:+.1f}.ulg"
    follow_me_ulog(path, pitch_deg=pitch_deg)
    log = read_flight(path)
    assert log.subject is not None and log.gimbal is not None
    return replay(log, log.subject, options=ReplayOptions()).timeline


def test_a_gimbal_on_the_subject_keeps_the_box_centred(tmp_path: Path) -> None:
    tl = _timeline(tmp_path, PITCH_DEG)
    level = tl["t_s"] > 15.0  # after the climb and the filter's start (a fixed gimbal pitch)
    assert np.abs(tl["box_v_px"][level]).max() < 2.0


@pytest.mark.parametrize("error_deg", [-6.0, 4.0])
def test_the_box_is_where_the_pitched_camera_saw_the_subject(
    tmp_path: Path, error_deg: float
) -> None:
    tl = _timeline(tmp_path, PITCH_DEG + error_deg)
    level = tl["t_s"] > 15.0
    # The subject is error_deg away from the optical axis in elevation: tan of it, in pixels
    # of the lens used (image y down: a camera pitched below the subject sees it above).
    from uavcine.model.camera import ZENMUSE_Z30

    elevation = math.atan2(PHONE_UP - DRONE_UP, BEHIND)
    off = math.radians(PITCH_DEG + error_deg) - elevation
    assert off == pytest.approx(math.radians(error_deg), abs=1e-9)
    expected = tl["focal_m"] * np.tan(off) / ZENMUSE_Z30.pixel_size[1]
    np.testing.assert_allclose(tl["box_v_px"][level], expected[level], rtol=0.01)
    assert np.abs(tl["box_u_px"][level]).max() < 2.0


def test_a_gimbal_off_the_subject_costs_the_tight_shots(tmp_path: Path) -> None:
    on = _timeline(tmp_path, PITCH_DEG)
    off = _timeline(tmp_path, PITCH_DEG - 6.0)
    assert on["ok_CU"].mean() > 0.9
    # 6 deg off the axis: outside a close-up's frame at 12 m, so the tracker had lost it.
    assert off["ok_CU"].mean() < 0.1
    assert (off["p_fail_CU"] >= on["p_fail_CU"] - 1e-12).all()

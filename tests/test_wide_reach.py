"""The reach of large ROIs on a wider canvas (uavcine.experiments.wide_reach)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clirun import run_cli
from uavcine.experiments.wide_reach import canvas_table, compare_canvases, wide_camera
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.shots import focal_length_for_coverage
from uavcine.vision import render_pixel_size


def test_the_wide_camera_keeps_the_calibrations_pixels_and_focal_length() -> None:
    cam = wide_camera((1920, 1080))
    assert (cam.width_px, cam.height_px) == (5760, 3240)
    narrow = render_pixel_size(ZENMUSE_Z30.pixel_size, ZENMUSE_Z30.image_size_px, (640, 360))
    wide = render_pixel_size(cam.pixel_size, cam.image_size_px, (1920, 1080))
    assert wide == pytest.approx(narrow)
    # The same ROI in pixels: coverage 0.85 of 360 lines is 0.85 / 3 of 1080, at the same f.
    f_n = focal_length_for_coverage(0.85, 30.0, 1.0, camera=ZENMUSE_Z30, exact=True)
    f_w = focal_length_for_coverage(0.85 / 3, 30.0, 1.0, camera=cam, exact=True)
    assert float(f_w) == pytest.approx(float(f_n), rel=1e-12)
    with pytest.raises(ValueError, match="16:9"):
        wide_camera((1000, 1000))


def test_on_the_wide_canvas_the_cu_roi_jumps_farther_with_the_same_radius() -> None:
    (row,) = compare_canvases(["mosse"], coverages=(0.85,), trials=3, n_boot=20)
    assert row.narrow.roi_radius_px == pytest.approx(row.wide.roi_radius_px, rel=0.02)
    assert row.narrow.roi_radius_px == pytest.approx(153, abs=3)
    # 640x360: at most ~1.1 r in the frame; 1920x1080: MOSSE's span, 4 r (stratum-limited).
    assert row.narrow.max_jump_px < 1.2 * row.narrow.roi_radius_px
    assert row.wide.max_jump_px > 2.0 * row.wide.roi_radius_px
    assert math.isfinite(row.model_px) and row.trials >= 4
    table = canvas_table([row])
    assert "| mosse | 0.85 | 153 |" in table
    assert set(np.unique([row.narrow.coverage, row.wide.coverage])) == {0.85}


def test_calibrate_canvas_refuses_bad_canvases(capsys: pytest.CaptureFixture[str]) -> None:
    for bad, what in (("1920", "WxH"), ("1000x1000", "16:9"), ("320x180", "16:9")):
        code, _, err = run_cli(capsys, "calibrate", "--canvas", bad)
        assert code == 2 and "--canvas" in err and what in err and "Traceback" not in err
    code, _, err = run_cli(capsys, "calibrate", "--canvas", "1920x1080", "--compare")
    assert code == 2 and "--canvas goes alone" in err

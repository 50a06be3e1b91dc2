"""The 3D scene's rolling shutter (``Scene3D.readout_s``): a vertical edge moving sideways leans
by its image speed times the readout over the frame's height; without motion, or with a global
shutter, the frame is the one of before."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

from uavcine.model.geometry import cam_from_wcs
from uavcine.vision.clip import Motion
from uavcine.vision.scene3d import PRESETS, Renderer3D, Scene3D
from uavcine.vision.scene3d.artefacts import shutter_bands
from uavcine.vision.texture import make_ground_texture

TEXTURE = make_ground_texture(0, size_px=256)
CAR = Scene3D(subject="car", clutter=False, shadows=False, exposure_s=0.0, noise_dn=0.0)
W, H = 320, 180
READOUT_S = 0.03
F = 0.02  # [m]: the car ~160 px wide at 30 m


def _edges(scene: Scene3D, speed: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Rows of the car and its silhouette's left and right columns per row, the car 30 m in
    front of a level camera and moving to the right at ``speed`` [m/s]; and the image speed
    [px/s] of its near vertical edges (depth 30 m - half its width)."""
    renderer = Renderer3D(output_size_px=(W, H), scene=scene, texture=TEXTURE)
    tgt = np.array([0.0, 30.0, renderer.ground_below(renderer.subject_radius)])
    cam = np.array([0.0, 0.0, tgt[2]])
    rot = cam_from_wcs(cam, tgt, 0.0)
    motion = Motion(np.zeros(3), np.zeros(3), np.array([speed, 0.0, 0.0]))
    frame = renderer.render(cam, rot, F, tgt, None, target_body_from_wcs=np.eye(3),
                            with_mask=True, motion=motion)  # fmt: skip
    assert frame.mask is not None
    rows = np.nonzero(frame.mask.any(axis=1))[0]
    left = np.array([np.argmax(frame.mask[v]) for v in rows])
    right = np.array([W - 1 - np.argmax(frame.mask[v, ::-1]) for v in rows])
    u_dot = renderer.intrinsics(F)[0, 0] * speed / (30.0 - 0.92)
    return rows, left, right, u_dot


def test_a_moving_vertical_edge_leans_by_speed_times_readout() -> None:
    """Row v sees the car t(v) = readout ((v + 1/2) / H - 1/2) after the frame's time, so each
    row's edges move by u_dot t(v) against the global shutter's: a lean of u_dot readout over
    the frame's height (one band per row: within a pixel; the default 8 bands: within half a
    band's step and a pixel)."""
    rows, left0, right0, u_dot = _edges(CAR, 25.0)
    assert rows.size > 40 and left0.min() > 10 and right0.max() < W - 10  # edges in the frame
    want = u_dot * READOUT_S * ((rows + 0.5) / H - 0.5)
    leans = []
    for slices, tol in ((H, 1.0), (8, u_dot * READOUT_S / 8 / 2 + 1.0)):
        scene = replace(CAR, readout_s=READOUT_S, shutter_slices=slices)
        rows_rs, left, right, _ = _edges(scene, 25.0)
        assert np.array_equal(rows_rs, rows)
        assert np.abs(left - left0 - want).max() <= tol
        assert np.abs(right - right0 - want).max() <= tol
        leans.append(np.polyfit(rows, left - left0, 1)[0] * H)
    lean = leans[0]  # one band per row
    assert lean == pytest.approx(u_dot * READOUT_S, rel=0.05)  # ~30 px


def test_without_motion_or_readout_the_frame_is_the_global_shutters() -> None:
    """The bands drawn into their rows leave no seam: a still scene through the rolling shutter
    is the global shutter's frame, as is a readout of 0 (the default)."""
    scene = Scene3D(clutter=True, noise_dn=0.0)
    renderer = Renderer3D(output_size_px=(W, H), scene=scene, texture=TEXTURE)
    rolling = Renderer3D(output_size_px=(W, H), scene=replace(scene, readout_s=READOUT_S),
                         texture=TEXTURE)  # fmt: skip
    tgt = np.array([120.0, 40.0, renderer.ground_below(renderer.subject_radius)])
    cam = tgt + np.array([-15.0, -10.0, 6.0])
    rot = cam_from_wcs(cam, tgt, 0.0)
    still = Motion(np.zeros(3), np.zeros(3), np.zeros(3))
    kw = {"target_body_from_wcs": np.eye(3), "motion": still}
    a = renderer.render(cam, rot, 0.02, tgt, None, **kw).image
    b = rolling.render(cam, rot, 0.02, tgt, None, **kw).image
    assert a.tobytes() == b.tobytes()
    assert Scene3D().readout_s == 0.0 and PRESETS["3d-rolling"].readout_s == 0.025


def test_shutter_bands_cover_the_rows_in_order() -> None:
    bands = shutter_bands(180, 0.03, 8)
    assert bands[0][0][0] == 0 and bands[-1][0][1] == 180
    assert all(a[0][1] == b[0][0] for a, b in itertools.pairwise(bands))
    times = [t for _, t in bands]
    assert times == sorted(times) and times[0] == pytest.approx(-times[-1])
    # More bands than rows: one per row, at t(v) = 0.04 ((v + 1/2) / 4 - 1/2).
    want = [-0.015, -0.005, 0.005, 0.015]
    assert [t for _, t in shutter_bands(4, 0.04, 9)] == pytest.approx(want)
    with pytest.raises(ValueError, match="'readout_s' must be >= 0"):
        Scene3D(readout_s=-0.01)
    with pytest.raises(ValueError, match="'shutter_slices' must be an integer >= 1"):
        Scene3D(shutter_slices=0)

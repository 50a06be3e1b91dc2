"""OpenCV trackers on rendered clips, failure detection and the overlap helpers."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from uavcine.model.geometry import cam_from_wcs
from uavcine.model.shots import focal_length_for_coverage
from uavcine.vision import (
    TRACKER_NAMES,
    Renderer,
    centre_error_px,
    failure_mask,
    iou,
    make_ground_texture,
    make_tracker,
    resolve_constructor,
    roi_radius_px,
    run_tracker,
    search_window,
)

N_FRAMES = 30


@pytest.fixture(scope="module")
def renderer() -> Renderer:
    return Renderer(texture=make_ground_texture(1, size_px=512))


def render_clip(renderer: Renderer, offsets, coverage=0.25):
    """A fixed camera and the target moved by the WCS offsets (n, 3): frames and true ROIs."""
    cam = np.array([-25.0, -10.0, 15.0])
    start = np.array([0.0, 0.0, 1.0])
    rot = cam_from_wcs(cam, start, 0.0)
    f = float(focal_length_for_coverage(coverage, np.linalg.norm(start - cam), 1.0, exact=True))
    frames, rois = [], []
    for offset in offsets:
        frame = renderer.render(cam, rot, f, start + offset, 1.0)
        frames.append(frame.image)
        rois.append(frame.roi_clipped)
    return frames, np.array(rois)


@pytest.fixture(scope="module")
def slow_clip(renderer: Renderer):
    # 5 cm per frame along north: about 2 px per frame for a 90 px target.
    offsets = np.outer(np.arange(N_FRAMES), [0.0, 0.05, 0.0])
    return render_clip(renderer, offsets)


@pytest.fixture(scope="module")
def jump_clip(renderer: Renderer):
    offsets = np.outer(np.arange(N_FRAMES), [0.0, 0.05, 0.0])
    offsets[15:] += [0.0, 4.0, 0.0]  # a sudden 4 m jump at frame 15
    return render_clip(renderer, offsets)


def test_unknown_tracker_name_lists_the_names() -> None:
    with pytest.raises(ValueError, match="kcf, csrt, mosse, medianflow, mil") as info:
        make_tracker("goturn")
    assert "goturn" in str(info.value)
    with pytest.raises(ValueError, match="unknown tracker"):
        run_tracker("tld", [], np.zeros((0, 4)))


@pytest.mark.parametrize("name", TRACKER_NAMES)
def test_constructors_exist_in_the_installed_opencv(name: str) -> None:
    path, create, legacy = resolve_constructor(name)
    assert path.startswith("cv2.")
    assert legacy == (name in ("mosse", "medianflow"))
    assert create() is not None
    assert make_tracker(name.upper()).constructor == path


@pytest.mark.parametrize("name", TRACKER_NAMES)
def test_each_tracker_follows_a_slowly_moving_sphere(slow_clip, name: str) -> None:
    frames, rois = slow_clip
    assert np.isfinite(rois).all()
    assert np.abs(rois[-1, 0] - rois[0, 0]) > 40  # it does move across the image
    run = run_tracker(name, frames, rois)
    assert run.n_frames == N_FRAMES
    assert run.n_failures == 0, (name, np.flatnonzero(run.failed))
    assert run.initialised.tolist() == [True] + [False] * (N_FRAMES - 1)
    assert run.reported_ok.all()
    assert np.nanmin(run.iou) > 0.6
    assert np.nanmax(run.centre_error_px) < 10
    assert run.rois.shape == (N_FRAMES, 4)


def test_a_jump_beyond_the_search_window_makes_kcf_fail(jump_clip) -> None:
    frames, rois = jump_clip
    before, after = rois[14], rois[15]
    window = search_window("kcf", before)
    assert window is not None
    # The jump takes the whole target out of KCF's window (2w x 2h around the last box).
    wx, wy, ww, wh = window
    assert after[0] + after[2] < wx or after[0] > wx + ww or after[1] > wy + wh
    run = run_tracker("kcf", frames, rois)
    assert np.flatnonzero(run.failed).tolist() == [15]
    assert run.iou[15] < 0.3
    # Re-detected on the next frame from the true ROI, then held again.
    assert run.initialised[16]
    np.testing.assert_array_equal(run.rois[16], rois[16])
    assert run.n_failures == 1
    assert np.nanmin(run.iou[17:]) > 0.6


def test_target_leaving_the_frame_is_a_failure_then_reinitialised(slow_clip) -> None:
    frames, rois = slow_clip
    truth = rois.copy()
    truth[10:14] = np.nan  # not visible
    run = run_tracker("kcf", frames, truth)
    assert np.flatnonzero(run.failed).tolist() == [10]
    assert np.isnan(run.rois[11:14]).all() and np.isnan(run.iou[10:14]).all()
    assert run.initialised[14] and run.n_failures == 1
    visible = np.ones(N_FRAMES, bool)
    visible[20] = False
    assert np.flatnonzero(run_tracker("kcf", frames, rois, visible=visible).failed).tolist() == [20]


def test_tracker_reinit_retargets_even_legacy_ones(slow_clip) -> None:
    frames, rois = slow_clip
    for name in ("mosse", "kcf"):
        tracker = make_tracker(name)
        tracker.init(frames[0], (20.0, 20.0, 60.0, 60.0))
        tracker.init(frames[0], rois[0])  # a legacy tracker would ignore this second init
        ok, box = tracker.update(frames[1])
        assert ok and iou(box, rois[1]) > 0.6, name


def test_tracker_interface_errors(slow_clip) -> None:
    frames, _ = slow_clip
    tracker = make_tracker("kcf")
    with pytest.raises(RuntimeError, match="before init"):
        tracker.update(frames[0])
    with pytest.raises(ValueError, match="w, h > 0"):
        tracker.init(frames[0], (10, 10, 0, 5))
    with pytest.raises(ValueError, match="refused"):
        tracker.init(frames[0], (-500, -500, 20, 20))  # KCF: box off the image
    with pytest.raises(ValueError, match="smaller than 5 px"):
        make_tracker("mil").init(frames[0], (100, 100, 4, 30))  # OpenCV's MIL would hang
    with pytest.raises(ValueError, match="context"):
        make_tracker("mosse", context=0.5)
    with pytest.raises(ValueError, match="frames"):
        run_tracker("kcf", frames[:3], np.zeros((4, 4)) + 10)


def test_iou() -> None:
    a = np.array([10.0, 20.0, 30.0, 40.0])
    dx = np.array([1.0, 0.0, 0.0, 0.0])
    assert iou(a, a) == 1.0
    assert iou(a, a + 100 * dx) == 0.0
    assert iou(a, a + 30 * dx) == 0.0  # touching edges
    assert iou([0, 0, 10, 10], [5, 0, 10, 10]) == pytest.approx(50 / 150)
    assert iou([0, 0, 10, 10], [2, 2, 5, 5]) == pytest.approx(25 / 100)  # contained
    assert iou([0, 0, 10, 10], [5, 5, 10, 10]) == pytest.approx(25 / 175)
    assert iou([0, 0, 0, 0], [0, 0, 0, 0]) == 0.0
    # Broadcasting, symmetry, and against a brute-force pixel count.
    rng = np.random.default_rng(1)
    boxes = np.column_stack([rng.integers(0, 30, (50, 2)), rng.integers(1, 30, (50, 2))])
    pair = iou(boxes[:, None, :], boxes[None, :, :])
    assert pair.shape == (50, 50)
    np.testing.assert_allclose(pair, pair.T)
    np.testing.assert_allclose(np.diag(pair), 1.0)
    masks = np.zeros((50, 60, 60), bool)
    for m, (x, y, w, h) in zip(masks, boxes, strict=True):
        m[y : y + h, x : x + w] = True
    inter = (masks[:, None] & masks[None, :]).sum(axis=(2, 3))
    union = (masks[:, None] | masks[None, :]).sum(axis=(2, 3))
    np.testing.assert_allclose(pair, inter / union)
    # NaN boxes give NaN, without a warning (RuntimeWarnings are errors in this package).
    out = iou([[np.nan] * 4, [0, 0, 1, 1]], [0, 0, 1, 1])
    assert np.isnan(out[0]) and out[1] == 1.0
    with pytest.raises(ValueError, match=r"\(\.\.\., 4\)"):
        iou([1, 2, 3], [1, 2, 3])


def test_centre_error_radius_and_failure_rule() -> None:
    assert centre_error_px([0, 0, 10, 10], [3, 4, 10, 10]) == pytest.approx(5.0)
    assert roi_radius_px([0, 0, 10, 30]) == 15.0
    true = np.array([100.0, 100.0, 40.0, 40.0])
    dx = np.array([1.0, 0.0, 0.0, 0.0])
    tracked = np.array(
        [
            true,  # perfect
            true + 15 * dx,  # IoU 25/55 = 0.45, error 15 < 20: held
            true + 21 * dx,  # error 21 > 20: lost (IoU 19/61 = 0.31)
            [95.0, 95.0, 50.0, 50.0],  # centred, a bit large: held
            [80.0, 80.0, 80.0, 80.0],  # centred, 2x the size: IoU 0.25 < 0.3, lost
            true,  # perfect box but the tracker says it lost the target
        ]
    )
    ok = [True, True, True, True, True, False]
    assert failure_mask(tracked, true, ok).tolist() == [False, False, True, False, True, True]
    assert failure_mask(tracked, true, ok, iou_threshold=0.2).tolist()[4] is False
    assert bool(failure_mask([np.nan] * 4, true, True))


def test_mosse_gets_a_context_margin(slow_clip) -> None:
    frames, rois = slow_clip
    tracker = make_tracker("mosse")
    assert tracker.context == 2.0
    tracker.init(frames[0], rois[0])
    ok, box = tracker.update(frames[1])
    # The box handed back is target-sized, not the 2x window OpenCV tracks.
    assert ok and box[2] == pytest.approx(rois[1][2], rel=0.1)
    assert make_tracker("kcf").context == 1.0


def test_search_windows() -> None:
    roi = (100.0, 50.0, 40.0, 20.0)
    assert search_window("kcf", roi) == (80.0, 40.0, 80.0, 40.0)
    x, y, w, h = search_window("csrt", roi) or (0, 0, 0, 0)
    assert w == h == pytest.approx(30 + 3 * np.sqrt(800))
    assert (x + w / 2, y + h / 2) == (120.0, 60.0)
    assert search_window("mil", roi) == (75.0, 25.0, 90.0, 70.0)
    mosse = search_window("mosse", roi)
    assert mosse is not None and mosse[2] == cv2.getOptimalDFTSize(80)
    assert search_window("medianflow", roi) is None

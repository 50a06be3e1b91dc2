"""The jump trials' geometry: ROIs placed at a border distance, jumps straight at the border."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavcine.experiments.jump_trials import (
    JumpSpan,
    JumpTrials,
    box_centre_shift,
    jump_trials,
)
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.geometry import cam_from_wcs
from uavcine.model.shots import focal_length_for_coverage
from uavcine.vision import Renderer, make_ground_texture, render_pixel_size, sphere_roi_px

SIZE = (320, 180)


@pytest.fixture(scope="module")
def renderer() -> Renderer:
    return Renderer(ZENMUSE_Z30, SIZE, texture=make_ground_texture(3, size_px=512))


def test_box_centre_shift_puts_the_silhouette_box_where_asked() -> None:
    """Against the exact ROI of a sphere seen by a camera displaced in its image plane."""
    target, radius = np.array([0.0, 0.0, 1.0]), 1.0
    cam0 = np.array([-24.0, 0.0, 19.0])
    rot = cam_from_wcs(cam0, target, 0.0)
    f = float(focal_length_for_coverage(0.4, 30.6, radius, exact=True))
    pixel = render_pixel_size(ZENMUSE_Z30.pixel_size, ZENMUSE_Z30.image_size_px, SIZE)
    f_px, depth = f / pixel[0], float(np.linalg.norm(target - cam0))
    for offset in ([50.0, 0.0], [0.0, -40.0], [-90.0, 30.0]):
        x, y = box_centre_shift(np.array(offset), f_px, depth, radius)
        cam = cam0 - x * rot[0] - y * rot[1]
        roi, ok = sphere_roi_px(target, radius, cam, rot, f, pixel, SIZE)
        centre = roi[:2] + roi[2:] / 2
        assert ok
        # The box's centre, not the centre's projection (off axis they differ by ~R^2/Z^2).
        assert centre - np.array(SIZE) / 2 == pytest.approx(offset, abs=1e-6)


def test_border_trials_sit_at_the_asked_distance_and_jump_at_that_border(
    renderer: Renderer,
) -> None:
    borders = (60.0, 30.0, 21.0)
    t = jump_trials("kcf", coverages=(0.15, 0.3), ratios=JumpSpan(0.25, 3.0, 3), borders=borders,
                    direction="border", repeats=1, renderer=renderer)  # fmt: skip
    # ROI radius 13.5 and 27 px at 180 lines: the 27 px ROI cannot sit 21 px from the border.
    assert set(np.unique(t.border_px[t.coverage == 0.3])) == {60.0, 30.0}
    assert set(np.unique(t.border_px[t.coverage == 0.15])) == set(borders)
    # The rendered ROI's centre is where it was asked to be (the measure is the true ROI's).
    assert t.measured_border_px == pytest.approx(t.border_px, abs=1e-6)
    assert (t.border_px >= t.roi_radius_px + 1).all()
    # The jump goes straight at the nearest border: the centre's distance to it drops by the jump.
    assert t.jumped_border_px == pytest.approx(t.measured_border_px - t.jump_px, abs=1e-6)
    # The measured jump is the asked one, and no jump leaves the frame altogether.
    assert t.ratio == pytest.approx(t.nominal_ratio, rel=1e-9)
    assert (t.jumped_border_px > -t.roi_radius_px).all()
    assert (t.direction == "border").all() and t.image_height_px == 180


def test_random_jumps_from_a_border_keep_the_roi_in_the_frame(renderer: Renderer) -> None:
    t = jump_trials("kcf", coverages=(0.2,), ratios=(0.5, 2.0, 4.0), borders=(25.0, None),
                    repeats=2, renderer=renderer)  # fmt: skip
    assert t.ratio.size > 0 and (t.direction == "random").all()
    assert (t.jumped_border_px >= t.roi_radius_px).all()  # the whole ROI stays inside
    centred = np.isnan(t.border_px)
    assert t.measured_border_px[centred] == pytest.approx(90.0)
    assert t.measured_border_px[~centred] == pytest.approx(25.0, abs=1e-6)


def test_a_jump_span_runs_one_trial_per_stratum_within_what_fits(renderer: Renderer) -> None:
    span = JumpSpan(0.25, 8.0, 6)
    t = jump_trials("medianflow", coverages=(0.1, 0.6), ratios=span, repeats=1, renderer=renderer)
    for c in (0.1, 0.6):
        assert np.count_nonzero(t.coverage == c) == span.trials  # every stratum ran
    # A 9 px ROI fits jumps of 8 radii: the k-th trial lies in the k-th sixth of [0.25, 8].
    rho = np.sort(t.nominal_ratio[t.coverage == 0.1])
    edges = np.linspace(0.25, 8.0, span.trials + 1)
    assert ((edges[:-1] <= rho) & (rho <= edges[1:])).all()
    big = t.coverage == 0.6
    # A 54 px ROI in a 320 px frame: at most (160 - 54 - 1) / 54 radii sideways.
    assert t.nominal_ratio[big].max() <= (160 - 1 - t.roi_radius_px[big].max()) / 54 + 1e-6


def test_the_scenes_are_the_same_for_every_tracker_and_reproducible(renderer: Renderer) -> None:
    kw = {"coverages": (0.2,), "ratios": JumpSpan(0.5, 2.0, 2), "borders": (40.0,),
          "direction": "border", "repeats": 1, "renderer": renderer}  # fmt: skip
    a, b = jump_trials("kcf", **kw), jump_trials("mosse", **kw)  # type: ignore[arg-type]
    assert np.array_equal(a.ratio, b.ratio)
    assert np.array_equal(a.measured_border_px, b.measured_border_px)
    again = jump_trials("kcf", **kw)  # type: ignore[arg-type]
    assert np.array_equal(a.failed, again.failed) and np.array_equal(a.ratio, again.ratio)


def test_select_mask_and_concatenate(renderer: Renderer) -> None:
    kw = {"coverages": (0.2,), "ratios": (1.0,), "repeats": 2, "renderer": renderer}
    centred = jump_trials("kcf", **kw)  # type: ignore[arg-type]
    edge = jump_trials("kcf", borders=(40.0,), direction="border", **kw)  # type: ignore[arg-type]
    both = JumpTrials.concatenate([centred, edge])
    n = centred.ratio.size
    assert both.ratio.size == n + edge.ratio.size
    assert both.mask(border=None).sum() == centred.valid.sum()
    assert both.mask(border=40.0, direction="border").sum() == edge.valid.sum()
    assert both.select(0.2, direction="random")[0].size == centred.valid.sum()
    assert math.isnan(both.border_px[0]) and both.border_px[-1] == 40.0
    with pytest.raises(ValueError, match="one tracker"):
        JumpTrials.concatenate([centred, jump_trials("mosse", **kw)])  # type: ignore[arg-type]


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match="direction"):
        jump_trials("kcf", direction="sideways")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="borders"):
        jump_trials("kcf", borders=(200.0,), render_size=SIZE)
    with pytest.raises(ValueError, match="JumpSpan"):
        JumpSpan(2.0, 1.0)

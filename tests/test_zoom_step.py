"""The zoom-step experiment (uavcine.experiments.zoom_step): its scenes are what the hypotheses
need, and on one scene CSRT searches at o_t in pixels, not at the box rescaled about the centre."""

from __future__ import annotations

import numpy as np
import pytest

from uavcine.experiments.zoom_step import CONDITIONS, ZoomStepTrials, zoom_step_trials


@pytest.fixture(scope="module")
def trials() -> ZoomStepTrials:
    return zoom_step_trials(("csrt",), trials=1, zooms=(1.15,))


def test_the_scenes_separate_the_hypotheses(trials: ZoomStepTrials) -> None:
    assert trials.condition.tolist() == list(CONDITIONS) and trials.valid.all()
    by = {c: i for i, c in enumerate(trials.condition)}
    far = trials.offset_px[by["world"]]
    assert 450 <= far <= 850 and trials.offset_px[by["centred"]] == 0.0
    jump = 0.15 * far  # |s - 1| |o_t|, several ROI radii
    assert jump > 3 * trials.roi_radius_px[by["world"]]
    # world: pixels predicts the jump, rescaled none; pinned the other way round.
    assert trials.d_pixels_px[by["world"]] == pytest.approx(jump, rel=1e-9)
    assert trials.d_rescaled_px[by["world"]] == pytest.approx(0.0, abs=1e-6)
    assert trials.d_pixels_px[by["pinned"]] == pytest.approx(0.0, abs=1e-6)
    assert trials.d_rescaled_px[by["pinned"]] == pytest.approx(jump, rel=1e-6)
    assert trials.d_pixels_px[by["jump"]] == trials.d_rescaled_px[by["jump"]] == pytest.approx(jump)


def test_csrt_searches_in_pixels(trials: ZoomStepTrials) -> None:
    by = {c: i for i, c in enumerate(trials.condition)}
    assert not trials.failed[by["static"]] and not trials.failed[by["centred"]]
    assert trials.failed[by["jump"]] and trials.failed[by["world"]]
    assert not trials.failed[by["pinned"]]
    assert trials.box_from_pixels_px[by["pinned"]] < 5.0 < trials.box_from_rescaled_px[by["pinned"]]
    rows = trials.summary()
    assert [(r.condition, r.failures, r.trials) for r in rows] == [
        (c, int(trials.failed[by[c]]), 1) for c in CONDITIONS
    ]
    assert np.isnan(rows[by["world"]].median_box_from_pixels_px)  # it reported the loss

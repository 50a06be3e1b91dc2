"""Tests of uavcine.governing.policies: the shot governor's policies on hand-made verdicts."""

from __future__ import annotations

import numpy as np
import pytest

from uavcine.governing import policies as pol
from uavcine.model.camera import ZENMUSE_Z30

LEVELS = np.array([0.3, 0.5, 0.675, 0.85])
FPS = 30.0


def test_fixed_and_probabilistic_pick_the_requested_or_the_tightest_safe() -> None:
    assert (pol.fixed(LEVELS, (2, 3)) == 0.85).all()
    p = np.array([[[0.0, 0.05, 0.2, 0.5], [0.0, 0.0, 0.0, 0.0], [0.9, 0.8, 0.95, 0.99]]])
    out = pol.probabilistic(LEVELS, p, 0.1)
    # Frame 3: nothing is safe, the least risky (0.5) is taken.
    assert out.tolist() == [[0.5, 0.85, 0.5]]


def test_fallback_takes_the_rules_tightest_level_and_the_widest_when_none() -> None:
    ok = np.array([[[True, True, False, False], [False, False, False, False]]])
    assert pol.fallback(LEVELS, ok).tolist() == [[0.5, 0.3]]


def test_crop_factor_of_the_z30() -> None:
    assert pol.crop_factor(ZENMUSE_Z30) == pytest.approx(6.77, abs=0.01)


def _risk(m: int, start: int, stop: int) -> np.ndarray:
    """CU risky in frames [start, stop), every other level safe."""
    p = np.zeros((1, m, 4))
    p[0, start:stop, 3] = 0.5
    return p


def test_smooth_zooms_out_at_once_and_in_slowly_after_hold_and_min_shot() -> None:
    s = pol.Smoothness()
    m = 600
    p = _risk(m, 100, 130)
    step_in, step_out = np.full(m, 0.002), np.full(m, 0.05)
    out = pol.smooth(LEVELS, p, step_in, step_out, s, FPS)[0]
    assert (out[:100] == 0.85).all()
    # Out at the first risky frame, at most step_out per frame.
    assert out[100] == pytest.approx(0.85 - 0.05)
    assert out[104] == pytest.approx(0.675)
    # Back in only after min_shot_s on MCU (4 s from frame 100) and hold_s of safety.
    back = int(np.flatnonzero(out[104:] > 0.675 + 1e-12)[0]) + 104
    assert back >= 100 + s.min_shot_s * FPS
    assert np.abs(np.diff(out[back - 1 :])).max() <= 0.002 + 1e-12
    assert out[-1] == pytest.approx(0.85)


def test_smooth_ignores_a_wider_level_that_is_barely_safer() -> None:
    p = np.zeros((1, 10, 4)) + np.array([0.3, 0.31, 0.32, 0.9])
    out = pol.smooth(LEVELS, p, np.full(10, 1.0), np.full(10, 1.0), pol.Smoothness(), FPS)
    assert (out[0, 1:] == 0.675).all()  # not 0.3: its risk is within futility of MCU's


def test_oracle_is_the_bounds_schedule_rate_limited_and_early() -> None:
    s = pol.Smoothness()
    m = 600
    fail = _risk(m, 200, 210) > 0
    step_in, step_out = np.full(m, 0.002), np.full(m, 0.05)
    sched = pol.oracle(LEVELS, fail, step_in, step_out, s, FPS, budget=0)
    out = sched.coverage[0]
    assert (out[200:210] <= 0.675 + 1e-12).all()  # safe where it matters
    # It knew: the coverage is on MCU from the schedule's first MCU frame, and began to zoom
    # out just in time (0.175 at 0.05 a frame: 3.5 frames), not before.
    first = int(np.flatnonzero(sched.levels[0] == 2)[0])
    assert first <= 200 and out[first] <= 0.675 + 1e-12
    assert (out[: first - 3] == 0.85).all() and out[first - 3] < 0.85
    d = np.diff(out)
    assert d.max() <= 0.002 + 1e-12 and d.min() >= -0.05 - 1e-12
    # On MCU (not wider: it fails nowhere) for exactly the minimum shot, then back to CU.
    assert set(sched.levels[0].tolist()) == {2, 3}
    assert (sched.levels[0] == 2).sum() == round(s.min_shot_s * FPS)
    assert out[-1] == pytest.approx(0.85)
    # With one loss allowed it stays on the requested shot where that costs one loss only.
    fail1 = _risk(m, 200, 201) > 0
    one = pol.oracle(LEVELS, fail1, step_in, step_out, s, FPS, budget=1)
    assert (one.levels == 3).all()


def test_smoothness_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="alpha"):
        pol.Smoothness(alpha=0.05, alpha_in=0.1)
    with pytest.raises(ValueError, match="zoom_in_mm_s"):
        pol.Smoothness(zoom_in_mm_s=0.0)

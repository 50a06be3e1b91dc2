"""Tests of uavcine.experiments.scenarios: named scenarios whose risk changes over seconds."""

from __future__ import annotations

import numpy as np
import pytest

from uavcine.experiments.scenarios import SCENARIOS, scenario
from uavcine.model.motions import MotionType, Orbit


def test_every_scenario_draws_clips_and_noise_of_one_shape() -> None:
    for s in SCENARIOS.values():
        d = s.draw(synthetic=2, duration_s=4.0, fps=30.0, seed=1)
        assert d.true.shape == d.measured.shape == d.uav_error.shape == (2, 121, 3)
        assert d.sigma_t.shape == (2, 121)
        assert np.isfinite(d.measured).all()


def test_canopy_degrades_for_its_share_of_the_clip_and_is_reproducible() -> None:
    s = scenario("canopy")
    a = s.draw(synthetic=3, duration_s=60.0, fps=30.0, seed=5)
    b = s.draw(synthetic=3, duration_s=60.0, fps=30.0, seed=5)
    assert np.array_equal(a.measured, b.measured)
    degraded = (a.sigma_t > 0.5 * (s.sigma + s.episode_sigma)).mean(axis=1)
    assert degraded == pytest.approx(np.full(3, s.episode_share), abs=0.04)
    assert a.sigma_t.min() == pytest.approx(s.sigma)
    assert a.sigma_t.max() == pytest.approx(s.episode_sigma)


def test_motion_overrides() -> None:
    fast = scenario("orbit-fast").motion(MotionType.ORBIT, 10.0)
    slow = scenario("canopy").motion(MotionType.ORBIT, 10.0)
    assert isinstance(fast, Orbit) and isinstance(slow, Orbit)
    assert (fast.angular_speed, slow.angular_speed) == (0.4, 0.1)
    with pytest.raises(ValueError, match="unknown scenario"):
        scenario("nope")

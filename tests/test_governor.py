"""Tests of uavcine.governing.batch's batch path against the closed loop it scales."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from uavcine.experiments.scenarios import scenario
from uavcine.governing.batch import GovernorInputs, govern, governor_inputs
from uavcine.governing.candidates import candidate_grid
from uavcine.governing.policies import POLICIES
from uavcine.loop.config import ClosedLoopResult, SimulationConfig
from uavcine.loop.simulation import simulate
from uavcine.model.feasibility import radius_model
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType

CFG = SimulationConfig()
CONFIGS = {
    "paper": CFG,
    "tracker-kcf": SimulationConfig(rule="tracker", r_max=radius_model("kcf")),
    "tracker-paper": SimulationConfig(rule="tracker"),
}


@cache
def _run(motion: MotionType, rule: str = "paper") -> tuple[ClosedLoopResult, GovernorInputs]:
    cfg = CONFIGS[rule]
    sc = scenario("canopy")
    d = sc.draw(synthetic=2, duration_s=12.0, fps=cfg.fps, seed=3)
    res = simulate(d.true, d.measured, d.uav_error, sc.motion(motion, 12.0), 0.85, cfg)
    gi = governor_inputs(
        res, d.true, d.measured, d.uav_error, cfg, requested=0.85, sigma=sc.sigma,
        sigma_t=d.sigma_t,
    )  # fmt: skip
    return res, gi


@pytest.mark.parametrize("rule", list(CONFIGS))
@pytest.mark.parametrize("motion", [MotionType.CHASE, MotionType.FLYBY, MotionType.ORBIT])
def test_the_requested_candidate_is_the_closed_loop_itself(motion: MotionType, rule: str) -> None:
    res, gi = _run(motion, rule)
    assert gi.rule == CONFIGS[rule].rule
    fin = np.isfinite(res.offset_px)
    f = res.focal_length
    if gi.rule == "tracker":
        # The box stays in pixels on a zoom step: D = f_{t+1} u_{t+1} - f_t u_t.
        prev = np.concatenate([np.zeros((f.shape[0], 1)), f[:, :-1]], axis=1)
        d = f[..., None] * gi.next_per_m - prev[..., None] * gi.box_per_m
        assert np.hypot(d[..., 0], d[..., 1])[fin] == pytest.approx(res.offset_px[fin], rel=1e-9)
    else:
        assert (gi.displacement_per_m * f)[fin] == pytest.approx(res.offset_px[fin], rel=1e-9)
    assert np.array_equal(gi.failure(f), res.failure)
    # The candidates are judged as held since t (f_t = f_{t+1}): the closed loop itself where
    # the distance, hence the focal length, is constant.
    if gi.rule == "paper" or motion is not MotionType.FLYBY:
        assert np.array_equal(gi.fail[..., -1], res.failure)
        assert np.array_equal(gi.rule_ok[..., -1], ~res.predicted_failure)
    fixed = govern(gi, "fixed")
    assert np.array_equal(fixed.failure, res.failure)
    assert (fixed.shot == ShotType.CU.rank).all()


def test_a_scaled_focal_length_scales_the_offset() -> None:
    """The linearity the batch path rests on: a camera of focal f' sees f'/f the offset."""
    res, gi = _run(MotionType.CHASE)
    k = int(np.flatnonzero(np.isclose(gi.grid, 0.5))[0])
    f = gi.focal(np.full(res.focal_length.shape, 0.5))
    assert np.array_equal(gi.failure(f), gi.fail[..., k])


def test_with_the_tracker_rule_zooming_out_moves_the_box_off_the_border() -> None:
    """KCF's reach is proportional to the ROI (scale invariant) but cut by the border distance
    of the box, which a wider shot increases: the wider candidates fail less."""
    _, gi = _run(MotionType.CHASE, "tracker-kcf")
    assert gi.fail[..., 0].mean() <= gi.fail[..., -1].mean()
    r_wide = gi.reach(gi.focal(np.full(gi.displacement_per_m.shape, 0.3)), np.full((2, 1), 0.3))
    assert np.isfinite(r_wide).all()


def test_every_policy_runs_and_the_oracle_loses_least_among_smooth_ones() -> None:
    _, gi = _run(MotionType.CHASE)
    out = {p: govern(gi, p) for p in POLICIES}
    assert out["oracle"].failure.mean() <= out["smooth"].failure.mean() + 1e-12
    assert out["smooth"].failure.mean() < out["fixed"].failure.mean()
    for g in out.values():
        assert ((g.coverage > 0) & (g.coverage <= 0.85 + 1e-9)).all()


def test_bad_arguments() -> None:
    res, _ = _run(MotionType.CHASE)
    z = np.zeros((2, res.focal_length.shape[1] + 3, 3))
    with pytest.raises(ValueError, match="rule"):
        governor_inputs(res, z, z, z, CFG, requested=0.85, rule="x", sigma=0.1)
    with pytest.raises(ValueError, match="estimator"):
        governor_inputs(res, z, z, z, CFG, requested=0.85, estimator="paper", sigma=0.1)
    with pytest.raises(ValueError, match="policy"):
        govern(_run(MotionType.CHASE)[1], "nope")
    grid, level = candidate_grid(0.85)
    assert grid[-1] == 0.85 and level[-1] and level.sum() == 5
    assert radius_model("paper").w == 1.5

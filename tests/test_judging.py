"""Estimate once, judge many (issue 17 item 1): the loop's state judged for any shot, rule and
radius model equals the per-shot loop it replaces, and every tool runs its estimator once."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from uavcine.estimation.estimators import ESTIMATORS
from uavcine.experiments import rule_validation as rv
from uavcine.experiments.evaluation import EvaluationConfig, run_evaluation
from uavcine.governing import batch as governor
from uavcine.loop import loop_state
from uavcine.loop.config import SimulationConfig
from uavcine.loop.estimator_loop import simulate_estimators
from uavcine.loop.judging import judge_state
from uavcine.loop.loop_state import estimate_loop
from uavcine.loop.simulation import simulate_shot_variants, simulate_variants
from uavcine.model.feasibility import radius_model
from uavcine.model.motions import Chase, MotionType, Orbit
from uavcine.model.shots import SHOT_TYPES, ShotType
from uavcine.postflight.replay import ReplayOptions, judge_stretch, replay
from uavcine.preflight.plan_check import check_plan
from uavcine.preflight.plans import parse_plan
from uavcine.sources.flight import Fixes, FlightLog

CONFIGS = {
    "paper": SimulationConfig(),
    "tracker-kcf": SimulationConfig(rule="tracker", r_max=radius_model("kcf")),
    "tracker-teleport": SimulationConfig(
        rule="tracker", r_max=radius_model("csrt"), dynamics="teleport"
    ),
    "measured-rule-noise": SimulationConfig(ground_truth="measured", uav_noise="rule"),
}


def _clips(c: int = 3, n: int = 120, sigma: float = 0.3) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(7)
    t = np.arange(n) / 30.0
    base = np.stack([2.0 * np.sin(1.3 * t), 6.0 * t, 0.3 * np.sin(0.5 * t)], axis=-1)
    true = base[None] + rng.normal(0.0, 0.05, (c, 1, 3)).cumsum(axis=0)
    return true, true + rng.normal(0.0, sigma, true.shape), rng.normal(0.0, sigma, true.shape)


def _count(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The estimator runs (every filter and fit goes through loop_state.estimate), each as the
    number of clips it filtered; the governor's own estimate must not run at all where it is
    handed the loop's state."""
    calls: list[int] = []
    real = loop_state.estimate

    def counted(*args: Any, **kwargs: Any) -> Any:
        calls.append(np.shape(args[1])[0])
        return real(*args, **kwargs)

    def refused(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("the governor ran an estimator of its own")

    monkeypatch.setattr(loop_state, "estimate", counted)
    monkeypatch.setattr(governor, "estimate", refused)
    return calls


# --- the judged state equals the per-shot loop -------------------------------------------------


@pytest.mark.parametrize("name", list(CONFIGS))
@pytest.mark.parametrize("estimator", ["kf-cv", "kf-ca", "paper"])
def test_one_state_judged_for_every_shot_equals_a_loop_per_shot(name: str, estimator: str) -> None:
    cfg = CONFIGS[name]
    true, measured, uav = _clips()
    motion = Orbit(distance=20.0, altitude=6.0)
    spec = {estimator: ESTIMATORS[estimator]}
    state = estimate_loop(true, measured, uav, motion, cfg, spec, sigma=0.3)[estimator]
    cov = np.array([s.coverage for s in SHOT_TYPES])
    batch = judge_state(state, cov[:, None, None])  # all six shots at once: (6, C, M)
    for k, shot in enumerate(SHOT_TYPES):
        one = simulate_estimators(true, measured, uav, motion, shot.coverage, cfg, spec, sigma=0.3)
        ref = one[estimator]
        # Bit for bit: the same operations in the same order, only broadcast.
        np.testing.assert_array_equal(batch.f_max[k], ref.result.f_max)
        np.testing.assert_array_equal(batch.p_fail[k], ref.p_fail)
        np.testing.assert_array_equal(batch.offset_px[k], ref.result.offset_px)
        np.testing.assert_array_equal(batch.predicted_failure[k], ref.result.predicted_failure)
        np.testing.assert_array_equal(batch.failure[k], ref.result.failure)
        np.testing.assert_array_equal(batch.loop.box[k], ref.result.box_offset_px)
    # Not a comparison of empty verdicts: the tight shots fail somewhere, the wide ones hold.
    assert batch.failure[-1].any() and not batch.failure[0].all()


@pytest.mark.parametrize("rule", ["paper", "tracker"])
def test_a_rule_and_a_radius_model_judged_on_a_state_equal_their_own_loop(rule: str) -> None:
    true, measured, uav = _clips()
    motion = Chase(distance=15.0, altitude=5.0)
    spec = {"kf-cv": ESTIMATORS["kf-cv"]}
    base = SimulationConfig()  # the paper's rule and radius
    state = estimate_loop(true, measured, uav, motion, base, spec, sigma=0.3)["kf-cv"]
    model = radius_model("kcf")
    judged = judge_state(state, ShotType.MCU.coverage, rule=rule, r_max=model)
    own = replace(base, rule=rule, r_max=model)  # type: ignore[arg-type]
    ref = simulate_estimators(
        true, measured, uav, motion, ShotType.MCU.coverage, own, spec, sigma=0.3
    )["kf-cv"]
    np.testing.assert_array_equal(judged.f_max, ref.result.f_max)
    np.testing.assert_array_equal(judged.p_fail, ref.p_fail)
    np.testing.assert_array_equal(judged.failure, ref.result.failure)
    assert judged.config.rule == rule and judged.config.r_max == model


def test_the_reason_names_the_tracker_and_the_lens() -> None:
    true, measured, uav = _clips(sigma=1.0)
    state = estimate_loop(
        true,
        measured,
        uav,
        Chase(distance=200.0, altitude=5.0),
        SimulationConfig(),
        {"kf-cv": ESTIMATORS["kf-cv"]},
        sigma=1.0,
    )["kf-cv"]
    j = judge_state(state, ShotType.CU.coverage)  # CU at 200 m is past the Z30's zoom
    assert (~j.zoom_ok).all()
    expected = np.where(j.predicted_failure, "tracker+zoom", "zoom")
    np.testing.assert_array_equal(j.reason, expected)


def test_shot_variants_share_one_pose_and_equal_a_loop_per_shot() -> None:
    true, measured, uav = _clips()
    readings = [("causal", "geometric"), ("oracle", "measured")]
    motion = Orbit(distance=20.0, altitude=6.0)
    cov = [s.coverage for s in SHOT_TYPES]
    for cfg in CONFIGS.values():
        many = simulate_shot_variants(true, measured, uav, motion, cov, cfg, readings)
        for c, v in zip(cov, many, strict=True):
            one = simulate_variants(true, measured, uav, motion, c, cfg, readings)
            for r in readings:
                np.testing.assert_array_equal(v.labels[r][0], one.labels[r][0])
                np.testing.assert_array_equal(v.labels[r][1], one.labels[r][1])
            np.testing.assert_array_equal(v.base.f_max, one.base.f_max)


class _AtRecorded:
    """The drone's recorded positions x (M, 3) in the predicted TCS as the loop's motion."""

    def __init__(self, x: np.ndarray) -> None:
        self.x = x

    def position(self, t: np.ndarray) -> np.ndarray:
        assert np.shape(t) == self.x.shape[:1]
        return self.x


def _weave(n: int = 400) -> np.ndarray:
    t = np.arange(n) / 30.0
    return np.column_stack([2.0 * np.sin(3.0 * t), 6.0 * t, 0.2 * np.sin(0.7 * t)])


@pytest.mark.parametrize(
    ("rule", "tracker", "estimator"),
    [("tracker", "kcf", "lookahead"), ("paper", "paper", "causal"), ("tracker", "csrt", "causal")],
)
def test_replay_columns_equal_the_old_loop_on_copies_of_the_track(
    rule: str, tracker: str, estimator: str
) -> None:
    # The old judge_stretch: simulate_estimators on one copy of the track per shot type, the
    # camera at the drone's recorded positions. The new one judges one state for all shots.
    # (The paper's readings: a filter's replay aims at its own prediction instead, see
    # tests/test_replay.py::test_filter_replay_aims_at_its_own_prediction.)
    from uavcine.estimation.names import parse_estimator
    from uavcine.estimation.readings import paper_prediction
    from uavcine.loop.placement import headings, tcs_from_wcs_yaw

    opt = ReplayOptions(rule=rule, tracker=tracker, q_estimator=estimator, sigma=0.3)
    p_s = _weave()
    p_d = p_s + np.array([25.0, -5.0, 8.0])
    cols = judge_stretch(p_d, p_s, np.full(len(p_s), np.nan), opt)
    cfg = opt.simulation_config()
    heading = headings(p_s[None], cfg)[0]
    x = tcs_from_wcs_yaw(
        p_d[3:] - paper_prediction(p_s, opt.fps).position, np.cos(heading), np.sin(heading)
    )
    spec = parse_estimator(estimator)
    est = {estimator: ESTIMATORS["paper"] if spec is None else spec}
    for shot in SHOT_TYPES:
        ref = simulate_estimators(
            p_s[None],
            p_s[None],
            np.zeros((1, *p_s.shape)),
            _AtRecorded(x),
            shot.coverage,
            cfg,
            est,
            sigma=0.3,
        )[estimator]
        np.testing.assert_array_equal(cols[f"f_max_{shot.value}_m"], ref.result.f_max[0])
        np.testing.assert_array_equal(cols[f"p_fail_{shot.value}"], ref.p_fail[0])


# --- one estimator run per tool invocation ------------------------------------------------------


def _fixes(t: np.ndarray, east: np.ndarray, north: np.ndarray, up: float, src: str) -> Fixes:
    lat = 47.0 + north / 111_195.0
    lon = 8.0 + east / (111_195.0 * np.cos(np.radians(47.0)))
    return Fixes(t, lat, lon, 500.0 + up + 0 * t, "amsl", src)


def test_replay_runs_the_estimator_once_for_all_shot_types(monkeypatch: pytest.MonkeyPatch) -> None:
    from pathlib import Path

    t = np.arange(0, 40, 0.1)
    subject = _fixes(t, 3 * np.sin(0.5 * t), 6 * t, 0.0, "follow_target")
    drone = _fixes(t, 0 * t + 20, 6 * t - 10, 8.0, "vehicle_global_position")
    log = FlightLog(Path("x.ulg"), "PX4 ULog", drone, subject=subject, utc_offset_s=1.7e9)
    calls = _count(monkeypatch)
    rep = replay(log, subject, options=ReplayOptions(q_estimator="kf-ca"))
    # Six shot types: one filter run over the one track (was: over seven copies of it).
    assert len(rep.stretches) == 1 and calls == [1]
    assert all(f"p_fail_{s.value}" in rep.timeline for s in SHOT_TYPES)


@pytest.mark.parametrize("estimator", ["kf-ca", "polyfit-5"])
def test_check_plan_governs_with_the_plans_estimator_run_once_per_shot(
    monkeypatch: pytest.MonkeyPatch, estimator: str
) -> None:
    plan = parse_plan(
        {
            "target": {"synthetic": {"seed": 3}},
            "estimator": {"q_estimator": estimator},
            "shots": [
                {
                    "name": "a",
                    "motion": {"type": "chase"},
                    "shot": "MCU",
                    "start": 0.5,
                    "duration": 3,
                },
                {"name": "b", "motion": "orbit", "shot": "CU", "start": 4, "duration": 3},
            ],
        },
        source="p.yaml",
    )
    calls = _count(monkeypatch)
    check = check_plan(plan, govern="smooth")
    assert len(calls) == 2  # one per shot, shared by the checker and the governor
    assert "governed_focal_m" in check.timeline


def test_evaluate_runs_the_estimator_once_per_motion_and_noise_level(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    sim = SimulationConfig(q_estimator="kf-cv", dynamics="teleport")
    cfg = EvaluationConfig(
        synthetic=2,
        duration_s=2.0,
        sigma_sweep=(0.5,),
        motions=(MotionType.LTS, MotionType.ORBIT),
        shots=(ShotType.MS, ShotType.CU),
        sim=sim,
    )
    calls = _count(monkeypatch)
    run_evaluation(cfg)
    assert len(calls) == 2 * 2  # 2 motions x (the main sigma + 1 swept), not x 2 shots


def test_rule_validation_runs_one_filter_per_cell(monkeypatch: pytest.MonkeyPatch) -> None:
    cfg = EvaluationConfig(
        synthetic=2,
        duration_s=2.0,
        sigma_sweep=(),
        motions=(MotionType.LTS,),
        shots=(ShotType.CU,),
        sim=SimulationConfig(dynamics="teleport"),
    )
    (cell,) = rv.cell_inputs(cfg, "kcf", [0.25])
    c, n, _ = cell.true_positions.shape
    truth = [(np.zeros((c, n - 3), dtype=bool), np.ones((c, n - 3), dtype=bool))]
    calls = _count(monkeypatch)
    scores = rv.score_rules(cfg, [cell], truth)
    assert len(calls) == 1  # three rule variants x (causal, kf-cv), one filter run
    assert {s.variant for s in scores} == set(rv.RULE_VARIANTS)


SWEEP = """\
name: judged
seed: 3
data: {synthetic: 2, duration_s: 3, clips_per_track: 1}
fixed: {track: synthetic, motion: orbit, dynamics: teleport}
grid:
  noise_sigma: [0.1, 0.3]
  shot: [LS, MCU, CU]
  rule: [paper, tracker]
  estimator: [paper, kf-ca]
"""


def test_sweep_cells_sharing_a_loop_run_it_once_with_the_rows_of_their_own_loops(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from uavcine.experiments.sweep_cell import run_cell, run_cells
    from uavcine.experiments.sweep_run import group_cells
    from uavcine.experiments.sweep_spec import load_sweep

    path = tmp_path / "s.yaml"
    path.write_text(SWEEP, encoding="utf-8")
    cells = load_sweep(path).cells
    groups = group_cells(cells)
    # 2 sigmas x 2 estimators share a loop each; shot x rule (6 cells) are judged on it.
    assert sorted(len(g) for g in groups) == [6] * 4
    assert sorted(c.cell_id for g in groups for c in g) == sorted(c.cell_id for c in cells)
    alone = {c.cell_id: run_cell(c) for c in cells}  # one loop per cell, as before
    calls = _count(monkeypatch)
    for g in groups:
        for row in run_cells(g):
            assert row == alone[row["cell_id"]]
    assert calls == [2, 2]  # kf-ca once per sigma (the paper reading runs no filter)
    with pytest.raises(ValueError, match="do not share one loop"):
        run_cells([groups[0][0], groups[1][0]])

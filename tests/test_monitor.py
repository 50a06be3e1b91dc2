"""Tests of uavcine.onboard.monitor: the on-line monitor decides as the batch checker does."""

from __future__ import annotations

import math
import tracemalloc
from functools import cache
from typing import Any

import numpy as np
import pytest

from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.feasibility import AdaptiveRMax, FixedRMax
from uavcine.model.motions import MotionType, make_motion
from uavcine.model.shots import ShotType
from uavcine.onboard.monitor import Decision, FeasibilityMonitor, scalar_position
from uavcine.preflight.plan_check import PlanCheck, check_plan
from uavcine.preflight.plans import parse_plan

SHOTS: list[dict[str, Any]] = [
    {"motion": {"type": "chase"}, "shot": "MCU", "start": 0.5, "duration": 3},
    {"motion": {"type": "orbit", "angular_speed": 0.4}, "shot": "CU", "start": 3.5,
     "duration": 3},
    {"motion": {"type": "flyover", "pass_time": 1.5}, "coverage": 0.45, "start": 7,
     "duration": 3},
    {"motion": {"type": "vts", "altitude": 30}, "shot": "LS", "start": 10, "duration": 2},
    {"motion": {"type": "lts", "side": -1}, "shot": "CU", "start": 12, "duration": 2},
    {"motion": {"type": "flyby", "pass_time": 1.5}, "shot": "VLS", "start": 14, "duration": 3},
    {"motion": {"type": "lts", "distance": 120, "altitude": 10}, "shot": "CU", "start": 17,
     "duration": 1},
]  # fmt: skip


#: The paper's reading of the monitor's parameters (the tools default to TOOL_DEFAULTS).
PAPER = {"q_estimator": "causal", "rule": "paper", "r_max": AdaptiveRMax()}


@cache
def _check(estimator: str, policy: str) -> PlanCheck:
    """A plan's check; ``policy`` adaptive or fixed (the paper's rule and radius models), or a
    tracker name (the tracker-aware rule with its reach)."""
    settings: dict[str, Any] = {"q_estimator": estimator, "seed": 2}
    if policy in ("fixed", "adaptive"):
        r_max = {"policy": "fixed", "radius_px": 150} if policy == "fixed" else {"policy": policy}
        settings.update(rule="paper", tracker="paper", r_max=r_max)
    else:
        settings.update(rule="tracker", tracker=policy)
    data = {
        "target": {"synthetic": {"seed": 4}},
        "noise": {"sigma": 0.12},
        "estimator": settings,
        "shots": SHOTS,
    }
    return check_plan(parse_plan(data))


def _replay(check: PlanCheck, index: int, estimator: str) -> tuple[np.ndarray, list[Decision]]:
    """Feed one shot's fixes to a monitor; the batch rows and the decisions about their frames."""
    plan = check.plan
    shot = plan.shots[index]
    fps = plan.estimator.fps
    tl = check.timeline
    rows = np.flatnonzero(tl["shot_index"] == index)
    first, last = int(tl["frame"][rows[0]]), int(tl["frame"][rows[-1]])
    start = shot.frames(fps)[0]
    monitor = FeasibilityMonitor(
        plan.camera.build(),
        ShotType(shot.shot) if shot.shot is not None else shot.coverage_value,
        shot.motion.build(),
        fps=fps,
        target_radius=plan.target.radius,
        r_max=plan.estimator.radius_model(),
        q_estimator=estimator,
        sigma=plan.noise.axis_sigma("target"),
        uav_sigma=plan.noise.axis_sigma("uav"),
        rule=plan.estimator.rule,
        exact_focal=plan.estimator.exact_focal,
    )
    row_of = {int(k): int(r) for k, r in zip(tl["frame"][rows], rows, strict=True)}
    by_frame: dict[int, Decision] = {}
    # The batch window starts three frames before the first judged one: start there too.
    lookahead = estimator == "lookahead"
    stop = last + 1 if lookahead else last
    for k in range(first - 3, stop):
        row = k - check.span_start
        uav = (float(tl["uav_e_m"][0]), 0.0, 0.0)
        # The simulated tracker's box at the previous judged frame, in that frame's pixels (as
        # the timeline has it; none before a shot's first judged frame).
        judged = k if lookahead else k + 1
        box = None
        if judged in row_of:
            r = row_of[judged]
            scale = 1.0 if judged > first else 0.0
            box = (float(tl["box_u_px"][r] * scale), float(tl["box_v_px"][r] * scale))
        d = monitor.update((k - start) / fps, uav, check.target_measured[row], box_offset_px=box)
        if d.reason != "warmup":
            by_frame[round(d.t * fps) + start] = d
    return rows, [by_frame[int(k)] for k in tl["frame"][rows]]


@pytest.mark.parametrize(
    ("estimator", "policy"),
    [
        ("causal", "adaptive"),
        ("lookahead", "adaptive"),
        ("causal", "fixed"),
        ("kf-cv", "adaptive"),
        ("kf-cv", "kcf"),
        ("kf-ca", "csrt"),
        ("polyfit-9", "kcf"),
        ("causal", "mosse"),
    ],
)
def test_monitor_equals_batch(estimator: str, policy: str) -> None:
    check = _check(estimator, policy)
    tl = check.timeline
    assert 0 < np.count_nonzero(~tl["feasible"]) < len(tl["feasible"])  # both outcomes occur
    assert set(tl["reason"]) >= {"ok", "tracker"}
    for index in range(len(check.plan.shots)):
        rows, decisions = _replay(check, index, estimator)
        f_max = np.array([d.f_max for d in decisions])
        batch = tl["f_max_m"][rows]
        finite = np.isfinite(batch)
        np.testing.assert_array_equal(np.isfinite(f_max), finite)
        np.testing.assert_allclose(f_max[finite], batch[finite], rtol=1e-9, atol=0)
        np.testing.assert_allclose([d.f_s for d in decisions], tl["f_s_m"][rows], rtol=1e-12)
        for name in ("feasible", "tracker_ok", "zoom_ok", "reason", "feasible_mask"):
            np.testing.assert_array_equal([getattr(d, name) for d in decisions], tl[name][rows])
        tightest = [d.tightest.value if d.tightest is not None else "" for d in decisions]
        np.testing.assert_array_equal(tightest, tl["tightest"][rows])
        np.testing.assert_allclose([d.r_max_px for d in decisions], tl["r_max_px"][rows])
        commands = np.array([d.uav_command for d in decisions])
        batch_cmd = np.column_stack([tl[f"uav_{a}_m"][rows] for a in "enu"])
        np.testing.assert_allclose(commands, batch_cmd, rtol=0, atol=1e-9)
        # P(failure): the scalar path equals the batch loop's (simulate_estimators) frame by
        # frame, and so does the tracker rule's a_t.
        np.testing.assert_allclose(
            [d.p_fail for d in decisions], tl["p_fail"][rows], rtol=1e-7, atol=1e-10
        )
        np.testing.assert_allclose(
            [d.prev_offset_per_m for d in decisions],
            tl["prev_offset_per_m"][rows],
            rtol=1e-9,
            atol=1e-9,
        )
    assert 0.0 < float(np.mean(tl["p_fail"])) < 1.0


@pytest.mark.parametrize("motion_type", list(MotionType))
def test_scalar_positions_match_the_models(motion_type: MotionType) -> None:
    motion = make_motion(motion_type)
    position = scalar_position(motion)
    t = np.linspace(0.0, 20.0, 41)
    np.testing.assert_allclose([position(float(v)) for v in t], motion.position(t), atol=1e-12)


def test_generic_motion_falls_back_to_numpy() -> None:
    class Drift:
        motion_type = MotionType.CHASE

        def position(self, t: Any) -> np.ndarray:
            return np.array([-20.0 - float(t), 5.0, 8.0])

    position = scalar_position(Drift())  # type: ignore[arg-type]
    assert position(2.0) == (-22.0, 5.0, 8.0)


def test_warmup_reset_and_position_error() -> None:
    motion = make_motion(MotionType.CHASE, distance=30.0, altitude=10.0)
    mon = FeasibilityMonitor(ZENMUSE_Z30, ShotType.LS, motion, **PAPER)
    fixes = [(8.0 * k / 30.0, 0.0, 0.0) for k in range(6)]
    out = [mon.update(k / 30.0, (0.0, 0.0, 0.0), fixes[k]) for k in range(3)]
    assert [d.reason for d in out] == ["warmup", "warmup", "ok"]
    assert math.isnan(out[0].f_max) and not out[0].feasible
    # Uniform motion: q = 0, the target does not move in the image, f_max = +inf.
    assert out[2].f_max == math.inf and out[2].tightest is not None
    assert out[2].t == pytest.approx(3 / 30.0)
    # The setpoint for frame 3 is 30 m behind (x1 = -sqrt(30^2 - 10^2)) the predicted position.
    e, n, u = out[2].uav_command
    assert e == pytest.approx(8.0 * 3 / 30.0 - math.sqrt(800.0)) and u == pytest.approx(10.0)
    # Flying exactly there gives no position error.
    d = mon.update(3 / 30.0, out[2].uav_command, fixes[3])
    assert d.position_error == pytest.approx(0.0, abs=1e-12)
    assert mon.update(4 / 30.0, (e + 3.0, n + 4.0, u), fixes[4]).position_error == pytest.approx(
        5.0, abs=0.3
    )
    mon.reset()
    assert mon.update(0.0, (0.0, 0.0, 0.0), fixes[0]).reason == "warmup"


def test_standing_target_has_no_heading_yet() -> None:
    mon = FeasibilityMonitor(ZENMUSE_Z30, ShotType.MS, make_motion(MotionType.ORBIT), **PAPER)
    reasons = [mon.update(k / 30, (0, 0, 0), (0.0, 0.0, 0.0)).reason for k in range(5)]
    assert reasons == ["warmup"] * 5


def test_zoom_and_tracker_reasons() -> None:
    far = make_motion(MotionType.LTS, distance=120.0, altitude=10.0)
    mon = FeasibilityMonitor(ZENMUSE_Z30, ShotType.CU, far, **PAPER)
    for k in range(3):
        d = mon.update(k / 30, (0, 0, 0), (8.0 * k / 30, 0.0, 0.0))
    assert d.reason == "zoom" and d.tracker_ok and not d.zoom_ok
    assert d.tightest is not None and d.tightest.rank < ShotType.CU.rank
    # A 1 m jump upwards in one frame, assumed to repeat (causal q): beyond the CU's 0.53 m.
    # (Sideways would turn the TCS with the estimated velocity instead.)
    mon = FeasibilityMonitor(ZENMUSE_Z30, 0.85, make_motion(MotionType.CHASE), **PAPER)
    for k, z in enumerate((0.0, 0.0, 1.0)):
        d = mon.update(k / 30, (0, 0, 0), (8.0 * k / 30, 0.0, z))
    assert d.reason == "tracker" and d.margin < 0 and d.feasible_mask & (1 << 5) == 0


def test_bad_arguments() -> None:
    motion = make_motion(MotionType.ORBIT)
    with pytest.raises(ValueError, match="'oracle' needs the true"):
        FeasibilityMonitor(ZENMUSE_Z30, ShotType.CU, motion, q_estimator="oracle")
    with pytest.raises(ValueError, match="'q_estimator' must be one of"):
        FeasibilityMonitor(ZENMUSE_Z30, ShotType.CU, motion, q_estimator="kf-xx")
    with pytest.raises(ValueError, match="'rule' must be one of"):
        FeasibilityMonitor(ZENMUSE_Z30, ShotType.CU, motion, rule="centre")
    with pytest.raises(ValueError, match="coverage must be in"):
        FeasibilityMonitor(ZENMUSE_Z30, 1.5, motion)
    with pytest.raises(ValueError, match="'fps'"):
        FeasibilityMonitor(ZENMUSE_Z30, ShotType.CU, motion, fps=0)
    mon = FeasibilityMonitor(ZENMUSE_Z30, ShotType.CU, motion, r_max=FixedRMax(80.0))
    assert mon.update(0, (0, 0, 0), (0, 0, 0)).r_max_px == 80.0


def test_no_memory_growth_over_many_updates() -> None:
    rng = np.random.default_rng(0)
    fixes = [
        (8.0 * k / 30 + e, 0.5 * k / 30 + n, u)
        for k, (e, n, u) in enumerate((0.05 * rng.standard_normal((500, 3))).tolist())
    ]
    mon = FeasibilityMonitor(ZENMUSE_Z30, ShotType.CU, make_motion(MotionType.ORBIT))
    uav = (1.0, 2.0, 3.0)
    for k in range(1000):  # warm up: caches, interned strings
        mon.update(k / 30, uav, fixes[k % 500])
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        for k in range(10_000):
            mon.update(k / 30, uav, fixes[k % 500])
        after, _peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert after - before < 4096  # bytes: nothing accumulates per call

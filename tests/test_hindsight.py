"""Tests of uavcine.governing.hindsight: the DP equals brute force over every schedule, and no
schedule of the space beats it on the quantity it bounds."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from uavcine.governing import hindsight as hs
from uavcine.governing import policies as pol


def _brute(fail: np.ndarray, lam: float, hold: int) -> tuple[float, list[tuple[int, int]]]:
    """max over every schedule of the space of F - lam L, and every (F, L) it can reach."""
    _, m, n = fail.shape
    best, points = -np.inf, []
    for seq in itertools.product(range(n), repeat=m):
        lv = np.array([seq])
        if not hs.in_space(lv, hold, n - 1)[0]:
            continue
        f, loss = hs.schedule_score(lv, fail)
        points.append((int(f[0]), int(loss[0])))
        best = max(best, f[0] - lam * loss[0])
    return best, points


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("hold", [0, 1, 2, 3])
def test_the_dp_equals_brute_force_over_all_schedules(seed: int, hold: int) -> None:
    rng = np.random.default_rng(seed)
    fail = rng.random((1, 7, 3)) < np.array([0.1, 0.3, 0.6])  # tighter levels fail more
    for lam in (0.0, 0.4, 1.0, 2.5, 8.0):
        s = hs.best_schedule(fail, lam, hold)
        assert hs.in_space(s.levels, hold, 2)[0]
        f, loss = hs.schedule_score(s.levels, fail)
        assert (f[0], loss[0]) == (s.fidelity[0], s.losses[0])
        best, _ = _brute(fail, lam, hold)
        assert s.fidelity[0] - lam * s.losses[0] == pytest.approx(best, abs=1e-12)


def test_by_hand_a_zoom_in_waits_for_the_minimum_shot() -> None:
    # Levels MS, CU; CU fails at frame 1 only; H = 3: out at frame 1, back after 3 frames on MS.
    fail = np.zeros((1, 7, 2), dtype=bool)
    fail[0, 1, 1] = True
    s = hs.best_schedule(fail, 4.0, 3)  # a loss is worth more than the 3 frames off CU: 4 > 7 - 4
    # Out for exactly H = 3 frames over frame 1 (frames 0-2 or 1-3: both score 4).
    assert s.levels[0, 1] == 0 and (s.levels[0] == 0).sum() == 3
    assert (s.fidelity[0], s.losses[0]) == (4, 0)
    # A loss is worth less than the three frames the zoom-out costs: stay on CU (7 - 2.5 > 4).
    s = hs.best_schedule(fail, 2.5, 3)
    assert s.levels[0].tolist() == [1] * 7 and s.losses[0] == 1


@pytest.mark.parametrize("seed", range(4))
def test_no_schedule_of_the_space_beats_the_bound_on_fidelity_within_its_losses(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    fail = rng.random((2, 7, 3)) < np.array([0.05, 0.3, 0.5])
    hold = 2
    points = [_brute(fail[c : c + 1], 0.0, hold)[1] for c in range(2)]
    for budget in range(0, 6):
        b = hs.hindsight_bound(fail, budget, hold)
        assert int(b.schedule.losses.sum()) <= budget or budget < _min_losses(points)
        # Brute force over the pairs of schedules: the most fidelity within the budget.
        best = max(
            (f0 + f1 for (f0, l0), (f1, l1) in itertools.product(*points) if l0 + l1 <= budget),
            default=None,
        )
        if best is None:
            continue
        assert b.dual_fidelity >= best - 1e-9  # the dual bound holds
        assert b.schedule.fidelity.sum() <= best  # and the schedule is one of the space's


def _min_losses(points: list[list[tuple[int, int]]]) -> int:
    return sum(min(loss for _, loss in p) for p in points)


def test_smooth_and_fixed_schedules_are_in_the_space_and_do_not_beat_the_bound() -> None:
    rng = np.random.default_rng(3)
    m, levels = 400, np.array([0.3, 0.5, 0.675, 0.85])
    s = pol.Smoothness()
    p = np.clip(rng.random((3, m, 4)) * np.array([0.02, 0.05, 0.12, 0.3]), 0, 1)
    fail = rng.random((3, m, 4)) < p * 2
    step_in, step_out = np.full(m, 0.01), np.full(m, 0.05)
    sched = pol.smooth_schedule(levels, p, step_in, step_out, s, 30.0)
    hold = hs.min_shot_frames(s.min_shot_s, 30.0)
    assert hs.in_space(sched.levels, hold, 3).all()
    f_s, l_s = hs.schedule_score(sched.levels, fail)
    b = hs.hindsight_bound(fail, int(l_s.sum()), hold)
    assert b.schedule.losses.sum() <= l_s.sum()
    assert b.schedule.fidelity.sum() >= f_s.sum()
    assert b.dual_fidelity >= b.schedule.fidelity.sum()
    # Lagrangian optimality: F <= F* + lam (L - L*) for smooth's and fixed's schedules.
    fixed = np.full((3, m), 3)
    for lv in (sched.levels, fixed):
        f, loss = hs.schedule_score(lv, fail)
        assert (
            f.sum()
            <= b.schedule.fidelity.sum() + b.lam * (loss.sum() - b.schedule.losses.sum()) + 1e-6
        )


@pytest.mark.parametrize("seed", range(5))
def test_the_bound_spends_the_budget_the_multiplier_leaves(seed: int) -> None:
    """Short clips: the Lagrangian's vertex may lose less and frame less than smooth; the
    bound's schedule is never below the candidates' fidelity within the budget, and never
    above the brute-force optimum."""
    rng = np.random.default_rng(200 + seed)
    fail = rng.random((2, 7, 3)) < np.array([0.05, 0.3, 0.5])
    hold = 2
    points = [_brute(fail[c : c + 1], 0.0, hold)[1] for c in range(2)]
    # A candidate of the space: zoom out at frame 2 to the middle level, back at frame 4.
    cand = np.array([[2, 2, 1, 1, 2, 2, 2]] * 2)
    assert hs.in_space(cand, hold, 2).all()
    f_c, l_c = hs.schedule_score(cand, fail)
    b = hs.hindsight_bound(fail, int(l_c.sum()), hold, candidates=[cand])
    assert hs.in_space(b.schedule.levels, hold, 2).all()
    assert b.schedule.losses.sum() <= l_c.sum()
    assert b.schedule.fidelity.sum() >= f_c.sum()
    best = max(f0 + f1 for (f0, l0), (f1, l1) in itertools.product(*points) if l0 + l1 <= l_c.sum())
    assert b.schedule.fidelity.sum() <= best <= b.dual_fidelity + 1e-9

"""The hindsight bound of the shot governor: the fidelity-maximising level schedule that knows the
ground truth of every frame, under the smooth policy's schedule rules (docs/governor.md).

The schedule space :math:`\\mathcal{S}`: a shot level l_t in {0 .. L-1} per frame (widest first,
the requested shot last), starting from the requested shot (l_{-1} = L-1), where

* a zoom-out (l_t < l_{t-1}) may come at any frame and skip levels (safety is never delayed);
* a zoom-in is one level (l_t = l_{t-1} + 1), and only once the current level has lasted
  ``H = ceil(min_shot_s fps)`` frames (:class:`uavcine.governing.policies.Smoothness`).

Every schedule the smooth policy makes is in it (its levels obey exactly these rules; its
``hold_s`` is a rule on what it knows, P(failure), not on the schedule, so a bound with
hindsight need not keep it). A frame scores fidelity 1 at the requested level and a loss where
the ground truth fails at its level's coverage held (the candidates' ``fail``): the zoom is
taken as instantaneous here, the rate limits are applied to the bound's schedule afterwards
(:func:`uavcine.governing.policies.rate_limited`, as for the smooth policy) when it is scored.

:func:`best_schedule` maximises F - lambda L (F frames at the requested level, L losses) over
:math:`\\mathcal{S}` by dynamic programming over the states (level, frames on it capped at H),
vectorised over clips, levels and ages; the frame loop is O(M). For that lambda no schedule of
:math:`\\mathcal{S}` has F > F* with L <= L* (F <= F* + lambda (L - L*)).
:func:`hindsight_bound` picks lambda by bisection so that L* is at most a budget (the smooth
policy's losses in the same model), then spends what the multiplier leaves of the budget (the
frontier is integer, so the Lagrangian reaches only its convex hull's vertices): its schedule
is in :math:`\\mathcal{S}`, within the budget and never below the smooth policy's fidelity; its
``dual_fidelity`` is an upper bound on F*(budget), the most fidelity any schedule of
:math:`\\mathcal{S}` can have while losing no more (weak duality).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

__all__ = [
    "HindsightBound",
    "Schedule",
    "best_schedule",
    "hindsight_bound",
    "in_space",
    "min_shot_frames",
    "schedule_score",
]


class Schedule(NamedTuple):
    """A level schedule and its score in the bound's model, per clip."""

    levels: np.ndarray  # (C, M) int: level index per frame (0 = widest)
    fidelity: np.ndarray  # (C,) int: frames at the requested level
    losses: np.ndarray  # (C,) int: frames whose level fails


class HindsightBound(NamedTuple):
    """The bound's schedule at the chosen lambda, the budget it keeps and the dual bound."""

    schedule: Schedule
    lam: float  # the Lagrange multiplier of the losses
    budget: int  # the pooled losses allowed
    dual_fidelity: float  # min over the lambdas tried of max_S (F - lam L) + lam budget: >= F*


def min_shot_frames(min_shot_s: float, fps: float) -> int:
    """H: the frames a level must last before a zoom-in (the smooth policy's ``since >=
    min_shot_s fps`` on integer frame counts)."""
    return max(0, math.ceil(min_shot_s * fps - 1e-9))


def schedule_score(levels: np.ndarray, fail: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(fidelity, losses) per clip of ``levels`` (C, M) against ``fail`` (C, M, L) bool."""
    lv = np.asarray(levels)
    f = np.asarray(fail, dtype=bool)
    top = f.shape[-1] - 1
    lost = np.take_along_axis(f, lv[..., None], axis=-1)[..., 0]
    return (lv == top).sum(axis=1), lost.sum(axis=1)


def in_space(levels: np.ndarray, hold: int, top: int) -> np.ndarray:
    """Whether each clip's schedule (C, M) obeys the rules of the module docstring, (C,)."""
    lv = np.asarray(levels)
    ok = np.ones(lv.shape[0], dtype=bool)
    for c in range(lv.shape[0]):
        prev, age = top, 0
        for level in lv[c].tolist():
            if level > prev and (level != prev + 1 or age < hold):
                ok[c] = False
                break
            age = age + 1 if level == prev else 1
            prev = level
    return ok


def best_schedule(fail: np.ndarray, lam: float, hold: int) -> Schedule:
    """The schedule of the space that maximises F - ``lam`` L per clip; ``fail`` (C, M, L) bool
    (the ground truth at each level's coverage), ``hold`` = H frames. Ties go to staying, then
    to the tighter level.

    States (level l, age a): a = frames on l so far, 1 .. A with A = max(H, 1) standing for
    ">= A". From (l, a) a frame goes to (l, min(a + 1, A)) (stay), to (l', 1) for any l' < l
    (zoom out) or, where a >= H, to (l + 1, 1) (zoom in).
    """
    f = np.asarray(fail, dtype=bool)
    c_count, m_count, n_lv = f.shape
    cap = max(hold, 1)
    reward = -lam * f.astype(np.float64)
    reward[..., -1] += 1.0
    neg = -np.inf
    value = np.full((c_count, n_lv, cap), neg)  # value[c, l, a - 1] up to frame t
    value[:, :, 0] = reward[:, 0]  # frame 0 from the requested shot: stay or zoom out
    # Where each age-1 state came from (level, age index), and whether the capped age stayed.
    src = np.zeros((m_count, c_count, n_lv, 2), dtype=np.int16)
    src[0, :, :, 0] = n_lv - 1
    src[0, :, :, 1] = -1
    kept_cap = np.zeros((m_count, c_count, n_lv), dtype=bool)
    for t in range(1, m_count):
        age = value.argmax(axis=2)  # (C, L): the best age per level (the youngest on ties)
        best = np.take_along_axis(value, age[..., None], axis=2)[..., 0]
        change = np.full((c_count, n_lv), neg)
        from_level = np.zeros((c_count, n_lv), dtype=np.int64)
        for lv in range(n_lv - 1):  # zoom out to lv from the best tighter level (L <= 6)
            tighter = best[:, lv + 1 :][:, ::-1]
            j = n_lv - 1 - tighter.argmax(axis=1)  # the tightest on ties
            change[:, lv] = best[np.arange(c_count), j]
            from_level[:, lv] = j
        from_age = np.take_along_axis(age, from_level, axis=1)
        ready = value[:, :-1, cap - 1]  # zoom in to lv + 1 from lv at age >= H
        zoom_in = np.zeros((c_count, n_lv), dtype=bool)
        zoom_in[:, 1:] = ready > change[:, 1:]
        change[:, 1:] = np.where(zoom_in[:, 1:], ready, change[:, 1:])
        from_level[:, 1:] = np.where(zoom_in[:, 1:], np.arange(n_lv - 1), from_level[:, 1:])
        from_age = np.where(zoom_in, cap - 1, from_age)
        new = np.empty_like(value)
        if cap > 1:
            new[:, :, 1:] = value[:, :, :-1]
            kept_cap[t] = value[:, :, cap - 1] >= value[:, :, cap - 2]
            new[:, :, cap - 1] = np.maximum(value[:, :, cap - 1], value[:, :, cap - 2])
            new[:, :, 0] = change
            src[t, :, :, 0], src[t, :, :, 1] = from_level, from_age
        else:
            kept_cap[t] = value[:, :, 0] >= change
            new[:, :, 0] = np.maximum(value[:, :, 0], change)
            src[t, :, :, 0], src[t, :, :, 1] = from_level, 0
        value = new + reward[:, t][:, :, None]
    # Back-track, vectorised over clips; the tightest level on ties.
    flat = value.reshape(c_count, -1)
    k = flat.shape[1] - 1 - flat[:, ::-1].argmax(axis=1)
    level, age_i = k // cap, k % cap
    levels = np.empty((c_count, m_count), dtype=np.int64)
    c_all = np.arange(c_count)
    for t in range(m_count - 1, 0, -1):
        levels[:, t] = level
        if cap > 1:
            stayed = age_i > 0
            at_cap = (age_i == cap - 1) & kept_cap[t, c_all, level]
            prev_age = np.where(at_cap, age_i, age_i - 1)
        else:
            stayed = kept_cap[t, c_all, level]
            prev_age = age_i
        s_lv, s_age = src[t, c_all, level, 0], src[t, c_all, level, 1]
        level = np.where(stayed, level, s_lv).astype(np.int64)
        age_i = np.where(stayed, prev_age, s_age).astype(np.int64)
    levels[:, 0] = level
    fid, loss = schedule_score(levels, f)
    return Schedule(levels, fid, loss)


def hindsight_bound(
    fail: np.ndarray,
    budget: int,
    hold: int,
    *,
    iterations: int = 30,
    candidates: Sequence[np.ndarray] = (),
) -> HindsightBound:
    """The most fidelity with pooled losses <= ``budget`` (module notes).

    A bisection on lambda over [0, M + 1] (at lambda > M one loss outweighs every frame of
    fidelity, so the schedule there has the fewest losses the space allows; if even that
    exceeds ``budget``, it is returned). Lagrange multipliers reach only the frontier's convex
    hull, and with the budget pooled over clips the last feasible lambda may leave some of it
    unspent; so each clip then takes, greedily by fidelity gained per loss spent, the schedule
    of the bracket's other end or of ``candidates`` (schedules of the space, (C, M) level
    indices: the smooth policy's), and the result is never below the best single candidate
    within the budget. ``dual_fidelity`` bounds F*(budget) from above whatever the gap.
    """
    f = np.asarray(fail, dtype=bool)
    lo, hi = 0.0, float(f.shape[1] + 1)
    best = best_schedule(f, lo, hold)
    dual = float(best.fidelity.sum())  # lam = 0: F* itself, plus 0 * budget
    if int(best.losses.sum()) <= budget:
        return HindsightBound(best, lo, budget, dual)
    feasible = best_schedule(f, hi, hold)
    lam, above = hi, best
    dual = min(dual, _dual(feasible, hi, budget))
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        s = best_schedule(f, mid, hold)
        dual = min(dual, _dual(s, mid, budget))
        if int(s.losses.sum()) <= budget:
            hi, feasible, lam = mid, s, mid
        else:
            lo, above = mid, s
    if int(feasible.losses.sum()) > budget:
        return HindsightBound(feasible, lam, budget, dual)
    others = [above, *(Schedule(c, *schedule_score(c, f)) for c in candidates)]
    mixed = _spend(feasible, others, budget)
    for c in others[1:]:  # a whole candidate within the budget, if it has more fidelity
        if int(c.losses.sum()) <= budget and c.fidelity.sum() > mixed.fidelity.sum():
            mixed = c
    return HindsightBound(mixed, lam, budget, dual)


def _spend(base: Schedule, others: Sequence[Schedule], budget: int) -> Schedule:
    """``base`` with clips swapped for another schedule's, the swap of most fidelity per loss
    first, while the pooled losses stay <= ``budget`` (a loop over clips, not frames)."""
    levels = base.levels.copy()
    fid, loss = base.fidelity.copy(), base.losses.copy()
    spare = budget - int(loss.sum())
    while True:
        best: tuple[float, int, int] | None = None
        for k, o in enumerate(others):
            d_f = o.fidelity - fid
            d_l = o.losses - loss
            for c in np.flatnonzero((d_f > 0) & (d_l <= spare)).tolist():
                ratio = math.inf if d_l[c] <= 0 else float(d_f[c]) / float(d_l[c])
                if best is None or ratio > best[0]:
                    best = (ratio, k, c)
        if best is None:
            break
        _, k, c = best
        o = others[k]
        spare -= int(o.losses[c] - loss[c])
        levels[c], fid[c], loss[c] = o.levels[c], o.fidelity[c], o.losses[c]
    return Schedule(levels, fid, loss)


def _dual(s: Schedule, lam: float, budget: int) -> float:
    """max_S (F - lam L) + lam budget, pooled over clips (an upper bound on F at L <= budget)."""
    return float(s.fidelity.sum() - lam * s.losses.sum() + lam * budget)

"""Shot-governor policies: which coverage to command at each frame, given the requested shot.

Every policy works on a grid of candidate coverages (widest first, the requested shot's last) and
returns the commanded coverage per clip and frame, (C, M). The candidates' per-frame verdicts come
from :mod:`uavcine.governing.batch` (the rule, P(failure), the ground truth):

* :func:`fixed`: always the requested shot (the baseline);
* :func:`fallback`: the rule's tightest feasible shot level (:func:`uavcine.model.feasibility.
  judge` on each level), the widest level where none is;
* :func:`probabilistic`: the tightest candidate with P(failure) <= alpha;
* :func:`smooth`: the probabilistic policy with cinematographic constraints
  (:class:`Smoothness`): zoom out at once when the current level's P(failure) exceeds alpha,
  zoom in one level at a time, only after the tighter level has been safe (P <= alpha_in) for
  ``hold_s`` and the current level has lasted ``min_shot_s``, and move the zoom at most at the
  asymmetric rates (fast out, slow in: Tordoff & Murray's reactive zoom);
* :func:`oracle`: the hindsight bound (:mod:`uavcine.governing.hindsight`): knowing every
  frame's ground truth, the schedule with the most frames at the requested shot that loses no
  more than the smooth policy, under the same minimum shot, one level per zoom-in, and rates.

Rates are in mm/s of 35 mm-equivalent focal length; :func:`coverage_steps` turns them into the
largest coverage change per frame at the requested shot's focal length, so that the dolly zoom
a motion needs to keep a coverage (fly-by, fly-over) is not counted as a shot change.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from uavcine.governing import hindsight
from uavcine.model.camera import Camera
from uavcine.model.feasibility import tightest_shot
from uavcine.util.validation import FloatArray

__all__ = [
    "LEAST_RISK_TOL",
    "POLICIES",
    "LevelSchedule",
    "Smoothness",
    "coverage_steps",
    "crop_factor",
    "fallback",
    "fixed",
    "oracle",
    "probabilistic",
    "rate_limited",
    "smooth",
    "smooth_schedule",
    "smooth_step",
]

#: The policies' names (the CLI's ``--governor``).
POLICIES: tuple[str, ...] = ("fixed", "fallback", "probabilistic", "smooth", "oracle")

#: The diagonal of a 36 x 24 mm frame [m]: 35 mm-equivalent focal length = f x this / diagonal.
FULL_FRAME_DIAGONAL = math.hypot(36e-3, 24e-3)


def crop_factor(camera: Camera) -> float:
    """35 mm-equivalent focal length per focal length (the Z30's 1920 x 1080 at 2.9 um: 6.77)."""
    diagonal = math.hypot(
        camera.width_px * camera.pixel_width, camera.height_px * camera.pixel_height
    )
    return FULL_FRAME_DIAGONAL / diagonal


@dataclass(frozen=True, slots=True)
class Smoothness:
    """The smooth policy's constraints (and the oracle's rates and minimum shot), with reasons.

    Attributes
    ----------
    alpha : float
        Zoom out when the current level's P(failure) exceeds this. 0.1: the tracker keeps
        about nine frames in ten even at the edge of the allowed risk; KCF re-detection after a
        loss costs more than a short wider framing.
    alpha_in : float
        Zoom in only to a level whose P(failure) is below this (hysteresis: half of ``alpha``,
        so that a risk hovering at alpha does not make the zoom pump).
    hold_s : float
        The tighter level must have been safe this long before zooming in [s]; 2 s spans the
        risk's own time scale in the scenarios (GNSS degradation, a manoeuvre).
    min_shot_s : float
        A level lasts at least this long before zooming in again [s]: 4 s, a short shot in
        edited footage (cuts every 3-6 s); zooming out for safety is never delayed.
    zoom_out_mm_s : float
        Largest zoom-out rate [mm/s of 35 mm-equivalent]: 200 mm/s, a fast servo zoom (CU to
        MCU at 30 m, 270 to 214 mm equivalent, in about 0.3 s); zooming out protects the track.
    zoom_in_mm_s : float
        Largest zoom-in rate [mm/s, 35 mm-equivalent]: 30 mm/s, a slow push-in (MCU back to CU
        in about 2 s), the speed at which a zoom reads as intended on screen.
    futility : float
        Where no level has P <= alpha, take the tightest whose P is within this fraction of
        the least risky level's: 1.0, zoom out a further level only to halve the risk. Each
        level further costs two more shot changes (out through it and back), and with a reach
        proportional to the ROI the wide levels are all about as risky (the rule is scale
        invariant there): framing wider would cost fidelity and switches for little. (0.5 until
        the UAV receiver's variance was dropped from the paper rule's P(failure), where it
        cancels: the lower P then sent the policy to MS for a sixth of the risk and 3.5 switches
        per minute on ``canopy``; tuned on seed 100.)
    """

    alpha: float = 0.1
    alpha_in: float = 0.05
    hold_s: float = 2.0
    min_shot_s: float = 4.0
    zoom_out_mm_s: float = 200.0
    zoom_in_mm_s: float = 30.0
    futility: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha_in <= self.alpha < 1.0:
            raise ValueError(f"need 0 < alpha_in <= alpha < 1: {self.alpha_in}, {self.alpha}")
        for name in ("hold_s", "min_shot_s"):
            if not math.isfinite(getattr(self, name)) or getattr(self, name) < 0:
                raise ValueError(f"'{name}' must be finite and >= 0: {getattr(self, name)}")
        if not self.futility >= 0:
            raise ValueError(f"'futility' must be >= 0: {self.futility}")
        for name in ("zoom_out_mm_s", "zoom_in_mm_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"'{name}' must be > 0: {getattr(self, name)}")


def coverage_steps(
    requested: float, requested_focal: FloatArray, camera: Camera, fps: float, s: Smoothness
) -> tuple[FloatArray, FloatArray]:
    """Largest coverage change per frame inwards and outwards, each (M,): the rates in mm/s of
    35 mm-equivalent at the requested shot's focal length ``requested_focal`` (M,) [m]
    (coverage is proportional to focal length at a given distance)."""
    f35 = np.asarray(requested_focal, dtype=np.float64) * crop_factor(camera) * 1e3  # [mm]
    per_mm = requested / f35  # coverage per mm of 35 mm-equivalent focal length
    return per_mm * s.zoom_in_mm_s / fps, per_mm * s.zoom_out_mm_s / fps


def fixed(grid: FloatArray, shape: tuple[int, int]) -> FloatArray:
    """The requested coverage (``grid[-1]``) at every frame, (C, M)."""
    return np.full(shape, float(grid[-1]))


def _tightest(grid: FloatArray, ok: np.ndarray) -> FloatArray:
    """grid[tightest True along the last axis], the widest candidate where none, (C, M)."""
    k = tightest_shot(ok)
    out: FloatArray = np.asarray(grid)[np.maximum(k, 0)]
    return out


def fallback(levels: FloatArray, rule_ok: np.ndarray) -> FloatArray:
    """The tightest level the rule holds, (C, M); ``rule_ok`` (C, M, L) per level."""
    return _tightest(levels, rule_ok)


#: Relative tolerance of "the least risky": where the reach is proportional to the ROI the
#: wide candidates' P(failure) are equal in exact arithmetic, and rounding must not pick one.
LEAST_RISK_TOL = 1e-9


def probabilistic(grid: FloatArray, p_fail: FloatArray, alpha: float) -> FloatArray:
    """The tightest candidate with P(failure) <= ``alpha``, (C, M); ``p_fail`` (C, M, K). Where
    none is, the tightest of the least risky candidates (within :data:`LEAST_RISK_TOL`)."""
    p = np.asarray(p_fail)
    least = p.min(axis=-1, keepdims=True) * (1.0 + LEAST_RISK_TOL)
    ok = (p <= alpha) | ((p <= least) & ~(p <= alpha).any(-1, keepdims=True))
    return _tightest(grid, ok)


def smooth_step(
    state: list[float],
    p_levels: list[float],
    levels: tuple[float, ...],
    step_in: float,
    step_out: float,
    s: Smoothness,
    fps: float,
) -> float:
    """One frame of :func:`smooth` for one clip: updates ``state`` = [level, frames on it, safe
    streak of the next tighter level, commanded coverage] in place and returns the coverage.

    Scalar on purpose: the batch path loops over clips and frames with it, the on-line
    :class:`uavcine.governing.batch.ShotGovernor` calls it once per update, so both decide
    with the same arithmetic.
    """
    level, since, streak, cov = int(state[0]), state[1], state[2], state[3]
    n = len(levels)
    # The tightest level with P <= alpha, or, where none is, with P within ``futility`` of the
    # least risky level's (zooming out further must cut the risk, not just frame wider).
    best = min(p_levels)
    bar = max(s.alpha, best * (1.0 + s.futility))
    need = 0
    for k in range(n):
        if p_levels[k] <= bar:
            need = k
    if need < level:  # safety first: out at once, whatever the shot's age
        level, since, streak = need, 0.0, 0.0
    elif level < n - 1:
        streak = streak + 1.0 if p_levels[level + 1] <= s.alpha_in else 0.0
        if streak >= s.hold_s * fps and since >= s.min_shot_s * fps:
            level, since, streak = level + 1, 0.0, 0.0
    since += 1.0
    target = levels[level]
    cov = min(max(target, cov - step_out), cov + step_in)
    state[0], state[1], state[2], state[3] = float(level), since, streak, cov
    return cov


class LevelSchedule(NamedTuple):
    """A policy's shot levels and commanded coverages, (C, M) each."""

    levels: np.ndarray  # level index per frame (0 = widest)
    coverage: FloatArray  # the commanded coverage, rate-limited towards the level


def smooth_schedule(
    levels: FloatArray,
    p_levels: FloatArray,
    step_in: FloatArray,
    step_out: FloatArray,
    s: Smoothness,
    fps: float,
) -> LevelSchedule:
    """The smooth policy's levels and coverage per clip and frame: zoom out at once when the
    current level's P(failure) exceeds alpha, zoom in one level at a time after the tighter
    level has been safe for ``hold_s`` and the shot has lasted ``min_shot_s``, at the rates of
    :class:`Smoothness`. ``p_levels`` (C, M, L) P(failure) per level, ``step_in``/``step_out``
    (M,) from :func:`coverage_steps`. Starts at the requested shot."""
    lv = tuple(float(v) for v in levels)
    p = np.asarray(p_levels, dtype=np.float64)
    c_count, m_count, _ = p.shape
    out = np.empty((c_count, m_count))
    idx = np.empty((c_count, m_count), dtype=np.int64)
    si, so = np.asarray(step_in).tolist(), np.asarray(step_out).tolist()
    for c in range(c_count):
        state = [float(len(lv) - 1), 0.0, 0.0, lv[-1]]
        rows = p[c].tolist()
        for m in range(m_count):
            out[c, m] = smooth_step(state, rows[m], lv, si[m], so[m], s, fps)
            idx[c, m] = int(state[0])
    return LevelSchedule(idx, out)


def smooth(
    levels: FloatArray,
    p_levels: FloatArray,
    step_in: FloatArray,
    step_out: FloatArray,
    s: Smoothness,
    fps: float,
) -> FloatArray:
    """The smooth policy's coverage per clip and frame, (C, M) (:func:`smooth_schedule`)."""
    return smooth_schedule(levels, p_levels, step_in, step_out, s, fps).coverage


def rate_limited(
    target: FloatArray, step_in: FloatArray, step_out: FloatArray, start: float
) -> FloatArray:
    """The commanded coverage that follows ``target`` (C, M) from ``start`` at most
    ``step_in``/``step_out`` (M,) a frame, as :func:`smooth_step` moves it:
    c_t = min(max(target_t, c_{t-1} - out_t), c_{t-1} + in_t)."""
    tg = np.asarray(target, dtype=np.float64)
    si, so = np.asarray(step_in, float), np.asarray(step_out, float)
    out = np.empty_like(tg)
    cov = np.full(tg.shape[0], float(start))
    for m in range(tg.shape[1]):  # a recursion in time, vectorised over clips
        cov = np.minimum(np.maximum(tg[:, m], cov - so[m]), cov + si[m])
        out[:, m] = cov
    return out


def oracle(
    levels: FloatArray,
    fail_levels: np.ndarray,
    step_in: FloatArray,
    step_out: FloatArray,
    s: Smoothness,
    fps: float,
    *,
    budget: int,
    candidates: tuple[np.ndarray, ...] = (),
) -> LevelSchedule:
    """The hindsight bound's schedule (:mod:`uavcine.governing.hindsight`): the most frames at
    the requested shot with at most ``budget`` losses (pooled over clips) among the level
    schedules under the minimum-shot rule, knowing ``fail_levels`` (C, M, L) (each level's
    ground truth held); ``candidates``, schedules of that space (level indices (C, M), the
    smooth policy's), that the bound's schedule must not fall below. Its coverage is
    rate-limited as the smooth policy's, each zoom-out begun just early enough (it knows the
    future) to be on the level by the frame the schedule needs it: the target is
    min_k (level_{t+k} + the zoom-out of k frames), the backward cone of the zoom-out rate (a
    reversed cumulative minimum)."""
    hold = hindsight.min_shot_frames(s.min_shot_s, fps)
    bound = hindsight.hindsight_bound(
        np.asarray(fail_levels, dtype=bool), budget, hold, candidates=candidates
    )
    lv = np.asarray(levels, dtype=np.float64)
    sched = bound.schedule.levels
    # b_t = the zoom-out from frame 0 to t; min_{u >= t} (level_u + b_u - b_t).
    b = np.concatenate([[0.0], np.cumsum(np.asarray(step_out, float)[1:])])
    cone = np.minimum.accumulate((lv[sched] + b)[:, ::-1], axis=1)[:, ::-1] - b
    # The level itself where the cone does not bind (b's rounding must not move it by 1e-16).
    target = np.where(cone < lv[sched] - 1e-12, cone, lv[sched])
    return LevelSchedule(sched, rate_limited(target, step_in, step_out, float(lv[-1])))

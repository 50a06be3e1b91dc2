"""Scores of a shot governor in the closed loop: tracker losses, fidelity to the requested shot,
smoothness.

Per clip x frame arrays in, one :class:`GovernorScore` out (pooled over clips, and over cells with
:func:`pool`):

* ``loss_rate``: share of frames whose ground truth fails at the governed focal length;
* ``fidelity``: share of frames at the requested shot type; ``coverage_error``: mean
  |coverage - requested| (fractions of the frame height);
* ``switches_per_min``: changes of the frame's shot type per minute of footage;
* ``max_zoom_rate_mm_s``: the largest focal-length rate, mm/s of 35 mm-equivalent (a dolly zoom
  that keeps a coverage counts too: it is what the lens does).

The policies themselves are in :mod:`uavcine.governing.policies`;
:mod:`uavcine.experiments.governor_runs` runs them over the evaluation's cells and these scores.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from uavcine.util.validation import FloatArray

__all__ = ["GovernorScore", "SeedInterval", "pool", "score", "t_interval"]


@dataclass(frozen=True, slots=True)
class GovernorScore:
    """Counts behind the scores (so cells pool exactly) and the scores themselves."""

    frames: int
    losses: int
    at_shot: int
    coverage_error_sum: float
    switches: int
    minutes: float
    max_zoom_rate_mm_s: float

    @property
    def loss_rate(self) -> float:
        return self.losses / self.frames if self.frames else 0.0

    @property
    def fidelity(self) -> float:
        return self.at_shot / self.frames if self.frames else 0.0

    @property
    def coverage_error(self) -> float:
        return self.coverage_error_sum / self.frames if self.frames else 0.0

    @property
    def switches_per_min(self) -> float:
        return self.switches / self.minutes if self.minutes else 0.0

    def as_dict(self) -> dict[str, float | int]:
        """JSON-ready, rounded to 6 digits."""
        return {
            "frames": self.frames,
            "loss_rate": round(self.loss_rate, 6),
            "fidelity": round(self.fidelity, 6),
            "coverage_error": round(self.coverage_error, 6),
            "switches_per_min": round(self.switches_per_min, 6),
            "max_zoom_rate_mm_s": round(self.max_zoom_rate_mm_s, 6),
        }


def score(
    failure: np.ndarray,
    shot: np.ndarray,
    coverage: FloatArray,
    focal: FloatArray,
    *,
    requested_shot: int,
    requested_coverage: float,
    fps: float,
    crop: float,
) -> GovernorScore:
    """Score one cell, arrays (C, M): ground-truth failures, shot-type index and coverage of
    each frame, focal length [m]; ``crop`` the 35 mm-equivalent factor
    (:func:`uavcine.governing.policies.crop_factor`)."""
    f = np.asarray(failure, dtype=bool)
    s = np.asarray(shot)
    c = np.asarray(coverage, dtype=np.float64)
    c_count, m_count = f.shape
    rate = np.abs(np.diff(np.asarray(focal, np.float64), axis=1)) * fps * crop * 1e3
    return GovernorScore(
        frames=int(f.size),
        losses=int(f.sum()),
        at_shot=int((s == requested_shot).sum()),
        coverage_error_sum=float(np.abs(c - requested_coverage).sum()),
        switches=int((np.diff(s, axis=1) != 0).sum()),
        minutes=c_count * m_count / fps / 60.0,
        max_zoom_rate_mm_s=float(rate.max()) if rate.size else 0.0,
    )


def pool(scores: Iterable[GovernorScore]) -> GovernorScore:
    """Cells pooled: counts summed, the largest zoom rate."""
    items = list(scores)
    return GovernorScore(
        frames=sum(x.frames for x in items),
        losses=sum(x.losses for x in items),
        at_shot=sum(x.at_shot for x in items),
        coverage_error_sum=sum(x.coverage_error_sum for x in items),
        switches=sum(x.switches for x in items),
        minutes=sum(x.minutes for x in items),
        max_zoom_rate_mm_s=max((x.max_zoom_rate_mm_s for x in items), default=0.0),
    )


@dataclass(frozen=True, slots=True)
class SeedInterval:
    """A score over seeds: the mean and its two-sided 95 % Student-t interval (n - 1 degrees of
    freedom; the seeds are independent draws of riders and noise, each seed's score one
    value). With one seed the interval is the point."""

    mean: float
    low: float
    high: float
    n: int

    def as_dict(self) -> dict[str, float | int | list[float]]:
        return {
            "mean": round(self.mean, 6),
            "ci95": [round(self.low, 6), round(self.high, 6)],
            "seeds": self.n,
        }

    def text(self, digits: int = 3) -> str:
        """``mean [low, high]``."""
        if self.n < 2:
            return f"{self.mean:.{digits}f}"
        return f"{self.mean:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"


def t_interval(values: Sequence[float]) -> SeedInterval:
    """The mean of ``values`` (one per seed) and its 95 % t-interval, mean +- t_{0.975, n-1}
    s / sqrt(n) with s the sample standard deviation; NaN values (a ratio to a zero) are
    dropped."""
    x = [float(v) for v in values if not math.isnan(float(v))]
    n = len(x)
    if n == 0:
        return SeedInterval(math.nan, math.nan, math.nan, 0)
    mean = sum(x) / n
    if n < 2:
        return SeedInterval(mean, mean, mean, n)
    from scipy.stats import t  # the evaluation stack: imported where used

    sd = math.sqrt(sum((v - mean) ** 2 for v in x) / (n - 1))
    half = float(t.ppf(0.975, n - 1)) * sd / math.sqrt(n)
    return SeedInterval(mean, mean - half, mean + half, n)

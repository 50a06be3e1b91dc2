"""A tracker's reach model fitted to the one-frame jump trials (:mod:`.jump_trials`).

The model is :class:`uavcine.model.tracker_models.TrackerModel`'s

    reach(r, b) = min(slope r + intercept, cap, border_gain b)        [px at 360 lines]

with r the ROI radius and b the distance from the ROI centre to the nearest frame border, both
at the calibration resolution. It is fitted in two steps from the 50 % crossings of the trials'
cells (:func:`cell_crossings`: one :func:`uavcine.experiments.threshold_fit.fit_threshold` per
coverage x border distance x direction, on the measured jump in pixels):

1. the *free* reach, slope r + intercept: weighted least squares over the centred cells (random
   directions that keep the ROI in the frame), with relative weights 1 / crossing^2 (the
   crossings' spread grows with them); slope and intercept are kept >= 0 (a negative one is
   pinned to 0 and the other refitted);
2. the border gain: the g that minimises the same weighted squares of min(free(r), g b) against
   the border cells (jumps straight towards the border the ROI sits near), on a fine geometric
   grid of g. Where the border never binds (every border cell reaches as far as the free reach),
   the loss is flat above some g, and the smallest minimiser is kept: a lower bound, flagged in
   ``border_bound``.

No cap is fitted: the free reach of the larger ROIs is censored by the frame (the longest jump
that keeps a CU ROI in a 640 x 360 frame is about 1.1 r), so the data cannot show one;
``cap_px`` stays ``inf`` (:mod:`uavcine.experiments.wide_reach` measures that reach on a wider
canvas: CSRT's and MOSSE's keep growing up to CU, docs/trackers.md). Cells whose crossing is
censored (no failure, or only failures, or a
crossing beyond the longest jump tried) are left out of the fits and listed, and so are the
centred cells whose crossing lies beyond :data:`FRAME_LIMITED` of their longest jump: there the
frame, not the tracker, bounds the jumps (the longest random jumps end with the ROI against a
border, where the border cells show the reach falls). The 95 % intervals are percentile
intervals over bootstrap replicates: each replicate refits both steps on one bootstrap resample
of every cell's trials (:func:`uavcine.experiments.threshold_fit.bootstrap_thresholds`), a cell
whose resample has no crossing being left out of that replicate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from uavcine.experiments.jump_trials import JumpTrials
from uavcine.experiments.threshold_fit import (
    ThresholdFit,
    bootstrap_thresholds,
    fit_threshold,
    percentile_interval,
)
from uavcine.model.tracker_models import CALIBRATION_HEIGHT_PX, TrackerModel
from uavcine.util.validation import FloatArray

__all__ = [
    "FRAME_LIMITED",
    "GAIN_GRID",
    "CellCrossing",
    "ReachFit",
    "cell_crossings",
    "fit_border_gain",
    "fit_free_reach",
    "fit_reach",
]

#: A centred cell whose crossing is beyond this fraction of its longest jump is frame-limited.
FRAME_LIMITED = 0.8
#: The border gains searched (geometric, 0.2 to 5, 0.5 % apart).
GAIN_GRID: FloatArray = np.geomspace(0.2, 5.0, 646)


@dataclass(frozen=True, slots=True, eq=False)
class CellCrossing:
    """The 50 % crossing of one cell's trials, in pixels at the calibration resolution.

    Attributes
    ----------
    coverage : float
        The cell's coverage.
    border_px : float
        Nominal distance of the ROI centre to the nearest border [px at 360 lines]; NaN for the
        centred cells.
    direction : str
        ``"random"`` or ``"border"``.
    roi_radius_px : float
        Mean ROI radius of the cell's trials [px at 360 lines].
    fit : ThresholdFit
        :func:`fit_threshold` of the measured jumps [px at 360 lines] (``fit.w`` is the reach).
    boots : ndarray, shape (B,)
        Bootstrap crossings (``inf`` / 0 where a resample has no failure / only failures).
    max_jump_px : float
        The longest jump of the cell's trials [px at 360 lines].
    """

    coverage: float
    border_px: float
    direction: str
    roi_radius_px: float
    fit: ThresholdFit
    boots: FloatArray = field(repr=False)
    max_jump_px: float = math.inf

    @property
    def centred(self) -> bool:
        """A cell of the free reach (centred ROI, random directions)."""
        return math.isnan(self.border_px) and self.direction == "random"

    @property
    def usable(self) -> bool:
        """The crossing enters the fit (module notes): finite, not censored, and for a centred
        cell not frame-limited."""
        w = self.fit.w
        if not math.isfinite(w) or self.fit.censored:
            return False
        return not (self.centred and w > FRAME_LIMITED * self.max_jump_px)

    def as_dict(self) -> dict[str, object]:
        """JSON-ready."""
        return {
            "coverage": self.coverage,
            "border_px": None if math.isnan(self.border_px) else self.border_px,
            "direction": self.direction,
            "roi_radius_px": round(self.roi_radius_px, 2),
            "max_jump_px": round(self.max_jump_px, 2),
            "fitted": self.usable,
            "reach_px": self.fit.as_dict(),
        }


def cell_crossings(trials: JumpTrials, *, n_boot: int = 500, seed: int = 0) -> list[CellCrossing]:
    """One :class:`CellCrossing` per (coverage, border, direction) cell with valid trials, in
    the order of the trials; lengths are scaled to :data:`CALIBRATION_HEIGHT_PX` lines."""
    s = CALIBRATION_HEIGHT_PX / float(trials.image_height_px)
    border_key = np.where(np.isnan(trials.border_px), -1.0, trials.border_px)
    keys = list(dict.fromkeys(zip(trials.coverage, border_key, trials.direction, strict=True)))
    out: list[CellCrossing] = []
    for c, b, d in keys:
        m = trials.valid & (trials.coverage == c) & (border_key == b) & (trials.direction == d)
        if not m.any():
            continue
        jump = trials.jump_px[m] * s
        fit = fit_threshold(jump, trials.failed[m], n_boot=0)
        boots = np.empty(0)
        if n_boot > 0:  # fit_threshold's own interval, from the same resamples, computed once
            boots = bootstrap_thresholds(jump, trials.failed[m], n_boot=n_boot, seed=seed)
            lo, hi = percentile_interval(boots)
            fit = replace(fit, ci_low=lo, ci_high=hi)
        border = math.nan if b < 0 else float(b) * s
        radius = float(trials.roi_radius_px[m].mean()) * s
        top = float(jump.max())
        out.append(CellCrossing(float(c), border, str(d), radius, fit, boots, top))
    return out


def fit_free_reach(
    radius: FloatArray, reach: FloatArray, weights: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Weighted least squares reach = slope r + intercept, batched over replicates.

    Parameters
    ----------
    radius : ndarray, shape (n,)
        ROI radii of the cells [px].
    reach : ndarray, shape (B, n)
        Crossings per replicate [px]; non-finite or <= 0 entries are left out of their row.
    weights : ndarray, shape (n,)
        Weights of the cells.

    Returns
    -------
    slope, intercept : ndarray, shape (B,)
        Both >= 0 (module notes); NaN for a row with fewer than two cells (one cell: a line
        through the origin).

    Examples
    --------
    >>> s, c = fit_free_reach(np.array([10.0, 20.0, 30.0]), np.array([[25.0, 45.0, 65.0]]),
    ...                       np.ones(3))
    >>> round(float(s[0]), 6), round(float(c[0]), 6)
    (2.0, 5.0)
    """
    ok = np.isfinite(reach) & (reach > 0)
    w = np.where(ok, weights[None, :], 0.0)
    y = np.where(ok, reach, 0.0)
    r = radius[None, :]
    s0, s1, s2 = w.sum(axis=1), (w * r).sum(axis=1), (w * r * r).sum(axis=1)
    t0, t1 = (w * y).sum(axis=1), (w * r * y).sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        det = s0 * s2 - s1 * s1
        slope = (s0 * t1 - s1 * t0) / det
        intercept = (s2 * t0 - s1 * t1) / det
        through_origin = t1 / s2
        flat = t0 / s0
    n = ok.sum(axis=1)
    # Negative coefficients are pinned to 0 and the other refitted (a reach is never negative).
    neg_c = intercept < 0
    slope = np.where(neg_c, through_origin, slope)
    intercept = np.where(neg_c, 0.0, intercept)
    neg_s = slope < 0
    slope = np.where(neg_s, 0.0, slope)
    intercept = np.where(neg_s, flat, intercept)
    one = n == 1
    slope = np.where(one, through_origin, np.where(n < 1, np.nan, slope))
    intercept = np.where(one, 0.0, np.where(n < 1, np.nan, intercept))
    return slope, intercept


def fit_border_gain(
    radius: FloatArray,
    border: FloatArray,
    reach: FloatArray,
    weights: FloatArray,
    slope: FloatArray,
    intercept: FloatArray,
    grid: FloatArray = GAIN_GRID,
) -> tuple[FloatArray, np.ndarray]:
    """The border gain g minimising sum w (min(slope r + intercept, g b) - reach)^2 per replicate.

    Parameters
    ----------
    radius, border : ndarray, shape (n,)
        ROI radius and border distance of the border cells [px].
    reach : ndarray, shape (B, n)
        Their crossings per replicate [px] (non-finite or <= 0: left out).
    weights : ndarray, shape (n,)
        Weights of the cells.
    slope, intercept : ndarray, shape (B,)
        The free reach of each replicate.
    grid : ndarray, shape (G,)
        The gains searched.

    Returns
    -------
    gain : ndarray, shape (B,)
        The smallest minimiser on the grid (NaN for a row without cells or free reach).
    bound : ndarray of bool, shape (B,)
        The loss is flat from ``gain`` up (the border never binds): ``gain`` is a lower bound.

    Examples
    --------
    >>> r, b = np.full(3, 10.0), np.array([20.0, 40.0, 200.0])
    >>> g, bound = fit_border_gain(r, b, np.array([[16.0, 32.0, 50.0]]), np.ones(3),
    ...                            np.array([4.0]), np.array([10.0]))
    >>> round(float(g[0]), 2), bool(bound[0])
    (0.8, False)
    """
    ok = np.isfinite(reach) & (reach > 0)
    w = np.where(ok, weights[None, :], 0.0)[:, None, :]  # (B, 1, n)
    y = np.where(ok, reach, 0.0)[:, None, :]
    free = (slope[:, None] * radius[None, :] + intercept[:, None])[:, None, :]  # (B, 1, n)
    pred = np.minimum(free, grid[None, :, None] * border[None, None, :])  # (B, G, n)
    loss = (w * (pred - y) ** 2).sum(axis=2)  # (B, G)
    best = loss.min(axis=1)
    tol = 1e-9 * np.maximum(best, 1e-12)
    first = np.argmax(loss <= (best + tol)[:, None], axis=1)
    gain = grid[first]
    bound = np.abs(loss[:, -1] - best) <= tol
    bad = ~ok.any(axis=1) | ~np.isfinite(slope) | ~np.isfinite(intercept)
    return np.where(bad, np.nan, gain), bound & ~bad


@dataclass(frozen=True, slots=True, eq=False)
class ReachFit:
    """A tracker's fitted reach model (module notes).

    Attributes
    ----------
    tracker : str
        Tracker name.
    slope, intercept_px, border_gain : float
        The coefficients (lengths at 360 lines).
    ci : dict of str to (float, float)
        Their percentile bootstrap intervals (NaN without bootstrap).
    border_bound : bool
        The border never binds in the trials: ``border_gain`` is a lower bound.
    cells : tuple of CellCrossing
        Every cell, those fitted and the censored ones.
    replicates : int
        Bootstrap replicates behind ``ci``.
    """

    tracker: str
    slope: float
    intercept_px: float
    border_gain: float
    ci: dict[str, tuple[float, float]]
    border_bound: bool
    cells: tuple[CellCrossing, ...]
    replicates: int

    cap_px: float = math.inf

    @property
    def censored(self) -> tuple[CellCrossing, ...]:
        """Cells left out of the fit (censored or frame-limited, :attr:`CellCrossing.usable`)."""
        return tuple(c for c in self.cells if not c.usable)

    def model(self, source: str = "") -> TrackerModel:
        """The :class:`TrackerModel` of these coefficients."""
        return TrackerModel(
            self.tracker,
            slope=self.slope,
            intercept_px=self.intercept_px,
            cap_px=self.cap_px,
            border_gain=self.border_gain,
            ci=dict(self.ci),
            source=source,
        )

    def predict(self, radius_px: FloatArray, border_px: FloatArray) -> FloatArray:
        """reach(r, b) at 360 lines, broadcast (NaN border: the free reach)."""
        free = np.minimum(self.slope * radius_px + self.intercept_px, self.cap_px)
        limited = np.minimum(free, self.border_gain * np.nan_to_num(border_px, nan=np.inf))
        out: FloatArray = np.asarray(limited, dtype=np.float64)
        return out

    def preset(self) -> dict[str, object]:
        """The entry of ``tracker_models.json`` (:func:`uavcine.model.tracker_models.
        load_tracker_models`): coefficients rounded to 4 digits and their intervals."""

        def r(v: float) -> float | None:
            return round(v, 4) if math.isfinite(v) else None

        out: dict[str, object] = {
            "slope": r(self.slope),
            "intercept_px": r(self.intercept_px),
            "border_gain": r(self.border_gain),
        }
        if math.isfinite(self.cap_px):
            out["cap_px"] = r(self.cap_px)
        out["ci"] = {k: [r(lo), r(hi)] for k, (lo, hi) in self.ci.items()}
        return out


def fit_reach(tracker: str, cells: Sequence[CellCrossing], *, level: float = 0.95) -> ReachFit:
    """Fit :class:`ReachFit` to a tracker's cell crossings (module notes).

    Raises
    ------
    ValueError
        Without any uncensored centred cell (no free reach to fit).
    """
    free = [c for c in cells if c.centred]
    border = [c for c in cells if c.direction == "border"]
    n_boot = min((c.boots.size for c in cells), default=0)

    def rows(group: list[CellCrossing]) -> FloatArray:
        point = np.array([[c.fit.w if c.usable else math.nan for c in group]])
        boots = np.array([c.boots[:n_boot] for c in group]).T.reshape(n_boot, len(group))
        out: FloatArray = np.concatenate([point, boots], axis=0)  # (1 + B, n)
        return out

    yf = rows(free)
    if not np.isfinite(yf[0]).any():
        raise ValueError(f"tracker {tracker!r}: no centred cell with a finite crossing")
    rf = np.array([c.roi_radius_px for c in free])
    wf = 1.0 / np.where(np.isfinite(yf[0]), yf[0], 1.0) ** 2
    # A cell censored in the point fit stays out of every replicate.
    yf = np.where(np.isfinite(yf[0])[None, :], yf, np.nan)
    slope, intercept = fit_free_reach(rf, yf, wf)
    if border:
        yb = rows(border)
        yb = np.where(np.isfinite(yb[0])[None, :], yb, np.nan)
        rb = np.array([c.roi_radius_px for c in border])
        bb = np.array([c.border_px for c in border])
        wb = 1.0 / np.where(np.isfinite(yb[0]) & (yb[0] > 0), yb[0], 1.0) ** 2
        gain, bound = fit_border_gain(rb, bb, yb, wb, slope, intercept)
    else:
        gain, bound = np.full(slope.shape, math.inf), np.ones(slope.shape, bool)

    def interval(v: FloatArray) -> tuple[float, float]:
        boots = v[1:]
        boots = boots[~np.isnan(boots)]
        return percentile_interval(boots, level) if boots.size else (math.nan, math.nan)

    ci = {"slope": interval(slope), "intercept_px": interval(intercept)}
    if border:
        ci["border_gain"] = interval(gain)
    return ReachFit(
        tracker=tracker,
        slope=float(slope[0]),
        intercept_px=float(intercept[0]),
        border_gain=float(gain[0]),
        ci=ci,
        border_bound=bool(bound[0]),
        cells=tuple(cells),
        replicates=n_boot,
    )

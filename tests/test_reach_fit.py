"""The reach model's fit (experiments.reach_fit) on synthetic jump outcomes of known models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavcine.experiments.jump_trials import JumpTrials
from uavcine.experiments.reach_fit import (
    FRAME_LIMITED,
    CellCrossing,
    cell_crossings,
    fit_border_gain,
    fit_free_reach,
    fit_reach,
)
from uavcine.experiments.threshold_fit import bootstrap_thresholds, percentile_interval

RADII = np.array([18.0, 36.0, 54.0, 81.0, 121.5])
BORDERS = (150.0, 100.0, 60.0, 30.0)


def synthetic_trials(
    slope: float,
    intercept: float,
    gain: float,
    *,
    n: int = 60,
    spread: float = 0.08,
    seed: int = 0,
    height: int = 360,
) -> JumpTrials:
    """Trials whose failure probability is log-logistic about reach(r, b) = min(slope r +
    intercept, gain b) (lengths at 360 lines, the trials at ``height`` lines)."""
    rng = np.random.default_rng(seed)
    s = height / 360
    cols: dict[str, list[np.ndarray]] = {k: [] for k in ("cov", "r", "rho", "fail", "b", "dir")}
    for r in RADII:
        for b, d in [(math.nan, "random"), *((b, "border") for b in BORDERS if b > r + 1)]:
            reach = min(slope * r + intercept, gain * b if math.isfinite(b) else math.inf)
            jump = rng.uniform(0.3, 2.5, n) * reach  # around the crossing, as a JumpSpan would
            p = 1.0 / (1.0 + np.exp(-(np.log(jump) - math.log(reach)) / spread))
            cols["cov"].append(np.full(n, r / 180))
            cols["r"].append(np.full(n, r * s))
            cols["rho"].append(jump / r)
            cols["fail"].append(rng.random(n) < p)
            cols["b"].append(np.full(n, b * s))
            cols["dir"].append(np.full(n, d))
    c = {k: np.concatenate(v) for k, v in cols.items()}
    m = c["rho"].size
    return JumpTrials(
        tracker="synthetic",
        coverage=c["cov"],
        nominal_ratio=c["rho"],
        ratio=c["rho"],
        roi_radius_px=c["r"],
        failed=c["fail"],
        iou=np.full(m, np.nan),
        valid=np.ones(m, bool),
        border_px=c["b"],
        measured_border_px=np.where(np.isnan(c["b"]), height / 2, c["b"]),
        jumped_border_px=np.full(m, np.nan),
        direction=c["dir"],
        image_height_px=height,
    )


@pytest.mark.parametrize(
    ("slope", "intercept", "gain"),
    [(1.0, 0.0, 0.8), (0.9, 20.0, 1.2), (3.0, 10.0, 0.9)],  # KCF-, MIL-, CSRT-like
)
def test_the_fit_recovers_known_coefficients(slope: float, intercept: float, gain: float) -> None:
    cells = cell_crossings(synthetic_trials(slope, intercept, gain), n_boot=200)
    fit = fit_reach("synthetic", cells)
    # Five centred cells of 60 trials: slope and intercept trade off, the curve is tight.
    assert fit.slope == pytest.approx(slope, rel=0.1)
    assert fit.intercept_px == pytest.approx(intercept, abs=10.0)
    assert fit.border_gain == pytest.approx(gain, rel=0.06)
    for key, true in (("slope", slope), ("intercept_px", intercept), ("border_gain", gain)):
        lo, hi = fit.ci[key]
        assert lo <= true <= hi, (key, lo, hi)
    free = fit.predict(RADII, np.full(RADII.size, np.nan))
    assert free == pytest.approx(slope * RADII + intercept, rel=0.1)
    assert not fit.border_bound
    model = fit.model("test")
    assert model.slope == fit.slope and model.border_gain == fit.border_gain
    # The model's reach at a cell is the fitted min(free, gain b).
    assert float(fit.predict(np.array(54.0), np.array(30.0))) == pytest.approx(
        min(fit.slope * 54 + fit.intercept_px, fit.border_gain * 30)
    )


def test_lengths_are_scaled_to_the_calibration_resolution() -> None:
    full = fit_reach("t", cell_crossings(synthetic_trials(1.5, 5.0, 1.0), n_boot=0))
    half = fit_reach("t", cell_crossings(synthetic_trials(1.5, 5.0, 1.0, height=180), n_boot=0))
    # Same outcomes, lengths halved in the render: the same model at 360 lines.
    assert half.slope == pytest.approx(full.slope)
    assert half.intercept_px == pytest.approx(full.intercept_px)
    assert half.border_gain == pytest.approx(full.border_gain)
    assert math.isnan(half.ci["slope"][0])  # no bootstrap, no interval


def test_a_border_that_never_binds_gives_a_lower_bound() -> None:
    r, b = np.array([10.0, 20.0]), np.array([40.0, 50.0])
    free = 2.0 * r  # 20 and 40 px: every cell reaches as far as the free reach
    gain, bound = fit_border_gain(r, b, free[None, :], np.ones(2), np.array([2.0]), np.zeros(1))
    assert bound[0]
    # The smallest gain that leaves both cells free: 40 / 50.
    assert gain[0] == pytest.approx(0.8, rel=0.01)
    # On noisy trials of a tracker the border never limits, the fit leaves the border cells near
    # their free reach.
    fit = fit_reach("t", cell_crossings(synthetic_trials(1.0, 0.0, 50.0), n_boot=0))
    for c in fit.cells:
        if c.direction == "border":
            model = float(fit.predict(np.array(c.roi_radius_px), np.array(c.border_px)))
            assert model >= 0.85 * (fit.slope * c.roi_radius_px + fit.intercept_px)


def test_free_reach_keeps_coefficients_non_negative() -> None:
    r = np.array([10.0, 20.0, 30.0])
    slope, intercept = fit_free_reach(r, np.array([[5.0, 30.0, 55.0], [40.0, 30.0, 20.0]]),
                                      np.ones(3))  # fmt: skip
    # Row 0's line crosses zero at r = 9 (intercept -20): pinned to a line through the origin.
    assert intercept[0] == 0.0 and slope[0] == pytest.approx((50 + 600 + 1650) / 1400)
    # Row 1 falls with r: a flat reach at the mean.
    assert slope[1] == 0.0 and intercept[1] == pytest.approx(30.0)
    # Censored entries (inf, NaN) are left out of their row; one cell is a line through origin.
    s2, c2 = fit_free_reach(r, np.array([[np.inf, 30.0, np.nan]]), np.ones(3))
    assert (s2[0], c2[0]) == (pytest.approx(1.5), 0.0)
    s3, _ = fit_free_reach(r, np.full((1, 3), np.nan), np.ones(3))
    assert math.isnan(s3[0])


def test_border_gain_is_batched_and_ignores_censored_cells() -> None:
    r, b = np.full(3, 10.0), np.array([20.0, 40.0, 80.0])
    reach = np.array([[20.0, 40.0, np.inf], [10.0, 20.0, 40.0]])
    gain, bound = fit_border_gain(r, b, reach, np.ones(3), np.full(2, 10.0), np.zeros(2))
    assert gain[0] == pytest.approx(1.0, rel=0.01) and gain[1] == pytest.approx(0.5, rel=0.01)
    assert not bound.any()


def test_fit_needs_a_finite_centred_cell() -> None:
    trials = synthetic_trials(1.0, 0.0, 1.0)
    never = JumpTrials(**{**{k: getattr(trials, k) for k in trials.__dataclass_fields__},
                          "failed": np.zeros(trials.ratio.size, bool)})  # fmt: skip
    with pytest.raises(ValueError, match="no centred cell"):
        fit_reach("t", cell_crossings(never, n_boot=0))


def test_bootstrap_thresholds_and_unbounded_intervals() -> None:
    rng = np.random.default_rng(2)
    x = rng.uniform(0.5, 3.0, 80)
    y = rng.random(80) < 1 / (1 + np.exp(-(np.log(x) - math.log(1.4)) / 0.1))
    boots = bootstrap_thresholds(x, y, n_boot=300, seed=1)
    assert boots.shape == (300,) and np.isfinite(boots).all()
    lo, hi = percentile_interval(boots)
    assert lo < 1.4 < hi
    # Resamples without a failure are +inf: an interval end among them is unbounded, not NaN.
    assert percentile_interval(np.array([1.0, 2.0, np.inf, np.inf])) == (pytest.approx(1.075),
                                                                         math.inf)  # fmt: skip
    assert percentile_interval(np.array([np.inf, np.inf])) == (math.inf, math.inf)


def test_frame_limited_and_censored_cells_are_left_out() -> None:
    trials = synthetic_trials(1.0, 0.0, 1.0)
    cells = cell_crossings(trials, n_boot=0)
    assert all(c.usable for c in cells)
    free = next(c for c in cells if c.centred)
    # The same crossing with the longest jump just beyond it: the frame bounded the jumps.
    limited = CellCrossing(free.coverage, free.border_px, free.direction, free.roi_radius_px,
                           free.fit, free.boots, free.fit.w / (1.1 * FRAME_LIMITED))  # fmt: skip
    assert not limited.usable
    edge = next(c for c in cells if c.direction == "border")
    near = CellCrossing(edge.coverage, edge.border_px, edge.direction, edge.roi_radius_px,
                        edge.fit, edge.boots, edge.fit.w * 1.01)  # fmt: skip
    assert near.usable  # a border cell's crossing near its longest jump is the border's effect
    fit = fit_reach("t", [limited, *cells[1:]])
    assert limited in fit.censored and len(fit.censored) == 1
    assert fit_reach("t", cells).slope != fit.slope  # the left-out cell did count before


def test_cell_intervals_are_fit_thresholds_own() -> None:
    from uavcine.experiments.threshold_fit import fit_threshold

    trials = synthetic_trials(1.0, 0.0, 1.0, n=40)
    (cell, *_) = cell_crossings(trials, n_boot=60, seed=3)
    m = trials.mask(cell.coverage, border=None)
    direct = fit_threshold(trials.jump_px[m], trials.failed[m], n_boot=60, seed=3)
    assert cell.fit == direct

"""The threshold of a failure curve: the jump ratio at which the failure probability is 50 %.

A log-logistic failure curve, P(fail | rho) = 1 / (1 + exp(-(ln rho - ln w) / s)), fitted by
maximum likelihood to the trials' (rho, failed): w is the jump ratio at which the failure
probability crosses 50 %, s its spread (s = 0.1: P goes from 27 % to 73 % between 0.9 w and
1.1 w). The 95 % interval is a percentile bootstrap over trials (500 resamples). As a check that
does not assume the curve's shape, ``w_isotonic`` is the 50 % crossing of the isotonic
(monotone) regression of the outcomes on rho, linearly interpolated. When no trial fails (or all
do), w is only bounded (``censored = "above"`` / ``"below"`` the grid).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.optimize import isotonic_regression

from uavcine.util.validation import FloatArray

__all__ = [
    "Censored",
    "ThresholdFit",
    "bootstrap_thresholds",
    "fit_threshold",
    "isotonic_crossing",
    "percentile_interval",
]

Censored = Literal["", "below", "above"]


@dataclass(frozen=True, slots=True)
class ThresholdFit:
    """The 50 % crossing of a failure curve (module notes).

    Attributes
    ----------
    w : float
        Jump ratio at P(fail) = 0.5 (NaN when censored).
    spread : float
        s of the log-logistic curve (NaN when censored).
    ci_low, ci_high : float
        Percentile bootstrap interval of w (a bound of the grid when censored: w < ci_high for
        "below", w > ci_low for "above"; NaN for the other end).
    w_isotonic : float
        50 % crossing of the isotonic regression (NaN if it never crosses).
    trials, failures : int
        Number of trials and of failed ones.
    censored : {"", "below", "above"}
        Whether w lies below or above every observed ratio.
    """

    w: float
    spread: float
    ci_low: float
    ci_high: float
    w_isotonic: float
    trials: int
    failures: int
    censored: Censored = ""

    def as_dict(self) -> dict[str, object]:
        """JSON-ready (rounded to 4 digits; NaN as None)."""

        def r(v: float) -> float | None:
            return None if not math.isfinite(v) else round(v, 4)

        return {
            "w": r(self.w),
            "spread": r(self.spread),
            "ci95": [r(self.ci_low), r(self.ci_high)],
            "w_isotonic": r(self.w_isotonic),
            "trials": self.trials,
            "failures": self.failures,
            "censored": self.censored or None,
        }


#: Bounds of the curve's slope 1 / s in ln rho (s from 0.01 to 5): a perfectly separated sample
#: (every failure beyond every success) has no finite maximum, and the bound puts its crossing
#: between the two classes.
_SLOPE_BOUNDS = (0.2, 100.0)


def _log_likelihood(
    a: FloatArray, b: FloatArray, x: FloatArray, y: FloatArray, weights: FloatArray
) -> FloatArray:
    """Weighted log-likelihood of logit P = a x + b, shape (B,)."""
    eta = a[:, None] * x[None, :] + b[:, None]
    # log P = -log(1 + e^-eta), log(1 - P) = -log(1 + e^eta), without overflow.
    ll = -(y[None, :] * np.logaddexp(0.0, -eta) + (1.0 - y[None, :]) * np.logaddexp(0.0, eta))
    out: FloatArray = (weights * ll).sum(axis=1)
    return out


def _logistic_fit(
    x: FloatArray, y: FloatArray, weights: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Maximum-likelihood logit P = a x + b for B weightings of the same data at once.

    Newton's method (the log-likelihood is concave in (a, b)) with a backtracking line search,
    batched over the rows of ``weights`` (B, n) (bootstrap resamples as multiplicities), the slope
    a kept in :data:`_SLOPE_BOUNDS`: where it sits on a bound and the gradient pushes beyond it
    (a separated sample), only b is optimised.

    Returns
    -------
    a, b : ndarray, shape (B,)
    """
    wsum = weights.sum(axis=1)
    a = np.full(weights.shape[0], 3.0)
    b = -a * (weights @ x) / wsum
    lo, hi = _SLOPE_BOUNDS
    active = np.arange(a.size)
    for _ in range(100):
        if active.size == 0:
            break
        wa, aa, ba = weights[active], a[active], b[active]
        ll = _log_likelihood(aa, ba, x, y, wa)
        eta = aa[:, None] * x[None, :] + ba[:, None]
        p = 0.5 * (1.0 + np.tanh(0.5 * eta))  # expit without overflow
        r = wa * (y[None, :] - p)
        ga, gb = r @ x, r.sum(axis=1)
        # A tiny ridge keeps the Hessian invertible once the fitted P saturate.
        v = wa * (p * (1.0 - p) + 1e-9)
        haa, hab, hbb = v @ (x * x), v @ x, v.sum(axis=1)
        det = haa * hbb - hab * hab
        da = (hbb * ga - hab * gb) / det
        db = (haa * gb - hab * ga) / det
        pinned = ((aa >= hi) & (ga > 0)) | ((aa <= lo) & (ga < 0))
        da = np.where(pinned, 0.0, da)
        db = np.where(pinned, gb / hbb, db)
        step = np.ones_like(aa)
        accepted = np.zeros(aa.shape, dtype=bool)
        na, nb = aa.copy(), ba.copy()
        for _ in range(30):  # halve the step until the likelihood does not drop
            ta = np.clip(aa + step * da, lo, hi)
            tb = ba + step * db
            ok = ~accepted & (_log_likelihood(ta, tb, x, y, wa) >= ll - 1e-12)
            na[ok], nb[ok] = ta[ok], tb[ok]
            accepted |= ok
            if accepted.all():
                break
            step = np.where(accepted, step, step / 2)
        change = np.maximum(np.abs(na - aa), np.abs(nb - ba))
        a[active], b[active] = na, nb
        active = active[change > 1e-9]
    return a, b


def isotonic_crossing(ratio: FloatArray, failed: FloatArray) -> float:
    """Where the monotone (isotonic) regression of ``failed`` (0/1, shape (n,)) on ``ratio``
    (shape (n,)) crosses 0.5, linearly interpolated; NaN if it never crosses within the data.

    The regression is :func:`scipy.optimize.isotonic_regression` of the outcomes in the order of
    the ratios (ties in the order given); each block's value is recomputed as its mean, sum / count,
    so that a block of as many failures as successes is exactly 0.5, not 0.5 less one ulp.

    Examples
    --------
    >>> isotonic_crossing(np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.0, 0.0, 1.0, 1.0]))
    2.5
    """
    order = np.argsort(ratio, kind="stable")
    xs, ys = ratio[order], failed[order]
    blocks = isotonic_regression(ys).blocks
    counts = np.diff(blocks)
    fitted = np.repeat(np.add.reduceat(ys, blocks[:-1]) / counts, counts)
    # The crossing is interpolated between the last point below 0.5 and the first at or above it
    # (a sharp step: between the two classes).
    above = np.flatnonzero(fitted >= 0.5)
    if above.size == 0 or above[0] == 0:
        return math.nan  # never crosses within the data (all above or all below 0.5)
    i = int(above[0])
    x0, x1, f0, f1 = float(xs[i - 1]), float(xs[i]), float(fitted[i - 1]), float(fitted[i])
    return x1 if x1 == x0 else x0 + (0.5 - f0) / (f1 - f0) * (x1 - x0)


def fit_threshold(
    ratio: ArrayLike,
    failed: ArrayLike,
    *,
    n_boot: int = 500,
    level: float = 0.95,
    seed: int = 0,
) -> ThresholdFit:
    """Fit the jump ratio at which the failure probability crosses 50 % (module notes).

    Parameters
    ----------
    ratio : array_like, shape (n,)
        Jump / ROI radius of each trial (> 0).
    failed : array_like of bool, shape (n,)
        Whether the tracker failed on the jump.
    n_boot : int
        Bootstrap resamples for the interval (0: no interval, NaN bounds).
    level : float
        Interval level.
    seed : int
        Seed of the resampling.

    Returns
    -------
    ThresholdFit

    Examples
    --------
    >>> rho = np.repeat([0.5, 1.0, 1.5, 2.0, 2.5, 3.0], 20)
    >>> fail = np.tile(np.arange(20) < 10, 6) & (rho >= 1.5) | (rho >= 2.5)
    >>> fit = fit_threshold(rho, fail, n_boot=0)
    >>> round(fit.w, 1), fit.censored
    (1.7, '')
    """
    x = np.asarray(ratio, dtype=np.float64).ravel()
    y = np.asarray(failed, dtype=bool).ravel()
    if x.shape != y.shape:
        raise ValueError(f"'ratio' and 'failed' must have one length: {x.shape} and {y.shape}")
    if x.size == 0 or not np.isfinite(x).all() or (x <= 0).any():
        raise ValueError("'ratio' must be a non-empty array of finite values > 0")
    if not 0 < level < 1:
        raise ValueError(f"'level' must be in (0, 1): {level!r}")
    n, k = int(x.size), int(y.sum())
    yf = y.astype(np.float64)
    iso = isotonic_crossing(x, yf)
    if k == 0:
        return ThresholdFit(math.nan, math.nan, float(x.max()), math.nan, iso, n, k, "above")
    if k == n:
        return ThresholdFit(math.nan, math.nan, math.nan, float(x.min()), iso, n, k, "below")
    lx = np.log(x)
    a, b = _logistic_fit(lx, yf, np.ones((1, n)))
    w, spread = math.exp(-float(b[0]) / float(a[0])), 1.0 / float(a[0])
    censored: Censored = "below" if w < x.min() else "above" if w > x.max() else ""
    lo = hi = math.nan
    if n_boot > 0:
        boots = bootstrap_thresholds(x, y, n_boot=n_boot, seed=seed)
        lo, hi = percentile_interval(boots, level)
    return ThresholdFit(w, spread, lo, hi, iso, n, k, censored)


def bootstrap_thresholds(
    ratio: ArrayLike, failed: ArrayLike, *, n_boot: int = 500, seed: int = 0
) -> FloatArray:
    """The 50 % crossings of ``n_boot`` bootstrap resamples of the trials, shape (n_boot,).

    A resample without a failure puts the crossing beyond its data (``+inf``), one of failures
    only before it (0). The resamples are multiplicities of the n trials
    (``default_rng(seed).multinomial``), all fitted at once; :func:`fit_threshold`'s interval is
    their percentile interval (:func:`percentile_interval`).

    >>> boots = bootstrap_thresholds([1.0, 2.0, 3.0, 4.0], [False, False, True, True], n_boot=50)
    >>> boots.shape, bool(np.isinf(boots).any())
    ((50,), True)
    """
    x = np.asarray(ratio, dtype=np.float64).ravel()
    yf = np.asarray(failed, dtype=bool).ravel().astype(np.float64)
    n = int(x.size)
    if n == 0 or x.shape != yf.shape or not (np.isfinite(x) & (x > 0)).all():
        raise ValueError("'ratio' and 'failed' must be non-empty, of one length, 'ratio' > 0")
    rng = np.random.default_rng(seed)
    counts = rng.multinomial(n, np.full(n, 1.0 / n), size=n_boot).astype(np.float64)
    fails = counts @ yf
    # A resample of one or two distinct trials has a singular Hessian; its row is replaced below
    # (one outcome) or gives a crossing between its trials, whatever numpy warns on the way.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        ab, bb = _logistic_fit(np.log(x), yf, counts)
        boots = np.exp(-bb / ab)
    out: FloatArray = np.where(fails == 0, np.inf, np.where(fails == n, 0.0, boots))
    return out


def percentile_interval(samples: ArrayLike, level: float = 0.95) -> tuple[float, float]:
    """The central ``level`` percentile interval of bootstrap samples (shape (B,)), with
    ``+inf`` samples kept as such: an end that falls among them is ``inf`` (unbounded), not the
    NaN that interpolating between infinities gives.

    >>> percentile_interval([1.0, 2.0, 3.0, np.inf], 0.5)
    (1.75, inf)
    """
    v = np.asarray(samples, dtype=np.float64).ravel()
    alpha = (1 - level) / 2
    finite = v[np.isfinite(v)]
    if finite.size == 0:
        return math.inf, math.inf
    top = float(finite.max())
    # A sentinel above every finite sample: an end interpolated towards it is unbounded.
    q = np.quantile(np.where(np.isposinf(v), top + 1.0, v), [alpha, 1 - alpha])
    lo, hi = (math.inf if val > top else float(val) for val in q)
    return lo, hi

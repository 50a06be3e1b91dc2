"""Confusion counts, precision/recall/F, the paper's aggregation, and the ROC/PR helpers."""

from __future__ import annotations

import numpy as np
import pytest

from uavcine.experiments.metrics import (
    Confusion,
    aggregate,
    average_precision,
    average_precision_from_counts,
    pr_curve,
    roc_auc,
    roc_auc_from_counts,
    roc_curve,
)


def test_counts_from_arrays() -> None:
    pred = np.array([1, 1, 0, 0, 1], bool)
    act = np.array([1, 0, 1, 0, 1], bool)
    c = Confusion.from_arrays(pred, act)
    assert (c.tp, c.fp, c.tn, c.fn) == (2, 1, 1, 1)
    assert c.precision == 2 / 3 and c.recall == 2 / 3
    f = c.flipped()
    assert (f.tp, f.fp, f.tn, f.fn) == (1, 1, 2, 1)


def test_undefined_scores_are_none_not_zero() -> None:
    c = Confusion(tp=0, fp=0, tn=10, fn=0)
    s = c.scores()
    assert s.precision is None and s.recall is None and s.f1 is None
    assert s.as_dict()["precision"] is None


def test_aggregate_reproduces_the_papers_mean_row() -> None:
    """Table 1's Mean row is the mean of the rows' P and R, and F from those means:
    2 * 0.929 * 0.994 / (0.929 + 0.994) = 0.960 (the mean of the printed F's is 0.958)."""
    rows = {"LS": (0.991, 0.997), "MCU": (0.923, 0.993), "CU": (0.872, 0.990)}
    cells = []
    for p, r in rows.values():
        # 1000 actual positives: tp = 1000 r, fp from the precision.
        tp = round(1000 * r)
        cells.append(Confusion(tp=tp, fp=round(tp / p - tp), tn=5000, fn=1000 - tp))
    agg = aggregate(cells)
    assert round(agg.precision or 0, 3) == 0.929
    assert round(agg.recall or 0, 3) == 0.993  # the paper prints 0.994 from unrounded rows
    assert round(agg.f1 or 0, 3) == 0.960
    assert agg.counts.tn == 15000


def test_aggregate_skips_undefined_cells() -> None:
    agg = aggregate([Confusion(tp=1, fp=1, tn=0, fn=0), Confusion(tn=5)])
    assert agg.precision == 0.5
    assert agg.recall == 1.0


# --- ROC and precision-recall ----------------------------------------------------------------


def test_auc_and_ap_hand_computed():
    # scikit-learn's documented example: AUC 0.75, AP 0.8333.
    s, y = [0.1, 0.4, 0.35, 0.8], [0, 0, 1, 1]
    assert roc_auc(s, y) == pytest.approx(0.75)
    assert average_precision(s, y) == pytest.approx(0.5 * 1 + 0.5 * 2 / 3)
    # A tie between a positive and a negative counts 1/2: pairs (0.9, 0.8) = 1, (0.9, 0.3) = 1,
    # (0.8, 0.8) = 1/2, (0.8, 0.3) = 1 -> 3.5 / 4. AP: at 0.9, P = 1 (R = 1/2); the tie enters
    # together at 0.8, P = 2/3 (R = 1) -> 0.5 + 0.5 * 2/3.
    s, y = [0.9, 0.8, 0.8, 0.3], [1, 1, 0, 0]
    assert roc_auc(s, y) == pytest.approx(0.875)
    assert average_precision(s, y) == pytest.approx(0.5 + 1 / 3)
    # All scores tied: AUC 1/2 and AP the prevalence.
    assert roc_auc([2.0] * 5, [1, 0, 0, 1, 0]) == pytest.approx(0.5)
    assert average_precision([2.0] * 5, [1, 0, 0, 1, 0]) == pytest.approx(0.4)
    # Perfect and inverted rankings, and +inf / 0 scores (f_max = 0 or inf).
    assert roc_auc([np.inf, 3.0, 0.0, 0.0], [1, 1, 0, 0]) == 1.0
    assert roc_auc([0.0, 0.0, np.inf, 3.0], [1, 1, 0, 0]) == 0.0
    # One class only: undefined.
    assert roc_auc([0.1, 0.2], [0, 0]) is None
    assert average_precision([0.1, 0.2], [0, 0]) is None
    with pytest.raises(ValueError, match="NaN"):
        roc_auc([np.nan, 1.0], [0, 1])


def test_auc_equals_the_mann_whitney_pair_count_with_ties():
    rng = np.random.default_rng(10)
    s = rng.integers(0, 6, 300).astype(float)  # many ties
    y = rng.random(300) < 0.3 + 0.1 * s
    pos, neg = s[y], s[~y]
    pairs = (pos[:, None] > neg[None]).sum() + 0.5 * (pos[:, None] == neg[None]).sum()
    assert roc_auc(s, y) == pytest.approx(pairs / (pos.size * neg.size), abs=1e-12)
    # The counts form on a histogram whose bins are the distinct values gives the same.
    values = np.unique(s)[::-1]
    pc = [(pos == v).sum() for v in values]
    nc = [(neg == v).sum() for v in values]
    assert roc_auc_from_counts(pc, nc) == pytest.approx(roc_auc(s, y), abs=1e-12)
    assert average_precision_from_counts(pc, nc) == pytest.approx(average_precision(s, y))
    # Empty bins change nothing.
    assert roc_auc_from_counts([0, *pc, 0], [0, *nc, 0]) == pytest.approx(roc_auc(s, y))


def test_curves():
    s, y = [0.9, 0.8, 0.8, 0.3], [1, 1, 0, 0]
    fpr, tpr, thr = roc_curve(s, y)
    np.testing.assert_allclose(fpr, [0, 0, 0.5, 1])
    np.testing.assert_allclose(tpr, [0, 0.5, 1, 1])
    np.testing.assert_allclose(thr, [0.9, 0.8, 0.3])
    precision, recall, _ = pr_curve(s, y)
    np.testing.assert_allclose(precision, [1, 2 / 3, 0.5])
    np.testing.assert_allclose(recall, [0.5, 1, 1])
    # The trapezoidal area under the ROC points is the tie-aware AUC.
    assert np.trapezoid(tpr, fpr) == pytest.approx(roc_auc(s, y))

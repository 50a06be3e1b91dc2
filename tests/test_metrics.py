"""Confusion counts, precision/recall/F and the paper's aggregation."""

from __future__ import annotations

import numpy as np

from uavcine.experiments.metrics import Confusion, aggregate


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

"""Confusion counts and the precision / recall / F-measure of Table 1.

Positive = "infeasible / tracking failure" by default: precision below recall in the paper's
Table 1, with its remark that it is "acceptable to be over pessimistic about shot feasibility",
fits that reading. :meth:`Confusion.flipped` gives the other convention (positive = feasible).

Two aggregations of several cells. :func:`summarize` gives both: the *pooled* scores, the
precision, recall and F-measure of the summed counts (``precision``, ``recall``, ``f1``: every
metrics object's scores are those of its own counts), and the *macro* average of the paper's Mean
row (``precision_macro``, ``recall_macro``, ``f1_macro``), which reproduces that row to the
printed digits: a row averages the precisions and the recalls of its cells, and its F-measure is
the harmonic mean of those two averages (2 * 0.929 * 0.994 / (0.929 + 0.994) = 0.960).
:func:`aggregate` is the macro average alone (scores in ``precision``, ``recall``, ``f1``; the
sweeps and the calibration use it). A precision with no predicted positive (or a recall with no
actual one) is undefined: ``None``, left out of the averages, never reported as 0 or 1.

ROC and precision-recall: :func:`roc_auc`, :func:`average_precision`, :func:`roc_curve` and
:func:`pr_curve` are numpy versions of the usual definitions, tie-aware: samples with equal scores
enter together (one step of the curve), and a tie between a positive and a negative counts 1/2 in
the ROC AUC (the Mann-Whitney statistic with mid-ranks). The ``*_from_counts`` forms take positive
and negative counts per distinct score (or per histogram bin), highest score first, so that curves
can be pooled over many runs from histograms (the sweeps' score histograms).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from uavcine.util.validation import FloatArray

__all__ = [
    "Confusion",
    "Scores",
    "aggregate",
    "average_precision",
    "average_precision_from_counts",
    "pr_curve",
    "pr_curve_from_counts",
    "roc_auc",
    "roc_auc_from_counts",
    "roc_curve",
    "roc_curve_from_counts",
    "summarize",
    "table1_score",
]


@dataclass(frozen=True, slots=True)
class Confusion:
    """Frame counts of a binary rule against a ground truth."""

    tp: int = 0
    fp: int = 0
    tn: int = 0
    fn: int = 0

    @classmethod
    def from_arrays(cls, predicted: np.ndarray, actual: np.ndarray) -> Confusion:
        """Counts from boolean arrays of the same shape (True = positive)."""
        p = np.asarray(predicted, dtype=bool)
        a = np.asarray(actual, dtype=bool)
        tp = int(np.count_nonzero(p & a))
        fp = int(np.count_nonzero(p & ~a))
        fn = int(np.count_nonzero(~p & a))
        return cls(tp=tp, fp=fp, tn=int(p.size) - tp - fp - fn, fn=fn)

    def __add__(self, other: Confusion) -> Confusion:
        return Confusion(
            self.tp + other.tp, self.fp + other.fp, self.tn + other.tn, self.fn + other.fn
        )

    def flipped(self) -> Confusion:
        """The same counts with positive and negative swapped."""
        return Confusion(tp=self.tn, fp=self.fn, tn=self.tp, fn=self.fp)

    @property
    def precision(self) -> float | None:
        return self.tp / (self.tp + self.fp) if self.tp + self.fp else None

    @property
    def recall(self) -> float | None:
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else None

    def scores(self) -> Scores:
        """This cell's own precision, recall and F-measure."""
        return Scores.of(self.precision, self.recall, self)


@dataclass(frozen=True, slots=True)
class Scores:
    """Precision, recall, F-measure (``None`` where undefined) and the summed counts; ``macro``
    the macro-averaged scores of the cells, when they are kept beside (:func:`summarize`)."""

    precision: float | None
    recall: float | None
    f1: float | None
    counts: Confusion
    macro: Scores | None = None

    @classmethod
    def of(cls, precision: float | None, recall: float | None, counts: Confusion) -> Scores:
        f1 = None
        if precision is not None and recall is not None:
            f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
        return cls(precision, recall, f1, counts)

    def as_dict(self) -> dict[str, float | int | None]:
        """JSON-ready: precision, recall, f1 (rounded to 6 digits) and tp, fp, tn, fn."""
        r = {
            k: None if v is None else round(v, 6)
            for k, v in (("precision", self.precision), ("recall", self.recall), ("f1", self.f1))
        }
        c = self.counts
        out: dict[str, float | int | None] = {**r, "tp": c.tp, "fp": c.fp, "tn": c.tn, "fn": c.fn}
        if self.macro is not None:
            m = self.macro.as_dict()
            out.update({f"{k}_macro": m[k] for k in ("precision", "recall", "f1")})
        return out


def aggregate(cells: Iterable[Confusion]) -> Scores:
    """Macro-average the cells' precision and recall; F from the averages; counts summed."""
    cells = list(cells)
    total = sum(cells, Confusion())
    ps = [c.precision for c in cells if c.precision is not None]
    rs = [c.recall for c in cells if c.recall is not None]
    p = float(np.mean(ps)) if ps else None
    r = float(np.mean(rs)) if rs else None
    return Scores.of(p, r, total)


def summarize(cells: Iterable[Confusion]) -> Scores:
    """The scores of the summed counts, with the macro average (:func:`aggregate`) beside.

    >>> cells = [Confusion(tp=9, fp=1, tn=0, fn=0), Confusion(tp=1, fp=1, tn=8, fn=0)]
    >>> d = summarize(cells).as_dict()
    >>> d["precision"], d["precision_macro"]
    (0.833333, 0.7)
    """
    cells = list(cells)
    macro = aggregate(cells)
    own = macro.counts.scores()
    return Scores(own.precision, own.recall, own.f1, own.counts, macro)


def table1_score(row: Mapping[str, Any], key: str) -> Any:
    """The score ``key`` (f1, precision, recall) of a row as Table 1 aggregates it: the macro
    average over the row's cells (``<key>_macro``) where the row has several, else its own."""
    return row.get(f"{key}_macro", row[key])


# --- ROC and precision-recall ------------------------------------------------------------


def _counts(scores: ArrayLike, labels: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Distinct scores (descending) and the positive/negative counts at each."""
    s = np.asarray(scores, dtype=np.float64).ravel()
    y = np.asarray(labels, dtype=bool).ravel()
    if s.shape != y.shape:
        raise ValueError(f"'scores' and 'labels' must have the same size: {s.size} != {y.size}")
    if np.isnan(s).any():
        raise ValueError("'scores' must not contain NaN")
    values, inverse = np.unique(-s, return_inverse=True)  # ascending -s = descending s
    pos = np.bincount(inverse, weights=y.astype(np.float64), minlength=values.size).astype(
        np.float64
    )
    neg = np.bincount(inverse, minlength=values.size).astype(np.float64) - pos
    return -values, pos, neg


def _as_counts(pos: ArrayLike, neg: ArrayLike) -> tuple[FloatArray, FloatArray]:
    p = np.asarray(pos, dtype=np.float64).ravel()
    n = np.asarray(neg, dtype=np.float64).ravel()
    if p.shape != n.shape:
        raise ValueError(f"'pos' and 'neg' must have the same size: {p.size} != {n.size}")
    if (p < 0).any() or (n < 0).any():
        raise ValueError("counts must be >= 0")
    keep = (p + n) > 0  # empty bins are no threshold
    return p[keep], n[keep]


def roc_auc_from_counts(pos: ArrayLike, neg: ArrayLike) -> float | None:
    """ROC AUC from counts per distinct score, highest score first; ties count 1/2.

    AUC = sum_k neg_k (TP_{<k} + pos_k / 2) / (P N): the probability that a random positive
    scores above a random negative (Mann-Whitney). None without both classes.
    """
    p, n = _as_counts(pos, neg)
    total_p, total_n = float(p.sum()), float(n.sum())
    if total_p == 0 or total_n == 0:
        return None
    before = np.cumsum(p) - p
    return float(np.sum(n * (before + 0.5 * p)) / (total_p * total_n))


def average_precision_from_counts(pos: ArrayLike, neg: ArrayLike) -> float | None:
    """Average precision, sum_k (R_k - R_{k-1}) P_k over the thresholds, highest first.

    The step-wise area under the PR curve (scikit-learn's definition); ties enter together.
    None without positives.
    """
    p, n = _as_counts(pos, neg)
    total_p = float(p.sum())
    if total_p == 0:
        return None
    tp = np.cumsum(p)
    fp = np.cumsum(n)
    precision = tp / (tp + fp)
    return float(np.sum(p / total_p * precision))  # R_k - R_{k-1} = pos_k / P


def roc_curve_from_counts(pos: ArrayLike, neg: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(FPR, TPR), each (T + 1,), from (0, 0) through every threshold, highest first."""
    p, n = _as_counts(pos, neg)
    tp = np.concatenate([[0.0], np.cumsum(p)])
    fp = np.concatenate([[0.0], np.cumsum(n)])
    with np.errstate(invalid="ignore", divide="ignore"):
        return fp / fp[-1], tp / tp[-1]


def pr_curve_from_counts(pos: ArrayLike, neg: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(precision, recall), each (T,), at every threshold, highest first."""
    p, n = _as_counts(pos, neg)
    tp = np.cumsum(p)
    fp = np.cumsum(n)
    with np.errstate(invalid="ignore", divide="ignore"):
        return tp / (tp + fp), tp / tp[-1]


def roc_auc(scores: ArrayLike, labels: ArrayLike) -> float | None:
    """Tie-aware ROC AUC of ``scores`` (higher = more likely positive) against ``labels``.

    >>> roc_auc([0.1, 0.4, 0.35, 0.8], [0, 0, 1, 1])
    0.75
    """
    _, p, n = _counts(scores, labels)
    return roc_auc_from_counts(p, n)


def average_precision(scores: ArrayLike, labels: ArrayLike) -> float | None:
    """Tie-aware average precision (see :func:`average_precision_from_counts`).

    >>> round(average_precision([0.1, 0.4, 0.35, 0.8], [0, 0, 1, 1]), 6)
    0.833333
    """
    _, p, n = _counts(scores, labels)
    return average_precision_from_counts(p, n)


def roc_curve(scores: ArrayLike, labels: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(FPR (T+1,), TPR (T+1,), thresholds (T,)): predicting positive when score >= threshold."""
    thresholds, p, n = _counts(scores, labels)
    fpr, tpr = roc_curve_from_counts(p, n)
    return fpr, tpr, thresholds


def pr_curve(scores: ArrayLike, labels: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(precision (T,), recall (T,), thresholds (T,)): positive when score >= threshold."""
    thresholds, p, n = _counts(scores, labels)
    precision, recall = pr_curve_from_counts(p, n)
    return precision, recall, thresholds

"""Confusion counts and the precision / recall / F-measure of Table 1.

Positive = "infeasible / tracking failure" by default: precision below recall in the paper's
Table 1, with its remark that it is "acceptable to be over pessimistic about shot feasibility",
fits that reading. :meth:`Confusion.flipped` gives the other convention (positive = feasible).

Aggregation follows the paper's Mean row, which is reproduced by it to the printed digits: a row
averages the precisions and the recalls of its cells (macro average), and its F-measure is the
harmonic mean of those two averages (2 * 0.929 * 0.994 / (0.929 + 0.994) = 0.960). Counts are
summed. A precision with no predicted positive (or a recall with no actual one) is undefined:
``None``, left out of the averages, never reported as 0 or 1.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

__all__ = ["Confusion", "Scores", "aggregate"]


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
    """Precision, recall, F-measure (``None`` where undefined) and the summed counts."""

    precision: float | None
    recall: float | None
    f1: float | None
    counts: Confusion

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
        return {**r, "tp": c.tp, "fp": c.fp, "tn": c.tn, "fn": c.fn}


def aggregate(cells: Iterable[Confusion]) -> Scores:
    """Macro-average the cells' precision and recall; F from the averages; counts summed."""
    cells = list(cells)
    total = sum(cells, Confusion())
    ps = [c.precision for c in cells if c.precision is not None]
    rs = [c.recall for c in cells if c.recall is not None]
    p = float(np.mean(ps)) if ps else None
    r = float(np.mean(rs)) if rs else None
    return Scores.of(p, r, total)

"""Tables of the tracker experiments: a tracker run's agreement, the calibration of w.

:func:`print_agreement` prints (terminal) how the geometric and the jump ground truths agree
with the tracker's (:attr:`uavcine.experiments.tracker_eval.TrackerEvaluationResult.agreement`).
:func:`calibration_table`, :func:`comparison_table` and :func:`agreement_table` are the
markdown tables of :mod:`uavcine.experiments.calibration` (``uavcine calibrate`` prints them and
writes them into docs/trackers.md when asked).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

from rich.console import Console
from rich.table import Table

if TYPE_CHECKING:  # annotations only: the tables need no OpenCV (tracker_eval imports cv2)
    from uavcine.experiments.calibration import TrackerCalibration
    from uavcine.experiments.threshold_fit import ThresholdFit
    from uavcine.experiments.tracker_eval import TrackerEvaluationResult

__all__ = [
    "AGREEMENT_HEAD",
    "agreement_cells",
    "agreement_table",
    "calibration_table",
    "comparison_table",
    "print_agreement",
    "w_cell",
]


#: Columns of every agreement table (terminal, markdown, HTML) after the row's name.
AGREEMENT_HEAD = ("frames", "agree", "kappa", "geom. fail", "tracker fail", "both",
                  "geom. only", "tracker only", "jump agree", "jump fail")  # fmt: skip


def _pct(v: object) -> str:
    return "n/a" if v is None else f"{float(v):.1%}"  # type: ignore[arg-type]


def agreement_cells(
    geometric: Mapping[str, object], jump: Mapping[str, object], kappa_digits: int = 3
) -> list[str]:
    """The cells of :data:`AGREEMENT_HEAD` for one row: ``geometric`` and ``jump`` are rows of
    :func:`uavcine.experiments.tracker_eval.agreement_row` for the two ground truths."""
    g, j = geometric, jump
    kappa = g["kappa"]
    return [
        str(g["frames"]),
        _pct(g["agreement"]),
        "n/a" if kappa is None else f"{float(kappa):.{kappa_digits}f}",  # type: ignore[arg-type]
        _pct(g["geometric_failure_rate"]),
        _pct(g["tracker_failure_rate"]),
        str(g["both_fail"]),
        str(g["geometric_only"]),
        str(g["tracker_only"]),
        _pct(j["agreement"]),
        _pct(j["geometric_failure_rate"]),
    ]


def print_agreement(result: TrackerEvaluationResult, console: object | None = None) -> None:
    """Print the agreement of the geometric and jump ground truths with the tracker, per shot.

    Parameters
    ----------
    result : TrackerEvaluationResult
        A tracker run.
    console : rich.console.Console, optional
        Where to print (default: a console on stdout, 100 columns when not a terminal).
    """
    out = console if isinstance(console, Console) else None
    if out is None:
        out = Console(width=None if Console().is_terminal else 100)
    doc = result.agreement_json()
    geo, jump = doc["geometric"], doc["jump"]
    assert isinstance(geo, dict) and isinstance(jump, dict)
    table = Table(
        title=f"Ground truths against the {result.tracker} tracker (judged frames)",
        title_justify="left",
    )
    table.add_column("", justify="left")
    for name in AGREEMENT_HEAD:
        table.add_column(name, justify="right")
    rows = [(s, geo["by_shot"][s], jump["by_shot"][s]) for s in geo["by_shot"]]
    rows.append(("All", geo["all"], jump["all"]))
    for name, g, j in rows:
        table.add_row(name, *agreement_cells(g, j))
    out.print(table)


# --- Markdown tables of the calibration -----------------------------------------------------------


def _fmt(v: float, digits: int = 2) -> str:
    return "n/a" if not math.isfinite(v) else f"{v:.{digits}f}"


def w_cell(fit: ThresholdFit) -> str:
    """A fitted w as ``w [lo, hi]``, or the bound of a censored fit (``> lo``, ``< hi``)."""
    if fit.censored == "above" and not math.isfinite(fit.w):
        return f"> {_fmt(fit.ci_low)}"
    if fit.censored == "below" and not math.isfinite(fit.w):
        return f"< {_fmt(fit.ci_high)}"
    mark = {"above": " (beyond the grid)", "below": " (below the grid)"}.get(fit.censored, "")
    return f"{_fmt(fit.w)} [{_fmt(fit.ci_low)}, {_fmt(fit.ci_high)}]{mark}"


def calibration_table(cal: Mapping[str, TrackerCalibration]) -> str:
    """The markdown table of a calibration (:func:`uavcine.experiments.calibration.calibrate`;
    the calibration block of docs/trackers.md)."""
    covs = sorted({c for tc in cal.values() for c in tc.by_coverage})
    head = ["tracker", "w [95 % CI] (pooled)", "spread s", "w isotonic"]
    head += [f"w at c = {c:g}" for c in covs]
    head += ["trials (fails)", "warm-up losses", "time [s]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, tc in cal.items():
        p = tc.pooled
        row = [name, w_cell(p), _fmt(p.spread), _fmt(p.w_isotonic)]
        row += [_fmt(tc.by_coverage[c].w) if c in tc.by_coverage else "" for c in covs]
        row += [f"{p.trials} ({p.failures})", str(tc.invalid), f"{tc.seconds:.0f}"]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def comparison_table(cmp: Mapping[str, Mapping[str, Mapping[str, Mapping[str, object]]]]) -> str:
    """The markdown table of :func:`uavcine.experiments.calibration.compare_w` (the comparison
    block of docs/trackers.md)."""

    def f(v: object) -> str:
        return "n/a" if v is None else f"{float(v):.3f}"  # type: ignore[arg-type]

    head = ["tracker", "w", "row", "tracker fails", "P / R / F (w = 1.5)", "P / R / F (w cal.)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, d in cmp.items():
        info = d["info"]
        rows = [k for k in d["w=1.5"] if k != "mean"] + ["mean"]
        for r in rows:
            a, b = d["w=1.5"][r], d["w=calibrated"][r]
            fails = int(a["tp"]) + int(a["fn"])  # type: ignore[call-overload]
            n = sum(int(a[k]) for k in ("tp", "fp", "tn", "fn"))  # type: ignore[call-overload]
            cells = [
                name if r == rows[0] else "",
                f"{float(info['w']['w']):.2f}" if r == rows[0] else "",  # type: ignore[arg-type]
                r,
                f"{fails / n:.1%}" if n else "n/a",
                " / ".join(f(a[k]) for k in ("precision", "recall", "f1")),
                " / ".join(f(b[k]) for k in ("precision", "recall", "f1")),
            ]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def agreement_table(cmp: Mapping[str, Mapping[str, Mapping[str, Mapping[str, object]]]]) -> str:
    """The markdown table of the geometric and jump ground truths against each tracker."""
    head = ["tracker", "row", *AGREEMENT_HEAD]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, d in cmp.items():
        geo, jump = d["agreement_geometric"], d["agreement_jump"]
        rows = [k for k in geo if k != "all"] + ["all"]
        for r in rows:
            cells = [name if r == rows[0] else "", r, *agreement_cells(geo[r], jump[r], 2)]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)

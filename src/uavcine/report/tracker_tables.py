"""Tables of the tracker experiments: the terminal table of a tracker run's agreement.

:func:`print_agreement` prints how the geometric and the jump ground truths agree with the
tracker's (:attr:`uavcine.experiments.tracker_eval.TrackerEvaluationResult.agreement`).
"""

from __future__ import annotations

from rich.console import Console
from rich.table import Table

from uavcine.experiments.tracker_eval import TrackerEvaluationResult

__all__ = ["print_agreement"]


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
    for name in ("", "frames", "agree", "kappa", "geom. fail", "tracker fail", "both",
                 "geom. only", "tracker only", "jump agree", "jump fail"):  # fmt: skip
        table.add_column(name, justify="left" if not name else "right")

    def pct(v: object) -> str:
        return "n/a" if v is None else f"{float(v):.1%}"  # type: ignore[arg-type]

    def num(v: object) -> str:
        return "n/a" if v is None else f"{float(v):.3f}"  # type: ignore[arg-type]

    rows = [(s, geo["by_shot"][s], jump["by_shot"][s]) for s in geo["by_shot"]]
    rows.append(("All", geo["all"], jump["all"]))
    for name, g, j in rows:
        table.add_row(
            name,
            str(g["frames"]),
            pct(g["agreement"]),
            num(g["kappa"]),
            pct(g["geometric_failure_rate"]),
            pct(g["tracker_failure_rate"]),
            str(g["both_fail"]),
            str(g["geometric_only"]),
            str(g["tracker_only"]),
            pct(j["agreement"]),
            pct(j["geometric_failure_rate"]),
        )
    out.print(table)

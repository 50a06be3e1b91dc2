"""Terminal tables of an evaluation (rich), in the layout of the paper's Table 1."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from rich.console import Console
from rich.table import Table

from uavcine.experiments.evaluation import EstimatorEvaluationResult, EvaluationResult
from uavcine.experiments.metrics import table1_score
from uavcine.experiments.reading_map import PAPER_TABLE_1

__all__ = [
    "PAPER_TABLE_1",
    "achieved_table",
    "interval_text",
    "noise_text",
    "p_failure_table",
    "print_evaluation",
    "seeds_table",
    "table1_score",
]


def _f(value: object) -> str:
    return "n/a" if value is None else f"{value:.3f}"


def _scores_table(title: str, rows: Mapping[str, Mapping[str, object]], paper: bool) -> Table:
    table = Table(title=title, title_justify="left")
    table.add_column("")
    for name in ("F-measure", "Precision", "Recall"):
        table.add_column(name, justify="right")
    if paper:
        table.add_column("paper F/P/R", justify="right", style="dim", no_wrap=True)
    table.add_column("frames", justify="right")
    table.add_column("failures", justify="right")
    for name, r in rows.items():
        counts = [int(r[k]) for k in ("tp", "fp", "tn", "fn")]  # type: ignore[call-overload]
        cells = [_f(table1_score(r, k)) for k in ("f1", "precision", "recall")]
        if paper:
            ref = PAPER_TABLE_1.get(name)
            cells.append("/".join(f"{v:.3f}" for v in ref) if ref else "")
        failures = counts[0] + counts[3]
        cells += [str(sum(counts)), f"{failures / max(sum(counts), 1):.1%}"]
        table.add_row(name, *cells)
    return table


def print_evaluation(result: EvaluationResult, console: Console | None = None) -> None:
    """Print the per-shot (Table 1), per-motion, readings and noise-sweep tables."""
    out = console or Console(width=None if Console().is_terminal else 100)
    doc = result.to_json()
    p = doc["params"]
    assert isinstance(p, dict)
    out.print(
        f"{doc['clips']} clips, {doc['frames_per_cell']} decisions per cell; noise "
        f"{noise_text(p)}; q_t: {p['q_estimator']}; "
        f"ground truth: {p['ground_truth']}; protocol {p['protocol']}; positive = "
        f"{doc['positive_class']}; rows: macro average over their cells, as the paper's"
    )
    by_shot = dict(doc["by_shot"])  # type: ignore[call-overload]
    by_shot["Mean"] = doc["mean"]
    out.print(_scores_table("Per shot type, mean over motion types (Table 1)", by_shot, True))
    out.print(_scores_table("Per motion type, mean over shot types", doc["by_motion"], False))  # type: ignore[arg-type]
    variants = {k: v["mean"] for k, v in doc["variants"].items()}  # type: ignore[attr-defined]
    out.print(_scores_table("Readings of q_t / ground truth (mean row)", variants, False))
    sweep = doc["sigma_sweep"]
    if sweep:
        table = Table(
            title="Noise sweep: F-measure per shot type (failure rate)", title_justify="left"
        )
        table.add_column("sigma [m]", justify="right")
        for s in p["shots"]:
            table.add_column(s, justify="right")
        table.add_column("Mean", justify="right")
        for sigma, row in sweep.items():  # type: ignore[attr-defined]
            cells = [
                f"{_f(table1_score(row['by_shot'][s], 'f1'))} ({row['failure_rate'][s]:.1%})"
                for s in p["shots"]
            ]
            table.add_row(sigma, *cells, _f(table1_score(row["mean"], "f1")))
        out.print(table)
    if isinstance(result, EstimatorEvaluationResult):
        out.print(p_failure_table(doc["p_failure"]))  # type: ignore[arg-type]
    out.print(achieved_table(doc["shot_achieved"]))  # type: ignore[arg-type]


def noise_text(params: Mapping[str, Any]) -> str:
    """The run's noise in words: the receiver presets where given, else model and sigma."""
    if params.get("subject_receiver") is not None:
        return (
            f"receivers {params['drone_receiver']} (drone), {params['subject_receiver']} (subject)"
        )
    return f"{params['noise_model']} sigma = {params['noise_sigma_m']} m"


def achieved_table(block: Mapping[str, Mapping[str, Any]]) -> Table:
    """The ``shot_achieved`` block: per shot type, the frames whose true coverage is in the
    shot's bin, whose tracker held (the main ground truth), and both."""
    table = Table(
        title="Shot achieved (true coverage in its bin) beside tracker held", title_justify="left"
    )
    for name in ("", "frames", "achieved", "held", "both"):
        table.add_column(name, justify="right" if name else "left")
    for name, r in block.items():
        table.add_row(
            name,
            str(r["frames"]),
            *(f"{r[k]:.1%}" for k in ("achieved", "held", "achieved_and_held")),
        )
    return table


def p_failure_table(block: Mapping[str, Mapping[str, Any]]) -> Table:
    """The ``p_failure`` block of an estimator's run: calibration and ranking per shot type."""
    table = Table(title="P(failure) of the estimator, per shot type", title_justify="left")
    for name in ("", "frames", "mean P(failure)", "failure rate", "Brier", "ROC AUC"):
        table.add_column(name, justify="right" if name else "left")
    rows = {**block["by_shot"], "all": block["all"]}
    keys = ("mean_p_failure", "failure_rate", "brier", "roc_auc")
    for name, r in rows.items():
        table.add_row(name, str(r["frames"]), *(_f(r[k]) for k in keys))
    return table


def interval_text(d: Mapping[str, Any], percent: bool = False) -> str:
    """``mean [low, high]`` of an :func:`uavcine.experiments.over_seeds.interval_json` block."""
    if d["mean"] is None:
        return "n/a"
    scale, unit, digits = (100.0, " %", 1) if percent else (1.0, "", 3)
    mean, (low, high) = d["mean"] * scale, (v * scale for v in d["ci95"])
    if d["seeds"] < 2:
        return f"{mean:.{digits}f}{unit}"
    return f"{mean:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]{unit}"


def seeds_table(block: Mapping[str, Any]) -> str:
    """Markdown: the ``over_seeds`` block of ``evaluate --seeds N``
    (:func:`uavcine.experiments.over_seeds.table1_over_seeds`), per ground truth and shot row,
    F-measure, precision, recall and the ground truth's failures as mean [95 % t-interval over
    the seeds]."""
    seeds = block["seeds"]
    lines = [
        f"Table 1 over seeds {seeds[0]}-{seeds[-1]} ({len(seeds)}): mean [{block['interval']}]",
        "",
        "| ground truth | shot | F-measure | Precision | Recall | failures |",
        "|---|---|---|---|---|---|",
    ]
    for truth, rows in block["ground_truths"].items():
        for name, r in rows.items():
            cells = [interval_text(r[k]) for k in ("f1", "precision", "recall")]
            cells.append(interval_text(r["failure_rate"], percent=True))
            lines.append(f"| {truth} | {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)

"""Pictures and tables of a sweep's ``results.parquet`` (:mod:`uavcine.experiments.sweeps`).

:func:`write_sweep_report` writes into a directory

* ``scores_<parameter>.png`` for every swept parameter: F-measure, precision and recall against
  it, one column per shot type, one colour per estimator; solid lines are the probabilistic
  rule (P(failure) > p_threshold), dashed lines the yes/no rule of Eq (1) (f > f_max with the
  estimator's q; for the ``paper`` estimator, the paper's rule). Cells that differ in the other
  parameters are macro-averaged like the paper's Mean row
  (:func:`uavcine.experiments.metrics.aggregate`);
* ``pr_curves.png``: precision-recall curves per estimator (the score P(failure) solid, the
  score f / f_max dotted), one row per shot type and one column per noise sigma, pooled over
  the other parameters from the cells' score histograms; the two rules' operating points are
  marked (the paper's rule with a star);
* ``summary.json``: the numbers of the tables below;
* ``index.html``: the tables (the cells' exact ROC AUC and average precision averaged per
  estimator and shot type; the ROC AUC per noise sigma with frames pooled over the other
  parameters; F-measures of both rules) and the PNGs as data URIs: one self-contained page, no
  network, no script.

Pooled curves come from histograms of the scores (bins of 0.025 in log10(f / f_max) and of 0.1
in log10 odds of P): samples in one bin count as ties, which moves a pooled AUC by about 1e-3
at most against the exact one.

Matplotlib is used through :class:`matplotlib.figure.Figure` (Agg); the page and the PNGs are
made with :mod:`uavcine.report.kit` (256-colour PNGs without metadata), so the same results give
byte-identical files. Every file is rendered before the
first is written, each written atomically, ``index.html`` last.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from uavcine.estimation.estimators import ESTIMATORS
from uavcine.experiments.metrics import (
    Confusion,
    aggregate,
    average_precision_from_counts,
    pr_curve_from_counts,
    roc_auc_from_counts,
)
from uavcine.experiments.sweep_spec import PARAMETERS
from uavcine.model.motions import MotionType
from uavcine.model.shots import SHOT_TYPES
from uavcine.report.kit import (
    DPI,
    VIEWPORT,
    esc,
    figure,
    fmt_score,
    page,
    palette_png,
    table,
    write_files,
)
from uavcine.util.extras import require
from uavcine.util.io import write_json, write_text

__all__ = [
    "load_rows",
    "pooled",
    "pr_figure",
    "scores_figure",
    "summarize",
    "swept",
    "write_sweep_report",
]

# The swept parameters in the results' column order (the tracker is a ground truth, not a
# parameter the pictures plot against), and which of them are numbers.
_PARAM_ORDER = tuple(p.name for p in PARAMETERS if p.name != "tracker")
_NUMERIC = {p.name for p in PARAMETERS if p.numeric}
_LABELS = {
    "noise_sigma": "noise sigma [m]",
    "fps": "frame rate [Hz]",
    "distance": "distance [m]",
    "w": "w of the adaptive R_max",
    "p_threshold": "threshold on P(failure)",
}
_COLOURS = (
    "tab:red",
    "tab:blue",
    "tab:green",
    "tab:orange",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
)
_METRICS = (("f1", "F-measure"), ("precision", "precision"), ("recall", "recall"))
_RULES = (("prob", "P(failure) > threshold", "-"), ("eq1", "Eq (1): f > f_max", "--"))


def load_rows(results: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The rows of a ``results.parquet``, one dict per cell (sorted by cell id)."""
    with require("parquet"):
        import pyarrow.parquet as pq

    rows: list[dict[str, Any]] = pq.read_table(results).to_pylist()
    return rows


def _values(rows: Sequence[Mapping[str, Any]], key: str) -> list[Any]:
    """The distinct values of a parameter, sorted (numbers) or in a natural order."""
    vals = {r[key] for r in rows if r[key] is not None}
    if key in _NUMERIC:
        return sorted(vals)
    if key == "shot":
        return [s.value for s in SHOT_TYPES if s.value in vals]
    if key == "motion":
        return [m.value for m in MotionType if m.value in vals]
    return sorted(vals, key=str) if key != "estimator" else _estimator_order(rows)


def _estimator_order(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Estimators in the order of :data:`uavcine.estimation.estimators.ESTIMATORS` (the paper's
    first),
    then the sweep's own ones by name."""
    known = list(ESTIMATORS)
    names = {r["estimator"] for r in rows}
    return sorted(names, key=lambda n: (n not in known, known.index(n) if n in known else 0, n))


def swept(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The parameters with more than one value, in :data:`_PARAM_ORDER`."""
    return [k for k in _PARAM_ORDER if len(_values(rows, k)) > 1]


def _confusion(r: Mapping[str, Any], rule: str) -> Confusion:
    return Confusion(r[f"{rule}_tp"], r[f"{rule}_fp"], r[f"{rule}_tn"], r[f"{rule}_fn"])


def _macro(rows: Iterable[Mapping[str, Any]], rule: str) -> dict[str, float | None]:
    s = aggregate(_confusion(r, rule) for r in rows)
    return {"precision": s.precision, "recall": s.recall, "f1": s.f1}


def pooled(rows: Sequence[Mapping[str, Any]], score: str) -> tuple[np.ndarray, np.ndarray]:
    """The summed score histograms of some cells, highest score bin first.

    Parameters
    ----------
    rows : sequence of mappings
        Cells of a ``results.parquet`` (:func:`load_rows`), with the columns
        ``hist_<score>_pos`` and ``hist_<score>_neg`` (counts of frames per score bin).
    score : str
        ``"prob"`` (P(failure)) or ``"ratio"`` (f / f_max).

    Returns
    -------
    (ndarray, ndarray)
        Counts of positive and of negative frames per bin, (B,) each, in the order that
        :func:`uavcine.estimation.estimators.roc_auc_from_counts` expects.
    """
    pos = np.sum([r[f"hist_{score}_pos"] for r in rows], axis=0)[::-1]
    neg = np.sum([r[f"hist_{score}_neg"] for r in rows], axis=0)[::-1]
    return pos, neg


def _point(rows: Sequence[Mapping[str, Any]], rule: str) -> tuple[float | None, float | None]:
    """(recall, precision) of a rule with counts pooled over the rows."""
    c = sum((_confusion(r, rule) for r in rows), Confusion())
    return c.recall, c.precision


def _mean(values: Iterable[float | None]) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def _r(value: float | None, digits: int = 4) -> float | None:
    return None if value is None else round(float(value), digits)


def summarize(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The report's numbers: per estimator and shot type (pooled over everything else), and
    per estimator, shot and noise sigma. JSON-ready."""
    estimators = _values(rows, "estimator")
    shots = _values(rows, "shot")
    sigmas = _values(rows, "noise_sigma")

    def block(sel: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
        if not sel:
            return {}
        pp, pn = pooled(sel, "prob")
        rp, rn = pooled(sel, "ratio")
        frames = sum(r["frames"] for r in sel)
        return {
            "cells": len(sel),
            "frames": frames,
            "failure_rate": _r(sum(r["failures"] for r in sel) / frames if frames else None),
            "auc_prob": _r(roc_auc_from_counts(pp, pn)),
            "auc_ratio": _r(roc_auc_from_counts(rp, rn)),
            "ap_prob": _r(average_precision_from_counts(pp, pn)),
            "ap_ratio": _r(average_precision_from_counts(rp, rn)),
            "mean_cell_auc_prob": _r(_mean(r["auc_prob"] for r in sel)),
            "mean_cell_auc_ratio": _r(_mean(r["auc_ratio"] for r in sel)),
            "mean_cell_ap_prob": _r(_mean(r["ap_prob"] for r in sel)),
            "mean_cell_ap_ratio": _r(_mean(r["ap_ratio"] for r in sel)),
            "prob": {k: _r(v) for k, v in _macro(sel, "prob").items()},
            "eq1": {k: _r(v) for k, v in _macro(sel, "eq1").items()},
            "mean_p_fail": _r(float(np.mean([r["mean_p_fail"] for r in sel]))),
            "pred_rmse_m": _r(float(np.sqrt(np.mean([r["pred_rmse_m"] ** 2 for r in sel])))),
        }

    by_shot = {
        e: {s: block([r for r in rows if r["estimator"] == e and r["shot"] == s]) for s in shots}
        for e in estimators
    }
    overall = {e: block([r for r in rows if r["estimator"] == e]) for e in estimators}
    by_sigma = {
        e: {
            f"{sig:g}": {
                s: block(
                    [
                        r
                        for r in rows
                        if r["estimator"] == e and r["shot"] == s and r["noise_sigma"] == sig
                    ]
                )
                for s in shots
            }
            for sig in sigmas
        }
        for e in estimators
    }
    return {
        "cells": len(rows),
        "swept": swept(rows),
        "estimators": estimators,
        "shots": shots,
        "noise_sigma": sigmas,
        "overall": overall,
        "by_shot": by_shot,
        "by_sigma_shot": by_sigma,
    }


# --- Figures ------------------------------------------------------------------------------


def _colour(estimators: Sequence[str], name: str) -> str:
    return _COLOURS[estimators.index(name) % len(_COLOURS)]


def scores_figure(rows: Sequence[Mapping[str, Any]], param: str) -> Figure:
    """F, precision and recall against ``param``: columns shot types, colours estimators."""
    xs = _values(rows, param)
    shots = [None] if param == "shot" else _values(rows, "shot")
    estimators = [None] if param == "estimator" else _values(rows, "estimator")
    numeric = param in _NUMERIC
    # constrained layout with the legend "outside": legend and title inside the canvas
    fig = Figure(figsize=(max(4.0 * len(shots) + 1.0, 7.0), 8.5), dpi=DPI, layout="constrained")
    axes = fig.subplots(3, len(shots), squeeze=False, sharex=True, sharey="row")
    names = _values(rows, "estimator")
    for j, shot in enumerate(shots):
        for i, (metric, label) in enumerate(_METRICS):
            ax = axes[i][j]
            for est in estimators:
                for rule, rule_label, style in _RULES:
                    ys = []
                    for x in xs:
                        sel = [
                            r
                            for r in rows
                            if r[param] == x
                            and (shot is None or r["shot"] == shot)
                            and (est is None or r["estimator"] == est)
                        ]
                        v = _macro(sel, rule)[metric] if sel else None
                        ys.append(np.nan if v is None else v)
                    pos = np.asarray(xs, dtype=float) if numeric else np.arange(len(xs))
                    colour = _colour(names, est) if est is not None else "black"
                    name = f"{est}, " if est is not None else ""
                    if numeric:
                        ax.plot(
                            pos,
                            ys,
                            style,
                            marker="o",
                            markersize=3,
                            color=colour,
                            label=f"{name}{rule_label}",
                        )
                    else:  # categories (shot types, estimators): points, no lines between them
                        ax.plot(
                            pos + (-0.08 if style == "-" else 0.08),
                            ys,
                            ls="none",
                            marker="o" if style == "-" else "D",
                            mfc=colour if style == "-" else "white",
                            markersize=6,
                            color=colour,
                            label=f"{name}{rule_label}",
                        )
            ax.set_ylim(-0.02, 1.02)
            ax.grid(True, alpha=0.3)
            if j == 0:
                ax.set_ylabel(label)
            if i == 0:
                ax.set_title(f"{shot}" if shot is not None else "all shots")
            if i == 2:
                ax.set_xlabel(_LABELS.get(param, param))
                if not numeric:
                    ax.set_xticks(np.arange(len(xs)))
                    ax.set_xticklabels([str(x) for x in xs], rotation=30, ha="right")
    handles, labels = axes[0][0].get_legend_handles_labels()
    # one legend column per ~3.5 in of figure, so that the legend fits in its width
    ncols = max(1, min(4, len(labels), int(fig.get_figwidth() // 3.5)))
    fig.legend(handles, labels, loc="outside lower center", ncols=ncols, fontsize="small")
    fig.suptitle(
        f"Scores against {param} (positive = tracking failure; cells macro-averaged)",
        fontsize="medium",
    )
    return fig


def pr_figure(rows: Sequence[Mapping[str, Any]]) -> Figure:
    """PR curves per estimator: rows shot types, columns noise sigmas (at most 6)."""
    shots = _values(rows, "shot")
    sigmas: list[Any] = _values(rows, "noise_sigma")
    if len(sigmas) > 6:
        sigmas = [sigmas[i] for i in np.unique(np.linspace(0, len(sigmas) - 1, 6).round())]
    estimators = _values(rows, "estimator")
    fig = Figure(
        figsize=(3.25 * len(sigmas) + 0.75, 3.0 * len(shots) + 1.75), dpi=DPI, layout="constrained"
    )
    axes = fig.subplots(len(shots), len(sigmas), squeeze=False, sharex=True, sharey=True)
    for i, shot in enumerate(shots):
        for j, sig in enumerate(sigmas):
            ax = axes[i][j]
            drawn = False
            for est in estimators:
                sel = [
                    r
                    for r in rows
                    if r["estimator"] == est and r["shot"] == shot and r["noise_sigma"] == sig
                ]
                if not sel or not sum(r["failures"] for r in sel):
                    continue
                drawn = True
                colour = _colour(estimators, est)
                for score, style in (("prob", "-"), ("ratio", ":")):
                    precision, recall = pr_curve_from_counts(*pooled(sel, score))
                    label = f"{est}, P(failure)" if score == "prob" else f"{est}, f / f_max"
                    ax.plot(recall, precision, style, color=colour, lw=1.2, label=label)
                for rule, marker in (("eq1", "*" if est == "paper" else "o"), ("prob", "s")):
                    rec, prec = _point(sel, rule)
                    if rec is not None and prec is not None:
                        size = 11 if marker == "*" else 5
                        ax.plot([rec], [prec], marker, color=colour, markersize=size, mec="black")
            if not drawn:  # precision and recall need failures
                ax.text(
                    0.5,
                    0.5,
                    "no failures:\nno curve",
                    ha="center",
                    va="center",
                    transform=ax.transAxes,
                    color="0.4",
                )
            ax.set_xlim(0, 1.01)
            ax.set_ylim(0, 1.01)
            ax.grid(True, alpha=0.3)
            if i == 0:
                ax.set_title(f"sigma = {sig:g} m")
            if j == 0:
                ax.set_ylabel(f"{shot}: precision")
            if i == len(shots) - 1:
                ax.set_xlabel("recall")
    handles: list[Any] = []
    labels: list[str] = []
    for row in axes:
        for ax in row:
            for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
                if lab not in labels:
                    handles.append(h)
                    labels.append(lab)
    if handles:
        fig.legend(
            handles, labels, loc="outside lower center", ncols=min(4, len(labels)), fontsize=8
        )
    fig.suptitle(
        "Precision-recall per estimator (positive = tracking failure)\nMarkers: Eq (1) rule "
        "(star: the paper's), square: P(failure) > threshold",
        fontsize="medium",
    )
    return fig


# --- HTML ---------------------------------------------------------------------------------


def _html(summary: Mapping[str, Any], pngs: Mapping[str, bytes], title: str) -> str:
    shots = summary["shots"]
    estimators = summary["estimators"]
    parts = [
        f"<h1>{esc(title)}</h1>",
        "<p>"
        + esc(
            f"{summary['cells']} cells; swept: {', '.join(summary['swept']) or 'nothing'}. "
            "Positive = tracking failure (geometric ground truth). Pooled numbers sum the "
            "cells' frames; F-measures macro-average the cells' precision and recall."
        )
        + "</p>",
        "<h2>ROC AUC and average precision per estimator: mean over the cells</h2>",
        '<p class="note">Each cell (one noise sigma, motion, ...) scores its own frames; the '
        "table averages the cells' exact, tie-aware AUC and AP (cells with one class only "
        "left out). Pooling frames over different noise levels would mix easy and hard "
        "cells: see the per-sigma table below.</p>",
    ]
    header = ["estimator"]
    for s in shots:
        header += [f"{s} AUC P", f"{s} AUC f/fmax", f"{s} AP P"]
    header += ["all AUC P", "all AUC f/fmax", "RMSE of p* [m]"]
    body = []
    for e in estimators:
        row: list[object] = [e]
        for s in shots:
            b = summary["by_shot"][e][s]
            row += [
                fmt_score(b.get("mean_cell_auc_prob")),
                fmt_score(b.get("mean_cell_auc_ratio")),
                fmt_score(b.get("mean_cell_ap_prob")),
            ]
        o = summary["overall"][e]
        row += [
            fmt_score(o.get("mean_cell_auc_prob")),
            fmt_score(o.get("mean_cell_auc_ratio")),
            fmt_score(o.get("pred_rmse_m")),
        ]
        body.append(row)
    parts.append(table(header, body))
    parts.append("<h2>F-measure (precision / recall) of the two rules per shot type</h2>")
    header = ["estimator, rule", *shots, "all"]
    body = []
    for e in estimators:
        for rule, label in (("eq1", "Eq (1)"), ("prob", "P > threshold")):
            row = [f"{e}, {label}"]
            for block in [summary["by_shot"][e][s] for s in shots] + [summary["overall"][e]]:
                f1, p, r = (
                    fmt_score(block.get(rule, {}).get(k)) for k in ("f1", "precision", "recall")
                )
                row.append(f"{f1} ({p} / {r})")
            body.append(row)
    parts.append(table(header, body))
    if len(summary["noise_sigma"]) > 1:
        parts.append(
            "<h2>ROC AUC of P(failure) per noise sigma (frames pooled over the other "
            "parameters)</h2>"
        )
        header = ["estimator, shot"] + [f"{s:g} m" for s in summary["noise_sigma"]]
        body = []
        for e in estimators:
            for s in shots:
                row = [f"{e}, {s}"]
                for sig in summary["noise_sigma"]:
                    b = summary["by_sigma_shot"][e][f"{sig:g}"][s]
                    row.append(fmt_score(b.get("auc_prob")))
                body.append(row)
        parts.append(table(header, body))
    parts.append("<h2>Figures</h2>")
    for name, data in pngs.items():
        caption = (
            "precision-recall curves per estimator, shot and noise sigma"
            if name == "pr_curves.png"
            else f"F-measure, precision and recall against {name[7:-4]}"
        )
        parts.append(figure(name, data, caption))
    return page(title, parts, head=[VIEWPORT])


def write_sweep_report(
    results: str | os.PathLike[str], out_dir: str | os.PathLike[str], *, title: str = ""
) -> Path:
    """Write the PNGs, ``summary.json`` and ``index.html`` of a sweep's results.

    Parameters
    ----------
    results : str or os.PathLike
        A ``results.parquet`` written by :func:`uavcine.experiments.sweeps.run_sweep`.
    out_dir : str or os.PathLike
        Directory to write into (created if needed).
    title : str
        Page title (default: "uavcine sweep").

    Returns
    -------
    Path
        ``out_dir/index.html``.
    """
    rows = load_rows(results)
    if not rows:
        raise ValueError(f"{results}: no cells")
    out = Path(out_dir)
    summary = summarize(rows)
    pngs: dict[str, bytes] = {}
    for param in summary["swept"]:
        pngs[f"scores_{param}.png"] = palette_png(scores_figure(rows, param))
    pngs["pr_curves.png"] = palette_png(pr_figure(rows))
    page = _html(summary, pngs, title or "uavcine sweep")
    write_files(out, pngs)
    write_json(out / "summary.json", summary)
    write_text(out / "index.html", page)
    return out / "index.html"

"""The shot governor's runs shown: per scenario and policy, the Markdown tables of
``uavcine govern`` (one seed, and mean [95 % interval] over seeds) and the loss-vs-fidelity
(Pareto) figure. The runs themselves are :mod:`uavcine.experiments.governor_runs`'.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from uavcine.experiments.governor_eval import pool, t_interval
from uavcine.experiments.governor_runs import Scores, per_seed_scores
from uavcine.governing.policies import POLICIES
from uavcine.report import palette
from uavcine.report.kit import png_bytes
from uavcine.util.io import atomic_path

__all__ = ["pareto_fig", "pareto_figure", "pareto_png", "scenario_table", "seed_table"]


def scenario_table(results: Mapping[str, Scores]) -> str:
    """Markdown: per scenario and policy, the pooled loss rate, fidelity, mean |coverage -
    requested|, switches per minute and largest zoom rate, and each policy's losses as a share
    of ``fixed``'s."""
    lines = [
        "| scenario | policy | loss | loss / fixed | fidelity | mean abs dc | switches/min "
        "| max zoom mm/s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, scores in results.items():
        base = pool(scores["fixed"].values()).loss_rate if "fixed" in scores else float("nan")
        for p, cells in scores.items():
            s = pool(cells.values())
            share = s.loss_rate / base if base > 0 else float("nan")
            lines.append(
                f"| {name} | {p} | {s.loss_rate:.3f} | {share:.2f} | {s.fidelity:.3f} "
                f"| {s.coverage_error:.3f} | {s.switches_per_min:.2f} "
                f"| {s.max_zoom_rate_mm_s:.0f} |"
            )
    return "\n".join(lines)


def seed_table(per_seed: Sequence[Mapping[str, Scores]]) -> str:
    """Markdown: per scenario and policy, the loss, loss / fixed, fidelity and switches per
    minute as mean [95 % t-interval over seeds]."""
    lines = [
        "| scenario | policy | loss | loss / fixed | fidelity | switches/min |",
        "|---|---|---|---|---|---|",
    ]
    for name, by_policy in per_seed_scores(per_seed).items():
        for p, r in by_policy.items():
            cells = [
                t_interval(r[k]).text(2 if k in ("loss_share", "switches_per_min") else 3)
                for k in ("loss_rate", "loss_share", "fidelity", "switches_per_min")
            ]
            lines.append(f"| {name} | {p} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _spread(y: Sequence[float], gap: float, lo: float = 0.03, hi: float = 0.97) -> list[float]:
    """Label heights (axes fraction) for points at heights ``y``: in the points' order, at
    least ``gap`` apart, inside [lo, hi] (labels of close points would overlap otherwise)."""
    order = sorted(range(len(y)), key=lambda i: y[i])
    out = [0.0] * len(y)
    prev = lo - gap
    for i in order:
        prev = max(y[i], prev + gap)
        out[i] = prev
    top = max(out, default=hi)
    if top > hi:  # shift the stack down into the panel
        out = [max(lo, v - (top - hi)) for v in out]
    return out


def pareto_figure(results: Mapping[str, Scores], path: Path) -> Path:
    """:func:`pareto_png` written at ``path`` (atomically)."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(pareto_png(results))
    return path


def pareto_png(results: Mapping[str, Scores]) -> bytes:
    """:func:`pareto_fig` as PNG bytes (no metadata)."""
    return png_bytes(pareto_fig(results))


def pareto_fig(results: Mapping[str, Scores]) -> Figure:
    """Loss rate against fidelity per policy (one panel per scenario).

    Each point is labelled with its policy and shot switches per minute, the labels stacked
    apart (:func:`_spread`) with a thin line to their point; one legend under all panels."""
    n = len(results)
    fig = Figure(figsize=(max(4.2 * n, 6.0), 4.2), dpi=100, layout="constrained")
    axes = fig.subplots(1, n, squeeze=False)[0]
    marks = dict(zip(POLICIES, "osD^*", strict=True))
    colours = palette.POLICY_COLOURS
    seen: dict[str, Line2D] = {}
    for ax, (name, scores) in zip(axes, results.items(), strict=True):
        pooled = {p: pool(cells.values()) for p, cells in scores.items()}
        top = max((s.loss_rate for s in pooled.values()), default=0.0)
        ax.set_xlim(-0.02, 1.62)  # room on the right for the labels
        ax.set_ylim(0, max(top * 1.25, 1e-3))
        for p, s in pooled.items():
            (line,) = ax.plot(
                s.fidelity, s.loss_rate, marks.get(p, "o"), color=colours.get(p, "grey"), ms=7
            )
            seen.setdefault(p, line)
        y0, y1 = ax.get_ylim()
        frac = [(s.loss_rate - y0) / (y1 - y0) for s in pooled.values()]
        for (p, s), y in zip(pooled.items(), _spread(frac, 0.09), strict=True):
            ax.annotate(
                f"{p} {s.switches_per_min:.1f}/min",
                (s.fidelity, s.loss_rate),
                xytext=(1.04, y),
                textcoords=("data", "axes fraction"),
                fontsize=7,
                va="center",
                color=colours.get(p, "grey"),
                arrowprops={"arrowstyle": "-", "lw": 0.4, "color": "0.6"},
            )
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("fidelity (share at the requested shot)")
        ax.set_xticks([0, 0.25, 0.5, 0.75, 1.0])
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("tracker-loss rate")
    fig.legend(
        handles=[
            Line2D([], [], ls="none", marker=h.get_marker(), color=h.get_color(), ms=7, label=p)
            for p, h in seen.items()
        ],
        loc="outside lower center",
        ncols=len(seen),
        fontsize=8,
        title="policy (labels: shot switches per minute)",
        title_fontsize=8,
    )
    return fig

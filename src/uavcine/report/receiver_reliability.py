"""P(failure) under real receivers (:mod:`uavcine.experiments.receiver_reliability`): the command
that runs it and writes its JSON, its reliability diagram and its markdown table.

    python -m uavcine.report.receiver_reliability \\
        --json benchmarks/results/receiver_reliability.json \\
        --figure docs/img/receiver_reliability.png [--synthetic 12] [--no-tracker] [--workers 2]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping
from pathlib import Path

from matplotlib.figure import Figure

from uavcine.experiments.receiver_reliability import MODELS, Calibration, pairs_json, run
from uavcine.report.kit import palette_png
from uavcine.util.io import atomic_path, write_json

__all__ = ["main", "markdown_table", "reliability_figure"]

Runs = Mapping[tuple[str, str], Mapping[str, Mapping[str, Calibration]]]
_LABEL = {"before": "white-noise filter (before)", "after": "receiver-aware (after)"}


def reliability_figure(runs: Runs) -> Figure:
    """One panel per ground truth: observed failure rate against mean P per bin, a line per
    receiver pair and model (dashed before, solid after), the diagonal."""
    truths = list(dict.fromkeys(g for by in runs.values() for g in by))
    fig = Figure(figsize=(4.2 * len(truths), 4.0))
    for k, truth in enumerate(truths):
        ax = fig.add_subplot(1, len(truths), k + 1)
        ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls=":")
        for i, ((drone, subject), by) in enumerate(runs.items()):
            if truth not in by:
                continue
            for model in MODELS:
                c = by[truth][model]
                r = c.reliability
                ax.plot(
                    r.predicted,
                    r.observed,
                    "-" if model == "after" else "--",
                    color=f"C{i}",
                    marker="o" if model == "after" else "x",
                    ms=3,
                    lw=1.2,
                    label=f"{drone}/{subject} {model}: ECE {c.ece:.3f}",
                )
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_xlabel("predicted P(failure), bin mean")
        ax.set_ylabel("observed failure rate")
        ax.set_title(f"{truth} ground truth (drone/subject)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    return fig


def markdown_table(runs: Runs) -> str:
    """The docs' table: one row per receiver pair, ground truth and model."""
    lines = [
        "| drone / subject | ground truth | P(failure) | frames (clips) | mean P | observed "
        "| ECE [95 % CI] | model's rate |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (drone, subject), by in runs.items():
        for truth, models in by.items():
            for model, c in models.items():
                r = c.reliability
                lines.append(
                    f"| {drone} / {subject} | {truth} | {_LABEL[model]} | {r.n} ({c.clips}) | "
                    f"{r.mean_predicted:.3f} | {r.observed_rate:.3f} | {c.ece:.4f} "
                    f"[{c.ece_low:.4f}, {c.ece_high:.4f}] | "
                    + ("-" if c.model_rate is None else f"{c.model_rate:.3f}")
                    + " |"
                )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the calibration under the receiver presets (module docstring)."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--json", type=str, default=None)
    parser.add_argument("--figure", type=str, default=None)
    parser.add_argument("--synthetic", type=int, default=12)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--cache", type=Path, default=None)
    parser.add_argument("--no-tracker", action="store_true")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    runs = run(
        tracker=not args.no_tracker,
        synthetic=args.synthetic,
        duration_s=args.duration,
        seed=args.seed,
        workers=args.workers,
        cache=args.cache,
    )
    seconds = time.perf_counter() - start
    print(markdown_table(runs))
    print(f"({seconds:.0f} s)", file=sys.stderr)
    if args.json:
        write_json(
            args.json,
            {
                "synthetic": args.synthetic,
                "duration_s": args.duration,
                "seed": args.seed,
                "bins": "10 equal-width",
                "bootstrap": "400 resamples of clips, percentile 95 %",
                "pairs": pairs_json(runs),
            },
        )
    if args.figure:
        png = palette_png(reliability_figure(runs))
        with atomic_path(args.figure) as tmp:
            tmp.write_bytes(png)
    return 0


if __name__ == "__main__":
    sys.exit(main())

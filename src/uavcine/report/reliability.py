"""The reliability diagram of P(failure) (:mod:`uavcine.experiments.reliability`), and the command
that runs the experiment and writes its JSON, figure and markdown table.

    python -m uavcine.report.reliability --json out/reliability.json \\
        --figure docs/img/reliability.png [--clips 4] [--duration 20]
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping

from matplotlib.figure import Figure

from uavcine.experiments.reliability import Reliability, simulate_reliability, summarise
from uavcine.report.kit import palette_png
from uavcine.util.io import atomic_path, write_json

__all__ = ["main", "markdown_table", "reliability_figure"]

_MODELS = {"with-uav": "UAV sigma in the covariance", "estimator-only": "estimator's only"}


def reliability_figure(runs: Mapping[str, Mapping[str, Mapping[str, Reliability]]]) -> Figure:
    """One panel per rule: observed failure rate against mean predicted P per bin, one line per
    estimator and variance model, the diagonal for perfect calibration; ``runs[rule][estimator]
    [model]``."""
    fig = Figure(figsize=(5.0 * len(runs), 4.6))
    for k, (rule, by_estimator) in enumerate(runs.items()):
        ax = fig.add_subplot(1, len(runs), k + 1)
        ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls=":", label="calibrated")
        for name, models in by_estimator.items():
            for model, r in models.items():
                style = "-" if model == "estimator-only" else "--"
                ax.plot(
                    r.predicted,
                    r.observed,
                    style,
                    marker="o",
                    ms=3,
                    label=f"{name}, {_MODELS.get(model, model)} (Brier {r.brier:.4f}, "
                    f"mean {r.mean_predicted:.3f} / {r.observed_rate:.3f})",
                )
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_xlabel("predicted P(failure), bin mean")
        ax.set_ylabel("observed failure rate")
        ax.set_title(f"rule {rule}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    return fig


def markdown_table(runs: Mapping[str, Mapping[str, Mapping[str, Reliability]]]) -> str:
    """The docs' table: one row per rule, estimator and variance model."""
    lines = [
        "| rule | estimator | covariance | frames | mean P | observed rate | bias | Brier "
        "| reliability |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for rule, by_estimator in runs.items():
        for name, models in by_estimator.items():
            for model, r in models.items():
                lines.append(
                    f"| {rule} | {name} | {_MODELS.get(model, model)} | {r.n} | "
                    f"{r.mean_predicted:.4f} | {r.observed_rate:.4f} | {r.relative_bias:+.1%} | "
                    f"{r.brier:.4f} | {r.reliability_term:.5f} |"
                )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the calibration experiment for both rules (paper with w k r, tracker with KCF)."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--json", type=str, default=None)
    parser.add_argument("--figure", type=str, default=None)
    parser.add_argument("--clips", type=int, default=4)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    start = time.perf_counter()
    runs = {
        rule: summarise(
            simulate_reliability(
                rule=rule,
                tracker=tracker,
                clips=args.clips,
                duration_s=args.duration,
                seed=args.seed,
            )
        )
        for rule, tracker in (("paper", "paper"), ("tracker", "kcf"))
    }
    seconds = time.perf_counter() - start
    print(markdown_table(runs))
    print(f"({seconds:.0f} s)", file=sys.stderr)
    if args.json:
        write_json(
            args.json,
            {
                "clips": args.clips,
                "duration_s": args.duration,
                "seed": args.seed,
                "runs": {
                    rule: {n: {m: r.to_json() for m, r in d.items()} for n, d in by.items()}
                    for rule, by in runs.items()
                },
            },
        )
    if args.figure:
        png = palette_png(reliability_figure(runs))
        with atomic_path(args.figure) as tmp:
            tmp.write_bytes(png)
    return 0


if __name__ == "__main__":
    sys.exit(main())

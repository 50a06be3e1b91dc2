"""The ``uavcine govern --report DIR`` page: ``report.html`` beside ``pareto.png``,
``governor.json`` and ``table.md``.

Results first: a sentence per scenario saying which policy lost the subject least and, plainly,
where a policy lost it more often than holding the requested shot (``fixed``), the table of
:func:`uavcine.report.governor.scenario_table` per scenario, the loss-vs-fidelity figure, the
real tracker's verdict (``--tracker-truth``) and the rendered clip (``--video``, linked relative
to the page); the run's parameters last, collapsed. Self-contained (the figure inlined) and the
same bytes for the same run, like every page of :mod:`uavcine.report.kit`.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from uavcine.experiments.governor_eval import pool
from uavcine.experiments.governor_runs import Scores
from uavcine.report.governed import worse_sentence
from uavcine.report.governor import pareto_png
from uavcine.report.kit import VIEWPORT, esc, figure, page, relative_link, table, write_files

__all__ = [
    "REPORT_FILES",
    "relative_link",
    "scenario_verdicts",
    "tracker_verdicts",
    "write_governor_report",
]

#: What :func:`write_governor_report` writes.
REPORT_FILES = ("pareto.png", "governor.json", "table.md", "report.html")


def scenario_verdicts(results: Mapping[str, Scores]) -> list[str]:
    """Per scenario: the policy with the fewest losses against fixed, then a sentence for each
    policy that lost the subject more often than fixed (:func:`worse_sentence`)."""
    out = []
    for name, scores in results.items():
        pooled = {p: pool(c.values()) for p, c in scores.items()}
        base = pooled["fixed"].loss_rate if "fixed" in pooled else None
        others = {p: s for p, s in pooled.items() if p != "fixed"}
        # oracle knows the ground truth, which no drone has: the best of the others.
        runnable = [p for p in others if p != "oracle"] or list(others)
        if others and base is not None:
            best = min(runnable, key=lambda p: others[p].loss_rate)
            b = others[best]
            out.append(
                f"{name}: {best} lost the subject least ({b.loss_rate:.3f} of the frames against "
                f"{base:.3f} for fixed), holding the requested shot on {b.fidelity:.3f} of them "
                f"at {b.switches_per_min:.1f} shot switches per minute."
            )
        for p, s in others.items():
            worse = worse_sentence(p, s.loss_rate, base, "fixed")
            if worse is not None:
                out.append(f"{name}: {worse}")
    return out


def tracker_verdicts(truth: Mapping[str, Any]) -> list[str]:
    """The ``--tracker-truth`` block's sentences: each policy the real tracker lost more often
    than under fixed."""
    rows = truth["by_policy"]
    base = rows.get("fixed", {}).get("tracker_loss_rate")
    out = []
    for p, r in rows.items():
        if p != "fixed":
            worse = worse_sentence(p, r["tracker_loss_rate"], base, "fixed")
            if worse is not None:
                out.append(f"{truth['tracker']} tracker: {worse}")
    return out


def _html(
    results: Mapping[str, Scores],
    payload: Mapping[str, Any],
    png: bytes,
    video: Mapping[str, Any] | None,
) -> str:
    shot = payload["shot"]
    body = [
        f"<h1>Shot governor: {esc(', '.join(results))}, {esc(shot)} requested</h1>",
        "<ul>" + "".join(f"<li>{esc(v)}</li>" for v in scenario_verdicts(results)) + "</ul>",
    ]
    head = ("policy", "loss", "loss / fixed", "fidelity", "mean abs dc", "switches/min")
    for name, scores in results.items():
        base = pool(scores["fixed"].values()).loss_rate if "fixed" in scores else float("nan")
        rows = []
        for p, cells in scores.items():
            s = pool(cells.values())
            share = f"{s.loss_rate / base:.2f}" if base > 0 else "n/a"
            rows.append(
                (p, f"{s.loss_rate:.3f}", share, f"{s.fidelity:.3f}", f"{s.coverage_error:.3f}",
                 f"{s.switches_per_min:.2f}")
            )  # fmt: skip
        body += [f"<h2>{esc(name)}</h2>", table(head, rows)]
    body.append(
        figure(
            "pareto.png",
            png,
            "tracker-loss rate against fidelity per policy (lower right is better), each point "
            "labelled with its shot switches per minute.",
        )
    )
    truth = payload.get("tracker_truth")
    if truth is not None:
        truth_rows = [
            (p, f"{r['tracker_loss_rate']:.3f}", f"{r['geometric_loss_rate']:.3f}",
             f"{r['fidelity']:.3f}", f"{r['switches_per_min']:.2f}")
            for p, r in truth["by_policy"].items()
        ]  # fmt: skip
        body += [
            f"<h2>The real {esc(truth['tracker'])} tracker's verdict ({esc(truth['scenario'])}, "
            f"{esc(truth['motion'])}, {truth['riders']} rider(s) x {truth['clip_seconds']:g} s)"
            "</h2>",
            *(f"<p><b>{esc(v)}</b></p>" for v in tracker_verdicts(truth)),
            table(
                (
                    "policy",
                    f"{truth['tracker']} loss",
                    "geometric loss",
                    "fidelity",
                    "switches/min",
                ),
                truth_rows,
            ),
        ]
    if video is not None:
        body += [
            "<h2>The clip, fixed beside governed</h2>",
            f'<p>{esc(video["where"])}: <a href="{esc(video["href"])}">{esc(video["href"])}'
            "</a>.</p>",
            *(f"<p><b>{esc(v)}</b></p>" for v in video.get("verdicts", ())),
        ]
    params = {k: v for k, v in payload.items() if k not in ("scenarios", "tracker_truth")}
    body.append(
        "<details><summary>parameters</summary>"
        + table(
            ("parameter", "value"),
            [(k, v if isinstance(v, str) else json.dumps(v)) for k, v in params.items()],
            num_from=None,
        )
        + "</details>"
    )
    return page(f"Shot governor: {shot} requested", body, head=[VIEWPORT])


def write_governor_report(
    out_dir: str | os.PathLike[str],
    results: Mapping[str, Scores],
    payload: Mapping[str, Any],
    table_md: str,
    *,
    video: Mapping[str, Any] | None = None,
) -> dict[str, Path]:
    """Write :data:`REPORT_FILES` into ``out_dir`` (created if needed), each atomically and
    rendered first. ``payload`` is the JSON of the run (``governor.json``); ``video``: the
    ``--video`` clip's ``where`` (scenario, motion, policy), ``href`` (:func:`relative_link`)
    and ``verdicts`` (sentences)."""
    png = pareto_png(results)
    files = {
        "pareto.png": png,
        "governor.json": (
            json.dumps(payload, indent=2, sort_keys=True, allow_nan=False) + "\n"
        ).encode(),
        "table.md": (table_md + "\n").encode(),
        "report.html": _html(results, payload, png, video).encode(),
    }
    return write_files(out_dir, files)

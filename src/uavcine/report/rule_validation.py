"""The table of :mod:`uavcine.experiments.rule_validation`: each rule's Cohen's kappa and F
against a real tracker, per tracker x noise level x shot (markdown, for docs and the terminal).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from uavcine.experiments.rule_validation import RULE_VARIANTS, RuleScore
from uavcine.report.tables import interval_text

__all__ = ["COLUMNS", "seeds_table", "validation_table"]

#: The (rule variant, q) pairs the table shows, in its column order.
COLUMNS: tuple[tuple[str, str], ...] = (
    ("paper-w1.5", "causal"),
    ("paper-calibrated", "causal"),
    ("tracker", "causal"),
    ("tracker", "kf-cv"),
    ("tracker", "kf-cv-prob"),
    ("tracker", "kf-cv-fit"),
)


def _num(v: object) -> str:
    return "-" if v is None else f"{float(v):.2f}"  # type: ignore[arg-type]


def validation_table(scores: Sequence[RuleScore], *, min_failure_rate: float = 0.05) -> str:
    """A markdown table, one row per (tracker, sigma, shot), kappa / F per column of
    :data:`COLUMNS`; rows whose tracker fails on fewer than ``min_failure_rate`` of the frames
    are marked (kappa and F mean little there)."""
    assert all(v in RULE_VARIANTS for v, _ in COLUMNS)
    by_key = {(s.tracker, s.sigma, s.shot, s.variant, s.q): s.as_dict() for s in scores}
    rows = sorted({(s.tracker, s.sigma, s.shot) for s in scores}, key=_order)
    head = ["tracker", "sigma [m]", "shot", "tracker fails"] + [
        f"{v} ({q}) kappa / F" for v, q in COLUMNS
    ]
    head[-1] = "tracker (kf-cv, fitted threshold) kappa / F (threshold)"
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for tracker, sigma, shot in rows:
        first = by_key[(tracker, sigma, shot, *COLUMNS[0])]
        rate = float(first["tracker_failure_rate"])  # type: ignore[arg-type]
        mark = "" if rate >= min_failure_rate else " (< 5 %)"
        cells = [tracker, f"{sigma:g}", shot, f"{100 * rate:.1f} %{mark}"]
        for col in COLUMNS:
            d = by_key.get((tracker, sigma, shot, *col))
            text = "-" if d is None else f"{_num(d['kappa'])} / {_num(d['f1'])}"
            if d is not None and d.get("threshold") is not None:
                text += f" ({_num(d['threshold'])})"
            cells.append(text)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def seeds_table(block: Mapping[str, Any]) -> str:
    """Markdown: the ``over_seeds`` block of ``validate-rules --seeds N``
    (:func:`uavcine.experiments.over_seeds.rules_over_seeds`), one row per (tracker, sigma,
    shot) and column of :data:`COLUMNS`: the tracker's failures, kappa and F as mean [95 %
    t-interval over the seeds] (the fitted rule's threshold, fitted per seed, left out)."""
    seeds = block["seeds"]
    by_key = {(r["tracker"], r["sigma"], r["shot"], r["rule"], r["q"]): r for r in block["scores"]}
    rows = sorted({k[:3] for k in by_key}, key=_order)
    lines = [
        f"Over seeds {seeds[0]}-{seeds[-1]} ({len(seeds)}): mean [{block['interval']}]",
        "",
        "| tracker | sigma [m] | shot | rule (q) | tracker fails | kappa | F |",
        "|---|---|---|---|---|---|---|",
    ]
    for tracker, sigma, shot in rows:
        for variant, q in COLUMNS:
            r = by_key.get((tracker, sigma, shot, variant, q))
            if r is None:
                continue
            cells = [
                interval_text(r["tracker_failure_rate"], percent=True),
                interval_text(r["kappa"]),
                interval_text(r["f1"]),
            ]
            lines.append(
                f"| {tracker} | {sigma:g} | {shot} | {variant} ({q}) | " + " | ".join(cells) + " |"
            )
    return "\n".join(lines)


_SHOT_ORDER = {"ELS": 0, "VLS": 1, "LS": 2, "MS": 3, "MCU": 4, "CU": 5}


def _order(key: tuple[str, float, str]) -> tuple[str, float, int]:
    return key[0], key[1], _SHOT_ORDER.get(key[2], 9)

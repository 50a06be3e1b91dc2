"""What a shot governor did, in words and tables: the ``--govern`` part of ``check-plan`` and
``replay`` (their report.html and their terminal output) and the sentence every governor report
gives when governing did worse than holding the requested shot.

The numbers come from the summaries the pre- and post-flight layers write
(:func:`uavcine.preflight.plan_govern.governed_summary`,
:func:`uavcine.postflight.replay_govern.schedule_summary`); nothing is recomputed here. No
matplotlib: the CLI prints these lines without loading the plotting stack; the pages
(:mod:`uavcine.report.plan`, :mod:`uavcine.report.replay`) put the same sentences in HTML.

>>> worse_sentence("smooth", 0.150, 0.143, "fixed")
'smooth lost the subject more often than fixed (0.150 vs 0.143): governing did worse here.'
>>> worse_sentence("smooth", 0.10, 0.143, "fixed") is None
True
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

__all__ = [
    "PLAN_HEAD",
    "governed_lines",
    "plan_rows",
    "plan_verdict",
    "schedule_lines",
    "schedule_verdict",
    "worse_sentence",
]


def _rate(v: object) -> str:
    return "n/a" if v is None else f"{float(v):.3f}"  # type: ignore[arg-type]


def worse_sentence(
    policy: str, loss: float | None, base: float | None, base_name: str
) -> str | None:
    """A plain sentence when ``policy`` lost the subject more often (``loss``) than
    ``base_name`` did (``base``); None when it did not (or a rate is undefined)."""
    if loss is None or base is None or not loss > base:
        return None
    return (
        f"{policy} lost the subject more often than {base_name} ({loss:.3f} vs {base:.3f}): "
        "governing did worse here."
    )


def plan_rows(block: Mapping[str, Any], names: Sequence[str]) -> list[list[str]]:
    """Per shot (``names``) and overall: frames, fidelity, loss as planned and governed,
    switches per minute, as text."""
    rows = []
    for name, b in [*zip(names, block["shots"], strict=True), ("all", block["all"])]:
        rows.append(
            [
                name,
                str(b["frames"]),
                _rate(b["fidelity"]),
                _rate(b["planned_loss_rate"]),
                _rate(b["loss_rate"]),
                "n/a" if b["switches_per_min"] is None else f"{b['switches_per_min']:.1f}",
            ]
        )
    return rows


PLAN_HEAD = (
    "shot", "frames", "fidelity", "loss as planned", "loss governed", "switches/min",
)  # fmt: skip


def plan_verdict(block: Mapping[str, Any]) -> str:
    """``check-plan --govern``'s result in one sentence, plainly when governing did worse."""
    a = block["all"]
    worse = worse_sentence(block["policy"], a["loss_rate"], a["planned_loss_rate"], "the plan")
    if worse is not None:
        return worse
    return (
        f"Under {block['policy']} the simulated tracker loses the subject on "
        f"{_rate(a['loss_rate'])} of the frames (as planned: {_rate(a['planned_loss_rate'])}), "
        f"holding the planned shot type on {_rate(a['fidelity'])} of them."
    )


def governed_lines(block: Mapping[str, Any], names: Sequence[str]) -> list[str]:
    """The same as plain lines for the terminal."""
    out = [f"governed ({block['policy']}): {plan_verdict(block)}"]
    for row in plan_rows(block, names):
        out.append(
            f"  {row[0]}: fidelity {row[2]}, loss {row[3]} as planned -> {row[4]} governed, "
            f"{row[5]} switches/min"
        )
    return out


def schedule_verdict(s: Mapping[str, Any]) -> str:
    """``replay --govern``'s result in one sentence, plainly when governing did worse."""
    governed, held = s["mean_p_fail"], s["mean_p_fail_requested"]
    if governed is not None and held is not None and governed > held:
        return (
            f"{s['policy']} has a higher mean P(failure) than holding {s['requested']} "
            f"({governed:.3f} vs {held:.3f}): governing did worse here."
        )
    return (
        f"{s['policy']} holds {s['requested']} on {_rate(s['fidelity'])} of the frames, with "
        f"{_rate(s['switches_per_min'])} shot switches per minute; mean P(failure) "
        f"{_rate(s['mean_p_fail'])} against {_rate(s['mean_p_fail_requested'])} holding "
        f"{s['requested']}."
    )


def schedule_lines(s: Mapping[str, Any]) -> list[str]:
    """The same as a terminal line."""
    return [f"  governed ({s['policy']}): {schedule_verdict(s)}"]

"""Headline scores over seeds: each score's mean and 95 % Student-t interval over independent
seeds (the riders, the noise draws and, with ``clip_start: random``, where the clips sit in the
rides), for Table 1 (``uavcine evaluate --seeds N``) and the rule validation (``uavcine
validate-rules --seeds N``).

The interval is :func:`uavcine.experiments.governor_eval.t_interval`'s (the one ``uavcine govern
--seeds`` reports): one value per seed, mean +- t_{0.975, n-1} s / sqrt(n). A score undefined on
a seed (a precision with no predicted failure, a kappa with one class) is ``None`` in
``per_seed`` and left out of the interval (``seeds`` says how many counted).

Both take finished runs (one per seed) and are cheap; the runs are the callers'.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

from uavcine.experiments.evaluation import EvaluationConfig, EvaluationResult, failure_rates
from uavcine.experiments.governor_eval import t_interval
from uavcine.experiments.metrics import Confusion, table1_score

__all__ = [
    "INTERVAL",
    "MAX_SEEDS",
    "RULE_KEYS",
    "TABLE1_KEYS",
    "check_seeds",
    "interval_json",
    "rules_over_seeds",
    "seed_list",
    "table1_over_seeds",
    "table1_values",
    "with_seed",
]

#: What the intervals are, in the JSON.
INTERVAL = "95 % Student-t over seeds"
#: Table 1's scores per shot row, and the share of the row's frames whose ground truth fails.
TABLE1_KEYS = ("f1", "precision", "recall", "failure_rate")
#: The rule validation's scores per (tracker, sigma, shot, rule, q).
RULE_KEYS = ("kappa", "f1", "tracker_failure_rate")
#: The row that pools every shot type (Table 1's Mean row).
MEAN_ROW = "Mean"


#: The most seeds a ``--seeds`` option takes (each is a whole run).
MAX_SEEDS = 100


def check_seeds(seeds: int) -> int:
    """``--seeds``, checked: 1 .. :data:`MAX_SEEDS` (``ValueError`` naming the option)."""
    if not 1 <= seeds <= MAX_SEEDS:
        raise ValueError(f"--seeds must be in [1, {MAX_SEEDS}]: {seeds}")
    return seeds


def seed_list(seed: int, seeds: int) -> list[int]:
    """The seeds ``--seed`` .. ``--seed + --seeds - 1`` (``uavcine govern``'s meaning)."""
    return [seed + i for i in range(seeds)]


def with_seed(config: EvaluationConfig, seed: int, *, sweep: bool = True) -> EvaluationConfig:
    """``config`` with its seed replaced: everything drawn (riders, noise, random clip starts)
    is drawn again, the rest stays; ``sweep=False`` drops the noise sweep (Table 1's rows do
    not read it)."""
    out = replace(config, seed=seed)
    return out if sweep else replace(out, sigma_sweep=())


def _number(v: object) -> float:
    return math.nan if v is None else float(v)  # type: ignore[arg-type]


def interval_json(values: Sequence[float | None]) -> dict[str, object]:
    """``{mean, ci95, seeds, per_seed}`` of one score's values, one per seed (``None``:
    undefined on that seed; ``mean`` and ``ci95`` None when no seed defines it)."""
    x = [_number(v) for v in values]
    ci = t_interval(x)
    per_seed = [None if math.isnan(v) else round(v, 6) for v in x]
    if ci.n == 0:
        return {"mean": None, "ci95": None, "seeds": 0, "per_seed": per_seed}
    return {**ci.as_dict(), "per_seed": per_seed}


def _ground_truths(result: EvaluationResult) -> list[str]:
    """The ground truths a run scores its main q against: its own, and with a tracker's the
    geometric one beside it (on the same judged frames)."""
    q = result.config.sim.q_estimator
    main = next(g for (qq, g), cells in result.cells.items() if qq == q and cells is result.main)
    other = result.config.sim.ground_truth
    return [main] + ([other] if other != main and (q, other) in result.cells else [])


def table1_values(result: EvaluationResult) -> dict[str, dict[str, dict[str, float | None]]]:
    """``{ground truth: {shot row: {key: value}}}`` of one run: its main q's Table 1 rows (each
    shot type over the motions, and ``Mean``), the scores of :data:`TABLE1_KEYS` as Table 1
    reads them (:func:`uavcine.experiments.metrics.table1_score`: macro over the row's cells),
    in the run's positive class."""
    shots = result.config.shots
    q = result.config.sim.q_estimator
    out: dict[str, dict[str, dict[str, float | None]]] = {}
    for g in _ground_truths(result):
        cells = result.cells[(q, g)]
        doc = result.table(cells)
        rates: dict[str, float] = dict(failure_rates(cells, shots))
        total = sum(cells.values(), Confusion())
        n = total.tp + total.fp + total.tn + total.fn
        rates[MEAN_ROW] = (total.tp + total.fn) / n if n else 0.0  # the cells count failures
        rows: dict[str, Mapping[str, Any]] = {**doc["by_shot"], MEAN_ROW: doc["mean"]}  # type: ignore[dict-item]
        out[g] = {
            name: {
                **{k: table1_score(row, k) for k in TABLE1_KEYS[:3]},
                "failure_rate": rates[name],
            }
            for name, row in rows.items()
        }
    return out


def table1_over_seeds(
    results: Sequence[EvaluationResult], seeds: Sequence[int]
) -> dict[str, object]:
    """The ``over_seeds`` block of ``evaluate --seeds N``: per ground truth and shot row, each
    score of :data:`TABLE1_KEYS` as :func:`interval_json` over the runs (one per seed, in the
    order of ``seeds``)."""
    if len(results) != len(seeds) or not results:
        raise ValueError(f"one result per seed: {len(results)} results, {len(seeds)} seeds")
    values = [table1_values(r) for r in results]
    first = values[0]
    return {
        "seeds": list(seeds),
        "interval": INTERVAL,
        "ground_truths": {
            g: {
                row: {k: interval_json([v[g][row][k] for v in values]) for k in TABLE1_KEYS}
                for row in rows
            }
            for g, rows in first.items()
        },
    }


def rules_over_seeds(
    per_seed: Sequence[Sequence[Mapping[str, object]]], seeds: Sequence[int]
) -> dict[str, object]:
    """The ``over_seeds`` block of ``validate-rules --seeds N``: per (tracker, sigma, shot,
    rule, q), each score of :data:`RULE_KEYS` as :func:`interval_json` over the seeds.
    ``per_seed``: each seed's score rows
    (:meth:`uavcine.experiments.rule_validation.RuleScore.as_dict`), in the order of
    ``seeds``; a row missing on a seed counts as undefined there."""
    if len(per_seed) != len(seeds) or not per_seed:
        raise ValueError(f"one set of scores per seed: {len(per_seed)} sets, {len(seeds)} seeds")
    names = ("tracker", "sigma", "shot", "rule", "q")
    keyed = [{tuple(r[k] for k in names): r for r in rows} for rows in per_seed]
    order = list(dict.fromkeys(k for rows in keyed for k in rows))
    scores = []
    for key in order:
        rows = [k.get(key) for k in keyed]
        scores.append(
            {
                **dict(zip(names, key, strict=True)),
                **{
                    k: interval_json([None if r is None else r[k] for r in rows])  # type: ignore[misc]
                    for k in RULE_KEYS
                },
            }
        )
    return {"seeds": list(seeds), "interval": INTERVAL, "scores": scores}

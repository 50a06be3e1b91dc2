"""The reading map: Table 1's scores over every reading of the paper's protocol, against its rows.

The paper leaves the noise, the positive class and the reading of q_t (and of the ground truth)
open. :func:`run_reading_map` scores the rule per shot type over sigma x positive class x q reading
x ground truth, on the clips of :func:`uavcine.experiments.evaluation.run_evaluation` with the same
unit noise draws scaled by each sigma (common random numbers: the map's differences are not
noise), and measures each point's distance to the paper's Table 1 (:data:`PAPER_TABLE_1`): the
largest absolute difference over the three shot rows' F-measure, precision and recall
(:func:`distance`). The scores aggregate the motion types as the paper's Mean row does (the macro
average, ``*_macro`` of :func:`uavcine.experiments.metrics.summarize`); the pooled scores are in
the JSON beside.

The other choices (``--protocol``, ``--uav-noise``, ``--heading-window``, ``--fs``...) come from
the configuration, so one map is one protocol; ``uavcine evaluate --reading-map DIR`` writes it
(:mod:`uavcine.report.evaluation_figures` draws it).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import product

import numpy as np

from uavcine.experiments.evaluation import EvaluationConfig
from uavcine.experiments.metrics import Confusion, summarize
from uavcine.loop.params import GROUND_TRUTHS, POSITIVE_CLASSES, Q_ESTIMATORS, check
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import simulate_variants
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType

__all__ = [
    "DEFAULT_MAP_SIGMAS",
    "PAPER_TABLE_1",
    "ReadingMap",
    "distance",
    "run_reading_map",
]

#: The paper's Table 1: (F-measure, precision, recall) per shot type, and its Mean row.
PAPER_TABLE_1: dict[str, tuple[float, float, float]] = {
    "LS": (0.992, 0.991, 0.997),
    "MCU": (0.956, 0.923, 0.993),
    "CU": (0.926, 0.872, 0.990),
    "Mean": (0.960, 0.929, 0.994),
}
_SHOT_ROWS = ("LS", "MCU", "CU")

#: Noise levels of the map [m]: dense where the shot types start failing (0.1-0.3 m).
DEFAULT_MAP_SIGMAS: tuple[float, ...] = (
    0.05,
    0.08,
    0.1,
    0.11,
    0.12,
    0.14,
    0.16,
    0.2,
    0.25,
    0.3,
    0.4,
    0.5,
    0.75,
    1.0,
)

#: A reading: (positive class, q reading, ground truth).
Reading = tuple[str, str, str]
_METRICS = ("f1", "precision", "recall")


def distance(
    scores: dict[str, dict[str, float | int | None]], metrics: Sequence[str] = _METRICS
) -> float:
    """The largest |ours - paper's| over the shot rows of :data:`PAPER_TABLE_1` present in
    ``scores`` (shot -> {"f1", "precision", "recall"} or their ``_macro`` forms) and the
    ``metrics`` asked; +inf when a score is undefined.

    >>> distance({"LS": {"f1": 0.99, "precision": 0.99, "recall": 0.9}})
    0.097
    >>> distance({"LS": {"f1": 0.99, "precision": 0.99, "recall": 0.9}}, metrics=["f1"])
    0.002
    """
    worst = 0.0
    for shot in _SHOT_ROWS:
        paper = PAPER_TABLE_1[shot]
        if shot not in scores:
            continue
        for metric, ref in zip(_METRICS, paper, strict=True):
            if metric not in metrics:
                continue
            v = scores[shot].get(f"{metric}_macro", scores[shot].get(metric))
            if v is None:
                return float("inf")
            worst = max(worst, abs(float(v) - ref))
    return round(worst, 6)


def _finite(d: float) -> float | None:
    """A distance for the JSON: None where undefined (a score had no positive)."""
    return d if np.isfinite(d) else None


def _key(d: object) -> float:
    return float("inf") if d is None else float(d)  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class ReadingMap:
    """Confusion counts (positive = infeasible) per sigma, q reading, ground truth and cell.

    ``cells[(sigma, q, g)][(shot, motion)]``; :meth:`scores` turns them into per-shot scores for
    a positive class.
    """

    config: EvaluationConfig
    sigmas: tuple[float, ...]
    cells: dict[tuple[float, str, str], dict[tuple[ShotType, MotionType], Confusion]]

    def scores(self, sigma: float, reading: Reading) -> dict[str, dict[str, float | int | None]]:
        """Per shot type: pooled scores and the macro average over the motions, for
        ``reading`` = (positive class, q reading, ground truth) at ``sigma``."""
        positive, q, g = reading
        cells = self.cells[(sigma, q, g)]
        flip = positive == "feasible"
        return {
            s.value: summarize(
                cells[(s, m)].flipped() if flip else cells[(s, m)] for m in self.config.motions
            ).as_dict()
            for s in self.config.shots
        }

    def readings(self) -> list[Reading]:
        """Every (positive class, q reading, ground truth), in a fixed order."""
        return list(product(POSITIVE_CLASSES, Q_ESTIMATORS, GROUND_TRUTHS))

    def nearest(self, metrics: Sequence[str] = _METRICS) -> list[dict[str, object]]:
        """Per reading, the sigma closest to the paper's Table 1 (:func:`distance` over
        ``metrics``) and its distance, nearest reading first (ties: the order of
        :meth:`readings`); ``sigma_within_0.005`` the range of sigmas within 0.005 of it."""
        rows = []
        for r in self.readings():
            dists = [distance(self.scores(sig, r), metrics) for sig in self.sigmas]
            best = int(np.argmin(dists))
            within = [
                sig for sig, d in zip(self.sigmas, dists, strict=True) if d <= dists[best] + 0.005
            ]
            sig = self.sigmas[best]
            rows.append(
                {
                    "positive": r[0],
                    "q_estimator": r[1],
                    "ground_truth": r[2],
                    "sigma": sig,
                    "sigma_within_0.005": [min(within), max(within)],
                    "distance": _finite(dists[best]),
                    "scores": self.scores(sig, r),
                }
            )
        return sorted(rows, key=lambda row: _key(row["distance"]))

    def to_json(self) -> dict[str, object]:
        """The map as a JSON document: params, the paper's rows, the nearest readings and every
        point (``points``: one object per reading and sigma)."""
        points = []
        for r in self.readings():
            for sig in self.sigmas:
                sc = self.scores(sig, r)
                points.append(
                    {
                        "positive": r[0],
                        "q_estimator": r[1],
                        "ground_truth": r[2],
                        "sigma": sig,
                        "distance": _finite(distance(sc)),
                        "distance_f1": _finite(distance(sc, ["f1"])),
                        "by_shot": sc,
                    }
                )
        return {
            "params": self.config.params(),
            "sigmas": list(self.sigmas),
            "aggregation": "macro (mean over motion types, as the paper's Mean row)",
            "distance": "max |ours - paper| over F, P, R of the LS, MCU and CU rows "
            "(distance_f1, nearest_f1: over F alone)",
            "paper_table_1": {
                s: dict(zip(_METRICS, PAPER_TABLE_1[s], strict=True)) for s in _SHOT_ROWS
            },
            "nearest": self.nearest(),
            "nearest_f1": self.nearest(["f1"]),
            "points": points,
        }


def run_reading_map(
    config: EvaluationConfig,
    sigmas: Sequence[float] = DEFAULT_MAP_SIGMAS,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> ReadingMap:
    """Score every paper reading at every sigma on ``config``'s clips (module docstring).

    ``config.sim`` fixes the other choices (heading window, f_s, UAV noise, rule); its
    ``q_estimator``, ``ground_truth``, ``noise_sigma``, ``sigma_sweep`` and ``positive`` are the
    map's axes and are not used. Cost: one closed loop per sigma x motion x shot.
    """
    sigmas = tuple(float(check("noise_sigma", s, where="sigmas")) for s in sigmas)
    if not sigmas:
        raise ValueError("'sigmas': at least one noise level is needed")
    clips = config.clips()
    positions = np.stack([c.position for c in clips])
    z_target, z_uav, lag = config.noise(clips)
    readings = [(q, g) for q in Q_ESTIMATORS for g in GROUND_TRUTHS]
    cells: dict[tuple[float, str, str], dict[tuple[ShotType, MotionType], Confusion]] = {
        (sig, q, g): {} for sig in sigmas for q, g in readings
    }
    total = len(sigmas) * len(config.motions) * len(config.shots)
    done = 0
    for m in config.motions:
        motion = protocol_motion(m, config.duration_s)
        for s in config.shots:
            for sig in sigmas:
                out = simulate_variants(
                    positions,
                    positions + lag + sig * z_target,
                    sig * z_uav,
                    motion,
                    s.coverage,
                    config.sim,
                    readings,
                )
                for q, g in readings:
                    cells[(sig, q, g)][(s, m)] = Confusion.from_arrays(*out.labels[(q, g)])
                done += 1
                if progress:
                    progress(done, total)
    return ReadingMap(config, sigmas, cells)

"""The paper's evaluation (Section 5, Table 1) on real recorded tracks and synthetic cyclists.

:func:`run_evaluation` cuts target trajectories into clips, draws the sensor noise once per clip
(the same draws for every motion and shot type: common random numbers, so their differences are
not noise), runs the closed loop of :mod:`uavcine.loop.simulation` for every motion x shot type, and
scores the rule f_s <= f_max against the geometric ground truth. It also reports the other
readings of q_t and of the ground truth, and the scores over a range of noise levels, since the
numbers depend on the noise far more than on anything else.

With an estimator as ``q_estimator`` (``kf-cv``, ``kf-ca``, ``polyfit-N``: :func:`estimator_spec`)
the rule uses that estimator's q (:func:`uavcine.loop.loop_state.estimate_loop`, the UAV
placed as in the paper, so the ground truth is the readings' own), and the result
(:class:`EstimatorEvaluationResult`) also summarises its P(failure) per shot type.

Scores: every metrics object's ``precision``, ``recall`` and ``f1`` are those of its own counts;
the rows of several cells (``by_shot``, ``by_motion``, ``mean``) carry the paper's macro average
over their cells beside, as ``precision_macro``, ``recall_macro`` and ``f1_macro``
(:func:`uavcine.experiments.metrics.summarize`). ``positive`` picks the class they are about.

The protocol itself (motions, clips, noise draws and their seeds) is :mod:`uavcine.loop.protocol`;
the parameters' defaults and checks are :mod:`uavcine.loop.params`, the named protocols
(``--protocol paper``) :data:`uavcine.loop.protocol_presets.PROTOCOLS`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from uavcine.experiments.evaluation_config import (
    DEFAULT_MOTIONS,
    DEFAULT_SHOTS,
    DEFAULT_SIGMA_SWEEP,
    Draws,
    EvaluationConfig,
    estimator_spec,
)
from uavcine.experiments.metrics import Confusion, roc_auc, summarize
from uavcine.loop.judging import judge_state, shot_achieved_frames
from uavcine.loop.loop_state import LoopState, estimate_loop
from uavcine.loop.params import (
    GROUND_TRUTHS,
    Q_ESTIMATORS,
    is_filter,
)
from uavcine.loop.protocol import (
    protocol_motion,
)
from uavcine.loop.simulation import (
    EstimatorScores,
    Variants,
    clip_sample,
    simulate_shot_variants,
)
from uavcine.model.motions import Motion, MotionType
from uavcine.model.shots import ShotType
from uavcine.util.validation import FloatArray

__all__ = [
    "DEFAULT_MOTIONS",
    "DEFAULT_SHOTS",
    "DEFAULT_SIGMA_SWEEP",
    "Draws",
    "EstimatorEvaluationResult",
    "EvaluationConfig",
    "EvaluationResult",
    "estimator_spec",
    "failure_rates",
    "p_failure_summary",
    "run_evaluation",
]


@dataclass(frozen=True, slots=True)
class EvaluationResult:
    """Confusion counts per (shot, motion) cell for each reading, and the noise sweep.

    ``cells[(q_estimator, ground_truth)][(shot, motion)]`` and ``sweep[sigma][(shot, motion)]``
    (the sweep uses the configured readings). ``samples`` keeps one clip's per-frame results per
    motion type for the report. ``achieved[(shot, motion)]``: "shot missed" (the true coverage
    outside the shot's bin, :func:`uavcine.loop.judging.shot_achieved_frames`) against "tracker
    lost" (the main ground truth), as a :class:`Confusion` (tn: achieved and held).
    """

    config: EvaluationConfig
    clips: tuple[str, ...]
    frames: int
    cells: dict[tuple[str, str], dict[tuple[ShotType, MotionType], Confusion]]
    sweep: dict[float, dict[tuple[ShotType, MotionType], Confusion]]
    samples: dict[MotionType, dict[str, object]]
    achieved: dict[tuple[ShotType, MotionType], Confusion]

    @property
    def main(self) -> dict[tuple[ShotType, MotionType], Confusion]:
        sim = self.config.sim
        return self.cells[(sim.q_estimator, sim.ground_truth)]

    def table(
        self, cells: dict[tuple[ShotType, MotionType], Confusion] | None = None, flip: bool = False
    ) -> dict[str, object]:
        """by_shot, by_motion, by_shot_motion and mean scores, JSON-ready, for the configured
        positive class (``flip`` for the other one). Each object's precision, recall and f1
        are those of its counts; rows of several cells add the macro average over their cells
        (``*_macro``, the paper's Mean row)."""
        c = self.main if cells is None else cells
        if flip != (self.config.positive == "feasible"):  # the cells count infeasible frames
            c = {k: v.flipped() for k, v in c.items()}
        cfg = self.config

        def agg(keys: Sequence[tuple[ShotType, MotionType]]) -> dict[str, float | int | None]:
            return summarize(c[k] for k in keys).as_dict()

        return {
            "by_shot": {s.value: agg([(s, m) for m in cfg.motions]) for s in cfg.shots},
            "by_motion": {m.value: agg([(s, m) for s in cfg.shots]) for m in cfg.motions},
            "by_shot_motion": {
                f"{s.value}/{m.value}": c[(s, m)].scores().as_dict()
                for s in cfg.shots
                for m in cfg.motions
            },
            "mean": agg(list(c)),
        }

    def to_json(self) -> dict[str, object]:
        """The ``--json`` document (stable key order; no times or paths)."""
        main = self.table()
        variants = {
            f"{q}/{g}": {
                "by_shot": self.table(cells)["by_shot"],
                "mean": self.table(cells)["mean"],
            }
            for (q, g), cells in self.cells.items()
        }
        sweep = {
            f"{sigma:g}": {
                "by_shot": self.table(c)["by_shot"],
                "mean": self.table(c)["mean"],
                "failure_rate": failure_rates(c, self.config.shots),
            }
            for sigma, c in self.sweep.items()
        }
        other = "feasible" if self.config.positive == "infeasible" else "infeasible"
        return {
            "positive_class": self.config.positive,
            "params": self.config.params(),
            "clips": len(self.clips),
            "frames_per_cell": self.frames,
            **main,
            "failure_rate": failure_rates(self.main, self.config.shots),
            f"positive_{other}": self.table(flip=True),
            "variants": variants,
            "sigma_sweep": sweep,
            "shot_achieved": _achieved_json(self.achieved, self.config.shots),
        }


@dataclass(frozen=True, slots=True)
class EstimatorEvaluationResult(EvaluationResult):
    """:class:`EvaluationResult` of an estimator's q (``config.sim.q_estimator`` an estimator's
    name), with its P(failure) summarised.

    ``p_failure[shot]`` and ``p_failure["all"]``: :func:`p_failure_summary` of the decisions
    pooled over the motion types (and shot types), at ``config.noise_sigma``.
    """

    p_failure: dict[str, dict[str, float | int | None]]

    def to_json(self) -> dict[str, object]:
        """The :class:`EvaluationResult` document with a ``p_failure`` block (``by_shot``,
        ``all``)."""
        doc = EvaluationResult.to_json(self)
        shots = [s.value for s in self.config.shots]
        doc["p_failure"] = {
            "by_shot": {s: self.p_failure[s] for s in shots},
            "all": self.p_failure["all"],
        }
        return doc


def p_failure_summary(p_fail: np.ndarray, failure: np.ndarray) -> dict[str, float | int | None]:
    """Calibration and ranking of P(failure) ``p_fail`` against the failures ``failure`` (same
    shape): ``frames``, ``mean_p_failure`` (mean predicted), ``failure_rate`` (observed),
    ``brier`` (mean (p - y)^2) and ``roc_auc`` (tie-aware; None without both classes).

    >>> p_failure_summary(np.array([0.9, 0.2, 0.6, 0.1]), np.array([True, False, True, False]))
    {'frames': 4, 'mean_p_failure': 0.45, 'failure_rate': 0.5, 'brier': 0.055, 'roc_auc': 1.0}
    """
    p = np.asarray(p_fail, dtype=np.float64).ravel()
    y = np.asarray(failure, dtype=bool).ravel()
    if not p.size:
        return dict.fromkeys(("mean_p_failure", "failure_rate", "brier", "roc_auc"), None) | {
            "frames": 0
        }
    auc = roc_auc(p, y)
    return {
        "frames": int(p.size),
        "mean_p_failure": round(float(p.mean()), 6),
        "failure_rate": round(float(y.mean()), 6),
        "brier": round(float(np.mean((p - y) ** 2)), 6),
        "roc_auc": None if auc is None else round(auc, 6),
    }


def _achieved_json(
    cells: dict[tuple[ShotType, MotionType], Confusion], shots: Sequence[ShotType]
) -> dict[str, dict[str, float | int]]:
    """Per shot type (pooled over the motions) and ``all``: the fractions of frames whose shot
    was achieved, whose tracker held, and both (:attr:`EvaluationResult.achieved`)."""

    def row(total: Confusion) -> dict[str, float | int]:
        n = total.tp + total.fp + total.tn + total.fn
        rate = (lambda k: round(k / n, 6)) if n else (lambda k: 0.0)
        return {
            "frames": n,
            "achieved": rate(total.tn + total.fn),
            "held": rate(total.tn + total.fp),
            "achieved_and_held": rate(total.tn),
        }

    out = {
        s.value: row(sum((c for (x, _), c in cells.items() if x is s), Confusion())) for s in shots
    }
    out["all"] = row(sum(cells.values(), Confusion()))
    return out


def failure_rates(
    cells: dict[tuple[ShotType, MotionType], Confusion], shots: Sequence[ShotType]
) -> dict[str, float]:
    """Fraction of frames with a ground-truth tracking failure, per shot type."""
    out = {}
    for s in shots:
        total = sum((c for (ss, _), c in cells.items() if ss is s), Confusion())
        n = total.tp + total.fp + total.tn + total.fn
        out[s.value] = round((total.tp + total.fn) / n, 6) if n else 0.0
    return out


def run_evaluation(
    config: EvaluationConfig,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> EvaluationResult:
    """Run the whole protocol: the clips through the closed loop, the rule scored against the
    ground truth per motion x shot cell, the readings of q_t and the noise sweep (Table 1).

    Parameters
    ----------
    config : EvaluationConfig
        The grid, the target motion and the noise.
    progress : callable, optional
        Called as ``progress(done, total)`` after each simulated cell.

    Returns
    -------
    EvaluationResult
        An :class:`EstimatorEvaluationResult` when ``config.sim.q_estimator`` is an estimator.
    """
    clips = config.clips()
    positions = np.stack([c.position for c in clips])
    noise = config.noise(clips)
    readings = [(q, g) for q in Q_ESTIMATORS for g in GROUND_TRUTHS]
    main = (config.sim.q_estimator, config.sim.ground_truth)
    filtered = is_filter(main[0])
    cells: dict[tuple[str, str], dict[tuple[ShotType, MotionType], Confusion]] = {
        r: {} for r in (readings if not filtered else [*readings, main])
    }
    sweep: dict[float, dict[tuple[ShotType, MotionType], Confusion]] = {
        s: {} for s in config.sigma_sweep
    }
    samples: dict[MotionType, dict[str, object]] = {}
    achieved: dict[tuple[ShotType, MotionType], Confusion] = {}
    p_fail: dict[str, list[np.ndarray]] = {}
    failures: dict[str, list[np.ndarray]] = {}
    total = len(config.motions) * len(config.shots) * (1 + len(config.sigma_sweep))
    done = 0

    def tick() -> None:
        nonlocal done
        done += 1
        if progress:
            progress(done, total)

    coverages = [s.coverage for s in config.shots]
    for m in config.motions:
        motion = protocol_motion(m, config.duration_s)
        # One loop per motion and noise level: the shots are judged on it (the pose, the
        # UAV's flight and the estimator do not depend on the shot).
        draws = config.at_level(positions, noise)
        outs = simulate_shot_variants(
            positions, draws.measured, draws.uav_errors, motion, coverages, config.sim, readings
        )
        state = None
        if filtered:
            state = _estimator_state(config, positions, draws, motion)
        swept: dict[float, LoopState | list[Variants]] = {}
        for sw in config.sigma_sweep:
            at = config.at_level(positions, noise, sw)
            swept[sw] = (
                _estimator_state(config, positions, at, motion)
                if filtered
                else simulate_shot_variants(
                    positions, at.measured, at.uav_errors, motion, coverages, config.sim, [main]
                )
            )
        for k, s in enumerate(config.shots):
            out = outs[k]
            for r in readings:
                pred, fail = out.labels[r]
                cells[r][(s, m)] = Confusion.from_arrays(pred, fail)
            if state is not None:
                est = EstimatorScores.of(judge_state(state, s.coverage))
                cells[main][(s, m)] = Confusion.from_arrays(
                    est.result.predicted_failure, est.result.failure
                )
                p_fail.setdefault(s.value, []).append(est.p_fail)
                failures.setdefault(s.value, []).append(est.result.failure)
                if s is config.shots[-1]:
                    samples[m] = clip_sample(est.result, 0, positions[:, 3:])
                judged = est.result
            else:
                judged = out.result(main)
                if s is config.shots[-1]:
                    samples[m] = out.sample(0, main)
            hit = shot_achieved_frames(judged, positions[:, 3:], s.coverage, config.sim)
            achieved[(s, m)] = Confusion.from_arrays(~hit, judged.failure)
            tick()
            for sw, run in swept.items():
                if isinstance(run, LoopState):
                    j = judge_state(run, s.coverage)
                    sweep[sw][(s, m)] = Confusion.from_arrays(j.predicted_failure, j.failure)
                else:
                    pred_sw, fail_sw = run[k].labels[main]
                    sweep[sw][(s, m)] = Confusion.from_arrays(pred_sw, fail_sw)
                tick()
    frames = int(positions.shape[0] * (positions.shape[1] - 3))
    names = tuple(c.name for c in clips)
    if not filtered:
        return EvaluationResult(config, names, frames, cells, sweep, samples, achieved)
    summary = {
        k: p_failure_summary(np.concatenate(p_fail[k]), np.concatenate(failures[k])) for k in p_fail
    }
    summary["all"] = p_failure_summary(
        np.concatenate([a.ravel() for v in p_fail.values() for a in v]),
        np.concatenate([a.ravel() for v in failures.values() for a in v]),
    )
    return EstimatorEvaluationResult(
        config, names, frames, cells, sweep, samples, achieved, summary
    )


def _estimator_state(
    config: EvaluationConfig, true: FloatArray, draws: Draws, motion: Motion
) -> LoopState:
    """The closed loop with the configured estimator, placed as in the paper (ULM), assuming
    the draws' sigmas, or knowing their receivers (:class:`Draws`): one estimator pass, judged
    for each shot by :func:`uavcine.loop.judging.judge_state`."""
    name = config.sim.q_estimator
    return estimate_loop(
        true,
        draws.measured,
        draws.uav_errors,
        motion,
        config.sim,
        {name: estimator_spec(name)},
        sigma=draws.sigma,
        uav_sigma=draws.uav_sigma,
        receivers=draws.receivers,
    )[name]

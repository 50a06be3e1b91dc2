"""Is P(failure) calibrated under real receivers? The kf-cv P(failure) of the tools' rule (the
tracker-aware rule with KCF's reach) under the correlated receiver presets, before and after the
receiver-aware filter, against the geometric ground truth and against a real KCF tracker.

For each receiver pair (drone, subject) of :data:`DEFAULT_PAIRS` the closed loop runs on the
protocol's clips with the receivers' errors (:meth:`uavcine.experiments.evaluation.
EvaluationConfig.noise`), and P(failure) is computed twice on the same frames:

* ``before``: the per-frame Kalman filter assuming white noise of the receiver's stationary
  sigma (what ``evaluate --drone-receiver ... --q-estimator kf-cv`` did before this change);
* ``after``: the receiver-aware filter and the box-conditioned Gaussian
  (:func:`uavcine.loop.loop_state.receiver_estimate`,
  :func:`uavcine.loop.judging.conditioned_failure_probability`).

The expected calibration error (ECE) is sum_k (n_k / n) |mean P_k - failure rate_k| over 10
equal-width bins of P; its 95 % interval is a percentile bootstrap over clips (a clip's frames
share its slowly varying receiver error, so frames are not independent draws).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from uavcine.estimation.estimators import ESTIMATORS
from uavcine.experiments import rule_validation as rv
from uavcine.experiments.evaluation import EvaluationConfig
from uavcine.experiments.reliability import Reliability, reliability
from uavcine.loop.config import SimulationConfig
from uavcine.loop.judging import judge_state
from uavcine.loop.loop_state import estimate_loop
from uavcine.loop.protocol import protocol_motion
from uavcine.model.feasibility import radius_model
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.sources.sensors import RECEIVERS, ReceiverPair
from uavcine.util.validation import FloatArray

__all__ = [
    "DEFAULT_PAIRS",
    "MODELS",
    "Calibration",
    "calibration",
    "ece",
    "geometric_samples",
    "tools_config",
    "tracker_samples",
]

#: (drone, subject) receivers measured: both px4-fit, a px4-fit drone filming a phone, both RTK.
DEFAULT_PAIRS: tuple[tuple[str, str], ...] = (
    ("px4-fit", "px4-fit"),
    ("px4-fit", "phone"),
    ("rtk", "rtk"),
)
#: The two ways of computing P(failure) (module docstring).
MODELS: tuple[str, ...] = ("before", "after")
_BINS = 10


def ece(p: FloatArray, y: np.ndarray, *, bins: int = _BINS) -> float:
    """Expected calibration error of probabilities ``p`` for outcomes ``y`` (same shape): the
    frame-weighted mean |mean P - observed rate| over ``bins`` equal-width bins of [0, 1].

    >>> ece(np.array([0.1, 0.1, 0.9, 0.9]), np.array([0, 0, 1, 1]))
    0.1
    """
    pa = np.asarray(p, dtype=np.float64).ravel()
    ya = np.asarray(y, dtype=np.float64).ravel()
    idx = np.minimum((pa * bins).astype(np.int64), bins - 1)
    gap = np.bincount(idx, pa - ya, minlength=bins)  # sum (P - y) per bin
    return round(float(np.sum(np.abs(gap)) / pa.size), 12)


@dataclass(frozen=True, slots=True)
class Calibration:
    """One (receivers, model, ground truth)'s calibration.

    Attributes
    ----------
    reliability : Reliability
        The reliability diagram's numbers (10 equal-width bins).
    ece : float
        Expected calibration error.
    ece_low, ece_high : float
        Its 95 % percentile-bootstrap interval over clips.
    clips : int
        Independent clips resampled.
    model_rate : float or None
        Against a tracker: the geometric ground truth's failure rate on the same frames (the
        rule's model of the tracker, which P(failure) is calibrated to).
    """

    reliability: Reliability
    ece: float
    ece_low: float
    ece_high: float
    clips: int
    model_rate: float | None = None

    def to_json(self) -> dict[str, Any]:
        rate = {} if self.model_rate is None else {"model_rate": round(self.model_rate, 6)}
        return {
            "ece": round(self.ece, 6),
            "ece_95": [round(self.ece_low, 6), round(self.ece_high, 6)],
            "clips": self.clips,
            **rate,
            **self.reliability.to_json(),
        }


def calibration(
    p: FloatArray,
    y: np.ndarray,
    clip: np.ndarray,
    model: np.ndarray | None = None,
    *,
    boot: int = 400,
    seed: int = 0,
) -> Calibration:
    """:class:`Calibration` of frames' probabilities ``p``, outcomes ``y`` and clip indices
    ``clip`` (1-D, same length; ``model`` the geometric failures of those frames, against a
    tracker): the bootstrap draws whole clips with replacement."""
    ids, inverse = np.unique(clip, return_inverse=True)
    k = ids.size
    rng = np.random.default_rng(seed)
    order = np.argsort(inverse, kind="stable")
    starts = np.searchsorted(inverse[order], np.arange(k + 1))
    frames = [order[starts[i] : starts[i + 1]] for i in range(k)]
    draws = []
    for _ in range(boot):
        pick = np.concatenate([frames[i] for i in rng.integers(0, k, size=k)])
        draws.append(ece(p[pick], y[pick]))
    low, high = np.percentile(draws, [2.5, 97.5])
    rate = None if model is None else float(np.mean(model))
    return Calibration(reliability(p, y, bins=_BINS), ece(p, y), float(low), float(high), k, rate)


def tools_config(
    drone: str, subject: str, *, synthetic: int = 6, duration_s: float = 20.0, seed: int = 0
) -> EvaluationConfig:
    """The geometric run's configuration: ``synthetic`` cyclists, the tools' rule (tracker-aware,
    KCF's reach) and kf-cv, teleporting UAV (P(failure) is decided for the commanded pose),
    the two receivers, no sweep."""
    sim = SimulationConfig.from_params(
        {"rule": "tracker", "tracker": "kcf", "q_estimator": "kf-cv", "dynamics": "teleport"}
    )
    return EvaluationConfig(
        synthetic=synthetic,
        duration_s=duration_s,
        seed=seed,
        sigma_sweep=(),
        sim=sim,
        drone_receiver=drone,
        subject_receiver=subject,
    )


#: Per model: (P, failure, clip index), and against a tracker the geometric failure, 1-D each.
Samples = dict[str, tuple[np.ndarray, ...]]


def _probabilities(
    config: EvaluationConfig,
    positions: FloatArray,
    measured: FloatArray,
    uav_errors: FloatArray,
    motion: MotionType,
    shot: ShotType,
    assumed: tuple[FloatArray | float, FloatArray | float],
) -> dict[str, tuple[FloatArray, np.ndarray]]:
    """Per model, (P(failure), geometric failure) (C, M) of one cell; ``assumed`` the
    (subject, UAV) sigmas of the white-noise filter (:class:`~uavcine.experiments.
    evaluation.Draws`)."""
    if config.drone_receiver is None or config.subject_receiver is None:
        raise ValueError("the calibration under receivers needs both receivers")
    pair = ReceiverPair(
        subject=RECEIVERS[config.subject_receiver], drone=RECEIVERS[config.drone_receiver]
    )
    out = {}
    for model in MODELS:
        state = estimate_loop(
            positions,
            measured,
            uav_errors,
            protocol_motion(motion, config.duration_s),
            config.sim,
            {"kf-cv": ESTIMATORS["kf-cv"]},
            sigma=assumed[0],
            uav_sigma=assumed[1],
            receivers=pair if model == "after" else None,
        )["kf-cv"]
        j = judge_state(state, shot.coverage)
        out[model] = (j.p_fail, j.failure)
    return out


def geometric_samples(config: EvaluationConfig) -> Samples:
    """(P, failure, clip index) pooled over the motions and shots, per model, against the
    geometric ground truth."""
    clips = config.clips()
    positions = np.stack([c.position for c in clips])
    draws = config.at_level(positions, config.noise(clips))
    acc: dict[str, list[tuple[np.ndarray, ...]]] = {m: [] for m in MODELS}
    for motion in config.motions:
        for shot in config.shots:
            cell = _probabilities(
                config,
                positions,
                draws.measured,
                draws.uav_errors,
                motion,
                shot,
                (draws.sigma, draws.uav_sigma),
            )
            for model, (p, y) in cell.items():
                ids = np.broadcast_to(np.arange(p.shape[0])[:, None], p.shape)
                acc[model].append((p.ravel(), y.ravel(), ids.ravel()))
    return {m: tuple(np.concatenate(x) for x in zip(*v, strict=True)) for m, v in acc.items()}


def tracker_samples(
    config: EvaluationConfig,
    *,
    tracker: str = "kcf",
    workers: int = 1,
    cache: Any = None,
    progress: Callable[[int], None] | None = None,
) -> Samples:
    """(P, tracker failure, clip index, geometric failure) on the frames the tracker's run
    judges, per model:
    ``config`` is a :func:`uavcine.experiments.rule_validation.validation_config` with
    receivers; the tracker films the closed loop's rendered views (OpenCV, minutes)."""
    cells = rv.cell_inputs(config, tracker, ())
    truth = rv.track_ground_truth(config, cells, cache=cache, workers=workers, progress=progress)
    # The tools' rule on the loop the tracker filmed (the geometry does not depend on it).
    sim = replace(config.sim, rule="tracker", q_estimator="kf-cv", r_max=radius_model(tracker))
    tools = replace(config, sim=sim)
    acc: dict[str, list[tuple[np.ndarray, ...]]] = {m: [] for m in MODELS}
    for cell, t in zip(cells, truth, strict=True):
        failure, judged = t.failure, t.judged
        probs = _probabilities(
            tools,
            cell.true_positions,
            cell.measured_positions,
            cell.uav_errors,
            cell.motion,
            cell.shot,
            cell.assumed or (cell.sigma, cell.sigma),
        )
        ids = np.broadcast_to(np.arange(failure.shape[0])[:, None], failure.shape)
        for model, (p, geometric) in probs.items():
            acc[model].append((p[judged], failure[judged], ids[judged], geometric[judged]))
    return {m: tuple(np.concatenate(x) for x in zip(*v, strict=True)) for m, v in acc.items()}


def pairs_json(
    runs: dict[tuple[str, str], dict[str, dict[str, Calibration]]],
) -> list[dict[str, Any]]:
    """JSON rows: one per (drone, subject), ``{truth: {model: calibration}}``."""
    return [
        {
            "drone_receiver": d,
            "subject_receiver": s,
            **{g: {m: c.to_json() for m, c in by.items()} for g, by in truths.items()},
        }
        for (d, s), truths in runs.items()
    ]


def run(
    pairs: Sequence[tuple[str, str]] = DEFAULT_PAIRS,
    *,
    tracker: bool = True,
    synthetic: int = 6,
    duration_s: float = 20.0,
    seed: int = 0,
    workers: int = 1,
    cache: Any = None,
) -> dict[tuple[str, str], dict[str, dict[str, Calibration]]]:
    """Every pair's calibration, ``[pair][truth][model]``, truth ``geometric`` (and
    ``tracker``: KCF on the validation clips)."""
    out: dict[tuple[str, str], dict[str, dict[str, Calibration]]] = {}
    for drone, subject in pairs:
        cfg = tools_config(drone, subject, synthetic=synthetic, duration_s=duration_s, seed=seed)
        truths = {"geometric": geometric_samples(cfg)}
        if tracker:
            vcfg = rv.validation_config(seed, drone_receiver=drone, subject_receiver=subject)
            truths["tracker"] = tracker_samples(vcfg, workers=workers, cache=cache)
        out[(drone, subject)] = {
            g: {m: calibration(*s[m], seed=seed) for m in MODELS} for g, s in truths.items()
        }
    return out

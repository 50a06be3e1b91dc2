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
(``--protocol paper``) :data:`uavcine.loop.params.PROTOCOLS`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from uavcine.estimation.estimators import ESTIMATORS, EstimatorSpec
from uavcine.experiments.metrics import Confusion, roc_auc, summarize
from uavcine.loop.config import SERVO_PARAMS
from uavcine.loop.judging import judge_state
from uavcine.loop.loop_state import LoopState, estimate_loop
from uavcine.loop.params import (
    GROUND_TRUTHS,
    PARAMS,
    PROTOCOLS,
    Q_ESTIMATORS,
    check,
    default,
    is_filter,
)
from uavcine.loop.protocol import Clip, cut_clips, protocol_motion, unit_noise
from uavcine.loop.simulation import (
    EstimatorScores,
    SimulationConfig,
    Variants,
    clip_sample,
    simulate_shot_variants,
)
from uavcine.model.motions import Motion, MotionType
from uavcine.model.shots import ShotType
from uavcine.model.tracker_models import TrackerModel
from uavcine.util.validation import FloatArray

__all__ = [
    "DEFAULT_MOTIONS",
    "DEFAULT_SHOTS",
    "DEFAULT_SIGMA_SWEEP",
    "EstimatorEvaluationResult",
    "EvaluationConfig",
    "EvaluationResult",
    "estimator_spec",
    "p_failure_summary",
    "run_evaluation",
]

DEFAULT_SHOTS: tuple[ShotType, ...] = (ShotType.LS, ShotType.MCU, ShotType.CU)
DEFAULT_MOTIONS: tuple[MotionType, ...] = tuple(MotionType)

DEFAULT_SIGMA_SWEEP: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.5, 1.0)


@dataclass(frozen=True, slots=True)
class EvaluationConfig:
    """What ``uavcine evaluate`` runs. Defaults are the paper's protocol (see docs/evaluation.md).

    Attributes
    ----------
    motions, shots : tuples
        The grid of motion and shot types.
    tracks : tuple of Path
        Recorded track files; each contributes up to ``clips_per_track`` clips (0 = every clip).
    synthetic : int
        Number of synthetic cyclists (seeds ``seed``, ``seed + 1``, ...), one clip each.
    duration_s : float
        Clip length [s].
    clip_start : {"first", "random"}
        Where a track's clips start (:func:`uavcine.loop.protocol.cut_clips`): ``first``, or
        ``random`` (seeded by ``seed``).
    seed : int
        Seed of the noise draws and of the synthetic cyclists.
    noise_sigma : float
        Per-axis sigma of the target's and the UAV's position noise [m].
    noise_model : {"white", "gnss"}
        White noise, or a Gauss-Markov receiver (:class:`uavcine.sources.sensors.GaussMarkovGNSS`,
        10 Hz fixes held to the frames) scaled so that its horizontal per-axis sigma is
        ``noise_sigma``.
    sim : SimulationConfig
        Frame rate, camera, target radius, R_max and the default readings.
    sigma_sweep : tuple of float
        Noise levels of the sweep table (empty to skip).
    positive : {"infeasible", "feasible"}
        The positive class of the scores.
    protocol : str
        The named protocol (:data:`uavcine.loop.params.PROTOCOLS`) the values were resolved
        from; recorded in :meth:`params`.
    """

    motions: tuple[MotionType, ...] = DEFAULT_MOTIONS
    shots: tuple[ShotType, ...] = DEFAULT_SHOTS
    tracks: tuple[Path, ...] = ()
    synthetic: int = default("synthetic")
    duration_s: float = default("duration_s")
    clips_per_track: int = default("clips_per_track")
    clip_start: str = default("clip_start")
    seed: int = default("seed")
    noise_sigma: float = default("noise_sigma")
    noise_model: str = default("noise_model")
    max_gap_s: float = default("max_gap_s")
    sim: SimulationConfig = field(default_factory=SimulationConfig)
    sigma_sweep: tuple[float, ...] = DEFAULT_SIGMA_SWEEP
    positive: str = default("positive")
    protocol: str = "uavcine"

    def __post_init__(self) -> None:
        names = ("synthetic", "duration_s", "clips_per_track", "seed", "noise_sigma", "max_gap_s")
        for name in names:
            object.__setattr__(self, name, check(name, getattr(self, name)))
        check("noise_model", self.noise_model)
        check("clip_start", self.clip_start)
        check("positive", self.positive)
        if self.protocol not in PROTOCOLS:
            raise ValueError(f"unknown protocol {self.protocol!r} ({', '.join(PROTOCOLS)})")
        for s in self.sigma_sweep:
            check("noise_sigma", s, where="sigma_sweep")
        if not self.motions or not self.shots:
            raise ValueError("at least one motion and one shot type are needed")
        if not self.tracks and not self.synthetic:
            raise ValueError("no target motion: give a track or a number of synthetic cyclists")

    def clips(self) -> list[Clip]:
        """The run's clips (:func:`uavcine.loop.protocol.cut_clips`)."""
        return cut_clips(
            self.tracks,
            fps=self.sim.fps,
            duration_s=self.duration_s,
            clips_per_track=self.clips_per_track,
            synthetic=self.synthetic,
            seed=self.seed,
            max_gap_s=self.max_gap_s,
            clip_start=self.clip_start,
        )

    def noise(self, clips: Sequence[Clip]) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Unit noise draws of ``clips`` (:func:`uavcine.loop.protocol.unit_noise`)."""
        return unit_noise(clips, fps=self.sim.fps, noise_model=self.noise_model, seed=self.seed)

    def params(self) -> dict[str, object]:
        """The run's parameters, JSON-ready (file names, not paths, so outputs do not depend on
        where the project is checked out)."""
        sim = self.sim
        r_max = sim.r_max
        # Every protocol parameter the loop has (the rule's choices too), resolved.
        loop_params = {
            f.name: getattr(sim, f.name)
            for f in fields(sim)
            if f.name in PARAMS and f.name not in ("fps", "target_radius")
        }
        if sim.aim == "gnss":  # recorded where not the default: the default outputs as they were
            for name in ("aim", *SERVO_PARAMS):
                del loop_params[name]
        estimator = (
            {"estimator_spec": estimator_spec(sim.q_estimator).params()}
            if is_filter(sim.q_estimator)
            else {}
        )
        return {
            "protocol": self.protocol,
            "positive": self.positive,
            "motions": [m.value for m in self.motions],
            "shots": [s.value for s in self.shots],
            "tracks": [p.name for p in self.tracks],
            "synthetic": self.synthetic,
            "duration_s": self.duration_s,
            "clips_per_track": self.clips_per_track,
            # Recorded where not the default, so that the default outputs stay as they were.
            **({"clip_start": self.clip_start} if self.clip_start != "first" else {}),
            "max_gap_s": self.max_gap_s,
            "seed": self.seed,
            "fps": sim.fps,
            "noise_sigma_m": self.noise_sigma,
            "noise_model": self.noise_model,
            "target_radius_m": sim.target_radius,
            "camera": sim.camera.name,
            "r_max": _r_max_json(r_max),
            "tracker": r_max.name if isinstance(r_max, TrackerModel) else "paper",
            "coverage": {s.value: s.coverage for s in self.shots},
            **loop_params,
            "fs": "exact" if sim.exact_focal else "eq14",
            **estimator,
        }


@dataclass(frozen=True, slots=True)
class EvaluationResult:
    """Confusion counts per (shot, motion) cell for each reading, and the noise sweep.

    ``cells[(q_estimator, ground_truth)][(shot, motion)]`` and ``sweep[sigma][(shot, motion)]``
    (the sweep uses the configured readings). ``samples`` keeps one clip's per-frame results per
    motion type for the report.
    """

    config: EvaluationConfig
    clips: tuple[str, ...]
    frames: int
    cells: dict[tuple[str, str], dict[tuple[ShotType, MotionType], Confusion]]
    sweep: dict[float, dict[tuple[ShotType, MotionType], Confusion]]
    samples: dict[MotionType, dict[str, object]]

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
                "failure_rate": _failure_rates(c, self.config.shots),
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
            "failure_rate": _failure_rates(self.main, self.config.shots),
            f"positive_{other}": self.table(flip=True),
            "variants": variants,
            "sigma_sweep": sweep,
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


def _r_max_json(r_max: object) -> dict[str, object]:
    """The radius model's fields, JSON-ready (an unbounded cap or border gain is null)."""
    out: dict[str, object] = {"policy": type(r_max).__name__}
    for f in fields(r_max):  # type: ignore[arg-type]
        if f.name in ("ci", "source"):  # provenance, in the shipped presets' file
            continue
        v = getattr(r_max, f.name)
        out[f.name] = None if isinstance(v, float) and not math.isfinite(v) else v
    return out


def estimator_spec(name: str) -> EstimatorSpec:
    """The estimator a ``q_estimator`` names: :data:`~uavcine.estimation.estimators.ESTIMATORS`,
    or ``polyfit-N`` (a quadratic over the last N positions).

    >>> estimator_spec("polyfit-7").window, estimator_spec("kf-cv").kind
    (7, 'kalman-cv')
    """
    if name in ESTIMATORS and name != "paper":
        return ESTIMATORS[name]
    if name.startswith("polyfit-") and is_filter(name):
        return EstimatorSpec("polyfit", window=int(name.removeprefix("polyfit-")))
    raise ValueError(f"not an estimator: {name!r}")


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


def _failure_rates(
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
    z_target, z_uav, lag = config.noise(clips)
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
    p_fail: dict[str, list[np.ndarray]] = {}
    failures: dict[str, list[np.ndarray]] = {}
    total = len(config.motions) * len(config.shots) * (1 + len(config.sigma_sweep))
    done = 0
    sigma = config.noise_sigma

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
        measured = positions + lag + sigma * z_target
        outs = simulate_shot_variants(
            positions, measured, sigma * z_uav, motion, coverages, config.sim, readings
        )
        state = None
        if filtered:
            state = _estimator_state(config, positions, measured, sigma * z_uav, motion, sigma)
        swept: dict[float, LoopState | list[Variants]] = {}
        for sw in config.sigma_sweep:
            measured_sw = positions + lag + sw * z_target
            swept[sw] = (
                _estimator_state(config, positions, measured_sw, sw * z_uav, motion, sw)
                if filtered
                else simulate_shot_variants(
                    positions, measured_sw, sw * z_uav, motion, coverages, config.sim, [main]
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
            elif s is config.shots[-1]:
                samples[m] = out.sample(0, main)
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
        return EvaluationResult(config, names, frames, cells, sweep, samples)
    summary = {
        k: p_failure_summary(np.concatenate(p_fail[k]), np.concatenate(failures[k])) for k in p_fail
    }
    summary["all"] = p_failure_summary(
        np.concatenate([a.ravel() for v in p_fail.values() for a in v]),
        np.concatenate([a.ravel() for v in failures.values() for a in v]),
    )
    return EstimatorEvaluationResult(config, names, frames, cells, sweep, samples, summary)


def _estimator_state(
    config: EvaluationConfig,
    true: FloatArray,
    measured: FloatArray,
    uav_errors: FloatArray,
    motion: Motion,
    sigma: float,
) -> LoopState:
    """The closed loop with the configured estimator, placed as in the paper (ULM), assuming
    the run's sigma for the target (and for the UAV when its error moves the camera): one
    estimator pass, judged for each shot by :func:`uavcine.loop.judging.judge_state`."""
    name = config.sim.q_estimator
    return estimate_loop(
        true,
        measured,
        uav_errors,
        motion,
        config.sim,
        {name: estimator_spec(name)},
        sigma=sigma,
        uav_sigma=0.0 if config.sim.uav_noise == "rule" else sigma,
    )[name]

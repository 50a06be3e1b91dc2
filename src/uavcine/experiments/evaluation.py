"""The paper's evaluation (Section 5, Table 1) on real recorded tracks and synthetic cyclists.

:func:`run_evaluation` cuts target trajectories into clips, draws the sensor noise once per clip
(the same draws for every motion and shot type: common random numbers, so their differences are
not noise), runs the closed loop of :mod:`uavcine.loop.simulation` for every motion x shot type, and
scores the rule f_s <= f_max against the geometric ground truth. It also reports the other
readings of q_t and of the ground truth, and the scores over a range of noise levels, since the
numbers depend on the noise far more than on anything else.

The protocol itself (motions, clips, noise draws and their seeds) is :mod:`uavcine.loop.protocol`;
the parameters' defaults and checks are :mod:`uavcine.loop.params`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from uavcine.experiments.metrics import Confusion, aggregate
from uavcine.loop.params import GROUND_TRUTHS, Q_ESTIMATORS, check, default
from uavcine.loop.protocol import Clip, cut_clips, protocol_motion, unit_noise
from uavcine.loop.simulation import SimulationConfig, simulate_variants
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.util.validation import FloatArray

__all__ = [
    "DEFAULT_MOTIONS",
    "DEFAULT_SHOTS",
    "DEFAULT_SIGMA_SWEEP",
    "EvaluationConfig",
    "EvaluationResult",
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
    """

    motions: tuple[MotionType, ...] = DEFAULT_MOTIONS
    shots: tuple[ShotType, ...] = DEFAULT_SHOTS
    tracks: tuple[Path, ...] = ()
    synthetic: int = default("synthetic")
    duration_s: float = default("duration_s")
    clips_per_track: int = default("clips_per_track")
    seed: int = default("seed")
    noise_sigma: float = default("noise_sigma")
    noise_model: str = default("noise_model")
    max_gap_s: float = default("max_gap_s")
    sim: SimulationConfig = field(default_factory=SimulationConfig)
    sigma_sweep: tuple[float, ...] = DEFAULT_SIGMA_SWEEP

    def __post_init__(self) -> None:
        names = ("synthetic", "duration_s", "clips_per_track", "seed", "noise_sigma", "max_gap_s")
        for name in names:
            object.__setattr__(self, name, check(name, getattr(self, name)))
        check("noise_model", self.noise_model)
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
        )

    def noise(self, clips: Sequence[Clip]) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Unit noise draws of ``clips`` (:func:`uavcine.loop.protocol.unit_noise`)."""
        return unit_noise(clips, fps=self.sim.fps, noise_model=self.noise_model, seed=self.seed)

    def params(self) -> dict[str, object]:
        """The run's parameters, JSON-ready (file names, not paths, so outputs do not depend on
        where the project is checked out)."""
        sim = self.sim
        r_max = sim.r_max
        return {
            "motions": [m.value for m in self.motions],
            "shots": [s.value for s in self.shots],
            "tracks": [p.name for p in self.tracks],
            "synthetic": self.synthetic,
            "duration_s": self.duration_s,
            "clips_per_track": self.clips_per_track,
            "max_gap_s": self.max_gap_s,
            "seed": self.seed,
            "fps": sim.fps,
            "noise_sigma_m": self.noise_sigma,
            "noise_model": self.noise_model,
            "target_radius_m": sim.target_radius,
            "camera": sim.camera.name,
            "r_max": {"policy": type(r_max).__name__, **asdict(r_max)},
            "coverage": {s.value: s.coverage for s in self.shots},
            "q_estimator": sim.q_estimator,
            "ground_truth": sim.ground_truth,
            "exact_focal": sim.exact_focal,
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
        """by_shot, by_motion, by_shot_motion and mean scores, JSON-ready."""
        c = self.main if cells is None else cells
        if flip:
            c = {k: v.flipped() for k, v in c.items()}
        cfg = self.config

        def agg(keys: Sequence[tuple[ShotType, MotionType]]) -> dict[str, float | int | None]:
            return aggregate(c[k] for k in keys).as_dict()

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
        return {
            "positive_class": "infeasible",
            "params": self.config.params(),
            "clips": len(self.clips),
            "frames_per_cell": self.frames,
            **main,
            "failure_rate": _failure_rates(self.main, self.config.shots),
            "positive_feasible": self.table(flip=True),
            "variants": variants,
            "sigma_sweep": sweep,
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
    """Run the whole protocol (see the module docstring).

    Parameters
    ----------
    config : EvaluationConfig
        The grid, the target motion and the noise.
    progress : callable, optional
        Called as ``progress(done, total)`` after each simulated cell.
    """
    clips = config.clips()
    positions = np.stack([c.position for c in clips])
    z_target, z_uav, lag = config.noise(clips)
    readings = [(q, g) for q in Q_ESTIMATORS for g in GROUND_TRUTHS]
    cells: dict[tuple[str, str], dict[tuple[ShotType, MotionType], Confusion]] = {
        r: {} for r in readings
    }
    sweep: dict[float, dict[tuple[ShotType, MotionType], Confusion]] = {
        s: {} for s in config.sigma_sweep
    }
    samples: dict[MotionType, dict[str, object]] = {}
    main = (config.sim.q_estimator, config.sim.ground_truth)
    total = len(config.motions) * len(config.shots) * (1 + len(config.sigma_sweep))
    done = 0
    sigma = config.noise_sigma
    for m in config.motions:
        motion = protocol_motion(m, config.duration_s)
        for s in config.shots:
            out = simulate_variants(
                positions,
                positions + lag + sigma * z_target,
                sigma * z_uav,
                motion,
                s.coverage,
                config.sim,
                readings,
            )
            for r in readings:
                pred, fail = out.labels[r]
                cells[r][(s, m)] = Confusion.from_arrays(pred, fail)
            if s is config.shots[-1]:
                samples[m] = out.sample(0, main)
            done += 1
            if progress:
                progress(done, total)
            for sw in config.sigma_sweep:
                o = simulate_variants(
                    positions,
                    positions + lag + sw * z_target,
                    sw * z_uav,
                    motion,
                    s.coverage,
                    config.sim,
                    [main],
                )
                pred, fail = o.labels[main]
                sweep[sw][(s, m)] = Confusion.from_arrays(pred, fail)
                done += 1
                if progress:
                    progress(done, total)
    frames = int(positions.shape[0] * (positions.shape[1] - 3))
    return EvaluationResult(config, tuple(c.name for c in clips), frames, cells, sweep, samples)

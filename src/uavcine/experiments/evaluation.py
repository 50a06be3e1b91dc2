"""The paper's evaluation (Section 5, Table 1) on real recorded tracks and synthetic cyclists.

:func:`run_evaluation` cuts target trajectories into clips, draws the sensor noise once per clip
(the same draws for every motion and shot type: common random numbers, so their differences are
not noise), runs the closed loop of :mod:`uavcine.loop.simulation` for every motion x shot type, and
scores the rule f_s <= f_max against the geometric ground truth. It also reports the other
readings of q_t and of the ground truth, and the scores over a range of noise levels, since the
numbers depend on the noise far more than on anything else.

Seeds: every clip's noise comes from ``SeedSequence([seed, crc32(clip name)])``, so a clip's draws
do not depend on which other clips are in the run, nor on the order or the number of workers.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from uavcine.experiments.metrics import Confusion, aggregate
from uavcine.loop.simulation import GROUND_TRUTHS, Q_ESTIMATORS, SimulationConfig, simulate_variants
from uavcine.model.motions import Motion, MotionType, make_motion
from uavcine.model.shots import ShotType
from uavcine.sources.sensors import GaussMarkovGNSS, WhiteNoise, measure
from uavcine.sources.synthetic import synthetic_cyclist
from uavcine.sources.tracks import TrackError, load_trajectories
from uavcine.util.validation import FloatArray, nonnegative_float, positive_float

__all__ = [
    "DEFAULT_MOTIONS",
    "DEFAULT_NOISE_SIGMA",
    "DEFAULT_SHOTS",
    "DEFAULT_SIGMA_SWEEP",
    "Clip",
    "EvaluationConfig",
    "EvaluationResult",
    "make_clips",
    "protocol_motion",
    "run_evaluation",
]

DEFAULT_SHOTS: tuple[ShotType, ...] = (ShotType.LS, ShotType.MCU, ShotType.CU)
DEFAULT_MOTIONS: tuple[MotionType, ...] = tuple(MotionType)

#: Per-axis standard deviation [m] of the white position noise on the target and on the UAV.
#: The paper gives none. With the adaptive R_max the failure threshold is a target displacement of
#: about 1.5 m (LS), 1.44 m (MCU) and 0.53 m (CU) in one frame (docs/model.md), and predicting by
#: uniform linear motion from white noise errs by about sqrt(5) sigma per axis. At RTK-grade
#: sigma (a few cm) nothing ever fails and precision/recall are undefined; at 0.25 m every shot
#: type has both classes (LS and MCU fail in a few per cent of frames, CU in most), so the
#: protocol discriminates. The sweep below shows how every number moves with sigma.
DEFAULT_NOISE_SIGMA = 0.25
DEFAULT_SIGMA_SWEEP: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.5, 1.0)


def protocol_motion(motion_type: MotionType, clip_duration_s: float) -> Motion:
    """The motion used by the protocol: 30 m mean distance where the distance is constant.

    LTS, CHASE and ORBIT fly at 30 m and 10 m altitude, VTS at 30 m altitude; FLY-OVER (20 m
    altitude) and FLY-BY (10 m altitude, 18 m to the side) start 40 m behind the target's
    predicted position and pass it half-way through the clip, for a mean distance of about 31 m
    and 30 m. ORBIT turns at 0.1 rad/s (2.8 m/s around the target) starting behind it.
    """
    half = clip_duration_s / 2
    params: dict[MotionType, dict[str, float]] = {
        MotionType.LTS: {"distance": 30.0, "altitude": 10.0},
        MotionType.VTS: {"altitude": 30.0},
        MotionType.FLYOVER: {"altitude": 20.0, "start_offset": -40.0, "pass_time": half},
        MotionType.FLYBY: {
            "altitude": 10.0,
            "lateral_offset": 18.0,
            "start_offset": -40.0,
            "pass_time": half,
        },
        MotionType.CHASE: {"distance": 30.0, "altitude": 10.0},
        MotionType.ORBIT: {"distance": 30.0, "altitude": 10.0, "angular_speed": 0.1},
    }
    return make_motion(motion_type, **params[motion_type])


@dataclass(frozen=True, slots=True)
class Clip:
    """A stretch of target motion the protocol films: true positions (N, 3) in WCS [m]."""

    name: str
    position: FloatArray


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
        10 Hz
        fixes held to the frames) scaled so that its horizontal per-axis sigma is ``noise_sigma``.
    sim : SimulationConfig
        Frame rate, camera, target radius, R_max and the default readings.
    sigma_sweep : tuple of float
        Noise levels of the sweep table (empty to skip).
    """

    motions: tuple[MotionType, ...] = DEFAULT_MOTIONS
    shots: tuple[ShotType, ...] = DEFAULT_SHOTS
    tracks: tuple[Path, ...] = ()
    synthetic: int = 6
    duration_s: float = 30.0
    clips_per_track: int = 12
    seed: int = 0
    noise_sigma: float = DEFAULT_NOISE_SIGMA
    noise_model: str = "white"
    sim: SimulationConfig = field(default_factory=SimulationConfig)
    sigma_sweep: tuple[float, ...] = DEFAULT_SIGMA_SWEEP

    def __post_init__(self) -> None:
        positive_float(self.duration_s, "duration")
        nonnegative_float(self.noise_sigma, "noise")
        for s in self.sigma_sweep:
            nonnegative_float(s, "sigma_sweep")
        if self.synthetic < 0:
            raise ValueError(f"'synthetic' must be >= 0: {self.synthetic}")
        if self.clips_per_track < 0:
            raise ValueError(f"'clips_per_track' must be >= 0: {self.clips_per_track}")
        if self.noise_model not in ("white", "gnss"):
            raise ValueError(f"'noise_model' must be 'white' or 'gnss': {self.noise_model!r}")
        if not self.motions or not self.shots:
            raise ValueError("at least one motion and one shot type are needed")
        if not self.tracks and not self.synthetic:
            raise ValueError("no target motion: give a track or a number of synthetic cyclists")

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


def make_clips(config: EvaluationConfig) -> list[Clip]:
    """Cut the configured tracks and synthetic cyclists into clips of ``duration_s``.

    A track's segments are cut into consecutive non-overlapping windows; up to
    ``clips_per_track`` of them, evenly spread over the file, are kept.

    Raises
    ------
    TrackError
        If a track has no segment as long as one clip.
    """
    fps = config.sim.fps
    # The synthetic cyclist's own frame count, floor(d F) + 1, so clips of every source agree.
    n = math.floor(config.duration_s * fps + 1e-9) + 1
    clips: list[Clip] = []
    for path in config.tracks:
        windows = [
            Clip(f"{traj.name}@{start / fps:g}s", traj.position[start : start + n])
            for traj in load_trajectories(path, fps, min_duration_s=min(10.0, config.duration_s))
            for start in range(0, len(traj) - n + 1, n)
        ]
        if not windows:
            raise TrackError(
                f"{path}: no segment is as long as one clip ({config.duration_s:g} s, --duration)"
            )
        k = config.clips_per_track or len(windows)
        pick = np.unique(np.linspace(0, len(windows) - 1, min(k, len(windows))).round().astype(int))
        clips.extend(windows[i] for i in pick)
    for i in range(config.synthetic):
        traj = synthetic_cyclist(config.duration_s, fps, seed=config.seed + i)
        clips.append(Clip(traj.name, traj.position[:n]))
    return clips


def _clip_rng(seed: int, name: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(name.encode())]))


def _unit_noise(
    clips: Sequence[Clip], config: EvaluationConfig
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Noise draws for sigma = 1 m, each (C, N, 3): the target's and the UAV's receiver errors,
    and the target's hold lag (the truth at the held fix's epoch minus the truth now; zero for
    white noise, which has a fix every frame). Measured = truth + lag + sigma * error."""
    positions = np.stack([c.position for c in clips])
    n = positions.shape[1]
    t = np.arange(n) / config.sim.fps
    model: WhiteNoise | GaussMarkovGNSS = WhiteNoise(1.0)
    scale = 1.0
    if config.noise_model == "gnss":
        model = GaussMarkovGNSS()
        # Scale the receiver so that its horizontal per-axis sigma is 1 m (vertical keeps its
        # ratio to horizontal).
        sm = np.asarray(model.sigma_markov, dtype=float)
        sw = np.asarray(model.sigma_white, dtype=float)
        scale = 1.0 / float(np.hypot(sm.flat[0], sw.flat[0]))
    target = np.empty_like(positions)
    uav = np.empty_like(positions)
    for i, clip in enumerate(clips):
        rng = _clip_rng(config.seed, clip.name)
        target[i] = model.sample(t, rng) * scale
        uav[i] = model.sample(t, rng) * scale
    lag = np.zeros_like(positions)
    if config.noise_model == "gnss":
        held = GaussMarkovGNSS(sigma_markov=0.0, sigma_white=0.0)
        for i, clip in enumerate(clips):
            lag[i] = measure(clip.position, t, held, np.random.default_rng(0)) - clip.position
    return target, uav, lag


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
    clips = make_clips(config)
    positions = np.stack([c.position for c in clips])
    z_target, z_uav, lag = _unit_noise(clips, config)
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


def default_tracks() -> tuple[Path, ...]:
    """The shipped real cycling tracks (the running track is left out: the protocol films a
    cyclist)."""
    from uavcine.sources.tracks import shipped_tracks

    return tuple(p for p in shipped_tracks() if "developer-types" not in p.name)

"""What an evaluation runs: its grid of motions and shots, its clips and their noise draws
(:class:`EvaluationConfig`, :class:`Draws`), recorded as JSON-ready parameters.

The protocol itself (motions, clips, noise draws and their seeds) is :mod:`uavcine.loop.protocol`;
the parameters' defaults and checks are :mod:`uavcine.loop.params`, the named protocols
(``--protocol paper``) :data:`uavcine.loop.protocol_presets.PROTOCOLS`. The evaluation that runs
it is :mod:`uavcine.experiments.evaluation`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import NamedTuple

from uavcine.estimation.estimators import ESTIMATORS, EstimatorSpec
from uavcine.loop.config import SERVO_PARAMS
from uavcine.loop.params import PARAMS, check, default, is_filter
from uavcine.loop.protocol import (
    Clip,
    cut_clips,
    receiver_noise,
    scaled_gnss,
    unit_noise,
)
from uavcine.loop.protocol_presets import PROTOCOLS
from uavcine.loop.simulation import (
    SimulationConfig,
)
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.model.tracker_models import TrackerModel
from uavcine.sources.sensors import RECEIVERS, ReceiverPair
from uavcine.util.validation import FloatArray

__all__ = [
    "DEFAULT_MOTIONS",
    "DEFAULT_SHOTS",
    "DEFAULT_SIGMA_SWEEP",
    "Draws",
    "EvaluationConfig",
    "estimator_spec",
]

DEFAULT_SHOTS: tuple[ShotType, ...] = (ShotType.LS, ShotType.MCU, ShotType.CU)
DEFAULT_MOTIONS: tuple[MotionType, ...] = tuple(MotionType)

DEFAULT_SIGMA_SWEEP: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3, 0.5, 1.0)


class Draws(NamedTuple):
    """One noise level's inputs of the closed loop (:meth:`EvaluationConfig.at_level`)."""

    measured: FloatArray  # (C, N, 3) the subject's fixes [m]
    uav_errors: FloatArray  # (C, N, 3) the UAV receiver's errors [m]
    sigma: FloatArray | float  # the subject's per-axis sigma the estimators assume [m]
    uav_sigma: FloatArray | float  # the UAV's (0 with uav_noise "rule": no camera error) [m]
    #: The (subject, UAV) receivers that drew the errors, for the receiver-aware filter
    #: (:func:`uavcine.loop.loop_state.estimate_loop`); None: white draws.
    receivers: ReceiverPair | None = None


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
    drone_receiver, subject_receiver : str, optional
        Receiver presets (:data:`uavcine.sources.sensors.RECEIVERS`) instead of the two above:
        errors in metres at the receivers' rates and latencies (``kf-cv`` knowing the
        receivers, :func:`uavcine.loop.loop_state.receiver_estimate`; the other estimators
        assuming each receiver's stationary sigma); both or neither, and no ``sigma_sweep``.
    sim : SimulationConfig
        Frame rate, camera, target radius, R_max and the default readings.
    sigma_sweep : tuple of float
        Noise levels of the sweep table (empty to skip).
    positive : {"infeasible", "feasible"}
        The positive class of the scores.
    protocol : str
        The named protocol (:data:`uavcine.loop.protocol_presets.PROTOCOLS`) the values were
        resolved from; recorded in :meth:`params`.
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
    drone_receiver: str | None = default("drone_receiver")
    subject_receiver: str | None = default("subject_receiver")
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
        check("drone_receiver", self.drone_receiver)
        check("subject_receiver", self.subject_receiver)
        if (self.drone_receiver is None) != (self.subject_receiver is None):
            raise ValueError("'drone_receiver' and 'subject_receiver' go together: give both")
        if self.subject_receiver is not None and self.sigma_sweep:
            raise ValueError("receivers have no noise levels: 'sigma_sweep' must be empty")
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
        """Noise draws of ``clips``: unit draws (:func:`uavcine.loop.protocol.unit_noise`),
        or the receivers' in metres (:func:`~uavcine.loop.protocol.receiver_noise`); give
        them to :meth:`at_level`."""
        if self.subject_receiver is not None and self.drone_receiver is not None:
            return receiver_noise(
                clips,
                fps=self.sim.fps,
                subject=self.subject_receiver,
                drone=self.drone_receiver,
                seed=self.seed,
            )
        return unit_noise(clips, fps=self.sim.fps, noise_model=self.noise_model, seed=self.seed)

    def at_level(
        self,
        positions: FloatArray,
        noise: tuple[FloatArray, FloatArray, FloatArray],
        sigma: float | None = None,
    ) -> Draws:
        """The closed loop's inputs of true ``positions`` (C, N, 3) [m] and :meth:`noise`'s
        draws at noise level ``sigma`` [m] (default ``noise_sigma``; receivers have none)."""
        z_target, z_uav, lag = noise
        camera = self.sim.uav_noise != "rule"  # where the UAV's error moves the camera
        if self.subject_receiver is not None and self.drone_receiver is not None:
            if sigma is not None:
                raise ValueError("receivers have no noise levels")
            uav = RECEIVERS[self.drone_receiver].total_sigma()
            sub = RECEIVERS[self.subject_receiver].total_sigma()
            pair = ReceiverPair(
                subject=RECEIVERS[self.subject_receiver], drone=RECEIVERS[self.drone_receiver]
            )
            return Draws(positions + lag + z_target, z_uav, sub, uav if camera else 0.0, pair)
        s = self.noise_sigma if sigma is None else sigma
        gnss = None
        if self.noise_model == "gnss":  # unit_noise's receiver, scaled to this level
            receiver = scaled_gnss(s)  # the same receiver model on both
            gnss = ReceiverPair(subject=receiver, drone=receiver)
        return Draws(positions + lag + s * z_target, s * z_uav, s, s if camera else 0.0, gnss)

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
            # The receivers' presets where given (then no white or scaled noise was drawn);
            # the noise level and model otherwise, as before the receivers existed.
            **(
                {"drone_receiver": self.drone_receiver, "subject_receiver": self.subject_receiver}
                if self.subject_receiver is not None
                else {"noise_sigma_m": self.noise_sigma, "noise_model": self.noise_model}
            ),
            "target_radius_m": sim.target_radius,
            "camera": sim.camera.name,
            "r_max": _r_max_json(r_max),
            "tracker": r_max.name if isinstance(r_max, TrackerModel) else "paper",
            "coverage": {s.value: s.coverage for s in self.shots},
            **loop_params,
            "fs": "exact" if sim.exact_focal else "eq14",
            **estimator,
        }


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

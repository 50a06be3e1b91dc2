"""Named scenarios where the risk of losing the tracker changes over seconds, defined once.

With white noise of one sigma on every frame the failures of a close-up are nearly independent
from frame to frame and no shot governor can anticipate them; these scenarios make the risk rise
and fall over seconds (issue 12):

* ``baseline``: the protocol's white noise at 0.25 m on the default riders (the reference: a
  constant risk);
* ``manoeuvres``: aggressive riders (a stop every ~250 m, sprints at 3 m/s^2, braking at
  5 m/s^2, bends down to 10 m radius) with RTK-grade noise (3 cm): the risk comes from the
  target's accelerations only;
* ``gnss``: the correlated Gauss-Markov receiver (10 Hz fixes held to the frames) at 0.25 m;
* ``canopy``: a receiver that degrades for a stretch of each clip (tree cover, an urban
  canyon): 3 cm outside, 0.3 m for 40 % of the clip in one or two episodes (a raised-cosine
  envelope with 1 s edges) -- the receiver reports its accuracy (u-blox ``hAcc``, NMEA GST),
  so the estimator knows the sigma of each frame;
* ``orbit-fast`` / ``flyby-close``: the ``canopy`` noise with an orbit at 0.4 rad/s, and a
  fly-by 8 m to the side, whose relative angular speed and distance rise and fall.

A :class:`Scenario` builds its clips (synthetic riders with its parameters, optionally the
shipped tracks) and its noise: the draws of :func:`uavcine.loop.protocol.unit_noise` (seeded per
clip name) times ``sigma`` times the per-frame envelope.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from uavcine.loop.protocol import (
    Clip,
    clip_rng,
    cut_clips,
    default_tracks,
    protocol_motion_params,
    unit_noise,
)
from uavcine.model.motions import Motion, MotionType, make_motion
from uavcine.sources.synthetic import CyclistParams, synthetic_cyclist
from uavcine.util.validation import FloatArray

__all__ = ["SCENARIOS", "Scenario", "ScenarioDraw", "scenario"]


@dataclass(frozen=True, slots=True)
class ScenarioDraw:
    """One scenario's clips and noise, every array (C, N, 3) [m] but ``sigma_t`` (C, N) [m].

    ``measured = true + target_error``; the UAV's receiver error is ``uav_error``; ``sigma_t``
    is the per-axis sigma the receiver reports at each frame.
    """

    names: tuple[str, ...]
    true: FloatArray
    measured: FloatArray
    uav_error: FloatArray
    sigma_t: FloatArray


@dataclass(frozen=True, slots=True)
class Scenario:
    """A named scenario: synthetic riders, a receiver whose sigma changes over the clip (it
    reports it), the motions to fly; :meth:`draw` makes the clips.

    Attributes
    ----------
    name, description : str
    sigma : float
        Per-axis sigma of the target's and the UAV's receivers outside an episode [m].
    noise_model : {"white", "gnss"}
        :func:`uavcine.loop.protocol.unit_noise`'s model.
    episode_sigma : float
        Sigma inside the degraded episodes [m] (0: no episode).
    episode_share : float
        Fraction of each clip inside an episode.
    rider : CyclistParams
        The synthetic riders' parameters.
    motion_params : mapping of MotionType to dict
        Overrides of the protocol motion's parameters per motion type.
    """

    name: str
    description: str
    sigma: float
    noise_model: str = "white"
    episode_sigma: float = 0.0
    episode_share: float = 0.4
    rider: CyclistParams = field(default_factory=CyclistParams)
    motion_params: Mapping[MotionType, Mapping[str, float]] = field(default_factory=dict)

    def motion(self, motion_type: MotionType, duration_s: float) -> Motion:
        """The protocol motion (:func:`uavcine.loop.protocol.protocol_motion`'s geometry) with
        this scenario's overrides."""
        base = protocol_motion_params(motion_type, duration_s)
        params = {**base, **self.motion_params.get(motion_type, {})}
        return make_motion(motion_type, **params)

    def clips(
        self, *, synthetic: int, duration_s: float, fps: float, seed: int, tracks: bool = False
    ) -> list[Clip]:
        """Synthetic riders (seeds ``seed`` ...) with this scenario's parameters, and with
        ``tracks`` one clip per shipped cycling track."""
        n = math.floor(duration_s * fps + 1e-9) + 1
        out: list[Clip] = []
        if tracks:
            out = cut_clips(
                default_tracks(),
                fps=fps,
                duration_s=duration_s,
                clips_per_track=1,
                synthetic=0,
                seed=seed,
            )
        for i in range(synthetic):
            traj = synthetic_cyclist(duration_s, fps, seed=seed + i, params=self.rider)
            out.append(Clip(f"{self.name}-{traj.name}", traj.position[:n]))
        return out

    def envelope(self, clips: list[Clip], fps: float, seed: int) -> FloatArray:
        """Per-frame sigma [m], (C, N): ``sigma``, raised to ``episode_sigma`` in one episode
        per 90 s of clip (two in a longer one) covering ``episode_share`` of it, with 1 s
        raised-cosine edges."""
        n = clips[0].position.shape[0]
        t = np.arange(n) / fps
        out = np.full((len(clips), n), self.sigma)
        if self.episode_sigma <= 0:
            return out
        span = t[-1]
        for i, clip in enumerate(clips):
            rng = clip_rng(seed + 7919, clip.name)  # a stream of its own: the noise is unchanged
            pieces = 1 if span <= 90.0 else 2
            length = self.episode_share * span / pieces
            # Non-overlapping episode starts in the free time.
            free = span - pieces * length
            starts = np.sort(rng.uniform(0.0, free, pieces)) + np.arange(pieces) * length
            w = np.zeros(n)
            for s in starts:
                rise = np.clip((t - s) / 1.0, 0.0, 1.0)
                fall = np.clip((s + length - t) / 1.0, 0.0, 1.0)
                w = np.maximum(w, 0.5 - 0.5 * np.cos(np.pi * np.minimum(rise, fall)))
            out[i] = self.sigma + (self.episode_sigma - self.sigma) * w
        return out

    def draw(
        self, *, synthetic: int, duration_s: float, fps: float, seed: int, tracks: bool = False
    ) -> ScenarioDraw:
        """Clips and noise (:class:`ScenarioDraw`), the same for every motion and shot."""
        clips = self.clips(
            synthetic=synthetic, duration_s=duration_s, fps=fps, seed=seed, tracks=tracks
        )
        if not clips:
            raise ValueError("a scenario needs at least one clip: give synthetic riders or tracks")
        true = np.stack([c.position for c in clips])
        z_target, z_uav, lag = unit_noise(clips, fps=fps, noise_model=self.noise_model, seed=seed)
        sigma_t = self.envelope(clips, fps, seed)
        scale = sigma_t[..., None]
        return ScenarioDraw(
            tuple(c.name for c in clips),
            true,
            true + lag + scale * z_target,
            scale * z_uav,
            sigma_t,
        )


def _canopy(
    name: str, description: str, motion_params: Mapping[MotionType, Mapping[str, float]]
) -> Scenario:
    """A receiver at 3 cm degraded to 0.3 m for 40 % of each clip."""
    return Scenario(
        name,
        description,
        sigma=0.03,
        episode_sigma=0.3,
        episode_share=0.4,
        motion_params=motion_params,
    )


#: The named scenarios (module docstring).
SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("baseline", "white noise 0.25 m, default riders (constant risk)", sigma=0.25),
        Scenario(
            "manoeuvres",
            "stops, sprints and tight bends; RTK-grade white noise 3 cm",
            sigma=0.03,
            rider=CyclistParams(
                stops_per_km=4.0,
                stop_duration_min=2.0,
                stop_duration_max=6.0,
                max_accel=3.0,
                max_decel=5.0,
                max_lateral_accel=4.0,
                min_radius=10.0,
                bend_radius=30.0,
                straight_fraction=0.3,
                speed_sd=2.5,
                speed_length=60.0,
            ),
        ),
        Scenario(
            "gnss", "correlated Gauss-Markov receiver, 0.25 m", sigma=0.25, noise_model="gnss"
        ),
        _canopy("canopy", "3 cm, degraded to 0.3 m for 40 % of each clip", {}),
        _canopy(
            "orbit-fast",
            "canopy noise, orbit at 0.4 rad/s",
            {MotionType.ORBIT: {"angular_speed": 0.4}},
        ),
        _canopy(
            "flyby-close",
            "canopy noise, fly-by 8 m to the side",
            {MotionType.FLYBY: {"lateral_offset": 8.0}},
        ),
    )
}


def scenario(name: str) -> Scenario:
    """The scenario called ``name``; ``ValueError`` naming the known ones otherwise."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r} (expected one of: {', '.join(SCENARIOS)})")
    return SCENARIOS[name]

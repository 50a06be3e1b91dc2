"""The evaluation protocol as public functions with explicit arguments: the motions it flies, the
clips it cuts from tracks and synthetic riders, and the noise it draws for them.

Seeds: every clip's noise comes from ``SeedSequence([seed, crc32(clip name)])``
(:func:`clip_rng`), so a clip's draws do not depend on which other clips are in the run, nor on the
order or the number of workers. The same draws serve every motion and shot type (common random
numbers, so their differences are not noise), scaled by each run's sigma.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from uavcine.model.motions import Motion, MotionType, make_motion
from uavcine.sources.sensors import RECEIVERS, GaussMarkovGNSS, WhiteNoise, measure
from uavcine.sources.synthetic import synthetic_cyclist
from uavcine.sources.tracks import (
    DEFAULT_MAX_GAP_S,
    TrackError,
    load_trajectories,
    shipped_tracks,
)
from uavcine.util.validation import FloatArray

__all__ = [
    "CLIP_STARTS",
    "Clip",
    "clip_rng",
    "cut_clips",
    "default_tracks",
    "frames_per_clip",
    "protocol_motion",
    "protocol_motion_params",
    "receiver_noise",
    "scaled_gnss",
    "unit_noise",
]


def protocol_motion_params(motion_type: MotionType, clip_duration_s: float) -> dict[str, float]:
    """The keyword arguments of :func:`uavcine.model.motions.make_motion` for the protocol's
    motion (:func:`protocol_motion`); scenarios override some of them."""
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
    return params[motion_type]


def protocol_motion(motion_type: MotionType, clip_duration_s: float) -> Motion:
    """The motion used by the protocol: 30 m mean distance where the distance is constant.

    LTS, CHASE and ORBIT fly at 30 m and 10 m altitude, VTS at 30 m altitude; FLY-OVER (20 m
    altitude) and FLY-BY (10 m altitude, 18 m to the side) start 40 m behind the target's
    predicted position and pass it half-way through the clip, for a mean distance of about 31 m
    and 30 m. ORBIT turns at 0.1 rad/s (2.8 m/s around the target) starting behind it.
    """
    return make_motion(motion_type, **protocol_motion_params(motion_type, clip_duration_s))


@dataclass(frozen=True, slots=True)
class Clip:
    """A stretch of target motion the protocol films: true positions (N, 3) in WCS [m]."""

    name: str
    position: FloatArray


def frames_per_clip(duration_s: float, fps: float) -> int:
    """The synthetic cyclist's own frame count, floor(d F) + 1, so clips of every source agree."""
    return math.floor(duration_s * fps + 1e-9) + 1


#: Where a track's clips start (:func:`cut_clips`'s ``clip_start``; the schema's ``clip_start``).
CLIP_STARTS: tuple[str, ...] = ("first", "random")


def cut_clips(
    tracks: Sequence[Path],
    *,
    fps: float,
    duration_s: float,
    clips_per_track: int,
    synthetic: int,
    seed: int,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    clip_start: str = "first",
) -> list[Clip]:
    """Cut track files and synthetic cyclists into clips of ``duration_s`` [s] at ``fps`` [Hz].

    A track's segments are cut into consecutive non-overlapping windows; up to
    ``clips_per_track`` of them (0 = all), evenly spread over the file, are kept
    (``clip_start="first"``: one clip per track is its first ``duration_s``). With
    ``clip_start="random"`` each segment's windows start at a seeded random frame of the first
    window (so a window can start anywhere in the ride) and the kept ones are a seeded random
    choice: the generator is seeded with (``seed``, the track's position in ``tracks``), so a
    clip does not move when another track is added. Synthetic cyclists have seeds ``seed``,
    ``seed + 1``, ..., one clip each. Fixes more than ``max_gap_s`` [s] apart split a track
    into segments.

    Raises
    ------
    TrackError
        If a track has no segment as long as one clip.
    """
    if clip_start not in CLIP_STARTS:
        raise ValueError(f"'clip_start' must be one of {', '.join(CLIP_STARTS)}: {clip_start!r}")
    n = frames_per_clip(duration_s, fps)
    clips: list[Clip] = []
    for index, path in enumerate(tracks):
        rng = np.random.default_rng([seed, index]) if clip_start == "random" else None
        windows = []
        for traj in load_trajectories(
            path, fps, min_duration_s=min(10.0, duration_s), max_gap_s=max_gap_s
        ):
            spare = len(traj) - n  # frames a window can move and stay in the segment
            phase = 0 if rng is None or spare < 0 else int(rng.integers(0, min(n, spare + 1)))
            windows += [
                Clip(f"{traj.name}@{start / fps:g}s", traj.position[start : start + n])
                for start in range(phase, len(traj) - n + 1, n)
            ]
        if not windows:
            raise TrackError(
                f"{path}: no segment is as long as one clip ({duration_s:g} s, --duration)"
            )
        k = min(clips_per_track or len(windows), len(windows))
        if rng is None:
            pick = np.unique(np.linspace(0, len(windows) - 1, k).round().astype(int))
        else:
            pick = np.sort(rng.choice(len(windows), size=k, replace=False))
        clips.extend(windows[i] for i in pick)
    for i in range(synthetic):
        traj = synthetic_cyclist(duration_s, fps, seed=seed + i)
        clips.append(Clip(traj.name, traj.position[:n]))
    return clips


def clip_rng(seed: int, name: str) -> np.random.Generator:
    """The noise generator of the clip (or trajectory) called ``name``."""
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(name.encode())]))


def unit_noise(
    clips: Sequence[Clip], *, fps: float, noise_model: str, seed: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Noise draws for sigma = 1 m, each (C, N, 3): the target's and the UAV's receiver errors,
    and the target's hold lag (the truth at the held fix's epoch minus the truth now; zero for
    white noise, which has a fix every frame). Measured = truth + lag + sigma * error.

    ``noise_model`` is ``"white"`` or ``"gnss"`` (a Gauss-Markov receiver with 10 Hz fixes held
    to the frames, scaled so that its horizontal per-axis sigma is 1 m)."""
    positions = np.stack([c.position for c in clips])
    n = positions.shape[1]
    t = np.arange(n) / fps
    model: WhiteNoise | GaussMarkovGNSS = WhiteNoise(1.0)
    scale = 1.0
    if noise_model == "gnss":
        model = GaussMarkovGNSS()
        scale = _gnss_scale(model)
    target = np.empty_like(positions)
    uav = np.empty_like(positions)
    for i, clip in enumerate(clips):
        rng = clip_rng(seed, clip.name)
        target[i] = model.sample(t, rng) * scale
        uav[i] = model.sample(t, rng) * scale
    lag = np.zeros_like(positions)
    if noise_model == "gnss":
        held = GaussMarkovGNSS(sigma_markov=0.0, sigma_white=0.0)
        for i, clip in enumerate(clips):
            lag[i] = measure(clip.position, t, held, np.random.default_rng(0)) - clip.position
    return target, uav, lag


def _gnss_scale(model: GaussMarkovGNSS) -> float:
    """The factor that makes ``model``'s horizontal per-axis sigma 1 m (vertical keeps its
    ratio to horizontal)."""
    sm = np.asarray(model.sigma_markov, dtype=float)
    sw = np.asarray(model.sigma_white, dtype=float)
    return 1.0 / float(np.hypot(sm.flat[0], sw.flat[0]))


def scaled_gnss(sigma: float) -> GaussMarkovGNSS:
    """``noise_model: gnss``'s receiver at noise level ``sigma`` [m] (:func:`unit_noise` draws it
    at 1 m and scales the draws): what a receiver-aware filter of those fixes knows."""
    model = GaussMarkovGNSS()
    k = sigma * _gnss_scale(model)
    sm, sw = np.asarray(model.sigma_markov), np.asarray(model.sigma_white)
    return replace(model, sigma_markov=tuple(sm * k), sigma_white=tuple(sw * k))


def receiver_noise(
    clips: Sequence[Clip], *, fps: float, subject: str, drone: str, seed: int
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Noise draws of two named receivers (:data:`uavcine.sources.sensors.RECEIVERS`), each
    (C, N, 3) [m], not scaled: the subject's and the UAV's receiver errors, and the subject's
    hold lag (the truth at its held fix's epoch, its rate and latency, minus the truth now).
    Measured = truth + lag + error. The UAV's fix has no lag: its flight controller fuses the
    GNSS with its IMU, so a late fix does not move where it flies. Per clip the subject's
    errors are drawn first, then the UAV's, from :func:`clip_rng` (as :func:`unit_noise`)."""
    for role, name in (("subject_receiver", subject), ("drone_receiver", drone)):
        if name not in RECEIVERS:
            raise ValueError(f"'{role}' must be one of {', '.join(RECEIVERS)}: {name!r}")
    positions = np.stack([c.position for c in clips])
    t = np.arange(positions.shape[1]) / fps
    model, uav_model = RECEIVERS[subject], RECEIVERS[drone]
    target = np.empty_like(positions)
    uav = np.empty_like(positions)
    for i, clip in enumerate(clips):
        rng = clip_rng(seed, clip.name)
        target[i] = model.sample(t, rng)
        uav[i] = uav_model.sample(t, rng)
    epochs = model.fix_times(t)
    lag = np.zeros_like(positions)
    if not np.array_equal(epochs, t):  # np.interp clamps epochs before the first frame
        for i in range(positions.shape[0]):
            for a in range(3):
                lag[i, :, a] = np.interp(epochs, t, positions[i, :, a]) - positions[i, :, a]
    return target, uav, lag


def default_tracks() -> tuple[Path, ...]:
    """The shipped real cycling tracks (the running track is left out: the protocol films a
    cyclist)."""
    return tuple(p for p in shipped_tracks() if "developer-types" not in p.name)

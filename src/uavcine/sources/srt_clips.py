"""The clocks of a DJI SRT file: clips joined into one file, and the video's frame rate.

A DJI drone writes one SRT per video clip, but files are joined (an editor's export, a
concatenation of a flight's clips): the frame counter restarts, the video time starts again,
the UTC date-time jumps by the pause between clips (up to many minutes) and the position by
where the drone flew meanwhile. Read as one flight, the joins become fake motion. :func:`clips`
finds them and puts every clip on one time axis **by its own clock** (its own median UTC minus
video time), so each clip is aligned to the subject on its own, and the replay never smooths
across a join (``FlightLog.segments``).

The frame rate is the per-frame blocks' own timing: the video time over the clip divided by
its frames, snapped to a standard rate within 0.5 %; per-second blocks (older models) do not
tell it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from uavcine.util.validation import FloatArray

__all__ = [
    "CLIP_GAP_S",
    "JOIN_DISTANCE_M",
    "JOIN_SPEED_MPS",
    "JOIN_TIME_S",
    "PER_FRAME_MAX_S",
    "STANDARD_RATES_HZ",
    "Clips",
    "clips",
]

#: A UTC step this much longer [s] than the video step between two blocks (or one that goes
#: back) is a join: DJI's clock and the video's run together to the millisecond within a clip.
JOIN_TIME_S = 2.0

#: A position step longer than this [m] at a speed over :data:`JOIN_SPEED_MPS` is a join: no
#: DJI drone flies 30 m/s, and a GNSS glitch of 50 m is as unusable as a join.
JOIN_DISTANCE_M = 50.0

#: See :data:`JOIN_DISTANCE_M` [m/s].
JOIN_SPEED_MPS = 30.0

#: Clips of a file without date-times are laid end to end this far apart [s] (longer than any
#: ``--max-gap``, so that no stretch spans two).
CLIP_GAP_S = 60.0

#: Blocks at most this long [s] are one video frame each (else one second, older models).
PER_FRAME_MAX_S = 0.1

#: Video frame rates [Hz] a measured rate is snapped to (within 0.5 %).
STANDARD_RATES_HZ = (23.976, 24.0, 25.0, 29.97, 30.0, 47.952, 48.0, 50.0, 59.94, 60.0, 100.0)
_SNAP = 0.005

_M_PER_DEG = 111_195.0


class Clips(NamedTuple):
    """The clips of one SRT file (:func:`clips`)."""

    #: Time of each block (N,) [s] on the log clock (the first clip's video time).
    time_s: FloatArray
    #: Unix time = log time + this for the first clip; None without date-times.
    utc_offset_s: float | None
    #: (first, last) block index of each clip.
    bounds: tuple[tuple[int, int], ...]
    #: Why each join after the first clip was found, one line each.
    joins: tuple[str, ...]
    #: The video frame rate [Hz] the blocks' timing gives, None for per-second blocks.
    frame_rate_hz: float | None


def clips(
    video: FloatArray,
    utc: FloatArray,
    count: FloatArray,
    lat: FloatArray,
    lon: FloatArray,
    block: np.ndarray,
) -> Clips:
    """Find the joins of an SRT file's blocks and put every clip on one clock.

    Arrays (N,) per block in file order: ``video`` its time-range start [s] (NaN when absent),
    ``utc`` its date-time [Unix s] (NaN when absent), ``count`` its FrameCnt/SrtCnt (NaN),
    ``lat``, ``lon`` [deg] (NaN when invalid), ``block`` its number in the file (for the notes).
    """
    n = video.size
    has_video = bool(np.isfinite(video).all())
    clock = video if has_video else utc - utc[0]
    joins = []
    starts = [0]
    for i in np.flatnonzero(_join(video, utc, count, lat, lon, has_video)) + 1:
        starts.append(int(i))
        joins.append(_why(video, utc, count, lat, lon, int(i - 1), int(i), block, has_video))
    bounds = tuple((a, b - 1) for a, b in zip(starts, [*starts[1:], n], strict=True))
    t = np.array(clock, dtype=np.float64)
    offset = None
    offs = [_clip_offset(video, utc, a, b) for a, b in bounds] if has_video else []
    if has_video and all(math.isfinite(o) for o in offs):
        offset = offs[0]
        for (a, b), o in zip(bounds, offs, strict=True):
            t[a : b + 1] = video[a : b + 1] + (o - offset)  # each clip on its own clock
    elif has_video:  # no (or not every clip with a) date-time: one clip after another
        offset = offs[0] if offs and math.isfinite(offs[0]) and len(bounds) == 1 else None
        t = _end_to_end(t, bounds)
    elif np.isfinite(utc).all():
        offset = float(utc[0])
        t = utc - offset
    return Clips(t, offset, bounds, tuple(joins), _frame_rate(video, bounds) if has_video else None)


def _clip_offset(video: FloatArray, utc: FloatArray, a: int, b: int) -> float:
    """Median UTC minus video time [s] over blocks a..b (NaN without date-times)."""
    d = (utc - video)[a : b + 1]
    return float(np.median(d[np.isfinite(d)])) if np.isfinite(d).any() else math.nan


def _join(
    video: FloatArray,
    utc: FloatArray,
    count: FloatArray,
    lat: FloatArray,
    lon: FloatArray,
    has_video: bool,
) -> np.ndarray:
    """(N-1,) bool: a join between block i and i+1."""
    reset = np.diff(count) <= 0  # NaN compares False
    dv = np.diff(video) if has_video else np.diff(utc)
    # Video time never repeats within a clip; a date-time to the second does (rounding).
    back = dv <= 0 if has_video else dv < 0
    du = np.diff(utc)
    if has_video:
        jump = np.abs(du - dv) > JOIN_TIME_S
    else:  # date-times only (one block a second): a step longer than the usual one
        jump = du > (np.median(du) if du.size else 0.0) + JOIN_TIME_S
    step = _step_m(lat, lon)
    with np.errstate(divide="ignore", invalid="ignore"):
        fast = (step > JOIN_DISTANCE_M) & (step / np.maximum(dv, 1e-3) > JOIN_SPEED_MPS)
    return reset | back | jump | fast


def _step_m(lat: FloatArray, lon: FloatArray) -> FloatArray:
    north = np.diff(lat) * _M_PER_DEG
    east = np.diff(lon) * _M_PER_DEG * np.cos(np.radians(lat[:-1]))
    return np.nan_to_num(np.hypot(north, east), nan=0.0)


def _why(
    video: FloatArray,
    utc: FloatArray,
    count: FloatArray,
    lat: FloatArray,
    lon: FloatArray,
    i: int,
    j: int,
    block: np.ndarray,
    has_video: bool,
) -> str:
    what = []
    if count[j] <= count[i]:
        what.append(f"FrameCnt resets ({count[i]:.0f} -> {count[j]:.0f})")
    if has_video and video[j] <= video[i]:
        what.append("video time starts again")
    du = utc[j] - utc[i]
    dv = video[j] - video[i] if has_video else du
    if np.isfinite(du) and (abs(du - dv) > JOIN_TIME_S or du <= 0):
        what.append(f"UTC jumps {du:+.0f} s")
    step = float(_step_m(lat[[i, j]], lon[[i, j]])[0])
    if step > JOIN_DISTANCE_M:
        what.append(f"position jumps {step:.0f} m")
    return f"block {block[j]}: " + ", ".join(what or ["a join"])


def _end_to_end(t: FloatArray, bounds: tuple[tuple[int, int], ...]) -> FloatArray:
    """Clips without date-times, one after another, :data:`CLIP_GAP_S` apart."""
    out = t.copy()
    end = -math.inf
    for a, b in bounds:
        shift = 0.0 if not math.isfinite(end) else end + CLIP_GAP_S - t[a]
        out[a : b + 1] = t[a : b + 1] + shift
        end = float(out[b])
    return out


def _frame_rate(video: FloatArray, bounds: tuple[tuple[int, int], ...]) -> float | None:
    """Frames over video time across the clips' per-frame blocks [Hz], snapped to a standard
    rate; None for per-second blocks."""
    frames = span = 0.0
    for a, b in bounds:
        if b > a:
            frames += b - a
            span += float(video[b] - video[a])
    if frames == 0 or span <= 0 or span / frames > PER_FRAME_MAX_S:
        return None
    rate = frames / span
    near = min(STANDARD_RATES_HZ, key=lambda r: abs(r - rate))
    return near if abs(near - rate) <= _SNAP * near else rate

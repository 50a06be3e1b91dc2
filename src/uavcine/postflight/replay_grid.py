"""A replay's stretches and frame grid: where both bodies are recorded without a long gap (and
within one segment of the log: clips joined in one file are replayed apart), and their fixes
smoothed onto the video's frame times."""

from __future__ import annotations

import itertools
import math

import numpy as np

from uavcine.sources.tracks import MIN_FIXES, resample
from uavcine.util.validation import FloatArray

__all__ = [
    "MIN_STRETCH_FRAMES",
    "THIN_BIN_S",
    "on_grid",
    "segment_stretches",
    "split_at_gaps",
    "stretches",
    "thin",
]

#: Stretches shorter than this [frames] are skipped: the estimator needs 4 frames, the motion
#: label a few more.
MIN_STRETCH_FRAMES = 8

#: Fixes denser than this [s] are averaged in bins of this width before the smoothing spline
#: (whose cost grows with the fixes): a DJI SRT logs every video frame, a PX4 log 10-50 Hz. A
#: bin average damps a period P by sinc(bin / P): 0.4 % at the 4 s the default spline already
#: halves, < 0.1 % for the slower motion it keeps.
THIN_BIN_S = 0.2


def split_at_gaps(time_s: FloatArray, max_gap_s: float) -> list[tuple[int, int]]:
    """Index ranges [a, b) of ``time_s`` (N,) [s] without a step longer than ``max_gap_s`` [s],
    each with at least 5 fixes (the smoothing spline's minimum)."""
    cuts = np.flatnonzero(np.diff(time_s) > max_gap_s) + 1
    edges = [0, *cuts.tolist(), time_s.size]
    return [(a, b) for a, b in itertools.pairwise(edges) if b - a >= MIN_FIXES]


def stretches(
    t_d: FloatArray, t_s: FloatArray, max_gap_s: float, fps: float
) -> list[tuple[float, float]]:
    """(start, end) [s] where both bodies (fix times (N,), (M,) [s]) have fixes without a gap
    over ``max_gap_s``, each at least :data:`MIN_STRETCH_FRAMES` frames at ``fps`` long."""
    out = []
    for a, b in split_at_gaps(t_d, max_gap_s):
        for c, d in split_at_gaps(t_s, max_gap_s):
            lo, hi = max(t_d[a], t_s[c]), min(t_d[b - 1], t_s[d - 1])
            if (hi - lo) * fps >= MIN_STRETCH_FRAMES:
                out.append((float(lo), float(hi)))
    return sorted(out)


def segment_stretches(
    segments: tuple[tuple[float, float], ...],
    t_d: FloatArray,
    t_s: FloatArray,
    max_gap_s: float,
    fps: float,
) -> list[tuple[float, float, tuple[float, float]]]:
    """(start, end, segment) [s] of every stretch (:func:`stretches`), none across the log's
    ``segments`` ((start, end) [s]; empty: one)."""
    out = []
    for s0, s1 in segments or ((-math.inf, math.inf),):
        sel = (t_d >= s0) & (t_d <= s1)
        if sel.sum() < MIN_FIXES:
            continue
        for a, b in stretches(t_d[sel], t_s, max_gap_s, fps):
            out.append((a, b, (s0, s1)))
    return out


def on_grid(
    t: FloatArray, enu: FloatArray, grid: FloatArray, fps: float, smoothing_s: float
) -> tuple[FloatArray, FloatArray]:
    """Positions and velocities (K, 3) at ``grid`` times (K,) [s] of the fixes at ``t`` (N,)
    [s], ``enu`` (N, 3) [m], smoothed by the tracks' spline (``smoothing_s`` [s])."""
    tf, pf = thin(t, enu, smoothing_s)
    traj = resample(tf, pf, fps, smoothing=smoothing_s)
    tt = traj.t + tf[0]
    pos = np.column_stack([np.interp(grid, tt, traj.position[:, i]) for i in range(3)])
    vel = np.column_stack([np.interp(grid, tt, traj.velocity[:, i]) for i in range(3)])
    return pos, vel


def thin(t: FloatArray, enu: FloatArray, smoothing_s: float) -> tuple[FloatArray, FloatArray]:
    """Fixes (M,), (M, 3) averaged in THIN_BIN_S bins when denser; unchanged when not, or when
    the spline interpolates (``smoothing_s`` = 0)."""
    short = t.size < 2 or (t[-1] - t[0]) < 4 * MIN_FIXES * THIN_BIN_S  # keep >= 20 bins
    if smoothing_s == 0 or short or np.median(np.diff(t)) >= THIN_BIN_S:
        return t, enu
    k = np.floor((t - t[0]) / THIN_BIN_S).astype(np.intp)
    first = np.flatnonzero(np.diff(k, prepend=-1))
    counts = np.diff(np.append(first, t.size))
    tb = np.add.reduceat(t, first) / counts
    pb = np.add.reduceat(enu, first, axis=0) / counts[:, None]
    return tb, pb

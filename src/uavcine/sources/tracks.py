"""Real recorded target tracks as smooth trajectories at the video frame rate.

Pipeline (``load_trajectories`` runs all of it):

1. :func:`read_track` (FIT/GPX/CSV, in :mod:`uavcine.sources.readers`): geodetic fixes per session.
2. :func:`to_enu`: local East-North-Up metres around one reference fix (the world frame).
3. :func:`split_segments`: drop isolated impossible fixes, split at time gaps, pauses and
   persistent jumps, keep segments long enough to film.
4. :func:`resample`: a C2 smoothing spline per axis through the (noisy, ~1 Hz) fixes, sampled at
   the frame rate; velocity is the spline's derivative.
"""

from __future__ import annotations

import functools
import math
import os
import stat
import warnings
from pathlib import Path

import numpy as np
import pymap3d
from numpy.typing import ArrayLike, NDArray

from uavcine.model.camera import DEFAULT_FPS
from uavcine.model.trajectory import Trajectory
from uavcine.sources.raw_track import DEFAULT_MAX_GAP_S
from uavcine.sources.readers import (
    RawTrack,
    TrackError,
    TrackWarning,
    data_path,
    read_track,
    shipped_tracks,
)
from uavcine.sources.smoothing_spline import smoothing_spline
from uavcine.sources.track_checks import MIN_FIXES
from uavcine.util.validation import (
    FloatArray,
    as_finite,
    as_vectors,
    nonnegative_float,
    positive_float,
)

__all__ = [
    "DEFAULT_MAX_GAP_S",
    "DEFAULT_SMOOTHING_S",
    "MAX_SMOOTHING_S",
    "MIN_FIXES",
    "RawTrack",
    "TrackError",
    "TrackWarning",
    "check_smoothing",
    "data_path",
    "find_glitches",
    "load_trajectories",
    "read_track",
    "resample",
    "shipped_tracks",
    "split_segments",
    "to_enu",
]

IntArray = NDArray[np.intp]
BoolArray = NDArray[np.bool_]

#: Default smoothing of :func:`resample`: the period [s] at which the spline keeps half the
#: amplitude of a sinusoid in the fixes (``lam = (4 s / 2 pi)**4 = 0.16 s**4``). It cuts the
#: fix-to-fix GNSS jitter of 1 Hz fixes (period 2 s) to 1/17 and keeps a cyclist's turns (a 90
#: degree corner takes ~3-5 s). On the shipped tracks the spline stays within 2.2 m (RMS <= 0.4 m)
#: of the fixes, with horizontal acceleration <= 6.2 m/s^2 (3 s: 9.0 m/s^2; 5 s: 2.8 m off).
#: Generalised cross-validation (``smoothing=None``) barely smooths these correlated GNSS errors
#: and is ~30 times slower.
DEFAULT_SMOOTHING_S = 4.0

#: Largest smoothing period [s] (1 h): it already flattens a 10 min ride to a near-straight
#: line, and ``(smoothing / 2 pi)**4`` stays far from overflowing (1e308 s would overflow).
MAX_SMOOTHING_S = 3600.0


def check_smoothing(value: float, name: str = "smoothing") -> float:
    """A smoothing period [s] in [0, :data:`MAX_SMOOTHING_S`] (ValueError naming ``name``)."""
    out = float(value)
    if isinstance(value, bool) or not 0.0 <= out <= MAX_SMOOTHING_S:  # NaN fails too
        raise ValueError(
            f"'{name}' must be a number of seconds in [0, {MAX_SMOOTHING_S:g}]: {value!r}"
        )
    return out


def to_enu(raw: RawTrack, ref: tuple[float, float, float] | None = None) -> FloatArray:
    """Fixes of a track in a local East-North-Up frame.

    Parameters
    ----------
    raw : RawTrack
        The track (WGS84 latitude/longitude [deg], altitude [m]).
    ref : (lat_deg, lon_deg, alt_m), optional
        Origin of the frame [deg, deg, m]; default the track's first fix.

    Returns
    -------
    ndarray, shape (N, 3)
        Positions [m] in the ENU frame tangent to the WGS84 ellipsoid at ``ref``: east, north,
        up.
    """
    lat0, lon0, alt0 = ref if ref is not None else _first_fix(raw)
    east, north, up = pymap3d.geodetic2enu(
        raw.lat_deg, raw.lon_deg, raw.alt_m, lat0, lon0, alt0, deg=True
    )
    return np.column_stack([east, north, up]).astype(np.float64)


def find_glitches(time_s: ArrayLike, enu: ArrayLike, max_speed: float = 25.0) -> BoolArray:
    """Isolated impossible fixes: a jump away and straight back.

    Fix ``i`` is a glitch when the horizontal speeds implied from fix ``i-1`` to ``i`` and from
    ``i`` to ``i+1`` both exceed ``max_speed`` while going straight from ``i-1`` to ``i+1`` does
    not. A lasting jump (the track moves and stays) is not a glitch: :func:`split_segments`
    splits there.

    Parameters
    ----------
    time_s : array_like, shape (N,)
        Fix times [s], strictly increasing.
    enu : array_like, shape (N, 3)
        Fix positions [m] in a local ENU frame (only east and north are used: altitude is often
        barometric and its jumps are sensor artefacts, not target motion).
    max_speed : float
        Highest believable horizontal speed [m/s].

    Returns
    -------
    ndarray of bool, shape (N,)
        True for the glitch fixes.
    """
    t, pos = _check_fixes(time_s, enu)
    return _glitches(t, pos[:, :2], positive_float(max_speed, "max_speed"))


def split_segments(
    time_s: ArrayLike,
    enu: ArrayLike,
    *,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    pause_speed: float = 0.5,
    min_pause_s: float = 5.0,
    max_speed: float = 25.0,
    min_duration_s: float = 10.0,
) -> list[IntArray]:
    """The good moving stretches of a track.

    Isolated glitch fixes (:func:`find_glitches`) are dropped without splitting. The track is then
    split where consecutive fixes are more than ``max_gap_s`` apart, where the horizontal speed
    between consecutive fixes still exceeds ``max_speed`` (a lasting jump, or several bad fixes in
    a row), and at pauses: runs of steps slower than ``pause_speed`` lasting at least
    ``min_pause_s``, whose inner fixes are dropped. Segments shorter than ``min_duration_s`` (or
    with fewer than 5 fixes) are discarded.

    Parameters
    ----------
    time_s : array_like, shape (N,)
        Fix times [s], strictly increasing.
    enu : array_like, shape (N, 3)
        Fix positions [m] in a local ENU frame; speeds use east and north only.
    max_gap_s : float
        Longest time between fixes inside a segment [s].
    pause_speed : float
        Horizontal speed [m/s] below which the target counts as standing still.
    min_pause_s : float
        Shortest standstill that splits the track [s].
    max_speed : float
        Highest believable horizontal speed [m/s]. The default 25 m/s (90 km/h) suits cycling;
        runners (2-6 m/s) allow a lower bound, e.g. 10 m/s, which catches smaller glitches.
    min_duration_s : float
        Shortest segment kept [s].

    Returns
    -------
    list of ndarray of int, shape (M_k,)
        Indices into ``time_s``/``enu`` of the fixes of each segment, in time order. Indices are
        consecutive except where a glitch fix was dropped.
    """
    t, pos = _check_fixes(time_s, enu)
    max_speed = positive_float(max_speed, "max_speed")
    max_gap_s = positive_float(max_gap_s, "max_gap_s")
    pause_speed = nonnegative_float(pause_speed, "pause_speed")
    min_pause_s = positive_float(min_pause_s, "min_pause_s")
    min_duration_s = nonnegative_float(min_duration_s, "min_duration_s")

    xy = pos[:, :2]
    kept = np.flatnonzero(~_glitches(t, xy, max_speed))
    t, xy = t[kept], xy[kept]
    dt = np.diff(t)
    speed = _speeds(t, xy)
    cut = (dt > max_gap_s) | (speed > max_speed)  # step k joins fixes k and k+1
    in_pause = _pause_steps(t, ~cut & (speed < pause_speed), min_pause_s)
    # A fix with a pause on both sides is standing still: drop it; the steps of a pause are cut.
    drop = np.zeros(t.shape, dtype=bool)
    drop[1:-1] = in_pause[:-1] & in_pause[1:]
    broken = cut | in_pause | drop[:-1] | drop[1:]

    segments = []
    for piece in np.split(np.arange(t.size), np.flatnonzero(broken) + 1):
        piece = piece[~drop[piece]]
        if piece.size >= MIN_FIXES and t[piece[-1]] - t[piece[0]] >= min_duration_s:
            segments.append(kept[piece])
    return segments


def resample(
    time_s: ArrayLike,
    enu: ArrayLike,
    fps: float,
    *,
    smoothing: float | None = DEFAULT_SMOOTHING_S,
    name: str = "",
) -> Trajectory:
    """A smooth trajectory through the fixes of one segment, sampled at ``fps``.

    Each axis is fitted with a cubic smoothing spline (C2: continuous acceleration, so the
    resampled motion has no corner at the fixes) minimising
    ``sum_i w_i (y_i - f(t_i))**2 + lam * integral f''(t)**2 dt`` with ``w_i`` [s] the mean of
    the intervals before and after fix ``i``: the sum then approximates an integral over time, so
    the fit does not depend on the fix rate. Its response to a sinusoid of angular frequency
    ``omega`` is then ``1 / (1 + lam * omega**4)``: ``lam = (smoothing / (2 pi))**4`` halves a
    sinusoid of period ``smoothing``, passes slower motion and damps faster jitter.

    Parameters
    ----------
    time_s : array_like, shape (M,)
        Fix times [s], strictly increasing, at least 5 fixes.
    enu : array_like, shape (M, 3)
        Fix positions [m] in the world (ENU) frame.
    fps : float
        Output sample rate [Hz].
    smoothing : float or None
        Half-amplitude period [s] of the smoothing (see above); 0 interpolates the fixes exactly
        (natural cubic spline); None picks ``lam`` per axis by generalised cross-validation.
    name : str
        Name of the trajectory.

    Returns
    -------
    Trajectory
        Samples at ``t = arange(n) / fps`` [s] from the first fix (t = 0) to the last, positions
        [m] and velocities [m/s] (the spline's derivative) in the world frame.
    """
    t, xyz = _check_fixes(time_s, enu)
    fps = positive_float(fps, "fps")
    if t.size < MIN_FIXES:
        raise ValueError(f"'time_s' must hold at least {MIN_FIXES} fixes: got {t.size}")
    lam = None if smoothing is None else (check_smoothing(smoothing) / math.tau) ** 4
    x = t - t[0]
    weights = np.gradient(x)  # mean interval either side of each fix [s]
    # The 1e-9 keeps the last fix when the duration is a whole number of frames.
    grid = np.arange(math.floor(x[-1] * fps + 1e-9) + 1) / fps
    if lam is None:
        return _resample_gcv(x, xyz, weights, grid, fps, name)
    spline = smoothing_spline(x, xyz, weights, lam)
    return Trajectory(
        t=grid, position=spline(grid), velocity=spline.derivative(grid), fps=fps, name=name
    )


def _resample_gcv(
    x: FloatArray, xyz: FloatArray, weights: FloatArray, grid: FloatArray, fps: float, name: str
) -> Trajectory:
    """:func:`resample` with ``lam`` per axis by generalised cross-validation (scipy's)."""
    # scipy.interpolate (with scipy.optimize) is a fifth of a second to import: only here.
    from scipy.interpolate import make_smoothing_spline

    position = np.empty((grid.size, 3))
    velocity = np.empty((grid.size, 3))
    for axis in range(3):  # per axis: scipy < 1.13 has no batched axis argument
        spline = make_smoothing_spline(x, xyz[:, axis], w=weights, lam=None)
        position[:, axis] = spline(grid)
        velocity[:, axis] = spline.derivative()(grid)
    return Trajectory(t=grid, position=position, velocity=velocity, fps=fps, name=name)


def load_trajectories(
    path: str | os.PathLike[str],
    fps: float = DEFAULT_FPS,
    *,
    min_duration_s: float = 10.0,
    smoothing: float | None = DEFAULT_SMOOTHING_S,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
    **cleaning: float,
) -> list[Trajectory]:
    """Read a track file and return its good segments as smooth trajectories.

    All segments of one file share one ENU frame, centred on the file's first fix.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.fit``, ``.gpx`` or ``.csv`` track (see :func:`read_track`).
    fps : float
        Sample rate [Hz] of the trajectories.
    min_duration_s : float
        Shortest segment kept [s].
    smoothing : float or None
        Smoothing period [s] of :func:`resample`.
    max_gap_s : float
        Longest time between fixes inside a segment [s] (:func:`split_segments`); raise it for
        devices that record sparsely (a Garmin in smart recording logs every ~6 s).
    **cleaning : float
        ``pause_speed``, ``min_pause_s``, ``max_speed`` of :func:`split_segments`.

    Returns
    -------
    list of Trajectory
        In time order, named ``<file>#<session>/seg<k>``, e.g. ``nick.fit#0/seg2``; each starts at
        t = 0.

    Raises
    ------
    TrackError
        If the file cannot be read or no segment is long enough.

    Notes
    -----
    A regular file is read once per version (its path, size and modification time) and
    settings in a process: a later call gets the same trajectories (a new list; their arrays are
    read-only) and the warnings of the first read again. An evaluation, a plan check or a test
    session that names the shipped tracks many times decodes each FIT file once.
    """
    try:
        st = os.stat(path)
    except OSError:
        st = None
    if st is None or not stat.S_ISREG(st.st_mode):  # the reader says what is wrong
        return _load(path, fps, min_duration_s, smoothing, max_gap_s, **cleaning)
    trajectories, caught = _load_version(
        str(Path(path).resolve()), st.st_mtime_ns, st.st_size, float(fps), float(min_duration_s),
        None if smoothing is None else float(smoothing), float(max_gap_s),
        tuple(sorted(cleaning.items())),
    )  # fmt: skip
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    return list(trajectories)


@functools.lru_cache(maxsize=16)
def _load_version(
    path: str,
    mtime_ns: int,
    size: int,
    fps: float,
    min_duration_s: float,
    smoothing: float | None,
    max_gap_s: float,
    cleaning: tuple[tuple[str, float], ...],
) -> tuple[tuple[Trajectory, ...], tuple[warnings.WarningMessage, ...]]:
    """:func:`load_trajectories` of one file version (the cache key) and its warnings."""
    del mtime_ns, size  # the cache key: a file rewritten since is read again
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = _load(path, fps, min_duration_s, smoothing, max_gap_s, **dict(cleaning))
    for traj in out:  # shared by every caller from now on
        for arr in (traj.t, traj.position, traj.velocity):
            arr.setflags(write=False)
    return tuple(out), tuple(caught)


def _load(
    path: str | os.PathLike[str],
    fps: float,
    min_duration_s: float,
    smoothing: float | None,
    max_gap_s: float,
    **cleaning: float,
) -> list[Trajectory]:
    """:func:`load_trajectories` without the cache."""
    raws = read_track(path)
    ref = _first_fix(raws[0])
    out = []
    for raw in raws:
        enu = to_enu(raw, ref)
        segments = split_segments(
            raw.time_s, enu, min_duration_s=min_duration_s, max_gap_s=max_gap_s, **cleaning
        )
        for k, idx in enumerate(segments):
            out.append(
                resample(
                    raw.time_s[idx],
                    enu[idx],
                    fps,
                    smoothing=smoothing,
                    name=f"{raw.source}/seg{k}",
                )
            )
    if not out:
        fixes = sum(len(raw) for raw in raws)
        raise TrackError(
            f"{path}: no usable segment of at least {min_duration_s:g} s ({fixes} fixes)"
        )
    return out


def _first_fix(raw: RawTrack) -> tuple[float, float, float]:
    return float(raw.lat_deg[0]), float(raw.lon_deg[0]), float(raw.alt_m[0])


def _check_fixes(time_s: ArrayLike, enu: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Validated fix times (N,) [s] and ENU positions (N, 3) [m]."""
    t = as_finite(time_s, "time_s")
    pos = as_vectors(enu, "enu")
    if t.ndim != 1 or pos.shape != (t.shape[0], 3):
        raise ValueError(f"'time_s' (N,) and 'enu' (N, 3) disagree: {t.shape} vs {pos.shape}")
    if (np.diff(t) <= 0).any():
        i = int(np.argmax(np.diff(t) <= 0))
        raise ValueError(f"'time_s' must strictly increase: {t[i]!r} then {t[i + 1]!r}")
    return t, pos


def _glitches(t: FloatArray, xy: FloatArray, max_speed: float) -> BoolArray:
    """See :func:`find_glitches`; ``t`` (N,) [s], ``xy`` (N, 2) east-north [m]."""
    glitch = np.zeros(t.shape, dtype=bool)
    if t.size < 3:
        return glitch
    fast = _speeds(t, xy) > max_speed
    bypass = np.hypot(*(xy[2:] - xy[:-2]).T) / (t[2:] - t[:-2])
    glitch[1:-1] = fast[:-1] & fast[1:] & (bypass <= max_speed)
    return glitch


def _speeds(t: FloatArray, xy: FloatArray) -> FloatArray:
    """Horizontal speed [m/s] of each step between consecutive fixes, shape (N-1,)."""
    return np.hypot(*np.diff(xy, axis=0).T) / np.diff(t)


def _pause_steps(t: FloatArray, slow: BoolArray, min_pause_s: float) -> BoolArray:
    """Steps (N-1,) in runs of ``slow`` steps spanning at least ``min_pause_s`` [s]."""
    edges = np.diff(np.concatenate([[0], slow.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    if starts.size == 0:
        return slow
    # The run of steps starts[j]..stops[j]-1 spans fixes starts[j]..stops[j].
    long = t[stops] - t[starts] >= min_pause_s
    run = np.maximum(np.cumsum(edges[:-1] == 1) - 1, 0)  # the run each slow step belongs to
    return slow & long[run]

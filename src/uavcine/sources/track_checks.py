"""The checks every track reader applies to the columns it read, before the fixes are used.

A fix with a position (finite latitude and longitude; a record without one is skipped by
:func:`uavcine.sources.raw_track.build_track`, as devices log them before their first fix) must
have

* a latitude in [-90, 90] and a longitude in [-180, 180] degrees;
* a finite time within :data:`MAX_TRACK_TIME_S` of 0 (Unix time up to the year 2100, or a
  file's own clock): ``t = 1e308`` is not a time;
* an altitude that is missing (NaN) or finite within :data:`MAX_ALTITUDE_M` (100 km: no
  subject a drone films is higher, and ENU conversion of 1e308 m overflows);
* with ``strict`` (a CSV: a file's own clock, written by hand or a script), a time later than
  the fix before it. Device files are not held to it: a FIT file steps back now and then (the
  fenix2 multisport file, by 1 s at a session change) and repeats a fix at every timer
  stop/start; the readers sort their fixes and keep a repeated one once.

and a track must keep at least :data:`MIN_FIXES` distinct fixes (:func:`check_enough_fixes`):
the smoothing spline that every tool resamples a track with needs them. Each failure is a
:class:`~uavcine.sources.raw_track.TrackError` of one line naming the file, the row (``line 7``,
``point 3``, ``record 12``) and field, and the value: ``ride.gpx: point 3: 'lat' out of
[-90, 90]: -999.0``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from uavcine.sources.raw_track import RawTrack, TrackError
from uavcine.util.validation import FloatArray

__all__ = ["MAX_ALTITUDE_M", "MAX_TRACK_TIME_S", "MIN_FIXES", "check_columns", "check_enough_fixes"]

#: Largest |altitude| of a fix [m] (100 km).
MAX_ALTITUDE_M = 100_000.0
#: Largest |time| of a fix [s]: 2100-01-01 in Unix time.
MAX_TRACK_TIME_S = 4_102_444_800.0
#: Fewest distinct fixes a track needs (scipy's make_smoothing_spline, which resamples it).
MIN_FIXES = 5


def check_columns(
    path: str | os.PathLike[str],
    t: FloatArray,
    lat: FloatArray,
    lon: FloatArray,
    alt: FloatArray,
    *,
    row: str,
    numbers: Sequence[int] | np.ndarray | None = None,
    strict: bool = False,
    time_name: str = "time",
) -> None:
    """Refuse the first bad fix of the columns a reader read (module docstring).

    Parameters
    ----------
    path : path
        The file, for the message.
    t, lat, lon, alt : ndarray, shape (N,)
        Time [s], latitude and longitude [deg], altitude [m] (NaN: missing), in file order.
    row : str
        What a row is called in the file (``line``, ``point``, ``record``).
    numbers : sequence of int, shape (N,), optional
        Each row's number in the file (default 1, 2, ...).
    strict : bool
        Times must strictly increase in file order (else their order is not checked).
    time_name : str
        The time field's name in the file (``t`` for a CSV).

    Raises
    ------
    TrackError
        ``file: <row> <n>: '<field>' ...: <value>``.
    """
    n = np.arange(1, t.size + 1) if numbers is None else np.asarray(numbers)
    has = np.isfinite(lat) & np.isfinite(lon)
    # Every row a fix (a CSV, most GPX): no index arrays, the columns are checked in place.
    fix: slice | np.ndarray = slice(None) if has.all() else np.flatnonzero(has)
    del has

    def where(k: int) -> int:  # the row of the k-th checked value
        return k if isinstance(fix, slice) else int(fix[k])

    def fail(i: int, field: str, problem: str, value: float) -> TrackError:
        return TrackError(f"{path}: {row} {n[i]}: '{field}' {problem}: {value!r}")

    for field, values, limit in (("lat", lat, 90.0), ("lon", lon, 180.0)):
        bad = np.abs(values[fix]) > limit
        if bad.any():
            i = where(int(np.argmax(bad)))
            raise fail(i, field, f"out of [-{limit:g}, {limit:g}]", float(values[i]))
    with np.errstate(invalid="ignore"):
        bad_t = ~(np.abs(t[fix]) <= MAX_TRACK_TIME_S)  # NaN fails too
    if bad_t.any():
        i = where(int(np.argmax(bad_t)))
        raise fail(
            i, time_name, f"must be a finite time within {MAX_TRACK_TIME_S:.0f} s", float(t[i])
        )
    bad_alt = np.abs(alt[fix]) > MAX_ALTITUDE_M  # NaN (missing) passes
    if bad_alt.any():
        i = where(int(np.argmax(bad_alt)))
        raise fail(i, "alt", f"out of [-{MAX_ALTITUDE_M:g}, {MAX_ALTITUDE_M:g}] m", float(alt[i]))
    back = np.diff(t[fix]) <= 0
    if strict and back.any():
        k = int(np.argmax(back))
        i, before = where(k + 1), where(k)
        raise TrackError(
            f"{path}: {row} {n[i]}: '{time_name}' must strictly increase: {float(t[i])!r} after "
            f"{float(t[before])!r} ({row} {n[before]})"
        )


def check_enough_fixes(path: str | os.PathLike[str], tracks: Sequence[RawTrack]) -> None:
    """Refuse a file whose tracks together keep fewer than :data:`MIN_FIXES` fixes: nothing can
    be resampled from it (one row, or all rows at one time, or two rows).

    Raises
    ------
    TrackError
        ``file: only 2 distinct fixes (at least 5 are needed ...)``.
    """
    fixes = sum(len(tr) for tr in tracks)
    if fixes < MIN_FIXES:
        what = "fix" if fixes == 1 else "fixes"
        raise TrackError(
            f"{path}: only {fixes} {what} with a position and a distinct time (at least "
            f"{MIN_FIXES} are needed to resample a track)"
        )

"""Readers for recorded target tracks: FIT (bike computers, watches), GPX and CSV.

Every reader returns the fixes as :class:`RawTrack` objects in geodetic coordinates (WGS84
latitude/longitude in degrees, altitude in metres), with time in seconds since the track's first
fix. Conversion to the local metric frame, cleaning and resampling live in
:mod:`uavcine.sources.tracks`.

Problems with the file itself raise :class:`TrackError` (a ``ValueError``) with a one-line message
that starts with the file; a FIT file cut short is used up to the cut with one
:class:`TrackWarning`.
"""

from __future__ import annotations

import array
import csv
import dataclasses
import itertools
import os
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from datetime import UTC, datetime
from importlib import resources
from itertools import compress
from pathlib import Path
from typing import Any, cast

import gpxpy
import gpxpy.gpx
import numpy as np

from uavcine.sources.altref import AltRef
from uavcine.sources.nmea import NMEA_SUFFIXES, looks_like_nmea, read_nmea
from uavcine.sources.raw_track import RawTrack, TrackError, TrackWarning, build_track
from uavcine.sources.track_checks import check_columns, check_enough_fixes
from uavcine.util.loader import regular_file
from uavcine.util.validation import FloatArray

__all__ = [
    "RawTrack",
    "TrackError",
    "TrackWarning",
    "build_track",
    "data_path",
    "read_track",
    "shipped_tracks",
]

#: FIT stores latitude/longitude as signed 32-bit "semicircles": 2**31 semicircles = 180 degrees.
SEMICIRCLE_TO_DEG = 180.0 / 2**31

_CSV_REQUIRED = ("t", "lat", "lon")

#: A CSV ``t`` column beyond this (2001-09-09) is Unix time (UTC); below, the file's own clock.
_UNIX_AFTER_S = 1e9


def read_track(path: str | os.PathLike[str]) -> list[RawTrack]:
    """Read the tracks recorded in a ``.fit``, ``.gpx`` or ``.csv`` file.

    Parameters
    ----------
    path : str or os.PathLike
        The file; its suffix (case-insensitive) selects the reader. A CSV file needs a header
        with columns ``t`` [s], ``lat`` [deg], ``lon`` [deg] and optionally ``alt`` [m].

    Returns
    -------
    list of RawTrack
        One per FIT session (a multisport file gives one per leg, in time order), one per GPX
        track with timed points, or one for a CSV file. Track sources are ``<name>#<index>``
        with the index of the session/track in the file.

    Raises
    ------
    TrackError
        If the file is missing, has an unknown suffix, is not a track of its format, or has no
        usable fix.

    Warns
    -----
    TrackWarning
        Once, if a FIT file is cut short or corrupt: the records decoded before the damage are
        used.

    Examples
    --------
    >>> bolt = data_path("elemnt-bolt-no-application-id-inside-developer-data-id.fit")
    >>> (track,) = read_track(bolt)
    >>> len(track), track.duration_s, track.sport
    (131, 130.0, 'cycling')
    """
    file = Path(path)
    reader = _READERS.get(file.suffix.lower())
    # NMEA logs are saved as .nmea, .log, .txt or anything: also recognised by content.
    nmea = file.suffix.lower() in NMEA_SUFFIXES or (file.is_file() and looks_like_nmea(file))
    if reader is None and nmea:
        reader = read_nmea
    if reader is None:
        known = ", ".join(sorted([*_READERS, ".log", ".nmea", ".txt"]))
        raise TrackError(f"{file}: unknown track format {file.suffix!r} (expected one of {known})")
    regular_file(file, what="track", error=TrackError)  # a FIFO would block the reader
    tracks = reader(file)
    check_enough_fixes(file, tracks)
    return tracks


def data_path(name: str) -> Path:
    """Path of a track file shipped with the package (``uavcine/data/tracks/<name>``).

    Raises
    ------
    TrackError
        If no shipped track has that name.
    """
    path = _tracks_dir() / name
    if not path.is_file():
        known = ", ".join(p.name for p in shipped_tracks())
        raise TrackError(f"{name}: not a shipped track (shipped: {known})")
    return path


def shipped_tracks() -> list[Path]:
    """The FIT tracks shipped with the package (``uavcine/data/tracks/*.fit``), sorted by name."""
    return sorted(p for p in _tracks_dir().iterdir() if p.suffix.lower() == ".fit")


def _tracks_dir() -> Path:
    # The package is installed from a directory (pip/editable), so the resource is a real path.
    return Path(str(resources.files("uavcine").joinpath("data", "tracks")))


# --- FIT -------------------------------------------------------------------------------------


def _read_fit(path: Path) -> list[RawTrack]:
    # Here, not with the module: a replay of a DJI log against a GPX subject reads no FIT file.
    from garmin_fit_sdk import Decoder, Stream

    stream = Stream.from_byte_array(bytearray(path.read_bytes()))
    if not Decoder(stream).is_fit():
        raise TrackError(f"{path}: not a FIT file (no valid FIT file header)")
    stream.reset()
    # Decoder.check_integrity() is not used: it rejects valid files whose optional header CRC is 0
    # (Edge810). read() reports damage in `errors` and still returns every message decoded before
    # it. Component expansion would only copy altitude/speed into enhanced_altitude/enhanced_speed
    # (same values on every shipped file) at ~25 % of the decoding time; enhanced fields a device
    # stores itself are still decoded, and preferred. Heart-rate merging is not needed.
    decoded, errors = Decoder(stream).read(expand_components=False, merge_heart_rates=False)
    # The SDK types messages as TypedDicts; they are read here by field names held in variables.
    messages = cast("Mapping[str, Any]", decoded)
    records: Sequence[Mapping[str, Any]] = messages.get("record_mesgs", [])
    tracks, n_fixes = _fit_tracks(path, records, messages)
    reason = _one_line(errors[0]) if errors else ""
    if not tracks:
        if errors:
            raise TrackError(f"{path}: FIT data unreadable before any fix ({reason})")
        raise TrackError(f"{path}: no position records ({len(records)} records, none with a fix)")
    if errors:
        warnings.warn(
            TrackWarning(
                f"{path}: FIT file cut short or corrupt after {len(records)} records ({reason}); "
                f"kept the {n_fixes} records with a position decoded before it"
            ),
            stacklevel=3,
        )
    return tracks


def _fit_tracks(
    path: Path, records: Sequence[Mapping[str, Any]], messages: Mapping[str, Any]
) -> tuple[list[RawTrack], int]:
    """Split the decoded records into sessions; also return the number of records with a fix."""
    # The one unavoidable per-record loop: the SDK returns a list of dicts.
    t = np.array([_unix_s(r.get("timestamp")) for r in records], dtype=np.float64)
    lat = _fit_column(records, "position_lat") * SEMICIRCLE_TO_DEG
    lon = _fit_column(records, "position_long") * SEMICIRCLE_TO_DEG
    alt = _prefer(_fit_column(records, "enhanced_altitude"), _fit_column(records, "altitude"))
    speed = _prefer(_fit_column(records, "enhanced_speed"), _fit_column(records, "speed"))
    n_fixes = int((np.isfinite(lat) & np.isfinite(lon)).sum())
    check_columns(path, t, lat, lon, alt, row="record")

    sessions = _sorted_sessions(messages.get("session_mesgs", []))
    if sessions:
        starts = np.array([start for start, _ in sessions], dtype=np.float64)
        sports = [sport for _, sport in sessions]
        # A record belongs to the last session started at or before it; records before the first
        # start go to the first session. Session end times are not used: the fenix2 multisport
        # file's first session has a start_time 45 min after its first record (its lap and the
        # session's own timestamp - total_elapsed_time agree on the earlier start).
        index = np.clip(np.searchsorted(starts, t, side="right") - 1, 0, None)
    else:  # a file cut before its session messages (nick.fit): one track
        sports = [_sport(messages.get("sport_mesgs", []) or messages.get("lap_mesgs", []))]
        index = np.zeros(t.shape, dtype=np.intp)

    tracks = []
    for k, sport in enumerate(sports):
        sel = index == k
        track = build_track(
            t[sel], lat[sel], lon[sel], alt[sel], speed[sel], f"{path.name}#{k}", sport
        )
        if track is not None:
            tracks.append(track)
    return tracks, n_fixes


def _fit_column(records: Sequence[Mapping[str, Any]], key: str) -> FloatArray:
    # Missing fields and the SDK's None for "invalid" values both become NaN.
    return np.array([r.get(key) for r in records], dtype=np.float64)


def _prefer(first: FloatArray, fallback: FloatArray) -> FloatArray:
    return np.where(np.isfinite(first), first, fallback)


def _sorted_sessions(sessions: Sequence[Mapping[str, Any]]) -> list[tuple[float, str | None]]:
    """(start [unix s], sport) of each session with a known start, sorted by start."""
    out = []
    for s in sessions:
        start = _unix_s(s.get("start_time"))
        if not np.isfinite(start):  # fall back on the end time minus the elapsed time
            start = _unix_s(s.get("timestamp")) - float(s.get("total_elapsed_time") or 0.0)
        if np.isfinite(start):
            out.append((start, _sport([s])))
    return sorted(out, key=lambda item: item[0])


def _sport(messages: Sequence[Mapping[str, Any]]) -> str | None:
    for mesg in messages:
        if mesg.get("sport") is not None:
            return str(mesg["sport"])
    return None


# --- GPX -------------------------------------------------------------------------------------


def _read_gpx(path: Path) -> list[RawTrack]:
    text = _read_text(path)
    try:
        gpx = gpxpy.parse(text)
    except (gpxpy.gpx.GPXException, ValueError) as exc:
        raise TrackError(f"{path}: not a GPX file ({_one_line(exc)})") from None
    tracks = []
    seen = 0  # track points before this <trk>, to number the points of the file from 1
    for k, trk in enumerate(gpx.tracks):
        # Segments of one <trk> are concatenated: the gap between them is split off later.
        every = [p for seg in trk.segments for p in seg.points]
        timed = [i for i, p in enumerate(every) if p.time is not None]
        numbers = np.array(timed, dtype=np.intp) + seen + 1
        seen += len(every)
        points = [every[i] for i in timed]
        if not points:
            continue
        t = np.array([_unix_s(p.time) for p in points], dtype=np.float64)
        lat = np.array([p.latitude for p in points], dtype=np.float64)
        lon = np.array([p.longitude for p in points], dtype=np.float64)
        alt = np.array([p.elevation for p in points], dtype=np.float64)
        check_columns(path, t, lat, lon, alt, row="point", numbers=numbers)
        track = build_track(
            t,
            lat,
            lon,
            alt,
            None,
            f"{path.name}#{k}",
            trk.type or None,
        )
        if track is not None:
            tracks.append(track)
    if not tracks:
        n = gpx.get_track_points_no()
        raise TrackError(f"{path}: no GPX track points with a time ({n} track points in the file)")
    return tracks


# --- CSV -------------------------------------------------------------------------------------


#: Data rows a CSV track is parsed in at a time: the text of one block (a few MB) is all that is
#: held besides the typed columns, so a 50 MB track peaks near its columns' size, not 18x the
#: file (issue 19: a list of 1 M rows of strings).
_CSV_BLOCK_ROWS = 10_000


def _read_csv(path: Path) -> list[RawTrack]:
    try:
        with path.open(encoding="utf-8-sig", newline="") as fh:
            t, lat, lon, alt, lines = _csv_columns(path, csv.reader(fh))
    except UnicodeDecodeError as exc:
        raise TrackError(
            f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})"
        ) from None
    # A hand-written file: its times must strictly increase (no device repeats a fix there).
    check_columns(path, t, lat, lon, alt, row="line", numbers=lines, strict=True, time_name="t")
    # No spec says what a CSV 'alt' is measured from: the replay names its assumption.
    track = build_track(t, lat, lon, alt, None, f"{path.name}#0", None, alt_ref=AltRef.UNKNOWN)
    if track is None:  # every row is a finite fix in range, so all of them are at (0, 0)
        raise TrackError(
            f"{path}: no usable fix: all {len(t)} rows are at lat 0, lon 0 (what a receiver "
            "logs before its first fix)"
        )
    if not track.start_unix_s > _UNIX_AFTER_S:  # 't' on the file's own clock, not Unix time
        track = dataclasses.replace(track, start_unix_s=float("nan"))
    return [track]


def _csv_columns(
    path: Path, reader: Iterator[list[str]]
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, np.ndarray]:
    """The columns t, lat, lon, alt (N,) of a CSV track and each row's line number, parsed in
    blocks of :data:`_CSV_BLOCK_ROWS` rows."""
    first = next(reader, None)
    if first is None:
        raise TrackError(f"{path}: empty CSV file (expected a header 't,lat,lon[,alt]')")
    header = [name.strip().lower() for name in first]
    missing = [name for name in _CSV_REQUIRED if name not in header]
    if missing:
        raise TrackError(f"{path}: CSV header lacks column(s) {', '.join(missing)}: {first}")
    names = [*_CSV_REQUIRED, *(["alt"] if "alt" in header else [])]
    # Growable typed buffers (numpy views them without a copy at the end): the columns are
    # held once, not once in blocks and again concatenated.
    cols = {name: array.array("d") for name in names}
    line_buf = array.array("i")  # C int line numbers (2^31 lines: a file of ~100 GB)
    next_line = 2  # 1-based, the header is line 1
    while block := list(itertools.islice(reader, _CSV_BLOCK_ROWS)):
        values, lines = _csv_block(path, block, header, names, next_line)
        next_line += len(block)
        for name in names:
            cols[name].frombytes(values[name].tobytes())
        line_buf.frombytes(lines.astype(np.intc).tobytes())
    if not line_buf:
        raise TrackError(f"{path}: CSV file has a header but no data rows")
    t, lat, lon = (np.frombuffer(cols[name], dtype=np.float64) for name in _CSV_REQUIRED)
    # An empty alt cell is a missing altitude (filled like a FIT record without one).
    alt = (
        np.frombuffer(cols["alt"], dtype=np.float64) if "alt" in names else np.full(t.shape, np.nan)
    )
    return t, lat, lon, alt, np.frombuffer(line_buf, dtype=np.intc)


def _csv_block(
    path: Path, body: list[list[str]], header: list[str], names: list[str], first_line: int
) -> tuple[dict[str, FloatArray], np.ndarray]:
    """One block of data rows as float columns, and the line numbers of its non-blank rows."""
    lengths = np.fromiter(map(len, body), dtype=np.intp, count=len(body))
    line_no = np.arange(first_line, first_line + len(body))
    filled = lengths > 0  # csv.reader yields [] for blank lines
    ragged = filled & (lengths != len(header))
    if ragged.any():
        i = int(np.argmax(ragged))
        raise TrackError(
            f"{path}: line {line_no[i]} has {lengths[i]} fields, the header has {len(header)}"
        )
    lines = line_no[filled]
    if not filled.any():
        return {name: np.empty(0) for name in names}, lines
    table = np.array(list(compress(body, filled)), dtype=str)
    cols = {
        name: _csv_column(
            path, table[:, header.index(name)], name, lines, "nan" if name == "alt" else None
        )
        for name in names
    }
    return cols, lines


def _csv_column(
    path: Path, cells: np.ndarray, name: str, lines: np.ndarray, empty: str | None
) -> FloatArray:
    cells = np.char.strip(cells)
    if empty is not None:
        cells = np.where(cells == "", empty, cells)
    try:
        values = cells.astype(np.float64)
    except ValueError:
        # Error path only: find the first cell that does not parse, to name its line.
        i = next(i for i, cell in enumerate(cells) if not _parses(str(cell)))
        raise TrackError(
            f"{path}: line {lines[i]}: '{name}' is not a number: {str(cells[i])!r}"
        ) from None
    bad = ~np.isfinite(values) if empty is None else np.isinf(values)
    if bad.any():
        i = int(np.argmax(bad))
        raise TrackError(f"{path}: line {lines[i]}: '{name}' must be finite: {str(cells[i])!r}")
    return values


def _parses(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


# --- shared ----------------------------------------------------------------------------------


def _unix_s(value: object) -> float:
    """Seconds since 1970-01-01 UTC of a timestamp; NaN for None. Naive times are taken as UTC."""
    if isinstance(value, datetime):
        return (value if value.tzinfo else value.replace(tzinfo=UTC)).timestamp()
    return float("nan")


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise TrackError(
            f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})"
        ) from None


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


_READERS: dict[str, Callable[[Path], list[RawTrack]]] = {
    ".fit": _read_fit,
    ".gpx": _read_gpx,
    ".csv": _read_csv,
}

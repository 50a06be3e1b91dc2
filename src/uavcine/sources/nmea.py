"""NMEA 0183 logs (``.nmea``, ``.log``, ``.txt``) as a track format, through pynmea2.

Sentences read: ``GGA`` (time of day, position, altitude above mean sea level and the geoid
separation, ellipsoid minus mean sea level, kept per fix; fix quality 0 is skipped), ``RMC``
(time of day, position, **date**; status ``V`` is skipped) and ``GLL`` (time of day, position;
status ``V`` skipped), from any talker (``$GP``, ``$GN``, ``$GL``, ...). The
sentences of one epoch (same time of day) give one fix: its position from the first sentence, its
altitude from a GGA. Sentences with a bad checksum, or that do not parse, are skipped and counted
(one :class:`~uavcine.sources.readers.TrackWarning`). Dates come from RMC: a fix takes the date
of the nearest RMC before it (or the first one, for fixes before any), and a time of day that
steps back by more than 12 h with no new date is the next day. A log without any RMC date is read
with times of day only (``start_unix_s`` is NaN) and one warning saying so.

:func:`looks_like_nmea` recognises the format by content (the first non-empty lines start with
``$`` and a talker and sentence id), for files whose extension says nothing.
"""

from __future__ import annotations

import re
import warnings
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pynmea2  # type: ignore[import-untyped]

from uavcine.sources.altref import AltRef
from uavcine.sources.raw_track import RawTrack, TrackError, TrackWarning, build_track
from uavcine.sources.track_checks import check_columns

__all__ = ["NMEA_SUFFIXES", "looks_like_nmea", "read_nmea"]

#: Extensions NMEA logs are saved under (``.log`` and ``.txt`` are checked by content).
NMEA_SUFFIXES = (".nmea", ".log", ".txt")

_SENTENCE = re.compile(rb"^\s*[$!][A-Z]{2}[A-Z]{3},")
_DAY_S = 86400.0


def looks_like_nmea(path: str | Path, *, lines: int = 20) -> bool:
    """True when most of the first non-empty ``lines`` lines of the file are NMEA sentences."""
    try:
        with Path(path).open("rb") as fh:
            head = [ln for ln in fh.read(8192).splitlines() if ln.strip()][:lines]
    except OSError:
        return False
    if not head:
        return False
    hits = sum(bool(_SENTENCE.match(ln)) for ln in head)
    return hits >= max(1, len(head) // 2)


def read_nmea(path: str | Path) -> list[RawTrack]:
    """Read an NMEA 0183 log (GGA, RMC, GLL sentences) as one track.

    Raises
    ------
    TrackError
        If the file is not text, holds no NMEA sentence, or no fix.
    """
    file = Path(path)
    try:
        text = file.read_text(encoding="ascii", errors="strict")
    except UnicodeDecodeError as exc:
        raise TrackError(f"{file}: not an NMEA text log (byte {exc.start} is not ASCII)") from None
    tod: list[float] = []  # time of day [s]
    lat: list[float] = []
    lon: list[float] = []
    alt: list[float] = []
    sep: list[float] = []  # geoid separation [m]
    dates: list[tuple[int, float]] = []  # (fix index when the date was seen, midnight Unix s)
    bad = sentences = 0
    for line in text.splitlines():
        line = line.strip()
        if not line.startswith(("$", "!")):
            continue
        try:
            msg = pynmea2.parse(line, check=True)
        except (pynmea2.ParseError, ValueError, AttributeError):
            bad += 1
            continue
        sentences += 1
        kind = msg.sentence_type
        if kind not in ("GGA", "RMC", "GLL") or msg.timestamp is None:
            continue
        if kind == "GGA" and not _int(msg.gps_qual):
            continue
        if kind in ("RMC", "GLL") and msg.status != "A":
            continue
        if kind == "RMC" and msg.datestamp is not None:
            day = datetime(msg.datestamp.year, msg.datestamp.month, msg.datestamp.day, tzinfo=UTC)
            dates.append((len(tod), day.timestamp()))
        ts = msg.timestamp
        t = ts.hour * 3600 + ts.minute * 60 + ts.second + ts.microsecond * 1e-6
        la, lo = _float(msg.latitude), _float(msg.longitude)
        height = _float(msg.altitude) if kind == "GGA" else float("nan")
        geoid = _float(msg.geo_sep) if kind == "GGA" else float("nan")
        if tod and t == tod[-1]:  # another sentence of the same epoch
            if np.isnan(alt[-1]):
                alt[-1], sep[-1] = height, geoid
            continue
        tod.append(t)
        lat.append(la)
        lon.append(lo)
        alt.append(height)
        sep.append(geoid)
    if sentences == 0:
        raise TrackError(f"{file}: no NMEA 0183 sentence ({bad} lines that do not parse)")
    if bad:
        warnings.warn(
            TrackWarning(f"{file}: skipped {bad} NMEA sentences with a bad checksum or syntax"),
            stacklevel=3,
        )
    if not tod:
        raise TrackError(f"{file}: no GGA, RMC or GLL fix in {sentences} NMEA sentences")
    t = _unwrap_days(np.array(tod))
    if dates:
        idx = np.array([i for i, _ in dates])
        midnight = np.array([d for _, d in dates])
        # The date of the last RMC at or before each fix (the first RMC for earlier fixes),
        # minus the days already counted by the unwrapping at that RMC's fix.
        which = np.clip(np.searchsorted(idx, np.arange(t.size), side="right") - 1, 0, None)
        at = np.minimum(idx[which], t.size - 1)
        t_unix = midnight[which] + t - np.floor(t[at] / _DAY_S) * _DAY_S
    else:
        warnings.warn(
            TrackWarning(
                f"{file}: no RMC sentence with a date: times are UTC times of day on an unknown "
                "date (align with --offset)"
            ),
            stacklevel=3,
        )
        t_unix = t
    lat_a, lon_a, alt_a = np.array(lat), np.array(lon), np.array(alt)
    check_columns(file, t_unix, lat_a, lon_a, alt_a, row="fix")  # fixes (epochs) from 1
    track = build_track(
        t_unix,
        lat_a,
        lon_a,
        alt_a,
        None,
        f"{file.name}#0",
        None,
        alt_ref=AltRef.AMSL,
        undulation=np.array(sep),
    )
    if track is None:
        raise TrackError(f"{file}: no valid position in {len(tod)} NMEA fixes")
    if not dates:
        track = RawTrack(
            track.time_s,
            track.lat_deg,
            track.lon_deg,
            track.alt_m,
            track.source,
            None,
            None,
            alt_ref=track.alt_ref,
            undulation_m=track.undulation_m,
        )
    return [track]


def _unwrap_days(tod: np.ndarray) -> np.ndarray:
    """Times of day (N,) [s] made increasing across midnight (a step back of > 12 h)."""
    back = np.diff(tod, prepend=tod[0]) < -_DAY_S / 2
    return tod + np.cumsum(back) * _DAY_S


def _float(value: object) -> float:
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return float("nan")


def _int(value: object) -> int:
    try:
        return int(value)  # type: ignore[call-overload]
    except (TypeError, ValueError):
        return 0

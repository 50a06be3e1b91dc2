"""A recorded track as read from a file, before cleaning: the type every track reader returns
(FIT, GPX, CSV in :mod:`uavcine.sources.readers`, NMEA in :mod:`uavcine.sources.nmea`), its
errors, and :func:`build_track`, which checks and assembles one from the file's columns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavcine.sources.altref import AltRef
from uavcine.util.validation import FloatArray

__all__ = [
    "DEFAULT_MAX_GAP_S",
    "RawTrack",
    "TrackError",
    "TrackWarning",
    "build_track",
    "fill_gaps",
]

#: Default longest time between fixes inside a segment [s] (the track cleaning of
#: :mod:`uavcine.sources.tracks`): 1 Hz recording with a few fixes missing. Sparse recorders
#: (Garmin smart recording, ~6 s) need more. Here, in the light module, so that the parameter
#: table (and the on-line monitor) can name it without importing the track readers.
DEFAULT_MAX_GAP_S = 5.0


class TrackError(ValueError):
    """A track file that cannot be used; the one-line message starts with the file."""


class TrackWarning(UserWarning):
    """A track file that is used only in part (e.g. a FIT file cut short)."""


@dataclass(frozen=True, slots=True)
class RawTrack:
    """The fixes of one recorded track (one FIT session, one GPX track, one CSV file).

    Fixes are in time order with strictly increasing times; fixes without a position are not
    included. A fix repeated with the same timestamp (Garmin devices write one at every timer
    stop/start) is kept once.

    Attributes
    ----------
    time_s : ndarray, shape (N,)
        Time of each fix [s] since the first fix (so ``time_s[0] == 0``), strictly increasing.
    lat_deg : ndarray, shape (N,)
        WGS84 geodetic latitude [deg].
    lon_deg : ndarray, shape (N,)
        WGS84 geodetic longitude [deg].
    alt_m : ndarray, shape (N,)
        Altitude [m] as recorded (GNSS or barometric; FIT and GPX nominally above mean sea
        level). Gaps are linearly interpolated in time from the neighbouring fixes; 0 when the
        file has no altitude at all.
    source : str
        File name and track index, e.g. ``nick.fit#0``.
    sport : str or None
        The activity type recorded in the file (``'cycling'``, ``'running'``, ...), if any.
    speed_mps : ndarray, shape (N,), or None
        Speed over ground reported by the device [m/s] (FIT ``enhanced_speed``, else ``speed``),
        NaN where not recorded; None when the file has no speed field.
    start_unix_s : float
        Unix time [s] of the first fix (UTC), NaN when the file does not know the date (a CSV
        whose ``t`` is not Unix time, an NMEA log without RMC dates).
    alt_ref : AltRef
        What ``alt_m`` is measured from: AMSL for FIT and GPX (their specs), NMEA GGA;
        ``unknown`` for a CSV ``alt`` (no spec says).
    undulation_m : ndarray, shape (N,), or None
        Geoid separation per fix [m] (ellipsoidal minus AMSL height: NMEA GGA's), NaN where
        not recorded; None when the file has none.
    """

    time_s: FloatArray
    lat_deg: FloatArray
    lon_deg: FloatArray
    alt_m: FloatArray
    source: str
    sport: str | None = None
    speed_mps: FloatArray | None = None
    start_unix_s: float = float("nan")
    alt_ref: AltRef = AltRef.AMSL
    undulation_m: FloatArray | None = None

    def __post_init__(self) -> None:
        if self.time_s.ndim != 1 or self.time_s.size == 0:
            raise ValueError(f"'time_s' must have shape (N,) with N >= 1: got {self.time_s.shape}")
        n = self.time_s.shape[0]
        for field in ("lat_deg", "lon_deg", "alt_m", "speed_mps", "undulation_m"):
            arr = getattr(self, field)
            if arr is not None and arr.shape != (n,):
                raise ValueError(f"'{field}' must have shape ({n},): got {arr.shape}")
        if self.time_s[0] != 0.0 or (np.diff(self.time_s) <= 0).any():
            raise ValueError(f"'time_s' must start at 0 and strictly increase ({self.source})")

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    @property
    def duration_s(self) -> float:
        """Time from the first to the last fix [s]."""
        return float(self.time_s[-1])


def build_track(
    t_unix: FloatArray,
    lat: FloatArray,
    lon: FloatArray,
    alt: FloatArray,
    speed: FloatArray | None,
    source: str,
    sport: str | None,
    *,
    alt_ref: AltRef = AltRef.AMSL,
    undulation: FloatArray | None = None,
) -> RawTrack | None:
    """The usable fixes as a RawTrack (None if there are none).

    Arrays are shape (N,): Unix time [s], latitude and longitude [deg], altitude [m] (NaN when
    missing) above ``alt_ref``, device speed [m/s] (NaN when missing), geoid separation [m]
    (NaN when missing).
    """
    valid = (
        np.isfinite(t_unix)
        & np.isfinite(lat)
        & np.isfinite(lon)
        & (np.abs(lat) <= 90.0)
        & (np.abs(lon) <= 180.0)
        # (0, 0) is what some receivers log before their first fix, not a position.
        & ((lat != 0.0) | (lon != 0.0))
    )
    keep = np.flatnonzero(valid)
    keep = keep[np.argsort(t_unix[keep], kind="stable")]
    # A repeated timestamp (the fix Garmin writes at every timer stop/start) is kept once.
    first = np.diff(t_unix[keep], prepend=-np.inf) > 0
    keep = keep[first]
    if keep.size == 0:
        return None
    t = t_unix[keep]
    speed_kept = None if speed is None or not np.isfinite(speed).any() else speed[keep]
    return RawTrack(
        time_s=t - t[0],
        lat_deg=lat[keep],
        lon_deg=lon[keep],
        alt_m=fill_gaps(t, alt[keep]),
        source=source,
        sport=sport,
        speed_mps=speed_kept,
        start_unix_s=float(t[0]),
        alt_ref=AltRef(alt_ref),
        undulation_m=None
        if undulation is None or not np.isfinite(undulation[keep]).any()
        else undulation[keep],
    )


def fill_gaps(t: FloatArray, values: FloatArray) -> FloatArray:
    """Replace NaN values by linear interpolation in time (held constant past the ends).

    All-NaN becomes 0: the track is then treated as flat at the reference altitude. Zero-filling
    a partial gap instead would put a jump of the full altitude into the track.
    """
    ok = np.isfinite(values)
    if ok.all():
        return values
    if not ok.any():
        return np.zeros_like(values)
    return np.interp(t, t[ok], values[ok])

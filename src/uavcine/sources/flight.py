"""What a flight log holds, whatever its format: the drone's fixes, the subject's, the gimbal and
the focal length used, on one clock.

Every flight reader (:mod:`uavcine.sources.ulog`, :mod:`uavcine.sources.mavlink`,
:mod:`uavcine.sources.srt`; :func:`uavcine.sources.detect.read_flight` picks one) returns a
:class:`FlightLog`. Positions stay geodetic (WGS84 latitude/longitude [deg], altitude [m]) until
the replay puts drone and subject into one ENU frame (:func:`fixes_enu`): a log's local frame and
a track file's first fix are different origins. Times are seconds on the log's clock; where the
file knows UTC, ``utc_offset_s`` turns them into Unix time (``time_s + utc_offset_s``).

Problems with the file raise :class:`FlightError`, a ``ValueError`` whose one-line message starts
with the file (the CLI's exit code 2).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pymap3d

from uavcine.sources.altref import ALTITUDE_REFS, AltRef
from uavcine.util.validation import FloatArray

__all__ = [
    "ALTITUDE_REFS",
    "AltRef",
    "Fixes",
    "FlightError",
    "FlightLog",
    "FlightWarning",
    "Series",
    "file_error",
    "fixes_enu",
    "missing_subject",
    "near_flight",
    "one_line",
]


class FlightError(ValueError):
    """A flight log that cannot be used; the one-line message starts with the file."""


class FlightWarning(UserWarning):
    """A flight log used in part (blocks with an impossible value dropped); the one-line
    message names the file, the blocks and the field."""


@dataclass(frozen=True, slots=True)
class Fixes:
    """Time-stamped geodetic positions of one body (the drone or the subject).

    Attributes
    ----------
    time_s : ndarray, shape (N,)
        Times [s] on the log's clock, strictly increasing.
    lat_deg, lon_deg : ndarray, shape (N,)
        WGS84 latitude and longitude [deg].
    alt_m : ndarray, shape (N,)
        Altitude [m] above ``alt_ref``.
    alt_ref : AltRef
        What every fix's altitude is measured from (a str of :data:`ALTITUDE_REFS` is taken).
    source : str
        Where in the file they come from, e.g. ``vehicle_global_position`` or ``FOLLOW_TARGET``.
    undulation_m : ndarray, shape (N,), optional
        Per fix, the ellipsoidal height minus the AMSL height [m] (the geoid separation N),
        where the file records both (PX4
        ``alt_ellipsoid`` beside ``alt``, NMEA GGA's geoid separation); NaN where not.
    """

    time_s: FloatArray
    lat_deg: FloatArray
    lon_deg: FloatArray
    alt_m: FloatArray
    alt_ref: AltRef
    source: str
    undulation_m: FloatArray | None = None

    def __post_init__(self) -> None:
        n = self.time_s.shape
        if self.time_s.ndim != 1 or n[0] == 0:
            raise ValueError(f"'time_s' must have shape (N,) with N >= 1: got {n}")
        for name in ("lat_deg", "lon_deg", "alt_m"):
            if getattr(self, name).shape != n:
                raise ValueError(f"'{name}' must have shape {n}: got {getattr(self, name).shape}")
        if (np.diff(self.time_s) <= 0).any():
            raise ValueError(f"'time_s' must strictly increase ({self.source})")
        if self.alt_ref not in ALTITUDE_REFS:
            raise ValueError(f"'alt_ref' must be one of {ALTITUDE_REFS}: {self.alt_ref!r}")
        object.__setattr__(self, "alt_ref", AltRef(self.alt_ref))
        if self.undulation_m is not None and self.undulation_m.shape != n:
            raise ValueError(f"'undulation_m' must have shape {n}: got {self.undulation_m.shape}")

    @property
    def undulation(self) -> float | None:
        """The median recorded geoid separation N [m] (ellipsoidal minus AMSL height), None
        when the file records none (it varies by centimetres over a flight's kilometres)."""
        u = self.undulation_m
        if u is None or not np.isfinite(u).any():
            return None
        return float(np.median(u[np.isfinite(u)]))

    def with_altitude(self, alt_m: FloatArray, alt_ref: AltRef | str) -> Fixes:
        """The same fixes with other altitudes (N,) [m] above ``alt_ref``."""
        return Fixes(
            self.time_s,
            self.lat_deg,
            self.lon_deg,
            alt_m,
            AltRef(alt_ref),
            self.source,
            self.undulation_m,
        )

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    @staticmethod
    def clean(
        time_s: FloatArray,
        lat: FloatArray,
        lon: FloatArray,
        alt: FloatArray,
        alt_ref: AltRef | str,
        source: str,
        undulation: FloatArray | None = None,
    ) -> Fixes | None:
        """The valid fixes (finite, in range, not (0, 0), first of a repeated time) in time
        order; None when there are none. Arrays (N,) as the attributes; NaN altitudes are
        interpolated in time (0 and ``none`` when all are missing)."""
        t = np.asarray(time_s, dtype=np.float64)
        la = np.asarray(lat, dtype=np.float64)
        lo = np.asarray(lon, dtype=np.float64)
        al = np.asarray(alt, dtype=np.float64)
        ok = (
            np.isfinite(t)
            & np.isfinite(la)
            & np.isfinite(lo)
            & (np.abs(la) <= 90)
            & (np.abs(lo) <= 180)
            & ((la != 0) | (lo != 0))  # what receivers log before their first fix
        )
        keep = np.flatnonzero(ok)
        keep = keep[np.argsort(t[keep], kind="stable")]
        keep = keep[np.diff(t[keep], prepend=-np.inf) > 0]
        if keep.size == 0:
            return None
        a = al[keep]
        good = np.isfinite(a)
        if not good.all():
            a = np.interp(t[keep], t[keep][good], a[good]) if good.any() else np.zeros_like(a)
        und = None
        if undulation is not None:
            und = np.asarray(undulation, dtype=np.float64)[keep]
            und = und if np.isfinite(und).any() else None
        ref = AltRef(alt_ref) if good.any() else AltRef.NONE
        return Fixes(t[keep], la[keep], lo[keep], a, ref, source, und)


@dataclass(frozen=True, slots=True)
class Series:
    """A recorded time series (gimbal angles, focal length).

    Attributes
    ----------
    time_s : ndarray, shape (N,)
        Times [s] on the log's clock, increasing.
    values : ndarray, shape (N, K)
        The samples, in ``unit``; ``columns`` names the K columns.
    columns : tuple of str, length K
    unit : str
    source : str
        The topic or message they come from.
    """

    time_s: FloatArray
    values: FloatArray
    columns: tuple[str, ...]
    unit: str
    source: str

    def __post_init__(self) -> None:
        if self.values.shape != (self.time_s.shape[0], len(self.columns)):
            raise ValueError(
                f"'values' must have shape ({self.time_s.shape[0]}, {len(self.columns)}): "
                f"got {self.values.shape}"
            )


@dataclass(frozen=True, slots=True)
class FlightLog:
    """Everything a replay needs from one flight file.

    Attributes
    ----------
    path : Path
    format : str
        What the file was read as (``PX4 ULog``, ``ArduPilot DataFlash``, ``MAVLink telemetry
        log``, ``DJI SRT``).
    vehicle : Fixes
        The drone (its camera is taken to be at the drone's position).
    subject : Fixes or None
        The subject as the ground station sent it (PX4 ``follow_target``, MAVLink
        ``FOLLOW_TARGET``, ArduPilot ``FOLL``), if logged.
    subject_estimate : Fixes or None
        The autopilot's own estimate of the subject (PX4 ``follow_target_estimator``), if logged.
    gimbal : Series or None
        Gimbal attitude: a quaternion (w, x, y, z) or angles [rad], if logged.
    focal_m : Series or None
        The real focal length used [m], one column ``focal_m``, if logged.
    zoom : Series or None
        The zoom where the log states it otherwise (MAVLink): one column ``hfov_deg``
        (``CAMERA_FOV_STATUS.hfov`` [deg]) or ``zoom_pct`` (``CAMERA_SETTINGS.zoomLevel``, percent
        of the lens's range), if logged; :func:`uavcine.sources.camera_zoom.recorded_focal` turns
        it into ``focal_m`` for a camera.
    sensor_width_m : float or None
        The sensor width the log states (``CAMERA_INFORMATION.sensor_size_h``) [m], if any.
    utc_offset_s : float or None
        Unix time [s] = log time + this; None when the file does not know UTC.
    notes : tuple of str
        How the file was read (which topics, which conversions), one line each.
    segments : tuple of (float, float)
        (start, end) [s, log clock] of the parts replayed apart (clips joined into one file,
        each on its own clock); empty: one part.
    frame_rate_hz : float or None
        The video frame rate the file's own timing gives (a DJI SRT's per-frame blocks).
    camera : str or None
        The camera the file tells (a key of :data:`uavcine.sources.srt.DJI_CAMERAS`), if any.
    boxes : Series or None
        The on-board tracker's boxes, columns ``u_px``, ``v_px`` (centre), ``w_px``, ``h_px``
        [px of the recorded image], a NaN row where it reported none (lost), if recorded (a
        ROS 2 bag's ``vision_msgs`` detections).
    """

    path: Path
    format: str
    vehicle: Fixes
    subject: Fixes | None = None
    subject_estimate: Fixes | None = None
    gimbal: Series | None = None
    focal_m: Series | None = None
    zoom: Series | None = None
    sensor_width_m: float | None = None
    utc_offset_s: float | None = None
    notes: tuple[str, ...] = field(default=())
    segments: tuple[tuple[float, float], ...] = field(default=())
    frame_rate_hz: float | None = None
    camera: str | None = None
    boxes: Series | None = None

    @property
    def duration_s(self) -> float:
        """Span of the drone's fixes [s]."""
        return float(self.vehicle.time_s[-1] - self.vehicle.time_s[0])


def fixes_enu(fixes: Fixes, ref: tuple[float, float, float]) -> FloatArray:
    """Positions (N, 3) [m] of ``fixes`` in the ENU frame with origin ``ref`` (lat [deg], lon
    [deg], alt [m]), the frame of :func:`uavcine.sources.tracks.to_enu`."""
    east, north, up = pymap3d.geodetic2enu(
        fixes.lat_deg, fixes.lon_deg, fixes.alt_m, *ref, deg=True
    )
    return np.column_stack([east, north, up]).astype(np.float64)


def near_flight(sub: Fixes, t_drone: FloatArray, max_gap_s: float) -> Fixes:
    """The subject's fixes within ``max_gap_s`` + 1 s of the drone's times ``t_drone`` (N,)
    [s], and one more each side, as views.

    The replay reads only fixes within ``max_gap_s`` of a stretch's ends, so its result is the
    same, and a day-long track is not converted to ENU and held whole (issue 19: a 50 MB track
    took 18x its size).
    """
    pad = max_gap_s + 1.0
    t = sub.time_s
    i0 = max(int(np.searchsorted(t, t_drone[0] - pad, side="left")) - 1, 0)
    i1 = min(int(np.searchsorted(t, t_drone[-1] + pad, side="right")) + 1, t.size)
    if i0 == 0 and i1 == t.size:
        return sub
    cut = slice(i0, i1)
    return Fixes(
        t[cut], sub.lat_deg[cut], sub.lon_deg[cut], sub.alt_m[cut], sub.alt_ref, sub.source
    )


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (for error messages that quote a library's)."""
    return " ".join(str(exc).split()) or type(exc).__name__


def file_error(path: Path, what: str) -> FlightError:
    """A :class:`FlightError` whose message starts with the file."""
    return FlightError(f"{path}: {what}")


#: The subject's topic or message, by format, for :func:`missing_subject`.
SUBJECT_TOPICS = {
    "PX4 ULog": "follow_target",
    "ArduPilot DataFlash": "FOLL",
    "MAVLink telemetry log": "FOLLOW_TARGET",
    "DJI SRT": "subject",
    "ROS 2 bag": "subject position",
}


def missing_subject(log: FlightLog) -> FlightError:
    """The error for a log without the subject's position (the replay needs ``--target``)."""
    topic = SUBJECT_TOPICS.get(log.format, "follow-target")
    return FlightError(
        f"{log.path} has no {topic} topic: give the subject's track with --target TRACK"
    )

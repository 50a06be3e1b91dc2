"""Drone and subject on one altitude reference, then in one ENU frame, before any geometry.

A PX4 Follow-Me log holds the drone above mean sea level (``vehicle_global_position.alt``) and
the subject above the WGS84 ellipsoid (``follow_target.alt``, the phone's GNSS): taken as one
reference they put the drone ~40 m below a subject it films looking down. :func:`common_frame`
converts the subject's altitudes to the drone's reference (the geoid separation N from the log
where it records one: PX4 ``alt_ellipsoid``, NMEA GGA, MAVLink ``GPS_RAW_INT.alt_ellipsoid``),
or names the assumption it makes in a note; ``--subject-altitude`` (:class:`SubjectAltitude`)
lets the pilot choose the subject's altitude instead: its own GNSS, the ground at the take-off
point (what PX4's own follow-me assumes: it ignores the target's altitude), or the GNSS plus an
offset (the one the pointing check suggests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from uavcine.sources.altref import AltRef
from uavcine.sources.flight import Fixes, fixes_enu
from uavcine.util.validation import FloatArray

__all__ = [
    "ABSOLUTE_REFS",
    "GNSS_ALTITUDE",
    "SUBJECT_ALTITUDES",
    "CommonFrame",
    "SubjectAltitude",
    "common_frame",
]

#: The ``--subject-altitude`` modes.
SUBJECT_ALTITUDES = ("gnss", "ground", "offset")

#: References measured from a datum the other can be converted to (with the geoid separation).
ABSOLUTE_REFS = (AltRef.AMSL, AltRef.ELLIPSOID)

_NAMES = {
    AltRef.AMSL: "AMSL",
    AltRef.ELLIPSOID: "WGS84 ellipsoid",
    AltRef.TAKEOFF: "above take-off",
    AltRef.BARO: "barometric",
    AltRef.UNKNOWN: "unknown reference",
    AltRef.NONE: "not recorded",
}


@dataclass(frozen=True, slots=True)
class SubjectAltitude:
    """Which altitude the subject had (``--subject-altitude``).

    Attributes
    ----------
    mode : str
        ``gnss``: its recorded altitude, brought to the drone's reference; ``ground``: the
        ground at the drone's take-off point (the drone's lowest altitude in the log; with a
        drone altitude above take-off, 0 above it); ``offset``: the recorded altitude plus
        ``offset_m``.
    offset_m : float
        Added to the subject's altitude in mode ``offset`` [m].
    """

    mode: str = "gnss"
    offset_m: float = 0.0

    def __post_init__(self) -> None:
        if self.mode not in SUBJECT_ALTITUDES:
            raise ValueError(
                f"--subject-altitude must be gnss, ground or 'offset M' [m]: {self.mode!r}"
            )
        if not math.isfinite(self.offset_m) or abs(self.offset_m) > 1e4:
            raise ValueError(
                f"--subject-altitude offset must be a finite number of metres within "
                f"+-10000: {self.offset_m!r}"
            )

    @classmethod
    def parse(cls, text: str) -> SubjectAltitude:
        """``gnss``, ``ground``, ``offset M``, ``offset:M`` or ``offset=M`` (M in metres)."""
        words = text.strip().lower().replace(":", " ").replace("=", " ").split()
        if words in (["gnss"], ["ground"]):
            return cls(words[0])
        if len(words) == 2 and words[0] == "offset":
            try:
                value = float(words[1])
            except ValueError:
                value = math.nan
            return cls("offset", value)
        raise ValueError(f"--subject-altitude must be gnss, ground or 'offset M' [m]: {text!r}")

    def describe(self) -> str:
        """The choice as the notes say it."""
        if self.mode == "offset":
            return f"offset {self.offset_m:+g} m"
        return self.mode


#: The default: the subject's own GNSS altitude.
GNSS_ALTITUDE = SubjectAltitude()


class CommonFrame(NamedTuple):
    """Both bodies in one ENU frame (:func:`common_frame`)."""

    drone_enu: FloatArray  # (N, 3) [m]
    subject_enu: FloatArray  # (M, 3) [m]
    notes: tuple[str, ...]
    #: Ellipsoidal minus AMSL height used [m] (NaN: none needed or none known).
    undulation_m: float


def common_frame(
    drone: Fixes, subject: Fixes, t0: float, choice: SubjectAltitude | None = None
) -> CommonFrame:
    """Both bodies' fixes (N, 3), (M, 3) in one ENU frame [m] at the drone's first fix, on one
    altitude reference, and notes naming every conversion and assumption.

    A drone altitude measured from the take-off point (DJI's barometric H) is put on the
    subject's altitude at ``t0`` [s] (the start of the overlap; ``ground``: the subject is at
    the take-off point's height throughout). An absolute drone altitude (AMSL or ellipsoidal)
    keeps its reference and the subject's is converted to it with the geoid separation the
    files record, 0 with a warning where neither records one.
    """
    choice = choice if choice is not None else GNSS_ALTITUDE
    notes = [
        f"altitudes: drone {_NAMES[drone.alt_ref]} ({drone.source}), subject "
        f"{_NAMES[subject.alt_ref]} ({subject.source}); --subject-altitude {choice.describe()}"
    ]
    n_used = math.nan
    if drone.alt_ref in ABSOLUTE_REFS or drone.alt_ref in (AltRef.BARO, AltRef.UNKNOWN):
        if drone.alt_ref not in ABSOLUTE_REFS:
            notes.append(
                f"the drone's altitude has a {_NAMES[drone.alt_ref]}: taken as AMSL (assumed)"
            )
        ref = drone.alt_ref if drone.alt_ref in ABSOLUTE_REFS else AltRef.AMSL
        if choice.mode == "ground":
            ground = float(np.min(drone.alt_m))
            sub_alt = np.full(subject.alt_m.shape, ground)
            notes.append(
                f"subject on the ground at the drone's lowest altitude, {ground:.1f} m "
                f"{_NAMES[ref]} (taken as the take-off point's ground)"
            )
        else:
            sub_alt, n_used, note = _to_reference(subject, ref, drone)
            if note:
                notes.append(note)
        sub = subject.with_altitude(sub_alt + _offset(choice), ref)
        d_abs = drone.with_altitude(drone.alt_m, ref)
    else:  # above take-off, or no drone altitude: the take-off point's height is the subject's
        at = int(np.searchsorted(subject.time_s, t0).clip(0, len(subject) - 1))
        takeoff = float(subject.alt_m[at])
        if subject.alt_ref == AltRef.NONE:
            notes.append("no altitude for either: both taken at the same height")
        if choice.mode == "ground":
            sub = subject.with_altitude(np.full(subject.alt_m.shape, takeoff), subject.alt_ref)
            notes.append("subject on the ground at the take-off point's height throughout")
        else:
            sub = subject.with_altitude(subject.alt_m + _offset(choice), subject.alt_ref)
        rel = drone.alt_m if drone.alt_ref == AltRef.TAKEOFF else drone.alt_m * 0
        d_abs = drone.with_altitude(rel + takeoff, subject.alt_ref)
        notes.append(
            "drone altitude measured from its take-off point: taken to be the subject's "
            "altitude at the start of the overlap (assumed)"
            if drone.alt_ref == AltRef.TAKEOFF
            else "no drone altitude in the log: the drone is put at the subject's altitude"
        )
    at = int(np.searchsorted(sub.time_s, t0).clip(0, len(sub) - 1))
    origin = (float(drone.lat_deg[0]), float(drone.lon_deg[0]), float(sub.alt_m[at]))
    return CommonFrame(fixes_enu(d_abs, origin), fixes_enu(sub, origin), tuple(notes), n_used)


def _offset(choice: SubjectAltitude) -> float:
    return choice.offset_m if choice.mode == "offset" else 0.0


def _to_reference(subject: Fixes, ref: AltRef, drone: Fixes) -> tuple[FloatArray, float, str]:
    """The subject's altitudes (M,) [m] in ``ref``, the geoid separation used [m] (NaN if
    none), and a note ('' when nothing was converted or assumed)."""
    have = subject.alt_ref
    if have == ref:
        return subject.alt_m, math.nan, ""
    if have == AltRef.NONE:
        ground = float(np.min(drone.alt_m))
        return (
            np.full(subject.alt_m.shape, ground),
            math.nan,
            "no subject altitude: taken on the ground at the drone's lowest altitude (assumed)",
        )
    if have not in ABSOLUTE_REFS:
        return (
            subject.alt_m,
            math.nan,
            f"the subject's altitude has a {_NAMES[have]}: taken as {_NAMES[ref]} (assumed; "
            "check the pointing, or give --subject-altitude ground or 'offset M')",
        )
    n = drone.undulation if drone.undulation is not None else subject.undulation
    whose = drone.source if drone.undulation is not None else subject.source
    sign = -1.0 if have == AltRef.ELLIPSOID else 1.0  # AMSL = ellipsoidal - N
    if n is None:
        return (
            subject.alt_m,
            math.nan,
            f"the subject's altitude ({_NAMES[have]}) taken as {_NAMES[ref]}: neither file "
            "records the geoid separation N (assumed 0 m; N is within about +-110 m "
            "worldwide: check the pointing, or give --subject-altitude ground or 'offset M')",
        )
    return (
        subject.alt_m + sign * n,
        n,
        f"the subject's altitude ({_NAMES[have]}) brought to {_NAMES[ref]} with the geoid "
        f"separation N = {n:.2f} m recorded in {whose}",
    )

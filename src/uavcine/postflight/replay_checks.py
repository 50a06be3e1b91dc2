"""Plausibility checks of a replay: inputs that are wrong without an error of their own.

A subject track from another day or place, altitudes on two references, a ``--camera`` that is
not the drone's: each gives numbers that look like an answer. :func:`check_distance` refuses a
subject farther than any camera frames (exit 2, before the replay's work); :func:`warnings_for`
returns one line per doubtful finding, each saying what and how far, with its threshold named
here.
"""

from __future__ import annotations

import math

import numpy as np

from uavcine.model.camera import Camera
from uavcine.postflight.replay_pointing import LOOKS_DOWN_RAD, pointing_summary
from uavcine.sources.altref import AltRef
from uavcine.sources.flight import FlightError, FlightLog
from uavcine.util.validation import FloatArray

__all__ = [
    "FOCAL_RANGE_TOLERANCE",
    "MAX_FRAMING_DISTANCE_M",
    "MOSTLY",
    "SUBJECT_ABOVE_M",
    "UNDERGROUND_M",
    "check_distance",
    "check_zoom_camera",
    "plausibility",
    "warnings_for",
]

#: Median drone-to-subject distance [m] beyond which the replay refuses: a 1 m subject at 5 km
#: is under 3 px wide even at 500 mm on a 1-inch sensor; what is that far is the wrong track,
#: day or clock offset.
MAX_FRAMING_DISTANCE_M = 5_000.0

#: The subject this far [m] above the drone over most of the flight is flagged: a follow-me
#: drone flies above its subject, and a camera that looks down at it says so.
SUBJECT_ABOVE_M = 10.0

#: A drone altitude this far [m] below its take-off point over most of the flight is
#: "underground" (unless it took off from a cliff).
UNDERGROUND_M = 5.0

#: A recorded focal length more than this fraction outside the camera's zoom range is flagged.
FOCAL_RANGE_TOLERANCE = 0.02

#: "Most of the flight": this fraction of the judged frames.
MOSTLY = 0.5


def check_distance(where: str, drone_enu: FloatArray, subject_enu: FloatArray) -> None:
    """Refuse drone and subject farther apart than a camera frames.

    ``drone_enu``, ``subject_enu`` (K, 3) [m]: both at the same K times (the overlap).

    Raises
    ------
    FlightError
        One line naming ``where`` (the files) and the median distance.
    """
    if len(drone_enu) == 0:
        return
    d = float(np.median(np.linalg.norm(drone_enu - subject_enu, axis=-1)))
    if d > MAX_FRAMING_DISTANCE_M:
        far = f"{d / 1000:,.0f} km" if d >= 10_000 else f"{d:,.0f} m"
        raise FlightError(
            f"{where}: the subject is {far} from the drone (median over the overlap; more than "
            f"{MAX_FRAMING_DISTANCE_M / 1000:g} km, farther than a camera frames it): the wrong "
            "track, day or --offset?"
        )


def check_zoom_camera(camera: Camera) -> None:
    """Refuse a zoom schedule for a camera without zoom.

    Raises
    ------
    ValueError
        Naming ``--govern`` and the camera's one focal length.
    """
    if not camera.focal_max > camera.focal_min:
        raise ValueError(
            f"--govern: {camera.name} has a fixed lens (f = {camera.focal_min * 1e3:.2f} mm): "
            "there is no zoom to schedule"
        )


def plausibility(log: FlightLog, tl: dict[str, np.ndarray], camera: Camera) -> list[str]:
    """Every warning of a replay's timeline ``tl``: :func:`warnings_for` and the pointing
    check (:func:`uavcine.postflight.replay_pointing.pointing_summary`)."""
    above = None
    if log.vehicle.alt_ref == AltRef.TAKEOFF:
        above = np.interp(tl["t_s"], log.vehicle.time_s, log.vehicle.alt_m)
    pitch = tl["gimbal_pitch_rad"]
    down = pitch < LOOKS_DOWN_RAD if np.isfinite(pitch).any() else None
    found = warnings_for(tl, camera, drone_above_takeoff_m=above, camera_looks_down=down)
    pointing = pointing_summary(tl, None if log.gimbal is None else log.gimbal.source)
    if "warning" in pointing:
        found.append(pointing["warning"])
    return found


def warnings_for(
    tl: dict[str, np.ndarray],
    camera: Camera,
    *,
    drone_above_takeoff_m: FloatArray | None = None,
    camera_looks_down: np.ndarray | None = None,
) -> list[str]:
    """The doubtful findings of a replay's timeline ``tl`` (columns of
    :mod:`uavcine.postflight.replay_output`), one line each.

    ``drone_above_takeoff_m`` (K,) [m]: the drone's height over its take-off point where the log
    records it; ``camera_looks_down`` (K,) bool: the gimbal pitched down (None: no attitude).
    """
    out: list[str] = []
    k = len(tl["t_s"])
    if k == 0:
        return out
    up = tl["subject_u_m"] - tl["drone_u_m"]
    above = up > SUBJECT_ABOVE_M
    if above.mean() > MOSTLY:
        horiz = np.hypot(tl["subject_e_m"] - tl["drone_e_m"], tl["subject_n_m"] - tl["drone_n_m"])
        elev = math.degrees(math.atan2(float(np.median(up[above])), float(np.median(horiz))))
        looks = ""
        if camera_looks_down is not None and camera_looks_down[above].mean() > MOSTLY:
            looks = " while the camera looks down"
        out.append(
            f"the subject is {np.median(up[above]):.0f} m above the drone (median) in "
            f"{above.mean():.0%} of the frames, seen {elev:.0f} deg up{looks}: are both "
            "altitudes on one reference? (--subject-altitude ground or 'offset M')"
        )
    if drone_above_takeoff_m is not None:
        under = drone_above_takeoff_m < -UNDERGROUND_M
        if under.mean() > MOSTLY:
            out.append(
                f"the drone is {-np.median(drone_above_takeoff_m[under]):.0f} m below its "
                f"take-off point (median) in {under.mean():.0%} of the frames: underground?"
            )
    f = tl["focal_used_m"]
    rec = np.isfinite(f)
    if rec.any():
        lo, hi = camera.focal_min, camera.focal_max
        tol = FOCAL_RANGE_TOLERANCE
        outside = rec & ((f < lo * (1 - tol)) | (f > hi * (1 + tol)))
        if outside.any():
            out.append(
                f"the recorded focal length ({np.nanmin(f) * 1e3:.2f}-{np.nanmax(f) * 1e3:.2f} "
                f"mm) is outside {camera.name}'s zoom range ({lo * 1e3:.2f}-{hi * 1e3:.2f} mm) in "
                f"{outside.sum() / rec.sum():.0%} of the frames that record it (judged at the "
                "range's end): the wrong --camera or --crop-factor?"
            )
    return out

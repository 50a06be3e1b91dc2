"""The camera's own pointing against the line of sight to the subject (a replay's check).

Where the log records the gimbal's attitude (PX4 ``gimbal_device_attitude_status`` or
``gimbal_manager_set_attitude``, ArduPilot ``MNT``, MAVLink ``MOUNT_STATUS``, DJI SRT ``G.PRY``),
its pitch is compared per frame with the elevation of the line of sight from the drone to the
subject: a camera filming the subject points at it, so a large angle over most of the flight
says the positions are wrong (two altitude references, the wrong track or clock), not the
camera. The angle compared is the one in **elevation**: roll and pitch of a gimbal are always
given against the horizon, its yaw often in the vehicle's frame, which the replay does not
rotate. The altitude offset that reconciles them is the median of what would put the subject on
the optical axis: z_d + d_h tan(pitch) - z_s (d_h the horizontal distance).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from uavcine.sources.flight import Series
from uavcine.util.validation import FloatArray

__all__ = [
    "LOOKS_DOWN_RAD",
    "POINTING_WARN_RAD",
    "gimbal_pitch",
    "pitch_at",
    "pointing_columns",
    "pointing_summary",
]

#: An elevation angle between optical axis and line of sight above this [rad] (15 deg) over most
#: of the flight is warned about: a 1 m subject at 10 m is 6 deg across, a tracked subject
#: stays well inside a 15 deg offset of any wide or medium shot.
POINTING_WARN_RAD = math.radians(15.0)

#: A gimbal pitched further down than this [rad] (10 deg) "looks down".
LOOKS_DOWN_RAD = math.radians(-10.0)

#: Pitches steeper than this [rad] (85 deg) give no usable reconciling offset (tan blows up).
_STEEP = math.radians(85.0)

#: The share of the judged frames that is "most of the flight".
_MOSTLY = 0.5


def gimbal_pitch(gimbal: Series) -> FloatArray:
    """The gimbal's pitch (N,) [rad, up positive] from its Series: a quaternion (w, x, y, z),
    FRD body in NED (Tait-Bryan z-y-x: pitch = asin(2 (w y - z x))), or angles
    (roll, pitch, yaw) [rad]."""
    v = gimbal.values
    if gimbal.columns[:2] == ("qw", "qx"):
        w, x, y, z = (v[:, i] for i in range(4))
        n = np.sqrt(w * w + x * x + y * y + z * z)
        return np.arcsin(np.clip(2 * (w * y - z * x) / (n * n), -1.0, 1.0))
    return v[:, gimbal.columns.index("pitch")]


def pointing_columns(tl: dict[str, np.ndarray], gimbal: Series | None) -> dict[str, np.ndarray]:
    """The timeline's ``gimbal_pitch_rad`` and ``pointing_error_rad`` (K,) (NaN where the log
    has no attitude): the gimbal's pitch at each judged frame (interpolated, NaN outside its
    samples) and its minus the line of sight's elevation [rad] (positive: the camera points
    above the subject)."""
    pitch = pitch_at(tl["t_s"], gimbal)
    return {"gimbal_pitch_rad": pitch, "pointing_error_rad": pitch - _elevation(tl)}


def pitch_at(t: FloatArray, gimbal: Series | None) -> FloatArray:
    """The gimbal's pitch (K,) [rad, up positive] at times ``t`` (K,) [s, log clock],
    interpolated, NaN more than 1 s outside its samples or without an attitude."""
    if gimbal is None or gimbal.time_s.size == 0:
        return np.full(np.shape(t), np.nan)
    gt = gimbal.time_s
    pitch = np.interp(t, gt, gimbal_pitch(gimbal))
    out: FloatArray = np.where((t >= gt[0] - 1.0) & (t <= gt[-1] + 1.0), pitch, np.nan)
    return out


def _elevation(tl: dict[str, np.ndarray]) -> FloatArray:
    """Elevation (K,) [rad] of the line of sight from the drone to the subject."""
    up = tl["subject_u_m"] - tl["drone_u_m"]
    return np.arctan2(up, _horizontal(tl))


def _horizontal(tl: dict[str, np.ndarray]) -> FloatArray:
    return np.hypot(tl["subject_e_m"] - tl["drone_e_m"], tl["subject_n_m"] - tl["drone_n_m"])


def pointing_summary(tl: dict[str, np.ndarray], source: str | None) -> dict[str, Any]:
    """The summary's ``pointing`` block: the gimbal's source, the median absolute elevation
    angle between optical axis and line of sight [deg], the share of frames over
    :data:`POINTING_WARN_RAD`, the altitude offset that reconciles them [m] (added to the
    subject's altitude: ``--subject-altitude 'offset M'``), and a ``warning`` when the angle is
    large over most of the flight; ``{"note": "no attitude in this log"}`` without one."""
    err = tl["pointing_error_rad"]
    ok = np.isfinite(err)
    if source is None or not ok.any():
        return {"note": "no attitude in this log: the camera is assumed to look at the subject"}
    pitch = tl["gimbal_pitch_rad"]
    usable = ok & (np.abs(pitch) < _STEEP)
    fit = tl["drone_u_m"] + _horizontal(tl) * np.tan(np.where(usable, pitch, 0.0))
    offset = float(np.median((fit - tl["subject_u_m"])[usable])) if usable.any() else math.nan
    share = float(np.mean(np.abs(err[ok]) > POINTING_WARN_RAD))
    median = math.degrees(float(np.median(np.abs(err[ok]))))
    out: dict[str, Any] = {
        "source": source,
        "frames": int(ok.sum()),
        "median_abs_error_deg": round(median, 3),
        "frames_over_fraction": round(share, 4),
        "threshold_deg": round(math.degrees(POINTING_WARN_RAD), 3),
        "reconciling_offset_m": round(offset, 2) if math.isfinite(offset) else None,
    }
    if share > _MOSTLY:
        fix = (
            f"; a subject altitude offset of {offset:+.1f} m would reconcile them "
            f"(--subject-altitude 'offset {offset:.1f}')"
            if math.isfinite(offset)
            else ""
        )
        out["warning"] = (
            f"the gimbal ({source}) points {median:.0f} deg (median, in elevation) away from the "
            f"line of sight to the subject in {share:.0%} of the frames{fix}: the positions, "
            "not the camera, are likely wrong"
        )
    return out

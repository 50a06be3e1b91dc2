"""The on-line monitor's verdict (:class:`uavcine.onboard.monitor.FeasibilityMonitor`)."""

from __future__ import annotations

import math
from typing import NamedTuple

from uavcine.model.shots import ShotType

__all__ = ["Decision"]

_NAN = math.nan


class Decision(NamedTuple):
    """The feasibility of the shot at one frame.

    Attributes
    ----------
    t : float
        Time of the judged frame on the motion's clock [s] (t + 1/F for ``causal``).
    f_s : float
        Focal length of the shot's coverage at the planned distance [m] (not clamped to the lens).
    f_max : float
        Eq (1) [m]; +inf when the target does not move in the image, nan during the warm-up.
    margin : float
        f_max / f_s - 1.
    feasible : bool
        ``tracker_ok and zoom_ok``.
    tracker_ok, zoom_ok : bool
        f_s <= f_max (Eq 6); f_min <= f_s <= f_max of the lens.
    reason : str
        ``"ok"``, ``"tracker"``, ``"zoom"``, ``"both"``, or ``"warmup"`` while the estimator has
        too few fixes (or no heading) to decide; then nothing else in the decision is meaningful.
    tightest : ShotType or None
        Tightest of the six shot types feasible at this frame.
    feasible_mask : int
        Bit k set when ``SHOT_TYPES[k]`` (ELS = bit 0 ... CU = bit 5) is feasible.
    r_max_px : float
        Search radius of the shot's coverage [px].
    distance : float
        Planned camera-to-target distance |x| [m].
    uav_command : (float, float, float)
        The UAV setpoint for the judged frame, WCS [m]: p^ + x rotated out of the predicted TCS.
    position_error : float
        Distance from the measured UAV position at this update to the setpoint the previous
        update commanded for it [m]; nan when there was none.
    p_fail : float
        P(tracking failure) at the judged frame: the estimator's predicted Gaussian of the
        target position projected on the image of the commanded camera (lens-clamped focal
        length), P(|offset| > R) about the image centre (rule ``paper``) or about the previous
        box o_t, where the tracker searches whatever the zoom (rule ``tracker``); nan during
        the warm-up.
    prev_offset_per_m : float
        a_t = |o_t| / f_t, the tracker's box at the previous frame per metre of its focal
        length [px/m] (0 for ``paper`` and at the first decision); the rule takes o_t itself.
    """

    t: float
    f_s: float
    f_max: float
    margin: float
    feasible: bool
    tracker_ok: bool
    zoom_ok: bool
    reason: str
    tightest: ShotType | None
    feasible_mask: int
    r_max_px: float
    distance: float
    uav_command: tuple[float, float, float]
    position_error: float
    p_fail: float = _NAN
    prev_offset_per_m: float = 0.0

"""Replay a real flight frame by frame: which shots could have been held, and where the zoom that
was used exceeded what the tracker tolerates.

:func:`replay` takes a drone's :class:`~uavcine.sources.flight.FlightLog` and the subject's fixes
(from the same log's follow-target topic, or the subject's own track), and

1. **aligns** them in time: both on UTC where both files know it, else on the log's clock (the
   subject's first fix at the log's t = 0); ``offset_s`` is added to the subject's times;
2. puts both on **one altitude reference** and in **one ENU frame** (origin: the drone's first
   fix; :func:`uavcine.postflight.replay_altitude.common_frame`) and splits each at gaps longer
   than ``max_gap_s``;
   every stretch where both are recorded is **resampled** at ``fps`` with the tracks' smoothing
   spline (:func:`uavcine.sources.tracks.resample`);
3. judges every decision frame t of a stretch (frames t-2..t+1 needed) through the closed
   loop's own path (:func:`judge_stretch`: one estimator pass,
   :func:`uavcine.loop.loop_state.estimate_loop`, judged for every shot type by
   :func:`uavcine.loop.judging.judge_state`): the estimator ``q_estimator`` (the paper's
   readings, ``kf-cv``, ``kf-ca``, ``polyfit-N``) gives q_t and P(failure), the TCS is the
   loop's (its ULM prediction p^_{t+1}, heading from the subject's course), the camera is the
   drone's **actual** position x_{t+1} looking at the estimator's own prediction (p^_{t+1} for
   the paper's readings; a filter's q is then its own one-frame prediction error), pitched as
   the gimbal logged where it did, and ``rule`` with the radius model
   ``tracker`` gives f_max (:func:`uavcine.model.feasibility.rule_f_max`; for the tracker rule
   the box at t is the subject's logged image at t, the reach cut at the frame border), for
   every shot type zoomed to its f_s and for the focal length the log recorded; the feasible
   types and the tightest; where a zoom is recorded, whether it was over f_max
   (:func:`uavcine.model.feasibility.judge`): the tracker would likely have lost the subject;
4. labels the motion each stretch resembles
   (:func:`uavcine.postflight.replay_motion.motion_labels`).

The smoothed subject track stands for the truth (``oracle`` = ``lookahead`` here): a real flight
has no other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavcine.model.shots import ShotType
from uavcine.postflight.replay_altitude import common_frame
from uavcine.postflight.replay_checks import check_distance, plausibility
from uavcine.postflight.replay_grid import (
    MIN_STRETCH_FRAMES,
    on_grid,
    segment_stretches,
    split_at_gaps,
)
from uavcine.postflight.replay_judge import judge_stretch
from uavcine.postflight.replay_options import (
    MAX_OFFSET_S,
    SUBJECT_CLOCKS,
    ReplayOptions,
    shot_list,
)
from uavcine.postflight.replay_pointing import pitch_at, pointing_columns
from uavcine.sources.flight import Fixes, FlightError, FlightLog, near_flight
from uavcine.sources.tracks import MIN_FIXES
from uavcine.util.validation import FloatArray

__all__ = [
    "MAX_OFFSET_S",
    "SUBJECT_CLOCKS",
    "Replay",
    "ReplayOptions",
    "judge_stretch",
    "replay",
    "shot_list",
    "split_at_gaps",
]


@dataclass(frozen=True, slots=True)
class Replay:
    """Result of :func:`replay`.

    Attributes
    ----------
    timeline : dict of str to ndarray, each (K,)
        One row per judged frame of every stretch (``TIMELINE_COLUMNS`` of
        :mod:`uavcine.postflight.replay_output`).
    shots : tuple of ShotType
    options : ReplayOptions
    log : FlightLog
    subject_source : str
    clock : str
        ``utc`` or ``log``: how drone and subject were aligned.
    stretches : tuple of (float, float)
        (start, end) [s, log clock] of each replayed stretch.
    notes : tuple of str
    drone_enu, subject_enu : ndarray, shape (N, 3)
        The fixes of both in the common ENU frame [m] (for the map).
    warnings : tuple of str
        The plausibility checks' findings (:mod:`uavcine.postflight.replay_checks`, the pointing
        check of :mod:`uavcine.postflight.replay_pointing`), one line each.
    assumptions : tuple of str
        What the report's headline must say was assumed (the camera when the file does not
        tell it).
    """

    timeline: dict[str, np.ndarray]
    shots: tuple[ShotType, ...]
    options: ReplayOptions
    log: FlightLog
    subject_source: str
    clock: str
    stretches: tuple[tuple[float, float], ...]
    notes: tuple[str, ...]
    drone_enu: FloatArray
    subject_enu: FloatArray
    warnings: tuple[str, ...] = ()
    assumptions: tuple[str, ...] = ()

    @property
    def has_focal(self) -> bool:
        """The log recorded the focal length used somewhere in the replayed stretches."""
        return bool(np.isfinite(self.timeline["focal_used_m"]).any())

    @property
    def over_limit_frames(self) -> int:
        """Frames where the recorded zoom exceeded f_max."""
        return int(np.count_nonzero(self.timeline["over_limit"]))

    @property
    def exit_code(self) -> int:
        """1 when a recorded zoom exceeded the tracker limit, else 0."""
        return 1 if self.over_limit_frames else 0


def replay(
    log: FlightLog,
    subject: Fixes,
    *,
    subject_clock: str = "log",
    options: ReplayOptions | None = None,
) -> Replay:
    """Replay a flight against the subject's fixes, judged frame by frame as the closed loop.

    Parameters
    ----------
    log : FlightLog
        The drone's log.
    subject : Fixes
        The subject's fixes.
    subject_clock : str
        What the subject's times are: ``log`` (the log's clock: the subject comes from the same
        log), ``utc`` (Unix times, from a track file that knows the date) or ``own`` (the track
        file's own clock). ``utc`` falls back to ``own`` when the log does not know UTC; ``own``
        puts the subject's first fix at the log's start.
    options : ReplayOptions, optional

    Raises
    ------
    FlightError
        When drone and subject never overlap for long enough.
    """
    opt = options if options is not None else ReplayOptions()
    if subject_clock not in SUBJECT_CLOCKS:
        raise ValueError(f"'subject_clock' must be one of {SUBJECT_CLOCKS}: {subject_clock!r}")
    notes = []
    t_sub = subject.time_s.copy()
    if subject_clock == "log":
        clock = "log"
    elif subject_clock == "utc" and log.utc_offset_s is not None:
        clock = "utc"
        t_sub = t_sub - log.utc_offset_s
    else:
        clock = "log"
        t_sub = t_sub - t_sub[0] + log.vehicle.time_s[0]
        notes.append(
            "drone and subject not both on UTC: the subject's first fix is put at the log's "
            "start (shift it with --offset)"
        )
    t_sub = t_sub + opt.offset_s
    sub = Fixes(
        t_sub,
        subject.lat_deg,
        subject.lon_deg,
        subject.alt_m,
        subject.alt_ref,
        subject.source,
        subject.undulation_m,
    )
    drone = log.vehicle
    lo = max(drone.time_s[0], sub.time_s[0])
    hi = min(drone.time_s[-1], sub.time_s[-1])
    if not hi > lo:
        raise FlightError(
            f"{log.path}: the drone ({_span(drone.time_s)}) and the subject's track "
            f"{sub.source} ({_span(sub.time_s)}, log clock) never overlap in time (shift with "
            "--offset)"
        )
    sub = near_flight(sub, drone.time_s, opt.max_gap_s)  # the same replay, less memory
    frame = common_frame(drone, sub, lo, opt.subject_altitude)
    d_enu, s_enu = frame.drone_enu, frame.subject_enu
    notes.extend(frame.notes)
    inside = (drone.time_s >= lo) & (drone.time_s <= hi)
    at = np.column_stack(
        [np.interp(drone.time_s[inside], sub.time_s, s_enu[:, i]) for i in range(3)]
    )
    check_distance(f"{log.path} vs {subject.source}", d_enu[inside], at)

    parts = []
    for a, b, seg in segment_stretches(
        log.segments, drone.time_s, sub.time_s, opt.max_gap_s, opt.fps
    ):
        part = _judge(log, drone, sub, d_enu, s_enu, a, b, opt, seg)
        if part is not None:
            parts.append(part)
    if not parts:
        raise FlightError(
            f"{log.path}: no stretch of at least {MIN_STRETCH_FRAMES} frames where both the drone "
            f"and the subject are recorded without a gap over {opt.max_gap_s:g} s"
        )
    timeline = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    timeline.update(pointing_columns(timeline, log.gimbal))
    spans = tuple((float(p["t_s"][0]), float(p["t_s"][-1])) for p in parts)
    found = plausibility(log, timeline, opt.camera)
    return Replay(
        timeline=timeline,
        shots=tuple(opt.shots),
        options=opt,
        log=log,
        subject_source=subject.source,
        clock=clock,
        stretches=spans,
        notes=tuple(notes),
        drone_enu=d_enu,
        subject_enu=s_enu,
        warnings=tuple(found),
    )


def _span(t: FloatArray) -> str:
    return f"{t[0]:.1f}..{t[-1]:.1f} s"


def _judge(
    log: FlightLog,
    drone: Fixes,
    sub: Fixes,
    d_enu: FloatArray,
    s_enu: FloatArray,
    a: float,
    b: float,
    opt: ReplayOptions,
    segment: tuple[float, float],
) -> dict[str, np.ndarray] | None:
    fps = opt.fps
    n = math.floor((b - a) * fps + 1e-9) + 1
    grid = a + np.arange(n) / fps
    lo, hi = max(a - opt.max_gap_s, segment[0]), min(b + opt.max_gap_s, segment[1])
    dsel = (drone.time_s >= lo) & (drone.time_s <= hi)  # never a fix of another clip
    ssel = (sub.time_s >= a - opt.max_gap_s) & (sub.time_s <= b + opt.max_gap_s)
    if dsel.sum() < MIN_FIXES or ssel.sum() < MIN_FIXES:
        return None
    p_d, _ = on_grid(drone.time_s[dsel], d_enu[dsel], grid, opt.fps, opt.smoothing_s)
    p_s, v_s = on_grid(sub.time_s[ssel], s_enu[ssel], grid, opt.fps, opt.smoothing_s)
    focal = np.full(n, np.nan)
    if log.focal_m is not None and log.focal_m.time_s.size:
        ft = log.focal_m.time_s
        inside = (grid >= ft[0] - 1.0 / fps) & (grid <= ft[-1] + 1.0 / fps)
        focal[inside] = np.interp(grid[inside], ft, log.focal_m.values[:, 0])
    judged = judge_stretch(p_d, p_s, focal, opt, pitch_at(grid, log.gimbal))
    nxt = slice(3, n)
    return {
        "t_s": grid[nxt],
        "t_utc_s": grid[nxt] + (log.utc_offset_s if log.utc_offset_s is not None else np.nan),
        "distance_m": np.linalg.norm(p_d[nxt] - p_s[nxt], axis=-1),
        "subject_speed_mps": np.hypot(v_s[nxt, 0], v_s[nxt, 1]),
        "drone_e_m": p_d[nxt, 0],
        "drone_n_m": p_d[nxt, 1],
        "drone_u_m": p_d[nxt, 2],
        "subject_e_m": p_s[nxt, 0],
        "subject_n_m": p_s[nxt, 1],
        "subject_u_m": p_s[nxt, 2],
        **judged,
    }

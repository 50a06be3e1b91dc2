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
4. labels the motion each stretch resembles (:func:`motion_labels`).

The smoothed subject track stands for the truth (``oracle`` = ``lookahead`` here): a real flight
has no other.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import cast

import numpy as np

from uavcine.estimation.estimators import ESTIMATORS
from uavcine.estimation.names import parse_estimator
from uavcine.estimation.online import PAPER_READINGS
from uavcine.estimation.readings import paper_prediction
from uavcine.loop.config import SimulationConfig
from uavcine.loop.dynamics import TELEPORT
from uavcine.loop.judging import judge_state
from uavcine.loop.loop_state import estimate_loop
from uavcine.loop.params import TOOL_DEFAULTS, check, default
from uavcine.loop.placement import headings, pitched_to, tcs_from_wcs_yaw
from uavcine.model.camera import DEFAULT_FPS, ZENMUSE_Z30, Camera
from uavcine.model.feasibility import RMaxPolicy, judge, radius_model, tightest_shot
from uavcine.model.motions import Motion
from uavcine.model.shots import (
    SHOT_TYPES,
    ShotType,
    coverage_for_focal_length,
    focal_length_for_coverage,
)
from uavcine.postflight.replay_altitude import GNSS_ALTITUDE, SubjectAltitude, common_frame
from uavcine.postflight.replay_checks import check_distance, plausibility
from uavcine.postflight.replay_grid import (
    MIN_STRETCH_FRAMES,
    on_grid,
    segment_stretches,
    split_at_gaps,
)
from uavcine.postflight.replay_motion import motion_labels
from uavcine.postflight.replay_pointing import pitch_at, pointing_columns
from uavcine.postflight.replay_uncertainty import (
    Receivers,
    distance_halfwidth,
    receivers,
    sure_verdicts,
)
from uavcine.postflight.replay_why import f_max_with_zoom, why_not
from uavcine.sources.flight import Fixes, FlightError, FlightLog, near_flight
from uavcine.sources.tracks import DEFAULT_MAX_GAP_S, DEFAULT_SMOOTHING_S, MIN_FIXES
from uavcine.util.validation import FloatArray, finite_float, positive_float

__all__ = [
    "SUBJECT_CLOCKS",
    "Replay",
    "ReplayOptions",
    "judge_stretch",
    "replay",
    "shot_list",
    "split_at_gaps",
]

#: What a subject's times can be (:func:`replay`).
SUBJECT_CLOCKS = ("log", "utc", "own")

#: Coverage-frames per judgement of :func:`judge_stretch` (~13 MB per 18 000): the peak
#: memory of a long stretch grows with its length, not with its length times the shot types.
CLIP_FRAMES = 40_000

#: Closest camera distance judged, in subject radii (the exact silhouette needs |x| > R_t).
_CLOSE = 1.01


#: The largest ``offset_s`` [s] (317 years: any two clocks; 1e308 rounds all times to one).
MAX_OFFSET_S = 1e10


@dataclass(frozen=True, slots=True)
class ReplayOptions:
    """How to replay (see :func:`replay`).

    Attributes
    ----------
    fps : float
        Video frame rate F [Hz].
    offset_s : float
        Added to the subject's times [s] (positive: the subject's clock runs behind the log's).
    camera : Camera
        Resolution, pixel size and zoom range of the drone's camera.
    shots : tuple of ShotType
        Shot types judged, widest first.
    q_estimator : str
        The estimator of the subject's next position: the paper's readings ``causal``,
        ``lookahead``, ``oracle`` (= ``lookahead`` here: the smoothed track is the truth) or
        ``kf-cv``, ``kf-ca``, ``polyfit-N`` (default :data:`~uavcine.loop.params.TOOL_DEFAULTS`).
    rule : str
        ``paper`` or ``tracker`` (:data:`uavcine.model.feasibility.RULES`; default the tools').
    tracker : str
        Radius model (:func:`uavcine.model.feasibility.radius_model`): ``paper`` (w k r) or a
        tracker's calibrated reach (default the tools', ``kcf``).
    r_max : RMaxPolicy, optional
        A radius model overriding ``tracker`` (e.g. a ``FixedRMax``).
    sigma : float
        Per-axis sigma of the subject's fixes the estimator assumes [m] (its P(failure)).
    uav_sigma : float, optional
        Per-axis sigma of the drone's own fix [m] (default ``sigma``); counted by the tracker
        rule's P(failure) only (:func:`uavcine.loop.estimator_loop.simulate_estimators`).
    max_gap_s : float
        Longest time between fixes of one body inside a stretch [s].
    smoothing_s : float
        Smoothing period of the resampling spline [s].
    target_radius : float
        Subject sphere radius R_t [m].
    min_heading_speed : float
        Below this subject speed [m/s] the TCS heading holds its last value.
    heading_window_s : float
        Baseline of the course estimate that orients the TCS [s] (the closed loop's).
    subject_altitude : SubjectAltitude
        Which altitude the subject had (``--subject-altitude``; default its GNSS, converted to
        the drone's reference).
    drone_receiver, subject_receiver : str, optional
        The receivers' error models (:data:`uavcine.sources.sensors.RECEIVERS`, e.g. ``px4-fit``
        and ``phone``), both or neither: their frame-to-frame change enters P(failure), their
        stationary error the distance's 95 % interval and which verdicts are sure
        (:mod:`uavcine.postflight.replay_uncertainty`). Without them the fixes are taken as exact.
    """

    fps: float = DEFAULT_FPS
    offset_s: float = 0.0
    camera: Camera = ZENMUSE_Z30
    shots: tuple[ShotType, ...] = SHOT_TYPES
    q_estimator: str = TOOL_DEFAULTS["q_estimator"]
    rule: str = TOOL_DEFAULTS["rule"]
    tracker: str = TOOL_DEFAULTS["tracker"]
    r_max: RMaxPolicy | None = None
    sigma: float = default("noise_sigma")
    uav_sigma: float | None = None
    max_gap_s: float = DEFAULT_MAX_GAP_S
    smoothing_s: float = DEFAULT_SMOOTHING_S
    target_radius: float = default("target_radius")
    min_heading_speed: float = default("min_heading_speed")
    heading_window_s: float = default("heading_window_s")
    subject_altitude: SubjectAltitude = GNSS_ALTITUDE
    drone_receiver: str | None = None
    subject_receiver: str | None = None

    def __post_init__(self) -> None:
        positive_float(self.fps, "fps")
        finite_float(self.offset_s, "offset")
        positive_float(self.max_gap_s, "max_gap")
        positive_float(self.target_radius, "target_radius")
        if self.smoothing_s < 0 or not math.isfinite(self.smoothing_s):
            raise ValueError(f"'smoothing' must be a finite number >= 0 [s]: {self.smoothing_s}")
        for name in ("q_estimator", "rule", "tracker"):
            object.__setattr__(self, name, check(name, getattr(self, name)))
        check("noise_sigma", self.sigma, where="sigma")
        if self.uav_sigma is not None:
            check("noise_sigma", self.uav_sigma, where="uav_sigma")
        check("heading_window_s", self.heading_window_s)
        if not self.shots:
            raise ValueError("'shots' must name at least one shot type")
        if (self.drone_receiver is None) != (self.subject_receiver is None):
            raise ValueError("'drone_receiver' and 'subject_receiver' go together: give both")
        self.receivers()  # the names are checked there

    def receivers(self) -> Receivers | None:
        """The two receivers' relative error, None without them."""
        if self.drone_receiver is None or self.subject_receiver is None:
            return None
        return receivers(self.drone_receiver, self.subject_receiver, self.fps)

    @property
    def radius(self) -> RMaxPolicy:
        """The radius model: ``r_max`` if given, else ``radius_model(tracker)``."""
        return self.r_max if self.r_max is not None else radius_model(self.tracker)

    def simulation_config(self) -> SimulationConfig:
        """The closed loop's configuration of the replay (a teleporting camera: it is where
        the log says the drone was)."""
        paper = self.q_estimator in PAPER_READINGS
        names = ("fps", "target_radius", "rule", "min_heading_speed", "heading_window_s")
        values = {n: getattr(self, n) for n in names} | {"dynamics": TELEPORT.name}
        values["q_estimator"] = self.q_estimator if paper else "causal"
        return SimulationConfig.from_params(values, camera=self.camera, r_max=self.radius)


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


@dataclass(frozen=True, slots=True)
class _Recorded:
    """The drone's recorded positions in the predicted TCS as the loop's "motion": the loop
    places the camera at ``position(t)`` of the judged frames, i.e. where the drone was."""

    x: FloatArray  # (M, 3) [m]

    def position(self, t: np.ndarray) -> FloatArray:
        if np.shape(t) != self.x.shape[:1]:
            raise ValueError(f"the recorded motion has {len(self.x)} frames, not {np.shape(t)}")
        return self.x


def judge_stretch(
    p_d: FloatArray,
    p_s: FloatArray,
    focal: FloatArray,
    opt: ReplayOptions,
    pitch: FloatArray | None = None,
) -> dict[str, np.ndarray]:
    """The feasibility columns of one stretch, through the closed loop's own path.

    ``p_d``, ``p_s`` (N, 3) are the drone's and the subject's positions on the frame grid, in
    one ENU frame [m]; ``focal`` (N,) the recorded focal length [m] (NaN where not recorded);
    ``pitch`` (N,) the logged gimbal pitch [rad, up positive] (NaN or None where not logged):
    where logged, the camera's optical axis has that elevation (in the azimuth of its aim,
    :func:`uavcine.loop.placement.pitched_to`), so the tracker's box at t (the tracker rule's
    a_t and its border cut) and P(failure)'s mean are the subject's image in the camera as it
    actually pointed.
    Decisions are t = 2 .. N-2 about the judged frames t + 1 = 3 .. N-1 (M = N - 3 rows).

    The estimator runs once (:func:`uavcine.loop.loop_state.estimate_loop`): the subject's
    track is both the truth and what the estimator sees, the camera is the drone's recorded
    position (the loop's heading and ULM prediction, the drone in that TCS as the placement,
    no UAV error) looking at the predicted position. That state is judged
    (:func:`uavcine.loop.judging.judge_state`) for every shot type (the camera zoomed to its
    f_s) and for the recorded zoom at once, one row each. So f_max comes from the rule's one
    function (:func:`uavcine.model.feasibility.rule_f_max`), the tracker rule's box from
    :func:`uavcine.loop.placement.with_tracker_state` (the subject's image at t, the reach cut
    at the frame border), P(failure) from the estimator's Gaussian, as in every other tool.
    """
    fps, cam, radius = opt.fps, opt.camera, opt.target_radius
    config = opt.simulation_config()
    exact = config.exact_focal  # the loop's f_s: the exact silhouette
    try:
        heading = headings(p_s[None], config)[0]
    except ValueError:  # the subject never moves: its TCS has no course (f_max does not care)
        config = replace(config, min_heading_speed=0.0)
        heading = headings(p_s[None], config)[0]
    p_ulm = paper_prediction(p_s, fps).position  # (M, 3)
    x = tcs_from_wcs_yaw(p_d[3:] - p_ulm, np.cos(heading), np.sin(heading))
    x = np.where(np.linalg.norm(x, axis=-1, keepdims=True) > 1e-6, x, [0.0, 0.0, 1e-6])
    # A camera inside the subject's sphere has no silhouette: judged at the sphere's edge, and
    # nothing is feasible there.
    inside_sphere = np.linalg.norm(x, axis=-1) <= _CLOSE * radius
    x = np.where(
        inside_sphere[:, None],
        x * (_CLOSE * radius / np.linalg.norm(x, axis=-1, keepdims=True)),
        x,
    )
    name = opt.q_estimator
    spec = parse_estimator(name)
    estimator = {name: ESTIMATORS["paper"] if spec is None else spec}
    # One estimator pass over the track (the truth and what the estimator sees), the camera
    # where the log says the drone was; every shot type and the recorded zoom are judged on it.
    track = p_s[None]
    state = estimate_loop(
        track,
        track,
        np.zeros_like(track),
        cast(Motion, _Recorded(x)),
        config,
        estimator,
        sigma=opt.sigma,
        uav_sigma=opt.uav_sigma,
        aim="estimate",
    )[name]
    # The camera looks at the estimator's own prediction (the ULM point for the paper's
    # readings): the drone in that TCS.
    x = state.pose.x_plan
    if pitch is not None and np.isfinite(pitch[3:]).any():
        state = replace(state, pose=pitched_to(state.pose, pitch[3:]))
    rx = opt.receivers()
    if rx is not None:  # the receivers' frame-to-frame change moves the image too
        est = state.estimate
        state = replace(state, estimate=replace(est, variance=est.variance + rx.step_variance))
    dist_x = np.linalg.norm(x, axis=-1)
    m, n_shots = len(x), len(opt.shots)
    focal = focal[3:]
    has = np.isfinite(focal)
    cov_used = np.where(
        has,
        coverage_for_focal_length(
            np.where(has, focal, 1.0), dist_x, radius, camera=cam, exact=exact
        ),
        np.nan,
    )
    cov_shots = np.array([s.coverage for s in opt.shots])
    rows = [np.full(m, c) for c in cov_shots]
    if has.any():  # the recorded zoom's clip (the widest coverage where none is recorded)
        rows.append(np.where(has, cov_used, cov_shots[0]))
    coverage = np.stack(rows)  # (C, M): the loop broadcasts the coverage against (C, M)
    # The judgements are independent: at most CLIP_FRAMES coverage-frames at a time.
    per_call = max(1, CLIP_FRAMES // max(m, 1))
    parts = [judge_state(state, coverage[k : k + per_call]) for k in range(0, len(rows), per_call)]
    f_max_all = np.concatenate([j.f_max for j in parts])
    p_fail_all = np.concatenate([j.p_fail for j in parts])
    focal_all = np.concatenate([j.loop.focal for j in parts])
    r_all = np.concatenate([j.loop.r_max for j in parts])
    box_all = np.concatenate([j.loop.box for j in parts])
    over_all = np.concatenate([j.predicted_failure for j in parts])
    del parts  # the judgements' geometry: not held through the zoom question's judgement
    q = state.q_tcs[0]
    f_s = focal_length_for_coverage(cov_shots[:, None], dist_x, radius, camera=cam, exact=exact)
    tracker_ok, zoom_ok = judge(f_s, f_max_all[:n_shots], cam.focal_min, cam.focal_max)
    feasible = (tracker_ok & zoom_ok & ~inside_sphere).T  # (M, S)
    # The second question: with a zoom that reaches f_s, would the tracker have held it?
    f_zoom = f_max_with_zoom(state, coverage[:n_shots], f_s, f_max_all[:n_shots], per_call)
    judged = ~inside_sphere & ~np.isnan(f_s) & ~np.isnan(f_zoom)
    held = (f_s <= f_zoom) & (f_zoom > 0) & judged
    why = why_not(feasible.T, held, zoom_ok, judged, f_zoom, cam)
    half = np.zeros(m) if rx is None else distance_halfwidth(x, rx.sigma)
    sure = sure_verdicts(
        held, cov_shots, dist_x, half, cam, radius=radius, exact=exact,
        closest=_CLOSE * radius,
    )  # fmt: skip
    tight = tightest_shot(feasible)
    # The main columns: the recorded zoom where recorded, else the tightest feasible type
    # (the widest when none).
    main = np.where(has, n_shots, np.where(tight >= 0, tight, 0))
    at = (main, np.arange(m))
    box = box_all[at]
    f_main = focal_all[at]
    over = has & over_all[at]
    names = np.array([s.value for s in opt.shots] + [""])
    cols: dict[str, np.ndarray] = {
        "x1_m": x[:, 0],
        "x2_m": x[:, 1],
        "x3_m": x[:, 2],
        "heading_rad": heading,
        "q1_mps": q[:, 0],
        "q2_mps": q[:, 1],
        "q3_mps": q[:, 2],
        "f_max_m": f_max_all[at],
        "r_max_px": r_all[at],
        "tightest_shot": names[tight],
        "focal_used_m": focal,
        "coverage_used": cov_used,
        "focal_m": f_main,
        "prev_offset_per_m": np.hypot(box[:, 0], box[:, 1]) / f_main,
        "box_u_px": box[:, 0],
        "box_v_px": box[:, 1],
        "p_fail": p_fail_all[at],
        "distance_pm95_m": half,
        "over_limit": over,
        "motion_like": motion_labels(x, fps),
    }
    for k, s in enumerate(opt.shots):
        cols[f"ok_{s.value}"] = feasible[:, k]
        cols[f"held_{s.value}"] = held[k]
        cols[f"why_{s.value}"] = why[k]
        cols[f"sure_{s.value}"] = sure[k]
        cols[f"f_s_{s.value}_m"] = f_s[k]
        cols[f"f_max_{s.value}_m"] = f_max_all[k]
        cols[f"p_fail_{s.value}"] = p_fail_all[k]
    return cols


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


def shot_list(names: Sequence[str] | None) -> tuple[ShotType, ...]:
    """Shot types by name (widest first), all of them for None/empty."""
    if not names:
        return SHOT_TYPES
    chosen = {ShotType.parse(n) for n in names}
    return tuple(s for s in SHOT_TYPES if s in chosen)

"""On-line shot feasibility: one decision per video frame, as an on-board node makes it.

:class:`FeasibilityMonitor` is the batch checker (:mod:`uavcine.preflight.plan_check`) turned inside
out: :meth:`FeasibilityMonitor.update` receives the measured UAV and target positions of frame t
(WCS, ENU metres) and returns the :class:`Decision` about frame t + 1, with the closed loop's
placement (:mod:`uavcine.loop.simulation`):

1. v^_t = F (p~_t - p~_{t-1}) and p^_{t+1} = p~_t + v^_t / F (uniform linear motion);
2. the predicted TCS: origin p^_{t+1}, heading the course over the last ``heading_window_s``
   (held while that speed is below ``min_heading_speed``);
3. **x_{t+1} is the planned UAV position**, the motion model's ``position(t + 1/F)`` in that TCS.
   The measured UAV position does not enter the decision (the rule judges the shot the UAV is
   commanded to fly); it gives the diagnostic ``position_error`` only;
4. q_t: ``causal`` v^_t - v^_{t-1}; an estimator (``kf-cv`` by default, ``kf-ca``,
   ``polyfit-N``; :mod:`uavcine.estimation.online`) predicts p*_{t+1} and q*_t =
   F (p*_{t+1} - p^_{t+1}); ``lookahead`` F (p~_{t+1} - p^_{t+1}), with the fix the node has one
   frame later (then ``update`` at t decides about frame t); ``oracle`` has no on-line form;
5. f_s, and f_max of the rule (:class:`uavcine.loop.onboard.FrameKernel`: Eq (1) in the batch
   kernel's order, then for ``rule="tracker"`` the exact limit
   :func:`~uavcine.model.displacement.tracker_f_max` with o_t the tracker's box at frame t [px],
   given as ``box_offset_px`` or estimated from frame t's fix and the camera commanded for it,
   searched there in pixels whatever the zoom; a tracker model's reach is cut at the frame
   border by that box, as in the loop),
   judged by :func:`~uavcine.model.feasibility.judge`, for the shot and the six shot types;
6. P(failure): the estimate's Gaussian projected on the commanded camera's image, about the
   centre (``paper``) or the box (``tracker``), as the batch loop's
   (:func:`uavcine.estimation.exceedance.disk_exceedance_one`; the UAV's sigma counts for
   ``tracker`` only: the paper rule's ground truth cancels it).

Equal to the batch given the same fixes (and boxes): f_max, the decisions and P(failure), frame
for frame, to rounding (tests); but the batch back-fills the heading of a window that starts
below ``min_heading_speed``, where the monitor reports ``reason="warmup"``.

Every quantity of a frame comes from the on-board kernel :mod:`uavcine.loop.onboard`, which
:class:`uavcine.onboard.governor.ShotGovernor` shares: the same inputs give the same
f_max and P(failure) in both (a test). Speed: scalar :mod:`math`, no numpy per update
(``benchmarks/bench_monitor.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from uavcine.estimation.online import (
    OnlineKalman,
    OnlinePolyfit,
    estimator_names,
    make_online,
)
from uavcine.estimation.readings import READING_VARIANCE, causal_q, lookahead_q
from uavcine.loop.onboard import FrameKernel, Placement, Pose, offset_per_m, scalar_position
from uavcine.loop.params import TOOL_DEFAULTS, default
from uavcine.model.camera import Camera
from uavcine.model.feasibility import RULES, RMaxPolicy, judge, radius_model
from uavcine.model.motions import Motion
from uavcine.model.shots import SHOT_TYPES, ShotType
from uavcine.model.tracker_models import TrackerModel
from uavcine.onboard.decision import Decision
from uavcine.util.validation import positive_float

__all__ = ["Decision", "FeasibilityMonitor", "scalar_position"]

_NAN = math.nan
_REASONS = (("both", "tracker"), ("zoom", "ok"))  # [tracker_ok][zoom_ok]


class FeasibilityMonitor:
    """Frame-by-frame feasibility of one planned shot, as an on-board node decides it.

    Each :meth:`update` takes frame t's measured UAV and target positions (ENU metres, e.g.
    from :class:`uavcine.sources.geodesy.EnuFrame`) and returns the :class:`Decision` about
    frame t + 1: the target's predicted position (uniform linear motion, ULM), the target-centred
    frame (TCS) oriented by its course over ``heading_window_s``, the motion's planned UAV
    position there (the decision judges the commanded shot; the measured UAV position gives
    ``position_error`` only), q_t from ``q_estimator``, then f_s against f_max of ``rule``
    (Eq 1 and Eq 6; the ``tracker`` rule judges the image's move from the tracker's previous
    box, ``box_offset_px``) and P(failure) from the estimator's Gaussian. The six shot types are
    judged too (``Decision.tightest``). The same decisions and P(failure) as the batch checker
    (:func:`uavcine.check_plan`) given the same fixes, but the first frames, until the filter
    has fixes and the target has moved, are ``reason="warmup"``. Scalar, no numpy per update.

    Parameters
    ----------
    camera : Camera
        Resolution, pixel size, zoom range.
    shot : ShotType or float
        The planned shot type (its nominal coverage) or a coverage c_s in (0, 1].
    motion : Motion
        The planned motion; its clock is the ``t`` passed to :meth:`update`.
    fps : float
        Frame rate F [Hz].
    target_radius : float
        Sphere radius R_t [m].
    r_max : AdaptiveRMax, FixedRMax or TrackerModel, optional
        The radius model; default ``radius_model(TOOL_DEFAULTS["tracker"])`` (KCF's reach).
    q_estimator : str
        ``causal``, ``lookahead`` (the paper's readings) or an estimator: ``kf-cv`` (default),
        ``kf-ca``, ``kf-cv-ss``, ``kf-ca-ss``, ``polyfit-N`` (:mod:`uavcine.estimation.online`).
    sigma : float or (float, float, float)
        Per-axis sigma of the target's fixes [m]: the filters' and P(failure)'s noise.
    uav_sigma : float or (float, float, float), optional
        The UAV receiver's [m] (default ``sigma``): in P(failure) of the tracker rule only.
    rule : {"paper", "tracker"}
        The feasibility rule (:func:`uavcine.model.feasibility.rule_f_max`); default tracker.
    exact_focal : bool
        f_s from the exact silhouette (default) or Eq (14).
    min_heading_speed : float
        Speed [m/s] below which the TCS heading is held.
    heading_window_s : float
        Baseline [s] of the course estimate that orients the TCS (``SimulationConfig``'s).
    """

    __slots__ = (
        "_a_prev",
        "_cov7",
        "_cut",
        "_dt",
        "_est",
        "_focal_prev",
        "_kernel",
        "_lookahead",
        "_paper_var",
        "_pending",
        "_placement",
        "_planned",
        "_pose_prev",
        "_r_shot",
        "_rk7",
        "_roi7",
        "_setpoint",
        "_uav_var",
        "camera",
        "coverage",
        "q_estimator",
        "rule",
    )

    def __init__(
        self,
        camera: Camera,
        shot: ShotType | float,
        motion: Motion,
        *,
        fps: float = default("fps"),
        target_radius: float = default("target_radius"),
        r_max: RMaxPolicy | None = None,
        q_estimator: str = TOOL_DEFAULTS["q_estimator"],
        sigma: float | tuple[float, float, float] = default("noise_sigma"),
        uav_sigma: float | tuple[float, float, float] | None = None,
        rule: str = TOOL_DEFAULTS["rule"],
        exact_focal: bool = default("exact_focal"),
        min_heading_speed: float = default("min_heading_speed"),
        heading_window_s: float = default("heading_window_s"),
    ) -> None:
        if q_estimator == "oracle":
            raise ValueError(
                "'q_estimator' 'oracle' needs the true target position: it has no on-line form"
            )
        fps = positive_float(fps, "fps")
        try:
            online = make_online(q_estimator, fps, sigma)
        except ValueError:
            raise ValueError(
                f"'q_estimator' must be one of {estimator_names()}: {q_estimator!r}"
            ) from None
        if rule not in RULES:
            raise ValueError(f"'rule' must be one of {', '.join(RULES)}: {rule!r}")
        cov = shot.coverage if isinstance(shot, ShotType) else positive_float(shot, "shot")
        if cov > 1:
            raise ValueError(f"'shot' as a coverage must be in (0, 1]: {shot!r}")
        self.camera = camera
        self.coverage = cov
        self.q_estimator = q_estimator
        self.rule = rule
        self._dt = 1.0 / fps
        policy = r_max if r_max is not None else radius_model(TOOL_DEFAULTS["tracker"])
        self._kernel = FrameKernel(
            camera,
            fps=fps,
            target_radius=positive_float(target_radius, "target_radius"),
            radius_model=policy,
            rule=rule,
            exact_focal=exact_focal,
        )
        self._placement = Placement(
            motion, fps, positive_float(heading_window_s, "heading_window_s"), min_heading_speed
        )
        self._lookahead = q_estimator == "lookahead"
        self._est: OnlineKalman | OnlinePolyfit | None = online
        s = (sigma, sigma, sigma) if isinstance(sigma, int | float) else sigma
        s2 = tuple(float(v) * float(v) for v in s)
        # The paper readings' variance of p_{t+1} about their estimate (estimation.readings).
        k = READING_VARIANCE["lookahead" if self._lookahead else "causal"]
        self._paper_var = (k * s2[0], k * s2[1], k * s2[2])
        # The UAV's receiver error at t + 1 displaces the camera from the one the box was seen
        # in at t: the tracker rule's displacement spreads by its variance. The paper rule's
        # ground truth sees the target and the predicted target from the same camera, where
        # that error cancels (docs/model.md, "P(failure) calibration").
        u = sigma if uav_sigma is None else uav_sigma
        u3 = (u, u, u) if isinstance(u, int | float) else u
        self._uav_var = (
            tuple(float(v) * float(v) for v in u3) if rule == "tracker" else (0.0, 0.0, 0.0)
        )
        # The six shot types' coverages and the planned one (last, unless it is one of the six:
        # ``_planned`` indexes it), and their radii at the nominal coverage; a tracker model's
        # reach is cut at the frame border per update under the tracker rule.
        six = tuple(st.coverage for st in SHOT_TYPES)
        self._planned = six.index(cov) if cov in six else 6
        self._cov7 = six if cov in six else (*six, cov)
        self._roi7 = self._kernel.rois(self._cov7)
        self._rk7 = self._kernel.radii_of(self._roi7, None, 0.0)
        self._r_shot = self._rk7[self._planned]
        self._cut = rule == "tracker" and isinstance(policy, TrackerModel)
        self.reset()

    def reset(self) -> None:
        """Forget every fix (a new shot, or a target re-acquired)."""
        self._placement.reset()
        self._pending: Pose | None = None
        self._setpoint: tuple[float, float, float] | None = None
        # The camera of the last judged frame (pose, lens-clamped focal length) and, for
        # ``lookahead``, that frame's fix: frame t's image offset for the tracker rule.
        self._pose_prev: Pose | None = None
        self._focal_prev = math.nan
        self._a_prev: tuple[float, float, float] | None = None
        if self._est is not None:
            self._est.reset()

    def update(
        self,
        t: float,
        uav_position: Sequence[float],
        target_position: Sequence[float],
        *,
        box_offset_px: tuple[float, float] | None = None,
    ) -> Decision:
        """Take frame t's fixes and decide about frame t + 1 (``lookahead``: frame t).

        Parameters
        ----------
        t : float
            Time of frame t on the motion's clock [s].
        uav_position, target_position : sequence of 3 floats
            Measured UAV and target positions at frame t, WCS [m].
        box_offset_px : (float, float), optional
            The tracker's box centre at the previous judged frame, (u right, v down) from the
            principal point [px]: o_t of the ``tracker`` rule. Without it o_t is estimated
            from that frame's target fix and the camera commanded for it.

        Returns
        -------
        Decision
            About frame t + 1 (``causal`` and the estimators) or frame t (``lookahead``).
        """
        pe, pn, pu = target_position
        pe, pn, pu = float(pe), float(pn), float(pu)
        sp = self._setpoint
        err = math.dist(uav_position, sp) if sp is not None else _NAN  # a diagnostic only
        est = self._est
        if est is not None:
            est.update(pe, pn, pu)
        pl = self._placement
        if pl.observe(pe, pn, pu) == 0:
            self._setpoint = None
            return self._warmup(t, err)
        fps = pl.fps
        if self._lookahead:
            pending = self._pending
            decision = None
            if pending is not None:
                # q_t = F (p~_{t+1} - p^_{t+1}) for the frame planned at the previous update.
                q = pending.to_tcs(
                    lookahead_q(pe, pending.pred_e, fps),
                    lookahead_q(pn, pending.pred_n, fps),
                    lookahead_q(pu, pending.pred_u, fps),
                )
                decision = self._decide(
                    t, q, pending, err, (pe, pn, pu), self._paper_var, self._a_prev,
                    box_offset_px,
                )  # fmt: skip
                self._a_prev = (pe, pn, pu)  # the judged frame's fix, for the next o_t
            if pl.have_heading:
                nxt = self._pending = pl.pose(t + self._dt)
                self._setpoint = (nxt.cam_e, nxt.cam_n, nxt.cam_u)
            else:
                self._pending = None
                self._setpoint = None
            return decision if decision is not None else self._warmup(t, err)

        v_prev = pl.velocity_prev
        if v_prev is None or not pl.have_heading:
            self._setpoint = None
            return self._warmup(t + self._dt, err)
        pose = pl.pose(t + self._dt)
        self._setpoint = (pose.cam_e, pose.cam_n, pose.cam_u)
        if est is None:
            # q_t = v^_t - v^_{t-1}; the estimate p^_{t+1} + q_t / F (estimator_loop.py).
            v = pl.velocity
            assert v is not None
            qe = causal_q(v[0], v_prev[0])
            qn = causal_q(v[1], v_prev[1])
            qu = causal_q(v[2], v_prev[2])
            mean = (pose.pred_e + qe / fps, pose.pred_n + qn / fps, pose.pred_u + qu / fps)
            var = self._paper_var
        else:
            # q*_t = F (p*_{t+1} - p^_{t+1}), the estimator's deviation from the placement.
            qe = (est.pe - pose.pred_e) * fps
            qn = (est.pn - pose.pred_n) * fps
            qu = (est.pu - pose.pred_u) * fps
            mean = (est.pe, est.pn, est.pu)
            var = est.var
        return self._decide(
            t + self._dt, pose.to_tcs(qe, qn, qu), pose, err, mean, var, (pe, pn, pu),
            box_offset_px,
        )  # fmt: skip

    def _warmup(self, t: float, err: float) -> Decision:
        nan3 = (_NAN, _NAN, _NAN)
        return Decision(
            t,
            _NAN,
            _NAN,
            _NAN,
            False,
            False,
            False,
            "warmup",
            None,
            0,
            self._r_shot,
            _NAN,
            nan3,
            err,
            _NAN,
            0.0,
        )

    def _prev_offset(
        self, fix: tuple[float, float, float] | None, box: tuple[float, float] | None
    ) -> tuple[float, float]:
        """o_t / f_t [px/m] as (u, v): the box's, or the fix projected by the camera commanded
        for the previous judged frame; (0, 0) when there is none (the first decision)."""
        pose = self._pose_prev
        if pose is None:
            return (0.0, 0.0)
        if box is not None:
            f = self._focal_prev
            return (float(box[0]) / f, float(box[1]) / f)
        if fix is None:
            return (0.0, 0.0)
        k = self._kernel
        return offset_per_m(pose, fix, k.sx, k.sy)

    def _decide(
        self,
        t: float,
        q: tuple[float, float, float],
        pose: Pose,
        err: float,
        mean: tuple[float, float, float],
        var: tuple[float, float, float],
        prev_fix: tuple[float, float, float] | None,
        box: tuple[float, float] | None,
    ) -> Decision:
        """Eq (1), the rule and Eq (6) at the pose's planned x with q (TCS axes) [m/s];
        P(failure) of the estimate ``mean`` (WCS [m]) with per-axis variance ``var``."""
        k = self._kernel
        fd = k.focal_depth(pose.distance)
        f7 = k.focals(self._cov7, fd)
        planned = self._planned
        f_s = f7[planned]
        focal = k.clamp(f_s)  # the lens-clamped focal length used
        # The tracker rule: frame t's box o_t (a_vec = o_t / f_t) and, for a tracker model, its
        # reach cut by the box's distance to the frame border.
        a_vec = (0.0, 0.0)
        a_t = 0.0
        o_u = o_v = 0.0
        radii = self._rk7
        if k.tracker_rule:
            a_vec = self._prev_offset(prev_fix, box)
            a_t = k.offset_norm(a_vec)
            # o_t [px]: the tracker searches there at t + 1 whatever the zoom
            # (uavcine.model.displacement), so the box is in frame t's pixels.
            if self._pose_prev is not None:  # else no box yet: o_t = 0
                o_u, o_v = a_vec[0] * self._focal_prev, a_vec[1] * self._focal_prev
            if self._cut:
                radii = k.radii_of(self._roi7, (o_u / focal, o_v / focal), focal)
        # f_max of the rule for the six shot types and the planned coverage.
        limits = k.f_max(pose, q, radii, o_u, o_v)
        mask = 0
        tightest = None
        lo, hi = k.camera.focal_min, k.camera.focal_max
        for i in range(6):
            tk, zk = judge(f7[i], limits[i], lo, hi)
            if tk and zk:
                mask |= 1 << i
                tightest = i
        f_max = limits[planned]
        tracker_ok, zoom_ok = judge(f_s, f_max, lo, hi)
        reason = _REASONS[tracker_ok][zoom_ok]
        radius = radii[planned]
        if focal != f_s:
            # The lens clamps: the achieved coverage's radius (uavcine.loop.placement.place).
            o_per_m = (o_u / focal, o_v / focal)  # o_t per metre of the focal length used
            radius = k.radius(k.achieved(focal, fd), o_per_m if k.tracker_rule else None, focal)
        u = self._uav_var
        g = k.gaussian(pose, mean, (var[0] + u[0], var[1] + u[1], var[2] + u[2]))
        p_fail = k.p_failure(g, (o_u / focal, o_v / focal), focal, radius)
        self._pose_prev = pose
        self._focal_prev = focal
        return Decision(
            t,
            f_s,
            f_max,
            f_max / f_s - 1.0,
            tracker_ok and zoom_ok,
            tracker_ok,
            zoom_ok,
            reason,
            None if tightest is None else SHOT_TYPES[tightest],
            mask,
            radii[planned],
            pose.distance,
            (pose.cam_e, pose.cam_n, pose.cam_u),
            err,
            p_fail,
            a_t,
        )

"""On-line shot feasibility: one decision per video frame, as an on-board node makes it.

:class:`FeasibilityMonitor` is the batch checker (:mod:`uavcine.planning.plan_check`) turned inside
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
5. f_s, and f_max of the rule (:func:`uavcine.model.feasibility.rule_f_max`'s arithmetic:
   Eq (1) in the batch kernel's order, then for ``rule="tracker"`` the exact limit
   :func:`~uavcine.model.displacement.tracker_f_max` with o_t the tracker's box at frame t [px],
   given as ``box_offset_px`` or estimated from frame t's fix and the camera commanded for it;
   a tracker model's reach is cut at the frame border as in the loop),
   judged by :func:`~uavcine.model.feasibility.judge`, for the shot and the six shot types;
6. P(failure): the estimate's Gaussian projected on the commanded camera's image, about the
   centre (``paper``) or the box (``tracker``), as ``estimator_loop._failure_probability``
   (the UAV's sigma counts for ``tracker`` only: the paper rule's ground truth cancels it).

Equal to the batch given the same fixes (and boxes): f_max, the decisions and P(failure), frame
for frame, to rounding (tests); but the batch back-fills the heading of a window that starts
below ``min_heading_speed``, where the monitor reports ``reason="warmup"``. Speed: scalar
:mod:`math`, constants precomputed, one small numpy call per update for the tracker rule
(``benchmarks/bench_monitor.py``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from uavcine.estimation.online import (
    OnlineKalman,
    OnlinePolyfit,
    estimator_names,
    gaussian_disk_exceedance,
    make_online,
)
from uavcine.estimation.readings import causal_q, lookahead_q, predict, velocity
from uavcine.loop.params import TOOL_DEFAULTS, default
from uavcine.model.camera import Camera
from uavcine.model.displacement import image_motion_per_m, pixel_search_limit
from uavcine.model.feasibility import RULES, RMaxPolicy, judge, radius_model
from uavcine.model.motions import Motion
from uavcine.model.shots import SHOT_TYPES, ShotType
from uavcine.model.tracker_models import TrackerModel
from uavcine.planning.decision import Decision
from uavcine.planning.scalar_geometry import (
    camera_rows,
    fmax_special,
    image_gaussian,
    offset_per_m,
    scalar_position,
)
from uavcine.util.validation import positive_float

__all__ = ["Decision", "FeasibilityMonitor", "scalar_position"]

_NAN = math.nan
_INF = math.inf
_REASONS = (("both", "tracker"), ("zoom", "ok"))  # [tracker_ok][zoom_ok]


class FeasibilityMonitor:
    """Frame-by-frame feasibility of one shot (module docstring).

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
        "_c",
        "_cam_prev",
        "_coef",
        "_dt",
        "_e_prev",
        "_est",
        "_exact",
        "_flens",
        "_fmin",
        "_fps",
        "_fr_buf",
        "_have_heading",
        "_hist_e",
        "_hist_n",
        "_lookahead",
        "_min_speed",
        "_n_prev",
        "_paper_var",
        "_pending",
        "_position",
        "_r2",
        "_r_shot",
        "_radius",
        "_reach",
        "_rk",
        "_rk7",
        "_roi7",
        "_s",
        "_setpoint",
        "_shot_coef",
        "_step",
        "_sx",
        "_sxsy",
        "_sy",
        "_sy2",
        "_tracker_rule",
        "_two_r",
        "_u_prev",
        "_uav_var",
        "_v_prev",
        "_window",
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
        self._tracker_rule = rule == "tracker"
        self._fps = positive_float(fps, "fps")
        self._dt = 1.0 / self._fps
        radius = positive_float(target_radius, "target_radius")
        self._r2 = radius * radius
        self._two_r = 2.0 * radius
        self._exact = bool(exact_focal)
        self._lookahead = q_estimator == "lookahead"
        self._est: OnlineKalman | OnlinePolyfit | None = online
        s = (sigma, sigma, sigma) if isinstance(sigma, int | float) else sigma
        s2 = tuple(float(v) * float(v) for v in s)
        # The paper readings' variance of p_{t+1} about their estimate (estimator_loop.py):
        # causal 19 sigma^2 (its weights 3, -3, 1), lookahead sigma^2 (the fix of t + 1 itself).
        k = 1.0 if self._lookahead else 19.0
        self._paper_var = (k * s2[0], k * s2[1], k * s2[2])
        # The UAV's receiver error at t + 1 displaces the camera from the one the box was seen
        # in at t: the tracker rule's displacement spreads by its variance. The paper rule's
        # ground truth sees the target and the predicted target from the same camera, where
        # that error cancels (docs/model.md, "P(failure) calibration").
        u = sigma if uav_sigma is None else uav_sigma
        u3 = (u, u, u) if isinstance(u, int | float) else u
        self._uav_var = (
            tuple(float(v) * float(v) for v in u3) if self._tracker_rule else (0.0, 0.0, 0.0)
        )
        self._min_speed = float(min_heading_speed)
        # The course estimate's baseline in frames, and a ring of the last W + 1 fixes for it.
        self._window = max(1, round(positive_float(heading_window_s, "heading_window_s") * fps))
        self._hist_e = [0.0] * (self._window + 1)
        self._hist_n = [0.0] * (self._window + 1)
        self._position = scalar_position(motion)
        h = camera.height_px
        sy = camera.pixel_height
        self._sx = camera.pixel_width
        self._sy = sy
        self._sy2 = sy * sy
        self._sxsy = camera.pixel_width * sy
        self._fmin = camera.focal_min
        self._flens = camera.focal_max
        policy = r_max if r_max is not None else radius_model(TOOL_DEFAULTS["tracker"])
        self._radius = policy
        # f_s = (c H s_y) * depth / (2 R_t) and R(c H / 2): per coverage, fixed (shots.py and
        # feasibility.py, in their operation order).
        self._coef = tuple(s.coverage * h * sy for s in SHOT_TYPES)
        self._rk = tuple(float(policy(s.coverage * h / 2.0, h)) for s in SHOT_TYPES)
        self._shot_coef = cov * h * sy
        self._r_shot = float(policy(cov * h / 2.0, h))
        # The tracker rule calls displacement_limit once per update for the seven radii.
        self._rk7 = (*self._rk, self._r_shot)
        self._roi7 = np.array([s.coverage * h / 2.0 for s in SHOT_TYPES] + [cov * h / 2.0])
        # A tracker model's reach is cut at the frame border under the tracker rule.
        cut = self._tracker_rule and isinstance(policy, TrackerModel)
        self._reach = policy.reach_px if cut and isinstance(policy, TrackerModel) else None
        self._fr_buf = np.empty(7)
        self.reset()

    def reset(self) -> None:
        """Forget every fix (a new shot, or a target re-acquired)."""
        self._step = 0
        self._e_prev = self._n_prev = self._u_prev = 0.0
        self._v_prev: tuple[float, float, float] | None = None
        self._have_heading = False
        self._c, self._s = 1.0, 0.0
        self._pending: tuple[float, ...] | None = None
        self._setpoint: tuple[float, float, float] | None = None
        # The camera of the last judged frame (setpoint, rows, lens-clamped focal length) and,
        # for ``lookahead``, that frame's fix: frame t's image offset for the tracker rule.
        self._cam_prev: tuple[float, ...] | None = None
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
        """Take frame t's fixes and decide (module docstring).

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
        ue, un, uu = uav_position
        sp = self._setpoint
        err = (
            math.sqrt(
                (float(ue) - sp[0]) ** 2 + (float(un) - sp[1]) ** 2 + (float(uu) - sp[2]) ** 2
            )
            if sp is not None
            else _NAN
        )
        est = self._est
        if est is not None:
            est.update(pe, pn, pu)
        step = self._step
        self._step = step + 1
        ring = self._window + 1
        self._hist_e[step % ring] = pe
        self._hist_n[step % ring] = pn
        if step == 0:
            self._e_prev, self._n_prev, self._u_prev = pe, pn, pu
            self._setpoint = None
            return self._warmup(t, err)
        fps = self._fps
        # v^_t, p^_{t+1} and q_t from uavcine.estimation.readings: the batch loop's formulas.
        ve = velocity(pe, self._e_prev, fps)
        vn = velocity(pn, self._n_prev, fps)
        vu = velocity(pu, self._u_prev, fps)
        self._e_prev, self._n_prev, self._u_prev = pe, pn, pu
        # The TCS heading: course over the last W frames (uavcine.loop.placement.headings).
        back = step - self._window if step > self._window else 0
        span = (step - back) / fps
        he = (pe - self._hist_e[back % ring]) / span
        hn = (pn - self._hist_n[back % ring]) / span
        if math.hypot(he, hn) >= self._min_speed:
            psi = math.atan2(hn, he)
            self._c, self._s = math.cos(psi), math.sin(psi)
            self._have_heading = True
        v_prev = self._v_prev
        self._v_prev = (ve, vn, vu)
        c, s = self._c, self._s

        if self._lookahead:
            pending = self._pending
            decision = None
            if pending is not None:
                # q_t = F (p~_{t+1} - p^_{t+1}) for the frame planned at the previous update.
                qe = lookahead_q(pe, pending[0], fps)
                qn = lookahead_q(pn, pending[1], fps)
                qu = lookahead_q(pu, pending[2], fps)
                pc, ps = pending[3], pending[4]
                decision = self._decide(
                    t,
                    pc * qe + ps * qn,
                    pc * qn - ps * qe,
                    qu,
                    pending,
                    err,
                    (pe, pn, pu),
                    self._paper_var,
                    self._a_prev,
                    box_offset_px,
                )
                self._a_prev = (pe, pn, pu)  # the judged frame's fix, for the next o_t
            if self._have_heading:
                self._pending = self._plan(t + self._dt, pe, pn, pu, ve, vn, vu, c, s)
                self._setpoint = (self._pending[5], self._pending[6], self._pending[7])
            else:
                self._pending = None
                self._setpoint = None
            return decision if decision is not None else self._warmup(t, err)

        if v_prev is None or not self._have_heading:
            self._setpoint = None
            return self._warmup(t + self._dt, err)
        geo = self._plan(t + self._dt, pe, pn, pu, ve, vn, vu, c, s)
        self._setpoint = (geo[5], geo[6], geo[7])
        if est is None:
            # q_t = v^_t - v^_{t-1}; the estimate p^_{t+1} + q_t / F (estimator_loop.py).
            qe = causal_q(ve, v_prev[0])
            qn = causal_q(vn, v_prev[1])
            qu = causal_q(vu, v_prev[2])
            mean = (geo[0] + qe / fps, geo[1] + qn / fps, geo[2] + qu / fps)
            var = self._paper_var
        else:
            # q*_t = F (p*_{t+1} - p^_{t+1}), the estimator's deviation from the placement.
            qe = (est.pe - geo[0]) * fps
            qn = (est.pn - geo[1]) * fps
            qu = (est.pu - geo[2]) * fps
            mean = (est.pe, est.pn, est.pu)
            var = est.var
        # q in TCS axes (uavcine.loop.placement.tcs_from_wcs_yaw).
        return self._decide(
            t + self._dt,
            c * qe + s * qn,
            c * qn - s * qe,
            qu,
            geo,
            err,
            mean,
            var,
            (pe, pn, pu),
            box_offset_px,
        )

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

    def _plan(
        self,
        t_next: float,
        pe: float,
        pn: float,
        pu: float,
        ve: float,
        vn: float,
        vu: float,
        c: float,
        s: float,
    ) -> tuple[float, ...]:
        """Geometry of frame t + 1: (p^ e, n, u, cos, sin, setpoint e, n, u, x1, x2, x3)."""
        fps = self._fps
        ee = predict(pe, ve, fps)
        en = predict(pn, vn, fps)
        eu = predict(pu, vu, fps)
        x1, x2, x3 = self._position(t_next)
        # Setpoint: p^ + x in WCS axes (uavcine.loop.placement.wcs_from_tcs_yaw).
        return (
            ee,
            en,
            eu,
            c,
            s,
            ee + (c * x1 + -s * x2),
            en + (c * x2 - -s * x1),
            eu + x3,
            x1,
            x2,
            x3,
        )

    def _prev_offset(
        self, fix: tuple[float, float, float] | None, box: tuple[float, float] | None
    ) -> tuple[float, float]:
        """o_t / f_t [px/m] as (u, v): the box's, or the fix projected by the camera commanded
        for the previous judged frame; (0, 0) when there is none (the first decision)."""
        cam = self._cam_prev
        if cam is None:
            return (0.0, 0.0)
        if box is not None:
            return (float(box[0]) / cam[12], float(box[1]) / cam[12])
        if fix is None:
            return (0.0, 0.0)
        return offset_per_m(cam, fix, self._sx, self._sy)

    def _decide(
        self,
        t: float,
        q1: float,
        q2: float,
        q3: float,
        geo: tuple[float, ...],
        err: float,
        mean: tuple[float, float, float],
        var: tuple[float, float, float],
        prev_fix: tuple[float, float, float] | None,
        box: tuple[float, float] | None,
    ) -> Decision:
        """Eq (1), the rule and Eq (6) at the planned x of ``geo`` with q (TCS axes) [m/s];
        P(failure) of the estimate ``mean`` (WCS [m]) with per-axis variance ``var``."""
        x1, x2, x3 = geo[8], geo[9], geo[10]
        fps, sx = self._fps, self._sx
        # Eq (1) in constraints._fmax_fast's order (module docstring of constraints.py).
        d2 = x1 * x1 + x2 * x2
        n2 = x3 * x3 + d2
        e2 = q1 * x1 + q2 * x2
        e3 = q2 * x1 - q1 * x2
        depth = n2 * fps - e2 - q3 * x3  # E1 + F |x|^2
        a = (q3 * d2 - x3 * e2) * sx
        den = math.sqrt(a * a + e3 * e3 * self._sy2 * n2)
        base = math.sqrt(d2) * (depth if depth > 0.0 else 0.0)
        sxsy = self._sxsy
        special = den == 0.0
        z = math.sqrt(n2)
        # f_s depth: the exact silhouette sqrt(z^2 - R^2), or z itself (Eq 14).
        fd = math.sqrt(z * z - self._r2) if self._exact else z
        two_r, fmin, flens = self._two_r, self._fmin, self._flens

        f_s = self._shot_coef * fd / two_r
        focal = f_s if f_s >= fmin else fmin  # the lens-clamped focal length used
        focal = focal if focal <= flens else flens
        # The tracker rule: frame t's box o_t (a_vec = o_t / f_t) and, for a tracker model, its
        # reach cut by the box's distance to the frame border (uavcine.loop.placement).
        a_vec = (0.0, 0.0)
        a_t = 0.0
        radii = self._rk7
        border = _INF
        reach = self._reach
        if self._tracker_rule:
            a_vec = self._prev_offset(prev_fix, box)
            a_t = math.hypot(a_vec[0], a_vec[1])
            f_t = 0.0 if self._cam_prev is None else self._cam_prev[12]
            a_vec = (a_vec[0] * f_t, a_vec[1] * f_t)  # o_t [px], searched whatever the zoom
            if reach is not None:
                cam = self.camera
                border = min(cam.width_px / 2 - abs(a_vec[0]), cam.height_px / 2 - abs(a_vec[1]))
                if border != border:  # nan: the box is off the image (inf - inf)
                    border = -_INF
                radii = tuple(reach(self._roi7, cam.height_px, border).tolist())
        # f_R of Eq (1) for the six shot types and the planned coverage (last).
        buf = self._fr_buf
        for k in range(7):
            r = radii[k]
            if r <= 0.0:
                fm = 0.0
            elif special:
                fm = fmax_special(x1, x2, x3, q1, q2, q3, r, self._fps, self._sx, self._sy)
            else:
                fm = base * r * sxsy / den
                if not -_INF < fm < _INF:
                    fm = fmax_special(x1, x2, x3, q1, q2, q3, r, self._fps, self._sx, self._sy)
            buf[k] = fm
        limits = buf.tolist()
        if self._tracker_rule:
            g = image_motion_per_m(x1, x2, x3, q1, q2, q3, fps=fps, pixel_size=(sx, self._sy))
            limits = [float(pixel_search_limit(g.u, g.v, *a_vec, r)) for r in radii]
        mask = 0
        tightest = None
        coefs = self._coef
        for k in range(6):
            tk, zk = judge(coefs[k] * fd / two_r, limits[k], fmin, flens)
            if tk and zk:
                mask |= 1 << k
                tightest = k
        f_max = limits[6]
        tracker_ok, zoom_ok = judge(f_s, f_max, fmin, flens)
        reason = _REASONS[tracker_ok][zoom_ok]
        radius = radii[6]
        if focal != f_s:
            # The lens clamps: the achieved coverage's radius (uavcine.loop.placement.place).
            h = self.camera.height_px
            roi = focal * two_r / (h * self._sy * fd) * h / 2.0
            radius = float(reach(roi, h, border) if reach is not None else self._radius(roi, h))
        p_fail = self._p_fail(geo, focal, radius, mean, var, a_vec)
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
            radii[6],
            z,
            (geo[5], geo[6], geo[7]),
            err,
            p_fail,
            a_t,
        )

    def _p_fail(
        self,
        geo: tuple[float, ...],
        focal: float,
        radius: float,
        mean: tuple[float, float, float],
        var: tuple[float, float, float],
        a_vec: tuple[float, float],
    ) -> float:
        """P(failure) at the commanded camera (estimator_loop._failure_probability, scalar),
        and remember that camera for the next frame's o_t."""
        rows = camera_rows(geo[8], geo[9], geo[10], geo[3], geo[4])
        cam = (geo[5], geo[6], geo[7], *rows, focal)
        self._cam_prev = cam
        if not radius > 0.0:
            return 1.0
        u = self._uav_var
        g = image_gaussian(
            cam, mean, (var[0] + u[0], var[1] + u[1], var[2] + u[2]), self._sx, self._sy
        )
        if g is None:
            return 1.0  # the estimate is behind the camera
        m1, m2, c11, c12, c22 = g
        if self._tracker_rule:
            m1 -= a_vec[0]  # about the previous box o_t [px] (set in _decide)
            m2 -= a_vec[1]
            if not math.isfinite(m1):
                return 1.0
        return gaussian_disk_exceedance(m1, m2, c11, c12, c22, radius)

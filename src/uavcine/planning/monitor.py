"""On-line shot feasibility: one decision per video frame, as an on-board node makes it.

:class:`FeasibilityMonitor` is the batch checker (:mod:`uavcine.planning.plan_check`) turned inside
out:
:meth:`FeasibilityMonitor.update` receives the measured UAV and target positions of frame t (WCS,
ENU metres) and returns the :class:`Decision` about frame t + 1, with the same estimator as the
closed loop of :mod:`uavcine.loop.simulation`:

1. v^_t = F (p~_t - p~_{t-1}), the velocity from the last two target fixes;
2. p^_{t+1} = p~_t + v^_t / F, the prediction by uniform linear motion;
3. the predicted TCS: origin p^_{t+1}, heading the course over the last ``heading_window_s``
   (atan2 of p~_t - p~_{t-W}; held while that speed is below ``min_heading_speed``);
4. **x_{t+1} is the planned UAV position**, the motion model's ``position(t + 1/F)`` in that TCS,
   exactly as the batch loop uses it. The measured UAV position does not enter the decision: the
   rule judges the shot the UAV is commanded to fly (Eq 1 needs the camera pose at t + 1, which
   is the setpoint, not where the UAV was at t). The measurement is used for a diagnostic only,
   ``position_error``: its distance from the setpoint the previous update commanded for frame t.
   A large value means the UAV is not where the plan (and so the decision) assumes;
5. q_t = v^_t - v^_{t-1} (``causal``), the velocity change over the last step;
6. f_s of the shot at |x_{t+1}|, f_max (Eq 1) with R_max of the shot's coverage, and the same for
   the six shot types ELS..CU (their feasible set and the tightest of them).

``q_estimator="lookahead"`` reads q_t = F (p~_{t+1} - p^_{t+1}) with the fix of frame t + 1, which
the node has only one frame later: then :meth:`~FeasibilityMonitor.update` at frame t returns
the decision about frame t itself (made from the geometry planned at t - 1 and the fix just
received). ``oracle`` needs the true target position and has no on-line form.

Equal to the batch checker: given the same fixes, f_max agrees to rounding (the arithmetic is
Eq (1) in the batch kernel's order, :func:`uavcine.model.constraints._fmax_fast`; only cos, sin and
atan2 of :mod:`math` and numpy may differ in the last bit) and the decisions are the same. One
difference by construction: the batch back-fills the heading of a window that starts below
``min_heading_speed`` from its first defined one (it knows the future); the monitor cannot, and
reports ``reason="warmup"`` until the target has moved fast enough once.

Speed: a scalar path in :mod:`math`, constants precomputed, no numpy and no containers per call
beyond the returned tuples (a few microseconds per update; ``benchmarks/bench_monitor.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Literal, NamedTuple

from uavcine.estimation.readings import causal_q, lookahead_q, predict, velocity
from uavcine.loop.params import default
from uavcine.model.camera import Camera
from uavcine.model.feasibility import AdaptiveRMax, FixedRMax, judge
from uavcine.model.motions import (
    Chase,
    FlyBy,
    FlyOver,
    LateralTracking,
    Motion,
    Orbit,
    VerticalTracking,
)
from uavcine.model.shots import SHOT_TYPES, ShotType
from uavcine.util.validation import positive_float

__all__ = ["Decision", "FeasibilityMonitor", "scalar_position"]

_NAN = math.nan
_INF = math.inf
_REASONS = (("both", "tracker"), ("zoom", "ok"))  # [tracker_ok][zoom_ok]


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


Position = Callable[[float], tuple[float, float, float]]


def scalar_position(motion: Motion) -> Position:
    """The motion's ``position(t)`` as a scalar function returning floats (TCS [m]).

    The six motion models are written out with :mod:`math` in the operation order of their numpy
    ``position``; any other :class:`~uavcine.model.motions.Motion` falls back to its numpy method.
    """
    if isinstance(motion, Orbit):
        rho = math.sqrt(motion.distance * motion.distance - motion.altitude * motion.altitude)
        th0, w, h = motion.start_angle, motion.angular_speed, motion.altitude

        def orbit(t: float) -> tuple[float, float, float]:
            th = th0 + w * t
            return (rho * math.cos(th), rho * math.sin(th), h)

        return orbit
    if isinstance(motion, FlyOver | FlyBy):
        x01, k, h = motion.start_offset, motion.pass_time, motion.altitude
        x02 = motion.lateral_offset if isinstance(motion, FlyBy) else 0.0

        def fly(t: float) -> tuple[float, float, float]:
            return (x01 * (1.0 - t / k), x02, h)

        return fly
    fixed: tuple[float, float, float] | None = None
    if isinstance(motion, LateralTracking):
        d, h = motion.distance, motion.altitude
        fixed = (0.0, motion.side * math.sqrt(d * d - h * h), h)
    elif isinstance(motion, VerticalTracking):
        fixed = (0.0, 0.0, motion.altitude)
    elif isinstance(motion, Chase):
        d, h = motion.distance, motion.altitude
        a = math.sqrt(d * d - h * h)
        fixed = (-a if motion.behind else a, 0.0, h)
    if fixed is not None:
        const = fixed
        return lambda t: const

    def generic(t: float) -> tuple[float, float, float]:
        x = motion.position(t)
        return (float(x[0]), float(x[1]), float(x[2]))

    return generic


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
    r_max : AdaptiveRMax or FixedRMax
        Search radius policy.
    q_estimator : {"causal", "lookahead"}
        Reading of q_t (module docstring).
    exact_focal : bool
        f_s from the exact sphere silhouette (default) or Eq (14).
    min_heading_speed : float
        Estimated horizontal speed [m/s] below which the TCS heading is held.
    heading_window_s : float
        Baseline [s] of the course estimate that orients the TCS (as the batch's
        ``SimulationConfig.heading_window_s``).
    """

    __slots__ = (
        "_c",
        "_coef",
        "_dt",
        "_e_prev",
        "_exact",
        "_flens",
        "_fmin",
        "_fps",
        "_have_heading",
        "_hist_e",
        "_hist_n",
        "_lookahead",
        "_min_speed",
        "_n_prev",
        "_pending",
        "_position",
        "_r2",
        "_r_shot",
        "_rk",
        "_s",
        "_setpoint",
        "_shot_coef",
        "_step",
        "_sx",
        "_sxsy",
        "_sy",
        "_sy2",
        "_two_r",
        "_u_prev",
        "_v_prev",
        "_window",
        "camera",
        "coverage",
    )

    def __init__(
        self,
        camera: Camera,
        shot: ShotType | float,
        motion: Motion,
        *,
        fps: float = default("fps"),
        target_radius: float = default("target_radius"),
        r_max: AdaptiveRMax | FixedRMax = AdaptiveRMax(),
        q_estimator: Literal["causal", "lookahead"] = "causal",
        exact_focal: bool = default("exact_focal"),
        min_heading_speed: float = default("min_heading_speed"),
        heading_window_s: float = default("heading_window_s"),
    ) -> None:
        if q_estimator not in ("causal", "lookahead"):
            raise ValueError(
                f"'q_estimator' must be 'causal' or 'lookahead' on line ('oracle' needs the true "
                f"target position): {q_estimator!r}"
            )
        cov = shot.coverage if isinstance(shot, ShotType) else positive_float(shot, "shot")
        if cov > 1:
            raise ValueError(f"'shot' as a coverage must be in (0, 1]: {shot!r}")
        self.camera = camera
        self.coverage = cov
        self._fps = positive_float(fps, "fps")
        self._dt = 1.0 / self._fps
        radius = positive_float(target_radius, "target_radius")
        self._r2 = radius * radius
        self._two_r = 2.0 * radius
        self._exact = bool(exact_focal)
        self._lookahead = q_estimator == "lookahead"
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
        # f_s = (c H s_y) * depth / (2 R_t) and R_max(c H / 2): per coverage, fixed (shots.py and
        # feasibility.py, in their operation order).
        self._coef = tuple(s.coverage * h * sy for s in SHOT_TYPES)
        self._rk = tuple(float(r_max(s.coverage * h / 2.0, h)) for s in SHOT_TYPES)
        self._shot_coef = cov * h * sy
        self._r_shot = float(r_max(cov * h / 2.0, h))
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

    def update(
        self, t: float, uav_position: Sequence[float], target_position: Sequence[float]
    ) -> Decision:
        """Take frame t's fixes and decide (module docstring).

        Parameters
        ----------
        t : float
            Time of frame t on the motion's clock [s].
        uav_position, target_position : sequence of 3 floats
            Measured UAV and target positions at frame t, WCS [m].

        Returns
        -------
        Decision
            About frame t + 1 (``causal``) or frame t (``lookahead``).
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
                decision = self._decide(t, pc * qe + ps * qn, pc * qn - ps * qe, qu, pending, err)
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
        # q_t = v^_t - v^_{t-1}, in TCS axes (uavcine.loop.placement.tcs_from_wcs_yaw).
        qe = causal_q(ve, v_prev[0])
        qn = causal_q(vn, v_prev[1])
        qu = causal_q(vu, v_prev[2])
        return self._decide(t + self._dt, c * qe + s * qn, c * qn - s * qe, qu, geo, err)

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

    def _decide(
        self, t: float, q1: float, q2: float, q3: float, geo: tuple[float, ...], err: float
    ) -> Decision:
        """Eq (1) and Eq (6) at the planned x of ``geo`` with q (TCS axes) [m/s]."""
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

        mask = 0
        tightest = None
        coefs, rks = self._coef, self._rk
        for k in range(6):
            r = rks[k]
            if r <= 0.0:
                fm = 0.0
            elif special:
                fm = self._special(x1, x2, x3, q1, q2, q3, r)
            else:
                fm = base * r * sxsy / den
                if not -_INF < fm < _INF:
                    fm = self._special(x1, x2, x3, q1, q2, q3, r)
            fk = coefs[k] * fd / two_r
            tk, zk = judge(fk, fm, fmin, flens)
            if tk and zk:
                mask |= 1 << k
                tightest = k
        r = self._r_shot
        if r <= 0.0:
            f_max = 0.0
        elif special:
            f_max = self._special(x1, x2, x3, q1, q2, q3, r)
        else:
            f_max = base * r * sxsy / den
            if not -_INF < f_max < _INF:
                f_max = self._special(x1, x2, x3, q1, q2, q3, r)
        f_s = self._shot_coef * fd / two_r
        tracker_ok, zoom_ok = judge(f_s, f_max, fmin, flens)
        reason = _REASONS[tracker_ok][zoom_ok]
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
            r,
            z,
            (geo[5], geo[6], geo[7]),
            err,
        )

    def _special(
        self, x1: float, x2: float, x3: float, q1: float, q2: float, q3: float, r: float
    ) -> float:
        """Eq (1) where the kernel divides by zero (constraints._fmax_special, scalar)."""
        sx, sy = self._sx, self._sy
        d2 = x1 * x1 + x2 * x2
        n2 = d2 + x3 * x3
        depth = self._fps * n2 - q1 * x1 - q2 * x2 - q3 * x3
        if depth <= 0.0:
            return 0.0
        if d2 != 0.0:
            return _INF  # no image motion (q along the line of sight)
        # Straight above: image x along TCS i (geometry.py), the limit from the +j side.
        den = math.sqrt(sx * sx * x3 * x3 * q2 * q2 + sy * sy * q1 * q1 * n2)
        if den > 0.0:
            return r * sx * sy * depth / den
        return _INF

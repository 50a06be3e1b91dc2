"""The on-board kernel: one frame of the closed loop's placement and judgement, in :mod:`math`.

:class:`uavcine.onboard.monitor.FeasibilityMonitor` and
:class:`uavcine.onboard.governor.ShotGovernor` take every quantity of a frame from here
(scalar, on Python floats, nothing that grows per call), and the kernel takes its physics from
the owners of the batch forms, so on-line = batch to rounding:

* placement (:class:`Placement`): the ULM velocity and prediction
  (:mod:`uavcine.estimation.readings`), the TCS heading over the last ``heading_window_s`` (held
  below ``min_heading_speed``; :func:`uavcine.loop.placement.headings`), the motion's planned
  position (:func:`scalar_position`), the setpoint p^ + x (``wcs_from_tcs_yaw``) and the
  look-at gimbal's rows (:func:`camera_rows`): a :class:`Pose`;
* projection: a point's image offset per metre of focal length (:func:`offset_per_m`), an
  estimate's Gaussian on the image (:func:`image_gaussian`, as
  :func:`uavcine.loop.estimator_loop.image_gaussian`);
* the judgement (:class:`FrameKernel`): f_s and the lens clamp (:mod:`uavcine.model.shots`'
  arithmetic), the rule's radius (:func:`uavcine.model.feasibility.rule_radius_one`, the
  frame-border cut's owner), Eq (1) (:func:`uavcine.model.constraints_scalar.fmax_radii`, the
  scalar twin of the vectorised kernel), the tracker rule's exact limit
  (:func:`uavcine.model.displacement.tracker_f_max_radii`, G once for all radii; called, not
  copied) and P(failure) (:func:`uavcine.estimation.exceedance.disk_exceedance_one`, exact for
  any covariance).

Each scalar function is written in the operation order of its numpy counterpart
(:meth:`uavcine.model.motions.Motion.position`, :func:`uavcine.model.geometry.look_at_rotation`,
:func:`uavcine.loop.placement.wcs_from_tcs_yaw`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

from uavcine.estimation.exceedance import disk_exceedance_one
from uavcine.estimation.readings import predict, velocity
from uavcine.model.camera import Camera
from uavcine.model.constraints_scalar import fmax_radii
from uavcine.model.displacement import tracker_f_max_radii
from uavcine.model.feasibility import RMaxPolicy, rule_radius_one
from uavcine.model.motions import (
    Chase,
    FlyBy,
    FlyOver,
    LateralTracking,
    Motion,
    Orbit,
    VerticalTracking,
)

__all__ = [
    "FrameKernel",
    "Gaussian",
    "Placement",
    "Pose",
    "Position",
    "camera_rows",
    "image_gaussian",
    "offset_per_m",
    "scalar_position",
]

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


def camera_rows(
    x1: float, x2: float, x3: float, c: float, s: float
) -> tuple[float, float, float, float, float, float, float, float, float]:
    """Rows r1, r2, r3 of the look-at gimbal in WCS axes (9 floats, row by row) for the camera at
    x (TCS [m]) looking at the TCS origin, the TCS yawed by the heading (c, s = cos, sin).

    r1 is image x (horizontal), r2 image y (down), r3 the optical axis
    (:func:`uavcine.model.geometry.look_at_rotation` of -x, then
    :func:`uavcine.loop.placement.wcs_from_tcs_yaw`).
    """
    o1, o2, o3 = -x1, -x2, -x3
    norm = math.sqrt(o1 * o1 + o2 * o2 + o3 * o3)
    a1, a2, a3 = o1 / norm, o2 / norm, o3 / norm
    d = math.hypot(o1, o2)
    if d == 0.0:
        b1, b2, b3 = -1.0, 0.0, 0.0
    else:
        b1, b2, b3 = o2 / d, -o1 / d, 0.0
    # r2 = r3 x r1
    e1 = a2 * b3 - a3 * b2
    e2 = a3 * b1 - a1 * b3
    e3 = a1 * b2 - a2 * b1
    return (
        c * b1 - s * b2,
        c * b2 + s * b1,
        b3,
        c * e1 - s * e2,
        c * e2 + s * e1,
        e3,
        c * a1 - s * a2,
        c * a2 + s * a1,
        a3,
    )


class Pose(NamedTuple):
    """The commanded camera for the judged frame t + 1 (:meth:`Placement.pose`).

    Attributes
    ----------
    pred_e, pred_n, pred_u : float
        The ULM prediction p^_{t+1}, the TCS origin, WCS [m].
    cos, sin : float
        The TCS heading's cosine and sine.
    cam_e, cam_n, cam_u : float
        The setpoint p^ + x, WCS [m].
    x1, x2, x3 : float
        The planned position x(t + 1), TCS [m].
    distance : float
        |x| [m].
    rows : tuple of 9 floats
        The look-at gimbal's rows r1 (image x), r2 (image y, down), r3 (optical axis) in WCS
        axes, row by row (:func:`camera_rows`).
    """

    pred_e: float
    pred_n: float
    pred_u: float
    cos: float
    sin: float
    cam_e: float
    cam_n: float
    cam_u: float
    x1: float
    x2: float
    x3: float
    distance: float
    rows: tuple[float, float, float, float, float, float, float, float, float]

    def to_tcs(self, e: float, n: float, u: float) -> tuple[float, float, float]:
        """A WCS vector in the TCS's axes (:func:`uavcine.loop.placement.tcs_from_wcs_yaw`)."""
        c, s = self.cos, self.sin
        return (c * e + s * n, c * n - s * e, u)


class Gaussian(NamedTuple):
    """An estimate's Gaussian on the image per metre of focal length: the mean offset from the
    principal point (m1, m2) [px/m] and the covariance (c11, c12, c22) [px^2/m^2]."""

    m1: float
    m2: float
    c11: float
    c12: float
    c22: float


def offset_per_m(
    pose: Pose, point: tuple[float, float, float], sx: float, sy: float
) -> tuple[float, float]:
    """The image offset of ``point`` (WCS [m]) from the principal point per metre of focal length,
    (u, v) [px/m] (Eqs 7-9 divided by f); (inf, 0) when the point is not in front."""
    de, dn, du = point[0] - pose.cam_e, point[1] - pose.cam_n, point[2] - pose.cam_u
    r = pose.rows
    depth = r[6] * de + r[7] * dn + r[8] * du
    if not depth > 0.0:
        return (math.inf, 0.0)
    return (
        (r[0] * de + r[1] * dn + r[2] * du) / (depth * sx),
        (r[3] * de + r[4] * dn + r[5] * du) / (depth * sy),
    )


def image_gaussian(
    pose: Pose,
    mean: tuple[float, float, float],
    var: tuple[float, float, float],
    sx: float,
    sy: float,
) -> Gaussian | None:
    """A position Gaussian (mean WCS [m], independent per-axis variances [m^2]) on the image of
    the pose's camera per metre of focal length, linearised at its mean; None when the mean is
    not in front of the camera. J = (1 / depth) [r1 / s_x; r2 / s_y], as
    :func:`uavcine.loop.estimator_loop.image_gaussian` with f = 1."""
    de, dn, du = mean[0] - pose.cam_e, mean[1] - pose.cam_n, mean[2] - pose.cam_u
    r = pose.rows
    depth = r[6] * de + r[7] * dn + r[8] * du
    if not depth > 0.0:
        return None
    scale = 1.0 / depth
    k1, k2 = scale / sx, scale / sy
    a0, a1, a2 = r[0] * k1, r[1] * k1, r[2] * k1
    b0, b1, b2 = r[3] * k2, r[4] * k2, r[5] * k2
    v0, v1, v2 = var
    return Gaussian(
        a0 * de + a1 * dn + a2 * du,
        b0 * de + b1 * dn + b2 * du,
        a0 * a0 * v0 + a1 * a1 * v1 + a2 * a2 * v2,
        a0 * b0 * v0 + a1 * b1 * v1 + a2 * b2 * v2,
        b0 * b0 * v0 + b1 * b1 * v1 + b2 * b2 * v2,
    )


class Placement:
    """The closed loop's placement, one fix at a time: the ULM prediction p^_{t+1}, the TCS
    heading over the course window, the motion's planned UAV position and the look-at gimbal.

    After :meth:`observe` with frame t's fix: ``step`` (t counted from the first fix),
    ``velocity`` v^_t (None at the first fix), ``velocity_prev`` v^_{t-1} (None before the
    third), ``have_heading`` (the target has moved fast enough once) and the heading's ``cos``,
    ``sin``; :meth:`pose` gives the commanded camera for frame t + 1.

    Parameters
    ----------
    motion : Motion
        The planned motion; its clock is the ``t`` of :meth:`pose`.
    fps : float
        Frame rate F [Hz].
    heading_window_s : float
        Baseline [s] of the course estimate (``SimulationConfig``'s).
    min_heading_speed : float
        Speed [m/s] below which the heading is held.
    """

    __slots__ = (
        "_hist_e",
        "_hist_n",
        "_min_speed",
        "_window",
        "cos",
        "fix",
        "fps",
        "have_heading",
        "position",
        "sin",
        "step",
        "velocity",
        "velocity_prev",
    )

    def __init__(
        self, motion: Motion, fps: float, heading_window_s: float, min_heading_speed: float
    ) -> None:
        self.fps = float(fps)
        self.position = scalar_position(motion)
        self._min_speed = float(min_heading_speed)
        # The course estimate's baseline in frames, and a ring of the last W + 1 fixes for it.
        self._window = max(1, round(heading_window_s * fps))
        self._hist_e = [0.0] * (self._window + 1)
        self._hist_n = [0.0] * (self._window + 1)
        self.reset()

    def reset(self) -> None:
        """Forget every fix."""
        self.step = -1
        self.fix = (0.0, 0.0, 0.0)
        self.velocity: tuple[float, float, float] | None = None
        self.velocity_prev: tuple[float, float, float] | None = None
        self.have_heading = False
        self.cos, self.sin = 1.0, 0.0

    def observe(self, pe: float, pn: float, pu: float) -> int:
        """Take frame t's target fix (WCS [m]); returns t (0 at the first fix)."""
        step = self.step + 1
        self.step = step
        ring = self._window + 1
        self._hist_e[step % ring] = pe
        self._hist_n[step % ring] = pn
        prev = self.fix
        self.fix = (pe, pn, pu)
        if step == 0:
            return 0
        fps = self.fps
        # v^_t from uavcine.estimation.readings: the batch loop's formula.
        self.velocity_prev = self.velocity
        self.velocity = (
            velocity(pe, prev[0], fps),
            velocity(pn, prev[1], fps),
            velocity(pu, prev[2], fps),
        )
        # The TCS heading: course over the last W frames (uavcine.loop.placement.headings).
        back = step - self._window if step > self._window else 0
        span = (step - back) / fps
        he = (pe - self._hist_e[back % ring]) / span
        hn = (pn - self._hist_n[back % ring]) / span
        if math.hypot(he, hn) >= self._min_speed:
            psi = math.atan2(hn, he)
            self.cos, self.sin = math.cos(psi), math.sin(psi)
            self.have_heading = True
        return step

    def distance(self, t_next: float) -> float:
        """|x(t + 1)| [m], the planned distance at ``t_next`` (before a heading is known too)."""
        x1, x2, x3 = self.position(t_next)
        return math.sqrt(x1 * x1 + x2 * x2 + x3 * x3)

    def pose(self, t_next: float) -> Pose:
        """The commanded camera for frame t + 1 at ``t_next`` on the motion's clock (after an
        :meth:`observe` that gave a velocity)."""
        fps = self.fps
        pe, pn, pu = self.fix
        v = self.velocity
        assert v is not None
        ee = predict(pe, v[0], fps)
        en = predict(pn, v[1], fps)
        eu = predict(pu, v[2], fps)
        x1, x2, x3 = self.position(t_next)
        c, s = self.cos, self.sin
        # Setpoint: p^ + x in WCS axes (uavcine.loop.placement.wcs_from_tcs_yaw).
        return Pose(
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
            math.sqrt(x1 * x1 + x2 * x2 + x3 * x3),
            camera_rows(x1, x2, x3, c, s),
        )


class FrameKernel:
    """One frame's judgement for a camera, a target radius, a radius model and a rule (module
    docstring): focal lengths, the rule's radius and f_max, and P(failure).

    Parameters
    ----------
    camera : Camera
        Resolution, pixel size, zoom range.
    fps : float
        Frame rate F [Hz].
    target_radius : float
        Sphere radius R_t [m].
    radius_model : AdaptiveRMax, FixedRMax or TrackerModel
        The rule's radius model.
    rule : {"paper", "tracker"}
        The feasibility rule.
    exact_focal : bool
        f_s from the exact silhouette or Eq (14).
    """

    __slots__ = (
        "_fmax",
        "_fmin",
        "_h",
        "_hsy",
        "_r2",
        "_w",
        "camera",
        "exact_focal",
        "fps",
        "radius_model",
        "rule",
        "sx",
        "sy",
        "tracker_rule",
        "two_r",
    )

    def __init__(
        self,
        camera: Camera,
        *,
        fps: float,
        target_radius: float,
        radius_model: RMaxPolicy,
        rule: str,
        exact_focal: bool,
    ) -> None:
        self.camera = camera
        self.fps = float(fps)
        self.radius_model = radius_model
        self.rule = rule
        self.tracker_rule = rule == "tracker"
        self.exact_focal = bool(exact_focal)
        self.sx, self.sy = camera.pixel_width, camera.pixel_height
        self._w, self._h = camera.width_px, camera.height_px
        self._hsy = camera.height_px * camera.pixel_height
        self._fmin, self._fmax = camera.focal_min, camera.focal_max
        self._r2 = float(target_radius) ** 2
        self.two_r = 2.0 * float(target_radius)

    def focal_depth(self, distance: float) -> float:
        """The depth f_s is taken at [m]: sqrt(z^2 - R_t^2) (the exact silhouette) or z (Eq 14)."""
        return math.sqrt(distance * distance - self._r2) if self.exact_focal else distance

    def focal(self, coverage: float, depth: float) -> float:
        """f_s = c H s_y depth / (2 R_t) [m] (:func:`uavcine.model.shots.
        focal_length_for_coverage`'s operation order), unclamped."""
        return coverage * self._h * self.sy * depth / self.two_r

    def focals(self, coverages: Sequence[float], depth: float) -> list[float]:
        """:meth:`focal` of several coverages."""
        h, sy, two_r = self._h, self.sy, self.two_r
        return [c * h * sy * depth / two_r for c in coverages]

    def clamp(self, focal: float) -> float:
        """The focal length the lens gives for ``focal`` [m]."""
        lo, hi = self._fmin, self._fmax
        return lo if focal < lo else hi if focal > hi else focal

    def achieved(self, focal: float, depth: float) -> float:
        """The coverage ``focal`` [m] gives at ``depth`` (``coverage_for_focal_length``)."""
        return self.two_r * focal / (self._hsy * depth)

    def rois(self, coverages: Sequence[float]) -> list[float]:
        """The ROI radius c H / 2 [px] of each coverage (what :meth:`radii_of` takes)."""
        h = self._h
        return [c * h / 2.0 for c in coverages]

    def radii(
        self, coverages: Sequence[float], box_per_m: tuple[float, float] | None, focal: float
    ) -> list[float]:
        """The rule's radius R [px] at each coverage (:func:`uavcine.model.feasibility.
        rule_radius_one`), the box ``box_per_m`` [px/m] (frame t's, o_t / f_t; None: none)
        scaled to ``focal`` [m] for a tracker model's border cut."""
        return self.radii_of(self.rois(coverages), box_per_m, focal)

    def radii_of(
        self, rois: Sequence[float], box_per_m: tuple[float, float] | None, focal: float
    ) -> list[float]:
        """:meth:`radii` of the ROI radii ``rois`` [px] (:meth:`rois`, computed once by a
        caller that judges the same coverages every frame)."""
        if box_per_m is None:
            return rule_radius_one(self.radius_model, rois, self._w, self._h)
        return rule_radius_one(
            self.radius_model,
            rois,
            self._w,
            self._h,
            rule=self.rule,
            box_u_px=focal * box_per_m[0],
            box_v_px=focal * box_per_m[1],
        )

    def radius(self, coverage: float, box_per_m: tuple[float, float] | None, focal: float) -> float:
        """:meth:`radii` of one coverage."""
        return self.radii((coverage,), box_per_m, focal)[0]

    def radius_each(
        self, coverages: Sequence[float], box_per_m: tuple[float, float], focals: Sequence[float]
    ) -> list[float]:
        """:meth:`radius` of each (coverage, focal length [m]) pair, the box ``box_per_m``
        [px/m] scaled to each focal length (the governor's candidates)."""
        bu, bv = box_per_m
        if bu == 0.0 and bv == 0.0:  # the centre at every focal length: one border distance
            return rule_radius_one(
                self.radius_model, self.rois(coverages), self._w, self._h, rule=self.rule,
                box_u_px=0.0, box_v_px=0.0,
            )  # fmt: skip
        return rule_radius_one(
            self.radius_model,
            self.rois(coverages),
            self._w,
            self._h,
            rule=self.rule,
            box_u_px=[f * bu for f in focals],
            box_v_px=[f * bv for f in focals],
        )

    @staticmethod
    def offset_norm(box_per_m: tuple[float, float]) -> float:
        """The tracker rule's a_t = |o_t| / f_t [px/m] of a box per metre of focal length."""
        return math.hypot(box_per_m[0], box_per_m[1])

    def f_max(
        self,
        pose: Pose,
        q: tuple[float, float, float],
        radii: list[float],
        box_u_px: float | Sequence[float],
        box_v_px: float | Sequence[float],
    ) -> list[float]:
        """The rule's f_max [m] per radius [px] for q (TCS axes [m/s]) at the pose's planned
        position: Eq (1), or for the tracker rule the exact limit about the tracker's box o_t
        [px from the principal point, one per radius or floats, one for all: where it searches
        at t + 1, in pixels whatever the zoom] (:func:`uavcine.model.displacement.
        tracker_f_max_radii`: G once for all radii, called, not copied)."""
        if not self.tracker_rule:
            return fmax_radii((pose.x1, pose.x2, pose.x3), q, radii, self.fps, self.sx, self.sy)
        # q's components one by one: a starred call would build the argument tuple per frame.
        return tracker_f_max_radii(
            pose.x1, pose.x2, pose.x3, q[0], q[1], q[2], box_u_px, box_v_px, radii, fps=self.fps,
            sx=self.sx, sy=self.sy,
        )  # fmt: skip

    def gaussian(
        self, pose: Pose, mean: tuple[float, float, float], var: tuple[float, float, float]
    ) -> Gaussian | None:
        """The estimate (mean WCS [m], per-axis variance [m^2]) on the pose's image per metre of
        focal length (:func:`image_gaussian`)."""
        return image_gaussian(pose, mean, var, self.sx, self.sy)

    def p_failure(
        self,
        g: Gaussian | None,
        box_per_m: tuple[float, float],
        focal: float,
        radius: float,
    ) -> float:
        """P(failure) at ``focal`` [m] with radius R [px]: P(|X - b| > R / f) for the Gaussian
        per metre of focal length X and the box b [px/m] (the tracker rule's o_t / f_t; zero
        for the paper rule, whose failure is about the centre). 1 behind the camera, for R = 0
        and for a box off the image."""
        if g is None or not radius > 0.0:
            return 1.0
        m1 = g.m1 - box_per_m[0]
        m2 = g.m2 - box_per_m[1]
        if not (math.isfinite(m1) and math.isfinite(m2)):
            return 1.0
        return disk_exceedance_one(m1, m2, g.c11, g.c12, g.c22, radius / focal)

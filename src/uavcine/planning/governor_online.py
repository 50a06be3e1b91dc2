"""The shot governor on line: one focal length per video frame, as an on-board node picks it.

:class:`ShotGovernor` is the batch path of :mod:`uavcine.planning.governor` turned inside out.
:meth:`ShotGovernor.update` takes frame t's fixes (the measured UAV and target positions, the
sigma the receiver reports, the tracker's box) and returns the :class:`GovernedShot` of frame
t + 1: the focal length to command, the shot it gives, P(failure) there and why. Per update:

1. the closed loop's placement (:mod:`uavcine.loop.placement`): the ULM prediction p^_{t+1}, the
   TCS heading over ``heading_window_s``, the motion's planned position x(t + 1) there, the
   setpoint p^ + x and the look-at gimbal;
2. the estimator (``kf-cv``, :class:`uavcine.estimation.online.OnlineKalman`): its
   prediction p*_{t+1} and variance, plus the UAV receiver's, scaled by (sigma_t / sigma)^2;
3. per candidate coverage c (the batch's :func:`~uavcine.planning.governor.candidate_grid`):
   its focal length at |x| (clamped to the lens), the achieved coverage, the radius R(c) and
   P(failure | f) = :func:`~uavcine.estimation.failure.rice_exceedance` of the Gaussian
   image offset per metre of focal length against R / f (the batch calls the same function);
4. the policy: ``smooth`` through :func:`uavcine.planning.policies.smooth_step` (the batch's
   own per-frame step), ``probabilistic`` and ``fixed`` as the batch, ``fallback`` with
   :func:`uavcine.model.feasibility.rule_f_max` on the shot levels (the loop's causal q).
   ``oracle`` needs the future and has no on-line form.

Equal to the batch path frame for frame (``tests/test_governor_online.py``): the same
decisions and focal lengths to rounding, given the same fixes. One difference by
construction, as :class:`uavcine.planning.monitor.FeasibilityMonitor`'s: the batch back-fills a
heading that starts below ``min_heading_speed`` (it knows the future), the governor reports
``reason="warmup"`` (and the requested shot) until the target has moved fast enough once.

Speed: scalar :mod:`math`, one ufunc call for the candidates' radii and one for their
P(failure) per update (``benchmarks/bench_governor.py``).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from uavcine.estimation.estimators import ESTIMATORS
from uavcine.estimation.failure import disk_exceedance, rice_exceedance_list
from uavcine.estimation.online import OnlineKalman
from uavcine.estimation.readings import causal_q, predict, velocity
from uavcine.loop.config import SimulationConfig
from uavcine.model.camera import Camera
from uavcine.model.feasibility import rule_f_max, tightest_shot
from uavcine.model.motions import Motion
from uavcine.model.shots import SHOT_TYPES, ShotType
from uavcine.model.tracker_models import TrackerModel
from uavcine.planning import policies as pol
from uavcine.planning.governor import SHOT_EDGE_TOL, candidate_grid
from uavcine.planning.monitor import scalar_position
from uavcine.util.validation import positive_float

__all__ = ["ONLINE_POLICIES", "REASONS", "GovernedShot", "ShotGovernor"]

#: The policies with an on-line form (``oracle`` knows the next frame's ground truth).
ONLINE_POLICIES: tuple[str, ...] = ("fixed", "fallback", "probabilistic", "smooth")

#: :attr:`GovernedShot.reason` values.
REASONS: tuple[str, ...] = ("warmup", "requested", "risk", "hold", "zoom-out", "zoom-in")

_EDGES = tuple(s.coverage_min for s in SHOT_TYPES[1:])
_UP = 1.0 + SHOT_EDGE_TOL


class GovernedShot(NamedTuple):
    """What the governor commands for one frame.

    Attributes
    ----------
    t : float
        Time of the governed frame t + 1 on the motion's clock [s].
    focal_length : float
        Focal length to command [m], within the lens's range.
    coverage : float
        The coverage it gives at the planned distance.
    shot : ShotType
        The shot type of that coverage.
    p_failure : float
        P(tracking failure) at ``focal_length`` under the estimator's Gaussian; nan in the
        warm-up.
    reason : str
        One of :data:`REASONS`: ``requested`` (at the requested shot), ``risk`` (wider: the
        tighter level is not safe), ``hold`` (wider: the tighter level is safe but has not been
        for ``hold_s``, or the shot is younger than ``min_shot_s``), ``zoom-out`` / ``zoom-in``
        (on the way to the level, rate-limited), ``warmup`` (the estimator has too few fixes:
        the requested shot).
    """

    t: float
    focal_length: float
    coverage: float
    shot: ShotType
    p_failure: float
    reason: str


class ShotGovernor:
    """Frame-by-frame focal length for a requested shot (module docstring).

    Parameters
    ----------
    camera : Camera
        Resolution, pixel size, zoom range.
    requested_shot : ShotType or float
        The shot the director asks for (its nominal coverage), or a coverage in (0, 1].
    motion : Motion
        The planned motion; its clock is the ``t`` passed to :meth:`update`.
    policy : str
        One of :data:`ONLINE_POLICIES`.
    config : SimulationConfig, optional
        Frame rate, target radius, radius model, rule, heading estimate, focal model (the
        closed loop's; its camera is replaced by ``camera``), ``uav_noise="camera"``. The
        decision is for the commanded pose (the setpoint and the look-at gimbal) whatever the
        ``dynamics``, as in the batch path and the loop's P(failure).
    sigma : float
        The per-axis sigma of the receivers the estimator assumes [m] (> 0).
    estimator : str
        ``kf-cv`` (the only estimator with a scalar form here).
    smoothness : Smoothness
        The smooth policy's constraints.
    alpha : float, optional
        The probabilistic policy's threshold (default ``smoothness.alpha``).
    """

    __slots__ = (
        "_alpha",
        "_coef",
        "_crop",
        "_cs",
        "_dt",
        "_f_prev",
        "_flens",
        "_fmin",
        "_fps",
        "_have_heading",
        "_hist_e",
        "_hist_n",
        "_hsy",
        "_iso_pixels",
        "_kf",
        "_level_idx",
        "_levels",
        "_policy",
        "_position",
        "_prev",
        "_r_nominal",
        "_radius",
        "_rt",
        "_sigma",
        "_smooth",
        "_state",
        "_step",
        "_two_rt",
        "_v_prev",
        "_window",
        "camera",
        "config",
        "grid",
        "requested",
    )

    def __init__(
        self,
        camera: Camera,
        requested_shot: ShotType | float,
        motion: Motion,
        *,
        policy: str = "smooth",
        config: SimulationConfig | None = None,
        sigma: float = 0.25,
        estimator: str = "kf-cv",
        smoothness: pol.Smoothness = pol.Smoothness(),
        alpha: float | None = None,
    ) -> None:
        if policy not in ONLINE_POLICIES:
            raise ValueError(
                f"'policy' must be one of {', '.join(ONLINE_POLICIES)} on line (the oracle "
                f"knows the next frame's ground truth): {policy!r}"
            )
        spec = ESTIMATORS.get(estimator)
        if spec is None or spec.kind != "kalman-cv" or spec.steady_state:
            raise ValueError(f"'estimator' must be 'kf-cv' on line: {estimator!r}")
        cov = (
            requested_shot.coverage
            if isinstance(requested_shot, ShotType)
            else positive_float(requested_shot, "requested_shot")
        )
        if cov > 1:
            raise ValueError(f"'requested_shot' as a coverage must be in (0, 1]: {cov!r}")
        base = SimulationConfig() if config is None else config
        if base.uav_noise != "camera":
            raise ValueError(
                "'config': on line the UAV's error is in the camera (uav_noise 'camera'): got "
                f"{base.uav_noise!r}"
            )
        cfg = replace(base, camera=camera)
        self.camera = camera
        self.config = cfg
        self.requested = cov
        self._policy = policy
        self._smooth = smoothness
        self._alpha = smoothness.alpha if alpha is None else float(alpha)
        self._sigma = positive_float(sigma, "sigma")
        self._fps = cfg.fps
        self._dt = 1.0 / cfg.fps
        self._kf = OnlineKalman("cv", cfg.fps, self._sigma, spec.q)
        self._window = max(1, round(cfg.heading_window_s * cfg.fps))
        self._hist_e = [0.0] * (self._window + 1)
        self._hist_n = [0.0] * (self._window + 1)
        self._position = scalar_position(motion)
        grid, is_level = candidate_grid(cov)
        self.grid = tuple(float(g) for g in grid)
        self._level_idx = tuple(int(i) for i in np.flatnonzero(is_level))
        self._levels = tuple(self.grid[i] for i in self._level_idx)
        h, sy = camera.height_px, camera.pixel_height
        # focal_length_for_coverage's (c H) s_y, and coverage_for_focal_length's H s_y.
        self._coef = tuple(g * h * sy for g in self.grid)
        self._hsy = h * sy
        self._rt = cfg.target_radius
        self._two_rt = 2.0 * cfg.target_radius
        self._fmin, self._flens = camera.focal_min, camera.focal_max
        self._radius = cfg.r_max
        self._crop = pol.crop_factor(camera)
        self._iso_pixels = camera.pixel_width == camera.pixel_height
        if not isinstance(self._radius, TrackerModel):
            roi = np.array(self.grid) * h / 2.0
            self._r_nominal = tuple(np.asarray(self._radius(roi, h), dtype=np.float64).tolist())
        else:
            self._r_nominal = ()
        self.reset()

    def reset(self) -> None:
        """Forget every fix and the policy's state (a new shot, a target re-acquired)."""
        self._step = 0
        self._kf.reset()
        self._prev = (0.0, 0.0, 0.0)
        self._v_prev: tuple[float, float, float] | None = None
        self._have_heading = False
        self._cs = (1.0, 0.0)
        self._f_prev = math.nan
        self._state: list[float] | None = None

    # --- geometry ----------------------------------------------------------------------

    def _focal(self, coef: float, fd: float) -> float:
        f = coef * fd / self._two_rt
        return self._fmin if f < self._fmin else self._flens if f > self._flens else f

    def _warmup(self, t_next: float, fd: float) -> GovernedShot:
        f = self._focal(self._coef[-1], fd)
        c = self._two_rt * f / (self._hsy * fd)
        self._f_prev = f
        return GovernedShot(
            t_next, f, c, SHOT_TYPES[bisect_right(_EDGES, c * _UP)], math.nan, "warmup"
        )

    def update(
        self,
        t: float,
        uav_position: Sequence[float],
        target_position: Sequence[float],
        *,
        sigma: float | None = None,
        box_offset_px: tuple[float, float] | None = None,
    ) -> GovernedShot:
        """Take frame t's fixes and govern frame t + 1 (module docstring).

        Parameters
        ----------
        t : float
            Time of frame t on the motion's clock [s].
        uav_position, target_position : sequence of 3 floats
            Measured UAV and target positions at frame t, WCS [m]. The UAV's does not enter the
            decision (the loop flies to the setpoint, :mod:`uavcine.planning.monitor`).
        sigma : float, optional
            The sigma the receivers report at frame t [m] (default the assumed ``sigma``).
        box_offset_px : (float, float), optional
            Rule ``tracker``: the tracker's box centre at frame t relative to the principal
            point [px], at the focal length this governor commanded for frame t; default the
            centre.
        """
        del uav_position  # the decision uses the setpoint (docstring)
        pe, pn, pu = (float(v) for v in target_position)
        kf = self._kf
        kal = (kf.pe, kf.pn, kf.pu, kf.var[0]) if kf.update(pe, pn, pu) else None
        step = self._step
        self._step = step + 1
        fps, dt = self._fps, self._dt
        t_next = t + dt
        x1, x2, x3 = self._position(t_next)
        z = math.sqrt(x1 * x1 + x2 * x2 + x3 * x3)
        fd = math.sqrt(z * z - self._rt * self._rt) if self.config.exact_focal else z
        ring = self._window + 1
        self._hist_e[step % ring] = pe
        self._hist_n[step % ring] = pn
        if step == 0:
            self._prev = (pe, pn, pu)
            return self._warmup(t_next, fd)
        prev = self._prev
        ve, vn, vu = (
            velocity(pe, prev[0], fps),
            velocity(pn, prev[1], fps),
            velocity(pu, prev[2], fps),
        )
        self._prev = (pe, pn, pu)
        back = step - self._window if step > self._window else 0
        span = (step - back) / fps
        he = (pe - self._hist_e[back % ring]) / span
        hn = (pn - self._hist_n[back % ring]) / span
        if math.hypot(he, hn) >= self.config.min_heading_speed:
            psi = math.atan2(hn, he)
            self._cs = (math.cos(psi), math.sin(psi))
            self._have_heading = True
        v_prev = self._v_prev
        self._v_prev = (ve, vn, vu)
        if step == 1 or kal is None or v_prev is None or not self._have_heading:
            return self._warmup(t_next, fd)
        c, s = self._cs
        # The setpoint p^ + x (placement.wcs_from_tcs_yaw) and the look-at gimbal
        # (geometry.look_at_rotation of -x, in TCS).
        ee, en, eu = predict(pe, ve, fps), predict(pn, vn, fps), predict(pu, vu, fps)
        ce, cn, cu = ee + (c * x1 + -s * x2), en + (c * x2 - -s * x1), eu + x3
        o1, o2, o3 = -x1, -x2, -x3
        r31, r32, r33 = o1 / z, o2 / z, o3 / z
        d = math.hypot(o1, o2)
        r11, r12 = (o2 / d, -o1 / d) if d != 0 else (-1.0, 0.0)
        r21, r22, r23 = -r33 * r12, r33 * r11, r31 * r12 - r32 * r11
        # Rows of cam_from_wcs = look @ tcs_from_wcs(psi): (l1 c - l2 s, l1 s + l2 c, l3).
        a1, a2 = r11 * c - r12 * s, r11 * s + r12 * c
        b1, b2, b3 = r21 * c - r22 * s, r21 * s + r22 * c, r23
        g1, g2, g3 = r31 * c - r32 * s, r31 * s + r32 * c, r33
        sx, sy = self.camera.pixel_width, self.camera.pixel_height
        pe_, pn_, pu_, var_kf = kal
        de, dn, du = pe_ - ce, pn_ - cn, pu_ - cu
        depth = g1 * de + g2 * dn + g3 * du
        front = depth > 0.0
        dd = depth if front else 1.0
        ue, ve_ = (a1 * de + a2 * dn) / dd / sx, (b1 * de + b2 * dn + b3 * du) / dd / sy
        if self.config.rule == "paper":
            ae, an, au = ee - ce, en - cn, eu - cu
            ad = g1 * ae + g2 * an + g3 * au
            ad = ad if ad > 0.0 else 1.0
            m1 = ue - (a1 * ae + a2 * an) / ad / sx
            m2 = ve_ - (b1 * ae + b2 * an + b3 * au) / ad / sy
            bx = by = 0.0
        else:
            fp = self._f_prev
            bx, by = (
                (0.0, 0.0)
                if box_offset_px is None
                else (float(box_offset_px[0]) / fp, float(box_offset_px[1]) / fp)
            )
            m1, m2 = ue - bx, ve_ - by
        scale = 1.0 if sigma is None else (float(sigma) / self._sigma) ** 2
        # The UAV receiver's variance only where it does not cancel (the batch path's comment).
        uav_var = self._sigma * self._sigma if self.config.rule == "tracker" else 0.0
        var = (var_kf + uav_var) * scale
        inv = 1.0 / dd
        i1, i2 = inv / sx, inv / sy
        c11 = (a1 * i1) ** 2 * var + (a2 * i1) ** 2 * var
        c12 = (a1 * i1) * (b1 * i2) * var + (a2 * i1) * (b2 * i2) * var
        c22 = (b1 * i2) ** 2 * var + (b2 * i2) ** 2 * var + (b3 * i2) ** 2 * var
        policy = self._policy
        if policy == "smooth" or policy == "fallback":
            idx: tuple[int, ...] = self._level_idx
        elif policy == "probabilistic":
            idx = tuple(range(len(self.grid)))
        else:
            idx = (len(self.grid) - 1,)
        coef = self._coef
        focal = [self._focal(coef[k], fd) for k in idx]
        p = self._p_fail(focal, fd, bx, by, m1, m2, c11, c12, c22, front, idx)

        cmd_level = -1
        if policy == "smooth":
            f_req = focal[-1]
            per_mm = self.requested / (f_req * self._crop * 1e3)
            sm = self._smooth
            if self._state is None:
                lv = self._levels
                self._state = [float(len(lv) - 1), 0.0, 0.0, lv[-1]]
            state = self._state
            cmd = pol.smooth_step(
                state, p, self._levels, per_mm * sm.zoom_in_mm_s / fps,
                per_mm * sm.zoom_out_mm_s / fps, sm, fps,
            )  # fmt: skip
            level = int(state[0])
            target = self._levels[level]
            if cmd == target:
                cmd_level = level
            reason = (
                "zoom-out" if cmd > target else "zoom-in" if cmd < target
                else "requested" if level == len(self._levels) - 1
                else "hold" if state[2] > 0 else "risk"
            )  # fmt: skip
        else:
            if policy == "fixed":
                k = 0
            elif policy == "probabilistic":
                ok = [v <= self._alpha for v in p]
                if not any(ok):
                    least = min(p) * (1.0 + pol.LEAST_RISK_TOL)
                    ok = [v <= least for v in p]
                k = max(i for i, flag in enumerate(ok) if flag)
            else:
                q = (causal_q(ve, v_prev[0]), causal_q(vn, v_prev[1]), causal_q(vu, v_prev[2]))
                k = self._fallback(focal, fd, (x1, x2, x3), q, c, s, bx, by)
            cmd_level = k
            cmd = self.grid[idx[k]]
            reason = "requested" if idx[k] == len(self.grid) - 1 else "risk"
        if cmd_level >= 0:
            f, p_f = focal[cmd_level], p[cmd_level]
        else:
            f = self._focal(cmd * self.camera.height_px * sy, fd)
            p_f = self._p_fail([f], fd, bx, by, m1, m2, c11, c12, c22, front)[0]
        cov = self._two_rt * f / (self._hsy * fd)
        self._f_prev = f
        return GovernedShot(
            t_next, f, cov, SHOT_TYPES[bisect_right(_EDGES, cov * _UP)], p_f, reason
        )

    def _p_fail(
        self,
        focal: list[float],
        fd: float,
        bx: float,
        by: float,
        m1: float,
        m2: float,
        c11: float,
        c12: float,
        c22: float,
        front: bool,
        idx: tuple[int, ...] | None = None,
    ) -> list[float]:
        """P(failure) at each focal length (the batch's, per metre of focal length); ``idx``:
        the candidates they are, if they are."""
        if not front:
            return [1.0] * len(focal)
        r = self._reach(focal, fd, bx, by, idx)
        rho = [rk / fk if rk > 0 else 0.0 for rk, fk in zip(r, focal, strict=True)]
        trace = c11 + c22
        if (
            self._iso_pixels
            and abs(c11 - c22) <= 1e-9 * trace
            and abs(c12) <= 1e-9 * trace
            and trace > 0
        ):
            return rice_exceedance_list(m1 * m1 + m2 * m2, 0.5 * trace, rho)
        p = disk_exceedance(np.array([m1, m2]), np.array([[c11, c12], [c12, c22]]), np.array(rho))
        return list(p.tolist())

    def _reach(
        self,
        focal: list[float],
        fd: float,
        bx: float,
        by: float,
        idx: tuple[int, ...] | None = None,
    ) -> list[float]:
        """R [px] at each focal length: the radius model at the achieved coverage (a tracker
        model's cut by the box's distance to the border, the box scaled to the focal length)."""
        h = self.camera.height_px
        rad = self._radius
        if not isinstance(rad, TrackerModel) and idx is not None:
            # An unclamped candidate gives back its own coverage (to rounding): its radius is
            # the model's at that coverage, computed once; the model runs where the lens clamps.
            nominal = self._r_nominal
            if all(self._fmin < f < self._flens for f in focal):
                return [nominal[k] for k in idx]
        roi = np.array([self._two_rt * f / (self._hsy * fd) for f in focal]) * h / 2.0
        if not isinstance(rad, TrackerModel):
            return list(np.asarray(rad(roi, h), dtype=np.float64).tolist())
        w2, h2 = self.camera.width_px / 2, h / 2
        border = [min(w2 - f * abs(bx), h2 - f * abs(by)) for f in focal]
        return list(rad.reach_px(roi, h, np.array(border)).tolist())

    def _fallback(
        self,
        focal: list[float],
        fd: float,
        x: tuple[float, float, float],
        q_wcs: tuple[float, float, float],
        c: float,
        s: float,
        bx: float,
        by: float,
    ) -> int:
        """The tightest shot level the rule holds (index into the levels), the widest if none."""
        r = np.array(self._reach(focal, fd, bx, by))
        qe, qn, qu = q_wcs
        q = np.array([c * qe + s * qn, c * qn - s * qe, qu])
        f_max = rule_f_max(
            self.config.rule, np.array(x), q, r, fps=self._fps,
            pixel_size=self.camera.pixel_size, box_px=np.outer(focal, (bx, by)),
        )  # fmt: skip
        k = int(tightest_shot(np.array(focal) <= f_max))
        return max(k, 0)

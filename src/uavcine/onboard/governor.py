"""The shot governor on line: one focal length per video frame, as an on-board node picks it.

:class:`ShotGovernor` is the batch path of :mod:`uavcine.governing.batch` turned inside out.
:meth:`ShotGovernor.update` takes frame t's fixes (the measured UAV and target positions, the
sigma the receiver reports, the tracker's box) and returns the :class:`GovernedShot` of frame
t + 1: the focal length to command, the shot it gives, P(failure) there and why. Per update:

1. the closed loop's placement (:class:`uavcine.loop.onboard.Placement`): the ULM prediction
   p^_{t+1}, the TCS heading over ``heading_window_s``, the motion's planned position x(t + 1)
   there, the setpoint p^ + x and the look-at gimbal;
2. the estimator (``kf-cv`` by default, ``kf-ca``, ``polyfit-N``;
   :mod:`uavcine.estimation.online`): its prediction p*_{t+1} and variance, plus the UAV
   receiver's for the tracker rule, scaled by (sigma_t / sigma)^2;
3. per candidate coverage c (the batch's :func:`~uavcine.governing.candidates.candidate_grid`):
   its focal length at |x| (clamped to the lens), the achieved coverage, the radius R(c) (a
   tracker model's cut at the frame border by the box) and P(failure | f) of the Gaussian
   image offset per metre of focal length against R / f, from the on-board kernel
   (:class:`uavcine.loop.onboard.FrameKernel`, which the monitor shares);
4. the policy: ``smooth`` through :func:`uavcine.governing.policies.smooth_step` (the batch's
   own per-frame step), ``probabilistic`` and ``fixed`` as the batch, ``fallback`` with the
   kernel's f_max of the rule on the shot levels (the loop's causal q). ``oracle`` needs the
   future and has no on-line form.

The defaults are the tools' (:data:`uavcine.loop.params.TOOL_DEFAULTS`: the tracker-aware rule,
KCF's reach, ``kf-cv``), as :class:`~uavcine.onboard.monitor.FeasibilityMonitor`'s.

Equal to the batch path frame for frame (``tests/test_governor_online.py``): the same
decisions and focal lengths to rounding, given the same fixes. One difference by
construction, as :class:`uavcine.onboard.monitor.FeasibilityMonitor`'s: the batch back-fills a
heading that starts below ``min_heading_speed`` (it knows the future), the governor reports
``reason="warmup"`` (and the requested shot) until the target has moved fast enough once.

Speed: scalar :mod:`math`, no numpy per update but where the lens clamps a paper radius
(``benchmarks/bench_governor.py``).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from uavcine.estimation.online import OnlineKalman, OnlinePolyfit, make_online, online_parameters
from uavcine.estimation.readings import causal_q
from uavcine.governing import policies as pol
from uavcine.governing.candidates import SHOT_EDGE_TOL, candidate_grid
from uavcine.loop.config import SimulationConfig
from uavcine.loop.onboard import FrameKernel, Gaussian, Placement, Pose
from uavcine.loop.params import TOOL_DEFAULTS, default
from uavcine.model.camera import Camera
from uavcine.model.feasibility import radius_model
from uavcine.model.motions import Motion
from uavcine.model.shots import SHOT_TYPES, ShotType
from uavcine.model.tracker_models import TrackerModel
from uavcine.util.deprecation import warn_renamed
from uavcine.util.validation import positive_float

__all__ = ["ONLINE_POLICIES", "REASONS", "GovernedShot", "ShotGovernor", "tool_config"]

#: The policies with an on-line form (``oracle`` knows the next frame's ground truth).
ONLINE_POLICIES: tuple[str, ...] = ("fixed", "fallback", "probabilistic", "smooth")

#: :attr:`GovernedShot.reason` values.
REASONS: tuple[str, ...] = ("warmup", "requested", "risk", "hold", "zoom-out", "zoom-in")


def tool_config() -> SimulationConfig:
    """The closed loop's configuration with the tools' defaults (:data:`uavcine.loop.params.
    TOOL_DEFAULTS`: the rule and the tracker's reach), the governor's default."""
    return SimulationConfig(
        rule=TOOL_DEFAULTS["rule"], r_max=radius_model(TOOL_DEFAULTS["tracker"])
    )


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
    p_fail : float
        P(tracking failure) at ``focal_length`` under the estimator's Gaussian; nan in the
        warm-up (the name of :attr:`uavcine.onboard.decision.Decision.p_fail` and of the
        timelines' ``p_fail`` column; ``p_failure``, its name before 0.2, is a deprecated
        alias).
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
    p_fail: float
    reason: str

    @property
    def p_failure(self) -> float:
        """Deprecated alias of :attr:`p_fail` (its name before 0.2; removed in 0.3)."""
        warn_renamed("GovernedShot.p_failure", "GovernedShot.p_fail")
        return self.p_fail


class ShotGovernor:
    """Frame-by-frame focal length for a requested shot, as an on-board node picks it.

    Each :meth:`update` takes frame t's fixes (the measured UAV and target positions in ENU
    metres, the sigma the receiver reports, the tracker's box) and returns the
    :class:`GovernedShot` of frame t + 1: the focal length to command, the shot it gives,
    P(failure) there and why. Per update: the closed loop's placement (the target's predicted
    position, the TCS heading, the motion's planned UAV position there); the estimator's
    prediction and variance, scaled by (sigma_t / sigma)^2; per candidate coverage between the
    requested shot and the widest, its focal length (clamped to the lens), the rule's radius
    and P(failure | f); then the policy: ``fixed`` (always the requested shot),
    ``fallback`` (the tightest shot level with f_s <= f_max), ``probabilistic`` (the tightest
    with P(failure) <= ``alpha``) or ``smooth`` (that, held for ``smoothness.hold_s`` before
    zooming back in, at a limited zoom rate). The defaults are the tools'
    (:func:`tool_config`: the tracker-aware rule, KCF's reach, ``kf-cv``), as
    :class:`~uavcine.onboard.monitor.FeasibilityMonitor`'s; the first frames are
    ``reason="warmup"`` (the requested shot). Equal to the batch governor frame for frame,
    given the same fixes. Scalar, no numpy per update.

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
        closed loop's; its camera is replaced by ``camera``), ``uav_noise="camera"``; default
        :func:`tool_config`. The decision is for the commanded pose (the setpoint and the
        look-at gimbal) whatever the ``dynamics``, as in the batch path and the loop's
        P(failure).
    sigma : float
        The per-axis sigma of the receivers the estimator assumes [m] (> 0).
    q_estimator : str
        ``kf-cv`` (default, :data:`~uavcine.loop.params.TOOL_DEFAULTS`), ``kf-ca`` or
        ``polyfit-N``: the batch governor's estimators with an on-line form that equals them
        (the monitor's keyword and the CLI's ``--q-estimator``; ``estimator=``, its name before
        0.2, is a deprecated alias).
    smoothness : Smoothness
        The smooth policy's constraints.
    alpha : float, optional
        The probabilistic policy's threshold (default ``smoothness.alpha``).
    """

    __slots__ = (
        "_alpha",
        "_box",
        "_crop",
        "_dt",
        "_est",
        "_f_prev",
        "_kernel",
        "_level_idx",
        "_levels",
        "_placement",
        "_policy",
        "_r_nominal",
        "_sigma",
        "_smooth",
        "_state",
        "_tracker_model",
        "_uav_var",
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
        sigma: float = default("noise_sigma"),
        q_estimator: str = TOOL_DEFAULTS["q_estimator"],
        smoothness: pol.Smoothness = pol.Smoothness(),
        alpha: float | None = None,
        estimator: str | None = None,
    ) -> None:
        if estimator is not None:
            warn_renamed("ShotGovernor(estimator=...)", "ShotGovernor(q_estimator=...)")
            q_estimator = estimator
        if policy not in ONLINE_POLICIES:
            raise ValueError(
                f"'policy' must be one of {', '.join(ONLINE_POLICIES)} on line (the oracle "
                f"knows the next frame's ground truth): {policy!r}"
            )
        try:
            par = online_parameters(q_estimator)
        except ValueError:
            par = None
        if par is None or par.steady_state:
            raise ValueError(
                "'q_estimator' must be kf-cv, kf-ca or polyfit-N on line (the paper's readings "
                f"have no Gaussian of their own here; -ss differs in its first second): "
                f"{q_estimator!r}"
            )
        cov = (
            requested_shot.coverage
            if isinstance(requested_shot, ShotType)
            else positive_float(requested_shot, "requested_shot")
        )
        if cov > 1:
            raise ValueError(f"'requested_shot' as a coverage must be in (0, 1]: {cov!r}")
        base = tool_config() if config is None else config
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
        self._dt = 1.0 / cfg.fps
        est = make_online(q_estimator, cfg.fps, self._sigma)
        assert est is not None
        self._est: OnlineKalman | OnlinePolyfit = est
        # The UAV receiver's variance only where it does not cancel (the batch path's comment).
        self._uav_var = self._sigma * self._sigma if cfg.rule == "tracker" else 0.0
        self._placement = Placement(motion, cfg.fps, cfg.heading_window_s, cfg.min_heading_speed)
        self._kernel = FrameKernel(
            camera, fps=cfg.fps, target_radius=cfg.target_radius, radius_model=cfg.r_max,
            rule=cfg.rule, exact_focal=cfg.exact_focal,
        )  # fmt: skip
        grid, is_level = candidate_grid(cov)
        self.grid = tuple(float(g) for g in grid)
        self._level_idx = tuple(int(i) for i in np.flatnonzero(is_level))
        self._levels = tuple(self.grid[i] for i in self._level_idx)
        self._crop = pol.crop_factor(camera)
        self._tracker_model = isinstance(cfg.r_max, TrackerModel)
        # An unclamped candidate gives back its own coverage (to rounding): a paper or fixed
        # radius there is the model's at that coverage, computed once.
        self._r_nominal = tuple(self._kernel.radii(self.grid, None, 0.0))
        self.reset()

    def reset(self) -> None:
        """Forget every fix and the policy's state (a new shot, a target re-acquired)."""
        self._placement.reset()
        self._est.reset()
        self._f_prev = math.nan
        self._box = (0.0, 0.0)
        self._state: list[float] | None = None

    def _warmup(self, t_next: float, fd: float) -> GovernedShot:
        k = self._kernel
        f = k.clamp(k.focal(self.grid[-1], fd))
        c = k.achieved(f, fd)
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
        """Take frame t's fixes and return the shot to command at frame t + 1.

        Parameters
        ----------
        t : float
            Time of frame t on the motion's clock [s].
        uav_position, target_position : sequence of 3 floats
            Measured UAV and target positions at frame t, WCS [m]. The UAV's does not enter the
            decision (the loop flies to the setpoint, :mod:`uavcine.onboard.monitor`).
        sigma : float, optional
            The sigma the receivers report at frame t [m] (default the assumed ``sigma``).
        box_offset_px : (float, float), optional
            Rule ``tracker``: the tracker's box centre at frame t relative to the principal
            point [px], at the focal length this governor commanded for frame t; default the
            centre.

        Returns
        -------
        GovernedShot
            Frame t + 1's focal length [m], coverage, shot type, P(failure) and reason.
        """
        del uav_position  # the decision uses the setpoint (docstring)
        pe, pn, pu = target_position
        pe, pn, pu = float(pe), float(pn), float(pu)
        est = self._est
        ready = est.update(pe, pn, pu)
        pl = self._placement
        pl.observe(pe, pn, pu)
        k = self._kernel
        t_next = t + self._dt
        v_prev = pl.velocity_prev
        if v_prev is None or not ready or not pl.have_heading:
            return self._warmup(t_next, k.focal_depth(pl.distance(t_next)))
        pose = pl.pose(t_next)
        fd = k.focal_depth(pose.distance)
        if k.tracker_rule and box_offset_px is not None:
            fp = self._f_prev
            box = (float(box_offset_px[0]) / fp, float(box_offset_px[1]) / fp)
        else:
            box = (0.0, 0.0)
        self._box = box
        scale = 1.0 if sigma is None else (float(sigma) / self._sigma) ** 2
        u2 = self._uav_var
        v = est.var
        g = k.gaussian(
            pose,
            (est.pe, est.pn, est.pu),
            ((v[0] + u2) * scale, (v[1] + u2) * scale, (v[2] + u2) * scale),
        )
        policy = self._policy
        if policy == "smooth" or policy == "fallback":
            idx: tuple[int, ...] = self._level_idx
        elif policy == "probabilistic":
            idx = tuple(range(len(self.grid)))
        else:
            idx = (len(self.grid) - 1,)
        grid = self.grid
        focal = [k.clamp(k.focal(grid[i], fd)) for i in idx]
        radii = self._radii(idx, focal, fd)
        # P(failure) per candidate; the fallback policy judges by the rule and needs only its
        # choice's.
        # P(failure) per candidate (smooth, fixed); the probabilistic policy prices only the
        # few its search needs, the fallback only its choice.
        p = (
            [k.p_failure(g, box, f, r) for f, r in zip(focal, radii, strict=True)]
            if policy == "smooth" or policy == "fixed"
            else None
        )

        cmd_level = -1
        if policy == "smooth" and p is not None:
            f_req = focal[-1]
            per_mm = self.requested / (f_req * self._crop * 1e3)
            sm = self._smooth
            if self._state is None:
                lv = self._levels
                self._state = [float(len(lv) - 1), 0.0, 0.0, lv[-1]]
            state = self._state
            fps = pl.fps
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
                j = 0
            elif policy == "probabilistic":
                j, p_j = self._probabilistic(g, box, focal, radii)
                p = [math.nan] * len(focal)
                p[j] = p_j
            else:
                vel = pl.velocity
                assert vel is not None
                q = pose.to_tcs(
                    causal_q(vel[0], v_prev[0]),
                    causal_q(vel[1], v_prev[1]),
                    causal_q(vel[2], v_prev[2]),
                )
                j = self._fallback(pose, q, focal, radii, box)
            cmd_level = j
            cmd = grid[idx[j]]
            reason = "requested" if idx[j] == len(grid) - 1 else "risk"
        if cmd_level >= 0:
            f = focal[cmd_level]
            p_f = p[cmd_level] if p is not None else k.p_failure(g, box, f, radii[cmd_level])
        else:
            f = k.clamp(k.focal(cmd, fd))
            p_f = k.p_failure(g, box, f, self._radius(-1, f, fd))
        cov = k.achieved(f, fd)
        self._f_prev = f
        return GovernedShot(
            t_next, f, cov, SHOT_TYPES[bisect_right(_EDGES, cov * _UP)], p_f, reason
        )

    def _probabilistic(
        self, g: Gaussian | None, box: tuple[float, float], focal: list[float], r: list[float]
    ) -> tuple[int, float]:
        """The batch's probabilistic choice (the tightest candidate with P <= alpha, else the
        tightest within ``LEAST_RISK_TOL`` of the least risk) and its P, pricing O(log K)
        candidates: P falls as R / f grows (one Gaussian for all of them), so the candidates
        sorted by R / f are unsafe, then safe, and a bisection finds the cut."""
        k = self._kernel
        n = len(focal)
        rho = [ri / fi if ri > 0.0 else 0.0 for ri, fi in zip(r, focal, strict=True)]
        order = sorted(range(n), key=rho.__getitem__)
        cache: dict[int, float] = {}

        def price(i: int) -> float:
            if i not in cache:
                cache[i] = k.p_failure(g, box, focal[i], r[i])
            return cache[i]

        def first_safe(bar: float) -> int:
            lo, hi = 0, n  # order[hi:] are known safe
            while lo < hi:
                mid = (lo + hi) // 2
                if price(order[mid]) <= bar:
                    hi = mid
                else:
                    lo = mid + 1
            return lo

        cut = first_safe(self._alpha)
        if cut == n:
            cut = first_safe(price(order[-1]) * (1.0 + pol.LEAST_RISK_TOL))
        j = max(order[cut:])
        return j, price(j)

    def _radii(self, idx: Sequence[int], focal: list[float], fd: float) -> list[float]:
        """:meth:`_radius` of each candidate ``idx[j]`` at ``focal[j]`` [m], in one pass."""
        k = self._kernel
        if self._tracker_model and len(idx) > 1:
            return k.radius_each([k.achieved(f, fd) for f in focal], self._box, focal)
        return [self._radius(i, f, fd) for i, f in zip(idx, focal, strict=True)]

    def _radius(self, index: int, focal: float, fd: float) -> float:
        """R [px] at ``focal`` [m]: the radius model at the achieved coverage (a tracker model's
        cut by the box's distance to the border, the box scaled to the focal length); candidate
        ``index`` (-1: none) unclamped takes a paper or fixed model's nominal radius."""
        k = self._kernel
        if (
            not self._tracker_model
            and index >= 0
            and k.camera.focal_min < focal < k.camera.focal_max
        ):
            return self._r_nominal[index]
        return k.radius(k.achieved(focal, fd), self._box, focal)

    def _fallback(
        self,
        pose: Pose,
        q: tuple[float, float, float],
        focal: list[float],
        radii: list[float],
        box: tuple[float, float],
    ) -> int:
        """The tightest shot level the rule holds (index into the levels), the widest if none."""
        # Each candidate judged as held since frame t: its box o_t = f box [px], searched there
        # in pixels (uavcine.model.displacement).
        f_max = self._kernel.f_max(
            pose, q, radii, [f * box[0] for f in focal], [f * box[1] for f in focal]
        )
        best = 0
        for i, (f, fm) in enumerate(zip(focal, f_max, strict=True)):
            if f <= fm:
                best = i
        return best

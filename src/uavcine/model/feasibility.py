"""Shot feasibility: the rule f_s <= f_max (Eq 6), R_max policies and the feasible set of shots.

A shot is *feasible* at a frame when both hold:

* the tracker limit, f_s <= f_max (Eq 6): the target's next-frame image stays within R_max;
* the zoom range, f_min <= f_s <= f_max_lens: the lens can reach f_s at all.

They are reported separately, so that a plan checker can say why a shot fails. The *margin* is
f_max / f_s - 1: how much longer the focal length could be, as a fraction (>= 0 when the tracker
limit holds, +inf when the target does not move in the image, -1 when f_max = 0).

R_max policies (Section 5): a fixed radius, or the paper's adaptive
R_max = min(H/2, w k r) with r = R_im / s_y the ROI radius [px], w the tracker's search-region
factor (1.5, the padding of the original KCF) and k the border factor, which we define as

    k = clip((H/2 - r) / ((w - 1) r), 0, 1):

the fraction of the search padding (w - 1) r that fits between the centred ROI's edge and the
nearer (top or bottom) frame border. k = 1 while the whole padded region fits; it falls to 0 as the
ROI grows to fill the frame height. With w = 1.5 and coverages 0.30 / 0.675 / 0.85 on a 1080-line
frame, R_max = 243 / 526.5 / 243 px.

Rules (``rule``; docs/model.md, "The tracker-aware rule"):

* ``paper``: the target's image at t + 1 stays within a radius R of the image *centre*,
  f_s <= f_R with f_R = Eq (1) at R (:func:`tracker_limit`);
* ``tracker``: the target's image moves by at most the tracker's reach R between frames t and
  t + 1, since a tracker searches about its previous box o_t [px from the principal point],
  itself off centre by frame t's own prediction error. On a zoom step the search stays at o_t in
  pixels (:mod:`uavcine.experiments.zoom_step`), so with the offset at t + 1 o_{t+1} = f G
  (G the vector form of Eq 1, linear in f) the rule asks |f G - o_t| <= R: where the box is
  known, f_max is the largest root of that quadratic
  (:func:`uavcine.model.displacement.pixel_search_limit`); where only |o_t| is, the triangle
  bound f_R (1 - |o_t| / R) (:func:`uavcine.model.displacement.triangle_limit`). Both hold for
  every motion type (G and f_R come from Eq 1 at the motion's position); with o_t = 0 they are
  the paper's rule.

The radius R comes from a *radius model*: the paper's ``AdaptiveRMax`` (w k r), a
``FixedRMax``, or a tracker's calibrated reach (:class:`uavcine.model.tracker_models.TrackerModel`);
:func:`radius_model` builds one by name.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.constraints import max_focal_length
from uavcine.model.displacement import (
    pixel_search_limit,
    servoed_image_per_m,
    tracker_f_max,
    triangle_limit,
)
from uavcine.model.shots import SHOT_TYPES, ShotType, focal_length_for_coverage
from uavcine.model.tracker_models import TrackerModel, tracker_model
from uavcine.util.validation import FloatArray, as_positive, as_vectors, positive_float

__all__ = [
    "PAPER_W",
    "RULES",
    "AdaptiveRMax",
    "FixedRMax",
    "RMaxPolicy",
    "ShotFeasibility",
    "feasible_shots",
    "judge",
    "radius_model",
    "rule_f_max",
    "rule_radius",
    "rule_radius_one",
    "tightest_shot",
    "tracker_limit",
]

B = TypeVar("B", bool, np.ndarray)
L = TypeVar("L", float, np.ndarray, list[float])


#: The paper's search-region factor w: the padding of the original KCF (the default everywhere).
PAPER_W = 1.5


@dataclass(frozen=True, slots=True)
class FixedRMax:
    """A fixed search radius [px], whatever the ROI size."""

    radius_px: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius_px", positive_float(self.radius_px, "radius_px"))

    def __call__(self, roi_radius_px: ArrayLike, image_height_px: int) -> FloatArray:
        """R_max [px], shape of ``roi_radius_px``."""
        return np.full(np.shape(roi_radius_px), self.radius_px)


@dataclass(frozen=True, slots=True)
class AdaptiveRMax:
    """The paper's adaptive search radius R_max = min(H/2, w k r) [px] (Section 5).

    r = R_im / s_y is the ROI radius [px], ``w`` the tracker's search-region factor (1.5, the
    padding of the original KCF) and k = clip((H/2 - r) / ((w - 1) r), 0, 1) the border factor:
    the fraction of the search padding (w - 1) r that fits between the centred ROI's edge and
    the nearer frame border (1 while it all fits, 0 once the ROI fills the frame height). With
    w = 1.5 and coverages 0.30 / 0.675 / 0.85 on 1080 lines, R_max = 243 / 526.5 / 243 px.

    >>> [float(AdaptiveRMax()(r, 1080)) for r in (162.0, 364.5, 459.0)]
    [243.0, 526.5, 243.0]
    """

    w: float = PAPER_W

    def __post_init__(self) -> None:
        object.__setattr__(self, "w", positive_float(self.w, "w"))
        if self.w <= 1:
            raise ValueError(
                f"'w' must be > 1 (the search region is larger than the ROI): {self.w}"
            )

    def border_factor(self, roi_radius_px: ArrayLike, image_height_px: int) -> FloatArray:
        """k = clip((H/2 - r) / ((w - 1) r), 0, 1), shape of ``roi_radius_px``."""
        r = as_positive(roi_radius_px, "roi_radius_px")
        positive_float(image_height_px, "image_height_px")
        return np.clip((image_height_px / 2 - r) / ((self.w - 1) * r), 0.0, 1.0)

    def __call__(self, roi_radius_px: ArrayLike, image_height_px: int) -> FloatArray:
        """R_max [px], shape of ``roi_radius_px``; 0 once the ROI fills the frame height."""
        r = as_positive(roi_radius_px, "roi_radius_px")
        k = self.border_factor(r, image_height_px)
        return np.minimum(image_height_px / 2, self.w * k * r)


#: A radius model: anything that gives the rule's radius [px] from the ROI radius and the frame
#: height (a fixed radius, the paper's w k r, or a tracker's calibrated reach).
RMaxPolicy = FixedRMax | AdaptiveRMax | TrackerModel

#: The rules: ``paper``, the next image within R of the image centre (Eq 6), or ``tracker``,
#: the image's displacement from the tracker's previous box within its reach R.
RULES: tuple[str, ...] = ("paper", "tracker")


def radius_model(name: str, *, w: float = PAPER_W) -> RMaxPolicy:
    """The radius model called ``name``: ``paper`` (the adaptive w k r with ``w``) or a
    tracker's calibrated reach (``kcf``, ``csrt``, ``mosse``, ``medianflow``, ``mil``).

    >>> radius_model("paper").w, radius_model("KCF").name
    (1.5, 'kcf')
    """
    if str(name).lower() == "paper":
        return AdaptiveRMax(w=w)
    return tracker_model(name)


@dataclass(frozen=True, slots=True)
class ShotFeasibility:
    """Feasibility of shots at frames; every array has the same shape (..., S).

    Attributes
    ----------
    shots : tuple of ShotType, length S
        The shots evaluated, in the order of the last axis.
    focal_length : ndarray
        f_s [m] for each shot's nominal coverage.
    f_max : ndarray
        Tracker limit, Eq (1) [m].
    r_max_px : ndarray
        R_max used [px].
    tracker_ok, zoom_ok : ndarray of bool
        f_s <= f_max, and f_s within the lens's zoom range.
    """

    shots: tuple[ShotType, ...]
    focal_length: FloatArray
    f_max: FloatArray
    r_max_px: FloatArray
    tracker_ok: np.ndarray
    zoom_ok: np.ndarray

    @property
    def feasible(self) -> np.ndarray:
        """Both the tracker limit and the zoom range hold, bool (..., S)."""
        return self.tracker_ok & self.zoom_ok

    @property
    def margin(self) -> FloatArray:
        """f_max / f_s - 1, (..., S)."""
        return self.f_max / self.focal_length - 1.0

    def tightest(self) -> np.ndarray:
        """Index into ``shots`` of the tightest feasible shot per frame, -1 where none, (...)."""
        return tightest_shot(self.feasible)


def tracker_limit(
    x: ArrayLike, q: ArrayLike, r_max_px: ArrayLike, *, fps: float, pixel_size: ArrayLike
) -> FloatArray:
    """f_max of Eq (1) for search radii ``r_max_px`` (broadcast against x[..., 0]) [px]; 0 where
    R_max = 0: the ROI fills the frame, so any motion loses the target.

    Every batch caller (the closed loop, the plan checker, :func:`feasible_shots`) takes f_max
    from here; the on-line monitor's scalar path is tested equal to it.
    """
    r = np.asarray(r_max_px, dtype=np.float64)
    positive = r > 0
    f = max_focal_length(x, q, fps=fps, r_max=np.where(positive, r, 1.0), pixel_size=pixel_size)
    out: FloatArray = np.where(positive, f, 0.0)
    return out


def rule_radius(
    r_max: RMaxPolicy,
    roi_radius_px: ArrayLike,
    width_px: int,
    height_px: int,
    *,
    rule: str = "paper",
    box_px: ArrayLike | None = None,
) -> FloatArray:
    """The rule's radius R [px] for ROIs of radius ``roi_radius_px``: the radius model's, and
    for a tracker model under the tracker-aware rule cut by the distance from the tracker's box
    ``box_px`` (..., 2) [px from the principal point] to the nearest frame border (the search
    window is cut there; :class:`uavcine.model.tracker_models.TrackerModel`). The closed loop,
    the plan checker and replay take R from here."""
    if rule == "tracker" and isinstance(r_max, TrackerModel) and box_px is not None:
        b = np.asarray(box_px, dtype=np.float64)
        border = _border(b[..., 0], b[..., 1], width_px, height_px, np.minimum)
        return r_max.reach_px(roi_radius_px, height_px, border)
    return np.asarray(r_max(np.asarray(roi_radius_px, dtype=np.float64), height_px), np.float64)


def rule_radius_one(
    r_max: RMaxPolicy,
    roi_radius_px: Sequence[float],
    width_px: int,
    height_px: int,
    *,
    rule: str = "paper",
    box_u_px: float | Sequence[float] | None = None,
    box_v_px: float | Sequence[float] = 0.0,
) -> list[float]:
    """:func:`rule_radius` for several ROIs and one box (u right, v down [px]; None: no box),
    or one box per ROI (sequences), on Python floats: the on-board kernel's
    (:mod:`uavcine.loop.onboard`). A tracker model's cut runs without numpy; the paper's and a
    fixed radius through their models."""
    if isinstance(r_max, TrackerModel):
        border: float | list[float] = height_px / 2.0
        if rule == "tracker" and box_u_px is not None:
            if isinstance(box_u_px, (int, float)):
                border = _border_one(box_u_px, box_v_px, width_px, height_px)  # type: ignore[arg-type]
            else:
                border = [
                    _border_one(u, v, width_px, height_px)
                    for u, v in zip(box_u_px, box_v_px, strict=True)  # type: ignore[arg-type]
                ]
        return r_max.reach_list(roi_radius_px, height_px, border)
    out: list[float] = np.asarray(r_max(np.asarray(roi_radius_px, float), height_px)).tolist()
    return out


def _border_one(box_u: float, box_v: float, width_px: int, height_px: int) -> float:
    """:func:`_border` of floats; -inf for a box off the image (inf - inf is nan)."""
    border: float = _border(box_u, box_v, width_px, height_px, min)
    return -math.inf if border != border else border


def _border(box_u: Any, box_v: Any, width_px: int, height_px: int, minimum: Any) -> Any:
    """Distance from the box to the nearest frame border [px] (the search window is cut there):
    arrays with ``np.minimum``, floats with ``min``."""
    return minimum(width_px / 2 - abs(box_u), height_px / 2 - abs(box_v))


def rule_f_max(
    rule: str,
    x: ArrayLike,
    q: ArrayLike,
    radius_px: ArrayLike,
    *,
    fps: float,
    pixel_size: ArrayLike,
    box_px: ArrayLike | None = None,
    box_offset_px: ArrayLike = 0.0,
    look: ArrayLike | None = None,
) -> FloatArray:
    """f_max [m] of ``rule`` (``paper`` or ``tracker``) for the planned position ``x`` (..., 3)
    [m] and the velocity deviation ``q`` (..., 3) [m/s] in TCS axes and the radius
    ``radius_px`` (...). For ``tracker``, the tracker's box at frame t [px from the principal
    point, frame t's pixels, where the tracker searches at t + 1]: ``box_px`` (..., 2) gives the
    exact limit (:func:`uavcine.model.displacement.tracker_f_max`); without it, its distance
    from the centre ``box_offset_px`` (...) gives the triangle bound
    (:func:`uavcine.model.displacement.triangle_limit`). Every batch tool takes f_max from
    here.

    ``look`` (..., 3, 3), the gimbal's ``cam_from_tcs`` at t + 1 when it is not on the
    prediction (the servoed gimbal, ``aim: visual``): the subject's image per metre of focal
    length is then the projection through it (:func:`uavcine.model.displacement.
    servoed_image_per_m`, H = c + G'), and f_max the largest f with |f H - o_t| <= R (o_t = 0
    for the paper's rule: |f H| <= R, Eq (1)'s form about the servo's residual)."""
    if rule not in RULES:
        raise ValueError(f"unknown rule {rule!r} (expected one of: {', '.join(RULES)})")
    if look is not None:
        return _servoed_f_max(rule, x, q, radius_px, look, fps, pixel_size, box_px, box_offset_px)
    f_r = tracker_limit(x, q, radius_px, fps=fps, pixel_size=pixel_size)
    if rule == "paper":
        return f_r
    r = np.asarray(radius_px, dtype=np.float64)
    if box_px is None:
        return np.asarray(triangle_limit(f_r, r, np.asarray(box_offset_px, dtype=np.float64)))
    # x and q were checked by tracker_limit (shapes, finite, |x| > 0); f_R is not needed.
    xa, qa = np.asarray(x, dtype=np.float64), np.asarray(q, dtype=np.float64)
    b = np.asarray(box_px, dtype=np.float64)
    out = tracker_f_max(
        xa[..., 0], xa[..., 1], xa[..., 2], qa[..., 0], qa[..., 1], qa[..., 2],
        b[..., 0], b[..., 1], r, fps=fps, pixel_size=pixel_size,
    )  # fmt: skip
    return np.broadcast_to(np.asarray(out, dtype=np.float64), np.shape(f_r)).copy()


def _servoed_f_max(
    rule: str,
    x: ArrayLike,
    q: ArrayLike,
    radius_px: ArrayLike,
    look: ArrayLike,
    fps: float,
    pixel_size: ArrayLike,
    box_px: ArrayLike | None,
    box_offset_px: ArrayLike,
) -> FloatArray:
    """:func:`rule_f_max` through a servoed gimbal ``look`` (its docstring)."""
    h = servoed_image_per_m(look, x, q, fps=fps, pixel_size=pixel_size)
    r = np.asarray(radius_px, dtype=np.float64)
    f_r = np.asarray(pixel_search_limit(h.u, h.v, 0.0, 0.0, r), dtype=np.float64)
    if rule == "paper":
        out = f_r
    elif box_px is None:
        o = np.asarray(box_offset_px, dtype=np.float64)
        out = np.asarray(triangle_limit(f_r, r, o), dtype=np.float64)
    else:
        b = np.asarray(box_px, dtype=np.float64)
        out = np.asarray(pixel_search_limit(h.u, h.v, b[..., 0], b[..., 1], r), dtype=np.float64)
    return np.broadcast_to(out, np.broadcast_shapes(np.shape(h.u), r.shape)).copy()


def judge(f_s: B | float, f_max: B | float, focal_min: float, focal_max: float) -> tuple[B, B]:
    """The feasibility decision: (tracker_ok, zoom_ok) = (f_s <= f_max (Eq 6),
    f_min <= f_s <= f_max_lens). Floats or arrays alike: the batch paths and the scalar on-line
    path decide through this one function."""
    return f_s <= f_max, (f_s >= focal_min) & (f_s <= focal_max)  # type: ignore[return-value]


def feasible_shots(
    x: ArrayLike,
    q: ArrayLike,
    *,
    fps: float,
    target_radius: float,
    camera: Camera = ZENMUSE_Z30,
    r_max: RMaxPolicy | None = None,
    shots: Sequence[ShotType] = SHOT_TYPES,
    exact: bool = True,
) -> ShotFeasibility:
    """Evaluate Eq (6) for several shot types at once.

    Parameters
    ----------
    x : array_like, shape (..., 3)
        UAV position at t' in TCS [m].
    q : array_like, shape (..., 3)
        Velocity deviation in TCS axes [m/s].
    fps : float
        Frame rate F [Hz].
    target_radius : float
        Sphere radius R_t [m].
    camera : Camera
        Resolution, pixel size and zoom range.
    r_max : FixedRMax or AdaptiveRMax, optional
        Search radius policy; default the paper's ``AdaptiveRMax(w=1.5)``.
    shots : sequence of ShotType
        Which shots, ordered widest first for :meth:`ShotFeasibility.tightest`.
    exact : bool
        f_s from the exact silhouette (default) or Eq (14).

    Returns
    -------
    ShotFeasibility
        Arrays of shape (..., len(shots)).
    """
    policy = r_max if r_max is not None else AdaptiveRMax()
    xa = as_vectors(x, "x")
    qa = as_vectors(q, "q")
    radius = positive_float(target_radius, "target_radius")
    try:
        shape = np.broadcast_shapes(xa.shape, qa.shape)
    except ValueError:
        raise ValueError(f"'x' {xa.shape} and 'q' {qa.shape} do not broadcast together") from None
    xa = np.broadcast_to(xa, shape)
    dist = np.linalg.norm(xa, axis=-1)
    if (dist == 0).any():
        raise ValueError("'x' must be non-zero: the camera is on the target (|x| = 0)")
    cov = np.array([s.coverage for s in shots])
    f_s = focal_length_for_coverage(cov, dist[..., None], radius, camera=camera, exact=exact)
    r_max_px = policy(cov * camera.height_px / 2.0, camera.height_px)
    r_max_px = np.broadcast_to(r_max_px, f_s.shape)
    f_max = tracker_limit(
        xa[..., None, :], qa[..., None, :], r_max_px, fps=fps, pixel_size=camera.pixel_size
    )
    tracker_ok, zoom_ok = judge(f_s, f_max, camera.focal_min, camera.focal_max)
    return ShotFeasibility(tuple(shots), f_s, f_max, np.asarray(r_max_px), tracker_ok, zoom_ok)


def tightest_shot(feasible: ArrayLike) -> np.ndarray:
    """Index of the last True along the last axis (the tightest shot), -1 where none; (...)."""
    ok = np.asarray(feasible, dtype=bool)
    n = ok.shape[-1]
    last = n - 1 - np.argmax(ok[..., ::-1], axis=-1)
    return np.where(ok.any(axis=-1), last, -1)

"""Judging a plan's frames and suggesting fixes for its infeasible intervals.

:func:`judge_frames` gives the per-frame feasibility columns of one shot's decisions (f_s, f_max
through :func:`uavcine.model.feasibility.tracker_limit` and
:func:`~uavcine.model.feasibility.judge`, the six shot types' feasible set);
:func:`infeasible_intervals` groups the infeasible frames and :func:`suggest_fix` proposes the
tightest shot type that holds over an interval, or a distance
(see :mod:`uavcine.preflight.plan_check` for why a distance rarely fixes the tracker limit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from uavcine.model.camera import Camera
from uavcine.model.feasibility import (
    RMaxPolicy,
    judge,
    rule_f_max,
    tightest_shot,
)
from uavcine.model.feasibility import rule_radius as model_rule_radius
from uavcine.model.shots import SHOT_TYPES, ShotType, focal_length_for_coverage
from uavcine.util.validation import FloatArray

__all__ = [
    "DEFAULT_MIN_DISTANCE_M",
    "SCALE_RANGE",
    "Fix",
    "Interval",
    "Reason",
    "ShotContext",
    "distance_for_focal",
    "fix_note",
    "infeasible_intervals",
    "judge_frames",
    "planned_fmax",
    "rule_radius",
    "suggest_fix",
]

Reason = Literal["tracker", "zoom", "both"]

#: Range of the distance scale lambda (x -> lambda x) the fix search tries.
#: Half to twice the distance: a re-plan, not a different shot. The zoom fix (closed form) may
#: lie outside it and is still reported.
SCALE_RANGE: tuple[float, float] = (0.5, 2.0)
#: Default minimum safe distance between the UAV and the target [m] (``check-plan
#: --min-distance``): no fix suggests flying closer than this, at any frame of the interval.
#: 5 m is the usual separation from people of a small (C1-class) drone in the EU rules' open
#: category; set what your operation requires.
DEFAULT_MIN_DISTANCE_M = 5.0
SCALES = 2.0 ** np.linspace(-1.0, 1.0, 61)  # 1/2 .. 2 in steps of 2^(1/30)
SCALES[30] = 1.0  # exactly the plan


@dataclass(frozen=True, slots=True)
class Fix:
    """A suggested fix for an infeasible interval.

    Attributes
    ----------
    shot_type : ShotType or None
        Tightest shot type feasible at every frame of the interval, at the planned distance.
    distance_scale : float or None
        lambda closest to 1 such that flying at lambda x (distance and altitude scaled alike)
        makes the planned shot feasible at every frame; None when no lambda in
        :data:`SCALE_RANGE` does.
    distance_m, planned_distance_m : float or None, float
        Median distance over the interval at that scale and as planned [m].
    zoom_scales : (float, float) or None
        The lambda range in which f_s is inside the zoom range at every frame (closed form);
        None when no single scale brings the whole interval inside it.
    tracker_sensitivity : float
        Relative change of f_max / f_s over lambda in :data:`SCALE_RANGE` (the largest over
        lambda, the median over the interval's frames): second order (module docstring), so
        small unless the target's one-frame deviation is not small against the distance.
    deviation_m : float
        Largest one-frame prediction error across the line of sight, |q_perp| / F, at the
        infeasible frames [m].
    tolerance_m : float
        What the shot tolerates to first order, R_t R_max / r_px [m] (r_px = c_s H / 2 the ROI
        radius): the same at every distance.
    note : str
        The fix in one sentence.
    """

    shot_type: ShotType | None
    distance_scale: float | None
    distance_m: float | None
    planned_distance_m: float
    zoom_scales: tuple[float, float] | None
    tracker_sensitivity: float
    deviation_m: float
    tolerance_m: float
    note: str


@dataclass(frozen=True, slots=True)
class Interval:
    """A run of consecutive infeasible frames of one shot.

    Attributes
    ----------
    start_s, end_s : float
        Plan time of the first infeasible frame and one frame after the last [s].
    frames : int
        Number of frames from the first to the last infeasible one.
    infeasible_frames : int
        How many of them are infeasible (runs closer than the merge gap are one interval).
    worst_margin : float
        Smallest f_max / f_s - 1 in it (-1 when f_max = 0; positive when only the zoom fails).
    reason : {"tracker", "zoom", "both"}
        Which limits fail: only the tracker, only the zoom, or both (at some frame, or each at
        different frames).
    counts : dict
        Frames per frame-level reason.
    fix : Fix
        The suggestion.
    """

    start_s: float
    end_s: float
    frames: int
    infeasible_frames: int
    worst_margin: float
    reason: Reason
    counts: dict[str, int]
    fix: Fix


def rule_radius(
    coverage: float | FloatArray,
    camera: Camera,
    radius_model: RMaxPolicy,
    rule: str = "paper",
    box: FloatArray | None = None,
) -> FloatArray:
    """The rule's radius [px] for a coverage's ROI (c_s H / 2)
    (:func:`uavcine.model.feasibility.rule_radius`)."""
    roi = np.asarray(coverage, dtype=np.float64) * camera.height_px / 2.0
    return model_rule_radius(
        radius_model, roi, camera.width_px, camera.height_px, rule=rule, box_px=box
    )


def planned_fmax(
    x: FloatArray,
    q: FloatArray,
    coverage: float | FloatArray,
    camera: Camera,
    radius_model: RMaxPolicy,
    fps: float,
    *,
    rule: str = "paper",
    box: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """The rule's f_max (:func:`uavcine.model.feasibility.rule_f_max`) for a coverage (or
    coverages, broadcast against x[..., 0]) at positions x (..., 3), the tracker rule's box at
    frame t ``box`` (..., 2) [px] (None: at the centre): (f_max (...), its radius [px] (...)
    or ())."""
    r = rule_radius(coverage, camera, radius_model, rule, box)
    box_px = box if rule == "tracker" and box is not None else None
    f = rule_f_max(rule, x, q, r, fps=fps, pixel_size=camera.pixel_size, box_px=box_px)
    return f, r


def judge_frames(
    x: FloatArray,
    q: FloatArray,
    coverage: float,
    camera: Camera,
    radius_model: RMaxPolicy,
    radius: float,
    fps: float,
    exact: bool,
    *,
    rule: str = "paper",
    box: FloatArray | None = None,
) -> dict[str, np.ndarray]:
    """The feasibility columns of a window's decisions, x and q (M, 3), under ``rule`` (the
    tracker rule's box at frame t (M, 2) [px]: :func:`planned_fmax`): the timeline's, and
    ``why_<type>``, each shot type's ``reason`` (ok, tracker, zoom or both), which the check
    keeps beside the timeline (:attr:`uavcine.preflight.plan_result.PlanCheck.type_reasons`)."""
    dist = np.linalg.norm(x, axis=-1)
    # The planned coverage and the six shot types' in one call, along a leading axis (C, M): a
    # short shot's few frames made seven calls per shot the cost of a plan of 10^4 shots. Each
    # row is what a call of its own gives, to the bit (tests/test_plan_many_shots.py), except
    # where the radius is one number per coverage: Eq (1)'s kernel multiplies a scalar R_max
    # into s_y first, so those keep their own calls.
    covs = np.array([coverage, *(s.coverage for s in SHOT_TYPES)])
    f_all = focal_length_for_coverage(covs[:, None], dist, radius, camera=camera, exact=exact)
    boxes = None if box is None else box[None]
    if np.ndim(rule_radius(coverage, camera, radius_model, rule, box)) > 0:  # a radius per frame
        m_all, r_all = planned_fmax(
            x[None], q[None], covs[:, None], camera, radius_model, fps, rule=rule, box=boxes
        )
    else:
        kw = {"rule": rule, "box": box}
        fr = [planned_fmax(x, q, c, camera, radius_model, fps, **kw) for c in covs]  # type: ignore[arg-type]
        m_all, r_all = np.stack([f for f, _ in fr]), np.stack([r for _, r in fr])[:, None]
    t_all, z_all = judge(f_all, m_all, camera.focal_min, camera.focal_max)
    r_all = np.broadcast_to(r_all, m_all.shape)
    f_s, f_max, r_max, tracker_ok, zoom_ok = f_all[0], m_all[0], r_all[0], t_all[0], z_all[0]
    # Why each row is (not) feasible, the planned coverage's and each shot type's alike.
    reasons = np.select([t_all & z_all, z_all, t_all], ["ok", "tracker", "zoom"], default="both")
    ok = (t_all[1:] & z_all[1:]).T  # (M, 6)
    mask = (ok * (1 << np.arange(len(SHOT_TYPES)))).sum(axis=-1)
    tight = tightest_shot(ok)
    names = np.array([s.value for s in SHOT_TYPES] + [""])
    return {
        "distance_m": dist,
        "x1_m": x[:, 0],
        "x2_m": x[:, 1],
        "x3_m": x[:, 2],
        "q1_mps": q[:, 0],
        "q2_mps": q[:, 1],
        "q3_mps": q[:, 2],
        "f_s_m": f_s,
        "f_max_m": f_max,
        "margin": f_max / f_s - 1.0,
        "r_max_px": r_max.copy(),
        "tracker_ok": tracker_ok,
        "zoom_ok": zoom_ok,
        "feasible": tracker_ok & zoom_ok,
        "reason": reasons[0],
        "feasible_mask": mask.astype(np.int64),
        **{f"ok_{s.value}": ok[:, k] for k, s in enumerate(SHOT_TYPES)},
        "tightest": names[tight],
        **{f"why_{s.value}": reasons[k + 1] for k, s in enumerate(SHOT_TYPES)},
    }


def distance_for_focal(
    focal: float, coverage: float, radius: float, camera: Camera, exact: bool
) -> float:
    """The distance z at which a coverage needs focal length ``focal`` [m].

    Inverts :func:`uavcine.model.shots.focal_length_for_coverage`: with D = 2 R_t f / (c_s H s_y),
    z = D (Eq 14) or z = sqrt(D^2 + R_t^2) (the exact silhouette: f_s grows as sqrt(z^2 - R_t^2)).
    """
    depth = 2.0 * radius * focal / (coverage * camera.height_px * camera.pixel_height)
    return math.hypot(depth, radius) if exact else depth


@dataclass(frozen=True, slots=True)
class ShotContext:
    """What judging one shot's frames needs besides x and q."""

    coverage: float
    camera: Camera
    #: The search radius model R_max (:func:`uavcine.model.feasibility.radius_model`).
    radius_model: RMaxPolicy
    #: The subject sphere's radius R_t [m].
    radius: float
    fps: float
    exact: bool
    #: No fix brings the UAV closer than this to the target at any frame [m].
    min_distance: float = DEFAULT_MIN_DISTANCE_M
    #: The feasibility rule (``paper`` or ``tracker``).
    rule: str = "paper"


def infeasible_intervals(
    cols: dict[str, np.ndarray],
    x: FloatArray,
    q: FloatArray,
    ctx: ShotContext,
    merge_gap: int,
    box: FloatArray | None = None,
) -> tuple[Interval, ...]:
    """Runs of infeasible frames of one shot (closer than ``merge_gap`` frames: one run);
    ``box`` (M, 2) the tracker's box at frame t [px] for the tracker rule."""
    bad = ~cols["feasible"]
    if not bad.any():
        return ()
    edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    runs: list[list[int]] = []
    starts: list[int] = np.flatnonzero(edges == 1).tolist()
    stops: list[int] = np.flatnonzero(edges == -1).tolist()
    for a, b in zip(starts, stops, strict=True):
        if runs and a - runs[-1][1] <= merge_gap:
            runs[-1][1] = b
        else:
            runs.append([a, b])
    out = []
    for s, e in runs:
        reasons = cols["reason"][s:e]
        counts = {r: int(np.count_nonzero(reasons == r)) for r in ("tracker", "zoom", "both")}
        n_bad = sum(counts.values())
        kind: Reason = (
            "tracker"
            if counts["tracker"] == n_bad
            else ("zoom" if counts["zoom"] == n_bad else "both")
        )
        out.append(
            Interval(
                start_s=float(cols["t_s"][s]),
                end_s=float(cols["t_s"][e - 1]) + 1.0 / ctx.fps,
                frames=e - s,
                infeasible_frames=n_bad,
                worst_margin=float(np.min(cols["margin"][s:e])),
                reason=kind,
                counts=counts,
                fix=suggest_fix(
                    x[s:e],
                    q[s:e],
                    cols["feasible_mask"][s:e],
                    bad[s:e],
                    counts,
                    ctx,
                    None if box is None else box[s:e],
                ),
            )
        )
    return tuple(out)


def suggest_fix(
    x: FloatArray,
    q: FloatArray,
    masks: np.ndarray,
    bad: np.ndarray,
    counts: dict[str, int],
    ctx: ShotContext,
    box: FloatArray | None = None,
) -> Fix:
    """The suggested fix of one interval's frames, x and q (F, 3) (module docstring).

    Under the tracker rule (``box`` (F, 2) the tracker's box at frame t [px]), a_t = |o_t| / f_t
    scales as 1 / lambda with the distance (the box's angle from the optical axis does, to first
    order) and the box keeps its pixels."""
    cam, cov, radius = ctx.camera, ctx.coverage, ctx.radius
    common = int(np.bitwise_and.reduce(masks))
    shot_type = SHOT_TYPES[common.bit_length() - 1] if common else None
    z = np.linalg.norm(x, axis=-1)
    planned = float(np.median(z))

    # Zoom: f_s is inside [f_min, f_max_lens] for z in [z_lo, z_hi], i.e. lambda in this range.
    z_lo = distance_for_focal(cam.focal_min, cov, radius, cam, ctx.exact)
    z_hi = distance_for_focal(cam.focal_max, cov, radius, cam, ctx.exact)
    # ... and never closer than the minimum safe distance at any frame.
    lam_safe = ctx.min_distance / float(np.min(z))
    lam_lo, lam_hi = max(float(np.max(z_lo / z)), lam_safe), float(np.min(z_hi / z))
    zoom_scales = (lam_lo, lam_hi) if lam_lo <= lam_hi else None

    # Scale the planned position along the line of sight; q (the target's) stays.
    lam = SCALES
    if zoom_scales is not None:
        # The zoom boundaries themselves, nudged inside (f_s == f_lens is feasible, but rounding).
        lam = np.union1d(lam, [lam_lo * (1 + 1e-9), lam_hi * (1 - 1e-9)])
    lam = lam[lam * float(np.min(z)) > radius * (1 + 1e-9)]  # the camera stays outside the target
    lam = lam[lam >= lam_safe * (1 - 1e-12)]  # and at a safe distance
    xs = lam[:, None, None] * x[None]
    f_s = focal_length_for_coverage(
        cov, lam[:, None] * z[None], radius, camera=cam, exact=ctx.exact
    )
    # The box at frame t stays where it is in pixels: at lam times the distance the same
    # coverage has lam times the focal length, so an offset in metres at the target is the
    # same number of pixels.
    kw = {"rule": ctx.rule, "box": box}
    f_max, r_max = planned_fmax(
        xs,
        np.broadcast_to(q, xs.shape),
        cov,
        cam,
        ctx.radius_model,
        ctx.fps,
        **kw,  # type: ignore[arg-type]
    )
    ok = (f_s <= f_max) & (f_s >= cam.focal_min) & (f_s <= cam.focal_max)
    good = ok.all(axis=1)
    scale = None
    if good.any():
        cand = lam[good]
        scale = float(cand[np.argmin(np.abs(np.log(cand)))])

    # How much f_max / f_s moves with the distance, relative to the plan's, where finite.
    f_s1 = focal_length_for_coverage(cov, z, radius, camera=cam, exact=ctx.exact)
    base = planned_fmax(x, q, cov, cam, ctx.radius_model, ctx.fps, **kw)[0] / f_s1  # type: ignore[arg-type]
    with np.errstate(invalid="ignore", divide="ignore"):
        change = np.abs((f_max / f_s) / base[None] - 1.0)
    change = np.where(np.isfinite(change) & (np.isfinite(base) & (base > 0))[None], change, 0.0)
    # Over SCALE_RANGE only, as the note says (lam also holds the zoom boundaries, which may lie
    # outside it); a typical frame, not the worst.
    in_range = (lam >= SCALE_RANGE[0] * (1 - 1e-12)) & (lam <= SCALE_RANGE[1] * (1 + 1e-12))
    sensitivity = float(np.median(np.max(change[in_range], axis=0))) if in_range.any() else 0.0

    # First order: a failure is a one-frame prediction error across the view, |q_perp| / F,
    # above R_t R_max / r_px (the ROI radius r_px = c_s H / 2).
    u = x / z[:, None]
    q_perp = q - np.sum(q * u, axis=-1, keepdims=True) * u
    deviation = float(np.max(np.linalg.norm(q_perp[bad], axis=-1))) / ctx.fps
    tolerance = radius * float(np.median(r_max)) / (cov * cam.height_px / 2.0)
    note = fix_note(
        shot_type,
        scale,
        planned,
        zoom_scales,
        sensitivity,
        deviation,
        tolerance,
        counts["tracker"] + counts["both"],
        counts["zoom"] + counts["both"],
        ctx.min_distance,
        rule=ctx.rule,
    )
    return Fix(
        shot_type=shot_type,
        distance_scale=scale,
        distance_m=None if scale is None else scale * planned,
        planned_distance_m=planned,
        zoom_scales=zoom_scales,
        tracker_sensitivity=sensitivity,
        deviation_m=deviation,
        tolerance_m=tolerance,
        note=note,
    )


def fix_note(
    shot_type: ShotType | None,
    scale: float | None,
    planned: float,
    zoom_scales: tuple[float, float] | None,
    sensitivity: float,
    deviation: float,
    tolerance: float,
    tracker_frames: int,
    zoom_frames: int,
    min_distance: float = DEFAULT_MIN_DISTANCE_M,
    *,
    rule: str = "paper",
) -> str:
    """The fix in one sentence (distances below ``min_distance`` [m] were never considered).

    What makes the tracker limit fail is said as the rule judges it: under the paper's rule the
    one-frame prediction error across the view against what the shot tolerates (first order),
    under the tracker rule the image's move from the tracker's previous box, which can exceed the
    tracker's reach although the prediction error alone is within the tolerance."""
    parts = [
        f"{shot_type.value} is feasible throughout"
        if shot_type is not None
        else "no shot type is feasible throughout"
    ]
    if scale is not None:
        way = "closer" if scale < 1 else "further"
        text = (
            f"or fly {way}, at {scale * planned:.1f} m instead of {planned:.1f} m "
            f"({scale:.3g}x distance and altitude)"
        )
        if tracker_frames:
            text += (
                " (for the tracker limit only through the second-order depth term, the "
                "deviation's component along the view: fragile under noise)"
            )
        parts.append(text)
        return "; ".join(parts)
    if zoom_frames:
        if zoom_scales is None:
            parts.append(
                "no single distance at least the minimum safe distance "
                f"({min_distance:g} m) brings the whole interval inside the zoom range"
            )
        else:
            lo, hi = zoom_scales
            parts.append(
                f"the lens reaches f_s only at {lo:.3g}x to {hi:.3g}x the distance "
                f"({lo * planned:.1f} to {hi * planned:.1f} m, never under the "
                f"{min_distance:g} m safe distance)"
                + (", where the tracker limit still fails" if tracker_frames else "")
            )
    if tracker_frames:
        moves = (
            f"{SCALE_RANGE[0]:g}x to {SCALE_RANGE[1]:g}x the distance moves f_max/f_s by "
            f"{sensitivity:.1%} on a typical frame"
        )
        if rule == "tracker":
            why = (
                "the subject's image moves further from the tracker's previous box than the "
                "tracker reaches, P(failure) > 1/2"
            )
        elif deviation > tolerance:
            why = (
                f"the target's one-frame prediction error across the view reaches "
                f"{deviation:.2f} m where the shot tolerates {tolerance:.2f} m at any distance"
            )
        else:
            why = "the target's one-frame deviation from the prediction leaves R_max"
        parts.append(f"no camera distance fixes the tracker limit: {why} ({moves})")
    return "; ".join(parts)

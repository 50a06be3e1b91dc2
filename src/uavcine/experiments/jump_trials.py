"""The one-frame jump experiment: how far can the target's image jump before a tracker loses it?

A trial renders a short clip (:class:`uavcine.vision.Renderer`, 640x360 by default) of the sphere
riding straight across the textured ground at 4-10 m/s, filmed from 30 m (altitude 10, 20 or
30 m, any azimuth about the target: LTS-, CHASE-, ORBIT- and VTS-like views) with the focal length
of a given coverage. The camera follows the target exactly, so the target's image stays put while
the ground streams past, as in the protocol. The tracker is initialised on frame 0 from the true
ROI and tracks ``warmup`` frames; then, on the jump frame, the camera is displaced perpendicular
to its optical axis so that the target's image jumps by rho r. That is how the protocol's errors
move the image (a prediction error or the UAV's own error displaces the camera, so the ground
jumps with the target). The jump frame's failure (:func:`uavcine.vision.failure_mask`: lost flag,
IoU < 0.3, centre error > r, against the true ROI clipped to the frame) is the outcome.

Where the ROI sits (``borders``). ``None``: centred. A distance b [px]: before the jump, the ROI's
centre is b from one frame border (top, bottom, left or right, drawn per trial) and centred along
the other axis, so b is its distance to the *nearest* border (b <= H/2); every frame of the trial
is shot with the camera displaced in its image plane by the same amount (the gimbal off the
target by a steady error). Cells where the ROI cannot fit (b < r + 1 px) are not run.

Which way it jumps (``direction``). ``"random"``: a random direction among those that keep the
whole ROI inside the frame (the search region's reach, without the border's help or hindrance).
``"border"``: straight towards the border the ROI sits near (the outward normal), the worst case
for a search window cut by the border; the jumped ROI may leave the frame in part (it is judged
against its visible part), and jumps that take it wholly out are not run. With ``borders=None``,
``"border"`` jumps towards the top or the bottom.

The displacement of the camera is exact for the ROI's box: for a sphere of radius R at camera
coordinates (X, Y, Z) the silhouette's box is centred at o + f_px X Z / (Z^2 - R^2)
(:func:`uavcine.vision.intrinsics.silhouette_bounds`), so both the placement and the jump are set
in that measure. The measured jump (distance between the unclipped true ROI centres, over the
previous frame's ROI radius, half its larger side) and the measured border distance (from the
previous frame's ROI centre) are recorded beside the nominal ones. Trials whose tracker already
failed during the warm-up are left out of the fits (and counted). Each trial's scene comes from
``SeedSequence([seed, coverage index, ratio index, repeat])`` for centred ROIs (the original
experiment's seeds: its trials are reproduced) and ``SeedSequence([seed, coverage index, ratio
index, repeat, 1 + border index, direction index])`` otherwise: every tracker sees the same trials.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from uavcine.loop.params import default
from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.geometry import cam_from_wcs, tcs_from_wcs_rotation
from uavcine.model.shots import focal_length_for_coverage
from uavcine.util.validation import FloatArray
from uavcine.vision.intrinsics import silhouette_bounds
from uavcine.vision.render import Renderer
from uavcine.vision.scenes import SceneRenderer
from uavcine.vision.trackers import Tracker, make_tracker
from uavcine.vision.tracking import failure_mask, iou, roi_radius_px

__all__ = [
    "CALIBRATION_BORDERS_PX",
    "CALIBRATION_COVERAGES",
    "CALIBRATION_RATIOS",
    "DIRECTIONS",
    "Direction",
    "JumpSpan",
    "JumpTrials",
    "box_centre_shift",
    "jump_trials",
]

BoolArray = NDArray[np.bool_]
Direction = Literal["random", "border"]
#: The jump directions (module notes).
DIRECTIONS: tuple[Direction, ...] = ("random", "border")

#: Coverages of the calibration: ROI radius 18, 36, 54, 81, 121.5 and 153 px at 640x360, from
#: wide shots to the protocol's LS (0.3), MCU (0.675) and CU (0.85).
CALIBRATION_COVERAGES: tuple[float, ...] = (0.1, 0.2, 0.3, 0.45, 0.675, 0.85)
#: Distances [px at 360 lines] of the ROI centre to the nearest border for the border trials,
#: from the centred ROI's 180 down to a ROI that nearly touches the border (each coverage runs
#: those its ROI fits in: b >= r + 1).
CALIBRATION_BORDERS_PX: tuple[float, ...] = (180.0, 150.0, 115.0, 85.0, 60.0, 40.0, 24.0)
#: Nominal jump ratios rho = jump / ROI radius, 0.25 to 8 (MedianFlow reaches beyond 6; the
#: larger jumps fit in the frame only for the smaller ROIs and are skipped for the others).
CALIBRATION_RATIOS: tuple[float, ...] = tuple(round(0.25 * k, 2) for k in range(1, 33))


@dataclass(frozen=True, slots=True)
class JumpSpan:
    """Jumps spread over what each trial's geometry allows, instead of a grid of ratios.

    Each (coverage, border) cell gets ``trials`` jumps (times ``repeats``), the k-th drawn
    uniformly in the k-th of ``trials`` equal strata of [low, min(high, the largest jump the
    trial's ROI position and direction allow)] ROI radii: every trial is run and the cells of
    large ROIs, where only short jumps fit, are as well sampled as the others.

    Attributes
    ----------
    low, high : float
        Range of the jump ratio rho (0 < low < high).
    trials : int
        Strata per cell (>= 1).
    """

    low: float = 0.25
    high: float = 8.0
    trials: int = 24

    def __post_init__(self) -> None:
        if not 0 < self.low < self.high or self.trials < 1:
            raise ValueError(f"a JumpSpan needs 0 < low < high and trials >= 1: {self!r}")


#: The trials' camera-to-target distance [m]: the protocol's.
_DISTANCE_M: float = default("distance")
_ALTITUDES_M = (10.0, 20.0, 30.0)
_SPEED_M_S = (4.0, 10.0)
#: The four borders as (image axis, outward sign): left, right, top, bottom.
_SIDES: tuple[tuple[int, float], ...] = ((0, -1.0), (0, 1.0), (1, -1.0), (1, 1.0))


@dataclass(frozen=True, slots=True, eq=False)
class JumpTrials:
    """The outcomes of :func:`jump_trials`, arrays of shape (n,) over the trials run.

    Attributes
    ----------
    tracker : str
        Tracker name.
    coverage : ndarray
        Coverage of the trial's shot.
    nominal_ratio : ndarray
        The jump asked for, in ROI radii.
    ratio : ndarray
        The jump measured on the true ROIs, in ROI radii (the estimator's input).
    roi_radius_px : ndarray
        ROI radius before the jump [px of the render].
    failed : ndarray of bool
        Tracker failure on the jump frame.
    iou : ndarray
        IoU of the tracked box with the true one on the jump frame (NaN if OpenCV returned none).
    valid : ndarray of bool
        The tracker held the target through the warm-up (invalid trials are not fitted).
    border_px : ndarray
        Nominal distance of the ROI centre to the nearest border [px of the render]; NaN for a
        centred ROI.
    measured_border_px : ndarray
        The same, measured on the true ROI before the jump [px].
    jumped_border_px : ndarray
        Signed distance of the jumped true ROI's centre to the nearest border [px] (negative:
        outside the frame).
    direction : ndarray of str
        ``"random"`` or ``"border"`` (module notes).
    image_height_px : int
        Height of the renders [px].
    """

    tracker: str
    coverage: FloatArray
    nominal_ratio: FloatArray
    ratio: FloatArray
    roi_radius_px: FloatArray
    failed: BoolArray
    iou: FloatArray
    valid: BoolArray
    border_px: FloatArray
    measured_border_px: FloatArray
    jumped_border_px: FloatArray
    direction: NDArray[np.str_]
    image_height_px: int = 360

    @property
    def jump_px(self) -> FloatArray:
        """The measured jump [px of the render], shape (n,)."""
        out: FloatArray = self.ratio * self.roi_radius_px
        return out

    def select(
        self,
        coverage: float | None = None,
        *,
        border: float | Literal["any"] | None = "any",
        direction: Direction | None = None,
    ) -> tuple[FloatArray, BoolArray]:
        """(ratio, failed) of the valid trials, optionally of one coverage, one nominal border
        distance (``None``: the centred ROIs) and one direction."""
        keep = self.mask(coverage, border=border, direction=direction)
        return self.ratio[keep], self.failed[keep]

    def mask(
        self,
        coverage: float | None = None,
        *,
        border: float | Literal["any"] | None = "any",
        direction: Direction | None = None,
    ) -> BoolArray:
        """The valid trials of :meth:`select`, bool (n,)."""
        keep = self.valid.copy()
        if coverage is not None:
            keep &= np.isclose(self.coverage, coverage)
        if border is None:
            keep &= np.isnan(self.border_px)
        elif border != "any":
            keep &= np.isclose(self.border_px, float(border))
        if direction is not None:
            keep &= self.direction == direction
        return keep

    @staticmethod
    def concatenate(parts: Sequence[JumpTrials]) -> JumpTrials:
        """One set of trials from several runs of the same tracker and render height."""
        if not parts or len({(p.tracker, p.image_height_px) for p in parts}) != 1:
            raise ValueError("concatenate needs runs of one tracker and one render height")

        arrays = {k: np.concatenate([getattr(p, k) for p in parts]) for k in _ARRAYS}
        return JumpTrials(parts[0].tracker, image_height_px=parts[0].image_height_px, **arrays)


_ARRAYS = ("coverage", "nominal_ratio", "ratio", "roi_radius_px", "failed", "iou", "valid",
           "border_px", "measured_border_px", "jumped_border_px", "direction")  # fmt: skip


def _rot_z(psi: float) -> FloatArray:
    """WCS from TCS for a heading psi: the transpose of tcs_from_wcs_rotation."""
    out: FloatArray = tcs_from_wcs_rotation(np.float64(psi)).T
    return out


def box_centre_shift(offset_px: FloatArray, f_px: float, depth: float, radius: float) -> FloatArray:
    """Camera-frame (X, Y) [m] that puts the centre of a sphere's silhouette box ``offset_px``
    (shape (2,), [px]) from the principal point, for a sphere of ``radius`` [m] at ``depth`` Z [m]:
    X = du (Z^2 - R^2) / (f_px Z) (module notes; the camera moves by -X, -Y in its image plane).

    >>> box_centre_shift(np.array([100.0, 0.0]), 1000.0, 30.0, 1.0).round(6).tolist()
    [2.996667, 0.0]
    """
    out: FloatArray = np.asarray(offset_px, np.float64) * (depth**2 - radius**2) / (f_px * depth)
    return out


def jump_trials(
    tracker: str,
    *,
    coverages: Sequence[float] = CALIBRATION_COVERAGES,
    ratios: Sequence[float] | JumpSpan = CALIBRATION_RATIOS,
    borders: Sequence[float | None] = (None,),
    direction: Direction = "random",
    repeats: int = 8,
    warmup: int = 2,
    jitter: float = 0.125,
    seed: int = 0,
    render_size: tuple[int, int] = (640, 360),
    camera: Camera = ZENMUSE_Z30,
    fps: float = default("fps"),
    target_radius: float = default("target_radius"),
    renderer: SceneRenderer | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> JumpTrials:
    """Run the one-frame jump experiment for one tracker (module notes).

    Parameters
    ----------
    tracker : str
        Tracker name.
    coverages : sequence of float
        Shot coverages (ROI height / frame height).
    ratios : sequence of float, or JumpSpan
        Nominal jumps in ROI radii (> 0), or a :class:`JumpSpan` (jumps spread over what each
        trial allows; ``jitter`` is then unused).
    borders : sequence of float or None
        Distances of the ROI centre to the nearest border before the jump [px of the render],
        ``None`` for a centred ROI (module notes).
    direction : {"random", "border"}
        Jump direction (module notes).
    repeats : int
        Trials per (coverage, border, ratio).
    warmup : int
        Frames tracked before the jump (>= 0).
    jitter : float
        Each trial's jump is the nominal ratio plus a uniform draw in [-jitter, jitter] (kept
        > 0): the union of the trials covers the range, so the curve's crossing is resolved
        finer than the grid (default half the step of :data:`CALIBRATION_RATIOS`).
    seed : int
        Seed of the scenes (the same for every tracker).
    render_size : (int, int)
        (W, H) of the renders [px].
    camera : Camera
        The sensor the render downscales.
    fps : float
        Frame rate [Hz] (how far the target rides between frames).
    target_radius : float
        R_t [m].
    renderer : SceneRenderer, optional
        Reuse a renderer (default: a new one for ``camera`` and ``render_size``).
    progress : callable, optional
        ``progress(done, total)`` after each (coverage, border, ratio).

    Returns
    -------
    JumpTrials
        Trials that cannot be run (the ROI does not fit at the border distance; no random
        direction keeps the jumped ROI in the frame; a border jump takes it wholly out) are not
        in the arrays.
    """
    span = ratios if isinstance(ratios, JumpSpan) else None
    grid = [] if isinstance(ratios, JumpSpan) else [float(r) for r in ratios]
    if span is None and not 0 <= jitter < min(grid, default=1.0):
        raise ValueError(f"'jitter' must be >= 0 and below the smallest ratio: {jitter!r}")
    if repeats < 1 or warmup < 0:
        raise ValueError(f"'repeats' must be >= 1 and 'warmup' >= 0: {repeats!r}, {warmup!r}")
    if any(not r > 0 for r in grid) or any(not 0 < c < 1 for c in coverages):
        raise ValueError("'ratios' must be > 0 and 'coverages' in (0, 1)")
    if direction not in DIRECTIONS:
        raise ValueError(f"'direction' must be one of {', '.join(DIRECTIONS)}: {direction!r}")
    rend = renderer if renderer is not None else Renderer(camera, render_size)
    w_px, h_px = rend.output_size_px
    if any(b is not None and not 0 < b <= h_px / 2 for b in borders):
        raise ValueError(f"'borders' must be None or in (0, H/2 = {h_px / 2:g}] px: {borders!r}")
    trk = make_tracker(tracker)
    radius = float(target_radius)
    rows: list[tuple[float, float, float, float, bool, float, bool, float, float, float]] = []
    steps = range(span.trials) if span is not None else range(len(grid))
    total, done = len(coverages) * len(borders) * len(steps), 0
    kd = DIRECTIONS.index(direction)
    for ic, cov in enumerate(coverages):
        f = float(focal_length_for_coverage(cov, _DISTANCE_M, radius, camera=camera, exact=True))
        setup = _Setup(trk, rend, f, rend.intrinsics(f), warmup, fps, radius, (w_px, h_px))
        for ib, border in enumerate(borders):
            for ir in steps:
                for rep in range(repeats):
                    key = [seed, ic, ir, rep] if border is None else [seed, ic, ir, rep, 1 + ib, kd]
                    rng = np.random.default_rng(np.random.SeedSequence(key))
                    if span is None:
                        jump: float | tuple[float, float, float] = grid[ir] + float(
                            rng.uniform(-jitter, jitter)
                        )
                    else:  # the stratum's fraction of the range the trial allows
                        u = (ir + float(rng.uniform())) / span.trials
                        jump = (u, span.low, span.high)
                    row = _one_trial(setup, rng, jump, border, direction)
                    if row is not None:
                        b = math.nan if border is None else float(border)
                        nominal = grid[ir] if span is None else row[6]
                        rows.append((cov, nominal, *row[:5], b, row[5], row[7]))
                done += 1
                if progress is not None:
                    progress(done, total)
    a = np.array([(*r[:4], r[5], *r[7:]) for r in rows], dtype=np.float64).reshape(-1, 8)
    return JumpTrials(
        tracker=trk.name,
        coverage=a[:, 0],
        nominal_ratio=a[:, 1],
        ratio=a[:, 2],
        roi_radius_px=a[:, 3],
        failed=np.array([r[4] for r in rows], dtype=bool),
        iou=a[:, 4],
        valid=np.array([r[6] for r in rows], dtype=bool),
        border_px=a[:, 5],
        measured_border_px=a[:, 6],
        jumped_border_px=a[:, 7],
        direction=np.full(len(rows), direction),
        image_height_px=int(h_px),
    )


@dataclass(frozen=True, slots=True)
class _Setup:
    """What every trial of one coverage shares."""

    trk: Tracker
    rend: SceneRenderer
    f: float
    k: FloatArray
    warmup: int
    fps: float
    radius: float
    size: tuple[int, int]


def _box(c: FloatArray, setup: _Setup) -> FloatArray:
    """The silhouette's box (x0, y0, x1, y1) in box coordinates (the image is [0, W] x [0, H])
    for the sphere at camera coordinates c (3,)."""
    k = setup.k
    (u0, u1, v0, v1), _ = silhouette_bounds(c, setup.radius, k[0, 0], k[1, 1], k[0, 2], k[1, 2])
    return np.array([float(u0), float(v0), float(u1), float(v1)]) + 0.5


def _one_trial(
    setup: _Setup,
    rng: np.random.Generator,
    jump: float | tuple[float, float, float],
    border: float | None,
    direction: Direction,
) -> tuple[float, float, bool, float, bool, float, float, float] | None:
    """One trial: (measured ratio, ROI radius [px], failed, IoU, valid, measured border distance
    [px], nominal ratio, jumped centre's signed border distance [px]), or None if it cannot be
    run (``jump_trials``' Returns). ``jump`` is the nominal ratio, or (u, low, high) of a
    :class:`JumpSpan` stratum."""
    w_px, h_px = setup.size
    size = np.array([w_px, h_px], dtype=np.float64)
    psi = float(rng.uniform(-math.pi, math.pi))
    speed = float(rng.uniform(*_SPEED_M_S))
    altitude = float(rng.choice(_ALTITUDES_M))
    azimuth = float(rng.uniform(-math.pi, math.pi))
    # On the ground: the sphere's centre R_t above it, the 3D subject's reference point its
    # half height (the renderer's ground_below).
    start = np.array(
        [rng.uniform(0.0, 2000.0), rng.uniform(0.0, 2000.0), setup.rend.ground_below(setup.radius)]
    )
    horizontal = math.sqrt(max(_DISTANCE_M**2 - altitude**2, 0.0))
    x_tcs = np.array([horizontal * math.cos(azimuth), horizontal * math.sin(azimuth), altitude])
    wcs_from_tcs = _rot_z(psi)
    offset = wcs_from_tcs @ x_tcs
    heading = wcs_from_tcs @ np.array([1.0, 0.0, 0.0])
    body = tcs_from_wcs_rotation(np.float64(psi))
    theta = float(rng.uniform(0.0, 2 * math.pi))  # replaced below if it leaves the frame
    candidates = rng.uniform(0.0, 2 * math.pi, 64)
    # Drawn after the original experiment's draws, so that its centred trials are reproduced.
    side = int(rng.integers(4))
    axis, sign = _SIDES[side] if border is not None else _SIDES[2 + side % 2]
    depth = float(np.linalg.norm(offset))
    f_px = float(setup.k[0, 0])

    # Where the ROI sits before the jump: box-centre offset from the principal point [px].
    place = np.zeros(2)
    if border is not None:
        place[axis] = sign * (size[axis] / 2 - border)
    before_box = _box(np.array([*box_centre_shift(place, f_px, depth, setup.radius), depth]), setup)
    if (before_box[:2] < 1).any() or (before_box[2:] > size - 1).any():
        return None  # the ROI does not fit at that border distance
    half = (before_box[2:] - before_box[:2]) / 2
    r0 = float(half.max())
    centre = (before_box[:2] + before_box[2:]) / 2
    if direction == "random":
        angles = np.concatenate([[theta], candidates])
        unit = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        # The longest jump along each direction that keeps the whole ROI 1 px inside the frame.
        along = np.abs(unit)
        free = np.where(unit > 0, size - 1 - half - centre, centre - half - 1)
        room = np.where(along > 0, free / np.where(along > 0, along, 1.0), np.inf)
        reach = room.min(axis=1)
    else:
        unit = np.zeros((1, 2))
        unit[0, axis] = sign
        # Beyond this the jumped ROI is wholly out of the frame.
        edge = (
            centre[axis] + half[axis] - 1
            if sign < 0
            else size[axis] - 1 - centre[axis] + half[axis]
        )
        reach = np.array([edge * (1 - 1e-9)])
    if isinstance(jump, tuple):
        u, low, high = jump
        top = min(high, float(reach.max()) / r0)
        if top <= low:
            return None
        rho = low + u * (top - low)
    else:
        rho = jump
    d = rho * r0
    fits = reach >= d
    if not fits.any():
        return None
    step = d * unit[int(np.argmax(fits))]

    def view(j: int, image_offset: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        target = start + heading * speed * j / setup.fps
        cam = target + offset
        rot = cam_from_wcs(cam, target, psi)
        xy = box_centre_shift(image_offset, f_px, depth, setup.radius)
        # The image moves by +offset when the camera moves by -X r1 - Y r2.
        return cam - xy[0] * rot[0] - xy[1] * rot[1], rot, target

    rend, radius = setup.rend, setup.radius
    frames = []
    for j in range(setup.warmup + 1):
        cam, rot, target = view(j, place)
        frames.append(rend.render(cam, rot, setup.f, target, radius, target_body_from_wcs=body))
    cam, rot, target = view(setup.warmup + 1, place + step)
    jumped = rend.render(cam, rot, setup.f, target, radius, target_body_from_wcs=body)
    before = frames[-1]
    r = float(roi_radius_px(before.roi_clipped))
    c_before = before.roi[:2] + before.roi[2:] / 2
    b_measured = float(min(c_before[0], w_px - c_before[0], c_before[1], h_px - c_before[1]))
    c_jumped = jumped.roi[:2] + jumped.roi[2:] / 2
    b_jumped = float(min(c_jumped[0], w_px - c_jumped[0], c_jumped[1], h_px - c_jumped[1]))
    measured = float(np.hypot(*(c_jumped - c_before))) / r if jumped.visible else math.nan

    trk = setup.trk
    trk.init(frames[0].image, frames[0].roi_clipped)
    valid = True
    for fr in frames[1:]:
        ok_flag, box = trk.update(fr.image)
        if failure_mask(np.asarray(box), fr.roi_clipped, ok_flag):
            valid = False
            break
    if not valid or not math.isfinite(measured) or measured <= 0:
        kept = measured if math.isfinite(measured) else rho
        return (kept, r, False, math.nan, False, b_measured, rho, b_jumped)
    truth = jumped.roi_clipped
    ok_flag, box = trk.update(jumped.image)
    b = np.asarray(box, dtype=np.float64)
    failed = bool(failure_mask(b, truth, ok_flag))
    overlap = float(iou(b, truth)) if np.isfinite(b).all() else math.nan
    return (measured, r, failed, overlap, True, b_measured, rho, b_jumped)

"""The one-frame jump experiment: how far can the target's image jump before a tracker loses it?

A trial renders a short clip (:class:`uavcine.vision.Renderer`, 640x360 by default) of the sphere
riding straight across the textured ground at 4-10 m/s, filmed from 30 m (altitude 10, 20 or
30 m, any azimuth about the target: LTS-, CHASE-, ORBIT- and VTS-like views) with the focal length
of a given coverage. The camera follows the target exactly, so the target stays centred while the
ground streams past, as in the protocol. The tracker is initialised on frame 0 from the true ROI
and tracks ``warmup`` frames; then, on the jump frame, the camera is displaced perpendicular to
its optical axis so that the target's image jumps by rho r in a random direction. That is how the
protocol's errors move the image (a prediction error or the UAV's own error displaces the camera,
so the ground jumps with the target), and the direction is drawn among those that keep the whole
ROI inside the frame: the frame border is the border factor k's business, not w's. The jump
frame's failure (:func:`uavcine.vision.failure_mask`: lost flag, IoU < 0.3, centre error > r)
is the outcome. The measured ratio (true ROI centre displacement over the previous frame's ROI
radius, half its larger side) is used, not the nominal one. Trials whose tracker already failed
during the warm-up are left out (and counted). Each trial's scene comes from
``SeedSequence([seed, coverage index, ratio index, repeat])``: every tracker sees the same trials.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from uavcine.loop.params import default
from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.geometry import cam_from_wcs, tcs_from_wcs_rotation
from uavcine.model.shots import focal_length_for_coverage
from uavcine.util.validation import FloatArray
from uavcine.vision.render import Renderer, render_pixel_size
from uavcine.vision.trackers import Tracker, make_tracker
from uavcine.vision.tracking import centre_error_px, failure_mask, iou, roi_radius_px

__all__ = ["CALIBRATION_COVERAGES", "CALIBRATION_RATIOS", "JumpTrials", "jump_trials"]

BoolArray = NDArray[np.bool_]

#: Coverages of the calibration (ROI radius 18, 36, 54 px at 640x360): small enough that jumps of
#: several radii fit in the frame.
CALIBRATION_COVERAGES: tuple[float, ...] = (0.1, 0.2, 0.3)
#: Nominal jump ratios rho = jump / ROI radius, 0.25 to 8 (MedianFlow reaches beyond 6; the
#: larger jumps fit in the frame only for the smaller ROIs and are skipped for the others).
CALIBRATION_RATIOS: tuple[float, ...] = tuple(round(0.25 * k, 2) for k in range(1, 33))


#: The trials' camera-to-target distance [m]: the protocol's.
_DISTANCE_M: float = default("distance")
_ALTITUDES_M = (10.0, 20.0, 30.0)
_SPEED_M_S = (4.0, 10.0)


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
    """

    tracker: str
    coverage: FloatArray
    nominal_ratio: FloatArray
    ratio: FloatArray
    roi_radius_px: FloatArray
    failed: BoolArray
    iou: FloatArray
    valid: BoolArray

    def select(self, coverage: float | None = None) -> tuple[FloatArray, BoolArray]:
        """(ratio, failed) of the valid trials, optionally of one coverage."""
        keep = self.valid.copy()
        if coverage is not None:
            keep &= np.isclose(self.coverage, coverage)
        return self.ratio[keep], self.failed[keep]


def _rot_z(psi: float) -> FloatArray:
    """WCS from TCS for a heading psi: the transpose of tcs_from_wcs_rotation."""
    out: FloatArray = tcs_from_wcs_rotation(np.float64(psi)).T
    return out


def jump_trials(
    tracker: str,
    *,
    coverages: Sequence[float] = CALIBRATION_COVERAGES,
    ratios: Sequence[float] = CALIBRATION_RATIOS,
    repeats: int = 8,
    warmup: int = 2,
    jitter: float = 0.125,
    seed: int = 0,
    render_size: tuple[int, int] = (640, 360),
    camera: Camera = ZENMUSE_Z30,
    fps: float = default("fps"),
    target_radius: float = default("target_radius"),
    renderer: Renderer | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> JumpTrials:
    """Run the one-frame jump experiment for one tracker (module notes).

    Parameters
    ----------
    tracker : str
        Tracker name.
    coverages : sequence of float
        Shot coverages (ROI height / frame height).
    ratios : sequence of float
        Nominal jumps in ROI radii (> 0).
    repeats : int
        Trials per (coverage, ratio).
    warmup : int
        Frames tracked with the target centred before the jump (>= 0).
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
    renderer : Renderer, optional
        Reuse a renderer (default: a new one for ``camera`` and ``render_size``).
    progress : callable, optional
        ``progress(done, total)`` after each (coverage, ratio).

    Returns
    -------
    JumpTrials
        Trials whose nominal jump cannot keep the ROI inside the frame in any direction are not
        run (not in the arrays).
    """
    if not 0 <= jitter < min(ratios, default=1.0):
        raise ValueError(f"'jitter' must be >= 0 and below the smallest ratio: {jitter!r}")
    if repeats < 1 or warmup < 0:
        raise ValueError(f"'repeats' must be >= 1 and 'warmup' >= 0: {repeats!r}, {warmup!r}")
    if any(not r > 0 for r in ratios) or any(not 0 < c < 1 for c in coverages):
        raise ValueError("'ratios' must be > 0 and 'coverages' in (0, 1)")
    trk = make_tracker(tracker)
    rend = renderer if renderer is not None else Renderer(camera, render_size)
    w_px, h_px = rend.output_size_px
    sx, _ = render_pixel_size(camera.pixel_size, camera.image_size_px, rend.output_size_px)
    radius = float(target_radius)
    rows: list[tuple[float, float, float, float, bool, float, bool]] = []
    total, done = len(coverages) * len(ratios), 0
    for ic, cov in enumerate(coverages):
        f = float(focal_length_for_coverage(cov, _DISTANCE_M, radius, camera=camera, exact=True))
        f_px = f / sx
        for ir, rho in enumerate(ratios):
            for rep in range(repeats):
                rng = np.random.default_rng(np.random.SeedSequence([seed, ic, ir, rep]))
                jumped = float(rho) + float(rng.uniform(-jitter, jitter))
                row = _one_trial(trk, rend, rng, f, f_px, jumped, warmup, fps, radius, (w_px, h_px))
                if row is not None:
                    rows.append((cov, rho, *row))
            done += 1
            if progress is not None:
                progress(done, total)
    a = np.array([(*r[:4], r[5]) for r in rows], dtype=np.float64).reshape(-1, 5)
    return JumpTrials(
        tracker=trk.name,
        coverage=a[:, 0],
        nominal_ratio=a[:, 1],
        ratio=a[:, 2],
        roi_radius_px=a[:, 3],
        failed=np.array([r[4] for r in rows], dtype=bool),
        iou=a[:, 4],
        valid=np.array([r[6] for r in rows], dtype=bool),
    )


def _one_trial(
    trk: Tracker,
    rend: Renderer,
    rng: np.random.Generator,
    f: float,
    f_px: float,
    rho: float,
    warmup: int,
    fps: float,
    radius: float,
    size: tuple[int, int],
) -> tuple[float, float, bool, float, bool] | None:
    """One trial: (measured ratio, ROI radius [px], failed, IoU, valid), or None if no direction
    keeps the jumped ROI in the frame."""
    w_px, h_px = size
    psi = float(rng.uniform(-math.pi, math.pi))
    speed = float(rng.uniform(*_SPEED_M_S))
    altitude = float(rng.choice(_ALTITUDES_M))
    azimuth = float(rng.uniform(-math.pi, math.pi))
    start = np.array([rng.uniform(0.0, 2000.0), rng.uniform(0.0, 2000.0), radius])
    horizontal = math.sqrt(max(_DISTANCE_M**2 - altitude**2, 0.0))
    x_tcs = np.array([horizontal * math.cos(azimuth), horizontal * math.sin(azimuth), altitude])
    wcs_from_tcs = _rot_z(psi)
    offset = wcs_from_tcs @ x_tcs
    direction = wcs_from_tcs @ np.array([1.0, 0.0, 0.0])
    body = tcs_from_wcs_rotation(np.float64(psi))
    theta = float(rng.uniform(0.0, 2 * math.pi))  # replaced below if it leaves the frame
    candidates = rng.uniform(0.0, 2 * math.pi, 64)

    def view(j: int, shift: FloatArray | None = None) -> tuple[FloatArray, FloatArray, FloatArray]:
        target = start + direction * speed * j / fps
        cam = target + offset
        rot = cam_from_wcs(cam, target, psi)
        if shift is not None:
            cam = cam + shift
        return cam, rot, target

    n_frames = warmup + 2
    frames = []
    for j in range(n_frames - 1):
        cam, rot, target = view(j)
        frames.append(rend.render(cam, rot, f, target, radius, target_body_from_wcs=body))
    before = frames[-1].roi_clipped
    r = float(roi_radius_px(before))
    d = rho * r
    cx, cy = before[0] + before[2] / 2, before[1] + before[3] / 2
    hw, hh = before[2] / 2, before[3] / 2

    def fits(t: float) -> bool:
        u, v = cx + d * math.cos(t), cy + d * math.sin(t)
        return bool(u - hw >= 1 and u + hw <= w_px - 1 and v - hh >= 1 and v + hh <= h_px - 1)

    if not fits(theta):
        ok = [float(t) for t in candidates if fits(float(t))]
        if not ok:
            return None
        theta = ok[0]
    # Displace the camera in its image plane: the image moves the other way, by f_px a / depth.
    cam, rot, target = view(n_frames - 1)
    depth = float(rot[2] @ (target - cam))
    a = d * depth / f_px
    shift = -a * (math.cos(theta) * rot[0] + math.sin(theta) * rot[1])
    cam, rot, target = view(n_frames - 1, shift)
    jumped = rend.render(cam, rot, f, target, radius, target_body_from_wcs=body)
    frames.append(jumped)

    trk.init(frames[0].image, frames[0].roi_clipped)
    valid = True
    for fr in frames[1:-1]:
        ok_flag, box = trk.update(fr.image)
        if failure_mask(np.asarray(box), fr.roi_clipped, ok_flag):
            valid = False
            break
    truth = jumped.roi_clipped
    measured = float(centre_error_px(truth, before)) / r if jumped.visible else math.nan
    if not valid or not math.isfinite(measured) or measured <= 0:
        return (measured if math.isfinite(measured) else rho, r, False, math.nan, False)
    ok_flag, box = trk.update(jumped.image)
    b = np.asarray(box, dtype=np.float64)
    failed = bool(failure_mask(b, truth, ok_flag))
    overlap = float(iou(b, truth)) if np.isfinite(b).all() else math.nan
    return (measured, r, failed, overlap, True)

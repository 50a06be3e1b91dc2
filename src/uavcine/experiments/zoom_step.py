"""The zoom-step experiment: on a zoom step, does a tracker search about its box in pixels, or
about the box rescaled about the image centre?

Between frames t and t + 1 the focal length changes by s = f_{t+1} / f_t. A world-fixed target
whose silhouette box is centred at o_t [px from the principal point] in frame t is centred at
s o_t in frame t + 1 (the box centre of a sphere is f_px X Z / (Z^2 - R^2), linear in f;
:func:`uavcine.vision.intrinsics.silhouette_bounds`). Two hypotheses about the tracker:

* ``pixels``: it searches about o_t, where its box was (it is not told about the zoom); it must
  follow D = o_{t+1} - o_t;
* ``rescaled``: it searches about s o_t (the box rescaled about the centre, what the
  tracker-aware rule assumed until now); it must follow D = o_{t+1} - s o_t.

A trial renders frame t (:class:`uavcine.vision.Renderer`, the full 1920x1080 sensor, so pixels are
the sensor's) with the sphere far off centre (|o_t| 450-850 px) and small (ROI radius ~16-31 px),
initialises the tracker on the true ROI, updates it once on frame t itself (a warm-up that must
hold), then updates it on frame t + 1 in one of four conditions:

* ``static``: no zoom, the target does not move (both hypotheses: D = 0; the control that the
  trackers hold at these sizes);
* ``jump``: no zoom, the target's box jumps by (s - 1) o_t (both: |D| = |s - 1| |o_t|, the
  control that this jump is beyond the tracker's reach);
* ``world``: zoom by s, the target fixed in the world: ``pixels`` predicts |D| = |s - 1| |o_t|
  (a loss), ``rescaled`` D = 0 (held);
* ``pinned``: zoom by s, the target moved so that its box stays centred at o_t: ``pixels``
  predicts D = 0 (held), ``rescaled`` |D| = |1 - s| |o_t| (a loss).

The outcome is the tracker's failure on frame t + 1 (:func:`uavcine.vision.failure_mask`: lost
flag, IoU < 0.3 or centre error > r against the true ROI). The camera is static (only the focal
length changes), 30-50 m up, looking down at the ground 1.6 times farther than the target, which
floats 100-130 m from the camera in front of the textured ground (redrawn if it would sit below
2 m). Trial k of zoom factor index j draws its scene from ``SeedSequence([seed, j, k])``: every
tracker and every condition sees the same scenes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.geometry import look_at_rotation
from uavcine.util.validation import FloatArray
from uavcine.vision.intrinsics import silhouette_bounds
from uavcine.vision.render import RenderedFrame, Renderer
from uavcine.vision.trackers import make_tracker
from uavcine.vision.tracking import failure_mask

__all__ = ["CONDITIONS", "ZOOM_FACTORS", "ZoomStepSummary", "ZoomStepTrials", "zoom_step_trials"]

BoolArray = NDArray[np.bool_]

#: The frame t + 1 conditions (module notes).
CONDITIONS: tuple[str, ...] = ("static", "jump", "centred", "world", "pinned")
#: Zoom factors s = f_{t+1} / f_t: in and out by 15 % and 30 %.
ZOOM_FACTORS: tuple[float, ...] = (1.3, 1.15, 1 / 1.15, 1 / 1.3)

_TARGET_RADIUS_M = 1.0


@dataclass(frozen=True, slots=True, eq=False)
class ZoomStepSummary:
    """Failures per (tracker, zoom factor, condition): ``failures`` of ``trials`` valid trials,
    the median |D| [px] each hypothesis predicts for them, and the median distance of the
    tracker's box on frame t + 1 from o_t and from s o_t [px] (NaN boxes left out)."""

    tracker: str
    zoom: float
    condition: str
    trials: int
    failures: int
    median_d_pixels_px: float
    median_d_rescaled_px: float
    median_box_from_pixels_px: float
    median_box_from_rescaled_px: float


@dataclass(frozen=True, slots=True, eq=False)
class ZoomStepTrials:
    """The outcomes of :func:`zoom_step_trials`, arrays of shape (n,) over the trials run.

    Attributes
    ----------
    tracker, condition : ndarray of str
    zoom : ndarray
        s = f_{t+1} / f_t.
    offset_px : ndarray
        |o_t|, the true box centre's distance from the principal point at t [px].
    roi_radius_px : ndarray
        ROI radius at t (half its larger side) [px].
    d_pixels_px, d_rescaled_px : ndarray
        |o_{t+1} - o_t| and |o_{t+1} - s o_t| [px] on the true box centres: the displacement
        under each hypothesis.
    box_from_pixels_px, box_from_rescaled_px : ndarray
        Distance of the tracker's box centre on frame t + 1 from o_t and from s o_t [px]: where
        it searched (NaN when the tracker reported a loss).
    failed, valid : ndarray of bool
        Failure on frame t + 1; the tracker held through the warm-up (invalid trials are not
        counted).
    """

    tracker: NDArray[np.str_]
    condition: NDArray[np.str_]
    zoom: FloatArray
    offset_px: FloatArray
    roi_radius_px: FloatArray
    d_pixels_px: FloatArray
    d_rescaled_px: FloatArray
    box_from_pixels_px: FloatArray
    box_from_rescaled_px: FloatArray
    failed: BoolArray
    valid: BoolArray

    def summary(self) -> list[ZoomStepSummary]:
        """One row per (tracker, zoom, condition), in the order run."""
        rows = []
        keys = zip(self.tracker.tolist(), self.zoom.tolist(), self.condition.tolist(), strict=True)
        for name, s, cond in dict.fromkeys(keys):
            m = (self.tracker == name) & (self.zoom == s) & (self.condition == cond) & self.valid
            medians = [
                float(np.nanmedian(v[m])) if np.isfinite(v[m]).any() else math.nan
                for v in (
                    self.d_pixels_px,
                    self.d_rescaled_px,
                    self.box_from_pixels_px,
                    self.box_from_rescaled_px,
                )
            ]
            rows.append(
                ZoomStepSummary(name, s, cond, int(m.sum()), int(self.failed[m].sum()), *medians)
            )
        return rows


@dataclass(frozen=True, slots=True)
class _Scene:
    camera: FloatArray  # (3,) WCS [m]
    rot: FloatArray  # (3, 3) cam_from_wcs
    target_cam: FloatArray  # (3,) the target at t in camera coordinates [m]
    focal: float  # f_t [m]


def _scene(rng: np.random.Generator, renderer: Renderer, zoom: float) -> _Scene:
    """A static camera looking down at the ground, the target floating far off centre."""
    w = renderer.output_size_px[0]
    while True:
        az = rng.uniform(-math.pi, math.pi)
        alt = rng.uniform(30.0, 50.0)
        depth = rng.uniform(100.0, 130.0)
        focal = rng.uniform(6e-3, 9e-3)
        k = renderer.intrinsics(focal)
        fx, fy = k[0, 0], k[1, 1]
        # |o_t| 450-850 px, mostly horizontal; s o_t and o_t / s stay well inside the frame.
        reach = min(850.0, (w / 2 - 80) / max(zoom, 1.0))
        ou = rng.uniform(450.0, reach) * rng.choice((-1.0, 1.0))
        ov = rng.uniform(-150.0, 150.0)
        camera = np.array([0.0, 0.0, alt])
        ground = np.hypot(1.6 * depth, 0.0)
        look = np.array([ground * math.cos(az), ground * math.sin(az), -alt])
        rot = look_at_rotation(look)
        denom = (depth * depth - _TARGET_RADIUS_M**2) / depth
        target_cam = np.array([ou * denom / fx, ov * denom / fy, depth])
        world = camera + rot.T @ target_cam
        if world[2] > 2.0:
            return _Scene(camera, rot, target_cam, focal)


def _frames(scene: _Scene, zoom: float, condition: str) -> tuple[FloatArray, FloatArray, float]:
    """The target in camera coordinates at t and at t + 1, and the focal length at t + 1."""
    c = scene.target_cam
    if condition == "static":
        return c, c, scene.focal
    if condition == "jump":  # the box moves by (s - 1) o_t at the same focal length
        return c, np.array([c[0] * zoom, c[1] * zoom, c[2]]), scene.focal
    if condition == "world":
        return c, c, scene.focal * zoom
    if condition == "centred":  # on the optical axis: both hypotheses say D = 0
        axis = np.array([0.0, 0.0, c[2]])
        return axis, axis, scene.focal * zoom
    # pinned: X / s at the same depth keeps the box centre f_px X Z / (Z^2 - R^2) in place.
    return c, np.array([c[0] / zoom, c[1] / zoom, c[2]]), scene.focal * zoom


def zoom_step_trials(
    trackers: Sequence[str] = ("kcf", "csrt", "mosse", "mil", "medianflow"),
    *,
    trials: int = 12,
    zooms: Sequence[float] = ZOOM_FACTORS,
    seed: int = 0,
    camera: Camera = ZENMUSE_Z30,
    output_size_px: tuple[int, int] = (1920, 1080),
) -> ZoomStepTrials:
    """Run the zoom-step trials (module notes): ``trials`` scenes per zoom factor, each seen by
    every tracker in every condition. Returns arrays of len(trackers) x len(zooms) x ``trials``
    x 4 trials."""
    renderer = Renderer(camera, output_size_px, seed=seed)
    cols: dict[str, list[object]] = {k: [] for k in ZoomStepTrials.__dataclass_fields__}
    for j, s in enumerate(zooms):
        for k in range(trials):
            rng = np.random.default_rng(np.random.SeedSequence([seed, j, k]))
            scene = _scene(rng, renderer, s)
            for cond in CONDITIONS:
                c_t, c_next, f_next = _frames(scene, s, cond)
                first, o_t = _render(renderer, scene, c_t, scene.focal)
                nxt, o_next = _render(renderer, scene, c_next, f_next)
                r_t = float(max(first.roi[2], first.roi[3]) / 2)
                s_eff = f_next / scene.focal
                for name in trackers:
                    out = _track(name, first.image, first.roi_clipped, nxt.image, nxt.roi_clipped)
                    box_centre = (
                        out.box[:2]
                        + out.box[2:] / 2
                        - np.array(renderer.intrinsics(f_next)[:2, 2])
                        - 0.5
                    )
                    cols["tracker"].append(name)
                    cols["condition"].append(cond)
                    cols["zoom"].append(s)
                    cols["offset_px"].append(float(np.hypot(*o_t)))
                    cols["roi_radius_px"].append(r_t)
                    cols["d_pixels_px"].append(float(np.hypot(*(o_next - o_t))))
                    cols["d_rescaled_px"].append(float(np.hypot(*(o_next - s_eff * o_t))))
                    cols["box_from_pixels_px"].append(float(np.hypot(*(box_centre - o_t))))
                    cols["box_from_rescaled_px"].append(
                        float(np.hypot(*(box_centre - s_eff * o_t)))
                    )
                    cols["failed"].append(out.failed)
                    cols["valid"].append(out.valid)
    return ZoomStepTrials(
        **{
            key: np.array(v, dtype=str if key in ("tracker", "condition") else None)
            for key, v in cols.items()
        }
    )


class _Outcome(NamedTuple):
    box: FloatArray  # (4,) the box on frame t + 1 (NaN if the tracker reported a loss) [px]
    failed: bool
    valid: bool


def _track(
    name: str,
    first: NDArray[np.uint8],
    roi: FloatArray,
    nxt: NDArray[np.uint8],
    roi_next: FloatArray,
) -> _Outcome:
    """Init on frame t, a warm-up update on frame t itself, then frame t + 1."""
    tracker = make_tracker(name)
    try:
        tracker.init(first, roi)
        ok0, box0 = tracker.update(first)
        valid = not bool(failure_mask(np.array(box0), roi, ok0))
        ok1, box1 = tracker.update(nxt)
    except ValueError:  # a box OpenCV refuses: not a trial
        return _Outcome(np.full(4, np.nan), True, False)
    box = np.array(box1, dtype=float)
    failed = bool(failure_mask(box, roi_next, ok1))
    # A tracker that reports a loss returns a stale or empty box: no search position.
    return _Outcome(box if ok1 else np.full(4, np.nan), failed, valid)


def _render(
    renderer: Renderer, scene: _Scene, c: FloatArray, focal: float
) -> tuple[RenderedFrame, FloatArray]:
    """The frame with the target at camera coordinates ``c``, and its true box centre [px from
    the principal point]."""
    frame = renderer.render(
        scene.camera, scene.rot, focal, scene.camera + scene.rot.T @ c, _TARGET_RADIUS_M
    )
    k = renderer.intrinsics(focal)
    (u0, u1, v0, v1), _ = silhouette_bounds(c, _TARGET_RADIUS_M, k[0, 0], k[1, 1], 0.0, 0.0)
    return frame, np.array([(float(u0) + float(u1)) / 2, (float(v0) + float(v1)) / 2])

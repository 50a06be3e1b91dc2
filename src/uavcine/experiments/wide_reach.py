"""The reach of large ROIs without the frame's censoring (issue 20, item 5).

At 640 x 360 the centred jump trials of a large ROI cannot jump far: a CU ROI (r = 153 px) has
320 - 153 = 167 px of room sideways and 27 px up or down, so the longest random jump that keeps
it in the frame is about 1.1 r and a tracker's reach beyond that is never measured (the cells
are "frame-limited", :data:`uavcine.experiments.reach_fit.FRAME_LIMITED`, and left out of the
fit; no cap is fitted, ``cap_px`` stays ``inf``).

Here the same trials run on a wider canvas with the same ROI in pixels: a camera with the Z30's
pixel pitch and more pixels (:func:`wide_camera`; at 1920 x 1080 the sensor is 3 x 3 the Z30's,
rendered 3:1 as the calibration renders the Z30 at 640 x 360), at the same focal length. The
target, the ground's texture per pixel and the jump in pixels are the calibration's; only the
frame is larger, so a jump of 5 r sideways stays inside it. The trials are the calibration's
centred series (:func:`uavcine.experiments.jump_trials.jump_trials`, random directions that keep
the ROI in the frame, jumps spread by :class:`~uavcine.experiments.jump_trials.JumpSpan` up to
:data:`~uavcine.experiments.calibration.CALIBRATION_SPANS`), and each cell's reach is the 50 %
crossing of :func:`uavcine.experiments.reach_fit.cell_crossings` with its bootstrap interval.
:func:`compare_canvases` runs both canvases, :func:`canvas_table` is docs/trackers.md's table.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from uavcine.experiments.calibration import CALIBRATION_SPANS
from uavcine.experiments.jump_trials import JumpSpan, JumpTrials, jump_trials
from uavcine.experiments.reach_fit import CellCrossing, cell_crossings
from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.tracker_models import CALIBRATION_HEIGHT_PX, tracker_model
from uavcine.vision.scenes import make_renderer
from uavcine.vision.trackers import make_tracker

__all__ = [
    "CALIBRATION_CANVAS",
    "WIDE_CANVAS",
    "CanvasReach",
    "canvas_table",
    "compare_canvases",
    "wide_camera",
]

#: The calibration's render (W, H) [px].
CALIBRATION_CANVAS: tuple[int, int] = (640, 360)
#: The wide canvas: 3 x 3 the calibration's frame (a CU ROI has 807 px of room sideways, 387 px
#: up and down: 5.3 r and 2.5 r).
WIDE_CANVAS: tuple[int, int] = (1920, 1080)


def wide_camera(canvas: tuple[int, int], base: Camera = ZENMUSE_Z30) -> Camera:
    """``base`` with more pixels of the same pitch, so that a ``canvas`` render of it has the
    pixels of the calibration's render of ``base`` (:data:`CALIBRATION_CANVAS`)."""
    w, h = canvas
    cw, ch = CALIBRATION_CANVAS
    if w * ch != h * cw or w < cw:
        raise ValueError(f"the canvas must be 16:9 and at least {cw}x{ch}: {w}x{h}")
    return replace(
        base,
        width_px=base.width_px * w // cw,
        height_px=base.height_px * h // ch,
        name=f"{base.name}, widened to {w}x{h} renders at its pitch",
    )


@dataclass(frozen=True, slots=True, eq=False)
class CanvasReach:
    """One tracker's centred reach at one coverage on the calibration's canvas and the wide
    one (lengths in pixels of the calibration's render)."""

    tracker: str
    coverage: float  # of the calibration's 360 lines
    narrow: CellCrossing
    wide: CellCrossing
    model_px: float  # the shipped preset's free reach at the ROI radius [px]
    trials: int  # valid trials per canvas (narrow, wide) summed

    def as_dict(self) -> dict[str, object]:
        return {
            "tracker": self.tracker,
            "coverage": self.coverage,
            "model_px": round(self.model_px, 2),
            "trials": self.trials,
            "narrow": self.narrow.as_dict(),
            "wide": self.wide.as_dict(),
        }


def _centred(trials: JumpTrials, coverage: float, n_boot: int, seed: int) -> CellCrossing:
    cells = [c for c in cell_crossings(trials, n_boot=n_boot, seed=seed) if c.centred]
    if not cells:
        raise ValueError(f"{trials.tracker}: no valid centred trial at coverage {coverage:g}")
    return replace(cells[0], coverage=coverage)


def compare_canvases(
    trackers: Sequence[str],
    *,
    coverages: Sequence[float] = (0.675, 0.85),
    trials: int = 16,
    seed: int = 0,
    n_boot: int = 200,
    canvas: tuple[int, int] = WIDE_CANVAS,
    progress: Callable[[str], None] | None = None,
) -> list[CanvasReach]:
    """The centred trials of each tracker at each coverage (of the calibration's 360 lines) on
    both canvases, ``trials`` jumps per cell (one per stratum of the jump range, as the
    calibration's ``repeats=1``; module notes)."""
    if trials < 1:
        raise ValueError(f"'trials' must be >= 1: {trials}")
    cam = wide_camera(canvas)
    narrow_r = make_renderer("sphere", ZENMUSE_Z30, CALIBRATION_CANVAS)
    wide_r = make_renderer("sphere", cam, canvas)
    shrink = CALIBRATION_CANVAS[1] / canvas[1]  # the same ROI in pixels on the taller frame
    out: list[CanvasReach] = []
    for name in trackers:
        key = make_tracker(name).name
        span = JumpSpan(0.25, CALIBRATION_SPANS[key], trials)
        model = tracker_model(key)
        for cov in coverages:
            if progress is not None:
                progress(f"{key}, coverage {cov:g}")
            a = jump_trials(
                key, coverages=[cov], ratios=span, repeats=1, seed=seed, renderer=narrow_r
            )
            b = jump_trials(
                key, coverages=[cov * shrink], ratios=span, repeats=1, seed=seed,
                renderer=wide_r, camera=cam,
            )  # fmt: skip
            # The wide canvas's pixels are the calibration's: its lengths are not rescaled.
            b = replace(
                b, image_height_px=CALIBRATION_HEIGHT_PX, coverage=np.full(b.coverage.size, cov)
            )
            narrow, wide = _centred(a, cov, n_boot, seed), _centred(b, cov, n_boot, seed)
            r = np.array([narrow.roi_radius_px])
            # The free reach (no border: the wide canvas has none near the ROI).
            model_px = float(model.reach_px(r, CALIBRATION_HEIGHT_PX, np.array([math.inf]))[0])
            valid = int(a.valid.sum() + b.valid.sum())
            out.append(CanvasReach(key, cov, narrow, wide, model_px, valid))
    return out


def _reach_text(c: CellCrossing) -> str:
    f = c.fit
    if f.censored == "above":
        return f"> {c.max_jump_px:.0f}"
    if f.censored == "below":
        return f"< {c.max_jump_px:.0f}"
    ci = f"[{f.ci_low:.0f}, {f.ci_high:.0f}]" if math.isfinite(f.ci_low) else ""
    mark = "" if c.usable else " (frame-limited)"
    return f"{f.w:.0f} {ci}{mark}".strip()


def canvas_table(rows: Sequence[CanvasReach], canvas: tuple[int, int] = WIDE_CANVAS) -> str:
    """Markdown: per tracker and coverage, the ROI radius, the shipped model's reach, and each
    canvas's measured reach [px] (95 % bootstrap interval) and longest jump tried."""
    w, h = canvas
    head = ["tracker", "coverage", "r [px]", "shipped model [px]",
            "640x360: reach [95 % CI]", "longest jump", f"{w}x{h}: reach [95 % CI]",
            "longest jump", "trials"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for x in rows:
        lines.append(
            f"| {x.tracker} | {x.coverage:g} | {x.narrow.roi_radius_px:.0f} | {x.model_px:.0f} "
            f"| {_reach_text(x.narrow)} | {x.narrow.max_jump_px:.0f} | {_reach_text(x.wide)} "
            f"| {x.wide.max_jump_px:.0f} | {x.trials} |"
        )
    return "\n".join(lines)

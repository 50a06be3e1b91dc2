"""The shot governor on rendered views: fixed beside governed with a real tracker's box (the
video), and the policies judged by a real tracker (the tracker ground truth).

Both render the closed loop with each policy's focal lengths
(:func:`uavcine.experiments.governor_runs.governed_loop`: the camera poses do not depend on the
shot) and run an OpenCV tracker on the views (:func:`uavcine.experiments.tracker_cell.track_cell`),
in the sphere or the 3D ``scene`` (:func:`uavcine.vision.scenes.make_renderer`; docs/scenes.md).
Under ``aim: visual`` the tracker's own box steers the gimbal as it runs, with each policy's zoom
schedule (:func:`uavcine.experiments.tracker_servo.track_servoed_cell`, the sphere only), so the
views are the cameras the tracker filmed. Needs the ``vision`` extra, and the ``render`` extra for
the 3D scene."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np

from uavcine.experiments.governor_eval import score
from uavcine.experiments.governor_runs import GovernedClip, governed_loop
from uavcine.experiments.tracker_cell import TrackedCell, render_clip, track_cell
from uavcine.experiments.tracker_servo import track_servoed_cell
from uavcine.governing.policies import crop_factor
from uavcine.loop.params import Q_ESTIMATORS
from uavcine.model.shots import ShotType
from uavcine.report.video import annotate_frame, check_video_path, write_video
from uavcine.vision.scenes import SceneRenderer, make_renderer

__all__ = ["policy_cell", "tracker_truth", "write_governed_video"]

SHOT_NAMES = tuple(s.value for s in ShotType)


def policy_cell(
    clip: GovernedClip, policy: str, tracker: str, renderer: SceneRenderer
) -> TrackedCell:
    """A real tracker's run on ``policy``'s clip: on the governed loop's views (``aim: gnss``:
    the cameras do not depend on the tracker), or steering the servoed gimbal with its box as
    it runs, through the policy's zoom schedule (``aim: visual``)."""
    sim = clip.inputs.config
    if sim.aim != "visual":
        return track_cell(
            tracker, governed_loop(clip, policy), clip.draw.true, sim, renderer=renderer
        )
    g = clip.governed[policy]
    d = clip.draw
    servoed = track_servoed_cell(
        tracker, d.true, d.measured, d.uav_error, clip.motion, clip.inputs.requested, sim,
        ((Q_ESTIMATORS[0], "geometric"),), renderer=renderer,
        lens=(g.focal, clip.inputs.reach(g.focal, g.coverage)),
    )  # fmt: skip
    return servoed.tracked


def write_governed_video(
    path: Path,
    clip: GovernedClip,
    *,
    tracker: str = "kcf",
    render_size: tuple[int, int] = (480, 270),
    scene: str = "sphere",
) -> tuple[Path, dict[str, float]]:
    """Fixed beside governed: both views rendered with their focal lengths, a real tracker
    (``tracker``) run on each, its box on the view (:func:`uavcine.report.video.annotate_frame`);
    an MP4 or GIF at ``path``, rendered in ``scene``. Returns the path and each side's
    tracker-loss rate."""
    check_video_path(path)
    sim = clip.inputs.config
    renderer = make_renderer(scene, sim.camera, render_size)
    sides = list(clip.governed)
    cells = {p: policy_cell(clip, p, tracker, renderer) for p in sides}
    rates = {
        p: float(c.failure[c.judged].mean()) if c.judged.any() else 0.0 for p, c in cells.items()
    }

    def frames() -> Iterator[np.ndarray]:
        streams = [render_clip(renderer, cells[p].loop, 0, clip.draw.true[0], sim) for p in sides]
        for m, images in enumerate(zip(*streams, strict=True)):
            out = []
            for p, image in zip(sides, images, strict=True):
                cell = cells[p]
                g = clip.governed[p]
                word = "init" if not cell.judged[0, m] else "LOST" if cell.failure[0, m] else "held"
                status = {"init": "init", "LOST": "failed", "held": "held"}[word]
                text = (
                    f"{p}: {SHOT_NAMES[int(g.shot[0, m])]} f={g.focal[0, m] * 1e3:5.1f}mm\n"
                    f"t={cell.loop.t_next[m]:5.2f}s {tracker} {word}"
                )
                out.append(
                    annotate_frame(
                        image,
                        tracked_roi=cell.tracked_roi_px[0, m],
                        true_roi=cell.true_roi_px[0, m],
                        r_max_px=float(cell.r_max_render_px[0, m]),
                        status=status,
                        text=text,
                    )
                )
            yield np.concatenate(out, axis=1)

    return write_video(path, frames(), sim.fps), rates


def tracker_truth(
    clip: GovernedClip,
    *,
    tracker: str = "kcf",
    render_size: tuple[int, int] = (640, 360),
    scene: str = "sphere",
) -> dict[str, dict[str, float]]:
    """Every policy of ``clip`` judged by a real tracker on the rendered views: per policy the
    tracker-loss rate (judged frames, :func:`uavcine.experiments.tracker_cell.track_cell`,
    re-initialised on the next frame as there) beside the geometric loss rate, the fidelity and
    the switches per minute; the views rendered in ``scene``."""
    sim = clip.inputs.config
    renderer = make_renderer(scene, sim.camera, render_size)
    requested = int(clip.governed["fixed"].shot.max())
    crop = crop_factor(sim.camera)
    out: dict[str, dict[str, float]] = {}
    for p, g in clip.governed.items():
        cell = policy_cell(clip, p, tracker, renderer)
        s = score(
            g.failure, g.shot, g.coverage, g.focal, requested_shot=requested,
            requested_coverage=clip.inputs.requested, fps=sim.fps, crop=crop,
        )  # fmt: skip
        judged = cell.judged
        out[p] = {
            "tracker_loss_rate": round(float(cell.failure[judged].mean()), 6),
            "judged_frames": int(judged.sum()),
            "geometric_loss_rate": round(s.loss_rate, 6),
            "fidelity": round(s.fidelity, 6),
            "switches_per_min": round(s.switches_per_min, 6),
        }
    return out

"""The frames of docs/scenes.md: one 640x360 frame of each scene type, written to docs/img/.

The sphere (``--scene sphere``) and the 3D scene's four subjects (``Scene3D(subject=...)``, the
defaults otherwise: clutter, shadows, a 10 ms exposure over 3 sub-frames, noise), each seen from
30 m, 12 m up, framed at coverage 0.5 and moving east at its own speed, plus the cyclist with a
look-alike distractor and a 40 ms exposure; and the cyclist under ``--scene 3d-clouds``'s
lighting, in a clear moment and at the core of a cloud (side by side, each 320x180, no blur).
Same command, same bytes.

Run: ``.venv/bin/python benchmarks/scene_frames.py``.
"""

from __future__ import annotations

import os

os.environ.setdefault("LP_NUM_THREADS", "1")

from collections import deque
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from uavcine.model.geometry import cam_from_wcs, tcs_from_wcs_rotation
from uavcine.model.shots import focal_length_for_coverage
from uavcine.vision import Renderer
from uavcine.vision.clip import ClipViews
from uavcine.vision.scene3d import PRESETS, Renderer3D, Scene3D
from uavcine.vision.scene3d.lighting import cloud_cover

OUT = Path(__file__).resolve().parents[1] / "docs" / "img"
FPS = 25.0
SPEED = {"sphere": 8.0, "cyclist": 8.0, "runner": 4.0, "car": 14.0, "boat": 6.0}


def views(radius: float, speed: float, frames: int = 3) -> ClipViews:
    t = np.arange(frames) / FPS
    target = np.column_stack([330.0 + speed * t, 120.0 + 0 * t, np.full(frames, 2.0)])
    cam = target + np.array([-14.0, -24.0, 12.0])
    rot = cam_from_wcs(cam, target, np.zeros(frames))
    dist = float(np.linalg.norm(cam[0] - target[0]))
    f = float(focal_length_for_coverage(0.5, dist, radius, exact=True))
    body = tcs_from_wcs_rotation(np.zeros(frames))
    return ClipViews(cam, rot, np.full(frames, f), target, body, FPS)


def last(frames: Iterator[np.ndarray]) -> np.ndarray:
    """The last of a clip's frames (the blur needs the clip's motion)."""
    return np.asarray(deque(frames, maxlen=1)[0])


def clouds() -> np.ndarray:
    """The cyclist under the ``3d-clouds`` lighting: clear (left) and at a cloud's core (right),
    the single views of ``Renderer3D.render`` at those clip times (the clouds of clip key 0)."""
    scene = PRESETS["3d-clouds"]
    assert scene.lighting is not None
    r = Renderer3D(output_size_px=(320, 180), scene=scene)
    v = views(r.subject_radius, SPEED["cyclist"], 1)
    times = np.arange(0.0, 60.0, 0.1)
    cover = cloud_cover(scene.lighting, times, scene.seed)
    # As clip_frames: the scene shifted vertically so that the ground is under the subject.
    lift = np.array([0.0, 0.0, v.target_position[0, 2] - r.ground_below(r.subject_radius)])
    halves = []
    for t in (times[np.argmin(cover)], times[np.argmax(cover)]):
        frame = r.render(
            v.camera_position[0] - lift, v.cam_from_wcs[0], float(v.focal_length[0]),
            v.target_position[0] - lift, r.subject_radius,
            target_body_from_wcs=v.target_body_from_wcs[0], time_s=float(t),
        )  # fmt: skip
        halves.append(frame.image)
    return np.hstack(halves)


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    written = []
    sphere = Renderer()
    image = last(sphere.clip_frames(views(1.0, SPEED["sphere"]), 1.0))
    written.append(("scene-sphere.png", image))
    for subject in ("cyclist", "runner", "car", "boat"):
        r = Renderer3D(scene=Scene3D(subject=subject))
        image = last(r.clip_frames(views(r.subject_radius, SPEED[subject]), r.subject_radius))
        written.append((f"scene-3d-{subject}.png", image))
    r = Renderer3D(scene=Scene3D(distractor=True, exposure_s=0.04))
    image = last(r.clip_frames(views(r.subject_radius, 10.0), r.subject_radius))
    written.append(("scene-3d-cyclist-distractor-blur.png", image))
    written.append(("scene-3d-clouds.png", clouds()))
    for name, img in written:
        cv2.imwrite(str(OUT / name), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
        print(f"wrote {OUT / name}")


if __name__ == "__main__":
    main()

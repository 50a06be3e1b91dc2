"""3D scene throughput: median milliseconds per 640x360 frame on one core, blur on
(target: <= 50 ms, issue 22).

The scene is ``--scene 3d``'s default (:class:`uavcine.vision.scene3d.Scene3D`: a pedalling
cyclist, clutter within 250 m, the sun's shadow map, 3 sub-frames over a 10 ms exposure, sensor
noise), plus variants: no blur (one sub-frame), 5 sub-frames, everything off (the plain
frame), and the presets with lighting changes (``3d-clouds``), a rolling shutter
(``3d-rolling``), and both; the target is for the default and these three. Poses, with the DJI
Zenmuse Z30: a medium close-up (coverage 0.5) and a long shot (coverage 0.3) from ~30 m, the
cyclist at 8 m/s and the camera following it, every frame a new view
(``Renderer3D.clip_frames``, the path the tracker ground truth takes).

Per core: this process's CPU time per frame (``time.process_time``, all its threads; llvmpipe
runs with ``LP_NUM_THREADS=1``), which other processes on a shared machine do not inflate; the
wall clock is reported beside it. The machine (AMD EPYC, 2 cores) is shared with other sessions'
jobs while this runs: the load average at the end is recorded.

Writes ``benchmarks/results/render3d.json``, prints the medians and exits 1 if the target is
missed. Run: ``.venv/bin/python benchmarks/bench_render3d.py``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"
os.environ["LP_NUM_THREADS"] = "1"

import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from benchkit import cpu_model, machine
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.geometry import cam_from_wcs, tcs_from_wcs_rotation
from uavcine.model.shots import focal_length_for_coverage
from uavcine.vision.clip import ClipViews
from uavcine.vision.scene3d import PRESETS, Renderer3D, Scene3D, subject_radius
from uavcine.vision.scene3d.gl import create_context
from uavcine.vision.scene3d.lighting import CLOUDS

RESULTS = Path(__file__).resolve().parent / "results" / "render3d.json"
TARGET_MS = 50.0
FRAMES = 60  # per repeat
REPEATS = 5
FPS = 25.0

VARIANTS: dict[str, Scene3D] = {
    "default (blur 3 sub-frames, noise, shadows, clutter)": Scene3D(),
    "no blur": Scene3D(exposure_s=0.0),
    "blur 5 sub-frames": Scene3D(blur_samples=5),
    "plain (no blur, noise, shadows or clutter)": Scene3D(
        clutter=False, shadows=False, exposure_s=0.0, noise_dn=0.0
    ),
    "clouds (3d-clouds: lighting changes)": PRESETS["3d-clouds"],
    "rolling shutter 25 ms, 8 bands (3d-rolling)": PRESETS["3d-rolling"],
    "clouds + rolling shutter 25 ms": Scene3D(lighting=CLOUDS, readout_s=0.025),
}
#: The variants the target is for: the tools' scenes (blur with the default 3 sub-frames).
TARGETED = [next(iter(VARIANTS)), *list(VARIANTS)[-3:]]
POSES = {"medium_close_up": 0.5, "long_shot": 0.3}


def views(coverage: float, start: int) -> ClipViews:
    """FRAMES views of the cyclist riding east at 8 m/s, the camera 30 m behind and beside it."""
    t = (start + np.arange(FRAMES)) / FPS
    radius = subject_radius("cyclist")
    target = np.column_stack([8.0 * t, 3.0 * np.sin(0.3 * t), np.full(FRAMES, 0.9)])
    cam = target + np.array([-20.0, -18.0, 12.0])
    rot = cam_from_wcs(cam, target, np.zeros(FRAMES))
    f = float(focal_length_for_coverage(coverage, 29.4, radius, exact=True))
    body = tcs_from_wcs_rotation(np.arctan2(0.9 * np.cos(0.3 * t), 8.0))
    return ClipViews(cam, rot, np.full(FRAMES, f), target, body, FPS)


def bench(scene: Scene3D, coverage: float) -> dict[str, float | list[float]]:
    renderer = Renderer3D(ZENMUSE_Z30, (640, 360), scene=scene)
    radius = renderer.subject_radius
    for _ in renderer.clip_frames(views(coverage, 0), radius):  # warm-up (context, clutter)
        pass
    cpu_ms, wall_ms = [], []
    for k in range(REPEATS):
        clip = views(coverage, (k + 1) * FRAMES)
        cpu0, wall0 = time.process_time(), time.perf_counter()
        for _ in renderer.clip_frames(clip, radius):
            pass
        cpu_ms.append((time.process_time() - cpu0) * 1e3 / FRAMES)
        wall_ms.append((time.perf_counter() - wall0) * 1e3 / FRAMES)
    return {
        "cpu_ms_per_frame_median": float(np.median(cpu_ms)),
        "cpu_ms_per_frame_repeats": [round(v, 2) for v in cpu_ms],
        "wall_ms_per_frame_median": float(np.median(wall_ms)),
    }


def main() -> dict[str, object]:
    cv2.setNumThreads(1)
    runs: dict[str, dict[str, object]] = {}
    for name, scene in VARIANTS.items():
        runs[name] = {pose: bench(scene, cov) for pose, cov in POSES.items()}
    worst = max(
        float(p["cpu_ms_per_frame_median"])  # type: ignore[arg-type]
        for name in TARGETED
        for p in runs[name].values()
    )
    info = create_context().info  # the GL strings: which rasteriser ran
    result: dict[str, object] = {
        "benchmark": "render3d",
        "resolution_px": [640, 360],
        "camera": ZENMUSE_Z30.name,
        "frames_per_repeat": FRAMES,
        "repeats": REPEATS,
        "target_ms": TARGET_MS,
        "target_met": worst <= TARGET_MS,
        "gl_renderer": info.get("GL_RENDERER"),
        "gl_version": info.get("GL_VERSION"),
        "runs": runs,
        "cpu": cpu_model(),
        "machine": machine(),
        "load_average_1min_at_end": os.getloadavg()[0],
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    for name, poses in runs.items():
        for pose, p in poses.items():
            print(
                f"{name:52s} {pose:16s} {p['cpu_ms_per_frame_median']:6.1f} ms CPU/frame "
                f"(wall {p['wall_ms_per_frame_median']:6.1f} ms)"
            )
    load = os.getloadavg()[0]
    print(f"target <= {TARGET_MS:.0f} ms met: {worst <= TARGET_MS} (worst pose of the tools' "
          f"scenes {worst:.1f} ms); load average {load:.1f}; wrote {RESULTS}")  # fmt: skip
    return result


if __name__ == "__main__":
    sys.exit(0 if main()["target_met"] else 1)

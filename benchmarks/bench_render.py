"""Renderer throughput, frames per second on one core at 640x360 (target: >= 200 fps).

Poses, with the DJI Zenmuse Z30 and a target sphere of radius 1 m: a close-up (coverage 0.85) and a
long shot (coverage 0.30) from 30 m, 20 m above the target, the camera gliding along a path so that
every frame samples new ground. An extra, wide-angle extreme long shot (coverage 0.025 from 110 m,
f = 4.33 mm ~ f_min, 8 m up), which sees the ground up to the horizon, is reported as the worst
case; the 200 fps target is for the first two.

Writes ``benchmarks/results/render.json``, prints the medians and exits 1 if the target is missed.
Run: ``.venv/bin/python benchmarks/bench_render.py`` (or ``benchmarks/run_all.py render``).
"""

from __future__ import annotations

import os

# One core: every thread pool is pinned before numpy and OpenCV load.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import json
import platform
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.geometry import cam_from_wcs
from uavcine.model.shots import focal_length_for_coverage
from uavcine.vision import Renderer, make_ground_texture

RESULTS = Path(__file__).resolve().parent / "results" / "render.json"
TARGET_FPS = 200.0
RADIUS = 1.0
FRAMES = 200  # per repeat
REPEATS = 7

#: name -> (camera offset from the target [m], coverage, counts towards the target)
POSES: dict[str, tuple[tuple[float, float, float], float, bool]] = {
    "close_up": ((-16.0, -16.0, 20.0), 0.85, True),
    "long_shot": ((-16.0, -16.0, 20.0), 0.30, True),
    "extreme_long_shot_wide": ((-78.0, -78.0, 8.0), 0.025, False),  # f = 4.33 mm ~ f_min
}


def cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def bench_pose(
    renderer: Renderer, offset: tuple[float, float, float], coverage: float
) -> dict[str, float | list[float]]:
    """Frame rates over repeats of a FRAMES-frame clip (target at 10 m/s, 30 fps).

    Per core: frames per second of this process's CPU time (``time.process_time``), which other
    processes on a shared machine do not inflate; wall clock: from the median frame time.
    """
    n = FRAMES
    t = np.arange(n) / 30.0
    targets = np.column_stack([10.0 * t, 2.0 * np.sin(t), np.full(n, RADIUS)])
    cams = targets + np.asarray(offset)
    rots = cam_from_wcs(cams, targets, np.zeros(n))
    distance = float(np.linalg.norm(offset))
    f = float(focal_length_for_coverage(coverage, distance, RADIUS, exact=True))
    for i in range(20):  # warm-up
        renderer.render(cams[i], rots[i], f, targets[i], RADIUS)
    frame_ms: list[float] = []
    cpu_fps: list[float] = []
    for _ in range(REPEATS):
        times = np.empty(n)
        cpu_start = time.process_time()
        for i in range(n):
            start = time.perf_counter()
            renderer.render(cams[i], rots[i], f, targets[i], RADIUS)
            times[i] = time.perf_counter() - start
        cpu_fps.append(n / (time.process_time() - cpu_start))
        frame_ms.extend((times * 1e3).tolist())
    frame = renderer.render(cams[0], rots[0], f, targets[0], RADIUS)
    ms = np.asarray(frame_ms)
    return {
        "fps_per_core_median": float(np.median(cpu_fps)),
        "fps_per_core_repeats": [float(v) for v in cpu_fps],
        "fps_wall_median": float(1e3 / np.median(ms)),
        "frame_ms_wall_median": float(np.median(ms)),
        "frame_ms_wall_p90": float(np.percentile(ms, 90)),
        "coverage": coverage,
        "distance_m": distance,
        "focal_length_m": f,
        "roi_px": [float(v) for v in frame.roi],
        "texture_level": frame.texture_level,
    }


def main() -> dict[str, object]:
    cv2.setNumThreads(1)
    start = time.perf_counter()
    texture = make_ground_texture(0)
    texture_s = time.perf_counter() - start
    renderer = Renderer(ZENMUSE_Z30, (640, 360), texture=texture)
    poses = {}
    for name, (offset, coverage, counts) in POSES.items():
        poses[name] = bench_pose(renderer, offset, coverage) | {"counts_for_target": counts}
    target_met = all(
        float(p["fps_per_core_median"]) >= TARGET_FPS  # type: ignore[arg-type]
        for p in poses.values()
        if p["counts_for_target"]
    )
    result: dict[str, object] = {
        "benchmark": "render",
        "resolution_px": [640, 360],
        "camera": ZENMUSE_Z30.name,
        "target_radius_m": RADIUS,
        "threads": 1,
        "frames_per_repeat": FRAMES,
        "repeats": REPEATS,
        "target_fps": TARGET_FPS,
        "target_met": target_met,
        "texture_generation_s": texture_s,
        "texture_size_px": texture.size_px,
        "poses": poses,
        "machine": {
            "cpu": cpu_name(),
            "cores": os.cpu_count(),
            "load_average_1min_at_end": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
            "python": sys.version.split()[0],
            "numpy": np.__version__,
            "opencv": cv2.__version__,
            "platform": platform.platform(),
        },
    }
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(result, indent=2) + "\n")
    for name, p in poses.items():
        mark = "" if p["counts_for_target"] else "  (worst case, not in the target)"
        print(
            f"{name:24s} median {p['fps_per_core_median']:6.1f} fps per core (CPU time); wall "
            f"clock {p['fps_wall_median']:6.1f} fps ({p['frame_ms_wall_median']:.2f} ms/frame, "
            f"p90 {p['frame_ms_wall_p90']:.2f} ms){mark}"
        )
    print(f"target {TARGET_FPS:.0f} fps met: {target_met}; wrote {RESULTS}")
    return result


if __name__ == "__main__":
    # Exit status for benchmarks/run_all.py: 0 when the target is met.
    sys.exit(0 if main()["target_met"] else 1)

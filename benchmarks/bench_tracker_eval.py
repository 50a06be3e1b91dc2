"""Cost of the tracker ground truth: CPU time per judged frame (render + track), per tracker x shot.

One 10 s synthetic cyclist (seed 0), LTS, the default noise (0.25 m), 640x360 renders, one
thread: :func:`uavcine.experiments.tracker_cell.track_cell` for every tracker and LS / MCU / CU
(the closed loop, run once per shot by :func:`uavcine.loop.simulation.simulate`, is not timed),
timed with
``time.process_time`` (CPU time of this process, which other jobs on a shared machine do not
inflate), then the cost of ``uavcine evaluate --ground-truth tracker`` for a number of clips,
6 motions x 3 shots, predicted from it. Prints a table; ``--json PATH`` also writes the numbers.

    .venv/bin/python benchmarks/bench_tracker_eval.py [--trackers kcf mosse] [--json out.json]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from uavcine.experiments.evaluation import EvaluationConfig
from uavcine.experiments.tracker_cell import track_cell
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import simulate
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.util.io import write_json
from uavcine.vision import TRACKER_NAMES, Renderer

SHOTS = (ShotType.LS, ShotType.MCU, ShotType.CU)


def main() -> dict[str, object]:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trackers", nargs="+", default=list(TRACKER_NAMES))
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--clips", type=int, default=5, help="clips of the predicted CLI run")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    config = EvaluationConfig(tracks=(), synthetic=1, duration_s=args.duration, sigma_sweep=())
    clips = config.clips()
    p = np.stack([c.position for c in clips])
    zt, zu, lag = config.noise(clips)
    sigma = config.noise_sigma
    renderer = Renderer(config.sim.camera, (640, 360))
    motion = protocol_motion(MotionType.LTS, args.duration)
    loops = {
        s: simulate(p, p + lag + sigma * zt, sigma * zu, motion, s.coverage, config.sim)
        for s in SHOTS
    }
    frames = p.shape[1] - 3
    out: dict[str, object] = {}
    print(f"{'tracker':<11}" + "".join(f"{s.value + ' ms/frame':>14}" for s in SHOTS)
          + f"{'fail LS/MCU/CU':>20}{'CLI run [min]':>15}")  # fmt: skip
    for name in args.trackers:
        row: dict[str, float] = {}
        fails = []
        for s in SHOTS:
            cpu = time.process_time()
            cell = track_cell(name, loops[s], p, config.sim, renderer=renderer)
            row[s.value] = (time.process_time() - cpu) / frames * 1e3
            fails.append(float(cell.failure[cell.judged].mean()))
        mean_ms = float(np.mean(list(row.values())))
        # 6 motions x 3 shots x clips x frames, at the mean cost of the three shots.
        predicted_min = mean_ms * 1e-3 * frames * 18 * args.clips / 60
        out[name] = {"ms_per_frame": row, "failure_rate": fails, "cli_minutes": predicted_min}
        print(f"{name:<11}" + "".join(f"{row[s.value]:>14.1f}" for s in SHOTS)
              + f"{'/'.join(f'{f:.0%}' for f in fails):>20}{predicted_min:>15.1f}")  # fmt: skip
    result = {
        "benchmark": "tracker_eval",
        "clip_s": args.duration,
        "frames_per_clip": frames,
        "cli_clips": args.clips,
        "opencv": cv2.__version__,
        "trackers": out,
    }
    if args.json is not None:
        write_json(args.json, result)
    return result


if __name__ == "__main__":
    main()

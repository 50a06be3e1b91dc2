"""Cost of the UAV and gimbal dynamics (:mod:`uavcine.loop.dynamics`) against the closed loop.

The integrator :func:`~uavcine.loop.dynamics.fly` is sequential in time (a loop over the position
loop's periods, vectorised over clips), so its cost per frame is nearly independent of the number
of clips C while the closed loop's grows with C. Measured on the bench_simulation workload (40
synthetic 30 s clips, orbit, sigma 0.25 m white noise) and on fewer/more clips:

* ``fly`` alone [us per frame and ns per clip-frame], and :func:`~uavcine.loop.dynamics.
  point_gimbal`;
* the closed loop (:func:`~uavcine.loop.simulation.simulate`) teleporting and with dynamics
  (``SimulationConfig.dynamics``).

Target: dynamics add at most the closed loop's own cost at 40 clips (ratio <= 2).
Writes benchmarks/results/dynamics.json. Run: ``.venv/bin/python benchmarks/bench_dynamics.py``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import json
import sys
from functools import partial
from pathlib import Path

import numpy as np

from benchkit import machine, median_seconds
from uavcine import ShotType
from uavcine.loop.dynamics import M210_Z30, TELEPORT, fly, point_gimbal
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import SimulationConfig, simulate
from uavcine.model.motions import MotionType
from uavcine.sources.synthetic import synthetic_cyclist

OUT = Path(__file__).parent / "results" / "dynamics.json"


def main() -> int:
    seconds, fps = 30.0, 30.0
    motion = protocol_motion(MotionType.ORBIT, seconds)
    rows = []
    for clips in (1, 10, 40, 160):
        true = np.stack([synthetic_cyclist(seconds, fps, seed=s).position for s in range(clips)])
        rng = np.random.default_rng(0)
        measured = true + rng.normal(0, 0.25, true.shape)
        uav = rng.normal(0, 0.25, true.shape)
        m = true.shape[1] - 3
        commanded = measured[:, 3:] + motion.position(np.arange(3, true.shape[1]) / fps)
        fly_s = median_seconds(partial(fly, commanded, fps, M210_Z30))
        gimbal_s = median_seconds(partial(point_gimbal, commanded, measured[:, 3:], fps, M210_Z30))
        loop = partial(simulate, true, measured, uav, motion, ShotType.CU.coverage)
        # The teleporting baseline named: the closed loop's default flies since issue 10.
        loop_s = median_seconds(partial(loop, SimulationConfig(dynamics=TELEPORT.name)))
        row = {
            "clips": clips,
            "frames": clips * m,
            "fly_ms": fly_s * 1e3,
            "fly_us_per_frame": fly_s / m * 1e6,
            "fly_ns_per_clip_frame": fly_s / (clips * m) * 1e9,
            "gimbal_ms": gimbal_s * 1e3,
            "closed_loop_teleport_ms": loop_s * 1e3,
            "closed_loop_frames_per_s": clips * m / loop_s,
        }
        dyn_s = median_seconds(partial(loop, SimulationConfig(dynamics=M210_Z30.name)))
        row["closed_loop_dynamics_ms"] = dyn_s * 1e3
        row["dynamics_over_teleport"] = dyn_s / loop_s
        rows.append(row)
        print(
            f"C={clips:4d}: fly {row['fly_ms']:6.1f} ms ({row['fly_us_per_frame']:5.1f} us/frame,"
            f" {row['fly_ns_per_clip_frame']:6.0f} ns/clip-frame), gimbal {row['gimbal_ms']:5.1f}"
            f" ms; closed loop {row['closed_loop_teleport_ms']:6.1f} ms, with dynamics"
            f" {row['closed_loop_dynamics_ms']:6.1f} ms ({row['dynamics_over_teleport']:.2f}x)"
        )
    at40 = next(r for r in rows if r["clips"] == 40)
    ratio = float(at40["dynamics_over_teleport"])
    result = {
        "benchmark": "UAV and gimbal dynamics",
        "rows": rows,
        "target": {"dynamics_over_teleport_at_40_clips": 2.0},
        "meets_target": bool(ratio <= 2.0),
        "machine": machine(),
    }
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    return 0 if result["meets_target"] else 1


if __name__ == "__main__":
    sys.exit(main())

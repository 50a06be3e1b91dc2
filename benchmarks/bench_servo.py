"""Cost of the servoed gimbal (``aim: visual``, :mod:`uavcine.loop.servo`) in the closed loop.

The servo's recursion is sequential in time (one :class:`~uavcine.loop.servo.GimbalServo` step
per frame, vectorised over clips, like :func:`uavcine.loop.dynamics.fly`), so its cost per frame
is nearly independent of the number of clips C. Measured on bench_dynamics' workload (synthetic
30 s clips, orbit, sigma 0.25 m white noise, the m210-z30 dynamics):

* :func:`~uavcine.loop.servo.servo_gimbal` alone [us per frame];
* the closed loop (:func:`~uavcine.loop.simulation.simulate`) with ``aim: gnss`` and
  ``aim: visual``.

Target: the servo adds at most the gnss loop's own cost at 40 clips (ratio <= 2).
Writes benchmarks/results/servo.json. Run: ``.venv/bin/python benchmarks/bench_servo.py``.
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
from uavcine.loop.dynamics import M210_Z30
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.servo import Servo, servo_gimbal
from uavcine.loop.simulation import SimulationConfig, simulate
from uavcine.model.motions import MotionType
from uavcine.sources.synthetic import synthetic_cyclist

OUT = Path(__file__).parent / "results" / "servo.json"


def main() -> int:
    seconds, fps = 30.0, 30.0
    motion = protocol_motion(MotionType.ORBIT, seconds)
    servo = Servo.of(SimulationConfig(aim="visual"), M210_Z30)
    rows = []
    for clips in (1, 10, 40):
        true = np.stack([synthetic_cyclist(seconds, fps, seed=s).position for s in range(clips)])
        rng = np.random.default_rng(0)
        measured = true + rng.normal(0, 0.25, true.shape)
        uav = rng.normal(0, 0.25, true.shape)
        m = true.shape[1] - 3
        camera = measured[:, 3:] + motion.position(np.arange(3, true.shape[1]) / fps)
        servo_s = median_seconds(
            partial(servo_gimbal, camera, true[:, 3:], camera, measured[:, 3:], fps, servo)
        )
        loop = partial(simulate, true, measured, uav, motion, ShotType.CU.coverage)
        gnss_s = median_seconds(partial(loop, SimulationConfig(aim="gnss")))
        visual_s = median_seconds(partial(loop, SimulationConfig(aim="visual")))
        row = {
            "clips": clips,
            "frames": clips * m,
            "servo_ms": servo_s * 1e3,
            "servo_us_per_frame": servo_s / m * 1e6,
            "closed_loop_gnss_ms": gnss_s * 1e3,
            "closed_loop_visual_ms": visual_s * 1e3,
            "visual_over_gnss": visual_s / gnss_s,
        }
        rows.append(row)
        print(
            f"C={clips:3d}: servo {row['servo_ms']:6.1f} ms ({row['servo_us_per_frame']:5.1f}"
            f" us/frame); closed loop gnss {row['closed_loop_gnss_ms']:6.1f} ms, visual"
            f" {row['closed_loop_visual_ms']:6.1f} ms ({row['visual_over_gnss']:.2f}x)"
        )
    ratio = float(next(r for r in rows if r["clips"] == 40)["visual_over_gnss"])
    result = {
        "benchmark": "servoed gimbal",
        "rows": rows,
        "target": {"visual_over_gnss_at_40_clips": 2.0},
        "meets_target": bool(ratio <= 2.0),
        "machine": machine(),
    }
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    return 0 if result["meets_target"] else 1


if __name__ == "__main__":
    sys.exit(main())

"""Closed-loop simulation speed (issue: reproduce the paper's evaluation).

Three figures, single-threaded:

* the vectorised closed loop (:func:`uavcine.loop.simulation.simulate`, geometric ground truth and
  the rule) in simulated frames per second, on 40 synthetic 30 s clips;
* the same frames through the per-frame scalar path an on-board node would run
  (:class:`uavcine.FeasibilityMonitor`, one ``update`` per frame), and the ratio;
* the default ``uavcine evaluate`` end to end, process start included (median of 3 runs).

Targets: >= 1e6 frames/s per core, and the default evaluate under 10 s on this 2-core machine.
Writes benchmarks/results/simulation.json. Run: ``.venv/bin/python benchmarks/bench_simulation.py``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from benchkit import machine
from uavcine import ZENMUSE_Z30, FeasibilityMonitor, ShotType
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import SimulationConfig, simulate
from uavcine.model.motions import MotionType
from uavcine.sources.synthetic import synthetic_cyclist

OUT = Path(__file__).parent / "results" / "simulation.json"


def main() -> int:
    clips, seconds = 40, 30.0
    true = np.stack([synthetic_cyclist(seconds, 30.0, seed=s).position for s in range(clips)])
    rng = np.random.default_rng(0)
    measured = true + rng.normal(0, 0.25, true.shape)
    uav = rng.normal(0, 0.25, true.shape)
    motion = protocol_motion(MotionType.ORBIT, seconds)
    cfg = SimulationConfig()
    frames = clips * (true.shape[1] - 3)
    times = []
    for _ in range(7):
        t0 = time.perf_counter()
        simulate(true, measured, uav, motion, ShotType.CU.coverage, cfg)
        times.append(time.perf_counter() - t0)
    vec_s = statistics.median(times)

    # The scalar on-board path: one update per frame, the same measured fixes.
    scalar_clips = 4
    t0 = time.perf_counter()
    for c in range(scalar_clips):
        mon = FeasibilityMonitor(ZENMUSE_Z30, ShotType.CU, motion)
        for k in range(true.shape[1]):
            mon.update(k / 30.0, measured[c, k] + uav[c, k], measured[c, k])
    scalar_s = (time.perf_counter() - t0) / (scalar_clips * true.shape[1])

    runs = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run(
            [str(Path(sys.executable).with_name("uavcine")), "evaluate"],
            check=True,
            capture_output=True,
        )
        runs.append(time.perf_counter() - t0)
    e2e = statistics.median(runs)

    rate = frames / vec_s
    result = {
        "benchmark": "closed-loop simulation",
        "vectorised_frames_per_s": rate,
        "vectorised_median_s": vec_s,
        "frames": frames,
        "scalar_frames_per_s": 1.0 / scalar_s,
        "speedup_vs_scalar": rate * scalar_s,
        "evaluate_end_to_end_median_s": e2e,
        "evaluate_runs_s": runs,
        "targets": {"frames_per_s": 1e6, "evaluate_s": 10.0},
        "meets_target": bool(rate >= 1e6 and e2e < 10.0),
        "machine": machine(),
    }
    OUT.parent.mkdir(exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    print(f"vectorised closed loop: {rate / 1e6:.2f} M frames/s (median of 7, {frames} frames)")
    print(
        f"scalar per-frame path:  {1 / scalar_s / 1e3:.1f} k frames/s; ratio {rate * scalar_s:.0f}x"
    )
    print(f"uavcine evaluate end to end: median {e2e:.2f} s of {[round(r, 2) for r in runs]}")
    return 0 if result["meets_target"] else 1


if __name__ == "__main__":
    sys.exit(main())

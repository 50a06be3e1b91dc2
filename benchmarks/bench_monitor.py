"""Latency of the on-line feasibility monitor: ``FeasibilityMonitor.update`` per call.

An on-board node calls ``update`` once per video frame with the measured UAV and target
positions; at 30 fps it has 33 ms per frame for everything, and the monitor's budget is a median
of at most 10 microseconds (issue 17). This times 10^5 calls one by one
(``time.perf_counter_ns`` around each, after 5 000 warm-up calls) for a close-up orbit on a
synthetic cyclist with 5 cm white noise with the tools' defaults (``TOOL_DEFAULTS``: a kf-cv
Kalman filter, the tracker-aware rule with KCF's reach, P(failure) every frame), then 2 * 10^4
calls for each motion type, and the paper's reading (causal q, paper rule, adaptive R_max) for
comparison, and writes ``benchmarks/results/monitor.json``.

    .venv/bin/python benchmarks/bench_monitor.py [--calls N]

Exit code 0 when the median meets the target, 1 otherwise.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchkit import cpu_model, latency_stats, machine
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.feasibility import AdaptiveRMax
from uavcine.model.motions import Motion, MotionType, make_motion
from uavcine.model.shots import ShotType
from uavcine.onboard.monitor import FeasibilityMonitor
from uavcine.sources.synthetic import synthetic_cyclist
from uavcine.util.io import write_json

TARGET_MEDIAN_US = 10.0
FPS = 30.0
RESULTS = Path(__file__).parent / "results" / "monitor.json"


def _fixes(seconds: float = 120.0) -> list[tuple[float, float, float]]:
    """Measured target positions (WCS [m]) of a synthetic ride, as Python float triples."""
    traj = synthetic_cyclist(seconds, FPS, seed=0)
    noisy = traj.position + 0.05 * np.random.default_rng(0).standard_normal(traj.position.shape)
    return [(float(e), float(n), float(u)) for e, n, u in noisy]


def _time_calls(
    motion: Motion, shot: ShotType, calls: int, warmup: int, **settings: Any
) -> list[int]:
    """Per-call latencies [ns] of ``calls`` updates after ``warmup`` untimed ones."""
    fixes = _fixes()
    monitor = FeasibilityMonitor(ZENMUSE_Z30, shot, motion, fps=FPS, sigma=0.05, **settings)
    uav = (10.0, -20.0, 10.0)
    n = len(fixes)
    for k in range(warmup):
        monitor.update(k / FPS, uav, fixes[k % n])
    clock = time.perf_counter_ns
    out = [0] * calls
    gc.disable()  # a collection inside one timed call would measure the collector
    try:
        for k in range(calls):
            fix = fixes[k % n]
            t = k / FPS
            start = clock()
            monitor.update(t, uav, fix)
            out[k] = clock() - start
    finally:
        gc.enable()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=100_000)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)

    orbit = make_motion(MotionType.ORBIT, distance=30.0, altitude=10.0, angular_speed=0.1)
    main_stats = latency_stats(_time_calls(orbit, ShotType.CU, args.calls, 5_000))
    per_motion = {
        m.value: latency_stats(
            _time_calls(make_motion(m), ShotType.CU, max(args.calls // 5, 1), 2_000)
        )
        for m in MotionType
    }
    paper = {"q_estimator": "causal", "rule": "paper", "r_max": AdaptiveRMax()}
    paper_stats = latency_stats(
        _time_calls(orbit, ShotType.CU, max(args.calls // 5, 1), 2_000, **paper)
    )
    ok = main_stats["median_us"] <= TARGET_MEDIAN_US
    result = {
        "benchmark": "FeasibilityMonitor.update",
        "calls": args.calls,
        "warmup_calls": 5_000,
        "case": "orbit 30 m / 10 m, CU, Zenmuse Z30, TOOL_DEFAULTS (kf-cv, rule tracker, kcf), "
        "30 fps",
        **main_stats,
        "per_motion": per_motion,
        "paper_reading": {"case": "causal q, rule paper, adaptive R_max", **paper_stats},
        "target_median_us": TARGET_MEDIAN_US,
        "meets_target": ok,
        "cpu": cpu_model(),
        **machine(),
    }
    write_json(args.out, result)
    print(
        f"FeasibilityMonitor.update: median {main_stats['median_us']:.2f} us, "
        f"p99 {main_stats['p99_us']:.2f} us over {args.calls} calls "
        f"(target <= {TARGET_MEDIAN_US:g} us: {'ok' if ok else 'MISSED'}); wrote {args.out}"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

"""Throughput of the vectorised Eq (1), ``uavcine.max_focal_length``, single-threaded.

Three timings on the same random geometry (distances 2-200 m in every direction, |q| <= 20 m/s,
F = 30 Hz, R_max = 300 px scalar, float64 (N, 3) arrays, N = 10^7 by default):

* **vectorised**: ``max_focal_length(x, q, ...)``, the public call with its argument checks and a
  freshly allocated output, as a user makes it;
* **scalar**: a pure-Python loop over Eq (1) with :mod:`math` on ``--scalar-n`` rows (10^5 by
  default) of Python floats, scaled linearly to N (it is O(N) with a constant cost per row);
* **memory floor**: ``np.copyto`` of x and q into preallocated buffers plus writing N floats into
  a preallocated output: the bytes the vectorised call must at least read and write, moved with
  no arithmetic.

Medians (and minima) over ``--repeats`` runs. Targets: >= 3e7 evaluations/s and within 10x of
the memory floor. Writes ``benchmarks/results/fmax.json``; exit code 0 when both targets are met,
1 otherwise.

    .venv/bin/python benchmarks/bench_fmax.py [--n N] [--repeats R] [--scalar-n M]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy is imported: one thread, like the kernel itself

import argparse
import gc
import math
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from benchkit import cpu_model
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.constraints import max_focal_length
from uavcine.util.io import write_json

TARGET_RATE = 30e6  # evaluations per second
TARGET_FLOOR_RATIO = 10.0  # vectorised time / memory-floor time
FPS = 30.0
R_MAX = 300.0
RESULTS = Path(__file__).parent / "results" / "fmax.json"

FloatArray = NDArray[np.float64]


def samples(n: int, seed: int = 0) -> tuple[FloatArray, FloatArray]:
    """Random UAV positions x and deviations q in TCS, each (n, 3) float64 C-contiguous."""
    rng = np.random.default_rng(seed)
    direction = rng.standard_normal((n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    x = direction * rng.uniform(2.0, 200.0, (n, 1))
    q = rng.standard_normal((n, 3))
    q *= rng.uniform(0.0, 20.0, (n, 1)) / np.linalg.norm(q, axis=1, keepdims=True)
    return np.ascontiguousarray(x), np.ascontiguousarray(q)


def eq1_scalar(
    x1: float,
    x2: float,
    x3: float,
    q1: float,
    q2: float,
    q3: float,
    fps: float,
    r_max: float,
    sx: float,
    sy: float,
) -> float:
    """Eq (1) for one row with :mod:`math`, the same edge policy as the library (no d = 0 case)."""
    d2 = x1 * x1 + x2 * x2
    n2 = d2 + x3 * x3
    e2 = q1 * x1 + q2 * x2
    e3 = q2 * x1 - q1 * x2
    depth = fps * n2 - e2 - q3 * x3  # E1 + F |x|^2
    if depth <= 0.0:
        return 0.0
    a = sx * (q3 * d2 - x3 * e2)
    den = math.sqrt(a * a + sy * sy * e3 * e3 * n2)
    if den == 0.0:
        return math.inf
    return r_max * math.sqrt(d2) * sx * sy * depth / den


Row = tuple[float, float, float, float, float, float]


def scalar_loop(rows: list[Row], sx: float, sy: float) -> list[float]:
    """Eq (1) over every row (x1, x2, x3, q1, q2, q3), one Python call each."""
    return [
        eq1_scalar(x1, x2, x3, q1, q2, q3, FPS, R_MAX, sx, sy) for x1, x2, x3, q1, q2, q3 in rows
    ]


def timed(fn: Callable[[], object], repeats: int) -> list[float]:
    """Wall times [s] of ``repeats`` calls (after one warm-up), garbage collection off."""
    fn()
    times = []
    gc.disable()
    try:
        for _ in range(repeats):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
    finally:
        gc.enable()
    return times


def summary(times: list[float], n: int) -> dict[str, float]:
    median = statistics.median(times)
    return {
        "median_s": median,
        "min_s": min(times),
        "max_s": max(times),
        "evaluations_per_s": n / median,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=10**7, help="rows for the vectorised timing")
    parser.add_argument("--repeats", type=int, default=7, help="timed runs (>= 5)")
    parser.add_argument("--scalar-n", type=int, default=10**5, help="rows for the scalar loop")
    parser.add_argument("--out", type=Path, default=RESULTS, help="JSON results file")
    args = parser.parse_args(argv)
    if args.repeats < 5 or args.n < 1 or args.scalar_n < 1:
        parser.error("need --repeats >= 5 and positive --n, --scalar-n")
    n, m = args.n, min(args.scalar_n, args.n)
    load_before = os.getloadavg()

    x, q = samples(n)
    cases = {
        "square": ZENMUSE_Z30.pixel_size,  # 2.9 um square pixels (the default camera)
        "non_square": (2.9e-6, 3.1e-6),  # s_x != s_y: one more multiply per row
    }

    # Correctness first: the loop and the kernel agree on the first m rows.
    rows: list[Row] = [
        (a, b, c, d, e, f) for a, b, c, d, e, f in np.hstack([x[:m], q[:m]]).tolist()
    ]
    for sx, sy in cases.values():
        ref = np.array(scalar_loop(rows, sx, sy))
        got = max_focal_length(x[:m], q[:m], fps=FPS, r_max=R_MAX, pixel_size=(sx, sy))
        finite = np.isfinite(ref) & (ref > 0)
        assert np.array_equal(got == 0, ref == 0) and np.array_equal(np.isinf(got), np.isinf(ref))
        assert np.allclose(got[finite], ref[finite], rtol=1e-9, atol=0)

    results: dict[str, dict[str, float]] = {}
    for name, px in cases.items():

        def call(px: tuple[float, float] = px) -> None:
            max_focal_length(x, q, fps=FPS, r_max=R_MAX, pixel_size=px)

        results[f"vectorised_{name}"] = summary(timed(call, args.repeats), n)
    sx, sy = cases["square"]
    scalar_times = [t * n / m for t in timed(lambda: scalar_loop(rows, sx, sy), args.repeats)]
    results["scalar_python_scaled"] = summary(scalar_times, n)

    bx, bq, bo = np.empty_like(x), np.empty_like(q), np.empty(n)

    def floor() -> None:
        np.copyto(bx, x)
        np.copyto(bq, q)
        bo.fill(0.0)

    results["memory_floor"] = summary(timed(floor, args.repeats), n)

    vec = results["vectorised_square"]["median_s"]
    speedup = results["scalar_python_scaled"]["median_s"] / vec
    floor_ratio = vec / results["memory_floor"]["median_s"]
    rate = results["vectorised_square"]["evaluations_per_s"]
    meets = rate >= TARGET_RATE and floor_ratio <= TARGET_FLOOR_RATIO

    print(f"max_focal_length, N = {n:.0e} rows, {args.repeats} repeats, 1 thread")
    print(f"{'case':24s} {'median [s]':>11s} {'min [s]':>9s} {'evals/s':>12s}")
    for name, res in results.items():
        print(
            f"{name:24s} {res['median_s']:11.4f} {res['min_s']:9.4f}"
            f" {res['evaluations_per_s']:12.4g}"
        )
    print(f"speed-up vs scalar Python loop (timed on {m:.0e} rows, scaled): {speedup:.0f}x")
    print(f"vectorised / memory floor: {floor_ratio:.2f}x (target <= {TARGET_FLOOR_RATIO:g}x)")
    print(f"rate {rate / 1e6:.1f} M evaluations/s (target >= {TARGET_RATE / 1e6:g} M/s)")
    print(f"load average before / after: {load_before[0]:.2f} / {os.getloadavg()[0]:.2f}")

    write_json(
        args.out,
        {
            "benchmark": "uavcine.max_focal_length (Eq 1), single-threaded",
            "n": n,
            "scalar_n": m,
            "repeats": args.repeats,
            "case": "x: |x| 2-200 m, any direction; q: |q| <= 20 m/s; F = 30 Hz; R_max = 300 px",
            "results": results,
            "speedup_vs_scalar": speedup,
            "vectorised_over_memory_floor": floor_ratio,
            "target_evaluations_per_s": TARGET_RATE,
            "target_floor_ratio": TARGET_FLOOR_RATIO,
            "meets_target": meets,
            "machine": {
                "nproc": os.cpu_count(),
                "cpu_model": cpu_model(),
                "numpy": np.__version__,
                "python": platform.python_version(),
                "load_average_before": load_before[0],
                "load_average_after": os.getloadavg()[0],
            },
            "notes": (
                "vectorised: the public call, argument checks and a fresh output included; "
                "scalar: pure-Python loop over Eq (1) with math, timed on scalar_n rows and "
                "scaled linearly to n; memory floor: np.copyto of x and q into preallocated "
                "buffers plus filling a preallocated n-float output"
            ),
        },
    )
    return 0 if meets else 1


if __name__ == "__main__":
    sys.exit(main())

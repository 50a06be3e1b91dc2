"""What the benchmarks share: latency statistics, a median wall time, the CPU's name and the
machine record.

Imported by the ``bench_*.py`` scripts, which run from this folder (``python benchmarks/...``
puts it on ``sys.path``).
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np


def median_seconds(fn: Callable[[], object], runs: int = 5) -> float:
    """The median wall time of ``runs`` calls of ``fn`` [s]."""
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def latency_stats(ns: list[int]) -> dict[str, float]:
    """Median, p90, p99, mean and min [us] of call times ``ns`` [ns]."""
    us = sorted(v / 1e3 for v in ns)
    return {
        "median_us": round(statistics.median(us), 3),
        "p90_us": round(us[int(0.9 * len(us))], 3),
        "p99_us": round(us[int(0.99 * len(us))], 3),
        "mean_us": round(statistics.fmean(us), 3),
        "min_us": round(us[0], 3),
    }


def cpu_model() -> str:
    """The first 'model name' of /proc/cpuinfo, or the platform's processor string."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine() -> dict[str, object]:
    """Cores, Python, numpy and the 1-minute load average now."""
    return {
        "nproc": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "load_average": os.getloadavg()[0],
    }

"""Start-up of the small commands: wall time of ``uavcine shot|focal|fmax|--help`` as a user runs
them (a new process each time, the installed entry point), median of 21 runs after one warm-up.

    .venv/bin/python benchmarks/bench_startup.py [--runs N]

Writes ``benchmarks/results/startup.json``; exit code 0 when every median is <= 0.3 s.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

TARGET_S = 0.3
COMMANDS = {
    "shot": ["shot", "--coverage", "0.7"],
    "focal": ["focal", "--shot", "CU", "--distance", "30", "--target-radius", "1"],
    "fmax": [
        "fmax", "--position", "-28.28", "0", "10", "--deviation", "0.5", "1", "0.2",
        "--r-max", "243", "--pixel-size", "2.9e-6",
    ],
    "--help": ["--help"],
}  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=21)
    args = parser.parse_args()
    exe = Path(sys.executable).with_name("uavcine")
    results = {}
    for name, argv in COMMANDS.items():
        subprocess.run([exe, *argv], check=True, capture_output=True)  # warm the file cache
        times = []
        for _ in range(args.runs):
            start = time.perf_counter()
            subprocess.run([exe, *argv], check=True, capture_output=True)
            times.append(time.perf_counter() - start)
        results[name] = {"median_s": statistics.median(times), "min_s": min(times)}
        print(f"uavcine {name}: median {results[name]['median_s']:.3f} s of {args.runs}")
    ok = all(r["median_s"] <= TARGET_S for r in results.values())
    out = {
        "benchmark": "CLI start-up, wall time of a new process",
        "machine": {
            "nproc": os.cpu_count(),
            "python": platform.python_version(),
            "load_average": os.getloadavg()[0],
        },
        "runs": args.runs,
        "target_s": TARGET_S,
        "meets_target": ok,
        "results": results,
    }
    path = Path(__file__).parent / "results" / "startup.json"
    path.write_text(json.dumps(out, indent=2, sort_keys=True) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

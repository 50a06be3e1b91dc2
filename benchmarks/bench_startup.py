"""Start-up of the small commands: wall time of ``uavcine shot|focal|fmax|--help`` as a user runs
them (a new process each time, the installed entry point), median of 21 runs after one warm-up.

Also the whole replay demo without its figures (``examples/replay-demo.sh --no-report``: the
shipped 467 s DJI Mavic Pro SRT against the example subject, written to a temporary folder)
against ``uavcine --version``'s own start-up, median of ``--replay-runs``: the replay's import,
parsing, judging and writing cost (issue 17: within 0.5 s).

    .venv/bin/python benchmarks/bench_startup.py [--runs N] [--replay-runs N]

Writes ``benchmarks/results/startup.json``; exit code 0 when every median is <= 0.3 s and the
replay is within 0.5 s of ``--version``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 0.3
TARGET_REPLAY_OVER_VERSION_S = 0.5
ROOT = Path(__file__).resolve().parents[1]
REPLAY = [
    "replay", str(ROOT / "src/uavcine/data/flightlogs/mavic_pro.SRT"),
    "--target", str(ROOT / "examples/replay-subject.gpx"), "--camera", "mavic_pro", "--no-report",
]  # fmt: skip
COMMANDS = {
    "shot": ["shot", "--coverage", "0.7"],
    "focal": ["focal", "--shot", "CU", "--distance", "30", "--target-radius", "1"],
    "fmax": [
        "fmax", "--position", "-28.28", "0", "10", "--deviation", "0.5", "1", "0.2",
        "--r-max", "243", "--pixel-size", "2.9e-6",
    ],
    "--help": ["--help"],
}  # fmt: skip


def _wall(argv: list[str], runs: int) -> dict[str, float]:
    """Median and min wall time [s] of ``runs`` new processes after one warm-up, and their median
    CPU time (user + system) [s]: on a machine loaded by other jobs the CPU time moves less."""
    subprocess.run(argv, check=True, capture_output=True)  # warm the file cache
    times, cpu = [], []
    for _ in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run(argv, check=True, capture_output=True)
        times.append(time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return {
        "median_s": statistics.median(times),
        "min_s": min(times),
        "cpu_median_s": statistics.median(cpu),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=21)
    parser.add_argument("--replay-runs", type=int, default=7)
    args = parser.parse_args()
    exe = str(Path(sys.executable).with_name("uavcine"))
    results = {}
    for name, argv in COMMANDS.items():
        results[name] = _wall([exe, *argv], args.runs)
        print(f"uavcine {name}: median {results[name]['median_s']:.3f} s of {args.runs}")
    version = _wall([exe, "--version"], args.replay_runs)
    with tempfile.TemporaryDirectory() as tmp:
        replay = _wall([exe, *REPLAY, "--out", tmp], args.replay_runs)
    over = replay["median_s"] - version["median_s"]
    cpu_over = replay["cpu_median_s"] - version["cpu_median_s"]
    results["--version"] = version
    results["replay demo --no-report"] = replay
    print(
        f"uavcine replay (467 s SRT, --no-report): median {replay['median_s']:.3f} s, "
        f"{over:.3f} s over --version's {version['median_s']:.3f} s "
        f"(target <= {TARGET_REPLAY_OVER_VERSION_S} s); CPU {cpu_over:.3f} s over"
    )
    ok = all(results[name]["median_s"] <= TARGET_S for name in COMMANDS)
    ok = ok and over <= TARGET_REPLAY_OVER_VERSION_S
    out = {
        "benchmark": "CLI start-up, wall time of a new process",
        "machine": {
            "nproc": os.cpu_count(),
            "python": platform.python_version(),
            "load_average": os.getloadavg()[0],
        },
        "runs": args.runs,
        "replay_runs": args.replay_runs,
        "target_s": TARGET_S,
        "replay_over_version_s": over,
        "replay_cpu_over_version_s": cpu_over,
        "target_replay_over_version_s": TARGET_REPLAY_OVER_VERSION_S,
        "meets_target": ok,
        "results": results,
    }
    path = Path(__file__).parent / "results" / "startup.json"
    path.write_text(json.dumps(out, indent=2, sort_keys=True) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

"""Peak memory and time of a large CSV track as ``uavcine replay --target`` reads and replays it.

A ~50 MB CSV track (1.09 M rows ``t,lat,lon,alt``: 10 Hz Unix-time fixes of a subject walking
near the shipped DJI flight, ~30 h) is written here, then :func:`uavcine.cli.replay.run_replay`
(what the command runs before writing: the shipped ``mavic_pro.SRT`` read, the track read by
:func:`uavcine.sources.detect.read_subject`, the replay) runs twice:

* **time and RSS**: wall time and the growth of the process's peak resident set
  (``ru_maxrss``) over its value before the run (the interpreter and the imports excluded);
* **traced**: the tracemalloc peak of the same run (Python and numpy allocations).

Target: the traced peak within 3x the file's size (issue 19, item 22: it was 18x in RSS).
Writes ``benchmarks/results/track_memory.json`` with the machine; exit code 0 when the target
is met, 1 otherwise.

    .venv/bin/python benchmarks/bench_track_memory.py [--rows N]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse
import resource
import sys
import tempfile
import time
import tracemalloc
from datetime import UTC, datetime
from importlib import resources
from pathlib import Path

import numpy as np

from benchkit import cpu_model, machine
from uavcine.cli.replay import run_replay
from uavcine.postflight.replay import ReplayOptions
from uavcine.util.io import write_json

RESULTS = Path(__file__).parent / "results" / "track_memory.json"
ROWS = 1_090_000
TARGET_RATIO = 3.0
#: The shipped flight's home point and first UTC second (its SRT).
LAT0, LON0 = -20.2533, 149.0251
START = datetime(2017, 8, 5, 14, 11, 40, tzinfo=UTC).timestamp()


def write_track(path: Path, rows: int) -> None:
    """``rows`` fixes at 10 Hz from just before the flight, in blocks (the writer stays small)."""
    with path.open("w") as fh:
        fh.write("t,lat,lon,alt\n")
        for lo in range(0, rows, 100_000):
            k = np.arange(lo, min(rows, lo + 100_000))
            t = START + k / 10.0
            lat = LAT0 + 1e-5 * np.sin(k / 300.0)
            lon = LON0 + 1e-5 * np.cos(k / 300.0)
            alt = 16.0 + 0.5 * np.sin(k / 50.0)
            block = np.column_stack([t, lat, lon, alt])
            np.savetxt(fh, block, fmt=["%.1f", "%.8f", "%.8f", "%.2f"], delimiter=",")


def flight() -> Path:
    return Path(str(resources.files("uavcine").joinpath("data", "flightlogs", "mavic_pro.SRT")))


def run(track: Path) -> int:
    rep = run_replay(flight(), target=track, camera="mavic_pro", options=ReplayOptions())
    return len(rep.timeline["t_s"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", type=int, default=ROWS)
    args = parser.parse_args(argv)
    info = machine()
    with tempfile.TemporaryDirectory() as tmp:
        track = Path(tmp) / "big.csv"
        write_track(track, args.rows)
        size = track.stat().st_size
        rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
        start = time.perf_counter()
        frames = run(track)
        wall = time.perf_counter() - start
        rss_growth = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 - rss_before
        tracemalloc.start()
        run(track)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    ratio = peak / size
    ok = ratio <= TARGET_RATIO
    result = {
        "benchmark": "uavcine replay --target big.csv: peak memory against the track's size",
        "machine": {**info, "cpu_model": cpu_model(), "load_average_after": os.getloadavg()[0]},
        "track": {"rows": args.rows, "bytes": size},
        "frames": frames,
        "wall_s": wall,
        "peak_rss_growth_bytes": rss_growth,
        "rss_growth_ratio": rss_growth / size,
        "peak_traced_bytes": peak,
        "traced_ratio": ratio,
        "target_ratio": TARGET_RATIO,
        "what": "run_replay(mavic_pro.SRT, --target big.csv): tracemalloc peak / file size",
        "meets_target": ok,
    }
    write_json(RESULTS, result)
    print(
        f"track: {args.rows} rows, {size / 1e6:.1f} MB; replay of {frames} frames in {wall:.2f} s"
    )
    print(f"peak RSS growth {rss_growth / 1e6:.0f} MB = {rss_growth / size:.1f}x the file")
    print(f"traced peak {peak / 1e6:.0f} MB = {ratio:.2f}x the file (target <= {TARGET_RATIO:g}x)")
    print(f"wrote {RESULTS}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

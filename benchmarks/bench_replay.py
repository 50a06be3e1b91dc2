"""Speed and memory of the flight replay (``uavcine replay``), single-threaded.

Three measurements on synthetic data written here (so that they do not depend on a sample):

* **replay**: :func:`uavcine.postflight.replay.replay` of a 10 min flight after parsing: the drone
  (10 Hz fixes) 25 m behind a subject weaving along a road at 6 m/s (10 Hz ground-station fixes),
  judged at 30 fps (18 000 frames, all six shot types, a recorded focal length). Target: >= 1000x
  real time, i.e. < 0.6 s.
* **parse**: :func:`uavcine.sources.detect.read_flight` of a ~4 MB PX4 ULog (10 min:
  ``vehicle_global_position`` at 50 Hz, ``follow_target`` at 10 Hz, and ``sensor_combined`` at
  120 Hz, which real logs carry and the reader skips). Target: <= 2 s.
* **memory**: the peak traced allocation (tracemalloc) of parsing that ULog and replaying it at
  30 fps, against the file's size. Target: <= 10x.

Medians over ``--repeats`` runs. Writes ``benchmarks/results/replay.json`` with the machine;
exit code 0 when every target is met, 1 otherwise.

    .venv/bin/python benchmarks/bench_replay.py [--repeats R]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse
import platform
import statistics
import struct
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

from benchkit import cpu_model
from uavcine.postflight.replay import ReplayOptions, replay
from uavcine.sources.detect import read_flight
from uavcine.sources.flight import Fixes, FlightLog, Series
from uavcine.util.io import write_json

RESULTS = Path(__file__).parent / "results" / "replay.json"
FLIGHT_S = 600.0
FPS = 30.0
TARGET_REPLAY_S = 0.6
TARGET_PARSE_S = 2.0
TARGET_MEMORY_RATIO = 10.0
LAT0, LON0, M_PER_DEG = 47.0, 8.0, 111_195.0


def subject_path(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """East, north [m] of a subject weaving along a road at ~6 m/s."""
    return 4.0 * np.sin(0.4 * t) + 30 * np.sin(t / 60), 6.0 * t


def geo(east: np.ndarray, north: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return LAT0 + north / M_PER_DEG, LON0 + east / (M_PER_DEG * np.cos(np.radians(LAT0)))


def synthetic_log() -> tuple[FlightLog, Fixes]:
    t = np.arange(0, FLIGHT_S, 0.1)
    e, n = subject_path(t)
    de, dn = subject_path(t - 4.0)  # the drone follows 4 s (~25 m) behind
    slat, slon = geo(e, n)
    dlat, dlon = geo(de, dn)
    subject = Fixes(t, slat, slon, 500 + 0 * t, "amsl", "follow_target")
    drone = Fixes(t, dlat, dlon, 515 + 0 * t, "amsl", "vehicle_global_position")
    ft = np.arange(0, FLIGHT_S, 1 / FPS)
    focal = Series(ft, (0.02 + 0.01 * np.sin(ft / 30))[:, None], ("focal_m",), "m", "bench")
    log = FlightLog(
        Path("bench.ulg"), "PX4 ULog", drone, subject=subject, focal_m=focal, utc_offset_s=1.7e9
    )
    return log, subject


def write_ulog(path: Path) -> None:
    """A ~4 MB ULog (module docstring), in the format PX4 documents."""
    out = bytearray(b"ULog\x01\x12\x35\x01" + struct.pack("<Q", 0))

    def message(kind: bytes, payload: bytes) -> None:
        out.extend(struct.pack("<HB", len(payload), kind[0]) + payload)

    pos = "uint64_t timestamp;double lat;double lon;float alt;"
    sensors = "uint64_t timestamp;" + "".join(f"float s{i};" for i in range(6))
    message(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
    topics = [
        ("vehicle_global_position", pos),
        ("follow_target", pos),
        ("sensor_combined", sensors),
    ]
    for name, spec in topics:
        message(b"F", f"{name}:{spec}".encode())
    for k, (name, _) in enumerate(topics):
        message(b"A", struct.pack("<BH", 0, k) + name.encode())
    items: list[tuple[int, bytes]] = []
    for k, rate, delay in ((0, 50.0, 4.0), (1, 10.0, 0.0)):
        t = np.arange(0, FLIGHT_S, 1 / rate)
        e, n = subject_path(t - delay)
        lat, lon = geo(e, n)
        alt = 515.0 if k == 0 else 500.0
        for ti, la, lo in zip(t, lat, lon, strict=True):
            us = int(ti * 1e6) + 1_000_000
            items.append((us, struct.pack("<HQddf", k, us, la, lo, alt)))
    for ti in np.arange(0, FLIGHT_S, 1 / 120.0):
        us = int(ti * 1e6) + 1_000_000
        items.append((us, struct.pack("<HQ6f", 2, us, *([0.1] * 6))))
    for _, payload in sorted(items, key=lambda item: item[0]):
        message(b"D", payload)
    path.write_bytes(bytes(out))


def median_time(fn: object, repeats: int) -> tuple[float, float]:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()  # type: ignore[operator]
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    load_before = os.getloadavg()[0]
    log, subject = synthetic_log()
    opt = ReplayOptions(fps=FPS)
    replay(log, subject, options=opt)  # warm-up (imports, caches)
    rep_med, rep_min = median_time(lambda: replay(log, subject, options=opt), args.repeats)
    frames = len(replay(log, subject, options=opt).timeline["t_s"])
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.ulg"
        write_ulog(path)
        size = path.stat().st_size
        read_flight(path)
        parse_med, parse_min = median_time(lambda: read_flight(path), args.repeats)
        tracemalloc.start()
        parsed = read_flight(path)
        assert parsed.subject is not None
        replay(parsed, parsed.subject, options=opt)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    ratio = peak / size
    speed = FLIGHT_S / rep_med
    ok = rep_med < TARGET_REPLAY_S and parse_med <= TARGET_PARSE_S and ratio <= TARGET_MEMORY_RATIO
    result = {
        "benchmark": "uavcine replay: replay after parsing, ULog parsing, peak memory",
        "machine": {
            "nproc": os.cpu_count(),
            "cpu_model": cpu_model(),
            "python": platform.python_version(),
            "numpy": np.__version__,
            "load_average_before": load_before,
            "load_average_after": os.getloadavg()[0],
        },
        "repeats": args.repeats,
        "replay": {
            "flight_s": FLIGHT_S,
            "fps": FPS,
            "frames": frames,
            "median_s": rep_med,
            "min_s": rep_min,
            "times_real_time": speed,
            "target_s": TARGET_REPLAY_S,
        },
        "parse": {
            "ulog_bytes": size,
            "median_s": parse_med,
            "min_s": parse_min,
            "target_s": TARGET_PARSE_S,
        },
        "memory": {
            "peak_traced_bytes": peak,
            "ratio_to_log_size": ratio,
            "target_ratio": TARGET_MEMORY_RATIO,
            "what": "tracemalloc peak of read_flight + replay of the 4 MB ULog at 30 fps",
        },
        "meets_target": ok,
    }
    write_json(RESULTS, result)
    print(
        f"replay: {frames} frames ({FLIGHT_S:g} s at {FPS:g} fps) in {rep_med:.3f} s "
        f"= {speed:.0f}x real time (target < {TARGET_REPLAY_S} s)"
    )
    print(f"parse: {size / 1e6:.2f} MB ULog in {parse_med:.3f} s (target <= {TARGET_PARSE_S} s)")
    print(
        f"memory: peak {peak / 1e6:.1f} MB = {ratio:.2f}x the log (target <= "
        f"{TARGET_MEMORY_RATIO:g}x)"
    )
    print(f"wrote {RESULTS}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

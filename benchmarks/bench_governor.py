"""Latency of the on-line shot governor: ``ShotGovernor.update`` per call.

An on-board node calls ``update`` once per video frame; the budget is a median of at most 15
microseconds for ``smooth`` and 50 for the other policies (issue 17). This times calls one by
one (``time.perf_counter_ns`` around each, after 2 000 warm-up calls) for a requested close-up,
chase 30 m / 10 m, on a synthetic cyclist with the ``canopy`` scenario's noise (3 cm, 0.3 m in a
degraded episode, the receiver reporting its sigma), for each on-line policy, with the tools'
defaults (``TOOL_DEFAULTS``: the tracker-aware rule, KCF's reach, kf-cv) and, for comparison,
the paper's rule and radius (the case measured before issue 17, where the smooth policy zooms
out and back in), and writes ``benchmarks/results/governor.json``.

    .venv/bin/python benchmarks/bench_governor.py [--calls N]

Exit code 0 when every policy's median meets its target with the defaults, 1 otherwise.
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path

from benchkit import cpu_model, latency_stats, machine
from uavcine.experiments.scenarios import scenario
from uavcine.loop.config import SimulationConfig
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.feasibility import AdaptiveRMax
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.onboard.governor import ONLINE_POLICIES, ShotGovernor
from uavcine.util.io import write_json

TARGET_MEDIAN_US = {"smooth": 15.0, "fixed": 50.0, "fallback": 50.0, "probabilistic": 50.0}
PAPER = SimulationConfig(rule="paper", r_max=AdaptiveRMax())
FPS = 30.0
RESULTS = Path(__file__).parent / "results" / "governor.json"


def _time_calls(
    policy: str, calls: int, warmup: int, config: SimulationConfig | None = None
) -> tuple[list[int], dict[str, int]]:
    """Per-call latencies [ns] of ``calls`` updates after ``warmup`` untimed ones, and how
    often each reason came up."""
    sc = scenario("canopy")
    d = sc.draw(synthetic=1, duration_s=120.0, fps=FPS, seed=0)
    fixes = [(float(e), float(n), float(u)) for e, n, u in d.measured[0]]
    sig = [float(s) for s in d.sigma_t[0]]
    n = len(fixes)
    gov = ShotGovernor(
        ZENMUSE_Z30, ShotType.CU, sc.motion(MotionType.CHASE, 120.0), policy=policy,
        sigma=sc.sigma, config=config,
    )  # fmt: skip
    uav = (10.0, -20.0, 10.0)
    for k in range(warmup):
        gov.update(k / FPS, uav, fixes[k], sigma=sig[k])
    clock = time.perf_counter_ns
    out = [0] * calls
    reasons: dict[str, int] = {}
    gc.disable()  # a collection inside one timed call would measure the collector
    try:
        for k in range(warmup, warmup + calls):
            i = k % n
            if i == 0:
                gov.reset()
            start = clock()
            shot = gov.update(i / FPS, uav, fixes[i], sigma=sig[i])
            out[k - warmup] = clock() - start
            reasons[shot.reason] = reasons.get(shot.reason, 0) + 1
    finally:
        gc.enable()
    return out, reasons


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20_000)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    per_policy: dict[str, dict[str, object]] = {}
    paper: dict[str, dict[str, object]] = {}
    for p in ONLINE_POLICIES:
        n = args.calls if p == "smooth" else args.calls // 4
        ns, reasons = _time_calls(p, n, 2_000)
        per_policy[p] = {**latency_stats(ns), "reasons": reasons}
        ns, reasons = _time_calls(p, n, 2_000, PAPER)
        paper[p] = {**latency_stats(ns), "reasons": reasons}
    ok = all(per_policy[p]["median_us"] <= TARGET_MEDIAN_US[p] for p in ONLINE_POLICIES)  # type: ignore[operator]
    result = {
        "benchmark": "ShotGovernor.update",
        "calls": args.calls,
        "case": "chase 30 m / 10 m, CU requested, canopy noise, TOOL_DEFAULTS (kf-cv, rule "
        "tracker, kcf), Zenmuse Z30",
        "per_policy": per_policy,
        "paper_reading": {"case": "rule paper, adaptive R_max, kf-cv", "per_policy": paper},
        "target_median_us": TARGET_MEDIAN_US,
        "meets_target": ok,
        "cpu": cpu_model(),
        **machine(),
    }
    write_json(args.out, result)
    for p in ONLINE_POLICIES:
        st, sp = per_policy[p], paper[p]
        print(
            f"{p:14s} median {st['median_us']:7.2f} us  p99 {st['p99_us']:8.2f} us "
            f"(target {TARGET_MEDIAN_US[p]:g}); paper reading {sp['median_us']:7.2f} us"
        )
    print(f"targets: {'ok' if ok else 'MISSED'}; wrote {args.out}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

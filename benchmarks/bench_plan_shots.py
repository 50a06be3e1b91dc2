"""Time of ``uavcine check-plan --no-report`` for plans of many short shots (issue 19, item 2).

A plan's format allows 10^4 shots (:data:`uavcine.preflight.plans.MAX_SHOTS`); with shots of
0.04 s (one or two judged frames at 30 fps) the check's cost is its per-shot overhead, not its
frames. Plans of 10^3 and 10^4 such shots on the synthetic cyclist (chase, orbit and lateral
tracking in turn, one every 0.1 s) are written here, then what the command runs is timed in
process: the plan read and validated (:func:`uavcine.preflight.plans.load_plan`), the check
(:func:`uavcine.preflight.plan_check.check_plan`), the timeline and summary written
(:func:`uavcine.preflight.plan_output.write_check`) and the terminal summary
(:func:`uavcine.cli.plans.print_check`, to a null console): wall time per phase and the
process's CPU time (the machine is shared: CPU time moves less with the other load).
``--report`` also times the pictures and the page
(:func:`uavcine.report.plan.write_plan_report`) of the 10^3-shot plan.

Target: 10^4 short shots in under 60 s. Writes ``benchmarks/results/plan_shots.json`` with the
machine; exit code 0 when the target is met, 1 otherwise.

    .venv/bin/python benchmarks/bench_plan_shots.py [--repeats 3] [--report]
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse
import io
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

from rich.console import Console

from benchkit import cpu_model, machine
from uavcine.cli.plans import print_check
from uavcine.preflight.plan_check import check_plan
from uavcine.preflight.plan_output import write_check
from uavcine.preflight.plans import load_plan
from uavcine.report.plan import write_plan_report
from uavcine.util.io import write_json

RESULTS = Path(__file__).parent / "results" / "plan_shots.json"
SHOTS = (1_000, 10_000)
DURATION_S = 0.04  # shorter than two frames at 30 fps
STEP_S = 0.1  # one shot every 0.1 s: gaps between them, as a plan needs
TARGET_S = 60.0  # for 10^4 shots
MOTIONS = ("chase", "orbit", "lts")


def write_plan(path: Path, shots: int) -> None:
    """A plan of ``shots`` shots of :data:`DURATION_S` on the synthetic cyclist."""
    plan = {
        "target": {"synthetic": {"seed": 1, "duration": 1.0 + shots * STEP_S}},
        "estimator": {"fps": 30},
        "shots": [
            {
                "motion": MOTIONS[k % len(MOTIONS)],
                "shot": "LS",
                "start": round(0.5 + k * STEP_S, 6),
                "duration": DURATION_S,
            }
            for k in range(shots)
        ],
    }
    path.write_text(json.dumps(plan), encoding="utf-8")


def one_run(path: Path, out: Path, report: bool) -> dict[str, float]:
    """The phases of one ``check-plan --no-report`` [s] (and of the report, with ``report``)."""
    c0 = time.process_time()
    t0 = time.perf_counter()
    plan = load_plan(path)
    t1 = time.perf_counter()
    check = check_plan(plan)
    t2 = time.perf_counter()
    write_check(check, out)
    t3 = time.perf_counter()
    print_check(check, Console(file=io.StringIO(), width=160))
    t4 = time.perf_counter()
    phases = {"load_s": t1 - t0, "check_s": t2 - t1, "write_s": t3 - t2, "print_s": t4 - t3}
    phases["total_s"] = t4 - t0
    phases["cpu_s"] = time.process_time() - c0  # less sensitive to the machine's other load
    if report:
        c4 = time.process_time()
        write_plan_report(check, out)
        phases["report_s"] = time.perf_counter() - t4
        phases["report_cpu_s"] = time.process_time() - c4
    return phases


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs per plan size (median)")
    parser.add_argument("--report", action="store_true", help="also time the 10^3 plan's report")
    args = parser.parse_args(argv)
    info = machine()
    sizes = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in SHOTS:
            path = Path(tmp) / f"plan-{n}.json"
            write_plan(path, n)
            runs = [
                one_run(path, Path(tmp) / f"out-{n}-{k}", args.report and n == SHOTS[0])
                for k in range(args.repeats)
            ]
            median = {key: statistics.median(r[key] for r in runs) for key in runs[0]}
            sizes[str(n)] = {
                "shots": n,
                "runs": args.repeats,
                "median": {k: round(v, 3) for k, v in median.items()},
                "per_shot_ms": round(1e3 * median["total_s"] / n, 3),
                "all_total_s": [round(r["total_s"], 3) for r in runs],
            }
            line = ", ".join(f"{k} {v:.2f}" for k, v in median.items())
            print(f"{n} shots of {DURATION_S} s (median of {args.repeats}): {line}")
    total = sizes[str(SHOTS[-1])]["median"]["total_s"]
    ok = total < TARGET_S
    result = {
        "benchmark": "check-plan --no-report of plans of many short shots (in process)",
        "machine": {**info, "cpu_model": cpu_model(), "load_average_after": os.getloadavg()[0]},
        "shot_duration_s": DURATION_S,
        "sizes": sizes,
        "target_s": TARGET_S,
        "meets_target": ok,
    }
    write_json(RESULTS, result)
    print(f"{SHOTS[-1]} shots: {total:.1f} s (target < {TARGET_S:g} s); wrote {RESULTS}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

"""The zoom-step experiment (:mod:`uavcine.experiments.zoom_step`): does an OpenCV tracker search
about its box in pixels on a zoom step, or about the box rescaled about the image centre?

Prints, per tracker, zoom factor s and condition, the failures on frame t + 1 out of the valid
trials, the median |D| each hypothesis predicts, and the median distance of the tracker's box
from o_t and from s o_t (where it searched). Not a timing benchmark: it lives here because
benchmarks/ is the project's place for scripts that render and track (and is linted).

    .venv/bin/python benchmarks/zoom_step.py [--trials 12] [--trackers kcf csrt] [--json out.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

from uavcine.experiments.zoom_step import zoom_step_trials
from uavcine.util.io import write_json
from uavcine.vision import TRACKER_NAMES


def _fmt(v: float) -> str:
    return "-" if math.isnan(v) else f"{v:.0f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--trackers", nargs="+", default=list(TRACKER_NAMES))
    ap.add_argument("--trials", type=int, default=12)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    trials = zoom_step_trials(args.trackers, trials=args.trials, seed=args.seed)
    rows = trials.summary()
    print("| tracker | s | condition | failed | D pixels | D rescaled | box-o_t | box-s o_t |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r.tracker} | {r.zoom:.3f} | {r.condition} | {r.failures}/{r.trials} | "
            f"{_fmt(r.median_d_pixels_px)} | {_fmt(r.median_d_rescaled_px)} | "
            f"{_fmt(r.median_box_from_pixels_px)} | {_fmt(r.median_box_from_rescaled_px)} |"
        )
    if args.json is not None:
        clean = [
            {k: None if isinstance(v, float) and math.isnan(v) else v for k, v in row.items()}
            for row in map(dataclasses.asdict, rows)
        ]
        write_json(args.json, {"rows": clean, "trials": args.trials, "seed": args.seed})


if __name__ == "__main__":
    main()

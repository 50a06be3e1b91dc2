"""A plan check's per-shot summary and the JSON form of shots and intervals (``summary.json``)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from uavcine.model.shots import ShotType
from uavcine.preflight.fixes import Interval

__all__ = ["ShotCheck", "interval_json", "num", "shot_json"]


@dataclass(frozen=True, slots=True)
class ShotCheck:
    """Summary of one shot (frames are judged frames; the warm-up ones are not judged)."""

    index: int
    name: str
    motion: str
    shot_type: ShotType
    coverage: float
    start_s: float
    end_s: float
    frames: int
    warmup_frames: int
    infeasible_frames: int
    lost_frames: int
    min_margin: float | None
    mean_p_fail: float | None
    intervals: tuple[Interval, ...]


def num(value: float | None) -> float | None:
    """A JSON number (9 significant digits, stable), None for inf/nan/None."""
    if value is None or not math.isfinite(value):
        return None
    return float(f"{value:.9g}")


def shot_json(s: ShotCheck) -> dict[str, Any]:
    return {
        "index": s.index,
        "name": s.name,
        "motion": s.motion,
        "shot_type": s.shot_type.value,
        "coverage": s.coverage,
        "start_s": num(s.start_s),
        "end_s": num(s.end_s),
        "frames": s.frames,
        "warmup_frames": s.warmup_frames,
        "infeasible_frames": s.infeasible_frames,
        "feasible_fraction": num(1.0 - s.infeasible_frames / s.frames) if s.frames else None,
        "lost_frames": s.lost_frames,
        "min_margin": num(s.min_margin),
        "mean_p_fail": num(s.mean_p_fail),
        "intervals": [interval_json(iv) for iv in s.intervals],
    }


def interval_json(iv: Interval) -> dict[str, Any]:
    f = iv.fix
    return {
        "start_s": num(iv.start_s),
        "end_s": num(iv.end_s),
        "frames": iv.frames,
        "infeasible_frames": iv.infeasible_frames,
        "worst_margin": num(iv.worst_margin),
        "reason": iv.reason,
        "counts": iv.counts,
        "fix": {
            "shot_type": None if f.shot_type is None else f.shot_type.value,
            "distance_scale": num(f.distance_scale),
            "distance_m": num(f.distance_m),
            "planned_distance_m": num(f.planned_distance_m),
            "zoom_scales": None if f.zoom_scales is None else [num(v) for v in f.zoom_scales],
            "tracker_sensitivity": num(f.tracker_sensitivity),
            "deviation_m": num(f.deviation_m),
            "tolerance_m": num(f.tolerance_m),
            "note": f.note,
        },
    }

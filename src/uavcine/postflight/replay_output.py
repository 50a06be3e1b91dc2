"""The files of a replay: ``timeline.csv`` (or ``.parquet``) and ``summary.json``.

Columns are :func:`timeline_columns`; the summary lists the intervals where the recorded zoom
exceeded f_max (the tracker would likely have lost the subject there) and where each shot type
was feasible, as runs of frames merged across gaps of at most ``merge_gap_s``. Both are written
atomically (:func:`uavcine.util.io.atomic_path`) and depend only on the inputs.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from uavcine.model.shots import ShotType
from uavcine.postflight.replay import Replay
from uavcine.postflight.replay_pointing import pointing_summary
from uavcine.postflight.replay_why import reason_counts
from uavcine.util.io import write_json, write_table

__all__ = [
    "DEFAULT_MERGE_GAP_S",
    "runs",
    "summary",
    "timeline_columns",
    "uncertainty_summary",
    "write_replay",
]

#: Runs of frames at most this far apart [s] form one interval.
DEFAULT_MERGE_GAP_S = 0.5

_BASE = {
    "t_s": "time on the log's clock [s]",
    "t_utc_s": "Unix time (UTC) [s], empty when the log does not know UTC",
    "distance_m": "actual drone-to-subject distance [m] (smoothed tracks)",
    "x1_m": "drone position at t+1 in the predicted TCS, i (ahead) [m]",
    "x2_m": "... j (left) [m]",
    "x3_m": "... k (up) [m]",
    "heading_rad": "TCS heading: the subject's course [rad from east]",
    "q1_mps": "velocity deviation q_t in TCS axes: a filter's own one-frame prediction error "
    "(where the subject was minus where the camera aimed), the paper's readings' q, i [m/s]",
    "q2_mps": "... j [m/s]",
    "q3_mps": "... k [m/s]",
    "subject_speed_mps": "subject's horizontal speed [m/s]",
    "f_max_m": "the rule's f_max [m] for the recorded zoom, else for the tightest feasible "
    "shot type (the widest when none)",
    "r_max_px": "the rule's radius R of that zoom [px] (the tracker's reach, cut at the frame "
    "border, under the tracker rule)",
    "tightest_shot": "tightest feasible shot type, empty when none",
    "focal_used_m": "focal length recorded in the log [m], empty when not recorded",
    "coverage_used": "coverage the recorded focal length gives",
    "focal_m": "the focal length f_max_m is judged for [m] (the recorded one, else the shot "
    "type's f_s; clamped to the lens)",
    "prev_offset_per_m": "tracker rule: a_t = |o_t| / f_t, the box's offset at frame t per metre "
    "of focal length [px/m] (0 with the paper's rule and at a stretch's first frame)",
    "box_u_px": "tracker rule: the box at frame t (the logged subject's image in the camera as "
    "it pointed: the gimbal's pitch where logged), in frame t + 1's pixels, right of the "
    "principal point [px]",
    "box_v_px": "... below it [px]",
    "p_fail": "P(tracking failure) of that zoom: the estimator's predicted Gaussian on the image",
    "distance_pm95_m": "half-width of the distance's 95 % interval from the receivers' errors "
    "[m] (0: no receivers given, the fixes taken as exact)",
    "over_limit": "the recorded focal length exceeded f_max: the tracker would likely have "
    "lost the subject",
    "motion_like": "motion type the geometry resembles (heuristic, replay_motion.py)",
    "gimbal_pitch_rad": "the logged gimbal's pitch [rad, up positive], empty without attitude",
    "pointing_error_rad": "gimbal pitch minus the elevation of the line of sight to the "
    "subject [rad] (replay_pointing.py), empty without attitude",
    "drone_e_m": "drone, common ENU east [m]",
    "drone_n_m": "... north [m]",
    "drone_u_m": "... up [m]",
    "subject_e_m": "subject, common ENU east [m]",
    "subject_n_m": "... north [m]",
    "subject_u_m": "... up [m]",
}


def timeline_columns(shots: Sequence[ShotType]) -> dict[str, str]:
    """The timeline's columns in file order, with their meaning."""
    cols = dict(_BASE)
    for s in shots:
        cols[f"ok_{s.value}"] = f"{s.value} (coverage {s.coverage}) feasible: tracker and zoom"
    for s in shots:
        cols[f"held_{s.value}"] = (
            f"the tracker would hold {s.value} with a zoom that reaches its f_s (whatever "
            "this lens's range)"
        )
    for s in shots:
        cols[f"why_{s.value}"] = (
            f"why {s.value} is not feasible here: tracker, frame border, lens range (a fixed "
            "or narrow lens gives another shot type), zoom range, no data; empty if feasible"
        )
    for s in shots:
        cols[f"sure_{s.value}"] = (
            f"ok_{s.value} is the same at both ends of the distance's 95 % interval"
        )
    for s in shots:
        cols[f"f_s_{s.value}_m"] = f"focal length of {s.value} at the actual distance [m]"
    for s in shots:
        cols[f"f_max_{s.value}_m"] = f"the rule's f_max zoomed for {s.value} [m]"
    for s in shots:
        cols[f"p_fail_{s.value}"] = f"P(tracking failure) zoomed for {s.value}"
    return cols


def runs(t: np.ndarray, mask: np.ndarray, fps: float, merge_gap_s: float) -> list[tuple[int, int]]:
    """Index ranges [a, b] of True runs of ``mask`` (K,), merged across gaps <= ``merge_gap_s``
    [s] and never across a jump of the frame times ``t`` (K,) [s]: rows adjacent in the
    timeline but from two stretches are two runs (the frames between them were not replayed)."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    step = np.diff(t[idx])
    contiguous = np.diff(idx) == 1
    close = contiguous | (step <= merge_gap_s + 1.0 / fps + 1e-9)
    joined = close & _same_stretch(t, idx, fps)
    cuts = np.flatnonzero(~joined)
    starts = np.concatenate([[0], cuts + 1])
    ends = np.concatenate([cuts, [idx.size - 1]])
    return [(int(idx[a]), int(idx[b])) for a, b in zip(starts, ends, strict=True)]


def _same_stretch(t: np.ndarray, idx: np.ndarray, fps: float) -> np.ndarray:
    """For consecutive True indices: no frame-time jump between them (same stretch)."""
    jump = np.concatenate([[0], np.cumsum(np.diff(t) > 1.5 / fps)])
    return jump[idx[1:]] == jump[idx[:-1]]


def _num(v: float) -> float | None:
    return float(f"{v:.9g}") if math.isfinite(v) else None


def _why(fills: int, frames: int, rule: str) -> str:
    none_left = (
        "no search radius left (R = 0: the subject fills the frame, or its box is at the border)"
        if rule == "tracker"
        else "zoomed in so far that the subject fills the frame: no search radius left (R_max = 0)"
    )
    moves = (
        "the subject's image moves further than the tracker's reach from its previous box"
        if rule == "tracker"
        else "the subject's deviation from the prediction moves it beyond R_max in one frame"
    )
    if fills == frames:
        return none_left
    if fills == 0:
        return moves
    return f"{fills} frame(s): {none_left}; the others: {moves}"


def uncertainty_summary(rep: Replay) -> dict[str, Any]:
    """The summary's ``uncertainty`` block: the receivers, the relative sigma per axis [m], the
    distance's median 95 % half-width [m], the share of frame-shot verdicts that are sure and a
    one-line ``statement``; without receivers a note that the fixes were taken as exact."""
    tl = rep.timeline
    rx = rep.options.receivers()
    if rx is None:
        return {
            "note": "no receivers given (--drone-receiver, --subject-receiver): the fixes are "
            "taken as exact, so no distance interval and every verdict counts as sure"
        }
    sure = np.stack([tl[f"sure_{s.value}"] for s in rep.shots])
    half = float(np.median(tl["distance_pm95_m"]))
    share = float(np.mean(sure))
    return {
        "drone_receiver": rx.drone,
        "subject_receiver": rx.subject,
        "relative_sigma_m": [_num(float(v)) for v in rx.sigma],
        "distance_pm95_median_m": _num(half),
        "sure_fraction": _num(share),
        "statement": (
            f"with the drone's {rx.drone} and the subject's {rx.subject} receivers the distance "
            f"is known to +-{half:.1f} m (95 %, median); {share:.1%} of the frame-by-shot "
            "verdicts are the same across that interval (the rest could flip: the lens's range "
            "at the distance, not the tracker, decides them)"
        ),
    }


def summary(rep: Replay, merge_gap_s: float = DEFAULT_MERGE_GAP_S) -> dict[str, Any]:
    """The JSON summary of a replay (no paths beyond the file names, no clock: byte-stable)."""
    tl = rep.timeline
    t = tl["t_s"]
    fps = rep.options.fps
    over = []
    for a, b in runs(t, tl["over_limit"], fps, merge_gap_s):
        sl = slice(a, b + 1)
        with np.errstate(divide="ignore"):  # f_max = 0: the ROI fills the frame
            ratio = tl["focal_used_m"][sl] / tl["f_max_m"][sl]
        frames = tl["over_limit"][sl]
        fills = int(np.count_nonzero(frames & (tl["f_max_m"][sl] == 0)))
        over.append(
            {
                "start_s": _num(float(t[a])),
                "end_s": _num(float(t[b])),
                "frames": int(np.count_nonzero(frames)),
                "frames_subject_fills_frame": fills,
                "worst_focal_over_f_max": _num(float(np.nanmax(ratio))),
                "max_p_fail": _num(float(np.max(tl["p_fail"][sl][frames]))),
                "note": "the tracker would likely have lost the subject here",
                "why": _why(fills, int(np.count_nonzero(frames)), rep.options.rule),
            }
        )
    shots = []
    for s in rep.shots:
        ok = tl[f"ok_{s.value}"]
        shots.append(
            {
                "shot_type": s.value,
                "feasible_frames": int(np.count_nonzero(ok)),
                "feasible_fraction": _num(float(np.mean(ok))),
                "held_with_zoom_fraction": _num(float(np.mean(tl[f"held_{s.value}"]))),
                "why_frames": reason_counts(tl[f"why_{s.value}"]),
                "sure_fraction": _num(float(np.mean(tl[f"sure_{s.value}"]))),
                "mean_p_fail": _num(float(np.mean(tl[f"p_fail_{s.value}"]))),
                "intervals": [
                    {"start_s": _num(float(t[a])), "end_s": _num(float(t[b]))}
                    for a, b in runs(t, ok, fps, merge_gap_s)
                ],
            }
        )
    motions = []
    labels = tl["motion_like"]
    change = np.flatnonzero((labels[1:] != labels[:-1]) | (np.diff(t) > 1.5 / fps)) + 1
    for a, b in zip([0, *change.tolist()], [*change.tolist(), t.size], strict=True):
        if b - a >= round(fps):  # segments of at least 1 s
            motions.append(
                {
                    "start_s": _num(float(t[a])),
                    "end_s": _num(float(t[b - 1])),
                    "motion": str(labels[a]),
                }
            )
    opt = rep.options
    return {
        "flight": rep.log.path.name,
        "format": rep.log.format,
        "subject": rep.subject_source,
        "clock": rep.clock,
        "assumptions": list(rep.assumptions),
        "warnings": list(rep.warnings),
        "notes": [*rep.log.notes, *rep.notes],
        "camera": opt.camera.name,
        "fps": opt.fps,
        "offset_s": opt.offset_s,
        "q_estimator": opt.q_estimator,
        "rule": opt.rule,
        "tracker": opt.tracker if opt.r_max is None else repr(opt.r_max),
        "sigma_m": opt.sigma,
        "uav_sigma_m": opt.sigma if opt.uav_sigma is None else opt.uav_sigma,
        "max_gap_s": opt.max_gap_s,
        "target_radius_m": opt.target_radius,
        "frames": int(t.size),
        "duration_s": _num(float(t.size / fps)),
        "stretches": [{"start_s": _num(a), "end_s": _num(b)} for a, b in rep.stretches],
        "focal_recorded": rep.has_focal,
        "over_limit_frames": rep.over_limit_frames,
        "over_limit": over,
        "exit_code": rep.exit_code,
        "mean_p_fail": _num(float(np.mean(tl["p_fail"]))),
        "distance_m": {
            "min": _num(float(np.min(tl["distance_m"]))),
            "median": _num(float(np.median(tl["distance_m"]))),
            "max": _num(float(np.max(tl["distance_m"]))),
        },
        "uncertainty": uncertainty_summary(rep),
        "pointing": pointing_summary(tl, None if rep.log.gimbal is None else rep.log.gimbal.source),
        "shots": shots,
        "motions": motions,
    }


def write_timeline(rep: Replay, path: str | os.PathLike[str]) -> Path:
    """The timeline, atomically (:func:`uavcine.util.io.write_table`): Parquet if the name ends
    in ``.parquet``, else CSV (NaN as an empty cell)."""
    return write_table(rep.timeline, list(timeline_columns(rep.shots)), path, nan="")


def write_replay(
    rep: Replay,
    out_dir: str | os.PathLike[str],
    *,
    timeline: str = "timeline.csv",
    merge_gap_s: float = DEFAULT_MERGE_GAP_S,
) -> dict[str, Path]:
    """Write the timeline and ``summary.json`` into ``out_dir``; returns name -> path."""
    out = Path(out_dir)
    paths = {"timeline": write_timeline(rep, out / timeline)}
    write_json(out / "summary.json", summary(rep, merge_gap_s))
    paths["summary"] = out / "summary.json"
    return paths

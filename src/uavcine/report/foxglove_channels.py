"""Which timeline columns go on which Foxglove channel (:mod:`uavcine.report.foxglove`), for a
replay (``uavcine replay --mcap``) and for a plan check (``uavcine check-plan --mcap``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from uavcine.postflight.replay import Replay
from uavcine.postflight.replay_tracker import tracker_agreement
from uavcine.preflight.plan_result import PlanCheck
from uavcine.report.foxglove import Channel, Overlay, clock_ns, write_mcap

__all__ = ["write_check_mcap", "write_replay_mcap"]

_OVERLAY = Overlay("box_u_px", "box_v_px", "r_max_px", "verdict_ok", "label", "focal_m")


def _labels(
    shot: np.ndarray, focal_m: np.ndarray, f_max_m: np.ndarray, ok: np.ndarray
) -> list[str]:
    return [
        f"{s or '-'} {'ok' if k else 'LOSS?'} f {f * 1e3:.0f} / f_max {m * 1e3:.0f} mm"
        for s, f, m, k in zip(
            shot.tolist(), focal_m.tolist(), f_max_m.tolist(), ok.tolist(), strict=True
        )
    ]


def write_replay_mcap(
    rep: Replay, path: str | Path, *, schedule: Mapping[str, np.ndarray] | None = None
) -> Path:
    """The replay's timeline as MCAP (:mod:`uavcine.report.foxglove`) on the log's clock
    (``t_s + utc_offset_s``: a ROS 2 bag's own clock), with the governed zoom of ``schedule``
    (:data:`uavcine.postflight.replay_govern.SCHEDULE_COLUMNS`, its rows the timeline's)."""
    tl = dict(rep.timeline)
    verdict = {
        "t_s": "t_s",
        "f_max_m": "f_max_m",
        "focal_m": "focal_m",
        "focal_used_m": "focal_used_m",
        "p_fail": "p_fail",
        "over_limit": "over_limit",
        "tightest_shot": "tightest_shot",
        "r_max_px": "r_max_px",
        "distance_m": "distance_m",
    }
    agreement = tracker_agreement(rep)
    if agreement is not None:
        tl["tracker_lost"] = agreement[0]
        verdict["tracker_lost"] = "tracker_lost"
    channels = [Channel("/uavcine/verdict", "uavcine.Verdict", verdict)]
    for s in rep.shots:
        v = s.value
        fields = {
            "f_s_m": f"f_s_{v}_m",
            "f_max_m": f"f_max_{v}_m",
            "p_fail": f"p_fail_{v}",
            "feasible": f"ok_{v}",
        }
        channels.append(Channel(f"/uavcine/shot/{v}", "uavcine.ShotVerdict", fields))
    if schedule is not None:
        if not np.array_equal(schedule["t_s"], tl["t_s"]):
            raise ValueError("the zoom schedule's rows are not the timeline's")
        gov = {c: c for c in schedule if c != "t_s"}
        tl.update({f"gov_{c}": np.asarray(schedule[c]) for c in gov})
        channels.append(
            Channel("/uavcine/governor", "uavcine.Governor", {c: f"gov_{c}" for c in gov})
        )
    # The main columns judge the recorded zoom where recorded, else the tightest feasible type.
    recorded = np.isfinite(tl["focal_used_m"])
    tl["verdict_ok"] = np.where(recorded, ~tl["over_limit"], tl["tightest_shot"] != "")
    shot = np.where(recorded, "rec", tl["tightest_shot"])
    tl["label"] = np.array(_labels(shot, tl["focal_m"], tl["f_max_m"], tl["verdict_ok"]))
    meta = {
        "flight": rep.log.path.name,
        "format": rep.log.format,
        "subject": rep.subject_source,
        "clock": "log + utc_offset_s" if rep.log.utc_offset_s is not None else "log",
        "rule": rep.options.rule,
        "tracker": rep.options.tracker,
        "camera": rep.options.camera.name,
        "notes": "\n".join((*rep.log.notes, *rep.notes)),
    }
    return write_mcap(
        path,
        clock_ns(tl["t_s"], rep.log.utc_offset_s),
        tl,
        channels,
        camera=rep.options.camera,
        overlay=_OVERLAY,
        metadata=meta,
    )


def write_check_mcap(check: PlanCheck, path: str | Path) -> Path:
    """A plan check's timeline as MCAP (:mod:`uavcine.report.foxglove`) on the plan's time:
    the planned shot's f_s, f_max, P(failure) and verdict, its governed zoom with ``--govern``."""
    tl = dict(check.timeline)
    verdict = {
        c: c
        for c in (
            "t_s",
            "shot",
            "shot_type",
            "f_s_m",
            "f_max_m",
            "margin",
            "focal_m",
            "p_fail",
            "feasible",
            "reason",
            "lost",
            "tightest",
            "r_max_px",
            "distance_m",
        )
    }
    channels = [Channel("/uavcine/verdict", "uavcine.PlanVerdict", verdict)]
    gov = [c for c in tl if c.startswith("governed_")]
    if gov:
        channels.append(Channel("/uavcine/governor", "uavcine.Governor", {c: c for c in gov}))
    tl["verdict_ok"] = np.asarray(tl["feasible"], dtype=bool)
    tl["label"] = np.array(_labels(tl["shot_type"], tl["focal_m"], tl["f_max_m"], tl["verdict_ok"]))
    camera = check.plan.camera.build()
    meta = {"plan": Path(check.plan.source).name, "target": check.target_name, "clock": "plan"}
    return write_mcap(
        path,
        clock_ns(tl["t_s"], None),
        tl,
        channels,
        camera=camera,
        overlay=_OVERLAY,
        metadata=meta,
    )

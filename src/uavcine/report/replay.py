"""Pictures of a replayed flight: a timeline, a top-down map and one self-contained HTML page.

* **Timeline** (:func:`timeline_figure`): the drone-to-subject distance and the subject's speed;
  the band of shot types over time (y = widest..tightest) saying why each is or is not feasible
  (the timeline's ``why_<type>``: the tracker, the frame border, the lens or zoom range, no
  data);
  f_max (the rule's) against the focal length recorded in the log, on a log axis with the lens's
  zoom range, and P(failure) of that zoom on a second axis; frames where the recorded zoom was
  over the limit shaded red on every panel; with ``--govern`` the governed shot and focal
  length dashed. The time axis is the log's clock.
* **Map** (:func:`map_figure`): east/north in the replay's common ENU frame, the drone's and the
  subject's smoothed paths over the replayed frames, over-limit frames in red.
* **HTML** (:func:`write_replay_report`): both PNGs inlined, the summary tables (per shot type
  the share the lens frames and the share feasible: :mod:`uavcine.report.replay_shots`), the
  governed schedule, the motion summary and the notes saying how the files were read and what
  was assumed. Built with :mod:`uavcine.report.kit`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from uavcine.postflight.replay import Replay
from uavcine.postflight.replay_output import DEFAULT_MERGE_GAP_S, runs, summary
from uavcine.report import palette
from uavcine.report.governed import schedule_verdict
from uavcine.report.kit import (
    PLAN_CSS,
    draw_lens_limits,
    esc,
    figure,
    mpl_text,
    page,
    png_bytes,
    table,
    write_files,
)
from uavcine.report.replay_shots import lens_note, shot_shares
from uavcine.util.io import write_text

__all__ = ["map_figure", "timeline_figure", "write_replay_report"]

_BAD = palette.INFEASIBLE
_DRONE = "#4e79a7"
_SUBJECT = "#222222"
_GOVERNED = palette.GOVERNED


def _shade(ax: Any, rep: Replay) -> None:
    tl = rep.timeline
    for a, b in runs(tl["t_s"], tl["over_limit"], rep.options.fps, DEFAULT_MERGE_GAP_S):
        ax.axvspan(tl["t_s"][a], tl["t_s"][b], color=_BAD, alpha=0.2, lw=0)


def _gapped(t: np.ndarray, v: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """NaN between stretches, so that lines do not join across them."""
    cut = np.flatnonzero(np.diff(t) > 1.5 / fps) + 1
    return np.insert(t, cut, np.nan), np.insert(v.astype(float), cut, np.nan)


def timeline_figure(rep: Replay, schedule: Mapping[str, np.ndarray] | None = None) -> Figure:
    """The timeline of a replay (module docstring), 12 x 7.5 in; with ``schedule`` (``replay
    --govern``'s zoom schedule) the governed focal length too."""
    fig = Figure(figsize=(12, 7.5), layout="constrained")
    ax_d, ax_band, ax_f = fig.subplots(
        3, 1, sharex=True, gridspec_kw={"height_ratios": [1.2, 1.6, 2.2]}
    )
    tl = rep.timeline
    fps = rep.options.fps
    t = tl["t_s"]
    for ax in (ax_d, ax_band, ax_f):
        _shade(ax, rep)
    ax_d.plot(*_gapped(t, tl["distance_m"], fps), color=_DRONE, lw=1.2, label="distance [m]")
    ax_d.set_ylabel("distance [m]")
    ax_s = ax_d.twinx()
    ax_s.plot(
        *_gapped(t, tl["subject_speed_mps"], fps), color="grey", lw=0.8, label="subject speed"
    )
    ax_s.set_ylabel("subject speed [m/s]", color="grey")
    h1, _ = ax_d.get_legend_handles_labels()
    h2, l2 = ax_s.get_legend_handles_labels()
    ax_s.legend(h1 + h2, ["drone-subject distance", *l2], loc="upper left", fontsize=7, ncols=2)
    over = rep.over_limit_frames
    status = (
        f"recorded zoom over the tracker limit in {over} frames (red)"
        if over
        else ("recorded zoom within the limit" if rep.has_focal else "no zoom recorded")
    )
    ax_d.set_title(
        mpl_text(f"{rep.log.path.name} ({rep.log.format}): {status}"), loc="left", fontsize=10
    )

    # Why each shot type is (not) feasible (the timeline's why_<type>,
    # uavcine.postflight.replay_why): the tracker, the frame border, the lens (or zoom) range.
    lens_reason = "lens range" if lens_note(rep.options.camera) else "zoom range"
    lanes = (
        ("", palette.FEASIBLE, "feasible"),
        ("tracker", palette.TRACKER, "tracker (f_max < f_s: a zoom would not help)"),
        ("frame border", palette.BORDER, "frame border (no search radius left)"),
        (lens_reason, palette.LENS, f"{lens_reason}: the tracker would hold it with a zoom"),
        ("no data", palette.NO_DATA, "no judgement / not replayed"),
    )
    cmap = ListedColormap([c for _, c, _ in lanes])
    shots = rep.shots
    cam = rep.options.camera
    codes = np.stack(
        [
            np.select([tl[f"why_{s.value}"] == r for r, _, _ in lanes], range(len(lanes)), 0)
            for s in shots
        ]
    ).astype(float)
    y_edges = np.arange(len(shots) + 1) - 0.5
    cut = np.flatnonzero(np.diff(t) > 1.5 / fps) + 1
    for idx in np.split(np.arange(t.size), cut):
        if idx.size == 0:
            continue
        edges = np.concatenate([t[idx] - 0.5 / fps, [t[idx[-1]] + 0.5 / fps]])
        ax_band.pcolormesh(
            edges,
            y_edges,
            codes[:, idx],
            cmap=cmap,
            vmin=-0.5,
            vmax=len(lanes) - 0.5,
            shading="flat",
        )
    if schedule is not None:
        rank = np.array([[s.value for s in shots].index(v) for v in schedule["governed_shot"]])
        ax_band.plot(*_gapped(t, rank, fps), color=_GOVERNED, lw=1.0, ls="--")
    ax_band.set_yticks(range(len(shots)), [s.value for s in shots])
    ax_band.set_ylim(-0.5, len(shots) - 0.5)
    ax_band.set_ylabel("shot type")
    handles: list[Any] = [Patch(facecolor=c, edgecolor="0.6", lw=0.5, label=n) for _, c, n in lanes]
    if schedule is not None:
        handles.append(Line2D([], [], color=_GOVERNED, lw=1.0, ls="--", label="governed shot"))
    ax_band.legend(
        handles=handles, loc="lower left", bbox_to_anchor=(0.0, 1.0), ncols=len(handles),
        fontsize=7, frameon=False, borderaxespad=0.1,
    )  # fmt: skip

    f_max = np.where(np.isfinite(tl["f_max_m"]), tl["f_max_m"], np.nan) * 1e3
    ax_f.plot(
        *_gapped(t, f_max, fps),
        color="#f28e2b",
        lw=1.0,
        label=f"f_max (rule {rep.options.rule}; off the top: > 100x the lens's longest)",
    )
    if rep.has_focal:
        ax_f.plot(
            *_gapped(t, tl["focal_used_m"] * 1e3, fps),
            color="black",
            lw=1.4,
            label="focal length used (log)",
        )
    if schedule is not None:
        ax_f.plot(
            *_gapped(t, np.asarray(schedule["governed_focal_m"]) * 1e3, fps),
            color=_GOVERNED,
            lw=1.2,
            ls="--",
            label="governed focal length (zoom_schedule.csv)",
        )
    draw_lens_limits(ax_f, cam)
    ax_f.set_yscale("log")
    # f_max is +inf or astronomically large where the subject barely deviates: show the range
    # around the lens, where the decision is.
    ax_f.set_ylim(cam.focal_min * 1e3 / 3, cam.focal_max * 1e3 * 100)
    ax_f.set_ylabel("focal length [mm]")
    ax_f.set_xlabel(
        "time on the log's clock [s]"
        + (" (the subject's track aligned by UTC)" if rep.clock == "utc" else "")
    )
    ax_p = ax_f.twinx()
    ax_p.plot(*_gapped(t, tl["p_fail"], fps), color="#b07aa1", lw=0.8, label="P(failure)")
    ax_p.set_ylim(0, 1)
    ax_p.set_ylabel("P(failure)", color="#b07aa1")
    h1, l1 = ax_f.get_legend_handles_labels()
    h2, l2 = ax_p.get_legend_handles_labels()
    ax_p.legend(h1 + h2, l1 + l2, loc="lower right", fontsize=8, framealpha=0.95)
    return fig


def map_figure(rep: Replay) -> Figure:
    """Top-down map of the replayed frames (module docstring), 8 x 8 in."""
    fig = Figure(figsize=(8, 8), layout="constrained")
    ax = fig.subplots()
    tl = rep.timeline
    fps = rep.options.fps
    t = tl["t_s"]
    ax.plot(
        _gapped(t, tl["subject_e_m"], fps)[1],
        _gapped(t, tl["subject_n_m"], fps)[1],
        color=_SUBJECT,
        lw=1.6,
        label=f"subject ({mpl_text(rep.subject_source)})",
        zorder=4,
    )
    ax.plot(
        _gapped(t, tl["drone_e_m"], fps)[1],
        _gapped(t, tl["drone_n_m"], fps)[1],
        color=_DRONE,
        lw=1.0,
        label="drone",
        zorder=3,
    )
    ax.plot(tl["subject_e_m"][0], tl["subject_n_m"][0], "o", color=_SUBJECT, zorder=5)
    ax.plot(tl["drone_e_m"][0], tl["drone_n_m"][0], "o", color=_DRONE, zorder=5, label="start")
    bad = tl["over_limit"]
    if bad.any():
        ax.plot(
            tl["drone_e_m"][bad],
            tl["drone_n_m"][bad],
            ".",
            color=_BAD,
            ms=3,
            label="zoom over the limit",
            zorder=6,
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title(mpl_text(rep.log.path.name), loc="left", fontsize=10)
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, lw=0.3)
    return fig


def _html(
    rep: Replay,
    s: dict[str, Any],
    timeline_png: bytes,
    map_png: bytes,
    governed: Mapping[str, Any] | None = None,
) -> str:
    over = s["over_limit"]
    status = (
        f"the recorded zoom exceeded f_max in {s['over_limit_frames']} frames "
        f"({len(over)} interval(s)): the tracker would likely have lost the subject there "
        "(exit code 1)"
        if over
        else (
            "the recorded zoom stayed within f_max (exit code 0)"
            if s["focal_recorded"]
            else "the log records no focal length: feasibility only (exit code 0)"
        )
    )
    shares = {x.shot_type: x for x in shot_shares(rep)}
    shot_rows = [
        (
            x["shot_type"],
            f"{shares[x['shot_type']].lens_fraction:.1%}",
            x["feasible_frames"],
            f"{x['feasible_fraction']:.1%}",
            f"{x['held_with_zoom_fraction']:.1%}",
            ", ".join(f"{iv['start_s']:.1f}-{iv['end_s']:.1f}" for iv in x["intervals"][:8])
            + (" ..." if len(x["intervals"]) > 8 else ""),
        )
        for x in s["shots"]
    ]
    over_rows = [
        (
            f"{iv['start_s']:.2f}-{iv['end_s']:.2f} s",
            iv["frames"],
            f"{iv['worst_focal_over_f_max']:.2f}x" if iv["worst_focal_over_f_max"] else "n/a",
        )
        for iv in over
    ]
    motion_rows = [(f"{m['start_s']:.1f}-{m['end_s']:.1f} s", m["motion"]) for m in s["motions"]]
    seconds: dict[str, float] = {}
    stretches: dict[str, int] = {}
    for m in s["motions"]:
        seconds[m["motion"]] = seconds.get(m["motion"], 0.0) + m["end_s"] - m["start_s"]
        stretches[m["motion"]] = stretches.get(m["motion"], 0) + 1
    motion_summary = [
        (name, f"{seconds[name]:.0f} s", stretches[name])
        for name in sorted(seconds, key=lambda n: -seconds[n])
    ]
    dist = s["distance_m"]
    body = [
        f"<h1>Flight replay: {esc(s['flight'])}</h1>",
        f'<p class="{"bad" if over else "ok"}"><b>{esc(status)}</b></p>',
        *(f'<p class="bad"><b>Assumed:</b> {esc(a)}</p>' for a in s["assumptions"]),
        *(f'<p class="bad"><b>Warning:</b> {esc(w)}</p>' for w in s["warnings"]),
        f"<p>Pointing: {esc(_pointing_line(s['pointing']))}</p>",
        f"<p>How sure: {esc(s['uncertainty'].get('statement', s['uncertainty'].get('note')))}</p>",
        f"<p>Read as {esc(s['format'])}; subject: {esc(s['subject'])}; aligned on "
        f"{esc('UTC' if s['clock'] == 'utc' else 'the log clock')} (offset {s['offset_s']:g} s). "
        f"Camera: {esc(s['camera'])}. {s['fps']:g} fps, rule {esc(s['rule'])}, radius model "
        f"{esc(s['tracker'])}, estimator {esc(s['q_estimator'])} (sigma {s['sigma_m']:g} m; "
        f"mean P(failure) {s['mean_p_fail']:.3f}), subject "
        f"radius {s['target_radius_m']:g} m. {s['frames']} frames judged; distance "
        f"{dist['min']:.1f} / {dist['median']:.1f} / {dist['max']:.1f} m (min / median / max)."
        "</p>",
        "<h2>How the files were read, what was assumed</h2>",
        "<ul>" + "".join(f"<li>{esc(n)}</li>" for n in s["notes"]) + "</ul>",
        "<h2>Shot types</h2>",
        *([f'<p class="bad">{esc(note)}</p>'] if (note := lens_note(rep.options.camera)) else []),
        table(
            (
                "shot type",
                "lens frames it",
                "feasible frames",
                "feasible (lens and tracker)",
                "tracker holds it with a zoom",
                "feasible intervals [s]",
            ),
            shot_rows,
            num_from=None,
            sep="",
        ),
        '<p class="note">"Lens frames it": the lens reaches the shot type\'s focal length at the '
        'distance flown. "Feasible": and the tracker would hold the subject there too (which shot '
        'type this lens gave). "With a zoom": the tracker would hold it with a lens that reaches '
        "the type's focal length, whatever this lens's range (which shot types a zoom could "
        "have given).</p>",
    ]
    if governed is not None:
        body.append(schedule_html(governed))
    if over_rows:
        body += [
            "<h2>Recorded zoom over the tracker limit</h2>",
            table(("interval", "frames", "worst f / f_max"), over_rows, num_from=None, sep=""),
        ]
    body += [
        "<h2>Timeline</h2>",
        figure("timeline.png", timeline_png, "distance, feasible shot types, f_max and the zoom"),
        "<h2>Map</h2>",
        figure("map.png", map_png, "drone and subject in the common ENU frame"),
        "<h2>Motion the geometry resembles (heuristic)</h2>",
        table(("motion", "time", "stretches of 1 s or more"), motion_summary, num_from=1, sep=""),
        f"<details><summary>all {len(motion_rows)} stretches</summary>"
        + table(("interval", "motion"), motion_rows, num_from=None, sep="")
        + "</details>",
    ]
    return page(f"Flight replay: {s['flight']}", body, css=PLAN_CSS)


def schedule_html(s: Mapping[str, Any]) -> str:
    """``replay --govern``'s section of report.html (the summary's ``governor`` block of
    :func:`uavcine.postflight.replay_govern.schedule_summary`)."""
    return (
        f"<h2>Governed zoom schedule ({esc(s['policy'])}, {esc(s['requested'])} requested)</h2>"
        f"<p><b>{esc(schedule_verdict(s))}</b></p>"
        '<p class="note">zoom_schedule.csv has the governed focal length frame by frame; the '
        "timeline draws it dashed.</p>"
    )


def write_replay_report(
    rep: Replay,
    out_dir: str | os.PathLike[str],
    *,
    merge_gap_s: float = DEFAULT_MERGE_GAP_S,
    governed: tuple[Mapping[str, np.ndarray], Mapping[str, Any]] | None = None,
) -> dict[str, Path]:
    """Write ``timeline.png``, ``map.png`` and ``report.html`` (self-contained) atomically;
    returns ``timeline_png``, ``map_png``, ``html`` -> path. ``governed``: ``replay --govern``'s
    zoom schedule (:func:`uavcine.postflight.replay_govern.zoom_schedule`) and its summary
    (:func:`~uavcine.postflight.replay_govern.schedule_summary`), drawn and told on the page."""
    out = Path(out_dir)
    schedule, block = governed if governed is not None else (None, None)
    t_png = png_bytes(timeline_figure(rep, schedule))
    m_png = png_bytes(map_figure(rep))
    written = write_files(out, {"timeline.png": t_png, "map.png": m_png})
    html_path = out / "report.html"
    write_text(html_path, _html(rep, summary(rep, merge_gap_s), t_png, m_png, block))
    return {
        "timeline_png": written["timeline.png"],
        "map_png": written["map.png"],
        "html": html_path,
    }


def _pointing_line(p: dict[str, object]) -> str:
    """The summary's pointing block in one sentence."""
    if "note" in p:
        return str(p["note"])
    return (
        f"the gimbal ({p['source']}) points a median {p['median_abs_error_deg']:.1f} deg (in "
        f"elevation) from the line of sight to the subject; over {p['threshold_deg']:g} deg in "
        f"{float(p['frames_over_fraction']):.0%} of {p['frames']} frames"  # type: ignore[arg-type]
    )

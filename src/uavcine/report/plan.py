"""Pictures of a plan check: a timeline, a top-down map and one self-contained HTML page.

* **Timeline** (:func:`timeline_figure`): the planned shots as coloured bars; the band of
  feasible shot types over time (y = ELS..CU, shaded where feasible, the planned type drawn as a
  line); f_s against f_max on a log axis with the lens's zoom range; infeasible intervals shaded
  red on every panel.
* **Map** (:func:`map_figure`): east/north in the trajectory's world frame, the target's track over
  the plan, the UAV's commanded path per shot, infeasible frames in red on both.
* **HTML** (:func:`write_plan_report`): both PNGs inlined as base64 and the summary tables; no
  external URLs, scripts or fonts, so it opens anywhere offline. Built with
  :mod:`uavcine.report.kit`.

Figures are :class:`matplotlib.figure.Figure` objects (no pyplot, no global state) and PNGs are
:func:`uavcine.report.kit.png_bytes` (no metadata), so the bytes depend only on the check (and
the matplotlib version).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from mpl_toolkits.axes_grid1.anchored_artists import (  # type: ignore[import-untyped]
    AnchoredSizeBar,
)

from uavcine.model.shots import SHOT_TYPES
from uavcine.planning.plan_check import PlanCheck
from uavcine.report.kit import (
    PLAN_CSS,
    data_uri,
    draw_lens_limits,
    esc,
    page,
    png_bytes,
    table,
    write_files,
)
from uavcine.util.io import write_text

__all__ = [
    "FixGroup",
    "fold_fixes",
    "map_figure",
    "png_bytes",
    "timeline_figure",
    "write_plan_report",
]

_PALETTE = (
    "#4e79a7",
    "#f28e2b",
    "#76b7b2",
    "#edc948",
    "#b07aa1",
    "#9c755f",
    "#bab0ac",
    "#59a14f",
)
_BAD = "#e15759"


#: Shots named on the pictures: beyond this many the names overlap into a smear, and a
#: legend entry or a label per shot made the report of a plan of 10^3 shots take minutes.
MAX_LABELLED_SHOTS = 40


def _colour(i: int) -> str:
    return _PALETTE[i % len(_PALETTE)]


def _intervals(check: PlanCheck) -> list[tuple[float, float]]:
    return [(iv.start_s, iv.end_s) for s in check.shots for iv in s.intervals]


def timeline_figure(check: PlanCheck) -> Figure:
    """The timeline of a check (module docstring), 12 x 7.5 in."""
    fig = Figure(figsize=(12, 7.5), layout="constrained")
    ax_shots, ax_band, ax_f = fig.subplots(
        3, 1, sharex=True, gridspec_kw={"height_ratios": [0.7, 1.8, 2.2]}
    )
    tl = check.timeline
    fps = check.fps
    bad = _intervals(check)
    for ax in (ax_shots, ax_band, ax_f):
        for a, b in bad:
            ax.axvspan(a, b, color=_BAD, alpha=0.18, lw=0)

    # Shots as bars.
    labelled = len(check.shots) <= MAX_LABELLED_SHOTS
    for s in check.shots:
        ax_shots.broken_barh(
            [(s.start_s, s.end_s - s.start_s)], (0.1, 0.8), color=_colour(s.index), alpha=0.85
        )
        if not labelled:
            continue
        ax_shots.text(
            (s.start_s + s.end_s) / 2,
            0.5,
            f"{s.name}\n{s.motion} {s.shot_type.value}",
            ha="center",
            va="center",
            fontsize=8,
            clip_on=True,
        )
    ax_shots.set_ylim(0, 1)
    ax_shots.set_yticks([])
    ax_shots.set_title(
        f"{Path(check.plan.source).name}: "
        + ("feasible throughout" if check.feasible else f"{len(bad)} infeasible interval(s) (red)"),
        loc="left",
        fontsize=10,
    )

    # Band of feasible shot types, per shot so that gaps stay empty.
    cmap = ListedColormap(["#f0f0f0", "#8cc084"])
    y_edges = np.arange(len(SHOT_TYPES) + 1) - 0.5
    for s in check.shots:
        rows = tl["shot_index"] == s.index
        if not rows.any():
            continue
        t = tl["t_s"][rows]
        edges = np.concatenate([t - 0.5 / fps, [t[-1] + 0.5 / fps]])
        ok = np.stack([tl[f"ok_{st.value}"][rows] for st in SHOT_TYPES]).astype(float)
        ax_band.pcolormesh(edges, y_edges, ok, cmap=cmap, vmin=0, vmax=1, shading="flat")
        planned = np.full(len(t), s.shot_type.rank, dtype=float)
        ax_band.plot(t, planned, color="black", lw=1.5)
        infeasible = ~tl["feasible"][rows]
        ax_band.plot(t[infeasible], planned[infeasible], "|", color=_BAD, ms=6)
    ax_band.set_yticks(range(len(SHOT_TYPES)), [st.value for st in SHOT_TYPES])
    ax_band.set_ylim(-0.5, len(SHOT_TYPES) - 0.5)
    ax_band.set_ylabel("shot type\n(green: feasible)")
    ax_band.legend(
        handles=[
            Patch(color="#8cc084", label="feasible"),
            Patch(color="#f0f0f0", label="not feasible"),
            Line2D([], [], color="black", lw=1.5, label="planned shot type"),
            Line2D([], [], color=_BAD, ls="none", marker="|", ms=6, label="planned, infeasible"),
        ],
        loc="lower left",
        bbox_to_anchor=(0.0, 1.0),  # above the panel: the CU row stays visible
        ncols=4,
        fontsize=7,
        frameon=False,
        borderaxespad=0.1,
    )

    # f_s against f_max [mm].
    cam = check.plan.camera.build()
    for s in check.shots:
        rows = tl["shot_index"] == s.index
        if not rows.any():
            continue
        t = tl["t_s"][rows]
        f_max = tl["f_max_m"][rows]
        shown = np.where(np.isfinite(f_max), f_max, np.nan) * 1e3
        label = s.index == check.shots[0].index
        ax_f.plot(t, tl["f_s_m"][rows] * 1e3, color="black", lw=1.4, label="f_s" if label else None)
        ax_f.plot(t, shown, color=_colour(s.index), lw=0.9, label="f_max" if label else None)
    draw_lens_limits(ax_f, cam)
    ax_f.set_yscale("log")
    ax_f.set_ylabel("focal length [mm]")
    ax_f.set_xlabel("plan time [s]")
    ax_f.legend(
        handles=[
            Line2D([], [], color="black", lw=1.4, label="f_s (focal length used)"),
            Line2D([], [], color="0.5", lw=0.9, label="f_max (in the shot's colour)"),
            Patch(color=_BAD, alpha=0.18, label="infeasible interval"),
        ],
        loc="upper right",
        fontsize=8,
        framealpha=0.95,
    )
    if check.shots:
        ax_f.set_xlim(check.shots[0].start_s, check.shots[-1].end_s)
    return fig


def map_figure(check: PlanCheck) -> Figure:
    """Top-down map: target track, UAV path per shot, infeasible stretches in red; 8 x 8 in."""
    fig = Figure(figsize=(8, 8), layout="constrained")
    ax = fig.subplots()
    tl = check.timeline
    k0 = -check.span_start  # row of plan frame 0
    k1 = k0 + check.plan.end_frame + 1
    path = check.target_true[k0:k1]
    # The UAV paths on top of the target's line (a path alongside the target would hide under
    # it otherwise); they zigzag: the TCS heading comes from the noisy velocity estimate.
    ax.plot(path[:, 0], path[:, 1], color="black", lw=1.4, label="target (true)", zorder=2)
    if len(path):
        ax.plot(
            path[0, 0],
            path[0, 1],
            "*",
            color="gold",
            mec="black",
            ms=14,
            zorder=7,
            label="start (plan time 0)",
        )
    bad = ~tl["feasible"]
    labelled = len(check.shots) <= MAX_LABELLED_SHOTS
    named = False
    for s in check.shots:
        rows = tl["shot_index"] == s.index
        if not rows.any():
            continue
        if labelled:
            label: str | None = f"UAV: {s.name} ({s.motion} {s.shot_type.value})"
        else:  # one entry for all, on the first path drawn
            label = None if named else f"UAV ({len(check.shots)} shots)"
            named = True
        ax.plot(
            tl["uav_e_m"][rows],
            tl["uav_n_m"][rows],
            color=_colour(s.index),
            lw=1.0,
            alpha=0.9,
            zorder=3,
            label=label,
        )
        if not labelled:
            continue
        first = np.flatnonzero(rows)[0]
        ax.plot(
            tl["target_e_m"][first],
            tl["target_n_m"][first],
            "o",
            color=_colour(s.index),
            mec="black",
            zorder=6,
        )
        ax.annotate(
            s.name,
            (tl["target_e_m"][first], tl["target_n_m"][first]),
            xytext=(4, 4),
            textcoords="offset points",
            fontsize=8,
        )
    if bad.any():
        ax.plot(tl["uav_e_m"][bad], tl["uav_n_m"][bad], ".", color=_BAD, ms=2, alpha=0.6, zorder=4)
        ax.plot(
            tl["target_e_m"][bad],
            tl["target_n_m"][bad],
            ".",
            color=_BAD,
            ms=4,
            zorder=5,
            label="infeasible frames",
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_title(check.target_name, loc="left", fontsize=10)
    ax.legend(loc="best", fontsize=7, framealpha=0.95)
    ax.grid(True, lw=0.3)
    _scale_bar(ax)
    return fig


def _scale_bar(ax: Axes) -> None:
    """A 1-2-5 m scale bar of about a fifth of the map's width, lower right."""
    ax.figure.canvas.draw_idle()  # settle the equal-aspect limits first
    x0, x1 = ax.get_xlim()
    target = max((x1 - x0) / 5.0, 1e-9)
    exponent = 10.0 ** math.floor(math.log10(target))
    length = max(m * exponent for m in (1.0, 2.0, 5.0) if m * exponent <= target)
    ax.add_artist(
        AnchoredSizeBar(
            ax.transData,
            length,
            f"{length:g} m",
            "lower right",
            pad=0.6,
            sep=4,
            frameon=True,
            size_vertical=0,
            fontproperties={"size": 8},
        )
    )


@dataclass(frozen=True, slots=True)
class FixGroup:
    """Intervals of one shot whose fixes say the same thing but for their numbers."""

    intervals: tuple[Mapping[str, Any], ...]
    note: str


_NUMBER = re.compile(r"\d+(?:\.\d+)?")


def fold_fixes(intervals: Sequence[Mapping[str, Any]]) -> list[FixGroup]:
    """Group ``summary.json`` intervals (dicts with ``fix.note``) whose notes differ only in
    their numbers; the group's note gives each number that differs as its range, "lo-hi".

    >>> ivs = [{"fix": {"note": "error 0.68 m, tolerates 0.53 m"}},
    ...        {"fix": {"note": "error 0.55 m, tolerates 0.53 m"}},
    ...        {"fix": {"note": "fly at 30.0 m"}}]
    >>> [(len(g.intervals), g.note) for g in fold_fixes(ivs)]
    [(2, 'error 0.55-0.68 m, tolerates 0.53 m'), (1, 'fly at 30.0 m')]
    """
    groups: dict[tuple[str, ...], list[Mapping[str, Any]]] = {}
    for iv in intervals:
        groups.setdefault(tuple(_NUMBER.split(str(iv["fix"]["note"]))), []).append(iv)
    out = []
    for words, members in groups.items():
        numbers = [_NUMBER.findall(str(iv["fix"]["note"])) for iv in members]
        text = [words[0]]
        for k, word in enumerate(words[1:]):
            column = [row[k] for row in numbers]
            lo, hi = min(column, key=float), max(column, key=float)
            text += [lo if float(lo) == float(hi) else f"{lo}-{hi}", word]
        out.append(FixGroup(tuple(members), "".join(text)))
    return out


def _html(check: PlanCheck, timeline_png: bytes, map_png: bytes) -> str:
    summary = check.summary()
    rows = []
    intervals = []
    for s in summary["shots"]:
        margin = "n/a" if s["min_margin"] is None else f"{s['min_margin']:+.1%}"
        rows.append(
            (
                s["name"],
                s["motion"],
                s["shot_type"],
                f"{s['start_s']:g}-{s['end_s']:g} s",
                s["frames"],
                s["infeasible_frames"],
                margin,
                s["lost_frames"],
            )
        )
        for group in fold_fixes(s["intervals"]):
            margins = [iv["worst_margin"] for iv in group.intervals]
            known = [m for m in margins if m is not None]
            worst = f"{min(known):+.1%}" if known else "n/a"
            intervals.append(
                (
                    s["name"],
                    ", ".join(f"{iv['start_s']:.2f}-{iv['end_s']:.2f}" for iv in group.intervals)
                    + " s",
                    sum(int(iv["frames"]) for iv in group.intervals),
                    "/".join(sorted({str(iv["reason"]) for iv in group.intervals})),
                    worst,
                    group.note,
                )
            )
    n_intervals = sum(len(s["intervals"]) for s in summary["shots"])
    status = (
        "feasible throughout (exit code 0)"
        if check.feasible
        else f"{n_intervals} infeasible interval(s) (exit code 1)"
    )
    head = ("shot", "motion", "type", "time", "frames", "infeasible", "min margin", "lost (sim.)")
    iv_head = ("shot", "intervals", "frames", "why", "worst", "fix (once per shot and kind)")
    iv_table = (
        "<h2>Infeasible intervals</h2>" + table(iv_head, intervals, num_from=None, sep="")
        if intervals
        else ""
    )
    est = check.plan.estimator
    noise = check.plan.noise
    body = [
        f"<h1>Plan check: {esc(summary['plan'])}</h1>",
        f"<p>{esc(check.plan.description)}</p>",
        f'<p class="{"ok" if check.feasible else "bad"}"><b>{esc(status)}</b></p>',
        f"<p>Target: {esc(check.target_name)} (radius {check.plan.target.radius:g} m).\n"
        f"Camera: {esc(summary['camera'])}. {est.fps:g} fps, q_t: {esc(est.q_estimator)},\n"
        f"R_max: {esc(est.r_max.policy)}, noise: {esc(noise.model)} sigma {esc(noise.sigma)} m,\n"
        f'seed {est.seed}. "Lost (sim.)" counts the frames where the simulated tracker lost the '
        "target in\nthis noise draw: far fewer than the infeasible frames where the lens is the "
        "limit (why: zoom or both),\nbecause the simulated camera then films at the lens's "
        "limit, a wider shot than planned, which the tracker may hold.</p>",
        table(head, rows, num_from=None, sep=""),
        iv_table,
        "<h2>Timeline</h2>",
        f'<img alt="timeline" src="{data_uri(timeline_png)}">',
        "<h2>Map</h2>",
        f'<img alt="map" src="{data_uri(map_png)}">',
    ]
    return page(f"Plan check: {summary['plan']}", body, css=PLAN_CSS)


def write_plan_report(check: PlanCheck, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Write ``timeline.png``, ``map.png`` and ``report.html`` (self-contained) atomically.

    Returns
    -------
    dict of str to Path
        ``timeline_png``, ``map_png``, ``html``.
    """
    out = Path(out_dir)
    t_png = png_bytes(timeline_figure(check))
    m_png = png_bytes(map_figure(check))
    written = write_files(out, {"timeline.png": t_png, "map.png": m_png})
    html_path = out / "report.html"
    write_text(html_path, _html(check, t_png, m_png))
    return {
        "timeline_png": written["timeline.png"],
        "map_png": written["map.png"],
        "html": html_path,
    }

"""Pictures of a plan check: a timeline, a top-down map and one self-contained HTML page.

* **Timeline** (:func:`timeline_figure`): the planned shots as bars in their shot type's colour
  (:mod:`uavcine.report.palette`); the band of shot types over time saying why each is or is
  not feasible at each frame (:func:`type_reasons`: feasible, the tracker limit, the lens range,
  both; white where no frame was judged), the planned type drawn as a line; f_s against f_max on
  a log axis with the lens's zoom range, a marker at every frame the tracker limit (at f_max)
  or the lens (at f_s) decided; infeasible intervals shaded red on every panel; with
  ``--govern`` the governed shot type and focal length dashed.
* **Map** (:func:`map_figure`): east/north in the trajectory's world frame, the target's track over
  the plan, the UAV's commanded path per shot, infeasible frames as a red band under both.
* **HTML** (:func:`write_plan_report`): both PNGs inlined as base64 and the summary tables, the
  fixes once per shot (:func:`shot_fixes`) and the governed section; no external URLs, scripts
  or fonts, so it opens anywhere offline. Built with :mod:`uavcine.report.kit`.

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

from uavcine.model.shots import SHOT_TYPES, ShotType
from uavcine.preflight.plan_result import PlanCheck
from uavcine.report import palette
from uavcine.report.governed import PLAN_HEAD, plan_rows, plan_verdict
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

#: Codes of :func:`type_reasons`: why a shot type is (not) feasible at a frame.
OK, TRACKER_LIMIT, LENS_RANGE, BOTH_LIMITS = 0, 1, 2, 3
_REASON_COLOURS = (palette.FEASIBLE, palette.TRACKER, palette.LENS, palette.BOTH)
_REASON_LABELS = (
    "feasible",
    "tracker limit (f_max < f_s)",
    "lens cannot reach f_s",
    "both",
)


#: Shots named on the pictures: beyond this many the names overlap into a smear, and a
#: legend entry or a label per shot made the report of a plan of 10^3 shots take minutes.
MAX_LABELLED_SHOTS = 40


def _intervals(check: PlanCheck) -> list[tuple[float, float]]:
    return [(iv.start_s, iv.end_s) for s in check.shots for iv in s.intervals]


def type_reasons(check: PlanCheck) -> np.ndarray:
    """Why each shot type is or is not feasible at each judged frame, (K, 6) of :data:`OK`,
    :data:`TRACKER_LIMIT`, :data:`LENS_RANGE` or :data:`BOTH_LIMITS` (columns ELS .. CU): the
    check's own per-type verdicts (:attr:`~uavcine.preflight.plan_result.PlanCheck.type_reasons`,
    judged with ``ok_<type>``), not judged again here."""
    why = check.type_reasons
    codes = np.select(
        [why == "ok", why == "tracker", why == "zoom"], [OK, TRACKER_LIMIT, LENS_RANGE], BOTH_LIMITS
    )
    return codes.astype(np.int8)


def timeline_figure(check: PlanCheck) -> Figure:
    """The timeline of a check (module docstring), 12 x 8 in."""
    fig = Figure(figsize=(12, 8), layout="constrained")
    ax_shots, ax_band, ax_f = fig.subplots(
        3, 1, sharex=True, gridspec_kw={"height_ratios": [0.7, 1.8, 2.2]}
    )
    tl = check.timeline
    fps = check.fps
    bad = _intervals(check)
    for ax in (ax_shots, ax_band, ax_f):
        for a, b in bad:
            ax.axvspan(a, b, color=palette.INFEASIBLE, alpha=0.18, lw=0)

    # Shots as bars, in their shot type's colour.
    labelled = len(check.shots) <= MAX_LABELLED_SHOTS
    for s in check.shots:
        ax_shots.broken_barh(
            [(s.start_s, s.end_s - s.start_s)],
            (0.1, 0.8),
            color=palette.shot_colour(s.shot_type),
            alpha=0.85,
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

    # Why each shot type is or is not feasible, per shot so that gaps stay empty (no data).
    reasons = type_reasons(check)
    cmap = ListedColormap(list(_REASON_COLOURS))
    y_edges = np.arange(len(SHOT_TYPES) + 1) - 0.5
    governed = check.governor is not None and "governed_shot" in tl
    for s in check.shots:
        rows = tl["shot_index"] == s.index
        if not rows.any():
            continue
        t = tl["t_s"][rows]
        edges = np.concatenate([t - 0.5 / fps, [t[-1] + 0.5 / fps]])
        ax_band.pcolormesh(
            edges, y_edges, reasons[rows].T.astype(float), cmap=cmap, vmin=-0.5, vmax=3.5,
            shading="flat",
        )  # fmt: skip
        planned = np.full(len(t), s.shot_type.rank, dtype=float)
        ax_band.plot(t, planned, color="black", lw=1.5)
        infeasible = ~tl["feasible"][rows]
        ax_band.plot(t[infeasible], planned[infeasible], "|", color=palette.INFEASIBLE, ms=6)
        if governed:
            rank = np.array([ShotType(v).rank for v in tl["governed_shot"][rows]], dtype=float)
            ax_band.step(t, rank, where="mid", color=palette.GOVERNED, lw=1.0, ls="--")
    ax_band.set_yticks(range(len(SHOT_TYPES)), [st.value for st in SHOT_TYPES])
    ax_band.set_ylim(-0.5, len(SHOT_TYPES) - 0.5)
    ax_band.set_ylabel("shot type")
    band_handles: list[Any] = [
        Patch(facecolor=c, edgecolor="0.6", lw=0.5, label=n)
        for c, n in zip(_REASON_COLOURS, _REASON_LABELS, strict=True)
    ]
    band_handles += [
        Patch(facecolor=palette.NO_DATA, edgecolor="0.6", lw=0.5, label="no frame judged"),
        Line2D([], [], color="black", lw=1.5, label="planned shot type"),
        Line2D(
            [], [], color=palette.INFEASIBLE, ls="none", marker="|", ms=6,
            label="planned, infeasible",
        ),
    ]  # fmt: skip
    if governed:
        band_handles.append(
            Line2D(
                [],
                [],
                color=palette.GOVERNED,
                lw=1.0,
                ls="--",
                label=f"governed ({check.governor})",
            )
        )
    ax_band.legend(
        handles=band_handles,
        loc="lower left",
        bbox_to_anchor=(0.0, 1.0),  # above the panel: the CU row stays visible
        ncols=len(band_handles),
        fontsize=7,
        frameon=False,
        borderaxespad=0.1,
    )

    # f_s against f_max [mm], and at every infeasible frame the limit that decided it.
    cam = check.plan.camera.build()
    for s in check.shots:
        rows = tl["shot_index"] == s.index
        if not rows.any():
            continue
        t = tl["t_s"][rows]
        f_max = tl["f_max_m"][rows]
        shown = np.where(np.isfinite(f_max), f_max, np.nan) * 1e3
        ax_f.plot(t, tl["f_s_m"][rows] * 1e3, color="black", lw=1.4)
        ax_f.plot(t, shown, color=palette.shot_colour(s.shot_type), lw=0.8, alpha=0.9)
        if governed:
            ax_f.plot(
                t, tl["governed_focal_m"][rows] * 1e3, color=palette.GOVERNED, lw=1.0, ls="--"
            )
    draw_lens_limits(ax_f, cam)
    ax_f.set_yscale("log")
    lo, hi = ax_f.get_ylim()
    reason = tl["reason"]
    tracker = np.isin(reason, ("tracker", "both"))
    lens = np.isin(reason, ("zoom", "both"))
    if tracker.any():
        # f_max below f_s: P(failure) > 1/2 at that frame. One frame's dip is thinner than a
        # pixel of the line; the marker makes every such frame visible.
        ax_f.plot(
            tl["t_s"][tracker],
            np.clip(tl["f_max_m"][tracker] * 1e3, lo, hi),
            "v", color=palette.INFEASIBLE, ms=4, mec="black", mew=0.3, clip_on=False, zorder=6,
        )  # fmt: skip
    if lens.any():
        ax_f.plot(
            tl["t_s"][lens], tl["f_s_m"][lens] * 1e3, "s", color=palette.LENS, ms=3,
            mec="#4a5a70", mew=0.5, zorder=5,
        )  # fmt: skip
    ax_f.set_ylim(lo, hi)
    ax_f.set_ylabel("focal length [mm]")
    ax_f.set_xlabel("plan time [s]")
    f_handles: list[Any] = [
        Line2D([], [], color="black", lw=1.4, label="f_s (planned shot)"),
        Line2D([], [], color="0.5", lw=0.8, label="f_max (in the shot type's colour)"),
        Line2D(
            [], [], color=palette.INFEASIBLE, ls="none", marker="v", ms=4, mec="black", mew=0.3,
            label="infeasible: f_max < f_s, P(failure) > 1/2 (marker at f_max)",
        ),
        Line2D(
            [], [], color=palette.LENS, ls="none", marker="s", ms=3, mec="#4a5a70", mew=0.5,
            label="infeasible: f_s outside the lens (marker at f_s)",
        ),
        Patch(color=palette.INFEASIBLE, alpha=0.18, label="infeasible interval"),
    ]  # fmt: skip
    if governed:
        f_handles.append(
            Line2D([], [], color=palette.GOVERNED, lw=1.0, ls="--", label="governed focal length")
        )
    ax_f.legend(handles=f_handles, loc="upper left", fontsize=7, framealpha=0.95, ncols=2)
    if check.shots:
        ax_f.set_xlim(check.shots[0].start_s, check.shots[-1].end_s)
    return fig


def map_figure(check: PlanCheck) -> Figure:
    """Top-down map: target track, UAV path per shot (in its shot type's colour), infeasible
    stretches as a red band under both; 8 x 8 in."""
    fig = Figure(figsize=(8, 8), layout="constrained")
    ax = fig.subplots()
    tl = check.timeline
    k0 = -check.span_start  # row of plan frame 0
    k1 = k0 + check.plan.end_frame + 1
    path = check.target_true[k0:k1]
    bad = ~tl["feasible"]
    # The infeasible frames as a wide translucent band *under* the lines: a track with many
    # infeasible frames stays visible (dots on top of it buried it).
    for east, north in (("uav_e_m", "uav_n_m"), ("target_e_m", "target_n_m")):
        e = np.where(bad, tl[east], np.nan)
        n = np.where(bad, tl[north], np.nan)
        ax.plot(e, n, color=palette.INFEASIBLE, lw=6, alpha=0.45, zorder=1, solid_capstyle="round")
        lone = bad & ~np.roll(bad, 1) & ~np.roll(bad, -1)  # a single frame draws no segment
        ax.plot(tl[east][lone], tl[north][lone], "o", color=palette.INFEASIBLE, ms=5, alpha=0.45,
                mew=0, zorder=1)  # fmt: skip
    ax.plot(path[:, 0], path[:, 1], color="black", lw=1.4, label="target (true)", zorder=2)
    labelled = len(check.shots) <= MAX_LABELLED_SHOTS
    named = False
    for s in check.shots:
        rows = tl["shot_index"] == s.index
        if not rows.any():
            continue
        colour = palette.shot_colour(s.shot_type)
        if labelled:
            label: str | None = f"UAV: {s.name} ({s.motion} {s.shot_type.value})"
        else:  # one entry for all, on the first path drawn
            label = None if named else f"UAV ({len(check.shots)} shots)"
            named = True
        ax.plot(
            tl["uav_e_m"][rows],
            tl["uav_n_m"][rows],
            color=colour,
            lw=1.0,
            alpha=0.9,
            zorder=3,
            label=label,
        )
        if not labelled:
            continue
        first = np.flatnonzero(rows)[0]
        where = (tl["target_e_m"][first], tl["target_n_m"][first])
        ax.plot(*where, "o", color=colour, mec="black", ms=6, zorder=6)
        # Beside the marker, on a white box above every line and marker: always readable.
        ax.annotate(
            s.name, where, xytext=(7, -3), textcoords="offset points", fontsize=8, zorder=8,
            va="top", bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none"},
        )  # fmt: skip
    if len(path):
        ax.plot(
            path[0, 0], path[0, 1], "*", color="gold", mec="black", ms=11, zorder=7,
            label="start (plan time 0)",
        )  # fmt: skip
    if bad.any():
        ax.plot(
            [], [], color=palette.INFEASIBLE, lw=6, alpha=0.45, zorder=1, label="infeasible frames"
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


#: The interval's reason in words (``why`` of :class:`uavcine.preflight.fixes.Interval`).
_WHY = {"tracker": "tracker limit", "zoom": "lens range", "both": "tracker and lens"}


def shot_fixes(intervals: Sequence[Mapping[str, Any]]) -> list[str]:
    """The clauses of one shot's fix notes after the first (the shot type that holds, which
    the interval table gives), each once, those that differ only in their numbers folded into
    one with ranges (:func:`fold_fixes`); a clause that holds for some of the intervals only
    says for which ("at 8.60-8.63 s: ...", or "in 3 of 9 intervals: ...").

    >>> ivs = [{"start_s": 1.0, "end_s": 1.1, "fix": {"note": "CU; no distance (0.1%)"}},
    ...        {"start_s": 5.0, "end_s": 5.1, "fix": {"note": "CU; no distance (0.3%)"}},
    ...        {"start_s": 8.0, "end_s": 8.1, "fix": {"note": "CU; or fly closer, at 9 m"}}]
    >>> shot_fixes(ivs)
    ['at 1.00-1.10, 5.00-5.10 s: no distance (0.1-0.3%)', 'at 8.00-8.10 s: fly closer, at 9 m']
    """
    clauses = [
        {"fix": {"note": c.removeprefix("or ")}, "interval": k}
        for k, iv in enumerate(intervals)
        for c in str(iv["fix"]["note"]).split("; ")[1:]
    ]
    out = []
    for g in fold_fixes(clauses):
        which = sorted({int(c["interval"]) for c in g.intervals})
        if len(which) == len(intervals):
            out.append(g.note)
        elif len(which) <= 3:
            times = ", ".join(
                f"{intervals[k]['start_s']:.2f}-{intervals[k]['end_s']:.2f}" for k in which
            )
            out.append(f"at {times} s: {g.note}")
        else:
            out.append(f"in {len(which)} of {len(intervals)} intervals: {g.note}")
    return out


def _html(check: PlanCheck, timeline_png: bytes, map_png: bytes) -> str:
    summary = check.summary()
    rows = []
    intervals = []
    fixes = []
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
            first = group.intervals[0]["fix"]
            distances = sorted(
                {
                    f"{iv['fix']['distance_m']:.1f} m"
                    for iv in group.intervals
                    if iv["fix"]["distance_m"] is not None
                }
            )
            intervals.append(
                (
                    s["name"],
                    ", ".join(f"{iv['start_s']:.2f}-{iv['end_s']:.2f}" for iv in group.intervals)
                    + " s",
                    sum(int(iv["frames"]) for iv in group.intervals),
                    "/".join(sorted({_WHY[str(iv["reason"])] for iv in group.intervals})),
                    worst,
                    first["shot_type"] or "none",
                    ", ".join(distances) or "none",
                )
            )
        if s["intervals"]:
            fixes.append(
                f"<li><b>{esc(s['name'])}</b> ({esc(s['shot_type'])}): "
                + esc("; ".join(shot_fixes(s["intervals"])) or "a wider shot type (table)")
                + "</li>"
            )
    n_intervals = sum(len(s["intervals"]) for s in summary["shots"])
    status = (
        "feasible throughout (exit code 0)"
        if check.feasible
        else f"{n_intervals} infeasible interval(s) (exit code 1)"
    )
    head = ("shot", "motion", "type", "time", "frames", "infeasible", "min margin", "lost (sim.)")
    iv_head = (
        "shot", "intervals", "frames", "why", "worst margin", "feasible throughout",
        "distance fix",
    )  # fmt: skip
    iv_table = (
        "<h2>Infeasible intervals</h2>"
        + table(iv_head, intervals, num_from=None, sep="")
        + "<h3>Fixes, once per shot</h3><ul>"
        + "".join(fixes)
        + "</ul>"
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
        "limit (why: lens range),\nbecause the simulated camera then films at the lens's "
        "limit, a wider shot than planned, which the tracker may hold.</p>",
        table(head, rows, num_from=None, sep=""),
        iv_table,
    ]
    if "governor" in summary:
        body.append(governed_html(summary["governor"], [s["name"] for s in summary["shots"]]))
    body += [
        "<h2>Timeline</h2>",
        '<p class="note">Shot-type band: why each type is or is not feasible at each frame '
        "(tracker limit: f_max &lt; f_s, i.e. P(failure) &gt; 1/2; lens range: the lens cannot "
        "reach that type's f_s at the planned distance; white: no frame judged, between shots "
        "or in the estimator's warm-up). Focal-length panel: a red triangle at f_max marks each "
        "frame the tracker limit fails, a square at f_s each frame the lens cannot reach.</p>",
        f'<img alt="timeline" src="{data_uri(timeline_png)}">',
        "<h2>Map</h2>",
        f'<img alt="map" src="{data_uri(map_png)}">',
    ]
    return page(f"Plan check: {summary['plan']}", body, css=PLAN_CSS)


def governed_html(block: Mapping[str, Any], names: Sequence[str]) -> str:
    """``check-plan --govern``'s section of report.html: per shot and overall, the fidelity
    (share of frames at the planned shot type), the simulated loss rate as planned and governed,
    and the shot switches per minute (the summary's ``governor`` block)."""
    return (
        f"<h2>Governed: what the drone would shoot under {esc(block['policy'])}</h2>"
        f"<p><b>{esc(plan_verdict(block))}</b></p>"
        + table(PLAN_HEAD, plan_rows(block, names), num_from=1, sep="")
        + '<p class="note">Fidelity: share of frames at the planned shot type. Loss: share of '
        "frames where the simulated tracker (this noise draw) loses the subject. The timeline "
        "draws the governed shot type and focal length dashed.</p>"
    )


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

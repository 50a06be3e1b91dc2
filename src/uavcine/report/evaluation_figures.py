"""The figures of the evaluation report (:mod:`uavcine.report.evaluation`): the sample clips, typed,
and the matplotlib figures drawn from them.

* :func:`fmax_figure`: for the sample clip of one motion type (the first clip, the tightest
  shot of the run), the focal length used f_s against f_max over time, and the target's distance
  from the image centre against R_max, with the predicted and the ground-truth failures;
* :func:`paths_figure`: top-down (east-north) paths of the target and of the UAV for those
  clips, the UAV's positions coloured by the outcome of the rule;
* :func:`scores_figure`: F-measure, precision and recall per shot type next to the paper's
  Table 1, and the F-measure and failure rate against the noise sigma;
* :func:`reading_map_figure`: the reading map (:mod:`uavcine.experiments.reading_map`), F/P/R
  per shot type against sigma for every q reading and positive class, the paper's rows as lines.

Figure sizes are multiples of 1/4 inch at :data:`uavcine.report.kit.DPI`, so that the pixel
sizes are exact (:func:`figure_size`). Matplotlib is used through :class:`matplotlib.figure.Figure`
(Agg), never pyplot: no global state, no GUI backend.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
from numpy.typing import NDArray

from uavcine.model.camera import Camera
from uavcine.model.motions import MotionType
from uavcine.report.kit import DPI, fmt_score, mpl_text
from uavcine.report.palette import shot_colour
from uavcine.report.samples import WINDOW_S, Sample, load_samples, sliced, window
from uavcine.report.tables import PAPER_TABLE_1, noise_text, table1_score
from uavcine.util.validation import FloatArray

__all__ = [
    "MOTION_NAMES",
    "PREDICTED_FILL",
    "TRUTH_FILL",
    "WINDOW_S",
    "Sample",
    "figure_size",
    "fmax_figure",
    "load_samples",
    "log_limits",
    "log_ticks",
    "paths_figure",
    "reading_map_figure",
    "scores_figure",
    "sliced",
    "window",
]

BoolArray = NDArray[np.bool_]

MOTION_NAMES: dict[MotionType, str] = {
    MotionType.LTS: "LTS",
    MotionType.VTS: "VTS",
    MotionType.FLYOVER: "FLY-OVER",
    MotionType.FLYBY: "FLY-BY",
    MotionType.CHASE: "CHASE",
    MotionType.ORBIT: "ORBIT",
}

# Colours: f_s, f_max, truth and prediction; outcome classes of the top-down plot.
_C_FS = "tab:blue"
_C_FMAX = "black"
_C_TRUTH = "tab:red"
_C_PRED = "tab:orange"
#: Opaque light tints of the predicted and the ground-truth failures' shaded frames: translucent
#: tints are blends, which the page's 32-colour palette merged into one grey-beige.
PREDICTED_FILL = "#fde9b0"
TRUTH_FILL = "#f3b3b3"
_C_BAND = "#f6dc8c"  # the paper's +-0.03 band: survives the page's 32-colour palette
_OUTCOMES: tuple[tuple[str, str, str, float], ...] = (
    # (name, colour, marker, size) in drawing order: the rare classes on top.
    ("no failure, none predicted (TN)", "tab:blue", "o", 4.0),
    ("false alarm (FP)", "tab:orange", "o", 12.0),
    ("failure, predicted (TP)", "tab:red", "o", 12.0),
    ("failure, missed (FN)", "tab:purple", "X", 26.0),
)
_METRICS: tuple[tuple[str, str, int, str], ...] = (
    # (json key, label, index in PAPER_TABLE_1 tuples, colour)
    ("f1", "F-measure", 0, "tab:blue"),
    ("precision", "Precision", 1, "tab:orange"),
    ("recall", "Recall", 2, "tab:green"),
)


# --- matplotlib figures ------------------------------------------------------------------------


def figure_size(kind: str, n_motions: int = 1) -> tuple[float, float]:
    """Figure size [in] of each plot; multiples of 1/4 inch, so size * DPI is exact."""
    if kind == "fmax":
        return (11.0, 8.5)
    if kind == "scores":
        return (14.0, 5.5)
    if kind == "scores_bars":
        return (8.0, 5.5)
    if kind == "reading_map":
        return (13.0, 10.0)
    if kind == "paths":
        ncols, nrows = _grid(n_motions)
        # At least 9 in: one panel's 4.5 in would crop the title and the four-column legend.
        return (max(4.5 * ncols, 9.0), 4.25 * nrows + 0.75)
    raise ValueError(f"unknown figure kind {kind!r}")


def _grid(n: int) -> tuple[int, int]:
    """(columns, rows) of the small multiples for n panels."""
    ncols = max(1, min(3, n))
    return ncols, max(1, math.ceil(n / ncols))


def log_limits(reference: FloatArray, values: FloatArray) -> tuple[float, float]:
    """y limits of a log axis showing ``reference`` and ``values`` within two decades of it."""
    ref = reference[np.isfinite(reference) & (reference > 0)]
    vals = values[np.isfinite(values) & (values > 0)]
    both = np.concatenate([ref, vals])
    if both.size == 0:
        return 1.0, 1000.0
    lo, hi = float(both.min()) / 1.3, float(both.max()) * 1.3
    if ref.size:
        lo = max(lo, float(ref.min()) / 100.0)
        hi = min(hi, float(ref.max()) * 100.0)
    if hi <= lo * 1.5:
        mid = math.sqrt(lo * hi)
        lo, hi = mid / 2.0, mid * 2.0
    return lo, hi


def log_ticks(ax: Axes) -> None:
    """Label a log y axis at 1-2-5 steps only (matplotlib labels every minor tick of a range
    under a decade, which piles the labels up)."""
    ax.yaxis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    ax.yaxis.set_minor_locator(LogLocator(base=10.0, subs=tuple(float(k) for k in range(1, 10))))
    ax.yaxis.set_minor_formatter(NullFormatter())


def _clip_label(name: str, n_inf: int, n_far: int, bound: str, where: str) -> str:
    """Legend text of values drawn at an axis edge, e.g. 'f_max = +inf (12 frames) ...'."""
    parts = []
    if n_inf:
        parts.append(f"{'+∞' if where == 'top' else '0'} ({n_inf} frames)")
    if n_far:
        parts.append(f"{'>' if where == 'top' else '<'} {bound} ({n_far} frames)")
    return f"{name} = {' or '.join(parts)}: drawn at the {where}"


def fmax_figure(
    whole: Sample, shot: str, clip_name: str, camera: Camera, *, seconds: float = WINDOW_S
) -> Figure:
    """f_s vs f_max (log, mm), offset vs R_max (px) and the failure strip over ``seconds`` of
    one sample clip (:func:`window`); the title gives the whole clip's scores."""
    a, b = window(whole, seconds)
    s = sliced(whole, a, b)
    fig = Figure(figsize=figure_size("fmax"), dpi=DPI, layout="constrained")
    gs = fig.add_gridspec(3, 1, height_ratios=[3.2, 2.2, 0.9])
    ax1 = fig.add_subplot(gs[0])
    ax2 = fig.add_subplot(gs[1], sharex=ax1)
    ax3 = fig.add_subplot(gs[2], sharex=ax1)
    t = s.t
    fs = s.focal_length * 1e3
    fm = s.f_max * 1e3

    # Panel 1: f_s and f_max [mm], log scale; f_max = inf / 0 (or far off) drawn at the edges.
    lo, hi = log_limits(fs, fm)
    fm_plot = np.clip(np.where(np.isnan(fm), hi, fm), lo, hi)
    # f_s on top of everything (the ground-truth ticks at the bottom must not hide it).
    ax1.plot(t, fs, color=_C_FS, lw=2.0, label="f_s: focal length used", zorder=5)
    ax1.plot(t, fm_plot, color=_C_FMAX, lw=0.9, label="f_max (Eq 1, noisy estimate)")
    above, below = fm > hi, fm < lo
    n_inf, n_zero = int(np.count_nonzero(np.isposinf(fm))), int(np.count_nonzero(fm <= 0))
    if above.any():
        ax1.plot(
            t[above],
            np.full(int(above.sum()), hi),
            "^",
            color=_C_FMAX,
            ms=5,
            clip_on=False,
            label=_clip_label("f_max", n_inf, int(above.sum()) - n_inf, f"{hi:.3g} mm", "top"),
        )
    if below.any():
        ax1.plot(
            t[below],
            np.full(int(below.sum()), lo),
            "v",
            color=_C_FMAX,
            ms=5,
            clip_on=False,
            label=_clip_label("f_max", n_zero, int(below.sum()) - n_zero, f"{lo:.3g} mm", "bottom"),
        )
    ax1.fill_between(
        t,
        lo,
        hi,
        where=s.predicted,
        step="mid",
        color=PREDICTED_FILL,
        lw=0,
        label="predicted failure (f_s > f_max)",
    )
    if s.failure.any():
        ax1.plot(
            t[s.failure],
            np.full(int(s.failure.sum()), 0.035),
            "|",
            color=_C_TRUTH,
            ms=9,
            mew=1.2,
            transform=ax1.get_xaxis_transform(),
            label=f"ground-truth failure ({s.truth}), ticks at the bottom",
            zorder=2,
        )
    for f, name in ((camera.focal_min, "min"), (camera.focal_max, "max")):
        if lo < f * 1e3 < hi:
            ax1.axhline(
                f * 1e3, color="grey", ls=":", lw=1.0, label=f"zoom {name} ({f * 1e3:g} mm)"
            )
    ax1.set_yscale("log")
    ax1.set_ylim(lo, hi)
    log_ticks(ax1)
    ax1.set_ylabel("focal length [mm] (log)")
    ax1.grid(True, which="both", alpha=0.25)
    ax1.legend(loc="upper left", fontsize=8, ncols=2, framealpha=0.9)
    ax1.tick_params(labelbottom=False)

    # Panel 2: the target's distance from the image centre vs the search radius [px].
    off, rmax = s.offset_px, s.r_max_px
    finite = off[np.isfinite(off)]
    half_h = camera.height_px / 2.0
    half_diag = math.hypot(camera.width_px, camera.height_px) / 2.0
    top_data = max(float(finite.max()) if finite.size else 0.0, float(np.max(rmax, initial=0.0)))
    top = min(top_data * 1.08, max(1.5 * float(np.max(rmax, initial=0.0)), 1.1 * half_diag))
    top = max(top, 1.0)
    off_plot = np.clip(np.where(np.isnan(off), top, off), 0.0, top)
    ax2.plot(t, off_plot, color="tab:green", lw=1.0, label="target offset from image centre")
    ax2.plot(t, rmax, color=_C_TRUTH, lw=1.5, ls="--", label="R_max (search radius)")
    ax2.fill_between(
        t,
        0,
        top,
        where=s.failure,
        step="mid",
        color=TRUTH_FILL,
        lw=0,
        label=f"ground-truth failure ({s.truth})",
    )
    over = off > top
    if over.any():
        n_off_inf = int(np.count_nonzero(np.isposinf(off)))
        ax2.plot(
            t[over],
            np.full(int(over.sum()), top),
            "^",
            color="tab:green",
            ms=5,
            clip_on=False,
            label=_clip_label(
                "offset", n_off_inf, int(over.sum()) - n_off_inf, f"{top:.0f} px", "top"
            )
            + (" (+∞: target behind the camera)" if n_off_inf else ""),
        )
    if half_h < top:
        ax2.axhline(half_h, color="grey", ls=":", lw=1.0, label=f"frame edge (H/2 = {half_h:g} px)")
    ax2.set_ylim(0, top)
    ax2.set_ylabel("distance from image centre [px]")
    ax2.grid(True, alpha=0.25)
    ax2.legend(loc="upper left", fontsize=8, ncols=2, framealpha=0.9)
    ax2.tick_params(labelbottom=False)

    # Panel 3: one row of ticks per label, coloured by the outcome.
    outcome = s.outcome()
    for row, mask in ((1.0, s.failure), (0.0, s.predicted)):
        for k, (_name, colour, _marker, _size) in enumerate(_OUTCOMES):
            sel = mask & (outcome == k)
            if sel.any():
                ax3.plot(t[sel], np.full(int(sel.sum()), row), "|", color=colour, ms=12, mew=1.5)
    truth_tick = (
        "ground truth\n(tracker lost)"
        if s.truth != "offset > R_max"
        else ("ground truth\n(offset > R_max)")
    )
    ax3.set_yticks([0.0, 1.0], ["predicted\n(f_s > f_max)", truth_tick])
    ax3.set_ylim(-0.6, 2.3)
    ax3.set_xlabel("clip time [s]")
    ax3.grid(True, axis="x", alpha=0.25)
    ax3.legend(
        handles=[
            Line2D([], [], ls="none", marker="|", ms=10, mew=1.5, color=c, label=n)
            for n, c, _m, _s in _OUTCOMES[1:]
        ],
        loc="upper right",
        fontsize=8,
        ncols=3,
        framealpha=0.9,
    )
    if t.size:
        ax3.set_xlim(float(t[0]), float(t[-1]))

    c = whole.confusion
    span = f"{float(t[0]):.1f}-{float(t[-1]):.1f} s" if t.size else "no frames"
    fig.suptitle(
        f"{MOTION_NAMES.get(s.motion, s.motion.value)}, {shot} shot: precision "
        f"{fmt_score(c.precision)}, recall {fmt_score(c.recall)} over the whole clip "
        f"({int(whole.failure.sum())} failures, {int(whole.predicted.sum())} predicted, "
        f"{whole.t.size} frames)\nshown: {span}, the {seconds:g} s with the most failures and "
        f"predictions; clip {mpl_text(clip_name)}",
        fontsize=11,
    )
    return fig


def paths_figure(samples: Sequence[Sample], shot: str, clip_name: str) -> Figure:
    """Top-down east-north paths of the target and the UAV, one panel per motion type."""
    ncols, nrows = _grid(len(samples))
    fig = Figure(figsize=figure_size("paths", len(samples)), dpi=DPI, layout="constrained")
    axes: list[Axes] = [fig.add_subplot(nrows, ncols, i + 1) for i in range(len(samples))]
    has_target = False
    for ax, s in zip(axes, samples, strict=True):
        cam = s.camera_position
        target = s.target_position
        ax.plot(cam[:, 0], cam[:, 1], color="0.6", lw=0.5, alpha=0.5, zorder=1)
        if target is not None:
            has_target = True
            ax.plot(target[:, 0], target[:, 1], color="black", lw=1.6, zorder=10)
            ax.plot(target[0, 0], target[0, 1], "o", color="black", ms=5, zorder=11)
            # Lines of sight every 5 s: where the UAV is relative to the target.
            step = max(1, round(5.0 / float(np.median(np.diff(s.t))))) if s.t.size > 1 else 1
            for i in range(0, s.t.size, step):
                ax.plot(
                    [cam[i, 0], target[i, 0]],
                    [cam[i, 1], target[i, 1]],
                    color="0.5",
                    ls=":",
                    lw=0.8,
                    zorder=1,
                )
        ax.plot(cam[0, 0], cam[0, 1], "s", color="0.3", ms=5, zorder=4)
        outcome = s.outcome()
        for k, (_name, colour, marker, size) in enumerate(_OUTCOMES):
            sel = outcome == k
            if sel.any():
                ax.scatter(
                    cam[sel, 0], cam[sel, 1], s=size, c=colour, marker=marker, lw=0, zorder=3 + k
                )
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("east [m]")
        ax.set_ylabel("north [m]")
        ax.grid(True, alpha=0.25)
        c = s.confusion
        ax.set_title(
            f"{MOTION_NAMES.get(s.motion, s.motion.value)}: {int(s.failure.sum())} failures, "
            f"P {fmt_score(c.precision)}, R {fmt_score(c.recall)}",
            fontsize=10,
        )
    handles: list[Line2D | Patch] = [
        Line2D([], [], color="black", lw=1.6, marker="o", ms=5, label="target (true, o = start)"),
        Line2D([], [], color="0.6", lw=0.7, marker="s", ms=5, mfc="0.3", label="UAV (s = start)"),
    ]
    if has_target:
        handles.append(
            Line2D([], [], color="0.5", ls=":", lw=0.8, label="line of sight, every 5 s")
        )
    handles += [
        Line2D([], [], ls="none", marker=m, ms=6, color=c, label=f"UAV: {n}")
        for n, c, m, _s in _OUTCOMES
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=4, fontsize=8)
    note = "" if has_target else " (target path unavailable: the tracks could not be re-read)"
    # Wrapped to the figure's width: one panel (a single motion) is 4.5 in wide, narrower than
    # the title on one line, which the canvas then cropped.
    width_chars = int(fig.get_figwidth() * DPI / 7.5)
    fig.suptitle(
        textwrap.fill(
            f"Top-down view (east-north, metres), {shot} shot, clip {mpl_text(clip_name)}{note}",
            width_chars,
        ),
        fontsize=11,
    )
    return fig


def scores_figure(doc: Mapping[str, Any], noise_sigma: float) -> Figure:
    """Bars of F/P/R per shot type vs the paper's Table 1, and the scores vs the noise sigma."""
    sweep: Mapping[str, Mapping[str, Any]] = doc["sigma_sweep"]
    # Without a noise sweep the figure is the bars alone (no half-empty figure).
    size = figure_size("scores") if sweep else figure_size("scores_bars")
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    if sweep:
        ax1, ax2 = fig.subplots(1, 2, width_ratios=[1.25, 1.0])
    else:
        ax1 = fig.subplots()
    shots: list[str] = list(doc["params"]["shots"])
    rows: dict[str, Mapping[str, Any]] = {s: doc["by_shot"][s] for s in shots}
    rows["Mean"] = doc["mean"]
    width = 0.13
    for i, name in enumerate(rows):
        paper = PAPER_TABLE_1.get(name)
        for j, (key, _label, idx, colour) in enumerate(_METRICS):
            x_ours = i + (2 * j - 2.5) * width
            ours = table1_score(rows[name], key)
            if ours is None:
                ax1.text(x_ours, 0.02, "n/a", rotation=90, ha="center", va="bottom", fontsize=7)
            else:
                ax1.bar(x_ours, ours, width, color=colour, edgecolor=colour)
                ax1.text(x_ours, ours + 0.01, f"{ours:.3f}", rotation=90, ha="center", fontsize=7)
            if paper is not None:
                x_paper = x_ours + width
                ax1.bar(
                    x_paper, paper[idx], width, color="white", edgecolor=colour, hatch="///", lw=1
                )
                ax1.text(
                    x_paper,
                    paper[idx] + 0.01,
                    f"{paper[idx]:.3f}",
                    rotation=90,
                    ha="center",
                    fontsize=7,
                    color="0.35",
                )
    ax1.set_xticks(range(len(rows)), list(rows))
    ax1.set_ylim(0, 1.22)
    ax1.set_yticks(np.linspace(0, 1, 6))
    ax1.set_ylabel(f"score (positive = {doc['positive_class']})")
    ax1.set_xlabel("shot type (mean over motion types)")
    ax1.grid(True, axis="y", alpha=0.25)
    ax1.legend(
        handles=[Patch(color=c, label=label) for _k, label, _i, c in _METRICS]
        + [Patch(facecolor="white", edgecolor="0.3", hatch="///", label="paper, Table 1")],
        loc="upper center",
        ncols=4,
        fontsize=8,
    )
    params = doc.get("params", {})
    noise = (  # a receivers' run has no noise level: name its presets
        noise_text(params)
        if params.get("subject_receiver") is not None
        else f"noise sigma = {noise_sigma:g} m"
    )
    ax1.set_title(f"This run (solid) vs the paper (hatched); {noise}")

    if not sweep:
        return fig
    sigmas = [float(k) for k in sweep]
    twin = ax2.twinx()
    # One colour per shot type, the report's (palette.SHOT_COLOURS).
    for shot in shots:
        colour = shot_colour(shot)
        f1 = [_nan(table1_score(row["by_shot"][shot], "f1")) for row in sweep.values()]
        rate = [100.0 * float(row["failure_rate"][shot]) for row in sweep.values()]
        ax2.plot(sigmas, f1, "o-", color=colour, lw=1.8, label=f"{shot}: F-measure")
        twin.plot(sigmas, rate, "s--", color=colour, lw=1.0, ms=4, label=f"{shot}: failure rate")
    undefined = any(row["by_shot"][shot]["f1"] is None for row in sweep.values() for shot in shots)
    if undefined:
        ax2.text(
            0.02,
            0.98,
            "missing points: F-measure undefined (no failure, or none predicted)",
            transform=ax2.transAxes,
            va="top",
            fontsize=8,
            color="0.35",
        )
    mean = [_nan(table1_score(row["mean"], "f1")) for row in sweep.values()]
    ax2.plot(sigmas, mean, "D-", color="black", lw=1.2, ms=4, label="Mean: F-measure")
    ax2.axvline(noise_sigma, color="grey", ls=":", lw=1.0, label=f"this run ({noise_sigma:g} m)")
    if min(sigmas) > 0:
        ax2.set_xscale("log")
        ax2.set_xticks(sigmas, [f"{s:g}" for s in sigmas])
        ax2.minorticks_off()
    ax2.set_ylim(0, 1.05)
    twin.set_ylim(0, 105)
    ax2.set_xlabel("per-axis position noise sigma [m]")
    ax2.set_ylabel("F-measure (solid)")
    twin.set_ylabel("ground-truth failure rate [% of frames] (dashed)")
    ax2.grid(True, alpha=0.25)
    h1, l1 = ax2.get_legend_handles_labels()
    h2, l2 = twin.get_legend_handles_labels()
    ax2.legend(
        h1 + h2,
        l1 + l2,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.13),
        fontsize=8,
        ncols=3,
    )
    ax2.set_title("Noise sweep: F-measure and failure rate per shot type")
    return fig


def _nan(value: object) -> float:
    return float("nan") if value is None else float(value)  # type: ignore[arg-type]


def reading_map_figure(doc: Mapping[str, Any]) -> Figure:
    """The reading map's ``points`` (geometric ground truth): F, P, R (rows) per shot type
    (columns) against sigma, a colour per q reading, solid for positive = infeasible and dashed
    for feasible; the paper's Table 1 value as a black line with its +-0.03 band."""
    fig = Figure(figsize=figure_size("reading_map"), dpi=DPI, layout="constrained")
    shots = [s for s in doc["paper_table_1"] if s in doc["params"]["shots"]]
    axes = fig.subplots(3, len(shots), squeeze=False, sharex=True, sharey=True)
    colours = {"causal": "tab:blue", "lookahead": "tab:orange", "oracle": "tab:green"}
    styles = {"infeasible": "-", "feasible": "--"}
    points = [pt for pt in doc["points"] if pt["ground_truth"] == "geometric"]
    sigmas = [float(x) for x in doc["sigmas"]]
    for i, (key, label, _idx, _c) in enumerate(_METRICS):
        for j, shot in enumerate(shots):
            ax = axes[i, j]
            ref = float(doc["paper_table_1"][shot][key])
            ax.axhspan(ref - 0.03, ref + 0.03, color=_C_BAND, lw=0)
            ax.axhline(ref, color="black", lw=1.2)
            for q, colour in colours.items():
                for positive, ls in styles.items():
                    row = [
                        pt for pt in points if pt["q_estimator"] == q and pt["positive"] == positive
                    ]
                    x = [float(pt["sigma"]) for pt in row]
                    y = [_nan(table1_score(pt["by_shot"][shot], key)) for pt in row]
                    ax.plot(x, y, ls=ls, marker="o", ms=3, lw=1.3, color=colour)
            ax.set_xscale("log")
            ticks = [t for t in (0.05, 0.1, 0.2, 0.5, 1.0) if min(sigmas) <= t <= max(sigmas)]
            ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
            ax.minorticks_off()
            ax.set_ylim(0, 1.02)
            ax.grid(True, alpha=0.25)
            if i == 0:
                ax.set_title(shot)
            if j == 0:
                ax.set_ylabel(label)
            if i == 2:
                ax.set_xlabel("noise sigma [m]")
    handles: list[Line2D | Patch] = [
        Line2D([], [], color=c, lw=1.5, label=f"q: {q}") for q, c in colours.items()
    ]
    handles += [
        Line2D([], [], color="0.3", ls=ls, lw=1.5, label=f"positive = {pos}")
        for pos, ls in styles.items()
    ]
    handles += [
        Line2D([], [], color="black", lw=1.2, label="paper, Table 1"),
        Patch(color=_C_BAND, label="paper +-0.03"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncols=7, fontsize=9)
    protocol = doc["params"].get("protocol", "?")
    fig.suptitle(
        f"Reading map, protocol {protocol}: macro average over motion types, geometric ground "
        "truth",
        fontsize=11,
    )
    return fig

"""The ``uavcine evaluate --report`` output: PNG plots and one self-contained HTML page.

:func:`write_evaluation_report` writes into a directory

* ``fmax_<motion>.png``: for the sample clip of each motion type (the first clip, the tightest
  shot of the run), the focal length used f_s against f_max over time, and the target's distance
  from the image centre against R_max, with the predicted and the ground-truth failures;
* ``paths.png``: top-down (east-north) paths of the target and of the UAV for those clips, the
  UAV's positions coloured by the outcome of the rule;
* ``scores.png``: F-measure, precision and recall per shot type next to the paper's Table 1, and
  the F-measure and failure rate against the noise sigma;
* ``index.html``: the run's parameters, every table of :meth:`EvaluationResult.to_json`, the PNGs
  (embedded as data URIs) and one interactive plotly figure, with plotly.js inline: the page
  needs no other file and no network.

Everything is rendered in memory first and the files are written only once all of it succeeded,
each to a temporary name then renamed (:func:`uavcine.util.io.atomic_path`), ``index.html`` last: a
failure leaves no partial file, and an ``index.html`` is always that of a complete report. The
same result gives byte-identical files (no dates, versions or random ids are embedded).

Matplotlib is used through :class:`matplotlib.figure.Figure` (Agg), never pyplot: no global
state, no GUI backend.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from numpy.typing import NDArray
from PIL import Image

from uavcine.experiments.evaluation import EvaluationResult
from uavcine.experiments.metrics import Confusion
from uavcine.model.camera import Camera
from uavcine.model.motions import MotionType
from uavcine.report.tables import PAPER_TABLE_1
from uavcine.sources.tracks import TrackWarning
from uavcine.util.io import atomic_path, write_text
from uavcine.util.validation import FloatArray

__all__ = ["write_evaluation_report"]

BoolArray = NDArray[np.bool_]

#: Resolution of every PNG [dots per inch]; figure sizes are binary fractions of an inch so that
#: the pixel sizes are exact (see :func:`_figsize`).
DPI = 100

MOTION_NAMES: dict[MotionType, str] = {
    MotionType.LTS: "LTS",
    MotionType.VTS: "VTS",
    MotionType.FLYOVER: "FLY-OVER",
    MotionType.FLYBY: "FLY-BY",
    MotionType.CHASE: "CHASE",
    MotionType.ORBIT: "ORBIT",
}

#: id of the interactive figure's div (fixed, so that the page is byte-stable).
PLOTLY_DIV_ID = "uavcine-fmax-interactive"

# Colours: f_s, f_max, truth and prediction; outcome classes of the top-down plot.
_C_FS = "tab:blue"
_C_FMAX = "black"
_C_TRUTH = "tab:red"
_C_PRED = "tab:orange"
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


def write_evaluation_report(result: EvaluationResult, out_dir: str | os.PathLike[str]) -> Path:
    """Write the PNG plots and the self-contained HTML page of an evaluation.

    Parameters
    ----------
    result : EvaluationResult
        What :func:`uavcine.experiments.evaluation.run_evaluation` returned. Its ``samples`` give
        the
        per-frame plots; the target's path of the sample clip is ``samples[m]["target_position"]``
        when present, else it is rebuilt with :func:`uavcine.loop.protocol.cut_clips`
        (which re-reads the tracks; if that fails the top-down plot shows the UAV paths only).
    out_dir : str or os.PathLike
        Directory to write into (created if needed). Existing files of the same names are
        replaced; other files are left alone.

    Returns
    -------
    Path
        The path of ``index.html``.

    Notes
    -----
    Files written: ``fmax_<motion>.png`` for each motion type of ``result.samples``,
    ``paths.png``, ``scores.png`` and ``index.html``. All of them are rendered before the first
    one is written, and each is written to a temporary name and renamed, ``index.html`` last.
    """
    out = Path(out_dir)
    doc = result.to_json()
    samples = _samples(result)
    camera = result.config.sim.camera
    shot = result.config.shots[-1].value
    clip_name = result.clips[0] if result.clips else "?"

    pngs: dict[str, bytes] = {}
    for s in samples:
        pngs[f"fmax_{s.motion.value}.png"] = _png(_fmax_figure(s, shot, clip_name, camera))
    pngs["paths.png"] = _png(_paths_figure(samples, shot, clip_name))
    pngs["scores.png"] = _png(_scores_figure(doc, result.config.noise_sigma))
    interactive = _plotly_div(samples[0], shot, clip_name) if samples else ""
    page = _html_page(result, doc, samples, pngs, interactive)

    for name, data in pngs.items():
        with atomic_path(out / name) as tmp:
            tmp.write_bytes(data)
    index = out / "index.html"
    write_text(index, page)
    return index


# --- the sample clips --------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class _Sample:
    """One motion type's sample clip, typed: arrays of M decisions (judged frames t + 1)."""

    motion: MotionType
    t: FloatArray
    focal_length: FloatArray
    f_max: FloatArray
    offset_px: FloatArray
    r_max_px: FloatArray
    predicted: BoolArray
    failure: BoolArray
    camera_position: FloatArray
    target_position: FloatArray | None

    @property
    def confusion(self) -> Confusion:
        return Confusion.from_arrays(self.predicted, self.failure)

    def outcome(self) -> NDArray[np.int_]:
        """Index into :data:`_OUTCOMES` per frame: 0 TN, 1 FP, 2 TP, 3 FN."""
        p, a = self.predicted, self.failure
        return np.where(a, np.where(p, 2, 3), np.where(p, 1, 0))


def _samples(result: EvaluationResult) -> list[_Sample]:
    """The samples in the run's motion order, with the target's path where it can be had."""
    order = [m for m in result.config.motions if m in result.samples]
    order += [m for m in result.samples if m not in order]
    fallback: FloatArray | None = None
    fallback_tried = False
    out = []
    for m in order:
        raw = result.samples[m]
        t = np.asarray(raw["t"], dtype=np.float64)
        target = raw.get("target_position")
        if target is None:
            if not fallback_tried:
                fallback_tried = True
                try:
                    with warnings.catch_warnings():
                        # The run has already warned about the same files.
                        warnings.simplefilter("ignore", TrackWarning)
                        fallback = result.config.clips()[0].position
                except (OSError, ValueError, IndexError):
                    fallback = None
            target = fallback
        out.append(
            _Sample(
                motion=m,
                t=t,
                focal_length=np.asarray(raw["focal_length"], dtype=np.float64),
                f_max=np.asarray(raw["f_max"], dtype=np.float64),
                offset_px=np.asarray(raw["offset_px"], dtype=np.float64),
                r_max_px=np.asarray(raw["r_max_px"], dtype=np.float64),
                predicted=np.asarray(raw["predicted_failure"], dtype=bool),
                failure=np.asarray(raw["failure"], dtype=bool),
                camera_position=np.asarray(raw["camera_position"], dtype=np.float64),
                target_position=_align(target, t.size),
            )
        )
    return out


def _align(target: object, m: int) -> FloatArray | None:
    """The target's positions at the judged frames, (M, 3): either given so, or the whole clip
    (M + 3 frames: decisions are about frames 3 .. N-1)."""
    if target is None:
        return None
    p = np.asarray(target, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        return None
    if p.shape[0] == m:
        return p
    if p.shape[0] == m + 3:
        return p[3:]
    return None


# --- matplotlib figures ------------------------------------------------------------------------


def _figsize(kind: str, n_motions: int = 1) -> tuple[float, float]:
    """Figure size [in] of each plot; multiples of 1/4 inch, so size * DPI is exact."""
    if kind == "fmax":
        return (11.0, 8.5)
    if kind == "scores":
        return (14.0, 5.5)
    if kind == "paths":
        ncols, nrows = _grid(n_motions)
        return (4.5 * ncols, 4.25 * nrows + 0.75)
    raise ValueError(f"unknown figure kind {kind!r}")


def _grid(n: int) -> tuple[int, int]:
    """(columns, rows) of the small multiples for n panels."""
    ncols = max(1, min(3, n))
    return ncols, max(1, math.ceil(n / ncols))


def _png(fig: Figure) -> bytes:
    """The figure as a 256-colour PNG (about half the size of matplotlib's RGBA one, and no
    visible difference for line plots), without metadata: the same figure gives the same bytes."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    image = Image.fromarray(np.ascontiguousarray(rgba[..., :3]))
    palette = image.quantize(colors=256, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
    buf = io.BytesIO()
    palette.save(buf, format="PNG")
    return buf.getvalue()


def _mpl_text(text: str) -> str:
    """Text from the run (file names) for matplotlib: a '$' would start mathtext."""
    return text.replace("$", r"\$")


def _fmt(value: object, digits: int = 3) -> str:
    """A score for display: 3 decimals, or 'n/a' where undefined."""
    if value is None:
        return "n/a"
    assert isinstance(value, int | float)
    return f"{value:.{digits}f}"


def _log_limits(reference: FloatArray, values: FloatArray) -> tuple[float, float]:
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


def _clip_label(name: str, n_inf: int, n_far: int, bound: str, where: str) -> str:
    """Legend text of values drawn at an axis edge, e.g. 'f_max = +inf (12 frames) ...'."""
    parts = []
    if n_inf:
        parts.append(f"{'+∞' if where == 'top' else '0'} ({n_inf} frames)")
    if n_far:
        parts.append(f"{'>' if where == 'top' else '<'} {bound} ({n_far} frames)")
    return f"{name} = {' or '.join(parts)}: drawn at the {where}"


def _fmax_figure(s: _Sample, shot: str, clip_name: str, camera: Camera) -> Figure:
    """f_s vs f_max (log, mm), offset vs R_max (px) and the failure strip for one sample clip."""
    fig = Figure(figsize=_figsize("fmax"), dpi=DPI, layout="constrained")
    gs = fig.add_gridspec(3, 1, height_ratios=[3.2, 2.2, 0.9])
    ax1 = fig.add_subplot(gs[0])
    ax2 = fig.add_subplot(gs[1], sharex=ax1)
    ax3 = fig.add_subplot(gs[2], sharex=ax1)
    t = s.t
    fs = s.focal_length * 1e3
    fm = s.f_max * 1e3

    # Panel 1: f_s and f_max [mm], log scale; f_max = inf / 0 (or far off) drawn at the edges.
    lo, hi = _log_limits(fs, fm)
    fm_plot = np.clip(np.where(np.isnan(fm), hi, fm), lo, hi)
    ax1.plot(t, fs, color=_C_FS, lw=2.0, label="f_s: focal length used")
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
        color=_C_PRED,
        alpha=0.18,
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
            label="ground-truth failure (offset > R_max), ticks at the bottom",
        )
    for f, name in ((camera.focal_min, "min"), (camera.focal_max, "max")):
        if lo < f * 1e3 < hi:
            ax1.axhline(
                f * 1e3, color="grey", ls=":", lw=1.0, label=f"zoom {name} ({f * 1e3:g} mm)"
            )
    ax1.set_yscale("log")
    ax1.set_ylim(lo, hi)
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
        color=_C_TRUTH,
        alpha=0.12,
        lw=0,
        label="ground-truth failure (offset > R_max)",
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
    ax3.set_yticks([0.0, 1.0], ["predicted\n(f_s > f_max)", "ground truth\n(offset > R_max)"])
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

    c = s.confusion
    fig.suptitle(
        f"{MOTION_NAMES.get(s.motion, s.motion.value)}, {shot} shot: precision "
        f"{_fmt(c.precision)}, recall {_fmt(c.recall)} on this clip ({int(s.failure.sum())} "
        f"failures, {int(s.predicted.sum())} predicted, {t.size} frames)\n"
        f"clip {_mpl_text(clip_name)}",
        fontsize=11,
    )
    return fig


def _paths_figure(samples: Sequence[_Sample], shot: str, clip_name: str) -> Figure:
    """Top-down east-north paths of the target and the UAV, one panel per motion type."""
    ncols, nrows = _grid(len(samples))
    fig = Figure(figsize=_figsize("paths", len(samples)), dpi=DPI, layout="constrained")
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
            f"P {_fmt(c.precision)}, R {_fmt(c.recall)}",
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
    fig.suptitle(
        f"Top-down view (east-north, metres), {shot} shot, clip {_mpl_text(clip_name)}{note}",
        fontsize=11,
    )
    return fig


def _scores_figure(doc: Mapping[str, Any], noise_sigma: float) -> Figure:
    """Bars of F/P/R per shot type vs the paper's Table 1, and the scores vs the noise sigma."""
    fig = Figure(figsize=_figsize("scores"), dpi=DPI, layout="constrained")
    ax1, ax2 = fig.subplots(1, 2, width_ratios=[1.25, 1.0])
    shots: list[str] = list(doc["params"]["shots"])
    rows: dict[str, Mapping[str, Any]] = {s: doc["by_shot"][s] for s in shots}
    rows["Mean"] = doc["mean"]
    width = 0.13
    for i, name in enumerate(rows):
        paper = PAPER_TABLE_1.get(name)
        for j, (key, _label, idx, colour) in enumerate(_METRICS):
            x_ours = i + (2 * j - 2.5) * width
            ours = rows[name][key]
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
    ax1.set_ylabel("score (positive = tracking failure)")
    ax1.set_xlabel("shot type (mean over motion types)")
    ax1.grid(True, axis="y", alpha=0.25)
    ax1.legend(
        handles=[Patch(color=c, label=label) for _k, label, _i, c in _METRICS]
        + [Patch(facecolor="white", edgecolor="0.3", hatch="///", label="paper, Table 1")],
        loc="upper center",
        ncols=4,
        fontsize=8,
    )
    ax1.set_title(f"This run (solid) vs the paper (hatched); noise sigma = {noise_sigma:g} m")

    sweep: Mapping[str, Mapping[str, Any]] = doc["sigma_sweep"]
    if not sweep:
        ax2.text(0.5, 0.5, "no noise sweep in this run", ha="center", va="center")
        ax2.set_axis_off()
        return fig
    sigmas = [float(k) for k in sweep]
    twin = ax2.twinx()
    colours = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    for k, shot in enumerate(shots):
        colour = colours[k % len(colours)]
        f1 = [_nan(row["by_shot"][shot]["f1"]) for row in sweep.values()]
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
    mean = [_nan(row["mean"]["f1"]) for row in sweep.values()]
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


# --- plotly ------------------------------------------------------------------------------------


def _plotly_div(s: _Sample, shot: str, clip_name: str) -> str:
    """One interactive f_s vs f_max figure, plotly.js inline (the page's only copy of it)."""
    import plotly.graph_objects as go

    t = [round(float(v), 4) for v in s.t]
    fs = s.focal_length * 1e3
    fm = s.f_max * 1e3
    lo, hi = _log_limits(fs, fm)
    fm_plot = np.clip(np.where(np.isnan(fm), hi, fm), lo, hi)
    fm_text = ["+inf" if math.isinf(v) and v > 0 else f"{v:.4g} mm" for v in (float(x) for x in fm)]
    fig = go.Figure()
    fig.add_trace(
        go.Scatter(
            x=t,
            y=[round(float(v), 5) for v in fs],
            name="f_s (focal length used)",
            mode="lines",
            line={"color": "#1f77b4", "width": 3},
            hovertemplate="t = %{x:.3f} s<br>f_s = %{y:.4g} mm<extra></extra>",
        )
    )
    fig.add_trace(
        go.Scatter(
            x=t,
            y=[round(float(v), 5) for v in fm_plot],
            name="f_max (inf / off-scale clipped to the edges)",
            mode="lines",
            line={"color": "black", "width": 1},
            text=fm_text,
            hovertemplate="t = %{x:.3f} s<br>f_max = %{text}<extra></extra>",
        )
    )
    for mask, name, colour, symbol, ys in (
        (s.predicted, "predicted failure (f_s > f_max)", "#ff7f0e", "triangle-down", fm_plot),
        (s.failure, "ground-truth failure (offset > R_max)", "#d62728", "line-ns-open", fs),
    ):
        idx = np.flatnonzero(mask)
        fig.add_trace(
            go.Scatter(
                x=[t[i] for i in idx],
                y=[round(float(ys[i]), 5) for i in idx],
                name=name,
                mode="markers",
                marker={"color": colour, "symbol": symbol, "size": 9, "line": {"width": 2}},
                hovertemplate="t = %{x:.3f} s<extra>" + html.escape(name) + "</extra>",
            )
        )
    c = s.confusion
    fig.update_layout(
        title={
            "text": html.escape(
                f"{MOTION_NAMES.get(s.motion, s.motion.value)}, {shot} shot, clip {clip_name}: "
                f"precision {_fmt(c.precision)}, recall {_fmt(c.recall)}"
            )
        },
        xaxis={"title": {"text": "clip time [s]"}},
        yaxis={
            "title": {"text": "focal length [mm] (log)"},
            "type": "log",
            "range": [math.log10(lo), math.log10(hi)],
        },
        template="plotly_white",
        height=520,
        legend={"orientation": "h", "y": -0.2},
        margin={"l": 70, "r": 20, "t": 60, "b": 40},
    )
    div: str = fig.to_html(
        full_html=False,
        include_plotlyjs=True,
        div_id=PLOTLY_DIV_ID,
        config={"displaylogo": False, "responsive": True},
    )
    return div


# --- HTML ----------------------------------------------------------------------------------------

_CSS = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1200px; padding: 0 1em;
       color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 1.8em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; }
th { background: #f2f2f2; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.main td { font-weight: bold; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; } .note { color: #555; font-size: 0.9em; }
code { background: #f4f4f4; padding: 0 0.2em; }
"""


def _e(value: object) -> str:
    return html.escape(str(value), quote=True)


def _table(
    header: Sequence[str],
    rows: Iterable[Sequence[object]],
    num_from: int = 1,
    classes: Sequence[str] | None = None,
) -> str:
    """An HTML table; cells from column ``num_from`` on are right-aligned numbers."""
    out = ["<table>", "<tr>" + "".join(f"<th>{_e(h)}</th>" for h in header) + "</tr>"]
    for r, row in enumerate(rows):
        cls = f' class="{_e(classes[r])}"' if classes and classes[r] else ""
        cells = "".join(
            f'<td class="num">{_e(v)}</td>' if i >= num_from else f"<td>{_e(v)}</td>"
            for i, v in enumerate(row)
        )
        out.append(f"<tr{cls}>{cells}</tr>")
    out.append("</table>")
    return "\n".join(out)


def _counts(row: Mapping[str, Any]) -> list[object]:
    """frames, failures (rate), tp, fp, tn, fn of a score row."""
    tp, fp, tn, fn = (int(row[k]) for k in ("tp", "fp", "tn", "fn"))
    n = tp + fp + tn + fn
    return [n, f"{tp + fn} ({(tp + fn) / max(n, 1):.1%})", tp, fp, tn, fn]


_COUNT_HEADER = ("frames", "failures", "TP", "FP", "TN", "FN")


def _scores_rows(rows: Mapping[str, Mapping[str, Any]], paper: bool) -> str:
    header = ["", "F-measure", "Precision", "Recall"]
    if paper:
        header += ["paper F", "paper P", "paper R"]
    body = []
    for name, r in rows.items():
        cells: list[object] = [name, _fmt(r["f1"]), _fmt(r["precision"]), _fmt(r["recall"])]
        if paper:
            ref = PAPER_TABLE_1.get(name)
            cells += [f"{v:.3f}" for v in ref] if ref else ["", "", ""]
        body.append(cells + _counts(r))
    return _table(header + list(_COUNT_HEADER), body)


def _params_table(params: Mapping[str, Any]) -> str:
    rows = [
        (k, v if isinstance(v, str) else json.dumps(v, ensure_ascii=False))
        for k, v in params.items()
    ]
    return _table(["parameter", "value"], rows, num_from=99)


def _img(name: str, data: bytes, caption: str) -> str:
    b64 = base64.b64encode(data).decode("ascii")
    return (
        f'<figure id="{_e(name)}"><img src="data:image/png;base64,{b64}" '
        f'alt="{_e(name)}" data-file="{_e(name)}">'
        f"<figcaption><code>{_e(name)}</code>: {_e(caption)}</figcaption></figure>"
    )


def _html_page(
    result: EvaluationResult,
    doc: Mapping[str, Any],
    samples: Sequence[_Sample],
    pngs: Mapping[str, bytes],
    interactive: str,
) -> str:
    """The whole page; every text from the run is escaped, the plotly div is plotly's own."""
    p = doc["params"]
    cfg = result.config
    shots: list[str] = list(p["shots"])
    main_reading = f"{p['q_estimator']}/{p['ground_truth']}"
    parts: list[str] = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        "<title>uavcine evaluation report</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>uavcine evaluation: shot-type feasibility rule "
        "f<sub>s</sub> &le; f<sub>max</sub></h1>",
        "<p>"
        + _e(
            f"{doc['clips']} clips x {doc['frames_per_cell']} decisions per (shot, motion) cell; "
            f"noise {p['noise_model']} sigma = {p['noise_sigma_m']} m; q_t reading "
            f"{p['q_estimator']}; ground truth {p['ground_truth']}. Positive class: "
            f"{doc['positive_class']} (a predicted or actual tracking failure). Rows aggregate "
            "cells by macro-averaging precision and recall, as the paper's Mean row does."
        )
        + "</p>",
        '<p class="note">Contents: <a href="#params">parameters</a> · <a href="#table1">Table 1'
        '</a> · <a href="#motion">per motion</a> · <a href="#cells">per cell</a> · '
        '<a href="#readings">readings</a> · <a href="#sweep">noise sweep</a> · '
        '<a href="#feasible">positive = feasible</a> · <a href="#figures">figures</a> · '
        '<a href="#interactive">interactive</a></p>',
    ]

    parts.append('<h2 id="params">Parameters</h2>')
    parts.append(_params_table(p))
    clips = ", ".join(result.clips)
    parts.append(
        f"<details><summary>{_e(len(result.clips))} clips</summary><p>{_e(clips)}</p></details>"
    )

    by_shot: dict[str, Mapping[str, Any]] = {s: doc["by_shot"][s] for s in shots}
    by_shot["Mean"] = doc["mean"]
    parts.append('<h2 id="table1">Per shot type, mean over motion types (Table 1)</h2>')
    parts.append(_scores_rows(by_shot, paper=True))
    parts.append(
        '<p class="note">Paper: F-measure, precision, recall of its Table 1 (the paper does not '
        "give its noise level; see the noise sweep for how the scores move with it).</p>"
    )
    parts.append(_img("scores.png", pngs["scores.png"], "scores vs Table 1, and vs noise sigma."))

    by_motion: dict[str, Mapping[str, Any]] = {
        MOTION_NAMES.get(MotionType(m), m): doc["by_motion"][m] for m in p["motions"]
    }
    parts.append('<h2 id="motion">Per motion type, mean over shot types</h2>')
    parts.append(_scores_rows(by_motion, paper=False))

    parts.append('<h2 id="cells">Per (shot, motion) cell: F-measure (precision / recall)</h2>')
    cell_rows = []
    for s in shots:
        row: list[object] = [s]
        for m in p["motions"]:
            c = doc["by_shot_motion"][f"{s}/{m}"]
            row.append(f"{_fmt(c['f1'])} ({_fmt(c['precision'])} / {_fmt(c['recall'])})")
        cell_rows.append(row)
    parts.append(
        _table(["shot"] + [MOTION_NAMES.get(MotionType(m), m) for m in p["motions"]], cell_rows)
    )

    parts.append('<h2 id="readings">Readings of q_t / ground truth</h2>')
    readings = []
    classes = []
    for name, v in doc["variants"].items():
        m = v["mean"]
        per_shot = [_fmt(v["by_shot"][s]["f1"]) for s in shots]
        label = f"{name} (this run)" if name == main_reading else name
        readings.append([label, _fmt(m["f1"]), _fmt(m["precision"]), _fmt(m["recall"]), *per_shot])
        classes.append("main" if name == main_reading else "")
    parts.append(
        _table(
            ["q_t / ground truth", "Mean F", "Mean P", "Mean R"] + [f"{s} F" for s in shots],
            readings,
            classes=classes,
        )
    )

    parts.append('<h2 id="sweep">Noise sweep: F-measure per shot type (failure rate)</h2>')
    sweep: Mapping[str, Mapping[str, Any]] = doc["sigma_sweep"]
    if sweep:
        sweep_rows = []
        for sigma, r in sweep.items():
            cells: list[object] = [sigma]
            cells += [
                f"{_fmt(r['by_shot'][s]['f1'])} ({float(r['failure_rate'][s]):.1%})" for s in shots
            ]
            cells += [
                _fmt(r["mean"]["f1"]),
                _fmt(r["mean"]["precision"]),
                _fmt(r["mean"]["recall"]),
            ]
            sweep_rows.append(cells)
        parts.append(
            _table(["sigma [m]", *shots, "Mean F", "Mean P", "Mean R"], sweep_rows, num_from=0)
        )
    else:
        parts.append('<p class="note">No noise sweep in this run.</p>')

    flipped = doc["positive_feasible"]
    pf: dict[str, Mapping[str, Any]] = {s: flipped["by_shot"][s] for s in shots}
    pf["Mean"] = flipped["mean"]
    parts.append('<h2 id="feasible">The same counts with positive = feasible</h2>')
    parts.append(_scores_rows(pf, paper=True))

    parts.append('<h2 id="figures">Figures</h2>')
    parts.append(
        _img(
            "paths.png",
            pngs["paths.png"],
            f"top-down paths of the target and the UAV for clip {result.clips[0]}, "
            f"{cfg.shots[-1].value} shot; UAV positions coloured by the rule's outcome.",
        )
        if result.clips
        else _img("paths.png", pngs["paths.png"], "top-down paths.")
    )
    for sample in samples:
        name = f"fmax_{sample.motion.value}.png"
        parts.append(
            _img(
                name,
                pngs[name],
                f"{MOTION_NAMES.get(sample.motion, sample.motion.value)}: f_s vs f_max, and "
                "the target's offset vs R_max, over the sample clip.",
            )
        )

    parts.append('<h2 id="interactive">Interactive: f<sub>s</sub> vs f<sub>max</sub></h2>')
    if interactive:
        name = MOTION_NAMES.get(samples[0].motion, samples[0].motion.value)
        parts.append(
            f'<p class="note">{_e(name)}, sample clip (zoom: drag; reset: double-click). '
            "plotly.js is embedded in this page: it works offline.</p>"
        )
        parts.append(f'<div style="height:540px">{interactive}</div>')
    else:
        parts.append('<p class="note">No sample clip in this result.</p>')
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"

"""The ``uavcine evaluate --report`` output: PNG plots and one self-contained HTML page.

:func:`write_evaluation_report` writes into a directory

* ``fmax_<motion>.png``: for the sample clip of each motion type (the first clip, the tightest
  shot of the run), over its 6 s with the most failures and predictions, the focal length used
  f_s against f_max, and the target's distance from the image centre against R_max, with the
  predicted and the ground-truth failures;
* ``paths.png``: top-down (east-north) paths of the target and of the UAV for those clips, the
  UAV's positions coloured by the outcome of the rule;
* ``scores.png``: F-measure, precision and recall per shot type next to the paper's Table 1, and
  the F-measure and failure rate against the noise sigma;
* ``index.html``: every table of :meth:`EvaluationResult.to_json`, the PNGs (embedded as data
  URIs), one inline SVG chart of f_s vs f_max and, last and collapsed, the run's parameters: the
  page needs no other file, no script and no network, and stays under 1 MB.

Everything is rendered in memory first and the files are written only once all of it succeeded,
each to a temporary name then renamed (:func:`uavcine.util.io.atomic_path`), ``index.html`` last: a
failure leaves no partial file, and an ``index.html`` is always that of a complete report. The
same result gives byte-identical files (no dates, versions or random ids are embedded).

The figures are drawn in :mod:`uavcine.report.evaluation_figures`; the page, its tables and the
PNG encoding come from :mod:`uavcine.report.kit`.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from uavcine.experiments.evaluation import EvaluationResult
from uavcine.experiments.reading_map import ReadingMap
from uavcine.model.motions import MotionType
from uavcine.report.evaluation_figures import (
    MOTION_NAMES,
    WINDOW_S,
    Sample,
    fmax_figure,
    load_samples,
    log_limits,
    log_ticks,
    paths_figure,
    reading_map_figure,
    scores_figure,
)
from uavcine.report.kit import (
    VIEWPORT,
    esc,
    figure,
    fmt_score,
    mpl_text,
    page,
    palette_png,
    relative_link,
    table,
    write_files,
)
from uavcine.report.tables import PAPER_TABLE_1, noise_text, table1_score
from uavcine.report.tracker_tables import AGREEMENT_HEAD, agreement_cells
from uavcine.util.io import write_text

__all__ = [
    "CHART_ID",
    "chart_svg",
    "reading_map_markdown",
    "write_evaluation_report",
    "write_reading_map",
]

#: id of the inline SVG chart (fixed, so that the page is byte-stable).
CHART_ID = "uavcine-fmax-chart"
#: palette size of the embedded PNGs (line plots of a few flat colours).
PAGE_COLOURS = 32


def write_evaluation_report(
    result: EvaluationResult,
    out_dir: str | os.PathLike[str],
    *,
    video: str | os.PathLike[str] | None = None,
) -> Path:
    """Write the PNG plots and the self-contained HTML page of an evaluation.

    Parameters
    ----------
    result : EvaluationResult
        What :func:`uavcine.experiments.evaluation.run_evaluation` returned. Its ``samples``
        give the per-frame plots, the target's path included (``samples[m]["target_position"]``;
        without it the top-down plot shows the UAV paths only). No track is read again.
    out_dir : str or os.PathLike
        Directory to write into (created if needed). Existing files of the same names are
        replaced; other files are left alone.
    video : str or os.PathLike, optional
        The tracker run's video (``evaluate --video``), linked from the page by its path
        relative to ``out_dir`` (:func:`uavcine.report.kit.relative_link`); it is not copied.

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
    samples = load_samples(result)
    camera = result.config.sim.camera
    shot = result.config.shots[-1].value
    clip_name = result.clips[0] if result.clips else "?"

    # 32 colours: the page embeds eight PNGs and must stay under 1 MB.
    pngs: dict[str, bytes] = {}
    for s in samples:
        fig = fmax_figure(s, shot, clip_name, camera)
        pngs[f"fmax_{s.motion.value}.png"] = palette_png(fig, PAGE_COLOURS)
    pngs["paths.png"] = palette_png(paths_figure(samples, shot, clip_name), PAGE_COLOURS)
    pngs["scores.png"] = palette_png(scores_figure(doc, result.config.noise_sigma), PAGE_COLOURS)
    interactive = chart_svg(samples[0], shot, clip_name) if samples else ""
    link = None if video is None else _video_link(Path(video), out)
    html = _html_page(result, doc, samples, pngs, interactive, link)

    write_files(out, pngs)
    index = out / "index.html"
    write_text(index, html)
    return index


def reading_map_markdown(doc: Mapping[str, Any], limit: int = 12) -> str:
    """The reading map's nearest readings as a Markdown table: per reading its nearest sigma,
    the distance to Table 1 over F/P/R and over F alone, and F / P / R per shot type."""
    shots = [s for s in doc["paper_table_1"] if s in doc["params"]["shots"]]
    f1_only = {(r["positive"], r["q_estimator"], r["ground_truth"]): r for r in doc["nearest_f1"]}
    head = ["positive", "q_t", "ground truth", "sigma [m]", "distance", "F only (sigma)"]
    lines = [
        "| " + " | ".join(head + [f"{s} F / P / R" for s in shots]) + " |",
        "|" + "---|" * (len(head) + len(shots)),
    ]
    paper = ["paper", "", "", "", "", ""] + [
        " / ".join(f"{v:.3f}" for v in doc["paper_table_1"][s].values()) for s in shots
    ]
    lines.append("| " + " | ".join(paper) + " |")
    for r in doc["nearest"][:limit]:
        lo, hi = r["sigma_within_0.005"]
        f = f1_only[(r["positive"], r["q_estimator"], r["ground_truth"])]
        cells = [
            r["positive"],
            r["q_estimator"],
            r["ground_truth"],
            f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}",
            fmt_score(r["distance"]),
            f"{fmt_score(f['distance'])} ({f['sigma']:g})",
        ]
        cells += [
            " / ".join(
                fmt_score(table1_score(r["scores"][s], k)) for k in ("f1", "precision", "recall")
            )
            for s in shots
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_reading_map(result: ReadingMap, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Write ``reading_map.json``, ``reading_map.md`` (:func:`reading_map_markdown`) and
    ``reading_map.png`` (:func:`~uavcine.report.evaluation_figures.reading_map_figure`) into
    ``out_dir`` (created if needed), each to a temporary name and renamed, all rendered first."""
    doc = result.to_json()
    files = {
        "reading_map.json": (json.dumps(doc, indent=2, allow_nan=False) + "\n").encode(),
        "reading_map.md": reading_map_markdown(doc).encode(),
        "reading_map.png": palette_png(reading_map_figure(doc), PAGE_COLOURS),
    }
    return write_files(out_dir, files)


# --- inline SVG chart ------------------------------------------------------------------------


def chart_svg(s: Sample, shot: str, clip_name: str) -> str:
    """f_s vs f_max over the sample clip as an inline ``<svg>`` (vector: it zooms with the
    browser, no script, a few hundred kB at most; it replaced a 4.8 MB plotly.js chart).

    Deterministic: no date in the metadata and a fixed id salt, so the page stays byte-stable.
    """
    fs = s.focal_length * 1e3
    fm = s.f_max * 1e3
    lo, hi = log_limits(fs, fm)
    fm_plot = np.clip(np.where(np.isnan(fm), hi, fm), lo, hi)
    fig = Figure(figsize=(12.0, 4.5), layout="constrained")
    ax = fig.add_subplot()
    ax.fill_between(
        s.t,
        lo,
        hi,
        where=s.predicted,
        step="mid",
        color="tab:orange",
        alpha=0.18,
        lw=0,
        label="predicted failure (f_s > f_max)",
    )
    if s.failure.any():
        ax.plot(
            s.t[s.failure],
            np.full(int(s.failure.sum()), 0.03),
            "|",
            color="tab:red",
            ms=8,
            transform=ax.get_xaxis_transform(),
            label="ground-truth failure (offset > R_max)",
            zorder=2,
        )
    ax.plot(s.t, fm_plot, color="black", lw=0.9, label="f_max (inf / off-scale: at the edges)")
    ax.plot(s.t, fs, color="tab:blue", lw=2.0, label="f_s (focal length used)", zorder=5)
    ax.set_yscale("log")
    ax.set_ylim(lo, hi)
    log_ticks(ax)
    ax.set_xlabel("clip time [s]")
    ax.set_ylabel("focal length [mm] (log)")
    ax.grid(True, which="both", alpha=0.25)
    ax.legend(loc="upper left", fontsize=9, ncols=2, framealpha=0.9)
    c = s.confusion
    ax.set_title(
        mpl_text(
            f"{MOTION_NAMES.get(s.motion, s.motion.value)}, {shot} shot, clip {clip_name}: "
            f"precision {fmt_score(c.precision)}, recall {fmt_score(c.recall)}"
        ),
        fontsize=11,
    )
    buf = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": "uavcine", "svg.fonttype": "none"}):
        fig.savefig(buf, format="svg", metadata={"Date": None})
    svg = buf.getvalue()
    # The XML prolog and DOCTYPE are not allowed inside HTML: keep the <svg> element only.
    svg = svg[svg.index("<svg") :]
    return svg.replace(
        "<svg ", f'<svg id="{CHART_ID}" role="img" style="max-width:100%;height:auto" ', 1
    )


# --- HTML ----------------------------------------------------------------------------------------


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
        cells: list[object] = [
            name,
            *(fmt_score(table1_score(r, k)) for k in ("f1", "precision", "recall")),
        ]
        if paper:
            ref = PAPER_TABLE_1.get(name)
            cells += [f"{v:.3f}" for v in ref] if ref else ["", "", ""]
        body.append(cells + _counts(r))
    return table(header + list(_COUNT_HEADER), body)


def _params_table(params: Mapping[str, Any]) -> str:
    rows = [
        (k, v if isinstance(v, str) else json.dumps(v, ensure_ascii=False))
        for k, v in params.items()
    ]
    return table(["parameter", "value"], rows, num_from=None)


def _html_page(
    result: EvaluationResult,
    doc: Mapping[str, Any],
    samples: Sequence[Sample],
    pngs: Mapping[str, bytes],
    interactive: str,
    video: str | None = None,
) -> str:
    """The whole page (:func:`uavcine.report.kit.page`); every text from the run is escaped
    (the SVG's text through matplotlib's own escaping)."""
    p = doc["params"]
    cfg = result.config
    shots: list[str] = list(p["shots"])
    main_reading = f"{p['q_estimator']}/{p['ground_truth']}"
    parts: list[str] = [
        "<h1>uavcine evaluation: shot-type feasibility rule "
        "f<sub>s</sub> &le; f<sub>max</sub></h1>",
        "<p>"
        + esc(
            f"{doc['clips']} clips x {doc['frames_per_cell']} decisions per (shot, motion) cell; "
            f"noise {noise_text(p)}; q_t reading "
            f"{p['q_estimator']}; ground truth {p['ground_truth']}; protocol {p['protocol']}. "
            f"Positive class: {doc['positive_class']}. Rows of several cells show the macro "
            "average of their cells' precision and recall, as the paper's Mean row does (the "
            "JSON's *_macro keys; its precision, recall and f1 are those of the summed counts)."
        )
        + "</p>",
        '<p class="note">Contents: <a href="#table1">Table 1'
        '</a> · <a href="#motion">per motion</a> · <a href="#cells">per cell</a> · '
        '<a href="#readings">readings</a> · '
        + ('<a href="#sweep">noise sweep</a> · ' if doc["sigma_sweep"] else "")
        + '<a href="#feasible">other positive class</a> · <a href="#figures">figures</a> · '
        '<a href="#interactive">vector chart</a> · <a href="#params">parameters</a></p>',
    ]

    by_shot: dict[str, Mapping[str, Any]] = {s: doc["by_shot"][s] for s in shots}
    by_shot["Mean"] = doc["mean"]
    parts.append('<h2 id="table1">Per shot type, mean over motion types (Table 1)</h2>')
    parts.append(_scores_rows(by_shot, paper=True))
    parts.append(
        '<p class="note">Paper: F-measure, precision, recall of its Table 1 (the paper does not '
        "give its noise level; see the noise sweep for how the scores move with it).</p>"
    )
    parts.append(figure("scores.png", pngs["scores.png"], "scores vs Table 1, and vs noise sigma."))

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
            row.append(
                f"{fmt_score(c['f1'])} ({fmt_score(c['precision'])} / {fmt_score(c['recall'])})"
            )
        cell_rows.append(row)
    parts.append(
        table(["shot"] + [MOTION_NAMES.get(MotionType(m), m) for m in p["motions"]], cell_rows)
    )

    parts.append('<h2 id="readings">Readings of q_t / ground truth</h2>')
    readings = []
    classes = []
    for name, v in doc["variants"].items():
        m = v["mean"]
        per_shot = [fmt_score(table1_score(v["by_shot"][s], "f1")) for s in shots]
        label = f"{name} (this run)" if name == main_reading else name
        readings.append(
            [
                label,
                *(fmt_score(table1_score(m, k)) for k in ("f1", "precision", "recall")),
                *per_shot,
            ]
        )
        classes.append("main" if name == main_reading else "")
    parts.append(
        table(
            ["q_t / ground truth", "Mean F", "Mean P", "Mean R"] + [f"{s} F" for s in shots],
            readings,
            classes=classes,
        )
    )

    sweep: Mapping[str, Mapping[str, Any]] = doc["sigma_sweep"]
    if sweep:
        parts.append('<h2 id="sweep">Noise sweep: F-measure per shot type (failure rate)</h2>')
        sweep_rows = []
        for sigma, r in sweep.items():
            cells: list[object] = [sigma]
            cells += [
                f"{fmt_score(table1_score(r['by_shot'][s], 'f1'))} "
                f"({float(r['failure_rate'][s]):.1%})"
                for s in shots
            ]
            cells += [fmt_score(table1_score(r["mean"], k)) for k in ("f1", "precision", "recall")]
            sweep_rows.append(cells)
        parts.append(
            table(["sigma [m]", *shots, "Mean F", "Mean P", "Mean R"], sweep_rows, num_from=0)
        )

    other = "feasible" if doc["positive_class"] == "infeasible" else "infeasible"
    flipped = doc[f"positive_{other}"]
    pf: dict[str, Mapping[str, Any]] = {s: flipped["by_shot"][s] for s in shots}
    pf["Mean"] = flipped["mean"]
    parts.append(f'<h2 id="feasible">The same counts with positive = {other}</h2>')
    parts.append(_scores_rows(pf, paper=True))
    if "p_failure" in doc:
        block = doc["p_failure"]
        keys = ("mean_p_failure", "failure_rate", "brier", "roc_auc")
        pf_rows = [
            [name, r["frames"], *(fmt_score(r[k]) for k in keys)]
            for name, r in {**block["by_shot"], "all": block["all"]}.items()
        ]
        parts.append(f'<h2 id="pfailure">P(failure) of {esc(p["q_estimator"])}</h2>')
        parts.append(
            table(["", "frames", "mean P(failure)", "failure rate", "Brier", "ROC AUC"], pf_rows)
        )

    if "agreement" in doc:
        parts.append(_agreement_section(doc["agreement"], shots, video))
    parts.append('<h2 id="figures">Figures</h2>')
    parts.append(
        figure(
            "paths.png",
            pngs["paths.png"],
            f"top-down paths of the target and the UAV for clip {result.clips[0]}, "
            f"{cfg.shots[-1].value} shot; UAV positions coloured by the rule's outcome.",
        )
        if result.clips
        else figure("paths.png", pngs["paths.png"], "top-down paths.")
    )
    for sample in samples:
        name = f"fmax_{sample.motion.value}.png"
        parts.append(
            figure(
                name,
                pngs[name],
                f"{MOTION_NAMES.get(sample.motion, sample.motion.value)}: f_s vs f_max, and "
                f"the target's offset vs R_max, over {WINDOW_S:g} s of the sample clip (the "
                "window with the most failures and predictions; the whole clip in the vector "
                "chart below for the first motion).",
            )
        )

    parts.append('<h2 id="interactive">Vector chart: f<sub>s</sub> vs f<sub>max</sub></h2>')
    if interactive:
        name = MOTION_NAMES.get(samples[0].motion, samples[0].motion.value)
        parts.append(
            f'<p class="note">{esc(name)}, sample clip, as SVG: zoom with the browser '
            "(Ctrl +) to read single frames. No script, no network.</p>"
        )
        parts.append(f'<div class="chart">{interactive}</div>')
    else:
        parts.append('<p class="note">No sample clip in this result.</p>')

    # The run's parameters last, collapsed: the results above are what a reader came for.
    clips = ", ".join(result.clips)
    parts += [
        '<h2 id="params">Parameters</h2>',
        f"<details><summary>{esc(len(p))} parameters of this run</summary>"
        + _params_table(p)
        + "</details>",
        f"<details><summary>{esc(len(result.clips))} clips</summary><p>{esc(clips)}</p></details>",
    ]
    return page("uavcine evaluation report", parts, head=[VIEWPORT])


def _agreement_section(
    agreement: Mapping[str, Any], shots: Sequence[str], video: str | None
) -> str:
    """The tracker run's agreement between the geometric ground truths and the tracker's own
    failures (the ``agreement`` block of the JSON), per shot type and over all frames, in the
    columns of the terminal table (:func:`uavcine.report.tracker_tables.agreement_cells`), and
    the video."""
    geo, jump = agreement["geometric"], agreement["jump"]
    rows = [[s, *agreement_cells(geo["by_shot"][s], jump["by_shot"][s])] for s in shots]
    rows.append(["all", *agreement_cells(geo["all"], jump["all"])])
    parts = [
        f'<h2 id="agreement">Geometric ground truth vs the {esc(agreement["tracker"])} '
        "tracker</h2>",
        '<p class="note">On the judged frames: the fraction on which both say the same, Cohen\'s '
        "kappa (agreement beyond what the two failure rates alone give), both failure rates and "
        "the counts; <em>jump</em> bounds the frame-to-frame displacement of the image, which is "
        "what a tracker that searches about its previous box must follow.</p>",
        table(["frames of", *AGREEMENT_HEAD], rows),
    ]
    if video is not None:
        parts.append(
            f'<p>The first clip as the tracker saw it: <a href="{esc(video)}">{esc(video)}</a></p>'
        )
    return "\n".join(parts)


def _video_link(video: Path, out: Path) -> str:
    """``video`` as a link from the page in ``out`` (:func:`uavcine.report.kit.relative_link`):
    a path relative to the working directory would break once the page is opened."""
    return relative_link(video, out)

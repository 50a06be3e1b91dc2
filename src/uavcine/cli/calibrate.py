"""The ``uavcine calibrate`` command: :func:`register` adds it to the main typer app.

Usage::

    uavcine calibrate [--tracker NAME ...] [--trials N] [--repeats 1] [--seed 0] [--boot 500]
                      [--json PATH] [--write-models [--models PATH]]
                      [--compare | --compare-only] [--workers N] [--write-docs [--doc PATH]]

It runs the one-frame jump trials of each tracker (centred ROIs and ROIs near a border, six ROI
sizes; :func:`uavcine.experiments.calibration.calibrate`), fits each tracker's reach model
(:mod:`uavcine.experiments.reach_fit`) and prints the tables. ``--write-models`` writes the
presets, ``src/uavcine/data/tracker_models.json`` (``--models``; atomically, with a ``source``
naming this command, the OpenCV version and the seed), which
:func:`uavcine.model.tracker_models.load_tracker_models` reads. ``--compare`` also scores the
rule with w = 1.5 and with the fitted models against the trackers' failures (minutes);
``--compare-only`` does that with the shipped models. The documentation is left alone unless
``--write-docs`` is given: then the calibration, model, comparison and agreement blocks of
``--doc`` (``docs/trackers.md``) are replaced, each atomically. Progress goes to stderr.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Annotated

import typer

import uavcine
from uavcine.cli.common import JSON_HELP, scene_option, to_stdout, write_result
from uavcine.loop.params import NAMES, check_name
from uavcine.util.extras import ensure
from uavcine.util.io import check_output_paths, write_text

__all__ = ["calibrate_command", "register", "replace_block", "update_doc"]

CALIBRATION_BLOCK = ("<!-- calibration:begin -->", "<!-- calibration:end -->")
MODELS_BLOCK = ("<!-- tracker-models:begin -->", "<!-- tracker-models:end -->")
CELLS_BLOCK = ("<!-- tracker-cells:begin -->", "<!-- tracker-cells:end -->")
COMPARISON_BLOCK = ("<!-- comparison:begin -->", "<!-- comparison:end -->")
AGREEMENT_BLOCK = ("<!-- agreement:begin -->", "<!-- agreement:end -->")
CANVAS_BLOCK = ("<!-- wide-canvas:begin -->", "<!-- wide-canvas:end -->")


def register(app: typer.Typer) -> None:
    """Add ``calibrate`` to a typer app."""
    app.command("calibrate")(calibrate_command)


def replace_block(text: str, begin: str, end: str, body: str) -> str:
    """``text`` with the block between the markers ``begin`` and ``end`` replaced by ``body``
    (the block appended at the end when the markers are missing)."""
    block = f"{begin}\n{body}\n{end}"
    if begin in text and end in text:
        i, j = text.index(begin), text.index(end) + len(end)
        return text[:i] + block + text[j:]
    return text.rstrip("\n") + "\n\n" + block + "\n"


def update_doc(path: Path, markers: tuple[str, str], body: str) -> None:
    """Replace one block of a markdown file, atomically (a missing file is started)."""
    text = path.read_text(encoding="utf-8") if path.is_file() else "# Trackers\n"
    write_text(path, replace_block(text, *markers, body))


def _command(
    trackers: list[str] | None,
    trials: int | None,
    repeats: int,
    seed: int,
    boot: int,
    compare: bool,
    compare_only: bool,
    workers: int,
    json_out: Path | None,
    write_models: bool = False,
    models: Path | None = None,
    scene: str = "sphere",
    canvas: str | None = None,
) -> str:
    """The command line of this run (its non-default options), for the docs' notes."""
    words = ["uavcine calibrate"]
    words += [f"--tracker {t}" for t in trackers or ()]
    words += [f"--trials {trials}"] if trials is not None else []
    for flag, value, default in (
        ("--repeats", repeats, 1),
        ("--seed", seed, 0),
        ("--boot", boot, 500),
        ("--workers", workers, 1),
    ):
        if value != default:
            words.append(f"{flag} {value}")
    words += ["--compare"] if compare else []
    words += ["--compare-only"] if compare_only else []
    words += [f"--json {json_out}"] if json_out is not None else []
    words += ["--write-models"] if write_models else []
    words += [f"--models {models}"] if models is not None else []
    words += [f"--canvas {canvas}"] if canvas is not None else []
    words += [f"--scene {scene}"] if scene != NAMES["scene"][0] else []
    return " ".join(words)


def _err(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _canvas(text: str) -> tuple[int, int]:
    """``WxH`` -> (W, H), a 16:9 canvas at least 640x360 (``ValueError`` naming ``--canvas``)."""
    parts = text.lower().split("x")
    try:
        w, h = (int(p) for p in parts)
    except ValueError:
        raise ValueError(f"--canvas must be WxH, e.g. 1920x1080: {text!r}") from None
    if w * 9 != h * 16 or w < 640:
        raise ValueError(f"--canvas must be 16:9 and at least 640x360: {text!r}")
    return w, h


def _wide(
    names: list[str],
    size: tuple[int, int],
    trials: int,
    seed: int,
    boot: int,
    command: str,
    json_out: Path | None,
    doc: Path | None,
) -> None:
    """``--canvas``: :func:`uavcine.experiments.wide_reach.compare_canvases` and its table."""
    from uavcine.experiments.wide_reach import canvas_table, compare_canvases

    t0 = time.perf_counter()
    rows = compare_canvases(names, trials=trials, seed=seed, n_boot=boot, canvas=size,
                            progress=lambda what: _err(f"  {what} ..."))  # fmt: skip
    seconds = time.perf_counter() - t0
    table = canvas_table(rows, size)
    (_err if to_stdout(json_out) else typer.echo)(table)
    _err(f"\nwide canvas: {seconds:.0f} s")
    if doc is not None:
        note = (
            f"Command: `{command}` (centred ROIs, random directions that keep the ROI in the "
            f"frame, {trials} trials per cell and canvas, {boot} bootstrap resamples); it took "
            f"{seconds:.0f} s."
        )
        update_doc(doc, CANVAS_BLOCK, table + "\n\n" + note)
    write_result(json_out, {"canvas": list(size), "rows": [r.as_dict() for r in rows]})


def calibrate_command(
    tracker: Annotated[
        list[str] | None,
        typer.Option(help="Tracker(s) to calibrate: kcf, csrt, mosse, medianflow, mil [all]."),
    ] = None,
    trials: Annotated[
        int | None,
        typer.Option(
            help="Trials per (coverage, border) cell [per tracker: kcf, mosse, medianflow 32, "
            "csrt 24, mil 20]."
        ),
    ] = None,
    repeats: Annotated[int, typer.Option(help="Repeats of each cell's trials.")] = 1,
    seed: Annotated[int, typer.Option(help="Seed of the trials' scenes and the bootstrap.")] = 0,
    boot: Annotated[int, typer.Option(help="Bootstrap resamples of each fit (0: none).")] = 500,
    compare: Annotated[
        bool, typer.Option("--compare", help="Also score w = 1.5 against the fitted models.")
    ] = False,
    compare_only: Annotated[
        bool,
        typer.Option("--compare-only", help="Skip the calibration; compare the shipped models."),
    ] = False,
    workers: Annotated[int, typer.Option(help="Processes for the comparison.")] = 1,
    json_out: Annotated[
        Path | None, typer.Option("--json", help=f"The fits and comparison. {JSON_HELP}")
    ] = None,
    write_models: Annotated[
        bool,
        typer.Option(
            "--write-models", help="Write the fitted presets to --models (off by default)."
        ),
    ] = False,
    models: Annotated[
        Path | None,
        typer.Option(help="The presets file --write-models writes [the package's own]."),
    ] = None,
    write_docs: Annotated[
        bool,
        typer.Option("--write-docs", help="Replace the tables' blocks in --doc (off by default)."),
    ] = False,
    doc: Annotated[Path, typer.Option(help="The markdown file --write-docs rewrites.")] = Path(
        "docs/trackers.md"
    ),
    scene: Annotated[str, scene_option("What the trials and the comparison render")] = NAMES[
        "scene"
    ][0],
    canvas: Annotated[
        str | None,
        typer.Option(
            help="WxH (16:9, e.g. 1920x1080): instead of the calibration, the centred reach at "
            "MCU and CU on 640x360 and on this canvas with the same ROI in pixels (the jump "
            "stays in the frame) [--trials: 16 per cell]."
        ),
    ] = None,
) -> None:
    """Measure each tracker's reach on rendered one-frame jumps (the tracker models' presets)."""
    if trials is not None and trials < 1:
        raise ValueError(f"--trials must be >= 1: {trials}")
    if repeats < 1:
        raise ValueError(f"--repeats must be >= 1: {repeats}")
    if boot < 0:
        raise ValueError(f"--boot must be >= 0: {boot}")
    if workers < 1:
        raise ValueError(f"--workers must be >= 1: {workers}")
    if compare and compare_only:
        raise ValueError("give one of --compare and --compare-only")
    size = _canvas(canvas) if canvas is not None else None
    if size is not None and (compare or compare_only or write_models):
        raise ValueError("--canvas goes alone: not with --compare, --compare-only, --write-models")
    scene = check_name("scene", scene, where="--scene")
    if write_models and compare_only:
        raise ValueError("--write-models needs a calibration: drop --compare-only")
    from uavcine.model.tracker_models import models_path

    check_output_paths(  # before the trials' minutes, not after
        [
            ("--json", json_out),
            ("--models", (models or models_path()) if write_models else models),
            ("--doc", doc if write_docs else None),
        ]
    )
    if write_docs and not doc.is_file():  # a typo would start a new file of five tables
        raise ValueError(f"--doc {doc}: no such file (--write-docs replaces its tables' blocks)")
    ensure("vision", "cv2")
    if scene != NAMES["scene"][0]:
        ensure("render", "moderngl")
    # Imported here, not at the top: OpenCV and the model stack would otherwise load with every
    # command of the CLI, which registers this one at start-up.
    import cv2

    from uavcine.experiments.calibration import (
        CALIBRATION_TRIALS,
        COMPARISON_CONFIG,
        calibrate,
        cells_table,
        compare_w,
        models_payload,
        reach_table,
    )
    from uavcine.experiments.jump_trials import CALIBRATION_BORDERS_PX, CALIBRATION_COVERAGES
    from uavcine.model.tracker_models import TrackerModel
    from uavcine.report.tracker_tables import agreement_table, calibration_table, comparison_table
    from uavcine.util.io import write_json
    from uavcine.vision.trackers import TRACKER_NAMES, make_tracker

    names = [make_tracker(t).name for t in tracker] if tracker else list(TRACKER_NAMES)
    command = _command(
        tracker, trials, repeats, seed, boot, compare, compare_only, workers, json_out,
        write_models, models if write_models else None, scene, canvas,
    )  # fmt: skip
    t_all = time.perf_counter()
    say = _err if to_stdout(json_out) else typer.echo  # stdout holds the JSON alone
    fitted: dict[str, TrackerModel] | None = None
    out: dict[str, object] = {}
    if size is not None:
        _wide(names, size, trials or 16, seed, boot, command, json_out, doc if write_docs else None)
        return
    if not compare_only:

        def report(name: str, done: int, total: int) -> None:
            if done == total or done % 20 == 0:
                _err(f"  {name}: {done}/{total} cells")

        cal = calibrate(
            names,
            trials=trials,
            repeats=repeats,
            seed=seed,
            n_boot=boot,
            progress=report,
            scene=scene,
        )
        seconds = time.perf_counter() - t_all
        w_table, r_table, c_table = calibration_table(cal), reach_table(cal), cells_table(cal)
        say(w_table + "\n\n" + r_table + "\n\n" + c_table)
        _err(f"\ncalibration: {seconds:.0f} s")
        per_cell = (
            f"{trials}" if trials is not None
            else ", ".join(f"{n} {CALIBRATION_TRIALS[n]}" for n in names)
        )  # fmt: skip
        design = (
            f"{len(CALIBRATION_COVERAGES)} coverages x (centred + up to "
            f"{len(CALIBRATION_BORDERS_PX)} border distances), {per_cell} trials per cell"
            f"{f' x {repeats}' if repeats > 1 else ''}, 640x360, {boot} bootstrap resamples"
        )
        source = (
            f"`{command}` (uavcine {uavcine.__version__}, OpenCV {cv2.__version__}, seed {seed}; "
            f"{design}; {seconds:.0f} s on one process)"
        )
        payload = models_payload(cal, source)
        fitted = {n: tc.reach.model(source) for n, tc in cal.items()}
        out["calibration"] = {
            n: {
                "pooled": tc.pooled.as_dict(),
                "by_coverage": {f"{c:g}": fit.as_dict() for c, fit in tc.by_coverage.items()},
                "seconds": round(tc.seconds, 1),
                "warmup_losses": tc.invalid,
            }
            for n, tc in cal.items()
        }
        out["models"] = payload
        if write_models:
            target = models if models is not None else models_path()
            write_json(target, payload)
            _err(f"wrote {target}")
        if write_docs:
            note = f"Command: `{command}` ({design}); it took {seconds:.0f} s."
            update_doc(doc, CALIBRATION_BLOCK, w_table + "\n\n" + note)
            update_doc(doc, MODELS_BLOCK, r_table + "\n\n" + note)
            update_doc(doc, CELLS_BLOCK, c_table + "\n\n" + note)
    if compare or compare_only:
        t0 = time.perf_counter()
        last = [0.0]

        def tick(done: int, total: int) -> None:
            now = time.perf_counter()
            if now - last[0] > 30 or done == total:
                last[0] = now
                _err(f"  comparison: {done}/{total} clips")

        cmp = compare_w(names, fitted, workers=workers, progress=tick, scene=scene)
        seconds = time.perf_counter() - t0
        table = comparison_table(cmp)
        agreement = agreement_table(cmp)
        say(table)
        say("")
        say(agreement)
        _err(f"\ncomparison: {seconds:.0f} s")
        out["comparison"] = cmp
        if write_docs:
            cfg = COMPARISON_CONFIG
            note = (
                f"Command: `{command}` ({cfg.synthetic} synthetic cyclists x {cfg.duration_s:g} s, "
                f"{len(cfg.motions)} motions x {len(cfg.shots)} shots, sigma = "
                f"{cfg.noise_sigma:g} m, reinit 'same', 640x360); it took {seconds:.0f} s "
                f"with {workers} worker(s)."
            )
            update_doc(doc, COMPARISON_BLOCK, table + "\n\n" + note)
            update_doc(doc, AGREEMENT_BLOCK, agreement + "\n\n" + note)
    write_result(json_out, out)

"""Command-line interface: parses, calls the library, prints. No model code lives here.

Every error a user can cause ends in one line on stderr, ``uavcine: error: ...`` naming the
argument, file or field, and exit code 2; never a traceback.
"""

from __future__ import annotations

import json
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, NoReturn, TypeVar

import numpy as np
import typer
from typer.exceptions import TyperException

from uavcine.loop.params import default
from uavcine.model.constraints import max_focal_length
from uavcine.model.motions import MotionType, closed_form_fmax
from uavcine.model.shots import ShotType, focal_length_for_coverage, shot_type_for_coverage
from uavcine.util.io import write_json

T = TypeVar("T")

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Shot-type feasibility for autonomous drone cinematography.",
)


class UserError(Exception):
    """A bad input the CLI reports in one line with exit code 2."""


def fail(message: str) -> NoReturn:
    raise UserError(message)


def _emit(payload: dict[str, object], as_json: bool, text: str) -> None:
    typer.echo(json.dumps(payload, sort_keys=True) if as_json else text)


@app.command()
def fmax(
    position: Annotated[
        tuple[float, float, float], typer.Option(help="UAV position X Y Z in TCS [m].")
    ],
    deviation: Annotated[
        tuple[float, float, float], typer.Option(help="Velocity deviation Q1 Q2 Q3 in TCS [m/s].")
    ],
    r_max: Annotated[float, typer.Option("--r-max", help="Search radius R_max [px].")],
    pixel_size: Annotated[
        list[float], typer.Option(help="Pixel size SX [SY] [m]; give it twice for SY.")
    ],
    motion: Annotated[
        str, typer.Option(help="general, lts, vts, flyover, flyby, chase, orbit.")
    ] = ("general"),
    fps: Annotated[float, typer.Option(help="Frame rate F [Hz].")] = 30.0,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON object.")] = False,
) -> None:
    """Maximum focal length (Eq 1, or a motion type's closed form) for one geometry."""
    if len(pixel_size) not in (1, 2):
        fail(f"--pixel-size takes one or two values: got {len(pixel_size)}")
    px = pixel_size[0] if len(pixel_size) == 1 else tuple(pixel_size)
    kw = {"fps": fps, "r_max": r_max, "pixel_size": px}
    if motion.lower() == "general":
        f = max_focal_length(position, deviation, **kw)  # type: ignore[arg-type]
    else:
        f = closed_form_fmax(MotionType.parse(motion), position, deviation, **kw)  # type: ignore[arg-type]
    value = float(f)
    text = (
        "f_max = inf (the target does not move in the image)"
        if np.isinf(value)
        else (f"f_max = {value * 1e3:.4f} mm")
    )
    _emit(
        {"f_max_m": value if np.isfinite(value) else None, "motion": motion.lower()}, as_json, text
    )


@app.command()
def shot(
    coverage: Annotated[float, typer.Option(help="Target video-frame coverage c_s, 0-1.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON object.")] = False,
) -> None:
    """The shot type of a coverage (ELS < 5 %, VLS, LS, MS, MCU, CU >= 75 %)."""
    st = shot_type_for_coverage(coverage)
    _emit({"shot": st.value, "coverage": coverage}, as_json, st.value)


@app.command()
def focal(
    distance: Annotated[float, typer.Option(help="Camera-to-target distance z [m].")],
    target_radius: Annotated[float, typer.Option(help="Target sphere radius R_t [m].")],
    shot_name: Annotated[str | None, typer.Option("--shot", help="Shot type name.")] = None,
    coverage: Annotated[float | None, typer.Option(help="Coverage c_s, 0-1.")] = None,
    exact: Annotated[bool, typer.Option(help="Exact sphere silhouette instead of Eq 14.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON object.")] = False,
) -> None:
    """Focal length f_s for a shot type or coverage at a distance (Eq 14, Zenmuse Z30 camera)."""
    if (shot_name is None) == (coverage is None):
        fail("give exactly one of --shot and --coverage")
    c = ShotType.parse(shot_name).coverage if shot_name is not None else coverage
    f = float(focal_length_for_coverage(c, distance, target_radius, exact=exact))  # type: ignore[arg-type]
    _emit({"focal_m": f, "coverage": c, "exact": exact}, as_json, f"f_s = {f * 1e3:.4f} mm")


@app.command()
def evaluate(
    motion: Annotated[
        list[str] | None, typer.Option(help="Motion type(s); default all six.")
    ] = None,
    shot_names: Annotated[
        list[str] | None, typer.Option("--shot", help="Shot type(s); default LS, MCU, CU.")
    ] = None,
    track: Annotated[
        list[Path] | None,
        typer.Option(help="Track file(s) (.fit/.gpx/.csv); default the shipped cycling tracks."),
    ] = None,
    synthetic: Annotated[
        int | None, typer.Option(help="Number of synthetic cyclists [6; 2 with a tracker].")
    ] = None,
    duration: Annotated[
        float | None, typer.Option(help="Clip length [s] [30; 10 with a tracker].")
    ] = None,
    clips_per_track: Annotated[
        int | None, typer.Option(help="Clips per track file, 0 = all [12; 1 with a tracker].")
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the noise and the synthetic cyclists.")] = 0,
    fps: Annotated[float, typer.Option(help="Frame rate F [Hz].")] = 30.0,
    noise: Annotated[
        float, typer.Option(help="Per-axis position noise sigma, target and UAV [m].")
    ] = default("noise_sigma"),
    noise_model: Annotated[str, typer.Option(help="white or gnss.")] = "white",
    q_estimator: Annotated[str, typer.Option(help="causal, lookahead or oracle.")] = "causal",
    ground_truth: Annotated[
        str,
        typer.Option(
            help="geometric (project the true position), measured (project the measured one) "
            "or tracker (a real OpenCV tracker on rendered frames)."
        ),
    ] = "geometric",
    no_sweep: Annotated[
        bool, typer.Option("--no-sweep", help="Skip the noise sweep (always with a tracker).")
    ] = False,
    tracker: Annotated[
        str | None,
        typer.Option(help="kcf, csrt, mosse, medianflow or mil (--ground-truth tracker)."),
    ] = None,
    video: Annotated[
        Path | None, typer.Option(help="Write the first clip's camera view here (.mp4 or .gif).")
    ] = None,
    workers: Annotated[
        int, typer.Option(help="Processes for the tracker ground truth (same numbers).")
    ] = 1,
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the JSON here.")] = None,
    report: Annotated[Path | None, typer.Option(help="Write PNG plots and an HTML page here.")] = (
        None
    ),
) -> None:
    """Reproduce Table 1: score the rule f_s <= f_max against the geometric ground truth."""
    from uavcine.experiments.evaluation import (
        EvaluationConfig,
        EvaluationResult,
        run_evaluation,
    )
    from uavcine.loop.params import Q_ESTIMATORS
    from uavcine.loop.protocol import default_tracks
    from uavcine.loop.simulation import SimulationConfig
    from uavcine.report.tables import print_evaluation

    with_tracker = ground_truth == "tracker"
    if with_tracker != (tracker is not None):
        fail("--ground-truth tracker and --tracker NAME go together")
    if workers < 1:
        fail(f"--workers must be >= 1: {workers}")
    if video is not None and not with_tracker:
        fail("--video needs --ground-truth tracker")
    if with_tracker:
        from uavcine.experiments.tracker_defaults import RECOMMENDED_CLI_DEFAULTS as tracked

        synthetic = tracked.synthetic if synthetic is None else synthetic
        duration = tracked.duration_s if duration is None else duration
        clips_per_track = tracked.clips_per_track if clips_per_track is None else clips_per_track
        no_sweep = no_sweep or not tracked.sweep
    synthetic = 6 if synthetic is None else synthetic
    duration = 30.0 if duration is None else duration
    clips_per_track = 12 if clips_per_track is None else clips_per_track
    if synthetic < 0:
        fail(f"--synthetic must be >= 0: {synthetic}")
    if clips_per_track < 0:
        fail(f"--clips-per-track must be >= 0: {clips_per_track}")
    if not 0 < fps <= 1000:
        fail(f"--fps must be in (0, 1000] Hz: {fps}")
    if not 0 < duration <= 3600:
        fail(f"--duration must be in (0, 3600] s: {duration}")
    if duration * fps < 4:
        fail(f"--duration x --fps must give at least 4 frames per clip: {duration} s x {fps} Hz")
    if report is not None and report.exists() and not report.is_dir():
        fail(f"--report {report}: exists and is not a folder")
    if json_out is not None and json_out.is_dir():
        fail(f"--json {json_out}: is a folder")
    if noise < 0 or not np.isfinite(noise):
        fail(f"--noise must be a finite sigma >= 0 [m]: {noise}")
    tracks = tuple(track) if track is not None else default_tracks()
    for path in tracks:
        if not path.is_file():
            fail(f"--track {path}: no such file")
    for flag, value, allowed in (
        ("--q-estimator", q_estimator, Q_ESTIMATORS),
        ("--ground-truth", ground_truth, ("geometric", "measured", "tracker")),
        ("--noise-model", noise_model, ("white", "gnss")),
    ):
        if value not in allowed:
            fail(f"{flag} must be one of {', '.join(allowed)}: {value!r}")
    reading = "measured" if ground_truth == "measured" else "true"
    sim = SimulationConfig(fps=fps, q_estimator=q_estimator, ground_truth=reading)  # type: ignore[arg-type]
    grid: dict[str, Any] = {}
    if motion:  # in the order given, each once
        grid["motions"] = tuple(dict.fromkeys(MotionType.parse(m) for m in motion))
    if shot_names:
        grid["shots"] = tuple(dict.fromkeys(ShotType.parse(s) for s in shot_names))
    if no_sweep:
        grid["sigma_sweep"] = ()
    config = EvaluationConfig(
        tracks=tracks,
        synthetic=synthetic,
        duration_s=duration,
        clips_per_track=clips_per_track,
        seed=seed,
        noise_sigma=noise,
        noise_model=noise_model,
        sim=sim,
        **grid,
    )
    result: EvaluationResult
    if with_tracker:
        from uavcine.experiments.tracker_eval import run_tracker_evaluation
        from uavcine.report.tracker_tables import print_agreement
        from uavcine.report.video import check_video_path, write_tracking_video

        assert tracker is not None
        name = tracker
        if video is not None:
            check_video_path(video)
        tracked_result = _with_progress(
            f"tracking ({name})",
            lambda cb: run_tracker_evaluation(
                config, name, keep_video=video is not None, progress=cb, workers=workers
            ),
        )
        print_evaluation(tracked_result)
        print_agreement(tracked_result)
        result = tracked_result
        if video is not None and tracked_result.video is not None:
            write_tracking_video(video, tracked_result.video)
            typer.echo(f"wrote {video}", err=True)
    else:
        result = _with_progress("simulating", lambda cb: run_evaluation(config, progress=cb))
        print_evaluation(result)
    if report is not None:  # before the JSON: a failing report leaves no result behind
        from uavcine.report.evaluation import write_evaluation_report

        index = write_evaluation_report(result, report)
        typer.echo(f"wrote {index}", err=True)
    if json_out is not None:
        write_json(json_out, result.to_json())
        typer.echo(f"wrote {json_out}", err=True)


def _with_progress(label: str, job: Callable[[Callable[[int, int], None]], T]) -> T:
    """Run ``job(callback)`` under a rich progress bar on stderr (hidden when not a terminal)."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    console = Console(stderr=True)
    with Progress(
        TextColumn(label),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeRemainingColumn(),
        console=console,
        transient=True,
        disable=not console.is_terminal,
    ) as bar:
        task = bar.add_task(label, total=None)

        def callback(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        return job(callback)


def _register_subcommands() -> None:
    """Commands that live beside their library modules (plans, sweeps)."""
    from uavcine.cli.plans import register as register_plans
    from uavcine.cli.sweeps import register as register_sweeps

    register_plans(app)
    register_sweeps(app)


_register_subcommands()


def _one_line_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: object = None,
    line: str | None = None,
) -> None:
    """Warnings (a track cut short, ...) as one line on stderr, without the source line."""
    typer.echo(f"uavcine: warning: {message}", err=True)


def _pixel_size_pairs(args: list[str]) -> list[str]:
    """Let ``--pixel-size SX SY`` stand for ``--pixel-size SX --pixel-size SY``: typer options take
    a fixed number of values, the documented form takes one or two."""
    out = list(args)
    for i in range(len(out) - 2, 0, -1):
        if out[i - 1] == "--pixel-size" and _is_number(out[i]) and _is_number(out[i + 1]):
            out.insert(i + 1, "--pixel-size")
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def main(argv: list[str] | None = None) -> None:
    """Entry point: run the app and turn every user error into one line and exit code 2."""
    args = _pixel_size_pairs(sys.argv[1:] if argv is None else argv)
    warnings.showwarning = _one_line_warning
    try:
        code = app(args=args, prog_name="uavcine", standalone_mode=False)
        if isinstance(code, int) and code:
            sys.exit(code)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        typer.echo("uavcine: aborted", err=True)
        sys.exit(130)
    except TyperException as exc:  # typer's usage errors: bad option, missing value, no command
        ctx = getattr(exc, "ctx", None)
        if type(exc).__name__ == "NoArgsIsHelpError" and ctx is not None:
            typer.echo(ctx.get_help(), err=True)
            sys.exit(2)
        words = ctx.command_path.split()[1:] if ctx else []  # [] for the group itself
        hint = f" (see '{' '.join(['uavcine', *words, '--help'])}')" if ctx else ""
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        typer.echo(f"uavcine: error: {' '.join(message.split())}{hint}", err=True)
        sys.exit(2)
    except MemoryError:
        typer.echo(
            "uavcine: error: out of memory: reduce --duration, --fps or the clip count", err=True
        )
        sys.exit(2)
    except (
        UserError,
        ValueError,
        OSError,
        RuntimeError,
    ) as exc:  # RuntimeError: OpenCV lacks a tracker
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        typer.echo(f"uavcine: error: {msg}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()

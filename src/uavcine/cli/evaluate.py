"""The ``evaluate`` command: Table 1 of the paper, optionally against a real tracker.

The protocol's options (``--fps``, ``--noise``, ``--noise-model``, ``--q-estimator``, ``--seed``,
``--synthetic``, ``--duration``, ``--clips-per-track``, ``--heading-window``, ``--uav-noise``,
``--positive``, ``--fs``, ``--rule``, ``--tracker``, ``--dynamics``, ``--aim``,
``--drone-receiver``, ``--subject-receiver``) take their flag, default, help and validation
from :data:`uavcine.loop.params.PARAMS`, the schema the plans and sweeps use too.
``--protocol NAME`` applies a named set of values (:data:`uavcine.loop.protocol_presets.PROTOCOLS`)
first; explicit options override it. ``--seeds N`` runs the seeds ``--seed`` .. ``--seed + N - 1``
and adds Table 1's rows over them (:mod:`uavcine.experiments.over_seeds`; with ``--clip-start
random`` the seeds move the clips too). ``--reading-map DIR`` writes the reading map
(:mod:`uavcine.experiments.reading_map`) instead of the evaluation. The main app loads this
module only when the command runs (or its help is asked for): it pulls in the evaluation stack
(scipy, pydantic).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from uavcine.cli.common import (
    JSON_HELP,
    OptionErrors,
    check_receivers,
    fail,
    receiver_option,
    scene_option,
    schema_help,
    to_stdout,
    wide_console,
    write_result,
)
from uavcine.experiments.evaluation import EvaluationConfig, EvaluationResult, run_evaluation
from uavcine.experiments.options import (
    EVALUATION_GROUND_TRUTHS,
    check_aim_options,
    check_evaluation_options,
)
from uavcine.experiments.over_seeds import check_seeds
from uavcine.loop.config import GroundTruth, SimulationConfig
from uavcine.loop.params import FS_READINGS, NAMES, PARAMS, check_name
from uavcine.loop.protocol import default_tracks
from uavcine.loop.protocol_presets import PROTOCOLS, resolve_protocol
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.report.tables import print_evaluation
from uavcine.util.extras import ensure
from uavcine.util.io import check_output_paths

__all__ = ["GROUND_TRUTH_CHOICES", "evaluate", "register"]

T = TypeVar("T")

#: ``--ground-truth``: project the true position, the measured one, or run an OpenCV tracker.
GROUND_TRUTH_CHOICES = EVALUATION_GROUND_TRUTHS


def _with_default(name: str, shown: object = None) -> str:
    """Help of an option the protocol may set: its default is the ``uavcine`` protocol's."""
    return schema_help(name, f" [default: {PARAMS[name].default if shown is None else shown}]")


def _with_tracker_note(name: str) -> str:
    return schema_help(name, f" [{PARAMS[name].default}; another with --ground-truth tracker]")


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
        int | None,
        typer.Option(PARAMS["synthetic"].flag, help=_with_tracker_note("synthetic")),
    ] = None,
    duration: Annotated[
        float | None,
        typer.Option(PARAMS["duration_s"].flag, help=_with_tracker_note("duration_s")),
    ] = None,
    clips_per_track: Annotated[
        int | None,
        typer.Option(PARAMS["clips_per_track"].flag, help=_with_tracker_note("clips_per_track")),
    ] = None,
    seed: Annotated[
        int | None,
        typer.Option(
            PARAMS["seed"].flag,
            help=schema_help("seed", " and the synthetic cyclists [default: 0]"),
        ),
    ] = None,
    seeds: Annotated[
        int,
        typer.Option(
            help="Run the seeds --seed .. --seed + N - 1 and add Table 1's rows as mean and 95 % "
            "t-interval over them (the tables above them are --seed's; the JSON's over_seeds)."
        ),
    ] = 1,
    clip_start: Annotated[
        str | None,
        typer.Option(PARAMS["clip_start"].flag, help=_with_default("clip_start")),
    ] = None,
    fps: Annotated[
        float | None, typer.Option(PARAMS["fps"].flag, help=_with_default("fps"))
    ] = None,
    noise: Annotated[
        float | None, typer.Option(PARAMS["noise_sigma"].flag, help=_with_default("noise_sigma"))
    ] = None,
    noise_model: Annotated[
        str | None, typer.Option(PARAMS["noise_model"].flag, help=_with_default("noise_model"))
    ] = None,
    drone_receiver: Annotated[str | None, receiver_option("drone_receiver")] = None,
    subject_receiver: Annotated[str | None, receiver_option("subject_receiver")] = None,
    max_gap: Annotated[
        float | None, typer.Option(PARAMS["max_gap_s"].flag, help=_with_default("max_gap_s"))
    ] = None,
    q_estimator: Annotated[
        str | None, typer.Option(PARAMS["q_estimator"].flag, help=_with_default("q_estimator"))
    ] = None,
    protocol: Annotated[
        str,
        typer.Option(
            help="A named set of the options below: "
            + "; ".join(f"{p.name} ({p.help})" for p in PROTOCOLS.values())
            + ". Explicit options override it."
        ),
    ] = "uavcine",
    heading_window: Annotated[
        float | None,
        typer.Option(
            PARAMS["heading_window_s"].flag,
            help=_with_default("heading_window_s", "1 s; one frame with --protocol paper"),
        ),
    ] = None,
    uav_noise: Annotated[
        str | None, typer.Option(PARAMS["uav_noise"].flag, help=_with_default("uav_noise"))
    ] = None,
    positive: Annotated[
        str | None, typer.Option(PARAMS["positive"].flag, help=_with_default("positive"))
    ] = None,
    fs: Annotated[
        str | None,
        typer.Option(
            PARAMS["exact_focal"].flag,
            help="f_s from the exact sphere silhouette (exact) or Eq (14) (eq14) "
            "[default: exact; eq14 with --protocol paper].",
        ),
    ] = None,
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
    rule: Annotated[
        str | None, typer.Option(PARAMS["rule"].flag, help=_with_default("rule"))
    ] = None,
    dynamics: Annotated[
        str | None, typer.Option(PARAMS["dynamics"].flag, help=_with_default("dynamics"))
    ] = None,
    aim: Annotated[str | None, typer.Option(PARAMS["aim"].flag, help=_with_default("aim"))] = None,
    tracker: Annotated[
        str | None,
        typer.Option(
            PARAMS["tracker"].flag,
            help=_with_default("tracker")[:-1] + "; with --ground-truth tracker also the OpenCV "
            f"tracker ({', '.join(NAMES['opencv_tracker'])}).",
        ),
    ] = None,
    scene: Annotated[
        str,
        scene_option(
            "What the tracker sees: the sphere, or a cyclist among trees, poles and buildings,"
            " with blur and noise",
            needs="; needs --ground-truth tracker",
        ),
    ] = NAMES["scene"][0],
    video: Annotated[
        Path | None, typer.Option(help="Write the first clip's camera view here (.mp4 or .gif).")
    ] = None,
    workers: Annotated[
        int, typer.Option(help="Processes for the tracker ground truth (same numbers).")
    ] = 1,
    json_out: Annotated[Path | None, typer.Option("--json", help=JSON_HELP)] = None,
    governor: Annotated[
        str | None,
        typer.Option(
            help="Add a shot governor's block: fixed, fallback, probabilistic, smooth "
            "or oracle (geometric ground truth)."
        ),
    ] = None,
    report: Annotated[Path | None, typer.Option(help="Write PNG plots and an HTML page here.")] = (
        None
    ),
    reading_map: Annotated[
        Path | None,
        typer.Option(
            help="Instead of the evaluation, write the reading map (F/P/R per shot over sigma x "
            "positive class x q reading, against Table 1) into this folder: reading_map.json, "
            ".md, .png."
        ),
    ] = None,
) -> None:
    """Reproduce Table 1: score the rule f_s <= f_max against the geometric ground truth."""
    with_tracker = ground_truth == "tracker"
    errors = OptionErrors()  # every bad option in one message
    if ground_truth not in GROUND_TRUTH_CHOICES:
        choices = ", ".join(GROUND_TRUTH_CHOICES)
        errors.add(f"--ground-truth must be one of {choices}: {ground_truth!r}")
    if governor is not None:
        from uavcine.governing.policies import POLICIES

        if governor not in POLICIES:  # before the evaluation, not after it
            names = ", ".join(POLICIES)
            errors.add(f"--governor: unknown policy {governor!r} (expected one of: {names})")
    if workers < 1:
        errors.add(f"--workers must be >= 1: {workers}")
    with errors.check():
        check_seeds(seeds)
    if seeds > 1 and (reading_map is not None or governor is not None):
        errors.add("--seeds goes without --reading-map and --governor")
    if video is not None and not with_tracker:
        errors.add("--video needs --ground-truth tracker")
    if fs is not None and fs not in FS_READINGS:
        errors.add(f"--fs must be one of {', '.join(FS_READINGS)}: {fs!r}")
    with errors.check():
        scene = check_name("scene", scene, where="--scene")
        if scene != NAMES["scene"][0] and not with_tracker:
            raise ValueError("--scene needs --ground-truth tracker")
    errors.done()
    if with_tracker:
        ensure("vision", "cv2")
        if scene != NAMES["scene"][0]:
            ensure("render", "moderngl")
    if with_tracker:
        # Imported here: the tracker ground truth needs OpenCV, which the other modes do not.
        from uavcine.experiments.tracker_defaults import RECOMMENDED_CLI_DEFAULTS as tracked

        synthetic = tracked.synthetic if synthetic is None else synthetic
        duration = tracked.duration_s if duration is None else duration
        clips_per_track = tracked.clips_per_track if clips_per_track is None else clips_per_track
        no_sweep = no_sweep or not tracked.sweep
    given = {
        "synthetic": synthetic,
        "duration_s": duration,
        "clips_per_track": clips_per_track,
        "clip_start": clip_start,
        "seed": seed,
        "fps": fps,
        "noise_sigma": noise,
        "noise_model": noise_model,
        "drone_receiver": drone_receiver,
        "subject_receiver": subject_receiver,
        "max_gap_s": max_gap,
        "q_estimator": q_estimator,
        "heading_window_s": heading_window,
        "uav_noise": uav_noise,
        "positive": positive,
        "exact_focal": None if fs is None else FS_READINGS[fs],
        "rule": rule,
        "tracker": tracker,
        "dynamics": dynamics,
        "aim": aim,
    }
    values = resolve_protocol(protocol, given)
    try:
        check_evaluation_options(values, ground_truth=ground_truth)
        check_aim_options(values, scene=scene, tracker_truth=with_tracker)
    except ValueError as exc:
        fail(str(exc))
    try:
        with_receivers = check_receivers(values["drone_receiver"], values["subject_receiver"])
    except ValueError as exc:
        fail(str(exc))
    if with_receivers and (noise is not None or noise_model is not None):
        fail("--noise and --noise-model go without --drone-receiver: the receivers set the noise")
    if with_receivers and (reading_map is not None or governor is not None):
        fail("--drone-receiver goes without --reading-map and --governor (noise levels)")
    if reading_map is not None and (with_tracker or json_out or report or governor):
        fail(
            "--reading-map goes alone: not with --ground-truth tracker, --json, --report or "
            "--governor"
        )
    if values["duration_s"] * values["fps"] < 4:
        fail(
            "--duration x --fps must give at least 4 frames per clip: "
            f"{values['duration_s']} s x {values['fps']} Hz"
        )
    check_output_paths(  # before the clips' minutes, not after
        [("--json", json_out), ("--video", video)],
        [("--report", report), ("--reading-map", reading_map)],
    )
    tracks = tuple(track) if track is not None else default_tracks()
    for path in tracks:
        if not path.is_file():
            fail(f"--track {path}: no such file")
    # The tracker ground truth keeps the geometric one beside it (its agreement table).
    reading: GroundTruth = "measured" if ground_truth == "measured" else "geometric"
    if scene != NAMES["scene"][0]:  # the loop aims at the subject's radius, from its mesh
        from uavcine.vision.scenes import scene_radius

        values["target_radius"] = scene_radius(scene, values["target_radius"])
    sim = SimulationConfig.from_params({**values, "ground_truth": reading})
    grid: dict[str, Any] = {}
    if motion:  # in the order given, each once
        grid["motions"] = tuple(dict.fromkeys(MotionType.parse(m) for m in motion))
    if shot_names:
        grid["shots"] = tuple(dict.fromkeys(ShotType.parse(s) for s in shot_names))
    if no_sweep or with_receivers:  # receivers are not scaled: no noise levels to sweep
        grid["sigma_sweep"] = ()
    config = EvaluationConfig(
        tracks=tracks,
        synthetic=values["synthetic"],
        duration_s=values["duration_s"],
        clips_per_track=values["clips_per_track"],
        clip_start=values["clip_start"],
        seed=values["seed"],
        noise_sigma=values["noise_sigma"],
        noise_model=values["noise_model"],
        drone_receiver=values["drone_receiver"],
        subject_receiver=values["subject_receiver"],
        max_gap_s=values["max_gap_s"],
        sim=sim,
        positive=values["positive"],
        protocol=protocol,
        **grid,
    )
    if reading_map is not None:
        _write_reading_map(config, reading_map)
        return
    result: EvaluationResult
    run: Callable[[EvaluationConfig, bool], EvaluationResult]  # one seed's run
    # With the JSON on stdout, the tables go to stderr.
    tables = wide_console(stderr=to_stdout(json_out))
    if with_tracker:
        from uavcine.experiments.tracker_eval import (
            TrackerEvaluationResult,
            run_tracker_evaluation,
        )
        from uavcine.report.tracker_tables import print_agreement
        from uavcine.report.video import check_video_path, write_tracking_video

        name = values["tracker"]
        if video is not None:
            check_video_path(video)

        def track_one(cfg: EvaluationConfig, first: bool = True) -> TrackerEvaluationResult:
            return _with_progress(
                f"tracking ({name}{'' if first else f', seed {cfg.seed}'})",
                lambda cb: run_tracker_evaluation(
                    cfg,
                    name,
                    keep_video=first and video is not None,
                    progress=cb,
                    workers=workers,
                    scene=scene,
                ),
                unit="frames",
                per_step=round(values["duration_s"] * values["fps"]),  # the library counts clips
            )

        run = track_one
        tracked_result = track_one(config)
        print_evaluation(tracked_result, tables)
        print_agreement(tracked_result, tables)
        result = tracked_result
        if video is not None and tracked_result.video is not None:
            write_tracking_video(video, tracked_result.video)
            typer.echo(f"wrote {video}", err=True)
    else:

        def simulated(cfg: EvaluationConfig, first: bool = True) -> EvaluationResult:
            at = "" if first else f" (seed {cfg.seed})"
            return _with_progress(
                f"simulating{at}", lambda cb: run_evaluation(cfg, progress=cb), unit="cells"
            )

        run = simulated
        result = simulated(config)
        print_evaluation(result, tables)
    over_seeds = None
    if seeds > 1:
        from uavcine.experiments.over_seeds import seed_list, table1_over_seeds, with_seed
        from uavcine.report.tables import seeds_table

        chosen = seed_list(config.seed, seeds)
        runs = [result] + [run(with_seed(config, s, sweep=False), False) for s in chosen[1:]]
        over_seeds = table1_over_seeds(runs, chosen)
        typer.echo(seeds_table(over_seeds), err=to_stdout(json_out))
    if report is not None:  # before the JSON: a failing report leaves no result behind
        # Imported here: matplotlib is needed only for the report.
        from uavcine.report.evaluation import write_evaluation_report

        index = write_evaluation_report(result, report, video=video)
        typer.echo(f"wrote {index}", err=True)
    if governor is not None:  # imported here: the governor is needed only with --governor
        from uavcine.experiments.governor_runs import governor_json

        try:
            write_result(json_out, {**result.to_json(), **governor_json(config, governor)})
        except ValueError as exc:
            fail(f"--governor: {exc}")
        return
    doc = result.to_json()
    write_result(json_out, doc if over_seeds is None else {**doc, "over_seeds": over_seeds})


def _write_reading_map(config: EvaluationConfig, out: Path) -> None:
    # Imported here: matplotlib is needed only for the figure.
    from uavcine.experiments.reading_map import run_reading_map
    from uavcine.report.evaluation import write_reading_map

    result = _with_progress(
        "reading map", lambda cb: run_reading_map(config, progress=cb), unit="cells"
    )
    for path in write_reading_map(result, out).values():
        typer.echo(f"wrote {path}", err=True)
    typer.echo((out / "reading_map.md").read_text(encoding="utf-8"), err=True)


def _with_progress(
    label: str, job: Callable[[Callable[[int, int], None]], T], unit: str, per_step: int = 1
) -> T:
    """Run ``job(callback)`` under a rich progress bar on stderr (hidden when not a terminal),
    with the time left; the job counts steps of ``per_step`` ``unit`` each."""
    console = Console(stderr=True)
    with Progress(
        TextColumn(label),
        BarColumn(),
        TextColumn("{task.fields[count]}"),
        TimeRemainingColumn(),
        console=console,
        transient=True,
        disable=not console.is_terminal,
    ) as bar:
        task = bar.add_task(label, total=None, count="")

        def callback(done: int, total: int) -> None:
            done, total = done * per_step, total * per_step
            bar.update(task, completed=done, total=total, count=f"{done:,}/{total:,} {unit}")

        return job(callback)


def register(app: typer.Typer) -> None:
    """Add ``evaluate`` to a typer app."""
    app.command()(evaluate)

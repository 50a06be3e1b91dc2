"""The ``uavcine validate-rules`` command: every rule against real OpenCV trackers.

Usage::

    uavcine validate-rules [--tracker kcf ...] [--noise 0.25 ...] [--seed 0] [--seeds N]
                           [--clip-start first|random] [--workers N]
                           [--scene sphere|3d] [--aim gnss|visual] [--dynamics NAME]
                           [--drone-receiver NAME --subject-receiver NAME]
                           [--cache DIR] [--json PATH]

Runs :mod:`uavcine.experiments.rule_validation` (the closed loop, rendered and tracked; minutes
per tracker and noise level) and prints the markdown table of
:func:`uavcine.report.rule_validation.validation_table`. ``--cache`` keeps each cell's tracker
ground truth, so a second run (e.g. with new tracker presets) only re-scores. ``--scene 3d``
tracks the 3D scene (the ``render`` extra; docs/scenes.md) with the loop aiming at its subject's
radius. ``--seeds N`` runs the seeds ``--seed`` .. ``--seed + N - 1`` and adds each score's
mean and 95 % t-interval over them (:mod:`uavcine.experiments.over_seeds`).
``--drone-receiver`` / ``--subject-receiver`` (the schema's receiver presets, as
``evaluate`` and ``replay``) replace the noise levels by the two receivers' errors. ``--aim
visual`` servoes the gimbal on each tracker's own box (docs/model.md, "The servoed gimbal and
its rule"); it needs a flying UAV (``--dynamics m210-z30``; the validation's loop teleports by
default).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from uavcine.cli.common import (
    JSON_HELP,
    check_receivers,
    fail,
    receiver_option,
    scene_option,
    schema_help,
    to_stdout,
    write_result,
)
from uavcine.experiments.options import VALIDATION_DYNAMICS, check_aim_options
from uavcine.loop.params import NAMES, PARAMS, check, check_name
from uavcine.sources.sensors import RECEIVERS
from uavcine.util.extras import ensure
from uavcine.util.io import check_output_paths

__all__ = ["register", "validate_rules"]


def register(app: typer.Typer) -> None:
    """Add ``validate-rules`` to a typer app."""
    app.command("validate-rules")(validate_rules)


def validate_rules(
    trackers: Annotated[
        list[str] | None, typer.Option("--tracker", help="OpenCV tracker(s) [kcf, csrt, mosse].")
    ] = None,
    noise: Annotated[
        list[float] | None, typer.Option(help="Noise sigma(s) [m] [0.1, 0.25, 0.5].")
    ] = None,
    seed: Annotated[int, typer.Option(help="Seed of the noise draws and the cyclists.")] = 0,
    seeds: Annotated[
        int,
        typer.Option(
            help="Run the seeds --seed .. --seed + N - 1 and add kappa, F and the tracker's "
            "failures as mean and 95 % t-interval over them (the table above them is --seed's)."
        ),
    ] = 1,
    clip_start: Annotated[
        str,
        typer.Option(
            help="Where each track's 8 s clip starts: first (the ride's first 8 s) or random "
            "(a position drawn with --seed)."
        ),
    ] = "first",
    workers: Annotated[int, typer.Option(help="Processes (same numbers).")] = 1,
    cache: Annotated[
        Path | None, typer.Option(help="Keep each cell's tracker ground truth here.")
    ] = None,
    scene: Annotated[str, scene_option("What the trackers see")] = NAMES["scene"][0],
    drone_receiver: Annotated[
        str | None, receiver_option("drone_receiver", " (one noise level)")
    ] = None,
    subject_receiver: Annotated[str | None, receiver_option("subject_receiver")] = None,
    aim: Annotated[
        str,
        typer.Option(PARAMS["aim"].flag, help=schema_help("aim")),
    ] = PARAMS["aim"].default,
    dynamics: Annotated[
        str,
        typer.Option(
            PARAMS["dynamics"].flag,
            help="UAV and gimbal dynamics of the validation's loop "
            f"({', '.join(NAMES['dynamics'])}; --aim visual needs a flying one).",
        ),
    ] = VALIDATION_DYNAMICS,
    json_out: Annotated[Path | None, typer.Option("--json", help=JSON_HELP)] = None,
) -> None:
    """Score every feasibility rule against real OpenCV trackers (kappa and F per shot)."""
    try:
        scene = check_name("scene", scene, where="--scene")
    except ValueError as exc:
        fail(str(exc))
    check_output_paths([("--json", json_out)], [("--cache", cache)])  # before the tracking
    ensure("vision", "cv2")
    if scene != NAMES["scene"][0]:
        ensure("render", "moderngl")
    from uavcine.experiments import rule_validation as rv
    from uavcine.experiments.over_seeds import check_seeds, rules_over_seeds, seed_list
    from uavcine.report.rule_validation import seeds_table, validation_table
    from uavcine.vision.trackers import TRACKER_NAMES

    names = [t.lower() for t in (trackers or ["kcf", "csrt", "mosse"])]
    for t in names:
        if t not in TRACKER_NAMES:
            fail(f"--tracker: unknown tracker {t!r} (expected one of: {', '.join(TRACKER_NAMES)})")
    sigmas = noise or [0.1, 0.25, 0.5]
    for s in sigmas:
        if not 0 < s <= 10:
            fail(f"--noise: must be in (0, 10] m: {s}")
    if workers < 1:
        fail(f"--workers must be >= 1: {workers}")
    if seed < 0:
        fail(f"--seed must be >= 0: {seed}")
    try:
        check_seeds(seeds)
    except ValueError as exc:
        fail(str(exc))
    try:
        clip_start = check_name("clip_start", clip_start, where="--clip-start")
    except ValueError as exc:
        fail(str(exc))
    try:
        with_receivers = check_receivers(drone_receiver, subject_receiver)
    except ValueError as exc:
        fail(str(exc))
    if subject_receiver is not None:  # and so the drone's (check_receivers)
        if noise:
            fail("--noise goes without --drone-receiver: the receivers set the noise")
        # The cells' label (rule_validation.cell_inputs): the subject's horizontal sigma.
        sigmas = [float(RECEIVERS[subject_receiver].total_sigma()[0])]
    try:
        loop = {"aim": check("aim", aim, where="--aim")}
        loop["dynamics"] = check_name("dynamics", dynamics, where="--dynamics")
        check_aim_options(loop, scene=scene, tracker_truth=True)
    except ValueError as exc:
        fail(str(exc))

    chosen = seed_list(seed, seeds)
    runs = []  # (config, fit clips, scores) per seed
    for s in chosen:
        config = rv.validation_config(
            s,
            scene,
            clip_start,
            drone_receiver=drone_receiver,
            subject_receiver=subject_receiver,
            **loop,
        )
        fit = rv.synthetic_clips(config)  # thresholds fitted there, every score on the real rides
        scores = []
        for t in names:
            cells = rv.cell_inputs(config, t, sigmas)
            at = f", seed {s}" if seeds > 1 else ""
            print(f"{t}: tracking {len(cells)} cells{at} ...", file=sys.stderr, flush=True)
            truth = rv.track_ground_truth(config, cells, cache=cache, workers=workers, scene=scene)
            scores += rv.score_rules(config, cells, truth, fit_clips=fit)
        runs.append((config, fit, scores))
    config, fit, scores = runs[0]  # the tables and files are --seed's
    over_seeds = None
    if seeds > 1:
        over_seeds = rules_over_seeds([[x.as_dict() for x in r[2]] for r in runs], chosen)
    if not to_stdout(json_out):
        typer.echo(validation_table(scores))
        if over_seeds is not None:
            typer.echo("\n" + seeds_table(over_seeds))
    # The scene's key only off the default: the sphere's files stay byte for byte as before.
    where = {} if scene == NAMES["scene"][0] else {"scene": scene}
    write_result(
        json_out,
        {
            **where,
            "trackers": names,
            "sigmas": sigmas,
            **(
                {"drone_receiver": drone_receiver, "subject_receiver": subject_receiver}
                if with_receivers
                else {}
            ),
            "seed": seed,
            **({"clip_start": clip_start} if clip_start != "first" else {}),
            # Recorded off the validation's defaults: their files stay as they were.
            **({"aim": loop["aim"]} if loop["aim"] != "gnss" else {}),
            **({"dynamics": loop["dynamics"]} if loop["dynamics"] != VALIDATION_DYNAMICS else {}),
            "fit_clips": [c.name for i, c in enumerate(config.clips()) if i in fit],
            "report_clips": [c.name for i, c in enumerate(config.clips()) if i not in fit],
            "scores": [x.as_dict() for x in scores],
            **({} if over_seeds is None else {"over_seeds": over_seeds}),
        },
    )

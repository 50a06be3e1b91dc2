"""The ``uavcine govern`` command: the shot governor's policies on the named scenarios.

Usage::

    uavcine govern [--scenario canopy ...] [--policy smooth ...] [--shot CU] [--motion chase ...]
                   [--synthetic 6] [--duration 60] [--seed 0] [--rule tracker] [--tracker kcf]
                   [--aim gnss|visual] [--dynamics m210-z30|teleport]
                   [--report DIR] [--json PATH]
                   [--mavlink OUT.tlog [--zoom-type range|focal-length|hfov]]
                   [--video OUT.mp4|gif] [--clip-seconds 10] [--start-us T]

Runs :func:`uavcine.experiments.governor_runs.run_scenarios` (every policy on one closed loop
per cell, the geometric ground truth; the rule and radius model default to the tools'
:data:`~uavcine.loop.params.TOOL_DEFAULTS`, as the on-line governor's; ``--rule paper --tracker
paper`` is the paper's reading; ``--aim`` and ``--dynamics`` the schema's, as ``evaluate``'s: under
``--aim visual`` the gimbal is the servo's, on the subject's true image, and the governor judges
its candidates by the servoed rule; with ``--tracker-truth`` the tracker's own box steers it) and
prints the markdown table of
:func:`uavcine.report.governor.scenario_table`. ``--report DIR`` writes ``DIR/pareto.png``
(loss rate against fidelity per policy), ``DIR/governor.json`` and ``DIR/table.md``.
``--report DIR`` also writes ``DIR/report.html`` (:mod:`uavcine.report.governor_page`: the
results in sentences first, saying plainly where a policy lost the subject more often than
``fixed``). A line per closed loop on stderr shows the progress.

``--mavlink`` and ``--video`` govern one clip: the first scenario's first synthetic rider, the
first motion, ``--clip-seconds`` long, under ``--video-policy`` (by default the one policy
``--policy`` names, else ``smooth``, the recommended one), which the messages and the page name.
``--mavlink OUT.tlog`` writes its zoom schedule as
``MAV_CMD_SET_CAMERA_ZOOM`` commands (``--zoom-type``: ``ZOOM_TYPE_RANGE`` for ArduPilot,
``ZOOM_TYPE_FOCAL_LENGTH`` by default, ``ZOOM_TYPE_HORIZONTAL_FOV``;
:mod:`uavcine.onboard.mavlink`), timed from ``--start-us``; ``--video`` renders fixed
beside governed with a real tracker's box (``--video-tracker``, KCF; the ``vision`` extra).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from uavcine.cli.common import (
    JSON_HELP,
    OptionErrors,
    fail,
    scene_option,
    schema_help,
    to_stdout,
    write_result,
    zoom_type_option,
)
from uavcine.loop.params import NAMES, PARAMS, TOOL_DEFAULTS
from uavcine.onboard.mavlink import DEFAULT_ZOOM_TYPE, check_zoom_type
from uavcine.util.extras import ensure

if TYPE_CHECKING:
    from uavcine.loop.config import SimulationConfig
    from uavcine.model.motions import MotionType
    from uavcine.model.shots import ShotType

__all__ = ["govern", "register"]

#: The motions of a scenario by default (orbit-fast and flyby-close are one motion each).
DEFAULT_MOTIONS = ("chase", "lts", "orbit", "flyby")
SCENARIO_MOTIONS = {"orbit-fast": ("orbit",), "flyby-close": ("flyby",)}
#: What ``--report DIR`` writes (:data:`uavcine.report.governor_page.REPORT_FILES`).
REPORT_FILES = ("pareto.png", "governor.json", "table.md", "report.html")
#: The policy ``--video`` and ``--mavlink`` govern the clip with when ``--video-policy`` is not
#: given and ``--policy`` names more than one: the recommended one.
RECOMMENDED_POLICY = "smooth"


def _schema_option(name: str) -> Any:
    """The option of the schema's parameter ``name``: its flag, help and default
    (:data:`uavcine.loop.params.PARAMS`)."""
    return typer.Option(PARAMS[name].flag, help=schema_help(name, f" [{PARAMS[name].default}]"))


def register(app: typer.Typer) -> None:
    """Add ``govern`` to a typer app."""
    app.command("govern")(govern)


def govern(
    scenarios: Annotated[
        list[str] | None, typer.Option("--scenario", help="Named scenario(s) [canopy].")
    ] = None,
    policies: Annotated[
        list[str] | None, typer.Option("--policy", help="Policies [all; fixed always].")
    ] = None,
    shot: Annotated[str, typer.Option(help="The requested shot type.")] = "CU",
    motions: Annotated[
        list[str] | None,
        typer.Option("--motion", help="Motion type(s) [chase, lts, orbit, flyby; per scenario]."),
    ] = None,
    synthetic: Annotated[int, typer.Option(help="Synthetic riders per scenario.")] = 6,
    duration: Annotated[float, typer.Option(help="Clip length [s].")] = 60.0,
    seed: Annotated[int, typer.Option(help="Seed of the riders and the noise.")] = 0,
    seeds: Annotated[
        int,
        typer.Option(
            help="Run the seeds --seed .. --seed + N - 1 and add each score's mean and 95 % "
            "t-interval over them (the table above them is --seed's)."
        ),
    ] = 1,
    rule: Annotated[
        str, typer.Option(help="Feasibility rule: paper or tracker [the tools' default].")
    ] = TOOL_DEFAULTS["rule"],
    tracker: Annotated[
        str, typer.Option(help="Radius model: paper, kcf, csrt, mosse, medianflow, mil [tools'].")
    ] = TOOL_DEFAULTS["tracker"],
    aim: Annotated[str, _schema_option("aim")] = PARAMS["aim"].default,
    dynamics: Annotated[str, _schema_option("dynamics")] = PARAMS["dynamics"].default,
    report: Annotated[
        Path | None,
        typer.Option(help="Write report.html, pareto.png, governor.json and table.md here."),
    ] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help=JSON_HELP)] = None,
    mavlink: Annotated[
        Path | None, typer.Option(help="Write one clip's zoom schedule as MAVLink (.tlog).")
    ] = None,
    video: Annotated[
        Path | None, typer.Option(help="Write one clip, fixed beside governed (.mp4 or .gif).")
    ] = None,
    zoom_type: Annotated[str, zoom_type_option()] = DEFAULT_ZOOM_TYPE,
    clip_seconds: Annotated[
        float, typer.Option(help="Length of the --mavlink / --video clip [s].")
    ] = 10.0,
    start_us: Annotated[
        int, typer.Option(help="--mavlink: time of the clip's frame 0 [us since the epoch].")
    ] = 0,
    video_policy: Annotated[
        str | None,
        typer.Option(
            help="--video / --mavlink: the policy to govern the clip with [the one --policy "
            f"names, else {RECOMMENDED_POLICY}]."
        ),
    ] = None,
    video_tracker: Annotated[
        str, typer.Option(help="--video / --tracker-truth: the OpenCV tracker.")
    ] = "kcf",
    tracker_truth: Annotated[
        bool, typer.Option(help="Judge the policies by the real tracker on --clip-riders clips.")
    ] = False,
    clip_riders: Annotated[
        int, typer.Option(help="--tracker-truth: synthetic riders (clips of --clip-seconds).")
    ] = 1,
    scene: Annotated[
        str,
        scene_option(
            "--video / --tracker-truth: what the tracker sees",
            needs="; the 3d scenes also aim the loop at their subject's radius",
        ),
    ] = NAMES["scene"][0],
) -> None:
    """Run the shot governor's policies on named scenarios: loss, fidelity, switches per minute."""
    from uavcine.experiments.governor_runs import Scores, run_scenarios, scenario_json, seed_json
    from uavcine.experiments.options import check_aim_options, check_evaluation_options
    from uavcine.experiments.over_seeds import check_seeds, seed_list
    from uavcine.experiments.scenarios import SCENARIOS
    from uavcine.governing.policies import POLICIES
    from uavcine.loop.config import SimulationConfig
    from uavcine.loop.params import check_all, check_name, default
    from uavcine.model.motions import MotionType
    from uavcine.model.shots import ShotType
    from uavcine.report.governor import scenario_table, seed_table
    from uavcine.report.governor_page import (
        relative_link,
        scenario_verdicts,
        write_governor_report,
    )
    from uavcine.util.io import check_output_paths, deferred_renames

    names = scenarios or ["canopy"]
    chosen = policies or list(POLICIES)
    errors = OptionErrors()  # every bad option in one message
    for n in names:
        if n not in SCENARIOS:
            known = ", ".join(SCENARIOS)
            errors.add(f"--scenario: unknown scenario {n!r} (expected one of: {known})")
    for p in chosen:
        if p not in POLICIES:
            errors.add(f"--policy: unknown policy {p!r} (expected one of: {', '.join(POLICIES)})")
    if video_policy is not None and video_policy not in POLICIES:
        errors.add(
            f"--video-policy: unknown policy {video_policy!r} (expected one of: "
            f"{', '.join(POLICIES)})"
        )
    requested_policies = [p for p in (policies or []) if p != "fixed"]
    clip_policy = video_policy or (
        requested_policies[0] if len(set(requested_policies)) == 1 else RECOMMENDED_POLICY
    )
    chosen = list(dict.fromkeys(["fixed", *chosen]))
    with errors.check():
        try:
            shot_type = ShotType.parse(shot)
        except ValueError as exc:
            fail(f"--shot: {exc}")
        if shot_type.rank == 0:
            fail("--shot: ELS is the widest shot: there is nothing to govern")
    with errors.check():
        motion_types = [MotionType.parse(m) for m in motions] if motions else None
    with errors.check():
        scene = check_name("scene", scene, where="--scene")
        if scene != NAMES["scene"][0] and video is None and not tracker_truth:
            raise ValueError("--scene needs --video or --tracker-truth")
    with errors.check():
        # The schema's names and bounds (loop.params), and the one builder of the loop's config.
        given = {"rule": rule, "tracker": tracker, "synthetic": synthetic, "seed": seed}
        given.update(duration_s=duration, aim=aim, dynamics=dynamics)
        values = check_all({k: (v, PARAMS[k].flag) for k, v in given.items()})
        if values["synthetic"] < 1:
            raise ValueError("--synthetic: govern needs at least one rider: 0")
        if scene in NAMES["scene"][1:]:
            from uavcine.vision.scenes import scene_radius

            # As evaluate --scene 3d: the whole run aims at the subject's radius, from its mesh.
            values["target_radius"] = scene_radius(scene, default("target_radius"))
        sim = SimulationConfig.from_params(values)
        check_evaluation_options({**values, "fps": sim.fps}, ground_truth="geometric")
        # The video's and the tracker truth's tracker steers a servoed gimbal as it runs.
        check_aim_options(values, scene=scene, tracker_truth=tracker_truth or video is not None)
    if video is not None or tracker_truth:
        with errors.check():
            video_tracker = check_name("opencv_tracker", video_tracker, where="--video-tracker")
    if mavlink is not None and mavlink.suffix.lower() != ".tlog":
        errors.add(f"--mavlink: the file must end in .tlog: {mavlink}")
    with errors.check():
        check_zoom_type(zoom_type)
    with errors.check():
        check_seeds(seeds)
    if not 1 <= clip_riders <= 100:
        errors.add(f"--clip-riders must be in [1, 100]: {clip_riders}")
    if video is not None and video.suffix.lower() not in (".mp4", ".gif"):
        errors.add(f"--video: the file must end in .mp4 or .gif: {video}")
    from uavcine.onboard.mavlink import MAX_TIME_US

    if not 2.0 <= clip_seconds <= 600.0:
        errors.add(f"--clip-seconds must be in [2, 600] s: {clip_seconds}")
    elif not 0 <= start_us <= MAX_TIME_US - round(clip_seconds * 1e6):
        errors.add(
            f"--start-us must be in [0, 2^64 - 1] us less the clip (a .tlog's time): {start_us}"
        )
    errors.done()
    if tracker_truth or video is not None:
        ensure("vision", "cv2")
        if scene != NAMES["scene"][0]:
            ensure("render", "moderngl")
    check_output_paths(  # before the scenarios' minutes, not after
        [("--json", json_out), ("--mavlink", mavlink), ("--video", video)]
        + [("--report", report / n) for n in REPORT_FILES if report is not None],
        [("--report", report)],
    )
    seeds_run = seed_list(seed, seeds)
    per_seed: list[dict[str, Scores]] = []
    per_scenario = {
        n: motion_types or [MotionType.parse(m) for m in SCENARIO_MOTIONS.get(n, DEFAULT_MOTIONS)]
        for n in names
    }
    cells = sum(len(ms) for ms in per_scenario.values()) * seeds  # one loop per motion, seed
    done = 0

    def progress(what: str, k: int, _total: int) -> None:
        at = f", seed {run_seed}" if seeds > 1 else ""
        typer.echo(f"govern: {what}{at} ({done + k + 1}/{cells} closed loops) ...", err=True)

    for run_seed in seeds_run:
        one: dict[str, Scores] = {}
        for n, ms in per_scenario.items():
            one.update(
                run_scenarios(
                    [n],
                    motions=ms,
                    shots=[shot_type],
                    synthetic=synthetic,
                    duration_s=duration,
                    seed=run_seed,
                    sim=sim,
                    policies=chosen,
                    progress=progress,
                )
            )
            done += len(ms)
        per_seed.append(one)
    results = per_seed[0]
    table = scenario_table(results)
    payload = {
        "command": "govern",
        "shot": shot_type.value,
        "rule": sim.rule,
        "tracker": values["tracker"],
        "dynamics": sim.dynamics,
        **({"aim": sim.aim} if sim.aim != "gnss" else {}),  # gnss's bytes unchanged
        "synthetic": synthetic,
        "duration_s": duration,
        "seed": seed,
        **({} if scene == NAMES["scene"][0] else {"scene": scene}),  # the sphere's bytes unchanged
        "scenarios": scenario_json(results),
    }
    if seeds > 1:
        payload["over_seeds"] = seed_json(per_seed, seeds_run)
    echo = not to_stdout(json_out)
    if echo:
        typer.echo(table)
        for line in scenario_verdicts(results):
            typer.echo(line)
        if seeds > 1:
            typer.echo(
                f"\nOver seeds {seeds_run[0]}-{seeds_run[-1]} ({seeds}): mean [95 % Student-t "
                "interval over the seeds]"
            )
            typer.echo(seed_table(per_seed))
    with deferred_renames():  # every file of the run, or none
        if tracker_truth:
            truths = [
                _tracker_truth(
                    names[0],
                    motion_types,
                    shot_type,
                    sim,
                    chosen,
                    clip_seconds,
                    s,
                    clip_riders,
                    video_tracker.lower(),
                    echo=echo,
                    scene=scene,
                )
                for s in seeds_run
            ]
            payload["tracker_truth"] = truths[0]
            if seeds > 1:
                payload["tracker_truth_over_seeds"] = _truth_over_seeds(
                    truths, seeds_run, echo=echo
                )
        clip = None
        if mavlink is not None or video is not None:
            clip = _one_clip(
                names[0],
                motion_types,
                shot_type,
                sim,
                clip_policy,
                clip_seconds,
                seed,
                mavlink=mavlink,
                zoom_type=zoom_type,
                video=video,
                start_us=start_us,
                tracker=video_tracker.lower(),
                scene=scene,
            )
        if report is not None:
            if clip is not None and video is not None:
                clip = {**clip, "href": relative_link(video, report)}
            write_governor_report(
                report, results, payload, table, video=clip if video is not None else None
            )
            typer.echo(f"wrote {report}/{', '.join(REPORT_FILES)}", err=True)
        write_result(json_out, payload)


def _one_clip(
    name: str,
    motion_types: list[MotionType] | None,
    shot: ShotType,
    sim: SimulationConfig,
    policy: str,
    seconds: float,
    seed: int,
    *,
    mavlink: Path | None,
    zoom_type: str,
    video: Path | None,
    start_us: int,
    tracker: str,
    scene: str,
) -> dict[str, object]:
    """``--mavlink`` and ``--video`` under ``policy``: one clip of the first scenario's first
    rider, its zoom schedule as MAVLink zoom commands of ``zoom_type`` and its video, fixed
    beside governed; returns what the page says of the clip (``where`` and, with ``--video``,
    ``verdicts``)."""
    from uavcine.experiments.governor_runs import governed_clip
    from uavcine.model.motions import MotionType
    from uavcine.onboard.mavlink import write_zoom_tlog, zoom_commands
    from uavcine.report.governed import worse_sentence
    from uavcine.report.governor_video import write_governed_video

    motion = (
        motion_types or [MotionType.parse(m) for m in SCENARIO_MOTIONS.get(name, DEFAULT_MOTIONS)]
    )[0]
    clip = governed_clip(name, motion, shot, sim, policy, duration_s=seconds, seed=seed)
    g = clip.governed[policy]
    where = f"{name}, {motion.value}, {shot.value} requested, policy {policy}, {seconds:g} s"
    info: dict[str, object] = {"where": where}
    if mavlink is not None:
        cmds = zoom_commands(clip.result.t_next, g.focal[0], start_us=start_us)
        n = write_zoom_tlog(mavlink, cmds, camera=sim.camera, zoom_type=zoom_type)
        typer.echo(
            f"wrote {mavlink}: {n} MAV_CMD_SET_CAMERA_ZOOM commands, {zoom_type} ({where})",
            err=True,
        )
    if video is not None:
        typer.echo(f"rendering {video}: fixed beside {policy} ({where}) ...", err=True)
        _, rates = write_governed_video(video, clip, tracker=tracker, scene=scene)
        lost = ", ".join(f"{p} {r:.3f}" for p, r in rates.items())
        typer.echo(f"wrote {video} ({where}); {tracker} loss rate: {lost}", err=True)
        worse = worse_sentence(policy, rates.get(policy), rates.get("fixed"), "fixed")
        verdicts = [] if worse is None or policy == "fixed" else [f"{tracker} tracker: {worse}"]
        for v in verdicts:
            typer.echo(v, err=True)
        info["verdicts"] = verdicts
    return info


def _truth_over_seeds(
    truths: list[dict[str, object]], seeds: list[int], *, echo: bool
) -> dict[str, object]:
    """``--tracker-truth --seeds N``: each policy's tracker and geometric loss, each as a share
    of ``fixed``'s on the same seed's clips, and fidelity, mean and 95 % t-interval over the
    seeds."""
    from uavcine.experiments.governor_eval import t_interval
    from uavcine.experiments.governor_runs import loss_shares, seed_rows

    keys = ("tracker_loss_rate", "tracker_loss_share", "geometric_loss_rate",
            "geometric_loss_share", "fidelity")  # fmt: skip
    rows = [loss_shares(t["by_policy"]) for t in truths]  # type: ignore[arg-type]
    out = seed_rows(rows, keys)
    if echo:
        tracker = truths[0]["tracker"]
        typer.echo(f"\n{tracker} ground truth over seeds {seeds[0]}-{seeds[-1]} ({len(seeds)}): "
                   "mean [95 % Student-t interval over the seeds]")  # fmt: skip
        typer.echo(f"| policy | {tracker} loss | loss / fixed | geometric loss | loss / fixed "
                   "| fidelity |")  # fmt: skip
        typer.echo("|---|---|---|---|---|---|")
        for p in out:
            cells = [t_interval([float(r[p][k]) for r in rows]).text() for k in keys]
            typer.echo(f"| {p} | " + " | ".join(cells) + " |")
    return {"seeds": seeds, "interval": "95 % Student-t over seeds", "by_policy": out}


def _tracker_truth(
    name: str,
    motion_types: list[MotionType] | None,
    shot: ShotType,
    sim: SimulationConfig,
    policies: list[str],
    seconds: float,
    seed: int,
    riders: int,
    tracker: str,
    *,
    echo: bool,
    scene: str,
) -> dict[str, object]:
    """``--tracker-truth``: the policies judged by the real tracker (one motion)."""
    from uavcine.experiments.governor_runs import governed_clip
    from uavcine.model.motions import MotionType
    from uavcine.report.governor_video import tracker_truth

    motion = (
        motion_types or [MotionType.parse(m) for m in SCENARIO_MOTIONS.get(name, DEFAULT_MOTIONS)]
    )[0]
    others = [p for p in policies if p != "fixed"]
    clip = governed_clip(
        name, motion, shot, sim, others[0] if others else "fixed", duration_s=seconds, seed=seed,
        synthetic=riders, others=others,
    )  # fmt: skip
    typer.echo(f"tracking {riders} x {seconds:g} s x {len(clip.governed)} policies ...", err=True)
    rows = tracker_truth(clip, tracker=tracker, scene=scene)
    if echo:
        typer.echo(f"\n{tracker} ground truth: {name}, {motion.value}, {shot.value} requested, "
                   f"{riders} rider(s) x {seconds:g} s")  # fmt: skip
        typer.echo(f"| policy | {tracker} loss | geometric loss | fidelity | switches/min |")
        typer.echo("|---|---|---|---|---|")
        for p, r in rows.items():
            typer.echo(
                f"| {p} | {r['tracker_loss_rate']:.3f} | {r['geometric_loss_rate']:.3f} "
                f"| {r['fidelity']:.3f} | {r['switches_per_min']:.2f} |"
            )
    out: dict[str, object] = {
        "scenario": name,
        "motion": motion.value,
        "tracker": tracker,
        "riders": riders,
        "clip_seconds": seconds,
        "by_policy": rows,
    }
    if echo:
        from uavcine.report.governor_page import tracker_verdicts

        for line in tracker_verdicts(out):
            typer.echo(line)
    return out

"""CLI command ``replay``: judge a real flight frame by frame.

The main app adds it with :func:`register`. Bad input raises a ``ValueError`` (a
:class:`~uavcine.sources.flight.FlightError` or :class:`~uavcine.sources.readers.TrackError`)
with a one-line message naming the file, which the app's ``main`` prints with exit code 2.
``replay`` exits with 1 when a recorded zoom exceeded the tracker limit, else 0 (``SystemExit``,
as ``check-plan`` does).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated

import typer

from uavcine.cli.common import (
    JSON_HELP,
    OptionErrors,
    check_receivers,
    estimator_options,
    mcap_option,
    q_estimator_option,
    rule_option,
    to_stdout,
    tracker_option,
    write_result,
    zoom_type_option,
)
from uavcine.loop.params import PARAMS, TOOL_DEFAULTS, check_all
from uavcine.model.camera import DEFAULT_FPS, MAX_CROP_FACTOR, ZENMUSE_Z30, Camera
from uavcine.model.shots import ShotType
from uavcine.onboard.mavlink import (
    DEFAULT_ZOOM_TYPE,
    check_zoom_type,
    write_zoom_tlog,
    zoom_commands,
)
from uavcine.postflight.replay import MAX_OFFSET_S, Replay, ReplayOptions, replay, shot_list
from uavcine.postflight.replay_altitude import SubjectAltitude
from uavcine.postflight.replay_checks import check_zoom_camera
from uavcine.postflight.replay_govern import (
    SCHEDULE_COLUMNS,
    check_request,
    schedule_summary,
    zoom_schedule,
)
from uavcine.postflight.replay_output import DEFAULT_MERGE_GAP_S, summary, write_replay
from uavcine.report.governed import schedule_lines
from uavcine.report.replay_shots import shot_lines
from uavcine.sources.camera_zoom import recorded_focal
from uavcine.sources.detect import read_flight, read_subject
from uavcine.sources.flight import missing_subject
from uavcine.sources.sensors import RECEIVERS
from uavcine.sources.shipped import resolve_shipped
from uavcine.sources.srt import DEFAULT_DJI_CAMERA, DJI_CAMERAS, dji_camera
from uavcine.sources.tracks import DEFAULT_MAX_GAP_S, DEFAULT_SMOOTHING_S, MAX_SMOOTHING_S
from uavcine.util.extras import ensure
from uavcine.util.io import check_output_paths, deferred_renames, write_table
from uavcine.util.validation import in_range

__all__ = ["CAMERAS", "camera_for", "parse_topics", "register", "replay_command", "run_replay"]

#: ``--camera`` names: the Zenmuse Z30 (the project's default) and the DJI table's models.
CAMERAS = ("z30", *DJI_CAMERAS)


def register(app: typer.Typer) -> None:
    """Add ``replay`` to a typer app."""
    app.command("replay")(replay_command)


def camera_for(name: str | None, log_format: str) -> Camera:
    """The camera for Eq (1): ``--camera`` (``z30`` or a DJI model), by default the Zenmuse Z30,
    or for a DJI SRT the default DJI camera (the one whose crop factor converts its focal_len).

    Raises
    ------
    ValueError
        Naming ``--camera`` and the known names.
    """
    if name is None:
        return dji_camera(DEFAULT_DJI_CAMERA).camera() if log_format == "DJI SRT" else ZENMUSE_Z30
    if name.lower() == "z30":
        return ZENMUSE_Z30
    try:
        return dji_camera(name).camera()
    except ValueError:
        raise ValueError(
            f"--camera: unknown camera {name!r} (known: {', '.join(CAMERAS)})"
        ) from None


def run_replay(
    flight: Path,
    *,
    target: Path | None = None,
    subject: str = "follow_target",
    camera: str | None = None,
    crop_factor: float | None = None,
    options: ReplayOptions | None = None,
    fps_given: bool = True,
    govern: bool = False,
    topics: dict[str, str] | None = None,
) -> Replay:
    """Read the files and replay (what ``uavcine replay`` does before writing). Without
    ``fps_given`` the frame rate is the log's own (a DJI SRT's per-frame timing) where it has
    one; ``govern``: refuse a camera without zoom before the replay's work; ``topics``: a ROS 2
    bag's topic per role (``--topic``)."""
    opt = options if options is not None else ReplayOptions()
    named = camera_for(camera, "")  # a bad --camera is reported before any file is read
    if govern and camera is not None:
        check_zoom_camera(named)
    dji = camera if camera is not None and camera.lower() != "z30" else None
    log = read_flight(flight, camera=dji, crop_factor=crop_factor, topics=topics, sensor=named)
    cam = camera_for(camera, log.format)
    if govern:
        check_zoom_camera(cam)
    rate = log.frame_rate_hz
    notes, assumed = [], []
    focal, how = recorded_focal(log, cam)  # a MAVLink zoom level or field of view, as f
    if how is not None:
        log = dataclasses.replace(log, focal_m=focal)
        notes.append(how)
    if rate is not None and not fps_given:
        opt = dataclasses.replace(opt, fps=rate)
        notes.append(f"frame rate {rate:g} Hz: the SRT's own timing (--fps not given)")
    elif rate is not None and abs(rate - opt.fps) > 0.005 * rate:
        notes.append(f"frame rate {opt.fps:g} Hz as given by --fps; the SRT's timing says {rate:g}")
    elif not fps_given:
        notes.append(f"frame rate {opt.fps:g} Hz assumed (the log does not tell it; give --fps)")
    if camera is None and log.format == "DJI SRT":
        assumed.append(f"camera assumed: {cam.name} (the SRT names no camera model; give --camera)")
    opt = dataclasses.replace(opt, camera=cam)
    if target is not None:
        fixes, utc = read_subject(target)
        rep = replay(log, fixes, subject_clock="utc" if utc else "own", options=opt)
    else:
        chosen = log.subject_estimate if subject == "estimate" else log.subject
        if chosen is None:
            raise missing_subject(log)
        rep = replay(log, chosen, options=opt)
    if log.boxes is not None:
        from uavcine.postflight.replay_tracker import tracker_agreement

        found = tracker_agreement(rep)
        if found is not None:
            notes.append(found[1].note(log.boxes.source))
    return dataclasses.replace(
        rep, notes=(*notes, *rep.notes), assumptions=(*assumed, *rep.assumptions)
    )


def replay_command(
    flight: Annotated[
        Path,
        typer.Argument(
            help="Drone log: PX4 .ulg, ArduPilot .bin, .tlog, DJI .SRT, a ROS 2 bag (folder, "
            ".db3 or .mcap); package:NAME for one shipped with uavcine (package:mavic_pro.SRT)."
        ),
    ],
    target: Annotated[
        Path | None,
        typer.Option(
            "--target",
            help="Subject's own track (FIT, GPX, CSV, NMEA; package:NAME for a shipped one) "
            "[default: the log's follow-target topic].",
        ),
    ] = None,
    subject: Annotated[
        str,
        typer.Option(
            help="Without --target: follow_target (ground station) or estimate "
            "(PX4's follow_target_estimator)."
        ),
    ] = "follow_target",
    offset: Annotated[float, typer.Option(help="Added to the subject's times [s].")] = 0.0,
    fps: Annotated[
        float | None,
        typer.Option(help="Video frame rate [Hz] [default: a DJI SRT's own timing, else 30]."),
    ] = None,
    camera: Annotated[
        str | None,
        typer.Option(help=f"Camera: {', '.join(CAMERAS)} [default: z30; for a DJI SRT the air2s]."),
    ] = None,
    crop_factor: Annotated[
        float | None, typer.Option(help="DJI SRT: crop factor converting focal_len (35 mm eq.).")
    ] = None,
    shot: Annotated[
        list[str] | None, typer.Option("--shot", help="Shot type(s) to judge [default: all six].")
    ] = None,
    rule: Annotated[str, rule_option()] = TOOL_DEFAULTS["rule"],
    tracker: Annotated[str, tracker_option()] = TOOL_DEFAULTS["tracker"],
    q_estimator: Annotated[str, q_estimator_option()] = TOOL_DEFAULTS["q_estimator"],
    sigma: Annotated[
        float,
        typer.Option(
            metavar="METRES",
            help="Per-axis sigma of the subject's and the drone's fixes the estimator assumes "
            "[m] (P(failure)).",
        ),
    ] = PARAMS["noise_sigma"].default,
    max_gap: Annotated[
        float, typer.Option(help="Longest gap between fixes inside a stretch [s].")
    ] = DEFAULT_MAX_GAP_S,
    radius: Annotated[float, typer.Option(help="Subject sphere radius R_t [m].")] = 1.0,
    smoothing: Annotated[
        float,
        typer.Option(help="Smoothing period of the resampled tracks [s] (0: through the fixes)."),
    ] = DEFAULT_SMOOTHING_S,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Output folder [default: out/replay-<flight stem>]."),
    ] = None,
    timeline: Annotated[
        str, typer.Option(help="Timeline file name in the output folder: .csv or .parquet.")
    ] = "timeline.csv",
    report: Annotated[
        bool, typer.Option("--report/--no-report", help="Write timeline.png, map.png, report.html.")
    ] = True,
    json_out: Annotated[str | None, typer.Option("--json", metavar="PATH", help=JSON_HELP)] = None,
    govern: Annotated[
        str | None,
        typer.Option(
            metavar="POLICY",
            help="Also write a recommended zoom schedule (zoom_schedule.csv): fixed, fallback, "
            "probabilistic or smooth.",
        ),
    ] = None,
    govern_shot: Annotated[
        str | None,
        typer.Option(help="The shot the director asked for [default: the tightest judged]."),
    ] = None,
    mavlink: Annotated[
        Path | None,
        typer.Option(
            metavar="OUT.tlog", help="With --govern: the schedule as MAVLink zoom commands."
        ),
    ] = None,
    topic: Annotated[
        list[str] | None,
        typer.Option(
            "--topic",
            metavar="ROLE=NAME",
            help="ROS 2 bag: the topic of a role (drone, subject, gimbal, camera_info, boxes) "
            "[default: found by message type].",
        ),
    ] = None,
    mcap: Annotated[Path | None, mcap_option()] = None,
    zoom_type: Annotated[str, zoom_type_option()] = DEFAULT_ZOOM_TYPE,
    subject_altitude: Annotated[
        str,
        typer.Option(
            metavar="gnss|ground|'offset M'",
            help="The subject's altitude: its GNSS (brought to the drone's reference), the "
            "ground at take-off, or its GNSS + M metres.",
        ),
    ] = "gnss",
    drone_receiver: Annotated[
        str | None,
        typer.Option(
            metavar="NAME",
            help=f"The drone's GNSS error model ({', '.join(RECEIVERS)}), with "
            "--subject-receiver: P(failure), the distance's interval and how sure the verdicts "
            "are [default: the fixes taken as exact].",
        ),
    ] = None,
    subject_receiver: Annotated[
        str | None,
        typer.Option(
            metavar="NAME",
            help=f"The subject's GNSS error model ({', '.join(RECEIVERS)}; a phone: phone).",
        ),
    ] = None,
) -> None:
    """Replay a real flight frame by frame: the feasible shots, and a zoom over f_max (exit 1)."""
    errors = OptionErrors()  # every bad option in one message
    with errors.check():
        flight = resolve_shipped(flight, "flightlogs", where="FLIGHT")
    if target is not None:
        with errors.check():
            target = resolve_shipped(target, "tracks", where="--target")
    if Path(timeline).suffix.lower() not in (".csv", ".parquet") or Path(timeline).name != timeline:
        errors.add(f"--timeline must be a file name ending in .csv or .parquet: {timeline!r}")
    if subject not in ("follow_target", "estimate"):
        errors.add(f"--subject must be follow_target or estimate: {subject!r}")
    try:
        shots = shot_list(shot)
    except ValueError as exc:
        errors.add(f"--shot: {exc}")
    if mavlink is not None and govern is None:
        errors.add("--mavlink needs --govern POLICY")
    with errors.check():
        check_zoom_type(zoom_type)
    if govern_shot is not None and govern is None:
        errors.add("--govern-shot needs --govern POLICY (it is the governed shot)")
    if crop_factor is not None:
        with errors.check():
            in_range(crop_factor, "--crop-factor", 0.0, MAX_CROP_FACTOR, lo_open=True)
    with errors.check():
        altitude = SubjectAltitude.parse(subject_altitude)
    with errors.check():
        chosen = estimator_options(rule=rule, tracker=tracker, q_estimator=q_estimator)
    with errors.check():
        in_range(offset, "--offset", -MAX_OFFSET_S, MAX_OFFSET_S)
    with errors.check():
        given = {"noise_sigma": (sigma, "--sigma"), "max_gap_s": (max_gap, "--max-gap")}
        given["target_radius"] = (radius, "--radius")
        given |= {"fps": (fps, "--fps")} if fps is not None else {}
        numbers = check_all(given)
    with errors.check():
        in_range(smoothing, "--smoothing", 0.0, MAX_SMOOTHING_S)
    with errors.check():
        check_receivers(drone_receiver, subject_receiver)
    errors.done()
    try:
        requested = ShotType.parse(govern_shot) if govern_shot is not None else shots[-1]
    except ValueError as exc:
        raise ValueError(f"--govern-shot: {exc}") from None
    check_request(govern, requested, shots)  # before the replay's minutes, not after
    options = ReplayOptions(
        fps=numbers.get("fps", DEFAULT_FPS),
        offset_s=in_range(offset, "--offset", -MAX_OFFSET_S, MAX_OFFSET_S),
        shots=shots,
        q_estimator=str(chosen["q_estimator"]),
        rule=str(chosen["rule"]),
        tracker=str(chosen["tracker"]),
        sigma=numbers["noise_sigma"],
        max_gap_s=numbers["max_gap_s"],
        target_radius=numbers["target_radius"],
        smoothing_s=smoothing,
        subject_altitude=altitude,
        drone_receiver=drone_receiver,
        subject_receiver=subject_receiver,
    )
    folder = out if out is not None else Path("out") / f"replay-{flight.stem}"
    names = [timeline, "summary.json"]
    names += ["timeline.png", "map.png", "report.html"] if report else []
    names += ["zoom_schedule.csv"] if govern is not None else []
    topics = parse_topics(topic)
    if mcap is not None:
        ensure("ros", "mcap", "foxglove_schemas_protobuf")
    check_output_paths(  # before the replay's minutes, not after
        [
            ("--json", json_out),
            ("--mavlink", mavlink),
            ("--mcap", mcap),
            *(("--out", folder / n) for n in names),
        ],
        [("--out", folder)],
    )
    rep = run_replay(
        flight,
        target=target,
        subject=subject,
        camera=camera,
        crop_factor=crop_factor,
        options=options,
        fps_given=fps is not None,
        govern=govern is not None,
        topics=topics,
    )
    with deferred_renames():  # every file of the run, or none
        paths = write_replay(rep, folder, timeline=timeline, merge_gap_s=DEFAULT_MERGE_GAP_S)
        s = summary(rep)
        schedule = zoom_schedule(rep, requested, govern) if govern is not None else None
        if govern is not None and schedule is not None:
            paths["zoom_schedule"] = write_table(
                schedule, list(SCHEDULE_COLUMNS), folder / "zoom_schedule.csv"
            )
            s["governor"] = schedule_summary(schedule, requested, govern, rep.options.fps)
            if mavlink is not None:
                cmds = zoom_commands(schedule["t_s"], schedule["governed_focal_m"])
                write_zoom_tlog(mavlink, cmds, camera=rep.options.camera, zoom_type=zoom_type)
                paths["mavlink"] = mavlink
        if mcap is not None:
            from uavcine.report.foxglove_channels import write_replay_mcap

            paths["mcap"] = write_replay_mcap(rep, mcap, schedule=schedule)
        if report:
            from uavcine.report.replay import write_replay_report

            governed = None if schedule is None else (schedule, s["governor"])
            paths.update(write_replay_report(rep, folder, governed=governed))
        if not to_stdout(json_out):
            typer.echo(_text(s, rep))
        write_result(json_out, s, announce=False)
    if json_out is not None and not to_stdout(json_out):
        paths["json"] = Path(json_out)
    typer.echo(f"wrote {', '.join(str(p) for p in paths.values())}", err=True)
    if rep.exit_code:
        raise SystemExit(rep.exit_code)


def parse_topics(given: list[str] | None) -> dict[str, str]:
    """``--topic ROLE=NAME`` options as a dict (a one-line error for a malformed one)."""
    out: dict[str, str] = {}
    for item in given or ():
        role, sep, name = item.partition("=")
        if not sep or not role.strip() or not name.strip():
            raise ValueError(f"--topic must be ROLE=NAME (e.g. drone=/fmu/out/gps): {item!r}")
        if role.strip() in out:
            raise ValueError(f"--topic: role {role.strip()!r} given twice")
        out[role.strip()] = name.strip()
    return out


def _text(s: dict[str, object], rep: Replay) -> str:
    lines = [
        f"{s['flight']} ({s['format']}) vs {s['subject']}: {s['frames']} frames, "
        f"aligned on {s['clock']}"
    ]
    for what in s["assumptions"]:  # type: ignore[attr-defined]
        lines.append(f"  ASSUMED: {what}")
    for warning in s["warnings"]:  # type: ignore[attr-defined]
        lines.append(f"  WARNING: {warning}")
    for note in s["notes"]:  # type: ignore[attr-defined]
        lines.append(f"  note: {note}")
    lines += shot_lines(rep)
    sure = s["uncertainty"]
    lines.append(f"  how sure: {sure.get('statement', sure.get('note'))}")  # type: ignore[attr-defined]
    over = s["over_limit"]
    if over:
        lines.append(f"  recorded zoom over f_max in {s['over_limit_frames']} frames:")
        for iv in over[:12]:  # type: ignore[index]
            lines.append(f"    {iv['start_s']:.2f}-{iv['end_s']:.2f} s: {iv['note']}")
    elif s["focal_recorded"]:
        lines.append("  recorded zoom within f_max throughout")
    if "governor" in s:
        lines += schedule_lines(s["governor"])  # type: ignore[arg-type]
    return "\n".join(lines)

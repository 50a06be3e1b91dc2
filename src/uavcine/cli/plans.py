"""CLI commands for cinematography plans: ``check-plan`` and ``plan-schema``.

The main app adds them with :func:`register`. Bad input raises a ``ValueError`` subclass
(:class:`uavcine.preflight.plans.PlanError`) with a one-line message, which the app's ``main``
prints as
``uavcine: error: ...`` with exit code 2. ``check-plan`` exits with 0 when the plan is feasible
at every judged frame and 1 when it has infeasible intervals; it raises ``SystemExit`` for that,
because ``typer.Exit`` codes are swallowed when the app runs with ``standalone_mode=False``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console, JustifyMethod
from rich.markup import escape
from rich.table import Table

from uavcine.cli.common import (
    JSON_HELP,
    mcap_option,
    q_estimator_option,
    rule_option,
    to_stdout,
    tracker_option,
    wide_console,
    write_result,
)
from uavcine.model.shots import MAX_DISTANCE_M
from uavcine.preflight.fixes import DEFAULT_MIN_DISTANCE_M
from uavcine.preflight.plan_check import DEFAULT_MERGE_GAP_S, check_plan
from uavcine.preflight.plan_govern import check_policy
from uavcine.preflight.plan_output import write_check
from uavcine.preflight.plan_result import PlanCheck
from uavcine.preflight.plans import check_merge_gap, load_plan, plan_schema, with_estimator
from uavcine.report.governed import governed_lines
from uavcine.report.plan import write_plan_report
from uavcine.util.extras import ensure
from uavcine.util.io import check_output_paths, deferred_renames
from uavcine.util.validation import in_range

__all__ = ["check_plan_command", "plan_schema_command", "print_check", "register"]

#: Intervals listed on the terminal; the rest are in summary.json and report.html.
_MAX_INTERVALS = 12
#: Shots listed on the terminal (a plan may have 10^4: a table that long is read in the files,
#: and rendering it took longer than checking the plan).
_MAX_SHOTS = 40


def register(app: typer.Typer) -> None:
    """Add ``check-plan`` and ``plan-schema`` to a typer app."""
    app.command("check-plan")(check_plan_command)
    app.command("plan-schema")(plan_schema_command)


def check_plan_command(
    plan: Annotated[Path, typer.Argument(help="Plan file: .yaml/.yml, or .json.")],
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder [default: out/<plan stem>].")
    ] = None,
    timeline: Annotated[
        str, typer.Option(help="Timeline file name in the output folder: .csv or .parquet.")
    ] = "timeline.csv",
    merge_gap: Annotated[
        float, typer.Option(help="Infeasible runs at most this far apart [s] form one interval.")
    ] = DEFAULT_MERGE_GAP_S,
    min_distance: Annotated[
        float,
        typer.Option(
            "--min-distance",
            metavar="METRES",
            help="Minimum safe distance to the target [m]: no suggested fix flies closer.",
        ),
    ] = DEFAULT_MIN_DISTANCE_M,
    report: Annotated[
        bool, typer.Option("--report/--no-report", help="Write timeline.png, map.png, report.html.")
    ] = True,
    json_to: Annotated[
        Path | None, typer.Option("--json", help=f"The summary (as summary.json). {JSON_HELP}")
    ] = None,
    rule: Annotated[
        str | None, rule_option(" (overrides estimator.rule) [plan default: tracker]")
    ] = None,
    tracker: Annotated[
        str | None, tracker_option(" (overrides estimator.tracker) [plan default: kcf]")
    ] = None,
    q_estimator: Annotated[
        str | None, q_estimator_option(" (overrides estimator.q_estimator) [plan default: kf-cv]")
    ] = None,
    govern: Annotated[
        str | None,
        typer.Option(
            metavar="POLICY",
            help="Also show what a shot governor would shoot: fixed, fallback, probabilistic, "
            "smooth or oracle (timeline governed_* columns, summary 'governor').",
        ),
    ] = None,
    mcap: Annotated[Path | None, mcap_option()] = None,
) -> None:
    """Check a cinematography plan frame by frame: exit 0 if feasible throughout, 1 if not."""
    if Path(timeline).suffix.lower() not in (".csv", ".parquet") or Path(timeline).name != timeline:
        raise ValueError(f"--timeline must be a file name ending in .csv or .parquet: {timeline!r}")
    if Path(timeline).suffix.lower() == ".parquet":
        ensure("parquet", "pyarrow")
    if mcap is not None:
        ensure("ros", "mcap", "foxglove_schemas_protobuf")
    merge_gap = check_merge_gap(merge_gap, where="--merge-gap")
    # No fix flies closer than this, so beyond the farthest distance any tool takes none exists.
    min_distance = in_range(min_distance, "--min-distance", 0.0, MAX_DISTANCE_M)
    folder = out if out is not None else Path("out") / plan.stem
    names = [timeline, "summary.json"]
    names += ["timeline.png", "map.png", "report.html"] if report else []
    check_output_paths(  # before the check's work, not after
        [("--json", json_to), ("--mcap", mcap), *(("--out", folder / n) for n in names)],
        [("--out", folder)],
    )
    plan_obj = with_estimator(load_plan(plan), rule=rule, tracker=tracker, q_estimator=q_estimator)
    if govern is not None:
        check_policy(govern)
    check = check_plan(plan_obj, merge_gap_s=merge_gap, min_distance_m=min_distance, govern=govern)
    with deferred_renames():  # every file of the run, or none
        paths = write_check(
            check, folder, timeline=timeline, report=write_plan_report if report else None
        )
        if mcap is not None:
            from uavcine.report.foxglove_channels import write_check_mcap

            paths["mcap"] = write_check_mcap(check, mcap)
        print_check(check, wide_console(stderr=to_stdout(json_to)))
        write_result(json_to, check.summary(), announce=False)
    if json_to is not None and not to_stdout(json_to):
        paths["json"] = json_to
    typer.echo(f"wrote {', '.join(str(p) for p in paths.values())}", err=True)
    if check.exit_code:
        raise SystemExit(check.exit_code)


def plan_schema_command() -> None:
    """Print the JSON Schema of plan files."""
    typer.echo(json.dumps(plan_schema(), indent=2, sort_keys=True))


def print_check(check: PlanCheck, console: Console) -> None:
    """A short summary: one row per shot, then the infeasible intervals with their fixes."""
    summary = check.summary()
    status = (
        "[green]feasible throughout[/green]"
        if check.feasible
        else f"[red]{summary['infeasible_frames']} of {summary['frames']} frames infeasible[/red]"
    )
    console.print(
        f"{escape(str(summary['plan']))}: {escape(str(summary['target']['name']))}: {status} "
        f"(rule {summary['rule']}, tracker {summary['tracker']}, "
        f"estimator {escape(str(summary['estimator']['q_estimator']))})"
    )
    table = Table(title_justify="left")
    columns: tuple[tuple[str, JustifyMethod], ...] = (
        ("shot", "left"),
        ("motion", "left"),
        ("type", "left"),
        ("time [s]", "right"),
        ("frames", "right"),
        ("infeasible", "right"),
        ("min margin", "right"),
        ("lost (sim.)", "right"),
        ("mean P(fail)", "right"),
    )
    for name, justify in columns:
        table.add_column(name, justify=justify)
    for s in summary["shots"][:_MAX_SHOTS]:
        margin = "n/a" if s["min_margin"] is None else f"{s['min_margin']:+.1%}"
        table.add_row(
            escape(s["name"]),
            s["motion"],
            s["shot_type"],
            f"{s['start_s']:g}-{s['end_s']:g}",
            str(s["frames"]),
            str(s["infeasible_frames"]),
            margin,
            str(s["lost_frames"]),
            "n/a" if s["mean_p_fail"] is None else f"{s['mean_p_fail']:.3f}",
        )
    console.print(table)
    rest = summary["shots"][_MAX_SHOTS:]
    if rest:
        bad = sum(1 for s in rest if s["infeasible_frames"])
        console.print(
            f"... and {len(rest)} more shots, {bad} of them with infeasible frames "
            "(summary.json, report.html)"
        )
    if "governor" in summary:
        names = [s["name"] for s in summary["shots"]]
        for line in governed_lines(summary["governor"], names):
            console.print(escape(line), highlight=False)
    intervals = [(s["name"], iv) for s in summary["shots"] for iv in s["intervals"]]
    if not intervals:
        return
    fixes = Table(title="Infeasible intervals", title_justify="left")
    for name, justify in (
        ("shot", "left"),
        ("interval [s]", "right"),
        ("why", "left"),
        ("frames", "right"),
        ("worst margin", "right"),
        ("feasible throughout", "left"),
        ("distance fix", "left"),
    ):
        fixes.add_column(name, justify=justify)
    for name, iv in intervals[:_MAX_INTERVALS]:
        fix = iv["fix"]
        distance = (
            f"{fix['distance_m']:.1f} m ({fix['distance_scale']:.3g}x)"
            if fix["distance_m"] is not None
            else "none"
        )
        worst = "n/a" if iv["worst_margin"] is None else f"{iv['worst_margin']:+.1%}"
        fixes.add_row(
            escape(name),
            f"{iv['start_s']:.2f}-{iv['end_s']:.2f}",
            iv["reason"],
            f"{iv['infeasible_frames']}/{iv['frames']}",
            worst,
            fix["shot_type"] or "none",
            distance,
        )
    console.print(fixes)
    if len(intervals) > _MAX_INTERVALS:
        console.print(f"... and {len(intervals) - _MAX_INTERVALS} more (summary.json, report.html)")
    seen: set[str] = set()
    for name, iv in intervals:  # the first fix of each shot in words (of the first shots)
        if name not in seen and len(seen) < _MAX_INTERVALS:
            seen.add(name)
            console.print(f"{escape(name)}: {escape(iv['fix']['note'])}", highlight=False)

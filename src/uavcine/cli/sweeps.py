"""The ``uavcine sweep`` command: :func:`register` adds it to the main typer app.

Usage::

    uavcine sweep SWEEP.yaml [--scheduler local|tcp://HOST:PORT] [--out DIR] [--workers N]
                             [--report/--no-report]

Bad input raises :class:`uavcine.experiments.sweep_spec.SweepError` (a ``ValueError``) with a
one-line message; the main entry point prints it as ``uavcine: error: <message>`` and exits with
code 2.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from uavcine.cli.common import JSON_HELP, on_interrupt, to_stdout, wide_console, write_result

__all__ = ["register", "sweep"]


def sweep(
    sweep_file: Annotated[Path, typer.Argument(help="The sweep file (YAML).")],
    scheduler: Annotated[
        str,
        typer.Option(help="'local' (a new local Dask cluster) or a scheduler tcp://HOST:PORT."),
    ] = "local",
    out: Annotated[
        Path | None,
        typer.Option(help="Output directory (default: sweeps/<sweep file name>)."),
    ] = None,
    workers: Annotated[
        int, typer.Option(help="Worker processes of the local cluster (one thread each).")
    ] = 2,
    report: Annotated[bool, typer.Option(help="Write the PNG/HTML report into OUT/report.")] = True,
    json_to: Annotated[
        Path | None,
        typer.Option("--json", help=f"The summary table's numbers (needs --report). {JSON_HELP}"),
    ] = None,
) -> None:
    """Run a parameter sweep on Dask: cells stream to OUT/parts, then OUT/results.parquet.

    Re-running the same sweep skips the cells already done.
    """
    from uavcine.util.extras import ensure

    ensure("sweeps", "dask", "distributed", "pyarrow", "threadpoolctl", "cv2")
    # Imported here, not at the top: dask, pyarrow and the model stack would otherwise load with
    # every command of the CLI, which registers this one at start-up.
    from uavcine.experiments.sweep_run import check_options, execute, failure_message
    from uavcine.experiments.sweep_spec import SweepError, load_sweep
    from uavcine.experiments.sweep_store import done_cells

    check_options(scheduler, workers)
    if json_to is not None and not report:
        raise SweepError("--json needs --report (the summary is the report's)")
    from uavcine.util.io import check_output_paths

    spec = load_sweep(sweep_file)
    if spec.data.scene != "sphere":  # before the cluster starts, not in every cell
        ensure("render", "moderngl")
    out_dir = out if out is not None else Path("sweeps") / sweep_file.stem
    check_output_paths([("--json", json_to)], [("--out", out_dir)])  # before the cluster starts
    ids = [c.cell_id for c in spec.cells]
    parts = out_dir / "parts"

    def kept() -> str | None:  # said only when some cell's part is there
        if not (parts.is_dir() and any(parts.iterdir())):
            return None
        return f"the cells done are kept in {parts}: run the sweep again to resume"

    on_interrupt(kept)
    todo = len(ids) - (len(done_cells(ids, parts)) if parts.is_dir() else 0)
    if todo:  # starting the workers takes seconds with no output of its own
        where = f"a local Dask cluster ({workers} workers)" if scheduler == "local" else scheduler
        typer.echo(
            f"sweep {spec.name}: {todo} of {len(ids)} cells to compute; starting {where} ...",
            err=True,
        )
    run = execute(spec, out_dir, scheduler, workers, progress=True)
    typer.echo(
        f"{run.cells} cells: {run.computed} computed, {run.skipped} already done, "
        f"{len(run.failed)} failed ({run.elapsed_s:.1f} s)",
        err=True,
    )
    if run.failed or run.results is None:
        raise SweepError(failure_message(run))
    typer.echo(f"wrote {run.results}", err=True)
    if report:
        from uavcine.report.sweep import load_rows, summarize, write_sweep_report  # as above

        index = write_sweep_report(run.results, out_dir / "report", title=f"sweep {spec.name}")
        typer.echo(f"wrote {index}", err=True)
        summary = summarize(load_rows(run.results))
        _print_summary(summary, stderr=to_stdout(json_to))
        write_result(json_to, summary)


def _print_summary(summary: dict[str, object], stderr: bool = False) -> None:
    """ROC AUC of P(failure) and F-measures per estimator and shot type, as a rich table."""
    from rich.table import Table

    shots: list[str] = summary["shots"]  # type: ignore[assignment]
    estimators: list[str] = summary["estimators"]  # type: ignore[assignment]
    by_shot: dict[str, dict[str, dict[str, object]]] = summary["by_shot"]  # type: ignore[assignment]
    # One row per estimator and score, one column per shot type: a cell holds one number.
    table = Table(
        title="per shot type: mean cell ROC AUC of P(failure), F of P > threshold, F of Eq (1)"
    )
    table.add_column("estimator")
    table.add_column("score")
    for s in shots:
        table.add_column(s, justify="right")

    def f(value: object) -> str:
        return "n/a" if value is None else f"{float(value):.3f}"  # type: ignore[arg-type]

    scores = (
        ("ROC AUC of P", lambda b: b.get("mean_cell_auc_prob")),
        ("F, P > threshold", lambda b: b.get("prob", {}).get("f1")),
        ("F, Eq (1)", lambda b: b.get("eq1", {}).get("f1")),
    )
    for e in estimators:
        for k, (label, pick) in enumerate(scores):
            row = [f(pick(by_shot[e][s])) for s in shots]
            table.add_row(e if k == 0 else "", label, *row, end_section=k == len(scores) - 1)
    wide_console(stderr=stderr).print(table)


def register(app: typer.Typer) -> None:
    """Add the ``sweep`` command to ``app``."""
    app.command("sweep")(sweep)

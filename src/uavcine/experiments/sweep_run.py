"""Running a sweep on Dask distributed: the cluster, the worker threads, the tasks, the progress.

:func:`execute`

1. skips the cells whose part file holds their result (a re-run resumes; an incomplete part is
   deleted and its cell computed again: :func:`uavcine.experiments.sweep_store.done_cells`);
2. submits the others to a Dask cluster (a :class:`distributed.LocalCluster` of processes with
   one thread each by default, or an existing scheduler by address), one task per group of cells
   that share a closed loop (:func:`group_cells`: they differ in the shot, the rule or the radius
   only; :func:`uavcine.experiments.sweep_cell.run_cells` runs the loop and its estimator once
   and judges each), with ``retries`` and the scheduler's ``allowed-failures`` so that a task
   whose worker dies is run again elsewhere (a task that fails for good fails its cells);
3. writes each result as it arrives (:func:`distributed.as_completed`) to its part file, then
   consolidates ``results.parquet`` (:mod:`uavcine.experiments.sweep_store`).

Worker threads: numpy's BLAS and OpenMP pools are pinned to one thread per worker process (the
cells are single-threaded numpy; two workers on two cores must not oversubscribe). The variables
of :data:`THREAD_ENV` are set in ``distributed.nanny.pre-spawn-environ`` so that they are in the
worker's environment before it imports numpy, and a worker plugin (:class:`PinThreads`) also
limits the pools that are already loaded with :func:`threadpoolctl.threadpool_limits` (effective
on an existing cluster too). :func:`thread_report` shows what the workers have (threadpoolctl's
view of the loaded pools); ``run.json`` records it.
"""

from __future__ import annotations

import functools
import logging
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import ExitStack, contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from uavcine.experiments.sweep_cell import loop_key, run_cells
from uavcine.experiments.sweep_spec import RESULTS_VERSION, Cell, SweepError, SweepSpec, load_sweep
from uavcine.experiments.sweep_store import consolidate, done_cells, write_part
from uavcine.util.extras import require
from uavcine.util.io import write_json

with require("sweeps"):
    import dask
    from distributed import Client, LocalCluster, as_completed
    from distributed.diagnostics.plugin import WorkerPlugin
    from threadpoolctl import threadpool_info, threadpool_limits  # type: ignore[import-untyped]

__all__ = [
    "ALLOWED_FAILURES",
    "CLOSE_TIMEOUT_S",
    "CONNECT_TIMEOUT_S",
    "RETRIES",
    "THREAD_ENV",
    "PinThreads",
    "SweepRun",
    "check_options",
    "dask_client",
    "execute",
    "failure_message",
    "group_cells",
    "run_sweep",
    "thread_report",
]

#: Dask: retries of a task that raised, and (local cluster) how often a task may be on a worker
#: that died before it is declared bad.
RETRIES = 2
ALLOWED_FAILURES = 4

#: Seconds to reach a ``tcp://`` scheduler before giving up (distributed's default is 30 s of
#: silence; a scheduler on the network answers in milliseconds).
CONNECT_TIMEOUT_S = 5.0
#: Seconds the local cluster has to close after an error or Ctrl-C: its workers are killed,
#: not waited for (a cell's computation is lost either way, its part is not written).
CLOSE_TIMEOUT_S = 2.0

#: Said at once on Ctrl-C: stopping the workers takes a moment (:data:`CLOSE_TIMEOUT_S`).
STOPPING = "sweep: interrupted: stopping the workers ..."

#: Environment of the worker processes (set before they start, hence before numpy's import).
THREAD_ENV: Mapping[str, str] = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "BLIS_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}


def thread_report() -> dict[str, Any]:
    """This process's thread settings (run on each worker with ``client.run``).

    Returns
    -------
    dict
        The environment variables of :data:`THREAD_ENV`, and under ``"threadpools"`` each
        BLAS/OpenMP pool loaded in the process as threadpoolctl sees it: ``user_api``
        (``"blas"``, ``"openmp"``), ``internal_api`` (``"openblas"``, ...), ``prefix`` (the
        library's file name) and ``num_threads``.
    """
    report: dict[str, Any] = {k: os.environ.get(k) for k in THREAD_ENV}
    report["threadpools"] = [
        {k: pool.get(k) for k in ("user_api", "internal_api", "prefix", "num_threads")}
        for pool in threadpool_info()
    ]
    return report


class PinThreads(WorkerPlugin):
    """A Dask worker plugin: one BLAS/OpenMP thread in each worker (its ``setup`` hook).

    The environment variables only act before numpy is imported (the local cluster sets them
    before the workers start); :func:`threadpoolctl.threadpool_limits` also limits the pools
    already loaded, which acts at once, on any cluster.
    """

    name = "uavcine-pin-threads"
    idempotent = True

    def __init__(self) -> None:
        self._limits: Any = None

    def setup(self, worker: Any) -> None:
        for k, v in THREAD_ENV.items():
            os.environ.setdefault(k, v)
        # Kept for the worker's life: the limits hold until restored.
        self._limits = threadpool_limits(limits=1)

    def teardown(self, worker: Any) -> None:
        return None


@contextmanager
def _held_interrupt() -> Iterator[list[int]]:
    """Hold Ctrl-C (SIGINT) until the end of the block: the list yielded gets an entry per
    Ctrl-C, the first said at once. Only the main thread receives signals; elsewhere nothing
    is held."""
    held: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield held
        return

    def hold(signum: int, frame: object) -> None:
        if not held:
            print(STOPPING, file=sys.stderr, flush=True)
        held.append(signum)

    previous = signal.signal(signal.SIGINT, hold)
    try:
        yield held
    finally:
        signal.signal(signal.SIGINT, previous)


@contextmanager
def dask_client(scheduler: str, workers: int, processes: bool = True) -> Iterator[Client]:
    """A Dask client with :class:`PinThreads` registered: on a new local cluster of ``workers``
    one-thread workers (closed afterwards) for ``scheduler="local"``, else on the scheduler at
    that address."""
    plugin = PinThreads()
    if scheduler == "local":
        env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}) or {})
        env.update(THREAD_ENV)
        with dask.config.set(
            {
                "distributed.nanny.pre-spawn-environ": env,
                "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
            }
        ):
            # Ctrl-C inside the constructor left a cluster half started, which distributed's
            # exit hook then failed to close (a traceback after our message): held until the
            # cluster exists, then it is stopped like any other.
            with _held_interrupt() as held:
                cluster = LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=processes,
                    dashboard_address=":0",  # a free port: never collide with another cluster
                    silence_logs=logging.ERROR,
                )
            try:
                if held:
                    raise KeyboardInterrupt
                client = Client(cluster)
                try:
                    client.register_plugin(plugin)
                    yield client
                finally:
                    client.close()
            except BaseException as exc:  # Ctrl-C or an error: stop now, not after the cells
                if isinstance(exc, KeyboardInterrupt):
                    if not held:  # else said already
                        print(STOPPING, file=sys.stderr, flush=True)
                    # The scheduler's complaints about the workers killed on purpose.
                    logging.getLogger("distributed").setLevel(logging.CRITICAL)
                if isinstance(exc, KeyboardInterrupt) and processes:
                    # The workers are this process's children: killed, they need no goodbye
                    # (a running cell is lost either way; its part is not written).
                    for child in multiprocessing.active_children():
                        child.kill()
                with suppress(Exception):  # a close that times out must not hide why
                    cluster.close(timeout=CLOSE_TIMEOUT_S)
                raise
            else:
                cluster.close()
    else:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            raise SweepError(
                f"--scheduler {scheduler}: no Dask scheduler answered within "
                f"{CONNECT_TIMEOUT_S:g} s ({type(exc).__name__})"
            ) from None
        try:
            client.register_plugin(plugin)
            yield client
        except KeyboardInterrupt:
            print(STOPPING, file=sys.stderr, flush=True)
            raise
        finally:
            client.close()


@dataclass(frozen=True, slots=True)
class SweepRun:
    """What :func:`execute` did.

    Attributes
    ----------
    results : Path
        ``out/results.parquet`` (None when cells failed and nothing was consolidated).
    cells, skipped, computed : int
        Cells of the sweep, already done before this run, computed now.
    failed : dict
        Cell id -> one-line error of the cells that failed.
    elapsed_s : float
        Wall time of the run [s].
    threads : dict
        :func:`thread_report` of each worker (address -> report).
    """

    results: Path | None
    cells: int
    skipped: int
    computed: int
    failed: dict[str, str] = field(default_factory=dict)
    elapsed_s: float = 0.0
    threads: dict[str, Any] = field(default_factory=dict)


def check_options(scheduler: str, workers: int) -> None:
    """Refuse a bad ``--scheduler`` or ``--workers`` (:class:`SweepError`)."""
    if scheduler != "local" and "://" not in scheduler:
        raise SweepError(
            f"--scheduler must be 'local' or an address like tcp://HOST:PORT: {scheduler!r}"
        )
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SweepError(f"--workers must be an integer >= 1: {workers!r}")


def execute(
    sweep: SweepSpec,
    out_dir: str | os.PathLike[str],
    scheduler: str = "local",
    workers: int = 2,
    *,
    processes: bool = True,
    progress: bool = False,
    runner: Callable[[Cell], dict[str, Any]] | None = None,
) -> SweepRun:
    """Run the cells of ``sweep`` that have no complete part file yet, then consolidate.

    Parameters
    ----------
    sweep : SweepSpec
        From :func:`uavcine.experiments.sweep_spec.load_sweep`.
    out_dir : str or os.PathLike
        Output directory: ``parts/``, ``results.parquet``, ``cells.json``, ``run.json``.
    scheduler : str
        ``"local"`` (a new LocalCluster) or a scheduler address (``tcp://HOST:PORT``).
    workers : int
        Worker processes of the local cluster (one thread each).
    processes : bool
        Local cluster of processes (default) or of threads in this process (tests).
    progress : bool
        Show a rich progress bar on stderr.
    runner : callable, optional
        The task function (default :func:`uavcine.experiments.sweep_cell.run_cell`); tests wrap
        it to inject faults.

    Returns
    -------
    SweepRun
    """
    check_options(scheduler, workers)
    start = time.perf_counter()
    out = Path(out_dir)
    parts = out / "parts"
    done = done_cells([c.cell_id for c in sweep.cells], parts) if parts.is_dir() else set()
    todo = [c for c in sweep.cells if c.cell_id not in done]
    skipped = len(sweep.cells) - len(todo)
    failed: dict[str, str] = {}
    threads: dict[str, Any] = {}
    # Cells that share a loop (they differ in the shot, the rule or the radius only) are one
    # task: the loop and its estimator run once for them (sweep_cell.run_cells). A test's
    # ``runner`` runs cell by cell.
    if runner is None:
        groups = group_cells(todo)
        task: Callable[[list[Cell]], list[dict[str, Any]]] = run_cells
    else:
        groups = [[c] for c in todo]
        task = functools.partial(_each, runner)
    with ExitStack() as stack:
        # The cluster first: a scheduler that does not answer leaves no file behind.
        client = stack.enter_context(dask_client(scheduler, workers, processes)) if todo else None
        parts.mkdir(parents=True, exist_ok=True)
        write_json(
            out / "cells.json",
            {
                "sweep": sweep.name,
                "results_version": RESULTS_VERSION,
                "cells": [{"cell_id": c.cell_id, **c.params} for c in sweep.cells],
            },
        )
        if client is not None:
            bar = stack.enter_context(_progress(progress))
            threads = dict(client.run(thread_report))
            bar.start(len(sweep.cells), skipped)
            futures = {
                client.submit(
                    task, group, key=f"uavcine-cell-{group[0].cell_id}", pure=False,
                    retries=RETRIES,
                ): group
                for group in groups
            }  # fmt: skip
            try:
                for future in as_completed(futures):
                    group = futures[future]
                    try:
                        rows = future.result()
                    except Exception as exc:  # cells that failed for good: report, go on
                        for cell in group:
                            failed[cell.cell_id] = f"{type(exc).__name__}: {exc}".splitlines()[0]
                    else:
                        for row in rows:
                            write_part(parts, row)
                    for _ in group:
                        bar.advance()
                    future.release()
            except KeyboardInterrupt:  # dask_client says so and stops the workers
                with suppress(Exception):  # a remote scheduler's workers stop too
                    client.cancel(list(futures), force=True)
                raise
    results: Path | None = None
    if not failed:
        results = consolidate([c.cell_id for c in sweep.cells], parts, out / "results.parquet")
    run = SweepRun(
        results=results,
        cells=len(sweep.cells),
        skipped=skipped,
        computed=len(todo) - len(failed),
        failed=failed,
        elapsed_s=time.perf_counter() - start,
        threads=threads,
    )
    write_json(
        out / "run.json",
        {
            "sweep": str(sweep.path),
            "scheduler": scheduler,
            "workers": workers if scheduler == "local" else None,
            "cells": run.cells,
            "skipped": run.skipped,
            "computed": run.computed,
            "failed": run.failed,
            "elapsed_s": round(run.elapsed_s, 3),
            "worker_threads": run.threads,
        },
    )
    return run


def group_cells(cells: Sequence[Cell]) -> list[list[Cell]]:
    """The cells by :func:`uavcine.experiments.sweep_cell.loop_key`, in the order of their first
    cell (a cell with a tracker's ground truth alone)."""
    groups: dict[object, list[Cell]] = {}
    for c in cells:
        key = loop_key(c)
        groups.setdefault(("cell", c.cell_id) if key is None else key, []).append(c)
    return list(groups.values())


def _each(runner: Callable[[Cell], dict[str, Any]], cells: list[Cell]) -> list[dict[str, Any]]:
    return [runner(c) for c in cells]


def failure_message(run: SweepRun) -> str:
    """The one-line error of a run whose cells failed."""
    cell_id, msg = next(iter(run.failed.items()))
    return (
        f"{len(run.failed)} of {run.cells} cells failed (first {cell_id}: {msg}); "
        "the others are saved: run the sweep again to retry"
    )


def run_sweep(
    sweep_path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    scheduler: str = "local",
    workers: int = 2,
    *,
    progress: bool = False,
) -> Path:
    """Load a sweep file, run it (:func:`execute`) and return ``out_dir/results.parquet``.

    Raises
    ------
    SweepError
        A bad sweep file or option, or cells that failed (the others are kept: run again).
    """
    check_options(scheduler, workers)
    sweep = load_sweep(sweep_path)
    run = execute(sweep, out_dir, scheduler, workers, progress=progress)
    if run.failed or run.results is None:
        raise SweepError(failure_message(run))
    return run.results


class _Bar:
    """A rich progress bar on stderr, or nothing."""

    def __init__(self, progress: Progress | None) -> None:
        self._progress = progress
        self._task: Any = None

    def start(self, total: int, done: int) -> None:
        if self._progress is not None:
            self._task = self._progress.add_task("cells", total=total, completed=done)

    def advance(self) -> None:
        if self._progress is not None and self._task is not None:
            self._progress.advance(self._task)


@contextmanager
def _progress(enabled: bool) -> Iterator[_Bar]:
    if not enabled:
        yield _Bar(None)
        return
    console = Console(stderr=True)
    with Progress(
        TextColumn("sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        disable=not console.is_terminal,
    ) as bar:
        yield _Bar(bar)

"""Parameter sweeps of the evaluation protocol, run as independent tasks on Dask distributed.

The public entry points, gathered from the modules that own them:

* :mod:`uavcine.experiments.sweep_spec`: the sweep file (its format, validation against the
  protocol's parameter schema, the cell limit), the cells and their stable ids;
* :mod:`uavcine.experiments.sweep_cell`: one cell's closed loop and scores (the task);
* :mod:`uavcine.experiments.sweep_store`: the Parquet parts and ``results.parquet``;
* :mod:`uavcine.experiments.sweep_run`: the Dask cluster, the worker threads, :func:`execute`
  and :func:`run_sweep`.

A sweep file (YAML; ``docs/sweeps.md``) names a grid and/or a seeded random sample over the
evaluation's parameters. Every combination is a *cell*: one motion type x one shot type x one
estimator x ... over the same clips. :func:`run_sweep` expands the file into cells, skips those
whose part file ``out/parts/<cell id>.parquet`` holds their result (a re-run resumes), runs the
others on a Dask cluster, one task per cell, writes each result atomically to its part as it
arrives, and consolidates the parts into ``out/results.parquet`` sorted by cell id:
byte-identical whatever the number of workers and the order in which tasks finished.
"""

from __future__ import annotations

from uavcine.experiments.sweep_cell import PROB_EDGES, RATIO_EDGES, run_cell, sweep_motion
from uavcine.experiments.sweep_data import DataSettings
from uavcine.experiments.sweep_run import (
    PinThreads,
    SweepRun,
    dask_client,
    execute,
    run_sweep,
    thread_report,
)
from uavcine.experiments.sweep_spec import (
    MAX_CELLS,
    PARAMETERS,
    RESULTS_VERSION,
    Cell,
    SweepError,
    SweepSpec,
    expand_cells,
    load_sweep,
    read_sweep_document,
)
from uavcine.experiments.sweep_store import consolidate, results_schema, write_part

__all__ = [
    "MAX_CELLS",
    "PARAMETERS",
    "PROB_EDGES",
    "RATIO_EDGES",
    "RESULTS_VERSION",
    "Cell",
    "DataSettings",
    "PinThreads",
    "SweepError",
    "SweepRun",
    "SweepSpec",
    "consolidate",
    "dask_client",
    "execute",
    "expand_cells",
    "load_sweep",
    "read_sweep_document",
    "results_schema",
    "run_cell",
    "run_sweep",
    "sweep_motion",
    "thread_report",
    "write_part",
]

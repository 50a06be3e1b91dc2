"""A plan check's files: the per-frame timeline (CSV, or Parquet when its name ends in
``.parquet``), ``summary.json`` and the report's pictures, written all or none
(:func:`write_check`), and the whole ``check-plan`` run from a plan file (:func:`run_check_plan`).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from uavcine.preflight.plan_check import DEFAULT_MERGE_GAP_S, check_plan
from uavcine.preflight.plan_govern import GOVERN_COLUMNS
from uavcine.preflight.plan_result import TIMELINE_COLUMNS, PlanCheck
from uavcine.preflight.plans import check_merge_gap, load_plan
from uavcine.util.io import (
    atomic_path,
    deferred_renames,
    immediate_renames,
    write_json,
    write_table,
)

__all__ = ["run_check_plan", "write_check", "write_timeline"]


def write_timeline(timeline: dict[str, np.ndarray], path: str | os.PathLike[str]) -> Path:
    """Write the per-frame timeline atomically (:func:`uavcine.util.io.write_table`): Parquet if
    the name ends in ``.parquet``, else CSV. Returns the path."""
    extra = [c for c in GOVERN_COLUMNS if c in timeline]
    return write_table(timeline, [*TIMELINE_COLUMNS, *extra], path)


def write_check(
    check: PlanCheck,
    out_dir: str | os.PathLike[str],
    *,
    timeline: str = "timeline.csv",
    report: Callable[[PlanCheck, Path], Mapping[str, Path]] | None = None,
) -> dict[str, Path]:
    """Write the timeline, ``summary.json`` and the report's files into ``out_dir``, all or none.

    Every file is first written into a temporary folder inside ``out_dir``; only when all of
    them are written, and none of their names in ``out_dir`` is taken by a folder, are they
    renamed into place. A failure leaves ``out_dir`` as it was (and removes it if it was made
    for this).

    Parameters
    ----------
    check : PlanCheck
        The check to write.
    out_dir : path
        The output folder (created if needed).
    timeline : str
        File name of the timeline (``.csv`` or ``.parquet``).
    report : callable, optional
        ``report(check, folder) -> {key: path}`` writes the pictures into ``folder``, e.g.
        :func:`uavcine.report.plan.write_plan_report` (the pre-flight layer does not import the
        report layer: the caller passes it).

    Returns
    -------
    dict of str to Path
        ``timeline``, ``summary`` and the report's keys (``timeline_png``, ``map_png``, ``html``).
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{out}: exists and is not a folder")
    for key, name in (("timeline", timeline), ("summary", "summary.json")):
        if (out / name).is_dir():  # fail before the work (the report's names are checked later)
            raise IsADirectoryError(f"{out / name}: is a folder, so the {key} cannot be written")
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".check-", suffix=".tmp", dir=out))
    done = False
    try:
        with immediate_renames():  # the staging folder's files are there at once
            staged = {"timeline": write_timeline(check.timeline, staging / timeline)}
            write_json(staging / "summary.json", check.summary())
            staged["summary"] = staging / "summary.json"
            if report:
                staged.update(report(check, staging))
        final = {key: out / path.name for key, path in staged.items()}
        for key, path in final.items():
            if path.is_dir():
                raise IsADirectoryError(f"{path}: is a folder, so the {key} cannot be written")
        # Each file moves beside its name and all are renamed together (with the run's other
        # files when the caller defers the renames: uavcine.util.io.deferred_renames).
        with deferred_renames():
            for key, path in staged.items():
                with atomic_path(final[key]) as tmp:
                    os.replace(path, tmp)
        done = True
        return final
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if created and not done and not any(out.iterdir()):
            out.rmdir()


def run_check_plan(
    plan_path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str] | None = None,
    *,
    timeline: str = "timeline.csv",
    report: Callable[[PlanCheck, Path], Mapping[str, Path]] | None = None,
    merge_gap_s: float = DEFAULT_MERGE_GAP_S,
) -> int:
    """Load, check and write a plan's check; the CLI's exit code.

    Parameters
    ----------
    plan_path : path
        The plan file (YAML or JSON).
    out_dir : path, optional
        Output folder; default ``out/<plan stem>`` under the working directory.
    timeline : str
        File name of the timeline in ``out_dir`` (``.csv`` or ``.parquet``).
    report : callable, optional
        Also write the pictures and the HTML report with it (see :func:`write_check`; pass
        :func:`uavcine.report.plan.write_plan_report`).
    merge_gap_s : float
        See :func:`check_plan`; finite, in [0, :data:`uavcine.preflight.plans.MAX_PLAN_TIME_S`].

    Returns
    -------
    int
        0 when the plan is feasible at every judged frame, 1 when it has infeasible intervals.

    Raises
    ------
    PlanError
        Bad input (the CLI's exit code 2).
    """
    merge_gap_s = check_merge_gap(merge_gap_s)
    plan = load_plan(plan_path)
    check = check_plan(plan, merge_gap_s=merge_gap_s)
    folder = Path(out_dir) if out_dir is not None else Path("out") / Path(plan_path).stem
    write_check(check, folder, timeline=timeline, report=report)
    return check.exit_code

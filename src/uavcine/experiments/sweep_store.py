"""Where a sweep's results live: one Parquet part per cell, then one consolidated table.

Each result is written, as it arrives, to its own small Parquet file ``parts/<cell id>.parquet``,
atomically (a temporary name, then a rename): a killed worker or client leaves either the whole
part or nothing, and a task that ran twice writes the same bytes to the same name, so nothing is
lost or duplicated. A part that is nevertheless not a complete row of :func:`results_schema`
(0 bytes after a full disk, truncated, unreadable, another cell's) is not a done cell:
:func:`done_cells` deletes it, so that it is computed again. :func:`consolidate` concatenates the
parts of a sweep's cells into ``results.parquet``, sorted by cell id: byte-identical whatever
the number of workers and the order in which tasks finished.

pyarrow is imported where it is used: loading a sweep file does not need it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from uavcine.experiments.sweep_spec import PARAMETERS, SweepError
from uavcine.util.extras import require
from uavcine.util.io import atomic_path

__all__ = ["consolidate", "done_cells", "part_path", "results_schema", "write_part"]


def results_schema() -> Any:
    """The pyarrow schema of a part file and of ``results.parquet`` (one row per cell).

    The parameters' columns are float64 for numbers and strings otherwise, in the order of
    :data:`uavcine.experiments.sweep_spec.PARAMETERS`.
    """
    with require("parquet"):
        import pyarrow as pa

    f64, i64, s = pa.float64(), pa.int64(), pa.string()
    fields = [pa.field("cell_id", s, nullable=False)]
    fields += [pa.field(p.name, f64 if p.numeric else s) for p in PARAMETERS]
    fields += [pa.field("estimator_spec", s)]
    fields += [pa.field(k, i64) for k in ("clips", "frames", "failures")]
    for rule in ("eq1", "prob"):
        fields += [pa.field(f"{rule}_{k}", i64) for k in ("tp", "fp", "tn", "fn")]
        fields += [pa.field(f"{rule}_{k}", f64) for k in ("precision", "recall", "f1")]
    fields += [
        pa.field(k, f64)
        for k in (
            "auc_ratio",
            "ap_ratio",
            "auc_prob",
            "ap_prob",
            "mean_p_fail",
            "brier",
            "pred_rmse_m",
        )
    ]
    fields += [
        pa.field(k, pa.list_(i64))
        for k in ("hist_ratio_pos", "hist_ratio_neg", "hist_prob_pos", "hist_prob_neg")
    ]
    return pa.schema(fields)


def part_path(parts_dir: Path, cell_id: str) -> Path:
    """The part file of a cell."""
    return parts_dir / f"{cell_id}.parquet"


def _write_parquet(path: Path, table: Any) -> None:
    """Write a table atomically, with fixed options: the same table gives the same bytes."""
    with require("parquet"):
        import pyarrow.parquet as pq

    with atomic_path(path) as tmp:
        pq.write_table(
            table.combine_chunks(),
            tmp,
            compression="zstd",
            row_group_size=max(1, table.num_rows),
            write_statistics=False,
        )


def write_part(parts_dir: Path, row: Mapping[str, Any]) -> Path:
    """One cell's row as ``parts_dir/<cell id>.parquet`` (atomic)."""
    with require("parquet"):
        import pyarrow as pa

    table = pa.Table.from_pylist([dict(row)], schema=results_schema())
    path = part_path(parts_dir, str(row["cell_id"]))
    _write_parquet(path, table)
    return path


def _read_part(path: Path, cell_id: str, schema: Any) -> Any | None:
    """The part's table if it is one complete row of ``cell_id``, else None."""
    with require("parquet"):
        import pyarrow as pa
        import pyarrow.parquet as pq

    try:
        table = pq.read_table(path, schema=schema)
    except (OSError, ValueError, TypeError, pa.ArrowException):
        return None
    if table.num_rows != 1 or table.column("cell_id")[0].as_py() != cell_id:
        return None
    return table


def done_cells(cell_ids: Iterable[str], parts_dir: Path) -> set[str]:
    """The cells whose part file holds their complete row.

    A part file that does not (0 bytes, truncated, unreadable, another schema or cell) is
    deleted, so that its cell is computed again instead of being reported as done.

    Raises
    ------
    SweepError
        If a bad part cannot be deleted.
    """
    schema = results_schema()
    done: set[str] = set()
    for cell_id in cell_ids:
        path = part_path(parts_dir, cell_id)
        if not path.is_file():
            continue
        if _read_part(path, cell_id, schema) is not None:
            done.add(cell_id)
            continue
        try:
            path.unlink()
        except OSError as exc:
            raise SweepError(
                f"{path}: an incomplete result that cannot be deleted: {exc.strerror or exc}"
            ) from None
    return done


def consolidate(cell_ids: Sequence[str], parts_dir: Path, out: Path) -> Path:
    """Concatenate the parts of ``cell_ids`` sorted by cell id into ``out`` (atomic).

    Raises
    ------
    SweepError
        If a part is missing or incomplete.
    """
    with require("parquet"):
        import pyarrow as pa

    ids = sorted(set(cell_ids))
    missing = [i for i in ids if not part_path(parts_dir, i).is_file()]
    if missing:
        raise SweepError(f"{len(missing)} cells have no result yet (first: {missing[0]})")
    schema = results_schema()
    tables = []
    for i in ids:
        table = _read_part(part_path(parts_dir, i), i, schema)
        if table is None:
            raise SweepError(
                f"{part_path(parts_dir, i)}: an incomplete result: run the sweep again"
            )
        tables.append(table)
    table = pa.concat_tables(tables) if tables else schema.empty_table()
    _write_parquet(out, table)
    return out

"""Output files written all-or-nothing: to a temporary name beside the target, then renamed."""

from __future__ import annotations

import csv
import json
import os
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from uavcine.util.extras import require

__all__ = ["atomic_path", "write_json", "write_table", "write_text"]


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` only if the block succeeds.

    The caller writes the temporary file however it likes (a plotting library's ``savefig``, a
    Parquet writer); a failure leaves nothing behind at ``path`` and removes the temporary file.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        # mkstemp creates the file 0600; give it the mode a plain open() would have.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_json(path: str | os.PathLike[str], payload: object) -> None:
    """Write ``payload`` as indented JSON with sorted keys, atomically (byte-stable)."""
    write_text(path, json.dumps(payload, indent=2, sort_keys=True, allow_nan=False) + "\n")


def write_table(
    columns: Mapping[str, np.ndarray],
    order: Sequence[str],
    path: str | os.PathLike[str],
    *,
    nan: str = "nan",
) -> Path:
    """Write per-frame columns (each (N,)) atomically: Parquet if the name ends in ``.parquet``
    (the ``parquet`` extra), else CSV with a header row, floats in Python's shortest round-trip
    form (``inf`` for no image motion, ``nan`` written as ``nan``), booleans as
    ``true``/``false``. Returns the path."""
    target = Path(path)
    if target.suffix.lower() == ".parquet":
        with require("parquet"):
            import pyarrow as pa
            import pyarrow.parquet as pq

        table = pa.table({c: pa.array(columns[c].tolist()) for c in order})
        with atomic_path(target) as tmp:
            pq.write_table(table, tmp)
        return target
    cells = [_csv_cells(columns[c], nan) for c in order]
    with atomic_path(target) as tmp, tmp.open("w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(order)
        writer.writerows(zip(*cells, strict=True))
    return target


def _csv_cells(values: np.ndarray, nan: str) -> list[str]:
    if values.dtype == bool:
        return ["true" if v else "false" for v in values.tolist()]
    if values.dtype.kind == "f":
        return [nan if v != v else repr(v) for v in values.tolist()]
    return [str(v) for v in values.tolist()]

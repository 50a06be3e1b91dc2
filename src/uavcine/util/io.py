"""Output files written all-or-nothing: to a temporary name beside the target, then renamed.

A command that writes several files checks every path first (:func:`check_output_paths`, before
any work) and writes them inside :func:`deferred_renames`: each file goes to its temporary name
and the renames happen together at the end, so a failure of any of them leaves none of that
run's files behind (files they would have replaced are put back).
"""

from __future__ import annotations

import csv
import io
import json
import os
import tempfile
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from contextvars import ContextVar
from pathlib import Path

import numpy as np

from uavcine.util.extras import require

__all__ = [
    "OutputPathError",
    "atomic_path",
    "check_output_paths",
    "deferred_renames",
    "immediate_renames",
    "write_json",
    "write_table",
    "write_text",
    "written_files",
]


class OutputPathError(ValueError):
    """An output path that cannot be written: one line naming the option (or file) and why."""


def _writable_parent(path: Path) -> tuple[Path, str | None]:
    """The nearest existing ancestor of ``path`` and what is wrong with it (None: a writable
    folder). Missing folders in between are made by :func:`atomic_path`."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        if parent.is_symlink():
            return parent, "is a dangling link"
        parent = parent.parent
    if not parent.is_dir():
        return parent, "is not a folder"
    return parent, _cannot_make_files(parent)


def _cannot_make_files(folder: Path) -> str | None:
    """Why no file can be made in ``folder`` (None: one can). Tried, not asked of
    ``os.access``: it says yes to root, and a read-only or virtual file system (``/proc``)
    refuses anyway."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".uavcine-probe.", suffix=".tmp", dir=folder)
    except OSError as exc:
        return f"is not writable ({exc.strerror or type(exc).__name__})"
    os.close(fd)
    os.unlink(probe)
    return None


#: An output of :func:`check_output_paths`: (the option that names it, its path or None).
Output = tuple[str, str | os.PathLike[str] | None]


def check_output_paths(files: Iterable[Output] = (), folders: Iterable[Output] = ()) -> None:
    """Refuse, before any work, output paths that could not be written.

    ``files`` and ``folders`` are (name, path) pairs, the name the option that gives the path
    (``--json``; ``--out`` for a file the command writes into that folder); None and ``-``
    (standard output) are skipped. A file
    must not be a folder and its folder (or the nearest one that exists, when the rest is made)
    must be a writable folder; a folder must be a writable folder if it exists, else its
    nearest existing parent must be.

    Raises
    ------
    OutputPathError
        One line: ``--json out/x.json: is a folder`` or ``--json /proc/x.json: /proc is not
        writable``.
    """
    # The folders first: a file in a folder that is a file is the folder's problem.
    for name, value in folders:
        if value is None:
            continue
        path = Path(value)
        if path.exists():
            if not path.is_dir():
                raise OutputPathError(f"{name} {path}: exists and is not a folder")
            problem = _cannot_make_files(path)
            if problem is not None:
                raise OutputPathError(f"{name} {path}: {problem}")
            continue
        parent, problem = _writable_parent(path)
        if problem is not None:
            raise OutputPathError(f"{name} {path}: {parent} {problem}")
    for name, value in files:
        if value is None or str(value) == "-":
            continue
        path = Path(value)
        if path.is_dir():
            raise OutputPathError(f"{name} {path}: is a folder, not a file")
        if path.exists() and not path.is_file():
            raise OutputPathError(f"{name} {path}: is not a regular file")
        if path.is_file() and not os.access(path, os.W_OK):
            # os.replace would succeed in a writable folder, but the user protected the file.
            raise OutputPathError(f"{name} {path}: is not writable")
        parent, problem = _writable_parent(path)
        if problem is not None:
            raise OutputPathError(f"{name} {path}: {parent} {problem}")


def _named(exc: OSError, target: Path) -> OSError:
    """A file-system error naming the output, not its temporary name (the errno kept)."""
    reason = exc.strerror or type(exc).__name__
    named = OSError(f"{target}: cannot write: {reason}")
    named.errno = exc.errno
    return named


#: Every file this process renamed into place, in order (what an interrupted command kept).
_WRITTEN: list[Path] = []


def written_files() -> tuple[Path, ...]:
    """The files renamed into place by this module so far in this process, oldest first."""
    return tuple(_WRITTEN)


class _Renames:
    """The renames :func:`atomic_path` deferred, done together by :meth:`commit`."""

    def __init__(self) -> None:
        self.pending: list[tuple[Path, Path]] = []  # (temporary, target)
        self.made: list[Path] = []  # folders made for this run, outermost first

    def discard(self) -> None:
        for tmp, _ in self.pending:
            tmp.unlink(missing_ok=True)
        self.pending.clear()
        self._remove_made()

    def _remove_made(self) -> None:
        for folder in reversed(self.made):
            with suppress(OSError):  # not empty: something else is in it
                folder.rmdir()

    def commit(self) -> None:
        """Rename every temporary file into place; on a failure, undo the renames done (a file
        that was replaced is put back) and remove the rest."""
        done: list[tuple[Path, Path | None]] = []  # (target, backup of the replaced file)
        try:
            for tmp, target in self.pending:
                backup = None
                if target.is_file() or target.is_symlink():
                    backup = target.with_name(f".{target.name}.{os.getpid()}.bak")
                    os.replace(target, backup)
                done.append((target, backup))
                try:
                    os.replace(tmp, target)
                except OSError as exc:
                    raise _named(exc, target) from None
            _WRITTEN.extend(target for _, target in self.pending)
        except BaseException:
            for target, backup in reversed(done):
                if backup is not None:
                    os.replace(backup, target)
                elif not target.is_dir():  # a folder in the way was never ours
                    target.unlink(missing_ok=True)
            self.discard()
            raise
        for _, backup in done:
            if backup is not None:
                backup.unlink(missing_ok=True)
        self.pending.clear()


_DEFERRED: ContextVar[_Renames | None] = ContextVar("uavcine_deferred_renames", default=None)


@contextmanager
def deferred_renames() -> Iterator[None]:
    """Within the block, :func:`atomic_path` (and every writer here) leaves each file at its
    temporary name; the renames happen when the block ends without an error, all or none
    (module docstring). An error, or Ctrl-C, removes the temporary files. Nested blocks join
    the outermost one."""
    if _DEFERRED.get() is not None:
        yield
        return
    renames = _Renames()
    token = _DEFERRED.set(renames)
    try:
        yield
    except BaseException:
        renames.discard()
        raise
    finally:
        _DEFERRED.reset(token)
    renames.commit()


@contextmanager
def immediate_renames() -> Iterator[None]:
    """Within the block, files are renamed into place at once even inside
    :func:`deferred_renames`: for a writer's own staging folder, whose files it then moves."""
    token = _DEFERRED.set(None)
    try:
        yield
    finally:
        _DEFERRED.reset(token)


def _make_folder(folder: Path, renames: _Renames | None) -> None:
    missing = []
    here = folder
    while not here.exists() and here != here.parent:
        missing.append(here)
        here = here.parent
    folder.mkdir(parents=True, exist_ok=True)
    if renames is not None:
        renames.made.extend(reversed(missing))


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` only if the block succeeds
    (inside :func:`deferred_renames`: when that block ends).

    The caller writes the temporary file however it likes (a plotting library's ``savefig``, a
    Parquet writer); a failure leaves nothing behind at ``path`` and removes the temporary file.
    An error of the file system names ``path``, not the temporary name.
    """
    target = Path(path)
    renames = _DEFERRED.get()
    try:
        _make_folder(target.parent, renames)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise _named(exc, target) from None
    os.close(fd)
    try:
        yield Path(tmp)
        # mkstemp creates the file 0600; give it the mode a plain open() would have.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        if renames is not None:
            renames.pending.append((Path(tmp), target))
            return
        try:
            os.replace(tmp, target)
        except OSError as exc:
            raise _named(exc, target) from None
        _WRITTEN.append(target)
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
        if len(order) == 1:  # the csv module writes a lone empty field as ""
            writer.writerows(zip(*cells, strict=True))
        else:
            # Numbers never need quotes and text is quoted here as the csv module would quote
            # it, so joining the cells gives its bytes in a fraction of its time per field.
            plain = "iub" if _CSV_SPECIAL.intersection(nan) else "fiub"  # fields unquoted
            quoted = [
                c if columns[name].dtype.kind in plain else _csv_quoted(c)
                for name, c in zip(order, cells, strict=True)
            ]
            fh.writelines(",".join(row) + "\n" for row in zip(*quoted, strict=True))
    return target


#: Characters that may make the csv module quote a field (QUOTE_MINIMAL; the module decides).
_CSV_SPECIAL = frozenset(',"\r\n')


def _csv_cells(values: np.ndarray, nan: str) -> list[str]:
    """The fields of one column before the csv module's quoting."""
    if values.dtype == bool:
        return np.where(values, "true", "false").tolist()
    if values.dtype.kind == "f":
        # repr is the shortest round-trip form, the format's costly part: map it without a
        # Python-level test per value, then put the NaN cells in.
        cells = list(map(repr, values.tolist()))
        for i in np.flatnonzero(np.isnan(values)).tolist():
            cells[i] = nan
        return cells
    return [str(v) for v in values.tolist()]


def _csv_quoted(cells: list[str]) -> list[str]:
    """Fields as the csv module writes them between others: those it would quote, quoted."""
    out = cells.copy()
    for i, cell in enumerate(cells):
        if _CSV_SPECIAL.intersection(cell):
            buf = io.StringIO()
            csv.writer(buf, lineterminator="\n").writerow(["", cell])
            out[i] = buf.getvalue()[1:-1]
    return out

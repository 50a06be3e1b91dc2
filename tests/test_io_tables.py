"""uavcine.util.io.write_table's CSV: the bytes the csv module writes, floats that round-trip."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from uavcine.util.io import write_table


def _csv_module(columns: dict[str, np.ndarray], order: list[str], path: Path, nan: str) -> None:
    """The reference: every field through csv.writer, floats as repr, NaN as ``nan``."""

    def cells(values: np.ndarray) -> list[str]:
        if values.dtype == bool:
            return ["true" if v else "false" for v in values.tolist()]
        if values.dtype.kind == "f":
            return [nan if v != v else repr(v) for v in values.tolist()]
        return [str(v) for v in values.tolist()]

    with path.open("w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(order)
        writer.writerows(zip(*(cells(columns[c]) for c in order), strict=True))


def _columns(n: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(7)
    x = rng.standard_normal(n) * 10.0 ** rng.integers(-30, 30, n)
    x[::7], x[::11], x[::13] = np.nan, np.inf, -0.0
    text = ["ok", "a,b", 'say "hi"', "two\nlines", "cr\rhere", "", " spaced "]
    return {
        "x": x,
        "x32": x.astype(np.float32),
        "k": rng.integers(-5, 5, n),
        "ok": rng.random(n) > 0.5,
        "label": np.array(rng.choice(text, n), dtype=object),
        "name": np.array(rng.choice(["MS", "CU,x", ""], n)),
        "blank": np.full(n, np.nan),
    }


@pytest.mark.parametrize("nan", ["nan", "", "n,a"])
@pytest.mark.parametrize(
    "order", [["x", "x32", "k", "ok", "label", "name", "blank"], ["blank"], ["label"], ["x", "x"]]
)
def test_csv_is_what_the_csv_module_writes(tmp_path: Path, order: list[str], nan: str) -> None:
    columns = _columns(400)
    _csv_module(columns, order, tmp_path / "reference.csv", nan)
    write_table(columns, order, tmp_path / "table.csv", nan=nan)
    assert (tmp_path / "table.csv").read_bytes() == (tmp_path / "reference.csv").read_bytes()


def test_csv_floats_round_trip(tmp_path: Path) -> None:
    columns = _columns(400)
    write_table(columns, ["x", "name"], tmp_path / "table.csv", nan="")
    with (tmp_path / "table.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    back = np.array([float(r["x"]) if r["x"] else np.nan for r in rows])
    assert np.array_equal(back, columns["x"], equal_nan=True)
    assert [r["name"] for r in rows] == columns["name"].tolist()


def test_csv_without_rows_is_the_header(tmp_path: Path) -> None:
    columns = {"a": np.array([]), "b": np.array([], dtype=bool)}
    write_table(columns, ["a", "b"], tmp_path / "t.csv")
    assert (tmp_path / "t.csv").read_text() == "a,b\n"

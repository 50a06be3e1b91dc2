"""``uavcine sweep`` through the CLI's entry point: the line while the cluster starts, whole
tables in a pipe and ``--json -``."""

from __future__ import annotations

import json

from clirun import run_cli as _run

SWEEP = """\
name: two
seed: 3
data: {synthetic: 1, duration_s: 4, clips_per_track: 1}
fixed: {track: synthetic, motion: chase, shot: CU}
grid:
  estimator: [paper, kf-ca]
"""


def test_sweep_says_the_cluster_starts_and_prints_json(tmp_path, capsys):
    path = tmp_path / "two.yaml"
    path.write_text(SWEEP, encoding="utf-8")
    out_dir = tmp_path / "out"
    args = ["sweep", str(path), "--out", str(out_dir), "--workers", "1", "--json", "-"]
    code, out, err = _run(capsys, *args)
    assert code == 0, err
    assert err.startswith("sweep two: 2 of 2 cells to compute; starting a local Dask cluster")
    summary = json.loads(out)  # stdout holds the JSON alone; the table went to stderr
    assert summary["estimators"] == ["paper", "kf-ca"]
    assert "mean cell ROC AUC" in err
    # One number per cell: a row per estimator and score, no "AUC | F | F" packing.
    rows = [line for line in err.splitlines() if "F, Eq (1)" in line]
    assert len(rows) == 2 and not any(" | " in line for line in err.splitlines())
    # Done already: no cluster to start, so no such line.
    code, out, err = _run(capsys, *args)
    assert code == 0 and "starting" not in err
    assert "2 cells: 0 computed, 2 already done" in err
    assert json.loads(out) == summary

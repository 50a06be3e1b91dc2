"""Sweeps on Dask: validation, cell ids, resuming, worker failures, identical results, report.

The cluster tests use tiny clips (2 synthetic cyclists of 4 s): a cell takes milliseconds, so
the time goes into starting worker processes. One local cluster of 2 worker processes (built
by the sweep module itself, with its thread pinning and retry settings) serves most tests; one
test starts its own in-process cluster (threads: no process start-up, and the same code path
of ``scheduler="local"``) to compare 1 against 2 workers.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import cloudpickle
import numpy as np
import pytest
import typer

from uavcine.experiments.evaluation import EvaluationConfig, run_evaluation
from uavcine.experiments.metrics import roc_auc, roc_auc_from_counts
from uavcine.experiments.sweep_cell import run_cell, sweep_motion
from uavcine.experiments.sweep_run import dask_client, execute, run_sweep, thread_report
from uavcine.experiments.sweep_spec import MAX_CELLS, PARAMETERS, Cell, SweepError, load_sweep
from uavcine.experiments.sweep_store import done_cells
from uavcine.loop.protocol import protocol_motion
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType

# The fault-injecting task below is defined here; worker processes cannot import this test
# module, so cloudpickle ships it by value.
cloudpickle.register_pickle_by_value(sys.modules[__name__])

TINY = """\
name: tiny
seed: 3
data: {synthetic: 2, duration_s: 4, clips_per_track: 1}
fixed: {track: synthetic, motion: chase}
grid:
  noise_sigma: [0.1, 0.3]
  shot: [LS, CU]
  estimator: [paper, kf-ca]
"""


def _write(tmp_path: Path, text: str, name: str = "sweep.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def cluster():
    """A local cluster of 2 worker processes, made by the sweep module; yields its address."""
    with dask_client("local", 2, True) as client:
        yield client


@pytest.fixture(scope="module")
def reference(tmp_path_factory, cluster):
    """The tiny sweep run once on the 2-process cluster: (sweep file, output dir)."""
    tmp = tmp_path_factory.mktemp("reference")
    path = _write(tmp, TINY)
    run = execute(load_sweep(path), tmp / "out", cluster.scheduler.address)
    assert run.computed == 8 and not run.failed
    return path, tmp / "out"


# --- Validation ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "grid: {noise_sigma: [0.1, 0.2, -1]}",
            r"grid\.noise_sigma\[2\]: must be in \[0, 100\]: -1\.0$",
        ),
        ("grid: {noise_sigma: [0.1, .nan]}", r"grid\.noise_sigma\[1\]: must be in \[0, 100\]: nan"),
        ("grid: {fps: [30, true]}", r"grid\.fps\[1\]: must be a number, not a boolean: True"),
        ("grid: {w: [1.5, 1.0]}", r"grid\.w\[1\]: must be in \(1, 100\]: 1\.0"),
        ("grid: {shot: [LS, XL]}", r"grid\.shot\[1\]: unknown shot type 'XL'"),
        ("grid: {motion: [chase, hover]}", r"grid\.motion\[1\]: unknown motion type 'hover'"),
        ("grid: {estimator: [kf-ca, kf-xx]}", r"grid\.estimator\[1\]: unknown estimator 'kf-xx'"),
        ("grid: {noise_sgima: [0.1]}", r"grid\.noise_sgima: unknown parameter \(expected one of"),
        (
            "grid: {noise_model: [pink]}",
            r"grid\.noise_model\[0\]: unknown 'pink' \(expected one of: white, gnss\)",
        ),
        ("grid: {track: [nope.fit]}", r"grid\.track\[0\]: no such track file 'nope\.fit'"),
        ("grid: {noise_sigma: []}", r"grid\.noise_sigma: must not be empty"),
        ("seed: 1", r"give a 'grid' or a 'random' section"),
        (
            "data: {synthetic: -2}\ngrid: {shot: LS}",
            r"data\.synthetic: must be in \[0, 10000\]: -2",
        ),
        ("fixed: {tracker: klt}\ngrid: {shot: LS}", r"fixed\.tracker: unknown tracker 'klt'"),
        (
            "fixed: {tracker: kcf, placement: estimator}\ngrid: {shot: LS}",
            r"tracker 'kcf': the tracker ground truth needs placement 'ulm' and distance 30",
        ),
        (
            "random: {samples: 2, noise_sigma: {uniform: [0.5, 0.1]}}",
            r"random\.noise_sigma\.uniform: the lower bound is above",
        ),
        (
            "random: {samples: 2, shot: {uniform: [1, 2]}}",
            r"random\.shot\.uniform: unknown distribution \(expected one of: choice\)",
        ),
        ("random: {samples: 0, shot: {choice: [LS]}}", r"random\.samples: must be >= 1"),
        (
            "grid: {q_estimator: [kf-cv]}",
            r"q_estimator 'kf-cv': with estimator 'paper' it must be one of causal, lookahead",
        ),
        (
            "estimators: {mine: {kind: polyfit, window: 2}}\ngrid: {estimator: [mine]}",
            r"estimators\.mine: 'window' must be >= degree \+ 1",
        ),
        ("estimators: {kf-ca: {kind: polyfit}}\ngrid: {shot: LS}", r"estimators\.kf-ca: the name"),
        ("grid: [1, 2", r"sweep\.yaml:2:1: invalid YAML"),
        ("- 1\n- 2", r"a sweep file is a mapping"),
    ],
)
def test_bad_sweep_files_name_the_field(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(SweepError, match=message) as info:
        load_sweep(path)
    assert str(info.value).startswith(f"{path}:")  # then ' ' or the line:col of a syntax error
    assert "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)


def _axis(value: object, n: int) -> str:
    return "[" + ", ".join([str(value)] * n) + "]"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            # 10^9 cells from 3000 values: refused from the axes' lengths, never expanded.
            f"grid: {{noise_sigma: {_axis(0.1, 1000)}, fps: {_axis(30, 1000)}, "
            f"w: {_axis(1.5, 1000)}}}",
            r": grid: 1000000000 cells, over the limit of 1000000 ",
        ),
        (
            f"grid: {{noise_sigma: {_axis(0.1, 1001)}, fps: {_axis(30, 1000)}}}",
            r": grid: 1001000 cells, over the limit of 1000000 ",
        ),
        (
            "random: {samples: 1e9, shot: {choice: [LS]}}",
            r": random\.samples: 1000000000 cells, over the limit of 1000000 ",
        ),
        (
            "random: {samples: 1.0e+9, shot: {choice: [LS]}}",
            r": random\.samples: 1000000000 cells, over the limit of 1000000 ",
        ),
        (
            "grid: {shot: [LS, MCU, CU]}\nrandom: {samples: 400000, w: {uniform: [1.2, 2]}}",
            r": grid x random: 1200000 cells, over the limit of 1000000 ",
        ),
    ],
)
def test_sweeps_over_the_cell_limit_are_refused_before_expanding(tmp_path, text, message):
    assert MAX_CELLS == 10**6
    path = _write(tmp_path, text)
    with pytest.raises(SweepError, match=message) as info:
        load_sweep(path)
    assert str(info.value).startswith(f"{path}: ") and "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        # Values that used to pass validation and overflow inside a worker: the schema's bounds.
        ("grid: {fps: [30, 1.0e+308]}", r"grid\.fps\[1\]: must be in \(0, 1000\]: 1e\+308"),
        ("fixed: {noise_sigma: 1.0e+308}\ngrid: {shot: LS}", r"fixed\.noise_sigma: must be in"),
        ("grid: {distance: [.inf]}", r"grid\.distance\[0\]: must be in \(0, 10000\]: inf"),
        (
            "random: {samples: 2, noise_sigma: {uniform: [0.1, 1.0e+308]}}",
            r"random\.noise_sigma\.uniform\[1\]: must be in \[0, 100\]",
        ),
        ("data: {duration_s: 1.0e+308}\ngrid: {shot: LS}", r"data\.duration_s: must be in"),
        # Booleans are not numbers (YAML's true would pass as 1).
        ("fixed: {noise_sigma: true}\ngrid: {shot: LS}", r"fixed\.noise_sigma: must be a number"),
        ("grid: {w: [true]}", r"grid\.w\[0\]: must be a number, not a boolean"),
        ("data: {duration_s: true}\ngrid: {shot: LS}", r"data\.duration_s: must be a number"),
        ("data: {synthetic: true}\ngrid: {shot: LS}", r"data\.synthetic: must be a number"),
        ("random: {samples: true, shot: {choice: [LS]}}", r"random\.samples: must be an integer"),
        (
            "estimators: {mine: {kind: polyfit, window: true}}\ngrid: {estimator: [mine]}",
            r"estimators\.mine\.window: must be an integer, not a boolean",
        ),
        (
            "estimators: {mine: {kind: kalman-cv, process_noise: true}}\ngrid: {shot: LS}",
            r"estimators\.mine\.process_noise: must be a number, not a boolean",
        ),
        ("seed: true\ngrid: {shot: LS}", r"seed: must be a number, not a boolean"),
    ],
)
def test_huge_values_and_booleans_are_refused_at_validation(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(SweepError, match=message) as info:
        load_sweep(path)
    assert "\n" not in str(info.value)


def test_protocol_parameters_come_from_the_one_schema():
    from uavcine.loop.params import PARAMS

    names = [p.name for p in PARAMETERS]
    assert names == [
        "noise_sigma", "noise_model", "fps", "distance", "shot", "motion", "track", "estimator",
        "q_estimator", "ground_truth", "w", "placement", "p_threshold", "tracker", "rule",
        "dynamics",
    ]  # fmt: skip
    for p in PARAMETERS:
        if p.name not in ("track", "estimator", "tracker"):
            assert p is PARAMS[p.name]


def test_parameter_choices_are_the_simulations():
    import typing

    from uavcine.loop import params

    def choices(name: str) -> set[str]:
        annotation = next(p for p in PARAMETERS if p.name == name).annotation
        if typing.get_origin(annotation) is typing.Annotated:
            annotation = typing.get_args(annotation)[0]
        return set(typing.get_args(annotation))

    # q_estimator: the paper's readings and the estimators' names (a validated string).
    for name in (*params.Q_ESTIMATORS, *params.Q_FILTERS, "polyfit-3", "polyfit-12"):
        assert params.check("q_estimator", name) == name
    for bad in ("kalman", "polyfit-2", "polyfit-", "paper", "Causal"):
        with pytest.raises(ValueError, match="q_estimator"):
            params.check("q_estimator", bad)
    assert choices("ground_truth") == set(params.GROUND_TRUTHS)
    assert choices("placement") == set(params.PLACEMENTS)


def test_bad_options(tmp_path):
    path = _write(tmp_path, TINY)
    with pytest.raises(SweepError, match="--scheduler must be 'local' or an address"):
        run_sweep(path, tmp_path / "out", scheduler="cluster9")
    with pytest.raises(SweepError, match="--workers must be an integer >= 1"):
        run_sweep(path, tmp_path / "out", workers=0)
    with pytest.raises(SweepError, match="no such sweep file"):
        run_sweep(tmp_path / "missing.yaml", tmp_path / "out")


# --- Cells ---------------------------------------------------------------------------------


def test_cells_expand_the_grid_with_stable_ids(tmp_path):
    cells = load_sweep(_write(tmp_path, TINY)).cells
    assert len(cells) == 8
    assert len({c.cell_id for c in cells}) == 8
    first = cells[0]
    assert first.params == {
        "noise_sigma": 0.1,
        "noise_model": "white",
        "fps": 30.0,
        "distance": 30.0,
        "shot": "LS",
        "motion": "chase",
        "track": "synthetic",
        "estimator": "paper",
        "q_estimator": "causal",
        "ground_truth": "geometric",
        "w": 1.5,
        "placement": "ulm",
        "p_threshold": 0.5,
        "tracker": None,
        "rule": "paper",
        "dynamics": "m210-z30",
    }
    # The id is a hash of the cell's canonical parameters: fixed across runs and machines
    # (if this changes, done cells of old sweeps are recomputed: bump RESULTS_VERSION then).
    assert first.cell_id == "a5d74fdc5454c76f"  # RESULTS_VERSION 4
    # Spelling and order do not matter; the q_t reading does not matter for a Kalman filter.
    other = """\
seed: 3
data: {clips_per_track: 1, duration_s: 4.0, synthetic: 2}
fixed: {motion: CHASE, track: synthetic}
grid:
  estimator: [kf-ca, paper]
  q_estimator: [causal, oracle]
  shot: [cu, ls]
  noise_sigma: [0.3, 0.1]
"""
    cells2 = load_sweep(_write(tmp_path, other, "other.yaml")).cells
    assert len(cells2) == 12  # kf-ca x {causal, oracle} is one cell
    assert {c.cell_id for c in cells} < {c.cell_id for c in cells2}


def test_random_samples_are_seeded_and_within_bounds(tmp_path):
    text = """\
seed: 5
random:
  samples: 20
  noise_sigma: {log_uniform: [0.05, 0.5]}
  w: {uniform: [1.2, 2.0]}
  estimator: {choice: [paper, kf-cv]}
grid: {shot: [LS, CU]}
"""
    a = load_sweep(_write(tmp_path, text)).cells
    b = load_sweep(_write(tmp_path, text, "again.yaml")).cells
    assert [c.cell_id for c in a] == [c.cell_id for c in b]
    assert len(a) == 40
    sig = np.array([c.params["noise_sigma"] for c in a])
    w = np.array([c.params["w"] for c in a])
    assert ((sig >= 0.05) & (sig <= 0.5)).all() and ((w >= 1.2) & (w <= 2.0)).all()
    assert {c.params["estimator"] for c in a} == {"paper", "kf-cv"}
    assert len(set(sig)) > 10
    c = load_sweep(_write(tmp_path, text.replace("seed: 5", "seed: 6"), "s6.yaml")).cells
    assert {x.params["noise_sigma"] for x in c} != set(sig)


def test_sweep_motion_at_the_protocol_distance_is_the_protocol_motion():
    for m in MotionType:
        assert sweep_motion(m, 30.0) == protocol_motion(m, 30.0)
    far = sweep_motion(MotionType.CHASE, 30.0, 60.0)
    assert np.linalg.norm(far.position(0.0)) == pytest.approx(60.0)


def test_a_cell_reproduces_run_evaluation(tmp_path):
    """The paper's estimator in a sweep cell gives run_evaluation's counts (same clips, same
    noise draws: common random numbers)."""
    text = """\
seed: 3
data: {synthetic: 2, duration_s: 4, clips_per_track: 1}
fixed: {track: synthetic, noise_sigma: 0.25}
grid: {motion: [chase, flyby], shot: [LS, CU]}
"""
    cells = load_sweep(_write(tmp_path, text)).cells
    config = EvaluationConfig(
        tracks=(),
        synthetic=2,
        duration_s=4.0,
        seed=3,
        noise_sigma=0.25,
        motions=(MotionType.CHASE, MotionType.FLYBY),
        shots=(ShotType.LS, ShotType.CU),
        sigma_sweep=(),
    )
    expected = run_evaluation(config).cells[("causal", "geometric")]
    for cell in cells:
        row = run_cell(cell)
        c = expected[(ShotType(cell.params["shot"]), MotionType(cell.params["motion"]))]
        assert (row["eq1_tp"], row["eq1_fp"], row["eq1_tn"], row["eq1_fn"]) == (
            c.tp,
            c.fp,
            c.tn,
            c.fn,
        )


def test_the_rule_and_the_dynamics_are_sweep_axes(tmp_path):
    """A cell with the tracker-aware rule (and the teleporting UAV) gives run_evaluation's
    counts with the same configuration: the sweeps judge through the one loop and rule."""
    from uavcine.loop.config import SimulationConfig

    text = """\
seed: 3
data: {synthetic: 2, duration_s: 4, clips_per_track: 1}
fixed: {track: synthetic, noise_sigma: 0.25, motion: chase, shot: CU, dynamics: teleport}
grid: {rule: [paper, tracker]}
"""
    cells = load_sweep(_write(tmp_path, text)).cells
    counts = []
    for cell in cells:
        config = EvaluationConfig(
            tracks=(),
            synthetic=2,
            duration_s=4.0,
            seed=3,
            noise_sigma=0.25,
            motions=(MotionType.CHASE,),
            shots=(ShotType.CU,),
            sigma_sweep=(),
            sim=SimulationConfig(rule=cell.params["rule"], dynamics="teleport"),
        )
        c = run_evaluation(config).cells[("causal", "geometric")][(ShotType.CU, MotionType.CHASE)]
        row = run_cell(cell)
        got = (row["eq1_tp"], row["eq1_fp"], row["eq1_tn"], row["eq1_fn"])
        assert got == (c.tp, c.fp, c.tn, c.fn)
        counts.append(got)
    assert counts[0] != counts[1]  # the rules differ


def test_cell_row_scores(tmp_path):
    cells = load_sweep(_write(tmp_path, TINY)).cells
    row = run_cell(
        next(c for c in cells if c.params["shot"] == "CU" and c.params["noise_sigma"] == 0.3)
    )
    assert row["frames"] == row["eq1_tp"] + row["eq1_fp"] + row["eq1_tn"] + row["eq1_fn"]
    assert row["failures"] == row["prob_tp"] + row["prob_fn"]
    assert 0 < row["failures"] < row["frames"]
    # The pooled histogram reproduces the exact AUC to the bin resolution: binning only turns
    # the order of pairs inside one bin into a tie (worth 1/2), so the error is at most half the
    # fraction of (positive, negative) pairs that share a bin.
    pos, neg = np.array(row["hist_prob_pos"])[::-1], np.array(row["hist_prob_neg"])[::-1]
    within = float((pos * neg).sum()) / (pos.sum() * neg.sum())
    assert abs(roc_auc_from_counts(pos, neg) - row["auc_prob"]) <= within / 2 + 1e-12
    assert sum(row["hist_ratio_pos"]) == row["failures"]


def test_tracker_ground_truth(tmp_path):
    """An OpenCV tracker (MedianFlow: the fastest) on rendered views as the ground truth."""
    text = """\
seed: 0
data: {synthetic: 1, duration_s: 2, clips_per_track: 1}
fixed: {track: synthetic, motion: chase, noise_sigma: 0.3, shot: LS, estimator: kf-cv}
grid: {tracker: [null, MedianFlow]}
"""
    geometric, tracked = load_sweep(_write(tmp_path, text)).cells
    assert tracked.params["tracker"] == "medianflow"
    a, b = run_cell(geometric), run_cell(tracked)
    assert a["frames"] == 58  # frames 3 .. 60 of a 2 s clip
    assert 0 < b["frames"] <= a["frames"]  # the tracker's judged frames
    assert b["frames"] == b["eq1_tp"] + b["eq1_fp"] + b["eq1_tn"] + b["eq1_fn"]
    assert b["failures"] != a["failures"]  # a different ground truth


def test_independent_noise_per_cell_is_deterministic(tmp_path):
    text = TINY.replace("seed: 3", "seed: 3\ncommon_random_numbers: false")
    a = load_sweep(_write(tmp_path, text)).cells
    assert len({c.noise_seed for c in a}) == len(a)
    assert [c.noise_seed for c in a] == [
        c.noise_seed for c in load_sweep(tmp_path / "sweep.yaml").cells
    ]
    crn = load_sweep(_write(tmp_path, TINY, "crn.yaml")).cells
    assert {c.noise_seed for c in crn} == {3}
    assert {c.cell_id for c in a}.isdisjoint({c.cell_id for c in crn})


# --- On the cluster ------------------------------------------------------------------------


def test_workers_are_pinned_to_one_thread(cluster):
    reports = cluster.run(thread_report)
    assert len(reports) == 2
    for report in reports.values():
        assert report["OMP_NUM_THREADS"] == "1"
        assert report["OPENBLAS_NUM_THREADS"] == "1"
        pools = report["threadpools"]
        assert any(pool["user_api"] == "blas" for pool in pools)  # numpy's, seen by threadpoolctl
        assert all(pool["num_threads"] == 1 for pool in pools)
    info = cluster.scheduler_info()
    assert all(w["nthreads"] == 1 for w in info["workers"].values())


def test_results_are_byte_identical_for_1_and_2_workers(tmp_path, reference):
    path, out2 = reference
    run = execute(load_sweep(path), tmp_path / "out1", "local", 1, processes=False)
    assert run.computed == 8
    one = (tmp_path / "out1" / "results.parquet").read_bytes()
    two = (out2 / "results.parquet").read_bytes()
    assert one == two
    import pyarrow.parquet as pq

    table = pq.read_table(out2 / "results.parquet")
    ids = table.column("cell_id").to_pylist()
    assert ids == sorted(ids) and len(ids) == 8
    assert {p.name for p in PARAMETERS} <= set(table.column_names)


def _refuse(cell: Cell) -> dict:
    raise AssertionError(f"cell {cell.cell_id} was recomputed")


def test_rerun_skips_done_cells(tmp_path, reference, cluster):
    path, out2 = reference
    out = tmp_path / "out"
    (out / "parts").mkdir(parents=True)
    for part in (out2 / "parts").iterdir():
        (out / "parts" / part.name).write_bytes(part.read_bytes())
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "parts").iterdir()}
    run = execute(load_sweep(path), out, cluster.scheduler.address, runner=_refuse)
    assert (run.skipped, run.computed, run.failed) == (8, 0, {})
    assert {p.name: p.stat().st_mtime_ns for p in (out / "parts").iterdir()} == stamps
    assert (out / "results.parquet").read_bytes() == (out2 / "results.parquet").read_bytes()
    # One part lost: exactly that cell is computed again, and the results are the same.
    victim = sorted(stamps)[3]
    (out / "parts" / victim).unlink()
    run = execute(load_sweep(path), out, cluster.scheduler.address)
    assert (run.skipped, run.computed) == (7, 1)
    assert (out / "results.parquet").read_bytes() == (out2 / "results.parquet").read_bytes()


def test_incomplete_parts_are_recomputed_not_reported_as_done(tmp_path, reference, cluster):
    path, out2 = reference
    out = tmp_path / "out"
    (out / "parts").mkdir(parents=True)
    for part in (out2 / "parts").iterdir():
        (out / "parts" / part.name).write_bytes(part.read_bytes())
    names = sorted(p.name for p in (out / "parts").iterdir())
    empty, truncated, swapped = (out / "parts" / n for n in names[:3])
    empty.write_bytes(b"")  # a full disk
    truncated.write_bytes(truncated.read_bytes()[:100])  # a copy cut short
    swapped.write_bytes((out / "parts" / names[3]).read_bytes())  # another cell's row
    ids = [n.removesuffix(".parquet") for n in names]
    assert done_cells(ids, out / "parts") == set(ids[3:])
    assert not empty.exists() and not truncated.exists() and not swapped.exists()
    empty.write_bytes(b"")
    run = execute(load_sweep(path), out, cluster.scheduler.address)
    assert (run.skipped, run.computed, run.failed) == (5, 3, {})
    assert (out / "results.parquet").read_bytes() == (out2 / "results.parquet").read_bytes()


def _crash_first_attempt(marker: str, victim: str, cell: Cell) -> dict:
    """Kill the worker process the first time it runs ``victim`` (a marker file remembers)."""
    if cell.cell_id == victim and not os.path.exists(marker):
        with open(marker, "w") as f:
            f.write(str(os.getpid()))
        os._exit(1)  # the worker process dies mid-task: no exception, no result
    return run_cell(cell)


def test_a_worker_killed_mid_sweep_loses_and_duplicates_nothing(tmp_path, reference, cluster):
    import functools

    path, out2 = reference
    sweep = load_sweep(path)
    victim = sweep.cells[2].cell_id
    marker = tmp_path / "crashed"
    pids_before = set(cluster.run(os.getpid).values())
    runner = functools.partial(_crash_first_attempt, str(marker), victim)
    run = execute(sweep, tmp_path / "out", cluster.scheduler.address, runner=runner)
    assert marker.exists()  # the worker did die
    assert int(marker.read_text()) in pids_before
    assert int(marker.read_text()) not in set(cluster.run(os.getpid).values())  # restarted
    assert (run.computed, run.failed) == (8, {})
    parts = sorted(p.name for p in (tmp_path / "out" / "parts").iterdir())
    assert parts == sorted(f"{c.cell_id}.parquet" for c in sweep.cells)  # no temp files left
    assert (tmp_path / "out" / "results.parquet").read_bytes() == (
        out2 / "results.parquet"
    ).read_bytes()


def _always_fail(cell: Cell) -> dict:
    raise RuntimeError(f"broken cell {cell.cell_id}")


def test_failing_cells_are_reported_and_the_rest_kept(tmp_path, cluster):
    path = _write(tmp_path, TINY)
    run = execute(
        load_sweep(path), tmp_path / "out", cluster.scheduler.address, runner=_always_fail
    )
    assert len(run.failed) == 8 and run.results is None
    assert next(iter(run.failed.values())).startswith("RuntimeError: broken cell")
    assert not (tmp_path / "out" / "results.parquet").exists()


# --- Report and command line -----------------------------------------------------------


def test_report_is_self_contained_and_deterministic(tmp_path, reference):
    from uavcine.report.sweep import load_rows, summarize, write_sweep_report

    _, out2 = reference
    results = out2 / "results.parquet"
    a = write_sweep_report(results, tmp_path / "a")
    b = write_sweep_report(results, tmp_path / "b")
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == [
        "index.html",
        "pr_curves.png",
        "scores_estimator.png",
        "scores_noise_sigma.png",
        "scores_shot.png",
        "summary.json",
    ]
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
    page = a.read_text(encoding="utf-8")
    assert "http://" not in page and "https://" not in page and "<script" not in page
    assert page.count("data:image/png;base64,") == 4
    summary = summarize(load_rows(results))
    assert summary["estimators"] == ["paper", "kf-ca"]
    assert summary["swept"] == ["noise_sigma", "shot", "estimator"]
    assert b.exists()
    # The pooled AUC of one cell is its exact AUC up to the pairs that share a bin (counted
    # as ties, 1/2 each): |AUC_binned - AUC| <= sum_b pos_b neg_b / (2 P N).
    rows = load_rows(results)
    mixed = [r for r in rows if r["failures"] and r["failures"] < r["frames"]]
    assert mixed
    for row in mixed:
        pos, neg = np.array(row["hist_prob_pos"])[::-1], np.array(row["hist_prob_neg"])[::-1]
        bound = float(pos @ neg) / (2 * pos.sum() * neg.sum())
        assert abs(roc_auc_from_counts(pos, neg) - row["auc_prob"]) <= bound + 1e-12
    assert roc_auc([0.0, 1.0], [0, 1]) == 1.0


def test_cli_command(tmp_path, cluster, capsys):
    from uavcine.cli.sweeps import register

    app = typer.Typer()

    @app.command()
    def other() -> None:  # a second command, so that typer keeps "sweep" as a subcommand
        """Unused."""

    register(app)
    path = _write(tmp_path, TINY)
    out = tmp_path / "cli-out"
    args = ["sweep", str(path), "--out", str(out), "--scheduler", cluster.scheduler.address]
    app(args=args, standalone_mode=False)
    assert (out / "results.parquet").is_file()
    assert (out / "report" / "index.html").is_file()
    err = capsys.readouterr().err
    assert "8 cells: 8 computed, 0 already done, 0 failed" in err
    with pytest.raises(SweepError, match=r"grid\.noise_sigma"):
        app(
            args=["sweep", str(_write(tmp_path, "grid: {noise_sigma: -1}", "bad.yaml"))],
            standalone_mode=False,
        )


def test_a_sweep_refuses_aim_visual_on_a_teleporting_uav(tmp_path: Path) -> None:
    from uavcine.experiments.sweep_spec import SweepError, load_sweep

    body = (
        "name: t\ndata: {synthetic: 1, duration_s: 4, clips_per_track: 1}\n"
        "loop: {aim: visual}\nfixed: {track: synthetic, dynamics: %s}\n"
        "grid: {shot: [CU], motion: [lts]}\n"
    )
    bad = tmp_path / "teleport.yaml"
    bad.write_text(body % "teleport", encoding="utf-8")
    with pytest.raises(SweepError, match=r"teleport.yaml: loop.aim: --aim visual needs a flying"):
        load_sweep(bad)
    good = tmp_path / "flying.yaml"
    good.write_text(body % "m210-z30", encoding="utf-8")
    assert len(load_sweep(good).cells) == 1

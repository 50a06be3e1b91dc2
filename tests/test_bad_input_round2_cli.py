"""Issue 19, part A: the CLI's options, numbers, output paths and Ctrl-C, through the real CLI.

Each case of the issue is its own test id. A refused input must give exit code 2, one line on
stderr naming the option (or file) and what is wrong with it, never ``internal error``, and
write nothing: every test runs in an empty working folder and checks that it stays empty.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from clirun import run_cli
from uavcine.model.camera import MAX_CROP_FACTOR, MAX_FPS
from uavcine.model.constraints import MAX_DEVIATION_M_S, MAX_PIXEL_SIZE_M, MAX_R_MAX_PX
from uavcine.model.shots import MAX_DISTANCE_M, MAX_TARGET_RADIUS_M
from uavcine.postflight.replay import MAX_OFFSET_S
from uavcine.util import io

ROOT = Path(__file__).resolve().parents[1]
SRT = ROOT / "src" / "uavcine" / "data" / "flightlogs" / "mavic_pro.SRT"
GPX = ROOT / "examples" / "replay-subject.gpx"
PLAN = ROOT / "examples" / "plan-synthetic.json"
SWEEP = ROOT / "examples" / "sweep-noise.yaml"
REPLAY = ["replay", str(SRT), "--target", str(GPX), "--camera", "mavic_pro", "--no-report"]
FMAX = ["fmax", "--position", "-30", "0", "10", "--deviation", "0.5", "1", "0.2"]
FMAX_REST = ["--r-max", "150", "--pixel-size", "3e-6"]
FOCAL = ["focal", "--shot", "CU"]
#: /proc takes no new file, even from root (the tests may run as root, where chmod protects
#: nothing).
UNWRITABLE = "/proc/uavcine-test.json"


@pytest.fixture
def here(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty working folder (the commands' default outputs land here)."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def refused(
    capsys: pytest.CaptureFixture[str], here: Path, args: list[str], *words: str, keep=()
) -> str:
    """Run the CLI, assert a clean refusal naming ``words``, and that nothing was written
    (besides the names in ``keep``, made by the test). Returns the line."""
    code, out, err = run_cli(capsys, *args)
    assert code == 2, (code, err)
    assert "internal error" not in err + out and "Traceback" not in err
    lines = [line for line in err.splitlines() if line.startswith("uavcine: ")]
    assert len(lines) == 1 and lines[0].startswith("uavcine: error: "), err
    for w in words:
        assert w in lines[0], lines[0]
    assert ".tmp" not in lines[0]  # never a temporary file's name
    assert _files(here) == sorted(keep)
    return lines[0]


# --- 5: --start-us beyond a .tlog's 64-bit time -------------------------------------------------


def test_05_start_us_overflow_is_refused(capsys, here):
    args = ["govern", "--synthetic", "1", "--duration", "5", "--start-us"]
    line = refused(
        capsys, here, [*args, "1180591620717411303424", "--mavlink", "g.tlog"], "--start-us"
    )
    assert "2^64" in line


# --- 6: numbers out of range, and a camera inside the subject ----------------------------------

OUT_OF_RANGE = {
    "focal-distance": ([*FOCAL, "--distance", "1e308", "--target-radius", "1"], "--distance"),
    "fmax-r-max": ([*FMAX, "--r-max", "1e308", "--pixel-size", "3e-6"], "--r-max"),
    "focal-inside-subject": (
        [*FOCAL, "--distance", "0.5", "--target-radius", "1"],
        "--distance must exceed --target-radius (the camera is inside the subject)",
    ),
    "check-plan-min-distance": (
        ["check-plan", str(PLAN), "--min-distance", "1e308"],
        f"--min-distance: must be in [0, {MAX_DISTANCE_M:g}]",
    ),
    "replay-crop-factor-0": (
        [*REPLAY, "--crop-factor", "0"],
        f"--crop-factor: must be in (0, {MAX_CROP_FACTOR:g}]: 0.0",
    ),
    "replay-crop-factor-nan": ([*REPLAY, "--crop-factor", "nan"], "--crop-factor: must be in"),
}


@pytest.mark.parametrize("case", sorted(OUT_OF_RANGE))
def test_06_numbers_out_of_range_are_refused(capsys, here, case):
    args, words = OUT_OF_RANGE[case]
    refused(capsys, here, args, words)


def test_06_the_library_refuses_a_camera_inside_the_subject_for_eq14_too():
    from uavcine.model.shots import focal_length_for_coverage

    with pytest.raises(ValueError, match="inside the subject"):
        focal_length_for_coverage(0.85, 0.5, 1.0)  # exact=False: Eq (14)
    assert float(focal_length_for_coverage(0.85, 1.5, 1.0)) > 0  # just outside: a number


# --- 7: a scheduler that does not answer ---------------------------------------------------------


def test_07_sweep_to_a_dead_scheduler_fails_soon_and_leaves_nothing(capsys, here, monkeypatch):
    import time

    from uavcine.experiments import sweep_run

    assert sweep_run.CONNECT_TIMEOUT_S == 5.0  # what a user waits
    # The test waits a shorter timeout through the same constant (the line names it: it is
    # the one the connection used), not 5 s of a test worker asleep.
    monkeypatch.setattr(sweep_run, "CONNECT_TIMEOUT_S", 0.5)
    t0 = time.perf_counter()
    args = ["sweep", str(SWEEP), "--scheduler", "tcp://127.0.0.1:1", "--out", "s"]
    refused(capsys, here, args, "--scheduler tcp://127.0.0.1:1", "no Dask scheduler answered",
            "within 0.5 s")  # fmt: skip
    # Not 32 s: the connection gives up after CONNECT_TIMEOUT_S (a generous margin for the
    # import of dask on a loaded machine).
    assert time.perf_counter() - t0 < 0.5 + 25


# --- 10: --govern-shot without --govern -------------------------------------------------------


def test_10_govern_shot_without_govern_is_refused(capsys, here):
    refused(capsys, here, [*REPLAY, "--govern-shot", "CU"], "--govern-shot needs --govern")


# --- 11: output paths that cannot be written, checked before the work -------------------------

OUTPUTS = {
    "replay-json-folder": ([*REPLAY, "--json", "d"], "--json d: is a folder"),
    "replay-mavlink-unwritable": (
        [*REPLAY, "--govern", "smooth", "--mavlink", "/proc/x.tlog"],
        "--mavlink /proc/x.tlog: /proc is not writable",
    ),
    "check-plan-json-folder": (["check-plan", str(PLAN), "--json", "d"], "--json d: is a folder"),
    "check-plan-json-unwritable": (
        ["check-plan", str(PLAN), "--json", UNWRITABLE],
        f"--json {UNWRITABLE}: /proc is not writable",
    ),
    "govern-json-folder": (
        ["govern", "--synthetic", "1", "--duration", "5", "--json", "d"],
        "--json d: is a folder",
    ),
    "govern-mavlink-unwritable": (
        ["govern", "--synthetic", "1", "--duration", "5", "--mavlink", "/proc/g.tlog"],
        "--mavlink /proc/g.tlog: /proc is not writable",
    ),
    "evaluate-report-file": (["evaluate", "--report", "f"], "--report f: exists and is not"),
}


@pytest.mark.parametrize("case", sorted(OUTPUTS))
def test_11_unwritable_outputs_are_refused_before_the_work(capsys, here, monkeypatch, case):
    # The CLI modules bind these names when first imported: import them before patching, and
    # patch them there too, or a module first imported under the patch keeps `no_work` for
    # the rest of the session (later tests in this worker then fail).
    import uavcine.cli.evaluate
    import uavcine.cli.plans
    import uavcine.cli.replay
    import uavcine.experiments.governor_runs
    import uavcine.preflight.plan_check
    from uavcine.experiments import evaluation

    def no_work(*args, **kwargs):
        raise AssertionError("the work ran before the output paths were checked")

    monkeypatch.setattr(uavcine.cli.replay, "run_replay", no_work)
    monkeypatch.setattr(uavcine.cli.plans, "check_plan", no_work)
    monkeypatch.setattr(uavcine.preflight.plan_check, "check_plan", no_work)
    monkeypatch.setattr(uavcine.experiments.governor_runs, "run_scenarios", no_work)
    monkeypatch.setattr(uavcine.cli.evaluate, "run_evaluation", no_work)
    monkeypatch.setattr(evaluation, "run_evaluation", no_work)
    (here / "d").mkdir()
    (here / "f").write_text("mine", encoding="utf-8")
    args, words = OUTPUTS[case]
    refused(capsys, here, args, words, keep=("d", "f"))
    assert (here / "f").read_text(encoding="utf-8") == "mine"


def test_11_a_failing_last_rename_leaves_nothing_of_the_run(capsys, here, monkeypatch):
    """check-plan writes the timeline, summary.json and --json: the --json rename fails, so
    the others are taken back (and a file they replaced is put back)."""
    (here / "o").mkdir()
    (here / "o" / "summary.json").write_text("old", encoding="utf-8")
    real = os.replace

    def replace(src, dst):
        if Path(dst).name == "result.json":
            raise PermissionError(13, "Permission denied")
        return real(src, dst)

    monkeypatch.setattr(io.os, "replace", replace)
    args = ["check-plan", str(PLAN), "--out", "o", "--no-report", "--json", "result.json"]
    line = refused(capsys, here, args, "result.json: cannot write", keep=("o", "o/summary.json"))
    assert "Permission denied" in line
    assert (here / "o" / "summary.json").read_text(encoding="utf-8") == "old"


# --- 12: calibrate and validate-rules check their outputs before the work ----------------------

LATE = {
    "calibrate-missing-doc": (
        ["calibrate", "--compare-only", "--write-docs", "--doc", "missing.md"],
        "--doc missing.md: no such file",
    ),
    "calibrate-models-unwritable": (
        ["calibrate", "--write-models", "--models", "/proc/x.json"],
        "--models /proc/x.json: /proc is not writable",
    ),
    "validate-rules-cache-file": (
        ["validate-rules", "--cache", "f"],
        "--cache f: exists and is not a folder",
    ),
}


@pytest.mark.parametrize("case", sorted(LATE))
def test_12_outputs_are_checked_before_the_work(capsys, here, monkeypatch, case):
    from uavcine.experiments import calibration, rule_validation

    def no_work(*args, **kwargs):
        raise AssertionError("the work ran before the output paths were checked")

    monkeypatch.setattr(calibration, "calibrate", no_work)
    monkeypatch.setattr(calibration, "compare_w", no_work)
    monkeypatch.setattr(rule_validation, "synthetic_clips", no_work)
    (here / "f").write_text("mine", encoding="utf-8")
    args, words = LATE[case]
    refused(capsys, here, args, words, keep=("f",))


# --- 14: messages name the option --------------------------------------------------------------

NAMED = {
    "fmax-deviation-nan": (
        ["fmax", "--position", "-30", "0", "10", "--deviation", "nan", "1", "0", *FMAX_REST],
        f"--deviation: must be in [-{MAX_DEVIATION_M_S:g}, {MAX_DEVIATION_M_S:g}]: nan",
    ),
    "focal-target-radius": (
        [*FOCAL, "--distance", "30", "--target-radius", "1e308"],
        f"--target-radius: must be in (0, {MAX_TARGET_RADIUS_M:g}]: 1e+308",
    ),
    "fmax-deviation-huge": (
        ["fmax", "--position", "-30", "0", "10", "--deviation", "1e308", "1", "0", *FMAX_REST],
        "--deviation: must be in",
    ),
    "fmax-pixel-size": (
        [*FMAX, "--r-max", "150", "--pixel-size", "1e308"],
        f"--pixel-size: must be in (0, {MAX_PIXEL_SIZE_M:g}]: 1e+308",
    ),
    "fmax-fps": ([*FMAX, *FMAX_REST, "--fps", "1e308"], f"--fps: must be in (0, {MAX_FPS:g}]"),
    "fmax-r-max": ([*FMAX, "--r-max", "-1", "--pixel-size", "3e-6"], f"(0, {MAX_R_MAX_PX:g}]"),
    "fmax-camera-on-target": (
        ["fmax", "--position", "0", "0", "0", "--deviation", "1", "0", "0", *FMAX_REST],
        "--position must be non-zero",
    ),
    "focal-tiny-radius": (
        [*FOCAL, "--distance", "30", "--target-radius", "1e-320"],
        "--target-radius: too close to 0: f_s overflows",
    ),
    "shot-coverage": (["shot", "--coverage", "0"], "--coverage: must be in (0, 1]: 0.0"),
    "focal-coverage": (
        ["focal", "--coverage", "-1", "--distance", "30", "--target-radius", "1"],
        "--coverage: must be in (0, 1]: -1.0",
    ),
}


@pytest.mark.parametrize("case", sorted(NAMED))
def test_14_messages_name_the_option(capsys, here, case):
    args, words = NAMED[case]
    line = refused(capsys, here, args, words)
    assert "'q'" not in line and "'coverage'" not in line and "overflows for these" not in line


# --- 18: --offset 1e308 ------------------------------------------------------------------------


def test_18_offset_is_named(capsys, here):
    refused(
        capsys, here, [*REPLAY, "--offset", "1e308"], f"--offset: must be in [-{MAX_OFFSET_S:g}"
    )


# --- 19: sweep --out FILE ----------------------------------------------------------------------


def test_19_sweep_out_a_file_is_refused_before_the_cluster(capsys, here):
    (here / "f").write_text("mine", encoding="utf-8")
    code, _, err = run_cli(capsys, "sweep", str(SWEEP), "--out", "f")
    assert code == 2 and "internal error" not in err
    assert err == "uavcine: error: --out f: exists and is not a folder\n"  # no "starting ..."
    assert _files(here) == ["f"] and (here / "f").read_text(encoding="utf-8") == "mine"


# --- 21: Ctrl-C --------------------------------------------------------------------------------


def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt


INTERRUPTS = {
    # Inside check-plan's writing, after the files were staged: none of them is kept.
    "check-plan": (["check-plan", str(PLAN), "--out", "o", "--no-report"], "print_check"),
    "replay": ([*REPLAY, "--out", "o"], "run_replay"),
    "govern": (["govern", "--synthetic", "1", "--duration", "5"], "run_scenarios"),
}


@pytest.mark.parametrize("case", sorted(INTERRUPTS))
def test_21_ctrl_c_says_interrupted_and_what_was_kept(capsys, here, monkeypatch, case):
    import uavcine.cli.plans
    import uavcine.cli.replay
    import uavcine.experiments.governor_runs

    args, where = INTERRUPTS[case]
    module = {
        "check-plan": uavcine.cli.plans,
        "replay": uavcine.cli.replay,
        "govern": uavcine.experiments.governor_runs,
    }[case]
    monkeypatch.setattr(module, where, _interrupt)
    code, _, err = run_cli(capsys, *args)
    assert code == 130
    assert err.splitlines()[-1] == "uavcine: interrupted: nothing was written"
    assert "internal error" not in err
    assert [f for f in _files(here) if f != "o"] == []  # no file, no temporary file


def test_21_sweep_ctrl_c_names_the_files_kept_and_how_to_resume(capsys, here, monkeypatch):
    from uavcine.experiments import sweep_run

    def some_then_interrupt(spec, out_dir, *args, **kwargs):
        io.write_json(Path(out_dir) / "parts" / "cell-1.json", {"done": 1})
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_run, "execute", some_then_interrupt)
    code, _, err = run_cli(capsys, "sweep", str(SWEEP), "--out", "s")
    assert code == 130
    last = err.splitlines()[-1]
    assert last == (
        f"uavcine: interrupted: kept the files written before: {Path('s/parts/cell-1.json')}; "
        f"the cells done are kept in {Path('s/parts')}: run the sweep again to resume"
    )
    assert json.loads((here / "s" / "parts" / "cell-1.json").read_text()) == {"done": 1}


def test_21_deferred_renames_drop_every_file_on_an_error(tmp_path):
    """The helper under items 11 and 21: all of a block's files, or none."""
    (tmp_path / "b.txt").write_text("old", encoding="utf-8")
    with pytest.raises(KeyboardInterrupt), io.deferred_renames():
        io.write_text(tmp_path / "a.txt", "a")
        io.write_text(tmp_path / "b.txt", "b")
        assert not (tmp_path / "a.txt").exists()  # not yet: at the end of the block
        raise KeyboardInterrupt
    assert _files(tmp_path) == ["b.txt"]
    assert (tmp_path / "b.txt").read_text(encoding="utf-8") == "old"
    with io.deferred_renames():
        io.write_text(tmp_path / "new" / "a.txt", "a")
        io.write_text(tmp_path / "b.txt", "b")
    assert _files(tmp_path) == ["b.txt", "new", "new/a.txt"]
    assert (tmp_path / "b.txt").read_text(encoding="utf-8") == "b"


def test_21_sweep_ctrl_c_while_the_cluster_starts_stops_it_without_a_traceback(capsys, monkeypatch):
    """Ctrl-C inside LocalCluster's constructor left a half-started cluster that distributed's
    exit hook failed to close (``AssertionError: Status.init`` after our message): it is held
    until the cluster exists, said at once, and the cluster is closed."""
    import signal

    from uavcine.experiments import sweep_run

    closed = []

    class Starting:
        def __init__(self, **kwargs):
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C while the workers start
            closed.append(False)

        def close(self, timeout=None):
            closed[-1] = True

    def no_client(cluster):
        raise AssertionError("a client was made after Ctrl-C")

    monkeypatch.setattr(sweep_run, "LocalCluster", Starting)
    monkeypatch.setattr(sweep_run, "Client", no_client)
    with pytest.raises(KeyboardInterrupt), sweep_run.dask_client("local", 1, processes=False):
        raise AssertionError("the sweep went on after Ctrl-C")
    assert closed == [True]
    assert capsys.readouterr().err == f"{sweep_run.STOPPING}\n"  # once, at once
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # given back


def test_21_sweep_ctrl_c_before_any_cell_names_no_parts(capsys, here, monkeypatch):
    from uavcine.experiments import sweep_run

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_run, "execute", interrupt)
    code, _, err = run_cli(capsys, "sweep", str(SWEEP), "--out", "s")
    assert code == 130
    assert err.splitlines()[-1] == "uavcine: interrupted: nothing was written"
    assert _files(here) == []

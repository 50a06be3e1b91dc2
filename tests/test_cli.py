"""The command line: numbers checked against the library, one-line errors with exit code 2."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import uavcine
from clirun import run_cli as run
from uavcine import closed_form_fmax, focal_length_for_coverage, max_focal_length

EXE = Path(sys.executable).with_name("uavcine")
FMAX = ["fmax", "--position", "-30", "0", "10", "--deviation", "0.5", "1", "0.2"]
FMAX += ["--r-max", "150", "--pixel-size", "2.9e-6", "--pixel-size", "3.1e-6", "--fps", "25"]


def test_fmax_json_matches_the_library(capsys):
    code, out, err = run(capsys, *FMAX, "--json", "-")
    assert (code, err) == (0, "")
    payload = json.loads(out)
    expected = max_focal_length(
        [-30.0, 0, 10], [0.5, 1, 0.2], fps=25, r_max=150, pixel_size=(2.9e-6, 3.1e-6)
    )
    assert payload == {"f_max_m": pytest.approx(float(expected), rel=1e-15), "motion": "general"}


def test_fmax_text_is_in_millimetres(capsys):
    code, out, _ = run(
        capsys,
        "fmax",
        "--position",
        "-30",
        "0",
        "0",
        "--deviation",
        "0",
        "1",
        "0",
        "--r-max",
        "100",
        "--pixel-size",
        "2.9e-6",
    )
    # 100 px * 2.9 um * 30 m / (1/30 m) = 261 mm (the max_focal_length docstring example)
    assert (code, out) == (0, "f_max = 261.0000 mm\n")


def test_fmax_closed_form_by_motion(capsys):
    args = ["fmax", "--position", "-28", "0", "10", "--deviation", "1", "-0.5", "0.4"]
    args += ["--r-max", "200", "--pixel-size", "3e-6", "--motion", "chase", "--json", "-"]
    code, out, _ = run(capsys, *args)
    assert code == 0
    expected = closed_form_fmax(
        "chase", [-28.0, 0, 10], [1, -0.5, 0.4], fps=30, r_max=200, pixel_size=3e-6
    )
    assert json.loads(out) == {"f_max_m": pytest.approx(float(expected)), "motion": "chase"}


def test_fmax_unbounded_is_null_in_json(capsys):
    args = ["fmax", "--position", "-30", "0", "0", "--deviation", "0", "0", "0"]
    code, out, _ = run(capsys, *args, "--r-max", "100", "--pixel-size", "3e-6", "--json", "-")
    assert code == 0 and json.loads(out)["f_max_m"] is None
    code, out, _ = run(capsys, *args, "--r-max", "100", "--pixel-size", "3e-6")
    assert out.startswith("f_max = inf")


@pytest.mark.parametrize(
    ("coverage", "shot"), [("0.04", "ELS"), ("0.2", "LS"), ("0.7499", "MCU"), ("0.75", "CU")]
)
def test_shot(capsys, coverage, shot):
    code, out, _ = run(capsys, "shot", "--coverage", coverage, "--json", "-")
    assert code == 0
    assert json.loads(out) == {"shot": shot, "coverage": float(coverage)}
    assert run(capsys, "shot", "--coverage", coverage)[1] == shot + "\n"


@pytest.mark.parametrize("exact", [False, True])
def test_focal_by_shot_and_by_coverage(capsys, exact):
    flag = ["--exact"] if exact else []
    code, out, _ = run(
        capsys,
        "focal",
        "--distance",
        "30",
        "--target-radius",
        "1",
        "--shot",
        "CU",
        "--json",
        "-",
        *flag,
    )
    assert code == 0
    payload = json.loads(out)
    expected = float(focal_length_for_coverage(0.85, 30.0, 1.0, exact=exact))
    assert payload == {
        "focal_m": pytest.approx(expected, rel=1e-15),
        "coverage": 0.85,
        "exact": exact,
    }
    assert payload["focal_m"] == pytest.approx(0.039933, rel=1e-3)  # 39.93 mm: camera.py
    code, out, _ = run(
        capsys, "focal", "--distance", "12.5", "--target-radius", "0.6", "--coverage", "0.3", *flag
    )
    f = float(focal_length_for_coverage(0.3, 12.5, 0.6, exact=exact))
    assert (code, out) == (0, f"f_s = {f * 1e3:.4f} mm\n")


BAD = {
    "bad number": [*FMAX[:9], "--r-max", "abc", "--pixel-size", "3e-6"],
    "bad position": [
        "fmax",
        "--position",
        "1",
        "x",
        "3",
        "--deviation",
        "0",
        "1",
        "0",
        "--r-max",
        "100",
        "--pixel-size",
        "3e-6",
    ],
    "missing option": [*FMAX[:9], "--pixel-size", "3e-6"],
    "unknown motion": [*FMAX, "--motion", "spiral"],
    "chase off-axis": [
        "fmax",
        "--position",
        "-30",
        "2",
        "10",
        "--deviation",
        "0",
        "1",
        "0",
        "--r-max",
        "100",
        "--pixel-size",
        "3e-6",
        "--motion",
        "chase",
    ],
    "zero distance": [
        "fmax",
        "--position",
        "0",
        "0",
        "0",
        "--deviation",
        "0",
        "1",
        "0",
        "--r-max",
        "100",
        "--pixel-size",
        "3e-6",
    ],
    "negative r_max": [*FMAX[:9], "--r-max=-5", "--pixel-size", "3e-6"],
    "three pixel sizes": [*FMAX, "--pixel-size", "1e-6"],
    "nan fps": [*FMAX, "--fps", "nan"],
    "unknown shot": ["focal", "--distance", "30", "--target-radius", "1", "--shot", "XCU"],
    "both shot and coverage": [
        "focal",
        "--distance",
        "30",
        "--target-radius",
        "1",
        "--shot",
        "CU",
        "--coverage",
        "0.5",
    ],
    "neither shot nor coverage": ["focal", "--distance", "30", "--target-radius", "1"],
    "inside the sphere": [
        "focal",
        "--distance",
        "0.5",
        "--target-radius",
        "1",
        "--coverage",
        "0.5",
        "--exact",
    ],
    "zero coverage": ["shot", "--coverage", "0"],
    "unknown option": ["shot", "--coverage", "0.3", "--colour"],
    "unknown command": ["bogus"],
}
MESSAGES = {
    "bad number": "'--r-max'",
    "missing option": "Missing option '--r-max'",
    "unknown motion": "unknown motion type 'spiral'",
    "chase off-axis": "not a chase position",
    "zero distance": "--position must be non-zero",
    "negative r_max": "--r-max: must be in (0, 100000]: -5.0",
    "three pixel sizes": "--pixel-size takes one or two values",
    "nan fps": "--fps: must be in (0, 1000]: nan",
    "unknown shot": "unknown shot type 'XCU'",
    "both shot and coverage": "exactly one of --shot and --coverage",
    "neither shot nor coverage": "exactly one of --shot and --coverage",
    "inside the sphere": "--distance must exceed --target-radius",
    "zero coverage": "--coverage: must be in (0, 1]: 0.0",
    "unknown option": "No such option: --colour (see 'uavcine shot --help')",
    "unknown command": "No such command 'bogus'. (see 'uavcine --help')",
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_one_line_and_exit_code_2(capsys, case):
    code, out, err = run(capsys, *BAD[case])
    assert code == 2
    assert out == ""
    assert err.startswith("uavcine: error: ") and err.endswith("\n")
    assert err.count("\n") == 1, err
    assert "Traceback" not in err
    assert MESSAGES.get(case, "") in err


def test_installed_script():
    # Two runs of the console script, started together (each pays the import of the package).
    ok = [*FMAX, "--json", "-"]
    bad = ["fmax", "--position", "0", "0", "0", "--deviation", "0", "1", "0", "--r-max", "1"]
    bad += ["--pixel-size", "3e-6"]
    procs = [
        subprocess.Popen(
            [str(EXE), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for args in (ok, bad)
    ]
    (out_ok, err_ok), (out_bad, err_bad) = (p.communicate(timeout=120) for p in procs)
    assert procs[0].returncode == 0, err_ok
    expected = uavcine.max_focal_length(
        [-30.0, 0, 10], [0.5, 1, 0.2], fps=25, r_max=150, pixel_size=(2.9e-6, 3.1e-6)
    )
    assert json.loads(out_ok)["f_max_m"] == pytest.approx(float(expected), rel=1e-15)
    assert procs[1].returncode == 2
    assert out_bad == ""
    assert (
        err_bad
        == "uavcine: error: --position must be non-zero: the camera is on the target (|x| = 0)\n"
    )


def test_python_m_uavcine_is_the_entry_point() -> None:
    """``python -m uavcine`` in a fresh interpreter: a user error is one line and exit code 2."""
    r = subprocess.run(
        [sys.executable, "-m", "uavcine", "shot", "--coverage", "0"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert (r.returncode, r.stdout) == (2, "")
    assert r.stderr == "uavcine: error: --coverage: must be in (0, 1]: 0.0\n"


# --- structure, start-up and unexpected errors --------------------------------------------------


def test_help_lists_every_command_without_loading_them(capsys):
    from uavcine.cli.app import LAZY_COMMANDS

    code, out, err = run(capsys, "--help")
    assert (code, err) == (0, "")
    lines = out.split("Commands:")[1].splitlines()
    # A command's line starts at the indent; its summary may wrap onto deeper-indented lines.
    listed = [line.split()[0] for line in lines if line.startswith("  ") and line[2] != " "]
    assert listed == ["fmax", "shot", "focal", *LAZY_COMMANDS]
    assert "--debug" in out


@pytest.mark.parametrize(
    "name",
    ["evaluate", "check-plan", "plan-schema", "sweep", "replay", "calibrate", "examples"],
)
def test_lazy_commands_help_is_their_docstring(capsys, name):
    import importlib
    import inspect

    import typer

    from uavcine.cli.app import LAZY_COMMANDS

    lazy = LAZY_COMMANDS[name]
    sub = typer.Typer()
    importlib.import_module(lazy.module).register(sub)
    (info,) = [c for c in sub.registered_commands if (c.name or c.callback.__name__) == name]
    assert (inspect.getdoc(info.callback) or "").splitlines()[0] == lazy.help
    code, out, _ = run(capsys, name, "--help")
    assert code == 0 and f"Usage: uavcine {name} [OPTIONS]" in out


def test_small_commands_start_without_the_heavy_stack():
    """A fresh interpreter: ``--help`` and the geometry commands import neither pydantic nor
    scipy nor the lazily registered command modules (the start-up budget is 0.3 s)."""
    code = (
        "import sys\n"
        "from uavcine.cli.app import main\n"
        "for args in (['--help'], ['shot', '--coverage', '0.3'], ['focal', '--distance', '30',"
        " '--target-radius', '1', '--shot', 'CU'], ['fmax', '--position', '-30', '0', '10',"
        " '--deviation', '0', '1', '0', '--r-max', '100', '--pixel-size', '3e-6', '3e-6'],"
        " ['shot', '--help'], ['-h'], ['--version'],"
        " ['shot', '--coverage', '0.3', '--json', '-']):\n"
        "    try:\n"
        "        main(args)\n"
        "    except SystemExit as exc:\n"
        "        assert not exc.code, exc.code\n"
        "heavy = ('pydantic', 'scipy', 'matplotlib', 'cv2', 'rich', 'yaml', 'uavcine.loop',"
        " 'uavcine.cli.evaluate', 'uavcine.cli.plans', 'uavcine.cli.sweeps')\n"
        "print(sorted(m for m in sys.modules if m.startswith(heavy)))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]"
    assert "f_max = " in r.stdout and "f_s = " in r.stdout and "\nLS\n" in r.stdout


def test_an_unexpected_error_exits_3_with_one_line(capsys, monkeypatch):
    import uavcine.cli.geometry

    def broken(coverage: float) -> object:
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(uavcine.cli.geometry, "shot_type_for_coverage", broken)
    code, out, err = run(capsys, "shot", "--coverage", "0.3")
    assert (code, out) == (3, "")
    assert err == (
        "uavcine: internal error: ZeroDivisionError: a bug (run with --debug for the traceback)\n"
    )
    code, _, err = run(capsys, "--debug", "shot", "--coverage", "0.3")
    assert code == 3
    assert err.startswith("Traceback (most recent call last):")
    assert 'raise ZeroDivisionError("a bug")' in err
    assert err.endswith("uavcine: internal error: ZeroDivisionError: a bug\n")
    # --debug also shows where a user error came from, and the one line still ends the output.
    monkeypatch.undo()
    code, _, err = run(capsys, "--debug", "shot", "--coverage", "0")
    assert code == 2
    assert err.startswith("Traceback") and err.endswith("--coverage: must be in (0, 1]: 0.0\n")
    assert run(capsys, "shot", "--coverage", "0")[2].count("\n") == 1  # no --debug: one line


def test_overflow_is_not_a_user_error_but_never_exit_1(capsys, monkeypatch):
    import uavcine.cli.geometry

    def overflow(coverage: float) -> object:
        raise OverflowError("cannot convert float infinity to integer")

    monkeypatch.setattr(uavcine.cli.geometry, "shot_type_for_coverage", overflow)
    code, _, err = run(capsys, "shot", "--coverage", "0.3")
    assert code == 3 and err.startswith("uavcine: internal error: OverflowError: ")


# --- shipped examples ----------------------------------------------------------------------------


def test_examples_are_listed_and_copied_from_the_package(capsys, tmp_path):
    from uavcine.cli.examples import shipped_examples

    repo_examples = Path(__file__).resolve().parents[1] / "examples"
    names = sorted(p.name for p in repo_examples.iterdir())
    assert [f.name for f in shipped_examples()] == names  # the repo's folder is the package's
    assert "plan-ride.yaml" in names and "sweep-noise.yaml" in names
    code, out, _ = run(capsys, "examples")
    assert (code, out.split()) == (0, names)
    code, _, err = run(capsys, "examples", str(tmp_path / "ex"))
    assert (code, err) == (0, f"wrote {len(names)} examples to {tmp_path / 'ex'}\n")
    for name in names:
        assert (tmp_path / "ex" / name).read_bytes() == (repo_examples / name).read_bytes()
    (tmp_path / "ex" / "plan-ride.yaml").write_text("mine")
    code, _, err = run(capsys, "examples", str(tmp_path / "ex"))
    assert code == 2
    assert err.startswith(f"uavcine: error: {tmp_path / 'ex'}: would replace ")
    assert (tmp_path / "ex" / "plan-ride.yaml").read_text() == "mine"  # nothing written
    code, _, _ = run(capsys, "examples", str(tmp_path / "ex"), "--force")
    assert code == 0
    assert (tmp_path / "ex" / "plan-ride.yaml").read_bytes() == (
        repo_examples / "plan-ride.yaml"
    ).read_bytes()


# --- conventions: --version, -h, completion, --json, metavars, ranges ---------------------------

ALL_COMMANDS = ["fmax", "shot", "focal", "evaluate", "check-plan", "plan-schema", "sweep"]
ALL_COMMANDS += ["calibrate", "examples"]


def test_version_and_short_help(capsys):
    code, out, err = run(capsys, "--version")
    assert (code, out, err) == (0, f"uavcine {uavcine.__version__}\n", "")
    _, long_help, _ = run(capsys, "--help")
    code, out, _ = run(capsys, "-h")
    assert (code, out) == (0, long_help)
    for name in ("shot", "check-plan"):  # a geometry command and a lazy one
        _, long_help, _ = run(capsys, name, "--help")
        code, out, _ = run(capsys, name, "-h")
        assert (code, out) == (0, long_help)
        assert "-h, --help" in out


def test_python_m_uavcine_help_and_version():
    for args, expect in ((["--help"], "Usage: uavcine"), (["--version"], "uavcine 0.")):
        r = subprocess.run(
            [sys.executable, "-m", "uavcine", *args], capture_output=True, text=True, check=False
        )
        assert (r.returncode, r.stderr) == (0, "")
        assert r.stdout.startswith(expect)


def test_completion_is_enabled(capsys, monkeypatch):
    import os

    from uavcine.cli import main

    env = {**os.environ, "SHELL": "/bin/bash"}
    r = subprocess.run(
        [str(EXE), "--show-completion"], capture_output=True, text=True, check=False, env=env
    )
    assert r.returncode == 0 and "_UAVCINE_COMPLETE=complete_bash" in r.stdout
    # The script's entry point answers the completion protocol: in this process (the script
    # runs uavcine.cli:main, as here; a second process would only repeat its start-up).
    completion = {"SHELL": "/bin/bash", "COMP_WORDS": "uavcine check-plan --me", "COMP_CWORD": "2"}
    for name, value in {**completion, "_UAVCINE_COMPLETE": "complete_bash"}.items():
        monkeypatch.setenv(name, value)
    with pytest.raises(SystemExit) as exit_:
        main([])
    assert (exit_.value.code, capsys.readouterr().out.split()) == (0, ["--merge-gap"])


@pytest.mark.parametrize("name", ALL_COMMANDS)
def test_help_has_readable_metavars_and_one_json_meaning(capsys, name):
    from uavcine.cli.common import JSON_HELP

    code, out, _ = run(capsys, name, "--help")
    assert code == 0
    assert not re.search(r"<(\w+|\w+\[\w+\]|\w+(,\w+)+)>", out)  # <list[float]>, <int>, ...
    text = " ".join(out.split())
    if name not in ("plan-schema", "examples"):  # the schema is JSON; examples print no result
        assert "--json PATH" in text
        assert JSON_HELP in text


def test_json_dash_is_stdout_and_a_path_a_file(capsys, tmp_path):
    code, out, err = run(capsys, "shot", "--coverage", "0.7", "--json", "-")
    assert (code, err) == (0, "")
    assert json.loads(out) == {"coverage": 0.7, "shot": "MCU"}
    assert not Path("-").exists()
    path = tmp_path / "shot.json"
    code, out, err = run(capsys, "shot", "--coverage", "0.7", "--json", str(path))
    assert (code, out, err) == (0, "MCU\n", f"wrote {path}\n")
    assert json.loads(path.read_text()) == {"coverage": 0.7, "shot": "MCU"}


@pytest.mark.parametrize(
    "args",
    [
        ["shot", "--coverage", "1.7"],
        ["focal", "--coverage", "2", "--distance", "30", "--target-radius", "1"],
    ],
)
def test_coverage_outside_its_range_is_refused(capsys, args):
    code, out, err = run(capsys, *args)
    assert (code, out) == (2, "")
    assert err == f"uavcine: error: --coverage: must be in (0, 1]: {float(args[2])}\n"


def test_no_infinity_in_json(capsys):
    args = ["focal", "--distance", "30", "--target-radius", "1e-320", "--shot", "CU", "--exact"]
    code, out, err = run(capsys, *args, "--json", "-")
    assert (code, out) == (2, "")
    assert err == "uavcine: error: --target-radius: too close to 0: f_s overflows\n"
    fmax = ["fmax", "--position", "-30", "0", "0", "--deviation", "0", "0", "0"]
    code, out, _ = run(capsys, *fmax, "--r-max", "100", "--pixel-size", "3e-6", "--json", "-")
    assert code == 0 and "Infinity" not in out
    assert json.loads(out) == {
        "f_max_m": None,
        "motion": "general",
        "note": "unbounded: the target does not move in the image",
    }


def test_check_plan_tables_are_whole_in_a_pipe_and_json_goes_to_stdout(capsys, tmp_path):
    plan = Path(__file__).resolve().parents[1] / "examples" / "plan-ride.yaml"
    # The paper's reading, through the CLI's overrides of the plan's estimator section.
    paper = ("--rule", "paper", "--tracker", "paper", "--q-estimator", "causal")
    code, out, _ = run(capsys, "check-plan", str(plan), "--out", str(tmp_path / "a"), *paper)
    assert code == 1
    assert "(rule paper, tracker paper, estimator causal)" in out
    assert "…" not in out  # rich cuts cells to 80 columns when stdout is not a terminal
    assert "30.37-30.60" in out and "(5.0 to 96.9 m, never under the 5 m safe distance)" in out
    code, out, err = run(
        capsys, "check-plan", str(plan), "--out", str(tmp_path / "b"), "--json", "-"
    )
    assert code == 1
    assert json.loads(out) == json.loads((tmp_path / "b" / "summary.json").read_text())
    assert "Infeasible intervals" in err  # the tables, out of the JSON's way


def test_evaluate_json_dash_is_the_file_on_stdout(capsys, tmp_path):
    from uavcine.sources.readers import data_path

    bolt = data_path("elemnt-bolt-no-application-id-inside-developer-data-id.fit")
    args = ["evaluate", "--synthetic", "1", "--clips-per-track", "1", "--duration", "4"]
    args += ["--no-sweep", "--motion", "chase", "--shot", "CU", "--track", str(bolt)]
    code, out, err = run(capsys, *args, "--json", "-")
    assert code == 0
    assert "Table 1" in err  # the tables, out of the JSON's way
    code, text, _ = run(capsys, *args, "--json", str(tmp_path / "e.json"))
    assert code == 0 and "Table 1" in text
    assert out == (tmp_path / "e.json").read_text()  # the same bytes as the file

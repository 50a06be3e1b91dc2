"""The CLI as a new user meets it (issue 21): whole command summaries in ``-h`` through a pipe,
every bad option of a run in one message, outputs checked before any work."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from clirun import run_cli
from uavcine.cli.app import LAZY_COMMANDS

ROOT = Path(__file__).resolve().parents[1]
SRT = ROOT / "src" / "uavcine" / "data" / "flightlogs" / "mavic_pro.SRT"


def test_help_through_a_pipe_shows_every_summary_whole() -> None:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "COLUMNS": "80"}
    out = subprocess.run(
        [sys.executable, "-m", "uavcine", "-h"], capture_output=True, text=True, env=env,
        check=True,
    ).stdout  # fmt: skip
    commands = out[out.index("Commands:") :]
    assert "..." not in commands
    flat = " ".join(out.split())
    for lazy in LAZY_COMMANDS.values():
        assert lazy.help in flat  # wrapped, not cut


def test_govern_reports_every_bad_option_at_once(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(
        capsys, "govern", "--scenario", "foo", "--policy", "nope", "--shot", "XX",
        "--synthetic", "-1", "--mavlink", "a.txt", "--zoom-type", "pct",
    )  # fmt: skip
    assert code == 2 and len(err.strip().splitlines()) == 1
    for option in ("--scenario", "--policy", "--shot", "--synthetic", "--mavlink", "--zoom-type"):
        assert f"{option}" in err
    assert err.count("; ") == 5


def test_replay_reports_every_bad_option_at_once(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(
        capsys, "replay", str(SRT), "--timeline", "t.txt", "--shot", "ZZ", "--rule", "nope",
        "--sigma", "-1", "--fps", "0", "--mavlink", "z.tlog",
    )  # fmt: skip
    assert code == 2 and len(err.strip().splitlines()) == 1
    for option in ("--timeline", "--shot", "--rule", "--sigma", "--fps", "--mavlink needs"):
        assert option in err


def test_evaluate_reports_every_bad_option_at_once(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, "evaluate", "--fps", "-1", "--noise", "-3", "--synthetic", "-2")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "--fps" in err and "--noise" in err and "--synthetic" in err
    code, _, err = run_cli(capsys, "evaluate", "--workers", "0", "--fs", "nope", "--video", "a.gif")
    assert code == 2 and "--workers" in err and "--fs" in err and "--video" in err


@pytest.mark.parametrize(
    "args",
    [
        ["check-plan", str(ROOT / "examples" / "plan-ride.yaml"), "--out", "{file}/x"],
        ["replay", str(SRT), "--out", "{file}/x"],
        ["govern", "--report", "{file}/r"],
        ["evaluate", "--report", "{file}/r"],
    ],
)
def test_an_unwritable_out_fails_before_the_work(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, args: list[str]
) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    argv = [a.replace("{file}", str(blocker)) for a in args]
    code, _, err = run_cli(capsys, *argv)
    # The output check's one line (util.io.check_output_paths runs before the work), not a raw
    # OSError after it.
    assert code == 2 and f"{blocker} is not a folder" in err and "Errno" not in err
    assert len(err.strip().splitlines()) == 1

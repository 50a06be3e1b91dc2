"""What a pip user has without a clone (issue 21): the docs shipped in the package, shipped
flight logs and tracks by ``package:NAME``, and the replay demo working wherever ``uavcine
examples`` copied it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from clirun import run_cli

ROOT = Path(__file__).resolve().parents[1]


def test_the_docs_ship_in_the_package(capsys: pytest.CaptureFixture[str]) -> None:
    from uavcine.cli.docs import docs_folder, shipped_docs

    repo = sorted(p.stem for p in (ROOT / "docs").glob("*.md"))
    assert sorted(shipped_docs()) == repo  # one copy: the package's folder is the repo's docs/
    assert (docs_folder() / "img" / "plan-timeline.png").is_file()  # the pages' figures too
    code, out, _ = run_cli(capsys, "docs")
    assert code == 0 and "glossary" in out and "model" in out
    code, out, _ = run_cli(capsys, "docs", "glossary")
    assert code == 0 and out == (ROOT / "docs" / "glossary.md").read_text(encoding="utf-8")
    code, out, _ = run_cli(capsys, "docs", "model", "--path")
    assert code == 0 and Path(out.strip()).read_bytes() == (ROOT / "docs/model.md").read_bytes()
    code, _, err = run_cli(capsys, "docs", "modle")
    assert code == 2 and "did you mean 'model'?" in err


def test_replay_names_shipped_files(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    from uavcine.sources.shipped import resolve_shipped

    srt = resolve_shipped("package:mavic_pro.SRT", "flightlogs", where="FLIGHT")
    assert srt.name == "mavic_pro.SRT" and srt.is_file() and srt.parent.name == "flightlogs"
    assert resolve_shipped("x/y.ulg", "flightlogs", where="FLIGHT") == Path("x/y.ulg")
    code, _, err = run_cli(capsys, "replay", "package:mavic_pro.srt")
    assert code == 2 and err.startswith("uavcine: error: FLIGHT: no shipped file 'mavic_pro.srt'")
    assert "did you mean 'mavic_pro.SRT'?" in err
    code, _, err = run_cli(capsys, "replay", "package:mavic_pro.SRT", "--target", "package:nik")
    assert code == 2 and "--target: no shipped file 'nik'" in err


@pytest.mark.skipif(shutil.which("sh") is None, reason="needs a POSIX shell")
def test_the_replay_demo_runs_outside_a_clone(tmp_path: Path) -> None:
    # As a pip user would: copy the examples out, run the script from an unrelated folder.
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    env["UAVCINE"] = f"{sys.executable} -m uavcine"
    subprocess.run(
        [sys.executable, "-m", "uavcine", "examples", str(tmp_path / "ex")], env=env, check=True,
        capture_output=True,
    )  # fmt: skip
    work = tmp_path / "work"
    work.mkdir()
    run = subprocess.run(
        ["sh", str(tmp_path / "ex" / "replay-demo.sh"), "--no-report"], cwd=work, env=env,
        capture_output=True, text=True,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "mavic_pro.SRT (DJI SRT) vs replay-subject.gpx" in run.stdout
    assert (work / "out" / "replay-demo" / "summary.json").is_file()

"""``uavcine evaluate --governor``: the governor block in the JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from clirun import run_cli


def test_evaluate_governor_adds_a_block(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["evaluate", "--motion", "chase", "--shot", "CU", "--synthetic", "1", "--track",
            "src/uavcine/data/tracks/nick.fit", "--clips-per-track", "1", "--duration", "6",
            "--no-sweep", "--json", "-"]  # fmt: skip
    code, out, _ = run_cli(capsys, *args, "--governor", "smooth")
    assert code == 0
    block = json.loads(out)["governor"]
    assert block["policy"] == "smooth"
    cu = block["by_shot"]["CU"]
    assert set(cu) >= {"loss_rate", "fidelity", "switches_per_min", "max_zoom_rate_mm_s"}
    assert cu["loss_rate"] <= block["fixed"]["by_shot"]["CU"]["loss_rate"]
    assert block["fixed"]["all"]["fidelity"] == 1.0
    code, _, err = run_cli(capsys, *args, "--governor", "nope")
    assert code == 2 and "--governor" in err


def test_govern_prints_the_table_and_writes_the_report(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    args = ["govern", "--scenario", "canopy", "--synthetic", "1", "--duration", "8",
            "--motion", "chase", "--policy", "smooth"]  # fmt: skip
    code, out, _ = run_cli(capsys, *args, "--report", str(tmp_path / "rep"))
    assert code == 0
    assert "| canopy | smooth |" in out and "| canopy | fixed |" in out
    assert (tmp_path / "rep" / "pareto.png").stat().st_size > 1000
    block = json.loads((tmp_path / "rep" / "governor.json").read_text())
    smooth = block["scenarios"]["canopy"]["smooth"]["all"]
    assert smooth["loss_rate"] <= block["scenarios"]["canopy"]["fixed"]["all"]["loss_rate"]
    code, out, _ = run_cli(capsys, *args, "--json", "-")
    assert code == 0 and json.loads(out)["shot"] == "CU"
    for bad, name in (("--scenario", "nope"), ("--policy", "nope"), ("--shot", "ELS")):
        code, _, err = run_cli(capsys, "govern", bad, name)
        assert code == 2 and bad in err and "Traceback" not in err


def test_govern_writes_the_zoom_schedule_as_mavlink(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import common as mavlink

    out = tmp_path / "zoom.tlog"
    args = ["govern", "--synthetic", "1", "--duration", "4", "--motion", "chase", "--policy",
            "smooth", "--clip-seconds", "20", "--start-us", "1700000000000000"]  # fmt: skip
    code, _, err = run_cli(capsys, *args, "--mavlink", str(out))
    assert code == 0 and "MAV_CMD_SET_CAMERA_ZOOM" in err
    conn = mavutil.mavlink_connection(str(out))
    got = []
    while (msg := conn.recv_match(type="COMMAND_LONG")) is not None:
        got.append(msg)
    assert len(got) > 2  # the canopy episode makes the smooth policy zoom out and back
    assert all(m.command == mavlink.MAV_CMD_SET_CAMERA_ZOOM for m in got)
    assert all(m.param1 == mavlink.ZOOM_TYPE_FOCAL_LENGTH for m in got)
    mm = [m.param2 for m in got]
    assert 4.3 <= min(mm) < max(mm) <= 129.0  # the Z30's lens, in millimetres
    stamps = [m._timestamp for m in got]
    assert stamps == sorted(stamps) and 1.7e9 <= stamps[0] < 1.7e9 + 1
    code, _, err = run_cli(capsys, *args, "--mavlink", str(tmp_path / "zoom.txt"))
    assert code == 2 and "--mavlink" in err and not (tmp_path / "zoom.txt").exists()


def test_zoom_commands_keep_a_deadband() -> None:
    from uavcine.onboard.mavlink import zoom_commands

    cmds = zoom_commands([0.0, 0.1, 0.2, 0.3], [0.04, 0.04002, 0.035, 0.035], start_us=5)
    assert [(c.time_us, round(c.focal_mm, 6)) for c in cmds] == [(5, 40.0), (200005, 35.0)]
    with pytest.raises(ValueError, match="focal"):
        zoom_commands([0.0], [0.0])


def test_govern_writes_fixed_beside_governed_video(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    pytest.importorskip("cv2")
    from PIL import Image

    out = tmp_path / "side.gif"
    # MCU: KCF on CU's larger box takes several times as long (the test's tracker truth).
    args = ["govern", "--synthetic", "1", "--duration", "2", "--motion", "chase", "--policy",
            "smooth", "--shot", "MCU", "--clip-seconds", "2", "--video", str(out)]  # fmt: skip
    code, _, err = run_cli(capsys, *args)
    assert code == 0 and "kcf loss rate: fixed" in err and "smooth" in err
    with Image.open(out) as im:
        assert im.size[0] > 3 * im.size[1]  # two 16:9 views side by side
        assert im.n_frames > 10
    code, _, err = run_cli(capsys, *args[:-1], str(tmp_path / "side.avi"))
    assert code == 2 and "--video" in err


def test_govern_tracker_truth_judges_each_policy_by_kcf(
    capsys: pytest.CaptureFixture[str],
) -> None:
    pytest.importorskip("cv2")
    # MCU, not the default CU: KCF's cost grows with the box (CU's takes 6x as long), and the
    # smooth policy still leaves the requested shot here (fidelity ~0.72).
    args = ["govern", "--synthetic", "1", "--duration", "2", "--motion", "chase", "--policy",
            "smooth", "--shot", "MCU", "--clip-seconds", "2", "--tracker-truth",
            "--json", "-"]  # fmt: skip
    code, out, _ = run_cli(capsys, *args)
    assert code == 0
    rows = json.loads(out)["tracker_truth"]["by_policy"]
    assert set(rows) == {"fixed", "smooth"}
    assert all(
        0.0 <= r["tracker_loss_rate"] <= 1.0 and r["judged_frames"] > 0 for r in rows.values()
    )
    assert rows["fixed"]["fidelity"] == 1.0


def test_govern_over_seeds_gives_each_seeds_scores_and_a_t_interval(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from scipy.stats import t

    args = ["govern", "--scenario", "canopy", "--synthetic", "1", "--duration", "6",
            "--motion", "chase", "--policy", "smooth", "--seed", "4"]  # fmt: skip
    code, out, _ = run_cli(capsys, *args, "--seeds", "3", "--json", "-")
    assert code == 0
    doc = json.loads(out)
    over = doc["over_seeds"]
    assert over["seeds"] == [4, 5, 6]
    loss = over["scenarios"]["canopy"]["smooth"]["loss_rate"]
    # Each seed's value is that seed's own run, the first is the main table's.
    assert loss["per_seed"][0] == doc["scenarios"]["canopy"]["smooth"]["all"]["loss_rate"]
    code, one, _ = run_cli(capsys, *args[:-1], "5", "--json", "-")
    assert (
        loss["per_seed"][1] == json.loads(one)["scenarios"]["canopy"]["smooth"]["all"]["loss_rate"]
    )
    # The interval, from an independent copy of the formula.
    x = np.array(loss["per_seed"])
    half = t.ppf(0.975, 2) * x.std(ddof=1) / np.sqrt(3)
    assert loss["mean"] == pytest.approx(x.mean(), abs=1e-6)
    assert loss["ci95"] == pytest.approx([x.mean() - half, x.mean() + half], abs=2e-6)
    code, _, err = run_cli(capsys, "govern", "--seeds", "0")
    assert code == 2 and "--seeds" in err

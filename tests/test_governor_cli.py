"""``uavcine evaluate --governor``: the governor block in the JSON."""

from __future__ import annotations

import json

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

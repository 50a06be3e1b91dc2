"""Tests of uavcine.experiments.reliability and its figure (uavcine.report.reliability)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from uavcine.experiments.reliability import reliability, simulate_reliability, summarise
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.report.reliability import main, markdown_table


def test_reliability_of_calibrated_and_biased_probabilities() -> None:
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 1, 200_000)
    y = rng.uniform(0, 1, p.size) < p  # calibrated by construction
    r = reliability(p, y)
    assert abs(r.relative_bias) < 0.01 and r.reliability_term < 1e-4
    np.testing.assert_allclose(r.observed, r.predicted, atol=0.01)
    assert r.brier == pytest.approx(1 / 6, abs=0.003)  # E[p (1 - p)] for uniform p
    # Murphy: brier ~ reliability - resolution + uncertainty (exact up to within-bin spread).
    assert r.brier == pytest.approx(r.reliability_term - r.resolution + r.uncertainty, abs=0.01)
    worse = reliability(np.clip(p * 1.3, 0, 1), y)
    assert worse.relative_bias > 0.2 and worse.brier > r.brier
    with pytest.raises(ValueError, match="probabilities"):
        reliability([1.5], [1])


def test_the_paper_rule_does_not_count_the_uav_variance() -> None:
    """The finding of docs/model.md, "P(failure) calibration": with the paper's rule the UAV's
    error cancels in the ground truth, so the loop leaves it out of the covariance whatever
    uav_sigma says, and P(failure) is calibrated (it was 12 % pessimistic when counted)."""
    samples = simulate_reliability(
        estimators=("kf-cv",),
        sigmas=(0.3,),
        motions=(MotionType.CHASE, MotionType.ORBIT),
        shots=(ShotType.LS, ShotType.CU),
        clips=2,
        duration_s=10.0,
    )
    out = summarise(samples)["kf-cv"]
    assert out["with-uav"].relative_bias == out["estimator-only"].relative_bias
    assert abs(out["estimator-only"].relative_bias) < 0.05
    assert out["estimator-only"].brier < 0.1


def test_command_writes_json_and_figure(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    js, png = tmp_path / "r.json", tmp_path / "r.png"
    assert main(["--json", str(js), "--figure", str(png), "--clips", "1", "--duration", "4"]) == 0
    data = json.loads(js.read_text())
    assert set(data["runs"]) == {"paper", "tracker"}
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "| paper | kf-cv |" in capsys.readouterr().out
    assert markdown_table({}).count("\n") == 1

"""Headline scores over seeds: Table 1 (``evaluate --seeds N``) and the rule validation
(``validate-rules --seeds N``), each score's mean and 95 % t-interval over the seeds."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from clirun import run_cli
from uavcine.experiments import rule_validation as rv
from uavcine.experiments.evaluation import EvaluationConfig, run_evaluation
from uavcine.experiments.over_seeds import (
    TABLE1_KEYS,
    interval_json,
    rules_over_seeds,
    table1_over_seeds,
    table1_values,
    with_seed,
)
from uavcine.loop.protocol import default_tracks
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.report.rule_validation import COLUMNS
from uavcine.report.rule_validation import seeds_table as rules_table

SMALL = ("--synthetic", "2", "--duration", "3", "--clips-per-track", "1", "--no-sweep")
SMALL += ("--motion", "lts", "--motion", "chase", "--clip-start", "random")


def _json(capsys: pytest.CaptureFixture[str], *args: str) -> dict:
    code, out, err = run_cli(capsys, "evaluate", *SMALL, *args, "--json", "-")
    assert code == 0, err
    return json.loads(out)


def test_the_interval_is_students_t_and_undefined_seeds_are_left_out() -> None:
    d = interval_json([1.0, 2.0, None, 3.0])
    # t_{0.975, 2} = 4.302653 (any t table); s = 1, n = 3: half width 4.302653 / sqrt(3).
    half = 4.302653 / math.sqrt(3)
    assert d["mean"] == 2.0 and d["seeds"] == 3
    assert d["ci95"] == pytest.approx([2.0 - half, 2.0 + half], abs=1e-5)
    assert d["per_seed"] == [1.0, 2.0, None, 3.0]
    assert interval_json([None, None]) == {
        "mean": None, "ci95": None, "seeds": 0, "per_seed": [None, None]
    }  # fmt: skip


def test_identical_seeds_collapse_the_interval_to_the_point() -> None:
    config = EvaluationConfig(
        synthetic=2, duration_s=3.0, sigma_sweep=(), motions=(MotionType.LTS,), tracks=()
    )
    r = run_evaluation(config)
    block = table1_over_seeds([r, r, r], [0, 0, 0])
    one = table1_values(r)
    assert list(block["ground_truths"]) == ["geometric"]
    for row, scores in block["ground_truths"]["geometric"].items():  # type: ignore[attr-defined]
        for k in TABLE1_KEYS:
            d, v = scores[k], one["geometric"][row][k]
            if v is None:
                assert d["mean"] is None and d["per_seed"] == [None] * 3
                continue
            assert d["mean"] == pytest.approx(v, abs=1e-6)
            assert d["ci95"][0] == d["ci95"][1] == d["mean"]
    rows = [s.as_dict() for s in _fake_scores()]
    rules = rules_over_seeds([rows, rows], [0, 0])
    assert all(r["kappa"]["ci95"][0] == r["kappa"]["ci95"][1] for r in rules["scores"])  # type: ignore[index]
    with pytest.raises(ValueError, match="one result per seed"):
        table1_over_seeds([r], [0, 1])


def test_per_seed_rows_are_the_single_seed_runs_and_seeds_move_the_clips(
    capsys: pytest.CaptureFixture[str],
) -> None:
    many = _json(capsys, "--seed", "3", "--seeds", "3")
    block = many["over_seeds"]
    assert block["seeds"] == [3, 4, 5] and block["interval"] == "95 % Student-t over seeds"
    for k, seed in enumerate((3, 4, 5)):
        one = _json(capsys, "--seed", str(seed))
        rows = {**one["by_shot"], "Mean": one["mean"]}
        for row, r in rows.items():
            got = block["ground_truths"]["geometric"][row]
            assert got["f1"]["per_seed"][k] == r.get("f1_macro", r["f1"])
            assert got["recall"]["per_seed"][k] == r.get("recall_macro", r["recall"])
            if row != "Mean":
                assert got["failure_rate"]["per_seed"][k] == one["failure_rate"][row]
        if k == 0:  # the first seed's document is the single run's, with the block beside
            assert {x: y for x, y in many.items() if x != "over_seeds"} == one
    # The seeds drew different clips and noise: the per-seed values are not all equal.
    f1 = block["ground_truths"]["geometric"]["CU"]["f1"]["per_seed"]
    assert len(set(f1)) > 1
    code, out, _ = run_cli(capsys, "evaluate", *SMALL, "--seed", "3", "--seeds", "3")
    assert code == 0 and "Table 1 over seeds 3-5 (3)" in out
    assert "| geometric | CU | " in out and "| geometric | Mean | " in out


def test_one_seed_is_the_run_without_the_option(capsys: pytest.CaptureFixture[str]) -> None:
    code, plain, _ = run_cli(capsys, "evaluate", *SMALL, "--json", "-")
    code1, one, _ = run_cli(capsys, "evaluate", *SMALL, "--seeds", "1", "--json", "-")
    assert code == code1 == 0 and plain == one and "over_seeds" not in plain


def test_the_tracker_ground_truth_is_reported_with_the_geometric_one(
    capsys: pytest.CaptureFixture[str],
) -> None:
    args = ("--ground-truth", "tracker", "--tracker", "medianflow", "--shot", "CU")
    args += ("--synthetic", "1", "--duration", "2", "--clips-per-track", "1", "--motion", "lts")
    code, out, err = run_cli(capsys, "evaluate", *args, "--seeds", "2", "--json", "-")
    assert code == 0, err
    doc = json.loads(out)
    truths = doc["over_seeds"]["ground_truths"]
    assert set(truths) == {"tracker", "geometric"}
    rate = truths["tracker"]["CU"]["failure_rate"]["per_seed"][0]
    assert rate == doc["failure_rate"]["CU"]  # the tracker's, as the single run's table
    assert "| tracker | CU |" in err and "| geometric | CU |" in err


def test_bad_seeds_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    for cmd in ("evaluate", "validate-rules", "govern"):
        code, _, err = run_cli(capsys, cmd, "--seeds", "0")
        assert code == 2 and "--seeds must be in [1, 100]: 0" in err and "Traceback" not in err
    code, _, err = run_cli(capsys, "evaluate", "--seeds", "2", "--governor", "smooth")
    assert code == 2 and "--seeds goes without" in err


TINY = EvaluationConfig(  # the shipped rides are scored, the two cyclists fit the threshold
    tracks=default_tracks(),
    clips_per_track=1,
    synthetic=2,
    duration_s=2.0,
    sigma_sweep=(),
    motions=(MotionType.LTS,),
    shots=(ShotType.CU,),
)


def _fake_truth(
    _config: EvaluationConfig, cells: list[rv.CellInputs], **_kw: object
) -> list[rv.TrackerTruth]:
    """A tracker that fails where the measured subject is far from the true one (no OpenCV):
    as deterministic as the real ones, and moved by the seed's noise draws."""
    out = []
    for c in cells:
        err = np.linalg.norm(c.measured_positions - c.true_positions, axis=-1)[:, 3:]
        out.append(rv.TrackerTruth(err > 1.2 * c.sigma, np.ones_like(err, dtype=bool)))
    return out


def _fake_scores() -> list[rv.RuleScore]:
    cells = rv.cell_inputs(TINY, "kcf", [0.25])
    return rv.score_rules(TINY, cells, _fake_truth(TINY, cells), fit_clips=(0,))


def test_validate_rules_over_seeds_equals_its_single_seed_runs(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    def config(seed: int = 0, *_a: object, **_kw: object) -> EvaluationConfig:
        return with_seed(TINY, seed)

    monkeypatch.setattr(rv, "validation_config", config)
    monkeypatch.setattr(rv, "track_ground_truth", _fake_truth)
    base = ("validate-rules", "--tracker", "kcf", "--noise", "0.25")
    code, out, err = run_cli(capsys, *base, "--seed", "1", "--seeds", "3", "--json", "-")
    assert code == 0, err
    block = json.loads(out)["over_seeds"]
    assert block["seeds"] == [1, 2, 3]
    singles = []
    for seed in (1, 2, 3):
        code, one, err = run_cli(capsys, *base, "--seed", str(seed), "--json", "-")
        assert code == 0, err
        singles.append(json.loads(one))
    assert json.loads(out)["scores"] == singles[0]["scores"]
    for row in block["scores"]:
        key = tuple(row[k] for k in ("tracker", "sigma", "shot", "rule", "q"))
        for k, one in enumerate(singles):
            (s,) = [x for x in one["scores"] if (x["tracker"], x["sigma"], x["shot"],
                                                  x["rule"], x["q"]) == key]  # fmt: skip
            for name in ("kappa", "f1", "tracker_failure_rate"):
                v = s[name]  # rounded to 6 digits in the block
                assert row[name]["per_seed"][k] == (None if v is None else round(v, 6))
    kappas = [r["kappa"]["per_seed"] for r in block["scores"]]
    assert any(len(set(k)) > 1 for k in kappas)  # the seeds moved the noise
    code, text, _ = run_cli(capsys, *base, "--seed", "1", "--seeds", "3")
    assert "Over seeds 1-3 (3)" in text and "| kcf | 0.25 | CU | tracker (kf-cv) |" in text
    table = rules_table(block)
    assert table.count("\n") == 3 + len(COLUMNS)  # the single table's columns, one row each

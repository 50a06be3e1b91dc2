"""The rule validation against real trackers: same frames for every rule, cached ground truth,
and the command's front door."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from clirun import run_cli
from uavcine.experiments import rule_validation as rv
from uavcine.experiments.evaluation import EvaluationConfig
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.report.rule_validation import COLUMNS, validation_table

TINY = EvaluationConfig(
    synthetic=2,
    duration_s=2.0,
    sigma_sweep=(),
    motions=(MotionType.LTS,),
    shots=(ShotType.CU,),
)


def test_every_rule_is_judged_on_the_same_tracked_frames(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    cells = rv.cell_inputs(TINY, "medianflow", [0.25])
    truth = rv.track_ground_truth(TINY, cells, cache=tmp_path)
    failure, judged = truth[0].failure, truth[0].judged
    c, n, _ = cells[0].true_positions.shape
    assert failure.shape == judged.shape == (c, n - 3)
    assert len(list(tmp_path.glob("*.npz"))) == 1

    # A second run reads the cache and tracks nothing.
    def no_tracking(*args: object, **kwargs: object) -> list[object]:
        if args and args[0]:
            raise AssertionError("tracked again")
        return []

    monkeypatch.setattr(rv, "run_cell_jobs", no_tracking)
    again = rv.track_ground_truth(TINY, cells, cache=tmp_path)
    np.testing.assert_array_equal(again[0][0], failure)
    np.testing.assert_array_equal(again[0][1], judged)

    scores = rv.score_rules(TINY, cells, truth, fit_clips=(0,))  # reported on clip 1
    assert {(s.variant, s.q) for s in scores} >= set(COLUMNS)
    assert all((s.threshold is not None) == (s.q == "kf-cv-fit") for s in scores)
    n = int(judged[1].sum())
    fails = int((failure[1] & judged[1]).sum())
    for s in scores:
        c = s.counts
        assert c.tp + c.fp + c.tn + c.fn == n  # the same frames for every rule
        assert c.tp + c.fn == fails  # the same tracker failures
    table = validation_table(scores)
    assert table.count("\n") == 2 and "| medianflow | 0.25 | CU |" in table


def test_the_command_refuses_bad_input(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, "validate-rules", "--tracker", "nope")
    assert code == 2 and "--tracker: unknown tracker 'nope'" in err and "Traceback" not in err
    code, _, err = run_cli(capsys, "validate-rules", "--noise", "0")
    assert code == 2 and "--noise" in err

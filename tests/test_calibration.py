"""Calibration of the trackers: the threshold estimator, the experiment end to end, the command."""

from __future__ import annotations

import functools
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import typer

from uavcine.cli.calibrate import register, replace_block
from uavcine.experiments.calibration import (
    PAPER_W,
    TrackerCalibration,
    cells_table,
    compare_w,
    reach_table,
)
from uavcine.experiments.evaluation import EvaluationConfig
from uavcine.experiments.jump_trials import JumpTrials, jump_trials
from uavcine.experiments.reach_fit import cell_crossings, fit_reach
from uavcine.experiments.threshold_fit import fit_threshold, isotonic_crossing
from uavcine.loop.simulation import SimulationConfig
from uavcine.model.feasibility import AdaptiveRMax
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.model.tracker_models import TrackerModel, parse_tracker_models
from uavcine.report.tracker_tables import calibration_table, comparison_table


def _log_logistic(rng: np.random.Generator, n: int, w: float, s: float, lo=0.2, hi=5.0):
    ratio = rng.uniform(lo, hi, n)
    p = 1.0 / (1.0 + np.exp(-(np.log(ratio) - math.log(w)) / s))
    return ratio, rng.random(n) < p


# --- the estimator, on synthetic failure data (no OpenCV) --------------------------------------


@pytest.mark.parametrize(("w", "s"), [(1.7, 0.15), (1.0, 0.05), (3.2, 0.3)])
def test_fit_recovers_a_known_threshold(w: float, s: float) -> None:
    ratio, failed = _log_logistic(np.random.default_rng(1), 800, w, s)
    fit = fit_threshold(ratio, failed, n_boot=400)
    assert fit.censored == ""
    assert fit.ci_low < w < fit.ci_high
    assert fit.w == pytest.approx(w, rel=0.06)
    assert fit.spread == pytest.approx(s, rel=0.35)
    assert fit.w_isotonic == pytest.approx(w, rel=0.12)
    assert fit.trials == 800 and fit.failures == int(failed.sum())


def test_the_interval_covers_the_truth_about_95_percent_of_the_time() -> None:
    hits = 0
    for i in range(40):
        ratio, failed = _log_logistic(np.random.default_rng(100 + i), 150, 1.2, 0.1, 0.25, 3.0)
        fit = fit_threshold(ratio, failed, n_boot=200, seed=i)
        hits += fit.ci_low <= 1.2 <= fit.ci_high
    assert 34 <= hits <= 40  # 95 % nominal: 38 expected, binomial sd 1.4


def test_a_sharp_step_is_found_between_the_two_classes() -> None:
    ratio = np.linspace(0.25, 4.0, 100)
    fit = fit_threshold(ratio, ratio > 1.3)
    step = ratio[1] - ratio[0]
    assert abs(fit.w - 1.3) < step
    assert abs(fit.w_isotonic - 1.3) < step
    assert fit.spread == pytest.approx(0.01)  # the slope's bound


def test_censored_samples_give_bounds_only() -> None:
    ratio = np.linspace(0.5, 3.0, 30)
    none = fit_threshold(ratio, np.zeros(30, bool))
    assert none.censored == "above" and math.isnan(none.w) and none.ci_low == 3.0
    every = fit_threshold(ratio, np.ones(30, bool))
    assert every.censored == "below" and math.isnan(every.w) and every.ci_high == 0.5
    assert none.as_dict()["w"] is None and every.as_dict()["censored"] == "below"


def _pava_crossing(ratio: np.ndarray, failed: np.ndarray) -> float:
    """The hand-written pool-adjacent-violators crossing this module used before scipy's
    isotonic_regression: the reference it must reproduce."""
    order = np.argsort(ratio, kind="stable")
    xs, ys = ratio[order], failed[order]
    sums: list[float] = []
    counts: list[float] = []
    for yv in ys.tolist():
        sums.append(yv)
        counts.append(1.0)
        while len(sums) > 1 and sums[-2] / counts[-2] >= sums[-1] / counts[-1]:
            s, c = sums.pop(), counts.pop()
            sums[-1] += s
            counts[-1] += c
    fitted = np.repeat([s / c for s, c in zip(sums, counts, strict=True)], np.asarray(counts, int))
    above = np.flatnonzero(fitted >= 0.5)
    if above.size == 0 or above[0] == 0:
        return math.nan
    i = int(above[0])
    x0, x1, f0, f1 = float(xs[i - 1]), float(xs[i]), float(fitted[i - 1]), float(fitted[i])
    return x1 if x1 == x0 else x0 + (0.5 - f0) / (f1 - f0) * (x1 - x0)


def test_isotonic_crossing_is_the_hand_pava_on_random_data() -> None:
    rng = np.random.default_rng(7)
    crossed = 0
    for trial in range(3000):
        n = int(rng.integers(1, 200))
        ratio = (
            rng.integers(1, 10, n) * 0.25 if trial % 3 == 0 else rng.uniform(0.1, 5.0, n)
        )  # every third sample full of ties
        w, s = rng.uniform(0.5, 3.0), rng.uniform(0.01, 1.0)
        p = 1.0 / (1.0 + np.exp(-(np.log(ratio) - math.log(w)) / s))
        failed = (rng.random(n) < p).astype(np.float64)
        ours, theirs = isotonic_crossing(ratio, failed), _pava_crossing(ratio, failed)
        # The same number, bit for bit (blocks of equal failures and successes are exactly 0.5).
        assert ours == theirs or (math.isnan(ours) and math.isnan(theirs)), (trial, ours, theirs)
        crossed += not math.isnan(ours)
    assert crossed > 1500


def test_fit_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="one length"):
        fit_threshold([1.0, 2.0], [True])
    with pytest.raises(ValueError, match="> 0"):
        fit_threshold([0.0, 1.0], [False, True])
    with pytest.raises(ValueError, match="level"):
        fit_threshold([1.0, 2.0], [False, True], level=1.0)


def test_the_fit_is_deterministic_for_a_seed() -> None:
    ratio, failed = _log_logistic(np.random.default_rng(3), 200, 1.5, 0.2)
    assert fit_threshold(ratio, failed, seed=4) == fit_threshold(ratio, failed, seed=4)


# --- the experiment, end to end on a tiny grid -------------------------------------------------


@pytest.fixture(scope="module")
def tiny() -> TrackerCalibration:
    import time

    t0 = time.perf_counter()
    trials = jump_trials("kcf", coverages=(0.2,), ratios=(0.5, 3.0), repeats=4, jitter=0.1,
                         render_size=(320, 180))  # fmt: skip
    edge = jump_trials("kcf", coverages=(0.2,), ratios=(0.5, 1.5), borders=(25.0,), repeats=2,
                       direction="border", jitter=0.1, render_size=(320, 180))  # fmt: skip
    pooled = fit_threshold(*trials.select(), n_boot=100)
    both = JumpTrials.concatenate([trials, edge])
    reach = fit_reach("kcf", cell_crossings(both, n_boot=50))
    return TrackerCalibration(both, pooled, {0.2: pooled}, time.perf_counter() - t0, reach)


def test_jump_trials_run_end_to_end(tiny: TrackerCalibration) -> None:
    t = tiny.trials
    assert t.tracker == "kcf" and t.ratio.shape == (12,)
    centred = np.isnan(t.border_px)
    assert centred.sum() == 8
    assert t.valid.all()
    # The measured jump is the one asked for (camera displaced in its image plane).
    assert np.abs(t.ratio - t.nominal_ratio).max() < 0.1 + 0.02
    small, large = t.nominal_ratio == 0.5, t.nominal_ratio == 3.0
    assert not t.failed[small & centred].any()  # half a radius: KCF holds
    assert t.failed[large].all()  # three radii: beyond KCF's window
    assert 0.4 < tiny.pooled.w < 3.1
    assert np.allclose(t.roi_radius_px, 0.2 * 180 / 2, rtol=0.05)
    # The model is at 360 lines, where the 18 px radius of these renders is 36 px: KCF reaches
    # about a radius.
    assert 0.5 * 36 < tiny.reach.slope * 36 + tiny.reach.intercept_px < 3.1 * 36
    assert len(tiny.reach.cells) == 2


def test_jump_trials_use_the_same_scenes_for_every_tracker() -> None:
    kw = {"coverages": (0.2,), "ratios": (1.0,), "repeats": 2, "render_size": (320, 180)}
    a, b = jump_trials("kcf", **kw), jump_trials("mosse", **kw)  # type: ignore[arg-type]
    assert np.array_equal(a.ratio, b.ratio)
    assert np.array_equal(a.roi_radius_px, b.roi_radius_px)


def test_jump_trials_reject_bad_grids() -> None:
    with pytest.raises(ValueError, match="jitter"):
        jump_trials("kcf", ratios=(0.1,), jitter=0.2)
    with pytest.raises(ValueError, match="coverages"):
        jump_trials("kcf", coverages=(1.5,))


def test_tables_and_doc_blocks(tiny: TrackerCalibration) -> None:
    table = calibration_table({"kcf": tiny})
    assert table.splitlines()[0].startswith("| tracker |")
    assert "| kcf |" in table
    models = reach_table({"kcf": tiny})
    assert models.splitlines()[0].startswith("| tracker | slope [95 % CI] |")
    assert models.splitlines()[2].startswith(f"| kcf | {tiny.reach.slope:.2f} [")
    cells = cells_table({"kcf": tiny}).splitlines()
    assert cells[0] == "| coverage | r [px] | b [px] | jumps | kcf |"
    assert cells[2].startswith("| 0.2 | 36 | centred | random |")  # in px at 360 lines
    assert re.match(r"\| 0\.2 \| 3[67] \| 50 \| border \| \S", cells[3])  # off axis: wider
    text = "# T\n\nintro\n\n<!-- calibration:begin -->\nold\n<!-- calibration:end -->\n\nend\n"
    new = replace_block(text, "<!-- calibration:begin -->", "<!-- calibration:end -->", table)
    assert "old" not in new and table in new and new.endswith("end\n")
    assert replace_block(new, "<!-- calibration:begin -->", "<!-- calibration:end -->", table) == (
        new
    )


def test_compare_w_scores_the_same_tracker_failures_with_two_r_max(tmp_path: Path) -> None:
    from uavcine.experiments.tracker_eval import run_tracker_evaluation

    config = EvaluationConfig(
        tracks=(), synthetic=1, duration_s=3.0, motions=(MotionType.LTS,), shots=(ShotType.LS,),
        sigma_sweep=(),
    )  # fmt: skip
    wide = TrackerModel("kcf", slope=2.5)
    out = compare_w(["kcf"], {"kcf": wide}, config, render_size=(320, 180))
    base = out["kcf"]["w=1.5"]["mean"]
    wide = out["kcf"]["w=calibrated"]["mean"]
    # Same tracker failures (positives) under both R_max; a wider R_max predicts fewer failures.
    assert base["tp"] + base["fn"] == wide["tp"] + wide["fn"]
    assert wide["tp"] + wide["fp"] <= base["tp"] + base["fp"]
    ref = run_tracker_evaluation(config, "kcf", render_size=(320, 180)).to_json()["mean"]
    assert {k: base[k] for k in ("tp", "fp", "tn", "fn")} == {
        k: ref[k] for k in ("tp", "fp", "tn", "fn")
    }
    assert "| kcf | 2.50 | LS |" in comparison_table(out)  # the model's slope
    # The comparison's R_max replaces the configured one.
    assert SimulationConfig().r_max == AdaptiveRMax(PAPER_W)


def test_calibrate_command_rewrites_docs_only_when_asked(
    tmp_path: Path, monkeypatch, capsys
) -> None:
    monkeypatch.chdir(tmp_path)
    app = typer.Typer()

    @app.command()
    def other() -> None:  # a second command, so that typer keeps "calibrate" as a subcommand
        """Unused."""

    register(app)
    # Two coverages and one border distance keep the run to a few seconds.
    import uavcine.experiments.calibration as calibration

    small = functools.partial(calibration.calibrate, coverages=(0.1, 0.2), borders_px=(60.0,))
    monkeypatch.setattr(calibration, "calibrate", small)
    doc = tmp_path / "trackers.md"
    original = "# T\n\n<!-- calibration:begin -->\nold\n<!-- calibration:end -->\n"
    doc.write_text(original, encoding="utf-8")
    args = ["calibrate", "--tracker", "KCF", "--trials", "4", "--boot", "0", "--doc",
            str(doc)]  # fmt: skip
    app(args=[*args, "--json", str(tmp_path / "fits.json")], standalone_mode=False)
    out = capsys.readouterr().out
    assert "| kcf |" in out and "| tracker | slope [95 % CI] |" in out
    assert doc.read_text(encoding="utf-8") == original  # not asked: left alone
    assert not (tmp_path / "docs").exists()
    fits = json.loads((tmp_path / "fits.json").read_text(encoding="utf-8"))
    assert "kcf" in fits["calibration"] and "kcf" in fits["models"]["trackers"]
    models = tmp_path / "presets.json"
    app(args=[*args, "--write-docs", "--write-models", "--models", str(models)],
        standalone_mode=False)  # fmt: skip
    text = doc.read_text(encoding="utf-8")
    assert "old" not in text and "| kcf |" in text
    command = "uavcine calibrate --tracker KCF --trials 4 --boot 0 --write-models --models"
    assert f"Command: `{command} {models}`" in text
    assert "<!-- tracker-models:begin -->" in text and "<!-- tracker-cells:end -->" in text
    raw = json.loads(models.read_text(encoding="utf-8"))
    assert raw["source"].startswith(f"`{command} {models}` (uavcine ")
    assert "OpenCV 5." in raw["source"] and "seed 0" in raw["source"]
    (model,) = parse_tracker_models(raw).values()
    assert model.name == "kcf" and model.slope >= 0
    with pytest.raises(ValueError, match="--write-models needs a calibration"):
        app(args=["calibrate", "--compare-only", "--write-models"], standalone_mode=False)
    with pytest.raises(ValueError, match="--repeats must be >= 1"):
        app(args=["calibrate", "--repeats", "0"], standalone_mode=False)
    with pytest.raises(ValueError, match="one of --compare and --compare-only"):
        app(args=["calibrate", "--compare", "--compare-only"], standalone_mode=False)
    with pytest.raises(ValueError, match="unknown tracker"):
        app(args=["calibrate", "--tracker", "goturn"], standalone_mode=False)

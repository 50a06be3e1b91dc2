"""Readings as options of `uavcine evaluate`: protocols, the UAV-noise and positive-class readings,
pooled and macro scores, estimators as q, and the reading map (a smoke run)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from clirun import run_cli
from uavcine.estimation.estimators import ESTIMATORS
from uavcine.experiments.evaluation import (
    EstimatorEvaluationResult,
    EvaluationConfig,
    estimator_spec,
    p_failure_summary,
    run_evaluation,
)
from uavcine.experiments.metrics import Confusion, aggregate, summarize
from uavcine.experiments.reading_map import PAPER_TABLE_1, distance, run_reading_map
from uavcine.loop.params import PARAMS, Q_FILTERS, check
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.protocol_presets import PROTOCOLS, resolve_protocol
from uavcine.loop.simulation import SimulationConfig, simulate
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.report.evaluation import write_reading_map
from uavcine.sources.synthetic import synthetic_cyclist


def _tiny(**kw: object) -> EvaluationConfig:
    base: dict[str, object] = {
        "synthetic": 2,
        "duration_s": 8.0,
        "motions": (MotionType.CHASE, MotionType.ORBIT),
        "shots": (ShotType.LS, ShotType.CU),
        "sigma_sweep": (0.5,),
    }
    base.update(kw)
    return EvaluationConfig(**base)  # type: ignore[arg-type]


# --- protocols -------------------------------------------------------------------------------


def test_the_paper_protocol_is_the_literal_reading_and_options_override_it() -> None:
    v = resolve_protocol("paper", {"fps": 25.0})
    assert v["exact_focal"] is False
    assert v["uav_noise"] == "rule"
    assert v["positive"] == "infeasible"
    assert v["heading_window_s"] == pytest.approx(1 / 25)  # one frame at the run's rate
    explicit = resolve_protocol("paper", {"heading_window_s": 2.0, "uav_noise": "camera"})
    assert explicit["heading_window_s"] == 2.0 and explicit["uav_noise"] == "camera"
    ours = resolve_protocol("uavcine", {})
    assert ours == {p.name: check(p.name, p.default) for p in PARAMS.values()}
    with pytest.raises(ValueError, match="--protocol"):
        resolve_protocol("nope", {})
    with pytest.raises(ValueError, match="--uav-noise"):
        resolve_protocol("paper", {"uav_noise": "wing"})
    for protocol in PROTOCOLS.values():  # presets name real parameters with valid values
        for name, value in protocol.values.items():
            assert check(name, value) == value


def test_q_estimator_names_are_the_estimators() -> None:
    for name in Q_FILTERS:
        assert name in ESTIMATORS
        assert estimator_spec(name) is ESTIMATORS[name]
    assert estimator_spec("polyfit-9") == ESTIMATORS["polyfit-9"]
    assert estimator_spec("polyfit-4").window == 4
    with pytest.raises(ValueError, match="N >= 3"):
        check("q_estimator", "polyfit-2")
    with pytest.raises(ValueError, match="not an estimator"):
        estimator_spec("causal")


# --- UAV noise in the rule only ----------------------------------------------------------------


def _clip(seed: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = synthetic_cyclist(8.0, 30.0, seed=seed).position[None]
    rng = np.random.default_rng(seed)
    return p, p + 0.2 * rng.standard_normal(p.shape), 0.3 * rng.standard_normal(p.shape)


def test_uav_noise_rule_keeps_the_camera_where_commanded_and_moves_the_rules_x() -> None:
    p, pm, uav = _clip()
    motion = protocol_motion(MotionType.CHASE, 8.0)
    cu = ShotType.CU.coverage
    cam = simulate(p, pm, uav, motion, cu, SimulationConfig(uav_noise="camera"))
    rule = simulate(p, pm, uav, motion, cu, SimulationConfig(uav_noise="rule"))
    # The camera reading flies to commanded - error; the rule reading stays at commanded.
    np.testing.assert_allclose(rule.camera_position, cam.camera_position + uav[:, 3:])
    assert not np.array_equal(rule.f_max, cam.f_max)  # the rule is told a noisy x
    # Without UAV error both readings are the same loop.
    zero = np.zeros_like(uav)
    a = simulate(p, pm, zero, motion, cu, SimulationConfig(uav_noise="camera"))
    b = simulate(p, pm, zero, motion, cu, SimulationConfig(uav_noise="rule"))
    np.testing.assert_array_equal(a.f_max, b.f_max)
    np.testing.assert_array_equal(a.offset_px, b.offset_px)


def test_uav_noise_rule_with_the_oracle_q_errs_only_through_x() -> None:
    """The oracle q with the camera where commanded: the ground truth is the noiseless one, so
    the labels differ from the exact rule only where the noisy x moves f_max."""
    p, pm, uav = _clip(5)
    motion = protocol_motion(MotionType.ORBIT, 8.0)
    cfg = SimulationConfig(uav_noise="rule", q_estimator="oracle", dynamics="teleport")
    exact = simulate(p, pm, np.zeros_like(uav), motion, ShotType.CU.coverage, cfg)
    noisy = simulate(p, pm, uav, motion, ShotType.CU.coverage, cfg)
    np.testing.assert_array_equal(exact.failure, noisy.failure)  # same camera, same truth
    np.testing.assert_array_equal(exact.predicted_failure, exact.failure)  # the rule is exact
    changed = exact.predicted_failure != noisy.predicted_failure
    flipped = np.abs(noisy.f_max - exact.f_max) >= np.abs(exact.focal_length - exact.f_max)
    assert changed.any() and not (changed & ~flipped).any()


# --- scores ------------------------------------------------------------------------------------


def test_summarize_pools_the_counts_and_keeps_the_macro_average() -> None:
    cells = [Confusion(tp=90, fp=10, tn=0, fn=0), Confusion(tp=1, fp=9, tn=90, fn=0)]
    d = summarize(cells).as_dict()
    assert d["precision"] == round(91 / 110, 6)  # its own counts
    assert d["precision_macro"] == round((0.9 + 0.1) / 2, 6)
    assert d["precision_macro"] == aggregate(cells).as_dict()["precision"]
    assert (d["tp"], d["fp"], d["tn"], d["fn"]) == (91, 19, 90, 0)
    assert "precision_macro" not in cells[0].scores().as_dict()


def test_every_metrics_object_scores_its_own_counts() -> None:
    doc = run_evaluation(_tiny()).to_json()

    def check_row(row: dict[str, object]) -> None:
        c = Confusion(*(int(row[k]) for k in ("tp", "fp", "tn", "fn")))  # type: ignore[call-overload]
        own = c.scores().as_dict()
        for k in ("precision", "recall", "f1"):
            assert row[k] == own[k], (k, row)

    for block in (doc, doc["positive_feasible"], *doc["variants"].values()):  # type: ignore[attr-defined]
        for row in block["by_shot"].values():
            check_row(row)
            assert "f1_macro" in row
        check_row(block["mean"])
    for row in doc["by_shot_motion"].values():  # type: ignore[attr-defined]
        check_row(row)


def test_positive_feasible_swaps_the_main_table_and_the_other_class() -> None:
    a = run_evaluation(_tiny()).to_json()
    b = run_evaluation(_tiny(positive="feasible")).to_json()
    assert b["positive_class"] == "feasible" and b["params"]["positive"] == "feasible"  # type: ignore[index]
    assert b["by_shot"] == a["positive_feasible"]["by_shot"]  # type: ignore[index]
    assert b["positive_infeasible"]["by_shot"] == a["by_shot"]  # type: ignore[index]
    assert "positive_feasible" not in b


def test_params_name_the_protocol_and_every_resolved_value() -> None:
    v = resolve_protocol("paper", {})
    sim = SimulationConfig(
        exact_focal=v["exact_focal"],
        heading_window_s=v["heading_window_s"],
        uav_noise=v["uav_noise"],
    )
    p = _tiny(sim=sim, protocol="paper").params()
    assert p["protocol"] == "paper" and p["fs"] == "eq14" and p["exact_focal"] is False
    assert p["uav_noise"] == "rule" and p["heading_window_s"] == pytest.approx(1 / 30)
    for name in ("q_estimator", "ground_truth", "min_heading_speed", "positive", "seed"):
        assert name in p


# --- estimators as q ---------------------------------------------------------------------------


def test_an_estimator_as_q_scores_the_same_ground_truth_and_summarises_p_failure() -> None:
    sim = SimulationConfig(q_estimator="kf-cv")
    result = run_evaluation(_tiny(sim=sim))
    assert isinstance(result, EstimatorEvaluationResult)
    doc = result.to_json()
    assert doc["params"]["estimator_spec"]["kind"] == "kalman-cv"  # type: ignore[index]
    assert "kf-cv/geometric" in doc["variants"]  # type: ignore[operator]
    # The UAV is placed as in the paper: the failures are the paper readings' own.
    for key, kf in result.main.items():
        causal = result.cells[("causal", "geometric")][key]
        assert kf.tp + kf.fn == causal.tp + causal.fn
    block = doc["p_failure"]
    assert set(block) == {"by_shot", "all"}  # type: ignore[arg-type]
    for row in (*block["by_shot"].values(), block["all"]):  # type: ignore[index]
        assert 0.0 <= row["mean_p_failure"] <= 1.0 and 0.0 <= row["brier"] <= 1.0
        assert row["frames"] > 0
    cu = block["by_shot"]["CU"]  # type: ignore[index]
    assert cu["failure_rate"] == pytest.approx(doc["failure_rate"]["CU"], abs=1e-6)  # type: ignore[index]
    assert cu["roc_auc"] > 0.5  # it ranks failures above the rest


def test_p_failure_summary_of_a_perfect_and_an_empty_forecast() -> None:
    y = np.array([True, False, True])
    s = p_failure_summary(y.astype(float), y)
    assert s["brier"] == 0.0 and s["roc_auc"] == 1.0 and s["mean_p_failure"] == s["failure_rate"]
    assert p_failure_summary(np.zeros(0), np.zeros(0, bool))["roc_auc"] is None


# --- the reading map ---------------------------------------------------------------------------


def test_reading_map_smoke(tmp_path: Path) -> None:
    cfg = _tiny(motions=(MotionType.CHASE,), shots=(ShotType.CU,), synthetic=1)
    m = run_reading_map(cfg, sigmas=(0.2, 0.5))
    doc = m.to_json()
    assert len(doc["points"]) == 2 * 2 * 3 * 2  # type: ignore[arg-type]
    # Common random numbers: the map's causal/geometric point is the evaluation's own cell.
    ev = run_evaluation(_tiny(motions=(MotionType.CHASE,), shots=(ShotType.CU,), synthetic=1,
                              noise_sigma=0.5, sigma_sweep=()))  # fmt: skip
    assert m.cells[(0.5, "causal", "geometric")] == ev.cells[("causal", "geometric")]
    nearest = doc["nearest"]
    ds = [r["distance"] for r in nearest]  # type: ignore[attr-defined]
    assert ds == sorted(ds, key=lambda d: float("inf") if d is None else d)
    files = write_reading_map(m, tmp_path / "map")
    assert sorted(files) == ["reading_map.json", "reading_map.md", "reading_map.png"]
    assert "| paper |" in files["reading_map.md"].read_text()
    assert json.loads(files["reading_map.json"].read_text())["sigmas"] == [0.2, 0.5]


def test_distance_is_the_largest_gap_to_table_1() -> None:
    rows = {
        s: dict(zip(("f1", "precision", "recall"), v, strict=True))
        for s, v in PAPER_TABLE_1.items()
    }
    assert distance(rows) == 0.0
    rows["MCU"] = {**rows["MCU"], "precision_macro": 0.9}  # the macro key wins
    assert distance(rows) == pytest.approx(0.023)
    rows["CU"] = {**rows["CU"], "recall": None}
    assert distance(rows) == float("inf")


# --- the CLI -----------------------------------------------------------------------------------

_BASE = ["evaluate", "--synthetic", "1", "--track", "none.fit", "--duration", "8", "--no-sweep",
         "--motion", "chase", "--shot", "CU"]  # fmt: skip


def _args(*more: str) -> list[str]:
    base = [a for a in _BASE if a not in ("--track", "none.fit")]
    return [*base, *more]


def test_cli_protocol_paper_and_options(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, *_args("--protocol", "paper", "--json", "-"))
    assert code == 0, err
    p = json.loads(out)["params"]
    assert (p["protocol"], p["fs"], p["uav_noise"]) == ("paper", "eq14", "rule")
    assert p["heading_window_s"] == pytest.approx(1 / 30)
    code, out, err = run_cli(
        capsys, *_args("--protocol", "paper", "--fs", "exact", "--positive", "feasible",
                       "--heading-window", "0.5", "--json", "-"),
    )  # fmt: skip
    assert code == 0, err
    doc = json.loads(out)
    assert doc["positive_class"] == "feasible"
    assert (doc["params"]["fs"], doc["params"]["heading_window_s"]) == ("exact", 0.5)


@pytest.mark.parametrize(
    ("more", "needle"),
    [
        (["--protocol", "paperr"], "--protocol"),
        (["--fs", "eq15"], "--fs"),
        (["--uav-noise", "wing"], "--uav-noise"),
        (["--positive", "maybe"], "--positive"),
        (["--heading-window", "0"], "--heading-window"),
        (["--q-estimator", "polyfit-2"], "--q-estimator"),
        (["--reading-map", "x", "--json", "-"], "--reading-map"),
    ],
)
def test_cli_reading_options_fail_in_one_line(
    capsys: pytest.CaptureFixture[str], more: list[str], needle: str
) -> None:
    code, _out, err = run_cli(capsys, *_args(*more))
    assert code == 2
    assert err.strip().splitlines()[-1].startswith("uavcine: error:") and needle in err


def test_cli_estimator_as_q(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, *_args("--q-estimator", "polyfit-5", "--json", "-"))
    assert code == 0, err
    doc = json.loads(out)
    assert doc["params"]["estimator_spec"] == {"kind": "polyfit", "window": 5, "degree": 2}
    assert set(doc["p_failure"]["by_shot"]) == {"CU"}
    assert "P(failure)" in err  # the table goes to stderr with the JSON on stdout


def test_cli_reading_map(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "map"
    code, _out, err = run_cli(capsys, *_args("--reading-map", str(out)))
    assert code == 0, err
    assert (out / "reading_map.png").stat().st_size > 0
    assert "| paper |" in err


def test_cli_rule_and_tracker_pick_the_rule_and_the_radius_model(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, err = run_cli(capsys, *_args("--rule", "tracker", "--tracker", "KCF", "--json", "-"))
    assert code == 0, err
    p = json.loads(out)["params"]
    assert (p["rule"], p["tracker"]) == ("tracker", "kcf")
    assert p["r_max"]["policy"] == "TrackerModel" and p["r_max"]["name"] == "kcf"
    code, out, err = run_cli(capsys, *_args("--json", "-"))
    p = json.loads(out)["params"]
    assert (p["rule"], p["tracker"], p["r_max"]) == (
        "paper",
        "paper",
        {"policy": "AdaptiveRMax", "w": 1.5},
    )
    for bad in (["--rule", "fuzzy"], ["--tracker", "goturn"]):
        code, _out, err = run_cli(capsys, *_args(*bad))
        assert code == 2 and bad[0] in err.strip().splitlines()[-1]


def test_cli_dynamics_is_an_option_and_the_paper_protocol_teleports(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, err = run_cli(capsys, *_args("--dynamics", "m210-z30", "--json", "-"))
    assert code == 0, err
    assert json.loads(out)["params"]["dynamics"] == "m210-z30"
    assert resolve_protocol("paper", {})["dynamics"] == "teleport"
    code, _out, err = run_cli(capsys, *_args("--dynamics", "jet"))
    assert code == 2 and "--dynamics" in err.strip().splitlines()[-1]

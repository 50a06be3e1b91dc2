"""One configuration: the builder every front end uses, the one registry of names, and every
combination of ``uavcine evaluate``'s options either running or refused by name (issue 17,
item 3; issue 19, item 20)."""

from __future__ import annotations

import ast
import dataclasses
import itertools
import json
from pathlib import Path

import pytest

from clirun import run_cli
from uavcine.experiments.options import check_evaluation_options
from uavcine.loop.config import CONFIG_PARAMS, SimulationConfig
from uavcine.loop.dynamics import DYNAMICS
from uavcine.loop.params import NAMES, PARAMS, Q_ESTIMATORS, Q_FILTERS, check, check_name
from uavcine.loop.protocol_presets import resolve_protocol
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.feasibility import RULES, AdaptiveRMax, FixedRMax, radius_model
from uavcine.model.tracker_models import TRACKER_MODEL_NAMES

SRC = Path(__file__).resolve().parents[1] / "src" / "uavcine"
TRACK = Path(__file__).parent / "data" / "bolt-excerpt.csv"


# --- the builder -------------------------------------------------------------------------------


def test_from_params_of_nothing_is_the_default_config() -> None:
    assert SimulationConfig.from_params({}) == SimulationConfig()


def test_from_params_sets_every_loop_parameter_by_its_schema_name() -> None:
    values = {
        "fps": 25,
        "rule": "tracker",
        "target_radius": 0.5,
        "q_estimator": "kf-ca",
        "ground_truth": "measured",
        "exact_focal": False,
        "min_heading_speed": 1.5,
        "heading_window_s": 0.4,
        "dynamics": "teleport",
        "uav_noise": "rule",
        "aim": "visual",
        "servo_kp": 4.0,
        "servo_ki": 1.0,
        "servo_feedforward": False,
        "servo_rate": 1.5,
        "servo_latency": 3,
        "tracker": "csrt",
    }
    camera = dataclasses.replace(ZENMUSE_Z30, focal_max=0.1)
    sim = SimulationConfig.from_params(values, camera=camera)
    for name in CONFIG_PARAMS:
        assert getattr(sim, name) == check(name, values[name]), name
    assert sim.r_max == radius_model("csrt")
    assert sim.camera == camera


def test_from_params_builds_the_papers_radius_with_w_and_takes_a_given_one() -> None:
    assert SimulationConfig.from_params({"tracker": "paper", "w": 2.5}).r_max == AdaptiveRMax(2.5)
    fixed = FixedRMax(40.0)
    assert SimulationConfig.from_params({"tracker": "kcf"}, r_max=fixed).r_max == fixed


def test_from_params_ignores_other_parameters_and_refuses_unknown_names() -> None:
    values = resolve_protocol("uavcine", {})
    assert SimulationConfig.from_params(values) == SimulationConfig()  # seed, sigma, ... ignored
    with pytest.raises(ValueError, match="unknown parameter 'heading_window'"):
        SimulationConfig.from_params({"heading_window": 2.0})


def test_from_params_checks_through_the_schema() -> None:
    with pytest.raises(ValueError, match="must be in"):
        SimulationConfig.from_params({"heading_window_s": 0})
    with pytest.raises(ValueError, match="unknown 'kfc'"):
        SimulationConfig.from_params({"tracker": "kfc"})


#: The front ends that turn parameters into a loop's configuration; each must go through
#: SimulationConfig.from_params, never the constructor.
FRONT_ENDS = (
    "cli/evaluate.py",
    "cli/govern.py",
    "preflight/plans.py",
    "postflight/replay_options.py",
    "experiments/sweep_cell.py",
    "experiments/reliability.py",
)


@pytest.mark.parametrize("module", FRONT_ENDS)
def test_front_ends_build_their_config_with_the_one_builder(module: str) -> None:
    tree = ast.parse((SRC / module).read_text(encoding="utf-8"))
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)]
    direct = [
        n.lineno for n in calls if isinstance(n.func, ast.Name) and n.func.id == "SimulationConfig"
    ]
    built = [
        n
        for n in calls
        if isinstance(n.func, ast.Attribute)
        and n.func.attr == "from_params"
        and isinstance(n.func.value, ast.Name)
        and n.func.value.id == "SimulationConfig"
    ]
    assert not direct, f"{module}: SimulationConfig(...) at lines {direct}"
    assert built, f"{module}: no SimulationConfig.from_params"


@pytest.mark.parametrize("module", ["cli/replay.py", "experiments/reliability.py"])
def test_no_frame_rate_literal_in_front_ends(module: str) -> None:
    tree = ast.parse((SRC / module).read_text(encoding="utf-8"))
    literals = [
        n.lineno
        for n in ast.walk(tree)
        if isinstance(n, ast.Constant) and n.value == PARAMS["fps"].default
    ]
    assert not literals, f"{module}: the default frame rate as a literal at lines {literals}"


def test_plan_sets_the_heading_window(tmp_path: Path) -> None:
    from uavcine.preflight.plans import parse_plan

    doc = {
        "target": {"synthetic": {"seed": 1}},
        "shots": [{"motion": {"type": "chase"}, "shot": "LS", "start": 0, "duration": 2}],
        "estimator": {"heading_window_s": 0.25, "min_heading_speed": 1.0, "exact_focal": False},
    }
    sim = parse_plan(doc).simulation_config()
    assert (sim.heading_window_s, sim.min_heading_speed, sim.exact_focal) == (0.25, 1.0, False)
    doc["estimator"] = {"heading_window_s": 0}
    with pytest.raises(ValueError, match=r"estimator\.heading_window_s: must be in \(0, 60\]"):
        parse_plan(doc)


def test_a_plan_without_heading_window_keeps_its_summary_keys() -> None:
    from uavcine.preflight.plans import parse_plan

    doc = {
        "target": {"synthetic": {"seed": 1}},
        "shots": [{"motion": {"type": "chase"}, "shot": "LS", "start": 0, "duration": 2}],
    }
    assert "heading_window_s" not in parse_plan(doc).estimator.summary_json()
    doc["estimator"] = {"heading_window_s": 2.0}
    assert parse_plan(doc).estimator.summary_json()["heading_window_s"] == 2.0


def _sweep(tmp_path: Path, extra: str) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(
        "data: {synthetic: 1, duration_s: 2, clips_per_track: 1}\n"
        "fixed: {track: synthetic, shot: CU, motion: chase}\n"
        "grid: {noise_sigma: [0.1]}\n" + extra,
        encoding="utf-8",
    )
    return path


def test_sweep_loop_section_is_honoured(tmp_path: Path) -> None:
    from uavcine.experiments.sweep_cell import run_cell
    from uavcine.experiments.sweep_spec import LOOP_SETTINGS, load_sweep

    plain = load_sweep(_sweep(tmp_path, "")).cells[0]
    assert plain.loop == {n: PARAMS[n].default for n in LOOP_SETTINGS}
    assert {"heading_window_s", "min_heading_speed", "exact_focal", "uav_noise"} <= set(
        LOOP_SETTINGS
    )
    cell = load_sweep(_sweep(tmp_path, "loop: {heading_window_s: 0.1, exact_focal: false}\n"))
    cell = cell.cells[0]
    assert cell.cell_id != plain.cell_id
    assert cell.loop is not None
    assert (cell.loop["heading_window_s"], cell.loop["exact_focal"]) == (0.1, False)
    assert cell.loop["uav_noise"] == PARAMS["uav_noise"].default
    a, b = run_cell(plain), run_cell(cell)
    assert a["frames"] == b["frames"]
    assert a["pred_rmse_m"] == b["pred_rmse_m"]  # the estimator does not see the TCS
    assert (a["auc_ratio"], a["eq1_tp"], a["eq1_fp"]) != (b["auc_ratio"], b["eq1_tp"], b["eq1_fp"])


def test_sweep_loop_section_refuses_bad_values_by_field(tmp_path: Path) -> None:
    from uavcine.experiments.sweep_spec import SweepError, load_sweep

    with pytest.raises(SweepError, match=r"loop\.heading_window_s: must be in \(0, 60\]"):
        load_sweep(_sweep(tmp_path, "loop: {heading_window_s: 0}\n"))
    with pytest.raises(SweepError, match=r"loop\.heading_window"):
        load_sweep(_sweep(tmp_path, "loop: {heading_window: 1}\n"))


# --- the registry ------------------------------------------------------------------------------


def test_registry_is_where_the_names_live() -> None:
    from uavcine.estimation.estimators import ESTIMATORS

    assert NAMES["rule"] == RULES
    assert NAMES["tracker"] == TRACKER_MODEL_NAMES
    assert NAMES["opencv_tracker"] == TRACKER_MODEL_NAMES[1:]
    assert NAMES["dynamics"] == tuple(DYNAMICS)
    assert set(Q_FILTERS) == set(ESTIMATORS) - {"paper", "polyfit-3", "polyfit-5", "polyfit-9"}
    assert NAMES["q_estimator"] == (*Q_ESTIMATORS, *Q_FILTERS, "polyfit-N")


def test_vision_trackers_are_the_registrys() -> None:
    pytest.importorskip("cv2")
    from uavcine.vision.trackers import TRACKER_NAMES

    assert NAMES["opencv_tracker"] == TRACKER_NAMES


@pytest.mark.parametrize("kind", sorted(NAMES))
def test_registry_accepts_its_names_and_refuses_others_by_option(kind: str) -> None:
    for name in NAMES[kind]:
        if name != "polyfit-N":
            assert check_name(kind, name, where="--x") == name
    with pytest.raises(ValueError, match=r"^--x: unknown 'nonesuch'"):
        check_name(kind, "nonesuch", where="--x")


# --- the seed: one bound, from the schema ------------------------------------------------------


@pytest.mark.parametrize("command", ["evaluate", "govern"])
def test_seed_bound_is_the_schemas(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, command, "--seed", str(2**70))
    with pytest.raises(ValueError) as exc:
        check("seed", 2**70, where="--seed")
    assert code == 2, err
    assert err == f"uavcine: error: {exc.value}\n"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--synthetic", "10001"], "--synthetic: must be in [0, 10000]: 10001"),
        (["--synthetic", "0"], "--synthetic: govern needs at least one rider: 0"),
        (["--duration", "3601"], "--duration: must be in (0, 3600]: 3601.0"),
        (["--duration", "0.1"], "--duration x --fps must give at least 4 frames per clip"),
        (["--tracker", "kfc"], "--tracker: unknown 'kfc' (did you mean 'kcf'?)"),
        (["--rule", "papr"], "--rule: unknown 'papr'"),
        (["--video-tracker", "kfc", "--tracker-truth"], "--video-tracker: unknown 'kfc'"),
    ],
)
def test_govern_bounds_and_names_are_the_schemas(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run_cli(capsys, "govern", *args)
    assert code == 2, err
    assert err.startswith(f"uavcine: error: {message}"), err
    assert err.count("\n") == 1


# --- every combination: it runs, or it is refused by name --------------------------------------

RULE_CHOICES = RULES
TRACKER_CHOICES = ("paper", "kcf")
Q_CHOICES = ("causal", "oracle", "kf-cv", "polyfit-5")
GROUND_TRUTH_CHOICES = ("geometric", "measured", "tracker")
# The policies share one governor path (governing.batch.governor_inputs); each is run once
# more on its own below.
GOVERNOR_CHOICES = (None, "smooth")
DYNAMICS_CHOICES = tuple(DYNAMICS)
COMBINATIONS = list(
    itertools.product(
        RULE_CHOICES,
        TRACKER_CHOICES,
        Q_CHOICES,
        GROUND_TRUTH_CHOICES,
        GOVERNOR_CHOICES,
        DYNAMICS_CHOICES,
    )
)


def _refusal(tracker: str, ground_truth: str) -> str | None:
    """The one combination that cannot work, as the library says it."""
    values = resolve_protocol("uavcine", {"tracker": tracker})
    try:
        check_evaluation_options(values, ground_truth=ground_truth)
    except ValueError as exc:
        return str(exc)
    return None


def test_the_refused_combination_names_both_options() -> None:
    message = _refusal("paper", "tracker")
    assert message is not None
    assert message.startswith("--ground-truth tracker needs --tracker NAME"), message
    assert "'paper'" in message
    assert _refusal("kcf", "tracker") is None
    assert _refusal("paper", "measured") is None


@pytest.mark.parametrize(
    ("rule", "tracker", "q", "ground_truth", "governor", "dynamics"),
    COMBINATIONS,
    ids=["-".join(str(v) for v in c) for c in COMBINATIONS],
)
def test_every_combination_runs_or_is_refused_by_name(
    rule: str,
    tracker: str,
    q: str,
    ground_truth: str,
    governor: str | None,
    dynamics: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    if ground_truth == "tracker":
        pytest.importorskip("cv2")
    out = tmp_path / "e.json"
    args = [
        "evaluate", "--rule", rule, "--tracker", tracker, "--q-estimator", q,
        "--ground-truth", ground_truth, "--dynamics", dynamics,
        "--track", str(TRACK), "--clips-per-track", "1", "--synthetic", "0",
        "--duration", "0.5", "--fps", "12", "--motion", "chase", "--shot", "MCU",
        "--no-sweep", "--json", str(out),
        *(["--governor", governor] if governor else []),
    ]  # fmt: skip
    code, _, err = run_cli(capsys, *args)
    refused = _refusal(tracker, ground_truth)
    if refused is not None:
        assert (code, err) == (2, f"uavcine: error: {refused}\n")
        assert not out.exists()
        return
    assert code == 0, err
    doc = json.loads(out.read_text(encoding="utf-8"))
    params = doc["params"]
    assert (params["rule"], params["dynamics"], params["q_estimator"]) == (rule, dynamics, q)
    assert params["ground_truth"] == ground_truth
    counts = doc["by_shot"]["MCU"]
    assert counts["tp"] + counts["fp"] + counts["tn"] + counts["fn"] > 0
    assert f"{q}/{ground_truth}" in doc["variants"]
    if governor is not None:
        assert doc["governor"]["policy"] == governor
        assert doc["governor"]["all"]["frames"] > 0


@pytest.mark.parametrize("policy", ["fixed", "fallback", "probabilistic", "smooth", "oracle"])
def test_every_governor_policy_runs_with_an_estimator(
    policy: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The issue's case: ``--governor smooth --q-estimator kf-cv`` ended with "unknown reading"."""
    out = tmp_path / "e.json"
    code, _, err = run_cli(
        capsys, "evaluate", "--governor", policy, "--q-estimator", "kf-cv", "--rule", "tracker",
        "--tracker", "kcf", "--track", str(TRACK), "--clips-per-track", "1", "--synthetic", "0",
        "--duration", "1", "--motion", "chase", "--shot", "CU", "--no-sweep", "--json", str(out),
    )  # fmt: skip
    assert code == 0, err
    block = json.loads(out.read_text(encoding="utf-8"))["governor"]
    assert block["policy"] == policy
    assert block["all"]["frames"] == block["fixed"]["all"]["frames"] > 0


def test_an_unknown_governor_is_refused_before_the_evaluation(
    capsys: pytest.CaptureFixture[str],
) -> None:
    code, out, err = run_cli(capsys, "evaluate", "--governor", "smoth")
    assert (code, out) == (2, "")
    assert err.startswith("uavcine: error: --governor: unknown policy 'smoth' (expected one of:")

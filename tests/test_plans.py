"""Tests of uavcine.preflight.plans: the plan format, its one-line errors, the schema and the
examples."""

from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path
from typing import Any

import pytest

from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.feasibility import AdaptiveRMax, FixedRMax
from uavcine.model.motions import MotionType, Orbit
from uavcine.model.shots import ShotType
from uavcine.preflight.plan_target import load_target
from uavcine.preflight.plans import (
    PACKAGE_PREFIX,
    Plan,
    PlanError,
    load_plan,
    parse_plan,
    plan_schema,
)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
DATA = Path(__file__).parent / "data"
BOLT = "elemnt-bolt-no-application-id-inside-developer-data-id.fit"  # 130 s, loads fast

BASE: dict[str, Any] = {
    "target": {"synthetic": {"seed": 3}},
    "shots": [
        {"name": "a", "motion": {"type": "orbit", "distance": 30}, "shot": "CU", "start": 0,
         "duration": 10},
        {"name": "b", "motion": {"type": "chase"}, "coverage": 0.3, "start": 10, "duration": 5},
        {"name": "c", "motion": "vts", "shot": "ls", "start": 20, "duration": 5},
    ],
}  # fmt: skip


def _error(data: Any, **kw: Any) -> str:
    with pytest.raises(PlanError) as info:
        parse_plan(data, source="plan.yaml", **kw)
    message = str(info.value)
    assert "\n" not in message
    return message


def _with(edit: Any) -> dict[str, Any]:
    data = copy.deepcopy(BASE)
    edit(data)
    return data


def test_valid_plan_defaults_and_accessors() -> None:
    plan = parse_plan(BASE)
    assert plan.camera.build() == ZENMUSE_Z30
    assert plan.noise.model == "white" and plan.noise.sigma == 0.25
    # The tools' defaults (TOOL_DEFAULTS), not the paper's: kf-cv, the tracker rule, KCF.
    assert plan.estimator.fps == 30.0 and plan.estimator.q_estimator == "kf-cv"
    assert (plan.estimator.rule, plan.estimator.tracker) == ("tracker", "kcf")
    assert isinstance(plan.estimator.r_max.build(), AdaptiveRMax)
    first = plan.shots[0]
    orbit = first.motion.build()
    assert isinstance(orbit, Orbit) and orbit.distance == 30.0
    assert first.shot_type is ShotType.CU and first.coverage_value == ShotType.CU.coverage
    assert plan.shots[1].shot_type is ShotType.LS and plan.shots[1].coverage_value == 0.3
    assert plan.shots[2].motion.motion_type is MotionType.VTS  # the string shorthand
    assert plan.shots[2].shot == "LS"  # case-insensitive
    # Frames: start <= k / fps < end.
    assert first.frames(30.0) == (0, 299)
    assert plan.end_frame == 749
    assert plan.shot_name(1) == "b"
    config = plan.simulation_config()
    assert config.fps == 30.0 and config.target_radius == 1.0


def test_default_shot_names_and_overrides() -> None:
    data = _with(lambda d: [s.pop("name") for s in d["shots"]])
    data["camera"] = {"focal_max": 0.2}
    data["estimator"] = {
        "tracker": "paper",
        "r_max": {"policy": "fixed", "radius_px": 120},
        "fps": 25,
    }
    plan = parse_plan(data)
    assert [plan.shot_name(i) for i in range(3)] == ["shot-1", "shot-2", "shot-3"]
    camera = plan.camera.build()
    assert camera.focal_max == 0.2 and camera.focal_min == ZENMUSE_Z30.focal_min
    assert camera.name.endswith("modified")
    assert plan.estimator.r_max.build() == FixedRMax(120.0)
    assert plan.shots[0].frames(25.0) == (0, 249)


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (
            lambda d: d["shots"][2].update(motion="orbitt"),
            "plan.yaml: shots[2].motion: unknown 'orbitt' (did you mean 'orbit'?)",
        ),
        (
            lambda d: d["shots"][0]["motion"].update(type="fly-bye"),
            "plan.yaml: shots[0].motion: unknown 'fly-bye' (did you mean 'flyby'?)",
        ),
        (
            lambda d: d["shots"][0].update(duration=-3),
            "plan.yaml: shots[0].duration: must be > 0: -3",
        ),
        (
            lambda d: d["shots"][1].update(start=5),
            "plan.yaml: shots[1].start: overlaps shots[0] 'a', which ends at 10 s: 5",
        ),
        (
            lambda d: d["shots"][2].update(start=8),
            "plan.yaml: shots[2].start: shots must be sorted by start",
        ),
        (
            lambda d: d["shots"][1].update(name="a"),
            "plan.yaml: shots[1].name: 'a' is also the name of shots[0]",
        ),
        (
            lambda d: d["shots"][0].update(durations=3),
            "plan.yaml: shots[0].durations: unknown field (did you mean 'duration'?)",
        ),
        (
            lambda d: d["shots"][0].pop("start"),
            "plan.yaml: shots[0].start: required",
        ),
        (
            lambda d: d["shots"][0]["motion"].update(distanse=20),
            "plan.yaml: shots[0].motion: unknown parameter 'distanse' for orbit "
            "(did you mean 'distance'?)",
        ),
        (
            lambda d: d["shots"][0]["motion"].update(altitude=40),
            "plan.yaml: shots[0].motion: orbit: 'altitude' must be below 'distance'",
        ),
        (
            lambda d: d["shots"][0].update(shot="CUU"),
            "plan.yaml: shots[0].shot: unknown 'CUU' (did you mean 'CU'?)",
        ),
        (
            lambda d: d["shots"][0].update(coverage=0.5),
            "plan.yaml: shots[0]: give exactly one of 'shot'",
        ),
        (
            lambda d: d["shots"][1].update(coverage=1.5),
            "plan.yaml: shots[1].coverage: must be <= 1: 1.5",
        ),
        (
            lambda d: d["shots"][1].update(start=10.01, duration=0.01),  # no frame in it
            "plan.yaml: shots[1].duration: shorter than one frame at 30 fps",
        ),
        (lambda d: d.update(shots=[]), "plan.yaml: shots: must not be empty"),
        (lambda d: d.update(shots=["x"]), "plan.yaml: shots[0]: must be a mapping: 'x'"),
        (lambda d: d.update(sots=1), "plan.yaml: sots: unknown field (did you mean 'shots'?)"),
        (
            lambda d: d.update(estimator={"q_estimator": "casual"}),
            "plan.yaml: estimator.q_estimator: unknown 'casual' (did you mean 'causal'?)",
        ),
        (
            lambda d: d.update(estimator={"fps": "fast"}),
            "plan.yaml: estimator.fps: must be a number: 'fast'",
        ),
        (
            lambda d: d.update(estimator={"r_max": {"policy": "fixed"}}),
            "plan.yaml: estimator.r_max.radius_px: required by policy 'fixed'",
        ),
        (
            lambda d: d.update(estimator={"r_max": {"w": 0.5}}),
            "plan.yaml: estimator.r_max.w: must be in (1, 100]: 0.5",
        ),
        (
            lambda d: d.update(camera={"focal_max": 129}),
            "plan.yaml: camera.focal_max: must be in metres (SI)",
        ),
        (
            lambda d: d.update(camera={"focal_min": 0.2}),
            "plan.yaml: camera: 'focal_min' must be <= 'focal_max'",
        ),
        (
            lambda d: d.update(noise={"sigma": [0.1, 0.2]}),
            "plan.yaml: noise.sigma: must be a number >= 0 or three of them",
        ),
        (
            lambda d: d.update(noise={"sigma": -1}),
            "plan.yaml: noise.sigma: must be in [0, 100]: -1.0",
        ),
        (
            lambda d: d.update(noise={"model": "gps"}),
            "plan.yaml: noise.model: unknown 'gps'",
        ),
        (
            lambda d: d.update(target={"synthetic": {"seed": 1}, "track": "package:" + BOLT}),
            "plan.yaml: target: give exactly one of 'track' and 'synthetic'",
        ),
        (
            lambda d: d.update(target={"synthetic": {"seed": 1}, "segment": 2}),
            "plan.yaml: target.segment: only a track has segments",
        ),
        (
            lambda d: d.update(target={"synthetic": {"seed": 1, "duration": 10}}),
            "plan.yaml: target.synthetic.duration: the plan needs 24.9667 s of ride",
        ),
        (
            lambda d: d.update(target={"synthetic": {"seed": -1}}),
            "plan.yaml: target.synthetic.seed: must be >= 0: -1",
        ),
        (
            lambda d: d.update(target={"track": "package:nik.fit"}),
            "plan.yaml: target.track: no shipped track 'nik.fit' (did you mean 'nick.fit'?)",
        ),
    ],
)
def test_one_line_errors_name_the_field(edit: Any, expected: str) -> None:
    assert _error(_with(edit)).startswith(expected)


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (
            lambda d: d["shots"][0].update(duration=1.0e308),
            "plan.yaml: shots[0].duration: must be <= 86400: 1e+308",
        ),
        (
            lambda d: d["shots"][2].update(start=1.0e308),
            "plan.yaml: shots[2].start: must be <= 86400: 1e+308",
        ),
        (
            lambda d: d["target"].update(start_s=1e308),
            "plan.yaml: target.start_s: must be <= 86400: 1e+308",
        ),
        (
            lambda d: d["target"].update(radius=True),
            "plan.yaml: target.radius: must be a number, not a boolean: True",
        ),
        (
            lambda d: d["shots"][1].update(coverage=True),
            "plan.yaml: shots[1].coverage: must be a number, not a boolean: True",
        ),
        (
            lambda d: d.update(estimator={"seed": True}),
            "plan.yaml: estimator.seed: must be a number, not a boolean: True",
        ),
        (
            lambda d: d.update(camera={"width_px": False}),
            "plan.yaml: camera.width_px: must be a number, not a boolean: False",
        ),
        (
            lambda d: d["shots"][0]["motion"].update(distance=1e300),
            "plan.yaml: shots[0].motion.distance: must be <= 10000: 1e+300",
        ),
        (
            lambda d: d["shots"][1]["motion"].update(altitude=-1e300),
            "plan.yaml: shots[1].motion.altitude: must be >= -10000: -1e+300",
        ),
        (
            lambda d: d["shots"][0]["motion"].update(distance=True),
            "plan.yaml: shots[0].motion.distance: must be a number, not a boolean: True",
        ),
        (
            lambda d: d.update(estimator={"fps": 1e308}),
            "plan.yaml: estimator.fps: must be in (0, 1000]: 1e+308",
        ),
        (
            lambda d: d.update(estimator={"fps": 1000}) or d["shots"][2].update(duration=9000),
            "plan.yaml: shots[2].duration: the plan needs 9020000 frames of target",
        ),
        (
            lambda d: d.update(noise={"sigma": [0.1, 0.2, 1e308]}),
            "plan.yaml: noise.sigma: must be in [0, 100]: 1e+308",
        ),
        (
            lambda d: d.update(estimator={"r_max": {"policy": "adaptive", "w": 1e308}}),
            "plan.yaml: estimator.r_max.w: must be in (1, 100]: 1e+308",
        ),
    ],
)
def test_huge_numbers_and_booleans_are_refused_at_their_field(edit: Any, expected: str) -> None:
    assert _error(_with(edit)).startswith(expected)


def test_too_many_shots_names_the_count() -> None:
    shots = [{"motion": "chase", "shot": "LS", "start": i, "duration": 1} for i in range(10_001)]
    data = {"target": {"synthetic": {"seed": 1}}, "shots": shots}
    assert _error(data) == "plan.yaml: shots: 10001 shots, more than the limit of 10000"
    assert len(parse_plan({**data, "shots": shots[:10_000]}).shots) == 10_000


def test_protocol_fields_take_the_parameter_schema() -> None:
    from uavcine.loop.params import PARAMS, TOOL_DEFAULTS
    from uavcine.preflight.plan_sections import EstimatorSettings, NoiseSpec, TargetSpec

    for model, field, name in (
        (EstimatorSettings, "fps", "fps"),
        (EstimatorSettings, "seed", "seed"),
        (EstimatorSettings, "exact_focal", "exact_focal"),
        (EstimatorSettings, "min_heading_speed", "min_heading_speed"),
        (NoiseSpec, "model", "noise_model"),
        (NoiseSpec, "sigma", "noise_sigma"),
        (TargetSpec, "radius", "target_radius"),
    ):
        assert model.model_fields[field].default == PARAMS[name].default, field
    # The director's tools depart from the paper's defaults in one table: TOOL_DEFAULTS.
    for field in ("q_estimator", "rule", "tracker"):
        assert EstimatorSettings.model_fields[field].default == TOOL_DEFAULTS[field], field
    plan = parse_plan(BASE)
    assert plan.estimator.r_max.build().w == PARAMS["w"].default
    assert plan.estimator.r_max.w is None  # summary.json records what the plan says


def test_not_a_mapping() -> None:
    assert _error([1, 2]) == "plan.yaml: a plan must be a mapping of sections: got list"
    assert (
        _error(None) == "plan.yaml: a plan must be a mapping of sections: got nothing (empty file)"
    )


def test_missing_track_file_names_the_folder(tmp_path: Path) -> None:
    data = _with(lambda d: d.update(target={"track": "x.fit"}))
    message = _error(data, base_dir=tmp_path)
    assert message == f"plan.yaml: target.track: no such file 'x.fit' (looked in {tmp_path})"


def test_relative_track_resolves_against_the_plan_folder(tmp_path: Path) -> None:
    (tmp_path / "tracks").mkdir()
    shutil.copy(DATA / "bolt-excerpt.gpx", tmp_path / "tracks" / "ride.gpx")
    plan_file = tmp_path / "plan.yaml"
    plan_file.write_text(
        "target: {track: tracks/ride.gpx, start_s: 2}\n"
        "shots:\n"
        "  - {motion: chase, shot: LS, start: 0, duration: 20}\n",
        encoding="utf-8",
    )
    plan = load_plan(plan_file)
    assert plan.target.path == tmp_path / "tracks" / "ride.gpx"
    target = load_target(plan)
    assert target.origin == 60
    assert target.trajectory.name.startswith("ride.gpx")
    # The same plan from another working directory finds the same file.
    assert load_plan(str(plan_file)).target.path == plan.target.path


def test_package_tracks() -> None:
    plan = parse_plan(_with(lambda d: d.update(target={"track": PACKAGE_PREFIX + BOLT})))
    assert plan.target.path is not None and plan.target.path.name == BOLT
    assert plan.target.path.is_file()


def test_shot_beyond_the_track_end_and_bad_segment() -> None:
    data = _with(lambda d: d.update(target={"track": PACKAGE_PREFIX + BOLT}))
    data["shots"][2]["duration"] = 200
    with pytest.raises(PlanError, match=r"^plan\.yaml: shots\[2\]: ends at 220 s, after the end"):
        load_target(parse_plan(data, source="plan.yaml"))
    data["shots"][2]["duration"] = 5
    data["target"]["segment"] = 3
    with pytest.raises(PlanError, match=r"^plan\.yaml: target\.segment: .* has 1 segment"):
        load_target(parse_plan(data, source="plan.yaml"))
    data["target"] = {"track": PACKAGE_PREFIX + BOLT, "start_s": 1000}
    with pytest.raises(PlanError, match=r"^plan\.yaml: target\.start_s: beyond the end"):
        load_target(parse_plan(data, source="plan.yaml"))


def test_synthetic_target_is_as_long_as_the_plan_needs() -> None:
    plan = parse_plan(_with(lambda d: d["target"].update(start_s=2.0)))
    target = load_target(plan)
    assert target.origin == 60
    assert len(target.trajectory) == target.origin + plan.end_frame + 1


def test_yaml_syntax_error_names_file_and_line(tmp_path: Path) -> None:
    bad = tmp_path / "plan.yaml"
    bad.write_text("target:\n  synthetic: {seed: 1}\nshots: [\n  - a: b: c\n", encoding="utf-8")
    with pytest.raises(PlanError, match=rf"^{bad}:4:\d+: invalid YAML: "):
        load_plan(bad)


def test_yaml_duplicate_key_is_an_error(tmp_path: Path) -> None:
    bad = tmp_path / "plan.yml"
    bad.write_text(
        "target: {synthetic: {seed: 1}}\nshots:\n  - motion: orbit\n    shot: CU\n"
        "    start: 0\n    duration: 5\n    duration: 6\n",
        encoding="utf-8",
    )
    with pytest.raises(PlanError, match=rf"^{bad}:7:5: invalid YAML: duplicate key 'duration'"):
        load_plan(bad)


def test_json_errors(tmp_path: Path) -> None:
    bad = tmp_path / "plan.json"
    bad.write_text('{"target": {"synthetic": {"seed": 1}},\n "shots": [}\n', encoding="utf-8")
    with pytest.raises(PlanError, match=rf"^{bad}:2:12: invalid JSON: "):
        load_plan(bad)
    with pytest.raises(PlanError, match=r"no such plan file"):
        load_plan(tmp_path / "missing.yaml")
    empty = tmp_path / "empty.yaml"
    empty.write_text("", encoding="utf-8")
    with pytest.raises(PlanError, match=r"got nothing"):
        load_plan(empty)


def test_field_errors_carry_the_file_name(tmp_path: Path) -> None:
    bad = tmp_path / "plan.yaml"
    bad.write_text(
        "target: {synthetic: {seed: 1}}\nshots:\n  - {motion: orbitt, shot: CU, start: 0, "
        "duration: 5}\n",
        encoding="utf-8",
    )
    with pytest.raises(PlanError) as info:
        load_plan(bad)
    assert str(info.value) == f"{bad}: shots[0].motion: unknown 'orbitt' (did you mean 'orbit'?)"


def test_schema() -> None:
    schema = plan_schema()
    json.dumps(schema)  # JSON-serialisable
    assert schema["title"] == "uavcine cinematography plan"
    assert set(schema["required"]) == {"target", "shots"}
    assert schema["additionalProperties"] is False
    defs = schema["$defs"]
    motion = defs["MotionSpec"]
    titles = [alt.get("title") for alt in motion["oneOf"] if alt.get("type") == "object"]
    assert titles == [m.value for m in MotionType]
    orbit = next(alt for alt in motion["oneOf"] if alt.get("title") == "orbit")
    assert set(orbit["properties"]) == {
        "type",
        "distance",
        "altitude",
        "angular_speed",
        "start_angle",
    }
    assert orbit["properties"]["distance"]["default"] == 30.0
    chase = next(alt for alt in motion["oneOf"] if alt.get("title") == "chase")
    assert chase["properties"]["behind"]["type"] == "boolean"
    assert defs["CameraSpec"]["properties"]["focal_max"]["default"] == ZENMUSE_Z30.focal_max
    sigma = defs["NoiseSpec"]["properties"]["sigma"]
    assert [alt["type"] for alt in sigma["anyOf"]] == ["number", "array"]
    # Only JSON Schema's own words for bounds (pydantic can leak its "gt"/"le").
    keys: set[str] = set()

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            keys.update(node)
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    walk(schema)
    assert not keys & {"gt", "ge", "lt", "le"}
    coverage = defs["ShotSpec"]["properties"]["coverage"]["anyOf"][0]
    assert (coverage["exclusiveMinimum"], coverage["maximum"]) == (0, 1)
    assert orbit["properties"]["distance"]["maximum"] == 10_000


@pytest.mark.parametrize("name", ["plan-ride.yaml", "plan-synthetic.json"])
def test_examples_validate(name: str) -> None:
    plan = load_plan(EXAMPLES / name)
    assert isinstance(plan, Plan)
    assert plan.description
    assert len(plan.shots) >= 3
    if name.endswith(".yaml"):
        assert plan.target.track is not None and plan.target.track.startswith(PACKAGE_PREFIX)
        assert plan.target.path is not None and plan.target.path.is_file()


def test_module_docstring_example_is_a_valid_plan() -> None:
    import textwrap

    import yaml

    import uavcine.preflight.plans

    doc = uavcine.preflight.plans.__doc__ or ""
    block = doc.split(".. code-block:: yaml")[1].split("Conventions")[0]
    plan = parse_plan(yaml.safe_load(textwrap.dedent(block)))
    assert plan.shots[0].motion.motion_type is MotionType.CHASE
    assert plan.target.segment == 1 and plan.noise.sigma == 0.1


def test_target_max_gap_is_a_protocol_parameter() -> None:
    """target.max_gap_s: default and bounds from the parameter schema, and in the JSON Schema."""
    from uavcine.loop.params import PARAMS

    assert parse_plan(BASE).target.max_gap_s == PARAMS["max_gap_s"].default
    msg = _error(_with(lambda d: d["target"].update(max_gap_s=0)))
    assert msg == "plan.yaml: target.max_gap_s: must be in (0, 86400]: 0.0"
    target = plan_schema()["$defs"]["TargetSpec"]["properties"]
    assert "max_gap_s" in target

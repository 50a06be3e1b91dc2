"""Tests of uavcine.preflight.plan_check (the batch checker), uavcine.report.plan and
uavcine.cli.plans."""

from __future__ import annotations

import csv
import json
import math
import re
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from clirun import run_cli as _main
from uavcine.cli.plans import register
from uavcine.loop.simulation import simulate
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.constraints import max_focal_length
from uavcine.model.feasibility import AdaptiveRMax, FixedRMax
from uavcine.model.motions import Motion
from uavcine.model.shots import SHOT_TYPES, ShotType, focal_length_for_coverage
from uavcine.preflight.fixes import DEFAULT_MIN_DISTANCE_M, SCALE_RANGE, ShotContext, suggest_fix
from uavcine.preflight.plan_check import check_plan
from uavcine.preflight.plan_output import run_check_plan, write_check, write_timeline
from uavcine.preflight.plan_result import TIMELINE_COLUMNS, PlanCheck
from uavcine.preflight.plans import PlanError, load_plan, parse_plan
from uavcine.report.plan import fold_fixes, write_plan_report

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


#: The paper's reading (the plan format defaults to the tools', TOOL_DEFAULTS): most tests here
#: check the paper's closed loop.
PAPER = {"q_estimator": "causal", "rule": "paper", "tracker": "paper"}


def _plan(shots: list[dict[str, Any]], **sections: Any) -> dict[str, Any]:
    sections["estimator"] = {**PAPER, **sections.get("estimator", {})}
    return {"target": {"synthetic": {"seed": 11}}, "shots": shots, **sections}


WIDE_CALM = _plan(
    [
        {"name": "wide", "motion": {"type": "chase"}, "shot": "LS", "start": 0.5, "duration": 4},
        {"name": "side", "motion": "lts", "shot": "MS", "start": 4.5, "duration": 4},
    ],
    noise={"sigma": 0.01},
)
CU_NOISY = _plan(
    [{"name": "tight", "motion": {"type": "orbit"}, "shot": "CU", "start": 0.5, "duration": 4}],
    noise={"sigma": 1.0},
)
MIXED = _plan(
    [
        {"name": "chase", "motion": {"type": "chase"}, "shot": "MCU", "start": 0, "duration": 3},
        {"name": "orbit", "motion": {"type": "orbit", "angular_speed": 0.3}, "shot": "CU",
         "start": 3, "duration": 3},
        {"name": "over", "motion": {"type": "flyover", "pass_time": 2}, "coverage": 0.45,
         "start": 6.5, "duration": 3},
        {"name": "top", "motion": {"type": "vts", "altitude": 40}, "shot": "ELS", "start": 9.5,
         "duration": 2},
        {"name": "far", "motion": {"type": "lts", "distance": 120, "altitude": 10}, "shot": "CU",
         "start": 11.5, "duration": 2},
        {"name": "by", "motion": {"type": "flyby", "pass_time": 1.5}, "shot": "MS",
         "start": 13.5, "duration": 3},
    ],
    noise={"sigma": 0.15},
)  # fmt: skip


@cache
def _check(name: str) -> PlanCheck:
    data = {"wide": WIDE_CALM, "cu": CU_NOISY, "mixed": MIXED}[name]
    return check_plan(parse_plan(data, source=f"{name}.yaml"))


def _write(tmp_path: Path, name: str, data: dict[str, Any]) -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(data), encoding="utf-8")
    return path


# --- the timeline --------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["wide", "cu", "mixed"])
def test_timeline_is_consistent(name: str) -> None:
    check = _check(name)
    tl = check.timeline
    assert list(tl) == list(TIMELINE_COLUMNS)
    n = len(tl["frame"])
    assert all(len(v) == n for v in tl.values())
    fps = check.fps
    np.testing.assert_array_equal(tl["t_s"], tl["frame"] / fps)
    assert (tl["f_max_m"] >= 0).all() and (tl["f_s_m"] > 0).all()
    assert (tl["f_max_m"] > 0).mean() > 0.99  # f_max = 0 only with the target behind the camera
    np.testing.assert_allclose(tl["margin"], tl["f_max_m"] / tl["f_s_m"] - 1, rtol=1e-15)
    np.testing.assert_array_equal(tl["tracker_ok"], tl["f_s_m"] <= tl["f_max_m"])
    cam = ZENMUSE_Z30
    np.testing.assert_array_equal(
        tl["zoom_ok"], (tl["f_s_m"] >= cam.focal_min) & (tl["f_s_m"] <= cam.focal_max)
    )
    np.testing.assert_array_equal(tl["feasible"], tl["tracker_ok"] & tl["zoom_ok"])
    expected_reason = np.where(
        tl["feasible"],
        "ok",
        np.where(tl["zoom_ok"], "tracker", np.where(tl["tracker_ok"], "zoom", "both")),
    )
    np.testing.assert_array_equal(tl["reason"], expected_reason)
    np.testing.assert_allclose(
        tl["distance_m"],
        np.linalg.norm(np.column_stack([tl[f"x{i}_m"] for i in (1, 2, 3)]), axis=1),
    )
    for k, s in enumerate(SHOT_TYPES):
        np.testing.assert_array_equal((tl["feasible_mask"] >> k) & 1 == 1, tl[f"ok_{s.value}"])
    for row in range(0, n, 37):
        ok = [s.value for s in SHOT_TYPES if tl[f"ok_{s.value}"][row]]
        assert tl["tightest"][row] == (ok[-1] if ok else "")
    # A planned shot with a nominal coverage is judged like the same type in the feasible set.
    for s in SHOT_TYPES:
        rows = (tl["shot_type"] == s.value) & (tl["coverage"] == s.coverage)
        np.testing.assert_array_equal(tl["feasible"][rows], tl[f"ok_{s.value}"][rows])
    # Frames are consecutive within a shot and shots do not overlap.
    for shot in check.shots:
        frames = tl["frame"][tl["shot_index"] == shot.index]
        assert len(frames) == shot.frames
        assert (np.diff(frames) == 1).all()
        assert shot.start_s <= frames[0] / fps and frames[-1] / fps < shot.end_s
        assert shot.infeasible_frames == np.count_nonzero(
            ~tl["feasible"][tl["shot_index"] == shot.index]
        )


def test_same_closed_loop_as_simulate() -> None:
    """f_max and the ground truth are those of simulation.simulate on the same fixes."""
    check = _check("mixed")
    plan = check.plan
    tl = check.timeline
    config = plan.simulation_config()
    fps = check.fps
    for i, shot in enumerate(plan.shots):
        rows = tl["shot_index"] == i
        first = int(tl["frame"][rows][0])
        start, _ = shot.frames(fps)
        w0 = first - 3 - check.span_start
        w1 = int(tl["frame"][rows][-1]) + 1 - check.span_start
        motion = shot.motion.build()
        offset = (first - 3 - start) / fps

        class Shifted:
            def position(self, t: Any, motion: Motion = motion, offset: float = offset) -> Any:
                return motion.position(np.asarray(t) + offset)

        res = simulate(
            check.target_true[None, w0:w1],
            check.target_measured[None, w0:w1],
            check.uav_errors[None, w0:w1],
            Shifted(),  # type: ignore[arg-type]
            shot.coverage_value,
            config,
        )
        zoom = tl["zoom_ok"][rows]
        # simulate() clamps f to the lens, so its R_max (hence f_max) differs outside the range.
        np.testing.assert_allclose(res.f_max[0][zoom], tl["f_max_m"][rows][zoom], rtol=1e-12)
        np.testing.assert_array_equal(res.failure[0], tl["lost"][rows])
        np.testing.assert_allclose(
            res.x_plan, np.column_stack([tl[f"x{k}_m"][rows] for k in (1, 2, 3)])
        )


def test_warmup_frames_at_the_start_of_a_trajectory() -> None:
    check = check_plan(
        parse_plan(_plan([{"motion": "chase", "shot": "LS", "start": 0, "duration": 1}]))
    )
    assert check.shots[0].warmup_frames == 3
    assert check.timeline["frame"][0] == 3
    assert check.span_start == 0


def test_gnss_noise_and_fixed_rmax_run() -> None:
    data = _plan(
        [{"motion": "orbit", "shot": "MCU", "start": 1, "duration": 3}],
        noise={"model": "gnss", "sigma": [0.5, 0.5, 1.0]},
        estimator={"r_max": {"policy": "fixed", "radius_px": 100}, "q_estimator": "lookahead"},
    )
    check = check_plan(parse_plan(data))
    assert (check.timeline["r_max_px"] == 100.0).all()
    # The 10 Hz receiver's fix is held for three frames (and lags): the measurement repeats.
    steps = np.linalg.norm(np.diff(check.target_measured, axis=0), axis=1)
    assert np.mean(steps < 1e-9) == pytest.approx(2 / 3, abs=0.02)
    assert np.mean(np.linalg.norm(np.diff(check.target_true, axis=0), axis=1) < 1e-9) < 0.01


# --- summaries and fixes --------------------------------------------------------------------------


def test_exit_codes_on_constructed_plans(tmp_path: Path) -> None:
    assert run_check_plan(_write(tmp_path, "wide.json", WIDE_CALM), tmp_path / "w") == 0
    assert run_check_plan(_write(tmp_path, "cu.json", CU_NOISY), tmp_path / "c") == 1
    summary = json.loads((tmp_path / "c" / "summary.json").read_text())
    assert summary["exit_code"] == 1 and summary["feasible"] is False
    assert json.loads((tmp_path / "w" / "summary.json").read_text())["exit_code"] == 0
    with pytest.raises(PlanError):
        run_check_plan(_write(tmp_path, "bad.json", {"shots": []}), tmp_path / "b")


def test_intervals_cover_the_infeasible_frames() -> None:
    check = _check("mixed")
    tl = check.timeline
    for shot in check.shots:
        rows = tl["shot_index"] == shot.index
        t, bad = tl["t_s"][rows], ~tl["feasible"][rows]
        covered = np.zeros(len(t), dtype=bool)
        for iv in shot.intervals:
            inside = (t >= iv.start_s - 1e-9) & (t < iv.end_s - 1e-9)
            covered |= inside
            assert iv.infeasible_frames == np.count_nonzero(bad & inside) <= iv.frames
            assert iv.worst_margin == pytest.approx(np.min(tl["margin"][rows][inside]))
            assert sum(iv.counts.values()) == iv.infeasible_frames
            assert shot.start_s <= iv.start_s < iv.end_s <= shot.end_s + 1e-9
        np.testing.assert_array_equal(covered & bad, bad)


def test_merge_gap() -> None:
    plan = parse_plan(CU_NOISY)
    separate = check_plan(plan, merge_gap_s=0)
    merged = check_plan(plan, merge_gap_s=0.5)
    assert len(merged.shots[0].intervals) <= len(separate.shots[0].intervals)
    assert all(iv.frames == iv.infeasible_frames for iv in separate.shots[0].intervals)
    total = sum(iv.infeasible_frames for iv in merged.shots[0].intervals)
    assert total == merged.shots[0].infeasible_frames


def test_zoom_fix_is_the_closed_form_distance() -> None:
    """A CU from 120 m needs more than the lens's 129 mm: fly at the distance that gives 129 mm."""
    check = _check("mixed")
    far = next(s for s in check.shots if s.name == "far")
    assert far.infeasible_frames == far.frames
    (iv,) = far.intervals
    assert iv.counts["zoom"] > 0
    r, c = 1.0, ShotType.CU.coverage
    depth = 2 * r * ZENMUSE_Z30.focal_max / (c * ZENMUSE_Z30.height_px * ZENMUSE_Z30.pixel_height)
    z_hi = math.hypot(depth, r)  # exact silhouette: f_s = c H s_y sqrt(z^2 - R^2) / (2 R)
    assert z_hi == pytest.approx(96.92, abs=0.01)
    assert iv.fix.zoom_scales is not None
    assert iv.fix.zoom_scales[1] == pytest.approx(z_hi / 120.0, rel=1e-12)
    f_at = float(focal_length_for_coverage(c, z_hi, r, exact=True))
    assert f_at == pytest.approx(ZENMUSE_Z30.focal_max, rel=1e-12)
    if iv.counts["both"] == 0:
        assert iv.fix.distance_m == pytest.approx(z_hi, rel=1e-6)
    assert iv.fix.shot_type is not None and iv.fix.shot_type.rank < ShotType.CU.rank
    assert f"{z_hi:.1f} m" in iv.fix.note


def test_wide_shot_too_close_for_the_lens_needs_more_distance() -> None:
    top = next(s for s in _check("mixed").shots if s.name == "top")  # ELS from 40 m: 1.6 mm
    (iv,) = top.intervals
    assert iv.counts["zoom"] + iv.counts["both"] == iv.infeasible_frames == top.frames
    assert iv.fix.zoom_scales is not None and iv.fix.zoom_scales[0] > 1


def test_tracker_limit_is_distance_independent_to_first_order() -> None:
    """f_max / f_s does not depend on |x| to first order, for both R_max policies.

    f_max ~ R_max s F |x| / |q_perp| and f_s ~ c H s_y |x| / (2 R_t), so the ratio changes only
    through |q| / (F |x|) (the depth of the deviated target) and the silhouette's
    sqrt(|x|^2 - R_t^2) / |x|.
    """
    rng = np.random.default_rng(3)
    x = np.array([-28.28, 0.0, 10.0])
    q = rng.normal(size=(200, 3))  # ~1.7 m/s deviations: |q| / (F |x|) ~ 2e-3
    cam = ZENMUSE_Z30
    for policy in (AdaptiveRMax(), FixedRMax(200.0)):
        r = float(policy(ShotType.CU.coverage * cam.height_px / 2, cam.height_px))
        ratios = []
        for lam in (0.5, 1.0, 2.0):
            xs = lam * x
            f_max = max_focal_length(xs, q, fps=30, r_max=r, pixel_size=cam.pixel_size)
            f_s = focal_length_for_coverage(ShotType.CU.coverage, np.linalg.norm(xs), 1.0)
            ratios.append(f_max / f_s)
        bound = 2 * np.linalg.norm(q, axis=1) / (30 * 0.5 * np.linalg.norm(x)) + 1e-3
        assert (np.abs(ratios[0] / ratios[1] - 1) < bound).all()
        assert (np.abs(ratios[2] / ratios[1] - 1) < bound).all()


def test_tracker_fix_says_distance_does_not_help() -> None:
    check = _check("cu")
    (shot,) = check.shots
    assert shot.intervals
    for iv in shot.intervals:
        assert iv.reason == "tracker" and iv.worst_margin < 0
        fix = iv.fix
        assert fix.tolerance_m == pytest.approx(0.529, abs=1e-3)  # R_t R_max / r_px for CU
        assert fix.deviation_m > fix.tolerance_m
        if fix.distance_scale is None:
            assert "no camera distance fixes the tracker limit" in fix.note
            assert f"{SCALE_RANGE[0]:g}x to {SCALE_RANGE[1]:g}x" in fix.note
        else:
            assert "second-order" in fix.note


# --- files ---------------------------------------------------------------------------------------


def test_csv_and_parquet_round_trip(tmp_path: Path) -> None:
    check = _check("mixed")
    path = write_timeline(check.timeline, tmp_path / "t.csv")
    with path.open(encoding="utf-8", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(TIMELINE_COLUMNS)
    assert len(rows) == len(check.timeline["frame"])
    for i in range(0, len(rows), 101):
        row = rows[i]
        f_s, f_max, margin = (float(row[k]) for k in ("f_s_m", "f_max_m", "margin"))
        assert f_max > 0 and margin == pytest.approx(f_max / f_s - 1, rel=1e-12)
        assert row["feasible"] == (
            "true" if row["tracker_ok"] == row["zoom_ok"] == "true" else "false"
        )
        assert float(row["f_max_m"]) == check.timeline["f_max_m"][i]  # exact round trip
        assert int(row["feasible_mask"]) == check.timeline["feasible_mask"][i]

    import pyarrow.parquet as pq

    table = pq.read_table(write_timeline(check.timeline, tmp_path / "t.parquet"))
    assert table.column_names == list(TIMELINE_COLUMNS)
    np.testing.assert_array_equal(table["f_max_m"].to_numpy(), check.timeline["f_max_m"])
    assert table["feasible"].to_pylist() == check.timeline["feasible"].tolist()
    assert table["shot"].to_pylist() == check.timeline["shot"].tolist()


def test_outputs_are_deterministic(tmp_path: Path) -> None:
    plan = _write(tmp_path, "mixed.json", MIXED)
    for out in ("a", "b"):
        assert (
            run_check_plan(
                plan, tmp_path / out, timeline="timeline.parquet", report=write_plan_report
            )
            == 1
        )
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == ["map.png", "report.html", "summary.json", "timeline.parquet", "timeline.png"]
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    page = (tmp_path / "a" / "report.html").read_text(encoding="utf-8")
    assert "://" not in page and "<script" not in page and "<link" not in page
    assert page.count('src="data:image/png;base64,') == 2
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["plan"] == "mixed.json"
    assert [s["name"] for s in summary["shots"]] == ["chase", "orbit", "over", "top", "far", "by"]
    assert str(tmp_path) not in json.dumps(summary)


@pytest.mark.parametrize(("name", "code"), [("plan-ride.yaml", 1), ("plan-synthetic.json", 1)])
def test_examples_check(name: str, code: int, tmp_path: Path) -> None:
    check = check_plan(load_plan(EXAMPLES / name))
    assert check.exit_code == code
    assert all(s.frames > 0 for s in check.shots)
    if name == "plan-ride.yaml":
        reasons = {iv.reason for s in check.shots for iv in s.intervals}
        assert "tracker" in reasons  # the close-up orbit
        tele = next(s for s in check.shots if s.name == "telephoto")
        assert tele.infeasible_frames == tele.frames  # a CU from 110 m is beyond the lens
        paths = write_check(check, tmp_path, report=write_plan_report)
        assert paths["html"].stat().st_size > 10_000
        assert paths["timeline_png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    else:
        # RTK-grade fixes: only the overhead pass fails, where the gimbal's tilt rate (120 deg/s,
        # loop.dynamics) cannot keep the target centred and the tracker's box starts off centre.
        bad = {s.name for s in check.shots if s.infeasible_frames}
        assert bad == {"overhead"}
        assert {iv.reason for s in check.shots for iv in s.intervals} == {"tracker"}


def test_no_fix_flies_closer_than_the_minimum_safe_distance() -> None:
    """The ride's telephoto CU: the lens reaches f_s from 3.4 m, but no fix says under 5 m."""
    assert DEFAULT_MIN_DISTANCE_M >= 5.0
    check = check_plan(load_plan(EXAMPLES / "plan-ride.yaml"))
    for s in check.shots:
        for iv in s.intervals:
            z = iv.fix.planned_distance_m  # the median: zoom_scales[0] x the closest is >= min
            if iv.fix.distance_scale is not None:
                assert iv.fix.distance_m is not None
                assert iv.fix.distance_m >= DEFAULT_MIN_DISTANCE_M
            if iv.fix.zoom_scales is not None:
                assert iv.fix.zoom_scales[0] * z >= DEFAULT_MIN_DISTANCE_M * (1 - 1e-9)
            # The distances the note suggests (its tracker clause states the one-frame deviation
            # and the tolerance, lengths at the target rather than distances to it).
            distances = iv.fix.note.split("no camera distance fixes the tracker limit")[0]
            numbers = [
                float(v) for v in re.findall(r"(\d+(?:\.\d+)?) (?:to [\d.]+ )?m\b", distances)
            ]
            assert all(v >= DEFAULT_MIN_DISTANCE_M or v < 1.0 for v in numbers), iv.fix.note
    tele = next(s for s in check.shots if s.name == "telephoto")
    assert "(5.0 to 96.9 m, never under the 5 m safe distance)" in tele.intervals[0].fix.note


def test_min_distance_bounds_the_distance_fix() -> None:
    """A larger safe distance removes the scale candidates under it."""
    check = _check("mixed")
    far = next(s for s in check.shots if s.name == "far")
    (iv,) = far.intervals
    rows = check.timeline["shot_index"] == far.index
    x = np.stack([check.timeline[f"x{k}_m"][rows] for k in (1, 2, 3)], axis=-1)
    q = np.stack([check.timeline[f"q{k}_mps"][rows] for k in (1, 2, 3)], axis=-1)
    cam = check.plan.camera.build()
    cols = check.timeline
    masks = cols["feasible_mask"][rows]
    bad = ~cols["feasible"][rows]
    for min_d in (5.0, 110.0):
        ctx = ShotContext(ShotType.CU.coverage, cam, AdaptiveRMax(), 1.0, 30.0, True, min_d)
        fix = suggest_fix(x, q, masks, bad, iv.counts, ctx)
        if fix.zoom_scales is not None:
            assert fix.zoom_scales[0] * float(np.min(np.linalg.norm(x, axis=-1))) >= min_d * (
                1 - 1e-9
            )
        if fix.distance_m is not None:
            assert float(np.min(np.linalg.norm(x, axis=-1))) * fix.distance_scale >= min_d * (
                1 - 1e-9
            )
    assert fix.zoom_scales is None  # 110 m is past the 96.9 m where the lens still reaches f_s


def test_report_folds_repeated_fixes(tmp_path: Path) -> None:
    """The ride's portrait orbit under the paper's reading: a dozen tracker-limit intervals, one
    fix sentence in the page."""
    ride = load_plan(EXAMPLES / "plan-ride.yaml")
    data = ride.model_dump(exclude_unset=True)
    data["estimator"] = {**data["estimator"], **PAPER}
    check = check_plan(parse_plan(data, base_dir=EXAMPLES, source=ride.source))
    summary = check.summary()
    portrait = next(s for s in summary["shots"] if s["name"] == "portrait")
    groups = fold_fixes(portrait["intervals"])
    assert len(portrait["intervals"]) >= 10 and len(groups) < len(portrait["intervals"])
    assert sum(len(g.intervals) for g in groups) == len(portrait["intervals"])
    paths = write_check(check, tmp_path, report=write_plan_report)
    page = paths["html"].read_text(encoding="utf-8")
    assert page.count("no camera distance fixes the tracker limit") == 2  # portrait + telephoto
    assert re.search(r"reaches \d\.\d\d-\d\.\d\d m", page)


# --- CLI -----------------------------------------------------------------------------------------


def _app() -> typer.Typer:
    app = typer.Typer(add_completion=False, pretty_exceptions_enable=False)
    register(app)
    return app


def test_cli_check_plan_exit_codes(tmp_path: Path) -> None:
    runner = CliRunner()
    app = _app()
    ok = runner.invoke(
        app,
        [
            "check-plan",
            str(_write(tmp_path, "w.json", WIDE_CALM)),
            "--out",
            str(tmp_path / "w"),
            "--no-report",
        ],
    )
    assert ok.exit_code == 0, ok.output
    assert "feasible throughout" in ok.output
    bad = runner.invoke(
        app,
        [
            "check-plan",
            str(_write(tmp_path, "c.json", CU_NOISY)),
            "--out",
            str(tmp_path / "c"),
            "--no-report",
        ],
    )
    assert bad.exit_code == 1, bad.output
    words = " ".join(bad.output.split())  # rich wraps at the terminal width
    assert "tight" in words and "no camera distance fixes the tracker limit" in words
    assert (tmp_path / "c" / "timeline.csv").is_file()
    broken = runner.invoke(app, ["check-plan", str(_write(tmp_path, "x.json", {"shots": []}))])
    assert isinstance(broken.exception, PlanError)
    assert str(broken.exception) == f"{tmp_path / 'x.json'}: target: required"
    option = runner.invoke(app, ["check-plan", str(tmp_path / "w.json"), "--timeline", "t.txt"])
    assert isinstance(option.exception, ValueError)


def test_cli_plan_schema() -> None:
    result = CliRunner().invoke(_app(), ["plan-schema"])
    assert result.exit_code == 0
    assert json.loads(result.output)["title"] == "uavcine cinematography plan"


def test_through_the_main_entry_point(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """uavcine.cli.app.main: exit 2 with one line for bad input, 1 for an infeasible plan."""
    from uavcine.cli import app as cli

    bad = _write(
        tmp_path, "bad.json", _plan([{"motion": "orbitt", "shot": "CU", "start": 0, "duration": 1}])
    )
    with pytest.raises(SystemExit) as info:
        cli.main(["check-plan", str(bad)])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip()
    assert (
        err == f"uavcine: error: {bad}: shots[0].motion: unknown 'orbitt' (did you mean 'orbit'?)"
    )
    plan = _write(tmp_path, "cu.json", CU_NOISY)
    with pytest.raises(SystemExit) as info:
        cli.main(["check-plan", str(plan), "--out", str(tmp_path / "o"), "--no-report"])
    assert info.value.code == 1


@pytest.mark.parametrize(
    "module",
    [
        "preflight.plans",
        "preflight.plan_check",
        "preflight.plan_result",
        "preflight.plan_output",
        "report.plan",
        "onboard.monitor",
        "cli.plans",
    ],
)
def test_module_all_names_exist(module: str) -> None:
    import importlib

    mod = importlib.import_module(f"uavcine.{module}")
    assert [name for name in mod.__all__ if not hasattr(mod, name)] == []


# --- the front door: bad input is one line, exit code 2, nothing written -----------------------


def _one_line_error(err: str) -> str:
    assert err.startswith("uavcine: error: ") and err.count("\n") == 1, err
    return err.strip().removeprefix("uavcine: error: ")


@pytest.mark.parametrize(
    ("edit", "expected"),
    [
        (lambda d: d["shots"][0].update(duration=1.0e308), "shots[0].duration: must be <= 86400"),
        (lambda d: d["shots"][1].update(start=1.0e308), "shots[1].start: must be <= 86400"),
        (lambda d: d["target"].update(start_s=1e308), "target.start_s: must be <= 86400"),
        (lambda d: d["target"].update(radius=True), "target.radius: must be a number, not a"),
        (
            lambda d: d["shots"][0]["motion"].update(distance=1e300),
            "shots[0].motion.distance: must be <= 10000: 1e+300",
        ),
    ],
)
def test_check_plan_refuses_huge_values_at_their_field(
    edit: Any, expected: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = json.loads(json.dumps(WIDE_CALM))
    edit(data)
    plan = _write(tmp_path, "p.json", data)
    code, out, err = _main(capsys, "check-plan", str(plan), "--out", str(tmp_path / "o"))
    assert (code, out) == (2, "")
    assert _one_line_error(err).startswith(f"{plan}: {expected}")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("gap", ["inf", "nan", "-1", "1e308"])
def test_check_plan_merge_gap_must_be_finite(
    gap: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = _write(tmp_path, "p.json", WIDE_CALM)
    code, _, err = _main(
        capsys, "check-plan", str(plan), "--out", str(tmp_path / "o"), "--merge-gap", gap
    )
    assert code == 2
    assert _one_line_error(err).startswith("--merge-gap: must be a finite number of seconds")
    assert not (tmp_path / "o").exists()
    with pytest.raises(PlanError, match="merge_gap_s"):
        run_check_plan(plan, tmp_path / "o", merge_gap_s=float(gap))


def test_check_plan_billion_laughs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    for prev, name in zip("abcdefgh", "bcdefghi", strict=True):
        text += f"{name}: &{name} [{', '.join([f'*{prev}'] * 9)}]\n"
    plan = tmp_path / "lol.yaml"
    plan.write_text(text, encoding="utf-8")
    code, _, err = _main(capsys, "check-plan", str(plan), "--out", str(tmp_path / "o"))
    assert code == 2
    assert "aliases expand the document beyond" in _one_line_error(err)


@pytest.mark.parametrize("taken", ["summary.json", "timeline.csv", "report.html"])
def test_an_output_name_taken_by_a_folder_leaves_nothing_behind(
    taken: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = _write(tmp_path, "p.json", WIDE_CALM)
    out = tmp_path / "D"
    (out / taken).mkdir(parents=True)
    code, _, err = _main(capsys, "check-plan", str(plan), "--out", str(out))
    assert code == 2
    assert _one_line_error(err).startswith(f"--out {out / taken}: is a folder")
    assert sorted(p.name for p in out.iterdir()) == [taken]  # no file, no temporary folder
    assert not any((out / taken).iterdir())


def test_an_output_folder_that_is_a_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    plan = _write(tmp_path, "p.json", WIDE_CALM)
    (tmp_path / "F").write_text("mine", encoding="utf-8")
    code, _, err = _main(capsys, "check-plan", str(plan), "--out", str(tmp_path / "F"))
    assert code == 2
    assert _one_line_error(err) == f"--out {tmp_path / 'F'}: exists and is not a folder"
    assert (tmp_path / "F").read_text(encoding="utf-8") == "mine"


def test_a_failing_report_leaves_nothing_behind(tmp_path: Path) -> None:
    check = _check("wide")

    def broken(check: PlanCheck, folder: Path) -> dict[str, Path]:
        (folder / "timeline.png").write_bytes(b"half")
        raise RuntimeError("plotting failed")

    with pytest.raises(RuntimeError, match="plotting failed"):
        write_check(check, tmp_path / "new" / "out", report=broken)
    assert not (tmp_path / "new" / "out").exists()
    (tmp_path / "kept").mkdir()
    (tmp_path / "kept" / "summary.json").write_text("old", encoding="utf-8")
    with pytest.raises(RuntimeError):
        write_check(check, tmp_path / "kept", report=broken)
    assert [p.name for p in (tmp_path / "kept").iterdir()] == ["summary.json"]
    assert (tmp_path / "kept" / "summary.json").read_text(encoding="utf-8") == "old"


def test_check_plan_refuses_an_infinite_merge_gap() -> None:
    """The library entry point checks the gap itself (not only the CLI): one-line PlanError."""
    from uavcine.preflight.plans import PlanError

    with pytest.raises(PlanError, match=r"merge_gap_s: must be a finite number of seconds"):
        check_plan(load_plan(EXAMPLES / "plan-synthetic.json"), merge_gap_s=math.inf)


def test_cli_min_distance_bounds_every_fix(tmp_path: Path) -> None:
    """--min-distance 20: the telephoto's zoom fix starts at 20 m; a negative value: exit 2."""
    runner = CliRunner()
    plan = str(EXAMPLES / "plan-ride.yaml")
    out = runner.invoke(
        _app(), ["check-plan", plan, "--out", str(tmp_path / "a"), "--no-report",
                 "--min-distance", "20"],
    )  # fmt: skip
    assert out.exit_code == 1, out.output
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    tele = next(s for s in summary["shots"] if s["name"] == "telephoto")
    assert (
        "(20.0 to 96.9 m, never under the 20 m safe distance)"
        in tele["intervals"][0]["fix"]["note"]
    )
    bad = runner.invoke(_app(), ["check-plan", plan, "--min-distance", "-1"])
    assert bad.exit_code != 0
    assert not (tmp_path / "b").exists()


def test_govern_shows_what_the_drone_would_shoot() -> None:
    """--govern fixed is the plan itself (same focal lengths, same simulated losses); smooth
    widens the ride's close-ups and loses fewer frames there."""
    plan = load_plan(EXAMPLES / "plan-ride.yaml")
    fixed = check_plan(plan, govern="fixed")
    tl = fixed.timeline
    np.testing.assert_array_equal(tl["governed_lost"], tl["lost"])
    np.testing.assert_allclose(tl["governed_focal_m"], tl["focal_m"], rtol=1e-9)
    g = fixed.summary()["governor"]
    assert g["policy"] == "fixed" and g["all"]["switches_per_min"] == 0.0
    smooth = check_plan(plan, govern="smooth").summary()["governor"]
    portrait = [s.name for s in fixed.shots].index("portrait")
    s = smooth["shots"][portrait]
    assert s["fidelity"] < 1.0 and s["loss_rate"] < s["planned_loss_rate"]
    with pytest.raises(ValueError, match="--govern: unknown policy 'nope'"):
        check_plan(plan, govern="nope")

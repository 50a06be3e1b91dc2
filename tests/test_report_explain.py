"""Reports that explain themselves (issue 21): one colour per shot type, the plan timeline shows
the limit that decided each frame, fixes once per shot, the governed zoom on the pages and the
terminal, ``govern``'s page, the evaluation page's order and windows, the replay's lens shares.

The tests assert the facts a reader relies on (legends, labels, colours of the artists, what the
HTML says, where a link points), not pixels."""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.colors import to_hex, to_rgb
from matplotlib.text import Text
from PIL import Image
from rich.console import Console

from clirun import run_cli
from uavcine.cli.plans import print_check
from uavcine.experiments.evaluation import EvaluationConfig, EvaluationResult, run_evaluation
from uavcine.experiments.governor_eval import GovernorScore
from uavcine.model.feasibility import judge
from uavcine.model.motions import MotionType
from uavcine.model.shots import SHOT_TYPES, ShotType, focal_length_for_coverage
from uavcine.preflight.fixes import fix_note, planned_fmax
from uavcine.preflight.plan_check import PlanCheck, check_plan
from uavcine.preflight.plan_output import write_check
from uavcine.preflight.plans import load_plan
from uavcine.report import evaluation as evaluation_page
from uavcine.report import evaluation_figures as figures
from uavcine.report import palette
from uavcine.report.governed import plan_verdict, worse_sentence
from uavcine.report.governor import pareto_fig
from uavcine.report.governor_page import scenario_verdicts
from uavcine.report.kit import esc, palette_png, relative_link
from uavcine.report.plan import (
    BOTH_LIMITS,
    LENS_RANGE,
    OK,
    TRACKER_LIMIT,
    map_figure,
    shot_fixes,
    timeline_figure,
    type_reasons,
    write_plan_report,
)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
DEMO_FLIGHT = ROOT / "src" / "uavcine" / "data" / "flightlogs" / "mavic_pro.SRT"
DEMO_SUBJECT = EXAMPLES / "replay-subject.gpx"


@pytest.fixture(scope="module")
def ride() -> PlanCheck:
    """The ride's plan under the tools' defaults (tracker rule), governed by smooth: tracker-
    and lens-limited intervals both."""
    return check_plan(load_plan(EXAMPLES / "plan-ride.yaml"), govern="smooth")


# --- one colour per shot type ------------------------------------------------------------------


def test_palette_has_one_distinct_colour_per_shot_type() -> None:
    assert tuple(palette.SHOT_COLOURS) == SHOT_TYPES
    assert len({to_hex(c) for c in palette.SHOT_COLOURS.values()}) == len(SHOT_TYPES)
    assert palette.shot_colour("cu") == palette.SHOT_COLOURS[ShotType.CU]
    # Clear of the evaluation's F/P/R colours (same figure: scores.png), by a visible margin.
    for metric in ("tab:blue", "tab:orange", "tab:green"):
        for colour in palette.SHOT_COLOURS.values():
            assert np.abs(np.subtract(to_rgb(colour), to_rgb(metric))).max() > 60 / 255
    assert set(palette.POLICY_COLOURS) == {"fixed", "fallback", "probabilistic", "smooth", "oracle"}


def test_plan_figures_colour_shots_by_their_type(ride: PlanCheck) -> None:
    fig = timeline_figure(ride)
    bars = [c for c in fig.axes[0].collections if isinstance(c, PolyCollection)]
    assert [to_hex(b.get_facecolor()[0], keep_alpha=False) for b in bars] == [
        to_hex(palette.shot_colour(s.shot_type)) for s in ride.shots
    ]
    uav = {ln.get_label(): to_hex(ln.get_color()) for ln in map_figure(ride).axes[0].get_lines()}
    for s in ride.shots:
        label = f"UAV: {s.name} ({s.motion} {s.shot_type.value})"
        assert uav[label] == to_hex(palette.shot_colour(s.shot_type))


def test_noise_sweep_lines_take_the_shot_colours(result: EvaluationResult) -> None:
    fig = figures.scores_figure(result.to_json(), result.config.noise_sigma)
    colours = {
        ln.get_label().split(":")[0]: to_hex(ln.get_color())
        for ax in fig.axes[1:]
        for ln in ax.get_lines()
        if ":" in ln.get_label() and not ln.get_label().startswith("Mean")
    }
    assert colours and all(c == to_hex(palette.shot_colour(s)) for s, c in colours.items())


# --- the plan check ----------------------------------------------------------------------------


def test_type_reasons_agree_with_the_check_frame_by_frame(ride: PlanCheck) -> None:
    reasons = type_reasons(ride)
    for k, st in enumerate(SHOT_TYPES):
        np.testing.assert_array_equal(reasons[:, k] == OK, ride.timeline[f"ok_{st.value}"])
    assert {1, 2} <= set(np.unique(reasons).tolist())  # tracker- and lens-limited cells


def test_type_reasons_are_the_verdicts_judged_again_from_the_timeline(ride: PlanCheck) -> None:
    # The check carries each type's reason; judging every type again from the timeline's x, q
    # and boxes (what the report did before) must give the same reason at every frame.
    tl, est = ride.timeline, ride.plan.estimator
    config = ride.plan.simulation_config()
    cam = config.camera
    x = np.stack([tl["x1_m"], tl["x2_m"], tl["x3_m"]], axis=-1).astype(float)
    q = np.stack([tl["q1_mps"], tl["q2_mps"], tl["q3_mps"]], axis=-1).astype(float)
    box = np.stack([tl["box_u_px"], tl["box_v_px"]], axis=-1).astype(float)
    dist = np.asarray(tl["distance_m"], dtype=float)
    reasons = type_reasons(ride)
    for k, st in enumerate(SHOT_TYPES):
        f_s = focal_length_for_coverage(
            st.coverage, dist, ride.plan.target.radius, camera=cam, exact=est.exact_focal
        )
        kw = {"rule": est.rule, "box": box}
        f_max, _ = planned_fmax(x, q, st.coverage, cam, config.r_max, est.fps, **kw)
        tracker_ok, zoom_ok = judge(f_s, f_max, cam.focal_min, cam.focal_max)
        verdicts = [tracker_ok & zoom_ok, zoom_ok, tracker_ok]
        again = np.select(verdicts, [OK, TRACKER_LIMIT, LENS_RANGE], BOTH_LIMITS)
        np.testing.assert_array_equal(reasons[:, k], again)


def test_timeline_marks_the_limit_that_decided_each_infeasible_frame(ride: PlanCheck) -> None:
    fig = timeline_figure(ride)
    ax_band, ax_f = fig.axes[1], fig.axes[2]
    band = [t.get_text() for t in ax_band.get_legend().get_texts()]
    assert {"tracker limit (f_max < f_s)", "lens cannot reach f_s", "no frame judged"} <= set(band)
    assert "governed (smooth)" in band
    legend = " ".join(t.get_text() for t in ax_f.get_legend().get_texts())
    assert "P(failure) > 1/2" in legend and "outside the lens" in legend
    tl = ride.timeline
    tracker = np.isin(tl["reason"], ("tracker", "both"))
    lens = np.isin(tl["reason"], ("zoom", "both"))
    (tri,) = [ln for ln in ax_f.get_lines() if ln.get_marker() == "v"]
    (sq,) = [ln for ln in ax_f.get_lines() if ln.get_marker() == "s"]
    np.testing.assert_array_equal(tri.get_xdata(), tl["t_s"][tracker])
    np.testing.assert_array_equal(sq.get_xdata(), tl["t_s"][lens])
    # Every tracker-decided marker sits below that frame's f_s: the figure agrees with the verdict.
    assert np.all(np.asarray(tri.get_ydata()) < tl["f_s_m"][tracker] * 1e3)


def test_map_keeps_the_track_on_top_and_labels_readable(ride: PlanCheck) -> None:
    ax = map_figure(ride).axes[0]
    lines = ax.get_lines()
    target = next(ln for ln in lines if ln.get_label() == "target (true)")
    bad = [ln for ln in lines if to_hex(ln.get_color()) == to_hex(palette.INFEASIBLE)]
    assert bad and all(ln.get_zorder() < target.get_zorder() for ln in bad)
    markers = max(ln.get_zorder() for ln in lines)
    names = [t for t in ax.texts if t.get_text() in {s.name for s in ride.shots}]
    assert len(names) == len(ride.shots)
    assert all(t.get_bbox_patch() is not None and t.get_zorder() > markers for t in names)


def test_fix_note_says_what_makes_the_shot_infeasible() -> None:
    args = (None, None, 30.0, None, 0.01, 0.38, 1.10, 5, 0)
    tracker = fix_note(*args, rule="tracker")
    assert "previous box" in tracker and "prediction error" not in tracker
    # The paper's rule: the first-order numbers only when they explain the failure.
    assert "0.38 m" not in fix_note(*args, rule="paper")
    assert "reaches 1.50 m where the shot tolerates 1.10 m" in fix_note(
        None, None, 30.0, None, 0.01, 1.50, 1.10, 5, 0, rule="paper"
    )


def test_page_gives_each_shots_fix_once_and_the_governed_section(
    ride: PlanCheck, tmp_path: Path
) -> None:
    summary = ride.summary()
    page = write_check(ride, tmp_path, report=write_plan_report)["html"].read_text("utf-8")
    with_tracker = [
        s for s in summary["shots"] if any(iv["reason"] != "zoom" for iv in s["intervals"])
    ]
    rows = sum(len(s["intervals"]) for s in summary["shots"])
    assert rows > len(with_tracker)  # several intervals per shot ...
    assert page.count("no camera distance fixes the tracker limit") == len(with_tracker)  # once
    assert "prediction error" not in page
    for s in summary["shots"]:
        for clause in shot_fixes(s["intervals"]):
            assert page.count(esc(clause)) == 1
    assert "Governed: what the drone would shoot under smooth" in page
    verdict = plan_verdict(summary["governor"])
    assert verdict in page


def test_terminal_shows_the_governed_result(ride: PlanCheck) -> None:
    console = Console(record=True, width=200, file=io.StringIO())
    print_check(ride, console)
    text = console.export_text()
    assert "governed (smooth):" in text
    for s in ride.shots:
        assert re.search(rf"{s.name}: fidelity \d\.\d{{3}}, loss", text)


def test_the_verdict_says_plainly_when_governing_did_worse() -> None:
    assert worse_sentence("smooth", 0.150, 0.143, "fixed") == (
        "smooth lost the subject more often than fixed (0.150 vs 0.143): governing did worse here."
    )
    assert worse_sentence("smooth", 0.143, 0.143, "fixed") is None
    block = {"policy": "smooth", "shots": [], "all": {"loss_rate": 0.2, "planned_loss_rate": 0.1}}
    assert "governing did worse" in plan_verdict(block)


# --- govern ------------------------------------------------------------------------------------


def _score(losses: int, at_shot: int, switches: int) -> GovernorScore:
    return GovernorScore(1000, losses, at_shot, 0.0, switches, 1.0, 0.0)


def test_scenario_verdicts_name_a_policy_that_lost_more() -> None:
    cell = (ShotType.CU, MotionType.CHASE)
    results = {
        "canopy": {
            "fixed": {cell: _score(143, 1000, 0)},
            "smooth": {cell: _score(150, 600, 2)},
            "probabilistic": {cell: _score(120, 800, 40)},
        }
    }
    lines = scenario_verdicts(results)
    assert lines[0].startswith("canopy: probabilistic lost the subject least (0.120")
    assert "canopy: smooth lost the subject more often than fixed (0.150 vs 0.143)" in lines[1]


def test_pareto_labels_do_not_overlap_and_one_legend_serves_every_panel() -> None:
    cell = (ShotType.CU, MotionType.CHASE)
    # Near-identical points: the labels must still stand apart.
    scores = {p: {cell: _score(200 + k, 500 + k, k)} for k, p in enumerate(palette.POLICY_COLOURS)}
    fig = pareto_fig({"a": scores, "b": scores})
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    for ax in fig.axes:
        # The labels' text itself (an annotation's extent also spans its leader line).
        boxes = [Text.get_window_extent(t, renderer) for t in ax.texts]
        assert len(boxes) == len(scores)
        for i, a in enumerate(boxes):
            assert not any(a.overlaps(b) for b in boxes[i + 1 :])
        assert ax.get_legend() is None
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == list(scores)


def test_govern_writes_a_page_shows_progress_and_names_the_clips_policy(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    args = ["govern", "--scenario", "canopy", "--synthetic", "1", "--duration", "4",
            "--motion", "chase", "--clip-seconds", "4"]  # fmt: skip
    code, out, err = run_cli(
        capsys, *args, "--report", str(tmp_path / "rep"), "--mavlink", str(tmp_path / "z.tlog")
    )
    assert code == 0
    assert "govern: canopy, chase, CU (1/1 closed loops)" in err
    # Every policy was asked for: the clip is the recommended one's, not the list's first.
    assert "policy smooth" in err and "policy fallback" not in err
    assert "lost the subject least" in out
    page = (tmp_path / "rep" / "report.html").read_text("utf-8")
    assert "lost the subject least" in page and 'id="pareto.png"' in page
    assert page.index("lost the subject least") < page.index("<details><summary>parameters")
    code, _, err = run_cli(
        capsys, *args, "--video-policy", "probabilistic", "--mavlink", str(tmp_path / "p.tlog")
    )
    assert code == 0 and "policy probabilistic" in err
    code, _, err = run_cli(capsys, *args, "--video-policy", "nope")
    assert code == 2 and "--video-policy" in err


# --- replay ------------------------------------------------------------------------------------


def test_replay_tells_lens_shares_governed_zoom_and_its_clock(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    from uavcine.cli.replay import run_replay
    from uavcine.report.replay import timeline_figure as replay_timeline

    out = tmp_path / "r"
    code, text, _ = run_cli(
        capsys, "replay", str(DEMO_FLIGHT), "--target", str(DEMO_SUBJECT), "--camera",
        "mavic_pro", "--out", str(out), "--govern", "smooth", "--govern-shot", "MS",
    )  # fmt: skip
    assert code == 0
    assert "2.0x zoom" in text and "which shot type the distance flown gave" in text
    assert re.search(r"ELS: the lens frames it in \d+\.\d% of the frames, feasible", text)
    assert "feasible 44.9% of the frames" not in text
    assert "governed (smooth): smooth holds MS" in text
    page = (out / "report.html").read_text("utf-8")
    assert "lens frames it" in page and "Governed zoom schedule (smooth, MS requested)" in page
    assert re.search(r"<details><summary>all \d+ stretches</summary>", page)
    rep = run_replay(DEMO_FLIGHT, target=DEMO_SUBJECT, camera="mavic_pro")
    fig = replay_timeline(rep)
    assert fig.axes[2].get_xlabel().startswith("time on the log's clock [s]")
    assert "UTC-aligned" not in fig.axes[2].get_xlabel()


# --- the evaluation page -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def result() -> EvaluationResult:
    config = EvaluationConfig(
        tracks=(), synthetic=1, duration_s=20.0, sigma_sweep=(0.1, 0.5),
        motions=(MotionType.FLYOVER, MotionType.CHASE),
    )  # fmt: skip
    return run_evaluation(config)


def test_evaluation_page_gives_results_first_parameters_collapsed_last(
    result: EvaluationResult, tmp_path: Path
) -> None:
    page = evaluation_page.write_evaluation_report(result, tmp_path).read_text("utf-8")
    assert page.index('id="table1"') < page.index('id="figures"') < page.index('id="params"')
    params = page[page.index('id="params"') :]
    assert params.index("<details>") < params.index("<td>noise_sigma_m</td>")
    assert relative_link(tmp_path / "clip.mp4", tmp_path / "report") == "../clip.mp4"


def test_fmax_figures_show_a_short_window_and_keep_their_shading(
    result: EvaluationResult,
) -> None:
    camera = result.config.sim.camera
    for s in figures.load_samples(result):
        fig = figures.fmax_figure(s, "CU", "clip", camera)
        lo, hi = fig.axes[0].get_xlim()
        assert hi - lo <= figures.WINDOW_S + 0.1 < float(s.t[-1] - s.t[0])
        a, b = figures.window(s)
        events = s.failure | s.predicted
        width = b - a
        best = max(int(events[i : i + width].sum()) for i in range(s.t.size - width + 1))
        assert int(events[a:b].sum()) == best  # the busiest window
        # The page's 32-colour PNG keeps white and the prediction's shading apart.
        png = palette_png(fig, evaluation_page.PAGE_COLOURS)
        px = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).reshape(-1, 3)
        colours = np.unique(px, axis=0).astype(int)
        assert (colours == 255).all(axis=1).any()
        if s.predicted[a:b].any():
            shade = np.array(to_rgb(figures.PREDICTED_FILL)) * 255
            assert np.abs(colours - shade).max(axis=1).min() <= 8


def test_tracker_ground_truth_labels_and_a_narrow_paths_title(result: EvaluationResult) -> None:
    import dataclasses

    (s, *_) = figures.load_samples(result)
    assert s.truth == "offset > R_max"  # the geometric ground truth of this run
    tracked = dataclasses.replace(s, truth="the tracker lost the target")
    fig = figures.fmax_figure(tracked, "CU", "clip", result.config.sim.camera)
    labels = [
        t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()
    ]
    assert any("the tracker lost the target" in t for t in labels)
    assert not any("offset > R_max" in t for t in labels)
    # One panel (a single motion) is narrower than the title on one line: it wraps, uncropped.
    one = figures.paths_figure([tracked], "CU", "synthetic-cyclist-0-with-a-long-clip-name")
    canvas = FigureCanvasAgg(one)
    canvas.draw()
    box = one.get_tightbbox(canvas.get_renderer())
    assert box is not None
    assert box.x0 >= -0.01 and box.x1 <= one.get_figwidth() + 0.01
    assert box.y1 <= one.get_figheight() + 0.01


def test_the_scores_title_names_the_receivers_not_a_noise_level(result: EvaluationResult) -> None:
    doc = result.to_json()
    plain = figures.scores_figure(doc, result.config.noise_sigma).axes[0].get_title()
    assert plain.endswith(f"noise sigma = {result.config.noise_sigma:g} m")
    params = {k: v for k, v in doc["params"].items() if not k.startswith("noise_")}
    doc = {**doc, "params": {**params, "drone_receiver": "rtk", "subject_receiver": "phone"}}
    title = figures.scores_figure(doc, result.config.noise_sigma).axes[0].get_title()
    assert title.endswith("receivers rtk (drone), phone (subject)") and "sigma" not in title

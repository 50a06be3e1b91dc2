"""Tracker in the loop: the tracker ground truth, its agreement with the geometric one, video."""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from uavcine.experiments.evaluation import EvaluationConfig, run_evaluation
from uavcine.experiments.tracker_cell import clip_rois, track_cell, track_clip
from uavcine.experiments.tracker_eval import (
    TRACKER_GROUND_TRUTH,
    TrackerEvaluationResult,
    run_tracker_evaluation,
)
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import simulate
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.report.tracker_tables import print_agreement
from uavcine.report.video import (
    annotate_frame,
    check_video_path,
    write_tracking_video,
    write_video,
)
from uavcine.vision.render import Renderer

SIZE = (320, 180)  # a quarter of the default render: the same geometry, four times cheaper


def _config(noise: float, **kw: object) -> EvaluationConfig:
    """One 3 s synthetic cyclist, LTS, LS: 88 judged frames."""
    base: dict[str, object] = {
        "tracks": (),
        "synthetic": 1,
        "duration_s": 3.0,
        "motions": (MotionType.LTS,),
        "shots": (ShotType.LS,),
        "sigma_sweep": (),
        "noise_sigma": noise,
    }
    base.update(kw)
    return EvaluationConfig(**base)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def noisy(tmp_path_factory: pytest.TempPathFactory) -> tuple[TrackerEvaluationResult, Path]:
    video = tmp_path_factory.mktemp("video") / "clip.mp4"
    result = run_tracker_evaluation(_config(0.25), "kcf", render_size=SIZE, keep_video=True)
    assert result.video is not None
    write_tracking_video(video, result.video)
    return result, video


def test_no_noise_no_failures_and_the_ground_truths_agree() -> None:
    result = run_tracker_evaluation(_config(0.0), "mosse", render_size=SIZE)
    doc = result.to_json()
    geo = doc["agreement"]["geometric"]["all"]
    assert geo["frames"] == 87  # 91 frames, 88 decisions, the first only initialises
    assert geo["tracker_failure_rate"] == 0.0
    assert geo["geometric_failure_rate"] == 0.0
    assert geo["agreement"] == 1.0
    assert doc["failure_rate"] == {"LS": 0.0}
    assert doc["mean"]["tp"] + doc["mean"]["fn"] == 0


def test_large_noise_makes_the_tracker_fail() -> None:
    result = run_tracker_evaluation(_config(2.0), "kcf", render_size=SIZE)
    geo = result.to_json()["agreement"]["geometric"]["all"]
    # 2 m per axis: the target's image jumps by several ROI radii every frame.
    assert geo["tracker_failure_rate"] > 0.8
    assert geo["geometric_failure_rate"] > 0.5


def test_json_has_the_geometric_keys_plus_agreement(noisy) -> None:
    result, _ = noisy
    doc = result.to_json()
    reference = run_evaluation(_config(0.25)).to_json()
    assert set(doc) == set(reference) | {"agreement"}
    assert list(doc)[-1] == "agreement"
    for key in ("by_shot", "by_motion", "by_shot_motion", "mean", "positive_feasible"):
        assert json.dumps(doc[key], sort_keys=True).count(":") == json.dumps(
            reference[key], sort_keys=True
        ).count(":")  # same nesting and keys
    assert set(doc["params"]) == set(reference["params"]) | {"tracker", "geometric_ground_truth"}
    assert doc["params"]["ground_truth"] == TRACKER_GROUND_TRUTH
    assert doc["params"]["tracker"]["name"] == "kcf"
    assert doc["params"]["tracker"]["render_size"] == list(SIZE)
    # The geometric readings are kept (same judged frames), next to the tracker ones.
    assert {"causal/geometric", "causal/tracker", "oracle/tracker"} <= set(doc["variants"])
    agreement = doc["agreement"]
    assert set(agreement) == {"tracker", "geometric_ground_truth", "unjudged_frames", "geometric",
                              "jump"}  # fmt: skip
    row = agreement["geometric"]["by_shot"]["LS"]
    n = row["both_fail"] + row["geometric_only"] + row["tracker_only"] + row["neither"]
    assert (
        n
        == row["frames"]
        == doc["mean"]["tp"] + doc["mean"]["fp"] + doc["mean"]["tn"] + doc["mean"]["fn"]
    )
    assert row["agreement"] == pytest.approx((row["both_fail"] + row["neither"]) / n, abs=1e-6)
    # The tracker ground truth's failure rate is the one the main table reports.
    assert doc["failure_rate"]["LS"] == pytest.approx(row["tracker_failure_rate"], abs=1e-6)
    json.dumps(doc, allow_nan=False)  # JSON-ready


def test_geometric_cells_match_run_evaluation_on_the_judged_frames(noisy) -> None:
    result, _ = noisy
    reference = run_evaluation(_config(0.25))
    ours = result.cells[("causal", "geometric")][(ShotType.LS, MotionType.LTS)]
    theirs = reference.cells[("causal", "geometric")][(ShotType.LS, MotionType.LTS)]
    # Same loop, one frame fewer (the tracker's initialisation frame is not judged).
    n_ours, n_theirs = (c.tp + c.fp + c.tn + c.fn for c in (ours, theirs))
    assert n_ours == n_theirs - 1
    assert abs(ours.tp - theirs.tp) + abs(ours.fn - theirs.fn) <= 1


def test_tables_print(noisy, capsys) -> None:
    from rich.console import Console

    from uavcine.report.tables import print_evaluation

    result, _ = noisy
    console = Console(width=120, record=True)
    print_evaluation(result, console)
    print_agreement(result, console)
    text = console.export_text()
    assert "ground truth: tracker" in text
    assert "Ground truths against the kcf tracker" in text


def test_the_video_is_written_and_readable(noisy) -> None:
    _, video = noisy
    cap = cv2.VideoCapture(str(video))
    try:
        assert cap.isOpened()
        frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
        ok, frame = cap.read()
    finally:
        cap.release()
    assert frames == 88
    assert ok and frame.shape == (SIZE[1], SIZE[0], 3)
    assert not [p for p in video.parent.iterdir() if p.name != video.name]  # no temporary left


def test_gif_via_pillow(tmp_path: Path) -> None:
    from PIL import Image

    frames = [np.full((36, 64, 3), 40 * i, np.uint8) for i in range(5)]
    out = write_video(tmp_path / "a.gif", iter(frames), 30.0)
    with Image.open(out) as im:
        # 30 fps is not a whole number of 1/100 s: frames dropped to 25 fps (gif_timing)
        assert im.n_frames == 4
        assert im.info["duration"] == 40
        assert im.size == (64, 36)


@pytest.mark.parametrize("name", ["v.mp4", "v.gif"])
def test_nothing_half_written_when_writing_fails(tmp_path: Path, name: str) -> None:
    def frames():
        for i in range(3):
            yield np.full((36, 64, 3), i, np.uint8)
        raise RuntimeError("renderer died")

    with pytest.raises(RuntimeError, match="renderer died"):
        write_video(tmp_path / name, frames(), 30.0)
    assert list(tmp_path.iterdir()) == []
    # An existing file is left as it was.
    (tmp_path / name).write_bytes(b"old")
    with pytest.raises(ValueError, match="one size"):
        write_video(tmp_path / name, [frames_of((36, 64)), frames_of((18, 32))], 30.0)
    assert (tmp_path / name).read_bytes() == b"old"
    assert sorted(os.listdir(tmp_path)) == [name]


def frames_of(shape: tuple[int, int]) -> np.ndarray:
    return np.zeros((*shape, 3), np.uint8)


def test_bad_arguments_fail_before_any_rendering(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="must end in"):
        check_video_path(tmp_path / "v.avi")  # the CLI checks it before the run
    with pytest.raises(ValueError, match="unknown tracker"):
        run_tracker_evaluation(_config(0.0), "goturn")
    with pytest.raises(ValueError, match="reinit"):
        run_tracker_evaluation(_config(0.0), "kcf", reinit="never")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="workers"):
        run_tracker_evaluation(_config(0.0), "kcf", workers=0)
    with pytest.raises(ValueError, match="no frames"):
        write_video(tmp_path / "v.mp4", [], 30.0)
    assert list(tmp_path.iterdir()) == []


def test_track_cell_tracks_the_loop_it_is_given() -> None:
    """The loop is run once, by the caller; its cameras are the renders' (no second loop)."""
    config = _config(0.25)
    clips = config.clips()
    p = np.stack([c.position for c in clips])
    zt, zu, lag = config.noise(clips)
    sim = config.sim
    loop = simulate(p, p + lag + 0.25 * zt, 0.25 * zu, protocol_motion(MotionType.LTS, 3.0),
                    ShotType.LS.coverage, sim)  # fmt: skip
    renderer = Renderer(sim.camera, SIZE)
    cell = track_cell("mosse", loop, p, sim, renderer=renderer)
    assert cell.loop is loop
    assert cell.failure.shape == cell.judged.shape == loop.focal_length.shape
    assert not cell.judged[:, 0].any() and cell.judged[:, 1:].any()
    with pytest.raises(ValueError, match="'true_positions' must have shape"):
        track_cell("mosse", loop, p[:, 1:], sim, renderer=renderer)


def test_workers_give_the_same_numbers() -> None:
    config = _config(0.25, motions=(MotionType.LTS, MotionType.CHASE))
    one = run_tracker_evaluation(config, "kcf", render_size=SIZE)
    two = run_tracker_evaluation(config, "kcf", render_size=SIZE, workers=2)
    assert json.dumps(one.to_json(), sort_keys=True) == json.dumps(two.to_json(), sort_keys=True)


def test_report_accepts_the_tracker_result(noisy, tmp_path: Path) -> None:
    from uavcine.report.evaluation import write_evaluation_report

    result, _ = noisy
    index = write_evaluation_report(result, tmp_path / "report")
    assert index.is_file()


# --- track_clip's protocol, with a scripted tracker (no OpenCV) ---------------------------------


class Scripted:
    """A tracker that returns a box on the target except on the frames it is told to lose."""

    name = "scripted"

    def __init__(self, truth: np.ndarray, lose: set[int]) -> None:
        self.truth, self.lose, self.frame, self.inits = truth, lose, -1, []

    def init(self, frame: np.ndarray, roi: np.ndarray) -> None:
        self.frame = int(frame[0, 0, 0])
        self.inits.append(self.frame)

    def update(self, frame: np.ndarray) -> tuple[bool, tuple[float, ...]]:
        self.frame = int(frame[0, 0, 0])
        box = self.truth[self.frame] + (0 if self.frame not in self.lose else [50, 0, 0, 0])
        return True, tuple(float(v) for v in box)


def _scripted_run(reinit: str, lose: set[int], visible: np.ndarray | None = None):
    n = 8
    truth = np.tile([10.0, 10.0, 20.0, 20.0], (n, 1))
    seen = np.ones(n, bool) if visible is None else visible
    truth[~seen] = np.nan
    frames = (np.full((4, 4, 3), i, np.uint8) for i in range(n))
    trk = Scripted(truth, lose)
    return trk, track_clip(trk, frames, truth, seen, reinit=reinit)  # type: ignore[arg-type]


def test_reinit_same_judges_every_frame_after_the_first() -> None:
    trk, run = _scripted_run("same", {3, 4})
    assert run.judged.tolist() == [False] + [True] * 7
    assert np.flatnonzero(run.failed).tolist() == [3, 4]
    assert trk.inits == [0, 3, 4]  # re-detected on the failing frame itself
    assert np.isfinite(run.rois[3]).all() and run.rois[3][0] == 60.0  # the lost box is kept


def test_reinit_next_leaves_the_reinitialisation_frames_unjudged() -> None:
    trk, run = _scripted_run("next", {3})
    assert run.judged.tolist() == [False, True, True, True, False, True, True, True]
    assert trk.inits == [0, 4]
    assert np.flatnonzero(run.failed).tolist() == [3]


def test_an_unseen_target_is_a_judged_failure_until_it_reappears() -> None:
    seen = np.array([True, True, False, False, True, True, True, True])
    trk, run = _scripted_run("same", set(), seen)
    assert np.flatnonzero(run.failed).tolist() == [2, 3]
    assert run.judged.tolist() == [False, True, True, True, False, True, True, True]
    assert trk.inits == [0, 4]


def test_clip_rois_and_annotation() -> None:
    roi = np.array([[-10.0, 5.0, 30.0, 20.0], [600.0, 300.0, 100.0, 100.0], [1, 1, 2, 2]])
    out = clip_rois(roi, np.array([True, True, False]), (640, 360))
    assert out[0].tolist() == [0.0, 5.0, 20.0, 20.0]
    assert out[1].tolist() == [600.0, 300.0, 40.0, 60.0]
    assert np.isnan(out[2]).all()
    image = np.zeros((36, 64, 3), np.uint8)
    drawn = annotate_frame(
        image, tracked_roi=np.array([10.0, 10, 10, 10]), true_roi=np.full(4, np.nan), r_max_px=8.0,
        status="failed", text="x",
    )  # fmt: skip
    assert drawn.any() and not image.any()  # drawn on a copy


def test_report_of_a_tracker_run_has_the_agreement_and_the_video(
    noisy: tuple[TrackerEvaluationResult, Path], tmp_path: Path
) -> None:
    from uavcine.report.evaluation import write_evaluation_report
    from uavcine.report.evaluation_figures import fmax_figure, load_samples
    from uavcine.report.kit import relative_link

    result, video = noisy
    index = write_evaluation_report(result, tmp_path / "r", video=video)
    page = index.read_text(encoding="utf-8")
    assert 'id="agreement"' in page and "kcf tracker" in page
    block = result.agreement_json()["geometric"]["all"]  # type: ignore[index]
    assert f'<td class="num">{block["frames"]}</td>' in page
    # Outside the report folder: relative to the page, so that it opens from anywhere.
    rel = relative_link(video, tmp_path / "r")
    assert rel.startswith("../") and f'href="{rel}"' in page
    assert (tmp_path / "r" / rel).resolve() == video.resolve()
    # The tracker ground truth is the tracker's loss, not the geometric offset > R_max.
    samples = load_samples(result)
    assert samples and all(s.truth == "the tracker lost the target" for s in samples)
    fig = fmax_figure(samples[0], "CU", "clip", result.config.sim.camera)
    legends = [
        t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()
    ]
    assert any("the tracker lost the target" in t for t in legends)
    assert not any("offset > R_max" in t for t in legends)

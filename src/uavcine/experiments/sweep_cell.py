"""One sweep cell: its clips, its noise, its closed loop and its scores (the task a worker runs).

Randomness never comes from worker state. The noise draws are those of
:func:`uavcine.experiments.evaluation.run_evaluation`: each clip's from
``SeedSequence([seed, crc32(clip name)])`` (common random numbers: every cell sees the same
draws, scaled by its sigma, so differences between cells are not noise), or, with
``common_random_numbers: false``, each cell's from a seed derived from the sweep seed and its
cell id (:attr:`uavcine.experiments.sweep_spec.Cell.noise_seed`).

Tracker ground truth (``tracker: kcf``, ``csrt``, ``mosse``, ``medianflow``, ``mil``): each
judged frame of the cell's closed loop is rendered with the camera the loop used and an OpenCV
tracker runs through the clip (:func:`uavcine.experiments.tracker_cell.track_cell`, given that
loop: it is not run twice); its failures replace the geometric ``failure`` and only its judged
frames are scored. It follows the paper's placement and the protocol's motion, so it needs
``placement: ulm`` and ``distance: 30``, and it costs milliseconds per frame (use few, short
clips). The views show the sweep's ``data.scene`` (:func:`uavcine.vision.scenes.make_renderer`:
the sphere, or the 3D scene of the ``render`` extra, 4-7x slower).
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from uavcine.experiments.metrics import Confusion, average_precision, roc_auc
from uavcine.experiments.sweep_data import DataSettings
from uavcine.experiments.sweep_spec import PARAMETERS, PROTOCOL_DISTANCE, Cell, SweepError
from uavcine.experiments.tracker_cell import track_cell
from uavcine.loop.estimator_loop import EstimatorScores
from uavcine.loop.judging import judge_state
from uavcine.loop.loop_state import LoopState, estimate_loop
from uavcine.loop.protocol import Clip, cut_clips, default_tracks, unit_noise
from uavcine.loop.simulation import ClosedLoopResult, SimulationConfig
from uavcine.model.camera import Camera
from uavcine.model.motions import Motion, MotionType, make_motion
from uavcine.model.shots import ShotType
from uavcine.sources.tracks import TrackWarning
from uavcine.util.extras import require
from uavcine.util.validation import FloatArray
from uavcine.vision.scenes import SceneRenderer, make_renderer

__all__ = [
    "JUDGED_PARAMS",
    "PROB_EDGES",
    "RATIO_EDGES",
    "TRACKER_RENDER_SIZE",
    "loop_key",
    "run_cell",
    "run_cells",
    "sweep_motion",
]

#: Histogram bins of the scores (for PR/ROC curves pooled over cells): log10(f / f_max) in
#: steps of 0.025 over [-3, 3], and log10(p / (1 - p)) of P(failure) in steps of 0.1 over
#: [-12, 12], each with an underflow and an overflow bin (0 and +inf land there). Both rules'
#: thresholds (f / f_max = 1, p = 0.5) are bin edges.
RATIO_EDGES = np.linspace(-3.0, 3.0, 241)
PROB_EDGES = np.linspace(-12.0, 12.0, 241)

#: Size (W, H) [px] of the views the tracker ground truth renders.
TRACKER_RENDER_SIZE = (640, 360)


def sweep_motion(
    motion_type: MotionType | str, duration_s: float, distance: float = PROTOCOL_DISTANCE
) -> Motion:
    """The protocol's motion (:func:`uavcine.loop.protocol.protocol_motion`) at another
    distance.

    Every length (distance, altitude, lateral and start offsets) is scaled by
    ``distance / 30``; times and the orbit's angular speed are kept. ``distance = 30`` gives
    the protocol's motion exactly.
    """
    mt = motion_type if isinstance(motion_type, MotionType) else MotionType.parse(motion_type)
    k = distance / PROTOCOL_DISTANCE
    half = duration_s / 2
    params: dict[MotionType, dict[str, float]] = {
        MotionType.LTS: {"distance": 30.0 * k, "altitude": 10.0 * k},
        MotionType.VTS: {"altitude": 30.0 * k},
        MotionType.FLYOVER: {"altitude": 20.0 * k, "start_offset": -40.0 * k, "pass_time": half},
        MotionType.FLYBY: {
            "altitude": 10.0 * k,
            "lateral_offset": 18.0 * k,
            "start_offset": -40.0 * k,
            "pass_time": half,
        },
        MotionType.CHASE: {"distance": 30.0 * k, "altitude": 10.0 * k},
        MotionType.ORBIT: {"distance": 30.0 * k, "altitude": 10.0 * k, "angular_speed": 0.1},
    }
    return make_motion(mt, **params[mt])


@lru_cache(maxsize=8)
def _clips(
    track: str, track_path: str | None, fps: float, data: DataSettings, seed: int
) -> tuple[tuple[str, ...], FloatArray]:
    """Clip names and true positions (C, N, 3) [m] (cached per worker process)."""
    if track == "synthetic":
        tracks: tuple[Path, ...] = ()
    elif track in ("shipped", "all"):
        tracks = default_tracks()
    else:
        if track_path is None:
            raise SweepError(f"no such track file {track!r}")
        tracks = (Path(track_path),)
    synthetic = data.synthetic if track in ("synthetic", "all") else 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TrackWarning)  # a truncated shipped file; known
        clips = cut_clips(
            tracks,
            fps=fps,
            duration_s=data.duration_s,
            clips_per_track=data.clips_per_track,
            synthetic=synthetic,
            seed=seed,
        )
    positions = np.stack([c.position for c in clips])
    positions.setflags(write=False)
    return tuple(c.name for c in clips), positions


@lru_cache(maxsize=8)
def _noise(
    track: str,
    track_path: str | None,
    fps: float,
    data: DataSettings,
    seed: int,
    noise_model: str,
    noise_seed: int,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Unit noise draws (target, UAV, hold lag), each (C, N, 3): those of run_evaluation."""
    names, positions = _clips(track, track_path, fps, data, seed)
    clips = [Clip(n, positions[i]) for i, n in enumerate(names)]
    out = unit_noise(clips, fps=fps, noise_model=noise_model, seed=noise_seed)
    for a in out:
        a.setflags(write=False)
    return out


def _bins(values: FloatArray, edges: FloatArray) -> np.ndarray:
    """Bin index of each value: 0 below edges[0] (and -inf), len(edges) at or above the last."""
    return np.searchsorted(edges, values, side="right")


def _logit10(p: FloatArray) -> FloatArray:
    with np.errstate(divide="ignore"):
        out: FloatArray = np.log10(p) - np.log10(1.0 - p)
    return out


def _histogram(score: FloatArray, labels: np.ndarray, edges: FloatArray) -> tuple[list[int], ...]:
    idx = _bins(score.ravel(), edges)
    y = labels.ravel()
    size = edges.size + 1
    pos = np.bincount(idx[y], minlength=size)
    neg = np.bincount(idx[~y], minlength=size)
    return [int(v) for v in pos], [int(v) for v in neg]


def _scores(c: Confusion, prefix: str) -> dict[str, Any]:
    s = c.scores()
    return {
        f"{prefix}_tp": c.tp,
        f"{prefix}_fp": c.fp,
        f"{prefix}_tn": c.tn,
        f"{prefix}_fn": c.fn,
        f"{prefix}_precision": s.precision,
        f"{prefix}_recall": s.recall,
        f"{prefix}_f1": s.f1,
    }


@lru_cache(maxsize=2)
def _renderer(camera: Camera, size: tuple[int, int], scene: str) -> SceneRenderer:
    """The tracker ground truth's renderer (one per worker process); OpenCV on one thread."""
    with require("vision"):
        import cv2

    cv2.setNumThreads(1)  # one thread per worker, like BLAS
    return make_renderer(scene, camera, size)


def _tracker_failures(
    tracker: str,
    loop: ClosedLoopResult,
    positions: FloatArray,
    sim: SimulationConfig,
    scene: str,
) -> tuple[np.ndarray, np.ndarray]:
    """The tracker's failures and judged frames (C, M) in the cell's own closed loop."""
    renderer = _renderer(sim.camera, TRACKER_RENDER_SIZE, scene)
    tracked = track_cell(tracker, loop, positions, sim, renderer=renderer)
    return np.asarray(tracked.failure, dtype=bool), np.asarray(tracked.judged, dtype=bool)


#: Parameters only the judgement reads (:func:`uavcine.loop.judging.judge_state`): cells that
#: differ in nothing else share one pass of the loop and its estimator (:func:`run_cells`).
JUDGED_PARAMS = ("shot", "rule", "w", "p_threshold")


def loop_key(cell: Cell) -> tuple[Any, ...] | None:
    """What a cell's loop state depends on (cells with equal keys share it); None for a cell
    with a tracker's ground truth, which films its own shot."""
    p = cell.params
    if p["tracker"] is not None:
        return None
    own = tuple(sorted((k, repr(v)) for k, v in p.items() if k not in JUDGED_PARAMS))
    loop = tuple(sorted((k, repr(v)) for k, v in (cell.loop or {}).items()))
    return own, repr(cell.spec), cell.data, cell.seed, cell.noise_seed, cell.track_path, loop


def run_cell(cell: Cell) -> dict[str, Any]:
    """Simulate one cell and score it: a flat row of
    :func:`uavcine.experiments.sweep_store.results_schema` (runs on a worker).

    The row has the cell's parameters, the confusion counts and scores of the yes/no rule
    Eq (1) (``eq1_*``: f > f_max with the estimator's q) and of the probabilistic rule
    (``prob_*``: P(failure) > p_threshold), the tie-aware ROC AUC and average precision of the
    scores f / f_max (``*_ratio``) and P(failure) (``*_prob``), the calibration (mean P and
    Brier score), the RMS error of the predicted position, and the score histograms (bins
    :data:`RATIO_EDGES`, :data:`PROB_EDGES`) that pool into PR/ROC curves over cells.
    """
    return run_cells([cell])[0]


def run_cells(cells: Sequence[Cell]) -> list[dict[str, Any]]:
    """:func:`run_cell` of cells that share a :func:`loop_key` (one task): the loop and its
    estimator run once, each cell is judged on that state with its shot, rule and radius."""
    if len({loop_key(c) for c in cells}) != 1 or (len(cells) > 1 and loop_key(cells[0]) is None):
        raise ValueError("run_cells: the cells do not share one loop")
    first = cells[0]
    p = first.params
    fps = float(p["fps"])
    names, positions = _clips(p["track"], first.track_path, fps, first.data, first.seed)
    z_target, z_uav, lag = _noise(
        p["track"], first.track_path, fps, first.data, first.seed, p["noise_model"],
        first.noise_seed,
    )  # fmt: skip
    sigma = float(p["noise_sigma"])
    sim = _config(first)
    motion = sweep_motion(p["motion"], first.data.duration_s, float(p["distance"]))
    state = estimate_loop(
        positions,
        positions + lag + sigma * z_target,
        sigma * z_uav,
        motion,
        sim,
        {p["estimator"]: first.spec},
        sigma=sigma,
        uav_sigma=0.0 if sim.uav_noise == "rule" else sigma,  # as the evaluation counts it
        placement=p["placement"],
    )[p["estimator"]]
    return [_row(c, state, len(names), positions) for c in cells]


def _config(cell: Cell) -> SimulationConfig:
    """The cell's loop parameters and the sweep's loop section, through the one builder."""
    p = cell.params
    # The tracker-aware rule judges with the ground-truth tracker's calibrated reach; with the
    # geometric ground truth (and for the paper's rule) the radius is the paper's w k r.
    tracker_reach = p["rule"] == "tracker" and p["tracker"] is not None
    values = {n: p[n] for n in ("fps", "rule", "dynamics", "ground_truth", "w")}
    return SimulationConfig.from_params(
        {
            **values,
            **(cell.loop or {}),
            "q_estimator": p["q_estimator"] or "causal",
            "tracker": p["tracker"] if tracker_reach else "paper",
        }
    )


def _row(cell: Cell, state: LoopState, clips: int, positions: FloatArray) -> dict[str, Any]:
    """The cell's row (:func:`run_cell`) from the loop state it shares."""
    p = cell.params
    sim = _config(cell)
    coverage = ShotType.parse(p["shot"]).coverage
    verdict = judge_state(state, coverage, rule=sim.rule, r_max=sim.r_max)
    scores = EstimatorScores.of(verdict, float(p["p_threshold"]))
    failure = scores.result.failure
    judged = np.ones(failure.shape, dtype=bool)
    if p["tracker"] is not None:
        # The paper's placement (sweep_spec checks it): the loop the tracker films is the one
        # whose scores its failures judge, run once.
        failure, judged = _tracker_failures(
            p["tracker"], scores.result, positions, sim, cell.data.scene
        )
    # Score the judged frames (all of them for the geometric ground truth).
    failure = failure[judged]
    predicted = scores.result.predicted_failure[judged]
    ratio, p_fail = scores.ratio[judged], scores.p_fail[judged]
    eq1 = Confusion.from_arrays(predicted, failure)
    prob = Confusion.from_arrays(p_fail > scores.p_threshold, failure)
    frames = int(failure.size)
    with np.errstate(divide="ignore"):  # f / f_max = 0 (f_max = inf) is log10 = -inf: bin 0
        log_ratio = np.log10(ratio)
    hist_ratio = _histogram(log_ratio, failure, RATIO_EDGES)
    hist_prob = _histogram(_logit10(p_fail), failure, PROB_EDGES)
    row: dict[str, Any] = {
        "cell_id": cell.cell_id,
        **{param.name: p[param.name] for param in PARAMETERS},
        "estimator_spec": json.dumps(cell.spec.params(), sort_keys=True),
        "clips": clips,
        "frames": frames,
        "failures": int(np.count_nonzero(failure)),
        **_scores(eq1, "eq1"),
        **_scores(prob, "prob"),
        "auc_ratio": roc_auc(ratio, failure),
        "ap_ratio": average_precision(ratio, failure),
        "auc_prob": roc_auc(p_fail, failure),
        "ap_prob": average_precision(p_fail, failure),
        "mean_p_fail": float(p_fail.mean()),
        "brier": float(np.mean((p_fail - failure) ** 2)),
        "pred_rmse_m": float(np.sqrt(np.mean(scores.prediction_error[judged] ** 2))),
        "hist_ratio_pos": hist_ratio[0],
        "hist_ratio_neg": hist_ratio[1],
        "hist_prob_pos": hist_prob[0],
        "hist_prob_neg": hist_prob[1],
    }
    return row

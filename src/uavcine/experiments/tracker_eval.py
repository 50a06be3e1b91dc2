"""Tracker in the loop: score the rule f_s <= f_max against a real OpenCV tracker's failures.

:func:`run_tracker_evaluation` runs the protocol of
:func:`uavcine.experiments.evaluation.run_evaluation`
(same clips, same noise draws, same closed loop, same readings of q_t) but replaces the geometric
ground truth ("the target's projection at t + 1 lies farther than R_max from the image centre") by
what a tracker actually does: every judged frame t + 1 of a clip is rendered
(:class:`uavcine.vision.Renderer`) with the camera the loop actually used (position, gimbal
rotation, focal length) and the true target at that frame, and the tracker runs through the
rendered clip. Its per-frame failure (the rules of :mod:`uavcine.vision.tracking`: lost flag,
IoU < 0.3, centre error above the ROI radius, target out of the frame) is the ground truth.

The tracking itself (what the tracker sees, re-initialisation, the scene, the render size) is
:mod:`uavcine.experiments.tracker_cell`; the process pool :mod:`uavcine.experiments.tracker_pool`.
The result carries, when asked, what the tracking video of one clip needs (:class:`VideoClip`);
:mod:`uavcine.report.video` draws and writes it, :mod:`uavcine.report.tracker_tables` prints the
agreement table.

Cost (``benchmarks/bench_tracker_eval.py``: CPU time per judged frame, render + track, 640x360,
one thread, LTS at sigma = 0.25 m, LS / MCU / CU): KCF 10 / 45 / 76 ms, CSRT 49 / 65 / 79 ms,
MOSSE 8 / 31 / 55 ms, MedianFlow 4 / 4 / 5 ms, MIL 65 / 55 / 47 ms. Tracking dominates (the
render is 2-5 ms) and grows with the box (KCF, CSRT and MOSSE correlate over windows 2-4 times
the ROI; MOSSE also pays 80-170 ms per re-initialisation at MCU/CU). A 6 x 3 grid costs
18 x (frames per clip) frames per clip: with
:data:`uavcine.experiments.tracker_defaults.RECOMMENDED_CLI_DEFAULTS` (5 clips of 10 s with the
shipped tracks) about 20 min for KCF, 29 CSRT, 14 MOSSE, 2 MedianFlow and 25 MIL on one
core; ``workers`` divides that by the number of free cores.

Determinism: KCF, CSRT, MOSSE and MedianFlow are deterministic: the same configuration gives the
same JSON whatever the number of workers (a test checks it for KCF). OpenCV's MIL draws its random
Haar features from a generator that carries over from one initialisation to the next within a
process (and that :func:`cv2.setRNGSeed` does not reset): a fresh process repeating the same
sequence reproduces its numbers, but they change with the order of the cells, hence with
``workers``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from uavcine.experiments.evaluation import EvaluationConfig, EvaluationResult
from uavcine.experiments.metrics import Confusion
from uavcine.experiments.tracker_cell import REINIT_MODES, BoolArray, Reinit, TrackedCell
from uavcine.experiments.tracker_pool import CellJob, TrackedJob, run_cell_jobs
from uavcine.loop.judging import shot_achieved_frames
from uavcine.loop.params import is_filter
from uavcine.loop.simulation import GROUND_TRUTHS, Q_ESTIMATORS, SimulationConfig, clip_sample
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.util.extras import require
from uavcine.util.validation import FloatArray
from uavcine.vision.scenes import make_renderer
from uavcine.vision.trackers import make_tracker
from uavcine.vision.tracking import DEFAULT_IOU_THRESHOLD

with require("vision"):
    import cv2

__all__ = [
    "TRACKER_GROUND_TRUTH",
    "TrackerEvaluationResult",
    "VideoClip",
    "agreement_row",
    "run_tracker_evaluation",
]

Cell = tuple[ShotType, MotionType]

#: Name of the tracker ground truth in ``cells`` keys, ``variants`` and ``params``.
TRACKER_GROUND_TRUTH = "tracker"


@dataclass(frozen=True, slots=True, eq=False)
class VideoClip:
    """What the tracking video of one clip needs (:func:`uavcine.report.video.
    write_tracking_video`).

    Attributes
    ----------
    cell : TrackedCell
        The tracked cell (its loop's cameras, the tracker's boxes and judgements).
    clip : int
        Which of its clips.
    true_positions : ndarray, shape (N, 3)
        The clip's true target positions [m].
    predicted_failure, geometric_failure : ndarray of bool, shape (M,)
        The rule's prediction and the geometric ground truth of the main reading, per frame.
    sim : SimulationConfig
        The loop's configuration.
    render_size : (int, int)
        (W, H) of the renders the cell was tracked on [px].
    scene : str
        The scene it was tracked on (:data:`uavcine.vision.scenes.SCENES`).
    """

    cell: TrackedCell
    clip: int
    true_positions: FloatArray
    predicted_failure: BoolArray
    geometric_failure: BoolArray
    sim: SimulationConfig
    render_size: tuple[int, int]
    scene: str = "sphere"


@dataclass(frozen=True, slots=True)
class TrackerEvaluationResult(EvaluationResult):
    """:class:`uavcine.experiments.evaluation.EvaluationResult` with a tracker's failures as the
    ground truth.

    ``cells[(q, "tracker")]`` score each q reading against the tracker; ``cells[(q, g)]`` for the
    geometric ground truths g are kept, on the same judged frames, for comparison (the
    ``variants`` of the JSON). :attr:`main` is ``(config.sim.q_estimator, "tracker")``; ``sweep``
    scores that reading against the tracker at each noise level.

    Attributes
    ----------
    tracker : str
        Tracker name.
    constructor : str
        The OpenCV constructor used (e.g. ``'cv2.TrackerKCF.create'``).
    render_size : (int, int)
        (W, H) of the rendered views [px].
    reinit : {"same", "next"}
        Re-initialisation protocol (module notes).
    agreement : dict
        ``agreement["geometric"][(shot, motion)]``: Confusion of the geometric ground truth
        (``config.sim.ground_truth``; "predicted") against the tracker's ("actual") over the judged
        frames; ``agreement["jump"]`` the same for the jump ground truth (module notes).
    unjudged : int
        Frames per run (all cells) that carry no judgement, the clips' first frames included.
    video : VideoClip or None
        What the tracking video needs (``keep_video=True``), else None.
    """

    tracker: str
    constructor: str
    render_size: tuple[int, int]
    reinit: str
    agreement: dict[str, dict[Cell, Confusion]]
    unjudged: int
    video: VideoClip | None = None

    @property
    def main(self) -> dict[Cell, Confusion]:
        return self.cells[(self.config.sim.q_estimator, TRACKER_GROUND_TRUTH)]

    def agreement_json(self) -> dict[str, object]:
        """The ``agreement`` block: agreement rates and geometric-vs-tracker confusions."""
        cfg = self.config
        out: dict[str, object] = {
            "tracker": self.tracker,
            "geometric_ground_truth": cfg.sim.ground_truth,
            "unjudged_frames": self.unjudged,
        }
        for name, cells in self.agreement.items():
            out[name] = {
                "all": agreement_row(cells.values()),
                "by_shot": {
                    s.value: agreement_row(cells[(s, m)] for m in cfg.motions) for s in cfg.shots
                },
                "by_motion": {
                    m.value: agreement_row(cells[(s, m)] for s in cfg.shots) for m in cfg.motions
                },
            }
        return out

    def to_json(self) -> dict[str, object]:
        """The geometric run's document (same keys), with the tracker's parameters in ``params``
        and an ``agreement`` block."""
        doc = EvaluationResult.to_json(self)
        params = dict(doc["params"])  # type: ignore[call-overload]
        params["ground_truth"] = TRACKER_GROUND_TRUTH
        params["geometric_ground_truth"] = self.config.sim.ground_truth
        params["tracker"] = {
            "name": self.tracker,
            "constructor": self.constructor,
            "opencv": cv2.__version__,
            "render_size": list(self.render_size),
            "reinit": self.reinit,
            "iou_threshold": DEFAULT_IOU_THRESHOLD,
        }
        doc["params"] = params
        doc["agreement"] = self.agreement_json()
        return doc


def _labels(run: TrackedJob, reading: tuple[str, str]) -> tuple[BoolArray, BoolArray]:
    """(predicted, geometric failure) of ``reading`` in a job: a paper reading's labels, or
    the job's estimator's."""
    if run.estimated is not None:
        r = run.estimated.result
        return r.predicted_failure, r.failure
    return run.variants.labels[reading]


def _sample(run: TrackedJob, reading: tuple[str, str]) -> dict[str, object]:
    """One clip's per-frame arrays for the report (:func:`uavcine.loop.simulation.clip_sample`)."""
    if run.estimated is not None:
        return clip_sample(run.estimated.result, 0, run.variants.target_position)
    return run.variants.sample(0, reading)


def agreement_row(cells: Iterable[Confusion]) -> dict[str, float | int | None]:
    """Counts and rates of a group of ground-truth-vs-tracker confusions, JSON-ready.

    Parameters
    ----------
    cells : iterable of Confusion
        Confusions with the other ground truth as "predicted" and the tracker as "actual".

    Returns
    -------
    dict
        frames, agreement (fraction of frames on which both agree), kappa (Cohen's, None when
        undefined), both failure rates, and the four counts: both_fail, geometric_only,
        tracker_only, neither.
    """
    c = sum(cells, Confusion())
    n = c.tp + c.fp + c.tn + c.fn
    # Cohen's kappa: agreement beyond what the two failure rates alone would give.
    po = (c.tp + c.tn) / n if n else None
    pg, pt = ((c.tp + c.fp) / n, (c.tp + c.fn) / n) if n else (0.0, 0.0)
    pe = pg * pt + (1 - pg) * (1 - pt)
    kappa = None if po is None or pe >= 1 else (po - pe) / (1 - pe)
    return {
        "frames": n,
        "agreement": None if po is None else round(po, 6),
        "kappa": None if kappa is None else round(kappa, 6),
        "geometric_failure_rate": round(pg, 6),
        "tracker_failure_rate": round(pt, 6),
        "both_fail": c.tp,
        "geometric_only": c.fp,
        "tracker_only": c.fn,
        "neither": c.tn,
    }


def run_tracker_evaluation(
    config: EvaluationConfig,
    tracker: str,
    *,
    render_size: tuple[int, int] = (640, 360),
    keep_video: bool = False,
    progress: Callable[[int, int], None] | None = None,
    reinit: Reinit = "same",
    workers: int = 1,
    scene: str = "sphere",
) -> TrackerEvaluationResult:
    """The protocol of :func:`uavcine.experiments.evaluation.run_evaluation` with a tracker as
    ground truth.

    Parameters
    ----------
    config : EvaluationConfig
        Grid, clips, noise, closed loop (``config.sim``) and noise sweep. Each sweep level
        re-renders and re-tracks the whole grid: pass ``sigma_sweep=()`` unless it is wanted.
    tracker : str
        Tracker name (:data:`uavcine.vision.TRACKER_NAMES`).
    render_size : (int, int)
        (W, H) of the rendered views [px].
    keep_video : bool
        Keep in the result's ``video`` what the tracking video of the first clip of the first
        motion x shot (main noise level) needs (:class:`VideoClip`), for
        :func:`uavcine.report.video.write_tracking_video`.
    progress : callable, optional
        ``progress(done, total)``, counted in tracked clips (cells x clips).
    reinit : {"same", "next"}
        Re-initialisation after a failure (module notes).
    workers : int
        Processes over the cells (1: this process). The numbers do not depend on it (MIL aside).
    scene : str
        What the tracker sees (:data:`uavcine.vision.scenes.SCENES`): the sphere, or the 3D
        scene (the ``render`` extra) with its subject scaled to ``config.sim.target_radius``.

    Returns
    -------
    TrackerEvaluationResult
        Prints with :func:`uavcine.report.tables.print_evaluation` (and
        :func:`uavcine.report.tracker_tables.print_agreement`); its ``to_json`` has the geometric
        run's keys plus ``agreement``.

    Raises
    ------
    ValueError
        Unknown tracker or reinit mode, bad render size, workers < 1.
    RuntimeError
        The installed OpenCV lacks the tracker.
    """
    probe = make_tracker(tracker)  # fail fast on a bad name, before any rendering
    if reinit not in REINIT_MODES:
        raise ValueError(f"'reinit' must be one of {', '.join(REINIT_MODES)}: {reinit!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"'workers' must be an integer >= 1: {workers!r}")
    # Validates render_size and the scene (and the extra it needs) before any loop runs.
    size = make_renderer(scene, config.sim.camera, render_size).output_size_px

    clips = config.clips()
    positions = np.stack([c.position for c in clips])
    noise = config.noise(clips)
    sim = config.sim
    geometric = tuple((q, g) for q in Q_ESTIMATORS for g in GROUND_TRUTHS)
    main_geo = (sim.q_estimator, sim.ground_truth)
    # An estimator (kf-cv, polyfit-N, ...) is judged on the paper's loop (the ULM placement the
    # tracker films), run by each job beside the paper's readings (tracker_pool.CellJob).
    filtered = is_filter(sim.q_estimator)
    loop_reading = (Q_ESTIMATORS[0], sim.ground_truth) if filtered else main_geo

    def job(kind: str, sigma: float, m: MotionType, s: ShotType) -> CellJob:
        draws = config.at_level(positions, noise, None if kind == "main" else sigma)
        return CellJob(
            kind=kind,
            sigma=sigma,
            motion=m,
            shot=s,
            tracker=probe.name,
            true_positions=positions,
            measured_positions=draws.measured,
            uav_errors=draws.uav_errors,
            duration_s=config.duration_s,
            sim=sim,
            readings=geometric if kind == "main" else (loop_reading,),
            reinit=reinit,
            assumed=(draws.sigma, draws.uav_sigma),
            receivers=draws.receivers,
        )

    jobs = [
        j
        for m in config.motions
        for s in config.shots
        for j in (
            job("main", config.noise_sigma, m, s),
            *(job("sweep", sw, m, s) for sw in config.sigma_sweep),
        )
    ]
    total = len(jobs) * len(clips)
    done = 0

    def tick(n: int = 1) -> None:
        nonlocal done
        done += n
        if progress is not None:
            progress(done, total)

    results = {
        j.key: run
        for j, run in zip(
            jobs,
            run_cell_jobs(jobs, render_size=size, workers=workers, on_clip=tick, scene=scene),
            strict=True,
        )
    }

    qs = (*Q_ESTIMATORS, sim.q_estimator) if filtered else Q_ESTIMATORS
    tracker_readings = tuple((q, TRACKER_GROUND_TRUTH) for q in qs)
    cells: dict[tuple[str, str], dict[Cell, Confusion]] = {
        r: {} for r in (*geometric, *((main_geo,) if filtered else ()), *tracker_readings)
    }
    agreement: dict[str, dict[Cell, Confusion]] = {"geometric": {}, "jump": {}}
    sweep: dict[float, dict[Cell, Confusion]] = {sw: {} for sw in config.sigma_sweep}
    samples: dict[MotionType, dict[str, object]] = {}
    unjudged = 0
    achieved: dict[Cell, Confusion] = {}
    for m in config.motions:
        for s in config.shots:
            run = results[("main", config.noise_sigma, m, s)]
            labels, cell = run.variants.labels, run.tracked
            # The lens and the camera are the loop's, whatever judges the tracker.
            hit = shot_achieved_frames(run.variants.base, positions[:, 3:], s.coverage, sim)
            achieved[(s, m)] = cell.judged_pair(~hit, cell.failure)
            for q in Q_ESTIMATORS:
                # The rule's prediction depends on q only, not on the ground truth.
                predicted = labels[(q, sim.ground_truth)][0]
                cells[(q, TRACKER_GROUND_TRUTH)][(s, m)] = cell.judged_pair(predicted, cell.failure)
            for r in geometric:
                cells[r][(s, m)] = cell.judged_pair(*labels[r])
            main_labels = _labels(run, main_geo)
            if filtered:
                cells[main_geo][(s, m)] = cell.judged_pair(*main_labels)
                cells[(sim.q_estimator, TRACKER_GROUND_TRUTH)][(s, m)] = cell.judged_pair(
                    main_labels[0], cell.failure
                )
            agreement["geometric"][(s, m)] = cell.judged_pair(main_labels[1], cell.failure)
            agreement["jump"][(s, m)] = cell.judged_pair(cell.jump_failure, cell.failure)
            unjudged += int(np.count_nonzero(~cell.judged))
            if s is config.shots[-1]:
                sample = _sample(run, main_geo)
                sample["geometric_failure"] = sample["failure"]
                sample["failure"] = cell.failure[0]
                sample["judged"] = cell.judged[0]
                sample["target_position"] = positions[0, 3:]
                samples[m] = sample
            for sw in config.sigma_sweep:
                sc = results[("sweep", sw, m, s)]
                sweep[sw][(s, m)] = sc.judged_pair(_labels(sc, main_geo)[0], sc.tracked.failure)

    video: VideoClip | None = None
    if keep_video:
        first = results[("main", config.noise_sigma, config.motions[0], config.shots[0])]
        predicted, geo = _labels(first, main_geo)
        video = VideoClip(first.tracked, 0, positions[0], predicted[0], geo[0], sim, size, scene)
    # Decisions per cell that can be judged: all but each clip's first (initialisation) frame.
    frames = int(positions.shape[0] * (positions.shape[1] - 4))
    return TrackerEvaluationResult(
        config=config,
        clips=tuple(c.name for c in clips),
        frames=frames,
        cells=cells,
        sweep=sweep,
        samples=samples,
        achieved=achieved,
        tracker=probe.name,
        constructor=probe.constructor,
        render_size=size,
        reinit=reinit,
        agreement=agreement,
        unjudged=unjudged,
        video=video,
    )

"""Tracking many cells: each cell's closed loop, then its tracker run, here or in worker processes.

A :class:`CellJob` holds everything one cell needs (picklable); :func:`run_cell_jobs` runs the jobs
in this process or in a pool of spawned processes, in the order given. No state lives in the
module: a worker task gets its job and the render size and builds its renderer from them (cheap:
the ground texture is cached per process by :func:`uavcine.vision.render.make_ground_texture`).
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

from uavcine.estimation.names import parse_estimator
from uavcine.experiments.metrics import Confusion
from uavcine.experiments.tracker_cell import BoolArray, Reinit, TrackedCell, track_cell
from uavcine.experiments.tracker_servo import track_servoed_cell
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.servo import GimbalAngles
from uavcine.loop.simulation import (
    EstimatorScores,
    SimulationConfig,
    Variants,
    simulate_estimators,
    simulate_variants,
)
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.sources.sensors import ReceiverPair
from uavcine.util.extras import require
from uavcine.util.validation import FloatArray
from uavcine.vision.scenes import SceneRenderer, make_renderer

__all__ = ["CellJob", "TrackedJob", "run_cell_jobs"]


@dataclass(frozen=True, slots=True, eq=False)
class TrackedJob:
    """A job's closed loop with the geometric labels of its readings, and the tracker's run in
    that loop (``tracked.loop`` is ``variants.base``); ``estimated``: the job's estimator on the
    same loop (the paper's placement), or None."""

    variants: Variants
    tracked: TrackedCell
    estimated: EstimatorScores | None = None
    #: With ``aim: visual``, the pan and tilt (C, M) [rad] the tracker's box steered.
    gimbal: GimbalAngles | None = None

    def judged_pair(self, predicted: BoolArray, actual: BoolArray) -> Confusion:
        """Confusion of two (C, M) label arrays over the tracker's judged frames."""
        return self.tracked.judged_pair(predicted, actual)


@dataclass(frozen=True, slots=True, eq=False)
class CellJob:
    """One cell to run and track, picklable for worker processes.

    ``kind`` and ``sigma`` only label the job (e.g. "main" or "sweep" and the noise level [m]);
    the positions (C, N, 3) [m] already carry the noise. The closed loop is the protocol's
    (:func:`uavcine.loop.protocol.protocol_motion`), labelled for ``readings``; with
    ``sim.q_estimator`` an estimator (kf-cv, polyfit-N, ...) it is also run on that loop, placed
    as in the paper (so the camera the tracker films is the same), assuming ``sigma`` (and for
    the UAV ``sigma`` unless ``sim.uav_noise`` is ``rule``, as the evaluation does), or the
    per-axis (subject, UAV) sigmas ``assumed`` (receiver presets:
    :class:`uavcine.experiments.evaluation.Draws`).
    """

    kind: str
    sigma: float
    motion: MotionType
    shot: ShotType
    tracker: str
    true_positions: FloatArray
    measured_positions: FloatArray
    uav_errors: FloatArray
    duration_s: float
    sim: SimulationConfig
    readings: tuple[tuple[str, str], ...]
    reinit: Reinit
    assumed: tuple[FloatArray | float, FloatArray | float] | None = None
    receivers: ReceiverPair | None = None  # the receiver-aware filter's

    @property
    def key(self) -> tuple[str, float, MotionType, ShotType]:
        return (self.kind, self.sigma, self.motion, self.shot)

    def run(self, renderer: SceneRenderer, on_clip: Callable[[], None] | None = None) -> TrackedJob:
        """Run the closed loop once, then the tracker in it (:func:`track_cell`); with
        ``aim: visual`` the tracker's box steers the gimbal as it runs
        (:func:`uavcine.experiments.tracker_servo.track_servoed_cell`)."""
        args = (
            self.true_positions,
            self.measured_positions,
            self.uav_errors,
            protocol_motion(self.motion, self.duration_s),
            self.shot.coverage,
            self.sim,
            self.readings,
        )
        gimbal: GimbalAngles | None = None
        if self.sim.aim == "visual":
            servoed = track_servoed_cell(
                self.tracker, *args, renderer=renderer, reinit=self.reinit, on_clip=on_clip
            )
            variants, tracked = servoed.variants, servoed.tracked
            gimbal = GimbalAngles(servoed.pan, servoed.tilt)
        else:
            variants = simulate_variants(*args)
            tracked = track_cell(
                self.tracker,
                variants.base,
                self.true_positions,
                self.sim,
                renderer=renderer,
                reinit=self.reinit,
                on_clip=on_clip,
            )
        spec = parse_estimator(self.sim.q_estimator)
        if spec is None:
            return TrackedJob(variants, tracked, gimbal=gimbal)
        name = self.sim.q_estimator
        sigma, uav_sigma = self.assumed or (
            self.sigma,
            0.0 if self.sim.uav_noise == "rule" else self.sigma,
        )
        estimated = simulate_estimators(
            self.true_positions,
            self.measured_positions,
            self.uav_errors,
            protocol_motion(self.motion, self.duration_s),
            self.shot.coverage,
            self.sim,
            {name: spec},
            sigma=sigma,
            uav_sigma=uav_sigma,
            receivers=self.receivers,
            gimbal=gimbal,
        )[name]
        return TrackedJob(variants, tracked, estimated, gimbal)


def _init_worker() -> None:
    with require("vision"):
        import cv2

    cv2.setNumThreads(1)  # one process per core: no nested thread pools


def _run_job(job: CellJob, render_size: tuple[int, int], scene: str) -> TrackedJob:
    """A worker's task: its renderer comes with the job, not from process state."""
    return job.run(make_renderer(scene, job.sim.camera, render_size))


def run_cell_jobs(
    jobs: Sequence[CellJob],
    *,
    render_size: tuple[int, int] = (640, 360),
    workers: int = 1,
    on_clip: Callable[[int], None] | None = None,
    scene: str = "sphere",
) -> list[TrackedJob]:
    """Run and track several cells, in this process or in ``workers`` processes, in order.

    Parameters
    ----------
    jobs : sequence of CellJob
        The cells; all with the same camera (``job.sim.camera``).
    render_size : (int, int)
        (W, H) of the renders [px].
    workers : int
        Processes (1: this process, clip by clip progress).
    on_clip : callable, optional
        ``on_clip(n)`` after n more clips are tracked.
    scene : str
        What the clips show (:data:`uavcine.vision.scenes.SCENES`).

    Returns
    -------
    list of TrackedJob
        One per job, in order.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"'workers' must be an integer >= 1: {workers!r}")
    if not jobs:
        return []
    if workers == 1 or len(jobs) == 1:
        renderer = make_renderer(scene, jobs[0].sim.camera, render_size)
        tick = None if on_clip is None else (lambda: on_clip(1))
        return [j.run(renderer, tick) for j in jobs]
    results = []
    # Spawned, not forked: a fork after OpenCV's thread pool has run in this process can leave
    # the child holding a lock no thread will release (observed: workers idle forever).
    with ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_init_worker,
    ) as pool:
        futures = [pool.submit(_run_job, j, render_size, scene) for j in jobs]
        for j, fut in zip(jobs, futures, strict=True):
            results.append(fut.result())
            if on_clip is not None:
                on_clip(j.true_positions.shape[0])
    return results

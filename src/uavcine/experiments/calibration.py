"""Each tracker's effective search-radius factor w, measured on rendered one-frame jumps.

The paper's adaptive R_max = min(H/2, w k r) (:class:`uavcine.model.feasibility.AdaptiveRMax`) takes
w = 1.5 for every tracker (the padding of the original KCF). Here w is measured: how far, in
units of the ROI radius r, can the target's image jump in one frame before the tracker loses it?

The experiment is :func:`uavcine.experiments.jump_trials.jump_trials` (one-frame jumps of the
target's image, rendered, tracked), the estimator :func:`uavcine.experiments.threshold_fit.
fit_threshold` (the jump ratio at which the failure probability crosses 50 %: w). This module
runs both for every tracker (:func:`calibrate`), ships the results (:data:`TRACKER_W`,
:data:`TRACKER_W_CI`, :func:`r_max_for_tracker`) and scores the rule with the paper's and the
calibrated w against the trackers' failures (:func:`compare_w`).

What w means for R_max. The jump is the displacement from the previous frame's position, where
the tracker's box was. R_max in the paper bounds the target's distance from the image *centre*
at t + 1; the tracker's reference is its box at t, which the gimbal's re-centring leaves off
centre by frame t's own error (:mod:`uavcine.experiments.tracker_eval`, "what the tracker sees").
The calibrated w is the tracker's reach; used in AdaptiveRMax it is the rule's R_max if the tracker
searched about the image centre.

Trackers whose reach is a fixed number of pixels (MIL: 25 px; MedianFlow's pyramid) have a w that
depends on r and on the render size: the per-coverage fits show it.
``uavcine calibrate`` (:mod:`uavcine.cli.calibrate`) measures every tracker and prints the table
and the :data:`TRACKER_W` literal; with ``--compare`` it also runs the tracker evaluation with
w = 1.5 and with the calibrated w; with ``--write-docs`` it rewrites the blocks of
``docs/trackers.md`` (the tables are :mod:`uavcine.report.tracker_tables`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from uavcine.experiments.evaluation import EvaluationConfig
from uavcine.experiments.jump_trials import (
    CALIBRATION_COVERAGES,
    CALIBRATION_RATIOS,
    JumpTrials,
    jump_trials,
)
from uavcine.experiments.metrics import Confusion, aggregate
from uavcine.experiments.threshold_fit import ThresholdFit, fit_threshold
from uavcine.experiments.tracker_eval import agreement_row
from uavcine.experiments.tracker_pool import CellJob, run_cell_jobs
from uavcine.loop.params import default
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import simulate_variants
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.feasibility import PAPER_W, AdaptiveRMax
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.vision.render import Renderer
from uavcine.vision.trackers import TRACKER_NAMES, make_tracker

__all__ = [
    "COMPARISON_CONFIG",
    "PAPER_W",
    "TRACKER_W",
    "TRACKER_W_CI",
    "TrackerCalibration",
    "calibrate",
    "compare_w",
    "r_max_for_tracker",
]

#: Effective w per tracker (pooled fit over the calibration's coverages, 640x360 renders of the
#: Zenmuse Z30), printed by ``uavcine calibrate`` (OpenCV 5.1.0, seed 0, 8 trials per
#: coverage x ratio; docs/trackers.md has the table and the per-coverage values). KCF's reach is
#: about one ROI radius; CSRT's and MedianFlow's far beyond the paper's 1.5.
TRACKER_W: dict[str, float] = {
    "kcf": 1.03,
    "csrt": 3.29,
    "mosse": 1.94,
    "medianflow": 6.37,
    "mil": 1.21,
}
#: 95 % percentile-bootstrap intervals of :data:`TRACKER_W` (500 resamples of the trials).
TRACKER_W_CI: dict[str, tuple[float, float]] = {
    "kcf": (0.99, 1.09),
    "csrt": (3.22, 3.36),
    "mosse": (1.85, 2.03),
    "medianflow": (5.85, 7.06),
    "mil": (1.11, 1.31),
}


#: The comparison run of w = 1.5 against the calibrated w (docs/trackers.md): two 10 s synthetic
#: cyclists, all six motions x LS, MCU, CU, the default noise, no sweep.
COMPARISON_CONFIG = EvaluationConfig(
    tracks=(), synthetic=2, duration_s=10.0, sigma_sweep=(), noise_sigma=default("noise_sigma")
)


def r_max_for_tracker(name: str) -> AdaptiveRMax:
    """The adaptive R_max with a tracker's calibrated w (:data:`TRACKER_W`).

    Examples
    --------
    >>> r_max_for_tracker("KCF").w == TRACKER_W["kcf"]
    True
    """
    key = str(name).lower()
    if key not in TRACKER_W:
        raise ValueError(f"unknown tracker {name!r} (expected one of: {', '.join(TRACKER_W)})")
    return AdaptiveRMax(w=TRACKER_W[key])


# --------------------------------------------------------------------------------------------
# Calibration of every tracker
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False)
class TrackerCalibration:
    """One tracker's trials and fits.

    Attributes
    ----------
    trials : JumpTrials
        The experiment.
    pooled : ThresholdFit
        Fit over every valid trial: the tracker's w.
    by_coverage : dict of float to ThresholdFit
        Fit per coverage (w varies with the ROI size for fixed-pixel search regions).
    seconds : float
        Wall time of the trials [s].
    """

    trials: JumpTrials
    pooled: ThresholdFit
    by_coverage: dict[float, ThresholdFit]
    seconds: float

    @property
    def invalid(self) -> int:
        """Trials left out because the tracker failed during the warm-up."""
        return int(np.count_nonzero(~self.trials.valid))


def calibrate(
    trackers: Sequence[str] = TRACKER_NAMES,
    *,
    coverages: Sequence[float] = CALIBRATION_COVERAGES,
    ratios: Sequence[float] = CALIBRATION_RATIOS,
    repeats: int = 8,
    seed: int = 0,
    n_boot: int = 500,
    render_size: tuple[int, int] = (640, 360),
    progress: Callable[[str, int, int], None] | None = None,
) -> dict[str, TrackerCalibration]:
    """Run :func:`jump_trials` and :func:`fit_threshold` for each tracker.

    Parameters
    ----------
    trackers : sequence of str
        Tracker names.
    coverages, ratios, repeats, seed, render_size
        As for :func:`jump_trials`.
    n_boot : int
        Bootstrap resamples per fit.
    progress : callable, optional
        ``progress(tracker, done, total)``.

    Returns
    -------
    dict of str to TrackerCalibration
    """
    renderer = Renderer(ZENMUSE_Z30, render_size)
    out: dict[str, TrackerCalibration] = {}
    for name in trackers:
        t0 = time.perf_counter()
        cb = None if progress is None else (lambda d, t, n=name: progress(n, d, t))
        trials = jump_trials(
            name,
            coverages=coverages,
            ratios=ratios,
            repeats=repeats,
            seed=seed,
            renderer=renderer,
            progress=cb,
        )
        seconds = time.perf_counter() - t0
        pooled = fit_threshold(*trials.select(), n_boot=n_boot, seed=seed)
        by_cov = {c: fit_threshold(*trials.select(c), n_boot=n_boot, seed=seed) for c in coverages}
        out[trials.tracker] = TrackerCalibration(trials, pooled, by_cov, seconds)
    return out


# --------------------------------------------------------------------------------------------
# Precision and recall with w = 1.5 and with the calibrated w
# --------------------------------------------------------------------------------------------


def compare_w(
    trackers: Sequence[str],
    w: Mapping[str, float],
    config: EvaluationConfig = COMPARISON_CONFIG,
    *,
    render_size: tuple[int, int] = (640, 360),
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, dict[str, dict[str, dict[str, float | int | None]]]]:
    """Score the rule against each tracker with the paper's w and with a calibrated w.

    The tracker's failures do not depend on R_max (the loop places the camera and sets the focal
    length without it), so each tracker runs once per cell; only the rule's prediction is
    recomputed with ``AdaptiveRMax(w[tracker])`` (a second vectorised closed loop).

    Parameters
    ----------
    trackers : sequence of str
        Tracker names.
    w : mapping of str to float
        Calibrated w per tracker (> 1, an :class:`AdaptiveRMax` requirement; smaller values are
        raised to 1.01).
    config : EvaluationConfig
        The run (``sim.r_max`` is replaced by w = 1.5 and by the calibrated w).
    render_size : (int, int)
        (W, H) of the renders.
    workers : int
        Processes (:func:`uavcine.experiments.tracker_pool.run_cell_jobs`).
    progress : callable, optional
        ``progress(done, total)`` in tracked clips.

    Returns
    -------
    dict
        ``out[tracker][label][row]`` with label ``"w=1.5"`` or ``"w=calibrated"`` and row a shot
        name or ``"mean"``: precision, recall, f1 and counts
        (:meth:`uavcine.experiments.metrics.Scores.as_dict`), plus ``out[tracker]["info"]`` with
        the w used and the tracker's failure rate, and ``out[tracker]["agreement_geometric"]`` and
        ``["agreement_jump"]`` per shot and ``"all"``
        (:func:`uavcine.experiments.tracker_eval.agreement_row`, w = 1.5).
    """
    clips = config.clips()
    positions = np.stack([c.position for c in clips])
    z_target, z_uav, lag = config.noise(clips)
    sigma = config.noise_sigma
    measured = positions + lag + sigma * z_target
    uav = sigma * z_uav
    base = replace(config.sim, r_max=AdaptiveRMax(PAPER_W))
    reading = (base.q_estimator, base.ground_truth)
    grid = [(m, s) for m in config.motions for s in config.shots]
    names = [make_tracker(t).name for t in trackers]
    jobs = [
        CellJob(
            kind="main",
            sigma=sigma,
            motion=m,
            shot=s,
            tracker=name,
            true_positions=positions,
            measured_positions=measured,
            uav_errors=uav,
            duration_s=config.duration_s,
            sim=base,
            readings=(reading,),
            reinit="same",
        )
        for name in names
        for m, s in grid
    ]
    total, done = len(jobs) * len(clips), 0

    def tick(n: int) -> None:
        nonlocal done
        done += n
        if progress is not None:
            progress(done, total)

    runs = run_cell_jobs(jobs, render_size=render_size, workers=workers, on_clip=tick)
    out: dict[str, dict[str, dict[str, dict[str, float | int | None]]]] = {}
    for i, name in enumerate(names):
        w_cal = max(float(w[name]), 1.01)
        alt = replace(base, r_max=AdaptiveRMax(w_cal))
        conf: dict[str, dict[tuple[ShotType, MotionType], Confusion]] = {
            "w=1.5": {},
            "w=calibrated": {},
        }
        failures = judged = 0
        agree: dict[str, dict[ShotType, Confusion]] = {
            "geometric": {s: Confusion() for s in config.shots},
            "jump": {s: Confusion() for s in config.shots},
        }
        for k, (m, s) in enumerate(grid):
            run = runs[i * len(grid) + k]
            cell = run.tracked
            conf["w=1.5"][(s, m)] = cell.judged_pair(run.variants.labels[reading][0], cell.failure)
            other = simulate_variants(
                positions,
                measured,
                uav,
                protocol_motion(m, config.duration_s),
                s.coverage,
                alt,
                [reading],
            )
            conf["w=calibrated"][(s, m)] = cell.judged_pair(other.labels[reading][0], cell.failure)
            geo = cell.judged_pair(run.variants.labels[reading][1], cell.failure)
            agree["geometric"][s] = agree["geometric"][s] + geo
            agree["jump"][s] = agree["jump"][s] + cell.judged_pair(cell.jump_failure, cell.failure)
            failures += int(np.count_nonzero(cell.failure & cell.judged))
            judged += int(np.count_nonzero(cell.judged))
        out[name] = {
            label: {
                **{
                    s.value: aggregate(c[(s, m)] for m in config.motions).as_dict()
                    for s in config.shots
                },
                "mean": aggregate(c.values()).as_dict(),
            }
            for label, c in conf.items()
        }
        out[name]["info"] = {
            "w": {"w": round(w_cal, 4)},
            "tracker_failure_rate": {"all": round(failures / judged, 6) if judged else None},
        }
        for kind, by_shot in agree.items():
            out[name][f"agreement_{kind}"] = {
                **{s.value: agreement_row([c]) for s, c in by_shot.items()},
                "all": agreement_row(by_shot.values()),
            }
    return out

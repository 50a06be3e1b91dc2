"""Each tracker's reach, measured on rendered one-frame jumps: the tracker models' presets.

A tracker searches about its previous box, so what matters is how far the target's image may
jump between two frames before it loses it: its *reach* R [px], a function of the ROI radius r
and of the ROI's distance b to the nearest frame border
(:class:`uavcine.model.tracker_models.TrackerModel`). The paper instead takes R_max = w k r with
w = 1.5 for every tracker (:class:`uavcine.model.feasibility.AdaptiveRMax`, the model named
``paper``).

The experiment is :func:`uavcine.experiments.jump_trials.jump_trials`, run per tracker in two
series over the coverages of :data:`~uavcine.experiments.jump_trials.CALIBRATION_COVERAGES`
(ROI radius 18 to 153 px at 640x360): centred ROIs jumping in random directions that keep them
in the frame (the free reach), and ROIs placed at the border distances of
:data:`~uavcine.experiments.jump_trials.CALIBRATION_BORDERS_PX` jumping straight towards that
border (the border's effect). Each cell's jumps are spread over what its geometry allows
(:class:`~uavcine.experiments.jump_trials.JumpSpan`, up to :data:`CALIBRATION_SPANS` ROI radii).
The estimator is :func:`uavcine.experiments.threshold_fit.fit_threshold` per cell (the jump, in
pixels, at which the failure probability crosses 50 %) and
:func:`uavcine.experiments.reach_fit.fit_reach` across cells (slope, intercept and border gain
with bootstrap intervals). :func:`calibrate` runs it all; :func:`models_payload` is the content of
``uavcine/data/tracker_models.json`` that ``uavcine calibrate --write-models`` writes
(:mod:`uavcine.cli.calibrate`), and :func:`reach_table` / :func:`cells_table` the tables of
docs/trackers.md. The centred series also gives the old search-radius factor w (the crossing in
ROI radii: ``TrackerCalibration.pooled`` and ``by_coverage``, the ``calibration`` block).

:func:`compare_w` scores the paper's rule with w = 1.5 and with each tracker's model as its
radius against the trackers' failures.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from uavcine.estimation.estimators import ESTIMATORS
from uavcine.experiments.evaluation import EvaluationConfig
from uavcine.experiments.jump_trials import (
    CALIBRATION_BORDERS_PX,
    CALIBRATION_COVERAGES,
    JumpSpan,
    JumpTrials,
    jump_trials,
)
from uavcine.experiments.metrics import Confusion, aggregate
from uavcine.experiments.reach_fit import ReachFit, cell_crossings, fit_reach
from uavcine.experiments.threshold_fit import ThresholdFit, fit_threshold
from uavcine.experiments.tracker_eval import agreement_row
from uavcine.experiments.tracker_pool import CellJob, run_cell_jobs
from uavcine.loop.judging import judge_state
from uavcine.loop.loop_state import estimate_loop
from uavcine.loop.params import default
from uavcine.loop.protocol import protocol_motion
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.feasibility import PAPER_W, AdaptiveRMax
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.model.tracker_models import CALIBRATION_HEIGHT_PX, TrackerModel, tracker_model
from uavcine.vision.scenes import make_renderer
from uavcine.vision.trackers import TRACKER_NAMES, make_tracker

__all__ = [
    "CALIBRATION_SPANS",
    "CALIBRATION_TRIALS",
    "COMPARISON_CONFIG",
    "PAPER_W",
    "TrackerCalibration",
    "calibrate",
    "cells_table",
    "compare_w",
    "models_payload",
    "reach_table",
]

#: Longest jump tried per tracker [ROI radii]: about twice the reach the centred calibration found
#: (KCF 1.0 r, MIL 1.2 r, MOSSE 1.9 r, CSRT 3.3 r, MedianFlow 6.4 r at r = 18-54 px); the border
#: cells stop where the jumped ROI would leave the frame altogether.
CALIBRATION_SPANS: dict[str, float] = {
    "kcf": 3.0,
    "csrt": 6.0,
    "mosse": 4.0,
    "medianflow": 10.0,
    "mil": 3.5,
}
#: Trials per (coverage, border) cell of the calibration, per tracker, before ``repeats``: the
#: grid that fits the CPU budget (docs/trackers.md, "Tracker models": about 20 min on one core
#: for all five; CSRT and MIL cost 10-20 times KCF per trial).
CALIBRATION_TRIALS: dict[str, int] = {
    "kcf": 32,
    "csrt": 24,
    "mosse": 32,
    "medianflow": 32,
    "mil": 20,
}


#: The comparison run of w = 1.5 against the tracker models (docs/trackers.md): two 10 s
#: synthetic cyclists, all six motions x LS, MCU, CU, the default noise, no sweep.
COMPARISON_CONFIG = EvaluationConfig(
    tracks=(), synthetic=2, duration_s=10.0, sigma_sweep=(), noise_sigma=default("noise_sigma")
)


# --------------------------------------------------------------------------------------------
# Calibration of every tracker
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False)
class TrackerCalibration:
    """One tracker's trials and fits.

    Attributes
    ----------
    trials : JumpTrials
        Both series of the experiment.
    pooled : ThresholdFit
        Crossing in ROI radii over every valid centred trial: the old search-radius factor w.
    by_coverage : dict of float to ThresholdFit
        The same per coverage.
    seconds : float
        Wall time of the trials [s].
    reach : ReachFit
        The reach model and its cells.
    """

    trials: JumpTrials
    pooled: ThresholdFit
    by_coverage: dict[float, ThresholdFit]
    seconds: float
    reach: ReachFit

    @property
    def invalid(self) -> int:
        """Trials left out because the tracker failed during the warm-up."""
        return int(np.count_nonzero(~self.trials.valid))


def calibrate(
    trackers: Sequence[str] = TRACKER_NAMES,
    *,
    coverages: Sequence[float] = CALIBRATION_COVERAGES,
    borders_px: Sequence[float] = CALIBRATION_BORDERS_PX,
    trials: Mapping[str, int] | int | None = None,
    repeats: int = 1,
    seed: int = 0,
    n_boot: int = 500,
    render_size: tuple[int, int] = (640, 360),
    progress: Callable[[str, int, int], None] | None = None,
    scene: str = "sphere",
) -> dict[str, TrackerCalibration]:
    """Run both series of :func:`jump_trials` and the fits for each tracker (module notes).

    Parameters
    ----------
    trackers : sequence of str
        Tracker names.
    coverages : sequence of float
        Shot coverages.
    borders_px : sequence of float
        Border distances of the border series [px at 360 lines; scaled to the render].
    trials : mapping of str to int, or int, optional
        Trials per cell per tracker (default :data:`CALIBRATION_TRIALS`).
    repeats, seed, render_size
        As for :func:`jump_trials`.
    n_boot : int
        Bootstrap resamples per cell (and replicates of the model fit).
    progress : callable, optional
        ``progress(tracker, done, total)`` in cells.
    scene : str
        What the trials show (:data:`uavcine.vision.scenes.SCENES`); in the 3D scene the
        subject is scaled to the trials' R_t (:mod:`uavcine.vision.scene3d.render3d`).

    Returns
    -------
    dict of str to TrackerCalibration
    """
    renderer = make_renderer(scene, ZENMUSE_Z30, render_size)
    scale = render_size[1] / CALIBRATION_HEIGHT_PX
    borders = [float(b) * scale for b in borders_px]
    out: dict[str, TrackerCalibration] = {}
    for name in trackers:
        key = make_tracker(name).name
        n = trials if isinstance(trials, int) else (trials or CALIBRATION_TRIALS)[key]
        span = JumpSpan(0.25, CALIBRATION_SPANS[key], int(n))
        total = len(coverages) * (1 + len(borders)) * span.trials
        t0 = time.perf_counter()
        centred = jump_trials(
            key, coverages=coverages, ratios=span, repeats=repeats, seed=seed,
            renderer=renderer, progress=_counter(progress, key, 0, total),
        )  # fmt: skip
        edge = jump_trials(
            key, coverages=coverages, ratios=span, borders=borders, direction="border",
            repeats=repeats, seed=seed, renderer=renderer,
            progress=_counter(progress, key, len(coverages) * span.trials, total),
        )  # fmt: skip
        seconds = time.perf_counter() - t0
        both = JumpTrials.concatenate([centred, edge])
        pooled = fit_threshold(*centred.select(), n_boot=n_boot, seed=seed)
        by_cov = {
            c: fit_threshold(*centred.select(c), n_boot=n_boot, seed=seed)
            for c in coverages
            if centred.select(c)[0].size
        }
        reach = fit_reach(key, cell_crossings(both, n_boot=n_boot, seed=seed))
        out[key] = TrackerCalibration(both, pooled, by_cov, seconds, reach)
    return out


def _counter(
    progress: Callable[[str, int, int], None] | None, name: str, offset: int, total: int
) -> Callable[[int, int], None] | None:
    """A :func:`jump_trials` progress callback reporting to ``progress`` in the whole's cells."""
    if progress is None:
        return None
    report = progress
    return lambda done, _: report(name, offset + done, total)


def models_payload(cal: Mapping[str, TrackerCalibration], source: str) -> dict[str, object]:
    """The content of ``uavcine/data/tracker_models.json`` for a calibration: ``source`` and
    one preset per tracker (:meth:`ReachFit.preset`), plus, for the record, each tracker's cells
    (``cells``: coverage, border, direction, ROI radius, crossing with its interval) and the
    trials' wall time; :func:`uavcine.model.tracker_models.load_tracker_models` reads
    ``source`` and ``trackers`` only."""
    return {
        "source": source,
        "trackers": {name: tc.reach.preset() for name, tc in cal.items()},
        "cells": {name: [c.as_dict() for c in tc.reach.cells] for name, tc in cal.items()},
        "seconds": {name: round(tc.seconds, 1) for name, tc in cal.items()},
    }


# --------------------------------------------------------------------------------------------
# Markdown tables of the models
# --------------------------------------------------------------------------------------------


def _num(v: float, digits: int = 2) -> str:
    return "inf" if v == math.inf else "n/a" if not math.isfinite(v) else f"{v:.{digits}f}"


def _with_ci(v: float, ci: tuple[float, float] | None, digits: int = 2) -> str:
    if ci is None:
        return _num(v, digits)
    return f"{_num(v, digits)} [{_num(ci[0], digits)}, {_num(ci[1], digits)}]"


def reach_table(cal: Mapping[str, TrackerCalibration | ReachFit]) -> str:
    """The fitted coefficients per tracker with their 95 % intervals, and the reach they give
    at the protocol's shots (LS, MCU, CU: r = 54, 121.5, 153 px at 360 lines) for a centred ROI
    (b = 180 px)."""
    head = ["tracker", "slope [95 % CI]", "intercept [px]", "border gain", "cap",
            "R at LS / MCU / CU [px]", "cells (not fitted)", "trials (fails)",
            "time [s]"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, item in cal.items():
        fit = item.reach if isinstance(item, TrackerCalibration) else item
        shots = fit.predict(np.array([54.0, 121.5, 153.0]), np.full(3, 180.0))
        gain = _with_ci(fit.border_gain, fit.ci.get("border_gain"))
        if fit.border_bound:
            gain = f">= {gain} (never binds)"
        row = [
            name,
            _with_ci(fit.slope, fit.ci.get("slope")),
            _with_ci(fit.intercept_px, fit.ci.get("intercept_px"), 1),
            gain,
            _num(fit.cap_px, 0),
            " / ".join(f"{v:.0f}" for v in shots),
            f"{len(fit.cells)} ({len(fit.censored)})",
        ]
        if isinstance(item, TrackerCalibration):
            valid = item.trials.valid
            fails = int(np.count_nonzero(item.trials.failed & valid))
            row += [f"{int(valid.sum())} ({fails})", f"{item.seconds:.0f}"]
        else:
            row += ["", ""]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def cells_table(cal: Mapping[str, TrackerCalibration]) -> str:
    """The measured reach per cell [px at 360 lines]: one row per (ROI radius, border), one
    column per tracker (``crossing (model)``; ``> x``: no crossing up to the longest jump x;
    ``< x``: failures only; ``*``: frame-limited, not fitted)."""
    keys: dict[tuple[float, float, str], float] = {}
    for tc in cal.values():
        for c in tc.reach.cells:
            k = (c.coverage, -1.0 if math.isnan(c.border_px) else c.border_px, c.direction)
            keys.setdefault(k, c.roi_radius_px)
    order = sorted(keys, key=lambda k: (k[0], k[1] >= 0, -k[1]))
    head = ["coverage", "r [px]", "b [px]", "jumps", *cal]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k in order:
        cov, b, d = k
        row = [f"{cov:g}", f"{keys[k]:.0f}", "centred" if b < 0 else f"{b:.0f}", d]
        for tc in cal.values():
            cell = next(
                (c for c in tc.reach.cells
                 if (c.coverage, -1.0 if math.isnan(c.border_px) else c.border_px, c.direction)
                 == k),
                None,
            )  # fmt: skip
            if cell is None:
                row.append("")
                continue
            f = cell.fit
            model = float(tc.reach.predict(np.array(cell.roi_radius_px),
                                           np.array(math.nan if b < 0 else b)))  # fmt: skip
            if f.censored == "above":
                row.append(f"> {cell.max_jump_px:.0f} ({model:.0f})")
            elif f.censored == "below":
                row.append(f"< {f.ci_high if math.isnan(f.w) else f.w:.0f} ({model:.0f})")
            else:
                mark = "" if cell.usable else "*"  # frame-limited: not fitted
                row.append(f"{f.w:.0f}{mark} ({model:.0f})")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


# --------------------------------------------------------------------------------------------
# Precision and recall with w = 1.5 and with the tracker models
# --------------------------------------------------------------------------------------------


def compare_w(
    trackers: Sequence[str],
    models: Mapping[str, TrackerModel] | None = None,
    config: EvaluationConfig = COMPARISON_CONFIG,
    *,
    render_size: tuple[int, int] = (640, 360),
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
    scene: str = "sphere",
) -> dict[str, dict[str, dict[str, dict[str, float | int | None]]]]:
    """Score the rule against each tracker with the paper's w = 1.5 and with the tracker's model.

    The tracker's failures do not depend on the rule's radius (the loop places the camera and
    sets the focal length without it), so each tracker runs once per cell; only the rule's
    prediction is recomputed with the tracker's model as the radius (a second vectorised closed
    loop, with ``config.sim.rule``).

    Parameters
    ----------
    trackers : sequence of str
        Tracker names.
    models : mapping of str to TrackerModel, optional
        The models (default the shipped presets, :func:`uavcine.model.tracker_models.
        tracker_model`).
    config : EvaluationConfig
        The run (``sim.r_max`` is replaced by w = 1.5 and by the tracker's model).
    render_size : (int, int)
        (W, H) of the renders.
    workers : int
        Processes (:func:`uavcine.experiments.tracker_pool.run_cell_jobs`).
    progress : callable, optional
        ``progress(done, total)`` in tracked clips.
    scene : str
        What the clips show (:data:`uavcine.vision.scenes.SCENES`).

    Returns
    -------
    dict
        ``out[tracker][label][row]`` with label ``"w=1.5"`` or ``"w=calibrated"`` (the tracker's
        model) and row a shot name or ``"mean"``: precision, recall, f1 and counts
        (:meth:`uavcine.experiments.metrics.Scores.as_dict`), plus ``out[tracker]["info"]`` with
        the model's coefficients (``info["w"]["w"]`` is its slope) and the tracker's failure rate,
        and ``out[tracker]["agreement_geometric"]`` and ``["agreement_jump"]`` per shot and
        ``"all"`` (:func:`uavcine.experiments.tracker_eval.agreement_row`, w = 1.5).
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

    runs = run_cell_jobs(jobs, render_size=render_size, workers=workers, on_clip=tick, scene=scene)
    # The calibrated R_max is judged on the same loops: one pass per motion (the paper's
    # reading), judged for every shot and tracker model.
    paper = {"paper": ESTIMATORS["paper"]}
    states = {
        m: estimate_loop(
            positions, measured, uav, protocol_motion(m, config.duration_s), base, paper,
            sigma=sigma,
        )["paper"]
        for m in config.motions
    }  # fmt: skip
    out: dict[str, dict[str, dict[str, dict[str, float | int | None]]]] = {}
    for i, name in enumerate(names):
        model = models[name] if models is not None else tracker_model(name)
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
            other = judge_state(states[m], s.coverage, r_max=model).predicted_failure
            conf["w=calibrated"][(s, m)] = cell.judged_pair(other, cell.failure)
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
            "w": {
                "w": round(model.slope, 4),
                "intercept_px": round(model.intercept_px, 4),
                "border_gain": round(model.border_gain, 4),
            },
            "tracker_failure_rate": {"all": round(failures / judged, 6) if judged else None},
        }
        for kind, by_shot in agree.items():
            out[name][f"agreement_{kind}"] = {
                **{s.value: agreement_row([c]) for s, c in by_shot.items()},
                "all": agreement_row(by_shot.values()),
            }
    return out

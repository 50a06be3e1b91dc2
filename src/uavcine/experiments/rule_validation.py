"""Do real trackers obey the rule? Each rule's verdicts against OpenCV trackers' failures.

For every tracker x noise level x motion x shot the protocol's closed loop runs once and the
tracker follows the rendered views (:mod:`uavcine.experiments.tracker_pool`; the expensive part,
cached on disk by :func:`track_ground_truth`). The geometry of the loop (where the UAV flies,
the gimbal, the lens) does not depend on the rule, so every rule is then judged on the *same*
frames, clips and noise draws, in milliseconds (:func:`score_rules`: one pass of the loop per q,
:func:`uavcine.loop.loop_state.estimate_loop`, judged for every variant by
:func:`uavcine.loop.judging.judge_state`):

* ``paper-w1.5``: the paper's rule (Eq 6, the offset from the centre) with R_max = w k r, w = 1.5;
* ``paper-calibrated``: the paper's rule with the tracker's calibrated reach as R_max;
* ``tracker``: the tracker-aware rule (the displacement since frame t within the calibrated
  reach, :mod:`uavcine.model.feasibility`);

each with the paper's causal q and with the constant-velocity Kalman filter's (``kf-cv``), and
the probabilistic form of each with ``kf-cv`` (``kf-cv-prob``: P(failure) > 1/2 under the
filter's predicted Gaussian of the offset, or of the displacement). Positive = tracking failure.
Nothing here is fitted on these clips: the reach comes from the one-frame jump trials of
:mod:`uavcine.experiments.calibration`, other renders altogether.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from uavcine.estimation.estimators import ESTIMATORS
from uavcine.experiments.evaluation import EvaluationConfig
from uavcine.experiments.metrics import Confusion
from uavcine.experiments.options import VALIDATION_DYNAMICS
from uavcine.experiments.tracker_eval import agreement_row
from uavcine.experiments.tracker_pool import CellJob, run_cell_jobs
from uavcine.loop.config import SERVO_PARAMS, SimulationConfig
from uavcine.loop.estimator_loop import EstimatorScores
from uavcine.loop.judging import judge_state
from uavcine.loop.loop_state import estimate_loop
from uavcine.loop.protocol import default_tracks, protocol_motion
from uavcine.loop.servo import GimbalAngles
from uavcine.model.feasibility import PAPER_W, AdaptiveRMax, radius_model
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.sources.sensors import ReceiverPair
from uavcine.util.io import atomic_path
from uavcine.util.validation import FloatArray
from uavcine.vision.scenes import scene_radius

__all__ = [
    "RULE_VARIANTS",
    "THRESHOLDS",
    "CellInputs",
    "RuleScore",
    "TrackerTruth",
    "cell_inputs",
    "score_rules",
    "synthetic_clips",
    "track_ground_truth",
    "validation_config",
    "write_scores",
]


def validation_config(
    seed: int = 0,
    scene: str = "sphere",
    clip_start: str = "first",
    *,
    drone_receiver: str | None = None,
    subject_receiver: str | None = None,
    aim: str = "gnss",
    dynamics: str = VALIDATION_DYNAMICS,
) -> EvaluationConfig:
    """The clips of the validation: one 8 s clip of each shipped cycling track and two 8 s
    synthetic cyclists, LTS and CHASE x LS / CU (the shots of issue 10's measurement, which
    found kappa 0.06 for the paper's rule on LS against KCF), the UAV flying to its setpoints
    at once (``dynamics: teleport``, as in that measurement), white noise, no sweep. Rendering
    and tracking cost 10-80 ms a frame (docs/trackers.md): this is ~25 min of CPU for three
    trackers at three noise levels. In the 3D ``scene`` the loop aims with the subject's
    enclosing radius (:func:`uavcine.vision.scenes.scene_radius`), as ``evaluate --scene 3d``.
    ``clip_start="random"``: each track's clip at a seeded random position in the ride instead
    of its first 8 s. ``drone_receiver``, ``subject_receiver``: presets instead of the white
    noise (both or neither).
    ``aim``, ``dynamics``: the loop's (``aim: visual`` needs a flying UAV,
    :func:`uavcine.experiments.options.check_aim_options`)."""
    sim = SimulationConfig(dynamics=dynamics, aim=aim)  # type: ignore[arg-type]
    if scene != "sphere":
        sim = replace(sim, target_radius=scene_radius(scene, sim.target_radius))
    return EvaluationConfig(
        tracks=default_tracks(),
        synthetic=2,
        clips_per_track=1,
        clip_start=clip_start,
        duration_s=8.0,
        drone_receiver=drone_receiver,
        subject_receiver=subject_receiver,
        seed=seed,
        sigma_sweep=(),
        motions=(MotionType.LTS, MotionType.CHASE),
        shots=(ShotType.LS, ShotType.CU),
        sim=sim,
    )


#: (rule, radius model: "paper" = w k r with w = 1.5, "calibrated" = the tracker's reach).
RULE_VARIANTS: dict[str, tuple[str, str]] = {
    "paper-w1.5": ("paper", "paper"),
    "paper-calibrated": ("paper", "calibrated"),
    "tracker": ("tracker", "calibrated"),
}


@dataclass(frozen=True, slots=True)
class CellInputs:
    """One cell's closed-loop inputs (C, N, 3) [m] and its key."""

    tracker: str
    sigma: float
    motion: MotionType
    shot: ShotType
    true_positions: FloatArray
    measured_positions: FloatArray
    uav_errors: FloatArray
    #: The (subject, UAV) sigmas the estimators assume (Draws); None: ``sigma`` for both.
    assumed: tuple[FloatArray | float, FloatArray | float] | None = None
    #: The (subject, UAV) receivers (Draws.receivers): the receiver-aware filter.
    receivers: ReceiverPair | None = None


def cell_inputs(
    config: EvaluationConfig, tracker: str, sigmas: Sequence[float]
) -> list[CellInputs]:
    """The cells of ``config`` at each noise level, with the protocol's noise draws (the same
    draws, scaled, at every level and for every tracker: common random numbers). With
    receiver presets (``config.subject_receiver``) there is one level, ``sigmas`` is ignored
    and a cell's ``sigma`` is the subject receiver's horizontal sigma (a label)."""
    clips = config.clips()
    positions = np.stack([c.position for c in clips])
    noise = config.noise(clips)
    if config.subject_receiver is not None:
        d = config.at_level(positions, noise)
        label = float(np.asarray(d.sigma).flat[0])
        return [
            CellInputs(
                tracker,
                label,
                m,
                sh,
                positions,
                d.measured,
                d.uav_errors,
                (d.sigma, d.uav_sigma),
                d.receivers,
            )
            for m in config.motions
            for sh in config.shots
        ]
    out = []
    for s in sigmas:
        d = config.at_level(positions, noise, s)
        out += [
            CellInputs(tracker, s, m, sh, positions, d.measured, d.uav_errors)
            for m in config.motions
            for sh in config.shots
        ]
    return out


class TrackerTruth(NamedTuple):
    """A cell's tracker ground truth: failure and judged frames, bool (C, M) each, and with
    ``aim: visual`` the gimbal's pan and tilt (C, M) [rad] the tracker's box steered (the rule
    is judged on those cameras)."""

    failure: np.ndarray
    judged: np.ndarray
    gimbal: GimbalAngles | None = None


def _sim_key(sim: SimulationConfig) -> str:
    """The loop's configuration in the cache key; the gnss aim's as before the aim existed (its
    cached cells keep their names)."""
    if sim.aim != "gnss":
        return repr(sim)
    skip = {"aim", *SERVO_PARAMS}
    body = ", ".join(
        f"{f.name}={getattr(sim, f.name)!r}" for f in fields(sim) if f.name not in skip
    )
    return f"{type(sim).__name__}({body})"


def _key(cell: CellInputs, config: EvaluationConfig, scene: str) -> str:
    h = hashlib.sha256()
    for a in (cell.true_positions, cell.measured_positions, cell.uav_errors):
        h.update(np.ascontiguousarray(a).tobytes())
    sim = _sim_key(config.sim)
    h.update(f"({cell.tracker!r}, {cell.motion.value!r}, {cell.shot.value!r}, {sim})".encode())
    if scene != "sphere":  # the sphere's cached cells keep their names
        h.update(scene.encode())
    return h.hexdigest()[:16]


def synthetic_clips(config: EvaluationConfig) -> tuple[int, ...]:
    """Indices of the synthetic cyclists among ``config``'s clips: the fitted threshold's clips,
    so that the scores are those of the real rides."""
    return tuple(i for i, c in enumerate(config.clips()) if c.name.startswith("synthetic"))


def track_ground_truth(
    config: EvaluationConfig,
    cells: Sequence[CellInputs],
    *,
    cache: Path | None = None,
    workers: int = 1,
    progress: Callable[[int], None] | None = None,
    scene: str = "sphere",
) -> list[TrackerTruth]:
    """The tracker's (failure, judged) frames, bool (C, M) each, for every cell, in order, on
    the rendered views of ``scene`` (:data:`uavcine.vision.scenes.SCENES`; give the 3D scene a
    :func:`validation_config` of the same scene, so that the loop aims with its subject's radius).

    With ``cache`` (a folder), each cell's result is kept in ``<cache>/<hash>.npz`` (the hash
    of its inputs, closed-loop configuration and scene) and reused by later calls.
    """
    out: list[TrackerTruth | None] = [None] * len(cells)
    todo: list[int] = []
    for i, c in enumerate(cells):
        path = None if cache is None else cache / f"{_key(c, config, scene)}.npz"
        if path is not None and path.is_file():
            with np.load(path) as z:
                gimbal = GimbalAngles(z["pan"], z["tilt"]) if "pan" in z else None
                out[i] = TrackerTruth(z["failure"], z["judged"], gimbal)
        else:
            todo.append(i)
    jobs = [
        CellJob(
            kind="validation",
            sigma=cells[i].sigma,
            motion=cells[i].motion,
            shot=cells[i].shot,
            tracker=cells[i].tracker,
            true_positions=cells[i].true_positions,
            measured_positions=cells[i].measured_positions,
            uav_errors=cells[i].uav_errors,
            duration_s=config.duration_s,
            sim=config.sim,
            readings=((config.sim.q_estimator, config.sim.ground_truth),),
            reinit="same",
            assumed=cells[i].assumed,
            receivers=cells[i].receivers,
        )
        for i in todo
    ]
    # In chunks of one job per worker, each cached as soon as it is done: an interrupted run
    # loses at most one chunk.
    step = max(1, workers)
    for k in range(0, len(jobs), step):
        chunk = list(zip(todo[k : k + step], jobs[k : k + step], strict=True))
        runs = run_cell_jobs([j for _, j in chunk], workers=workers, on_clip=progress, scene=scene)
        for (i, _), run in zip(chunk, runs, strict=True):
            result = TrackerTruth(run.tracked.failure, run.tracked.judged, run.gimbal)
            out[i] = result
            if cache is not None:
                cache.mkdir(parents=True, exist_ok=True)
                target = cache / f"{_key(cells[i], config, scene)}.npz"
                arrays = {"failure": result.failure, "judged": result.judged}
                if run.gimbal is not None:
                    arrays |= {"pan": run.gimbal[0], "tilt": run.gimbal[1]}
                with atomic_path(target) as tmp, tmp.open("wb") as fh:
                    np.savez_compressed(fh, **arrays)  # type: ignore[arg-type]
    return [o for o in out if o is not None]


@dataclass(frozen=True, slots=True)
class RuleScore:
    """One rule variant's confusion against a tracker, pooled over a group of cells."""

    tracker: str
    sigma: float
    shot: str
    variant: str
    q: str
    counts: Confusion
    threshold: float | None = None  # the fitted threshold on P(failure) (q "kf-cv-fit")

    def as_dict(self) -> dict[str, object]:
        row = agreement_row([self.counts])
        s = self.counts.scores()
        return {
            "tracker": self.tracker,
            "sigma": self.sigma,
            "shot": self.shot,
            "rule": self.variant,
            "q": self.q,
            "threshold": self.threshold,
            "kappa": row["kappa"],
            "f1": s.f1,
            "precision": s.precision,
            "recall": s.recall,
            "tracker_failure_rate": row["tracker_failure_rate"],
            "predicted_failure_rate": row["geometric_failure_rate"],
            "frames": row["frames"],
        }


def _predictions(
    cell: CellInputs,
    config: EvaluationConfig,
    gimbal: GimbalAngles | None = None,
) -> tuple[dict[tuple[str, str], np.ndarray], dict[str, FloatArray]]:
    """Every (variant, q)'s predicted failures (C, M) on the cell's closed loop, and each
    variant's kf-cv P(failure) (C, M)."""
    motion = protocol_motion(cell.motion, config.duration_s)
    out: dict[tuple[str, str], np.ndarray] = {}
    prob: dict[str, FloatArray] = {}
    # One pass of the loop per q (the reading's and the filter's), judged for every variant.
    sigma, uav_sigma = cell.assumed or (max(cell.sigma, 1e-6), None)
    states = estimate_loop(
        cell.true_positions,
        cell.measured_positions,
        cell.uav_errors,
        motion,
        config.sim,
        {"causal": ESTIMATORS["paper"], "kf-cv": ESTIMATORS["kf-cv"]},
        sigma=sigma,
        uav_sigma=uav_sigma,
        receivers=cell.receivers,
        gimbal=gimbal,
    )
    cov = cell.shot.coverage
    for name, (rule, radius) in RULE_VARIANTS.items():
        model = AdaptiveRMax(PAPER_W) if radius == "paper" else radius_model(cell.tracker)
        out[(name, "causal")] = judge_state(
            states["causal"], cov, rule=rule, r_max=model
        ).predicted_failure
        kf = judge_state(states["kf-cv"], cov, rule=rule, r_max=model)
        out[(name, "kf-cv")] = kf.predicted_failure
        out[(name, "kf-cv-prob")] = EstimatorScores.of(kf).predicted_prob
        prob[name] = kf.p_fail
    return out, prob


#: Thresholds on P(failure) tried by the fitted rule (``kf-cv-fit``).
THRESHOLDS: FloatArray = np.linspace(0.02, 0.98, 49)


def _kappa(c: Confusion) -> float:
    k = agreement_row([c])["kappa"]
    return -1.0 if k is None else float(k)


def score_rules(
    config: EvaluationConfig,
    cells: Sequence[CellInputs],
    truth: Sequence[TrackerTruth | tuple[np.ndarray, np.ndarray]],
    *,
    fit_clips: Sequence[int] = (),
) -> list[RuleScore]:
    """Each rule variant x q against the tracker, per (tracker, sigma, shot), pooled over
    motions and clips, on the tracker's judged frames.

    With ``fit_clips`` (clip indices), every score is made on the *other* clips, and one more
    q, ``kf-cv-fit``, thresholds each variant's P(failure) at the value of :data:`THRESHOLDS`
    that maximises Cohen's kappa on the ``fit_clips`` (per tracker, sigma, shot and variant):
    a threshold fitted on one set of clips, reported on another.
    """
    n_clips = cells[0].true_positions.shape[0] if cells else 0
    fit = np.zeros(n_clips, dtype=bool)
    fit[list(fit_clips)] = True
    report = ~fit
    pooled: dict[tuple[str, float, str, str, str], Confusion] = {}
    # (group, variant) -> per threshold, the fit clips' confusions; and the report clips' scores
    fit_counts: dict[tuple[str, float, str, str], list[Confusion]] = {}
    held: dict[tuple[str, float, str, str], list[tuple[FloatArray, np.ndarray]]] = {}

    def add(key: tuple[str, float, str, str, str], c: Confusion) -> None:
        pooled[key] = pooled.get(key, Confusion()) + c

    for cell, t in zip(cells, truth, strict=True):
        failure, judged = t[0], t[1]
        gimbal = t.gimbal if isinstance(t, TrackerTruth) else None
        predicted, prob = _predictions(cell, config, gimbal)
        rep = judged & report[:, None]
        for (variant, q), pred in predicted.items():
            add(
                (cell.tracker, cell.sigma, cell.shot.value, variant, q),
                Confusion.from_arrays(pred[rep], failure[rep]),
            )
        if not fit.any():
            continue
        on_fit = judged & fit[:, None]
        for variant, p in prob.items():
            group = (cell.tracker, cell.sigma, cell.shot.value, variant)
            counts = [Confusion.from_arrays(p[on_fit] > t, failure[on_fit]) for t in THRESHOLDS]
            old = fit_counts.get(group, [Confusion()] * len(THRESHOLDS))
            fit_counts[group] = [a + b for a, b in zip(old, counts, strict=True)]
            held.setdefault(group, []).append((p[rep], failure[rep]))
    best: dict[tuple[str, float, str, str], float] = {}
    for group, counts in fit_counts.items():
        best[group] = float(THRESHOLDS[int(np.argmax([_kappa(c) for c in counts]))])
        for p, f in held[group]:
            add((*group, "kf-cv-fit"), Confusion.from_arrays(p > best[group], f))
    return [
        RuleScore(*k, counts=v, threshold=best.get(k[:4]) if k[4] == "kf-cv-fit" else None)
        for k, v in pooled.items()
    ]


def write_scores(path: Path, scores: Sequence[RuleScore], meta: Mapping[str, object]) -> None:
    """The scores as JSON (atomically)."""
    doc = {"meta": dict(meta), "scores": [s.as_dict() for s in scores]}
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")

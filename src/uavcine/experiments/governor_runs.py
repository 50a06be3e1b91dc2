"""The shot governor run over the evaluation's cells and the named scenarios: one closed loop
per cell, every policy of :mod:`uavcine.governing.policies` scored on it
(:mod:`uavcine.experiments.governor_eval`), the ``governor`` block of ``uavcine evaluate
--governor``, the scenarios' and seeds' JSON of ``uavcine govern``, and one governed clip for
the renderer and a tracker (``--video``, ``--tracker-truth``). The tables and the figure of these
runs are :mod:`uavcine.report.governor`'s.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from uavcine.estimation.estimators import ESTIMATORS
from uavcine.estimation.names import parse_estimator
from uavcine.experiments.evaluation import EvaluationConfig
from uavcine.experiments.governor_eval import GovernorScore, pool, score, t_interval
from uavcine.experiments.scenarios import ScenarioDraw, scenario
from uavcine.governing.batch import Governed, GovernorInputs, govern, governor_inputs
from uavcine.governing.policies import POLICIES, Smoothness, crop_factor
from uavcine.loop.config import ClosedLoopResult, SimulationConfig
from uavcine.loop.judging import judge_state
from uavcine.loop.loop_state import estimate_loop
from uavcine.loop.params import TOOL_DEFAULTS
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import simulate
from uavcine.model.motions import Motion, MotionType
from uavcine.model.shots import ShotType
from uavcine.util.validation import FloatArray

__all__ = [
    "GOVERNOR_ESTIMATOR",
    "GovernedClip",
    "Scores",
    "governed_clip",
    "governed_loop",
    "governor_json",
    "loss_shares",
    "per_seed_scores",
    "run_cell",
    "run_scenarios",
    "scenario_json",
    "seed_json",
    "seed_rows",
    "servoed_inputs",
]

#: The estimator whose Gaussian gives the governor's P(failure) under the paper's readings
#: (which have none of their own): the tools' (:data:`uavcine.loop.params.TOOL_DEFAULTS`).
GOVERNOR_ESTIMATOR: str = TOOL_DEFAULTS["q_estimator"]

#: ``{policy: {(shot, motion): score}}``.
Scores = dict[str, dict[tuple[ShotType, MotionType], GovernorScore]]


def run_cell(
    true: FloatArray,
    measured: FloatArray,
    uav_error: FloatArray,
    motion: Motion,
    shot: ShotType,
    sim: SimulationConfig,
    *,
    sigma: float,
    sigma_t: FloatArray | None,
    policies: Sequence[str],
    smoothness: Smoothness = Smoothness(),
) -> dict[str, GovernorScore]:
    """One closed loop (the requested shot's), every policy scored on it.

    With ``sim.q_estimator`` an estimator (kf-cv, polyfit-N, ...) the loop is that estimator's
    (its q in Eq 1, the paper's placement) and its Gaussian gives P(failure); with the paper's
    readings, the reading's q and the governor's default estimator's Gaussian. With ``sim.aim``
    ``"visual"`` the loop's gimbal is the servo's on the subject's true image and the candidates
    are judged for it (:func:`servoed_inputs`)."""
    spec = parse_estimator(sim.q_estimator)
    if sim.aim == "visual":
        _, gi = servoed_inputs(
            true, measured, uav_error, motion, shot, sim, sigma=sigma, sigma_t=sigma_t
        )
    elif spec is None:
        res = simulate(true, measured, uav_error, motion, shot.coverage, sim)
        gi = governor_inputs(
            res, true, measured, uav_error, sim, requested=shot.coverage,
            sigma=max(sigma, 1e-3), sigma_t=sigma_t, estimator=GOVERNOR_ESTIMATOR,
        )  # fmt: skip
    else:  # one estimator pass: the loop's verdicts and the governor's P(failure) share it
        state = estimate_loop(
            true, measured, uav_error, motion, sim, {sim.q_estimator: spec}, sigma=sigma
        )[sim.q_estimator]
        gi = governor_inputs(
            judge_state(state, shot.coverage).result(), true, measured, uav_error, sim,
            requested=shot.coverage, sigma=max(sigma, 1e-3), sigma_t=sigma_t, state=state,
        )  # fmt: skip
    crop = crop_factor(sim.camera)
    out = {}
    for p in policies:
        g = govern(gi, p, smoothness=smoothness)
        out[p] = score(
            g.failure, g.shot, g.coverage, g.focal, requested_shot=shot.rank,
            requested_coverage=shot.coverage, fps=sim.fps, crop=crop,
        )  # fmt: skip
    return out


def servoed_inputs(
    true: FloatArray,
    measured: FloatArray,
    uav_error: FloatArray,
    motion: Motion,
    shot: ShotType,
    sim: SimulationConfig,
    *,
    sigma: float,
    sigma_t: FloatArray | None,
) -> tuple[ClosedLoopResult, GovernorInputs]:
    """``aim: visual``: the closed loop at ``shot`` with the servoed gimbal on the subject's true
    image (the geometric ground truth's box) and the governor's inputs on it, from one estimator
    pass (:func:`uavcine.loop.loop_state.estimate_loop`; the servo's pose is shared). The rule's
    verdicts take the loop's own q (``sim.q_estimator``: a paper's reading or an estimator) and
    P(failure) that estimator's Gaussian, or :data:`GOVERNOR_ESTIMATOR`'s for the paper's
    readings, each candidate judged by :func:`uavcine.loop.judging.judge_state`
    (:func:`uavcine.governing.batch.governor_inputs`)."""
    spec = parse_estimator(sim.q_estimator)
    belief = GOVERNOR_ESTIMATOR if spec is None else sim.q_estimator
    specs = {sim.q_estimator: ESTIMATORS["paper"] if spec is None else spec}
    specs[belief] = ESTIMATORS[belief] if spec is None else spec
    s = max(sigma, 1e-3)
    states = estimate_loop(true, measured, uav_error, motion, sim, specs, sigma=s)
    verdict = states[sim.q_estimator]
    res = judge_state(verdict, shot.coverage).result()
    gi = governor_inputs(
        res, true, measured, uav_error, sim, requested=shot.coverage, sigma=s, sigma_t=sigma_t,
        state=states[belief], verdict=verdict,
    )  # fmt: skip
    return res, gi


def _block(scores: Mapping[tuple[ShotType, MotionType], GovernorScore]) -> dict[str, object]:
    shots = list(dict.fromkeys(s for s, _ in scores))
    motions = list(dict.fromkeys(m for _, m in scores))
    return {
        "by_shot": {
            s.value: pool(scores[(s, m)] for m in motions if (s, m) in scores).as_dict()
            for s in shots
        },
        "by_motion": {
            m.value: pool(scores[(s, m)] for s in shots if (s, m) in scores).as_dict()
            for m in motions
        },
        "all": pool(scores.values()).as_dict(),
    }


def governor_json(config: EvaluationConfig, policy: str) -> dict[str, object]:
    """``{"governor": ...}`` for ``uavcine evaluate --governor POLICY``: the policy on the
    evaluation's clips and noise, every motion x shot cell, beside the fixed shot."""
    if policy not in POLICIES:
        raise ValueError(f"unknown policy {policy!r} (expected one of: {', '.join(POLICIES)})")
    clips = config.clips()
    true = np.stack([c.position for c in clips])
    z_target, z_uav, lag = config.noise(clips)
    sigma = config.noise_sigma
    measured, uav = true + lag + sigma * z_target, sigma * z_uav
    names = list(dict.fromkeys(["fixed", policy]))
    cells: Scores = {p: {} for p in names}
    for m in config.motions:
        motion = protocol_motion(m, config.duration_s)
        for s in config.shots:
            out = run_cell(
                true, measured, uav, motion, s, config.sim, sigma=sigma, sigma_t=None,
                policies=names,
            )  # fmt: skip
            for p in names:
                cells[p][(s, m)] = out[p]
    block = {"policy": policy, **_block(cells[policy]), "fixed": _block(cells["fixed"])}
    return {"governor": block}


def run_scenarios(
    names: Sequence[str],
    *,
    motions: Sequence[MotionType],
    shots: Sequence[ShotType],
    synthetic: int,
    duration_s: float,
    seed: int,
    sim: SimulationConfig,
    policies: Sequence[str] = POLICIES,
    smoothness: Smoothness = Smoothness(),
    progress: Callable[[str, int, int], None] | None = None,
) -> dict[str, Scores]:
    """Every policy on every named scenario (:mod:`uavcine.experiments.scenarios`);
    ``progress(what, done, total)`` is called before each closed loop (one per scenario,
    motion and shot)."""
    out: dict[str, Scores] = {}
    total = len(names) * len(motions) * len(shots)
    done = 0
    for name in names:
        sc = scenario(name)
        d = sc.draw(synthetic=synthetic, duration_s=duration_s, fps=sim.fps, seed=seed)
        cells: Scores = {p: {} for p in policies}
        for m in motions:
            motion = sc.motion(m, duration_s)
            for s in shots:
                if progress is not None:
                    progress(f"{name}, {m.value}, {s.value}", done, total)
                done += 1
                res = run_cell(
                    d.true, d.measured, d.uav_error, motion, s, sim, sigma=sc.sigma,
                    sigma_t=d.sigma_t, policies=policies, smoothness=smoothness,
                )  # fmt: skip
                for p in policies:
                    cells[p][(s, m)] = res[p]
        out[name] = cells
    return out


def scenario_json(results: Mapping[str, Scores]) -> dict[str, object]:
    """``{scenario: {policy: block}}``, JSON-ready."""
    return {n: {p: _block(c) for p, c in r.items()} for n, r in results.items()}


def per_seed_scores(
    per_seed: Sequence[Mapping[str, Scores]],
) -> dict[str, dict[str, dict[str, list[float]]]]:
    """``{scenario: {policy: {score: [one value per seed]}}}``: loss, loss / fixed, fidelity,
    switches per minute, each pooled over the seed's cells."""
    out: dict[str, dict[str, dict[str, list[float]]]] = {}
    for results in per_seed:
        for name, scores in results.items():
            base = pool(scores["fixed"].values()).loss_rate if "fixed" in scores else math.nan
            for p, cells in scores.items():
                s = pool(cells.values())
                row = out.setdefault(name, {}).setdefault(p, {})
                row.setdefault("loss_rate", []).append(s.loss_rate)
                row.setdefault("loss_share", []).append(
                    s.loss_rate / base if base > 0 else math.nan
                )
                row.setdefault("fidelity", []).append(s.fidelity)
                row.setdefault("switches_per_min", []).append(s.switches_per_min)
    return out


def seed_json(per_seed: Sequence[Mapping[str, Scores]], seeds: Sequence[int]) -> dict[str, object]:
    """The scores over seeds, JSON-ready: per scenario and policy, each score's mean, 95 %
    t-interval over the seeds (:func:`uavcine.experiments.governor_eval.t_interval`) and the
    values per seed."""
    rows = per_seed_scores(per_seed)
    return {
        "seeds": list(seeds),
        "interval": "95 % Student-t over seeds",
        "scenarios": {
            n: {p: {k: _interval_json(v) for k, v in r.items()} for p, r in by_policy.items()}
            for n, by_policy in rows.items()
        },
    }


def loss_shares(rows: Mapping[str, Mapping[str, float]]) -> dict[str, dict[str, float]]:
    """One seed's ``--tracker-truth`` rows ``{policy: {key: value}}`` with each loss rate also
    as a share of ``fixed``'s on the same clips (``tracker_loss_share``,
    ``geometric_loss_share``; NaN where ``fixed`` lost nothing): the goal's "losses <= 1/2 of
    fixed's" per seed, whose interval over seeds :func:`seed_rows` gives."""
    out = {p: dict(r) for p, r in rows.items()}
    for kind in ("tracker", "geometric"):
        base = float(rows["fixed"][f"{kind}_loss_rate"])
        for r in out.values():
            rate = float(r[f"{kind}_loss_rate"])
            r[f"{kind}_loss_share"] = rate / base if base > 0 else math.nan
    return out


def _interval_json(values: Sequence[float]) -> dict[str, object]:
    """A score over seeds, JSON-ready: mean, 95 % t-interval and the values per seed, rounded
    to 6 digits; null where a value is NaN (a share of a ``fixed`` that lost nothing)."""

    def number(x: object) -> object:
        return None if isinstance(x, float) and math.isnan(x) else x

    iv = t_interval(values)
    return {
        **iv.as_dict(),
        "mean": number(round(iv.mean, 6)),
        "ci95": [number(round(iv.low, 6)), number(round(iv.high, 6))],
        "per_seed": [number(round(x, 6)) for x in values],
    }


def seed_rows(
    per_seed: Sequence[Mapping[str, Mapping[str, float]]], keys: Sequence[str]
) -> dict[str, dict[str, dict[str, object]]]:
    """``{policy: {key: mean, ci95, per_seed}}`` of rows ``{policy: {key: value}}``, one
    mapping per seed (``--tracker-truth``'s rows)."""
    out: dict[str, dict[str, dict[str, object]]] = {}
    for p in per_seed[0]:
        out[p] = {}
        for k in keys:
            out[p][k] = _interval_json([float(rows[p][k]) for rows in per_seed])
    return out


@dataclass(frozen=True, slots=True)
class GovernedClip:
    """One clip of a scenario, its closed loop at the requested shot, the candidates and the
    ``fixed`` and governed choices (``governed[policy]``, each (1, M)); ``motion`` the UAV's
    (a servoed gimbal's tracker ground truth flies the loop again, frame by frame)."""

    scenario: str
    policy: str
    draw: ScenarioDraw
    result: ClosedLoopResult
    inputs: GovernorInputs
    governed: dict[str, Governed]
    motion: Motion


def governed_clip(
    name: str,
    motion_type: MotionType,
    shot: ShotType,
    sim: SimulationConfig,
    policy: str,
    *,
    duration_s: float,
    seed: int,
    smoothness: Smoothness = Smoothness(),
    synthetic: int = 1,
    others: Sequence[str] = (),
) -> GovernedClip:
    """The first ``synthetic`` riders of scenario ``name`` (seed ``seed``) under ``policy``
    (and ``fixed`` and ``others``: ``governed`` has each); with ``sim.aim`` ``"visual"`` the
    servoed loop (:func:`servoed_inputs`)."""
    for p in (policy, *others):
        if p not in POLICIES:
            raise ValueError(f"unknown policy {p!r} (expected one of: {', '.join(POLICIES)})")
    sc = scenario(name)
    d = sc.draw(synthetic=synthetic, duration_s=duration_s, fps=sim.fps, seed=seed)
    motion = sc.motion(motion_type, duration_s)
    if sim.aim == "visual":
        res, gi = servoed_inputs(
            d.true, d.measured, d.uav_error, motion, shot, sim, sigma=sc.sigma, sigma_t=d.sigma_t
        )
    else:
        res = simulate(d.true, d.measured, d.uav_error, motion, shot.coverage, sim)
        gi = governor_inputs(
            res, d.true, d.measured, d.uav_error, sim, requested=shot.coverage,
            sigma=max(sc.sigma, 1e-3), sigma_t=d.sigma_t,
        )  # fmt: skip
    names = dict.fromkeys(["fixed", policy, *others])
    governed = {p: govern(gi, p, smoothness=smoothness) for p in names}
    return GovernedClip(name, policy, d, res, gi, governed, motion)


def governed_loop(clip: GovernedClip, policy: str) -> ClosedLoopResult:
    """The closed loop with ``policy``'s focal lengths (the camera poses do not depend on the
    shot) and the radius at them: what the drone would shoot, for the renderer and a tracker."""
    g = clip.governed[policy]
    reach = clip.inputs.reach(g.focal, g.coverage)
    return replace(
        clip.result,
        focal_length=g.focal,
        r_max_px=reach,
        zoom_clamped=np.zeros(g.focal.shape, dtype=bool),
        failure=g.failure,
    )

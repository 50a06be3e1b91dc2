"""Is P(failure) calibrated? Reliability diagrams, Brier scores and the mean predicted against the
observed failure rate, for the estimators' probabilistic rule.

A probability is calibrated when, of the frames given P = p, a fraction p fails. :func:`reliability`
bins the frames by their predicted probability (vectorised: one ``bincount`` per statistic) and
gives, per bin, the mean predicted and the observed rate, with the Brier score
mean((P - y)^2) and its Murphy decomposition (reliability - resolution + uncertainty).

:func:`simulate_reliability` runs the closed loop (:func:`uavcine.loop.simulation.
simulate_estimators`, the ULM placement, geometric ground truth) on synthetic cyclists with white
noise on the target's and the UAV's fixes, over noise levels x motion types x shot types, and
collects (P, failure) for each estimator, twice: with the UAV receiver's variance in the
predicted covariance (``uav_sigma = sigma``, what the loop does by default) and without it
(``uav_sigma = 0``). The ground truth compares the true and the predicted target's images seen
by the same actual camera, so the UAV's own error shifts both alike and cancels to first order:
counting it in the covariance made the probabilities 12 % too pessimistic (docs/model.md,
"P(failure) calibration"), so the loop now counts it for the tracker-aware rule only, and the
two runs coincide for the paper's rule.

    python -m uavcine.report.reliability --json out/reliability.json --figure out/reliability.png
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from uavcine.estimation.estimators import ESTIMATORS
from uavcine.loop.params import default
from uavcine.loop.simulation import SimulationConfig, simulate_estimators
from uavcine.model.motions import MotionType, make_motion
from uavcine.model.shots import ShotType
from uavcine.sources.synthetic import synthetic_cyclist
from uavcine.util.validation import FloatArray

__all__ = ["DEFAULT_SIGMAS", "Reliability", "reliability", "simulate_reliability", "summarise"]

#: Noise levels of the default run [m] (where failures occur at all: docs/sweeps.md).
DEFAULT_SIGMAS: tuple[float, ...] = (0.1, 0.2, 0.3, 0.5)


@dataclass(frozen=True, slots=True)
class Reliability:
    """Calibration of probabilities P against outcomes y.

    Attributes
    ----------
    edges : ndarray, shape (B + 1,)
        Bin edges of P (equal widths on [0, 1]).
    predicted, observed : ndarray, shape (B,)
        Mean P and failure rate per bin (nan where a bin is empty).
    counts : ndarray, shape (B,)
        Frames per bin.
    brier : float
        mean((P - y)^2).
    reliability_term, resolution, uncertainty : float
        Murphy's decomposition over the bins: brier ~ reliability - resolution + uncertainty.
    mean_predicted, observed_rate : float
        mean(P) and mean(y).
    n : int
        Frames.
    """

    edges: FloatArray
    predicted: FloatArray
    observed: FloatArray
    counts: np.ndarray
    brier: float
    reliability_term: float
    resolution: float
    uncertainty: float
    mean_predicted: float
    observed_rate: float
    n: int

    @property
    def relative_bias(self) -> float:
        """mean(P) / mean(y) - 1: > 0 too pessimistic, < 0 too optimistic."""
        return self.mean_predicted / self.observed_rate - 1.0

    def to_json(self) -> dict[str, Any]:
        """JSON-ready (nan bins as None)."""

        def clean(a: np.ndarray) -> list[float | None]:
            return [None if not np.isfinite(v) else round(float(v), 6) for v in a]

        return {
            "n": self.n,
            "brier": round(self.brier, 6),
            "reliability": round(self.reliability_term, 6),
            "resolution": round(self.resolution, 6),
            "uncertainty": round(self.uncertainty, 6),
            "mean_predicted": round(self.mean_predicted, 6),
            "observed_rate": round(self.observed_rate, 6),
            "relative_bias": round(self.relative_bias, 6),
            "edges": clean(self.edges),
            "predicted": clean(self.predicted),
            "observed": clean(self.observed),
            "counts": [int(c) for c in self.counts],
        }


def reliability(p: ArrayLike, y: ArrayLike, *, bins: int = 10) -> Reliability:
    """The reliability diagram's numbers and the Brier score of probabilities ``p`` for the
    outcomes ``y`` (same shape, any; bool or 0/1).

    >>> r = reliability([0.1, 0.1, 0.9, 0.9], [0, 0, 1, 1], bins=2)
    >>> round(r.brier, 3), r.counts.tolist()
    (0.01, [2, 2])
    """
    pa = np.asarray(p, dtype=np.float64).ravel()
    ya = np.asarray(y, dtype=np.float64).ravel()
    if pa.shape != ya.shape or pa.size == 0:
        raise ValueError(f"'p' and 'y' must have one non-empty shape: {pa.shape}, {ya.shape}")
    if not ((pa >= 0) & (pa <= 1)).all():
        raise ValueError("'p' must be probabilities in [0, 1]")
    edges = np.linspace(0.0, 1.0, bins + 1)
    idx = np.minimum((pa * bins).astype(np.int64), bins - 1)
    counts = np.bincount(idx, minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        predicted = np.bincount(idx, pa, minlength=bins) / counts
        observed = np.bincount(idx, ya, minlength=bins) / counts
    rate = float(ya.mean())
    full = counts > 0
    w = counts[full] / pa.size
    return Reliability(
        edges=edges,
        predicted=predicted,
        observed=observed,
        counts=counts,
        brier=float(np.mean((pa - ya) ** 2)),
        reliability_term=float(np.sum(w * (predicted[full] - observed[full]) ** 2)),
        resolution=float(np.sum(w * (observed[full] - rate) ** 2)),
        uncertainty=rate * (1.0 - rate),
        mean_predicted=float(pa.mean()),
        observed_rate=rate,
        n=int(pa.size),
    )


def simulate_reliability(
    *,
    estimators: Sequence[str] = ("kf-cv", "kf-ca"),
    sigmas: Sequence[float] = DEFAULT_SIGMAS,
    motions: Sequence[MotionType] = tuple(MotionType),
    shots: Sequence[ShotType] = (ShotType.LS, ShotType.MCU, ShotType.CU),
    clips: int = 4,
    duration_s: float = 20.0,
    seed: int = 0,
    rule: str = "paper",
    tracker: str = "paper",
    fps: float = default("fps"),
    dynamics: str = "teleport",
) -> dict[tuple[str, str], tuple[FloatArray, np.ndarray]]:
    """(P, failure) pooled over the cells, per (estimator, variance model).

    The variance models are ``"with-uav"`` (the UAV receiver's sigma^2 in the covariance, the
    loop's default) and ``"estimator-only"`` (module docstring). Clips are synthetic cyclists
    ``seed .. seed + clips - 1``; every sigma draws its own noise from ``seed``.

    ``dynamics`` defaults to the teleporting UAV: P(failure) is predicted for the commanded pose
    (the setpoint and the look-at gimbal, like Eq (1)), which is where a teleporting UAV is. A
    flying UAV (``"m210-z30"``) lags behind and smooths the setpoints' jitter, so its frames fail
    less than predicted: 15 % pessimistic on this test's small run (kf-cv, sigma 0.3 m).
    """
    config = SimulationConfig.from_params(
        {"fps": fps, "rule": rule, "tracker": tracker, "dynamics": dynamics}
    )
    rides = np.stack(
        [synthetic_cyclist(duration_s, fps, seed=seed + k).position for k in range(clips)]
    )
    specs = {name: ESTIMATORS[name] for name in estimators}
    out: dict[tuple[str, str], tuple[list[FloatArray], list[np.ndarray]]] = {
        (name, model): ([], []) for name in estimators for model in ("with-uav", "estimator-only")
    }
    for i, sigma in enumerate(sigmas):
        rng = np.random.default_rng([seed, i])
        measured = rides + sigma * rng.standard_normal(rides.shape)
        uav = sigma * rng.standard_normal(rides.shape)
        for motion_type in motions:
            motion = make_motion(motion_type)
            for shot in shots:
                for model, uav_sigma in (("with-uav", sigma), ("estimator-only", 0.0)):
                    scores = simulate_estimators(
                        rides,
                        measured,
                        uav,
                        motion,
                        shot.coverage,
                        config,
                        specs,
                        sigma=sigma,
                        uav_sigma=uav_sigma,
                    )
                    for name, s in scores.items():
                        out[(name, model)][0].append(s.p_fail.ravel())
                        out[(name, model)][1].append(s.result.failure.ravel())
    return {k: (np.concatenate(v[0]), np.concatenate(v[1])) for k, v in out.items()}


def summarise(
    samples: dict[tuple[str, str], tuple[FloatArray, np.ndarray]], *, bins: int = 10
) -> dict[str, dict[str, Reliability]]:
    """:func:`reliability` of each (estimator, variance model): ``{estimator: {model: ...}}``."""
    out: dict[str, dict[str, Reliability]] = {}
    for (name, model), (p, y) in samples.items():
        out.setdefault(name, {})[model] = reliability(p, y, bins=bins)
    return out

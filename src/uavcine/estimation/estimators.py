"""Estimators of the next frame's velocity deviation q and their failure probability.

The paper predicts the target's next position by uniform linear motion (ULM) from the last two
noisy positions, p^_{t+1} = 2 z_t - z_{t-1}, and estimates the deviation of the next frame from
that prediction, q_t [m/s], as the difference of the last two noisy velocities,
q_t = F (z_t - 2 z_{t-1} + z_{t-2}). Every estimator here predicts the next *true* position
p_{t+1} from the measurements z_0 .. z_t (causal) and reports

* ``position``: its prediction p*_{t+1} [m]; the estimated deviation from ULM is then
  q*_t = F (p*_{t+1} - p^_{t+1}) (what Eq 1 needs);
* ``velocity``: its predicted velocity at t + 1 [m/s] (a TCS heading, when the UAV is placed by
  the estimator instead of by ULM);
* ``variance``: the per-axis variance of p_{t+1} - p*_{t+1} [m^2] under its own model, which
  gives a *probability* of a tracking failure instead of a yes/no (:func:`disk_exceedance`).

Estimators (:class:`EstimatorSpec`, named presets in :data:`ESTIMATORS`):

``polyfit``
    Least-squares polynomial (degree 2: constant acceleration) over the last ``window`` noisy
    positions, extrapolated one frame: a fixed FIR filter, p*_{t+1} = sum_j w_j z_{t-j}. With
    ``window = 3`` it interpolates and p*_{t+1} - p^_{t+1} = z_t - 2 z_{t-1} + z_{t-2}: exactly
    the paper's q (preset ``"paper"``). Variance sigma^2 sum_j w_j^2 (measurement noise only;
    the model error of a real, jerky target is not in it).
``kalman-cv`` / ``kalman-ca``
    Per-axis Kalman filters with a constant-velocity (white acceleration) or constant-
    acceleration (white jerk) model, measurement noise the sensor sigma. See below.

The Kalman filters are in :mod:`uavcine.estimation.kalman`, the failure probability in
:mod:`uavcine.estimation.failure`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from uavcine.estimation.kalman import kalman_filter
from uavcine.estimation.models import polyfit_weights
from uavcine.util.validation import FloatArray, nonnegative_float, positive_float

__all__ = [
    "ESTIMATORS",
    "ESTIMATOR_KINDS",
    "Estimate",
    "EstimatorSpec",
    "estimate",
    "polyfit_weights",
]

EstimatorKind = Literal["paper", "polyfit", "kalman-cv", "kalman-ca"]
ESTIMATOR_KINDS: tuple[str, ...] = ("paper", "polyfit", "kalman-cv", "kalman-ca")

#: Default process-noise spectral densities (module docstring): white acceleration [m^2/s^3]
#: for CV, white jerk [m^2/s^5] for CA.
DEFAULT_Q_CV = 0.3
DEFAULT_Q_CA = 0.1


@dataclass(frozen=True, slots=True)
class EstimatorSpec:
    """An estimator of the next position and of its uncertainty.

    Attributes
    ----------
    kind : {"paper", "polyfit", "kalman-cv", "kalman-ca"}
        ``"paper"`` is the paper's reading of q chosen by ``SimulationConfig.q_estimator``
        (causal, lookahead, oracle; handled by :mod:`uavcine.loop.simulation`, which has the data
        the non-causal readings need). The others are described in the module docstring.
    window : int
        ``polyfit``: number of positions fitted (>= degree + 1).
    degree : int
        ``polyfit``: polynomial degree (2 = constant acceleration, 1 = constant velocity).
    process_noise : float or None
        Kalman: spectral density q of the white acceleration (CV) [m^2/s^3] or jerk (CA)
        [m^2/s^5]; None for the default (:data:`DEFAULT_Q_CV`, :data:`DEFAULT_Q_CA`).
    steady_state : bool
        Kalman: run with the steady-state gain as an IIR filter (module docstring).
    """

    kind: EstimatorKind
    window: int = 3
    degree: int = 2
    process_noise: float | None = None
    steady_state: bool = False

    def __post_init__(self) -> None:
        if self.kind not in ESTIMATOR_KINDS:
            raise ValueError(f"'kind' must be one of {', '.join(ESTIMATOR_KINDS)}: {self.kind!r}")
        for name in ("window", "degree"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool):
                raise ValueError(f"'{name}' must be an integer: {value!r}")
        if self.degree < 0:
            raise ValueError(f"'degree' must be >= 0: {self.degree}")
        if self.window < self.degree + 1:
            raise ValueError(f"'window' must be >= degree + 1 = {self.degree + 1}: {self.window}")
        if self.process_noise is not None:
            object.__setattr__(
                self, "process_noise", nonnegative_float(self.process_noise, "process_noise")
            )

    @property
    def q(self) -> float:
        """The process noise density in use (the default when ``process_noise`` is None)."""
        if self.process_noise is not None:
            return self.process_noise
        return DEFAULT_Q_CA if self.kind == "kalman-ca" else DEFAULT_Q_CV

    def params(self) -> dict[str, object]:
        """The fields that matter for this kind, JSON-ready (cell ids hash them)."""
        out: dict[str, object] = {"kind": self.kind}
        if self.kind == "polyfit":
            out.update(window=self.window, degree=self.degree)
        elif self.kind in ("kalman-cv", "kalman-ca"):
            out.update(process_noise=self.q, steady_state=self.steady_state)
        return out


#: Named estimators. ``paper`` follows ``SimulationConfig.q_estimator``; with the causal
#: reading it gives the same numbers as ``polyfit-3``.
ESTIMATORS: Mapping[str, EstimatorSpec] = {
    "paper": EstimatorSpec("paper"),
    "polyfit-3": EstimatorSpec("polyfit", window=3),
    "polyfit-5": EstimatorSpec("polyfit", window=5),
    "polyfit-9": EstimatorSpec("polyfit", window=9),
    "kf-cv": EstimatorSpec("kalman-cv"),
    "kf-ca": EstimatorSpec("kalman-ca"),
    "kf-cv-ss": EstimatorSpec("kalman-cv", steady_state=True),
    "kf-ca-ss": EstimatorSpec("kalman-ca", steady_state=True),
}


@dataclass(frozen=True, slots=True)
class Estimate:
    """Predictions of decisions t = 2 .. N-2 about frame t + 1 (M = N - 3 of them).

    Attributes
    ----------
    position : ndarray, shape (C, M, 3)
        Predicted target position p*_{t+1}, WCS [m].
    velocity : ndarray, shape (C, M, 3)
        Predicted target velocity at t + 1, WCS [m/s].
    variance : ndarray, shape (M, 3)
        Variance of p_{t+1} - p*_{t+1} per WCS axis under the estimator's model [m^2] (the same
        for every clip: the models are linear and time-invariant).
    step_covariance : ndarray, shape (M, 3), optional
        Covariance of that error with the previous decision's (p_t - p*_t) [m^2], where the
        estimator gives it (:func:`uavcine.estimation.fixes_filter.kalman_cv_fixes`).
    """

    position: FloatArray
    velocity: FloatArray
    variance: FloatArray
    step_covariance: FloatArray | None = None


# --- Polynomial fits -------------------------------------------------------------------


def _polyfit_estimate(
    z: FloatArray, fps: float, sigma2: FloatArray, window: int, degree: int
) -> Estimate:
    c, n, _ = z.shape
    t = np.arange(2, n - 1)
    m = t.shape[0]
    position = np.empty((c, m, 3))
    velocity = np.empty((c, m, 3))
    variance = np.empty((m, 3))
    full = t >= window - 1
    # Frames with a full window: one FIR filter (a sliding dot product).
    if full.any():
        wp, wv = polyfit_weights(window, degree)
        windows = np.lib.stride_tricks.sliding_window_view(z, window, axis=1)  # (C, N-w+1, 3, w)
        # The window ending at t starts at t - window + 1 and holds z_{t-window+1} .. z_t, so
        # the weights (newest first) are applied reversed.
        sel = windows[:, t[full] - window + 1]
        position[:, full] = sel @ wp[::-1]
        velocity[:, full] = (sel @ wv[::-1]) * fps
        variance[full] = sigma2 * float(wp @ wp)  # Var = sigma^2 sum w^2
    # The first frames have fewer samples: fit all of them (at least degree + 1 = 3 at t = 2).
    for i in np.flatnonzero(~full):
        k = int(t[i]) + 1
        wp, wv = polyfit_weights(k, min(degree, k - 1))
        sel = z[:, t[i] - k + 1 : t[i] + 1]  # (C, k, 3), oldest first
        position[:, i] = np.einsum("j,cjx->cx", wp[::-1], sel)
        velocity[:, i] = np.einsum("j,cjx->cx", wv[::-1], sel) * fps
        variance[i] = sigma2 * float(wp @ wp)
    return Estimate(position, velocity, variance)


def estimate(spec: EstimatorSpec, measured: ArrayLike, fps: float, sigma: ArrayLike) -> Estimate:
    """Run a causal estimator over C clips (``polyfit``, ``kalman-cv``, ``kalman-ca``).

    Parameters
    ----------
    spec : EstimatorSpec
        Which estimator; ``kind="paper"`` needs the simulation's readings and is handled by
        :func:`uavcine.loop.simulation.simulate_estimators` (ValueError here).
    measured : array_like, shape (C, N, 3)
        Noisy target positions, WCS [m]; N >= 4.
    fps : float
        Frame rate F [Hz].
    sigma : float or array_like, shape (3,)
        The sensor's standard deviation per axis [m] (Kalman R, polyfit variance).

    Returns
    -------
    Estimate
        For decisions t = 2 .. N-2.
    """
    z = np.asarray(measured, dtype=np.float64)
    if z.ndim != 3 or z.shape[-1] != 3:
        raise ValueError(f"'measured' must have shape (C, N, 3): got {z.shape}")
    if z.shape[1] < 4:
        raise ValueError(f"a clip needs at least 4 frames: got {z.shape[1]}")
    fps = positive_float(fps, "fps")
    s = np.broadcast_to(np.asarray(sigma, dtype=np.float64), (3,))
    if not np.isfinite(s).all() or (s < 0).any():
        raise ValueError(f"'sigma' must be finite and >= 0: {s.tolist()}")
    sigma2 = s**2
    if spec.kind == "paper":
        raise ValueError("the 'paper' estimator is evaluated by uavcine.loop.simulation")
    if spec.kind == "polyfit":
        return _polyfit_estimate(z, fps, sigma2, spec.window, spec.degree)
    model: Literal["cv", "ca"] = "cv" if spec.kind == "kalman-cv" else "ca"
    pred, var = kalman_filter(
        z, fps, s, model=model, process_noise=spec.q, steady_state=spec.steady_state
    )
    sl = slice(2, z.shape[1] - 1)  # decisions t = 2 .. N-2 use x_{t+1|t}
    return Estimate(
        np.ascontiguousarray(pred[:, sl, :, 0]),
        np.ascontiguousarray(pred[:, sl, :, 1]),
        np.ascontiguousarray(var[sl, :, 0, 0]),
    )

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

Kalman filter: choice of implementation
---------------------------------------
The model is time-invariant and identical for every clip and axis, so the covariances and the
gains do not depend on the data. :func:`riccati` iterates them once per run (a loop over time on
n x n matrices, n = 2 or 3, shared by all clips); the state recursion is then a loop over time
in numpy, vectorised over clips and axes (``(C, 3, n)`` arrays: ~900 small steps per 30 s clip,
a few ms). This **time-varying** filter (the default) is the exact optimal filter from its
start-up, and its predicted covariance, which the probabilistic rule uses, is right during the
start-up transient (large at first, shrinking to the steady state in a few seconds).

``steady_state=True`` uses the limit gain instead (:func:`steady_state_gain`, the discrete
algebraic Riccati equation): the filter is then a linear time-invariant IIR filter, run by
:func:`scipy.signal.lfilter` along time with no Python loop over the data, and its variance is
the steady-state one for every frame (too small during the first second). Both start from the
same state (below); after the gain has converged the two agree to rounding (a test checks it).

Start-up: the filter is initialised at frame k0 = n - 1 from the exact polynomial through the
first n measurements (CV: position z_1, velocity F (z_1 - z_0); CA: the quadratic through
z_0, z_1, z_2 at t = 2), with covariance P0 = G R G' (G the linear map from those measurements
to the state; the process noise over two frames is neglected). The first decision (t = 2) of a
CA filter then predicts 3 z_2 - 3 z_1 + z_0, the paper's estimate.

Process noise (white-noise models, per axis, dt = 1 / F, Bar-Shalom, Li & Kirubarajan 2001,
Sections 6.2.2 and 6.2.3):

    CV: x = [p, v],    F = [[1, dt], [0, 1]],
        Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]],            q [m^2/s^3] (acceleration PSD)
    CA: x = [p, v, a], F = [[1, dt, dt^2/2], [0, 1, dt], [0, 0, 1]],
        Q = q [[dt^5/20, dt^4/8, dt^3/6], [dt^4/8, dt^3/3, dt^2/2], [dt^3/6, dt^2/2, dt]],
                                                           q [m^2/s^5] (jerk PSD)
    H = [1, 0(, 0)],   R = sigma^2.

The default densities are moment-matched to the targets' true kinematics, not tuned on any
score: for a white-acceleration model the velocity changes over a lag L have variance q L, so
q_cv = Var(v(t + L) - v(t)) / L; likewise q_ca from the acceleration changes. Over L = 1 s, per
horizontal axis, the shipped tracks give q_cv ~ 0.15 m^2/s^3 and q_ca ~ 0.06-0.10 m^2/s^5, the
synthetic cyclists 0.6 and 0.14-0.19 (vertical: far less); we use q_cv = 0.3 and q_ca = 0.1, on
every axis (``docs/sweeps.md`` shows how little the scores move with them).

Failure probability
-------------------
Given the predicted mean m and covariance S of the target's image offset from the image centre
(pixels; :func:`uavcine.loop.simulation.simulate_estimators` projects them onto the image axes r1,
r2), a failure is |offset| > R_max, and :func:`disk_exceedance` gives P(|X| > R) for the 2D
Gaussian X ~ N(m, S) without Monte Carlo (|X|^2 is a generalised chi-square with 2 degrees of
freedom; |X| is Hoyt-distributed when m = 0):

* isotropic S = s^2 I (per-axis filters with one sigma, projected on square pixels: the case
  of the simulation): P = Q_1(|m| / s, R / s), the Marcum Q function, i.e. the non-central
  chi-square's survival function, exact;
* otherwise an exact 1D integral along S's major axis of the Gaussian density times the
  probability of the chord across the disk, by Gauss-Legendre on pieces split where the
  integrand turns sharply (any anisotropy, any size against the disk; see its Notes).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import solve_discrete_are
from scipy.signal import lfilter, ss2tf
from scipy.special import ndtr
from scipy.stats import ncx2

from uavcine.util.validation import FloatArray, nonnegative_float, positive_float

__all__ = [
    "ESTIMATORS",
    "ESTIMATOR_KINDS",
    "Estimate",
    "EstimatorSpec",
    "ca_model",
    "cv_model",
    "disk_exceedance",
    "estimate",
    "kalman_filter",
    "polyfit_weights",
    "riccati",
    "steady_state_gain",
]

EstimatorKind = Literal["paper", "polyfit", "kalman-cv", "kalman-ca"]
ESTIMATOR_KINDS: tuple[str, ...] = ("paper", "polyfit", "kalman-cv", "kalman-ca")

#: Default process-noise spectral densities (module docstring): white acceleration [m^2/s^3]
#: for CV, white jerk [m^2/s^5] for CA.
DEFAULT_Q_CV = 0.3
DEFAULT_Q_CA = 0.1

#: Smallest measurement variance the filters use [m^2]: sigma = 0 would make the innovation
#: variance 0 at start-up (0/0 gains). 1e-4 m is far below any sigma of interest.
_R_FLOOR = 1e-8

#: ``steady_state=True`` switches to the limit gain once every gain component is within this
#: fraction of the largest limit gain component.
STEADY_STATE_TOL = 1e-9
_BLOCK = 128  # Riccati steps per block while waiting for the gain to converge
_E0 = np.array([1.0, 0.0, 0.0])  # H = e0' (position measurements)

#: Quadrature nodes of :func:`disk_exceedance`.
DEFAULT_NODES = 64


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
    """

    position: FloatArray
    velocity: FloatArray
    variance: FloatArray


# --- Motion models and Riccati recursions ------------------------------------------------


def cv_model(fps: float, process_noise: float) -> tuple[FloatArray, FloatArray]:
    """Constant-velocity model of one axis: (F, Q), each (2, 2), state [p, v] (module docstring).

    Parameters
    ----------
    fps : float
        Frame rate F [Hz]; the step is dt = 1 / F.
    process_noise : float
        Spectral density q of the white acceleration [m^2/s^3].
    """
    dt = 1.0 / positive_float(fps, "fps")
    q = nonnegative_float(process_noise, "process_noise")
    f = np.array([[1.0, dt], [0.0, 1.0]])
    qm = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    return f, qm


def ca_model(fps: float, process_noise: float) -> tuple[FloatArray, FloatArray]:
    """Constant-acceleration model of one axis: (F, Q), each (3, 3), state [p, v, a].

    Parameters
    ----------
    fps : float
        Frame rate F [Hz].
    process_noise : float
        Spectral density q of the white jerk [m^2/s^5].
    """
    dt = 1.0 / positive_float(fps, "fps")
    q = nonnegative_float(process_noise, "process_noise")
    f = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    qm = q * np.array(
        [
            [dt**5 / 20, dt**4 / 8, dt**3 / 6],
            [dt**4 / 8, dt**3 / 3, dt**2 / 2],
            [dt**3 / 6, dt**2 / 2, dt],
        ]
    )
    return f, qm


def riccati(
    f: FloatArray, q: FloatArray, r: ArrayLike, p0: FloatArray, steps: int
) -> tuple[FloatArray, FloatArray]:
    """Iterate the Kalman covariance recursion with position measurements, H = [1, 0, ...].

    Parameters
    ----------
    f, q : ndarray, shape (n, n)
        Transition and process noise covariance of one step.
    r : float or array_like, shape (A,)
        Measurement variance [m^2], one per independent axis.
    p0 : ndarray, shape (n, n) or (A, n, n)
        Covariance of the state after the initial update.
    steps : int
        Number of predict/update steps after the initial one.

    Returns
    -------
    gain : ndarray, shape (steps, A, n)
        Kalman gain K_k of update k = 1 .. steps.
    p_pred : ndarray, shape (steps + 1, A, n, n)
        Predicted covariance P_{k+1|k} for k = 0 .. steps (the covariance of the one-step
        prediction made after update k).
    """
    ra = np.atleast_1d(np.asarray(r, dtype=np.float64))
    n = f.shape[0]
    p = np.broadcast_to(p0, (ra.shape[0], n, n)).copy()
    gain = np.empty((steps, ra.shape[0], n))
    p_pred = np.empty((steps + 1, ra.shape[0], n, n))
    for k in range(steps + 1):
        pp = f @ p @ f.T + q  # P = F P F' + Q
        p_pred[k] = pp
        if k == steps:
            break
        s = pp[:, 0, 0] + ra  # S = H P H' + R
        kk = pp[:, :, 0] / s[:, None]  # K = P H' / S
        gain[k] = kk
        p = _updated(pp, kk, ra)  # P = (I - K H) P (I - K H)' + K R K'
    return gain, p_pred


def _updated(p_pred: FloatArray, gain: FloatArray, r: FloatArray) -> FloatArray:
    """P_{k|k} (A, n, n) from P_{k|k-1} (A, n, n) and the gain K_k (A, n), Joseph form:

    P = (I - K H) P (I - K H)' + K R K' (symmetric and PSD in floating point).
    """
    ikh = -gain[:, :, None] * _E0[: gain.shape[-1]]  # I - K H, with H = e0'
    ikh += np.eye(gain.shape[-1])
    out: FloatArray = ikh @ p_pred @ ikh.transpose(0, 2, 1) + r[:, None, None] * (
        gain[:, :, None] * gain[:, None]
    )
    return out


def steady_state_gain(f: FloatArray, q: FloatArray, r: float) -> tuple[FloatArray, FloatArray]:
    """Limit gain and predicted covariance of the recursion of :func:`riccati` (one axis).

    Solves the discrete algebraic Riccati equation of the predicted covariance,

        P = F P F' - F P H' (H P H' + R)^-1 H P F' + Q,

    then K = P H' / (H P H' + R).

    Returns
    -------
    gain : ndarray, shape (n,)
    p_pred : ndarray, shape (n, n)
    """
    n = f.shape[0]
    h = np.zeros((n, 1))
    h[0, 0] = 1.0
    # solve_discrete_are(a, b, q, r) solves X = A' X A - A' X B (R + B' X B)^-1 B' X A + Q, the
    # control form; the filter's equation is its dual with A = F', B = H'.
    p = np.asarray(solve_discrete_are(f.T, h, q, np.array([[r]])), dtype=np.float64)
    p = (p + p.T) / 2
    gain = p[:, 0] / (p[0, 0] + r)
    return gain, p


def _init_map(n: int, fps: float) -> FloatArray:
    """G (n, n): the state at frame n - 1 from the first n measurements (oldest first)."""
    if n == 2:  # p = z1, v = F (z1 - z0)
        return np.array([[0.0, 1.0], [-fps, fps]])
    # The quadratic through z0, z1, z2 at t = 2: p = z2, v = F (z0 - 4 z1 + 3 z2) / 2,
    # a = F^2 (z0 - 2 z1 + z2).
    return np.array(
        [[0.0, 0.0, 1.0], [fps / 2, -2 * fps, 1.5 * fps], [fps**2, -2 * fps**2, fps**2]]
    )


def kalman_filter(
    measured: FloatArray,
    fps: float,
    sigma: ArrayLike,
    *,
    model: Literal["cv", "ca"] = "ca",
    process_noise: float,
    steady_state: bool = False,
) -> tuple[FloatArray, FloatArray]:
    """Per-axis Kalman filter over C clips: the one-step predictions after every update.

    Parameters
    ----------
    measured : ndarray, shape (C, N, 3)
        Noisy positions z_k, WCS [m], one per frame.
    fps : float
        Frame rate F [Hz].
    sigma : float or array_like, shape (3,)
        Measurement noise standard deviation per axis [m].
    model : {"cv", "ca"}
        Constant velocity or constant acceleration.
    process_noise : float
        Spectral density q (see :func:`cv_model`, :func:`ca_model`).
    steady_state : bool
        Switch to the limit gain, run as an IIR filter (:func:`scipy.signal.lfilter`), as soon
        as the time-varying gain is within :data:`STEADY_STATE_TOL` of it (module docstring).

    Returns
    -------
    predicted : ndarray, shape (C, N, 3, n)
        x_{k+1|k}: the state predicted for frame k + 1 after the update with z_k, for
        k >= n - 1 (NaN before: the filter has not started).
    variance : ndarray, shape (N, 3, n, n)
        Its covariance P_{k+1|k} (NaN before the start).
    """
    z = np.asarray(measured, dtype=np.float64)
    c, n_frames, _ = z.shape
    f, _ = (cv_model if model == "cv" else ca_model)(fps, process_noise)
    n = f.shape[0]
    k0 = n - 1
    if n_frames < n:
        raise ValueError(f"the filter needs at least {n} frames: got {n_frames}")
    r = np.maximum(np.broadcast_to(np.asarray(sigma, dtype=np.float64) ** 2, (3,)), _R_FLOOR)
    steps = n_frames - 1 - k0
    # The gains and covariances depend on the model only: one schedule per distinct sigma.
    schedules = {
        v: _schedule(model, float(fps), float(process_noise), v, steps, steady_state)
        for v in sorted({float(v) for v in r})
    }
    per_axis = [schedules[float(v)] for v in r]
    warm = max(s.gain.shape[0] for s in per_axis)  # time-varying updates
    gain = np.empty((warm, 3, n))
    for axis, s in enumerate(per_axis):
        w = s.gain.shape[0]
        gain[:w, axis] = s.gain
        if w < warm and s.limit is not None:  # this axis has converged already
            gain[w:, axis] = s.limit
    variance = np.full((n_frames, 3, n, n), np.nan)
    variance[k0:] = np.stack([s.p_pred for s in per_axis], axis=1)

    g = _init_map(n, fps)
    x = np.einsum("ij,cjx->cxi", g, z[:, :n])  # x_{k0|k0}, (C, 3, n)
    filtered = np.empty((c, k0 + 1 + warm, 3, n))
    filtered[:, k0] = x
    for i in range(warm):
        k = k0 + 1 + i
        xp = x @ f.T  # x = F x
        innovation = z[:, k] - xp[..., 0]  # y = z - H x
        x = xp + gain[i][None] * innovation[..., None]  # x = x + K y
        filtered[:, k] = x
    predicted = np.full((c, n_frames, 3, n), np.nan)
    predicted[:, k0 : k0 + 1 + warm] = filtered[:, k0:] @ f.T  # x_{k+1|k} = F x_{k|k}
    if warm < steps:
        limit = np.stack([s.limit if s.limit is not None else s.gain[-1] for s in per_axis])
        start = k0 + warm
        predicted[:, start:] = _fixed_gain_filter(z, x, start, f, limit)
    return predicted, variance


@dataclass(frozen=True, slots=True)
class _Schedule:
    """Gains and predicted covariances of one axis (read-only arrays, cached)."""

    gain: FloatArray  # (W, n): the time-varying gains used (W = all steps, or until converged)
    p_pred: FloatArray  # (steps + 1, n, n): P_{k+1|k}
    limit: FloatArray | None  # (n,): the steady-state gain, when switching to it


@lru_cache(maxsize=64)
def _schedule(
    model: str, fps: float, process_noise: float, r: float, steps: int, steady_state: bool
) -> _Schedule:
    """The gain schedule of :func:`kalman_filter` for one measurement variance ``r``."""
    f, qm = (cv_model if model == "cv" else ca_model)(fps, process_noise)
    n = f.shape[0]
    g = _init_map(n, fps)
    p0 = r * (g @ g.T)  # P0 = G R G'
    if not steady_state:
        gain, p_pred = riccati(f, qm, r, p0, steps)
        out = _Schedule(gain[:, 0], p_pred[:, 0], None)
    else:
        k_inf, p_inf = steady_state_gain(f, qm, r)
        # Iterate the gains in blocks until they are within the tolerance of the limit.
        tol = STEADY_STATE_TOL * np.abs(k_inf).max()
        gain, p_pred = riccati(f, qm, r, p0, min(steps, _BLOCK))
        while True:
            close = np.abs(gain[:, 0] - k_inf).max(axis=-1) <= tol
            if close.any() or gain.shape[0] == steps:
                break
            more = min(steps - gain.shape[0], _BLOCK)
            p_last = _updated(p_pred[-2], gain[-1], np.array([r]))
            g2, p2 = riccati(f, qm, r, p_last, more)
            gain = np.concatenate([gain, g2])
            p_pred = np.concatenate([p_pred[:-1], p2])
        warm = int(np.argmax(close)) if close.any() else steps
        var = np.empty((steps + 1, n, n))
        var[: warm + 1] = p_pred[: warm + 1, 0]
        var[warm + 1 :] = p_inf
        out = _Schedule(gain[:warm, 0], var, k_inf if warm < steps else None)
    for a in (out.gain, out.p_pred, out.limit):
        if a is not None:
            a.setflags(write=False)  # shared through the cache
    return out


def _fixed_gain_filter(
    z: FloatArray, x_start: FloatArray, start: int, f: FloatArray, gain: FloatArray
) -> FloatArray:
    """The filter with a constant gain, as an IIR filter: F x_k for k = start .. N-1.

    Parameters
    ----------
    z : ndarray, shape (C, N, 3)
        Measurements [m].
    x_start : ndarray, shape (C, 3, n)
        The state x_{start|start}.
    start : int
        Its frame.
    f : ndarray, shape (n, n)
        Transition matrix.
    gain : ndarray, shape (3, n)
        The constant gain per axis.

    Returns
    -------
    ndarray, shape (C, N - start, 3, n)
        The one-step predictions F x_k.
    """
    c, n_frames, _ = z.shape
    n = f.shape[0]
    steps = n_frames - 1 - start
    h = np.zeros(n)
    h[0] = 1.0
    eye = np.eye(n)
    out = np.empty((c, steps + 1, 3, n))
    for axis in range(3):
        k_inf = gain[axis]
        # x_k = A x_{k-1} + K z_k with A = (I - K H) F. The outputs y_k = F x_k with
        # s_k = x_{k-1}: s_{k+1} = A s_k + K z_k, y_k = F A s_k + F K z_k (ss2tf's form
        # x' = A x + B u, y = C x + D u), one transfer function per output row.
        a_m = (eye - np.outer(k_inf, h)) @ f
        # The filter is translation-equivariant (a constant offset of z shifts the position
        # state by it), so filter z - z_start: smaller numbers in the IIR filter.
        ref = z[:, start, axis]
        u = z[:, start:, axis] - ref[:, None]
        u[:, 0] = 0.0  # the forced response starts after the initial state
        # Free response F A^m x_start, m = 0 .. steps: A^m = V diag(lambda^m) V^-1 (A is
        # diagonalisable: distinct eigenvalues inside the unit circle).
        lam, vec = np.linalg.eig(a_m)
        m = np.arange(steps + 1)
        powers = np.real(
            np.einsum("ij,mj,jk->mik", f @ vec, lam[None, :] ** m[:, None], np.linalg.inv(vec))
        )
        x_rel = x_start[:, axis] - ref[:, None] * h[None]  # position relative to ref
        y = np.einsum("mij,cj->cmi", powers, x_rel)  # (C, steps + 1, n)
        for row in range(n):
            d = np.array([[f[row] @ k_inf]])
            num, den = ss2tf(a_m, k_inf[:, None], (f @ a_m)[row : row + 1], d)
            y[:, :, row] += lfilter(num[0], den, u, axis=1)
        y[:, :, 0] += ref[:, None]  # back to absolute positions
        out[:, :, axis] = y
    return out


# --- Polynomial fits -------------------------------------------------------------------


def polyfit_weights(window: int, degree: int = 2) -> tuple[FloatArray, FloatArray]:
    """FIR weights of a least-squares polynomial over the last ``window`` samples, one step on.

    Fits z_{t-j} ~ sum_i c_i (-j)^i, j = 0 .. window - 1 (time in frames, 0 = now), and
    evaluates the polynomial and its derivative at +1.

    Returns
    -------
    w_position : ndarray, shape (window,)
        p*_{t+1} = sum_j w_position[j] z_{t-j}.
    w_velocity : ndarray, shape (window,)
        Derivative at t + 1 per frame: multiply by F for m/s.

    Examples
    --------
    Three points and a quadratic: the interpolating extrapolation 3 z_t - 3 z_{t-1} + z_{t-2}.

    >>> w, _ = polyfit_weights(3)
    >>> [round(float(v), 12) + 0.0 for v in w]
    [3.0, -3.0, 1.0]
    """
    if window < degree + 1:
        raise ValueError(f"'window' must be >= degree + 1 = {degree + 1}: {window}")
    tau = -np.arange(window, dtype=np.float64)
    v = np.vander(tau, degree + 1, increasing=True)  # columns 1, tau, tau^2, ...
    pinv = np.linalg.pinv(v)  # least squares: c = pinv(V) z
    powers = np.arange(degree + 1)
    at_one = np.ones(degree + 1)
    slope = powers.astype(np.float64)  # d/dtau tau^i at tau = 1 is i
    w_position: FloatArray = at_one @ pinv
    w_velocity: FloatArray = slope @ pinv
    return w_position, w_velocity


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


# --- Failure probability -------------------------------------------------------------------


def disk_exceedance(
    mean: ArrayLike, cov: ArrayLike, radius: ArrayLike, *, nodes: int = DEFAULT_NODES
) -> FloatArray:
    """P(|X| > R) for a 2D Gaussian X ~ N(mean, cov), vectorised, without Monte Carlo.

    Parameters
    ----------
    mean : array_like, shape (..., 2)
        Mean m of X (e.g. the predicted image offset [px]).
    cov : array_like, shape (..., 2, 2)
        Covariance S of X, symmetric positive semi-definite ([px^2]).
    radius : array_like, shape (...)
        Disk radius R >= 0 (e.g. R_max [px]); R = 0 gives 1.
    nodes : int
        Gauss-Legendre nodes per piece of the anisotropic integral.

    Returns
    -------
    ndarray, shape (...)
        The probability, in [0, 1].

    Notes
    -----
    |X|^2 is a generalised chi-square variable with 2 degrees of freedom (Hoyt's distribution
    for |X| when m = 0).

    * Isotropic S = s^2 I (what a per-axis filter with one sigma gives, projected on square
      pixels): |X|^2 / s^2 is non-central chi-square with non-centrality |m|^2 / s^2, so
      P = Q_1(|m| / s, R / s) (Marcum Q), exactly (:func:`scipy.stats.ncx2`).
    * Otherwise, in the eigenbasis e1, e2 of S (standard deviations s_u >= s_v),
      X = m + u e1 + v e2 with u, v independent. Given u, X lies on a line across the disk
      (when |a + u| < R, a = m . e1) between v = -b -+ sqrt(R^2 - (a + u)^2), b = m . e2, so

          P(|X| <= R) = int phi(u; s_u) [Phi(v+ / s_v) - Phi(v- / s_v)] du

      exactly. With u = -a + R sin(t) the square root is R cos(t) (smooth); the integrand turns
      sharply only where v+ or v- crosses 0, at cos(t) = |b| / R, so the t range (limited to
      u within +-8 s_u) is split there and each piece integrated by Gauss-Legendre. That is
      accurate for any anisotropy and any size of the Gaussian against the disk.

    Examples
    --------
    Centred isotropic: P = exp(-R^2 / (2 s^2)).

    >>> p = disk_exceedance([0.0, 0.0], [[4.0, 0.0], [0.0, 4.0]], 2.0)
    >>> bool(abs(p - np.exp(-0.5)) < 1e-12)
    True
    """
    mu = np.asarray(mean, dtype=np.float64)
    s = np.asarray(cov, dtype=np.float64)
    r = np.asarray(radius, dtype=np.float64)
    shape = np.broadcast_shapes(mu.shape[:-1], s.shape[:-2], r.shape)
    m1 = np.broadcast_to(mu[..., 0], shape).ravel()
    m2 = np.broadcast_to(mu[..., 1], shape).ravel()
    a = np.broadcast_to(s[..., 0, 0], shape).ravel()
    b = np.broadcast_to(s[..., 1, 0], shape).ravel()
    d = np.broadcast_to(s[..., 1, 1], shape).ravel()
    rr = np.broadcast_to(r, shape).ravel()
    out = np.ones(m1.shape)
    trace = a + d
    todo = rr > 0  # R = 0: any displacement fails
    iso = todo & (np.abs(a - d) <= 1e-9 * trace) & (np.abs(b) <= 1e-9 * trace) & (trace > 0)
    if iso.any():
        var = 0.5 * trace[iso]
        out[iso] = ncx2.sf(rr[iso] ** 2 / var, 2, (m1[iso] ** 2 + m2[iso] ** 2) / var)
    rest = todo & ~iso
    if rest.any():
        out[rest] = _along_major_axis(
            m1[rest], m2[rest], a[rest], b[rest], d[rest], rr[rest], nodes
        )
    result: FloatArray = np.clip(out, 0.0, 1.0).reshape(shape)
    return result


@lru_cache(maxsize=16)
def _leggauss(nodes: int) -> tuple[FloatArray, FloatArray]:
    """Gauss-Legendre nodes and weights on [-1, 1] (cached)."""
    xi, weight = np.polynomial.legendre.leggauss(nodes)
    xi.setflags(write=False)
    weight.setflags(write=False)
    return xi, weight


def _along_major_axis(
    m1: FloatArray,
    m2: FloatArray,
    s11: FloatArray,
    s12: FloatArray,
    s22: FloatArray,
    r: FloatArray,
    nodes: int,
) -> FloatArray:
    """P(|X| > R) by the integral along the major axis (:func:`disk_exceedance`), (K,) inputs."""
    # Eigen-decomposition of the 2 x 2 covariance: angle of e1, and the two variances.
    half_diff = 0.5 * (s11 - s22)
    root = np.hypot(half_diff, s12)
    mid = 0.5 * (s11 + s22)
    var_u = np.maximum(mid + root, 0.0)
    # A tiny floor keeps a degenerate (zero-width) Gaussian finite: the result is then exact
    # for the line (or point) it is.
    floor = 1e-20 * (var_u + r * r + m1 * m1 + m2 * m2)
    var_u = var_u + floor
    var_v = np.maximum(mid - root, 0.0) + floor
    angle = 0.5 * np.arctan2(2 * s12, s11 - s22)
    c, sn = np.cos(angle), np.sin(angle)
    alpha = m1 * c + m2 * sn  # m . e1
    beta = -m1 * sn + m2 * c  # m . e2
    sd_u, sd_v = np.sqrt(var_u), np.sqrt(var_v)
    # t range: the chord exists for |alpha + u| < R, and u within +-8 sd_u carries the mass.
    lo = np.arcsin(np.clip((alpha - 8 * sd_u) / r, -1.0, 1.0))
    hi = np.arcsin(np.clip((alpha + 8 * sd_u) / r, -1.0, 1.0))
    # Split where v+ or v- crosses 0: cos(t) = |beta| / R, t = +-t0.
    t0 = np.arccos(np.clip(np.abs(beta) / r, 0.0, 1.0))
    cuts = np.stack([lo, np.clip(-t0, lo, hi), np.clip(t0, lo, hi), hi], axis=-1)
    xi, weight = _leggauss(nodes)
    p_in = np.zeros(m1.shape)
    for k in range(3):
        t_a, t_b = cuts[:, k, None], cuts[:, k + 1, None]
        half = 0.5 * (t_b - t_a)
        t = t_a + half * (xi + 1.0)
        u = r[:, None] * np.sin(t) - alpha[:, None]  # u = -a + R sin t (a = alpha)
        chord = r[:, None] * np.cos(t)  # sqrt(R^2 - (a + u)^2)
        v_hi = (chord - beta[:, None]) / sd_v[:, None]
        v_lo = (-chord - beta[:, None]) / sd_v[:, None]
        # Phi(v_hi) - Phi(v_lo), in the tail that keeps its digits
        inside = np.where(v_lo > 0, ndtr(-v_lo) - ndtr(-v_hi), ndtr(v_hi) - ndtr(v_lo))
        density = np.exp(-0.5 * (u / sd_u[:, None]) ** 2) / (np.sqrt(2 * np.pi) * sd_u[:, None])
        du = chord  # du / dt = R cos t
        p_in += np.sum(weight * density * inside * du, axis=-1) * half[:, 0]
    out: FloatArray = 1.0 - p_in
    return out

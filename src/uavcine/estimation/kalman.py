"""Per-axis Kalman filters (constant velocity, constant acceleration) vectorised over clips and
axes, and their Riccati recursions.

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
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from uavcine.estimation.models import ca_model, cv_model, init_map, joseph_update, riccati
from uavcine.util.validation import FloatArray

__all__ = [
    "STEADY_STATE_TOL",
    "ca_model",
    "cv_model",
    "fixed_gain_filter",
    "kalman_filter",
    "riccati",
    "steady_state_gain",
]

#: Smallest measurement variance the filters use [m^2]: sigma = 0 would make the innovation
#: variance 0 at start-up (0/0 gains). 1e-4 m is far below any sigma of interest.
_R_FLOOR = 1e-8

#: ``steady_state=True`` switches to the limit gain once every gain component is within this
#: fraction of the largest limit gain component.
STEADY_STATE_TOL = 1e-9
_BLOCK = 128  # Riccati steps per block while waiting for the gain to converge


# --- Motion models (uavcine.estimation.models) and steady state ---------------------------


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
    from scipy.linalg import solve_discrete_are  # ~0.1 s to import: only where the limit is asked

    n = f.shape[0]
    h = np.zeros((n, 1))
    h[0, 0] = 1.0
    # solve_discrete_are(a, b, q, r) solves X = A' X A - A' X B (R + B' X B)^-1 B' X A + Q, the
    # control form; the filter's equation is its dual with A = F', B = H'.
    p = np.asarray(solve_discrete_are(f.T, h, q, np.array([[r]])), dtype=np.float64)
    p = (p + p.T) / 2
    gain = p[:, 0] / (p[0, 0] + r)
    return gain, p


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

    g = init_map(n, fps)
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
        predicted[:, start:] = fixed_gain_filter(z, x, start, f, limit)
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
    g = init_map(n, fps)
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
            p_last = joseph_update(p_pred[-2], gain[-1], np.array([r]))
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


def fixed_gain_filter(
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
    # scipy.signal takes ~0.3 s to import: only the steady-state filter needs it.
    from scipy.signal import lfilter, ss2tf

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

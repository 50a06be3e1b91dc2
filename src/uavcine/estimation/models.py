"""The estimators' models, free of scipy: the Kalman filters' motion models and Riccati
recursion, and the polynomial-fit weights.

One owner for both the batch estimators (:mod:`uavcine.estimation.kalman`,
:mod:`uavcine.estimation.estimators`, which need scipy for the steady state and the IIR filter)
and the on-line ones (:mod:`uavcine.estimation.online`, which the on-board monitor imports and
which must not pull in scipy). The models' equations are in :mod:`uavcine.estimation.kalman`'s
docstring.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from uavcine.util.validation import FloatArray, nonnegative_float, positive_float

__all__ = ["ca_model", "cv_model", "init_map", "joseph_update", "polyfit_weights", "riccati"]

_E0 = np.array([1.0, 0.0, 0.0])  # H = e0' (position measurements)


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


def init_map(n: int, fps: float) -> FloatArray:
    """G (n, n): the state at frame n - 1 from the first n measurements (oldest first)."""
    if n == 2:  # p = z1, v = F (z1 - z0)
        return np.array([[0.0, 1.0], [-fps, fps]])
    # The quadratic through z0, z1, z2 at t = 2: p = z2, v = F (z0 - 4 z1 + 3 z2) / 2,
    # a = F^2 (z0 - 2 z1 + z2).
    return np.array(
        [[0.0, 0.0, 1.0], [fps / 2, -2 * fps, 1.5 * fps], [fps**2, -2 * fps**2, fps**2]]
    )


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
        if k > 0 and np.array_equal(pp.view(np.int64), p_pred[k - 1].view(np.int64)):
            # P_{k+1|k} is a function of P_{k|k-1} alone: once it repeats bit for bit (a few
            # hundred steps in), every later gain and covariance repeats it too, so filling
            # them in gives the same bits as iterating (the schedule of a long log in ms).
            gain[k:] = gain[k - 1]
            p_pred[k + 1 :] = pp
            break
        s = pp[:, 0, 0] + ra  # S = H P H' + R
        kk = pp[:, :, 0] / s[:, None]  # K = P H' / S
        gain[k] = kk
        p = joseph_update(pp, kk, ra)  # P = (I - K H) P (I - K H)' + K R K'
    return gain, p_pred


def joseph_update(p_pred: FloatArray, gain: FloatArray, r: FloatArray) -> FloatArray:
    """P_{k|k} (A, n, n) from P_{k|k-1} (A, n, n) and the gain K_k (A, n), Joseph form:

    P = (I - K H) P (I - K H)' + K R K' (symmetric and PSD in floating point).
    """
    ikh = -gain[:, :, None] * _E0[: gain.shape[-1]]  # I - K H, with H = e0'
    ikh += np.eye(gain.shape[-1])
    out: FloatArray = ikh @ p_pred @ ikh.transpose(0, 2, 1) + r[:, None, None] * (
        gain[:, :, None] * gain[:, None]
    )
    return out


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

"""A constant-velocity Kalman filter that knows its receiver: updates on new fixes only, at their
epochs, and the receivers' correlated error that no filter of the fixes can remove.

The per-frame filter (:func:`uavcine.estimation.kalman.kalman_filter`) takes every frame's
measurement as a new, independent one of the position now. A real receiver
(:class:`uavcine.sources.sensors.GaussMarkovGNSS`) delivers a fix every 1 / rate s, ``latency``
after its epoch, held between deliveries, and its error is mostly a Gauss-Markov process
correlated over a minute. Fed to the per-frame filter the held fixes are a staircase, counted 30
/ rate times each, and the correlated error is taken for white: its variance is wrong both ways
(P(failure) 30 % too pessimistic with RTK, 10x too optimistic with a phone; docs/model.md,
"P(failure) calibration under real receivers").

:func:`kalman_cv_fixes` is the filter of the same model (per axis, state [p, v], white
acceleration q) with the receiver's measurement model: at the frame a new fix arrives,
z = p(epoch) + m + w with p(epoch) = p_k - lag_k v_k (exact under constant velocity,
lag_k = t_k - epoch_k), so H_k = [1, -lag_k] and R = sigma_white^2; at the other frames it
only predicts. The correlated part m (stationary sigma_markov, correlation time tau) is not
observable from the fixes alone (z = p + m + w), so the filter tracks p + m and its predicted
variance is that of its error against p + m. :func:`correlated_error` gives what is left: the
variance of m (the subject's and, where it moves the camera, the UAV's) and its covariance
between consecutive frames, which :func:`uavcine.loop.judging.failure_probability` conditions on
the tracker's box at frame t (the box shows where the subject was; a slowly varying error is in
the box as in the prediction). Riccati's recursion does not depend on the data, so the gains are
shared by every clip; the state recursion is one loop over time, vectorised over clips and axes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from uavcine.estimation.models import cv_model
from uavcine.util.validation import FloatArray

__all__ = ["CorrelatedError", "FixFilter", "correlated_error", "kalman_cv_fixes"]

#: Prior of the first fix's filter: position unknown (10^4 m^2: the first fix sets it) and a
#: velocity of 0 +- 15 m/s (a cyclist's speed, per axis).
_P0 = np.diag([1e4, 15.0**2])


class FixFilter(NamedTuple):
    """:func:`kalman_cv_fixes`' output for frames k = 0 .. N-1."""

    predicted: FloatArray  # (C, N, 3, 2) x_{k+1|k} [m, m/s]
    variance: FloatArray  # (N, 3) P_{k+1|k}[0, 0], its position variance [m^2]
    step_covariance: FloatArray  # (N, 3) cov(position error at k + 1 | k, at k | k - 1) [m^2]


def kalman_cv_fixes(
    measured: ArrayLike,
    fps: float,
    *,
    new_fix: np.ndarray,
    lag_s: ArrayLike,
    sigma_white: ArrayLike,
    process_noise: float,
) -> FixFilter:
    """Constant-velocity filter of held receiver fixes (module docstring).

    Parameters
    ----------
    measured : array_like, shape (C, N, 3)
        The fix held at each frame, WCS [m].
    fps : float
        Frame rate F [Hz].
    new_fix : ndarray of bool, shape (N,)
        Frames at which a new fix is delivered (frame 0 must be one).
    lag_s : array_like, shape (N,)
        Frame time minus the held fix's epoch [s] (>= 0).
    sigma_white : float or array_like, shape (3,)
        The receiver's independent per-fix error, per axis [m] (floored at 1 mm).
    process_noise : float
        White acceleration spectral density q [m^2/s^3].
    """
    z = np.asarray(measured, dtype=np.float64)
    if z.ndim != 3 or z.shape[-1] != 3:
        raise ValueError(f"'measured' must have shape (C, N, 3): got {z.shape}")
    n = z.shape[1]
    new = np.asarray(new_fix, dtype=bool)
    lag = np.asarray(lag_s, dtype=np.float64)
    if new.shape != (n,) or lag.shape != (n,):
        raise ValueError(f"'new_fix' and 'lag_s' must have shape ({n},)")
    if n == 0 or not new[0]:
        raise ValueError("'new_fix' must be true at frame 0 (the filter starts on a fix)")
    r = np.maximum(np.broadcast_to(np.asarray(sigma_white, dtype=np.float64), (3,)), 1e-3) ** 2
    f, q = cv_model(fps, process_noise)
    # The gains first (data-free, (3, 2, 2) per frame), then the states (C, 3, 2).
    p = np.broadcast_to(_P0, (3, 2, 2)).copy()
    gains = np.zeros((n, 3, 2))
    variance = np.empty((n, 3))
    cross = np.empty((n, 3))
    for k in range(n):
        if k:
            p = f @ p @ f.T + q  # P_{k|k-1}
        prior = p
        if new[k]:
            h = np.array([1.0, -lag[k]])
            s = np.einsum("i,aij,j->a", h, p, h) + r  # H P H' + R
            gain = (p @ h) / s[:, None]  # K = P H' / S, (3, 2)
            ikh = np.eye(2) - gain[:, :, None] * h[None, None, :]
            # Joseph form, P = (I - KH) P (I - KH)' + K R K': symmetric whatever the rounding.
            p = ikh @ p @ np.swapaxes(ikh, 1, 2) + r[:, None, None] * np.einsum(
                "ai,aj->aij", gain, gain
            )
            gains[k] = gain
            after = ikh @ prior
        else:
            after = prior
        pred = f @ p @ f.T + q
        variance[k] = pred[:, 0, 0]
        # e_{k+1|k} = F (I - K H) e_{k|k-1} + noise independent of e_{k|k-1}.
        cross[k] = (f @ after)[:, 0, 0]
    x = np.zeros((z.shape[0], 3, 2))
    predicted = np.empty((z.shape[0], n, 3, 2))
    for k in range(n):
        if k:
            x = x @ f.T
        if new[k]:
            innovation = z[:, k] - (x[..., 0] - lag[k] * x[..., 1])
            x = x + gains[k][None] * innovation[..., None]
        predicted[:, k] = x @ f.T
    return FixFilter(predicted, variance, cross)


class CorrelatedError(NamedTuple):
    """The part of the relative receiver error (subject minus UAV) that the filter does not
    see, per WCS axis: its variance and its covariance between consecutive frames [m^2]."""

    variance: FloatArray  # (3,)
    step_covariance: FloatArray  # (3,)
    subject_variance: FloatArray  # (3,) the subject's part alone (the UAV's cancels: paper rule)


def correlated_error(
    subject_markov: ArrayLike,
    subject_tau_s: ArrayLike,
    fps: float,
    *,
    uav_markov: ArrayLike = 0.0,
    uav_tau_s: ArrayLike = 1.0,
    uav_white: ArrayLike = 0.0,
    uav_rate_hz: float = np.inf,
) -> CorrelatedError:
    """The subject's Gauss-Markov error (stationary sigma ``subject_markov`` [m], correlation
    time ``subject_tau_s`` [s], per axis) and, where the UAV's error moves the camera, the UAV
    receiver's whole error (Gauss-Markov ``uav_markov``, ``uav_tau_s`` and its white part
    ``uav_white`` [m], held for 1 / ``uav_rate_hz`` s): variance sigma_s^2 + sigma_u^2 + w_u^2
    and covariance between frames 1 / ``fps`` apart rho_s sigma_s^2 + rho_u sigma_u^2 +
    (1 - min(1, rate / fps)) w_u^2 (rho = exp(-1 / (fps tau)); a held white draw is the same in
    both frames unless a new fix arrives between them).

    >>> c = correlated_error(2.0, 60.0, 30.0)
    >>> float(c.variance[0]), round(float(c.step_covariance[0]), 4)
    (4.0, 3.9978)
    """
    dt = 1.0 / fps
    sm = np.broadcast_to(np.asarray(subject_markov, dtype=np.float64), (3,)) ** 2
    um = np.broadcast_to(np.asarray(uav_markov, dtype=np.float64), (3,)) ** 2
    uw = np.broadcast_to(np.asarray(uav_white, dtype=np.float64), (3,)) ** 2
    rho_s = np.exp(-dt / np.asarray(subject_tau_s, dtype=np.float64))
    rho_u = np.exp(-dt / np.asarray(uav_tau_s, dtype=np.float64))
    held = 1.0 - min(1.0, uav_rate_hz / fps)
    return CorrelatedError(sm + um + uw, rho_s * sm + rho_u * um + held * uw, sm)

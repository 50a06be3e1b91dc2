"""A constant-velocity Kalman filter that knows its receiver: updates on new fixes only, at their
epochs, and the receivers' correlated error that no filter of the fixes can remove.

The per-frame filter (:func:`uavcine.estimation.kalman.kalman_filter`) takes every frame's
measurement as a new, independent one of the position now. A real receiver
(:class:`uavcine.sources.sensors.GaussMarkovGNSS`) delivers a fix every 1 / rate s, ``latency``
after its epoch, held between deliveries, and its error is mostly a Gauss-Markov process
correlated over a minute. Fed to the per-frame filter the held fixes are a staircase, counted 30
/ rate times each, and the correlated error is taken for white: its variance is wrong both ways
(P(failure) of the tracker-aware rule 30 % too pessimistic with RTK; the paper rule's half the
failures with ``noise_model: gnss``; docs/model.md, "P(failure) calibration under real
receivers").

:func:`kalman_cv_fixes` is the filter of the same model (per axis, state [p, v], white
acceleration q) with the receiver's measurement model: at the frame a new fix arrives,
z = p(epoch) + m + w with p(epoch) = p_k - lag_k v_k (exact under constant velocity,
lag_k = t_k - epoch_k), so H_k = [1, -lag_k(, 1)] and R = sigma_white^2; at the other frames it
only predicts. The correlated part m (stationary sigma_markov, correlation time tau) is an
augmented state: not observable apart from p from the fixes alone (z = p + m + w), so the
position's predicted variance keeps m's, and m's steps between fixes are not taken for motion.
:func:`correlated_error` gives what the filter does not see: the UAV receiver's error where it
moves the camera, with its covariance between consecutive frames (per frame, from the
receiver's delivery schedule), which :func:`uavcine.loop.judging.conditioned_failure_probability`
adds before conditioning the Gaussian on the tracker's box at frame t (the box shows where the
subject was; a slowly varying error is in the box as in the prediction). Riccati's recursion
does not depend on the data, so the gains are shared by every clip; the state recursion is one
loop over time, vectorised over clips and axes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from uavcine.estimation.models import cv_model
from uavcine.util.validation import FloatArray

__all__ = ["CorrelatedError", "FixFilter", "correlated_error", "kalman_cv_fixes"]

#: Prior of the first fix's filter: position unknown (10^4 m^2: the first fix sets it) and a
#: velocity of 0 +- 15 m/s (a cyclist's speed, per axis); the correlated error starts from its
#: stationary distribution.
_P0_POSITION, _P0_VELOCITY = 1e4, 15.0**2


class FixFilter(NamedTuple):
    """:func:`kalman_cv_fixes`' output for frames k = 0 .. N-1 (n = 2 states, or 3 with the
    correlated error)."""

    predicted: FloatArray  # (C, N, 3, n) x_{k+1|k}: position [m], velocity [m/s](, error [m])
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
    markov_sigma: ArrayLike = 0.0,
    markov_tau_s: ArrayLike = np.inf,
) -> FixFilter:
    """Constant-velocity filter of held receiver fixes (module docstring).

    With a correlated error (``markov_sigma`` > 0 on an axis) the state is augmented by it,
    x = [p, v, m], m_{k+1} = rho m_k + sqrt(1 - rho^2) sigma_m w_k (rho = exp(-dt / tau)), and
    a fix measures z = p - lag v + m + w (H = [1, -lag, 1]): m is not observable apart from p
    (the prior keeps it at its stationary sigma), so the position's predicted variance carries
    it, and the filter does not take the correlated error's steps between fixes for motion.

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
    markov_sigma, markov_tau_s : float or array_like, shape (3,)
        The receiver's correlated (Gauss-Markov) error: stationary sigma [m] and correlation
        time [s], per axis; 0 (default): none, n = 2.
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
    sm = np.broadcast_to(np.asarray(markov_sigma, dtype=np.float64), (3,))
    augmented = bool((sm > 0).any())
    f2, q2 = cv_model(fps, process_noise)
    dim = 3 if augmented else 2
    f = np.zeros((3, dim, dim))
    q = np.zeros((3, dim, dim))
    f[:, :2, :2], q[:, :2, :2] = f2, q2
    p = np.zeros((3, dim, dim))
    p[:, 0, 0], p[:, 1, 1] = _P0_POSITION, _P0_VELOCITY
    if augmented:
        rho = np.exp(-1.0 / (fps * np.broadcast_to(np.asarray(markov_tau_s, float), (3,))))
        f[:, 2, 2] = rho
        q[:, 2, 2] = sm**2 * -np.expm1(-2.0 / (fps * np.asarray(markov_tau_s, float)))
        p[:, 2, 2] = sm**2
    ft = np.swapaxes(f, 1, 2)
    # The gains first (data-free, (3, n, n) per frame), then the states (C, 3, n).
    gains = np.zeros((n, 3, dim))
    hs = np.zeros((n, dim))
    variance = np.empty((n, 3))
    cross = np.empty((n, 3))
    eye = np.eye(dim)
    for k in range(n):
        if k:
            p = f @ p @ ft + q  # P_{k|k-1}
        prior = p
        if new[k]:
            h = np.zeros(dim)
            h[:2] = 1.0, -lag[k]
            if augmented:
                h[2] = 1.0
            s = np.einsum("i,aij,j->a", h, p, h) + r  # H P H' + R
            gain = (p @ h) / s[:, None]  # K = P H' / S, (3, n)
            ikh = eye - gain[:, :, None] * h[None, None, :]
            # Joseph form, P = (I - KH) P (I - KH)' + K R K': symmetric whatever the rounding.
            p = ikh @ p @ np.swapaxes(ikh, 1, 2) + r[:, None, None] * np.einsum(
                "ai,aj->aij", gain, gain
            )
            gains[k], hs[k] = gain, h
            after = ikh @ prior
        else:
            after = prior
        pred = f @ p @ ft + q
        variance[k] = pred[:, 0, 0]
        # e_{k+1|k} = F (I - K H) e_{k|k-1} + noise independent of e_{k|k-1}.
        cross[k] = (f @ after)[:, 0, 0]
    x = np.zeros((z.shape[0], 3, dim))
    predicted = np.empty((z.shape[0], n, 3, dim))
    for k in range(n):
        if k:
            x = np.einsum("aij,caj->cai", f, x)
        if new[k]:
            innovation = z[:, k] - x @ hs[k]
            x = x + gains[k][None] * innovation[..., None]
        predicted[:, k] = np.einsum("aij,caj->cai", f, x)
    return FixFilter(predicted, variance, cross)


class CorrelatedError(NamedTuple):
    """The part of the relative receiver error (subject minus UAV) that the filter does not
    see, per WCS axis: its variance and its covariance between consecutive frames [m^2]."""

    variance: FloatArray  # (3,)
    step_covariance: FloatArray  # (3,), or (K, 3) per frame with the delivery schedules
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
    subject_rate_hz: float = np.inf,
    subject_new: np.ndarray | None = None,
    uav_new: np.ndarray | None = None,
) -> CorrelatedError:
    """The subject's Gauss-Markov error (stationary sigma ``subject_markov`` [m], correlation
    time ``subject_tau_s`` [s], per axis, fixes at ``subject_rate_hz``) and, where the UAV's
    error moves the camera, the UAV receiver's whole error (Gauss-Markov ``uav_markov``,
    ``uav_tau_s``, white ``uav_white`` [m], fixes at ``uav_rate_hz``): the variance
    sigma_s^2 + sigma_u^2 + w_u^2 and the covariance between consecutive frames.

    A held error is the same in both frames unless a new fix is delivered between them, when
    the Gauss-Markov part has moved on by one receiver period (rho = exp(-1 / (rate tau))) and
    the white part is a new draw. With the frames' delivery schedules ``subject_new`` and
    ``uav_new`` ((K,) bool: a new fix in that frame) the covariance is per frame, (K, 3), of
    each frame with the one before; without them it is the mean over frames, (3,), a new fix
    arriving in a frame with probability min(1, rate / fps). The schedule matters: the mean
    spreads one jump per fix period over every frame, and the image displacements become a
    mixture the Gaussian of the mean fits badly (a heavy tail at the fixes' frames).

    >>> c = correlated_error(2.0, 60.0, 30.0)
    >>> float(c.variance[0]), round(float(c.step_covariance[0]), 4)
    (4.0, 3.9978)
    """
    sm = np.broadcast_to(np.asarray(subject_markov, dtype=np.float64), (3,)) ** 2
    um = np.broadcast_to(np.asarray(uav_markov, dtype=np.float64), (3,)) ** 2
    uw = np.broadcast_to(np.asarray(uav_white, dtype=np.float64), (3,)) ** 2

    def moved(tau: ArrayLike, rate: float, new: np.ndarray | None) -> FloatArray:
        """Per frame (K, 1) or on average (1,): the Gauss-Markov part's correlation with the
        previous frame, and the probability that a new white draw came in between."""
        period = 1.0 / min(rate, fps)  # a receiver faster than the frames updates every frame
        rho = np.broadcast_to(np.exp(-period / np.asarray(tau, dtype=np.float64)), (3,))
        if new is None:
            p_new = min(1.0, rate / fps)
            return np.stack([1.0 - p_new * (1.0 - rho), np.full(3, p_new)])
        n = np.asarray(new, dtype=np.float64)[:, None]
        return np.stack([1.0 - n * (1.0 - rho), np.broadcast_to(n, (n.shape[0], 3))])

    rs, _ = moved(subject_tau_s, subject_rate_hz, subject_new)
    ru, nu = moved(uav_tau_s, uav_rate_hz, uav_new)
    step = rs * sm + ru * um + (1.0 - nu) * uw
    return CorrelatedError(sm + um + uw, step, sm)

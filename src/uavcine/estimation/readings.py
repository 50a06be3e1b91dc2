"""The paper's estimator: the velocity, the next position by uniform linear motion (ULM) and the
velocity deviation q_t, in its three readings. The only place they are computed.

With noisy target fixes p~ at the frame rate F (Section 5 of the paper):

    v^_t     = F (p~_t - p~_{t-1})                 the velocity from the last two fixes
    p^_{t+1} = p~_t + v^_t / F                     the prediction by uniform linear motion
    q_t      = v^_t - v^_{t-1}                     ``causal``: the last velocity change, assumed
                                                   to repeat (known at decision time)
    q_t      = F (p~_{t+1} - p^_{t+1})             ``lookahead``: needs the fix of frame t + 1
    q_t      = F (p_{t+1} - p^_{t+1})              ``oracle``: the true position, the actual
                                                   deviation

q is the deviation of the actual motion from the prediction (the paper's wording is the negation;
the magnitude is the same, see ``docs/model.md``).

The elementwise formulas (:func:`velocity`, :func:`predict`, :func:`causal_q`,
:func:`lookahead_q`) take floats or arrays alike: the vectorised closed loop and the scalar
on-line monitor call the same functions, so they agree to the bit. :func:`paper_prediction`
applies them to whole clips.

>>> velocity(10.5, 10.0, 30.0), predict(10.5, 15.0, 30.0)
(15.0, 11.0)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from uavcine.estimation.models import polyfit_weights
from uavcine.util.validation import FloatArray

__all__ = [
    "READING_VARIANCE",
    "PaperPrediction",
    "causal_q",
    "lookahead_q",
    "paper_prediction",
    "predict",
    "velocity",
]

T = TypeVar("T", float, FloatArray)

#: Var(p~ - estimate) / sigma^2 of the readings' estimates of p_{t+1} against the true position,
#: per axis: ``causal`` p^_{t+1} + q_t / F = 3 p~_t - 3 p~_{t-1} + p~_{t-2} (the quadratic through
#: the last three fixes: the sum of its squared weights, 19), ``lookahead`` the fix of t + 1
#: itself (1), ``oracle`` the true position (0). The batch loop and the on-line monitor take the
#: paper readings' P(failure) variance from here.
READING_VARIANCE: dict[str, float] = {
    "causal": float(polyfit_weights(3)[0] @ polyfit_weights(3)[0]),
    "lookahead": 1.0,
    "oracle": 0.0,
}


def velocity(p: T, p_prev: T, fps: float) -> T:
    """v^_t = F (p~_t - p~_{t-1}) [m/s] from two consecutive fixes [m]."""
    return (p - p_prev) * fps


def predict(p: T, v: T, fps: float) -> T:
    """p^_{t+1} = p~_t + v^_t / F [m]: uniform linear motion over one frame."""
    return p + v / fps


def causal_q(v: T, v_prev: T) -> T:
    """q_t = v^_t - v^_{t-1} [m/s], the ``causal`` reading."""
    return v - v_prev


def lookahead_q(p_next: T, p_pred: T, fps: float) -> T:
    """q_t = F (p_{t+1} - p^_{t+1}) [m/s]: ``lookahead`` with the fix of frame t + 1, ``oracle``
    with the true position."""
    return (p_next - p_pred) * fps


@dataclass(frozen=True, slots=True)
class PaperPrediction:
    """The paper's estimator over clips of N frames, decisions at frames t = 2 .. N-2.

    Attributes
    ----------
    velocity : ndarray, shape (..., N - 1, 3)
        ``velocity[..., k, :]`` = v^_{k+1} [m/s].
    position : ndarray, shape (..., M, 3)
        p^_{t+1} for t = 2 .. N-2 (M = N - 3) [m].
    """

    velocity: FloatArray
    position: FloatArray

    def q(self, reading: str, measured: FloatArray, true: FloatArray, fps: float) -> FloatArray:
        """q_t (..., M, 3) in WCS axes [m/s] for ``reading`` (``causal``, ``lookahead`` or
        ``oracle``); ``measured`` and ``true`` are the clips' fixes and true positions
        (..., N, 3) [m]."""
        if reading == "causal":
            return causal_q(self.velocity[..., 1:-1, :], self.velocity[..., :-2, :])
        if reading == "lookahead":
            return lookahead_q(measured[..., 3:, :], self.position, fps)
        if reading == "oracle":
            return lookahead_q(true[..., 3:, :], self.position, fps)
        raise ValueError(f"unknown q reading {reading!r} (causal, lookahead or oracle)")


def paper_prediction(measured: FloatArray, fps: float) -> PaperPrediction:
    """Velocities and ULM predictions of fixes ``measured`` (..., N, 3) [m] at ``fps`` [Hz]."""
    v = velocity(measured[..., 1:, :], measured[..., :-1, :], fps)
    p = predict(measured[..., 2:-1, :], v[..., 1:-1, :], fps)
    return PaperPrediction(np.asarray(v), np.asarray(p))

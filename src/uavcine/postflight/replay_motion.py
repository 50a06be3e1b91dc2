"""Which of the paper's six motion types a stretch of a real flight resembles (a heuristic).

From the camera's position x = (x1, x2, x3) in the subject's TCS (i ahead along the subject's
course, j to its left, k up), per frame, with the angles smoothed over a 1 s window:

* ``vts`` (vertical tracking): the camera is steeply above, elevation atan2(x3, |x_h|) > 70 deg;
* ``flyover``: the camera passes over the subject (x1 changes sign within the window) at an
  elevation above 45 deg;
* ``orbit``: the azimuth phi = atan2(x2, x1) turns faster than 10 deg/s with the horizontal
  distance steady (within 25 % over the window);
* ``flyby``: phi turns that fast but the distance changes (the camera passes beside);
* ``lts`` (lateral tracking): the camera holds beside the subject, |sin phi| > 0.7;
* ``chase``: otherwise (behind or ahead of the subject, holding).

Thresholds are round numbers, not fitted: the label says what the geometry looks like, for
reading the timeline; no feasibility depends on it.

>>> import numpy as np
>>> t = np.arange(60) / 30
>>> side = np.column_stack([0 * t, 20 + 0 * t, 5 + 0 * t])
>>> str(motion_labels(side, 30.0)[30])
'lts'
"""

from __future__ import annotations

import numpy as np

from uavcine.util.validation import FloatArray

__all__ = ["MOTION_LABELS", "motion_labels"]

#: The labels :func:`motion_labels` gives (the CLI names of the motion types).
MOTION_LABELS = ("lts", "vts", "flyover", "flyby", "chase", "orbit")

_VTS_ELEVATION = np.radians(70.0)
_FLYOVER_ELEVATION = np.radians(45.0)
_TURN_RATE = np.radians(10.0)  # rad/s
_STEADY = 0.25


def motion_labels(x: FloatArray, fps: float, *, window_s: float = 1.0) -> np.ndarray:
    """The motion type each frame resembles (module docstring).

    Parameters
    ----------
    x : ndarray, shape (N, 3)
        Camera position in TCS [m], one row per frame.
    fps : float
        Frame rate [Hz].
    window_s : float
        Smoothing window [s].

    Returns
    -------
    ndarray of str, shape (N,)
    """
    n = x.shape[0]
    out = np.full(n, "chase", dtype="<U7")
    if n == 0:
        return out
    w = max(1, round(window_s * fps))
    horiz = np.hypot(x[:, 0], x[:, 1])
    elev = np.arctan2(x[:, 2], horiz)
    phi = np.unwrap(np.arctan2(x[:, 1], x[:, 0]))
    rate = np.abs(_moving_mean(np.gradient(phi) * fps if n > 1 else phi * 0, w))
    lo = _moving(horiz, w, np.minimum)
    hi = _moving(horiz, w, np.maximum)
    steady = (hi - lo) <= _STEADY * np.maximum(hi, 1e-9)
    sign = np.sign(x[:, 0])
    crosses = _moving(sign, w, np.minimum) < _moving(sign, w, np.maximum)
    el = _moving_mean(elev, w)
    side = np.abs(np.sin(np.arctan2(x[:, 1], x[:, 0]))) > 0.7
    out[side] = "lts"
    turning = rate > _TURN_RATE
    out[turning & ~steady] = "flyby"
    out[turning & steady] = "orbit"
    out[crosses & (el > _FLYOVER_ELEVATION)] = "flyover"
    out[el > _VTS_ELEVATION] = "vts"
    return out


def _moving_mean(v: FloatArray, w: int) -> FloatArray:
    """Centred moving mean over 2w+1 samples (shorter at the ends), shape of ``v``."""
    c = np.concatenate([[0.0], np.cumsum(v)])
    i = np.arange(v.size)
    a, b = np.clip(i - w, 0, v.size), np.clip(i + w + 1, 0, v.size)
    return (c[b] - c[a]) / (b - a)


def _moving(v: FloatArray, w: int, op: np.ufunc) -> FloatArray:
    """Centred moving min or max over 2w+1 samples (``op`` np.minimum/np.maximum)."""
    out = v.copy()
    for k in range(1, w + 1):  # w <= fps: a few dozen vectorised passes
        out[k:] = op(out[k:], v[:-k])
        out[:-k] = op(out[:-k], v[k:])
    return out

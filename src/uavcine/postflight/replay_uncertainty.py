"""How sure a replay's verdicts are, from the receivers' errors (issue 18, item 7).

A phone's or a consumer drone's GNSS fix is off by metres (:data:`uavcine.sources.sensors.
RECEIVERS`: ``px4-fit``, ``phone``, ``datasheet``). Two things follow for a replay:

* **P(failure)**: a tracker follows a steady offset, so what moves the subject's image between
  frames is the change of the two errors from one frame to the next
  (:meth:`~uavcine.sources.sensors.GaussMarkovGNSS.frame_step_variance`, both receivers
  summed): it is added to the estimator's predicted variance, per WCS axis.
* **The distance**: the relative error (both receivers' stationary sigma, summed in
  quadrature) along the line of sight gives a 95 % interval d +- 1.96 sigma_los (linearised;
  the horizontal sigma is the mean of east and north). The tracker's verdict does not depend on
  a distance error to first order (f_s and f_max are both proportional to the distance,
  Eqs 1 and 14); the lens's does (f_s moves in or out of its range). A verdict is **sure**
  where it is the same at both ends of the interval.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from uavcine.model.camera import Camera
from uavcine.model.shots import focal_length_for_coverage
from uavcine.sources.sensors import RECEIVERS
from uavcine.util.validation import FloatArray

__all__ = ["Z95", "Receivers", "distance_halfwidth", "receivers", "sure_verdicts"]

#: The two-sided 95 % quantile of a Gaussian.
Z95 = 1.959963984540054


class Receivers(NamedTuple):
    """The drone's and the subject's receivers, relative to each other."""

    drone: str
    subject: str
    sigma: FloatArray  # (3,) stationary sigma of the relative error, E, N, U [m]
    step_variance: FloatArray  # (3,) its mean frame-to-frame change variance [m^2]


def receivers(drone: str, subject: str, fps: float) -> Receivers:
    """The relative error of two named receivers (:data:`RECEIVERS`) at ``fps`` [Hz]."""
    for role, name in (("drone", drone), ("subject", subject)):
        if name not in RECEIVERS:
            raise ValueError(f"'{role}_receiver' must be one of {', '.join(RECEIVERS)}: {name!r}")
    a, b = RECEIVERS[drone], RECEIVERS[subject]
    return Receivers(
        drone,
        subject,
        np.hypot(a.total_sigma(), b.total_sigma()),
        a.frame_step_variance(fps) + b.frame_step_variance(fps),
    )


def distance_halfwidth(x: FloatArray, sigma: FloatArray) -> FloatArray:
    """Half-width (M,) [m] of the 95 % interval of the distance |x| for the drone's position
    x (M, 3) relative to the subject (TCS or WCS: the horizontal sigma is taken as the mean of
    east and north, so a yaw does not matter) and a relative error of per-axis ``sigma`` (3,)
    [m]: 1.96 sqrt(sum_i (x_i / |x|)^2 sigma_i^2)."""
    h2 = 0.5 * (sigma[0] ** 2 + sigma[1] ** 2)
    d2 = np.maximum(np.sum(x * x, axis=-1), 1e-12)
    los2 = (h2 * (x[:, 0] ** 2 + x[:, 1] ** 2) + sigma[2] ** 2 * x[:, 2] ** 2) / d2
    out: FloatArray = Z95 * np.sqrt(los2)
    return out


def sure_verdicts(
    held: np.ndarray,
    coverage: FloatArray,
    distance: FloatArray,
    half: FloatArray,
    camera: Camera,
    *,
    radius: float,
    exact: bool,
    closest: float,
) -> np.ndarray:
    """(S, M) bool: the verdict (``held`` (S, M) and the lens reaching f_s) is the same over the
    whole distance interval ``distance`` +- ``half`` (M,) [m] (the nearer end no closer than
    ``closest`` [m]). The tracker's part does not change (module docstring); f_s grows with the
    distance, so the lens's part is constant iff f_s at both ends of the interval lies on the
    same side of the lens's range, or both within it."""
    d_lo = np.maximum(distance - half, closest)
    d_hi = distance + half
    ends = [
        focal_length_for_coverage(coverage[:, None], d, radius, camera=camera, exact=exact)
        for d in (d_lo, d_hi)
    ]
    below = [f < camera.focal_min for f in ends]
    above = [f > camera.focal_max for f in ends]
    same = (
        (below[0] & below[1]) | (above[0] & above[1]) | ~(below[0] | above[0] | below[1] | above[1])
    )
    out: np.ndarray = ~held | same
    return out

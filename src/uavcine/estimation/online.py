"""The estimators of :mod:`uavcine.estimation.estimators`, one fix at a time (scalar, on line).

An on-board node receives one target fix per video frame and must decide within microseconds;
the batch estimators run over whole clips in numpy. :class:`OnlineKalman` and
:class:`OnlinePolyfit` are their per-frame forms in plain Python float arithmetic:
no numpy per call, no container that grows, the constants (FIR weights, the Kalman gain
schedule) computed once in the constructor. After :meth:`~OnlineKalman.update` with the fix of
frame t they hold the prediction p*_{t+1} (``pe``, ``pn``, ``pu``, WCS [m]) and its per-axis
variance under the estimator's model (``var``, [m^2]); a test checks both against
:func:`uavcine.estimation.estimators.estimate` frame for frame.

* **Kalman** (``kalman-cv``, ``kalman-ca``): the batch filter is time-varying from its start-up
  (:func:`uavcine.estimation.kalman.kalman_filter`); its gains and covariances do not depend on
  the data, so the constructor iterates :func:`uavcine.estimation.kalman.riccati` until the gain
  has converged (to :data:`GAIN_TOL` of its largest component, a few seconds of frames) and the
  update then holds the limit gain: the same numbers as the batch filter to rounding. Start-up
  as in the batch filter (its module docstring): the exact polynomial through the first n fixes.
* **Polynomial fit** (``polyfit``, e.g. ``polyfit-9``): the FIR filter
  p*_{t+1} = sum_j w_j z_{t-j} over the last ``window`` fixes (fewer at the start, as the batch),
  variance sigma^2 sum_j w_j^2.

:func:`parse_estimator` reads the names the tools accept (``causal``, ``lookahead``, ``oracle``:
the paper's readings, handled by their callers; ``kf-cv``, ``kf-ca``, ``kf-cv-ss``,
``kf-ca-ss``, ``polyfit-N``). :func:`gaussian_disk_exceedance` is P(|X| > R) of a 2D Gaussian
for one frame: Marcum's Q of :func:`uavcine.estimation.failure.disk_exceedance` in one scipy
ufunc call when the covariance is isotropic (per-axis filters with one sigma on square pixels),
that function itself otherwise.
"""

from __future__ import annotations

import math
import re

import numpy as np
from scipy.special import chndtr

from uavcine.estimation.estimators import ESTIMATORS, EstimatorSpec, polyfit_weights
from uavcine.estimation.failure import disk_exceedance
from uavcine.estimation.kalman import ca_model, cv_model, riccati

__all__ = [
    "GAIN_TOL",
    "ONLINE_NAMES",
    "PAPER_READINGS",
    "OnlineKalman",
    "OnlinePolyfit",
    "estimator_names",
    "gaussian_disk_exceedance",
    "make_online",
    "parse_estimator",
]

#: The paper's readings of q_t (``SimulationConfig.q_estimator``): their callers compute them.
PAPER_READINGS: tuple[str, ...] = ("causal", "lookahead", "oracle")
#: The named estimators beside ``polyfit-N`` (N >= 3 fixes).
ONLINE_NAMES: tuple[str, ...] = tuple(k for k in ESTIMATORS if k != "paper")
#: The Kalman gain schedule stops once successive gains differ by at most this fraction of the
#: largest gain component (the batch filter's ``STEADY_STATE_TOL`` is 1e-9; this is tighter, so
#: the held gain is the batch's to rounding).
GAIN_TOL = 1e-15
_MAX_SCHEDULE = 100_000  # frames: a gain that has not converged by then is held anyway
_POLYFIT = re.compile(r"polyfit-([0-9]+)")
_MAX_WINDOW = 1000


def estimator_names() -> str:
    """The accepted names, for help texts and error messages."""
    return ", ".join((*PAPER_READINGS, *ONLINE_NAMES[:1], *ONLINE_NAMES[1:], "polyfit-N"))


def parse_estimator(name: str) -> EstimatorSpec | None:
    """The estimator called ``name``: None for the paper's readings (``causal``, ``lookahead``,
    ``oracle``), else its :class:`~uavcine.estimation.estimators.EstimatorSpec`.

    >>> parse_estimator("causal") is None, parse_estimator("polyfit-7").window
    (True, 7)
    >>> parse_estimator("kf-cv").kind
    'kalman-cv'
    """
    if name in PAPER_READINGS:
        return None
    if name in ESTIMATORS and name != "paper":
        return ESTIMATORS[name]
    match = _POLYFIT.fullmatch(str(name))
    if match is not None:
        window = int(match.group(1))
        if not 3 <= window <= _MAX_WINDOW:
            raise ValueError(f"polyfit-N needs 3 <= N <= {_MAX_WINDOW} fixes: {name!r}")
        return EstimatorSpec("polyfit", window=window)
    raise ValueError(f"unknown estimator {name!r} (expected one of: {estimator_names()})")


def _sigmas(sigma: float | tuple[float, float, float]) -> tuple[float, float, float]:
    if isinstance(sigma, int | float):
        s = float(sigma)
        out = (s, s, s)
    else:
        out = (float(sigma[0]), float(sigma[1]), float(sigma[2]))
    if not all(math.isfinite(v) and v >= 0 for v in out):
        raise ValueError(f"'sigma' must be finite and >= 0: {sigma!r}")
    return out


class OnlineKalman:
    """Per-axis Kalman filter (constant velocity or acceleration), one fix per call.

    Parameters
    ----------
    model : {"cv", "ca"}
        The motion model (:func:`uavcine.estimation.kalman.cv_model`, ``ca_model``).
    fps : float
        Frame rate F [Hz].
    sigma : float or (float, float, float)
        Measurement noise per WCS axis [m].
    process_noise : float
        Spectral density q of the model's white noise.

    Attributes
    ----------
    ready : bool
        A prediction is available (after n fixes: 2 for CV, 3 for CA).
    pe, pn, pu : float
        p*_{t+1} after the last update, WCS [m].
    var : (float, float, float)
        Var(p_{t+1} - p*_{t+1}) per axis under the model [m^2].
    """

    __slots__ = (
        "_f",
        "_first",
        "_gain",
        "_k",
        "_n",
        "_states",
        "_var",
        "pe",
        "pn",
        "pu",
        "ready",
        "var",
    )

    def __init__(
        self,
        model: str,
        fps: float,
        sigma: float | tuple[float, float, float],
        process_noise: float,
    ) -> None:
        if model not in ("cv", "ca"):
            raise ValueError(f"'model' must be 'cv' or 'ca': {model!r}")
        f, qm = (cv_model if model == "cv" else ca_model)(fps, process_noise)
        n = f.shape[0]
        self._n = n
        self._f = tuple(tuple(float(v) for v in row) for row in f)
        # The state at frame n - 1 from the first n fixes (kalman.py's start-up).
        g = (
            np.array([[0.0, 1.0], [-fps, fps]])
            if n == 2
            else np.array(
                [[0.0, 0.0, 1.0], [fps / 2, -2 * fps, 1.5 * fps], [fps**2, -2 * fps**2, fps**2]]
            )
        )
        self._first = tuple(tuple(float(v) for v in row) for row in g)
        gains: list[tuple[tuple[float, ...], ...]] = []
        variances: list[tuple[float, ...]] = []
        per_axis = [self._schedule(f, qm, max(s * s, 1e-8), g) for s in _sigmas(sigma)]
        length = max(len(a[0]) for a in per_axis)
        for i in range(length):
            gains.append(tuple(a[0][min(i, len(a[0]) - 1)] for a in per_axis))
        for i in range(length + 1):
            variances.append(tuple(a[1][min(i, len(a[1]) - 1)] for a in per_axis))
        self._gain = tuple(gains)  # [update i][axis] -> gain (n,)
        self._var = tuple(variances)  # [prediction i][axis] -> P_{k+1|k}[0, 0]
        self.reset()

    @staticmethod
    def _schedule(
        f: np.ndarray, qm: np.ndarray, r: float, g: np.ndarray
    ) -> tuple[list[tuple[float, ...]], list[float]]:
        """Gains and predicted position variances of one axis, up to convergence."""
        p0 = r * (g @ g.T)  # P0 = G R G', as the batch filter
        block = 256
        gain, p_pred = riccati(f, qm, r, p0, block)
        while gain.shape[0] < _MAX_SCHEDULE:
            step = np.abs(np.diff(gain[:, 0], axis=0)).max(axis=-1)
            done = step <= GAIN_TOL * np.abs(gain[-1, 0]).max()
            if done.any():
                stop = int(np.argmax(done)) + 2
                gain, p_pred = gain[:stop], p_pred[: stop + 1]
                break
            g2, p2 = riccati(f, qm, r, p0, gain.shape[0] + block)
            gain, p_pred = g2, p2
        return (
            [tuple(float(v) for v in k) for k in gain[:, 0]],
            [float(p[0, 0]) for p in p_pred[:, 0]],
        )

    def reset(self) -> None:
        """Forget every fix."""
        self._k = 0
        self._states: list[list[float]] = [[0.0] * self._n for _ in range(3)]
        self.ready = False
        self.pe = self.pn = self.pu = math.nan
        self.var = (math.nan, math.nan, math.nan)

    def update(self, e: float, n: float, u: float) -> bool:
        """Take the fix of the next frame (WCS [m]); True when a prediction is available."""
        k = self._k
        self._k = k + 1
        nst = self._n
        k0 = nst - 1
        z = (e, n, u)
        states = self._states
        f = self._f
        if k < k0:
            for axis in range(3):
                states[axis][k] = z[axis]  # the first fixes, oldest first
            return False
        if k == k0:
            g = self._first
            for axis in range(3):
                hist = states[axis]
                hist[k0] = z[axis]
                states[axis] = [sum(g[i][j] * hist[j] for j in range(nst)) for i in range(nst)]
            i_var = 0
        else:
            i = k - k0 - 1
            gains = self._gain[i if i < len(self._gain) else -1]
            # x = F x; x = x + K (z - x[0]), written out: F is upper triangular with unit
            # diagonal (dt on the first, dt^2 / 2 on the second off-diagonal).
            dt = f[0][1]
            for axis in range(3):
                x = states[axis]
                kk = gains[axis]
                if nst == 2:
                    p0 = x[0] + dt * x[1]
                    y = z[axis] - p0
                    states[axis] = [p0 + kk[0] * y, x[1] + kk[1] * y]
                else:
                    p0 = x[0] + dt * x[1] + f[0][2] * x[2]
                    v0 = x[1] + dt * x[2]
                    y = z[axis] - p0
                    states[axis] = [p0 + kk[0] * y, v0 + kk[1] * y, x[2] + kk[2] * y]
            i_var = i + 1
        f0 = f[0]
        if nst == 2:
            self.pe, self.pn, self.pu = (x[0] + f0[1] * x[1] for x in states)
        else:
            self.pe, self.pn, self.pu = (x[0] + f0[1] * x[1] + f0[2] * x[2] for x in states)
        self.var = self._var[i_var if i_var < len(self._var) else -1]  # type: ignore[assignment]
        self.ready = True
        return True


class OnlinePolyfit:
    """Least-squares polynomial over the last ``window`` fixes, one frame on (FIR), per call.

    Parameters and attributes as :class:`OnlineKalman` (``window``, ``degree``: the fit's;
    a prediction is available from the third fix on, as in the batch).
    """

    __slots__ = ("_hist", "_k", "_s2", "_weights", "_window", "pe", "pn", "pu", "ready", "var")

    def __init__(self, window: int, degree: int, sigma: float | tuple[float, float, float]) -> None:
        s = _sigmas(sigma)
        self._s2 = (s[0] * s[0], s[1] * s[1], s[2] * s[2])
        self._window = int(window)
        # Weights (newest first) and sum w^2 for k = 3 .. window samples.
        weights: list[tuple[tuple[float, ...], float]] = []
        for k in range(1, window + 1):
            if k < 3:
                weights.append(((), 0.0))
                continue
            wp, _ = polyfit_weights(k, min(degree, k - 1))
            weights.append((tuple(float(v) for v in wp), float(wp @ wp)))
        self._weights = tuple(weights)
        self.reset()

    def reset(self) -> None:
        """Forget every fix."""
        self._k = 0
        self._hist = [[0.0] * self._window for _ in range(3)]  # rings, newest at k % window
        self.ready = False
        self.pe = self.pn = self.pu = math.nan
        self.var = (math.nan, math.nan, math.nan)

    def update(self, e: float, n: float, u: float) -> bool:
        """Take the fix of the next frame (WCS [m]); True when a prediction is available."""
        k = self._k
        self._k = k + 1
        w = self._window
        slot = k % w
        hist = self._hist
        hist[0][slot], hist[1][slot], hist[2][slot] = e, n, u
        count = k + 1 if k + 1 < w else w
        if count < 3:
            return False
        wp, ssq = self._weights[count - 1]
        pred = [0.0, 0.0, 0.0]
        for axis in range(3):
            ring = hist[axis]
            acc = 0.0
            for j in range(count):
                acc += wp[j] * ring[(slot - j) % w]
            pred[axis] = acc
        self.pe, self.pn, self.pu = pred[0], pred[1], pred[2]
        s2 = self._s2
        self.var = (s2[0] * ssq, s2[1] * ssq, s2[2] * ssq)
        self.ready = True
        return True


def make_online(
    spec: EstimatorSpec, fps: float, sigma: float | tuple[float, float, float]
) -> OnlineKalman | OnlinePolyfit:
    """The on-line form of a batch estimator (``polyfit``, ``kalman-cv``, ``kalman-ca``; the
    steady-state variants run the same filter: they differ from the time-varying one only in the
    first second's variance)."""
    if spec.kind == "polyfit":
        return OnlinePolyfit(spec.window, spec.degree, sigma)
    if spec.kind in ("kalman-cv", "kalman-ca"):
        return OnlineKalman("cv" if spec.kind == "kalman-cv" else "ca", fps, sigma, spec.q)
    raise ValueError(f"no on-line form of estimator kind {spec.kind!r}")


def gaussian_disk_exceedance(
    m1: float, m2: float, c11: float, c12: float, c22: float, radius: float
) -> float:
    """P(|X| > R) for X ~ N((m1, m2), [[c11, c12], [c12, c22]]) [px, px^2], one frame.

    The isotropic case (the same test as :func:`uavcine.estimation.failure.disk_exceedance`) is
    Marcum's Q_1 as one non-central chi-square ufunc call (~1 us); any other covariance goes to
    ``disk_exceedance`` itself (numpy, ~100 us).

    >>> p = gaussian_disk_exceedance(0.0, 0.0, 4.0, 0.0, 4.0, 2.0)
    >>> abs(p - math.exp(-0.5)) < 1e-12
    True
    """
    if not radius > 0:
        return 1.0
    trace = c11 + c22
    if trace > 0 and abs(c11 - c22) <= 1e-9 * trace and abs(c12) <= 1e-9 * trace:
        var = 0.5 * trace
        p = 1.0 - float(chndtr(radius * radius / var, 2.0, (m1 * m1 + m2 * m2) / var))
        return 0.0 if p < 0.0 else (1.0 if p > 1.0 else p)
    return float(disk_exceedance((m1, m2), ((c11, c12), (c12, c22)), radius))

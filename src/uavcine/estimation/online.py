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

:func:`online_parameters` reads the names the tools accept (``causal``, ``lookahead``,
``oracle``: the paper's readings, handled by their callers; ``kf-cv``, ``kf-ca``, ``kf-cv-ss``,
``kf-ca-ss``, ``polyfit-N``); :func:`uavcine.estimation.names.parse_estimator` gives the batch
:class:`~uavcine.estimation.estimators.EstimatorSpec`. P(failure) of one frame is
:func:`uavcine.estimation.exceedance.disk_exceedance_one`.

This module imports neither scipy nor the batch estimators (the monitor's import stays at a
fraction of a second): the models, the Riccati recursion and the polynomial weights come from
:mod:`uavcine.estimation.models`, which the batch filters use too.
"""

from __future__ import annotations

import difflib
import math
import re
from typing import NamedTuple

import numpy as np

from uavcine.estimation.models import ca_model, cv_model, init_map, polyfit_weights, riccati

__all__ = [
    "DEFAULT_Q_CA",
    "DEFAULT_Q_CV",
    "GAIN_TOL",
    "ONLINE_NAMES",
    "PAPER_READINGS",
    "OnlineKalman",
    "OnlineParameters",
    "OnlinePolyfit",
    "estimator_names",
    "make_online",
    "online_parameters",
]

#: The paper's readings of q_t (``SimulationConfig.q_estimator``): their callers compute them.
PAPER_READINGS: tuple[str, ...] = ("causal", "lookahead", "oracle")
#: The named estimators beside ``polyfit-N`` (N >= 3 fixes): those of
#: :data:`uavcine.estimation.estimators.ESTIMATORS` but ``paper`` (a test keeps them equal).
ONLINE_NAMES: tuple[str, ...] = (
    "polyfit-3",
    "polyfit-5",
    "polyfit-9",
    "kf-cv",
    "kf-ca",
    "kf-cv-ss",
    "kf-ca-ss",
)
#: The batch estimators' default process-noise densities (estimators.py; a test keeps them
#: equal): white acceleration [m^2/s^3] for CV, white jerk [m^2/s^5] for CA. This module
#: imports neither the batch estimators nor scipy, so the monitor starts fast.
DEFAULT_Q_CV = 0.3
DEFAULT_Q_CA = 0.1
#: The Kalman gain schedule stops once successive gains differ by at most this fraction of the
#: largest gain component (the batch filter's ``STEADY_STATE_TOL`` is 1e-9; this is tighter, so
#: the held gain is the batch's to rounding).
GAIN_TOL = 1e-15
_MAX_SCHEDULE = 100_000  # frames: a gain that has not converged by then is held anyway
_POLYFIT = re.compile(r"polyfit-([0-9]+)")
_MAX_WINDOW = 1000
_R_FLOOR = 1e-8  # the batch filter's floor on the measurement variance [m^2]


class OnlineParameters(NamedTuple):
    """An estimator name's parameters: ``kind`` (``polyfit``, ``kalman-cv``, ``kalman-ca``),
    the fit's ``window`` and ``degree``, the Kalman ``process_noise`` and ``steady_state``."""

    kind: str
    window: int = 3
    degree: int = 2
    process_noise: float = DEFAULT_Q_CV
    steady_state: bool = False


def estimator_names() -> str:
    """The accepted names, for help texts and error messages."""
    return ", ".join((*PAPER_READINGS, *ONLINE_NAMES, "polyfit-N"))


def online_parameters(name: str) -> OnlineParameters | None:
    """The estimator called ``name``: None for the paper's readings (``causal``, ``lookahead``,
    ``oracle``), else its parameters (ValueError with the closest name otherwise).

    >>> online_parameters("causal") is None, online_parameters("polyfit-7").window
    (True, 7)
    >>> online_parameters("kf-ca")
    OnlineParameters(kind='kalman-ca', window=3, degree=2, process_noise=0.1, steady_state=False)
    """
    if name in PAPER_READINGS:
        return None
    if name.startswith("kf-") and name in ONLINE_NAMES:
        ca = name.startswith("kf-ca")
        return OnlineParameters(
            "kalman-ca" if ca else "kalman-cv",
            process_noise=DEFAULT_Q_CA if ca else DEFAULT_Q_CV,
            steady_state=name.endswith("-ss"),
        )
    match = _POLYFIT.fullmatch(str(name))
    if match is not None:
        window = int(match.group(1))
        if not 3 <= window <= _MAX_WINDOW:
            raise ValueError(f"polyfit-N needs 3 <= N <= {_MAX_WINDOW} fixes: {name!r}")
        return OnlineParameters("polyfit", window=window)
    known = (*PAPER_READINGS, *ONLINE_NAMES)
    close = difflib.get_close_matches(str(name), known, n=1, cutoff=0.6)
    hint = f"did you mean {close[0]!r}?" if close else f"expected one of: {estimator_names()}"
    raise ValueError(f"unknown {name!r} ({hint})")


def _one_axis(
    f: np.ndarray, q: np.ndarray, r: float, p0: np.ndarray, steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """Gains (steps, n) and P_{k+1|k} (steps + 1, n, n) of one axis (:func:`riccati`)."""
    gain, p_pred = riccati(f, q, r, p0, steps)
    return gain[:, 0], p_pred[:, 0]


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
        f, qm = (cv_model if model == "cv" else ca_model)(float(fps), float(process_noise))
        n = f.shape[0]
        self._n = n
        self._f = tuple(tuple(float(v) for v in row) for row in f)
        # The state at frame n - 1 from the first n fixes (kalman.py's start-up).
        g = init_map(n, float(fps))
        self._first = tuple(tuple(float(v) for v in row) for row in g)
        gains: list[tuple[tuple[float, ...], ...]] = []
        variances: list[tuple[float, ...]] = []
        per_axis = [self._schedule(f, qm, max(s * s, _R_FLOOR), g) for s in _sigmas(sigma)]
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
        gain, p_pred = _one_axis(f, qm, r, p0, block)
        while gain.shape[0] < _MAX_SCHEDULE:
            step = np.abs(np.diff(gain, axis=0)).max(axis=-1)
            done = step <= GAIN_TOL * np.abs(gain[-1]).max()
            if done.any():
                stop = int(np.argmax(done)) + 2
                gain, p_pred = gain[:stop], p_pred[: stop + 1]
                break
            gain, p_pred = _one_axis(f, qm, r, p0, gain.shape[0] + block)
        return ([tuple(float(v) for v in k) for k in gain], [float(p[0, 0]) for p in p_pred])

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
        states = self._states
        if k < k0:
            states[0][k], states[1][k], states[2][k] = e, n, u  # the first fixes, oldest first
            return False
        f0 = self._f[0]
        se, sn, su = states
        if k == k0:
            g = self._first
            z = (e, n, u)
            for axis in range(3):
                hist = states[axis]
                hist[k0] = z[axis]
                states[axis] = [sum(g[i][j] * hist[j] for j in range(nst)) for i in range(nst)]
            se, sn, su = states
            i_var = 0
        else:
            i = k - k0 - 1
            gains = self._gain
            ke, kn, ku = gains[i if i < len(gains) else -1]
            # x = F x; x = x + K (z - x[0]), written out per axis (a loop over the axes costs
            # more than the arithmetic): F is upper triangular with unit diagonal (dt on the
            # first, dt^2 / 2 on the second off-diagonal). In place: no allocation per fix.
            dt = f0[1]
            if nst == 2:
                p0 = se[0] + dt * se[1]
                y = e - p0
                se[0], se[1] = p0 + ke[0] * y, se[1] + ke[1] * y
                p0 = sn[0] + dt * sn[1]
                y = n - p0
                sn[0], sn[1] = p0 + kn[0] * y, sn[1] + kn[1] * y
                p0 = su[0] + dt * su[1]
                y = u - p0
                su[0], su[1] = p0 + ku[0] * y, su[1] + ku[1] * y
            else:
                a2 = f0[2]
                for x, kk, zi in ((se, ke, e), (sn, kn, n), (su, ku, u)):
                    p0 = x[0] + dt * x[1] + a2 * x[2]
                    v0 = x[1] + dt * x[2]
                    y = zi - p0
                    x[0] = p0 + kk[0] * y
                    x[1] = v0 + kk[1] * y
                    x[2] = x[2] + kk[2] * y
            i_var = i + 1
        if nst == 2:
            d1 = f0[1]
            self.pe, self.pn, self.pu = se[0] + d1 * se[1], sn[0] + d1 * sn[1], su[0] + d1 * su[1]
        else:
            d1, d2 = f0[1], f0[2]
            self.pe = se[0] + d1 * se[1] + d2 * se[2]
            self.pn = sn[0] + d1 * sn[1] + d2 * sn[2]
            self.pu = su[0] + d1 * su[1] + d2 * su[2]
        var = self._var
        self.var = var[i_var if i_var < len(var) else -1]  # type: ignore[assignment]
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
            wp = polyfit_weights(k, min(degree, k - 1))[0]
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
    name: str, fps: float, sigma: float | tuple[float, float, float]
) -> OnlineKalman | OnlinePolyfit | None:
    """The on-line estimator called ``name`` (:func:`online_parameters`); None for the paper's
    readings. The steady-state Kalman variants run the same filter as the time-varying ones:
    they differ from it only in the first second's variance."""
    par = online_parameters(name)
    if par is None:
        return None
    if par.kind == "polyfit":
        return OnlinePolyfit(par.window, par.degree, sigma)
    return OnlineKalman("cv" if par.kind == "kalman-cv" else "ca", fps, sigma, par.process_noise)

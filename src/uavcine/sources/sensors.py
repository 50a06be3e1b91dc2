"""Position measurement noise: what a GNSS receiver reports instead of the true position.

Every model is a frozen dataclass with the same two methods (the :class:`PositionNoise`
protocol):

``sample(t, rng)``
    The receiver error of the fix held at each video frame time ``t`` (N,) [s], shape (N, 3)
    [m], world frame (ENU) axes east, north, up.
``fix_times(t)``
    The time at which that held fix was valid, shape (N,) [s]. Equal to ``t`` for a sensor that
    is read at every frame; earlier for a receiver whose last fix is held (and delayed).

:func:`measure` combines them: the measured position at a frame is the true position at the
held fix's epoch plus that fix's error. For a moving target the zero-order hold therefore adds
a lag error (up to ``speed * (1 / rate_hz + latency_s)``) on top of ``sample``'s receiver error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from uavcine.util.validation import (
    FloatArray,
    as_finite,
    as_vectors,
    finite_float,
    nonnegative_float,
    positive_float,
)

__all__ = [
    "PHONE",
    "PX4_FIT",
    "RECEIVERS",
    "RTK",
    "WHITE",
    "GaussMarkovGNSS",
    "PositionNoise",
    "Receiver",
    "ReceiverPair",
    "WhiteNoise",
    "measure",
]

#: A per-axis parameter: one value for all three axes, or (east, north, up).
AxisValues = float | Sequence[float]

#: A frame is given the fix of an epoch it precedes by less than this fraction of a receiver
#: period: frame times such as 3 / 30 s and epochs such as 1 / 10 s differ only by rounding.
_EPOCH_EPS = 1e-6


class _Check(Protocol):
    """A scalar validator from ``uavcine.util.validation``: returns the float or raises."""

    def __call__(self, value: float, name: str) -> float: ...


@runtime_checkable
class PositionNoise(Protocol):
    """What :func:`measure` needs from a noise model."""

    def sample(self, t: ArrayLike, rng: np.random.Generator) -> FloatArray:
        """Error of the fix held at each time ``t`` (N,) [s]: shape (N, 3) [m]."""
        ...

    def fix_times(self, t: ArrayLike) -> FloatArray:
        """Epoch [s] of the fix held at each time ``t`` (N,) [s]: shape (N,)."""
        ...


@dataclass(frozen=True, slots=True)
class WhiteNoise:
    """Independent Gaussian error at every frame.

    ``e_k = sigma * w_k``,  ``w_k ~ N(0, I_3)`` independent across frames and axes.

    Attributes
    ----------
    sigma : float or sequence of 3 floats
        Standard deviation of the error [m], one value for all axes or (east, north, up), each
        >= 0. Stored as a tuple of three floats.

    Examples
    --------
    >>> noise = WhiteNoise(sigma=(0.5, 0.5, 1.0))
    >>> noise.sample(np.arange(4) / 30.0, np.random.default_rng(0)).shape
    (4, 3)
    >>> bool((WhiteNoise(0.0).sample(np.arange(4.0), np.random.default_rng(0)) == 0).all())
    True
    """

    sigma: AxisValues

    def __post_init__(self) -> None:
        object.__setattr__(self, "sigma", _per_axis(self.sigma, "sigma", nonnegative_float))

    def sample(self, t: ArrayLike, rng: np.random.Generator) -> FloatArray:
        """Draw the error at each time.

        Parameters
        ----------
        t : array_like, shape (N,)
            Sample times [s] (only their number matters).
        rng : numpy.random.Generator
            Source of randomness; ``3 N`` standard normals are drawn.

        Returns
        -------
        ndarray, shape (N, 3)
            Error to add to the true positions [m], world-frame axes.
        """
        times = _as_times(t)
        w = rng.standard_normal((times.shape[0], 3))
        # "+ 0.0" turns the -0.0 of a zero sigma times a negative draw into +0.0: sigma = 0
        # gives bitwise zeros.
        out: FloatArray = w * np.asarray(self.sigma) + 0.0
        return out

    def fix_times(self, t: ArrayLike) -> FloatArray:
        """The sensor is read at every frame: the epochs are ``t`` itself, shape (N,) [s]."""
        return _as_times(t).copy()

    def total_sigma(self) -> FloatArray:
        """Per-axis standard deviation of a fix, shape (3,) [m] (E, N, U)."""
        out: FloatArray = np.asarray(self.sigma, dtype=np.float64)
        return out

    def frame_step_variance(self, fps: float) -> FloatArray:
        """Variance of the error's change from one frame to the next, 2 sigma^2, (3,) [m^2]
        (a new independent draw every frame, whatever ``fps``)."""
        positive_float(fps, "fps")
        out: FloatArray = 2.0 * np.square(self.sigma)
        return out


@dataclass(frozen=True, slots=True)
class GaussMarkovGNSS:
    """A standalone/SBAS GNSS receiver: correlated error, fixes at its own rate, held to frames.

    Error model, per axis, at the receiver epochs ``tau_j = phase_s + j / rate_hz``:

    ``e_j = m_j + sigma_white * v_j``,
    ``m_{j+1} = phi m_j + sigma_markov sqrt(1 - phi^2) w_j``,  ``phi = exp(-dt / tau_s)``,
    ``dt = 1 / rate_hz``, ``m_0 ~ N(0, sigma_markov^2)``, ``v_j, w_j ~ N(0, 1)`` independent.

    ``m`` is the exact discretisation of a first-order Gauss-Markov (Ornstein-Uhlenbeck) process
    with stationary standard deviation ``sigma_markov`` and autocorrelation ``exp(-|lag| / tau)``,
    started from its stationary distribution, so the error statistics do not depend on when the
    simulation starts. The stationary standard deviation of ``e`` is
    ``sqrt(sigma_markov^2 + sigma_white^2)``.

    The video system sees a zero-order hold: at frame time ``t`` it holds the latest fix that
    has been delivered, i.e. the largest ``j`` with ``tau_j + latency_s <= t``. Epochs before
    ``t = 0`` exist (the receiver was already running), so every frame has a fix.

    Defaults and their reasoning (a consumer multi-GNSS receiver with SBAS, open sky):

    * ``sigma_markov = (1.2, 1.2, 2.0)`` m. Datasheets of this receiver class quote about
      1.5-2.5 m CEP horizontally (e.g. u-blox M8: 2.5 m CEP autonomous, 2.0 m with SBAS;
      newer multi-band parts better). For a circular Gaussian, ``CEP = 1.1774 sigma`` per
      axis, so 1.5-2.0 m CEP is 1.3-1.7 m per axis; 1.2 m (plus the white part, 1.22 m total,
      CEP 1.4 m) is a good modern unit. Vertical errors are typically 1.5-2x horizontal
      (VDOP > HDOP because all satellites are above the horizon).
    * ``tau_s = 120`` s. The slowly varying part of a standalone fix comes from residual
      ionosphere/troposphere, orbit/clock errors and code multipath, correlated over minutes:
      measured autocorrelations of stationary consumer receivers bend over at about a minute
      (D. L. Wilson, "GPS errors: correlation", erols.com/dlwilson/gpscorr.htm) and
      Ornstein-Uhlenbeck / AR(1) models fit them better than white noise (Soundy et al.,
      Sensors 20(21):6050, 2020); code-multipath correlation times of 10-900 s are used in
      integrity work (Joerger & Pervan, NAVIGATION). 120 s sits in the 60-300 s range.
    * ``sigma_white = (0.2, 0.2, 0.3)`` m: fix-to-fix jitter (code tracking noise after carrier
      smoothing), small against the correlated part.
    * ``rate_hz = 10`` Hz: the usual navigation rate of such receivers (5-10 Hz, up to 25 Hz).
    * ``latency_s = 0``: position-to-output latency is tens of ms; set it when it matters.
    * ``phase_s = 0``: the receiver epochs are at ``j / rate_hz`` on the video clock.

    Attributes
    ----------
    sigma_markov : float or sequence of 3 floats
        Stationary standard deviation of the correlated error [m], per axis (E, N, U), >= 0.
    tau_s : float or sequence of 3 floats
        Correlation time of the correlated error [s], per axis, > 0.
    sigma_white : float or sequence of 3 floats
        Standard deviation of the independent per-fix error [m], per axis, >= 0.
    rate_hz : float
        Receiver update rate [Hz], > 0.
    latency_s : float
        Delay from a fix's epoch to its availability [s], >= 0.
    phase_s : float
        Time of the receiver epoch ``j = 0`` on the frame clock [s].

    Examples
    --------
    >>> gnss = GaussMarkovGNSS()
    >>> t = np.arange(6) / 30.0  # 30 fps frames; the 10 Hz receiver updates every 3rd frame
    >>> e = gnss.sample(t, np.random.default_rng(0))
    >>> e.shape
    (6, 3)
    >>> bool((e[0] == e[2]).all() and (e[3] == e[5]).all() and (e[2] != e[3]).all())
    True
    >>> gnss.fix_times(t)
    array([0. , 0. , 0. , 0.1, 0.1, 0.1])
    """

    sigma_markov: AxisValues = (1.2, 1.2, 2.0)
    tau_s: AxisValues = 120.0
    sigma_white: AxisValues = (0.2, 0.2, 0.3)
    rate_hz: float = 10.0
    latency_s: float = 0.0
    phase_s: float = 0.0

    def __post_init__(self) -> None:
        checks = (
            ("sigma_markov", nonnegative_float),
            ("tau_s", positive_float),
            ("sigma_white", nonnegative_float),
        )
        for name, check in checks:
            object.__setattr__(self, name, _per_axis(getattr(self, name), name, check))
        object.__setattr__(self, "rate_hz", positive_float(self.rate_hz, "rate_hz"))
        object.__setattr__(self, "latency_s", nonnegative_float(self.latency_s, "latency_s"))
        object.__setattr__(self, "phase_s", finite_float(self.phase_s, "phase_s"))

    def total_sigma(self) -> FloatArray:
        """Stationary per-axis standard deviation of a fix, sqrt(sigma_markov^2 +
        sigma_white^2), shape (3,) [m] (E, N, U)."""
        out: FloatArray = np.hypot(np.asarray(self.sigma_markov), np.asarray(self.sigma_white))
        return out

    def frame_step_variance(self, fps: float) -> FloatArray:
        """Mean variance of the held error's change from one frame to the next, (3,) [m^2].

        A new fix arrives in a frame with probability min(1, rate / fps) (zero-order hold);
        its change is the Markov increment over 1 / rate, 2 sigma_markov^2 (1 - phi), plus two
        white draws, 2 sigma_white^2 (phi = exp(-1 / (rate tau))). A tracker follows a steady
        offset; this change is what moves the subject's image between frames.
        """
        phi = np.exp(-1.0 / (self.rate_hz * np.asarray(self.tau_s)))
        step = 2.0 * np.square(self.sigma_markov) * (1.0 - phi) + 2.0 * np.square(self.sigma_white)
        out: FloatArray = min(1.0, self.rate_hz / positive_float(fps, "fps")) * step
        return out

    def sample(self, t: ArrayLike, rng: np.random.Generator) -> FloatArray:
        """Draw the error of the fix held at each frame time.

        Parameters
        ----------
        t : array_like, shape (N,)
            Frame times [s], any order.
        rng : numpy.random.Generator
            Source of randomness; ``6 M`` standard normals are drawn for the ``M`` receiver
            epochs from the earliest to the latest fix held.

        Returns
        -------
        ndarray, shape (N, 3)
            Error of the held fix [m], world-frame axes; constant between receiver updates.
        """
        times = _as_times(t)
        if times.shape[0] == 0:
            return np.zeros((0, 3))
        index = self._fix_index(times)
        first = int(index.min())
        m = int(index.max()) - first + 1

        sigma = np.asarray(self.sigma_markov)
        tau = np.asarray(self.tau_s)
        dt = 1.0 / self.rate_hz
        phi = np.exp(-dt / tau)
        # sqrt(1 - phi^2) = sqrt(-expm1(-2 dt / tau)): accurate when dt << tau, where phi ~ 1.
        q = sigma * np.sqrt(-np.expm1(-2.0 * dt / tau))

        # Driving sequence of the AR(1) recursion, per axis: d_0 = sigma w_0 (stationary start,
        # m_0 = d_0), d_j = q w_j. Then m_j = phi m_{j-1} + d_j is the IIR filter
        # 1 / (1 - phi z^-1), which lfilter runs in C.
        w = rng.standard_normal((m, 3))
        drive = w * q
        drive[0] = w[0] * sigma
        # Here, not at the top: scipy.signal (and scipy.stats under it) is a third of a second
        # of start-up that a replay and the parameter schema, which take only the receivers'
        # constants, do not need.
        from scipy.signal import lfilter

        markov = np.empty((m, 3))
        for axis in range(3):  # three filters with different poles, each vectorised over time
            markov[:, axis] = lfilter([1.0], [1.0, -phi[axis]], drive[:, axis])
        white = rng.standard_normal((m, 3)) * np.asarray(self.sigma_white)

        # Zero-order hold: each frame takes the error of its fix. "+ 0.0": see WhiteNoise.sample.
        out: FloatArray = (markov + white)[index - first] + 0.0
        return out

    def fix_times(self, t: ArrayLike) -> FloatArray:
        """Epoch ``tau_j = phase_s + j / rate_hz`` of the fix held at each frame, shape (N,) [s]."""
        times = _as_times(t)
        out: FloatArray = self.phase_s + self._fix_index(times) / self.rate_hz
        return out

    def _fix_index(self, t: FloatArray) -> np.ndarray:
        """Index ``j`` of the latest delivered fix: ``floor((t - latency - phase) * rate)``."""
        periods = (t - self.latency_s - self.phase_s) * self.rate_hz
        return np.floor(periods + _EPOCH_EPS).astype(np.int64)


def measure(
    true_positions: ArrayLike,
    t: ArrayLike,
    model: PositionNoise,
    rng: np.random.Generator,
) -> FloatArray:
    """Measured positions: the truth at each held fix's epoch plus that fix's error.

    ``z_k = p(tau(t_k)) + e_k``, where ``tau(t_k)`` is ``model.fix_times`` and ``e_k`` is
    ``model.sample``. The truth between frames is interpolated linearly; epochs before the first
    frame take the first frame's position.

    Parameters
    ----------
    true_positions : array_like, shape (N, 3)
        True positions at the frame times, world frame (ENU) [m].
    t : array_like, shape (N,)
        Frame times [s], strictly increasing when the model holds fixes (interpolation).
    model : PositionNoise
        The noise model, e.g. :class:`WhiteNoise` or :class:`GaussMarkovGNSS`.
    rng : numpy.random.Generator
        Source of randomness, passed to ``model.sample``.

    Returns
    -------
    ndarray, shape (N, 3)
        Measured positions, world frame [m].

    Raises
    ------
    ValueError
        If the shapes disagree, a value is not finite, or ``t`` is not increasing where needed.

    Examples
    --------
    >>> p = np.zeros((5, 3))
    >>> bool((measure(p, np.arange(5.0), WhiteNoise(0.0), np.random.default_rng(0)) == p).all())
    True
    """
    positions = as_vectors(true_positions, "true_positions")
    times = _as_times(t)
    if positions.shape != (times.shape[0], 3):
        raise ValueError(
            f"'true_positions' must have shape ({times.shape[0]}, 3): got {positions.shape}"
        )
    epochs = model.fix_times(times)
    if np.array_equal(epochs, times):
        at_fix = positions
    else:
        if times.shape[0] > 1 and not (np.diff(times) > 0).all():
            raise ValueError("'t' must be strictly increasing")
        # Linear interpolation per axis; np.interp clamps outside [t_0, t_-1].
        at_fix = np.column_stack([np.interp(epochs, times, positions[:, a]) for a in range(3)])
    out: FloatArray = at_fix + model.sample(times, rng)
    return out


def _as_times(t: ArrayLike) -> FloatArray:
    """Return ``t`` as a finite float array of shape (N,)."""
    times = as_finite(t, "t")
    if times.ndim != 1:
        raise ValueError(f"'t' must have shape (N,): got {times.shape}")
    return times


def _per_axis(value: AxisValues, name: str, check: _Check) -> tuple[float, float, float]:
    """Broadcast a scalar or (3,) parameter to three floats, each passed through ``check``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"'{name}' must be a number or 3 numbers: {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,):
        raise ValueError(f"'{name}' must be a scalar or have shape (3,): got {arr.shape}")
    x, y, z = (check(float(v), name) for v in arr)
    return (x, y, z)


#: The receiver fitted to the one real-hardware PX4 log with GNSS fixes (pyulog's
#: ``sample_log_small.ulg``, a CubePilot Cube Orange at rest; ``python -m uavcine.sources.gnss_fit``
#: and docs/sensing.md): 5 Hz fixes, 110 ms latency (the log's EKF2_GPS_DELAY), per-axis sigma
#: eph / sqrt 2 = 1.99 m horizontally and epv = 5.88 m vertically (the receiver's own accuracy
#: estimates), fix-to-fix jitter 2 cm horizontally and 6 cm vertically, and a correlation time of
#: 67 s (the geometric mean of the east and north fits, 187 s and 24 s, from a 6 s log: an order
#: of magnitude only).
PX4_FIT = GaussMarkovGNSS(
    sigma_markov=(1.99, 1.99, 5.88),
    tau_s=67.0,
    sigma_white=(0.02, 0.02, 0.06),
    rate_hz=5.0,
    latency_s=0.11,
)

#: A smartphone's GNSS (a Follow-Me subject's phone): GPS.gov gives "GPS-enabled smartphones
#: are typically accurate to within a 4.9 m radius under open sky" (gps.gov/systems/gps/
#: performance/accuracy); read as the 95 % radius of a circular Gaussian, 4.9 / 2.45 = 2.0 m per
#: horizontal axis. Assumed, not measured: 1.5x that vertically (3.0 m), 1 Hz fixes, 0.3 m of
#: fix-to-fix jitter and a correlation time of 60 s (the order of the px4-fit receiver's).
PHONE = GaussMarkovGNSS(
    sigma_markov=(2.0, 2.0, 3.0),
    tau_s=60.0,
    sigma_white=(0.3, 0.3, 0.45),
    rate_hz=1.0,
)

#: An RTK receiver (a u-blox ZED-F9P class module with a base station a few km away): the
#: datasheet's 0.01 m + 1 ppm CEP horizontally in RTK fixed is ~1.2 cm per axis at a few km;
#: read as 2 cm per horizontal axis and 3 cm vertically, correlated (multipath, the base's
#: own error) over ~30 s with 5 mm / 1 cm of fix-to-fix jitter, 10 Hz fixes and 50 ms of
#: latency (the F9P's navigation rate and its RTK solution latency). Assumed, not measured.
RTK = GaussMarkovGNSS(
    sigma_markov=(0.02, 0.02, 0.03),
    tau_s=30.0,
    sigma_white=(0.005, 0.005, 0.01),
    rate_hz=10.0,
    latency_s=0.05,
)

#: The protocol's white noise as a receiver: 0.25 m per axis, independent at every frame, read
#: at every frame without latency (``noise_model: white`` at the default ``noise_sigma``; no
#: receiver delivers it: loop.params explains the choice).
WHITE = WhiteNoise(0.25)

#: What a receiver preset is: a held Gauss-Markov receiver or white noise.
Receiver = GaussMarkovGNSS | WhiteNoise


class ReceiverPair(NamedTuple):
    """The receivers that made a run's fixes, by name, so that they cannot be swapped."""

    subject: Receiver  #: the filmed subject's (its fixes are held: they lag)
    drone: Receiver  #: the UAV's (fused with its IMU: no hold)


#: The receiver presets, the one registry every tool names them from (``replay``'s and
#: ``evaluate``'s ``--drone-receiver`` / ``--subject-receiver``, the reliability experiment):
#: ``datasheet`` (the class defaults, from receiver datasheets and the literature),
#: ``px4-fit`` (:data:`PX4_FIT`), ``phone`` (:data:`PHONE`), ``rtk`` (:data:`RTK`) and
#: ``white`` (:data:`WHITE`).
RECEIVERS: dict[str, Receiver] = {
    "datasheet": GaussMarkovGNSS(),
    "px4-fit": PX4_FIT,
    "phone": PHONE,
    "rtk": RTK,
    "white": WHITE,
}

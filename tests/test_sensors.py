"""Tests of the position measurement noise models (``uavcine.sources.sensors``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavcine.sources.sensors import GaussMarkovGNSS, PositionNoise, WhiteNoise, measure
from uavcine.util.validation import FloatArray


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def _ar1_sample_std_rel_se(n: int, phi: float) -> float:
    """Relative standard error of the sample std of n AR(1) samples with coefficient phi.

    var(s^2) ~= (2 sigma^4 / n) (1 + phi^2) / (1 - phi^2) (Bartlett), and s ~ sqrt(s^2) halves
    the relative error.
    """
    return 0.5 * math.sqrt(2.0 / n * (1.0 + phi**2) / (1.0 - phi**2))


def _autocorrelation(x: FloatArray, lag: int) -> float:
    x = x - x.mean()
    return float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x))


# --- white noise --------------------------------------------------------------------------


def test_white_noise_std_per_axis() -> None:
    # Independent samples: SE of the sample std is sigma / sqrt(2 N) = 0.16 % at N = 2e5;
    # 5 SE is 0.8 %. The mean has SE sigma / sqrt(N).
    n = 200_000
    sigma = np.array([0.5, 1.0, 2.0])
    e = WhiteNoise(sigma=tuple(sigma)).sample(np.arange(n) / 30.0, _rng(1))
    assert e.shape == (n, 3)
    np.testing.assert_allclose(e.std(axis=0), sigma, rtol=5.0 / math.sqrt(2.0 * n))
    assert (np.abs(e.mean(axis=0)) < 5.0 * sigma / math.sqrt(n)).all()
    # Independent axes and frames.
    corr = np.asarray(np.corrcoef(e.T))
    assert np.abs(corr[np.triu_indices(3, 1)]).max() < 5.0 / math.sqrt(n)
    assert abs(_autocorrelation(e[:, 0], 1)) < 5.0 / math.sqrt(n)


def test_white_noise_scalar_sigma_broadcasts() -> None:
    assert WhiteNoise(0.3).sigma == (0.3, 0.3, 0.3)


def test_same_rng_seed_gives_identical_bytes() -> None:
    t = np.arange(300) / 30.0
    for model in (WhiteNoise(1.0), GaussMarkovGNSS()):
        a = model.sample(t, _rng(5))
        b = model.sample(t, _rng(5))
        assert a.tobytes() == b.tobytes()
        assert not np.array_equal(a, model.sample(t, _rng(6)))


@pytest.mark.parametrize(
    "model",
    [WhiteNoise(0.0), GaussMarkovGNSS(sigma_markov=0.0, sigma_white=0.0)],
    ids=["white", "gauss-markov"],
)
def test_zero_sigma_gives_exact_zeros(model: PositionNoise) -> None:
    e = model.sample(np.arange(1000) / 30.0, _rng(2))
    np.testing.assert_array_equal(e, 0.0)
    assert not np.signbit(e).any()  # +0.0, not -0.0: adding it leaves positions bit-identical
    p = np.random.default_rng(3).normal(size=(1000, 3))
    if isinstance(model, WhiteNoise):
        assert measure(p, np.arange(1000) / 30.0, model, _rng(2)).tobytes() == p.tobytes()


def test_per_axis_zero_sigma_zeroes_that_axis_only() -> None:
    e = GaussMarkovGNSS(sigma_markov=(1.0, 0.0, 1.0), sigma_white=(0.1, 0.0, 0.1)).sample(
        np.arange(100) / 10.0, _rng(0)
    )
    np.testing.assert_array_equal(e[:, 1], 0.0)
    assert (e[:, [0, 2]] != 0.0).all()


# --- Gauss-Markov statistics --------------------------------------------------------------


def test_gauss_markov_std_per_axis() -> None:
    # tau = 1 s sampled at 10 Hz, 2e5 fixes (~5.6 h): the AR(1) formula for a correlated
    # sample gives a relative SE of the std of ~0.5 %; tolerance 5 SE. (The white part only
    # decorrelates the samples, so the AR(1) SE is conservative.)
    gnss = GaussMarkovGNSS(sigma_markov=(1.0, 2.0, 3.0), tau_s=1.0, sigma_white=(0.5, 0.5, 0.5))
    n = 200_000
    e = gnss.sample(np.arange(n) / gnss.rate_hz, _rng(3))
    expected = np.hypot([1.0, 2.0, 3.0], 0.5)
    rel_se = _ar1_sample_std_rel_se(n, math.exp(-0.1))
    np.testing.assert_allclose(e.std(axis=0), expected, rtol=5.0 * rel_se)


def test_gauss_markov_autocorrelation_at_lag_tau_is_exp_minus_one() -> None:
    # sigma_white = 0: pure exponentially correlated process, rho(lag) = exp(-lag / tau).
    # Bartlett's formula for an AR(1) gives the variance of the sample autocorrelation at lag
    # k: [(1 + phi^2)(1 - phi^2k) / (1 - phi^2) - 2 k phi^2k] / n; pooling 3 independent axes
    # divides it by 3. Tolerance 5 SE (~0.018): far from exp(-1/2) = 0.61 and exp(-2) = 0.14.
    tau, rate, n = 2.0, 10.0, 300_000
    gnss = GaussMarkovGNSS(sigma_markov=(1.0, 1.5, 2.5), tau_s=tau, sigma_white=0.0, rate_hz=rate)
    e = gnss.sample(np.arange(n) / rate, _rng(4))
    lag = round(tau * rate)
    rho = np.mean([_autocorrelation(e[:, axis], lag) for axis in range(3)])
    phi = math.exp(-1.0 / (tau * rate))
    var = ((1 + phi**2) * (1 - phi ** (2 * lag)) / (1 - phi**2) - 2 * lag * phi ** (2 * lag)) / n
    assert abs(rho - math.exp(-1.0)) < 5.0 * math.sqrt(var / 3.0)
    # Lag 1 is exp(-dt / tau): the discretisation is exact, not Euler (1 - dt / tau).
    rho1 = np.mean([_autocorrelation(e[:, axis], 1) for axis in range(3)])
    assert abs(rho1 - phi) < 5.0 * math.sqrt((1 - phi**2) / n / 3.0)


def test_gauss_markov_starts_stationary() -> None:
    # Across 2000 independent receivers with the default (slow, tau = 120 s) error, the spread
    # at the first and the last frame of a 2 s clip is the stationary std sqrt(1.2^2 + 0.2^2).
    # SE of a std from R independent normals: sigma / sqrt(2R) = 1.6 %; tolerance 5 SE. A
    # process started at zero would have the white std (0.2 m) at the first frame.
    gnss = GaussMarkovGNSS()
    t = np.arange(61) / 30.0
    rng = _rng(7)
    ends = np.array([gnss.sample(t, rng)[[0, -1]] for _ in range(2000)])  # (R, 2, 3)
    expected = np.hypot(gnss.sigma_markov, gnss.sigma_white)
    rtol = 5.0 / math.sqrt(2 * 2000)
    np.testing.assert_allclose(ends[:, 0].std(axis=0), expected, rtol=rtol)
    np.testing.assert_allclose(ends[:, 1].std(axis=0), expected, rtol=rtol)


def test_default_is_a_plausible_sbas_receiver() -> None:
    gnss = GaussMarkovGNSS()
    # Fields are stored as (east, north, up) tuples whatever was passed in.
    sigma_markov = np.asarray(gnss.sigma_markov)
    sigma_white = np.asarray(gnss.sigma_white)
    assert sigma_markov.shape == sigma_white.shape == np.shape(gnss.tau_s) == (3,)
    horizontal = math.hypot(sigma_markov[0], sigma_white[0])
    assert 1.0 <= horizontal <= 1.5
    assert sigma_markov[2] > sigma_markov[0]
    assert (np.asarray(gnss.tau_s) >= 60.0).all() and (np.asarray(gnss.tau_s) <= 300.0).all()
    assert 5.0 <= gnss.rate_hz <= 10.0


# --- zero-order hold ----------------------------------------------------------------------


def test_zero_order_hold_steps_every_third_frame_at_10hz_and_30fps() -> None:
    t = np.arange(900) / 30.0
    e = GaussMarkovGNSS().sample(t, _rng(8))
    steps = np.flatnonzero((np.diff(e, axis=0) != 0.0).any(axis=1)) + 1
    np.testing.assert_array_equal(steps, np.arange(3, 900, 3))


def test_frame_on_an_epoch_gets_that_epochs_fix() -> None:
    # A 25 Hz receiver at 25 fps: every frame is an epoch, so every frame has a new fix. In
    # floats, floor((k / 25) * 25) < k for k = 29, 57, 58, ... - without the epoch tolerance
    # those frames would repeat the previous fix.
    t = np.arange(2000) / 25.0
    gnss = GaussMarkovGNSS(rate_hz=25.0)
    np.testing.assert_allclose(gnss.fix_times(t), t, atol=1e-12)
    e = gnss.sample(t, _rng(12))
    assert (np.diff(e, axis=0) != 0.0).all()


@pytest.mark.parametrize(
    ("rate_hz", "latency_s", "phase_s", "fps"),
    [
        (10.0, 0.0, 0.0, 30.0),
        (5.0, 0.25, 0.03, 30.0),
        (8.0, 0.1, 0.0, 29.97),
        (10.0, 0.0, 0.0, 24.0),
    ],
)
def test_zero_order_hold_holds_the_latest_delivered_fix(
    rate_hz: float, latency_s: float, phase_s: float, fps: float
) -> None:
    gnss = GaussMarkovGNSS(rate_hz=rate_hz, latency_s=latency_s, phase_s=phase_s)
    t = np.arange(600) / fps
    e = gnss.sample(t, _rng(9))
    epochs = gnss.fix_times(t)
    period = 1.0 / rate_hz
    # The held fix has been delivered (epoch + latency <= t) and is the latest one.
    assert (epochs + latency_s <= t + 1e-9).all()
    assert (epochs + latency_s + period > t).all()
    # Epochs sit on the receiver grid phase + j / rate and advance one period at a time.
    np.testing.assert_allclose(np.diff(np.unique(epochs)), period, rtol=1e-9)
    np.testing.assert_allclose((epochs - phase_s) * rate_hz, np.round((epochs - phase_s) * rate_hz))
    # The error is piecewise constant: it changes exactly where the held fix changes.
    changes = (np.diff(e, axis=0) != 0.0).any(axis=1)
    np.testing.assert_array_equal(changes, np.diff(epochs) != 0.0)


def test_measure_holds_the_truth_too() -> None:
    # A target moving east at 8 m/s: the measurement is the truth at the fix epoch plus the
    # fix error, so the 10 Hz hold lags the truth by up to 0.1 s * 8 m/s (+ latency).
    gnss = GaussMarkovGNSS(latency_s=0.05)
    t = np.arange(300) / 30.0
    truth = np.column_stack((8.0 * t, np.zeros_like(t), np.full_like(t, 2.0)))
    z = measure(truth, t, gnss, _rng(10))
    e = gnss.sample(t, _rng(10))
    epochs = gnss.fix_times(t)
    # Epochs before t = 0 take the first frame's position (np.interp clamps).
    expected_x = 8.0 * np.maximum(epochs, 0.0)
    np.testing.assert_allclose(z[:, 0] - e[:, 0], expected_x, atol=1e-9)
    np.testing.assert_allclose(z[:, 1:] - e[:, 1:], truth[:, 1:], atol=1e-12)
    lag = truth[:, 0] - (z[:, 0] - e[:, 0])
    assert lag.max() <= 8.0 * (0.1 + 0.05) + 1e-9


def test_measure_with_white_noise_adds_the_sample() -> None:
    t = np.arange(100) / 30.0
    truth = _rng(0).normal(size=(100, 3))
    model = WhiteNoise((0.1, 0.2, 0.3))
    np.testing.assert_array_equal(
        measure(truth, t, model, _rng(11)), truth + model.sample(t, _rng(11))
    )


def test_models_satisfy_the_protocol() -> None:
    assert isinstance(WhiteNoise(1.0), PositionNoise)
    assert isinstance(GaussMarkovGNSS(), PositionNoise)


# --- arbitrary times (hypothesis) ---------------------------------------------------------


@settings(max_examples=50, deadline=None)
@given(
    start=st.floats(min_value=-1e4, max_value=1e4),
    n=st.integers(min_value=0, max_value=500),
    fps=st.floats(min_value=1.0, max_value=240.0),
    rate=st.floats(min_value=0.5, max_value=25.0),
    latency=st.floats(min_value=0.0, max_value=1.0),
    seed=st.integers(min_value=0, max_value=2**32 - 1),
)
def test_hold_is_piecewise_constant_for_any_clock(
    start: float, n: int, fps: float, rate: float, latency: float, seed: int
) -> None:
    gnss = GaussMarkovGNSS(rate_hz=rate, latency_s=latency)
    t = start + np.arange(n) / fps
    e = gnss.sample(t, _rng(seed))
    assert e.shape == (n, 3) and np.isfinite(e).all()
    epochs = gnss.fix_times(t)
    same = np.diff(epochs) == 0.0
    assert (np.diff(e, axis=0)[same] == 0.0).all()
    assert (epochs <= t - latency + 1e-6 / rate).all()


# --- validation ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("factory", "field"),
    [
        (lambda: WhiteNoise(-0.1), "sigma"),
        (lambda: WhiteNoise((1.0, -1.0, 1.0)), "sigma"),
        (lambda: WhiteNoise((1.0, 1.0)), "sigma"),
        (lambda: WhiteNoise(float("nan")), "sigma"),
        (lambda: GaussMarkovGNSS(sigma_markov=-1.0), "sigma_markov"),
        (lambda: GaussMarkovGNSS(sigma_white=(0.1, 0.1, -0.1)), "sigma_white"),
        (lambda: GaussMarkovGNSS(tau_s=0.0), "tau_s"),
        (lambda: GaussMarkovGNSS(tau_s=(60.0, 60.0, -1.0)), "tau_s"),
        (lambda: GaussMarkovGNSS(rate_hz=0.0), "rate_hz"),
        (lambda: GaussMarkovGNSS(rate_hz=-10.0), "rate_hz"),
        (lambda: GaussMarkovGNSS(latency_s=-0.01), "latency_s"),
        (lambda: GaussMarkovGNSS(phase_s=float("inf")), "phase_s"),
    ],
)
def test_bad_params_raise_naming_the_field(factory: object, field: str) -> None:
    with pytest.raises(ValueError, match=f"'{field}'"):
        factory()  # type: ignore[operator]


def test_negative_sigma_message() -> None:
    with pytest.raises(ValueError, match=r"^'sigma' must be >= 0: -0\.1$"):
        WhiteNoise(-0.1)


def test_bad_call_arguments_raise() -> None:
    gnss = GaussMarkovGNSS()
    with pytest.raises(ValueError, match="'t'"):
        gnss.sample(np.zeros((3, 2)), _rng())
    with pytest.raises(ValueError, match="'t'"):
        gnss.sample([0.0, float("nan")], _rng())
    with pytest.raises(ValueError, match="'true_positions'"):
        measure(np.zeros((4, 3)), np.arange(5.0), gnss, _rng())
    with pytest.raises(ValueError, match="'true_positions'"):
        measure(np.zeros((5, 2)), np.arange(5.0), gnss, _rng())
    with pytest.raises(ValueError, match="'t' must be strictly increasing"):
        measure(np.zeros((3, 3)), [0.0, 0.25, 0.15], gnss, _rng())


def test_empty_times() -> None:
    assert GaussMarkovGNSS().sample(np.zeros(0), _rng()).shape == (0, 3)
    assert WhiteNoise(1.0).sample(np.zeros(0), _rng()).shape == (0, 3)

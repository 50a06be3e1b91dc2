"""Tests of the receiver fit to PX4 logs (``uavcine.sources.gnss_fit``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from uavcine.sources.gnss_fit import fit_log, main, tau_for_variance_ratio
from uavcine.sources.sensors import PX4_FIT, RECEIVERS, GaussMarkovGNSS

PX4 = Path(__file__).parent / "data" / "flightlogs" / "px4"


def test_tau_inverts_the_expected_variance() -> None:
    for ratio in (0.01, 0.3, 0.9):
        tau = tau_for_variance_ratio(ratio, 60.0)
        x = tau / 60.0
        assert 1 - 2 * x + 2 * x * x * -math.expm1(-1 / x) == pytest.approx(ratio, rel=1e-6)
    assert tau_for_variance_ratio(0.0, 5.0) == math.inf
    assert tau_for_variance_ratio(1.0, 5.0) == 0.0


def test_tau_recovers_a_simulated_receiver() -> None:
    # Many 60 s stretches of a tau = 100 s receiver: the mean sample variance over the span
    # gives tau back (within the spread of 400 stretches).
    gm = GaussMarkovGNSS(sigma_markov=1.0, tau_s=100.0, sigma_white=0.0, rate_hz=5.0)
    t = np.arange(300) / 5.0
    rng = np.random.default_rng(0)
    var = np.mean([np.var(gm.sample(t, rng)[:, 0]) for _ in range(400)])
    assert tau_for_variance_ratio(float(var), float(t[-1])) == pytest.approx(100.0, rel=0.2)


def test_fit_of_the_real_log() -> None:
    fit = fit_log(PX4 / "sample_log_small.ulg")
    assert fit["system"] == "CUBEPILOT_CUBEORANGE"
    assert fit["fixes"] == 32
    assert fit["rate_hz"] == pytest.approx(5.0, rel=1e-3)
    assert fit["latency_s"] == pytest.approx(0.11)
    assert fit["proxy"] == "fix - mean (vehicle at rest)"
    np.testing.assert_allclose(fit["sigma_m"], [1.988, 1.988, 5.883], atol=1e-3)
    assert max(fit["sigma_white_m"][:2]) < 0.03  # centimetres from fix to fix
    assert min(fit["autocorrelation_lag1"]) > 0.85
    tau_e, tau_n, _ = fit["tau_s"]
    assert 20.0 < tau_n < tau_e < 250.0
    # The preset is that fit.
    assert PX4_FIT.rate_hz == 5.0 and PX4_FIT.latency_s == 0.11
    sigma_markov = np.asarray(PX4_FIT.sigma_markov)  # stored as three floats
    assert sigma_markov[0] == pytest.approx(fit["sigma_m"][0], abs=0.01)
    assert np.asarray(PX4_FIT.tau_s)[0] == pytest.approx(math.sqrt(tau_e * tau_n), rel=0.02)
    assert RECEIVERS["px4-fit"] is PX4_FIT


def test_fit_of_the_simulated_log_uses_the_ekf() -> None:
    fit = fit_log(PX4 / "sample_px4_events.ulg")
    assert fit["system"] == "PX4_SITL"
    assert fit["proxy"] == "fix - EKF (vehicle_global_position)"
    assert fit["rate_hz"] == pytest.approx(19.23, rel=1e-2)


def test_cli(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(PX4 / "sample_appended_multiple.ulg")]) == 2
    assert "no vehicle_gps_position" in capsys.readouterr().err
    assert main([]) == 2
    assert main([str(PX4 / "sample_log_small.ulg")]) == 0
    assert '"rate_hz": 5.0' in capsys.readouterr().out

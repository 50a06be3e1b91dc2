"""Tests of uavcine.estimation.online: the scalar estimators equal the batch ones."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavcine.estimation import estimators
from uavcine.estimation.estimators import ESTIMATORS, estimate
from uavcine.estimation.exceedance import disk_exceedance_one
from uavcine.estimation.failure import disk_exceedance
from uavcine.estimation.names import parse_estimator
from uavcine.estimation.online import (
    DEFAULT_Q_CA,
    DEFAULT_Q_CV,
    ONLINE_NAMES,
    make_online,
    online_parameters,
)


@pytest.mark.parametrize("name", ["kf-cv", "kf-ca", "kf-cv-ss", "polyfit-3", "polyfit-9"])
@pytest.mark.parametrize("sigma", [0.25, (0.1, 0.3, 0.6)])
def test_scalar_estimators_equal_the_batch(name: str, sigma: float | tuple[float, ...]) -> None:
    rng = np.random.default_rng(5)
    t = np.arange(600) / 30.0
    true = np.stack([8 * t + np.sin(t), 2 * np.cos(0.3 * t), 0.1 * t], axis=-1)
    z = true + np.asarray(sigma) * rng.standard_normal(true.shape)
    spec = parse_estimator(name)
    assert spec is not None
    batch = estimate(spec, z[None], 30.0, sigma)
    online = make_online(name, 30.0, sigma)  # type: ignore[arg-type]
    assert online is not None
    pos, var = [], []
    for k in range(len(z) - 1):
        ready = online.update(*(float(v) for v in z[k]))
        if k >= 2:
            assert ready
            pos.append((online.pe, online.pn, online.pu))
            var.append(online.var)
    np.testing.assert_allclose(pos, batch.position[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(var, batch.variance, rtol=1e-9)
    online.reset()
    assert not online.ready and math.isnan(online.pe)


def test_parse_estimator() -> None:
    assert parse_estimator("lookahead") is None
    spec = parse_estimator("polyfit-5")
    assert spec is not None and spec.window == 5
    with pytest.raises(ValueError, match="unknown 'kalman'"):
        parse_estimator("kalman")
    with pytest.raises(ValueError, match="3 <= N"):
        parse_estimator("polyfit-2")


@pytest.mark.parametrize(
    ("mean", "cov", "radius"),
    [
        ((3.0, -4.0), (9.0, 0.0, 9.0), 5.0),
        ((0.0, 0.0), (1e-6, 0.0, 1e-6), 1.0),
        ((30.0, 160.0), (400.0, 0.0, 400.0), 170.0),
        ((0.2, 0.1), (42.5, 0.0, 42.5), 49.6),
        ((1.0, 1.0), (4.0, 0.0, 4.0), 0.0),
    ],
)
def test_scalar_disk_exceedance(
    mean: tuple[float, float], cov: tuple[float, float, float], radius: float
) -> None:
    c11, c12, c22 = cov
    want = float(disk_exceedance(mean, [[c11, c12], [c12, c22]], radius))
    got = disk_exceedance_one(*mean, c11, c12, c22, radius)
    assert got == pytest.approx(want, rel=0, abs=1e-12)


def test_scalar_disk_exceedance_over_random_cases() -> None:
    rng = np.random.default_rng(0)
    worst = 0.0
    for i in range(3000):
        r = 10 ** rng.uniform(0, 3)
        s = r * 10 ** rng.uniform(-3, 1)
        a = r * rng.uniform(0, 2) if i % 2 else r * (1 + rng.normal(0, 0.01))
        want = float(disk_exceedance((a, 0.0), [[s * s, 0.0], [0.0, s * s]], r))
        worst = max(worst, abs(disk_exceedance_one(0.0, a, s * s, 0.0, s * s, r) - want))
    assert worst < 1e-12


def test_the_online_copies_equal_the_batch_constants() -> None:
    """online.py repeats a few batch constants and recursions (to import no scipy)."""
    assert (DEFAULT_Q_CV, DEFAULT_Q_CA) == (estimators.DEFAULT_Q_CV, estimators.DEFAULT_Q_CA)
    assert set(ONLINE_NAMES) == set(ESTIMATORS) - {"paper"}
    for name in ONLINE_NAMES:
        par = online_parameters(name)
        spec = ESTIMATORS[name]
        assert par is not None and par.kind == spec.kind
        if spec.kind == "polyfit":
            assert (par.window, par.degree) == (spec.window, spec.degree)
        else:
            assert (par.process_noise, par.steady_state) == (spec.q, spec.steady_state)
    # The Kalman recursion and the fits: test_scalar_estimators_equal_the_batch.

"""Estimators of q, their failure probability, and the closed-loop integration."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import ndtr
from scipy.stats import ncx2

from uavcine.estimation.estimators import ESTIMATORS, EstimatorSpec, estimate, polyfit_weights
from uavcine.estimation.failure import disk_exceedance
from uavcine.estimation.kalman import (
    ca_model,
    cv_model,
    fixed_gain_filter,
    kalman_filter,
    riccati,
    steady_state_gain,
)
from uavcine.experiments.evaluation import EvaluationConfig
from uavcine.experiments.metrics import roc_auc
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import SimulationConfig, simulate_estimators, simulate_variants
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType

FPS = 30.0


def _ca_target(rng: np.random.Generator, c: int = 4, n: int = 600) -> np.ndarray:
    """Constant-acceleration targets (C, N, 3) [m]: p0 + v0 t + a t^2 / 2."""
    t = np.arange(n) / FPS
    p0 = rng.normal(size=(c, 1, 3)) * 100
    v0 = rng.normal(size=(c, 1, 3)) * 5
    a = rng.normal(size=(c, 1, 3))
    return p0 + v0 * t[None, :, None] + 0.5 * a * t[None, :, None] ** 2


# --- Kalman filters ---------------------------------------------------------------------------


def test_ca_filter_tracks_a_constant_acceleration_target():
    rng = np.random.default_rng(0)
    truth = _ca_target(rng)
    sigma = 0.2
    z = truth + sigma * rng.standard_normal(truth.shape)
    pred, var = kalman_filter(z, FPS, sigma, model="ca", process_noise=0.001)
    err = pred[:, 300:-1, :, 0] - truth[:, 301:]  # after the start-up, x_{k+1|k} vs p_{k+1}
    rmse = float(np.sqrt(np.mean(err**2)))
    # Far below the measurement noise and the ULM predictor's sqrt(5) sigma = 0.45 m.
    assert rmse < 0.3 * sigma
    # The filter's own predicted variance describes its error (the model is right here): the
    # normalised squared error averages ~1 (0.8-1.25 allows for the correlation over time).
    nees = np.mean(err**2 / var[300:-1, None, :, 0, 0].transpose(1, 0, 2))
    assert 0.8 < nees < 1.25


def test_cv_filter_lags_an_accelerating_target_more_than_ca():
    rng = np.random.default_rng(1)
    truth = _ca_target(rng)
    z = truth + 0.2 * rng.standard_normal(truth.shape)
    errs = {}
    for model, q in (("cv", 0.3), ("ca", 0.1)):
        pred, _ = kalman_filter(z, FPS, 0.2, model=model, process_noise=q)
        errs[model] = np.sqrt(np.mean((pred[:, 300:-1, :, 0] - truth[:, 301:]) ** 2))
    assert errs["ca"] < errs["cv"]


@pytest.mark.parametrize(("model", "q", "sigma"), [("cv", 0.3, 0.25), ("ca", 0.1, 0.05)])
def test_steady_state_gain_is_the_limit_of_the_riccati_recursion(model, q, sigma):
    f, qm = (cv_model if model == "cv" else ca_model)(FPS, q)
    r = sigma**2
    k_inf, p_inf = steady_state_gain(f, qm, r)
    n = f.shape[0]
    gain, p_pred = riccati(f, qm, r, np.eye(n) * 10.0, 5000)
    np.testing.assert_allclose(gain[-1, 0], k_inf, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(p_pred[-1, 0], p_inf, rtol=1e-9, atol=1e-15)
    # and it is a fixed point of one predict/update step: P = F (P - K H P) F' + Q
    h = np.zeros((1, n))
    h[0, 0] = 1.0
    p_upd = p_inf - np.outer(k_inf, h @ p_inf)
    np.testing.assert_allclose(f @ p_upd @ f.T + qm, p_inf, rtol=1e-9, atol=1e-15)


@pytest.mark.parametrize(("model", "q", "r"), [("cv", 0.3, [0.0625]), ("ca", 0.1, [0.0025, 0.36])])
def test_riccati_equals_the_plain_recursion_bit_for_bit(model, q, r):
    # riccati stops iterating once P_{k+1|k} repeats bit for bit: the same bits as iterating
    # every step (an independent copy of the recursion), long after it has converged.
    f, qm = (cv_model if model == "cv" else ca_model)(FPS, q)
    n, ra, steps = f.shape[0], np.asarray(r), 3000
    p = np.broadcast_to(np.eye(n) * 10.0, (ra.size, n, n)).copy()
    gains, covs = [], []
    eye = np.eye(n)
    for _ in range(steps):
        pp = f @ p @ f.T + qm
        covs.append(pp)
        kk = pp[:, :, 0] / (pp[:, 0, 0] + ra)[:, None]
        gains.append(kk)
        ikh = eye - kk[:, :, None] * eye[0]
        p = ikh @ pp @ ikh.transpose(0, 2, 1) + ra[:, None, None] * (kk[:, :, None] * kk[:, None])
    covs.append(f @ p @ f.T + qm)
    gain, p_pred = riccati(f, qm, ra, np.eye(n) * 10.0, steps)
    assert np.array_equal(gain.view(np.int64), np.array(gains).view(np.int64))
    assert np.array_equal(p_pred.view(np.int64), np.array(covs).view(np.int64))
    assert np.array_equal(p_pred[-1], p_pred[-2])  # it did converge: the shortcut was taken


def test_steady_state_filter_equals_the_time_varying_one_after_convergence():
    rng = np.random.default_rng(2)
    truth = _ca_target(rng, n=900)
    z = truth + 0.25 * rng.standard_normal(truth.shape)
    for model in ("cv", "ca"):
        a, va = kalman_filter(z, FPS, 0.25, model=model, process_noise=0.3)
        b, vb = kalman_filter(z, FPS, 0.25, model=model, process_noise=0.3, steady_state=True)
        ok = ~np.isnan(a)
        assert np.array_equal(ok, ~np.isnan(b))
        np.testing.assert_allclose(b[ok], a[ok], rtol=0, atol=1e-6)
        np.testing.assert_allclose(vb[2:], va[2:], rtol=1e-6)


def test_fixed_gain_iir_filter_equals_the_recursion():
    # The lfilter form of the constant-gain filter against the plain recursion (the private
    # kernel: the public steady-state filter enters it after the warm-up).

    rng = np.random.default_rng(3)
    z = rng.normal(size=(3, 400, 3)).cumsum(axis=1) + 1000.0
    f, qm = ca_model(FPS, 0.1)
    k, _ = steady_state_gain(f, qm, 0.04)
    x = rng.normal(size=(3, 3, 3))
    start = 7
    out = fixed_gain_filter(z, x, start, f, np.stack([k] * 3))
    ref = np.empty_like(out)
    ref[:, 0] = x @ f.T
    for kk in range(start + 1, z.shape[1]):
        xp = x @ f.T
        x = xp + k * (z[:, kk] - xp[..., 0])[..., None]  # x = F x + K (z - H F x)
        ref[:, kk - start] = x @ f.T
    np.testing.assert_allclose(out, ref, rtol=1e-10, atol=1e-7)


def test_ca_filter_first_prediction_is_the_papers():
    rng = np.random.default_rng(4)
    z = rng.normal(size=(2, 10, 3))
    pred, _ = kalman_filter(z, FPS, 0.3, model="ca", process_noise=0.1)
    np.testing.assert_allclose(pred[:, 2, :, 0], 3 * z[:, 2] - 3 * z[:, 1] + z[:, 0], atol=1e-9)
    assert np.isnan(pred[:, :2]).all()


def test_filter_with_zero_noise_follows_the_measurements():
    truth = _ca_target(np.random.default_rng(5), n=100)
    pred, var = kalman_filter(truth, FPS, 0.0, model="ca", process_noise=0.1)
    np.testing.assert_allclose(pred[:, 2:-1, :, 0], truth[:, 3:], atol=1e-6)
    assert np.isfinite(var[2:]).all()


# --- Polynomial fits ----------------------------------------------------------------------


def test_polyfit_weights():
    w, wv = polyfit_weights(3)
    np.testing.assert_allclose(w, [3, -3, 1], atol=1e-12)
    np.testing.assert_allclose(wv, [2.5, -4.0, 1.5], atol=1e-12)  # slope of the quadratic at +1
    w2, _ = polyfit_weights(2, 1)
    np.testing.assert_allclose(w2, [2, -1], atol=1e-12)  # uniform linear motion
    for k in (3, 5, 9):
        w, _ = polyfit_weights(k)
        assert w.sum() == pytest.approx(1.0)  # a constant is predicted exactly
    with pytest.raises(ValueError, match="'window' must be >= degree"):
        polyfit_weights(2, 2)


@pytest.mark.parametrize("window", [3, 5, 9])
def test_polyfit_predicts_a_quadratic_exactly(window):
    truth = _ca_target(np.random.default_rng(6), n=60)
    est = estimate(EstimatorSpec("polyfit", window=window), truth, FPS, 0.1)
    np.testing.assert_allclose(est.position, truth[:, 3:], atol=1e-6)
    w, _ = polyfit_weights(window)
    assert est.variance[-1, 0] == pytest.approx(0.01 * float(w @ w))
    assert est.variance.shape == (57, 3)


def test_estimator_spec_validation():
    with pytest.raises(ValueError, match="'kind' must be one of"):
        EstimatorSpec("nope")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="'window' must be >= degree"):
        EstimatorSpec("polyfit", window=2)
    with pytest.raises(ValueError, match="'process_noise' must be >= 0"):
        EstimatorSpec("kalman-ca", process_noise=-1.0)
    assert EstimatorSpec("kalman-cv").params() == {
        "kind": "kalman-cv",
        "process_noise": 0.3,
        "steady_state": False,
    }
    with pytest.raises(ValueError, match="'paper' estimator"):
        estimate(ESTIMATORS["paper"], np.zeros((1, 5, 3)), FPS, 0.1)


# --- Failure probability --------------------------------------------------------------------


def test_disk_exceedance_isotropic_is_the_noncentral_chi_square():
    rng = np.random.default_rng(7)
    n = 3000
    r = rng.uniform(0.2, 5.0, n)
    s = r * np.exp(rng.uniform(np.log(1e-3), np.log(3.0), n))  # narrow to wide
    mean = rng.normal(size=(n, 2)) * r[:, None]
    cov = s[:, None, None] ** 2 * np.eye(2)
    ref = ncx2.sf(r**2 / s**2, 2, (mean**2).sum(-1) / s**2)  # Marcum Q_1(|m|/s, R/s)
    np.testing.assert_allclose(disk_exceedance(mean, cov, r), ref, atol=1e-12)
    # The anisotropic code path at (almost) isotropic covariances: 1e-5 relative anisotropy.
    cov2 = cov.copy()
    cov2[:, 0, 0] *= 1 + 1e-5
    np.testing.assert_allclose(disk_exceedance(mean, cov2, r), ref, atol=1e-4)


def _disk_probability_by_grid(mean, cov, radius, n=1200):
    """P(|X| <= R) by brute force: the density summed on a fine polar grid over the disk."""
    r = (np.arange(n) + 0.5) / n * radius
    t = (np.arange(n) + 0.5) / n * 2 * np.pi
    rg, tg = np.meshgrid(r, t, indexing="ij")
    x = np.stack([rg * np.cos(tg), rg * np.sin(tg)], -1) - mean
    q = np.einsum("...i,ij,...j->...", x, np.linalg.inv(cov), x)
    density = np.exp(-q / 2) / (2 * np.pi * np.sqrt(np.linalg.det(cov)))
    return float((density * rg).sum() * (radius / n) * (2 * np.pi / n))


def test_disk_exceedance_anisotropic_against_brute_force():
    rng = np.random.default_rng(8)
    for _ in range(3):
        a = rng.normal(size=(2, 2))
        cov = a @ a.T * rng.uniform(0.01, 0.5)
        cov[0, 0] += rng.uniform(0.0, 0.5)
        mean = rng.normal(size=2)
        radius = rng.uniform(0.5, 2.0)
        p = float(disk_exceedance(mean, cov, radius))
        assert p == pytest.approx(1 - _disk_probability_by_grid(mean, cov, radius), abs=2e-5)
    # and once against Monte Carlo, an independent check of the brute force too
    mean, cov, radius = np.array([0.6, -0.3]), np.array([[0.3, 0.12], [0.12, 0.08]]), 1.0
    x = rng.multivariate_normal(mean, cov, size=1_000_000)
    mc = float(np.mean(np.hypot(x[:, 0], x[:, 1]) > radius))
    assert float(disk_exceedance(mean, cov, radius)) == pytest.approx(mc, abs=2e-3)


def test_disk_exceedance_extreme_anisotropy_converges():
    # sigma 0.004 across, 0.8 along: the pieces of the integral split where the Gaussian's
    # axis crosses the edge, so 64 nodes agree with 512.
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(50):
        th = rng.uniform(0, np.pi)
        rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        cov = rot @ np.diag([0.8, 0.004]) ** 2 @ rot.T
        mean, radius = rng.normal(size=2), rng.uniform(0.3, 2.0)
        p64 = disk_exceedance(mean, cov, radius)
        p512 = disk_exceedance(mean, cov, radius, nodes=512)
        worst = max(worst, abs(float(p64 - p512)))
    assert worst < 1e-5


def test_disk_exceedance_edge_cases_and_rotation_invariance():
    assert disk_exceedance([0.3, 0.0], np.eye(2), 0.0) == 1.0  # R = 0: any motion fails
    zero = np.zeros((2, 2))
    assert disk_exceedance([0.5, 0.0], zero, 1.0) == pytest.approx(0.0, abs=1e-6)  # inside
    assert disk_exceedance([1.5, 0.0], zero, 1.0) == 1.0  # deterministic, outside
    line = np.diag([1.0, 0.0])  # a line: the 1-D answer
    assert disk_exceedance([0.5, 0.0], line, 1.0) == pytest.approx(1 - (ndtr(0.5) - ndtr(-1.5)))
    assert disk_exceedance([0.0, 0.0], [[4.0, 0], [0, 4.0]], 2.0) == pytest.approx(np.exp(-0.5))
    # Rotating the mean and the covariance together changes nothing.
    rng = np.random.default_rng(9)
    a = rng.normal(size=(2, 2))
    cov, mean = a @ a.T * 0.3, np.array([0.8, -0.4])
    th = 0.7
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    p1 = disk_exceedance(mean, cov, 1.1)
    p2 = disk_exceedance(rot @ mean, rot @ cov @ rot.T, 1.1)
    assert p1 == pytest.approx(p2, abs=1e-9)
    assert disk_exceedance(np.zeros((4, 5, 2)), np.eye(2), np.ones((4, 5))).shape == (4, 5)


# --- In the closed loop -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def loop_data():
    cfg = EvaluationConfig(synthetic=3, duration_s=8.0, tracks=())
    clips = cfg.clips()
    positions = np.stack([c.position for c in clips])
    z_target, z_uav, _ = cfg.noise(clips)
    return positions, z_target, z_uav


def test_paper_estimator_reproduces_simulate_variants(loop_data):
    p, zt, zu = loop_data
    sigma = 0.3
    for motion in (MotionType.CHASE, MotionType.FLYBY):
        m = protocol_motion(motion, 8.0)
        args = (p, p + sigma * zt, sigma * zu, m, ShotType.CU.coverage)
        v = simulate_variants(*args, SimulationConfig(), [("causal", "geometric")])
        ests = {"paper": ESTIMATORS["paper"], "polyfit-3": ESTIMATORS["polyfit-3"]}
        out = simulate_estimators(*args, SimulationConfig(), ests, sigma=sigma)
        paper = out["paper"]
        # Bit for bit: the same q, geometry and labels as the paper's rule.
        assert np.array_equal(paper.result.f_max, v.f_max["causal"])
        assert np.array_equal(paper.result.predicted_failure, v.base.predicted_failure)
        assert np.array_equal(paper.result.failure, v.base.failure)
        assert np.array_equal(paper.result.camera_position, v.base.camera_position)
        # The paper's q is the 3-point constant-acceleration fit's.
        np.testing.assert_allclose(out["polyfit-3"].result.f_max, paper.result.f_max, rtol=1e-8)
        np.testing.assert_allclose(out["polyfit-3"].p_fail, paper.p_fail, atol=1e-9)
        assert np.array_equal(paper.ratio > 1, paper.result.predicted_failure | (paper.ratio > 1))


def test_oracle_probability_is_exact_without_uav_noise(loop_data):
    p, zt, _ = loop_data
    m = protocol_motion(MotionType.CHASE, 8.0)
    cfg = SimulationConfig(q_estimator="oracle", dynamics="teleport")  # where commanded
    out = simulate_estimators(
        p,
        p + 0.3 * zt,
        np.zeros_like(p),
        m,
        ShotType.CU.coverage,
        cfg,
        {"paper": ESTIMATORS["paper"]},
        sigma=0.3,
        uav_sigma=0.0,
    )["paper"]
    assert out.result.failure.any() and not out.result.failure.all()
    assert np.array_equal(out.p_fail > 0.5, out.result.failure)
    assert np.array_equal(out.result.predicted_failure, out.result.failure)


def test_kalman_estimators_in_the_loop(loop_data):
    p, zt, zu = loop_data
    m = protocol_motion(MotionType.ORBIT, 8.0)
    args = (p, p + 0.3 * zt, 0.3 * zu, m, ShotType.CU.coverage, SimulationConfig())
    ests = {k: ESTIMATORS[k] for k in ("paper", "kf-cv", "kf-ca")}
    out = simulate_estimators(*args, ests, sigma=0.3)
    base = out["paper"].result.failure
    for e in out.values():
        assert e.result.failure is base or np.array_equal(e.result.failure, base)  # ULM placement
        assert e.p_fail.shape == base.shape and ((e.p_fail >= 0) & (e.p_fail <= 1)).all()
    rmse = {k: np.sqrt(np.mean(e.prediction_error**2)) for k, e in out.items()}
    assert rmse["kf-cv"] < 0.5 * rmse["paper"] and rmse["kf-ca"] < 0.5 * rmse["paper"]
    auc = {k: roc_auc(e.p_fail, e.result.failure) for k, e in out.items()}
    assert auc["kf-cv"] > auc["paper"] and auc["kf-ca"] > auc["paper"]
    # Placed by its own prediction, an estimator's q is 0: Eq (1) never predicts a failure.
    own = simulate_estimators(
        *args, {"kf-ca": ESTIMATORS["kf-ca"]}, sigma=0.3, placement="estimator"
    )
    e = own["kf-ca"]
    assert not e.result.predicted_failure.any()
    np.testing.assert_allclose(e.q, 0.0, atol=1e-8)
    assert e.result.failure.mean() < base.mean()  # better placement, fewer failures
    with pytest.raises(ValueError, match="'placement' must be one of"):
        simulate_estimators(*args, ests, sigma=0.3, placement="nope")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="'p_threshold' must be in"):
        simulate_estimators(*args, ests, sigma=0.3, p_threshold=1.0)


def test_disk_exceedance_far_from_the_circle_is_0_or_1_without_overflow() -> None:
    """scipy's ncx2.sf(7e-9, 2, 789) overflows; far cases are 0 or 1 outright, and the shortcut
    agrees with the exact value just inside its range."""
    from uavcine.estimation.failure import FAR, disk_exceedance

    iso = np.eye(2)
    assert disk_exceedance([28.1, 0.0], iso, 7e-9) == 1.0  # a reach cut to ~0 px
    assert disk_exceedance([0.0, 0.0], iso, FAR + 0.01) == 0.0
    aniso = np.array([[4.0, 1.0], [1.0, 1.0]])
    assert disk_exceedance([100.0, 0.0], aniso, 2.0) == 1.0
    near = disk_exceedance([0.0, 0.0], iso, FAR - 0.01)  # computed: exp(-R^2 / 2)
    assert near == pytest.approx(np.exp(-0.5 * (FAR - 0.01) ** 2), rel=1e-6)

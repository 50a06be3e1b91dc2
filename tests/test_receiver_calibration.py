"""The receiver-aware filter (estimation.fixes_filter) and P(failure) under real receivers
(experiments.receiver_reliability): the filter's variances against Monte Carlo, the ECE against
the reliability diagram, and the calibration before and after."""

from __future__ import annotations

import numpy as np
import pytest

from uavcine.estimation.fixes_filter import correlated_error, kalman_cv_fixes
from uavcine.estimation.kalman import kalman_filter
from uavcine.experiments import receiver_reliability as rr
from uavcine.experiments.reliability import reliability


def test_with_a_fix_every_frame_it_is_the_per_frame_filter() -> None:
    rng = np.random.default_rng(0)
    n = 600
    z = np.cumsum(rng.standard_normal((2, n, 3)) * 0.1, axis=1)
    ref, ref_var = kalman_filter(z, 30.0, 0.3, model="cv", process_noise=0.3)
    run = kalman_cv_fixes(
        z,
        30.0,
        new_fix=np.ones(n, bool),
        lag_s=np.zeros(n),
        sigma_white=0.3,
        process_noise=0.3,
    )
    # Different start-ups, the same filter once they are forgotten (after 10 s).
    np.testing.assert_allclose(run.predicted[:, 300:], ref[:, 300:], atol=1e-6)
    np.testing.assert_allclose(run.variance[300:], ref_var[300:, :, 0, 0], rtol=1e-6)


@pytest.mark.parametrize("markov", [0.0, 1.0])
def test_its_variances_are_those_of_its_errors_on_held_late_fixes(markov: float) -> None:
    """Monte Carlo: constant-velocity riders with white acceleration (q = 0.3), fixes at 5 Hz
    delivered 0.11 s late and held, white error 0.2 m, and a Gauss-Markov error of 1 m
    (tau 30 s, the state the filter adds): the filter's predicted variance and step
    covariance are the errors' own."""
    fps, n, c, q = 30.0, 450, 4000, 0.3
    rng = np.random.default_rng(1)
    dt = 1.0 / fps
    # Exact discretisation of white acceleration per axis (one axis suffices).
    chol = np.linalg.cholesky(q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]))
    x = np.zeros((c, 2))
    x[:, 1] = rng.normal(0, 5, c)
    truth = np.empty((c, n))
    for k in range(n):
        truth[:, k] = x[:, 0]
        x = x @ np.array([[1.0, dt], [0.0, 1.0]]).T + rng.standard_normal((c, 2)) @ chol.T
    t = np.arange(n) / fps
    epoch = np.floor((t - 0.11) * 5.0 + 1e-6) / 5.0
    new = np.concatenate([[True], np.diff(epoch) > 0])
    # The truth at the (earlier) epoch: linear interpolation, frames before 0 clamp.
    at_epoch = np.stack([np.interp(epoch, t, row) for row in truth])
    fixes = int(new.sum())
    white = rng.standard_normal((c, fixes)) * 0.2
    # The correlated part at the fixes (5 Hz): AR(1) from its stationary distribution.
    phi = np.exp(-0.2 / 30.0)
    m = np.empty((c, fixes))
    m[:, 0] = rng.standard_normal(c) * markov
    for j in range(1, fixes):
        m[:, j] = phi * m[:, j - 1] + rng.standard_normal(c) * markov * np.sqrt(1 - phi**2)
    held = (white + m)[:, np.cumsum(new) - 1]
    z = np.zeros((c, n, 3))
    z[..., 0] = at_epoch + held
    run = kalman_cv_fixes(
        z,
        fps,
        new_fix=new,
        lag_s=t - epoch,
        sigma_white=0.2,
        process_noise=q,
        markov_sigma=markov,
        markov_tau_s=30.0,
    )
    err = truth[:, 1:] - run.predicted[:, :-1, 0, 0]  # p_{k+1} - x_{k+1|k}
    late = slice(150, n - 1)
    np.testing.assert_allclose(np.var(err[:, late], axis=0), run.variance[late, 0], rtol=0.12)
    cov = np.mean(err[:, 151:] * err[:, 150:-1], axis=0)  # errors of consecutive predictions
    np.testing.assert_allclose(cov, run.step_covariance[151 : n - 1, 0], rtol=0.12)


def test_bad_schedules_are_refused() -> None:
    z = np.zeros((1, 4, 3))
    with pytest.raises(ValueError, match="frame 0"):
        kalman_cv_fixes(
            z, 30.0, new_fix=np.zeros(4, bool), lag_s=np.zeros(4), sigma_white=1, process_noise=1
        )
    with pytest.raises(ValueError, match="shape"):
        kalman_cv_fixes(
            z, 30.0, new_fix=np.ones(3, bool), lag_s=np.zeros(4), sigma_white=1, process_noise=1
        )


def test_the_correlated_error_counts_the_uav_only_where_it_moves_the_camera() -> None:
    alone = correlated_error(2.0, 60.0, 30.0)
    both = correlated_error(2.0, 60.0, 30.0, uav_markov=1.0, uav_tau_s=60.0, uav_white=0.5)
    np.testing.assert_allclose(both.variance, alone.variance + 1.0 + 0.25)
    np.testing.assert_array_equal(both.subject_variance, alone.variance)
    # A white UAV error read every frame (rate inf) does not carry over to the next frame.
    np.testing.assert_allclose(both.step_covariance - alone.step_covariance, np.exp(-1 / 1800))


def test_ece_is_the_reliability_diagram_s_weighted_gap() -> None:
    rng = np.random.default_rng(2)
    p = rng.uniform(0, 1, 5000)
    y = rng.uniform(0, 1, 5000) < p**1.5
    r = reliability(p, y, bins=10)
    full = r.counts > 0
    expected = np.sum(r.counts[full] / r.n * np.abs(r.predicted[full] - r.observed[full]))
    assert rr.ece(p, y) == pytest.approx(expected, abs=1e-12)
    assert rr.ece(p, rng.uniform(0, 1, 5000) < p) < 0.03  # calibrated draws


def test_the_receiver_aware_p_failure_is_calibrated_where_the_white_one_is_not() -> None:
    for drone, subject in (("px4-fit", "phone"), ("rtk", "rtk")):
        cfg = rr.tools_config(drone, subject, synthetic=4, duration_s=10.0)
        samples = rr.geometric_samples(cfg)
        before, after = (rr.calibration(*samples[m], boot=50) for m in rr.MODELS)
        assert before.ece > 0.05, (drone, subject, before.ece)
        assert after.ece < 0.02, (drone, subject, after.ece)
        assert after.ece_low <= after.ece <= after.ece_high
        # The same frames and failures either way: only P changes.
        np.testing.assert_array_equal(samples["before"][1], samples["after"][1])


def test_the_evaluation_s_p_failure_uses_the_receiver_aware_filter() -> None:
    from uavcine.experiments.evaluation import EvaluationConfig, run_evaluation
    from uavcine.loop.config import SimulationConfig
    from uavcine.model.motions import MotionType

    paper = SimulationConfig.from_params({"q_estimator": "kf-cv", "dynamics": "teleport"})
    # The tools' rule: conditioned on the box, so a few clips' slowly varying errors suffice
    # (the paper's rule counts each clip's whole offset: 4 clips are 4 draws of it).
    tools = SimulationConfig.from_params(
        {"q_estimator": "kf-cv", "dynamics": "teleport", "rule": "tracker", "tracker": "kcf"}
    )
    base = {"synthetic": 4, "duration_s": 10.0, "motions": (MotionType.CHASE,), "sigma_sweep": ()}
    for kw in (
        {"noise_model": "gnss", "sim": paper},
        {"noise_model": "gnss", "sim": tools},
        {"drone_receiver": "px4-fit", "subject_receiver": "phone", "sim": tools},
    ):
        doc = run_evaluation(EvaluationConfig(**(base | kw))).to_json()  # type: ignore[arg-type]
        summary = doc["p_failure"]["all"]  # type: ignore[index]
        assert summary["mean_p_failure"] == pytest.approx(summary["failure_rate"], abs=0.03), kw


def test_against_a_real_tracker_both_models_score_the_same_tracked_frames() -> None:
    from dataclasses import replace

    from uavcine.model.motions import MotionType
    from uavcine.model.shots import ShotType

    base = rr.tools_config("rtk", "phone", synthetic=1, duration_s=4.0)
    config = replace(
        base,
        sim=replace(base.sim, rule="paper", q_estimator="causal"),
        motions=(MotionType.LTS,),
        shots=(ShotType.LS,),
    )
    samples = rr.tracker_samples(config)
    (p0, y0, c0, g0), (p1, y1, c1, g1) = samples["before"], samples["after"]
    assert p0.size == p1.size > 90  # 4 s at 30 fps, less the judged-out first frames
    np.testing.assert_array_equal(y0, y1)
    np.testing.assert_array_equal(g0, g1)
    np.testing.assert_array_equal(c0, c1)
    assert ((p1 >= 0) & (p1 <= 1)).all() and not np.array_equal(p0, p1)
    cal = rr.calibration(p1, y1, c1, g1, boot=20)
    assert cal.clips == 1 and cal.model_rate == pytest.approx(float(np.mean(g1)))

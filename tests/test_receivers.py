"""Receiver presets (``sources.sensors.RECEIVERS``) as the evaluation's noise: the schema's
``drone_receiver`` / ``subject_receiver``, ``evaluate`` and ``validate-rules``."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from clirun import run_cli
from uavcine.experiments.evaluation import EvaluationConfig, run_evaluation
from uavcine.loop.params import PARAMS, check
from uavcine.loop.protocol import Clip, receiver_noise, unit_noise
from uavcine.model.motions import MotionType
from uavcine.sources.sensors import RECEIVERS, RTK, WHITE, GaussMarkovGNSS, measure
from uavcine.sources.synthetic import synthetic_cyclist


def _clips(n: int = 2, seconds: float = 6.0) -> list[Clip]:
    return [Clip(f"rider{k}", synthetic_cyclist(seconds, 30.0, seed=k).position) for k in range(n)]


def test_the_registry_has_the_issue_s_presets_and_the_schema_takes_its_names() -> None:
    assert {"px4-fit", "phone", "rtk", "white"} <= set(RECEIVERS)
    # RTK at ~2 cm per horizontal axis; white is the protocol's default noise, 0.25 m per axis.
    np.testing.assert_allclose(RTK.total_sigma()[:2], 0.0206, atol=5e-4)
    np.testing.assert_array_equal(WHITE.total_sigma(), [PARAMS["noise_sigma"].default] * 3)
    assert check("subject_receiver", "phone") == "phone"
    assert check("drone_receiver", None) is None
    with pytest.raises(ValueError, match="--subject-receiver: unknown 'gps'"):
        check("subject_receiver", "gps", where="--subject-receiver")


def test_white_step_variance_matches_its_draws() -> None:
    e = WHITE.sample(np.arange(100_000) / 30.0, np.random.default_rng(1))
    np.testing.assert_allclose(
        WHITE.frame_step_variance(30.0), np.var(np.diff(e, axis=0), 0), rtol=0.03
    )


def test_receiver_noise_is_each_receiver_s_draws_and_the_subject_s_hold_lag() -> None:
    clips = _clips()
    target, uav, lag = receiver_noise(clips, fps=30.0, subject="phone", drone="rtk", seed=3)
    t = np.arange(clips[0].position.shape[0]) / 30.0
    # An independent copy: the phone's 1 Hz fixes held, the truth at their epochs.
    held = replace(RECEIVERS["phone"], sigma_markov=0.0, sigma_white=0.0)
    for i, clip in enumerate(clips):
        exact = measure(clip.position, t, held, np.random.default_rng(0))
        np.testing.assert_allclose(lag[i], exact - clip.position, atol=1e-12)
    # Held at 1 Hz: 30 equal frames of error, and a lag of up to a second of riding.
    assert (target[0, 1:30] == target[0, 0]).all() and (target[0, 30] != target[0, 29]).all()
    assert np.abs(lag).max() > 1.0
    # The RTK's error is centimetres, no lag on the UAV.
    assert np.abs(uav).max() < 0.2
    with pytest.raises(ValueError, match="'drone_receiver' must be one of"):
        receiver_noise(clips, fps=30.0, subject="phone", drone="gps", seed=3)


def test_the_white_preset_is_the_protocol_s_default_noise() -> None:
    clips = _clips()
    z_t, z_u, lag = unit_noise(clips, fps=30.0, noise_model="white", seed=5)
    w_t, w_u, w_lag = receiver_noise(clips, fps=30.0, subject="white", drone="white", seed=5)
    np.testing.assert_array_equal(0.25 * z_t, w_t)
    np.testing.assert_array_equal(0.25 * z_u, w_u)
    assert not lag.any() and not w_lag.any()


def _config(**kw: object) -> EvaluationConfig:
    base: dict[str, object] = {
        "synthetic": 2,
        "duration_s": 6.0,
        "motions": (MotionType.CHASE,),
        "sigma_sweep": (),
    }
    return EvaluationConfig(**(base | kw))  # type: ignore[arg-type]


def test_an_evaluation_with_white_receivers_scores_as_the_default_noise() -> None:
    a = run_evaluation(_config()).to_json()
    b = run_evaluation(_config(drone_receiver="white", subject_receiver="white")).to_json()
    assert b["params"]["subject_receiver"] == "white"  # type: ignore[index]
    assert "subject_receiver" not in a["params"]  # type: ignore[operator]
    del b["params"]["drone_receiver"], b["params"]["subject_receiver"]  # type: ignore[attr-defined]
    # The receivers' run records its presets instead of a noise level and model.
    del a["params"]["noise_sigma_m"], a["params"]["noise_model"]  # type: ignore[attr-defined]
    assert a == b
    c = run_evaluation(_config(drone_receiver="px4-fit", subject_receiver="phone")).to_json()
    assert c["failure_rate"] != a["failure_rate"]


def test_receivers_go_together_and_have_no_noise_levels() -> None:
    with pytest.raises(ValueError, match="go together"):
        _config(subject_receiver="phone")
    with pytest.raises(ValueError, match="no noise levels"):
        _config(drone_receiver="rtk", subject_receiver="phone", sigma_sweep=(0.1,))


def test_evaluate_takes_the_receivers(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "e.json"
    args = ("evaluate", "--synthetic", "1", "--duration", "5", "--motion", "chase")
    code, _, err = run_cli(capsys, *args, "--drone-receiver", "rtk", "--json", str(out))
    assert code == 2 and "go together" in err and not out.exists()
    code, _, err = run_cli(
        capsys, *args, "--drone-receiver", "rtk", "--subject-receiver", "phone", "--json", str(out)
    )
    assert code == 0, err
    doc = json.loads(out.read_text())
    assert (doc["params"]["drone_receiver"], doc["params"]["subject_receiver"]) == ("rtk", "phone")
    assert "noise_sigma_m" not in doc["params"] and "noise_model" not in doc["params"]
    assert doc["sigma_sweep"] == {}
    receivers = ("--drone-receiver", "rtk", "--subject-receiver", "phone")
    for given in (("--noise", "1.0"), ("--noise-model", "gnss")):
        out.unlink(missing_ok=True)
        code, _, err = run_cli(capsys, *args, *receivers, *given, "--json", str(out))
        assert code == 2 and "--noise and --noise-model go without" in err and not out.exists()


def test_validate_rules_refuses_a_bad_receiver(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, "validate-rules", "--drone-receiver", "gps")
    assert code == 2 and "--drone-receiver: unknown 'gps'" in err
    code, _, err = run_cli(
        capsys,
        "validate-rules",
        "--drone-receiver",
        "rtk",
        "--subject-receiver",
        "rtk",
        "--noise",
        "0.1",
    )
    assert code == 2 and "--noise goes without" in err


def test_gauss_markov_presets_are_the_receivers_of_their_docstrings() -> None:
    assert isinstance(RECEIVERS["rtk"], GaussMarkovGNSS)
    assert RECEIVERS["rtk"].rate_hz == 10.0 and RECEIVERS["px4-fit"].rate_hz == 5.0


def test_shot_achieved_is_the_true_coverage_in_its_bin() -> None:
    from uavcine.model.camera import ZENMUSE_Z30 as cam
    from uavcine.model.shots import ShotType, shot_achieved

    # An independent copy of the silhouette's coverage: 2 f R / (H s_y sqrt(z^2 - R^2)).
    f = 0.05
    z = np.linspace(5.0, 80.0, 400)
    cov = 2 * f * 1.0 / (cam.height_px * cam.pixel_height * np.sqrt(z * z - 1.0))
    for shot in (ShotType.LS, ShotType.MCU, ShotType.CU):
        inside = (cov >= shot.coverage_min) & (cov < shot.coverage_max)
        got = shot_achieved(shot.coverage, f, z, 1.0, camera=cam, exact=True)
        np.testing.assert_array_equal(got, inside)
        assert inside.any() and (~inside).any()
    assert not shot_achieved(0.85, 0.05, 0.5, 1.0, camera=cam, exact=True)  # inside the subject


def test_the_evaluation_scores_shot_achieved_beside_tracker_held() -> None:
    white = run_evaluation(_config()).to_json()["shot_achieved"]
    rtk = run_evaluation(_config(drone_receiver="rtk", subject_receiver="rtk")).to_json()
    px4 = run_evaluation(_config(drone_receiver="px4-fit", subject_receiver="phone")).to_json()
    block = px4["shot_achieved"]
    assert set(block) == {"LS", "MCU", "CU", "all"}  # type: ignore[arg-type]
    for doc in (white, rtk["shot_achieved"], block):
        for r in doc.values():  # type: ignore[attr-defined]
            assert r["achieved_and_held"] <= min(r["achieved"], r["held"])
    # Metres of receiver error miss the MCU's 60-75 % bin far more often than centimetres.
    assert block["MCU"]["achieved"] < rtk["shot_achieved"]["MCU"]["achieved"] - 0.2  # type: ignore[index]
    # "held" is the main ground truth's: 1 - the failure rate.
    rate = rtk["failure_rate"]["CU"]  # type: ignore[index]
    assert rtk["shot_achieved"]["CU"]["held"] == pytest.approx(1 - rate, abs=1e-6)  # type: ignore[index]


def test_the_receiver_aware_p_failure_is_decided_for_the_servoed_camera() -> None:
    # At a clip's first decision the box-conditioned P(failure) is the unconditioned Gaussian's,
    # which is failure_probability's with the correlated variance as the UAV's: equal on both
    # aims only if both are decided for the same camera (the servo's under aim: visual).
    from uavcine.estimation.estimators import ESTIMATORS
    from uavcine.loop.judging import (
        conditioned_failure_probability,
        failure_probability,
        judge_state,
    )
    from uavcine.loop.loop_state import estimate_loop
    from uavcine.loop.protocol import protocol_motion
    from uavcine.loop.simulation import SimulationConfig

    config = _config(drone_receiver="px4-fit", subject_receiver="phone")
    clips = config.clips()
    positions = np.stack([c.position for c in clips])
    draws = config.at_level(positions, config.noise(clips))
    seen = {}
    for aim in ("gnss", "visual"):
        sim = SimulationConfig.from_params(
            {"dynamics": "m210-z30", "aim": aim, "rule": "tracker", "tracker": "kcf"}
        )
        state = estimate_loop(
            positions,
            draws.measured,
            draws.uav_errors,
            protocol_motion(MotionType.CHASE, config.duration_s),
            sim,
            {"kf-cv": ESTIMATORS["kf-cv"]},
            sigma=draws.sigma,
            uav_sigma=draws.uav_sigma,
            receivers=draws.receivers,
        )["kf-cv"]
        assert state.correlated is not None
        judged = judge_state(state, 0.7)
        cond = conditioned_failure_probability(
            judged.loop, state.estimate, state.correlated, judged.config
        )
        np.testing.assert_array_equal(cond, judged.p_fail)
        plain = failure_probability(
            judged.loop,
            replace(state.estimate, variance=state.estimate.variance + state.correlated.variance),
            np.zeros_like(state.estimate.variance),
            judged.config,
        )
        np.testing.assert_allclose(cond[..., 0], plain[..., 0], rtol=1e-12, atol=1e-15)
        seen[aim] = cond
    assert not np.array_equal(seen["gnss"], seen["visual"])

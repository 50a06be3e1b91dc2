"""The on-line ShotGovernor against the batch path, frame for frame, on synthetic clips."""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from uavcine.estimation.failure import rice_exceedance
from uavcine.experiments.scenarios import scenario
from uavcine.governing.batch import Governed, GovernorInputs, govern, governor_inputs
from uavcine.loop.config import SimulationConfig
from uavcine.loop.simulation import simulate
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.feasibility import radius_model
from uavcine.model.motions import MotionType
from uavcine.model.shots import SHOT_TYPES, ShotType
from uavcine.onboard.governor import GovernedShot, ShotGovernor

CONFIGS = {
    "paper": SimulationConfig(dynamics="teleport"),
    "tracker-kcf": SimulationConfig(rule="tracker", r_max=radius_model("kcf"), dynamics="teleport"),
    # The UAV and gimbal lag the commands; the decisions are for the commanded pose.
    "paper-m210": SimulationConfig(dynamics="m210-z30"),
}
DURATION = 20.0


@cache
def _clip(motion: MotionType, rule: str, estimator: str = "kf-cv") -> tuple[object, GovernorInputs]:
    cfg = CONFIGS[rule]
    sc = scenario("canopy")
    d = sc.draw(synthetic=1, duration_s=DURATION, fps=cfg.fps, seed=5)
    mot = sc.motion(motion, DURATION)
    res = simulate(d.true, d.measured, d.uav_error, mot, 0.85, cfg)
    gi = governor_inputs(
        res, d.true, d.measured, d.uav_error, cfg, requested=0.85, sigma=sc.sigma,
        sigma_t=d.sigma_t, estimator=estimator,
    )  # fmt: skip
    return (d, mot, sc.sigma), gi


def _online(
    motion: MotionType, rule: str, policy: str, estimator: str = "kf-cv"
) -> tuple[list[GovernedShot], Governed, GovernorInputs]:
    (d, mot, sigma), gi = _clip(motion, rule, estimator)
    gov = ShotGovernor(
        ZENMUSE_Z30,
        ShotType.CU,
        mot,
        policy=policy,
        config=CONFIGS[rule],
        sigma=sigma,
        q_estimator=estimator,
    )
    fps = CONFIGS[rule].fps
    out: list[GovernedShot] = []
    # The tracker's box at frame t (rule tracker): where the true target was seen at t, at the
    # focal length commanded for t (what a holding tracker reports).
    u_true = gi.box_per_m[0]  # (M, 2) per metre, the previous decision's true image
    for k in range(d.true.shape[1] - 1):
        box = None
        if rule != "paper" and k >= 3:
            box = (u_true[k - 2, 0] * out[-1].focal_length, u_true[k - 2, 1] * out[-1].focal_length)
        out.append(
            gov.update(
                k / fps,
                d.uav_error[0, k],
                d.measured[0, k],
                sigma=d.sigma_t[0, k],
                box_offset_px=box,
            )
        )
    return out[2:], govern(gi, policy), gi


@pytest.mark.parametrize("rule", ["paper", "tracker-kcf"])
@pytest.mark.parametrize("policy", ["smooth", "probabilistic", "fixed", "fallback"])
@pytest.mark.parametrize("motion", [MotionType.CHASE, MotionType.ORBIT, MotionType.FLYBY])
def test_online_equals_batch_frame_for_frame(motion: MotionType, policy: str, rule: str) -> None:
    online, batch, gi = _online(motion, rule, policy)
    assert len(online) == batch.focal.shape[1]
    assert all(s.reason != "warmup" for s in online)
    focal = np.array([s.focal_length for s in online])
    np.testing.assert_allclose(focal, batch.focal[0], rtol=0, atol=1e-12)
    assert [s.shot.rank for s in online] == batch.shot[0].tolist()
    p = np.array([s.p_fail for s in online])
    np.testing.assert_allclose(p, gi.p_failure(batch.focal)[0], rtol=1e-7, atol=1e-10)
    if policy == "smooth" and rule == "paper":
        # The clip makes the governor work: it leaves the close-up and zooms back in.
        shots = batch.shot[0]
        assert shots.min() < ShotType.CU.rank and (np.diff(shots) > 0).any()
        assert {"risk", "zoom-out", "zoom-in", "requested"} <= {s.reason for s in online}


@pytest.mark.parametrize("rule", ["paper", "tracker-kcf"])
@pytest.mark.parametrize("policy", ["smooth", "probabilistic"])
@pytest.mark.parametrize("estimator", ["kf-ca", "polyfit-9"])
def test_online_equals_batch_for_every_estimator(estimator: str, policy: str, rule: str) -> None:
    online, batch, gi = _online(MotionType.ORBIT, rule, policy, estimator)
    assert len(online) == batch.focal.shape[1]
    np.testing.assert_allclose([s.focal_length for s in online], batch.focal[0], rtol=0, atol=1e-12)
    assert [s.shot.rank for s in online] == batch.shot[0].tolist()
    p = np.array([s.p_fail for s in online])
    np.testing.assert_allclose(p, gi.p_failure(batch.focal)[0], rtol=1e-7, atol=1e-10)


@pytest.mark.parametrize("motion", [MotionType.CHASE, MotionType.ORBIT])
def test_online_equals_batch_with_uav_dynamics(motion: MotionType) -> None:
    online, batch, gi = _online(motion, "paper-m210", "smooth")
    np.testing.assert_allclose([s.focal_length for s in online], batch.focal[0], rtol=0, atol=1e-12)
    assert [s.shot.rank for s in online] == batch.shot[0].tolist()
    p = np.array([s.p_fail for s in online])
    np.testing.assert_allclose(p, gi.p_failure(batch.focal)[0], rtol=1e-7, atol=1e-10)


def test_rice_exceedance_is_the_disk_exceedance_of_an_isotropic_gaussian() -> None:
    from uavcine.estimation.failure import disk_exceedance

    m = np.array([[3.0, 4.0], [0.0, 0.0], [30.0, 1.0]])
    r = np.array([4.0, 2.0, 20.0])
    ref = disk_exceedance(m, np.eye(2) * 4.0, r)
    np.testing.assert_allclose(rice_exceedance((m**2).sum(-1), 4.0, r), ref, atol=1e-14)
    assert rice_exceedance(1.0, 1.0, 0.0) == 1.0


def test_warmup_and_bad_arguments() -> None:
    mot = scenario("canopy").motion(MotionType.CHASE, 10.0)
    gov = ShotGovernor(ZENMUSE_Z30, ShotType.CU, mot)
    first = gov.update(0.0, (0, 0, 0), (0.0, 0.0, 0.0))
    assert first.reason == "warmup" and first.shot is ShotType.CU and math.isnan(first.p_fail)
    assert SHOT_TYPES.index(first.shot) == 5
    with pytest.raises(ValueError, match="oracle"):
        ShotGovernor(ZENMUSE_Z30, ShotType.CU, mot, policy="oracle")
    for name in ("causal", "kf-cv-ss", "kalman"):
        with pytest.raises(ValueError, match="kf-cv, kf-ca or polyfit-N"):
            ShotGovernor(ZENMUSE_Z30, ShotType.CU, mot, q_estimator=name)
    with pytest.raises(ValueError, match="requested_shot"):
        ShotGovernor(ZENMUSE_Z30, 1.5, mot)
    with pytest.raises(ValueError, match="uav_noise"):
        ShotGovernor(ZENMUSE_Z30, ShotType.CU, mot, config=SimulationConfig(uav_noise="rule"))


def test_old_names_warn_and_still_work() -> None:
    # GovernedShot.p_failure and ShotGovernor(estimator=) were renamed in 0.2 to the monitor's
    # names (Decision.p_fail, q_estimator=): aliases for one release, with a DeprecationWarning.
    mot = scenario("canopy").motion(MotionType.CHASE, 10.0)
    with pytest.warns(DeprecationWarning, match=r"estimator=.*use ShotGovernor\(q_estimator="):
        old = ShotGovernor(ZENMUSE_Z30, ShotType.CU, mot, estimator="kf-ca")
    new = ShotGovernor(ZENMUSE_Z30, ShotType.CU, mot, q_estimator="kf-ca")
    with (
        pytest.raises(ValueError, match="kf-cv, kf-ca or polyfit-N"),
        pytest.warns(DeprecationWarning),
    ):
        ShotGovernor(ZENMUSE_Z30, ShotType.CU, mot, estimator="causal")
    fixes = [(0.2 * k, 0.1 * k, 0.0) for k in range(40)]
    for k, fix in enumerate(fixes):
        a = old.update(k / 30, (0.0, -10.0, 10.0), fix)
        b = new.update(k / 30, (0.0, -10.0, 10.0), fix)
    assert a == b and a.reason != "warmup" and 0.0 <= a.p_fail <= 1.0
    with pytest.warns(DeprecationWarning, match=r"GovernedShot\.p_failure is deprecated"):
        assert a.p_failure == a.p_fail


def test_rice_exceedance_is_exact_zero_or_one_far_from_the_circle() -> None:
    from uavcine.estimation.exceedance import disk_exceedance_one

    # 20 sigma outside / inside: no overflow, and the on-board kernel agrees with the array form.
    radii = [1.0, 60.0, 30.0]
    arr = rice_exceedance(40.0**2, 1.0, np.array(radii))
    assert arr.tolist() == [1.0, 0.0, pytest.approx(1.0, abs=1e-12)]
    one = [disk_exceedance_one(0.0, 40.0, 1.0, 0.0, 1.0, r) for r in radii]
    assert one == pytest.approx(arr.tolist(), abs=1e-15)

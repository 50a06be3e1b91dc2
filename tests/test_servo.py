"""The visually servoed gimbal (``aim: visual``, :mod:`uavcine.loop.servo`): the servo's
recursion against hand-computed steps, its latency, rate limit and integrator, and the closed
loop it drives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavcine.loop.config import SimulationConfig
from uavcine.loop.dynamics import M210_Z30, TELEPORT
from uavcine.loop.params import check
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.servo import GimbalServo, Servo, line_of_sight_rates, servo_gimbal
from uavcine.loop.simulation import simulate
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType

FPS = 30.0


def _servo(**kw: object) -> Servo:
    base = {"kp": 6.0, "ki": 0.0, "feedforward": False, "pan_rate": math.inf,
            "tilt_rate": math.inf, "latency": 1}  # fmt: skip
    return Servo(**(base | kw))  # type: ignore[arg-type]


def test_a_step_of_the_box_moves_the_gimbal_after_the_latency_by_kp_e_over_f() -> None:
    for latency in (1, 2, 3):
        run = GimbalServo(np.zeros(2), _servo(latency=latency), FPS)
        e = np.array([[0.1], [-0.05]])
        seen = [run.advance(e, np.zeros((2, 1))).copy() for _ in range(latency)]
        # The box of frame 0 steers frame L: nothing moves before.
        assert all(np.all(s[:, 0] == 0.0) for s in seen[:-1])
        np.testing.assert_allclose(seen[-1][:, 0], 6.0 * e[:, 0] / FPS, rtol=1e-12)


def test_the_rate_limit_holds_and_the_integral_does_not_wind_up() -> None:
    run = GimbalServo(np.zeros(2), _servo(ki=50.0, pan_rate=0.5, tilt_rate=0.25), FPS)
    prev = run.angle.copy()
    for _ in range(30):
        cur = run.advance(np.array([[1.0], [1.0]]), np.zeros((2, 1))).copy()
        assert np.all(np.abs(cur - prev)[:, 0] <= np.array([0.5, 0.25]) / FPS + 1e-15)
        prev = cur
    # Saturated all along: the integral never grew, so a zero error stops the gimbal at once.
    after = run.advance(np.zeros((2, 1)), np.zeros((2, 1)))
    np.testing.assert_allclose(after, prev, atol=1e-15)


def _orbiting_subject(m: int) -> tuple[np.ndarray, np.ndarray]:
    """A camera at the origin and a subject going round it at 30 m, 0.3 rad/s, 10 m below."""
    t = np.arange(m) / FPS
    th = 0.3 * t
    subject = np.stack([30 * np.cos(th), 30 * np.sin(th), np.full(m, -10.0)], -1)[None]
    return np.zeros_like(subject), subject


def test_feed_forward_of_a_true_line_of_sight_rate_leaves_no_lag() -> None:
    camera, subject = _orbiting_subject(300)
    pan_ff, _ = servo_gimbal(camera, subject, camera, subject, FPS, _servo(feedforward=True))
    pan_p, _ = servo_gimbal(camera, subject, camera, subject, FPS, _servo())
    pan_pi, _ = servo_gimbal(camera, subject, camera, subject, FPS, _servo(ki=3.6))
    truth = 0.3 * np.arange(300) / FPS
    # P alone lags a ramp by rate / kp (0.05 rad); the integrator removes it; the feed-forward
    # (over the dynamics' window, exact for a constant rate) leaves none at all.
    assert abs(truth[-1] - pan_p[0, -1] - 0.3 / 6.0) < 0.01
    assert abs(truth[-1] - pan_pi[0, -1]) < 0.2 * abs(truth[-1] - pan_p[0, -1])
    np.testing.assert_allclose(pan_ff[0, 40:], truth[40:], atol=1e-9)


def test_line_of_sight_rate_is_causal_and_windowed() -> None:
    camera, subject = _orbiting_subject(20)
    rate = line_of_sight_rates(camera, subject, FPS, 5)
    np.testing.assert_allclose(rate[0, 0, :-1], 0.3, rtol=1e-9)  # frames up to k + 1 only
    assert rate[1].max() == pytest.approx(0.0, abs=1e-12)


def test_servo_defaults_and_limits_come_from_the_schema_and_the_dynamics() -> None:
    cfg = SimulationConfig(aim="visual")
    s = Servo.of(cfg, M210_Z30)
    assert (s.kp, s.ki, s.latency, s.feedforward) == (6.0, 3.6, 2, True)
    assert s.pan_rate == pytest.approx(math.pi)
    assert s.tilt_rate == pytest.approx(math.radians(120.0))  # the Z30's tilt
    assert Servo.of(cfg, TELEPORT).tilt_rate == pytest.approx(math.pi)
    assert s.feedforward_frames == 15  # the dynamics' 0.5 s at 30 fps
    with pytest.raises(ValueError, match="servo_latency"):
        check("servo_latency", 4, where="servo_latency")
    with pytest.raises(ValueError, match="aim"):
        SimulationConfig(aim="eyes")  # type: ignore[arg-type]


def _clips(sigma: float = 0.25) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    c, n = 3, 150
    t = np.arange(n) / FPS
    p = np.zeros((c, n, 3))
    p[..., 0] = 8.0 * t
    p[..., 1] = 3.0 * np.sin(t + np.arange(c)[:, None])
    return p, p + sigma * rng.normal(size=p.shape), sigma * rng.normal(size=p.shape)


def test_the_gnss_aim_is_the_default_loop() -> None:
    p, pm, ue = _clips()
    motion = protocol_motion(MotionType.CHASE, 5.0)
    a = simulate(p, pm, ue, motion, ShotType.CU.coverage, SimulationConfig())
    b = simulate(p, pm, ue, motion, ShotType.CU.coverage, SimulationConfig(aim="gnss", servo_kp=1))
    for name in ("look", "camera_position", "offset_px", "f_max"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


def test_the_visual_aim_keeps_the_subject_nearer_the_centre_with_a_flying_uav() -> None:
    """With the m210-z30's smooth flight the servo on the true image holds the subject nearer
    the centre than the look-at of a noisy GNSS prediction: the loop's offsets say so."""
    p, pm, ue = _clips()
    motion = protocol_motion(MotionType.CHASE, 5.0)
    med = {}
    for aim in ("gnss", "visual"):
        r = simulate(p, pm, ue, motion, ShotType.CU.coverage, SimulationConfig(aim=aim))
        med[aim] = float(np.median(r.offset_px))
        assert r.look.shape == (3, 147, 3, 3)
    assert med["visual"] < 0.8 * med["gnss"]


def test_the_visual_aim_needs_the_subject() -> None:
    from uavcine.loop.placement import pose

    _, pm, ue = _clips()
    with pytest.raises(ValueError, match="true subject"):
        pose(pm[:, 3:], np.zeros((3, 147)), ue, protocol_motion(MotionType.CHASE, 5.0),
             SimulationConfig(aim="visual"))  # fmt: skip


# --- the rule for a servoed camera ------------------------------------------------------------


def test_servoed_image_motion_is_eq1s_g_when_the_gimbal_is_on_the_prediction() -> None:
    from uavcine.model.displacement import image_motion_per_m, servoed_image_per_m
    from uavcine.model.geometry import look_at_rotation

    rng = np.random.default_rng(8)
    x = rng.normal(0.0, 30.0, (400, 3))
    q = rng.normal(0.0, 2.0, (400, 3))
    px = (2.9e-6, 3.1e-6)
    g = image_motion_per_m(*x.T, *q.T, fps=FPS, pixel_size=px)
    h = servoed_image_per_m(look_at_rotation(-x), x, q, fps=FPS, pixel_size=px)
    np.testing.assert_allclose(h.u, g.u, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(h.v, g.v, rtol=1e-9, atol=1e-6)


def _project(rot: np.ndarray, cam: np.ndarray, focal: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Pinhole image offsets from the principal point [px] (C, M, 2), written here from Eqs
    (7)-(9) with the recorded cameras (cam_from_wcs (C, M, 3, 3), centres, focal lengths)."""
    rel = pts - cam
    pc = np.einsum("cmij,cmj->cmi", rot, rel)
    return np.stack([focal * pc[..., 0] / pc[..., 2] / 2.9e-6,
                     focal * pc[..., 1] / pc[..., 2] / 2.9e-6], -1)  # fmt: skip


@pytest.mark.parametrize("rule", ["tracker", "paper"])
def test_servoed_rule_spends_the_reach_against_an_independent_projection(rule: str) -> None:
    """The loop's own cameras (servoed gimbal, flying UAV, noisy GNSS), the subject projected
    through them here: the box at t, the ground truth's displacement (or offset), the visual
    anchor, and f_max: with q the subject's true deviation from the anchored prediction, the
    true subject's image at f_max is exactly R from the box (from the centre, paper's rule)."""
    from uavcine.estimation.estimators import ESTIMATORS
    from uavcine.loop.judging import judge_state
    from uavcine.loop.loop_state import estimate_loop
    from uavcine.loop.placement import tcs_from_wcs_yaw, wcs_from_tcs_yaw
    from uavcine.model.feasibility import rule_f_max

    p, pm, _ = _clips()
    ue = np.zeros_like(p)  # the fix is the camera: the anchor's ray starts where it is
    cfg = SimulationConfig(aim="visual", rule=rule, q_estimator="oracle")  # type: ignore[arg-type]
    motion = protocol_motion(MotionType.CHASE, 5.0)
    state = estimate_loop(p, pm, ue, motion, cfg, {"o": ESTIMATORS["paper"]}, sigma=0.25)["o"]
    j = judge_state(state, ShotType.CU.coverage)
    r = j.result()
    rot, cam, f = r.cam_from_wcs, r.camera_position, r.focal_length
    o_next = _project(rot, cam, f, p[:, 3:])
    # Frame t of decision k is frame k + 2, judged (and seen) by decision k - 1.
    o_t = np.zeros_like(o_next)
    o_t[:, 1:] = _project(rot[:, :-1], cam[:, :-1], f[:, :-1], p[:, 3:-1])
    if rule == "tracker":
        np.testing.assert_allclose(r.box_offset_px, o_t, rtol=1e-9, atol=1e-6)
        gt = np.linalg.norm(o_next - o_t, axis=-1)
    else:
        o_t[:] = 0.0
        gt = np.linalg.norm(o_next, axis=-1)
    np.testing.assert_allclose(r.offset_px, gt, rtol=1e-9, atol=1e-6)
    # The anchor: the subject at t on the box's ray at its GNSS fix's range.
    ray = p[:, 3:-1] - cam[:, :-1]
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    rng = np.linalg.norm(pm[:, 3:-1] - cam[:, :-1], axis=-1, keepdims=True)
    delta = np.zeros_like(p[:, 3:])
    delta[:, 1:] = cam[:, :-1] + ray * rng - pm[:, 3:-1]
    anchored = r.predicted_target + delta
    c, s = np.cos(r.heading), np.sin(r.heading)
    x = tcs_from_wcs_yaw(cam - anchored, c, s)
    assert state.pose.x_rule is not None
    rule_camera = r.predicted_target + wcs_from_tcs_yaw(state.pose.x_rule, c, s)
    np.testing.assert_allclose(rule_camera, cam - delta, atol=1e-9)
    q = tcs_from_wcs_yaw((p[:, 3:] - anchored) * FPS, c, s)
    box = r.box_offset_px if rule == "tracker" else None
    f_max = rule_f_max(rule, x, q, r.r_max_px, fps=FPS, pixel_size=(2.9e-6, 2.9e-6),
                       box_px=box, look=r.look)  # fmt: skip
    # Where the limit is a root: the box within the reach of the centre, and the subject moving
    # in the image (at a clip's first frame the servo starts on it: f_max ~ 1e13 m, rounding).
    ok = (f_max > 0) & (f_max < 1.0) & (np.linalg.norm(o_t, axis=-1) < r.r_max_px)
    assert ok.mean() > 0.6  # the rest: the UAV's entry, the subject far off the box
    at = _project(rot, cam, np.where(ok, f_max, 1.0), p[:, 3:])
    np.testing.assert_allclose(np.linalg.norm(at - o_t, axis=-1)[ok], r.r_max_px[ok], rtol=1e-9)

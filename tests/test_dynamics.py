"""Tests of the UAV and gimbal dynamics (``uavcine.loop.dynamics``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uavcine.loop.dynamics import (
    DYNAMICS,
    M210_Z30,
    TELEPORT,
    UavLimits,
    dynamics,
    fly,
    gimbal_angles,
    gimbal_rotation,
    limit_rates,
    point_gimbal,
)
from uavcine.model.geometry import look_at_rotation
from uavcine.util.validation import FloatArray

FPS = 30.0


def _setpoints(c: int = 5, m: int = 600, seed: int = 0) -> FloatArray:
    """Noisy wandering setpoints with a 40 m jump at 5 s and a 25 m jump back up at 12 s."""
    rng = np.random.default_rng(seed)
    walk = np.cumsum(rng.normal(0.0, 0.2, (c, m, 3)), axis=1)
    walk[:, 150:, 0] += 40.0
    walk[:, 360:, 1] -= 25.0
    walk[:, 360:, 2] += 12.0
    return walk + rng.normal(0.0, 0.25, (c, m, 3))


def test_presets() -> None:
    assert set(DYNAMICS) == {"teleport", "m210-z30"}
    assert dynamics("m210-z30") is M210_Z30
    assert TELEPORT.teleports and not M210_Z30.teleports
    # g tan(30 deg): the horizontal acceleration at the P-mode tilt limit.
    assert M210_Z30.max_accel_h == pytest.approx(5.662, abs=1e-3)
    with pytest.raises(ValueError, match="unknown dynamics 'x': expected one of teleport"):
        dynamics("x")
    with pytest.raises(ValueError, match="'max_speed_h' must be > 0"):
        UavLimits("bad", -1.0, 1, 1, 1, 1, 1, 1, 1)


def test_teleport_is_identity() -> None:
    s = _setpoints()
    assert np.array_equal(fly(s, FPS, TELEPORT), s)
    angles = np.random.default_rng(1).uniform(-3, 3, (4, 50))
    assert np.array_equal(limit_rates(angles, FPS, math.inf, wrap=True), angles)


@pytest.mark.parametrize("v0", [None, "fast"])
def test_limits_respected(v0: str | None) -> None:
    s = _setpoints()
    lim = M210_Z30
    start = None if v0 is None else np.tile([30.0, 0.0, 9.0], (s.shape[0], 1))
    p = fly(s, FPS, lim, v0=start)
    full = np.concatenate([s[:, :1], p], axis=1)  # frame 0 starts at the first setpoint
    v = np.diff(full, axis=1) * FPS  # mean velocity over each frame
    tol = 1e-9
    assert np.hypot(v[..., 0], v[..., 1]).max() <= lim.max_speed_h + tol
    assert v[..., 2].max() <= lim.max_speed_up + tol
    assert v[..., 2].min() >= -lim.max_speed_down - tol
    a = np.diff(v, axis=1) * FPS  # mean acceleration over two frames
    if v0 is None:  # the initial velocity is the given one, not a frame difference
        assert np.hypot(a[..., 0], a[..., 1]).max() <= lim.max_accel_h + 1e-6
        assert np.abs(a[..., 2]).max() <= lim.max_accel_v + 1e-6
    # The jumps do bind: the UAV is far behind the setpoint just after them.
    assert np.linalg.norm(p[:, 160] - s[:, 160], axis=-1).min() > 20.0


def test_converges_to_a_steady_setpoint() -> None:
    s = np.zeros((2, 900, 3))
    s[:, 30:] = [40.0, -30.0, 15.0]
    p = fly(s, FPS, M210_Z30)
    err = np.linalg.norm(p - s, axis=-1)
    assert (err[:, 31] > 49.0).all()  # it cannot get there at once
    assert err[:, -1].max() < 1e-3
    last_speed = np.linalg.norm(p[:, -1] - p[:, -2], axis=-1) * FPS
    assert last_speed.max() < 1e-2
    # The square-root controller brakes in time: past the setpoint by < 5 % of the move (the
    # 10 Hz loop's discretisation: 1.6 m of 52 m).
    jump = np.linalg.norm([40.0, -30.0, 15.0])
    along = (p - s[:, :1]) @ (np.array([40.0, -30.0, 15.0]) / jump)
    assert along.max() < 1.05 * jump


def test_follows_a_steady_motion_without_lag() -> None:
    t = np.arange(600) / FPS
    s = np.stack([8.0 * t, 2.0 * t, np.full_like(t, 10.0)], axis=-1)[None]
    p = fly(s, FPS, M210_Z30, v0=[[8.0, 2.0, 0.0]])
    assert np.abs(p[0, 60:] - s[0, 60:]).max() < 0.05


def test_vectorised_equals_per_clip() -> None:
    s = _setpoints(c=4)
    v0 = np.random.default_rng(3).normal(0, 3, (4, 3))
    together = fly(s, FPS, M210_Z30, v0=v0)
    apart = np.concatenate([fly(s[i : i + 1], FPS, M210_Z30, v0=v0[i : i + 1]) for i in range(4)])
    np.testing.assert_allclose(together, apart, rtol=0, atol=1e-12)


def test_fly_checks_its_input() -> None:
    with pytest.raises(ValueError, match="'commanded' must have shape"):
        fly(np.zeros((5, 3)), FPS, M210_Z30)
    with pytest.raises(ValueError, match="'v0' must have shape"):
        fly(np.zeros((2, 5, 3)), FPS, M210_Z30, v0=np.zeros(3))


def _limit_reference(x: FloatArray, step: float, wrap: bool) -> FloatArray:
    y = x.copy()
    for k in range(1, x.shape[1]):
        d = x[:, k] - y[:, k - 1]
        if wrap:
            d = (d + np.pi) % (2 * np.pi) - np.pi
        y[:, k] = y[:, k - 1] + np.clip(d, -step, step)
        if wrap:
            y[:, k] = np.angle(np.exp(1j * y[:, k]))
    return y


@pytest.mark.parametrize("wrap", [False, True])
def test_limit_rates_matches_a_plain_loop(wrap: bool) -> None:
    rng = np.random.default_rng(4)
    x = np.cumsum(rng.normal(0, 0.02, (6, 400)), axis=1)
    x[:, 100:] += 2.5  # a jump the limiter needs about 0.4 s for
    x[2, 250:] -= 1.0
    if wrap:
        x = np.angle(np.exp(1j * x))
    y = limit_rates(x, FPS, math.radians(180.0), wrap=wrap)
    np.testing.assert_allclose(y, _limit_reference(x, math.radians(180.0) / FPS, wrap), atol=1e-12)
    d = np.diff(y, axis=1)
    if wrap:
        d = (d + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(d).max() <= math.radians(180.0) / FPS + 1e-12
    assert np.abs(y[:, -1] - x[:, -1]).max() < 1e-12  # caught up


def test_pan_turns_the_short_way_across_pi() -> None:
    x = np.array([[3.0, -3.0, -3.0]])  # 0.28 rad apart through pi, not 6 rad
    y = limit_rates(x, 10.0, 1.0, wrap=True)  # 0.1 rad per frame
    assert y[0, 1] == pytest.approx(3.1, abs=1e-12)
    assert y[0, 2] == pytest.approx(np.angle(np.exp(1j * 3.2)), abs=1e-12)


def test_gimbal_rotation_is_the_look_at_rotation() -> None:
    o = np.random.default_rng(5).normal(0, 10, (50, 3))
    pan, tilt = gimbal_angles(o)
    np.testing.assert_allclose(gimbal_rotation(pan, tilt), look_at_rotation(o), atol=1e-12)


def test_point_gimbal_lags_a_jump_and_holds_pan_straight_above() -> None:
    target = np.zeros((1, 90, 3))
    camera = np.zeros((1, 90, 3))
    camera[:, :, 0] = -30.0
    camera[:, 30:, :2] = [30.0, 0.0]  # the view swings round by pi in one frame
    camera[:, 45:] = [0.0, 0.0, 30.0]  # then straight above
    pan, tilt = point_gimbal(camera, target, FPS, M210_Z30)
    assert pan[0, 29] == pytest.approx(0.0)
    assert abs(np.angle(np.exp(1j * (pan[0, 30] - pan[0, 29])))) == pytest.approx(
        math.radians(180.0) / FPS
    )
    assert np.isfinite(pan).all()
    # Tilt from 0 to -90 deg at 120 deg/s takes 0.75 s: on target by the end. Straight above
    # there is no azimuth: the gimbal keeps turning to the last one asked for (pi).
    assert tilt[0, 45] == pytest.approx(-math.radians(120.0) / FPS)
    assert tilt[0, -1] == pytest.approx(-math.pi / 2)
    assert abs(pan[0, -1]) == pytest.approx(math.pi)


def test_closed_loop_with_dynamics() -> None:
    from uavcine.loop.protocol import protocol_motion
    from uavcine.loop.simulation import SimulationConfig, simulate
    from uavcine.model.motions import MotionType
    from uavcine.model.shots import ShotType
    from uavcine.sources.synthetic import synthetic_cyclist

    true = np.stack([synthetic_cyclist(10.0, FPS, seed=s).position for s in range(3)])
    rng = np.random.default_rng(0)
    measured = true + rng.normal(0, 0.25, true.shape)
    uav = rng.normal(0, 0.25, true.shape)
    motion = protocol_motion(MotionType.CHASE, 10.0)
    args = (true, measured, uav, motion, ShotType.LS.coverage)
    tele = simulate(*args, SimulationConfig(dynamics="teleport"))
    dyn = simulate(*args, SimulationConfig(dynamics="m210-z30"))
    assert tele.look.shape == (tele.t_next.size, 3, 3)
    assert dyn.look.shape == (3, tele.t_next.size, 3, 3)

    # The teleported UAV jumps by tens of metres per frame while the heading settles (and by
    # metres with the heading's noise later); the flown one keeps within the M210's speed.
    def speed(r: object) -> FloatArray:
        flown = r.camera_position + uav[:, 3:]  # type: ignore[attr-defined]
        v = np.diff(flown, axis=1) * FPS
        out: FloatArray = np.hypot(v[..., 0], v[..., 1])
        return out

    assert speed(tele).max() > 300.0
    assert speed(dyn).max() <= M210_Z30.max_speed_h + 1e-9
    np.testing.assert_array_equal(dyn.x_plan, tele.x_plan)
    assert not np.array_equal(dyn.offset_px, tele.offset_px)
    # Per-clip rotations are proper rotations.
    r = dyn.cam_from_wcs
    np.testing.assert_allclose(
        r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=1e-12
    )


def test_fly_leaves_its_input_alone_for_one_clip() -> None:
    """For one clip the transposed start is contiguous, so a view of the setpoints: flying must
    not write the UAV's state into them (it did: check-plan's first setpoint of every shot)."""
    s = np.zeros((1, 90, 3))
    s[:, :, 0] = np.linspace(0.0, 30.0, 90)
    before = s.copy()
    fly(s, 30.0, M210_Z30, v0=np.array([[5.0, 0.0, 0.0]]))
    np.testing.assert_array_equal(s, before)

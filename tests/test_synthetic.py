"""Tests of the seeded synthetic cyclist (``uavcine.sources.synthetic``)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavcine.model.trajectory import Trajectory
from uavcine.sources.synthetic import CyclistParams, synthetic_cyclist
from uavcine.util.validation import FloatArray

FPS = 30.0
H = 1.0 / FPS  # frame interval [s]
# Frequent stops so that a 10-minute ride has several of them whatever the seed.
STOPPY = CyclistParams(stops_per_km=1.5)


@pytest.fixture(scope="module")
def ride() -> Trajectory:
    """A 10-minute ride with the default parameters."""
    return synthetic_cyclist(600.0, FPS, seed=7)


@pytest.fixture(scope="module")
def stoppy_ride() -> Trajectory:
    return synthetic_cyclist(600.0, FPS, seed=11, params=STOPPY)


def _zero_runs(speed: FloatArray) -> list[tuple[int, int]]:
    """(start, stop) frame ranges where the speed is exactly zero."""
    zero = np.concatenate(([False], speed == 0.0, [False]))
    edges = np.flatnonzero(np.diff(zero.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


# --- determinism --------------------------------------------------------------------------


def test_same_seed_gives_identical_bytes() -> None:
    a = synthetic_cyclist(120.0, FPS, seed=42)
    b = synthetic_cyclist(120.0, FPS, seed=42)
    for field in ("t", "position", "velocity"):
        assert getattr(a, field).tobytes() == getattr(b, field).tobytes()
    assert a.name == b.name == "synthetic-cyclist-42"


def test_different_seeds_differ() -> None:
    a = synthetic_cyclist(60.0, FPS, seed=1)
    b = synthetic_cyclist(60.0, FPS, seed=2)
    assert not np.allclose(a.position, b.position)
    assert not np.allclose(a.speed(), b.speed())


def test_longer_ride_starts_along_the_same_road() -> None:
    # Each random process has its own child stream and is drawn prefix-first, so a longer ride
    # reproduces the shorter one up to FFT rounding (1e-12 m) - the road does not depend on
    # how long we simulate.
    short = synthetic_cyclist(60.0, FPS, seed=3)
    long = synthetic_cyclist(180.0, FPS, seed=3)
    n = len(short)
    np.testing.assert_allclose(long.position[:n], short.position, atol=1e-6)
    np.testing.assert_allclose(long.velocity[:n], short.velocity, atol=1e-6)


def test_changing_stops_keeps_the_road() -> None:
    # Stops use their own random streams: the road and the desired speed are unchanged, so the
    # two rides coincide until the rider brakes for the first stop (>= 50 m in, braking from
    # <= 11.5 m/s takes <= 22 m, so the first 2 s are untouched).
    a = synthetic_cyclist(120.0, FPS, seed=5, params=CyclistParams(stops_per_km=0.0))
    b = synthetic_cyclist(120.0, FPS, seed=5, params=CyclistParams(stops_per_km=5.0))
    first = int(2.0 * FPS)
    np.testing.assert_array_equal(a.position[:first], b.position[:first])
    assert not np.allclose(a.position, b.position)


# --- sampling grid ------------------------------------------------------------------------


def test_frame_grid_and_shapes(ride: Trajectory) -> None:
    assert len(ride) == 600 * 30 + 1
    np.testing.assert_array_equal(ride.t, np.arange(len(ride)) / FPS)
    assert ride.position.shape == ride.velocity.shape == (len(ride), 3)
    assert ride.fps == FPS
    np.testing.assert_array_equal(ride.position[0], [0.0, 0.0, 0.0])


def test_zero_duration_gives_one_frame() -> None:
    traj = synthetic_cyclist(0.0, FPS, seed=0)
    assert len(traj) == 1
    assert traj.duration == 0.0


# --- kinematic consistency ----------------------------------------------------------------


def _central_difference_error(traj: Trajectory) -> float:
    h = 1.0 / traj.fps
    cd = (traj.position[2:] - traj.position[:-2]) / (2.0 * h)
    return float(np.linalg.norm(cd - traj.velocity[1:-1], axis=1).max())


def _accel_bound(p: CyclistParams) -> float:
    """Upper bound of |dv/dt| (3-D) [m/s^2] for a ride with parameters ``p``.

    Horizontal: tangential <= max(max_accel, max_decel), normal <= max_lateral_accel.
    Vertical: d(v g)/dt = a g + v^2 dg/ds <= max_accel_or_decel * max_grade + 0.1 (v^2 dg/ds is
    ~0.03 m/s^2 at 11 m/s with the default grade process; 0.1 is a margin, not a fit).
    """
    tangential = max(p.max_accel, p.max_decel)
    return math.hypot(tangential, p.max_lateral_accel) + tangential * p.max_grade + 0.1


def test_velocity_is_the_derivative_of_position(ride: Trajectory) -> None:
    # The central difference is the mean velocity over [t - h, t + h]. If |dv/dt| <= A then
    # |mean - v(t)| <= (1 / 2h) * integral_{-h}^{h} A |u| du = A h / 2: a rigorous bound for a
    # velocity that is the exact derivative. A velocity off by one frame, or using the heading
    # at the start of a road cell, misses it by 2x-10x.
    bound = _accel_bound(CyclistParams()) * H / 2.0  # 0.07 m/s at 30 fps
    err = _central_difference_error(ride)
    assert err <= bound
    # ...and the error shrinks with the frame interval (first order, from the kinks of the
    # speed profile), which it would not if the velocity were inconsistent.
    fine = synthetic_cyclist(60.0, 300.0, seed=7)
    assert _central_difference_error(fine) <= _accel_bound(CyclistParams()) / 300.0 / 2.0
    assert _central_difference_error(fine) < 0.2 * _central_difference_error(
        synthetic_cyclist(60.0, FPS, seed=7)
    )


def test_stationary_frames_have_constant_position(stoppy_ride: Trajectory) -> None:
    for start, stop in _zero_runs(stoppy_ride.speed()):
        np.testing.assert_array_equal(stoppy_ride.velocity[start:stop], 0.0)
        seg = stoppy_ride.position[start:stop]
        np.testing.assert_array_equal(seg, np.broadcast_to(seg[0], seg.shape))


# --- speed process ------------------------------------------------------------------------


def test_speed_bounds(ride: Trajectory) -> None:
    p = CyclistParams()
    speed = ride.speed()
    assert speed.min() >= 0.0
    assert speed.max() <= p.max_speed * (1 + 1e-12)  # hypot may round one ulp above v
    # Vertical velocity is speed times grade, and |grade| < max_grade.
    assert (np.abs(ride.velocity[:, 2]) <= p.max_grade * speed + 1e-12).all()


@pytest.mark.parametrize(
    "params",
    [CyclistParams(stops_per_km=1.5), CyclistParams(max_accel=0.8, max_decel=2.0, stops_per_km=2)],
    ids=["default-limits", "custom-limits"],
)
def test_acceleration_bounds(params: CyclistParams) -> None:
    # The speed is piecewise linear in time (constant acceleration on each 0.5 m road cell),
    # so every frame-to-frame slope is a mean of cell accelerations: the limits hold exactly;
    # 1e-6 m/s^2 covers float rounding of the cumulative sums (~1e-11 m^2/s^2 in v^2).
    traj = synthetic_cyclist(600.0, FPS, seed=3, params=params)
    accel = np.diff(traj.speed()) / H
    assert accel.max() <= params.max_accel + 1e-6
    assert accel.min() >= -params.max_decel - 1e-6
    # Not vacuous: leaving and approaching the stops uses the full limits.
    assert accel.max() >= 0.99 * params.max_accel
    assert accel.min() <= -0.99 * params.max_decel


def test_stops_reach_exactly_zero_and_last_the_configured_time(
    stoppy_ride: Trajectory,
) -> None:
    runs = _zero_runs(stoppy_ride.speed())
    assert len(runs) >= 3  # 1.5 stops/km over ~4 km
    for start, stop in runs:
        duration = (stop - start) / FPS
        # Frames sample the wait [arrive, arrive + dwell) (+ possibly the arrival instant):
        # the count of zero frames is dwell * fps rounded either way, plus at most one.
        assert STOPPY.stop_duration_min - 2 * H <= duration <= STOPPY.stop_duration_max + 2 * H


def test_no_stops_when_rate_is_zero() -> None:
    traj = synthetic_cyclist(600.0, FPS, seed=3, params=CyclistParams(stops_per_km=0.0))
    assert traj.speed().min() > 0.0


def test_lateral_acceleration_bound(ride: Trajectory) -> None:
    p = CyclistParams()
    speed = ride.speed()
    heading = np.unwrap(np.arctan2(ride.velocity[:, 1], ride.velocity[:, 0]))
    # Centripetal acceleration = v * dpsi/dt, dpsi/dt by central differences, away from stops
    # (heading undefined at v = 0). The central difference averages v*kappa over +-h, during
    # which v changes by <= max_decel * h = 0.1 m/s: relative error <= 0.1 / 2 m/s = 5 % at
    # the slowest frames kept.
    ok = (speed[:-2] > 2.0) & (speed[1:-1] > 2.0) & (speed[2:] > 2.0)
    rate = (heading[2:] - heading[:-2]) / (2.0 * H)
    lateral = np.abs(speed[1:-1] * rate)[ok]
    assert lateral.max() <= p.max_lateral_accel * 1.05
    # Not vacuous: the 20 m bends of a 10-minute ride bring the rider to the limit.
    assert lateral.max() >= 0.9 * p.max_lateral_accel


def test_mean_speed_near_cruise_speed_over_long_rides() -> None:
    # cruise_speed is the time-averaged speed on an open road. One-hour rides, no stops: the
    # desired speed has sd 1 m/s and correlation length 300 m, so over ~29 km the mean of one
    # ride has sd ~ 1 * sqrt(300 * sqrt(2 pi) / 29000) = 0.16 m/s (0.14 measured over 20
    # seeds). The mean of 8 rides has SE ~0.057 m/s; 0.25 m/s is > 4 SE. Bends cost ~0.2 %.
    p = CyclistParams(stops_per_km=0.0)
    means = [synthetic_cyclist(3600.0, 10.0, seed=s, params=p).speed().mean() for s in range(8)]
    assert abs(float(np.mean(means)) - p.cruise_speed) < 0.25


def test_constant_speed_when_variability_is_off() -> None:
    p = CyclistParams(speed_sd=0.0, stops_per_km=0.0, min_radius=500.0, bend_radius=500.0)
    traj = synthetic_cyclist(120.0, FPS, seed=9, params=p)
    np.testing.assert_allclose(traj.speed(), p.cruise_speed, rtol=1e-12)
    # ...and then the horizontal distance ridden is exactly speed x time.
    step = np.linalg.norm(np.diff(traj.position[:, :2], axis=0), axis=1)
    # Chord of an arc of length v h is v h sinc(kappa v h / 2) >= v h (1 - (v h / R)^2 / 24).
    np.testing.assert_allclose(step, p.cruise_speed * H, rtol=1e-6)


def test_road_is_gentle(ride: Trajectory) -> None:
    p = CyclistParams()
    grade = ride.velocity[:, 2] / np.where(ride.speed() > 0, ride.speed(), np.inf)
    assert np.abs(grade).max() < p.max_grade
    assert np.abs(grade).max() > 0.0


# --- arbitrary seeds and parameters (hypothesis) ------------------------------------------


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(min_value=0, max_value=2**63 - 1),
    duration=st.floats(min_value=0.0, max_value=60.0),
    fps=st.sampled_from([1.0, 10.0, 24.0, 29.97, 30.0, 60.0]),
)
def test_any_seed_gives_a_valid_trajectory(seed: int, duration: float, fps: float) -> None:
    traj = synthetic_cyclist(duration, fps, seed=seed)
    n = math.floor(duration * fps + 1e-9) + 1
    assert traj.position.shape == traj.velocity.shape == (n, 3)
    assert np.isfinite(traj.position).all() and np.isfinite(traj.velocity).all()
    speed = traj.speed()
    # hypot(v cos psi, v sin psi) may round one ulp above v itself.
    assert (speed >= 0.0).all() and (speed <= CyclistParams().max_speed * (1 + 1e-12)).all()


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(min_value=0, max_value=2**32 - 1),
    cruise=st.floats(min_value=2.0, max_value=15.0),
    accel=st.floats(min_value=0.3, max_value=4.0),
    decel=st.floats(min_value=0.5, max_value=6.0),
    lateral=st.floats(min_value=0.5, max_value=5.0),
    stops=st.floats(min_value=0.0, max_value=5.0),
)
def test_any_parameters_respect_their_limits(
    seed: int, cruise: float, accel: float, decel: float, lateral: float, stops: float
) -> None:
    p = CyclistParams(
        cruise_speed=cruise,
        speed_sd=0.2 * cruise,
        max_accel=accel,
        max_decel=decel,
        max_lateral_accel=lateral,
        stops_per_km=stops,
    )
    traj = synthetic_cyclist(120.0, 10.0, seed=seed, params=p)
    speed = traj.speed()
    assert speed.min() >= 0.0 and speed.max() <= p.max_speed * (1 + 1e-12)  # ulp of hypot
    slope = np.diff(speed) * traj.fps
    assert slope.max() <= accel + 1e-6 and slope.min() >= -decel - 1e-6


# --- validation ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("cruise_speed", -1.0),
        ("cruise_speed", 0.0),
        ("cruise_speed", float("nan")),
        ("speed_sd", -0.1),
        ("speed_length", 0.0),
        ("max_accel", -1.5),
        ("max_decel", 0.0),
        ("max_lateral_accel", -3.0),
        ("stops_per_km", -0.5),
        ("stops_per_km", 11.0),
        ("stop_duration_min", -1.0),
        ("stop_duration_max", 1.0),  # below the default minimum of 5 s
        ("min_radius", 0.0),
        ("bend_radius", 10.0),  # below the default min_radius of 20 m
        ("straight_fraction", -0.1),
        ("straight_fraction", 0.99),
        ("curvature_length", -40.0),
        ("grade_sd", -0.01),
        ("max_grade", 0.0),
        ("grade_length", float("inf")),
    ],
)
def test_bad_params_raise_naming_the_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=f"'{field}'"):
        CyclistParams(**{field: value})


def test_params_are_frozen_and_normalised() -> None:
    p = CyclistParams(cruise_speed=7)
    assert isinstance(p.cruise_speed, float)
    with pytest.raises(AttributeError):
        p.cruise_speed = 9.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"duration_s": -1.0, "seed": 0}, "duration_s"),
        ({"duration_s": 10.0, "fps": 0.0, "seed": 0}, "fps"),
        ({"duration_s": 10.0, "fps": -30.0, "seed": 0}, "fps"),
        ({"duration_s": 10.0, "seed": -1}, "seed"),
        ({"duration_s": 10.0, "seed": 1.5}, "seed"),
        ({"duration_s": 10.0, "seed": True}, "seed"),
    ],
)
def test_bad_arguments_raise_naming_the_argument(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ValueError, match=f"'{field}'"):
        synthetic_cyclist(**kwargs)  # type: ignore[arg-type]


def test_a_tiny_stop_rate_has_no_stops_and_no_overflow_warning() -> None:
    """Gaps of ~1e300 m overflow their running sum to inf: such stops lie beyond the road."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        traj = synthetic_cyclist(60.0, 10.0, seed=1, params=CyclistParams(stops_per_km=1e-300))
    assert traj.speed().min() > 0.0

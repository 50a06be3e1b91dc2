"""A seeded synthetic cyclist: a random road and a rider who follows it.

The generator works in two stages, both on a fixed grid of road nodes ``_DS`` metres apart:

1. **Road.** Horizontal curvature ``kappa(s)`` and grade ``g(s)`` are smooth random processes of
   the horizontal arc length ``s`` [m]. Curvature is constant on each node-to-node cell, so each
   cell is an exact circular arc (or a straight line) and the position is integrated in closed
   form; grade is linear on each cell, so the altitude is an exact quadratic.
2. **Speed.** A desired speed (another smooth random process of ``s``) is capped by the bend
   speed ``sqrt(a_lat / |kappa|)`` and forced to zero at stop nodes (traffic lights, junctions).
   The largest speed profile below that cap whose acceleration and braking stay within the limits
   is then found in closed form (an infimal convolution with a cone, two cumulative minima).

Because ``v^2`` is linear in ``s`` on each cell, the rider moves with constant acceleration on
each cell, so the arc length, speed, position and velocity at the frame times are all evaluated
exactly, vectorised, with no finite differences: ``velocity`` is the exact time derivative of
``position``. Positions are in the local ENU world frame (see ``docs/model.md``), starting at the
origin; the initial heading is random.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from scipy.signal import fftconvolve
from scipy.special import ndtr, ndtri

from uavcine.model.camera import DEFAULT_FPS
from uavcine.model.trajectory import Trajectory
from uavcine.util.validation import FloatArray, nonnegative_float, positive_float

__all__ = ["CyclistParams", "synthetic_cyclist"]

#: Spacing of the road nodes [m]. Small enough that the piecewise-constant curvature is a smooth
#: road at any scale that matters (0.5 m at 20 m radius is a 1.4 degree chord) and that a stop's
#: neighbouring node is only 0.5 m away; large enough that a one-hour ride is ~10^5 nodes.
_DS = 0.5

#: Minimum distance between two stops [m]: two stops closer than this are one junction. It also
#: keeps every stop node apart from the next, so no cell has zero speed at both ends.
_MIN_STOP_SPACING = 50.0

#: A Gaussian kernel is truncated at this many standard deviations (weights below 3e-4).
_KERNEL_TRUNCATE = 4.0


@dataclass(frozen=True, slots=True)
class CyclistParams:
    """Parameters of the synthetic road and rider. All SI: m, s, m/s, m/s^2.

    The defaults describe a recreational road cyclist on a rolling, moderately twisty road with
    a junction every ~2 km.

    Attributes
    ----------
    cruise_speed : float
        Time-averaged speed on an open road (no stops, no bend slower than the rider wants)
        [m/s]; 8 m/s = 28.8 km/h, a typical group-ride road speed. Stops add idle time and
        tight bends are taken slower, so the overall mean speed is lower (about 7 m/s with the
        defaults).
    speed_sd : float
        Standard deviation of the desired speed [m/s] (wind, effort, traffic), >= 0. Slow
        stretches last longer than fast ones, so the desired speed along the road has mean
        ``cruise_speed + speed_sd**2 / cruise_speed`` (the second-order correction that makes
        its harmonic mean, the time average, ``cruise_speed``). It is clipped to
        ``[0.2 * cruise_speed, mean + 3 * speed_sd]``.
    speed_length : float
        Correlation length of the desired speed along the road [m]: the desired speed changes
        over a few hundred metres.
    max_accel : float
        Largest forward acceleration [m/s^2]. 1.5 m/s^2 is a firm sprint out of a junction
        (0 to 8 m/s in 5.3 s).
    max_decel : float
        Largest braking deceleration [m/s^2]. 3 m/s^2 is firm but comfortable braking for a
        bicycle (the skid/pitch-over limit is ~5-6 m/s^2).
    max_lateral_accel : float
        Largest lateral (centripetal) acceleration ``v^2 * |kappa|`` [m/s^2]. 3 m/s^2 is a lean
        angle of atan(3 / 9.81) = 17 degrees, a brisk but safe cornering on dry tarmac; tight
        bends therefore bring the rider down to ``sqrt(3 * 20) = 7.7 m/s`` at a 20 m radius.
    stops_per_km : float
        Mean number of full stops per kilometre of road, >= 0 and <= 10. Stop positions are a
        renewal process: spacings are ``_MIN_STOP_SPACING`` plus an exponential.
    stop_duration_min, stop_duration_max : float
        A stop lasts a uniformly distributed time in this range [s] (a give-way to a red light).
    min_radius : float
        Smallest bend radius [m]; 20 m is a tight urban corner or a hairpin.
    bend_radius : float
        Median radius of the bends [m] (the curved part of the road), >= ``min_radius``.
    straight_fraction : float
        Fraction of the road that is exactly straight, in [0, 0.95].
    curvature_length : float
        Correlation length of the underlying curvature process [m]; a bend lasts roughly twice
        this.
    grade_sd : float
        Standard deviation of the road grade (rise over run, dimensionless), >= 0.
    max_grade : float
        Largest absolute grade; the grade is ``max_grade * tanh(grade_sd * X / max_grade)`` for a
        unit Gaussian process ``X``, so it never exceeds ``max_grade`` (6 % is a steep main road).
    grade_length : float
        Correlation length of the grade along the road [m].
    """

    cruise_speed: float = 8.0
    speed_sd: float = 1.0
    speed_length: float = 300.0
    max_accel: float = 1.5
    max_decel: float = 3.0
    max_lateral_accel: float = 3.0
    stops_per_km: float = 0.5
    stop_duration_min: float = 5.0
    stop_duration_max: float = 30.0
    min_radius: float = 20.0
    bend_radius: float = 80.0
    straight_fraction: float = 0.5
    curvature_length: float = 40.0
    grade_sd: float = 0.02
    max_grade: float = 0.06
    grade_length: float = 400.0

    def __post_init__(self) -> None:
        nonnegative = {"speed_sd", "stops_per_km", "stop_duration_min", "grade_sd"}
        unit_interval = {"straight_fraction"}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in nonnegative or f.name in unit_interval:
                checked = nonnegative_float(value, f.name)
            else:
                checked = positive_float(value, f.name)
            # Frozen: store the validated float (an int or numpy scalar in, a float out).
            object.__setattr__(self, f.name, checked)
        if self.straight_fraction > 0.95:
            raise ValueError(f"'straight_fraction' must be <= 0.95: {self.straight_fraction!r}")
        max_rate = 1000.0 / (2.0 * _MIN_STOP_SPACING)
        if self.stops_per_km > max_rate:
            raise ValueError(f"'stops_per_km' must be <= {max_rate:g}: {self.stops_per_km!r}")
        if self.stop_duration_max < self.stop_duration_min:
            raise ValueError(
                f"'stop_duration_max' must be >= stop_duration_min ({self.stop_duration_min!r}):"
                f" {self.stop_duration_max!r}"
            )
        if self.bend_radius < self.min_radius:
            raise ValueError(
                f"'bend_radius' must be >= min_radius ({self.min_radius!r}): {self.bend_radius!r}"
            )

    @property
    def mean_desired_speed(self) -> float:
        """Mean of the desired speed along the road [m/s].

        With ``v = c + d`` along the road, ``E[d] = 0`` and ``E[d^2] = sd^2``, the time average
        is the harmonic mean ``1 / E[1 / v] ~= c (1 - sd^2 / c^2)``; shifting the mean to
        ``c + sd^2 / c`` brings the time average back to ``c`` to second order.
        """
        return self.cruise_speed + self.speed_sd**2 / self.cruise_speed

    @property
    def max_speed(self) -> float:
        """Upper bound of the desired speed, hence of the speed [m/s]."""
        return self.mean_desired_speed + 3.0 * self.speed_sd


def synthetic_cyclist(
    duration_s: float,
    fps: float = DEFAULT_FPS,
    *,
    seed: int,
    params: CyclistParams = CyclistParams(),
) -> Trajectory:
    """Simulate a cyclist riding a random road for ``duration_s`` seconds.

    Parameters
    ----------
    duration_s : float
        Length of the ride [s], >= 0. The frames are ``t = k / fps`` for
        ``k = 0 .. floor(duration_s * fps)``.
    fps : float
        Frame rate [Hz], > 0.
    seed : int
        Seed of ``np.random.default_rng``, >= 0. The same seed and arguments give byte-identical
        arrays. Road geometry, desired speed, grade and stops use independent child streams, so
        changing e.g. ``stops_per_km`` leaves the road unchanged, and a longer ride with the same
        seed starts along the same road.
    params : CyclistParams
        Road and rider parameters.

    Returns
    -------
    Trajectory
        ``t`` (N,) [s]; ``position`` (N, 3) in the ENU world frame [m], starting at the origin;
        ``velocity`` (N, 3) [m/s], the exact derivative of ``position``: horizontal speed times
        the heading unit vector, plus speed times grade vertically. During a stop the velocity
        is exactly zero. Named ``synthetic-cyclist-<seed>``.

    Raises
    ------
    ValueError
        If ``duration_s`` < 0, ``fps`` <= 0 or ``seed`` is not a non-negative integer.

    Examples
    --------
    >>> traj = synthetic_cyclist(60.0, fps=30.0, seed=1)
    >>> traj.position.shape, traj.velocity.shape
    ((1801, 3), (1801, 3))
    >>> bool(traj.speed().max() <= CyclistParams().max_speed)
    True
    """
    duration = nonnegative_float(duration_s, "duration_s")
    rate = positive_float(fps, "fps")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"'seed' must be a non-negative integer: {seed!r}")
    p = params

    n_frames = math.floor(duration * rate + 1e-9) + 1
    t = np.arange(n_frames, dtype=np.float64) / rate

    # The speed never exceeds max_speed, so a road this long cannot be ridden in less than
    # `duration`; the margin covers the rounding of the node count.
    n_nodes = math.ceil((p.max_speed * duration + 10.0 * _DS) / _DS) + 1
    rng = np.random.default_rng(int(seed))
    rng_heading, rng_curv, rng_grade, rng_speed, rng_gaps, rng_dwell = rng.spawn(6)

    road = _road(n_nodes, p, rng_heading, rng_curv, rng_grade)
    stop_nodes, dwell = _stops(n_nodes, p, rng_gaps, rng_dwell)
    v_node = _speed_profile(road.kappa, p, rng_speed, stop_nodes)
    position, velocity = _ride(t, road, v_node, stop_nodes, dwell)
    return Trajectory(
        t=t, position=position, velocity=velocity, fps=rate, name=f"synthetic-cyclist-{seed}"
    )


@dataclass(frozen=True, slots=True)
class _Road:
    """The road on ``n`` nodes at arc lengths ``s_i = i * _DS`` [m].

    Attributes
    ----------
    kappa : ndarray, shape (n - 1,)
        Signed horizontal curvature of each cell [1/m] (positive turns left, counter-clockwise).
    psi : ndarray, shape (n,)
        Heading at each node [rad], from east towards north.
    xy : ndarray, shape (n, 2)
        East, north position of each node [m].
    grade : ndarray, shape (n,)
        Grade dz/ds at each node (dimensionless), linear along each cell.
    z : ndarray, shape (n,)
        Altitude of each node [m].
    """

    kappa: FloatArray
    psi: FloatArray
    xy: FloatArray
    grade: FloatArray
    z: FloatArray


def _road(
    n: int,
    p: CyclistParams,
    rng_heading: np.random.Generator,
    rng_curv: np.random.Generator,
    rng_grade: np.random.Generator,
) -> _Road:
    """Generate the road geometry on ``n`` nodes."""
    # Curvature: soft-threshold a unit Gaussian process X so a fraction `straight_fraction` of
    # the road is exactly straight (|X| < theta) and bends grow smoothly from zero:
    #   kappa = sign(X) * max(|X| - theta, 0) / (bend_radius * e_med),  |kappa| <= 1 / min_radius
    # where P(|X| < theta) = straight_fraction and e_med is the median of |X| - theta over the
    # bends, so the median bend radius is bend_radius (before the clip to min_radius).
    x = _smooth_gaussian(rng_curv, n - 1, p.curvature_length / _DS)
    theta = float(ndtri(0.5 * (1.0 + p.straight_fraction)))
    # P(|X| > theta + e) = P(|X| > theta) / 2  <=>  ndtr(-(theta + e)) = ndtr(-theta) / 2
    e_med = float(-ndtri(0.5 * ndtr(-theta))) - theta
    excess = np.maximum(np.abs(x) - theta, 0.0)
    kappa = np.clip(
        np.sign(x) * excess / (p.bend_radius * e_med), -1.0 / p.min_radius, 1.0 / p.min_radius
    )

    # Heading: psi_{i+1} = psi_i + kappa_i * ds (exact on an arc).
    psi0 = rng_heading.uniform(0.0, 2.0 * np.pi)
    psi = psi0 + np.concatenate(([0.0], np.cumsum(kappa * _DS)))

    # Exact arc chord: integral_0^ds (cos, sin)(psi + kappa u) du
    #                = ds * sinc(kappa ds / 2) * (cos, sin)(psi + kappa ds / 2),
    # with sinc(x) = sin(x) / x, stable as kappa -> 0 (np.sinc is sin(pi x) / (pi x)).
    step = _arc_chord(psi[:-1], kappa, np.full(n - 1, _DS))
    xy = np.vstack((np.zeros((1, 2)), np.cumsum(step, axis=0)))

    # Grade: bounded smooth process, |g| < max_grade; g ~ grade_sd * X while |g| << max_grade.
    g = p.max_grade * np.tanh(
        p.grade_sd * _smooth_gaussian(rng_grade, n, p.grade_length / _DS) / p.max_grade
    )
    # Grade linear along a cell => z_{i+1} = z_i + ds * (g_i + g_{i+1}) / 2 exactly.
    z = np.concatenate(([0.0], np.cumsum(0.5 * _DS * (g[:-1] + g[1:]))))
    return _Road(kappa=kappa, psi=psi, xy=xy, grade=g, z=z)


def _stops(
    n: int, p: CyclistParams, rng_gaps: np.random.Generator, rng_dwell: np.random.Generator
) -> tuple[np.ndarray, FloatArray]:
    """Stop nodes (int, shape (K,), increasing) and their durations [s], shape (K,)."""
    if p.stops_per_km == 0.0:
        return np.zeros(0, dtype=np.intp), np.zeros(0)
    road_length = (n - 1) * _DS
    mean_gap = 1000.0 / p.stops_per_km
    # Every gap is >= _MIN_STOP_SPACING, so this many gaps always reach the end of the road.
    # Drawing a count that depends only on the road length keeps the stream prefix-stable.
    count = math.ceil(road_length / _MIN_STOP_SPACING) + 1
    # Shifted exponential renewal process: gap = d_min + Exp(mean_gap - d_min), mean mean_gap.
    gaps = _MIN_STOP_SPACING + rng_gaps.exponential(mean_gap - _MIN_STOP_SPACING, size=count)
    dwell = rng_dwell.uniform(p.stop_duration_min, p.stop_duration_max, size=count)
    # A tiny rate (stops_per_km ~ 1e-300) makes gaps so long that the running sum overflows to
    # inf: those stops are beyond the road and dropped below, so the overflow is harmless.
    with np.errstate(over="ignore"):
        where = np.cumsum(gaps)
    # A stop on the last node would never be left; drop it (and the far-away ones of a tiny
    # rate before casting, which could overflow an integer).
    keep = where < road_length - _DS
    return np.rint(where[keep] / _DS).astype(np.intp), dwell[keep]


def _speed_profile(
    kappa: FloatArray, p: CyclistParams, rng_speed: np.random.Generator, stop_nodes: np.ndarray
) -> FloatArray:
    """Speed at each node [m/s], shape (n,), exactly zero at ``stop_nodes``."""
    n = kappa.shape[0] + 1
    v_desired = np.clip(
        p.mean_desired_speed + p.speed_sd * _smooth_gaussian(rng_speed, n, p.speed_length / _DS),
        0.2 * p.cruise_speed,
        p.max_speed,
    )
    u_cap = v_desired**2  # work with u = v^2, which the limits make piecewise linear in s

    # Bend speed: v^2 |kappa| <= a_lat on both cells that touch a node. u is linear along a cell,
    # so holding the bound at both ends holds it along the whole cell.
    k_abs = np.abs(kappa)
    k_node = np.maximum(np.concatenate(([0.0], k_abs)), np.concatenate((k_abs, [0.0])))
    u_bend = np.divide(p.max_lateral_accel, k_node, out=np.full(n, np.inf), where=k_node > 0.0)
    u_cap = np.minimum(u_cap, u_bend)
    u_cap[stop_nodes] = 0.0

    # Acceleration limits in terms of u (v dv/dt = (1/2) du/ds):
    #   u_{j+1} - u_j <= 2 a_max ds  (accelerate)   u_j - u_{j+1} <= 2 a_brake ds  (brake).
    # The largest u <= u_cap meeting both is the infimal convolution of u_cap with the cone
    #   c(d) = 2 a_max ds d (d >= 0),  2 a_brake ds (-d) (d < 0),  d = j - i in nodes:
    #   u_j = min_i (u_cap_i + c(j - i)) = min(forward_j, backward_j), with
    #   forward_j  = ca j + min_{i <= j} (u_cap_i - ca i)   (cumulative minimum, left to right)
    #   backward_j = -cb j + min_{i >= j} (u_cap_i + cb i)  (cumulative minimum, right to left).
    # c is subadditive, so u_j <= u_k + c(j - k) for all j, k: both limits hold everywhere.
    ca = 2.0 * p.max_accel * _DS
    cb = 2.0 * p.max_decel * _DS
    j = np.arange(n, dtype=np.float64)
    forward = ca * j + np.minimum.accumulate(u_cap - ca * j)
    backward = -cb * j + np.minimum.accumulate((u_cap + cb * j)[::-1])[::-1]
    # The cancellations above can leave -1e-11 where u should be 0; stops are exactly 0.
    u = np.maximum(np.minimum(forward, backward), 0.0)
    u[stop_nodes] = 0.0
    return np.sqrt(u)


def _ride(
    t: FloatArray,
    road: _Road,
    v_node: FloatArray,
    stop_nodes: np.ndarray,
    dwell: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Position (N, 3) [m] and velocity (N, 3) [m/s] at the frame times ``t`` (N,) [s]."""
    n = v_node.shape[0]
    # Constant acceleration along each cell: ds = (v_i + v_{i+1}) / 2 * dt_i. No cell has zero
    # speed at both ends (stops are >= _MIN_STOP_SPACING apart and nothing else is zero).
    dt_cell = 2.0 * _DS / (v_node[:-1] + v_node[1:])
    dwell_node = np.zeros(n)
    dwell_node[stop_nodes] = dwell
    moving_time = np.concatenate(([0.0], np.cumsum(dt_cell)))
    waited = np.cumsum(dwell_node)  # includes the wait at the node itself
    depart = moving_time + waited  # time the rider leaves node i [s]
    arrive = depart - dwell_node  # time the rider reaches node i [s]
    if arrive[-1] < t[-1]:  # pragma: no cover - guaranteed by the road length
        raise AssertionError("synthetic road too short for the requested duration")

    # Frame k lies in cell i (between nodes i and i+1) if depart_i <= t_k < depart_{i+1}: either
    # riding the cell (t_k < arrive_{i+1}) or waiting at a stop on node i+1.
    cell = np.clip(np.searchsorted(depart, t, side="right") - 1, 0, n - 2)
    tau = t - depart[cell]  # time since leaving node `cell` [s]
    # Only a stop node has a wait; elsewhere a frame at tau ~ dt_cell (rounding) is still riding.
    moving = ~((dwell_node[cell + 1] > 0.0) & (tau >= dt_cell[cell]))
    w = np.where(moving, np.clip(tau / dt_cell[cell], 0.0, 1.0), 1.0)
    v0 = v_node[cell]
    v1 = v_node[cell + 1]
    # v(tau) = v0 + a tau, a = (v1 - v0) / dt; written as a convex combination so v >= 0 exactly.
    speed = np.where(moving, (1.0 - w) * v0 + w * v1, 0.0)
    # Distance along the cell: sigma = (v0 + v(tau)) / 2 * tau (constant acceleration).
    sigma = np.where(moving, np.clip(0.5 * (v0 + speed) * tau, 0.0, _DS), _DS)

    kappa = road.kappa[cell]
    psi0 = road.psi[cell]
    heading = psi0 + kappa * sigma
    xy = road.xy[cell] + _arc_chord(psi0, kappa, sigma)
    g0 = road.grade[cell]
    dg = (road.grade[cell + 1] - g0) / _DS
    # z(sigma) = z_i + g_i sigma + (dg/ds) sigma^2 / 2,   dz/dt = v (g_i + (dg/ds) sigma).
    z = road.z[cell] + sigma * (g0 + 0.5 * dg * sigma)

    position = np.column_stack((xy, z))
    # d/dt position = (ds/dt) * d/ds position = v * (cos psi, sin psi, g): exact, no differencing.
    velocity = speed[:, None] * np.column_stack((np.cos(heading), np.sin(heading), g0 + dg * sigma))
    return position, velocity


def _arc_chord(psi: FloatArray, kappa: FloatArray, length: FloatArray) -> FloatArray:
    """Displacement along an arc of constant curvature, shape (..., 2) [m].

    ``integral_0^L (cos, sin)(psi + kappa u) du``
    ``= L sinc(kappa L / 2) (cos, sin)(psi + kappa L / 2)``, with ``sinc(x) = sin(x) / x``, for
    start heading ``psi`` [rad], curvature ``kappa`` [1/m] and arc length ``L`` [m].
    """
    half = 0.5 * kappa * length
    scale = length * np.sinc(half / np.pi)
    return np.stack((scale * np.cos(psi + half), scale * np.sin(psi + half)), axis=-1)


def _smooth_gaussian(rng: np.random.Generator, n: int, length: float) -> FloatArray:
    """A stationary, zero-mean, unit-variance Gaussian process on ``n`` grid points.

    Its autocorrelation is ``exp(-d^2 / (2 length^2))`` for a lag of ``d`` grid points: white
    noise convolved with a Gaussian kernel of standard deviation ``length / sqrt(2)`` (the
    autocorrelation of the output is the kernel convolved with itself). The kernel is normalised
    to unit energy so the output has unit variance. The noise is padded by the kernel half-width
    at both ends and only the fully-overlapping part is kept, so there are no edge effects.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of the white noise.
    n : int
        Number of grid points.
    length : float
        Correlation length in grid points.

    Returns
    -------
    ndarray, shape (n,)
    """
    width = length / math.sqrt(2.0)
    half = math.ceil(_KERNEL_TRUNCATE * width)
    offsets = np.arange(-half, half + 1, dtype=np.float64)
    kernel = np.exp(-0.5 * (offsets / max(width, 1e-12)) ** 2)
    kernel /= math.sqrt(float(np.sum(kernel**2)))
    noise = rng.standard_normal(n + 2 * half)
    out: FloatArray = fftconvolve(noise, kernel, mode="valid")
    return out

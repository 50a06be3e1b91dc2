"""UAV and gimbal dynamics: what the aircraft actually flies when it is sent to a setpoint.

The closed loop commands a camera position every frame (the motion's planned position in the
predicted TCS). At a shot's start, and after the target stops, that position jumps by tens of
metres in one frame while the heading estimate settles; a teleporting UAV (:data:`TELEPORT`,
the paper's simulator as we read it) is there at once, a real multirotor is not. This module flies
the commanded positions with the limits of a real aircraft and points the gimbal with the limits
of a real gimbal.

Limits of the default preset, :data:`M210_Z30` (the Zenmuse Z30 is the project's camera,
:data:`uavcine.model.camera.ZENMUSE_Z30`; DJI sells it for the Matrice 200 series), from DJI's
published specifications (dji.com/matrice-200-series/info and dji.com/zenmuse-z30/info, "Specs";
docs/sensing.md lists them with what is assumed):

* max horizontal speed 17 m/s (Matrice 210, P-mode, the positioning mode a filming autopilot
  flies in; A-mode 23 m/s);
* max ascent speed 5 m/s, max descent speed 3 m/s;
* max angular velocity: yaw 120 deg/s (pitch 300 deg/s);
* max pitch angle 30 deg in P-mode;
* Zenmuse Z30 gimbal, max controllable speed: pan 180 deg/s, tilt 120 deg/s.

The spec sheets give no acceleration. Assumed: a multirotor accelerates horizontally by tilting,
so at its maximum tilt theta its horizontal acceleration is at most g tan(theta) (thrust just
holding the weight; drag reduces it): g tan(30 deg) = 5.66 m/s^2. Vertically, 0.5 g = 4.9 m/s^2
(a thrust-to-weight margin of 1.5 up; the same is assumed down). The position loop's gain,
1.0 /s, is also assumed (PX4's default MPC_XY_P is 0.95 /s).

The UAV model (:func:`fly`) is a rate- and acceleration-limited tracker of the setpoint, stepped
at the frame rate: desired velocity = the setpoint's velocity (feed-forward, over a causal
window) + a position feedback that can always stop in time (the "square-root controller" of
PX4's and ArduPilot's position loops: gain k on small errors, sqrt(2 a e) on large ones), clipped
to the speed limits; the velocity moves towards it by at most a dt per step. Horizontal and
vertical limits are separate. The gimbal (:func:`point_gimbal`) rate-limits the pan and tilt
angles of the look direction.

Arrays are (C, M, ...) for C clips and M frames; positions in WCS (ENU) [m], times [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from uavcine.util.validation import FloatArray, as_finite, positive_float

__all__ = [
    "DYNAMICS",
    "M210_Z30",
    "TELEPORT",
    "UavLimits",
    "dynamics",
    "fly",
    "gimbal_angles",
    "gimbal_rotation",
    "limit_rates",
    "point_gimbal",
]

G = 9.80665  # standard gravity [m/s^2]


@dataclass(frozen=True, slots=True)
class UavLimits:
    """The flight and gimbal limits of one aircraft (SI units; ``inf`` = unlimited).

    Attributes
    ----------
    name : str
        The preset's name (:data:`DYNAMICS`).
    max_speed_h : float
        Max horizontal speed [m/s].
    max_speed_up, max_speed_down : float
        Max ascent and descent speeds [m/s].
    max_accel_h, max_accel_v : float
        Max horizontal and vertical accelerations [m/s^2].
    max_yaw_rate : float
        Max yaw rate of the airframe [rad/s]. Not binding here: the gimbal pans on its own
        (the Z30's pan range is +-320 deg), so the look direction's pan is limited by
        ``gimbal_pan_rate``; kept to document the aircraft.
    gimbal_pan_rate, gimbal_tilt_rate : float
        Max rates of the gimbal's pan (azimuth) and tilt (elevation) [rad/s].
    position_gain : float
        Gain of the position loop on small errors [1/s].
    feedforward_s : float
        Causal window over which the setpoint's velocity is estimated for the feed-forward [s].
    control_hz : float
        Rate of the position loop [Hz] (DJI's onboard SDK takes flight-control setpoints at up
        to 50 Hz; 10 Hz keeps :func:`fly` cheap, module docstring).
    """

    name: str
    max_speed_h: float
    max_speed_up: float
    max_speed_down: float
    max_accel_h: float
    max_accel_v: float
    max_yaw_rate: float
    gimbal_pan_rate: float
    gimbal_tilt_rate: float
    position_gain: float = 1.0
    feedforward_s: float = 0.5
    control_hz: float = 10.0

    def __post_init__(self) -> None:
        for name in (
            "max_speed_h",
            "max_speed_up",
            "max_speed_down",
            "max_accel_h",
            "max_accel_v",
            "max_yaw_rate",
            "gimbal_pan_rate",
            "gimbal_tilt_rate",
            "position_gain",
            "feedforward_s",
            "control_hz",
        ):
            value = float(getattr(self, name))
            if math.isnan(value) or value <= 0:
                raise ValueError(f"'{name}' must be > 0 (inf = unlimited): {value!r}")
            object.__setattr__(self, name, value)

    @property
    def teleports(self) -> bool:
        """Whether nothing is limited: the UAV is at every setpoint at once."""
        return all(
            math.isinf(v)
            for v in (
                self.max_speed_h,
                self.max_speed_up,
                self.max_speed_down,
                self.max_accel_h,
                self.max_accel_v,
                self.gimbal_pan_rate,
                self.gimbal_tilt_rate,
            )
        )


_INF = math.inf

#: No limits: the UAV is at its commanded position and the gimbal on its commanded direction at
#: every frame (the closed loop before dynamics, and the paper's reading).
TELEPORT = UavLimits("teleport", _INF, _INF, _INF, _INF, _INF, _INF, _INF, _INF)

#: DJI Matrice 210 with a Zenmuse Z30 (module docstring: the figures, the source, the assumptions).
M210_Z30 = UavLimits(
    "m210-z30",
    max_speed_h=17.0,
    max_speed_up=5.0,
    max_speed_down=3.0,
    max_accel_h=G * math.tan(math.radians(30.0)),
    max_accel_v=0.5 * G,
    max_yaw_rate=math.radians(120.0),
    gimbal_pan_rate=math.radians(180.0),
    gimbal_tilt_rate=math.radians(120.0),
)

#: The named readings of the closed loop's dynamics.
DYNAMICS: dict[str, UavLimits] = {p.name: p for p in (TELEPORT, M210_Z30)}


def dynamics(name: str) -> UavLimits:
    """The preset called ``name`` (:data:`DYNAMICS`)."""
    try:
        return DYNAMICS[name]
    except KeyError:
        raise ValueError(
            f"unknown dynamics {name!r}: expected one of {', '.join(DYNAMICS)}"
        ) from None


def fly(
    commanded: ArrayLike,
    fps: float,
    limits: UavLimits,
    *,
    v0: ArrayLike | None = None,
) -> FloatArray:
    """Fly the commanded positions with the aircraft's limits.

    Parameters
    ----------
    commanded : array_like, shape (C, M, 3)
        Setpoints at the frame times k / fps, WCS (z up) [m].
    fps : float
        Frame rate [Hz].
    limits : UavLimits
        Speeds, accelerations, gain and control rate (:data:`TELEPORT` returns ``commanded``
        unchanged).
    v0 : array_like, shape (C, 3), optional
        Velocity at frame 0 [m/s] (default at rest), clipped to the speed limits. The UAV starts
        at ``commanded[:, 0]``.

    Returns
    -------
    ndarray, shape (C, M, 3)
        Positions flown at the frames [m].

    Notes
    -----
    The position loop runs every T = round(fps / control_hz) frames (dt = T / fps) on the
    setpoint s of its first frame; with e = s - p:

    * v_des = v_ff + e min(k_p, sqrt(2 a / |e|)), horizontal and vertical apart, where v_ff is the
      setpoint's velocity over the last W = round(feedforward_s fps) frames (fewer at the start),
      or 0 where that is beyond the speed limits (a jump, not a motion);
    * v_des is clipped to max_speed_h horizontally and to [-max_speed_down, max_speed_up];
    * the acceleration a = (v_des - v) / dt, its horizontal and vertical norms clipped to
      max_accel_h and max_accel_v, is held over the period, and the frames inside it get
      p + v tau + a tau^2 / 2 (exact for a held acceleration; the speeds in between stay within
      the limits, which are convex).

    The per-period work is ~25 numpy operations on (3, C) arrays, so a call costs about M / T
    times 15-30 us for tens of clips (benchmarks/bench_dynamics.py); the frames are filled in
    one vectorised step at the end.

    Examples
    --------
    >>> s = np.zeros((1, 150, 3)); s[:, 30:, 0] = 10.0  # a 10 m step after 1 s
    >>> p = fly(s, 30.0, M210_Z30)
    >>> bool(p[0, 30, 0] < 0.1 and abs(p[0, -1, 0] - 10.0) < 0.5)
    True
    >>> bool((fly(s, 30.0, TELEPORT) == s).all())
    True
    """
    sp = as_finite(commanded, "commanded")
    if sp.ndim != 3 or sp.shape[-1] != 3 or sp.shape[1] == 0:
        raise ValueError(f"'commanded' must have shape (C, M, 3), M >= 1: got {sp.shape}")
    fps = positive_float(fps, "fps")
    if limits.teleports:
        return sp.copy()
    c, m, _ = sp.shape
    period = max(1, round(fps / limits.control_hz))
    dt = period / fps
    vel = np.zeros((c, 3)) if v0 is None else as_finite(v0, "v0").astype(np.float64, copy=True)
    if vel.shape != (c, 3):
        raise ValueError(f"'v0' must have shape ({c}, 3): got {vel.shape}")
    _clip_speed(vel, limits)

    # The loop's inputs at the period starts, axis-major (S, 3, C) so that every operation
    # below works on contiguous rows.
    starts = np.arange(0, m, period)
    w = max(1, round(limits.feedforward_s * fps))
    back = np.maximum(starts - w, 0)
    span = np.maximum(starts - back, 1) / fps
    ff = (sp[:, starts] - sp[:, back]) / span[None, :, None]
    # A setpoint moving faster than the UAV can fly is a jump (the heading settling), not a
    # motion to follow: feeding it forward would make the UAV overshoot.
    jump = np.hypot(ff[..., 0], ff[..., 1]) > limits.max_speed_h
    jump |= (ff[..., 2] > limits.max_speed_up) | (ff[..., 2] < -limits.max_speed_down)
    ff[jump] = 0.0
    s_rows = np.ascontiguousarray(sp[:, starts].transpose(1, 2, 0))
    ff_rows = np.ascontiguousarray(ff.transpose(1, 2, 0))

    n = starts.size
    p_at = np.empty((n, 3, c))
    v_at = np.empty((n, 3, c))
    a_at = np.empty((n, 3, c))
    p = sp[:, 0].T.copy()  # a copy: for one clip the transpose is contiguous, so a view
    v = np.ascontiguousarray(vel.T)
    e = np.empty((3, c))
    vd = np.empty((3, c))
    nrm = np.empty((2, c))
    two_a = np.array([[2.0 * limits.max_accel_h], [2.0 * limits.max_accel_v]])
    dv_max = np.array([[limits.max_accel_h], [limits.max_accel_v]]) * dt
    kp = limits.position_gain
    vh, vup, vdn = limits.max_speed_h, limits.max_speed_up, limits.max_speed_down
    for i in range(n):
        p_at[i] = p
        v_at[i] = v
        np.subtract(s_rows[i], p, out=e)
        _norms_into(e, nrm)
        np.maximum(nrm, 1e-12, out=nrm)
        np.divide(two_a, nrm, out=nrm)
        np.sqrt(nrm, out=nrm)
        np.minimum(nrm, kp, out=nrm)  # the feedback gain, horizontal and vertical
        np.multiply(e[:2], nrm[0], out=vd[:2])
        np.multiply(e[2], nrm[1], out=vd[2])
        vd += ff_rows[i]
        h = np.hypot(vd[0], vd[1], out=nrm[0])
        np.maximum(h, vh, out=h)
        np.divide(vh, h, out=h)
        vd[:2] *= h
        np.minimum(vd[2], vup, out=vd[2])  # np.clip costs several times more on small arrays
        np.maximum(vd[2], -vdn, out=vd[2])
        vd -= v  # the velocity change asked for
        _norms_into(vd, nrm)
        np.maximum(nrm, dv_max, out=nrm)
        np.divide(dv_max, nrm, out=nrm)
        vd[:2] *= nrm[0]
        vd[2] *= nrm[1]
        np.divide(vd, dt, out=a_at[i])
        p += (v + 0.5 * vd) * dt
        v += vd

    # Every frame from its period's start state under the held acceleration.
    frame = np.arange(m)
    which = frame // period
    tau = ((frame - starts[which]) / fps)[:, None, None]
    out = p_at[which] + v_at[which] * tau + 0.5 * a_at[which] * tau**2
    return np.ascontiguousarray(out.transpose(2, 0, 1))


def _norms_into(v: FloatArray, out: FloatArray) -> None:
    """The horizontal and vertical magnitudes of v (3, C) into out (2, C)."""
    np.hypot(v[0], v[1], out=out[0])
    np.abs(v[2], out=out[1])


def _clip_speed(v: FloatArray, limits: UavLimits) -> None:
    """Clip v (C, 3) in place: horizontal norm to max_speed_h, z to [-down, up]."""
    h = np.hypot(v[:, 0], v[:, 1])
    over = h > limits.max_speed_h
    if over.any():
        v[over, :2] *= (limits.max_speed_h / h[over])[:, None]
    np.clip(v[:, 2], -limits.max_speed_down, limits.max_speed_up, out=v[:, 2])


def gimbal_angles(look: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Pan (azimuth from east towards north) and tilt (elevation, up > 0) [rad] of look
    directions (..., 3), WCS. A vertical direction has pan 0."""
    o = as_finite(look, "look")
    d = np.hypot(o[..., 0], o[..., 1])
    return np.arctan2(o[..., 1], o[..., 0]), np.arctan2(o[..., 2], d)


def gimbal_rotation(pan: ArrayLike, tilt: ArrayLike) -> FloatArray:
    """Zero-roll ``cam_from_wcs`` (..., 3, 3) of a gimbal at ``pan``, ``tilt`` [rad].

    The rows are those of :func:`uavcine.model.geometry.look_at_rotation` for the direction
    (cos tilt cos pan, cos tilt sin pan, sin tilt): r1 = (sin pan, -cos pan, 0) horizontal to
    the right of the view, r3 the optical axis, r2 = r3 x r1 (image y, down).
    """
    p = np.asarray(pan, dtype=np.float64)
    t = np.asarray(tilt, dtype=np.float64)
    cp, sp, ct, st = np.cos(p), np.sin(p), np.cos(t), np.sin(t)
    r1 = np.stack([sp, -cp, np.zeros_like(cp)], axis=-1)
    r3 = np.stack([ct * cp, ct * sp, st], axis=-1)
    r2 = np.cross(r3, r1)
    return np.stack([r1, r2, r3], axis=-2)


def limit_rates(angles: ArrayLike, fps: float, rate: float, *, wrap: bool = False) -> FloatArray:
    """Rate-limit angle sequences: y_0 = x_0, y_k = y_(k-1) + clip(x_k - y_(k-1), +-rate/fps).

    Parameters
    ----------
    angles : array_like, shape (C, M)
        Desired angles at the frames [rad].
    fps : float
        Frame rate [Hz].
    rate : float
        Max rate [rad/s] (``inf``: the input is returned).
    wrap : bool
        Whether angles are azimuths: differences are taken modulo 2 pi (shortest turn) and the
        output is wrapped to (-pi, pi].

    Returns
    -------
    ndarray, shape (C, M)
        The angles reached [rad]; equal to the input wherever the limiter has caught up.

    Notes
    -----
    Frames where every clip is on its desired angle and the next change is within the limit
    cost nothing: the loop over frames runs only from a violation until every clip has caught
    up, so a gimbal that seldom saturates is nearly free.

    Examples
    --------
    >>> limit_rates([[0.0, 1.0, 1.0, 1.0]], 10.0, 5.0).round(2).tolist()
    [[0.0, 0.5, 1.0, 1.0]]
    """
    x = as_finite(angles, "angles")
    if x.ndim != 2:
        raise ValueError(f"'angles' must have shape (C, M): got {x.shape}")
    fps = positive_float(fps, "fps")
    y = x.copy()
    if math.isinf(rate) or x.shape[1] < 2:
        return y
    step = float(rate) / fps
    m = x.shape[1]
    # Frames whose desired change from the previous frame exceeds the limit in some clip.
    jumps = np.flatnonzero((np.abs(_diff(x[:, 1:], x[:, :-1], wrap)) > step).any(axis=0)) + 1
    k = 1
    while k < m:
        # Caught up at k - 1 (y == x there): the next frame that needs the limiter.
        nxt = int(np.searchsorted(jumps, k))
        if nxt == jumps.size:
            break
        k = int(jumps[nxt])
        while k < m:
            dk = _diff(x[:, k], y[:, k - 1], wrap)
            # np.clip and np.angle, called as their ufuncs (the same floats; their Python
            # wrappers cost several times the arithmetic on a few clips, once per frame here).
            yk = y[:, k - 1] + np.minimum(np.maximum(dk, -step), step)
            if wrap:
                unit = np.exp(1j * yk)
                yk = np.arctan2(unit.imag, unit.real)
            y[:, k] = yk
            k += 1
            if np.abs(dk).max() <= step:  # every clip reached its desired angle
                y[:, k - 1] = x[:, k - 1]
                break
    return y


def _diff(a: FloatArray, b: FloatArray, wrap: bool) -> FloatArray:
    d = a - b
    if wrap:
        d = (d + np.pi) % (2.0 * np.pi) - np.pi
    return d


def point_gimbal(
    camera: ArrayLike, target: ArrayLike, fps: float, limits: UavLimits
) -> tuple[FloatArray, FloatArray]:
    """Point the gimbal from ``camera`` at ``target`` (both (C, M, 3), WCS [m]) within its pan
    and tilt rates.

    Returns
    -------
    pan, tilt : ndarray, shape (C, M)
        The angles reached [rad] (:func:`gimbal_angles`; :func:`gimbal_rotation` makes the
        rotation). A target straight above or below holds the previous pan.
    """
    o = as_finite(target, "target") - as_finite(camera, "camera")
    if o.ndim != 3 or o.shape[-1] != 3:
        raise ValueError(f"'camera' and 'target' must have shape (C, M, 3): got {o.shape}")
    pan, tilt = gimbal_angles(o)
    vertical = np.hypot(o[..., 0], o[..., 1]) == 0
    if vertical.any():  # no azimuth: keep the last one (forward fill along the frames)
        idx = np.where(~vertical, np.arange(o.shape[1]), 0)
        np.maximum.accumulate(idx, axis=1, out=idx)
        pan = np.take_along_axis(pan, idx, axis=1)
    pan = limit_rates(pan, fps, limits.gimbal_pan_rate, wrap=True)
    tilt = limit_rates(tilt, fps, limits.gimbal_tilt_rate)
    return pan, tilt

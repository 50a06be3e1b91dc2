"""The visually servoed gimbal (``aim: visual``): pan and tilt commanded from the tracker's box.

Follow-me drones (DJI ActiveTrack, Skydio, ArduPilot's ``CAMERA_TRACK_RECTANGLE``) keep the
subject framed with the tracker's box, not with GNSS. The servo here is the kind flight stacks
run: the box's offset from the image centre, turned into the direction of the subject it shows
(the ray through the box's centre, with the gimbal's attitude at the capture), gives the angular
error e = (pan of the ray - pan, tilt of the ray - tilt) [rad]; a PI controller with
feed-forward commands the gimbal's rates,

    I_k = I_(k-1) + e_j / F,    w_k = Kp e_j + Ki I_k + w_ff,k,    j = k + 1 - L,
    w_k clipped to +-rate per axis,    angle_(k+1) = angle_k + w_k / F,

with the latency L >= 1 frames (the box of frame j steers frame j + L: L = 1 is the least, the
box of frame k being known only after frame k), the feed-forward w_ff the GNSS estimate's
line-of-sight rate (the predicted subject seen from where the UAV's receiver says it is, over
the dynamics' causal feed-forward window: a one-frame rate of a GNSS prediction is its noise),
and the integral frozen on an axis whose command saturates (anti-windup). Before the first
latency-delayed box arrives the error is 0 (feed-forward only). The gimbal starts on the
subject (the tracker is initialised on it at the clip's first frame).

In the geometric ground truth the box is the subject's true image, so its ray is the true
direction from the camera to the subject (:func:`servo_gimbal`, no OpenCV); with the tracker
ground truth it is the tracker's box (:mod:`uavcine.experiments.tracker_servo`), so a tracker
that drifts drags the gimbal with it. Both drive the one kernel, :class:`GimbalServo`: the batch
path steps it over the frames on (C,) arrays of all clips at once (a sequential recursion, like
:func:`uavcine.loop.dynamics.fly`), the tracker's path on one clip, frame by frame.

Defaults (:data:`uavcine.loop.params.PARAMS`): Kp = 6 /s and Ki = 3.6 /s^2 are a design for
60 deg of phase margin behind L + 1/2 frames at L = 2 and 30 fps (params.py says how; this
kernel's delay is L - 1/2 frames, so the exact discrete loop has 67 deg), the rate limit the
Zenmuse Z30's 180 deg/s pan (its 120 deg/s tilt is the m210-z30 dynamics' own limit, which the
servo obeys too). DJI publishes no gains and no latency: those are assumptions.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from uavcine.loop.config import SimulationConfig
from uavcine.loop.dynamics import UavLimits, gimbal_angles
from uavcine.util.validation import FloatArray

__all__ = [
    "GimbalAngles",
    "GimbalServo",
    "Servo",
    "angle_error",
    "line_of_sight_rates",
    "ray_angles",
    "servo_gimbal",
]


class GimbalAngles(NamedTuple):
    """A gimbal's attitude over frames, by name: pan and tilt, each (C, M) [rad] (the axes of
    :func:`uavcine.loop.dynamics.gimbal_rotation`)."""

    pan: FloatArray
    tilt: FloatArray


@dataclass(frozen=True, slots=True)
class Servo:
    """The servo's parameters (SI units).

    Attributes
    ----------
    kp : float
        Proportional gain [1/s].
    ki : float
        Integral gain [1/s^2].
    feedforward : bool
        Whether the estimated line-of-sight rate is fed forward.
    pan_rate, tilt_rate : float
        Rate limits [rad/s] (the servo's and the gimbal's, the smaller).
    latency : int
        Capture-to-command latency L [frames], >= 1.
    feedforward_frames : int
        The causal window of the feed-forward's rate [frames] (the dynamics' ``feedforward_s``,
        the UAV's own feed-forward window).
    """

    kp: float
    ki: float
    feedforward: bool
    pan_rate: float
    tilt_rate: float
    latency: int
    feedforward_frames: int = 1

    @classmethod
    def of(cls, config: SimulationConfig, limits: UavLimits) -> Servo:
        """The servo of a :class:`~uavcine.loop.config.SimulationConfig` flown with ``limits``."""
        return cls(
            kp=config.servo_kp,
            ki=config.servo_ki,
            feedforward=config.servo_feedforward,
            pan_rate=min(config.servo_rate, limits.gimbal_pan_rate),
            tilt_rate=min(config.servo_rate, limits.gimbal_tilt_rate),
            latency=config.servo_latency,
            feedforward_frames=max(1, round(limits.feedforward_s * config.fps)),
        )


class GimbalServo:
    """The servo's recursion, on C gimbals at once (module docstring): the one kernel of the
    batch path and of the tracker's.

    ``angle`` (2, C) is the gimbal's (pan, tilt) at the current frame k [rad]; :meth:`advance`
    takes frame k's angular error (2, C) (NaN: no box) and feed-forward (2, C) [rad/s] and moves
    it to frame k + 1.
    """

    def __init__(self, start: FloatArray, servo: Servo, fps: float) -> None:
        self.angle = np.array(start, dtype=np.float64).reshape(2, -1)
        self._servo = servo
        self._dt = 1.0 / fps
        self._integral = np.zeros_like(self.angle)
        self._rate = np.array([[servo.pan_rate], [servo.tilt_rate]])
        # Errors captured but not yet acted on: the box of frame j steers frame j + L.
        self._queue: deque[FloatArray] = deque()
        self._w = np.empty_like(self.angle)

    def advance(self, error: FloatArray, feedforward: FloatArray) -> FloatArray:
        """Frame k's error e_k and feed-forward (2, C) in; the angles at k + 1 (2, C) out."""
        s = self._servo
        self._queue.append(np.nan_to_num(np.asarray(error, dtype=np.float64), nan=0.0))
        e = self._queue.popleft() if len(self._queue) >= s.latency else None
        w = self._w
        if e is None:
            np.copyto(w, feedforward)
        else:
            trial = self._integral + e * self._dt
            np.multiply(e, s.kp, out=w)
            w += s.ki * trial
            w += feedforward
            # Anti-windup: integrate only where the command is within the rate limit.
            free = np.abs(w) <= self._rate
            np.copyto(self._integral, trial, where=free)
        np.minimum(w, self._rate, out=w)
        np.maximum(w, -self._rate, out=w)
        self.angle += w * self._dt
        pan = self.angle[0]
        pan -= 2.0 * np.pi * np.round(pan / (2.0 * np.pi))  # to [-pi, pi]
        return self.angle


def angle_error(target: FloatArray, angle: FloatArray) -> FloatArray:
    """(pan, tilt) of ``target`` minus ``angle`` (2, ...) [rad], the pan the shortest turn."""
    e = target - angle
    e[0] = (e[0] + np.pi) % (2.0 * np.pi) - np.pi
    return e


def ray_angles(direction: FloatArray) -> FloatArray:
    """(pan, tilt) (2, ...) [rad] of WCS directions (..., 3) (:func:`uavcine.loop.dynamics.
    gimbal_angles`)."""
    return np.stack(gimbal_angles(direction))


def line_of_sight_rates(
    camera: FloatArray, target: FloatArray, fps: float, window: int
) -> FloatArray:
    """The feed-forward: the rate of the line of sight from ``camera`` to ``target`` (C, M, 3)
    [m] over the last ``window`` frames up to k + 1 (fewer at the start), (2, C, M) [rad/s].

    Causal: the prediction of k + 1 is known at k. Over one frame the rate of a GNSS
    prediction is mostly its noise (sigma 0.25 m at 30 m and 30 fps: ~0.8 rad/s); over W
    frames that falls as W^(3/2)."""
    a = ray_angles(target - camera)
    m = a.shape[2]
    k = np.arange(m)
    head = np.minimum(k + 1, m - 1)
    back = np.maximum(head - window, 0)
    span = np.maximum(head - back, 1) / fps
    return angle_error(a[:, :, head], a[:, :, back].copy()) / span


def servo_gimbal(
    camera: FloatArray,
    subject: FloatArray,
    estimated_camera: FloatArray,
    estimated_subject: FloatArray,
    fps: float,
    servo: Servo,
) -> GimbalAngles:
    """The servo's pan and tilt (C, M) [rad] over M frames of C clips, the box on the subject's
    true image (the geometric ground truth's box).

    Parameters
    ----------
    camera, subject : ndarray, shape (C, M, 3)
        Where the camera and the subject truly are, WCS [m]: the box's ray is the direction
        between them.
    estimated_camera, estimated_subject : ndarray, shape (C, M, 3)
        What the UAV knows of them (its receiver's fix, the GNSS prediction of the subject) [m]:
        the feed-forward's line of sight.
    fps : float
        Frame rate [Hz].
    servo : Servo
        Gains, rate limits, latency.
    """
    truth = ray_angles(subject - camera)  # (2, C, M)
    ff = (
        line_of_sight_rates(estimated_camera, estimated_subject, fps, servo.feedforward_frames)
        if servo.feedforward
        else np.zeros_like(truth)
    )
    m = truth.shape[2]
    out = np.empty_like(truth)
    run = GimbalServo(truth[:, :, 0], servo, fps)
    out[:, :, 0] = run.angle
    for k in range(m - 1):
        out[:, :, k + 1] = run.advance(angle_error(truth[:, :, k], run.angle.copy()), ff[:, :, k])
    if not math.isfinite(float(np.abs(out).max(initial=0.0))):
        raise ValueError("the servo's angles are not finite (a subject at the camera?)")
    return GimbalAngles(out[0], out[1])

"""A sampled trajectory of a point (the target or the UAV) in the world frame.

The world frame (WCS) is a local East-North-Up tangent frame: axis i east, j north, k up, metres.
See ``docs/model.md`` for every convention.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavcine.util.validation import FloatArray


@dataclass(frozen=True, slots=True)
class Trajectory:
    """Positions and velocities sampled at a fixed frame rate.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times [s], uniformly spaced by ``1 / fps``, starting at 0.
    position : ndarray, shape (N, 3)
        Positions in the world frame (ENU) [m].
    velocity : ndarray, shape (N, 3)
        Velocities in the world frame [m/s], the derivative of the interpolant (not a finite
        difference of ``position``).
    fps : float
        Sample rate [Hz].
    name : str
        Where it came from (a file and segment, or ``synthetic-cyclist-<seed>``).
    """

    t: FloatArray
    position: FloatArray
    velocity: FloatArray
    fps: float
    name: str = ""

    def __post_init__(self) -> None:
        n = self.t.shape[0]
        if self.t.ndim != 1:
            raise ValueError(f"'t' must have shape (N,): got {self.t.shape}")
        for field in ("position", "velocity"):
            arr = getattr(self, field)
            if arr.shape != (n, 3):
                raise ValueError(f"'{field}' must have shape ({n}, 3): got {arr.shape}")
        if not self.fps > 0:
            raise ValueError(f"'fps' must be > 0: {self.fps!r}")

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """Time from the first to the last sample [s]."""
        return float(self.t[-1] - self.t[0]) if len(self) else 0.0

    def clip(self, start: int, stop: int) -> Trajectory:
        """Samples ``start:stop``, with times restarted at 0."""
        t = self.t[start:stop]
        return Trajectory(
            t=t - t[0] if t.size else t,
            position=self.position[start:stop],
            velocity=self.velocity[start:stop],
            fps=self.fps,
            name=f"{self.name}[{start}:{stop}]",
        )

    def speed(self) -> FloatArray:
        """Horizontal speed [m/s], shape (N,)."""
        return np.hypot(self.velocity[:, 0], self.velocity[:, 1])

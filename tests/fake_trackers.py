"""Trackers with known boxes, for the servoed gimbal's tests (the tracker's box steers it)."""

from __future__ import annotations

import numpy as np


class Drifting:
    """A tracker whose box slides along image x by ``step`` px a frame from where it started,
    whatever the image shows: drift, as a tracker that has latched onto the background."""

    def __init__(self, step: float) -> None:
        self.step = step
        self.box = np.zeros(4)

    def init(self, frame: np.ndarray, box: np.ndarray) -> None:
        self.box = np.array(box, dtype=np.float64)

    def update(self, frame: np.ndarray) -> tuple[bool, np.ndarray]:
        self.box = self.box + np.array([self.step, 0.0, 0.0, 0.0])
        return True, self.box.copy()

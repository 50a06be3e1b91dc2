"""The camera's artefacts around the rasteriser: the motion blur's sub-frame times and their mean,
the rolling shutter's bands of rows, and the sensor noise (docs/scenes.md, "The camera's
artefacts"; H.264 is :mod:`uavcine.vision.scene3d.codec`)."""

from __future__ import annotations

import itertools
import zlib

import numpy as np

from uavcine.util.validation import FloatArray

__all__ = ["SensorNoise", "blur_times", "mean_of_subframes", "shutter_bands"]


def blur_times(exposure_s: float, samples: int) -> list[float]:
    """The sub-frames' times [s] relative to the frame's: t_k = exposure_s ((k + 0.5) / K - 1/2)
    for k < K = ``samples`` (odd), the middle one exactly 0 (so that it is the plain frame)."""
    mid = samples // 2
    return [
        0.0 if samples == 1 or k == mid else exposure_s * ((k + 0.5) / samples - 0.5)
        for k in range(samples)
    ]


def shutter_bands(
    height_px: int, readout_s: float, slices: int
) -> list[tuple[tuple[int, int], float]]:
    """The rolling shutter's bands: ((v0, v1), t) for ``slices`` bands of rows [v0, v1) of an
    image ``height_px`` high, t [s] the time of the band's middle row relative to the frame's.

    Row v (0 at the top, read first) is exposed at t(v) = readout_s ((v + 1/2) / H - 1/2): the
    readout is centred on the frame's time, so the middle row sees the frame's view and the ROI
    (the subject at the frame's time) is the subject where the middle rows see it. A band takes
    its middle row's time, t = readout_s ((v0 + v1) / 2 / H - 1/2); with one band per row it is
    t(v) exactly.
    """
    k = min(int(slices), int(height_px))
    edges = [round(i * height_px / k) for i in range(k + 1)]
    return [
        ((v0, v1), readout_s * ((v0 + v1) / 2 / height_px - 0.5))
        for v0, v1 in itertools.pairwise(edges)
    ]


def mean_of_subframes(subframes: list[np.ndarray]) -> np.ndarray:
    """The rounded mean of K uint8 images (..., 3), uint8 (a single one as it is)."""
    if len(subframes) == 1:
        return np.ascontiguousarray(subframes[0])
    acc = subframes[0].astype(np.uint16)
    for sub in subframes[1:]:
        acc += sub
    k = len(subframes)
    return ((acc + k // 2) // k).astype(np.uint8)


class SensorNoise:
    """Gaussian sensor noise of ``sigma_dn`` [DN] per channel, seeded by ``seed``, the frame's
    index and a hash of the view (same inputs, same bytes).

    Each frame adds a window, at an offset drawn from the frame's seed, of a seeded noise field
    twice the frame's size (drawn once per renderer: a whole-frame Gaussian draw per frame would
    cost more than the rasterisation).
    """

    def __init__(self, sigma_dn: float, seed: int) -> None:
        self.sigma_dn = float(sigma_dn)
        self.seed = int(seed)
        self._bank: np.ndarray | None = None

    def add(
        self, image: np.ndarray, cam: FloatArray, rot: FloatArray, frame_index: int
    ) -> np.ndarray:
        """``image`` (H, W, 3) uint8 with the noise of the view (camera ``cam``, ``rot``) and
        frame ``frame_index``, clipped to 0-255."""
        h, w = image.shape[:2]
        if self._bank is None:
            rng = np.random.default_rng([self.seed, 7])
            field = rng.standard_normal((2 * h, 2 * w, 3), dtype=np.float32)
            self._bank = np.round(field * np.float32(self.sigma_dn)).astype(np.int16)
        view = zlib.crc32(np.concatenate([cam, rot.ravel()]).tobytes())
        rng = np.random.default_rng([self.seed, frame_index, view])
        dy, dx = (int(v) for v in rng.integers(0, (h, w)))
        noisy = image + self._bank[dy : dy + h, dx : dx + w]
        return np.clip(noisy, 0, 255).astype(np.uint8)

"""The procedural, seeded, periodic ground texture the renderer warps, with its mip levels.

Every layer is periodic over the tile (FFT noise, roads along the tile's axes and its diagonal,
lane-marking dashes whose period divides the tile), so the wrapped texture has no seams; see
:mod:`uavcine.vision.render` for how the camera sees it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.fft
from numpy.typing import NDArray

from uavcine.util.extras import require
from uavcine.util.validation import positive_float

with require("vision"):
    import cv2

__all__ = ["MIN_TILED_PX", "GroundTexture", "make_ground_texture"]

U8Image = NDArray[np.uint8]
BoolArray = NDArray[np.bool_]

#: Smallest side of a tiled mip level [texels] (see :class:`GroundTexture`).
MIN_TILED_PX = 1024


@dataclass(frozen=True, slots=True, eq=False)
class GroundTexture:
    """A periodic ground texture and its mip levels.

    Attributes
    ----------
    tiled : tuple of ndarray, each of shape (S_L, S_L, 4), uint8
        What the renderer warps: mip level L (level 0 first; level L averages 2^L x 2^L texels of
        level 0, ``INTER_AREA``) repeated k_L x k_L times, S_L = k_L N / 2^L = max(2 N / 2^L,
        :data:`MIN_TILED_PX`). OpenCV's warp is ~5x slower on pixels that map outside the array
        (its ``BORDER_WRAP`` path) than inside: the renderer places the view's centre in the middle
        tile, so a view up to (S_L - N_L) / 2 texels around it stays on the fast path wherever the
        camera is. BGRA because the wrapped warp has a fast path for four channels that three lack
        (1.1 ms against 2.4 ms at 640x360, one thread).
    texel_m : float
        Ground size of a level-0 texel [m]; level L has texels of texel_m * 2^L.
    seed : int
        Seed it was generated from.
    """

    tiled: tuple[U8Image, ...]
    texel_m: float
    seed: int
    size_px: int

    @property
    def levels(self) -> tuple[U8Image, ...]:
        """The mip levels themselves, one tile each, shape (N / 2^L, N / 2^L, 4) (views)."""
        return tuple(t[: self.size_px >> i, : self.size_px >> i] for i, t in enumerate(self.tiled))

    @property
    def period_m(self) -> float:
        """Side of the tile the ground repeats with [m]: N * texel_m."""
        return self.size_px * self.texel_m


@functools.lru_cache(maxsize=4)
def make_ground_texture(
    seed: int = 0, size_px: int = 1024, texel_m: float = 0.2, *, min_level_px: int = 32
) -> GroundTexture:
    """Procedural, seeded, periodic ground: parcels, bushes, grain and roads.

    Every layer is periodic over the tile (FFT noise, roads along the tile's axes and its diagonal,
    lane-marking dashes whose period divides the tile), so the wrapped texture has no seams.
    Cached: the same arguments give the same (read-only) object.

    Parameters
    ----------
    seed : int
        Seed of ``numpy.random.default_rng``: same seed, same texture.
    size_px : int
        N, the tile side [texels]; a power of two >= 256 (for the mip levels).
    texel_m : float
        Ground size of a texel [m]. The default tile is 204.8 m across; with the tiling of the mip
        levels the default texture takes 36 MB.
    min_level_px : int
        Smallest mip level to build [texels].

    Returns
    -------
    GroundTexture
    """
    n = int(size_px)
    if n < 256 or n & (n - 1):
        raise ValueError(f"'size_px' must be a power of two >= 256: {size_px!r}")
    texel = positive_float(texel_m, "texel_m")
    rng = np.random.default_rng(seed)

    # Smooth noise is generated coarse and upsampled (periodically): same look, a fraction of the
    # FFT work. Parcels are field-sized blobs, bushes ~2-5 m, grain a blurred white noise.
    parcels = _upsample_periodic(_periodic_noise(rng, n // 8, beta=2.6, k_min=3.0), n)
    bushes = _upsample_periodic(_periodic_noise(rng, n // 4, beta=2.0, k_min=n * texel / 20), n)
    white = np.pad(rng.standard_normal((n, n), dtype=np.float32), 2, mode="wrap")
    grain = cv2.GaussianBlur(white, (5, 5), 0.8)[2:-2, 2:-2]
    grain = (grain / grain.std()).astype(np.float32)

    # A class per texel, then one palette gather: cheaper than blending full colour planes.
    grass, dry, soil, tree, asphalt, marking = range(6)
    palette = np.array(
        [[55, 125, 75], [75, 150, 160], [60, 95, 125], [35, 75, 40], [85, 85, 88], [225] * 3],
        np.float32,
    )
    grain_gain = np.array([0.12, 0.12, 0.12, 0.12, 0.06, 0.02], np.float32)
    cls = np.full((n, n), grass, np.uint8)
    cls[parcels < -0.5] = soil
    cls[parcels >= 0.4] = dry
    cls[bushes > 1.3] = tree

    # Roads, 7 m of asphalt with white edge lines and a dashed centre line. Each depends on one
    # coordinate across it (a 1-D profile) and one along it (the dashes): rows i, columns j and the
    # diagonal i - j, all periodic over the tile; the dash period n/32 divides the tile.
    idx = np.arange(n)
    half_width = 3.5 / texel
    line = max(1.0, 0.15 / texel)

    def profile(scale: float, centre: float) -> tuple[BoolArray, BoolArray, BoolArray]:
        """On the road, on an edge line, on the centre line, for the values 0..n-1 across it."""
        d = np.abs(np.mod(idx - centre + n / 2, n) - n / 2) * scale  # distance [texels]
        on = d <= half_width
        edge = on & (d >= half_width - 2.5 * line) & (d <= half_width - 1.5 * line)
        return on, edge, d <= line / 2 + 0.5

    dash = np.mod(idx, n // 32) < n // 80
    on, edge, mid = profile(1.0, 0.30 * n)  # along j, at rows i
    mark = edge[:, None] | (mid[:, None] & dash[None, :])
    cls = np.where(on[:, None], np.where(mark, marking, asphalt), cls).astype(np.uint8)
    on, edge, mid = profile(1.0, 0.62 * n)  # along i, at columns j
    mark = edge[None, :] | (mid[None, :] & dash[:, None])
    cls = np.where(on[None, :], np.where(mark, marking, asphalt), cls).astype(np.uint8)
    # Along the diagonal: i - j (mod n) is constant on it and 1 in i - j is 1/sqrt(2) texel across.
    diff = np.mod(np.subtract.outer(idx, idx), n)
    on, edge, mid = profile(1.0 / np.sqrt(2.0), 0.15 * n)
    dash_diag = np.mod(np.add.outer(idx, idx), n // 32) < n // 80
    mark = edge[diff] | (mid[diff] & dash_diag)
    cls = np.where(on[diff], np.where(mark, marking, asphalt), cls).astype(np.uint8)

    colour = palette[cls]
    colour *= (1.0 + grain_gain[cls] * np.clip(grain, -2.5, 2.5))[..., None]
    # Slight blur with wrapped borders: anti-aliased edges, no seams.
    pad = 2
    padded = np.pad(
        np.clip(colour, 0, 255).astype(np.uint8), ((pad, pad), (pad, pad), (0, 0)), "wrap"
    )
    bgr = cv2.GaussianBlur(padded, (3, 3), 0.7)[pad:-pad, pad:-pad]
    bgra = cv2.cvtColor(np.ascontiguousarray(bgr), cv2.COLOR_BGR2BGRA)

    levels: list[U8Image] = [np.asarray(bgra, dtype=np.uint8)]
    while levels[-1].shape[0] // 2 >= min_level_px:
        half = levels[-1].shape[0] // 2
        coarser = cv2.resize(levels[-1], (half, half), interpolation=cv2.INTER_AREA)
        levels.append(np.asarray(coarser, dtype=np.uint8))
    tiled = []
    for level in levels:
        side = level.shape[0]
        reps = max(2, -(-MIN_TILED_PX // side))
        array = np.tile(level, (reps, reps, 1))
        array.flags.writeable = False
        tiled.append(array)
    return GroundTexture(tiled=tuple(tiled), texel_m=texel, seed=int(seed), size_px=n)


def _upsample_periodic(field: NDArray[np.float32], n: int) -> NDArray[np.float32]:
    """Bicubic upsampling of a periodic (m, m) field to (n, n), periodic too (wrap-padded)."""
    m = field.shape[0]
    f = n // m
    pad = 2
    padded = np.pad(field, pad, mode="wrap")
    big = cv2.resize(padded, ((m + 2 * pad) * f,) * 2, interpolation=cv2.INTER_CUBIC)
    return np.ascontiguousarray(big[pad * f : pad * f + n, pad * f : pad * f + n])


def _periodic_noise(
    rng: np.random.Generator, n: int, *, beta: float, k_min: float = 1.0
) -> NDArray[np.float32]:
    """Zero-mean, unit-variance periodic noise with power spectrum 1/k^(2 beta), shape (n, n).

    Frequencies below ``k_min`` cycles per tile are left out (no tile-sized gradient).
    """
    white = rng.standard_normal((n, n), dtype=np.float32)
    spectrum = scipy.fft.rfft2(white, workers=1)
    ky = np.fft.fftfreq(n, 1.0 / n).astype(np.float32)[:, None]
    kx = np.fft.rfftfreq(n, 1.0 / n).astype(np.float32)[None, :]
    k = np.hypot(kx, ky)
    gain = np.zeros_like(k)
    band = k >= k_min
    gain[band] = k[band] ** -beta
    field = scipy.fft.irfft2(spectrum * gain, s=(n, n), workers=1).astype(np.float32)
    field -= field.mean()
    std = float(field.std())
    return field / std if std > 0 else field

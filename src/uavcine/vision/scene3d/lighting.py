"""Lighting changes over a clip: clouds passing in front of the sun, and the sun's drift
(docs/scenes.md, "Lighting changes").

The fixed scene is lit as the sphere: shade = colour (A + (1 - A) lambert), A = 0.35 the ambient
share, lambert = max(n . s, 0) times the shadow map's visibility of the sun s. With
:class:`Lighting`, at clip time t [s]:

    c(t) = 1 - prod_k (1 - b((t - tau_k) / d)),   b(x) = (1 + cos 2 pi x) / 2 for |x| < 1/2, else 0
    sun_gain(t) = (1 - A) (1 - depth c(t))
    ambient(t) = A (1 + (ambient_gain - 1) c(t))
    s(t) = the sun's direction at azimuth az0 + daz t, elevation el0 + del t (clipped to 0-90 deg)

c is the cloud cover of the sun (0 clear, 1 a cloud's core on it); the passages tau_k are a
Poisson process of ``clouds_per_min`` with each passage's cover a raised cosine of full width d =
``cloud_s``, drawn per 60 s window of clip time from the scene's seed and the clip's key (the same
seed and clip, the same clouds). A cloud takes ``depth`` of the direct sun away at its core (so
the shadows fade with it) and changes the sky's diffuse light by ``ambient_gain``; the shadow map
is drawn from s(t), so the shadows follow the sun. The sky's colour in the frame is left alone.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from uavcine.util.validation import FloatArray

__all__ = ["CLOUDS", "Lighting", "SunLight", "cloud_cover", "sun_light"]

#: Length of the windows of clip time the cloud passages are drawn in [s] (the longest passage).
WINDOW_S = 60.0


@dataclass(frozen=True, slots=True)
class Lighting:
    """Lighting changes over a clip (module notes for the model).

    Attributes
    ----------
    clouds_per_min : float
        Mean rate of cloud passages in front of the sun [1/min]; 0: none.
    cloud_s : float
        Duration of one passage (full width of its raised-cosine cover) [s], at most 60.
    depth : float
        Share of the direct sunlight a cloud's core takes away, in [0, 1].
    ambient_gain : float
        The ambient light under a cloud's core, as a multiple of the clear sky's (> 1: the lit
        cloud adds diffuse light), >= 0.
    sun_drift_deg_per_s : (float, float)
        Rates of the sun's azimuth and elevation [deg/s] (the real sun: ~0.004 deg/s).
    """

    clouds_per_min: float = 4.0
    cloud_s: float = 5.0
    depth: float = 0.8
    ambient_gain: float = 1.15
    sun_drift_deg_per_s: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        if not self.clouds_per_min >= 0:
            raise ValueError(f"'clouds_per_min' must be >= 0: {self.clouds_per_min}")
        if not 0 < self.cloud_s <= WINDOW_S:
            raise ValueError(f"'cloud_s' must be in (0, {WINDOW_S:g}] s: {self.cloud_s}")
        if not 0 <= self.depth <= 1:
            raise ValueError(f"'depth' must be in [0, 1]: {self.depth}")
        if not self.ambient_gain >= 0:
            raise ValueError(f"'ambient_gain' must be >= 0: {self.ambient_gain}")
        if not np.all(np.isfinite(self.sun_drift_deg_per_s)):
            raise ValueError(f"'sun_drift_deg_per_s' must be finite: {self.sun_drift_deg_per_s}")


#: The ``3d-clouds`` scene's lighting: a cumulus now and then in front of the sun, the sun fixed.
CLOUDS = Lighting()


class SunLight(NamedTuple):
    """The sun and the sky at a series of times.

    Attributes
    ----------
    sun : ndarray, shape (M, 3)
        Unit vectors towards the sun, WCS.
    ambient : ndarray, shape (M,)
        Ambient share A(t).
    sun_gain : ndarray, shape (M,)
        The direct sun's factor (1 - A) (1 - depth c(t)).
    cover : ndarray, shape (M,)
        Cloud cover c(t) in [0, 1].
    """

    sun: FloatArray
    ambient: FloatArray
    sun_gain: FloatArray
    cover: FloatArray


def cloud_cover(lighting: Lighting, times_s: ArrayLike, seed: int, key: int = 0) -> FloatArray:
    """c(t) in [0, 1] at clip times ``times_s`` (M,) [s] (module notes), seeded by the scene's
    ``seed`` and the clip's ``key``."""
    t = np.asarray(times_s, float)
    out = np.zeros(t.shape)
    if lighting.clouds_per_min == 0 or t.size == 0:
        return out
    d = lighting.cloud_s
    lo = int(np.floor((t.min() - d) / WINDOW_S))
    hi = int(np.floor((t.max() + d) / WINDOW_S))
    clear = np.ones(t.shape)
    for w in range(lo, hi + 1):  # a window or two per clip
        rng = np.random.default_rng([seed, key, w % 2**32, 13])
        n = rng.poisson(lighting.clouds_per_min * WINDOW_S / 60.0)
        tau = WINDOW_S * (w + rng.random(n))
        x = (t[..., None] - tau) / d
        bump = np.where(np.abs(x) < 0.5, 0.5 * (1 + np.cos(2 * np.pi * x)), 0.0)
        clear *= np.prod(1 - bump, axis=-1)
    return np.asarray(1 - clear)


def sun_light(
    lighting: Lighting | None,
    times_s: ArrayLike,
    sun_wcs: ArrayLike,
    ambient: float,
    seed: int,
    key: int = 0,
) -> SunLight:
    """The sun and ambient at clip times ``times_s`` (M,) [s] for the clear sky's sun direction
    ``sun_wcs`` (3,) (unit, WCS) and ambient share A (module notes); None: the fixed sun, with
    sun_gain = 1 - A in float32 as the shader had it."""
    t = np.asarray(times_s, float)
    s0 = np.asarray(sun_wcs, float)
    m = t.shape[0]
    a = np.float32(ambient)
    gain = float(np.float32(1.0) - a)  # the fixed scene's 1 - A, rounded as GLSL did
    if lighting is None:
        return SunLight(np.tile(s0, (m, 1)), np.full(m, ambient), np.full(m, gain), np.zeros(m))
    cover = cloud_cover(lighting, t, seed, key)
    az0, el0 = np.arctan2(s0[1], s0[0]), np.arcsin(np.clip(s0[2], -1, 1))
    daz, d_el = np.radians(lighting.sun_drift_deg_per_s)
    az = az0 + daz * t
    el = np.clip(el0 + d_el * t, 0.0, np.pi / 2)
    sun = np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    if daz == 0 and d_el == 0:
        sun = np.tile(s0, (m, 1))  # exactly the clear sky's direction, not its round trip
    amb = ambient * (1 + (lighting.ambient_gain - 1) * cover)
    sun_gain = gain * (1 - lighting.depth * cover)  # c = 0: the fixed scene's uniforms
    return SunLight(sun, amb, sun_gain, cover)

"""Shot types by target video-frame coverage, and the focal length that gives a coverage (Eq 14).

Coverage c_s is the ratio of the target ROI's height to the frame height (Section 4, Eq 10):
c_s = 2 R_im / (H s_y), with R_im the radius of the target's image on the sensor [m].

Shot boundaries: the paper's ranges share their end points (VLS [5, 20 %], LS [20, 40 %] ...). We
use half-open ranges [coverage_min, coverage_max): a shared boundary belongs to the *tighter* shot,
so 20 % is LS and 75 % is CU. Each shot also has a nominal coverage, the one used to compute its
f_s: the middle of its range, and for the open-ended ranges 2.5 % (ELS) and 85 % (CU: the middle of
[75, 95 %], 95 % being the most a centred sphere can fill with a margin left to the frame border).
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np
from numpy.typing import ArrayLike

from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.util.validation import FloatArray, as_positive

__all__ = [
    "MAX_COVERAGE",
    "MAX_DISTANCE_M",
    "MAX_TARGET_RADIUS_M",
    "SHOT_TYPES",
    "ShotType",
    "coverage_for_focal_length",
    "focal_length_for_coverage",
    "shot_achieved",
    "shot_indices_for_coverage",
    "shot_type_for_coverage",
]


class ShotType(StrEnum):
    """The six UAV shot types, valued by their CLI names, widest first."""

    ELS = "ELS"
    VLS = "VLS"
    LS = "LS"
    MS = "MS"
    MCU = "MCU"
    CU = "CU"

    @property
    def coverage_min(self) -> float:
        """Smallest coverage of the range (inclusive)."""
        return _BOUNDS[self][0]

    @property
    def coverage_max(self) -> float:
        """Coverage where the next tighter shot begins (exclusive); inf for CU."""
        return _BOUNDS[self][1]

    @property
    def coverage(self) -> float:
        """Nominal coverage used to compute the shot's focal length f_s."""
        return _BOUNDS[self][2]

    @property
    def rank(self) -> int:
        """Position in :data:`SHOT_TYPES` (0 = ELS ... 5 = CU)."""
        return SHOT_TYPES.index(self)

    @classmethod
    def parse(cls, name: str) -> ShotType:
        """Look a shot type up by name, case-insensitive (ValueError lists the names)."""
        try:
            return cls(name.upper())
        except ValueError:
            names = ", ".join(s.value for s in cls)
            raise ValueError(f"unknown shot type {name!r} (expected one of: {names})") from None


_BOUNDS: dict[ShotType, tuple[float, float, float]] = {
    ShotType.ELS: (0.0, 0.05, 0.025),
    ShotType.VLS: (0.05, 0.20, 0.125),
    ShotType.LS: (0.20, 0.40, 0.30),
    ShotType.MS: (0.40, 0.60, 0.50),
    ShotType.MCU: (0.60, 0.75, 0.675),
    ShotType.CU: (0.75, np.inf, 0.85),
}
SHOT_TYPES: tuple[ShotType, ...] = tuple(ShotType)

#: The realistic ranges of Eq (14)'s inputs, for the front ends (uavcine.loop.params bounds its
#: ``distance`` and ``target_radius`` by them, the geometry commands their options): a camera
#: 10 km from its subject, or a subject 100 m in radius, is a typo.
MAX_DISTANCE_M = 10_000.0
MAX_TARGET_RADIUS_M = 100.0
#: A coverage is a fraction of the frame height: (0, 1].
MAX_COVERAGE = 1.0
_EDGES = np.array([s.coverage_min for s in SHOT_TYPES[1:]])


def shot_indices_for_coverage(coverage: ArrayLike) -> np.ndarray:
    """Shot type index (0 = ELS ... 5 = CU) for each coverage, shape (...), int8.

    Raises ValueError for a coverage that is not finite or <= 0.
    """
    c = as_positive(coverage, "coverage")
    return np.searchsorted(_EDGES, c, side="right").astype(np.int8)


def shot_type_for_coverage(coverage: float) -> ShotType:
    """The shot type of one coverage (a fraction, 0.3 = 30 %).

    >>> shot_type_for_coverage(0.2), shot_type_for_coverage(0.199), shot_type_for_coverage(0.9)
    (<ShotType.LS: 'LS'>, <ShotType.VLS: 'VLS'>, <ShotType.CU: 'CU'>)
    """
    c = np.asarray(coverage, dtype=np.float64)
    if c.ndim != 0:
        raise ValueError(f"'coverage' must be a scalar (use shot_indices_for_coverage): {c.shape}")
    return SHOT_TYPES[int(shot_indices_for_coverage(c))]


def focal_length_for_coverage(
    coverage: ArrayLike,
    distance: ArrayLike,
    target_radius: ArrayLike,
    *,
    camera: Camera = ZENMUSE_Z30,
    exact: bool = False,
) -> FloatArray:
    """Focal length f_s that gives a target coverage, Eq (14) or the exact sphere silhouette.

    Eq (14): f_s = c_s H s_y z / (2 R_t), which images the point [R_t, 0, 0] at the depth of the
    sphere's centre. The silhouette of a sphere seen from distance z is a cone of half-angle
    asin(R_t / z), so its exact image radius is f tan(asin(R_t / z)) = f R_t / sqrt(z^2 - R_t^2) and

        f_s = c_s H s_y sqrt(z^2 - R_t^2) / (2 R_t)          (exact=True).

    Eq (14) overestimates f_s by z / sqrt(z^2 - R_t^2): 0.056 % at z = 30 m, 6.1 % at 3 m
    (R_t = 1 m).

    Parameters
    ----------
    coverage : array_like, shape (...)
        c_s, a fraction of the frame height (> 0).
    distance : array_like, shape (...)
        Camera-to-target-centre distance z [m] (> R_t: the camera outside the subject).
    target_radius : array_like, shape (...)
        Sphere radius R_t [m] (> 0).
    camera : Camera
        Supplies H and s_y.
    exact : bool
        Use the silhouette instead of Eq (14).

    Returns
    -------
    ndarray, shape (...)
        f_s [m].

    Raises
    ------
    ValueError
        For non-finite or non-positive input, or a camera inside or on the sphere (z <= R_t),
        where no focal length frames the subject (Eq 14 would still give a number).

    Examples
    --------
    >>> round(float(focal_length_for_coverage(0.85, 30.0, 1.0)), 5)  # CU at 30 m, Zenmuse Z30
    0.03993
    """
    c = as_positive(coverage, "coverage")
    z = as_positive(distance, "distance")
    r = as_positive(target_radius, "target_radius")
    depth = _silhouette_depth(z, r) if exact else _outside(z, r)
    return np.asarray(c * camera.height_px * camera.pixel_height * depth / (2.0 * r))


def coverage_for_focal_length(
    focal_length: ArrayLike,
    distance: ArrayLike,
    target_radius: ArrayLike,
    *,
    camera: Camera = ZENMUSE_Z30,
    exact: bool = False,
) -> FloatArray:
    """The coverage c_s that a focal length gives: the inverse of :func:`focal_length_for_coverage`.

    Returns ndarray, shape (...), a fraction of the frame height.
    """
    f = as_positive(focal_length, "focal_length")
    z = as_positive(distance, "distance")
    r = as_positive(target_radius, "target_radius")
    depth = _silhouette_depth(z, r) if exact else z
    return np.asarray(2.0 * r * f / (camera.height_px * camera.pixel_height * depth))


def shot_achieved(
    coverage: ArrayLike,
    focal_length: ArrayLike,
    distance: ArrayLike,
    target_radius: float,
    *,
    camera: Camera = ZENMUSE_Z30,
    exact: bool = False,
) -> np.ndarray:
    """Whether the shot was achieved: the coverage that ``focal_length`` [m] gives at the true
    camera-to-subject ``distance`` [m] lies in the range of the shot type whose nominal
    coverage is ``coverage`` (both broadcast; bool). A receiver's error makes the distance the
    lens was set for wrong, so an MCU can come out an MS or a CU; a camera inside the subject
    (distance <= R_t) achieves nothing.

    >>> bool(shot_achieved(0.675, focal_length_for_coverage(0.675, 30.0, 1.0), 30.0, 1.0))
    True
    >>> bool(shot_achieved(0.675, focal_length_for_coverage(0.675, 30.0, 1.0), 26.0, 1.0))
    False
    """
    z = np.asarray(distance, dtype=np.float64)
    r = float(as_positive(target_radius, "target_radius"))
    outside = z > r
    true = coverage_for_focal_length(
        focal_length, np.where(outside, z, 2.0 * r), r, camera=camera, exact=exact
    )
    out: np.ndarray = outside & (
        shot_indices_for_coverage(true) == shot_indices_for_coverage(coverage)
    )
    return out


def _outside(z: FloatArray, r: FloatArray) -> FloatArray:
    """``z``, rejecting a camera inside or on the sphere (z <= R_t)."""
    inside = z <= r
    if inside.any():
        bad = float(np.broadcast_to(z, inside.shape)[inside].ravel()[0])
        raise ValueError(
            f"'distance' must exceed 'target_radius' (the camera is inside the subject): {bad!r}"
        )
    return z


def _silhouette_depth(z: FloatArray, r: FloatArray) -> FloatArray:
    """sqrt(z^2 - R_t^2), rejecting a camera inside or on the sphere."""
    _outside(z, r)
    return np.sqrt(z * z - r * r)

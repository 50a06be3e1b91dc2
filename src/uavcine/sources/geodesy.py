"""Latitude, longitude and altitude to local East-North-Up metres, one fix at a time.

The on-board classes (:class:`~uavcine.onboard.monitor.FeasibilityMonitor`,
:class:`~uavcine.onboard.governor.ShotGovernor`) take positions in a local ENU frame
[m]; a receiver gives WGS84 latitude and longitude [deg] and an altitude [m].
:class:`EnuFrame` converts one fix with scalar :mod:`math` (no numpy, no allocation but the
tuple), the frame of the batch readers (:func:`uavcine.sources.tracks.to_enu`, which uses
pymap3d's ``geodetic2enu``; a test holds the two within 1 um).

WGS84 geodetic -> ECEF (a = 6378137 m, f = 1/298.257223563), then the ECEF offset from the
origin rotated into the origin's tangent plane: e = -sin(lon0) dx + cos(lon0) dy,
n = -sin(lat0) cos(lon0) dx - sin(lat0) sin(lon0) dy + cos(lat0) dz, u = cos(lat0) cos(lon0) dx
+ cos(lat0) sin(lon0) dy + sin(lat0) dz. Both fixes' altitudes are above the same reference
(the ellipsoid or mean sea level: mixing them shifts ``u`` by the geoid's height).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["WGS84_A", "WGS84_F", "EnuFrame"]

#: WGS84 semi-major axis [m] and flattening.
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
_E2 = WGS84_F * (2.0 - WGS84_F)


def _ecef(lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    s, c = math.sin(lat), math.cos(lat)
    n = WGS84_A / math.sqrt(1.0 - _E2 * s * s)
    return (
        (n + alt_m) * c * math.cos(lon),
        (n + alt_m) * c * math.sin(lon),
        (n * (1 - _E2) + alt_m) * s,
    )


@dataclass(frozen=True, slots=True)
class EnuFrame:
    """A local East-North-Up frame tangent to the WGS84 ellipsoid at an origin.

    Parameters
    ----------
    lat_deg, lon_deg : float
        The origin's latitude in [-90, 90] and longitude in [-180, 180] [deg].
    alt_m : float
        The origin's altitude [m] (the reference of every fix converted).

    Examples
    --------
    >>> frame = EnuFrame(45.0, 7.0, 200.0)
    >>> e, n, u = frame.enu(45.0009, 7.0, 210.0)  # 0.0009 deg north, 10 m higher
    >>> abs(e) < 1e-6, round(n, 2), round(u, 3)  # a degree of latitude is ~111 km there
    (True, 100.02, 9.999)
    """

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0
    _rot: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _origin: tuple[float, float, float] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name, lo, hi in (("lat_deg", -90.0, 90.0), ("lon_deg", -180.0, 180.0)):
            value = getattr(self, name)
            if isinstance(value, bool) or not lo <= float(value) <= hi:
                raise ValueError(f"'{name}' must be in [{lo:g}, {hi:g}] degrees: {value!r}")
        if isinstance(self.alt_m, bool) or not math.isfinite(float(self.alt_m)):
            raise ValueError(f"'alt_m' must be a finite number of metres: {self.alt_m!r}")
        lat, lon = math.radians(self.lat_deg), math.radians(self.lon_deg)
        sl, cl, so, co = math.sin(lat), math.cos(lat), math.sin(lon), math.cos(lon)
        object.__setattr__(
            self, "_rot", (-so, co, 0.0, -sl * co, -sl * so, cl, cl * co, cl * so, sl)
        )
        object.__setattr__(self, "_origin", _ecef(self.lat_deg, self.lon_deg, self.alt_m))

    def enu(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[float, float, float]:
        """The fix (lat [deg], lon [deg], alt [m]) as (east, north, up) [m] in this frame."""
        x, y, z = _ecef(lat_deg, lon_deg, alt_m)
        x0, y0, z0 = self._origin
        dx, dy, dz = x - x0, y - y0, z - z0
        r = self._rot
        return (
            r[0] * dx + r[1] * dy,
            r[3] * dx + r[4] * dy + r[5] * dz,
            r[6] * dx + r[7] * dy + r[8] * dz,
        )

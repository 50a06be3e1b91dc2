"""What an altitude is measured from: the one enum every reader tags its fixes with (a light
module, so that the track readers and the flight readers can share it)."""

from __future__ import annotations

from enum import StrEnum

__all__ = ["ALTITUDE_REFS", "AltRef"]


class AltRef(StrEnum):
    """What an altitude is measured from (every reader says it, from the format's documentation
    and what the file holds; the replay brings drone and subject to one before any geometry).

    ``AMSL`` above mean sea level (the geoid: PX4 ``vehicle_global_position.alt``, MAVLink
    ``GLOBAL_POSITION_INT``, NMEA GGA, FIT, GPX); ``ELLIPSOID`` above the WGS84 ellipsoid (a
    phone's GNSS, PX4 ``follow_target.alt``, ``alt_ellipsoid``); ``TAKEOFF`` above the take-off
    point (DJI's barometric H/BAROMETER/rel_alt); ``BARO`` a barometric (pressure) altitude of
    unknown datum; ``UNKNOWN`` a number whose reference the format does not document (a CSV
    ``alt``); ``NONE`` not recorded (the values are 0).
    """

    AMSL = "amsl"
    ELLIPSOID = "ellipsoid"
    TAKEOFF = "takeoff"
    BARO = "baro"
    UNKNOWN = "unknown"
    NONE = "none"


#: The values of :class:`AltRef`.
ALTITUDE_REFS = tuple(r.value for r in AltRef)

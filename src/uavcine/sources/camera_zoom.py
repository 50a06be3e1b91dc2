"""A log's recorded zoom as the focal length the replay judges.

MAVLink logs no live focal length: ``CAMERA_FOV_STATUS`` carries the horizontal field of view
``hfov`` [deg], ``CAMERA_SETTINGS`` the ``zoomLevel`` in percent of the lens's range, and
``CAMERA_INFORMATION`` the sensor size [mm] (a description of the camera, not a live zoom). The
reader (:func:`uavcine.sources.mavlink.read_tlog`) keeps them as they are
(:attr:`~uavcine.sources.flight.FlightLog.zoom`); the focal length needs the camera, which the
replay knows: f = w / (2 tan(hfov / 2)) with w the logged sensor width (else the camera's
W s_x), or f = f_min + zoomLevel / 100 (f_max - f_min) of the camera's lens
(:mod:`uavcine.model.camera`, the same mapping as the governor's MAVLink commands).
"""

from __future__ import annotations

import numpy as np

from uavcine.model.camera import Camera, focal_for_horizontal_fov, focal_for_zoom_percent
from uavcine.sources.flight import FlightLog, Series

__all__ = ["recorded_focal"]


def recorded_focal(log: FlightLog, camera: Camera) -> tuple[Series | None, str | None]:
    """The focal length [m] the log's :attr:`~FlightLog.zoom` gives for ``camera``, and a note
    saying how; ``(log.focal_m, None)`` when the log has a focal length or no zoom."""
    zoom = log.zoom
    if log.focal_m is not None or zoom is None or not zoom.time_s.size:
        return log.focal_m, None
    values = zoom.values[:, 0]
    if zoom.columns == ("hfov_deg",):
        width = log.sensor_width_m if log.sensor_width_m else camera.sensor_width
        focal = np.array([focal_for_horizontal_fov(v, width) for v in values.tolist()])
        what = "the logged sensor width" if log.sensor_width_m else f"{camera.name}'s sensor"
        note = f"focal length from {zoom.source}.hfov and {what}"
    else:
        focal = np.array([focal_for_zoom_percent(v, camera) for v in values.tolist()])
        note = (
            f"focal length from {zoom.source}.zoomLevel, linear over {camera.name}'s "
            f"{camera.focal_min * 1e3:g}-{camera.focal_max * 1e3:g} mm (assumed)"
        )
    series = Series(zoom.time_s, focal[:, None], ("focal_m",), "m", zoom.source)
    return series, note

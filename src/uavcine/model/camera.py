"""Camera intrinsics: video resolution, pixel size and zoom range.

The default, :data:`ZENMUSE_Z30`, is DJI's Zenmuse Z30 zoom gimbal camera, a real drone zoom camera
built for following subjects at a distance. Its published figures: 1/2.8" CMOS sensor with 2.13 MP
effective, 30x optical zoom with f = 4.3-129 mm, video 1920x1080 at 30 fps. DJI publishes no pixel
pitch; the 1/2.8" 2.13 MP sensor class (e.g. Sony IMX290/IMX327) has 2.9 um square pixels, which
gives a 5.57 x 3.13 mm active area for 1920x1080. A close-up (coverage 0.85) of a 1 m sphere at 30 m
then needs f_s = 0.85 * 1080 * 2.9 um * 30 / 2 = 40 mm (Eq 14), well inside the zoom range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from uavcine.util.validation import positive_float

__all__ = [
    "DEFAULT_FPS",
    "MAX_CROP_FACTOR",
    "MAX_FPS",
    "ZENMUSE_Z30",
    "Camera",
    "focal_for_horizontal_fov",
    "focal_for_zoom_percent",
    "horizontal_fov_deg",
    "zoom_percent",
]


@dataclass(frozen=True, slots=True)
class Camera:
    """A zoom camera on a gimbal.

    Attributes
    ----------
    width_px, height_px : int
        Video resolution W x H [px].
    pixel_width, pixel_height : float
        Pixel size s_x, s_y [m].
    focal_min, focal_max : float
        Zoom range f_min..f_max [m].
    name : str
        Which camera these figures describe.
    """

    width_px: int
    height_px: int
    pixel_width: float
    pixel_height: float
    focal_min: float
    focal_max: float
    name: str = "custom"

    def __post_init__(self) -> None:
        for field in ("width_px", "height_px"):
            value = getattr(self, field)
            if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
                raise ValueError(f"'{field}' must be a positive integer: {value!r}")
        for field in ("pixel_width", "pixel_height", "focal_min", "focal_max"):
            object.__setattr__(self, field, positive_float(getattr(self, field), field))
        if self.focal_min > self.focal_max:
            raise ValueError(
                f"'focal_min' must be <= 'focal_max': {self.focal_min!r} > {self.focal_max!r}"
            )

    @property
    def pixel_size(self) -> tuple[float, float]:
        """(s_x, s_y) [m]."""
        return (self.pixel_width, self.pixel_height)

    @property
    def image_size_px(self) -> tuple[int, int]:
        """(W, H) [px]."""
        return (self.width_px, self.height_px)

    @property
    def sensor_width(self) -> float:
        """W s_x: the width of the sensor area the video uses [m]."""
        return self.width_px * self.pixel_width


#: The video frame rate F [Hz] of the paper's evaluation, the default of every tool (video at
#: 30 fps; uavcine.loop.params builds its parameter table from it).
DEFAULT_FPS = 30.0

#: The highest frame rate F any tool takes [Hz]: high-speed video is a few hundred; 1e308 Hz is
#: a typo that would overflow Eq (1) (uavcine.loop.params bounds ``fps`` by it).
MAX_FPS = 1000.0

#: The largest crop factor (35 mm film diagonal / sensor diagonal) a DJI SRT's focal_len is
#: converted with: a phone's 1/3.2" sensor has 7.6, nothing that flies has 20.
MAX_CROP_FACTOR = 20.0

ZENMUSE_Z30 = Camera(
    width_px=1920,
    height_px=1080,
    pixel_width=2.9e-6,
    pixel_height=2.9e-6,
    focal_min=4.3e-3,
    focal_max=129e-3,
    name="DJI Zenmuse Z30 (1/2.8in CMOS, 4.3-129 mm, 1920x1080)",
)


# --- the zoom as flight stacks state it ----------------------------------------------------------
# MAVLink states a zoom as a percentage of the lens's range (MAV_CMD_SET_CAMERA_ZOOM with
# ZOOM_TYPE_RANGE; CAMERA_SETTINGS.zoomLevel) or as a horizontal field of view (ZOOM_TYPE_
# HORIZONTAL_FOV; CAMERA_FOV_STATUS.hfov). The governor's commands and the replay's reading of a
# log both convert through these four, one owner for each mapping. The percentage is taken linear
# in the focal length (in the optical zoom factor f / f_min): a camera with another mapping needs
# its own table.


def zoom_percent(focal: float, camera: Camera) -> float:
    """100 (f - f_min) / (f_max - f_min) [%] of ``focal`` [m], clipped to [0, 100]; 0 for a
    fixed lens.

    >>> zoom_percent(0.129, ZENMUSE_Z30), zoom_percent(0.0043, ZENMUSE_Z30)
    (100.0, 0.0)
    """
    span = camera.focal_max - camera.focal_min
    if span <= 0:
        return 0.0
    return 100.0 * min(max((focal - camera.focal_min) / span, 0.0), 1.0)


def focal_for_zoom_percent(percent: float, camera: Camera) -> float:
    """The focal length [m] at ``percent`` of the zoom range (clipped to [0, 100]): the inverse
    of :func:`zoom_percent`."""
    p = min(max(float(percent), 0.0), 100.0)
    return camera.focal_min + p / 100.0 * (camera.focal_max - camera.focal_min)


def horizontal_fov_deg(focal: float, sensor_width: float) -> float:
    """2 atan(w / 2f) [deg]: the horizontal field of view of a pinhole camera of sensor width
    ``sensor_width`` (W s_x) [m] at ``focal`` [m]."""
    return math.degrees(2.0 * math.atan(sensor_width / (2.0 * focal)))


def focal_for_horizontal_fov(hfov_deg: float, sensor_width: float) -> float:
    """w / (2 tan(hfov / 2)) [m]: the inverse of :func:`horizontal_fov_deg`.

    >>> w = ZENMUSE_Z30.width_px * ZENMUSE_Z30.pixel_width
    >>> round(focal_for_horizontal_fov(horizontal_fov_deg(0.04, w), w), 12)
    0.04
    """
    return sensor_width / (2.0 * math.tan(math.radians(hfov_deg) / 2.0))

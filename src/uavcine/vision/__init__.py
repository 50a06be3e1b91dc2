"""Tracker in the loop: synthetic camera views with exact ground truth, and OpenCV trackers.

* :mod:`uavcine.vision.render`: the camera view of a textured ground plane and the target sphere,
  with the exact ROI of the sphere's silhouette.
* :mod:`uavcine.vision.scene3d`: the 3D scene (the ``render`` extra): articulated subjects,
  clutter, shadows, motion blur and noise, behind the same interface;
  :mod:`uavcine.vision.scenes` picks either (``--scene sphere|3d``).
* :mod:`uavcine.vision.trackers`: OpenCV's KCF, CSRT, MOSSE, MedianFlow and MIL behind one
  interface.
* :mod:`uavcine.vision.tracking`: a tracker run over a clip with known ROIs, failure detection and
  re-initialisation.
"""

from uavcine.vision.render import (
    GroundTexture,
    RenderedFrame,
    Renderer,
    make_ground_texture,
    render_intrinsics,
    render_pixel_size,
    sphere_roi_px,
)
from uavcine.vision.trackers import (
    MIN_BOX_PX,
    TRACKER_NAMES,
    Roi,
    Tracker,
    make_tracker,
    resolve_constructor,
    search_window,
)
from uavcine.vision.tracking import (
    DEFAULT_IOU_THRESHOLD,
    TrackingRun,
    centre_error_px,
    failure_mask,
    iou,
    roi_radius_px,
    run_tracker,
)

__all__ = [
    "DEFAULT_IOU_THRESHOLD",
    "MIN_BOX_PX",
    "TRACKER_NAMES",
    "GroundTexture",
    "RenderedFrame",
    "Renderer",
    "Roi",
    "Tracker",
    "TrackingRun",
    "centre_error_px",
    "failure_mask",
    "iou",
    "make_ground_texture",
    "make_tracker",
    "render_intrinsics",
    "render_pixel_size",
    "resolve_constructor",
    "roi_radius_px",
    "run_tracker",
    "search_window",
    "sphere_roi_px",
]

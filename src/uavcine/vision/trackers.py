"""OpenCV's classical single-object trackers behind one small interface.

``make_tracker(name)`` returns a :class:`Tracker` with ``init(frame, roi)`` and
``update(frame) -> (ok, roi)``, ROIs being OpenCV's ``(x, y, w, h)`` [px] as floats. Names:
``'kcf'``, ``'csrt'``, ``'mosse'``, ``'medianflow'``, ``'mil'``. None of them needs a model file
(GOTURN, DaSiamRPN, Nano and Vit do, and are left out).

Constructors across OpenCV versions
-----------------------------------
OpenCV 4.5.1 reworked the tracking API (opencv_contrib PR #2737): ``bool init()`` became
``void init()`` raising on failure, boxes became integer ``Rect``, and the trackers that were not
ported, MOSSE and MedianFlow (and Boosting, TLD), moved to the ``cv2.legacy`` namespace (so
``cv2.TrackerMOSSE_create`` is an AttributeError since then: opencv/opencv-python #616). In 5.x the
CSRT tracker moved from contrib to the main repository and lost its legacy variant
(opencv_contrib PR #3937). Each name therefore resolves to the first constructor found in
:data:`CONSTRUCTORS`, modern API first; with opencv-contrib-python(-headless) 5.1.0 these are
``cv2.TrackerKCF.create``, ``cv2.TrackerCSRT.create``, ``cv2.legacy.TrackerMOSSE.create``,
``cv2.legacy.TrackerMedianFlow.create`` and ``cv2.TrackerMIL.create``. The legacy trackers exist
only in the contrib wheels (``opencv-contrib-python*``).

Two API differences are absorbed here: the modern trackers only accept integer boxes (the float box
is rounded to whole pixels by its edges), and a legacy tracker ignores a second ``init`` (its
``isInit`` flag is set once: ``init`` returns False and it keeps tracking the old box, see
opencv_contrib #1465), so :meth:`Tracker.init` always builds a fresh OpenCV object.

Context margin (MOSSE)
----------------------
OpenCV's MOSSE trains on the box itself, with no padding and no regularisation of its filter. On a
box that bounds the target tightly its peak-to-sidelobe ratio often stays below the 5.7 threshold
even on the frame it was trained on: measured on rendered sphere clips (coverage 0.05-0.8, 16
sizes x 9 frames of slow motion), 57 of 144 updates reported failure with the tight box, 34 with a
box 1.5 times larger, none with 2 times. So a tracker may get a *context* factor: OpenCV is given
the box scaled by it about its centre and the box it returns is scaled back, so that callers see
target-sized boxes throughout. :data:`DEFAULT_CONTEXT` is 2 for MOSSE (the padding KCF applies
internally) and 1 for the others, which pad internally (KCF, CSRT) or need the tight box (MIL's
features, MedianFlow's points).

Minimum box (MIL)
-----------------
MIL draws 250 random Haar features inside the box, each by rejection sampling (``while (!valid)``
in ``modules/video/src/tracking/detail/tracking_feature.cpp``) until it fits with an area of at
least 9 px: for a box under 5 x 5 px no feature can, and ``init`` never returns (measured: 2, 3 and
4 px boxes hang, 5 px boxes initialise in 0.1 s). :meth:`Tracker.init` therefore refuses boxes
smaller than :data:`MIN_BOX_PX` with a ValueError, which :func:`uavcine.vision.tracking.run_tracker`
counts as a failure, as it does for other boxes OpenCV refuses.

Search regions (what a target may move between two frames and still be found)
------------------------------------------------------------------------------
From the opencv_contrib sources (``modules/tracking/src``), default parameters, box w x h:

* **KCF** (``trackerKCF.cpp``): the box is padded to a window of 2w x 2h centred on it
  (``roi.x -= roi.width/2; roi.width *= 2``) and the correlation peak is searched in it (circular:
  shifts up to w/2, h/2 keep the whole target inside the window; at most w, h in theory). If the
  peak response is below ``detect_thresh`` = 0.5 ``update`` reports failure. Boxes larger than
  ``max_patch_size`` = 6400 px^2 are processed at half resolution (same window in pixels).
* **CSRT** (``trackerCSRT.cpp``; in 5.x ``opencv/modules/video/src/tracking/tracker_csrt.cpp``): a
  square template of side (w + h)/2 + ``padding`` sqrt(w h), ``padding`` = 3, i.e. 4 w for a square
  box, centred on the box, resized to at most ``template_size`` = 200 px; the peak may be anywhere
  in it. The contrib version never reported failure; the main-repository one reports it when the
  peak response is below ``psr_threshold`` = 0.035.
* **MOSSE** (``mosseTracker.cpp``): no padding, the window is the box it is given (here the box
  times the context factor, 2w x 2h) rounded up to FFT-friendly sizes (``getOptimalDFTSize``);
  shifts up to half the window; failure when the peak-to-sidelobe ratio is below 5.7. The box keeps
  its initial size.
* **MedianFlow** (``trackerMedianFlow.cpp``): no window: a 10 x 10 grid of points in the box is
  followed by pyramidal Lucas-Kanade (3 x 3 windows, ``maxLevel`` = 5, each level halving the
  image), filtered by forward-backward error and NCC; failure when the median residual
  displacement exceeds 10 px or no point survives. Scale follows the points. Its reach is large:
  on a static background it followed a sudden 158 px jump of a 90 px sphere (the jump test of
  ``tests/test_trackers.py``, in which KCF, CSRT, MOSSE and MIL fail).
* **MIL** (``trackerSamplerAlgorithm.cpp``; since 4.5.1 in the main repository,
  ``modules/video/src/tracking/detail/tracker_sampler_algorithm.cpp``, ``MODE_DETECT``):
  candidate boxes of the same size whose top-left corner lies within ``samplerSearchWinSize`` =
  25 px (Euclidean) of the previous one and inside the image; a fixed radius in pixels, whatever
  the box size. The box keeps its size.

:func:`search_window` returns these regions as boxes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavcine.model.tracker_models import OPENCV_TRACKERS
from uavcine.util.extras import require
from uavcine.util.validation import as_finite

with require("vision"):
    import cv2

__all__ = [
    "CONSTRUCTORS",
    "DEFAULT_CONTEXT",
    "MIN_BOX_PX",
    "TRACKER_NAMES",
    "Roi",
    "Tracker",
    "make_tracker",
    "resolve_constructor",
    "search_window",
]

Roi = tuple[float, float, float, float]
"""(x, y, w, h) [px], OpenCV's box convention."""

#: Tracker names, in the order of the issue (the registry's, :data:`uavcine.model.
#: tracker_models.OPENCV_TRACKERS`).
TRACKER_NAMES: tuple[str, ...] = OPENCV_TRACKERS

#: Candidate constructors per name, tried in order (dotted paths under ``cv2``); the flag says
#: whether it builds a legacy tracker (float boxes, ``init`` returns bool).
CONSTRUCTORS: dict[str, tuple[tuple[str, bool], ...]] = {
    "kcf": (("TrackerKCF.create", False), ("TrackerKCF_create", False),
            ("legacy.TrackerKCF.create", True), ("legacy.TrackerKCF_create", True)),
    "csrt": (("TrackerCSRT.create", False), ("TrackerCSRT_create", False),
             ("legacy.TrackerCSRT.create", True), ("legacy.TrackerCSRT_create", True)),
    "mosse": (("legacy.TrackerMOSSE.create", True), ("legacy.TrackerMOSSE_create", True),
              ("TrackerMOSSE_create", True)),
    "medianflow": (("legacy.TrackerMedianFlow.create", True),
                   ("legacy.TrackerMedianFlow_create", True), ("TrackerMedianFlow_create", True)),
    "mil": (("TrackerMIL.create", False), ("TrackerMIL_create", False),
            ("legacy.TrackerMIL.create", True), ("legacy.TrackerMIL_create", True)),
}  # fmt: skip


#: Context factor per tracker (module notes): OpenCV sees the box scaled by it about its centre.
DEFAULT_CONTEXT: dict[str, float] = {
    "kcf": 1.0,
    "csrt": 1.0,
    "mosse": 2.0,
    "medianflow": 1.0,
    "mil": 1.0,
}


#: Smallest box side [px] a tracker accepts (module notes): MIL hangs on smaller boxes.
MIN_BOX_PX: dict[str, int] = {"kcf": 1, "csrt": 1, "mosse": 1, "medianflow": 1, "mil": 5}


def resolve_constructor(name: str) -> tuple[str, Callable[[], Any], bool]:
    """The OpenCV constructor used for a tracker name in the installed OpenCV.

    Returns
    -------
    (str, callable, bool)
        Its dotted path (e.g. ``'cv2.TrackerKCF.create'``), the constructor, and whether it is a
        legacy tracker.

    Raises
    ------
    ValueError
        Unknown name (the message lists the names).
    RuntimeError
        The installed OpenCV has none of the candidates (e.g. a wheel without contrib modules).
    """
    key = _check_name(name)
    for path, legacy in CONSTRUCTORS[key]:
        obj: Any = cv2
        for part in path.split("."):
            obj = getattr(obj, part, None)
            if obj is None:
                break
        if obj is not None and callable(obj):
            return f"cv2.{path}", obj, legacy
    tried = ", ".join(f"cv2.{p}" for p, _ in CONSTRUCTORS[key])
    raise RuntimeError(
        f"OpenCV {cv2.__version__} has no {key!r} tracker (tried {tried}); "
        "install opencv-contrib-python-headless"
    )


class Tracker:
    """One OpenCV tracker with a uniform interface.

    Parameters
    ----------
    name : str
        One of :data:`TRACKER_NAMES`.
    context : float, optional
        Factor (>= 1) by which the box is enlarged about its centre for OpenCV, the returned box
        being shrunk back (module notes); default :data:`DEFAULT_CONTEXT`.

    Attributes
    ----------
    name : str
        The tracker name.
    constructor : str
        Dotted path of the OpenCV constructor used.
    legacy : bool
        Whether it is a ``cv2.legacy`` tracker.
    context : float
        The context factor.
    """

    def __init__(self, name: str, *, context: float | None = None) -> None:
        self.name = _check_name(name)
        self.constructor, self._create, self.legacy = resolve_constructor(self.name)
        value = DEFAULT_CONTEXT[self.name] if context is None else float(context)
        if not math.isfinite(value) or value < 1:
            raise ValueError(f"'context' must be a finite number >= 1: {context!r}")
        self.context = value
        self._impl: Any = None

    def __repr__(self) -> str:
        return f"Tracker({self.name!r}, constructor={self.constructor!r})"

    def init(self, frame: NDArray[np.uint8], roi: ArrayLike) -> None:
        """(Re-)initialise on a frame with a box.

        A fresh OpenCV object each time (legacy trackers ignore a second ``init``).

        Parameters
        ----------
        frame : ndarray, shape (H, W, 3), uint8
            BGR image.
        roi : array_like, shape (4,)
            (x, y, w, h) [px], w, h > 0.

        Raises
        ------
        ValueError
            Invalid box, smaller than :data:`MIN_BOX_PX`, or refused by OpenCV (e.g. a box outside
            the image): the message carries OpenCV's.
        """
        box = _scale_box(_as_roi(roi), self.context)
        whole = _integer_box(box)
        if min(whole[2], whole[3]) < MIN_BOX_PX[self.name]:
            raise ValueError(
                f"{self.name}: box {box} is smaller than {MIN_BOX_PX[self.name]} px "
                "(OpenCV would never return)"
            )
        impl = self._create()
        try:
            if self.legacy:
                ok = impl.init(frame, box)
            else:
                impl.init(frame, whole)
                ok = True
        except cv2.error as exc:
            raise ValueError(f"{self.name}: OpenCV refused the box {box}: {exc}") from None
        if ok is False:
            raise ValueError(f"{self.name}: OpenCV refused the box {box}")
        self._impl = impl

    def update(self, frame: NDArray[np.uint8]) -> tuple[bool, Roi]:
        """Track into the next frame.

        Returns
        -------
        ok : bool
            The tracker's own success flag (KCF: peak >= 0.5; CSRT: peak >= 0.035; MOSSE:
            PSR >= 5.7; MedianFlow: consistent flow; MIL nearly always True).
        roi : (float, float, float, float)
            (x, y, w, h) [px]; whatever OpenCV returned when ``ok`` is False.

        Raises
        ------
        RuntimeError
            Called before :meth:`init`.
        """
        if self._impl is None:
            raise RuntimeError(f"{self.name}: update() before init()")
        try:
            ok, box = self._impl.update(frame)
        except cv2.error:
            # Modern trackers raise instead of returning False in a few corner cases (e.g. a box
            # driven out of the image); to the caller that is a lost target.
            return False, (math.nan,) * 4
        x, y, w, h = (float(v) for v in box)
        return bool(ok), _scale_box((x, y, w, h), 1.0 / self.context)


def make_tracker(name: str, *, context: float | None = None) -> Tracker:
    """A tracker by name: one of ``'kcf'``, ``'csrt'``, ``'mosse'``, ``'medianflow'``, ``'mil'``.

    Examples
    --------
    >>> make_tracker("KCF").name
    'kcf'
    >>> make_tracker("goturn")
    Traceback (most recent call last):
    ...
    ValueError: unknown tracker 'goturn' (expected one of: kcf, csrt, mosse, medianflow, mil)
    """
    return Tracker(name, context=context)


def search_window(name: str, roi: ArrayLike) -> Roi | None:
    """Region of the next frame a tracker searches, for a box, per the module notes.

    Parameters
    ----------
    name : str
        Tracker name.
    roi : array_like, shape (4,)
        Current box (x, y, w, h) [px].

    Returns
    -------
    (float, float, float, float) or None
        The region (x, y, w, h) [px], centred on the box: KCF 2w x 2h; CSRT the square of side
        (w + h)/2 + 3 sqrt(w h); MOSSE the box times its default context (2w x 2h) rounded up to
        DFT sizes; MIL the box grown by 25 px on every side (the 25 px radius of its candidate
        positions). None for MedianFlow, which has no search window (pyramidal optical flow).

    Examples
    --------
    >>> search_window("kcf", (100, 50, 40, 20))
    (80.0, 40.0, 80.0, 40.0)
    """
    key = _check_name(name)
    x, y, w, h = _as_roi(roi)
    cx, cy = x + w / 2, y + h / 2
    if key == "kcf":
        sw, sh = 2 * w, 2 * h
    elif key == "csrt":
        sw = sh = (w + h) / 2 + 3.0 * math.sqrt(w * h)
    elif key == "mosse":
        pad = DEFAULT_CONTEXT["mosse"]
        sw = float(cv2.getOptimalDFTSize(int(w * pad)))
        sh = float(cv2.getOptimalDFTSize(int(h * pad)))
    elif key == "mil":
        sw, sh = w + 50.0, h + 50.0
    else:
        return None
    return (cx - sw / 2, cy - sh / 2, sw, sh)


def _check_name(name: str) -> str:
    key = str(name).lower()
    if key not in TRACKER_NAMES:
        raise ValueError(f"unknown tracker {name!r} (expected one of: {', '.join(TRACKER_NAMES)})")
    return key


def _as_roi(roi: ArrayLike) -> Roi:
    box = as_finite(roi, "roi")
    if box.shape != (4,):
        raise ValueError(f"'roi' must have shape (4,) (x, y, w, h): got {box.shape}")
    if box[2] <= 0 or box[3] <= 0:
        raise ValueError(f"'roi' must have w, h > 0: {box.tolist()}")
    x, y, w, h = (float(v) for v in box)
    return (x, y, w, h)


def _scale_box(box: Roi, factor: float) -> Roi:
    """The box scaled by a factor about its centre."""
    if factor == 1.0:
        return box
    x, y, w, h = box
    return (x + w * (1 - factor) / 2, y + h * (1 - factor) / 2, w * factor, h * factor)


def _integer_box(box: Roi) -> tuple[int, int, int, int]:
    """Whole-pixel box for the modern API: edges rounded, at least 1 px wide and high."""
    x, y, w, h = box
    x0, y0 = round(x), round(y)
    return (x0, y0, max(round(x + w) - x0, 1), max(round(y + h) - y0, 1))

"""How far a 2D tracker can follow the target's image between two frames: its *reach* [px].

A tracker searches about its previous box. Whether it holds the target at t + 1 depends on how
far the target's image moved since frame t, against the tracker's reach, which depends on the
ROI's size and on how close the ROI sits to the frame border (the search window is cut there).
A :class:`TrackerModel` gives that reach,

    reach(r, b) = min(slope r' + intercept, cap, border_gain b') / s        [px]

with r the ROI radius (half its larger side) and b the distance from the ROI's centre to the
nearest frame border, both in the camera's pixels; primes are the same lengths at the
calibration resolution (``CALIBRATION_HEIGHT_PX`` lines; s = that / the camera's height), because
a tracker's search window is a number of pixels of the image it runs on, and the trackers were
calibrated on 640 x 360 renders. ``uavcine calibrate --write-models`` measures the coefficients
per tracker on rendered one-frame jumps (:mod:`uavcine.experiments.calibration`, fitted by
:mod:`uavcine.experiments.reach_fit`) and writes ``uavcine/data/tracker_models.json``
(:func:`models_path`), which :func:`load_tracker_models` reads; its ``source`` names the command,
the OpenCV version and the seed (docs/trackers.md, "Tracker models", has the table).

The paper's radius, R_max = min(H/2, w k r) (:class:`uavcine.model.feasibility.AdaptiveRMax`),
is the model named ``paper``: it ignores the border distance (its k is about the centred ROI).

>>> m = tracker_model("kcf")
>>> m.name
'kcf'
>>> bool(m.reach_px(100.0, 1080) > 0)
True
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from uavcine.util.validation import FloatArray

__all__ = [
    "CALIBRATION_HEIGHT_PX",
    "OPENCV_TRACKERS",
    "TRACKER_MODEL_NAMES",
    "TrackerModel",
    "load_tracker_models",
    "models_path",
    "parse_tracker_models",
    "tracker_model",
]

#: Frame height [px] of the renders the trackers were calibrated on (640 x 360).
CALIBRATION_HEIGHT_PX = 360

#: The data file :func:`load_tracker_models` reads (in the ``uavcine.data`` package).
_DATA_FILE = "tracker_models.json"
#: The coefficients a preset may give (:class:`TrackerModel`'s fields).
_COEFFICIENTS = ("slope", "intercept_px", "cap_px", "border_gain")


@dataclass(frozen=True, slots=True)
class TrackerModel:
    """A tracker's calibrated reach: how far the target's image may move between two frames.

    reach(r, b) = min(slope r' + intercept, cap, border_gain b') / s [px of the camera], with r
    the ROI radius (half its larger side) and b the distance from the ROI's centre to the
    nearest frame border; primes are those lengths at the calibration resolution
    (:data:`CALIBRATION_HEIGHT_PX` = 360 lines: s = 360 / the camera's height), because the
    trackers were calibrated on 640 x 360 renders (``uavcine calibrate --write-models``; the
    presets ship in ``uavcine/data/tracker_models.json``, :func:`tracker_model` reads one).

    Attributes
    ----------
    name : str
        The tracker (``kcf``, ``csrt``, ``mosse``, ``medianflow``, ``mil``).
    slope : float
        Reach per pixel of ROI radius (dimensionless).
    intercept_px : float
        Reach of a vanishing ROI, at the calibration resolution [px].
    cap_px : float
        Largest reach whatever the ROI, at the calibration resolution [px] (``inf``: none).
    border_gain : float
        Reach per pixel of distance from the ROI centre to the nearest frame border (``inf``:
        the border does not limit it).
    ci : dict of str to (float, float)
        95 % intervals of the coefficients that were fitted.
    source : str
        The command and software that measured the coefficients.
    """

    name: str
    slope: float
    intercept_px: float = 0.0
    cap_px: float = math.inf
    border_gain: float = math.inf
    ci: dict[str, tuple[float, float]] = field(default_factory=dict, compare=False)
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        for key in ("slope", "intercept_px", "cap_px", "border_gain"):
            value = float(getattr(self, key))
            if math.isnan(value) or value < 0:
                raise ValueError(f"tracker model {self.name!r}: '{key}' must be >= 0: {value}")
            object.__setattr__(self, key, value)
        if self.slope == 0 and self.intercept_px == 0:
            raise ValueError(f"tracker model {self.name!r}: reach is 0 for every ROI")

    def reach_px(
        self, roi_radius_px: ArrayLike, image_height_px: float, border_px: ArrayLike | None = None
    ) -> FloatArray:
        """Reach [px of the camera], broadcast over ``roi_radius_px`` and ``border_px``.

        Parameters
        ----------
        roi_radius_px : array_like
            ROI radius r in the camera's pixels.
        image_height_px : float
            The camera's frame height H [px].
        border_px : array_like, optional
            Distance from the ROI centre to the nearest frame border [px]; default H / 2 (a
            centred ROI).
        """
        s = CALIBRATION_HEIGHT_PX / float(image_height_px)
        r = np.asarray(roi_radius_px, dtype=np.float64) * s
        b = np.asarray(image_height_px / 2.0 if border_px is None else border_px, np.float64) * s
        out: FloatArray = np.asarray(self._reach(r, b) / s, np.float64)
        return out

    def reach_list(
        self,
        roi_radius_px: Sequence[float],
        image_height_px: float,
        border_px: float | Sequence[float],
    ) -> list[float]:
        """:meth:`reach_px` of several ROIs with one border distance, or one per ROI, on Python
        floats (the on-board kernel's; the same arithmetic, a test keeps the two equal)."""
        s = CALIBRATION_HEIGHT_PX / float(image_height_px)
        gain = self.border_gain
        finite_gain = math.isfinite(gain)
        slope, intercept, cap = self.slope, self.intercept_px, self.cap_px
        out = []
        if isinstance(border_px, (int, float)):  # one border: the cut once (the on-board case)
            b = border_px * s
            cut = gain * (b if b > 0.0 else 0.0) if finite_gain else math.inf
            for roi in roi_radius_px:
                free = slope * (roi * s) + intercept
                free = cap if cap < free else free
                out.append((cut if cut < free else free) / s)
            return out
        if len(border_px) == len(roi_radius_px):
            borders: Iterable[float] = border_px
        else:
            raise ValueError(f"{len(roi_radius_px)} ROIs but {len(border_px)} border distances")
        last = cut = math.nan
        for roi, border in zip(roi_radius_px, borders, strict=False):  # lengths checked above
            if border != last:  # the cut once per border distance
                last = border
                b = border * s
                cut = gain * (b if b > 0.0 else 0.0) if finite_gain else math.inf
            free = slope * (roi * s) + intercept
            free = cap if cap < free else free
            out.append((cut if cut < free else free) / s)
        return out

    def _reach(self, r: FloatArray, b: FloatArray) -> FloatArray:
        """The model in calibration pixels (arrays)."""
        free = np.minimum(self.slope * r + self.intercept_px, self.cap_px)
        if math.isfinite(self.border_gain):
            return np.minimum(free, self.border_gain * np.maximum(b, 0.0))
        return free

    def __call__(self, roi_radius_px: ArrayLike, image_height_px: int) -> FloatArray:
        """The reach of a centred ROI: the R_max policy interface of
        :class:`uavcine.model.feasibility.AdaptiveRMax`."""
        return self.reach_px(roi_radius_px, image_height_px)


def models_path() -> Path:
    """Where the shipped presets live: ``tracker_models.json`` in the ``uavcine.data`` package
    (in a source checkout, ``src/uavcine/data/tracker_models.json``)."""
    return Path(str(resources.files("uavcine.data").joinpath(_DATA_FILE)))


def parse_tracker_models(raw: Mapping[str, object]) -> dict[str, TrackerModel]:
    """The models of a ``tracker_models.json`` document (already parsed), by name.

    The document is ``{"source": str, "trackers": {name: {"slope": ..., "intercept_px": ...,
    "cap_px": ..., "border_gain": ..., "ci": {coefficient: [lo, hi]}}}}``; a missing coefficient
    takes its default, ``null`` stands for ``inf`` (an unbounded cap, gain or interval end), and
    other top-level keys are ignored.

    >>> parse_tracker_models({"trackers": {"t": {"slope": 2, "cap_px": None}}})["t"].cap_px
    inf
    """

    def num(v: object, where: str) -> float:
        if v is None:
            return math.inf
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"tracker models: {where} must be a number or null: {v!r}")
        return float(v)

    trackers = raw.get("trackers")
    if not isinstance(trackers, Mapping):
        raise ValueError("tracker models: 'trackers' must be an object of models by name")
    source = str(raw.get("source", ""))
    out: dict[str, TrackerModel] = {}
    for name, entry in trackers.items():
        if not isinstance(entry, Mapping):
            raise ValueError(f"tracker models: trackers.{name} must be an object")
        coeffs = {k: num(v, f"trackers.{name}.{k}") for k, v in entry.items() if k != "ci"}
        unknown = set(coeffs) - set(_COEFFICIENTS)
        if unknown:
            raise ValueError(f"tracker models: trackers.{name}: unknown key(s) {sorted(unknown)}")
        ci_raw = entry.get("ci", {})
        if not isinstance(ci_raw, Mapping):
            raise ValueError(f"tracker models: trackers.{name}.ci must be an object")
        ci = {
            k: (num(v[0], f"trackers.{name}.ci.{k}"), num(v[1], f"trackers.{name}.ci.{k}"))
            for k, v in ci_raw.items()
        }
        out[str(name)] = TrackerModel(str(name), ci=ci, source=source, **coeffs)
    return out


@cache
def load_tracker_models() -> dict[str, TrackerModel]:
    """The calibrated models shipped in ``uavcine/data/tracker_models.json``, by name."""
    text = resources.files("uavcine.data").joinpath(_DATA_FILE).read_text(encoding="utf-8")
    return parse_tracker_models(json.loads(text))


#: The OpenCV trackers, by the names every tool uses (``uavcine.vision.TRACKER_NAMES``, the
#: tracker ground truth, ``--video-tracker``); each has a calibrated model.
OPENCV_TRACKERS: tuple[str, ...] = ("kcf", "csrt", "mosse", "medianflow", "mil")
#: Names of the calibrated tracker models, plus ``paper`` (the paper's w k r).
TRACKER_MODEL_NAMES: tuple[str, ...] = ("paper", *OPENCV_TRACKERS)


def tracker_model(name: str) -> TrackerModel:
    """The calibrated model of tracker ``name`` (case-insensitive); ``ValueError`` naming the
    known ones otherwise. (``paper`` is not a :class:`TrackerModel`: see
    :func:`uavcine.model.feasibility.radius_model`.)"""
    models = load_tracker_models()
    key = str(name).lower()
    if key not in models:
        raise ValueError(f"unknown tracker model {name!r} (expected one of: {', '.join(models)})")
    return models[key]

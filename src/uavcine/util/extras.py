"""Optional dependencies: which extra of the package brings which module, and the one error a
missing one gives.

The core install (geometry, shots, plan checking, the monitor, track replay) needs none of
OpenCV, Dask, pyarrow, the ROS 2 readers or moderngl; they come with the extras ``vision``,
``sweeps``, ``parquet``, ``ros`` and ``render``.
Each import of them is wrapped in :func:`require`, so a user without the extra reads one line
naming it instead of a ``ModuleNotFoundError`` traceback::

    with require("vision"):
        import cv2

The CLI reports :class:`MissingExtraError` as ``uavcine: error: uavcine CMD: needs the 'vision'
extra ...`` with exit code 2.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["EXTRAS", "MissingExtraError", "ensure", "require"]

#: The extras of ``pyproject.toml`` and what they bring (for the messages and the docs).
EXTRAS = {
    "vision": "OpenCV (cv2): rendered views and real trackers",
    "sweeps": "Dask and pyarrow: parameter sweeps",
    "parquet": "pyarrow: Parquet timelines",
    "ros": "rosbags, mcap and Foxglove's protobuf schemas: ROS 2 bags in, Foxglove MCAP out",
    "render": "moderngl on Mesa's EGL: the 3D scene (--scene 3d)",
}


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the extra that brings it."""


@contextmanager
def require(extra: str) -> Iterator[None]:
    """Turn an :class:`ImportError` in the ``with`` block into a :class:`MissingExtraError`
    naming ``extra`` (one of :data:`EXTRAS`).

    >>> import sys
    >>> saved, sys.modules["cv2"] = sys.modules.get("cv2"), None  # as if not installed
    >>> try:
    ...     with require("vision"):
    ...         import cv2
    ... except MissingExtraError as exc:
    ...     print(exc)
    needs the 'vision' extra: pip install 'uavcine[vision]' (no module cv2)
    >>> if saved is None:
    ...     del sys.modules["cv2"]
    ... else:
    ...     sys.modules["cv2"] = saved
    """
    if extra not in EXTRAS:
        raise ValueError(f"unknown extra {extra!r}: one of {', '.join(EXTRAS)}")
    try:
        yield
    except MissingExtraError:
        raise
    except ImportError as exc:
        # A module that is there but fails to load (an opencv-python next to
        # opencv-contrib-python-headless) says so in its own words.
        missing = f"no module {exc.name}" if exc.name else " ".join(str(exc).split())
        raise MissingExtraError(
            f"needs the {extra!r} extra: pip install 'uavcine[{extra}]' ({missing})",
            name=exc.name,
        ) from exc


def ensure(extra: str, *modules: str) -> None:
    """Raise :class:`MissingExtraError` naming ``extra`` unless every one of ``modules`` can be
    imported; imports nothing (cheap, for a command's first line).

    >>> ensure("vision", "uavcine")
    >>> ensure("parquet", "no_such_module")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    uavcine.util.extras.MissingExtraError: needs the 'parquet' extra: ... (no module no_such_module)
    """
    for module in modules:
        with require(extra):
            try:
                found = importlib.util.find_spec(module) is not None
            except (ImportError, ValueError):  # a parent package missing, or no __spec__
                found = False
            if not found:
                raise ModuleNotFoundError(f"no module {module}", name=module)

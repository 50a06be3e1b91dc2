"""The data files shipped in the package, by name: ``package:NAME`` on the command line.

A pip install has no ``examples/`` or ``src/`` folder to point at, so the commands that read a
file also take ``package:NAME`` for one the wheel carries: a flight log of
``uavcine/data/flightlogs/`` (``uavcine replay package:mavic_pro.SRT``) or a track of
``uavcine/data/tracks/`` (``--target package:nick.fit``, as a plan's ``track:``).
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from uavcine.util.errors import suggest

__all__ = ["PACKAGE_PREFIX", "resolve_shipped", "shipped_files"]

#: The prefix that names a shipped file instead of a path.
PACKAGE_PREFIX = "package:"

#: What a shipped file of each kind is (the folder in ``uavcine/data``, the suffixes).
_KINDS = {
    "flightlogs": (".srt", ".ulg", ".bin", ".tlog"),
    "tracks": (".fit", ".gpx", ".csv", ".nmea"),
}


def shipped_files(kind: str) -> list[Path]:
    """The files of ``kind`` (``flightlogs`` or ``tracks``) shipped in the package, by name."""
    # The package is installed from a directory (pip/editable), so the resource is a real path.
    folder = Path(str(resources.files("uavcine").joinpath("data", kind)))
    return sorted(p for p in folder.iterdir() if p.suffix.lower() in _KINDS[kind])


def resolve_shipped(value: str | Path, kind: str, *, where: str) -> Path:
    """``value`` as a path: a shipped file for ``package:NAME``, else the path unchanged.

    Raises
    ------
    ValueError
        One line naming ``where``, for a ``package:`` name that is not shipped (with the
        closest name and the list).
    """
    text = str(value)
    if not text.startswith(PACKAGE_PREFIX):
        return Path(value)
    name = text[len(PACKAGE_PREFIX) :]
    files = {p.name: p for p in shipped_files(kind)}
    if name not in files:
        raise ValueError(f"{where}: no shipped file {name!r}{suggest(name, list(files))}")
    return files[name]

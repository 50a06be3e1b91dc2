"""The sweep's data: which clips every cell films and the track files it names.

A track is a named set (:data:`TRACK_SETS`) or a file, by a path relative to the sweep file or a
shipped track's file name. Files are read once per version when the sweep is loaded, so a file
that is not a usable track is the sweep file's error, not a failed cell after the cluster's
start-up.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

from uavcine.loop.params import default
from uavcine.loop.protocol import default_tracks
from uavcine.sources.readers import TrackError, read_track

__all__ = ["TRACK_SETS", "DataSettings", "track_error", "track_file"]

#: Named track sets; anything else is a track file.
TRACK_SETS: tuple[str, ...] = ("synthetic", "shipped", "all")


@dataclass(frozen=True, slots=True)
class DataSettings:
    """Which clips every cell films (the ``data`` section).

    Attributes
    ----------
    synthetic : int
        Number of synthetic cyclists (track ``synthetic`` or ``all``).
    duration_s : float
        Clip length [s].
    clips_per_track : int
        Clips per recorded track file (0 = all).
    scene : str
        What the tracker cells' views show (:data:`uavcine.loop.params.NAMES` ``["scene"]``):
        the sphere, or the 3D scene (the ``render`` extra; docs/scenes.md).
    """

    synthetic: int = default("synthetic")
    duration_s: float = default("duration_s")
    clips_per_track: int = default("clips_per_track")
    scene: str = "sphere"


def track_error(track: str, base_dir: Path, data: DataSettings) -> str | None:
    """Why ``track`` cannot be filmed with ``data`` (None: it can)."""
    if track == "synthetic" and data.synthetic == 0:
        return "track 'synthetic' needs data.synthetic > 0"
    if track in TRACK_SETS:
        return None
    found = track_file(track, base_dir)
    if found is None:
        return (
            f"no such track file {track!r} (give synthetic, shipped, all, a shipped "
            "track's file name, or a path relative to the sweep file)"
        )
    # Read it now, before any worker starts: a file that is not a track (or not a usable one)
    # is the spec's error, not a failed cell after the cluster's start-up.
    st = found.stat()
    return _track_problem(found, st.st_mtime_ns, st.st_size)


@functools.lru_cache(maxsize=64)
def _track_problem(path: Path, mtime_ns: int, size: int) -> str | None:
    """What is wrong with a track file (None: it reads), once per file version: a random
    section names the same file in many samples."""
    del mtime_ns, size  # the cache key: a file rewritten since is read again
    try:
        read_track(path)
    except TrackError as exc:
        return str(exc)
    return None


def track_file(track: str, base_dir: Path) -> Path | None:
    """A track named by a path (relative to the sweep file) or a shipped track's file name."""
    candidate = Path(track)
    if not candidate.is_absolute():
        candidate = base_dir / candidate
    if candidate.is_file():
        return candidate.resolve()
    for shipped in default_tracks():
        if shipped.name == track:
            return shipped
    return None

r"""DJI video telemetry subtitles (``.SRT``): the drone's position and focal length per frame.

No maintained parser on the package index reads every format in the samples (the few there
handle one firmware's bracketed fields), so this is our own; ``tests/test_flightlogs_srt.py``
runs it on every sample. A file is a sequence of subtitle blocks separated by blank lines; each
block is one video frame (newer models) or one second (older ones). Fields read, in any of the
formats seen:

* the block's time range ``HH:MM:SS,mmm --> HH:MM:SS,mmm`` (video time, the log clock);
* the date-time ``2022-08-07 13:40:40,774,808`` or ``2017.8.5 14:11:51`` (taken as UTC: DJI
  writes the drone's clock, which the app sets from the phone; ``--offset`` corrects a local
  time);
* the position: ``[latitude: ..] [longitude: ..]`` (with or without a space before the colon,
  ``longtitude`` as some firmware spells it), ``GPS(lon,lat,alt)`` / ``GPS (lon, lat, alt)``;
  the Matrice 300 firmware writes ``GPS(lat,lon,altM)`` with a unit, which is how it is told apart
  (and a first value beyond +-90 is a longitude whatever the format);
* the altitude: ``[altitude: ..]`` or ``[abs_alt: ..]`` (above sea level), ``[rel_alt: ..]``,
  ``BAROMETER:..``, ``Hb:..`` or ``H ..m`` (above the take-off point, preferred: barometric
  height is steadier than GNSS altitude; the replay puts the take-off point at the subject's
  altitude, see ``docs/replay.md``);
* the home point ``HOME(lon,lat[,alt])`` (kept as a note);
* ``[focal_len: ..]``: the 35 mm-equivalent focal length, in tenths of a millimetre when written
  as an integer (``240`` = 24.0 mm), in millimetres when written with a decimal point. The real
  focal length is f_35 / crop factor, from :data:`DJI_CAMERAS` (``camera=``) or ``crop_factor=``.

A file whose last block is cut short, or with no position at all, is refused with one line.
"""

from __future__ import annotations

import itertools
import re
import warnings
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from uavcine.model.camera import Camera
from uavcine.sources.flight import AltRef, Fixes, FlightLog, FlightWarning, Series, file_error
from uavcine.sources.srt_clips import clips
from uavcine.util.validation import positive_float

__all__ = ["DEFAULT_DJI_CAMERA", "DJI_CAMERAS", "DjiCamera", "dji_camera", "read_srt"]

#: Diagonal of the 35 mm film frame [mm]: crop factor = 43.27 mm / sensor diagonal.
FULL_FRAME_DIAGONAL_MM = 43.27


@dataclass(frozen=True, slots=True)
class DjiCamera:
    """A DJI drone camera: what converts a 35 mm-equivalent focal length into the real one.

    Attributes
    ----------
    name : str
    crop_factor : float
        43.27 mm / sensor diagonal.
    sensor_width_mm : float
        Width of the sensor area the 16:9 video uses [mm].
    f35_min_mm, f35_max_mm : float
        The 35 mm-equivalent zoom range [mm], digital zoom included.
    """

    name: str
    crop_factor: float
    sensor_width_mm: float
    f35_min_mm: float
    f35_max_mm: float

    def camera(self, width_px: int = 1920, height_px: int = 1080) -> Camera:
        """The :class:`~uavcine.model.camera.Camera` of this drone's video at W x H [px]: square
        pixels of sensor width / W, the real zoom range f_35 / crop factor."""
        pixel = self.sensor_width_mm * 1e-3 / width_px
        return Camera(
            width_px=width_px,
            height_px=height_px,
            pixel_width=pixel,
            pixel_height=pixel,
            focal_min=self.f35_min_mm * 1e-3 / self.crop_factor,
            focal_max=self.f35_max_mm * 1e-3 / self.crop_factor,
            name=f"{self.name} ({width_px}x{height_px})",
        )


#: Published figures of common DJI cameras (sensor format, 35 mm-equivalent focal length; the
#: maximum includes the digital zoom the model allows in video). Keys are what ``camera=`` takes.
DJI_CAMERAS: dict[str, DjiCamera] = {
    "air2s": DjiCamera("DJI Air 2S (1in, 22 mm eq.)", 2.7, 13.2, 22.0, 88.0),
    "mavic_air2": DjiCamera("DJI Mavic Air 2 (1/2in, 24 mm eq.)", 5.4, 6.4, 24.0, 192.0),
    "mavic_air": DjiCamera("DJI Mavic Air (1/2.3in, 24 mm eq.)", 5.6, 6.17, 24.0, 48.0),
    "mavic_pro": DjiCamera("DJI Mavic Pro (1/2.3in, 26 mm eq.)", 5.6, 6.17, 26.0, 52.0),
    "mavic_mini": DjiCamera("DJI Mavic Mini (1/2.3in, 24 mm eq.)", 5.6, 6.17, 24.0, 96.0),
    "mavic_2_pro": DjiCamera("DJI Mavic 2 Pro (1in, 28 mm eq.)", 2.7, 13.2, 28.0, 84.0),
    "mavic_2_zoom": DjiCamera("DJI Mavic 2 Zoom (1/2.3in, 24-48 mm eq.)", 5.6, 6.17, 24.0, 96.0),
    "mavic_3": DjiCamera("DJI Mavic 3 (4/3in, 24 mm eq.)", 2.0, 17.3, 24.0, 672.0),
    "mini_3_pro": DjiCamera("DJI Mini 3 Pro (1/1.3in, 24 mm eq.)", 3.6, 9.6, 24.0, 96.0),
    "phantom_4_pro": DjiCamera("DJI Phantom 4 Pro / RTK (1in, 24 mm eq.)", 2.7, 13.2, 24.0, 24.0),
    "zenmuse_h20": DjiCamera(
        "DJI Zenmuse H20 zoom (1/1.7in, 31.7-556 mm eq.)", 4.6, 7.6, 31.7, 556.2
    ),
}

#: Used when neither the camera nor the crop factor is given.
DEFAULT_DJI_CAMERA = "air2s"


def dji_camera(name: str) -> DjiCamera:
    """The table entry ``name`` (case-insensitive, ``-`` or ``_``); ValueError naming the known."""
    key = name.strip().lower().replace("-", "_").replace(" ", "_")
    if key not in DJI_CAMERAS:
        raise ValueError(f"unknown DJI camera {name!r} (known: {', '.join(DJI_CAMERAS)})")
    return DJI_CAMERAS[key]


_NUM = r"[-+]?(?:\d+(?:\.\d*)?(?:[eE][-+]?\d+)?|nan|inf(?:inity)?)"
_RANGE = re.compile(r"(\d+):(\d\d):(\d\d)[,.](\d{1,3})\s*-->")
_DATE = re.compile(
    r"(\d{4})[-.](\d{1,2})[-.](\d{1,2})\s+(\d{1,2}):(\d\d):(\d\d)(?:[,.](\d{1,3})(?:,(\d{1,3}))?)?"
)
_FIELD = re.compile(r"\[\s*(\w+)\s*:\s*(" + _NUM + r")", re.IGNORECASE)
_GPS = re.compile(
    r"GPS\s*\(\s*(" + _NUM + r")\s*,\s*(" + _NUM + r")\s*(?:,\s*(" + _NUM + r")(M?))?",
    re.IGNORECASE,
)
_HOME = re.compile(r"HOME\s*\(\s*(" + _NUM + r")\s*,\s*(" + _NUM + ")")
_REL = re.compile(r"(?:BAROMETER:\s*|Hb:\s*|\bH\s+)(" + _NUM + r")")
_COUNT = re.compile(r"(?:FrameCnt|SrtCnt)\s*:\s*(\d+)")
_GPRY = re.compile(
    r"G\.PRY\s*\(\s*(" + _NUM + r")\D*?,\s*(" + _NUM + r")\D*?,\s*(" + _NUM + r")",
    re.IGNORECASE,
)
_LAT_KEYS = ("latitude", "lat")
_LON_KEYS = ("longitude", "longtitude", "lon")


def read_srt(
    path: str | Path, *, camera: str | None = None, crop_factor: float | None = None
) -> FlightLog:
    """Read a DJI ``.SRT`` telemetry file: fixes, home point, gimbal, focal_len per block.

    Parameters
    ----------
    path : path
    camera : str, optional
        A key of :data:`DJI_CAMERAS`, for the crop factor; default :data:`DEFAULT_DJI_CAMERA`
        (with a note saying so) when the file records a focal length.
    crop_factor : float, optional
        Overrides the camera's crop factor.

    Raises
    ------
    FlightError
        If the file is empty, not UTF-8 text, cut short, or has no position.
    """
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise file_error(
            file, f"not a DJI SRT text file ({exc.reason} at byte {exc.start})"
        ) from None
    blocks = [b for b in re.split(r"\r?\n\s*\r?\n", text.replace("\r", "")) if b.strip()]
    if not blocks:
        raise file_error(file, "empty DJI SRT file (no subtitle block)")
    rows = [_block(b) for b in blocks]
    has_pos = np.array([r["lat"] is not None for r in rows])
    if not has_pos.any():
        raise file_error(file, f"no GPS position in any of its {len(rows)} subtitle blocks")
    if not has_pos[-1] or _cut(blocks[-1]):
        raise file_error(
            file,
            f"DJI SRT file cut short: its last block ({len(rows)}) is incomplete; "
            f"{int(has_pos[:-1].sum())} complete blocks before it",
        )
    numbers = np.array([_number(b, k + 1) for k, b in enumerate(blocks)])
    keep = [k for k, r in enumerate(rows) if r["lat"] is not None]
    rows = [rows[k] for k in keep]
    numbers = numbers[keep]
    video = _column(rows, "video")
    utc = _column(rows, "utc")
    if not (np.isfinite(video).all() or np.isfinite(utc).all()):
        raise file_error(file, "DJI SRT blocks without a time range or a date-time")
    lat, lon = _column(rows, "lat"), _column(rows, "lon")
    bad = _bad_position(lat, lon)
    if bad.any():
        warnings.warn(
            FlightWarning(
                f"{file}: {_blocks(numbers[bad])}: {_what_position(lat, lon, bad)}: "
                f"dropped ({int(bad.sum())} of {len(rows)} blocks)"
            ),
            stacklevel=2,
        )
        lat, lon = np.where(bad, np.nan, lat), np.where(bad, np.nan, lon)
    cl = clips(video, utc, _column(rows, "count"), lat, lon, numbers)
    t, offset = cl.time_s, cl.utc_offset_s
    notes = []
    if len(cl.bounds) > 1:
        notes.append(
            f"{len(cl.bounds)} clips joined in this file ({'; '.join(cl.joins[:4])}"
            f"{'; ...' if len(cl.joins) > 4 else ''}): replayed as {len(cl.bounds)} segments, "
            "each on its own clock, never smoothed across a join"
        )
        ends = [(float(t[a]), float(t[b])) for a, b in cl.bounds]
        for (_, e0), (s1, _) in itertools.pairwise(ends):
            if s1 <= e0:
                raise file_error(
                    file,
                    f"joined clips overlap in time ({', '.join(cl.joins)}): split the file "
                    "into its clips",
                )
    rel = _column(rows, "rel")
    absolute = _column(rows, "abs")
    if np.isfinite(rel).any():
        alt, ref = rel, AltRef.TAKEOFF
        notes.append("altitude: barometric height above the take-off point")
        other = ~np.isfinite(rel) & np.isfinite(absolute)
        if other.any():  # joined clips of two models: one reference per file is kept
            warnings.warn(
                FlightWarning(
                    f"{file}: {_blocks(numbers[other])}: no height above take-off, only "
                    f"'altitude' (AMSL): their altitude is interpolated from the blocks that "
                    f"have one ({int(other.sum())} of {len(rows)} blocks)"
                ),
                stacklevel=2,
            )
    elif np.isfinite(absolute).any():
        alt, ref = absolute, AltRef.AMSL
        notes.append("altitude: as written in the file (GNSS, above sea level)")
    else:
        alt, ref = rel, AltRef.NONE
        notes.append("no altitude in the file: the drone is taken at the take-off height")
    vehicle = Fixes.clean(t, lat, lon, alt, ref, "SRT GPS")
    if vehicle is None:
        raise file_error(file, "no valid GPS position (all (0, 0) or out of range)")
    home = next((r["home"] for r in rows if isinstance(r["home"], tuple)), None)
    if home is not None:
        notes.append(f"home point lat {home[0]:.6f}, lon {home[1]:.6f}")
    if offset is None:
        notes.append("no date-time in the file: the log's own clock only (give --offset)")
    if cl.frame_rate_hz is not None:
        notes.append(f"video frame rate {cl.frame_rate_hz:g} Hz from the SRT's per-frame timing")
    focal = _focal(file, t, rows, numbers, camera, crop_factor, notes)
    return FlightLog(
        path=file,
        format="DJI SRT",
        vehicle=vehicle,
        gimbal=_gimbal(t, rows),
        focal_m=focal,
        utc_offset_s=offset,
        notes=tuple(notes),
        segments=tuple((float(t[a]), float(t[b])) for a, b in cl.bounds)
        if len(cl.bounds) > 1
        else (),
        frame_rate_hz=cl.frame_rate_hz,
    )


#: The 35 mm-equivalent focal lengths a DJI camera can record [mm]: anything outside is not a
#: focal length (a damaged or hand-edited file) and is dropped with a warning.
F35_RANGE_MM = (1.0, 2000.0)


def _column(rows: list[dict[str, object]], key: str) -> np.ndarray:
    return np.array([np.nan if r[key] is None else r[key] for r in rows], dtype=np.float64)


def _number(block: str, default: int) -> int:
    """The block's subtitle number (its first line), else its position in the file."""
    first = block.strip().split("\n", 1)[0].strip()
    return int(first) if first.isdigit() else default


def _blocks(numbers: np.ndarray) -> str:
    shown = ", ".join(str(n) for n in numbers[:3])
    more = f" and {numbers.size - 3} more" if numbers.size > 3 else ""
    return f"block{'s' if numbers.size > 1 else ''} {shown}{more}"


def _bad_position(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    return ~(np.isfinite(lat) & np.isfinite(lon) & (np.abs(lat) <= 90) & (np.abs(lon) <= 180))


def _what_position(lat: np.ndarray, lon: np.ndarray, bad: np.ndarray) -> str:
    i = int(np.argmax(bad))
    if not np.isfinite(lat[i]) or abs(lat[i]) > 90:
        return f"'latitude' {lat[i]:g} is not a latitude (-90..90 deg)"
    return f"'longitude' {lon[i]:g} is not a longitude (-180..180 deg)"


def _gimbal(t: np.ndarray, rows: list[dict[str, object]]) -> Series | None:
    """``G.PRY`` (pitch, roll, yaw) [deg] as angles (roll, pitch, yaw) [rad], if recorded."""
    pry = np.array(
        [r["gpry"] if isinstance(r["gpry"], tuple) else (np.nan,) * 3 for r in rows],
        dtype=np.float64,
    )
    ok = np.isfinite(pry).all(axis=1)
    if not ok.any():
        return None
    ang = np.radians(pry[ok][:, [1, 0, 2]])
    return Series(t[ok], ang, ("roll", "pitch", "yaw"), "rad", "SRT G.PRY")


def _focal(
    file: Path,
    t: np.ndarray,
    rows: list[dict[str, object]],
    numbers: np.ndarray,
    camera: str | None,
    crop_factor: float | None,
    notes: list[str],
) -> Series | None:
    f35 = _column(rows, "f35")
    given = ~np.isnan(f35) | np.array([r["f35_raw"] is not None for r in rows])
    lo, hi = F35_RANGE_MM
    ok = np.isfinite(f35) & (f35 >= lo) & (f35 <= hi)
    bad = given & ~ok
    if bad.any():
        i = int(np.argmax(bad))
        warnings.warn(
            FlightWarning(
                f"{file}: {_blocks(numbers[bad])}: 'focal_len' {rows[i]['f35_raw']} is not a "
                f"35 mm-equivalent focal length ({lo:g}-{hi:g} mm): dropped "
                f"({int(bad.sum())} of {int(given.sum())} blocks that record one)"
            ),
            stacklevel=3,
        )
    if not ok.any():
        notes.append("no focal length recorded")
        return None
    cam = dji_camera(camera if camera is not None else DEFAULT_DJI_CAMERA)
    crop = cam.crop_factor if crop_factor is None else positive_float(crop_factor, "crop_factor")
    if camera is None and crop_factor is None:
        notes.append(
            f"focal length: crop factor {crop:g} of the default camera {cam.name} "
            "(give the drone's camera or crop factor)"
        )
    else:
        notes.append(f"focal length: 35 mm-equivalent / crop factor {crop:g}")
    return Series(t[ok], (f35[ok] * 1e-3 / crop)[:, None], ("focal_m",), "m", "SRT focal_len")


def _cut(block: str) -> bool:
    """A block whose bracketed fields stop mid-field (``[lo`` at the end of the file)."""
    return block.count("[") != block.count("]")


def _block(block: str) -> dict[str, object]:
    row: dict[str, object] = dict.fromkeys(
        ("video", "utc", "lat", "lon", "abs", "rel", "home", "f35", "f35_raw", "count", "gpry")
    )
    c = _COUNT.search(block)
    if c:
        row["count"] = float(c.group(1))
    g = _GPRY.search(block)
    if g:
        row["gpry"] = (float(g.group(1)), float(g.group(2)), float(g.group(3)))
    m = _RANGE.search(block)
    if m:
        h, mi, s, ms = m.groups()
        row["video"] = int(h) * 3600 + int(mi) * 60 + int(s) + int(ms.ljust(3, "0")) / 1000
    m = _DATE.search(block)
    if m:
        y, mo, d, h, mi, s, ms, us = m.groups()
        when = datetime(int(y), int(mo), int(d), int(h), int(mi), int(s), tzinfo=UTC)
        frac = (int(ms.ljust(3, "0")) / 1e3 if ms else 0.0) + (int(us) / 1e6 if us else 0.0)
        row["utc"] = when.timestamp() + frac
    fields = {
        k.lower(): (v, raw) for k, v, raw in ((k, float(v), v) for k, v in _FIELD.findall(block))
    }
    lat = next((fields[k][0] for k in _LAT_KEYS if k in fields), None)
    lon = next((fields[k][0] for k in _LON_KEYS if k in fields), None)
    if lat is not None and lon is not None:
        row["lat"], row["lon"] = lat, lon
        for key in ("altitude", "abs_alt"):
            if key in fields:
                row["abs"] = fields[key][0]
        if "rel_alt" in fields:
            row["rel"] = fields["rel_alt"][0]
    else:
        g = _GPS.search(block)
        if g:
            a, b = float(g.group(1)), float(g.group(2))
            lat_first = g.group(4) == "M" and abs(a) <= 90
            row["lat"], row["lon"] = (a, b) if lat_first else (b, a)
            if g.group(3) is not None and g.group(4) == "M":
                row["abs"] = float(g.group(3))
    r = _REL.search(block)
    if r:
        row["rel"] = float(r.group(1))
    h = _HOME.search(block)
    if h:
        row["home"] = (float(h.group(2)), float(h.group(1)))
    if "focal_len" in fields:
        value, raw = fields["focal_len"]
        # Tenths of a mm as an integer (240 = 24.0 mm), mm with a decimal point or exponent.
        row["f35"] = value if any(c in raw for c in ".eEnN") else value / 10.0
        row["f35_raw"] = raw
    return row

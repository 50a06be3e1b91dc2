"""Tests of the DJI SRT reader (uavcine.sources.srt) on every sample of
tests/data/flightlogs/dji-srt (SOURCES.md there), including the broken ones."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uavcine.sources.detect import detect_format, read_flight
from uavcine.sources.flight import FlightError, FlightWarning
from uavcine.sources.srt import DJI_CAMERAS, dji_camera, read_srt

SRT = Path(__file__).parent / "data" / "flightlogs" / "dji-srt"

# file: (blocks kept, first lat, first lon, first altitude, altitude reference, UTC of block 1 or
# None, has focal length)
GOOD = {
    "air2s.srt": (17, 41.424724, 2.234156, 117.0, "amsl", 1659879640.774808, True),
    "mavic_air2.srt": (25, 41.420684, 2.162162, 27.3, "amsl", 1651417318.531716, True),
    "matrice_300.srt": (381, 36.6146, -6.1120, 0.3, "takeoff", 1655827577.0, False),
    "mavic_2_style.SRT": (463, -20.2533, 149.0251, 0.0, "none", 1501942311.393525, False),
    "mavic_mini.SRT": (117, 48.0771, -121.7458, 200.70, "takeoff", None, False),
    "mavic_pro.SRT": (468, -20.2533, 149.0251, 1.9, "takeoff", 1501942311.0, False),
    "mavic_pro_buggy.SRT": (530, 42.4668, -1.2218, 0.0, "takeoff", 1534665636.0, False),
    "mix_p4rtk_mavic2pro.srt": (12, -34.650200, -59.409424, 17.39, "takeoff", None, True),
    "old_format.SRT": (468, -20.2533, 149.0251, 1.9, "takeoff", 1501942311.0, False),
    "p4_rtk.SRT": (55, -34.237922, -58.851745, 85.80, "takeoff", None, False),
    "p4p_sample.SRT": (5, 47.4692, 8.2090, 45.60, "takeoff", None, False),
}


#: Samples joined from two camera models with two altitude references: read with a warning.
MIXED_MODELS = ("mix_p4rtk_mavic2pro.srt",)


@pytest.mark.parametrize("name", sorted(GOOD))
def test_every_good_sample(name: str) -> None:
    n, lat, lon, alt, ref, utc, focal = GOOD[name]
    if name in MIXED_MODELS:  # its second model's blocks have no height above take-off
        with pytest.warns(FlightWarning, match="no height above take-off"):
            log = read_flight(SRT / name)
    else:
        log = read_flight(SRT / name)
    assert detect_format(SRT / name) == "srt" and log.format == "DJI SRT"
    v = log.vehicle
    assert len(v) == n
    assert v.lat_deg[0] == pytest.approx(lat) and v.lon_deg[0] == pytest.approx(lon)
    assert v.alt_m[0] == pytest.approx(alt) and v.alt_ref == ref
    assert (np.diff(v.time_s) > 0).all()
    if utc is not None and name != "mix_p4rtk_mavic2pro.srt":
        assert log.utc_offset_s is not None
        assert v.time_s[0] + log.utc_offset_s == pytest.approx(utc, abs=0.002)
    assert (log.focal_m is not None) == focal


def test_focal_length_is_35mm_equivalent_over_the_crop_factor() -> None:
    log = read_srt(SRT / "air2s.srt", camera="air2s")
    assert log.focal_m is not None
    # focal_len 240 = 24.0 mm equivalent; the Air 2S's 1in sensor has crop factor 2.7.
    np.testing.assert_allclose(log.focal_m.values[0, 0], 24.0e-3 / 2.7)
    given = read_srt(SRT / "air2s.srt", crop_factor=5.4)
    np.testing.assert_allclose(given.focal_m.values[0, 0], 24.0e-3 / 5.4)  # type: ignore[union-attr]
    default = read_srt(SRT / "mavic_air2.srt")
    assert any("default camera" in note for note in default.notes)
    cam = DJI_CAMERAS["mavic_air2"].camera()
    assert cam.height_px == 1080 and cam.focal_min == pytest.approx(24e-3 / 5.4)
    with pytest.raises(ValueError, match="unknown DJI camera 'phantom9'"):
        dji_camera("phantom9")


def test_bracket_spelling_variants_agree(tmp_path: Path) -> None:
    text = (SRT / "air2s.srt").read_text()
    variant = text.replace("[latitude: ", "[latitude : ").replace("[longitude: ", "[longtitude : ")
    path = tmp_path / "variant.SRT"
    path.write_text(variant)
    a, b = read_srt(SRT / "air2s.srt"), read_srt(path)
    np.testing.assert_array_equal(a.vehicle.lat_deg, b.vehicle.lat_deg)
    np.testing.assert_array_equal(a.vehicle.lon_deg, b.vehicle.lon_deg)


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("broken_empty.SRT", "empty file"),
        ("broken_empty2.SRT", "no GPS position in any of its 1 subtitle blocks"),
        ("broken_incomplete.SRT", r"cut short: its last block \(20\) is incomplete"),
        ("broken_incomplete2.SRT", r"cut short: its last block \(6\) is incomplete"),
        ("mavic_air.SRT", "no GPS position in any of its 2 subtitle blocks"),
    ],
)
def test_broken_samples(name: str, match: str) -> None:
    with pytest.raises(FlightError, match=match) as exc:
        read_flight(SRT / name)
    assert str(exc.value).startswith(str(SRT / name)) and "\n" not in str(exc.value)


def test_not_text(tmp_path: Path) -> None:
    path = tmp_path / "video.SRT"
    path.write_bytes(b"\xff\xfe\x00garbage" * 10)
    with pytest.raises(FlightError, match="not a DJI SRT text file"):
        read_flight(path)

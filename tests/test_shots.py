"""Shot types by coverage, and Eq (14) against the exact sphere silhouette."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from reference import SETTINGS, camera_coordinates
from uavcine import SHOT_TYPES, ZENMUSE_Z30, Camera, ShotType
from uavcine.model.shots import (
    coverage_for_focal_length,
    focal_length_for_coverage,
    shot_indices_for_coverage,
    shot_type_for_coverage,
)

H, SY = ZENMUSE_Z30.height_px, ZENMUSE_Z30.pixel_height


@pytest.mark.parametrize(
    ("coverage", "shot"),
    [
        (0.01, ShotType.ELS),
        (0.0499, ShotType.ELS),
        (0.05, ShotType.VLS),  # shared boundaries belong to the tighter shot
        (0.1999, ShotType.VLS),
        (0.2, ShotType.LS),
        (0.3999, ShotType.LS),
        (0.4, ShotType.MS),
        (0.6, ShotType.MCU),
        (0.7499, ShotType.MCU),
        (0.75, ShotType.CU),
        (1.0, ShotType.CU),
        (1.7, ShotType.CU),
    ],
)
def test_shot_boundaries(coverage, shot):
    # Section 4: ELS < 5 %, VLS [5, 20], LS [20, 40], MS [40, 60], MCU [60, 75], CU > 75 %
    assert shot_type_for_coverage(coverage) is shot
    assert SHOT_TYPES[int(shot_indices_for_coverage(coverage))] is shot


def test_shot_table_is_ordered_and_self_consistent():
    assert [s.value for s in SHOT_TYPES] == ["ELS", "VLS", "LS", "MS", "MCU", "CU"]
    for i, s in enumerate(SHOT_TYPES):
        assert s.rank == i
        assert s.coverage_min <= s.coverage < s.coverage_max
        assert shot_type_for_coverage(s.coverage) is s
        if i:
            assert SHOT_TYPES[i - 1].coverage_max == s.coverage_min
    assert (ShotType.LS.coverage, ShotType.MCU.coverage, ShotType.CU.coverage) == (
        0.30,
        0.675,
        0.85,
    )


def test_shot_indices_are_vectorised():
    c = np.array([[0.01, 0.05, 0.3], [0.5, 0.7, 0.9]])
    assert_array_equal(shot_indices_for_coverage(c), [[0, 1, 2], [3, 4, 5]])
    assert shot_indices_for_coverage(c).dtype == np.int8


def test_shot_type_parse():
    assert ShotType.parse("mcu") is ShotType.MCU
    with pytest.raises(ValueError, match="unknown shot type 'XCU'"):
        ShotType.parse("XCU")


def test_eq14_by_hand():
    # f_s = c_s H s_y z / (2 R_t): CU (0.85) of a 1 m sphere at 30 m on the Z30 = 39.93 mm
    f = focal_length_for_coverage(0.85, 30.0, 1.0)
    assert float(f) == pytest.approx(0.85 * 1080 * 2.9e-6 * 30 / 2, rel=1e-14)
    assert float(f) == pytest.approx(0.039933, abs=1e-6)


@SETTINGS
@given(
    c=st.floats(0.001, 1.5),
    z=st.floats(1.01, 500.0),
    r=st.floats(0.1, 1.0),
    exact=st.booleans(),
)
def test_coverage_focal_round_trip(c, z, r, exact):
    f = focal_length_for_coverage(c, z, r, exact=exact)
    assert float(coverage_for_focal_length(f, z, r, exact=exact)) == pytest.approx(c, rel=1e-12)
    assert float(f) > 0


@SETTINGS
@given(f=st.floats(1e-3, 0.2), z=st.floats(1.5, 300.0), r=st.floats(0.2, 1.0))
def test_exact_coverage_is_the_projected_silhouette(f, z, r):
    # Independent: the camera at [0, 0, z] looking down (Eq 13); the silhouette's edge is the
    # tangent point [R cos a, 0, R sin a] with sin a = R / z. Its image radius, by projection:
    a = math.asin(r / z)
    tangent = [r * math.cos(a), 0.0, r * math.sin(a)]
    u, v, depth = camera_coordinates([0.0, 0.0, z], tangent)
    radius_on_sensor = f * math.hypot(u, v) / depth
    expected = 2 * radius_on_sensor / (H * SY)  # Eq (10)
    got = float(coverage_for_focal_length(f, z, r, exact=True))
    assert got == pytest.approx(expected, rel=1e-9)
    # Eq (14) projects [R, 0, 0] at the centre's depth instead: a smaller image
    u14, _, depth14 = camera_coordinates([0.0, 0.0, z], [r, 0.0, 0.0])
    eq14 = float(coverage_for_focal_length(f, z, r))
    assert eq14 == pytest.approx(2 * f * abs(u14) / depth14 / (H * SY), rel=1e-9)
    assert eq14 < got


@pytest.mark.parametrize(
    ("z", "percent"),
    [(3.0, 6.1), (10.0, 0.50), (30.0, 0.056)],  # model-notes: z / sqrt(z^2 - R^2) - 1, R = 1 m
)
def test_eq14_overestimate(z, percent):
    eq14 = float(focal_length_for_coverage(0.5, z, 1.0))
    exact = float(focal_length_for_coverage(0.5, z, 1.0, exact=True))
    assert eq14 / exact == pytest.approx(z / math.sqrt(z * z - 1.0), rel=1e-14)
    digits = -math.floor(math.log10(percent)) + 1  # the quoted significant figures
    assert round((eq14 / exact - 1) * 100, digits) == pytest.approx(percent)


def test_focal_length_is_vectorised_and_uses_the_camera():
    cam = Camera(1280, 720, 3e-6, 3e-6, 0.005, 0.05)
    z = np.array([[10.0], [20.0]])
    cov = np.array([0.3, 0.5, 0.85])
    f = focal_length_for_coverage(cov, z, 0.5, camera=cam)
    assert f.shape == (2, 3)
    assert_allclose(f, cov * 720 * 3e-6 * z / (2 * 0.5), rtol=1e-14)
    fe = focal_length_for_coverage(cov, z, np.array([0.5, 0.6, 0.7]), exact=True, camera=cam)
    assert fe.shape == (2, 3)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: shot_type_for_coverage(0.0), "'coverage' must be > 0"),
        (lambda: shot_type_for_coverage(-0.2), "'coverage' must be > 0"),
        (lambda: shot_type_for_coverage(np.nan), "'coverage' must be finite"),
        (lambda: shot_type_for_coverage(np.inf), "'coverage' must be finite"),
        (lambda: shot_type_for_coverage([0.3, 0.4]), "'coverage' must be a scalar"),
        (lambda: shot_indices_for_coverage([0.3, 0.0]), "'coverage' must be > 0"),
        (lambda: focal_length_for_coverage(0.0, 30.0, 1.0), "'coverage' must be > 0"),
        (lambda: focal_length_for_coverage(0.3, -30.0, 1.0), "'distance' must be > 0"),
        (lambda: focal_length_for_coverage(0.3, np.nan, 1.0), "'distance' must be finite"),
        (lambda: focal_length_for_coverage(0.3, 30.0, 0.0), "'target_radius' must be > 0"),
        (lambda: focal_length_for_coverage(0.3, 1.0, 1.0, exact=True), "'distance' must exceed"),
        (lambda: focal_length_for_coverage(0.3, [5, 0.5], 1.0, exact=True), r"exceed.*: 0\.5$"),
        (
            lambda: focal_length_for_coverage(0.3, [5.0, 0.5], np.ones((2, 2)), exact=True),
            "'distance' must exceed",
        ),
        (lambda: coverage_for_focal_length(-0.01, 30.0, 1.0), "'focal_length' must be > 0"),
        (lambda: coverage_for_focal_length(0.01, 0.9, 1.0, exact=True), "'distance' must exceed"),
    ],
)
def test_bad_input_names_the_argument(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"width_px": 0}, "'width_px' must be a positive integer"),
        ({"height_px": 1080.0}, "'height_px' must be a positive integer"),
        ({"pixel_width": -1e-6}, "'pixel_width'"),
        ({"pixel_height": np.nan}, "'pixel_height'"),
        ({"focal_min": 0.2}, "'focal_min' must be <= 'focal_max'"),
        ({"focal_max": np.inf}, "'focal_max'"),
    ],
)
def test_camera_validation(kwargs, match):
    good = {
        "width_px": 1920,
        "height_px": 1080,
        "pixel_width": 2.9e-6,
        "pixel_height": 2.9e-6,
        "focal_min": 4.3e-3,
        "focal_max": 0.129,
    }
    with pytest.raises(ValueError, match=match):
        Camera(**{**good, **kwargs})


def test_zenmuse_defaults():
    # DJI Zenmuse Z30 published figures (camera.py): 1920x1080, f = 4.3-129 mm; 2.9 um pixels.
    assert ZENMUSE_Z30.image_size_px == (1920, 1080)
    assert ZENMUSE_Z30.pixel_size == (2.9e-6, 2.9e-6)
    assert (ZENMUSE_Z30.focal_min, ZENMUSE_Z30.focal_max) == (4.3e-3, 129e-3)

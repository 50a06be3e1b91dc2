"""Eq (1), the closed forms and the printed forms against an independent brute-force projection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from reference import (
    SETTINGS,
    condition_number,
    deviations,
    fmax_brute_force,
    fmax_brute_force_np,
    frame_rates,
    offset_px,
    pixel_sizes,
    positions,
    search_radii,
)
from uavcine import max_focal_length
from uavcine.model import constraints as c

SX, SY = 2.9e-6, 4.1e-6  # deliberately non-square pixels [m]
PX = (SX, SY)
RTOL = 1e-9
# f_max is a ratio of two small differences when q is nearly radial or the deviated target nearly
# on the image plane; below this condition number float64 Eq (1) must agree to RTOL.
MAX_CONDITION = 1e5


def _assert_matches(got: float, expected: float) -> None:
    if expected == 0.0 or math.isinf(expected):
        assert got == expected
    else:
        assert got == pytest.approx(expected, rel=RTOL)


# --- Eq (1) against the brute force --------------------------------------------------------------


@SETTINGS
@given(
    x=positions(),
    q=deviations(),
    fps=frame_rates,
    r_max=search_radii,
    sx=pixel_sizes,
    sy=pixel_sizes,
)
def test_eq1_equals_brute_force(x, q, fps, r_max, sx, sy):
    expected = fmax_brute_force(x, q, fps, r_max, sx, sy)
    got = float(max_focal_length(x, q, fps=fps, r_max=r_max, pixel_size=(sx, sy)))
    if not q.any():
        assert got == expected == math.inf
        return
    assume(condition_number(x, q, fps) < MAX_CONDITION)
    _assert_matches(got, expected)


@SETTINGS
@given(
    x=positions(),
    q=deviations(),
    fps=frame_rates,
    r_max=search_radii,
    sx=pixel_sizes,
    sy=pixel_sizes,
)
def test_eq1_puts_the_target_on_the_search_circle(x, q, fps, r_max, sx, sy):
    # The defining property, checked by projection: at f = f_max the image offset is R_max.
    f = float(max_focal_length(x, q, fps=fps, r_max=r_max, pixel_size=(sx, sy)))
    assume(0 < f < math.inf and condition_number(x, q, fps) < MAX_CONDITION)
    assert offset_px(x, q, f, fps, sx, sy) == pytest.approx(r_max, rel=RTOL)
    assert offset_px(x, q, 0.999 * f, fps, sx, sy) < r_max < offset_px(x, q, 1.001 * f, fps, sx, sy)


def test_eq1_docstring_example_by_hand():
    # 30 m behind, 1 m/s sideways at 30 fps: the target moves 1/30 m, f = 100 px 2.9 um 30 / (1/30)
    f = max_focal_length([-30.0, 0, 0], [0, 1.0, 0], fps=30, r_max=100, pixel_size=2.9e-6)
    assert float(f) == pytest.approx(100 * 2.9e-6 * 30 * 30, rel=1e-12)


def test_eq1_batch_across_chunks_matches_brute_force():
    # More rows than one kernel block (16384), with special rows on both sides of block edges.
    rng = np.random.default_rng(20240601)
    n = 3 * c._CHUNK + 123
    direction = rng.normal(size=(n, 3))
    x = direction / np.linalg.norm(direction, axis=1, keepdims=True) * rng.uniform(2, 200, (n, 1))
    q = rng.uniform(-20, 20, (n, 3))
    r_max = rng.uniform(5, 1000, n)
    edges = np.array([0, c._CHUNK - 1, c._CHUNK, 2 * c._CHUNK + 1, n - 1])
    x[edges[:3]] = [[0, 0, 50.0], [0, 0, -20.0], [0, 0, 5.0]]  # straight above / below
    q[edges[3]] = 0.0  # no deviation
    x[edges[4]], q[edges[4]] = [-2.0, 0, 0], [-500.0, 3.0, 0]  # passes behind the camera
    got = max_focal_length(x, q, fps=30, r_max=r_max, pixel_size=PX)
    expected = fmax_brute_force_np(x, q, 30, r_max, SX, SY)
    assert got.shape == (n,)
    assert_array_equal(got == 0, expected == 0)
    assert_array_equal(np.isinf(got), np.isinf(expected))
    ok = np.isfinite(expected) & (expected > 0)
    assert_allclose(got[ok], expected[ok], rtol=1e-8)
    assert got[edges[3]] == np.inf and got[edges[4]] == 0.0
    for i in edges[:3]:
        assert got[i] == pytest.approx(fmax_brute_force(x[i], q[i], 30, r_max[i], SX, SY), rel=RTOL)
    # a scalar R_max takes another path through the kernel (a folded constant)
    scalar = max_focal_length(x, q, fps=30, r_max=250.0, pixel_size=PX)
    assert_array_equal(scalar == 0, got == 0)
    assert_allclose(scalar[ok], expected[ok] * 250.0 / r_max[ok], rtol=1e-8)
    square = max_focal_length(x, q, fps=30, r_max=250.0, pixel_size=SX)  # rho = 1: one op fewer
    assert_allclose(square[ok], fmax_brute_force_np(x, q, 30, 250.0, SX, SX)[ok], rtol=1e-8)


def test_bad_rows_deep_in_a_batch_are_reported_precisely():
    # The kernel detects non-finite input and x = 0 block by block; the message still names the
    # argument and the first offending element, wherever it is.
    kw = {"fps": 30.0, "r_max": 100.0, "pixel_size": PX}
    n = 3 * c._CHUNK
    x = np.tile([-30.0, 5.0, 10.0], (n, 1))
    q = np.tile([0.2, 1.0, -0.1], (n, 1))
    bad_x = x.copy()
    bad_x[2 * c._CHUNK + 5, 1] = np.nan
    with pytest.raises(
        ValueError, match=rf"'x' must be finite: nan at index \({2 * c._CHUNK + 5}, 1\)"
    ):
        max_focal_length(bad_x, q, **kw)
    bad_q = q.copy()
    bad_q[c._CHUNK + 7, 2] = -np.inf
    with pytest.raises(
        ValueError, match=rf"'q' must be finite: -inf at index \({c._CHUNK + 7}, 2\)"
    ):
        max_focal_length(x, bad_q, **kw)
    zero = x.copy()
    zero[n - 1] = 0.0
    with pytest.raises(ValueError, match="'x' must be non-zero"):
        max_focal_length(zero, q, **kw)
    for v in (np.inf, -np.inf, np.nan):  # each component, with q's that hide it from q.x
        for j in range(3):
            bad = np.array([[-30.0, 5.0, 10.0], [0.0, 0.0, 20.0]])
            bad[1, j] = v
            with pytest.raises(ValueError, match=r"'x' must be finite: .* at index \(1, "):
                max_focal_length(bad, np.zeros(3), **kw)
            qq = np.zeros((2, 3))
            qq[0, j] = v
            with pytest.raises(ValueError, match=r"'q' must be finite: .* at index \(0, "):
                max_focal_length([[0.0, 0.0, 20.0], [1.0, 0, 0]], qq, **kw)


# --- monotonicity -------------------------------------------------------------------------------


@SETTINGS
@given(x=positions(), q=deviations(), fps=frame_rates, s=st.floats(1.01, 10.0))
def test_fmax_grows_linearly_with_distance(x, q, fps, s):
    # Along a fixed direction u, f_max = R_max (|x| - u.q/F) / spread with a spread independent of
    # |x| (reference.py): affine in the distance, increasing, and 0 while the depth is <= 0.
    assume(not q.any() or condition_number(x, q, fps) < MAX_CONDITION)
    kw = {"fps": fps, "r_max": 300.0, "pixel_size": PX}
    f1, f2, fs = (float(max_focal_length(k * x, q, **kw)) for k in (1.0, 2.0, s))
    assert fs >= f1
    assume(0 < f1 < math.inf)
    assert fs > f1
    assert fs - f1 == pytest.approx((s - 1.0) * (f2 - f1), rel=1e-7)


@SETTINGS
@given(x=positions(), q=deviations(), fps=frame_rates, k=st.floats(0.01, 100.0))
def test_fmax_is_linear_in_r_max(x, q, fps, k):
    kw = {"fps": fps, "pixel_size": PX}
    f = max_focal_length(x, q, r_max=50.0, **kw)
    assert_allclose(max_focal_length(x, q, r_max=50.0 * k, **kw), f * k, rtol=1e-12)


@SETTINGS
@given(x=positions(), q=deviations(), fps=frame_rates, s=st.floats(1.01, 10.0))
def test_fmax_shrinks_as_the_deviation_grows(x, q, fps, s):
    assume(not q.any() or condition_number(x, q, fps) < MAX_CONDITION)
    assume(not q.any() or condition_number(x, s * q, fps) < MAX_CONDITION)
    kw = {"fps": fps, "r_max": 300.0, "pixel_size": PX}
    f1 = float(max_focal_length(x, q, **kw))
    fs = float(max_focal_length(x, s * q, **kw))
    assert fs <= f1
    assume(0 < f1 < math.inf)
    if fps * (x @ x) - s * (q @ x) > 0:  # the deviated target stays in front of the camera
        assert 0 < fs < f1
    else:
        assert fs == 0.0


# --- edges: one policy (+inf no image motion, 0 behind the camera, error on the target) ---------


def test_no_deviation_is_unbounded():
    x = np.array([[3.0, -4, 12], [0, 0, 30], [0, 0, -7], [-30, 0, 0]])
    assert_array_equal(max_focal_length(x, np.zeros(3), fps=30, r_max=100, pixel_size=PX), np.inf)


@pytest.mark.parametrize("x", [[3.0, -4, 12], [0, 0, 30], [-30, 0, 0], [7, 7, -1]])
@pytest.mark.parametrize("scale", [0.5, -0.25, 4.0, -8.0])  # powers of 2: q = scale x exactly
def test_deviation_along_the_line_of_sight_is_unbounded(x, scale):
    # The target slides along the optical axis and stays at the image centre (while in front).
    q = scale * np.asarray(x)
    f = float(max_focal_length(x, q, fps=30, r_max=100, pixel_size=PX))
    assert f == (np.inf if 30 - scale > 0 else 0.0)


def test_nearly_radial_deviation_gives_a_huge_finite_bound():
    f = float(max_focal_length([-30.0, 0, 0], [1.0, 1e-9, 0], fps=30, r_max=100, pixel_size=PX))
    assert f == pytest.approx(fmax_brute_force([-30.0, 0, 0], [1.0, 1e-9, 0], 30, 100, SX, SY))
    assert f > 1e6


def test_target_passing_behind_the_camera_is_infeasible():
    # 2 m behind the target; the target jumps 10 m back in one frame: behind the camera.
    x, q = [-2.0, 0.0, 0.5], [-100.0, 5.0, 0.0]
    assert fmax_brute_force(x, q, 10, 100, SX, SY) == 0.0
    assert float(max_focal_length(x, q, fps=10, r_max=100, pixel_size=PX)) == 0.0
    # Exactly on the camera's image plane (depth 0): also 0, not the printed |.| value.
    assert (
        float(max_focal_length([-2.0, 0, 0], [-20.0, 3.0, 0], fps=10, r_max=100, pixel_size=PX))
        == 0
    )


@pytest.mark.parametrize("x", [[0.0, 0, 0], [[1.0, 2, 3], [0, 0, 0]]])
def test_camera_on_the_target_is_an_error(x):
    with pytest.raises(ValueError, match="'x' must be non-zero"):
        max_focal_length(x, [1.0, 0, 0], fps=30, r_max=100, pixel_size=PX)


@SETTINGS
@given(h=st.floats(2, 200), q=deviations(), fps=frame_rates, sx=pixel_sizes, sy=pixel_sizes)
def test_straight_above_is_the_vts_form_and_the_plus_j_limit(h, q, fps, sx, sy):
    kw = {"fps": fps, "r_max": 200.0, "pixel_size": (sx, sy)}
    for sign in (1.0, -1.0):  # above and below the target
        x = np.array([0.0, 0.0, sign * h])
        f = float(max_focal_length(x, q, **kw))
        assert f == pytest.approx(float(c.fmax_vts(sign * h, q, **kw)), rel=1e-12)
        _assert_matches(f, fmax_brute_force(x, q, fps, 200.0, sx, sy))
        if condition_number(x, q, fps) < 1e3:  # q not (nearly) vertical
            from_j = float(max_focal_length(x + np.array([0.0, 1e-10 * h, 0.0]), q, **kw))
            assert f == pytest.approx(from_j, rel=1e-5)


def test_straight_above_is_not_the_plus_i_limit():
    # With s_x != s_y the limit depends on the approach: +j gives image x along i (Eq 13), +i not.
    kw = {"fps": 30, "r_max": 200.0, "pixel_size": PX}
    q = [2.0, 0.0, 0.0]
    above = float(max_focal_length([0, 0, 20.0], q, **kw))
    from_j = float(max_focal_length([0, 1e-7, 20.0], q, **kw))
    from_i = float(max_focal_length([1e-7, 0, 20.0], q, **kw))
    assert above == pytest.approx(from_j, rel=1e-6)
    assert from_i == pytest.approx(above * SY / SX, rel=1e-6)  # q along image y instead of x
    assert from_i != pytest.approx(above, rel=0.1)


def test_vectorised_shapes_and_broadcasting():
    rng = np.random.default_rng(7)
    x = rng.uniform(5, 50, (4, 5, 3))
    q = rng.uniform(-2, 2, (5, 3))
    r_max = rng.uniform(50, 500, (4, 1))
    f = max_focal_length(x, q, fps=25, r_max=r_max, pixel_size=PX)
    assert f.shape == (4, 5)
    for i in range(4):
        for j in range(5):
            single = max_focal_length(x[i, j], q[j], fps=25, r_max=r_max[i, 0], pixel_size=PX)
            assert single.shape == ()
            assert f[i, j] == pytest.approx(float(single), rel=1e-14)
    # r_max alone may add leading axes
    assert max_focal_length(x[0, 0], q[0], fps=25, r_max=np.ones((2, 3)), pixel_size=PX).shape == (
        2,
        3,
    )
    assert max_focal_length(np.empty((0, 3)), q[0], fps=25, r_max=1.0, pixel_size=PX).shape == (0,)


def test_scalar_pixel_size_means_square_pixels():
    args = ([3.0, -4, 12], [0.3, 1.0, -0.2])
    a = max_focal_length(*args, fps=30, r_max=100, pixel_size=3e-6)
    b = max_focal_length(*args, fps=30, r_max=100, pixel_size=(3e-6, 3e-6))
    assert float(a) == float(b)


# --- closed forms against Eq (1) at their positions (the motions' trajectories: test_motions.py) --


@SETTINGS
@given(
    x=positions(),
    q=deviations(),
    fps=frame_rates,
    r_max=search_radii,
    sx=pixel_sizes,
    sy=pixel_sizes,
)
def test_closed_forms_equal_eq1_at_their_positions(x, q, fps, r_max, sx, sy):
    # Each closed form at a position of its motion type (rotated about k from a random x).
    kw = {"fps": fps, "r_max": r_max, "pixel_size": (sx, sy)}
    x1, x2, x3 = x
    d = float(np.hypot(x1, x2))
    lateral = d if x2 >= 0 else -d
    along = d if x1 >= 0 else -d
    cases = [(c.fmax_vts(x3, q, **kw), [0.0, 0.0, x3])] if d == 0 else []
    if d > 0:
        cases += [
            (c.fmax_lts(lateral, x3, q, **kw), [0.0, lateral, x3]),
            (c.fmax_flyover(along, x3, q, **kw), [along, 0.0, x3]),
            (c.fmax_chase(along, x3, q, **kw), [along, 0.0, x3]),
            (c.fmax_orbit(d, np.arctan2(x2, x1), x3, q, **kw), x),
        ]
    if x2 != 0:
        cases.append((c.fmax_flyby(x1, x2, x3, q, **kw), x))
    if x3 != 0:  # passing over the target
        cases.append((c.fmax_flyover(0.0, x3, q, **kw), [0.0, 0.0, x3]))
    for closed, at in cases:
        at = np.asarray(at, dtype=float)
        if q.any() and condition_number(at, q, fps) >= MAX_CONDITION:
            continue
        _assert_matches(float(closed), float(max_focal_length(at, q, **kw)))
        _assert_matches(float(closed), fmax_brute_force(at, q, fps, r_max, sx, sy))


# --- printed forms (Eqs 2-5): exact when q3 = 0, not otherwise ----------------------------------


@SETTINGS
@given(h=st.floats(2, 200), q=deviations(), fps=frame_rates, sx=pixel_sizes, sy=pixel_sizes)
def test_printed_vts_is_exact_without_vertical_deviation(h, q, fps, sx, sy):
    q = np.array([q[0], q[1], 0.0])
    kw = {"fps": fps, "r_max": 100.0, "pixel_size": (sx, sy)}
    assert_allclose(c.fmax_vts_printed(h, q, **kw), c.fmax_vts(h, q, **kw), rtol=1e-12)


def test_printed_vts_differs_with_vertical_deviation():
    # h = 20 m, q = [2, -1, 1.5] m/s, F = 30 (model-notes): exact numerator F x3 - q3 = 598.5,
    # Eq (2) prints F x3 = 600, and the brute-force projection sides with the exact form.
    kw = {"fps": 30, "r_max": 100.0, "pixel_size": PX}
    q = [2.0, -1.0, 1.5]
    exact = float(c.fmax_vts(20.0, q, **kw))
    printed = float(c.fmax_vts_printed(20.0, q, **kw))
    assert printed / exact == pytest.approx(600 / 598.5, rel=1e-12)
    assert exact == pytest.approx(fmax_brute_force([0, 0, 20.0], q, 30, 100, SX, SY), rel=RTOL)
    assert exact == pytest.approx(
        100 * SX * SY * (30 * 20 - 1.5) / math.sqrt(SX**2 * 1.0 + SY**2 * 4.0), rel=1e-12
    )


@SETTINGS
@given(x=positions(), q=deviations(), fps=frame_rates, sx=pixel_sizes, sy=pixel_sizes)
def test_printed_flyby_and_flyover_are_exact_without_vertical_deviation(x, q, fps, sx, sy):
    q = np.array([q[0], q[1], 0.0])
    x1, x2, x3 = x
    assume(np.hypot(x1, x2) > 0 and condition_number(x, q, fps) < MAX_CONDITION)
    kw = {"fps": fps, "r_max": 100.0, "pixel_size": (sx, sy)}
    exact = float(max_focal_length(x, q, **kw))
    assume(exact > 0)  # the printed |.| is positive behind the camera, where exact gives 0
    assert float(c.fmax_flyby_printed(x1, x2, x3, q, **kw)) == pytest.approx(exact, rel=RTOL)
    d = np.hypot(x1, x2)
    over = float(max_focal_length([d, 0, x3], q, **kw))
    assume(0 < over < math.inf)
    assert float(c.fmax_flyover_printed(d, x3, q, **kw)) == pytest.approx(over, rel=RTOL)


def test_printed_flyby_differs_with_vertical_deviation():
    kw = {"fps": 30, "r_max": 100.0, "pixel_size": PX}
    x, q = [-10.0, 5.0, 15.0], [1.0, -0.5, 2.0]
    exact = float(c.fmax_flyby(*x, q, **kw))
    printed = float(c.fmax_flyby_printed(*x, q, **kw))
    assert exact == pytest.approx(fmax_brute_force(x, q, 30, 100, SX, SY), rel=RTOL)
    assert abs(printed / exact - 1) > 0.02
    over_exact = float(c.fmax_flyover(-10.0, 15.0, q, **kw))
    over_printed = float(c.fmax_flyover_printed(-10.0, 15.0, q, **kw))
    assert over_exact == pytest.approx(fmax_brute_force([-10, 0, 15], q, 30, 100, SX, SY), rel=RTOL)
    assert abs(over_printed / over_exact - 1) > 0.02


def test_printed_forms_stay_positive_behind_the_camera():
    kw = {"fps": 10, "r_max": 100.0, "pixel_size": PX}
    x, q = [-2.0, 1.0, 0.5], [-100.0, 5.0, 0.0]
    assert float(c.fmax_flyby(*x, q, **kw)) == 0.0
    assert float(c.fmax_flyby_printed(*x, q, **kw)) > 0.0


@SETTINGS
@given(
    x1=st.floats(2, 200) | st.floats(-200, -2),
    x3=st.floats(-100, 100),
    q=deviations(),
    fps=frame_rates,
    sx=pixel_sizes,
    sy=pixel_sizes,
)
def test_printed_chase_is_exact_times_phi_over_x1(x1, x3, q, fps, sx, sy):
    # The printed form's denominator s_x^2 x3^2 q1^2 underflows (to a subnormal or 0) for
    # |x3| below ~1e-150 where the exact form's does not: the identity holds where both are
    # representable to full precision.
    assume(x3 == 0 or abs(x3) > 1e-100)
    q = np.array([q[0], q[1], 0.0])
    kw = {"fps": fps, "r_max": 100.0, "pixel_size": (sx, sy)}
    exact = float(c.fmax_chase(x1, x3, q, **kw))
    assume(0 < exact < math.inf)
    printed = float(c.fmax_chase_printed(x1, x3, q, **kw))
    assert printed / exact == pytest.approx(math.hypot(x1, x3) / x1, rel=1e-12)
    assert (printed < 0) == (x1 < 0)  # negative for a camera behind the target


# --- bad inputs ---------------------------------------------------------------------------------

GOOD = {"x": [-30.0, 0, 10], "q": [0, 1.0, 0], "fps": 30.0, "r_max": 100.0, "pixel_size": PX}


@pytest.mark.parametrize(
    ("name", "value", "match"),
    [
        ("x", [1.0, np.nan, 0], "'x' must be finite"),
        ("x", [np.inf, 0, 0], "'x' must be finite"),
        ("x", [1.0, 2.0], r"'x' must have shape \(\.\.\., 3\)"),
        ("x", 5.0, r"'x' must have shape"),
        ("x", "far", "'x' must be a numeric array"),
        ("q", [0, np.nan, 0], "'q' must be finite"),
        ("q", np.ones((2, 4)), "'q' must have shape"),
        ("q", np.ones((4, 3)), "do not broadcast"),
        ("fps", 0.0, "'fps' must be a finite number > 0"),
        ("fps", -30.0, "'fps'"),
        ("fps", np.nan, "'fps'"),
        ("fps", np.inf, "'fps'"),
        ("r_max", 0.0, "'r_max' must be > 0"),
        ("r_max", [100.0, -1.0], "'r_max' must be > 0"),
        ("r_max", np.nan, "'r_max' must be finite"),
        ("r_max", np.inf, "'r_max' must be finite"),
        ("r_max", np.ones(4), "do not broadcast"),
        ("pixel_size", -1e-6, "'pixel_size' must be > 0"),
        ("pixel_size", (1e-6, 0.0), "'pixel_size' must be > 0"),
        ("pixel_size", (1e-6, 2e-6, 3e-6), "'pixel_size' must be a float or a pair"),
        ("pixel_size", np.nan, "'pixel_size' must be finite"),
    ],
)
def test_max_focal_length_rejects_bad_input(name, value, match):
    kw = dict(GOOD)
    kw[name] = value
    if name == "q" and np.shape(value) == (4, 3):
        kw["x"] = np.ones((5, 3))
    if name == "r_max" and np.shape(value) == (4,):
        kw["x"] = np.ones((5, 3))
    x, q = kw.pop("x"), kw.pop("q")
    with pytest.raises(ValueError, match=match):
        max_focal_length(x, q, **kw)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda kw: c.fmax_vts(0.0, [1.0, 0, 0], **kw), "'x3' must be non-zero"),
        (lambda kw: c.fmax_vts(np.nan, [1.0, 0, 0], **kw), "'x3' must be finite"),
        (lambda kw: c.fmax_vts(10.0, [1.0, 0], **kw), "'q' must have shape"),
        (lambda kw: c.fmax_lts(0.0, 10.0, [1.0, 0, 0], **kw), "'x2' must be non-zero"),
        (lambda kw: c.fmax_lts(5.0, np.inf, [1.0, 0, 0], **kw), "'x3' must be finite"),
        (lambda kw: c.fmax_flyover(0.0, 0.0, [1.0, 0, 0], **kw), "'x1' and 'x3'"),
        (lambda kw: c.fmax_flyover(np.nan, 1.0, [1.0, 0, 0], **kw), "'x1' must be finite"),
        (lambda kw: c.fmax_chase(0.0, 10.0, [1.0, 0, 0], **kw), "'x1' must be non-zero"),
        (lambda kw: c.fmax_flyby(1.0, 0.0, 10.0, [1.0, 0, 0], **kw), "'x2' must be non-zero"),
        (lambda kw: c.fmax_orbit(0.0, 0.0, 10.0, [1.0, 0, 0], **kw), "'rho' must be > 0"),
        (lambda kw: c.fmax_orbit(5.0, np.nan, 10.0, [1.0, 0, 0], **kw), "'theta' must be finite"),
        (lambda kw: c.fmax_chase_printed(0.0, 10.0, [1.0, 0, 0], **kw), "'x1' must be non-zero"),
        (lambda kw: c.fmax_vts(10.0, [1.0, 0, 0], **{**kw, "fps": -1}), "'fps'"),
        (lambda kw: c.fmax_vts(10.0, [1.0, 0, 0], **{**kw, "r_max": 0}), "'r_max'"),
        (lambda kw: c.fmax_lts(5, 1, [1.0, 0, 0], **{**kw, "pixel_size": -1}), "'pixel_size'"),
    ],
)
def test_closed_forms_reject_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call({"fps": 30.0, "r_max": 100.0, "pixel_size": PX})

"""The paper's estimator (uavcine.estimation.readings) against an independent reference, and the
one decision (uavcine.model.feasibility.judge / tracker_limit) on floats and arrays alike."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavcine.estimation.readings import (
    causal_q,
    lookahead_q,
    paper_prediction,
    predict,
    velocity,
)
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import SimulationConfig, simulate_variants
from uavcine.model.constraints import max_focal_length
from uavcine.model.feasibility import judge, tracker_limit
from uavcine.model.geometry import tcs_from_wcs_rotation
from uavcine.model.motions import MotionType


def _fixes(seed: int, clips: int = 2, n: int = 40) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(n)[None, :, None] / 30.0
    true = 5.0 * t * np.array([1.0, 0.4, 0.0]) + np.sin(t) + rng.normal(0, 1, (clips, 1, 3))
    return true, true + rng.normal(0, 0.25, true.shape)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_q_readings_are_second_differences(seed: int) -> None:
    """With p^_{t+1} = 2 p~_t - p~_{t-1}: causal q_t = F (p~_t - 2 p~_{t-1} + p~_{t-2}) and
    lookahead q_t = F (p~_{t+1} - 2 p~_t + p~_{t-1}), F times numpy's second difference."""
    fps = 30.0
    true, measured = _fixes(seed)
    pred = paper_prediction(measured, fps)
    second = np.diff(measured, n=2, axis=1) * fps  # [k] = F (p_{k+2} - 2 p_{k+1} + p_k)
    np.testing.assert_allclose(pred.q("causal", measured, true, fps), second[:, :-1], atol=1e-9)
    np.testing.assert_allclose(pred.q("lookahead", measured, true, fps), second[:, 1:], atol=1e-9)
    oracle = (true[:, 3:] - 2 * measured[:, 2:-1] + measured[:, 1:-2]) * fps
    np.testing.assert_allclose(pred.q("oracle", measured, true, fps), oracle, atol=1e-9)
    np.testing.assert_allclose(pred.position, 2 * measured[:, 2:-1] - measured[:, 1:-2], atol=1e-12)
    with pytest.raises(ValueError, match="unknown q reading 'psychic'"):
        pred.q("psychic", measured, true, fps)


@settings(max_examples=50, deadline=None)
@given(
    p=st.lists(st.floats(-1e4, 1e4), min_size=4, max_size=4),
    fps=st.floats(1.0, 240.0),
)
def test_scalar_and_array_paths_agree_to_the_bit(p: list[float], fps: float) -> None:
    """The monitor's floats and the loop's arrays go through the same formulas."""
    a = np.array(p)
    v = velocity(a[1:], a[:-1], fps)
    for k in range(3):
        assert velocity(p[k + 1], p[k], fps) == v[k]
    assert predict(p[2], float(v[1]), fps) == predict(a[2:3], v[1:2], fps)[0]
    assert causal_q(float(v[2]), float(v[1])) == causal_q(v[2:], v[1:2])[0]
    assert lookahead_q(p[3], p[2], fps) == lookahead_q(a[3:], a[2:3], fps)[0]


def test_closed_loop_returns_the_q_it_judged_with() -> None:
    """ClosedLoopResult.q is the reading's q in the predicted TCS, and f_max is Eq (1) with it."""
    fps = 30.0
    true, measured = _fixes(5)
    config = SimulationConfig()
    motion = protocol_motion(MotionType.ORBIT, 40 / fps)
    out = simulate_variants(
        true, measured, np.zeros_like(true), motion, 0.85, config, [("causal", "geometric")]
    )
    res = out.base
    q_wcs = paper_prediction(measured, fps).q("causal", measured, true, fps)
    rot = tcs_from_wcs_rotation(res.heading)  # (C, M, 3, 3)
    np.testing.assert_allclose(res.q, np.einsum("cmij,cmj->cmi", rot, q_wcs), atol=1e-9)
    f = max_focal_length(
        res.x_plan, res.q, fps=fps, r_max=res.r_max_px, pixel_size=config.camera.pixel_size
    )
    np.testing.assert_allclose(res.f_max, f, rtol=1e-12)
    assert np.array_equal(res.predicted_failure, res.focal_length > res.f_max)


def test_judge_on_floats_and_arrays() -> None:
    f_s = np.array([0.01, 0.05, 0.2, 0.003])
    f_max = np.array([0.02, 0.04, 0.5, 0.01])
    tracker_ok, zoom_ok = judge(f_s, f_max, 0.0043, 0.129)
    assert tracker_ok.tolist() == [True, False, True, True]
    assert zoom_ok.tolist() == [True, True, False, False]
    for k in range(4):
        assert judge(float(f_s[k]), float(f_max[k]), 0.0043, 0.129) == (
            tracker_ok[k],
            zoom_ok[k],
        )


def test_tracker_limit_is_zero_where_the_roi_fills_the_frame() -> None:
    x = np.array([[-30.0, 0.0, 10.0]] * 3)
    q = np.array([[0.5, 1.0, 0.0]] * 3)
    r = np.array([243.0, 0.0, 486.0])
    f = tracker_limit(x, q, r, fps=30.0, pixel_size=2.9e-6)
    assert f[1] == 0.0
    assert f[2] == pytest.approx(2 * f[0], rel=1e-12)  # Eq (1) is linear in R_max
    assert f[0] == pytest.approx(
        float(max_focal_length(x[0], q[0], fps=30.0, r_max=243.0, pixel_size=2.9e-6)), rel=1e-12
    )

"""Two questions for a fixed lens and the "why" lane of a replay (issue 18, item 8).

``ok_<type>``: which shot type this lens gave; ``held_<type>``: which the tracker would have held
with a zoom; ``why_<type>``: tracker, frame border, lens range, zoom range, no data. Synthetic
replays: a subject walking away from a hovering drone (the distance sweeps the shot types), a fast
dodge (the tracker binds), a gimbal pitched off the subject (the frame border).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from test_replay_altitude import PITCH_DEG
from test_replay_gimbal_box import _timeline
from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.postflight.replay import ReplayOptions, judge_stretch
from uavcine.postflight.replay_why import REASONS, reason_counts
from uavcine.sources.srt import DJI_CAMERAS

MAVIC = DJI_CAMERAS["mavic_pro"].camera()


def _walk_away(camera: Camera) -> dict[str, np.ndarray]:
    """A subject walking 3 m/s away from a drone hovering 6 m up: 5 .. 95 m in 30 s."""
    t = np.arange(900) / 30.0
    p_s = np.column_stack([0 * t, 5.0 + 3.0 * t, 0 * t])
    p_d = np.zeros_like(p_s) + np.array([0.0, 0.0, 6.0])
    return judge_stretch(p_d, p_s, np.full(len(t), np.nan), ReplayOptions(camera=camera))


def test_a_narrow_lens_gives_one_shot_a_zoom_would_give_all() -> None:
    cols = _walk_away(MAVIC)
    for s in ("ELS", "MS", "CU"):
        ok, held, why = cols[f"ok_{s}"], cols[f"held_{s}"], cols[f"why_{s}"]
        assert ok.mean() < 0.6 and held.mean() > 0.95  # the lens picks, the tracker would hold
        assert (ok <= held).all()
        assert set(why[~ok]) <= {"lens range", "tracker", "frame border"}
        assert (why[ok] == "").all() and (why[held & ~ok] == "lens range").all()
    # At every distance some type is framed and most are not: the distance chose it.
    framed = np.column_stack([cols[f"ok_{s}"] for s in ("ELS", "VLS", "LS", "MS", "MCU", "CU")])
    assert (framed.sum(axis=1) <= 3).all()


def test_held_is_the_verdict_of_a_lens_that_reaches_every_f_s() -> None:
    # Independent: the same flight with a camera whose range spans every f_s; its ok_<type>
    # is the narrow camera's held_<type>.
    narrow = _walk_away(MAVIC)
    wide = _walk_away(dataclasses.replace(MAVIC, focal_min=1e-4, focal_max=10.0))
    for s in ("ELS", "LS", "CU"):
        np.testing.assert_array_equal(narrow[f"held_{s}"], wide[f"ok_{s}"])
        np.testing.assert_array_equal(wide[f"held_{s}"], wide[f"ok_{s}"])


def test_a_zoom_lens_says_zoom_range_and_a_dodge_says_tracker() -> None:
    cols = _walk_away(ZENMUSE_Z30)
    assert "zoom range" in set(cols["why_ELS"]) and "lens range" not in set(cols["why_ELS"])
    t = np.arange(240) / 30.0
    p = np.column_stack([2.0 * np.sin(9.0 * t), 6.0 * t, 0.2 * np.sin(0.7 * t)])
    dodge = judge_stretch(
        p + np.array([0.0, -25.0, 8.0]), p, np.full(len(p), np.nan), ReplayOptions(sigma=0.3)
    )
    lost = ~dodge["held_CU"]
    # Lost to the tracker's reach, or (the subject off-centre by the filter's lag at a close-up's
    # focal length) with the box at the frame border.
    assert lost.any() and "tracker" in set(dodge["why_CU"][lost])
    assert set(dodge["why_CU"][lost]) <= {"tracker", "frame border"}
    assert set(dodge["why_CU"]) <= set(REASONS)


def test_a_gimbal_off_the_subject_is_the_frame_border(tmp_path: Path) -> None:
    tl = _timeline(tmp_path, PITCH_DEG - 6.0)
    why = tl["why_CU"]
    assert np.mean(why == "frame border") > 0.9
    assert not tl["held_CU"][why == "frame border"].any()


@pytest.mark.parametrize("camera", [MAVIC, ZENMUSE_Z30])
def test_the_summary_counts_every_frame_once(camera: Camera) -> None:
    cols = _walk_away(camera)
    for s in ("ELS", "MS"):
        counts = reason_counts(cols[f"why_{s}"])
        assert sum(counts.values()) == np.count_nonzero(~cols[f"ok_{s}"])

"""``clip_start``: a track's clips at seeded random positions instead of its first windows."""

from __future__ import annotations

import typing

import numpy as np
import pytest

from uavcine.loop.params import PARAMS
from uavcine.loop.protocol import CLIP_STARTS, cut_clips, default_tracks

TRACK = default_tracks()[0]


def _cut(**kw: object) -> list:
    base: dict = {"fps": 30.0, "duration_s": 8.0, "clips_per_track": 1, "synthetic": 0}
    return cut_clips([TRACK], **{**base, **kw})


def test_the_schema_names_the_protocols_choices() -> None:
    assert typing.get_args(PARAMS["clip_start"].annotation) == CLIP_STARTS
    assert PARAMS["clip_start"].default == "first"


def test_first_is_the_rides_first_window_and_random_moves_with_the_seed() -> None:
    first = _cut(seed=0)
    assert first[0].name.endswith("@0s")
    starts = {_cut(seed=s, clip_start="random")[0].name for s in range(6)}
    assert len(starts) >= 4  # the seeds put the clip at different places
    assert not any(n.endswith("@0s") for n in starts)
    a, b = _cut(seed=3, clip_start="random"), _cut(seed=3, clip_start="random")
    assert a[0].name == b[0].name and np.array_equal(a[0].position, b[0].position)


def test_a_random_clip_is_the_tracks_own_frames_from_its_start() -> None:
    from uavcine.loop.protocol import frames_per_clip
    from uavcine.sources.tracks import load_trajectories

    n = frames_per_clip(8.0, 30.0)
    trajs = {t.name: t for t in load_trajectories(TRACK, 30.0, min_duration_s=8.0)}
    for seed in range(3):
        (clip,) = _cut(seed=seed, clip_start="random")
        seg, start = clip.name.rsplit("@", 1)
        s = round(float(start.rstrip("s")) * 30.0)
        np.testing.assert_array_equal(clip.position, trajs[seg].position[s : s + n])


def test_several_random_clips_do_not_overlap_and_adding_a_track_leaves_them() -> None:
    many = _cut(seed=2, clip_start="random", clips_per_track=4)
    assert len({c.name for c in many}) == 4
    both = cut_clips(
        [TRACK, default_tracks()[1]], fps=30.0, duration_s=8.0, clips_per_track=4, synthetic=0,
        seed=2, clip_start="random",
    )  # fmt: skip
    assert [c.name for c in both[:4]] == [c.name for c in many]
    with pytest.raises(ValueError, match="clip_start"):
        _cut(seed=0, clip_start="middle")

"""The tracking video plays everywhere: H.264 MP4, a GIF at the true speed, a legend."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cv2")
imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")

from uavcine.report.video import (  # noqa: E402
    GIF_MAX_SIDE,
    LEGEND,
    annotate_frame,
    gif_timing,
    write_video,
)


def _frames(n: int, h: int = 90, w: int = 161) -> list[np.ndarray]:
    """n frames of an odd width (yuv420p needs even sizes: the writer pads)."""
    rng = np.random.default_rng(0)
    return [rng.integers(0, 255, (h, w, 3), dtype=np.uint8) for _ in range(n)]


def test_mp4_is_h264_in_yuv420p_at_the_frame_rate(tmp_path: Path) -> None:
    out = write_video(tmp_path / "x.mp4", iter(_frames(12)), 30.0)
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    n = sum(1 for _ in reader)
    assert meta["codec"].startswith("h264"), meta
    assert "yuv420p" in meta["pix_fmt"]
    assert meta["fps"] == pytest.approx(30.0)
    assert n == 12
    assert meta["size"][0] % 2 == 0 and meta["size"][1] % 2 == 0
    assert out.read_bytes()[4:8] == b"ftyp"  # an MP4 container despite the .tmp staging name
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.mp4"]


@pytest.mark.parametrize(
    ("fps", "delay", "rate"), [(30.0, 4, 25.0), (25.0, 4, 25.0), (10.0, 10, 10.0), (60.0, 2, 50.0)]
)
def test_gif_timing_keeps_the_true_speed(fps: float, delay: int, rate: float) -> None:
    frames = int(fps * 4)  # 4 s of video
    d, keep = gif_timing(fps, frames)
    assert d == delay and d >= 2
    assert len(keep) * d / 100.0 == pytest.approx(frames / fps, abs=d / 100.0)
    assert np.all(np.diff(keep) > 0) and keep[0] == 0 and keep[-1] < frames
    assert len(keep) / (frames / fps) == pytest.approx(rate, rel=0.05)


def test_gif_is_downscaled_and_plays_at_the_true_speed(tmp_path: Path) -> None:
    from PIL import Image

    frames = _frames(30, 360, 640)
    out = write_video(tmp_path / "x.gif", iter(frames), 30.0)
    with Image.open(out) as im:
        assert max(im.size) == GIF_MAX_SIDE
        total = 0
        for k in range(im.n_frames):
            im.seek(k)
            total += im.info["duration"]
    assert total == pytest.approx(1000.0, abs=40.0)  # 1 s of video plays in 1 s


def test_legend_is_drawn_along_the_bottom() -> None:
    image = np.zeros((180, 320, 3), np.uint8)
    roi = np.array([140.0, 70.0, 40.0, 40.0])
    plain = annotate_frame(image, tracked_roi=roi, true_roi=roi, r_max_px=30.0)
    keyed = annotate_frame(image, tracked_roi=roi, true_roi=roi, r_max_px=30.0, legend=True)
    bottom = slice(160, 180)
    assert not plain[bottom].any()
    for bgr, _words in LEGEND:
        assert np.any(np.all(keyed[bottom] == bgr, axis=-1)), bgr
    two = annotate_frame(image, tracked_roi=roi, true_roi=roi, r_max_px=30.0, text="a\nb")
    one = annotate_frame(image, tracked_roi=roi, true_roi=roi, r_max_px=30.0, text="a")
    assert two[:40].sum() > one[:40].sum()  # a second caption line

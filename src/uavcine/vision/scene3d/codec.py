"""H.264 compression of a clip's frames before the tracker sees them (the ``render`` extra).

OpenCV's wheels carry no H.264 encoder; PyAV's (``av`` on PyPI) carry FFmpeg with libx264, so
each frame goes through libx264 and back in memory, as a drone's video link would deliver it:
4:2:0 chroma, x264's average-bitrate control at ``bitrate_bps``, a keyframe every ``gop``
frames. ``tune=zerolatency`` (no B-frames, no look-ahead, no frame threads) makes one frame in
give one packet out, so the stream stays lazy and decoded frame m is frame m; with one thread
x264 is deterministic (the same frames give the same bytes, tested).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from fractions import Fraction

import numpy as np
from numpy.typing import NDArray

from uavcine.util.extras import require

__all__ = ["h264_frames"]

U8Image = NDArray[np.uint8]


def h264_frames(
    frames: Iterable[U8Image], fps: float, bitrate_bps: float, *, gop: int = 30
) -> Iterator[U8Image]:
    """The BGR frames (H, W, 3) uint8 after an H.264 round trip at ``bitrate_bps`` [bit/s].

    Parameters
    ----------
    frames : iterable of ndarray, shape (H, W, 3), uint8
        The clip's frames, BGR; H and W even (4:2:0 chroma).
    fps : float
        Frame rate [Hz] (the rate control spends ``bitrate_bps / fps`` bits a frame).
    bitrate_bps : float
        Target bitrate [bit/s], > 0.
    gop : int
        Frames between keyframes.

    Yields
    ------
    ndarray, shape (H, W, 3), uint8
        Each frame as decoded, in order, one for one.
    """
    if not (np.isfinite(bitrate_bps) and bitrate_bps > 0):
        raise ValueError(f"'bitrate_bps' must be > 0: {bitrate_bps}")
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"'fps' must be > 0: {fps}")
    with require("render"):
        import av

    encoder = decoder = None
    for n, image in enumerate(frames):
        h, w = image.shape[:2]
        if encoder is None:
            if h % 2 or w % 2:
                raise ValueError(f"H.264 (4:2:0) needs an even frame size: {w} x {h} px")
            encoder = av.CodecContext.create("libx264", "w")
            encoder.width, encoder.height, encoder.pix_fmt = w, h, "yuv420p"
            rate = Fraction(fps).limit_denominator(1000)
            encoder.time_base, encoder.framerate = 1 / rate, rate
            encoder.bit_rate = round(bitrate_bps)
            encoder.gop_size = int(gop)
            encoder.thread_count = 1
            encoder.options = {"tune": "zerolatency", "preset": "veryfast"}
            decoder = av.CodecContext.create("h264", "r")
            decoder.thread_count = 1
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="bgr24")
        frame.pts = n
        decoded = [
            d
            for packet in encoder.encode(frame)
            for d in decoder.decode(packet)  # type: ignore[union-attr]
        ]
        if len(decoded) != 1:  # zerolatency: one frame in, one out (module notes)
            raise RuntimeError(f"libx264 returned {len(decoded)} frames for one")
        yield np.asarray(decoded[0].to_ndarray(format="bgr24"), dtype=np.uint8)

"""The tracking video: a tracked clip's renders with the tracker's box, the true ROI and R_max.

:func:`write_tracking_video` re-renders one clip of a tracker run
(:class:`uavcine.experiments.tracker_eval.VideoClip`, kept by ``run_tracker_evaluation(...,
keep_video=True)``) with the camera the loop used, draws the overlay (:func:`annotate_frame`: the
true ROI in white, the tracker's box green when held, red when failed, amber on a
(re-)initialisation, the R_max circle about the image centre in magenta, and a caption) and
writes an MP4 (H.264 through the ffmpeg that imageio-ffmpeg ships: it plays in every browser)
or a GIF (Pillow; at most :data:`GIF_MAX_SIDE` px, frames dropped to a rate GIF delays can
express, :func:`gif_timing`), all or nothing
(:func:`uavcine.util.io.atomic_path`). :func:`check_video_path` refuses a bad file name before
any work is done.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np
from PIL import Image

from uavcine.experiments.tracker_cell import U8Image, render_clip
from uavcine.experiments.tracker_eval import VideoClip
from uavcine.util.extras import require
from uavcine.util.io import atomic_path
from uavcine.util.validation import FloatArray
from uavcine.vision.scenes import make_renderer

with require("vision"):
    import cv2

__all__ = [
    "GIF_MAX_SIDE",
    "LEGEND",
    "VIDEO_SUFFIXES",
    "annotate_frame",
    "annotated_frames",
    "check_video_path",
    "gif_timing",
    "write_tracking_video",
    "write_video",
]

VIDEO_SUFFIXES: tuple[str, ...] = (".mp4", ".gif")

#: BGR colours of the overlay.
_TRUE_BGR = (255, 255, 255)
_HELD_BGR = (60, 220, 60)
_FAILED_BGR = (40, 40, 235)
_INIT_BGR = (40, 190, 250)  # amber (BGR)
_RMAX_BGR = (230, 60, 230)


def check_video_path(path: Path | str) -> str:
    """The suffix of a video file name (:data:`VIDEO_SUFFIXES`); ValueError naming the file
    otherwise."""
    suffix = Path(path).suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise ValueError(
            f"video {str(path)!r}: the name must end in {' or '.join(VIDEO_SUFFIXES)} "
            f"(got {suffix or 'no suffix'!r})"
        )
    return suffix


def _box_points(roi: FloatArray) -> tuple[tuple[int, int], tuple[int, int]] | None:
    """Corner points of a box for cv2.rectangle with shift=4 (1/16 px), None for NaN."""
    if not np.isfinite(roi).all():
        return None
    x, y, w, h = (float(v) for v in roi)
    # Pixel i spans [i - 0.5, i + 0.5]: the box's edges are at x - 0.5 .. x + w - 0.5.
    p0 = (round((x - 0.5) * 16), round((y - 0.5) * 16))
    p1 = (round((x + w - 0.5) * 16), round((y + h - 0.5) * 16))
    return p0, p1


def annotate_frame(
    image: U8Image,
    *,
    tracked_roi: FloatArray,
    true_roi: FloatArray,
    r_max_px: float,
    status: str = "held",
    text: str = "",
    legend: bool = False,
) -> U8Image:
    """Draw the overlay of the tracking video on a copy of a frame.

    Parameters
    ----------
    image : ndarray, shape (H, W, 3), uint8
        BGR render.
    tracked_roi, true_roi : ndarray, shape (4,)
        Tracker box and true ROI (x, y, w, h) [px of the image]; NaN boxes are not drawn.
    r_max_px : float
        R_max in pixels of this image, drawn as a circle about the image centre.
    status : {"held", "failed", "init"}
        Colour of the tracker box: green, red, or amber for a (re-)initialisation.
    text : str
        A caption at the top left, one line per ``"\n"``.
    legend : bool
        Draw the colour key (:data:`LEGEND`) along the bottom.

    Returns
    -------
    ndarray, shape (H, W, 3), uint8
    """
    out = image.copy()
    h, w = out.shape[:2]
    centre = (round((w - 1) / 2 * 16), round((h - 1) / 2 * 16))
    if math.isfinite(r_max_px) and r_max_px > 0:
        cv2.circle(out, centre, round(r_max_px * 16), _RMAX_BGR, 1, cv2.LINE_AA, 4)
    c0, c1 = (centre[0] >> 4, centre[1] >> 4)
    cv2.drawMarker(out, (c0, c1), _RMAX_BGR, cv2.MARKER_CROSS, 9, 1, cv2.LINE_AA)
    pts = _box_points(np.asarray(true_roi, dtype=np.float64))
    if pts is not None:
        cv2.rectangle(out, pts[0], pts[1], _TRUE_BGR, 1, cv2.LINE_AA, 4)
    colour = {"held": _HELD_BGR, "failed": _FAILED_BGR, "init": _INIT_BGR}[status]
    pts = _box_points(np.asarray(tracked_roi, dtype=np.float64))
    if pts is not None:
        cv2.rectangle(out, pts[0], pts[1], colour, 2, cv2.LINE_AA, 4)
    scale = max(h / 800, 0.35)
    if text:
        # White on a darkened band: readable on sky and on ground alike; one line per "\n".
        lines = text.split("\n")
        (_, th), base = cv2.getTextSize("Ag", cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
        step = th + base + 4
        band = out[: step * len(lines) + 4]
        band[...] = (band * 0.45).astype(np.uint8)
        for k, line in enumerate(lines):
            cv2.putText(
                out, line, (6, th + 4 + k * step), cv2.FONT_HERSHEY_SIMPLEX, scale,
                (255, 255, 255), 1, cv2.LINE_AA,
            )  # fmt: skip
    if legend:
        _draw_legend(out, scale)
    return out


#: The colour key drawn along the bottom of the video: (BGR, words).
LEGEND: tuple[tuple[tuple[int, int, int], str], ...] = (
    (_TRUE_BGR, "true ROI"),
    (_HELD_BGR, "tracker held"),
    (_FAILED_BGR, "tracker failed"),
    (_INIT_BGR, "(re)init"),
    (_RMAX_BGR, "R_max circle"),
)


def _draw_legend(out: U8Image, scale: float) -> None:
    """The colour key (:data:`LEGEND`) on a darkened band along the bottom of ``out``."""
    h, w = out.shape[:2]
    (_, th), base = cv2.getTextSize("Ag", cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    top = h - th - base - 8
    band = out[top:]
    band[...] = (band * 0.45).astype(np.uint8)
    x = 6
    for colour, words in LEGEND:
        cv2.rectangle(out, (x, top + 4), (x + th, top + 4 + th), colour, 2, cv2.LINE_AA)
        x += th + 5
        cv2.putText(
            out, words, (x, top + th + 4), cv2.FONT_HERSHEY_SIMPLEX, scale, colour, 1,
            cv2.LINE_AA,
        )  # fmt: skip
        x += cv2.getTextSize(words, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] + 12
        if x >= w:
            break


def annotated_frames(video: VideoClip) -> Iterator[U8Image]:
    """Re-render a tracked clip with the overlay of :func:`annotate_frame`.

    Parameters
    ----------
    video : VideoClip
        The clip, from a tracker run.

    Yields
    ------
    ndarray, shape (H, W, 3), uint8
        The M annotated frames.
    """
    cell, clip = video.cell, video.clip
    loop = cell.loop
    renderer = make_renderer(video.scene, video.sim.camera, video.render_size)
    frames = render_clip(renderer, loop, clip, video.true_positions, video.sim)
    for m, image in enumerate(frames):
        if not cell.judged[clip, m]:
            status, word = "init", "init"
        elif cell.failure[clip, m]:
            status, word = "failed", "FAIL"
        else:
            status, word = "held", "held"
        focal = float(loop.focal_length[clip, m]) * 1e3
        dist = float(np.linalg.norm(loop.predicted_target[clip, m] - loop.camera_position[clip, m]))
        text = (
            f"t={loop.t_next[m]:5.2f}s  f={focal:5.1f}mm  d={dist:5.1f}m  tracker {word}\n"
            f"rule: {'infeasible (f_s > f_max)' if video.predicted_failure[m] else 'feasible'}"
            f"  geometric {'FAIL' if video.geometric_failure[m] else 'ok'}"
        )
        yield annotate_frame(
            image,
            tracked_roi=cell.tracked_roi_px[clip, m],
            true_roi=cell.true_roi_px[clip, m],
            r_max_px=float(cell.r_max_render_px[clip, m]),
            status=status,
            text=text,
            legend=True,
        )


def write_tracking_video(path: Path | str, video: VideoClip) -> Path:
    """Write the annotated clip (:func:`annotated_frames`) to ``path`` (:func:`write_video`)."""
    check_video_path(path)
    return write_video(path, annotated_frames(video), video.sim.fps)


def write_video(path: Path | str, frames: Iterable[U8Image], fps: float) -> Path:
    """Write BGR frames to an MP4 (H.264) or a GIF (Pillow), all or nothing.

    The file is written under a temporary name beside ``path`` and renamed when complete
    (:func:`uavcine.util.io.atomic_path`): if a frame fails to render or the encoder fails, nothing
    is left at ``path`` (and no temporary file).

    Parameters
    ----------
    path : Path or str
        Output, ending in ``.mp4`` or ``.gif``.
    frames : iterable of ndarray, each of shape (H, W, 3), uint8
        BGR frames, all the same size; at least one.
    fps : float
        Frame rate [Hz] (GIF: frames dropped to a whole number of 1/100 s, :func:`gif_timing`).

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        Bad suffix, no frames, or frames of different sizes.
    OSError
        ffmpeg wrote nothing.
    """
    target = Path(path)
    suffix = check_video_path(target)
    if not fps > 0 or not math.isfinite(fps):
        raise ValueError(f"'fps' must be a finite number > 0: {fps!r}")
    with atomic_path(target) as tmp:
        if suffix == ".mp4":
            _write_mp4(tmp, frames, fps)
        else:
            _write_gif(tmp, frames, fps)
    return target


def _checked(frames: Iterable[U8Image]) -> Iterator[U8Image]:
    """The frames, checked to be (H, W, 3) uint8 of one size; ValueError if none."""
    shape: tuple[int, ...] | None = None
    for frame in frames:
        a = np.asarray(frame)
        if a.dtype != np.uint8 or a.ndim != 3 or a.shape[2] != 3:
            raise ValueError(f"video frames must be (H, W, 3) uint8: got {a.shape} {a.dtype}")
        if shape is None:
            shape = a.shape
        elif a.shape != shape:
            raise ValueError(f"video frames must all have one size: {a.shape} after {shape}")
        yield a
    if shape is None:
        raise ValueError("no frames to write")


def _write_mp4(tmp: Path, frames: Iterable[U8Image], fps: float) -> None:
    """H.264 (libx264, yuv420p: what every browser and player decodes) through the ffmpeg
    binary that imageio-ffmpeg ships; the container is named explicitly (the temporary name
    ends in .tmp) and 'faststart' puts the index first, so a browser plays it while loading."""
    with require("vision"):
        import imageio_ffmpeg  # type: ignore[import-untyped]
    writer = None
    try:
        for frame in _checked(frames):
            if writer is None:
                h, w = frame.shape[:2]
                writer = imageio_ffmpeg.write_frames(
                    str(tmp),
                    (w, h),
                    pix_fmt_in="bgr24",
                    pix_fmt_out="yuv420p",
                    fps=float(fps),
                    codec="libx264",
                    quality=None,
                    macro_block_size=2,  # yuv420p needs even sizes: pad by one pixel at most
                    output_params=[
                        "-crf",
                        "23",
                        "-preset",
                        "medium",
                        "-movflags",
                        "+faststart",
                        "-map_metadata",
                        "-1",
                        "-fflags",
                        "+bitexact",
                        "-f",
                        "mp4",
                    ],
                )
                writer.send(None)  # start the generator (it then takes frames)
            writer.send(np.ascontiguousarray(frame))
    finally:
        if writer is not None:
            writer.close()
    if not tmp.is_file() or tmp.stat().st_size == 0:
        raise OSError(f"ffmpeg wrote no MP4 data to {tmp}")


#: Longest side of the GIF [px]: GIFs are for a quick look; the MP4 keeps the full size.
GIF_MAX_SIDE = 480


def gif_timing(fps: float, frames: int) -> tuple[int, np.ndarray]:
    """The GIF's frame delay [1/100 s] and which frames it keeps, for video at ``fps``.

    GIF delays are whole centiseconds (and browsers slow delays under 2 cs to 10 cs), so 30 fps
    (3.33 cs) cannot be exact: the delay is ceil(100 / fps) cs (>= 2) and frames are dropped to
    that rate (30 fps -> 25 fps), keeping the true speed, where a 3 cs delay would play 11 % fast.

    >>> d, keep = gif_timing(30.0, 30)
    >>> d, keep.tolist()[:6], len(keep)
    (4, [0, 1, 2, 3, 4, 6], 25)
    """
    delay = max(2, math.ceil(100.0 / fps - 1e-9))
    n_out = max(1, math.floor((frames - 1) / (fps * delay / 100.0) + 1e-9) + 1)
    keep = np.floor(np.arange(n_out) * fps * delay / 100.0 + 1e-9).astype(np.int64)
    return delay, keep[keep < frames]


def _write_gif(tmp: Path, frames: Iterable[U8Image], fps: float) -> None:
    all_frames = list(_checked(frames))
    delay, keep = gif_timing(fps, len(all_frames))
    h, w = all_frames[0].shape[:2]
    factor = min(1.0, GIF_MAX_SIDE / max(h, w))
    size = (max(1, round(w * factor)), max(1, round(h * factor)))
    images = []
    for k in keep:
        image = Image.fromarray(np.ascontiguousarray(all_frames[int(k)][..., ::-1]))
        if factor < 1.0:
            image = image.resize(size, Image.Resampling.BILINEAR)
        images.append(image.convert("P", palette=Image.Palette.ADAPTIVE, colors=64))
    first, rest = images[0], images[1:]
    first.save(
        tmp,
        format="GIF",
        save_all=True,
        append_images=rest,
        duration=10 * delay,
        loop=0,
        optimize=True,
    )

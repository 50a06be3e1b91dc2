"""The HTML/PNG kit every report page is built from: page skeleton, stylesheets, escaping, HTML
tables, images embedded as data URIs, and the two PNG encoders of matplotlib figures.

A page is :func:`page` of a title and a list of body fragments; each fragment is made of
:func:`table`, :func:`figure` (a PNG in a ``<figure>`` with a caption) or literal HTML, with every
text from a run passed through :func:`esc`. Nothing here reads the clock, a version or a random
id, so the same inputs give the same bytes, and a page needs no other file and no network.

PNGs: :func:`palette_png` (256 colours, about half the size of matplotlib's RGBA PNG and no
visible difference for line plots) for the evaluation and sweep reports; :func:`png_bytes`
(matplotlib's own RGBA PNG) for the plan check. Neither embeds metadata.

>>> print(table(["name", "x"], [["a<b", 1.5]]))
<table>
<tr><th>name</th><th>x</th></tr>
<tr><td>a&lt;b</td><td class="num">1.5</td></tr>
</table>
>>> fmt_score(None), fmt_score(0.12345)
('n/a', '0.123')
"""

from __future__ import annotations

import base64
import html
import io
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from uavcine.model.camera import Camera
from uavcine.util.io import atomic_path

__all__ = [
    "CSS",
    "DPI",
    "PLAN_CSS",
    "VIEWPORT",
    "data_uri",
    "draw_lens_limits",
    "esc",
    "figure",
    "fmt_score",
    "mpl_text",
    "page",
    "palette_png",
    "png_bytes",
    "relative_link",
    "table",
    "write_files",
]

#: Resolution of every PNG [dots per inch].
DPI = 100

#: The stylesheet of the evaluation and sweep reports.
CSS = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 1200px; padding: 0 1em;
       color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 1.8em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; }
th { background: #f2f2f2; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.main td { font-weight: bold; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #444; } .note { color: #555; font-size: 0.9em; }
code { background: #f4f4f4; padding: 0 0.2em; }
"""

#: The stylesheet of the plan check's page. Kept apart from :data:`CSS` because the plan
#: check's ``report.html`` is pinned byte for byte by the reference outputs; merging the two is
#: a visible change of that page.
PLAN_CSS = """
body { font-family: sans-serif; margin: 2em; max-width: 1250px; color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
td, th { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }
th { background: #f4f4f4; }
img { max-width: 100%; }
.bad { color: #b22222; } .ok { color: #2e7d32; }
"""

#: The ``<head>`` line that lets a page fit a phone's width.
VIEWPORT = '<meta name="viewport" content="width=device-width, initial-scale=1">'


# --- HTML ----------------------------------------------------------------------------------------


def esc(value: object) -> str:
    """``str(value)`` escaped for HTML text and attribute values (quotes included)."""
    return html.escape(str(value), quote=True)


def fmt_score(value: object, digits: int = 3) -> str:
    """A score for display: ``digits`` decimals, or 'n/a' where it is undefined (None)."""
    if value is None:
        return "n/a"
    if not isinstance(value, int | float):
        raise TypeError(f"a score must be a number or None, got {value!r}")
    return f"{value:.{digits}f}"


def mpl_text(text: str) -> str:
    """Text from a run (file names) for matplotlib: a '$' would start mathtext."""
    return text.replace("$", r"\$")


def table(
    header: Sequence[str],
    rows: Iterable[Sequence[object]],
    *,
    num_from: int | None = 1,
    classes: Sequence[str] | None = None,
    sep: str = "\n",
) -> str:
    """An HTML table of escaped cells.

    Parameters
    ----------
    header : sequence of str
        The column titles.
    rows : iterable of sequences
        The cells, each shown as ``str(cell)``.
    num_from : int or None
        Cells from this column on are right-aligned numbers (``class="num"``); None: none are.
    classes : sequence of str, optional
        A class per row ('' for none), e.g. ``"main"`` for the bold row of the run's own reading.
    sep : str
        What separates the table's rows in the HTML text ("\\n": one line each; "": one line).
    """
    out = ["<table>", "<tr>" + "".join(f"<th>{esc(h)}</th>" for h in header) + "</tr>"]
    for r, row in enumerate(rows):
        cls = f' class="{esc(classes[r])}"' if classes and classes[r] else ""
        cells = "".join(
            f'<td class="num">{esc(v)}</td>'
            if num_from is not None and i >= num_from
            else f"<td>{esc(v)}</td>"
            for i, v in enumerate(row)
        )
        out.append(f"<tr{cls}>{cells}</tr>")
    out.append("</table>")
    return sep.join(out)


def data_uri(png: bytes) -> str:
    """The PNG as a ``data:`` URI, for an ``<img src>`` that needs no file beside the page."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def figure(name: str, png: bytes, caption: str) -> str:
    """A ``<figure>`` of the PNG (as a data URI) written as ``name``, with a caption.

    The ``id`` and ``data-file`` attributes name the file beside the page holding the same
    bytes, so that a reader can link to the figure or find its file.
    """
    return (
        f'<figure id="{esc(name)}"><img src="{data_uri(png)}" '
        f'alt="{esc(name)}" data-file="{esc(name)}">'
        f"<figcaption><code>{esc(name)}</code>: {esc(caption)}</figcaption></figure>"
    )


def page(title: str, body: Iterable[str], *, css: str = CSS, head: Sequence[str] = ()) -> str:
    """A whole self-contained HTML page: the skeleton around ``body``'s fragments, one a line.

    Parameters
    ----------
    title : str
        The ``<title>`` (escaped here).
    body : iterable of str
        HTML fragments of the ``<body>``, already escaped where they hold text from a run.
    css : str
        The stylesheet, inlined.
    head : sequence of str
        Further ``<head>`` lines (e.g. :data:`VIEWPORT`).
    """
    lines = [
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        *head,
        f"<title>{esc(title)}</title>",
        f"<style>{css}</style>",
        "</head>",
        "<body>",
        *body,
        "</body>",
        "</html>",
    ]
    return "\n".join(lines) + "\n"


# --- PNG -----------------------------------------------------------------------------------------


def draw_lens_limits(ax: Any, camera: Camera) -> None:
    """Dashed lines at the lens's shortest and longest focal lengths on a focal-length axis in
    millimetres, each labelled at the left edge (the plan and replay timelines)."""
    for f, text in ((camera.focal_min, "lens f_min"), (camera.focal_max, "lens f_max")):
        ax.axhline(f * 1e3, color="grey", ls="--", lw=0.8)
        ax.annotate(
            text,
            (0, f * 1e3),
            xycoords=("axes fraction", "data"),
            xytext=(3, 2),
            textcoords="offset points",
            fontsize=7,
        )


def png_bytes(fig: Figure, *, dpi: float = DPI) -> bytes:
    """The figure as matplotlib's RGBA PNG at ``dpi``, without software/version metadata."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


def palette_png(fig: Figure, colors: int = 256) -> bytes:
    """The figure, at its own dpi, as a ``colors``-colour PNG without metadata.

    About half the size of matplotlib's RGBA PNG and no visible difference for line plots (32
    colours still draw the anti-aliased edges of a few flat colours). The palette comes from
    PIL's maximum-coverage quantiser without dithering, deterministic, so the same figure gives
    the same bytes. Not the fast octree: its palette entries are bucket centres, so it never
    keeps pure white, and with 32 colours it merged the white background with a light shading
    into one beige (the evaluation's fly-over figure lost its shading and legend swatch).
    """
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    rgba = np.asarray(canvas.buffer_rgba())
    image = Image.fromarray(np.ascontiguousarray(rgba[..., :3]))
    palette = image.quantize(
        colors=colors, method=Image.Quantize.MAXCOVERAGE, dither=Image.Dither.NONE
    )
    buf = io.BytesIO()
    palette.save(buf, format="PNG")
    return buf.getvalue()


def relative_link(target: str | os.PathLike[str], page_dir: str | os.PathLike[str]) -> str:
    """``target`` as a link from a page in ``page_dir``: relative to that folder (``../clip.mp4``
    when beside it), so that the link works wherever the page is opened from.

    >>> relative_link("out/clip.mp4", "out/report")
    '../clip.mp4'
    """
    return Path(os.path.relpath(Path(target).resolve(), Path(page_dir).resolve())).as_posix()


def write_files(out_dir: str | os.PathLike[str], files: Mapping[str, bytes]) -> dict[str, Path]:
    """Write each ``name: bytes`` into ``out_dir`` (created if needed), in order, each to a
    temporary name then renamed (:func:`uavcine.util.io.atomic_path`). Returns name -> path."""
    out = Path(out_dir)
    paths = {}
    for name, data in files.items():
        with atomic_path(out / name) as tmp:
            tmp.write_bytes(data)
        paths[name] = out / name
    return paths

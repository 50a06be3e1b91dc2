"""Tests of the report kit (``uavcine.report.kit``) and of the evaluation report
(``uavcine.report.evaluation`` and its figures): files, PNGs, the HTML page, determinism and
all-or-nothing writes."""

from __future__ import annotations

import base64
import dataclasses
import io
import re
import struct
from pathlib import Path

import numpy as np
import pytest
from matplotlib import image as mpimg
from matplotlib.figure import Figure
from PIL import Image

from uavcine.experiments.evaluation import (
    EvaluationConfig,
    EvaluationResult,
    run_evaluation,
)
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.report import evaluation as reports
from uavcine.report import evaluation_figures as figures
from uavcine.report import kit
from uavcine.report.tables import PAPER_TABLE_1

MOTIONS = (MotionType.CHASE, MotionType.ORBIT)
PNGS = ("fmax_chase.png", "fmax_orbit.png", "paths.png", "scores.png")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def result() -> EvaluationResult:
    config = EvaluationConfig(
        tracks=(), synthetic=2, duration_s=6.0, sigma_sweep=(0.1, 0.5), motions=MOTIONS
    )
    return run_evaluation(config)


@pytest.fixture(scope="module")
def report(result: EvaluationResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The directory of one report of ``result``."""
    out = tmp_path_factory.mktemp("report") / "nested" / "dir"  # created by the writer
    index = reports.write_evaluation_report(result, out)
    assert index == out / "index.html"
    return out


def _page(report: Path) -> str:
    return (report / "index.html").read_text(encoding="utf-8")


def _png_size(data: bytes) -> tuple[int, int]:
    """(width, height) from the IHDR chunk."""
    assert data[:8] == PNG_SIGNATURE
    assert data[12:16] == b"IHDR"
    width, height = struct.unpack(">II", data[16:24])
    return width, height


# --- the kit -------------------------------------------------------------------------------


def test_kit_table_escapes_every_cell_and_marks_numbers() -> None:
    html = kit.table(["a&b", "n"], [["<x>", 1], ['"q"', 2.5]], classes=["main", ""])
    assert html.split("\n") == [
        "<table>",
        "<tr><th>a&amp;b</th><th>n</th></tr>",
        '<tr class="main"><td>&lt;x&gt;</td><td class="num">1</td></tr>',
        '<tr><td>&quot;q&quot;</td><td class="num">2.5</td></tr>',
        "</table>",
    ]
    one_line = kit.table(["a"], [[1], [2]], num_from=None, sep="")
    assert one_line == "<table><tr><th>a</th></tr><tr><td>1</td></tr><tr><td>2</td></tr></table>"


def test_kit_page_is_one_skeleton_with_escaped_title() -> None:
    html = kit.page("a <b>", ["<p>x</p>", ""], css="\nbody {}\n", head=[kit.VIEWPORT])
    assert html.startswith('<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n')
    assert f"{kit.VIEWPORT}\n<title>a &lt;b&gt;</title>\n<style>\nbody {{}}\n</style>\n" in html
    assert html.endswith("</head>\n<body>\n<p>x</p>\n\n</body>\n</html>\n")


def test_kit_figure_embeds_the_bytes_and_names_the_file() -> None:
    data = PNG_SIGNATURE + b"\x00\xff"
    html = kit.figure("a&b.png", data, "x < y")
    uri = re.search(r'src="data:image/png;base64,([^"]*)"', html)
    assert uri is not None and base64.b64decode(uri.group(1)) == data
    assert 'data-file="a&amp;b.png"' in html and "x &lt; y</figcaption>" in html


def test_kit_fmt_score() -> None:
    assert kit.fmt_score(None) == "n/a"
    assert kit.fmt_score(2) == "2.000"
    assert kit.fmt_score(0.98765, digits=2) == "0.99"
    with pytest.raises(TypeError, match=re.escape("'0.5'")):
        kit.fmt_score("0.5")


def _line_figure() -> Figure:
    fig = Figure(figsize=(2.0, 1.5), dpi=kit.DPI)
    ax = fig.subplots()
    x = np.linspace(0.0, 1.0, 50)
    for k in range(12):  # more colours than a line plot needs, shaded by anti-aliasing
        ax.plot(x, np.sin(x * (k + 1)), lw=1.5)
    return fig


def test_kit_palette_png_is_256_colours_deterministic_and_metadata_free() -> None:
    data = kit.palette_png(_line_figure())
    assert data == kit.palette_png(_line_figure())
    image = Image.open(io.BytesIO(data))
    assert image.mode == "P" and image.size == (200, 150)
    assert len(image.getcolors(maxcolors=256) or []) > 12
    assert not image.info.get("Software") and b"tEXt" not in data and b"iTXt" not in data


def test_kit_png_bytes_has_no_software_metadata() -> None:
    data = kit.png_bytes(_line_figure())
    image = Image.open(io.BytesIO(data))
    assert image.mode == "RGBA" and image.size == (200, 150)
    assert b"matplotlib" not in data.lower()
    assert data == kit.png_bytes(_line_figure())


def test_kit_write_files_writes_each_atomically(tmp_path: Path) -> None:
    out = tmp_path / "a" / "b"
    paths = kit.write_files(out, {"x.png": b"1", "y.png": b"22"})
    assert paths == {"x.png": out / "x.png", "y.png": out / "y.png"}
    assert [p.read_bytes() for p in paths.values()] == [b"1", b"22"]
    assert sorted(p.name for p in out.iterdir()) == ["x.png", "y.png"]


# --- files ---------------------------------------------------------------------------------


def test_writes_every_file_and_nothing_else(report: Path) -> None:
    assert sorted(p.name for p in report.iterdir()) == sorted([*PNGS, "index.html"])


@pytest.mark.parametrize("name", PNGS)
def test_pngs_are_valid_with_the_figure_size(report: Path, name: str) -> None:
    data = (report / name).read_bytes()
    assert len(data) > 1000
    width, height = _png_size(data)
    kind = name.split("_")[0].removesuffix(".png")
    w_in, h_in = figures.figure_size(kind, len(MOTIONS))
    assert (width, height) == (round(w_in * kit.DPI), round(h_in * kit.DPI))
    pixels = mpimg.imread(report / name)
    assert pixels.shape[:2] == (height, width)
    assert pixels.std() > 0.05  # not a blank canvas


# --- the page ------------------------------------------------------------------------------


def test_page_has_the_tables_values(report: Path, result: EvaluationResult) -> None:
    # Rows of several cells show the paper's macro average (the JSON's *_macro keys).
    page = _page(report)
    doc = result.to_json()
    by_shot, mean = doc["by_shot"], doc["mean"]
    assert isinstance(by_shot, dict) and isinstance(mean, dict)
    for shot in ("LS", "MCU", "CU"):
        for key in ("f1", "precision", "recall"):
            assert f'<td class="num">{by_shot[shot][key + "_macro"]:.3f}</td>' in page
        paper_f = PAPER_TABLE_1[shot][0]
        assert f'<td class="num">{paper_f:.3f}</td>' in page
    cu_row = re.search(r"<tr><td>CU</td>(.*?)</tr>", page)
    assert cu_row is not None
    assert f"{by_shot['CU']['f1_macro']:.3f}" in cu_row.group(1).split("</td>")[0]
    assert f'<td class="num">{mean["f1_macro"]:.3f}</td>' in page
    # per motion, readings, sweep
    by_motion = doc["by_motion"]
    assert isinstance(by_motion, dict)
    for m in MOTIONS:
        assert f'<td class="num">{by_motion[m.value]["f1_macro"]:.3f}</td>' in page
    variants = doc["variants"]
    assert isinstance(variants, dict)
    for name, v in variants.items():
        assert f"<td>{name}" in page
        assert f'<td class="num">{v["mean"]["f1_macro"]:.3f}</td>' in page
    sweep = doc["sigma_sweep"]
    assert isinstance(sweep, dict) and list(sweep) == ["0.1", "0.5"]
    for sigma, row in sweep.items():
        cu = row["by_shot"]["CU"]
        assert f'<td class="num">{sigma}</td>' in page
        assert f"{cu['f1_macro']:.3f} ({row['failure_rate']['CU']:.1%})" in page
    # the run's parameters
    assert "DJI Zenmuse Z30" in page
    assert "<td>noise_sigma_m</td><td>0.25</td>" in page


def test_page_embeds_every_png_as_data_uri(report: Path) -> None:
    page = _page(report)
    for name in PNGS:
        b64 = base64.b64encode((report / name).read_bytes()).decode("ascii")
        assert f'<img src="data:image/png;base64,{b64}" alt="{name}" data-file="{name}">' in page
    # every image is a data URI; no reference to a file beside the page
    srcs = re.findall(r'<img[^>]*\ssrc="([^"]*)"', page)
    assert len(srcs) == len(PNGS)
    assert all(s.startswith("data:image/png;base64,") for s in srcs)


def test_page_is_self_contained_small_and_scriptless(report: Path) -> None:
    page = _page(report)
    assert not re.search(r"<script", page, flags=re.IGNORECASE)
    assert not re.search(r"<link[^>]*\bhref\s*=\s*[\"']?https?:", page, flags=re.IGNORECASE)
    assert "plotly" not in page.lower()
    assert page.count(f'<svg id="{reports.CHART_ID}"') == 1  # the inline vector chart, once
    assert "<?xml" not in page and "<!DOCTYPE svg" not in page
    assert (report / "index.html").stat().st_size <= 1_000_000  # a page read at a glance


def test_second_write_is_byte_identical(
    report: Path, result: EvaluationResult, tmp_path: Path
) -> None:
    reports.write_evaluation_report(result, tmp_path)
    for name in [*PNGS, "index.html"]:
        assert (tmp_path / name).read_bytes() == (report / name).read_bytes(), name


def test_text_is_escaped_and_target_position_is_used(
    result: EvaluationResult, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Clip names reach the page escaped (and matplotlib with '$' quoted); a sample's own
    ``target_position`` is used without re-reading the tracks."""
    target = result.config.clips()[0].position
    samples = {m: {**s, "target_position": target[3:]} for m, s in result.samples.items()}
    odd = dataclasses.replace(
        result, clips=("<b>x & y</b> $1 'q'", *result.clips[1:]), samples=samples
    )

    def no_tracks(config: EvaluationConfig) -> None:
        raise AssertionError("the clips must not be cut again")

    monkeypatch.setattr(EvaluationConfig, "clips", no_tracks)
    reports.write_evaluation_report(odd, tmp_path)
    page = _page(tmp_path)
    assert "&lt;b&gt;x &amp; y&lt;/b&gt; $1 &#x27;q&#x27;" in page
    assert "<b>x & y</b>" not in page
    assert (tmp_path / "paths.png").exists()


def test_samples_carry_the_target_path(
    result: EvaluationResult, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The run's samples hold the true target positions of the first clip: the report never
    re-reads the tracks, and a sample without them shows the UAV paths only."""
    target = result.config.clips()[0].position[3:]

    def broken(config: EvaluationConfig) -> None:
        raise OSError("track gone")

    monkeypatch.setattr(EvaluationConfig, "clips", broken)
    samples = figures.load_samples(result)
    assert [s.motion for s in samples] == list(MOTIONS)
    for s in samples:
        assert s.target_position is not None
        np.testing.assert_array_equal(s.target_position, target)
        assert s.target_position.shape == s.camera_position.shape
    bare = {
        m: {k: v for k, v in s.items() if k != "target_position"} for m, s in result.samples.items()
    }
    odd = dataclasses.replace(result, samples=bare)
    assert all(s.target_position is None for s in figures.load_samples(odd))


def test_no_noise_run_with_undefined_scores(tmp_path: Path) -> None:
    """No failures at all: scores undefined ('n/a'), no sweep; f_max may be +inf."""
    config = EvaluationConfig(
        tracks=(),
        synthetic=1,
        duration_s=6.0,
        noise_sigma=0.0,
        sigma_sweep=(),
        motions=(MotionType.VTS,),
        shots=(ShotType.LS,),
    )
    res = run_evaluation(config)
    reports.write_evaluation_report(res, tmp_path)
    page = _page(tmp_path)
    assert "n/a" in page
    # No sweep: no empty section, and scores.png is the bars alone (no half-empty figure).
    assert 'id="sweep"' not in page and "no noise sweep" not in page.lower()
    assert 'href="#sweep"' not in page  # no link to a section that is not there
    w_in, h_in = figures.figure_size("scores_bars")
    size = _png_size((tmp_path / "scores.png").read_bytes())
    assert size == (round(w_in * kit.DPI), round(h_in * kit.DPI))
    assert len(figures.scores_figure(res.to_json(), 0.0).axes) == 1
    for name in ("fmax_vts.png", "paths.png"):
        assert _png_size((tmp_path / name).read_bytes())[0] > 0


# --- all or nothing --------------------------------------------------------------------------


def _leftovers(out: Path) -> list[str]:
    return sorted(p.name for p in out.rglob("*")) if out.exists() else []


def test_failure_while_plotting_writes_nothing(
    result: EvaluationResult, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def boom(*args: object, **kwargs: object) -> None:
        raise RuntimeError("plotting failed")

    monkeypatch.setattr(reports, "paths_figure", boom)
    out = tmp_path / "rep"
    with pytest.raises(RuntimeError, match="plotting failed"):
        reports.write_evaluation_report(result, out)
    assert _leftovers(out) == []


def _fast_png(fig: object, colors: int = 256) -> bytes:
    """Stands in for the PNG encoder where the test is not about the pictures (saves seconds)."""
    return PNG_SIGNATURE + repr(id(fig)).encode()


def test_failure_after_the_pngs_writes_nothing(
    result: EvaluationResult, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Every PNG rendered, then the page fails: still nothing on disk."""

    def boom(*args: object, **kwargs: object) -> str:
        raise RuntimeError("chart failed")

    monkeypatch.setattr(reports, "palette_png", _fast_png)
    monkeypatch.setattr(reports, "chart_svg", boom)
    with pytest.raises(RuntimeError, match="chart failed"):
        reports.write_evaluation_report(result, tmp_path)
    assert _leftovers(tmp_path) == []


def test_failure_while_writing_the_page_leaves_no_partial_file(
    result: EvaluationResult, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A disk error half-way through index.html: no index.html, no temporary file; the PNGs
    already renamed into place are complete."""
    real_write_text = Path.write_text
    pngs: dict[str, bytes] = {}

    def recording_png(fig: object, colors: int = 256) -> bytes:
        data = _fast_png(fig)
        pngs[f"#{len(pngs)}"] = data
        return data

    monkeypatch.setattr(reports, "palette_png", recording_png)

    def half_then_fail(self: Path, data: str, *args: object, **kwargs: object) -> int:
        real_write_text(self, data[: len(data) // 2], encoding="utf-8")
        raise OSError("disk full")

    monkeypatch.setattr(Path, "write_text", half_then_fail)
    with pytest.raises(OSError, match="disk full"):
        reports.write_evaluation_report(result, tmp_path)
    left = _leftovers(tmp_path)
    assert "index.html" not in left
    assert not [n for n in left if n.endswith(".tmp")]
    assert sorted(left) == sorted(PNGS)
    assert sorted((tmp_path / n).read_bytes() for n in left) == sorted(pngs.values())


def test_fmax_figure_axes_read_at_a_glance(result: EvaluationResult) -> None:
    """f_s above the ground-truth ticks; the log axis labels 1-2-5 steps, never minor ticks."""
    from matplotlib.ticker import NullFormatter

    samples = figures.load_samples(result)
    fig = figures.fmax_figure(samples[0], "CU", "clip", result.config.sim.camera)
    ax = fig.axes[0]
    fs = next(ln for ln in ax.get_lines() if ln.get_label().startswith("f_s"))
    for ln in ax.get_lines():
        if ln.get_label().startswith("ground-truth"):
            assert fs.get_zorder() > ln.get_zorder()
    assert isinstance(ax.yaxis.get_minor_formatter(), NullFormatter)
    fig.canvas.draw()
    labels = [t.get_text() for t in ax.get_yticklabels() if t.get_text()]
    mantissas = {round(float(v) / 10 ** np.floor(np.log10(float(v))), 6) for v in labels}
    assert labels and mantissas <= {1.0, 2.0, 5.0}


def test_scores_figure_gives_each_colour_one_meaning(result: EvaluationResult) -> None:
    """Blue/orange/green are F/P/R in the bars: the noise-sweep panel's shot types avoid them."""
    from matplotlib.colors import to_hex

    fig = figures.scores_figure(result.to_json(), result.config.noise_sigma)
    bars = {to_hex(p.get_facecolor()) for p in fig.axes[0].patches if p.get_facecolor()[3] > 0}
    metric = bars - {"#ffffff"}
    sweep_lines = {to_hex(ln.get_color()) for ax in fig.axes[1:] for ln in ax.get_lines()}
    sweep_lines -= {"#000000", "#808080"}  # Mean, this run's sigma
    assert metric and sweep_lines
    assert not metric & sweep_lines

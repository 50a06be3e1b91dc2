"""The sweep report's figures read at a glance: legends inside the canvas, no lines between
categories, a word where a panel has nothing to draw. Synthetic rows, no Dask needed."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg

from uavcine.report import sweep


def _rows() -> list[dict[str, Any]]:
    rng = np.random.default_rng(1)
    rows = []
    for sigma in (0.05, 0.3):
        for shot in ("LS", "CU"):
            for est in ("paper", "kf-ca"):
                failures = 0 if sigma == 0.05 else 40  # the low-noise cells never fail
                row: dict[str, Any] = {
                    "noise_sigma": sigma, "shot": shot, "estimator": est, "motion": "chase",
                    "failures": failures, "frames": 100,
                }  # fmt: skip
                for rule in ("prob", "eq1"):
                    tp = int(rng.integers(0, failures + 1))
                    fp = int(rng.integers(0, 10))
                    row[f"{rule}_tp"], row[f"{rule}_fp"] = tp, fp
                    row[f"{rule}_fn"], row[f"{rule}_tn"] = failures - tp, 100 - failures - fp
                for score in ("prob", "ratio"):
                    pos = rng.multinomial(failures, np.ones(8) / 8)
                    row[f"hist_{score}_pos"] = pos.tolist()
                    row[f"hist_{score}_neg"] = rng.multinomial(
                        100 - failures, np.ones(8) / 8
                    ).tolist()
                rows.append(row)
    return rows


def _inside(fig: Any) -> None:
    """Every legend and the title lie inside the canvas."""
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    width, height = canvas.get_width_height()
    artists = [*fig.legends, fig._suptitle]
    assert fig.legends
    for artist in artists:
        box = artist.get_window_extent(renderer)
        assert box.x0 >= -1 and box.y0 >= -1, artist
        assert box.x1 <= width + 1 and box.y1 <= height + 1, artist


def test_categorical_scores_are_points_and_the_legend_fits() -> None:
    fig = sweep.scores_figure(_rows(), "shot")
    lines = [ln for ax in fig.axes for ln in ax.get_lines()]
    assert lines and all(ln.get_linestyle() == "None" for ln in lines)
    _inside(fig)


def test_numeric_scores_are_lines() -> None:
    fig = sweep.scores_figure(_rows(), "noise_sigma")
    assert any(ln.get_linestyle() != "None" for ax in fig.axes for ln in ax.get_lines())
    _inside(fig)


def test_empty_pr_panels_say_no_failures() -> None:
    fig = sweep.pr_figure(_rows())
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert texts.count("no failures:\nno curve") == 2  # sigma 0.05: LS and CU
    _inside(fig)

"""Golden test: the README's Table 1 and noise-sweep table are what `make demo` computes.

The numbers are read from README.md itself, so neither the code nor the README can drift without
this test failing. The run is the default `uavcine evaluate` (34 clips of 30 s, ~4 s).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import pytest

from uavcine.experiments.evaluation import EvaluationConfig, EvaluationResult, run_evaluation
from uavcine.loop.protocol import default_tracks
from uavcine.sources.tracks import TrackWarning

README = Path(__file__).resolve().parents[1] / "README.md"


@pytest.fixture(scope="module")
def demo() -> EvaluationResult:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TrackWarning)
        return run_evaluation(EvaluationConfig(tracks=default_tracks()))


def _rows(title: str) -> dict[str, list[str]]:
    """The cells of the table the README quotes under ``title`` (the tool's own text table, as
    ``uavcine evaluate`` prints it: rows between box-drawing bars)."""
    lines = README.read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().startswith(title))
    rows: dict[str, list[str]] = {}
    for line in lines[start + 1 :]:
        if line.startswith("└") or line.startswith("```"):
            break
        if line.startswith("│"):
            cells = [c.strip() for c in line.strip().strip("│").split("│")]
            rows[cells[0]] = cells[1:]
    return rows


def test_readme_table_1_is_the_demo(demo: EvaluationResult) -> None:
    out = demo.to_json()
    assert "macro average over the six motion types" in " ".join(README.read_text("utf-8").split())
    rows = _rows("Per shot type, mean over motion types (Table 1)")
    assert set(rows) == {"LS", "MCU", "CU", "Mean"}
    rates = out["failure_rate"]
    # The README's Table 1 is the paper's aggregation: the macro average over the motion types
    # (the *_macro keys), as its text says.
    for shot in ("LS", "MCU", "CU"):
        s = out["by_shot"][shot]
        f, p, r, _paper, _frames, fail = rows[shot]
        assert (f, p, r) == tuple(f"{s[k + '_macro']:.3f}" for k in ("f1", "precision", "recall"))
        assert fail == f"{100 * rates[shot]:.1f}%"
    m = out["mean"]
    f, p, r, _paper, _frames, fail = rows["Mean"]
    assert (f, p, r) == tuple(f"{m[k + '_macro']:.3f}" for k in ("f1", "precision", "recall"))
    assert fail == f"{100 * sum(rates.values()) / 3:.1f}%"


def test_readme_noise_sweep_is_the_demo(demo: EvaluationResult) -> None:
    sweep = demo.to_json()["sigma_sweep"]
    rows = _rows("Noise sweep: F-measure per shot type (failure rate)")
    assert sorted(float(s) for s in rows) == sorted(demo.config.sigma_sweep)
    for sigma, cells in rows.items():
        key = f"{float(sigma):g}"
        for shot, cell in zip(("LS", "MCU", "CU"), cells[:3], strict=True):
            f1 = sweep[key]["by_shot"][shot]["f1_macro"]
            rate = sweep[key]["failure_rate"][shot]
            f_text = "n/a" if f1 is None else f"{f1:.3f}"
            assert re.fullmatch(rf"{re.escape(f_text)} \({100 * rate:.1f}%\)", cell), cell

"""The tracker models' presets: the shipped JSON, its round trip through the writer, the loader."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from test_reach_fit import synthetic_trials
from uavcine.experiments.reach_fit import cell_crossings, fit_reach
from uavcine.model.feasibility import radius_model
from uavcine.model.tracker_models import (
    CALIBRATION_HEIGHT_PX,
    TRACKER_MODEL_NAMES,
    TrackerModel,
    load_tracker_models,
    models_path,
    parse_tracker_models,
    tracker_model,
)
from uavcine.util.io import write_json
from uavcine.vision import TRACKER_NAMES


def test_the_shipped_presets_cover_every_tracker_with_intervals_and_a_source() -> None:
    models = load_tracker_models()
    assert set(models) == set(TRACKER_NAMES) == set(TRACKER_MODEL_NAMES) - {"paper"}
    raw = json.loads(models_path().read_text(encoding="utf-8"))
    source = raw["source"]
    # The command that remakes them, the OpenCV version and the seed.
    assert "uavcine calibrate" in source and "--write-models" in source
    assert "OpenCV" in source and "seed" in source
    for name, m in models.items():
        assert m.source == source
        for key in ("slope", "intercept_px", "border_gain"):
            lo, hi = m.ci[key]
            assert lo <= getattr(m, key) <= hi, (name, key)
        # A usable reach at every protocol shot of the 1080-line camera, cut by the border.
        r = np.array([162.0, 364.5, 459.0])
        reach = m.reach_px(r, 1080)
        assert (reach > 0).all() and np.isfinite(reach).all()
        assert (m.reach_px(r, 1080, border_px=30.0) <= reach).all()
        # The cells behind the fit are kept for the record.
        assert raw["cells"][name] and raw["seconds"][name] > 0
    assert radius_model("paper").w == 1.5 and radius_model("csrt") == models["csrt"]


def test_a_fit_round_trips_through_the_written_json(tmp_path: Path) -> None:
    fit = fit_reach("kcf", cell_crossings(synthetic_trials(1.1, 5.0, 0.9), n_boot=40))
    entry = fit.preset()
    payload = {"source": "test", "trackers": {"kcf": entry}}
    path = tmp_path / "models.json"
    write_json(path, payload)
    (back,) = parse_tracker_models(json.loads(path.read_text(encoding="utf-8"))).values()
    expected = fit.model("test")
    # Rounded to 4 digits in the file.
    for key in ("slope", "intercept_px", "border_gain"):
        assert getattr(back, key) == pytest.approx(getattr(expected, key), abs=5e-5)
        assert back.ci[key] == pytest.approx(expected.ci[key], abs=5e-5)
    assert back.cap_px == math.inf and back.source == "test" and back.name == "kcf"
    r = np.array([20.0, 200.0])
    assert back.reach_px(r, CALIBRATION_HEIGHT_PX, 100.0) == pytest.approx(
        fit.predict(r, np.full(2, 100.0)), rel=1e-3
    )


def test_the_writer_is_atomic(tmp_path: Path) -> None:
    path = tmp_path / "models.json"
    write_json(path, {"source": "old", "trackers": {"kcf": {"slope": 1.0}}})
    before = path.read_bytes()
    with pytest.raises(ValueError):  # JSON has no NaN: refused before anything is renamed
        write_json(path, {"source": "new", "trackers": {"kcf": {"slope": math.nan}}})
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["models.json"]  # no temporary left


def test_the_loader_reads_nulls_as_inf_and_names_bad_fields() -> None:
    m = parse_tracker_models(
        {"trackers": {"t": {"slope": 1, "border_gain": None, "ci": {"slope": [0.5, None]}}}}
    )["t"]
    assert m.border_gain == math.inf and m.ci["slope"] == (0.5, math.inf)
    with pytest.raises(ValueError, match=r"trackers\.t\.slope"):
        parse_tracker_models({"trackers": {"t": {"slope": "fast"}}})
    with pytest.raises(ValueError, match="unknown key"):
        parse_tracker_models({"trackers": {"t": {"slope": 1, "reach": 3}}})
    with pytest.raises(ValueError, match="'trackers'"):
        parse_tracker_models({"source": "x"})
    with pytest.raises(ValueError, match="unknown tracker model"):
        tracker_model("goturn")


def test_reach_scales_with_the_resolution_and_the_border() -> None:
    m = TrackerModel("t", slope=1.5, intercept_px=12.0, border_gain=0.8)
    # At 360 lines the model's own numbers; at 1080 lines three times the pixels.
    assert float(m.reach_px(40.0, 360)) == pytest.approx(72.0)
    assert float(m.reach_px(120.0, 1080)) == pytest.approx(216.0)
    assert float(m.reach_px(40.0, 360, border_px=50.0)) == pytest.approx(40.0)
    assert float(m(40.0, 360)) == pytest.approx(72.0)  # centred: b = H / 2 = 180 does not bind

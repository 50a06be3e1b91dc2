"""The names exported by ``uavcine`` exist and the documented entry points work."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

import uavcine

DOCUMENTED = {
    "max_focal_length",
    "MotionType",
    "ShotType",
    "shot_type_for_coverage",
    "focal_length_for_coverage",
}


def test_all_names_exist_and_are_unique():
    assert len(set(uavcine.__all__)) == len(uavcine.__all__)
    missing = [name for name in uavcine.__all__ if not hasattr(uavcine, name)]
    assert missing == []
    assert set(uavcine.__all__) >= DOCUMENTED


def test_star_import_gives_exactly_all():
    namespace: dict[str, object] = {}
    exec("from uavcine import *", namespace)
    assert set(namespace) - {"__builtins__"} == set(uavcine.__all__)


@pytest.mark.parametrize(
    "module",
    [
        f"model.{m}"
        for m in ("camera", "constraints", "feasibility", "geometry", "motions", "shots")
    ],
)
def test_submodule_all_names_exist(module):
    mod = importlib.import_module(f"uavcine.{module}")
    assert [name for name in mod.__all__ if not hasattr(mod, name)] == []


def test_public_functions_are_the_submodule_objects():
    from uavcine.model import constraints, motions, shots

    assert uavcine.max_focal_length is constraints.max_focal_length
    assert uavcine.closed_form_fmax is motions.closed_form_fmax
    assert uavcine.focal_length_for_coverage is shots.focal_length_for_coverage


def test_documented_api():
    f = uavcine.max_focal_length([-30.0, 0, 0], [0, 1.0, 0], fps=30, r_max=100, pixel_size=2.9e-6)
    assert isinstance(f, np.ndarray) and f.shape == ()
    assert float(f) == pytest.approx(0.261, rel=1e-12)  # the docstring example
    with pytest.raises(TypeError):  # fps, r_max, pixel_size are keyword-only
        uavcine.max_focal_length([-30.0, 0, 0], [0, 1.0, 0], 30, 100, 2.9e-6)  # type: ignore[misc]
    assert uavcine.MotionType.parse("orbit") is uavcine.MotionType.ORBIT
    assert [m.value for m in uavcine.MotionType] == [
        "lts",
        "vts",
        "flyover",
        "flyby",
        "chase",
        "orbit",
    ]
    assert uavcine.shot_type_for_coverage(0.5) is uavcine.ShotType.MS
    assert uavcine.ShotType("CU").coverage == 0.85
    f_s = uavcine.focal_length_for_coverage(0.85, 30.0, 1.0)
    assert float(f_s) == pytest.approx(0.85 * 1080 * 2.9e-6 * 30 / 2)
    assert uavcine.__version__ == "0.1.0"

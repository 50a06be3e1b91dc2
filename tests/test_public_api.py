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


#: What an on-board engineer configures FeasibilityMonitor and ShotGovernor with (issue 21).
ONBOARD = {
    "FeasibilityMonitor", "Decision", "ShotGovernor", "GovernedShot", "Camera", "ZENMUSE_Z30",
    "DJI_CAMERAS", "DjiCamera", "dji_camera", "radius_model", "TrackerModel", "tracker_model",
    "AdaptiveRMax", "FixedRMax", "SimulationConfig", "tool_config", "Smoothness", "EnuFrame",
}  # fmt: skip


def test_the_onboard_building_blocks_are_exported():
    assert set(uavcine.__all__) >= ONBOARD
    from uavcine.loop.config import SimulationConfig
    from uavcine.onboard.governor import GovernedShot

    assert uavcine.SimulationConfig is SimulationConfig and uavcine.GovernedShot is GovernedShot
    kcf = uavcine.tracker_model("kcf")
    assert isinstance(kcf, uavcine.TrackerModel) and uavcine.radius_model("kcf") == kcf
    cam = uavcine.dji_camera("mavic_3").camera()
    assert isinstance(cam, uavcine.Camera) and cam.focal_min < cam.focal_max
    assert uavcine.tool_config().rule == "tracker"


def _documented(obj):
    yield obj
    if isinstance(obj, type):
        for name, member in vars(obj).items():
            if not name.startswith("_") and (callable(member) or isinstance(member, property)):
                yield member


def test_public_docstrings_carry_their_own_text():
    # help() shows an object's docstring, not its module's: "(module docstring)" sends the reader
    # nowhere. Every public object and public method says what it needs to itself.
    bad = [
        f"{name}.{getattr(m, '__name__', '')}"
        for name in uavcine.__all__
        for m in _documented(getattr(uavcine, name))
        if "module docstring" in (getattr(m, "__doc__", None) or "")
    ]
    assert bad == []


def test_enu_frame_matches_pymap3d():
    pymap3d = pytest.importorskip("pymap3d")
    rng = np.random.default_rng(7)
    for lat0, lon0, alt0 in ((45.0, 7.0, 200.0), (-33.9, 151.2, 0.0), (89.9, -179.9, 3000.0)):
        frame = uavcine.EnuFrame(lat0, lon0, alt0)
        lat = np.clip(lat0 + rng.normal(0, 0.02, 20), -90, 90)
        lon = lon0 + rng.normal(0, 0.02, 20)
        alt = alt0 + rng.normal(0, 50, 20)
        ref = np.column_stack(pymap3d.geodetic2enu(lat, lon, alt, lat0, lon0, alt0, deg=True))
        got = np.array([frame.enu(a, b, c) for a, b, c in zip(lat, lon, alt, strict=True)])
        np.testing.assert_allclose(got, ref, atol=1e-6)  # 1 um over ~2 km
    assert frame.enu(lat0, lon0, alt0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)
    with pytest.raises(ValueError, match="'lat_deg' must be in \\[-90, 90\\] degrees: 91"):
        uavcine.EnuFrame(91.0, 0.0)


# The modules of uavcine/planning/ before it was split by concern (0.2).
OLD_PLANNING = [
    "decision",
    "fixes",
    "governor",
    "governor_mavlink",
    "governor_online",
    "hindsight",
    "monitor",
    "plan_check",
    "plan_govern",
    "plan_json",
    "plan_sections",
    "plan_shots",
    "plan_target",
    "plans",
    "policies",
    "replay",
    "replay_altitude",
    "replay_checks",
    "replay_govern",
    "replay_grid",
    "replay_motion",
    "replay_output",
    "replay_pointing",
    "replay_tracker",
    "replay_uncertainty",
    "replay_why",
]


def test_old_planning_modules_warn_and_give_the_moved_module(monkeypatch) -> None:
    import uavcine.planning as planning

    assert sorted(planning.MOVED) == sorted(OLD_PLANNING)
    for old, new in planning.MOVED.items():
        monkeypatch.delitem(vars(planning), old, raising=False)
        with pytest.warns(DeprecationWarning, match=rf"uavcine\.planning\.{old} is deprecated: "):
            module = getattr(planning, old)
        assert module is importlib.import_module(f"uavcine.{new}")
    monkeypatch.delitem(vars(planning), "monitor", raising=False)
    with pytest.warns(DeprecationWarning, match="use uavcine.onboard.monitor"):
        from uavcine.planning import monitor
    assert monitor.FeasibilityMonitor is uavcine.FeasibilityMonitor
    with pytest.raises(AttributeError, match=r"'uavcine\.planning' has no attribute 'nothing'"):
        _ = planning.nothing

"""``--scene 3d`` through the other tracker tools: the sweeps' tracker cells (``data.scene``),
``validate-rules`` and ``govern --tracker-truth`` / ``--video``. Each path must build the 3D
renderer (spied on where the tool calls :func:`uavcine.vision.scenes.make_renderer`) and aim the
loop at the cyclist's radius; the sphere default must leave every id, key and file as before."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from clirun import run_cli
from uavcine.experiments import rule_validation as rv
from uavcine.experiments import sweep_cell, tracker_pool
from uavcine.experiments.evaluation import EvaluationConfig
from uavcine.experiments.sweep_spec import SweepError, load_sweep
from uavcine.loop.simulation import SimulationConfig
from uavcine.model.geometry import cam_from_wcs, tcs_from_wcs_rotation
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.report import governor_video
from uavcine.vision import scenes
from uavcine.vision.clip import ClipViews
from uavcine.vision.scene3d import Renderer3D, Scene3D
from uavcine.vision.scene3d.codec import h264_frames
from uavcine.vision.scene3d.meshes import subject_radius

pytest.importorskip("moderngl")

CYCLIST_R = subject_radius("cyclist")


@pytest.fixture
def built(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The scenes the tools' renderers were built for, in order."""
    seen: list[str] = []

    def spy(scene: str, *args: object, **kwargs: object) -> scenes.SceneRenderer:
        seen.append(scene)
        return scenes.make_renderer(scene, *args, **kwargs)  # type: ignore[arg-type]

    for module in (sweep_cell, tracker_pool, governor_video):
        monkeypatch.setattr(module, "make_renderer", spy)
    sweep_cell._renderer.cache_clear()  # a renderer cached by an earlier test is not built
    return seen


# --- Sweeps ----------------------------------------------------------------------------------

SWEEP = """\
seed: 0
data: {{synthetic: 1, duration_s: 2, clips_per_track: 1{scene}}}
fixed: {{track: synthetic, motion: chase, noise_sigma: 0.3, shot: LS, tracker: kcf}}
grid: {{estimator: [paper]}}
"""


def _sweep(tmp_path: Path, scene: str) -> Path:
    path = tmp_path / f"sweep{scene.replace(':', '').replace(' ', '')}.yaml"
    path.write_text(SWEEP.format(scene=scene), encoding="utf-8")
    return path


def test_sweep_tracker_cells_take_the_3d_scene(tmp_path: Path, built: list[str]) -> None:
    (default,) = load_sweep(_sweep(tmp_path, "")).cells
    (sphere,) = load_sweep(_sweep(tmp_path, ", scene: sphere")).cells
    (solid,) = load_sweep(_sweep(tmp_path, ", scene: 3D")).cells
    # The default, written out or not, is the same cell (id and loop) as before the setting.
    assert sphere.cell_id == default.cell_id and sphere.loop == default.loop
    assert default.data.scene == "sphere" and solid.data.scene == "3d"
    assert solid.cell_id != default.cell_id
    assert default.loop is not None and default.loop["target_radius"] == 1.0
    assert solid.loop is not None and solid.loop["target_radius"] == CYCLIST_R
    a, b = sweep_cell.run_cell(default), sweep_cell.run_cell(solid)
    assert built == ["sphere", "3d"]
    assert a["frames"] > 0 and b["frames"] > 0
    assert (a["failures"], a["frames"]) != (b["failures"], b["frames"])


def test_sweep_scene_is_checked_and_a_given_radius_is_kept(tmp_path: Path) -> None:
    with pytest.raises(SweepError, match=r"data\.scene: unknown scene 'cube' \(expected one of"):
        load_sweep(_sweep(tmp_path, ", scene: cube"))
    path = tmp_path / "r.yaml"
    path.write_text(
        SWEEP.format(scene=", scene: 3d") + "loop: {target_radius: 1.5}\n", encoding="utf-8"
    )
    (cell,) = load_sweep(path).cells
    assert cell.loop is not None and cell.loop["target_radius"] == 1.5  # the subject is scaled


# --- Rule validation -------------------------------------------------------------------------

TINY = EvaluationConfig(
    synthetic=1, duration_s=2.0, sigma_sweep=(), motions=(MotionType.LTS,), shots=(ShotType.LS,)
)


def test_rule_validation_tracks_the_3d_scene(tmp_path: Path, built: list[str]) -> None:
    assert rv.validation_config(0).sim == SimulationConfig(dynamics="teleport")
    assert rv.validation_config(0, "3d").sim.target_radius == CYCLIST_R
    cells = rv.cell_inputs(TINY, "kcf", [0.25])
    sphere = rv.track_ground_truth(TINY, cells, cache=tmp_path)
    solid = rv.track_ground_truth(TINY, cells, cache=tmp_path, scene="3d")
    assert built == ["sphere", "3d"]
    # Two cache entries: the scene is part of the key (the sphere's key is the one before it).
    assert len(list(tmp_path.glob("*.npz"))) == 2
    assert sphere[0][0].shape == solid[0][0].shape
    assert not np.array_equal(sphere[0][0] & sphere[0][1], solid[0][0] & solid[0][1])


def test_validate_rules_checks_the_scene(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, "validate-rules", "--scene", "cube")
    assert code == 2 and "--scene: unknown 'cube'" in err and "Traceback" not in err, err


# --- The governor ----------------------------------------------------------------------------

GOVERN = ["govern", "--synthetic", "1", "--duration", "2", "--motion", "chase", "--policy",
          "smooth", "--shot", "MCU", "--clip-seconds", "2"]  # fmt: skip


def test_govern_tracker_truth_on_the_3d_scene(
    capsys: pytest.CaptureFixture[str], built: list[str]
) -> None:
    code, out, _ = run_cli(capsys, *GOVERN, "--tracker-truth", "--json", "-")
    assert code == 0
    sphere = json.loads(out)
    code, out, _ = run_cli(capsys, *GOVERN, "--tracker-truth", "--scene", "3d", "--json", "-")
    assert code == 0
    solid = json.loads(out)
    assert built == ["sphere", "3d"]
    assert "scene" not in sphere and solid["scene"] == "3d"  # the sphere's file as before
    rows = solid["tracker_truth"]["by_policy"]
    assert set(rows) == {"fixed", "smooth"} and all(r["judged_frames"] > 0 for r in rows.values())
    # The loop aims at the cyclist's radius: another geometry, not only other pixels.
    assert solid["scenarios"] != sphere["scenarios"]


def test_govern_video_on_the_3d_scene(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, built: list[str]
) -> None:
    from PIL import Image

    out = tmp_path / "side.gif"
    code, _, err = run_cli(capsys, *GOVERN, "--video", str(out), "--scene", "3d")
    assert code == 0 and "kcf loss rate: fixed" in err, err
    assert built == ["3d"]
    with Image.open(out) as im:
        assert im.size[0] > 3 * im.size[1] and im.n_frames > 10
    code, _, err = run_cli(capsys, *GOVERN, "--scene", "3d")
    assert code == 2 and "--scene needs --video or --tracker-truth" in err, err


# --- H.264 -----------------------------------------------------------------------------------


def test_h264_compression_before_the_tracker() -> None:
    """The 3D scene's clip through libx264 (PyAV): one frame out per frame in, the same bytes
    for the same inputs, more loss at a lower bitrate, and 0 leaves the frames alone."""
    pytest.importorskip("av")

    m = 12
    t = np.arange(m) / 30.0
    tgt = np.stack([100.0 + 8.0 * t, np.full(m, -50.0), np.zeros(m)], axis=-1)
    cam = tgt + np.array([-20.0, -10.0, 10.0])
    rot = np.stack([cam_from_wcs(c, p, 0.0) for c, p in zip(cam, tgt, strict=True)])
    body = np.broadcast_to(tcs_from_wcs_rotation(0.0), (m, 3, 3))
    views = ClipViews(cam, rot, np.full(m, 0.02), tgt, body, 30.0)

    def frames(bitrate: float) -> list[np.ndarray]:
        renderer = Renderer3D(output_size_px=(320, 180), scene=Scene3D(h264_bitrate_bps=bitrate))
        return list(renderer.clip_frames(views))

    raw, high, low = frames(0.0), frames(2e6), frames(1e5)
    assert len(high) == len(low) == m and high[0].shape == raw[0].shape == (180, 320, 3)
    np.testing.assert_array_equal(np.stack(frames(2e6)), np.stack(high))  # deterministic

    def err(xs: list[np.ndarray]) -> float:
        diffs = [np.abs(x.astype(int) - r).mean() for x, r in zip(xs, raw, strict=True)]
        return float(np.mean(diffs))

    assert 0 < err(high) < err(low)
    with pytest.raises(ValueError, match="even frame size: 321 x 180"):
        next(h264_frames([np.zeros((180, 321, 3), np.uint8)], 30.0, 1e6))
    with pytest.raises(ValueError, match="'bitrate_bps' must be > 0"):
        next(h264_frames([], 30.0, 0.0))


# --- Parked cars -----------------------------------------------------------------------------


def test_parked_cars_join_the_clutter_and_leave_the_rest() -> None:
    from uavcine.vision.scene3d.world import clutter_mesh, layout_clutter
    from uavcine.vision.texture import make_ground_texture

    texture = make_ground_texture(0, size_px=256)
    plain = layout_clutter(texture, 3)
    cars = layout_clutter(texture, 3, cars_per_km2=20000.0)
    assert not (plain.kind == 3).any() and (cars.kind == 3).sum() > 10
    others = cars.kind != 3  # the other kinds' draws are untouched by asking for cars
    np.testing.assert_array_equal(cars.position[others], plain.position)
    np.testing.assert_array_equal(cars.size[others], plain.size)
    car = cars.position[cars.kind == 3][0]
    mesh = clutter_mesh(cars, car, 1.0)  # only what stands within 1 m of the car's centre
    assert mesh is not None
    z = mesh.triangles[..., 2]
    assert abs(z.min()) < 0.05  # on its wheels, on the ground
    np.testing.assert_allclose(np.ptp(mesh.triangles[..., :2].reshape(-1, 2), axis=0).max(),
                               4.2, atol=0.05)  # fmt: skip
    with pytest.raises(ValueError, match="'parked_cars_per_km2' must be >= 0"):
        Scene3D(parked_cars_per_km2=-1.0)
    # The default scene parks none: its frames are those from before the option.
    renderer = Renderer3D(output_size_px=(160, 90), scene=Scene3D(parked_cars_per_km2=0.0))
    assert renderer._clutter is not None and not (renderer._clutter.kind == 3).any()

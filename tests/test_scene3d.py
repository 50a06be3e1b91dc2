"""The 3D scene (the ``render`` extra): exact silhouette boxes, determinism, switches that leave
the plain frame, the subject's radius and heading, and the one-line error without the extra."""

from __future__ import annotations

import sys

import cv2
import numpy as np
import pytest

from clirun import run_cli
from uavcine.loop.params import NAMES
from uavcine.model.geometry import cam_from_wcs, tcs_from_wcs_rotation
from uavcine.util.extras import MissingExtraError
from uavcine.vision.clip import ClipViews, Motion
from uavcine.vision.scene3d import SUBJECTS, Renderer3D, Scene3D
from uavcine.vision.scene3d.meshes import POSES_PER_CYCLE, subject_mesh, subject_radius
from uavcine.vision.scenes import SCENES, make_renderer, scene_radius
from uavcine.vision.texture import make_ground_texture

TEXTURE = make_ground_texture(0, size_px=256)
PLAIN = Scene3D(clutter=False, distractor=False, exposure_s=0.0, noise_dn=0.0)


def _view(renderer: Renderer3D, offset: tuple[float, float, float], heading: float = 0.4):
    tgt = np.array([1234.5, -987.6, renderer.ground_below(renderer.subject_radius)])
    cam = tgt + np.asarray(offset)
    return cam, cam_from_wcs(cam, tgt, 0.0), tgt, tcs_from_wcs_rotation(heading)


def _mask_box(mask: np.ndarray) -> np.ndarray:
    x, y, w, h = cv2.boundingRect(mask.astype(np.uint8))
    return np.array([x, y, w, h], float)


@pytest.mark.parametrize("subject", SUBJECTS)
@pytest.mark.parametrize(
    ("offset", "focal"), [((-20.0, -12.0, 8.0), 0.02), ((6.0, 25.0, 30.0), 0.05)]
)
def test_silhouette_box_agrees_with_the_mask(
    subject: str, offset: tuple[float, float, float], focal: float
) -> None:
    renderer = Renderer3D(scene=Scene3D(subject=subject, clutter=False, noise_dn=0.0),
                          texture=TEXTURE)  # fmt: skip
    cam, rot, tgt, body = _view(renderer, offset)
    for phase in (0.0, 1.3):
        frame = renderer.render(cam, rot, focal, tgt, None, target_body_from_wcs=body,
                                target_phase=phase, with_mask=True)  # fmt: skip
        assert frame.visible and frame.mask is not None and frame.mask.sum() > 50
        # Mask pixel i spans [i - 0.5, i + 0.5]; the ROI is in the same convention.
        box = _mask_box(frame.mask)
        roi = frame.roi_clipped  # the long lens frames the car tighter than the image
        lo, hi = roi[:2], roi[:2] + roi[2:]
        assert np.all(np.abs(box[:2] - lo) <= 1.0), (box, roi)
        assert np.all(np.abs(box[:2] + box[2:] - hi) <= 1.0), (box, roi)


def test_same_seed_same_bytes_and_another_seed_differs() -> None:
    scene = Scene3D(distractor=True, seed=3)
    frames = []
    for s in (scene, scene, Scene3D(distractor=True, seed=4)):
        renderer = Renderer3D(scene=s, texture=TEXTURE)
        cam, rot, tgt, body = _view(renderer, (-15.0, -10.0, 6.0))
        motion = Motion(np.array([7.0, 2.0, 0.0]), np.array([0.0, 0.0, 0.4]), np.array([8.0, 0, 0]))
        frame = renderer.render(cam, rot, 0.03, tgt, None, target_body_from_wcs=body,
                                motion=motion, frame_index=5)  # fmt: skip
        frames.append(frame.image)
    assert frames[0].tobytes() == frames[1].tobytes()
    assert frames[0].tobytes() != frames[2].tobytes()


def test_switched_off_artefacts_give_the_plain_frame() -> None:
    plain = Renderer3D(scene=PLAIN, texture=TEXTURE)
    cam, rot, tgt, body = _view(plain, (-18.0, 9.0, 7.0))
    ref = plain.render(cam, rot, 0.03, tgt, None, target_body_from_wcs=body).image
    motion = Motion(np.array([9.0, 0.0, 0.0]), np.array([0.0, 0.1, 0.5]), np.array([9.0, 0, 0]))
    # Exposure 0: the motion changes nothing.
    same = plain.render(cam, rot, 0.03, tgt, None, target_body_from_wcs=body, motion=motion)
    assert same.image.tobytes() == ref.tobytes()
    # A blurring camera without motion, or at rest, gives the plain frame too ...
    blurring = Renderer3D(
        scene=Scene3D(clutter=False, distractor=False, exposure_s=0.02, noise_dn=0.0),
        texture=TEXTURE,
    )
    still = Motion(np.zeros(3), np.zeros(3), np.zeros(3))
    for m in (None, still):
        frame = blurring.render(cam, rot, 0.03, tgt, None, target_body_from_wcs=body, motion=m)
        assert frame.image.tobytes() == ref.tobytes()
    # ... and blurs when it moves (the test could fail).
    moved = blurring.render(cam, rot, 0.03, tgt, None, target_body_from_wcs=body, motion=motion)
    assert moved.image.tobytes() != ref.tobytes()
    # Noise and clutter change the frame; switched off, they do not.
    noisy = Renderer3D(scene=Scene3D(clutter=False, distractor=False, exposure_s=0.0),
                       texture=TEXTURE)  # fmt: skip
    assert noisy.render(cam, rot, 0.03, tgt, None, target_body_from_wcs=body).image.tobytes() != (
        ref.tobytes()
    )


def test_occluders_cover_the_subject_but_not_its_roi() -> None:
    """A dense clutter hides part of the subject from some view; the ROI stays the silhouette's."""
    dense = Scene3D(clutter_density=40.0, distractor=False, exposure_s=0.0, noise_dn=0.0,
                    clearance_m=0.0)  # fmt: skip
    r_dense = Renderer3D(scene=dense, texture=TEXTURE)
    r_plain = Renderer3D(scene=PLAIN, texture=TEXTURE)
    hidden = []
    for k in range(6):
        ang = k * np.pi / 3
        off = (60 * np.cos(ang), 60 * np.sin(ang), 4.0)
        cam, rot, tgt, body = _view(r_dense, off)
        a = r_dense.render(cam, rot, 0.05, tgt, None, target_body_from_wcs=body, with_mask=True)
        b = r_plain.render(cam, rot, 0.05, tgt, None, target_body_from_wcs=body, with_mask=True)
        np.testing.assert_array_equal(a.roi, b.roi)
        assert a.mask is not None and b.mask is not None
        assert not (a.mask & ~b.mask).any()  # occluders only take pixels away
        hidden.append(1 - a.mask.sum() / b.mask.sum())
    assert max(hidden) > 0.2, hidden


def test_clip_rois_are_the_rendered_frames_rois() -> None:
    renderer = Renderer3D(scene=Scene3D(clutter=False, noise_dn=0.0), texture=TEXTURE)
    m = 5
    t = np.arange(m) / 25.0
    target = np.column_stack([100 + 8 * t, 50 + 0 * t, 12.0 + 0 * t])  # altitude 12 m
    cam = target + np.array([-15.0, -8.0, 6.0])
    rot = np.stack([cam_from_wcs(c, p, 0.0) for c, p in zip(cam, target, strict=True)])
    body = tcs_from_wcs_rotation(np.zeros(m))
    views = ClipViews(cam, rot, np.full(m, 0.03), target, body, 25.0)
    rois, visible = renderer.clip_rois(views, renderer.subject_radius)
    frames = list(renderer.clip_frames(views, renderer.subject_radius))
    assert visible.all() and len(frames) == m
    # Each ROI is the box of the subject's pixels in its frame (here by colour, against a plain
    # render of the ground), the pedalling legs included.
    ground_only = Renderer3D(scene=PLAIN, texture=TEXTURE)
    below = ground_only.ground_below(ground_only.subject_radius)
    for i in range(m):
        lift = np.array([0.0, 0.0, target[i, 2] - below])
        bare = ground_only.render(cam[i] - lift, rot[i], 0.03, None)
        diff = np.abs(frames[i].astype(int) - bare.image.astype(int)).max(axis=2) > 40
        box = _mask_box(diff)
        assert np.all(np.abs(box[:2] - rois[i, :2]) <= 2.0), (box, rois[i])


def test_radius_encloses_every_pose_and_the_body_follows_the_heading() -> None:
    for subject in SUBJECTS:
        r = subject_radius(subject)
        for pose in range(0, POSES_PER_CYCLE, 5):
            phase = 2 * np.pi * pose / POSES_PER_CYCLE
            pts = subject_mesh(subject, phase).triangles.reshape(-1, 3)
            assert np.linalg.norm(pts, axis=1).max() <= r + 1e-9
    assert subject_radius("car") > subject_radius("cyclist") > subject_radius("runner") > 0.8
    # The cyclist pedals and the runner strides; a quarter cycle moves the legs by centimetres.
    for subject in ("cyclist", "runner"):
        a, b = (subject_mesh(subject, p).triangles for p in (0.0, np.pi / 2))
        assert a.shape == b.shape and np.abs(a - b).max() > 0.05
    # Heading 90 deg: the cyclist's length lies along north (y), not east.
    renderer = Renderer3D(scene=PLAIN, texture=TEXTURE)
    tgt = np.array([0.0, 0.0, 1.0])
    east = renderer._subject_points(tgt, tcs_from_wcs_rotation(0.0), 1.0, 0.0)
    north = renderer._subject_points(tgt, tcs_from_wcs_rotation(np.pi / 2), 1.0, 0.0)
    assert np.ptp(east[:, 0]) > 1.5 > np.ptp(east[:, 1])
    assert np.ptp(north[:, 1]) > 1.5 > np.ptp(north[:, 0])


def test_scene_names_and_radius() -> None:
    assert NAMES["scene"] == SCENES
    assert scene_radius("sphere", 1.25) == 1.25
    assert scene_radius("3d", 1.0) == (CYCLIST_R := subject_radius("cyclist"))
    assert scene_radius("3d-clouds", 1.0) == scene_radius("3d-rolling", 1.0) == CYCLIST_R
    with pytest.raises(ValueError, match="must be one of sphere, 3d, 3d-clouds, 3d-rolling: 'c"):
        make_renderer("cube", Renderer3D().camera, (64, 36))


def test_without_the_extra_one_line_names_it(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "moderngl", None)
    with pytest.raises(MissingExtraError, match=r"^needs the 'render' extra: .*no module moderngl"):
        make_renderer("3d", Renderer3D().camera, (64, 36))
    for args in (
        ("evaluate", "--ground-truth", "tracker", "--tracker", "kcf", "--scene", "3d"),
        ("calibrate", "--tracker", "kcf", "--scene", "3d"),
    ):
        code, _, err = run_cli(capsys, *args)
        assert code == 2, err
        assert "'render' extra" in err and "moderngl" in err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err


def test_scene_option_is_checked(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, "evaluate", "--scene", "cube")
    assert code == 2 and "--scene: unknown 'cube'" in err, err
    code, _, err = run_cli(capsys, "evaluate", "--scene", "3d")
    assert code == 2 and "--scene needs --ground-truth tracker" in err, err


def test_tracker_ground_truth_on_the_3d_scene_whatever_the_workers() -> None:
    """``evaluate --ground-truth tracker --scene 3d``'s library path: the true ROIs are the
    cyclist's silhouette boxes (not the sphere's), and 1 or 2 processes give the same numbers."""
    import json

    from uavcine.experiments.evaluation import EvaluationConfig
    from uavcine.experiments.tracker_eval import run_tracker_evaluation
    from uavcine.loop.simulation import SimulationConfig
    from uavcine.model.motions import MotionType
    from uavcine.model.shots import ShotType

    config = EvaluationConfig(
        tracks=(), synthetic=1, duration_s=2.0, motions=(MotionType.LTS, MotionType.CHASE),
        shots=(ShotType.LS,), sigma_sweep=(), noise_sigma=0.25,
        sim=SimulationConfig(target_radius=subject_radius("cyclist")),
    )  # fmt: skip
    size = (320, 180)
    one = run_tracker_evaluation(config, "kcf", render_size=size, scene="3d", keep_video=True)
    two = run_tracker_evaluation(config, "kcf", render_size=size, scene="3d", workers=2)
    assert json.dumps(one.to_json(), sort_keys=True) == json.dumps(two.to_json(), sort_keys=True)
    sphere = run_tracker_evaluation(config, "kcf", render_size=size, keep_video=True)
    assert one.video is not None and sphere.video is not None
    truth_3d, truth_sphere = one.video.cell.true_roi_px, sphere.video.cell.true_roi_px
    seen = np.isfinite(truth_3d).all(axis=-1) & np.isfinite(truth_sphere).all(axis=-1)
    assert seen.any()
    # The cyclist is narrower than its enclosing sphere: its boxes are thinner.
    assert (truth_3d[seen][:, 2] < truth_sphere[seen][:, 2]).mean() > 0.5

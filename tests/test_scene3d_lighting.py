"""Lighting changes of the 3D scene (``Scene3D.lighting``): off is the frame of before, clouds
dim the frame as the shading model says, the shadows follow the sun, same seed same bytes."""

from __future__ import annotations

import hashlib
from dataclasses import replace

import numpy as np
import pytest

from uavcine.model.geometry import cam_from_wcs, tcs_from_wcs_rotation
from uavcine.vision.clip import ClipViews
from uavcine.vision.render import AMBIENT, SUN_WCS
from uavcine.vision.scene3d import PRESETS, Renderer3D, Scene3D
from uavcine.vision.scene3d.lighting import CLOUDS, Lighting, cloud_cover, sun_light
from uavcine.vision.texture import make_ground_texture

TEXTURE = make_ground_texture(0, size_px=256)
PLAIN = Scene3D(clutter=False, shadows=False, exposure_s=0.0, noise_dn=0.0)
SUN = np.asarray(SUN_WCS, float) / np.linalg.norm(SUN_WCS)
F = 0.03  # [m]: the runner and its shadow over ~80 px of 320


def _clip(n: int = 4, fps: float = 25.0) -> ClipViews:
    t = np.arange(n) / fps
    tgt = np.column_stack([100 + 8 * t, np.full(n, 20.0), np.full(n, 0.9)])
    cam = tgt + np.array([-14.0, -9.0, 6.0])
    rot = cam_from_wcs(cam, tgt, np.zeros(n))
    return ClipViews(cam, rot, np.full(n, 0.02), tgt, tcs_from_wcs_rotation(np.zeros(n)), fps)


def _frames(scene: Scene3D, views: ClipViews, size: tuple[int, int] = (160, 90)) -> list:
    renderer = Renderer3D(output_size_px=size, scene=scene, texture=TEXTURE)
    return list(renderer.clip_frames(views, renderer.subject_radius))


def test_lighting_off_is_the_frame_of_before() -> None:
    """The default scene (lighting None) renders the bytes of the base commit f02e4e6 (SHA-256
    recorded there with this clip on Mesa 22.3.6 llvmpipe), and lighting without clouds or drift
    renders the same bytes as None."""
    scene = Scene3D(distractor=True)
    frames = _frames(scene, _clip())
    digest = hashlib.sha256(b"".join(f.tobytes() for f in frames)).hexdigest()
    assert digest == "732de49371636425644f5bcbc2bee936cd36b6b75cc533a7cde0059da14862c1"
    still = _frames(replace(scene, lighting=Lighting(clouds_per_min=0.0)), _clip())
    assert b"".join(f.tobytes() for f in still) == b"".join(f.tobytes() for f in frames)


def test_clouds_dim_the_ground_as_the_shading_model_says() -> None:
    """Ground seen from above, no shadow: the mean of a frame at time t over the clear one is
    (a(t) + g(t) s_z) / (A + (1 - A) s_z) (lambert of the flat ground = s_z), with a and g of
    an independent copy of the cloud model's formulas from the cover c(t)."""
    lighting = Lighting(clouds_per_min=6.0, cloud_s=4.0, depth=0.8, ambient_gain=1.2)
    times = np.arange(0.0, 60.0, 0.25)
    cover = cloud_cover(lighting, times, seed=0)
    assert cover.max() > 0.95 and cover.min() == 0.0  # a cloud's core and a clear sky
    picks = [int(np.argmin(cover)), int(np.argmax(cover)), int(np.argmin(np.abs(cover - 0.5)))]
    renderer = Renderer3D(output_size_px=(160, 90), scene=replace(PLAIN, lighting=lighting),
                          texture=TEXTURE)  # fmt: skip
    cam = np.array([50.0, 30.0, 30.0])
    rot = cam_from_wcs(cam, np.array([55.0, 30.0, 0.0]), 0.0)
    means = [
        renderer.render(cam, rot, 0.01, None, time_s=float(times[i])).image.astype(float).mean()
        for i in picks
    ]
    for i, mean in zip(picks[1:], means[1:], strict=True):
        c = cover[i]
        a = AMBIENT * (1 + (1.2 - 1) * c)
        g = (1 - AMBIENT) * (1 - 0.8 * c)
        want = (a + g * SUN[2]) / (AMBIENT + (1 - AMBIENT) * SUN[2])
        assert mean / means[0] == pytest.approx(want, rel=0.01), (c, mean, means[0])
    assert means[1] < 0.75 * means[0]  # the core of the cloud: a clearly darker frame


def test_shadows_follow_the_sun() -> None:
    """With the sun's azimuth drifting 9 deg/s, the subject's shadow (the pixels the shadow map
    darkens) lies away from the sun in the image at t = 0 and, turned by 90 deg, at t = 10 s."""
    lighting = Lighting(clouds_per_min=0.0, sun_drift_deg_per_s=(9.0, 0.0))
    lit = Renderer3D(output_size_px=(320, 180), scene=replace(PLAIN, shadows=True,
                     lighting=lighting, subject="runner"), texture=TEXTURE)  # fmt: skip
    flat = Renderer3D(output_size_px=(320, 180), scene=replace(PLAIN, lighting=lighting,
                      subject="runner"), texture=TEXTURE)  # fmt: skip
    tgt = np.array([40.0, 60.0, lit.ground_below(lit.subject_radius)])
    cam = tgt + np.array([-3.0, -2.0, 30.0])
    rot = cam_from_wcs(cam, tgt, 0.0)
    k = lit.intrinsics(F)

    def px(p: np.ndarray) -> np.ndarray:
        c = rot @ (p - cam)
        return np.array([k[0, 0] * c[0] / c[2] + k[0, 2], k[1, 1] * c[1] / c[2] + k[1, 2]])

    angles = []
    for t in (0.0, 10.0):
        kw = {"target_body_from_wcs": np.eye(3), "time_s": t}
        a = lit.render(cam, rot, F, tgt, None, with_mask=True, **kw)
        b = flat.render(cam, rot, F, tgt, None, **kw).image
        assert a.mask is not None
        dark = (b.astype(int) - a.image.astype(int)).sum(axis=-1) > 30
        dark &= ~a.mask
        assert dark.sum() > 200
        v, u = np.nonzero(dark)
        got = np.array([u.mean(), v.mean()]) - px(tgt * [1, 1, 0])
        sun = sun_light(lighting, [t], SUN, AMBIENT, 0).sun[0]
        away = -sun[:2] / np.linalg.norm(sun[:2])
        want = px(np.array([*(tgt[:2] + away), 0.0])) - px(tgt * [1, 1, 0])
        cos = got @ want / np.linalg.norm(got) / np.linalg.norm(want)
        assert cos > np.cos(np.radians(10)), (t, got, want)
        angles.append(np.arctan2(got[1], got[0]))
    turn = np.degrees(np.angle(np.exp(1j * (angles[1] - angles[0]))))
    assert abs(turn + 90) < 10, turn  # the azimuth grows anticlockwise seen from above; v is down


def test_same_seed_same_clouds_and_bytes() -> None:
    views = _clip(6)
    scene = replace(PLAIN, lighting=Lighting(clouds_per_min=30.0, cloud_s=0.1), seed=2)
    one, two = _frames(scene, views), _frames(scene, views)
    assert b"".join(f.tobytes() for f in one) == b"".join(f.tobytes() for f in two)
    t = np.linspace(0, 120, 2401)
    assert np.array_equal(cloud_cover(CLOUDS, t, 2), cloud_cover(CLOUDS, t, 2))
    assert not np.array_equal(cloud_cover(CLOUDS, t, 2), cloud_cover(CLOUDS, t, 3))
    # The preset's rate: 4 passages a minute of 5 s each cover the sun a fraction
    # 1 - exp(-4/60 * 5) ~ 0.28 of the time (the Poisson process), within sampling error.
    long = np.linspace(0, 3600, 72001)
    share = float((cloud_cover(CLOUDS, long, 0) > 0).mean())
    assert share == pytest.approx(1 - np.exp(-4 / 60 * 5), abs=0.05)


def test_clouds_preset_is_a_scene_name_and_bad_lighting_is_named() -> None:
    assert PRESETS["3d-clouds"].lighting == CLOUDS and PRESETS["3d"].lighting is None
    with pytest.raises(ValueError, match="'depth' must be in"):
        Lighting(depth=1.5)
    with pytest.raises(ValueError, match="'cloud_s' must be in"):
        Lighting(cloud_s=0.0)

"""Which scene a tool renders: the sphere (the default, fast) or the 3D scene (the ``render``
extra), behind one interface (docs/scenes.md).

A tool takes ``--scene sphere|3d`` (the name is checked against :data:`uavcine.loop.params.NAMES`
``["scene"]``) and builds its renderer with :func:`make_renderer`; both renderers have
``render`` (one view), ``clip_rois`` (the true ROIs of a clip, vectorised), ``clip_frames`` (its
frames, lazily), ``ground_below``, ``intrinsics``, ``output_size_px`` and ``pixel_size``.
:func:`scene_radius` is the target radius R_t the loop should aim with: the sphere's R_t as
given, the 3D subject's enclosing radius from its mesh (no OpenGL needed).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavcine.model.camera import Camera
from uavcine.util.extras import require
from uavcine.util.validation import FloatArray
from uavcine.vision.clip import ClipViews
from uavcine.vision.render import RenderedFrame, Renderer
from uavcine.vision.scene3d import PRESETS, Renderer3D
from uavcine.vision.scene3d.meshes import subject_radius

__all__ = ["SCENES", "SceneRenderer", "make_renderer", "scene_radius"]

#: The scenes :func:`make_renderer` builds (the registry of the names is
#: :data:`uavcine.loop.params.SCENES`, a layer this one does not import; a test keeps them equal).
SCENES: tuple[str, ...] = ("sphere", *PRESETS)


class SceneRenderer(Protocol):
    """What the tools use of a renderer (module notes)."""

    output_size_px: tuple[int, int]

    def intrinsics(self, focal_length: float) -> FloatArray: ...

    def render(
        self,
        camera_position: ArrayLike,
        cam_from_wcs: ArrayLike,
        focal_length: float,
        target_position: ArrayLike | None,
        target_radius: float = 1.0,
        *,
        target_body_from_wcs: ArrayLike | None = None,
        with_mask: bool = False,
    ) -> RenderedFrame: ...

    def ground_below(self, target_radius: float) -> float: ...

    def clip_rois(
        self, views: ClipViews, target_radius: float
    ) -> tuple[FloatArray, NDArray[np.bool_]]: ...

    def clip_frames(
        self, views: ClipViews, target_radius: float
    ) -> Iterator[NDArray[np.uint8]]: ...


def make_renderer(
    scene: str, camera: Camera, output_size_px: tuple[int, int], *, seed: int = 0
) -> SceneRenderer:
    """The renderer of ``scene`` (one of :data:`SCENES`) for ``camera`` at (W, H) [px].

    ``3d`` builds :class:`uavcine.vision.scene3d.Renderer3D` with its default
    :class:`~uavcine.vision.scene3d.Scene3D` (a cyclist, clutter, shadows, blur and noise) and
    ``seed``, the other 3D names their :data:`~uavcine.vision.scene3d.PRESETS`; without the
    ``render`` extra it raises :class:`uavcine.util.extras.MissingExtraError` naming it.
    """
    if scene == "sphere":
        return Renderer(camera, output_size_px, seed=seed)
    if scene in PRESETS:
        with require("render"):
            import moderngl  # noqa: F401  (fail here, with the extra's name, not at frame 1)
        return Renderer3D(camera, output_size_px, scene=replace(PRESETS[scene], seed=seed))
    raise ValueError(f"'scene' must be one of {', '.join(SCENES)}: {scene!r}")


def scene_radius(scene: str, target_radius: float) -> float:
    """R_t [m] the loop aims with in ``scene``: ``target_radius`` for the sphere, the 3D
    subject's enclosing radius (:func:`uavcine.vision.scene3d.meshes.subject_radius`) for the
    3D scenes."""
    if scene == "sphere":
        return float(target_radius)
    if scene in PRESETS:
        return subject_radius(PRESETS[scene].subject)
    raise ValueError(f"'scene' must be one of {', '.join(SCENES)}: {scene!r}")

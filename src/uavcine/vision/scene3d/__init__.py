"""The 3D scene (the ``render`` extra): procedural subjects, clutter, a sun with shadows and the
camera's artefacts, rasterised by moderngl on Mesa's EGL (docs/scenes.md).

* :mod:`~uavcine.vision.scene3d.meshes`: the subjects and the primitives (numpy only; the
  subject's radius needs no OpenGL).
* :mod:`~uavcine.vision.scene3d.world`: the clutter's layout.
* :mod:`~uavcine.vision.scene3d.scene`: :class:`Scene3D`, the scene's parameters, and the
  named :data:`PRESETS` the tools take.
* :mod:`~uavcine.vision.scene3d.lighting`: lighting changes over a clip (clouds, the sun's
  drift).
* :mod:`~uavcine.vision.scene3d.gl`: the context, shaders and projections.
* :mod:`~uavcine.vision.scene3d.draw`: the GL objects, the shadow pass and a sub-frame's draw.
* :mod:`~uavcine.vision.scene3d.artefacts`: the motion blur's sub-frames and the sensor noise
  (H.264: :mod:`~uavcine.vision.scene3d.codec`).
* :mod:`~uavcine.vision.scene3d.render3d`: :class:`Renderer3D`, the sphere renderer's interface.
"""

from uavcine.vision.scene3d.meshes import SUBJECTS, subject_radius
from uavcine.vision.scene3d.render3d import Renderer3D
from uavcine.vision.scene3d.scene import PRESETS, Scene3D

__all__ = ["PRESETS", "SUBJECTS", "Renderer3D", "Scene3D", "subject_radius"]

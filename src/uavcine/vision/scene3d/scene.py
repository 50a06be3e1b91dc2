"""What the 3D scene holds and how the camera records it: :class:`Scene3D`, the one schema of the
scene's parameters (field, default and bounds), which :class:`~uavcine.vision.scene3d.render3d.
Renderer3D` renders (docs/scenes.md)."""

from __future__ import annotations

from dataclasses import dataclass

from uavcine.vision.scene3d.lighting import CLOUDS, Lighting
from uavcine.vision.scene3d.meshes import DEFAULT_SUBJECT, SUBJECTS

__all__ = ["PRESETS", "Scene3D"]


@dataclass(frozen=True, slots=True)
class Scene3D:
    """What the 3D scene holds and how the camera records it (module notes).

    Attributes
    ----------
    subject : str
        One of :data:`~uavcine.vision.scene3d.meshes.SUBJECTS`.
    clutter : bool
        Trees, poles and buildings (occluders).
    clutter_density : float
        Scale of :data:`~uavcine.vision.scene3d.world.DENSITY_PER_KM2`.
    parked_cars_per_km2 : float
        Parked cars (the car subject's mesh) among the clutter [1/km^2]; 0: none.
    clutter_radius_m : float
        Clutter is drawn within this distance of the subject [m].
    clearance_m : float
        Clutter keeps this far from the subject's path [m].
    shadows : bool
        The sun's shadow map (a square of 2 ``shadow_extent_m`` around the subject).
    shadow_extent_m : float
        Half side of the shadow map's square [m].
    distractor : bool
        A look-alike subject beside the target.
    distractor_offset_m : (float, float)
        Its offset in the target's body frame (forward, left) [m].
    exposure_s : float
        Exposure time of the motion blur [s]; 0: no blur.
    blur_samples : int
        Sub-frames over the exposure (odd).
    noise_dn : float
        Sensor noise sigma [DN]; 0: none.
    readout_s : float
        Rolling shutter: the rows are exposed top to bottom over this readout time [s], centred
        on the frame's time (:func:`~uavcine.vision.scene3d.artefacts.shutter_bands`; a consumer
        drone's camera: ~0.02-0.03 s); 0: a global shutter.
    shutter_slices : int
        Bands of rows the readout is rendered in, each at its middle row's time (>= 1).
    lighting : Lighting, optional
        Lighting changes over a clip (:mod:`uavcine.vision.scene3d.lighting`: clouds passing
        in front of the sun, its drift); None: the sun and sky fixed (the frames as before).
    h264_bitrate_bps : float
        H.264 compression of a clip's frames at this bitrate [bit/s] before the tracker sees
        them (:func:`uavcine.vision.scene3d.codec.h264_frames`; ``clip_frames`` only: a single
        ``render`` is one uncompressed view); 0: none.
    seed : int
        Seed of the clutter layout, the ground texture and the noise.
    """

    subject: str = DEFAULT_SUBJECT
    clutter: bool = True
    clutter_density: float = 1.0
    parked_cars_per_km2: float = 0.0
    clutter_radius_m: float = 250.0
    clearance_m: float = 3.0
    shadows: bool = True
    shadow_extent_m: float = 30.0
    distractor: bool = False
    distractor_offset_m: tuple[float, float] = (-3.0, 2.0)
    exposure_s: float = 0.01
    blur_samples: int = 3
    noise_dn: float = 2.0
    readout_s: float = 0.0
    shutter_slices: int = 8
    lighting: Lighting | None = None
    h264_bitrate_bps: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.subject not in SUBJECTS:
            raise ValueError(f"'subject' must be one of {', '.join(SUBJECTS)}: {self.subject!r}")
        names = ("exposure_s", "noise_dn", "clutter_density", "h264_bitrate_bps",
                 "parked_cars_per_km2", "readout_s")  # fmt: skip
        for name in names:
            if not getattr(self, name) >= 0:
                raise ValueError(f"'{name}' must be >= 0: {getattr(self, name)}")
        if self.shutter_slices < 1:
            raise ValueError(f"'shutter_slices' must be an integer >= 1: {self.shutter_slices}")
        if self.blur_samples < 1 or self.blur_samples % 2 == 0:
            raise ValueError(f"'blur_samples' must be an odd integer >= 1: {self.blur_samples}")


#: The 3D scenes the tools name (``--scene``; :data:`uavcine.loop.params.NAMES` ``["scene"]``
#: after the sphere): the default scene, the same under clouds passing in front of the sun
#: (:data:`~uavcine.vision.scene3d.lighting.CLOUDS`), and through a rolling shutter read out in
#: 25 ms (a consumer drone's camera). The tools replace the seed.
PRESETS: dict[str, Scene3D] = {
    "3d": Scene3D(),
    "3d-clouds": Scene3D(lighting=CLOUDS),
    "3d-rolling": Scene3D(readout_s=0.025),
}

"""Procedural meshes of the 3D scene: primitives, the four subjects (cyclist, runner, car, boat)
and the clutter (trees, poles, buildings). Pure numpy, no OpenGL: the subject's radius for f_s
is known without the ``render`` extra.

A mesh is a triangle soup (:class:`Mesh`): flat-shaded, each triangle with its own colour and
texture strength. Normals are not stored: the shader takes the face normal from the screen-space
derivatives and turns it towards the camera, so the winding of the triangles does not matter.

Body frame of a subject (as :func:`uavcine.model.geometry.tcs_from_wcs_rotation` of the heading):
x forward, y left, z up [m]. A subject's mesh is built with its ground contact at z = 0 and then
shifted so that its *reference point* (the target position the loop films) is the centre of its
axis-aligned bounding box; the ground is ``half_height`` below that point.

Radius for f_s
--------------
r is the radius of the sphere about the reference point that encloses every vertex of the mesh,
over a whole gait or pedalling cycle (:func:`subject_radius`): the sphere renderer's R_t is the
radius of the same enclosing sphere, so f_s, the coverage and R_max keep their meaning. The ROI is
the mesh's exact silhouette box (:mod:`uavcine.vision.scene3d.render3d`), which for an elongated
subject is smaller than the sphere's: the coverage the loop aims at is an upper bound.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cache
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavcine.util.validation import FloatArray

__all__ = [
    "CYCLE_M",
    "DEFAULT_SUBJECT",
    "POSES_PER_CYCLE",
    "SUBJECTS",
    "Mesh",
    "Subject",
    "box",
    "concat",
    "cone",
    "phases",
    "sphere",
    "subject_half_height",
    "subject_mesh",
    "subject_radius",
    "tube",
]

Subject = Literal["cyclist", "runner", "car", "boat"]
#: The subjects, by name.
SUBJECTS: tuple[str, ...] = ("cyclist", "runner", "car", "boat")
#: The subject of ``--scene 3d``.
DEFAULT_SUBJECT = "cyclist"


class Mesh(NamedTuple):
    """A triangle soup.

    Attributes
    ----------
    triangles : ndarray, shape (T, 3, 3)
        Vertex positions [m] in the mesh's frame.
    colour : ndarray, shape (T, 3)
        BGR colour of each triangle [0-1].
    texture : ndarray, shape (T,)
        Strength of the body-fixed checker on each triangle [0-1] (0: plain colour).
    """

    triangles: FloatArray
    colour: FloatArray
    texture: FloatArray

    def moved(self, rotation: FloatArray, offset: FloatArray) -> Mesh:
        """The mesh with each vertex v at ``rotation @ v + offset``."""
        tri = self.triangles @ np.asarray(rotation).T + np.asarray(offset)
        return Mesh(tri, self.colour, self.texture)


def _v(*xyz: float) -> FloatArray:
    return np.array(xyz, dtype=float)


def _mesh(tri: FloatArray, bgr: ArrayLike, texture: float) -> Mesh:
    n = tri.shape[0]
    colour = np.broadcast_to(np.asarray(bgr, float) / 255.0, (n, 3)).copy()
    return Mesh(tri, colour, np.full(n, float(texture)))


def concat(meshes: Sequence[Mesh]) -> Mesh:
    """One mesh of several."""
    return Mesh(
        np.concatenate([m.triangles for m in meshes]),
        np.concatenate([m.colour for m in meshes]),
        np.concatenate([m.texture for m in meshes]),
    )


def _quads(corners: FloatArray, faces: Sequence[tuple[int, int, int, int]]) -> FloatArray:
    f = np.asarray(faces)
    return np.concatenate([corners[f[:, [0, 1, 2]]], corners[f[:, [0, 2, 3]]]])


_BOX_FACES = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))


def box(lo: ArrayLike, hi: ArrayLike, bgr: ArrayLike, texture: float = 0.0) -> Mesh:
    """An axis-aligned box from corner ``lo`` to corner ``hi`` [m] (12 triangles)."""
    a, b = np.asarray(lo, float), np.asarray(hi, float)
    bits = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], float)
    return _mesh(_quads(a + bits * (b - a), _BOX_FACES), bgr, texture)


def _frame(axis: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors orthogonal to ``axis`` and to each other."""
    a = axis / np.linalg.norm(axis)
    ref = np.array([0.0, 0.0, 1.0]) if abs(a[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    u = np.cross(a, ref)
    u /= np.linalg.norm(u)
    return u, np.cross(a, u)


def tube(
    p: ArrayLike,
    q: ArrayLike,
    radius: float,
    bgr: ArrayLike,
    texture: float = 0.0,
    sides: int = 8,
) -> Mesh:
    """A closed prism of ``sides`` sides and circumradius ``radius`` from point p to point q."""
    p0, p1 = np.asarray(p, float), np.asarray(q, float)
    u, v = _frame(p1 - p0)
    ang = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    ring = radius * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v)
    a, b = p0 + ring, p1 + ring
    nxt = np.roll(np.arange(sides), -1)
    side = np.concatenate(
        [np.stack([a, b, b[nxt]], 1), np.stack([a, b[nxt], a[nxt]], 1)]
    )  # (2 sides, 3, 3)
    cap0 = np.stack([np.broadcast_to(p0, a.shape), a, a[nxt]], 1)
    cap1 = np.stack([np.broadcast_to(p1, b.shape), b, b[nxt]], 1)
    return _mesh(np.concatenate([side, cap0, cap1]), bgr, texture)


def cone(
    base: ArrayLike,
    height: float,
    radius: float,
    bgr: ArrayLike,
    texture: float = 0.0,
    sides: int = 8,
) -> Mesh:
    """A closed cone of ``sides`` sides standing on ``base`` (vertical axis)."""
    c = np.asarray(base, float)
    ang = np.linspace(0, 2 * np.pi, sides, endpoint=False)
    ring = c + radius * np.stack([np.cos(ang), np.sin(ang), np.zeros(sides)], 1)
    nxt = np.roll(np.arange(sides), -1)
    apex = np.broadcast_to(c + _v(0.0, 0.0, height), ring.shape)
    bottom = np.broadcast_to(c, ring.shape)
    tri = np.concatenate(
        [np.stack([apex, ring, ring[nxt]], 1), np.stack([bottom, ring, ring[nxt]], 1)]
    )
    return _mesh(tri, bgr, texture)


def sphere(
    centre: ArrayLike, radius: float, bgr: ArrayLike, texture: float = 0.0, n: int = 6
) -> Mesh:
    """A UV sphere of ``n`` latitude bands and 2n longitude sectors."""
    c = np.asarray(centre, float)
    lat = np.linspace(0, np.pi, n + 1)
    lon = np.linspace(0, 2 * np.pi, 2 * n + 1)
    pts = np.stack(
        [
            np.sin(lat)[:, None] * np.cos(lon)[None, :],
            np.sin(lat)[:, None] * np.sin(lon)[None, :],
            np.broadcast_to(np.cos(lat)[:, None], (n + 1, 2 * n + 1)),
        ],
        -1,
    )
    p = c + radius * pts
    a, b, cc, d = p[:-1, :-1], p[1:, :-1], p[1:, 1:], p[:-1, 1:]
    tri = np.concatenate([np.stack([a, b, cc], -2), np.stack([a, cc, d], -2)]).reshape(-1, 3, 3)
    return _mesh(tri, bgr, texture)


def _wheel(centre: FloatArray, radius: float, bgr: ArrayLike) -> Mesh:
    """A bicycle wheel in the body's xz plane: a rim of 12 tubes and two spokes."""
    ang = np.linspace(0, 2 * np.pi, 13)
    rim = centre + radius * np.stack([np.cos(ang), np.zeros(13), np.sin(ang)], 1)
    parts = [tube(rim[i], rim[i + 1], 0.022, bgr, sides=4) for i in range(12)]
    for k in (0, 3):
        parts.append(tube(rim[k], rim[k + 6], 0.008, (160, 160, 160), sides=3))
    return concat(parts)


def _leg(
    hip: FloatArray, foot: FloatArray, thigh: float, shin: float, forward: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Knee position of a two-link leg from hip to foot, bending towards ``forward``; the foot
    is pulled in to reach if too far. Returns (knee, foot)."""
    d = foot - hip
    dist = float(np.linalg.norm(d))
    reach = thigh + shin - 1e-6
    if dist > reach:
        foot = hip + d * (reach / dist)
        d, dist = foot - hip, reach
    axis = d / dist
    # Law of cosines: distance along the hip-foot line to the knee's foot point.
    along = (thigh**2 - shin**2 + dist**2) / (2 * dist)
    side = math.sqrt(max(thigh**2 - along**2, 0.0))
    bend = forward - np.dot(forward, axis) * axis
    bend /= np.linalg.norm(bend)
    return hip + along * axis + side * bend, foot


SKIN = (120, 160, 220)


def _cyclist(phase: float) -> Mesh:
    """A rider on a road bicycle, crank angle ``phase`` [rad] (contact at z = 0)."""
    frame_c, tyre = (200, 90, 30), (30, 30, 30)
    rear, front = np.array([-0.5, 0.0, 0.34]), np.array([0.52, 0.0, 0.34])
    bb, seat, head = _v(0.0, 0.0, 0.3), _v(-0.15, 0, 0.88), _v(0.4, 0, 0.86)
    parts = [_wheel(rear, 0.34, tyre), _wheel(front, 0.34, tyre)]
    for a, b in ((rear, bb), (rear, seat), (bb, seat), (bb, head), (seat, head), (head, front)):
        parts.append(tube(a, b, 0.025, frame_c, sides=4))
    parts.append(
        tube(head + _v(0, -0.21, 0.1), head + _v(0, 0.21, 0.1), 0.02, (40, 40, 40), sides=4)
    )
    hip = np.array([-0.14, 0.0, 0.98])
    shoulder = np.array([0.28, 0.0, 1.42])
    jersey, shorts = (40, 40, 210), (30, 30, 30)
    parts.append(tube(hip, shoulder, 0.16, jersey, texture=1.0, sides=6))
    parts.append(sphere(shoulder + _v(0.12, 0, 0.2), 0.125, (240, 240, 240), texture=0.6, n=4))
    for s in (1.0, -1.0):
        grip = head + _v(0.05, 0.2 * s, 0.1)
        sh = shoulder + _v(0, 0.18 * s, 0)
        elbow, _ = _leg(sh, grip, 0.32, 0.3, np.array([0.0, 0.0, 1.0]))
        parts += [tube(sh, elbow, 0.05, jersey, 1.0, 5), tube(elbow, grip, 0.04, SKIN, 0, 5)]
        ang = phase + (0.0 if s > 0 else np.pi)
        pedal = bb + _v(0.17 * math.cos(ang), 0.1 * s, 0.17 * math.sin(ang))
        h = hip + _v(0, 0.1 * s, 0)
        knee, foot = _leg(h, pedal, 0.46, 0.46, np.array([1.0, 0.0, 0.0]))
        parts += [tube(h, knee, 0.075, shorts, 0, 6), tube(knee, foot, 0.055, SKIN, 0, 5)]
        parts.append(tube(bb, pedal, 0.015, (90, 90, 90), sides=3))
    return concat(parts)


def _runner(phase: float) -> Mesh:
    """A runner in mid-stride, gait phase ``phase`` [rad] (contact at z = 0)."""
    shirt, shorts = (60, 170, 40), (120, 40, 30)
    hip = np.array([0.0, 0.0, 0.95 + 0.03 * math.cos(2 * phase)])
    shoulder = hip + _v(0.08, 0.0, 0.5)
    parts = [
        tube(hip, shoulder, 0.15, shirt, texture=1.0, sides=6),
        sphere(shoulder + _v(0.03, 0, 0.2), 0.11, SKIN, n=4),
    ]
    for s in (1.0, -1.0):
        swing = math.sin(phase + (0.0 if s > 0 else np.pi))
        h = hip + _v(0, 0.1 * s, 0)
        # The thigh swings +-30 deg; the knee folds most when the leg passes under the body
        # going forward (swing phase).
        thigh_ang = 0.5 * swing
        knee = h + 0.46 * np.array([math.sin(thigh_ang), 0, -math.cos(thigh_ang)])
        fold = 0.2 + 0.9 * max(0.0, math.cos(phase + (0.0 if s > 0 else np.pi)))
        shin_ang = thigh_ang - fold
        foot = knee + 0.47 * np.array([math.sin(shin_ang), 0, -math.cos(shin_ang)])
        parts += [tube(h, knee, 0.075, shorts, 0, 6), tube(knee, foot, 0.055, SKIN, 0, 5)]
        parts.append(
            box(foot + _v(-0.05, -0.05, -0.03), foot + _v(0.15, 0.05, 0.04), (250, 250, 250))
        )
        arm = -0.6 * swing
        sh = shoulder + _v(0, 0.2 * s, -0.03)
        elbow = sh + 0.3 * np.array([math.sin(arm), 0, -math.cos(arm)])
        hand = elbow + 0.27 * np.array([math.cos(arm) * 0.8, 0, 0.6])
        parts += [tube(sh, elbow, 0.05, shirt, 1.0, 5), tube(elbow, hand, 0.04, SKIN, 0, 5)]
    return concat(parts)


def _car() -> Mesh:
    """A hatchback 4.2 m long (contact at z = 0)."""
    paint, glass, tyre = (40, 40, 180), (60, 45, 35), (25, 25, 25)
    parts = [
        box([-2.1, -0.88, 0.3], [2.1, 0.88, 0.95], paint, texture=0.5),
        box([-1.5, -0.8, 0.95], [0.9, 0.8, 1.45], glass),
        box([-1.45, -0.7, 1.45], [0.85, 0.7, 1.5], paint, texture=0.5),
    ]
    for x in (-1.35, 1.35):
        for y in (-0.8, 0.8):
            parts.append(tube([x, y - 0.12, 0.32], [x, y + 0.12, 0.32], 0.32, tyre, sides=10))
    return concat(parts)


def _boat() -> Mesh:
    """A motor launch 5.5 m long with a pointed bow (contact at z = 0)."""
    hull, deck, cabin = (230, 230, 230), (60, 110, 160), (150, 60, 30)
    # Hull: a prism over a pentagon (square stern, pointed bow), bottom narrower than the deck.
    top = np.array([[-2.5, -1.0], [1.5, -1.0], [3.0, 0.0], [1.5, 1.0], [-2.5, 1.0]])
    bottom = top * [0.95, 0.6] + [0.1, 0.0]
    up = np.column_stack([top, np.full(5, 0.9)])
    lo = np.column_stack([bottom, np.zeros(5)])
    nxt = np.roll(np.arange(5), -1)
    sides = np.concatenate([np.stack([lo, up, up[nxt]], 1), np.stack([lo, up[nxt], lo[nxt]], 1)])
    fan = [0, 1, 2, 3, 4]
    caps = np.concatenate(
        [
            np.stack([up[[fan[0]] * 3], up[fan[1:4]], up[fan[2:5]]], 1),
            np.stack([lo[[fan[0]] * 3], lo[fan[1:4]], lo[fan[2:5]]], 1),
        ]
    )
    parts = [
        _mesh(sides, hull, 0.4),
        _mesh(caps, deck, 0.0),
        box([-1.8, -0.7, 0.9], [0.2, 0.7, 1.7], cabin, texture=0.7),
    ]
    return concat(parts)


def _raw_subject(kind: str, phase: float) -> Mesh:
    if kind == "cyclist":
        return _cyclist(phase)
    if kind == "runner":
        return _runner(phase)
    if kind == "car":
        return _car()
    if kind == "boat":
        return _boat()
    raise ValueError(f"'subject' must be one of {', '.join(SUBJECTS)}: {kind!r}")


class _Geometry(NamedTuple):
    centre: FloatArray  # reference point in the contact frame [m], shape (3,)
    radius: float
    half_height: float


_GEOMETRY: dict[str, _Geometry] = {}


def _geometry(kind: str) -> _Geometry:
    """Reference point and enclosing radius of a subject over its whole cycle (module notes)."""
    if kind not in _GEOMETRY:
        tri = np.concatenate(
            [_raw_subject(kind, p).triangles for p in np.linspace(0, 2 * np.pi, 16, endpoint=False)]
        ).reshape(-1, 3)
        lo, hi = tri.min(axis=0), tri.max(axis=0)
        centre = (lo + hi) / 2
        centre[2] = hi[2] / 2  # half the height above the ground contact
        radius = float(np.linalg.norm(tri - centre, axis=1).max())
        _GEOMETRY[kind] = _Geometry(centre, radius, float(centre[2]))
    return _GEOMETRY[kind]


#: Poses per cycle of the animation: the phase is rounded to a multiple of 2 pi / this (one
#: pose per ~0.2 m of a cyclist's travel), and each pose's mesh is built once.
POSES_PER_CYCLE = 32


def subject_mesh(kind: str, phase: float = 0.0) -> Mesh:
    """The subject's mesh in its body frame about its reference point (module notes).

    Parameters
    ----------
    kind : str
        One of :data:`SUBJECTS`.
    phase : float
        Pedalling (cyclist) or gait (runner) phase [rad], rounded to one of
        :data:`POSES_PER_CYCLE` poses; the car and the boat ignore it.
    """
    pose = round(float(phase) / (2 * np.pi) * POSES_PER_CYCLE) % POSES_PER_CYCLE
    return _posed(kind, 0 if kind in ("car", "boat") else pose)


@cache
def _posed(kind: str, pose: int) -> Mesh:
    g = _geometry(kind)
    mesh = _raw_subject(kind, 2 * np.pi * pose / POSES_PER_CYCLE).moved(np.eye(3), -g.centre)
    for a in mesh:
        a.flags.writeable = False  # shared by every caller
    return mesh


def subject_radius(kind: str) -> float:
    """r [m]: the radius of the sphere about the reference point that encloses the subject's
    mesh over its cycle (module notes).

    >>> round(subject_radius("car"), 2) > 2.0
    True
    """
    return _geometry(kind).radius


def subject_half_height(kind: str) -> float:
    """Height of the reference point above the ground [m]."""
    return _geometry(kind).half_height


#: Distance per cycle of the animation [m]: a road bike's development (50x17 on a 2.1 m wheel,
#: ~6.2 m per crank turn) and a runner's stride pair (~2.6 m at 4 m/s).
CYCLE_M: dict[str, float] = {"cyclist": 6.2, "runner": 2.6, "car": 1.0, "boat": 1.0}


def phases(kind: str, positions: FloatArray) -> NDArray[np.float64]:
    """Animation phase [rad] along a track: distance travelled / the cycle's length * 2 pi,
    shape (M,), for positions (M, 3) [m]."""
    step = np.linalg.norm(np.diff(positions[..., :2], axis=0), axis=-1)
    dist = np.concatenate([[0.0], np.cumsum(step)])
    return np.asarray(2 * np.pi * dist / CYCLE_M[kind], dtype=np.float64)

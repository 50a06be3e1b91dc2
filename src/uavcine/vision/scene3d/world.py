"""The world around the subject: seeded, periodic clutter (trees, poles, buildings and, if asked,
parked cars) on the ground.

Clutter is laid out once per seed over one tile of side ``period_m`` (the ground texture's
period, so clutter and texture repeat together), by a Poisson draw of each kind; a tile copy is
placed wherever the scene needs it, so a clip of any length has clutter around it. Items are
kept off the roads of the ground texture (a texel whose colour is grey) and, for a clip, off a
corridor of ``clearance_m`` around the subject's path: occluders stand beside the path, as a
tree beside a road does, never on it (a subject riding through a building is no test).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from uavcine.util.validation import FloatArray
from uavcine.vision.scene3d.meshes import (
    Mesh,
    box,
    concat,
    cone,
    subject_half_height,
    subject_mesh,
    tube,
)
from uavcine.vision.texture import GroundTexture

__all__ = ["Clutter", "clutter_mesh", "layout_clutter"]

#: Items per km^2 of each kind (a suburban edge: a tree every ~30 m, a pole every ~70 m).
DENSITY_PER_KM2 = {"tree": 1000.0, "pole": 200.0, "building": 60.0}
#: The kinds, in the order they are drawn: parked cars last, so that asking for them leaves the
#: draws (and so the layout) of the others as they were.
_KINDS = (*DENSITY_PER_KM2, "car")


class Clutter(NamedTuple):
    """Clutter items of one tile.

    Attributes
    ----------
    kind : ndarray of int, shape (K,)
        Index into ("tree", "pole", "building", "car").
    position : ndarray, shape (K, 2)
        Ground position (x, y) in the tile [m], in [0, period_m).
    size : ndarray, shape (K, 3)
        (width, depth, height) [m].
    yaw : ndarray, shape (K,)
        Orientation [rad].
    period_m : float
        Side of the tile [m].
    """

    kind: NDArray[np.int64]
    position: FloatArray
    size: FloatArray
    yaw: FloatArray
    period_m: float


def layout_clutter(
    texture: GroundTexture, seed: int, density_scale: float = 1.0, cars_per_km2: float = 0.0
) -> Clutter:
    """Draw the clutter of one tile (module notes); same seed, same clutter. ``cars_per_km2``
    parked cars (the car subject's mesh, :func:`uavcine.vision.scene3d.meshes.subject_mesh`)
    are drawn after the other kinds, which they leave unchanged; they are not scaled by
    ``density_scale``."""
    rng = np.random.default_rng([seed, 22])
    period = texture.period_m
    area_km2 = (period / 1000.0) ** 2
    kinds, pos, size, yaw = [], [], [], []
    for k, name in enumerate(_KINDS):
        per_km2 = cars_per_km2 if name == "car" else DENSITY_PER_KM2[name] * density_scale
        n = int(rng.poisson(per_km2 * area_km2))
        p = rng.uniform(0, period, (n, 2))
        if name == "tree":
            s = np.column_stack([rng.uniform(2.5, 5.0, n), np.zeros(n), rng.uniform(5, 11, n)])
            s[:, 1] = s[:, 0]
        elif name == "pole":
            s = np.column_stack([np.full(n, 0.25), np.full(n, 0.25), rng.uniform(6, 9, n)])
        elif name == "car":  # the car mesh's extent (length, width, height)
            tri = subject_mesh("car").triangles.reshape(-1, 3)
            s = np.tile(np.ptp(tri, axis=0), (n, 1))
        else:
            s = np.column_stack(
                [rng.uniform(8, 20, n), rng.uniform(8, 15, n), rng.uniform(4, 12, n)]
            )
        kinds.append(np.full(n, k))
        pos.append(p)
        size.append(s)
        yaw.append(rng.uniform(0, np.pi if name != "car" else 2 * np.pi, n))
    out = Clutter(
        np.concatenate(kinds), np.concatenate(pos), np.concatenate(size), np.concatenate(yaw),
        period,
    )  # fmt: skip
    # Off the roads: the level-0 texel under the item is not grey asphalt or marking.
    level0 = texture.levels[0]
    ij = np.floor(out.position / texture.texel_m).astype(int) % texture.size_px
    bgr = level0[ij[:, 1], ij[:, 0], :3].astype(int)
    grey = (bgr.max(axis=1) - bgr.min(axis=1)) < 12
    return _select(out, ~grey)


def _select(c: Clutter, keep: NDArray[np.bool_]) -> Clutter:
    return Clutter(c.kind[keep], c.position[keep], c.size[keep], c.yaw[keep], c.period_m)


def clutter_mesh(
    clutter: Clutter,
    centre: FloatArray,
    radius_m: float,
    path: FloatArray | None = None,
    clearance_m: float = 3.0,
) -> Mesh | None:
    """The clutter within ``radius_m`` of ``centre`` (x, y) [m], as one mesh in WCS relative to
    ``centre`` (float precision stays fine kilometres away); None if there is none.

    Parameters
    ----------
    path : ndarray, shape (M, 2), optional
        Ground track (x, y) [m] to keep clear: items whose footprint comes within
        ``clearance_m`` of it are left out.
    """
    period = clutter.period_m
    cx, cy = (float(v) for v in centre[:2])
    reps = int(np.ceil(radius_m / period)) + 1
    base = np.floor(np.array([cx, cy]) / period)
    offsets = np.array(
        [(i, j) for i in range(-reps, reps + 1) for j in range(-reps, reps + 1)], float
    )
    pos = (clutter.position[None] + ((base + offsets) * period)[:, None]).reshape(-1, 2)
    count = clutter.kind.shape[0]
    idx = np.tile(np.arange(count), offsets.shape[0])
    near = np.hypot(pos[:, 0] - cx, pos[:, 1] - cy) <= radius_m
    if path is not None and path.shape[0]:
        reach = np.hypot(clutter.size[idx, 0], clutter.size[idx, 1]) / 2 + clearance_m
        step = max(1, path.shape[0] // 400)  # a path point every few metres is enough
        pts = path[::step, :2]
        for start in range(0, pos.shape[0], 2048):  # bounded memory: items x path points
            sl = slice(start, start + 2048)
            d = np.hypot(pos[sl, None, 0] - pts[None, :, 0], pos[sl, None, 1] - pts[None, :, 1])
            near[sl] &= d.min(axis=1) > reach[sl]
    parts: list[Mesh] = []
    for p, i in zip(pos[near] - [cx, cy], idx[near], strict=True):
        parts.append(_item(int(clutter.kind[i]), p, clutter.size[i], float(clutter.yaw[i])))
    return concat(parts) if parts else None


def _item(kind: int, p: FloatArray, size: FloatArray, yaw: float) -> Mesh:
    x, y = float(p[0]), float(p[1])
    w, d, h = (float(v) for v in size)
    if kind == 0:  # tree: trunk and two cones of foliage
        trunk = tube([x, y, 0.0], [x, y, 0.35 * h], 0.18, (40, 70, 100), sides=5)
        low = cone([x, y, 0.3 * h], 0.5 * h, w / 2, (40, 110, 50), texture=0.5, sides=7)
        high = cone([x, y, 0.55 * h], 0.45 * h, w / 3, (50, 125, 60), texture=0.5, sides=7)
        return concat([trunk, low, high])
    if kind == 1:  # pole with a cross-arm
        c, s = np.cos(yaw), np.sin(yaw)
        arm = np.array([c, s, 0.0]) * 0.8
        return concat(
            [
                tube([x, y, 0.0], [x, y, h], w / 2, (110, 110, 115), sides=5),
                tube(np.array([x, y, h - 0.4]) - arm, np.array([x, y, h - 0.4]) + arm, 0.06,
                     (80, 80, 80), sides=3),
            ]
        )  # fmt: skip
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    if kind == 3:  # a parked car: the car subject, on its wheels, heading yaw
        return subject_mesh("car").moved(rot, np.array([x, y, subject_half_height("car")]))
    # building: a box turned by yaw, with a darker roof
    walls = box([-w / 2, -d / 2, 0.0], [w / 2, d / 2, h], (170, 190, 210), texture=0.8)
    roof = box([-w / 2 - 0.3, -d / 2 - 0.3, h], [w / 2 + 0.3, d / 2 + 0.3, h + 0.4], (60, 60, 120))
    return concat([walls, roof]).moved(rot, np.array([x, y, 0.0]))

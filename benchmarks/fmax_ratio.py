"""What the exact tracker-aware limit changes: f_max of the exact limit against the triangle
bound, on random geometries and on the closed loop's own frames.

* **random**: camera positions 10-60 m away in every direction, q ~ N(0, 1 m/s) per axis,
  R uniform in 50-500 px, the box o_t uniform in the disk of radius 0.7 R, f_t = the triangle
  bound's f_max (a shot held: f_t = f_{t+1});
* **loop**: the frames of the closed loop, rule ``tracker`` with KCF's reach, 3 synthetic cyclists
  x 20 s, white noise sigma = 0.25 m on the target and the UAV, six motions x LS / MS / CU, the
  m210-z30 dynamics (the defaults), the box o_t and f_t those of the loop.

For each, the quartiles of: the old bound's f_max over the new exact one; |D| / R at the old
bound's f_max under the search the experiment found (o_t fixed in pixels, D = f G - o_t) and
under the rejected one (o_t rescaled with the zoom, D = f (G - A)); the exact limit for the
rescaled search R / |G - A| over the old bound (what the issue measured); on the loop's frames
the share with the box beyond the reach (|o_t| >= R) and with f below the smaller root f_lo
(where the one bound f_s <= f_max calls a loss feasible). Prints a table;
``--json PATH`` writes the numbers. Not a timing benchmark.

    .venv/bin/python benchmarks/fmax_ratio.py [--json out.json]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from uavcine.loop.config import SimulationConfig
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import simulate
from uavcine.model.displacement import (
    image_motion_per_m,
    pixel_search_limit,
    rescaled_search_limit,
)
from uavcine.model.feasibility import radius_model, tracker_limit
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.sources.synthetic import synthetic_cyclist
from uavcine.util.io import write_json

PIXEL = (2.9e-6, 2.9e-6)
FPS = 30.0


def _old(f_r: np.ndarray, r: np.ndarray, a: np.ndarray) -> np.ndarray:
    """The triangle bound shipped before: f_R / (1 + a_t f_R / R), a_t = |o_t| / f_t."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(np.isinf(f_r), r / a, f_r / (1.0 + a * f_r / r))


def _compare(x, q, r, box, f_t, f_next=None) -> dict[str, list[float]]:  # type: ignore[no-untyped-def]
    g = image_motion_per_m(
        *np.moveaxis(x, -1, 0), *np.moveaxis(q, -1, 0), fps=FPS, pixel_size=PIXEL
    )
    gu, gv = np.asarray(g.u), np.asarray(g.v)
    f_r = tracker_limit(x, q, r, fps=FPS, pixel_size=PIXEL)
    a_vec = box / f_t[..., None]
    old = _old(f_r, r, np.hypot(a_vec[..., 0], a_vec[..., 1]))
    new = np.asarray(pixel_search_limit(gu, gv, box[..., 0], box[..., 1], r))
    rescaled = np.asarray(rescaled_search_limit(gu, gv, a_vec[..., 0], a_vec[..., 1], r))
    ok = (
        np.isfinite(old) & (old > 0) & np.isfinite(new) & (new > 0) & np.isfinite(rescaled)
        & (r > 0) & np.isfinite(gu)
    )  # fmt: skip
    gu, gv, old, new, rescaled, r = gu[ok], gv[ok], old[ok], new[ok], rescaled[ok], r[ok]
    b, a = box[ok], a_vec[ok]
    d_pix = np.hypot(old * gu - b[:, 0], old * gv - b[:, 1]) / r
    d_res = old * np.hypot(gu - a[:, 0], gv - a[:, 1]) / r
    q3 = [25, 50, 75]
    extra = {}
    if f_next is not None:
        # The one bound's blind spot: |o_t| >= R and f below the smaller root f_lo.
        f = f_next[ok]
        g2 = gu * gu + gv * gv
        bb = gu * b[:, 0] + gv * b[:, 1]
        slack = r * r - (b[:, 0] ** 2 + b[:, 1] ** 2)
        far = slack <= 0
        with np.errstate(invalid="ignore"):
            f_lo = (bb - np.sqrt(np.maximum(bb * bb + g2 * slack, 0.0))) / g2
        extra = {
            "box_beyond_reach_share": [float(np.mean(far))],
            "below_f_lo_share": [float(np.mean(far & (new > 0) & (f < f_lo)))],
        }
    return extra | {
        "frames": [float(ok.sum())],
        "old_over_exact_pixels": np.percentile(old / new, q3).tolist(),
        "d_over_r_at_old_pixels": np.percentile(d_pix, q3).tolist(),
        "d_over_r_at_old_rescaled": np.percentile(d_res, q3).tolist(),
        "exact_rescaled_over_old": np.percentile(rescaled / old, q3).tolist(),
        "old_beyond_exact_pixels_share": [float(np.mean(old > new * (1 + 1e-12)))],
    }


def random_geometries(n: int = 200_000, seed: int = 0) -> dict[str, list[float]]:
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(n, 3))
    x = v / np.linalg.norm(v, axis=-1, keepdims=True) * rng.uniform(10.0, 60.0, (n, 1))
    q = rng.normal(0.0, 1.0, (n, 3))
    r = rng.uniform(50.0, 500.0, n)
    ang = rng.uniform(0.0, 2 * np.pi, n)
    rad = 0.7 * r * np.sqrt(rng.uniform(0.0, 1.0, n))
    box = np.stack([rad * np.cos(ang), rad * np.sin(ang)], axis=-1)
    # A held shot at the old bound's own f_max: f_t = f_{t+1}, found by a few fixed-point steps.
    f_r = tracker_limit(x, q, r, fps=FPS, pixel_size=PIXEL)
    f_t = np.where(np.isfinite(f_r), f_r, 1.0)
    for _ in range(50):
        f_t = _old(f_r, r, np.hypot(box[:, 0], box[:, 1]) / f_t)
        f_t = np.where(np.isfinite(f_t) & (f_t > 0), f_t, 1.0)
    return _compare(x, q, r, box, f_t)


def loop_frames(
    clips: int = 3, duration: float = 20.0, sigma: float = 0.25
) -> dict[str, list[float]]:
    true = np.stack([synthetic_cyclist(duration, FPS, seed=s).position for s in range(clips)])
    rng = np.random.default_rng(3)
    measured = true + rng.normal(0.0, sigma, true.shape)
    uav = rng.normal(0.0, sigma, true.shape)
    cfg = SimulationConfig(rule="tracker", r_max=radius_model("kcf"))
    parts: list[tuple[np.ndarray, ...]] = []
    for mt in MotionType:
        for shot in (ShotType.LS, ShotType.MS, ShotType.CU):
            res = simulate(true, measured, uav, protocol_motion(mt, duration), shot.coverage, cfg)
            f = res.focal_length
            x = np.broadcast_to(res.x_plan, res.q.shape)
            keep = (slice(None), slice(1, None))  # frames with a frame t in the loop
            parts.append(
                (
                    x[keep], res.q[keep], res.r_max_px[keep], res.box_offset_px[keep],
                    f[:, :-1], f[:, 1:],
                )
            )  # fmt: skip
    cat = [np.concatenate([p[k].reshape(-1, *p[k].shape[2:]) for p in parts]) for k in range(6)]
    return _compare(*cat)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    out = {"random": random_geometries(), "loop": loop_frames()}
    for name, rows in out.items():
        print(f"{name} ({int(rows['frames'][0])} frames)")
        for key, val in rows.items():
            if key != "frames":
                print(f"  {key}: " + " / ".join(f"{v:.3f}" for v in val))
    if args.json is not None:
        write_json(args.json, out)


if __name__ == "__main__":
    main()

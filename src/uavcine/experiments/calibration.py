"""Each tracker's effective search-radius factor w, measured on rendered one-frame jumps.

The paper's adaptive R_max = min(H/2, w k r) (:class:`uavcine.model.feasibility.AdaptiveRMax`) takes
w = 1.5 for every tracker (the padding of the original KCF). Here w is measured: how far, in
units of the ROI radius r, can the target's image jump in one frame before the tracker loses it?

Experiment (:func:`jump_trials`)
--------------------------------
A trial renders a short clip (:class:`uavcine.vision.Renderer`, 640x360 by default) of the sphere
riding straight across the textured ground at 4-10 m/s, filmed from 30 m (altitude 10, 20 or
30 m, any azimuth about the target: LTS-, CHASE-, ORBIT- and VTS-like views) with the focal length
of a given coverage. The camera follows the target exactly, so the target stays centred while the
ground streams past, as in the protocol. The tracker is initialised on frame 0 from the true ROI
and tracks ``warmup`` frames; then, on the jump frame, the camera is displaced perpendicular to
its optical axis so that the target's image jumps by rho r in a random direction. That is how the
protocol's errors move the image (a prediction error or the UAV's own error displaces the camera,
so the ground jumps with the target), and the direction is drawn among those that keep the whole
ROI inside the frame: the frame border is the border factor k's business, not w's. The jump
frame's failure (:func:`uavcine.vision.failure_mask`: lost flag, IoU < 0.3, centre error > r)
is the outcome. The measured ratio (true ROI centre displacement over the previous frame's ROI
radius, half its larger side) is used, not the nominal one. Trials whose tracker already failed
during the warm-up are left out (and counted). Each trial's scene comes from
``SeedSequence([seed, coverage index, ratio index, repeat])``: every tracker sees the same trials.

Estimator (:func:`fit_threshold`)
---------------------------------
A log-logistic failure curve, P(fail | rho) = 1 / (1 + exp(-(ln rho - ln w) / s)), fitted by
maximum likelihood to the trials' (rho, failed): w is the jump ratio at which the failure
probability crosses 50 %, s its spread (s = 0.1: P goes from 27 % to 73 % between 0.9 w and
1.1 w). The 95 % interval is a percentile bootstrap over trials (500 resamples). As a check that
does not assume the curve's shape, ``w_isotonic`` is the 50 % crossing of the isotonic
(monotone) regression of the outcomes on rho, linearly interpolated. When no trial fails (or all
do), w is only bounded (``censored = "above"`` / ``"below"`` the grid).

What w means for R_max. The jump is the displacement from the previous frame's position, where
the tracker's box was. R_max in the paper bounds the target's distance from the image *centre*
at t + 1; the tracker's reference is its box at t, which the gimbal's re-centring leaves off
centre by frame t's own error (:mod:`uavcine.experiments.tracker_eval`, "what the tracker sees").
The calibrated w is the tracker's reach; used in AdaptiveRMax it is the rule's R_max if the tracker
searched about the image centre.

Trackers whose reach is a fixed number of pixels (MIL: 25 px; MedianFlow's pyramid) have a w that
depends on r and on the render size: the per-coverage fits show it.
``python -m uavcine.experiments.calibration`` measures every tracker, prints the table and the
:data:`TRACKER_W` literal, and rewrites the calibration block of ``docs/trackers.md``; with
``--compare`` it also runs the tracker evaluation with w = 1.5 and with the calibrated w, and
rewrites the comparison block.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavcine.experiments.evaluation import EvaluationConfig
from uavcine.experiments.metrics import Confusion, aggregate
from uavcine.experiments.tracker_eval import agreement_row
from uavcine.experiments.tracker_pool import CellJob, run_cell_jobs
from uavcine.loop.params import default
from uavcine.loop.protocol import protocol_motion
from uavcine.loop.simulation import simulate_variants
from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.feasibility import AdaptiveRMax
from uavcine.model.geometry import cam_from_wcs, tcs_from_wcs_rotation
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType, focal_length_for_coverage
from uavcine.util.io import write_text
from uavcine.util.validation import FloatArray
from uavcine.vision.render import Renderer, render_pixel_size
from uavcine.vision.trackers import TRACKER_NAMES, make_tracker
from uavcine.vision.tracking import centre_error_px, failure_mask, iou, roi_radius_px

__all__ = [
    "CALIBRATION_COVERAGES",
    "CALIBRATION_RATIOS",
    "COMPARISON_CONFIG",
    "PAPER_W",
    "TRACKER_W",
    "TRACKER_W_CI",
    "JumpTrials",
    "ThresholdFit",
    "TrackerCalibration",
    "agreement_table",
    "calibrate",
    "calibration_table",
    "compare_w",
    "comparison_table",
    "fit_threshold",
    "jump_trials",
    "main",
    "r_max_for_tracker",
]

BoolArray = NDArray[np.bool_]
Censored = Literal["", "below", "above"]

#: The paper's w (the original KCF's padding).
PAPER_W = 1.5

#: Effective w per tracker (pooled fit over :data:`CALIBRATION_COVERAGES`, 640x360 renders of the
#: Zenmuse Z30), printed by ``python -m uavcine.experiments.calibration`` (OpenCV 5.1.0, seed 0, 8
#: trials per
#: coverage x ratio; docs/trackers.md has the table and the per-coverage values). KCF's reach is
#: about one ROI radius; CSRT's and MedianFlow's far beyond the paper's 1.5.
TRACKER_W: dict[str, float] = {
    "kcf": 1.03,
    "csrt": 3.29,
    "mosse": 1.94,
    "medianflow": 6.37,
    "mil": 1.21,
}
#: 95 % percentile-bootstrap intervals of :data:`TRACKER_W` (500 resamples of the trials).
TRACKER_W_CI: dict[str, tuple[float, float]] = {
    "kcf": (0.99, 1.09),
    "csrt": (3.22, 3.36),
    "mosse": (1.85, 2.03),
    "medianflow": (5.85, 7.06),
    "mil": (1.11, 1.31),
}

#: Coverages of the calibration (ROI radius 18, 36, 54 px at 640x360): small enough that jumps of
#: several radii fit in the frame.
CALIBRATION_COVERAGES: tuple[float, ...] = (0.1, 0.2, 0.3)
#: Nominal jump ratios rho = jump / ROI radius, 0.25 to 8 (MedianFlow reaches beyond 6; the
#: larger jumps fit in the frame only for the smaller ROIs and are skipped for the others).
CALIBRATION_RATIOS: tuple[float, ...] = tuple(round(0.25 * k, 2) for k in range(1, 33))

#: The comparison run of w = 1.5 against the calibrated w (docs/trackers.md): two 10 s synthetic
#: cyclists, all six motions x LS, MCU, CU, the default noise, no sweep.
COMPARISON_CONFIG = EvaluationConfig(
    tracks=(), synthetic=2, duration_s=10.0, sigma_sweep=(), noise_sigma=default("noise_sigma")
)

_DISTANCE_M = 30.0
_ALTITUDES_M = (10.0, 20.0, 30.0)
_SPEED_M_S = (4.0, 10.0)


def r_max_for_tracker(name: str) -> AdaptiveRMax:
    """The adaptive R_max with a tracker's calibrated w (:data:`TRACKER_W`).

    Examples
    --------
    >>> r_max_for_tracker("KCF").w == TRACKER_W["kcf"]
    True
    """
    key = str(name).lower()
    if key not in TRACKER_W:
        raise ValueError(f"unknown tracker {name!r} (expected one of: {', '.join(TRACKER_W)})")
    return AdaptiveRMax(w=TRACKER_W[key])


# --------------------------------------------------------------------------------------------
# Estimator
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class ThresholdFit:
    """The 50 % crossing of a failure curve (module notes, "Estimator").

    Attributes
    ----------
    w : float
        Jump ratio at P(fail) = 0.5 (NaN when censored).
    spread : float
        s of the log-logistic curve (NaN when censored).
    ci_low, ci_high : float
        Percentile bootstrap interval of w (a bound of the grid when censored: w < ci_high for
        "below", w > ci_low for "above"; NaN for the other end).
    w_isotonic : float
        50 % crossing of the isotonic regression (NaN if it never crosses).
    trials, failures : int
        Number of trials and of failed ones.
    censored : {"", "below", "above"}
        Whether w lies below or above every observed ratio.
    """

    w: float
    spread: float
    ci_low: float
    ci_high: float
    w_isotonic: float
    trials: int
    failures: int
    censored: Censored = ""

    def as_dict(self) -> dict[str, object]:
        """JSON-ready (rounded to 4 digits; NaN as None)."""

        def r(v: float) -> float | None:
            return None if not math.isfinite(v) else round(v, 4)

        return {
            "w": r(self.w),
            "spread": r(self.spread),
            "ci95": [r(self.ci_low), r(self.ci_high)],
            "w_isotonic": r(self.w_isotonic),
            "trials": self.trials,
            "failures": self.failures,
            "censored": self.censored or None,
        }


#: Bounds of the curve's slope 1 / s in ln rho (s from 0.01 to 5): a perfectly separated sample
#: (every failure beyond every success) has no finite maximum, and the bound puts its crossing
#: between the two classes.
_SLOPE_BOUNDS = (0.2, 100.0)


def _log_likelihood(
    a: FloatArray, b: FloatArray, x: FloatArray, y: FloatArray, weights: FloatArray
) -> FloatArray:
    """Weighted log-likelihood of logit P = a x + b, shape (B,)."""
    eta = a[:, None] * x[None, :] + b[:, None]
    # log P = -log(1 + e^-eta), log(1 - P) = -log(1 + e^eta), without overflow.
    ll = -(y[None, :] * np.logaddexp(0.0, -eta) + (1.0 - y[None, :]) * np.logaddexp(0.0, eta))
    out: FloatArray = (weights * ll).sum(axis=1)
    return out


def _logistic_fit(
    x: FloatArray, y: FloatArray, weights: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Maximum-likelihood logit P = a x + b for B weightings of the same data at once.

    Newton's method (the log-likelihood is concave in (a, b)) with a backtracking line search,
    batched over the rows of ``weights`` (B, n) (bootstrap resamples as multiplicities), the slope
    a kept in :data:`_SLOPE_BOUNDS`: where it sits on a bound and the gradient pushes beyond it
    (a separated sample), only b is optimised.

    Returns
    -------
    a, b : ndarray, shape (B,)
    """
    wsum = weights.sum(axis=1)
    a = np.full(weights.shape[0], 3.0)
    b = -a * (weights @ x) / wsum
    lo, hi = _SLOPE_BOUNDS
    active = np.arange(a.size)
    for _ in range(100):
        if active.size == 0:
            break
        wa, aa, ba = weights[active], a[active], b[active]
        ll = _log_likelihood(aa, ba, x, y, wa)
        eta = aa[:, None] * x[None, :] + ba[:, None]
        p = 0.5 * (1.0 + np.tanh(0.5 * eta))  # expit without overflow
        r = wa * (y[None, :] - p)
        ga, gb = r @ x, r.sum(axis=1)
        # A tiny ridge keeps the Hessian invertible once the fitted P saturate.
        v = wa * (p * (1.0 - p) + 1e-9)
        haa, hab, hbb = v @ (x * x), v @ x, v.sum(axis=1)
        det = haa * hbb - hab * hab
        da = (hbb * ga - hab * gb) / det
        db = (haa * gb - hab * ga) / det
        pinned = ((aa >= hi) & (ga > 0)) | ((aa <= lo) & (ga < 0))
        da = np.where(pinned, 0.0, da)
        db = np.where(pinned, gb / hbb, db)
        step = np.ones_like(aa)
        accepted = np.zeros(aa.shape, dtype=bool)
        na, nb = aa.copy(), ba.copy()
        for _ in range(30):  # halve the step until the likelihood does not drop
            ta = np.clip(aa + step * da, lo, hi)
            tb = ba + step * db
            ok = ~accepted & (_log_likelihood(ta, tb, x, y, wa) >= ll - 1e-12)
            na[ok], nb[ok] = ta[ok], tb[ok]
            accepted |= ok
            if accepted.all():
                break
            step = np.where(accepted, step, step / 2)
        change = np.maximum(np.abs(na - aa), np.abs(nb - ba))
        a[active], b[active] = na, nb
        active = active[change > 1e-9]
    return a, b


def _isotonic_crossing(ratio: FloatArray, failed: FloatArray) -> float:
    """Where the monotone (pool-adjacent-violators) fit of failed on ratio crosses 0.5."""
    order = np.argsort(ratio, kind="stable")
    xs, ys = ratio[order], failed[order]
    # Pool adjacent violators: blocks of (sum, count), merged while their means decrease.
    sums: list[float] = []
    counts: list[float] = []
    for yv in ys.tolist():
        sums.append(yv)
        counts.append(1.0)
        while len(sums) > 1 and sums[-2] / counts[-2] >= sums[-1] / counts[-1]:
            s, c = sums.pop(), counts.pop()
            sums[-1] += s
            counts[-1] += c
    # The fitted step function at every point; the crossing is interpolated between the last
    # point below 0.5 and the first at or above it (a sharp step: between the two classes).
    fitted = np.repeat(
        [s / c for s, c in zip(sums, counts, strict=True)], np.asarray(counts, dtype=int)
    )
    above = np.flatnonzero(fitted >= 0.5)
    if above.size == 0 or above[0] == 0:
        return math.nan  # never crosses within the data (all above or all below 0.5)
    i = int(above[0])
    x0, x1, f0, f1 = float(xs[i - 1]), float(xs[i]), float(fitted[i - 1]), float(fitted[i])
    return x1 if x1 == x0 else x0 + (0.5 - f0) / (f1 - f0) * (x1 - x0)


def fit_threshold(
    ratio: ArrayLike,
    failed: ArrayLike,
    *,
    n_boot: int = 500,
    level: float = 0.95,
    seed: int = 0,
) -> ThresholdFit:
    """Fit the jump ratio at which the failure probability crosses 50 % (module notes).

    Parameters
    ----------
    ratio : array_like, shape (n,)
        Jump / ROI radius of each trial (> 0).
    failed : array_like of bool, shape (n,)
        Whether the tracker failed on the jump.
    n_boot : int
        Bootstrap resamples for the interval (0: no interval, NaN bounds).
    level : float
        Interval level.
    seed : int
        Seed of the resampling.

    Returns
    -------
    ThresholdFit

    Examples
    --------
    >>> rho = np.repeat([0.5, 1.0, 1.5, 2.0, 2.5, 3.0], 20)
    >>> fail = np.tile(np.arange(20) < 10, 6) & (rho >= 1.5) | (rho >= 2.5)
    >>> fit = fit_threshold(rho, fail, n_boot=0)
    >>> round(fit.w, 1), fit.censored
    (1.7, '')
    """
    x = np.asarray(ratio, dtype=np.float64).ravel()
    y = np.asarray(failed, dtype=bool).ravel()
    if x.shape != y.shape:
        raise ValueError(f"'ratio' and 'failed' must have one length: {x.shape} and {y.shape}")
    if x.size == 0 or not np.isfinite(x).all() or (x <= 0).any():
        raise ValueError("'ratio' must be a non-empty array of finite values > 0")
    if not 0 < level < 1:
        raise ValueError(f"'level' must be in (0, 1): {level!r}")
    n, k = int(x.size), int(y.sum())
    yf = y.astype(np.float64)
    iso = _isotonic_crossing(x, yf)
    if k == 0:
        return ThresholdFit(math.nan, math.nan, float(x.max()), math.nan, iso, n, k, "above")
    if k == n:
        return ThresholdFit(math.nan, math.nan, math.nan, float(x.min()), iso, n, k, "below")
    lx = np.log(x)
    a, b = _logistic_fit(lx, yf, np.ones((1, n)))
    w, spread = math.exp(-float(b[0]) / float(a[0])), 1.0 / float(a[0])
    censored: Censored = "below" if w < x.min() else "above" if w > x.max() else ""
    lo = hi = math.nan
    if n_boot > 0:
        rng = np.random.default_rng(seed)
        # Resamples as multiplicities of the n trials, all fitted at once.
        counts = rng.multinomial(n, np.full(n, 1.0 / n), size=n_boot).astype(np.float64)
        fails = counts @ yf
        ab, bb = _logistic_fit(lx, yf, counts)
        with np.errstate(over="ignore"):
            boots = np.exp(-bb / ab)
        # A resample with one outcome only puts w beyond its data: +inf or 0 (no failure / all).
        boots = np.where(fails == 0, np.inf, np.where(fails == n, 0.0, boots))
        alpha = (1 - level) / 2
        lo, hi = (float(v) for v in np.quantile(boots, [alpha, 1 - alpha]))
    return ThresholdFit(w, spread, lo, hi, iso, n, k, censored)


# --------------------------------------------------------------------------------------------
# Experiment
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False)
class JumpTrials:
    """The outcomes of :func:`jump_trials`, arrays of shape (n,) over the trials run.

    Attributes
    ----------
    tracker : str
        Tracker name.
    coverage : ndarray
        Coverage of the trial's shot.
    nominal_ratio : ndarray
        The jump asked for, in ROI radii.
    ratio : ndarray
        The jump measured on the true ROIs, in ROI radii (the estimator's input).
    roi_radius_px : ndarray
        ROI radius before the jump [px of the render].
    failed : ndarray of bool
        Tracker failure on the jump frame.
    iou : ndarray
        IoU of the tracked box with the true one on the jump frame (NaN if OpenCV returned none).
    valid : ndarray of bool
        The tracker held the target through the warm-up (invalid trials are not fitted).
    """

    tracker: str
    coverage: FloatArray
    nominal_ratio: FloatArray
    ratio: FloatArray
    roi_radius_px: FloatArray
    failed: BoolArray
    iou: FloatArray
    valid: BoolArray

    def select(self, coverage: float | None = None) -> tuple[FloatArray, BoolArray]:
        """(ratio, failed) of the valid trials, optionally of one coverage."""
        keep = self.valid.copy()
        if coverage is not None:
            keep &= np.isclose(self.coverage, coverage)
        return self.ratio[keep], self.failed[keep]


def _rot_z(psi: float) -> FloatArray:
    """WCS from TCS for a heading psi: the transpose of tcs_from_wcs_rotation."""
    out: FloatArray = tcs_from_wcs_rotation(np.float64(psi)).T
    return out


def jump_trials(
    tracker: str,
    *,
    coverages: Sequence[float] = CALIBRATION_COVERAGES,
    ratios: Sequence[float] = CALIBRATION_RATIOS,
    repeats: int = 8,
    warmup: int = 2,
    jitter: float = 0.125,
    seed: int = 0,
    render_size: tuple[int, int] = (640, 360),
    camera: Camera = ZENMUSE_Z30,
    fps: float = 30.0,
    target_radius: float = 1.0,
    renderer: Renderer | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> JumpTrials:
    """Run the one-frame jump experiment for one tracker (module notes, "Experiment").

    Parameters
    ----------
    tracker : str
        Tracker name.
    coverages : sequence of float
        Shot coverages (ROI height / frame height).
    ratios : sequence of float
        Nominal jumps in ROI radii (> 0).
    repeats : int
        Trials per (coverage, ratio).
    warmup : int
        Frames tracked with the target centred before the jump (>= 0).
    jitter : float
        Each trial's jump is the nominal ratio plus a uniform draw in [-jitter, jitter] (kept
        > 0): the union of the trials covers the range, so the curve's crossing is resolved
        finer than the grid (default half the step of :data:`CALIBRATION_RATIOS`).
    seed : int
        Seed of the scenes (the same for every tracker).
    render_size : (int, int)
        (W, H) of the renders [px].
    camera : Camera
        The sensor the render downscales.
    fps : float
        Frame rate [Hz] (how far the target rides between frames).
    target_radius : float
        R_t [m].
    renderer : Renderer, optional
        Reuse a renderer (default: a new one for ``camera`` and ``render_size``).
    progress : callable, optional
        ``progress(done, total)`` after each (coverage, ratio).

    Returns
    -------
    JumpTrials
        Trials whose nominal jump cannot keep the ROI inside the frame in any direction are not
        run (not in the arrays).
    """
    if not 0 <= jitter < min(ratios, default=1.0):
        raise ValueError(f"'jitter' must be >= 0 and below the smallest ratio: {jitter!r}")
    if repeats < 1 or warmup < 0:
        raise ValueError(f"'repeats' must be >= 1 and 'warmup' >= 0: {repeats!r}, {warmup!r}")
    if any(not r > 0 for r in ratios) or any(not 0 < c < 1 for c in coverages):
        raise ValueError("'ratios' must be > 0 and 'coverages' in (0, 1)")
    trk = make_tracker(tracker)
    rend = renderer if renderer is not None else Renderer(camera, render_size)
    w_px, h_px = rend.output_size_px
    sx, _ = render_pixel_size(camera.pixel_size, camera.image_size_px, rend.output_size_px)
    radius = float(target_radius)
    rows: list[tuple[float, float, float, float, bool, float, bool]] = []
    total, done = len(coverages) * len(ratios), 0
    for ic, cov in enumerate(coverages):
        f = float(focal_length_for_coverage(cov, _DISTANCE_M, radius, camera=camera, exact=True))
        f_px = f / sx
        for ir, rho in enumerate(ratios):
            for rep in range(repeats):
                rng = np.random.default_rng(np.random.SeedSequence([seed, ic, ir, rep]))
                jumped = float(rho) + float(rng.uniform(-jitter, jitter))
                row = _one_trial(trk, rend, rng, f, f_px, jumped, warmup, fps, radius, (w_px, h_px))
                if row is not None:
                    rows.append((cov, rho, *row))
            done += 1
            if progress is not None:
                progress(done, total)
    a = np.array([(*r[:4], r[5]) for r in rows], dtype=np.float64).reshape(-1, 5)
    return JumpTrials(
        tracker=trk.name,
        coverage=a[:, 0],
        nominal_ratio=a[:, 1],
        ratio=a[:, 2],
        roi_radius_px=a[:, 3],
        failed=np.array([r[4] for r in rows], dtype=bool),
        iou=a[:, 4],
        valid=np.array([r[6] for r in rows], dtype=bool),
    )


def _one_trial(
    trk: object,
    rend: Renderer,
    rng: np.random.Generator,
    f: float,
    f_px: float,
    rho: float,
    warmup: int,
    fps: float,
    radius: float,
    size: tuple[int, int],
) -> tuple[float, float, bool, float, bool] | None:
    """One trial: (measured ratio, ROI radius [px], failed, IoU, valid), or None if no direction
    keeps the jumped ROI in the frame."""
    from uavcine.vision.trackers import Tracker

    assert isinstance(trk, Tracker)
    w_px, h_px = size
    psi = float(rng.uniform(-math.pi, math.pi))
    speed = float(rng.uniform(*_SPEED_M_S))
    altitude = float(rng.choice(_ALTITUDES_M))
    azimuth = float(rng.uniform(-math.pi, math.pi))
    start = np.array([rng.uniform(0.0, 2000.0), rng.uniform(0.0, 2000.0), radius])
    horizontal = math.sqrt(max(_DISTANCE_M**2 - altitude**2, 0.0))
    x_tcs = np.array([horizontal * math.cos(azimuth), horizontal * math.sin(azimuth), altitude])
    wcs_from_tcs = _rot_z(psi)
    offset = wcs_from_tcs @ x_tcs
    direction = wcs_from_tcs @ np.array([1.0, 0.0, 0.0])
    body = tcs_from_wcs_rotation(np.float64(psi))
    theta = float(rng.uniform(0.0, 2 * math.pi))  # replaced below if it leaves the frame
    candidates = rng.uniform(0.0, 2 * math.pi, 64)

    def view(j: int, shift: FloatArray | None = None) -> tuple[FloatArray, FloatArray, FloatArray]:
        target = start + direction * speed * j / fps
        cam = target + offset
        rot = cam_from_wcs(cam, target, psi)
        if shift is not None:
            cam = cam + shift
        return cam, rot, target

    n_frames = warmup + 2
    frames = []
    for j in range(n_frames - 1):
        cam, rot, target = view(j)
        frames.append(rend.render(cam, rot, f, target, radius, target_body_from_wcs=body))
    before = frames[-1].roi_clipped
    r = float(roi_radius_px(before))
    d = rho * r
    cx, cy = before[0] + before[2] / 2, before[1] + before[3] / 2
    hw, hh = before[2] / 2, before[3] / 2

    def fits(t: float) -> bool:
        u, v = cx + d * math.cos(t), cy + d * math.sin(t)
        return bool(u - hw >= 1 and u + hw <= w_px - 1 and v - hh >= 1 and v + hh <= h_px - 1)

    if not fits(theta):
        ok = [float(t) for t in candidates if fits(float(t))]
        if not ok:
            return None
        theta = ok[0]
    # Displace the camera in its image plane: the image moves the other way, by f_px a / depth.
    cam, rot, target = view(n_frames - 1)
    depth = float(rot[2] @ (target - cam))
    a = d * depth / f_px
    shift = -a * (math.cos(theta) * rot[0] + math.sin(theta) * rot[1])
    cam, rot, target = view(n_frames - 1, shift)
    jumped = rend.render(cam, rot, f, target, radius, target_body_from_wcs=body)
    frames.append(jumped)

    trk.init(frames[0].image, frames[0].roi_clipped)
    valid = True
    for fr in frames[1:-1]:
        ok_flag, box = trk.update(fr.image)
        if failure_mask(np.asarray(box), fr.roi_clipped, ok_flag):
            valid = False
            break
    truth = jumped.roi_clipped
    measured = float(centre_error_px(truth, before)) / r if jumped.visible else math.nan
    if not valid or not math.isfinite(measured) or measured <= 0:
        return (measured if math.isfinite(measured) else rho, r, False, math.nan, False)
    ok_flag, box = trk.update(jumped.image)
    b = np.asarray(box, dtype=np.float64)
    failed = bool(failure_mask(b, truth, ok_flag))
    overlap = float(iou(b, truth)) if np.isfinite(b).all() else math.nan
    return (measured, r, failed, overlap, True)


# --------------------------------------------------------------------------------------------
# Calibration of every tracker
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, eq=False)
class TrackerCalibration:
    """One tracker's trials and fits.

    Attributes
    ----------
    trials : JumpTrials
        The experiment.
    pooled : ThresholdFit
        Fit over every valid trial: the tracker's w.
    by_coverage : dict of float to ThresholdFit
        Fit per coverage (w varies with the ROI size for fixed-pixel search regions).
    seconds : float
        Wall time of the trials [s].
    """

    trials: JumpTrials
    pooled: ThresholdFit
    by_coverage: dict[float, ThresholdFit]
    seconds: float

    @property
    def invalid(self) -> int:
        """Trials left out because the tracker failed during the warm-up."""
        return int(np.count_nonzero(~self.trials.valid))


def calibrate(
    trackers: Sequence[str] = TRACKER_NAMES,
    *,
    coverages: Sequence[float] = CALIBRATION_COVERAGES,
    ratios: Sequence[float] = CALIBRATION_RATIOS,
    repeats: int = 8,
    seed: int = 0,
    n_boot: int = 500,
    render_size: tuple[int, int] = (640, 360),
    progress: Callable[[str, int, int], None] | None = None,
) -> dict[str, TrackerCalibration]:
    """Run :func:`jump_trials` and :func:`fit_threshold` for each tracker.

    Parameters
    ----------
    trackers : sequence of str
        Tracker names.
    coverages, ratios, repeats, seed, render_size
        As for :func:`jump_trials`.
    n_boot : int
        Bootstrap resamples per fit.
    progress : callable, optional
        ``progress(tracker, done, total)``.

    Returns
    -------
    dict of str to TrackerCalibration
    """
    renderer = Renderer(ZENMUSE_Z30, render_size)
    out: dict[str, TrackerCalibration] = {}
    for name in trackers:
        t0 = time.perf_counter()
        cb = None if progress is None else (lambda d, t, n=name: progress(n, d, t))
        trials = jump_trials(
            name,
            coverages=coverages,
            ratios=ratios,
            repeats=repeats,
            seed=seed,
            renderer=renderer,
            progress=cb,
        )
        seconds = time.perf_counter() - t0
        pooled = fit_threshold(*trials.select(), n_boot=n_boot, seed=seed)
        by_cov = {c: fit_threshold(*trials.select(c), n_boot=n_boot, seed=seed) for c in coverages}
        out[trials.tracker] = TrackerCalibration(trials, pooled, by_cov, seconds)
    return out


# --------------------------------------------------------------------------------------------
# Precision and recall with w = 1.5 and with the calibrated w
# --------------------------------------------------------------------------------------------


def compare_w(
    trackers: Sequence[str],
    w: Mapping[str, float],
    config: EvaluationConfig = COMPARISON_CONFIG,
    *,
    render_size: tuple[int, int] = (640, 360),
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, dict[str, dict[str, dict[str, float | int | None]]]]:
    """Score the rule against each tracker with the paper's w and with a calibrated w.

    The tracker's failures do not depend on R_max (the loop places the camera and sets the focal
    length without it), so each tracker runs once per cell; only the rule's prediction is
    recomputed with ``AdaptiveRMax(w[tracker])`` (a second vectorised closed loop).

    Parameters
    ----------
    trackers : sequence of str
        Tracker names.
    w : mapping of str to float
        Calibrated w per tracker (> 1, an :class:`AdaptiveRMax` requirement; smaller values are
        raised to 1.01).
    config : EvaluationConfig
        The run (``sim.r_max`` is replaced by w = 1.5 and by the calibrated w).
    render_size : (int, int)
        (W, H) of the renders.
    workers : int
        Processes (:func:`uavcine.experiments.tracker_pool.run_cell_jobs`).
    progress : callable, optional
        ``progress(done, total)`` in tracked clips.

    Returns
    -------
    dict
        ``out[tracker][label][row]`` with label ``"w=1.5"`` or ``"w=calibrated"`` and row a shot
        name or ``"mean"``: precision, recall, f1 and counts
        (:meth:`uavcine.experiments.metrics.Scores.as_dict`), plus ``out[tracker]["info"]`` with
        the w used and the tracker's failure rate, and ``out[tracker]["agreement_geometric"]`` and
        ``["agreement_jump"]`` per shot and ``"all"``
        (:func:`uavcine.experiments.tracker_eval.agreement_row`, w = 1.5).
    """
    clips = config.clips()
    positions = np.stack([c.position for c in clips])
    z_target, z_uav, lag = config.noise(clips)
    sigma = config.noise_sigma
    measured = positions + lag + sigma * z_target
    uav = sigma * z_uav
    base = replace(config.sim, r_max=AdaptiveRMax(PAPER_W))
    reading = (base.q_estimator, base.ground_truth)
    grid = [(m, s) for m in config.motions for s in config.shots]
    names = [make_tracker(t).name for t in trackers]
    jobs = [
        CellJob(
            kind="main",
            sigma=sigma,
            motion=m,
            shot=s,
            tracker=name,
            true_positions=positions,
            measured_positions=measured,
            uav_errors=uav,
            duration_s=config.duration_s,
            sim=base,
            readings=(reading,),
            reinit="same",
        )
        for name in names
        for m, s in grid
    ]
    total, done = len(jobs) * len(clips), 0

    def tick(n: int) -> None:
        nonlocal done
        done += n
        if progress is not None:
            progress(done, total)

    runs = run_cell_jobs(jobs, render_size=render_size, workers=workers, on_clip=tick)
    out: dict[str, dict[str, dict[str, dict[str, float | int | None]]]] = {}
    for i, name in enumerate(names):
        w_cal = max(float(w[name]), 1.01)
        alt = replace(base, r_max=AdaptiveRMax(w_cal))
        conf: dict[str, dict[tuple[ShotType, MotionType], Confusion]] = {
            "w=1.5": {},
            "w=calibrated": {},
        }
        failures = judged = 0
        agree: dict[str, dict[ShotType, Confusion]] = {
            "geometric": {s: Confusion() for s in config.shots},
            "jump": {s: Confusion() for s in config.shots},
        }
        for k, (m, s) in enumerate(grid):
            run = runs[i * len(grid) + k]
            cell = run.tracked
            conf["w=1.5"][(s, m)] = cell.judged_pair(run.variants.labels[reading][0], cell.failure)
            other = simulate_variants(
                positions,
                measured,
                uav,
                protocol_motion(m, config.duration_s),
                s.coverage,
                alt,
                [reading],
            )
            conf["w=calibrated"][(s, m)] = cell.judged_pair(other.labels[reading][0], cell.failure)
            geo = cell.judged_pair(run.variants.labels[reading][1], cell.failure)
            agree["geometric"][s] = agree["geometric"][s] + geo
            agree["jump"][s] = agree["jump"][s] + cell.judged_pair(cell.jump_failure, cell.failure)
            failures += int(np.count_nonzero(cell.failure & cell.judged))
            judged += int(np.count_nonzero(cell.judged))
        out[name] = {
            label: {
                **{
                    s.value: aggregate(c[(s, m)] for m in config.motions).as_dict()
                    for s in config.shots
                },
                "mean": aggregate(c.values()).as_dict(),
            }
            for label, c in conf.items()
        }
        out[name]["info"] = {
            "w": {"w": round(w_cal, 4)},
            "tracker_failure_rate": {"all": round(failures / judged, 6) if judged else None},
        }
        for kind, by_shot in agree.items():
            out[name][f"agreement_{kind}"] = {
                **{s.value: agreement_row([c]) for s, c in by_shot.items()},
                "all": agreement_row(by_shot.values()),
            }
    return out


# --------------------------------------------------------------------------------------------
# Script: python -m uavcine.experiments.calibration
# --------------------------------------------------------------------------------------------

_CAL_BEGIN, _CAL_END = "<!-- calibration:begin -->", "<!-- calibration:end -->"
_CMP_BEGIN, _CMP_END = "<!-- comparison:begin -->", "<!-- comparison:end -->"
_AGR_BEGIN, _AGR_END = "<!-- agreement:begin -->", "<!-- agreement:end -->"


def _fmt(v: float, digits: int = 2) -> str:
    return "n/a" if not math.isfinite(v) else f"{v:.{digits}f}"


def _w_cell(fit: ThresholdFit) -> str:
    if fit.censored == "above" and not math.isfinite(fit.w):
        return f"> {_fmt(fit.ci_low)}"
    if fit.censored == "below" and not math.isfinite(fit.w):
        return f"< {_fmt(fit.ci_high)}"
    mark = {"above": " (beyond the grid)", "below": " (below the grid)"}.get(fit.censored, "")
    return f"{_fmt(fit.w)} [{_fmt(fit.ci_low)}, {_fmt(fit.ci_high)}]{mark}"


def calibration_table(cal: Mapping[str, TrackerCalibration]) -> str:
    """The markdown table of a calibration (the block of docs/trackers.md)."""
    covs = sorted({c for tc in cal.values() for c in tc.by_coverage})
    head = ["tracker", "w [95 % CI] (pooled)", "spread s", "w isotonic"]
    head += [f"w at c = {c:g}" for c in covs]
    head += ["trials (fails)", "warm-up losses", "time [s]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, tc in cal.items():
        p = tc.pooled
        row = [name, _w_cell(p), _fmt(p.spread), _fmt(p.w_isotonic)]
        row += [_fmt(tc.by_coverage[c].w) if c in tc.by_coverage else "" for c in covs]
        row += [f"{p.trials} ({p.failures})", str(tc.invalid), f"{tc.seconds:.0f}"]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def comparison_table(cmp: Mapping[str, Mapping[str, Mapping[str, Mapping[str, object]]]]) -> str:
    """The markdown table of :func:`compare_w` (the comparison block of docs/trackers.md)."""

    def f(v: object) -> str:
        return "n/a" if v is None else f"{float(v):.3f}"  # type: ignore[arg-type]

    head = ["tracker", "w", "row", "tracker fails", "P / R / F (w = 1.5)", "P / R / F (w cal.)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, d in cmp.items():
        info = d["info"]
        rows = [k for k in d["w=1.5"] if k != "mean"] + ["mean"]
        for r in rows:
            a, b = d["w=1.5"][r], d["w=calibrated"][r]
            fails = int(a["tp"]) + int(a["fn"])  # type: ignore[call-overload]
            n = sum(int(a[k]) for k in ("tp", "fp", "tn", "fn"))  # type: ignore[call-overload]
            cells = [
                name if r == rows[0] else "",
                f"{float(info['w']['w']):.2f}" if r == rows[0] else "",  # type: ignore[arg-type]
                r,
                f"{fails / n:.1%}" if n else "n/a",
                " / ".join(f(a[k]) for k in ("precision", "recall", "f1")),
                " / ".join(f(b[k]) for k in ("precision", "recall", "f1")),
            ]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def agreement_table(cmp: Mapping[str, Mapping[str, Mapping[str, Mapping[str, object]]]]) -> str:
    """The markdown table of the geometric and jump ground truths against each tracker."""

    def pct(v: object) -> str:
        return "n/a" if v is None else f"{float(v):.1%}"  # type: ignore[arg-type]

    head = ["tracker", "row", "frames", "agree", "kappa", "geom. fail", "tracker fail",
            "both", "geom. only", "tracker only", "jump agree", "jump fail"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, d in cmp.items():
        geo, jump = d["agreement_geometric"], d["agreement_jump"]
        rows = [k for k in geo if k != "all"] + ["all"]
        for r in rows:
            g, j = geo[r], jump[r]
            kappa = g["kappa"]
            cells = [
                name if r == rows[0] else "",
                r,
                str(g["frames"]),
                pct(g["agreement"]),
                "n/a" if kappa is None else f"{float(kappa):.2f}",  # type: ignore[arg-type]
                pct(g["geometric_failure_rate"]),
                pct(g["tracker_failure_rate"]),
                str(g["both_fail"]),
                str(g["geometric_only"]),
                str(g["tracker_only"]),
                pct(j["agreement"]),
                pct(j["geometric_failure_rate"]),
            ]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _replace_block(text: str, begin: str, end: str, body: str) -> str:
    block = f"{begin}\n{body}\n{end}"
    if begin in text and end in text:
        i, j = text.index(begin), text.index(end) + len(end)
        return text[:i] + block + text[j:]
    return text.rstrip("\n") + "\n\n" + block + "\n"


def _update_doc(path: Path, begin: str, end: str, body: str) -> None:
    text = path.read_text(encoding="utf-8") if path.is_file() else "# Trackers\n"
    write_text(path, _replace_block(text, begin, end, body))


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m uavcine.experiments.calibration``: calibrate w per tracker, print and document
    it."""
    ap = argparse.ArgumentParser(
        prog="python -m uavcine.experiments.calibration", description=__doc__
    )
    ap.add_argument("--trackers", nargs="+", default=list(TRACKER_NAMES))
    ap.add_argument("--repeats", type=int, default=8, help="trials per (coverage, ratio)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--boot", type=int, default=500, help="bootstrap resamples")
    ap.add_argument("--doc", type=Path, default=Path("docs/trackers.md"))
    ap.add_argument("--no-doc", action="store_true", help="do not rewrite the doc's tables")
    ap.add_argument("--json", type=Path, default=None, help="write the fits here")
    ap.add_argument(
        "--compare", action="store_true", help="also run w = 1.5 vs calibrated (minutes)"
    )
    ap.add_argument(
        "--compare-only",
        action="store_true",
        help="skip the calibration; compare with the shipped TRACKER_W",
    )
    ap.add_argument("--workers", type=int, default=1, help="processes for the comparison")
    args = ap.parse_args(argv)
    command = " ".join(
        ["python -m uavcine.experiments.calibration", *(sys.argv[1:] if argv is None else argv)]
    )

    t_all = time.perf_counter()
    w_used: dict[str, float] = {}
    doc: dict[str, object] = {}
    if not args.compare_only:

        def report(name: str, done: int, total: int) -> None:
            if done == total or done % 12 == 0:
                print(f"  {name}: {done}/{total}", file=sys.stderr, flush=True)

        cal = calibrate(
            args.trackers, repeats=args.repeats, seed=args.seed, n_boot=args.boot, progress=report
        )
        table = calibration_table(cal)
        seconds = time.perf_counter() - t_all
        print(table)
        w_used = {n: tc.pooled.w for n, tc in cal.items()}
        print("\nTRACKER_W = {")
        for n, tc in cal.items():
            print(f'    "{n}": {tc.pooled.w:.2f},  # 95 % CI {_w_cell(tc.pooled)}')
        print("}")
        print(f"\ncalibration: {seconds:.0f} s", file=sys.stderr)
        doc["calibration"] = {
            n: {
                "pooled": tc.pooled.as_dict(),
                "by_coverage": {f"{c:g}": fit.as_dict() for c, fit in tc.by_coverage.items()},
                "seconds": round(tc.seconds, 1),
                "warmup_losses": tc.invalid,
            }
            for n, tc in cal.items()
        }
        if not args.no_doc:
            note = (
                f"Command: `{command}` ({len(CALIBRATION_COVERAGES)} coverages x "
                f"{len(CALIBRATION_RATIOS)} jump ratios x {args.repeats} trials per tracker, "
                f"640x360, {args.boot} bootstrap resamples); it took {seconds:.0f} s."
            )
            _update_doc(args.doc, _CAL_BEGIN, _CAL_END, table + "\n\n" + note)
    else:
        w_used = {make_tracker(n).name: TRACKER_W[make_tracker(n).name] for n in args.trackers}
    if args.compare or args.compare_only:
        finite = {n: v for n, v in w_used.items() if math.isfinite(v)}
        t0 = time.perf_counter()
        last = [0.0]

        def tick(done: int, total: int) -> None:
            now = time.perf_counter()
            if now - last[0] > 30 or done == total:
                last[0] = now
                print(f"  comparison: {done}/{total} clips", file=sys.stderr, flush=True)

        cmp = compare_w(list(finite), finite, workers=args.workers, progress=tick)
        seconds = time.perf_counter() - t0
        table = comparison_table(cmp)
        print(table)
        print()
        print(agreement_table(cmp))
        print(f"\ncomparison: {seconds:.0f} s", file=sys.stderr)
        doc["comparison"] = cmp
        if not args.no_doc:
            cfg = COMPARISON_CONFIG
            note = (
                f"Command: `{command}` ({cfg.synthetic} synthetic cyclists x {cfg.duration_s:g} s, "
                f"{len(cfg.motions)} motions x {len(cfg.shots)} shots, sigma = "
                f"{cfg.noise_sigma:g} m, reinit 'same', 640x360); it took {seconds:.0f} s "
                f"with {args.workers} worker(s)."
            )
            _update_doc(args.doc, _CMP_BEGIN, _CMP_END, table + "\n\n" + note)
            _update_doc(args.doc, _AGR_BEGIN, _AGR_END, agreement_table(cmp) + "\n\n" + note)
    if args.json is not None:
        write_text(args.json, json.dumps(doc, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

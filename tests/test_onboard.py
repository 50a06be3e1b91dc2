"""The on-board kernel (uavcine.loop.onboard): its pieces equal the batch forms, the monitor and the
governor judge the same inputs alike through it, and nothing else recomputes its physics."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from uavcine.estimation.exceedance import FAR, disk_exceedance_one
from uavcine.estimation.failure import disk_exceedance
from uavcine.experiments.scenarios import scenario
from uavcine.loop.config import SimulationConfig
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.constraints_scalar import fmax_radii
from uavcine.model.displacement import tracker_f_max, tracker_f_max_radii
from uavcine.model.feasibility import (
    AdaptiveRMax,
    radius_model,
    rule_f_max,
    rule_radius,
    rule_radius_one,
    tracker_limit,
)
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType
from uavcine.onboard.governor import ShotGovernor
from uavcine.onboard.monitor import FeasibilityMonitor

SRC = Path(__file__).resolve().parents[1] / "src" / "uavcine"


def _rows(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    x = rng.normal(0.0, 20.0, (n, 3))
    q = rng.normal(0.0, 3.0, (n, 3))
    x[:5, :2] = 0.0  # straight above or below
    q[5:10] = 0.0  # no deviation
    q[10:15] = x[10:15] * 0.5  # along the line of sight
    q[15:20] = x[15:20] * 40.0  # the deviated target behind the camera
    q[20:25] = 0.0
    q[20:25, 2] = rng.normal(0.0, 3.0, 5)  # vertical only, above: special geometry
    x[20:25, :2] = 0.0
    return x, q


@pytest.mark.parametrize("pixel", [(2.9e-6, 2.9e-6), (2.4e-6, 3.1e-6)])
def test_scalar_eq1_is_the_vectorised_kernel_to_the_bit(pixel: tuple[float, float]) -> None:
    rng = np.random.default_rng(3)
    x, q = _rows(rng, 400)
    radii = [0.0, 37.5, 243.0, 1e-3]
    want = tracker_limit(
        x[:, None, :], q[:, None, :], np.array(radii)[None, :].repeat(len(x), 0), fps=30.0,
        pixel_size=pixel,
    )  # fmt: skip
    got = [fmax_radii(tuple(a), tuple(b), radii, 30.0, *pixel) for a, b in zip(x, q, strict=True)]
    np.testing.assert_array_equal(np.array(got), want)
    assert np.isinf(want).any() and (want[:, 1:] == 0).any() and (want[:, 0] == 0).all()


def test_scalar_rule_is_the_batch_rule() -> None:
    rng = np.random.default_rng(5)
    x, q = _rows(rng, 200)
    r = rng.uniform(0.0, 300.0, len(x))
    box = rng.normal(0.0, 150.0, (len(x), 2))
    box[:20] = 0.0
    want = rule_f_max("tracker", x, q, r, fps=30.0, pixel_size=(2.4e-6, 3.1e-6), box_px=box)
    got = [
        tracker_f_max(*a, *b, *o, float(c), fps=30.0, pixel_size=(2.4e-6, 3.1e-6))
        for a, b, c, o in zip(x.tolist(), q.tolist(), r, box.tolist(), strict=True)
    ]
    np.testing.assert_array_equal(np.array(got), want)
    assert (want == 0).any() and (want > 0).any()
    # The kernel's form, G once for several (reach, box) pairs: each tracker_f_max's to the bit.
    pix = (2.4e-6, 3.1e-6)
    for a, b, o in zip(x.tolist(), q.tolist(), box.tolist(), strict=True):
        radii = [0.0, 37.5, 243.0, 1e3]
        bu, bv = [o[0], 0.0, -o[0], 3.0 * o[0]], [o[1], 0.0, o[1], -3.0 * o[1]]
        many = tracker_f_max_radii(*a, *b, bu, bv, radii, fps=30.0, sx=pix[0], sy=pix[1])
        one = [tracker_f_max(*a, *b, u, v, r, fps=30.0, pixel_size=pix)
               for u, v, r in zip(bu, bv, radii, strict=True)]  # fmt: skip
        assert many == one
        # One box for every reach (the monitor's): each reach's value with that box.
        same = tracker_f_max_radii(*a, *b, o[0], o[1], radii, fps=30.0, sx=pix[0], sy=pix[1])
        assert same == [tracker_f_max(*a, *b, o[0], o[1], r, fps=30.0, pixel_size=pix)
                        for r in radii]  # fmt: skip
    kcf = radius_model("kcf")
    rois = [60.0, 200.0, 480.0]
    for box in ((0.0, 0.0), (900.0, -300.0), (2000.0, 0.0), (np.inf, 0.0)):
        want = rule_radius(kcf, rois, 1920, 1080, rule="tracker", box_px=np.array([box] * 3))
        got = rule_radius_one(kcf, rois, 1920, 1080, rule="tracker", box_u_px=box[0],
                              box_v_px=box[1])  # fmt: skip
        np.testing.assert_array_equal(got, want)
    # One box per ROI (the governor's candidates), a repeated border among them.
    boxes = np.array([(0.0, 0.0), (900.0, -300.0), (900.0, -300.0), (2000.0, 0.0), (np.inf, 0.0)])
    rois5 = [60.0, 200.0, 480.0, 200.0, 60.0]
    want = rule_radius(kcf, rois5, 1920, 1080, rule="tracker", box_px=boxes)
    got = rule_radius_one(kcf, rois5, 1920, 1080, rule="tracker", box_u_px=boxes[:, 0].tolist(),
                          box_v_px=boxes[:, 1].tolist())  # fmt: skip
    np.testing.assert_array_equal(got, want)
    assert len(set(want.tolist())) > 2
    paper = AdaptiveRMax()
    assert rule_radius_one(paper, rois, 1920, 1080) == rule_radius(paper, rois, 1920, 1080).tolist()


def test_one_pfailure_kernel_is_the_batch_algorithm() -> None:
    rng = np.random.default_rng(7)
    worst_aniso = worst_iso = 0.0
    for i in range(400):
        r = 10 ** rng.uniform(0, 3)
        s1, s2 = r * 10 ** rng.uniform(-2, 0.5, 2)
        th = rng.uniform(0, np.pi)
        c, s = np.cos(th), np.sin(th)
        rot = np.array([[c, -s], [s, c]])
        cov = rot @ np.diag([s1 * s1, s2 * s2]) @ rot.T
        if i % 4 == 0:
            cov = np.eye(2) * s1 * s1
        m = rng.normal(0.0, r, 2)
        want = float(disk_exceedance(m, cov, r))
        got = disk_exceedance_one(m[0], m[1], cov[0, 0], cov[0, 1], cov[1, 1], r)
        if i % 4 == 0:
            worst_iso = max(worst_iso, abs(got - want))  # Marcum's Q against the quadrature
        else:
            worst_aniso = max(worst_aniso, abs(got - want))  # the same integral
    assert worst_aniso < 1e-12 and worst_iso < 1e-12
    # The cut-off is the batch's (estimation.failure takes FAR from the kernel).
    iso = (1.0, 0.0, 1.0)
    assert disk_exceedance_one(0.0, 0.0, *iso, FAR + 0.01) == 0.0
    assert disk_exceedance_one(0.0, FAR + 1.01, *iso, 1.0) == 1.0


CASES = {
    "tools": {},  # TOOL_DEFAULTS: the tracker rule, KCF's reach
    "paper": {"rule": "paper", "r_max": AdaptiveRMax()},
    "tracker-paper-radius": {"rule": "tracker", "r_max": AdaptiveRMax()},
    "paper-csrt": {"rule": "paper", "r_max": radius_model("csrt")},
}


@pytest.mark.parametrize("estimator", ["kf-cv", "kf-ca", "polyfit-9"])
@pytest.mark.parametrize("case", list(CASES))
def test_monitor_and_governor_judge_the_same_inputs_alike(case: str, estimator: str) -> None:
    """Same fixes, boxes, rule, radius model and estimator: the monitor's P(failure) of the
    requested shot and the fixed governor's are the same, frame for frame, and both command the
    same focal length from the same placement."""
    settings = CASES[case]
    sc = scenario("canopy")
    d = sc.draw(synthetic=1, duration_s=8.0, fps=30.0, seed=3)
    mot = sc.motion(MotionType.ORBIT, 8.0)
    monitor = FeasibilityMonitor(
        ZENMUSE_Z30, ShotType.CU, mot, fps=30.0, q_estimator=estimator, sigma=sc.sigma, **settings
    )
    cfg = SimulationConfig(**settings) if settings else None
    governor = ShotGovernor(
        ZENMUSE_Z30, ShotType.CU, mot, policy="fixed", config=cfg, sigma=sc.sigma,
        q_estimator=estimator,
    )  # fmt: skip
    rng = np.random.default_rng(0)
    judged = 0
    boxes = 0
    for k in range(d.measured.shape[1]):
        fix = d.measured[0, k]
        box = None
        if k >= 3:
            box = (float(rng.normal(0, 60)), float(rng.normal(0, 40)))
            boxes += 1
        dm = monitor.update(k / 30.0, (0.0, 0.0, 0.0), fix, box_offset_px=box)
        dg = governor.update(k / 30.0, (0.0, 0.0, 0.0), fix, box_offset_px=box)
        if dm.reason == "warmup":
            assert dg.reason == "warmup"
            continue
        judged += 1
        assert dg.t == pytest.approx(dm.t, abs=1e-12)
        assert dg.focal_length == pytest.approx(min(max(dm.f_s, 0.0043), 0.129), rel=1e-12)
        # (P = 1 - the integral: in the far tail, rounding of 1 leaves ~1e-15 absolute.)
        assert dg.p_fail == pytest.approx(dm.p_fail, rel=1e-9, abs=1e-14)
    assert judged > 200 and boxes > 100


#: The on-board kernel's modules: the only on-line code that computes placement, Eq (1) or
#: P(failure) (with the batch owners they call).
KERNEL = {"loop/onboard.py", "estimation/exceedance.py", "model/constraints_scalar.py"}
#: The on-line consumers: they take every frame quantity from the kernel.
ON_LINE = ("onboard/monitor.py", "onboard/governor.py")
#: The physics' functions (and their batch owners) no on-line consumer may import: the kernel
#: calls them.
PHYSICS = {
    "predict", "velocity", "camera_rows", "image_gaussian", "offset_per_m", "max_focal_length",
    "tracker_limit", "rule_f_max", "tracker_f_max", "tracker_f_max_radii", "pixel_search_limit",
    "fmax_radii",
    "disk_exceedance", "disk_exceedance_one", "rice_exceedance", "rule_radius", "rule_radius_one",
    "scalar_position",
}  # fmt: skip
#: The math a consumer may still call: diagnostics (the position error), constants.
ALLOWED_MATH = {"dist", "nan", "inf"}


def _tree(rel: str) -> ast.Module:
    return ast.parse((SRC / rel).read_text(encoding="utf-8"))


@pytest.mark.parametrize("rel", ON_LINE)
def test_no_on_line_consumer_recomputes_the_kernel(rel: str) -> None:
    tree = _tree(rel)
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("uavcine"):
            bad = {a.name for a in node.names} & PHYSICS
            if node.module != "uavcine.loop.onboard":
                assert not bad, f"{rel} imports {bad} from {node.module}: the kernel calls them"
            assert node.module not in {
                "uavcine.estimation.failure",
                "uavcine.model.constraints",
                "numpy",
            }, f"{rel} imports {node.module}"
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            if node.value.id == "math":
                assert node.attr in ALLOWED_MATH, f"{rel} computes math.{node.attr}"
            assert node.value.id not in {"np", "numpy"} or node.attr in {"flatnonzero"}, (
                f"{rel} uses numpy per frame: np.{node.attr}"
            )


def test_the_kernel_constants_have_one_owner() -> None:
    """The 8.5-sigma cut-off, the causal variance 19 sigma^2 (as literals, in the physics'
    packages) and the P(failure) integrals are written once, in the kernel's modules (and the
    batch's Marcum Q)."""
    erf_users, literals = set(), set()
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        if rel.startswith("data/"):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Attribute) and node.attr in {"erf", "erfc", "chndtr"}:
                erf_users.add(rel)
            if isinstance(node, ast.ImportFrom) and any(
                a.name in {"chndtr", "erf", "erfc"} for a in node.names
            ):
                erf_users.add(rel)
            if (
                rel.split("/")[0]
                in {
                    "model",
                    "estimation",
                    "loop",
                    "governing",
                    "onboard",
                    "preflight",
                    "postflight",
                }
                and isinstance(node, ast.Constant)
                and node.value in (8.5, 19.0)
                and (type(node.value) is float)
            ):
                literals.add(rel)
    assert erf_users <= {"estimation/exceedance.py", "estimation/failure.py"}, erf_users
    assert literals <= {"estimation/exceedance.py"}, literals

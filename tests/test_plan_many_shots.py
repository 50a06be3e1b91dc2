"""Plans of many short shots (issue 19, item 2): accepted, judged shot by shot, and summarised.

The format allows 10^4 shots; with shots of 0.04 s (one or two judged frames at 30 fps) the cost
is per shot, not per frame (``benchmarks/bench_plan_shots.py`` times 10^3 and 10^4). Here a few
hundred keep the test fast.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from clirun import run_cli
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.feasibility import AdaptiveRMax, FixedRMax
from uavcine.model.shots import SHOT_TYPES, focal_length_for_coverage
from uavcine.model.tracker_models import tracker_model
from uavcine.preflight.fixes import judge_frames, planned_fmax
from uavcine.preflight.plan_check import check_plan
from uavcine.preflight.plans import load_plan
from uavcine.report.plan import MAX_LABELLED_SHOTS, map_figure

MOTIONS = ("chase", "orbit", "lts")
TYPES = ("LS", "MS", "MCU")


def _plan(path: Path, shots: int, duration: float = 0.04) -> Path:
    plan = {
        "target": {"synthetic": {"seed": 3, "duration": 1.0 + 0.1 * shots}},
        "estimator": {"fps": 30},
        "shots": [
            {
                "motion": MOTIONS[k % 3],
                "shot": TYPES[k % 2],
                "start": round(0.5 + 0.1 * k, 6),
                "duration": duration,
            }
            for k in range(shots)
        ],
    }
    path.write_text(json.dumps(plan), encoding="utf-8")
    return path


def test_a_plan_of_many_short_shots_is_accepted_and_judged(tmp_path, capsys):
    n = 300
    out = tmp_path / "out"
    plan = _plan(tmp_path / "many.json", n)
    args = ["check-plan", str(plan), "--out", str(out), "--no-report"]
    code, stdout, stderr = run_cli(capsys, *args)
    assert code in (0, 1), stderr
    assert "internal error" not in stdout + stderr
    summary = json.loads((out / "summary.json").read_text())
    shots = summary["shots"]
    assert len(shots) == n and [s["index"] for s in shots] == list(range(n))
    # 0.04 s at 30 fps: one or two frames, each judged (the warm-up is the frames before).
    assert {s["frames"] for s in shots} <= {1, 2} and all(s["frames"] for s in shots)
    assert sum(s["frames"] for s in shots) == summary["frames"]
    assert sum(s["infeasible_frames"] for s in shots) == summary["infeasible_frames"]
    assert [s["motion"] for s in shots[:3]] == ["chase", "orbit", "lts"]
    rows = (out / "timeline.csv").read_text().splitlines()
    assert len(rows) == 1 + summary["frames"]
    # The terminal lists the first shots and says how many more, and how many of them fail.
    listed = re.findall(r"^│ shot-(\d+) ", stdout, flags=re.M)
    assert listed[:40] == [str(k) for k in range(1, 41)]
    bad = sum(1 for s in shots[40:] if s["infeasible_frames"])
    assert f"... and {n - 40} more shots, {bad} of them with infeasible frames" in stdout
    assert summary["exit_code"] == code == (1 if summary["infeasible_frames"] else 0)


def _per_coverage(x, q, cov, camera, policy, radius, fps, exact, rule, box):
    """The columns judge_frames used to take with one call per coverage (the reference)."""
    dist = np.linalg.norm(x, axis=-1)
    kw = {"rule": rule, "box": box}
    f_s = focal_length_for_coverage(cov, dist, radius, camera=camera, exact=exact)
    f_max, r_max = planned_fmax(x, q, cov, camera, policy, fps, **kw)
    ok = []
    for shot in SHOT_TYPES:
        fk = focal_length_for_coverage(shot.coverage, dist, radius, camera=camera, exact=exact)
        mk, _ = planned_fmax(x, q, shot.coverage, camera, policy, fps, **kw)
        ok.append((fk <= mk) & (fk >= camera.focal_min) & (fk <= camera.focal_max))
    return f_s, f_max, np.broadcast_to(r_max, dist.shape), np.stack(ok, axis=-1)


@pytest.mark.parametrize("m", [1, 50])
@pytest.mark.parametrize("rule", ["paper", "fixed", "tracker"])
def test_judge_frames_is_one_call_per_coverage_to_the_bit(rule, m):
    rng = np.random.default_rng(19)
    x = rng.normal(0, 20, (m, 3)) + np.array([-25.0, 0, 8])
    q = rng.normal(0, 2, (m, 3))
    box = rng.normal(0, 300, (m, 2)) if rule == "tracker" else None
    policy = {"paper": AdaptiveRMax(), "fixed": FixedRMax(120.0)}.get(rule, tracker_model("kcf"))
    rule = "paper" if rule == "fixed" else rule
    cam = ZENMUSE_Z30
    args = (x, q, 0.37, cam, policy, 1.0, 30.0, True)
    cols = judge_frames(*args, rule=rule, box=box)
    f_s, f_max, r_max, ok = _per_coverage(*args, rule, box)
    np.testing.assert_array_equal(cols["f_s_m"], f_s)
    np.testing.assert_array_equal(cols["f_max_m"], f_max)
    np.testing.assert_array_equal(cols["r_max_px"], r_max)
    for k, s in enumerate(SHOT_TYPES):
        np.testing.assert_array_equal(cols[f"ok_{s.value}"], ok[:, k])
    if m > 1:  # a mix of verdicts: the comparison means something
        assert 0 < np.count_nonzero(ok) < ok.size


def test_the_map_of_many_shots_has_one_legend_entry_for_the_uav(tmp_path):
    check = check_plan(load_plan(_plan(tmp_path / "p.json", MAX_LABELLED_SHOTS + 1)))
    texts = [t.get_text() for t in map_figure(check).axes[0].get_legend().get_texts()]
    assert [t for t in texts if t.startswith("UAV")] == [f"UAV ({MAX_LABELLED_SHOTS + 1} shots)"]
    few = check_plan(load_plan(_plan(tmp_path / "q.json", 3)))
    texts = [t.get_text() for t in map_figure(few).axes[0].get_legend().get_texts()]
    assert [t for t in texts if t.startswith("UAV")] == [
        "UAV: shot-1 (chase LS)",
        "UAV: shot-2 (orbit MS)",
        "UAV: shot-3 (lts LS)",
    ]

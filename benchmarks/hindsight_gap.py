"""The hindsight bound against the smooth policy in the bound's own model, and its duality gap.

For one ``canopy`` cell (CU requested, 6 synthetic riders x 60 s, seed 0; chase by default) builds
the governor's candidates as ``uavcine govern`` does (``experiments.governor_runs.run_cell``'s path
for the tools' estimator), runs the smooth policy, and prints, as shares of the frames, smooth's
fidelity and losses with each level held (the bound's model), the bound's schedule's, and the dual
upper bound on the most fidelity within smooth's losses (docs/governor.md, "The hindsight bound").

    .venv/bin/python benchmarks/hindsight_gap.py [--rule tracker --tracker kcf] [--motion chase]
"""

from __future__ import annotations

import argparse

import numpy as np

from uavcine.estimation.names import parse_estimator
from uavcine.experiments.governor_runs import GOVERNOR_ESTIMATOR
from uavcine.experiments.scenarios import scenario
from uavcine.governing import hindsight as hs
from uavcine.governing import policies as pol
from uavcine.governing.batch import governor_inputs
from uavcine.loop.config import SimulationConfig
from uavcine.loop.judging import judge_state
from uavcine.loop.loop_state import estimate_loop
from uavcine.loop.params import check_all
from uavcine.loop.simulation import simulate
from uavcine.model.motions import MotionType
from uavcine.model.shots import ShotType


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rule", default="tracker")
    ap.add_argument("--tracker", default="kcf")
    ap.add_argument("--motion", default="chase")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    given = {"rule": (a.rule, None), "tracker": (a.tracker, None), "seed": (a.seed, None)}
    sim = SimulationConfig.from_params({**check_all(given), "duration_s": 60.0})
    sc = scenario("canopy")
    d = sc.draw(synthetic=6, duration_s=60.0, fps=sim.fps, seed=a.seed)
    motion = sc.motion(MotionType.parse(a.motion), 60.0)
    spec = parse_estimator(sim.q_estimator)
    cu = ShotType.CU
    if spec is None:  # the paper's readings: their loop, the tools' estimator's Gaussian
        res = simulate(d.true, d.measured, d.uav_error, motion, cu.coverage, sim)
        gi = governor_inputs(
            res, d.true, d.measured, d.uav_error, sim, requested=cu.coverage,
            sigma=max(sc.sigma, 1e-3), sigma_t=d.sigma_t, estimator=GOVERNOR_ESTIMATOR,
        )  # fmt: skip
    else:
        state = estimate_loop(
            d.true, d.measured, d.uav_error, motion, sim, {sim.q_estimator: spec}, sigma=sc.sigma
        )[sim.q_estimator]
        gi = governor_inputs(
            judge_state(state, cu.coverage).result(), d.true, d.measured, d.uav_error, sim,
            requested=cu.coverage, sigma=max(sc.sigma, 1e-3), sigma_t=d.sigma_t, state=state,
        )  # fmt: skip
    s, fps = pol.Smoothness(), sim.fps
    lv = np.flatnonzero(gi.is_level)
    f_req = gi.focal(np.full(gi.displacement_per_m.shape[1:], gi.requested))
    step_in, step_out = pol.coverage_steps(gi.requested, f_req, sim.camera, fps, s)
    ref = pol.smooth_schedule(gi.grid[lv], gi.p_fail[..., lv], step_in, step_out, s, fps)
    fail = gi.fail[..., lv]
    f_s, l_s = hs.schedule_score(ref.levels, fail)
    hold = hs.min_shot_frames(s.min_shot_s, fps)
    b = hs.hindsight_bound(fail, int(l_s.sum()), hold, candidates=[ref.levels])
    n = fail.shape[0] * fail.shape[1]
    print(
        f"{a.rule}/{a.tracker}, canopy {a.motion}, seed {a.seed}, {n} frames: smooth F "
        f"{f_s.sum() / n:.4f} L {l_s.sum() / n:.4f}; bound's schedule F "
        f"{b.schedule.fidelity.sum() / n:.4f} L {b.schedule.losses.sum() / n:.4f}; dual bound "
        f"F <= {b.dual_fidelity / n:.4f} (lambda {b.lam:.2f})"
    )


if __name__ == "__main__":
    main()

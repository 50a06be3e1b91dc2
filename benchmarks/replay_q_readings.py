"""What q is in a replay, per estimator, on the shipped flight (docs/replay.md, "What q means in
a replay, measured"): ``python benchmarks/replay_q_readings.py``.

Replays ``mavic_pro.SRT`` against ``examples/replay-subject.gpx`` (``--camera mavic_pro``) with
``causal``, ``lookahead`` and ``kf-cv`` and prints, for each, the median and 95th percentile of
|q| [m/s] (for ``kf-cv`` its own one-frame prediction error: the replay's camera aims at the
filter's prediction), the track's own one-frame deviation from constant velocity
|p_{t+1} - 2 p_t + p_{t-1}| F [m/s], the median f_max [m], the mean P(failure) and the feasible
fraction of every shot type. Deterministic: no timing, no randomness.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uavcine.cli.replay import run_replay
from uavcine.postflight.replay import ReplayOptions

ROOT = Path(__file__).resolve().parent.parent
FLIGHT = ROOT / "src" / "uavcine" / "data" / "flightlogs" / "mavic_pro.SRT"
SUBJECT = ROOT / "examples" / "replay-subject.gpx"


def main() -> None:
    for name in ("causal", "lookahead", "kf-cv"):
        rep = run_replay(
            FLIGHT, target=SUBJECT, camera="mavic_pro", options=ReplayOptions(q_estimator=name)
        )
        tl = rep.timeline
        q = np.linalg.norm(np.column_stack([tl["q1_mps"], tl["q2_mps"], tl["q3_mps"]]), axis=1)
        p = np.column_stack([tl["subject_e_m"], tl["subject_n_m"], tl["subject_u_m"]])
        own = np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=1) * rep.options.fps
        feasible = {s.value: round(float(np.mean(tl[f"ok_{s.value}"])), 4) for s in rep.shots}
        print(
            f"{name}: {len(q)} frames, median |q| {np.median(q):.4f} m/s, 95th pct "
            f"{np.percentile(q, 95):.4f} m/s; track's own CV deviation {np.median(own):.4f} m/s; "
            f"median f_max {np.nanmedian(tl['f_max_m']) * 1e3:.1f} mm; mean P(failure) "
            f"{np.mean(tl['p_fail']):.4f}; feasible {feasible}"
        )


if __name__ == "__main__":
    main()

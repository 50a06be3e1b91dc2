"""Layer 4, the shot governor's core, shared by the pre-flight, post-flight and on-board tools:
the policies (:mod:`~uavcine.governing.policies`: fixed, fallback, probabilistic, smooth,
oracle) and the hindsight bound of the oracle (:mod:`~uavcine.governing.hindsight`, a dynamic
programme), the candidate coverages they choose among (:mod:`~uavcine.governing.candidates`) and
the batch path that judges every candidate from one closed loop (:mod:`~uavcine.governing.batch`).
Imports layers 0-3; ``policies``, ``hindsight`` and ``candidates`` need numpy only (the on-board
package imports them), ``batch`` the estimation stack."""

# Placement of the UAV by uniform linear motion (the paper) or by each estimator's own prediction,
# at sigma 0.1 and 0.3 m, LS and CU, on every motion.
#
#   uavcine sweep examples/sweep-placement.yaml --out sweeps/placement --workers 2
#
# 2 x 2 x 3 x 2 x 6 = 144 cells over the evaluation's 34 clips. Results: docs/sweeps.md (Placement).
name: placement
seed: 0
data: {synthetic: 6, duration_s: 30, clips_per_track: 12}
fixed: {track: all}
grid:
  noise_sigma: [0.1, 0.3]
  shot: [LS, CU]
  estimator: [paper, kf-cv, kf-ca]
  placement: [ulm, estimator]
  motion: [lts, vts, flyover, flyby, chase, orbit]

# Noise sigma x shot type x estimator, on every motion type: which estimator of the next
# frame's velocity deviation q predicts tracking failures best, and at which noise level.
#
#   uavcine sweep examples/sweep-noise.yaml --out sweeps/noise --workers 2
#
# 5 x 3 x 4 x 6 = 360 cells over the evaluation's clips (the shipped cycling tracks, 12 clips
# each, and 6 synthetic cyclists: 34 clips of 30 s, 30 fps), white noise on the target and the
# UAV, the paper's adaptive R_max (w = 1.5) and the uniform-linear-motion placement. About half
# a minute on 2 cores. Results and the report: docs/sweeps.md.
name: noise
seed: 0
common_random_numbers: true   # every cell sees the same unit noise draws, scaled by its sigma
data:
  synthetic: 6
  duration_s: 30
  clips_per_track: 12
fixed:
  track: all
  ground_truth: geometric
  placement: ulm
  p_threshold: 0.5
grid:
  noise_sigma: [0.05, 0.1, 0.2, 0.3, 0.5]
  shot: [LS, MCU, CU]
  estimator: [paper, polyfit-9, kf-cv, kf-ca]
  motion: [lts, vts, flyover, flyby, chase, orbit]

# Process noise of the Kalman filters: the default densities (kf-cv 0.3 m^2/s^3, kf-ca
# 0.1 m^2/s^5) against ten times less and more, at sigma 0.1 and 0.3 m, LS and CU, on every motion.
#
#   uavcine sweep examples/sweep-process-noise.yaml --out sweeps/process-noise --workers 2
#
# 2 x 2 x 6 x 6 = 144 cells over the evaluation's 34 clips. Results: docs/sweeps.md (Process noise).
name: process-noise
seed: 0
data: {synthetic: 6, duration_s: 30, clips_per_track: 12}
fixed: {track: all}
estimators:
  kf-cv-q0.03: {kind: kalman-cv, process_noise: 0.03}
  kf-cv-q3: {kind: kalman-cv, process_noise: 3.0}
  kf-ca-q0.01: {kind: kalman-ca, process_noise: 0.01}
  kf-ca-q1: {kind: kalman-ca, process_noise: 1.0}
grid:
  noise_sigma: [0.1, 0.3]
  shot: [LS, CU]
  estimator: [kf-cv-q0.03, kf-cv, kf-cv-q3, kf-ca-q0.01, kf-ca, kf-ca-q1]
  motion: [lts, vts, flyover, flyby, chase, orbit]

"""Layer 4, experiments on top of the closed loop: metrics, the paper's Table 1 (evaluation), the
real-tracker ground truth, tracker calibration and Dask sweeps. Imports layers 0-3 and vision."""

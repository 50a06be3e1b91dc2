"""Layer 3, the closed loop and its protocol: the simulated on-board system (estimate, place the
UAV, zoom, judge with Eq 6) vectorised over clips and frames, and the protocol's clips, noise draws
and seeds as public functions. Imports the model, estimation and sources layers."""

"""Layer 3, the closed loop and its protocol: the simulated on-board system (estimate, place the
UAV, zoom, judge with Eq 6) vectorised over clips and frames, and the protocol's clips, noise draws
and seeds as public functions. Imports the model, estimation and sources layers.

The seam every tool goes through: :func:`uavcine.loop.loop_state.estimate_loop` runs the loop's
expensive part once (prediction, TCS, flight and gimbal, the estimator with its covariance) and
returns a :class:`~uavcine.loop.loop_state.LoopState`; :func:`uavcine.loop.judging.judge_state`
judges it for any shot coverage, rule and radius model."""

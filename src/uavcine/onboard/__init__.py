"""Layer 5, on the drone: one frame in, one answer out, scalar and allocation-free. The
feasibility monitor (:mod:`~uavcine.onboard.monitor`, its :mod:`~uavcine.onboard.decision`),
the on-line shot governor (:mod:`~uavcine.onboard.governor`) and its MAVLink zoom commands
(:mod:`~uavcine.onboard.mavlink`). Both take every quantity of a frame from the one scalar
kernel, :mod:`uavcine.loop.onboard`. Imports layers 0-4 and never scipy
(``tests/test_architecture.py`` imports it with scipy blocked)."""

"""The candidate coverages a shot governor chooses among, shared by the batch path
(:mod:`uavcine.governing.batch`) and the on-line one (:class:`uavcine.onboard.governor.
ShotGovernor`), so both weigh the same focal lengths. numpy only: the on-board package imports it.
"""

from __future__ import annotations

import numpy as np

from uavcine.model.shots import SHOT_TYPES
from uavcine.util.validation import FloatArray

__all__ = ["SHOT_EDGE_TOL", "candidate_grid"]


#: Relative tolerance of a governed frame's shot type: several candidates sit on a shot's lower
#: edge (0.2, 0.4, 0.6, 0.75), and the coverage a focal length gives back is that edge to
#: rounding; an edge belongs to the tighter shot (:func:`uavcine.model.shots.
#: shot_indices_for_coverage`), whichever way the last bit falls.
SHOT_EDGE_TOL = 1e-9


def candidate_grid(requested: float, step: float = 0.025) -> tuple[FloatArray, np.ndarray]:
    """Candidate coverages from 0.05 up to ``requested`` (widest first, ``requested`` last), and
    which of them are shot levels (the nominal coverage of a shot type up to the requested)."""
    grid = np.round(np.arange(0.05, requested - 1e-9, step), 6)
    grid = np.concatenate([grid, [requested]])
    nominal = [s.coverage for s in SHOT_TYPES if s.coverage <= requested + 1e-9]
    is_level = np.array([any(abs(g - v) < 1e-9 for v in nominal) for g in grid])
    return grid, is_level

"""uavcine: shot-type feasibility for autonomous drone cinematography.

Which shot types can a camera drone hold right now without losing its 2D visual tracker, with which
focal length? The model follows "Shot type feasibility in autonomous UAV cinematography" (see
``docs/model.md`` for every convention, equation and misprint).

>>> import uavcine
>>> uavcine.shot_type_for_coverage(0.5)
<ShotType.MS: 'MS'>
"""

from typing import TYPE_CHECKING

from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.constraints import max_focal_length
from uavcine.model.feasibility import (
    AdaptiveRMax,
    FixedRMax,
    ShotFeasibility,
    feasible_shots,
    tightest_shot,
)
from uavcine.model.motions import (
    Chase,
    FlyBy,
    FlyOver,
    LateralTracking,
    MotionType,
    Orbit,
    VerticalTracking,
    closed_form_fmax,
    make_motion,
)
from uavcine.model.shots import (
    SHOT_TYPES,
    ShotType,
    coverage_for_focal_length,
    focal_length_for_coverage,
    shot_type_for_coverage,
)
from uavcine.model.trajectory import Trajectory

__version__ = "0.1.0"

# The plan checker and the monitor pull in the parameter schema (pydantic), the plan checker the
# whole simulation stack (scipy, the track readers): import them on first use, so that
# `import uavcine` and the small CLI commands stay fast.
_LAZY = {
    "Decision": "uavcine.planning.monitor",
    "FeasibilityMonitor": "uavcine.planning.monitor",
    "Plan": "uavcine.planning.plans",
    "PlanError": "uavcine.planning.plans",
    "load_plan": "uavcine.planning.plans",
    "plan_schema": "uavcine.planning.plans",
    "PlanCheck": "uavcine.planning.plan_check",
    "check_plan": "uavcine.planning.plan_check",
    "run_check_plan": "uavcine.planning.plan_check",
    "ShotGovernor": "uavcine.planning.governor_online",
}

if TYPE_CHECKING:
    from uavcine.planning.governor_online import ShotGovernor
    from uavcine.planning.monitor import Decision, FeasibilityMonitor
    from uavcine.planning.plan_check import PlanCheck, check_plan, run_check_plan
    from uavcine.planning.plans import Plan, PlanError, load_plan, plan_schema


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'uavcine' has no attribute {name!r}")


__all__ = [
    "SHOT_TYPES",
    "ZENMUSE_Z30",
    "AdaptiveRMax",
    "Camera",
    "Chase",
    "Decision",
    "FeasibilityMonitor",
    "FixedRMax",
    "FlyBy",
    "FlyOver",
    "LateralTracking",
    "MotionType",
    "Orbit",
    "Plan",
    "PlanCheck",
    "PlanError",
    "ShotFeasibility",
    "ShotGovernor",
    "ShotType",
    "Trajectory",
    "VerticalTracking",
    "__version__",
    "check_plan",
    "closed_form_fmax",
    "coverage_for_focal_length",
    "feasible_shots",
    "focal_length_for_coverage",
    "load_plan",
    "make_motion",
    "max_focal_length",
    "plan_schema",
    "run_check_plan",
    "shot_type_for_coverage",
    "tightest_shot",
]

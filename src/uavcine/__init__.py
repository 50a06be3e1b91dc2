"""uavcine: shot-type feasibility for autonomous drone cinematography.

Which shot types can a camera drone hold right now without losing its 2D visual tracker, with which
focal length? The model follows "Shot type feasibility in autonomous UAV cinematography" (see
``docs/model.md`` for every convention, equation and misprint).

>>> import uavcine
>>> uavcine.shot_type_for_coverage(0.5)
<ShotType.MS: 'MS'>

On board, one frame at a time: :class:`FeasibilityMonitor` judges the planned shot
(:class:`Decision`), :class:`ShotGovernor` picks the focal length to command
(:class:`GovernedShot`). What configures them is exported here too: the camera
(:class:`Camera`, :data:`ZENMUSE_Z30`, the DJI presets :data:`DJI_CAMERAS` /
:func:`dji_camera`), the radius model (:func:`radius_model`: ``"paper"`` or a tracker's
calibrated :class:`TrackerModel`, :func:`tracker_model`), the closed loop's configuration
(:class:`SimulationConfig`, :func:`tool_config`: the tools' defaults), the smooth policy's
constraints (:class:`Smoothness`) and :class:`EnuFrame` (latitude/longitude -> the ENU metres
both classes take). A subject riding east at 6 m/s, the drone chasing it 20 m away, 8 m up:

>>> frame = uavcine.EnuFrame(45.0, 7.0, 200.0)  # the local frame's origin (lat, lon, alt)
>>> motion = uavcine.Chase(distance=20.0, altitude=8.0)
>>> monitor = uavcine.FeasibilityMonitor(uavcine.ZENMUSE_Z30, uavcine.ShotType.MCU, motion)
>>> governor = uavcine.ShotGovernor(uavcine.ZENMUSE_Z30, uavcine.ShotType.CU, motion)
>>> for k in range(60):  # 2 s at 30 fps; each fix as a receiver gives it
...     t = k / 30
...     target = frame.enu(45.0, 7.0 + 6.0 * t / 78_850.0, 200.0)  # ~78.85 km per degree
...     uav = (target[0] - 18.33, target[1], target[2] + 8.0)  # where it flies
...     decision = monitor.update(t, uav, target)
...     shot = governor.update(t, uav, target, sigma=0.25)
>>> decision.reason, decision.feasible, decision.tightest
('ok', True, <ShotType.CU: 'CU'>)
>>> shot.shot, shot.reason, round(shot.focal_length * 1e3, 1)  # [mm], Eq (14)
(<ShotType.CU: 'CU'>, 'requested', 26.6)
"""

from typing import TYPE_CHECKING

from uavcine.model.camera import ZENMUSE_Z30, Camera
from uavcine.model.constraints import max_focal_length
from uavcine.model.feasibility import (
    AdaptiveRMax,
    FixedRMax,
    ShotFeasibility,
    feasible_shots,
    radius_model,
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
    "Decision": "uavcine.onboard.monitor",
    "FeasibilityMonitor": "uavcine.onboard.monitor",
    "Plan": "uavcine.preflight.plans",
    "PlanError": "uavcine.preflight.plans",
    "load_plan": "uavcine.preflight.plans",
    "plan_schema": "uavcine.preflight.plans",
    "PlanCheck": "uavcine.preflight.plan_result",
    "check_plan": "uavcine.preflight.plan_check",
    "run_check_plan": "uavcine.preflight.plan_output",
    "ShotGovernor": "uavcine.onboard.governor",
    "GovernedShot": "uavcine.onboard.governor",
    "tool_config": "uavcine.onboard.governor",
    "Smoothness": "uavcine.governing.policies",
    "SimulationConfig": "uavcine.loop.config",
    "TrackerModel": "uavcine.model.tracker_models",
    "tracker_model": "uavcine.model.tracker_models",
    "DJI_CAMERAS": "uavcine.sources.srt",
    "DjiCamera": "uavcine.sources.srt",
    "dji_camera": "uavcine.sources.srt",
    "EnuFrame": "uavcine.sources.geodesy",
}

if TYPE_CHECKING:
    from uavcine.governing.policies import Smoothness
    from uavcine.loop.config import SimulationConfig
    from uavcine.model.tracker_models import TrackerModel, tracker_model
    from uavcine.onboard.governor import GovernedShot, ShotGovernor, tool_config
    from uavcine.onboard.monitor import Decision, FeasibilityMonitor
    from uavcine.preflight.plan_check import check_plan
    from uavcine.preflight.plan_output import run_check_plan
    from uavcine.preflight.plan_result import PlanCheck
    from uavcine.preflight.plans import Plan, PlanError, load_plan, plan_schema
    from uavcine.sources.geodesy import EnuFrame
    from uavcine.sources.srt import DJI_CAMERAS, DjiCamera, dji_camera


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'uavcine' has no attribute {name!r}")


__all__ = [
    "DJI_CAMERAS",
    "SHOT_TYPES",
    "ZENMUSE_Z30",
    "AdaptiveRMax",
    "Camera",
    "Chase",
    "Decision",
    "DjiCamera",
    "EnuFrame",
    "FeasibilityMonitor",
    "FixedRMax",
    "FlyBy",
    "FlyOver",
    "GovernedShot",
    "LateralTracking",
    "MotionType",
    "Orbit",
    "Plan",
    "PlanCheck",
    "PlanError",
    "ShotFeasibility",
    "ShotGovernor",
    "ShotType",
    "SimulationConfig",
    "Smoothness",
    "TrackerModel",
    "Trajectory",
    "VerticalTracking",
    "__version__",
    "check_plan",
    "closed_form_fmax",
    "coverage_for_focal_length",
    "dji_camera",
    "feasible_shots",
    "focal_length_for_coverage",
    "load_plan",
    "make_motion",
    "max_focal_length",
    "plan_schema",
    "radius_model",
    "run_check_plan",
    "shot_type_for_coverage",
    "tightest_shot",
    "tool_config",
    "tracker_model",
]

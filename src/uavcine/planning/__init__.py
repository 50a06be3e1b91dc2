"""Deprecated: ``uavcine.planning`` was split by concern in 0.2 into :mod:`uavcine.governing`
(the governor's core), :mod:`uavcine.preflight` (plans, the checker), :mod:`uavcine.postflight`
(replay) and :mod:`uavcine.onboard` (monitor, on-line governor, MAVLink).

``uavcine.planning.monitor`` and ``from uavcine.planning import monitor`` still give the module
at its new place, with a :class:`DeprecationWarning` naming it, until uavcine 0.3. The form
``from uavcine.planning.monitor import X`` does not (a package's ``__getattr__`` cannot serve a
submodule import): the public names are in :mod:`uavcine` itself, as before."""

from __future__ import annotations

import importlib
from types import ModuleType

from uavcine.util.deprecation import warn_renamed

#: old submodule -> its module now (for the aliases only: nothing in uavcine imports this package).
MOVED = {
    "decision": "onboard.decision",
    "monitor": "onboard.monitor",
    "governor_online": "onboard.governor",
    "governor_mavlink": "onboard.mavlink",
    "governor": "governing.batch",
    "policies": "governing.policies",
    "hindsight": "governing.hindsight",
    "plans": "preflight.plans",
    "plan_sections": "preflight.plan_sections",
    "plan_shots": "preflight.plan_shots",
    "plan_target": "preflight.plan_target",
    "plan_json": "preflight.plan_json",
    "plan_check": "preflight.plan_check",
    "plan_govern": "preflight.plan_govern",
    "fixes": "preflight.fixes",
    "replay": "postflight.replay",
    "replay_altitude": "postflight.replay_altitude",
    "replay_checks": "postflight.replay_checks",
    "replay_govern": "postflight.replay_govern",
    "replay_grid": "postflight.replay_grid",
    "replay_motion": "postflight.replay_motion",
    "replay_output": "postflight.replay_output",
    "replay_pointing": "postflight.replay_pointing",
    "replay_tracker": "postflight.replay_tracker",
    "replay_uncertainty": "postflight.replay_uncertainty",
    "replay_why": "postflight.replay_why",
}


def __getattr__(name: str) -> ModuleType:
    if name not in MOVED:
        raise AttributeError(f"module 'uavcine.planning' has no attribute {name!r}")
    new = f"uavcine.{MOVED[name]}"
    warn_renamed(f"uavcine.planning.{name}", new)
    module = importlib.import_module(new)
    globals()[name] = module  # warned once: ``from ... import`` looks the name up twice
    return module

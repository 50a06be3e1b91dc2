"""Layer 5, before the flight: the plan format (:mod:`~uavcine.preflight.plans` with its
sections :mod:`~uavcine.preflight.plan_sections`, :mod:`~uavcine.preflight.plan_shots`, the
subject :mod:`~uavcine.preflight.plan_target`), the batch checker
(:mod:`~uavcine.preflight.plan_check`, the judging of a shot :mod:`~uavcine.preflight.fixes`,
its JSON :mod:`~uavcine.preflight.plan_json`) and a governed check
(:mod:`~uavcine.preflight.plan_govern`, over :mod:`uavcine.governing`). Imports layers 0-4."""

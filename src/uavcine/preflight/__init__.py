"""Layer 5, before the flight: the plan format (:mod:`~uavcine.preflight.plans` with its
sections :mod:`~uavcine.preflight.plan_sections`, :mod:`~uavcine.preflight.plan_shots`, the
subject :mod:`~uavcine.preflight.plan_target`), the batch checker
(:mod:`~uavcine.preflight.plan_check`, the judging of a shot and its fixes
:mod:`~uavcine.preflight.fixes`), what it found (:mod:`~uavcine.preflight.plan_result`, the
shots' JSON :mod:`~uavcine.preflight.plan_json`) and its files
(:mod:`~uavcine.preflight.plan_output`), and a governed check
(:mod:`~uavcine.preflight.plan_govern`, over :mod:`uavcine.governing`). Imports layers 0-4."""

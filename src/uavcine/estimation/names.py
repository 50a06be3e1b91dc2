"""Estimator names as the tools spell them, and the batch estimator each one names.

``causal``, ``lookahead`` and ``oracle`` are the paper's readings of q_t
(``SimulationConfig.q_estimator``); ``kf-cv``, ``kf-ca``, ``kf-cv-ss``, ``kf-ca-ss`` and
``polyfit-N`` (N >= 3 fixes) name estimators of :mod:`uavcine.estimation.estimators`. The on-line
forms are in :mod:`uavcine.estimation.online`, which parses the same names.
"""

from __future__ import annotations

from uavcine.estimation.estimators import ESTIMATORS, EstimatorSpec
from uavcine.estimation.online import estimator_names, online_parameters

__all__ = ["estimator_names", "parse_estimator"]


def parse_estimator(name: str) -> EstimatorSpec | None:
    """The batch estimator called ``name``: None for the paper's readings.

    >>> parse_estimator("causal") is None, parse_estimator("polyfit-7").window
    (True, 7)
    >>> parse_estimator("kf-cv") == ESTIMATORS["kf-cv"]
    True
    """
    par = online_parameters(name)
    if par is None:
        return None
    if name in ESTIMATORS:
        return ESTIMATORS[name]
    return EstimatorSpec("polyfit", window=par.window, degree=par.degree)

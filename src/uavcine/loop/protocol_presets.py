"""Named protocols: sets of parameter values (readings of the paper) applied before explicit
options (``uavcine evaluate --protocol NAME``; docs/model.md, "Readings").

A protocol names values of :data:`uavcine.loop.params.PARAMS`, the one parameter table; it owns
no defaults or bounds of its own.

>>> resolve_protocol("paper", {})["rule"]
'paper'
"""

from __future__ import annotations

from collections.abc import Mapping
from contextlib import suppress
from dataclasses import dataclass, field
from typing import Any

from uavcine.loop.dynamics import TELEPORT
from uavcine.loop.params import PARAMETERS, PARAMS, check, check_all
from uavcine.model.feasibility import PAPER_W

__all__ = ["PROTOCOLS", "Protocol", "resolve_protocol"]


@dataclass(frozen=True, slots=True)
class Protocol:
    """A named set of parameter values (a reading of the paper), applied before explicit
    options.

    Attributes
    ----------
    name : str
        Its name (``--protocol``).
    help : str
        One line.
    values : mapping of str to object
        Parameter values it sets (names of :data:`PARAMS`); the others keep their defaults.
    heading_frames : int or None
        When set, ``heading_window_s`` is this many frames at the run's frame rate (the paper's
        one-frame heading follows ``--fps``).
    """

    name: str
    help: str
    values: Mapping[str, Any] = field(default_factory=dict)
    heading_frames: int | None = None

    def resolve(self, given: Mapping[str, Any]) -> dict[str, Any]:
        """Every parameter's value, checked: the defaults, this protocol's values, then the
        ``given`` ones (explicit options; None = not given). A bad value raises ``ValueError``
        naming the option's flag."""
        explicit = {k: v for k, v in given.items() if v is not None}
        merged = {p.name: p.default for p in PARAMETERS} | dict(self.values) | explicit
        if self.heading_frames is not None and "heading_window_s" not in explicit:
            with suppress(ValueError):  # a bad fps: check_all reports it
                fps = float(check("fps", merged["fps"]))
                merged["heading_window_s"] = self.heading_frames / fps
        return check_all(
            {
                name: (v, PARAMS[name].flag if name in explicit else self.name)
                for name, v in merged.items()
            }
        )


#: The protocols ``--protocol`` names. ``uavcine`` is this project's (the defaults);
#: ``paper`` the paper's literal reading (docs/model.md, "Readings").
PROTOCOLS: dict[str, Protocol] = {
    p.name: p
    for p in (
        Protocol("uavcine", "this project's defaults (docs/evaluation.md)"),
        Protocol(
            "paper",
            "the paper's literal reading: one-frame heading, Eq (14) f_s, UAV noise only in the "
            "rule's inputs, positive = infeasible",
            {
                "exact_focal": False,
                "uav_noise": "rule",
                "rule": "paper",
                "tracker": "paper",
                # Eq (1) takes the UAV at its planned position; the paper gives no dynamics.
                "dynamics": TELEPORT.name,
                "positive": "infeasible",
                "q_estimator": "causal",
                "ground_truth": "geometric",
                "w": PAPER_W,
            },
            heading_frames=1,
        ),
    )
}


def resolve_protocol(name: str, given: Mapping[str, Any]) -> dict[str, Any]:
    """:meth:`Protocol.resolve` of ``PROTOCOLS[name]``; ``ValueError`` for an unknown name."""
    if name not in PROTOCOLS:
        raise ValueError(f"--protocol must be one of {', '.join(PROTOCOLS)}: {name!r}")
    return PROTOCOLS[name].resolve(given)

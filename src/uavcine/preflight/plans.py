"""A director's cinematography plan: a file format, its validation and its target trajectory.

A plan is a sequence of shots, each a motion type and a shot type held over a time interval while
the UAV films one target (a recorded track or a synthetic cyclist). It is written in YAML or JSON:

.. code-block:: yaml

    description: Opening sequence of the road race.
    camera: {focal_max: 0.129}           # optional: the Zenmuse Z30 figures (camera.py) by default
    target:
      radius: 1.0                        # sphere radius R_t [m]
      track: package:Edge810-Vector-2013-08-16-15-35-10.fit   # or a path, or synthetic: {seed: 3}
      segment: 1                         # which good segment of the track (tracks.py), from 0
      start_s: 600                       # plan time 0 is this far into the segment [s]
    noise: {model: white, sigma: 0.1}    # position noise of the target and the UAV [m]
    estimator: {q_estimator: kf-cv, rule: tracker, tracker: kcf, fps: 30, seed: 0}
    shots:
      - name: approach
        motion: {type: chase, distance: 30, altitude: 10}
        shot: LS                         # or coverage: 0.3
        start: 0                         # [s] of plan time
        duration: 15                     # [s]

Conventions, all in SI units (metres, seconds, radians; focal lengths and pixel sizes in metres):

* **Time.** Plan time 0 is ``target.start_s`` into the target trajectory. A shot covers the frames
  k with ``start <= k / fps < start + duration``; shots are sorted by start, must not overlap
  (gaps are allowed: the UAV repositions there, nothing is checked) and must end inside the
  trajectory. Each shot's motion model runs on its own clock, 0 at the shot's start, so e.g. a
  fly-over's ``pass_time`` counts from the start of its shot. ``start_s`` is rounded to a frame.
* **Tracks.** ``track: some/file.fit`` is resolved against the plan file's folder (absolute paths
  are taken as they are); ``track: package:NAME`` is one of the tracks shipped with the package
  (:func:`uavcine.sources.tracks.data_path`; ``uavcine.sources.tracks.shipped_tracks()`` lists
  them). Any
  ``.fit``, ``.gpx`` or ``.csv`` track works (:func:`uavcine.sources.tracks.load_trajectories`).
* **Synthetic targets.** ``synthetic: {seed: 3}`` rides
  :func:`uavcine.sources.synthetic.synthetic_cyclist`
  for as long as the plan needs (or ``duration`` seconds, which must then cover it).
* **Warm-up.** The estimator needs the target's three previous fixes, so a frame is judged only
  from trajectory frame 3 on: a plan that starts at the very start of a trajectory (``start_s``
  < 3 / fps) skips its first frames (the checker reports how many).
* **Noise.** ``sigma`` is a per-axis standard deviation [m], one value or three (east, north,
  up), for the target's and (unless ``uav_sigma`` is given) the UAV's position fixes. ``white``
  draws independent Gaussian errors per frame; ``gnss`` a Gauss-Markov receiver
  (:class:`uavcine.sources.sensors.GaussMarkovGNSS`, 10 Hz fixes) scaled as in the evaluation: a
  scalar
  sigma is its horizontal per-axis standard deviation (the vertical keeps its ratio), three values
  set each axis's stationary standard deviation. The draws are seeded by ``estimator.seed``
  (:func:`uavcine.loop.protocol.clip_rng` with the trajectory's name), so a plan's check
  is reproducible bit for bit.

* **Estimator and rule.** ``q_estimator`` is the paper's reading (``causal``, ``lookahead``,
  ``oracle``) or an estimator of the next position (``kf-cv``, ``kf-ca``, ``polyfit-N``; its
  variance gives the timeline's P(failure)); ``rule`` is ``paper`` (the offset from the image
  centre, Eq 6) or ``tracker`` (the displacement a tracker must follow between frames), with the
  radius model ``tracker``: ``paper`` (then ``r_max`` gives the policy: the adaptive w k r or a
  fixed radius) or a tracker's calibrated reach (``kcf``, ``csrt``, ``mosse``, ``medianflow``,
  ``mil``). Defaults: ``kf-cv``, ``tracker``, ``kcf`` (:data:`uavcine.loop.params.TOOL_DEFAULTS`;
  ``uavcine evaluate`` keeps the paper's). ``heading_window_s``, ``min_heading_speed`` and
  ``exact_focal`` orient the TCS and set f_s as in the evaluation. For the paper's reading write
  ``estimator: {q_estimator: causal, rule: paper, tracker: paper}``.
* **Parameters.** The estimator's and the noise's fields and the target's radius are the
  protocol's parameters (:data:`uavcine.loop.params.PARAMS`): the same bounds and defaults as
  ``uavcine evaluate`` and sweeps (e.g. ``fps`` in (0, 1000] Hz, ``sigma`` in [0, 100] m).
  Booleans are not numbers: ``radius: true`` is an error.
* **Limits.** A plan file is at most 1 MiB (:mod:`uavcine.util.loader`: duplicate keys, runaway
  YAML aliases and deep nesting are refused too) and has at most :data:`MAX_SHOTS` (10^4) shots;
  ``start``, ``duration``, ``target.start_s`` and a synthetic ``duration`` are at most
  :data:`MAX_PLAN_TIME_S` (24 h), and the target trajectory the plan needs at most
  :data:`MAX_PLAN_FRAMES` frames. Motion parameters have finite ranges
  (:data:`uavcine.preflight.plan_shots.MOTION_LIMITS`: lengths within 10 km).

Entry points: :func:`load_plan` (a file), :func:`parse_plan` (a mapping), :func:`plan_schema`
(the JSON Schema); :func:`uavcine.preflight.plan_target.load_target` loads the trajectory the plan
films. The sections are the models of :mod:`uavcine.preflight.plan_sections` and
:mod:`uavcine.preflight.plan_shots`. Every problem is a :class:`PlanError` with a one-line message
naming the file and the field (:func:`uavcine.util.errors.format_validation_error`), e.g.
``plan.yaml: shots[2].motion: unknown 'orbitt' (did you mean 'orbit'?)``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pydantic import (
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from uavcine.loop.simulation import SimulationConfig
from uavcine.preflight.plan_sections import (
    MAX_PLAN_TIME_S,
    PACKAGE_PREFIX,
    TIME_EPS,
    WARMUP_FRAMES,
    CameraSpec,
    EstimatorSettings,
    NoiseSpec,
    PlanError,
    RMaxSpec,
    StrictModel,
    SyntheticSpec,
    TargetSpec,
)
from uavcine.preflight.plan_shots import MotionSpec, ShotSpec
from uavcine.util.errors import format_validation_error
from uavcine.util.loader import DocumentError, load_document

__all__ = [
    "MAX_PLAN_FRAMES",
    "MAX_PLAN_TIME_S",
    "MAX_SHOTS",
    "PACKAGE_PREFIX",
    "PLAN_LOOP_PARAMS",
    "WARMUP_FRAMES",
    "CameraSpec",
    "EstimatorSettings",
    "MotionSpec",
    "NoiseSpec",
    "Plan",
    "PlanError",
    "RMaxSpec",
    "ShotSpec",
    "SyntheticSpec",
    "TargetSpec",
    "check_merge_gap",
    "load_plan",
    "parse_plan",
    "plan_schema",
    "with_estimator",
]

#: Most shots in a plan.
MAX_SHOTS = 10_000

#: Most trajectory frames a plan may need (``start_s`` and the last shot's end, at its frame
#: rate): a little over 24 h at 30 fps, which keeps the checker's per-frame arrays in memory.
MAX_PLAN_FRAMES = 3_000_000


class Plan(StrictModel):
    """A cinematography plan: the camera, the target (a track file, ``package:NAME`` for a
    shipped one, or a synthetic rider), the noise and estimator settings, and the shots, each
    ``{name, motion: {type, ...}, shot: CU | coverage: 0.7, start, duration}``. Build it with
    :func:`load_plan` (a YAML or JSON file) or :func:`parse_plan`; ``uavcine plan-schema``
    prints its JSON Schema."""

    model_config = ConfigDict(
        extra="forbid",
        allow_inf_nan=False,
        frozen=True,
        title="uavcine cinematography plan",
    )

    description: str = Field(default="", description="free text")
    camera: CameraSpec = CameraSpec()
    target: TargetSpec
    noise: NoiseSpec = NoiseSpec()
    estimator: EstimatorSettings = EstimatorSettings()
    shots: list[ShotSpec] = Field(
        min_length=1, description=f"the shots, sorted by start (at most {MAX_SHOTS})"
    )
    _source: str = PrivateAttr("<plan>")

    @field_validator("shots", mode="before")
    @classmethod
    def _not_too_many(cls, value: Any) -> Any:
        # Before the shots are validated one by one: refuse a huge list at once.
        if isinstance(value, list) and len(value) > MAX_SHOTS:
            raise ValueError(f"{len(value)} shots, more than the limit of {MAX_SHOTS}")
        return value

    @model_validator(mode="after")
    def _schedule(self) -> Plan:
        # These errors concern several fields, so the message carries its own field path.
        fps = self.estimator.fps
        names: dict[str, int] = {}
        for i, shot in enumerate(self.shots):
            name = self.shot_name(i)
            if name in names:
                raise ValueError(
                    f"shots[{i}].name: {name!r} is also the name of shots[{names[name]}]"
                )
            names[name] = i
            first, last = shot.frames(fps)
            if last < first:
                raise ValueError(
                    f"shots[{i}].duration: shorter than one frame at {fps:g} fps: {shot.duration!r}"
                )
            if i == 0:
                continue
            prev = self.shots[i - 1]
            if shot.start < prev.start:
                raise ValueError(
                    f"shots[{i}].start: shots must be sorted by start: {shot.start!r} s comes "
                    f"before shots[{i - 1}] ({prev.start!r} s)"
                )
            if shot.start < prev.end - TIME_EPS * max(1.0, prev.end):
                raise ValueError(
                    f"shots[{i}].start: overlaps shots[{i - 1}] {self.shot_name(i - 1)!r}, "
                    f"which ends at {prev.end:g} s: {shot.start!r}"
                )
        needed_frames = round(self.target.start_s * fps) + self.end_frame + 1
        if needed_frames > MAX_PLAN_FRAMES:
            last = len(self.shots) - 1
            raise ValueError(
                f"shots[{last}].duration: the plan needs {needed_frames} frames of target "
                f"(start_s + the last shot's end, at {fps:g} fps), more than the limit of "
                f"{MAX_PLAN_FRAMES}"
            )
        syn = self.target.synthetic
        if syn is not None and syn.duration is not None:
            needed = self.target.start_s + self.end_frame / fps
            if needed > syn.duration + TIME_EPS:
                raise ValueError(
                    f"target.synthetic.duration: the plan needs {needed:g} s of ride "
                    f"(start_s + the last shot's end): {syn.duration!r}"
                )
        return self

    def shot_name(self, index: int) -> str:
        """The shot's name, or ``shot-<index + 1>``."""
        return self.shots[index].name or f"shot-{index + 1}"

    @property
    def end_frame(self) -> int:
        """Last plan frame any shot covers."""
        return self.shots[-1].frames(self.estimator.fps)[1]

    @property
    def source(self) -> str:
        """The file the plan came from (as given), or ``<plan>``."""
        return self._source

    def simulation_config(self) -> SimulationConfig:
        """The closed loop's configuration (ground truth: the true target position)."""
        est = self.estimator
        values = {name: getattr(est, name) for name in PLAN_LOOP_PARAMS}
        return SimulationConfig.from_params(
            {**values, "q_estimator": est.reading, "target_radius": self.target.radius},
            camera=self.camera.build(),
            r_max=est.radius_model(),
        )


#: The loop's parameters a plan's ``estimator`` section sets (the others take the schema's
#: defaults; the q_t reading and the target radius come from :attr:`EstimatorSettings.reading`
#: and ``target.radius``).
PLAN_LOOP_PARAMS: tuple[str, ...] = (
    "fps",
    "rule",
    "exact_focal",
    "min_heading_speed",
    "heading_window_s",
)


def parse_plan(
    data: Any, *, base_dir: str | os.PathLike[str] = ".", source: str = "<plan>"
) -> Plan:
    """Validate a plan given as a mapping (the parsed YAML/JSON).

    Parameters
    ----------
    data : mapping
        The plan document.
    base_dir : path
        Folder that relative track paths are resolved against (the plan file's).
    source : str
        Name used in error messages.

    Returns
    -------
    Plan

    Raises
    ------
    PlanError
        One line: ``source: field.path: what is wrong``.
    """
    if not isinstance(data, Mapping):
        got = "nothing (empty file)" if data is None else type(data).__name__
        raise PlanError(f"{source}: a plan must be a mapping of sections: got {got}")
    try:
        plan = Plan.model_validate(data, context={"base_dir": Path(base_dir)})
    except ValidationError as exc:
        raise PlanError(format_validation_error(source, exc, model=Plan)) from None
    plan._source = source
    return plan


def load_plan(path: str | os.PathLike[str]) -> Plan:
    """Read and validate a plan file: ``.json`` as JSON, anything else as YAML.

    The file is read by :func:`uavcine.util.loader.load_document` (size, duplicate keys, aliases
    bounded).

    Raises
    ------
    PlanError
        Unreadable file, bad syntax (``plan.yaml:12:5: invalid YAML: ...``), or an invalid plan.
    """
    try:
        data = load_document(path, what="plan")
    except DocumentError as exc:
        raise PlanError(str(exc)) from None
    return parse_plan(data, base_dir=Path(path).parent, source=str(path))


def with_estimator(plan: Plan, **settings: str | None) -> Plan:
    """The plan with some ``estimator`` fields replaced (those given as None keep the plan's),
    validated again: the CLI's ``--rule``, ``--tracker`` and ``--q-estimator``.

    Raises
    ------
    PlanError
        ``<plan>: estimator.<field>: ...`` for a bad value or combination.
    """
    given = {k: v for k, v in settings.items() if v is not None}
    if not given:
        return plan
    data = plan.model_dump(mode="json", exclude_unset=True)
    data["estimator"] = {**data.get("estimator", {}), **given}
    return parse_plan(data, base_dir=Path(plan.source).parent, source=plan.source)


def check_merge_gap(value: float, *, where: str = "merge_gap_s") -> float:
    """The checker's merge gap [s]: a finite number in [0, :data:`MAX_PLAN_TIME_S`].

    Raises
    ------
    PlanError
        ``<where>: must be a finite number of seconds in [0, 86400]: inf``.
    """
    out = float(value)
    if isinstance(value, bool) or not 0 <= out <= MAX_PLAN_TIME_S:  # nan fails too
        raise PlanError(
            f"{where}: must be a finite number of seconds in [0, {MAX_PLAN_TIME_S:g}]: {value!r}"
        )
    return out


def plan_schema() -> dict[str, Any]:
    """The JSON Schema of a plan file (pydantic's, with one alternative per motion type)."""
    schema = Plan.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    return schema

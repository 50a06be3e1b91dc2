"""The sweep file: its format, its validation, and its expansion into cells with stable ids.

A sweep file (YAML; ``docs/sweeps.md``) names a grid and/or a seeded random sample over the
parameters of :data:`PARAMETERS`. Those of the protocol (noise, frame rate, distance, shot, motion,
q reading, ground truth, w, placement, threshold) are :data:`uavcine.loop.params.PARAMS`: their
types, finite bounds, boolean refusal and defaults come from that one schema; ``track``,
``estimator`` and ``tracker`` only exist in sweeps and are defined here. The ``data`` section and
the seed use the schema's ``synthetic``, ``duration_s``, ``clips_per_track`` and ``seed``; the
track files are checked by :mod:`uavcine.experiments.sweep_data` when the file is loaded.

Every combination is a :class:`Cell` whose id is the first 16 hex digits of the SHA-256 of its
canonical JSON (parameters, estimator definition, data settings, seed, the common-random-numbers
flag, :data:`RESULTS_VERSION`): the same cell has the same id in every run and on every machine.
The random sample is drawn from ``SeedSequence([seed, crc32("random")])``. A sweep of more than
:data:`MAX_CELLS` cells is refused before anything is expanded.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    create_model,
    model_validator,
)

from uavcine.estimation.estimators import ESTIMATOR_KINDS, ESTIMATORS, EstimatorSpec
from uavcine.experiments.options import check_aim_options
from uavcine.experiments.sweep_data import TRACK_SETS, DataSettings, track_error, track_file
from uavcine.loop.config import CONFIG_PARAMS
from uavcine.loop.params import NAMES, PARAMS, Q_ESTIMATORS, Param, bounded, default
from uavcine.util.errors import describe_error, field_path
from uavcine.util.loader import DocumentError, load_document
from uavcine.vision.scenes import scene_radius

__all__ = [
    "LOOP_SETTINGS",
    "MAX_CELLS",
    "PARAMETERS",
    "PROTOCOL_DISTANCE",
    "RESULTS_VERSION",
    "SWEEP_ONLY",
    "Cell",
    "SweepError",
    "SweepSpec",
    "expand_cells",
    "load_sweep",
    "read_sweep_document",
]

#: Bump when a change of the code changes the numbers of a cell: it is part of every cell id,
#: so old part files are then not mistaken for done cells.
RESULTS_VERSION = 4

#: The protocol's constant distance [m] (:func:`uavcine.loop.protocol.protocol_motion`).
PROTOCOL_DISTANCE: float = default("distance")

#: Most cells a sweep may have (grid size times random samples, counted before expanding):
#: a million cells of the shortest clips is already days of CPU, and a typo such as
#: ``samples: 1e9`` must not end in an out-of-memory error.
MAX_CELLS = 1_000_000


class SweepError(ValueError):
    """A bad sweep file or sweep option; the message is one line naming the field."""


def _tracker(v: object) -> str | None:
    if v is None:
        return None
    name = str(v).lower()
    if name not in NAMES["opencv_tracker"]:
        names = ", ".join(NAMES["opencv_tracker"])
        raise ValueError(f"unknown tracker {v!r} (expected one of: {names})")
    return name


def _scene(v: object) -> str:
    if not isinstance(v, str) or v.lower() not in NAMES["scene"]:
        raise ValueError(f"unknown scene {v!r} (expected one of: {', '.join(NAMES['scene'])})")
    return v.lower()


def _whole_number(v: object) -> object:
    """Counts: not booleans (YAML's true would pass as 1), and ``1e9`` (a string to YAML 1.1)
    read as the number it spells, so that it meets the cell limit and not a parse error."""
    if isinstance(v, bool):
        raise ValueError(f"must be an integer, not a boolean: {v!r}")
    if isinstance(v, str):
        try:
            number = float(v)
        except ValueError:
            return v
        if math.isfinite(number) and number == int(number):
            return int(number)
    return v


def _count(minimum: int) -> Any:
    return Annotated[int, BeforeValidator(_whole_number), Field(ge=minimum)]


# Field types as values (pydantic reads them; mypy cannot, hence the valid-type ignores below).
_Samples = _count(1)
_Window = _count(2)
_Degree = _count(0)
# A spectral density [m^2/s^3 or m^2/s^5]; the bound only keeps typos finite.
_ProcessNoise = bounded(0, 1e6)
_Synthetic = PARAMS["synthetic"].annotation
_Duration = PARAMS["duration_s"].annotation
_ClipsPerTrack = PARAMS["clips_per_track"].annotation
_Seed = PARAMS["seed"].annotation


#: The parameters that only sweeps have.
SWEEP_ONLY: tuple[Param, ...] = (
    Param("track", str, "all", False, "synthetic, shipped, all, or a track file"),
    Param("estimator", str, "paper", False, "estimator name (built-in or sweep-defined)"),
    Param(
        "tracker",
        Annotated[str | None, AfterValidator(_tracker)],
        None,
        False,
        "an OpenCV tracker as the ground truth (null: the geometric one)",
    ),
)

# The order is part of the results: it is the column order of results.parquet and the order in
# which the random sample draws its values.
_ORDER = (
    "noise_sigma",
    "noise_model",
    "fps",
    "distance",
    "shot",
    "motion",
    "track",
    "estimator",
    "q_estimator",
    "ground_truth",
    "w",
    "placement",
    "p_threshold",
    "tracker",
    "rule",
    "dynamics",
)
_SWEEP_ONLY = {p.name: p for p in SWEEP_ONLY}

#: The sweepable parameters: the protocol's from :data:`uavcine.loop.params.PARAMS` and
#: :data:`SWEEP_ONLY`, in the order of the results' columns.
PARAMETERS: tuple[Param, ...] = tuple(_SWEEP_ONLY.get(n) or PARAMS[n] for n in _ORDER)
_BY_NAME = {p.name: p for p in PARAMETERS}

_STRICT = ConfigDict(extra="forbid")


def _as_list(v: object) -> object:
    """A grid axis may be given as one value."""
    return v if isinstance(v, list | tuple) else [v]


# The models below are built from PARAMETERS at import time: their field types are values, so
# they are spelled with __class_getitem__ (the same objects as list[T], tuple[T, T]).
def _list_of(t: Any) -> Any:
    return list.__class_getitem__(t)


def _pair_of(t: Any) -> Any:
    return tuple.__class_getitem__((t, t))


def _grid_axis(t: Any) -> Any:
    return Annotated.__class_getitem__(  # type: ignore[attr-defined]
        (_list_of(t), BeforeValidator(_as_list), Field(min_length=1))
    )


def _distribution_model(p: Param) -> type[BaseModel]:
    """``{choice: [...]}``, and for numbers ``{uniform: [lo, hi]}`` / ``{log_uniform: [...]}``."""
    fields: dict[str, Any] = {"choice": (_list_of(p.annotation) | None, Field(None, min_length=1))}
    if p.numeric:
        fields["uniform"] = (_pair_of(p.annotation) | None, None)
        fields["log_uniform"] = (_pair_of(p.annotation) | None, None)

    def _one(self: Any) -> Any:
        given = [k for k in ("choice", "uniform", "log_uniform") if getattr(self, k, None)]
        if len(given) != 1:
            kinds = "choice, uniform, log_uniform" if p.numeric else "choice"
            raise ValueError(f"give exactly one of: {kinds}")
        for k in ("uniform", "log_uniform"):
            bounds = getattr(self, k, None)
            if bounds is not None:
                if bounds[0] > bounds[1]:
                    raise ValueError(f"{k}: the lower bound is above the upper one")
                if k == "log_uniform" and bounds[0] <= 0:
                    raise ValueError("log_uniform: the bounds must be > 0")
        return self

    validators: dict[str, Any] = {"_one": model_validator(mode="after")(_one)}
    model: type[BaseModel] = create_model(
        f"Distribution_{p.name}", __config__=_STRICT, __validators__=validators, **fields
    )
    return model


_Fixed = create_model(  # type: ignore[call-overload]
    "Fixed", __config__=_STRICT, **{p.name: (p.annotation | None, None) for p in PARAMETERS}
)
_Grid = create_model(  # type: ignore[call-overload]
    "Grid",
    __config__=_STRICT,
    **{p.name: (_grid_axis(p.annotation) | None, None) for p in PARAMETERS},
)
_Random = create_model(  # type: ignore[call-overload]
    "Random",
    __config__=_STRICT,
    samples=(_Samples, ...),
    **{p.name: (_distribution_model(p) | None, None) for p in PARAMETERS},
)


class _EstimatorModel(BaseModel):
    model_config = _STRICT
    kind: Literal["paper", "polyfit", "kalman-cv", "kalman-ca"]
    window: _Window = 3  # type: ignore[valid-type]
    degree: _Degree = 2  # type: ignore[valid-type]
    process_noise: _ProcessNoise | None = None  # type: ignore[valid-type]
    steady_state: bool = False


class _Data(BaseModel):
    model_config = _STRICT
    synthetic: _Synthetic = default("synthetic")  # type: ignore[valid-type]
    duration_s: _Duration = default("duration_s")  # type: ignore[valid-type]
    clips_per_track: _ClipsPerTrack = default("clips_per_track")  # type: ignore[valid-type]
    scene: Annotated[str, AfterValidator(_scene)] = NAMES["scene"][0]


#: The closed loop's parameters that no grid sweeps, set once for all cells in the ``loop``
#: section (the schema's types and defaults; :meth:`uavcine.loop.config.SimulationConfig.
#: from_params`): target radius, f_s, how the TCS is oriented, where the UAV's error enters.
LOOP_SETTINGS: tuple[str, ...] = tuple(n for n in CONFIG_PARAMS if n not in _ORDER)

_Loop = create_model(  # type: ignore[call-overload]
    "Loop",
    __config__=_STRICT,
    **{n: (PARAMS[n].annotation, PARAMS[n].default) for n in LOOP_SETTINGS},
)


class _SweepFile(BaseModel):
    model_config = _STRICT
    name: str | None = None
    seed: _Seed = default("seed")  # type: ignore[valid-type]
    common_random_numbers: bool = True
    data: _Data = _Data()
    loop: _Loop = _Loop()  # type: ignore[valid-type]
    fixed: _Fixed = _Fixed()  # type: ignore[valid-type]
    grid: _Grid | None = None  # type: ignore[valid-type]
    random: _Random | None = None  # type: ignore[valid-type]
    estimators: dict[str, _EstimatorModel] = {}


@dataclass(frozen=True, slots=True)
class Cell:
    """One task of a sweep: every parameter of one evaluation cell.

    Attributes
    ----------
    cell_id : str
        16 hex digits, the hash of everything that determines the result.
    params : dict
        The parameters of :data:`PARAMETERS` (``q_estimator`` is None unless the estimator is
        the paper's: it does not matter then, so such cells are one cell).
    spec : EstimatorSpec
        The estimator's definition.
    data : DataSettings
        The clips.
    seed : int
        The sweep seed.
    noise_seed : int
        Seed of the noise draws (the sweep seed with common random numbers).
    track_path : str or None
        The absolute path of a track file, None for the named sets.
    loop : dict or None
        The sweep's ``loop`` section (:data:`LOOP_SETTINGS`, each resolved); None: the defaults.
    """

    cell_id: str
    params: dict[str, Any]
    spec: EstimatorSpec
    data: DataSettings
    seed: int
    noise_seed: int
    track_path: str | None = None
    loop: Mapping[str, Any] | None = None


@dataclass(frozen=True, slots=True)
class SweepSpec:
    """A validated sweep file and its cells."""

    path: Path
    name: str
    seed: int
    common_random_numbers: bool
    data: DataSettings
    estimators: Mapping[str, EstimatorSpec]
    cells: tuple[Cell, ...]


def _format_error(err: Mapping[str, Any]) -> str:
    """One pydantic error as ``field.path: message`` (:func:`uavcine.util.errors.describe_error`),
    with the sweep's own hint for an unknown parameter or distribution."""
    loc = [
        p for p in err["loc"] if not (isinstance(p, str) and ("[" in p or p.startswith("Distr")))
    ]
    if (
        err["type"] == "extra_forbidden"
        and len(loc) in (2, 3)
        and loc[0] in ("fixed", "grid", "random")
    ):
        if len(loc) == 2:
            names = [p.name for p in PARAMETERS]
            if loc[0] == "random":
                names = ["samples", *names]
            return f"{field_path(loc)}: unknown parameter (expected one of: {', '.join(names)})"
        if loc[0] == "random":
            numeric = str(loc[1]) in _BY_NAME and _BY_NAME[str(loc[1])].numeric
            kinds = "choice, uniform, log_uniform" if numeric else "choice"
            return f"{field_path(loc)}: unknown distribution (expected one of: {kinds})"
    return describe_error(err, model=_SweepFile)


def read_sweep_document(path: str | os.PathLike[str]) -> object:
    """The parsed YAML of a sweep file (None for an empty file), not yet validated.

    The only place a sweep file is read and parsed.

    Raises
    ------
    SweepError
        ``FILE: ...`` or ``FILE:LINE:COL: invalid YAML: ...`` (:mod:`uavcine.util.loader`).
    """
    try:
        return load_document(path, what="sweep")
    except DocumentError as exc:
        raise SweepError(str(exc)) from None


def load_sweep(path: str | os.PathLike[str]) -> SweepSpec:
    """Read and validate a sweep file and expand it into cells.

    Raises
    ------
    SweepError
        With a one-line message ``FILE: field.path[i]: what is wrong``.
    """
    p = Path(path)
    raw = read_sweep_document(p)
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise SweepError(f"{p}: a sweep file is a mapping (name, seed, data, fixed, grid, ...)")
    try:
        model = _SweepFile.model_validate(raw)
    except ValidationError as exc:
        errors = exc.errors()
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise SweepError(f"{p}: {_format_error(errors[0])}{more}") from None
    try:
        return _build(p, model)
    except SweepError as exc:
        raise SweepError(f"{p}: {exc}") from None


def expand_cells(path: str | os.PathLike[str]) -> tuple[Cell, ...]:
    """The cells of a sweep file (:func:`load_sweep`), in the file's order."""
    return load_sweep(path).cells


def _check_size(grid: Mapping[str, Sequence[Any]], samples: int | None) -> None:
    """Refuse a sweep of more than :data:`MAX_CELLS` cells, counted without expanding it."""
    total = math.prod(len(axis) for axis in grid.values()) * (samples or 1)
    if total <= MAX_CELLS:
        return
    where = "grid" if samples is None else "random.samples" if not grid else "grid x random"
    raise SweepError(
        f"{where}: {total} cells, over the limit of {MAX_CELLS} (split the sweep into several "
        "files)"
    )


def _estimators(model: _SweepFile) -> dict[str, EstimatorSpec]:
    estimators: dict[str, EstimatorSpec] = dict(ESTIMATORS)
    for name, e in model.estimators.items():
        if name in ESTIMATORS:
            raise SweepError(f"estimators.{name}: the name of a built-in estimator")
        if e.kind not in ESTIMATOR_KINDS:  # pragma: no cover - the Literal checks it
            raise SweepError(f"estimators.{name}.kind: unknown kind {e.kind!r}")
        try:
            estimators[name] = EstimatorSpec(
                e.kind,
                window=e.window,
                degree=e.degree,
                process_noise=e.process_noise,
                steady_state=e.steady_state,
            )
        except ValueError as exc:
            raise SweepError(f"estimators.{name}: {exc}") from None
    return estimators


def _build(path: Path, model: _SweepFile) -> SweepSpec:
    if model.grid is None and model.random is None:
        raise SweepError("give a 'grid' or a 'random' section (or both)")
    grid = {k: v for k, v in (model.grid.model_dump() if model.grid else {}).items() if v}
    _check_size(grid, model.random.samples if model.random is not None else None)
    estimators = _estimators(model)
    data = DataSettings(**model.data.model_dump())
    if data.scene != NAMES["scene"][0] and "target_radius" not in model.loop.model_fields_set:
        # As evaluate --scene 3d: every cell's loop aims at the subject's radius, from its mesh.
        loop = model.loop
        radius = scene_radius(data.scene, loop.target_radius)
        model = model.model_copy(update={"loop": loop.model_copy(update={"target_radius": radius})})
    fixed = {k: v for k, v in model.fixed.model_dump().items() if v is not None}
    # Check the values that depend on other sections: estimator names, track files.
    base_dir = path.parent
    for section, values in (("fixed", {k: [v] for k, v in fixed.items()}), ("grid", grid)):
        for i, name in enumerate(values.get("estimator", [])):
            if name not in estimators:
                where = f"{section}.estimator" + ("" if section == "fixed" else f"[{i}]")
                raise SweepError(
                    f"{where}: unknown estimator {name!r} (expected one of: "
                    f"{', '.join(estimators)})"
                )
        for i, track in enumerate(values.get("track", [])):
            where = f"{section}.track" + ("" if section == "fixed" else f"[{i}]")
            _check_track(track, base_dir, data, where)
    samples: list[dict[str, Any]] = [{}]
    if model.random is not None:
        samples = _sample(model.random, model.seed)
        for i, s in enumerate(samples):
            if "estimator" in s and s["estimator"] not in estimators:
                raise SweepError(f"random.estimator: unknown estimator {s['estimator']!r}")
            if "track" in s:
                _check_track(s["track"], base_dir, data, f"random.track (sample {i})")
    defaults = {p.name: p.default for p in PARAMETERS} | fixed
    _check_track(defaults["track"], base_dir, data, "fixed.track")
    if defaults["estimator"] not in estimators:
        raise SweepError(f"fixed.estimator: unknown estimator {defaults['estimator']!r}")
    # itertools.product over the grid in the order of PARAMETERS (dict order of the dump).
    names = [p.name for p in PARAMETERS if p.name in grid]
    combos = [dict(zip(names, vals, strict=True)) for vals in itertools.product(*grid.values())]
    cells: dict[str, Cell] = {}
    for combo in combos:
        for s in samples:
            params = defaults | combo | s
            cell = _make_cell(params, estimators, data, model, base_dir)
            cells.setdefault(cell.cell_id, cell)
    return SweepSpec(
        path=path,
        name=model.name or path.stem,
        seed=model.seed,
        common_random_numbers=model.common_random_numbers,
        data=data,
        estimators=estimators,
        cells=tuple(cells.values()),
    )


def _check_track(track: str, base_dir: Path, data: DataSettings, where: str) -> None:
    problem = track_error(track, base_dir, data)
    if problem is not None:
        raise SweepError(f"{where}: {problem}")


def _sample(random: Any, seed: int) -> list[dict[str, Any]]:
    """The random sample, deterministic given the seed (floats to 6 significant digits)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(b"random")]))
    out = []
    for _ in range(random.samples):
        sample: dict[str, Any] = {}
        for p in PARAMETERS:
            dist = getattr(random, p.name, None)
            if dist is None:
                continue
            if dist.choice is not None:
                sample[p.name] = dist.choice[int(rng.integers(len(dist.choice)))]
            elif getattr(dist, "uniform", None) is not None:
                lo, hi = dist.uniform
                sample[p.name] = float(f"{rng.uniform(lo, hi):.6g}")
            else:
                lo, hi = dist.log_uniform
                sample[p.name] = float(f"{math.exp(rng.uniform(math.log(lo), math.log(hi))):.6g}")
        out.append(sample)
    return out


def _make_cell(
    params: dict[str, Any],
    estimators: Mapping[str, EstimatorSpec],
    data: DataSettings,
    model: _SweepFile,
    base_dir: Path,
) -> Cell:
    params = dict(params)
    if params["tracker"] is not None and (
        params["placement"] != "ulm" or float(params["distance"]) != PROTOCOL_DISTANCE
    ):
        raise SweepError(
            f"tracker {params['tracker']!r}: the tracker ground truth needs placement 'ulm' and "
            f"distance {PROTOCOL_DISTANCE:g} (got {params['placement']!r}, {params['distance']:g})"
        )
    try:  # what the CLIs refuse, a sweep refuses: aim visual on a teleporting UAV
        check_aim_options(
            {"aim": model.loop.aim, "dynamics": params["dynamics"]},  # type: ignore[attr-defined]
            scene=data.scene,
            tracker_truth=params["tracker"] is not None,
        )
    except ValueError as exc:
        raise SweepError(f"loop.aim: {exc}") from None
    spec = estimators[params["estimator"]]
    if spec.kind != "paper":
        params["q_estimator"] = None  # irrelevant: those cells are one cell
    elif params["q_estimator"] not in Q_ESTIMATORS:
        # The sweep's estimator axis names the filters; q_estimator reads the paper's q only.
        raise SweepError(
            f"q_estimator {params['q_estimator']!r}: with estimator 'paper' it must be one of "
            f"{', '.join(Q_ESTIMATORS)} (sweep the filter with 'estimator: "
            f"{params['q_estimator']}' instead)"
        )
    for p in PARAMETERS:
        if p.numeric:
            params[p.name] = float(params[p.name])
    track_path = None
    if params["track"] not in TRACK_SETS:
        found = track_file(params["track"], base_dir)
        track_path = str(found) if found is not None else None
    key = {
        "version": RESULTS_VERSION,
        "params": params,
        "estimator_spec": spec.params(),
        "data": {
            "synthetic": data.synthetic,
            "duration_s": float(data.duration_s),
            "clips_per_track": data.clips_per_track,
            # Only off the default: the sphere sweeps' ids (and results) stay theirs.
            **({} if data.scene == NAMES["scene"][0] else {"scene": data.scene}),
        },
        "seed": model.seed,
        "common_random_numbers": model.common_random_numbers,
    }
    loop = model.loop.model_dump()  # type: ignore[attr-defined]
    if "loop" in model.model_fields_set:
        # Only where the file has the section: the ids of the sweeps before it stay theirs.
        key["loop"] = loop
    blob = json.dumps(key, sort_keys=True, separators=(",", ":"), allow_nan=False)
    cell_id = hashlib.sha256(blob.encode()).hexdigest()[:16]
    noise_seed = model.seed
    if not model.common_random_numbers:
        ss = np.random.SeedSequence([model.seed, int(cell_id, 16) & 0xFFFFFFFF])
        noise_seed = int(ss.generate_state(1)[0])
    return Cell(cell_id, params, spec, data, model.seed, noise_seed, track_path, loop)

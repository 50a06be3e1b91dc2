"""Parameter sweeps of the evaluation protocol, run as independent tasks on Dask distributed.

A sweep file (YAML, validated with pydantic; see ``docs/sweeps.md``) names a grid and/or a
seeded random sample over the evaluation's parameters. Every combination is a *cell*: one
motion type x one shot type x one estimator x ... over the same clips. :func:`run_sweep`

1. expands the file into cells, each with a stable id: the first 16 hex digits of the SHA-256
   of its canonical JSON (parameters, estimator definition, data settings, seed, results
   version), so the same cell has the same id in every run and on every machine;
2. skips the cells whose part file ``out/parts/<cell id>.parquet`` exists (a re-run resumes);
3. submits the others to a Dask cluster (a :class:`distributed.LocalCluster` of processes with
   one thread each by default, or an existing scheduler by address), one task per cell, with
   ``retries`` and the scheduler's ``allowed-failures`` so that a task whose worker dies is run
   again elsewhere;
4. writes each result, as it arrives (:func:`distributed.as_completed`), to its own small
   Parquet file, atomically (a temporary name, then a rename): a killed worker or client
   leaves either the whole part or nothing, and a task that ran twice writes the same bytes to
   the same name, so nothing is lost or duplicated;
5. consolidates the parts of this sweep's cells into ``out/results.parquet``, sorted by cell id:
   byte-identical whatever the number of workers and the order in which tasks finished.

Randomness never comes from worker state. The noise draws are those of
:func:`uavcine.experiments.evaluation.run_evaluation`: each clip's from
``SeedSequence([seed, crc32(clip name)])`` (common random numbers: every cell sees the same
draws, scaled by its sigma, so differences between cells are not noise), or, with
``common_random_numbers: false``, each cell's from a seed derived from the sweep seed and its
cell id. The random sample of parameter values is drawn from ``SeedSequence([seed,
crc32("random")])``.

Worker threads: numpy's BLAS and OpenMP pools are pinned to one thread per worker process
(the cells are single-threaded numpy; two workers on two cores must not oversubscribe). The
variables are set in ``distributed.nanny.pre-spawn-environ`` so that they are in the worker's
environment before it imports numpy, and a worker plugin also sets OpenBLAS's thread count
through its C API (effective on an existing cluster too). :func:`thread_report` shows what the
workers have; ``run.json`` records it.

Tracker ground truth (``tracker: kcf``, ``csrt``, ``mosse``, ``medianflow``, ``mil``): each
judged frame is rendered with the camera the loop used and an OpenCV tracker runs through the
clip (:func:`uavcine.experiments.tracker_eval.track_cell`, built on :mod:`uavcine.vision`); its
failures
replace the geometric ``failure`` and only its judged frames are scored. It follows the paper's
placement and the protocol's motion, so it needs ``placement: ulm`` and ``distance: 30``, and it
costs milliseconds per frame (use few, short clips).
"""

from __future__ import annotations

import ctypes
import glob
import hashlib
import itertools
import json
import logging
import math
import os
import time
import warnings
import zlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Annotated, Any, Literal

import dask
import numpy as np
import yaml
from distributed import Client, LocalCluster, as_completed
from distributed.diagnostics.plugin import WorkerPlugin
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
from uavcine.experiments.metrics import Confusion, average_precision, roc_auc
from uavcine.loop.simulation import (
    EstimatorScores,
    SimulationConfig,
    simulate_estimators,
)
from uavcine.model.feasibility import AdaptiveRMax
from uavcine.model.motions import Motion, MotionType, make_motion
from uavcine.model.shots import ShotType
from uavcine.util.io import atomic_path, write_json
from uavcine.util.validation import FloatArray

__all__ = [
    "PARAMETERS",
    "PROB_EDGES",
    "RATIO_EDGES",
    "RESULTS_VERSION",
    "Cell",
    "DataSettings",
    "PinThreads",
    "SweepError",
    "SweepRun",
    "SweepSpec",
    "consolidate",
    "execute",
    "expand_cells",
    "load_sweep",
    "results_schema",
    "run_cell",
    "run_sweep",
    "sweep_motion",
    "thread_report",
    "write_part",
]

#: Bump when a change of the code changes the numbers of a cell: it is part of every cell id,
#: so old part files are then not mistaken for done cells.
RESULTS_VERSION = 2

#: The protocol's constant distance [m] (:func:`uavcine.loop.protocol.protocol_motion`).
PROTOCOL_DISTANCE = 30.0

#: Dask: retries of a task that raised, and (local cluster) how often a task may be on a worker
#: that died before it is declared bad.
RETRIES = 2
ALLOWED_FAILURES = 4

#: Environment of the worker processes (set before they start, hence before numpy's import).
THREAD_ENV: Mapping[str, str] = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "BLIS_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
}

#: Histogram bins of the scores (for PR/ROC curves pooled over cells): log10(f / f_max) in
#: steps of 0.025 over [-3, 3], and log10(p / (1 - p)) of P(failure) in steps of 0.1 over
#: [-12, 12], each with an underflow and an overflow bin (0 and +inf land there). Both rules'
#: thresholds (f / f_max = 1, p = 0.5) are bin edges.
RATIO_EDGES = np.linspace(-3.0, 3.0, 241)
PROB_EDGES = np.linspace(-12.0, 12.0, 241)


class SweepError(ValueError):
    """A bad sweep file or sweep option; the message is one line naming the field."""


# --- The parameters -----------------------------------------------------------------------


def _finite(v: float) -> float:
    if not math.isfinite(v):
        raise ValueError("must be finite")
    return v


def _ge0(v: float) -> float:
    if _finite(v) < 0:
        raise ValueError("must be >= 0")
    return v


def _gt0(v: float) -> float:
    if _finite(v) <= 0:
        raise ValueError("must be > 0")
    return v


def _gt1(v: float) -> float:
    if _finite(v) <= 1:
        raise ValueError("must be > 1 (the search region is larger than the ROI)")
    return v


def _open_unit(v: float) -> float:
    if not 0 < _finite(v) < 1:
        raise ValueError("must be in (0, 1)")
    return v


def _shot(v: str) -> str:
    return ShotType.parse(v).value


def _motion(v: str) -> str:
    return MotionType.parse(v).value


def _tracker(v: object) -> str | None:
    if v is None:
        return None
    from uavcine.vision import TRACKER_NAMES

    name = str(v).lower()
    if name not in TRACKER_NAMES:
        raise ValueError(f"unknown tracker {v!r} (expected one of: {', '.join(TRACKER_NAMES)})")
    return name


def _number(v: object) -> object:
    """Numbers, not booleans (YAML's true would pass as 1.0)."""
    if isinstance(v, bool):
        raise ValueError("must be a number")
    return v


def _number_type(check: Any) -> Any:
    return Annotated[float, BeforeValidator(_number), AfterValidator(check)]


NonNegative = Annotated[float, BeforeValidator(_number), AfterValidator(_ge0)]
Positive = Annotated[float, BeforeValidator(_number), AfterValidator(_gt0)]


@dataclass(frozen=True, slots=True)
class _Param:
    """A sweepable parameter: its type (with the checks), default, and whether it is a number
    (uniform and log-uniform sampling)."""

    name: str
    annotation: Any
    default: Any
    numeric: bool
    help: str


PARAMETERS: tuple[_Param, ...] = (
    _Param("noise_sigma", NonNegative, 0.25, True, "per-axis position noise sigma [m]"),
    _Param("noise_model", Literal["white", "gnss"], "white", False, "white or gnss"),
    _Param("fps", Positive, 30.0, True, "frame rate F [Hz]"),
    _Param(
        "distance",
        Positive,
        PROTOCOL_DISTANCE,
        True,
        "mean camera-to-target distance [m]: the protocol motion's lengths scaled by it / 30",
    ),
    _Param("shot", Annotated[str, AfterValidator(_shot)], "CU", False, "shot type"),
    _Param("motion", Annotated[str, AfterValidator(_motion)], "chase", False, "motion type"),
    _Param("track", str, "all", False, "synthetic, shipped, all, or a track file"),
    _Param("estimator", str, "paper", False, "estimator name (built-in or sweep-defined)"),
    _Param(
        "q_estimator",
        Literal["causal", "lookahead", "oracle"],
        "causal",
        False,
        "reading of q_t of the paper estimator",
    ),
    _Param("ground_truth", Literal["true", "measured"], "true", False, "ground truth"),
    _Param("w", _number_type(_gt1), 1.5, True, "w of the adaptive R_max"),
    _Param("placement", Literal["ulm", "estimator"], "ulm", False, "UAV placement"),
    _Param(
        "p_threshold",
        _number_type(_open_unit),
        0.5,
        True,
        "threshold on P(failure)",
    ),
    _Param(
        "tracker",
        Annotated[str | None, AfterValidator(_tracker)],
        None,
        False,
        "an OpenCV tracker as the ground truth (null: the geometric one)",
    ),
)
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


def _distribution_model(p: _Param) -> type[BaseModel]:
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
    samples=(Annotated[int, Field(ge=1)], ...),
    **{p.name: (_distribution_model(p) | None, None) for p in PARAMETERS},
)


class _EstimatorModel(BaseModel):
    model_config = _STRICT
    kind: Literal["paper", "polyfit", "kalman-cv", "kalman-ca"]
    window: Annotated[int, Field(ge=2)] = 3
    degree: Annotated[int, Field(ge=0)] = 2
    process_noise: NonNegative | None = None
    steady_state: bool = False


class _Data(BaseModel):
    model_config = _STRICT
    synthetic: Annotated[int, Field(ge=0)] = 6
    duration_s: Positive = 30.0
    clips_per_track: Annotated[int, Field(ge=0)] = 12


class _SweepFile(BaseModel):
    model_config = _STRICT
    name: str | None = None
    seed: Annotated[int, Field(ge=0)] = 0
    common_random_numbers: bool = True
    data: _Data = _Data()
    fixed: _Fixed = _Fixed()  # type: ignore[valid-type]
    grid: _Grid | None = None  # type: ignore[valid-type]
    random: _Random | None = None  # type: ignore[valid-type]
    estimators: dict[str, _EstimatorModel] = {}


@dataclass(frozen=True, slots=True)
class DataSettings:
    """Which clips every cell films (the ``data`` section).

    Attributes
    ----------
    synthetic : int
        Number of synthetic cyclists (track ``synthetic`` or ``all``).
    duration_s : float
        Clip length [s].
    clips_per_track : int
        Clips per recorded track file (0 = all).
    """

    synthetic: int = 6
    duration_s: float = 30.0
    clips_per_track: int = 12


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
    """

    cell_id: str
    params: dict[str, Any]
    spec: EstimatorSpec
    data: DataSettings
    seed: int
    noise_seed: int
    track_path: str | None = None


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


def _loc(loc: Sequence[int | str]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def _format_error(err: Mapping[str, Any]) -> str:
    """One pydantic error as ``loc: message``; our validators' messages without the prefix."""
    loc = [p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function-"))]
    # pydantic inserts the branch of a union ("list[...]", "Distribution_x") in the location.
    loc = [p for p in loc if not (isinstance(p, str) and ("[" in p or p.startswith("Distr")))]
    msg = str(err["msg"])
    kind = err["type"]
    ctx = err.get("ctx") or {}
    bounds = {
        "greater_than_equal": ">=",
        "greater_than": ">",
        "less_than_equal": "<=",
        "less_than": "<",
    }
    if kind == "value_error":
        msg = msg.removeprefix("Value error, ")
    elif kind in bounds:
        limit = next(iter(ctx.values()), "?")
        msg = f"must be {bounds[kind]} {limit}"
    elif kind in ("float_parsing", "float_type"):
        msg = "must be a number"
    elif kind in ("int_parsing", "int_type", "int_from_float"):
        msg = "must be an integer"
    elif kind in ("bool_parsing", "bool_type"):
        msg = "must be true or false"
    elif kind == "extra_forbidden":
        msg = "unknown field"
        if len(loc) == 2 and loc[0] in ("fixed", "grid", "random"):
            names = [p.name for p in PARAMETERS]
            if loc[0] == "random":
                names = ["samples", *names]
            msg = f"unknown parameter (expected one of: {', '.join(names)})"
        elif len(loc) == 3 and loc[0] == "random":
            numeric = str(loc[1]) in _BY_NAME and _BY_NAME[str(loc[1])].numeric
            kinds = "choice, uniform, log_uniform" if numeric else "choice"
            msg = f"unknown distribution (expected one of: {kinds})"
    elif kind == "missing":
        msg = "required"
    elif kind == "too_short":
        msg = "must not be empty"
    else:
        msg = msg.replace("Input should be", "must be", 1)
    return f"{_loc(loc) or '(top level)'}: {msg}"


def load_sweep(path: str | os.PathLike[str]) -> SweepSpec:
    """Read and validate a sweep file and expand it into cells.

    Raises
    ------
    SweepError
        With a one-line message ``FILE: field.path[i]: what is wrong``.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise SweepError(f"{p}: cannot read the sweep file: {exc.strerror or exc}") from None
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise SweepError(f"{p}: not valid YAML{where}: {problem}") from None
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


def _build(path: Path, model: _SweepFile) -> SweepSpec:
    if model.grid is None and model.random is None:
        raise SweepError("give a 'grid' or a 'random' section (or both)")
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
    data = DataSettings(**model.data.model_dump())
    fixed = {k: v for k, v in model.fixed.model_dump().items() if v is not None}
    grid = {k: v for k, v in (model.grid.model_dump() if model.grid else {}).items() if v}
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
    names = [p.name for p in PARAMETERS if p.name in grid]
    combos = [dict(zip(names, vals, strict=True)) for vals in itertools.product(*grid.values())]
    # itertools.product over the grid in the order of PARAMETERS (dict order of the dump).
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
    if track == "synthetic" and data.synthetic == 0:
        raise SweepError(f"{where}: track 'synthetic' needs data.synthetic > 0")
    if track in ("synthetic", "shipped", "all"):
        return
    if _track_file(track, base_dir) is None:
        raise SweepError(
            f"{where}: no such track file {track!r} (give synthetic, shipped, all, a shipped "
            "track's file name, or a path relative to the sweep file)"
        )


def _track_file(track: str, base_dir: Path) -> Path | None:
    """A track named by a path (relative to the sweep file) or a shipped track's file name."""
    candidate = Path(track)
    if not candidate.is_absolute():
        candidate = base_dir / candidate
    if candidate.is_file():
        return candidate.resolve()
    from uavcine.loop.protocol import default_tracks

    for shipped in default_tracks():
        if shipped.name == track:
            return shipped
    return None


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
    spec = estimators[params["estimator"]]
    if spec.kind != "paper":
        params["q_estimator"] = None  # irrelevant: those cells are one cell
    for name in ("noise_sigma", "fps", "distance", "w", "p_threshold"):
        params[name] = float(params[name])
    track_path = None
    if params["track"] not in ("synthetic", "shipped", "all"):
        found = _track_file(params["track"], base_dir)
        track_path = str(found) if found is not None else None
    key = {
        "version": RESULTS_VERSION,
        "params": params,
        "estimator_spec": spec.params(),
        "data": {
            "synthetic": data.synthetic,
            "duration_s": float(data.duration_s),
            "clips_per_track": data.clips_per_track,
        },
        "seed": model.seed,
        "common_random_numbers": model.common_random_numbers,
    }
    blob = json.dumps(key, sort_keys=True, separators=(",", ":"), allow_nan=False)
    cell_id = hashlib.sha256(blob.encode()).hexdigest()[:16]
    noise_seed = model.seed
    if not model.common_random_numbers:
        ss = np.random.SeedSequence([model.seed, int(cell_id, 16) & 0xFFFFFFFF])
        noise_seed = int(ss.generate_state(1)[0])
    return Cell(cell_id, params, spec, data, model.seed, noise_seed, track_path)


def expand_cells(path: str | os.PathLike[str]) -> tuple[Cell, ...]:
    """The cells of a sweep file (:func:`load_sweep`), in the file's order."""
    return load_sweep(path).cells


# --- One cell -------------------------------------------------------------------------------


def sweep_motion(
    motion_type: MotionType | str, duration_s: float, distance: float = PROTOCOL_DISTANCE
) -> Motion:
    """The protocol's motion (:func:`uavcine.loop.protocol.protocol_motion`) at another
    distance.

    Every length (distance, altitude, lateral and start offsets) is scaled by
    ``distance / 30``; times and the orbit's angular speed are kept. ``distance = 30`` gives
    the protocol's motion exactly.
    """
    mt = motion_type if isinstance(motion_type, MotionType) else MotionType.parse(motion_type)
    k = distance / PROTOCOL_DISTANCE
    half = duration_s / 2
    params: dict[MotionType, dict[str, float]] = {
        MotionType.LTS: {"distance": 30.0 * k, "altitude": 10.0 * k},
        MotionType.VTS: {"altitude": 30.0 * k},
        MotionType.FLYOVER: {"altitude": 20.0 * k, "start_offset": -40.0 * k, "pass_time": half},
        MotionType.FLYBY: {
            "altitude": 10.0 * k,
            "lateral_offset": 18.0 * k,
            "start_offset": -40.0 * k,
            "pass_time": half,
        },
        MotionType.CHASE: {"distance": 30.0 * k, "altitude": 10.0 * k},
        MotionType.ORBIT: {"distance": 30.0 * k, "altitude": 10.0 * k, "angular_speed": 0.1},
    }
    return make_motion(mt, **params[mt])


@lru_cache(maxsize=8)
def _clips(
    track: str, track_path: str | None, fps: float, data: DataSettings, seed: int
) -> tuple[tuple[str, ...], FloatArray]:
    """Clip names and true positions (C, N, 3) [m] (cached per worker process)."""
    from uavcine.loop.protocol import cut_clips, default_tracks
    from uavcine.sources.tracks import TrackWarning

    if track == "synthetic":
        tracks: tuple[Path, ...] = ()
    elif track in ("shipped", "all"):
        tracks = default_tracks()
    else:
        if track_path is None:
            raise SweepError(f"no such track file {track!r}")
        tracks = (Path(track_path),)
    synthetic = data.synthetic if track in ("synthetic", "all") else 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TrackWarning)  # a truncated shipped file; known
        clips = cut_clips(
            tracks,
            fps=fps,
            duration_s=data.duration_s,
            clips_per_track=data.clips_per_track,
            synthetic=synthetic,
            seed=seed,
        )
    positions = np.stack([c.position for c in clips])
    positions.setflags(write=False)
    return tuple(c.name for c in clips), positions


@lru_cache(maxsize=8)
def _noise(
    track: str,
    track_path: str | None,
    fps: float,
    data: DataSettings,
    seed: int,
    noise_model: str,
    noise_seed: int,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Unit noise draws (target, UAV, hold lag), each (C, N, 3): those of run_evaluation."""
    from uavcine.loop.protocol import Clip, unit_noise

    names, positions = _clips(track, track_path, fps, data, seed)
    clips = [Clip(n, positions[i]) for i, n in enumerate(names)]
    out = unit_noise(clips, fps=fps, noise_model=noise_model, seed=noise_seed)
    for a in out:
        a.setflags(write=False)
    return out


def _bins(values: FloatArray, edges: FloatArray) -> np.ndarray:
    """Bin index of each value: 0 below edges[0] (and -inf), len(edges) at or above the last."""
    return np.searchsorted(edges, values, side="right")


def _logit10(p: FloatArray) -> FloatArray:
    with np.errstate(divide="ignore"):
        out: FloatArray = np.log10(p) - np.log10(1.0 - p)
    return out


def _histogram(score: FloatArray, labels: np.ndarray, edges: FloatArray) -> tuple[list[int], ...]:
    idx = _bins(score.ravel(), edges)
    y = labels.ravel()
    size = edges.size + 1
    pos = np.bincount(idx[y], minlength=size)
    neg = np.bincount(idx[~y], minlength=size)
    return [int(v) for v in pos], [int(v) for v in neg]


def _scores(c: Confusion, prefix: str) -> dict[str, Any]:
    s = c.scores()
    return {
        f"{prefix}_tp": c.tp,
        f"{prefix}_fp": c.fp,
        f"{prefix}_tn": c.tn,
        f"{prefix}_fn": c.fn,
        f"{prefix}_precision": s.precision,
        f"{prefix}_recall": s.recall,
        f"{prefix}_f1": s.f1,
    }


def run_cell(cell: Cell) -> dict[str, Any]:
    """Simulate one cell and score it: a flat row of :func:`results_schema` (runs on a worker).

    The row has the cell's parameters, the confusion counts and scores of the yes/no rule
    Eq (1) (``eq1_*``: f > f_max with the estimator's q) and of the probabilistic rule
    (``prob_*``: P(failure) > p_threshold), the tie-aware ROC AUC and average precision of the
    scores f / f_max (``*_ratio``) and P(failure) (``*_prob``), the calibration (mean P and
    Brier score), the RMS error of the predicted position, and the score histograms (bins
    :data:`RATIO_EDGES`, :data:`PROB_EDGES`) that pool into PR/ROC curves over cells.
    """
    p = cell.params
    fps = float(p["fps"])
    names, positions = _clips(p["track"], cell.track_path, fps, cell.data, cell.seed)
    z_target, z_uav, lag = _noise(
        p["track"], cell.track_path, fps, cell.data, cell.seed, p["noise_model"], cell.noise_seed
    )
    sigma = float(p["noise_sigma"])
    sim = SimulationConfig(
        fps=fps,
        r_max=AdaptiveRMax(w=float(p["w"])),
        q_estimator=p["q_estimator"] or "causal",
        ground_truth=p["ground_truth"],
    )
    motion = sweep_motion(p["motion"], cell.data.duration_s, float(p["distance"]))
    coverage = ShotType.parse(p["shot"]).coverage
    scores: EstimatorScores = simulate_estimators(
        positions,
        positions + lag + sigma * z_target,
        sigma * z_uav,
        motion,
        coverage,
        sim,
        {p["estimator"]: cell.spec},
        sigma=sigma,
        placement=p["placement"],
        p_threshold=float(p["p_threshold"]),
    )[p["estimator"]]
    failure = scores.result.failure
    judged = np.ones(failure.shape, dtype=bool)
    if p["tracker"] is not None:
        failure, judged = _tracker_failures(
            p, positions, lag, sigma, z_target, z_uav, sim, scores, cell.data.duration_s
        )
    # Score the judged frames (all of them for the geometric ground truth).
    failure = failure[judged]
    predicted = scores.result.predicted_failure[judged]
    ratio, p_fail = scores.ratio[judged], scores.p_fail[judged]
    eq1 = Confusion.from_arrays(predicted, failure)
    prob = Confusion.from_arrays(p_fail > scores.p_threshold, failure)
    frames = int(failure.size)
    with np.errstate(divide="ignore"):  # f / f_max = 0 (f_max = inf) is log10 = -inf: bin 0
        log_ratio = np.log10(ratio)
    hist_ratio = _histogram(log_ratio, failure, RATIO_EDGES)
    hist_prob = _histogram(_logit10(p_fail), failure, PROB_EDGES)
    row: dict[str, Any] = {
        "cell_id": cell.cell_id,
        **{name: p[name] for name in _BY_NAME},
        "estimator_spec": json.dumps(cell.spec.params(), sort_keys=True),
        "clips": len(names),
        "frames": frames,
        "failures": int(np.count_nonzero(failure)),
        **_scores(eq1, "eq1"),
        **_scores(prob, "prob"),
        "auc_ratio": roc_auc(ratio, failure),
        "ap_ratio": average_precision(ratio, failure),
        "auc_prob": roc_auc(p_fail, failure),
        "ap_prob": average_precision(p_fail, failure),
        "mean_p_fail": float(p_fail.mean()),
        "brier": float(np.mean((p_fail - failure) ** 2)),
        "pred_rmse_m": float(np.sqrt(np.mean(scores.prediction_error[judged] ** 2))),
        "hist_ratio_pos": hist_ratio[0],
        "hist_ratio_neg": hist_ratio[1],
        "hist_prob_pos": hist_prob[0],
        "hist_prob_neg": hist_prob[1],
    }
    return row


#: Size (W, H) [px] of the views the tracker ground truth renders.
TRACKER_RENDER_SIZE = (640, 360)


@lru_cache(maxsize=2)
def _renderer(camera: Any, size: tuple[int, int]) -> Any:
    """The tracker ground truth's renderer (one per worker process); OpenCV on one thread."""
    import cv2

    from uavcine.vision import Renderer

    cv2.setNumThreads(1)  # one thread per worker, like BLAS
    return Renderer(camera, size)


def _tracker_failures(
    p: Mapping[str, Any],
    positions: FloatArray,
    lag: FloatArray,
    sigma: float,
    z_target: FloatArray,
    z_uav: FloatArray,
    sim: SimulationConfig,
    scores: EstimatorScores,
    duration_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The tracker's failures and judged frames (C, M) for the cell's closed loop."""
    from uavcine.experiments.tracker_eval import track_cell

    tracked = track_cell(
        p["tracker"],
        positions,
        positions + lag + sigma * z_target,
        sigma * z_uav,
        MotionType.parse(p["motion"]),
        duration_s,
        ShotType.parse(p["shot"]),
        sim,
        [("causal", "true")],
        renderer=_renderer(sim.camera, TRACKER_RENDER_SIZE),
    )
    # The tracker ran with the paper's placement: the same cameras as the scores'.
    if not np.array_equal(tracked.variants.base.camera_position, scores.result.camera_position):
        raise RuntimeError("the tracker's closed loop differs from the estimator's")
    return np.asarray(tracked.failure, dtype=bool), np.asarray(tracked.judged, dtype=bool)


def results_schema() -> Any:
    """The pyarrow schema of a part file and of ``results.parquet`` (one row per cell)."""
    import pyarrow as pa

    f64, i64, s = pa.float64(), pa.int64(), pa.string()
    types = {
        "noise_sigma": f64,
        "noise_model": s,
        "fps": f64,
        "distance": f64,
        "shot": s,
        "motion": s,
        "track": s,
        "estimator": s,
        "q_estimator": s,
        "ground_truth": s,
        "w": f64,
        "placement": s,
        "p_threshold": f64,
        "tracker": s,
    }
    fields = [pa.field("cell_id", s, nullable=False)]
    fields += [pa.field(p.name, types[p.name]) for p in PARAMETERS]
    fields += [pa.field("estimator_spec", s)]
    fields += [pa.field(k, i64) for k in ("clips", "frames", "failures")]
    for rule in ("eq1", "prob"):
        fields += [pa.field(f"{rule}_{k}", i64) for k in ("tp", "fp", "tn", "fn")]
        fields += [pa.field(f"{rule}_{k}", f64) for k in ("precision", "recall", "f1")]
    fields += [
        pa.field(k, f64)
        for k in (
            "auc_ratio",
            "ap_ratio",
            "auc_prob",
            "ap_prob",
            "mean_p_fail",
            "brier",
            "pred_rmse_m",
        )
    ]
    fields += [
        pa.field(k, pa.list_(i64))
        for k in ("hist_ratio_pos", "hist_ratio_neg", "hist_prob_pos", "hist_prob_neg")
    ]
    return pa.schema(fields)


def _write_parquet(path: Path, table: Any) -> None:
    """Write a table atomically, with fixed options: the same table gives the same bytes."""
    import pyarrow.parquet as pq

    with atomic_path(path) as tmp:
        pq.write_table(
            table.combine_chunks(),
            tmp,
            compression="zstd",
            row_group_size=max(1, table.num_rows),
            write_statistics=False,
        )


def write_part(parts_dir: Path, row: Mapping[str, Any]) -> Path:
    """One cell's row as ``parts_dir/<cell id>.parquet`` (atomic)."""
    import pyarrow as pa

    table = pa.Table.from_pylist([dict(row)], schema=results_schema())
    path = parts_dir / f"{row['cell_id']}.parquet"
    _write_parquet(path, table)
    return path


def consolidate(cell_ids: Sequence[str], parts_dir: Path, out: Path) -> Path:
    """Concatenate the parts of ``cell_ids`` sorted by cell id into ``out`` (atomic).

    Raises
    ------
    SweepError
        If a part is missing.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    ids = sorted(set(cell_ids))
    missing = [i for i in ids if not (parts_dir / f"{i}.parquet").is_file()]
    if missing:
        raise SweepError(f"{len(missing)} cells have no result yet (first: {missing[0]})")
    schema = results_schema()
    tables = [pq.read_table(parts_dir / f"{i}.parquet", schema=schema) for i in ids]
    table = pa.concat_tables(tables) if tables else schema.empty_table()
    _write_parquet(out, table)
    return out


# --- Running on Dask ----------------------------------------------------------------------


def _openblas_threads() -> int | None:
    """OpenBLAS's thread count in this process (numpy's bundled library), or None."""
    lib = _openblas()
    if lib is None:
        return None
    for name in ("scipy_openblas_get_num_threads64_", "openblas_get_num_threads"):
        fn = getattr(lib, name, None)
        if fn is not None:
            return int(fn())
    return None


def _openblas() -> ctypes.CDLL | None:
    here = os.path.dirname(np.__file__)
    found = sorted(glob.glob(os.path.join(here, os.pardir, "numpy.libs", "libscipy_openblas*")))
    if not found:
        return None
    try:
        return ctypes.CDLL(found[0])
    except OSError:
        return None


def _pin_openblas(threads: int = 1) -> None:
    lib = _openblas()
    if lib is None:
        return
    for name in ("scipy_openblas_set_num_threads64_", "openblas_set_num_threads"):
        fn = getattr(lib, name, None)
        if fn is not None:
            fn(ctypes.c_int(threads))
            return


def thread_report() -> dict[str, Any]:
    """This process's thread settings: the environment variables of :data:`THREAD_ENV` and
    OpenBLAS's actual thread count (run on each worker with ``client.run``)."""
    report: dict[str, Any] = {k: os.environ.get(k) for k in THREAD_ENV}
    report["openblas_threads"] = _openblas_threads()
    return report


class PinThreads(WorkerPlugin):
    """A Dask worker plugin: one BLAS/OpenMP thread in each worker (its ``setup`` hook).

    The environment variables only act before numpy is imported (the local cluster sets them
    before the workers start); OpenBLAS's own thread count is also set through its C API,
    which acts at once, on any cluster.
    """

    name = "uavcine-pin-threads"
    idempotent = True

    def setup(self, worker: Any) -> None:
        for k, v in THREAD_ENV.items():
            os.environ.setdefault(k, v)
        _pin_openblas(1)

    def teardown(self, worker: Any) -> None:
        return None


@contextmanager
def _client(scheduler: str, workers: int, processes: bool) -> Iterator[Any]:
    """A Dask client on a new local cluster (closed afterwards) or on ``scheduler``."""
    plugin = PinThreads()
    if scheduler == "local":
        env = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}) or {})
        env.update(THREAD_ENV)
        with dask.config.set(
            {
                "distributed.nanny.pre-spawn-environ": env,
                "distributed.scheduler.allowed-failures": ALLOWED_FAILURES,
            }
        ):
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=processes,
                dashboard_address=":0",  # a free port: never collide with another cluster
                silence_logs=logging.ERROR,
            )
            try:
                client = Client(cluster)
                try:
                    client.register_plugin(plugin)
                    yield client
                finally:
                    client.close()
            finally:
                cluster.close()
    else:
        client = Client(scheduler)
        try:
            client.register_plugin(plugin)
            yield client
        finally:
            client.close()


@dataclass(frozen=True, slots=True)
class SweepRun:
    """What :func:`execute` did.

    Attributes
    ----------
    results : Path
        ``out/results.parquet`` (None when cells failed and nothing was consolidated).
    cells, skipped, computed : int
        Cells of the sweep, already done before this run, computed now.
    failed : dict
        Cell id -> one-line error of the cells that failed.
    elapsed_s : float
        Wall time of the run [s].
    threads : dict
        :func:`thread_report` of each worker (address -> report).
    """

    results: Path | None
    cells: int
    skipped: int
    computed: int
    failed: dict[str, str] = field(default_factory=dict)
    elapsed_s: float = 0.0
    threads: dict[str, Any] = field(default_factory=dict)


def _check_options(scheduler: str, workers: int) -> None:
    if scheduler != "local" and "://" not in scheduler:
        raise SweepError(
            f"--scheduler must be 'local' or an address like tcp://HOST:PORT: {scheduler!r}"
        )
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise SweepError(f"--workers must be an integer >= 1: {workers!r}")


def execute(
    sweep: SweepSpec,
    out_dir: str | os.PathLike[str],
    scheduler: str = "local",
    workers: int = 2,
    *,
    processes: bool = True,
    progress: bool = False,
    runner: Callable[[Cell], dict[str, Any]] | None = None,
) -> SweepRun:
    """Run the cells of ``sweep`` that have no part file yet, then consolidate.

    Parameters
    ----------
    sweep : SweepSpec
        From :func:`load_sweep`.
    out_dir : str or os.PathLike
        Output directory: ``parts/``, ``results.parquet``, ``cells.json``, ``run.json``.
    scheduler : str
        ``"local"`` (a new LocalCluster) or a scheduler address (``tcp://HOST:PORT``).
    workers : int
        Worker processes of the local cluster (one thread each).
    processes : bool
        Local cluster of processes (default) or of threads in this process (tests).
    progress : bool
        Show a rich progress bar on stderr.
    runner : callable, optional
        The task function (default :func:`run_cell`); tests wrap it to inject faults.

    Returns
    -------
    SweepRun
    """
    _check_options(scheduler, workers)
    start = time.perf_counter()
    out = Path(out_dir)
    parts = out / "parts"
    parts.mkdir(parents=True, exist_ok=True)
    write_json(
        out / "cells.json",
        {
            "sweep": sweep.name,
            "results_version": RESULTS_VERSION,
            "cells": [{"cell_id": c.cell_id, **c.params} for c in sweep.cells],
        },
    )
    todo = [c for c in sweep.cells if not (parts / f"{c.cell_id}.parquet").is_file()]
    skipped = len(sweep.cells) - len(todo)
    failed: dict[str, str] = {}
    threads: dict[str, Any] = {}
    task = runner or run_cell
    if todo:
        with _client(scheduler, workers, processes) as client, _progress(progress) as bar:
            threads = dict(client.run(thread_report))
            bar.start(len(sweep.cells), skipped)
            futures = {
                client.submit(
                    task, cell, key=f"uavcine-cell-{cell.cell_id}", pure=False, retries=RETRIES
                ): cell
                for cell in todo
            }
            for future in as_completed(futures):
                cell = futures[future]
                try:
                    row = future.result()
                except Exception as exc:  # a cell that failed for good: report, go on
                    failed[cell.cell_id] = f"{type(exc).__name__}: {exc}".splitlines()[0]
                else:
                    write_part(parts, row)
                bar.advance()
                future.release()
    results: Path | None = None
    if not failed:
        results = consolidate([c.cell_id for c in sweep.cells], parts, out / "results.parquet")
    run = SweepRun(
        results=results,
        cells=len(sweep.cells),
        skipped=skipped,
        computed=len(todo) - len(failed),
        failed=failed,
        elapsed_s=time.perf_counter() - start,
        threads=threads,
    )
    write_json(
        out / "run.json",
        {
            "sweep": str(sweep.path),
            "scheduler": scheduler,
            "workers": workers if scheduler == "local" else None,
            "cells": run.cells,
            "skipped": run.skipped,
            "computed": run.computed,
            "failed": run.failed,
            "elapsed_s": round(run.elapsed_s, 3),
            "worker_threads": run.threads,
        },
    )
    return run


def run_sweep(
    sweep_path: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    scheduler: str = "local",
    workers: int = 2,
    *,
    progress: bool = False,
) -> Path:
    """Load a sweep file, run it (:func:`execute`) and return ``out_dir/results.parquet``.

    Raises
    ------
    SweepError
        A bad sweep file or option, or cells that failed (the others are kept: run again).
    """
    _check_options(scheduler, workers)
    sweep = load_sweep(sweep_path)
    run = execute(sweep, out_dir, scheduler, workers, progress=progress)
    if run.failed or run.results is None:
        first = next(iter(run.failed.items()))
        raise SweepError(
            f"{len(run.failed)} of {run.cells} cells failed (first {first[0]}: {first[1]}); "
            "the others are saved: run the sweep again to retry"
        )
    return run.results


class _Bar:
    """A rich progress bar on stderr, or nothing."""

    def __init__(self, progress: Any) -> None:
        self._progress = progress
        self._task: Any = None

    def start(self, total: int, done: int) -> None:
        if self._progress is not None:
            self._task = self._progress.add_task("cells", total=total, completed=done)

    def advance(self) -> None:
        if self._progress is not None and self._task is not None:
            self._progress.advance(self._task)


@contextmanager
def _progress(enabled: bool) -> Iterator[_Bar]:
    if not enabled:
        yield _Bar(None)
        return
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    console = Console(stderr=True)
    with Progress(
        TextColumn("sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        disable=not console.is_terminal,
    ) as bar:
        yield _Bar(bar)

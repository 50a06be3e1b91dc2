"""Argument checks for the public entry points.

Private ``_fast`` paths skip them. Each check raises a ``ValueError`` whose message names the
argument, the rule and the offending value, e.g. ``'fps' must be > 0: -3.0``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def as_vectors(value: ArrayLike, name: str) -> FloatArray:
    """Return ``value`` as a finite float array of shape ``(..., 3)``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"'{name}' must be a numeric array of shape (..., 3): {exc}") from None
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ValueError(f"'{name}' must have shape (..., 3): got {arr.shape}")
    _check_finite(arr, name)
    return arr


def as_finite(value: ArrayLike, name: str) -> FloatArray:
    """Return ``value`` as a finite float array of any shape."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"'{name}' must be numeric: {exc}") from None
    _check_finite(arr, name)
    return arr


def as_positive(value: ArrayLike, name: str, *, allow_inf: bool = False) -> FloatArray:
    """Return ``value`` as a float array whose every element is > 0."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"'{name}' must be numeric: {exc}") from None
    if np.isnan(arr).any() or (not allow_inf and np.isinf(arr).any()):
        raise ValueError(f"'{name}' must be finite: {_first_bad(arr, ~np.isfinite(arr))}")
    if (arr <= 0).any():
        raise ValueError(f"'{name}' must be > 0: {_first_bad(arr, arr <= 0)}")
    return arr


def positive_float(value: float, name: str) -> float:
    """Return ``value`` as a finite float > 0 (scalar parameters of dataclasses)."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"'{name}' must be a number: {value!r}") from None
    if not math.isfinite(out) or out <= 0:
        raise ValueError(f"'{name}' must be a finite number > 0: {value!r}")
    return out


def finite_float(value: float, name: str) -> float:
    """Return ``value`` as a finite float."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"'{name}' must be a number: {value!r}") from None
    if not math.isfinite(out):
        raise ValueError(f"'{name}' must be finite: {value!r}")
    return out


def nonnegative_float(value: float, name: str) -> float:
    """Return ``value`` as a finite float >= 0."""
    out = finite_float(value, name)
    if out < 0:
        raise ValueError(f"'{name}' must be >= 0: {value!r}")
    return out


def in_range(
    value: float,
    name: str,
    lo: float,
    hi: float,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
) -> float:
    """Return ``value`` as a finite float in [lo, hi] (open ends as asked); a ``ValueError``
    ``"<name>: must be in (lo, hi]: value"`` otherwise (the wording of
    :func:`uavcine.loop.params.check`, for front ends that load no pydantic)."""
    left, right = "(" if lo_open else "[", ")" if hi_open else "]"
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a number: {value!r}") from None
    ok = math.isfinite(out) and (lo < out if lo_open else lo <= out)
    if not (ok and (out < hi if hi_open else out <= hi)):
        raise ValueError(f"{name}: must be in {left}{lo:g}, {hi:g}{right}: {out!r}")
    return out


def not_bool(value: object) -> object:
    """``value`` unchanged unless it is a boolean: ``true`` in a YAML file is not the number 1.

    A pydantic ``BeforeValidator`` for number fields (pydantic's lax mode would take it as 1.0).
    """
    if isinstance(value, bool):
        raise ValueError(f"must be a number, not a boolean: {value!r}")
    return value


def _check_finite(arr: FloatArray, name: str) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        raise ValueError(f"'{name}' must be finite: {_first_bad(arr, bad)}")


def _first_bad(arr: FloatArray, mask: NDArray[np.bool_]) -> str:
    if arr.ndim == 0:
        return repr(float(arr))
    index = tuple(int(i) for i in np.argwhere(mask)[0])
    return f"{float(arr[index])!r} at index {index}"

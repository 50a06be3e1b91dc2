"""The one error formatter: a validation failure as one line, ``file: field.path: message``.

Plans and sweeps are validated by pydantic models; a user reads the first problem only, named by
its field path (``shots[2].motion``, ``estimator.r_max.w``) and phrased without pydantic's
vocabulary. :func:`format_validation_error` does that for a whole ``ValidationError``,
:func:`describe_error` for one of its error dicts.

Given the root ``model``, the formatter walks the location through the models' fields, so that an
unknown field gets a "did you mean" from the fields of the model it was found in, and a model-level
check whose message starts with one of that model's fields (``"w: belongs to policy 'adaptive'"``)
is reported at that field. pydantic itself is not imported here: only its error dicts are read.

>>> field_path(("shots", 2, "motion"))
'shots[2].motion'
>>> suggest("orbitt", ["orbit", "chase"])
" (did you mean 'orbit'?)"
"""

from __future__ import annotations

import difflib
import os
import re
import types
import typing
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pydantic import BaseModel, ValidationError

__all__ = ["describe_error", "field_path", "format_validation_error", "suggest"]

#: pydantic's error kinds, in words (the offending value follows).
_SIMPLE = {
    "float_type": "must be a number",
    "float_parsing": "must be a number",
    "int_type": "must be an integer",
    "int_parsing": "must be an integer",
    "int_from_float": "must be an integer",
    "bool_type": "must be true or false",
    "bool_parsing": "must be true or false",
    "string_type": "must be a string",
    "finite_number": "must be finite",
    "model_type": "must be a mapping",
    "model_attributes_type": "must be a mapping",
    "dict_type": "must be a mapping",
    "list_type": "must be a list",
    "tuple_type": "must be a list",
}
_BOUNDS = {
    "greater_than": ("must be >", "gt"),
    "greater_than_equal": ("must be >=", "ge"),
    "less_than": ("must be <", "lt"),
    "less_than_equal": ("must be <=", "le"),
}
#: A message that starts with a field path of its own ("shots[1].start: ...").
_PATH_HEAD = re.compile(r"[A-Za-z_]\w*(\[\d+\]|\.[A-Za-z_]\w*)*")


def suggest(word: str, choices: Sequence[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest choice, or `` (expected one of: ...)``."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    if close:
        return f" (did you mean {close[0]!r}?)"
    return f" (expected one of: {', '.join(choices)})"


def field_path(loc: Sequence[int | str]) -> str:
    """``("shots", 2, "motion")`` -> ``shots[2].motion`` (list indices in brackets)."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def format_validation_error(
    source: str | os.PathLike[str] | None,
    exc: ValidationError,
    *,
    model: type[BaseModel] | None = None,
    more: bool = False,
) -> str:
    """The first error of ``exc`` as one line ``source: field.path: message``.

    Parameters
    ----------
    source : str or path, optional
        The file (or other name) the document came from; None leaves it out.
    exc : pydantic.ValidationError
        The failed validation.
    model : pydantic model class, optional
        The model that was validated: enables "did you mean" for unknown fields and joins a
        model-level message ``"field: ..."`` to the field's path.
    more : bool
        Append `` (and N more)`` when there are several errors.
    """
    errors = exc.errors(include_url=False)
    text = describe_error(errors[0], model=model)
    if more and len(errors) > 1:
        text += f" (and {len(errors) - 1} more)"
    return text if source is None else f"{source}: {text}"


def describe_error(
    err: Mapping[str, Any],
    *,
    model: type[BaseModel] | None = None,
    at: Sequence[int | str] = (),
) -> str:
    """One pydantic error dict as ``field.path: message`` (see :func:`format_validation_error`).

    ``at`` is prepended to the error's location: the field a value validated on its own
    (a ``TypeAdapter``) belongs to.
    """
    loc, here = _clean(tuple(err["loc"]), model)
    loc = (*at, *loc)
    kind = str(err["type"])
    ctx = err.get("ctx") or {}
    value = err.get("input")
    if kind in ("value_error", "assertion_error"):
        message = str(ctx.get("error", err["msg"]))
        message = message.removeprefix("Value error, ").removeprefix("Assertion failed, ")
        head, sep, rest = message.partition(": ")
        if sep and loc and _names_field(head, here, value):
            return f"{field_path((*loc, head))}: {rest}"
        if sep and not loc and _PATH_HEAD.fullmatch(head):
            return message  # already "shots[1].start: ..."
        return f"{field_path(loc)}: {message}" if loc else message
    path = field_path(loc) or "(top level)"
    if kind == "missing":
        return f"{path}: required"
    if kind == "extra_forbidden":
        parent = _walk(loc[:-1], model)
        known = list(parent.model_fields) if parent is not None else []
        hint = suggest(str(loc[-1]), known) if known else ""
        return f"{path}: unknown field{hint}"
    if kind in ("literal_error", "enum"):
        expected = re.findall(r"'([^']*)'", str(ctx.get("expected", "")))
        return f"{path}: unknown {value!r}{suggest(str(value), expected)}"
    if kind in _BOUNDS:
        text, key = _BOUNDS[kind]
        bound = ctx.get(key)
        shown = f"{bound:g}" if isinstance(bound, int | float) else str(bound)
        return f"{path}: {text} {shown}: {value!r}"
    if kind in _SIMPLE:
        return f"{path}: {_SIMPLE[kind]}: {_short(value)}"
    if kind == "too_short":
        return f"{path}: must not be empty"
    if kind == "too_long":
        limit, actual = ctx.get("max_length"), ctx.get("actual_length")
        return f"{path}: at most {limit} items: got {actual}"
    return f"{path}: {str(err['msg']).replace('Input should be', 'must be', 1)}"


def _short(value: object) -> str:
    """repr of an offending value, cut to one readable piece."""
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _names_field(head: str, model: type[BaseModel] | None, value: object) -> bool:
    """Whether a message's head is a field of the model it came from (or a key of its input)."""
    if model is not None and head in model.model_fields:
        return True
    return isinstance(value, Mapping) and head in value


def _clean(
    loc: tuple[int | str, ...], model: type[BaseModel] | None
) -> tuple[tuple[int | str, ...], type[BaseModel] | None]:
    """The location without pydantic's validator and union-branch labels, and the model at it."""
    out: list[int | str] = []
    current: Any = model
    for part in loc:
        if isinstance(part, str) and (part.startswith("function-") or "[" in part):
            continue
        if isinstance(part, str) and _is_branch(current, part):
            continue
        out.append(part)
        current = _step(current, part)
    return tuple(out), current if _is_model(current) else None


def _walk(loc: Sequence[int | str], model: type[BaseModel] | None) -> type[BaseModel] | None:
    current: Any = model
    for part in loc:
        current = _step(current, part)
    return current if _is_model(current) else None


def _is_model(tp: object) -> bool:
    return isinstance(tp, type) and hasattr(tp, "model_fields")


def _step(current: Any, part: int | str) -> Any:
    """The type one location part below ``current`` (None when it cannot be followed)."""
    if current is None:
        return None
    if isinstance(part, int):
        args = [a for a in _members(current) if typing.get_origin(a) in (list, tuple)]
        inner = typing.get_args(args[0]) if args else ()
        return _unwrap(inner[0]) if inner else None
    for m in _members(current):
        if typing.get_origin(m) is dict:  # a key of a mapping: the value's type
            return _unwrap(typing.get_args(m)[1]) if typing.get_args(m) else None
    models = [m for m in _members(current) if _is_model(m)]
    for m in models:
        if part in m.model_fields:
            return _unwrap(m.model_fields[part].annotation)
    return None


def _members(tp: Any) -> list[Any]:
    """The alternatives of a union (``X | None`` included), or ``[tp]``."""
    tp = _unwrap(tp)
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        return [_unwrap(a) for a in typing.get_args(tp) if a is not type(None)]
    return [tp]


def _unwrap(tp: Any) -> Any:
    while typing.get_origin(tp) is typing.Annotated:
        tp = typing.get_args(tp)[0]
    return tp


def _is_branch(current: Any, part: str) -> bool:
    """Whether ``part`` names a union alternative (pydantic puts it in the location)."""
    members = _members(current) if current is not None else []
    if len(members) < 2:
        return False
    names = {getattr(m, "__name__", str(m)) for m in members}
    return part in names

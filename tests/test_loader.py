"""The one safe YAML/JSON loader (uavcine.util.loader) and the one error formatter
(uavcine.util.errors)."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Literal

import pytest
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from uavcine.preflight.plans import PlanError, load_plan
from uavcine.util.errors import describe_error, field_path, format_validation_error, suggest
from uavcine.util.loader import (
    MAX_DEPTH,
    MAX_DOCUMENT_BYTES,
    MAX_EXPANDED_NODES,
    DocumentError,
    load_document,
    parse_document,
)


def _billion_laughs() -> str:
    text = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
    for prev, name in zip("abcdefgh", "bcdefghi", strict=True):
        text += f"{name}: &{name} [{', '.join([f'*{prev}'] * 9)}]\n"
    return text


def _error(text: str, syntax: Literal["yaml", "json"] = "yaml") -> str:
    with pytest.raises(DocumentError) as info:
        parse_document(text, source="doc", syntax=syntax)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_plain_documents_parse() -> None:
    assert parse_document("a: 1\nb: [x, 2.5, null, true]\n") == {
        "a": 1,
        "b": ["x", 2.5, None, True],
    }
    assert parse_document('{"a": {"b": [1, {}]}}', syntax="json") == {"a": {"b": [1, {}]}}
    assert parse_document("") is None
    # A shared alias is fine while it stays small.
    assert parse_document("a: &x [1, 2]\nb: *x\n") == {"a": [1, 2], "b": [1, 2]}


def test_duplicate_keys_are_errors_with_line_and_column() -> None:
    assert _error("a: 1\nb:\n  c: 2\n  c: 3\n") == "doc:4:3: invalid YAML: duplicate key 'c'"
    assert (
        _error('{"a": 1,\n "b": {"c": 2, "c": 3}}', "json")
        == "doc:2:16: invalid JSON: duplicate key 'c'"
    )
    assert (
        _error('{"a": {}, "b": [1], "a": 2}', "json") == "doc:1:21: invalid JSON: duplicate key 'a'"
    )


def test_billion_laughs_is_refused_quickly() -> None:
    start = time.perf_counter()
    message = _error(_billion_laughs())
    assert time.perf_counter() - start < 1.0
    assert message == (
        f"doc:7:4: invalid YAML: aliases expand the document beyond {MAX_EXPANDED_NODES} nodes"
    )


def test_recursive_alias_deep_nesting_and_odd_scalars() -> None:
    assert "an alias refers to the node that contains it" in _error("a: &a [1, *a]\n")
    deep = "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1)
    assert f"nested more than {MAX_DEPTH} levels deep" in _error(deep)
    assert f"nested more than {MAX_DEPTH} levels deep" in _error(deep, "json")
    very_deep = "[" * 5000 + "]" * 5000  # beyond Python's recursion limit
    assert _error(very_deep, "json").startswith("doc: invalid JSON: nested more than")
    assert _error(very_deep).startswith("doc:")
    assert "unhashable" in _error("? [a, b]\n: 1\n")
    assert "digits" in _error("a: " + "1" * 5000 + "\n")
    assert "digits" in _error('{"a": ' + "1" * 5000 + "}", "json")
    assert _error("a: [1, 2\n").startswith("doc:")


def test_files(tmp_path: Path) -> None:
    good = tmp_path / "x.json"
    good.write_text('{"a": [1, 2]}', encoding="utf-8")
    assert load_document(good) == {"a": [1, 2]}
    assert load_document(good, syntax="yaml") == {"a": [1, 2]}  # JSON is YAML too
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * (MAX_DOCUMENT_BYTES + 1))
    with pytest.raises(DocumentError, match=r"big\.yaml: the sweep file is larger than the limit"):
        load_document(big, what="sweep")
    exact = tmp_path / "exact.yaml"
    exact.write_bytes(b"#" * MAX_DOCUMENT_BYTES)
    assert load_document(exact) is None
    with pytest.raises(DocumentError, match=r"missing\.yaml: no such plan file$"):
        load_document(tmp_path / "missing.yaml", what="plan")
    with pytest.raises(DocumentError, match=r"cannot read the plan"):
        load_document(tmp_path, what="plan")  # a folder
    latin = tmp_path / "latin.yaml"
    latin.write_bytes("a: caf\xe9\n".encode("latin-1"))
    with pytest.raises(DocumentError, match=r"not UTF-8"):
        load_document(latin)


def test_plans_use_the_loader(tmp_path: Path) -> None:
    lol = tmp_path / "lol.yaml"
    lol.write_text(_billion_laughs(), encoding="utf-8")
    with pytest.raises(PlanError) as info:
        load_plan(lol)
    assert str(info.value).startswith(f"{lol}:7:4: invalid YAML: aliases expand the document")
    dup = tmp_path / "dup.json"
    dup.write_text('{"target": {"synthetic": {"seed": 1}},\n "target": {}}', encoding="utf-8")
    with pytest.raises(PlanError, match=rf"^{dup}:2:2: invalid JSON: duplicate key 'target'$"):
        load_plan(dup)


# --- the formatter --------------------------------------------------------------------------------


class _Inner(BaseModel):
    model_config = ConfigDict(extra="forbid")
    speed: float = Field(default=1.0, gt=0)
    mode: Literal["fast", "slow"] = "fast"

    @model_validator(mode="after")
    def _check(self) -> _Inner:
        if self.mode == "slow" and self.speed > 5:
            raise ValueError("speed: too fast for 'slow'")
        return self


class _Outer(BaseModel):
    model_config = ConfigDict(extra="forbid")
    items: list[_Inner] = Field(default_factory=list, max_length=2)
    one: _Inner | None = None
    either: float | list[float] = 0.0
    named: dict[str, _Inner] = Field(default_factory=dict)


def _describe(data: object) -> str:
    with pytest.raises(ValidationError) as info:
        _Outer.model_validate(data)
    return format_validation_error("f.yaml", info.value, model=_Outer)


def test_formatter_names_the_field_path() -> None:
    assert field_path(("a", 0, "b", 3)) == "a[0].b[3]"
    assert suggest("fats", ["fast", "slow"]) == " (did you mean 'fast'?)"
    assert suggest("zzz", ["fast", "slow"]) == " (expected one of: fast, slow)"
    assert _describe({"items": [{}, {"speed": -1}]}) == "f.yaml: items[1].speed: must be > 0: -1"
    assert (
        _describe({"items": [{"sped": 1}]})
        == "f.yaml: items[0].sped: unknown field (did you mean 'speed'?)"
    )
    assert _describe({"itms": []}) == "f.yaml: itms: unknown field (did you mean 'items'?)"
    assert (
        _describe({"one": {"mode": "slo"}})
        == "f.yaml: one.mode: unknown 'slo' (did you mean 'slow'?)"
    )
    # A model-level message naming one of the model's fields is reported at that field.
    assert (
        _describe({"one": {"mode": "slow", "speed": 9}}) == "f.yaml: one.speed: too fast for 'slow'"
    )
    assert _describe({"items": [{}, {}, {}]}) == "f.yaml: items: at most 2 items: got 3"
    # Union branches are not part of the path.
    assert _describe({"either": "x"}).startswith("f.yaml: either: must be a number: 'x'")
    assert _describe({"named": {"k": {"speed": 0}}}) == "f.yaml: named.k.speed: must be > 0: 0"
    with pytest.raises(ValidationError) as info:
        _Outer.model_validate({"items": [{"speed": 0}], "one": {"speed": 0}})
    assert format_validation_error(None, info.value, more=True) == (
        "items[0].speed: must be > 0: 0 (and 1 more)"
    )
    err = info.value.errors()[0]
    assert describe_error(err, at=("plan",)) == "plan.items[0].speed: must be > 0: 0"

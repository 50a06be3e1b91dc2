"""The one safe loader of YAML and JSON documents (plans, sweeps), with bounded cost.

Rules, the same for both syntaxes:

* **Size.** A document is at most :data:`MAX_DOCUMENT_BYTES` (1 MiB) of UTF-8; a larger file is
  refused before it is parsed.
* **Duplicate keys** are errors (YAML and JSON would silently keep the last one).
* **Aliases** (YAML's ``&a`` / ``*a``) may not expand the document beyond
  :data:`MAX_EXPANDED_NODES` nodes, counted as if every alias were copied out, nor refer to
  themselves: a "billion laughs" document of a few hundred bytes is refused at once instead of
  growing to gigabytes downstream. An alias-free document within the size limit never reaches
  the node limit.
* **Nesting** deeper than :data:`MAX_DEPTH` levels is refused.
* **Tags.** Only the plain-data tags of YAML's core schema (:data:`ALLOWED_TAGS`: mappings,
  lists, strings, numbers, booleans, null, and the timestamps a plain date resolves to) may
  appear; ``!!binary``, ``!!set``, ``!!omap``, ``!!pairs``, ``!!python/...`` and custom ``!tags``
  are refused at the node that carries them.
* **Files.** Only a regular file is read (a symbolic link to one is fine): a FIFO, a device or a
  directory is refused before it is opened, so that a pipe with no writer cannot hang the
  command. A UTF-8 byte-order mark is dropped, for JSON as for YAML.
* **Errors** are a :class:`DocumentError` (a ``ValueError``) of one line naming the file and,
  for syntax errors, the line and column: ``plan.yaml:12:5: invalid YAML: duplicate key 'seed'``.

YAML is read with PyYAML's safe loader (libyaml's when installed), so only plain data comes out:
mappings, lists, strings, numbers, booleans and None.

>>> parse_document('{"a": 1, "b": [true, null]}', source="x.json", syntax="json")
{'a': 1, 'b': [True, None]}
>>> parse_document("a: 1\\na: 2\\n", source="x.yaml")
Traceback (most recent call last):
uavcine.util.loader.DocumentError: x.yaml:2:1: invalid YAML: duplicate key 'a'
"""

from __future__ import annotations

import json
import json.decoder
import json.scanner
import os
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import yaml

__all__ = [
    "ALLOWED_TAGS",
    "MAX_DEPTH",
    "MAX_DOCUMENT_BYTES",
    "MAX_EXPANDED_NODES",
    "DocumentError",
    "load_document",
    "parse_document",
    "regular_file",
]

#: Largest document read [bytes] (1 MiB): a plan of 10^4 shots fits in it.
MAX_DOCUMENT_BYTES = 1 << 20
#: Most nodes (mappings, lists, scalars) a YAML document may have once its aliases are expanded.
MAX_EXPANDED_NODES = 1_000_000
#: Deepest nesting of mappings and lists.
MAX_DEPTH = 64

#: The YAML tags a document may carry: the core schema's plain data. A timestamp is what a plain
#: ``2024-05-01`` resolves to (the models then say what they expect); everything else, e.g.
#: ``!!binary`` (bytes), ``!!set`` or a custom ``!tag``, is refused.
ALLOWED_TAGS = frozenset(
    f"tag:yaml.org,2002:{name}"
    for name in ("map", "seq", "str", "int", "float", "bool", "null", "timestamp")
)

Syntax = Literal["yaml", "json"]


class DocumentError(ValueError):
    """A document that cannot be read or parsed: one line, ``file[:line:col]: what is wrong``."""


def load_document(
    path: str | os.PathLike[str], *, what: str = "document", syntax: Syntax | None = None
) -> Any:
    """Read and parse a YAML or JSON file under the rules of this module.

    Parameters
    ----------
    path : path
        The file; ``.json`` is parsed as JSON, anything else as YAML (unless ``syntax`` says).
    what : str
        What the file is, for the messages (``"plan"``: ``no such plan file``).
    syntax : {"yaml", "json"}, optional
        Override the choice by suffix.

    Returns
    -------
    object
        The parsed document (None for an empty YAML file).

    Raises
    ------
    DocumentError
        Missing or unreadable file, too large, bad syntax, duplicate keys, runaway aliases.
    """
    p = Path(path)
    name = str(path)
    regular_file(p, what=what, error=DocumentError)
    try:
        with p.open("rb") as fh:
            raw = fh.read(MAX_DOCUMENT_BYTES + 1)
    except FileNotFoundError:
        raise DocumentError(f"{name}: no such {what} file") from None
    except OSError as exc:
        raise DocumentError(f"{name}: cannot read the {what}: {exc}") from None
    if len(raw) > MAX_DOCUMENT_BYTES:
        raise DocumentError(
            f"{name}: the {what} file is larger than the limit of {MAX_DOCUMENT_BYTES} bytes "
            "(1 MiB)"
        )
    try:
        text = raw.decode("utf-8-sig")  # drops a byte-order mark (JSON does not allow one)
    except UnicodeDecodeError as exc:
        raise DocumentError(f"{name}: cannot read the {what}: not UTF-8 text: {exc}") from None
    if syntax is None:
        syntax = "json" if p.suffix.lower() == ".json" else "yaml"
    return parse_document(text, source=name, syntax=syntax)


def regular_file(
    path: str | os.PathLike[str],
    *,
    what: str = "document",
    error: type[ValueError] = ValueError,
) -> Path:
    """``path`` if it is a regular file (or a link to one), checked without opening it.

    Opening a FIFO blocks until a writer comes, and a device such as ``/dev/zero`` never ends:
    both are refused here with one line, ``p.yaml: cannot read the plan: not a regular file (a
    FIFO)``, raised as ``error`` (a ValueError subclass the caller's messages use).

    Raises
    ------
    error
        Missing file (``no such <what> file``), or not a regular file.
    """
    p = Path(path)
    try:
        mode = p.stat().st_mode  # follows links: a dangling one is missing
    except FileNotFoundError:
        raise error(f"{path}: no such {what} file") from None
    except OSError as exc:
        raise error(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(mode):
        raise error(f"{path}: cannot read the {what}: not a regular file ({_file_kind(mode)})")
    return p


def _file_kind(mode: int) -> str:
    kinds = (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    )
    return next((name for test, name in kinds if test(mode)), "not a file")


def parse_document(text: str, *, source: str = "<document>", syntax: Syntax = "yaml") -> Any:
    """Parse YAML or JSON text under the rules of this module (:class:`DocumentError` if not)."""
    if len(text.encode("utf-8")) > MAX_DOCUMENT_BYTES:
        raise DocumentError(
            f"{source}: the document is larger than the limit of {MAX_DOCUMENT_BYTES} bytes"
        )
    try:
        return _parse_json(text, source) if syntax == "json" else _parse_yaml(text, source)
    except RecursionError:
        raise DocumentError(
            f"{source}: invalid {syntax.upper()}: nested more than {MAX_DEPTH} levels deep"
        ) from None


# --- YAML ---------------------------------------------------------------------------------------

_Base: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Loader(_Base):
    """The safe loader, rejecting duplicate keys and runaway aliases (module docstring)."""

    def get_single_data(self) -> Any:
        node = self.get_single_node()
        if node is None:
            return None
        _check_expansion(node)
        return self.construct_document(node)


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node)
        try:
            duplicate = key in seen
        except TypeError:  # an unhashable key: construct_mapping says so with its mark
            break
        if duplicate:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        seen.add(key)
    return loader.construct_mapping(node)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _check_expansion(root: yaml.Node) -> None:
    """Refuse an alias that refers to itself, nesting beyond MAX_DEPTH, or a document that
    aliases expand beyond MAX_EXPANDED_NODES nodes (each node counted once per reference)."""
    size: dict[int, int] = {}  # expanded size of each node already done, by id
    open_: set[int] = set()  # nodes on the current path
    # Iterative post-order walk: (node, depth, children pushed yet?).
    stack: list[tuple[yaml.Node, int, bool]] = [(root, 1, False)]
    while stack:
        node, depth, expanded = stack.pop()
        key = id(node)
        children = _children(node)
        if expanded:
            open_.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in children)
            if size[key] > MAX_EXPANDED_NODES:
                raise _mark_error(
                    node, f"aliases expand the document beyond {MAX_EXPANDED_NODES} nodes"
                )
            continue
        if key in size:
            continue
        if key in open_:
            raise _mark_error(node, "an alias refers to the node that contains it")
        if depth > MAX_DEPTH:
            raise _mark_error(node, f"nested more than {MAX_DEPTH} levels deep")
        if node.tag not in ALLOWED_TAGS:
            tag = _short_tag(node.tag)
            raise _mark_error(node, f"the tag {tag!r} is not allowed (plain data only)")
        open_.add(key)
        stack.append((node, depth, True))
        for child in reversed(children):  # the first child is walked first: errors in order
            if id(child) in open_:
                raise _mark_error(child, "an alias refers to the node that contains it")
            if id(child) not in size:
                stack.append((child, depth + 1, False))


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []


def _short_tag(tag: str) -> str:
    """``tag:yaml.org,2002:binary`` -> ``!!binary`` (as written); other tags as they are."""
    prefix = "tag:yaml.org,2002:"
    return "!!" + tag.removeprefix(prefix) if tag.startswith(prefix) else tag


def _mark_error(node: yaml.Node, problem: str) -> yaml.YAMLError:
    return yaml.constructor.ConstructorError(None, None, problem, node.start_mark)


def _parse_yaml(text: str, name: str) -> Any:
    try:
        return yaml.load(text, Loader=_Loader)  # a safe loader (module docstring)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{name}:{mark.line + 1}:{mark.column + 1}" if mark is not None else name
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise DocumentError(f"{where}: invalid YAML: {problem}") from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise DocumentError(f"{name}: invalid YAML: {str(exc).splitlines()[0]}") from None


# --- JSON ---------------------------------------------------------------------------------------


# The pure-Python pieces of the json module (not in its type stubs): its object parser, and the
# scanner that calls a replaceable one.
_JSON_OBJECT: Callable[..., tuple[list[tuple[str, Any]], int]] = vars(json.decoder)["JSONObject"]
_SCANSTRING: Callable[[str, int, bool], tuple[str, int]] = vars(json.decoder)["scanstring"]
_WHITESPACE: Any = vars(json.decoder)["WHITESPACE"]
_PY_SCANNER: Callable[[json.JSONDecoder], Any] = vars(json.scanner)["py_make_scanner"]


class _DuplicateKey(Exception):
    def __init__(self, key: str, pos: int) -> None:
        super().__init__(key)
        self.key = key
        self.pos = pos


def _parse_object(
    s_and_end: tuple[str, int],
    strict: bool,
    scan_once: Callable[[str, int], tuple[Any, int]],
    object_hook: Any,
    object_pairs_hook: Any,
    memo: dict[str, str] | None = None,
) -> tuple[dict[str, Any], int]:
    """json's object parser, then a check for a key given twice (with its position)."""
    pairs, end = _JSON_OBJECT(
        s_and_end, strict, scan_once, None, lambda p: p, {} if memo is None else memo
    )
    if len({k for k, _ in pairs}) == len(pairs):
        return dict(pairs), end
    s, pos = s_and_end
    # Walk the (valid) object again to find where the second occurrence starts.
    ws = _WHITESPACE.match
    seen: set[str] = set()
    while True:
        pos = ws(s, pos).end()
        if s[pos] == "}":
            break
        start = pos
        key, pos = _SCANSTRING(s, pos + 1, strict)
        if key in seen:
            raise _DuplicateKey(key, start)
        seen.add(key)
        pos = ws(s, pos).end() + 1  # past ':'
        pos = ws(s, pos).end()
        _, pos = scan_once(s, pos)
        pos = ws(s, pos).end()
        if s[pos] == ",":
            pos += 1
    return dict(pairs), end  # not reached: a duplicate was counted


class _Decoder(json.JSONDecoder):
    """The standard decoder with the pure-Python scanner, whose object parser can be replaced."""

    def __init__(self) -> None:
        super().__init__()
        self.parse_object = _parse_object
        self.scan_once = _PY_SCANNER(self)


def _parse_json(text: str, name: str) -> Any:
    try:
        data = _Decoder().decode(text)
    except json.JSONDecodeError as exc:
        raise DocumentError(f"{name}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from None
    except _DuplicateKey as exc:
        line = text.count("\n", 0, exc.pos) + 1
        col = exc.pos - (text.rfind("\n", 0, exc.pos) + 1) + 1
        raise DocumentError(
            f"{name}:{line}:{col}: invalid JSON: duplicate key {exc.key!r}"
        ) from None
    except ValueError as exc:  # e.g. an integer of more digits than Python converts
        raise DocumentError(f"{name}: invalid JSON: {str(exc).splitlines()[0]}") from None
    _check_depth(data, name)
    return data


def _check_depth(data: Any, name: str) -> None:
    stack: list[tuple[Any, int]] = [(data, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, dict | list):
            if depth > MAX_DEPTH:
                raise DocumentError(
                    f"{name}: invalid JSON: nested more than {MAX_DEPTH} levels deep"
                )
            values = item.values() if isinstance(item, dict) else item
            stack.extend((v, depth + 1) for v in values)

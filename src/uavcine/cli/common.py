"""What every command module of the CLI shares: the user-error exception, JSON-or-text output,
and options that convert their values without pydantic.

typer converts every option value with a pydantic ``TypeAdapter``; importing pydantic costs
about 0.1 s, a third of the start-up budget of ``uavcine shot``. :func:`plain_options` makes the
options of a command (and its ``--help``) convert their plain types (numbers, strings, flags,
lists and tuples of them) with ``float``/``str`` instead; any other type converts as typer does.
It relies on typer building each option's converter through ``get_runtime_param`` and the help
option through ``get_help_option``; should a future typer not, the options simply convert as
typer does (slower, the same values). Kept free of heavy imports: loaded on every start-up.
"""

from __future__ import annotations

import json
import types
import typing
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, NoReturn

import typer
from typer.core import TyperArgument, TyperCommand, TyperGroup, TyperOption

__all__ = [
    "JSON_HELP",
    "OptionErrors",
    "PlainCommand",
    "UserError",
    "emit",
    "estimator_options",
    "fail",
    "interrupt_note",
    "mcap_option",
    "on_interrupt",
    "plain_option",
    "plain_options",
    "q_estimator_option",
    "readable_metavars",
    "receiver_option",
    "rule_option",
    "to_stdout",
    "tracker_option",
    "wide_console",
    "write_result",
]


class UserError(Exception):
    """A bad input the CLI reports in one line with exit code 2."""


def fail(message: str) -> NoReturn:
    """Stop the command with a one-line user error (exit code 2)."""
    raise UserError(message)


class OptionErrors:
    """The one-line errors of a command's options, reported all at once.

    Each independent check runs in ``with errors.check():`` (a ``ValueError`` or
    :class:`UserError` there is kept) or reports with :meth:`add`; :meth:`done` stops the
    command with every message in one line (``"; "`` between them, exit code 2), so that a user
    fixes all the options in one run. A check that needs an earlier one's value goes after
    :meth:`done`.
    """

    def __init__(self) -> None:
        self.messages: list[str] = []

    @contextmanager
    def check(self) -> Iterator[None]:
        """Keep this block's ``ValueError`` / :class:`UserError` message and carry on."""
        try:
            yield
        except (ValueError, UserError) as exc:
            self.messages.append(str(exc))

    def add(self, message: str) -> None:
        """Keep ``message``, one line naming the option."""
        self.messages.append(message)

    def done(self) -> None:
        """Stop with every message kept (exit code 2); nothing if there is none."""
        if self.messages:
            fail("; ".join(dict.fromkeys(self.messages)))


#: What the command in progress says it keeps when Ctrl-C stops it (:func:`on_interrupt`).
_interrupt_note: list[str | Callable[[], str | None]] = []


def on_interrupt(note: str | Callable[[], str | None]) -> None:
    """Tell the user ``note`` (what is kept, how to resume) if Ctrl-C stops the command; a
    callable is asked then (None: nothing to say, e.g. no cell was done yet)."""
    _interrupt_note[:] = [note]


def interrupt_note() -> str | None:
    """The note of :func:`on_interrupt`, once (None if the command set none)."""
    note = _interrupt_note[0] if _interrupt_note else None
    _interrupt_note.clear()
    return note() if callable(note) else note


#: The help of every command's ``--json``: one meaning everywhere.
JSON_HELP = "Also write the result as JSON to PATH; '-' prints it instead of the text."


def to_stdout(json_to: object) -> bool:
    """Whether a ``--json`` value means standard output (``-``)."""
    return json_to is not None and str(json_to) == "-"


def write_result(
    json_to: object, payload: object, *, indent: int | None = 2, announce: bool = True
) -> None:
    """Write ``payload`` as the ``--json`` value says: ``-`` prints it, a path gets the file
    (atomically, ``wrote PATH`` on stderr unless not ``announce``: a command that lists its
    files once they are all in place). Non-finite numbers are refused (JSON has none)."""
    if json_to is None:
        return
    if to_stdout(json_to):
        typer.echo(json.dumps(payload, indent=indent, sort_keys=True, allow_nan=False))
        return
    from uavcine.util.io import write_json  # tempfile is not needed at start-up

    write_json(str(json_to), payload)
    if announce:
        typer.echo(f"wrote {json_to}", err=True)


#: The width of a console that is not a terminal (a pipe, a log): wide enough that no table of
#: the CLI is cut (rich's default there is 80 columns, which cuts the plan's intervals).
PIPE_WIDTH = 1000


def wide_console(stderr: bool = False) -> Any:
    """A rich ``Console`` on stdout (or stderr): the terminal's width on a terminal, else
    :data:`PIPE_WIDTH` columns. rich is imported here, not at start-up."""
    from rich.console import Console

    console = Console(stderr=stderr)
    return console if console.is_terminal else Console(stderr=stderr, width=PIPE_WIDTH)


def emit(payload: dict[str, object], json_to: str | None, text: str) -> None:
    """Print ``text``, or ``payload`` as one JSON line for ``--json -``; ``--json PATH`` also
    writes ``payload`` there."""
    if not to_stdout(json_to):
        typer.echo(text)
    write_result(json_to, payload, indent=None)


# The options that pick how a tool judges feasibility (``check-plan``, ``replay``): one name,
# metavar and meaning everywhere; each command adds where its default comes from (``where``).
# Values are checked by the command (``uavcine.loop.params.check``: a one-line error naming
# the option), not here: this module stays free of the parameter table's imports.


def rule_option(where: str = "") -> Any:
    """``--rule paper|tracker``: the feasibility rule."""
    return typer.Option(
        "--rule",
        metavar="paper|tracker",
        help="Feasibility rule: paper (Eq 6: the next image within R of the centre) or tracker "
        f"(the image's displacement within the tracker's reach){where}.",
    )


def mcap_option() -> Any:
    """``--mcap OUT.mcap``: the timeline as MCAP for Foxglove (:mod:`uavcine.report.foxglove`)."""
    return typer.Option(
        metavar="OUT.mcap", help="Also write the timeline as MCAP for Foxglove (the 'ros' extra)."
    )


def tracker_option(where: str = "") -> Any:
    """``--tracker NAME``: the rule's radius model."""
    return typer.Option(
        "--tracker",
        metavar="NAME",
        help=f"Radius model: paper (w k r) or kcf, csrt, mosse, medianflow, mil{where}.",
    )


def q_estimator_option(where: str = "") -> Any:
    """``--q-estimator NAME``: the estimator of the next position (q_t and P(failure))."""
    return typer.Option(
        "--q-estimator",
        metavar="NAME",
        help="Estimator of the next position: causal, lookahead, oracle (the paper's "
        f"readings), kf-cv, kf-ca, polyfit-N{where}.",
    )


def zoom_type_option() -> Any:
    """``--zoom-type range|focal-length|hfov``: how ``--mavlink`` states the zoom."""
    return typer.Option(
        "--zoom-type",
        metavar="range|focal-length|hfov",
        help="--mavlink: MAV_CMD_SET_CAMERA_ZOOM as percent of the zoom range (ArduPilot), "
        "focal length [mm] or horizontal field of view [deg].",
    )


def scene_option(what: str, *, needs: str = "") -> Any:
    """``--scene sphere|3d`` (the names of :data:`uavcine.loop.params.NAMES` ``["scene"]``):
    ``what`` the tool renders, and what else the option ``needs``."""
    from uavcine.loop.params import NAMES  # here: every command imports this module

    return typer.Option(
        help=f"{what} ({'|'.join(NAMES['scene'])}); the 3d scenes need the 'render' extra "
        f"(docs/scenes.md){needs}."
    )


def schema_help(name: str, note: str = "") -> str:
    """The help of the schema's parameter ``name`` (:data:`uavcine.loop.params.PARAMS`) as an
    option's: capitalised, a ``note`` of the tool's own, a full stop."""
    from uavcine.loop.params import PARAMS  # here: every command imports this module

    p = PARAMS[name]
    return f"{p.help[0].upper()}{p.help[1:]}{note}."


def receiver_option(name: str, note: str = "") -> Any:
    """``--drone-receiver`` / ``--subject-receiver`` (``name``: ``drone_receiver`` or
    ``subject_receiver`` of :data:`uavcine.loop.params.PARAMS`): flag and help from the
    schema, one meaning in every tool, and a ``note`` of the tool's own."""
    from uavcine.loop.params import PARAMS  # here: every command imports this module

    return typer.Option(PARAMS[name].flag, metavar="NAME", help=schema_help(name, note))


def check_receivers(drone_receiver: str | None, subject_receiver: str | None) -> bool:
    """``--drone-receiver`` / ``--subject-receiver``, checked as every tool takes them: each
    name through the schema, both or neither (a ``ValueError`` of one line naming the
    options); whether they were given."""
    from uavcine.loop.params import PARAMS, check  # the parameter table: not at start-up

    for name, value in (("drone_receiver", drone_receiver), ("subject_receiver", subject_receiver)):
        check(name, value, where=PARAMS[name].flag)
    if (drone_receiver is None) != (subject_receiver is None):
        raise ValueError("--drone-receiver and --subject-receiver go together: give both")
    return drone_receiver is not None


def estimator_options(**values: str | None) -> dict[str, str | None]:
    """The values of ``--rule``, ``--tracker``, ``--q-estimator`` (keyword = field name),
    checked: a ``ValueError`` of one line naming the option. None stays None (not given)."""
    from uavcine.loop.params import check  # the parameter table: pydantic, not at start-up

    out: dict[str, str | None] = {}
    for name, value in values.items():
        flag = "--" + name.replace("_", "-")
        out[name] = None if value is None else str(check(name, value, where=flag))
    return out


class _PlainConversion:
    """Converts an option's command-line strings with ``float``/``str`` (typer's RuntimeParam
    interface: ``coerce(value, param, ctx)``)."""

    def __init__(self, convert: Callable[[Any], Any], as_list: bool) -> None:
        self.convert = convert
        self.as_list = as_list

    def coerce(self, value: Any, param: Any, ctx: Any) -> Any:
        if value is None:
            return () if param.multiple or param.nargs == -1 else None
        try:
            if isinstance(value, list | tuple):
                items = [self.convert(v) for v in value]
                return items if self.as_list else tuple(items)
            return self.convert(value)
        except ValueError:
            raise typer.BadParameter(f"not a number: {value!r}", ctx=ctx, param=param) from None


def _plain(annotation: Any) -> _PlainConversion | None:
    """The conversion of a float, str, ``X | None``, ``tuple[X, ...]`` or ``list[X]`` option."""
    origin = typing.get_origin(annotation)
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if origin in (typing.Union, types.UnionType) and len(args) == 1:
        return _plain(args[0])
    if origin in (list, tuple) and args and all(a is args[0] for a in args):
        inner = _plain(args[0])
        return None if inner is None else _PlainConversion(inner.convert, origin is list)
    if annotation is bool:  # flags, --help included
        return _PlainConversion(_to_bool, False)
    if annotation is float:
        return _PlainConversion(float, False)
    if annotation is str:
        return _PlainConversion(str, False)
    return None


def _to_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return value
    text = str(value).strip().lower()
    if text in ("1", "true", "yes", "on", "y", "t"):
        return True
    if text in ("0", "false", "no", "off", "n", "f"):
        return False
    raise ValueError(value)


class _PlainOption(TyperOption):
    """A typer option converted by :class:`_PlainConversion` when its type allows (else as
    typer does)."""

    def get_runtime_param(self) -> Any:
        descriptor = getattr(self, "type_descriptor", None)
        plain = _plain(getattr(descriptor, "annotation", None))
        return plain if plain is not None else super().get_runtime_param()


def plain_option(option: Any) -> Any:
    """``option``, converting its values without pydantic if it is a plain typer option."""
    if type(option) is TyperOption:
        option.__class__ = _PlainOption
    return option


class PlainCommand(TyperCommand):
    """A typer command whose help option converts without pydantic."""

    def get_help_option(self, ctx: Any) -> Any:
        return plain_option(super().get_help_option(ctx))


def plain_options(command: TyperCommand | TyperGroup) -> None:
    """Let the options of ``command`` (a group's: its own) convert their values without
    pydantic (module docstring); a plain command's help option too."""
    for param in command.params:
        plain_option(param)
    if type(command) is TyperCommand:
        command.__class__ = PlainCommand


#: The metavar of an option by its value type (typer's own reads ``<list[float]>``).
_METAVARS = {"float": "NUMBER", "int": "INTEGER", "str": "TEXT", "Path": "PATH", "bool": "BOOL"}


def _metavar(annotation: Any) -> str | None:
    origin = typing.get_origin(annotation)
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if origin in (typing.Union, types.UnionType) and len(args) == 1:
        return _metavar(args[0])
    if origin is list and len(args) == 1:
        return _metavar(args[0])  # repeatable: one value per use
    if origin is tuple and args and Ellipsis not in args:
        names = [_metavar(a) for a in args]
        return None if None in names else " ".join(typing.cast("list[str]", names))
    return _METAVARS.get(getattr(annotation, "__name__", ""))


class _NamedArgument(TyperArgument):
    """An argument listed by its name alone (typer adds its type: ``PLAN <path>``)."""

    def display_type_rich(self, ctx: Any) -> str | None:
        return None


def readable_metavars(command: Any) -> None:
    """Give each value option of ``command`` that has no metavar of its own one named by its
    type (``NUMBER``, ``INTEGER``, ``TEXT``, ``PATH``; a tuple's per value), and each argument
    its name in capitals."""
    for param in getattr(command, "params", ()):
        if param.metavar is not None or getattr(param, "is_flag", False):
            continue
        if type(param) is TyperArgument:  # named as in the usage line (PLAN), without <path>
            param.metavar = (param.name or "value").upper()
            param.__class__ = _NamedArgument
            continue
        if not isinstance(param, TyperOption):
            continue
        descriptor = getattr(param, "type_descriptor", None)
        name = _metavar(getattr(descriptor, "annotation", None))
        if name is not None:
            param.metavar = name

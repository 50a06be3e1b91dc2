"""Command-line interface: the typer app, the entry point and its error handling.

One module per command group: :mod:`uavcine.cli.geometry` (``fmax``, ``shot``, ``focal``),
:mod:`uavcine.cli.evaluate`, :mod:`uavcine.cli.plans` (``check-plan``, ``plan-schema``),
:mod:`uavcine.cli.sweeps` (``sweep``). The geometry commands are registered at once; the others
pull in scipy, pydantic or matplotlib, so they are listed in :data:`LAZY_COMMANDS` and their
module is imported only when the command runs (or its ``--help`` is shown). ``uavcine --help``
lists every command from that table without importing any of them.

Exit codes: 0 success; 1 only where a command defines it (``check-plan``: the plan is
infeasible); 2 a user error, reported as one line ``uavcine: error: ...`` naming the argument,
file or field; 3 an unexpected failure (a bug), one line ``uavcine: internal error: ...``;
130 interrupted. The global ``--debug`` option adds the traceback.
"""

from __future__ import annotations

import importlib
import sys
import traceback
import warnings
from collections.abc import Mapping
from typing import Annotated, Any, NamedTuple, NoReturn

import typer
from typer.core import TyperCommand, TyperGroup
from typer.exceptions import TyperException

from uavcine import __version__
from uavcine.cli.common import (
    UserError,
    interrupt_note,
    plain_option,
    plain_options,
    readable_metavars,
)
from uavcine.cli.geometry import COMMANDS as GEOMETRY_COMMANDS
from uavcine.cli.geometry import expand_pixel_size
from uavcine.cli.geometry import register as register_geometry
from uavcine.util.extras import MissingExtraError

__all__ = ["LAZY_COMMANDS", "LazyCommand", "UserError", "app", "build_command", "main"]


class LazyCommand(NamedTuple):
    """A command whose module is imported on first use: ``module.register(app)`` adds it."""

    module: str
    help: str


#: The commands loaded on demand, in the order ``--help`` lists them (after the geometry ones).
#: ``help`` is the first line of the command's docstring (a test checks that they agree).
#: A new command group adds one line here.
LAZY_COMMANDS: Mapping[str, LazyCommand] = {
    "evaluate": LazyCommand(
        "uavcine.cli.evaluate",
        "Reproduce Table 1: score the rule f_s <= f_max against the geometric ground truth.",
    ),
    "check-plan": LazyCommand(
        "uavcine.cli.plans",
        "Check a cinematography plan frame by frame: exit 0 if feasible throughout, 1 if not.",
    ),
    "plan-schema": LazyCommand("uavcine.cli.plans", "Print the JSON Schema of plan files."),
    "sweep": LazyCommand(
        "uavcine.cli.sweeps",
        "Run a parameter sweep on Dask: cells stream to OUT/parts, then OUT/results.parquet.",
    ),
    "replay": LazyCommand(
        "uavcine.cli.replay",
        "Replay a real flight frame by frame: the feasible shots, and a zoom over f_max (exit 1).",
    ),
    "calibrate": LazyCommand(
        "uavcine.cli.calibrate",
        "Measure each tracker's reach on rendered one-frame jumps (the tracker models' presets).",
    ),
    "examples": LazyCommand(
        "uavcine.cli.examples", "Copy the example plans and sweeps into a folder (or list them)."
    ),
    "docs": LazyCommand(
        "uavcine.cli.docs",
        "List, print or locate the documentation shipped with uavcine (offline, this version).",
    ),
    "govern": LazyCommand(
        "uavcine.cli.govern",
        "Run the shot governor's policies on named scenarios: loss, fidelity, switches per minute.",
    ),
    "validate-rules": LazyCommand(
        "uavcine.cli.validate",
        "Score every feasibility rule against real OpenCV trackers (kappa and F per shot).",
    ),
}

EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 3
EXIT_INTERRUPTED = 130


#: ``-h`` as well as ``--help``, on every command (click passes it down to sub-contexts).
CONTEXT_SETTINGS: dict[str, Any] = {"help_option_names": ["-h", "--help"]}


def _typer_app(cls: type[TyperGroup] | None = None, completion: bool = False) -> typer.Typer:
    # rich_markup_mode=None: plain click help, without importing rich at start-up.
    return typer.Typer(
        cls=cls,
        add_completion=completion,
        context_settings=CONTEXT_SETTINGS,
        no_args_is_help=True,
        pretty_exceptions_enable=False,
        rich_markup_mode=None,
        help="Shot-type feasibility for autonomous drone cinematography.",
    )


#: A summary length no command's first sentence reaches (click cuts longer ones with "...").
_WHOLE = 10_000


class _Placeholder(TyperCommand):
    """Stands for a lazy command in the group until it is used: has its name and help only."""

    def __init__(self, name: str, lazy: LazyCommand) -> None:
        super().__init__(name, help=lazy.help)
        self.lazy = lazy


class _Interrupted(BaseException):
    """Ctrl-C in a command, past typer (which turns a ``KeyboardInterrupt`` into a silent exit
    code 130 when the app runs with ``standalone_mode=False``)."""


class _LazyGroup(TyperGroup):
    """A typer group whose :data:`LAZY_COMMANDS` are imported when resolved, not when listed."""

    def invoke(self, ctx: Any) -> Any:
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt as exc:
            raise _Interrupted from exc

    def get_command(self, ctx: Any, cmd_name: str) -> Any:
        cmd = self.commands.get(cmd_name)
        if isinstance(cmd, _Placeholder):
            cmd = self.commands[cmd_name] = _load(cmd_name, cmd.lazy)
        return cmd

    def get_help_option(self, ctx: Any) -> Any:
        return plain_option(super().get_help_option(ctx))

    def format_commands(self, ctx: Any, formatter: Any) -> None:
        # As TyperGroup's, but from the placeholders: listing the commands imports none of them.
        # Each summary whole (its first sentence), wrapped, never cut to "...": a summary cut
        # at the terminal's width says half of what the command does, and in a pipe or a log
        # there is no terminal to widen.
        commands = [(n, c) for n, c in self.commands.items() if not c.hidden]
        if commands:
            with formatter.section("Commands"):
                formatter.write_dl([(n, c.get_short_help_str(_WHOLE)) for n, c in commands])


def _load(name: str, lazy: LazyCommand) -> Any:
    sub = _typer_app()
    importlib.import_module(lazy.module).register(sub)
    command = typer.main.get_group(sub).commands[name]
    readable_metavars(command)
    return command


# Completion (--install-completion, --show-completion) costs nothing at start-up: typer's
# completion module is loaded by typer itself.
app = _typer_app(_LazyGroup, completion=True)
register_geometry(app)

#: Set by the global ``--debug`` option for the run in progress.
_debug = False


def _show_version(value: bool) -> None:
    if value:
        typer.echo(f"uavcine {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    debug: Annotated[
        bool, typer.Option("--debug", help="Show the traceback of an error (for bug reports).")
    ] = False,
    version: Annotated[
        bool,
        typer.Option(
            "--version", is_eager=True, callback=_show_version, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """Shot-type feasibility for autonomous drone cinematography."""
    global _debug
    _debug = debug


def build_command() -> TyperGroup:
    """The click group of :data:`app` with the :data:`LAZY_COMMANDS` placeholders."""
    group = typer.main.get_group(app)
    if not any(p.name == "install_completion" for p in group.params):
        # typer adds them in get_command (its __call__), not in get_group.
        group.params.extend(typer.main.get_install_completion_arguments())
    plain_options(group)
    for name in GEOMETRY_COMMANDS:
        command = group.commands[name]
        if isinstance(command, TyperCommand):
            plain_options(command)
            readable_metavars(command)
    for name, lazy in LAZY_COMMANDS.items():
        if name not in group.commands:
            group.add_command(_Placeholder(name, lazy))
    return group


def _one_line_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: object = None,
    line: str | None = None,
) -> None:
    """Warnings (a track cut short, ...) as one line on stderr, without the source line."""
    typer.echo(f"uavcine: warning: {message}", err=True)


def _first_line(exc: BaseException) -> str:
    text = str(exc)
    return text.splitlines()[0] if text.strip() else type(exc).__name__


def _written_count() -> int:
    """How many files :mod:`uavcine.util.io` has renamed into place (0 before its import: it
    is not loaded at start-up)."""
    io = sys.modules.get("uavcine.util.io")
    return len(io.written_files()) if io is not None else 0


def _interrupted(written_before: int) -> NoReturn:
    """Ctrl-C: one line on stderr naming what the run kept (files renamed into place before
    it; temporary files are removed by the writers), then exit 130."""
    io = sys.modules.get("uavcine.util.io")
    written = io.written_files()[written_before:] if io is not None else ()
    kept = list(dict.fromkeys(p for p in written if p.exists()))  # not a writer's staging files
    if not kept:
        text = "nothing was written"
    else:
        more = f" and {len(kept) - 1} more" if len(kept) > 1 else ""
        text = f"kept the files written before: {kept[0]}{more}"
    note = interrupt_note()
    typer.echo(f"uavcine: interrupted: {text}{f'; {note}' if note else ''}", err=True)
    sys.exit(EXIT_INTERRUPTED)


def main(argv: list[str] | None = None) -> None:
    """Entry point: run the app; user errors exit 2 and bugs 3, each with one line on stderr."""
    global _debug
    args = expand_pixel_size(sys.argv[1:] if argv is None else argv)
    # The option is the group's, so it precedes the command; the callback runs only after the
    # command's module is loaded, too late for an error there.
    command_at = next((i for i, a in enumerate(args) if not a.startswith("-")), len(args))
    _debug = "--debug" in args[:command_at]
    warnings.showwarning = _one_line_warning
    written_before = _written_count()
    interrupt_note()  # a note left by an earlier run in this process
    try:
        code = build_command().main(args=args, prog_name="uavcine", standalone_mode=False)
        if isinstance(code, int) and code:
            sys.exit(code)
    except (KeyboardInterrupt, _Interrupted):
        _interrupted(written_before)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        typer.echo("uavcine: aborted", err=True)
        sys.exit(EXIT_INTERRUPTED)
    except TyperException as exc:  # typer's usage errors: bad option, missing value, no command
        ctx = getattr(exc, "ctx", None)
        if type(exc).__name__ == "NoArgsIsHelpError" and ctx is not None:
            typer.echo(ctx.get_help(), err=True)
            sys.exit(EXIT_USER_ERROR)
        words = ctx.command_path.split()[1:] if ctx else []  # [] for the group itself
        hint = f" (see '{' '.join(['uavcine', *words, '--help'])}')" if ctx else ""
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        typer.echo(f"uavcine: error: {' '.join(message.split())}{hint}", err=True)
        sys.exit(EXIT_USER_ERROR)
    except MissingExtraError as exc:  # an optional dependency: name the extra that brings it
        _traceback()
        command = " ".join(["uavcine", *args[command_at : command_at + 1]])
        typer.echo(f"uavcine: error: {command}: {_first_line(exc)}", err=True)
        sys.exit(EXIT_USER_ERROR)
    except MemoryError:
        _traceback()
        typer.echo(
            "uavcine: error: out of memory: reduce the problem (--duration, --fps, the clip "
            "count, the plan's length)",
            err=True,
        )
        sys.exit(EXIT_USER_ERROR)
    except (UserError, ValueError, OSError, RuntimeError) as exc:
        # ValueError: the library's one-line input errors (PlanError, TrackError, SweepError);
        # OSError: files; RuntimeError: an OpenCV build without the requested tracker.
        _traceback()
        typer.echo(f"uavcine: error: {_first_line(exc)}", err=True)
        sys.exit(EXIT_USER_ERROR)
    except Exception as exc:  # a bug: say so in one line, never exit 1 (check-plan's "infeasible")
        _traceback()
        hint = "" if _debug else " (run with --debug for the traceback)"
        typer.echo(
            f"uavcine: internal error: {type(exc).__name__}: {_first_line(exc)}{hint}", err=True
        )
        sys.exit(EXIT_INTERNAL_ERROR)


def _traceback() -> None:
    if _debug:
        traceback.print_exc(file=sys.stderr)


if __name__ == "__main__":
    main()

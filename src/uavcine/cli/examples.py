"""The ``examples`` command: copy the example plans and sweeps shipped in the package.

The examples live in the package (``uavcine/data/examples/``), so an installed wheel has them;
the repository's top-level ``examples`` is a link to that folder (one copy, the package's).
Kept free of heavy imports.
"""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Annotated

import typer

from uavcine.cli.common import fail
from uavcine.util.io import atomic_path

__all__ = ["examples_command", "register", "shipped_examples"]


def shipped_examples() -> list[Traversable]:
    """The example files shipped in the package, sorted by name."""
    folder = resources.files("uavcine").joinpath("data", "examples")
    return sorted((f for f in folder.iterdir() if f.is_file()), key=lambda f: f.name)


def examples_command(
    folder: Annotated[
        Path | None,
        typer.Argument(help="Copy the examples into this folder (created); omit it to list them."),
    ] = None,
    force: Annotated[
        bool, typer.Option("--force", help="Replace files of the same name in FOLDER.")
    ] = False,
) -> None:
    """Copy the example plans and sweeps into a folder (or list them)."""
    files = shipped_examples()
    if folder is None:
        for f in files:
            typer.echo(f.name)
        return
    if folder.exists() and not folder.is_dir():
        fail(f"{folder}: exists and is not a folder")
    clash = [f.name for f in files if (folder / f.name).exists()]
    if clash and not force:
        fail(f"{folder}: would replace {', '.join(clash)} (give --force to replace them)")
    for f in files:
        with atomic_path(folder / f.name) as tmp:
            tmp.write_bytes(f.read_bytes())
    typer.echo(f"wrote {len(files)} examples to {folder}", err=True)


def register(app: typer.Typer) -> None:
    """Add ``examples`` to a typer app."""
    app.command("examples")(examples_command)

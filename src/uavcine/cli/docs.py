"""The ``docs`` command: the documentation shipped in the package, found without a clone.

The pages of the repository's ``docs/`` ship in the wheel (``uavcine/data/docs/``, a link to
that folder in the repository, so there is one copy) with their figures: they match the
installed version, work offline (in the field, on a companion computer) and need no web site
that could move. ``uavcine docs`` lists them, ``uavcine docs TOPIC`` prints one (Markdown, to
read or pipe into a viewer), ``uavcine docs --path`` prints the folder. Kept free of heavy
imports.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Annotated

import typer

from uavcine.cli.common import fail
from uavcine.util.errors import suggest

__all__ = ["docs_command", "docs_folder", "register", "shipped_docs"]


def docs_folder() -> Path:
    """The folder of the shipped documentation (``uavcine/data/docs``)."""
    return Path(str(resources.files("uavcine").joinpath("data", "docs")))


def shipped_docs() -> dict[str, Path]:
    """The shipped pages by topic (the file name without ``.md``), sorted."""
    folder = docs_folder()
    if not folder.is_dir():
        return {}
    return {p.stem: p for p in sorted(folder.glob("*.md"))}


def _title(path: Path) -> str:
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("# "):
            return line[2:].strip()
    return ""


def docs_command(
    topic: Annotated[
        str | None, typer.Argument(help="The page to print (omit it to list the pages).")
    ] = None,
    path: Annotated[
        bool, typer.Option("--path", help="Print the folder of the pages (or of TOPIC's page).")
    ] = False,
) -> None:
    """List, print or locate the documentation shipped with uavcine (offline, this version)."""
    pages = shipped_docs()
    if not pages:
        fail(f"no documentation in {docs_folder()} (a clone without symbolic links: see docs/)")
    if topic is None:
        if path:
            typer.echo(str(docs_folder()))
            return
        width = max(len(t) for t in pages)
        for name, page in pages.items():
            typer.echo(f"{name:<{width}}  {_title(page)}")
        typer.echo(f"\n(uavcine docs TOPIC prints one; the pages and figures are in "
                   f"{docs_folder()})", err=True)  # fmt: skip
        return
    key = topic.removesuffix(".md").lower()
    if key not in pages:
        fail(f"docs: no page {topic!r}{suggest(key, list(pages))}")
    if path:
        typer.echo(str(pages[key]))
        return
    typer.echo(pages[key].read_text(encoding="utf-8"), nl=False)


def register(app: typer.Typer) -> None:
    """Add ``docs`` to a typer app."""
    app.command("docs")(docs_command)

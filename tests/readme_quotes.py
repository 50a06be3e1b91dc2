"""The README's quoted outputs, regenerated from the tool: ``python tests/readme_quotes.py --write``
(``make readme``); ``tests/test_readme.py`` fails when a quote no longer matches.

A quote is a marker naming the shell command that printed it, then the output::

    <!-- $ uavcine shot --coverage 0.7 -->
    ```text
    MCU
    ```

(the fence's language is kept: ``<!-- $ cat examples/x.py -->`` then a ``python`` fence
quotes a file; ``<!-- $md CMD -->`` ... ``<!-- end -->`` quotes Markdown that the command
prints, a table say, unfenced; a ``(slow)`` before ``-->`` marks a command of more than a few
seconds, which only ``--write`` runs). Each command runs with ``sh -c`` in a fresh folder where
``uavcine examples examples`` has copied the shipped examples, as a pip user's would be, with
``uavcine`` this checkout's program; stdout and stderr as a terminal shows them (unbuffered, in
order).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

_QUOTE = re.compile(
    r"^<!-- \$(?P<md>md)? (?P<cmd>.+?)(?P<slow> \(slow\))? -->\n"
    r"(?:```(?P<lang>\w*)\n(?P<text>.*?)```|(?P<raw>.*?)<!-- end -->)\n",
    re.M | re.S,
)


@dataclass(frozen=True)
class Quote:
    """One quoted output: the command, whether it is slow, what the README says it printed."""

    command: str
    markdown: bool
    slow: bool
    quoted: str
    span: tuple[int, int]
    lang: str = "text"


def quotes(text: str) -> list[Quote]:
    """The quotes of a README text, in order."""
    out = []
    for m in _QUOTE.finditer(text):
        body = m["raw"] if m["md"] else m["text"]
        if body is None:
            raise ValueError(f"README: the quote of {m['cmd']!r} has the wrong fence")
        lang = m["lang"] or "text"
        out.append(Quote(m["cmd"], bool(m["md"]), bool(m["slow"]), body, m.span(), lang))
    return out


def _normal(text: str) -> str:
    return "\n".join(line.rstrip() for line in text.strip("\n").splitlines()) + "\n"


class Runner:
    """Runs quoted commands in one prepared folder (the examples copied, ``uavcine`` on PATH)."""

    def __init__(self) -> None:
        self._tmp = tempfile.TemporaryDirectory(prefix="uavcine-readme-")
        self.folder = Path(self._tmp.name)
        shim = self.folder / ".bin"
        shim.mkdir()
        (shim / "uavcine").write_text(f'#!/bin/sh\nexec "{sys.executable}" -m uavcine "$@"\n')
        (shim / "uavcine").chmod(0o755)
        (shim / "python").write_text(f'#!/bin/sh\nexec "{sys.executable}" "$@"\n')
        (shim / "python").chmod(0o755)
        self.env = {
            **os.environ,
            "PATH": f"{shim}{os.pathsep}{os.environ.get('PATH', '')}",
            "PYTHONPATH": str(ROOT / "src"),
            "PYTHONUNBUFFERED": "1",
            "COLUMNS": "100",
        }
        self.env.pop("UAVCINE", None)
        self.run("uavcine examples examples")

    def run(self, command: str) -> str:
        """What ``command`` prints (stdout and stderr in order), trailing spaces dropped."""
        done = subprocess.run(
            ["sh", "-c", command], cwd=self.folder, env=self.env, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True, timeout=3600,
        )  # fmt: skip
        return _normal(done.stdout)

    def close(self) -> None:
        self._tmp.cleanup()


def render(quote: Quote, output: str) -> str:
    """The README text of ``quote`` with ``output``."""
    slow = " (slow)" if quote.slow else ""
    if quote.markdown:
        return f"<!-- $md {quote.command}{slow} -->\n{output}<!-- end -->\n"
    return f"<!-- $ {quote.command}{slow} -->\n```{quote.lang}\n{output}```\n"


def write(text: str, *, slow: bool = True) -> str:
    """``text`` with every quote (the slow ones too if ``slow``) regenerated."""
    runner = Runner()
    try:
        parts, last = [], 0
        for q in quotes(text):
            parts.append(text[last : q.span[0]])
            parts.append(render(q, runner.run(q.command)) if slow or not q.slow else
                         text[q.span[0] : q.span[1]])  # fmt: skip
            last = q.span[1]
        parts.append(text[last:])
        return "".join(parts)
    finally:
        runner.close()


if __name__ == "__main__":
    if sys.argv[1:] not in (["--write"], ["--write", "--fast"]):
        sys.exit("usage: python tests/readme_quotes.py --write [--fast]")
    new = write(README.read_text(encoding="utf-8"), slow="--fast" not in sys.argv)
    README.write_text(new, encoding="utf-8")
    print(f"rewrote {README}")

"""The README quotes what the tool prints today, and works for a pip user first (issue 21).

Every quick quote (``tests/readme_quotes.py``: a marker naming the command, then its output) is
re-run here in a folder laid out as a pip user's after ``uavcine examples examples``; the slow
ones (minutes) are re-run by ``make readme``. A failure here means: run ``make readme`` and read
the diff.
"""

from __future__ import annotations

import difflib

import pytest

from readme_quotes import README, Runner, quotes

TEXT = README.read_text(encoding="utf-8")
QUOTES = quotes(TEXT)


@pytest.fixture(scope="module")
def runner():
    r = Runner()
    yield r
    r.close()


def test_the_readme_has_its_quotes() -> None:
    fast = [q.command for q in QUOTES if not q.slow]
    assert any(c.startswith("uavcine check-plan examples/plan-ride.yaml") for c in fast)
    assert any(c.startswith("uavcine replay package:mavic_pro.SRT") for c in fast)
    assert "python examples/onboard_loop.py" in fast
    assert sum(q.slow for q in QUOTES) >= 4  # Table 1, the noise sweep, the governor, the map
    assert all(q.quoted.strip() for q in QUOTES), "an empty quote: run make readme"


@pytest.mark.parametrize(
    "quote", [q for q in QUOTES if not q.slow], ids=lambda q: q.command.split(";")[0][:60]
)
def test_a_quote_is_what_the_command_prints_today(runner: Runner, quote) -> None:
    got = runner.run(quote.command)
    if got != quote.quoted:
        diff = "".join(difflib.unified_diff(quote.quoted.splitlines(True), got.splitlines(True),
                                            "README", "today"))  # fmt: skip
        pytest.fail(f"README quotes an old output of {quote.command!r} (make readme):\n{diff}")


def test_the_readme_is_for_a_pip_user_first() -> None:
    # Install and the three quick starts come before the research and the clone's make targets.
    order = [TEXT.index(s) for s in (
        "pip install uavcine", "## Quick start: a director", "## Quick start: a pilot",
        "## Quick start: an on-board engineer", "## Glossary", "## Developers: a clone",
        "## Research results",
    )]  # fmt: skip
    assert order == sorted(order)
    quick = TEXT[: TEXT.index("## Developers: a clone")]
    assert ".venv/bin" not in quick and "src/uavcine/data" not in quick
    assert "make demo" in TEXT and "make test" in TEXT  # the developers' part is kept


@pytest.mark.parametrize(
    "term",
    ["TCS", "WCS", "q_t", "R_max", "f_s", "ULM", "kf-cv", "LTS / VTS", "reading", "macro",
     "kappa", "fidelity", "border gain", "360-line pixels"],
)  # fmt: skip
def test_the_glossary_explains_the_jargon(term: str) -> None:
    glossary = TEXT[TEXT.index("## Glossary") : TEXT.index("## Commands")]
    assert f"| **{term}" in glossary

"""Optional dependencies: a missing extra is named in one line (exit 2), never a traceback.

A module is made missing with ``sys.modules[name] = None`` (what ``import`` then refuses)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from uavcine.cli import main
from uavcine.util.extras import EXTRAS, MissingExtraError, ensure, require

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str]:
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    code = exc.value.code
    assert isinstance(code, int)
    return code, capsys.readouterr().err


def test_require_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "cv2", None)
    with pytest.raises(MissingExtraError) as exc, require("vision"):
        import cv2  # noqa: F401
    assert str(exc.value) == (
        "needs the 'vision' extra: pip install 'uavcine[vision]' (no module cv2)"
    )
    assert exc.value.name == "cv2"


def test_require_lets_other_errors_and_present_modules_through() -> None:
    with require("parquet"):
        import json  # noqa: F401
    with pytest.raises(ZeroDivisionError), require("parquet"):
        _ = 1 / 0
    with pytest.raises(ValueError, match="unknown extra 'gui'"), require("gui"):
        pass


def test_ensure_imports_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delitem(sys.modules, "json.tool", raising=False)
    ensure("parquet", "json.tool")
    assert "json.tool" not in sys.modules
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(MissingExtraError, match=r"'parquet' extra.*no module pyarrow"):
        ensure("parquet", "pyarrow")
    with pytest.raises(MissingExtraError, match=r"no module no_such_package\.sub"):
        ensure("parquet", "no_such_package.sub")


def test_every_extra_is_in_pyproject() -> None:
    import tomllib

    pyproject = Path(__file__).resolve().parents[1] / "pyproject.toml"
    extras = tomllib.loads(pyproject.read_text())["project"]["optional-dependencies"]
    assert set(EXTRAS) <= set(extras)
    assert {"all", "dev"} <= set(extras)
    core = " ".join(tomllib.loads(pyproject.read_text())["project"]["dependencies"]).lower()
    for heavy in ("opencv", "dask", "pyarrow", "plotly"):
        assert heavy not in core


@pytest.mark.parametrize(
    ("missing", "args", "extra"),
    [
        ("cv2", ["evaluate", "--ground-truth", "tracker", "--tracker", "kcf"], "vision"),
        ("cv2", ["calibrate", "--tracker", "kcf"], "vision"),
        ("dask", ["sweep", str(EXAMPLES / "sweep-noise.yaml"), "--out", "{tmp}/s"], "sweeps"),
        (
            "pyarrow",
            [
                *("check-plan", str(EXAMPLES / "plan-synthetic.json"), "--out", "{tmp}/p"),
                *("--timeline", "timeline.parquet"),
            ],
            "parquet",
        ),
    ],
)
def test_a_command_without_its_extra_says_which_in_one_line(
    missing: str,
    args: list[str],
    extra: str,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    tmp_path: Path,
) -> None:
    monkeypatch.setitem(sys.modules, missing, None)
    code, err = _run(capsys, *(a.replace("{tmp}", str(tmp_path)) for a in args))
    assert code == 2
    assert err == (
        f"uavcine: error: uavcine {args[0]}: needs the '{extra}' extra: "
        f"pip install 'uavcine[{extra}]' (no module {missing})\n"
    )
    assert list(tmp_path.iterdir()) == []  # checked before any work

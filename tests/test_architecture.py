"""Facts about the layout, checked with plain Python (ast): layers, no circle, no private name
imported across modules, modules of one concern (a few hundred lines).

Layers, lowest first; a module imports its own sub-package or a lower layer, never a higher one:

    util < model < estimation, sources < vision, loop < governing
         < experiments, preflight, postflight, onboard < report < cli

``governing`` is the shot governor's core that the three tools share: pre-flight (plans, the
checker), post-flight (replay) and on-board (monitor, on-line governor, MAVLink) never import
each other. ``planning`` holds only the deprecated aliases of the modules that were there; nothing
imports it.

(the top-level ``uavcine/__init__.py`` re-exports the public API and is above everything but the
CLI; ``__main__`` is the CLI's).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "uavcine"
LAYER = {
    "util": 0,
    "model": 1,
    "estimation": 2,
    "sources": 2,
    "vision": 3,
    "loop": 3,
    "governing": 4,
    "experiments": 5,
    "preflight": 5,
    "postflight": 5,
    "onboard": 5,
    "report": 6,
    "": 7,  # uavcine/__init__.py
    "cli": 8,
    "__main__": 9,
    "planning": 10,  # deprecated aliases (uavcine.planning.monitor -> uavcine.onboard.monitor)
}
MAX_LINES = 600


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).with_suffix("")
        if rel.parts[0] == "data":  # package data (the example scripts), not the library
            continue
        parts = [p for p in rel.parts if p != "__init__"]
        out[".".join(["uavcine", *parts])] = path
    return out


MODULES = _modules()


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _imports(path: Path) -> list[tuple[str, list[str], bool]]:
    """(module imported, names imported, at module level) for every uavcine import."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    top = set(map(id, tree.body))
    for node in tree.body:  # `if TYPE_CHECKING:` blocks count as module level
        if isinstance(node, ast.If):
            top |= set(map(id, node.body))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("uavcine"):
            out.append((node.module, [a.name for a in node.names], id(node) in top))
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("uavcine"):
                    out.append((a.name, [], id(node) in top))
    return out


def _target(module: str, name: str) -> str:
    """The module an import of ``name`` from ``module`` depends on (a submodule if it is one)."""
    sub = f"{module}.{name}"
    return sub if sub in MODULES else module


def test_the_layer_table_covers_every_package() -> None:
    assert {_package(m) for m in MODULES} <= set(LAYER)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_imports_a_higher_layer(module: str) -> None:
    mine = _package(module)
    bad = []
    for imported, names, _ in _imports(MODULES[module]):
        for target in {_target(imported, n) for n in names} or {imported}:
            theirs = _package(target)
            if theirs != mine and LAYER[theirs] >= LAYER[mine]:
                bad.append(target)
    assert bad == [], f"{module} imports {bad} (layer {LAYER[mine]})"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_private_name_is_imported_across_modules(module: str) -> None:
    bad = [
        f"{imported}.{n}"
        for imported, names, _ in _imports(MODULES[module])
        for n in names
        if n.startswith("_") and not n.startswith("__")
    ]
    assert bad == []


def test_no_import_circle() -> None:
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for module, path in MODULES.items():
        for imported, names, _ in _imports(path):
            for target in {_target(imported, n) for n in names} or {imported}:
                if target in MODULES and target != module:
                    graph[module].add(target)
    # A package's __init__ importing its own submodules is not a circle edge back.
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if nxt.startswith(node + "."):
                continue
            if state.get(nxt) == 1:
                raise AssertionError("import circle: " + " -> ".join([*stack, node, nxt]))
            if nxt not in state:
                visit(nxt, [*stack, node])
        state[node] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])


@pytest.mark.parametrize("module", sorted(MODULES))
def test_modules_are_of_one_concern(module: str) -> None:
    lines = len(MODULES[module].read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_LINES, f"{module}: {lines} lines"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_function_level_imports_only_where_start_up_needs_them(module: str) -> None:
    """Imports inside functions hide edges; the CLI and the package's lazy public API may
    defer their imports so that small commands start fast."""
    if _package(module) in ("cli", "") or module == "uavcine.__main__":
        return
    hidden = [i for i, _, top in _imports(MODULES[module]) if not top]
    assert hidden == [], f"{module} imports {hidden} inside functions"


def test_the_monitor_imports_no_track_reader_nor_scipy() -> None:
    """The on-board path: FeasibilityMonitor needs the model, the estimator's formulas and the
    parameter table, not the track readers (gpxpy, the FIT SDK, pymap3d) or scipy."""
    import subprocess
    import sys

    code = (
        "import sys, uavcine.onboard.monitor; "
        "print(','.join(m for m in ('scipy', 'gpxpy', 'garmin_fit_sdk', 'pymap3d', 'pynmea2') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


_NO_SCIPY = '''
import sys

class NoScipy:
    """Refuses scipy, as on a drone's computer without it."""

    def find_spec(self, name, path=None, target=None):
        if name == "scipy" or name.startswith("scipy."):
            raise ImportError(f"scipy is blocked: {name}")
        return None

sys.meta_path.insert(0, NoScipy())
import uavcine.onboard
from uavcine.model.camera import ZENMUSE_Z30
from uavcine.model.motions import Orbit
from uavcine.model.shots import ShotType
from uavcine.onboard.decision import Decision
from uavcine.onboard.governor import ONLINE_POLICIES, ShotGovernor
from uavcine.onboard.mavlink import zoom_commands
from uavcine.onboard.monitor import FeasibilityMonitor

motion = Orbit(distance=20.0, altitude=8.0, angular_speed=0.3)
monitor = FeasibilityMonitor(ZENMUSE_Z30, ShotType.CU, motion)
governors = [ShotGovernor(ZENMUSE_Z30, ShotType.CU, motion, policy=p) for p in ONLINE_POLICIES]
for k in range(60):
    t = k / 30
    subject = (6.0 * t, 0.1 * (k % 3), 0.0)
    drone = (subject[0], subject[1] - 20.0, 8.0)
    d = monitor.update(t, drone, subject)
    shots = [g.update(t, drone, subject, sigma=0.1) for g in governors]
assert isinstance(d, Decision) and 0.0 <= d.p_fail <= 1.0, d
assert all(s.focal_length > 0.0 for s in shots), shots
print(len(ONLINE_POLICIES), d.reason, sorted(m for m in sys.modules if m.startswith("scipy")))
'''


def test_the_onboard_package_works_without_scipy() -> None:
    """On board, scipy may not be installed: the monitor, every on-line policy of the governor
    and the MAVLink glue import and run with scipy refused by an import hook."""
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-c", _NO_SCIPY], capture_output=True, text=True, check=False
    )
    assert out.returncode == 0, out.stderr[-2000:]
    n, _, loaded = out.stdout.split(maxsplit=2)
    assert int(n) >= 3 and loaded.strip() == "[]", out.stdout


#: Argument and field names with one meaning across the package: what their annotation must not
#: mention. ``policy`` is a shot governor's policy (the radius model is ``radius_model``),
#: ``radius`` a length (R_t [m], a disk's radius), never the radius model; ``radius_model`` is
#: one. (``r_max`` still means both the radius model and R_max in pixels: the public
#: SimulationConfig.r_max and FeasibilityMonitor(r_max=) beside the model's Eq (1) functions.)
ONE_MEANING = {"policy": "RMaxPolicy", "radius": "RMaxPolicy", "tracker": "tuple"}


def _annotated_names(tree: ast.AST) -> list[tuple[str, str, int]]:
    out = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            for arg in [*a.posonlyargs, *a.args, *a.kwonlyargs]:
                if arg.annotation is not None:
                    out.append((arg.arg, ast.unparse(arg.annotation), node.lineno))
            is_property = any(
                isinstance(d, ast.Name) and d.id == "property" for d in node.decorator_list
            )
            if is_property and node.returns is not None:
                out.append((node.name, ast.unparse(node.returns), node.lineno))
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            out.append((node.target.id, ast.unparse(node.annotation), node.lineno))
    return out


def test_one_meaning_per_argument_name() -> None:
    bad = []
    for module, path in MODULES.items():
        for name, annotation, line in _annotated_names(ast.parse(path.read_text("utf-8"))):
            if name in ONE_MEANING and ONE_MEANING[name] in annotation:
                bad.append(f"{module}:{line}: {name}: {annotation}")
            if name == "radius_model" and "RMaxPolicy" not in annotation:
                bad.append(f"{module}:{line}: radius_model: {annotation}")
    assert bad == []

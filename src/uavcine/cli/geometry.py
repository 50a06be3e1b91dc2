"""The geometry commands ``fmax``, ``shot`` and ``focal``: one formula each, nothing simulated.

They must start fast (``uavcine shot`` in well under 0.3 s), so this module imports only the
model (already loaded by ``import uavcine``) and typer; :func:`register` adds them to the main
app, which makes their options convert without pydantic
(:func:`uavcine.cli.common.plain_options`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, TypeVar

import numpy as np
import typer

from uavcine.cli.common import JSON_HELP, emit, fail
from uavcine.model.camera import DEFAULT_FPS
from uavcine.model.constraints import max_focal_length
from uavcine.model.motions import MotionType, closed_form_fmax
from uavcine.model.shots import ShotType, focal_length_for_coverage, shot_type_for_coverage

__all__ = ["COMMANDS", "check_coverage", "expand_pixel_size", "fmax", "focal", "register", "shot"]

T = TypeVar("T")


def check_coverage(coverage: float) -> float:
    """A coverage is a fraction of the frame: (0, 1]; the library refuses <= 0 and non-finite
    values in its own words, this refuses what it would read as a close-up."""
    if coverage > 1:
        fail(f"--coverage must be in (0, 1]: {coverage}")
    return coverage


def _finite(what: str, compute: Callable[[], T]) -> T:
    """``compute()``, refusing inputs that overflow (an ``Infinity`` is no answer, nor JSON)."""
    try:
        with np.errstate(over="raise", invalid="raise"):
            return compute()
    except FloatingPointError:
        fail(f"{what} overflows for these inputs: give values of a realistic size")


def fmax(
    position: Annotated[
        tuple[float, float, float],
        typer.Option(metavar="X Y Z", help="UAV position X Y Z in TCS [m]."),
    ],
    deviation: Annotated[
        tuple[float, float, float],
        typer.Option(metavar="Q1 Q2 Q3", help="Velocity deviation Q1 Q2 Q3 in TCS [m/s]."),
    ],
    r_max: Annotated[
        float, typer.Option("--r-max", metavar="PX", help="Search radius R_max [px].")
    ],
    pixel_size: Annotated[
        list[float],
        typer.Option(metavar="SX [SY]", help="Pixel size SX [SY] [m] (square if SY is left out)."),
    ],
    motion: Annotated[
        str, typer.Option(metavar="NAME", help="general, lts, vts, flyover, flyby, chase, orbit.")
    ] = ("general"),
    fps: Annotated[float, typer.Option(metavar="HZ", help="Frame rate F [Hz].")] = DEFAULT_FPS,
    json_to: Annotated[str | None, typer.Option("--json", metavar="PATH", help=JSON_HELP)] = None,
) -> None:
    """Maximum focal length (Eq 1, or a motion type's closed form) for one geometry."""
    if len(pixel_size) not in (1, 2):
        fail(f"--pixel-size takes one or two values: got {len(pixel_size)}")
    px = pixel_size[0] if len(pixel_size) == 1 else tuple(pixel_size)
    kw = {"fps": fps, "r_max": r_max, "pixel_size": px}
    if motion.lower() == "general":
        value = _finite("f_max", lambda: float(max_focal_length(position, deviation, **kw)))  # type: ignore[arg-type]
    else:
        kind = MotionType.parse(motion)
        value = _finite(
            "f_max",
            lambda: float(closed_form_fmax(kind, position, deviation, **kw)),  # type: ignore[arg-type]
        )
    payload: dict[str, object] = {"f_max_m": value, "motion": motion.lower()}
    if np.isinf(value):  # no finite limit: JSON has no infinity, so null with the reason
        payload |= {"f_max_m": None, "note": "unbounded: the target does not move in the image"}
        text = "f_max = inf (the target does not move in the image)"
    else:
        text = f"f_max = {value * 1e3:.4f} mm"
    emit(payload, json_to, text)


def shot(
    coverage: Annotated[
        float, typer.Option(metavar="C", help="Target video-frame coverage c_s, in (0, 1].")
    ],
    json_to: Annotated[str | None, typer.Option("--json", metavar="PATH", help=JSON_HELP)] = None,
) -> None:
    """The shot type of a coverage (ELS < 5 %, VLS, LS, MS, MCU, CU >= 75 %)."""
    st = shot_type_for_coverage(check_coverage(coverage))
    emit({"shot": st.value, "coverage": coverage}, json_to, st.value)


def focal(
    distance: Annotated[float, typer.Option(metavar="M", help="Camera-to-target distance z [m].")],
    target_radius: Annotated[
        float, typer.Option(metavar="M", help="Target sphere radius R_t [m].")
    ],
    shot_name: Annotated[
        str | None, typer.Option("--shot", metavar="NAME", help="Shot type: ELS ... CU.")
    ] = None,
    coverage: Annotated[
        float | None, typer.Option(metavar="C", help="Coverage c_s, in (0, 1].")
    ] = None,
    exact: Annotated[bool, typer.Option(help="Exact sphere silhouette instead of Eq 14.")] = False,
    json_to: Annotated[str | None, typer.Option("--json", metavar="PATH", help=JSON_HELP)] = None,
) -> None:
    """Focal length f_s for a shot type or coverage at a distance (Eq 14, Zenmuse Z30 camera)."""
    if (shot_name is None) == (coverage is None):
        fail("give exactly one of --shot and --coverage")
    if coverage is not None:
        c = check_coverage(coverage)
    else:
        assert shot_name is not None
        c = ShotType.parse(shot_name).coverage
    f = _finite(
        "f_s", lambda: float(focal_length_for_coverage(c, distance, target_radius, exact=exact))
    )
    emit({"focal_m": f, "coverage": c, "exact": exact}, json_to, f"f_s = {f * 1e3:.4f} mm")


def expand_pixel_size(args: list[str]) -> list[str]:
    """Let ``--pixel-size SX SY`` stand for ``--pixel-size SX --pixel-size SY``: typer options take
    a fixed number of values, the documented form takes one or two."""
    out = list(args)
    for i in range(len(out) - 2, 0, -1):
        if out[i - 1] == "--pixel-size" and _is_number(out[i]) and _is_number(out[i + 1]):
            out.insert(i + 1, "--pixel-size")
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


#: The commands of this module.
COMMANDS = ("fmax", "shot", "focal")


def register(app: typer.Typer) -> None:
    """Add ``fmax``, ``shot`` and ``focal`` to a typer app."""
    app.command()(fmax)
    app.command()(shot)
    app.command()(focal)

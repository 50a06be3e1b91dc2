"""The geometry commands ``fmax``, ``shot`` and ``focal``: one formula each, nothing simulated.

They must start fast (``uavcine shot`` in well under 0.3 s), so this module imports only the
model (already loaded by ``import uavcine``) and typer; :func:`register` adds them to the main
app, which makes their options convert without pydantic
(:func:`uavcine.cli.common.plain_options`). For the same reason their bounds are the model's
named constants (``MAX_DISTANCE_M`` ...; the parameter table uses the same ones), checked with
:func:`uavcine.util.validation.in_range`, not the table's pydantic checks. What is physically
impossible (a camera inside the subject) the model's functions refuse; their messages name
their arguments (``'q'``), which :func:`_library` turns into the options (``--deviation``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Annotated, TypeVar

import numpy as np
import typer

from uavcine.cli.common import JSON_HELP, emit, fail
from uavcine.model.camera import DEFAULT_FPS, MAX_FPS
from uavcine.model.constraints import (
    MAX_DEVIATION_M_S,
    MAX_PIXEL_SIZE_M,
    MAX_R_MAX_PX,
    max_focal_length,
)
from uavcine.model.motions import MotionType, closed_form_fmax
from uavcine.model.shots import (
    MAX_COVERAGE,
    MAX_DISTANCE_M,
    MAX_TARGET_RADIUS_M,
    ShotType,
    focal_length_for_coverage,
    shot_type_for_coverage,
)
from uavcine.util.validation import in_range

__all__ = ["COMMANDS", "check_coverage", "expand_pixel_size", "fmax", "focal", "register", "shot"]

T = TypeVar("T")


def check_coverage(coverage: float) -> float:
    """A coverage is a fraction of the frame: (0, 1] (above 1 the library would read a
    close-up); a one-line error naming ``--coverage`` otherwise."""
    return _option("--coverage", coverage, 0.0, MAX_COVERAGE, lo_open=True)


def _option(flag: str, value: float, lo: float, hi: float, *, lo_open: bool = False) -> float:
    """``value`` of option ``flag`` checked against the model's bounds (exit 2 otherwise)."""
    try:
        return in_range(value, flag, lo, hi, lo_open=lo_open)
    except ValueError as exc:
        fail(str(exc))


def _library(compute: Callable[[], T], flags: Mapping[str, str], overflow: str) -> T:
    """``compute()``, its ``ValueError`` naming the options instead of the model's argument
    names (``flags``: ``{"q": "--deviation"}``), and an overflow refused with ``overflow``
    (an ``Infinity`` is no answer, nor JSON)."""
    try:
        with np.errstate(over="raise", invalid="raise"):
            return compute()
    except FloatingPointError:
        fail(overflow)
    except ValueError as exc:
        message = str(exc)
        for name, flag in flags.items():
            message = message.replace(f"'{name}'", flag)
        fail(message)


def _parsed(flag: str, parse: Callable[[str], T], text: str) -> T:
    """``parse(text)``, its ``ValueError`` prefixed with the option."""
    try:
        return parse(text)
    except ValueError as exc:
        fail(f"{flag}: {exc}")


#: The model's argument names of the geometry commands' options.
_FMAX_FLAGS = {
    "x": "--position",
    "q": "--deviation",
    "fps": "--fps",
    "r_max": "--r-max",
    "pixel_size": "--pixel-size",
}
_FOCAL_FLAGS = {
    "coverage": "--coverage",
    "distance": "--distance",
    "target_radius": "--target-radius",
}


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
    for v in position:
        _option("--position", v, -MAX_DISTANCE_M, MAX_DISTANCE_M)
    for v in deviation:
        _option("--deviation", v, -MAX_DEVIATION_M_S, MAX_DEVIATION_M_S)
    _option("--r-max", r_max, 0.0, MAX_R_MAX_PX, lo_open=True)
    for v in pixel_size:
        _option("--pixel-size", v, 0.0, MAX_PIXEL_SIZE_M, lo_open=True)
    _option("--fps", fps, 0.0, MAX_FPS, lo_open=True)
    px = pixel_size[0] if len(pixel_size) == 1 else tuple(pixel_size)
    kw = {"fps": fps, "r_max": r_max, "pixel_size": px}
    # Within the bounds only a tiny deviation or pixel size makes Eq (1) overflow.
    overflow = "--deviation, --pixel-size: too close to 0: f_max overflows"
    if motion.lower() == "general":
        value = _library(
            lambda: float(max_focal_length(position, deviation, **kw)),  # type: ignore[arg-type]
            _FMAX_FLAGS,
            overflow,
        )
    else:
        kind = _parsed("--motion", MotionType.parse, motion)
        value = _library(
            lambda: float(closed_form_fmax(kind, position, deviation, **kw)),  # type: ignore[arg-type]
            _FMAX_FLAGS,
            overflow,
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
        c = _parsed("--shot", ShotType.parse, shot_name).coverage
    _option("--distance", distance, 0.0, MAX_DISTANCE_M, lo_open=True)
    _option("--target-radius", target_radius, 0.0, MAX_TARGET_RADIUS_M, lo_open=True)
    f = _library(
        lambda: float(focal_length_for_coverage(c, distance, target_radius, exact=exact)),
        _FOCAL_FLAGS,
        "--target-radius: too close to 0: f_s overflows",  # the rest is bounded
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

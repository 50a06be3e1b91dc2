"""The geometry commands ``fmax``, ``shot`` and ``focal``: one formula each, nothing simulated.

They must start fast (``uavcine shot`` in well under 0.3 s), so this module imports only the
model (already loaded by ``import uavcine``) and typer; :func:`register` adds them to the main
app, which makes their options convert without pydantic
(:func:`uavcine.cli.common.plain_options`).
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
import typer

from uavcine.cli.common import emit, fail
from uavcine.model.camera import DEFAULT_FPS
from uavcine.model.constraints import max_focal_length
from uavcine.model.motions import MotionType, closed_form_fmax
from uavcine.model.shots import ShotType, focal_length_for_coverage, shot_type_for_coverage

__all__ = ["COMMANDS", "expand_pixel_size", "fmax", "focal", "register", "shot"]


def fmax(
    position: Annotated[
        tuple[float, float, float], typer.Option(help="UAV position X Y Z in TCS [m].")
    ],
    deviation: Annotated[
        tuple[float, float, float], typer.Option(help="Velocity deviation Q1 Q2 Q3 in TCS [m/s].")
    ],
    r_max: Annotated[float, typer.Option("--r-max", help="Search radius R_max [px].")],
    pixel_size: Annotated[
        list[float], typer.Option(help="Pixel size SX [SY] [m]; give it twice for SY.")
    ],
    motion: Annotated[
        str, typer.Option(help="general, lts, vts, flyover, flyby, chase, orbit.")
    ] = ("general"),
    fps: Annotated[float, typer.Option(help="Frame rate F [Hz].")] = DEFAULT_FPS,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON object.")] = False,
) -> None:
    """Maximum focal length (Eq 1, or a motion type's closed form) for one geometry."""
    if len(pixel_size) not in (1, 2):
        fail(f"--pixel-size takes one or two values: got {len(pixel_size)}")
    px = pixel_size[0] if len(pixel_size) == 1 else tuple(pixel_size)
    kw = {"fps": fps, "r_max": r_max, "pixel_size": px}
    if motion.lower() == "general":
        f = max_focal_length(position, deviation, **kw)  # type: ignore[arg-type]
    else:
        f = closed_form_fmax(MotionType.parse(motion), position, deviation, **kw)  # type: ignore[arg-type]
    value = float(f)
    text = (
        "f_max = inf (the target does not move in the image)"
        if np.isinf(value)
        else (f"f_max = {value * 1e3:.4f} mm")
    )
    emit(
        {"f_max_m": value if np.isfinite(value) else None, "motion": motion.lower()}, as_json, text
    )


def shot(
    coverage: Annotated[float, typer.Option(help="Target video-frame coverage c_s, 0-1.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON object.")] = False,
) -> None:
    """The shot type of a coverage (ELS < 5 %, VLS, LS, MS, MCU, CU >= 75 %)."""
    st = shot_type_for_coverage(coverage)
    emit({"shot": st.value, "coverage": coverage}, as_json, st.value)


def focal(
    distance: Annotated[float, typer.Option(help="Camera-to-target distance z [m].")],
    target_radius: Annotated[float, typer.Option(help="Target sphere radius R_t [m].")],
    shot_name: Annotated[str | None, typer.Option("--shot", help="Shot type name.")] = None,
    coverage: Annotated[float | None, typer.Option(help="Coverage c_s, 0-1.")] = None,
    exact: Annotated[bool, typer.Option(help="Exact sphere silhouette instead of Eq 14.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON object.")] = False,
) -> None:
    """Focal length f_s for a shot type or coverage at a distance (Eq 14, Zenmuse Z30 camera)."""
    if (shot_name is None) == (coverage is None):
        fail("give exactly one of --shot and --coverage")
    c = ShotType.parse(shot_name).coverage if shot_name is not None else coverage
    f = float(focal_length_for_coverage(c, distance, target_radius, exact=exact))  # type: ignore[arg-type]
    emit({"focal_m": f, "coverage": c, "exact": exact}, as_json, f"f_s = {f * 1e3:.4f} mm")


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

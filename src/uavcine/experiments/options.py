"""Which combinations of the evaluation's options work, in one place.

Every option of ``uavcine evaluate`` is checked on its own by the schema
(:data:`uavcine.loop.params.PARAMS`, :func:`uavcine.loop.params.check_name`); what is left are the
combinations that cannot work, refused here with one line that names both options and says why.
Every other combination of rule x tracker x q estimator x ground truth x governor x dynamics
runs (``tests/test_option_combinations.py`` runs each).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from uavcine.loop.dynamics import TELEPORT
from uavcine.loop.params import GROUND_TRUTHS, NAMES, PARAMS, check_name

__all__ = [
    "EVALUATION_GROUND_TRUTHS",
    "MIN_CLIP_FRAMES",
    "check_aim_options",
    "check_evaluation_options",
]

#: ``--ground-truth``: project the true position, the measured one, or run an OpenCV tracker.
EVALUATION_GROUND_TRUTHS: tuple[str, ...] = (*GROUND_TRUTHS, "tracker")

#: Frames a clip needs: the estimator's three previous fixes and one judged frame.
MIN_CLIP_FRAMES = 4


#: The rule validation's UAV (``validate-rules --dynamics``): at every setpoint at once, as in
#: issue 10's measurement, unless asked to fly (``aim: visual`` needs a flying one).
VALIDATION_DYNAMICS = TELEPORT.name


def check_evaluation_options(values: Mapping[str, Any], *, ground_truth: str) -> None:
    """Refuse the combinations of the evaluation's options that cannot work.

    Parameters
    ----------
    values : mapping
        The resolved protocol parameters (:func:`uavcine.loop.protocol_presets.resolve_protocol`).
    ground_truth : str
        One of :data:`EVALUATION_GROUND_TRUTHS`.

    Raises
    ------
    ValueError
        One line naming both options and why, e.g. ``--ground-truth tracker: needs --tracker
        NAME ...``.
    """
    if ground_truth not in EVALUATION_GROUND_TRUTHS:
        raise ValueError(
            f"--ground-truth: unknown {ground_truth!r} (expected one of: "
            f"{', '.join(EVALUATION_GROUND_TRUTHS)})"
        )
    if ground_truth == "tracker":
        tracker = values["tracker"]
        try:
            check_name("opencv_tracker", tracker, where=PARAMS["tracker"].flag)
        except ValueError:
            names = NAMES["opencv_tracker"]
            raise ValueError(
                f"--ground-truth tracker needs {PARAMS['tracker'].flag} NAME "
                f"({', '.join(names[:-1])} or {names[-1]}), the OpenCV tracker that runs: "
                f"{tracker!r} is not one"
            ) from None
    check_aim_options(values)
    duration, fps = values["duration_s"], values["fps"]
    if duration * fps < MIN_CLIP_FRAMES:
        raise ValueError(
            f"{PARAMS['duration_s'].flag} x {PARAMS['fps'].flag} must give at least "
            f"{MIN_CLIP_FRAMES} frames per clip: {duration} s x {fps} Hz"
        )


def check_aim_options(
    values: Mapping[str, Any], *, scene: str = "sphere", tracker_truth: bool = False
) -> None:
    """Refuse what ``--aim visual`` cannot run with (one line naming both options):

    * a teleporting UAV (``--dynamics teleport``): its camera jumps by the receiver's noise every
      frame (~0.35 m at sigma 0.25 m), which no servoed gimbal re-aims within a frame, so the
      loop would measure the teleport, not the servo;
    * the 3D scene under the tracker ground truth (``scene``, ``tracker_truth``): its motion blur
      needs the next frame's camera, which the tracker's box decides only after this frame.
    """
    if values.get("aim") != "visual":
        return
    aim, dyn = PARAMS["aim"].flag, PARAMS["dynamics"].flag
    if values.get("dynamics") == "teleport":
        raise ValueError(
            f"{aim} visual needs a flying UAV ({dyn} m210-z30), not {dyn} teleport: a teleporting "
            "camera jumps by the receiver's noise every frame, faster than any gimbal re-aims"
        )
    if tracker_truth and scene != "sphere":
        raise ValueError(
            f"{aim} visual with --scene {scene}: the tracker's box steers the next camera, which "
            "the 3D scene's motion blur needs before it is known (use --scene sphere)"
        )

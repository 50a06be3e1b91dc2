"""The receivers' errors in a replay (issue 18, item 7): P(failure), the distance's interval and
how sure the verdicts are. Checked against Monte Carlo draws of the receivers' own error model
and on a synthetic replay (a subject walking away from a hovering drone)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from test_replay_why import MAVIC, _walk_away
from uavcine.cli.app import main
from uavcine.postflight.replay import ReplayOptions, judge_stretch
from uavcine.postflight.replay_uncertainty import Z95, distance_halfwidth, receivers
from uavcine.sources.sensors import PHONE, PX4_FIT, RECEIVERS


@pytest.mark.parametrize("name", ["px4-fit", "phone", "datasheet"])
def test_frame_step_variance_matches_the_model_s_draws(name: str) -> None:
    gnss = RECEIVERS[name]
    t = np.arange(200_000) / 30.0
    e = gnss.sample(t, np.random.default_rng(3))
    measured = np.var(np.diff(e, axis=0), axis=0)
    np.testing.assert_allclose(gnss.frame_step_variance(30.0), measured, rtol=0.1)
    np.testing.assert_allclose(gnss.total_sigma(), np.std(e, axis=0), rtol=0.25)


def test_the_relative_error_sums_both_receivers() -> None:
    rx = receivers("px4-fit", "phone", 30.0)
    np.testing.assert_allclose(rx.sigma, np.hypot(PX4_FIT.total_sigma(), PHONE.total_sigma()))
    np.testing.assert_allclose(
        rx.step_variance, PX4_FIT.frame_step_variance(30.0) + PHONE.frame_step_variance(30.0)
    )
    with pytest.raises(ValueError, match="'drone_receiver' must be one of"):
        receivers("gps", "phone", 30.0)


def test_the_distance_interval_covers_95_percent() -> None:
    rng = np.random.default_rng(5)
    x = np.array([[30.0, 5.0, 12.0], [0.0, 40.0, 3.0], [20.0, -20.0, 25.0]])
    sigma = np.array([2.0, 2.0, 4.0])
    half = distance_halfwidth(x, sigma)
    e = rng.standard_normal((100_000, 1, 3)) * sigma
    d = np.linalg.norm(x + e, axis=-1)
    inside = np.abs(d - np.linalg.norm(x, axis=-1)) <= half
    np.testing.assert_allclose(inside.mean(axis=0), 0.95, atol=0.01)
    assert abs(Z95 - 1.96) < 1e-3


def test_receivers_widen_p_fail_and_mark_the_unsure_verdicts() -> None:
    exact = _walk_away(MAVIC)
    t = np.arange(900) / 30.0
    p_s = np.column_stack([0 * t, 5.0 + 3.0 * t, 0 * t])
    p_d = np.zeros_like(p_s) + np.array([0.0, 0.0, 6.0])
    opt = ReplayOptions(camera=MAVIC, drone_receiver="px4-fit", subject_receiver="phone")
    cols = judge_stretch(p_d, p_s, np.full(len(t), np.nan), opt)
    assert (exact["distance_pm95_m"] == 0).all()
    assert all(exact[f"sure_{s}"].all() for s in ("ELS", "MS", "CU"))
    assert (cols["p_fail_CU"] >= exact["p_fail_CU"] - 1e-12).all()
    assert cols["p_fail_CU"].mean() > exact["p_fail_CU"].mean()
    half = cols["distance_pm95_m"]
    assert (half > 1.0).all()
    # Independent: the distances where this lens starts or stops reaching each type's f_s
    # (a fine grid); a verdict is unsure iff one lies inside the frame's distance interval (the
    # tracker holds every type here: held_<type> throughout).
    from uavcine.model.shots import SHOT_TYPES, focal_length_for_coverage

    d = np.hypot(cols["x1_m"], np.hypot(cols["x2_m"], cols["x3_m"]))
    grid = np.linspace(1.01, 200.0, 400_001)
    exact_f = opt.simulation_config().exact_focal
    unsure_somewhere = 0
    for shot in SHOT_TYPES:
        assert cols[f"held_{shot.value}"].all()
        f = focal_length_for_coverage(shot.coverage, grid, 1.0, camera=MAVIC, exact=exact_f)
        reach = (f >= MAVIC.focal_min) & (f <= MAVIC.focal_max)
        edges = grid[1:][reach[1:] != reach[:-1]]
        lo, hi = np.maximum(d - half, 1.01), d + half
        expected = ((edges[None, :] >= lo[:, None]) & (edges[None, :] <= hi[:, None])).any(axis=1)
        agree = expected == ~cols[f"sure_{shot.value}"]
        assert agree.mean() > 0.998, shot
        unsure_somewhere += int(expected.any())
    assert unsure_somewhere >= 3


def test_cli_receivers_in_the_summary_and_bad_names(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from test_replay_altitude import follow_me_ulog

    path = tmp_path / "follow.ulg"
    follow_me_ulog(path)
    out = tmp_path / "out"
    args = ["replay", str(path), "--out", str(out), "--no-report", "--json", "-"]
    main([*args, "--drone-receiver", "px4-fit", "--subject-receiver", "phone"])
    s = json.loads(capsys.readouterr().out)
    u = s["uncertainty"]
    assert (u["drone_receiver"], u["subject_receiver"]) == ("px4-fit", "phone")
    assert 0.0 < u["sure_fraction"] <= 1.0 and u["distance_pm95_median_m"] > 1.0
    assert "is known to +-" in u["statement"]
    main(args)
    assert "taken as exact" in json.loads(capsys.readouterr().out)["uncertainty"]["note"]
    for bad in (
        ["--drone-receiver", "gps", "--subject-receiver", "phone"],
        ["--drone-receiver", "phone"],
    ):
        with pytest.raises(SystemExit) as exc:
            main([*args, *bad])
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert "receiver" in err and "Traceback" not in err

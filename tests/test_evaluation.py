"""The evaluation protocol and `uavcine evaluate`: determinism, tables, bad input."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from uavcine.experiments.evaluation import EvaluationConfig, run_evaluation
from uavcine.model.motions import MotionType
from uavcine.sources.tracks import data_path

BOLT = data_path("elemnt-bolt-no-application-id-inside-developer-data-id.fit")


def _small(**kw: object) -> EvaluationConfig:
    base: dict[str, object] = {
        "tracks": (BOLT,),
        "synthetic": 2,
        "duration_s": 10.0,
        "clips_per_track": 3,
        "motions": (MotionType.CHASE, MotionType.ORBIT),
        "sigma_sweep": (0.1, 0.5),
    }
    base.update(kw)
    return EvaluationConfig(**base)  # type: ignore[arg-type]


def test_same_seed_same_json_and_a_different_seed_differs() -> None:
    a = json.dumps(run_evaluation(_small()).to_json(), sort_keys=True)
    b = json.dumps(run_evaluation(_small()).to_json(), sort_keys=True)
    c = json.dumps(run_evaluation(_small(seed=1)).to_json(), sort_keys=True)
    assert a == b
    assert a != c


def test_json_has_the_documented_keys_and_consistent_counts() -> None:
    result = run_evaluation(_small())
    doc = result.to_json()
    for key in ("positive_class", "params", "by_shot", "by_motion", "by_shot_motion", "mean"):
        assert key in doc
    assert doc["positive_class"] == "infeasible"
    assert set(doc["by_shot"]) == {"LS", "MCU", "CU"}
    assert set(doc["by_motion"]) == {"chase", "orbit"}
    cell = doc["by_shot_motion"]["CU/orbit"]
    assert set(cell) == {"precision", "recall", "f1", "tp", "fp", "tn", "fn"}
    assert cell["tp"] + cell["fp"] + cell["tn"] + cell["fn"] == result.frames
    # The by-shot row sums its cells' counts.
    cu = doc["by_shot"]["CU"]
    assert cu["tp"] == sum(doc["by_shot_motion"][f"CU/{m}"]["tp"] for m in ("chase", "orbit"))
    # More noise, more failures: the sweep's failure rate grows with sigma.
    sweep = doc["sigma_sweep"]
    assert sweep["0.5"]["failure_rate"]["CU"] > sweep["0.1"]["failure_rate"]["CU"]


def test_a_clips_noise_does_not_depend_on_the_other_clips() -> None:
    """Per-clip seeds: removing the track leaves the synthetic clips' noise draws unchanged,
    and two clips never share draws."""
    with_track, alone = _small(), _small(tracks=())
    clips_a, clips_b = with_track.clips(), alone.clips()
    za, ua, _ = with_track.noise(clips_a)
    zb, ub, _ = alone.noise(clips_b)
    offset = len(clips_a) - len(clips_b)
    assert [c.name for c in clips_a[offset:]] == [c.name for c in clips_b]
    np.testing.assert_array_equal(za[offset:], zb)
    np.testing.assert_array_equal(ua[offset:], ub)
    assert not np.allclose(zb[0], zb[1])
    assert not np.allclose(zb[0], ub[0])


@pytest.mark.parametrize(("duration", "frames"), [(10.0, 301), (10.02, 301), (9.99, 300)])
def test_clips_are_cut_to_the_duration(duration: float, frames: int) -> None:
    """Track and synthetic clips share one frame count, floor(d F) + 1, for any duration."""
    clips = _small(duration_s=duration).clips()
    assert {c.position.shape for c in clips} == {(frames, 3)}
    assert sum(c.name.startswith("synthetic") for c in clips) == 2


@dataclass(frozen=True)
class _Run:
    returncode: int
    stdout: str
    stderr: str


Cli = Callable[..., _Run]


@pytest.fixture
def cli(capsys: pytest.CaptureFixture[str]) -> Iterator[Cli]:
    """``uavcine ARGS`` run in this process (``cwd=``: in that folder): code, stdout, stderr."""
    from uavcine.cli.app import main

    home = Path.cwd()

    def run(*args: str, cwd: Path | None = None) -> _Run:
        capsys.readouterr()
        if cwd is not None:
            os.chdir(cwd)
        try:
            main(list(args))
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        finally:
            os.chdir(home)
        out, err = capsys.readouterr()
        return _Run(code, out, err)

    yield run
    os.chdir(home)


def test_cli_writes_json_and_the_same_seed_gives_the_same_bytes(tmp_path: Path, cli: Cli) -> None:
    args = [
        "evaluate",
        "--track",
        str(BOLT),
        "--synthetic",
        "1",
        "--duration",
        "10",
        "--motion",
        "chase",
        "--shot",
        "CU",
        "--no-sweep",
    ]
    r1 = cli(*args, "--json", str(tmp_path / "a.json"))
    r2 = cli(*args, "--json", str(tmp_path / "b.json"))
    assert r1.returncode == 0, r1.stderr
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    doc = json.loads((tmp_path / "a.json").read_text())
    assert doc["params"]["motions"] == ["chase"]
    assert "CU" in r1.stdout and "F-measure" in r1.stdout
    assert r2.returncode == 0


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--motion", "orbitt"], "unknown motion type 'orbitt'"),
        (["--shot", "XCU"], "unknown shot type 'XCU'"),
        (["--noise", "-0.1"], "--noise"),
        (["--q-estimator", "psychic"], "--q-estimator"),
        (["--track", "missing.fit"], "missing.fit"),
        (["--duration", "500"], "no segment is as long as one clip"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(
    tmp_path: Path, cli: Cli, args: list[str], needle: str
) -> None:
    out = tmp_path / "out.json"
    base = ["evaluate", "--synthetic", "0", "--track", str(BOLT), "--no-sweep"]
    r = cli(*base, *args, "--json", str(out), cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert lines[-1].startswith("uavcine: error:") and needle in lines[-1]
    assert "Traceback" not in r.stderr
    assert not out.exists()
    assert not list(tmp_path.glob("*.tmp"))


def test_cli_rejects_files_that_are_not_tracks(tmp_path: Path, cli: Cli) -> None:
    junk = tmp_path / "junk.fit"
    junk.write_bytes(np.random.default_rng(0).bytes(4000))
    r = cli("evaluate", "--track", str(junk), "--synthetic", "0", "--no-sweep")
    assert r.returncode == 2
    assert "junk.fit" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    # Every fix at (0, 0), what a receiver logs before its first fix: no usable fix at all.
    zeros = tmp_path / "z.csv"
    zeros.write_text("t,lat,lon,alt\n" + "".join(f"{i},0,0,100\n" for i in range(600)))
    r = cli("evaluate", "--track", str(zeros), "--synthetic", "0", "--no-sweep")
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr == (
        f"uavcine: error: {zeros}: no usable fix: all 600 rows are at lat 0, lon 0 (what a "
        "receiver logs before its first fix)\n"
    )


def test_cli_tracker_ground_truth_writes_agreement_and_a_video(tmp_path: Path, cli: Cli) -> None:
    gpx = Path(__file__).parent / "data" / "bolt-excerpt.gpx"
    out, gif = tmp_path / "t.json", tmp_path / "view.gif"
    r = cli(
        "evaluate",
        "--ground-truth",
        "tracker",
        "--tracker",
        "mosse",
        "--track",
        str(gpx),
        "--clips-per-track",
        "1",
        "--synthetic",
        "1",
        "--duration",
        "2",  # 61 frames per clip: the same files and keys, a third less tracking
        "--motion",
        "chase",
        "--shot",
        "CU",
        "--json",
        str(out),
        "--video",
        str(gif),
    )
    assert r.returncode == 0, r.stderr
    doc = json.loads(out.read_text())
    assert {"by_shot", "by_motion", "by_shot_motion", "mean", "agreement"} <= set(doc)
    assert doc["params"]["motions"] == ["chase"]
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")


def _smart_recording(tmp_path: Path) -> Path:
    """A 10-minute ride logged every 6 s (a Garmin in smart recording), straight at 6 m/s."""
    t = np.arange(0.0, 600.0, 6.0)
    lat = 45.0 + 6.0 * t / 111_195.0
    rows = "\n".join(f"{ti:g},{la:.8f},7.0" for ti, la in zip(t, lat, strict=True))
    path = tmp_path / "smart.csv"
    path.write_text("t,lat,lon\n" + rows + "\n")
    return path


def test_max_gap_keeps_a_smart_recording_track_whole(tmp_path: Path) -> None:
    """With the default 5 s gap limit every 6 s step splits the track (no 30 s clip); with
    max_gap_s = 10 the ride is one segment, cut into clips."""
    from uavcine.sources.tracks import TrackError

    path = _smart_recording(tmp_path)
    with pytest.raises(TrackError, match="no usable segment"):
        EvaluationConfig(tracks=(path,), synthetic=0).clips()
    clips = EvaluationConfig(tracks=(path,), synthetic=0, clips_per_track=0, max_gap_s=10).clips()
    assert len(clips) == 19  # floor(594 s / 30 s) windows of 901 frames
    assert EvaluationConfig(tracks=(path,), max_gap_s=10).params()["max_gap_s"] == 10.0


def test_cli_max_gap_is_checked(capsys: pytest.CaptureFixture[str]) -> None:
    from uavcine.cli.app import main

    with pytest.raises(SystemExit) as exit_info:
        main(["evaluate", "--max-gap", "0", "--synthetic", "1", "--no-sweep"])
    assert exit_info.value.code == 2
    assert "--max-gap: must be in (0, 86400]: 0.0" in capsys.readouterr().err

"""Issue 19, round two of hostile input files (items 1-4, 8, 13, 15-17, 22), through the real CLI.

Every refusal is checked the same way (:func:`refused`): exit code 2, one ``uavcine: error:``
line naming the file or field and what is wrong with it, no ``internal error`` or traceback,
and nothing written (the output folder does not exist afterwards). Fixtures are written into
``tmp_path`` by the tests.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import threading
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from clirun import run_cli
from uavcine.sources.readers import data_path, read_track

ROOT = Path(__file__).parent.parent
FLIGHT = ROOT / "src" / "uavcine" / "data" / "flightlogs" / "mavic_pro.SRT"
SUBJECT = ROOT / "examples" / "replay-subject.gpx"
BOLT = "elemnt-bolt-no-application-id-inside-developer-data-id.fit"


def refused(
    capture: pytest.CaptureFixture[str], *args: str, out: Path, names: tuple[str, ...]
) -> str:
    """Run the CLI; assert the refusal (module docstring); return the error line."""
    code, stdout, stderr = run_cli(capture, *args)
    text = stdout + stderr
    assert code == 2, text
    assert "internal error" not in text and "Traceback" not in text
    errors = [line for line in stderr.splitlines() if line.startswith("uavcine: error:")]
    assert len(errors) == 1, text
    # Nothing but warnings besides the one error line, and nothing on stdout.
    others = [line for line in stderr.splitlines() if line not in errors]
    assert all(line.startswith("uavcine: warning:") for line in others), text
    assert stdout == "", text
    for name in names:
        assert name in errors[0], errors[0]
    assert not out.exists(), f"{out} was written"
    return errors[0]


def replay_target(tmp_path: Path, target: Path, *extra: str) -> tuple[list[str], Path]:
    out = tmp_path / "out"
    args = ["replay", str(FLIGHT), "--target", str(target), "--camera", "mavic_pro"]
    return [*args, "--no-report", "--out", str(out), *extra], out


# --- item 1: --smoothing 1e308 -------------------------------------------------------------------


def test_item01_huge_smoothing_is_refused(tmp_path, capsys):
    args, out = replay_target(tmp_path, SUBJECT, "--smoothing", "1e308")
    line = refused(capsys, *args, out=out, names=("--smoothing", "1e+308"))
    assert line == "uavcine: error: --smoothing: must be in [0, 3600]: 1e+308"  # the option named


# --- item 2: shots shorter than two frames -------------------------------------------------------


def test_item02_a_one_frame_shot_is_judged_on_its_frame(tmp_path, capsys):
    plan = tmp_path / "short.yaml"
    plan.write_text(
        "target: {synthetic: {seed: 1, duration: 20}}\n"
        "estimator: {fps: 30}\n"
        "shots:\n"
        "  - {motion: chase, shot: LS, start: 1, duration: 5}\n"
        "  - {motion: chase, shot: LS, start: 7, duration: 1e-9}\n"
        "  - {motion: orbit, shot: MS, start: 8, duration: 0.04}\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(capsys, "check-plan", str(plan), "--out", str(out))
    text = stdout + stderr
    assert code in (0, 1), text  # 1: some frame infeasible; never 3
    assert "internal error" not in text
    shots = json.loads((out / "summary.json").read_text())["shots"]
    frames = [s["frames"] for s in shots]
    assert frames[1] == 1 and frames[2] in (1, 2), frames
    assert shots[1]["warmup_frames"] == 0 and 0 <= shots[1]["feasible_fraction"] <= 1


# --- item 3: a FIFO as a plan --------------------------------------------------------------------


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this platform")
def test_item03_a_fifo_plan_is_refused_without_opening_it(tmp_path, capsys):
    fifo = tmp_path / "p.yaml"
    os.mkfifo(fifo)
    # Should the reader open the FIFO after all, a writer comes after 30 s: the test then fails
    # on the plan's contents instead of hanging the suite.
    timer = threading.Timer(30.0, lambda: fifo.write_text("x: 1\n"))
    timer.daemon = True
    timer.start()
    try:
        out = tmp_path / "out"
        line = refused(
            capsys, "check-plan", str(fifo), "--out", str(out), out=out, names=(str(fifo),)
        )
    finally:
        timer.cancel()
    assert "not a regular file (a FIFO)" in line


# --- item 4: a sweep's track files are read at validation ----------------------------------------


def test_item04_sweep_track_not_a_track_is_refused_before_the_cluster(tmp_path, capsys):
    passwd = tmp_path / "passwd"
    passwd.write_text("root:x:0:0:root:/root:/bin/bash\n", encoding="utf-8")
    sweep = tmp_path / "s.yaml"
    sweep.write_text(
        f"name: s\nfixed: {{track: {passwd}, motion: chase}}\ngrid: {{shot: [LS]}}\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    args = ["sweep", str(sweep), "--out", str(out), "--workers", "1"]
    line = refused(capsys, *args, out=out, names=(str(sweep), "fixed.track", str(passwd)))
    assert "unknown track format" in line


def test_item04_sweep_track_with_a_bad_row_is_refused(tmp_path, capsys):
    track = tmp_path / "bad.csv"
    track.write_text("t,lat,lon\n0,45,7\n1,-999,7\n", encoding="utf-8")
    sweep = tmp_path / "s.yaml"
    sweep.write_text(
        "name: s\nfixed: {motion: chase}\ngrid: {track: [synthetic, bad.csv]}\n"
        "data: {synthetic: 1}\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    args = ["sweep", str(sweep), "--out", str(out), "--workers", "1"]
    line = refused(capsys, *args, out=out, names=("grid.track[1]", "bad.csv", "line 3", "'lat'"))
    assert "-999.0" in line


# --- item 8: out-of-range values in a track ------------------------------------------------------


def test_item08_gpx_points_at_lat_minus_999_are_refused(tmp_path, capsys):
    count = itertools.count()
    # The 3rd to 7th points at lat -999.
    text = re.sub(
        r'<trkpt lat="[^"]*"',
        lambda m: '<trkpt lat="-999"' if 2 <= next(count) <= 6 else m.group(0),
        SUBJECT.read_text(encoding="utf-8"),
    )
    gpx = tmp_path / "subject.gpx"
    gpx.write_text(text, encoding="utf-8")
    assert text.count('lat="-999"') == 5
    args, out = replay_target(tmp_path, gpx)
    line = refused(capsys, *args, out=out, names=("subject.gpx", "point 3", "'lat'", "-999.0"))
    assert "out of [-90, 90]" in line


def test_item08_csv_time_1e308_is_refused(tmp_path, capsys):
    rows = "".join(f"{t},-20.2533,{149.0251 + 1e-5 * t},16\n" for t in range(1, 60))
    csv = tmp_path / "subject.csv"
    csv.write_text("t,lat,lon,alt\n1e308,-20.2533,149.0251,16\n" + rows, encoding="utf-8")
    args, out = replay_target(tmp_path, csv)
    line = refused(capsys, *args, out=out, names=("subject.csv", "line 2", "'t'", "1e+308"))
    assert "must be a finite time" in line


# --- item 13: non-standard YAML tags -------------------------------------------------------------


@pytest.mark.parametrize(
    ("value", "tag"),
    [("!!binary aGVsbG8=", "!!binary"), ("!!set {a: null}", "!!set"), ("!mine 3", "!mine")],
)
def test_item13_non_standard_tags_are_refused(tmp_path, capsys, value, tag):
    plan = tmp_path / "plan.yaml"
    plan.write_text(
        f"description: {value}\ntarget: {{synthetic: {{seed: 1}}}}\n"
        "shots: [{motion: chase, shot: LS, start: 1, duration: 5}]\n",
        encoding="utf-8",
    )
    out = tmp_path / "out"
    line = refused(
        capsys, "check-plan", str(plan), "--out", str(out), out=out, names=("plan.yaml:1:",)
    )
    assert f"the tag {tag!r} is not allowed" in line


# --- item 15: a JSON plan with a byte-order mark -------------------------------------------------


def test_item15_json_plan_with_a_bom_reads_like_without(tmp_path, capsys):
    plain = (ROOT / "examples" / "plan-synthetic.json").read_bytes()
    results = []
    for name, data in (("plain.json", plain), ("bom.json", b"\xef\xbb\xbf" + plain)):
        path = tmp_path / name
        path.write_bytes(data)
        out = tmp_path / f"out-{name}"
        code, _, stderr = run_cli(capsys, "check-plan", str(path), "--out", str(out), "--no-report")
        assert code in (0, 1) and "invalid JSON" not in stderr, stderr
        results.append((out / "timeline.csv").read_bytes())
    assert results[0] == results[1]


def test_item15_json_plan_with_a_bom_and_an_error_names_the_field(tmp_path, capsys):
    path = tmp_path / "bom.json"
    path.write_bytes(b'\xef\xbb\xbf{"target": {"synthetic": {"seed": 1}}, "shots": []}')
    out = tmp_path / "out"
    refused(
        capsys, "check-plan", str(path), "--out", str(out), out=out, names=("bom.json", "shots")
    )


# --- item 16: degenerate tracks are the track's problem ------------------------------------------


def _csv(rows: list[tuple[float, float, float, float]]) -> str:
    return "t,lat,lon,alt\n" + "".join(f"{t!r},{a!r},{o!r},{h!r}\n" for t, a, o, h in rows)


_LAT, _LON = -20.2533, 149.0251
_T0 = 1501942311.0  # 2017-08-05 14:11:51 UTC, the flight's start


@pytest.mark.parametrize(
    ("name", "content", "expect"),
    [
        ("one-row.csv", _csv([(_T0, _LAT, _LON, 16.0)]), "only 1 fix"),
        (
            "same-time.csv",
            _csv([(_T0, _LAT, _LON + 1e-5 * k, 16.0) for k in range(6)]),
            "line 3: 't' must strictly increase",
        ),
        (
            "two-rows.csv",
            _csv([(_T0 + k, _LAT, _LON + 1e-5 * k, 16.0) for k in range(2)]),
            "only 2 fixes",
        ),
        (
            "high.csv",
            _csv([(_T0 + k, _LAT, _LON + 1e-5 * k, 1e308 if k == 3 else 16.0) for k in range(9)]),
            "line 5: 'alt' out of [-100000, 100000] m: 1e+308",
        ),
        ("corrupt.fit", None, "FIT data unreadable before any fix"),
        ("half.fit", None, "only 2 fixes"),
    ],
)
def test_item16_degenerate_track_names_the_track(tmp_path, capsys, recwarn, name, content, expect):
    path = tmp_path / name
    bolt = data_path(BOLT).read_bytes()
    if name == "corrupt.fit":  # a valid header, then noise
        noise = np.random.default_rng(0).integers(0, 256, len(bolt) - 14, dtype=np.uint8)
        path.write_bytes(bolt[:14] + noise.tobytes())
    elif name == "half.fit":  # cut after its second record
        path.write_bytes(bolt[:780])
    else:
        path.write_text(content, encoding="utf-8")
    args, out = replay_target(tmp_path, path)
    line = refused(capsys, *args, out=out, names=(name,))
    assert expect in line
    assert "never overlap" not in line and "'distance'" not in line
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]  # numpy's


# --- item 17: pymavlink's own prints -------------------------------------------------------------


def test_item17_pymavlink_prints_nothing(tmp_path, capfd):
    import struct

    # A DataFlash log: its FMT message, then a message of a type no FMT defines.
    fmt = struct.pack("<BB4s16s64s", 0x80, 89, b"FMT", b"BBnNZ", b"Type,Length,Name,Format,Columns")
    log = tmp_path / "bad.bin"
    log.write_bytes(b"\xa3\x95\x80" + fmt + b"\xa3\x95\x7c" + bytes(40))
    out = tmp_path / "out"
    args = ["replay", str(log), "--target", str(SUBJECT), "--no-report", "--out", str(out)]
    line = refused(capfd, *args, out=out, names=("bad.bin", "no drone position"))
    assert "unknown msg type" not in line


# --- item 22: a large CSV track in typed columns -------------------------------------------------


def test_item22_csv_track_is_read_in_typed_blocks(tmp_path):
    rows = 200_000
    k = np.arange(rows)
    table = np.column_stack([k / 10.0, 45 + 1e-5 * np.sin(k / 300), 7 + 1e-5 * k, 500 + 0 * k])
    path = tmp_path / "big.csv"
    with path.open("w") as fh:
        fh.write("t,lat,lon,alt\n")
        np.savetxt(fh, table, fmt=["%.1f", "%.8f", "%.8f", "%.2f"], delimiter=",")
    size = path.stat().st_size
    tracemalloc.start()
    try:
        (track,) = read_track(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert len(track) == rows and track.time_s[-1] == pytest.approx((rows - 1) / 10)
    np.testing.assert_allclose(track.lon_deg, table[:, 2], rtol=0, atol=1e-12)
    # A list of rows of strings took ~18x; the columns and one block of text stay within 3x.
    assert peak <= 3 * size, (peak, size)

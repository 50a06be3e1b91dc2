#!/bin/sh
# The replay demo (docs/replay.md): a real DJI Mavic Pro flight (its SRT telemetry, shipped in
# src/uavcine/data/flightlogs/) against a SYNTHETIC subject (examples/replay-subject.gpx, written by
# examples/make_replay_subject.py: the drone's own ground track 6 s ahead, 8 m to the east).
# Run from the repository root; exit code 0 (the SRT records no focal length to judge).
set -e
.venv/bin/uavcine replay src/uavcine/data/flightlogs/mavic_pro.SRT \
    --target examples/replay-subject.gpx --camera mavic_pro --out out/replay-demo "$@"

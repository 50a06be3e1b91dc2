#!/bin/sh
# The replay demo (docs/replay.md): a real DJI Mavic Pro flight (its SRT telemetry, shipped in
# the package: package:mavic_pro.SRT) against a SYNTHETIC subject (replay-subject.gpx beside this
# script, written by make_replay_subject.py: the drone's own ground track 6 s ahead, 8 m to the
# east). Works wherever `uavcine examples DIR` copied it: sh DIR/replay-demo.sh (or set UAVCINE to
# the program, e.g. UAVCINE=.venv/bin/uavcine in a clone). Writes out/replay-demo in the current
# folder; exit code 0 (the SRT records no focal length to judge).
set -e
here=$(dirname "$0")
${UAVCINE:-uavcine} replay package:mavic_pro.SRT \
    --target "$here/replay-subject.gpx" --camera mavic_pro --out out/replay-demo "$@"

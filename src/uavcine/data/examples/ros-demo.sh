#!/bin/sh
# The ROS 2 demo (docs/ros.md): the shipped flight as a ROS 2 bag (src/uavcine/data/flightlogs/
# mavic_pro_bag, written by examples/make_example_bag.py from mavic_pro.SRT and the SYNTHETIC
# subject of examples/replay-subject.gpx), replayed with the verdicts written as Foxglove MCAP.
# Needs the 'ros' extra. Run from the repository root; exit code 0 (no recorded zoom over f_max).
set -e
.venv/bin/uavcine replay src/uavcine/data/flightlogs/mavic_pro_bag --camera mavic_pro \
    --out out/ros-demo --mcap out/ros-demo/verdicts.mcap "$@"

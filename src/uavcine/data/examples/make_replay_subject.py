"""Write replay-subject.gpx beside this script: the synthetic subject of the replay demo.

The drone is real: the shipped package:mavic_pro.SRT, a DJI Mavic Pro's telemetry (one fix
per second over 467 s, Mackay, Australia, 2017-08-05). The subject is NOT real: nobody's track was
recorded with that flight. We assume a subject on the ground that leads the drone along its own
ground track by LEAD_S seconds (what a follow-me flight looks like from above), plus a steady
sideways offset of SIDE_M metres, and write it as a GPX track with the SRT's UTC times, as a
rider's watch would. Run it wherever ``uavcine examples DIR`` copied it (or in a clone's
``examples/``):

    python DIR/make_replay_subject.py
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import gpxpy.gpx
import numpy as np
import pymap3d

from uavcine.sources.shipped import resolve_shipped
from uavcine.sources.srt import read_srt

LEAD_S = 6.0  # the subject is where the drone will be 6 s later
SIDE_M = 8.0  # and 8 m to the east of that point
FLIGHT = resolve_shipped("package:mavic_pro.SRT", "flightlogs", where="FLIGHT")
OUT = Path(__file__).resolve().parent / "replay-subject.gpx"


def main() -> None:
    log = read_srt(FLIGHT)
    v = log.vehicle
    assert log.utc_offset_s is not None
    t = v.time_s
    lat = np.interp(t + LEAD_S, v.time_s, v.lat_deg)
    lon = np.interp(t + LEAD_S, v.time_s, v.lon_deg)
    lat, lon, _ = pymap3d.enu2geodetic(SIDE_M, 0.0, 0.0, lat, lon, 0.0, deg=True)
    keep = t + LEAD_S <= v.time_s[-1]
    gpx = gpxpy.gpx.GPX()
    track = gpxpy.gpx.GPXTrack(name="synthetic subject (leads the drone by 6 s)")
    seg = gpxpy.gpx.GPXTrackSegment()
    for ti, la, lo in zip(t[keep], lat[keep], lon[keep], strict=True):
        when = datetime.fromtimestamp(float(ti) + log.utc_offset_s, tz=UTC)
        seg.points.append(gpxpy.gpx.GPXTrackPoint(round(la, 7), round(lo, 7), 0.0, when))
    track.segments.append(seg)
    gpx.tracks.append(track)
    OUT.write_text(gpx.to_xml(), encoding="utf-8")
    print(f"wrote {OUT} ({len(seg.points)} points)")


if __name__ == "__main__":
    main()

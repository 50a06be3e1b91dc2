# A cinematography plan for a real recorded bike ride (uavcine check-plan examples/plan-ride.yaml).
#
# Units are SI throughout: metres, seconds, radians; focal lengths and pixel sizes in metres.
# The JSON Schema of this format: `uavcine plan-schema`.

description: >-
  Five shots of a road cyclist on the Edge 810 ride shipped with uavcine: a chase, a fly-by,
  a close-up orbit, a telephoto close-up from the side and a top shot. The check finds the
  orbit's close-up beyond the tracker (at 10 cm noise) and the telephoto beyond the lens.

# The camera: every field defaults to the DJI Zenmuse Z30 (1920x1080, 2.9 um pixels,
# 4.3-129 mm zoom). Override any of them, e.g. a shorter lens:
camera:
  focal_max: 0.129            # [m]

target:
  radius: 1.0                 # the target is a sphere of this radius [m]
  # "package:NAME" is a track shipped inside the uavcine package (uavcine.tracks.data_path);
  # any other value is a .fit/.gpx/.csv file, relative to this plan file's folder.
  track: package:Edge810-Vector-2013-08-16-15-35-10.fit
  segment: 1                  # the track's second good stretch (pauses and gaps split it)
  start_s: 300                # plan time 0 is 300 s into that segment

# Position noise of the target's and the UAV's fixes: white (independent per frame) or gnss
# (a 10 Hz Gauss-Markov receiver whose held fixes also lag). sigma per axis [m], one value or
# [east, north, up]; uav_sigma defaults to sigma.
noise:
  model: white
  sigma: 0.1

# The on-board estimator and rule: q_estimator kf-cv (a constant-velocity Kalman filter; also
# kf-ca, polyfit-N, or the paper's readings causal, lookahead, oracle); rule tracker (the
# target's image displacement between frames within the tracker's reach) or paper (the offset
# from the image centre, Eq 6); tracker kcf (its calibrated reach; csrt, mosse, medianflow, mil)
# or paper (then r_max: {policy: adaptive, w: 1.5} or {policy: fixed, radius_px: 200}); the
# frame rate; the noise seed. These are the tools' defaults (uavcine.loop.params.TOOL_DEFAULTS).
estimator:
  q_estimator: kf-cv
  rule: tracker
  tracker: kcf
  fps: 30
  seed: 0

# The shots, sorted by start, not overlapping (gaps are fine: the UAV repositions there).
# Each motion runs on its own clock, 0 at the shot's start. Give either a shot type
# (ELS, VLS, LS, MS, MCU, CU: its nominal coverage) or a coverage (0-1, of the frame height).
shots:
  - name: approach
    motion: {type: chase, distance: 30, altitude: 10}          # 30 m behind, 10 m up
    shot: LS
    start: 0
    duration: 15

  - name: reveal
    # Starts 40 m behind, 18 m to the left, passes the rider 7.5 s into the shot.
    motion: {type: flyby, altitude: 10, lateral_offset: 18, start_offset: -40, pass_time: 7.5}
    shot: MS
    start: 15
    duration: 15

  - name: portrait
    # Circles at 25 m, 8 m up, 0.15 rad/s counter-clockwise, starting behind (pi rad).
    motion: {type: orbit, distance: 25, altitude: 8, angular_speed: 0.15, start_angle: 3.14159}
    shot: CU
    start: 30
    duration: 15

  - name: telephoto
    motion: {type: lts, distance: 110, altitude: 20, side: -1}  # 110 m to the right
    shot: CU
    start: 45
    duration: 10

  - name: top
    motion: {type: vts, altitude: 40}                           # straight above
    coverage: 0.15                                              # a very long shot
    start: 56
    duration: 10

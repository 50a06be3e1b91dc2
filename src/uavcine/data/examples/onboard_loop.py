"""On board: judge a planned close-up and choose the zoom, one video frame at a time."""

import random

import uavcine

frame = uavcine.EnuFrame(45.0, 7.0, 200.0)  # the local ENU frame's origin: lat, lon [deg], alt [m]
camera = uavcine.ZENMUSE_Z30  # or uavcine.dji_camera("mavic_3").camera()
motion = uavcine.Orbit(distance=20.0, altitude=8.0, angular_speed=0.3)  # the planned motion
CU = uavcine.ShotType.CU
# The paper's rule and search radius. The tools' default is the tracker-aware rule with KCF's
# reach (uavcine.tool_config()), where zooming out gains little (uavcine docs governor).
paper = uavcine.radius_model("paper")  # or uavcine.tracker_model("csrt"), ...
monitor = uavcine.FeasibilityMonitor(camera, CU, motion, rule="paper", r_max=paper)
config = uavcine.SimulationConfig(rule="paper", r_max=paper)
governor = uavcine.ShotGovernor(camera, CU, motion, policy="smooth", config=config)
rng = random.Random(1)

for k in range(360):  # 12 s of video at 30 fps
    t = k / 30
    sigma = 0.6 if 4 <= t < 8 else 0.05  # the receiver's reported accuracy [m]: under trees
    # The subject's GNSS fix: a rider going east at 6 m/s (~78.85 km per degree of longitude).
    east, north = 6.0 * t + rng.gauss(0, sigma), rng.gauss(0, sigma)
    subject = frame.enu(45.0 + north / 111_130, 7.0 + east / 78_850, 200.0)
    drone = (subject[0], subject[1] - 20.0, subject[2] + 8.0)  # its own fix (a diagnostic only)
    d = monitor.update(t, drone, subject)  # can the planned close-up be held at t + 1/30?
    g = governor.update(t, drone, subject, sigma=sigma)  # the focal length to command
    if k % 45 == 44:
        print(
            f"t={t:4.1f} s  sigma {sigma:.2f} m  CU: {d.reason:7} P(fail) {d.p_fail:.2f}  "
            f"governor: {g.shot.value:3} {g.focal_length * 1e3:5.1f} mm ({g.reason})"
        )

"""Write src/uavcine/data/flightlogs/mavic_pro_bag/: the shipped flight as a ROS 2 bag (MCAP
storage), for the ROS 2 demo (docs/ros.md). Needs the ``ros`` extra.

What is in it, and where it comes from:

* ``/mavic/gps/fix`` (sensor_msgs/NavSatFix): the drone's fixes of
  src/uavcine/data/flightlogs/mavic_pro.SRT (a real DJI Mavic Pro flight, one fix per second);
* ``/subject/fix`` (sensor_msgs/NavSatFix): the SYNTHETIC subject of examples/replay-subject.gpx
  (examples/make_replay_subject.py: the drone's own ground track 6 s ahead, 8 m to the east);
* ``/camera/camera_info`` (sensor_msgs/CameraInfo, 1 Hz, 1920x1080): the Mavic Pro's fixed lens,
  26 mm equivalent over its crop factor 5.6 (the DJI camera table), as f_x = f / pixel pitch;
  an assumption: the SRT records no focal length, and digital zoom is taken as off.

NavSatFix altitudes are heights above the WGS84 ellipsoid. The SRT's are barometric heights above
the take-off point, and the GPX subject is at 0 m: both are written with the take-off point put
at 0 m above the ellipsoid, which keeps the geometry between them and is not the real height.
Receive times and header stamps are the files' UTC times (ROS time is Unix time). No gimbal
attitude and no tracker boxes: the flight has neither. Run from the repository root:

    .venv/bin/python examples/make_example_bag.py
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from uavcine.sources.detect import read_subject
from uavcine.sources.srt import dji_camera, read_srt

DATA = Path(__file__).resolve().parent.parent  # src/uavcine/data (examples/ links into it)
FLIGHT = DATA / "flightlogs" / "mavic_pro.SRT"
SUBJECT = DATA / "examples" / "replay-subject.gpx"
OUT = DATA / "flightlogs" / "mavic_pro_bag"
STORE = get_typestore(Stores.ROS2_HUMBLE)
T = STORE.types


def _header(t_ns: int, frame: str) -> Any:
    stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)


def _fix(t_ns: int, lat: float, lon: float, alt: float, frame: str) -> Any:
    return T["sensor_msgs/msg/NavSatFix"](
        header=_header(t_ns, frame),
        status=T["sensor_msgs/msg/NavSatStatus"](status=0, service=1),
        latitude=float(lat),
        longitude=float(lon),
        altitude=float(alt),
        position_covariance=np.zeros(9),
        position_covariance_type=0,
    )


def _info(t_ns: int, fx: float) -> Any:
    w, h = 1920, 1080
    return T["sensor_msgs/msg/CameraInfo"](
        header=_header(t_ns, "camera"),
        height=h,
        width=w,
        distortion_model="plumb_bob",
        d=np.zeros(5),
        k=np.array([fx, 0, w / 2, 0, fx, h / 2, 0, 0, 1], dtype=np.float64),
        r=np.eye(3).ravel(),
        p=np.array([fx, 0, w / 2, 0, 0, fx, h / 2, 0, 0, 0, 1, 0], dtype=np.float64),
        binning_x=0,
        binning_y=0,
        roi=T["sensor_msgs/msg/RegionOfInterest"](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )


def main() -> None:
    log = read_srt(FLIGHT)
    subject, utc = read_subject(SUBJECT)
    assert log.utc_offset_s is not None and utc
    v = log.vehicle
    drone_ns = np.round((v.time_s + log.utc_offset_s) * 1e9).astype(np.int64)
    sub_ns = np.round(subject.time_s * 1e9).astype(np.int64)
    cam = dji_camera("mavic_pro").camera()
    fx = cam.focal_min / cam.pixel_width  # the fixed lens [px]
    rows = [
        (int(t), "/mavic/gps/fix", _fix(int(t), la, lo, al, "mavic"))
        for t, la, lo, al in zip(drone_ns, v.lat_deg, v.lon_deg, v.alt_m, strict=True)
    ]
    rows += [
        (int(t), "/subject/fix", _fix(int(t), la, lo, al, "subject"))
        for t, la, lo, al in zip(
            sub_ns, subject.lat_deg, subject.lon_deg, subject.alt_m, strict=True
        )
    ]
    rows += [(int(t), "/camera/camera_info", _info(int(t), fx)) for t in drone_ns]
    kinds = {
        "/mavic/gps/fix": "sensor_msgs/msg/NavSatFix",
        "/subject/fix": "sensor_msgs/msg/NavSatFix",
        "/camera/camera_info": "sensor_msgs/msg/CameraInfo",
    }
    if OUT.exists():
        shutil.rmtree(OUT)
    with Writer(OUT, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = {n: writer.add_connection(n, k, typestore=STORE) for n, k in kinds.items()}
        for t, topic, msg in sorted(rows, key=lambda r: (r[0], r[1])):
            writer.write(conns[topic], t, STORE.serialize_cdr(msg, kinds[topic]))
    print(f"wrote {OUT} ({len(rows)} messages)")


if __name__ == "__main__":
    main()

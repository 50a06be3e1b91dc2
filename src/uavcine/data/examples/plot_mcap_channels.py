"""Render the channels of a ``uavcine replay --mcap`` file as one PNG, read back with the mcap
reader as Foxglove reads them (docs/img/ros-mcap-channels.png). Needs the ``ros`` extra.

    .venv/bin/python examples/plot_mcap_channels.py out/ros-demo/verdicts.mcap \
        docs/img/ros-mcap-channels.png
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from datetime import UTC, datetime
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from foxglove_schemas_protobuf.ImageAnnotations_pb2 import ImageAnnotations
from mcap.reader import make_reader


def _nan(v: object) -> float:
    return float("nan") if v is None else float(v)  # type: ignore[arg-type]


def main(src: Path, dst: Path) -> None:
    series: dict[str, list[tuple[int, dict[str, object]]]] = defaultdict(list)
    radius: list[tuple[int, float, bool]] = []
    with src.open("rb") as fh:
        for _, channel, msg in make_reader(fh).iter_messages():
            if channel.message_encoding == "json":
                series[channel.topic].append((msg.log_time, json.loads(msg.data)))
            elif channel.topic == "/uavcine/annotations":
                ann = ImageAnnotations.FromString(msg.data)
                c = ann.circles[0]
                radius.append((msg.log_time, c.diameter / 2, c.outline_color.g > 0.5))
    verdict = series["/uavcine/verdict"]
    t0 = verdict[0][0]
    t = np.array([(k - t0) * 1e-9 for k, _ in verdict])
    start = datetime.fromtimestamp(t0 * 1e-9, tz=UTC).strftime("%Y-%m-%d %H:%M:%S UTC")
    fig, ax = plt.subplots(4, 1, figsize=(10, 9), sharex=True, constrained_layout=True)
    ax[0].plot(
        t, [1e3 * _nan(v["f_max_m"]) for _, v in verdict], lw=0.8, label="f_max (judged zoom)"
    )
    ax[0].plot(
        t,
        [1e3 * _nan(v["focal_used_m"]) for _, v in verdict],
        lw=1.2,
        label="focal length recorded",
    )
    ax[0].set_ylabel("/uavcine/verdict\n[mm]")
    ax[0].set_yscale("log")
    ax[0].set_ylim(1, 1e4)  # f_max runs to 1e15 mm where the subject's motion is predictable
    ax[0].legend(loc="upper right", fontsize=8)
    shots = [k for k in series if k.startswith("/uavcine/shot/")]  # as written: widest first
    for topic in shots:
        rows = series[topic]
        ax[1].plot(
            t, [1e3 * _nan(v["f_s_m"]) for _, v in rows], lw=0.8, label=topic.rsplit("/", 1)[1]
        )
    ax[1].set_ylabel("/uavcine/shot/*\nf_s [mm]")
    ax[1].set_yscale("log")
    ax[1].legend(loc="upper right", fontsize=8, ncol=len(shots))
    ax[2].plot(t, [_nan(v["p_fail"]) for _, v in verdict], lw=0.8, color="tab:red")
    ax[2].set_ylabel("/uavcine/verdict\nP(failure)")
    ok = np.array([g for _, _, g in radius])
    r = np.array([x for _, x, _ in radius])
    ax[3].scatter(t[ok], r[ok], s=1, color="tab:green", label="verdict holds (green circle)")
    ax[3].scatter(t[~ok], r[~ok], s=1, color="tab:red", label="likely loss (red circle)")
    ax[3].set_ylabel("/uavcine/annotations\nR [px]")
    ax[3].set_xlabel(f"time since {start} [s] (the bag's clock)")
    ax[3].legend(loc="upper right", fontsize=8, markerscale=6)
    fig.suptitle(f"{src.name}: the MCAP's channels, as read back with the mcap reader")
    fig.savefig(dst, dpi=90)
    print(f"wrote {dst}")


if __name__ == "__main__":
    main(Path(sys.argv[1]), Path(sys.argv[2]))

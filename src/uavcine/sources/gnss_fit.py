"""Fit the Gauss-Markov receiver (:class:`uavcine.sources.sensors.GaussMarkovGNSS`) to PX4 logs.

``python -m uavcine.sources.gnss_fit LOG.ulg ...`` prints one JSON object per log; docs/sensing.md
explains the method and the numbers. Per log:

* **the receiver's fixes**: ``vehicle_gps_position`` (else ``sensor_gps``), 3D fixes only
  (``fix_type >= 3``), in metres east/north/up about their mean;
* **rate** [Hz]: 1 / the median interval between fixes;
* **latency** [s]: the median ``timestamp - timestamp_sample`` where the log has both and it is
  below 1 s, else PX4's own figure, the EKF's GPS delay parameter ``EKF2_GPS_DELAY`` [ms];
* **sigma** [m] per axis: the receiver's own accuracy estimates, ``eph / sqrt 2`` per horizontal
  axis (eph is a horizontal radial 1-sigma) and ``epv`` vertically (medians);
* **the error proxy**: the fixes minus the EKF's estimate (``vehicle_global_position``,
  interpolated to the fixes) where the log has it, else, for a vehicle at rest (median GNSS speed
  < 0.3 m/s), the fixes minus their mean. The EKF mostly follows the GNSS, so the first proxy
  keeps the fast error and loses the slow one; the second keeps all but the mean;
* **sigma_white** [m]: the fix-to-fix jitter std(diff(proxy)) / sqrt 2 per axis (an upper
  bound: it includes the correlated part's increments);
* **tau** [s]: the correlation time for which a first-order Gauss-Markov error of stationary
  sigma (above) has the proxy's variance over the log's span T:
  E[s^2] = sigma^2 [1 - 2 tau / T + 2 tau^2 / T^2 (1 - exp(-T / tau))]; a lower bound on tau
  when the proxy has lost the slow part (the EKF case), and meaningless when T is short and the
  vehicle moves. Also the lag-1 autocorrelation of the proxy at the fix rate.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pyulog import ULog  # type: ignore[import-untyped]

from uavcine.util.validation import FloatArray

__all__ = ["fit_log", "main", "tau_for_variance_ratio"]

_R_EARTH = 6_371_008.8  # mean Earth radius [m]
_TOPICS = ("vehicle_gps_position", "sensor_gps", "vehicle_global_position")


def tau_for_variance_ratio(ratio: float, span_s: float) -> float:
    """The correlation time tau [s] at which a first-order Gauss-Markov process observed over
    ``span_s`` has an expected sample variance ``ratio`` times its stationary variance.

    ``ratio`` = 1 - 2 x + 2 x^2 (1 - exp(-1 / x)) with x = tau / T, decreasing in x from 1 to
    0; solved by bisection on log x. ``inf`` for ratio <= 0, 0 for ratio >= 1.

    >>> t = tau_for_variance_ratio(0.5, 10.0)
    >>> x = t / 10.0
    >>> round(1 - 2 * x + 2 * x * x * (1 - math.exp(-1 / x)), 6)
    0.5
    """
    if ratio <= 0:
        return math.inf
    if ratio >= 1:
        return 0.0

    def expected(x: float) -> float:
        return 1.0 - 2.0 * x + 2.0 * x * x * -math.expm1(-1.0 / x)

    lo, hi = -8.0, 12.0  # log10(tau / T)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if expected(10.0**mid) > ratio:
            lo = mid
        else:
            hi = mid
    return float(span_s * 10.0 ** (0.5 * (lo + hi)))


def _enu(lat: FloatArray, lon: FloatArray, alt: FloatArray) -> FloatArray:
    """Local east/north/up [m] about the mean position (equirectangular: fine over km)."""
    lat0 = math.radians(float(np.mean(lat)))
    east = np.radians(lon - np.mean(lon)) * _R_EARTH * math.cos(lat0)
    north = np.radians(lat - np.mean(lat)) * _R_EARTH
    out: FloatArray = np.column_stack([east, north, alt - np.mean(alt)])
    return out


def _fixes(data: dict[str, np.ndarray]) -> tuple[FloatArray, FloatArray]:
    """Times [s] and lat, lon [deg], alt [m] columns of a GPS topic, old or new field names."""
    if "latitude_deg" in data:
        lla = np.column_stack([data["latitude_deg"], data["longitude_deg"], data["altitude_msl_m"]])
    else:
        lla = np.column_stack([data["lat"] * 1e-7, data["lon"] * 1e-7, data["alt"] * 1e-3])
    return data["timestamp"] * 1e-6, lla.astype(np.float64)


def fit_log(path: str | Path) -> dict[str, Any]:
    """The receiver figures of one PX4 ULog (module docstring), as a JSON-ready dict."""
    log = ULog(str(path), message_name_filter_list=list(_TOPICS))
    topics = {d.name: d.data for d in log.data_list if d.multi_id == 0}
    name = next((n for n in _TOPICS[:2] if n in topics), None)
    if name is None:
        raise ValueError(f"{path}: no vehicle_gps_position or sensor_gps topic")
    gps = topics[name]
    ok = gps["fix_type"] >= 3
    t, lla = _fixes({k: v[ok] for k, v in gps.items()})
    if t.size < 10:
        raise ValueError(f"{path}: {t.size} 3D fixes in {name}, need >= 10")
    enu = _enu(lla[:, 0], lla[:, 1], lla[:, 2])
    span = float(t[-1] - t[0])
    out: dict[str, Any] = {
        "log": Path(path).name,
        "system": log.msg_info_dict.get("ver_hw", "?"),
        "topic": name,
        "fixes": int(t.size),
        "span_s": span,
        "rate_hz": float(1.0 / np.median(np.diff(t))),
        "satellites_median": float(np.median(gps["satellites_used"][ok])),
        "eph_median_m": float(np.median(gps["eph"][ok])),
        "epv_median_m": float(np.median(gps["epv"][ok])),
        "speed_median_m_s": float(np.median(gps["vel_m_s"][ok])),
    }
    sigma = np.array([out["eph_median_m"] / math.sqrt(2.0)] * 2 + [out["epv_median_m"]])
    out["sigma_m"] = sigma.tolist()

    latency = math.nan
    if "timestamp_sample" in gps:
        lag = (gps["timestamp"][ok].astype(np.float64) - gps["timestamp_sample"][ok]) * 1e-6
        if 0 <= np.median(lag) < 1.0:
            latency = float(np.median(lag))
    out["latency_source"] = "timestamp - timestamp_sample"
    if math.isnan(latency):
        latency = float(log.initial_parameters.get("EKF2_GPS_DELAY", math.nan)) * 1e-3
        out["latency_source"] = "EKF2_GPS_DELAY"
    out["latency_s"] = latency

    if "vehicle_global_position" in topics:
        ekf = topics["vehicle_global_position"]
        te, lle = _fixes(ekf)
        inside = (t >= te[0]) & (t <= te[-1])
        est = np.column_stack([np.interp(t, te, lle[:, i]) for i in range(3)])
        both = _enu(
            np.concatenate([lla[:, 0], est[:, 0]]),
            np.concatenate([lla[:, 1], est[:, 1]]),
            np.concatenate([lla[:, 2], est[:, 2]]),
        )
        proxy = (both[: t.size] - both[t.size :])[inside]
        out["proxy"] = "fix - EKF (vehicle_global_position)"
    elif out["speed_median_m_s"] < 0.3:
        proxy = enu
        out["proxy"] = "fix - mean (vehicle at rest)"
    else:
        out["proxy"] = None
        return out
    proxy = proxy - proxy.mean(axis=0)
    white = np.std(np.diff(proxy, axis=0), axis=0) / math.sqrt(2.0)
    out["proxy_std_m"] = np.std(proxy, axis=0).tolist()
    out["sigma_white_m"] = white.tolist()
    lag1 = [
        float(np.dot(p[:-1], p[1:]) / np.dot(p, p)) if np.dot(p, p) > 0 else math.nan
        for p in proxy.T
    ]
    out["autocorrelation_lag1"] = lag1
    # The correlated part's variance over the span, against its stationary variance.
    markov_var = np.maximum(np.var(proxy, axis=0) - white**2, 0.0)
    stationary = np.maximum(sigma**2 - white**2, 1e-12)
    out["tau_s"] = [tau_for_variance_ratio(float(r), span) for r in markov_var / stationary]
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Print :func:`fit_log` of each log named on the command line, one JSON line each."""
    paths = list(sys.argv[1:] if argv is None else argv)
    if not paths:
        print("usage: python -m uavcine.sources.gnss_fit LOG.ulg ...", file=sys.stderr)
        return 2
    status = 0
    for p in paths:
        try:
            print(json.dumps(fit_log(p), allow_nan=True))
        except (OSError, ValueError) as exc:
            print(f"gnss_fit: {exc}", file=sys.stderr)
            status = 2
    return status


if __name__ == "__main__":
    sys.exit(main())

"""Writers of small synthetic flight logs for the tests: a ULog with follow-target topics (the
format documented by PX4, read back by pyulog) and a MAVLink tlog (pymavlink's own packing)."""

from __future__ import annotations

import struct
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from pymavlink import mavutil

_CTYPES = {"uint64_t": "Q", "double": "d", "float": "f", "uint8_t": "B", "int32_t": "i"}


def write_ulog(path: Path, topics: dict[str, tuple[Sequence[tuple[str, str]], np.ndarray]]) -> None:
    """A ULog with one instance per topic: ``topics[name] = (fields, rows)``, fields as
    (ctype, name) with ``timestamp`` (uint64_t, us) first, rows (N, len(fields))."""
    out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", 0))

    def message(kind: bytes, payload: bytes) -> None:
        out.extend(struct.pack("<HB", len(payload), kind[0]) + payload)

    message(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
    for name, (fields, _) in topics.items():
        spec = ";".join(f"{t} {f}" for t, f in fields) + ";"
        message(b"F", f"{name}:{spec}".encode())
    for msg_id, name in enumerate(topics):
        message(b"A", struct.pack("<BH", 0, msg_id) + name.encode())
    items = []
    for msg_id, (fields, rows) in enumerate(topics.values()):
        fmt = "<" + "".join(_CTYPES[t] for t, _ in fields)
        for row in rows:
            values = [
                int(v) if _CTYPES[t] in "QBi" else float(v)
                for (t, _), v in zip(fields, row, strict=True)
            ]
            items.append((int(row[0]), struct.pack("<H", msg_id) + struct.pack(fmt, *values)))
    for _, payload in sorted(items, key=lambda item: item[0]):
        message(b"D", payload)
    path.write_bytes(bytes(out))


def write_tlog(path: Path, messages: Sequence[tuple[float, object]]) -> None:
    """A tlog of (Unix time [s], pymavlink message) pairs, each with its 8-byte timestamp."""
    path.touch()  # mavlink_connection opens an existing path as a log file, else a serial port
    conn = mavutil.mavlink_connection(str(path), write=True)
    try:
        for t, msg in messages:
            conn.write(struct.pack(">Q", int(t * 1e6)) + msg.pack(conn.mav))  # type: ignore[attr-defined]
    finally:
        conn.close()

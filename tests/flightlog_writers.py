"""Writers of small synthetic flight logs for the tests: a ULog with follow-target topics (the
format documented by PX4, read back by pyulog) and a MAVLink tlog (pymavlink's own packing)."""

from __future__ import annotations

import struct
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from pymavlink import mavutil

_CTYPES = {
    "uint64_t": "Q", "double": "d", "float": "f", "uint8_t": "B", "int32_t": "i", "bool": "?",
}  # fmt: skip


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
                int(v) if _CTYPES[t] in "QBi?" else float(v)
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


#: struct codes of the DataFlash format characters used here (pymavlink's DFReader table).
_DF_STRUCT = {"Q": "Q", "B": "B", "I": "I", "H": "H", "L": "i", "f": "f"}


def write_dataflash(path: Path, messages: dict[str, tuple[str, str, np.ndarray]]) -> None:
    """An ArduPilot DataFlash log: ``messages[name] = (format, columns, rows)`` with DataFlash
    format characters (``L``: degrees stored as int32 1e-7), comma-separated column names and
    rows (N, len(format)) in the columns' units (degrees for ``L``); ``TimeUS`` first."""
    out = bytearray()
    fmt_struct = "<BB4s16s64s"
    out += b"\xa3\x95\x80" + struct.pack(
        fmt_struct, 0x80, 89, b"FMT", b"BBnNZ", b"Type,Length,Name,Format,Columns"
    )
    items = []
    for k, (name, (fmt, cols, rows)) in enumerate(messages.items()):
        msg_id = 0x81 + k
        code = "<" + "".join(_DF_STRUCT[c] for c in fmt)
        length = 3 + struct.calcsize(code)
        out += b"\xa3\x95\x80" + struct.pack(
            fmt_struct, msg_id, length, name.encode(), fmt.encode(), cols.encode()
        )
        for row in rows:
            values = [
                round(v * 1e7) if c == "L" else (int(v) if c in "QBIH" else float(v))
                for c, v in zip(fmt, row, strict=True)
            ]
            items.append((int(row[0]), b"\xa3\x95" + bytes([msg_id]) + struct.pack(code, *values)))
    for _, data in sorted(items, key=lambda item: item[0]):
        out += data
    path.write_bytes(bytes(out))

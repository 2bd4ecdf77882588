"""Read a .tlog back: every frame, with its timestamp, that the codec decodes."""

from __future__ import annotations

import struct
from pathlib import Path

from mavaug.mavlink import codec


def tlog_records(path) -> list:
    """[(t_unix_s, sample)] of every MAVLink 2 frame in a .tlog that the codec can read (from
    system 1); stops at the first record that is not a MAVLink 2 frame."""
    data = Path(path).read_bytes()
    dec = codec.Decoder(codec.AllowList([(1, None)]))
    out, i, n = [], 0, len(data)
    while i + 8 < n:
        (t_us,) = struct.unpack_from(">Q", data, i)
        j = i + 8
        if data[j] != 0xFD:
            break
        ln = 12 + data[j + 1] + (13 if data[j + 2] & 1 else 0)
        dec.reset_time()
        for s in dec.decode(data[j:j + ln]):
            out.append((t_us * 1e-6, s))
        i = j + ln
    return out

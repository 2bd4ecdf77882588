"""MAVLink frame layout and its checksum: the bytes around a payload, no message semantics.

::

    MAVLink 2 frame = magic 0xFD, len, incompat_flags, compat_flags, seq, sysid, compid,
                      msgid (24 bits, little-endian) + payload (trailing zeros cut) + CRC
                      [+ 13-byte signature block when incompat_flags bit 0 is set]
    MAVLink 1 frame = magic 0xFE, len, seq, sysid, compid, msgid (8 bits) + payload + CRC

The CRC is CRC-16/MCRF4XX over everything after the magic byte up to the CRC, then one more
byte: the message's ``crc_extra``, which pymavlink's dialect carries per message type
(``mavlink_map[msgid].crc_extra``, the seed derived from the message definition). The
decoder and the encoder share these definitions; :mod:`mavaug.mavlink.codec.signing` uses
:func:`crc16` to redo the CRC of a frame it signs. :func:`crc16_seeded` is the per-tick form:
one call over bytes that already end with the ``crc_extra`` byte.
"""

from __future__ import annotations

import struct

from mavaug.mavlink import mavlink2 as _m

V1_MAGIC = _m.PROTOCOL_MARKER_V1            # 0xFE
V2_MAGIC = _m.PROTOCOL_MARKER_V2            # 0xFD
IFLAG_SIGNED = _m.MAVLINK_IFLAG_SIGNED      # incompat_flags bit 0
SIGNATURE_LEN = _m.MAVLINK_SIGNATURE_BLOCK_LEN  # 13 bytes: link_id, timestamp, signature
#: MAVLink 2 header, magic byte included: magic, len, incompat, compat, seq,
#: sysid, compid, msgid low 16 bits, msgid high 8 bits (10 bytes)
HEADER_V2 = struct.Struct("<BBBBBBBHB")
#: MAVLink 1 header: magic, len, seq, sysid, compid, msgid (6 bytes)
HEADER_V1 = struct.Struct("<BBBBBB")
#: the 2-byte little-endian CRC after the payload
CRC = struct.Struct("<H")


def crc16(frame, crc_end: int, crc_extra: int) -> int:
    """MAVLink's CRC-16/MCRF4XX of a frame (fastcrc's when pymavlink has it).

    Parameters
    ----------
    frame : bytes-like
        The frame, starting at its magic byte.
    crc_end : int
        Where the CRC goes: header length + payload length (the magic byte is not summed).
    crc_extra : int
        The message type's CRC seed, summed after the payload.

    Returns
    -------
    int
        The 16-bit checksum.
    """
    mv = memoryview(frame)[1:crc_end]
    if _m.mcrf4xx is not None:
        return _m.mcrf4xx(bytes((crc_extra,)), _m.mcrf4xx(mv))
    c = _m.x25crc(bytes(mv))
    c.accumulate(bytes((crc_extra,)))
    return c.crc


def _crc_table() -> tuple:
    """CRC-16/MCRF4XX (reflected polynomial 0x8408) of each byte value, for the fallback."""
    out = []
    for b in range(256):
        c = b
        for _ in range(8):
            c = (c >> 1) ^ 0x8408 if c & 1 else c >> 1
        out.append(c)
    return tuple(out)


def _crc16_table(data) -> int:
    """CRC-16/MCRF4XX of ``data`` by table, when pymavlink has no fastcrc."""
    tab = _CRC_TABLE
    c = 0xFFFF
    for b in data:
        c = (c >> 8) ^ tab[(c ^ b) & 0xFF]
    return c


_CRC_TABLE = _crc_table()

#: ``crc16_seeded(data) -> int``: MAVLink's CRC of ``data`` = everything after the magic byte up
#: to the CRC, followed by the one ``crc_extra`` byte (fastcrc's C function when pymavlink has it)
crc16_seeded = _m.mcrf4xx if _m.mcrf4xx is not None else _crc16_table

"""MAVLink 2 message signing: key files, a signer with a monotonic persisted timestamp, and a
verifier that checks the signature *before* it accepts anything (docs/DESIGN.md section 3).

No sockets here (the codec calls it; the CRC is :func:`mavaug.mavlink.framing.crc16`); SHA-256
from :mod:`hashlib`, constant-time comparison from :mod:`hmac`. The wire format is the MAVLink 2
one, so pymavlink peers interoperate::

    signed frame = header (incompat_flags bit 0 set) + payload + CRC
                   + link_id (1 byte) + timestamp (6 bytes, little-endian, 10 us since
                   2015-01-01 00:00 GMT) + signature (6 bytes)
    signature    = SHA256(key + header + payload + CRC + link_id + timestamp)[:6]

Why not pymavlink's own check: it records a stream's timestamp before it checks the
signature (one forged frame with a far-future timestamp then blocks every genuine frame), it
lets its stream table grow with every forged (link, sysid, compid), and an
``allow_unsigned_callback`` returning True also accepts frames signed with a wrong key.
:class:`Verifier` does it in the safe order:

1. unsigned (or MAVLink 1) frame: accepted only for message ids in ``unsigned_ok``;
2. the signature is recomputed and compared (``hmac.compare_digest``); a mismatch changes
   nothing;
3. only then the timestamp: strictly above the last one of its stream (link_id, sysid,
   compid), else a replay; a stream not seen before must not be older than ``new_stream_window_s``
   before the local wall clock (the MAVLink rule: one minute), nor at or below the highest
   timestamp of a stream evicted from the table;
4. the stream table keeps at most ``max_streams`` (64) streams, least recently heard evicted.
   Only frames with a valid signature ever enter it, so forged frames cannot grow or churn it.

Key files (:func:`load_key`) and the timestamp clock (:class:`TimestampClock`) are
:mod:`mavaug.mavlink.signing_keys`; their names are re-exported here.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from collections import OrderedDict

from mavaug.mavlink.framing import crc16
from mavaug.mavlink.signing_keys import (EPOCH_UNIX_S, KEY_LEN, MAX_TIMESTAMP,  # noqa: F401
                                         UNITS_PER_S, SigningKeyError, TimestampClock,
                                         default_state_path, load_key, wall_timestamp)

SIG_BLOCK_LEN = 13           # link_id 1 + timestamp 6 + signature 6
IFLAG_SIGNED = 0x01

# drop reasons (added to the codec's DROP_* reasons)
DROP_UNSIGNED = "unsigned"
DROP_UNSIGNED_V1 = "unsigned_mavlink1"
DROP_BAD_SIGNATURE = "bad_signature"
DROP_REPLAY = "replay"
DROP_OLD_STREAM = "old_timestamp"
DROP_REASONS = (DROP_UNSIGNED, DROP_UNSIGNED_V1, DROP_BAD_SIGNATURE, DROP_REPLAY, DROP_OLD_STREAM)

_TS6 = struct.Struct("<IH")  # a 48-bit little-endian integer as low 32 + high 16 bits


# --------------------------------------------------------------------------------------------
# signing


def signature(key: bytes, signed_part) -> bytes:
    """The 6-byte MAVLink signature of ``signed_part`` (everything before the signature)."""
    return hashlib.sha256(key + bytes(signed_part)).digest()[:6]


def sign_frame(frame: bytes, crc_extra: int, key: bytes, link_id: int, timestamp: int,
               crc_fn=None) -> bytes:
    """Sign an unsigned MAVLink 2 frame: set the signed flag, redo the CRC, append the block."""
    if frame[0] != 0xFD:
        raise ValueError("only MAVLink 2 frames can be signed")
    if frame[2] & IFLAG_SIGNED:
        raise ValueError("the frame is already signed")
    body = bytearray(frame[:-2])
    body[2] |= IFLAG_SIGNED
    if crc_fn is None:
        crc_fn = crc16
    crc = crc_fn(body, len(body), crc_extra)
    head = bytes(body) + struct.pack("<HB", crc, link_id) + _TS6.pack(timestamp & 0xFFFFFFFF,
                                                                      timestamp >> 32)
    return head + hashlib.sha256(key + head).digest()[:6]


class Signer:
    """Signs outgoing frames for one identity on one link id.

    Parameters
    ----------
    key : bytes
        The 32-byte secret.
    link_id : int
        0..255, set explicitly (pymavlink's default is a process-wide counter).
    clock : TimestampClock, optional
        Default: wall clock only (no persistence).
    """

    def __init__(self, key: bytes, link_id: int = 0, clock: TimestampClock | None = None):
        if len(key) != KEY_LEN:
            raise SigningKeyError(f"a signing key has {KEY_LEN} bytes, not {len(key)}")
        if not 0 <= link_id <= 255:
            raise ValueError(f"link_id {link_id} outside 0..255")
        self.key = key
        self.link_id = link_id
        self.clock = clock or TimestampClock()
        self.signed = 0
        self._crc = crc16

    def sign(self, frame: bytes, crc_extra: int) -> bytes:
        """``frame`` (an unsigned MAVLink 2 frame of a message with ``crc_extra``), signed."""
        self.signed += 1
        return sign_frame(frame, crc_extra, self.key, self.link_id, self.clock.next(), self._crc)

    def close(self) -> None:
        self.clock.close()

    def __repr__(self) -> str:  # never show the key
        return f"Signer(link_id={self.link_id}, signed={self.signed})"


# --------------------------------------------------------------------------------------------
# verifying


class Verifier:
    """Checks incoming frames against one key: verify first, then accept (module docstring).

    Parameters
    ----------
    key : bytes
        The 32-byte secret.
    unsigned_ok : iterable of int
        Message ids accepted unsigned (default none: with a key everything must be signed).
    max_streams : int
        Bound of the stream table.
    new_stream_window_s : float
        How far behind the local wall clock a new stream's first timestamp may be, s.
    wall : callable() -> int
        The wall clock in signing units (for tests).

    Attributes
    ----------
    streams : OrderedDict
        (link_id, sysid, compid) -> last timestamp accepted, least recently heard first.
    accepted : int
        Signed frames accepted.
    evicted : int
        Streams evicted from the table.
    """

    def __init__(self, key: bytes, unsigned_ok=(), max_streams: int = 64,
                 new_stream_window_s: float = 60.0, wall=wall_timestamp):
        if len(key) != KEY_LEN:
            raise SigningKeyError(f"a signing key has {KEY_LEN} bytes, not {len(key)}")
        self._key = key
        self.unsigned_ok = frozenset(unsigned_ok)
        self.max_streams = max_streams
        self.window = int(new_stream_window_s * UNITS_PER_S)
        self._wall = wall
        self.streams: OrderedDict = OrderedDict()
        self.floor = -1
        self.accepted = 0
        self.evicted = 0

    def check(self, frame, v2: bool, incompat: int, msgid: int, sysid: int, compid: int,
              hlen: int, plen: int) -> str | None:
        """None if the frame may be accepted (and its stream updated), else the drop reason.

        ``frame`` is the whole frame (CRC already checked); for a signed frame it ends with
        the 13-byte signature block.
        """
        if not v2:
            return None if msgid in self.unsigned_ok else DROP_UNSIGNED_V1
        if not incompat & IFLAG_SIGNED:
            return None if msgid in self.unsigned_ok else DROP_UNSIGNED
        end = hlen + plen + 2
        blk = frame[end:end + SIG_BLOCK_LEN]
        if len(blk) != SIG_BLOCK_LEN:
            return DROP_BAD_SIGNATURE
        want = hashlib.sha256(self._key + bytes(frame[:end + 7])).digest()[:6]
        if not hmac.compare_digest(want, bytes(blk[7:13])):
            return DROP_BAD_SIGNATURE
        # the signature is genuine: now the timestamp
        lo, hi = _TS6.unpack_from(blk, 1)
        ts = lo | (hi << 32)
        key = (blk[0], sysid, compid)
        streams = self.streams
        last = streams.get(key)
        if last is not None:
            if ts <= last:
                return DROP_REPLAY
            streams.move_to_end(key)
        else:
            if ts <= self.floor or ts + self.window < self._wall():
                return DROP_OLD_STREAM
            if len(streams) >= self.max_streams:
                _, old = streams.popitem(last=False)
                self.evicted += 1
                if old > self.floor:
                    self.floor = old
        streams[key] = ts
        self.accepted += 1
        return None

    def __repr__(self) -> str:  # never show the key
        return (f"Verifier(streams={len(self.streams)}, accepted={self.accepted}, "
                f"unsigned_ok={sorted(self.unsigned_ok)})")


class Signing:
    """Both halves for one program: a :class:`Signer` and a :class:`Verifier` on one key.

    Built by :func:`from_key_file`; handed to the codec's Encoder and Decoder.
    """

    def __init__(self, signer: Signer, verifier: Verifier, key_path=None):
        self.signer = signer
        self.verifier = verifier
        self.key_path = key_path

    def stats(self) -> dict:
        v = self.verifier
        return {"signed": self.signer.signed, "verified": v.accepted, "streams": len(v.streams),
                "streams_evicted": v.evicted, "timestamp_persists": self.signer.clock.persists,
                "timestamp_persist_errors": self.signer.clock.persist_errors}

    def close(self) -> None:
        self.signer.close()


def from_key_file(path, sysid: int, compid: int, link_id: int = 0, state_path=None,
                  unsigned_ok=()) -> Signing:
    """Signer + verifier from a key file, with the timestamp state at ``state_path`` (default:
    :func:`default_state_path`). Raises :class:`SigningKeyError` with a clear message."""
    key = load_key(path)
    sp = default_state_path(path, sysid, compid, link_id) if state_path is None else state_path
    clock = TimestampClock(sp)
    return Signing(Signer(key, link_id, clock), Verifier(key, unsigned_ok), key_path=path)

"""MAVLink 2 message signing: key files, a signer with a monotonic persisted timestamp, and a
verifier that checks the signature *before* it accepts anything (docs/DESIGN.md section 3).

No sockets here (the codec calls it; the CRC is :func:`mavaug.mavlink.codec.framing.crc16`); SHA-256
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
3. only then the timestamp, against its stream (link_id, sysid, compid): more than 2 s
   (``MAX_FUTURE_S``) ahead of the local wall clock is refused and changes nothing; at or below
   the stream's floor is a replay; a new stream must not start more than a minute behind the
   wall clock, nor at or below the highest timestamp of a stream evicted from the table. A
   frame up to a second ahead of the wall clock raises its stream's floor; one further ahead
   (up to 2 s) is accepted but only remembered (the stream's "ahead band"), so a key holder's
   early timestamp cannot lock the genuine sender out (:class:`Verifier` says what is bounded
   and how);
4. the stream table keeps at most ``max_streams`` (64) streams, least recently heard evicted,
   except the first few streams of each reserved identity (the wire identities), which no flood
   can evict. Only frames with a valid signature ever enter it;
5. with a state file (:func:`from_key_file`: ``KEY.rx-SYSID-COMPID``) the table survives a
   restart, so a frame accepted before it is a replay after it, crashes included.

Key files (:func:`load_key`), the timestamp clock (:class:`TimestampClock`) and the state files
are :mod:`mavaug.mavlink.codec.signing_keys`, the verifier
:mod:`mavaug.mavlink.codec.signing_verify`; their names are re-exported here.
"""

from __future__ import annotations

import hashlib
import struct

from mavaug.mavlink.codec.framing import crc16
from mavaug.mavlink.codec.signing_keys import (EPOCH_UNIX_S, KEY_LEN,  # noqa: F401
                                               MAX_KEY_FILE_BYTES, MAX_TIMESTAMP, UNITS_PER_S,
                                               KeyFileWarning, SigningKeyError, TimestampClock,
                                               default_rx_state_path, default_state_path,
                                               load_key, wall_timestamp)
from mavaug.mavlink.codec.signing_verify import MAX_FUTURE_S  # noqa: F401
from mavaug.mavlink.codec.signing_verify import (DROP_BAD_SIGNATURE, DROP_FUTURE,  # noqa: F401
                                                 DROP_OLD_STREAM, DROP_REASONS, DROP_REPLAY,
                                                 DROP_UNSIGNED, DROP_UNSIGNED_V1, IFLAG_SIGNED,
                                                 RESERVED_IDENTITIES, SIG_BLOCK_LEN, Verifier)

_TS6 = struct.Struct("<IH")  # a 48-bit little-endian integer as low 32 + high 16 bits


# --------------------------------------------------------------------------------------------
# signing


def signature(key: bytes, signed_part) -> bytes:
    """The 6-byte MAVLink signature of ``signed_part`` (everything before the signature).

    Parameters
    ----------
    key : bytes
        The 32-byte secret.
    signed_part : bytes-like
        The frame up to and with the timestamp.

    Returns
    -------
    bytes
        SHA-256(key + signed_part)[:6].
    """
    return hashlib.sha256(key + bytes(signed_part)).digest()[:6]


def sign_frame(frame: bytes, crc_extra: int, key: bytes, link_id: int, timestamp: int,
               crc_fn=None) -> bytes:
    """Sign an unsigned MAVLink 2 frame: set the signed flag, redo the CRC, append the block.

    Parameters
    ----------
    frame : bytes
        An unsigned MAVLink 2 frame.
    crc_extra : int
        Its message's CRC_EXTRA.
    key : bytes
        The 32-byte secret.
    link_id : int
        The link id, 0..255.
    timestamp : int
        The signature's timestamp, 10 us since 2015-01-01 (48 bits).
    crc_fn : callable, optional
        ``crc_fn(buf, n, crc_extra)``; default the codec's CRC.

    Returns
    -------
    bytes
        The signed frame (13 bytes longer).

    Raises
    ------
    ValueError
        Not a MAVLink 2 frame, or signed already.
    """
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
        """``frame`` (an unsigned MAVLink 2 frame of a message with ``crc_extra``), signed.

        Parameters
        ----------
        frame : bytes
            The unsigned frame.
        crc_extra : int
            Its message's CRC_EXTRA.

        Returns
        -------
        bytes
            The signed frame, with the clock's next timestamp.
        """
        self.signed += 1
        return sign_frame(frame, crc_extra, self.key, self.link_id, self.clock.next(), self._crc)

    def close(self) -> None:
        """Write back the clock's last timestamp (the next run starts above it)."""
        self.clock.close()

    def __repr__(self) -> str:  # never show the key
        return f"Signer(link_id={self.link_id}, signed={self.signed})"


class Signing:
    """Both halves for one program: a :class:`Signer` and a :class:`Verifier` on one key.

    Built by :func:`from_key_file`; handed to the codec's Encoder and Decoder. ``warnings``:
    one-line warnings about the key file (its mode), for the program to print.
    """

    def __init__(self, signer: Signer, verifier: Verifier, key_path=None, warnings=()):
        self.signer = signer
        self.verifier = verifier
        self.key_path = key_path
        self.warnings = list(warnings)

    def stats(self) -> dict:
        """The signing counters (for a program's stats).

        Returns
        -------
        dict
            Frames signed and verified, streams held and evicted, and the persists of both
            state files with their errors.
        """
        v = self.verifier
        return {"signed": self.signer.signed, "verified": v.accepted, "streams": len(v.streams),
                "streams_evicted": v.evicted, "timestamp_persists": self.signer.clock.persists,
                "timestamp_persist_errors": self.signer.clock.persist_errors,
                "stream_persists": v.persists, "stream_persist_errors": v.persist_errors}

    def close(self) -> None:
        """Close both halves (their state files written)."""
        self.signer.close()
        self.verifier.close()


def from_key_file(path, sysid: int, compid: int, link_id: int = 0, state_path=None,
                  unsigned_ok=(), reserved=(), rx_state_path=None) -> Signing:
    """Signer + verifier from a key file, for the program ``sysid``/``compid``.

    The sender's timestamp state is at ``state_path`` (default :func:`default_state_path`), the
    verifier's stream table at ``rx_state_path`` (default :func:`default_rx_state_path`);
    ``reserved``: identities whose streams no flood can evict (the programs pass
    :data:`RESERVED_IDENTITIES`). Raises :class:`SigningKeyError` with a clear message; a key
    file its group or others may read or write is a line in ``Signing.warnings``.

    Parameters
    ----------
    path : str or Path
        The key file.
    sysid, compid : int
        The program's identity.
    link_id : int
        The link id its frames carry.
    state_path, rx_state_path : str or Path, optional
        The sender's timestamp state and the verifier's stream table.
    unsigned_ok : iterable of int
        Message ids accepted unsigned.
    reserved : iterable of (int, int)
        Identities whose streams are never evicted.

    Returns
    -------
    Signing
        The signer and the verifier.

    Raises
    ------
    SigningKeyError
        The key file is missing, unreadable, not a regular file or of the wrong size.
    """
    warned: list = []
    key = load_key(path, on_warning=warned.append)
    sp = default_state_path(path, sysid, compid, link_id) if state_path is None else state_path
    rp = default_rx_state_path(path, sysid, compid) if rx_state_path is None else rx_state_path
    clock = TimestampClock(sp)
    verifier = Verifier(key, unsigned_ok, reserved=reserved, state_path=rp)
    return Signing(Signer(key, link_id, clock), verifier, key_path=path, warnings=warned)

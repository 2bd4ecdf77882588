"""The MAVLink 2 decoder: datagrams in, typed and validated samples out, drops counted.

No sockets, no clock (h11 style). The link hands :meth:`Decoder.decode` one UDP datagram at a
time; the decoder frames it itself, so a bad datagram can never cost the next one (pymavlink's
stream parser would carry a corrupted length byte over into the following frames,
docs/DESIGN.md section 3). Every frame is checked, in this order, before any logic sees it:

1. framing: magic byte, header, incompat flags, length inside the datagram;
2. the message id is known to the common dialect;
3. the source (sysid, compid) is on the allow-list for that message id;
4. the message id is one the caller wants (else ``ignored``, no further work);
5. CRC (with the message's crc_extra);
5a. with a signing :class:`~mavaug.mavlink.codec.signing.Verifier`: the signature, then the
    timestamp (unsigned, MAVLink 1, wrong-key and replayed frames are dropped here, and
    nothing about a frame is remembered before its signature checked out);
5b. payload length no longer than the message;
6. pymavlink decodes the payload;
7. field validation: finite numbers, physical ranges, unit quaternions, and time stamps that do
   not go backwards per (source, message id).

Each failure drops the frame and counts it under one reason in :attr:`Decoder.drops`
(a ``collections.Counter``, reason -> count; the reasons are the ``DROP_*`` constants). A
framing failure drops the rest of its datagram, because its frame boundaries can no longer be
trusted; everything else drops one frame.

The framing is :mod:`mavaug.mavlink.codec.framing`, the allow-list
:mod:`mavaug.mavlink.codec.identities`, the field validation :mod:`mavaug.mavlink.codec.converters`.

The per-tick messages (the ids of :data:`~mavaug.mavlink.codec.converters.FAST_CONVERTERS`) take a
fast path with the same checks in the same order: one CRC call over bytes ending in the
precomputed ``crc_extra`` byte, pymavlink's payload struct unpacked straight into the sample (no
pymavlink message object). ``Decoder(..., fast=False)`` decodes every message the generic way,
through pymavlink's message objects and :data:`~mavaug.mavlink.codec.converters.CONVERTERS`; both
give the same samples and the same drops.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from typing import NamedTuple

from mavaug.mavlink import mavlink2 as _m
from mavaug.mavlink.codec import signing as _signing
from mavaug.mavlink.codec.converters import CONVERTERS, FAST_CONVERTERS, InvalidField
from mavaug.mavlink.codec.framing import (CRC, HEADER_V1, HEADER_V2, IFLAG_SIGNED, SIGNATURE_LEN,
                                          V1_MAGIC, V2_MAGIC, crc16, crc16_seeded)
from mavaug.mavlink.codec.identities import AllowList

#: this many consecutive backwards time stamps from one source, each above the one before (a
#: clock that started again), are taken as a restart of that source, and re-based
TIME_REBASE_AFTER = 25

# Drop reasons
DROP_BAD_MAGIC = "bad_magic"
DROP_TRUNCATED = "truncated"
DROP_BAD_INCOMPAT = "bad_incompat_flags"
DROP_UNKNOWN_ID = "unknown_id"
DROP_SOURCE = "source_not_allowed"
DROP_BAD_CRC = "bad_crc"
DROP_BAD_LENGTH = "bad_length"
DROP_DECODE = "decode_error"
DROP_FIELD = "invalid_field"
DROP_TIME = "time_backwards"
#: the rest of a datagram past :attr:`Decoder.max_frames` frames (one count per datagram)
DROP_BUDGET = "datagram_budget"
DROP_REASONS = (DROP_BAD_MAGIC, DROP_TRUNCATED, DROP_BAD_INCOMPAT, DROP_UNKNOWN_ID, DROP_SOURCE,
                DROP_BAD_CRC, DROP_BAD_LENGTH, DROP_DECODE, DROP_FIELD, DROP_TIME, DROP_BUDGET)
#: frames looked at in one datagram: a tick's datagram holds about 5, the companion's answer
#: with its telemetry under 20, pymavlink and the ground stations send one message a datagram;
#: a 64 KB datagram can hold 2,800 HEARTBEATs, and each costs a CRC (and a SHA-256 if signed)
MAX_FRAMES_PER_DATAGRAM = 64
# with a signing key (mavaug.mavlink.codec.signing): unsigned, unsigned_mavlink1, bad_signature,
# replay, old_timestamp
DROP_REASONS_SIGNING = _signing.DROP_REASONS

#: message ids whose time stamp must not go backwards per source, and the field that holds it
_TIMED = {
    _m.MAVLINK_MSG_ID_HIGHRES_IMU: "time_usec",
    _m.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET: "time_usec",
    _m.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: "time_usec",
    _m.MAVLINK_MSG_ID_ATTITUDE: "time_boot_ms",
    _m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: "time_boot_ms",
}


class _Hot(NamedTuple):
    """A wanted per-tick message type, precomputed: the CRC seed as one byte, the payload size,
    pymavlink's payload struct's ``unpack``, the fast converter, the time field (or None)."""

    extra: bytes
    size: int
    unpack: object
    convert: object
    time_field: str | None


def _hot_table(wanted) -> dict:
    out = {}
    for msgid, conv in FAST_CONVERTERS.items():
        if msgid in wanted:
            mt = _m.mavlink_map[msgid]
            out[msgid] = _Hot(bytes((mt.crc_extra,)), mt.unpacker.size, mt.unpacker.unpack, conv,
                              _TIMED.get(msgid))
    return out


_LAYOUTS: dict = {}


def _layout(msgtype):
    """How to turn the wire-ordered struct tuple into the constructor's definition-ordered
    arguments: per definition field, (wire offset, length, is_array). Same rule as pymavlink's
    ``MAVLink.decode``; cached per message type."""
    lay = _LAYOUTS.get(msgtype)
    if lay is None:
        lens = msgtype.lengths
        offsets = [sum(lens[:j]) for j in range(len(lens))]
        lay = tuple((offsets[o], lens[o]) for o in msgtype.orders)
        lay = (sum(lens) == len(lens), lay)
        _LAYOUTS[msgtype] = lay
    return lay


def _payload_to_message(msgtype, frame, hlen: int, plen: int):
    """A pymavlink message object from a CRC-checked frame: pymavlink's own decode without its
    header re-parse, second CRC and signing side effects (MAVLink 2 zero-truncation restored)."""
    up = msgtype.unpacker
    size = up.size
    payload = bytes(frame[hlen:hlen + plen])
    if plen < size:
        payload += bytes(size - plen)
    t = up.unpack(payload)
    flat, lay = _layout(msgtype)
    if flat:
        args = [t[off] for off, _ in lay]
    else:
        args = []
        for off, ln in lay:
            f = t[off]
            args.append(f if (ln == 1 or isinstance(f, bytes)) else list(t[off:off + ln]))
    for k, a in enumerate(args):
        if isinstance(a, bytes):
            args[k] = a.rstrip(b"\x00")
    return msgtype(*args)


class Decoder:
    """Per-datagram MAVLink framing, allow-list, CRC, decoding and validation.

    Parameters
    ----------
    allow : AllowList
        Which sources may send which message ids.
    wanted : iterable of int, optional
        Message ids to decode into typed samples (default: every id in :data:`CONVERTERS`).
        Other known ids from allowed sources are counted in :attr:`ignored` and skipped.
    max_frames : int
        Frames looked at per datagram; the rest of a longer datagram is dropped unread (counted
        once as ``datagram_budget``), so one datagram costs a bounded amount of work.
    fast : bool
        Decode the per-tick messages on the fast path (default); False: every message the
        generic way (the reference the fast path is tested against).

    Attributes
    ----------
    drops : collections.Counter
        reason -> frames (or datagram remainders) dropped.
    ignored : int
        Valid-looking frames of ids nobody asked for.
    accepted : int
        Samples returned.
    datagrams : int
        Datagrams seen.
    mavlink1 : int
        MAVLink 1 frames accepted.
    """

    def __init__(self, allow: AllowList, wanted: Iterable[int] | None = None, verifier=None,
                 max_frames: int = MAX_FRAMES_PER_DATAGRAM, fast: bool = True):
        self.allow = allow
        self.max_frames = max_frames
        self.verifier = verifier  # codec.signing.Verifier, or None: no signing policy
        self.wanted = frozenset(CONVERTERS if wanted is None else wanted)
        unknown = self.wanted - set(CONVERTERS)
        if unknown:
            raise ValueError(f"no converter for message ids {sorted(unknown)}")
        self._hot = _hot_table(self.wanted) if fast else {}
        self.drops: Counter = Counter()
        self.ignored = 0
        self.accepted = 0
        self.datagrams = 0
        self.mavlink1 = 0
        self.rebased = 0
        self._last_time: dict = {}
        self._backwards: dict = {}

    def drop_total(self) -> int:
        """Frames dropped so far, every reason together.

        Returns
        -------
        int
            The sum of ``drops``.
        """
        return sum(self.drops.values())

    def decode(self, datagram: bytes, with_frames: bool = False) -> list:
        """Every valid, wanted sample in one datagram, in order.

        This is the framing (check 1 of the module docstring); each frame then goes to
        :meth:`_fast` (a wanted per-tick message) or :meth:`_generic` (checks 2-7).

        Parameters
        ----------
        datagram : bytes
            One UDP datagram: MAVLink 1 or 2 frames back to back.
        with_frames : bool
            Items as ``(sample, frame_bytes)`` pairs, so a router can forward a frame unchanged
            (keeping its sender's identity and signature).

        Returns
        -------
        list
            The samples (or pairs), in the datagram's order; drops counted in :attr:`drops`.
        """
        self.datagrams += 1
        if type(datagram) is not bytes:
            datagram = bytes(datagram)
        out = []
        n = len(datagram)
        i = 0
        drops = self.drops
        budget = self.max_frames
        hot_table = self._hot
        allows = self.allow.allows
        known, wanted = _m.mavlink_map, self.wanted
        while i < n:
            if budget == 0:
                drops[DROP_BUDGET] += 1
                return out
            budget -= 1
            magic = datagram[i]
            if magic == V2_MAGIC:
                if n - i < 12:
                    drops[DROP_TRUNCATED] += 1
                    return out
                (_, plen, incompat, _compat, _seq, sysid, compid, idlo,
                 idhi) = HEADER_V2.unpack_from(datagram, i)
                if incompat & ~IFLAG_SIGNED:
                    drops[DROP_BAD_INCOMPAT] += 1
                    return out
                hlen = 10
                msgid = idlo | (idhi << 16)
                flen = hlen + plen + 2 + (SIGNATURE_LEN if incompat & IFLAG_SIGNED else 0)
            elif magic == V1_MAGIC:
                if n - i < 8:
                    drops[DROP_TRUNCATED] += 1
                    return out
                _, plen, _seq, sysid, compid, msgid = HEADER_V1.unpack_from(datagram, i)
                hlen = 6
                flen = hlen + plen + 2
                incompat = 0
            else:
                drops[DROP_BAD_MAGIC] += 1
                return out
            if i + flen > n:
                drops[DROP_TRUNCATED] += 1
                return out
            start = i
            i += flen
            hot = hot_table.get(msgid)
            if hot is not None:
                item = self._fast(hot, datagram, start, i, magic, hlen, plen, msgid, sysid,
                                  compid, incompat, with_frames)
            elif msgid not in wanted and msgid in known and allows(msgid, sysid, compid):
                self.ignored += 1   # known, allowed, not wanted: _generic's answer, inline
                continue
            else:
                item = self._generic(datagram, start, flen, magic, hlen, plen, msgid, sysid,
                                     compid, incompat, with_frames)
            if item is not None:
                out.append(item)
        return out

    def _fast(self, hot: _Hot, datagram: bytes, start: int, end: int, magic: int, hlen: int,
              plen: int, msgid: int, sysid: int, compid: int, incompat: int, with_frames: bool):
        """Checks 3-7 of one framed wanted per-tick message (``datagram[start:end]``), in the
        generic order, with ``hot``'s precomputed CRC seed, struct and converter; the item, or
        None (counted)."""
        drops = self.drops
        if not self.allow.allows(msgid, sysid, compid):
            drops[DROP_SOURCE] += 1
            return None
        frame = datagram[start:end]
        crc_end = hlen + plen
        if crc16_seeded(frame[1:crc_end] + hot.extra) != (frame[crc_end]
                                                           | frame[crc_end + 1] << 8):
            drops[DROP_BAD_CRC] += 1
            return None
        verifier = self.verifier
        if verifier is not None:
            why = verifier.check(frame, magic == V2_MAGIC, incompat, msgid, sysid, compid, hlen,
                                 plen)
            if why is not None:
                drops[why] += 1
                return None
        size = hot.size
        if plen > size:
            drops[DROP_BAD_LENGTH] += 1
            return None
        payload = frame[hlen:crc_end]
        try:
            sample = hot.convert(sysid, compid, hot.unpack(
                payload if plen == size else payload + bytes(size - plen)))
        except InvalidField:
            drops[DROP_FIELD] += 1
            return None
        except Exception:  # the generic path's decode_error (a fast converter has none)
            drops[DROP_DECODE] += 1
            return None
        tfield = hot.time_field
        if tfield is not None:
            t = getattr(sample, tfield)
            key = (sysid, compid, msgid)
            last = self._last_time.get(key)
            if last is not None and t >= last and not self._backwards:
                self._last_time[key] = t       # _time_ok's common case, inline
            elif not self._time_ok(sysid, compid, msgid, t):
                drops[DROP_TIME] += 1
                return None
        if magic == V1_MAGIC:
            self.mavlink1 += 1
        self.accepted += 1
        return (sample, frame) if with_frames else sample

    def _generic(self, datagram, start, flen, magic, hlen, plen, msgid, sysid, compid, incompat,
                 with_frames):
        """Checks 2-7 of one framed message the generic way; the item, or None (counted)."""
        drops = self.drops
        msgtype = _m.mavlink_map.get(msgid)
        if msgtype is None:
            drops[DROP_UNKNOWN_ID] += 1
            return None
        if not self.allow.allows(msgid, sysid, compid):
            drops[DROP_SOURCE] += 1
            return None
        if msgid not in self.wanted:
            self.ignored += 1
            return None
        frame = datagram[start:start + flen]
        crc_end = hlen + plen
        crc = CRC.unpack_from(frame, crc_end)[0]
        if crc16(frame, crc_end, msgtype.crc_extra) != crc:
            drops[DROP_BAD_CRC] += 1
            return None
        if self.verifier is not None:
            why = self.verifier.check(frame, magic == V2_MAGIC, incompat, msgid, sysid, compid,
                                      hlen, plen)
            if why is not None:
                drops[why] += 1
                return None
        if plen > msgtype.unpacker.size:
            # pymavlink would silently cut a long payload
            drops[DROP_BAD_LENGTH] += 1
            return None
        try:
            msg = _payload_to_message(msgtype, frame, hlen, plen)
        except Exception:  # struct.error, UnicodeError, a constructor's TypeError ...
            drops[DROP_DECODE] += 1
            return None
        try:
            sample = CONVERTERS[msgid](sysid, compid, msg)
        except InvalidField:
            drops[DROP_FIELD] += 1
            return None
        except Exception:
            drops[DROP_DECODE] += 1
            return None
        tfield = _TIMED.get(msgid)
        if tfield is not None and not self._time_ok(sysid, compid, msgid,
                                                    getattr(sample, tfield)):
            drops[DROP_TIME] += 1
            return None
        if magic == V1_MAGIC:
            self.mavlink1 += 1
        self.accepted += 1
        return (sample, frame) if with_frames else sample

    def _time_ok(self, sysid, compid, msgid, t) -> bool:
        key = (sysid, compid, msgid)
        last = self._last_time.get(key)
        if last is None or t >= last:
            self._last_time[key] = t
            if self._backwards:
                self._backwards.pop(key, None)
            return True
        # a restarted source sends a new clock that runs forward again: only a run of
        # backwards stamps that increase among themselves counts towards a re-base (stray old
        # or random stamps, e.g. a flood, never re-base; any stamp that is not backwards ends
        # the run)
        k, prev = self._backwards.get(key, (0, None))
        k = k + 1 if prev is not None and t > prev else 1
        if k >= TIME_REBASE_AFTER:  # the source restarted its clock
            self._last_time[key] = t
            self._backwards.pop(key, None)
            self.rebased += 1
            return True
        self._backwards[key] = (k, t)
        return False

    def reset_time(self, sysid: int | None = None, compid: int | None = None) -> None:
        """Forget the time stamps seen (all, or those of one source): e.g. after a reconnect.

        Parameters
        ----------
        sysid : int, optional
            The source's system id (None: all sources).
        compid : int, optional
            Its component id (None: every component of ``sysid``).
        """
        if sysid is None:
            self._last_time.clear()
            self._backwards.clear()
            return
        for d in (self._last_time, self._backwards):
            for k in [k for k in d if k[0] == sysid and (compid is None or k[1] == compid)]:
                del d[k]

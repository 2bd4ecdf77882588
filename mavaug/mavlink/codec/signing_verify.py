"""The receiving half of MAVLink 2 signing: :class:`Verifier`, its stream table and the table's
state file (docs/DESIGN.md section 3; the rules in order are in :mod:`mavaug.mavlink.codec.signing`,
which re-exports every name here).

No sockets, no threads: the codec's decoder calls :meth:`Verifier.check` once per signed frame,
and the state file is written from there, at most about once per ``persist_s``.
"""

from __future__ import annotations

import bisect
import hashlib
import hmac
import struct
from collections import OrderedDict

from mavaug.mavlink.codec.identities import COMPANION, GCS, PLANT
from mavaug.mavlink.codec.signing_keys import (KEY_LEN, UNITS_PER_S, SigningKeyError,
                                               format_rx_state, parse_rx_state, read_state_file,
                                               wall_timestamp, write_state_file)

SIG_BLOCK_LEN = 13           # link_id 1 + timestamp 6 + signature 6
IFLAG_SIGNED = 0x01

# drop reasons (added to the codec's DROP_* reasons)
DROP_UNSIGNED = "unsigned"
DROP_UNSIGNED_V1 = "unsigned_mavlink1"
DROP_BAD_SIGNATURE = "bad_signature"
DROP_REPLAY = "replay"
DROP_OLD_STREAM = "old_timestamp"
DROP_FUTURE = "future_timestamp"
#: how far ahead of the receiver's wall clock a signed frame may be at all, s ("a few
#: seconds": a frame further ahead is dropped and moves no mark; the lockout it can cause)
MAX_FUTURE_S = 2.0
DROP_REASONS = (DROP_UNSIGNED, DROP_UNSIGNED_V1, DROP_BAD_SIGNATURE, DROP_REPLAY, DROP_OLD_STREAM,
                DROP_FUTURE)

#: the identities of the wire contract, whose streams a flood cannot evict: the plant, the
#: companion, the CLI tools' ground station, and ground stations of sysid 245 (any component)
RESERVED_IDENTITIES = (PLANT, COMPANION, GCS, (245, None))

_TS6 = struct.Struct("<IH")  # a 48-bit little-endian integer as low 32 + high 16 bits


# --------------------------------------------------------------------------------------------
# verifying

# a stream's state, a list changed in place on the hot path: the floor (every timestamp at or
# below it is refused), the ahead band (None, or the runs [lo, hi, lo, hi, ...] of accepted
# timestamps above the floor, sorted) and its highest timestamp (-1: none), when the next
# accepted timestamp must be persisted, whether the stream is reserved, and, for a stream loaded
# from the state file and not heard since, the floor it was loaded with and its mark (else -1)
_LAST, _BAND, _HI, _DUE, _PROT, _R0, _RM = range(7)
_NEVER = 1 << 62
_JOIN = UNITS_PER_S // 100   # ahead timestamps closer than 10 ms are one run of the band
_RUNS = 16                   # runs kept; beyond, the two closest are joined


class _Streams(dict):
    """(link_id, sysid, compid) -> stream state. Assigning a timestamp (how a test primes a
    stream as heard) makes an unreserved stream whose floor is that timestamp."""

    def __setitem__(self, key, value):
        if not isinstance(value, list):
            v = self.owner
            value = [int(value), None, -1, v._due_new, False, -1, -1]
            v._lru[key] = None
        dict.__setitem__(self, key, value)


class Verifier:
    """Checks incoming frames against one key: verify first, then accept (module docstring).

    Timestamps ahead of the wall clock. A frame more than ``max_future_s`` (:data:`MAX_FUTURE_S`,
    2 s) ahead is refused (``future_timestamp``) and changes nothing: it moves no stream's mark,
    in memory or in the state file, so neither one frame at 2^48 - 1 nor a key holder's frame a
    minute ahead locks a genuine sender out, before or after a restart (after one, the ahead
    band folded into the persisted mark costs at most ``max_future_s``). The two ends' wall
    clocks must therefore agree within ``future_tolerance_s``, and at worst within
    ``max_future_s`` (docs/MAVLINK.md, "Signing and the clocks": NTP / chrony between
    machines; one clock on one host). A frame at most ``future_tolerance_s``
    (1 s) ahead is an ordinary frame: it raises its stream's floor, so one key holder's frame
    locks the genuine sender of that stream out for at most 1 s. A frame between the two is
    accepted but does not raise the floor: it goes into the stream's ahead band, runs of
    accepted timestamps that stay replays, while the frames around them (a genuine sender on the
    wall clock) go on being accepted, and a sender whose clock is up to ``max_future_s`` fast,
    or that restarted after a crash ahead of the clock (:class:`TimestampClock`'s reservation),
    keeps working. A genuine sender is refused only on timestamps the band covers: the key
    holder's own ones, gaps under 10 ms between them, and once there are more than 16 runs the
    smallest gaps between runs. So a few ahead frames cost it a frame at most, and at worst (a
    key holder who keeps sending ahead frames) it is refused until ``max_future_s`` after the
    last of them. The local clock is read about once per ``future_tolerance_s``. (A signer's
    crash reservation, :class:`~mavaug.mavlink.codec.signing_keys.TimestampClock`'s ``reserve_s``,
    is 1 s, inside the tolerance, so a sender restarted after a crash is not refused.)

    Persistence (``state_path``, by :func:`from_key_file` ``KEY.rx-SYSID-COMPID``, JSON written
    atomically). It holds each stream's mark (the highest timestamp accepted on it; an ahead
    band is folded in), the floors of evicted streams, the newest mark, and whether the last run
    closed cleanly. It is written at start (fsynced, marked unclean), at :meth:`close` (marked
    clean, exact), and when an accepted frame's timestamp reaches its stream's persisted mark +
    ``persist_s`` (0.5 s; a stream not in the file: the newest mark + ``persist_s``): about
    two small writes a second while frames arrive (0.3 ms each), one integer comparison per
    frame. So every
    accepted frame the file lacks is less than ``persist_s`` above its stream's mark (or the
    newest mark), and after a crash the verifier refuses, per stream, everything up to its mark
    + ``persist_s`` and, on streams not in the file, up to the newest mark + ``persist_s``: no
    frame accepted before a crash is accepted after it, a command sent just before it included.
    The price: after a crash a genuine sender on the wall clock is refused until at most
    ``persist_s`` after the crash (less the restart time); a sender whose timestamps ran ahead
    (a fast clock, an ahead band) moves the newest mark, and new streams after a crash wait for
    it too. A write that fails during a run is counted (``persist_errors``) and retried; the
    crash guarantee then covers what was last written. Not fsynced during a run: against the
    process dying, not the machine. Two processes with one identity and key share the file:
    run one at a time.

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
    max_future_s, future_tolerance_s : float
        How far ahead of the wall clock a timestamp may be at all, and still raise its
        stream's floor, s.
    reserved : iterable of (sysid, compid or None)
        Identities (None: any component) whose first ``links_per_reserved`` streams are never
        evicted (a reserved identity's further streams are ordinary). Their evicted streams
        raise a floor of their own, so a flood of other streams cannot refuse their new ones.
    links_per_reserved : int
        Streams kept per reserved identity; all of them together must stay below max_streams.
    state_path : path, optional
        The state file (None: the table lives in memory only).
    persist_s : float
        The un-persisted window, s (see above).

    Attributes
    ----------
    streams : dict
        (link_id, sysid, compid) -> stream state (a list: the floor first, then the ahead band).
    accepted, evicted, persists, persist_errors : int
        Signed frames accepted, streams evicted, state files written, writes that failed.
    """

    def __init__(self, key: bytes, unsigned_ok=(), max_streams: int = 64,
                 new_stream_window_s: float = 60.0, wall=wall_timestamp, *,
                 max_future_s: float = None, future_tolerance_s: float = 1.0, reserved=(),
                 links_per_reserved: int = 4, state_path=None, persist_s: float = 0.5):
        if len(key) != KEY_LEN:
            raise SigningKeyError(f"a signing key has {KEY_LEN} bytes, not {len(key)}")
        if max_future_s is None:
            max_future_s = MAX_FUTURE_S
        if not 0 <= future_tolerance_s <= max_future_s:
            raise ValueError("need 0 <= future_tolerance_s <= max_future_s")
        self._key = key
        self.unsigned_ok = frozenset(unsigned_ok)
        self.max_streams = max_streams
        self.window = int(new_stream_window_s * UNITS_PER_S)
        self.max_future = int(max_future_s * UNITS_PER_S)
        self.tolerance = int(future_tolerance_s * UNITS_PER_S)
        self.persist_every = max(1, int(persist_s * UNITS_PER_S))
        self._wall = wall
        self._exact = {(int(s), int(c)) for s, c in reserved if c is not None}
        self._anycomp = {int(s) for s, c in reserved if c is None}
        self.links_per_reserved = links_per_reserved
        if (len(self._exact) + len(self._anycomp)) * links_per_reserved >= max_streams:
            raise ValueError("reserved streams must leave room in the table")
        self._floors = {p: -1 for p in [*self._exact, *((s, None) for s in self._anycomp)]}
        self._nprot = dict.fromkeys(self._floors, 0)
        self.streams = _Streams()
        self.streams.owner = self
        self._lru: OrderedDict = OrderedDict()  # the streams that may be evicted, oldest first
        self.floor = -1
        self.newest = -1
        self._cap = -1           # a past wall clock + tolerance: below it, no clock is read
        self.accepted = self.evicted = self.persists = self.persist_errors = 0
        #: frames whose signature was genuine, accepted or not (replays, stale or future
        #: timestamps): their source has the key, and is not garbage to the source gate
        self.authentic = 0
        self.state_path = state_path
        self._due_new = _NEVER
        if state_path is not None:
            self._load()
            self._persist(clean=False, strict=True)

    def _pattern(self, sysid: int, compid: int):
        if (sysid, compid) in self._exact:
            return (sysid, compid)
        return (sysid, None) if sysid in self._anycomp else None

    def _insert(self, key, state) -> None:
        pat = self._pattern(key[1], key[2])
        if pat is not None and self._nprot[pat] < self.links_per_reserved:
            self._nprot[pat] += 1
            state[_PROT] = True
        else:
            self._lru[key] = None
        dict.__setitem__(self.streams, key, state)

    def _raise_floor(self, key, ts: int) -> None:
        pat = self._pattern(key[1], key[2])
        if pat is None:
            self.floor = max(self.floor, ts)
        else:
            self._floors[pat] = max(self._floors[pat], ts)

    def check(self, frame, v2: bool, incompat: int, msgid: int, sysid: int, compid: int,
              hlen: int, plen: int) -> str | None:
        """None if the frame may be accepted (and its stream updated), else the drop reason.

        ``frame`` is the whole frame (CRC already checked); for a signed frame it ends with
        the 13-byte signature block.

        Parameters
        ----------
        frame : bytes-like
            The frame.
        v2 : bool
            A MAVLink 2 frame.
        incompat : int
            Its incompat flags.
        msgid, sysid, compid : int
            Its header's message id and sender.
        hlen, plen : int
            The header's and the payload's lengths, bytes.

        Returns
        -------
        str or None
            None, or one of the ``DROP_*`` reasons.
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
        self.authentic += 1
        lo, hi = _TS6.unpack_from(blk, 1)
        ts = lo | (hi << 32)
        key = (blk[0], sysid, compid)
        st = self.streams.get(key)
        if st is not None:
            if ts <= st[_LAST]:
                return DROP_REPLAY
            if ts > self._cap:
                now = self._wall()
                self._cap = now + self.tolerance
                if ts > now + self.max_future:
                    return DROP_FUTURE
            if st[_HI] < 0 and ts <= self._cap:
                st[_LAST] = ts
            elif self._band(st, ts):
                return DROP_REPLAY
            if not st[_PROT]:
                self._lru.move_to_end(key)
        else:
            st = self._new_stream(key, ts)
            if st.__class__ is str:
                return st
        self.accepted += 1
        if ts >= st[_DUE]:
            self._persist(clean=False)
            if ts >= st[_DUE]:  # the write failed: retry a little later, not every frame
                st[_DUE] = ts + self.persist_every // 4
        return None

    def _new_stream(self, key, ts: int):
        now = self._wall()
        self._cap = cap = now + self.tolerance
        if ts > now + self.max_future:
            return DROP_FUTURE
        pat = self._pattern(key[1], key[2])
        floor = self.floor if pat is None else self._floors[pat]
        if ts <= floor or ts + self.window < now:
            return DROP_OLD_STREAM
        if len(self.streams) >= self.max_streams and self._lru:
            old, _ = self._lru.popitem(last=False)
            ost = dict.pop(self.streams, old)
            self.evicted += 1
            self._raise_floor(old, max(ost[_LAST], ost[_HI]))
        if ts <= cap:
            st = [ts, None, -1, self._due_new, False, -1, -1]
        else:   # a new stream ahead of the clock: frames below it, down to the window, go on
            st = [max(floor, now - self.window), [ts, ts], ts, self._due_new, False, -1, -1]
        self._insert(key, st)
        return st

    def _band(self, st, ts: int) -> bool:
        """A timestamp above the floor of a stream with an ahead band, or itself ahead of the
        tolerance: True if it is one the band holds (a replay), else it is taken in."""
        band = st[_BAND]
        if ts <= self._cap:   # an ordinary timestamp: it raises the floor past the runs below
            while band:
                if ts < band[0]:
                    break
                if ts <= band[1]:
                    return True
                del band[:2]
            st[_LAST] = ts
            if not band:
                st[_BAND], st[_HI] = None, -1
            return False
        if band is None:      # ahead: remembered in the band, the floor stays
            st[_BAND], st[_HI] = [ts, ts], ts
            return False
        i = bisect.bisect_right(band, ts)
        if i % 2 or (i and band[i - 1] == ts):
            return True
        if i and ts - band[i - 1] < _JOIN:
            band[i - 1] = ts
            if i < len(band) and band[i] - ts < _JOIN:
                del band[i - 1:i + 1]
        elif i < len(band) and band[i] - ts < _JOIN:
            band[i] = ts
        else:
            band[i:i] = (ts, ts)
            if len(band) > 2 * _RUNS:
                gaps = [band[j + 1] - band[j] for j in range(1, len(band) - 1, 2)]
                j = 2 * gaps.index(min(gaps)) + 1
                del band[j:j + 2]
        st[_HI] = band[-1]
        return False

    # -- persistence ------------------------------------------------------------------------

    def _load(self) -> None:
        text = read_state_file(self.state_path)
        if text is None:
            self._due_new = -1      # the first frame accepted is written at once
            return
        d = parse_rx_state(self.state_path, text)
        bump = 0 if d["clean"] else self.persist_every
        crash = d["newest"] + bump if bump else -1
        self.newest = d["newest"]
        self.floor = max(d["floor"], crash)
        for pat, f in d["floors"].items():  # an identity no longer reserved: the common floor
            if pat not in self._floors:
                self.floor = max(self.floor, f)
        for pat in self._floors:
            self._floors[pat] = max(d["floors"].get(pat, d["floor"]), crash)
        for key, f, mark in d["streams"]:
            floor = max(f, mark + bump)
            if len(self.streams) >= self.max_streams:
                self._raise_floor(key, floor)
                continue
            self._insert(key, [floor, None, -1, _NEVER, False, floor, mark])

    def _persist(self, clean: bool, strict: bool = False) -> bool:
        rows, newest = [], self.newest
        order = [k for k, st in self.streams.items() if st[_PROT]] + list(self._lru)
        streams = self.streams
        for k in order:
            st = streams[k]
            if st[_R0] >= 0 and st[_LAST] == st[_R0] and st[_HI] < 0:
                f, mark = st[_R0], st[_RM]   # not heard since it was loaded
            else:
                f = mark = max(st[_LAST], st[_HI])
            rows.append((k, f, mark))
            newest = max(newest, mark)
        text = format_rx_state(clean, newest, self.floor, self._floors.items(), rows)
        if not write_state_file(self.state_path, text, strict):
            self.persist_errors += 1
            return False
        self.persists += 1
        self.newest = newest
        p = self.persist_every
        for k, f, mark in rows:
            st = streams[k]
            st[_DUE] = mark + p
            if f == mark:
                st[_R0] = st[_RM] = -1
        self._due_new = newest + p
        return True

    def close(self) -> None:
        """Write the stream table exactly, marked clean (the next run refuses what this one
        accepted, and nothing more)."""
        if self.state_path is not None:
            self._persist(clean=True)

    def __repr__(self) -> str:  # never show the key
        return (f"Verifier(streams={len(self.streams)}, accepted={self.accepted}, "
                f"unsigned_ok={sorted(self.unsigned_ok)})")

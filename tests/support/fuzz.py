"""Hostile datagrams for tests and benchmarks: each one something the codec must drop.

No sockets (bytes out). :class:`Hostile` makes datagrams aimed at one of the two programs
(``"plant"``: what sitl-plant reads; ``"companion"``: what ``mavaug connect`` reads), in the
categories below:

=================  =========================================================================
category           what
=================  =========================================================================
random_bytes       1..280 random bytes (a third start with the MAVLink 2 magic, a sixth with 1's)
truncated          a valid frame cut short
bad_crc            a valid frame with payload or CRC bits flipped
bad_length         CRC-valid frames whose payload is longer than the message, or whose length
                   byte promises more bytes than the datagram has
unknown_id         CRC-valid frames with a message id the common dialect does not have
bad_incompat       CRC-valid frames with incompat flags other than "signed"
wrong_source       valid messages (valid fields) from a sysid/compid the target does not allow
bad_fields         messages from an allowed source with NaN, inf or out-of-range fields, a
                   group other than 0, or a time stamp behind the run's (``past_us``)
rejected_values    messages that decode but that the consumer must refuse: PARAM_SET outside
                   a parameter's range, not finite, or of a read-only / unknown name (plant),
                   an engage command whose param1 is not 0 or 1 (companion)
=================  =========================================================================

With a signing key (``key``) there are more, all from allowed sources with valid fields:
``unsigned`` (would be accepted without a key), ``mavlink1``, ``wrong_key`` (signed with
another key), ``forged_future`` (a made-up signature with a far-future timestamp),
``forged_streams`` (made-up signatures on random link ids), and ``replay`` (genuine signed
frames recorded earlier, given as ``recorded``).

:func:`expected_drops` (from :mod:`support.fuzz_targets`, re-exported here with the targets'
wanted ids and :func:`target_decoder`) runs the datagrams through a reference
:class:`~mavaug.mavlink.codec.Decoder` set up like the target's, so a test can demand that the
target counted exactly those drops, reason by reason.

A shorter payload than the message is *legal* MAVLink 2 (trailing zeros are cut), so frames
from allowed sources are never shortened: that would be a valid message, not a hostile one.
"""

from __future__ import annotations

import math
import random
import struct
from collections import Counter

from mavaug.mavlink import codec
from mavaug.mavlink.codec import signing
from mavaug.mavlink import mavlink2

from .fuzz_targets import (COMPANION_WANTED, GROUND, PLANT_WANTED, TARGETS,  # noqa: F401
                           expected_drops, target_decoder)

CATEGORIES = ("random_bytes", "truncated", "bad_crc", "bad_length", "unknown_id", "bad_incompat",
              "wrong_source", "bad_fields", "rejected_values")
SIGNING_CATEGORIES = ("unsigned", "mavlink1", "wrong_key", "forged_future", "forged_streams",
                      "replay")

_H2 = struct.Struct("<BBBBBBBHB")
NAN, INF = float("nan"), float("inf")


def _crc_frame(msgid: int, payload: bytes, sysid: int, compid: int, crc_extra: int,
               incompat: int = 0, seq: int = 0, plen: int | None = None) -> bytes:
    n = len(payload) if plen is None else plen
    body = _H2.pack(0xFD, n, incompat, 0, seq, sysid, compid, msgid & 0xFFFF, msgid >> 16) + payload
    return body + struct.pack("<H", codec.crc16(body, len(body), crc_extra))


def _split(frame: bytes):
    """(msgid, sysid, compid, payload) of an unsigned MAVLink 2 frame."""
    _, plen, _, _, _, sysid, compid, lo, hi = _H2.unpack_from(frame, 0)
    return lo | (hi << 16), sysid, compid, frame[10:10 + plen]


class Hostile:
    """Hostile datagrams for one target.

    Parameters
    ----------
    target : "plant" or "companion"
    seed : int
        Everything is drawn from ``random.Random(seed)``: the same seed, the same datagrams.
    past_us : int
        Time stamps below this (vehicle time, us) are behind the run when the flood starts.
    key : bytes, optional
        The run's signing key: enables :data:`SIGNING_CATEGORIES` (``wrong_key`` signs with a
        key derived from it). Frames of the other categories stay unsigned: a flooder
        without the key cannot do better, and a target with the key drops them as unsigned
        where they would otherwise have passed its earlier checks.
    recorded : list of bytes, optional
        Genuine signed frames captured earlier (for ``replay``).
    """

    def __init__(self, target: str, seed: int = 0, past_us: int = 100_000, key: bytes | None = None,
                 recorded=()):
        if target not in TARGETS:
            raise ValueError(f"target {target!r}: expected one of {TARGETS}")
        self.target = target
        self.rng = random.Random(seed)
        self.past_us = past_us
        self.key = key
        self.recorded = list(recorded)
        self._seq = 0
        # the identities the target believes, and some it does not
        if target == "plant":
            self.allowed = [codec.COMPANION, codec.GCS, (245, 190)]
        else:
            self.allowed = [codec.PLANT, codec.GCS, (245, 190)]
        if key is not None:
            wrong = bytes(b ^ 0x5A for b in key)
            self._wrong = signing.Signer(wrong, link_id=0, clock=signing.TimestampClock(None))
        self.made = Counter()

    # -- helpers --------------------------------------------------------------------------
    def _enc(self, ident) -> codec.Encoder:
        e = codec.Encoder(*ident)
        e._mav.seq = self._seq = (self._seq + 1) & 0xFF
        return e


    def _f32(self) -> float:
        r = self.rng
        return r.uniform(-0.2, 0.2)

    def valid_frame(self, source=None) -> bytes:
        """A valid, unsigned, plausible frame of a message the target reads, from ``source``
        (default its natural sender)."""
        r = self.rng
        if self.target == "plant":
            kind = r.choice(("set_act", "set_act", "param_set", "param_read", "heartbeat",
                             "debug"))
            src = source or (codec.COMPANION if kind in ("set_act", "heartbeat", "debug")
                             else codec.GCS)
            e = self._enc(src)
            if kind == "set_act":
                return e.set_actuator_control_target(r.randrange(1 << 40),
                                                     (self._f32(), self._f32(), self._f32()))
            if kind == "param_set":
                return e.param_set(codec.PLANT, r.choice(("MAVAUG_D2", "MAVAUG_LOAD3")), 0.0)
            if kind == "param_read":
                return e.param_request_read(codec.PLANT, "TRQ_LIM_P")
            if kind == "heartbeat":
                return e.heartbeat(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                                   mavlink2.MAV_AUTOPILOT_INVALID)
            return e.debug_vect("sigma", r.randrange(1 << 40), (0.0, 0.1, 0.0))
        kind = r.choice(("imu", "imu", "act", "act", "att", "param_value", "heartbeat", "cmd"))
        src = source or (codec.GCS if kind == "cmd" else codec.PLANT)
        e = self._enc(src)
        t = r.randrange(1 << 40)
        if kind == "imu":
            return e.highres_imu(t, (self._f32(), self._f32(), self._f32()), (0.0, 0.0, -9.81))
        if kind == "act":
            return e.actuator_control_target(t, (self._f32(), self._f32(), self._f32()), 0.25)
        if kind == "att":
            return e.attitude(t // 1000, (0.0, self._f32(), 0.0), (0.0, 0.0, 0.0))
        if kind == "param_value":
            return e.param_value("TRQ_LIM_P", 2.0, mavlink2.MAV_PARAM_TYPE_REAL32, 20, 5)
        if kind == "heartbeat":
            return e.heartbeat(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_GENERIC)
        return e.command_long(codec.COMPANION, codec.CMD_MAVAUG_ENGAGE, (1.0,))

    def _wrong_identity(self):
        r = self.rng
        while True:
            if r.random() < 0.5:
                ident = (r.randrange(256), r.randrange(256))
            else:
                ident = (1, r.randrange(256))  # the vehicle's system, another component
            allowed = codec.plant_allow_list(ground=GROUND) if self.target == "plant" \
                else codec.companion_allow_list(ground=GROUND)
            # wrong for every message id the target reads
            ids = PLANT_WANTED if self.target == "plant" else COMPANION_WANTED
            if not any(allowed.allows(i, *ident) for i in ids):
                return ident

    # -- categories -----------------------------------------------------------------------
    def random_bytes(self) -> bytes:
        r = self.rng
        n = r.randint(1, 280)
        b = bytearray(r.getrandbits(8) for _ in range(n))
        u = r.random()
        if u < 1 / 3:
            b[0] = 0xFD
        elif u < 0.5:
            b[0] = 0xFE
        return bytes(b)

    def truncated(self) -> bytes:
        f = (self.valid_frame())
        return f[:self.rng.randint(1, len(f) - 1)]

    def bad_crc(self) -> bytes:
        f = bytearray(self.valid_frame())
        # flip bits in the payload or the CRC (not the header: that is another category)
        end = len(f)
        i = self.rng.randrange(10, end)
        f[i] ^= 1 << self.rng.randrange(8)
        return bytes(f)

    def bad_length(self) -> bytes:
        r = self.rng
        msgid, sysid, compid, payload = _split(self.valid_frame())
        mt = mavlink2.mavlink_map[msgid]
        if r.random() < 0.7:  # CRC-valid, longer than the message can be
            size = mt.unpacker.size
            extra = r.randint(1, max(1, min(40, 255 - size)))
            full = payload + bytes(size - len(payload))
            p = full + bytes(r.getrandbits(8) | 1 for _ in range(extra))
            return _crc_frame(msgid, p, sysid, compid, mt.crc_extra)
        # CRC-valid, but the length byte says more than the datagram holds
        f = _crc_frame(msgid, payload, sysid, compid, mt.crc_extra)
        f = bytearray(f)
        f[1] = min(255, f[1] + r.randint(3, 60))
        return bytes(f)

    def unknown_id(self) -> bytes:
        r = self.rng
        while True:
            msgid = r.randrange(1 << 24)
            if msgid not in mavlink2.mavlink_map:
                break
        p = bytes(r.getrandbits(8) for _ in range(r.randint(1, 60)))
        sysid, compid = r.choice(self.allowed) if r.random() < 0.5 else (r.randrange(256),
                                                                           r.randrange(256))
        return _crc_frame(msgid, p, sysid, compid, r.randrange(256))

    def bad_incompat(self) -> bytes:
        r = self.rng
        msgid, sysid, compid, payload = _split(self.valid_frame())
        flags = r.randrange(2, 256)
        return _crc_frame(msgid, payload, sysid, compid, mavlink2.mavlink_map[msgid].crc_extra,
                          incompat=flags & ~signing.IFLAG_SIGNED | (1 << r.randrange(1, 8)))

    def wrong_source(self) -> bytes:
        return (self.valid_frame(self._wrong_identity()))

    def bad_fields(self) -> bytes:
        """A message from the allowed source with one bad field (built with pymavlink: our own
        encoder refuses to write such values)."""
        r = self.rng
        bad = r.choice((NAN, INF, -INF, 1.0e9, -1.0e9))
        past = r.randrange(0, self.past_us)
        mav = mavlink2.MAVLink(None, 0, 0)
        if self.target == "plant":
            kind = r.choice(("set_act", "set_act", "set_act", "param_set", "debug", "nvf"))
            if kind == "set_act":
                mav.srcSystem, mav.srcComponent = codec.COMPANION
                u = [0.0] * 8
                how = r.randrange(4)
                t = r.randrange(1 << 40)
                group = 0
                if how == 0:
                    u[r.randrange(3)] = bad
                elif how == 1:
                    u[r.randrange(3)] = r.choice((1.5, -1.5, 2.0, -100.0))
                elif how == 2:
                    group = r.randrange(1, 4)
                    u[0] = 0.1
                else:  # behind the run: a valid value with an old time stamp
                    t = past
                    u[1] = 0.1
                msg = mavlink2.MAVLink_set_actuator_control_target_message(t, group, 1, 1, u)
            elif kind == "param_set":
                # a non-finite PARAM_SET decodes (the vehicle refuses and answers it: see
                # rejected_values); the companion's answer to a routed read does not
                mav.srcSystem, mav.srcComponent = codec.COMPANION
                msg = mavlink2.MAVLink_param_value_message(b"MVG_K", r.choice((NAN, INF, -INF)),
                                                           mavlink2.MAV_PARAM_TYPE_REAL32, 1, 0)
            elif kind == "debug":
                mav.srcSystem, mav.srcComponent = codec.COMPANION
                msg = mavlink2.MAVLink_debug_vect_message(b"sigma", 1, 0.0, r.choice((NAN, INF)),
                                                          0.0)
            else:
                mav.srcSystem, mav.srcComponent = codec.COMPANION
                msg = mavlink2.MAVLink_named_value_float_message(1, b"mvg_gain",
                                                                 r.choice((NAN, -INF)))
        else:
            mav.srcSystem, mav.srcComponent = codec.PLANT
            kind = r.choice(("imu", "imu", "act", "act", "att", "param_value"))
            t = r.randrange(1 << 40)
            if kind == "imu":
                g = [0.0, 0.0, 0.0]
                a = [0.0, 0.0, -9.81]
                how = r.randrange(4)
                if how == 0:
                    g[r.randrange(3)] = bad
                elif how == 1:
                    g[r.randrange(3)] = r.choice((60.0, -1.0e3, NAN))
                elif how == 2:
                    a[r.randrange(3)] = r.choice((NAN, INF, 5.0e3))
                else:
                    t = past
                msg = mavlink2.MAVLink_highres_imu_message(t, *a, *g, 0, 0, 0, 0, 0, 0, 0, 0b111111,
                                                           0)
            elif kind == "act":
                u = [0.0] * 8
                how = r.randrange(4)
                group = 0
                if how == 0:
                    u[r.randrange(3)] = bad
                elif how == 1:
                    u[r.randrange(3)] = r.choice((1.01, -3.0, 50.0))
                elif how == 2:
                    group = r.randrange(1, 4)
                else:
                    t = past
                msg = mavlink2.MAVLink_actuator_control_target_message(t, group, u)
            elif kind == "att":
                e = [0.0, 0.0, 0.0]
                rates = [0.0, 0.0, 0.0]
                how = r.randrange(4)
                ms = t // 1000 & 0xFFFFFFFF
                if how == 0:
                    e[r.randrange(3)] = bad
                elif how == 1:  # roll or yaw beyond pi, pitch beyond pi/2
                    k = r.randrange(3)
                    e[k] = r.choice((2.0, -1.7)) if k == 1 else r.choice((4.0, -3.5))
                elif how == 2:
                    rates[r.randrange(3)] = r.choice((NAN, 75.0))
                else:
                    ms = past // 1000
                msg = mavlink2.MAVLink_attitude_message(ms, *e, *rates)
            else:
                msg = mavlink2.MAVLink_param_value_message(b"TRQ_LIM_P", r.choice((NAN, INF, -INF)),
                                                           mavlink2.MAV_PARAM_TYPE_REAL32, 20, 5)
        mav.seq = self._seq = (self._seq + 1) & 0xFF
        return (msg.pack(mav))

    def rejected_values(self) -> bytes:
        r = self.rng
        if self.target == "plant":
            e = self._enc(codec.GCS)
            name, value = r.choice((("MAVAUG_D2", r.choice((250.0, -101.0, 1.0e30))),
                                    ("MAVAUG_LOAD3", r.choice((-5.0, 11.0))),
                                    ("SIM_ENGINE_MUL", 7.0), ("SIM_ENGINE_FAIL", 0.5),
                                    ("TRQ_LIM_P", 99.0), ("SIM_LOCKSTEP", 0.0),
                                    ("NO_SUCH_PARAM", 1.0), ("MAVAUG_D1", NAN)))
            if not math.isfinite(value):  # our encoder refuses it: pymavlink's own
                mav = mavlink2.MAVLink(None, *codec.GCS)
                mav.seq = self._seq = (self._seq + 1) & 0xFF
                return mavlink2.MAVLink_param_set_message(*codec.PLANT, name.encode(), value,
                                                          mavlink2.MAV_PARAM_TYPE_REAL32).pack(mav)
            return (e.param_set(codec.PLANT, name, value))
        mav = mavlink2.MAVLink(None, *codec.GCS)
        mav.seq = self._seq = (self._seq + 1) & 0xFF
        p1 = r.choice((NAN, INF, 0.5, -1.0, 2.0))
        msg = mavlink2.MAVLink_command_long_message(*codec.COMPANION, codec.CMD_MAVAUG_ENGAGE, 0,
                                                    p1,
                                                    0, 0, 0, 0, 0, 0)
        return (msg.pack(mav))

    # -- signing categories ---------------------------------------------------------------
    def unsigned(self) -> bytes:
        return self.valid_frame()

    def mavlink1(self) -> bytes:
        msgid, sysid, compid, payload = _split(self.valid_frame())
        mt = mavlink2.mavlink_map[msgid]
        if msgid > 255:  # MAVLink 1 has 8-bit ids: use a HEARTBEAT / PARAM_SET instead
            e = self._enc(self.allowed[0])
            f = e.heartbeat(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID)
            msgid, sysid, compid, payload = _split(f)
            mt = mavlink2.mavlink_map[msgid]
        full = payload + bytes(mt.unpacker.size - len(payload))
        body = struct.pack("<BBBBBB", 0xFE, len(full), self._seq, sysid, compid, msgid) + full
        return body + struct.pack("<H", codec.crc16(body, len(body), mt.crc_extra))

    def wrong_key(self) -> bytes:
        f = self.valid_frame()
        return self._wrong.sign(f, mavlink2.mavlink_map[_split(f)[0]].crc_extra)

    def _forge(self, link_id: int, ts: int, source=None) -> bytes:
        f = self.valid_frame(source)
        msgid = _split(f)[0]
        signed = signing.sign_frame(f, mavlink2.mavlink_map[msgid].crc_extra, bytes(32), link_id,
                                    ts)
        # a made-up signature (random bytes): what a forger without the key can do
        return signed[:-6] + bytes(self.rng.getrandbits(8) for _ in range(6))

    def forged_future(self) -> bytes:
        """On the genuine sender's stream (its id, link 0): what would block it in pymavlink."""
        return self._forge(0, signing.MAX_TIMESTAMP - self.rng.randrange(1 << 20), self.allowed[0])

    def forged_streams(self) -> bytes:
        r = self.rng
        return self._forge(r.randrange(256), signing.wall_timestamp() + r.randrange(1 << 20))

    def replay(self) -> bytes:
        if not self.recorded:
            raise ValueError("replay needs recorded genuine frames")
        return self.rng.choice(self.recorded)

    def make(self, category: str) -> bytes:
        self.made[category] += 1
        return getattr(self, category)()

    def batch(self, n: int, categories=CATEGORIES, weights=None) -> list:
        """``n`` datagrams as ``(category, bytes)``, categories drawn with ``weights``."""
        cats = self.rng.choices(list(categories), weights=weights, k=n)
        return [(c, self.make(c)) for c in cats]


def finite(x) -> bool:
    return isinstance(x, float) and math.isfinite(x)

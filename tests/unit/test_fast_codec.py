"""The per-tick fast paths of the codec against the reference ones: the encoder's frames against
pymavlink's own ``pack`` (unsigned and signed, random finite values), and the fast decoder
against the generic one (``Decoder(fast=False)``: pymavlink message objects and the generic
converters) on valid frames, MAVLink 1 frames, signed frames and every drop path."""

from __future__ import annotations

import math
import random
import struct

import pytest
from support.fuzz import CATEGORIES, SIGNING_CATEGORIES, Hostile, target_decoder

from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.codec import signing

pytestmark = pytest.mark.unit

KEY = bytes(range(32))
HOT_IDS = (mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU, mavlink2.MAVLINK_MSG_ID_ATTITUDE,
           mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
           mavlink2.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET,
           mavlink2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET, mavlink2.MAVLINK_MSG_ID_DEBUG_VECT,
           mavlink2.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT)


def _f(r: random.Random, scale: float = 1.0) -> float:
    """A random finite value; often 0 (so trailing payload zeros get cut), sometimes huge."""
    k = r.random()
    if k < 0.25:
        return 0.0
    if k < 0.3:
        return r.choice((-1.0, 1.0)) * r.uniform(1e30, 3e38)
    return r.uniform(-scale, scale)


def _name(r: random.Random) -> str:
    return "".join(r.choice("abcdefghij_0123456789") for _ in range(r.randrange(0, 13)))


def _pair(r: random.Random):
    """(our call on an Encoder, the same message as a pymavlink message object)."""
    t_us, ms = r.randrange(1 << 63), r.randrange(1 << 34)
    kind = r.randrange(8)
    if kind == 0:
        g, a = [_f(r, 50) for _ in range(3)], [_f(r, 20) for _ in range(3)]
        return (lambda e: e.highres_imu(t_us, g, a),
                mavlink2.MAVLink_highres_imu_message(t_us, *a, *g, 0, 0, 0, 0, 0, 0, 0, 0b111111,
                                                     0))
    if kind == 1:
        eu, w = [_f(r, 3) for _ in range(3)], [_f(r, 5) for _ in range(3)]
        return (lambda e: e.attitude(ms, eu, w),
                mavlink2.MAVLink_attitude_message(ms & 0xFFFFFFFF, *eu, *w))
    if kind == 2:
        q, w = [_f(r) for _ in range(4)], [_f(r, 5) for _ in range(3)]
        return (lambda e: e.attitude_quaternion(ms, q, w),
                mavlink2.MAVLink_attitude_quaternion_message(ms & 0xFFFFFFFF, *q, *w, [0.0] * 4))
    if kind == 3:
        u, thr, a = [_f(r) for _ in range(3)], _f(r), [_f(r) for _ in range(3)]
        applied = r.choice((0, codec.APPLIED_COMPANION, codec.APPLIED_DROPPED))
        return (lambda e: e.actuator_control_target(t_us, u, thr, applied, a),
                mavlink2.MAVLink_actuator_control_target_message(t_us, 0, u + [thr] + a
                                                                 + [float(applied)]))
    if kind == 4:
        u = [r.choice((0.0, 1.0, -1.0, r.uniform(-1.0, 1.0))) for _ in range(3)]
        tgt, tr = (r.randrange(256), r.randrange(256)), r.random() < 0.5
        return (lambda e: e.set_actuator_control_target(t_us, u, tgt, tr),
                mavlink2.MAVLink_set_actuator_control_target_message(
                    t_us, 0, *tgt, u + [0.0] * 4 + [1.0 if tr else 0.0]))
    if kind == 5:
        xyz, nm = [_f(r) for _ in range(3)], _name(r)
        return (lambda e: e.debug_vect(nm, t_us, xyz),
                mavlink2.MAVLink_debug_vect_message(nm.encode()[:10], t_us, *xyz))
    if kind == 6:
        v, nm = _f(r), _name(r)
        return (lambda e: e.named_value_float(ms, nm, v),
                mavlink2.MAVLink_named_value_float_message(ms & 0xFFFFFFFF, nm.encode()[:10], v))
    pwm = [r.choice((0.0, r.uniform(900.0, 2100.0), 70000.0, -5.0)) for _ in range(4)]
    return (lambda e: e.servo_output_raw(t_us, pwm),
            mavlink2.MAVLink_servo_output_raw_message(t_us & 0xFFFFFFFF, 0, *[
                int(min(max(x, 0), 0xFFFF)) for x in pwm], 0, 0, 0, 0))


def test_the_fast_encoder_writes_pymavlinks_bytes_for_random_finite_values():
    r = random.Random(5)
    kinds = set()
    for _ in range(1500):
        ident = (r.randrange(256), r.randrange(256))
        enc = codec.Encoder(*ident)
        enc._mav.seq = r.randrange(256)
        ref = mavlink2.MAVLink(None, *ident)
        ref.seq = enc._mav.seq
        ours, msg = _pair(r)
        kinds.add(msg.get_type())
        assert ours(enc) == msg.pack(ref), msg.get_type()
        assert enc._mav.seq == (ref.seq + 1) & 0xFF
    assert len(kinds) == 8


def test_signed_fast_frames_are_pymavlinks_signed_frames():
    r = random.Random(6)
    for _ in range(300):
        link_id = r.randrange(256)
        enc = codec.Encoder(*codec.PLANT,
                            signer=signing.Signer(KEY, link_id, signing.TimestampClock(None)))
        ours, msg = _pair(r)
        frame = ours(enc)
        assert frame[2] & signing.IFLAG_SIGNED and frame[-13] == link_id
        lo, hi = struct.unpack_from("<IH", frame, len(frame) - 12)
        ref = mavlink2.MAVLink(None, *codec.PLANT)
        ref.signing.secret_key, ref.signing.link_id = KEY, link_id
        ref.signing.timestamp, ref.signing.sign_outgoing = lo | (hi << 32), True
        assert frame == msg.pack(ref), msg.get_type()


def test_the_encoder_still_refuses_non_finite_values_on_every_fast_path():
    enc = codec.Encoder(*codec.PLANT)
    nan, inf = float("nan"), float("inf")
    calls = [lambda v: enc.highres_imu(1, (0.0, v, 0.0), (0.0, 0.0, -9.8)),
             lambda v: enc.highres_imu(1, (0.0, 0.0, 0.0), (0.0, 0.0, v)),
             lambda v: enc.attitude(1, (v, 0.0, 0.0), (0.0, 0.0, 0.0)),
             lambda v: enc.attitude_quaternion(1, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, v)),
             lambda v: enc.actuator_control_target(1, (0.0, 0.0, 0.0), v),
             lambda v: enc.actuator_control_target(1, (0.0, 0.0, 0.0), 0.25, 2, (v, 0.0, 0.0)),
             lambda v: enc.set_actuator_control_target(1, (0.0, v, 0.0)),
             lambda v: enc.debug_vect("x", 1, (0.0, 0.0, v)),
             lambda v: enc.named_value_float(1, "x", v)]
    for call in calls:
        for v in (nan, inf, -inf):
            with pytest.raises(codec.CodecError, match="non-finite"):
                call(v)
    # finite values whose sum overflows a double are not refused as non-finite: they fail
    # where they always did, in the float32 packing
    with pytest.raises(OverflowError):
        enc.attitude(1, (1e308, 1e308, 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(codec.CodecError, match="outside"):
        enc.set_actuator_control_target(1, (0.0, 1.5, 0.0))
    assert enc.frames == 0   # nothing refused was numbered


def _same(fast, slow, datagrams):
    """Feed both decoders; every output and every counter must agree."""
    for d in datagrams:
        a, b = fast.decode(d, with_frames=True), slow.decode(d, with_frames=True)
        assert repr(a) == repr(b), d.hex()
    for k in ("accepted", "ignored", "datagrams", "mavlink1", "rebased"):
        assert getattr(fast, k) == getattr(slow, k), k
    assert dict(fast.drops) == dict(slow.drops)
    assert fast._last_time == slow._last_time


def _decoders(target, signed=False):
    ver = (lambda: signing.Verifier(KEY, unsigned_ok=())) if signed else (lambda: None)
    fast = target_decoder(target, ver())
    slow = target_decoder(target, ver())
    slow.__init__(slow.allow, slow.wanted, slow.verifier, fast=False)
    assert set(fast._hot) == set(fast.wanted) & set(codec.FAST_CONVERTERS) and fast._hot
    assert slow._hot == {}
    return fast, slow


@pytest.mark.parametrize("target", ["plant", "companion"])
def test_fast_and_generic_decoders_agree_on_hostile_and_valid_datagrams(target):
    fast, slow = _decoders(target)
    h = Hostile(target, seed=3)
    data = [d for _, d in h.batch(1500, CATEGORIES)]
    data += [h.valid_frame() for _ in range(500)]
    data += [h.mavlink1() for _ in range(200)]          # MAVLink 1 frames of the hot ids too
    _same(fast, slow, data)
    assert fast.accepted > 300 and fast.mavlink1 > 50 and len(fast.drops) >= 8


@pytest.mark.parametrize("target", ["plant", "companion"])
def test_fast_and_generic_decoders_agree_on_signed_traffic(target):
    fast, slow = _decoders(target, signed=True)
    genuine = codec.Encoder(*(codec.COMPANION if target == "plant" else codec.PLANT),
                            signer=signing.Signer(KEY, 0, signing.TimestampClock(None)))
    rec = []
    for k in range(1, 60):
        t = 1000 * k
        rec.append(genuine.set_actuator_control_target(t, (0.1, 0.0, 0.0)) if target == "plant"
                   else genuine.highres_imu(t, (0.1, 0.0, 0.0), (0.0, 0.0, -9.8))
                   + genuine.actuator_control_target(t, (0.1, 0.0, 0.0), 0.25, 2, (0.0,) * 3))
    h = Hostile(target, seed=4, key=KEY, recorded=rec[:20])
    data = rec + [d for _, d in h.batch(800, CATEGORIES + SIGNING_CATEGORIES)]
    _same(fast, slow, data)
    assert fast.accepted >= 59 and fast.drops[signing.DROP_BAD_SIGNATURE] > 0
    assert fast.drops[signing.DROP_REPLAY] > 0 and fast.drops[signing.DROP_UNSIGNED] > 0


def _frames_of_every_hot_id(r):
    plant, comp = codec.Encoder(*codec.PLANT), codec.Encoder(*codec.COMPANION)
    t = r.randrange(1, 1 << 40)
    return [plant.highres_imu(t, (0.1, -0.2, 0.3), (0.0, 0.0, -9.8)),
            plant.attitude(t // 1000, (0.1, 0.2, -0.3), (0.0, 0.1, 0.0)),
            plant.attitude_quaternion(t // 1000, (1.0, 0.0, 0.0, 0.0), (0.0, 0.1, 0.0)),
            plant.actuator_control_target(t, (0.1, 0.2, 0.3), 0.25, 2, (0.01, 0.0, -0.01)),
            comp.set_actuator_control_target(t, (0.1, 0.2, 0.3), codec.PLANT, True),
            comp.debug_vect("sigma", t, (0.0, 0.1, 0.0)),
            comp.named_value_float(t // 1000, "mvg_gain", 0.5)]


def _poison(frame: bytes, offset: int, fmt: str, value) -> bytes:
    """``frame`` with one payload field overwritten (``offset`` into the payload), CRC redone:
    a well-formed frame carrying a bad value."""
    msgid = frame[7] | frame[8] << 8 | frame[9] << 16
    mt = mavlink2.mavlink_map[msgid]
    payload = bytearray(frame[10:10 + frame[1]] + bytes(mt.unpacker.size - frame[1]))
    struct.pack_into(fmt, payload, offset, value)
    body = bytes((0xFD, len(payload))) + frame[2:10] + bytes(payload)
    return body + struct.pack("<H", codec.crc16(body, len(body), mt.crc_extra))


def test_every_drop_path_of_the_hot_ids_counts_the_same_reason_in_both_decoders():
    r = random.Random(8)
    allow = codec.AllowList([codec.PLANT, codec.COMPANION])
    gcs = codec.Encoder(*codec.GCS)
    cases = []   # (datagram, the reason the generic decoder must count)
    for _ in range(20):
        for f in _frames_of_every_hot_id(r):
            cases.append((f[:-1 - r.randrange(len(f) - 12)], codec.DROP_TRUNCATED))
            bad = bytearray(f)
            bad[10 + r.randrange(f[1])] ^= 1 << r.randrange(8)
            cases.append((bytes(bad), codec.DROP_BAD_CRC))
            first_float = 8 if f[7] in (105, 140, 139, 250) else 4
            cases.append((_poison(f, first_float, "<f", float("nan")), codec.DROP_FIELD))
            long = f[:1] + bytes((f[1] + 40,)) + f[2:-2] + bytes(40)   # CRC-valid, too long
            cases.append((long + struct.pack("<H", codec.crc16(
                long, len(long), mavlink2.mavlink_map[f[7]].crc_extra)), codec.DROP_BAD_LENGTH))
    cases.append((gcs.set_actuator_control_target(1, (0.1, 0.0, 0.0)), codec.DROP_SOURCE))
    for d, reason in cases:
        fast = codec.Decoder(allow, wanted=HOT_IDS)
        slow = codec.Decoder(allow, wanted=HOT_IDS, fast=False)
        assert fast.decode(d) == slow.decode(d) == []
        assert dict(fast.drops) == dict(slow.drops) == {reason: 1}, (reason, d.hex())
    # time going backwards, per source and id, and the restart re-base after a run
    fast, slow = codec.Decoder(allow, wanted=HOT_IDS), codec.Decoder(allow, wanted=HOT_IDS,
                                                                     fast=False)
    plant = codec.Encoder(*codec.PLANT)
    stream = [plant.highres_imu(t, (0.0, 0.0, 0.0), (0.0, 0.0, -9.8))
              for t in [10_000, 20_000, 5_000] + list(range(100, 100 + 40 * 10, 10))]
    _same(fast, slow, stream)
    assert fast.drops[codec.DROP_TIME] == codec.TIME_REBASE_AFTER and fast.rebased == 1


def test_decoded_hot_samples_carry_the_encoded_values():
    r = random.Random(9)
    dec = codec.Decoder(codec.AllowList([codec.PLANT, codec.COMPANION]), wanted=HOT_IDS)
    t = 0
    for _ in range(200):
        g = tuple(r.uniform(-40.0, 40.0) for _ in range(3))
        u = tuple(r.uniform(-1.0, 1.0) for _ in range(3))
        t += r.randrange(1, 1 << 40)
        imu, act = dec.decode(codec.Encoder(*codec.PLANT).highres_imu(t, g, (0.0, 0.0, -9.8))
                              + codec.Encoder(*codec.PLANT).actuator_control_target(t, u, 0.25, 3,
                                                                                    u))
        assert imu.time_usec == act.time_usec == t
        assert all(math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-6)
                   for a, b in zip(imu.gyro_rad_s + act.torque_norm, g + u))
        assert act.applied == codec.APPLIED_DROPPED and act.applied_norm == act.torque_norm


def test_the_fast_samples_are_the_sample_classes_own_objects():
    dec = codec.Decoder(codec.AllowList([codec.PLANT, codec.COMPANION]), wanted=HOT_IDS)
    samples = dec.decode(b"".join(_frames_of_every_hot_id(random.Random(10))))
    assert len(samples) == 7
    for s in samples:
        cls = type(s)
        twin = cls(*(getattr(s, f) for f in cls.__dataclass_fields__))   # through __init__
        assert s == twin and hash(s) == hash(twin) and repr(s) == repr(twin)
        with pytest.raises(AttributeError):   # frozen (FrozenInstanceError is one)
            s.sysid = 99

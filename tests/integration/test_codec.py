"""The MAVLink codec against real pymavlink: byte-identical frames, per-datagram framing, drop
reasons, the allow-list and field validation."""

from __future__ import annotations

import math
import random
import struct

import pytest

from mavaug.mavlink import codec, mavlink2

pytestmark = pytest.mark.integration


def _tick(enc, t_us=2000, gyro=(0.01, -0.02, 0.03), ub=(0.1, -0.2, 0.3), q=(1.0, 0.0, 0.0, 0.0),
          euler=(0.0, 0.1, 0.0)):
    return [enc.highres_imu(t_us, gyro, (0.0, 0.0, -9.81)),
            enc.attitude(t_us // 1000, euler, gyro),
            enc.attitude_quaternion(t_us // 1000, q, gyro),
            enc.actuator_control_target(t_us, ub, 0.25)]


def test_fast_encoder_frames_are_byte_identical_to_pymavlink():
    enc = codec.Encoder(*codec.PLANT)
    ref = mavlink2.MAVLink(None, *codec.PLANT)
    ours = _tick(enc) + [enc.set_actuator_control_target(2000, (0.5, -1.0, 1.0))]
    theirs = [mavlink2.MAVLink_highres_imu_message(2000, 0.0, 0.0, -9.81, 0.01, -0.02, 0.03, 0, 0,
                                                   0, 0,
                                                   0, 0, 0, 0b111111, 0),
              mavlink2.MAVLink_attitude_message(2, 0.0, 0.1, 0.0, 0.01, -0.02, 0.03),
              mavlink2.MAVLink_attitude_quaternion_message(2, 1.0, 0.0, 0.0, 0.0, 0.01, -0.02, 0.03,
                                                           [0.0] * 4),
              mavlink2.MAVLink_actuator_control_target_message(2000, 0,
                                                               [0.1, -0.2, 0.3, 0.25] + [0.0] * 4),
              mavlink2.MAVLink_set_actuator_control_target_message(2000, 0, 1, 1,
                                                                   [0.5, -1.0, 1.0] + [0.0] * 5)]
    for i, (a, msg) in enumerate(zip(ours, theirs)):
        ref.seq = i
        assert a == msg.pack(ref), msg.get_type()


def test_pymavlink_parses_what_the_encoder_writes():
    enc = codec.Encoder(*codec.COMPANION)
    parser = mavlink2.MAVLink(None)
    data = b"".join([enc.set_actuator_control_target(123456, (0.25, -0.5, 0.0)),
                     enc.heartbeat(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                                   mavlink2.MAV_AUTOPILOT_INVALID),
                     enc.debug_vect("sigma", 123456, (0.0, 1.25, 0.0)),
                     enc.named_value_float(123, "mvg_gain", 0.5),
                     enc.command_ack(codec.CMD_MAVAUG_ENGAGE, 0, codec.GCS, 1),
                     enc.statustext(mavlink2.MAV_SEVERITY_INFO, "hello")])
    msgs = parser.parse_buffer(data)
    assert [m.get_type() for m in msgs] == ["SET_ACTUATOR_CONTROL_TARGET", "HEARTBEAT",
                                            "DEBUG_VECT", "NAMED_VALUE_FLOAT", "COMMAND_ACK",
                                            "STATUSTEXT"]
    assert all((m.get_srcSystem(), m.get_srcComponent()) == codec.COMPANION for m in msgs)
    assert msgs[0].controls[:3] == [0.25, -0.5, 0.0] and msgs[0].time_usec == 123456
    assert msgs[2].y == 1.25 and msgs[4].result_param2 == 1
    assert [m.get_seq() for m in msgs] == list(range(6))


def test_decoder_reads_a_tick_bundle_into_typed_samples():
    enc = codec.Encoder(*codec.PLANT)
    dec = codec.Decoder(codec.companion_allow_list())
    out = dec.decode(b"".join(_tick(enc, ub=(0.125, -0.25, 0.5))))
    kinds = [type(s) for s in out]
    assert kinds == [codec.Imu, codec.Attitude, codec.AttitudeQuaternion, codec.ActuatorTarget]
    assert out[0].time_usec == 2000 and out[3].time_usec == 2000
    assert out[3].torque_norm == (0.125, -0.25, 0.5)
    assert out[0].gyro_rad_s == pytest.approx((0.01, -0.02, 0.03), abs=1e-7)
    assert dec.drop_total() == 0 and dec.accepted == 4


def test_decoder_reads_pymavlink_frames_including_mavlink1():
    dec = codec.Decoder(codec.plant_allow_list())
    v2 = mavlink2.MAVLink(None, 255, 190)
    v1 = mavlink2.MAVLink(None, 255, 190)
    ps = mavlink2.MAVLink_param_set_message(1, 1, b"MAVAUG_D2", -12.0,
                                            mavlink2.MAV_PARAM_TYPE_REAL32)
    out = dec.decode(ps.pack(v2))
    assert out == [codec.ParamSet(255, 190, 1, 1, "MAVAUG_D2", -12.0,
                                  mavlink2.MAV_PARAM_TYPE_REAL32)]
    hb = mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    out = dec.decode(hb.pack(v1, force_mavlink1=True))
    assert type(out[0]) is codec.Heartbeat and dec.mavlink1 == 1


def test_a_corrupted_datagram_never_costs_the_next_one():
    enc = codec.Encoder(*codec.PLANT)
    dec = codec.Decoder(codec.companion_allow_list())
    rng = random.Random(3)
    good = 0
    for k in range(300):
        frames = _tick(enc, t_us=2000 * (k + 1))
        bad = bytearray(b"".join(frames))
        how = k % 4
        if how == 0:
            bad[1] = 255  # corrupted length byte: swallows everything after it
        elif how == 1:
            bad = bad[: rng.randint(1, len(bad) - 1)]  # truncated
        elif how == 2:
            bad[rng.randint(10, len(bad) - 1)] ^= 0x5A  # payload or CRC bit flips
        else:
            bad = bytes(rng.getrandbits(8) for _ in range(rng.randint(1, 120)))
        dec.decode(bytes(bad))
        nxt = dec.decode(b"".join(_tick(enc, t_us=2000 * (k + 1) + 1000)))
        assert [type(s) for s in nxt] == [codec.Imu, codec.Attitude, codec.AttitudeQuaternion,
                                          codec.ActuatorTarget]
        good += 1
    assert good == 300
    assert (dec.drops[codec.DROP_TRUNCATED] + dec.drops[codec.DROP_BAD_CRC]
            + dec.drops[codec.DROP_BAD_MAGIC]) > 0


def _crc_valid_frame(msgid, payload, sysid=1, compid=1, crc_extra=None, incompat=0):
    hdr = struct.pack("<BBBBBBBHB", 0xFD, len(payload), incompat, 0, 0, sysid, compid,
                      msgid & 0xFFFF, msgid >> 16)
    body = hdr + payload
    if crc_extra is None:
        crc_extra = mavlink2.mavlink_map[msgid].crc_extra if msgid in mavlink2.mavlink_map else 0
    c = mavlink2.x25crc(body[1:])
    c.accumulate(bytes((crc_extra,)))
    return body + struct.pack("<H", c.crc)


def test_drops_are_counted_by_reason():
    dec = codec.Decoder(codec.companion_allow_list())
    enc = codec.Encoder(*codec.PLANT)
    imu = enc.highres_imu(10, (0, 0, 0), (0, 0, -9.8))
    cases = {
        codec.DROP_BAD_MAGIC: b"\x00" + imu,
        codec.DROP_TRUNCATED: imu[:20],
        codec.DROP_BAD_CRC: imu[:-1] + bytes(((imu[-1] ^ 1),)),
        codec.DROP_UNKNOWN_ID: _crc_valid_frame(60000, b"\x01\x02"),
        codec.DROP_BAD_INCOMPAT: _crc_valid_frame(mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU, imu[10:-2],
                                                  incompat=4),
        codec.DROP_BAD_LENGTH: _crc_valid_frame(mavlink2.MAVLINK_MSG_ID_ATTITUDE, bytes(40)),
        codec.DROP_SOURCE: codec.Encoder(7, 1).highres_imu(10, (0, 0, 0), (0, 0, -9.8)),
    }
    for reason, data in cases.items():
        before = dec.drops[reason]
        assert dec.decode(data) == [], reason
        assert dec.drops[reason] == before + 1, reason


@pytest.mark.parametrize("field,value", [
    ("gyro", float("nan")), ("gyro", float("inf")), ("gyro", 1.0e3), ("ub", float("nan")),
    ("ub", 1.5), ("ub", -float("inf")), ("q", None), ("euler", 4.0), ("euler", float("nan")),
])
def test_invalid_fields_never_reach_the_caller(field, value):
    enc = codec.Encoder(*codec.PLANT)
    dec = codec.Decoder(codec.companion_allow_list())
    kw = {}
    if field == "gyro":
        kw["gyro"] = (0.0, value, 0.0)
    elif field == "ub":
        kw["ub"] = (0.0, value, 0.0)
    elif field == "q":
        kw["q"] = (0.9, 0.1, 0.0, 0.0)  # |q| = 0.906: not a unit quaternion
    else:
        kw["euler"] = (0.0, value, 0.0)
    frames = []
    for f in _tick(codec.Encoder(*codec.PLANT)):
        frames.append(f)
    # build the bad frames with pymavlink itself (our encoder refuses non-finite values)
    ref = mavlink2.MAVLink(None, *codec.PLANT)
    g = kw.get("gyro", (0.0, 0.0, 0.0))
    u = kw.get("ub", (0.0, 0.0, 0.0))
    q = kw.get("q", (1.0, 0.0, 0.0, 0.0))
    e = kw.get("euler", (0.0, 0.0, 0.0))
    bad = [mavlink2.MAVLink_highres_imu_message(5, 0, 0, -9.8, *g, 0, 0, 0, 0, 0, 0, 0, 63, 0),
           mavlink2.MAVLink_attitude_message(5, *e, 0, 0, 0),
           mavlink2.MAVLink_attitude_quaternion_message(5, *q, 0, 0, 0, [0.0] * 4),
           mavlink2.MAVLink_actuator_control_target_message(5, 0, list(u) + [0.0] * 5)]
    out = dec.decode(b"".join(m.pack(ref) for m in bad))
    assert len(out) == 3
    assert dec.drops[codec.DROP_FIELD] == 1
    for s in out:
        for v in (getattr(s, "gyro_rad_s", ()) + getattr(s, "torque_norm", ())
                  + getattr(s, "euler_rad", ()) + getattr(s, "q_wxyz", ())):
            assert math.isfinite(v)
    del enc, frames


def test_time_going_backwards_is_dropped_until_the_source_clearly_restarted():
    enc = codec.Encoder(*codec.PLANT)
    dec = codec.Decoder(codec.companion_allow_list())
    assert dec.decode(enc.highres_imu(10_000, (0, 0, 0), (0, 0, -9.8)))
    assert dec.decode(enc.highres_imu(10_000, (0, 0, 0), (0, 0, -9.8)))  # equal: a repeat, kept
    assert dec.decode(enc.highres_imu(9_000, (0, 0, 0), (0, 0, -9.8))) == []
    assert dec.drops[codec.DROP_TIME] == 1
    # a restarted vehicle: its clock starts again; after TIME_REBASE_AFTER stamps it is believed
    accepted = [bool(dec.decode(enc.highres_imu(100 * k, (0, 0, 0), (0, 0, -9.8))))
                for k in range(1, 2 * codec.TIME_REBASE_AFTER)]
    first = accepted.index(True)
    # 9_000 above does not count: the run of a restarted clock starts at 100 and increases
    assert first == codec.TIME_REBASE_AFTER - 1 and all(accepted[first:])
    assert dec.rebased == 1


def test_encoder_refuses_non_finite_and_out_of_range_commands():
    enc = codec.Encoder(*codec.COMPANION)
    with pytest.raises(codec.CodecError):
        enc.set_actuator_control_target(1, (float("nan"), 0.0, 0.0))
    with pytest.raises(codec.CodecError):
        enc.set_actuator_control_target(1, (0.0, 1.5, 0.0))
    with pytest.raises(codec.CodecError):
        enc.highres_imu(1, (0.0, float("inf"), 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(codec.CodecError):
        enc.param_set(codec.PLANT, "X" * 17, 1.0)


def test_allow_list_restricts_u_a_to_the_companion():
    dec = codec.Decoder(codec.plant_allow_list())
    gcs = codec.Encoder(*codec.GCS)
    comp = codec.Encoder(*codec.COMPANION)
    assert dec.decode(gcs.set_actuator_control_target(1, (0.5, 0.0, 0.0))) == []
    assert dec.drops[codec.DROP_SOURCE] == 1
    out = dec.decode(comp.set_actuator_control_target(1, (0.5, 0.0, 0.0)))
    assert out[0].torque_norm == (0.5, 0.0, 0.0)
    assert dec.decode(gcs.param_set(codec.PLANT, "MAVAUG_D2", -12.0))[0].param_id == "MAVAUG_D2"


def test_random_bytes_never_produce_a_sample():
    dec = codec.Decoder(codec.AllowList([(s, None)
                                         for s in range(256)]))  # even allowing every source
    rng = random.Random(11)
    for _ in range(20000):
        n = rng.randint(0, 100)
        data = bytearray(rng.getrandbits(8) for _ in range(n))
        if n and rng.random() < 0.5:
            data[0] = 0xFD  # look like a frame start
        out = dec.decode(bytes(data))
        for s in out:  # the CRC lets ~1 in 65536 through: it must still be a validated sample
            for v in s.__slots__:
                x = getattr(s, v)
                if isinstance(x, float):
                    assert math.isfinite(x)
    assert dec.accepted <= 2

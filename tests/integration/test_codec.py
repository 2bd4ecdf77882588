"""The MAVLink codec against real pymavlink: byte-identical frames, per-datagram framing, drop
reasons, the allow-list and field validation."""

from __future__ import annotations

import math
import random
import struct

import pytest

from mavaug.mavlink import codec as C
from mavaug.mavlink import mavlink2 as M

pytestmark = pytest.mark.integration


def _tick(enc, t_us=2000, gyro=(0.01, -0.02, 0.03), ub=(0.1, -0.2, 0.3), q=(1.0, 0.0, 0.0, 0.0),
          euler=(0.0, 0.1, 0.0)):
    return [enc.highres_imu(t_us, gyro, (0.0, 0.0, -9.81)),
            enc.attitude(t_us // 1000, euler, gyro),
            enc.attitude_quaternion(t_us // 1000, q, gyro),
            enc.actuator_control_target(t_us, ub, 0.25)]


def test_fast_encoder_frames_are_byte_identical_to_pymavlink():
    enc = C.Encoder(*C.PLANT)
    ref = M.MAVLink(None, *C.PLANT)
    ours = _tick(enc) + [enc.set_actuator_control_target(2000, (0.5, -1.0, 1.0))]
    theirs = [M.MAVLink_highres_imu_message(2000, 0.0, 0.0, -9.81, 0.01, -0.02, 0.03, 0, 0, 0, 0,
                                            0, 0, 0, 0b111111, 0),
              M.MAVLink_attitude_message(2, 0.0, 0.1, 0.0, 0.01, -0.02, 0.03),
              M.MAVLink_attitude_quaternion_message(2, 1.0, 0.0, 0.0, 0.0, 0.01, -0.02, 0.03,
                                                    [0.0] * 4),
              M.MAVLink_actuator_control_target_message(2000, 0,
                                                        [0.1, -0.2, 0.3, 0.25] + [0.0] * 4),
              M.MAVLink_set_actuator_control_target_message(2000, 0, 1, 1,
                                                            [0.5, -1.0, 1.0] + [0.0] * 5)]
    for i, (a, msg) in enumerate(zip(ours, theirs)):
        ref.seq = i
        assert a == msg.pack(ref), msg.get_type()


def test_pymavlink_parses_what_the_encoder_writes():
    enc = C.Encoder(*C.COMPANION)
    parser = M.MAVLink(None)
    data = b"".join([enc.set_actuator_control_target(123456, (0.25, -0.5, 0.0)),
                     enc.heartbeat(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID),
                     enc.debug_vect("sigma", 123456, (0.0, 1.25, 0.0)),
                     enc.named_value_float(123, "mvg_gain", 0.5),
                     enc.command_ack(C.CMD_MAVAUG_ENGAGE, 0, C.GCS, 1),
                     enc.statustext(M.MAV_SEVERITY_INFO, "hello")])
    msgs = parser.parse_buffer(data)
    assert [m.get_type() for m in msgs] == ["SET_ACTUATOR_CONTROL_TARGET", "HEARTBEAT",
                                            "DEBUG_VECT", "NAMED_VALUE_FLOAT", "COMMAND_ACK",
                                            "STATUSTEXT"]
    assert all((m.get_srcSystem(), m.get_srcComponent()) == C.COMPANION for m in msgs)
    assert msgs[0].controls[:3] == [0.25, -0.5, 0.0] and msgs[0].time_usec == 123456
    assert msgs[2].y == 1.25 and msgs[4].result_param2 == 1
    assert [m.get_seq() for m in msgs] == list(range(6))


def test_decoder_reads_a_tick_bundle_into_typed_samples():
    enc = C.Encoder(*C.PLANT)
    dec = C.Decoder(C.companion_allow_list())
    out = dec.decode(b"".join(_tick(enc, ub=(0.125, -0.25, 0.5))))
    kinds = [type(s) for s in out]
    assert kinds == [C.Imu, C.Attitude, C.AttitudeQuaternion, C.ActuatorTarget]
    assert out[0].time_usec == 2000 and out[3].time_usec == 2000
    assert out[3].torque_norm == (0.125, -0.25, 0.5)
    assert out[0].gyro_rad_s == pytest.approx((0.01, -0.02, 0.03), abs=1e-7)
    assert dec.drop_total() == 0 and dec.accepted == 4


def test_decoder_reads_pymavlink_frames_including_mavlink1():
    dec = C.Decoder(C.plant_allow_list())
    v2 = M.MAVLink(None, 255, 190)
    v1 = M.MAVLink(None, 255, 190)
    ps = M.MAVLink_param_set_message(1, 1, b"MAVAUG_D2", -12.0, M.MAV_PARAM_TYPE_REAL32)
    out = dec.decode(ps.pack(v2))
    assert out == [C.ParamSet(255, 190, 1, 1, "MAVAUG_D2", -12.0, M.MAV_PARAM_TYPE_REAL32)]
    hb = M.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    out = dec.decode(hb.pack(v1, force_mavlink1=True))
    assert type(out[0]) is C.Heartbeat and dec.mavlink1 == 1


def test_a_corrupted_datagram_never_costs_the_next_one():
    enc = C.Encoder(*C.PLANT)
    dec = C.Decoder(C.companion_allow_list())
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
        assert [type(s) for s in nxt] == [C.Imu, C.Attitude, C.AttitudeQuaternion,
                                          C.ActuatorTarget]
        good += 1
    assert good == 300
    assert dec.drops[C.DROP_TRUNCATED] + dec.drops[C.DROP_BAD_CRC] + dec.drops[C.DROP_BAD_MAGIC] > 0


def _crc_valid_frame(msgid, payload, sysid=1, compid=1, crc_extra=None, incompat=0):
    hdr = struct.pack("<BBBBBBBHB", 0xFD, len(payload), incompat, 0, 0, sysid, compid,
                      msgid & 0xFFFF, msgid >> 16)
    body = hdr + payload
    if crc_extra is None:
        crc_extra = M.mavlink_map[msgid].crc_extra if msgid in M.mavlink_map else 0
    c = M.x25crc(body[1:])
    c.accumulate(bytes((crc_extra,)))
    return body + struct.pack("<H", c.crc)


def test_drops_are_counted_by_reason():
    dec = C.Decoder(C.companion_allow_list())
    enc = C.Encoder(*C.PLANT)
    imu = enc.highres_imu(10, (0, 0, 0), (0, 0, -9.8))
    cases = {
        C.DROP_BAD_MAGIC: b"\x00" + imu,
        C.DROP_TRUNCATED: imu[:20],
        C.DROP_BAD_CRC: imu[:-1] + bytes(((imu[-1] ^ 1),)),
        C.DROP_UNKNOWN_ID: _crc_valid_frame(60000, b"\x01\x02"),
        C.DROP_BAD_INCOMPAT: _crc_valid_frame(M.MAVLINK_MSG_ID_HIGHRES_IMU, imu[10:-2], incompat=4),
        C.DROP_BAD_LENGTH: _crc_valid_frame(M.MAVLINK_MSG_ID_ATTITUDE, bytes(40)),
        C.DROP_SOURCE: C.Encoder(7, 1).highres_imu(10, (0, 0, 0), (0, 0, -9.8)),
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
    enc = C.Encoder(*C.PLANT)
    dec = C.Decoder(C.companion_allow_list())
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
    for f in _tick(C.Encoder(*C.PLANT)):
        frames.append(f)
    # build the bad frames with pymavlink itself (our encoder refuses non-finite values)
    ref = M.MAVLink(None, *C.PLANT)
    g = kw.get("gyro", (0.0, 0.0, 0.0))
    u = kw.get("ub", (0.0, 0.0, 0.0))
    q = kw.get("q", (1.0, 0.0, 0.0, 0.0))
    e = kw.get("euler", (0.0, 0.0, 0.0))
    bad = [M.MAVLink_highres_imu_message(5, 0, 0, -9.8, *g, 0, 0, 0, 0, 0, 0, 0, 63, 0),
           M.MAVLink_attitude_message(5, *e, 0, 0, 0),
           M.MAVLink_attitude_quaternion_message(5, *q, 0, 0, 0, [0.0] * 4),
           M.MAVLink_actuator_control_target_message(5, 0, list(u) + [0.0] * 5)]
    out = dec.decode(b"".join(m.pack(ref) for m in bad))
    assert len(out) == 3
    assert dec.drops[C.DROP_FIELD] == 1
    for s in out:
        for v in (getattr(s, "gyro_rad_s", ()) + getattr(s, "torque_norm", ())
                  + getattr(s, "euler_rad", ()) + getattr(s, "q_wxyz", ())):
            assert math.isfinite(v)
    del enc, frames


def test_time_going_backwards_is_dropped_until_the_source_clearly_restarted():
    enc = C.Encoder(*C.PLANT)
    dec = C.Decoder(C.companion_allow_list())
    assert dec.decode(enc.highres_imu(10_000, (0, 0, 0), (0, 0, -9.8)))
    assert dec.decode(enc.highres_imu(10_000, (0, 0, 0), (0, 0, -9.8)))  # equal: a repeat, kept
    assert dec.decode(enc.highres_imu(9_000, (0, 0, 0), (0, 0, -9.8))) == []
    assert dec.drops[C.DROP_TIME] == 1
    # a restarted vehicle: its clock starts again; after TIME_REBASE_AFTER stamps it is believed
    accepted = [bool(dec.decode(enc.highres_imu(100 * k, (0, 0, 0), (0, 0, -9.8))))
                for k in range(1, 2 * C.TIME_REBASE_AFTER)]
    first = accepted.index(True)
    # 9_000 above does not count: the run of a restarted clock starts at 100 and increases
    assert first == C.TIME_REBASE_AFTER - 1 and all(accepted[first:])
    assert dec.rebased == 1


def test_encoder_refuses_non_finite_and_out_of_range_commands():
    enc = C.Encoder(*C.COMPANION)
    with pytest.raises(C.CodecError):
        enc.set_actuator_control_target(1, (float("nan"), 0.0, 0.0))
    with pytest.raises(C.CodecError):
        enc.set_actuator_control_target(1, (0.0, 1.5, 0.0))
    with pytest.raises(C.CodecError):
        enc.highres_imu(1, (0.0, float("inf"), 0.0), (0.0, 0.0, 0.0))
    with pytest.raises(C.CodecError):
        enc.param_set(C.PLANT, "X" * 17, 1.0)


def test_allow_list_restricts_u_a_to_the_companion():
    dec = C.Decoder(C.plant_allow_list())
    gcs = C.Encoder(*C.GCS)
    comp = C.Encoder(*C.COMPANION)
    assert dec.decode(gcs.set_actuator_control_target(1, (0.5, 0.0, 0.0))) == []
    assert dec.drops[C.DROP_SOURCE] == 1
    out = dec.decode(comp.set_actuator_control_target(1, (0.5, 0.0, 0.0)))
    assert out[0].torque_norm == (0.5, 0.0, 0.0)
    assert dec.decode(gcs.param_set(C.PLANT, "MAVAUG_D2", -12.0))[0].param_id == "MAVAUG_D2"


def test_random_bytes_never_produce_a_sample():
    dec = C.Decoder(C.AllowList([(s, None) for s in range(256)]))  # even allowing every source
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

"""Hostile input at the codec: every flood category is dropped for its own
reason and counted; a corrupted datagram costs at most itself; NaN, inf, out-of-range values,
non-unit quaternions and time stamps going backwards, in every field the programs read, never
come out of the decoder, except in the two values their consumer refuses and answers itself
(COMMAND_LONG's params, a PARAM_SET's value)."""

from __future__ import annotations

import math
import random
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support import fuzz

from mavaug.mavlink import codec, mavlink2

pytestmark = pytest.mark.integration

NAN, INF = float("nan"), float("inf")

# each category at each target: the drop reasons it may produce (random bytes: any framing one)
EXPECTED_REASONS = {
    "truncated": {codec.DROP_TRUNCATED},
    "bad_crc": {codec.DROP_BAD_CRC},
    "bad_length": {codec.DROP_BAD_LENGTH, codec.DROP_TRUNCATED},
    "unknown_id": {codec.DROP_UNKNOWN_ID},
    "bad_incompat": {codec.DROP_BAD_INCOMPAT},
    "wrong_source": {codec.DROP_SOURCE},
    "bad_fields": {codec.DROP_FIELD, codec.DROP_TIME},
    "random_bytes": {codec.DROP_BAD_MAGIC, codec.DROP_TRUNCATED, codec.DROP_BAD_INCOMPAT,
                     codec.DROP_UNKNOWN_ID, codec.DROP_SOURCE, codec.DROP_BAD_CRC,
                     codec.DROP_BAD_LENGTH},
}


@pytest.mark.parametrize("target", fuzz.TARGETS)
@pytest.mark.parametrize("category", sorted(EXPECTED_REASONS))
def test_every_flood_category_is_dropped_for_its_reason_and_counted(target, category):
    h = fuzz.Hostile(target, seed=hash((target, category)) & 0xFFFF)
    n = 1500
    res = fuzz.expected_drops(target, [h.make(category) for _ in range(n)])
    assert set(res["drops"]) <= EXPECTED_REASONS[category], res
    assert res["accepted"] == 0
    # one drop per datagram (a framing failure ends its datagram; these hold one frame),
    # except random bytes, which may hold several "frames" or a known id nobody asked for
    if category == "random_bytes":
        assert sum(res["drops"].values()) + res["ignored"] >= n
    else:
        assert sum(res["drops"].values()) == n and res["ignored"] == 0


@pytest.mark.parametrize("target", fuzz.TARGETS)
def test_rejected_values_decode_for_the_consumer_to_refuse(target):
    h = fuzz.Hostile(target, seed=5)
    ds = [h.make("rejected_values") for _ in range(200)]
    dec = fuzz.target_decoder(target)
    out = [s for d in ds for s in dec.decode(d)]
    assert len(out) == 200
    if target == "plant":  # every one outside its parameter's range, read-only or unknown
        from mavaug.config import load_scenario
        from sitl_plant.endpoint import PlantEndpoint
        from sitl_plant.sim import Plant
        ep = PlantEndpoint(Plant(load_scenario("paper-load").vehicle), [])
        assert all(ep.set_param(s.param_id, s.value) is not None for s in out)
        assert ep.plant.faults.d_pct == (0.0,) * 4 and ep.plant.faults.load_kg == (0.0,) * 4
    else:  # engage commands whose param1 is not 0 or 1
        assert all(s.command == codec.CMD_MAVAUG_ENGAGE and s.params[0] not in (0.0, 1.0)
                   for s in out)


# --------------------------------------------------------------------------------------------
# resync


def _tick(enc, t_us):
    return b"".join([enc.highres_imu(t_us, (0.01, -0.02, 0.03), (0.0, 0.0, -9.81)),
                     enc.attitude(t_us // 1000, (0.0, 0.1, 0.0), (0.01, -0.02, 0.03)),
                     enc.attitude_quaternion(t_us // 1000, (1.0, 0.0, 0.0, 0.0), (0, 0, 0)),
                     enc.actuator_control_target(t_us, (0.1, -0.2, 0.3), 0.25)])


_corruption = st.one_of(
    st.tuples(st.just("flip"), st.lists(st.tuples(st.integers(0, 10_000), st.integers(0, 7)),
                                        min_size=1, max_size=8)),
    st.tuples(st.just("cut"), st.integers(0, 10_000)),
    st.tuples(st.just("insert"), st.integers(0, 10_000), st.binary(min_size=1, max_size=40)),
    st.tuples(st.just("replace"), st.integers(0, 10_000), st.binary(min_size=1, max_size=40)),
    st.tuples(st.just("length"), st.integers(0, 3), st.integers(0, 255)),
    st.tuples(st.just("random"), st.binary(min_size=0, max_size=300)),
)


def _corrupt(data: bytes, how) -> bytes:
    b = bytearray(data)
    kind = how[0]
    if kind == "flip":
        for pos, bit in how[1]:
            b[pos % len(b)] ^= 1 << bit
    elif kind == "cut":
        b = b[:how[1] % len(b)]
    elif kind == "insert":
        p = how[1] % (len(b) + 1)
        b[p:p] = how[2]
    elif kind == "replace":
        p = how[1] % len(b)
        b[p:p + len(how[2])] = how[2]
    elif kind == "length":  # the length byte of one of the frames
        starts = [0]
        while starts[-1] + 12 + b[starts[-1] + 1] < len(b):
            starts.append(starts[-1] + 12 + b[starts[-1] + 1])
        b[starts[how[1] % len(starts)] + 1] = how[2]
    else:
        b = bytearray(how[1])
    return bytes(b)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(how=_corruption, target=st.sampled_from(fuzz.TARGETS))
def test_a_corrupted_datagram_costs_at_most_itself(how, target):
    dec = fuzz.target_decoder(target, None)
    if target == "companion":
        enc = codec.Encoder(*codec.PLANT)
        good = _tick(enc, 1_000_000)
        nxt = _tick(enc, 1_002_000)
        want = [codec.Imu, codec.Attitude,
                codec.ActuatorTarget]  # the companion ignores ATTITUDE_QUATERNION
    else:
        enc = codec.Encoder(*codec.COMPANION)
        good = b"".join([enc.set_actuator_control_target(1_000_000, (0.1, 0.0, -0.1)),
                         enc.debug_vect("sigma", 1_000_000, (0.0, 0.5, 0.0))])
        nxt = b"".join([enc.set_actuator_control_target(1_002_000, (0.1, 0.0, -0.1)),
                        enc.debug_vect("sigma", 1_002_000, (0.0, 0.5, 0.0))])
        want = [codec.SetActuatorTarget, codec.DebugVect]
    bad = _corrupt(good, how)
    dec.decode(bad)
    out = dec.decode(nxt)
    assert [type(s) for s in out] == want
    # and the corrupted one never yields a sample that is not in the original
    dec2 = fuzz.target_decoder(target, None)
    orig = dec2.decode(good)
    dec3 = fuzz.target_decoder(target, None)
    for s in dec3.decode(bad):
        assert s in orig


def test_pymavlink_stream_parser_loses_the_next_frames_where_ours_does_not():
    """Why we frame each datagram ourselves (docs/DESIGN.md section 3)."""
    enc = codec.Encoder(*codec.PLANT)
    bad = bytearray(_tick(enc, 2000))
    bad[1] = 255  # the first frame's length byte
    nxt = _tick(enc, 4000)
    theirs = mavlink2.MAVLink(None)
    theirs.robust_parsing = True
    got = []
    for d in (bytes(bad), nxt):
        try:
            got += theirs.parse_buffer(d) or []
        except mavlink2.MAVError:
            pass
    ours = fuzz.target_decoder("companion").decode(nxt)
    assert len(ours) == 3
    theirs_next = [m for m in got if getattr(m, "time_usec", None) == 4000
                   or getattr(m, "time_boot_ms", None) == 4]
    assert len(theirs_next) < 4  # pymavlink swallowed some of the next datagram's frames


# --------------------------------------------------------------------------------------------
# field validation: every field the programs read


def _imu(t=5000, g=(0.0, 0.0, 0.0), a=(0.0, 0.0, -9.81)):
    return mavlink2.MAVLink_highres_imu_message(t, *a, *g, 0, 0, 0, 0, 0, 0, 0, 0b111111, 0)


def _att(ms=5, e=(0.0, 0.0, 0.0), r=(0.0, 0.0, 0.0)):
    return mavlink2.MAVLink_attitude_message(ms, *e, *r)


def _attq(ms=5, q=(1.0, 0.0, 0.0, 0.0), r=(0.0, 0.0, 0.0)):
    return mavlink2.MAVLink_attitude_quaternion_message(ms, *q, *r, [0.0] * 4)


def _act(t=5000, u=(0.0, 0.0, 0.0), group=0):
    return mavlink2.MAVLink_actuator_control_target_message(t, group, list(u) + [0.0] * 5)


def _set_act(t=5000, u=(0.0, 0.0, 0.0), group=0):
    return mavlink2.MAVLink_set_actuator_control_target_message(t, group, 1, 1, list(u) + [0.0] * 5)


def _with(vec, i, v):
    x = list(vec)
    x[i] = v
    return tuple(x)


BAD = (NAN, INF, -INF)


def _companion_cases():
    cases = []
    for i, ax in enumerate("xyz"):
        for v in BAD + (51.0, -1.0e4):
            cases.append((f"HIGHRES_IMU.{ax}gyro={v}", _imu(g=_with((0, 0, 0), i, v))))
        for v in BAD + (2001.0, -1.0e6):
            cases.append((f"HIGHRES_IMU.{ax}acc={v}", _imu(a=_with((0, 0, -9.81), i, v))))
        for v in BAD + (1.000002, -1.5, 1.0e9):
            cases.append((f"ACTUATOR_CONTROL_TARGET.controls[{i}]={v}",
                          _act(u=_with((0, 0, 0), i, v))))
        for v in BAD + (51.0,):
            cases.append((f"ATTITUDE.rate[{i}]={v}", _att(r=_with((0, 0, 0), i, v))))
            cases.append((f"ATTITUDE_QUATERNION.rate[{i}]={v}", _attq(r=_with((0, 0, 0), i, v))))
    for i, name in enumerate(("roll", "pitch", "yaw")):
        for v in BAD + ((1.6 if name == "pitch" else 3.2),):
            cases.append((f"ATTITUDE.{name}={v}", _att(e=_with((0, 0, 0), i, v))))
    for i in range(4):
        for v in BAD:
            cases.append((f"ATTITUDE_QUATERNION.q{i + 1}={v}", _attq(q=_with((1, 0, 0, 0), i, v))))
    for q in ((0.9, 0.1, 0.0, 0.0), (1.01, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0),
              (0.7, 0.7, 0.7, 0.0)):
        cases.append((f"ATTITUDE_QUATERNION.q={q} (not unit)", _attq(q=q)))
    cases.append(("ACTUATOR_CONTROL_TARGET.group_mlx=1", _act(group=1)))
    for v in BAD:
        cases.append((f"PARAM_VALUE.param_value={v}",
                      mavlink2.MAVLink_param_value_message(b"TRQ_LIM_P", v,
                                                           mavlink2.MAV_PARAM_TYPE_REAL32,
                                                           1, 0)))
    return cases


def _plant_cases():
    cases = []
    for i in range(3):
        for v in BAD + (1.000002, -2.0, 1.0e30):
            cases.append((f"SET_ACTUATOR_CONTROL_TARGET.controls[{i}]={v}",
                          _set_act(u=_with((0, 0, 0), i, v))))
    cases.append(("SET_ACTUATOR_CONTROL_TARGET.group_mlx=2", _set_act(group=2)))
    for v in BAD:  # (a non-finite PARAM_SET decodes: the vehicle refuses and answers it)
        cases.append((f"DEBUG_VECT.y={v}",
                      mavlink2.MAVLink_debug_vect_message(b"sigma", 1, 0.0, v, 0.0)))
        cases.append((f"NAMED_VALUE_FLOAT.value={v}",
                      mavlink2.MAVLink_named_value_float_message(1, b"mvg_gain", v)))
    return cases


def _wanting_everything(target):
    allow = codec.companion_allow_list() if target == "companion" else codec.plant_allow_list()
    return codec.Decoder(allow)  # every converter, the quaternion too


@pytest.mark.parametrize("target,label,msg",
                         [("companion", a, b) for a, b in _companion_cases()]
                         + [("plant", a, b) for a, b in _plant_cases()],
                         ids=lambda x: x if isinstance(x, str) else "")
def test_a_bad_value_in_any_field_read_never_leaves_the_decoder(target, label, msg):
    dec = _wanting_everything(target)
    src = codec.PLANT if target == "companion" else (codec.GCS if "PARAM_SET" in label
                                                     else codec.COMPANION)
    mav = mavlink2.MAVLink(None, *src)
    assert dec.decode(msg.pack(mav)) == [], label
    assert dec.drops[codec.DROP_FIELD] == 1 and dec.accepted == 0


TIMED = [("companion", "HIGHRES_IMU", lambda t: _imu(t=t), 1),
         ("companion", "ACTUATOR_CONTROL_TARGET", lambda t: _act(t=t), 1),
         ("companion", "ATTITUDE", lambda t: _att(ms=t), 1000),
         ("companion", "ATTITUDE_QUATERNION", lambda t: _attq(ms=t), 1000),
         ("plant", "SET_ACTUATOR_CONTROL_TARGET", lambda t: _set_act(t=t), 1)]


@pytest.mark.parametrize("target,name,make,unit", TIMED, ids=[x[1] for x in TIMED])
def test_time_going_backwards_never_leaves_the_decoder_and_old_stamps_never_rebase(
        target, name, make, unit):
    dec = _wanting_everything(target)
    mav = mavlink2.MAVLink(None, *(codec.PLANT if target == "companion" else codec.COMPANION))
    now = 10_000_000 // unit
    assert len(dec.decode(make(now).pack(mav))) == 1
    rng = random.Random(1)
    # 2,000 stamps behind, in random order (a flood): none gets through, none re-bases
    for _ in range(2000):
        assert dec.decode(make(rng.randrange(0, now)).pack(mav)) == []
    assert dec.drops[codec.DROP_TIME] == 2000 and dec.rebased == 0
    # the genuine stream goes on
    assert len(dec.decode(make(now + 1).pack(mav))) == 1


def test_a_restarted_vehicle_clock_is_believed_after_a_run_of_increasing_stamps():
    dec = _wanting_everything("companion")
    mav = mavlink2.MAVLink(None, *codec.PLANT)
    assert dec.decode(_imu(t=10_000_000).pack(mav))
    got = [bool(dec.decode(_imu(t=2000 * k).pack(mav))) for k in range(1, 40)]
    assert got.index(True) == codec.TIME_REBASE_AFTER - 1 and all(got[codec.TIME_REBASE_AFTER - 1:])


def test_a_valid_tick_mixed_with_bad_frames_in_one_datagram_keeps_only_the_valid_ones():
    enc = codec.Encoder(*codec.PLANT)
    mav = mavlink2.MAVLink(None, *codec.PLANT)
    data = b"".join([_imu(t=3000, g=(NAN, 0, 0)).pack(mav),
                     enc.highres_imu(3000, (0.1, 0, 0), (0, 0, -9.8)),
                     _act(t=3000, u=(1.5, 0, 0)).pack(mav),
                     enc.actuator_control_target(3000, (0.2, 0, 0)),
                     _imu(t=1000).pack(mav)])
    out = fuzz.target_decoder("companion").decode(data)
    assert [type(s) for s in out] == [codec.Imu, codec.ActuatorTarget]
    assert (out[0].gyro_rad_s[0] == pytest.approx(0.1)
            and out[1].torque_norm[0] == pytest.approx(0.2))
    for s in out:
        assert all(math.isfinite(v) for v in s.gyro_rad_s + s.accel_m_s2) if type(s) is codec.Imu \
            else all(abs(v) <= 1.0 for v in s.torque_norm)


def test_crc_valid_frames_longer_than_their_message_are_dropped_not_cut():
    mt = mavlink2.mavlink_map[mavlink2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET]
    payload = struct.pack("<Q8fBBB", 1000, 0.1, 0, 0, 0, 0, 0, 0, 0, 0, 1, 1) + b"\x07" * 9
    f = fuzz._crc_frame(mt.id, payload, *codec.COMPANION, mt.crc_extra)
    dec = fuzz.target_decoder("plant")
    assert dec.decode(f) == [] and dec.drops[codec.DROP_BAD_LENGTH] == 1

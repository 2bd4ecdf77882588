"""The byte-stream framer: every valid frame out of garbage, split anywhere, bounded work."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavaug.mavlink import codec
from mavaug.mavlink.codec.stream_framer import (DROP_STREAM_OVERFLOW, DROP_STREAM_RESYNC,
                                                MAX_FALSE_STARTS, StreamFramer, split_frames)

pytestmark = pytest.mark.unit

ENC = codec.Encoder(*codec.PLANT)


def _frames_pool():
    out = []
    for k in range(6):
        t = 1000 * (k + 1)
        out += [ENC.highres_imu(t, (0.1 * k, -0.2, 0.3), (0.0, 0.0, -9.8)),
                ENC.attitude(t // 1000, (0.01, -0.02, 0.5), (0.1, 0.2, 0.3)),
                ENC.attitude_quaternion(t // 1000, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0)),
                ENC.actuator_control_target(t, (0.1, -0.1, 0.05)),
                ENC.statustext(6, "x" * (k * 9))]
    return out


POOL = _frames_pool()
# garbage that is mostly magic bytes and plausible headers: the hard case for a framer
GARBAGE = st.binary(max_size=60) | st.lists(
    st.sampled_from([b"\xfd", b"\xfe", b"\xfd\xff\x00\x00", b"\xfe\xff", b"\x00", b"\xfd\x10"])
    | st.binary(max_size=4), max_size=12).map(b"".join)


def _drain(fr: StreamFramer) -> list:
    got = []
    while True:
        part = fr.take()
        if not part:
            return got
        got += part


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(GARBAGE, st.sampled_from(range(len(POOL)))), min_size=1, max_size=25),
       GARBAGE, st.lists(st.integers(1, 97), min_size=1, max_size=8))
def test_every_valid_frame_comes_out_of_garbage_split_anywhere(pairs, tail, cuts):
    stream = b"".join(g + POOL[k] for g, k in pairs) + tail
    want = [POOL[k] for _, k in pairs]
    fr = StreamFramer()
    got = []
    i, c = 0, 0
    while i < len(stream):  # fed in pieces of the drawn sizes, taken as they come
        step = cuts[c % len(cuts)]
        c += 1
        fr.feed(stream[i:i + step])
        i += step
        got += _drain(fr)
    # a garbage magic byte holds back what follows until its claimed length (at most 280 bytes)
    # has come: push it through with four more frames
    fr.feed(POOL[0] * 4)
    got += _drain(fr)
    assert got[:len(want)] == want
    assert got[len(want):] == [POOL[0]] * 4
    garbage = sum(len(g) for g, _ in pairs) + len(tail)
    assert fr.drops[DROP_STREAM_RESYNC] == garbage


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(GARBAGE, st.sampled_from(range(len(POOL)))), max_size=20))
def test_split_frames_finds_the_frames_of_one_datagram(pairs):
    data = b"".join(g + POOL[k] for g, k in pairs)
    assert split_frames(data) == [POOL[k] for _, k in pairs]


def test_a_take_holds_each_message_once_like_one_tick():
    tick1 = POOL[0:4]
    tick2 = POOL[5:9]
    fr = StreamFramer()
    fr.feed(b"".join(tick1 + tick2))
    assert fr.take() == tick1
    assert fr.take() == tick2
    assert fr.take() == []
    assert fr.frames == 8


def test_frames_per_take_are_bounded():
    hb = codec.Encoder(1, 1).heartbeat(2, 12)
    many = [ENC.statustext(6, f"n{k}") for k in range(200)]  # same key: one per take
    fr = StreamFramer(max_frames=3)
    fr.feed(b"".join(many) + hb)
    assert len(fr.take()) == 1
    fr2 = StreamFramer(max_frames=3)
    fr2.feed(b"".join(POOL[:5]))
    assert len(fr2.take()) == 3
    assert len(fr2.take()) == 2


def test_a_full_buffer_drops_the_oldest_bytes_counted():
    fr = StreamFramer(max_buffer_bytes=1000)
    fr.feed(bytes(5000))
    assert fr.drops[DROP_STREAM_OVERFLOW] == 4000
    assert fr.take() == []
    fr.feed(POOL[3])
    assert fr.take() == [POOL[3]]
    assert fr.drops[DROP_STREAM_RESYNC] == 1000


def test_a_false_length_never_swallows_the_next_frame():
    # a magic byte whose length byte claims 255 bytes: the frame right behind it survives
    fr = StreamFramer()
    fr.feed(b"\xfd\xff\x00\x00\x00\x01\x01\x00\x00\x00" + POOL[1] + POOL[2])
    assert fr.take() == []  # the false start could still be a frame: wait for its length
    fr.feed(bytes(300))
    assert fr.take() == [POOL[1], POOL[2]]


def test_frames_pass_the_decoder_unchanged():
    dec = codec.Decoder(codec.companion_allow_list())
    fr = StreamFramer(drops=dec.drops)
    fr.feed(b"\x01\x02" + b"".join(POOL[:4]))
    samples = dec.decode(b"".join(fr.take()))
    assert [type(s).__name__ for s in samples] == ["Imu", "Attitude", "AttitudeQuaternion",
                                                   "ActuatorTarget"]
    assert samples[0].time_usec == 1000
    assert dec.drops[DROP_STREAM_RESYNC] == 2


def test_crafted_garbage_costs_bounded_work_a_call_and_the_frame_behind_it_still_comes():
    # false starts with a known message id (HEARTBEAT) and a length that is there: each costs a
    # CRC; one call gives up after MAX_FALSE_STARTS of them
    fake = b"\xfd\x09\x00\x00\x00\x01\x01\x00\x00\x00" + bytes(11)
    fr = StreamFramer()
    fr.feed(fake * 1000 + POOL[3])
    calls = 0
    got = []
    while not got and calls < 1000:
        got = fr.take()
        calls += 1
    assert got == [POOL[3]]
    assert calls > 1000 // MAX_FALSE_STARTS  # the work was spread over several calls
    assert fr.drops[DROP_STREAM_RESYNC] == len(fake) * 1000
    # one datagram: at most 64 frames taken, and the search ends after the false-start budget
    assert len(split_frames(POOL[0] * 100)) == 64
    assert split_frames(fake * 1000 + POOL[3]) == []

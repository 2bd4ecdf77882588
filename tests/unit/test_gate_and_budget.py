"""Bounded work per datagram: the decoder's frame budget, and the gate that turns away a source
that sends only garbage (mavaug.mavlink.codec.decoder, mavaug.mavlink.codec.gate)."""

from __future__ import annotations

import os

import pytest

from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.codec import signing
from mavaug.mavlink.codec.gate import SourceGate

pytestmark = pytest.mark.unit


def _plant_decoder(verifier=None):
    return codec.Decoder(codec.plant_allow_list(ground=[(255, None)]),
                         wanted=(mavlink2.MAVLINK_MSG_ID_HEARTBEAT,), verifier=verifier)


def test_a_datagram_of_2800_heartbeats_costs_64_frames_and_one_drop():
    hb = codec.Encoder(255, 190).heartbeat(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID)
    big = hb * (60_000 // len(hb))
    assert len(big) // len(hb) > 2800
    dec = _plant_decoder()
    out = dec.decode(big)
    assert len(out) == codec.MAX_FRAMES_PER_DATAGRAM == 64
    assert dec.drops == {codec.DROP_BUDGET: 1}
    assert len(dec.decode(hb * 64)) == 64 and dec.drops[codec.DROP_BUDGET] == 1   # 64 fit exactly
    assert len(dec.decode(hb * 65)) == 64 and dec.drops[codec.DROP_BUDGET] == 2


def test_wrong_key_frames_past_the_budget_are_not_even_verified():
    key = os.urandom(32)
    wrong = signing.Signer(os.urandom(32), link_id=3)
    enc = codec.Encoder(255, 190, signer=wrong)
    data = b"".join(enc.heartbeat(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID)
                    for _ in range(500))
    v = signing.Verifier(key)
    dec = _plant_decoder(v)
    assert dec.decode(data) == []
    assert dec.drops[signing.DROP_BAD_SIGNATURE] == 64 and dec.drops[codec.DROP_BUDGET] == 1


def test_a_source_of_only_garbage_is_blocked_then_given_a_clean_slate():
    g = SourceGate(strikes=4, block_s=1.0)
    bad, good = ("127.0.0.1", 1), ("127.0.0.1", 2)
    for _ in range(4):
        assert g.admit(bad, 0.0)
        g.report(bad, False, 0.0)
    assert not g.admit(bad, 0.5) and g.turned_away == 1 and g.blocks == 1
    assert g.admit(good, 0.5)                     # another source is not affected
    assert g.admit(bad, 1.0)                      # the block is over
    g.report(bad, True, 1.0)                      # it now sends something valid: known good
    for _ in range(100):
        g.report(bad, False, 1.0)                 # garbage from a known peer costs only itself
    assert g.admit(bad, 1.1) and g.blocks == 1


def test_the_gate_table_is_bounded():
    g = SourceGate(strikes=10, max_sources=16)
    for p in range(1000):
        g.report(("10.0.0.1", p), False, 0.0)
    assert len(g._bad) <= 16


def test_frames_signed_with_the_key_but_refused_count_as_authentic_not_garbage():
    key = os.urandom(32)
    enc = codec.Encoder(255, 190, signer=signing.Signer(key, link_id=1))
    frame = enc.heartbeat(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID)
    v = signing.Verifier(key)
    dec = _plant_decoder(v)
    assert len(dec.decode(frame)) == 1 and v.authentic == 1
    assert dec.decode(frame) == [] and dec.drops[signing.DROP_REPLAY] == 1   # the same frame again
    assert v.authentic == 2                   # a genuine signature: the gate must not block it
    wrong = codec.Encoder(255, 190, signer=signing.Signer(os.urandom(32), link_id=1))
    dec.decode(wrong.heartbeat(mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID))
    assert v.authentic == 2 and dec.drops[signing.DROP_BAD_SIGNATURE] == 1

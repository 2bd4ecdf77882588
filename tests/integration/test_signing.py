"""MAVLink 2 signing at the codec: key files, interoperation with pymavlink in
both directions, 100 % rejection of unsigned / MAVLink 1 / wrong-key / replayed frames, a forged
far-future frame that blocks nothing, a bounded stream table, timestamps that only increase
across restarts, and liveness that an unsigned HEARTBEAT cannot refresh."""

from __future__ import annotations

import os
import random

import pytest
from support import fuzz

from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.codec import signing

pytestmark = pytest.mark.integration

KEY = bytes(range(1, 33))
OTHER = bytes(range(101, 133))


def _signing(identity=codec.COMPANION, key=KEY, link_id=0, tmp=None):
    clock = signing.TimestampClock(None if tmp is None else tmp / f"ts-{identity}-{link_id}")
    return signing.Signing(signing.Signer(key, link_id, clock), signing.Verifier(key))


def _plant_dec(key=KEY, **kw):
    return fuzz.target_decoder("plant", signing.Verifier(key, **kw))


# --------------------------------------------------------------------------------------------
# key files


def test_a_key_file_of_32_raw_bytes_or_64_hex_digits_is_read(tmp_path):
    raw = tmp_path / "raw.key"
    raw.write_bytes(KEY)
    hx = tmp_path / "hex.key"
    hx.write_text(KEY.hex() + "\n")
    raw.chmod(0o600)
    hx.chmod(0o600)
    assert signing.load_key(raw) == KEY and signing.load_key(hx) == KEY


@pytest.mark.parametrize("content", [b"", b"\x01" * 31, b"\x01" * 33, b"z" * 64,
                                     KEY.hex()[:-1].encode()])
def test_a_key_file_of_the_wrong_size_is_a_clear_error_that_never_shows_the_key(tmp_path, content):
    p = tmp_path / "bad.key"
    p.write_bytes(content)
    with pytest.raises(signing.SigningKeyError) as ei:
        signing.load_key(p)
    msg = str(ei.value)
    assert str(p) in msg and "expected 32 raw bytes or 64 hexadecimal digits" in msg
    assert f"found {len(content)} bytes" in msg
    if content:
        assert content.hex() not in msg and repr(content) not in msg and "zzzz" not in msg


def test_a_missing_or_unreadable_key_file_is_a_clear_error(tmp_path):
    with pytest.raises(signing.SigningKeyError, match="not found"):
        signing.load_key(tmp_path / "nope.key")
    with pytest.raises(signing.SigningKeyError, match="is a directory"):
        signing.load_key(tmp_path)
    (tmp_path / "afile").write_bytes(b"")
    with pytest.raises(signing.SigningKeyError, match="cannot be read: Not a directory"):
        signing.load_key(tmp_path / "afile" / "key")  # unreadable even for root
    p = tmp_path / "locked.key"
    p.write_bytes(KEY)
    p.chmod(0)
    try:
        if os.access(p, os.R_OK):  # root reads anything
            pytest.skip("running as root: a mode-000 file is still readable")
        with pytest.raises(signing.SigningKeyError, match="cannot be read"):
            signing.load_key(p)
    finally:
        p.chmod(0o600)


def test_nothing_prints_the_key():
    s = _signing()
    text = repr(s.signer) + repr(s.verifier) + str(s.stats())
    assert KEY.hex() not in text and repr(KEY) not in text


# --------------------------------------------------------------------------------------------
# interoperation


def test_frames_signed_by_pymavlink_with_an_explicit_link_id_are_accepted():
    mav = mavlink2.MAVLink(None, *codec.COMPANION)
    # what mavutil's setup_signing(key, sign_outgoing=True, link_id=7) does
    mav.signing.secret_key, mav.signing.link_id = KEY, 7
    mav.signing.timestamp, mav.signing.sign_outgoing = signing.wall_timestamp(), True
    dec = _plant_dec()
    for k in range(50):
        f = mavlink2.MAVLink_set_actuator_control_target_message(1000 + k, 0, 1, 1,
                                                                 [0.1] + [0.0] * 7).pack(mav)
        assert f[2] & 1 and len(dec.decode(f)) == 1
    assert list(dec.verifier.streams) == [(7, 1, 191)]
    assert dec.drop_total() == 0


def test_pymavlink_verifies_our_signed_frames_and_rejects_them_with_another_key():
    enc = codec.Encoder(*codec.COMPANION, signer=signing.Signer(KEY, link_id=3))
    frames = [enc.set_actuator_control_target(1000 + k, (0.1, 0.0, 0.0)) for k in range(20)]
    frames.append(enc.heartbeat(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                                mavlink2.MAV_AUTOPILOT_INVALID))
    good = mavlink2.MAVLink(None)
    good.signing.secret_key = KEY
    msgs = good.parse_buffer(b"".join(frames))
    assert len(msgs) == 21 and good.signing.badsig_count == 0
    assert all(m.get_signed() and m.get_link_id() == 3 for m in msgs)
    bad = mavlink2.MAVLink(None)
    bad.signing.secret_key = OTHER
    refused = 0
    for f in frames:
        try:
            assert not bad.parse_buffer(f)
        except mavlink2.MAVError:  # pymavlink raises "Invalid signature"
            refused += 1
    assert refused == 21 and bad.signing.badsig_count == 21


# --------------------------------------------------------------------------------------------
# rejection


def test_unsigned_mavlink1_wrong_key_and_replayed_commands_are_rejected_every_time():
    dec = _plant_dec()
    h = fuzz.Hostile("plant", seed=3, key=KEY)
    genuine = codec.Encoder(*codec.COMPANION, signer=signing.Signer(KEY, link_id=0))
    gcs = codec.Encoder(*codec.GCS, signer=signing.Signer(KEY, link_id=0))
    recorded = []
    accepted = 0
    n = 2000
    for k in range(n):
        f = genuine.set_actuator_control_target(1000 * k, (0.1, 0.0, 0.0)) if k % 2 else \
            gcs.param_set(codec.PLANT, "MAVAUG_D2", -12.0)
        recorded.append(f)
        accepted += len(dec.decode(f))
    assert accepted == n
    h.recorded = recorded
    for cat, reason in (("unsigned", signing.DROP_UNSIGNED), ("mavlink1", signing.DROP_UNSIGNED_V1),
                        ("wrong_key", signing.DROP_BAD_SIGNATURE), ("replay", signing.DROP_REPLAY),
                        ("forged_future", signing.DROP_BAD_SIGNATURE)):
        before = dec.drops[reason]
        got = sum(len(dec.decode(h.make(cat))) for _ in range(n))
        assert got == 0, cat
        assert dec.drops[reason] - before == n, cat
    # and the genuine streams go on
    assert dec.decode(genuine.set_actuator_control_target(5_000_000, (0.0, 0.0, 0.0)))


def test_every_command_id_needs_a_signature_commands_and_heartbeats_included():
    dec = _plant_dec()
    e = codec.Encoder(*codec.GCS)
    c = codec.Encoder(*codec.COMPANION)
    for f in (e.param_set(codec.PLANT, "MAVAUG_D2", -12.0),
              e.command_long(codec.PLANT, codec.CMD_SIM_CLEAR_FAULTS),
              mavlink2.MAVLink_command_int_message(1, 1, 0, codec.CMD_SIM_CLEAR_FAULTS,
                                                   0, 0, 0, 0, 0, 0, 0, 0, 0)
              .pack(mavlink2.MAVLink(None, *codec.GCS)),
              c.set_actuator_control_target(1, (0.5, 0.0, 0.0)),
              c.heartbeat(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID)):
        assert dec.decode(f) == []
    # all five, COMMAND_INT included: the vehicle decodes it (it answers a ground station's
    # COMMAND_INT as its COMMAND_LONG), so it needs a signature like every other command
    assert dec.drops[signing.DROP_UNSIGNED] == 5
    assert dec.ignored == 0


def test_a_forged_far_future_frame_does_not_block_the_next_genuine_one():
    dec = _plant_dec()
    enc = codec.Encoder(*codec.COMPANION, signer=signing.Signer(KEY, link_id=0))
    assert dec.decode(enc.set_actuator_control_target(1, (0.1, 0.0, 0.0)))
    h = fuzz.Hostile("plant", seed=4, key=KEY)
    for _ in range(100):
        assert dec.decode(h.forged_future()) == []
    assert dec.decode(enc.set_actuator_control_target(2, (0.1, 0.0, 0.0)))
    # pymavlink's own check, for comparison: one forged frame blocks the genuine stream
    theirs = mavlink2.MAVLink(None)
    theirs.signing.secret_key = KEY

    def pymavlink_accepts(frame) -> bool:
        try:
            return bool(theirs.parse_buffer(frame))
        except mavlink2.MAVError:
            return False

    assert pymavlink_accepts(enc.set_actuator_control_target(3, (0.0, 0.0, 0.0)))
    assert not pymavlink_accepts(h.forged_future())
    assert not pymavlink_accepts(enc.set_actuator_control_target(4, (0.1, 0.0, 0.0)))


def test_the_stream_table_stays_bounded_under_forged_and_genuine_stream_floods():
    dec = _plant_dec()
    h = fuzz.Hostile("plant", seed=5, key=KEY)
    for _ in range(20000):
        dec.decode(h.forged_streams())
    assert len(dec.verifier.streams) == 0 and dec.drops[signing.DROP_BAD_SIGNATURE] > 0
    # even key holders with 1,000 different (link, component) streams: at most 64 kept
    rng = random.Random(0)
    firsts = {}
    for _ in range(1000):
        link = rng.randrange(256)
        sysid, comp = rng.choice((codec.COMPANION, codec.GCS, (255, 0), (245, 190)))
        enc = codec.Encoder(sysid, comp, signer=signing.Signer(KEY, link_id=link))
        f = enc.param_request_read(codec.PLANT, "TRQ_LIM_P")
        firsts.setdefault((link, sysid, comp), f)
        dec.decode(f)
        assert len(dec.verifier.streams) <= 64
    assert dec.verifier.evicted > 0
    # a replay of an evicted stream's old frame is not taken for a new stream
    evicted = [f for k, f in firsts.items() if k not in dec.verifier.streams]
    before = dec.drops[signing.DROP_OLD_STREAM]
    assert all(dec.decode(f) == [] for f in evicted)
    assert dec.drops[signing.DROP_OLD_STREAM] - before == len(evicted)


def test_a_new_stream_older_than_a_minute_is_refused():
    now = signing.wall_timestamp()
    dec = _plant_dec()
    old = codec.Encoder(*codec.COMPANION, signer=signing.Signer(KEY, 0, signing.TimestampClock(
        None, wall=lambda: now - 61 * signing.UNITS_PER_S)))
    assert dec.decode(old.set_actuator_control_target(1, (0.0, 0.0, 0.0))) == []
    assert dec.drops[signing.DROP_OLD_STREAM] == 1


def test_unsigned_frames_are_accepted_only_for_ids_listed_as_harmless():
    dec = _plant_dec(unsigned_ok=[mavlink2.MAVLINK_MSG_ID_PARAM_REQUEST_READ])
    e = codec.Encoder(*codec.GCS)
    assert dec.decode(e.param_request_read(codec.PLANT, "TRQ_LIM_P"))
    assert dec.decode(e.param_set(codec.PLANT, "MAVAUG_D2", -1.0)) == []


# --------------------------------------------------------------------------------------------
# timestamps


def test_signing_timestamps_only_increase_across_restarts_crashes_and_a_clock_going_back(tmp_path):
    state = tmp_path / "key.ts-1-191-0"
    wall = [signing.wall_timestamp()]
    clock = signing.TimestampClock(state, reserve_s=10.0, wall=lambda: wall[0])
    used = [clock.next() for _ in range(1000)]  # faster than the wall clock
    clock.close()                                # clean exit
    c2 = signing.TimestampClock(state, wall=lambda: wall[0])
    assert c2.next() > max(used)
    used += [c2.next() for _ in range(10)]
    # a crash (no close), with the wall clock set back an hour
    wall[0] -= 3600 * signing.UNITS_PER_S
    c3 = signing.TimestampClock(state, wall=lambda: wall[0])
    t3 = c3.next()
    assert t3 > max(used)
    # a run longer than its reservation renews it before using what is beyond
    wall[0] += 3600 * signing.UNITS_PER_S  # the clock is right again
    for _ in range(5):
        wall[0] += 7 * signing.UNITS_PER_S
        t = c3.next()
        assert int(state.read_text()) > t
    assert c3.persists >= 4
    assert [p.name for p in tmp_path.iterdir()] == [state.name]  # atomic: no temporary left


def test_a_bad_state_file_is_a_clear_error(tmp_path):
    p = tmp_path / "ts"
    p.write_text("not a number")
    with pytest.raises(signing.SigningKeyError, match="not a timestamp"):
        signing.TimestampClock(p)
    with pytest.raises(signing.SigningKeyError, match="cannot be read: Not a directory"):
        signing.TimestampClock(p / "ts")  # under a regular file: unreadable even for root
    with pytest.raises(signing.SigningKeyError, match="cannot be written"):
        signing.TimestampClock(tmp_path / "no-such-dir" / "ts")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as root: a read-only directory is still writable")
        with pytest.raises(signing.SigningKeyError, match="cannot be written"):
            signing.TimestampClock(ro / "ts")
    finally:
        ro.chmod(0o700)


def test_from_key_file_keeps_one_state_file_per_identity_next_to_the_key(tmp_path):
    k = tmp_path / "k"
    k.write_bytes(KEY)
    k.chmod(0o600)
    a = signing.from_key_file(k, *codec.COMPANION)
    b = signing.from_key_file(k, *codec.PLANT)
    assert a.signer.clock.state_path != b.signer.clock.state_path
    assert a.signer.clock.state_path.parent == tmp_path


# --------------------------------------------------------------------------------------------
# liveness


def test_an_unsigned_heartbeat_never_makes_the_plant_wait_for_a_companion(tmp_path):
    from mavaug.config import load_scenario
    from mavaug.mavlink.links.udp import UdpLink
    from sitl_plant.endpoint import PlantEndpoint
    from sitl_plant.sim import Plant
    link = UdpLink("udp:127.0.0.1:0")
    try:
        ep = PlantEndpoint(Plant(load_scenario("paper-load").vehicle), [link],
                           signing=_signing(codec.PLANT))
        active = (mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                  mavlink2.MAV_STATE_ACTIVE)
        addr = ("127.0.0.1", 9)
        for f in (codec.Encoder(*codec.COMPANION).heartbeat(*active),
                  codec.Encoder(*codec.COMPANION,
                                signer=signing.Signer(OTHER, 0)).heartbeat(*active),
                  mavlink2.MAVLink_heartbeat_message(*active,
                                                     3).pack(mavlink2.MAVLink(None,
                                                                              *codec.COMPANION),
                                                             force_mavlink1=True)):
            ep._handle_datagram(link, f, addr)
            assert not ep._companion_live()
        assert ep.stats.drops[signing.DROP_UNSIGNED] == 1
        assert ep.stats.drops[signing.DROP_BAD_SIGNATURE] == 1
        assert ep.stats.drops[signing.DROP_UNSIGNED_V1] == 1
        signed_hb = codec.Encoder(*codec.COMPANION,
                                  signer=signing.Signer(KEY, 0)).heartbeat(*active)
        ep._handle_datagram(link, signed_hb, addr)
        assert ep._companion_live()
    finally:
        link.close()


def test_an_unsigned_vehicle_heartbeat_is_not_a_vehicle_for_a_signed_companion():
    from mavaug.companion import Companion, VehicleNotFound
    from mavaug.config import law_for, load_scenario
    from mavaug.mavlink.links.udp import UdpLink
    sc = load_scenario("paper-load")
    link = UdpLink("udp:127.0.0.1:0")
    comp = Companion(link, law_for("l1", sc), sc.vehicle, quiet=True, out=lambda s: None,
                     signing=_signing(codec.COMPANION))
    tx = UdpLink(f"udpout:127.0.0.1:{link.local_address[1]}")
    import threading
    stop = threading.Event()

    def spoof():
        e = codec.Encoder(*codec.PLANT)
        while not stop.is_set():
            tx.send(e.heartbeat(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_GENERIC))
            stop.wait(0.02)

    t = threading.Thread(target=spoof, daemon=True)
    t.start()
    try:
        with pytest.raises(VehicleNotFound):
            comp.connect(timeout_s=0.5)
        assert comp.dec.drops[signing.DROP_UNSIGNED] > 5
    finally:
        stop.set()
        t.join(2)
        tx.close()
        comp.close()

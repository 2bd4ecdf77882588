"""Per-peer stream rates (sitl_plant/session.py): the companion gets every tick, the other peers
(ground stations; all peers while no companion has been heard) every 10th tick's streams at
500 Hz (EndpointConfig.gcs_stream_hz = 50), with the heartbeat, SYS_STATUS and SERVO_OUTPUT_RAW
as before, and GET_MESSAGE_INTERVAL tells each asker its own rate."""

from __future__ import annotations

import pytest

from mavaug.config import load_scenario
from mavaug.mavlink import codec, mavlink2
from sitl_plant.session import EVERYONE, EndpointConfig, Others, PlantSession
from sitl_plant.sim import Plant

pytestmark = pytest.mark.unit

COMP, GCS = "companion", "gcs"
TICK = {"HIGHRES_IMU", "ATTITUDE", "ATTITUDE_QUATERNION", "ACTUATOR_CONTROL_TARGET"}


def _types(send) -> list:
    return [m.get_type()
            for m in mavlink2.MAVLink(None, *codec.GCS).parse_buffer(b"".join(send.frames))]


def _session(**kw):
    return PlantSession(Plant(load_scenario("paper-load").vehicle),
                        EndpointConfig(lockstep=False, **kw))


def _interval(s, peer) -> int:
    cmd = codec.CommandLong(*codec.GCS, *codec.PLANT, mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL, 0,
                            (float(mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU), 0, 0, 0, 0, 0, 0))
    (send,) = s.on_samples(peer, [(cmd, b"")], 0.0)
    (mi,) = [m for m in mavlink2.MAVLink(None, *codec.GCS).parse_buffer(b"".join(send.frames))
             if m.get_type() == "MESSAGE_INTERVAL"]
    return mi.interval_us


def test_a_ground_station_gets_every_tenth_tick_and_the_companion_every_tick():
    s = _session()
    (send,) = s.begin_tick(0.0)                      # no companion yet: every peer at 50 Hz
    assert send.to is EVERYONE and TICK <= set(_types(send)) and "HEARTBEAT" in _types(send)
    s.end_tick(0.0)
    for k in range(1, 10):
        assert s.begin_tick(0.001 * k) == []         # nothing due on ticks 1..9
        s.end_tick(0.001 * k)
    (send,) = s.begin_tick(0.01)
    assert send.to is EVERYONE and TICK <= set(_types(send))
    s.end_tick(0.01)
    assert _interval(s, GCS) == 20000
    hb = codec.Heartbeat(*codec.COMPANION, mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                         mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                         mavlink2.MAV_STATE_ACTIVE)
    s.on_samples(COMP, [(hb, b"")], 0.0)
    to_comp, to_gcs = 0, {}
    for k in range(11, 111):
        sends = s.begin_tick(0.001 * k)
        (c,) = [x for x in sends if x.to == COMP]
        assert TICK <= set(_types(c))                    # the companion: every tick
        to_comp += 1
        for x in sends:
            if type(x.to) is Others:
                assert x.to.peer == COMP and not x.relayed
                for t in _types(x):
                    to_gcs[t] = to_gcs.get(t, 0) + 1
        s.end_tick(0.001 * k)
    assert to_comp == 100
    assert all(to_gcs[t] == 10 for t in TICK), to_gcs     # the others: every 10th tick
    assert to_gcs["SERVO_OUTPUT_RAW"] == 10                # 50 Hz, as for everyone
    assert to_gcs.get("HEARTBEAT", 0) == 0                 # not due within 0.1 s
    assert _interval(s, GCS) == 20000 and _interval(s, COMP) == 2000


def test_gcs_stream_hz_0_keeps_every_peer_on_every_tick():
    s = _session(gcs_stream_hz=0.0)
    s.on_samples(COMP, [(codec.Heartbeat(*codec.COMPANION, mavlink2.MAV_TYPE_ONBOARD_CONTROLLER,
                                         mavlink2.MAV_AUTOPILOT_INVALID, 0, 0,
                                         mavlink2.MAV_STATE_ACTIVE), b"")],
                 0.0)
    for k in range(5):
        (send,) = s.begin_tick(0.001 * k)
        assert send.to is EVERYONE and TICK <= set(_types(send))
        s.end_tick(0.001 * k)

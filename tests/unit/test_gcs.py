"""What the vehicle answers a ground station (sitl_plant/gcs.py through PlantSession), with no
socket: frames are built by pymavlink as a client would and the answers parsed by pymavlink."""

from __future__ import annotations

import importlib
import math
import struct

import pytest

from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.codec.framing import crc16
from sitl_plant import gcs
from sitl_plant.session import EndpointConfig, PlantSession

pytestmark = pytest.mark.unit

QGC = (255, 190)
PEER = "gcs"


def _session():
    from mavaug.config import load_scenario
    from sitl_plant.sim import Plant
    return PlantSession(Plant(load_scenario("paper-load").vehicle), EndpointConfig(lockstep=False))


def _ask(s, msg, src=QGC, now=12.5):
    """Send pymavlink message ``msg`` from ``src`` through the session's decoder; the frames
    answered (all to the asker) joined."""
    frame = msg.pack(mavlink2.MAVLink(None, *src))
    items = s.decode(frame)
    assert items, f"the vehicle's decoder dropped {msg.get_type()}: {dict(s.dec.drops)}"
    sends = s.on_samples(PEER, items, now)
    assert all(x.to == PEER for x in sends)
    return b"".join(f for x in sends for f in x.frames)


def _parse(data: bytes) -> list:
    return mavlink2.MAVLink(None, *QGC).parse_buffer(data) or []


def _cmd(s, command, *params, src=QGC):
    p = list(params) + [0.0] * (7 - len(params))
    return _parse(_ask(s, mavlink2.MAVLink_command_long_message(1, 1, command, 0, *p), src))


def _protocol_version(data: bytes):
    """The PROTOCOL_VERSION frame in ``data`` (pymavlink 2.4.50 cannot parse id 300): its
    (version, min, max), with the CRC checked against CRC extra 217."""
    i = 0
    while i < len(data):
        plen, msgid = data[i + 1], data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
        end = i + 10 + plen
        if msgid == 300:
            assert struct.unpack_from("<H", data, end)[0] == crc16(data[i:end], end - i, 217)
            payload = data[i + 10:end] + bytes(22 - plen)
            return struct.unpack("<HHH", payload[:6])
        i = end + 2
    return None


def test_autopilot_version_says_what_is_true():
    s = _session()
    ack, ver = _cmd(s, mavlink2.MAV_CMD_REQUEST_MESSAGE,
                    float(mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED and (ack.target_system,
                                                           ack.target_component) == QGC
    caps = ver.capabilities
    for name in ("MAVLINK2", "PARAM_FLOAT", "COMMAND_INT", "PARAM_ENCODE_C_CAST"):
        assert caps & getattr(mavlink2, "MAV_PROTOCOL_CAPABILITY_" + name), name
    assert caps & 1024  # SET_ACTUATOR_TARGET in the MAVLink definition
    for name in ("FTP", "MISSION_INT", "MISSION_FENCE", "MISSION_RALLY", "TERRAIN",
                 "PARAM_ENCODE_BYTEWISE", "SET_ATTITUDE_TARGET"):
        assert not caps & getattr(mavlink2, "MAV_PROTOCOL_CAPABILITY_" + name), name
    from mavaug.config.cli_types import distribution_version
    assert ver.flight_sw_version == gcs.flight_sw_version(distribution_version())
    assert ver.uid == gcs.UID != 0 and bytes(ver.uid2) == gcs.UID2 and any(gcs.UID2)
    (_, again) = _cmd(_session(), mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1.0)
    assert again.uid == ver.uid and bytes(again.uid2) == bytes(ver.uid2)  # stable


@pytest.mark.parametrize("version, word", [
    ("1.2.3", 0x010203FF), ("0.1.0", 0x000100FF), ("0.2.0.dev3", 0x00020000),
    ("2.5", 0x020500FF), ("1.0+local", 0x01000000), ("unknown (not installed)", 0)])
def test_flight_sw_version_packs_major_minor_patch_and_type(version, word):
    assert gcs.flight_sw_version(version) == word


def test_protocol_version_by_command_and_by_request_message():
    s = _session()
    for command, p1 in ((mavlink2.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1.0),
                        (mavlink2.MAV_CMD_REQUEST_MESSAGE, 300.0)):
        data = _ask(s,
                    mavlink2.MAVLink_command_long_message(1, 1, command, 0, p1, 0, 0, 0, 0, 0, 0))
        ack = next(m for m in _parse(data) if m.get_type() == "COMMAND_ACK")
        assert ack.command == command and ack.result == mavlink2.MAV_RESULT_ACCEPTED
        assert _protocol_version(data) == (200, 200, 200)


@pytest.mark.parametrize("mission_type",
                         [mavlink2.MAV_MISSION_TYPE_MISSION, mavlink2.MAV_MISSION_TYPE_FENCE,
                          mavlink2.MAV_MISSION_TYPE_RALLY])
def test_mission_download_counts_zero_of_the_type_asked(mission_type):
    s = _session()
    (count,) = _parse(_ask(s, mavlink2.MAVLink_mission_request_list_message(1, 1, mission_type)))
    assert count.get_type() == "MISSION_COUNT" and count.count == 0
    assert count.mission_type == mission_type
    assert (count.target_system, count.target_component) == QGC
    (ack,) = _parse(_ask(s, mavlink2.MAVLink_mission_count_message(1, 1, 3, mission_type)))
    assert ack.get_type() == "MISSION_ACK" and ack.type == mavlink2.MAV_MISSION_UNSUPPORTED
    assert ack.mission_type == mission_type
    (ack,) = _parse(_ask(s, mavlink2.MAVLink_mission_clear_all_message(1, 1, mission_type)))
    assert ack.type == mavlink2.MAV_MISSION_ACCEPTED
    # addressed to another vehicle: not ours to answer
    assert _ask(s, mavlink2.MAVLink_mission_request_list_message(7, 1, mission_type)) == b""


def _ftp(seq, session, opcode, data=b""):
    body = struct.pack("<HBBBBBBI", seq, session, opcode, len(data), 0, 0, 0, 0) + data
    return mavlink2.MAVLink_file_transfer_protocol_message(0, 1, 1, body + bytes(251 - len(body)))


def test_mavftp_is_nakked_so_clients_fall_back_to_the_parameter_protocol():
    s = _session()
    (nak,) = _parse(_ask(s, _ftp(41, 182, 4, b"@PARAM/param.pack\x00")))   # OpenFileRO
    assert nak.get_type() == "FILE_TRANSFER_PROTOCOL"
    assert (nak.target_system, nak.target_component) == QGC
    seq, session, opcode, size, req_opcode = struct.unpack_from("<HBBBB", bytes(nak.payload))
    assert (seq, session, opcode, size, req_opcode) == (42, 182, 129, 1, 4)
    assert nak.payload[12] == 7  # ERR_UnknownCommand
    (nak,) = _parse(_ask(s, _ftp(0xFFFF, 3, 1)))     # TerminateSession; seq wraps
    assert struct.unpack_from("<HBBBB", bytes(nak.payload)) == (0, 3, 129, 1, 1)
    assert _ask(s, _ftp(5, 3, 128)) == b""            # an ACK is an answer: never answered


def test_timesync_and_ping_are_answered_and_answers_are_not():
    s = _session()
    (ts,) = _parse(_ask(s, mavlink2.MAVLink_timesync_message(0, 123456789), now=12.5))
    assert ts.get_type() == "TIMESYNC" and ts.tc1 == 12_500_000_000 and ts.ts1 == 123456789
    assert _ask(s, mavlink2.MAVLink_timesync_message(5, 123456789)) == b""
    (pong,) = _parse(_ask(s, mavlink2.MAVLink_ping_message(777, 9, 0, 0)))
    assert (pong.time_usec, pong.seq, pong.target_system, pong.target_component) == \
        (777, 9, *QGC)
    assert _ask(s, mavlink2.MAVLink_ping_message(777, 9, 1, 1)) == b""


def test_message_intervals_are_reported_and_the_companions_streams_cannot_be_slowed():
    s = _session()
    # a ground station gets the per-tick streams at gcs_stream_hz (50 Hz), the companion at 500
    dt_us = int(round(1e6 / s.cfg.gcs_stream_hz))
    want = {mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU: dt_us, mavlink2.MAVLINK_MSG_ID_ATTITUDE: dt_us,
            mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: dt_us,
            mavlink2.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET: dt_us,
            mavlink2.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: int(round(1e6 / s.cfg.servo_rate_hz)),
            mavlink2.MAVLINK_MSG_ID_HEARTBEAT: int(round(s.cfg.heartbeat_period_s * 1e6)),
            mavlink2.MAVLINK_MSG_ID_SYS_STATUS: int(round(s.cfg.heartbeat_period_s * 1e6)),
            mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT: 0}
    for msgid, interval in want.items():
        ack, mi = _cmd(s, mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL, float(msgid))
        assert ack.result == mavlink2.MAV_RESULT_ACCEPTED
        assert (mi.message_id, mi.interval_us) == (msgid, interval)
    imu = float(mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU)
    assert _cmd(s, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, imu, float(dt_us))[0].result == \
        mavlink2.MAV_RESULT_ACCEPTED
    assert _cmd(s, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, imu,
                0.0)[0].result == mavlink2.MAV_RESULT_ACCEPTED
    for interval in (100000.0, 2000.0, -1.0, float("nan")):
        got = _cmd(s, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, imu, interval)
        assert got[0].result == mavlink2.MAV_RESULT_DENIED
        if interval == interval:
            assert got[1].get_type() == "STATUSTEXT" and "fixed" in got[1].text
    assert _cmd(s, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL,
                float(mavlink2.MAVLINK_MSG_ID_GPS_RAW_INT),
                1e5)[0].result == mavlink2.MAV_RESULT_DENIED
    (send,) = s.begin_tick(0.0)  # the tick still carries every stream the companion needs
    types = [m.get_type() for m in _parse(b"".join(send.frames))]
    assert {"HIGHRES_IMU", "ATTITUDE", "ATTITUDE_QUATERNION",
            "ACTUATOR_CONTROL_TARGET"} <= set(types)


def test_heartbeat_and_sys_status_describe_a_simulated_vehicle():
    from pymavlink import mavutil
    s = _session()
    msgs = {m.get_type(): m for m in _parse(b"".join(s.periodic(0.0)))}
    hb, st = msgs["HEARTBEAT"], msgs["SYS_STATUS"]
    assert hb.base_mode & mavlink2.MAV_MODE_FLAG_HIL_ENABLED
    assert hb.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == 0
    assert not hb.base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert mavutil.mode_string_v10(hb) == "Mode(0x000000b0)"   # not an ArduCopter mode name
    assert st.onboard_control_sensors_health & mavlink2.MAV_SYS_STATUS_GEOFENCE       # no breach
    assert not st.onboard_control_sensors_present & mavlink2.MAV_SYS_STATUS_GEOFENCE  # no fence
    gyro = mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO
    assert st.onboard_control_sensors_present & st.onboard_control_sensors_health & gyro
    (hello,) = _parse(s.hello())
    assert hello.base_mode == hb.base_mode


def _handled():
    return {codec.CMD_SIM_CLEAR_FAULTS, codec.CMD_MAVAUG_ENGAGE, mavlink2.MAV_CMD_REQUEST_MESSAGE,
            mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
            mavlink2.MAV_CMD_REQUEST_PROTOCOL_VERSION,
            mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL}


def test_every_other_command_of_the_dialect_is_unsupported_as_long_and_as_int():
    s = _session()
    cmds = sorted(set(mavlink2.enums["MAV_CMD"]) - _handled() - {mavlink2.MAV_CMD_ENUM_END})
    assert len(cmds) > 100
    for cmd in cmds:
        (ack,) = _cmd(s, cmd, float("nan"), 1.0)
        assert (ack.command, ack.result) == (cmd, mavlink2.MAV_RESULT_UNSUPPORTED), cmd
        (ack,
         ) = _parse(_ask(s, mavlink2.MAVLink_command_int_message(1, 1, 0, cmd, 0, 0, *([0.0] * 4),
                                                                 0, 0, 0.0)))
        assert (ack.command, ack.result) == (cmd, mavlink2.MAV_RESULT_UNSUPPORTED), cmd
    ack, ver = _parse(_ask(s, mavlink2.MAVLink_command_int_message(
        1, 1, 0, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0, 0,
        float(mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION),
        0.0, 0.0, 0.0, 0, 0, 0.0)))
    assert ack.result == mavlink2.MAV_RESULT_ACCEPTED and ver.get_type() == "AUTOPILOT_VERSION"


def test_the_fuzz_reference_decodes_what_the_vehicle_decodes():
    from support.fuzz_targets import PLANT_WANTED
    assert set(PLANT_WANTED) == set(_session().dec.wanted)


_DROPPED = ("MAV_PROTOCOL_CAPABILITY_MAVLINK2", "MAV_PROTOCOL_CAPABILITY_COMMAND_INT",
            "MAV_CMD_REQUEST_PROTOCOL_VERSION", "MAV_CMD_GET_MESSAGE_INTERVAL",
            "MAV_MODE_FLAG_HIL_ENABLED", "MAV_SYS_STATUS_GEOFENCE", "MAV_MISSION_UNSUPPORTED",
            "MAVLINK_MSG_ID_AUTOPILOT_VERSION", "FIRMWARE_VERSION_TYPE_OFFICIAL")


def test_a_pymavlink_without_the_constants_still_answers(monkeypatch):
    """A release that drops names (as 2.4.50 dropped MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET
    and PROTOCOL_VERSION): the module falls back to the definition's values, the same answers
    go out, nothing raises."""
    before = (gcs.CAPABILITIES, gcs.BASE_MODE, gcs.SENSORS_HEALTH, gcs.CMD_REQUEST_PROTOCOL_VERSION)
    assert not hasattr(mavlink2, "MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET")
    assert not hasattr(mavlink2, "MAVLink_protocol_version_message")
    try:
        for name in _DROPPED:
            monkeypatch.delattr(mavlink2, name)
        importlib.reload(gcs)
        assert (gcs.CAPABILITIES, gcs.BASE_MODE, gcs.SENSORS_HEALTH,
                gcs.CMD_REQUEST_PROTOCOL_VERSION) == before
        s = _session()
        data = _ask(s, mavlink2.MAVLink_command_long_message(1, 1, 519, 0, 1, 0, 0, 0, 0, 0, 0))
        assert _parse(data)[0].result == 0 and _protocol_version(data) == (200, 200, 200)
        ack, mi = _cmd(s, 510, float(mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU))
        assert ack.result == 0 and mi.interval_us == int(round(1e6 / s.cfg.gcs_stream_hz))
        ack, ver = _cmd(s, mavlink2.MAV_CMD_REQUEST_MESSAGE, 148.0)
        assert ver.capabilities == before[0] and ver.flight_sw_version != 0
        (count,) = _parse(_ask(s, mavlink2.MAVLink_mission_count_message(1, 1, 2, 1)))
        assert count.type == 3
        hb = {m.get_type(): m for m in _parse(b"".join(s.periodic(0.0)))}["HEARTBEAT"]
        assert hb.base_mode == before[1]
    finally:
        monkeypatch.undo()
        importlib.reload(gcs)
    assert math.isfinite(gcs.CAPABILITIES) and gcs.CAPABILITIES == before[0]

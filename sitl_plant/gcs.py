"""What the vehicle answers a ground station: pure (no sockets, no clock), called by
:class:`sitl_plant.session.PlantSession`.

A stock client (QGroundControl, MAVSDK, MAVProxy) asks the same things on connect as it asks
PX4's or ArduPilot's SITL; each request gets the answer they give, or an explicit refusal
(docs/MAVLINK.md, "What the vehicle answers", has the table):

- AUTOPILOT_VERSION: :data:`CAPABILITIES` (only what is true), ``flight_sw_version`` from the
  package version (:func:`flight_sw_version`), a stable ``uid`` / ``uid2`` (:data:`UID`);
- PROTOCOL_VERSION: version 200 (MAVLink 2, the only version the vehicle sends);
- MISSION_REQUEST_LIST: MISSION_COUNT 0 of the type asked (mission, fence, rally: the vehicle
  holds no plan); an upload (MISSION_COUNT) gets MISSION_ACK MAV_MISSION_UNSUPPORTED;
  MISSION_CLEAR_ALL gets MISSION_ACK ACCEPTED (the plan is empty);
- FILE_TRANSFER_PROTOCOL: a NAK with ERR_UnknownCommand for every request opcode (there is no
  MAVFTP server), so MAVProxy and QGC fall back to PARAM_REQUEST_LIST at once;
- TIMESYNC with tc1 = 0: TIMESYNC (tc1 = the responder's time in ns, ts1 echoed); PING with
  target 0: PING (time_usec and seq echoed, to the sender);
- MAV_CMD_SET_MESSAGE_INTERVAL / MAV_CMD_GET_MESSAGE_INTERVAL: see :class:`Streams`.

Every constant and message class is looked up by name with a fallback
(:func:`mavaug.mavlink.codec.identities.mav_const`): pymavlink releases drop names
(``MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET`` and PROTOCOL_VERSION are gone from 2.4.50), and
a missing name must never crash the vehicle. Symbols: ``dt_s`` control period (s, vehicle
time), ``interval_us`` a stream's interval (us, vehicle time), ``now_ns`` the responder's
clock (ns).
"""

from __future__ import annotations

import hashlib
import math
import re
import struct
from dataclasses import dataclass

from mavaug.mavlink import codec
from mavaug.mavlink.codec import messages
from mavaug.mavlink import mavlink2


def _k(name: str, fallback: int) -> int:
    return codec.mav_const(name, fallback)


# Message ids (the MAVLink definition's values as fallbacks)
ID_HEARTBEAT = _k("MAVLINK_MSG_ID_HEARTBEAT", 0)
ID_SYS_STATUS = _k("MAVLINK_MSG_ID_SYS_STATUS", 1)
ID_ATTITUDE = _k("MAVLINK_MSG_ID_ATTITUDE", 30)
ID_ATTITUDE_QUATERNION = _k("MAVLINK_MSG_ID_ATTITUDE_QUATERNION", 31)
ID_SERVO_OUTPUT_RAW = _k("MAVLINK_MSG_ID_SERVO_OUTPUT_RAW", 36)
ID_ATTITUDE_TARGET = _k("MAVLINK_MSG_ID_ATTITUDE_TARGET", 83)
ID_ACTUATOR_CONTROL_TARGET = _k("MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET", 140)
ID_AUTOPILOT_VERSION = _k("MAVLINK_MSG_ID_AUTOPILOT_VERSION", 148)
ID_HIGHRES_IMU = _k("MAVLINK_MSG_ID_HIGHRES_IMU", 105)
ID_PROTOCOL_VERSION = _k("MAVLINK_MSG_ID_PROTOCOL_VERSION", 300)
#: the per-tick streams: the companion's inputs, one datagram a tick to every peer
#: what ground stations send on connect, answered here (the session decodes these too)
GROUND_REQUEST_IDS = tuple(_k(f"MAVLINK_MSG_ID_{n}", i) for n, i in (
    ("COMMAND_INT", 75), ("MISSION_REQUEST_LIST", 43), ("MISSION_COUNT", 44),
    ("MISSION_CLEAR_ALL", 45), ("FILE_TRANSFER_PROTOCOL", 110), ("TIMESYNC", 111), ("PING", 4)))
TICK_STREAMS = (ID_HIGHRES_IMU, ID_ATTITUDE, ID_ATTITUDE_QUATERNION, ID_ACTUATOR_CONTROL_TARGET)

# Commands
CMD_REQUEST_MESSAGE = _k("MAV_CMD_REQUEST_MESSAGE", 512)
CMD_REQUEST_AUTOPILOT_CAPABILITIES = _k("MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES", 520)
CMD_REQUEST_PROTOCOL_VERSION = _k("MAV_CMD_REQUEST_PROTOCOL_VERSION", 519)
CMD_SET_MESSAGE_INTERVAL = _k("MAV_CMD_SET_MESSAGE_INTERVAL", 511)
CMD_GET_MESSAGE_INTERVAL = _k("MAV_CMD_GET_MESSAGE_INTERVAL", 510)

# Results
RESULT_ACCEPTED = _k("MAV_RESULT_ACCEPTED", 0)
RESULT_DENIED = _k("MAV_RESULT_DENIED", 2)
RESULT_UNSUPPORTED = _k("MAV_RESULT_UNSUPPORTED", 3)
RESULT_FAILED = _k("MAV_RESULT_FAILED", 4)
MISSION_ACCEPTED = _k("MAV_MISSION_ACCEPTED", 0)
MISSION_UNSUPPORTED = _k("MAV_MISSION_UNSUPPORTED", 3)

#: AUTOPILOT_VERSION capabilities, only what is true: MAVLink 2 framing; PARAM_VALUE/PARAM_SET
#: values as floats, an INT32 one as its value cast to float (ArduPilot's C cast, not PX4's
#: byte-wise copy); COMMAND_INT accepted like COMMAND_LONG; SET_ACTUATOR_CONTROL_TARGET taken
#: from the companion (bit 1024 in the MAVLink definition, since reserved, which pymavlink
#: 2.4.50 no longer names). Not claimed: missions (no plan is ever held: downloads count 0),
#: fence, rally, FTP, terrain, set attitude/position targets.
CAPABILITIES = (_k("MAV_PROTOCOL_CAPABILITY_MAVLINK2", 8192)
                | _k("MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT", 2)
                | _k("MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST", 131072)
                | _k("MAV_PROTOCOL_CAPABILITY_COMMAND_INT", 8)
                | _k("MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET", 1024))

#: HEARTBEAT base_mode: the simulated motors run and the baseline holds the attitude from tick
#: 0 (SAFETY_ARMED, STABILIZE_ENABLED); HIL_ENABLED says it is a simulation ("all motors /
#: actuators are blocked"). No custom modes exist, so CUSTOM_MODE_ENABLED is clear and
#: custom_mode 0 (MAVProxy shows "Mode(0x000000b0)", not an ArduCopter mode name).
BASE_MODE = (_k("MAV_MODE_FLAG_SAFETY_ARMED", 128) | _k("MAV_MODE_FLAG_STABILIZE_ENABLED", 16)
             | _k("MAV_MODE_FLAG_HIL_ENABLED", 32))
MAV_TYPE = _k("MAV_TYPE_QUADROTOR", 2)
MAV_AUTOPILOT = _k("MAV_AUTOPILOT_GENERIC", 0)
MAV_STATE = _k("MAV_STATE_ACTIVE", 4)

#: SYS_STATUS sensors: present, enabled and healthy (the simulated IMU, the baseline's rate and
#: attitude control, the motor outputs). The GEOFENCE bit is set in ``health`` only: there is no
#: fence, so none is breached (a clear health bit reads as a breach in MAVProxy).
SENSORS = (_k("MAV_SYS_STATUS_SENSOR_3D_GYRO", 1) | _k("MAV_SYS_STATUS_SENSOR_3D_ACCEL", 2)
           | _k("MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL", 1024)
           | _k("MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION", 2048)
           | _k("MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS", 32768))
SENSORS_HEALTH = SENSORS | _k("MAV_SYS_STATUS_GEOFENCE", 1048576)

# MAVFTP (the FTP header: seq uint16, session, opcode, size, req_opcode, burst_complete, pad,
# offset uint32; then data). Values from the MAVLink FTP protocol.
FTP_HEADER = struct.Struct("<HBBBBBBI")
FTP_OP_ACK, FTP_OP_NAK = 128, 129
FTP_ERR_UNKNOWN_COMMAND = 7
FTP_PAYLOAD_LEN = 251


def flight_sw_version(version: str) -> int:
    """AUTOPILOT_VERSION ``flight_sw_version`` of a package version ``"MAJOR.MINOR.PATCH..."``:
    major << 24 | minor << 16 | patch << 8 | FIRMWARE_VERSION_TYPE (OFFICIAL for a plain
    release, DEV for anything else, e.g. ``0.2.0.dev3`` or ``1.0+local``; 0 for an unparsable
    version).

    Parameters
    ----------
    version : str
        The package version.

    Returns
    -------
    int
        The 32-bit field.
    """
    m = re.match(r"(\d+)\.(\d+)(?:\.(\d+))?(.*)$", version.strip())
    if m is None:
        return 0
    major, minor, patch = (min(int(x or 0), 255) for x in m.group(1, 2, 3))
    kind = (_k("FIRMWARE_VERSION_TYPE_OFFICIAL", 255) if m.group(4) == ""
            else _k("FIRMWARE_VERSION_TYPE_DEV", 0))
    return (major << 24) | (minor << 16) | (patch << 8) | kind


def _package_version() -> str:
    from mavaug.config.cli_types import distribution_version
    return distribution_version()


_UID_DIGEST = hashlib.sha256(b"mavaug sitl_plant vehicle 1/1").digest()
#: a stable hardware id: the same for every run and machine (a simulated vehicle has no chip id)
UID = int.from_bytes(_UID_DIGEST[:8], "little")
UID2 = _UID_DIGEST[8:26]


class ProtocolVersionMessage(mavlink2.MAVLink_message):
    """PROTOCOL_VERSION (id 300, CRC extra 217, 22 bytes), for a pymavlink that lacks it
    (2.4.50's common dialect does): the MAVLink definition's layout."""

    id = 300
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash",
                  "library_version_hash"]
    ordered_fieldnames = fieldnames
    crc_extra = 217
    unpacker = struct.Struct("<HHH8s8s")

    def __init__(self, version: int, min_version: int, max_version: int,
                 spec_version_hash: bytes, library_version_hash: bytes):
        mavlink2.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash = spec_version_hash
        self.library_version_hash = library_version_hash

    def pack(self, mav, force_mavlink1: bool = False) -> bytes:
        """The message's frame (pymavlink's ``MAVLink_message.pack``).

        Parameters
        ----------
        mav : pymavlink MAVLink
            The encoder state (sequence, ids, signing).
        force_mavlink1 : bool
            pymavlink's flag; the message is MAVLink 2 only.

        Returns
        -------
        bytes
            The frame.
        """
        return self._pack(mav, self.crc_extra, self.unpacker.pack(
            self.version, self.min_version, self.max_version, bytes(self.spec_version_hash),
            bytes(self.library_version_hash)), force_mavlink1=force_mavlink1)


def _msg_class(name: str, fallback=None):
    return getattr(mavlink2, name, fallback)


# ----------------------------------------------------------------------------------------------
# the messages


def heartbeat(enc) -> bytes:
    """The vehicle's HEARTBEAT (:data:`BASE_MODE`, custom_mode 0, MAV_STATE_ACTIVE).

    Parameters
    ----------
    enc : Encoder
        The vehicle's encoder (its system and component id, sequence, signing).

    Returns
    -------
    bytes
        The frame.
    """
    return enc.pack(mavlink2.MAVLink_heartbeat_message(MAV_TYPE, MAV_AUTOPILOT, BASE_MODE, 0,
                                                       MAV_STATE,
                                                       3))


def sys_status(enc, load_permille: int = 0, drop_rate_comm: int = 0, errors_comm: int = 0,
               errors_count=(0, 0, 0, 0)) -> bytes:
    """SYS_STATUS: :data:`SENSORS` present and enabled, :data:`SENSORS_HEALTH` healthy; load
    (permille), drop_rate_comm (c%), errors_comm and errors_count1..4 as given (each clipped to
    its field); no battery (voltage 0xFFFF, current and remaining -1: not measured).

    Parameters
    ----------
    enc : Encoder
        The vehicle's encoder (its system and component id, sequence, signing).
    load_permille : int
        The loop's load, permille.
    drop_rate_comm : int
        Datagrams dropped, in 1/100 %.
    errors_comm : int
        Frames refused.
    errors_count : sequence of 4 int
        errors_count1..4.

    Returns
    -------
    bytes
        The frame.
    """
    ec = [max(0, min(int(x), 0xFFFF)) for x in errors_count]
    return enc.pack(mavlink2.MAVLink_sys_status_message(
        SENSORS, SENSORS, SENSORS_HEALTH, max(0, min(int(load_permille), 1000)), 0xFFFF, -1, -1,
        max(0, min(int(drop_rate_comm), 10000)), max(0, min(int(errors_comm), 0xFFFF)), *ec))


def autopilot_version(enc, version: str | None = None) -> bytes:
    """AUTOPILOT_VERSION: :data:`CAPABILITIES`, ``flight_sw_version`` of the package version
    (``version``, default the installed one), :data:`UID` / :data:`UID2`; no vendor, product,
    board or custom version (0).

    Parameters
    ----------
    enc : Encoder
        The vehicle's encoder (its system and component id, sequence, signing).
    version : str, optional
        The package version to report.

    Returns
    -------
    bytes
        The frame.
    """
    sw = flight_sw_version(_package_version() if version is None else version)
    return enc.pack(mavlink2.MAVLink_autopilot_version_message(
        CAPABILITIES, sw, 0, 0, 0, b"\x00" * 8, b"\x00" * 8, b"\x00" * 8, 0, 0, UID, UID2))


def protocol_version(enc) -> bytes:
    """PROTOCOL_VERSION: version 200 and min = max = 200 (the vehicle sends MAVLink 2 only);
    hashes 0 (not known to a pymavlink program).

    Parameters
    ----------
    enc : Encoder
        The vehicle's encoder (its system and component id, sequence, signing).

    Returns
    -------
    bytes
        The frame.
    """
    cls = _msg_class("MAVLink_protocol_version_message", ProtocolVersionMessage)
    return enc.pack(cls(200, 200, 200, b"\x00" * 8, b"\x00" * 8))


def mission_count(enc, asker, mission_type: int) -> bytes:
    """MISSION_COUNT 0 to ``asker`` (sysid, compid), ``mission_type`` echoed.

    Parameters
    ----------
    enc : Encoder
        The vehicle's encoder (its system and component id, sequence, signing).
    asker : (int, int)
        The asker's (system id, component id).
    mission_type : int
        MAV_MISSION_TYPE of the request.

    Returns
    -------
    bytes
        The frame.
    """
    return enc.pack(mavlink2.MAVLink_mission_count_message(asker[0], asker[1], 0, mission_type))


def mission_ack(enc, asker, mission_type: int, result: int) -> bytes:
    """MISSION_ACK ``result`` (MAV_MISSION_RESULT) to ``asker``, ``mission_type`` echoed.

    Parameters
    ----------
    enc : Encoder
        The vehicle's encoder (its system and component id, sequence, signing).
    asker : (int, int)
        The asker's (system id, component id).
    mission_type : int
        MAV_MISSION_TYPE of the request.
    result : int
        MAV_MISSION_RESULT.

    Returns
    -------
    bytes
        The frame.
    """
    return enc.pack(mavlink2.MAVLink_mission_ack_message(asker[0], asker[1], result, mission_type))


def ftp_nak(enc, asker, request) -> bytes | None:
    """The NAK (ERR_UnknownCommand) answering the MAVFTP packet ``request`` (its payload bytes)
    from ``asker``, or None for a packet too short to hold a header, or one that is itself an
    answer (ACK / NAK): seq = the request's + 1, its session and opcode (as req_opcode).

    Parameters
    ----------
    enc : Encoder
        The vehicle's encoder (its system and component id, sequence, signing).
    asker : (int, int)
        The asker's (system id, component id).
    request : bytes
        The FILE_TRANSFER_PROTOCOL payload.

    Returns
    -------
    bytes or None
        The frame.
    """
    if len(request) < FTP_HEADER.size:
        return None
    seq, session, opcode, _size, _req, _burst, _pad, _ofs = FTP_HEADER.unpack_from(request)
    if opcode in (FTP_OP_ACK, FTP_OP_NAK):
        return None
    body = FTP_HEADER.pack((seq + 1) & 0xFFFF, session, FTP_OP_NAK, 1, opcode, 0, 0, 0)
    body += bytes((FTP_ERR_UNKNOWN_COMMAND,))
    body += bytes(FTP_PAYLOAD_LEN - len(body))
    return enc.pack(mavlink2.MAVLink_file_transfer_protocol_message(0, asker[0], asker[1], body))


def timesync(enc, now_ns: int, ts1_ns: int) -> bytes:
    """TIMESYNC answer: tc1 = ``now_ns`` (at least 1, as 0 marks a request), ts1 echoed.

    Parameters
    ----------
    enc : Encoder
        The vehicle's encoder (its system and component id, sequence, signing).
    now_ns : int
        The vehicle's time, ns.
    ts1_ns : int
        The request's ts1, ns.

    Returns
    -------
    bytes
        The frame.
    """
    return enc.pack(mavlink2.MAVLink_timesync_message(max(1, int(now_ns)), int(ts1_ns)))


def ping(enc, asker, time_usec: int, seq: int) -> bytes:
    """PING answer to ``asker``: time_usec and seq echoed.

    Parameters
    ----------
    enc : Encoder
        The vehicle's encoder (its system and component id, sequence, signing).
    asker : (int, int)
        The asker's (system id, component id).
    time_usec : int
        The request's time, us.
    seq : int
        The request's sequence number.

    Returns
    -------
    bytes
        The frame.
    """
    return enc.pack(mavlink2.MAVLink_ping_message(time_usec, seq, asker[0], asker[1]))


def message_interval(enc, msgid: int, interval_us: int) -> bytes:
    """MESSAGE_INTERVAL of ``msgid``: ``interval_us`` (> 0 sent at that interval, 0 not
    available).

    Parameters
    ----------
    enc : Encoder
        The vehicle's encoder (its system and component id, sequence, signing).
    msgid : int
        The message id.
    interval_us : int
        The interval, us.

    Returns
    -------
    bytes
        The frame.
    """
    return enc.pack(mavlink2.MAVLink_message_interval_message(msgid, interval_us))


# ----------------------------------------------------------------------------------------------
# the streams


@dataclass(frozen=True)
class Streams:
    """What the vehicle sends on its own, and at which interval (us of vehicle time).

    The intervals are fixed: the per-tick streams (:data:`TICK_STREAMS`) are the companion's
    inputs and go out every tick to it, so a ground station must not be able to slow them (the
    companion would see missed ticks and fade u_a out); a ground station gets them every
    ``tick_every`` ticks (``EndpointConfig.gcs_stream_hz``, 50 Hz), the interval it is told.
    HEARTBEAT, SYS_STATUS, SERVO_OUTPUT_RAW and ATTITUDE_TARGET go to all peers alike. So
    MAV_CMD_SET_MESSAGE_INTERVAL is ACCEPTED only when it changes nothing (the interval in
    force, or 0 = "default"), else DENIED with a STATUSTEXT saying why; a message the vehicle
    does not stream is DENIED. MAV_CMD_GET_MESSAGE_INTERVAL is ACCEPTED and answered with
    MESSAGE_INTERVAL (0 for a message not streamed).
    """

    dt_s: float
    servo_every: int          # ticks between SERVO_OUTPUT_RAW; 0 = not sent
    heartbeat_period_s: float
    tick_every: int = 1       # ticks between the per-tick streams (a ground station's, slower)

    def interval_us(self, msgid: int) -> int:
        """The interval of ``msgid`` (us), 0 if the vehicle does not stream it.

        Parameters
        ----------
        msgid : int
            A message id.

        Returns
        -------
        int
            The interval, us.
        """
        if msgid in TICK_STREAMS:
            return int(round(self.tick_every * self.dt_s * 1e6))
        if msgid in (ID_SERVO_OUTPUT_RAW, ID_ATTITUDE_TARGET):     # sent together
            return int(round(self.servo_every * self.dt_s * 1e6)) if self.servo_every else 0
        if msgid in (ID_HEARTBEAT, ID_SYS_STATUS):
            return int(round(self.heartbeat_period_s * 1e6))
        return 0

    def set_interval(self, msgid: int, requested_us: float) -> tuple:
        """(MAV_RESULT, reason or None) for MAV_CMD_SET_MESSAGE_INTERVAL(``msgid``,
        ``requested_us``: -1 disable, 0 default, > 0 an interval).

        Parameters
        ----------
        msgid : int
            A message id.
        requested_us : float
            The interval asked for, us (-1, 0 or > 0).

        Returns
        -------
        result : int
            MAV_RESULT_ACCEPTED when it asks for the interval streamed (or the default), else
            MAV_RESULT_DENIED: the intervals are fixed.
        reason : str or None
            Why it was denied.
        """
        have = self.interval_us(msgid)
        if have == 0:
            return RESULT_DENIED, f"message {msgid} is not streamed"
        if requested_us == 0 or (math.isfinite(requested_us)
                                 and abs(requested_us - have) <= 0.001 * have):
            return RESULT_ACCEPTED, None
        return RESULT_DENIED, f"message {msgid} interval is fixed at {have} us"


def _msgid(x) -> int | None:
    """A message id from a command's float parameter, or None if it is not one."""
    if not (isinstance(x, float | int) and math.isfinite(x)) or x != int(x) or not 0 <= x < 2**24:
        return None
    return int(x)


def answer_command(enc, cmd: int, params, streams: Streams, requested) -> tuple:
    """The answer to a ground station's command ``cmd`` with ``params`` (7 floats): ``(result,
    frames, reason)``, frames to send after the COMMAND_ACK, reason (or None) for a STATUSTEXT.
    ``requested(msgid)`` builds a message the session holds (HEARTBEAT, SYS_STATUS, ...) or
    returns None. A command not handled here is MAV_RESULT_UNSUPPORTED.

    Parameters
    ----------
    enc : Encoder
        The vehicle's encoder (its system and component id, sequence, signing).
    cmd : int
        MAV_CMD.
    params : sequence of 7 float
        param1..param7.
    streams : Streams
        The vehicle's streams.
    requested : callable
        ``requested(msgid) -> bytes or None``.

    Returns
    -------
    result : int
        MAV_RESULT.
    frames : list of bytes
        To send after the COMMAND_ACK.
    reason : str or None
        For a STATUSTEXT.
    """
    if cmd == CMD_REQUEST_MESSAGE or cmd == CMD_REQUEST_AUTOPILOT_CAPABILITIES:
        want = ID_AUTOPILOT_VERSION if cmd == CMD_REQUEST_AUTOPILOT_CAPABILITIES \
            else _msgid(params[0])
        msg = requested(want) if want is not None else None
        if msg is None:
            return RESULT_DENIED, [], None
        return RESULT_ACCEPTED, [msg], None
    if cmd == CMD_REQUEST_PROTOCOL_VERSION:
        return RESULT_ACCEPTED, [protocol_version(enc)], None
    if cmd == CMD_GET_MESSAGE_INTERVAL:
        want = _msgid(params[0])
        if want is None:
            return RESULT_DENIED, [], None
        return RESULT_ACCEPTED, [message_interval(enc, want, streams.interval_us(want))], None
    if cmd == CMD_SET_MESSAGE_INTERVAL:
        want = _msgid(params[0])
        if want is None or not isinstance(params[1], float | int) or params[1] != params[1]:
            return RESULT_DENIED, [], None
        result, why = streams.set_interval(want, float(params[1]))
        return result, [], why
    return RESULT_UNSUPPORTED, [], None


def requested_message(enc, msgid: int, sys_status_frame):
    """The frame MAV_CMD_REQUEST_MESSAGE(``msgid``) gets, or None: HEARTBEAT, SYS_STATUS
    (``sys_status_frame()``), AUTOPILOT_VERSION, PROTOCOL_VERSION.

    Parameters
    ----------
    enc : Encoder
        The vehicle's encoder (its system and component id, sequence, signing).
    msgid : int
        The message id asked for.
    sys_status_frame : callable
        Builds the session's SYS_STATUS frame.

    Returns
    -------
    bytes or None
        The frame.
    """
    if msgid == ID_HEARTBEAT:
        return heartbeat(enc)
    if msgid == ID_SYS_STATUS:
        return sys_status_frame()
    if msgid == ID_AUTOPILOT_VERSION:
        return autopilot_version(enc)
    if msgid == ID_PROTOCOL_VERSION:
        return protocol_version(enc)
    return None


# ----------------------------------------------------------------------------------------------
# the requests that are not commands

#: the sample types :func:`answer_request` handles
REQUESTS = (messages.MissionRequestList, messages.MissionCount, messages.MissionClearAll,
            messages.FileTransfer,
            messages.Timesync, messages.Ping)


def _for_vehicle(ev, plant=(1, 1)) -> bool:
    return ev.target_system in (0, plant[0]) and ev.target_component in (0, plant[1])


def answer_request(enc, ev, now_ns: int, plant=(1, 1)) -> list:
    """The frames answering the request sample ``ev`` (one of :data:`REQUESTS`) sent at the
    responder's time ``now_ns``; [] for one not addressed to the vehicle ``plant`` (sysid,
    compid), a TIMESYNC or PING that is itself an answer, or a malformed FTP packet.

    Parameters
    ----------
    enc : Encoder
        The vehicle's encoder (its system and component id, sequence, signing).
    ev : event
        The request (a codec event).
    now_ns : int
        The responder's time, ns.
    plant : (int, int)
        The vehicle's (system id, component id).

    Returns
    -------
    list of bytes
        The frames.
    """
    asker = (ev.sysid, ev.compid)
    tp = type(ev)
    if tp is messages.Timesync:
        return [timesync(enc, now_ns, ev.ts1_ns)] if ev.tc1_ns == 0 else []
    if tp is messages.Ping:
        return [ping(enc, asker, ev.time_usec, ev.seq)] if ev.target_system == 0 else []
    if not _for_vehicle(ev, plant):
        return []
    if tp is messages.MissionRequestList:
        return [mission_count(enc, asker, ev.mission_type)]
    if tp is messages.MissionCount:
        return [mission_ack(enc, asker, ev.mission_type, MISSION_UNSUPPORTED)]
    if tp is messages.MissionClearAll:
        return [mission_ack(enc, asker, ev.mission_type, MISSION_ACCEPTED)]
    if tp is messages.FileTransfer:
        nak = ftp_nak(enc, asker, ev.payload)
        return [nak] if nak is not None else []
    return []

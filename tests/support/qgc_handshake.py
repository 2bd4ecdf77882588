"""A QGroundControl-style connect, scripted with pymavlink over a real UDP socket.

The requests QGC sends a new vehicle, in the order of its InitialConnectStateMachine: a GCS
HEARTBEAT from 255/190 and SYSTEM_TIME, REQUEST_MESSAGE AUTOPILOT_VERSION, REQUEST_MESSAGE
PROTOCOL_VERSION (older QGC and MAVSDK: MAV_CMD_REQUEST_PROTOCOL_VERSION), REQUEST_MESSAGE
COMPONENT_METADATA, COMPONENT_INFORMATION and AVAILABLE_MODES (refused: QGC goes on at a
refusal), the parameter download (MAVFTP first, then PARAM_REQUEST_LIST), the mission, fence and
rally downloads (MISSION_REQUEST_LIST x 3, each closed with MISSION_ACK), then what its vehicle
code sends later: message intervals (SET / GET), TIMESYNC, REQUEST_MESSAGE HOME_POSITION, and a
COMMAND_INT. Each step waits for its answer up to a deadline and records what came and how long
it took (s); :func:`run` returns them. A step whose answer never came has ``answered`` False.
"""

from __future__ import annotations

import os
import socket
import struct
import time
from dataclasses import dataclass, field

os.environ.setdefault("MAVLINK20", "1")
from pymavlink.dialects.v20 import common  # noqa: E402

QGC = (255, 190)
VEHICLE = (1, 1)
# message ids pymavlink 2.4.50's common dialect does not name (the MAVLink definition's values)
COMPONENT_INFORMATION, COMPONENT_METADATA, AVAILABLE_MODES = 395, 397, 435


@dataclass
class Step:
    name: str
    answered: bool = False
    latency_s: float = float("nan")
    detail: dict = field(default_factory=dict)


def protocol_version_in(data: bytes):
    """(version, min_version, max_version) of a PROTOCOL_VERSION frame (id 300) in the datagram
    ``data`` with a good CRC (extra 217), or None: pymavlink 2.4.50 cannot parse id 300."""
    from mavaug.mavlink.codec.framing import crc16
    i = 0
    while i + 12 <= len(data) and data[i] == 0xFD:
        plen = data[i + 1]
        msgid = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
        end = i + 10 + plen
        sig = 13 if data[i + 2] & 1 else 0
        if msgid == 300 and end + 2 <= len(data) and \
                struct.unpack_from("<H", data, end)[0] == crc16(data[i:end], end - i, 217):
            return struct.unpack("<HHH", (data[i + 10:end] + bytes(22))[:6])
        i = end + 2 + sig
    return None


class Client:
    """One UDP socket bound on ``port`` (the vehicle sends there), answering to the address the
    vehicle's datagrams come from; every message received is parsed by pymavlink."""

    def __init__(self, port: int):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.sock.settimeout(0.05)
        self.mav = common.MAVLink(None, *QGC)
        self.mav.robust_parsing = True
        self.vehicle_addr = None
        self.raw: list = []  # datagrams that held a frame pymavlink could not parse

    def close(self):
        self.sock.close()

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.vehicle_addr)

    def _recv(self):
        try:
            data, addr = self.sock.recvfrom(65536)
        except TimeoutError:
            return None, []
        self.vehicle_addr = addr
        return data, [m for m in (self.mav.parse_buffer(data) or [])
                      if m.get_type() != "BAD_DATA"]

    def until(self, pred, timeout_s: float):
        """Receive until ``pred(data, msgs)`` returns something true, or ``timeout_s`` passed:
        (value or None, seconds waited)."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            data, msgs = self._recv()
            if data is None:
                continue
            v = pred(data, msgs)
            if v:
                return v, time.monotonic() - t0
        return None, time.monotonic() - t0


def _cmd(command, *params, target=VEHICLE):
    p = list(params) + [0.0] * (7 - len(params))
    return common.MAVLink_command_long_message(target[0], target[1], command, 0, *p)


def _ack_for(command):
    def pred(_data, msgs):
        return next((m for m in msgs if m.get_type() == "COMMAND_ACK" and m.command == command
                     and (m.target_system, m.target_component) == QGC), None)
    return pred


def _msg(type_name, cond=lambda m: True):
    def pred(_data, msgs):
        return next((m for m in msgs if m.get_type() == type_name and cond(m)), None)
    return pred


def _ftp_open(path: bytes):
    body = struct.pack("<HBBBBBBI", 0, 1, 4, len(path), 0, 0, 0, 0) + path
    return common.MAVLink_file_transfer_protocol_message(0, *VEHICLE, body + bytes(251 - len(body)))


def run(port: int, step_timeout_s: float = 30.0) -> list:
    """The connect sequence against a vehicle that sends to ``port``: a list of :class:`Step`."""
    c = Client(port)
    steps: list = []

    def step(name, send, pred, **detail):
        s = Step(name)
        if send is not None:
            c.send(send)
        v, s.latency_s = c.until(pred, step_timeout_s)
        s.answered = bool(v)
        s.detail = {k: f(v) for k, f in detail.items()} if v else {}
        steps.append(s)
        return v

    try:
        step("vehicle HEARTBEAT", None, _msg("HEARTBEAT", lambda m: m.get_srcComponent() == 1),
             base_mode=lambda m: m.base_mode)
        c.send(common.MAVLink_heartbeat_message(common.MAV_TYPE_GCS, common.MAV_AUTOPILOT_INVALID,
                                                0, 0, common.MAV_STATE_ACTIVE, 3))
        c.send(common.MAVLink_system_time_message(int(time.time() * 1e6), 0))  # never answered
        step("AUTOPILOT_VERSION", _cmd(common.MAV_CMD_REQUEST_MESSAGE,
                                       float(common.MAVLINK_MSG_ID_AUTOPILOT_VERSION)),
             _msg("AUTOPILOT_VERSION"), capabilities=lambda m: m.capabilities,
             uid=lambda m: m.uid)
        step("PROTOCOL_VERSION", _cmd(common.MAV_CMD_REQUEST_MESSAGE, 300.0),
             lambda data, _m: protocol_version_in(data), version=lambda v: v[0])
        step("MAV_CMD_REQUEST_PROTOCOL_VERSION", _cmd(common.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1.0),
             lambda data, _m: protocol_version_in(data), version=lambda v: v[0])
        for name, msgid in (("COMPONENT_METADATA", COMPONENT_METADATA),
                            ("COMPONENT_INFORMATION", COMPONENT_INFORMATION),
                            ("AVAILABLE_MODES", AVAILABLE_MODES)):
            step(f"REQUEST_MESSAGE {name}", _cmd(common.MAV_CMD_REQUEST_MESSAGE, float(msgid)),
                 _ack_for(common.MAV_CMD_REQUEST_MESSAGE), result=lambda m: m.result)
        step("MAVFTP @PARAM/param.pack", _ftp_open(b"@PARAM/param.pack"),
             _msg("FILE_TRANSFER_PROTOCOL", lambda m: m.target_system == QGC[0]),
             opcode=lambda m: m.payload[3], error=lambda m: m.payload[12])
        seen: dict = {}

        def all_params(_data, msgs):
            for m in msgs:
                if m.get_type() == "PARAM_VALUE":
                    seen[m.param_index] = m
            n = next(iter(seen.values())).param_count if seen else -1
            return len(seen) == n and n > 0 and seen

        step("PARAM_REQUEST_LIST", common.MAVLink_param_request_list_message(*VEHICLE), all_params,
             count=len)
        for mt, name in ((common.MAV_MISSION_TYPE_MISSION, "mission"),
                         (common.MAV_MISSION_TYPE_FENCE, "fence"),
                         (common.MAV_MISSION_TYPE_RALLY, "rally")):
            step(f"MISSION_REQUEST_LIST {name}",
                 common.MAVLink_mission_request_list_message(*VEHICLE, mt),
                 _msg("MISSION_COUNT", lambda m, mt=mt: m.mission_type == mt),
                 count=lambda m: m.count)
            c.send(common.MAVLink_mission_ack_message(*VEHICLE, common.MAV_MISSION_ACCEPTED, mt))
        step("SET_MESSAGE_INTERVAL ATTITUDE 10 Hz",
             _cmd(common.MAV_CMD_SET_MESSAGE_INTERVAL, float(common.MAVLINK_MSG_ID_ATTITUDE), 1e5),
             _ack_for(common.MAV_CMD_SET_MESSAGE_INTERVAL), result=lambda m: m.result)
        step("GET_MESSAGE_INTERVAL ATTITUDE",
             _cmd(common.MAV_CMD_GET_MESSAGE_INTERVAL, float(common.MAVLINK_MSG_ID_ATTITUDE)),
             _msg("MESSAGE_INTERVAL"), interval_us=lambda m: m.interval_us)
        ts1 = time.monotonic_ns()
        step("TIMESYNC", common.MAVLink_timesync_message(0, ts1),
             _msg("TIMESYNC", lambda m: m.ts1 == ts1 and m.tc1 != 0), tc1=lambda m: m.tc1)
        step("REQUEST_MESSAGE HOME_POSITION",
             _cmd(common.MAV_CMD_REQUEST_MESSAGE, float(common.MAVLINK_MSG_ID_HOME_POSITION)),
             _ack_for(common.MAV_CMD_REQUEST_MESSAGE), result=lambda m: m.result)
        step("COMMAND_INT DO_REPOSITION",
             common.MAVLink_command_int_message(*VEHICLE, 0, common.MAV_CMD_DO_REPOSITION, 0, 0,
                                                -1.0, 0.0, 0.0, 0.0, 0, 0, 10.0),
             _ack_for(common.MAV_CMD_DO_REPOSITION), result=lambda m: m.result)
    finally:
        c.close()
    return steps

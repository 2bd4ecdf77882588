"""MAVLink 2 codec: bytes in, typed and validated samples out; typed values in, bytes out.

No sockets, no clock (h11 style). The link hands :meth:`Decoder.decode` one UDP datagram at a
time; the decoder frames it itself, so a bad datagram can never cost the next one (pymavlink's
stream parser would carry a corrupted length byte over into the following frames,
docs/DESIGN.md section 3). Every frame is checked, in this order, before any logic sees it:

1. framing: magic byte, header, incompat flags, length inside the datagram;
2. the message id is known to the common dialect;
3. the source (sysid, compid) is on the allow-list for that message id;
4. the message id is one the caller wants (else ``ignored``, no further work);
5. CRC (with the message's crc_extra);
5a. with a signing :class:`~mavaug.mavlink.signing.Verifier`: the signature, then the
    timestamp (unsigned, MAVLink 1, wrong-key and replayed frames are dropped here, and
    nothing about a frame is remembered before its signature checked out);
5b. payload length no longer than the message;
6. pymavlink decodes the payload;
7. field validation: finite numbers, physical ranges, unit quaternions, and time stamps that do
   not go backwards per (source, message id).

Each failure drops the frame and counts it under one reason in :attr:`Decoder.drops`
(a ``collections.Counter``, reason -> count; the reasons are the ``DROP_*`` constants). A
framing failure drops the rest of its datagram, because its frame boundaries can no longer be
trusted; everything else drops one frame.

Wire conventions (docs/DESIGN.md section 3)
--------------------------------------------
- Identities: plant :data:`PLANT` = (1, 1), companion :data:`COMPANION` = (1, 191); the command
  line tools speak as a ground station, :data:`GCS` = (255, 190).
- Torques are normalised to [-1, 1] by the plant's per-axis torque limit, published as the
  parameters :data:`TORQUE_LIMIT_PARAMS` (``TRQ_LIM_R``, ``TRQ_LIM_P``, ``TRQ_LIM_Y``, N m).
- ``ACTUATOR_CONTROL_TARGET`` group 0: controls[0..2] = u_b / limit; ``SET_ACTUATOR_CONTROL_TARGET``
  group 0: controls[0..2] = u_a / limit, time_usec echoing the tick it answers.
- :data:`CMD_MAVAUG_ENGAGE` (MAV_CMD_USER_1, param1 = 1 engage, 0 disengage) to the companion;
  :data:`CMD_SIM_CLEAR_FAULTS` (MAV_CMD_USER_2) to the plant. Both answered by COMMAND_ACK.
"""

from __future__ import annotations

import math
import struct
from collections import Counter
from dataclasses import dataclass
from typing import Iterable

from mavaug.mavlink import mavlink2 as _m
from mavaug.mavlink import signing as _signing

# --------------------------------------------------------------------------------------------
# Wire constants

PLANT = (1, 1)
COMPANION = (1, _m.MAV_COMP_ID_ONBOARD_COMPUTER)  # (1, 191)
GCS = (255, _m.MAV_COMP_ID_MISSIONPLANNER)        # (255, 190)

TORQUE_LIMIT_PARAMS = ("TRQ_LIM_R", "TRQ_LIM_P", "TRQ_LIM_Y")
CMD_MAVAUG_ENGAGE = _m.MAV_CMD_USER_1
CMD_SIM_CLEAR_FAULTS = _m.MAV_CMD_USER_2

MSG = _m  # re-export of the dialect for MAVLINK_MSG_ID_* and enums

# Physical plausibility bounds for validation.
GYRO_MAX_RAD_S = 50.0        # ~2900 deg/s, above any MEMS gyro's range
ACCEL_MAX_M_S2 = 2000.0      # ~200 g
QUAT_NORM_TOL = 1.0e-3       # | |q| - 1 | allowed (float32 on the wire leaves ~1e-7)
ANGLE_TOL_RAD = 1.0e-3
NORMALISED_MAX = 1.0 + 1.0e-6  # normalised torque on the wire; float32 rounding of 1.0 is exact
#: this many consecutive backwards time stamps from one source, each above the one before (a
#: clock that started again), are taken as a restart of that source, and re-based
TIME_REBASE_AFTER = 25

# Drop reasons
DROP_BAD_MAGIC = "bad_magic"
DROP_TRUNCATED = "truncated"
DROP_BAD_INCOMPAT = "bad_incompat_flags"
DROP_UNKNOWN_ID = "unknown_id"
DROP_SOURCE = "source_not_allowed"
DROP_BAD_CRC = "bad_crc"
DROP_BAD_LENGTH = "bad_length"
DROP_DECODE = "decode_error"
DROP_FIELD = "invalid_field"
DROP_TIME = "time_backwards"
DROP_REASONS = (DROP_BAD_MAGIC, DROP_TRUNCATED, DROP_BAD_INCOMPAT, DROP_UNKNOWN_ID, DROP_SOURCE,
                DROP_BAD_CRC, DROP_BAD_LENGTH, DROP_DECODE, DROP_FIELD, DROP_TIME)
# with a signing key (mavaug.mavlink.signing): unsigned, unsigned_mavlink1, bad_signature,
# replay, old_timestamp
DROP_REASONS_SIGNING = _signing.DROP_REASONS

_V1, _V2 = _m.PROTOCOL_MARKER_V1, _m.PROTOCOL_MARKER_V2
_SIGNED = _m.MAVLINK_IFLAG_SIGNED
_SIG_LEN = _m.MAVLINK_SIGNATURE_BLOCK_LEN
_H2 = struct.Struct("<BBBBBBBHB")
_H1 = struct.Struct("<BBBBBB")
_CRC = struct.Struct("<H")


class CodecError(ValueError):
    """A value cannot be encoded (non-finite, out of range, too long)."""


# --------------------------------------------------------------------------------------------
# Typed samples. ``sysid``/``compid`` are the sender's. Vectors are tuples of floats.


@dataclass(frozen=True, slots=True)
class Heartbeat:
    sysid: int
    compid: int
    type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int


@dataclass(frozen=True, slots=True)
class Imu:
    """HIGHRES_IMU: body rates (rad/s) and specific force (m/s^2) of the tick at ``time_usec``."""

    sysid: int
    compid: int
    time_usec: int
    gyro_rad_s: tuple
    accel_m_s2: tuple


@dataclass(frozen=True, slots=True)
class Attitude:
    """ATTITUDE: Euler angles (rad) and body rates (rad/s)."""

    sysid: int
    compid: int
    time_boot_ms: int
    euler_rad: tuple
    rates_rad_s: tuple


@dataclass(frozen=True, slots=True)
class AttitudeQuaternion:
    sysid: int
    compid: int
    time_boot_ms: int
    q_wxyz: tuple
    rates_rad_s: tuple


@dataclass(frozen=True, slots=True)
class ActuatorTarget:
    """ACTUATOR_CONTROL_TARGET group 0: controls[0..2] normalised torque (the baseline's u_b)."""

    sysid: int
    compid: int
    time_usec: int
    torque_norm: tuple


@dataclass(frozen=True, slots=True)
class SetActuatorTarget:
    """SET_ACTUATOR_CONTROL_TARGET group 0: controls[0..2] normalised torque (u_a)."""

    sysid: int
    compid: int
    time_usec: int
    target_system: int
    target_component: int
    torque_norm: tuple


@dataclass(frozen=True, slots=True)
class ParamSet:
    sysid: int
    compid: int
    target_system: int
    target_component: int
    param_id: str
    value: float
    param_type: int


@dataclass(frozen=True, slots=True)
class ParamRequestRead:
    sysid: int
    compid: int
    target_system: int
    target_component: int
    param_id: str
    param_index: int


@dataclass(frozen=True, slots=True)
class ParamRequestList:
    sysid: int
    compid: int
    target_system: int
    target_component: int


@dataclass(frozen=True, slots=True)
class ParamValue:
    sysid: int
    compid: int
    param_id: str
    value: float
    param_type: int
    param_count: int
    param_index: int


@dataclass(frozen=True, slots=True)
class CommandLong:
    sysid: int
    compid: int
    target_system: int
    target_component: int
    command: int
    confirmation: int
    params: tuple  # 7 floats; NaN is legal MAVLink ("unused"), the consumer checks what it reads


@dataclass(frozen=True, slots=True)
class CommandAck:
    sysid: int
    compid: int
    command: int
    result: int
    progress: int
    result_param2: int
    target_system: int
    target_component: int


@dataclass(frozen=True, slots=True)
class StatusText:
    sysid: int
    compid: int
    severity: int
    text: str


@dataclass(frozen=True, slots=True)
class DebugVect:
    sysid: int
    compid: int
    name: str
    time_usec: int
    xyz: tuple


@dataclass(frozen=True, slots=True)
class NamedValueFloat:
    sysid: int
    compid: int
    time_boot_ms: int
    name: str
    value: float


@dataclass(frozen=True, slots=True)
class SysStatus:
    sysid: int
    compid: int
    load_permille: int
    drop_rate_comm: int
    errors_comm: int
    errors_count: tuple  # errors_count1..4


@dataclass(frozen=True, slots=True)
class ServoOutput:
    sysid: int
    compid: int
    time_usec: int
    pwm_us: tuple  # servo1..8


# --------------------------------------------------------------------------------------------
# Allow-list


class AllowList:
    """Which sources may send which message ids.

    Parameters
    ----------
    default : iterable of (sysid, compid or None)
        Sources allowed for any message id without its own entry; compid None = any component.
    per_msg : dict msgid -> iterable of (sysid, compid or None)
        Message ids with their own, stricter list (e.g. SET_ACTUATOR_CONTROL_TARGET from the
        companion only).
    """

    def __init__(self, default: Iterable, per_msg: dict | None = None):
        self._default = self._norm(default)
        self._per = {k: self._norm(v) for k, v in (per_msg or {}).items()}

    @staticmethod
    def _norm(pairs):
        exact, anycomp = set(), set()
        for s, c in pairs:
            (anycomp.add(int(s)) if c is None else exact.add((int(s), int(c))))
        return exact, anycomp

    def allows(self, msgid: int, sysid: int, compid: int) -> bool:
        exact, anycomp = self._per.get(msgid, self._default)
        return (sysid, compid) in exact or sysid in anycomp


def plant_allow_list(companions=(COMPANION,), ground=((255, None),)) -> AllowList:
    """The plant's policy: u_a only from the companion; other messages from the companion,
    ground stations (sysid 255, any component) and the plant's own system's components."""
    return AllowList(list(companions) + list(ground),
                     {_m.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: companions})


def companion_allow_list(vehicle=PLANT, ground=((255, None),)) -> AllowList:
    """The companion's policy: telemetry only from the vehicle; commands from the vehicle (a
    relay) and ground stations."""
    telemetry = (vehicle,)
    tel_ids = (_m.MAVLINK_MSG_ID_HIGHRES_IMU, _m.MAVLINK_MSG_ID_ATTITUDE,
               _m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, _m.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET,
               _m.MAVLINK_MSG_ID_SYS_STATUS, _m.MAVLINK_MSG_ID_PARAM_VALUE)
    return AllowList([vehicle] + list(ground), {i: telemetry for i in tel_ids})


# --------------------------------------------------------------------------------------------
# Decoder


class _Invalid(Exception):
    pass


def _fin(*xs):
    for x in xs:
        if not math.isfinite(x):
            raise _Invalid
    return xs


def _vec(xs, bound):
    for x in xs:
        if not (-bound <= x <= bound):  # also false for NaN
            raise _Invalid
    return tuple(xs)


def _text(b) -> str:
    if isinstance(b, bytes):
        b = b.decode("ascii", errors="replace")
    return b.split("\x00", 1)[0]


def _timed(m):  # message ids whose time must not go backwards, and the field
    return {
        _m.MAVLINK_MSG_ID_HIGHRES_IMU: "time_usec",
        _m.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET: "time_usec",
        _m.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: "time_usec",
        _m.MAVLINK_MSG_ID_ATTITUDE: "time_boot_ms",
        _m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: "time_boot_ms",
    }


_TIMED = _timed(_m)


def _to_heartbeat(s, c, m):
    return Heartbeat(s, c, m.type, m.autopilot, m.base_mode, m.custom_mode, m.system_status)


def _to_imu(s, c, m):
    g = _vec(_fin(m.xgyro, m.ygyro, m.zgyro), GYRO_MAX_RAD_S)
    a = _vec(_fin(m.xacc, m.yacc, m.zacc), ACCEL_MAX_M_S2)
    return Imu(s, c, m.time_usec, g, a)


def _to_attitude(s, c, m):
    _fin(m.roll, m.pitch, m.yaw)
    lim = math.pi + ANGLE_TOL_RAD
    if not (abs(m.roll) <= lim and abs(m.yaw) <= lim and abs(m.pitch) <= 0.5 * math.pi + ANGLE_TOL_RAD):
        raise _Invalid
    r = _vec(_fin(m.rollspeed, m.pitchspeed, m.yawspeed), GYRO_MAX_RAD_S)
    return Attitude(s, c, m.time_boot_ms, (m.roll, m.pitch, m.yaw), r)


def _to_attq(s, c, m):
    q = _fin(m.q1, m.q2, m.q3, m.q4)
    n = math.sqrt(sum(x * x for x in q))
    if abs(n - 1.0) > QUAT_NORM_TOL:
        raise _Invalid
    r = _vec(_fin(m.rollspeed, m.pitchspeed, m.yawspeed), GYRO_MAX_RAD_S)
    return AttitudeQuaternion(s, c, m.time_boot_ms, tuple(q), r)


def _to_act(s, c, m):
    if m.group_mlx != 0:
        raise _Invalid
    u = _vec(m.controls[:3], NORMALISED_MAX)
    return ActuatorTarget(s, c, m.time_usec, u)


def _to_set_act(s, c, m):
    if m.group_mlx != 0:
        raise _Invalid
    u = _vec(m.controls[:3], NORMALISED_MAX)
    return SetActuatorTarget(s, c, m.time_usec, m.target_system, m.target_component, u)


def _to_param_set(s, c, m):
    _fin(m.param_value)
    return ParamSet(s, c, m.target_system, m.target_component, _text(m.param_id), m.param_value,
                    m.param_type)


def _to_param_read(s, c, m):
    return ParamRequestRead(s, c, m.target_system, m.target_component, _text(m.param_id),
                            m.param_index)


def _to_param_list(s, c, m):
    return ParamRequestList(s, c, m.target_system, m.target_component)


def _to_param_value(s, c, m):
    _fin(m.param_value)
    return ParamValue(s, c, _text(m.param_id), m.param_value, m.param_type, m.param_count,
                      m.param_index)


def _to_cmd_long(s, c, m):
    return CommandLong(s, c, m.target_system, m.target_component, m.command, m.confirmation,
                       (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7))


def _to_cmd_ack(s, c, m):
    return CommandAck(s, c, m.command, m.result, m.progress, m.result_param2, m.target_system,
                      m.target_component)


def _to_statustext(s, c, m):
    return StatusText(s, c, m.severity, _text(m.text))


def _to_debug_vect(s, c, m):
    return DebugVect(s, c, _text(m.name), m.time_usec, _fin(m.x, m.y, m.z))


def _to_nvf(s, c, m):
    _fin(m.value)
    return NamedValueFloat(s, c, m.time_boot_ms, _text(m.name), m.value)


def _to_sys_status(s, c, m):
    return SysStatus(s, c, m.load, m.drop_rate_comm, m.errors_comm,
                     (m.errors_count1, m.errors_count2, m.errors_count3, m.errors_count4))


def _to_servo(s, c, m):
    return ServoOutput(s, c, m.time_usec, (m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw,
                                           m.servo5_raw, m.servo6_raw, m.servo7_raw, m.servo8_raw))


# Fast paths for the per-tick messages: straight from pymavlink's own wire-order struct to a
# sample, no message object. The wire field order is checked against pymavlink at import time.
_FAST_LAYOUT = {
    _m.MAVLINK_MSG_ID_HIGHRES_IMU: ("time_usec", "xacc", "yacc", "zacc", "xgyro", "ygyro", "zgyro",
                                    "xmag", "ymag", "zmag", "abs_pressure", "diff_pressure",
                                    "pressure_alt", "temperature", "fields_updated", "id"),
    _m.MAVLINK_MSG_ID_ATTITUDE: ("time_boot_ms", "roll", "pitch", "yaw", "rollspeed", "pitchspeed",
                                 "yawspeed"),
    _m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: ("time_boot_ms", "q1", "q2", "q3", "q4", "rollspeed",
                                            "pitchspeed", "yawspeed", "repr_offset_q"),
    _m.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET: ("time_usec", "controls", "group_mlx"),
    _m.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: ("time_usec", "controls", "group_mlx",
                                                    "target_system", "target_component"),
}
for _id, _names in _FAST_LAYOUT.items():
    if tuple(_m.mavlink_map[_id].ordered_fieldnames) != _names:  # pragma: no cover
        raise ImportError(f"pymavlink's wire layout of message {_id} changed: "
                          f"{_m.mavlink_map[_id].ordered_fieldnames}")


def _fast_imu(s, c, t):
    g = _vec(_fin(t[4], t[5], t[6]), GYRO_MAX_RAD_S)
    a = _vec(_fin(t[1], t[2], t[3]), ACCEL_MAX_M_S2)
    return Imu(s, c, t[0], g, a)


def _fast_attitude(s, c, t):
    r, p, y = _fin(t[1], t[2], t[3])
    lim = math.pi + ANGLE_TOL_RAD
    if not (abs(r) <= lim and abs(y) <= lim and abs(p) <= 0.5 * math.pi + ANGLE_TOL_RAD):
        raise _Invalid
    return Attitude(s, c, t[0], (r, p, y), _vec(_fin(t[4], t[5], t[6]), GYRO_MAX_RAD_S))


def _fast_attq(s, c, t):
    q = _fin(t[1], t[2], t[3], t[4])
    if abs(math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]) - 1.0) > QUAT_NORM_TOL:
        raise _Invalid
    return AttitudeQuaternion(s, c, t[0], q, _vec(_fin(t[5], t[6], t[7]), GYRO_MAX_RAD_S))


def _fast_act(s, c, t):
    if t[9] != 0:
        raise _Invalid
    return ActuatorTarget(s, c, t[0], _vec(t[1:4], NORMALISED_MAX))


def _fast_set_act(s, c, t):
    if t[9] != 0:
        raise _Invalid
    return SetActuatorTarget(s, c, t[0], t[10], t[11], _vec(t[1:4], NORMALISED_MAX))


FAST_CONVERTERS = {
    _m.MAVLINK_MSG_ID_HIGHRES_IMU: _fast_imu,
    _m.MAVLINK_MSG_ID_ATTITUDE: _fast_attitude,
    _m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _fast_attq,
    _m.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET: _fast_act,
    _m.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: _fast_set_act,
}

CONVERTERS = {
    _m.MAVLINK_MSG_ID_HEARTBEAT: _to_heartbeat,
    _m.MAVLINK_MSG_ID_HIGHRES_IMU: _to_imu,
    _m.MAVLINK_MSG_ID_ATTITUDE: _to_attitude,
    _m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _to_attq,
    _m.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET: _to_act,
    _m.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: _to_set_act,
    _m.MAVLINK_MSG_ID_PARAM_SET: _to_param_set,
    _m.MAVLINK_MSG_ID_PARAM_REQUEST_READ: _to_param_read,
    _m.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: _to_param_list,
    _m.MAVLINK_MSG_ID_PARAM_VALUE: _to_param_value,
    _m.MAVLINK_MSG_ID_COMMAND_LONG: _to_cmd_long,
    _m.MAVLINK_MSG_ID_COMMAND_ACK: _to_cmd_ack,
    _m.MAVLINK_MSG_ID_STATUSTEXT: _to_statustext,
    _m.MAVLINK_MSG_ID_DEBUG_VECT: _to_debug_vect,
    _m.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: _to_nvf,
    _m.MAVLINK_MSG_ID_SYS_STATUS: _to_sys_status,
    _m.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: _to_servo,
}


def _crc16(frame, crc_end: int, crc_extra: int) -> int:
    """MAVLink's CRC-16/MCRF4XX over header and payload plus crc_extra (fastcrc when present)."""
    mv = memoryview(frame)[1:crc_end]
    if _m.mcrf4xx is not None:
        return _m.mcrf4xx(bytes((crc_extra,)), _m.mcrf4xx(mv))
    c = _m.x25crc(bytes(mv))
    c.accumulate(bytes((crc_extra,)))
    return c.crc


_LAYOUTS: dict = {}


def _layout(msgtype):
    """How to turn the wire-ordered struct tuple into the constructor's definition-ordered
    arguments: per definition field, (wire offset, length, is_array). Same rule as pymavlink's
    ``MAVLink.decode``; cached per message type."""
    lay = _LAYOUTS.get(msgtype)
    if lay is None:
        lens = msgtype.lengths
        offsets = [sum(lens[:j]) for j in range(len(lens))]
        lay = tuple((offsets[o], lens[o]) for o in msgtype.orders)
        lay = (sum(lens) == len(lens), lay)
        _LAYOUTS[msgtype] = lay
    return lay


def _payload_to_message(msgtype, frame, hlen: int, plen: int):
    """A pymavlink message object from a CRC-checked frame: pymavlink's own decode without its
    header re-parse, second CRC and signing side effects (MAVLink 2 zero-truncation restored)."""
    up = msgtype.unpacker
    size = up.size
    payload = bytes(frame[hlen:hlen + plen])
    if plen < size:
        payload += bytes(size - plen)
    t = up.unpack(payload)
    flat, lay = _layout(msgtype)
    if flat:
        args = [t[off] for off, _ in lay]
    else:
        args = []
        for off, ln in lay:
            f = t[off]
            args.append(f if (ln == 1 or isinstance(f, bytes)) else list(t[off:off + ln]))
    for k, a in enumerate(args):
        if isinstance(a, bytes):
            args[k] = a.rstrip(b"\x00")
    return msgtype(*args)


class Decoder:
    """Per-datagram MAVLink framing, allow-list, CRC, decoding and validation.

    Parameters
    ----------
    allow : AllowList
        Which sources may send which message ids.
    wanted : iterable of int, optional
        Message ids to decode into typed samples (default: every id in :data:`CONVERTERS`).
        Other known ids from allowed sources are counted in :attr:`ignored` and skipped.

    Attributes
    ----------
    drops : collections.Counter
        reason -> frames (or datagram remainders) dropped.
    ignored : int
        Valid-looking frames of ids nobody asked for.
    accepted : int
        Samples returned.
    datagrams : int
        Datagrams seen.
    mavlink1 : int
        MAVLink 1 frames accepted.
    """

    def __init__(self, allow: AllowList, wanted: Iterable[int] | None = None, verifier=None):
        self.allow = allow
        self.verifier = verifier  # mavaug.mavlink.signing.Verifier, or None: no signing policy
        self.wanted = frozenset(CONVERTERS if wanted is None else wanted)
        unknown = self.wanted - set(CONVERTERS)
        if unknown:
            raise ValueError(f"no converter for message ids {sorted(unknown)}")
        self.drops: Counter = Counter()
        self.ignored = 0
        self.accepted = 0
        self.datagrams = 0
        self.mavlink1 = 0
        self.rebased = 0
        self._last_time: dict = {}
        self._backwards: dict = {}

    def drop_total(self) -> int:
        return sum(self.drops.values())

    def decode(self, datagram: bytes, with_frames: bool = False) -> list:
        """Every valid, wanted sample in one datagram, in order.

        With ``with_frames`` the items are ``(sample, frame_bytes)`` pairs, so a router can
        forward a frame unchanged (keeping its sender's identity and signature).
        """
        self.datagrams += 1
        out = []
        n = len(datagram)
        i = 0
        mmap = _m.mavlink_map
        drops = self.drops
        while i < n:
            magic = datagram[i]
            if magic == _V2:
                if n - i < 12:
                    drops[DROP_TRUNCATED] += 1
                    return out
                _, plen, incompat, _compat, _seq, sysid, compid, idlo, idhi = _H2.unpack_from(datagram, i)
                if incompat & ~_SIGNED:
                    drops[DROP_BAD_INCOMPAT] += 1
                    return out
                hlen = 10
                msgid = idlo | (idhi << 16)
                flen = hlen + plen + 2 + (_SIG_LEN if incompat & _SIGNED else 0)
            elif magic == _V1:
                if n - i < 8:
                    drops[DROP_TRUNCATED] += 1
                    return out
                _, plen, _seq, sysid, compid, msgid = _H1.unpack_from(datagram, i)
                hlen = 6
                flen = hlen + plen + 2
            else:
                drops[DROP_BAD_MAGIC] += 1
                return out
            if i + flen > n:
                drops[DROP_TRUNCATED] += 1
                return out
            start = i
            i += flen
            msgtype = mmap.get(msgid)
            if msgtype is None:
                drops[DROP_UNKNOWN_ID] += 1
                continue
            if not self.allow.allows(msgid, sysid, compid):
                drops[DROP_SOURCE] += 1
                continue
            if msgid not in self.wanted:
                self.ignored += 1
                continue
            frame = datagram[start:start + flen]
            crc_end = hlen + plen
            crc = _CRC.unpack_from(frame, crc_end)[0]
            if _crc16(frame, crc_end, msgtype.crc_extra) != crc:
                drops[DROP_BAD_CRC] += 1
                continue
            if self.verifier is not None:
                why = self.verifier.check(frame, magic == _V2, incompat if magic == _V2 else 0,
                                          msgid, sysid, compid, hlen, plen)
                if why is not None:
                    drops[why] += 1
                    continue
            if plen > msgtype.unpacker.size:
                # pymavlink would silently cut a long payload
                drops[DROP_BAD_LENGTH] += 1
                continue
            try:
                fast = FAST_CONVERTERS.get(msgid)
                if fast is not None:
                    up = msgtype.unpacker
                    payload = frame[hlen:hlen + plen]
                    if plen < up.size:
                        payload += bytes(up.size - plen)
                    msg = up.unpack(payload)
                else:
                    msg = _payload_to_message(msgtype, frame, hlen, plen)
            except Exception:  # struct.error, UnicodeError, a constructor's TypeError ...
                drops[DROP_DECODE] += 1
                continue
            try:
                sample = (fast or CONVERTERS[msgid])(sysid, compid, msg)
            except _Invalid:
                drops[DROP_FIELD] += 1
                continue
            except Exception:
                drops[DROP_DECODE] += 1
                continue
            tfield = _TIMED.get(msgid)
            if tfield is not None and not self._time_ok(sysid, compid, msgid, getattr(sample, tfield)):
                drops[DROP_TIME] += 1
                continue
            if magic == _V1:
                self.mavlink1 += 1
            self.accepted += 1
            out.append((sample, bytes(frame)) if with_frames else sample)
        return out

    def _time_ok(self, sysid, compid, msgid, t) -> bool:
        key = (sysid, compid, msgid)
        last = self._last_time.get(key)
        if last is None or t >= last:
            self._last_time[key] = t
            self._backwards.pop(key, None)
            return True
        # a restarted source sends a new clock that runs forward again: only a run of
        # backwards stamps that increase among themselves counts towards a re-base (stray old
        # or random stamps, e.g. a flood, never re-base; any stamp that is not backwards ends
        # the run)
        k, prev = self._backwards.get(key, (0, None))
        k = k + 1 if prev is not None and t > prev else 1
        if k >= TIME_REBASE_AFTER:  # the source restarted its clock
            self._last_time[key] = t
            self._backwards.pop(key, None)
            self.rebased += 1
            return True
        self._backwards[key] = (k, t)
        return False

    def reset_time(self, sysid: int | None = None, compid: int | None = None) -> None:
        """Forget the time stamps seen (all, or those of one source): e.g. after a reconnect."""
        if sysid is None:
            self._last_time.clear()
            self._backwards.clear()
            return
        for d in (self._last_time, self._backwards):
            for k in [k for k in d if k[0] == sysid and (compid is None or k[1] == compid)]:
                del d[k]


# --------------------------------------------------------------------------------------------
# Encoder


_MT_IMU = _m.mavlink_map[_m.MAVLINK_MSG_ID_HIGHRES_IMU]
_MT_ATT = _m.mavlink_map[_m.MAVLINK_MSG_ID_ATTITUDE]
_MT_ATTQ = _m.mavlink_map[_m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION]
_MT_ACT = _m.mavlink_map[_m.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET]
_MT_SET_ACT = _m.mavlink_map[_m.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET]


def _check(*xs):
    for x in xs:
        if not math.isfinite(x):
            raise CodecError(f"refusing to encode a non-finite value {x!r}")


class Encoder:
    """Typed values -> MAVLink 2 frames (bytes) from one identity, with its own sequence number.

    Non-finite floats are refused (:class:`CodecError`) so they never leave. With a
    ``signer`` (:class:`mavaug.mavlink.signing.Signer`) every frame is signed.
    """

    def __init__(self, sysid: int, compid: int, signer=None):
        self.sysid, self.compid = sysid, compid
        self._mav = _m.MAVLink(None, sysid, compid)
        self.frames = 0
        self.signer = signer

    def pack(self, msg) -> bytes:
        """One frame from a pymavlink message object (advances the sequence number)."""
        b = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) & 0xFF
        self.frames += 1
        if self.signer is not None:
            b = self.signer.sign(b, msg.crc_extra)
        return b

    def _frame(self, mt, *wire_values) -> bytes:
        """One frame from the wire-ordered field values of message type ``mt``: the same bytes as
        pymavlink's ``pack`` (MAVLink 2 trailing-zero truncation, CRC with crc_extra), faster."""
        payload = mt.unpacker.pack(*wire_values)
        p = payload.rstrip(b"\x00") or payload[:1]
        mav = self._mav
        msgid = mt.id
        body = _H2.pack(_V2, len(p), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent,
                        msgid & 0xFFFF, msgid >> 16) + p
        mav.seq = (mav.seq + 1) & 0xFF
        self.frames += 1
        frame = body + _CRC.pack(_crc16(body, len(body), mt.crc_extra))
        if self.signer is not None:
            frame = self.signer.sign(frame, mt.crc_extra)
        return frame

    # -- both ends
    def heartbeat(self, mav_type: int, autopilot: int, base_mode: int = 0, custom_mode: int = 0,
                  system_status: int = _m.MAV_STATE_ACTIVE) -> bytes:
        return self.pack(_m.MAVLink_heartbeat_message(mav_type, autopilot, base_mode, custom_mode,
                                                      system_status, 3))

    def statustext(self, severity: int, text: str) -> bytes:
        return self.pack(_m.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50],
                                                       0, 0))

    def command_long(self, target, command: int, params=(0.0,) * 7, confirmation: int = 0) -> bytes:
        p = list(params) + [0.0] * (7 - len(params))
        return self.pack(_m.MAVLink_command_long_message(target[0], target[1], command,
                                                         confirmation, *p))

    def command_ack(self, command: int, result: int, target, result_param2: int = 0,
                    progress: int = 0) -> bytes:
        return self.pack(_m.MAVLink_command_ack_message(command, result, progress, result_param2,
                                                        target[0], target[1]))

    def param_value(self, name: str, value: float, param_type: int, count: int, index: int) -> bytes:
        _check(value)
        return self.pack(_m.MAVLink_param_value_message(name.encode("ascii"), value, param_type,
                                                        count, index))

    def param_set(self, target, name: str, value: float,
                  param_type: int = _m.MAV_PARAM_TYPE_REAL32) -> bytes:
        _check(value)
        if len(name) > 16:
            raise CodecError(f"parameter name {name!r} longer than 16 characters")
        return self.pack(_m.MAVLink_param_set_message(target[0], target[1], name.encode("ascii"),
                                                      value, param_type))

    def param_request_read(self, target, name: str = "", index: int = -1) -> bytes:
        return self.pack(_m.MAVLink_param_request_read_message(target[0], target[1],
                                                               name.encode("ascii"), index))

    def param_request_list(self, target) -> bytes:
        return self.pack(_m.MAVLink_param_request_list_message(target[0], target[1]))

    # -- plant
    def highres_imu(self, time_usec: int, gyro_rad_s, accel_m_s2) -> bytes:
        _check(*gyro_rad_s, *accel_m_s2)
        a, g = accel_m_s2, gyro_rad_s
        return self._frame(_MT_IMU, time_usec, a[0], a[1], a[2], g[0], g[1], g[2],
                           0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0b111111, 0)

    def attitude(self, time_boot_ms: int, euler_rad, rates_rad_s) -> bytes:
        _check(*euler_rad, *rates_rad_s)
        e, r = euler_rad, rates_rad_s
        return self._frame(_MT_ATT, time_boot_ms & 0xFFFFFFFF, e[0], e[1], e[2], r[0], r[1], r[2])

    def attitude_quaternion(self, time_boot_ms: int, q_wxyz, rates_rad_s) -> bytes:
        _check(*q_wxyz, *rates_rad_s)
        q, r = q_wxyz, rates_rad_s
        return self._frame(_MT_ATTQ, time_boot_ms & 0xFFFFFFFF, q[0], q[1], q[2], q[3],
                           r[0], r[1], r[2], 0.0, 0.0, 0.0, 0.0)

    def actuator_control_target(self, time_usec: int, torque_norm, thrust_norm: float = 0.0) -> bytes:
        _check(*torque_norm, thrust_norm)
        c = torque_norm
        return self._frame(_MT_ACT, time_usec, c[0], c[1], c[2], thrust_norm,
                           0.0, 0.0, 0.0, 0.0, 0)

    def sys_status(self, load_permille: int = 0, drop_rate_comm: int = 0, errors_comm: int = 0,
                   errors_count=(0, 0, 0, 0)) -> bytes:
        sensors = (_m.MAV_SYS_STATUS_SENSOR_3D_GYRO | _m.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | _m.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                   | _m.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                   | _m.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
        ec = [min(int(x), 0xFFFF) for x in errors_count]
        return self.pack(_m.MAVLink_sys_status_message(
            sensors, sensors, sensors, min(int(load_permille), 1000), 0xFFFF, -1, -1,
            min(int(drop_rate_comm), 10000), min(int(errors_comm), 0xFFFF), *ec))

    def servo_output_raw(self, time_usec: int, pwm_us) -> bytes:
        p = [int(min(max(x, 0), 0xFFFF)) for x in pwm_us] + [0] * (8 - len(pwm_us))
        return self.pack(_m.MAVLink_servo_output_raw_message(time_usec & 0xFFFFFFFF, 0, *p[:8]))

    # -- companion
    def set_actuator_control_target(self, time_usec: int, torque_norm, target=PLANT) -> bytes:
        c = torque_norm
        _check(*c)
        if not (-1.0 <= c[0] <= 1.0 and -1.0 <= c[1] <= 1.0 and -1.0 <= c[2] <= 1.0):
            raise CodecError(f"normalised torque {tuple(c)!r} outside [-1, 1]")
        return self._frame(_MT_SET_ACT, time_usec, c[0], c[1], c[2], 0.0, 0.0, 0.0, 0.0, 0.0,
                           0, target[0], target[1])

    def debug_vect(self, name: str, time_usec: int, xyz) -> bytes:
        _check(*xyz)
        return self.pack(_m.MAVLink_debug_vect_message(name.encode("ascii")[:10], time_usec,
                                                       xyz[0], xyz[1], xyz[2]))

    def named_value_float(self, time_boot_ms: int, name: str, value: float) -> bytes:
        _check(value)
        return self.pack(_m.MAVLink_named_value_float_message(time_boot_ms & 0xFFFFFFFF,
                                                              name.encode("ascii")[:10], value))

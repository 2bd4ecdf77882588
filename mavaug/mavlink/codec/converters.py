"""Field validation and the converters: a decoded pymavlink payload in, a typed sample out.

Step 7 of the decoder's checks (:mod:`mavaug.mavlink.codec.decoder`): every number finite, inside
its physical range (the bounds below), quaternions of unit norm, torques normalised, actuator group
0. Two values are passed on as sent, for their consumer to refuse and answer: COMMAND_LONG's
params (NaN is legal MAVLink there) and the value of a PARAM_SET (the vehicle answers every
PARAM_SET with PARAM_VALUE, a refused one also with a STATUSTEXT giving the reason, "not finite"
included: a PARAM_SET dropped here would go unanswered and its sender would only time out).
A converter raises :class:`InvalidField` for the first field that fails, and the decoder drops
the frame under ``invalid_field``. :data:`CONVERTERS` maps each message id the programs read to
its converter, which takes a pymavlink message object; :data:`FAST_CONVERTERS` does the same
for the per-tick messages straight from pymavlink's wire-ordered struct tuple (no message
object; their wire field order is checked against pymavlink at import time).
"""

from __future__ import annotations

import math

from mavaug.mavlink import mavlink2 as _m
from mavaug.mavlink.codec.messages import (APPLIED_COMPANION, APPLIED_DROPPED, ActuatorTarget,
                                           Attitude, AttitudeQuaternion, AttitudeTarget, CommandAck,
                                           CommandLong, DebugVect, Heartbeat, Imu, NamedValueFloat,
                                           ParamRequestList, ParamRequestRead, ParamSet, ParamValue,
                                           ServoOutput, SetActuatorTarget, StatusText, SysStatus)
from mavaug.mavlink.codec.messages import (CommandInt, FileTransfer, MissionClearAll, MissionCount,
                                           MissionRequestList, Ping, Timesync)

# Physical plausibility bounds for validation.
GYRO_MAX_RAD_S = 50.0        # ~2900 deg/s, above any MEMS gyro's range
ACCEL_MAX_M_S2 = 2000.0      # ~200 g
QUAT_NORM_TOL = 1.0e-3       # | |q| - 1 | allowed (float32 on the wire leaves ~1e-7)
ANGLE_TOL_RAD = 1.0e-3
NORMALISED_MAX = 1.0 + 1.0e-6  # normalised torque on the wire; float32 rounding of 1.0 is exact


class InvalidField(Exception):
    """A field of a decoded message is not plausible (non-finite, out of range, wrong group)."""


def _fin(*xs):
    for x in xs:
        if not math.isfinite(x):
            raise InvalidField
    return xs


def _vec(xs, bound):
    for x in xs:
        if not (-bound <= x <= bound):  # also false for NaN
            raise InvalidField
    return tuple(xs)


def _text(b) -> str:
    if isinstance(b, bytes):
        b = b.decode("ascii", errors="replace")
    return b.split("\x00", 1)[0]


def _to_heartbeat(s, c, m):
    return Heartbeat(s, c, m.type, m.autopilot, m.base_mode, m.custom_mode, m.system_status)


def _to_imu(s, c, m):
    g = _vec(_fin(m.xgyro, m.ygyro, m.zgyro), GYRO_MAX_RAD_S)
    a = _vec(_fin(m.xacc, m.yacc, m.zacc), ACCEL_MAX_M_S2)
    return Imu(s, c, m.time_usec, g, a)


def _to_attitude(s, c, m):
    _fin(m.roll, m.pitch, m.yaw)
    lim = math.pi + ANGLE_TOL_RAD
    if not (abs(m.roll) <= lim and abs(m.yaw) <= lim
            and abs(m.pitch) <= 0.5 * math.pi + ANGLE_TOL_RAD):
        raise InvalidField
    r = _vec(_fin(m.rollspeed, m.pitchspeed, m.yawspeed), GYRO_MAX_RAD_S)
    return Attitude(s, c, m.time_boot_ms, (m.roll, m.pitch, m.yaw), r)


def _to_attq(s, c, m):
    q = _fin(m.q1, m.q2, m.q3, m.q4)
    n = math.sqrt(sum(x * x for x in q))
    if abs(n - 1.0) > QUAT_NORM_TOL:
        raise InvalidField
    r = _vec(_fin(m.rollspeed, m.pitchspeed, m.yawspeed), GYRO_MAX_RAD_S)
    return AttitudeQuaternion(s, c, m.time_boot_ms, tuple(q), r)


def _to_att_target(s, c, m):
    if m.type_mask & 128:    # ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE: no attitude in it
        return AttitudeTarget(s, c, m.time_boot_ms, None)
    q = _fin(*m.q)
    if abs(math.sqrt(sum(x * x for x in q)) - 1.0) > QUAT_NORM_TOL:
        raise InvalidField
    return AttitudeTarget(s, c, m.time_boot_ms, tuple(q))


def _applied(code, xs):
    """The vehicle's applied-u_a report (controls[7] code, controls[4..6]); (None, None) when
    controls[7] holds no code. A code with an invalid value is an invalid field."""
    if code == APPLIED_COMPANION or code == APPLIED_DROPPED:
        return int(code), _vec(xs, NORMALISED_MAX)
    return None, None


def _to_act(s, c, m):
    if m.group_mlx != 0:
        raise InvalidField
    u = _vec(m.controls[:3], NORMALISED_MAX)
    return ActuatorTarget(s, c, m.time_usec, u, *_applied(m.controls[7], tuple(m.controls[4:7])))


def _to_set_act(s, c, m):
    if m.group_mlx != 0:
        raise InvalidField
    u = _vec(m.controls[:3], NORMALISED_MAX)
    # controls[7] is the transition flag; anything but a clear 0 (NaN included) counts as set
    return SetActuatorTarget(s, c, m.time_usec, m.target_system, m.target_component, u,
                             not m.controls[7] < 0.5)


def _to_param_set(s, c, m):
    # not checked here: the vehicle refuses a non-finite value itself and answers it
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
    _m.MAVLINK_MSG_ID_DEBUG_VECT: ("time_usec", "x", "y", "z", "name"),
    _m.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: ("time_boot_ms", "value", "name"),
}


def _check_fast_layout() -> None:
    for msgid, names in _FAST_LAYOUT.items():
        if tuple(_m.mavlink_map[msgid].ordered_fieldnames) != names:  # pragma: no cover
            raise ImportError(f"pymavlink's wire layout of message {msgid} changed: "
                              f"{_m.mavlink_map[msgid].ordered_fieldnames}")


_check_fast_layout()


# Each fast converter gives the sample (or the InvalidField) its generic twin above gives for
# the same frame. A bound test ``-b <= x <= b`` is false for NaN and for +-inf, so it is also the
# finiteness check; unbounded floats are checked with one isfinite of their sum (float32 values
# from the wire cannot overflow a double's sum, and a NaN or an inf makes the sum non-finite).
_isfinite = math.isfinite
_new = object.__new__


def _maker(cls):
    """A constructor of the frozen, slotted sample ``cls`` from its fields in order, faster than
    its ``__init__`` (which goes through ``object.__setattr__`` once per field): the instance's
    slots are set through their descriptors. Same object, same equality (a test compares them);
    only for samples whose fields the converter has already validated."""
    sets = tuple(getattr(cls, f).__set__ for f in cls.__dataclass_fields__)
    if len(sets) == 5:
        s0, s1, s2, s3, s4 = sets

        def make(a, b, c, d, e):
            o = _new(cls)
            s0(o, a), s1(o, b), s2(o, c), s3(o, d), s4(o, e)
            return o
    elif len(sets) == 6:
        s0, s1, s2, s3, s4, s5 = sets

        def make(a, b, c, d, e, f):
            o = _new(cls)
            s0(o, a), s1(o, b), s2(o, c), s3(o, d), s4(o, e), s5(o, f)
            return o
    else:
        s0, s1, s2, s3, s4, s5, s6 = sets

        def make(a, b, c, d, e, f, g):
            o = _new(cls)
            s0(o, a), s1(o, b), s2(o, c), s3(o, d), s4(o, e), s5(o, f), s6(o, g)
            return o
    return make


_Imu, _Attitude, _AttQ = _maker(Imu), _maker(Attitude), _maker(AttitudeQuaternion)
_ActTarget, _SetActTarget = _maker(ActuatorTarget), _maker(SetActuatorTarget)
_DebugVect, _NamedValueFloat = _maker(DebugVect), _maker(NamedValueFloat)
_ATT_LIM = math.pi + ANGLE_TOL_RAD
_ATT_LIM_PITCH = 0.5 * math.pi + ANGLE_TOL_RAD
_G, _A, _N = GYRO_MAX_RAD_S, ACCEL_MAX_M_S2, NORMALISED_MAX


def _fast_imu(s, c, t):
    _, ax, ay, az, gx, gy, gz = t[:7]
    if not (-_G <= gx <= _G and -_G <= gy <= _G and -_G <= gz <= _G
            and -_A <= ax <= _A and -_A <= ay <= _A and -_A <= az <= _A):
        raise InvalidField
    return _Imu(s, c, t[0], (gx, gy, gz), (ax, ay, az))


def _fast_attitude(s, c, t):
    ms, r, p, y, rr, pr, yr = t
    if not (-_ATT_LIM <= r <= _ATT_LIM and -_ATT_LIM <= y <= _ATT_LIM
            and -_ATT_LIM_PITCH <= p <= _ATT_LIM_PITCH
            and -_G <= rr <= _G and -_G <= pr <= _G and -_G <= yr <= _G):
        raise InvalidField
    return _Attitude(s, c, ms, (r, p, y), (rr, pr, yr))


def _fast_attq(s, c, t):
    q = t[1:5]
    q0, q1, q2, q3 = q
    if not _isfinite(q0 + q1 + q2 + q3):
        raise InvalidField
    if abs(math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3) - 1.0) > QUAT_NORM_TOL:
        raise InvalidField
    rr, pr, yr = t[5:8]
    if not (-_G <= rr <= _G and -_G <= pr <= _G and -_G <= yr <= _G):
        raise InvalidField
    return _AttQ(s, c, t[0], q, (rr, pr, yr))


def _fast_act(s, c, t):
    if t[9] != 0:
        raise InvalidField
    u = t[1:4]
    if not (-_N <= u[0] <= _N and -_N <= u[1] <= _N and -_N <= u[2] <= _N):
        raise InvalidField
    code = t[8]
    if code == APPLIED_COMPANION or code == APPLIED_DROPPED:
        a = t[5:8]
        if not (-_N <= a[0] <= _N and -_N <= a[1] <= _N and -_N <= a[2] <= _N):
            raise InvalidField
        return _ActTarget(s, c, t[0], u, int(code), a)
    return _ActTarget(s, c, t[0], u, None, None)


def _fast_set_act(s, c, t):
    if t[9] != 0:
        raise InvalidField
    u = t[1:4]
    if not (-_N <= u[0] <= _N and -_N <= u[1] <= _N and -_N <= u[2] <= _N):
        raise InvalidField
    return _SetActTarget(s, c, t[0], t[10], t[11], u, not t[8] < 0.5)


def _fast_name(b: bytes) -> str:
    """A char[] field as pymavlink's message object and :func:`_text` make it: up to the first
    NUL, ASCII with replacement."""
    return b.split(b"\x00", 1)[0].decode("ascii", errors="replace")


def _fast_debug_vect(s, c, t):
    tu, x, y, z, name = t
    if not _isfinite(x + y + z):
        raise InvalidField
    return _DebugVect(s, c, _fast_name(name), tu, (x, y, z))


def _fast_nvf(s, c, t):
    ms, value, name = t
    if not _isfinite(value):
        raise InvalidField
    return _NamedValueFloat(s, c, ms, _fast_name(name), value)


FAST_CONVERTERS = {
    _m.MAVLINK_MSG_ID_HIGHRES_IMU: _fast_imu,
    _m.MAVLINK_MSG_ID_ATTITUDE: _fast_attitude,
    _m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _fast_attq,
    _m.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET: _fast_act,
    _m.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: _fast_set_act,
    _m.MAVLINK_MSG_ID_DEBUG_VECT: _fast_debug_vect,
    _m.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT: _fast_nvf,
}

CONVERTERS = {
    _m.MAVLINK_MSG_ID_HEARTBEAT: _to_heartbeat,
    _m.MAVLINK_MSG_ID_HIGHRES_IMU: _to_imu,
    _m.MAVLINK_MSG_ID_ATTITUDE: _to_attitude,
    _m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: _to_attq,
    _m.MAVLINK_MSG_ID_ATTITUDE_TARGET: _to_att_target,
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


# -- what ground stations send on connect (answered by the vehicle, sitl_plant/gcs.py)

def _to_cmd_int(s, c, m):
    return CommandInt(s, c, m.target_system, m.target_component, m.frame, m.command,
                      (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z))


def _mission_type(m) -> int:
    return getattr(m, "mission_type", 0) or 0  # a MAVLink 1 frame has no extension: MISSION


def _to_mission_request_list(s, c, m):
    return MissionRequestList(s, c, m.target_system, m.target_component, _mission_type(m))


def _to_mission_count(s, c, m):
    return MissionCount(s, c, m.target_system, m.target_component, m.count, _mission_type(m))


def _to_mission_clear_all(s, c, m):
    return MissionClearAll(s, c, m.target_system, m.target_component, _mission_type(m))


def _to_ftp(s, c, m):
    return FileTransfer(s, c, m.target_network, m.target_system, m.target_component,
                        bytes(m.payload))


def _to_timesync(s, c, m):
    return Timesync(s, c, m.tc1, m.ts1)


def _to_ping(s, c, m):
    return Ping(s, c, m.time_usec, m.seq, m.target_system, m.target_component)


CONVERTERS.update({
    _m.MAVLINK_MSG_ID_COMMAND_INT: _to_cmd_int,
    _m.MAVLINK_MSG_ID_MISSION_REQUEST_LIST: _to_mission_request_list,
    _m.MAVLINK_MSG_ID_MISSION_COUNT: _to_mission_count,
    _m.MAVLINK_MSG_ID_MISSION_CLEAR_ALL: _to_mission_clear_all,
    _m.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL: _to_ftp,
    _m.MAVLINK_MSG_ID_TIMESYNC: _to_timesync,
    _m.MAVLINK_MSG_ID_PING: _to_ping,
})

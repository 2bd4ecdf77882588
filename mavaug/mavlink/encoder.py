"""The MAVLink 2 encoder: typed values in, frames (bytes) out, from one identity.

No sockets, no clock. Non-finite floats and out-of-range normalised torques are refused with
:class:`CodecError` so they never leave. The per-tick messages (HIGHRES_IMU, ATTITUDE,
ATTITUDE_QUATERNION, ACTUATOR_CONTROL_TARGET, SET_ACTUATOR_CONTROL_TARGET) are framed here
directly (:mod:`mavaug.mavlink.framing`), byte for byte what pymavlink's ``pack`` writes; the
others go through pymavlink's message objects. With a signer
(:class:`mavaug.mavlink.signing.Signer`) every frame is signed.
"""

from __future__ import annotations

import math

from mavaug.mavlink import mavlink2 as _m
from mavaug.mavlink.framing import CRC, HEADER_V2, V2_MAGIC, crc16
from mavaug.mavlink.identities import PLANT


class CodecError(ValueError):
    """A value cannot be encoded (non-finite, out of range, too long)."""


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
        body = HEADER_V2.pack(V2_MAGIC, len(p), 0, 0, mav.seq, mav.srcSystem, mav.srcComponent,
                        msgid & 0xFFFF, msgid >> 16) + p
        mav.seq = (mav.seq + 1) & 0xFF
        self.frames += 1
        frame = body + CRC.pack(crc16(body, len(body), mt.crc_extra))
        if self.signer is not None:
            frame = self.signer.sign(frame, mt.crc_extra)
        return frame

    # -- both ends
    def heartbeat(self, mav_type: int, autopilot: int, base_mode: int = 0, custom_mode: int = 0,
                  system_status: int = _m.MAV_STATE_ACTIVE) -> bytes:
        return self.pack(_m.MAVLink_heartbeat_message(mav_type, autopilot, base_mode, custom_mode,
                                                      system_status, 3))

    def statustext(self, severity: int, text: str) -> bytes:
        return self.pack(_m.MAVLink_statustext_message(
            severity, text.encode("ascii", "replace")[:50], 0, 0))

    def command_long(self, target, command: int, params=(0.0,) * 7, confirmation: int = 0) -> bytes:
        p = list(params) + [0.0] * (7 - len(params))
        return self.pack(_m.MAVLink_command_long_message(target[0], target[1], command,
                                                         confirmation, *p))

    def command_ack(self, command: int, result: int, target, result_param2: int = 0,
                    progress: int = 0) -> bytes:
        return self.pack(_m.MAVLink_command_ack_message(command, result, progress, result_param2,
                                                        target[0], target[1]))

    def param_value(self, name: str, value: float, param_type: int, count: int,
                    index: int) -> bytes:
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

    def actuator_control_target(self, time_usec: int, torque_norm, thrust_norm: float = 0.0,
                                applied: int = 0, applied_norm=(0.0, 0.0, 0.0)) -> bytes:
        """u_b normalised in controls[0..2], the collective in controls[3]; with ``applied``
        (APPLIED_COMPANION or APPLIED_DROPPED, in controls[7]) the augmentation applied over the
        previous tick, normalised, in controls[4..6] (see messages.ActuatorTarget)."""
        a = applied_norm
        _check(*torque_norm, thrust_norm, *a)
        c = torque_norm
        return self._frame(_MT_ACT, time_usec, c[0], c[1], c[2], thrust_norm,
                           a[0], a[1], a[2], float(applied), 0)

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
    def set_actuator_control_target(self, time_usec: int, torque_norm, target=PLANT,
                                    transition: bool = False) -> bytes:
        """u_a normalised in controls[0..2]; controls[7] = 1 while it is in a transition."""
        c = torque_norm
        _check(*c)
        if not (-1.0 <= c[0] <= 1.0 and -1.0 <= c[1] <= 1.0 and -1.0 <= c[2] <= 1.0):
            raise CodecError(f"normalised torque {tuple(c)!r} outside [-1, 1]")
        return self._frame(_MT_SET_ACT, time_usec, c[0], c[1], c[2], 0.0, 0.0, 0.0, 0.0,
                           1.0 if transition else 0.0, 0, target[0], target[1])

    def debug_vect(self, name: str, time_usec: int, xyz) -> bytes:
        _check(*xyz)
        return self.pack(_m.MAVLink_debug_vect_message(name.encode("ascii")[:10], time_usec,
                                                       xyz[0], xyz[1], xyz[2]))

    def named_value_float(self, time_boot_ms: int, name: str, value: float) -> bytes:
        _check(value)
        return self.pack(_m.MAVLink_named_value_float_message(time_boot_ms & 0xFFFFFFFF,
                                                              name.encode("ascii")[:10], value))

"""The MAVLink 2 encoder: typed values in, frames (bytes) out, from one identity.

No sockets, no clock. Non-finite floats and out-of-range normalised torques are refused with
:class:`CodecError` so they never leave. The per-tick messages (HIGHRES_IMU, ATTITUDE,
ATTITUDE_QUATERNION, ACTUATOR_CONTROL_TARGET, SERVO_OUTPUT_RAW, SET_ACTUATOR_CONTROL_TARGET,
and the telemetry's DEBUG_VECT and NAMED_VALUE_FLOAT) are framed here directly
(:mod:`mavaug.mavlink.codec.framing`: pymavlink's own payload struct, a precomputed header and CRC
seed), byte for byte what pymavlink's ``pack`` writes; the others go through pymavlink's
message objects. With a signer (:class:`mavaug.mavlink.codec.signing.Signer`) every frame is signed.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from mavaug.mavlink import mavlink2 as _m
from mavaug.mavlink.codec.framing import CRC, crc16_seeded
from mavaug.mavlink.codec.identities import PLANT

_isfinite = math.isfinite


class CodecError(ValueError):
    """A value cannot be encoded (non-finite, out of range, too long)."""


class _Hot(NamedTuple):
    """What framing one message type needs, precomputed: pymavlink's payload struct's ``pack``,
    the header's message id bytes (low 16 bits, high 8), and the CRC seed as one byte."""

    pack: object
    id_lo: int
    id_hi: int
    extra: bytes
    crc_extra: int


def _hot(msgid: int) -> _Hot:
    mt = _m.mavlink_map[msgid]
    return _Hot(mt.unpacker.pack, msgid & 0xFFFF, msgid >> 16, bytes((mt.crc_extra,)),
                mt.crc_extra)


_MT_IMU = _hot(_m.MAVLINK_MSG_ID_HIGHRES_IMU)
_MT_ATT = _hot(_m.MAVLINK_MSG_ID_ATTITUDE)
_MT_ATTQ = _hot(_m.MAVLINK_MSG_ID_ATTITUDE_QUATERNION)
_MT_ACT = _hot(_m.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET)
_MT_SET_ACT = _hot(_m.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET)
_MT_SERVO = _hot(_m.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW)
_MT_ATT_TARGET = _hot(_m.MAVLINK_MSG_ID_ATTITUDE_TARGET)
#: ATTITUDE_TARGET type_mask: body roll, pitch, yaw rate (1, 2, 4) and throttle (64) ignored
_ATT_TARGET_RATES_THRUST_IGNORED = 0x47
_MT_DEBUG_VECT = _hot(_m.MAVLINK_MSG_ID_DEBUG_VECT)
_MT_NVF = _hot(_m.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT)
# the MAVLink 2 header after the magic byte: len, incompat, compat, seq, sysid, compid, msgid
_HEADER9 = __import__("struct").Struct("<BBBBBBHB")
_pack_header9 = _HEADER9.pack
_pack_crc = CRC.pack
_NO_SERVOS_9_16 = (0,) * 8


def _check(*xs):
    for x in xs:
        if not _isfinite(x):
            raise CodecError(f"refusing to encode a non-finite value {x!r}")


class Encoder:
    """Typed values -> MAVLink 2 frames (bytes) from one identity, with its own sequence number.

    Non-finite floats are refused (:class:`CodecError`) so they never leave. With a
    ``signer`` (:class:`mavaug.mavlink.codec.signing.Signer`) every frame is signed.
    """

    def __init__(self, sysid: int, compid: int, signer=None):
        self.sysid, self.compid = sysid, compid
        self._mav = _m.MAVLink(None, sysid, compid)
        self.frames = 0
        self.signer = signer

    def pack(self, msg) -> bytes:
        """One frame from a pymavlink message object (advances the sequence number).

        Parameters
        ----------
        msg : pymavlink MAVLink_message
            The message.

        Returns
        -------
        bytes
            The frame (signed with a signer).
        """
        b = msg.pack(self._mav)
        self._mav.seq = (self._mav.seq + 1) & 0xFF
        self.frames += 1
        if self.signer is not None:
            b = self.signer.sign(b, msg.crc_extra)
        return b

    def _frame(self, hot: _Hot, *wire_values) -> bytes:
        """One frame from the wire-ordered field values of a precomputed message type: the same
        bytes as pymavlink's ``pack`` (MAVLink 2 trailing-zero truncation, CRC with crc_extra),
        in a few C calls."""
        payload = hot.pack(*wire_values)
        p = payload.rstrip(b"\x00") or payload[:1]
        mav = self._mav
        seq = mav.seq
        body = _pack_header9(len(p), 0, 0, seq, self.sysid, self.compid, hot.id_lo,
                             hot.id_hi) + p
        mav.seq = (seq + 1) & 0xFF
        self.frames += 1
        frame = b"\xfd" + body + _pack_crc(crc16_seeded(body + hot.extra))
        if self.signer is not None:
            frame = self.signer.sign(frame, hot.crc_extra)
        return frame

    # -- both ends
    def heartbeat(self, mav_type: int, autopilot: int, base_mode: int = 0, custom_mode: int = 0,
                  system_status: int = _m.MAV_STATE_ACTIVE) -> bytes:
        """HEARTBEAT of this identity.

        Parameters
        ----------
        mav_type : int
            MAV_TYPE.
        autopilot : int
            MAV_AUTOPILOT.
        base_mode, custom_mode : int
            The mode fields.
        system_status : int
            MAV_STATE.

        Returns
        -------
        bytes
            The frame (signed with a signer).
        """
        return self.pack(_m.MAVLink_heartbeat_message(mav_type, autopilot, base_mode, custom_mode,
                                                      system_status, 3))

    def statustext(self, severity: int, text: str) -> bytes:
        """STATUSTEXT ``text`` (ASCII, others replaced; cut at 50 characters).

        Parameters
        ----------
        severity : int
            MAV_SEVERITY.
        text : str
            The line.

        Returns
        -------
        bytes
            The frame (signed with a signer).
        """
        return self.pack(_m.MAVLink_statustext_message(
            severity, text.encode("ascii", "replace")[:50], 0, 0))

    def command_long(self, target, command: int, params=(0.0,) * 7, confirmation: int = 0) -> bytes:
        """COMMAND_LONG ``command`` to ``target``.

        Parameters
        ----------
        target : (int, int)
            The receiver's (system id, component id).
        command : int
            MAV_CMD.
        params : sequence of float
            param1.. (up to 7; the rest 0).
        confirmation : int
            The retry count.

        Returns
        -------
        bytes
            The frame (signed with a signer).
        """
        p = list(params) + [0.0] * (7 - len(params))
        return self.pack(_m.MAVLink_command_long_message(target[0], target[1], command,
                                                         confirmation, *p))

    def command_ack(self, command: int, result: int, target, result_param2: int = 0,
                    progress: int = 0) -> bytes:
        """COMMAND_ACK of ``command`` to ``target``.

        Parameters
        ----------
        command : int
            MAV_CMD answered.
        result : int
            MAV_RESULT.
        target : (int, int)
            The receiver's (system id, component id).
        result_param2 : int
            Extra result information.
        progress : int
            Progress, % (MAV_RESULT_IN_PROGRESS).

        Returns
        -------
        bytes
            The frame (signed with a signer).
        """
        return self.pack(_m.MAVLink_command_ack_message(command, result, progress, result_param2,
                                                        target[0], target[1]))

    def param_value(self, name: str, value: float, param_type: int, count: int,
                    index: int) -> bytes:
        """PARAM_VALUE of parameter ``name``.

        Parameters
        ----------
        name : str
            The parameter (ASCII, at most 16 characters).
        value : float
            Its value.
        param_type : int
            MAV_PARAM_TYPE.
        count, index : int
            The vehicle's parameter count and this one's index.

        Returns
        -------
        bytes
            The frame (signed with a signer).

        Raises
        ------
        CodecError
            A non-finite value.
        """
        _check(value)
        return self.pack(_m.MAVLink_param_value_message(name.encode("ascii"), value, param_type,
                                                        count, index))

    def param_set(self, target, name: str, value: float,
                  param_type: int = _m.MAV_PARAM_TYPE_REAL32) -> bytes:
        """PARAM_SET ``name`` = ``value`` to ``target``.

        Parameters
        ----------
        target : (int, int)
            The receiver's (system id, component id).
        name : str
            The parameter (ASCII, at most 16 characters).
        value : float
            The new value.
        param_type : int
            MAV_PARAM_TYPE.

        Returns
        -------
        bytes
            The frame (signed with a signer).

        Raises
        ------
        CodecError
            A non-finite value, or a name longer than 16 characters.
        """
        _check(value)
        if len(name) > 16:
            raise CodecError(f"parameter name {name!r} longer than 16 characters")
        return self.pack(_m.MAVLink_param_set_message(target[0], target[1], name.encode("ascii"),
                                                      value, param_type))

    def param_request_read(self, target, name: str = "", index: int = -1) -> bytes:
        """PARAM_REQUEST_READ of ``name`` (or of ``index`` >= 0) to ``target``.

        Parameters
        ----------
        target : (int, int)
            The receiver's (system id, component id).
        name : str
            The parameter.
        index : int
            Its index, or -1 to ask by name.

        Returns
        -------
        bytes
            The frame (signed with a signer).
        """
        return self.pack(_m.MAVLink_param_request_read_message(target[0], target[1],
                                                               name.encode("ascii"), index))

    def param_request_list(self, target) -> bytes:
        """PARAM_REQUEST_LIST to ``target``.

        Parameters
        ----------
        target : (int, int)
            The receiver's (system id, component id).

        Returns
        -------
        bytes
            The frame (signed with a signer).
        """
        return self.pack(_m.MAVLink_param_request_list_message(target[0], target[1]))

    # -- plant
    # The per-tick methods check finiteness with one isfinite of the sum (finite values sum to a
    # finite number unless it overflows, and a NaN or an inf makes the sum non-finite); only a
    # non-finite sum looks at each value, so the error and the refusal are those of _check.
    def highres_imu(self, time_usec: int, gyro_rad_s, accel_m_s2) -> bytes:
        """HIGHRES_IMU: gyro (rad/s) and accel (m/s^2) of the tick at ``time_usec`` (us).

        Parameters
        ----------
        time_usec : int
            The tick's time, us.
        gyro_rad_s : sequence of 3 float
            Body rates, rad/s.
        accel_m_s2 : sequence of 3 float
            Specific force, m/s^2.

        Returns
        -------
        bytes
            The frame (signed with a signer).

        Raises
        ------
        CodecError
            A non-finite value.
        """
        g0, g1, g2 = gyro_rad_s
        a0, a1, a2 = accel_m_s2
        if not _isfinite(g0 + g1 + g2 + a0 + a1 + a2):
            _check(g0, g1, g2, a0, a1, a2)
        return self._frame(_MT_IMU, time_usec, a0, a1, a2, g0, g1, g2,
                           0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0b111111, 0)

    def attitude(self, time_boot_ms: int, euler_rad, rates_rad_s) -> bytes:
        """ATTITUDE: Euler angles (rad) and body rates (rad/s) at ``time_boot_ms`` (ms).

        Parameters
        ----------
        time_boot_ms : int
            Time since boot, ms (wrapped to 32 bits).
        euler_rad : sequence of 3 float
            Roll, pitch, yaw, rad.
        rates_rad_s : sequence of 3 float
            Body rates, rad/s.

        Returns
        -------
        bytes
            The frame (signed with a signer).

        Raises
        ------
        CodecError
            A non-finite value.
        """
        e0, e1, e2 = euler_rad
        r0, r1, r2 = rates_rad_s
        if not _isfinite(e0 + e1 + e2 + r0 + r1 + r2):
            _check(e0, e1, e2, r0, r1, r2)
        return self._frame(_MT_ATT, time_boot_ms & 0xFFFFFFFF, e0, e1, e2, r0, r1, r2)

    def attitude_quaternion(self, time_boot_ms: int, q_wxyz, rates_rad_s) -> bytes:
        """ATTITUDE_QUATERNION: q (w, x, y, z) and body rates (rad/s) at ``time_boot_ms``.

        Parameters
        ----------
        time_boot_ms : int
            Time since boot, ms (wrapped to 32 bits).
        q_wxyz : sequence of 4 float
            The attitude quaternion.
        rates_rad_s : sequence of 3 float
            Body rates, rad/s.

        Returns
        -------
        bytes
            The frame (signed with a signer).

        Raises
        ------
        CodecError
            A non-finite value.
        """
        q0, q1, q2, q3 = q_wxyz
        r0, r1, r2 = rates_rad_s
        if not _isfinite(q0 + q1 + q2 + q3 + r0 + r1 + r2):
            _check(q0, q1, q2, q3, r0, r1, r2)
        return self._frame(_MT_ATTQ, time_boot_ms & 0xFFFFFFFF, q0, q1, q2, q3,
                           r0, r1, r2, 0.0, 0.0, 0.0, 0.0)

    def actuator_control_target(self, time_usec: int, torque_norm, thrust_norm: float = 0.0,
                                applied: int = 0, applied_norm=(0.0, 0.0, 0.0)) -> bytes:
        """u_b normalised in controls[0..2], the collective in controls[3]; with ``applied``
        (APPLIED_COMPANION or APPLIED_DROPPED, in controls[7]) the augmentation applied over the
        previous tick, normalised, in controls[4..6] (see messages.ActuatorTarget).

        Parameters
        ----------
        time_usec : int
            The tick's time, us.
        torque_norm : sequence of 3 float
            u_b over the torque limit.
        thrust_norm : float
            The collective, normalised.
        applied : int
            0, APPLIED_COMPANION or APPLIED_DROPPED.
        applied_norm : sequence of 3 float
            The augmentation applied, over the torque limit.

        Returns
        -------
        bytes
            The frame (signed with a signer).

        Raises
        ------
        CodecError
            A non-finite value.
        """
        c0, c1, c2 = torque_norm
        a0, a1, a2 = applied_norm
        if not _isfinite(c0 + c1 + c2 + thrust_norm + a0 + a1 + a2):
            _check(c0, c1, c2, thrust_norm, a0, a1, a2)
        return self._frame(_MT_ACT, time_usec, c0, c1, c2, thrust_norm,
                           a0, a1, a2, float(applied), 0)

    def sys_status(self, load_permille: int = 0, drop_rate_comm: int = 0, errors_comm: int = 0,
                   errors_count=(0, 0, 0, 0)) -> bytes:
        """SYS_STATUS: gyro, accel, rate and attitude control, motors present and healthy.

        Parameters
        ----------
        load_permille : int
            Load, permille (at most 1000).
        drop_rate_comm : int
            Dropped datagrams, 1/100 % (at most 10000).
        errors_comm : int
            Frames refused.
        errors_count : sequence of 4 int
            errors_count1..4.

        Returns
        -------
        bytes
            The frame (signed with a signer).
        """
        sensors = (_m.MAV_SYS_STATUS_SENSOR_3D_GYRO | _m.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | _m.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
                   | _m.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
                   | _m.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)
        ec = [min(int(x), 0xFFFF) for x in errors_count]
        return self.pack(_m.MAVLink_sys_status_message(
            sensors, sensors, sensors, min(int(load_permille), 1000), 0xFFFF, -1, -1,
            min(int(drop_rate_comm), 10000), min(int(errors_comm), 0xFFFF), *ec))

    def attitude_target(self, time_boot_ms: int, q_wxyz) -> bytes:
        """ATTITUDE_TARGET: the attitude the controller is asked to hold, q (w, x, y, z), at
        ``time_boot_ms`` (ms); the body rates and the thrust are marked ignored (type_mask 0x47),
        as a vehicle that holds an attitude reports it.

        Parameters
        ----------
        time_boot_ms : int
            Time since boot, ms (wrapped to 32 bits).
        q_wxyz : sequence of 4 float
            The attitude asked for.

        Returns
        -------
        bytes
            The frame (signed with a signer).

        Raises
        ------
        CodecError
            A non-finite value.
        """
        q0, q1, q2, q3 = q_wxyz
        if not _isfinite(q0 + q1 + q2 + q3):
            _check(q0, q1, q2, q3)
        return self._frame(_MT_ATT_TARGET, time_boot_ms & 0xFFFFFFFF, q0, q1, q2, q3,
                           0.0, 0.0, 0.0, 0.0, _ATT_TARGET_RATES_THRUST_IGNORED)

    def servo_output_raw(self, time_usec: int, pwm_us) -> bytes:
        """SERVO_OUTPUT_RAW: up to 8 outputs, us (clipped to 16 bits; the others 0).

        Parameters
        ----------
        time_usec : int
            The tick's time, us (wrapped to 32 bits).
        pwm_us : sequence of float
            The outputs, us.

        Returns
        -------
        bytes
            The frame (signed with a signer).
        """
        p = [int(min(max(x, 0), 0xFFFF)) for x in pwm_us] + [0] * (8 - len(pwm_us))
        return self._frame(_MT_SERVO, time_usec & 0xFFFFFFFF, *p[:8], 0, *_NO_SERVOS_9_16)

    # -- companion
    def set_actuator_control_target(self, time_usec: int, torque_norm, target=PLANT,
                                    transition: bool = False) -> bytes:
        """u_a normalised in controls[0..2]; controls[7] = 1 while it is in a transition.

        Parameters
        ----------
        time_usec : int
            The tick's time it answers, us.
        torque_norm : sequence of 3 float
            u_a over the torque limit, in [-1, 1].
        target : (int, int)
            The receiver's (system id, component id).
        transition : bool
            u_a is ramping (engage, disengage, fade).

        Returns
        -------
        bytes
            The frame (signed with a signer).

        Raises
        ------
        CodecError
            A value that is not finite or outside [-1, 1].
        """
        c0, c1, c2 = torque_norm
        if not (-1.0 <= c0 <= 1.0 and -1.0 <= c1 <= 1.0 and -1.0 <= c2 <= 1.0):
            _check(c0, c1, c2)   # NaN fails the range test too: say which it is
            raise CodecError(f"normalised torque {tuple(torque_norm)!r} outside [-1, 1]")
        return self._frame(_MT_SET_ACT, time_usec, c0, c1, c2, 0.0, 0.0, 0.0, 0.0,
                           1.0 if transition else 0.0, 0, target[0], target[1])

    def debug_vect(self, name: str, time_usec: int, xyz) -> bytes:
        """DEBUG_VECT ``name`` (ASCII, cut at 10 characters) of x, y, z at ``time_usec``.

        Parameters
        ----------
        name : str
            The vector's name.
        time_usec : int
            Its time, us.
        xyz : sequence of 3 float
            The values.

        Returns
        -------
        bytes
            The frame (signed with a signer).

        Raises
        ------
        CodecError
            A non-finite value.
        """
        x, y, z = xyz
        if not _isfinite(x + y + z):
            _check(x, y, z)
        return self._frame(_MT_DEBUG_VECT, time_usec, x, y, z, name.encode("ascii")[:10])

    def named_value_float(self, time_boot_ms: int, name: str, value: float) -> bytes:
        """NAMED_VALUE_FLOAT ``name`` (ASCII, cut at 10 characters) at ``time_boot_ms``.

        Parameters
        ----------
        time_boot_ms : int
            Time since boot, ms (wrapped to 32 bits).
        name : str
            The value's name.
        value : float
            The value.

        Returns
        -------
        bytes
            The frame (signed with a signer).

        Raises
        ------
        CodecError
            A non-finite value.
        """
        if not _isfinite(value):
            _check(value)
        return self._frame(_MT_NVF, time_boot_ms & 0xFFFFFFFF, value, name.encode("ascii")[:10])

"""The typed samples the decoder hands out: one frozen dataclass per MAVLink message we read.

``sysid``/``compid`` are the sender's. Vectors are tuples of floats, in the units their names
carry (rad/s, m/s^2, rad); torques are normalised to [-1, 1] by the plant's torque limit
(docs/DESIGN.md section 3). A sample exists only once every field passed validation
(:mod:`mavaug.mavlink.codec.converters`), so a consumer never sees NaN, inf or an out-of-range value
(except in ``CommandLong.params``, where NaN is legal MAVLink, and in ``ParamSet.value``, which
the vehicle must answer even when it refuses it; their consumers check what they read).
Text fields (``param_id``, ``StatusText.text``, ``name``) are as the peer sent them, control
characters included: print them through :func:`mavaug.mavlink.codec.peer_text.printable`.
"""

from __future__ import annotations

from dataclasses import dataclass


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
class AttitudeTarget:
    """ATTITUDE_TARGET: the attitude the vehicle's controller is asked to hold, a unit
    quaternion (w, x, y, z); None when its type_mask says the attitude is ignored."""

    sysid: int
    compid: int
    time_boot_ms: int
    q_wxyz: tuple | None


@dataclass(frozen=True, slots=True)
class ActuatorTarget:
    """ACTUATOR_CONTROL_TARGET group 0: controls[0..2] normalised torque (the baseline's u_b).

    ``applied`` is the vehicle's report on the previous tick (controls[7] a code, controls[4..6]
    the augmentation it applied, normalised): :data:`APPLIED_COMPANION` (the companion's u_a
    flew, shaped by the vehicle's guard), :data:`APPLIED_DROPPED` (no valid u_a: the vehicle
    flew its fallback), or None where controls[7] holds no code (a vehicle that does not report;
    the codes lie outside [-1, 1], so a normalised control can never look like one).
    ``applied_norm`` is the applied augmentation sat(u_b + u_a) - u_b over the torque limit, or
    None with ``applied``.
    """

    sysid: int
    compid: int
    time_usec: int
    torque_norm: tuple
    applied: int | None = None
    applied_norm: tuple | None = None


#: ACTUATOR_CONTROL_TARGET controls[7] codes: the report on the u_a applied over the last tick
APPLIED_COMPANION = 2
APPLIED_DROPPED = 3


@dataclass(frozen=True, slots=True)
class SetActuatorTarget:
    """SET_ACTUATOR_CONTROL_TARGET group 0: controls[0..2] normalised torque (u_a);
    ``transition`` (controls[7] = 1) says the companion's u_a is in a transition (engage or
    disengage ramp, stale fade, fault fade), which the vehicle rate-limits tick by tick."""

    sysid: int
    compid: int
    time_usec: int
    target_system: int
    target_component: int
    torque_norm: tuple
    transition: bool = False


@dataclass(frozen=True, slots=True)
class ParamSet:
    sysid: int
    compid: int
    target_system: int
    target_component: int
    param_id: str
    value: float  # as sent, NaN and inf included: the vehicle refuses and answers them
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


# -- what ground stations send on connect (answered by the vehicle, sitl_plant/gcs.py)

@dataclass(frozen=True, slots=True)
class CommandInt:
    """COMMAND_INT. ``params`` are (param1..param4, x, y, z) as floats, so a consumer reads them
    as it reads :class:`CommandLong`'s; NaN is legal in param1..4 and z (the consumer checks)."""

    sysid: int
    compid: int
    target_system: int
    target_component: int
    frame: int
    command: int
    params: tuple


@dataclass(frozen=True, slots=True)
class MissionRequestList:
    """MISSION_REQUEST_LIST: a download of the plan of ``mission_type`` (MAV_MISSION_TYPE)."""

    sysid: int
    compid: int
    target_system: int
    target_component: int
    mission_type: int


@dataclass(frozen=True, slots=True)
class MissionCount:
    """MISSION_COUNT received: the start of an upload of ``count`` items of ``mission_type``."""

    sysid: int
    compid: int
    target_system: int
    target_component: int
    count: int
    mission_type: int


@dataclass(frozen=True, slots=True)
class MissionClearAll:
    sysid: int
    compid: int
    target_system: int
    target_component: int
    mission_type: int


@dataclass(frozen=True, slots=True)
class FileTransfer:
    """FILE_TRANSFER_PROTOCOL (MAVFTP): ``payload`` is the 251-byte FTP packet as sent (header:
    seq uint16, session, opcode, size, req_opcode, burst_complete, padding, offset uint32)."""

    sysid: int
    compid: int
    target_network: int
    target_system: int
    target_component: int
    payload: bytes


@dataclass(frozen=True, slots=True)
class Timesync:
    """TIMESYNC: ``tc1_ns`` 0 in a request, the responder's time (ns) in an answer; ``ts1_ns``
    the requester's time (ns), echoed in the answer."""

    sysid: int
    compid: int
    tc1_ns: int
    ts1_ns: int


@dataclass(frozen=True, slots=True)
class Ping:
    """PING: a request has target_system 0; the answer echoes time_usec and seq to the sender."""

    sysid: int
    compid: int
    time_usec: int
    seq: int
    target_system: int
    target_component: int

"""MAVLink 2 codec: bytes in, typed and validated samples out; typed values in, bytes out.

The one namespace callers import (``from mavaug.mavlink import codec as C``; ``C.Imu``,
``C.PLANT``, ``C.Decoder``, ``C.MSG`` ...). It holds nothing of its own: it re-exports the public
names of the modules that do the work, so every name keeps one home.

- :mod:`mavaug.mavlink.identities`: identities (:data:`PLANT`, :data:`COMPANION`, :data:`GCS`),
  command ids, the torque-limit parameter names, :class:`AllowList` and the two programs'
  policies, :data:`MSG` (pymavlink's common dialect) and :func:`mav_const` (a dialect constant
  by name, with a fallback for releases that lack it).
- :mod:`mavaug.mavlink.messages`: the typed samples (:class:`Imu`, :class:`ActuatorTarget` ...).
- :mod:`mavaug.mavlink.converters`: field validation (the ``*_MAX`` / ``*_TOL`` bounds) and the
  converters from a decoded payload to a sample.
- :mod:`mavaug.mavlink.framing`: the MAVLink 1 / 2 frame layout and CRC-16/MCRF4XX.
- :mod:`mavaug.mavlink.decoder`: :class:`Decoder` (per-datagram framing, allow-list, CRC,
  signature, decoding, validation, time stamps) and its drop reasons (``DROP_*``).
- :mod:`mavaug.mavlink.encoder`: :class:`Encoder` and :class:`CodecError`.

No sockets, no clock (docs/DESIGN.md sections 2 and 7). ``_crc16`` stays here as the old name of
:func:`mavaug.mavlink.framing.crc16`.
"""

from __future__ import annotations

from mavaug.mavlink.converters import (ACCEL_MAX_M_S2, ANGLE_TOL_RAD, CONVERTERS, FAST_CONVERTERS,
                                       GYRO_MAX_RAD_S, NORMALISED_MAX, QUAT_NORM_TOL,
                                       InvalidField)
from mavaug.mavlink.decoder import (DROP_BAD_CRC, DROP_BAD_INCOMPAT, DROP_BAD_LENGTH,
                                    DROP_BAD_MAGIC, DROP_BUDGET, DROP_DECODE, DROP_FIELD,
                                    DROP_REASONS, MAX_FRAMES_PER_DATAGRAM,
                                    DROP_REASONS_SIGNING, DROP_SOURCE, DROP_TIME, DROP_TRUNCATED,
                                    DROP_UNKNOWN_ID, TIME_REBASE_AFTER, Decoder)
from mavaug.mavlink.encoder import CodecError, Encoder
from mavaug.mavlink.framing import crc16
from mavaug.mavlink.framing import crc16 as _crc16  # noqa: F401  (the old name)
from mavaug.mavlink.identities import (CMD_MAVAUG_ENGAGE, CMD_SIM_CLEAR_FAULTS, COMPANION, GCS,
                                       GROUND, GROUND_SYSIDS, MSG, PLANT, TORQUE_LIMIT_PARAMS,
                                       AllowList,
                                       companion_allow_list, mav_const, plant_allow_list)
from mavaug.mavlink.messages import (APPLIED_COMPANION, APPLIED_DROPPED, ActuatorTarget,
                                     Attitude, AttitudeQuaternion, AttitudeTarget, CommandAck,
                                     CommandLong, DebugVect, Heartbeat, Imu, NamedValueFloat,
                                     ParamRequestList, ParamRequestRead, ParamSet, ParamValue,
                                     ServoOutput, SetActuatorTarget, StatusText, SysStatus)

__all__ = [
    # identities
    "PLANT", "COMPANION", "GCS", "GROUND", "GROUND_SYSIDS", "TORQUE_LIMIT_PARAMS",
    "CMD_MAVAUG_ENGAGE", "CMD_SIM_CLEAR_FAULTS", "MSG", "mav_const", "AllowList",
    "plant_allow_list", "companion_allow_list",
    # messages
    "Heartbeat", "Imu", "Attitude", "AttitudeQuaternion", "AttitudeTarget", "ActuatorTarget",
    "SetActuatorTarget",
    "ParamSet", "ParamRequestRead", "ParamRequestList", "ParamValue", "CommandLong", "CommandAck",
    "StatusText", "DebugVect", "NamedValueFloat", "SysStatus", "ServoOutput",
    "APPLIED_COMPANION", "APPLIED_DROPPED",
    # converters
    "GYRO_MAX_RAD_S", "ACCEL_MAX_M_S2", "QUAT_NORM_TOL", "ANGLE_TOL_RAD", "NORMALISED_MAX",
    "InvalidField", "CONVERTERS", "FAST_CONVERTERS",
    # framing
    "crc16",
    # decoder
    "TIME_REBASE_AFTER", "DROP_BAD_MAGIC", "DROP_TRUNCATED", "DROP_BAD_INCOMPAT",
    "DROP_UNKNOWN_ID", "DROP_SOURCE", "DROP_BAD_CRC", "DROP_BAD_LENGTH", "DROP_DECODE",
    "DROP_FIELD", "DROP_TIME", "DROP_BUDGET", "MAX_FRAMES_PER_DATAGRAM", "DROP_REASONS",
    "DROP_REASONS_SIGNING", "Decoder",
    # encoder
    "CodecError", "Encoder",
]

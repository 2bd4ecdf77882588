"""The codec wing: MAVLink 2 bytes in, typed and validated samples out; typed values in, bytes out.

Everything here is pure: no sockets, no clock, no files but the signing keys' (docs/DESIGN.md
sections 2 and 7). The links (:mod:`mavaug.mavlink.links`) move its bytes and the logs
(:mod:`mavaug.mavlink.logs`) keep them; neither is imported here.

This package is the one namespace callers import (``from mavaug.mavlink import codec``;
``codec.Imu``, ``codec.PLANT``, ``codec.Decoder``, ``codec.MSG`` ...). It holds nothing of its
own: it re-exports the public names of the modules that do the work, so every name keeps one
home.

- :mod:`~mavaug.mavlink.codec.identities`: identities (:data:`PLANT`, :data:`COMPANION`,
  :data:`GCS`, :data:`GROUND_SYSIDS`), command ids, the torque-limit parameter names,
  :class:`AllowList` and the two programs' policies, :data:`MSG` (pymavlink's common dialect)
  and :func:`mav_const` (a dialect constant by name, with a fallback for releases that lack it).
  The one place system and component ids are defined.
- :mod:`~mavaug.mavlink.codec.messages`: the typed samples (:class:`Imu`,
  :class:`ActuatorTarget` ...).
- :mod:`~mavaug.mavlink.codec.converters`: field validation (the ``*_MAX`` / ``*_TOL`` bounds)
  and the converters from a decoded payload to a sample.
- :mod:`~mavaug.mavlink.codec.framing`: the MAVLink 1 / 2 frame layout and CRC-16/MCRF4XX.
- :mod:`~mavaug.mavlink.codec.decoder`: :class:`Decoder` (per-datagram framing, allow-list,
  CRC, signature, decoding, validation, time stamps) and its drop reasons (``DROP_*``).
- :mod:`~mavaug.mavlink.codec.encoder`: :class:`Encoder` and :class:`CodecError`.

Imported by their own names (not re-exported): :mod:`~mavaug.mavlink.codec.signing` (with
:mod:`~mavaug.mavlink.codec.signing_keys` and :mod:`~mavaug.mavlink.codec.signing_verify`),
:mod:`~mavaug.mavlink.codec.params` (the vehicle's parameter table, the wire contract of
PARAM_SET / PARAM_VALUE), :mod:`~mavaug.mavlink.codec.gate` (garbage sources turned away before
the decoder), :mod:`~mavaug.mavlink.codec.stream_framer` (frames found in a byte stream; the
framing of a stream is the codec's, the stream is the link's) and
:mod:`~mavaug.mavlink.codec.peer_text` (text a peer sent, made safe to print).

``_crc16`` stays here as the old name of :func:`mavaug.mavlink.codec.framing.crc16`.
"""

from __future__ import annotations

from mavaug.mavlink.codec.converters import (ACCEL_MAX_M_S2, ANGLE_TOL_RAD, CONVERTERS,
                                             FAST_CONVERTERS, GYRO_MAX_RAD_S, NORMALISED_MAX,
                                             QUAT_NORM_TOL, InvalidField)
from mavaug.mavlink.codec.decoder import (DROP_BAD_CRC, DROP_BAD_INCOMPAT, DROP_BAD_LENGTH,
                                          DROP_BAD_MAGIC, DROP_BUDGET, DROP_DECODE, DROP_FIELD,
                                          DROP_REASONS, MAX_FRAMES_PER_DATAGRAM,
                                          DROP_REASONS_SIGNING, DROP_SOURCE, DROP_TIME,
                                          DROP_TRUNCATED, DROP_UNKNOWN_ID, TIME_REBASE_AFTER,
                                          Decoder)
from mavaug.mavlink.codec.encoder import CodecError, Encoder
from mavaug.mavlink.codec.framing import crc16
from mavaug.mavlink.codec.framing import crc16 as _crc16  # noqa: F401  (the old name)
from mavaug.mavlink.codec.identities import (CMD_MAVAUG_ENGAGE, CMD_SIM_CLEAR_FAULTS, COMPANION,
                                             GCS, GROUND, GROUND_SYSIDS, MSG, PLANT,
                                             TORQUE_LIMIT_PARAMS, AllowList, companion_allow_list,
                                             mav_const, plant_allow_list)
from mavaug.mavlink.codec.messages import (APPLIED_COMPANION, APPLIED_DROPPED, ActuatorTarget,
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

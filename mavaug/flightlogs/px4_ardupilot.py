"""Readers of other autopilots' logs: PX4 ULog (pyulog) and ArduPilot dataflash (pymavlink).

- PX4 ``.ulg`` (``pyulog.ULog``): the torque demand, already normalised, from
  ``vehicle_torque_setpoint`` xyz[0..2] or ``actuator_controls_0`` control[0..2] (whichever is
  logged faster); the body rate from ``vehicle_angular_velocity`` xyz[0..2] or
  ``sensor_combined`` gyro_rad[0..2] (faster first; a tie goes to ``vehicle_angular_velocity``,
  the controller's own input). Time stamps are ``timestamp`` in us.
- ArduPilot ``.bin`` (``pymavlink.DFReader.DFReader_binary``): the rate PIDs' outputs RATE
  ROut / POut / YOut (normalised) and the gyro IMU GyrX / GyrY / GyrZ (rad/s; RATE's R / P / Y,
  deg/s, where the log has no IMU). Time stamps are ``TimeUS``.

Neither format carries the torque limit in N m, so the inertia is left unknown. The densest
stretch is chosen by :func:`mavaug.flightlogs.types.assemble`.
"""

from __future__ import annotations

import math

import numpy as np

import mavaug.mavlink  # noqa: F401  (sets MAVLINK20 and the dialect before pymavlink loads)
from mavaug.flightlogs.types import FlightLog, FlightLogError, assemble, stream_rate_hz

TORQUE_TOPICS = (("vehicle_torque_setpoint", "xyz[{}]"), ("actuator_controls_0", "control[{}]"))
RATE_TOPICS = (("vehicle_angular_velocity", "xyz[{}]"), ("sensor_combined", "gyro_rad[{}]"))


def _topic(ulog, name, fmt):
    for d in ulog.data_list:
        if d.name == name and d.multi_id == 0:
            keys = [fmt.format(i) for i in range(3)]
            if all(k in d.data for k in keys) and len(d.data["timestamp"]) > 1:
                return (d.data["timestamp"] * 1e-6, np.column_stack([d.data[k] for k in keys]),
                        f"{name} {fmt.format('0..2')}")
    return None


def _fastest(found):
    """The stream with the highest rate (the first of a tie)."""
    best = None
    for f in found:
        if f is None:
            continue
        if best is None or stream_rate_hz(f[0]) > 1.05 * stream_rate_hz(best[0]):
            best = f
    return best


def read_ulog(path: str) -> FlightLog:
    """Read a PX4 ULog (module docstring).

    Parameters
    ----------
    path : str
        The .ulg file.

    Returns
    -------
    FlightLog
        The log's best stretch on a uniform grid: times (s), the torque demand as the log
        normalises it, body rates (rad/s); no torque limit.

    Raises
    ------
    FlightLogError
        pyulog cannot parse it, or it lacks a torque or a rate topic.
    """
    try:
        from pyulog import ULog
    except ImportError:  # pragma: no cover - a dependency of the package
        raise FlightLogError(f"{path}: reading a ULog needs pyulog (pip install pyulog)") from None
    names = [n for n, _ in TORQUE_TOPICS + RATE_TOPICS]
    try:
        ulog = ULog(path, message_name_filter_list=names)
    except OSError as exc:
        raise FlightLogError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except Exception as exc:  # noqa: BLE001 - pyulog raises plain exceptions on bad files
        raise FlightLogError(f"{path}: not a ULog pyulog can parse: {exc}") from None
    torque = _fastest([_topic(ulog, n, f) for n, f in TORQUE_TOPICS])
    rate = _fastest([_topic(ulog, n, f) for n, f in RATE_TOPICS])
    if torque is None or rate is None:
        missing = [what for what, x in (("a torque demand (" + " or ".join(
            n for n, _ in TORQUE_TOPICS) + ")", torque), ("a body rate (" + " or ".join(
                n for n, _ in RATE_TOPICS) + ")", rate)) if x is None]
        raise FlightLogError(f"{path}: the ULog has no {' and no '.join(missing)}")
    hw = ulog.msg_info_dict.get("ver_hw", "")
    notes = [f"hardware {hw}"] if hw else []
    return assemble(path, "ulog", torque[0], torque[1], rate[0], rate[1],
                    streams={"torque": torque[2], "rate": rate[2]}, notes=notes)


def read_dataflash(path: str) -> FlightLog:
    """Read an ArduPilot dataflash ``.bin`` (module docstring).

    Parameters
    ----------
    path : str
        The .bin file.

    Returns
    -------
    FlightLog
        The log's best stretch on a uniform grid: times (s), the torque demand as the log
        normalises it, body rates (rad/s); no torque limit.

    Raises
    ------
    FlightLogError
        pymavlink cannot parse it, or it has no RATE messages.
    """
    from pymavlink import DFReader

    try:
        log = DFReader.DFReader_binary(path)
    except OSError as exc:
        raise FlightLogError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except Exception as exc:  # noqa: BLE001 - DFReader raises plain exceptions on bad files
        raise FlightLogError(f"{path}: not a dataflash log pymavlink can parse: {exc}") from None
    rate_t, rate_out, rate_meas, imu_t, imu = [], [], [], [], []
    loop_hz = None
    while True:
        try:
            m = log.recv_match(type=["RATE", "IMU", "PARM"])
        except Exception as exc:  # noqa: BLE001
            raise FlightLogError(f"{path}: unreadable record: {exc}") from None
        if m is None:
            break
        tp = m.get_type()
        if tp == "RATE":
            rate_t.append(m.TimeUS * 1e-6)
            rate_out.append((m.ROut, m.POut, m.YOut))
            rate_meas.append((math.radians(m.R), math.radians(m.P), math.radians(m.Y)))
        elif tp == "IMU" and getattr(m, "I", 0) == 0:
            imu_t.append(m.TimeUS * 1e-6)
            imu.append((m.GyrX, m.GyrY, m.GyrZ))
        elif tp == "PARM" and m.Name == "SCHED_LOOP_RATE":
            loop_hz = float(m.Value)
    if len(rate_t) < 2:
        raise FlightLogError(f"{path}: no RATE messages (ROut/POut/YOut): nothing to fit")
    notes = []
    if loop_hz:
        notes.append(f"SCHED_LOOP_RATE {loop_hz:g} Hz (the loop), RATE logged at "
                     f"{(len(rate_t) - 1) / (rate_t[-1] - rate_t[0]):.2f} Hz on average")
    if len(imu_t) > 1:
        w_t, w, wname = imu_t, imu, "IMU GyrX/GyrY/GyrZ"
    else:
        w_t, w, wname = rate_t, rate_meas, "RATE R/P/Y (deg/s)"
    return assemble(path, "dataflash", rate_t, rate_out, w_t, w,
                    streams={"torque": "RATE ROut/POut/YOut", "rate": wname}, notes=notes)

"""Flight-log readers (the wire layer): one reader per format, one :class:`FlightLog` out.

- :mod:`~mavaug.flightlogs.mavaug_logs`: mavaug's own logs, the companion's tick CSV and
  ``.tlog`` and the vehicle's ``--csv``;
- :mod:`~mavaug.flightlogs.px4_ardupilot`: PX4 ULog (pyulog) and ArduPilot dataflash
  (pymavlink's DFReader);
- :mod:`~mavaug.flightlogs.types`: :class:`FlightLog`, the stretch choice and the uniform grid.

Pure readers: a file in, arrays out, no fitting (that is :mod:`mavaug.identify`).
"""

from __future__ import annotations

import os

from mavaug.flightlogs.types import FlightLog, FlightLogError, assemble, stream_rate_hz

__all__ = ["FlightLog", "FlightLogError", "assemble", "read_flight_log", "stream_rate_hz",
           "FORMATS"]

#: file name endings -> format, for the message of an unknown one
FORMATS = {".csv": "mavaug tick CSV (companion or vehicle)", ".tlog": "MAVLink telemetry log",
           ".ulg": "PX4 ULog", ".bin": "ArduPilot dataflash"}


def read_flight_log(path, torque_limit_nm=None) -> FlightLog:
    """Read any supported flight log, chosen by its file name ending.

    Parameters
    ----------
    path : str or path-like
        ``.csv`` (mavaug's companion or vehicle CSV), ``.tlog``, ``.ulg`` or ``.bin``.
    torque_limit_nm : tuple of 3 float, optional
        The vehicle's torque limit, N m: needed by mavaug's CSVs (they log N m); overrides a
        tlog's; ignored by ULog and dataflash, whose demand is normalised already.

    Returns
    -------
    FlightLog
        The log's best stretch on a uniform grid: times (s), the torque demand normalised by the
        limit, body rates (rad/s).

    Raises
    ------
    FlightLogError
        One line: the file and why it cannot be read.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FlightLogError(f"{path}: no such file")
    if os.path.isdir(path):
        raise FlightLogError(f"{path}: is a directory, not a flight log")
    ext = os.path.splitext(path)[1].lower()
    if ext == ".csv":
        from mavaug.flightlogs.mavaug_logs import read_mavaug_csv
        return read_mavaug_csv(path, torque_limit_nm)
    if ext == ".tlog":
        from mavaug.flightlogs.mavaug_logs import read_tlog
        return read_tlog(path, torque_limit_nm)
    if ext == ".ulg":
        from mavaug.flightlogs.px4_ardupilot import read_ulog
        return read_ulog(path)
    if ext == ".bin":
        from mavaug.flightlogs.px4_ardupilot import read_dataflash
        return read_dataflash(path)
    raise FlightLogError(f"{path}: unknown log format {ext or '(no extension)'!r}; allowed: "
                         + ", ".join(f"{k} ({v})" for k, v in FORMATS.items()))

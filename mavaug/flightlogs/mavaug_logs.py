"""Readers of mavaug's own logs: the companion's tick CSV and .tlog, the vehicle's ``--csv``.

- The companion's CSV (``mavaug connect --csv``, ``mavaug sysid --log``; columns
  :func:`mavaug.companion.ticklog.csv_columns`): ``time_usec``, ``omega_<axis>_rad_s`` (the
  gyro), ``u_b_<axis>_nm`` and ``u_a_<axis>_nm`` (N m). The torque flown is u = sat(u_b + u_a)
  at the torque limit; the CSV does not carry the limit, so the caller passes it.
- The vehicle's CSV (``sitl-plant --csv``; columns ``sitl_plant.session.TICK_COLUMNS``):
  ``tick``, ``t_s``, ``omega_<axis>_rad_s`` (the gyro), ``u_cmd_<axis>_nm`` (the saturated
  command) and ``u_a_<axis>_nm``; the limit is passed too.
- Both are named by the scheme of :mod:`mavaug.columns` (docs/LOGS.md); a header written before
  it (``omega_x``, ``u_b_y_nm``, ``p_rad_s``) is read through
  :func:`mavaug.columns.upgrade_header`, the one place that maps the old names.
- A ``.tlog`` (``mavaug connect --tlog``, ``sitl-plant --tlog``), read with pymavlink:
  HIGHRES_IMU gives the gyro, ACTUATOR_CONTROL_TARGET u_b normalised in controls[0..2] and, on
  the next tick, the augmentation the vehicle applied (controls[4..6], with its code in
  controls[7]); without that report, SET_ACTUATOR_CONTROL_TARGET's u_a (controls[0..2]) of the
  same ``time_usec``. The commanded torque is sat(u_b + u_a) in [-1, 1]. PARAM_VALUE
  ``TRQ_LIM_R/P/Y`` gives the torque limit when the log holds it.
"""

from __future__ import annotations

import csv
import math

import numpy as np

from mavaug import columns as COL
from mavaug.flightlogs.types import FlightLog, FlightLogError, assemble
from mavaug.mavlink import codec  # first: sets MAVLINK20 and the dialect for pymavlink

COMPANION_COLUMNS = ("time_usec", *COL.OMEGA, *COL.U_B, *COL.U_A)
PLANT_COLUMNS = ("t_s", *COL.OMEGA, *COL.U_CMD, *COL.U_A)  # and "tick" (not read)


def csv_kind(header) -> str | None:
    """``mavaug-companion-csv``, ``mavaug-plant-csv`` or None, from a CSV's header row (in this
    scheme's names or the old ones).

    Parameters
    ----------
    header : sequence of str
        The CSV's first row.

    Returns
    -------
    str or None
        The kind, or None for another CSV.
    """
    cols = set(COL.upgrade_header(header))
    if set(COMPANION_COLUMNS) <= cols:
        return "mavaug-companion-csv"
    if {"tick", *PLANT_COLUMNS} <= cols:
        return "mavaug-plant-csv"
    return None


def _limit(path: str, torque_limit_nm, kind: str):
    if torque_limit_nm is None:
        raise FlightLogError(f"{path}: a {kind} logs torque in N m and not the torque limit: "
                             "pass --torque-limit-nm R,P,Y (or --vehicle FILE) to normalise it")
    lim = tuple(float(x) for x in torque_limit_nm)
    if len(lim) != 3 or not all(math.isfinite(x) and x > 0 for x in lim):
        raise FlightLogError(f"{path}: torque limit {torque_limit_nm!r}: allowed three finite "
                             "numbers > 0, N m")
    return lim


def read_mavaug_csv(path: str, torque_limit_nm=None) -> FlightLog:
    """Read a companion or vehicle tick CSV (module docstring).

    Parameters
    ----------
    path : str
        The CSV.
    torque_limit_nm : tuple of 3 float
        The vehicle's torque limit, N m (the CSV does not carry it).

    Returns
    -------
    FlightLog
        The log's best stretch on a uniform grid: times (s), the torque demand normalised by the
        limit, body rates (rad/s).

    Raises
    ------
    FlightLogError
        Not one of mavaug's CSVs, a bad value, or no limit given.
    """
    try:
        with open(path, newline="") as fh:
            text = fh.read()
    except OSError as exc:
        raise FlightLogError(f"{path}: cannot read: {exc.strerror or exc}") from None
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]  # a last line cut by a kill (mavaug.mavlink.logs.tlog)
    rows = list(csv.reader(lines))
    if not rows:
        raise FlightLogError(f"{path}: empty file")
    header = rows[0]
    now = COL.upgrade_header(header)  # the old names mapped to this scheme's
    kind = csv_kind(now)
    if kind is None:
        raise FlightLogError(f"{path}: not a mavaug tick CSV: its header lacks the columns of "
                             f"either the companion's log ({', '.join(COMPANION_COLUMNS)}) or "
                             f"the vehicle's (tick, {', '.join(PLANT_COLUMNS)})")
    lim = np.asarray(_limit(path, torque_limit_nm, kind))
    col = {c: i for i, c in enumerate(now)}
    body = rows[1:]
    names = COMPANION_COLUMNS if kind == "mavaug-companion-csv" else PLANT_COLUMNS
    old = dict(zip(now, header))
    data = np.empty((len(body), len(names)))
    for r, row in enumerate(body):
        for j, name in enumerate(names):
            try:
                data[r, j] = float(row[col[name]])
            except (ValueError, IndexError):
                raise FlightLogError(f"{path}: line {r + 2}, column {old[name]}: "
                                     f"{(row[col[name]] if col[name] < len(row) else '')!r} "
                                     "is not a number") from None
    if kind == "mavaug-companion-csv":
        t = data[:, 0] * 1e-6
        w = data[:, 1:4]
        u_nm = np.clip(data[:, 4:7] + data[:, 7:10], -lim, lim)
        src = "u_b_<axis>_nm + u_a_<axis>_nm, saturated"
    else:
        t = data[:, 0]
        w = data[:, 1:4]
        u_nm = data[:, 4:7]
        src = "u_cmd_<axis>_nm (saturated u_b + u_a)"
    ua = data[:, 7:10] / lim
    return assemble(path, kind, t, u_nm / lim, t, w, torque_limit_nm=tuple(lim), t_ref=t,
                    ref=ua, streams={"torque": f"{src} / torque limit",
                                     "rate": "omega_<axis>_rad_s (gyro)"})


def _tlog_messages(path: str):
    """The messages of a .tlog that :func:`read_tlog` reads, by time_usec: HIGHRES_IMU gyro
    (rad/s), ACTUATOR_CONTROL_TARGET and SET_ACTUATOR_CONTROL_TARGET controls of group 0, and
    every PARAM_VALUE by name. Returns (imu, act, setact, params)."""
    from pymavlink import mavutil  # after mavaug.mavlink set MAVLINK20 and the dialect

    try:
        conn = mavutil.mavlink_connection(path, dialect="common", notimestamps=False)
    except OSError as exc:
        raise FlightLogError(f"{path}: cannot read: {exc.strerror or exc}") from None
    imu, act, setact, params = {}, {}, {}, {}
    want = ["HIGHRES_IMU", "ACTUATOR_CONTROL_TARGET", "SET_ACTUATOR_CONTROL_TARGET",
            "PARAM_VALUE"]
    try:
        while True:
            m = conn.recv_match(type=want)
            if m is None:
                break
            tp = m.get_type()
            if tp == "HIGHRES_IMU":
                imu[m.time_usec] = (m.xgyro, m.ygyro, m.zgyro)
            elif tp == "ACTUATOR_CONTROL_TARGET" and m.group_mlx == 0:
                act[m.time_usec] = tuple(m.controls)
            elif tp == "SET_ACTUATOR_CONTROL_TARGET" and m.group_mlx == 0:
                setact[m.time_usec] = tuple(m.controls[:3])
            elif tp == "PARAM_VALUE":
                pid = m.param_id.decode() if isinstance(m.param_id, bytes) else m.param_id
                params[pid.rstrip("\x00")] = float(m.param_value)
    finally:
        conn.close()
    return imu, act, setact, params


def _tlog_u_a(keys, act, setact, ub, notes: list):
    """u_a (normalised, shaped as u_b ``ub``) per tick ``keys``: from the vehicle's applied
    report where the log has one (tick k+1 reports tick k), else the companion's
    SET_ACTUATOR_CONTROL_TARGET (else 0, said in ``notes``). Returns (u_a, where from)."""
    code = np.array([act[k][7] for k in keys], float)
    reported = np.isin(code, (codec.APPLIED_COMPANION, codec.APPLIED_DROPPED))
    ua = np.zeros_like(ub)
    if reported[1:].any():
        # tick k+1 reports the augmentation applied over tick k
        applied = np.array([act[k][4:7] for k in keys], float)
        ua[:-1] = np.where(reported[1:, None], applied[1:], 0.0)
        where = "the vehicle's applied report (ACTUATOR_CONTROL_TARGET controls[4..6])"
    else:
        ua = np.array([setact.get(k, (0.0, 0.0, 0.0)) for k in keys], float)
        where = "SET_ACTUATOR_CONTROL_TARGET controls[0..2]"
        if not setact:
            notes.append("no u_a in the log: the torque is u_b alone")
    return ua, where


def read_tlog(path: str, torque_limit_nm=None) -> FlightLog:
    """Read a ``.tlog`` of mavaug's link with pymavlink (module docstring).

    Parameters
    ----------
    path : str
        The .tlog.
    torque_limit_nm : tuple of 3 float, optional
        Overrides the limit the log's PARAM_VALUE messages give (only the inertia needs it).

    Returns
    -------
    FlightLog
        The log's best stretch on a uniform grid: times (s), the torque demand normalised by the
        limit, body rates (rad/s).

    Raises
    ------
    FlightLogError
        pymavlink cannot open it, or it has no HIGHRES_IMU and ACTUATOR_CONTROL_TARGET pairs.
    """
    imu, act, setact, params = _tlog_messages(path)
    keys = sorted(set(imu) & set(act))
    if len(keys) < 2:
        raise FlightLogError(f"{path}: no ticks: a mavaug tlog needs HIGHRES_IMU and "
                             "ACTUATOR_CONTROL_TARGET with the same time_usec (found "
                             f"{len(imu)} and {len(act)})")
    t = np.array(keys, float) * 1e-6
    w = np.array([imu[k] for k in keys], float)
    ub = np.array([act[k][:3] for k in keys], float)
    notes = []
    ua, where = _tlog_u_a(keys, act, setact, ub, notes)
    u = np.clip(ub + ua, -1.0, 1.0)
    lim = None
    if torque_limit_nm is not None:
        lim = _limit(path, torque_limit_nm, "tlog")
    elif all(n in params for n in codec.TORQUE_LIMIT_PARAMS):
        lim = tuple(params[n] for n in codec.TORQUE_LIMIT_PARAMS)
    else:
        notes.append("no TRQ_LIM_R/P/Y in the log: b is identified, the inertia needs "
                     "--torque-limit-nm")
    return assemble(path, "tlog", t, u, t, w, torque_limit_nm=lim, t_ref=t, ref=ua,
                    streams={"torque": "ACTUATOR_CONTROL_TARGET controls[0..2] (u_b) + u_a "
                                       f"from {where}, saturated",
                             "rate": "HIGHRES_IMU x/y/zgyro"}, notes=notes)


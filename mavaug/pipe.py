"""Both MAVLink sessions in one process, joined by an in-memory pipe: the wire without a socket.

:func:`fly_over_pipe` runs the vehicle's :class:`sitl_plant.session.PlantSession` and the
companion's :class:`mavaug.companion.session.CompanionSession` in lockstep, passing every datagram
each one sends to the other as bytes (encoded, framed, decoded and validated, as on UDP). It is
the lockstep loop of ``sitl-plant --lockstep`` and ``mavaug connect`` with the runners' sockets,
clocks and logs taken out, so the same scenario flown over UDP in lockstep (``mavaug demo``)
gives the same per-tick rows, bit for bit (``tests/system/test_mavlink_lockstep.py`` checks it).
Against :func:`mavaug.engine.run`, which never rounds to the wire's float32, the attitude agrees
to about 1e-9 rad and u_a to about 1e-6 N m.

The pipe's clock is vehicle time (the sessions' ``now`` is t_k): lockstep needs no wall clock, so
nothing here depends on the machine's speed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mavaug import engine
from mavaug.companion.ticklog import Recorder
from mavaug.companion.vehicle_info import CONNECT_PARAMS, vehicle_from_params
from mavaug.companion.session import CompanionSession
from mavaug.config import Scenario, law_for
from mavaug.mavlink import codec
from sitl_plant.session import EVERYONE, TICK_COLUMNS, EndpointConfig, PlantSession
from sitl_plant.sim import Plant

#: the tokens the sessions see as addresses (they only hand them back as destinations)
VEHICLE_ADDR = ("pipe", 1)
COMPANION_ADDR = ("pipe", 2)


@dataclass
class PipeRun:
    """One lockstep flight over the pipe.

    Attributes
    ----------
    result : mavaug.engine.RunResult
        Built from the vehicle's per-tick rows by :func:`result_from_rows` (as ``mavaug demo``
        builds it from the SITL's CSV), with the companion's estimates.
    rows : numpy.ndarray
        The vehicle's per-tick rows, columns ``TICK_COLUMNS`` (the SITL's ``--csv``).
    datagrams : int
        Datagrams passed through the pipe, both ways.
    """

    result: engine.RunResult
    rows: np.ndarray
    datagrams: int


def fly_over_pipe(scenario: Scenario, law: str, duration_s: float | None = None) -> PipeRun:
    """Fly ``scenario`` with the registered law ``law`` through both sessions in lockstep.

    Parameters
    ----------
    scenario : Scenario
        The true vehicle and its events (as ``sitl-plant --scenario`` flies it).
    law : str
        A registered law name; its law file comes from the scenario, as ``mavaug demo`` takes it.
    duration_s : float, optional
        Vehicle seconds (default: the scenario's).

    Returns
    -------
    PipeRun
        The run's result, the vehicle's per-tick rows and the datagrams passed.
    """
    vehicle = scenario.vehicle
    plant = Plant(vehicle, scenario.config)
    duration_s = scenario.config.duration_s if duration_s is None else duration_s
    n_ticks = int(round(duration_s / plant.dt_s))
    ps = PlantSession(plant, EndpointConfig(lockstep=True, duration_s=duration_s))
    params = {name: ps.param(name) for name in CONNECT_PARAMS}
    # the law is built for the nominal vehicle, with what the vehicle reports (limits, rate)
    info, veh, _ = vehicle_from_params(VEHICLE_ADDR, params, scenario.nominal)
    cs = CompanionSession(info, law_for(law, scenario), veh, codec.Encoder(*codec.COMPANION),
                          engaged=True, report_vehicle_text=False)
    recorder = Recorder()
    counted = [0]

    def to_vehicle(outgoing, now_s) -> None:
        for o in outgoing:
            counted[0] += 1
            replies = ps.on_samples(COMPANION_ADDR, ps.decode(b"".join(o.frames)), now_s)
            for send in replies:         # what the vehicle routes to us (not the forwards)
                if send.to is EVERYONE or send.to == COMPANION_ADDR:
                    to_companion(send.frames, now_s)

    def to_companion(frames, now_s) -> None:
        counted[0] += 1
        out = cs.receive(b"".join(frames), VEHICLE_ADDR, now_s)
        if any(o.answer for o in out):
            recorder.add(cs.last_tick())
        to_vehicle(out, now_s)

    to_vehicle(cs.open(0.0), 0.0)
    rows = []
    for _ in range(n_ticks):
        now_s = plant.time_s
        for send in ps.begin_tick(now_s):
            if send.to is EVERYONE or send.to == COMPANION_ADDR:
                to_companion(send.frames, now_s)
        to_vehicle(cs.poll(now_s), now_s)
        rows.append(ps.end_tick(now_s, with_row=True).row)
    table = np.array(rows, dtype=float)
    return PipeRun(result_from_rows(scenario, law, table, recorder), table, counted[0])


def result_from_rows(scenario: Scenario, law: str, rows: np.ndarray,
                     recorder: Recorder | None) -> engine.RunResult:
    """An :class:`engine.RunResult` from the vehicle's per-tick rows (columns
    ``TICK_COLUMNS``, as the SITL's --csv writes them) and the companion's records (its
    estimates; None: none).

    Parameters
    ----------
    scenario : Scenario
        The scenario flown (its name and axis).
    law : str
        The law flown.
    rows : numpy.ndarray, shape (n, len(TICK_COLUMNS))
        The vehicle's rows.
    recorder : Recorder or None
        The companion's records.

    Returns
    -------
    engine.RunResult
        One row per tick: times (s), attitude and reference (rad), rates (rad/s), torques (N m),
        the estimates matched to their ticks.
    """
    col = {name: i for i, name in enumerate(TICK_COLUMNS)}

    def cols(*names):
        return np.column_stack([rows[:, col[c]] for c in names])

    t = rows[:, col["t_s"]]
    n = len(t)
    dt_s = float(t[1] - t[0]) if n > 1 else 0.0
    est = {}
    if recorder is not None and recorder.time_usec:
        idx = np.rint(np.asarray(recorder.time_usec) / (1e6 * dt_s)).astype(int) \
            if n > 1 else np.zeros(len(recorder.time_usec), int)
        ok = (idx >= 0) & (idx < n)
        for name, vals in recorder.estimates.items():
            arr = np.full((n, 3), np.nan)
            arr[idx[ok]] = np.asarray(vals, float)[ok]
            est[name] = arr
    axis = engine.AXIS_INDEX[scenario.config.reference.axis]
    return engine.RunResult(
        scenario=scenario.config.name, law=law, dt_s=dt_s, axis=axis, t_s=t,
        euler_rad=cols("roll_rad", "pitch_rad", "yaw_rad"),
        ref_rad=cols("ref_roll_rad", "ref_pitch_rad", "ref_yaw_rad"),
        omega_rad_s=cols("omega_roll_rad_s", "omega_pitch_rad_s", "omega_yaw_rad_s"),
        u_b_nm=cols("u_b_roll_nm", "u_b_pitch_nm", "u_b_yaw_nm"),
        u_a_nm=cols("u_a_roll_nm", "u_a_pitch_nm", "u_a_yaw_nm"),
        u_cmd_nm=cols("u_cmd_roll_nm", "u_cmd_pitch_nm", "u_cmd_yaw_nm"),
        estimates=est)

"""The companion's ear on the ESC bus: RawCommand and esc.Status in, d_hat per motor out.

:class:`EscBusMonitor` is the pure core (decoded transfers in, estimator and counters updated);
:class:`EscBusListener` is the thin shell that reads the bus. Typical use in a runtime loop::

    lis = EscBusListener("udp_multicast", EstimatorParams.from_vehicle(vehicle))
    while running:
        lis.poll(time.monotonic())           # or plant time in lockstep
        line = lis.status()                  # dict, see EscBusMonitor.status

Listening is passive: no node id, nothing sent.

What counts as what (besides wire.py's framing classes):

=============  =================================================================================
foreign        RawCommand from a node other than ``fc_node_id``; esc.Status from a node not in
               ``esc_node_ids``; unknown data types; non-DroneCAN frames (11-bit, remote, error)
malformed      bad framing / CRC / decoding (wire.py); esc.Status whose ``esc_index`` is not the
               one of its node; RawCommand with fewer than ``n_motors`` elements
other          valid traffic we do not use (NodeStatus, GetSet, ...): counted, not an error
=============  =================================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import dronecan

from mavaug.can.estimator import EstimatorParams, EstimatorSnapshot, ThrustLossEstimator
from mavaug.can.wire import CanEndpoint

RAW_COMMAND_DTID = dronecan.uavcan.equipment.esc.RawCommand.default_dtid
ESC_STATUS_DTID = dronecan.uavcan.equipment.esc.Status.default_dtid
NODE_STATUS_DTID = dronecan.uavcan.protocol.NodeStatus.default_dtid
RAW_FULL_SCALE = 8191
RPM_TO_RAD_S = 2.0 * math.pi / 60.0
FC_NODE_ID = 10
ESC_NODE_BASE = 10


@dataclass
class MonitorCounters:
    """Cumulative counters of an :class:`EscBusMonitor`."""

    commands: int = 0
    statuses: int = 0
    node_statuses: int = 0
    other: int = 0
    malformed: int = 0
    foreign: int = 0


class EscBusMonitor:
    """Pure core: decoded DroneCAN transfers -> :class:`ThrustLossEstimator` + counters.

    Parameters
    ----------
    params : EstimatorParams
    fc_node_id : int
        The node whose RawCommand is trusted.
    esc_node_ids : sequence of int or None
        Node id of the ESC of motor 1, 2, ...; default ``ESC_NODE_BASE + motor``.
    start_s : float
        Time from which silence of never-heard nodes is measured.
    """

    def __init__(self, params: EstimatorParams, fc_node_id: int = FC_NODE_ID,
                 esc_node_ids=None, start_s: float = 0.0):
        self.params = params
        n = params.n_motors
        self.fc_node_id = fc_node_id
        self.esc_node_ids = tuple(esc_node_ids) if esc_node_ids is not None else tuple(
            ESC_NODE_BASE + i + 1 for i in range(n))
        self._motor_of_node = {nid: i + 1 for i, nid in enumerate(self.esc_node_ids)}
        self.estimator = ThrustLossEstimator(params, start_s)
        self.counters = MonitorCounters()
        self.last_status: dict = {}
        self._known = set(self.esc_node_ids) | {fc_node_id}

    def on_transfer(self, t_s: float, tr) -> None:
        """One decoded transfer (``dronecan.transport.Transfer``) received at ``t_s``.

        Parameters
        ----------
        t_s : float
            When it was received, s.
        tr : dronecan.transport.Transfer
            The transfer: an ESC command from the flight controller, an esc.Status or a NodeStatus
            is used, anything else counted.
        """
        c = self.counters
        src = tr.source_node_id
        if tr.service_not_message:
            c.other += 1
            return
        dtid = tr.data_type_id
        if dtid == RAW_COMMAND_DTID:
            if src != self.fc_node_id:
                c.foreign += 1
                return
            cmd = [int(x) for x in tr.payload.cmd]
            if len(cmd) < self.params.n_motors:
                c.malformed += 1
                return
            c.commands += 1
            self.estimator.on_command(t_s, [max(x, 0) * (100.0 / RAW_FULL_SCALE) for x in cmd])
        elif dtid == ESC_STATUS_DTID:
            motor = self._motor_of_node.get(src)
            if motor is None:
                c.foreign += 1
                return
            s = tr.payload
            if s.esc_index != motor - 1:
                c.malformed += 1
                return
            c.statuses += 1
            self.estimator.on_speed(t_s, motor, s.rpm * RPM_TO_RAD_S)
            self.last_status[motor] = (t_s, s)  # decoded to a dict only when asked
        elif src in self._known:
            if dtid == NODE_STATUS_DTID:
                c.node_statuses += 1
            else:
                c.other += 1
        else:
            c.foreign += 1

    def snapshot(self, now_s: float) -> EstimatorSnapshot:
        """The estimator's snapshot at ``now_s``.

        Parameters
        ----------
        now_s : float
            The time, s.

        Returns
        -------
        EstimatorSnapshot
            d per motor (%), the faulty and silent motors, the counters.
        """
        return self.estimator.snapshot(now_s)

    def esc_telemetry(self) -> dict:
        """Last esc.Status per 1-based motor as plain values (rpm, voltage_v, current_a, ...).

        Returns
        -------
        dict
            Motor -> its last status's time (s), rpm, voltage (V), current (A), temperature (K),
            power rating (%) and error count.
        """
        out = {}
        for motor, (t_s, s) in sorted(self.last_status.items()):
            out[motor] = {"t_s": t_s, "rpm": int(s.rpm), "voltage_v": float(s.voltage),
                          "current_a": float(s.current), "temperature_k": float(s.temperature),
                          "power_rating_pct": int(s.power_rating_pct),
                          "error_count": int(s.error_count)}
        return out


class EscBusListener:
    """Reads the ESC bus and feeds an :class:`EscBusMonitor` (thin I/O shell).

    Parameters
    ----------
    iface_spec : str
        ``virtual[:CHANNEL]``, ``udp_multicast[:GROUP][@PORT]`` or ``socketcan:IFACE``.
    params : EstimatorParams
    fc_node_id, esc_node_ids :
        See :class:`EscBusMonitor`.
    start_s : float
        The clock's value now (silence of never-heard nodes counts from here).
    max_frames_per_poll : int
        Bound on the work of one :meth:`poll`.
    """

    def __init__(self, iface_spec: str, params: EstimatorParams | None = None, *,
                 fc_node_id: int = FC_NODE_ID, esc_node_ids=None, start_s: float = 0.0,
                 max_frames_per_poll: int = 20_000):
        self.params = params if params is not None else EstimatorParams()
        self.iface_spec = iface_spec
        self.monitor = EscBusMonitor(self.params, fc_node_id, esc_node_ids, start_s)
        self._ep = CanEndpoint(iface_spec, node_id=None)
        self.max_frames_per_poll = max_frames_per_poll
        self._now_s = start_s

    def poll(self, now_s: float, timeout_s: float = 0.0) -> int:
        """Read everything waiting (the first read may wait ``timeout_s``), stamped ``now_s``.

        Parameters
        ----------
        now_s : float
            The time, s.
        timeout_s : float
            How long the first read may wait, s.

        Returns
        -------
        int
            Transfers decoded.
        """
        self._now_s = now_s
        trs = self._ep.receive(self.max_frames_per_poll, timeout_s)
        on = self.monitor.on_transfer
        for tr in trs:
            on(now_s, tr)
        return len(trs)

    def snapshot(self, now_s: float | None = None) -> EstimatorSnapshot:
        """Estimator snapshot at ``now_s`` (default: the last poll's time).

        Parameters
        ----------
        now_s : float, optional
            The time, s (default: the last poll's).

        Returns
        -------
        EstimatorSnapshot
            d per motor (%), the faulty and silent motors, the counters.
        """
        return self.monitor.snapshot(self._now_s if now_s is None else now_s)

    def status(self, now_s: float | None = None) -> dict:
        """Everything for a status line, MAVLink telemetry or a log record (plain types).

        Keys: ``time_s``, ``d_hat_pct`` (list, None per motor before its first sample),
        ``faulty_motor`` (1-based or None), ``faulty_motors``, ``silent_motors``,
        ``command_silent``, ``commands``, ``statuses``, ``node_statuses``, ``other``,
        ``frames``, ``malformed``, ``foreign``, ``reasons`` (dict), ``esc`` (last Status per motor).

        Parameters
        ----------
        now_s : float, optional
            The time, s (default: the last poll's).

        Returns
        -------
        dict
            The keys above.
        """
        snap = self.snapshot(now_s)
        c = self.monitor.counters
        rc = self._ep.reader.counters
        return {
            "time_s": snap.time_s,
            "d_hat_pct": list(snap.d_hat_pct),
            "faulty_motor": snap.faulty_motor,
            "faulty_motors": list(snap.faulty_motors),
            "silent_motors": list(snap.silent_motors),
            "command_silent": snap.command_silent,
            "commands": c.commands,
            "statuses": c.statuses,
            "node_statuses": c.node_statuses,
            "other": c.other,
            "frames": rc.frames,
            "malformed": rc.malformed + c.malformed,
            "foreign": rc.foreign + c.foreign + self._ep.foreign_non_data,
            "reasons": dict(rc.reasons),
            "esc": self.monitor.esc_telemetry(),
        }

    def status_line(self, now_s: float | None = None) -> str:
        """One short line: ``can d_hat=[-12.0 0.0 0.0 0.0]% faulty=1 silent=- bad=0/0``.

        Parameters
        ----------
        now_s : float, optional
            The time, s (default: the last poll's).

        Returns
        -------
        str
            The line (d in %).
        """
        s = self.status(now_s)
        d = " ".join("  -  " if x is None else f"{x:+.1f}" for x in s["d_hat_pct"])
        silent = ",".join(map(str, s["silent_motors"])) or "-"
        return (f"can d_hat=[{d}]% faulty={s['faulty_motor'] or '-'} silent={silent} "
                f"malformed={s['malformed']} foreign={s['foreign']}")

    def close(self) -> None:
        """Close the bus."""
        self._ep.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

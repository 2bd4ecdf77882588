"""The plant's ESC bus over DroneCAN: a flight-controller node and one ESC node per motor.

The Plant (sitl_plant/sim.py) stays the source of truth; this module puts its motors on a CAN bus.
:meth:`CanEscBus.service` is called once per control tick, after ``plant.advance``:

1. the flight-controller node (``fc_node_id``) broadcasts ``uavcan.equipment.esc.RawCommand``
   with the throttle the mixer commanded for the period just flown (before delay and faults; d
   lives at the motor, Eq. 39), ``cmd = round(T / 100 * 8191)``;
2. the ESC nodes read the bus: each takes its element of the RawCommand (counted, checked against
   what was sent: a command not heard within ``LOST_AFTER_TICKS`` is *lost*) and answers
   ``uavcan.protocol.param.GetSet`` requests addressed to it;
3. each ESC broadcasts ``uavcan.equipment.esc.Status`` from its own node id: rpm of the plant's
   motor speed, a plausible voltage / current / temperature, ``power_rating_pct`` = effective
   throttle, ``error_count`` = bad frames it saw;
4. every node broadcasts ``uavcan.protocol.NodeStatus`` once per ``node_status_period_s`` of plant
   time.

The ESC parameters (``GetSet``, by name or index):

=====  ==================  ======  ============  ==========================================
index  name                type    range         meaning
=====  ==================  ======  ============  ==========================================
0      ``thr_offset_pct``  real    [-100, 100]   throttle offset d of this motor (Eq. 39), %;
                                                 a write calls ``plant.set_motor_d``
1      ``esc_index``       int     read only     0-based motor index (motor = index + 1)
=====  ==================  ======  ============  ==========================================

A write outside the range or non-finite is not applied; the response carries the value held.
Writes take effect from the next ``advance``.

The FC node and the ESC bank each own one bus connection (two python-can bus objects): a frame
from the FC really crosses the bus to the ESCs. Frames are built and parsed with ``dronecan``
(see mavaug/can/wire.py); no time.sleep, no threads: in lockstep the bus is deterministic.

| name                  | meaning                                              | unit       |
|-----------------------|------------------------------------------------------|------------|
| throttle_pct          | commanded throttle T                                 | %          |
| d_pct                 | throttle offset d                                    | %          |
| omega_rad_s           | rotor speed                                          | rad/s      |
| rpm                   | rotor speed on the wire (int18)                      | rev/min    |
| bus_voltage_v         | battery voltage at zero current                      | V          |
| current_a             | ESC input current, k_Q Omega^3 / (eta V)             | A          |
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import dronecan

from mavaug.can.wire import (PRIORITY_CONTROL, PRIORITY_LOW, PRIORITY_SERVICE, PRIORITY_TELEMETRY,
                             CanEndpoint, can_id_fields)

RAW_COMMAND = dronecan.uavcan.equipment.esc.RawCommand
ESC_STATUS = dronecan.uavcan.equipment.esc.Status
GET_SET = dronecan.uavcan.protocol.param.GetSet
NODE_STATUS = dronecan.uavcan.protocol.NodeStatus
RAW_COMMAND_DTID = RAW_COMMAND.default_dtid   # 1030
GET_SET_DTID = GET_SET.default_dtid           # 11

#: RawCommand full scale (int14): 8191 = 100 % throttle
RAW_FULL_SCALE = 8191
#: default node ids: flight controller, then ESC of motor i = ESC_NODE_BASE + i
FC_NODE_ID = 10
ESC_NODE_BASE = 10
#: a command not received by the ESCs within this many ticks counts as lost
LOST_AFTER_TICKS = 8
PARAM_D_NAME = "thr_offset_pct"
PARAM_INDEX_NAME = "esc_index"
RAD_S_TO_RPM = 60.0 / (2.0 * math.pi)


def throttle_to_raw(throttle_pct: float) -> int:
    """``round(T / 100 * 8191)`` clamped to [0, 8191] (RawCommand element).

    Parameters
    ----------
    throttle_pct : float
        Throttle T, % (non-finite: 0).

    Returns
    -------
    int
        The raw value, 0..8191.
    """
    if not math.isfinite(throttle_pct):
        return 0
    v = int(round(throttle_pct * (RAW_FULL_SCALE / 100.0)))
    return 0 if v < 0 else (RAW_FULL_SCALE if v > RAW_FULL_SCALE else v)


def raw_to_throttle(raw: int) -> float:
    """Inverse of :func:`throttle_to_raw`: RawCommand element -> throttle, % (negatives -> 0).

    Parameters
    ----------
    raw : int
        A RawCommand element.

    Returns
    -------
    float
        Throttle, %.
    """
    return max(raw, 0) * (100.0 / RAW_FULL_SCALE)


@dataclass
class EscNodeStats:
    """Counters of one ESC node."""

    node_id: int
    motor: int
    commands_received: int = 0
    status_sent: int = 0
    param_reads: int = 0
    param_writes: int = 0
    param_rejected: int = 0
    silenced: bool = False


@dataclass
class CanBusStats:
    """Cumulative counters of a :class:`CanEscBus`.

    ``commands_lost`` counts RawCommands the ESC bank did not hear within ``LOST_AFTER_TICKS``;
    ``command_mismatch`` those heard with other values than were sent. ``malformed``/``foreign``
    are the ESC bank's rejects (also reported per ESC in Status.error_count).
    """

    ticks: int = 0
    commands_sent: int = 0
    commands_received: int = 0
    commands_lost: int = 0
    command_mismatch: int = 0
    status_sent: int = 0
    frames_sent: int = 0
    #: data bytes of the frames sent (for bus-load figures)
    data_bytes_sent: int = 0
    frames_received: int = 0
    malformed: int = 0
    foreign: int = 0
    escs: list = field(default_factory=list)

    def as_dict(self) -> dict:
        """The counters as plain types (the stats file).

        Returns
        -------
        dict
            The bus's counters and, under ``escs``, each node's.
        """
        d = {k: v for k, v in self.__dict__.items() if k != "escs"}
        d["escs"] = [dict(e.__dict__) for e in self.escs]
        return d


class CanEscBus:
    """The plant's motors on a DroneCAN bus (module docstring).

    Parameters
    ----------
    plant : sitl_plant.sim.Plant
        The plant (source of truth for throttles, speeds and d).
    iface_spec : str
        ``virtual[:CHANNEL]``, ``udp_multicast[:GROUP][@PORT]`` or ``socketcan:IFACE``.
    fc_node_id : int
        Node id of the flight controller.
    esc_node_ids : sequence of int or None
        Node id of the ESC of motor 1, 2, ...; default ``ESC_NODE_BASE + motor``.
    status_every_ticks : int
        Publish esc.Status every this many ticks (1 = at the control rate).
    node_status_period_s : float
        NodeStatus period in plant time.
    bus_voltage_v : float
        Battery voltage at zero current (4S: 16.8 V).
    analog_period_s : float
        Refresh period of voltage, current and temperature in Status (rpm is every Status).
    """

    def __init__(self, plant, iface_spec: str, *, fc_node_id: int = FC_NODE_ID,
                 esc_node_ids=None, status_every_ticks: int = 1,
                 node_status_period_s: float = 1.0, bus_voltage_v: float = 16.8,
                 analog_period_s: float = 0.02):
        self.plant = plant
        self.iface_spec = iface_spec
        n = plant.n_motors
        self.n_motors = n
        self.fc_node_id = fc_node_id
        self.esc_node_ids = tuple(esc_node_ids) if esc_node_ids is not None else tuple(
            ESC_NODE_BASE + i + 1 for i in range(n))
        if len(self.esc_node_ids) != n or len(set(self.esc_node_ids + (fc_node_id,))) != n + 1:
            raise ValueError(f"need {n} distinct ESC node ids, not the FC's {fc_node_id}: "
                             f"{self.esc_node_ids}")
        if status_every_ticks < 1:
            raise ValueError(f"status_every_ticks {status_every_ticks} must be >= 1")
        self.status_every_ticks = status_every_ticks
        self.node_status_period_s = node_status_period_s
        self.bus_voltage_v = bus_voltage_v
        self._esc_of_node = {nid: i for i, nid in enumerate(self.esc_node_ids)}
        esc_ids = set(self.esc_node_ids)

        def esc_prefilter(can_id: int) -> bool:
            service, dtid, src, dst = can_id_fields(can_id)
            if service:
                return dst in esc_ids and bool(can_id & 0x8000)  # requests to an ESC
            return dtid == RAW_COMMAND_DTID and src not in esc_ids

        self._fc = CanEndpoint(iface_spec, fc_node_id, prefilter=lambda can_id: False)
        self._bank = CanEndpoint(iface_spec, self.esc_node_ids[0], prefilter=esc_prefilter)
        self.stats = CanBusStats(escs=[EscNodeStats(nid, i + 1)
                                       for i, nid in enumerate(self.esc_node_ids)])
        self._pending: dict[int, tuple[int, tuple]] = {}  # transfer id -> (tick, raw cmd)
        self._next_node_status_s = 0.0
        self._silenced = [False] * n
        self._closed = False
        self._k_drag = getattr(getattr(plant, "motor", None), "k_drag_nm_s2", 4.0e-7)
        self.analog_every_ticks = max(1, int(round(analog_period_s / plant.dt_s)))
        self._analog_countdown = 0
        self._status_errors = 0
        self._status_msgs = [ESC_STATUS(esc_index=i) for i in range(n)]

    # ------------------------------------------------------------------------------------------
    def silence(self, motor: int, silent: bool = True) -> None:
        """Stop (or resume) every transmission of the ESC of ``motor`` (1-based): a dead node.

        Parameters
        ----------
        motor : int
            The motor, 1-based.
        silent : bool
            Stop (True) or resume (False).
        """
        self._silenced[motor - 1] = silent
        self.stats.escs[motor - 1].silenced = silent

    def commanded_throttle_pct(self) -> tuple:
        """Throttle the mixer commanded for the period just flown (before delay and faults), %.

        Returns
        -------
        tuple of float
            Throttle per motor, %.
        """
        return self.plant.motor_command_pct

    def service(self) -> None:
        """One control tick on the bus, after ``plant.advance``: command, ESC reception and
        parameters, telemetry."""
        p = self.plant
        st = self.stats
        tick = p.tick
        tel = p.sense()
        # 1. flight controller: RawCommand
        raw = tuple(throttle_to_raw(t) for t in self.commanded_throttle_pct())
        tid, frames = self._fc.writer.broadcast(RAW_COMMAND(cmd=list(raw)), PRIORITY_CONTROL)
        self._fc.send_frames(frames)
        self._pending[tid] = (tick, raw)
        st.commands_sent += 1
        # the FC hears everything; it keeps nothing (prefilter drops all before reassembly)
        self._fc.receive()
        # 2. ESC bank: commands and parameter requests
        for tr in self._bank.receive():
            if tr.service_not_message:
                self._on_param_request(tr)
            else:
                self._on_raw_command(tr)
        for t_id, (t_tick, _) in list(self._pending.items()):
            if tick - t_tick >= LOST_AFTER_TICKS:
                del self._pending[t_id]
                st.commands_lost += 1
        # 3. ESC telemetry
        if tick % self.status_every_ticks == 0:
            self._publish_status(tel)
        # 4. NodeStatus
        t_s = p.time_s
        if t_s + 1e-12 >= self._next_node_status_s:
            self._next_node_status_s = t_s + self.node_status_period_s
            self._publish_node_status(t_s)
        st.ticks += 1
        rc = self._bank.reader.counters
        st.malformed, st.foreign = rc.malformed, rc.foreign + self._bank.foreign_non_data
        st.frames_sent = self._fc.frames_sent + self._bank.frames_sent
        st.data_bytes_sent = self._fc.data_bytes_sent + self._bank.data_bytes_sent
        st.frames_received = (self._fc.driver.frames_received + self._bank.driver.frames_received)

    # ------------------------------------------------------------------------------------------
    def _on_raw_command(self, tr) -> None:
        st = self.stats
        if tr.source_node_id != self.fc_node_id:
            self._bank.reader.counters.count("foreign", "raw_command_from_other_node")
            return
        got = tuple(int(x) for x in tr.payload.cmd)
        sent = self._pending.pop(tr.transfer_id, None)
        if sent is None:
            self._bank.reader.counters.count("foreign", "raw_command_not_sent")
            return
        if got != sent[1]:
            st.command_mismatch += 1
        st.commands_received += 1
        for i, e in enumerate(st.escs):
            if i < len(got) and not self._silenced[i]:
                e.commands_received += 1

    def _on_param_request(self, tr) -> None:
        if tr.data_type_id != GET_SET_DTID or not tr.request_not_response:
            self._bank.reader.counters.count("foreign", "unhandled_service")
            return
        i = self._esc_of_node.get(tr.dest_node_id)
        if i is None or self._silenced[i]:
            return
        e = self.stats.escs[i]
        req = tr.payload
        name = bytes(req.name).decode("utf-8", "replace")
        index = int(req.index)
        if name:
            index = {PARAM_D_NAME: 0, PARAM_INDEX_NAME: 1}.get(name, -1)
        resp = GET_SET.Response()
        kind = dronecan.get_active_union_field(req.value)
        if index == 0:
            if kind in ("real_value", "integer_value"):
                v = float(getattr(req.value, kind))
                if math.isfinite(v) and -100.0 <= v <= 100.0:
                    self.plant.set_motor_d(i + 1, v)
                    e.param_writes += 1
                else:
                    e.param_rejected += 1
            else:
                e.param_reads += 1
            resp.name = PARAM_D_NAME
            resp.value.real_value = float(self.plant.faults.d_pct[i])
            resp.default_value.real_value = 0.0
            resp.min_value.real_value = -100.0
            resp.max_value.real_value = 100.0
        elif index == 1:
            e.param_reads += 1
            resp.name = PARAM_INDEX_NAME
            resp.value.integer_value = i
            resp.default_value.integer_value = i
        # else: unknown parameter -> empty response (DroneCAN: empty name = no such parameter)
        frames = self._bank.writer.response(resp, tr.source_node_id, tr.transfer_id,
                                            PRIORITY_SERVICE, source_node_id=self.esc_node_ids[i])
        self._bank.send_frames(frames)

    def _publish_status(self, tel) -> None:
        omega = tel.motor_speed_rad_s
        thr = tel.motor_throttle_pct
        rc = self._bank.reader.counters
        errors = rc.malformed + rc.foreign
        analog = self._analog_countdown <= 0
        if analog:  # voltage, current, temperature: an ESC's slow ADC channels
            self._analog_countdown = self.analog_every_ticks
            powers = [self._k_drag * max(w, 0.0) ** 3 / 0.75 for w in omega]  # shaft / efficiency
            v_bus = self.bus_voltage_v - 0.02 * sum(powers) / self.bus_voltage_v  # 20 mOhm sag
        self._analog_countdown -= self.status_every_ticks
        frames = []
        for i in range(self.n_motors):
            if self._silenced[i]:
                continue
            msg = self._status_msgs[i]  # one dronecan object per ESC, updated in place
            msg.rpm = int(round(omega[i] * RAD_S_TO_RPM))
            msg.power_rating_pct = int(min(max(round(thr[i]), 0), 127))
            if errors != self._status_errors:
                msg.error_count = errors
            if analog:
                msg.voltage = v_bus
                msg.current = powers[i] / v_bus
                msg.temperature = 298.15 + 0.2 * powers[i]
            frames += self._bank.writer.broadcast(msg, PRIORITY_TELEMETRY,
                                                  source_node_id=self.esc_node_ids[i])[1]
            self.stats.escs[i].status_sent += 1
            self.stats.status_sent += 1
        self._status_errors = errors
        self._bank.send_frames(frames)

    def _publish_node_status(self, t_s: float) -> None:
        ns = NODE_STATUS(uptime_sec=int(t_s), health=0, mode=0, vendor_specific_status_code=0)
        self._fc.send_frames(self._fc.writer.broadcast(ns, PRIORITY_LOW)[1])
        frames = []
        for i, nid in enumerate(self.esc_node_ids):
            if not self._silenced[i]:
                frames += self._bank.writer.broadcast(ns, PRIORITY_LOW, source_node_id=nid)[1]
        self._bank.send_frames(frames)

    def close(self) -> None:
        """Close both bus connections (idempotent)."""
        if not self._closed:
            self._closed = True
            self._fc.close()
            self._bank.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

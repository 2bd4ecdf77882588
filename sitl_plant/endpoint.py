"""The MAVLink UDP endpoint around :class:`sitl_plant.sim.Plant`: the SITL seen as a vehicle.

Identity sysid 1, compid 1 (MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_GENERIC). Wire contract:
docs/DESIGN.md section 3; codec conventions: :mod:`mavaug.mavlink.codec`.

Published
---------
- every control tick k, in one datagram per link peer: HIGHRES_IMU (time_usec = t_k, gyro =
  measured body rate, accel), ATTITUDE and ATTITUDE_QUATERNION (time_boot_ms = t_k in ms),
  ACTUATOR_CONTROL_TARGET group 0 (time_usec = t_k, controls[0..2] = u_b / TRQ_LIM_*,
  controls[3] = collective thrust / (4 x hover thrust));
- SERVO_OUTPUT_RAW at ``servo_rate_hz`` of vehicle time: PWM = 1000 + 10 x the throttle % the
  motors see (after d and SIM_ENGINE_MUL), so a thrust-loss fault shows in it;
- HEARTBEAT and SYS_STATUS once a second of wall time. SYS_STATUS: load = loop busy share
  (permille), drop_rate_comm = lockstep misses / ticks (c%), errors_comm = frames dropped by the
  decoder, errors_count1 = lockstep misses, errors_count2 = ticks flown without a valid u_a
  while a companion was live (real time), errors_count3 = late u_a, errors_count4 = rejected
  PARAM_SETs.

Accepted
--------
- SET_ACTUATOR_CONTROL_TARGET group 0 from the companion (1, 191) only: u_a = controls[0..2] x
  TRQ_LIM_*, added to u_b and saturated by the plant.
- PARAM_SET / PARAM_REQUEST_READ / PARAM_REQUEST_LIST for the parameters below. Every PARAM_SET
  of a known name is answered with PARAM_VALUE (the value now held: unchanged if rejected); a
  rejection is also answered with a STATUSTEXT giving the reason, and logged.
- COMMAND_LONG -> COMMAND_ACK: CMD_SIM_CLEAR_FAULTS (MAV_CMD_USER_2) clears every fault;
  MAV_CMD_REQUEST_MESSAGE (HEARTBEAT, SYS_STATUS, AUTOPILOT_VERSION) and
  MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES; anything else is MAV_RESULT_UNSUPPORTED.
- Routing (like PX4's MAVLink forwarding): COMMAND_LONG / PARAM_* addressed to the companion's
  component are forwarded to it and its COMMAND_ACK / PARAM_VALUE routed back; its HEARTBEAT,
  STATUSTEXT, DEBUG_VECT and NAMED_VALUE_FLOAT are forwarded to the other peers (so a ground
  station on 14550 can plot mavaug's estimates).

Parameters
----------
=================  =======  ==============  =====================================================
name               type     range           meaning
=================  =======  ==============  =====================================================
MAVAUG_D1..D4      REAL32   [-100, 100]     throttle offset d of motor i, % (paper Eq. 39)
MAVAUG_LOAD1..4    REAL32   [0, 10]         point mass at the tip of arm i, kg
SIM_ENGINE_FAIL    INT32    [0, 15]         ArduPilot: bitmask of motors hit by SIM_ENGINE_MUL
SIM_ENGINE_MUL     REAL32   [0, 2]          ArduPilot: multiplier on those motors' throttle
TRQ_LIM_R/P/Y      REAL32   read-only       per-axis torque limit, N m: the wire normalisation
SIM_LOCKSTEP       INT32    read-only       1 = lockstep, 0 = real time
SIM_RATE_HZ        REAL32   read-only       control rate, Hz
MAVAUG_UA_TOUT     REAL32   [0.001, 1]      real time: u_a older than this (vehicle time) is
                                            dropped, s
MAVAUG_LS_TOUT     REAL32   [0.001, 10]     lockstep: bounded wait for the tick's u_a, wall s
=================  =======  ==============  =====================================================

Modes
-----
Lockstep: the plant owns time. For tick k it publishes the tick's datagram, then, if a companion
is live (it sent u_a, or a HEARTBEAT with MAV_STATE_ACTIVE; mavaug says MAV_STATE_BOOT while it
connects), waits up to ``lockstep_timeout_s`` (wall) for the SET_ACTUATOR_CONTROL_TARGET whose
time_usec echoes t_k. A miss is counted, the tick runs with u_a = 0 and the companion is marked
lost (no more waiting) until it is heard again; a late echo is dropped (counted). With no
companion the plant runs free, flying u_b alone.

Real time: tick k is published at wall time t_start + k dt and advanced at t_start + (k+1) dt
with the newest u_a whose echo is no older than ``ua_timeout_s`` (vehicle time), else 0. The
plant never waits for the companion; a companion that answers within the period gets exactly the
lockstep loop. A tick that overruns by more than ``max_lag_s`` re-bases the schedule (counted).
"""

from __future__ import annotations

import math
import signal
import sys
from collections import Counter
from dataclasses import dataclass, field

from mavaug.mavlink import codec as C
from mavaug.mavlink.codec import MSG as M
from mavaug.mavlink.link import Poller, monotonic
from mavaug.mavlink.tlog import log_status

GROUND_SYSIDS = (255, 245)  # QGroundControl / MAVProxy / mavutil use 255, MAVSDK 245

_BASE_MODE = (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
              | M.MAV_MODE_FLAG_SAFETY_ARMED)


@dataclass
class EndpointConfig:
    """How the endpoint runs (see module docstring)."""

    lockstep: bool = True
    duration_s: float | None = None          # vehicle time; None = until stopped
    ua_timeout_s: float = 0.02
    lockstep_timeout_s: float = 0.5
    wait_companion_s: float = 0.0            # before tick 0, wait this long (wall) for a companion
    heartbeat_period_s: float = 1.0
    servo_rate_hz: float = 50.0
    max_lag_s: float = 0.1
    companions: tuple = (C.COMPANION,)


@dataclass
class EndpointStats:
    """Counters of one run."""

    ticks: int = 0
    wall_s: float = 0.0
    lockstep_hits: int = 0
    lockstep_misses: int = 0
    late_u_a: int = 0
    future_u_a: int = 0
    ua_applied_ticks: int = 0
    ua_timeout_ticks: int = 0
    overruns: int = 0
    param_sets: int = 0
    param_rejected: int = 0
    commands: int = 0
    forwarded: int = 0
    busy_s: float = 0.0
    drops: Counter = field(default_factory=Counter)

    def as_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k != "drops"}
        d["drops"] = dict(self.drops)
        d["ticks_per_s"] = self.ticks / self.wall_s if self.wall_s > 0 else 0.0
        return d


@dataclass
class _Param:
    name: str
    ptype: int
    get: object
    set: object = None      # callable(value) raising ValueError with the reason; None = read-only
    lo: float = -math.inf
    hi: float = math.inf


class PlantEndpoint:
    """Run ``plant`` over MAVLink on ``links``.

    Parameters
    ----------
    plant : sitl_plant.sim.Plant
        The vehicle.
    links : list of mavaug.mavlink.link.UdpLink
        Where to publish and listen (``--out`` URLs).
    config : EndpointConfig
        Mode and timeouts.
    tlog : mavaug.mavlink.tlog.TlogWriter, optional
        Every frame sent and every valid frame received.
    csv : mavaug.mavlink.tlog.CsvWriter, optional
        One row per tick (:data:`CSV_COLUMNS`): the same signals as the in-process engine records
        (the true attitude at t_k, before the step), plus whether a u_a was applied and the
        vehicle time its echo named (-1: none).
    log : callable(str), optional
        Where messages go (default: stderr).
    signing : mavaug.mavlink.signing.Signing, optional
        Sign every frame sent; accept only frames signed with the same key (unsigned, MAVLink 1,
        wrong-key and replayed frames are dropped and counted before any logic sees them, so an
        unsigned HEARTBEAT never marks the companion live and an unsigned u_a never flies).
    """

    CSV_COLUMNS = ("tick", "t_s", "roll_rad", "pitch_rad", "yaw_rad", "ref_roll_rad",
                   "ref_pitch_rad", "ref_yaw_rad", "p_rad_s", "q_rad_s", "r_rad_s",
                   "u_b_roll_nm", "u_b_pitch_nm", "u_b_yaw_nm", "u_a_roll_nm", "u_a_pitch_nm",
                   "u_a_yaw_nm", "u_cmd_roll_nm", "u_cmd_pitch_nm", "u_cmd_yaw_nm", "u_a_valid",
                   "u_a_echo_s")

    def __init__(self, plant, links, config: EndpointConfig | None = None, tlog=None, csv=None,
                 log=None, can_bus=None, signing=None):
        self.plant = plant
        self.signing = signing
        #: optional ESC bus (sitl_plant.can_bus.CanEscBus), serviced once per tick after advance
        self.can_bus = can_bus
        self.links = list(links)
        self.cfg = config or EndpointConfig()
        self.tlog = tlog
        self.csv = csv
        self.log = log or (lambda s: print(s, file=sys.stderr, flush=True))
        self.enc = C.Encoder(*C.PLANT, signer=signing.signer if signing else None)
        ground = [(s, None) for s in GROUND_SYSIDS]
        self.dec = C.Decoder(
            C.plant_allow_list(companions=self.cfg.companions, ground=ground),
            wanted=(M.MAVLINK_MSG_ID_HEARTBEAT, M.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
                    M.MAVLINK_MSG_ID_PARAM_SET, M.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
                    M.MAVLINK_MSG_ID_PARAM_REQUEST_LIST, M.MAVLINK_MSG_ID_COMMAND_LONG,
                    M.MAVLINK_MSG_ID_COMMAND_ACK, M.MAVLINK_MSG_ID_PARAM_VALUE,
                    M.MAVLINK_MSG_ID_STATUSTEXT, M.MAVLINK_MSG_ID_DEBUG_VECT,
                    M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT),
            verifier=signing.verifier if signing else None)
        self.stats = EndpointStats(drops=self.dec.drops)
        self.poller = Poller(self.links)
        self.lim = tuple(plant.torque_limit_nm)
        self._hover_total_n = plant.thrust_total_n
        self._stop = False
        self._companion_ids = set(self.cfg.companions)
        self._companion_at = None        # (link, addr) where the companion was last heard
        self._companion_heard = -math.inf
        self._last_ua_wall = -math.inf   # wall time of the last u_a received
        self._companion_lost = True
        self._t_us = 0
        self._echo_this_tick = None      # lockstep: torque_norm answering this tick
        self._latest_echo = None         # real time: (echo_us, torque_norm)
        self._routes: dict = {}          # (sysid, compid, command) -> (link, addr) for acks
        self._param_route = None
        self._next_hb = -math.inf
        self._rt_start, self._rt_tick0 = monotonic(), 0
        self._servo_every = max(1, int(round((1.0 / plant.dt_s) / self.cfg.servo_rate_hz))) \
            if self.cfg.servo_rate_hz > 0 else 0
        self._busy_mark = 0.0
        self._window_busy = 0.0
        self._window_start = monotonic()
        self._load_permille = 0
        self._build_params()

    # ------------------------------------------------------------------------------------------
    # parameters

    def _build_params(self) -> None:
        p = self.plant
        n = p.n_motors
        params: list[_Param] = []
        for i in range(1, n + 1):
            params.append(_Param(f"MAVAUG_D{i}", M.MAV_PARAM_TYPE_REAL32,
                                 (lambda i=i: p.faults.d_pct[i - 1]),
                                 (lambda v, i=i: p.set_motor_d(i, v)), -100.0, 100.0))
        for i in range(1, n + 1):
            params.append(_Param(f"MAVAUG_LOAD{i}", M.MAV_PARAM_TYPE_REAL32,
                                 (lambda i=i: p.faults.load_kg[i - 1]),
                                 (lambda v, i=i: p.set_load(i, v)), 0.0, 10.0))
        params.append(_Param("SIM_ENGINE_FAIL", M.MAV_PARAM_TYPE_INT32,
                             lambda: float(p.faults.engine_fail_mask),
                             lambda v: p.set_engine_fail(int(v), p.faults.engine_mul),
                             0.0, float((1 << n) - 1)))
        params.append(_Param("SIM_ENGINE_MUL", M.MAV_PARAM_TYPE_REAL32,
                             lambda: p.faults.engine_mul,
                             lambda v: p.set_engine_fail(p.faults.engine_fail_mask, v), 0.0, 2.0))
        for name, k in zip(C.TORQUE_LIMIT_PARAMS, range(3)):
            params.append(_Param(name, M.MAV_PARAM_TYPE_REAL32, (lambda k=k: self.lim[k])))
        params.append(_Param("SIM_LOCKSTEP", M.MAV_PARAM_TYPE_INT32,
                             lambda: 1.0 if self.cfg.lockstep else 0.0))
        params.append(_Param("SIM_RATE_HZ", M.MAV_PARAM_TYPE_REAL32, lambda: 1.0 / p.dt_s))
        params.append(_Param("MAVAUG_UA_TOUT", M.MAV_PARAM_TYPE_REAL32,
                             lambda: self.cfg.ua_timeout_s,
                             lambda v: setattr(self.cfg, "ua_timeout_s", float(v)), 0.001, 1.0))
        params.append(_Param("MAVAUG_LS_TOUT", M.MAV_PARAM_TYPE_REAL32,
                             lambda: self.cfg.lockstep_timeout_s,
                             lambda v: setattr(self.cfg, "lockstep_timeout_s", float(v)),
                             0.001, 10.0))
        self.params = params
        self._param_index = {q.name: i for i, q in enumerate(params)}

    def param(self, name: str) -> float:
        """The current value of parameter ``name``."""
        return float(self.params[self._param_index[name]].get())

    def set_param(self, name: str, value: float) -> str | None:
        """Set ``name``; returns None when accepted, else why it was rejected (fits a STATUSTEXT)."""
        i = self._param_index.get(name)
        if i is None:
            return f"{name} rejected: unknown parameter"
        q = self.params[i]
        head = f"{name}={value:g} rejected:"
        if q.set is None:
            return f"{head} read-only"
        if not math.isfinite(value):
            return f"{head} not finite"
        if not q.lo <= value <= q.hi:
            return f"{head} allowed [{q.lo:g}, {q.hi:g}]"
        if q.ptype == M.MAV_PARAM_TYPE_INT32 and value != int(value):
            return f"{head} must be an integer"
        try:
            q.set(value)
        except ValueError as exc:
            return f"{head} {exc}"
        return None

    def _param_value_frame(self, i: int) -> bytes:
        q = self.params[i]
        return self.enc.param_value(q.name, float(q.get()), q.ptype, len(self.params), i)

    # ------------------------------------------------------------------------------------------
    # sending

    def _send_all(self, frames, now) -> None:
        data = b"".join(frames)
        for ln in self.links:
            ln.send(data, now)
        if self.tlog is not None:
            self.tlog.write_many(frames)

    def _reply(self, link, addr, frames) -> None:
        link.sendto(b"".join(frames), addr)
        if self.tlog is not None:
            self.tlog.write_many(frames)

    def _periodic(self, now) -> list:
        if now < self._next_hb:
            return []
        self._next_hb = now + self.cfg.heartbeat_period_s
        s = self.stats
        win = now - self._window_start
        if win > 0:
            self._load_permille = int(min(1000, 1000.0 * self._window_busy / win))
        self._window_busy = 0.0
        self._window_start = now
        rate = int(10000 * s.lockstep_misses / s.ticks) if s.ticks else 0
        return [self.enc.heartbeat(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_GENERIC, _BASE_MODE, 0,
                                   M.MAV_STATE_ACTIVE),
                self.enc.sys_status(self._load_permille, rate, self.dec.drop_total(),
                                    (s.lockstep_misses, s.ua_timeout_ticks, s.late_u_a,
                                     s.param_rejected))]

    def _tick_frames(self, tel) -> list:
        t_us = self._t_us
        ms = t_us // 1000
        lim = self.lim
        ub = tel.u_b_nm
        e = self.enc
        frames = [e.highres_imu(t_us, tel.omega_rad_s, tel.accel_m_s2),
                  e.attitude(ms, tel.euler_rad, tel.omega_rad_s),
                  e.attitude_quaternion(ms, tel.q_wxyz, tel.omega_rad_s),
                  e.actuator_control_target(t_us, (_clip1(ub[0] / lim[0]), _clip1(ub[1] / lim[1]),
                                                   _clip1(ub[2] / lim[2])), 0.25)]
        if self._servo_every and tel.tick % self._servo_every == 0:
            frames.append(e.servo_output_raw(t_us, [1000.0 + 10.0 * x for x in
                                                    tel.motor_throttle_pct]))
        return frames

    # ------------------------------------------------------------------------------------------
    # receiving

    def _drain(self, links=None, until_echo: bool = False) -> None:
        for ln in (self.links if links is None else links):
            while True:
                got = ln.recv(0.0)
                if got is None:
                    break
                self._handle_datagram(ln, *got)
                if until_echo and self._echo_this_tick is not None:
                    return

    def _handle_datagram(self, link, data, addr) -> None:
        items = self.dec.decode(data, with_frames=True)
        if not items:
            return
        now = monotonic()
        if link.note_peer(addr, now):  # a new peer on a bound port: introduce ourselves at once
            self._reply(link, addr, [self.enc.heartbeat(
                M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_GENERIC, _BASE_MODE, 0, M.MAV_STATE_ACTIVE)])
        if self.tlog is not None:
            self.tlog.write_many([f for _, f in items])
        forward = []
        for ev, frame in items:
            src = (ev.sysid, ev.compid)
            is_comp = src in self._companion_ids
            tp = type(ev)
            if is_comp:
                self._companion_at = (link, addr)
                # lockstep waits only for a companion that answers ticks: one that sends u_a,
                # or says MAV_STATE_ACTIVE in its heartbeat (MAV_STATE_BOOT while connecting)
                if tp is C.SetActuatorTarget or (tp is C.Heartbeat
                                                 and ev.system_status == M.MAV_STATE_ACTIVE):
                    self._companion_heard = now
                    self._companion_lost = False
            if tp is C.SetActuatorTarget:
                self._on_u_a(ev)
            elif tp is C.Heartbeat:
                if is_comp:
                    forward.append(frame)
            elif tp is C.ParamSet or tp is C.ParamRequestRead or tp is C.ParamRequestList:
                self._on_param(link, addr, ev, frame)
            elif tp is C.CommandLong:
                self._on_command(link, addr, ev, frame)
            elif tp is C.CommandAck or tp is C.ParamValue:
                if is_comp:
                    self._route_back(ev, frame)
            elif is_comp:  # STATUSTEXT, DEBUG_VECT, NAMED_VALUE_FLOAT from the companion
                forward.append(frame)
        if forward:
            self._forward(b"".join(forward), link, addr)

    def _forward(self, data, from_link, from_addr) -> None:
        for ln in self.links:
            for a in ln.peers():
                if ln is from_link and a == from_addr:
                    continue
                ln.sendto(data, a)
                self.stats.forwarded += 1

    def _on_u_a(self, ev) -> None:
        if ev.target_system not in (0, C.PLANT[0]) or ev.target_component not in (0, C.PLANT[1]):
            self.stats.drops["not_for_us"] += 1
            return
        self._last_ua_wall = monotonic()
        t = self._t_us
        e = ev.time_usec
        if e > t:
            self.stats.future_u_a += 1
            return
        if self.cfg.lockstep:
            if e == t:
                self._echo_this_tick = ev.torque_norm
            else:
                self.stats.late_u_a += 1
        else:
            le = self._latest_echo
            if le is None or e >= le[0]:
                self._latest_echo = (e, ev.torque_norm)
            else:
                self.stats.late_u_a += 1

    def _for_companion(self, ts, tc) -> bool:
        return (ts, tc) in self._companion_ids

    def _on_param(self, link, addr, ev, frame) -> None:
        ts, tc = ev.target_system, ev.target_component
        if self._for_companion(ts, tc):
            if self._companion_at is not None:
                self._param_route = (link, addr)
                cl, ca = self._companion_at
                cl.sendto(frame, ca)
                self.stats.forwarded += 1
            return
        if ts not in (0, C.PLANT[0]) or tc not in (0, C.PLANT[1]):
            return
        tp = type(ev)
        if tp is C.ParamRequestList:
            for i in range(len(self.params)):
                self._reply(link, addr, [self._param_value_frame(i)])
            return
        if tp is C.ParamRequestRead:
            i = ev.param_index if ev.param_index >= 0 else self._param_index.get(ev.param_id)
            if i is None or not 0 <= i < len(self.params):
                self._reply(link, addr, [self.enc.statustext(
                    M.MAV_SEVERITY_WARNING, f"PARAM_REQUEST_READ {ev.param_id}: unknown")])
                return
            self._reply(link, addr, [self._param_value_frame(i)])
            return
        # PARAM_SET
        self.stats.param_sets += 1
        reason = self.set_param(ev.param_id, ev.value)
        frames = []
        i = self._param_index.get(ev.param_id)
        if reason is not None:
            self.stats.param_rejected += 1
            self.log(f"sitl-plant: t={self.plant.time_s:.3f} s PARAM_SET {reason}")
            frames.append(self.enc.statustext(M.MAV_SEVERITY_ERROR, reason[:50]))
        else:
            self.log(f"sitl-plant: t={self.plant.time_s:.3f} s PARAM_SET {ev.param_id} = "
                     f"{ev.value:g}")
        if i is not None:
            frames.append(self._param_value_frame(i))
        self._reply(link, addr, frames)

    def _on_command(self, link, addr, ev, frame) -> None:
        ts, tc = ev.target_system, ev.target_component
        if self._for_companion(ts, tc) or (ev.command == C.CMD_MAVAUG_ENGAGE and tc == 0):
            self._routes[(ev.sysid, ev.compid, ev.command)] = (link, addr)
            if self._companion_at is not None:
                cl, ca = self._companion_at
                cl.sendto(frame, ca)
                self.stats.forwarded += 1
            else:
                self._reply(link, addr, [self.enc.command_ack(
                    ev.command, M.MAV_RESULT_TEMPORARILY_REJECTED, (ev.sysid, ev.compid))])
                self._reply(link, addr, [self.enc.statustext(
                    M.MAV_SEVERITY_WARNING, "no companion connected")])
            return
        if ts not in (0, C.PLANT[0]) or tc not in (0, C.PLANT[1]):
            return
        self.stats.commands += 1
        to = (ev.sysid, ev.compid)
        frames = []
        cmd = ev.command
        result = M.MAV_RESULT_UNSUPPORTED
        if cmd == C.CMD_SIM_CLEAR_FAULTS:
            self.plant.clear_faults()
            self.log(f"sitl-plant: t={self.plant.time_s:.3f} s faults cleared")
            result = M.MAV_RESULT_ACCEPTED
        elif cmd in (M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            want = (M.MAVLINK_MSG_ID_AUTOPILOT_VERSION
                    if cmd == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES else ev.params[0])
            msg = self._requested(want)
            if msg is None:
                result = M.MAV_RESULT_DENIED
            else:
                result = M.MAV_RESULT_ACCEPTED
                frames.append(msg)
        frames.insert(0, self.enc.command_ack(cmd, result, to))
        self._reply(link, addr, frames)

    def _requested(self, msgid):
        if msgid != msgid:  # NaN
            return None
        msgid = int(msgid)
        if msgid == M.MAVLINK_MSG_ID_HEARTBEAT:
            return self.enc.heartbeat(M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_GENERIC, _BASE_MODE)
        if msgid == M.MAVLINK_MSG_ID_SYS_STATUS:
            return self.enc.sys_status(self._load_permille)
        if msgid == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            caps = (M.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                    | M.MAV_PROTOCOL_CAPABILITY_SET_ACTUATOR_TARGET)
            return self.enc.pack(M.MAVLink_autopilot_version_message(
                caps, 1, 0, 0, 0, b"\x00" * 8, b"\x00" * 8, b"\x00" * 8, 0, 0, 1))
        return None

    def _route_back(self, ev, frame) -> None:
        if type(ev) is C.CommandAck:
            route = self._routes.pop((ev.target_system, ev.target_component, ev.command), None)
        else:  # PARAM_VALUE carries no target: answer the last asker
            route = self._param_route
        if route is not None:
            route[0].sendto(frame, route[1])
            self.stats.forwarded += 1

    # ------------------------------------------------------------------------------------------
    # the loop

    def stop(self, *_args) -> None:
        """Ask the loop to finish after the current tick (safe from a signal handler)."""
        self._stop = True

    def install_signal_handlers(self) -> None:
        signal.signal(signal.SIGINT, self.stop)
        signal.signal(signal.SIGTERM, self.stop)

    def _companion_live(self) -> bool:
        return self._companion_at is not None and not self._companion_lost

    def wait_for_companion(self, timeout_s: float) -> bool:
        """Before tick 0: publish heartbeats and serve requests until a companion heartbeat."""
        end = monotonic() + timeout_s
        while not self._stop:
            now = monotonic()
            if self._companion_live():
                return True
            if now >= end:
                return False
            hb = self._periodic(now)
            if hb:
                self._send_all(hb, now)
            ready = self.poller.wait(min(end - now, max(0.0, self._next_hb - now), 0.05))
            if ready:
                self._drain(ready)
            for w in (self.tlog, self.csv):  # idle: what the logs hold goes out within flush_s
                if w is not None:
                    w.poll()
        return False

    def run(self) -> EndpointStats:
        """Run until ``duration_s`` of vehicle time, or :meth:`stop`."""
        cfg, plant, st = self.cfg, self.plant, self.stats
        if cfg.wait_companion_s > 0:
            if not self.wait_for_companion(cfg.wait_companion_s):
                self.log(f"sitl-plant: no companion within {cfg.wait_companion_s:g} s; "
                         "flying the baseline alone")
        n_end = None if cfg.duration_s is None else int(round(cfg.duration_s / plant.dt_s))
        t0 = monotonic()
        self._rt_start, self._rt_tick0 = t0, plant.tick
        try:
            while not self._stop and (n_end is None or plant.tick < n_end):
                self._one_tick()
        finally:
            st.wall_s = monotonic() - t0
            for w in (self.tlog, self.csv):
                if w is not None:
                    w.flush()
        return st

    def _one_tick(self) -> None:
        cfg, plant, st = self.cfg, self.plant, self.stats
        now = monotonic()
        busy0 = now
        tel = plant.sense()
        self._t_us = t_us = int(round(tel.time_s * 1.0e6))
        self._echo_this_tick = None
        frames = self._periodic(now) + self._tick_frames(tel)
        self._send_all(frames, now)
        u_norm = None
        echo_us = -1
        if cfg.lockstep:
            if not self._companion_live():
                self._drain()        # a companion coming back; while live, the wait drains
            if self._companion_live():
                deadline = now + cfg.lockstep_timeout_s
                busy = monotonic() - busy0
                while self._echo_this_tick is None:
                    left = deadline - monotonic()
                    if left <= 0.0:
                        break
                    ready = self.poller.wait(left)
                    if ready:
                        self._drain(ready, until_echo=True)
                busy0 = monotonic()
                self._window_busy += busy
                if self._echo_this_tick is not None:
                    st.lockstep_hits += 1
                    u_norm = self._echo_this_tick
                    echo_us = t_us
                else:
                    st.lockstep_misses += 1
                    self._companion_lost = True
                    self.log(f"sitl-plant: t={tel.time_s:.3f} s lockstep miss: no u_a for this "
                             f"tick within {cfg.lockstep_timeout_s:g} s; flying u_b alone")
        else:
            k = tel.tick - self._rt_tick0
            deadline = self._rt_start + (k + 1) * plant.dt_s
            self._window_busy += monotonic() - busy0
            while True:
                self._drain()
                left = deadline - monotonic()
                if left <= 0.0:
                    break
                self.poller.wait(left)
            busy0 = monotonic()
            late = busy0 - deadline
            if late > cfg.max_lag_s:
                st.overruns += 1
                self._rt_tick0 = tel.tick + 1
                self._rt_start = busy0
            le = self._latest_echo
            if le is not None and t_us - le[0] <= cfg.ua_timeout_s * 1.0e6:
                u_norm = le[1]
                echo_us = le[0]
            elif monotonic() - self._last_ua_wall < 0.2:  # the companion was answering
                st.ua_timeout_ticks += 1
        lim = self.lim
        if u_norm is not None:
            u_a = (u_norm[0] * lim[0], u_norm[1] * lim[1], u_norm[2] * lim[2])
            st.ua_applied_ticks += 1
        else:
            u_a = (0.0, 0.0, 0.0)
        tr = plant.truth if self.csv is not None else None  # the state at t_k, as the engine logs
        info = plant.advance(u_a)
        if self.can_bus is not None:
            self.can_bus.service()
        st.ticks += 1
        if tr is not None:
            self.csv.row((tel.tick, tel.time_s, *tr.euler_rad, *tel.ref_euler_rad,
                          *tel.omega_rad_s, *tel.u_b_nm, *u_a, *info.u_cmd_nm,
                          1 if u_norm is not None else 0, echo_us * 1e-6 if echo_us >= 0 else -1.0))
        self._window_busy += monotonic() - busy0

    def summary(self) -> str:
        s = self.stats
        rate = s.ticks / s.wall_s if s.wall_s > 0 else 0.0
        drops = ", ".join(f"{k} {v}" for k, v in sorted(s.drops.items()) if v) or "none"
        mode = "lockstep" if self.cfg.lockstep else "realtime"
        return (f"sitl-plant: {mode}: {s.ticks} ticks ({self.plant.time_s:.3f} s vehicle time) in "
                f"{s.wall_s:.3f} s wall ({rate:.0f} ticks/s); u_a applied on {s.ua_applied_ticks}"
                f" ticks; lockstep misses {s.lockstep_misses}; u_a timeouts {s.ua_timeout_ticks}; "
                f"late u_a {s.late_u_a}; overruns {s.overruns}; PARAM_SET {s.param_sets} "
                f"(rejected {s.param_rejected}); drops: {drops}"
                + (f"; {lst}" if (lst := log_status(self.tlog, self.csv)) else ""))


def _clip1(x: float) -> float:
    return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)

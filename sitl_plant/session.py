"""The vehicle's MAVLink session: the plant's side of the wire, with no socket and no clock.

:class:`PlantSession` takes decoded samples, the peer they came from and the time, and returns
what to send where (:class:`Send`). The runner, :class:`sitl_plant.endpoint.PlantEndpoint`, owns
the sockets, the logs and the two clocks (lockstep and real time) around this one session. Here
too are the plain data both use: :class:`EndpointConfig` (how the vehicle runs),
:class:`EndpointStats` (a run's counters), :class:`TickResult` and its row's
:data:`TICK_COLUMNS` (``sitl-plant --csv``).
Identity sysid 1, compid 1 (MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_GENERIC). Wire contract:
docs/DESIGN.md section 3; codec conventions: :mod:`mavaug.mavlink.codec`; the parameters:
:mod:`mavaug.mavlink.codec.params` (docs/MAVLINK.md lists the same table).

Published
---------
- every control tick k (:meth:`PlantSession.begin_tick`), one datagram to the companion (the
  other peers, all of them until a companion is heard, get these at ``gcs_stream_hz``):
  HIGHRES_IMU (time_usec = t_k, gyro = measured body rate, accel), ATTITUDE and
  ATTITUDE_QUATERNION (time_boot_ms = t_k in ms), ACTUATOR_CONTROL_TARGET group 0 (time_usec =
  t_k, controls[0..2] = u_b / TRQ_LIM_*, controls[3] = 0.25, a fixed collective; controls[4..6]
  = the augmentation applied over the previous tick, sat(u_b + u_a) - u_b over TRQ_LIM_*, and
  controls[7] = 2 if the companion's u_a flew then (shaped by the guard), 3 if it did not);
- SERVO_OUTPUT_RAW at ``servo_rate_hz`` of vehicle time: PWM = 1000 + 10 x the throttle % the
  motors see (after d and SIM_ENGINE_MUL), so a thrust-loss fault shows in it; with it
  ATTITUDE_TARGET, the baseline's attitude reference (q only; rates and thrust ignored), which
  the companion's status line shows the attitude error against;
- HEARTBEAT and SYS_STATUS once per ``heartbeat_period_s`` of the time given. SYS_STATUS: load =
  loop busy share (permille, from :meth:`PlantSession.add_busy`), drop_rate_comm = lockstep
  misses / ticks (c%), errors_comm = frames dropped by the decoder, errors_count1 = lockstep
  misses, errors_count2 = ticks flown without a valid u_a while a companion was answering (real
  time), errors_count3 = late u_a, errors_count4 = rejected PARAM_SETs.

Accepted
--------
- SET_ACTUATOR_CONTROL_TARGET group 0 from the companion (1, 191) only: u_a = controls[0..2] x
  TRQ_LIM_*, added to u_b and saturated by the plant. Lockstep: only the echo of the current
  tick counts, an older one is late (dropped, counted). Real time: the newest echo no older than
  ``ua_timeout_s`` of vehicle time flies; an older one is late. A tick with no valid u_a flies
  u_b plus what :class:`~sitl_plant.ua_guard.AppliedTorqueGuard` leaves of the last u_a: every
  transition (fallback, resume, companion death) moves the applied u_a by at most
  ``ua_slew_frac_per_s`` of the torque limit per second, 1 % a tick at 500 Hz; while tracking,
  each tick's change is bounded too, at ``ua_track_frac_per_s`` (5 % a tick at 500 Hz, above
  the laws' own largest change: docs/MAVLINK.md), so a spoofed or glitched u_a moves the motors
  no faster than that.
- One companion at a time: u_a is taken from the peer of the first valid u_a (the holder) until
  it has sent none for ``ua_timeout_s`` of vehicle time. Frames of the companion's identity from
  any other peer are dropped and counted (``other_companions``, per peer; drops
  ``other_companion``); at most every 0.25 s that peer gets the STATUSTEXT ``companion held by
  HOST:PORT`` (:data:`HELD_BY`), and every 5 s the other peers ``other companion at HOST:PORT
  refused``.
- PARAM_SET / PARAM_REQUEST_READ / PARAM_REQUEST_LIST. Every PARAM_SET of a known name is
  answered with PARAM_VALUE (the value now held: unchanged if rejected); a rejection also with a
  STATUSTEXT giving the reason, and logged.
- COMMAND_LONG and COMMAND_INT -> COMMAND_ACK: CMD_SIM_CLEAR_FAULTS (MAV_CMD_USER_2) clears
  every fault; the requests and intervals of :func:`sitl_plant.gcs.answer_command`; anything
  else is MAV_RESULT_UNSUPPORTED.
- What ground stations ask on connect (:mod:`sitl_plant.gcs`): MISSION_REQUEST_LIST ->
  MISSION_COUNT 0 (mission_type echoed), MISSION_COUNT -> MISSION_ACK UNSUPPORTED,
  MISSION_CLEAR_ALL -> MISSION_ACK ACCEPTED, FILE_TRANSFER_PROTOCOL -> a NAK
  (ERR_UnknownCommand: no MAVFTP), TIMESYNC (tc1 = 0) -> TIMESYNC, PING (target 0) -> PING.
  HEARTBEAT and SYS_STATUS describe the vehicle as :mod:`sitl_plant.gcs` says (a simulation:
  MAV_MODE_FLAG_HIL_ENABLED; no custom mode; no fence). Other messages are not answered
  (docs/MAVLINK.md, "What the vehicle answers").
- Routing (like PX4's MAVLink forwarding): COMMAND_LONG / PARAM_* addressed to the companion's
  component go to it and its COMMAND_ACK / PARAM_VALUE back to the asker; its HEARTBEAT,
  STATUSTEXT, DEBUG_VECT and NAMED_VALUE_FLOAT go to the other peers (so a ground station on
  14550 can plot mavaug's estimates).

The companion is live (lockstep waits for it) once it sent u_a or a HEARTBEAT with
MAV_STATE_ACTIVE (mavaug says MAV_STATE_BOOT while it connects), until a lockstep miss.

The normal end of a run (``--duration`` of vehicle time flown) is said to every peer
(:meth:`PlantSession.ended`): the STATUSTEXT :data:`SCENARIO_ENDED` and a HEARTBEAT with
MAV_STATE_POWEROFF, disarmed; mavaug's companion then ends its run with status 0 (a vehicle that
goes silent without them is gone: status 3).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from typing import NamedTuple

from mavaug.columns import VEHICLE_COLUMNS
from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.codec import messages
from sitl_plant import gcs
from sitl_plant.dynamics import euler_to_quat
from sitl_plant.vehicle_params import ParamStore
from sitl_plant.ua_guard import AppliedTorqueGuard

__all__ = ["EVERYONE", "HELD_BY", "SCENARIO_ENDED", "TICK_COLUMNS", "EndpointConfig",
           "EndpointStats", "Others", "PlantSession", "Send", "TickResult", "peer_text"]

_COLLECTIVE_NORM = 0.25        # ACTUATOR_CONTROL_TARGET controls[3]: fixed, mavaug ignores it
#: the STATUSTEXT that tells a second companion who holds the vehicle (mavaug's companion
#: prints ``another companion (ADDRESS) holds the vehicle`` and does not engage)
HELD_BY = "companion held by "
#: the STATUSTEXT of the normal end of a run (mavaug/companion/session.py knows it)
SCENARIO_ENDED = "sitl-plant: scenario ended"
#: what the companion publishes and the vehicle passes on to the other peers
_FORWARDED = (codec.StatusText, codec.DebugVect, codec.NamedValueFloat)
_TELL_EVERY_S, _TELL_OTHERS_EVERY_S = 0.25, 5.0   # another companion: how often it is told
_COMPANION_TYPES = (mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_TYPE_GCS)
_ANSWERING_S = 0.2             # real time: a companion heard within this (wall) is answering


@dataclass
class EndpointConfig:
    """How the vehicle runs: the session's mode, timeouts and rates, and its runner's
    (:mod:`sitl_plant.endpoint`) waits."""

    lockstep: bool = True
    duration_s: float | None = None          # vehicle time; None = until stopped
    ua_timeout_s: float = 0.02
    lockstep_timeout_s: float = 0.5
    #: lockstep: after publishing a tick, poll the UDP sockets without sleeping for up to this
    #: (wall) before waiting in select; the echo usually comes well within it, so no wake-up is
    #: paid for. Only with a CPU to spare (mavaug.mavlink.links.spin.Spinner); 0: never
    lockstep_spin_s: float = 0.0005
    wait_companion_s: float = 0.0            # before tick 0, wait this long (wall) for a companion
    heartbeat_period_s: float = 1.0
    servo_rate_hz: float = 50.0
    #: the peers other than the companion (ground stations; all peers until a companion is
    #: heard) get the per-tick streams at this rate of vehicle time, Hz, like PX4's "normal"
    #: links beside its "onboard" one; the companion gets every tick. 0: all get every tick
    gcs_stream_hz: float = 50.0
    max_lag_s: float = 0.1
    companions: tuple = (codec.COMPANION,)
    #: every transition of the applied u_a (fallback, resume, companion death) moves at most
    #: this fraction of the torque limit per second (sitl_plant.ua_guard): 1 % a tick at 500 Hz
    ua_slew_frac_per_s: float = 5.0
    #: while tracking, the applied u_a moves at most this fraction of the torque limit per
    #: second (or ``ua_slew_frac_per_s`` if larger): 5 % a tick at 500 Hz, above the laws' own
    #: largest per-tick change (0.93 % over the vehicle family and its faults, 3.9 % at the
    #: paper-load's 0.5 kg step: docs/MAVLINK.md), so it bounds a spoofed or glitched u_a and
    #: not a law
    ua_track_frac_per_s: float = 25.0


@dataclass
class EndpointStats:
    """Counters of one run (the session's, and its runner's: ``wall_s``, ``drain_cut``,
    ``turned_away``, ``sources_blocked``, ``overruns``, ``forwarded``, ``links``)."""

    ticks: int = 0
    wall_s: float = 0.0
    lockstep_hits: int = 0
    lockstep_misses: int = 0
    late_u_a: int = 0
    future_u_a: int = 0
    ua_applied_ticks: int = 0
    ua_timeout_ticks: int = 0
    ua_limited_ticks: int = 0        # ticks on which a transition's rate limit held u_a back
    ua_track_limited_ticks: int = 0  # ticks on which the tracking bound held u_a back
    #: frames of the companion's identity from a peer other than the one holding the vehicle,
    #: per peer ("host:port")
    other_companions: dict = field(default_factory=dict)
    drain_cut: int = 0               # drains that left datagrams waiting (their budget spent)
    turned_away: int = 0             # datagrams dropped unread: their source sent only garbage
    sources_blocked: int = 0         # times a source was blocked (mavaug.mavlink.codec.gate)
    overruns: int = 0
    param_sets: int = 0
    param_rejected: int = 0
    commands: int = 0
    forwarded: int = 0
    busy_s: float = 0.0
    drops: Counter = field(default_factory=Counter)
    #: per stream link (its URL): bytes, and a TCP server's slot refusals (pending_evicted,
    #: idle_closed, refused_full)
    links: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """The counters as plain types (``--stats-json``).

        Returns
        -------
        dict
            Every counter, ``drops`` and ``other_companions`` as dicts, and ``ticks_per_s``.
        """
        d = {k: v for k, v in self.__dict__.items() if k not in ("drops", "other_companions")}
        d["other_companions"] = dict(self.other_companions)
        d["drops"] = dict(self.drops)
        d["ticks_per_s"] = self.ticks / self.wall_s if self.wall_s > 0 else 0.0
        return d


class Others(NamedTuple):
    """Destination: every peer but ``peer`` (what the companion publishes, passed on)."""

    peer: object


class _Everyone:
    __slots__ = ()

    def __repr__(self) -> str:
        return "EVERYONE"


#: Destination: every peer of every link (the tick's datagram, heartbeats)
EVERYONE = _Everyone()


class Send(NamedTuple):
    """``frames``, joined into one datagram, to ``to``: a peer, :data:`EVERYONE` or
    :class:`Others`. ``relayed``: frames received from another peer and passed on (counted in
    ``forwarded``, not logged again)."""

    to: object
    frames: tuple
    relayed: bool = False


#: one row per tick: the signals the in-process engine records (the true attitude at t_k, before
#: the step), whether a u_a was applied, and the vehicle time its echo named (-1: none); names
#: and units in docs/LOGS.md (the scheme of :mod:`mavaug.columns`)
TICK_COLUMNS = VEHICLE_COLUMNS


class TickResult(NamedTuple):
    """What :meth:`PlantSession.end_tick` flew: u_a (N m), and the echo it answered (-1: none);
    ``row`` (:data:`TICK_COLUMNS`) when asked for. (A named tuple: one is made per tick.)"""

    tick: int
    t_s: float
    u_a_nm: tuple
    echo_us: int
    row: tuple | None = None

    @property
    def u_a_applied(self) -> bool:
        return self.echo_us >= 0


def peer_text(peer) -> str:
    """A peer ``(link, address)`` as text: ``host:port`` for an IP address (at most 40
    characters, so it fits a STATUSTEXT with :data:`HELD_BY`).

    Parameters
    ----------
    peer : tuple or None
        ``(link, address)``, an address, or None.

    Returns
    -------
    str
        The text (``none`` for None).
    """
    if peer is None:
        return "none"
    addr = peer[1] if isinstance(peer, tuple) and len(peer) == 2 else peer
    if isinstance(addr, tuple) and len(addr) >= 2:
        return f"{addr[0]}:{addr[1]}"[:40]
    return str(addr)[:40]


class PlantSession:
    """The plant's MAVLink session (module docstring): samples and time in, frames out.

    Parameters
    ----------
    plant : sitl_plant.sim.Plant
        The vehicle.
    config : EndpointConfig
        Mode and timeouts (MAVAUG_UA_TOUT and MAVAUG_LS_TOUT write into it).
    signing : mavaug.mavlink.codec.signing.Signing, optional
        Sign every frame; accept only frames signed with the same key.
    log : callable(str), optional
        Where event lines go (PARAM_SET, faults cleared, lockstep miss).
    """

    def __init__(self, plant, config: EndpointConfig | None = None, signing=None, log=None):
        self.plant = plant
        self.cfg = config or EndpointConfig()
        self.log = log or (lambda s: None)
        self.enc = codec.Encoder(*codec.PLANT, signer=signing.signer if signing else None)
        ground = list(codec.GROUND)
        self.dec = codec.Decoder(
            codec.plant_allow_list(companions=self.cfg.companions, ground=ground),
            wanted=(mavlink2.MAVLINK_MSG_ID_HEARTBEAT,
                    mavlink2.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET,
                    mavlink2.MAVLINK_MSG_ID_PARAM_SET, mavlink2.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
                    mavlink2.MAVLINK_MSG_ID_PARAM_REQUEST_LIST,
                    mavlink2.MAVLINK_MSG_ID_COMMAND_LONG,
                    mavlink2.MAVLINK_MSG_ID_COMMAND_ACK, mavlink2.MAVLINK_MSG_ID_PARAM_VALUE,
                    mavlink2.MAVLINK_MSG_ID_STATUSTEXT, mavlink2.MAVLINK_MSG_ID_DEBUG_VECT,
                    mavlink2.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT, *gcs.GROUND_REQUEST_IDS),
            verifier=signing.verifier if signing else None)
        self.stats = EndpointStats(drops=self.dec.drops)
        self.lim = tuple(plant.torque_limit_nm)
        self.params = ParamStore(plant, self.cfg, self.lim)
        #: the last word on u_a: fallback, resume and death are ramps, never steps
        self.guard = AppliedTorqueGuard(self.lim, plant.dt_s, self.cfg.ua_slew_frac_per_s,
                                        self.cfg.ua_track_frac_per_s)
        self._companion_ids = set(self.cfg.companions)
        self._companion_at = None        # the peer where the companion was last heard
        self._last_ua_at = -math.inf     # time of the last u_a received
        self._companion_lost = True
        #: the one companion u_a is taken from: the peer of the first valid u_a, until it has
        #: sent none for ``ua_timeout_s`` of vehicle time (then the next one heard takes it)
        self._holder = None
        self._holder_ua_us = 0           # vehicle time of the holder's last u_a, us
        self._others_told: dict = {}     # another companion's peer -> when it was last told, s
        self._tel = None
        self._t_us = 0
        self._echo_this_tick = None      # lockstep: (torque_norm, transition) answering this tick
        self._latest_echo = None         # real time: (echo_us, (torque_norm, transition))
        #: the report on the last tick flown (ACTUATOR_CONTROL_TARGET controls[4..7]): whether
        #: the companion's u_a flew, and the augmentation applied, sat(u_b + u_a) - u_b, normalised
        self._applied_report = (codec.APPLIED_DROPPED, (0.0, 0.0, 0.0))
        self._routes: dict = {}          # (sysid, compid, command) -> peer, for acks
        self._param_route = None
        self.next_heartbeat_s = -math.inf
        self._servo_every = max(1, int(round((1.0 / plant.dt_s) / self.cfg.servo_rate_hz))) \
            if self.cfg.servo_rate_hz > 0 else 0
        self.streams = gcs.Streams(plant.dt_s, self._servo_every, self.cfg.heartbeat_period_s)
        #: ticks between the per-tick streams a ground station gets once a companion is heard
        self._gcs_every = (max(1, int(round((1.0 / plant.dt_s) / self.cfg.gcs_stream_hz)))
                           if self.cfg.gcs_stream_hz > 0 else 1)
        self.streams_gcs = gcs.Streams(plant.dt_s, self._servo_every, self.cfg.heartbeat_period_s,
                                       self._gcs_every)
        self._window_busy = 0.0
        self._window_start = None
        self._load_permille = 0

    # ------------------------------------------------------------------------------------------
    # state

    def companion_live(self) -> bool:
        """Lockstep waits for the companion: it was heard answering and has not missed since.

        Returns
        -------
        bool
            Live.
        """
        return self._companion_at is not None and not self._companion_lost

    @property
    def echo_ready(self) -> bool:
        """Lockstep: the u_a echoing the current tick has arrived."""
        return self._echo_this_tick is not None

    @property
    def t_us(self) -> int:
        """Vehicle time of the current tick, us."""
        return self._t_us

    def add_busy(self, seconds: float) -> None:
        """Time the loop spent working (not waiting), for SYS_STATUS load.

        Parameters
        ----------
        seconds : float
            Wall time, s.
        """
        self._window_busy += seconds

    def param(self, name: str) -> float:
        """The current value of parameter ``name``.

        Parameters
        ----------
        name : str
            A parameter of the vehicle.

        Returns
        -------
        float
            Its value, in its unit.

        Raises
        ------
        KeyError
            An unknown name.
        """
        return self.params.value(name)

    def set_param(self, name: str, value: float) -> str | None:
        """Set ``name``; None when accepted, else why it was rejected (fits a STATUSTEXT).

        Parameters
        ----------
        name : str
            A parameter of the vehicle.
        value : float
            The new value, in its unit.

        Returns
        -------
        str or None
            None, or the reason.
        """
        return self.params.set(name, value)

    # ------------------------------------------------------------------------------------------
    # what goes out on its own

    def hello(self) -> bytes:
        """The HEARTBEAT that introduces the vehicle to a new peer at once.

        Returns
        -------
        bytes
            The frame.
        """
        return gcs.heartbeat(self.enc)

    def ended(self) -> list[bytes]:
        """What tells every peer that the run has ended normally: the STATUSTEXT
        :data:`SCENARIO_ENDED` (MAV_SEVERITY_NOTICE) and a HEARTBEAT with MAV_STATE_POWEROFF,
        disarmed.

        Returns
        -------
        list of bytes
            The two frames, in order.
        """
        armed = codec.mav_const("MAV_MODE_FLAG_SAFETY_ARMED", 128)
        return [self.enc.statustext(codec.mav_const("MAV_SEVERITY_NOTICE", 5), SCENARIO_ENDED),
                self.enc.pack(mavlink2.MAVLink_heartbeat_message(
                    gcs.MAV_TYPE, gcs.MAV_AUTOPILOT, gcs.BASE_MODE & ~armed, 0,
                    codec.mav_const("MAV_STATE_POWEROFF", 7), 3))]

    def periodic(self, now: float) -> list:
        """HEARTBEAT and SYS_STATUS if their period has come at ``now`` (s), else [].

        Parameters
        ----------
        now : float
            Monotonic time, s.

        Returns
        -------
        list of bytes
            The frames.
        """
        if now < self.next_heartbeat_s:
            return []
        self.next_heartbeat_s = now + self.cfg.heartbeat_period_s
        s = self.stats
        if self._window_start is not None and now > self._window_start:
            win = now - self._window_start
            self._load_permille = int(min(1000, 1000.0 * self._window_busy / win))
        self._window_busy = 0.0
        self._window_start = now
        rate = int(10000 * s.lockstep_misses / s.ticks) if s.ticks else 0
        return [self.hello(),
                gcs.sys_status(self.enc, self._load_permille, rate, self.dec.drop_total(),
                               (s.lockstep_misses, s.ua_timeout_ticks, s.late_u_a,
                              s.param_rejected))]

    def begin_tick(self, now: float) -> list:
        """Sense tick k and publish it, with the heartbeat and SERVO_OUTPUT_RAW if due: to the
        companion every tick, to the other peers (all peers while no companion has been heard)
        every ``_gcs_every``-th tick's streams (``gcs_stream_hz``; 0: every tick to all).

        Parameters
        ----------
        now : float
            Monotonic time, s.

        Returns
        -------
        list of Send
            The datagrams and their destinations.
        """
        tel = self._tel = self.plant.sense()
        self._t_us = t_us = int(round(tel.time_s * 1.0e6))
        self._echo_this_tick = None
        ms = t_us // 1000
        e = self.enc
        # frames are signed in the order they are sent: the heartbeat first (a signed frame
        # stamped before one sent ahead of it is a replay to the receiver)
        hb = () if now < self.next_heartbeat_s else tuple(self.periodic(now))
        w = tel.omega_rad_s
        ub, (l0, l1, l2) = tel.u_b_nm, self.lim
        x, y, z = ub[0] / l0, ub[1] / l1, ub[2] / l2    # params.normalise_torque, inline
        tick = [e.highres_imu(t_us, w, tel.accel_m_s2),
                e.attitude(ms, tel.euler_rad, w),
                e.attitude_quaternion(ms, tel.q_wxyz, w),
                e.actuator_control_target(t_us, (1.0 if x > 1.0 else (-1.0 if x < -1.0 else x),
                                                 1.0 if y > 1.0 else (-1.0 if y < -1.0 else y),
                                                 1.0 if z > 1.0 else (-1.0 if z < -1.0 else z)),
                                          _COLLECTIVE_NORM, *self._applied_report)]
        servo = ((e.servo_output_raw(t_us, [1000.0 + 10.0 * x for x in tel.motor_throttle_pct]),
                  e.attitude_target(ms, euler_to_quat(tel.ref_euler_rad)))
                 if self._servo_every and tel.tick % self._servo_every == 0 else ())
        full = (*hb, *tick, *servo)
        if self._gcs_every == 1:
            return [Send(EVERYONE, full)]
        # the companion gets every tick; the others every _gcs_every-th (and hb, servo)
        comp = self._companion_at
        rest = full if tel.tick % self._gcs_every == 0 else (*hb, *servo)
        if comp is None:
            return [Send(EVERYONE, rest)] if rest else []
        return [Send(comp, full), Send(Others(comp), rest)] if rest else [Send(comp, full)]

    def end_tick(self, now: float, with_row: bool = False) -> TickResult:
        """Choose u_a and advance the plant one tick. Call after the clock waited: lockstep,
        until the echo or ``lockstep_timeout_s`` (a live companion without an echo is a miss);
        real time, until the tick's end.

        Parameters
        ----------
        now : float
            Monotonic time, s.
        with_row : bool
            Return the tick's CSV row too.

        Returns
        -------
        TickResult
            The tick, its time (s), u_a (N m), the echo answered (-1: none) and the row.
        """
        cfg, st, tel, t_us = self.cfg, self.stats, self._tel, self._t_us
        u_norm, echo_us = None, -1
        if cfg.lockstep:
            if self.companion_live():
                if self._echo_this_tick is not None:
                    st.lockstep_hits += 1
                    u_norm, echo_us = self._echo_this_tick, t_us
                else:
                    st.lockstep_misses += 1
                    self._companion_lost = True
                    self.log(f"sitl-plant: t={tel.time_s:.3f} s lockstep miss: no u_a for this "
                             f"tick within {cfg.lockstep_timeout_s:g} s; flying u_b alone")
        else:
            le = self._latest_echo
            if le is not None and t_us - le[0] <= cfg.ua_timeout_s * 1.0e6:
                u_norm, echo_us = le[1], le[0]
            elif now - self._last_ua_at < _ANSWERING_S:
                st.ua_timeout_ticks += 1
        l0, l1, l2 = self.lim
        if u_norm is not None:
            u_norm, transition = u_norm
            u_a = self.guard.apply((u_norm[0] * l0, u_norm[1] * l1, u_norm[2] * l2),
                                   transition)  # params.denormalise_torque, inline
            st.ua_applied_ticks += 1
        else:
            u_a = self.guard.apply(None)
        st.ua_limited_ticks = self.guard.limited_ticks
        st.ua_track_limited_ticks = self.guard.track_limited_ticks
        plant = self.plant
        tr = plant.truth if with_row else None  # the state at t_k, as the engine logs it
        info = plant.advance(u_a)
        st.ticks += 1
        a = info.u_a_applied_nm
        x, y, z = a[0] / l0, a[1] / l1, a[2] / l2
        self._applied_report = (codec.APPLIED_COMPANION if u_norm is not None
                                else codec.APPLIED_DROPPED,
                                (1.0 if x > 1.0 else (-1.0 if x < -1.0 else x),
                                 1.0 if y > 1.0 else (-1.0 if y < -1.0 else y),
                                 1.0 if z > 1.0 else (-1.0 if z < -1.0 else z)))
        row = None
        if tr is not None:
            row = (tel.tick, tel.time_s, *tr.euler_rad, *tel.ref_euler_rad, *tel.omega_rad_s,
                   *tel.u_b_nm, *u_a, *info.u_cmd_nm, 1 if u_norm is not None else 0,
                   echo_us * 1e-6 if echo_us >= 0 else -1.0)
        return TickResult(tel.tick, tel.time_s, u_a, echo_us, row)

    # ------------------------------------------------------------------------------------------
    # what comes in

    def decode(self, datagram: bytes) -> list:
        """Frame, check and decode one datagram with the session's decoder (drops counted).

        Parameters
        ----------
        datagram : bytes

        Returns
        -------
        list of (sample, bytes)
            Each valid, wanted sample with its frame, in order (for :meth:`on_samples`).
        """
        return self.dec.decode(datagram, with_frames=True)

    def on_samples(self, peer, items, now: float) -> list:
        """Handle the samples of one datagram: answer, route, take u_a.

        Parameters
        ----------
        peer : tuple
            ``(link, address)`` it came from.
        items : list of (sample, bytes)
            What :meth:`decode` returned.
        now : float
            When it arrived, s.

        Returns
        -------
        list of Send
            What to send where, in order.
        """
        out: list = []
        forward = []
        for ev, frame in items:
            is_comp = (ev.sysid, ev.compid) in self._companion_ids
            tp = type(ev)
            if is_comp and self._holder is not None and peer != self._holder:
                if self._holder_silent():
                    self.log(f"sitl-plant: t={self.plant.time_s:.3f} s companion at "
                             f"{peer_text(self._holder)} silent; the next one heard holds")
                    self._holder = None
                elif tp is codec.SetActuatorTarget or tp is codec.Heartbeat or tp in _FORWARDED:
                    self._other_companion(peer, now, out)
                    continue
                else:   # its requests (parameters, commands) are answered, as a GCS's
                    is_comp = False
            if is_comp:
                self._companion_at = peer
                # lockstep waits only for a companion that answers ticks: one that sends u_a,
                # or says MAV_STATE_ACTIVE in its heartbeat (MAV_STATE_BOOT while connecting)
                if tp is codec.SetActuatorTarget or (
                        tp is codec.Heartbeat and ev.system_status == mavlink2.MAV_STATE_ACTIVE):
                    self._companion_lost = False
            if tp is codec.SetActuatorTarget:
                self._on_u_a(ev, now, peer)
            elif tp is codec.Heartbeat:
                if is_comp:
                    forward.append(frame)
            elif (tp is codec.ParamSet or tp is codec.ParamRequestRead
                  or tp is codec.ParamRequestList):
                self._on_param(peer, ev, frame, out)
            elif tp is codec.CommandLong or tp is messages.CommandInt:
                self._on_command(peer, ev, frame, out)
            elif tp in gcs.REQUESTS:
                frames = gcs.answer_request(self.enc, ev, int(now * 1e9), codec.PLANT)
                if frames:
                    out.append(Send(peer, tuple(frames)))
            elif tp is codec.CommandAck or tp is codec.ParamValue:
                if is_comp:
                    self._route_back(ev, frame, out)
            elif is_comp:  # STATUSTEXT, DEBUG_VECT, NAMED_VALUE_FLOAT from the companion
                forward.append(frame)
        if forward:
            out.append(Send(Others(peer), tuple(forward), True))
        return out

    def is_companion_frame(self, items) -> bool:
        """``items`` hold a frame of the companion's identity (sysid/compid; a HEARTBEAT must
        also be of its type: an onboard controller, or a GCS while mavaug connects): the
        endpoint keeps it a TCP slot.

        Parameters
        ----------
        items : iterable of (event, bytes)
            A datagram's decoded samples with their frames.

        Returns
        -------
        bool
            One is the companion's.
        """
        ids = self._companion_ids
        for ev, _ in items:
            if (ev.sysid, ev.compid) in ids and (type(ev) is not codec.Heartbeat
                                                 or ev.type in _COMPANION_TYPES):
                return True
        return False

    def _holder_silent(self) -> bool:
        """The holder sent no u_a for more than ``ua_timeout_s`` of vehicle time."""
        return self._t_us - self._holder_ua_us > self.cfg.ua_timeout_s * 1.0e6

    @property
    def holder(self):
        """The peer the companion's u_a is taken from (None: none yet, or released)."""
        return self._holder

    def release_holder(self, why: str) -> None:
        """The holder can send nothing more (``why``: its TCP connection closed): the next
        companion heard holds, without waiting for ``ua_timeout_s`` (a reconnect is not
        refused as another companion).

        Parameters
        ----------
        why : str
            For the log line.
        """
        if self._holder is not None:
            self.log(f"sitl-plant: t={self.plant.time_s:.3f} s companion at "
                     f"{peer_text(self._holder)}: {why}; the next one heard holds")
            self._holder = None

    def _other_companion(self, peer, now: float, out: list) -> None:
        """A frame of the companion's identity from a peer other than the holder: dropped,
        counted (``other_companions``, per peer); the peer is told who holds the vehicle at
        most every 0.25 s (a text that came while it was still connecting is lost to it), the
        others who was refused at most every 5 s (STATUSTEXT)."""
        st = self.stats
        name = peer_text(peer)
        st.other_companions[name] = st.other_companions.get(name, 0) + 1
        st.drops["other_companion"] += 1
        last = self._others_told.get(peer)
        if last is not None and now - last[0] < _TELL_EVERY_S:
            return
        e = self.enc
        if last is None or now - last[1] >= _TELL_OTHERS_EVERY_S:
            if last is None:
                self.log(f"sitl-plant: t={self.plant.time_s:.3f} s another companion at {name}: "
                         f"refused, {peer_text(self._holder)} holds the vehicle")
            out.append(Send(Others(peer), (e.statustext(
                mavlink2.MAV_SEVERITY_WARNING, f"other companion at {name} refused"),)))
            last = (now, now)
        self._others_told[peer] = (now, last[1])
        if len(self._others_told) > 64:     # a bounded memory of who was told
            self._others_told.pop(next(iter(self._others_told)))
        out.append(Send(peer, (e.statustext(
            mavlink2.MAV_SEVERITY_WARNING, f"{HELD_BY}{peer_text(self._holder)}"),)))

    def _on_u_a(self, ev, now, peer=None) -> None:
        if ev.target_system not in (0, codec.PLANT[0]) or ev.target_component not in (0,
                                                                                      codec.PLANT[1]):
            self.stats.drops["not_for_us"] += 1
            return
        self._last_ua_at = now
        t = self._t_us
        e = ev.time_usec
        if e > t:
            self.stats.future_u_a += 1
            return
        if self._holder is None and peer is not None:
            self._holder = peer          # pinned: u_a from any other peer is dropped
        self._holder_ua_us = t
        if self.cfg.lockstep:
            if e == t:
                self._echo_this_tick = (ev.torque_norm, ev.transition)
            else:
                self.stats.late_u_a += 1
        else:
            le = self._latest_echo
            if le is None or e >= le[0]:
                self._latest_echo = (e, (ev.torque_norm, ev.transition))
            else:
                self.stats.late_u_a += 1

    def _to_companion(self, frame, out) -> bool:
        if self._companion_at is None:
            return False
        out.append(Send(self._companion_at, (frame,), True))
        return True

    def _on_param(self, peer, ev, frame, out) -> None:
        ts, tc = ev.target_system, ev.target_component
        if (ts, tc) in self._companion_ids:
            if self._to_companion(frame, out):
                self._param_route = peer
            return
        if ts not in (0, codec.PLANT[0]) or tc not in (0, codec.PLANT[1]):
            return
        for frames in self.params.answer(self.enc, ev, self.stats, self.plant.time_s, self.log):
            out.append(Send(peer, frames))

    def _on_command(self, peer, ev, frame, out) -> None:
        ts, tc = ev.target_system, ev.target_component
        if (ts, tc) in self._companion_ids or (ev.command == codec.CMD_MAVAUG_ENGAGE and tc == 0
                                               and type(ev) is codec.CommandLong):
            self._routes[(ev.sysid, ev.compid, ev.command)] = peer
            if not self._to_companion(frame, out):
                out.append(Send(peer, (self.enc.command_ack(
                    ev.command, mavlink2.MAV_RESULT_TEMPORARILY_REJECTED, (ev.sysid, ev.compid)),)))
                out.append(Send(peer, (self.enc.statustext(
                    mavlink2.MAV_SEVERITY_WARNING, "no companion connected"),)))
            return
        if ts not in (0, codec.PLANT[0]) or tc not in (0, codec.PLANT[1]):
            return
        self.stats.commands += 1
        cmd = ev.command
        why = None
        if cmd == codec.CMD_SIM_CLEAR_FAULTS:
            self.plant.clear_faults()
            self.log(f"sitl-plant: t={self.plant.time_s:.3f} s faults cleared")
            result, frames = mavlink2.MAV_RESULT_ACCEPTED, []
        else:
            # the intervals this asker gets (a ground station's per-tick streams are slower)
            streams = self.streams if peer == self._companion_at else self.streams_gcs
            result, frames, why = gcs.answer_command(self.enc, cmd, ev.params, streams,
                                                     self._requested)
        ack = self.enc.command_ack(cmd, result, (ev.sysid, ev.compid))
        if self.enc.signer is None:
            frames.insert(0, ack)
        else:   # signed after the answer's frames: sent after them (a stamp must not go back)
            frames.append(ack)
        if why is not None:
            frames.append(self.enc.statustext(mavlink2.MAV_SEVERITY_WARNING, why))
        out.append(Send(peer, tuple(frames)))

    def _requested(self, msgid: int):
        return gcs.requested_message(self.enc, msgid, lambda: gcs.sys_status(
            self.enc, self._load_permille))

    def _route_back(self, ev, frame, out) -> None:
        if type(ev) is codec.CommandAck:
            to = self._routes.pop((ev.target_system, ev.target_component, ev.command), None)
        else:  # PARAM_VALUE carries no target: answer the last asker
            to = self._param_route
        if to is not None:
            out.append(Send(to, (frame,), True))

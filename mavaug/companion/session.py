"""The companion's protocol session: datagrams and the time in, frames to send out.

No socket, file, clock, signal or print. The runner reads the socket and the clock and calls
:meth:`CompanionSession.receive` with each datagram (where from, when), which the session's own
:class:`~mavaug.mavlink.codec.Decoder` (:func:`companion_decoder`) turns into typed samples, and
:meth:`CompanionSession.poll` with the time once per
turn of its loop; it sends the :class:`Outgoing` items they return, in order (the vehicle's
session, sitl_plant/session.py, owns its decoder the same way). What it logs or prints is read
apart: :meth:`~CompanionSession.last_tick`, :attr:`~CompanionSession.status`,
:attr:`~CompanionSession.notes`. A unit test drives it the same way with a fake clock.

The protocol (docs/DESIGN.md section 3): a tick is complete when HIGHRES_IMU and
ACTUATOR_CONTROL_TARGET with the same ``time_usec`` have arrived; it is answered at once by
SET_ACTUATOR_CONTROL_TARGET echoing ``time_usec``, u_a divided by the vehicle's torque limits.
The same tick again gets the same answer and no second step; a tick more than 1.5 periods after
the last counts the ticks between as missed; time going backwards is a vehicle restart (the
augmenter is rebuilt).

Time is the vehicle's (:mod:`mavaug.companion.timing`): the period is measured from the ticks'
``time_usec`` (a SIM_RATE_HZ that disagrees is reported and ignored; a law built for another
rate is rebuilt for the measured one), and in real time the input is stale when the newest
stamp, against the vehicle clock extrapolated to now (a minimum-filtered offset), is older than
the augmenter's ``stale_s`` in periods (2.5) plus the bursts the vehicle has shown (at most 5
periods): ticks that come 2 or 3 at a time, or jittered, are not stale; a vehicle that stops is,
at most 7.5 periods after its last tick arrived. In lockstep, where the plant owns time, the
input is stale after ``lockstep_stale_s`` of wall time with no tick. While stale,
``step_stale`` runs once per period, echoing the last tick: adaptation freezes, u_a ramps to
zero at the rate limit. A vehicle whose SIM_LOCKSTEP was missing or implausible is asked by its
behaviour (:class:`~mavaug.companion.timing.LockstepProbe`: a few early answers are held).
In real time only the newest tick is answered: one with another datagram from the vehicle
queued behind it steps the augmenter, so the law keeps up with vehicle time, but is not
answered (``backlog_skipped``): the vehicle flew it on our last answer.
A stop request disengages with the ramp; the session is ``done`` when u_a is 0, or
``ramp_s`` + 1 s of vehicle time passed, or as much wall time with no tick for the last 1 s
(at most ``ramp_s`` + 10 s of wall time in all).
The vehicle's applied-u_a report feeds the predictor, and says when the vehicle refuses our u_a
(:mod:`mavaug.companion.applied`): the session then goes stale and says why.
A vehicle that ends its run normally says so (the STATUSTEXT :data:`SCENARIO_ENDED`, or a
HEARTBEAT with MAV_STATE_POWEROFF: docs/MAVLINK.md, "The end of a run"): one note, and the
session is ``done`` with :attr:`~CompanionSession.vehicle_ended` set (no ramp: it flies no more).
PARAM_REQUEST_LIST, PARAM_REQUEST_READ and PARAM_SET to the companion are queued in
:attr:`~CompanionSession.params` (:mod:`mavaug.companion.params`: the law's gains, read-only) and
answered by :meth:`~CompanionSession.poll`, a few a turn, never between a tick and its answer.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

from mavaug.augmenter import Augmenter
from mavaug.companion import frames
from mavaug.companion.applied import AppliedWatch
from mavaug.companion.params import ParamServer
from mavaug.companion.params import for_companion as param_for_companion
from mavaug.companion.peers import GroundStations
from mavaug.companion.stats import CompanionStats
from mavaug.companion.status import StatusNumbers
from mavaug.companion.ticklog import TickLog
from mavaug.companion.vehicle_info import RATE_TOLERANCE, VehicleInfo, rate_param_note
from mavaug.companion.timing import LockstepProbe, TickClock
from mavaug.config import LawFile, VehicleConfig
from mavaug.mavlink import codec, mavlink2

#: the longest the runner waits on its socket before it polls again, s
MAX_WAIT_S = 0.05
#: the vehicle's default u_a timeout (MAVAUG_UA_TOUT): it flies our last u_a this long, s
VEHICLE_UA_TIMEOUT_S = 0.02
#: a stop's ramp-out ends after ramp_s + this of wall time even if no tick comes, s
STOP_WALL_CAP_S = 10.0
#: datagrams already waiting that may be read before a due stale step (the companion was late,
#: not the vehicle); bounded, so that a flood cannot hide that the ticks stopped
MAX_DEFER = 16
_NOTHING = ()
#: the vehicle's STATUSTEXT when another companion holds it (sitl_plant/session.py's HELD_BY)
HELD_BY = "companion held by "
#: the vehicle's STATUSTEXT at the normal end of its run (sitl_plant/session.py's SCENARIO_ENDED)
SCENARIO_ENDED = "sitl-plant: scenario ended"
_POWEROFF = codec.mav_const("MAV_STATE_POWEROFF", 7)
_NO_TICK = (None, None, None, None)
_NO_EULER = (0.0, 0.0, 0.0)   # no ATTITUDE yet (by identity: a received one is a new tuple)
_Imu, _Act, _Att, _Cmd = codec.Imu, codec.ActuatorTarget, codec.Attitude, codec.CommandLong
_SysStatus, _Heartbeat, _StatusText = codec.SysStatus, codec.Heartbeat, codec.StatusText
_PARAM_REQUESTS = (codec.ParamRequestList, codec.ParamRequestRead, codec.ParamSet)
#: an ATTITUDE_TARGET older than this (wall s) is no reference for the status line any more
REFERENCE_FRESH_S = 1.0


def companion_decoder(signing=None, *, attitude: bool = True, reference: bool = True):
    """The companion's :class:`~mavaug.mavlink.codec.Decoder`: the vehicle's and the ground
    stations' frames (sysids 255 and 245), only the messages the session handles.

    Parameters
    ----------
    signing : mavaug.mavlink.codec.signing.Signing, optional
        Accept only frames signed with its key.
    attitude : bool
        Decode ATTITUDE too (only logged and shown: the law needs the rate and u_b alone).
    reference : bool
        Decode ATTITUDE_TARGET too (only shown: the status line's attitude error).

    Returns
    -------
    mavaug.mavlink.codec.Decoder
    """
    return codec.Decoder(codec.companion_allow_list(ground=codec.GROUND),
                         wanted=(mavlink2.MAVLINK_MSG_ID_HEARTBEAT,
                                 mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU,
                                 *((mavlink2.MAVLINK_MSG_ID_ATTITUDE,) if attitude else ()),
                                 *((mavlink2.MAVLINK_MSG_ID_ATTITUDE_TARGET,) if reference
                                   else ()),
                                 mavlink2.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET,
                                 mavlink2.MAVLINK_MSG_ID_PARAM_VALUE,
                                 mavlink2.MAVLINK_MSG_ID_COMMAND_LONG,
                                 mavlink2.MAVLINK_MSG_ID_PARAM_REQUEST_LIST,
                                 mavlink2.MAVLINK_MSG_ID_PARAM_REQUEST_READ,
                                 mavlink2.MAVLINK_MSG_ID_PARAM_SET,
                                 mavlink2.MAVLINK_MSG_ID_SYS_STATUS,
                                 mavlink2.MAVLINK_MSG_ID_STATUSTEXT),
                         verifier=signing.verifier if signing else None)


def euler_of(q_wxyz) -> tuple:
    """Roll, pitch, yaw (rad; ZYX, as ATTITUDE reports them) of a unit quaternion (w, x, y, z).

    Parameters
    ----------
    q_wxyz : sequence of 4 float
        The quaternion.

    Returns
    -------
    tuple of 3 float
        (roll, pitch, yaw), rad.
    """
    w, x, y, z = q_wxyz
    sp = 2.0 * (w * y - z * x)
    return (math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)),
            math.asin(1.0 if sp > 1.0 else (-1.0 if sp < -1.0 else sp)),
            math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


class Outgoing(NamedTuple):
    """Frames to send as one datagram.

    Attributes
    ----------
    frames : tuple of bytes
    to : tuple or None
        The address; None: every peer of the link.
    log : bool
        Write the frames to the tlog too.
    answer : bool
        The answer to a fresh tick (the runner's latency clock stops at its send).
    """

    frames: tuple
    to: tuple | None
    log: bool = True
    answer: bool = False


class CompanionSession:
    """The protocol state of one run around one :class:`~mavaug.augmenter.Augmenter`.

    Parameters
    ----------
    info : VehicleInfo
        The vehicle found at connect (address, torque limits, lockstep, rate).
    law_file : LawFile
    vehicle : VehicleConfig
        The vehicle the law is built for, with the vehicle's torque limits and rate.
    encoder : mavaug.mavlink.codec.Encoder
        The companion's (it numbers and signs the frames).
    engaged : bool
        Start engaged (ramping in) or not.
    estimates_hz : float
        Telemetry rate in vehicle time (0: none).
    lockstep_stale_s : float
        Stale time in lockstep (and while the mode is being probed), wall s.
    status_period_s : float
        Period of the :attr:`status` numbers, wall s.
    esc_status : callable() -> dict, optional
        The DroneCAN ESC listener's ``status`` (a read; the runner polls the bus).
    stats : CompanionStats, optional
        Counters to add to (the runner's, which also holds the latency and the drops).
    report_vehicle_text : bool
        Put the vehicle's STATUSTEXT in :attr:`notes`.
    decoder : mavaug.mavlink.codec.Decoder, optional
        The one that decodes what :meth:`receive` is given (the runner's, which it also reads
        the connect with); default :func:`companion_decoder`.
    """

    def __init__(self, info: VehicleInfo, law_file: LawFile, vehicle: VehicleConfig, encoder,
                 *, engaged: bool = True, estimates_hz: float = 50.0,
                 lockstep_stale_s: float = 1.0, status_period_s: float = 1.0,
                 esc_status=None, stats: CompanionStats | None = None,
                 report_vehicle_text: bool = True, law_check=None, decoder=None):
        self.info = info
        #: ``law_check(law_file, vehicle) -> [lines]`` (the preflight), run when the law is
        #: rebuilt for the measured rate; a failure latches a fault (the vehicle keeps its
        #: baseline) with its first line
        self.law_check = law_check
        self.law_file = law_file
        self.vehicle = vehicle
        self.enc = encoder
        self.aug = Augmenter(law_file, vehicle, engaged=engaged)
        #: frames in: every datagram :meth:`receive` is given, checked and decoded
        self.dec = decoder if decoder is not None else companion_decoder()
        self.stats = stats if stats is not None else CompanionStats(drops=self.dec.drops)
        self.esc_status = esc_status
        self.report_vehicle_text = report_vehicle_text
        #: lines for the operator, oldest first; the runner prints and clears them
        self.notes: list = []
        #: the vehicle's last SYS_STATUS
        self.vehicle_status: codec.SysStatus | None = None
        #: the companion's own parameters (mavaug/companion/params.py), answered by poll
        self.params = ParamServer(law_file, vehicle)
        #: the stop's ramp-out is over
        self.done = False
        #: another companion holds the vehicle (its address, from the vehicle's STATUSTEXT)
        self.held_by: str | None = None
        #: the vehicle ended its run normally: what said so ("" while it flies)
        self.vehicle_ended = ""
        self._lim = info.torque_limit_nm
        self._plant = info.addr
        #: True lockstep, False real time, None: not known yet (the probe decides)
        self.lockstep = info.lockstep if info.lockstep_known else None
        self.lockstep_stale_s = lockstep_stale_s
        period_us = 1e6 / (info.rate_hz or vehicle.control_rate_hz)
        #: the vehicle's clock from its stamps: the period, the offset, the burst allowance. The
        #: law file's stale_s counts periods of the config's rate (5 ms: 2.5 at 500 Hz); the
        #: allowance is that many of the vehicle's measured periods
        self.clock = TickClock(period_us, self.aug.stale_s * (info.config_rate_hz
                                                              or vehicle.control_rate_hz))
        #: the vehicle's applied-u_a reports: is it flying our u_a?
        self.applied_watch = AppliedWatch(period_us)
        self._set_period(period_us)
        self._rate_checked = False
        self._missed_early = 0           # missed ticks counted before the period was measured
        self._probe = LockstepProbe(self.dt_nom_s) if self.lockstep is None else None
        # telemetry every this many ticks (none: never)
        self._est_every = (max(1, int(round((1.0 / self.dt_nom_s) / estimates_hz)))
                           if estimates_hz > 0 else float("inf"))
        self.status_period_s = status_period_s
        #: set by :meth:`poll`: the status numbers when it ended a status period, else None
        self.status: StatusNumbers | None = None
        #: set by :meth:`poll`: how long the runner may wait for a datagram, s
        self.wait_s = MAX_WAIT_S
        #: the last tick answered (vehicle time, us)
        self.last_t_us: int | None = None
        self._last_answer = None
        self._last_io = None             # that tick's omega, u_b (N m), u_a (N m)
        self._pend = _NO_TICK            # the tick being assembled: time_usec, omega, u_b norm,
        #                                  and the vehicle's ActuatorTarget (its applied report)
        self._euler = _NO_EULER          # the last ATTITUDE (logged and shown, not used)
        self._reference = None           # the vehicle's last ATTITUDE_TARGET: (euler, wall s)
        self._last_fresh_s = 0.0         # wall time of the last fresh tick
        self._stale_due_s = 0.0          # wall time at which the input becomes stale
        self._deferred = 0               # stale checks put off for waiting input since then
        self._stale_next_s = None        # wall time of the next stale step, while stale
        self._after_duplicate = False
        self._telemetry_t_us = None      # the tick whose telemetry the next poll sends
        self._next_hb_s = self._next_status_s = self._next_timer_s = 0.0
        self._win = (0.0, 0, 0)          # the status period: start, ticks and missed then
        self._gcs = GroundStations()     # ground stations heard directly
        self._stop_requested = False
        self._stopping_deadline_s = None
        #: the latency of an answer :meth:`poll` sends after a probe's hold, us
        self.held_latency_us = 0.0

    # ------------------------------------------------------------------------------------------
    # the runner's calls

    def open(self, now_s: float) -> list:
        """Start the run at ``now_s``: the timers start, and the HEARTBEAT that says ACTIVE.

        Parameters
        ----------
        now_s : float
            Local monotonic time, s.

        Returns
        -------
        list of Outgoing
            The HEARTBEAT, to the vehicle.
        """
        self._last_fresh_s = self._next_hb_s = self._next_timer_s = now_s
        self._next_status_s = now_s + self.status_period_s
        self._win = (now_s, self.stats.ticks, self.stats.missed_ticks)
        return [Outgoing((frames.heartbeat(self.enc),), self._plant)]

    def silent_s(self, now_s: float) -> float:
        """Wall time since the last fresh tick (or since :meth:`open`), s.

        Parameters
        ----------
        now_s : float
            Local monotonic time, s.

        Returns
        -------
        float
            The silence, s.
        """
        return now_s - self._last_fresh_s

    @property
    def stale_s(self) -> float:
        """How long the input may go without a fresh tick before it is stale, s: in real time
        the allowance of :attr:`clock` (the augmenter's ``stale_s`` as periods of the measured
        period, plus the burst allowance: vehicle time against the extrapolated vehicle clock);
        in lockstep, or while the mode is probed, ``lockstep_stale_s`` of wall time."""
        return self.clock.allowance_s() if self.lockstep is False else self.lockstep_stale_s

    def request_stop(self) -> None:
        """Disengage with the ramp at the next :meth:`poll`, then be :attr:`done`."""
        self._stop_requested = True

    def receive(self, datagram: bytes, addr, now_s: float, newer_waiting: bool = False) -> list:
        """One datagram (decoded by :attr:`dec`); what to send back. A tick it completes is
        answered (:meth:`_answer`); not the next lockstep tick: :meth:`_irregular_tick` first.

        Parameters
        ----------
        datagram : bytes
        addr : tuple
            Where it came from.
        now_s : float
            When it arrived (local wall time), s.
        newer_waiting : bool
            Another datagram from the vehicle is queued: a tick is stepped, not answered.

        Returns
        -------
        list of Outgoing
        """
        out = []
        pend_t, omega, ubn, act = self._pend
        for ev in self.dec.decode(datagram):
            tp = type(ev)
            if tp is _Imu:
                if ev.time_usec != pend_t:
                    pend_t, omega, ubn, act = ev.time_usec, ev.gyro_rad_s, None, None
                else:
                    omega = ev.gyro_rad_s
            elif tp is _Act:
                if ev.time_usec != pend_t:
                    pend_t, omega, ubn, act = ev.time_usec, None, ev.torque_norm, ev
                else:
                    ubn, act = ev.torque_norm, ev
            elif tp is _Att:
                self._euler = ev.euler_rad
            else:
                self._on_sample(ev, tp, addr, now_s, out)
        if omega is None or ubn is None:
            self._pend = (pend_t, omega, ubn, act)
            return out
        t_us = pend_t
        self._pend = _NO_TICK
        last = self.last_t_us
        if last is not None and not (0 < t_us - last <= self._gap_us and self.lockstep
                                     and self._probe is None):
            if not self._irregular_tick(t_us, last, now_s, out):
                return out         # the same tick again: the same answer, no new step
        st = self.stats
        l0, l1, l2 = self._lim
        u_b = (ubn[0] * l0, ubn[1] * l1, ubn[2] * l2)
        watch = self.applied_watch
        note = watch.observe(t_us, act.applied)
        if note is not None:
            self._applied_note(note)
        if watch.refused:    # stale by the vehicle's word: freeze, fade out, keep answering
            st.refused_ticks += 1
            u_a = self.aug.step_stale(t_us * 1e-6, force=True)
        else:
            aug, an = self.aug, act.applied_norm
            latched = aug.fault_latched
            u_a = aug.step(t_us * 1e-6, omega, u_b, None if an is None else
                           (an[0] * l0, an[1] * l1, an[2] * l2))
            if aug.fault_latched and not latched:
                self._fault_note(t_us)
        self.last_t_us = t_us
        self._last_fresh_s = now_s
        self._stale_next_s = None
        clock = self.clock
        clock.observe(t_us, now_s)
        self._stale_due_s = (clock.due_s() if self.lockstep is False
                             else now_s + self.lockstep_stale_s)
        self._deferred = 0
        if not self._rate_checked and clock.measured:
            self._check_rate()
        if newer_waiting and self.lockstep is False:   # flown on our last answer: stepped only
            st.backlog_skipped += 1
            return out
        self._answer(t_us, omega, u_b, u_a, now_s, out)
        return out

    def _on_sample(self, ev, tp, addr, now_s: float, out: list) -> None:
        """A sample that is not half a tick: a command, SYS_STATUS, HEARTBEAT (the vehicle's end
        of run, or its new address; a ground station), STATUSTEXT, PARAM_*, ATTITUDE_TARGET."""
        plant = self._plant
        if tp is _Cmd:
            if addr != plant:
                self._note_gcs(addr, now_s, out)
            self._on_command(ev, addr, out)
        elif tp is _SysStatus:
            if (ev.sysid, ev.compid) == codec.PLANT:
                self.vehicle_status = ev
        elif tp is _Heartbeat:
            if (ev.sysid, ev.compid) == codec.PLANT:
                if ev.system_status == _POWEROFF:
                    self._ended("HEARTBEAT MAV_STATE_POWEROFF")
                elif addr != plant:  # the vehicle moved (restarted on another port)
                    self._plant = addr
                    self.info = dataclasses.replace(self.info, addr=addr)
            elif addr != plant:
                self._note_gcs(addr, now_s, out)
        elif tp is _StatusText:
            if (ev.sysid, ev.compid) == codec.PLANT and ev.text.startswith(HELD_BY):
                self._held_elsewhere(ev.text[len(HELD_BY):])
            elif (ev.sysid, ev.compid) == codec.PLANT and ev.text == SCENARIO_ENDED:
                self._ended(f"STATUSTEXT '{SCENARIO_ENDED}'")
            elif (ev.sysid, ev.compid) == codec.PLANT and self.report_vehicle_text:
                self.notes.append(f"mavaug: vehicle says: {ev.text}")
        elif tp in _PARAM_REQUESTS:
            self._on_param(ev, addr, now_s, out)
        elif tp is codec.AttitudeTarget:
            if (ev.sysid, ev.compid) == codec.PLANT:    # shown, not used
                self._reference = (None if ev.q_wxyz is None else euler_of(ev.q_wxyz), now_s)

    def _irregular_tick(self, t_us: int, last: int, now_s: float, out: list) -> bool:
        """Tick ``t_us`` after ``last``, when it is not simply the next lockstep tick: False for
        a duplicate (answered again, no step). Time going backwards is a vehicle restart (the
        augmenter and the clock start again); a gap counts the ticks between as missed. In real
        time, a tick that comes after a stall the timers did not see (the process was stopped:
        more than the vehicle's u_a timeout, 20 ms, or the stale allowance if longer, of wall
        time since the last fresh tick) or after a jump in vehicle time that long makes the
        session stale first, so the augmenter freezes and moves u_a back at the rate limit
        instead of replaying what it missed. A newer tick while the probe holds our answer
        says real time."""
        st = self.stats
        if t_us == last:       # the same tick again: the same answer, no new step
            st.duplicates += 1
            self._after_duplicate = True
            if self._last_answer is not None:
                out.append(Outgoing((self._last_answer,), self._plant, False))
            return False
        if t_us < last:        # the vehicle restarted its clock
            st.vehicle_restarts += 1
            self.notes.append("mavaug: vehicle time went backwards: vehicle restarted; "
                              "resetting the augmenter")
            self.aug = Augmenter(self.law_file, self.vehicle, engaged=self.aug.engaged)
        elif t_us - last > self._gap_us:
            n = int(round((t_us - last) / self._dt_us)) - 1
            st.missed_ticks += n
            if not self._rate_checked:
                self._missed_early += n   # recounted if the period turns out otherwise
        if self.lockstep is False and self._stale_next_s is None:
            # below the vehicle's u_a timeout it flew our last u_a meanwhile, so the law may
            # step on as if it was applied; beyond it the vehicle dropped it
            stall_s = self.clock.allowance_s()
            if stall_s < VEHICLE_UA_TIMEOUT_S:
                stall_s = VEHICLE_UA_TIMEOUT_S
            if now_s - self._last_fresh_s >= stall_s or t_us - last > stall_s * 1e6:
                self._stale_step(now_s, None)
        if t_us < last:
            self.clock.reset()   # a new vehicle clock
        if self._probe is not None and self._probe.held is not None:
            self._probe.ticked()     # a newer tick while our answer was held: real time
            self._probe_decided()
        return True

    def _applied_note(self, note: str) -> None:
        """What the vehicle's applied-u_a reports say changed (:mod:`mavaug.companion.applied`):
        a note; a refusal that starts is counted."""
        self.notes.append(note)
        if self.applied_watch.refused:
            self.stats.refused_events += 1

    def _fault_note(self, t_us: int) -> None:
        """The augmenter latched a fault at tick ``t_us``: said once, when it happens (the status
        line keeps showing it)."""
        self.notes.append(f"mavaug: fault at t = {t_us * 1e-6:.3f} s: "
                          f"{self.aug.fault_reason}; u_a fades out, the vehicle flies "
                          "its baseline (engage clears it)")

    def _answer(self, t_us: int, omega, u_b, u_a, now_s: float, out: list) -> None:
        """SET_ACTUATOR_CONTROL_TARGET echoing ``t_us``, u_a over the torque limits: into
        ``out`` as the answer, or held by the lockstep probe (:meth:`poll` sends it)."""
        l0, l1, l2 = self._lim
        x, y, z = u_a[0] / l0, u_a[1] / l1, u_a[2] / l2     # params.normalise_torque, inline
        answer = self.enc.set_actuator_control_target(t_us, (
            1.0 if x > 1.0 else (-1.0 if x < -1.0 else x),
            1.0 if y > 1.0 else (-1.0 if y < -1.0 else y),
            1.0 if z > 1.0 else (-1.0 if z < -1.0 else z)), codec.PLANT, self.aug.transition)
        self._last_answer = answer
        self._last_io = (omega, u_b, u_a)
        st = self.stats
        st.ticks += 1
        if st.ticks % self._est_every == 0:
            self._telemetry_t_us = t_us
        pr = self._probe
        if pr is not None and pr.should_hold(st.ticks):
            pr.hold(answer, t_us, now_s, st.ticks)   # poll sends it when the hold is over
            return
        out.append(Outgoing((answer,), self._plant, True, True))
        self.applied_watch.answered(t_us)

    def _ended(self, what: str) -> None:
        """The vehicle ended its run normally (``what`` said so): one note, and :attr:`done`."""
        if not self.vehicle_ended:
            self.vehicle_ended = what
            self.notes.append(f"mavaug: the vehicle ended its run ({what}); done")
            self.done = True

    def _held_elsewhere(self, holder: str) -> None:
        """The vehicle takes u_a from another companion (sitl_plant/session.py, one companion
        at a time): one line, and the run ends without engaging (:attr:`held_by`)."""
        if self.held_by is None:
            self.held_by = holder
            self.notes.append(f"mavaug: another companion ({holder}) holds the vehicle; "
                              "not engaging")
            self.done = True

    @property
    def stale_due_s(self) -> float:
        """The local time (s) from which the input is stale if no fresh tick came (the runner
        then reads what is already waiting first: ``poll(now, input_waiting=True)``)."""
        return self._stale_due_s

    def poll(self, now_s: float, input_waiting: bool = False):
        """The timers at ``now_s``; what to send (often nothing).

        In order: a held probe answer, the telemetry of the tick just answered, a stale step,
        the 1 Hz heartbeat, the end of a status period (:attr:`status`), up to
        :data:`~mavaug.companion.params.BURST` answers to parameter requests, the stop's
        disengage and ramp-out. Then :attr:`wait_s` says how long the runner may wait for a datagram
        before it polls again. With ``input_waiting`` (a datagram is already queued: the
        companion, not the vehicle, was late) a due stale step waits until it has been read, for
        at most :data:`MAX_DEFER` datagrams after the last fresh tick.

        Parameters
        ----------
        now_s : float
            Local monotonic time, s.
        input_waiting : bool
            A datagram is queued.

        Returns
        -------
        list of Outgoing
            What to send (an empty tuple when nothing).
        """
        out = None
        self.status = None
        pr = self._probe
        if pr is not None and pr.held is not None and now_s >= pr.held[2]:
            # the held answer (to the last tick: no other came meanwhile), as an answer: the
            # runner logs its row, with the hold as its latency
            t_held = pr.held[1]
            self.held_latency_us = (now_s - pr.held[2] + pr.hold_s) * 1e6
            out = [Outgoing((pr.hold_over(now_s),), self._plant, True, True)]
            self.applied_watch.answered(t_held)
            self._probe_decided()
        if self._telemetry_t_us is not None:
            out = out if out is not None else []
            out.append(Outgoing(frames.telemetry(self.enc, self.aug, self._telemetry_t_us,
                                                 self.esc_status), self._plant))
            self._telemetry_t_us = None
        last = self.last_t_us
        if self._after_duplicate:  # a repeated tick is neither fresh input nor a stale check
            self._after_duplicate = False
        elif last is not None and now_s >= self._stale_due_s:
            if input_waiting and self._deferred < MAX_DEFER:
                self._deferred += 1      # what already waits may be the tick: read it first
            else:
                out = self._stale_step(now_s, out)
        if now_s >= self._next_timer_s:
            if now_s >= self._next_hb_s:
                hb = frames.heartbeat(self.enc)
                out = out if out is not None else []
                out.append(Outgoing((hb,), self._plant))
                out.extend(Outgoing((hb,), a, False) for a in self._gcs.live(now_s))
                self._next_hb_s = now_s + 1.0
            if now_s >= self._next_status_s:
                self.status = self._status_numbers(now_s)
                self._next_status_s = now_s + self.status_period_s
            self._next_timer_s = min(self._next_hb_s, self._next_status_s)
        if self.params.pending:     # rare: a few PARAM_VALUE a turn, never in a tick's answer
            out = out if out is not None else []
            out.extend(Outgoing(f, to) for f, to in self.params.take(self.enc))
        if self._stop_requested:
            self._ramp_out(now_s)
        if self.params.pending:
            self.wait_s = 0.0
        elif last is None:
            self.wait_s = MAX_WAIT_S
        else:  # until the next stale step is due (or a held answer's release)
            nxt = self._stale_next_s
            w = (nxt if nxt is not None else self._stale_due_s) - now_s
            if pr is not None and pr.held is not None and pr.held[2] - now_s < w:
                w = pr.held[2] - now_s
            self.wait_s = MAX_WAIT_S if w > MAX_WAIT_S else (w if w > 0.0 else 0.0)
        return out if out is not None else _NOTHING

    # ------------------------------------------------------------------------------------------
    # what the runner logs

    def last_tick(self) -> TickLog:
        """The tick answered last (call it right after the :meth:`receive` that answered it).

        Returns
        -------
        TickLog
            Its time, rates (rad/s), torques (N m), attitude (rad), flags and estimates.
        """
        aug = self.aug
        omega, u_b, u_a = self._last_io
        return TickLog(self.last_t_us, omega, u_b, u_a, self._euler,
                       aug.engaged, aug.gain, aug.stale, aug.fault_latched,
                       self.stats.stale_events, aug.estimates(),
                       self.esc_status() if self.esc_status is not None else None)

    def estimate_names(self) -> list:
        """The law's estimates, in the order of the CSV columns.

        Returns
        -------
        list of str
            The names.
        """
        return list(self.aug.estimates())

    # ------------------------------------------------------------------------------------------
    # inside

    def _stale_step(self, now_s: float, out):
        if self._stale_next_s is None:
            self._stale_next_s = now_s
            self.stats.stale_events += 1
        if now_s >= self._stale_next_s:
            if self.lockstep is False:
                # the session judged it stale on the vehicle's clock: the augmenter fades on
                # that clock, extrapolated to now (its own stale_s is the session's base)
                u = self.aug.step_stale(self.clock.vehicle_now_s(now_s), force=True)
            else:
                u = self.aug.step_stale(self.last_t_us * 1e-6 + (now_s - self._last_fresh_s))
            self.stats.stale_steps += 1
            # echo the last tick seen: the vehicle drops it once older than its timeout
            out = out if out is not None else []
            out.append(Outgoing((self.enc.set_actuator_control_target(
                self.last_t_us, frames.normalised(u, self._lim), codec.PLANT, True),), self._plant))
            self._stale_next_s = now_s + self.dt_nom_s
        return out

    def _set_period(self, period_us: float) -> None:
        """The vehicle's tick period, us: missed ticks, stale steps and the applied watch."""
        self.dt_nom_s = period_us * 1e-6
        self._dt_us = period_us
        self._gap_us = 1.5 * period_us  # a tick later than this after the last: a gap
        self.applied_watch.dt_us = period_us

    def _check_rate(self) -> None:
        """Once the period is measured: report a SIM_RATE_HZ that disagrees (ignored), and
        rebuild a law built for another rate for the measured one (it ramps in again)."""
        self._rate_checked = True
        clock, info = self.clock, self.info
        p_us = clock.period_us
        hz = 1e6 / p_us
        param = info.rate_param_hz
        if param is not None and not info.rate_measured and abs(param - hz) > RATE_TOLERANCE * hz:
            self.notes.append(rate_param_note(param, p_us, clock.steps))
        built_us = self.aug.nominal_dt_s * 1e6
        if abs(built_us - p_us) > RATE_TOLERANCE * p_us:
            self.notes.append(f"mavaug: note: the law was built for {1e6 / built_us:g} Hz but "
                              f"the vehicle ticks at {hz:.1f} Hz: rebuilt for the measured rate "
                              "(it ramps in again from 0)")
            self.vehicle = dataclasses.replace(self.vehicle, control_rate_hz=hz,
                                               physics_rate_hz=hz)
            self.aug = Augmenter(self.law_file, self.vehicle, engaged=self.aug.engaged)
            self.params.update(self.law_file, self.vehicle)   # K in 1/s follows the rate
            self.info = dataclasses.replace(info, rate_hz=hz)
            self._set_period(p_us)
            lines = self.law_check(self.law_file, self.vehicle) if self.law_check else []
            if lines:
                self.aug.latch_fault(lines[0])
                self.notes.append(f"mavaug: error: at the measured rate, {lines[0]}; the law "
                                  "stays out (the vehicle flies its baseline); --force flies "
                                  "it anyway")
        elif abs(self.dt_nom_s * 1e6 - p_us) > RATE_TOLERANCE * p_us:
            self._set_period(p_us)
        if self._missed_early and abs(built_us - p_us) > RATE_TOLERANCE * p_us:
            # counted with a period the vehicle does not have: what the steps seen so far say
            # (MIN_STEPS steps, at least half of them one period: the median)
            self.stats.missed_ticks -= self._missed_early
        self._missed_early = 0

    def _probe_decided(self) -> None:
        pr = self._probe
        if pr.decided is None:
            return
        self._probe = None
        self.lockstep = pr.decided
        self.info = dataclasses.replace(self.info, lockstep=pr.decided, lockstep_known=True)
        self.notes.append(f"mavaug: SIM_LOCKSTEP decided from the vehicle's behaviour: "
                          f"{pr.reason}")
        if self.last_t_us is not None:
            self._stale_due_s = (self.clock.due_s() if pr.decided is False
                                 else self._last_fresh_s + self.lockstep_stale_s)

    def _ramp_out(self, now_s: float) -> None:
        # the ramp runs on vehicle time (lockstep may fly slower than the wall): done when u_a
        # is 0, or ramp_s + 1 s of vehicle time passed, or ramp_s + 1 s of wall time passed with
        # no tick for 1 s, or ramp_s + STOP_WALL_CAP_S of wall time passed
        aug = self.aug
        t_us = self.last_t_us if self.last_t_us is not None else 0
        if self._stopping_deadline_s is None:
            aug.disengage()
            self._stopping_deadline_s = (t_us + (aug.ramp_s + 1.0) * 1e6, now_s + aug.ramp_s
                                         + 1.0, now_s + aug.ramp_s + STOP_WALL_CAP_S)
            self.notes.append("mavaug: stop requested: disengaging with the ramp")
        ua = aug.u_a_nm
        t_end_us, quiet_end_s, wall_end_s = self._stopping_deadline_s
        if (ua[0] == 0.0 and ua[1] == 0.0 and ua[2] == 0.0 and aug.gain == 0.0) \
                or t_us >= t_end_us or now_s >= wall_end_s \
                or (now_s >= quiet_end_s and now_s - self._last_fresh_s >= 1.0):
            self.done = True

    def _status_numbers(self, now_s: float) -> StatusNumbers:
        aug, st, vs = self.aug, self.stats, self.vehicle_status
        start_s, ticks, missed = self._win
        span = now_s - start_s
        self._win = (now_s, st.ticks, st.missed_ticks)
        return StatusNumbers(aug.t_last_s if aug.t_last_s is not None else 0.0,
                             (st.ticks - ticks) / span if span > 0 else 0.0,
                             st.missed_ticks - missed, aug.engaged, aug.gain, aug.u_a_nm,
                             aug.stale, aug.fault_reason if aug.fault_latched else None,
                             vs.errors_count[0] if vs is not None else None,
                             self.applied_watch.refused, st.stale_events,
                             None if self._euler is _NO_EULER else self._euler,
                             self._fresh_reference(now_s), aug.limit_nm)

    def _note_gcs(self, addr, now_s: float, out: list) -> None:
        """A ground station talking to us directly (:mod:`mavaug.companion.peers`)."""
        if self._gcs.note(addr, now_s):
            out.append(Outgoing((frames.heartbeat(self.enc),), addr, False))

    def _fresh_reference(self, now_s: float):
        """The attitude reference (rad) of an ATTITUDE_TARGET at most REFERENCE_FRESH_S old."""
        ref = self._reference
        return ref[0] if ref is not None and now_s - ref[1] <= REFERENCE_FRESH_S else None

    def _on_param(self, ev, addr, now_s: float, out: list) -> None:
        """A PARAM_* request (relayed by the vehicle or from a ground station heard directly):
        one to the companion is queued, answered to ``addr`` by :meth:`poll`."""
        if not param_for_companion(ev):
            return
        if addr != self._plant:
            self._note_gcs(addr, now_s, out)
        note = self.params.request(ev, addr)
        if note is not None:
            self.notes.append(note)

    def _on_command(self, ev: codec.CommandLong, addr, out: list) -> None:
        if not frames.for_companion(ev):
            return
        self.stats.commands += 1
        reply, note = frames.engage_command(self.enc, self.aug, ev)
        if note is not None:
            self.notes.append(note)
        out.append(Outgoing(reply, addr))

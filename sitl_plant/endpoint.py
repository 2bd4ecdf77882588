"""The MAVLink UDP endpoint around :class:`sitl_plant.sim.Plant`: the SITL seen as a vehicle.

A thin runner around one :class:`sitl_plant.session.PlantSession`, which holds the whole wire
behaviour (what is published, accepted, routed, the parameters, the choice of u_a; see its
module). This module owns what the session must not: the links (one per ``--out``: a
:class:`~mavaug.mavlink.links.udp.UdpLink` or a TCP, serial or pty stream link, all waited on with
one :class:`~mavaug.mavlink.links.connect.Poller`), the .tlog (every frame sent, relayed ones too,
and every whole frame with a good CRC received from a source the gate admits, decoded or not),
the per-tick CSV, the signal handlers, the optional ESC bus, and the clock. There are two
clocks around the same session:

Lockstep (:class:`LockstepClock`): the plant owns time. After tick k is published, if the
companion is live, the clock waits up to ``lockstep_timeout_s`` (wall) for the
SET_ACTUATOR_CONTROL_TARGET whose time_usec echoes t_k; the session counts a miss (the tick
runs with u_a = 0 and the companion counts as lost, no more waiting, until it is heard again)
and drops a late echo. With no companion the plant runs free, flying u_b alone. The wait polls
first (``lockstep_spin_s``, with a CPU to spare: :mod:`mavaug.mavlink.links.spin`), no wake-up.

Real time (:class:`RealtimeClock`): tick k is published at wall time t_start + k dt and advanced
at t_start + (k+1) dt with the newest u_a whose echo is no older than ``ua_timeout_s`` (vehicle
time), else 0. The plant never waits for the companion; a companion that answers within the
period gets exactly the lockstep loop. A tick that overruns by more than ``max_lag_s`` re-bases
the schedule (counted).

The parameters are those of :mod:`mavaug.mavlink.codec.params` (docs/MAVLINK.md, SITL parameters).
"""

from __future__ import annotations

import signal
import sys
from time import time as wall_time

from mavaug.mavlink.codec.gate import SourceGate
from mavaug.mavlink.links.base import monotonic
from mavaug.mavlink.links.connect import Poller
from mavaug.mavlink.links.udp import UdpLink
from mavaug.mavlink.links.spin import Spinner
from mavaug.mavlink.links.budget import TelemetryBudget
from mavaug.mavlink.codec.stream_framer import split_frames
from mavaug.mavlink.logs.tlog import log_status
from sitl_plant.session import (EVERYONE, TICK_COLUMNS, EndpointConfig, EndpointStats, Others,
                                PlantSession)

__all__ = ["LockstepClock", "PlantEndpoint", "RealtimeClock"]


def _closed(link, addr) -> bool:
    """``addr``'s connection on the stream ``link`` has closed (a datagram link has none)."""
    return hasattr(link, "use_drops") and addr not in link.peers()


def _good_frames(dec) -> int:
    """Frames the decoder accepted, validly ignored, or found signed with the key (a genuine peer
    whose timestamps a restarted vehicle still refuses is not a garbage source): the count whose
    growth over a datagram makes it good to the source gate."""
    ver = dec.verifier
    return dec.accepted + dec.ignored + (ver.authentic if ver is not None else 0)


class LockstepClock:
    """After publishing a tick, wait (bounded, wall) for the live companion's echo of it: first
    by polling the UDP sockets for up to ``lockstep_spin_s`` (no sleep, so no wake-up on the
    tick's critical path; with two or more CPUs only), then in select."""

    def __init__(self, ep: PlantEndpoint):
        self.ep = ep
        udp = all(type(ln) is UdpLink for ln in ep.links)
        self.spinner = Spinner(ep.cfg.lockstep_spin_s if udp else 0.0)

    def start(self, now: float, tick: int) -> None:
        """Nothing to set: lockstep does not pace by wall time.

        Parameters
        ----------
        now : float
            Monotonic time, s.
        tick : int
            The tick about to be flown.
        """

    def wait(self, t0: float, tick: int) -> float:
        """Wait for tick ``tick``, published at ``t0``; returns when the work resumed.

        Parameters
        ----------
        t0 : float
            When the tick was published, monotonic s.
        tick : int
            The tick.

        Returns
        -------
        float
            Monotonic time when the wait ended, s (``t0`` without a live companion).
        """
        ep, s = self.ep, self.ep.session
        if not s.companion_live():
            ep._drain()        # a companion coming back; while live, the wait drains
        if not s.companion_live():
            return t0
        deadline = t0 + s.cfg.lockstep_timeout_s
        now = monotonic()
        busy = now - t0
        until = self.spinner.window(now)
        if until > now:   # poll first: one datagram a link in turn, as _drain
            until = min(until, deadline)
            links, handle = ep.links, ep._handle_datagram
            last = until if len(links) == 1 else 0.0   # one link: poll it; several: a try each
            while not s.echo_ready and not ep._stop and now < until:
                for ln in links:
                    got = ln.recv_polling(last)
                    if got is not None:
                        handle(ln, *got)
                now = monotonic()
            self.spinner.outcome(s.echo_ready)
        poller = ep.poller
        while not s.echo_ready and not ep._stop:   # SIGINT ends the wait, not the timeout
            left = deadline - monotonic()
            if left <= 0.0:
                break
            ready = poller.wait(min(left, 0.1))  # select resumes after a signal (PEP 475)
            if ready:
                ep._drain(ready, until_echo=True, deadline=deadline)
        s.add_busy(busy)
        return monotonic()


class RealtimeClock:
    """Pace ticks by wall time: tick k ends at t_start + (k+1) dt, serving links meanwhile."""

    def __init__(self, ep: PlantEndpoint):
        self.ep = ep
        self.dt_s = ep.plant.dt_s
        self.start(monotonic(), 0)

    def start(self, now: float, tick: int) -> None:
        """Pace from ``tick`` on, starting at ``now``.

        Parameters
        ----------
        now : float
            Monotonic time, s.
        tick : int
            The tick about to be flown.
        """
        self._start, self._tick0 = now, tick

    def wait(self, t0: float, tick: int) -> float:
        """Serve the links until tick ``tick``'s end in wall time; count an overrun if late.

        Parameters
        ----------
        t0 : float
            When the tick's work started, monotonic s.
        tick : int
            The tick.

        Returns
        -------
        float
            Monotonic time when the wait ended, s.
        """
        ep, s = self.ep, self.ep.session
        deadline = self._start + (tick - self._tick0 + 1) * self.dt_s
        s.add_busy(monotonic() - t0)
        while True:
            ep._drain(deadline=deadline)
            left = deadline - monotonic()
            if left <= 0.0:
                break
            ep.poller.wait(left)
        resumed = monotonic()
        if resumed - deadline > s.cfg.max_lag_s:
            s.stats.overruns += 1
            self.start(resumed, tick + 1)
        return resumed


class PlantEndpoint:
    """Run ``plant`` over MAVLink on ``links``.

    Parameters
    ----------
    plant : sitl_plant.sim.Plant
        The vehicle.
    links : list of mavaug.mavlink.links.udp.UdpLink
        Where to publish and listen (``--out`` URLs).
    config : EndpointConfig
        Mode and timeouts.
    tlog : mavaug.mavlink.logs.tlog.TlogWriter, optional
        Every frame sent (relayed ones too) and every whole frame with a good CRC received,
        decoded or not.
    csv : mavaug.mavlink.logs.tlog.CsvWriter, optional
        One row per tick (:data:`CSV_COLUMNS`): the same signals as the in-process engine records
        (the true attitude at t_k, before the step), plus whether a u_a was applied and the
        vehicle time its echo named (-1: none).
    log : callable(str), optional
        Where messages go (default: stderr).
    can_bus : sitl_plant.can_bus.CanEscBus, optional
        Serviced once per tick, after the plant advanced.
    signing : mavaug.mavlink.codec.signing.Signing, optional
        Sign every frame sent; accept only frames signed with the same key (unsigned, MAVLink 1,
        wrong-key and replayed frames are dropped and counted before any logic sees them, so an
        unsigned HEARTBEAT never marks the companion live and an unsigned u_a never flies).
    """

    CSV_COLUMNS = TICK_COLUMNS
    #: datagrams one drain serves at most (all links together); with the decoder's frame budget
    #: per datagram this bounds the work a flood can put into one tick
    max_datagrams_per_drain = 256

    def __init__(self, plant, links, config: EndpointConfig | None = None, tlog=None, csv=None,
                 log=None, can_bus=None, signing=None):
        self.plant = plant
        self.signing = signing
        self.can_bus = can_bus
        self.links = list(links)
        self.tlog = tlog
        self.csv = csv
        self.log = log or (lambda s: print(s, file=sys.stderr, flush=True))
        self.session = PlantSession(plant, config, signing=signing, log=self.log)
        self.cfg = self.session.cfg
        self.stats = self.session.stats
        self.poller = Poller(self.links)
        for ln in self.links:
            if hasattr(ln, "use_drops"):   # a stream link: its framer's garbage is counted too
                ln.use_drops(self.session.dec.drops)
            if hasattr(ln, "greet"):       # a TCP server: every new client hears us at once
                ln.greet = self.session.hello
        #: the stream links' counters (bytes, TCP slot refusals), live, in --stats-json
        self.stats.links = {ln.url: ln.stats for ln in self.links if hasattr(ln, "use_drops")}
        #: links with a capacity (serial, pty): the telemetry that does not fit is sent less
        self.budgets = {ln: TelemetryBudget(ln.capacity_bytes_s) for ln in self.links
                        if getattr(ln, "capacity_bytes_s", None)}
        #: sources that send nothing but garbage are turned away before the decoder
        self.gate = SourceGate()
        self._stop = False
        self._rx_log: list = []   # (wall time, datagram) received, for the tlog
        self._row = None          # the CSV row of the tick flown last, written after the next send
        self.clock = LockstepClock(self) if self.cfg.lockstep else RealtimeClock(self)

    # ------------------------------------------------------------------------------------------
    # the session's parameters, for callers and tests

    @property
    def params(self) -> list:
        """The served parameters (:class:`sitl_plant.vehicle_params.BoundParam`), in order."""
        return self.session.params.params

    def param(self, name: str) -> float:
        """The current value of parameter ``name``.

        Parameters
        ----------
        name : str
            A parameter of the vehicle (sitl_plant/vehicle_params.py).

        Returns
        -------
        float
            Its value, in its unit.
        """
        return self.session.param(name)

    def set_param(self, name: str, value: float) -> str | None:
        """Set ``name``; returns None when accepted, else why it was rejected (fits a
        STATUSTEXT).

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
        return self.session.set_param(name, value)

    # ------------------------------------------------------------------------------------------
    # I/O

    def _execute(self, sends, now) -> None:
        """Put the session's :class:`~sitl_plant.session.Send` list on the wire, in order. The
        tlog gets the frames that went out on at least one link (a link with a byte budget may
        leave out telemetry; a stream link's full TX queue drops a whole write)."""
        tlog = self.tlog
        budgets = self.budgets
        for to, frames, relayed in sends:
            data = b"".join(frames)
            logged = ()
            if to is EVERYONE:
                for ln in self.links:
                    b = budgets.get(ln) if budgets else None
                    if b is None:
                        if ln.send(data, now):
                            logged = frames
                        continue
                    sel = b.select(frames, now)
                    if ln.send(b"".join(sel), now) and logged is not frames:
                        logged = sel if not logged else [f for f in frames
                                                         if f in logged or f in sel]
            elif type(to) is Others:
                from_link, from_addr = to.peer
                for ln in self.links:
                    for a in ln.peers():
                        if ln is from_link and a == from_addr:
                            continue
                        if ln.sendto(data, a):
                            logged = frames
                        if relayed:
                            self.stats.forwarded += 1
            else:
                b = budgets.get(to[0]) if budgets else None
                if b is not None and not relayed:    # a byte budget: the tick's telemetry
                    sel = b.select(frames, now)      # may be thinned, as for EVERYONE
                    if to[0].sendto(b"".join(sel), to[1]):
                        logged = sel
                else:
                    if to[0].sendto(data, to[1]):
                        logged = frames
                    if b is not None:
                        b.charge(len(data), now)
                if relayed:
                    self.stats.forwarded += 1
            if tlog is not None and logged:
                if self._rx_log:
                    self._log_rx()
                tlog.write_many(logged)

    def _drain(self, links=None, until_echo: bool = False, deadline: float | None = None) -> None:
        """Serve what waits on ``links`` (default all), one datagram a link in turn, so a flood
        on one port never starves another. Bounded: at most :attr:`max_datagrams_per_drain`
        datagrams, and none started after ``deadline`` (monotonic s); what is left waits for the
        next drain (or the kernel drops it), and the tick keeps its schedule. With
        ``until_echo``, stop as soon as the current tick's u_a has arrived."""
        s = self.session
        live = list(self.links if links is None else links)
        budget = self.max_datagrams_per_drain
        while live:
            for ln in tuple(live):
                got = ln.recv(0.0)
                if got is None:
                    live.remove(ln)
                    continue
                self._handle_datagram(ln, *got)
                budget -= 1
                if until_echo and s.echo_ready:
                    return
            if live and (budget <= 0 or (deadline is not None and monotonic() >= deadline)):
                self.stats.drain_cut += 1
                return

    def _handle_datagram(self, link, data, addr) -> None:
        s = self.session
        gate, dec = self.gate, s.dec
        now = monotonic()
        if not gate.admit(addr, now):
            return
        seen = _good_frames(dec)
        if self.tlog is not None:  # a complete record, decoded or not: written after the next
            self._rx_log.append((wall_time(), data))   # send (_log_rx), in the same order
        items = s.decode(data)
        gate.report(addr, _good_frames(dec) != seen, now)
        if not items:
            return
        if s.is_companion_frame(items):  # a TCP server keeps a slot for the companion
            nc = getattr(link, "note_companion", None)
            if nc is not None:
                nc(addr)
            held = s.holder
            if held is not None and held != (link, addr) and _closed(*held):
                s.release_holder("its connection closed")
        if link.note_peer(addr, now):  # a new peer on a bound port: introduce ourselves at once
            hello = s.hello()
            if link.sendto(hello, addr) and self.tlog is not None:
                self._log_rx()
                self.tlog.write_many([hello])
        sends = s.on_samples((link, addr), items, now)
        if sends:
            self._execute(sends, now)

    def _log_rx(self) -> None:
        """The datagrams received since the last tlog write, each frame stamped when it came."""
        if self._rx_log:
            tlog = self.tlog
            for t, data in self._rx_log:
                tlog.write_many(split_frames(data), t)
            self._rx_log.clear()

    def _companion_live(self) -> bool:
        return self.session.companion_live()

    # ------------------------------------------------------------------------------------------
    # the loop

    def stop(self, *_args) -> None:
        """Ask the loop to finish after the current tick (safe from a signal handler).

        Parameters
        ----------
        *_args
            A signal handler's (signum, frame), ignored.
        """
        self._stop = True

    def install_signal_handlers(self) -> None:
        """SIGINT and SIGTERM call :meth:`stop`: the run ends after its tick, logs closed."""
        signal.signal(signal.SIGINT, self.stop)
        signal.signal(signal.SIGTERM, self.stop)

    def wait_for_companion(self, timeout_s: float) -> bool:
        """Before tick 0: publish heartbeats and serve requests until a companion heartbeat.

        Parameters
        ----------
        timeout_s : float
            The wall-clock wait, s.

        Returns
        -------
        bool
            A companion was heard in time (False also after :meth:`stop`).
        """
        s = self.session
        end = monotonic() + timeout_s
        while not self._stop:
            now = monotonic()
            if s.companion_live():
                return True
            if now >= end:
                return False
            hb = s.periodic(now)
            if hb:
                self._execute([(EVERYONE, hb, False)], now)
            ready = self.poller.wait(min(end - now, max(0.0, s.next_heartbeat_s - now), 0.05))
            if ready:
                self._drain(ready)
            self._log_rx()
            for w in (self.tlog, self.csv):  # idle: what the logs hold goes out within flush_s
                if w is not None:
                    w.poll()
        return False

    def run(self) -> EndpointStats:
        """Run until ``duration_s`` of vehicle time, or :meth:`stop`; at the end of
        ``duration_s`` every peer is told (:meth:`sitl_plant.session.PlantSession.ended`).

        Returns
        -------
        EndpointStats
            The counters: ticks, wall time (s), u_a applied and timed out, lockstep misses,
            overruns, parameter sets, drops.
        """
        cfg, plant, st = self.cfg, self.plant, self.stats
        if cfg.wait_companion_s > 0:
            if not self.wait_for_companion(cfg.wait_companion_s):
                self.log(f"sitl-plant: no companion within {cfg.wait_companion_s:g} s; "
                         "flying the baseline alone")
        n_end = None if cfg.duration_s is None else int(round(cfg.duration_s / plant.dt_s))
        t0 = monotonic()
        self.clock.start(t0, plant.tick)
        try:
            while not self._stop and (n_end is None or plant.tick < n_end):
                self._one_tick()
            if n_end is not None and plant.tick >= n_end:   # the normal end: say so
                self._execute([(EVERYONE, self.session.ended(), False)], monotonic())
        finally:
            st.wall_s = monotonic() - t0
            st.turned_away, st.sources_blocked = self.gate.turned_away, self.gate.blocks
            self._log_rx()
            if self._row is not None:
                self.csv.row(self._row)
                self._row = None
            for w in (self.tlog, self.csv):
                if w is not None:
                    w.flush()
        return st

    def _one_tick(self) -> None:
        s = self.session
        now = monotonic()
        tick = self.plant.tick
        self._execute(s.begin_tick(now), now)
        if self._row is not None:   # the last tick's row, off the path: after this tick went out
            self.csv.row(self._row)
            self._row = None
        resumed = self.clock.wait(now, tick)
        if self._stop and self.cfg.lockstep and s.companion_live() and not s.echo_ready:
            return   # stopped while waiting for the echo: the run ends before this tick, not
            # with a tick counted as a miss
        res = s.end_tick(resumed, with_row=self.csv is not None)
        if self.can_bus is not None:
            self.can_bus.service()
        self._row = res.row
        s.add_busy(monotonic() - resumed)

    def summary(self) -> str:
        """The run's one line: mode, ticks, vehicle and wall time, the counters, each link.

        Returns
        -------
        str
            The line (s, ticks/s).
        """
        s = self.stats
        rate = s.ticks / s.wall_s if s.wall_s > 0 else 0.0
        drops = ", ".join(f"{k} {v}" for k, v in sorted(s.drops.items()) if v) or "none"
        mode = "lockstep" if self.cfg.lockstep else "realtime"
        return (f"sitl-plant: {mode}: {s.ticks} ticks ({self.plant.time_s:.3f} s vehicle time) in "
                f"{s.wall_s:.3f} s wall ({rate:.0f} ticks/s); u_a applied on {s.ua_applied_ticks}"
                f" ticks; lockstep misses {s.lockstep_misses}; u_a timeouts {s.ua_timeout_ticks}; "
                f"late u_a {s.late_u_a}; overruns {s.overruns}; PARAM_SET {s.param_sets} "
                f"(rejected {s.param_rejected}); drops: {drops}"
                + (f"; {lst}" if (lst := log_status(self.tlog, self.csv)) else "")
                + "".join(f"; {ln.url}: {ln.rate_text()}"
                          + (f", sent {b.text()}" if (b := self.budgets.get(ln)) else "")
                          for ln in self.links if hasattr(ln, "rate_text")))

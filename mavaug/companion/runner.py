"""The companion's runner: the link, the clock, the logs and the loop around the session.

:class:`Companion` owns the I/O: the :class:`~mavaug.mavlink.links.udp.UdpLink`, the tlog and
the tick CSV, the status lines, the signal handlers and :meth:`Companion.connect` (the
heartbeat wait and the parameter reads, with the session's decoder,
:func:`~mavaug.companion.session.companion_decoder`, before the session exists). The protocol,
and the decoding of each datagram, are :class:`~mavaug.companion.session.CompanionSession`'s.
The loop::

    poll the session (timers), send what it returns, print its status and notes
    wait on the socket (lockstep: poll it first, mavaug.mavlink.links.spin), until the next timer
    log the datagram, hand it to the session, send what it returns

The receive-to-send latency runs from the return of ``recvfrom`` to the call of ``sendto`` of
the tick's answer.
"""

from __future__ import annotations

import select
import signal

from mavaug.companion.frames import heartbeat
from mavaug.companion.console import Console
from mavaug.companion.stats import CompanionStats, percentile
from mavaug.companion.status import status_line
from mavaug.companion.ticklog import Recorder, csv_columns
from mavaug.companion.vehicle_info import (CONNECT_PARAMS, PARAM_PLAUSIBLE, RATE_TOLERANCE,
                                           VehicleInfo, vehicle_from_params)
from mavaug.companion.session import CompanionSession, Outgoing, companion_decoder
from mavaug.companion.timing import MIN_STEPS, median_period_us
from mavaug.config import LawFile, VehicleConfig
from mavaug.mavlink import codec
from mavaug.mavlink.links.base import monotonic, monotonic_ns
from mavaug.mavlink.links.udp import UdpLink
from mavaug.mavlink.links.spin import Spinner
from mavaug.mavlink.codec.stream_framer import split_frames
from mavaug.mavlink.logs.tlog import CsvWriter, TlogWriter, check_writable, log_status


class VehicleNotFound(TimeoutError):
    """No heartbeat from the vehicle within the timeout."""


class Interrupted(Exception):
    """A stop was requested (Ctrl-C / SIGTERM) before the vehicle was found."""


class Companion:
    """The runtime around one :class:`~mavaug.augmenter.Augmenter`.

    Parameters
    ----------
    link : UdpLink or a stream link
        Towards the vehicle (``udp:`` binds and answers the vehicle; ``udpout:`` aims at it;
        ``tcp:``, ``tcpin:`` and ``serial:`` are the byte-stream links of
        :func:`mavaug.mavlink.links.connect.open_link`, whose framing drops count with the
        decoder's).
    law_file : LawFile
        Law and augmenter settings.
    vehicle : VehicleConfig
        The nominal vehicle the law is built for; its torque limits are replaced by the
        vehicle's published TRQ_LIM_* at connect.
    engaged : bool
        Start engaged (ramping in) or not.
    tlog_path, csv_path : str, optional
        Logs: every frame in and out, decoded or not (any whole frame with a good CRC); one
        CSV row per tick (flushed every 0.2 s).
    out : callable(str)
        Where status lines and messages go (default: stdout through a
        :class:`~mavaug.companion.console.Console`: on a terminal the status line is redrawn
        in place, piped it is one line per period).
    record : bool
        Keep per-tick records in :attr:`recorder`.
    signing : mavaug.mavlink.codec.signing.Signing, optional
        Sign every frame sent, and accept only frames signed with the same key (docs/MAVLINK.md
        "Signing").
    """

    def __init__(self, link: UdpLink, law_file: LawFile, vehicle: VehicleConfig,
                 engaged: bool = True, tlog_path=None, csv_path=None, out=None,
                 status_period_s: float = 1.0, estimates_hz: float = 50.0,
                 lockstep_stale_s: float = 1.0, record: bool = False, quiet: bool = False,
                 esc_listener=None, signing=None, lockstep_spin_s: float = 0.0005,
                 law_check=None):
        self.link = link
        #: ``law_check(law_file, vehicle) -> [lines]``: the preflight, run again when the law is
        #: rebuilt for a measured rate (None: no check; the CLI passes the analysis's)
        self.law_check = law_check
        self.signing = signing
        #: optional DroneCAN ESC listener (mavaug.can.EscBusListener): per-motor d_hat
        self.esc = esc_listener
        self.law_file = law_file
        self.vehicle = vehicle
        self.start_engaged = engaged
        #: stdout, when no ``out`` is given: status lines in place on a terminal
        self.console = Console() if out is None else None
        self.out = out or self.console.message
        self._status_out = out or self.console.status
        self.quiet = quiet
        self.status_period_s = status_period_s
        self.estimates_hz = estimates_hz
        self.lockstep_stale_s = lockstep_stale_s
        self.lockstep_spin_s = lockstep_spin_s  # lockstep on UDP: poll this long, then select
        self.enc = codec.Encoder(*codec.COMPANION, signer=signing.signer if signing else None)
        # the session's decoder (its wanted list is the session's); connect reads with it too.
        # ATTITUDE only to log and show it, ATTITUDE_TARGET only to show it
        self.dec = companion_decoder(signing, attitude=bool(csv_path) or record or not quiet,
                                     reference=not quiet)
        self.stats = CompanionStats(drops=self.dec.drops)
        if hasattr(link, "use_drops"):  # a stream link: stream_resync / stream_overflow bytes
            link.use_drops(self.dec.drops)
        # a log that cannot be written is an error now; one that fails later stops, not control
        self.tlog = TlogWriter(tlog_path, on_error=self._log_failed) if tlog_path else None
        if csv_path:
            check_writable(csv_path)  # its columns are known at connect, its path now
        self.csv = None
        self._csv_path = csv_path
        self.recorder = Recorder() if record else None
        #: the protocol session, from connect() on
        self.session: CompanionSession | None = None
        self._info: VehicleInfo | None = None
        self._stop_requested = False
        self._params: dict = {}
        self._implausible: dict = {}    # name -> the last implausible value read at connect
        self._stamps: list = []         # the ticks' time_usec seen while connecting

    @property
    def info(self) -> VehicleInfo | None:
        """The vehicle found at connect (its address follows a vehicle that moved)."""
        return self.session.info if self.session is not None else self._info

    @property
    def aug(self):
        """The augmenter (from connect() on; a vehicle restart replaces it)."""
        return self.session.aug if self.session is not None else None

    @property
    def vehicle_status(self) -> codec.SysStatus | None:
        """The vehicle's last SYS_STATUS."""
        return self.session.vehicle_status if self.session is not None else None

    # ------------------------------------------------------------------------------------------
    # sending and logging

    def _emit(self, items) -> None:
        link, tlog = self.link, self.tlog
        for o in items:
            frames = o.frames
            data = frames[0] if len(frames) == 1 else b"".join(frames)
            sent = link.send(data) if o.to is None else link.sendto(data, o.to)
            if sent and tlog is not None:  # every frame sent (o.log aside: a complete record)
                tlog.write_many(frames)

    def _log_rx(self, data) -> None:
        if self.tlog is not None:  # every frame received, decoded or not
            self.tlog.write_many(split_frames(data))

    def _log_failed(self, msg: str) -> None:
        self.out(f"mavaug: {msg}")  # shown even with --quiet: the run goes on without that log

    def _print_notes(self) -> None:
        notes = self.session.notes
        for line in notes:
            self.out(line)
        notes.clear()

    # ------------------------------------------------------------------------------------------
    # connect

    def connect(self, timeout_s: float = 10.0) -> VehicleInfo:
        """Wait for the vehicle's HEARTBEAT, read its torque limits and mode, measure its tick
        period from the ticks that come meanwhile; build the session.

        Parameters
        ----------
        timeout_s : float
            The wait, s.

        Returns
        -------
        VehicleInfo
            Its address, torque limits (N m), mode, lockstep and control rate (Hz).

        Raises
        ------
        VehicleNotFound
            No heartbeat from sysid 1 / compid 1 within ``timeout_s``.
        Interrupted
            A stop was requested before the vehicle was found.
        """
        end = monotonic() + timeout_s
        addr = None
        next_hb = 0.0
        while addr is None:
            now = monotonic()
            if self._stop_requested:
                raise Interrupted("stopped before the vehicle was found")
            if now >= end:
                raise VehicleNotFound(
                    f"no HEARTBEAT from the vehicle (sysid {codec.PLANT[0]}, "
                    f"compid {codec.PLANT[1]}) on "
                    f"{self.link.url} within {timeout_s:g} s: is sitl-plant (or the autopilot) "
                    f"running and sending to this address?")
            if not self.link.endpoint.binds and now >= next_hb:
                # udpout: let it learn our address
                self._emit([Outgoing((heartbeat(self.enc, active=False),), None)])
                next_hb = now + 1.0
            got = self.link.recv(min(0.2, end - now))
            if got is None:
                continue
            self._log_rx(got[0])
            items = self.dec.decode(got[0], with_frames=True)
            for ev, _ in items:
                if type(ev) is codec.Heartbeat and (ev.sysid, ev.compid) == codec.PLANT:
                    addr = got[1]
        self.link.note_peer(addr)
        got_params = self._fetch_params(addr, CONNECT_PARAMS,
                                        timeout_s=min(3.0, max(1.0, end - monotonic())))
        self._more_stamps(min(0.2, max(0.0, end - monotonic())))
        info, self.vehicle, notes = vehicle_from_params(
            addr, got_params, self.vehicle, implausible=self._implausible,
            tick_period_us=median_period_us(self._stamps))
        for line in notes:
            self.out(line)
        self._info = info
        self.session = CompanionSession(
            info, self.law_file, self.vehicle, self.enc, engaged=self.start_engaged,
            estimates_hz=self.estimates_hz, lockstep_stale_s=self.lockstep_stale_s,
            status_period_s=self.status_period_s,
            esc_status=self.esc.status if self.esc is not None else None, stats=self.stats,
            report_vehicle_text=not self.quiet, law_check=self.law_check, decoder=self.dec)
        if self._stop_requested:  # asked while the parameters were read
            self.session.request_stop()
        self.dec.reset_time()
        if self._csv_path:
            self.csv = CsvWriter(self._csv_path, self.csv_columns(), on_error=self._log_failed)
        return info

    def _fetch_params(self, addr, names, timeout_s: float) -> dict:
        want = set(names)
        got: dict = {}
        end = monotonic() + timeout_s
        next_req = 0.0
        while want - set(got) and monotonic() < end:
            now = monotonic()
            if now >= next_req:
                self._emit([Outgoing(tuple(self.enc.param_request_read(codec.PLANT, n)
                                           for n in want - set(got)), addr)])
                next_req = now + 0.3
            r = self.link.recv(min(0.05, max(0.0, end - now)))
            if r is None:
                continue
            self._log_rx(r[0])
            items = self.dec.decode(r[0], with_frames=True)
            for ev, _ in items:
                if type(ev) is codec.ParamValue and (ev.sysid, ev.compid) == codec.PLANT:
                    ok = PARAM_PLAUSIBLE.get(ev.param_id)
                    if ok is not None and not ok(ev.value):
                        # a value no vehicle has (a forged or corrupt PARAM_VALUE, an INT32
                        # encoded bytewise): keep waiting; said at connect if none comes
                        self.dec.drops["implausible_param"] += 1
                        self._implausible[ev.param_id] = ev.value
                        continue
                    got[ev.param_id] = ev.value
                elif type(ev) is codec.Imu and (ev.sysid, ev.compid) == codec.PLANT:
                    self._stamps.append(ev.time_usec)
        self._params.update(got)
        return got

    def _more_stamps(self, timeout_s: float) -> None:
        """Ticks are coming but too few were seen to measure the period: read up to
        ``timeout_s`` more of them (they are not acted on; the run skips what queued up)."""
        end = monotonic() + timeout_s
        stamps = self._stamps
        while stamps and len(stamps) < MIN_STEPS + 3 and (now := monotonic()) < end:
            r = self.link.recv(min(0.05, end - now))
            if r is None:
                return       # the vehicle stopped sending (it streams to an ACTIVE companion)
            self._log_rx(r[0])
            for ev, _ in self.dec.decode(r[0], with_frames=True):
                if type(ev) is codec.Imu and (ev.sysid, ev.compid) == codec.PLANT:
                    stamps.append(ev.time_usec)

    def csv_columns(self) -> list:
        """The columns of the tick CSV (known from connect() on).

        Returns
        -------
        list of str
            The column names.
        """
        n_esc = len(self.esc.status()["d_hat_pct"]) if self.esc is not None else None
        return csv_columns(self.session.estimate_names(), n_esc)

    # ------------------------------------------------------------------------------------------
    # run

    def request_stop(self, *_args) -> None:
        """Disengage with the ramp and finish (safe from a signal handler).

        Parameters
        ----------
        *_args
            A signal handler's (signum, frame), ignored.
        """
        self._stop_requested = True
        if self.session is not None:
            self.session.request_stop()

    def install_signal_handlers(self) -> None:
        """SIGINT and SIGTERM call :meth:`request_stop`."""
        signal.signal(signal.SIGINT, self.request_stop)
        signal.signal(signal.SIGTERM, self.request_stop)

    def run(self, duration_s: float | None = None, until=None,
            vehicle_timeout_s: float | None = None) -> CompanionStats:
        """Serve ticks until ``duration_s`` of wall time, ``until()``, a stop request, or no
        tick for ``vehicle_timeout_s``; each turn the session's timers, the run's ends, the next
        datagram (:meth:`_wait_datagram`) and the session's answer, sent at once.

        Parameters
        ----------
        duration_s : float, optional
            Wall time to serve, s.
        until : callable, optional
            Polled a few times a second: True ends the run.
        vehicle_timeout_s : float, optional
            Vehicle silence that ends the run, s (``stats.vehicle_gone``; u_a has faded out).

        Returns
        -------
        CompanionStats
            The counters (also :attr:`stats`).
        """
        ses, link, tlog = self.session, self.link, self.tlog
        poll, receive, notes = ses.poll, ses.receive, ses.notes
        t_start = monotonic()
        end = None if duration_s is None else t_start + duration_s
        next_until = t_start + 0.2
        ahead = t_ahead = None    # real time: the datagram read behind the one in hand
        self._start_run(t_start)
        hist, win_lat = self.stats.latency_hist_us, self._win_lat
        extras = self.esc is not None or tlog is not None or self._want_log  # per answer
        while True:
            lockstep = ses.lockstep   # None: not known yet (probed; every tick answered)
            now = monotonic()
            waiting = ahead is not None
            if not waiting and now >= ses.stale_due_s:   # a due stale step reads what waits
                ahead = link.recv(0.0)
                if ahead is not None:
                    t_ahead, waiting = monotonic_ns(), True
            if self._turn_timers(poll(now, waiting)):
                win_lat = self._win_lat   # a status period ended: a new window
            if ses.done or (end is not None and now >= end):
                break
            if vehicle_timeout_s is not None and ses.silent_s(now) >= vehicle_timeout_s:
                self.stats.vehicle_gone = True
                break
            if until is not None and now >= next_until:
                next_until = now + 0.2
                if until():
                    break
            if ahead is not None:   # what is already waiting is never stale
                got, t_rx, ahead = ahead, t_ahead, None
            else:
                if (got := self._wait_datagram(now, lockstep)) is None:
                    continue
                t_rx = monotonic_ns()
            data, addr = got
            newer = False
            if not lockstep:  # real time: answer only the newest tick (read one ahead)
                ahead = link.recv(0.0)
                if ahead is not None:
                    t_ahead = monotonic_ns()
                    newer = ahead[1] == ses.info.addr
            if tlog is not None:
                tlog.write_many(split_frames(data))
            for o in receive(data, addr, t_rx * 1e-9, newer):
                if not o.answer:
                    self._emit((o,))
                    continue
                answer = o.frames[0]
                t_tx = monotonic_ns()  # the answer is ready: latency up to the send call
                sent = link.sendto(answer, o.to)
                lat_us = (t_tx - t_rx) / 1000.0
                hist[int(lat_us) if lat_us < 20000.0 else 20000] += 1
                win_lat.append(lat_us)
                if extras:
                    self._logged(answer, sent, lat_us)
            if notes:
                self._print_notes()
        self._finish_run(t_start, ahead)
        return self.stats

    def _turn_timers(self, sends) -> bool:
        """A turn's timers: what they return sent, a status line if a period ended (True then),
        the session's notes printed."""
        if sends:
            self._sent_by_timers(sends)
        ses, shown = self.session, False
        if ses.status is not None:
            self._show_status(ses.status)
            shown = True
        if ses.notes:
            self._print_notes()
        return shown

    def _logged(self, answer: bytes, sent: bool, latency_us: float) -> None:
        """An answer's records: the ESC listener polled at its tick, the .tlog, the CSV row."""
        if self.esc is not None:
            self.esc.poll(self.session.last_t_us * 1e-6)
        if self.tlog is not None and sent:
            self.tlog.write(answer)
        if self._want_log:
            self._log_tick(latency_us)

    def _start_run(self, t_start: float) -> None:
        """The loop's state, the backlog skipped, the session opened at ``t_start``.

        What queued up while connecting is old: ticks the vehicle has flown already. Stepping
        the augmenter through that backlog would ramp its gain on answers nobody applies (in
        lockstep the vehicle waits only for the current tick), and the first applied answer
        would then be a torque step. Start from the present: skip it, then say ACTIVE (a
        lockstep vehicle waits for that before it waits for our answers again)."""
        if self.session is None:
            raise RuntimeError("connect() first")
        link = self.link
        self._want_log = self.csv is not None or self.recorder is not None
        self._link_rate = getattr(link, "rate_text", None)  # a stream link's; a serial one
        self._slow_said = not getattr(link, "capacity_bytes_s", None)  # says when too slow
        self._win_lat = []        # the status period's latencies, us
        self._udp_fds = (link.fileno(),) if type(link) is UdpLink else None
        self._spin = Spinner(self.lockstep_spin_s if self._udp_fds is not None else 0.0)
        while (old := link.recv(0.0)) is not None:
            self.stats.backlog_skipped += 1
            self._log_rx(old[0])  # not acted on, but received: the tlog has it
        self._emit(self.session.open(t_start))

    def _wait_datagram(self, now: float, lockstep):
        """The next datagram ``(data, addr)``, or None within the session's ``wait_s``; in
        lockstep on UDP polled first for the spinner's window (no wake-up on the path:
        mavaug.mavlink.spin)."""
        link, wait_s = self.link, self.session.wait_s
        udp_fd = self._udp_fds if lockstep else None
        if udp_fd is None:
            return link.recv(wait_s)
        if (poll_end := self._spin.window(now)) > now:
            got = link.recv_polling(min(poll_end, now + wait_s))
            self._spin.outcome(got is not None)
            if got is not None:
                return got
        if not select.select(udp_fd, (), (), wait_s)[0]:
            return None
        return link.recv(0.0)

    def _sent_by_timers(self, sends) -> None:
        """Send what the session's timers returned; log a probe's held answer among them."""
        self._emit(sends)
        if self._want_log and any(o.answer for o in sends):
            self._log_tick(self.session.held_latency_us)

    def _show_status(self, status) -> None:
        """The status line of the period just ended (unless quiet); the logs flushed."""
        win_lat = self._win_lat
        win_lat.sort()
        if not self.quiet:
            line = status_line(status, percentile(win_lat, 50), percentile(win_lat, 99),
                               self.dec.drops, log_status(self.tlog, self.csv), self.esc)
            if self._link_rate is not None:  # a stream link: bytes/s against its capacity
                line += "  " + self._link_rate()
            self._status_out(line)
            slow = None if self._slow_said else self.link.too_slow(self._lost_ticks(status))
            if slow:  # once: the status lines go on showing the rate
                self._slow_said = True
                self.out(slow)
        self._win_lat = []
        for w in (self.tlog, self.csv):
            if w is not None:
                w.flush()

    def _lost_ticks(self, status) -> int:
        """The vehicle's ticks lost in the status period: the missed ones, or, where a link
        dropping whole ticks evenly makes the vehicle look slower than its SIM_RATE_HZ (the
        measured period then is the link's), the ticks that rate promised and did not come."""
        param_hz = self.session.info.rate_param_hz
        if status.missed or not param_hz or status.rate_hz >= (1.0 - RATE_TOLERANCE) * param_hz:
            return status.missed
        return int(round((param_hz - status.rate_hz) * self.status_period_s))

    def _log_tick(self, latency_us: float) -> None:
        """The tick answered last, with its latency: a CSV row, a record."""
        tick = self.session.last_tick()
        if self.csv is not None:
            self.csv.row(tick.csv_row(latency_us))
        if self.recorder is not None:
            self.recorder.add(tick)

    def _finish_run(self, t_start: float, ahead) -> None:
        """The run's wall time; the console's line ended, the logs flushed (``ahead``: a
        datagram read ahead, never handled, still received)."""
        self.stats.wall_s = monotonic() - t_start
        if self.console is not None:
            self.console.end()    # what is printed next starts on a line of its own
        if ahead is not None:
            self._log_rx(ahead[0])
        for w in (self.tlog, self.csv):
            if w is not None:
                w.flush()

    def close(self) -> None:
        """Close the logs, the link, the ESC listener and the signing state."""
        if self.console is not None:
            self.console.end()
        for w in (self.tlog, self.csv):
            if w is not None:
                w.close()
        self.link.close()
        if self.esc is not None:
            self.esc.close()
        if self.signing is not None:
            self.signing.close()  # the next run's signing timestamps start above this run's

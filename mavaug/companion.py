"""The companion runtime: link -> codec -> augmenter -> codec -> link, plus its logs.

One loop, event driven. Each datagram from the vehicle is decoded on its own
(:class:`mavaug.mavlink.codec.Decoder`); a *tick* is complete when HIGHRES_IMU (body rate) and
ACTUATOR_CONTROL_TARGET (u_b) with the same ``time_usec`` have arrived (the SITL sends both in one
datagram; a vehicle that splits them works too). For a complete tick::

    u_a = augmenter.step(time_usec / 1e6, omega, u_b)
    send SET_ACTUATOR_CONTROL_TARGET(time_usec echoed, u_a / torque limit)

so the answer to tick k leaves within one receive-to-send latency. Stale input (no fresh tick
for ``stale_s`` of wall time: the augmenter's ``stale_s`` in real time, ``lockstep_stale_s`` in
lockstep, where the plant owns time and only stops if it is gone) calls ``augmenter.step_stale``
at the nominal rate: adaptation freezes and u_a ramps to zero.

What the runtime publishes (to the vehicle, which forwards to ground stations): HEARTBEAT 1 Hz
(MAV_TYPE_ONBOARD_CONTROLLER), at ``estimates_hz`` of vehicle time DEBUG_VECT ``alpha1``,
``alpha2``, ``lam``, ``sigma``, ``omega_hat``, ``e``, ``u_a`` (N m) and NAMED_VALUE_FLOAT
``mvg_gain`` (engage ramp 0..1), ``mvg_eng`` (1 engaged), ``mvg_stale``, ``mvg_fault``.

Commands: COMMAND_LONG :data:`~mavaug.mavlink.codec.CMD_MAVAUG_ENGAGE` (param1 = 1 engage,
0 disengage; the augmenter ramps, no bump) is answered by COMMAND_ACK with result_param2 = 1
when now engaged, 0 when not, and a STATUSTEXT.

Stopping: :meth:`Companion.request_stop` (SIGINT / SIGTERM) disengages with the ramp, keeps
answering until u_a is 0 (or ``ramp_s`` + 1 s of wall time passed), flushes the logs and
returns; the CLI then exits 0.
"""

from __future__ import annotations

import dataclasses
import math
import signal
from collections import Counter
from dataclasses import dataclass, field

from mavaug.augmenter import Augmenter
from mavaug.config import LawFile, VehicleConfig
from mavaug.mavlink import codec as C
from mavaug.mavlink.codec import MSG as M
from mavaug.mavlink.link import UdpLink, monotonic, monotonic_ns
from mavaug.mavlink.tlog import CsvWriter, TlogWriter, check_writable, log_status

ESTIMATE_VECTS = ("alpha1", "alpha2", "lam", "sigma", "omega_hat", "e")
#: the vehicle parameters read at connect, and the values a vehicle can have (anything else is
#: dropped as ``implausible_param`` and the value still awaited; the codec already dropped
#: NaN / inf): torque limits in (0, 1000] N m, a lockstep flag 0 or 1, a rate in [1, 20000] Hz
PARAM_PLAUSIBLE = {
    **{n: (lambda v: 0.0 < v <= 1000.0) for n in C.TORQUE_LIMIT_PARAMS},
    "SIM_LOCKSTEP": lambda v: v in (0.0, 1.0),
    "SIM_RATE_HZ": lambda v: 1.0 <= v <= 20000.0,
}
_AXES = ("x", "y", "z")


class VehicleNotFound(TimeoutError):
    """No heartbeat from the vehicle within the timeout."""


class Interrupted(Exception):
    """A stop was requested (Ctrl-C / SIGTERM) before the vehicle was found."""


@dataclass(frozen=True)
class VehicleInfo:
    """What the companion learned about the vehicle at connect."""

    addr: tuple
    torque_limit_nm: tuple
    lockstep: bool
    rate_hz: float | None
    params_from_vehicle: bool


@dataclass
class CompanionStats:
    """Counters of one run (cumulative)."""

    ticks: int = 0
    duplicates: int = 0
    missed_ticks: int = 0
    stale_steps: int = 0
    stale_events: int = 0
    vehicle_restarts: int = 0
    #: datagrams queued while connecting, skipped at the start of the run
    backlog_skipped: int = 0
    commands: int = 0
    wall_s: float = 0.0
    latency_hist_us: list = field(default_factory=lambda: [0] * 20001)  # 1 us bins, last = more
    drops: Counter = field(default_factory=Counter)

    def latency_percentile_us(self, p: float) -> float:
        return _hist_percentile(self.latency_hist_us, p)

    def as_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k not in ("latency_hist_us", "drops")}
        d["drops"] = dict(self.drops)
        d["latency_p50_us"] = self.latency_percentile_us(50)
        d["latency_p99_us"] = self.latency_percentile_us(99)
        d["ticks_per_s"] = self.ticks / self.wall_s if self.wall_s > 0 else 0.0
        return d


def _hist_percentile(hist, p) -> float:
    total = sum(hist)
    if total == 0:
        return float("nan")
    want = p / 100.0 * total
    acc = 0
    for us, n in enumerate(hist):
        acc += n
        if acc >= want:
            return float(us)
    return float(len(hist) - 1)


def _percentile(sorted_vals, p) -> float:
    if not sorted_vals:
        return float("nan")
    k = min(len(sorted_vals) - 1, max(0, int(math.ceil(p / 100.0 * len(sorted_vals))) - 1))
    return sorted_vals[k]


class Recorder:
    """Per-tick records kept in memory (for the demo and tests): lists of floats / tuples."""

    def __init__(self):
        self.time_usec, self.omega, self.u_b, self.u_a, self.euler = [], [], [], [], []
        self.gain, self.estimates = [], {}

    def add(self, t_us, omega, u_b, u_a, euler, gain, est):
        self.time_usec.append(t_us)
        self.omega.append(omega)
        self.u_b.append(u_b)
        self.u_a.append(u_a)
        self.euler.append(euler)
        self.gain.append(gain)
        for k, v in est.items():
            self.estimates.setdefault(k, []).append(v)


class Companion:
    """The runtime around one :class:`~mavaug.augmenter.Augmenter`.

    Parameters
    ----------
    link : UdpLink
        Towards the vehicle (``udp:`` binds and answers the vehicle; ``udpout:`` aims at it).
    law_file : LawFile
        Law and augmenter settings.
    vehicle : VehicleConfig
        The nominal vehicle the law is built for; its torque limits are replaced by the
        vehicle's published TRQ_LIM_* at connect.
    engaged : bool
        Start engaged (ramping in) or not.
    tlog_path, csv_path : str, optional
        Logs: every frame in and out; one CSV row per tick (flushed every 0.2 s).
    out : callable(str)
        Where status lines and messages go (default: stdout).
    record : bool
        Keep per-tick records in :attr:`recorder`.
    signing : mavaug.mavlink.signing.Signing, optional
        Sign every frame sent, and accept only frames signed with the same key (docs/MAVLINK.md
        "Signing").
    """

    def __init__(self, link: UdpLink, law_file: LawFile, vehicle: VehicleConfig,
                 engaged: bool = True, tlog_path=None, csv_path=None, out=None,
                 status_period_s: float = 1.0, estimates_hz: float = 50.0,
                 lockstep_stale_s: float = 1.0, record: bool = False, quiet: bool = False,
                 esc_listener=None, signing=None):
        self.link = link
        self.signing = signing
        #: optional DroneCAN ESC listener (mavaug.can.EscBusListener): per-motor d_hat
        self.esc = esc_listener
        self.law_file = law_file
        self.vehicle = vehicle
        self.start_engaged = engaged
        self.out = out or (lambda s: print(s, flush=True))
        self.quiet = quiet
        self.status_period_s = status_period_s
        self.estimates_hz = estimates_hz
        self.lockstep_stale_s = lockstep_stale_s
        self.enc = C.Encoder(*C.COMPANION, signer=signing.signer if signing else None)
        # ATTITUDE is decoded only to log it (the law needs the rate and u_b alone)
        logging_attitude = bool(csv_path) or record
        self.dec = C.Decoder(C.companion_allow_list(ground=[(255, None), (245, None)]),
                             wanted=(M.MAVLINK_MSG_ID_HEARTBEAT, M.MAVLINK_MSG_ID_HIGHRES_IMU,
                                     *((M.MAVLINK_MSG_ID_ATTITUDE,) if logging_attitude else ()),
                                     M.MAVLINK_MSG_ID_ACTUATOR_CONTROL_TARGET,
                                     M.MAVLINK_MSG_ID_PARAM_VALUE, M.MAVLINK_MSG_ID_COMMAND_LONG,
                                     M.MAVLINK_MSG_ID_SYS_STATUS, M.MAVLINK_MSG_ID_STATUSTEXT),
                             verifier=signing.verifier if signing else None)
        self.stats = CompanionStats(drops=self.dec.drops)
        # a log that cannot be written is an error now; one that fails later stops, not control
        self.tlog = TlogWriter(tlog_path, on_error=self._log_failed) if tlog_path else None
        if csv_path:
            check_writable(csv_path)  # its columns are known at connect, its path now
        self.csv = None
        self._csv_path = csv_path
        self.recorder = Recorder() if record else None
        self.info: VehicleInfo | None = None
        self.aug: Augmenter | None = None
        self._stop_requested = False
        self._stopping_deadline = None
        self.vehicle_status: C.SysStatus | None = None
        self._params: dict = {}
        self._gcs: dict = {}             # ground stations heard directly: addr -> last heard

    # ------------------------------------------------------------------------------------------
    # helpers

    def _send(self, frames, addr=None) -> None:
        data = b"".join(frames)
        if addr is None:
            addr = self.info.addr if self.info else None
        if addr is None:
            self.link.send(data)
        else:
            self.link.sendto(data, addr)
        if self.tlog is not None:
            self.tlog.write_many(frames)

    def _heartbeat(self, active: bool = True) -> bytes:
        # MAV_STATE_BOOT while connecting, MAV_STATE_ACTIVE once it answers ticks: a lockstep
        # vehicle waits only for an active companion
        return self.enc.heartbeat(M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0,
                                  M.MAV_STATE_ACTIVE if active else M.MAV_STATE_BOOT)

    def _log_rx(self, items) -> None:
        if self.tlog is not None and items:
            self.tlog.write_many([f for _, f in items])

    def _log_failed(self, msg: str) -> None:
        self.out(f"mavaug: {msg}")  # shown even with --quiet: the run goes on without that log

    # ------------------------------------------------------------------------------------------
    # connect

    def connect(self, timeout_s: float = 10.0) -> VehicleInfo:
        """Wait for the vehicle's HEARTBEAT, read its torque limits and mode; build the augmenter.

        Raises
        ------
        VehicleNotFound
            No heartbeat from sysid 1 / compid 1 within ``timeout_s``.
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
                    f"no HEARTBEAT from the vehicle (sysid {C.PLANT[0]}, compid {C.PLANT[1]}) on "
                    f"{self.link.url} within {timeout_s:g} s: is sitl-plant (or the autopilot) "
                    f"running and sending to this address?")
            if not self.link.endpoint.binds and now >= next_hb:
                self._send([self._heartbeat(active=False)])  # udpout: let it learn our address
                next_hb = now + 1.0
            got = self.link.recv(min(0.2, end - now))
            if got is None:
                continue
            items = self.dec.decode(got[0], with_frames=True)
            self._log_rx(items)
            for ev, _ in items:
                if type(ev) is C.Heartbeat and (ev.sysid, ev.compid) == C.PLANT:
                    addr = got[1]
        self.link.note_peer(addr)
        names = list(C.TORQUE_LIMIT_PARAMS) + ["SIM_LOCKSTEP", "SIM_RATE_HZ"]
        got_params = self._fetch_params(addr, names, timeout_s=min(3.0, max(1.0, end - monotonic())))
        lim = tuple(got_params.get(n) for n in C.TORQUE_LIMIT_PARAMS)
        from_vehicle = all(v is not None and v > 0 for v in lim)
        if not from_vehicle:
            lim = tuple(self.vehicle.torque_limit_nm)
            self.out(f"mavaug: warning: the vehicle did not report {', '.join(C.TORQUE_LIMIT_PARAMS)}"
                     f"; normalising with the config's torque limits {lim}")
        elif any(abs(a - b) > 1e-6 * max(1.0, b) for a, b in zip(lim, self.vehicle.torque_limit_nm)):
            self.out(f"mavaug: note: vehicle torque limits {lim} N m differ from the config's "
                     f"{tuple(self.vehicle.torque_limit_nm)}; using the vehicle's")
        lockstep = bool(got_params.get("SIM_LOCKSTEP") or 0.0)
        rate = got_params.get("SIM_RATE_HZ")
        veh = dataclasses.replace(self.vehicle, torque_limit_nm=tuple(float(x) for x in lim))
        if rate and abs(rate - veh.control_rate_hz) > 1e-6:
            # the law's nominal dt follows the vehicle; physics rate kept an integer multiple
            veh = dataclasses.replace(veh, control_rate_hz=float(rate), physics_rate_hz=float(rate))
        self.vehicle = veh
        self.info = VehicleInfo(addr, tuple(float(x) for x in lim), lockstep, rate, from_vehicle)
        self.aug = Augmenter(self.law_file, veh, engaged=self.start_engaged)
        self.dec.reset_time()
        if self._csv_path:
            self.csv = CsvWriter(self._csv_path, self.csv_columns(), on_error=self._log_failed)
        return self.info

    def _fetch_params(self, addr, names, timeout_s: float) -> dict:
        want = set(names)
        got: dict = {}
        end = monotonic() + timeout_s
        next_req = 0.0
        while want - set(got) and monotonic() < end:
            now = monotonic()
            if now >= next_req:
                self._send([self.enc.param_request_read(C.PLANT, n) for n in want - set(got)], addr)
                next_req = now + 0.3
            r = self.link.recv(min(0.05, max(0.0, end - now)))
            if r is None:
                continue
            items = self.dec.decode(r[0], with_frames=True)
            self._log_rx(items)
            for ev, _ in items:
                if type(ev) is C.ParamValue and (ev.sysid, ev.compid) == C.PLANT:
                    ok = PARAM_PLAUSIBLE.get(ev.param_id)
                    if ok is not None and not ok(ev.value):
                        # a value no vehicle has (a forged or corrupt PARAM_VALUE): keep waiting
                        self.dec.drops["implausible_param"] += 1
                        continue
                    got[ev.param_id] = ev.value
        self._params.update(got)
        return got

    def csv_columns(self) -> list:
        cols = ["time_usec", "t_s", "latency_us", "omega_x", "omega_y", "omega_z",
                "u_b_x_nm", "u_b_y_nm", "u_b_z_nm", "u_a_x_nm", "u_a_y_nm", "u_a_z_nm",
                "roll_rad", "pitch_rad", "yaw_rad", "engaged", "gain", "stale", "fault",
                "stale_events"]
        for name in self.aug.law.estimates(self.aug.state):
            cols += [f"{name}_{a}" for a in _AXES]
        if self.esc is not None:
            cols += [f"d_hat_{i + 1}_pct" for i in range(len(self.esc.status()["d_hat_pct"]))]
            cols += ["faulty_motor"]
        return cols

    # ------------------------------------------------------------------------------------------
    # run

    def request_stop(self, *_args) -> None:
        """Disengage with the ramp and finish (safe from a signal handler)."""
        self._stop_requested = True

    def install_signal_handlers(self) -> None:
        signal.signal(signal.SIGINT, self.request_stop)
        signal.signal(signal.SIGTERM, self.request_stop)

    def run(self, duration_s: float | None = None, until=None) -> CompanionStats:
        """Serve ticks until ``duration_s`` of wall time, ``until()`` is true, or a stop request.

        Parameters
        ----------
        duration_s : float, optional
            Wall seconds to run.
        until : callable() -> bool, optional
            Polled a few times a second; True ends the run (e.g. the SITL process exited).
        """
        if self.aug is None:
            raise RuntimeError("connect() first")
        aug, info, st, link, dec, enc = self.aug, self.info, self.stats, self.link, self.dec, self.enc
        lim = info.torque_limit_nm
        l0, l1, l2 = lim
        dt_nom = 1.0 / (info.rate_hz or self.vehicle.control_rate_hz)
        dt_us = dt_nom * 1e6
        stale_wall = self.lockstep_stale_s if info.lockstep else aug.cfg.stale_s
        est_every = max(1, int(round((1.0 / dt_nom) / self.estimates_hz))) if self.estimates_hz > 0 else 0
        want_est = self.csv is not None or self.recorder is not None
        law, csv, rec, esc = aug.law, self.csv, self.recorder, self.esc
        plant_addr = info.addr
        imu_type, act_type, att_type = C.Imu, C.ActuatorTarget, C.Attitude

        t_start = monotonic()
        end = None if duration_s is None else t_start + duration_s
        next_hb = t_start
        next_status = t_start + self.status_period_s
        next_until = t_start + 0.2
        last_fresh_wall = t_start
        last_t_us = None       # last tick answered
        last_answer = None
        pend_t = None          # tick being assembled
        pend_omega = pend_ub = None
        euler = (0.0, 0.0, 0.0)
        win_lat = []
        win_ticks = 0
        win_missed = 0
        win_start = t_start
        hist = st.latency_hist_us
        stale_next = None

        def stale_check(now):
            # -- stale input: nothing fresh for stale_wall. Called when the socket is empty,
            # and also after a datagram that completed no tick: a flood of junk (or of anything
            # but telemetry) must not hide that the telemetry stopped
            nonlocal stale_next
            if last_t_us is not None and now - last_fresh_wall >= stale_wall:
                if stale_next is None:
                    stale_next = now
                    st.stale_events += 1
                if now >= stale_next:
                    t_est = last_t_us * 1e-6 + (now - last_fresh_wall)
                    u = aug.step_stale(t_est)
                    st.stale_steps += 1
                    # echo the last tick seen: the vehicle drops it once older than its timeout
                    self._send([enc.set_actuator_control_target(
                        last_t_us, (_c1(u[0] / l0), _c1(u[1] / l1), _c1(u[2] / l2)))],
                        plant_addr)
                    stale_next = now + dt_nom

        inf = math.inf
        next_house = t_start
        # what queued up while connecting is old: ticks the vehicle has flown already. Stepping
        # the augmenter through that backlog would ramp its gain on answers nobody applies (in
        # lockstep the vehicle waits only for the current tick), and the first applied answer
        # would then be a torque step. Start from the present: skip it, then say ACTIVE (a
        # lockstep vehicle waits for that before it waits for our answers again).
        while link.recv(0.0) is not None:
            st.backlog_skipped += 1
        self._send([self._heartbeat()], plant_addr)
        while True:
            now = monotonic()
            # -- housekeeping (heartbeat, status line, flushes, end conditions) ----------------
            house = now >= next_house
            if house and now >= next_hb:
                hb = self._heartbeat()
                self._send([hb], plant_addr)
                for a in self._live_gcs(now):
                    link.sendto(hb, a)
                next_hb = now + 1.0
            if house and now >= next_status:
                win_lat.sort()
                span = now - win_start
                if not self.quiet:
                    self.out(self._status_line(win_ticks / span if span > 0 else 0.0,
                                               _percentile(win_lat, 50), _percentile(win_lat, 99),
                                               win_missed))
                win_lat, win_ticks, win_missed, win_start = [], 0, 0, now
                next_status = now + self.status_period_s
                for w in (self.tlog, self.csv):
                    if w is not None:
                        w.flush()
            if self._stop_requested and self._stopping_deadline is None:
                aug.disengage()
                self._stopping_deadline = now + aug.cfg.ramp_s + 1.0
                self.out("mavaug: stop requested: disengaging with the ramp")
            if self._stopping_deadline is not None:
                ua = aug.u_a_nm
                if (ua[0] == 0.0 and ua[1] == 0.0 and ua[2] == 0.0 and aug.gain == 0.0) \
                        or now >= self._stopping_deadline:
                    break
            if end is not None and now >= end:
                break
            if house and until is not None and now >= next_until:
                next_until = now + 0.2
                if until():
                    break
            if house:
                next_house = min(next_hb, next_status, next_until if until is not None else inf)
            # -- receive (what is already waiting is never stale) ----------------------------
            if last_t_us is None:
                timeout = 0.05
            elif stale_next is not None:
                timeout = max(0.0, min(stale_next - now, 0.05))
            else:
                timeout = max(0.0, min(0.05, last_fresh_wall + stale_wall - now))
            got = link.recv(timeout)
            if got is None:
                stale_check(monotonic())
                continue
            t_rx = monotonic_ns()
            data, addr = got
            items = dec.decode(data, with_frames=True)
            if not items:
                stale_check(monotonic())
                continue
            if self.tlog is not None:
                self.tlog.write_many([f for _, f in items])
            for ev, _frame in items:
                tp = type(ev)
                if tp is imu_type:
                    if ev.time_usec != pend_t:
                        pend_t, pend_omega, pend_ub = ev.time_usec, ev.gyro_rad_s, None
                    else:
                        pend_omega = ev.gyro_rad_s
                elif tp is act_type:
                    if ev.time_usec != pend_t:
                        pend_t, pend_omega, pend_ub = ev.time_usec, None, ev.torque_norm
                    else:
                        pend_ub = ev.torque_norm
                elif tp is att_type:
                    euler = ev.euler_rad
                elif tp is C.CommandLong:
                    if addr != plant_addr:
                        self._note_gcs(addr, now)
                    self._on_command(ev, addr)
                elif tp is C.SysStatus:
                    if (ev.sysid, ev.compid) == C.PLANT:
                        self.vehicle_status = ev
                elif tp is C.Heartbeat:
                    if (ev.sysid, ev.compid) == C.PLANT:
                        if addr != plant_addr:
                            plant_addr = addr  # the vehicle moved (restarted on another port)
                            self.info = dataclasses.replace(self.info, addr=addr)
                    elif addr != plant_addr:
                        self._note_gcs(addr, now)
                elif tp is C.StatusText:
                    if (ev.sysid, ev.compid) == C.PLANT and not self.quiet:
                        self.out(f"mavaug: vehicle says: {ev.text}")
            if pend_omega is None or pend_ub is None:
                stale_check(monotonic())
                continue
            t_us, omega, ubn = pend_t, pend_omega, pend_ub
            pend_t = pend_omega = pend_ub = None
            if last_t_us is not None:
                if t_us == last_t_us:      # the same tick again: the same answer, no new step
                    st.duplicates += 1
                    if last_answer is not None:
                        link.sendto(last_answer, plant_addr)
                    continue
                if t_us < last_t_us:       # the vehicle restarted its clock
                    st.vehicle_restarts += 1
                    self.out("mavaug: vehicle time went backwards: vehicle restarted; "
                             "resetting the augmenter")
                    engaged = aug.engaged
                    aug = self.aug = Augmenter(self.law_file, self.vehicle, engaged=engaged)
                    law = aug.law
                elif t_us - last_t_us > 1.5 * dt_us:
                    gap = int(round((t_us - last_t_us) / dt_us)) - 1
                    st.missed_ticks += gap
                    win_missed += gap
            u_b = (ubn[0] * l0, ubn[1] * l1, ubn[2] * l2)
            u_a = aug.step(t_us * 1e-6, omega, u_b)
            answer = enc.set_actuator_control_target(
                t_us, (_c1(u_a[0] / l0), _c1(u_a[1] / l1), _c1(u_a[2] / l2)))
            t_tx = monotonic_ns()  # the answer is ready: latency up to the send call
            link.sendto(answer, plant_addr)
            last_answer = answer
            last_t_us = t_us
            last_fresh_wall = monotonic()
            stale_next = None
            lat_us = (t_tx - t_rx) / 1000.0
            hist[min(20000, int(lat_us))] += 1
            win_lat.append(lat_us)
            win_ticks += 1
            st.ticks += 1
            if esc is not None:
                esc.poll(t_us * 1e-6)
            if self.tlog is not None:
                self.tlog.write(answer)
            if est_every and st.ticks % est_every == 0:
                self._send(self._estimate_frames(t_us), plant_addr)  # (logged by _send)
            if want_est:
                est = law.estimates(aug.state)
                if csv is not None:
                    row = [t_us, t_us * 1e-6, lat_us, *omega, *u_b, *u_a, *euler,
                           1 if aug.engaged else 0, aug.gain, 1 if aug.stale else 0,
                           1 if aug.fault_latched else 0, st.stale_events]
                    for v in est.values():
                        row += v
                    if esc is not None:
                        es = esc.status()
                        row += [*es["d_hat_pct"], es["faulty_motor"] or 0]
                    csv.row(row)
                if rec is not None:
                    rec.add(t_us, omega, u_b, u_a, euler, aug.gain, est)
        # -- finish ----------------------------------------------------------------------------
        st.wall_s = monotonic() - t_start
        for w in (self.tlog, self.csv):
            if w is not None:
                w.flush()
        return st

    def _note_gcs(self, addr, now) -> None:
        """A ground station talking to us directly: answer its first heartbeat at once, then
        include it in the 1 Hz heartbeats while it stays (it needs them to find us)."""
        new = addr not in self._gcs
        if new and len(self._gcs) >= 8:
            del self._gcs[min(self._gcs, key=self._gcs.get)]
        self._gcs[addr] = now
        if new:
            self.link.sendto(self._heartbeat(), addr)

    def _live_gcs(self, now) -> list:
        for a in [a for a, t in self._gcs.items() if now - t > 10.0]:
            del self._gcs[a]
        return list(self._gcs)

    def _estimate_frames(self, t_us: int) -> list:
        aug, enc = self.aug, self.enc
        est = aug.law.estimates(aug.state)
        frames = []
        for name in ESTIMATE_VECTS:
            v = est.get(name)
            if v is not None:
                frames.append(enc.debug_vect(name, t_us, v))
        frames.append(enc.debug_vect("u_a", t_us, aug.u_a_nm))
        ms = t_us // 1000
        frames.append(enc.named_value_float(ms, "mvg_gain", aug.gain))
        frames.append(enc.named_value_float(ms, "mvg_eng", 1.0 if aug.engaged else 0.0))
        frames.append(enc.named_value_float(ms, "mvg_stale", 1.0 if aug.stale else 0.0))
        frames.append(enc.named_value_float(ms, "mvg_fault", 1.0 if aug.fault_latched else 0.0))
        if self.esc is not None:
            es = self.esc.status()
            for i, d in enumerate(es["d_hat_pct"]):
                frames.append(enc.named_value_float(ms, f"mvg_dhat{i + 1}", d))
            frames.append(enc.named_value_float(ms, "mvg_dfault", float(es["faulty_motor"] or 0)))
        return frames

    def _on_command(self, ev: C.CommandLong, addr) -> None:
        ts, tc = ev.target_system, ev.target_component
        mine = (ts, tc) == C.COMPANION or (ts in (0, C.COMPANION[0]) and tc == 0
                                           and ev.command == C.CMD_MAVAUG_ENGAGE)
        if not mine:
            return
        self.stats.commands += 1
        to = (ev.sysid, ev.compid)
        if ev.command != C.CMD_MAVAUG_ENGAGE:
            self._send([self.enc.command_ack(ev.command, M.MAV_RESULT_UNSUPPORTED, to)], addr)
            return
        p1 = ev.params[0]
        if p1 not in (0.0, 1.0):  # also refuses NaN / inf
            self._send([self.enc.command_ack(ev.command, M.MAV_RESULT_DENIED, to,
                                             1 if self.aug.engaged else 0),
                        self.enc.statustext(M.MAV_SEVERITY_WARNING,
                                            "mavaug: engage param1 must be 0 or 1")], addr)
            return
        if p1 == 1.0:
            self.aug.engage()
        else:
            self.aug.disengage()
        state = "engaged" if self.aug.engaged else "disengaged"
        self.out(f"mavaug: {state} by command from {ev.sysid}/{ev.compid} "
                 f"(ramp {self.aug.cfg.ramp_s:g} s)")
        self._send([self.enc.command_ack(ev.command, M.MAV_RESULT_ACCEPTED, to,
                                         1 if self.aug.engaged else 0),
                    self.enc.statustext(M.MAV_SEVERITY_INFO,
                                        f"mavaug: {self.aug.law.kind} {state}")], addr)

    def _status_line(self, rate_hz, p50, p99, missed) -> str:
        aug = self.aug
        u = aug.u_a_nm
        drops = self.dec.drops
        d = sum(drops.values())
        dtxt = f"drops {d}" + (" (" + ", ".join(f"{k} {v}" for k, v in sorted(drops.items()) if v)
                               + ")" if d else "")
        t = aug.t_last_s if aug.t_last_s is not None else 0.0
        flags = []
        if aug.stale:
            flags.append("STALE")
        if aug.fault_latched:
            flags.append(f"FAULT({aug.fault_reason})")
        vs = self.vehicle_status
        vmiss = f" vehicle-misses {vs.errors_count[0]}" if vs is not None else ""
        lst = log_status(self.tlog, self.csv)
        if lst:
            flags.append(lst)
        return (f"mavaug: t={t:9.3f} s  rate {rate_hz:7.1f} Hz  latency p50 {p50:6.0f} us "
                f"p99 {p99:6.0f} us  missed {missed}{vmiss}  "
                f"{'engaged' if aug.engaged else 'disengaged'} gain {aug.gain:4.2f}  "
                f"u_a [{u[0]:+.3f} {u[1]:+.3f} {u[2]:+.3f}] N m  {dtxt}"
                + (("  " + " ".join(flags)) if flags else "")
                + (("  " + self.esc.status_line()) if self.esc is not None else ""))

    def close(self) -> None:
        for w in (self.tlog, self.csv):
            if w is not None:
                w.close()
        self.link.close()
        if self.esc is not None:
            self.esc.close()
        if self.signing is not None:
            self.signing.close()  # the next run's signing timestamps start above this run's


def _c1(x: float) -> float:
    return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)

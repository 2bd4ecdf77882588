"""``mavaug sysid``'s runtime: the companion (:class:`~mavaug.companion.runner.Companion`) flying
the excitation law (``sysid``, :mod:`mavaug.laws.excitation`), with a watch that aborts it.

There is no second loop. The excitation is a law, so the companion runs it as it runs any law,
and the augmenter's engage ramp, u_a limit, rate limit, stale fade and fault latch apply
unchanged. :class:`SysidWatch` hooks into the companion in two places that already exist:

- per answered tick, as the companion's recorder (``Companion.recorder``: ``add(tick)`` with the
  :class:`~mavaug.companion.ticklog.TickLog` just answered, ATTITUDE included);
- a few times a second, as ``Companion.run(until=...)``, which also runs while no tick comes.

The abort rule: the vehicle's ATTITUDE roll or pitch beyond ``max_attitude_deg``, the link stale
(no complete tick for the session's stale time, or the vehicle says it refuses u_a), the vehicle
restarted, the adaptive layer disengaged by a command, a stop request (SIGINT, SIGTERM) or a
fault latched by the augmenter. On any of them the watch calls
:meth:`~mavaug.augmenter.Augmenter.latch_fault`, so u_a fades out at the rate limit (1 % of
the torque limit a tick at 500 Hz) and stays 0; the run ends :data:`HOLD_AFTER_ABORT_S` of vehicle
time after u_a reached 0 (or once u_a is 0 and no tick has come for 0.5 s), the logs are
flushed, and the command exits :data:`EXIT_ABORTED`. Without an abort the run ends when the
schedule, its tail of rest included, has been played and u_a is 0.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass, field

from mavaug.laws import law_names, register, unregister
from mavaug.laws.excitation import AXES, ExcitationLaw, ExcitationPlan, set_plan
from mavaug.mavlink.links.base import monotonic

#: the exit status of an aborted identification run
EXIT_ABORTED = 4
#: vehicle time logged with u_a = 0 after an abort's ramp-out, s (less than the plan's lead_s,
#: so the reset law's ``exc_*`` columns are still at rest when the run ends)
HOLD_AFTER_ABORT_S = 0.5
#: after an abort with no tick coming: end once u_a is 0 and the link was silent this long, s
SILENT_END_S = 0.5
#: the highest chirp frequency as a fraction of the control rate (10 ticks a period at least)
F_MAX_RATE_FRAC = 0.1
#: the default --max-attitude-deg
MAX_ATTITUDE_DEG = 15.0
_ZERO3 = (0.0, 0.0, 0.0)


@contextmanager
def excitation_law(plan: ExcitationPlan):
    """Within the block the law ``sysid`` plays ``plan``: the plan is set for the excitation
    law's factory (:func:`mavaug.laws.excitation.set_plan`, which checks it: PlanError) and the
    factory registered under ``sysid``, as a program registers a law of its own at run time
    (docs/LAWS.md). Both are undone after it.

    The excitation is registered here and not in mavaug/laws/registry.py: every list of laws
    (``--law``, the Monte Carlo's laws and pass criteria, the campaign's choices) is the
    registry's, and an excitation is not a control law to be flown or compared as one.

    Parameters
    ----------
    plan : mavaug.laws.excitation.ExcitationPlan
        What the law plays.
    """
    set_plan(plan)
    own = ExcitationLaw.kind not in law_names()
    if own:
        register(ExcitationLaw.kind, ExcitationLaw.from_config)
    try:
        yield
    finally:
        if own:
            unregister(ExcitationLaw.kind)
        set_plan(None)


def plan_errors(plan: ExcitationPlan, rate_hz: float, limit_nm, u_a_limit_nm) -> str | None:
    """What stops ``plan`` from flying on a vehicle, as one line (None: it can fly).

    Parameters
    ----------
    plan : ExcitationPlan
        Checked already (:meth:`ExcitationPlan.check`).
    rate_hz : float
        The vehicle's control rate, Hz: the chirp's f_max may be at most
        :data:`F_MAX_RATE_FRAC` of it.
    limit_nm : Vec3
        The vehicle's torque limits, N m.
    u_a_limit_nm : Vec3
        The augmenter's |u_a| limit per axis, N m: the amplitude must fit under it (it would be
        clipped, not injected as asked).

    Returns
    -------
    str or None
        The line.
    """
    f_cap = F_MAX_RATE_FRAC * rate_hz
    if plan.f_max_hz > f_cap:
        return (f"--f-max {plan.f_max_hz:g}: above {F_MAX_RATE_FRAC:g} x the control rate "
                f"{rate_hz:g} Hz; allowed: at most {f_cap:g} Hz")
    for a in plan.axes:
        amp = plan.amplitude_frac * limit_nm[a]
        if amp > u_a_limit_nm[a] * (1.0 + 1e-12):
            return (f"--amplitude {plan.amplitude_frac:g}: {amp:g} N m on {AXES[a]} is above the "
                    f"augmenter's u_a limit there, {u_a_limit_nm[a]:g} N m (the law file's "
                    f"[augmenter]); allowed: at most {u_a_limit_nm[a] / limit_nm[a]:.3g}")
    return None


@dataclass
class AxisReport:
    """What was injected on one axis (from the plan, and the peak |u_a| seen in the log)."""

    axis: int
    signal: str
    band_hz: tuple
    amplitude_nm: float
    amplitude_frac: float
    duration_s: float
    start_s: float
    #: the largest |u_a| answered on this axis, N m
    peak_u_a_nm: float = 0.0
    #: the ticks of this axis's window that were answered
    ticks: int = 0


@dataclass
class SysidResult:
    """How one identification run went."""

    plan: ExcitationPlan
    torque_limit_nm: tuple
    axes: list
    aborted: bool = False
    #: one line: what made it abort ("" when it did not)
    reason: str = ""
    #: law time at the abort, s, and where the schedule was ("pitch", "rest before pitch" ...)
    t_abort_s: float | None = None
    where: str = ""
    #: the answered ticks
    ticks: int = 0
    #: the largest |u_a| step between two answered ticks, per axis, N m: over the run, and from
    #: the abort on (its ramp-out)
    max_step_nm: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    max_step_after_abort_nm: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    #: the last u_a answered, N m, and the augmenter's u_a when the run ended (after a stale
    #: fade, which answers no tick)
    last_u_a_nm: tuple = _ZERO3
    final_u_a_nm: tuple = _ZERO3
    #: the run ended because the vehicle stayed silent (Companion.run's vehicle_timeout_s)
    vehicle_gone: bool = False
    #: the companion's counters
    stats: object = None

    @property
    def peak_frac(self) -> tuple:
        """Peak |u_a| / torque limit per excited axis."""
        return tuple(r.peak_u_a_nm / self.torque_limit_nm[r.axis] for r in self.axes)


class SysidWatch:
    """The abort rule and the end of the schedule, hooked into a connected companion.

    Parameters
    ----------
    comp : Companion
        Connected (:meth:`~mavaug.companion.runner.Companion.connect`) with the ``sysid`` law.
    max_attitude_deg : float
        |roll| or |pitch| from the vehicle's ATTITUDE beyond this aborts, deg.
    """

    def __init__(self, comp, max_attitude_deg: float = MAX_ATTITUDE_DEG):
        self.comp = comp
        self.max_attitude_deg = float(max_attitude_deg)
        self._max_att_rad = math.radians(self.max_attitude_deg)
        law = comp.aug.law
        if not isinstance(law, ExcitationLaw):
            raise TypeError(f"the companion flies {comp.aug.kind!r}, not the excitation law")
        self.plan = law.plan
        lim = tuple(comp.vehicle.torque_limit_nm)
        self.result = SysidResult(self.plan, lim, [
            AxisReport(a, self.plan.signal, self.plan.band_hz(),
                       self.plan.amplitude_frac * lim[a], self.plan.amplitude_frac,
                       self.plan.duration_s, start) for a, start, _ in self.plan.windows])
        self._restarts = comp.stats.vehicle_restarts
        self._stale_events = comp.stats.stale_events
        self._law_t_s = 0.0
        self._prev_u = None
        self._zero_since_us = None
        self._interrupted = False
        self._ended = False

    # -- the companion's hooks ----------------------------------------------------------------
    def add(self, tick) -> None:
        """After each answered tick (the companion's recorder hook).

        Parameters
        ----------
        tick : TickLog
            The tick answered.
        """
        res, ses = self.result, self.comp.session
        aug = ses.aug
        u = tick.u_a_nm
        res.ticks += 1
        res.last_u_a_nm = u
        prev = self._prev_u
        if prev is not None:
            for i in range(3):
                d = abs(u[i] - prev[i])
                if d > res.max_step_nm[i]:
                    res.max_step_nm[i] = d
                if res.aborted and d > res.max_step_after_abort_nm[i]:
                    res.max_step_after_abort_nm[i] = d
        self._prev_u = u
        if not res.aborted:
            law = aug.law
            st = self.comp.stats
            if st.vehicle_restarts != self._restarts:
                self.abort("the vehicle restarted (its time went backwards)")
                return
            if aug.stale or st.stale_events != self._stale_events:  # (fresh again since)
                self.abort(self._stale_reason(ses))
                return
            self._law_t_s = law.t_s
            for r in res.axes:
                if law.axis == r.axis:
                    r.ticks += 1
                    a = abs(u[r.axis])
                    if a > r.peak_u_a_nm:
                        r.peak_u_a_nm = a
            roll, pitch = tick.euler_rad[0], tick.euler_rad[1]
            for name, ang in (("roll", roll), ("pitch", pitch)):
                if not abs(ang) <= self._max_att_rad:      # NaN aborts too
                    lim = f"{self.max_attitude_deg:g}"
                    # two more decimals than the limit has: the excess shows, unrounded away
                    k = 2 + (len(lim.split(".")[1]) if "." in lim else 0)
                    self.abort(f"{name} attitude {math.degrees(ang):.{k}f} deg beyond the "
                               f"{lim} deg limit")
                    return
            if self._interrupted:
                self.abort("stopped by the operator (SIGINT or SIGTERM)")
            elif aug.fault_latched:
                self.abort(f"the augmenter latched a fault ({aug.fault_reason})")
            elif not aug.engaged:
                self.abort("disengaged by a command")
            elif law.finished and u == _ZERO3:
                self._end()
            return
        if not aug.fault_latched:      # an engage command cleared the latch: hold it
            aug.latch_fault(res.reason)
        if u == _ZERO3:
            t_us = tick.time_usec
            if self._zero_since_us is None:
                self._zero_since_us = t_us
            elif t_us - self._zero_since_us >= HOLD_AFTER_ABORT_S * 1e6:
                self._end()
        else:
            self._zero_since_us = None

    def until(self) -> bool:
        """Polled by ``Companion.run`` a few times a second, ticks or not: True ends the run.

        Returns
        -------
        bool
            The run is over (the schedule done, or an abort that has faded out).
        """
        ses = self.comp.session
        aug = ses.aug
        if self._ended:
            return True
        if not self.result.aborted:
            if self._interrupted:
                self.abort("stopped by the operator (SIGINT or SIGTERM)")
            elif aug.stale or self.comp.stats.stale_events != self._stale_events:
                self.abort(self._stale_reason(ses))
            return False
        return aug.u_a_nm == _ZERO3 and ses.silent_s(monotonic()) >= SILENT_END_S

    def stop_requested(self, *_args) -> None:
        """A signal handler: abort at the next tick or poll (the companion ramps out too).

        Parameters
        ----------
        *_args
            The signal handler's (signum, frame), ignored.
        """
        self._interrupted = True
        self.comp.request_stop()

    # -- inside -------------------------------------------------------------------------------
    def abort(self, reason: str) -> None:
        """Abort now: latch the fault (u_a fades out at the rate limit) and say why.

        Parameters
        ----------
        reason : str
            Why, for the line (and the fault's reason).
        """
        res = self.result
        if res.aborted:
            return
        res.aborted = True
        res.reason = reason
        res.t_abort_s = self._law_t_s
        res.where = self.where(self._law_t_s)
        self.comp.aug.latch_fault(f"sysid abort: {reason}")

    @staticmethod
    def _stale_reason(ses) -> str:
        why = ("the vehicle reports it is not flying our u_a" if ses.applied_watch.refused
               else f"no tick from the vehicle for {ses.stale_s:g} s")
        return f"the link went stale: {why}"

    def where(self, t_s: float) -> str:
        """The part of the schedule at law time ``t_s``: an axis name, or the rest around it.

        Parameters
        ----------
        t_s : float
            Law time, s.

        Returns
        -------
        str
            ``roll`` / ``pitch`` / ``yaw``, or ``rest before ...`` / ``rest after ...``.
        """
        last = None
        for a, start, end in self.plan.windows:
            if t_s < start:
                return f"rest before {AXES[a]}"
            if t_s <= end:
                return AXES[a]
            last = a
        return f"rest after {AXES[last]}"

    def _end(self) -> None:
        self._ended = True
        self.comp.session.done = True   # the loop ends at its next turn, without a ramp-out


def run_sysid(comp, max_attitude_deg: float = MAX_ATTITUDE_DEG,
              vehicle_timeout_s: float | None = 10.0, install_signals: bool = True) -> SysidResult:
    """Fly the excitation on a connected companion until its schedule ends or it aborts.

    Parameters
    ----------
    comp : Companion
        Built with the ``sysid`` law file and ``record=True`` (so ATTITUDE is decoded), connected.
    max_attitude_deg : float
        The abort's attitude limit on roll and pitch, deg.
    vehicle_timeout_s : float, optional
        As ``Companion.run``: no tick for this long ends the run (``vehicle_gone``).
    install_signals : bool
        SIGINT and SIGTERM abort the run (with the ramp-out) instead of only stopping it.

    Returns
    -------
    SysidResult
        The logs are flushed (``comp.close()`` closes them).
    """
    watch = SysidWatch(comp, max_attitude_deg)
    comp.recorder = watch      # Companion.run calls recorder.add(tick) after each answered tick
    if install_signals:
        import signal
        signal.signal(signal.SIGINT, watch.stop_requested)
        signal.signal(signal.SIGTERM, watch.stop_requested)
    st = comp.run(None, until=watch.until, vehicle_timeout_s=vehicle_timeout_s)
    res = watch.result
    res.stats = st
    if st.vehicle_gone and not res.aborted:
        watch.abort(f"no tick from the vehicle for {vehicle_timeout_s:g} s: it is gone")
    elif comp.session.vehicle_ended and not watch._ended and not res.aborted:
        # the vehicle ended its run before the schedule did: the excitation is incomplete
        watch.abort(f"the vehicle ended its run ({comp.session.vehicle_ended})")
    res.vehicle_gone = st.vehicle_gone
    res.final_u_a_nm = tuple(comp.aug.u_a_nm)
    return res


def abort_line(res: SysidResult, log_text: str) -> str:
    """The one line an aborted run prints.

    Parameters
    ----------
    res : SysidResult
        The aborted run.
    log_text : str
        What the logs say.

    Returns
    -------
    str
        The line (s, N m).
    """
    u = res.final_u_a_nm
    out = "u_a ramped out" if u == _ZERO3 else (
        "u_a was fading out (last " + "/".join(f"{x:+.3g}" for x in u) + " N m)")
    return (f"sysid: aborted at t = {res.t_abort_s:.1f} s on {res.where}: {res.reason}; "
            f"{out}; {log_text}")


def axis_line(r: AxisReport, limit_nm: float) -> str:
    """The line an axis gets when the run completed: what was injected on it.

    Parameters
    ----------
    r : AxisReport
        The axis's report.
    limit_nm : float
        Its torque limit, N m.

    Returns
    -------
    str
        The line (Hz, N m, %, s).
    """
    lo, hi = r.band_hz
    what = "chirp" if r.signal == "chirp" else "3211 multistep"
    return (f"sysid: {AXES[r.axis]}: {what} {lo:.3g}-{hi:.3g} Hz, {r.amplitude_nm:.4g} N m "
            f"({100 * r.amplitude_frac:g} % of {limit_nm:g} N m), {r.duration_s:g} s from "
            f"t = {r.start_s:g} s; peak |u_a| {r.peak_u_a_nm:.4g} N m over {r.ticks} ticks")

"""The vehicle's clock as its tick stamps show it. Pure: no I/O and no clock of its own.

A real flight controller does not deliver its ticks one period apart. ArduPilot's SITL, whose
simulator sleeps only once it is 5 ms ahead of the wall clock, sends 2 or 3 ticks every 5 to 6 ms;
a serial or USB link, a busy scheduler or a network add jitter. Judged by the gaps between
arrivals, such a vehicle looks stale after every burst. So the companion judges time by the
vehicle's own stamps (``time_usec``), which say when each tick was taken, whenever it arrives.

:class:`TickClock` is given each fresh tick's stamp and its arrival (local monotonic) time, and
keeps:

- ``period_us``: the vehicle's tick period, the median of the last :data:`PERIOD_STEPS` steps of
  ``time_usec`` (the nominal period until :data:`MIN_STEPS` steps were seen; ``measured`` then);
- ``offset_s``: local time minus vehicle time for the least-delayed tick of the last one to two
  blocks of :data:`BLOCK_TICKS` ticks (a minimum filter: a burst that arrives late but in order
  does not move it, and a clock that drifts by a few ppm is followed);
- ``burst_s``: the burst allowance, :data:`BURST_MARGIN` times how much later than that the
  latest-arriving tick of those blocks came (the spread of the offsets), at most
  :data:`BURST_CAP_PERIODS` periods.

``vehicle_now_s(now)`` is the vehicle clock extrapolated to local time ``now`` (``now`` minus the
offset), and ``age_s(now)`` the age of the newest stamp against it. The companion is stale when
that age exceeds :meth:`TickClock.allowance_s`: ``stale_periods`` periods (the augmenter's
``stale_s`` as periods of its nominal rate: 2.5) plus the burst allowance. Since every tick's own
offset is at least the minimum, the age is never less than the time since the last arrival: a
vehicle that stops, stalls or dies is stale at most ``allowance_s`` after its last tick arrived
(2.5 periods + at most 5 periods: 15 ms at 500 Hz, under the vehicle's 20 ms u_a timeout), and
after ``stale_periods`` periods plus the bursts it has shown when its link is clean.

A tick later than the cap against the offset is not a burst: the vehicle's clock moved against
ours (a vehicle that was stopped and went on from where it was, a link that became slower). The
offset then starts again from that tick (``reanchors``).

Also here: :func:`median_period_us`, the period from the stamps seen while connecting (the law is
built for it; a SIM_RATE_HZ that disagrees is ignored), and :class:`LockstepProbe`, which decides
whether a vehicle whose SIM_LOCKSTEP was missing or implausible waits for the companion's
answers (lockstep) or not (real time).
"""

from __future__ import annotations

#: steps of time_usec the period is the median of
PERIOD_STEPS = 64
#: steps needed before the period counts as measured
MIN_STEPS = 16
#: the minimum / spread filters keep the current block of this many ticks and the one before
BLOCK_TICKS = 128
#: the burst allowance is at most this many periods (10 ms at 500 Hz)
BURST_CAP_PERIODS = 5.0
#: the burst allowance is this many times the spread of the recent offsets (the next burst may
#: come later than the latest one seen)
BURST_MARGIN = 2.0


class TickClock:
    """The vehicle's tick period and clock offset from its ``time_usec`` stamps (module docstring).

    Parameters
    ----------
    nominal_period_us : float
        The period assumed until :data:`MIN_STEPS` steps were seen, us.
    stale_periods : float
        Periods (of the measured period) a stamp may age before the input is stale, bursts aside.
    """

    __slots__ = ("nominal_period_us", "stale_periods", "period_us", "measured", "steps",
                 "offset_s", "burst_s", "last_s", "reanchors", "_last_us", "_steps", "_i",
                 "_n_since", "_blk_n", "_blk_min", "_blk_max", "_prev_min", "_prev_max",
                 "_due_rel_s")

    def __init__(self, nominal_period_us: float, stale_periods: float):
        self.nominal_period_us = float(nominal_period_us)
        self.stale_periods = float(stale_periods)
        self.reanchors = 0
        self.reset()

    def reset(self) -> None:
        """Forget everything but the nominal period (a vehicle that restarted its clock)."""
        #: the vehicle's tick period, us (nominal until measured)
        self.period_us = self.nominal_period_us
        #: the period is the median of at least MIN_STEPS steps
        self.measured = False
        #: steps of time_usec seen
        self.steps = 0
        #: local time minus vehicle time of the least-delayed recent tick, s (None: no tick yet)
        self.offset_s = None
        #: the burst allowance: BURST_MARGIN x how much later than that the latest recent tick
        #: arrived, s (at most the cap)
        self.burst_s = 0.0
        #: the newest stamp, vehicle s (None: no tick yet)
        self.last_s = None
        self._last_us = None
        self._steps = []
        self._i = 0
        self._n_since = 0
        self._blk_n = 0
        self._blk_min = self._blk_max = self._prev_min = self._prev_max = None
        self._due_rel_s = 0.0

    def cap_s(self) -> float:
        """The largest burst allowance, s: :data:`BURST_CAP_PERIODS` periods.

        Returns
        -------
        float
            The cap, s.
        """
        return BURST_CAP_PERIODS * self.period_us * 1e-6

    def allowance_s(self) -> float:
        """How old the newest stamp may get against the extrapolated vehicle clock before the
        input is stale, s: ``stale_periods`` periods plus the burst allowance.

        Returns
        -------
        float
            The allowance, s.
        """
        return self.stale_periods * self.period_us * 1e-6 + self.burst_s

    def observe(self, t_us: int, now_s: float) -> None:
        """A fresh tick stamped ``t_us`` (vehicle us, newer than the last) arrived at ``now_s``
        (local monotonic s).

        Parameters
        ----------
        t_us : int
            The tick's ``time_usec``, vehicle us.
        now_s : float
            Local monotonic time, s.
        """
        t_s = t_us * 1e-6
        last = self._last_us
        self._last_us, self.last_s = t_us, t_s
        if last is not None and t_us > last:
            self._step(t_us - last)
        off = now_s - t_s
        lo = self.offset_s
        if lo is None or off - lo > BURST_CAP_PERIODS * self.period_us * 1e-6:
            if lo is not None:
                self.reanchors += 1
            # the first tick, or the vehicle's clock moved against ours: start again from here
            self._blk_n, self._blk_min, self._blk_max = 1, off, off
            self._prev_min = self._prev_max = None
            self.offset_s, self.burst_s = off, 0.0
        else:
            n = self._blk_n
            if n >= BLOCK_TICKS:      # a new block: the one before is kept, the older dropped
                self._prev_min, self._prev_max = self._blk_min, self._blk_max
                self._blk_n, self._blk_min, self._blk_max = 1, off, off
            else:
                self._blk_n = n + 1
                if off < self._blk_min:
                    self._blk_min = off
                elif off > self._blk_max:
                    self._blk_max = off
            pm = self._prev_min
            lo = self._blk_min if pm is None or self._blk_min < pm else pm
            hi = self._blk_max if pm is None or self._blk_max > self._prev_max else self._prev_max
            cap = BURST_CAP_PERIODS * self.period_us * 1e-6
            self.offset_s = lo
            b = BURST_MARGIN * (hi - lo)
            self.burst_s = b if b < cap else cap
        self._due_rel_s = self.stale_periods * self.period_us * 1e-6 + self.burst_s

    def _step(self, d_us: int) -> None:
        steps = self._steps
        if len(steps) < PERIOD_STEPS:
            steps.append(d_us)
        else:
            steps[self._i] = d_us
            self._i = (self._i + 1) % PERIOD_STEPS
        self.steps += 1
        self._n_since += 1
        n = len(steps)
        # the median: at every step until measured, then every 16th (a sort of 64 is ~3 us)
        if n >= MIN_STEPS and (not self.measured or self._n_since >= 16):
            self._n_since = 0
            s = sorted(steps)
            self.period_us = float(s[n // 2]) if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])
            self.measured = True

    def vehicle_now_s(self, now_s: float) -> float:
        """The vehicle clock extrapolated to local time ``now_s``, vehicle s (call after a tick).

        Parameters
        ----------
        now_s : float
            Local monotonic time, s.

        Returns
        -------
        float
            Vehicle time, s.
        """
        return now_s - self.offset_s

    def age_s(self, now_s: float) -> float:
        """The newest stamp's age at local time ``now_s`` against the extrapolated vehicle clock,
        s; never less than the time since that tick arrived.

        Parameters
        ----------
        now_s : float
            Local monotonic time, s.

        Returns
        -------
        float
            The age, s.
        """
        return now_s - self.offset_s - self.last_s

    def due_s(self) -> float:
        """The local time at which the newest stamp's age reaches :meth:`allowance_s`, s.

        Returns
        -------
        float
            Local monotonic time, s.
        """
        return self.offset_s + self.last_s + self._due_rel_s


def median_period_us(stamps_us, skip: int = 2) -> tuple | None:
    """``(period_us, steps)``: the median step of a run of tick stamps (us, in arrival order),
    leaving out the first ``skip`` steps (a vehicle may stream to a companion it has not heard
    yet at a lower rate) and steps that do not advance; None with fewer than :data:`MIN_STEPS`.

    Parameters
    ----------
    stamps_us : sequence of int
        The ticks' ``time_usec``, in arrival order.
    skip : int
        The first stamps left out.

    Returns
    -------
    (float, int) or None
        The period (us) and the steps it is the median of.
    """
    diffs = [b - a for a, b in zip(stamps_us, stamps_us[1:])][skip:]
    steps = sorted(d for d in diffs if d > 0)
    n = len(steps)
    if n < MIN_STEPS:
        return None
    return (float(steps[n // 2]) if n % 2 else 0.5 * (steps[n // 2 - 1] + steps[n // 2])), n


#: how long a probe holds an answer, s (at least 5 periods)
PROBE_HOLD_S = 0.03
#: a hold that ends this much later than due (the companion itself was late) does not count, s
PROBE_SLACK_S = 0.005


class LockstepProbe:
    """Does the vehicle wait for our answer? For a vehicle whose SIM_LOCKSTEP was missing or
    implausible: the session holds its answer to a tick (the ``first_tick``-th answered, then
    every ``every`` ticks) for ``hold_s``. A vehicle in lockstep sends nothing meanwhile (it waits
    for the answer); one in real time ticks on. Two holds that agree decide; a hold the
    companion ended late (more than :data:`PROBE_SLACK_S`) counts for neither. After ``tries``
    holds without a decision the vehicle is taken to be in real time (a flight controller on
    hardware is; a SITL in lockstep reports SIM_LOCKSTEP), and :attr:`reason` says so.

    Parameters
    ----------
    period_s : float
        The vehicle's nominal tick period, s (the hold is at least 5 of them).
    """

    def __init__(self, period_s: float, hold_s: float = PROBE_HOLD_S, first_tick: int = 8,
                 every: int = 8, tries: int = 6):
        self.hold_s = max(hold_s, 5.0 * period_s)
        self.every = every
        self.tries_left = tries
        self.next_at = first_tick
        #: holds the vehicle waited through, holds it ticked on through, holds that did not count
        self.waited = self.ticked_on = self.void = 0
        #: the held answer: (frame, time_usec, due local s), or None
        self.held = None
        #: the decision: True lockstep, False real time, None not yet
        self.decided = None
        #: one line for the operator once decided
        self.reason = ""

    def should_hold(self, answered: int) -> bool:
        """Hold the answer to the ``answered``-th tick?

        Parameters
        ----------
        answered : int
            The ticks answered so far.

        Returns
        -------
        bool
            Hold it (a probe's tick, before the verdict).
        """
        return self.held is None and self.decided is None and answered >= self.next_at

    def hold(self, frame: bytes, t_us: int, now_s: float, answered: int) -> None:
        """Hold ``frame``, the answer to the tick at ``t_us``, from ``now_s``.

        Parameters
        ----------
        frame : bytes
            The answer (SET_ACTUATOR_CONTROL_TARGET).
        t_us : int
            The tick's ``time_usec``.
        now_s : float
            Local monotonic time, s.
        answered : int
            The ticks answered so far.
        """
        self.held = (frame, t_us, now_s + self.hold_s)
        self.tries_left -= 1
        self.next_at = answered + self.every

    def ticked(self) -> None:
        """A newer tick arrived while an answer was held: the vehicle did not wait (the held
        answer is dropped: the vehicle has flown on without it)."""
        self.held = None
        self.ticked_on += 1
        self._decide()

    def hold_over(self, now_s: float) -> bytes:
        """The hold ended at ``now_s`` with no newer tick; returns the held answer to send.

        Parameters
        ----------
        now_s : float
            Local monotonic time, s.

        Returns
        -------
        bytes
            The held frame.
        """
        frame, _, due_s = self.held
        self.held = None
        if now_s - due_s <= PROBE_SLACK_S:
            self.waited += 1
        else:
            self.void += 1
        self._decide()
        return frame

    def _decide(self) -> None:
        ms = self.hold_s * 1e3
        if self.waited >= 2:
            self.decided = True
            self.reason = (f"the vehicle waited for our answer each time it was held {ms:.0f} ms "
                           f"({self.waited} of {self.waited + self.ticked_on} holds): lockstep")
        elif self.ticked_on >= 2:
            self.decided = False
            self.reason = (f"the vehicle ticked on while our answer was held {ms:.0f} ms "
                           f"({self.ticked_on} of {self.waited + self.ticked_on} holds): real time")
        elif self.tries_left <= 0:
            self.decided = False
            self.reason = (f"{self.waited + self.ticked_on + self.void} holds of {ms:.0f} ms did "
                           f"not settle it ({self.waited} waited, {self.ticked_on} ticked on, "
                           f"{self.void} ended late); assuming real time, as a flight controller "
                           "on hardware runs")

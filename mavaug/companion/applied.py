"""Is the vehicle flying our u_a? The companion's reading of the vehicle's applied-u_a report.

Pure: no I/O, no clock. The vehicle reports, with each tick k's ACTUATOR_CONTROL_TARGET, what
it applied over tick k-1 (docs/MAVLINK.md): the code ``APPLIED_COMPANION`` (a u_a of ours
flew) or ``APPLIED_DROPPED`` (none did: it flew its fallback). :class:`AppliedWatch` counts the
ticks reported dropped although we had answered the tick we heard before it (in lockstep the
vehicle flies the answer to the same tick; in real time the newest answer no older than its u_a
timeout, 20 ms; a tick we stepped but did not answer, as after a stall, is not counted). After
``refuse_ticks`` of them in a row the vehicle is *refusing* our frames (a wrong signing key, a
source it does not allow, a link that delivers too late) and the session goes stale and says
so; the first tick reported applied again ends it. A vehicle that never accepted a frame of
ours streams to us as to a ground station (every 10th tick at 500 Hz), and is judged the same.

A vehicle that does not report (``applied`` None) is never judged.
"""

from __future__ import annotations

import math

from mavaug.mavlink import codec

#: ticks reported dropped in a row, although answered, that mean "refused"
REFUSE_TICKS = 25


class AppliedWatch:
    """Counts dropped reports on answered ticks (module docstring).

    Parameters
    ----------
    dt_us : float
        The vehicle's control period, us.
    refuse_ticks : int
        Dropped reports in a row that mean "refused".
    """

    def __init__(self, dt_us: float, refuse_ticks: int = REFUSE_TICKS):
        self.dt_us = dt_us
        self.refuse_ticks = max(1, int(refuse_ticks))
        #: the vehicle is refusing our u_a now
        self.refused = False
        #: how many times a refusal started
        self.refusals = 0
        #: dropped reports in a row on answered ticks
        self.run = 0
        self._answered_us = -math.inf        # the last tick we answered, us
        self._heard_us = None                # the last tick observed, us

    def answered(self, t_us: int) -> None:
        """We sent the answer to the tick at ``t_us``.

        Parameters
        ----------
        t_us : int
            The tick's ``time_usec``.
        """
        self._answered_us = t_us

    def observe(self, t_us: int, applied: int | None) -> str | None:
        """The report carried by the tick at ``t_us``; returns a line for the operator when a
        refusal starts or ends, else None.

        Parameters
        ----------
        t_us : int
            The tick's ``time_usec``.
        applied : int or None
            Its ACTUATOR_CONTROL_TARGET's report (APPLIED_COMPANION, APPLIED_DROPPED), or None
            from a vehicle that does not report.

        Returns
        -------
        str or None
            The line.
        """
        before, self._heard_us = self._heard_us, t_us
        if applied is None:
            return None
        if applied == codec.APPLIED_COMPANION:
            self.run = 0
            if self.refused:
                self.refused = False
                return "mavaug: the vehicle applies u_a again; the augmentation resumes"
            return None
        if before is None or self._answered_us != before:
            return None  # we had not answered the tick before (a stall's backlog): not refusal
        self.run += 1
        if self.run >= self.refuse_ticks and not self.refused:
            self.refused = True
            self.refusals += 1
            return (f"mavaug: stale: the vehicle flew u_b alone on the last {self.run} ticks "
                    "although each was answered: it refuses our SET_ACTUATOR_CONTROL_TARGET or "
                    "gets it too late (check the signing key, the source ids, the link); "
                    "fading u_a out")
        return None

"""Poll before sleeping: the lockstep peers' wait for each other, without the wake-up.

In lockstep the vehicle and the companion wait for each other every tick, tens of us at a time.
A process that sleeps in ``select`` pays a wake-up when the datagram comes: about 30 us on this
machine's virtual CPUs when they are idle (benchmarks/bench_lockstep.py prints the floor). A
process that polls its non-blocking socket meanwhile pays none, so the tick's critical path
loses two wake-ups. It only pays when the peer runs on another CPU: a poller that shares its CPU
with the peer keeps the peer from running until the scheduler preempts it (milliseconds).

:class:`Spinner` therefore polls only with two or more usable CPUs, for at most ``spin_s`` of
wall time a wait, and backs off when polling does not pay: each window that ends with nothing
(the peer is slow, or shares the CPU) doubles the number of waits that sleep straight away (1,
3, 7, ... up to :data:`MAX_SKIP`); a window that catches the datagram starts again at 0. So on a
machine too busy for polling to help the peers sleep as before, and only ``spin_s`` is lost
every ``MAX_SKIP`` waits. And it polls only while the machine has a CPU to spare: every
:data:`CHECK_EVERY` waits it reads how many tasks are runnable (``/proc/loadavg``) and polls
only if they are no more than the usable CPUs. On a busy machine a poller would hold its CPU
against the other work there and lose the scheduler's favour to the sleepers, while waking is
cheap there anyway (a busy CPU is not halted): the peers then sleep as they did before.

Symbols: ``spin_s`` the polling budget of one wait, s (wall); ``now``, ``until`` monotonic s.
"""

from __future__ import annotations

import os

#: at most this many waits in a row sleep at once after windows that caught nothing
MAX_SKIP = 1023
#: waits between two looks at the machine's runnable tasks
CHECK_EVERY = 50
#: where Linux says how many tasks are runnable now (the 4th field: running/total)
LOADAVG = "/proc/loadavg"


def runnable_tasks(path: str = LOADAVG) -> int | None:
    """Tasks runnable now, this one included (None where the OS does not say).

    Parameters
    ----------
    path : str
        The load-average file (``/proc/loadavg``).

    Returns
    -------
    int or None
        The count.
    """
    try:
        with open(path, "rb") as fh:
            return int(fh.read().split()[3].split(b"/")[0])
    except (OSError, IndexError, ValueError):
        return None


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the OS has one).

    Returns
    -------
    int
        The count, >= 1.
    """
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


class Spinner:
    """How long each lockstep wait polls before it sleeps (module docstring).

    Parameters
    ----------
    spin_s : float
        The polling budget of one wait, s (wall); 0, or fewer than two usable CPUs: never poll.
    runnable : callable() -> int or None
        How many tasks are runnable now (default: :func:`runnable_tasks`).

    Attributes
    ----------
    windows, hits : int
        Polling windows opened, and those that caught the datagram waited for.
    """

    def __init__(self, spin_s: float, runnable=runnable_tasks):
        self.cpus = usable_cpus()
        self.spin_s = spin_s if spin_s > 0.0 and self.cpus >= 2 else 0.0
        self._runnable = runnable
        self._check = 0      # waits left until the next look at the runnable tasks
        self._spare = True   # the last look found no more runnable tasks than CPUs
        self._skip = 0       # waits left that sleep at once
        self._backoff = 0    # the skip after the next window that catches nothing
        self.windows = 0
        self.hits = 0

    def window(self, now: float) -> float:
        """Until when this wait may poll, monotonic s (``now`` or earlier: do not poll).

        Parameters
        ----------
        now : float
            Monotonic time, s.

        Returns
        -------
        float
            The deadline, monotonic s.
        """
        if self.spin_s == 0.0:
            return now
        if self._check:
            self._check -= 1
        else:
            self._check = CHECK_EVERY - 1
            n = self._runnable()
            self._spare = n is None or n <= self.cpus
        if not self._spare:
            return now
        if self._skip:
            self._skip -= 1
            return now
        self.windows += 1
        return now + self.spin_s

    def outcome(self, hit: bool) -> None:
        """Whether the window just opened caught what the wait was for.

        Parameters
        ----------
        hit : bool
            It did (a miss skips the next windows, twice as many each time, up to MAX_SKIP).
        """
        if hit:
            self.hits += 1
            self._backoff = 0
        else:
            self._skip = self._backoff = min(2 * self._backoff + 1, MAX_SKIP)

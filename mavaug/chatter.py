"""The chatter guard: tells a law that chatters or swings between its limits from one that works.

A law whose adaptation is too fast for the tick (a Gamma tuned on a heavier vehicle, a tick
slower than the law was stated for) does not blow up: its estimates flip between their bounds
and u_a alternates from one tick to the next, which the motors feel and no fault catches. The
guard watches the law's raw output u (after the u_a limit, before the engage gain) per axis:

- tick-rate chatter: over the last ``window_ticks`` samples the lag-1 autocorrelation
  r1 = sum (u_k - m)(u_k-1 - m) / sum (u_k - m)^2 is below ``autocorr_max`` (-0.5) while the
  RMS of u_k - u_k-1 is at least ``min_step_frac`` of the limit (a quiet u is not chatter);
- a swing between the limits: over ``swing_ticks`` samples u sits on +-limit (98 % of it) on at
  least half of them and the sign of those saturated samples switches at least
  ``swing_switches`` times (a law that saturates on one side under a large fault is not this).

:meth:`ChatterGuard.push` returns one line saying what it saw and which law setting to lower;
the augmenter then latches a fault and fades u_a out at its rate limit. The statistics are
computed every ``check_every`` ticks over a ring buffer, so the per-tick cost stays a few
additions.

What it cannot do: it needs a window of evidence. A law that starts chattering while its engage
ramp lasts trips the guard before the ramp's rate limit has let more than 1 % of the torque
limit through per tick; one that starts after the ramp (noise-free sensors, then a manoeuvre
that excites it) flies up to ``window_ticks`` + ``check_every`` ticks of chatter first.

==============  ==========================================================  ======
symbol          meaning                                                     unit
==============  ==========================================================  ======
u               the law's u_a after the limit, before the engage gain       N m
limit           the augmenter's |u_a| limit on the axis                     N m
r1              lag-1 autocorrelation of u over the window                  -
==============  ==========================================================  ======
"""

from __future__ import annotations

import math
from dataclasses import dataclass

AXES = ("roll", "pitch", "yaw")


@dataclass(frozen=True)
class ChatterSettings:
    """The guard's thresholds (the ``[augmenter]`` table's ``chatter_*`` keys)."""

    window_ticks: int = 50
    autocorr_max: float = -0.5
    min_step_frac: float = 0.02
    swing_ticks: int = 80
    swing_switches: int = 4
    check_every: int = 10


class ChatterGuard:
    """Watches u per axis (module docstring).

    Parameters
    ----------
    settings : ChatterSettings
        The thresholds.
    limit_nm : sequence of 3 float
        The |u_a| limit per axis, N m.
    hint : str
        What to lower, named as in the law file (the law's own words).
    """

    def __init__(self, settings: ChatterSettings, limit_nm, hint: str):
        self.s = settings
        self.limit_nm = tuple(limit_nm)
        self.hint = hint
        self.n = max(settings.window_ticks, settings.swing_ticks)
        self.reset()

    def reset(self) -> None:
        """Forget the history (after a fault, or when the law is reset)."""
        self.buf = [[0.0] * self.n for _ in range(3)]
        self.head = -1
        self.count = 0

    def push(self, u_nm) -> str | None:
        """Record this tick's u (N m, per axis); the reason to trip, or None.

        Parameters
        ----------
        u_nm : sequence of 3 float
            u_a this tick (roll, pitch, yaw), N m.

        Returns
        -------
        str or None
            One line naming the axis and what was seen, when u chatters (checked every
            ``check_every`` ticks); else None.
        """
        h = self.head + 1
        if h == self.n:
            h = 0
        self.head = h
        b = self.buf
        b[0][h], b[1][h], b[2][h] = u_nm[0], u_nm[1], u_nm[2]
        self.count += 1
        if self.count % self.s.check_every:
            return None
        for i in range(3):
            lim = self.limit_nm[i]
            if lim > 0.0:
                why = self._check(i, lim)
                if why:
                    return f"chatter guard: u_a on {AXES[i]} {why}; lower {self.hint}"
        return None

    def _check(self, i: int, lim: float) -> str | None:
        """Both tests on axis ``i``, each behind a gate that costs two C-level passes: no step
        reaches the minimum when the window's range is below it, and no swing is possible
        without both limits in the window (normal flight never passes either gate)."""
        s = self.s
        x = self._last(i, max(s.window_ticks, s.swing_ticks))
        if len(x) < min(s.window_ticks, s.swing_ticks):
            return None
        hi, lo = max(x), min(x)
        edge = 0.98 * lim
        why = None
        if hi - lo >= s.min_step_frac * lim and len(x) >= s.window_ticks:
            why = self._chatter(x[len(x) - s.window_ticks:], lim)
        if why is None and hi >= edge and lo <= -edge and len(x) >= s.swing_ticks:
            why = self._swing(x[len(x) - s.swing_ticks:], lim)
        return why

    def _last(self, i: int, m: int) -> list[float]:
        """The last ``m`` samples of axis ``i``, oldest first (fewer before ``m`` arrived)."""
        m = min(m, self.count, self.n)
        b, h = self.buf[i], self.head
        start = h - m + 1
        return b[start:h + 1] if start >= 0 else b[start:] + b[:h + 1]

    def _chatter(self, x: list[float], lim: float) -> str | None:
        n = len(x)
        m = sum(x) / n
        d = [v - m for v in x]
        var = sum(v * v for v in d)
        if var <= 0.0:
            return None
        r1 = sum(a * b for a, b in zip(d[1:], d)) / var
        step = math.sqrt(sum((a - b) ** 2 for a, b in zip(x[1:], x)) / (n - 1))
        if r1 < self.s.autocorr_max and step >= self.s.min_step_frac * lim:
            return (f"alternates tick to tick (lag-1 autocorrelation {r1:.2f} over "
                    f"{n} ticks, steps of {100.0 * step / lim:.0f} % of the limit)")
        return None

    def _swing(self, x: list[float], lim: float) -> str | None:
        edge = 0.98 * lim
        sides = [1 if v >= edge else -1 for v in x if abs(v) >= edge]
        switches = sum(1 for a, b in zip(sides[1:], sides) if a != b)
        if 2 * len(sides) >= len(x) and switches >= self.s.swing_switches:
            return (f"swings between its limits (on +-{lim:.3g} N m on "
                    f"{100.0 * len(sides) / len(x):.0f} % of {len(x)} ticks, {switches} "
                    "switches)")
        return None

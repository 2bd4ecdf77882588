"""The companion's counters of one run, and the percentiles of its latencies: no I/O.

:class:`CompanionStats` (ticks, duplicates, missed and stale ticks, the drops, a 1-us histogram
of the receive-to-send latency), :func:`hist_percentile` of such a histogram and
:func:`percentile` of sorted values (the status line's p50 / p99 over a period).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

@dataclass
class CompanionStats:
    """Counters of one run (cumulative)."""

    ticks: int = 0
    duplicates: int = 0
    missed_ticks: int = 0
    stale_steps: int = 0
    stale_events: int = 0
    vehicle_restarts: int = 0
    #: times the vehicle's reports said it refuses our u_a (companion.applied), and the ticks
    #: flown stale because of it
    refused_events: int = 0
    refused_ticks: int = 0
    #: datagrams queued while connecting, skipped at the start of the run; in real time also
    #: the ticks stepped but not answered because a newer one was queued
    backlog_skipped: int = 0
    #: the run ended because no tick came from the vehicle for ``vehicle_timeout_s``
    vehicle_gone: bool = False
    commands: int = 0
    wall_s: float = 0.0
    latency_hist_us: list = field(default_factory=lambda: [0] * 20001)  # 1 us bins, last = more
    drops: Counter = field(default_factory=Counter)

    def latency_percentile_us(self, p: float) -> float:
        """The ``p``-th percentile of the receive-to-send latency, us (NaN before a tick).

        Parameters
        ----------
        p : float
            The percentile, 0..100.

        Returns
        -------
        float
            The latency, us.
        """
        return hist_percentile(self.latency_hist_us, p)

    def as_dict(self) -> dict:
        """The counters, the drops and the latency p50 / p99 and tick rate, as plain types.

        Returns
        -------
        dict
            Every counter, ``drops`` by reason, ``latency_p50_us``, ``latency_p99_us`` and
            ``ticks_per_s``.
        """
        d = {k: v for k, v in self.__dict__.items() if k not in ("latency_hist_us", "drops")}
        d["drops"] = dict(self.drops)
        d["latency_p50_us"] = self.latency_percentile_us(50)
        d["latency_p99_us"] = self.latency_percentile_us(99)
        d["ticks_per_s"] = self.ticks / self.wall_s if self.wall_s > 0 else 0.0
        return d


def hist_percentile(hist, p) -> float:
    """The ``p``-th percentile of a histogram of 1-wide bins (NaN if empty).

    Parameters
    ----------
    hist : sequence of int
        Counts per bin (bin i holds the value i).
    p : float
        The percentile, 0..100.

    Returns
    -------
    float
        The bin's value.
    """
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


def percentile(sorted_vals, p) -> float:
    """The ``p``-th percentile (nearest rank) of sorted values (NaN if empty).

    Parameters
    ----------
    sorted_vals : sequence of float
        The values, increasing.
    p : float
        The percentile, 0..100.

    Returns
    -------
    float
        The value.
    """
    if not sorted_vals:
        return float("nan")
    k = min(len(sorted_vals) - 1, max(0, int(math.ceil(p / 100.0 * len(sorted_vals))) - 1))
    return sorted_vals[k]

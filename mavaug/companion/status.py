"""The numbers and the text of ``mavaug connect``'s status line: no I/O.

:class:`StatusNumbers` is what the session says at the end of a status period;
:func:`status_line` turns them (with the period's latency percentiles, the drops, the logs' and
the ESC listener's state) into the line; :mod:`mavaug.companion.console` puts it on the
terminal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

@dataclass(frozen=True, slots=True)
class StatusNumbers:
    """What a status line shows, taken at the end of a status period.

    ``rate_hz`` and ``missed`` (missed ticks) are over the period; the rest is the state at its
    end (``t_s``: vehicle time of the last step; ``vehicle_misses``: the vehicle's SYS_STATUS
    errors_count1, None before one arrived; ``fault_reason``: None unless a fault is latched;
    ``euler_rad``: the vehicle's last ATTITUDE, roll / pitch / yaw, rad, None before one came;
    ``euler_ref_rad``: the attitude it is asked to hold, rad, None when no reference is known;
    ``u_a_limit_nm``: the augmenter's |u_a| limit per axis, N m, None: u_a shown in N m).
    """

    t_s: float
    rate_hz: float
    missed: int
    engaged: bool
    gain: float
    u_a_nm: tuple
    stale: bool
    fault_reason: str | None
    vehicle_misses: int | None
    #: the vehicle reports it is not flying our u_a (companion.applied): stale for that reason
    refused: bool = False
    #: stale events since the start (the summary's "stale events"); None = not counted
    stale_events: int | None = None
    euler_rad: tuple | None = None
    euler_ref_rad: tuple | None = None
    u_a_limit_nm: tuple | None = None


def _wrap_deg(x_rad: float) -> float:
    """An angle in degrees, wrapped to [-180, 180)."""
    return (math.degrees(x_rad) + 180.0) % 360.0 - 180.0


def _attitude_text(s: StatusNumbers) -> str:
    """``att err r.. p.. y.. deg`` (reference minus attitude) when a reference is known, else
    ``att r.. p.. y.. deg``: the attitude itself, labelled as such (``att none``: no ATTITUDE)."""
    e = s.euler_rad
    if e is None:
        return "att none"
    ref = s.euler_ref_rad
    if ref is None:
        d, label = tuple(math.degrees(x) for x in e), "att"
    else:
        d, label = tuple(_wrap_deg(r - x) for r, x in zip(ref, e)), "att err"
    return f"{label} r{d[0]:+.1f} p{d[1]:+.1f} y{d[2]:+.1f} deg"


def _u_a_text(s: StatusNumbers) -> str:
    """u_a per axis as a percentage of the augmenter's u_a limit (N m without the limit)."""
    u, lim = s.u_a_nm, s.u_a_limit_nm
    if lim is None:
        return f"u_a r{u[0]:+.3f} p{u[1]:+.3f} y{u[2]:+.3f} N m"
    pc = tuple(100.0 * x / m if m > 0.0 else 0.0 for x, m in zip(u, lim))
    return f"u_a r{pc[0]:+.1f} p{pc[1]:+.1f} y{pc[2]:+.1f} %"


def status_line(s: StatusNumbers, p50_us: float, p99_us: float, drops, log_text: str = "",
                esc=None) -> str:
    """The once-a-period status line of ``mavaug connect`` (docs/MAVLINK.md, "The status line").

    In order: vehicle time, tick rate, receive-to-send latency p50 / p99, the attitude error
    (or the attitude, labelled ``att``, when no reference is known), u_a in % of its limit,
    engagement and gain, the flags (STALE, FAULT, a stopped log), stale events, missed ticks
    and vehicle misses when there were any, the drops, the ESC listener's status. What matters
    most comes first: a terminal cuts the line at its width.

    Parameters
    ----------
    s : StatusNumbers
        The session's numbers for the period.
    p50_us, p99_us : float
        Receive-to-send latency percentiles over the period, us.
    drops : Mapping
        Decoder drops by reason (totals since the start).
    log_text : str
        What the log writers report (empty when all is well).
    esc : mavaug.can.EscBusListener, optional
        Its own short status is appended.

    Returns
    -------
    str
        The line.
    """
    parts = [f"mavaug: t={s.t_s:.1f} s", f"rate {s.rate_hz:.0f} Hz",
             f"p50/p99 {p50_us:.0f}/{p99_us:.0f} us", _attitude_text(s), _u_a_text(s),
             f"{'engaged' if s.engaged else 'disengaged'} gain {s.gain:4.2f}"]
    if s.stale:
        parts.append("STALE(vehicle refuses u_a)" if s.refused else "STALE")
    if s.fault_reason is not None:
        parts.append(f"FAULT({s.fault_reason})")
    if log_text:
        parts.append(log_text)
    if s.stale_events is not None:
        parts.append(f"stale events {s.stale_events}")
    if s.missed:
        parts.append(f"missed ticks {s.missed}")
    if s.vehicle_misses:
        parts.append(f"vehicle misses {s.vehicle_misses}")
    d = sum(drops.values())
    parts.append(f"drops {d}" + (" (" + ", ".join(f"{k} {v}" for k, v in sorted(drops.items())
                                                  if v) + ")" if d else ""))
    if esc is not None:
        parts.append(esc.status_line())
    return "  ".join(parts)

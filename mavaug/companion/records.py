"""What the companion learns, counts and logs: plain values, no I/O.

- :class:`VehicleInfo` and :func:`vehicle_from_params`: the vehicle as read at connect (its
  ``TRQ_LIM_*``, ``SIM_LOCKSTEP`` and ``SIM_RATE_HZ``, and the tick period its ``time_usec``
  stamps show), and the vehicle config the augmenter is built for; :func:`rate_param_note` and
  :func:`lockstep_param_note`, the lines that say a parameter was ignored.
- :class:`CompanionStats`: the counters of one run.
- :class:`TickLog`: one answered tick, as the runner writes it (a CSV row, the in-memory
  :class:`Recorder`); :func:`csv_columns` names the row's columns.
- :class:`StatusNumbers`: what one status line shows.
"""

from __future__ import annotations

import dataclasses
import math
import struct
from collections import Counter
from dataclasses import dataclass, field

from mavaug.columns import companion_columns
from mavaug.config import VehicleConfig
from mavaug.mavlink import codec as C
from mavaug.mavlink.params import is_plausible

#: the vehicle parameters read at connect
CONNECT_PARAMS = (*C.TORQUE_LIMIT_PARAMS, "SIM_LOCKSTEP", "SIM_RATE_HZ")
#: name -> test of a value read at connect: the values a vehicle can hold, from the parameter
#: table (torque limits in (0, 1000] N m, a lockstep flag 0 or 1, a rate in [1, 20000] Hz).
#: Anything else is dropped as ``implausible_param`` and the value still awaited.
PARAM_PLAUSIBLE = {n: (lambda v, n=n: is_plausible(n, v)) for n in CONNECT_PARAMS}


@dataclass(frozen=True)
class VehicleInfo:
    """What the companion learned about the vehicle at connect.

    ``lockstep`` is the mode the session starts in; with ``lockstep_known`` False the vehicle's
    SIM_LOCKSTEP was missing or implausible and the session decides from the vehicle's behaviour
    (:class:`~mavaug.companion.timing.LockstepProbe`). ``rate_hz`` is the control rate the law
    is built for (None: the config's); ``rate_param_hz`` what SIM_RATE_HZ said (None: not
    reported); ``rate_measured`` that the rate was checked against the ticks' ``time_usec`` at
    connect (a SIM_RATE_HZ that disagreed is reported and ignored); ``config_rate_hz`` the
    config's control rate, which the law file's ``stale_s`` is stated against (None: unknown)."""

    addr: tuple
    torque_limit_nm: tuple
    lockstep: bool
    rate_hz: float | None
    params_from_vehicle: bool
    lockstep_known: bool = True
    rate_param_hz: float | None = None
    rate_measured: bool = False
    config_rate_hz: float | None = None


#: a measured rate within this fraction of a parameter's (or the config's) agrees with it
RATE_TOLERANCE = 0.05


def rate_param_note(param_hz: float, period_us: float, steps: int) -> str:
    """The line that says the vehicle's SIM_RATE_HZ disagrees with its ticks and is ignored
    (``period_us``: the median of ``steps`` steps of their ``time_usec``)."""
    return (f"mavaug: note: the vehicle's SIM_RATE_HZ reads {param_hz:g} Hz, but its ticks' "
            f"time_usec step by {period_us:.0f} us ({1e6 / period_us:.1f} Hz, the median of "
            f"{steps} steps); ignoring SIM_RATE_HZ, using the measured rate")


def _int_bits(value: float) -> int | None:
    """The INT32 whose bytes a float32 ``value`` holds (a bytewise-encoded PARAM_VALUE)."""
    try:
        return struct.unpack("<i", struct.pack("<f", value))[0]
    except (OverflowError, struct.error):
        return None


def lockstep_param_note(value: float | None) -> str:
    """The line that says SIM_LOCKSTEP was missing (``value`` None) or implausible, and what the
    companion does instead of taking it as real time."""
    if value is None:
        what = "the vehicle did not report SIM_LOCKSTEP"
    else:
        bits = _int_bits(value)
        hint = (f"; its bytes are the INT32 {bits}: a bytewise-encoded parameter?"
                if bits is not None and bits != value and -(1 << 16) < bits < (1 << 16) else "")
        what = f"the vehicle's SIM_LOCKSTEP reads {value!r} (allowed: 0 or 1{hint})"
    return (f"mavaug: warning: {what}; not assuming real time: holding a few early answers "
            "to see whether the vehicle waits for them (lockstep) or ticks on (real time)")


def vehicle_from_params(addr, params: dict, vehicle: VehicleConfig, *,
                        implausible: dict | None = None, tick_period_us: tuple | None = None):
    """The vehicle as its parameters and its ticks describe it.

    Parameters
    ----------
    addr : tuple
        Where its HEARTBEAT came from.
    params : dict
        name -> value of the :data:`CONNECT_PARAMS` it reported (plausible values only).
    vehicle : VehicleConfig
        The nominal vehicle of the config.
    implausible : dict, optional
        name -> the last implausible value read for a parameter not in ``params`` (for the
        operator's line).
    tick_period_us : tuple, optional
        ``(period_us, steps)``: the tick period measured from the ticks' ``time_usec`` at
        connect, us, and over how many steps (:func:`~mavaug.companion.timing.median_period_us`);
        None: not enough ticks seen.

    Returns
    -------
    info : VehicleInfo
    vehicle : VehicleConfig
        ``vehicle`` with the vehicle's torque limits and its control rate (the law's nominal dt
        follows the vehicle; the physics rate is set equal to it). The rate is the measured one
        when ticks were seen (SIM_RATE_HZ, or the config's, when within :data:`RATE_TOLERANCE`
        of it), else SIM_RATE_HZ, else the config's.
    notes : list of str
        Lines for the operator: the limits were missing (the config's are used) or differ;
        SIM_RATE_HZ disagrees with the ticks (ignored); SIM_LOCKSTEP missing or implausible.
    """
    notes = []
    implausible = implausible or {}
    lim = tuple(params.get(n) for n in C.TORQUE_LIMIT_PARAMS)
    from_vehicle = all(v is not None and v > 0 for v in lim)
    if not from_vehicle:
        lim = tuple(vehicle.torque_limit_nm)
        notes.append(f"mavaug: warning: the vehicle did not report "
                     f"{', '.join(C.TORQUE_LIMIT_PARAMS)}; normalising with the config's torque "
                     f"limits {lim}")
    elif any(abs(a - b) > 1e-6 * max(1.0, b) for a, b in zip(lim, vehicle.torque_limit_nm)):
        notes.append(f"mavaug: note: vehicle torque limits {lim} N m differ from the config's "
                     f"{tuple(vehicle.torque_limit_nm)}; using the vehicle's")
    ls = params.get("SIM_LOCKSTEP")
    lockstep_known = ls is not None
    if not lockstep_known:
        notes.append(lockstep_param_note(implausible.get("SIM_LOCKSTEP")))
    lockstep = bool(ls or 0.0)
    param = params.get("SIM_RATE_HZ")
    if param is None and "SIM_RATE_HZ" in implausible:
        notes.append(f"mavaug: warning: the vehicle's SIM_RATE_HZ reads "
                     f"{implausible['SIM_RATE_HZ']!r} (allowed: [1, 20000] Hz); ignored")
    rate, measured = param, False
    if tick_period_us:
        period_us, steps = tick_period_us
        hz = 1e6 / period_us
        measured = True
        if param and abs(param - hz) > RATE_TOLERANCE * hz:
            notes.append(rate_param_note(param, period_us, steps))
            rate = hz if abs(vehicle.control_rate_hz - hz) > RATE_TOLERANCE * hz \
                else vehicle.control_rate_hz
        elif not param:
            rate = hz if abs(vehicle.control_rate_hz - hz) > RATE_TOLERANCE * hz else None
    veh = dataclasses.replace(vehicle, torque_limit_nm=tuple(float(x) for x in lim))
    if rate and abs(rate - veh.control_rate_hz) > 1e-6:
        veh = dataclasses.replace(veh, control_rate_hz=float(rate), physics_rate_hz=float(rate))
    info = VehicleInfo(addr, tuple(float(x) for x in lim), lockstep, rate, from_vehicle,
                       lockstep_known, param, measured, vehicle.control_rate_hz)
    return info, veh, notes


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
        """The ``p``-th percentile of the receive-to-send latency, us (NaN before a tick)."""
        return hist_percentile(self.latency_hist_us, p)

    def as_dict(self) -> dict:
        """The counters, the drops and the latency p50 / p99 and tick rate, as plain types."""
        d = {k: v for k, v in self.__dict__.items() if k not in ("latency_hist_us", "drops")}
        d["drops"] = dict(self.drops)
        d["latency_p50_us"] = self.latency_percentile_us(50)
        d["latency_p99_us"] = self.latency_percentile_us(99)
        d["ticks_per_s"] = self.ticks / self.wall_s if self.wall_s > 0 else 0.0
        return d


def hist_percentile(hist, p) -> float:
    """The ``p``-th percentile of a histogram of 1-wide bins (NaN if empty)."""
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
    """The ``p``-th percentile (nearest rank) of sorted values (NaN if empty)."""
    if not sorted_vals:
        return float("nan")
    k = min(len(sorted_vals) - 1, max(0, int(math.ceil(p / 100.0 * len(sorted_vals))) - 1))
    return sorted_vals[k]


def csv_columns(estimate_names, n_motors_esc: int | None) -> list:
    """The columns of the tick CSV: :meth:`TickLog.csv_row` fills them in this order.

    The scheme is :mod:`mavaug.columns` (docs/LOGS.md): ``omega_<axis>_rad_s``,
    ``u_b_<axis>_nm``, ``u_a_<axis>_nm``, each estimate as ``<name>_<axis>[_<unit>]``.

    Parameters
    ----------
    estimate_names : iterable of str
        The law's estimates (one vector of 3 each).
    n_motors_esc : int, optional
        Motors of the DroneCAN ESC listener, or None without one.
    """
    return companion_columns(estimate_names, n_motors_esc)


@dataclass(slots=True)
class TickLog:
    """One answered tick: what the runner logs (vectors are roll / pitch / yaw tuples)."""

    time_usec: int
    omega_rad_s: tuple
    u_b_nm: tuple
    u_a_nm: tuple
    euler_rad: tuple
    engaged: bool
    gain: float
    stale: bool
    fault: bool
    stale_events: int
    estimates: dict          # name -> 3 floats, the law's estimates after the step
    esc: dict | None         # the ESC listener's status(), or None without one

    def csv_row(self, latency_us: float) -> list:
        """The values of :func:`csv_columns`, with the receive-to-send ``latency_us``."""
        t_us = self.time_usec
        row = [t_us, t_us * 1e-6, latency_us, *self.omega_rad_s, *self.u_b_nm, *self.u_a_nm,
               *self.euler_rad, 1 if self.engaged else 0, self.gain, 1 if self.stale else 0,
               1 if self.fault else 0, self.stale_events]
        for v in self.estimates.values():
            row += v
        es = self.esc
        if es is not None:
            row += [*es["d_hat_pct"], es["faulty_motor"] or 0]
        return row


class Recorder:
    """Per-tick records kept in memory (for the demo and tests): lists of floats / tuples."""

    def __init__(self):
        self.time_usec, self.omega, self.u_b, self.u_a, self.euler = [], [], [], [], []
        self.gain, self.estimates = [], {}

    def add(self, tick: TickLog) -> None:
        """Append one tick."""
        self.time_usec.append(tick.time_usec)
        self.omega.append(tick.omega_rad_s)
        self.u_b.append(tick.u_b_nm)
        self.u_a.append(tick.u_a_nm)
        self.euler.append(tick.euler_rad)
        self.gain.append(tick.gain)
        for k, v in tick.estimates.items():
            self.estimates.setdefault(k, []).append(v)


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

"""The plain data of the vehicle's MAVLink session: its config, its counters, its outputs.

:class:`EndpointConfig` and :class:`EndpointStats` are re-exported by :mod:`sitl_plant.endpoint`
(their public home); :class:`Send`, :class:`Others` and :data:`EVERYONE` say where a
:class:`sitl_plant.session.PlantSession` wants its frames to go, :class:`TickResult` what one of
its ticks flew.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import NamedTuple

from mavaug.columns import VEHICLE_COLUMNS
from mavaug.mavlink import codec as C


@dataclass
class EndpointConfig:
    """How the endpoint runs (see :mod:`sitl_plant.endpoint`)."""

    lockstep: bool = True
    duration_s: float | None = None          # vehicle time; None = until stopped
    ua_timeout_s: float = 0.02
    lockstep_timeout_s: float = 0.5
    #: lockstep: after publishing a tick, poll the UDP sockets without sleeping for up to this
    #: (wall) before waiting in select; the echo usually comes well within it, so no wake-up is
    #: paid for. Only with a CPU to spare (mavaug.mavlink.spin.Spinner); 0: never
    lockstep_spin_s: float = 0.0005
    wait_companion_s: float = 0.0            # before tick 0, wait this long (wall) for a companion
    heartbeat_period_s: float = 1.0
    servo_rate_hz: float = 50.0
    #: the peers other than the companion (ground stations; all peers until a companion is
    #: heard) get the per-tick streams at this rate of vehicle time, Hz, like PX4's "normal"
    #: links beside its "onboard" one; the companion gets every tick. 0: all get every tick
    gcs_stream_hz: float = 50.0
    max_lag_s: float = 0.1
    companions: tuple = (C.COMPANION,)
    #: every transition of the applied u_a (fallback, resume, companion death) moves at most
    #: this fraction of the torque limit per second (sitl_plant.ua_guard): 1 % a tick at 500 Hz
    ua_slew_frac_per_s: float = 5.0
    #: while tracking, the applied u_a moves at most this fraction of the torque limit per
    #: second (or ``ua_slew_frac_per_s`` if larger): 5 % a tick at 500 Hz, above the laws' own
    #: largest per-tick change (0.93 % over the vehicle family and its faults, 3.9 % at the
    #: paper-load's 0.5 kg step: docs/MAVLINK.md), so it bounds a spoofed or glitched u_a and
    #: not a law
    ua_track_frac_per_s: float = 25.0


@dataclass
class EndpointStats:
    """Counters of one run."""

    ticks: int = 0
    wall_s: float = 0.0
    lockstep_hits: int = 0
    lockstep_misses: int = 0
    late_u_a: int = 0
    future_u_a: int = 0
    ua_applied_ticks: int = 0
    ua_timeout_ticks: int = 0
    ua_limited_ticks: int = 0        # ticks on which a transition's rate limit held u_a back
    ua_track_limited_ticks: int = 0  # ticks on which the tracking bound held u_a back
    #: frames of the companion's identity from a peer other than the one holding the vehicle,
    #: per peer ("host:port")
    other_companions: dict = field(default_factory=dict)
    drain_cut: int = 0               # drains that left datagrams waiting (their budget spent)
    turned_away: int = 0             # datagrams dropped unread: their source sent only garbage
    sources_blocked: int = 0         # times a source was blocked (mavaug.mavlink.gate)
    overruns: int = 0
    param_sets: int = 0
    param_rejected: int = 0
    commands: int = 0
    forwarded: int = 0
    busy_s: float = 0.0
    drops: Counter = field(default_factory=Counter)
    #: per stream link (its URL): bytes, and a TCP server's slot refusals (pending_evicted,
    #: idle_closed, refused_full)
    links: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k not in ("drops", "other_companions")}
        d["other_companions"] = dict(self.other_companions)
        d["drops"] = dict(self.drops)
        d["ticks_per_s"] = self.ticks / self.wall_s if self.wall_s > 0 else 0.0
        return d


class Others(NamedTuple):
    """Destination: every peer but ``peer`` (what the companion publishes, passed on)."""

    peer: object


class _Everyone:
    __slots__ = ()

    def __repr__(self) -> str:
        return "EVERYONE"


#: Destination: every peer of every link (the tick's datagram, heartbeats)
EVERYONE = _Everyone()


class Send(NamedTuple):
    """``frames``, joined into one datagram, to ``to``: a peer, :data:`EVERYONE` or
    :class:`Others`. ``relayed``: frames received from another peer and passed on (counted in
    ``forwarded``, not logged again)."""

    to: object
    frames: tuple
    relayed: bool = False


#: one row per tick: the signals the in-process engine records (the true attitude at t_k, before
#: the step), whether a u_a was applied, and the vehicle time its echo named (-1: none); names
#: and units in docs/LOGS.md (the scheme of :mod:`mavaug.columns`)
TICK_COLUMNS = VEHICLE_COLUMNS


class TickResult(NamedTuple):
    """What :meth:`PlantSession.end_tick` flew: u_a (N m), and the echo it answered (-1: none);
    ``row`` (:data:`TICK_COLUMNS`) when asked for. (A named tuple: one is made per tick.)"""

    tick: int
    t_s: float
    u_a_nm: tuple
    echo_us: int
    row: tuple | None = None

    @property
    def u_a_applied(self) -> bool:
        return self.echo_us >= 0

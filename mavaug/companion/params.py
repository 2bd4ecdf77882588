"""The companion's own MAVLink parameters: the law's main gains and the augmenter's limits.

A ground station sees the vehicle's parameters (:mod:`mavaug.mavlink.codec.params`) and, from the
companion's component (1/191, :data:`~mavaug.mavlink.codec.COMPANION`), these:
:data:`COMPANION_PARAMS` gives each its name (at most 16 characters), MAVLink type, unit,
meaning and the law-file key it shows. The values are the law file's as the companion flies
it (``MAVAUG_L1_K`` is the filter gain K = k_filter_x_act / tau_act, 1/s, on the vehicle as
measured at connect). docs/MAVLINK.md, "Companion parameters", lists the same rows
(``tests/unit/test_companion_params.py``).

Every one is **read-only**. The adaptation bandwidths, K, L and the bounds are what the
preflight (mavaug/analysis/preflight.py: the discrete stability of the adaptation, the L1
certificate) was run on before the law was let fly; a change in flight would skip it. The
augmenter's limits bound u_a. A PARAM_SET of any of them is answered with PARAM_VALUE holding
the unchanged value and a STATUSTEXT saying it is read-only: to change one, edit the law file
and restart ``mavaug connect`` (the preflight then checks the new file).

:class:`ParamServer` is the protocol, without I/O: the session hands it each PARAM_REQUEST_LIST,
PARAM_REQUEST_READ and PARAM_SET addressed to the companion (:func:`for_companion`); it queues
the answers, and the session's timer poll takes a few at a time (:meth:`ParamServer.take`), so
that a list of 30 PARAM_VALUE is never encoded between a tick's arrival and its answer.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from mavaug.laws.settings import nominal_model
from mavaug.mavlink import codec, mavlink2
from mavaug.mavlink.codec.params import INT32, REAL32
from mavaug.mavlink.codec.peer_text import printable

#: MAVAUG_LAW's value for each built-in law; -1 for a law registered at run time
LAW_CODES = {"off": 0, "l1": 1, "mrac": 2}
#: PARAM_VALUE frames (or STATUSTEXT) encoded per timer poll at most
BURST = 8
#: queued answers at most (a flood of requests cannot grow the queue without bound)
MAX_QUEUED = 256
_TEXT_CHARS = 50   # a STATUSTEXT's text field


@dataclass(frozen=True, slots=True)
class ParamRow:
    """One companion parameter: its name, MAVLink type, unit, meaning and the law-file key it
    shows (``key``; a derived value names its formula). ``get(law_file, vehicle)`` reads it."""

    name: str
    mav_type: int
    unit: str
    key: str
    meaning: str
    get: Callable


def _path(key: str) -> Callable:
    """A getter of the law-file key ``key`` (``law.bounds.lam[0]``: element 0 of a list)."""
    head, _, index = key.partition("[")
    parts = head.split(".")
    k = int(index.rstrip("]")) if index else None

    def get(law_file, _vehicle):
        v = law_file
        for p in parts:
            v = getattr(v, p)
        return float(v if k is None else v[k])
    return get


def _row(name, mav_type, unit, key, meaning) -> ParamRow:
    return ParamRow(name, mav_type, unit, key, meaning, _path(key))


def _l1_k_1_s(law_file, vehicle) -> float:
    """K = k_filter_x_act / tau_act, 1/s (tau_act of the law's nominal model on ``vehicle``)."""
    return law_file.law.k_filter_x_act / nominal_model(law_file.law, vehicle).actuator_time_s


def _bounds(prefix: str, pairs) -> tuple:
    rows = []
    for short, key, unit, what in pairs:
        for end, i in (("LO", 0), ("HI", 1)):
            rows.append(_row(f"{prefix}_{short}_{end}", REAL32, unit, f"law.bounds.{key}[{i}]",
                             f"{'lower' if i == 0 else 'upper'} bound of {what}"))
    return tuple(rows)


_AXES = (("R", 0, "roll"), ("P", 1, "pitch"), ("Y", 2, "yaw"))

#: every law's: its kind and the augmenter's limits
COMMON = (
    ParamRow("MAVAUG_LAW", INT32, "1", "law.kind",
             "the law: 0 off, 1 l1, 2 mrac, -1 another registered law",
             lambda lf, _v: float(LAW_CODES.get(lf.law.kind, -1))),
    *(_row(f"MAVAUG_UA_LIM_{a}", REAL32, "1", f"augmenter.u_a_limit_frac[{i}]",
           f"u_a limit (either sign), {axis}, a fraction of the torque limit")
      for a, i, axis in _AXES),
    _row("MAVAUG_RAMP_S", REAL32, "s", "augmenter.ramp_s", "engage and disengage ramp"),
    _row("MAVAUG_RATE_LIM", REAL32, "1/s", "augmenter.rate_limit_frac_per_s",
         "u_a's rate limit in a transition, fractions of the torque limit per second"),
    _row("MAVAUG_STALE_S", REAL32, "s", "augmenter.stale_s",
         "input older than this (in the config's periods) is stale: u_a fades out"),
)

#: the L1 law's (docs/LAWS.md)
L1 = (
    ParamRow("MAVAUG_L1_K", REAL32, "1/s", "law.k_filter_x_act / tau_act",
             "the filter gain K of C(s) as flown (tau_act = lag + delay + dt / 2)", _l1_k_1_s),
    _row("MAVAUG_L1_K_XACT", REAL32, "1", "law.k_filter_x_act", "K tau_act, as in the file"),
    _row("MAVAUG_L1_L", REAL32, "1/s", "law.l_gain_1_s", "predictor gain L (Eq. 29)"),
    _row("MAVAUG_L1_EPS", REAL32, "1", "law.eps", "projection tolerance"),
    ParamRow("MAVAUG_L1_ORDER", INT32, "1", "law.filter_order", "order of C(s): 1 or 2",
             _path("law.filter_order")),
    *(_row(f"MAVAUG_L1_W_{short}", REAL32, "1", f"law.adaptation_x_tick.{key}",
           f"adaptation bandwidth of {key} times the tick, omega dt")
      for short, key in (("A1", "alpha1"), ("A2", "alpha2"), ("A3", "alpha3"), ("LAM", "lam"),
                         ("SIG", "sigma"))),
    *_bounds("MAVAUG_L1", (("A1", "alpha1_1_s", "1/s", "alpha1 / I0"),
                           ("A2", "alpha2", "1", "alpha2"),
                           ("A3", "alpha3_frac", "1", "(alpha3 + H0) / I0"),
                           ("LAM", "lam", "1", "lambda"),
                           ("SIG", "sigma_frac", "1", "sigma / torque limit"))),
)

#: the MRAC's (mavaug/laws/mrac_observer.py)
MRAC = (
    _row("MAVAUG_MR_L_XACT", REAL32, "1", "law.l_gain_x_act", "observer gain L tau_act"),
    _row("MAVAUG_MR_EPS", REAL32, "1", "law.eps", "projection tolerance"),
    *(_row(f"MAVAUG_MR_W_{short}", REAL32, "1", f"law.adaptation_x_act.{key}",
           f"adaptation bandwidth of {key} times tau_act")
      for short, key in (("OM", "theta_omega"), ("UB", "theta_ub"), ("F", "theta_f"),
                         ("SIG", "theta_sigma"))),
    *_bounds("MAVAUG_MR", (("OM", "theta_omega_1_s", "1/s", "theta_omega / I0"),
                           ("UB", "theta_ub", "1", "theta_ub"),
                           ("F", "theta_f_frac", "1", "(theta_f + H0) / I0"),
                           ("SIG", "theta_sigma_frac", "1", "theta_sigma / torque limit"))),
)

#: law kind -> its rows after :data:`COMMON` (a kind not here has the common rows only)
BY_LAW = {"l1": L1, "mrac": MRAC}
#: every row, for the docs' table
COMPANION_PARAMS = COMMON + L1 + MRAC


def rows_for(kind: str) -> tuple:
    """The parameters a companion flying the law ``kind`` serves, in PARAM_VALUE index order.

    Parameters
    ----------
    kind : str
        A law name.

    Returns
    -------
    tuple of ParamRow
        The rows.
    """
    return COMMON + BY_LAW.get(kind, ())


def values(law_file, vehicle) -> tuple:
    """``((row, value), ...)`` for ``law_file`` flown on ``vehicle`` (the session's).

    Parameters
    ----------
    law_file : LawFile
        The law flown.
    vehicle : VehicleConfig
        The vehicle it is built for.

    Returns
    -------
    tuple of (ParamRow, float)
        Each row with its value, in its unit.
    """
    return tuple((r, r.get(law_file, vehicle)) for r in rows_for(law_file.law.kind))


def for_companion(ev) -> bool:
    """A PARAM_* request addressed to the companion: to 1/191, or to component 0 (all) of its
    system or of every system.

    Parameters
    ----------
    ev : ParamRequestList, ParamRequestRead or ParamSet
        The request.

    Returns
    -------
    bool
        The companion answers it.
    """
    ts, tc = ev.target_system, ev.target_component
    return (ts, tc) == codec.COMPANION or (ts in (0, codec.COMPANION[0]) and tc == 0)


class ParamServer:
    """PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET to the companion, answered.

    Parameters
    ----------
    law_file : LawFile
    vehicle : VehicleConfig
        As the session flies them (:meth:`update` when it rebuilds the law).
    """

    def __init__(self, law_file, vehicle):
        self._queue: deque = deque()     # (what, to): an index, or a STATUSTEXT's text
        self.update(law_file, vehicle)
        #: PARAM_SETs refused, requests dropped because the queue was full
        self.refused = self.overflow = 0

    def update(self, law_file, vehicle) -> None:
        """The law the session flies now (its values are read again).

        Parameters
        ----------
        law_file : LawFile
            The law flown.
        vehicle : VehicleConfig
            The vehicle it is built for.
        """
        self._values = values(law_file, vehicle)
        self._index = {r.name: i for i, (r, _) in enumerate(self._values)}

    @property
    def pending(self) -> bool:
        """Answers are waiting for :meth:`take`."""
        return bool(self._queue)

    def value(self, name: str) -> float:
        """The value served for ``name`` (KeyError if the companion has no such parameter).

        Parameters
        ----------
        name : str
            The parameter.

        Returns
        -------
        float
            Its value, in its unit.

        Raises
        ------
        KeyError
            No such parameter.
        """
        return self._values[self._index[name]][1]

    def request(self, ev, to) -> str | None:
        """Queue the answers to the request ``ev`` (a ParamRequestList, ParamRequestRead or
        ParamSet) from ``to``; a line for the operator when a PARAM_SET is refused.

        Parameters
        ----------
        ev : ParamRequestList, ParamRequestRead or ParamSet
            The request.
        to : tuple
            The asker's (system id, component id).

        Returns
        -------
        str or None
            The line.
        """
        tp = type(ev)
        if tp is codec.ParamSet:
            return self._set(ev, to)
        if tp is codec.ParamRequestList:
            self._put([(i, to) for i in range(len(self._values))])
            return None
        i = ev.param_index if ev.param_index >= 0 else self._index.get(ev.param_id)
        if i is None or not 0 <= i < len(self._values):
            self._put([(f"PARAM_REQUEST_READ {printable(ev.param_id, 16)}: unknown", to)])
        else:
            self._put([(i, to)])
        return None

    def _set(self, ev, to) -> str:
        """Refuse a PARAM_SET: a STATUSTEXT, and the unchanged PARAM_VALUE of a known name."""
        self.refused += 1
        name = printable(ev.param_id, 16)
        i = self._index.get(ev.param_id)
        if i is None:
            self._put([(f"{name} rejected: unknown parameter", to)])
            return f"mavaug: PARAM_SET {name} refused: the companion has no such parameter"
        self._put([(f"{name}={ev.value:g} rejected: read-only", to), (i, to)])
        return (f"mavaug: PARAM_SET {name} = {ev.value:g} refused: the companion's parameters "
                f"are read-only in flight (it keeps {self._values[i][1]:g}; edit the law file "
                "and restart to change it)")

    def _put(self, items) -> None:
        """Queue ``items`` whole, or none of them when the queue would exceed MAX_QUEUED."""
        if len(self._queue) + len(items) > MAX_QUEUED:
            self.overflow += 1
            return
        self._queue.extend(items)

    def take(self, enc, n: int = BURST) -> list:
        """Up to ``n`` queued answers, encoded: ``[(frames, to), ...]``, one datagram each.

        Parameters
        ----------
        enc : Encoder
            The companion's encoder.
        n : int
            The most answers taken.

        Returns
        -------
        list of (tuple of bytes, tuple)
            Each answer's frames and its receiver.
        """
        out = []
        q = self._queue
        count = len(self._values)
        while q and len(out) < n:
            what, to = q.popleft()
            if isinstance(what, str):
                frame = enc.statustext(mavlink2.MAV_SEVERITY_WARNING, what[:_TEXT_CHARS])
            else:
                row, v = self._values[what]
                frame = enc.param_value(row.name, v, row.mav_type, count, what)
            out.append(((frame,), to))
        return out

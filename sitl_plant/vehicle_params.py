"""The vehicle's parameters bound to a :class:`sitl_plant.sim.Plant` and its endpoint's config.

Names, MAVLink types, ranges and access come from the table in :mod:`mavaug.mavlink.codec.params`;
this module only says how each row reads and writes the plant (the getters and setters). A row
the table declares read-write gets a setter here, a read-only row none; :func:`bind` refuses a
table row it has no binding for, so the vehicle serves exactly the table.
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Callable

from mavaug.mavlink import codec
from mavaug.mavlink.codec import params
from mavaug.mavlink import mavlink2
from mavaug.mavlink.codec.peer_text import printable

#: characters of a received parameter id shown at most in a log line or STATUSTEXT (16 on the wire)
NAME_CHARS = 40


@dataclass(frozen=True, slots=True)
class BoundParam:
    """A parameter of the table with its getter and (read-write only) setter."""

    spec: params.ParamSpec
    get: Callable[[], float]
    set: Callable[[float], None] | None   # raises ValueError with the reason; None: read-only


def _bindings(plant, cfg, limit_nm) -> dict:
    """table row name -> function(motor) -> (getter, setter or None)."""
    p = plant
    b = {
        "MAVAUG_D{i}": lambda i: ((lambda: p.faults.d_pct[i - 1]),
                                  (lambda v: p.set_motor_d(i, v))),
        "MAVAUG_LOAD{i}": lambda i: ((lambda: p.faults.load_kg[i - 1]),
                                     (lambda v: p.set_load(i, v))),
        "SIM_ENGINE_FAIL": lambda _: ((lambda: float(p.faults.engine_fail_mask)),
                                      (lambda v: p.set_engine_fail(int(v), p.faults.engine_mul))),
        "SIM_ENGINE_MUL": lambda _: ((lambda: p.faults.engine_mul),
                                     (lambda v: p.set_engine_fail(p.faults.engine_fail_mask, v))),
        "SIM_LOCKSTEP": lambda _: ((lambda: 1.0 if cfg.lockstep else 0.0), None),
        "SIM_RATE_HZ": lambda _: ((lambda: 1.0 / p.dt_s), None),
        "MAVAUG_UA_TOUT": lambda _: ((lambda: cfg.ua_timeout_s),
                                     (lambda v: setattr(cfg, "ua_timeout_s", float(v)))),
        "MAVAUG_LS_TOUT": lambda _: ((lambda: cfg.lockstep_timeout_s),
                                     (lambda v: setattr(cfg, "lockstep_timeout_s", float(v)))),
    }
    for k, name in enumerate(codec.TORQUE_LIMIT_PARAMS):
        b[name] = lambda _, k=k: ((lambda: limit_nm[k]), None)
    return b


def bind(plant, cfg, limit_nm) -> list[BoundParam]:
    """The table's parameters for ``plant`` (its number of motors), in index order.

    Parameters
    ----------
    plant : Plant
        The vehicle.
    cfg : EndpointConfig
        The endpoint's settings the parameters read or set.
    limit_nm : Vec3
        The torque limit, N m (the wire's normalisation).

    Returns
    -------
    list of BoundParam
        Each parameter's spec with its getter and setter (None: read-only).

    Raises
    ------
    RuntimeError
        A table row has no binding, or its access differs from the binding's.
    """
    b = _bindings(plant, cfg, limit_nm)
    out = []
    for spec in params.vehicle_params(plant.n_motors):
        make = b.get(spec.key)
        if make is None:
            raise RuntimeError(f"parameter {spec.name}: no binding to the plant")
        get, set_ = make(spec.motor)
        if (set_ is None) != spec.read_only:
            raise RuntimeError(f"parameter {spec.name}: the table and the binding disagree "
                               "on read-only")
        out.append(BoundParam(spec, get, set_))
    return out


class ParamStore:
    """The bound parameters: index, read, checked write, and the answers to PARAM_* messages."""

    def __init__(self, plant, cfg, limit_nm):
        self.params = bind(plant, cfg, limit_nm)
        self.index = {q.spec.name: i for i, q in enumerate(self.params)}

    def __len__(self) -> int:
        return len(self.params)

    def value(self, name: str) -> float:
        """The current value of ``name`` (KeyError if unknown).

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
            An unknown name.
        """
        return float(self.params[self.index[name]].get())

    def set(self, name: str, value: float) -> str | None:
        """Set ``name``; None when accepted, else why it was rejected (fits a STATUSTEXT; a
        received name is shown with its control characters escaped, a NaN or inf value is
        refused as not finite).

        Parameters
        ----------
        name : str
            The parameter.
        value : float
            The new value, in its unit.

        Returns
        -------
        str or None
            None, or the reason.
        """
        i = self.index.get(name)
        if i is None:
            return f"{printable(name, NAME_CHARS)} rejected: unknown parameter"
        q = self.params[i]
        head = f"{name}={value:g} rejected:"
        why = q.spec.refusal(value)
        if why is not None:
            return f"{head} {why}"
        try:
            q.set(value)
        except ValueError as exc:
            return f"{head} {exc}"
        return None

    def value_frame(self, enc, i: int) -> bytes:
        """PARAM_VALUE of parameter ``i`` (its name, the value held, type, count, index).

        Parameters
        ----------
        enc : Encoder
            The vehicle's encoder.
        i : int
            The parameter's index.

        Returns
        -------
        bytes
            The frame.
        """
        q = self.params[i]
        return enc.param_value(q.spec.name, float(q.get()), q.spec.mav_type, len(self.params), i)


    def answer(self, enc, ev, stats, time_s: float, log) -> list:
        """The datagrams (tuples of frames) answering a PARAM_REQUEST_LIST (one PARAM_VALUE
        each), PARAM_REQUEST_READ (PARAM_VALUE, or a STATUSTEXT for an unknown one) or
        PARAM_SET (PARAM_VALUE of the value now held; a rejection also a STATUSTEXT, logged and
        counted in ``stats``) addressed to the vehicle at vehicle time ``time_s``.

        Parameters
        ----------
        enc : Encoder
            The vehicle's encoder.
        ev : event
            The PARAM_REQUEST_LIST, PARAM_REQUEST_READ or PARAM_SET event.
        stats : EndpointStats
            Counts the sets and rejections.
        time_s : float
            Vehicle time, s (for the log line).
        log : callable
            Called with each PARAM_SET's line (accepted or rejected).

        Returns
        -------
        list of tuple of bytes
            The datagrams, each a tuple of frames.
        """
        tp = type(ev)
        if tp is codec.ParamRequestList:
            return [(self.value_frame(enc, i),) for i in range(len(self.params))]
        if tp is codec.ParamRequestRead:
            i = ev.param_index if ev.param_index >= 0 else self.index.get(ev.param_id)
            if i is None or not 0 <= i < len(self.params):
                return [(enc.statustext(mavlink2.MAV_SEVERITY_WARNING, f"PARAM_REQUEST_READ "
                                        f"{printable(ev.param_id, NAME_CHARS)}: unknown"),)]
            return [(self.value_frame(enc, i),)]
        stats.param_sets += 1  # PARAM_SET
        reason = self.set(ev.param_id, ev.value)
        frames = []
        if reason is not None:
            stats.param_rejected += 1
            log(f"sitl-plant: t={time_s:.3f} s PARAM_SET {reason}")
            frames.append(enc.statustext(mavlink2.MAV_SEVERITY_ERROR, reason[:50]))
        else:
            log(f"sitl-plant: t={time_s:.3f} s PARAM_SET {ev.param_id} = {ev.value:g}")
        i = self.index.get(ev.param_id)
        if i is not None:
            frames.append(self.value_frame(enc, i))
        return [tuple(frames)]

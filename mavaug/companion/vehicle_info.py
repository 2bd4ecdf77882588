"""The vehicle as the companion reads it at connect: plain values, no I/O.

:class:`VehicleInfo` and :func:`vehicle_from_params`: the vehicle's ``TRQ_LIM_*``,
``SIM_LOCKSTEP`` and ``SIM_RATE_HZ`` (:data:`CONNECT_PARAMS`, each checked by
:data:`PARAM_PLAUSIBLE`), the tick period its ``time_usec`` stamps show, and the vehicle config
the augmenter is built for; :func:`rate_param_note` and :func:`lockstep_param_note`, the lines
that say a parameter was ignored.
"""

from __future__ import annotations

import dataclasses
import struct
from dataclasses import dataclass

from mavaug.config import VehicleConfig
from mavaug.mavlink import codec
from mavaug.mavlink.codec.params import is_plausible

#: the vehicle parameters read at connect
CONNECT_PARAMS = (*codec.TORQUE_LIMIT_PARAMS, "SIM_LOCKSTEP", "SIM_RATE_HZ")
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
    (``period_us``: the median of ``steps`` steps of their ``time_usec``).

    Parameters
    ----------
    param_hz : float
        SIM_RATE_HZ as the vehicle reports it, Hz.
    period_us : float
        The measured tick period, us.
    steps : int
        The steps it is the median of.

    Returns
    -------
    str
        The line.
    """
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
    companion does instead of taking it as real time.

    Parameters
    ----------
    value : float or None
        SIM_LOCKSTEP as the vehicle reports it.

    Returns
    -------
    str
        The line.
    """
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
    lim = tuple(params.get(n) for n in codec.TORQUE_LIMIT_PARAMS)
    from_vehicle = all(v is not None and v > 0 for v in lim)
    if not from_vehicle:
        lim = tuple(vehicle.torque_limit_nm)
        notes.append(f"mavaug: warning: the vehicle did not report "
                     f"{', '.join(codec.TORQUE_LIMIT_PARAMS)}; normalising with the config's "
                     f"torque limits {lim}")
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

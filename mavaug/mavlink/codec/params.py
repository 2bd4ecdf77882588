"""The vehicle's parameters, declared once: the wire contract of PARAM_SET / PARAM_VALUE.

Like PX4's ``*_params.yaml``: one declarative table, :data:`PARAM_TABLE`, gives each parameter
of the vehicle (the bundled SITL, sysid 1 / compid 1) its name, MAVLink type, range, access,
unit and meaning. Everything else reads it:

- the vehicle serves exactly :func:`vehicle_params` (``sitl_plant``), in that order (the
  PARAM_VALUE index), and refuses a PARAM_SET for the reason :meth:`ParamSpec.refusal` gives;
- the companion trusts a value it reads at connect only if :func:`is_plausible`;
- the command line tools refuse, before anything is sent, a value outside :func:`settable_range`;
- docs/MAVLINK.md's parameter table lists the same rows (``tests/unit/test_param_table.py``).

The range of a read-write parameter is what a PARAM_SET must respect; the range of a read-only
one is what a vehicle can hold (a value outside it is a forged or corrupt PARAM_VALUE). A name
with ``{i}`` stands for one parameter per motor (or arm), i = 1..n_motors.

The torque normalisation of the wire (docs/DESIGN.md section 3) lives here too, beside the
``TRQ_LIM_*`` parameters it uses: :func:`normalise_torque` and :func:`denormalise_torque`.

This module is part of the wire layer: it imports neither the vehicle nor the companion.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from collections.abc import Callable

from mavaug.mavlink import mavlink2 as _m

REAL32 = _m.MAV_PARAM_TYPE_REAL32
INT32 = _m.MAV_PARAM_TYPE_INT32
TYPE_NAMES = {REAL32: "REAL32", INT32: "INT32"}

#: motors (and arms) of the frames the plant flies (plus and x quads); the CLI's 1..N_MOTORS
N_MOTORS = 4


@dataclass(frozen=True, slots=True)
class Range:
    """A closed interval [lo, hi], or (lo, hi] with ``lo_open``."""

    lo: float
    hi: float
    lo_open: bool = False

    def __contains__(self, value: float) -> bool:
        above = self.lo < value if self.lo_open else self.lo <= value
        return above and value <= self.hi

    def __str__(self) -> str:
        return f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}]"


def _motor_mask(n_motors: int) -> Range:
    return Range(0.0, float((1 << n_motors) - 1))


@dataclass(frozen=True, slots=True)
class ParamDef:
    """One row of :data:`PARAM_TABLE`. ``name`` may hold ``{i}`` (one per motor); ``range`` may
    be a function of the number of motors."""

    name: str
    mav_type: int
    range: Range | Callable[[int], Range]
    read_only: bool
    unit: str
    meaning: str

    @property
    def per_motor(self) -> bool:
        return "{i}" in self.name

    def range_for(self, n_motors: int = N_MOTORS) -> Range:
        """The row's range on a vehicle with ``n_motors`` motors.

        Parameters
        ----------
        n_motors : int
            The vehicle's motors (a range such as a motor mask's depends on it).

        Returns
        -------
        Range
            The allowed values, in the parameter's unit.
        """
        r = self.range
        return r if isinstance(r, Range) else r(n_motors)


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One parameter of a vehicle with ``n_motors`` motors: a row of the table made concrete.

    ``key`` is the table row's name (``MAVAUG_D{i}``), ``motor`` the i of a per-motor one
    (1-based; None otherwise)."""

    name: str
    mav_type: int
    range: Range
    read_only: bool
    unit: str
    meaning: str
    key: str
    motor: int | None = None

    def refusal(self, value: float) -> str | None:
        """Why a PARAM_SET of ``value`` must be refused (read-only, not finite, out of range,
        not an integer for INT32), or None if it may be applied.

        Parameters
        ----------
        value : float
            The value asked for, in the parameter's unit.

        Returns
        -------
        str or None
            The reason, or None.
        """
        if self.read_only:
            return "read-only"
        if not math.isfinite(value):
            return "not finite"
        if value not in self.range:
            return f"allowed {self.range}"
        if self.mav_type == INT32 and value != int(value):
            return "must be an integer"
        return None


#: Every vehicle parameter, in PARAM_VALUE index order (per-motor rows expand in place).
PARAM_TABLE: tuple[ParamDef, ...] = (
    ParamDef("MAVAUG_D{i}", REAL32, Range(-100.0, 100.0), False, "%",
             "throttle offset d of motor i, percentage points (paper Eq. 39)"),
    ParamDef("MAVAUG_LOAD{i}", REAL32, Range(0.0, 10.0), False, "kg",
             "point mass at the tip of arm i"),
    ParamDef("SIM_ENGINE_FAIL", INT32, _motor_mask, False, "bitmask",
             "ArduPilot SITL name: the motors SIM_ENGINE_MUL acts on (bit i-1 = motor i)"),
    ParamDef("SIM_ENGINE_MUL", REAL32, Range(0.0, 2.0), False, "1",
             "ArduPilot SITL name: multiplier on those motors' throttle"),
    ParamDef("TRQ_LIM_R", REAL32, Range(0.0, 1000.0, lo_open=True), True, "N m",
             "roll torque limit: the wire normalisation"),
    ParamDef("TRQ_LIM_P", REAL32, Range(0.0, 1000.0, lo_open=True), True, "N m",
             "pitch torque limit: the wire normalisation"),
    ParamDef("TRQ_LIM_Y", REAL32, Range(0.0, 1000.0, lo_open=True), True, "N m",
             "yaw torque limit: the wire normalisation"),
    ParamDef("SIM_LOCKSTEP", INT32, Range(0.0, 1.0), True, "1",
             "1 lockstep, 0 real time (mavaug reads it at connect)"),
    ParamDef("SIM_RATE_HZ", REAL32, Range(1.0, 20000.0), True, "Hz", "control rate"),
    ParamDef("MAVAUG_UA_TOUT", REAL32, Range(0.001, 1.0), False, "s",
             "real time: u_a older than this (vehicle time) is dropped (default 0.02)"),
    ParamDef("MAVAUG_LS_TOUT", REAL32, Range(0.001, 10.0), False, "s",
             "lockstep: bounded wait for a tick's u_a, wall time (default 0.5)"),
)

_BY_KEY = {d.name: d for d in PARAM_TABLE}
_PER_MOTOR = [(re.compile(re.escape(d.name).replace(r"\{i\}", "([1-9][0-9]*)") + "$"), d)
              for d in PARAM_TABLE if d.per_motor]


def _spec(d: ParamDef, n_motors: int, motor: int | None) -> ParamSpec:
    name = d.name.replace("{i}", str(motor)) if motor is not None else d.name
    return ParamSpec(name, d.mav_type, d.range_for(n_motors), d.read_only, d.unit, d.meaning,
                     d.name, motor)


def vehicle_params(n_motors: int = N_MOTORS) -> tuple[ParamSpec, ...]:
    """Every parameter of a vehicle with ``n_motors`` motors, in PARAM_VALUE index order.

    Parameters
    ----------
    n_motors : int
        The vehicle's motors.

    Returns
    -------
    tuple of ParamSpec
        The parameters.
    """
    out = []
    for d in PARAM_TABLE:
        if d.per_motor:
            out.extend(_spec(d, n_motors, i) for i in range(1, n_motors + 1))
        else:
            out.append(_spec(d, n_motors, None))
    return tuple(out)


def find(name: str, n_motors: int = N_MOTORS) -> ParamSpec | None:
    """The parameter called ``name`` (a concrete name, ``MAVAUG_D2``, or a table row's,
    ``MAVAUG_D{i}``), or None if a vehicle with ``n_motors`` motors has none by that name.

    Parameters
    ----------
    name : str
        A parameter's name (``MAVAUG_D2``) or a table row's (``MAVAUG_D{i}``).
    n_motors : int
        The vehicle's motors.

    Returns
    -------
    ParamSpec or None
        The parameter (motor 1 for a row's name).
    """
    d = _BY_KEY.get(name)
    if d is not None:
        return _spec(d, n_motors, None) if not d.per_motor else _spec(d, n_motors, 1)
    for pattern, d in _PER_MOTOR:
        m = pattern.match(name)
        if m is not None and int(m.group(1)) <= n_motors:
            return _spec(d, n_motors, int(m.group(1)))
    return None


def plausible_range(name: str, n_motors: int = N_MOTORS) -> Range | None:
    """The values a vehicle can hold for ``name`` (None: not a parameter of the table).

    Parameters
    ----------
    name : str
        A parameter's name (``MAVAUG_D2``) or a table row's (``MAVAUG_D{i}``).
    n_motors : int
        The vehicle's motors.

    Returns
    -------
    Range or None
        The range, in the parameter's unit.
    """
    s = find(name, n_motors)
    return None if s is None else s.range


def is_plausible(name: str, value: float, n_motors: int = N_MOTORS) -> bool:
    """False if ``value`` is one no vehicle holds for ``name``: not finite, outside its range,
    or not an integer for an INT32. A name the table does not have is not judged (True).

    Parameters
    ----------
    name : str
        A parameter's name (``MAVAUG_D2``) or a table row's (``MAVAUG_D{i}``).
    value : float
        The value heard.
    n_motors : int
        The vehicle's motors.

    Returns
    -------
    bool
        True unless no vehicle holds it.
    """
    s = find(name, n_motors)
    if s is None:
        return True
    if not math.isfinite(value) or value not in s.range:
        return False
    return s.mav_type != INT32 or value == int(value)


def settable_range(name: str, n_motors: int = N_MOTORS) -> Range:
    """The range a PARAM_SET of ``name`` must respect (for a command line's range check).

    Parameters
    ----------
    name : str
        A parameter's name (``MAVAUG_D2``) or a table row's (``MAVAUG_D{i}``).
    n_motors : int
        The vehicle's motors.

    Returns
    -------
    Range
        The range, in the parameter's unit.

    Raises
    ------
    KeyError
        ``name`` is not a parameter of the table.
    ValueError
        ``name`` is read-only.
    """
    s = find(name, n_motors)
    if s is None:
        raise KeyError(name)
    if s.read_only:
        raise ValueError(f"{name} is read-only")
    return s.range


def _clip1(x: float) -> float:
    return 1.0 if x > 1.0 else (-1.0 if x < -1.0 else x)


def normalise_torque(u_nm, limit_nm) -> tuple:
    """A torque (N m, roll/pitch/yaw) as it goes on the wire: divided per axis by the
    vehicle's ``TRQ_LIM_*`` (``limit_nm``) and clipped to [-1, 1].

    Parameters
    ----------
    u_nm : sequence of 3 float
        The torque, N m.
    limit_nm : sequence of 3 float
        The vehicle's torque limit, N m (> 0).

    Returns
    -------
    tuple of 3 float
        The normalised torque, in [-1, 1].
    """
    return (_clip1(u_nm[0] / limit_nm[0]), _clip1(u_nm[1] / limit_nm[1]),
            _clip1(u_nm[2] / limit_nm[2]))


def denormalise_torque(u_norm, limit_nm) -> tuple:
    """A normalised wire torque (controls[0..2]) back in N m: times the per-axis limit.

    Parameters
    ----------
    u_norm : sequence of 3 float
        The normalised torque.
    limit_nm : sequence of 3 float
        The vehicle's torque limit, N m.

    Returns
    -------
    tuple of 3 float
        The torque, N m.
    """
    return (u_norm[0] * limit_nm[0], u_norm[1] * limit_nm[1], u_norm[2] * limit_nm[2])

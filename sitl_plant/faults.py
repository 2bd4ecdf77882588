"""Faults: per-motor throttle offset d (Eq. 39), ArduPilot SIM_ENGINE_FAIL / SIM_ENGINE_MUL, point
loads on the arms. A :class:`FaultState` is immutable; the ``with_*`` functions compose new ones,
and :func:`apply_event` maps a scenario event onto a state.

| name              | meaning                                                   | unit |
|-------------------|-----------------------------------------------------------|------|
| d_pct             | throttle offset per motor (motor i at index i-1)          | %    |
| engine_fail_mask  | SIM_ENGINE_FAIL: bit i-1 selects motor i                  | -    |
| engine_mul        | SIM_ENGINE_MUL: throttle multiplier of the masked motors  | -    |
| load_kg           | point mass at the tip of each arm (arm i at index i-1)    | kg   |
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from mavaug.config import EventConfig


@dataclass(frozen=True)
class FaultState:
    """The faults acting on the plant (see module docstring)."""

    d_pct: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    engine_fail_mask: int = 0
    engine_mul: float = 1.0
    load_kg: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)


def no_faults(n_motors: int = 4) -> FaultState:
    """The fault-free state of an ``n_motors`` vehicle."""
    z = (0.0,) * n_motors
    return FaultState(d_pct=z, engine_fail_mask=0, engine_mul=1.0, load_kg=z)


def _index(n: int, one_based: int, what: str) -> int:
    if not 1 <= one_based <= n:
        raise ValueError(f"{what} {one_based} out of range: allowed 1..{n}")
    return one_based - 1


def with_motor_d(state: FaultState, motor: int, d_pct: float) -> FaultState:
    """``state`` with the throttle offset of ``motor`` (1-based) set to ``d_pct`` in [-100, 100]."""
    i = _index(len(state.d_pct), motor, "motor")
    if not (math.isfinite(d_pct) and -100.0 <= d_pct <= 100.0):
        raise ValueError(f"d_pct {d_pct!r} out of range: allowed [-100, 100]")
    d = list(state.d_pct)
    d[i] = float(d_pct)
    return dataclasses.replace(state, d_pct=tuple(d))


def with_engine_fail(state: FaultState, mask: int, mul: float) -> FaultState:
    """``state`` with SIM_ENGINE_FAIL = ``mask`` and SIM_ENGINE_MUL = ``mul`` (>= 0)."""
    if mask < 0 or mask >= 1 << len(state.d_pct):
        raise ValueError(f"engine fail mask {mask!r} out of range: allowed "
                         f"0..{(1 << len(state.d_pct)) - 1}")
    if not (math.isfinite(mul) and mul >= 0.0):
        raise ValueError(f"engine mul {mul!r} out of range: allowed a finite number >= 0")
    return dataclasses.replace(state, engine_fail_mask=int(mask), engine_mul=float(mul))


def with_load(state: FaultState, arm: int, mass_kg: float) -> FaultState:
    """``state`` with a point mass of ``mass_kg`` (>= 0) at the tip of ``arm`` (1-based)."""
    i = _index(len(state.load_kg), arm, "arm")
    if not (math.isfinite(mass_kg) and mass_kg >= 0.0):
        raise ValueError(f"load mass {mass_kg!r} out of range: allowed a finite number >= 0")
    m = list(state.load_kg)
    m[i] = float(mass_kg)
    return dataclasses.replace(state, load_kg=tuple(m))


def apply_event(state: FaultState, event: EventConfig) -> FaultState:
    """The fault state after a scenario event.

    Parameters
    ----------
    state : FaultState
        Faults before the event.
    event : EventConfig
        ``thrust_loss`` (sets d of ``motor`` to ``d_pct``), ``load`` (sets the load of ``arm`` to
        ``mass_kg``) or ``clear`` (removes every fault).

    Returns
    -------
    FaultState
        Faults after the event.
    """
    if event.kind == "thrust_loss":
        return with_motor_d(state, event.motor, event.d_pct)
    if event.kind == "load":
        return with_load(state, event.arm, event.mass_kg)
    if event.kind == "clear":
        return no_faults(len(state.d_pct))
    raise ValueError(f"unknown event kind {event.kind!r}; allowed: thrust_loss, load, clear")

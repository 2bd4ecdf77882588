"""Faults: per-motor throttle offset d (Eq. 39), ArduPilot SIM_ENGINE_FAIL / SIM_ENGINE_MUL, point
loads on the arms (at the tip, or at a fraction of the arm: :func:`load_points_m`). A
:class:`FaultState` is immutable; the ``with_*`` functions compose new ones, and
:func:`apply_event` maps a scenario event onto a state; :func:`resolved_event` first turns a
thrust loss given as a share of hover thrust into the d that gives it.
:func:`pitch_load_inertia_kg_m2`, :func:`loaded_body` and :func:`thrust_moment_shift_nm` say
what loads do to the rigid body: the inertia they add (about the test-bed's pivot, or about the
shifted centre of mass in 3-DOF), and the shift c of the centre of mass (sitl_plant/dynamics.py
gives the equations).

| name              | meaning                                                   | unit |
|-------------------|-----------------------------------------------------------|------|
| d_pct             | throttle offset per motor (motor i at index i-1)          | %    |
| engine_fail_mask  | SIM_ENGINE_FAIL: bit i-1 selects motor i                  | -    |
| engine_mul        | SIM_ENGINE_MUL: throttle multiplier of the masked motors  | -    |
| load_kg           | point mass on each arm (arm i at index i-1)               | kg   |
| load_arm_fraction | where each load sits: a fraction of its arm from the centre | -  |
| arm_xy_m          | arm tip positions (x forward, y right), body frame        | m    |
| com_xy_m          | c: centre of mass of vehicle and loads                    | m    |
| J                 | inertia about c, loads included, row-major 3x3            | kg m^2 |
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from mavaug.config import EventConfig
from sitl_plant.dynamics import inverse3
from sitl_plant.motors import MotorParams


@dataclass(frozen=True)
class FaultState:
    """The faults acting on the plant (see module docstring)."""

    d_pct: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    engine_fail_mask: int = 0
    engine_mul: float = 1.0
    load_kg: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    load_arm_fraction: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)


def no_faults(n_motors: int = 4) -> FaultState:
    """The fault-free state of an ``n_motors`` vehicle.

    Parameters
    ----------
    n_motors : int
        The vehicle's motors (and arms).

    Returns
    -------
    FaultState
        No throttle offsets, no failed engines, no loads.
    """
    z = (0.0,) * n_motors
    return FaultState(d_pct=z, engine_fail_mask=0, engine_mul=1.0, load_kg=z,
                      load_arm_fraction=(1.0,) * n_motors)


def load_points_m(arm_xy_m, state: FaultState) -> list[tuple[float, float]]:
    """Where the loads of ``state`` sit: arm tip i scaled by its ``load_arm_fraction``, m.

    Parameters
    ----------
    arm_xy_m : sequence of (float, float)
        Arm tip positions (x forward, y right), body frame, m.
    state : FaultState
        Its ``load_arm_fraction`` (1 = the tip: the tip itself, bit for bit).

    Returns
    -------
    list of (float, float)
        ``(f_i x_i, f_i y_i)`` per arm, m.
    """
    return [(x * f, y * f) for (x, y), f in zip(arm_xy_m, state.load_arm_fraction)]


def _index(n: int, one_based: int, what: str) -> int:
    if not 1 <= one_based <= n:
        raise ValueError(f"{what} {one_based} out of range: allowed 1..{n}")
    return one_based - 1


def with_motor_d(state: FaultState, motor: int, d_pct: float) -> FaultState:
    """``state`` with the throttle offset of ``motor`` (1-based) set to ``d_pct`` in [-100, 100].

    Parameters
    ----------
    state : FaultState
        The fault state before.
    motor : int
        The motor, 1-based.
    d_pct : float
        The throttle offset d, %.

    Returns
    -------
    FaultState
        The new state.

    Raises
    ------
    ValueError
        ``motor`` or ``d_pct`` out of range.
    """
    i = _index(len(state.d_pct), motor, "motor")
    if not (math.isfinite(d_pct) and -100.0 <= d_pct <= 100.0):
        raise ValueError(f"d_pct {d_pct!r} out of range: allowed [-100, 100]")
    d = list(state.d_pct)
    d[i] = float(d_pct)
    return dataclasses.replace(state, d_pct=tuple(d))


def with_engine_fail(state: FaultState, mask: int, mul: float) -> FaultState:
    """``state`` with SIM_ENGINE_FAIL = ``mask`` and SIM_ENGINE_MUL = ``mul`` (>= 0).

    Parameters
    ----------
    state : FaultState
        The fault state before.
    mask : int
        The failed motors (SIM_ENGINE_FAIL), bit i for motor i + 1.
    mul : float
        The failed motors' throttle multiplier (SIM_ENGINE_MUL), -.

    Returns
    -------
    FaultState
        The new state.

    Raises
    ------
    ValueError
        ``mask`` or ``mul`` out of range.
    """
    if mask < 0 or mask >= 1 << len(state.d_pct):
        raise ValueError(f"engine fail mask {mask!r} out of range: allowed "
                         f"0..{(1 << len(state.d_pct)) - 1}")
    if not (math.isfinite(mul) and mul >= 0.0):
        raise ValueError(f"engine mul {mul!r} out of range: allowed a finite number >= 0")
    return dataclasses.replace(state, engine_fail_mask=int(mask), engine_mul=float(mul))


def with_load(state: FaultState, arm: int, mass_kg: float,
              arm_fraction: float = 1.0) -> FaultState:
    """``state`` with a point mass of ``mass_kg`` (>= 0) on ``arm`` (1-based), at
    ``arm_fraction`` (in [0, 1]) of the arm from the centre (1 = the tip).

    Parameters
    ----------
    state : FaultState
        The fault state before.
    arm : int
        The arm, 1-based.
    mass_kg : float
        The load, kg.
    arm_fraction : float
        Where on the arm, a fraction of its length from the centre.

    Returns
    -------
    FaultState
        The new state.

    Raises
    ------
    ValueError
        ``arm``, ``mass_kg`` or ``arm_fraction`` out of range.
    """
    i = _index(len(state.load_kg), arm, "arm")
    if not (math.isfinite(mass_kg) and mass_kg >= 0.0):
        raise ValueError(f"load mass {mass_kg!r} out of range: allowed a finite number >= 0")
    if not (math.isfinite(arm_fraction) and 0.0 <= arm_fraction <= 1.0):
        raise ValueError(f"arm fraction {arm_fraction!r} out of range: allowed [0, 1]")
    m = list(state.load_kg)
    m[i] = float(mass_kg)
    f = list(state.load_arm_fraction)
    f[i] = float(arm_fraction)
    return dataclasses.replace(state, load_kg=tuple(m), load_arm_fraction=tuple(f))


def d_for_thrust_loss_pct(thrust_loss_pct: float, motor: MotorParams) -> float:
    """The throttle offset d that takes ``thrust_loss_pct`` % of a motor's thrust at hover.

    With Omega = m (T + d) + q (Eq. 39) and F = k_T Omega^2, a loss p at hover speed Omega_0
    needs Omega_0 + m d = sqrt(1 - p / 100) Omega_0:

        d = (sqrt(1 - p / 100) - 1) Omega_0 / m

    Exact at hover while T_hover + d stays within the throttle limits (below T_min the motor
    loses more); at other operating points the loss differs (Eq. 43).

    Parameters
    ----------
    thrust_loss_pct : float
        p, in [0, 100], %.
    motor : MotorParams
        Its ``hover_speed_rad_s`` (Omega_0) and ``slope_rad_s_pct`` (m).

    Returns
    -------
    float
        d, % (<= 0).
    """
    if not (math.isfinite(thrust_loss_pct) and 0.0 <= thrust_loss_pct <= 100.0):
        raise ValueError(f"thrust loss {thrust_loss_pct!r} % out of range: allowed [0, 100]")
    ratio = math.sqrt(1.0 - thrust_loss_pct / 100.0)
    return max(-100.0, (ratio - 1.0) * motor.hover_speed_rad_s / motor.slope_rad_s_pct)


def resolved_event(event: EventConfig, motor: MotorParams) -> EventConfig:
    """``event`` with a thrust loss given as ``thrust_loss_pct`` turned into its ``d_pct``
    (:func:`d_for_thrust_loss_pct`; ``thrust_loss_pct`` then 0); any other event as it is.

    Parameters
    ----------
    event : EventConfig
        A scenario event.
    motor : MotorParams
        The motor model that turns a thrust loss into d.

    Returns
    -------
    EventConfig
        The event as the plant fires it.

    Raises
    ------
    ValueError
        A thrust loss outside [0, 100] %.
    """
    if event.kind != "thrust_loss" or event.thrust_loss_pct == 0.0:
        return event
    return dataclasses.replace(event, d_pct=d_for_thrust_loss_pct(event.thrust_loss_pct, motor),
                               thrust_loss_pct=0.0)


def resolved_events(scenario, motor: MotorParams) -> list[EventConfig]:
    """The events of ``scenario`` (a ScenarioConfig, or None: no events), each through
    :func:`resolved_event`: what a plant's timeline fires.

    Parameters
    ----------
    scenario : ScenarioConfig or None
        The scenario's settings.
    motor : MotorParams
        The motor model that turns a thrust loss into d.

    Returns
    -------
    list of EventConfig
        The events in the scenario's order.
    """
    return [resolved_event(e, motor) for e in (scenario.events if scenario else ())]


def apply_event(state: FaultState, event: EventConfig) -> FaultState:
    """The fault state after a scenario event.

    Parameters
    ----------
    state : FaultState
        Faults before the event.
    event : EventConfig
        ``thrust_loss`` (sets d of ``motor`` to ``d_pct``; one given as ``thrust_loss_pct``
        must go through :func:`resolved_event` first), ``load`` (sets the load of ``arm`` to
        ``mass_kg`` at ``arm_fraction`` of the arm) or ``clear`` (removes every fault).

    Returns
    -------
    FaultState
        Faults after the event.
    """
    if event.kind == "thrust_loss":
        if event.thrust_loss_pct != 0.0:
            raise ValueError(f"thrust loss of {event.thrust_loss_pct!r} % of hover thrust: "
                             "needs the motor's throttle map; allowed: resolved_event(event, "
                             "motor) first")
        return with_motor_d(state, event.motor, event.d_pct)
    if event.kind == "load":
        return with_load(state, event.arm, event.mass_kg, event.arm_fraction)
    if event.kind == "clear":
        return no_faults(len(state.d_pct))
    raise ValueError(f"unknown event kind {event.kind!r}; allowed: thrust_loss, load, clear")


# ---------------------------------------------------------------------------------------------
# what a point load does to the rigid body (docs/DESIGN.md §4; sitl_plant/dynamics.py)


def pitch_load_inertia_kg_m2(arm_xy_m, load_kg, com_offset_m: float = 0.0) -> float:
    """Pitch inertia that point loads add about the test-bed's pivot.

    Parameters
    ----------
    arm_xy_m : sequence of (float, float)
        Arm tip positions (x forward, y right) in the body frame, in the arm plane.
    load_kg : sequence of float
        Mass at each arm tip.
    com_offset_m : float
        h: the arm plane (the vehicle's centre of mass) below (+) the pivot.

    Returns
    -------
    float
        ``sum_i m_i (x_i^2 + h^2)``, kg m^2 (a point at (x_i, h) in the pitch plane).
    """
    h2 = com_offset_m * com_offset_m
    return sum(m * (x * x + h2) for (x, _), m in zip(arm_xy_m, load_kg))


def loaded_body(inertia_kg_m2, mass_kg: float, arm_xy_m, load_kg):
    """Centre of mass and inertia about it of the vehicle with point loads (3-DOF).

    Parameters
    ----------
    inertia_kg_m2 : sequence of 3 float
        The unloaded vehicle's principal moments about its own centre of mass (the body origin).
    mass_kg : float
        M, the unloaded vehicle's mass.
    arm_xy_m : sequence of (float, float)
        Arm tip positions r_i = (x_i, y_i, 0), body frame.
    load_kg : sequence of float
        m_i at each arm tip.

    Returns
    -------
    ((float, float), tuple of 9 float)
        ``c = (c_x, c_y)``, m, and ``J`` about c, row-major, kg m^2 (see the module docstring).
    """
    m_tot = mass_kg + sum(load_kg)
    cx = sum(m * x for (x, _), m in zip(arm_xy_m, load_kg)) / m_tot
    cy = sum(m * y for (_, y), m in zip(arm_xy_m, load_kg)) / m_tot
    points = [(-cx, -cy, mass_kg)] + [(x - cx, y - cy, m) for (x, y), m in zip(arm_xy_m, load_kg)]
    jxx = jyy = jzz = jxy = 0.0
    for x, y, m in points:
        # a point at (x, y, 0): |r|^2 E - r r^T
        jxx += m * y * y
        jyy += m * x * x
        jzz += m * (x * x + y * y)
        jxy -= m * x * y
    ix, iy, iz = inertia_kg_m2
    return (cx, cy), (ix + jxx, jxy, 0.0,
                      jxy, iy + jyy, 0.0,
                      0.0, 0.0, iz + jzz)


def thrust_moment_shift_nm(com_xy_m, thrust_total_n: float) -> tuple[float, float]:
    """The change of the rotors' roll and pitch moment when taken about c instead of the origin.

    Rotor thrust F_i acts along -z at r_i; about c its moment is ``sum_i (r_i - c) x (0, 0, -F_i)``,
    i.e. the moment about the origin plus ``(c_y F, -c_x F)`` with F = sum_i F_i.

    Parameters
    ----------
    com_xy_m : (float, float)
        c, m.
    thrust_total_n : float
        F, N.

    Returns
    -------
    (float, float)
        The roll and pitch moment to add, N m.
    """
    return (com_xy_m[1] * thrust_total_n, -com_xy_m[0] * thrust_total_n)


def loaded_rigid_body(vehicle, arm_xy_m, load_kg):
    """The rigid body a plant integrates with the loads ``load_kg`` on its arms.

    Parameters
    ----------
    vehicle : VehicleConfig
        The true vehicle (mode, inertia, mass, com_offset_m).
    arm_xy_m : sequence of (float, float)
        Arm tip positions, body frame, m.
    load_kg : sequence of float
        Mass at each arm tip, kg.

    Returns
    -------
    (float, (float, float), tuple of 9 float or None, tuple of 9 float or None)
        The test-bed's pitch inertia about the pivot, loads included (kg m^2); in 3-DOF with a
        load, c (m), J and J^-1 (row-major, kg m^2 and its inverse), else (0, 0), None, None.
    """
    iyy = vehicle.inertia_kg_m2[1] + pitch_load_inertia_kg_m2(arm_xy_m, load_kg,
                                                              vehicle.com_offset_m)
    if vehicle.mode == "pitch" or not any(m > 0.0 for m in load_kg):
        return iyy, (0.0, 0.0), None, None
    com_xy, j = loaded_body(vehicle.inertia_kg_m2, vehicle.mass_kg, arm_xy_m, load_kg)
    return iyy, com_xy, j, inverse3(j)

"""The baseline rule: every baseline kind's gains from the vehicle alone (docs/VEHICLES.md).

Per axis, the linearised loop broken at the actuator input, with the rigid body J s^2, the motor
lag tau_m and the dead time T (the input delay plus half a control period for the zero-order
hold; the damping A is left out):

    G(s)   = exp(-s T) / (tau_m s + 1),      T = input_delay_s + dt / 2
    L(s)   = C(s) G(s) / (J s^2)
    pid:   C(s) = (K_p + K_i / s)(K_att + s)                      K_i = K_p omega_i
    pd:    C(s) = K_p (K_att + s) + K_d s^2 / (tau_d s + 1)
    geom.: C(s) = k_R + k_Omega s

1. The crossover omega_c is where the pid loop, shaped by omega_i = omega_c / 5 and
   K_att = omega_c / 4, keeps a phase margin phi_m = 40 deg. Those two ratios cost a fixed
   phase at omega_c (atan(5) + atan(4) - 270 deg), so omega_c solves

       atan(omega_c tau_m) + omega_c T = atan(5) + atan(4) - 90 deg - phi_m   (= 24.65 deg)

   by bisection. It depends on the motor lag and the dead time only: every axis shares it.
2. K_p = J omega_c sqrt(1 + (omega_c tau_m)^2) / (sqrt(1 + 1/5^2) sqrt(1 + 1/4^2)) makes
   |L(j omega_c)| = 1 for the pid: omega_c is its crossover.
3. pid: K_i = K_p omega_c / 5, K_att = omega_c / 4, K_d = 0; the integrator is clamped at half
   the torque limit.
4. pd: the same K_p and K_att, K_i = 0, and a D term from the lag: K_d = K_p tau_m / 2 (a lead
   that gives back about half of the motor lag's phase at omega_c), filtered at
   tau_d = tau_m / 8 (every kind carries this tau_d).
5. geometric: k_Omega = K_p, k_R = K_p K_att: J s^2 + k_Omega s + k_R is the rigid-body
   characteristic polynomial of the cascade's P-P part, so the three kinds share its poles;
   the geometric loop has no integrator's lag, and its margin is larger than the pid's.
6. The rate set-point limit is the rate the vehicle brakes to 0 within theta_b = 0.1 rad at its
   torque limit: omega_max = sqrt(2 theta_b u_max / J).

| symbol   | meaning                                             | unit      |
|----------|-----------------------------------------------------|-----------|
| J        | principal inertia of the axis (inertia_kg_m2)       | kg m^2    |
| u_max    | torque limit of the axis (torque_limit_nm)          | N m       |
| tau_m    | motor lag (motors.lag_s)                            | s         |
| T        | dead time: input_delay_s + 1 / (2 control_rate_hz)  | s         |
| omega_c  | rate-loop crossover                                 | rad/s     |
| phi_m    | phase margin target, PHASE_MARGIN_DEG               | deg       |

The vehicle files of configs/vehicles/ hold the pid output; ``vehicle_with_baseline`` derives the
other two kinds at run time. ``python -m sitl_plant.baseline_rules FILE [KIND]`` prints the
``[vehicle.baseline]`` table the rule gives a vehicle file.
"""

from __future__ import annotations

import cmath
import dataclasses
import math
import sys

from mavaug.config import BaselineConfig, VehicleConfig
from mavaug.config.vehicle import BASELINE_KINDS

#: phase margin of the pid loop at its crossover, deg
PHASE_MARGIN_DEG = 40.0
#: omega_c / omega_i (the integrator's corner)
INTEGRATOR_RATIO = 5.0
#: omega_c / K_att (the attitude loop's bandwidth below the rate loop's)
ATTITUDE_RATIO = 4.0
#: pd: K_d / (K_p tau_m)
PD_DERIVATIVE_LAG_FRACTION = 0.5
#: D filter tau_d / tau_m
D_FILTER_LAG_FRACTION = 0.125
#: integrator clamp / torque limit
INTEGRATOR_LIMIT_FRACTION = 0.5
#: theta_b: the angle within which the vehicle brakes from its rate limit, rad
BRAKE_ANGLE_RAD = 0.1


def dead_time_s(vehicle: VehicleConfig) -> float:
    """T = input_delay_s + dt / 2 (the zero-order hold as a delay), s.

    Parameters
    ----------
    vehicle : VehicleConfig
        Its ``input_delay_s`` and control period.

    Returns
    -------
    float
        T, s.
    """
    return vehicle.input_delay_s + 0.5 * vehicle.control_dt_s


def phase_budget_rad() -> float:
    """The phase omega_c may lose to the actuator: atan(5) + atan(4) - pi/2 - phi_m, rad.

    Returns
    -------
    float
        The budget, rad.
    """
    return (math.atan(INTEGRATOR_RATIO) + math.atan(ATTITUDE_RATIO) - 0.5 * math.pi
            - math.radians(PHASE_MARGIN_DEG))


def crossover_rad_s(vehicle: VehicleConfig) -> float:
    """omega_c: the root of ``atan(omega tau_m) + omega T = phase_budget_rad()``, rad/s.

    Parameters
    ----------
    vehicle : VehicleConfig
        Its ``motors.lag_s`` (tau_m, s), ``input_delay_s`` and ``control_rate_hz``.

    Returns
    -------
    float
        omega_c, rad/s (bisection to a relative 1e-15).
    """
    tau, dead = vehicle.motors.lag_s, dead_time_s(vehicle)
    budget = phase_budget_rad()
    if tau <= 0.0 and dead <= 0.0:
        raise ValueError("the baseline rule needs a motor lag or a delay: motors.lag_s = 0 and "
                         "input_delay_s = 0 leave the crossover unbounded")

    def lost(w):
        return math.atan(w * tau) + w * dead

    lo, hi = 0.0, 1.0
    while lost(hi) < budget:
        lo, hi = hi, 2.0 * hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if lost(mid) < budget:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-15 * hi:
            break
    return 0.5 * (lo + hi)


def baseline_gains(vehicle: VehicleConfig, kind: str = "pid") -> BaselineConfig:
    """The baseline of ``kind`` the rule of the module docstring gives ``vehicle``.

    Parameters
    ----------
    vehicle : VehicleConfig
        Read: ``inertia_kg_m2`` (J), ``torque_limit_nm`` (u_max), ``motors.lag_s`` (tau_m),
        ``input_delay_s`` and ``control_rate_hz`` (T); its own ``baseline`` is not read.
    kind : {"pid", "pd", "geometric"}
        The structure.

    Returns
    -------
    BaselineConfig
        Every key filled: the shared ones (K_p, K_att, rate limits, tau_d, k_R, k_Omega) are the
        same for every kind; pid adds K_i and its clamp, pd adds K_d.
    """
    if kind not in BASELINE_KINDS:
        raise ValueError(f"baseline kind {kind!r}: allowed one of "
                         + ", ".join(repr(k) for k in BASELINE_KINDS))
    w = crossover_rad_s(vehicle)
    tau = vehicle.motors.lag_s
    shape = math.sqrt(1.0 + INTEGRATOR_RATIO ** -2) * math.sqrt(1.0 + ATTITUDE_RATIO ** -2)
    lag_mag = math.sqrt(1.0 + (w * tau) ** 2)
    j, u_max = vehicle.inertia_kg_m2, vehicle.torque_limit_nm
    kp = tuple(ji * w * lag_mag / shape for ji in j)
    k_att = w / ATTITUDE_RATIO
    zero = (0.0, 0.0, 0.0)
    pd = kind == "pd"
    return BaselineConfig(
        kind=kind,
        attitude_p_1_s=(k_att, k_att, k_att),
        rate_p_nm_s_rad=kp,
        rate_i_nm_rad=zero if pd else tuple(k * w / INTEGRATOR_RATIO for k in kp),
        rate_d_nm_s2_rad=tuple(k * tau * PD_DERIVATIVE_LAG_FRACTION for k in kp) if pd else zero,
        d_filter_s=tau * D_FILTER_LAG_FRACTION,
        integrator_limit_nm=zero if pd else tuple(INTEGRATOR_LIMIT_FRACTION * u for u in u_max),
        rate_limit_rad_s=tuple(math.sqrt(2.0 * BRAKE_ANGLE_RAD * u / ji)
                               for u, ji in zip(u_max, j)),
        geometric_kr_nm_rad=tuple(k * k_att for k in kp),
        geometric_komega_nm_s_rad=kp,
    )


def vehicle_with_baseline(vehicle: VehicleConfig, kind: str) -> VehicleConfig:
    """``vehicle`` flying the rule's baseline of ``kind`` (:func:`baseline_gains`).

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle; its own ``baseline`` is replaced.
    kind : {"pid", "pd", "geometric"}
        The baseline's kind.

    Returns
    -------
    VehicleConfig
        ``vehicle`` with the rule's gains for ``kind`` as its ``baseline``.
    """
    return dataclasses.replace(vehicle, baseline=baseline_gains(vehicle, kind))


# ---------------------------------------------------------------------------------------------
# the linear loop, to check a baseline's margins (docs/VEHICLES.md's table)


def open_loop(vehicle: VehicleConfig, axis: int, omega_rad_s: float) -> complex:
    """L(j omega) of the module docstring for ``vehicle.baseline`` (any kind) on ``axis``.

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle and its baseline.
    axis : int
        0, 1, 2: roll, pitch, yaw.
    omega_rad_s : float
        The frequency, rad/s (> 0).

    Returns
    -------
    complex
        L(j omega), dimensionless.
    """
    b = vehicle.baseline
    s = 1j * omega_rad_s
    tau, dead, j = vehicle.motors.lag_s, dead_time_s(vehicle), vehicle.inertia_kg_m2[axis]
    if b.kind == "geometric":
        c = b.geometric_kr_nm_rad[axis] + b.geometric_komega_nm_s_rad[axis] * s
    else:
        ki = 0.0 if b.kind == "pd" else b.rate_i_nm_rad[axis]
        c = (b.rate_p_nm_s_rad[axis] + ki / s) * (b.attitude_p_1_s[axis] + s)
        c += b.rate_d_nm_s2_rad[axis] * s * s / (b.d_filter_s * s + 1.0)
    return c * cmath.exp(-s * dead) / (tau * s + 1.0) / (j * s * s)


def phase_margin(vehicle: VehicleConfig, axis: int = 0) -> tuple[float, float]:
    """(crossover, rad/s; phase margin, deg) of ``vehicle.baseline`` on ``axis``: the first
    frequency, from 1e-3 rad/s up, where |L| falls through 1 (log scan, then bisection).

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle and its baseline (any kind).
    axis : int
        0, 1, 2: roll, pitch, yaw.

    Returns
    -------
    crossover_rad_s : float
        The first gain crossover, rad/s.
    phase_margin_deg : float
        The phase margin there, deg.

    Raises
    ------
    ValueError
        No crossover between 1e-3 and 1e7 rad/s.
    """
    lo = 1e-3
    if abs(open_loop(vehicle, axis, lo)) < 1.0:
        raise ValueError("the loop gain is below 1 at 1e-3 rad/s: no crossover")
    hi = lo
    while abs(open_loop(vehicle, axis, hi)) >= 1.0:
        lo, hi = hi, hi * 1.1
        if hi > 1e7:
            raise ValueError("no crossover below 1e7 rad/s")
    for _ in range(100):
        mid = math.sqrt(lo * hi)
        if abs(open_loop(vehicle, axis, mid)) >= 1.0:
            lo = mid
        else:
            hi = mid
    w = math.sqrt(lo * hi)
    phase = math.degrees(cmath.phase(open_loop(vehicle, axis, w)))
    # the phase of L runs below -180 deg (the integrator's 1/s^3): unwrap into (-360, 0]
    phase = phase - 360.0 if phase > 0.0 else phase
    return w, 180.0 + phase


def baseline_toml(cfg: BaselineConfig) -> str:
    """The ``[vehicle.baseline]`` table of ``cfg`` (12 significant digits).

    Parameters
    ----------
    cfg : BaselineConfig
        The baseline's gains.

    Returns
    -------
    str
        The TOML table, ending in a newline.
    """
    def num(x):
        return f"{x:.12g}" if x != 0.0 else "0.0"

    lines = ["[vehicle.baseline]", f'kind = "{cfg.kind}"']
    for f in dataclasses.fields(cfg):
        v = getattr(cfg, f.name)
        if f.name == "kind":
            continue
        text = "[" + ", ".join(num(x) for x in v) + "]" if isinstance(v, tuple) else num(v)
        lines.append(f"{f.name} = {text}")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """``python -m sitl_plant.baseline_rules FILE [KIND]``: the rule's table for a vehicle.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit status: 0, or 2 for a bad command line or vehicle file (one line on stderr).
    """
    from mavaug.config import ConfigError, load_vehicle
    args = list(sys.argv[1:] if argv is None else argv)
    if not 1 <= len(args) <= 2:
        print("usage: python -m sitl_plant.baseline_rules VEHICLE_FILE [pid|pd|geometric]",
              file=sys.stderr)
        return 2
    try:
        vehicle = load_vehicle(args[0])
        cfg = baseline_gains(vehicle, args[1] if len(args) > 1 else "pid")
    except (ConfigError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    sys.stdout.write(baseline_toml(cfg))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

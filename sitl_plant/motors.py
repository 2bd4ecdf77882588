"""Motor model: throttle map with the paper's thrust-loss command d (Eqs. 38-43), ArduPilot's
SIM_ENGINE_FAIL / SIM_ENGINE_MUL, first-order speed lag, thrust and drag torque.

    T_eff     = clip(mul_i T_i + d_i, T_min, T_max)          mul_i = SIM_ENGINE_MUL if bit i-1 of
                                                              SIM_ENGINE_FAIL is set, else 1
    Omega_ss  = m T_eff + q                                   (Eq. 39)
    Omega    += (1 - exp(-dt / tau_m)) (Omega_ss - Omega)     (exact discretisation of the lag)
    F_i       = k_T Omega^2,   Q_i = s_i k_Q Omega^2          (Eq. 41; s_i = spin sign)
    k_T       = m_veh g / (n Omega_0^2)   when thrust_coeff_n_s2 == 0

ArduPilot's SITL applies SIM_ENGINE_MUL to the throttle part of the PWM of the masked motors
(``pwm = (pwm - 1000) * mul + 1000``), i.e. to the throttle percentage; so does this model.

| symbol  | name here                  | meaning                              | unit          |
|---------|----------------------------|--------------------------------------|---------------|
| T       | throttle_pct               | commanded throttle                   | %             |
| d       | d_pct                      | throttle offset command (Eq. 39)     | %             |
| m       | throttle_slope_rad_s_pct   | throttle map slope                   | rad/s per %   |
| q       | throttle_offset_rad_s      | throttle map offset                  | rad/s         |
| Omega   | omega_rad_s                | rotor speed                          | rad/s         |
| Omega_0 | hover_speed_rad_s          | hover rotor speed                    | rad/s         |
| tau_m   | lag_s                      | motor time constant                  | s             |
| k_T     | k_thrust_n_s2              | thrust coefficient                   | N s^2/rad^2   |
| k_Q     | k_drag_nm_s2               | drag torque coefficient              | N m s^2/rad^2 |
| F       | thrust_n                   | rotor thrust                         | N             |
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mavaug.config import MotorConfig, VehicleConfig
from sitl_plant.dynamics import GRAVITY_M_S2

N_MOTORS_QUAD = 4


@dataclass(frozen=True)
class MotorParams:
    """Derived constants of the motor model (see module docstring)."""

    slope_rad_s_pct: float
    offset_rad_s: float
    throttle_min_pct: float
    throttle_max_pct: float
    lag_s: float
    k_thrust_n_s2: float
    k_drag_nm_s2: float
    hover_speed_rad_s: float


def thrust_coefficient_n_s2(vehicle: VehicleConfig, n_motors: int = N_MOTORS_QUAD) -> float:
    """k_T: the configured value, or ``m g / (n Omega_0^2)`` (hover at Omega_0) when it is 0.

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle.
    n_motors : int
        Number of motors.

    Returns
    -------
    float
        Thrust coefficient, N s^2/rad^2.
    """
    mc = vehicle.motors
    if mc.thrust_coeff_n_s2 > 0.0:
        return mc.thrust_coeff_n_s2
    return vehicle.mass_kg * GRAVITY_M_S2 / (n_motors * mc.hover_speed_rad_s ** 2)


def motor_params(vehicle: VehicleConfig, n_motors: int = N_MOTORS_QUAD) -> MotorParams:
    """Derived motor constants of ``vehicle``.

    Parameters
    ----------
    vehicle : VehicleConfig
        The vehicle (its ``motors`` table, mass and geometry).
    n_motors : int
        Motors sharing the hover thrust.

    Returns
    -------
    MotorParams
        m (rad/s/%), q (rad/s), the throttle range (%), the lag (s), k_T (N s^2), the drag
        coefficient (N m s^2) and the hover speed (rad/s).
    """
    mc: MotorConfig = vehicle.motors
    k_t = thrust_coefficient_n_s2(vehicle, n_motors)
    hover = math.sqrt(vehicle.mass_kg * GRAVITY_M_S2 / (n_motors * k_t))
    return MotorParams(mc.throttle_slope_rad_s_pct, mc.throttle_offset_rad_s, mc.throttle_min_pct,
                       mc.throttle_max_pct, mc.lag_s, k_t, mc.drag_coeff_nm_s2, hover)


def effective_throttle_pct(throttle_pct: float, d_pct: float, mul: float,
                           p: MotorParams) -> float:
    """``clip(mul T + d, T_min, T_max)``: the throttle the motor actually sees.

    Parameters
    ----------
    throttle_pct : float
        Commanded throttle T.
    d_pct : float
        Offset command d (Eq. 39), in [-100, 100].
    mul : float
        SIM_ENGINE_MUL if the motor is masked by SIM_ENGINE_FAIL, else 1.
    p : MotorParams
        Motor constants.

    Returns
    -------
    float
        Effective throttle, %.
    """
    t = mul * throttle_pct + d_pct
    return p.throttle_min_pct if t < p.throttle_min_pct else (
        p.throttle_max_pct if t > p.throttle_max_pct else t)


def speed_from_throttle_rad_s(throttle_pct: float, d_pct: float, p: MotorParams,
                              mul: float = 1.0) -> float:
    """Steady-state rotor speed ``m clip(mul T + d) + q`` (Eq. 39), rad/s.

    Parameters
    ----------
    throttle_pct : float
        Commanded throttle T, %.
    d_pct : float
        Offset d, %.
    p : MotorParams
        Motor constants.
    mul : float
        Throttle multiplier (SIM_ENGINE_MUL on a failed motor), -.

    Returns
    -------
    float
        Omega, rad/s.
    """
    return p.slope_rad_s_pct * effective_throttle_pct(throttle_pct, d_pct, mul, p) + p.offset_rad_s


def throttle_from_speed_pct(omega_rad_s: float, p: MotorParams) -> float:
    """Inverse of the nominal map (Eq. 40): ``T = (Omega - q) / m``, not clipped, %.

    Parameters
    ----------
    omega_rad_s : float
        Rotor speed Omega, rad/s.
    p : MotorParams
        Motor constants.

    Returns
    -------
    float
        Throttle T, %.
    """
    return (omega_rad_s - p.offset_rad_s) / p.slope_rad_s_pct


def thrust_n(omega_rad_s: float, p: MotorParams) -> float:
    """Rotor thrust ``k_T Omega^2``, N.

    Parameters
    ----------
    omega_rad_s : float
        Rotor speed Omega, rad/s.
    p : MotorParams
        Motor constants.

    Returns
    -------
    float
        Thrust, N.
    """
    return p.k_thrust_n_s2 * omega_rad_s * omega_rad_s


def thrust_ratio_from_d(d_pct: float, throttle_pct: float, p: MotorParams) -> float:
    """gamma^2 of Eq. 43: thrust with d over thrust without, at throttle T (no clipping).

    Parameters
    ----------
    d_pct : float
        Offset command.
    throttle_pct : float
        Operating throttle (hover: Eq. 40).
    p : MotorParams
        Motor constants.

    Returns
    -------
    float
        ``1 + (m^2 d^2 + 2 m^2 T d + 2 m q d) / Omega^2``.
    """
    m, q = p.slope_rad_s_pct, p.offset_rad_s
    om = m * throttle_pct + q
    return 1.0 + (m * m * d_pct * d_pct + 2.0 * m * m * throttle_pct * d_pct
                  + 2.0 * m * q * d_pct) / (om * om)


def lag_gain(dt_s: float, lag_s: float) -> float:
    """``1 - exp(-dt / tau_m)``: the exact discrete first-order lag gain (1 if tau_m = 0).

    Parameters
    ----------
    dt_s : float
        The step, s.
    lag_s : float
        The time constant tau_m, s.

    Returns
    -------
    float
        The gain, in (0, 1].
    """
    return 1.0 if lag_s <= 0.0 else 1.0 - math.exp(-dt_s / lag_s)


def engine_multipliers(n_motors: int, mask: int, mul: float) -> list[float]:
    """Per-motor throttle multipliers of SIM_ENGINE_FAIL = ``mask`` (bit i-1 = motor i),
    SIM_ENGINE_MUL = ``mul``.

    Parameters
    ----------
    n_motors : int
        The motors.
    mask : int
        SIM_ENGINE_FAIL, bit i - 1 for motor i.
    mul : float
        SIM_ENGINE_MUL, -.

    Returns
    -------
    list of float
        ``mul`` for a masked motor, 1 for the others.
    """
    return [mul if (mask >> i) & 1 else 1.0 for i in range(n_motors)]


class MotorBank:
    """The rotor speeds of n motors, advanced at the physics rate (state in plain lists).

    Parameters
    ----------
    p : MotorParams
        Motor constants.
    dt_s : float
        Physics step.
    n_motors : int
        Number of motors.
    """

    def __init__(self, p: MotorParams, dt_s: float, n_motors: int = N_MOTORS_QUAD):
        self.p = p
        self.n = n_motors
        self.dt_s = dt_s
        self.gain = lag_gain(dt_s, p.lag_s)
        #: the throttle map's constants (p is frozen): min, max %, slope rad/s/%, offset rad/s
        self._map = (p.throttle_min_pct, p.throttle_max_pct, p.slope_rad_s_pct, p.offset_rad_s)
        self.omega_rad_s = [p.hover_speed_rad_s] * n_motors
        self.throttle_eff_pct = [throttle_from_speed_pct(p.hover_speed_rad_s, p)] * n_motors
        self.d_pct = [0.0] * n_motors
        self.mul = [1.0] * n_motors

    def set_faults(self, d_pct, mask: int, mul: float) -> None:
        """Set the per-motor d (sequence, %) and the SIM_ENGINE_FAIL mask / SIM_ENGINE_MUL.

        Parameters
        ----------
        d_pct : sequence of float
            Throttle offset d per motor, %.
        mask : int
            SIM_ENGINE_FAIL, bit i - 1 for motor i.
        mul : float
            SIM_ENGINE_MUL, -.
        """
        self.d_pct = [float(x) for x in d_pct]
        self.mul = engine_multipliers(self.n, mask, mul)

    def step(self, throttle_pct) -> list[float]:
        """Advance one physics step under commanded throttles; return the rotor speeds (rad/s).

        Parameters
        ----------
        throttle_pct : sequence of float
            Commanded throttle per motor (held over the step).

        Returns
        -------
        list of float
            Rotor speeds at the end of the step (the bank's own list, updated in place).
        """
        lo, hi, m, q = self._map
        g = self.gain
        om, te, d, mul = self.omega_rad_s, self.throttle_eff_pct, self.d_pct, self.mul
        for i in range(self.n):
            t = mul[i] * throttle_pct[i] + d[i]
            t = lo if t < lo else (hi if t > hi else t)
            te[i] = t
            w = om[i]
            om[i] = w + g * (m * t + q - w)
        return om

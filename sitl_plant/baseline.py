"""The onboard baseline controller u_b: attitude P -> rate PID, per axis, discretised at dt.

    omega_sp = clip(K_att (theta_ref - theta), +-omega_max)                (yaw error wrapped)
    e        = omega_sp - omega
    P        = K_p e
    I       += K_i e dt   unless the last output saturated and e pushes further into saturation;
               I clamped to +-I_max                                          (anti-windup)
    D        = -K_d d(omega_f)/dt,  omega_f = first-order filter of omega (tau_d, exact exp)
    u_b      = clip(P + I + D, +-u_max)

In attitude mode the attitude error is taken per Euler axis (small-angle), the rate set point as
body rates. In pitch mode only the pitch axis is computed; roll and yaw outputs are 0.

``kind = "pd"`` is the same cascade with K_i = 0: the integrator stays at 0 (``rate_i_nm_rad``
and ``integrator_limit_nm`` are not read). ``kind = "geometric"`` is the SO(3) controller of
sitl_plant/baseline_geometric.py; :func:`make_baseline` builds the one a vehicle names.

| symbol    | name here            | meaning                                   | unit        |
|-----------|----------------------|-------------------------------------------|-------------|
| K_att     | attitude_p_1_s       | attitude gain                             | 1/s         |
| omega_max | rate_limit_rad_s     | rate set-point limit                      | rad/s       |
| K_p       | rate_p_nm_s_rad      | rate proportional gain                    | N m s/rad   |
| K_i       | rate_i_nm_rad        | rate integral gain                        | N m/rad     |
| K_d       | rate_d_nm_s2_rad     | rate derivative gain (on measurement)     | N m s^2/rad |
| tau_d     | d_filter_s           | derivative filter time constant           | s           |
| I_max     | integrator_limit_nm  | integrator contribution clamp             | N m         |
| u_max     | torque_limit_nm      | output clamp                              | N m         |
"""

from __future__ import annotations

import math

from mavaug.config import BaselineConfig, VehicleConfig

_TWO_PI = 2.0 * math.pi


def make_baseline(vehicle: VehicleConfig, dt_s: float, axes=(0, 1, 2)):
    """The baseline ``vehicle.baseline.kind`` names, for ``vehicle``.

    Parameters
    ----------
    vehicle : VehicleConfig
        Its ``baseline`` (gains, kind), ``torque_limit_nm`` (output clamp, N m) and, for the
        geometric baseline, ``inertia_kg_m2`` (J, kg m^2).
    dt_s : float
        Control period, s.
    axes : sequence of int
        The axes the cascade computes (pitch mode: ``(1,)``); the geometric baseline is 3-DOF.

    Returns
    -------
    Baseline or GeometricBaseline
        An object with ``step(euler_rad, omega_rad_s, ref_euler_rad) -> u_b_nm`` and ``reset()``.
    """
    cfg = vehicle.baseline
    if cfg.kind == "geometric":
        from sitl_plant.baseline_geometric import GeometricBaseline
        return GeometricBaseline(cfg, vehicle.inertia_kg_m2, vehicle.torque_limit_nm, dt_s)
    return Baseline(cfg, vehicle.torque_limit_nm, dt_s, axes=axes)


class Baseline:
    """Attitude P -> rate PID with D on measurement and anti-windup (``cfg.kind`` "pid"), or
    rate P + D with no integrator (``cfg.kind`` "pd").

    Parameters
    ----------
    cfg : BaselineConfig
        Gains and limits.
    torque_limit_nm : sequence of 3 float
        Output clamp per axis.
    dt_s : float
        Control period.
    axes : sequence of int
        The axes computed (0 roll, 1 pitch, 2 yaw); the others output 0.
    """

    def __init__(self, cfg: BaselineConfig, torque_limit_nm, dt_s: float, axes=(0, 1, 2)):
        self.cfg = cfg
        self.dt_s = dt_s
        self.axes = tuple(axes)
        self.k_att = list(cfg.attitude_p_1_s)
        self.rate_max = list(cfg.rate_limit_rad_s)
        self.kp = list(cfg.rate_p_nm_s_rad)
        # pd: K_i = 0, so the integrator never leaves 0 (the same step, bit for bit)
        self.ki_dt = [0.0, 0.0, 0.0] if cfg.kind == "pd" else [k * dt_s for k in cfg.rate_i_nm_rad]
        self.kd_dt = [k / dt_s for k in cfg.rate_d_nm_s2_rad]
        self.i_max = list(cfg.integrator_limit_nm)
        self.u_max = list(torque_limit_nm)
        self.d_gain = 1.0 if cfg.d_filter_s <= 0.0 else 1.0 - math.exp(-dt_s / cfg.d_filter_s)
        self.reset()

    def reset(self) -> None:
        """Zero the integrators, the derivative filter and the saturation flags."""
        self.integ_nm = [0.0, 0.0, 0.0]
        self.omega_f = [0.0, 0.0, 0.0]
        self.sat = [0, 0, 0]  # sign of the last output saturation
        self._first = True

    def step(self, euler_rad, omega_rad_s, ref_euler_rad) -> tuple[float, float, float]:
        """One control period.

        Parameters
        ----------
        euler_rad : sequence of 3 float
            Measured attitude (roll, pitch, yaw).
        omega_rad_s : sequence of 3 float
            Measured body rates.
        ref_euler_rad : sequence of 3 float
            Attitude reference.

        Returns
        -------
        tuple of 3 float
            u_b, N m, clipped at the torque limit.
        """
        out = [0.0, 0.0, 0.0]
        first = self._first
        self._first = False
        for ax in self.axes:
            err = ref_euler_rad[ax] - euler_rad[ax]
            if ax == 2:
                err = (err + math.pi) % _TWO_PI - math.pi
            rmax = self.rate_max[ax]
            sp = self.k_att[ax] * err
            sp = rmax if sp > rmax else (-rmax if sp < -rmax else sp)
            w = omega_rad_s[ax]
            e = sp - w
            # derivative on the filtered measurement
            wf_old = w if first else self.omega_f[ax]
            wf = wf_old + self.d_gain * (w - wf_old)
            self.omega_f[ax] = wf
            d_term = -self.kd_dt[ax] * (wf - wf_old)
            # conditional integration, then clamp
            s = self.sat[ax]
            integ = self.integ_nm[ax]
            if not (s > 0 and e > 0.0) and not (s < 0 and e < 0.0):
                integ += self.ki_dt[ax] * e
                imax = self.i_max[ax]
                integ = imax if integ > imax else (-imax if integ < -imax else integ)
                self.integ_nm[ax] = integ
            u = self.kp[ax] * e + integ + d_term
            umax = self.u_max[ax]
            if u > umax:
                u, self.sat[ax] = umax, 1
            elif u < -umax:
                u, self.sat[ax] = -umax, -1
            else:
                self.sat[ax] = 0
            out[ax] = u
        return (out[0], out[1], out[2])

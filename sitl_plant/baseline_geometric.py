"""The geometric baseline u_b: an attitude controller on SO(3) in the manner of Lee, Leok and
McClamroch (``kind = "geometric"``), for a constant attitude reference:

    R, R_d  = rotation matrices (body to world) of the measured and the reference attitude
    e_R     = 1/2 vee(R_d^T R - R^T R_d)                       (vee: skew matrix -> vector)
    e_Omega = Omega - R^T R_d Omega_d = Omega                   (Omega_d = 0: a set point)
    u_b     = clip(-k_R e_R - k_Omega e_Omega + Omega x (J Omega), +-u_max)   per axis

No integrator: a constant disturbance torque d leaves e_R = d / k_R. Near the reference
(R = R_d exp(hat(delta)), delta small) e_R = delta, the rotation from the reference to the
attitude in the body frame, and the closed loop is ``J delta'' + k_Omega delta' + k_R delta = 0``
per axis: sitl_plant/baseline_rules.py gives k_R and k_Omega the poles of the cascade's P-P part.
The Euler angles are ZYX (roll, pitch, yaw), as the plant reports them; yaw needs no wrapping.

| symbol   | name here                  | meaning                                | unit      |
|----------|----------------------------|----------------------------------------|-----------|
| k_R      | geometric_kr_nm_rad        | attitude gain                          | N m/rad   |
| k_Omega  | geometric_komega_nm_s_rad  | rate gain                              | N m s/rad |
| J        | inertia_kg_m2              | the vehicle's principal inertia        | kg m^2    |
| u_max    | torque_limit_nm            | output clamp                           | N m       |
"""

from __future__ import annotations

import math

from mavaug.config import BaselineConfig


def rotation_zyx(euler_rad) -> tuple[float, ...]:
    """R = Rz(yaw) Ry(pitch) Rx(roll), body to world, row-major (9 floats).

    Parameters
    ----------
    euler_rad : sequence of 3 float
        (roll, pitch, yaw), rad.

    Returns
    -------
    tuple of 9 float
        R, row-major.
    """
    cr, sr = math.cos(euler_rad[0]), math.sin(euler_rad[0])
    cp, sp = math.cos(euler_rad[1]), math.sin(euler_rad[1])
    cy, sy = math.cos(euler_rad[2]), math.sin(euler_rad[2])
    return (cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy,
            cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy,
            -sp, sr * cp, cr * cp)


def attitude_error(euler_rad, ref_euler_rad) -> tuple[float, float, float]:
    """e_R = 1/2 vee(R_d^T R - R^T R_d) of the attitude against the reference (Euler, rad).

    Parameters
    ----------
    euler_rad, ref_euler_rad : sequence of 3 float
        The attitude and the reference (roll, pitch, yaw), rad.

    Returns
    -------
    tuple of 3 float
        e_R, rad for small errors (sin of the error angle about its axis in general).
    """
    r = rotation_zyx(euler_rad)
    d = rotation_zyx(ref_euler_rad)
    # M = R_d^T R; R^T R_d = M^T, so 1/2 vee(M - M^T) = 1/2 (M21 - M12, M02 - M20, M10 - M01)
    def m(i, j):
        return d[i] * r[j] + d[3 + i] * r[3 + j] + d[6 + i] * r[6 + j]
    return (0.5 * (m(2, 1) - m(1, 2)), 0.5 * (m(0, 2) - m(2, 0)), 0.5 * (m(1, 0) - m(0, 1)))


class GeometricBaseline:
    """The SO(3) attitude controller of the module docstring.

    Parameters
    ----------
    cfg : BaselineConfig
        Its ``geometric_kr_nm_rad`` and ``geometric_komega_nm_s_rad``.
    inertia_kg_m2 : sequence of 3 float
        J, the vehicle's principal inertia (the gyroscopic term), kg m^2.
    torque_limit_nm : sequence of 3 float
        Output clamp per axis, N m.
    dt_s : float
        Control period, s (the controller is static: kept for the interface).
    """

    def __init__(self, cfg: BaselineConfig, inertia_kg_m2, torque_limit_nm, dt_s: float):
        self.cfg = cfg
        self.dt_s = dt_s
        self.axes = (0, 1, 2)
        self.k_r = tuple(cfg.geometric_kr_nm_rad)
        self.k_omega = tuple(cfg.geometric_komega_nm_s_rad)
        self.inertia = tuple(inertia_kg_m2)
        self.u_max = tuple(torque_limit_nm)
        self.reset()

    def reset(self) -> None:
        """No state: the controller is static (kept for the baseline interface)."""
        self.sat = [0, 0, 0]

    def step(self, euler_rad, omega_rad_s, ref_euler_rad) -> tuple[float, float, float]:
        """One control period.

        Parameters
        ----------
        euler_rad : sequence of 3 float
            Measured attitude (roll, pitch, yaw), rad.
        omega_rad_s : sequence of 3 float
            Measured body rates, rad/s.
        ref_euler_rad : sequence of 3 float
            Attitude reference, rad.

        Returns
        -------
        tuple of 3 float
            u_b, N m, clipped at the torque limit.
        """
        e = attitude_error(euler_rad, ref_euler_rad)
        p, q, r = omega_rad_s
        jx, jy, jz = self.inertia
        gyro = ((jz - jy) * q * r, (jx - jz) * r * p, (jy - jx) * p * q)   # Omega x J Omega
        out = [0.0, 0.0, 0.0]
        for ax in range(3):
            u = -self.k_r[ax] * e[ax] - self.k_omega[ax] * omega_rad_s[ax] + gyro[ax]
            umax = self.u_max[ax]
            if u > umax:
                u, self.sat[ax] = umax, 1
            elif u < -umax:
                u, self.sat[ax] = -umax, -1
            else:
                self.sat[ax] = 0
            out[ax] = u
        return (out[0], out[1], out[2])

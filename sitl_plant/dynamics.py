"""Rigid-body rotational dynamics of the multirotor (paper Eqs. 1-6), as pure functions.

Euler's equations in the principal axes (Eqs. 1-4) with the external moment of Eq. 5:

    I_n omega_dot = A omega + u + d - H_0 f(omega),   f(omega) = [q r, p r, p q]   (Eq. 6)
    H_0 = diag(I_zz - I_yy, I_xx - I_zz, I_yy - I_xx)

Two modes (``VehicleConfig.mode``):

- ``"pitch"``: the 1-DOF pitch test-bed. Only pitch rotates; roll and yaw stay 0. The vehicle's
  I_yy is about the pivot, and the arm plane (the vehicle's centre of mass) sits ``h`` below it.
  Extra moments: the pendulum term ``-m_total g h sin(theta)`` and the gravity moment of point
  loads on the arms, ``-g cos(theta) sum_i x_i m_i``. A load m_i at arm tip (x_i, y_i) adds its
  inertia about the pivot, ``m_i (x_i^2 + h^2)``.
- ``"attitude"``: 3-DOF rotation about the centre of mass, quaternion attitude (body FRD to world
  NED). Point loads m_i at r_i = (x_i, y_i, 0) move the centre of mass to
  ``c = sum_i m_i r_i / (M + sum_i m_i)``; the inertia about c follows from the parallel-axis
  theorem, ``J = I_n + M (|c|^2 E - c c^T) + sum_i m_i (|r_i - c|^2 E - (r_i - c)(r_i - c)^T)``,
  a full symmetric matrix. Gravity acts at the centre of mass and has no moment about it: a load
  acts through the shift of the centre of mass, the rotors' thrust now acting at r_i - c. With
  loads, ``J omega_dot = A omega + tau - omega x (J omega)`` (:func:`euler_omega_dot_matrix`).

sitl_plant/faults.py computes the loads' inertia and c.

Integration is semi-implicit Euler (rates first, then attitude with the new rates), quaternion
normalised every step.

| symbol     | name here          | meaning                                          | unit        |
|------------|--------------------|--------------------------------------------------|-------------|
| I_n        | inertia_kg_m2      | principal moments (I_xx, I_yy, I_zz)             | kg m^2      |
| A          | damping_nm_s_rad   | diagonal damping, negative = dissipative         | N m s/rad   |
| omega      | omega_rad_s        | body rates (p, q, r), FRD                        | rad/s       |
| u          | tau_nm             | moment of the propellers                         | N m         |
| d          | tau_nm (included)  | external moments (loads, pendulum)               | N m         |
| theta      | theta_rad          | pitch angle, positive nose up                    | rad         |
| h          | com_offset_m       | centre of mass below (+) the test-bed pivot      | m           |
| q_wxyz     | q_wxyz             | attitude quaternion, body to world (NED)         | -           |
| M          | mass_kg            | vehicle mass without loads                       | kg          |
| m_i, r_i   | load_kg, arm_xy_m  | point load and the position of its arm tip       | kg, m       |
| c          | com_xy_m           | centre of mass of vehicle and loads (body x, y)  | m           |
| J          | inertia_matrix     | inertia about c, loads included (row-major 3x3)  | kg m^2      |
| g          | GRAVITY_M_S2       | standard gravity                                 | m/s^2       |
"""

from __future__ import annotations

import math
from dataclasses import dataclass

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class RigidBody:
    """Constant parameters of the rotational dynamics.

    Attributes
    ----------
    inertia_kg_m2 : tuple of float
        Principal moments of inertia (I_xx, I_yy, I_zz).
    damping_nm_s_rad : tuple of float
        Diagonal of A (Eq. 5); negative is dissipative.
    mass_kg : float
        Vehicle mass without loads.
    com_offset_m : float
        Test-bed only: centre of mass below (+) the pivot.
    """

    inertia_kg_m2: tuple[float, float, float]
    damping_nm_s_rad: tuple[float, float, float]
    mass_kg: float
    com_offset_m: float = 0.0


# ---------------------------------------------------------------------------------------------
# 1-DOF pitch test-bed


def pitch_external_nm(theta_rad: float, pendulum_nm: float, load_moment_nm: float) -> float:
    """Gravity moments on the pitch test-bed.

    Parameters
    ----------
    theta_rad : float
        Pitch angle, positive nose up.
    pendulum_nm : float
        ``m_total g h``: the pendulum moment amplitude (h = centre of mass below the pivot).
    load_moment_nm : float
        ``-g sum_i x_i m_i``: the arm loads' pitch moment at theta = 0.

    Returns
    -------
    float
        ``-pendulum_nm sin(theta) + load_moment_nm cos(theta)``, N m.
    """
    return -pendulum_nm * math.sin(theta_rad) + load_moment_nm * math.cos(theta_rad)


def pitch_accel_rad_s2(q_rad_s: float, tau_nm: float, i_yy_kg_m2: float,
                       damping_nm_s_rad: float) -> float:
    """Eq. 2 with Eq. 5 on the test-bed (p = r = 0): ``q_dot = (A q + tau) / I_yy``.

    Parameters
    ----------
    q_rad_s : float
        Pitch rate.
    tau_nm : float
        Total pitch moment (propellers + gravity moments).
    i_yy_kg_m2 : float
        Pitch inertia.
    damping_nm_s_rad : float
        Pitch damping A_yy (negative = dissipative).

    Returns
    -------
    float
        Pitch acceleration, rad/s^2.
    """
    return (damping_nm_s_rad * q_rad_s + tau_nm) / i_yy_kg_m2


def pitch_step(theta_rad: float, q_rad_s: float, tau_nm: float, dt_s: float,
               i_yy_kg_m2: float, damping_nm_s_rad: float, pendulum_nm: float = 0.0,
               load_moment_nm: float = 0.0) -> tuple[float, float]:
    """One semi-implicit Euler step of the pitch test-bed.

    Parameters
    ----------
    theta_rad, q_rad_s : float
        Pitch angle and rate at the start of the step.
    tau_nm : float
        Propeller pitch moment over the step.
    dt_s : float
        Physics step.
    i_yy_kg_m2, damping_nm_s_rad : float
        Pitch inertia and damping.
    pendulum_nm, load_moment_nm : float
        See :func:`pitch_external_nm`.

    Returns
    -------
    (float, float)
        Pitch angle and rate at the end of the step.
    """
    tau = tau_nm + pitch_external_nm(theta_rad, pendulum_nm, load_moment_nm)
    q_rad_s = q_rad_s + dt_s * (damping_nm_s_rad * q_rad_s + tau) / i_yy_kg_m2
    return theta_rad + dt_s * q_rad_s, q_rad_s


# ---------------------------------------------------------------------------------------------
# 3-DOF attitude


def euler_omega_dot(omega_rad_s, tau_nm, inertia_kg_m2, damping_nm_s_rad):
    """Eq. 4 with Eq. 5: ``omega_dot = I^-1 (A omega + tau - H_0 f(omega))``.

    Parameters
    ----------
    omega_rad_s : sequence of 3 float
        Body rates (p, q, r).
    tau_nm : sequence of 3 float
        External moment except damping (propellers, loads, disturbances).
    inertia_kg_m2, damping_nm_s_rad : sequence of 3 float
        Principal inertia and diagonal damping.

    Returns
    -------
    tuple of 3 float
        Body angular acceleration, rad/s^2.
    """
    p, q, r = omega_rad_s
    ix, iy, iz = inertia_kg_m2
    ax, ay, az = damping_nm_s_rad
    lx, ly, lz = tau_nm
    return ((ax * p + lx - (iz - iy) * q * r) / ix,
            (ay * q + ly - (ix - iz) * p * r) / iy,
            (az * r + lz - (iy - ix) * p * q) / iz)


def quat_normalise(q_wxyz):
    """Unit quaternion in the direction of ``q_wxyz`` (returns a tuple).

    Parameters
    ----------
    q_wxyz : sequence of 4 float
        A non-zero quaternion (w, x, y, z).

    Returns
    -------
    tuple of 4 float
        The unit quaternion.
    """
    w, x, y, z = q_wxyz
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    return (w * n, x * n, y * n, z * n)


def quat_integrate(q_wxyz, omega_rad_s, dt_s):
    """Advance a body-to-world quaternion by body rates over ``dt_s``
    (``q_dot = q (x) [0, omega] / 2``).

    Parameters
    ----------
    q_wxyz : sequence of 4 float
        Attitude at the start of the step.
    omega_rad_s : sequence of 3 float
        Body rates held over the step.
    dt_s : float
        Step.

    Returns
    -------
    tuple of 4 float
        Normalised attitude at the end of the step.
    """
    w, x, y, z = q_wxyz
    p, q, r = omega_rad_s
    h = 0.5 * dt_s
    return quat_normalise((w + h * (-x * p - y * q - z * r),
                           x + h * (w * p + y * r - z * q),
                           y + h * (w * q - x * r + z * p),
                           z + h * (w * r + x * q - y * p)))


def quat_to_euler(q_wxyz) -> tuple[float, float, float]:
    """ZYX Euler angles (roll, pitch, yaw) of a body-to-world quaternion, rad.

    Parameters
    ----------
    q_wxyz : sequence of 4 float
        A body-to-world quaternion (w, x, y, z).

    Returns
    -------
    tuple of 3 float
        (roll, pitch, yaw), rad; pitch in [-pi/2, pi/2].
    """
    w, x, y, z = q_wxyz
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    pitch = math.asin(1.0 if s > 1.0 else (-1.0 if s < -1.0 else s))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return (roll, pitch, yaw)


def euler_to_quat(euler_rad) -> tuple[float, float, float, float]:
    """Body-to-world quaternion of ZYX Euler angles (roll, pitch, yaw), rad.

    Parameters
    ----------
    euler_rad : sequence of 3 float
        (roll, pitch, yaw), rad.

    Returns
    -------
    tuple of 4 float
        The unit quaternion (w, x, y, z).
    """
    cr, sr = math.cos(0.5 * euler_rad[0]), math.sin(0.5 * euler_rad[0])
    cp, sp = math.cos(0.5 * euler_rad[1]), math.sin(0.5 * euler_rad[1])
    cy, sy = math.cos(0.5 * euler_rad[2]), math.sin(0.5 * euler_rad[2])
    return (cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def world_to_body(q_wxyz, v_world):
    """``R^T v``: a world (NED) vector expressed in the body frame.

    Parameters
    ----------
    q_wxyz : sequence of 4 float
        A body-to-world quaternion (w, x, y, z).
    v_world : sequence of 3 float
        A vector in the world (NED) frame, any unit.

    Returns
    -------
    tuple of 3 float
        The vector in the body frame, same unit.
    """
    w, x, y, z = q_wxyz
    vx, vy, vz = v_world
    # R^T = rotation by the conjugate quaternion
    r00 = 1.0 - 2.0 * (y * y + z * z)
    r01 = 2.0 * (x * y - w * z)
    r02 = 2.0 * (x * z + w * y)
    r10 = 2.0 * (x * y + w * z)
    r11 = 1.0 - 2.0 * (x * x + z * z)
    r12 = 2.0 * (y * z - w * x)
    r20 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (y * z + w * x)
    r22 = 1.0 - 2.0 * (x * x + y * y)
    return (r00 * vx + r10 * vy + r20 * vz,
            r01 * vx + r11 * vy + r21 * vz,
            r02 * vx + r12 * vy + r22 * vz)


def gravity_body_down(q_wxyz) -> tuple[float, float, float]:
    """The world down unit vector e_z (NED) in the body frame: third row of R.

    Parameters
    ----------
    q_wxyz : sequence of 4 float
        A body-to-world quaternion (w, x, y, z).

    Returns
    -------
    tuple of 3 float
        e_z in body axes (a unit vector).
    """
    w, x, y, z = q_wxyz
    return (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))


# ---------------------------------------------------------------------------------------------
# a full inertia matrix (a vehicle with loads; sitl_plant/faults.py gives J)


def inverse3(m):
    """Inverse of a row-major 3x3 matrix (tuple of 9 float), by the adjugate.

    Parameters
    ----------
    m : sequence of 9 float
        The matrix, row-major (an inertia matrix, kg m^2).

    Returns
    -------
    tuple of 9 float
        Its inverse, row-major (1/(kg m^2)).

    Raises
    ------
    ValueError
        The matrix is singular or not finite.
    """
    a, b, c, d, e, f, g, h, i = m
    co = (e * i - f * h, -(d * i - f * g), d * h - e * g)
    det = a * co[0] + b * co[1] + c * co[2]
    if det == 0.0 or not math.isfinite(det):
        raise ValueError(f"singular inertia matrix {m!r}: allowed a positive-definite matrix")
    k = 1.0 / det
    return (co[0] * k, -(b * i - c * h) * k, (b * f - c * e) * k,
            co[1] * k, (a * i - c * g) * k, -(a * f - c * d) * k,
            co[2] * k, -(a * h - b * g) * k, (a * e - b * d) * k)


def euler_omega_dot_matrix(omega_rad_s, tau_nm, inertia_matrix, inertia_inv, damping_nm_s_rad):
    """Euler's equation with a full inertia matrix: ``J^-1 (A omega + tau - omega x (J omega))``.

    Parameters
    ----------
    omega_rad_s : sequence of 3 float
        Body rates (p, q, r).
    tau_nm : sequence of 3 float
        External moment about the centre of mass except damping.
    inertia_matrix, inertia_inv : tuple of 9 float
        J and J^-1, row-major.
    damping_nm_s_rad : sequence of 3 float
        Diagonal damping A.

    Returns
    -------
    tuple of 3 float
        Body angular acceleration, rad/s^2.
    """
    p, q, r = omega_rad_s
    j = inertia_matrix
    hx = j[0] * p + j[1] * q + j[2] * r
    hy = j[3] * p + j[4] * q + j[5] * r
    hz = j[6] * p + j[7] * q + j[8] * r
    ax, ay, az = damping_nm_s_rad
    mx = ax * p + tau_nm[0] - (q * hz - r * hy)
    my = ay * q + tau_nm[1] - (r * hx - p * hz)
    mz = az * r + tau_nm[2] - (p * hy - q * hx)
    v = inertia_inv
    return (v[0] * mx + v[1] * my + v[2] * mz,
            v[3] * mx + v[4] * my + v[5] * mz,
            v[6] * mx + v[7] * my + v[8] * mz)


def attitude_step(q_wxyz, omega_rad_s, tau_nm, dt_s, inertia_kg_m2, damping_nm_s_rad,
                  inertia_matrix=None, inertia_inv=None):
    """One semi-implicit Euler step of the 3-DOF rotation.

    Parameters
    ----------
    q_wxyz : sequence of 4 float
        Attitude at the start of the step.
    omega_rad_s : sequence of 3 float
        Body rates at the start of the step.
    tau_nm : sequence of 3 float
        External moment except damping (propellers + loads), held over the step.
    dt_s : float
        Physics step.
    inertia_kg_m2, damping_nm_s_rad : sequence of 3 float
        Principal inertia and diagonal damping.
    inertia_matrix, inertia_inv : tuple of 9 float, optional
        J and J^-1 (``sitl_plant.faults.loaded_body``, :func:`inverse3`): when given they replace
        ``inertia_kg_m2`` (a vehicle with loads).

    Returns
    -------
    (tuple of 4 float, tuple of 3 float)
        Attitude and rates at the end of the step.
    """
    if inertia_matrix is None:
        a = euler_omega_dot(omega_rad_s, tau_nm, inertia_kg_m2, damping_nm_s_rad)
    else:
        a = euler_omega_dot_matrix(omega_rad_s, tau_nm, inertia_matrix, inertia_inv,
                                   damping_nm_s_rad)
    w = (omega_rad_s[0] + dt_s * a[0], omega_rad_s[1] + dt_s * a[1], omega_rad_s[2] + dt_s * a[2])
    return quat_integrate(q_wxyz, w, dt_s), w

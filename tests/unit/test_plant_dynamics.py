"""Rigid-body dynamics (Eqs. 1-6): pitch test-bed and 3-DOF attitude."""

import math

import pytest

from sitl_plant import dynamics as dyn
from sitl_plant import faults

pytestmark = pytest.mark.unit


PLUS = [(0.0, 0.28), (0.28, 0.0), (-0.28, 0.0), (0.0, -0.28)]
M_KG, LOAD_KG = 1.5, 0.5


def test_load_of_half_kg_on_rear_arm_gives_1_37_nm_nose_up_on_the_test_bed():
    """Weight of 0.5 kg at x = -0.28 m: -g x m cos(theta) = 9.80665 * 0.28 * 0.5 = 1.3729 N m."""
    loads = [0.0, 0.0, LOAD_KG, 0.0]
    load0 = -dyn.GRAVITY_M_S2 * sum(x * m for (x, _), m in zip(PLUS, loads))
    assert dyn.pitch_external_nm(0.0, 0.0, load0) == pytest.approx(1.37293, abs=1e-5)
    assert dyn.pitch_external_nm(math.pi / 3, 0.0, load0) == pytest.approx(0.5 * 1.37293,
                                                                            abs=1e-5)


@pytest.mark.parametrize("arm, h_m, expected", [
    (3, 0.0, 0.5 * 0.28 ** 2),                 # m x^2 = 0.0392 kg m^2: +39 % of I_yy = 0.1
    (2, 0.0, 0.5 * 0.28 ** 2),                 # the front arm alike
    (1, 0.0, 0.0),                             # on the pitch axis: no lever
    (3, -0.03, 0.5 * (0.28 ** 2 + 0.03 ** 2)),  # arm plane 3 cm above the pivot: m (x^2 + h^2)
    (4, -0.03, 0.5 * 0.03 ** 2),
])
def test_load_adds_its_inertia_about_the_test_bed_pivot(arm, h_m, expected):
    loads = [0.0] * 4
    loads[arm - 1] = LOAD_KG
    assert faults.pitch_load_inertia_kg_m2(PLUS, loads, h_m) == pytest.approx(expected, rel=1e-12)


def _arm_load(arm):
    loads = [0.0] * 4
    loads[arm - 1] = LOAD_KG
    return loads


def test_load_on_rear_arm_shifts_centre_of_mass_and_adds_parallel_axis_inertia_in_3dof():
    """c = m r / (M + m) = 0.5 (-0.28) / 2 = -0.07 m. About c: the vehicle at +0.07 m and the load
    at -0.21 m give I_yy, I_zz + 1.5 * 0.07^2 + 0.5 * 0.21^2 = 0.0294 kg m^2 (= M m / (M + m)
    x^2); I_xx and the products unchanged. At the unloaded hover thrust M g the rotors, now
    0.07 m ahead of c, pitch the nose up by 0.07 * 1.5 * 9.80665 = 1.0297 N m."""
    com, j = faults.loaded_body((0.1, 0.1, 0.18), M_KG, PLUS, _arm_load(3))
    assert com == pytest.approx((-0.07, 0.0), abs=1e-15)
    assert j == pytest.approx((0.1, 0.0, 0.0, 0.0, 0.1294, 0.0, 0.0, 0.0, 0.2094), abs=1e-12)
    roll, pitch = faults.thrust_moment_shift_nm(com, M_KG * dyn.GRAVITY_M_S2)
    assert (roll, pitch) == pytest.approx((0.0, 1.02970), abs=1e-5)


def test_load_on_right_arm_rolls_right_wing_down_in_3dof():
    """Arm 1 at y = +0.28 m: c_y = +0.07 m, I_xx and I_zz + 0.0294 kg m^2, roll moment
    c_y M g = +1.0297 N m (FRD: positive roll lowers the right arm)."""
    com, j = faults.loaded_body((0.1, 0.1, 0.18), M_KG, PLUS, _arm_load(1))
    assert com == pytest.approx((0.0, 0.07), abs=1e-15)
    assert j == pytest.approx((0.1294, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.2094), abs=1e-12)
    assert faults.thrust_moment_shift_nm(com, M_KG * dyn.GRAVITY_M_S2) == pytest.approx(
        (1.02970, 0.0), abs=1e-5)


def test_load_on_diagonal_arm_gives_products_of_inertia_in_3dof():
    """x frame, arm 1 at (a, a), a = 0.28 / sqrt 2: with mu = M m / (M + m) = 0.375 kg,
    J = I + mu (|r|^2 E - r r^T): I_xx, I_yy + mu a^2 = 0.0147, I_zz + 2 mu a^2 = 0.0294 and
    I_xy = -mu a^2 = -0.0147 kg m^2."""
    a = 0.28 / math.sqrt(2.0)
    arms = [(a, a), (-a, -a), (a, -a), (-a, a)]
    com, j = faults.loaded_body((0.1, 0.1, 0.18), M_KG, arms, _arm_load(1))
    assert com == pytest.approx((a / 4, a / 4), abs=1e-15)
    assert j == pytest.approx((0.1147, -0.0147, 0.0, -0.0147, 0.1147, 0.0, 0.0, 0.0, 0.2094),
                              abs=1e-12)
    j_inv = dyn.inverse3(j)
    eye = [sum(j[3 * r + k] * j_inv[3 * k + c] for k in range(3)) for r in range(3)
           for c in range(3)]
    assert eye == pytest.approx([1, 0, 0, 0, 1, 0, 0, 0, 1], abs=1e-12)


def test_matrix_euler_equation_matches_the_principal_one_and_keeps_momentum():
    w, inertia = (0.3, -0.7, 1.1), (0.08, 0.1, 0.18)
    diag = (0.08, 0, 0, 0, 0.1, 0, 0, 0, 0.18)
    got = dyn.euler_omega_dot_matrix(w, (0.1, 0.2, 0.3), diag, dyn.inverse3(diag),
                                     (-0.02, -0.02, -0.02))
    assert got == pytest.approx(dyn.euler_omega_dot(w, (0.1, 0.2, 0.3), inertia,
                                                    (-0.02, -0.02, -0.02)), rel=1e-12)
    _, j = faults.loaded_body(inertia, M_KG, [(0.2, 0.2), (-0.2, -0.2), (0.2, -0.2),
                                              (-0.2, 0.2)], [0.3, 0.0, 0.1, 0.0])
    j_inv = dyn.inverse3(j)

    def h_norm(om):
        return math.sqrt(sum(sum(j[3 * r + k] * om[k] for k in range(3)) ** 2
                             for r in range(3)))

    q, om = (1.0, 0.0, 0.0, 0.0), (1.0, 0.5, -0.8)
    h0 = h_norm(om)
    for _ in range(2000):  # 1 s of torque-free rotation about the principal axes of J
        q, om = dyn.attitude_step(q, om, (0.0, 0.0, 0.0), 1.0 / 2000.0, inertia, (0.0,) * 3,
                                  j, j_inv)
    assert abs(h_norm(om) - h0) / h0 < 1e-3


def test_pendulum_term_restores_when_com_is_below_pivot():
    assert dyn.pitch_external_nm(0.1, 2.0, 0.0) == pytest.approx(-2.0 * math.sin(0.1))


def test_pitch_step_is_semi_implicit_euler():
    th, q = dyn.pitch_step(0.0, 1.0, 0.5, 0.01, 0.1, -0.02)
    q_exp = 1.0 + 0.01 * (-0.02 * 1.0 + 0.5) / 0.1
    assert (th, q) == pytest.approx((0.01 * q_exp, q_exp), rel=1e-12)


def test_euler_omega_dot_matches_omega_cross_i_omega():
    w, inertia = (0.3, -0.7, 1.1), (0.08, 0.1, 0.18)
    iw = [i * x for i, x in zip(inertia, w)]
    cross = (w[1] * iw[2] - w[2] * iw[1], w[2] * iw[0] - w[0] * iw[2], w[0] * iw[1] - w[1] * iw[0])
    got = dyn.euler_omega_dot(w, (0.0, 0.0, 0.0), inertia, (0.0, 0.0, 0.0))
    assert got == pytest.approx([-c / i for c, i in zip(cross, inertia)], rel=1e-12)


def test_free_rotation_conserves_angular_momentum_magnitude():
    inertia, dt = (0.08, 0.1, 0.18), 1.0 / 2000.0
    q, w = (1.0, 0.0, 0.0, 0.0), (1.0, 0.5, -0.8)
    h0 = math.sqrt(sum((i * x) ** 2 for i, x in zip(inertia, w)))
    for _ in range(2000):  # 1 s
        q, w = dyn.attitude_step(q, w, (0.0, 0.0, 0.0), dt, inertia, (0.0, 0.0, 0.0))
    h1 = math.sqrt(sum((i * x) ** 2 for i, x in zip(inertia, w)))
    assert abs(h1 - h0) / h0 < 1e-3
    assert math.sqrt(sum(c * c for c in q)) == pytest.approx(1.0, abs=1e-12)


def test_quaternion_euler_round_trip():
    e = (0.2, -0.4, 1.3)
    assert dyn.quat_to_euler(dyn.euler_to_quat(e)) == pytest.approx(e, abs=1e-12)


def test_gravity_in_body_frame_when_pitched_nose_up():
    q = dyn.euler_to_quat((0.0, 0.3, 0.0))
    assert dyn.world_to_body(q, (0.0, 0.0, 1.0)) == pytest.approx(
        (-math.sin(0.3), 0.0, math.cos(0.3)), abs=1e-12)
    assert dyn.gravity_body_down(q) == pytest.approx(dyn.world_to_body(q, (0.0, 0.0, 1.0)))


@pytest.mark.parametrize("arm, x_m, y_m", [(1, 0.0, 0.28), (2, 0.28, 0.0), (3, -0.28, 0.0),
                                           (4, 0.0, -0.28)])
def test_load_on_each_arm_in_both_models(arm, x_m, y_m):
    """0.5 kg at the tip r = (x, y) of each arm of the plus frame (M = 1.5 kg).
    Test-bed: inertia m x^2 about the pivot (0.0392 on arms 2, 3; 0 on 1, 4) and moment
    -g x m = -4.9033 x N m (nose up for the rear arm 3). 3-DOF: c = m r / (M + m) = r / 4,
    J - I = mu (|r|^2 E - r r^T) with mu = M m / (M + m) = 0.375 kg, so I_xx + mu y^2, I_yy +
    mu x^2, I_zz + mu (x^2 + y^2), and at the hover thrust M g the moment (c_y, -c_x) M g."""
    loads = _arm_load(arm)
    g, mu = dyn.GRAVITY_M_S2, 0.375
    assert faults.pitch_load_inertia_kg_m2(PLUS, loads) == pytest.approx(0.5 * x_m ** 2,
                                                                         abs=1e-15)
    load0 = -g * sum(x * m for (x, _), m in zip(PLUS, loads))
    assert dyn.pitch_external_nm(0.0, 0.0, load0) == pytest.approx(-g * 0.5 * x_m, abs=1e-12)
    com, j = faults.loaded_body((0.1, 0.1, 0.18), M_KG, PLUS, loads)
    assert com == pytest.approx((x_m / 4, y_m / 4), abs=1e-15)
    assert j == pytest.approx((0.1 + mu * y_m ** 2, -mu * x_m * y_m, 0.0,
                               -mu * x_m * y_m, 0.1 + mu * x_m ** 2, 0.0,
                               0.0, 0.0, 0.18 + mu * (x_m ** 2 + y_m ** 2)), abs=1e-12)
    assert faults.thrust_moment_shift_nm(com, M_KG * g) == pytest.approx(
        (y_m / 4 * M_KG * g, -x_m / 4 * M_KG * g), abs=1e-12)

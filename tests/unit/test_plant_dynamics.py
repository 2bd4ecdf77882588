"""Rigid-body dynamics (Eqs. 1-6): pitch test-bed and 3-DOF attitude."""

import math

import pytest

from sitl_plant import dynamics as dyn

pytestmark = pytest.mark.unit


def test_load_of_half_kg_on_rear_arm_gives_1_37_nm_nose_up():
    arms = [(0.0, 0.28), (0.28, 0.0), (-0.28, 0.0), (0.0, -0.28)]
    loads = [0.0, 0.0, 0.5, 0.0]
    tau = dyn.load_moment_body_nm((1.0, 0.0, 0.0, 0.0), arms, loads)
    assert tau == pytest.approx((0.0, 1.373, 0.0), abs=1e-3)
    # the pitch test-bed term has the cos(theta) lever
    load0 = -dyn.GRAVITY_M_S2 * sum(x * m for (x, _), m in zip(arms, loads))
    assert dyn.pitch_external_nm(0.0, 0.0, load0) == pytest.approx(1.373, abs=1e-3)
    assert dyn.pitch_external_nm(math.pi / 3, 0.0, load0) == pytest.approx(0.5 * 1.373, abs=1e-3)
    q = dyn.euler_to_quat((0.0, math.pi / 3, 0.0))
    assert dyn.load_moment_body_nm(q, arms, loads)[1] == pytest.approx(0.5 * 1.373, abs=1e-3)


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

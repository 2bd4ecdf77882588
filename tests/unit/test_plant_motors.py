"""Motor model: throttle map (Eqs. 38-43), engine fail, lag, thrust coefficient."""

import math

import pytest

from mavaug.config import VehicleConfig
from sitl_plant.dynamics import GRAVITY_M_S2
from sitl_plant.motors import (MotorBank, effective_throttle_pct, motor_params,
                               speed_from_throttle_rad_s, throttle_from_speed_pct, thrust_n,
                               thrust_ratio_from_d)

pytestmark = pytest.mark.unit

P = motor_params(VehicleConfig())


def test_thrust_coefficient_is_derived_from_hover():
    assert P.k_thrust_n_s2 == pytest.approx(1.5 * GRAVITY_M_S2 / (4 * 387.84 ** 2), rel=1e-12)
    assert P.k_thrust_n_s2 == pytest.approx(2.45e-5, rel=0.01)
    assert 4 * thrust_n(P.hover_speed_rad_s, P) == pytest.approx(1.5 * GRAVITY_M_S2, rel=1e-12)


def test_hover_throttle_matches_eq_40():
    t0 = throttle_from_speed_pct(387.84, P)
    assert t0 == pytest.approx(50.96, abs=0.05)
    assert speed_from_throttle_rad_s(t0, 0.0, P) == pytest.approx(387.84, rel=1e-12)


def test_d_minus_12_in_hover_loses_34_percent_thrust():
    t0 = throttle_from_speed_pct(P.hover_speed_rad_s, P)
    om = speed_from_throttle_rad_s(t0, -12.0, P)
    loss = 1.0 - thrust_n(om, P) / thrust_n(P.hover_speed_rad_s, P)
    assert loss == pytest.approx(0.34, abs=0.005)
    # Eq. 43 gives the same gamma^2
    assert thrust_ratio_from_d(-12.0, t0, P) == pytest.approx(1.0 - loss, rel=1e-9)


def test_throttle_plus_d_is_clipped_to_limits():
    assert effective_throttle_pct(95.0, 20.0, 1.0, P) == 100.0
    assert effective_throttle_pct(5.0, -20.0, 1.0, P) == 0.0
    assert speed_from_throttle_rad_s(5.0, -20.0, P) == pytest.approx(78.9)


def test_engine_fail_mask_scales_throttle_of_masked_motor_only():
    bank = MotorBank(P, 1e-3)
    bank.set_faults((0.0,) * 4, 0b0010, 0.5)
    bank.step([60.0] * 4)
    assert bank.throttle_eff_pct == pytest.approx([60.0, 30.0, 60.0, 60.0])


def test_motor_lag_reaches_63_percent_after_one_time_constant():
    dt = 1e-4
    bank = MotorBank(P, dt)
    w0 = bank.omega_rad_s[0]
    target = speed_from_throttle_rad_s(80.0, 0.0, P)
    for _ in range(int(round(P.lag_s / dt))):
        bank.step([80.0] * 4)
    frac = (bank.omega_rad_s[0] - w0) / (target - w0)
    assert frac == pytest.approx(1.0 - math.exp(-1.0), abs=1e-9)

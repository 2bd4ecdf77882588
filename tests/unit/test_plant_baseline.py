"""Baseline attitude P -> rate PID."""

import pytest

from mavaug.config import BaselineConfig
from sitl_plant.baseline import Baseline

pytestmark = pytest.mark.unit


def test_rate_setpoint_is_clipped_and_p_term_follows():
    b = Baseline(BaselineConfig(rate_i_nm_rad=(0.0, 0.0, 0.0)), (2.5, 2.5, 0.6), 0.002)
    u = b.step((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 2.0, 0.0))  # 3 * 2 rad/s > 4 rad/s limit
    assert u[1] == pytest.approx(0.5 * 4.0)
    u = b.step((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.1, 0.0))
    assert u[1] == pytest.approx(0.5 * 0.3)


def test_integrator_is_clamped_at_its_limit():
    cfg = BaselineConfig(rate_p_nm_s_rad=(0.0, 0.0, 0.0), rate_i_nm_rad=(1.0, 1.0, 1.0))
    b = Baseline(cfg, (2.5, 2.5, 0.6), 0.002)
    for _ in range(5000):
        u = b.step((0.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 0.0))
    assert u[1] == pytest.approx(1.0)  # integrator_limit_nm pitch


def test_conditional_integration_stops_when_output_saturates():
    cfg = BaselineConfig(rate_p_nm_s_rad=(3.0, 3.0, 3.0), rate_i_nm_rad=(1.0, 1.0, 1.0))
    b = Baseline(cfg, (2.5, 2.5, 0.6), 0.002)
    for _ in range(100):
        u = b.step((0.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, 0.0))
    assert u[1] == 2.5
    assert b.integ_nm[1] == pytest.approx(0.002)  # integrated once, before the first saturation


def test_d_on_measurement_opposes_rate_increase():
    cfg = BaselineConfig(rate_p_nm_s_rad=(0.0,) * 3, rate_i_nm_rad=(0.0,) * 3,
                         rate_d_nm_s2_rad=(0.01,) * 3, d_filter_s=0.0)
    b = Baseline(cfg, (2.5, 2.5, 0.6), 0.002)
    b.step((0.0,) * 3, (0.0,) * 3, (0.0,) * 3)
    u = b.step((0.0,) * 3, (0.0, 0.1, 0.0), (0.0,) * 3)
    assert u[1] == pytest.approx(-0.01 * 0.1 / 0.002)


def test_pitch_only_axes_leave_roll_and_yaw_zero():
    b = Baseline(BaselineConfig(), (2.5, 2.5, 0.6), 0.002, axes=(1,))
    u = b.step((0.1, 0.0, 0.1), (0.2, 0.0, 0.2), (0.0, 0.3, 0.0))
    assert u[0] == 0.0 and u[2] == 0.0 and u[1] > 0.0

"""The oracle floor (mavaug/oracle.py): it reads the true disturbance torque, cancels it through the
vehicle's actuator path, and no law does better on paper-load."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mavaug import engine, metrics, oracle, study
from mavaug.config import law_for, load_scenario
from sitl_plant.dynamics import GRAVITY_M_S2
from sitl_plant.sim import Plant

pytestmark = pytest.mark.integration


def _short(sc, duration_s):
    return dataclasses.replace(sc, config=dataclasses.replace(sc.config, duration_s=duration_s))


@pytest.mark.parametrize("mode, expected_nm", [
    ("pitch", 0.5 * GRAVITY_M_S2 * 0.28),                     # weight m g x: 1.3729 N m
    ("attitude", 1.5 * GRAVITY_M_S2 * 0.5 * 0.28 / 2.0),      # M g c_x, c_x = m x / (M + m)
])
def test_oracle_reads_the_loads_moment(mode, expected_nm):
    """0.5 kg on arm 3 (x = -0.28 m) of the vehicle at rest: on the test-bed the disturbance is
    the weight's moment m g |x| = 1.3729 N m nose up; in 3-DOF the unloaded hover thrust M g
    acting 0.07 m ahead of the shifted centre of mass, 1.0297 N m."""
    sc = load_scenario("paper-load")
    plant = Plant(dataclasses.replace(sc.vehicle, mode=mode))
    orc = oracle.Oracle(plant)
    assert orc.disturbance_nm() == (0.0, 0.0, 0.0)
    plant.set_load(3, 0.5)
    d = orc.disturbance_nm()
    assert d == pytest.approx((0.0, expected_nm, 0.0), abs=1e-9)
    assert orc(plant.sense()) == pytest.approx((0.0, -expected_nm, 0.0), abs=1e-9)


def test_oracle_reads_a_thrust_loss_as_the_moment_the_motor_lost():
    """d = -12 % on motor 2 (front, x = +0.28 m), flown by the oracle for 1 s: once the motors
    have settled, the disturbance is x k_T (Omega_2^2 - Omega_free^2), with Omega_2 the faulted
    speed and Omega_free = m (T_eff - d) + q the speed the same throttle gives without the
    offset (T_eff: the throttle motor 2 sees, offset included), about -0.35 N m nose down."""
    sc = load_scenario("paper-load")
    cfg = dataclasses.replace(sc.config, events=(), reference=dataclasses.replace(
        sc.config.reference, amplitude_deg=0.0))
    plant = Plant(sc.vehicle, cfg)
    orc = oracle.Oracle(plant)
    plant.set_motor_d(2, -12.0)
    for _ in range(500):
        tel = plant.sense()
        plant.advance(orc(tel))
    mp = plant.motor
    w2 = plant.motors.omega_rad_s[1]
    w_free = mp.slope_rad_s_pct * (plant.motors.throttle_eff_pct[1] + 12.0) + mp.offset_rad_s
    expected = 0.28 * mp.k_thrust_n_s2 * (w2 * w2 - w_free * w_free)
    d = orc.disturbance_nm()
    assert d[1] == pytest.approx(expected, rel=1e-3)
    assert -0.40 < d[1] < -0.30
    assert abs(plant.truth.euler_rad[1]) < np.radians(0.05)   # and it cancels it


@pytest.fixture(scope="module")
def floor_case():
    """paper-load to the end of its indicator window (7 s + 3 s), every law and the oracle."""
    sc = _short(load_scenario("paper-load"), 10.5)
    cmp = study.compare(sc, "l1", with_oracle=True)
    mrac = engine.run(sc, law_for("mrac", sc))
    return sc, cmp, mrac


def test_no_law_beats_the_oracle_on_paper_load(floor_case):
    """The floor is the response to the load arriving before its cancellation has come through
    the input delay and the motors' lag: about 0.06 s / 0.22 deg / 0.02 deg. L1, the MRAC and
    the baseline alone all lie above it in peak and average error."""
    sc, cmp, mrac = floor_case
    o = cmp.oracle_row()
    print(f"oracle: {o}")
    assert 0.1 < o.max_error_deg < 0.4 and 0.005 < o.avg_error_deg < 0.05
    c = sc.config
    mrac_row = metrics.indicators(mrac.t_s, mrac.theta_rad, cmp.desired.theta_rad,
                                  c.disturbance_t_s, c.window_s)
    for row in (*cmp.rows(), mrac_row):
        assert row.max_error_deg > o.max_error_deg
        assert row.avg_error_deg > o.avg_error_deg
    t = study.table_load(cmp, study.PAPER_L1)
    assert t["oracle"] == o.as_dict()
    assert t["adaptive_over_oracle"]["max_error_deg"] == pytest.approx(
        cmp.rows()[0].max_error_deg / o.max_error_deg)


def test_oracle_leaves_the_load_cancelled_in_steady_state(floor_case):
    """1 s after the load the oracle's attitude is the desired one to 0.01 deg, and before the
    load it is the desired response exactly (nothing to cancel)."""
    _, cmp, _ = floor_case
    r, d = cmp.oracle, cmp.desired
    assert r.law == oracle.ORACLE
    before = r.t_s < 7.0
    assert np.array_equal(r.theta_rad[before], d.theta_rad[before])
    late = r.t_s > 8.0
    assert np.degrees(np.abs(r.theta_rad[late] - d.theta_rad[late])).max() < 0.01

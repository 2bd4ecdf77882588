"""The Plant stepping loop (docs/CONTRACTS.md "Plant")."""

import dataclasses
import math

import numpy as np
import pytest

from mavaug.config import (BaselineConfig, EventConfig, ReferenceConfig, ScenarioConfig,
                           SensorConfig, VehicleConfig)
from sitl_plant.sim import Plant

pytestmark = pytest.mark.unit

V = VehicleConfig()


def run(plant, seconds, u_a=(0.0, 0.0, 0.0)):
    for _ in range(int(round(seconds / plant.dt_s))):
        plant.sense()
        plant.advance(u_a)


def test_rates_and_clock():
    p = Plant(V)
    assert p.dt_s == pytest.approx(0.002) and p.substeps == 4 and p.input_delay_steps == 4
    run(p, 0.1)
    assert p.tick == 50 and p.time_s == pytest.approx(0.1)


@pytest.mark.parametrize("mode", ["pitch", "attitude"])
def test_hover_without_faults_or_noise_stays_at_zero(mode):
    p = Plant(dataclasses.replace(V, mode=mode))
    run(p, 2.0)
    t = p.truth
    assert max(map(abs, t.euler_rad + t.omega_rad_s)) < 1e-9
    tel = p.sense()
    assert tel.motor_speed_rad_s == pytest.approx((387.84,) * 4, rel=1e-9)
    assert tel.accel_m_s2 == pytest.approx((0.0, 0.0, -9.80665))


def test_sense_is_idempotent_within_a_tick():
    p = Plant(V)
    assert p.sense() is p.sense()
    p.advance()
    assert p.sense().tick == 1


@pytest.mark.parametrize("mode, tau_nm, i_yy", [
    ("pitch", 1.37293, 0.1 + 0.5 * 0.28 ** 2),        # weight m g x, inertia m x^2 about the pivot
    ("attitude", 1.02970, 0.1 + 0.375 * 0.28 ** 2),   # M g c_x about c; mu x^2 (mu = M m/(M+m))
])
def test_load_on_arm_3_adds_its_moment_and_its_inertia(mode, tau_nm, i_yy):
    """Over the first period u_b = 0 and the motors hover, so q = tau dt / I_yy (the loaded
    inertia: 0.1392 kg m^2 on the test-bed, 0.1294 about the shifted centre of mass in 3-DOF)."""
    p = Plant(dataclasses.replace(V, mode=mode))
    p.set_load(3, 0.5)
    assert p.faults.load_kg == (0.0, 0.0, 0.5, 0.0)
    p.sense()
    p.advance()
    q_expected = tau_nm * p.dt_s / i_yy
    assert p.truth.omega_rad_s[1] == pytest.approx(q_expected, rel=0.005)
    assert abs(p.truth.omega_rad_s[0]) < 1e-12 and abs(p.truth.omega_rad_s[2]) < 1e-12
    p.clear_faults()  # the unloaded inertia again (white box)
    assert p._iyy == V.inertia_kg_m2[1] and p._j is None


def test_load_event_mid_period_uses_the_loaded_inertia_from_its_physics_step():
    """A load event at 1 ms fires at physics step 2 of the first period (4 steps of 0.5 ms):
    two steps at hover, then two with the load, q = 2 * 0.0005 * 1.37293 / 0.1392 = 9.863e-3
    rad/s (the unloaded I_yy would give 1.373e-2)."""
    scen = ScenarioConfig(events=(EventConfig(t_s=0.001, kind="load", arm=3, mass_kg=0.5),))
    p = Plant(V, scen)
    p.sense()
    p.advance()
    assert p.truth.omega_rad_s[1] == pytest.approx(2 * 0.0005 * 1.37293 / 0.1392, rel=0.005)


@pytest.mark.parametrize("mode", ["pitch", "attitude"])
def test_negative_d_on_motor_2_pitches_nose_down(mode):
    p = Plant(dataclasses.replace(V, mode=mode))
    p.set_motor_d(2, -12.0)
    run(p, 0.2)
    assert p.truth.euler_rad[1] < -0.01
    p.clear_faults()
    assert p.faults.d_pct == (0.0,) * 4


def test_torque_command_is_saturated_and_reported():
    p = Plant(V)
    info = p.advance((0.0, 10.0, -10.0))
    assert info.u_cmd_nm == (0.0, 2.5, -0.6)
    assert info.u_a_applied_nm == (0.0, 2.5, -0.6)  # u_b = 0 at rest


@pytest.mark.parametrize("extra_s, steps", [(0.0, 4), (0.0015, 7), (0.012, 28)])
def test_input_delay_is_a_physics_rate_fifo(extra_s, steps):
    p = Plant(V)
    p.extra_input_delay_s = extra_s
    assert p.input_delay_steps == steps
    seen = []
    real_step = p.motors.step
    p.motors.step = lambda thr: (seen.append(thr[1]), real_step(thr))[1]
    for k in range(30):
        p.sense()
        p.advance((0.0, 0.5 if k >= 10 else 0.0, 0.0))
    first = next(j for j, t in enumerate(seen) if t > seen[0] + 1e-9)
    assert first == 10 * p.substeps + steps


def test_seeded_noise_is_reproducible_and_seed_dependent():
    v = dataclasses.replace(V, sensors=SensorConfig(gyro_noise_rad_s=0.01,
                                                    attitude_noise_rad=0.002))

    def trace(seed):
        p = Plant(v, rng=np.random.default_rng(seed))
        out = []
        for _ in range(3000):  # crosses a noise-block refill
            out.append(p.sense().omega_rad_s[1])
            p.advance()
        return out

    a, b, c = trace(7), trace(7), trace(8)
    assert a == b and a != c
    assert np.std(a[:100]) == pytest.approx(0.01, rel=0.3)
    assert Plant(v).sense().omega_rad_s == Plant(v).sense().omega_rad_s  # default seed


def test_sensor_lag_delays_measurement():
    v = dataclasses.replace(V, sensors=SensorConfig(lag_s=0.02))
    p = Plant(v)
    p.set_load(3, 0.5)
    run(p, 0.1)
    assert 0.0 < p.sense().omega_rad_s[1] < p.truth.omega_rad_s[1]


@pytest.mark.parametrize("mode", ["pitch", "attitude"])
def test_baseline_tracks_30_deg_pitch_step(mode):
    scen = ScenarioConfig(reference=ReferenceConfig(kind="step", amplitude_deg=30.0, start_s=0.5))
    p = Plant(dataclasses.replace(V, mode=mode), scen)
    peak, late = 0.0, []
    for _ in range(int(5.0 / p.dt_s)):
        p.sense()
        p.advance()
        th = math.degrees(p.truth.euler_rad[1])
        peak = max(peak, th)
        if p.time_s >= 3.5:
            late.append(th)
    assert max(abs(x - 30.0) for x in late) < 0.1
    assert peak < 34.0  # about 7 % overshoot with the default gains


def test_attitude_mode_free_rotation_keeps_angular_momentum():
    zero = (0.0, 0.0, 0.0)
    v = dataclasses.replace(V, mode="attitude", damping_nm_s_rad=zero,
                            inertia_kg_m2=(0.08, 0.1, 0.18),
                            baseline=BaselineConfig(attitude_p_1_s=zero, rate_p_nm_s_rad=zero,
                                                    rate_i_nm_rad=zero))
    p = Plant(v)
    p._omega = (1.0, 0.5, -0.8)  # white-box initial condition
    inertia = v.inertia_kg_m2

    def h():
        return math.sqrt(sum((i * w) ** 2 for i, w in zip(inertia, p.truth.omega_rad_s)))

    h0 = h()
    run(p, 1.0)
    assert abs(h() - h0) / h0 < 1e-3


def test_scenario_events_fire_once_at_their_physics_step():
    scen = ScenarioConfig(events=(EventConfig(t_s=0.0105, kind="thrust_loss", motor=2, d_pct=-12.0),
                                  EventConfig(t_s=0.05, kind="clear")))
    p = Plant(V, scen)
    for k in range(6):
        p.sense()
        p.advance()
        if k == 4:
            assert p.faults.d_pct == (0.0,) * 4  # tick 4 ends at 0.010 s
    assert p.faults.d_pct == (0.0, -12.0, 0.0, 0.0)
    run(p, 0.2)
    assert [(round(t, 6), e.kind) for t, e in p.fired_events] == \
        [(0.0105, "thrust_loss"), (0.05, "clear")]
    assert p.faults.d_pct == (0.0,) * 4


def test_engine_fail_mask_reduces_thrust_of_motor():
    p = Plant(V)
    p.set_engine_fail(0b0010, 0.8)
    assert p.faults.engine_fail_mask == 2 and p.faults.engine_mul == 0.8
    run(p, 0.1)
    assert p.sense().motor_throttle_pct[1] < p.sense().motor_throttle_pct[2]
    assert p.truth.euler_rad[1] < 0.0

"""The pure d_hat estimator (mavaug/can/estimator.py) against the plant's own motor model."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavaug.can.estimator import EstimatorParams, ThrustLossEstimator
from sitl_plant.motors import MotorBank, MotorParams

pytestmark = pytest.mark.unit

M, Q, TAU = 6.06, 78.9, 0.015
HOVER_PCT = (387.84 - Q) / M


def _bank(dt_phys_s: float) -> MotorBank:
    p = MotorParams(M, Q, 0.0, 100.0, TAU, 2.45e-5, 4e-7, 387.84)
    return MotorBank(p, dt_phys_s, 4)


def _run(est, bank, throttles_of_tick, ticks, substeps, delay_steps=0, start_tick=0, fifo=None):
    """Drive bank at the physics rate with a delay FIFO; feed est like the bus does."""
    dt = est.p.command_period_s
    fifo = fifo if fifo is not None else [throttles_of_tick(0)] * delay_steps
    for k in range(start_tick, start_tick + ticks):
        thr = throttles_of_tick(k)
        for _ in range(substeps):
            fifo.append(thr)
            bank.step(fifo.pop(0))
        est.on_command(k * dt, thr)
        for i in range(4):
            est.on_speed((k + 1) * dt, i + 1, bank.omega_rad_s[i])
    return fifo


def test_d_hat_is_zero_without_fault_under_moving_throttle():
    est = ThrustLossEstimator(EstimatorParams(command_period_s=1 / 400, lag_s=TAU,
                                              command_delay_s=0.0))
    bank = _bank(1 / 2000)
    wave = lambda k: [HOVER_PCT + 10 * math.sin(0.05 * k + i) for i in range(4)]  # noqa: E731
    _run(est, bank, wave, 800, 5)
    snap = est.snapshot(2.0)
    assert all(abs(d) < 0.05 for d in snap.d_hat_pct)
    assert snap.faulty_motor is None


@pytest.mark.parametrize("motor", [1, 2, 3, 4])
def test_d_hat_tracks_a_minus_12_step_within_half_a_second(motor):
    dt = 1 / 500
    est = ThrustLossEstimator(EstimatorParams(command_period_s=dt, lag_s=TAU,
                                              command_delay_s=0.002))
    bank = _bank(1 / 2000)
    wave = lambda k: [HOVER_PCT + 5 * math.sin(0.03 * k + i) for i in range(4)]  # noqa: E731
    fifo = _run(est, bank, wave, 250, 4, delay_steps=4)
    d = [0.0] * 4
    d[motor - 1] = -12.0
    bank.set_faults(d, 0, 1.0)
    _run(est, bank, wave, 250, 4, start_tick=250, fifo=fifo)  # 0.5 s
    snap = est.snapshot(1.0)
    for i, dh in enumerate(snap.d_hat_pct):
        assert abs(dh - d[i]) < 1.0, (i, dh)
    assert abs(snap.d_hat_pct[motor - 1] + 12.0) < 0.05
    assert snap.faulty_motor == motor and snap.faulty_motors == (motor,)


def test_fault_latch_has_hysteresis():
    p = EstimatorParams(filter_s=0.0, fault_threshold_pct=5.0, fault_clear_pct=3.0)
    est = ThrustLossEstimator(p)
    est.on_command(0.0, [50.0] * 4)
    model = M * 50.0 + Q  # steady: the model stays there
    for d, faulty in ((-6.0, 2), (-4.0, 2), (-2.0, None)):
        est.on_command(0.0, [50.0] * 4)
        est.on_speed(0.0, 2, model + M * d)
        assert est.snapshot(0.0).faulty_motor == faulty, d


def test_silent_motor_reported_after_silent_after_s():
    est = ThrustLossEstimator(EstimatorParams(silent_after_s=0.2), start_s=0.0)
    assert est.snapshot(0.1).silent_motors == ()
    assert est.snapshot(0.25).silent_motors == (1, 2, 3, 4)  # never heard
    for m in (1, 2, 3, 4):
        est.on_speed(0.3, m, 300.0)
    est.on_speed(0.45, 1, 300.0)
    est.on_speed(0.45, 2, 300.0)
    est.on_speed(0.45, 4, 300.0)
    assert est.snapshot(0.45).silent_motors == ()
    assert est.snapshot(0.55).silent_motors == (3,)
    assert not est.snapshot(0.1).command_silent
    assert est.snapshot(0.3).command_silent


def test_non_finite_and_out_of_range_inputs_are_rejected_and_counted():
    est = ThrustLossEstimator(EstimatorParams())
    est.on_command(0.0, [50.0, math.nan, 50.0, 50.0])
    est.on_command(0.0, [50.0, 50.0])
    est.on_speed(0.0, 2, math.inf)
    est.on_speed(0.0, 9, 300.0)
    assert est.rejected == 4 and est.commands == 0
    assert est.snapshot(0.0).d_hat_pct == (None, None, None, None)


def test_params_reject_bad_values():
    with pytest.raises(ValueError):
        EstimatorParams(slope_rad_s_pct=0.0)
    with pytest.raises(ValueError):
        EstimatorParams(fault_clear_pct=6.0, fault_threshold_pct=5.0)
    with pytest.raises(ValueError):
        EstimatorParams(command_period_s=math.nan)


@settings(max_examples=40, deadline=None)
@given(d=st.floats(-30.0, 30.0), t0=st.floats(35.0, 65.0),
       amp=st.floats(0.0, 4.0), delay_steps=st.integers(0, 6))
def test_d_hat_converges_to_the_true_offset_for_any_unclipped_case(d, t0, amp, delay_steps):
    dt = 1 / 400
    est = ThrustLossEstimator(EstimatorParams(command_period_s=dt, lag_s=TAU,
                                              command_delay_s=delay_steps / 2000))
    bank = _bank(1 / 2000)
    bank.set_faults([d, 0.0, 0.0, 0.0], 0, 1.0)
    wave = lambda k: [t0 + amp * math.sin(0.02 * k), t0, t0, t0]  # noqa: E731
    _run(est, bank, wave, 300, 5, delay_steps=delay_steps)
    snap = est.snapshot(1.0)
    assert all(x is not None and math.isfinite(x) for x in snap.d_hat_pct)
    assert abs(snap.d_hat_pct[0] - d) < 0.1
    assert all(abs(x) < 0.05 for x in snap.d_hat_pct[1:])

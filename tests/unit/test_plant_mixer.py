"""Mixer: exact inversion, numbering, saturation."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavaug.config import VehicleConfig
from sitl_plant.dynamics import GRAVITY_M_S2
from sitl_plant.mixer import Mixer
from sitl_plant.motors import motor_params, speed_from_throttle_rad_s, thrust_n

pytestmark = pytest.mark.unit

P = motor_params(VehicleConfig())
HOVER_N = 1.5 * GRAVITY_M_S2
torque = st.tuples(st.floats(-2.5, 2.5), st.floats(-2.5, 2.5), st.floats(-0.05, 0.05))


@pytest.mark.parametrize("frame", ["plus", "x"])
@settings(max_examples=60, deadline=None)
@given(tau=torque)
def test_mixer_round_trip_through_throttle_returns_the_torque(frame, tau):
    mix = Mixer(frame, 0.28, P)
    f = mix.thrusts_n(tau, HOVER_N)
    assert mix.moment_nm(f) == pytest.approx(tau, abs=1e-9)
    assert sum(f) == pytest.approx(HOVER_N, rel=1e-12)
    thr = mix.throttle_pct(tau, HOVER_N)
    if all(0.0 < t < 100.0 for t in thr):  # inside the limits the map inverts exactly
        f2 = [thrust_n(speed_from_throttle_rad_s(t, 0.0, P), P) for t in thr]
        assert mix.moment_nm(f2) == pytest.approx(tau, abs=1e-9)


def test_plus_numbering_motor_2_front_3_rear_raise_pitch():
    mix = Mixer("plus", 0.28, P)
    f = mix.thrusts_n((0.0, 1.0, 0.0), HOVER_N)
    assert f[1] > f[0] > f[2] and f[0] == pytest.approx(f[3])
    assert f[1] - f[2] == pytest.approx(1.0 / 0.28)
    f = mix.thrusts_n((1.0, 0.0, 0.0), HOVER_N)  # roll right: left motor (4) up
    assert f[3] > f[0]


def test_x_numbering_front_motors_raise_pitch():
    mix = Mixer("x", 0.28, P)
    f = mix.thrusts_n((0.0, 1.0, 0.0), HOVER_N)
    assert f[0] > f[1] and f[2] > f[3]  # 1 FR, 3 FL up; 2 RL, 4 RR down


def test_pitch_only_mixer_ignores_roll_and_yaw():
    mix = Mixer("plus", 0.28, P, pitch_only=True)
    assert mix.thrusts_n((2.0, 0.5, 0.3), HOVER_N) == \
        pytest.approx(mix.thrusts_n((0.0, 0.5, 0.0), HOVER_N))


def test_saturated_command_clips_throttle_to_limits():
    mix = Mixer("plus", 0.28, P)
    thr = mix.throttle_pct((0.0, 50.0, 0.0), HOVER_N)
    assert thr[1] == 100.0 and thr[2] == 0.0
    assert thr[0] == pytest.approx(thr[3])


@pytest.mark.parametrize("frame, pitch_only", [("plus", True), ("plus", False), ("x", False)])
@settings(max_examples=40, deadline=None)
@given(tau=torque)
def test_throttle_pct_maps_exactly_the_thrusts_of_thrusts_n(frame, pitch_only, tau):
    """throttle_pct computes the thrusts inline (the 1 kHz path); they must be thrusts_n's, bit
    for bit, then mapped through the inverse thrust curve and clipped."""
    import math

    mix = Mixer(frame, 0.28, P, pitch_only=pitch_only)
    lo, hi = P.throttle_min_pct, P.throttle_max_pct
    want = []
    for f in mix.thrusts_n((0.0, tau[1], 0.0) if pitch_only else tau, HOVER_N):
        t = (math.sqrt(f * mix._k_t_inv) - P.offset_rad_s) * (1.0 / P.slope_rad_s_pct) \
            if f > 0.0 else lo
        want.append(min(max(t, lo), hi))
    assert mix.throttle_pct(tau, HOVER_N) == want

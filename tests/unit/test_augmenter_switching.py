"""The augmenter's switching under hostile timing: a late or missed
sample never buys a step bigger than 1 % of the limit; a short stale gap costs a few steps, not a
new ramp; a latched fault keeps u_a at 0 whatever the (reset) law says."""

from __future__ import annotations

import numpy as np
import pytest

from mavaug.augmenter import Augmenter
from mavaug.config import law_for, load_scenario
from sitl_plant.sim import Plant

pytestmark = pytest.mark.unit

DT = 0.002


@pytest.fixture(scope="module")
def vehicle():
    return load_scenario("paper-load").vehicle


def _plant(vehicle):
    p = Plant(vehicle, None, rng=np.random.default_rng(0))
    p.set_load(3, 0.5)
    return p


def _fly(plant, aug, seconds, every=1, transition_only=False):
    """Closed loop; the augmenter sees one sample in ``every`` ticks (the others are lost).
    With ``transition_only`` the outputs after the transition ended are left out."""
    out = []
    for k in range(int(round(seconds / plant.dt_s))):
        tel = plant.sense()
        u = aug.step(tel.time_s, tel.omega_rad_s, tel.u_b_nm) if k % every == 0 else aug.u_a_nm
        plant.advance(u)
        if transition_only and not aug.transition:
            continue
        out.append(u)
    return np.array(out)


def _max_step_frac(seq, vehicle, start=(0.0, 0.0, 0.0)):
    s = np.vstack([np.asarray(start, float)[None, :], np.asarray(seq, float).reshape(-1, 3)])
    return float(np.max(np.abs(np.diff(s, axis=0)) / np.asarray(vehicle.torque_limit_nm)))


@pytest.mark.parametrize("every", [2, 5, 10])
def test_a_ramp_with_lost_samples_still_moves_1_percent_per_output(vehicle, every):
    plant, aug = _plant(vehicle), Augmenter(law_for("l1"), vehicle)
    seq = _fly(plant, aug, 2.0, every, transition_only=True)   # the ramp in
    assert len(seq) >= 0.5 / DT
    assert _max_step_frac(seq, vehicle) <= 0.01 + 1e-12
    u = aug.u_a_nm
    aug.disengage()
    seq2 = _fly(plant, aug, 2.0, every)
    assert _max_step_frac(seq2, vehicle, u) <= 0.01 + 1e-12
    assert tuple(seq2[-1]) == (0.0, 0.0, 0.0)


def test_late_stale_steps_never_jump(vehicle):
    plant, aug = _plant(vehicle), Augmenter(law_for("l1"), vehicle)
    seq = _fly(plant, aug, 2.0)
    t = aug.t_last_s
    out = [tuple(seq[-1])]
    for gap in (0.006, 0.030, 0.002, 0.050, 0.002, 0.002):  # a descheduled companion
        t += gap
        out.append(aug.step_stale(t))
    assert _max_step_frac(out[1:], vehicle, out[0]) <= 0.01 + 1e-12


def test_a_short_stale_gap_costs_a_few_steps_not_a_new_ramp(vehicle):
    plant, aug = _plant(vehicle), Augmenter(law_for("l1"), vehicle)
    seq = _fly(plant, aug, 2.0)
    u0 = seq[-1, 1]
    assert u0 < -1.0
    t = aug.t_last_s
    for k in range(1, 6):                                   # 10 ms without input
        plant.advance(aug.step_stale(t + k * DT))
    assert aug.status().stale and aug.u_a_nm[1] > u0        # fading
    assert aug.gain == 1.0
    u1 = aug.u_a_nm
    back = _fly(plant, aug, 0.1)
    assert not aug.status().stale and aug.gain == 1.0        # no new ramp from 0
    assert _max_step_frac(back[:1], vehicle, u1) <= 0.01 + 1e-12
    assert np.all(back[:, 1] < -1.0)                         # it never let go of the load


def test_a_full_fade_ramps_the_gain_in_again_from_zero(vehicle):
    plant, aug = _plant(vehicle), Augmenter(law_for("l1"), vehicle)
    _fly(plant, aug, 2.0)
    t = aug.t_last_s
    k = 0
    while aug.u_a_nm != (0.0, 0.0, 0.0):
        k += 1
        plant.advance(aug.step_stale(t + k * DT))
    assert aug.gain == 0.0 and k * DT <= 0.2
    _fly(plant, aug, 0.1)
    assert 0.0 < aug.gain < 0.5


def test_a_latched_fault_holds_u_a_at_zero_while_the_reset_law_runs_on(vehicle):
    plant, aug = _plant(vehicle), Augmenter(law_for("l1"), vehicle)
    seq = _fly(plant, aug, 2.0)
    aug.law.state.omega_hat[1] = float("nan")                # the law's state goes bad
    after = _fly(plant, aug, 1.0)
    st = aug.status()
    assert st.fault_latched and st.law_resets == 1
    assert _max_step_frac(after, vehicle, seq[-1]) <= 0.01 + 1e-12
    z = np.flatnonzero(np.all(after == 0.0, axis=1))
    assert len(z) and np.all(after[z[0]:] == 0.0)            # 0 and staying there
    assert z[0] * DT <= 0.2
    assert aug.estimates()["sigma"][1] != 0.0                # the reset law adapts again
    aug.engage()                                            # clears the latch: ramps in again
    again = _fly(plant, aug, 1.0)
    assert _max_step_frac(again, vehicle) <= 0.01 + 1e-12 and again[-1, 1] < -1.0

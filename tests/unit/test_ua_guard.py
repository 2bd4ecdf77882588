"""The plant's last word on u_a (sitl_plant.ua_guard): transitions are ramps, tracking is not."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sitl_plant.ua_guard import AppliedTorqueGuard

pytestmark = pytest.mark.unit

LIM = (1.0, 2.0, 0.5)
DT = 0.002
STEP = tuple(0.01 * t for t in LIM)     # 5 /s x dt = 1 % of the limit per tick


def test_tracking_passes_the_companions_u_a_unchanged_however_fast_it_moves():
    g = AppliedTorqueGuard(LIM, DT)
    assert g.apply((0.0, 0.0, 0.0)) == (0.0, 0.0, 0.0) and g.tracking
    # the law's own response at a load onset: 5 % of the limit per tick passes as it is
    for k in range(1, 20):
        u = (0.0, -0.1 * k, 0.0)
        assert g.apply(u) == u
    assert g.limited_ticks == 0


def test_a_dead_companion_hands_over_to_the_baseline_in_a_ramp_not_a_step():
    g = AppliedTorqueGuard(LIM, DT)
    g.apply((0.0, 0.0, 0.0))
    held = (0.3, -1.4, 0.1)
    assert g.apply(held) == held                     # tracking: 70 % of the pitch limit
    seen = [held]
    for _ in range(200):
        seen.append(g.apply(None))
    for a, b in zip(seen, seen[1:]):
        for i in range(3):
            assert abs(b[i] - a[i]) <= STEP[i] + 1e-15
    assert seen[-1] == (0.0, 0.0, 0.0)
    # pitch: 1.4 N m at 0.02 N m per tick is 70 ticks
    k_zero = next(k for k, u in enumerate(seen) if u[1] == 0.0)
    assert k_zero == 70


def test_a_resumed_companion_is_ramped_back_in_then_tracked():
    g = AppliedTorqueGuard(LIM, DT)
    g.apply((0.0, 0.0, 0.0))
    g.apply((0.0, -1.0, 0.0))
    g.apply(None)                                    # one tick lost
    assert g.applied_nm[1] == pytest.approx(-0.98) and not g.tracking
    u = g.apply((0.0, -1.2, 0.0))                    # back, asking for more
    assert u[1] == pytest.approx(-1.0)               # 1 % a tick towards it
    for _ in range(9):
        u = g.apply((0.0, -1.2, 0.0))
    assert u[1] == pytest.approx(-1.18) and not g.tracking
    assert g.apply((0.0, -1.2, 0.0)) == (0.0, -1.2, 0.0) and g.tracking
    assert g.apply((0.0, -0.9, 0.0)) == (0.0, -0.9, 0.0)   # tracking again: no limit


def test_a_first_u_a_far_from_zero_is_ramped_in():
    g = AppliedTorqueGuard(LIM, DT)
    assert g.apply((0.0, 1.0, 0.0))[1] == pytest.approx(0.02)
    assert g.limited_ticks == 1


u3 = st.tuples(*(st.floats(-t, t) for t in LIM))


@given(st.lists(st.one_of(st.none(), u3), min_size=1, max_size=80))
def test_no_step_above_the_rate_except_while_tracking(seq):
    g = AppliedTorqueGuard(LIM, DT)
    prev = (0.0, 0.0, 0.0)
    for u in seq:
        was_tracking = g.tracking
        out = g.apply(u)
        if not (was_tracking and u is not None):
            assert all(abs(o - p) <= s + 1e-12 for o, p, s in zip(out, prev, STEP))
        else:
            assert out == u
        prev = out


def test_a_slew_rate_that_is_not_positive_is_refused():
    with pytest.raises(ValueError, match="slew_frac_per_s"):
        AppliedTorqueGuard(LIM, DT, 0.0)


def test_the_companions_own_transition_is_limited_per_tick_even_when_outputs_are_skipped():
    g = AppliedTorqueGuard(LIM, DT)
    g.apply((0.0, 0.0, 0.0))
    g.apply((0.0, -1.0, 0.0))
    assert g.tracking
    # the companion fades out at 1 % an output, but the vehicle flies only every other output
    u = g.apply((0.0, -1.0 + 2 * STEP[1], 0.0), transition=True)
    assert u[1] == pytest.approx(-1.0 + STEP[1]) and not g.tracking
    u = g.apply((0.0, -1.0 + 4 * STEP[1], 0.0), transition=True)
    assert u[1] == pytest.approx(-1.0 + 2 * STEP[1])
    # the transition over (flag clear) and caught up: tracking, unlimited again
    u = g.apply((0.0, -1.0 + 2.5 * STEP[1], 0.0))
    assert u[1] == pytest.approx(-1.0 + 2.5 * STEP[1]) and g.tracking
    assert g.apply((0.0, -0.5, 0.0)) == (0.0, -0.5, 0.0)

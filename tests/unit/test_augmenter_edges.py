"""The safety wrapper's edges (mavaug/augmenter.py), driven by a toy law whose output the test
sets: the u_a limit outside and inside a transition on each axis and sign, a zero ramp time, the
state a new augmenter starts in, a non-finite time stamp, the dt clamp's bounds, the fault's
reason, and a stale fade that ends only when every axis is at 0. These pin lines the closed-loop
tests reach only through the wire (the mutation run of docs/TESTING.md found them open)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from mavaug.augmenter import Augmenter
from mavaug.config import law_for, load_scenario
from mavaug.laws.registry import register, unregister
from mavaug.laws.types import LawOutput

pytestmark = pytest.mark.unit

DT = 0.002


class ToyLaw:
    """Outputs ``ToyLaw.out`` (N m) whatever the input; the Law protocol, nothing more."""

    out = (0.0, 0.0, 0.0)

    def __init__(self, *_):
        self.steps = 0

    @property
    def kind(self) -> str:
        return "toy"

    def reset(self) -> None:
        self.steps = 0

    def step(self, inp, dt_s):
        self.steps += 1
        return LawOutput(ToyLaw.out)

    def estimates(self) -> dict:
        return {"steps": (float(self.steps), 0.0, 0.0)}

    def state_ok(self, limit: float) -> bool:
        return True


@pytest.fixture()
def toy():
    register("toy", ToyLaw)
    try:
        yield
    finally:
        unregister("toy")
        ToyLaw.out = (0.0, 0.0, 0.0)


def _aug(ramp_s=None, engaged=True):
    sc = load_scenario("paper-load")
    lf = law_for("toy", sc)
    if ramp_s is not None:
        lf = dataclasses.replace(lf, augmenter=dataclasses.replace(lf.augmenter, ramp_s=ramp_s))
    return Augmenter(lf, sc.vehicle, engaged=engaged)


def _settle(aug, t0=0.0, n=2000):
    """Fresh samples until the ramp and any transition are over; the last time."""
    t = t0
    for k in range(n):
        t = t0 + k * DT
        aug.step(t, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    return t


def test_a_new_augmenter_is_not_stale_and_has_no_fault(toy):
    aug = _aug()
    st = aug.status()
    assert st.stale is False and st.fault_latched is False and st.fault_reason == ""
    aug.step(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert aug.stale is False


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_limit_holds_on_each_axis_outside_and_inside_a_transition(toy, sign):
    aug = _aug()
    lim = aug.limit_nm
    ToyLaw.out = tuple(sign * 3.0 * x for x in lim)          # beyond the limit on every axis
    t = _settle(aug)
    assert not aug.transition and aug.gain == 1.0             # outside a transition
    assert aug.u_a_nm == tuple(sign * x for x in lim)
    aug.disengage()                                           # inside one: the ramp out
    u = aug.step(t + DT, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert aug.transition
    for i in range(3):
        assert sign * u[i] <= lim[i] and sign * u[i] > 0.9 * lim[i]
    for k in range(2, 20):                     # the ramp follows gain x the clamped output
        u = aug.step(t + k * DT, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        assert aug.transition and 0.0 < aug.gain < 1.0
        for i in range(3):
            assert u[i] == pytest.approx(sign * aug.gain * lim[i], rel=1e-9)


def test_a_zero_ramp_time_engages_in_one_step_under_the_rate_limit(toy):
    aug = _aug(ramp_s=0.0)
    ToyLaw.out = (0.0, 0.1, 0.0)
    u = aug.step(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert aug.gain == 1.0                                    # no division by a zero ramp
    assert 0.0 < u[1] <= 0.1 + 1e-12


def test_a_non_finite_time_stamp_is_refused_and_the_rate_budget_survives_it(toy):
    aug = _aug()
    ToyLaw.out = (0.0, 0.5, 0.0)
    aug.step(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    u0 = aug.step(DT, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    aug.step(math.nan, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert aug.rejected_nonfinite == 1
    u1 = aug.step(2 * DT, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    u2 = aug.step(3 * DT, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert u1[1] > u0[1] and u2[1] > u1[1]                    # the ramp goes on moving


def test_a_non_finite_sample_at_a_stale_time_fades_from_that_time(toy):
    aug = _aug()
    ToyLaw.out = (0.0, 0.5, 0.0)
    t = _settle(aug)
    assert aug.u_a_nm[1] == 0.5 and not aug.stale
    late = t + 10 * aug.stale_s                               # long after: input is stale
    aug.step(late, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert aug.stale and aug.u_a_nm[1] < 0.5                  # judged at its own time stamp


@pytest.mark.parametrize("bound", ["dt_min_s", "dt_max_s"])
def test_dt_at_the_clamp_bounds_is_not_clamped(toy, bound):
    aug = _aug()
    dt = getattr(aug.config, bound)
    aug.step(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    aug.step(dt, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))         # dt - 0.0 == dt exactly
    assert aug.dt_clamped == 0
    beyond = 0.5 * dt if bound == "dt_min_s" else 2.0 * dt
    aug.step(dt + beyond, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert aug.dt_clamped == 1


def test_a_non_finite_law_output_latches_the_named_fault(toy):
    aug = _aug()
    ToyLaw.out = (0.0, math.inf, 0.0)
    aug.step(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert aug.fault_latched and aug.fault_reason == "non-finite or exploding law state"


def test_a_stale_fade_keeps_the_gain_until_every_axis_is_at_zero(toy):
    aug = _aug()
    lim = aug.limit_nm
    ToyLaw.out = (0.9 * lim[0], 0.0, 0.0)                     # roll holds u_a, pitch is 0
    t = _settle(aug)
    assert aug.u_a_nm[0] > 0.0 and aug.u_a_nm[1] == 0.0
    k = 0
    while aug.u_a_nm[0] > 0.0 and k < 1000:
        k += 1
        aug.step_stale(t + aug.stale_s + k * DT)
        if aug.u_a_nm[0] > 0.0:
            assert aug.gain == 1.0, k                         # not reset while roll fades
    assert aug.u_a_nm == (0.0, 0.0, 0.0) and aug.gain == 0.0

"""The safety wrapper (mavaug/augmenter.py): agreement with the pure law step, the u_a limit,
the non-finite and time guards, the engage/disengage ramps, stale input and the fault latch."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavaug.augmenter import Augmenter
from mavaug.config import law_for, load_scenario
from mavaug.laws import LawInput, make_law
from sitl_plant.sim import Plant

pytestmark = pytest.mark.unit

# L1; the direct MRAC ("mrac") has its own test under the augmenter in
# tests/unit/test_mrac_observer.py (its estimates are gains, theta_*)
ADAPTIVE = ("l1",)
DT = 0.002                       # 500 Hz, the vehicle's control rate
STEP_FRAC = 0.01                 # 1 % of the torque limit per step at 500 Hz
TOL = 1e-12


@pytest.fixture(scope="module")
def vehicle():
    v = load_scenario("paper-load").vehicle
    assert v.control_rate_hz == 500.0
    return v


def _clip(x, lim):
    return lim if x > lim else (-lim if x < -lim else x)


def _max_step(vehicle):
    return tuple(STEP_FRAC * t + TOL for t in vehicle.torque_limit_nm)


def _loaded_plant(vehicle):
    """Zero reference, 0.5 kg on arm 3 from the start: the law has ~1.37 N m to cancel."""
    plant = Plant(vehicle, None, rng=np.random.default_rng(0))
    plant.set_load(3, 0.5)
    return plant


def _fly(plant, aug, seconds, on_tick=None):
    """Closed loop for ``seconds``; returns the u_a sequence (n, 3)."""
    out = []
    for _ in range(int(round(seconds / plant.dt_s))):
        tel = plant.sense()
        if on_tick is not None:
            on_tick(tel.time_s)
        u = aug.step(tel.time_s, tel.omega_rad_s, tel.u_b_nm)
        plant.advance(u)
        out.append(u)
    return np.array(out)


def _assert_rate_limited(seq, vehicle, start=None):
    """Consecutive outputs differ by at most 1 % of the torque limit (500 Hz)."""
    seq = np.asarray(seq)
    if start is not None:
        seq = np.vstack([np.asarray(start)[None, :], seq])
    d = np.abs(np.diff(seq, axis=0))
    lim = np.array(_max_step(vehicle))
    worst = (d / lim).max() if len(d) else 0.0
    assert np.all(d <= lim), f"largest step {worst:.3f} x the allowed 1 % of the torque limit"


# --------------------------------------------------------------------------------------------
# agreement with the pure step


signal = st.floats(min_value=-3.0, max_value=3.0, allow_nan=False)
sample = st.tuples(st.tuples(signal, signal, signal),                       # omega
                   st.tuples(signal, signal, st.floats(-0.3, 0.3)),         # u_b
                   st.floats(min_value=2e-4, max_value=0.019))              # dt


@pytest.mark.parametrize("kind", ADAPTIVE)
@settings(max_examples=25, deadline=None)
@given(samples=st.lists(sample, min_size=1, max_size=200))
def test_augmenter_and_pure_step_agree(kind, vehicle, samples):
    """Same inputs, same law state; once the ramp is done the augmenter's output is the pure
    step's output (clipped to the augmenter's limit), bit for bit."""
    lf = law_for(kind)
    # a short ramp so the comparison starts early (the ramp itself is tested below)
    lf = dataclasses.replace(lf, augmenter=dataclasses.replace(lf.augmenter, ramp_s=0.01))
    aug = Augmenter(lf, vehicle)
    law = make_law(lf.law, vehicle)
    lim_t = vehicle.torque_limit_nm
    lim_a = aug.limit_nm
    warm = [((0.0, 0.1, 0.0), (0.0, 0.05, 0.0), DT)] * 10
    t = t_prev = 0.0
    ua_prev, ub_prev = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    compared = 0
    for k, (omega, ub, dt) in enumerate(warm + list(samples)):
        if k:
            t_prev, t = t, t + dt
        dt_law = vehicle.control_dt_s if k == 0 else t - t_prev   # the real dt, as measured
        applied = tuple(_clip(b + a, lm) - b for a, b, lm in zip(ua_prev, ub_prev, lim_t))
        out = law.step(LawInput(omega, ub, applied), dt_law)
        ua = aug.step(t, omega, ub)
        st_ = aug.status()
        assert st_.estimates == law.estimates() == aug.estimates()
        if st_.gain == 1.0 and not aug.transition:
            assert ua == tuple(_clip(x, lm) for x, lm in zip(out.u_a_nm, lim_a))
            compared += 1
        ua_prev, ub_prev = ua, ub
    assert compared >= len(samples)
    assert aug.status().rejected_nonfinite == 0 and aug.status().rejected_time == 0


def test_dt_is_the_real_time_between_samples_and_is_clamped(vehicle):
    lf = law_for("l1")
    aug = Augmenter(lf, vehicle)
    law = make_law(lf.law, vehicle)
    times = [0.0, 0.003, 0.0035, 0.5, 0.50001]             # the 0.4965 s gap is clamped to 0.02
    expect_dt = [vehicle.control_dt_s, 0.003, 0.0005, lf.augmenter.dt_max_s,
                 lf.augmenter.dt_min_s]
    ua = (0.0, 0.0, 0.0)
    for t, dt in zip(times, expect_dt):
        law.step(LawInput((0.0, 0.5, 0.0), (0.0, 0.1, 0.0), ua), dt)
        ua = aug.step(t, (0.0, 0.5, 0.0), (0.0, 0.1, 0.0))
        assert aug.status().estimates == law.estimates()
    assert aug.status().dt_clamped == 2


# --------------------------------------------------------------------------------------------
# the limit and the guards


def v3(x):
    return st.tuples(x, x, x)


any_float = st.floats(allow_nan=True, allow_infinity=True)
wide = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False)


@pytest.mark.parametrize("kind", ADAPTIVE)
@settings(max_examples=30, deadline=None)
@given(samples=st.lists(st.tuples(v3(st.one_of(wide, any_float)), v3(st.one_of(wide, any_float)),
                                  st.one_of(st.floats(1e-4, 0.02), st.sampled_from(
                                      [math.nan, math.inf, -math.inf]))),
                        min_size=1, max_size=80))
def test_output_is_finite_and_limited_whatever_the_input(kind, vehicle, samples):
    aug = Augmenter(law_for(kind), vehicle)
    lim = aug.limit_nm
    t = 0.0
    bad = 0
    for omega, ub, dt in samples:
        t_s = t + dt if math.isfinite(dt) else dt
        if math.isfinite(dt):
            t = t_s
        is_bad = not (all(math.isfinite(x) for x in omega + ub) and math.isfinite(t_s))
        bad += is_bad
        ua = aug.step(t_s, omega, ub)
        assert all(math.isfinite(x) for x in ua)
        assert all(abs(x) <= lm for x, lm in zip(ua, lim))
        ua = aug.step_stale(t + 1e-3)
        assert all(math.isfinite(x) for x in ua)
        assert all(abs(x) <= lm for x, lm in zip(ua, lim))
    assert aug.status().rejected_nonfinite == bad


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("where", ["omega", "u_b", "t"])
def test_non_finite_sample_is_ignored_and_counted(vehicle, bad, where):
    aug = Augmenter(law_for("l1"), vehicle)
    for k in range(50):
        aug.step(k * DT, (0.0, 0.2, 0.0), (0.0, 0.1, 0.0))
    before = aug.status()
    t = 50 * DT
    omega = (0.0, bad, 0.0) if where == "omega" else (0.0, 0.2, 0.0)
    ub = (bad, 0.1, 0.0) if where == "u_b" else (0.0, 0.1, 0.0)
    ua = aug.step(bad if where == "t" else t, omega, ub)
    after = aug.status()
    assert all(math.isfinite(x) for x in ua)
    assert after.rejected_nonfinite == before.rejected_nonfinite + 1
    assert after.samples == before.samples                     # never reached the law
    assert after.estimates == before.estimates
    assert not after.fault_latched


def test_time_going_backwards_is_ignored_and_counted(vehicle):
    aug = Augmenter(law_for("l1"), vehicle)
    for k in range(100):
        aug.step(k * DT, (0.0, 0.3, 0.0), (0.0, 0.2, 0.0))
    before = aug.status()
    last = aug.u_a_nm
    for t in (99 * DT, 50 * DT, 0.0, -1.0):                   # equal, then earlier
        assert aug.step(t, (0.0, 5.0, 0.0), (0.0, -1.0, 0.0)) == last
    after = aug.status()
    assert after.rejected_time == before.rejected_time + 4
    assert after.samples == before.samples
    assert after.estimates == before.estimates
    # time moving on again is accepted
    aug.step(100 * DT, (0.0, 0.3, 0.0), (0.0, 0.2, 0.0))
    assert aug.status().samples == before.samples + 1


# --------------------------------------------------------------------------------------------
# engage / disengage


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_engage_and_disengage_ramps_are_bumpless(kind, vehicle):
    plant = _loaded_plant(vehicle)
    lf = law_for(kind)
    aug = Augmenter(lf, vehicle, engaged=False)
    ua_off = _fly(plant, aug, 2.0)
    assert np.all(ua_off == 0.0)                               # disengaged: nothing applied
    # ... but the law kept adapting (predictor told u_a = 0): sigma already near the load
    assert aug.status().estimates["sigma"][1] == pytest.approx(1.37, rel=0.1)

    aug.engage()
    ua_on = _fly(plant, aug, 1.5)
    _assert_rate_limited(ua_on, vehicle, start=ua_off[-1])
    assert aug.status().gain == 1.0
    assert ua_on[-1, 1] == pytest.approx(-1.37, rel=0.05)

    aug.disengage()
    ua_out = _fly(plant, aug, 1.0)
    _assert_rate_limited(ua_out, vehicle, start=ua_on[-1])
    assert aug.status().gain == 0.0
    n_ramp = int(round((lf.augmenter.ramp_s + 0.1) / DT))
    assert np.all(ua_out[n_ramp:] == 0.0)                      # exactly zero after the ramp


def test_ramp_limits_a_jump_of_the_law_output(vehicle):
    """Engaging into a large, already-converged estimate moves u_a by at most 1 %/step."""
    aug = Augmenter(law_for("mrac"), vehicle, engaged=False)
    plant = _loaded_plant(vehicle)
    _fly(plant, aug, 1.5)
    aug.engage()
    seq = _fly(plant, aug, 0.2)
    _assert_rate_limited(seq, vehicle, start=(0.0, 0.0, 0.0))
    assert abs(seq[0, 1]) <= _max_step(vehicle)[1]


# --------------------------------------------------------------------------------------------
# stale input


def _go_stale(kind, vehicle):
    """Fly 2 s with the load, then call step_stale every tick (no fresh samples) until u_a is
    exactly 0 or 200 ms have passed. Returns (aug, plant, u_a before, [(t, u_a, status)])."""
    plant = _loaded_plant(vehicle)
    aug = Augmenter(law_for(kind), vehicle)
    ua = _fly(plant, aug, 2.0)
    assert abs(ua[-1, 1]) > 1.0
    t_last = aug.t_last_s
    seq = []
    while plant.time_s - t_last < 0.2 + 1e-9:
        t = plant.time_s
        u = aug.step_stale(t)
        plant.advance(u)                                       # the plant keeps flying
        seq.append((t, u, aug.status()))
        if u == (0.0, 0.0, 0.0):
            break
    return aug, plant, tuple(ua[-1]), t_last, seq


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_stale_input_freezes_adaptation_and_fades_u_a_to_zero(kind, vehicle):
    stale_s = law_for(kind).augmenter.stale_s
    aug, plant, u0, t_last, seq = _go_stale(kind, vehicle)
    frozen = seq[0][2].estimates
    for t, u, st_ in seq:
        if t - t_last < stale_s:
            assert not st_.stale
            assert u == u0                                     # held until stale_s
        else:
            assert st_.stale, f"not stale {t - t_last:.4f} s after the last sample"
        assert st_.estimates == frozen                         # adaptation frozen
    assert seq[-1][1] == (0.0, 0.0, 0.0), "u_a not exactly 0 within 200 ms of stale input"
    assert seq[-1][0] - t_last <= 0.2
    # (the rate limit of the fade: test_stale_fade_moves_at_most_one_percent_per_tick)

    # fresh samples again: not stale, and the gain ramps in again from 0
    back = _fly(plant, aug, 0.3)
    assert not aug.status().stale
    assert 0.0 < aug.status().gain < 1.0
    assert abs(back[-1, 1]) < abs(u0[1])


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_stale_fade_moves_at_most_one_percent_per_tick(kind, vehicle):
    """The fade after stale input is a ramp too: at most 1 % of the torque limit per 500 Hz
    tick (rate_limit_frac_per_s = 5/s), including the first tick after stale_s: the time the
    output was held before stale_s must not be spent as one jump."""
    aug, plant, u0, _, seq = _go_stale(kind, vehicle)
    _assert_rate_limited([u for _, u, _ in seq], vehicle, start=u0)
    # and when fresh samples return after the gap, the ramp back in starts from 0 gently
    back = _fly(plant, aug, 0.3)
    _assert_rate_limited(back, vehicle, start=(0.0, 0.0, 0.0))


def test_stale_before_any_sample_outputs_zero(vehicle):
    aug = Augmenter(law_for("l1"), vehicle)
    assert aug.step_stale(0.0) == (0.0, 0.0, 0.0)
    assert aug.status().stale


# --------------------------------------------------------------------------------------------
# exploding law state


@pytest.mark.parametrize("poison", [1e12, math.nan, math.inf])
@pytest.mark.parametrize("kind", ADAPTIVE)
def test_exploding_state_resets_law_latches_fault_and_fades_out(kind, poison, vehicle):
    plant = _loaded_plant(vehicle)
    lf = law_for(kind)
    aug = Augmenter(lf, vehicle)
    ua = _fly(plant, aug, 1.5)
    assert abs(ua[-1, 1]) > 1.0
    assert not aug.status().fault_latched

    aug.law.state.omega_hat[1] = poison
    fade = _fly(plant, aug, 1.0)
    st_ = aug.status()
    assert st_.fault_latched
    assert isinstance(st_.fault_reason, str) and st_.fault_reason
    assert st_.law_resets == 1
    assert all(math.isfinite(x) for x in fade.ravel())
    _assert_rate_limited(fade, vehicle, start=ua[-1])
    n_ramp = int(round((lf.augmenter.ramp_s + 0.1) / DT))
    assert np.all(fade[n_ramp:] == 0.0)                        # faded to exactly zero
    # the reset law is healthy again (finite, bounded state)
    assert aug.law.state_ok(lf.augmenter.explode_limit)

    aug.engage()                                               # clears the latch
    st_ = aug.status()
    assert not st_.fault_latched and st_.fault_reason == ""
    back = _fly(plant, aug, 1.5)
    _assert_rate_limited(back, vehicle, start=fade[-1])
    assert back[-1, 1] == pytest.approx(-1.37, rel=0.1)
    assert aug.status().law_resets == 1


def test_law_raising_arithmetic_error_latches_a_fault(vehicle, monkeypatch):
    aug = Augmenter(law_for("l1"), vehicle)
    for k in range(10):
        aug.step(k * DT, (0.0, 0.1, 0.0), (0.0, 0.1, 0.0))

    def boom(*a, **kw):
        raise OverflowError("math range error")

    monkeypatch.setattr(aug.law, "step", boom)
    ua = aug.step(10 * DT, (0.0, 0.1, 0.0), (0.0, 0.1, 0.0))
    assert all(math.isfinite(x) for x in ua)
    st_ = aug.status()
    assert st_.fault_latched
    assert "OverflowError" in st_.fault_reason


def test_disengaged_augmenter_never_outputs(vehicle):
    plant = _loaded_plant(vehicle)
    aug = Augmenter(law_for("mrac"), vehicle, engaged=False)
    ua = _fly(plant, aug, 1.0)
    assert np.all(ua == 0.0)
    assert aug.status().engaged is False

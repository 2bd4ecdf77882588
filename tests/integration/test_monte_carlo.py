"""Monte Carlo of random faults: a small seeded subset of the benchmark.

The full 1,000-episode run is ``benchmarks/bench_monte_carlo.py``; here 20 episodes (the first 20
of the benchmark's seed 0) flown by off, L1 and MRAC check the same invariants.
"""

from __future__ import annotations

import dataclasses
import random

import numpy as np
import pytest

from mavaug import engine
from mavaug import montecarlo as mc
from mavaug.config import law_for

pytestmark = pytest.mark.integration

N_EPISODES = 20
SEED = 0
ADAPTIVE = ("l1", "mrac")


@pytest.fixture(scope="module")
def result():
    return mc.run_monte_carlo(N_EPISODES, SEED, laws=mc.LAWS, workers=2)


@pytest.fixture(scope="module")
def summary(result):
    return mc.summarise(result)


@pytest.mark.parametrize("law", ADAPTIVE)
def test_estimates_stay_inside_projection_bounds_in_every_sample(summary, result, law):
    r = summary["laws"][law]
    assert r["samples"] == N_EPISODES * 4000
    assert r["bounds_ok_share"] == 1.0
    assert r["worst_bound_excess"] == 0.0
    assert all(o.bound_ok_ticks == o.ticks for o in result.outcomes[law])


@pytest.mark.parametrize("law", mc.LAWS)
def test_u_a_stays_within_augmenter_limit_in_every_sample(summary, result, law):
    r = summary["laws"][law]
    assert r["limit_ok_share"] == 1.0
    assert r["cmd_ok_share"] == 1.0
    assert r["max_abs_u_a_nm"] <= max(result.u_a_limit_nm)


@pytest.mark.parametrize("law", mc.LAWS)
def test_no_non_finite_value_anywhere(summary, law):
    assert summary["laws"][law]["nonfinite_values"] == 0
    assert summary["laws"][law]["faults_latched"] == 0


@pytest.mark.parametrize("law", ADAPTIVE)
def test_loss_of_control_share_is_no_worse_with_augmentation(summary, law):
    r, off = summary["laws"][law], summary["laws"]["off"]
    assert r["lost_control_share"] <= off["lost_control_share"]
    assert r["lost_only_with_law"] == 0


@pytest.mark.parametrize("law", ADAPTIVE)
def test_median_average_error_is_lower_with_augmentation(summary, law):
    r, off = summary["laws"][law], summary["laws"]["off"]
    assert r["avg_error_deg"]["p50"] < off["avg_error_deg"]["p50"]
    assert r["better_than_off_share"] >= 0.8
    assert all(ok for _, ok in mc.criteria(summary))


def test_episodes_are_seeded_in_range_and_in_random_order():
    spec = mc.MonteCarloSpec()
    py_state, np_state = random.getstate(), np.random.get_state()
    a = mc.make_episodes(200, np.random.default_rng(7), spec)
    assert random.getstate() == py_state                    # no global random state touched
    assert str(np.random.get_state()) == str(np_state)
    assert a == mc.make_episodes(200, np.random.default_rng(7), spec)
    assert a != mc.make_episodes(200, np.random.default_rng(8), spec)
    assert a[:20] == mc.make_episodes(20, np.random.default_rng(7), spec)
    lo, hi = spec.event_window_s
    for ep in a:
        kinds = [e.kind for e in ep.events]
        assert 1 <= kinds.count("thrust_loss") <= 2 and 1 <= kinds.count("load") <= 2
        assert lo <= ep.delay_onset_s <= hi and 0.0 <= ep.extra_delay_s <= 0.006
        assert 0.0 <= ep.gyro_noise_rad_s <= 0.02 and 0.0 <= ep.attitude_noise_rad <= 0.004
        for e in ep.events:
            assert lo <= e.t_s <= hi
            if e.kind == "thrust_loss":
                assert e.motor in spec.motors and -20.0 <= e.d_pct <= 0.0
            else:
                assert e.arm in spec.arms and 0.0 <= e.mass_kg <= 0.6
    assert len({ep.sensor_seed for ep in a}) == len(a)
    orders = {ep.order for ep in a}
    assert len(orders) >= 20
    assert {o.split(">")[0] for o in orders} == {"thrust_loss", "load", "delay"}


@pytest.mark.parametrize("law", ["off", "l1"])
def test_episode_loop_matches_engine_run_when_the_delay_starts_at_zero(law):
    base = mc.base_scenario()
    ep = mc.make_episodes(1, np.random.default_rng(11))[0]
    sc, veh = mc.episode_setup(base, ep)
    lf = law_for(law, base)
    mine = mc.run_episode(sc, lf, veh, ep.extra_delay_s, 0.0)
    ref = engine.run(sc, lf, vehicle=veh, extra_delay_s=ep.extra_delay_s)
    for f in ("t_s", "euler_rad", "ref_rad", "omega_rad_s", "u_b_nm", "u_a_nm", "u_cmd_nm"):
        assert np.array_equal(getattr(mine, f), getattr(ref, f)), f
    assert list(mine.estimates) == list(ref.estimates)
    for k in ref.estimates:
        assert np.array_equal(mine.estimates[k], ref.estimates[k]), k
    # the delay onset does change the run (the hook is live)
    later = mc.run_episode(sc, lf, veh, 0.006, ep.first_fault_s)
    assert not np.array_equal(later.euler_rad, mine.euler_rad)


def test_checks_count_violations_they_are_meant_to_catch():
    base = mc.base_scenario()
    ep = mc.make_episodes(1, np.random.default_rng(5))[0]
    sc, veh = mc.episode_setup(base, ep)
    lf = law_for("l1", base)
    r = mc.run_episode(sc, lf, veh, ep.extra_delay_s, ep.delay_onset_s)
    des = mc.desired_response()
    clean = mc.check_run(r, lf, veh, des, ep.first_fault_s)
    assert clean.bound_ok_ticks == clean.limit_ok_ticks == clean.ticks
    assert clean.nonfinite_values == 0 and not clean.lost_control
    bad_est = {k: v.copy() for k, v in r.estimates.items()}
    bad_est["lam"][10, 1] = 2.0 + 1e-12                       # just past lambda's upper bound
    bad_est["sigma"][20, 0] = np.nan
    u_a = r.u_a_nm.copy()
    u_a[30, 1] = 2.0 + 1e-12                                  # just past the pitch limit
    theta = r.euler_rad.copy()
    theta[40, 1] = r.ref_rad[40, 1] + np.radians(45.5)        # one tick beyond 45 deg
    bad = dataclasses.replace(r, estimates=bad_est, u_a_nm=u_a, euler_rad=theta)
    o = mc.check_run(bad, lf, veh, des, ep.first_fault_s)
    assert o.bound_ok_ticks == o.ticks - 2
    assert o.limit_ok_ticks == o.ticks - 1
    assert o.nonfinite_values == 1
    assert o.lost_control and o.worst_bound_excess == np.inf


def test_results_do_not_depend_on_the_number_of_workers(result):
    serial = mc.run_monte_carlo(3, SEED, laws=mc.LAWS, workers=1)
    assert serial.episodes == result.episodes[:3]
    for law in mc.LAWS:
        assert serial.outcomes[law] == result.outcomes[law][:3]

"""Monte Carlo of random faults, as a campaign: a small seeded subset of the benchmark.

The 1,000-episode run is ``benchmarks/bench_monte_carlo.py`` (a campaign of ``campaign-load``
on Dask); here its first 20 episodes of seed 0, flown by off, L1 and MRAC in this process, check
the same invariants and criteria, and the draw and the checks are checked on their own
(mavaug/campaign/draws.py, checks.py).
"""

from __future__ import annotations

import dataclasses
import random

import numpy as np
import pytest
from support.campaign import rows_comparable

from mavaug import engine
from mavaug.campaign import report
from mavaug.campaign.checks import check_run, desired_response
from mavaug.campaign.draws import DrawSpec, base_scenario, draw_episode, episode_setup, run_episode
from mavaug.campaign.rows import batch_rows
from mavaug.campaign.spec import load_spec
from mavaug.config import law_for

pytestmark = pytest.mark.integration

N_EPISODES = 20
ADAPTIVE = ("l1", "mrac")


@pytest.fixture(scope="module")
def spec():
    s = load_spec("campaign-load").with_episodes(N_EPISODES)
    assert s.campaign.seed == 0 and s.laws == ("off", "l1", "mrac")
    return s


@pytest.fixture(scope="module")
def rows(spec):
    return batch_rows(spec, 0, N_EPISODES)


@pytest.fixture(scope="module")
def summary(rows, spec):
    cols = {k: np.asarray([r[k] for r in rows]) for k in rows[0]}
    return report.summarise(cols, list(spec.laws))


def _law(rows, law):
    return [r for r in rows if r["law"] == law]


@pytest.mark.parametrize("law", ADAPTIVE)
def test_estimates_stay_inside_projection_bounds_on_every_tick(rows, summary, law):
    assert all(r["ticks"] == 4000 for r in rows)                  # 8 s at 500 Hz
    assert summary["laws"][law]["bounds_held_share"] == 1.0
    assert all(r["bound_ok_ticks"] == r["ticks"] and r["worst_bound_excess"] == 0.0
               for r in _law(rows, law))


@pytest.mark.parametrize("law", ("off",) + ADAPTIVE)
def test_u_a_and_the_command_stay_within_their_limits_and_finite(rows, summary, law):
    r = summary["laws"][law]
    assert r["limit_held_share"] == 1.0
    assert r["nonfinite_values"] == 0 and r["faults_latched"] == 0
    lim = max(law_for(law).augmenter.u_a_limit_frac) * 2.0        # paper-load: 2 N m on pitch
    assert max(x["max_abs_u_a_nm"] for x in _law(rows, law)) <= lim


@pytest.mark.parametrize("law", ADAPTIVE)
def test_the_adaptive_laws_do_better_than_off_and_pass_the_criteria(rows, summary, law):
    r, off = summary["laws"][law], summary["laws"]["off"]
    assert r["rate"] <= off["rate"]
    assert r["indicators"]["avg_error_deg"]["p50"] < off["indicators"]["avg_error_deg"]["p50"]
    better = [a["avg_error_deg"] < o["avg_error_deg"]
              for a, o in zip(_law(rows, law), _law(rows, "off"))]
    assert np.mean(better) >= 0.8
    assert all(ok for _, ok in report.criteria(summary))


def test_the_draw_is_seeded_in_range_and_in_random_order():
    spec = DrawSpec()
    py_state, np_state = random.getstate(), np.random.get_state()

    def draws(seed, n=200):
        rng = np.random.default_rng(seed)
        return [draw_episode(i, rng, spec) for i in range(n)]

    a = draws(7)
    assert random.getstate() == py_state                    # no global random state touched
    assert str(np.random.get_state()) == str(np_state)
    assert a == draws(7) and a != draws(8) and a[:20] == draws(7, 20)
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


def _one(seed):
    base = base_scenario()
    ep = draw_episode(0, np.random.default_rng(seed))
    sc, veh = episode_setup(base, ep)
    return base, ep, sc, veh


@pytest.mark.parametrize("law", ["off", "l1"])
def test_the_episode_flight_matches_engine_run_when_the_delay_starts_at_zero(law):
    base, ep, sc, veh = _one(11)
    lf = law_for(law, base)
    mine = run_episode(sc, lf, veh, ep.extra_delay_s, 0.0)
    ref = engine.run(sc, lf, vehicle=veh, extra_delay_s=ep.extra_delay_s)
    for f in ("t_s", "euler_rad", "ref_rad", "omega_rad_s", "u_b_nm", "u_a_nm", "u_cmd_nm"):
        assert np.array_equal(getattr(mine, f), getattr(ref, f)), f
    assert list(mine.estimates) == list(ref.estimates)
    for k in ref.estimates:
        assert np.array_equal(mine.estimates[k], ref.estimates[k]), k
    # the delay onset does change the run (the hook is live)
    later = run_episode(sc, lf, veh, 0.006, ep.first_fault_s)
    assert not np.array_equal(later.euler_rad, mine.euler_rad)


def test_checks_count_violations_they_are_meant_to_catch():
    base, ep, sc, veh = _one(5)
    lf = law_for("l1", base)
    r = run_episode(sc, lf, veh, ep.extra_delay_s, ep.delay_onset_s)
    des = desired_response()
    clean = check_run(r, lf, veh, des, ep.first_fault_s)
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
    o = check_run(bad, lf, veh, des, ep.first_fault_s)
    assert o.bound_ok_ticks == o.ticks - 2
    assert o.limit_ok_ticks == o.ticks - 1
    assert o.nonfinite_values == 1
    assert o.lost_control and o.worst_bound_excess == np.inf


def test_the_rows_do_not_depend_on_the_batch(rows, spec):
    part = batch_rows(spec, 17, 20) + batch_rows(spec, 0, 3)      # episode, then law order
    assert rows_comparable(part) == rows_comparable(rows[17 * 3:] + rows[:3 * 3])

"""In-process closed loop (plant -> augmenter -> plant) on the paper's scenarios, and the
delay-margin instability test (mavaug/analysis/delay_margin.py)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mavaug import engine, study
from mavaug.analysis.delay_margin import InstabilityTest, is_unstable
from mavaug.config import law_for, load_scenario

pytestmark = pytest.mark.integration

ADAPTIVE = ("l1", "mrac")


@pytest.fixture(scope="module")
def load_case():
    sc = load_scenario("paper-load")
    cmp_l1 = study.compare(sc, "l1")
    cmp_mrac = study.Comparison(scenario=sc, desired=cmp_l1.desired, nominal=cmp_l1.nominal,
                                adaptive=engine.run(sc, law_for("mrac", sc)))
    return sc, {"l1": cmp_l1, "mrac": cmp_mrac}


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_adaptation_cuts_average_error_at_least_5x_on_paper_load(kind, load_case):
    _, cmps = load_case
    cmp = cmps[kind]
    adaptive, nominal = cmp.rows()
    assert nominal.avg_error_deg > 1.0                       # the load does hurt the baseline
    assert adaptive.avg_error_deg * 5.0 <= nominal.avg_error_deg
    assert adaptive.max_error_deg * 3.0 <= nominal.max_error_deg
    assert adaptive.reaction_s < nominal.reaction_s
    assert not cmp.adaptive.fault_latched


def test_desired_response_is_the_undisturbed_baseline(load_case):
    _, cmps = load_case
    c = cmps["l1"]
    assert c.desired.law == "off" and c.nominal.law == "off"
    # before the load at 7 s the nominal run is the desired response, exactly
    before = c.nominal.t_s < 7.0
    assert np.array_equal(c.nominal.theta_rad[before], c.desired.theta_rad[before])
    # the desired response follows the 30 deg pulse: at the end of a high segment
    k = int(np.argmin(np.abs(c.desired.t_s - 5.9)))
    assert np.degrees(c.desired.theta_rad[k]) == pytest.approx(30.0, abs=1.0)


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_sup_prediction_error_is_small_after_start_up(kind, load_case):
    _, cmps = load_case
    assert 0.0 < cmps[kind].sup_e() < 0.2


def test_table_rows_have_the_json_schema(load_case):
    _, cmps = load_case
    out = study.table_load(cmps["l1"], study.PAPER_L1)
    for key in ("adaptive", "nominal", "paper_adaptive", "paper_nominal"):
        assert set(out[key]) == {"reaction_s", "max_error_deg", "avg_error_deg"}
    assert np.isfinite(out["sup_e_rad_s"])


# --------------------------------------------------------------------------------------------
# the delay-margin instability test


@pytest.fixture(scope="module")
def delay_runs(load_case):
    sc, cmps = load_case
    lf = law_for("l1", sc)
    ref0 = engine.run(sc, lf, record=False)
    return sc, ref0, {tau: engine.run(sc, lf, extra_delay_s=tau, record=False)
                      for tau in (0.003, 0.040)}


def test_small_delay_well_inside_the_margin_is_stable(delay_runs):
    """3 ms extra delay: a bounded transient at each edge and at the load, judged stable."""
    _, ref0, runs = delay_runs
    r = runs[0.003]
    dev = np.abs(r.omega_rad_s[:, 1] - ref0.omega_rad_s[:, 1])
    assert dev.max() > InstabilityTest().amp_rad_s              # it does ring at first ...
    assert not is_unstable(r, ref0)                             # ... and is judged stable


def test_large_delay_is_unstable(delay_runs):
    _, ref0, runs = delay_runs
    assert is_unstable(runs[0.040], ref0)


def test_instability_test_of_the_undelayed_run_against_itself_is_stable(delay_runs):
    _, ref0, _ = delay_runs
    assert not is_unstable(ref0, ref0)


def _synthetic(t, theta, omega, ref=None):
    n = len(t)
    eul = np.zeros((n, 3))
    eul[:, 1] = theta
    om = np.zeros((n, 3))
    om[:, 1] = omega
    refs = np.zeros((n, 3))
    if ref is not None:
        refs[:, 1] = ref
    z = np.zeros((n, 3))
    return engine.RunResult(scenario="synthetic", law="l1", dt_s=t[1] - t[0], axis=1, t_s=t,
                            euler_rad=eul, ref_rad=refs, omega_rad_s=om, u_b_nm=z, u_a_nm=z,
                            u_cmd_nm=z)


def test_slow_bounded_transient_shared_by_both_runs_is_not_instability():
    """A large, slow settling (an integrator winding down over many seconds, 60 deg of attitude
    and 0.5 rad/s of rate still at the end) that both runs share cancels in the deviation."""
    t = np.arange(10000) * 0.002
    slow_th = np.radians(60.0) * np.exp(-t / 8.0)
    slow_om = -np.radians(60.0) / 8.0 * np.exp(-t / 8.0) + 0.5 * np.exp(-t / 30.0)
    ref0 = _synthetic(t, slow_th, slow_om)
    ringing = 0.3 * np.exp(-t / 0.4) * np.sin(2 * np.pi * 6.0 * t)   # dies out in ~2 s
    res = _synthetic(t, slow_th, slow_om + ringing)
    assert not is_unstable(res, ref0)


def test_sustained_or_growing_oscillation_is_instability():
    t = np.arange(10000) * 0.002
    base = _synthetic(t, np.zeros_like(t), np.zeros_like(t))
    limit_cycle = _synthetic(t, np.zeros_like(t), 0.1 * np.sin(2 * np.pi * 7.0 * t))
    growing = _synthetic(t, np.zeros_like(t), 1e-4 * np.exp(t / 3.0) * np.sin(40.0 * t))
    assert is_unstable(limit_cycle, base)
    assert is_unstable(growing, base)


def test_attitude_leaving_the_bound_or_turning_non_finite_is_instability():
    t = np.arange(5000) * 0.002
    base = _synthetic(t, np.zeros_like(t), np.zeros_like(t))
    flipped = _synthetic(t, np.radians(100.0) * (t > 5.0), np.zeros_like(t))
    assert is_unstable(flipped, base)
    nan = _synthetic(t, np.where(t > 5.0, np.nan, 0.0), np.zeros_like(t))
    assert is_unstable(nan, base)


def test_small_delay_on_the_pulse_experiment_is_stable():
    """paper-pulse-thrust-loss has a reference edge at 39.5 s, inside the last 2 s the test
    looks at: a 1 ms extra delay (far inside any margin) must still be judged stable, or
    `mavaug delay-margin paper-pulse-thrust-loss` reports a margin of about 1 ms."""
    sc = load_scenario("paper-pulse-thrust-loss")
    lf = law_for("off", sc)
    ref0 = engine.run(sc, lf, record=False)
    r = engine.run(sc, lf, extra_delay_s=0.001, record=False)
    assert not is_unstable(r, ref0)


def test_delay_margin_indicator_window_holds_no_reference_edge_on_paper_load():
    """The stated test relies on the last window lying 2-4 s after the last edge; check it
    for the scenario whose margin is Table 3."""
    sc = load_scenario("paper-load")
    cfg = sc.config
    r = cfg.reference
    edges = []
    t = r.start_s
    while t < cfg.duration_s:
        edges += [t, t + r.duty * r.period_s]
        t += r.period_s
    last = max(e for e in edges if e < cfg.duration_s)
    assert cfg.duration_s - last >= InstabilityTest().window_s + 2.0
    assert all(e.t_s < cfg.duration_s - InstabilityTest().window_s for e in cfg.events)
    assert dataclasses.asdict(InstabilityTest()) == {"bound_deg": 90.0, "amp_rad_s": 0.02,
                                                     "window_s": 2.0}

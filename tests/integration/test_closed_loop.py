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


# --------------------------------------------------------------------------------------------
# nominal model and true vehicle kept apart

HEAVY_SCENARIO = """
[scenario]
name = "heavy-pitch"
duration_s = 4.0
vehicle = "vehicle.toml"

[reference]
kind = "pulse"
axis = "pitch"
amplitude_deg = 20.0
start_s = 0.5
period_s = 1.0
duty = 0.5

[vehicle_overrides]
inertia_kg_m2 = [0.1, 0.15, 0.18]
damping_nm_s_rad = [-0.02, -0.05, -0.02]
"""


@pytest.mark.parametrize("kind", ADAPTIVE)
def test_inertia_override_changes_the_plant_and_not_the_laws_nominal_model(kind, tmp_path):
    """The scenario says the true I_yy is 0.15 kg m^2 (the vehicle file's is 0.1) and the true
    pitch damping -0.05 N m s/rad (file: -0.02). The plant flies 0.15; the law keeps the vehicle
    file's nominal model: K0 = 1 / 0.1 = 10 1/(kg m^2) on pitch, A0 = -0.02, alpha3 starting at
    -H0 = (I_yy - I_zz, I_zz - I_xx, I_xx - I_yy) = (-0.08, 0.08, 0) of the nominal inertia. Every
    derived parameter equals that of paper-load (no override). In flight the mismatch is there
    to adapt to: with the true inertia 1.5 x the nominal one, alpha2 (true value 1/1.5 - 1 =
    -0.33) leaves 0 by more than 0.02 in 4 s, where the same run on the nominal vehicle keeps
    it within 0.01."""
    path = tmp_path / "heavy.toml"
    path.write_text(HEAVY_SCENARIO)
    sc = load_scenario(path)
    base = load_scenario("paper-load")
    plant, aug = engine.setup(sc, law_for(kind, sc))
    assert plant.vehicle.inertia_kg_m2 == (0.1, 0.15, 0.18)
    assert plant.vehicle.damping_nm_s_rad == (-0.02, -0.05, -0.02)
    p = aug.law.p
    assert p.k0 == pytest.approx((10.0, 10.0, 1.0 / 0.18), rel=1e-12)
    assert p.a0 == (-0.02, -0.02, -0.02)
    assert p.init[2] == pytest.approx((-0.08, 0.08, 0.0), abs=1e-12)
    assert p == engine.setup(base, law_for(kind, base))[1].law.p
    # a vehicle passed to run() is the true vehicle too
    _, aug2 = engine.setup(base, law_for(kind, base), vehicle=sc.vehicle)
    assert aug2.law.p == p

    heavy = engine.run(sc, law_for(kind, sc))
    matched = engine.run(sc, law_for(kind, sc), vehicle=sc.nominal)
    assert heavy.column("alpha2")[-1] < -0.02
    assert np.abs(matched.column("alpha2")).max() < 0.01
